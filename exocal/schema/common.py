"""Shared pieces of the schema: validated matrix/size/distortion types, the strict and lenient bases."""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    FiniteFloat,
)

from exocal.geometry import se3

#: Largest translation a pose in a file may have [m]: exocal calibrates lab-scale scenes.
MAX_TRANSLATION_M = 1000.0


def _check_matrix4(m: list[list[float]]) -> list[list[float]]:
    if len(m) != 4 or any(len(row) != 4 for row in m):
        raise ValueError("expected a 4x4 matrix (list of 4 rows of 4 numbers)")
    T = np.asarray(m, dtype=np.float64)
    if not np.all(np.isfinite(T)):
        raise ValueError("expected a rigid transform of finite numbers, got NaN or infinity")
    if not se3.is_rigid(T, tol=1e-4):
        raise ValueError("expected a rigid transform: orthonormal rotation, det +1, last row [0, 0, 0, 1]")
    t_m = float(np.abs(T[:3, 3]).max())  # max-abs, not the norm: a norm of 1e300 overflows
    if not t_m <= MAX_TRANSLATION_M:
        got = f"{t_m:.0f}" if t_m < 1e6 else f"{t_m:.3g}"
        raise ValueError(
            f"expected translations of at most {MAX_TRANSLATION_M:g} m (poses are in metres; millimetres given?), "
            f"got {got} m"
        )
    return m


def _check_matrix3(m: list[list[float]]) -> list[list[float]]:
    if len(m) != 3 or any(len(row) != 3 for row in m):
        raise ValueError("expected a 3x3 camera matrix")
    K = np.asarray(m, dtype=np.float64)
    if not (K[0, 0] > 0 and K[1, 1] > 0 and np.allclose(K[2], [0, 0, 1]) and K[1, 0] == 0):
        raise ValueError("expected K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0")
    return m


def _check_dist(d: list[float]) -> list[float]:
    if len(d) not in (4, 5, 8, 12, 14):
        raise ValueError(f"expected 4, 5, 8, 12 or 14 OpenCV distortion coefficients, got {len(d)}")
    return d


def _check_size(s: tuple[int, int]) -> tuple[int, int]:
    if s[0] <= 0 or s[1] <= 0:
        raise ValueError("expected [width, height] in pixels, both > 0")
    return s


Matrix4 = Annotated[list[list[float]], AfterValidator(_check_matrix4)]


Matrix3 = Annotated[list[list[float]], AfterValidator(_check_matrix3)]


DistCoeffs = Annotated[list[FiniteFloat], AfterValidator(_check_dist)]


ImageSize = Annotated[tuple[int, int], AfterValidator(_check_size)]


Mode = Literal["eye_to_hand", "eye_in_hand"]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Lenient(BaseModel):
    model_config = ConfigDict(extra="ignore")
