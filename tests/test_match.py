"""Matchers: geometric consistency on a warped image, determinism, and clear errors for bad models."""
import cv2
import numpy as np
import pytest

from roadreg.errors import InputError, ModelError
from roadreg.match import make_matcher, mutual_nearest
from roadreg.match.aliked_lightglue import AlikedLightGlueMatcher, assignment_matches
from roadreg.match.sift import SiftMatcher
from roadreg.match.xfeat import XFeatMatcher
from roadreg.synth import SynthOptions, generate_scene


@pytest.fixture(scope="module")
def photo():
    s = generate_scene("intersection", 5, SynthOptions(width=640, height=360, points=20_000))
    return cv2.cvtColor(s.image_bgr, cv2.COLOR_BGR2GRAY).astype(np.float32) / 255.0


@pytest.mark.parametrize("name", ["xfeat", "aliked-lightglue", "sift"])
def test_matches_follow_a_known_homography(photo, name):
    h, w = photo.shape
    H = cv2.getRotationMatrix2D((w / 2, h / 2), 8.0, 0.9)
    H = np.vstack([H, [0, 0, 1]])
    H[2, :2] = [2e-5, -1e-5]  # a little perspective
    warped = cv2.warpPerspective(photo, H, (w, h))
    matcher = make_matcher(name)
    f0, f1 = matcher.features(photo), matcher.features(warped)
    m = matcher.match(f0, f1)
    p = np.c_[f0.keypoints_px[m.idx0], np.ones(len(m))] @ H.T
    err = np.linalg.norm(p[:, :2] / p[:, 2:] - f1.keypoints_px[m.idx1], axis=1)
    assert len(m) >= 100
    assert np.mean(err < 3.0) > 0.8  # measured 0.9-0.97 (xfeat, sift), 0.99 (aliked-lightglue)
    assert np.allclose(np.linalg.norm(f0.descriptors, axis=1), 1.0, atol=1e-5)
    inside = (f0.keypoints_px >= -0.5).all(1) & (f0.keypoints_px[:, 0] <= w - 0.5) & (f0.keypoints_px[:, 1] <= h - 0.5)
    assert inside.all()


def test_xfeat_is_deterministic_and_respects_the_mask(photo):
    m = XFeatMatcher()
    a, b = m.features(photo), m.features(photo)
    assert np.array_equal(a.keypoints_px, b.keypoints_px) and np.array_equal(a.descriptors, b.descriptors)
    mask = np.zeros(photo.shape, bool)
    mask[:, : photo.shape[1] // 2] = True
    left = m.features(photo, mask)
    assert 0 < len(left) < len(a) and (left.keypoints_px[:, 0] < photo.shape[1] / 2).all()
    # a blank view (a render that shows nothing) has no keypoints, and matching it finds nothing
    none = m.features(np.full(photo.shape, 0.5, np.float32))
    assert len(none) == 0 and none.descriptors.shape == (0, a.descriptors.shape[1])
    assert len(m.match(a, none)) == 0


def test_mutual_nearest_and_ratio():
    d0 = np.eye(4, dtype=np.float32)
    d1 = np.array([[0.9, 0.1, 0, 0], [0, 0, 1, 0], [0.6, 0.8, 0, 0]], np.float32)
    d1 /= np.linalg.norm(d1, axis=1, keepdims=True)
    m = mutual_nearest(d0, d1)
    assert list(zip(m.idx0, m.idx1)) == [(0, 0), (1, 2), (2, 1)]
    strict = mutual_nearest(d0, d1, min_similarity=0.85)
    assert list(zip(strict.idx0, strict.idx1)) == [(0, 0), (2, 1)]


def test_aliked_ignores_its_padding_and_respects_the_mask(photo):
    """A 16:9 photo is padded to ALIKED's 4:3 input: no keypoint may come from the padding, and the scale
    back to the photo's pixels must be right (a keypoint sits on the same photo content at two sizes)."""
    m = AlikedLightGlueMatcher()
    h, w = photo.shape
    full = m.features(photo)
    assert 300 < len(full) <= 1024 and full.image_size == (w, h)
    assert (full.keypoints_px[:, 1] < h - 0.5).all() and (full.keypoints_px[:, 0] < w - 0.5).all()
    big = cv2.resize(photo, (2 * w, 2 * h), interpolation=cv2.INTER_LINEAR)
    f_big = m.features(big)
    d = np.linalg.norm((full.keypoints_px[:, None] + 0.5) * 2 - 0.5 - f_big.keypoints_px[None], axis=2).min(axis=1)
    assert np.median(d) < 0.5  # px at the doubled size
    mask = np.zeros(photo.shape, bool)
    mask[:, : w // 2] = True
    left = m.features(photo, mask)
    assert 0 < len(left) < len(full) and (left.keypoints_px[:, 0] < w / 2).all()


def test_assignment_matches_are_mutual_and_thresholded():
    p = np.full((4, 4), 1e-4)  # 3 x 3 pairs plus the unmatched row and column
    p[0, 1], p[1, 0], p[2, 0] = 0.9, 0.8, 0.05  # keypoint 2 also prefers 0, which prefers keypoint 1
    m = assignment_matches(np.log(p), 0.1)
    assert list(zip(m.idx0, m.idx1)) == [(0, 1), (1, 0)]
    assert np.allclose(m.similarity, [0.9, 0.8])


def test_bad_model_files_are_named(tmp_path):
    junk = tmp_path / "xfeat.onnx"
    junk.write_bytes(b"not a model at all")
    with pytest.raises(ModelError, match=r"xfeat\.onnx: not a loadable ONNX model"):
        XFeatMatcher(model_path=junk)
    with pytest.raises(ModelError, match="model file not found"):
        XFeatMatcher(model_path=tmp_path / "missing.onnx")
    with pytest.raises(ModelError, match=r"aliked\.onnx: not a loadable ONNX model"):
        AlikedLightGlueMatcher(detector_path=junk.rename(tmp_path / "aliked.onnx"))
    xfeat = XFeatMatcher().model_path
    with pytest.raises(ModelError, match=r"expected an input 'kpts0'"):
        AlikedLightGlueMatcher(matcher_path=xfeat)  # a real model, but not LightGlue


def test_auto_falls_back_to_aliked_then_sift(monkeypatch, tmp_path):
    import roadreg.match.aliked_lightglue as al
    import roadreg.match.xfeat as xf

    def gone(self):
        raise ModelError("gone", tmp_path)

    monkeypatch.setattr(xf.XFeatMatcher, "__init__", gone)
    assert isinstance(make_matcher("auto"), AlikedLightGlueMatcher)
    monkeypatch.setattr(al.AlikedLightGlueMatcher, "__init__", gone)
    assert isinstance(make_matcher("auto"), SiftMatcher)
    with pytest.raises(ModelError):
        make_matcher("xfeat")


def test_matcher_names():
    with pytest.raises(InputError, match="unknown matcher 'orb'"):
        make_matcher("orb")
    assert isinstance(make_matcher("auto"), XFeatMatcher)
