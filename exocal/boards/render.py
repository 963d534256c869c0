"""The printed board rendered into an image patch, as a camera would see it.

Each pixel integrates the print over its area: ``SUPERSAMPLE``^2 samples per pixel of a
texture area-filtered to the sample spacing (bilinear between texels). The samples' rays
are undistorted once (lens distortion is exact) and meet the board plane through the pose's
homography. A Gaussian lens blur acts on the finely sampled image before each pixel's area
average (:meth:`BoardRenderer.pixels`): a discrete Gaussian whose variance is exactly the one
asked for, so the fitted blur means what it says even well below a pixel, and the model changes
smoothly with it down to none. :meth:`BoardRenderer.gradient_samples` is the image gradient of
the print (chained through the texture's own slopes), for Jacobians. Used by
:mod:`exocal.photometric`.

``cv2.remap`` rounds sample positions to 1/32 texel (~1/100 px here): a dither that averages
out over the ~10^5 samples of a board, but it makes the model piecewise constant below that
scale (finite differences need steps above it).
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

from exocal import boards
from exocal.geometry.se3 import Array
from exocal.schema import BoardSpec

#: Samples per pixel along each axis (area integration of the print).
SUPERSAMPLE = 3
#: Print resolution of the reference texture [px per marker] before pre-filtering.
HI_MARKER_PX = 400


@lru_cache(maxsize=8)
def _hi_texture(spec_json: str) -> tuple[np.ndarray, float, int]:
    spec = BoardSpec.model_validate_json(spec_json)
    ppm = HI_MARKER_PX / spec.marker_length_m
    if spec.kind == "charuco" and spec.square_length_m is not None:
        # whole texels per chessboard square: the corners (the observations) sit exactly on texel edges
        ppm = round(HI_MARKER_PX * spec.square_length_m / spec.marker_length_m) / spec.square_length_m
    core = boards.board_image(spec, ppm)
    pad = round(0.5 * spec.marker_length_m * ppm)
    img = cv2.copyMakeBorder(core, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
    return img.astype(np.float32) / 255.0, ppm, pad


def board_texture(spec: BoardSpec, texel_m: float) -> tuple[np.ndarray, Array]:
    """The board print area-filtered to ``texel_m`` texels and the (3, 3) map board (x, y) [m] -> texel (u, v)."""
    hi, ppm, pad = _hi_texture(spec.model_dump_json())
    f = min(1.0, 1.0 / (texel_m * ppm))
    size = (max(round(hi.shape[1] * f), 8), max(round(hi.shape[0] * f), 8))
    tex = cv2.resize(hi, size, interpolation=cv2.INTER_AREA) if f < 1.0 else hi
    sx, sy = size[0] / hi.shape[1], size[1] / hi.shape[0]
    w_m, h_m = boards.extent_m(spec)
    # board x -> hi-res edge coordinate (x + w/2) ppm + pad; texel centres sit at integers
    A = np.array(
        [
            [ppm * sx, 0.0, (w_m / 2 * ppm + pad) * sx - 0.5],
            [0.0, -ppm * sy, (h_m / 2 * ppm + pad) * sy - 0.5],
            [0.0, 0.0, 1.0],
        ]
    )
    return tex, A


def homography(T_board_in_cam: Array) -> Array:
    """(3, 3) board plane (x, y, 1) -> normalised camera coordinates (up to scale)."""
    return np.column_stack([T_board_in_cam[:3, 0], T_board_in_cam[:3, 1], T_board_in_cam[:3, 3]])


def _on_plane(H_ray_to_board: np.ndarray, nx: np.ndarray, ny: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Board-plane (x, y) [m] where the rays ``(nx, ny)`` meet it, and 1 / w (the homogeneous scale), through
    the (3, 3) inverse of :func:`homography` (its dtype sets the arithmetic's)."""
    H = H_ray_to_board
    iw = 1.0 / (H[2, 0] * nx + H[2, 1] * ny + H[2, 2])
    return (H[0, 0] * nx + H[0, 1] * ny + H[0, 2]) * iw, (H[1, 0] * nx + H[1, 1] * ny + H[1, 2]) * iw, iw


