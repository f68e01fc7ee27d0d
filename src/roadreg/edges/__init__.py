"""Edges alike on photos and rendered views, the photo's edge lookup field, and 3D edge samples."""
from roadreg.edges.detect import EDGE_METHODS, edge_mask, edges_and_gradient, line_segments
from roadreg.edges.field import EdgeField, edge_normals
from roadreg.edges.lift import sample_edges, view_edges

__all__ = ["EDGE_METHODS", "EdgeField", "edge_mask", "edge_normals", "edges_and_gradient", "line_segments",
           "sample_edges", "view_edges"]
