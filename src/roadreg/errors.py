"""The one exception hierarchy of roadreg.

Every message names the file (when there is one), what was expected and what
was found, so that the CLI can print it on one line and exit with status 2.
"""
from __future__ import annotations

from pathlib import Path


class RoadregError(Exception):
    """Base of every error roadreg raises on purpose."""


class InputError(RoadregError):
    """A user-supplied file or value is unusable (CLI exit status 2)."""

    def __init__(self, message: str, path: str | Path | None = None):
        self.path = None if path is None else str(path)
        super().__init__(f"{self.path}: {message}" if self.path else message)


class FormatError(InputError):
    """A file's content does not match its declared format (bad magic, short read, ...)."""


class UnsupportedFormatError(InputError):
    """A file type or variant roadreg does not read."""


class CameraError(InputError):
    """Intrinsics are missing, malformed or inconsistent with an image."""


class PoseError(InputError):
    """A pose file or matrix is malformed or not a rigid transform."""


class DeviceError(RoadregError):
    """The requested compute device is not available."""


class ModelError(InputError):
    """A model file is missing or cannot be loaded (CLI exit status 2)."""
