"""Neighbor rendering with the window read from shared memory: the CUDA fast path for a fixed radius.

Each block renders a BLOCK_Y x BLOCK_X patch of pixels. It loads the patch plus a
TILE_RADIUS border of the resolved z-buffer into shared memory once, so the passes
over every pixel's (2r+1)^2 window (minimum depth, moments, shading) read shared
memory instead of global memory. The z-buffer image must carry a TILE_RADIUS
zero border on every side (the renderer allocates it padded and gives the other
kernels the interior view). The math is kernels.neighbor's: same functions, same
NumPy twin (roadreg.kernels.reference.neighbor_render).
"""
import warp as wp

# Forward only (no gradients are taken); fast math: the CUDA path's exp, sqrt and divisions.
wp.set_module_options({"enable_backward": False, "fast_math": True})

from roadreg.kernels.neighbor import NO_DEPTH, Window, pixel_value, store_empty, store_pixel, surface_hit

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
    pixel_index: wp.array2d(dtype=wp.int32),
    rays: wp.array2d(dtype=wp.vec3),
    R: wp.mat33,
    t: wp.vec3,
    up_cam: wp.vec3,
    radius: int,
    xi: float,
    mode: int,
    depth_ref: float,
    gray: wp.array2d(dtype=float),
    depth: wp.array2d(dtype=float),
    xyz_local: wp.array2d(dtype=wp.vec3),
    normal_cam: wp.array2d(dtype=wp.vec3),
    source: wp.array2d(dtype=wp.int32),
    count: wp.array2d(dtype=wp.int32),
):
    by, bx, lane = wp.tid()
    tile = wp.tile_load(
        padded_points,
        shape=(TILE_H, TILE_W),
        offset=(by * BLOCK_Y, bx * BLOCK_X),
        storage="shared",
    )
    ly = lane // BLOCK_X
    lx = lane - ly * BLOCK_X
    y = by * BLOCK_Y + ly
    x = bx * BLOCK_X + lx
    h = pixel_index.shape[0]
    w = pixel_index.shape[1]
    if y >= h or x >= w:
        return
    cy = ly + TILE_RADIUS
    cx = lx + TILE_RADIUS
    # Out-of-image neighbours are the zero border: z = 0 reads as empty, as in the SIMT kernel.
    dmin = float(NO_DEPTH)
    for dy in range(-radius, radius + 1):
        for dx in range(-radius, radius + 1):
            z = tile[cy + dy, cx + dx][2]
            if z > 0.0:
                dmin = wp.min(dmin, z)
    if dmin >= NO_DEPTH:
        store_empty(y, x, gray, depth, xyz_local, normal_cam, source, count)
        return
    ray = rays[y, x]
    win = Window()
    win.dmin = dmin
    win.ref = ray * (dmin / ray[2])
    n = float(0.0)
    s = wp.vec3(0.0)
    S = wp.mat33(0.0)
    for dy in range(-radius, radius + 1):
        for dx in range(-radius, radius + 1):
            pv = tile[cy + dy, cx + dx]
            if pv[2] > 0.0 and pv[2] - dmin <= xi:
                q = wp.vec3(pv[0], pv[1], pv[2]) - win.ref
                n += 1.0
                s += q
                S += wp.outer(q, q)
    win.n = n
    win.s = s
    win.S = S
    hit = surface_hit(win, ray, xi)
    sw = float(0.0)
    sv = float(0.0)
    best = float(1.0e30)
    best_dy = int(0)
    best_dx = int(0)
    for dy in range(-radius, radius + 1):
        for dx in range(-radius, radius + 1):
            pv = tile[cy + dy, cx + dx]
            if pv[2] > 0.0 and pv[2] - dmin <= xi:
                dist = wp.length(wp.vec3(pv[0], pv[1], pv[2]) - hit.P)
                wgt = (xi + dmin - pv[2]) * wp.exp(-dist)
                sw += wgt
                sv += wgt * pv[3]
                if dist < best:
                    best = dist
                    best_dy = dy
                    best_dx = dx
    store_pixel(y, x, pixel_value(mode, sw, sv, hit, ray, up_cam, depth_ref), hit, R, t,
                pixel_index[y + best_dy, x + best_dx], n, gray, depth, xyz_local, normal_cam, source, count)
