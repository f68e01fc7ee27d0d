"""Line-feature refinement of a camera pose on SE(3)."""
from roadreg.refine.options import RefineOptions
from roadreg.refine.solve import Refinement, refine

__all__ = ["RefineOptions", "Refinement", "refine"]
