"""roadreg: register roadside camera images to prior point clouds."""
from __future__ import annotations

import logging
from importlib.metadata import PackageNotFoundError, version

from roadreg.camera import Camera
from roadreg.cloud import PointCloud
from roadreg.errors import RoadregError
from roadreg.pose import Pose

try:
    __version__ = version("roadreg")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"

logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = ["Camera", "PointCloud", "Pose", "RoadregError", "__version__"]
