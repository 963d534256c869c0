"""Which frames of a capture the hand-eye fit uses and which are held out to verify it."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from exocal.errors import ExocalError

#: The joint solve needs at least this many frames.
MIN_FIT_FRAMES = 3
#: A frame's reject reason when the fit was not given it: held out to verify the result, or left out by the user.
HELD_OUT = "held out for verification"
EXCLUDED = "excluded by `use_frames`"
#: A frame whose image another frame of the fit (or of the held-out ones) has: "the same image as <that frame>".
SAME_IMAGE = "the same image as"
#: The reasons above: frames not used although nothing was wrong with them.
NOT_REJECTED = (HELD_OUT, EXCLUDED)


def not_rejected(reason: str | None) -> bool:
    """Whether a frame left unused for ``reason`` was left so although nothing was wrong with it."""
    return reason in NOT_REJECTED or (reason or "").startswith(SAME_IMAGE)


def holdout_indices(n: int, holdout: float) -> list[int]:
    """Evenly spread frames of ``n`` to keep out of the fit: ``holdout`` frames, or a fraction of ``n`` when < 1."""
    if holdout >= 1 and holdout != int(holdout):
        raise ExocalError(f"`holdout` {holdout}: expected a whole number of frames, or a fraction below 1")
    k = round(holdout * n) if 0 < holdout < 1 else int(holdout)
    if k < 0 or k > n - MIN_FIT_FRAMES:
        raise ExocalError(
            f"`holdout` {holdout}: expected 0..{n - MIN_FIT_FRAMES} frames (the fit needs >= {MIN_FIT_FRAMES} of {n})"
        )
    if k == 0:
        return []
    return sorted({round(x) for x in np.linspace(0, n - 1, k + 2)[1:-1]})


def duplicate_frames(image_sha256: Sequence[str | None]) -> dict[int, int]:
    """{frame: the first earlier frame with the same image} by the images' SHA-256 (None: unread, never a duplicate):
    a frame listed twice would count twice in the fit and leak across its folds."""
    first: dict[str, int] = {}
    dup: dict[int, int] = {}
    for i, digest in enumerate(image_sha256):
        if digest is None:
            continue
        if digest in first:
            dup[i] = first[digest]
        else:
            first[digest] = i
    return dup


def fit_frames(n: int, use_frames: Sequence[int] | None, held_out: Sequence[int]) -> list[int]:
    """The frames the fit may use: ``use_frames`` (default all ``n``) without the ``held_out`` ones."""
    allowed = set(use_frames) if use_frames is not None else set(range(n))
    bad = sorted(i for i in allowed if not 0 <= i < n)
    if bad:
        shown = ", ".join(map(str, bad[:8])) + (f", ... ({len(bad)} in all)" if len(bad) > 8 else "")
        raise ExocalError(f"`use_frames`: frames {shown} do not exist (capture has frames 0..{n - 1})")
    return sorted(allowed - set(held_out))


def without_duplicates(
    image_sha256: Sequence[str | None], fit: Sequence[int], held: Sequence[int]
) -> tuple[list[int], dict[int, tuple[int, str]]]:
    """(the held-out frames left, {frame left out: (the frame with its image, "fit" / "held-out frames")}): a copy of
    a fitted or held-out image leaves the fit, and a held-out copy of a fitted image is not verified on."""
    fitted, hold = set(fit), set(held)
    first: dict[str, int] = {}  # digest -> the first fitted or held-out frame with that image
    dropped: dict[int, tuple[int, str]] = {}
    for i, digest in enumerate(image_sha256):
        if digest is None or not (i in fitted or i in hold):  # unread, or excluded by the user: no role
            continue
        if digest not in first:
            first[digest] = i
        elif i in fitted:
            dropped[i] = (first[digest], "fit")
        else:
            dropped[i] = (first[digest], "held-out frames")
            hold.discard(i)
    return sorted(hold), dropped
