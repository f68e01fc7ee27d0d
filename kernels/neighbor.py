"""Neighbor rendering per pixel: foreground filter, plane fit, ray-plane intersection, IDW shading.

Inputs are the resolved z-buffer (camera-frame point and value per pixel) and the
window minimum of depth. The per-point steps (add_moments, add_shading) hold the math;
`window_passes` loops them over a pixel's window for a run-time radius (these kernels,
which on the CPU visit only a row's occupied pixels: `ZImage`) or a compile-time one
(kernels.neighbor_tiled). NumPy twins: roadreg.kernels.reference.neighbor_render and
occupied_runs.
"""
from typing import Any

import warp as wp

# Forward only: no gradients are taken, and skipping the adjoint halves compile time.
wp.set_module_options({"enable_backward": False})

SHADE_VALUES = wp.constant(0)  # inverse-distance-weighted point values (gray from RGB, intensity)
SHADE_HEADLIGHT = wp.constant(1)  # Lambert with the light at the camera: |n . ray|
SHADE_SKY = wp.constant(2)  # Lambert with the light overhead: |n . up|
SHADE_DEPTH = wp.constant(3)  # inverse depth, scaled by depth_ref / d
NO_DEPTH = wp.constant(1.0e30)
POSITIVE = wp.constant(0x7FFFFFFF)  # see the window functions
NO_COLUMN = wp.constant(0x7FFFFFFF)  # occupied_runs: no occupied pixel further along the row
MAX_RADIUS = 32  # the widest window served; the padded z-buffer image carries a border this wide


@wp.kernel
def window_min_rows(pixel_points: wp.array2d(dtype=wp.vec4), radius: int, out: wp.array2d(dtype=float), row0: int):
    """Minimum camera depth over [x - r, x + r] of each row (NO_DEPTH where empty); the launch covers the
    rows from row0, as for every per-pixel kernel here."""
    band_y, x = wp.tid()
    y = band_y + row0
    w = pixel_points.shape[1]
    best = float(NO_DEPTH)
    for dx in range(-radius, radius + 1):
        xx = x + dx
        if xx >= 0 and xx < w:
            z = pixel_points[y, xx][2]
            if z > 0.0:
                best = wp.min(best, z)
    out[y, x] = best


@wp.kernel
def window_min_cols(rows: wp.array2d(dtype=float), radius: int, out: wp.array2d(dtype=float), row0: int):
    """Minimum over [y - r, y + r] of the row minima: the (2r+1)^2 window minimum."""
    band_y, x = wp.tid()
    y = band_y + row0
    h = rows.shape[0]
    best = float(NO_DEPTH)
    for dy in range(-radius, radius + 1):
        yy = y + dy
        if yy >= 0 and yy < h:
            best = wp.min(best, rows[yy, x])
    out[y, x] = best


@wp.kernel
def front_rows(
    pixel_points: wp.array2d(dtype=wp.vec4),
    depth_min_wide: wp.array2d(dtype=float),
    xi: float,
    radius: int,
    out: wp.array2d(dtype=wp.int32),
    row0: int,
):
    """Front-layer pixels in [x - r, x + r] of each row: occupied, and within xi of their own wide-window
    minimum depth. Counting only the front layer measures the density of the nearest surface, so a
    dense background seen through a sparse foreground does not shrink the radius."""
    band_y, x = wp.tid()
    y = band_y + row0
    w = pixel_points.shape[1]
    n = int(0)
    for dx in range(-radius, radius + 1):
        xx = x + dx
        if xx >= 0 and xx < w:
            z = pixel_points[y, xx][2]
            if z > 0.0 and z - depth_min_wide[y, xx] <= xi:
                n += 1
    out[y, x] = n


