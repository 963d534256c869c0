"""Camera-like degradation of clean renders: optical blur then additive sensor noise."""

from __future__ import annotations

from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor

import cv2
import numpy as np


def add_sensor_noise(
    image_bgr: np.ndarray, rng: np.random.Generator, sigma_dn: float = 2.0, blur_sigma_px: float = 0.5
) -> np.ndarray:
    """(H, W, 3) uint8 image blurred by a Gaussian of ``blur_sigma_px`` [px], plus Gaussian noise of
    ``sigma_dn`` [digital numbers, 0-255], rounded and clipped to uint8. Zero for either skips that step.

    The noise is ``rng.normal(0, sigma_dn)`` per pixel and channel (the same ``rng`` gives the same
    image), as float32 added to the uint8 frame in one rounding, saturating OpenCV pass (no float copy
    of the frame). The draw stays float64: a float32 draw (``standard_normal(dtype=float32)``, 30 %
    faster here) has the same statistics but other images for a seed (docs/benchmarks.md).
    """
    check_levels(sigma_dn, blur_sigma_px)
    noise = sensor_noise(rng, np.shape(image_bgr), sigma_dn) if sigma_dn > 0 else None
    return apply_sensor_noise(image_bgr, noise, blur_sigma_px)


def sensor_noise(rng: np.random.Generator, shape: tuple[int, ...], sigma_dn: float) -> np.ndarray:
    """(shape) float32 [DN]: the noise :func:`add_sensor_noise` adds, drawn from ``rng``.

    ``rng.normal(0, sigma)``'s values exactly (it is 0 + sigma * a standard normal) without its per-value
    call (~10 % less CPU), rounded to float32 like ``.astype``.
    """
    return np.multiply(rng.standard_normal(size=shape), sigma_dn, dtype=np.float64).astype(np.float32)


def apply_sensor_noise(image_bgr: np.ndarray, noise: np.ndarray | None, blur_sigma_px: float = 0.5) -> np.ndarray:
    """:func:`add_sensor_noise` with its noise drawn already (``noise`` (H, W, 3) float32 [DN], None: none)."""
    check_levels(0.0, blur_sigma_px)
    out = np.asarray(image_bgr)
    if blur_sigma_px > 0:
        out = cv2.GaussianBlur(out, (0, 0), sigmaX=blur_sigma_px, sigmaY=blur_sigma_px)
    if noise is not None:
        if noise.shape != out.shape:
            raise ValueError(f"noise: expected the image's shape {out.shape}, got {noise.shape}")
        # float32(out) + noise rounded half to even and saturated to 0..255: np.clip(np.rint(...)) exactly
        out = cv2.add(out, noise, dtype=cv2.CV_8U)
    return np.asarray(out, dtype=np.uint8)


class NoiseDraws:
    """The :func:`sensor_noise` of ``n`` frames of one ``shape``, drawn from ``rng`` in frame order on a
    thread, up to ``ahead`` frames before they are taken (each (H, W, 3) float32: 25 MB at 1080p).

    A capture starts it before its scene is built, so the draws (the slowest step of a noisy frame) run
    beside the single-threaded set-up; :meth:`take` returns frame 0, 1, ... (None when ``sigma_dn`` is 0).
    ``rng`` must not be used elsewhere until :meth:`close`.
    """

    def __init__(
        self, rng: np.random.Generator, shape: tuple[int, ...], sigma_dn: float, n: int, ahead: int = 6
    ) -> None:
        check_levels(sigma_dn, 0.0)
        self.shape, self.sigma_dn = tuple(shape), float(sigma_dn)
        self._rng, self._left, self._ahead = rng, int(n) if sigma_dn > 0 else 0, max(1, int(ahead))
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sim-noise")
        self._queue: deque[Future[np.ndarray]] = deque()
        self._fill()

    def _fill(self) -> None:
        while self._left > 0 and len(self._queue) < self._ahead:
            self._queue.append(self._pool.submit(sensor_noise, self._rng, self.shape, self.sigma_dn))
            self._left -= 1

    def take(self) -> np.ndarray | None:
        """The next frame's noise (waits for its draw); None without noise. Call from one thread."""
        if self.sigma_dn == 0:
            return None
        if not self._queue:
            raise ValueError("NoiseDraws: all frames' noise was taken already")
        noise = self._queue.popleft().result()
        self._fill()
        return noise

    def close(self) -> None:
        """Stop drawing (draws not started are dropped) and wait for the thread."""
        for f in self._queue:
            f.cancel()
        self._queue.clear()
        self._left = 0
        self._pool.shutdown(wait=True)

    def __enter__(self) -> NoiseDraws:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


def check_levels(sigma_dn: float, blur_sigma_px: float) -> None:
    """ValueError unless the sensor noise [DN] and the blur [px] are both >= 0."""
    if sigma_dn < 0 or blur_sigma_px < 0:
        raise ValueError(f"sigma_dn and blur_sigma_px must be >= 0, got {sigma_dn}, {blur_sigma_px}")
