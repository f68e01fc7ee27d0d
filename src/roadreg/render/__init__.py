"""Neighbor rendering: photorealistic views with per-pixel 2D-3D correspondence."""
from roadreg.render.renderer import RenderOptions, Renderer, RenderResult

__all__ = ["RenderOptions", "RenderResult", "Renderer"]
