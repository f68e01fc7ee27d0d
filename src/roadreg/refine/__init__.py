"""Refinement of a camera pose on SE(3): photometric (direct alignment), line features or pooled views.

`refine` is the one entry point: it picks the method of the options and bounds how far any of them may move the
pose (RefineOptions.max_move_deg / max_move_m)."""
from roadreg.refine.options import REFINE_METHODS, RefineOptions
from roadreg.refine.report import Refinement
from roadreg.refine.solve import refine

__all__ = ["REFINE_METHODS", "RefineOptions", "Refinement", "refine"]