@wp.kernel
def adaptive_radius(
    rows: wp.array2d(dtype=wp.int32),
    radius: int,
    target: float,
    min_radius: int,
    out: wp.array2d(dtype=wp.int32),
    row0: int,
):
    """Per-pixel neighbour radius from the front-layer fill f of the (2R+1)^2 window (column sums of
    `front_rows`): the smallest r with (2r+1)^2 f >= target, clamped to [min_radius, R]."""
    band_y, x = wp.tid()
    y = band_y + row0
    h = rows.shape[0]
    w = rows.shape[1]
    n = int(0)
    for dy in range(-radius, radius + 1):
        yy = y + dy
        if yy >= 0 and yy < h:
            n += rows[yy, x]
    if n == 0:
        out[y, x] = radius
        return
    span_x = wp.min(x + radius, w - 1) - wp.max(x - radius, 0) + 1
    span_y = wp.min(y + radius, h - 1) - wp.max(y - radius, 0) + 1
    fill = float(n) / float(span_x * span_y)
    r = int(wp.ceil((wp.sqrt(target / fill) - 1.0) * 0.5))
    out[y, x] = wp.clamp(r, min_radius, radius)


@wp.func
def smallest_eigvec(C: wp.mat33) -> wp.vec4:
    """Unit eigenvector of the smallest eigenvalue of a symmetric 3x3 matrix, and a planarity flag
    (w = 1 when the two smallest eigenvalues are well separated, so a plane is defined)."""
    p1 = C[0, 1] * C[0, 1] + C[0, 2] * C[0, 2] + C[1, 2] * C[1, 2]
    q = (C[0, 0] + C[1, 1] + C[2, 2]) / 3.0
    a = C[0, 0] - q
    b = C[1, 1] - q
    c = C[2, 2] - q
    p = wp.sqrt((a * a + b * b + c * c + 2.0 * p1) / 6.0)
    if p < 1.0e-12:
        return wp.vec4(0.0, 0.0, 1.0, 0.0)
    B = (C - wp.diag(wp.vec3(q, q, q))) / p
    r = wp.clamp(wp.determinant(B) / 2.0, -1.0, 1.0)
    phi = wp.acos(r) / 3.0
    e_max = q + 2.0 * p * wp.cos(phi)
    e_min = q + 2.0 * p * wp.cos(phi + 2.0943951023931953)
    e_mid = 3.0 * q - e_max - e_min
    M = C - wp.diag(wp.vec3(e_min, e_min, e_min))
    r0 = wp.vec3(M[0, 0], M[0, 1], M[0, 2])
    r1 = wp.vec3(M[1, 0], M[1, 1], M[1, 2])
    r2 = wp.vec3(M[2, 0], M[2, 1], M[2, 2])
    c01 = wp.cross(r0, r1)
    c02 = wp.cross(r0, r2)
    c12 = wp.cross(r1, r2)
    n = c01
    if wp.length_sq(c02) > wp.length_sq(n):
        n = c02
    if wp.length_sq(c12) > wp.length_sq(n):
        n = c12
    ln = wp.length(n)
    if ln < 1.0e-20:
        return wp.vec4(0.0, 0.0, 1.0, 0.0)
    n = n / ln
    flag = float(0.0)
    if e_mid - e_min > 0.05 * (e_max - e_min) and e_max > 0.0:
        flag = 1.0
    return wp.vec4(n[0], n[1], n[2], flag)


@wp.struct
class ZImage:
    """The zero-bordered image of resolved points (camera frame, value in w; z = 0 where empty) and, per pixel,
    the column of the first occupied pixel at or after it in its row (`occupied_runs`), which lets the CPU's
    window passes step over empty pixels: they add nothing to any window sum, and on a sparse z-buffer their
    unpredictable branches cost more than the points."""

    points: wp.array2d(dtype=wp.vec4)
    next_col: wp.array2d(dtype=wp.int32)


@wp.kernel
def occupied_runs(points: wp.array2d(dtype=wp.vec4), next_col: wp.array2d(dtype=wp.int32), row0: int):
    """next_col[y, x]: the least x' >= x with points[y, x'] occupied, else NO_COLUMN; next_col has one column
    more than points, so that a pass may look past its window's last column. One thread a row, from row0."""
    y = wp.tid() + row0
    w = points.shape[1]
    nxt = int(NO_COLUMN)
    next_col[y, w] = nxt
    for i in range(w):
        x = w - 1 - i
        if points[y, x][2] > 0.0:
            nxt = x
        next_col[y, x] = nxt


