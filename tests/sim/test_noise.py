"""NoiseDraws: the frames' sensor noise drawn on a thread ahead of use, in the generator's order."""

from __future__ import annotations

import numpy as np
import pytest

from exocal.sim.noise import NoiseDraws, apply_sensor_noise, sensor_noise

SHAPE = (30, 40, 3)


def test_draws_are_rng_normal_in_frame_order():
    rng = np.random.default_rng(5)
    with NoiseDraws(rng, SHAPE, 2.5, 5, ahead=2) as draws:
        got = [draws.take() for _ in range(5)]
        with pytest.raises(ValueError, match="taken already"):
            draws.take()
    ref = np.random.default_rng(5)
    for g in got:
        want = ref.normal(0.0, 2.5, size=SHAPE).astype(np.float32)
        assert g is not None and g.dtype == np.float32
        np.testing.assert_array_equal(g, want)
    assert rng.random() == ref.random()  # exactly five frames drawn


def test_no_noise_and_an_early_close():
    with NoiseDraws(np.random.default_rng(0), SHAPE, 0.0, 3) as none:
        assert none.take() is None and none.take() is None
    draws = NoiseDraws(np.random.default_rng(0), SHAPE, 1.0, 100, ahead=3)
    assert draws.take() is not None
    draws.close()  # the draws not started are dropped; the thread ends
    with pytest.raises(ValueError, match=">= 0"):
        NoiseDraws(np.random.default_rng(0), SHAPE, -1.0, 3)


def test_apply_adds_a_drawn_noise_of_the_image_shape():
    img = np.full(SHAPE, 100, dtype=np.uint8)
    noise = sensor_noise(np.random.default_rng(1), SHAPE, 2.0)
    np.testing.assert_array_equal(apply_sensor_noise(img, noise, 0.0), np.clip(np.rint(100 + noise), 0, 255))
    np.testing.assert_array_equal(apply_sensor_noise(img, None, 0.0), img)
    with pytest.raises(ValueError, match="the image's shape"):
        apply_sensor_noise(img, noise[:10], 0.0)
