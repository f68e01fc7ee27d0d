"""Camera projection in Warp: OpenCV pinhole (rational, thin prism, tilt) and fisheye models.

NumPy twin: roadreg.kernels.reference.project_points.
"""
import warp as wp

# Forward only: no gradients are taken, and skipping the adjoint halves compile time.
wp.set_module_options({"enable_backward": False})

MODEL_PINHOLE = wp.constant(0)
MODEL_FISHEYE = wp.constant(1)


@wp.struct
class CameraParams:
    fx: float
    fy: float
    cx: float
    cy: float
    skew: float
    width: int
    height: int
    model: int
    # pinhole: k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4 (OpenCV order); fisheye: k1..k4 in k[0..3]
    k_a: wp.vec4
    k_b: wp.vec4
    k_c: wp.vec4
    tilt: wp.mat33
    # projections with x^2 + y^2 (normalised) above this are rejected: beyond it the
    # distortion polynomial may fold points from outside the view back into the image
    r2_max: float
    near: float
    distorted: int  # 0: skip the distortion model (all coefficients zero)


@wp.func
def distort_normalised(x: float, y: float, cam: CameraParams) -> wp.vec2:
    """Undistorted normalised coordinates -> distorted normalised coordinates."""
    if cam.model == MODEL_FISHEYE:
        r = wp.sqrt(x * x + y * y)
        if r < 1.0e-8:
            return wp.vec2(x, y)
        theta = wp.atan(r)
        t2 = theta * theta
        theta_d = theta * (1.0 + t2 * (cam.k_a[0] + t2 * (cam.k_a[1] + t2 * (cam.k_a[2] + t2 * cam.k_a[3]))))
        s = theta_d / r
        return wp.vec2(x * s, y * s)
    k1 = cam.k_a[0]
    k2 = cam.k_a[1]
    p1 = cam.k_a[2]
    p2 = cam.k_a[3]
    r2 = x * x + y * y
    r4 = r2 * r2
    r6 = r4 * r2
    radial = (1.0 + k1 * r2 + k2 * r4 + cam.k_b[0] * r6) / (1.0 + cam.k_b[1] * r2 + cam.k_b[2] * r4 + cam.k_b[3] * r6)
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x) + cam.k_c[0] * r2 + cam.k_c[1] * r4
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y + cam.k_c[2] * r2 + cam.k_c[3] * r4
    v = cam.tilt * wp.vec3(xd, yd, 1.0)
    inv = 1.0
    if v[2] != 0.0:
        inv = 1.0 / v[2]
    return wp.vec2(v[0] * inv, v[1] * inv)


@wp.func
def project_cam(p: wp.vec3, cam: CameraParams) -> wp.vec3:
    """Camera-frame point -> (u, v, ok) with ok = 1 when in front and inside the valid radius."""
    if p[2] <= cam.near:
        return wp.vec3(0.0, 0.0, 0.0)
    x = p[0] / p[2]
    y = p[1] / p[2]
    if x * x + y * y > cam.r2_max:
        return wp.vec3(0.0, 0.0, 0.0)
    d = wp.vec2(x, y)
    if cam.distorted != 0:
        d = distort_normalised(x, y, cam)
    return wp.vec3(cam.fx * d[0] + cam.skew * d[1] + cam.cx, cam.fy * d[1] + cam.cy, 1.0)


@wp.kernel
def project_points(
    points: wp.array(dtype=wp.vec3),
    R: wp.mat33,
    t: wp.vec3,
    cam: CameraParams,
    uv: wp.array(dtype=wp.vec2),
    ok: wp.array(dtype=wp.int32),
):
    """Project points (local frame) with X_cam = R p + t; uv of rejected points is left as is."""
    i = wp.tid()
    q = project_cam(R * points[i] + t, cam)
    ok[i] = int(q[2])
    if q[2] > 0.0:
        uv[i] = wp.vec2(q[0], q[1])