@wp.struct
class ShadeParams:
    """Per-render constants of the shading: the pose (local frame -> camera), the light, xi."""

    R: wp.mat33
    t: wp.vec3
    up_cam: wp.vec3
    xi: float
    xi_rel: float  # the depth layer's threshold grows by this per metre of depth (see `foreground`)
    plane_layer: int  # 1: widen the foreground to the depth layer's plane (see `foreground`); 0: the paper's
    mode: int
    depth_ref: float
    idw_px: float  # 0: the paper's weights; > 0: image-space inverse-distance weights of this scale (px)
    focal: float  # px, for idw_px


@wp.struct
class Window:
    """Statistics of the points of one pixel's window that show its surface (see `foreground`):
    count, sum and outer-product sum (diagonal xx, yy, zz and off-diagonal xy, xz, yz terms) of the
    camera-frame points relative to `ref`, the window's minimum and maximum depth, the layer's
    selection (points p with |p . sel_normal - sel_offset| <= thr) and the fitted plane `fit`
    (smallest eigenvector of the points' covariance; w = 1 when defined)."""

    n: float
    s: wp.vec3
    s_diag: wp.vec3
    s_off: wp.vec3
    dmin: float
    ref: wp.vec3
    dmax: float
    sel_normal: wp.vec3
    sel_offset: float
    thr: float
    fit: wp.vec4


@wp.struct
class Hit:
    """The pixel's 3D point (camera frame) and the surface normal facing the camera."""

    P: wp.vec3
    normal: wp.vec3


@wp.struct
class Shading:
    """IDW sums of one pixel's window and the offset of the point nearest to its 3D point (squared distance `best`)."""

    sw: float
    sv: float
    best: float
    best_dy: int
    best_dx: int


@wp.struct
class Weights:
    """One pixel's IDW weight W = max(a - b d, 0) exp(|D - along (D . n)| neg_per_m), D = P_j - P, n the hit
    normal: the paper's (a = xi + d_min, b = 1, neg_per_m = -1, along = 0) or the image-space one (a = 1,
    b = 0, neg_per_m = -f / (z idw_px), along = n); see `pixel_weights`."""

    a: float
    b: float
    neg_per_m: float
    along: wp.vec3


@wp.func
def surface_hit(win: Window, ray: wp.vec3, xi: float) -> Hit:
    """Intersect the ray with the window's fitted plane.

    A defined plane gives the normal; it gives the hit only when not edge-on (> ~5 deg
    from grazing) and when the hit stays within the points' spread (+ xi). Otherwise the
    hit is the ray's closest point to the centroid and, without a plane, the normal faces
    the camera."""
    c = win.s / win.n
    C = covariance(win)
    s0 = wp.length(win.ref)
    s_hit = s0 + wp.dot(c, ray)
    nrm = -ray
    if win.n >= 3.0:
        e = win.fit
        cand = wp.vec3(e[0], e[1], e[2])
        den = wp.dot(cand, ray)
        if e[3] > 0.0:
            nrm = cand
            if den > 0.0:
                nrm = -cand
            if wp.abs(den) > 0.087:
                s_plane = s0 + wp.dot(cand, c) / den
                reach = xi + 2.0 * wp.sqrt(wp.max(C[0, 0] + C[1, 1] + C[2, 2], 0.0))
                if wp.length(ray * (s_plane - s0) - c) <= reach:
                    s_hit = s_plane
    hit = Hit()
    hit.P = ray * s_hit
    hit.normal = nrm
    return hit


@wp.struct
class PixelMaps:
    """The renderer's per-pixel outputs."""

    gray: wp.array2d(dtype=float)
    depth: wp.array2d(dtype=float)
    xyz_local: wp.array2d(dtype=wp.vec3)
    normal_cam: wp.array2d(dtype=wp.vec3)
    source: wp.array2d(dtype=wp.int32)
    count: wp.array2d(dtype=wp.int32)


@wp.func
def pixel_value(sp: ShadeParams, sw: float, sv: float, hit: Hit, ray: wp.vec3) -> float:
    """The pixel's gray for a shading mode, from the IDW sums or the surface normal."""
    if sp.mode == SHADE_VALUES:
        if sw > 0.0:
            return sv / sw
        return 0.0
    if sp.mode == SHADE_HEADLIGHT:
        return wp.abs(wp.dot(hit.normal, ray))
    if sp.mode == SHADE_SKY:
        return wp.abs(wp.dot(hit.normal, sp.up_cam))
    return wp.min(1.0, sp.depth_ref / wp.max(hit.P[2], 1.0e-6))


