"""Neighbor rendering with the window read from shared memory: the CUDA fast path for a fixed radius.

Each block renders a BLOCK_Y x BLOCK_X patch of pixels. It loads the patch plus a
TILE_RADIUS border of the zero-bordered z-buffer image into shared memory once, so
the passes over every pixel's (2r+1)^2 window (minimum depth, moments, shading) read
shared memory instead of global memory. The window functions are kernels.neighbor's,
given the tile instead of the global image; same NumPy twin
(roadreg.kernels.reference.neighbor_render).
"""
import warp as wp

from roadreg.kernels.neighbor import (
    NO_DEPTH, PixelMaps, ShadeParams, Window, foreground, shade_and_store, window_min_depth,
)

# Forward only (no gradients are taken); fast math: the CUDA path's exp, sqrt and divisions.
wp.set_module_options({"enable_backward": False, "fast_math": True})

_RADIUS, _BX, _BY = 4, 32, 8
TILE_RADIUS = wp.constant(_RADIUS)  # largest radius the tiled kernel serves
BLOCK_X = wp.constant(_BX)
BLOCK_Y = wp.constant(_BY)
TILE_H = wp.constant(_BY + 2 * _RADIUS)
TILE_W = wp.constant(_BX + 2 * _RADIUS)
BLOCK_THREADS = _BX * _BY


@wp.kernel
def neighbor_render_tiled(
    padded_points: wp.array2d(dtype=wp.vec4),
    pad: int,
    pixel_index: wp.array2d(dtype=wp.int32),
    rays: wp.array2d(dtype=wp.vec3),
    radius: int,
    sp: ShadeParams,
    maps: PixelMaps,
):
    by, bx, lane = wp.tid()
    tile = wp.tile_load(
        padded_points,
        shape=(TILE_H, TILE_W),
        offset=(by * BLOCK_Y + pad - TILE_RADIUS, bx * BLOCK_X + pad - TILE_RADIUS),
        storage="shared",
    )
    ly = lane // BLOCK_X
    lx = lane - ly * BLOCK_X
    y = by * BLOCK_Y + ly
    x = bx * BLOCK_X + lx
    if y >= pixel_index.shape[0] or x >= pixel_index.shape[1]:
        return
    cy = ly + TILE_RADIUS
    cx = lx + TILE_RADIUS
    ray = rays[y, x]
    dmin = window_min_depth(tile, cy, cx, radius)
    win = Window()
    win.dmin = dmin
    if dmin < NO_DEPTH:
        win = foreground(tile, cy, cx, radius, dmin, sp, ray)
    shade_and_store(tile, cy, cx, pixel_index, y, x, radius, win, ray, sp, maps)
