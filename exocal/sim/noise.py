"""Camera-like degradation of clean renders: optical blur then additive sensor noise."""

from __future__ import annotations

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
    if sigma_dn < 0 or blur_sigma_px < 0:
        raise ValueError(f"sigma_dn and blur_sigma_px must be >= 0, got {sigma_dn}, {blur_sigma_px}")
    out = np.asarray(image_bgr)
    if blur_sigma_px > 0:
        out = cv2.GaussianBlur(out, (0, 0), sigmaX=blur_sigma_px, sigmaY=blur_sigma_px)
    if sigma_dn > 0:
        # rng.normal(0, sigma)'s draw exactly (it is 0 + sigma * standard normal), without its per-value
        # call: the same values in the same order, ~10 % less CPU; rounded to float32 like .astype
        noise = np.multiply(rng.standard_normal(size=out.shape), sigma_dn, dtype=np.float64)
        noise = noise.astype(np.float32)  # (H, W, 3) [DN]
        # float32(out) + noise rounded half to even and saturated to 0..255: np.clip(np.rint(...)) exactly
        out = cv2.add(out, noise, dtype=cv2.CV_8U)
    return np.asarray(out, dtype=np.uint8)
