"""Sums for correlating fixed samples' values with an image while the camera moves by each of many offsets.

Sample i sits at X_i in the camera frame of a pose and carries a value a_i; its pixel there is p0_i. With
the camera centre moved by offset d_k (camera frame, metres, no rotation) it projects at
p = project(X_i - d_k) (kernels.camera.project_cam, distortion included); where p lies inside the image the
bilinear value b = image(p) (pixel centres at integers) pairs with a_i. Per offset, in float64:
sums[k] = (n, sum a, sum b, sum a^2, sum b^2, sum a b, sum |p - p0|), all that a Pearson correlation and the
mean image displacement need.

NumPy twin: roadreg.kernels.reference.shift_sums.
"""
import warp as wp

from roadreg.kernels.camera import CameraParams, project_cam

wp.set_module_options({"enable_backward": False})

SHIFT_SUM_TERMS = 7


@wp.func
def bilinear(image: wp.array2d(dtype=float), u: float, v: float) -> float:
    """image at (u, v), 0 <= u < width - 1 and 0 <= v < height - 1."""
    x0 = int(wp.floor(u))
    y0 = int(wp.floor(v))
    fx = u - float(x0)
    fy = v - float(y0)
    top = image[y0, x0] * (1.0 - fx) + image[y0, x0 + 1] * fx
    bottom = image[y0 + 1, x0] * (1.0 - fx) + image[y0 + 1, x0 + 1] * fx
    return top * (1.0 - fy) + bottom * fy


@wp.kernel
def shift_sums(
    points_cam: wp.array(dtype=wp.vec3),
    values: wp.array(dtype=float),
    pixels: wp.array(dtype=wp.vec2),
    offsets_cam: wp.array(dtype=wp.vec3),
    cam: CameraParams,
    image: wp.array2d(dtype=float),
    sums: wp.array2d(dtype=wp.float64),
):
    """Offset k's sums into sums[k]; one thread per offset, a loop over the samples."""
    k = wp.tid()
    d = offsets_cam[k]
    w = float(image.shape[1] - 1)
    h = float(image.shape[0] - 1)
    n = wp.float64(0.0)
    sa = wp.float64(0.0)
    sb = wp.float64(0.0)
    saa = wp.float64(0.0)
    sbb = wp.float64(0.0)
    sab = wp.float64(0.0)
    disp = wp.float64(0.0)
    for i in range(points_cam.shape[0]):
        q = project_cam(points_cam[i] - d, cam)
        if q[2] > 0.0 and q[0] >= 0.0 and q[0] < w and q[1] >= 0.0 and q[1] < h:
            a = wp.float64(values[i])
            b = wp.float64(bilinear(image, q[0], q[1]))
            n += wp.float64(1.0)
            sa += a
            sb += b
            saa += a * a
            sbb += b * b
            sab += a * b
            disp += wp.float64(wp.length(wp.vec2(q[0], q[1]) - pixels[i]))
    sums[k, 0] = n
    sums[k, 1] = sa
    sums[k, 2] = sb
    sums[k, 3] = saa
    sums[k, 4] = sbb
    sums[k, 5] = sab
    sums[k, 6] = disp
