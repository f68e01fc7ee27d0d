"""Project points and keep the nearest per pixel: a 64-bit atomic min of (depth, index).

The key packs camera depth in 0.1 mm units above the 32-bit point index, so the
winner is the nearest point and, on equal quantised depth, the lowest index:
deterministic on every device. Points are vec4 (local x, y, z, value) so that the
resolve pass gathers each winner with one aligned 16-byte load.

The renderer stores the points in Morton (Z-curve) order of their position
(`morton_codes`, then a radix sort): points next to each other in memory then
land next to each other in the image, so a warp's atomics and the resolve's
gathers hit the same cache lines instead of 32 random ones. Indices in keys are
storage indices; the resolve pass maps them back to the cloud's own order.
NumPy twins: roadreg.kernels.reference.zbuffer, resolve, morton_codes.
"""
import warp as wp

from roadreg.kernels.camera import CameraParams, project_cam

# Forward only: no gradients are taken, and skipping the adjoint halves compile time.
wp.set_module_options({"enable_backward": False})

EMPTY_KEY = wp.constant(wp.uint64(0xFFFFFFFFFFFFFFFF))
DEPTH_UNITS_PER_M = wp.constant(10000.0)
MORTON_BITS = 10  # per axis (spread_bits spreads 10): 30-bit codes, a 1024^3 grid over the cloud's bounding box
MORTON_CELLS = 1 << MORTON_BITS
MORTON_MAX_CELL = wp.constant(MORTON_CELLS - 1)


@wp.func
def spread_bits(v: wp.uint32) -> wp.uint32:
    """The low 10 bits of v moved to every third bit (bit k to bit 3k)."""
    v = (v * wp.uint32(0x00010001)) & wp.uint32(0xFF0000FF)
    v = (v * wp.uint32(0x00000101)) & wp.uint32(0x0F00F00F)
    v = (v * wp.uint32(0x00000011)) & wp.uint32(0xC30C30C3)
    v = (v * wp.uint32(0x00000005)) & wp.uint32(0x49249249)
    return v


@wp.kernel
def morton_codes(
    points: wp.array(dtype=wp.vec4),
    lo: wp.vec3,
    cells_per_m: float,
    codes: wp.array(dtype=wp.int32),
    index: wp.array(dtype=wp.int32),
):
    """Per point: its 30-bit Morton code on a 1024^3 grid from lo (x in the lowest bit), and its own index."""
    i = wp.tid()
    pv = points[i]
    c = (wp.vec3(pv[0], pv[1], pv[2]) - lo) * cells_per_m
    cx = wp.uint32(wp.clamp(int(c[0]), 0, MORTON_MAX_CELL))
    cy = wp.uint32(wp.clamp(int(c[1]), 0, MORTON_MAX_CELL))
    cz = wp.uint32(wp.clamp(int(c[2]), 0, MORTON_MAX_CELL))
    code = spread_bits(cx) | (spread_bits(cy) << wp.uint32(1)) | (spread_bits(cz) << wp.uint32(2))
    codes[i] = wp.int32(code)
    index[i] = i


@wp.kernel
def gather_points(src: wp.array(dtype=wp.vec4), order: wp.array(dtype=wp.int32), dst: wp.array(dtype=wp.vec4)):
    i = wp.tid()
    dst[i] = src[order[i]]


@wp.kernel
def zbuffer_points(
    points: wp.array(dtype=wp.vec4),
    first: int,
    R: wp.mat33,
    t: wp.vec3,
    cam: CameraParams,
    far: float,
    keys: wp.array2d(dtype=wp.uint64),
):
    """Points first, first + 1, ... (the launch's range of points) into keys. The CPU's atomics are plain
    read-modify-writes, so there each thread's range of points goes into its own keys, then `merge_keys`."""
    i = wp.tid() + first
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
def merge_keys(keys: wp.array2d(dtype=wp.uint64), other: wp.array2d(dtype=wp.uint64), row0: int):
    """keys = min(keys, other) per pixel: two z-buffers of disjoint point ranges as one of them all. The launch
    covers the rows from row0."""
    band_y, x = wp.tid()
    y = band_y + row0
    keys[y, x] = wp.min(keys[y, x], other[y, x])


@wp.kernel
def resolve_zbuffer(
    keys: wp.array2d(dtype=wp.uint64),
    points: wp.array(dtype=wp.vec4),
    order: wp.array(dtype=wp.int32),
    R: wp.mat33,
    t: wp.vec3,
    pixel_points: wp.array2d(dtype=wp.vec4),
    pixel_index: wp.array2d(dtype=wp.int32),
    row0: int,
):
    """Per pixel: the winning point in the camera frame and its value (x, y, z, v), z = 0 when empty, and its
    index in the cloud (order[storage index]), -1 when empty. The launch covers the rows from row0."""
    band_y, x = wp.tid()
    y = band_y + row0
    k = keys[y, x]
    if k == EMPTY_KEY:
        pixel_points[y, x] = wp.vec4(0.0, 0.0, 0.0, 0.0)
        pixel_index[y, x] = -1
        return
    i = int(k & wp.uint64(0xFFFFFFFF))
    pv = points[i]  # one aligned 16-byte gather: local xyz and the point's value
    p = R * wp.vec3(pv[0], pv[1], pv[2]) + t
    pixel_points[y, x] = wp.vec4(p[0], p[1], p[2], pv[3])
    pixel_index[y, x] = order[i]


@wp.kernel
def set_point_values(values: wp.array(dtype=float), order: wp.array(dtype=wp.int32), points: wp.array(dtype=wp.vec4)):
    """Write per-point values (in the cloud's order) into the w component of the stored (x, y, z, value) points."""
    i = wp.tid()
    p = points[i]
    points[i] = wp.vec4(p[0], p[1], p[2], values[order[i]])
