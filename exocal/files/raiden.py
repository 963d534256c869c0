"""raiden-compatible ``calibration_results.json`` (docs/formats.md).

Per camera: ``type`` "exoskeleton", ``intrinsics`` (``camera_matrix``, ``distortion_coeffs``,
``image_size``, ``source``), ``num_poses_used`` and ``extrinsics`` holding the camera POSE in
the arm base (``rotation_matrix`` R, ``translation_vector`` t [m], so ``p_base = R p_cam + t``),
``reference_frame`` "<arm>_arm_base".

Beware the naming of ``bimanual_transform.right_base_to_left_base``: raiden stores there
the matrix that maps LEFT-base points into the RIGHT base, ``inv(T_right_base_in_left_base)``,
and its readers invert it. :func:`bimanual_field` writes exactly that and
:func:`T_right_base_in_left_base_from` is the reader's inverse.
"""

from __future__ import annotations

from collections.abc import Mapping
from datetime import datetime, timezone

import numpy as np
from numpy.typing import ArrayLike

from exocal.geometry import se3
from exocal.geometry.se3 import Array
from exocal.schema import (
    RaidenBimanualTransform,
    RaidenCalibrationResults,
    RaidenCamera,
    RaidenExtrinsics,
    RaidenIntrinsics,
)

RAIDEN_VERSION = "1.0"


def base_frame_name(arm: str) -> str:
    return f"{arm}_arm_base"


def camera_key(camera: str, arm: str) -> str:
    """Bimanual entry name: ``<camera>__<arm name>``."""
    return f"{camera}__{arm}"


def raiden_camera(
    T_cam_in_base: ArrayLike,
    K: ArrayLike,
    dist: ArrayLike,
    image_size: tuple[int, int],
    arm: str,
    num_poses_used: int,
    source: str,
) -> RaidenCamera:
    """One camera entry: the camera pose (4, 4) [m] in ``arm``'s base."""
    T = np.asarray(T_cam_in_base, dtype=np.float64)
    return RaidenCamera(
        intrinsics=RaidenIntrinsics(
            camera_matrix=np.asarray(K, dtype=np.float64).tolist(),
            distortion_coeffs=[float(v) for v in np.asarray(dist, dtype=np.float64).reshape(-1)],
            image_size=(int(image_size[0]), int(image_size[1])),
            source=source,
        ),
        num_poses_used=int(num_poses_used),
        extrinsics=RaidenExtrinsics(
            rotation_matrix=T[:3, :3].tolist(),
            translation_vector=T[:3, 3].tolist(),
            reference_frame=base_frame_name(arm),
        ),
    )


def bimanual_field(T_right_base_in_left_base: ArrayLike) -> RaidenBimanualTransform:
    """raiden's ``right_base_to_left_base`` = ``inv(T_right_base_in_left_base)`` (left-base points -> right base)."""
    return RaidenBimanualTransform(right_base_to_left_base=se3.invert(T_right_base_in_left_base).tolist())


def T_right_base_in_left_base_from(results: RaidenCalibrationResults) -> Array | None:
    """What raiden's readers do: invert the stored field back to ``T_right_base_in_left_base``."""
    if results.bimanual_transform is None:
        return None
    return se3.invert(np.asarray(results.bimanual_transform.right_base_to_left_base, dtype=np.float64))


def T_cam_in_base_from(camera: RaidenCamera) -> Array:
    """(4, 4) camera pose in its reference base from a camera entry."""
    return se3.make_T(camera.extrinsics.rotation_matrix, camera.extrinsics.translation_vector)


def results(
    cameras: Mapping[str, RaidenCamera],
    coordinate_frame: str,
    quality_metrics: Mapping[str, float | int | str | None],
    T_right_base_in_left_base: ArrayLike | None = None,
    timestamp: datetime | None = None,
) -> RaidenCalibrationResults:
    """The whole file; ``timestamp`` defaults to now (UTC, ISO-8601)."""
    stamp = (timestamp or datetime.now(timezone.utc)).isoformat(timespec="seconds")
    return RaidenCalibrationResults(
        version=RAIDEN_VERSION,
        timestamp=stamp,
        coordinate_frame=coordinate_frame,
        cameras=dict(cameras),
        quality_metrics=dict(quality_metrics),
        bimanual_transform=None if T_right_base_in_left_base is None else bimanual_field(T_right_base_in_left_base),
    )
