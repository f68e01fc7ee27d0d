"""NumPy reference of roadreg.kernels (camera, zbuffer, neighbor, raycast, residuals, shift sums): the twins the
kernel tests compare against.

Written for clarity, vectorised over points or pixels, float64 throughout; the
plane fit uses numpy.linalg.eigh rather than the kernels' closed form.
`cam` is the dict of CameraParams fields that roadreg.render.params builds.
"""
from __future__ import annotations

import numpy as np

EMPTY_KEY = np.uint64(0xFFFFFFFFFFFFFFFF)
DEPTH_UNITS_PER_M = 10000.0
NO_DEPTH = 1.0e30
NO_COLUMN = 0x7FFFFFFF
SHADE_VALUES, SHADE_HEADLIGHT, SHADE_SKY, SHADE_DEPTH = 0, 1, 2, 3


def distort_normalised(x: np.ndarray, y: np.ndarray, cam: dict) -> tuple[np.ndarray, np.ndarray]:
    k = np.concatenate([cam["k_a"], cam["k_b"], cam["k_c"]])
    if cam["model"] == 1:
        r = np.hypot(x, y)
        theta = np.arctan(r)
        theta_d = theta * (1 + k[0] * theta**2 + k[1] * theta**4 + k[2] * theta**6 + k[3] * theta**8)
        s = np.where(r < 1e-8, 1.0, theta_d / np.maximum(r, 1e-300))
        return x * s, y * s
    k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4 = k
    r2 = x * x + y * y
    radial = (1 + k1 * r2 + k2 * r2**2 + k3 * r2**3) / (1 + k4 * r2 + k5 * r2**2 + k6 * r2**3)
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x) + s1 * r2 + s2 * r2**2
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y + s3 * r2 + s4 * r2**2
    v = np.stack([xd, yd, np.ones_like(xd)], -1) @ np.asarray(cam["tilt"]).T
    return v[..., 0] / v[..., 2], v[..., 1] / v[..., 2]


def project_points(points: np.ndarray, R: np.ndarray, t: np.ndarray, cam: dict) -> tuple[np.ndarray, np.ndarray]:
    """uv (N, 2) and ok (N,) for local points with X_cam = R p + t."""
    p = np.asarray(points, np.float64) @ np.asarray(R, np.float64).T + t
    z = p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        x, y = p[:, 0] / z, p[:, 1] / z
    ok = (z > cam["near"]) & (x * x + y * y <= cam["r2_max"])
    xd, yd = distort_normalised(np.where(ok, x, 0), np.where(ok, y, 0), cam)
    uv = np.stack([cam["fx"] * xd + cam["skew"] * yd + cam["cx"], cam["fy"] * yd + cam["cy"]], -1)
    return uv, ok


def zbuffer(points: np.ndarray, R: np.ndarray, t: np.ndarray, cam: dict, far: float) -> np.ndarray:
    """(H, W) uint64 keys: depth in 0.1 mm above the index, EMPTY_KEY where no point lands."""
    p = np.asarray(points, np.float64) @ np.asarray(R, np.float64).T + t
    uv, ok = project_points(points, R, t, cam)
    ok &= p[:, 2] < far
    px = np.floor(uv[:, 0] + 0.5).astype(np.int64)
    py = np.floor(uv[:, 1] + 0.5).astype(np.int64)
    ok &= (px >= 0) & (py >= 0) & (px < cam["width"]) & (py < cam["height"])
    idx = np.flatnonzero(ok)
    # float32 depth, as the kernel computes it, then truncated to 0.1 mm units
    zq = (p[idx, 2].astype(np.float32) * np.float32(DEPTH_UNITS_PER_M)).astype(np.uint64)
    keys = (zq << np.uint64(32)) | idx.astype(np.uint64)
    flat = np.full(cam["width"] * cam["height"], EMPTY_KEY, dtype=np.uint64)
    np.minimum.at(flat, py[idx] * cam["width"] + px[idx], keys)
    return flat.reshape(cam["height"], cam["width"])