class BoardRenderer:
    """Renders the board into a patch for a pose and blur; the sample grid is fixed."""

    def __init__(self, spec: BoardSpec, origin_px: tuple[int, int], shape: tuple[int, int], K: Array, dist: Array):
        h, w = shape
        s = SUPERSAMPLE
        o = (np.arange(s) + 0.5) / s - 0.5
        xs = origin_px[0] + np.arange(w)[:, None] + o[None, :]
        ys = origin_px[1] + np.arange(h)[:, None] + o[None, :]
        X, Y = np.meshgrid(xs.reshape(-1), ys.reshape(-1))  # (h s, w s)
        self.shape, self.spec = shape, spec
        norm = self._undistort(np.stack([X, Y], -1).reshape(-1, 2), K, dist).reshape(h * s, w * s, 2)
        # (h s, w s) normalised ray of every sample; float32 is ~1e-7 of the ray, far below a texel
        self.nx32 = np.ascontiguousarray(norm[..., 0], dtype=np.float32)
        self.ny32 = np.ascontiguousarray(norm[..., 1], dtype=np.float32)
        cx, cy = np.meshgrid(
            origin_px[0] + np.arange(w, dtype=np.float64), origin_px[1] + np.arange(h, dtype=np.float64)
        )
        centre = self._undistort(np.stack([cx, cy], -1).reshape(-1, 2), K, dist).reshape(h, w, 2)
        self.cx, self.cy = centre[..., 0], centre[..., 1]
        self.fx, self.fy = float(K[0, 0]), float(K[1, 1])
        self.tex: np.ndarray | None = None
        self.tex_du = self.tex_dv = np.zeros((1, 1), dtype=np.float32)
        self.A = np.eye(3)

    @staticmethod
    def _undistort(px: Array, K: Array, dist: Array) -> Array:
        if not np.any(dist):
            return (px - K[:2, 2]) / np.array([K[0, 0], K[1, 1]])
        out = cv2.undistortPoints(px.reshape(-1, 1, 2).astype(np.float64), K, dist)
        return np.asarray(out, dtype=np.float64).reshape(-1, 2)

    @staticmethod
    def board_xy(T_board_in_cam: Array, nx: Array, ny: Array) -> tuple[Array, Array]:
        """Board-plane (x, y) [m] seen along normalised camera coordinates ``(nx, ny)``."""
        bx, by, _ = _on_plane(np.linalg.inv(homography(T_board_in_cam)), nx, ny)
        return bx, by

    def _texture(self, T_board_in_cam: Array) -> np.ndarray:
        """The pre-filtered print (made on first use: texels one sample apart at the board's distance)."""
        if self.tex is None:
            px_per_m = self._px_per_m(T_board_in_cam)
            self.tex, self.A = board_texture(self.spec, 1.0 / (px_per_m * SUPERSAMPLE))
            # bilinear interpolation's own slopes: constant between texel centres, so centred half a texel over
            self.tex_du = np.ascontiguousarray(np.diff(self.tex, axis=1))
            self.tex_dv = np.ascontiguousarray(np.diff(self.tex, axis=0))
        return self.tex

    def _texel(self, bx: Array, by: Array) -> tuple[np.ndarray, np.ndarray]:
        u = (self.A[0, 0] * bx + self.A[0, 2]).astype(np.float32)
        v = (self.A[1, 1] * by + self.A[1, 2]).astype(np.float32)
        return u, v

    def _area(self, samples: np.ndarray) -> np.ndarray:
        """(h, w) pixel means of the (h s, w s) samples (INTER_AREA by an integer factor is the block mean)."""
        h, w = self.shape
        out = cv2.resize(np.asarray(samples, dtype=np.float32), (w, h), interpolation=cv2.INTER_AREA)
        return out.astype(np.float64)

    def pixels(self, samples: np.ndarray, blur_px: float) -> np.ndarray:
        """(h, w) what the camera records of (h s, w s) samples: a Gaussian lens blur of ``blur_px`` [px]
        on the (finely sampled) image, then each pixel's area average."""
        return self._area(blur_samples(samples, blur_px * SUPERSAMPLE))

    def samples(self, T_board_in_cam: Array) -> np.ndarray:
        """(h s, w s) float32 print (0 black .. 1 white) at every sample."""
        tex = self._texture(T_board_in_cam)
        bx, by, _ = _on_plane(np.linalg.inv(homography(T_board_in_cam)).astype(np.float32), self.nx32, self.ny32)
        u, v = self._texel(bx, by)
        return np.asarray(cv2.remap(tex, u, v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE))

    def gradient_samples(self, T_board_in_cam: Array) -> tuple[np.ndarray, np.ndarray]:
        """(h s, w s) derivatives of the print at every sample with respect to the normalised image
        coordinates (nx, ny) of the content: the texture's own slopes chained through normalised ray ->
        board plane -> texel. Through :meth:`pixels` (blur and derivative commute) and with :meth:`motion`
        they give the model's pose derivative, lens distortion included."""
        self._texture(T_board_in_cam)
        H = np.linalg.inv(homography(T_board_in_cam)).astype(np.float32)
        bx, by, iw = _on_plane(H, self.nx32, self.ny32)
        u, v = self._texel(bx, by)
        a, b = np.float32(self.A[0, 0]), np.float32(self.A[1, 1])
        gu = cv2.remap(self.tex_du, u - 0.5, v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE) * a  # d tex / d bx
        gv = cv2.remap(self.tex_dv, u, v - 0.5, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE) * b  # d tex / d by
        # d tex / d n through the homography: d b / d n = (H[:2, :2] - b H[2, :2]) / w
        g_nx = (gu * (H[0, 0] - bx * H[2, 0]) + gv * (H[1, 0] - by * H[2, 0])) * iw
        g_ny = (gu * (H[0, 1] - bx * H[2, 1]) + gv * (H[1, 1] - by * H[2, 1])) * iw
        return g_nx, g_ny

    def render(self, T_board_in_cam: Array, blur_px: float = 0.0) -> np.ndarray:
        """(h, w) the board as the camera records it (0 black .. 1 white)."""
        return self.pixels(self.samples(T_board_in_cam), blur_px)

    def _px_per_m(self, T_board_in_cam: Array) -> float:
        z = float(T_board_in_cam[2, 3])
        return max(0.5 * (self.fx + self.fy) / max(z, 1e-3), 1.0)

    def motion(self, T_board_in_cam: Array, cx: Array, cy: Array) -> tuple[Array, Array]:
        """(N, 6) d nx / d [rot local (rad), pos (m)] and the same for ny: how the normalised image
        coordinates of the board points seen along the rays ``(cx, cy)`` (N,) move with the pose."""
        bx, by = self.board_xy(T_board_in_cam, cx, cy)
        R, t = T_board_in_cam[:3, :3], T_board_in_cam[:3, 3]
        P = bx[:, None] * R[:, 0] + by[:, None] * R[:, 1] + t  # (N, 3)
        iz = 1.0 / P[:, 2]
        out = []
        for c in (0, 1):
            dq = np.zeros((len(bx), 3))  # d n / d P
            dq[:, c] = iz
            dq[:, 2] = -P[:, c] * iz**2
            M = dq @ R  # d n / d (board-frame displacement)
            # R (w x Xb) with Xb = (bx, by, 0): d/dwx = R (0, 0, by), d/dwy = R (0, 0, -bx), d/dwz = R (-by, bx, 0)
            rot = np.column_stack([M[:, 2] * by, -M[:, 2] * bx, -M[:, 0] * by + M[:, 1] * bx])
            out.append(np.column_stack([rot, dq]))
        return out[0], out[1]


@lru_cache(maxsize=256)
def _discrete_gaussian(variance_px2: float) -> np.ndarray:
    """1D kernel with exactly ``variance_px2`` (Lindeberg's discrete Gaussian, e^-t I_n(t)): smooth in the
    variance down to 0 (a sampled Gaussian has much less variance than asked below ~0.5 px, none below ~0.2)."""
    from scipy import special  # here only: scipy.special costs ~0.2 s of start-up, and only renders blur

    radius = int(np.ceil(4.0 * np.sqrt(variance_px2))) + 1
    k = special.ive(np.arange(-radius, radius + 1), variance_px2)
    return np.asarray(k / k.sum(), dtype=np.float32)


def blur_samples(samples: np.ndarray, sigma_samples: float) -> np.ndarray:
    """(n, m) samples blurred by a Gaussian of ``sigma_samples`` sample spacings (variance exactly sigma^2)."""
    if sigma_samples <= 0.0:
        return samples
    k = _discrete_gaussian(round(float(sigma_samples) ** 2, 12))
    return cv2.sepFilter2D(np.asarray(samples, dtype=np.float32), -1, k, k, borderType=cv2.BORDER_REPLICATE)
