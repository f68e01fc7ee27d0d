"""Neighbor rendering with the window read from shared memory: the CUDA fast path for a fixed radius.

Each block renders a BLOCK_Y x BLOCK_X patch of pixels. It loads the patch plus a
border as wide as the radius of the zero-bordered z-buffer image into shared memory
once, so the passes over every pixel's (2r+1)^2 window (minimum depth, moments,
shading) read shared memory instead of global memory. One kernel per radius up to
TILE_RADIUS, its window rows unrolled (kernels.neighbor.window_passes); same math as
kernels.neighbor's kernels, same NumPy twin (roadreg.kernels.reference.neighbor_render).
"""
import warp as wp

from roadreg.kernels.neighbor import PixelMaps, ShadeParams, window_passes

TILE_RADIUS = 4  # largest radius the tiled kernels serve
BLOCK_X = 32
BLOCK_Y = 8
BLOCK_THREADS = BLOCK_X * BLOCK_Y


def _tiled_kernel(radius: int) -> wp.Kernel:
    """The kernel for one radius; forward only, fast math (the CUDA path's exp, sqrt and divisions)."""
    min_depth, foreground, shade_and_store = window_passes(radius)
    tile_h, tile_w = BLOCK_Y + 2 * radius, BLOCK_X + 2 * radius

    @wp.kernel(name=f"neighbor_render_tiled_r{radius}", enable_backward=False, module="unique",
               module_options={"fast_math": True})
    def neighbor_render_tiled(
        padded_points: wp.array2d(dtype=wp.vec4),
        pad: int,
        pixel_index: wp.array2d(dtype=wp.int32),
        rays: wp.array2d(dtype=wp.vec3),
        sp: ShadeParams,
        maps: PixelMaps,
    ):
        by, bx, lane = wp.tid()
        tile = wp.tile_load(
            padded_points,
            shape=(tile_h, tile_w),
            offset=(by * BLOCK_Y + pad - radius, bx * BLOCK_X + pad - radius),
            storage="shared",
        )
        ly = lane // BLOCK_X
        lx = lane - ly * BLOCK_X
        y = by * BLOCK_Y + ly
        x = bx * BLOCK_X + lx
        if y >= pixel_index.shape[0] or x >= pixel_index.shape[1]:
            return
        cy = ly + radius
        cx = lx + radius
        ray = rays[y, x]
        win = foreground(tile, cy, cx, radius, min_depth(tile, cy, cx, radius), sp, ray)
        shade_and_store(tile, cy, cx, pixel_index, y, x, radius, win, ray, sp, maps)

    return neighbor_render_tiled


# Built at import, so that the window functions they add to kernels.neighbor exist before it is compiled.
TILED_KERNELS = {r: _tiled_kernel(r) for r in range(1, TILE_RADIUS + 1)}