@wp.func
def store_empty(maps: PixelMaps, y: int, x: int):
    maps.gray[y, x] = 0.0
    maps.depth[y, x] = 0.0
    maps.xyz_local[y, x] = wp.vec3(0.0, 0.0, 0.0)
    maps.normal_cam[y, x] = wp.vec3(0.0, 0.0, 0.0)
    maps.source[y, x] = -1
    maps.count[y, x] = 0


@wp.func_native("""
#if defined(__CUDA_ARCH__)
return false;
#else
return true;
#endif
""")
def skips_points() -> bool:
    """Whether the per-point steps below branch over points outside the layer: on the CPU, where that skips
    their work (2x faster), not on CUDA, where a warp's lanes disagree on which points are in their layers
    and the predicated sums would cost a select per accumulator; there a 0/1 weight masks them."""
    ...


@wp.func
def in_layer(win: Window, pv: wp.vec4, plane: bool) -> bool:
    """Whether the resolved point pv (camera frame, z > 0 when present) belongs to the window's layer; plane
    False: the depth layer (sel_offset = d_min, every window point at least that deep), cheaper to test."""
    if plane:
        return pv[2] > 0.0 and wp.abs(wp.dot(wp.vec3(pv[0], pv[1], pv[2]), win.sel_normal) - win.sel_offset) <= win.thr
    return pv[2] > 0.0 and pv[2] - win.sel_offset <= win.thr


@wp.func
def add_min_depth(dmin: float, pv: wp.vec4) -> float:
    return wp.min(dmin, wp.where(pv[2] > 0.0, pv[2], NO_DEPTH))


@wp.func
def add_moments(win: Window, pv: wp.vec4, plane: bool) -> Window:
    """win with pv added to its layer's count and moments (about win.ref) when it belongs to the layer,
    and to the window's maximum depth."""
    inside = in_layer(win, pv, plane)
    out = win
    out.dmax = wp.max(win.dmax, pv[2])
    if skips_points() and not inside:
        return out
    w = wp.where(inside, 1.0, 0.0)
    q = (wp.vec3(pv[0], pv[1], pv[2]) - win.ref) * w
    out.n = win.n + w
    out.s = win.s + q
    out.s_diag = win.s_diag + wp.cw_mul(q, q)
    out.s_off = win.s_off + wp.vec3(q[0] * q[1], q[0] * q[2], q[1] * q[2])
    return out


@wp.func
def covariance(win: Window) -> wp.mat33:
    """Covariance of the window's layer points (n >= 1)."""
    c = win.s / win.n
    d = win.s_diag / win.n - wp.cw_mul(c, c)
    o = win.s_off / win.n - wp.vec3(c[0] * c[1], c[0] * c[2], c[1] * c[2])
    return wp.mat33(d[0], o[0], o[1], o[0], d[1], o[2], o[1], o[2], d[2])


@wp.func
def with_plane(win: Window) -> Window:
    """win with the plane fitted to its layer's points (w = 0 when fewer than 3 or not planar)."""
    out = win
    out.fit = wp.vec4(0.0, 0.0, 1.0, 0.0)
    if win.n >= 3.0:
        out.fit = smallest_eigvec(covariance(win))
    return out


@wp.func
def depth_layer(dmin: float, sp: ShadeParams, ray: wp.vec3) -> Window:
    """The paper's foreground layer of a window with minimum depth dmin, before its points are summed."""
    win = Window()
    win.dmin = dmin
    win.ref = ray * (dmin / ray[2])
    win.sel_normal = wp.vec3(0.0, 0.0, 1.0)
    win.sel_offset = dmin
    win.thr = sp.xi + float(sp.plane_layer) * sp.xi_rel * dmin
    return win