def morton_codes(points: np.ndarray, lo: np.ndarray, cells_per_m: float, bits: int = 10) -> np.ndarray:
    """(N,) 3 x bits-bit Morton codes of points on a (2^bits)^3 grid from lo, x in the lowest bit."""
    cells = np.clip(((np.asarray(points, np.float32) - np.asarray(lo, np.float32)) * np.float32(cells_per_m)).astype(np.int64),
                    0, (1 << bits) - 1)
    code = np.zeros(len(cells), np.int64)
    for bit in range(bits):
        for axis in range(3):
            code |= ((cells[:, axis] >> bit) & 1) << (3 * bit + axis)
    return code


def resolve(keys: np.ndarray, points: np.ndarray, values: np.ndarray, R: np.ndarray, t: np.ndarray,
            order: np.ndarray | None = None):
    """pixel_points (H, W, 4) camera-frame x, y, z, value (z = 0 when empty) and index (H, W) (-1 when empty).

    points and values are in storage order; order maps a storage index to the cloud's (identity if None)."""
    empty = keys == EMPTY_KEY
    index = np.where(empty, -1, (keys & np.uint64(0xFFFFFFFF)).astype(np.int64))
    p = np.asarray(points, np.float64)[np.maximum(index, 0)] @ np.asarray(R, np.float64).T + t
    out = np.concatenate([p, np.asarray(values, np.float64)[np.maximum(index, 0)][..., None]], -1)
    out[empty] = 0.0
    if order is not None:
        index = np.where(empty, -1, np.asarray(order)[np.maximum(index, 0)])
    return out, index


def occupied_runs(points: np.ndarray) -> np.ndarray:
    """(H, W + 1) int: per pixel of points (H, W, 4), the least column at or after it whose z > 0, else NO_COLUMN."""
    h, w = points.shape[:2]
    cols = np.where(points[..., 2] > 0, np.arange(w), NO_COLUMN)
    out = np.full((h, w + 1), NO_COLUMN, dtype=np.int64)
    out[:, :w] = np.minimum.accumulate(cols[:, ::-1], axis=1)[:, ::-1]
    return out


def window_min(pixel_points: np.ndarray, radius: int) -> np.ndarray:
    z = np.where(pixel_points[..., 2] > 0, pixel_points[..., 2], NO_DEPTH)
    h, w = z.shape
    padded = np.pad(z, radius, constant_values=NO_DEPTH)
    out = np.full_like(z, NO_DEPTH)
    for dy in range(2 * radius + 1):
        for dx in range(2 * radius + 1):
            out = np.minimum(out, padded[dy:dy + h, dx:dx + w])
    return out


def _window(arr: np.ndarray, radius: int, fill) -> list[np.ndarray]:
    h, w = arr.shape[:2]
    pad = [(radius, radius), (radius, radius)] + [(0, 0)] * (arr.ndim - 2)
    padded = np.pad(arr, pad, constant_values=fill)
    return [padded[dy:dy + h, dx:dx + w] for dy in range(2 * radius + 1) for dx in range(2 * radius + 1)]


def _plane_fit(pts: list[np.ndarray], sel: list[np.ndarray]):
    """Count, centroid, covariance, smallest eigenvector and planarity of the selected window points."""
    n = np.sum(sel, axis=0).astype(np.float64)
    nn = np.maximum(n, 1)
    c = sum(np.where(f[..., None], p[..., :3], 0) for p, f in zip(pts, sel)) / nn[..., None]
    C = sum(np.where(f[..., None, None], np.einsum("...i,...j->...ij", p[..., :3] - c, p[..., :3] - c), 0)
            for p, f in zip(pts, sel)) / nn[..., None, None]
    evals, evecs = np.linalg.eigh(C)
    planar = (evals[..., 1] - evals[..., 0] > 0.05 * (evals[..., 2] - evals[..., 0])) & (evals[..., 2] > 0)
    return n, c, C, evecs[..., :, 0], planar


