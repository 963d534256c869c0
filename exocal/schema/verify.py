"""verify.json: held-out verification of a calibration."""

from __future__ import annotations

from typing import Literal

from exocal.schema.common import Strict


class VerifyFrame(Strict):
    image: str
    rms_px: float | None
    err_mm: float | None
    along_ray_mm: float | None
    across_ray_mm: float | None
    rot_err_deg: float | None
    n_corners: int
    passed: bool
    reason: str | None = None
    max_err_mm: float | None = None  # the 3D error limit this frame was held to (grown with its distance)


class VerifyResult(Strict):
    format: Literal["exocal.verify/1"] = "exocal.verify/1"
    exocal_version: str
    calibration: str
    capture: str
    max_rms_px: float
    max_err_mm: float
    rms_px: float | None
    median_err_mm: float | None
    max_frame_err_mm: float | None
    n_frames: int
    n_failed: int
    passed: bool
    threshold_basis: str | None = None  # where the thresholds came from (the calibration, an option, a default)
    frames: list[VerifyFrame]
