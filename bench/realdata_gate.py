"""`exocal verify` as a gate on the real ABB capture: does a default calibration pass its own held-out frames?

Four interleaved folds (frame i in fold i mod 4): `exocal solve --use-frames` on the other 12 frames with
default options, a capture folder of the fold's 4 frames, `exocal verify` of the one on the other at the
calibration's own thresholds (its `verify_thresholds`). The whole CLI path, as a lab would run it.

Run: ``MUJOCO_GL=egl python -m bench.realdata_gate`` (~1 min).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from bench.realdata import ABB

EXOCAL = [sys.executable, "-m", "exocal"]
K_FOLDS = 4


def held_out_capture(capture: Path, frames: list[int], out: Path) -> Path:
    """A capture folder of ``frames`` of ``capture`` (images copied, capture.json cut down)."""
    m = json.loads((capture / "capture.json").read_text())
    kept = [m["frames"][i] for i in frames]
    for f in kept:
        (out / f["image"]).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(capture / f["image"], out / f["image"])
    (out / "capture.json").write_text(json.dumps({**m, "frames": kept}))
    return out


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        cap = root / "abb"
        subprocess.run([*EXOCAL, "import", "industrial-calibration", str(ABB), "--out", str(cap)], check=True,
                       capture_output=True)  # fmt: skip
        n = len(json.loads((cap / "capture.json").read_text())["frames"])
        print(f"\n## verify gate on the real ABB capture ({n} frames, {K_FOLDS} folds, default options)")
        passed = 0
        for j in range(K_FOLDS):
            test = [i for i in range(n) if i % K_FOLDS == j]
            train = [i for i in range(n) if i % K_FOLDS != j]
            out = root / f"solve_{j}"
            use = ",".join(map(str, train))
            cmd = [*EXOCAL, "solve", str(cap), "--use-frames", use, "--out", str(out)]
            s = subprocess.run(cmd, capture_output=True, text=True)
            if s.returncode != 0:
                print(f"  fold {j}: solve exited {s.returncode}: {' '.join(s.stderr.strip().splitlines()[-1:])}")
                continue
            held = held_out_capture(cap, test, root / f"held_{j}")
            v = subprocess.run([*EXOCAL, "verify", str(out / "calibration.json"), str(held), "--out",
                                str(root / f"verify_{j}")], capture_output=True, text=True)  # fmt: skip
            written = root / f"verify_{j}" / "verify.json"
            if not written.is_file():  # verify refused the run: its one line says why
                print(f"  fold {j}: verify exited {v.returncode}: {' '.join(v.stderr.strip().splitlines()[-1:])}")
                continue
            res = json.loads(written.read_text())
            frames = ", ".join(
                f"{fr['image'].split('/')[-1]} {fr['rms_px']:.2f} px / {fr['err_mm']:.2f} mm"
                + (f" (limit {fr['max_err_mm']:.2f} mm)" if fr.get("max_err_mm") else "")
                for fr in res["frames"]
            )
            passed += v.returncode == 0
            print(
                f"  fold {j}: {'PASS' if v.returncode == 0 else 'FAIL'} at {res['max_rms_px']:.2f} px / "
                f"{res['max_err_mm']:.2f} mm ({res['threshold_basis']}): {frames}"
            )
        print(f"  {passed} of {K_FOLDS} folds pass")


if __name__ == "__main__":
    main()
