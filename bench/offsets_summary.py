"""The smooth-FK-error benchmark (``bench_solve --only offsets``) summed up over its draws.

Each draw scores the default and every single forced model by 4-fold held-out RMS [px]. Two readings:

* per draw: the default against whichever forced model won that draw (a different one from draw to draw);
  the same ratio is given for each fixed forced model, so the bound any fixed choice of flags meets shows;
* the benchmark as a whole: each model's held-out RMS over all draws (draws weighted alike) against the one
  forced model that is best over all of them, with a bootstrap interval over the draws.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: A per-draw ratio over this counts as more than 5 % worse.
LIMIT = 1.05


def pooled_ratio(draws: Sequence[dict[str, float]], pick: Sequence[int]) -> tuple[float, str]:
    """(default / best single forced model, that model's label) over the draws ``pick`` (repeats allowed)."""
    pooled = {k: float(np.sqrt(np.mean([draws[i][k] ** 2 for i in pick]))) for k in draws[0]}
    best = min((v, k) for k, v in pooled.items() if k != "default")
    return pooled["default"] / best[0], best[1]


def summary(draws: Sequence[dict[str, float]], rng: np.random.Generator, resamples: int = 2000) -> list[str]:
    """The report's lines; ``draws``: per draw, {model label: held-out RMS [px]}, with a "default" entry."""
    labels = [k for k in draws[0] if k != "default"]
    best_of = np.array([min(d[k] for k in labels) for d in draws])
    default = np.array([d["default"] for d in draws]) / best_of
    fixed = {k: np.array([d[k] for d in draws]) / best_of for k in labels}
    steady = min(labels, key=lambda k: (float(fixed[k].max()), float(fixed[k].mean())))
    lines = [
        f"per draw, default / that draw's best forced model: mean {default.mean():.3f}, worst {default.max():.3f}, "
        f"{int((default > LIMIT).sum())} of {len(draws)} over {LIMIT:.2f}",
        f"per draw, the fixed forced model of the lowest worst case ({steady}): mean {fixed[steady].mean():.3f}, "
        f"worst {fixed[steady].max():.3f}, {int((fixed[steady] > LIMIT).sum())} of {len(draws)} over {LIMIT:.2f}",
    ]
    ratio, best = pooled_ratio(draws, range(len(draws)))
    lines.append(f"over all {len(draws)} draws: default / best single forced model ({best}): {ratio:.3f}")
    if len(draws) > 1:
        boot = [pooled_ratio(draws, rng.integers(0, len(draws), len(draws)))[0] for _ in range(resamples)]
        lo, hi = np.percentile(boot, [5, 95])
        lines.append(f"  bootstrap over the draws ({resamples} resamples): 5-95 % {lo:.3f} - {hi:.3f}")
    return lines
