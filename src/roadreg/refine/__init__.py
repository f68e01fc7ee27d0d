"""Refinement of a camera pose on SE(3): photometric (direct alignment), line features or pooled views."""
from roadreg.refine.options import REFINE_METHODS, RefineOptions
from roadreg.refine.report import Refinement
from roadreg.refine.edges import refine_edges
from roadreg.refine.solve import refine

__all__ = ["REFINE_METHODS", "RefineOptions", "Refinement", "refine", "refine_edges"]
