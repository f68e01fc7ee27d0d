"""Scattered-point image sampling: bilinear values, borders, channels, and more points than cv2.remap's
32767-px map side (the photometric refinement crashed at 60,000 samples before)."""
import cv2
import numpy as np

from roadreg.sampling import sample_at


def test_bilinear_samples_of_a_ramp_beyond_remap_map_size(rng):
    h, w = 50, 60
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    ramp = 0.3 * xx + 0.2 * yy  # bilinear interpolation reproduces a ramp exactly
    x = rng.uniform(0, w - 1, 70_000)
    y = rng.uniform(0, h - 1, 70_000)
    got = sample_at(ramp, x, y)
    assert got.shape == (70_000,)
    # remap's fixed-point weights (1/32 px) allow 0.5 / 32 here, 0.016
    np.testing.assert_allclose(got, 0.3 * x + 0.2 * y, atol=0.016)


def test_outside_positions_take_the_border_value_and_channels_are_kept(rng):
    img = rng.random((20, 30, 3)).astype(np.float32)
    got = sample_at(img, np.array([-5.0, 3.0, 40.0]), np.array([2.0, 4.0, 2.0]), border_value=np.nan)
    assert got.shape == (3, 3)
    assert np.isnan(got[[0, 2]]).all()
    np.testing.assert_allclose(got[1], img[4, 3], atol=1e-6)
    rep = sample_at(img[..., 0], np.array([-5.0]), np.array([4.0]), border=cv2.BORDER_REPLICATE)
    np.testing.assert_allclose(rep, img[4, 0, 0], atol=1e-6)
    assert sample_at(img, np.zeros(0), np.zeros(0)).shape == (0, 3)