@wp.func
def plane_layer(win: Window, radius: int, sp: ShadeParams, ray: wp.vec3) -> Window:
    """The layer of the points within xi of win's fitted plane, before they are summed; thr < 0 (no layer)
    unless the plane is defined, the window holds points beyond win's layer, and the plane is oblique enough
    that its depth across the window exceeds half win's threshold (elsewhere win already holds the surface)."""
    wide = win
    wide.thr = -1.0
    if win.n < 3.0 or win.dmax - win.sel_offset <= win.thr or win.fit[3] <= 0.0:
        return wide
    normal = wp.vec3(win.fit[0], win.fit[1], win.fit[2])
    cos_i = wp.max(wp.abs(wp.dot(normal, ray)), 1.0e-3)
    span = win.dmin * 2.0 * float(radius) / sp.focal * wp.sqrt(wp.max(1.0 - cos_i * cos_i, 0.0)) / cos_i
    if span > 0.5 * win.thr:
        wide.sel_normal = normal
        wide.sel_offset = wp.dot(win.ref + win.s / win.n, normal)
        wide.thr = sp.xi
    return wide


@wp.func
def add_shading(sh: Shading, pv: wp.vec4, dy: int, dx: int, win: Window, hit: Hit, wt: Weights) -> Shading:
    """sh with the window point pv (offset dy, dx) weighted in when it belongs to the window's layer."""
    inside = in_layer(win, pv, True)
    if skips_points() and not inside:
        return sh
    delta = wp.vec3(pv[0], pv[1], pv[2]) - hit.P
    along = delta - wt.along * wp.dot(delta, hit.normal)
    wgt = wp.where(inside, wp.max(wt.a - wt.b * pv[2], 0.0), 0.0) * wp.exp(wp.length(along) * wt.neg_per_m)
    d2 = wp.length_sq(delta)
    closer = inside and d2 < sh.best
    out = sh
    out.sw = sh.sw + wgt
    out.sv = sh.sv + wgt * pv[3]
    out.best = wp.where(closer, d2, sh.best)
    out.best_dy = wp.where(closer, dy, sh.best_dy)
    out.best_dx = wp.where(closer, dx, sh.best_dx)
    return out


@wp.func
def pixel_weights(win: Window, hit: Hit, sp: ShadeParams) -> Weights:
    """The paper's W_j = (xi + d_min - d_j) exp(-D_j), D_j = |P_j - P| in m (idw_px = 0; zero for plane-layer
    points deeper than d_min + xi), or W_j = exp(-D_j f / (z idw_px)) with D_j the distance within the surface
    (along it, normal component removed) in pixels at the hit's depth z (idw_px > 0). The latter neither
    favours the nearer points of an oblique surface nor the points that range noise lifted towards the camera
    (which the z-buffer prefers), so texture edges stay where the surface has them."""
    wt = Weights()
    if sp.idw_px > 0.0:
        wt.a = 1.0
        wt.b = 0.0
        wt.neg_per_m = -sp.focal / (wp.max(hit.P[2], 1.0e-6) * sp.idw_px)
        wt.along = hit.normal
    else:
        wt.a = sp.xi + win.dmin
        wt.b = 1.0
        wt.neg_per_m = -1.0
        wt.along = wp.vec3(0.0)
    return wt


# The window passes read `src`, a zero-bordered image of resolved points (the padded
# z-buffer in global memory, or a shared-memory tile of it), around the centre (cy, cx) in
# src's own indices. The border must be at least the radius wide: out-of-image neighbours
# then read z = 0, i.e. empty, and no bounds checks are needed. Row and first-column
# indices are masked with POSITIVE (a no-op on them) and columns counted up from there, so
# the compiler can drop the negative-index wrapping of tile reads (Python-style t[-1], 6
# instructions a read) and, with a compile-time radius, address a row's reads by constant
# offsets.


