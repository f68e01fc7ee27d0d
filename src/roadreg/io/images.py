"""Image files in and out (OpenCV), with the camera-size check."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from roadreg.errors import FormatError, InputError
from roadreg.io.atomic import atomic_path


def read_image(path: str | Path, gray: bool = False) -> np.ndarray:
    """uint8/uint16 image as stored (BGR for colour) or, with gray=True, one channel."""
    path = Path(path)
    if not path.is_file():
        raise InputError("no such file", path)
    flags = cv2.IMREAD_GRAYSCALE if gray else cv2.IMREAD_UNCHANGED
    image = cv2.imread(str(path), flags)
    if image is None or image.size == 0:
        raise FormatError("not an image OpenCV can decode (corrupt, truncated or unknown type)", path)
    return image


def check_image_path(path: str | Path) -> None:
    """InputError unless OpenCV has a writer for the extension of `path`: checked before any work."""
    if not cv2.haveImageWriter(str(path)):
        raise InputError(f"OpenCV could not write an image with extension {Path(path).suffix!r}", path)


def write_image(path: str | Path, image: np.ndarray) -> None:
    """Write an image (format by extension), atomically."""
    path = Path(path)
    check_image_path(path)
    with atomic_path(path) as tmp:
        try:
            written = cv2.imwrite(str(tmp), image)
        except cv2.error:  # an image the format cannot hold (e.g. 16 bits as JPEG)
            written = False
        if not written:
            raise InputError(f"OpenCV could not write this {image.dtype} image as {path.suffix!r}", path)


def to_gray_float(image: np.ndarray) -> np.ndarray:
    """(H, W) float32 in [0, 1] from a uint8/uint16/float image, gray or BGR(A). Floats are read as [0, 1] unless
    their white point (99.9th percentile) lies above 1; non-finite values become 0."""
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY if image.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
    if image.dtype == np.uint8:
        return image.astype(np.float32) / 255.0
    if image.dtype == np.uint16:
        return image.astype(np.float32) / 65535.0
    gray = np.nan_to_num(image.astype(np.float32), nan=0.0, posinf=0.0, neginf=0.0)
    if gray.size and gray.max() > 1.0:  # a float image over 0-255, or a high dynamic range: its white point is 1
        gray = gray / max(float(np.percentile(gray, 99.9)), 1.0)
    return np.clip(gray, 0.0, 1.0)


def full_scale(gray: np.ndarray, white_pct: float = 99.9, dim: float = 0.5) -> np.ndarray:
    """(H, W) float32 gray in [0, 1] with its white point (the white_pct percentile) raised to 1 when it lies below
    `dim`: 12-bit data in a 16-bit file, or a frame exposed far too dark. Brighter photos come back unchanged.

    The contrast floors of the local normalisations are absolute: a 12-bit photo read over 16 bits drove the
    photometric refinement of a synthetic scene off its basin (benchmarks/RESULTS.md, stop 34)."""
    gray = np.asarray(gray, np.float32)
    white = float(np.percentile(gray, white_pct)) if gray.size else 1.0
    if white >= dim or white <= 0.0:
        return gray
    return np.clip(gray / white, 0.0, 1.0)
