"""Feature-metric residuals of 3D samples on a dense feature map and their Jacobian on SE(3), pinhole camera.

For a sample X (local frame), X_cam = R X + t, p = pinhole(X_cam), and its cell on the map
m = (p + 0.5) * s - 0.5 (s: cells per pixel, cell centres as in an area resize). The residual is
F(m) - f_ref over the C channels, F bilinear; its Jacobian on a left perturbation
T <- exp(delta) T, delta = (rho, phi), is (dF/dm) s dp/dX_cam (I | -[X_cam]x), with dF/dm
the bilinear sample of the maps' own spatial derivatives (smooth across cells, unlike the
derivative of the bilinear interpolant). Samples behind the camera or off the map give zero
rows and inside = 0.

NumPy twin: roadreg.kernels.reference.feature_residual.
"""
import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def feature_residual(
    points: wp.array(dtype=wp.vec3),
    R: wp.mat33,
    t: wp.vec3,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    sx: float,
    sy: float,
    feats: wp.array3d(dtype=float),
    grad_x: wp.array3d(dtype=float),
    grad_y: wp.array3d(dtype=float),
    reference: wp.array2d(dtype=float),
    residual: wp.array2d(dtype=float),
    jacobian: wp.array3d(dtype=float),
    inside: wp.array(dtype=int),
):
    i = wp.tid()
    channels = feats.shape[2]
    xc = R * points[i] + t
    z = xc[2]
    mx = float(-1.0)
    my = float(-1.0)
    if z >= 1.0e-3:
        mx = (fx * xc[0] / z + cx + 0.5) * sx - 0.5
        my = (fy * xc[1] / z + cy + 0.5) * sy - 0.5
    if mx < 0.0 or my < 0.0 or mx >= float(feats.shape[1] - 1) or my >= float(feats.shape[0] - 1):
        inside[i] = 0
        for c in range(channels):
            residual[i, c] = 0.0
            for k in range(6):
                jacobian[i, c, k] = 0.0
        return
    inside[i] = 1
    x0 = int(mx)
    y0 = int(my)
    ax = mx - float(x0)
    ay = my - float(y0)
    w00 = (1.0 - ax) * (1.0 - ay)
    w01 = ax * (1.0 - ay)
    w10 = (1.0 - ax) * ay
    w11 = ax * ay
    inv_z = 1.0 / z
    # d m / d X_cam, one row per map axis; the rotation part is X_cam x g
    g_u = wp.vec3(sx * fx * inv_z, 0.0, -sx * fx * xc[0] * inv_z * inv_z)
    g_v = wp.vec3(0.0, sy * fy * inv_z, -sy * fy * xc[1] * inv_z * inv_z)
    r_u = wp.cross(xc, g_u)
    r_v = wp.cross(xc, g_v)
    for c in range(channels):
        f = (w00 * feats[y0, x0, c] + w01 * feats[y0, x0 + 1, c]
             + w10 * feats[y0 + 1, x0, c] + w11 * feats[y0 + 1, x0 + 1, c])
        dx = (w00 * grad_x[y0, x0, c] + w01 * grad_x[y0, x0 + 1, c]
              + w10 * grad_x[y0 + 1, x0, c] + w11 * grad_x[y0 + 1, x0 + 1, c])
        dy = (w00 * grad_y[y0, x0, c] + w01 * grad_y[y0, x0 + 1, c]
              + w10 * grad_y[y0 + 1, x0, c] + w11 * grad_y[y0 + 1, x0 + 1, c])
        residual[i, c] = f - reference[i, c]
        jacobian[i, c, 0] = dx * g_u[0] + dy * g_v[0]
        jacobian[i, c, 1] = dx * g_u[1] + dy * g_v[1]
        jacobian[i, c, 2] = dx * g_u[2] + dy * g_v[2]
        jacobian[i, c, 3] = dx * r_u[0] + dy * r_v[0]
        jacobian[i, c, 4] = dx * r_u[1] + dy * r_v[1]
        jacobian[i, c, 5] = dx * r_u[2] + dy * r_v[2]
