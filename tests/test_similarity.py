"""Local NCC between a render and a photo, and the same with the photo displaced."""
import cv2
import numpy as np
import pytest

from roadreg.similarity import local_ncc, local_ncc_shifted


@pytest.fixture
def texture() -> np.ndarray:
    """(160, 200) float32 smooth random texture in [0, 1]."""
    noise = np.random.default_rng(3).uniform(0, 1, (160, 200)).astype(np.float32)
    t = cv2.GaussianBlur(noise, (0, 0), 2.0)
    return (t - t.min()) / (t.max() - t.min())


def test_the_photo_displaced_by_the_views_own_offset_scores_best(texture):
    dx, dy = 5, -3
    photo = texture
    render = np.zeros_like(photo)
    render[3:, :-5] = photo[:-3, 5:]  # render (x, y) shows photo (x + 5, y - 3)
    valid = np.zeros(photo.shape, bool)
    valid[3:, :-5] = True
    shifts = [(0, 0), (dx, dy), (-dx, -dy), (12, 0)]
    scores = local_ncc_shifted(render, photo, valid, shifts)
    assert scores[0] == local_ncc(render, photo, valid)  # no shift: local_ncc itself
    assert scores[1] > 0.98  # the same pixels; windows at the border see the fill, not the photo (0.994)
    assert max(scores[0], scores[2], scores[3]) < 0.5
    # a render masked everywhere but a few pixels scores nothing at any shift
    few = np.zeros_like(valid)
    few[50:53, 50:53] = True
    assert np.all(local_ncc_shifted(render, photo, few, shifts) == 0.0)


def test_a_shift_past_the_image_scores_nothing(texture):
    valid = np.ones(texture.shape, bool)
    assert local_ncc_shifted(texture, texture, valid, [(0, 0), (200, 0), (0, -170)]).tolist() == [
        pytest.approx(1.0, abs=1e-6), 0.0, 0.0]
    with pytest.raises(ValueError, match="shapes differ"):
        local_ncc_shifted(texture, texture[1:], valid, [(0, 0)])
