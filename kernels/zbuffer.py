"""Project points and keep the nearest per pixel: a 64-bit atomic min of (depth, index).

The key packs camera depth in 0.1 mm units above the 32-bit point index, so the
winner is the nearest point and, on equal quantised depth, the lowest index:
deterministic on every device. Points are vec4 (local x, y, z, value) so that the
resolve pass gathers each winner with one aligned 16-byte load.
NumPy twin: roadreg.kernels.reference.zbuffer.
"""
import warp as wp

from roadreg.kernels.camera import CameraParams, project_cam

# Forward only: no gradients are taken, and skipping the adjoint halves compile time.
wp.set_module_options({"enable_backward": False})

EMPTY_KEY = wp.constant(wp.uint64(0xFFFFFFFFFFFFFFFF))
DEPTH_UNITS_PER_M = wp.constant(10000.0)


@wp.kernel
def zbuffer_points(
    points: wp.array(dtype=wp.vec4),
    R: wp.mat33,
    t: wp.vec3,
    cam: CameraParams,
    far: float,
    keys: wp.array2d(dtype=wp.uint64),
):
    i = wp.tid()
    pv = points[i]
    p = R * wp.vec3(pv[0], pv[1], pv[2]) + t
    if p[2] >= far:
        return
    q = project_cam(p, cam)
    if q[2] == 0.0:
        return
    px = int(wp.floor(q[0] + 0.5))
    py = int(wp.floor(q[1] + 0.5))
    if px < 0 or py < 0 or px >= cam.width or py >= cam.height:
        return
    key = (wp.uint64(p[2] * DEPTH_UNITS_PER_M) << wp.uint64(32)) | wp.uint64(i)
    wp.atomic_min(keys, py, px, key)


@wp.kernel
def resolve_zbuffer(
    keys: wp.array2d(dtype=wp.uint64),
    points: wp.array(dtype=wp.vec4),
    R: wp.mat33,
    t: wp.vec3,
    pixel_points: wp.array2d(dtype=wp.vec4),
    pixel_index: wp.array2d(dtype=wp.int32),
):
    """Per pixel: the winning point in the camera frame and its value (x, y, z, v); z = 0 when empty."""
    y, x = wp.tid()
    k = keys[y, x]
    if k == EMPTY_KEY:
        pixel_points[y, x] = wp.vec4(0.0, 0.0, 0.0, 0.0)
        pixel_index[y, x] = -1
        return
    i = int(k & wp.uint64(0xFFFFFFFF))
    pv = points[i]  # one aligned 16-byte gather: local xyz and the point's value
    p = R * wp.vec3(pv[0], pv[1], pv[2]) + t
    pixel_points[y, x] = wp.vec4(p[0], p[1], p[2], pv[3])
    pixel_index[y, x] = i


@wp.kernel
def set_point_values(values: wp.array(dtype=float), points: wp.array(dtype=wp.vec4)):
    """Write per-point values into the w component of (x, y, z, value) points."""
    i = wp.tid()
    p = points[i]
    points[i] = wp.vec4(p[0], p[1], p[2], values[i])