def neighbor_render(pixel_points, pixel_index, depth_min, rays, R, t, up_cam, radius, xi, mode, depth_ref,
                    idw_px: float = 0.0, focal: float = 1.0, xi_rel: float = 0.0, plane_layer: bool = True) -> dict:
    """Outputs of roadreg.kernels.neighbor.neighbor_render, float64 (plane_layer: ShadeParams.plane_layer)."""
    rays = np.asarray(rays, np.float64)
    has = depth_min < NO_DEPTH
    dmin = np.where(has, depth_min, 1.0)
    pts = _window(pixel_points.astype(np.float64), radius, 0.0)
    idxs = _window(pixel_index, radius, -1)
    fg = [(p[..., 2] > 0) & (p[..., 2] - dmin <= xi + (xi_rel * dmin if plane_layer else 0.0)) for p in pts]
    n, c, C, normal, planar = _plane_fit(pts, fg)
    # the plane layer (kernels.neighbor.foreground): points within xi of the depth layer's plane
    occupied = np.sum([p[..., 2] > 0 for p in pts], axis=0)
    on_plane = [(p[..., 2] > 0) & (np.abs(np.einsum("...i,...i->...", p[..., :3] - c, normal)) <= xi) for p in pts]
    n_plane = np.sum(on_plane, axis=0)
    cos_i = np.maximum(np.abs(np.einsum("...i,...i->...", normal, rays)), 1e-3)
    span = dmin * 2.0 * radius / focal * np.sqrt(np.maximum(1.0 - cos_i**2, 0.0)) / cos_i
    wide = (n >= 3) & (occupied > n) & planar & (span > 0.5 * (xi + xi_rel * dmin)) & (n_plane > n) & plane_layer
    fg = [np.where(wide, a, b) for a, b in zip(on_plane, fg)]
    n, c, C, normal, planar = _plane_fit(pts, fg)
    den = np.einsum("...i,...i->...", normal, rays)
    s_centroid = np.einsum("...i,...i->...", c, rays)
    with np.errstate(divide="ignore", invalid="ignore"):
        s_plane = np.einsum("...i,...i->...", normal, c) / den
    reach = xi + 2 * np.sqrt(np.maximum(np.trace(C, axis1=-2, axis2=-1), 0))
    off_centroid = np.linalg.norm(rays * s_plane[..., None] - c, axis=-1)
    use_plane = (n >= 3) & planar & (np.abs(den) > 0.087) & (off_centroid <= reach)
    s_hit = np.where(use_plane, s_plane, s_centroid)
    P = rays * s_hit[..., None]
    planar &= n >= 3
    nrm = np.where(planar[..., None], normal * np.where(den > 0, -1.0, 1.0)[..., None], -rays)
    sw = np.zeros_like(n)
    sv = np.zeros_like(n)
    best = np.full_like(n, np.inf)
    best_idx = np.full(n.shape, -1, np.int64)
    for p, f, ix in zip(pts, fg, idxs):
        dist = np.linalg.norm(p[..., :3] - P, axis=-1)
        if idw_px > 0:
            delta = p[..., :3] - P
            along = delta - nrm * np.einsum("...i,...i->...", delta, nrm)[..., None]
            wgt = np.where(f, np.exp(-np.linalg.norm(along, axis=-1) * focal / (np.maximum(P[..., 2], 1e-6) * idw_px)), 0.0)
        else:
            wgt = np.where(f, np.maximum(xi + dmin - p[..., 2], 0.0) / np.exp(dist), 0.0)
        sw += wgt
        sv += wgt * p[..., 3]
        closer = f & (dist < best)
        best = np.where(closer, dist, best)
        best_idx = np.where(closer, ix, best_idx)
    if mode == SHADE_VALUES:
        value = np.where(sw > 0, sv / np.where(sw > 0, sw, 1), 0)
    elif mode == SHADE_HEADLIGHT:
        value = np.abs(np.einsum("...i,...i->...", nrm, rays))
    elif mode == SHADE_SKY:
        value = np.abs(nrm @ np.asarray(up_cam, np.float64))
    else:
        value = np.minimum(1.0, depth_ref / np.maximum(P[..., 2], 1e-6))
    xyz_local = (P - t) @ np.asarray(R, np.float64)
    return {
        "gray": np.where(has, value, 0.0), "depth": np.where(has, P[..., 2], 0.0),
        "xyz_local": np.where(has[..., None], xyz_local, 0.0), "normal_cam": np.where(has[..., None], nrm, 0.0),
        "source": np.where(has, best_idx, -1), "count": np.where(has, n, 0).astype(np.int64),
        "use_plane": use_plane & has,
    }


