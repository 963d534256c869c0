"""The live panel of `exocal pool-pnp` / `exocal bimanual`: pool from a camera, `c` / `y` / `q`."""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from typing import Any

import numpy as np

from exocal.baseboard.pooled import ArmPoolResult
from exocal.baseboard.tracker import PoolOptions, Tracker
from exocal.cli.commands.pool_inputs import Inputs, new_tracker
from exocal.cli.ui import console, warn


def _live_panel(inputs: Inputs, state: dict[str, Any]) -> Any:
    from rich.panel import Panel
    from rich.table import Table

    t = Table(box=None, padding=(0, 2), show_header=True, header_style="bold")
    t.add_column("")
    for a in inputs.arms:
        t.add_column(a.name, justify="right")

    def row(label: str, fn: Callable[[str], str]) -> None:
        t.add_row(label, *(fn(a.name) for a in inputs.arms))

    ests, results, stab = state["ests"], state["results"], state["stability"]
    row("markers now", lambda n: str(0 if ests.get(n) is None else len(ests[n].corner_keys) // 4))
    row("residual now (px)", lambda n: "-" if ests.get(n) is None else f"{ests[n].rms_px:.3f}")
    row("pooled frames", lambda n: "-" if n not in results else str(results[n].pooled.n_frames))
    row("pooled residual (px)", lambda n: "-" if n not in results else f"{results[n].pooled.rms_px:.3f}")
    row(
        "camera xyz (mm)",
        lambda n: "-" if n not in results else " ".join(f"{v * 1000:.0f}" for v in results[n].T_cam_in_base[:3, 3]),
    )
    row("1-sigma (mm)", lambda n: "-" if n not in results else f"{results[n].sigma.pos_mm:.2f}")
    row("stability (mm)", lambda n: "-" if n not in stab else f"{stab[n]:.2f}")
    mode = "[green]pooling[/]" if state["pooling"] else "[yellow]preview[/] (press c to start pooling)"
    title = f"exocal {inputs.source.name}: frame {state['frame']}  {mode}"
    return Panel(t, title=title, subtitle=f"c pool  y save  q quit  {state['message']}")


def run_live(
    inputs: Inputs,
    history: int,
    top_k: int,
    save: Callable[[Tracker, dict[str, ArmPoolResult]], Any],
    keys: Callable[[], str | None] | None = None,
    options: PoolOptions | None = None,
) -> bool:
    """Live panel: ``c`` starts pooling, ``y`` saves (all arms needed), ``q`` quits; True when saved.

    ``keys`` is the injectable key reader (default: the terminal, or stdin one char per frame).
    The panel's running estimate pools on the mean image (fast); ``y`` saves the pooling of ``options``.
    """
    options = options or PoolOptions()
    from collections import deque

    from rich.live import Live

    from exocal.baseboard.pooled import position_spread_mm
    from exocal.camera import sources

    state: dict[str, Any] = {"ests": {}, "results": {}, "stability": {}, "pooling": False, "frame": 0, "message": ""}
    tracker = new_tracker(inputs, 1, options)
    preview = "corner_union" if options.pooling == "corner_union" else "mean_image"
    recent: dict[str, deque[np.ndarray]] = {a.name: deque(maxlen=10) for a in inputs.arms}
    saved = False
    with contextlib.ExitStack() as stack:
        reader = keys if keys is not None else stack.enter_context(sources.key_reader())
        live = stack.enter_context(Live(_live_panel(inputs, state), console=console, refresh_per_second=8))
        for label, image in inputs.source.frames():
            key = reader()
            if key == "q":
                break
            if key == "c":
                tracker, state["pooling"], state["results"], state["stability"] = (
                    new_tracker(inputs, history, options),
                    True,
                    {},
                    {},
                )
                state["message"] = "pooling started"
            state["ests"] = tracker.add(label, image)
            state["frame"] += 1
            if state["pooling"]:
                for a in inputs.arms:
                    if tracker.poolers[a.name].n_detected:
                        state["results"][a.name] = res = tracker.poolers[a.name].solve(top_k, preview)
                        recent[a.name].append(res.T_cam_in_base)
                        state["stability"][a.name] = position_spread_mm(list(recent[a.name]))
            if key == "y":
                missing = [a.name for a in inputs.arms if a.name not in state["results"]]
                if missing:
                    state["message"] = f"cannot save: no pooled pose yet for {', '.join(missing)}" + (
                        "" if state["pooling"] else " (press c first)"
                    )
                else:
                    save(tracker, {a.name: tracker.poolers[a.name].solve(top_k) for a in inputs.arms})
                    saved, state["message"] = True, "saved"
            live.update(_live_panel(inputs, state))
    if not saved:
        warn("quit without saving: nothing written")
    return saved
