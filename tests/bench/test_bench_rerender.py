"""bench/bench_rerender.py: pose sets, the statistics over sets, and (slow) a --quick run against the truth."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))  # the benchmark lives in bench/, beside the package

from bench import bench_rerender as br  # noqa: E402
from bench.rerender_views import Renders  # noqa: E402

#: --quick (2 sets of 12 views, 2 DN + 0.5 px blur): every model's camera error vs the truth stays below these
#: (measured: 0.01-0.07 mm, <= 0.007 deg; a wrong frame convention or pairing gives millimetres / degrees).
QUICK_POS_TOL_MM = 0.3
QUICK_ROT_TOL_DEG = 0.03
#: and the held-out RMS below this (measured 0.03-0.19 px; the detector's corner RMS is ~0.03 px).
QUICK_HELDOUT_TOL_PX = 0.5


def _score(pos: float, rot: float, held: float, chosen: str) -> br.ModelScore:
    return br.ModelScore(pos_mm=pos, rot_deg=rot, heldout_rms_px=held, chosen=chosen)


def test_summarize_gives_mean_median_sem_ratios_and_choices() -> None:
    rigid, fk = "rigid chain, scale fixed", "FK errors, scale fixed"
    pos_default, pos_a, pos_b = [1.0, 2.0, 6.0], [2.0, 2.0, 2.0], [3.0, 4.0, 5.0]
    held_default, held_a, held_b = [0.10, 0.20, 0.30], [0.10, 0.20, 0.30], [0.40, 0.50, 0.60]
    sets = [
        {
            "default": _score(pos_default[k], 0.1, held_default[k], rigid if k < 2 else fk),
            "forced a": _score(pos_a[k], 0.2, held_a[k], rigid),
            "forced b": _score(pos_b[k], 0.05, held_b[k], fk),
        }
        for k in range(3)
    ]
    s = br.summarize(sets)
    assert s["n_sets"] == 3
    d = s["models"]["default"]["pos_mm"]
    assert d["mean"] == pytest.approx(3.0)
    assert d["median"] == pytest.approx(2.0)
    assert d["sem"] == pytest.approx(np.std(pos_default, ddof=1) / math.sqrt(3))
    assert s["models"]["forced a"]["pos_mm"]["sem"] == pytest.approx(0.0)
    r = s["default_over_best"]
    assert r["heldout_rms_px"]["best"] == "forced a" and r["heldout_rms_px"]["ratio"] == pytest.approx(1.0)
    assert r["pos_mm"]["best"] == "forced a" and r["pos_mm"]["ratio"] == pytest.approx(1.5)
    assert r["rot_deg"]["best"] == "forced b" and r["rot_deg"]["ratio"] == pytest.approx(2.0)
    assert s["chosen"] == {rigid: 2, fk: 1}
    assert s["chosen_per_model"] == {"forced a": 2, "forced b": 1}
    table = br.format_table(s)
    assert table.count("\n| forced ") == 2 and "| default | 3.00000 / 2.00000" in table
    assert "mean pos_mm: 1.500" in table


def test_one_set_gives_nan_sem_not_an_error() -> None:
    s = br.summarize([{"default": _score(1.0, 0.1, 0.1, "x"), "forced a": _score(1.0, 0.1, 0.1, "x")}])
    assert math.isnan(s["models"]["default"]["pos_mm"]["sem"])
    assert s["chosen_per_model"] == {"forced a": 1}


def test_the_models_are_the_default_and_bench_solves_forced_sim_models() -> None:
    rows = br.model_rows()
    assert rows[0][0] == "default"
    labels = [label for label, _ in rows[1:]]
    assert len(labels) == 12 and all(label.startswith("forced ") for label in labels)
    assert sum("--fk-prior joints" in label for label in labels) == 4  # each FK-error model with each prior
    assert sum("--fk-prior hand-pose" in label for label in labels) == 4
    assert not any("--fix-intrinsics" in label for label in labels)  # the sim gives no K


@pytest.mark.slow
def test_quick_run_scores_every_model_against_the_truth(tmp_path: Path) -> None:
    s = br.main(["--quick", "--cache", str(tmp_path / "cache"), "--json", str(tmp_path / "out.json")])
    assert s["n_sets"] == br.QUICK_SETS and len(s["sets"]) == br.QUICK_SETS
    assert set(s["models"]) == {label for label, _ in br.model_rows()}
    for per_set in s["sets"]:
        for sc in per_set.values():
            assert np.isfinite([sc["pos_mm"], sc["rot_deg"], sc["heldout_rms_px"]]).all()
            assert sc["pos_mm"] < QUICK_POS_TOL_MM and sc["rot_deg"] < QUICK_ROT_TOL_DEG
            assert 0.0 < sc["heldout_rms_px"] < QUICK_HELDOUT_TOL_PX
    assert sum(s["chosen"].values()) == br.QUICK_SETS
    assert s["cpu_s"]["rendered_views"] == br.QUICK_SETS * br.QUICK_VIEWS
    assert (tmp_path / "out.json").exists()
    q = np.asarray(s["poses_rad"])
    assert q.shape == (br.QUICK_SETS, br.QUICK_VIEWS, 7)
    renders = Renders(tmp_path / "cache")  # the renders come from the cache, equal to fresh ones
    cached = renders.render(q[0])
    assert renders.rendered == 0
    try:
        fresh = renders.scene().render(q[0, 0])
    finally:
        renders.close()
    assert np.array_equal(cached[0], fresh)