def first_hit(vertices: np.ndarray, faces: np.ndarray, origins: np.ndarray, dirs: np.ndarray,
              max_t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Brute-force Moller-Trumbore over every face: t (N,), face (N,) (-1: none), bary (N, 2).

    The hit point is u * v0 + v * v1 + (1 - u - v) * v2, Warp's mesh convention.
    """
    v0, v1, v2 = (np.asarray(vertices, np.float64)[np.asarray(faces)[:, k]] for k in range(3))
    o = np.asarray(origins, np.float64)[:, None, :]
    d = np.asarray(dirs, np.float64)[:, None, :]
    e1, e2 = v0 - v2, v1 - v2  # barycentrics (u, v) weight v0 and v1
    h = np.cross(d, e2)
    det = np.einsum("nfk,fk->nf", h, e1)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        s = o - v2
        u = np.einsum("nfk,nfk->nf", s, h) * inv
        q = np.cross(s, e1)
        v = np.einsum("nfk,nfk->nf", d, q) * inv
        t = np.einsum("fk,nfk->nf", e2, q) * inv
    ok = (np.abs(det) > 1e-12) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0) & (t < max_t)
    t = np.where(ok, t, np.inf)
    face = np.argmin(t, axis=1)
    rows = np.arange(len(face))
    hit = np.isfinite(t[rows, face])
    bary = np.stack([u[rows, face], v[rows, face]], 1)
    return (np.where(hit, t[rows, face], -1.0), np.where(hit, face, -1),
            np.where(hit[:, None], bary, 0.0))


def point_to_line(points: np.ndarray, R: np.ndarray, t: np.ndarray, fx: float, fy: float, cx: float, cy: float,
                  q0: np.ndarray, normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Residuals (N,) and Jacobian (N, 6) of roadreg.kernels.edge_residual.point_to_line, float64."""
    xc = np.asarray(points, np.float64) @ np.asarray(R, np.float64).T + t
    z = xc[:, 2]
    front = z >= 1e-3
    zs = np.where(front, z, 1.0)
    u = fx * xc[:, 0] / zs + cx
    v = fy * xc[:, 1] / zs + cy
    r = normal[:, 0] * (u - q0[:, 0]) + normal[:, 1] * (v - q0[:, 1])
    g = np.stack([normal[:, 0] * fx / zs, normal[:, 1] * fy / zs,
                  -(normal[:, 0] * fx * xc[:, 0] + normal[:, 1] * fy * xc[:, 1]) / zs**2], 1)
    J = np.concatenate([g, np.cross(xc, g)], 1)
    return np.where(front, r, 0.0), np.where(front[:, None], J, 0.0)


def feature_residual(points: np.ndarray, R: np.ndarray, t: np.ndarray, fx: float, fy: float, cx: float, cy: float,
                     sx: float, sy: float, feats: np.ndarray, grad_x: np.ndarray, grad_y: np.ndarray,
                     reference: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Residuals (N, C), Jacobian (N, C, 6) and inside flags (N,) of
    roadreg.kernels.feature_residual.feature_residual, float64; maps are (h, w, C)."""
    xc = np.asarray(points, np.float64) @ np.asarray(R, np.float64).T + t
    z = xc[:, 2]
    zs = np.where(z >= 1e-3, z, 1.0)
    mx = (fx * xc[:, 0] / zs + cx + 0.5) * sx - 0.5
    my = (fy * xc[:, 1] / zs + cy + 0.5) * sy - 0.5
    h, w = feats.shape[:2]
    inside = (z >= 1e-3) & (mx >= 0) & (my >= 0) & (mx < w - 1) & (my < h - 1)
    x0 = np.where(inside, np.floor(mx), 0).astype(np.int64)
    y0 = np.where(inside, np.floor(my), 0).astype(np.int64)
    ax = (np.where(inside, mx, 0) - x0)[:, None]
    ay = (np.where(inside, my, 0) - y0)[:, None]

    def bilinear(m: np.ndarray) -> np.ndarray:
        m = np.asarray(m, np.float64)
        return ((1 - ax) * (1 - ay) * m[y0, x0] + ax * (1 - ay) * m[y0, x0 + 1]
                + (1 - ax) * ay * m[y0 + 1, x0] + ax * ay * m[y0 + 1, x0 + 1])

    r = bilinear(feats) - reference
    zero = np.zeros_like(zs)
    g_u = np.stack([sx * fx / zs, zero, -sx * fx * xc[:, 0] / zs**2], 1)
    g_v = np.stack([zero, sy * fy / zs, -sy * fy * xc[:, 1] / zs**2], 1)
    dm = np.stack([np.concatenate([g, np.cross(xc, g)], 1) for g in (g_u, g_v)], 1)  # (N, 2, 6)
    J = bilinear(grad_x)[:, :, None] * dm[:, None, 0] + bilinear(grad_y)[:, :, None] * dm[:, None, 1]
    return (np.where(inside[:, None], r, 0.0), np.where(inside[:, None, None], J, 0.0), inside)


def robust_sums(residual: np.ndarray, jacobian: np.ndarray, x: np.ndarray, loss: str, f_scale: float) -> np.ndarray:
    """Per-sample terms (79, N) of roadreg.kernels.robust_sums.robust_sums for r = residual + jacobian x, with
    residual (N, C) and jacobian (N, C, 6), float64."""
    from roadreg.refine.robust import loss_and_derivatives

    J = np.asarray(jacobian, np.float64)
    r = np.asarray(residual, np.float64) + J @ np.asarray(x, np.float64)
    z = (r / f_scale) ** 2
    rho, rho1, rho2 = loss_and_derivatives(z, loss)
    H = np.einsum("nc,nck,ncm->nkm", rho1 + 2.0 * z * rho2, J, J)
    H_irls = np.einsum("nc,nck,ncm->nkm", rho1, J, J)
    n = J.shape[0]
    return np.concatenate([rho.sum(1)[:, None], np.einsum("nc,nck->nk", rho1 * r, J), H.reshape(n, 36),
                           H_irls.reshape(n, 36)], 1).T


def shift_sums(points_cam: np.ndarray, values: np.ndarray, pixels: np.ndarray, offsets_cam: np.ndarray, cam: dict,
               image: np.ndarray) -> np.ndarray:
    """(M, 7) sums of roadreg.kernels.shift_sums.shift_sums per offset, float64."""
    image = np.asarray(image, np.float64)
    h, w = image.shape
    out = np.zeros((len(offsets_cam), 7))
    a = np.asarray(values, np.float64)
    for k, d in enumerate(np.asarray(offsets_cam, np.float64)):
        uv, ok = project_points(np.asarray(points_cam, np.float64) - d, np.eye(3), np.zeros(3), cam)
        u, v = uv[:, 0], uv[:, 1]
        ok &= (u >= 0) & (u < w - 1) & (v >= 0) & (v < h - 1)
        u, v, ak = u[ok], v[ok], a[ok]
        x0, y0 = np.floor(u).astype(int), np.floor(v).astype(int)
        fx, fy = u - x0, v - y0
        b = ((image[y0, x0] * (1 - fx) + image[y0, x0 + 1] * fx) * (1 - fy)
             + (image[y0 + 1, x0] * (1 - fx) + image[y0 + 1, x0 + 1] * fx) * fy)
        disp = np.linalg.norm(uv[ok] - np.asarray(pixels, np.float64)[ok], axis=1)
        out[k] = [ok.sum(), ak.sum(), b.sum(), (ak * ak).sum(), (b * b).sum(), (ak * b).sum(), disp.sum()]
    return out
