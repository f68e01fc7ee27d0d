"""Image files in and out, and the float gray every stage works on."""
import numpy as np
import pytest

from roadreg.errors import FormatError, InputError
from roadreg.io.images import full_scale, read_image, to_gray_float, write_image


def test_write_then_read_keeps_8_and_16_bit_images(tmp_path, rng):
    for dtype, top in ((np.uint8, 255), (np.uint16, 65535)):
        img = rng.integers(0, top + 1, (24, 32, 3)).astype(dtype)
        write_image(tmp_path / f"photo{top}.png", img)
        back = read_image(tmp_path / f"photo{top}.png")
        assert back.dtype == dtype and np.array_equal(back, img)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["photo255.png", "photo65535.png"]  # no temporaries left


def test_bad_image_files_are_named(tmp_path):
    with pytest.raises(InputError, match="missing.png: no such file"):
        read_image(tmp_path / "missing.png")
    (tmp_path / "truncated.png").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    with pytest.raises(FormatError, match="truncated.png: not an image OpenCV can decode"):
        read_image(tmp_path / "truncated.png")
    write_image(tmp_path / "kept.png", np.zeros((4, 4), np.uint8))
    with pytest.raises(InputError, match="kept.unknown: OpenCV could not write an image with extension '.unknown'"):
        write_image(tmp_path / "kept.unknown", np.zeros((4, 4), np.uint8))
    assert read_image(tmp_path / "kept.png").shape == (4, 4)


@pytest.mark.parametrize("image, expected", [
    (np.full((2, 3), 51, np.uint8), 0.2),
    (np.full((2, 3), 13107, np.uint16), 0.2),
    (np.full((2, 3), 1.5, np.float64), 1.0),  # floats are clipped to [0, 1]
    (np.full((2, 3), -0.5, np.float32), 0.0),
    (np.dstack([np.full((2, 3), 51, np.uint8)] * 3), 0.2),  # BGR gray stays gray
    (np.dstack([np.full((2, 3), 51, np.uint8)] * 3 + [np.zeros((2, 3), np.uint8)]), 0.2),  # BGRA: alpha ignored
])
def test_to_gray_float(image, expected):
    out = to_gray_float(image)
    assert out.shape == (2, 3) and out.dtype == np.float32
    assert np.allclose(out, expected, atol=1.0 / 255)


def test_float_images_over_0_255_keep_their_contrast():
    ramp = np.linspace(0, 255, 1000, dtype=np.float32).reshape(20, 50)
    np.testing.assert_allclose(to_gray_float(ramp), np.minimum(ramp / np.percentile(ramp, 99.9), 1), atol=1e-6)
    assert to_gray_float(ramp).max() == 1.0
    with_nan = np.full((2, 2), 0.5, np.float32)
    with_nan[0, 0] = np.nan
    assert to_gray_float(with_nan).tolist() == [[0.0, 0.5], [0.5, 0.5]]


def test_to_gray_float_weighs_colour_as_luma():
    blue, green, red = (np.zeros((1, 1, 3), np.uint8) for _ in range(3))
    blue[..., 0], green[..., 1], red[..., 2] = 255, 255, 255
    # ITU-R BT.601 weights of OpenCV's BGR -> gray: 0.114 B, 0.587 G, 0.299 R
    assert [round(float(to_gray_float(c)[0, 0]), 2) for c in (blue, green, red)] == [0.11, 0.59, 0.3]


def test_full_scale_raises_only_a_dim_white_point(rng):
    photo = rng.uniform(0.0, 1.0, (60, 80)).astype(np.float32)
    assert full_scale(photo) is not None and np.array_equal(full_scale(photo), photo)
    assert np.array_equal(full_scale(photo * 0.6), photo * 0.6)  # white point 0.6: left as it is
    twelve_bits = np.round(photo * 4095) / 65535
    out = full_scale(twelve_bits)
    assert np.percentile(out, 99.9) == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(out, np.minimum(photo / np.percentile(photo, 99.9), 1.0), atol=2 / 4095)
    assert np.array_equal(full_scale(np.zeros((4, 4), np.float32)), np.zeros((4, 4)))  # black stays black