def window_passes(static_radius: int | None = None) -> "tuple[wp.Function, wp.Function, wp.Function]":
    """The window passes (min_depth, foreground, shade_and_store) for any radius given at run time
    (static_radius None) or for one radius fixed at compile time, whose row loops are then unrolled
    (the shared-memory kernel: 12 % fewer instructions; a fully unrolled window spills)."""
    static = static_radius is not None
    width = 2 * (static_radius or 0) + 1

    @wp.func
    def min_depth(src: Any, cy: int, cx: int, radius: int) -> float:
        dmin = float(NO_DEPTH)
        c0 = (cx - radius) & POSITIVE
        for dy in range(-radius, radius + 1):
            row = (cy + dy) & POSITIVE
            if wp.static(static):
                for k in range(wp.static(width)):
                    dmin = add_min_depth(dmin, src[row, c0 + k])
            elif skips_points():
                c = src.next_col[row, c0]
                while c <= c0 + 2 * radius:
                    dmin = add_min_depth(dmin, src.points[row, c])
                    c = src.next_col[row, c + 1]
            else:
                for k in range(2 * radius + 1):
                    dmin = add_min_depth(dmin, src.points[row, c0 + k])
        return dmin

    @wp.func
    def moments(src: Any, cy: int, cx: int, radius: int, layer: Window, plane: bool) -> Window:
        """layer with the count and moments of the window's points in it, taken about layer.ref (a point near
        the surface on the pixel's ray, so that float32 sums stay well conditioned), and their plane."""
        out = layer
        out.n = 0.0
        out.dmax = 0.0
        out.s = wp.vec3(0.0)
        out.s_diag = wp.vec3(0.0)
        out.s_off = wp.vec3(0.0)
        c0 = (cx - radius) & POSITIVE
        for dy in range(-radius, radius + 1):
            row = (cy + dy) & POSITIVE
            if wp.static(static):
                for k in range(wp.static(width)):
                    out = add_moments(out, src[row, c0 + k], plane)
            elif skips_points():
                c = src.next_col[row, c0]
                while c <= c0 + 2 * radius:
                    out = add_moments(out, src.points[row, c], plane)
                    c = src.next_col[row, c + 1]
            else:
                for k in range(2 * radius + 1):
                    out = add_moments(out, src.points[row, c0 + k], plane)
        return with_plane(out)

    @wp.func
    def foreground(src: Any, cy: int, cx: int, radius: int, dmin: float, sp: ShadeParams, ray: wp.vec3) -> Window:
        """The points of the pixel's window that show its surface, with their moments and plane.

        First the paper's foreground: depth within xi (+ xi_rel d_min) of the window's minimum d_min. On
        oblique ground far away one pixel spans decimetres of depth, so that keeps only the window's near
        side; the plane through it then hits the ray off the points, the pixel falls back to their centroid
        and shows the texture from nearer the camera (a shift of about the radius, towards the image bottom).
        So when the window holds points beyond the depth layer, those within xi of the depth layer's fitted
        plane are taken instead (`plane_layer`), if there are more of them: the same surface farther back,
        not what lies behind it (a wall metres behind a pole is metres off the pole's plane). xi_rel lets the
        depth layer span more than one image row there, so that it defines a plane at all. With
        sp.plane_layer = 0 the paper's depth layer (xi alone) is kept. An empty window (dmin = NO_DEPTH) gives
        an empty layer."""
        if dmin >= NO_DEPTH:
            empty = Window()
            empty.dmin = dmin
            return empty
        win = moments(src, cy, cx, radius, depth_layer(dmin, sp, ray), False)
        if sp.plane_layer != 0:
            wide = plane_layer(win, radius, sp, ray)
            if wide.thr > 0.0:
                wide = moments(src, cy, cx, radius, wide, True)
                if wide.n > win.n:
                    win = wide
        return win

    @wp.func
    def shading(src: Any, cy: int, cx: int, radius: int, win: Window, hit: Hit, sp: ShadeParams) -> Shading:
        """IDW sums over the window's layer (see `foreground` and `pixel_weights`)."""
        wt = pixel_weights(win, hit, sp)
        sh = Shading()
        sh.best = 1.0e30
        c0 = (cx - radius) & POSITIVE
        for dy in range(-radius, radius + 1):
            row = (cy + dy) & POSITIVE
            if wp.static(static):
                for k in range(wp.static(width)):
                    sh = add_shading(sh, src[row, c0 + k], dy, k - radius, win, hit, wt)
            elif skips_points():
                c = src.next_col[row, c0]
                while c <= c0 + 2 * radius:
                    sh = add_shading(sh, src.points[row, c], dy, c - cx, win, hit, wt)
                    c = src.next_col[row, c + 1]
            else:
                for k in range(2 * radius + 1):
                    sh = add_shading(sh, src.points[row, c0 + k], dy, k - radius, win, hit, wt)
        return sh

    @wp.func
    def shade_and_store(
        src: Any,
        cy: int,
        cx: int,
        pixel_index: wp.array2d(dtype=wp.int32),
        y: int,
        x: int,
        radius: int,
        win: Window,
        ray: wp.vec3,
        sp: ShadeParams,
        maps: PixelMaps,
    ):
        """Plane hit, IDW shading and the outputs of pixel (y, x), whose window is centred at (cy, cx) of src."""
        if win.dmin >= NO_DEPTH:
            store_empty(maps, y, x)
            return
        hit = surface_hit(win, ray, sp.xi)
        sh = shading(src, cy, cx, radius, win, hit, sp)
        maps.gray[y, x] = pixel_value(sp, sh.sw, sh.sv, hit, ray)
        maps.depth[y, x] = hit.P[2]
        maps.xyz_local[y, x] = wp.transpose(sp.R) * (hit.P - sp.t)
        maps.normal_cam[y, x] = hit.normal
        maps.source[y, x] = pixel_index[y + sh.best_dy, x + sh.best_dx]
        maps.count[y, x] = int(win.n)

    return min_depth, foreground, shade_and_store


