"""Point-to-line reprojection residuals of 3D edge samples and their Jacobian on SE(3), pinhole camera.

For a sample X (local frame), X_cam = R X + t, p = pinhole(X_cam), residual r = n . (p - q0)
against the photo-edge line through q0 with unit normal n. The Jacobian is taken with
respect to a left perturbation T <- exp(delta) T, delta = (rho, phi): dX_cam = rho + phi x X_cam.

NumPy twin: roadreg.kernels.reference.point_to_line.
"""
import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.kernel
def point_to_line(
    points: wp.array(dtype=wp.vec3),
    R: wp.mat33,
    t: wp.vec3,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    q0: wp.array(dtype=wp.vec2),
    normal: wp.array(dtype=wp.vec2),
    residual: wp.array(dtype=float),
    jacobian: wp.array2d(dtype=float),
):
    i = wp.tid()
    xc = R * points[i] + t
    z = xc[2]
    if z < 1.0e-3:  # behind the camera: no information (the association step drops these)
        residual[i] = 0.0
        for k in range(6):
            jacobian[i, k] = 0.0
        return
    inv_z = 1.0 / z
    u = fx * xc[0] * inv_z + cx
    v = fy * xc[1] * inv_z + cy
    n = normal[i]
    residual[i] = n[0] * (u - q0[i][0]) + n[1] * (v - q0[i][1])
    # dr/dX_cam = n^T d(u, v)/dX_cam
    g = wp.vec3(n[0] * fx * inv_z, n[1] * fy * inv_z, -(n[0] * fx * xc[0] + n[1] * fy * xc[1]) * inv_z * inv_z)
    rot = wp.cross(xc, g)  # dr/dphi: d(g . (phi x X)) / dphi = X x g
    jacobian[i, 0] = g[0]
    jacobian[i, 1] = g[1]
    jacobian[i, 2] = g[2]
    jacobian[i, 3] = rot[0]
    jacobian[i, 4] = rot[1]
    jacobian[i, 5] = rot[2]
