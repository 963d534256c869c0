"""What the `--sim` CLI tests share: the example pose list, a fast driving profile, a short pose file."""

from __future__ import annotations

import json
from pathlib import Path

EXAMPLE_POSES = Path(__file__).resolve().parents[1] / "examples" / "panda_calib_poses.json"
FAST = ["--max-velocity", "10.0", "--duration", "0.05", "--sim-lag", "0.005", "--settle-tol", "0.002"]


def first_poses(tmp_path: Path, n: int) -> Path:
    """``tmp_path/poses.json``: the example pose list cut to its first ``n`` poses."""
    body = json.loads(EXAMPLE_POSES.read_text())
    body["poses"] = body["poses"][:n]
    p = tmp_path / "poses.json"
    p.write_text(json.dumps(body))
    return p