window_min_depth, foreground, shade_and_store = window_passes()


@wp.kernel
def neighbor_render(
    image: ZImage,
    pad: int,
    pixel_index: wp.array2d(dtype=wp.int32),
    depth_min: wp.array2d(dtype=float),
    rays: wp.array2d(dtype=wp.vec3),
    radius: int,
    sp: ShadeParams,
    maps: PixelMaps,
    row0: int,
):
    """One radius everywhere; depth_min is the window minimum from the separable passes. The launch covers
    the rows from row0 (a band of the image or all of it)."""
    band_y, x = wp.tid()
    y = band_y + row0
    ray = rays[y, x]
    win = foreground(image, y + pad, x + pad, radius, depth_min[y, x], sp, ray)
    shade_and_store(image, y + pad, x + pad, pixel_index, y, x, radius, win, ray, sp, maps)


@wp.kernel
def neighbor_render_adaptive(
    image: ZImage,
    pad: int,
    pixel_index: wp.array2d(dtype=wp.int32),
    radius_map: wp.array2d(dtype=wp.int32),
    rays: wp.array2d(dtype=wp.vec3),
    max_radius: int,
    sp: ShadeParams,
    maps: PixelMaps,
    row0: int,
):
    """Each pixel's radius from radius_map, grown by one while the window holds fewer than 3
    foreground points (up to max_radius); the radius used is written back to radius_map. The launch
    covers the rows from row0."""
    band_y, x = wp.tid()
    y = band_y + row0
    cy = y + pad
    cx = x + pad
    ray = rays[y, x]
    radius = radius_map[y, x]
    win = foreground(image, cy, cx, radius, window_min_depth(image, cy, cx, radius), sp, ray)
    while win.dmin < NO_DEPTH and win.n < 3.0 and radius < max_radius:
        radius += 1
        win = foreground(image, cy, cx, radius, window_min_depth(image, cy, cx, radius), sp, ray)
    radius_map[y, x] = radius
    shade_and_store(image, cy, cx, pixel_index, y, x, radius, win, ray, sp, maps)


@wp.kernel
def direct_render(
    pixel_points: wp.array2d(dtype=wp.vec4),
    pixel_index: wp.array2d(dtype=wp.int32),
    sp: ShadeParams,
    maps: PixelMaps,
):
    """Plain z-buffer projection: each pixel shows its own nearest point, nothing else."""
    y, x = wp.tid()
    pv = pixel_points[y, x]
    maps.gray[y, x] = pv[3]
    maps.depth[y, x] = pv[2]
    maps.xyz_local[y, x] = wp.transpose(sp.R) * (wp.vec3(pv[0], pv[1], pv[2]) - sp.t)
    maps.source[y, x] = pixel_index[y, x]
