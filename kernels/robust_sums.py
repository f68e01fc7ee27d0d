"""Per-sample sums of a robust cost's terms for a linear model r = r0 + J x of C rows a sample, in float64.

For each row, z = (r / f)^2 and SciPy least_squares' loss rho (LOSS_IDS) with rho' and rho''. sums[k, i]
holds term k of sample i, summed over its C rows: sum rho (k = 0); the gradient sum rho' r J (k = 1-6); the
cost's Hessian sum (rho' + 2 z rho'') J^T J (k = 7-42, row-major 6 x 6); the reweighted sum rho' J^T J (k =
43-78). Adding each term over the samples (on the host, in a fixed order) gives what a Newton step needs,
without moving the (N, C, 6) Jacobian off the device; sums[0] alone is contiguous, for the line search.

NumPy twin: roadreg.kernels.reference.robust_sums.
"""
import warp as wp

wp.set_module_options({"enable_backward": False})

LOSS_IDS = {"linear": 0, "soft_l1": 1, "huber": 2, "cauchy": 3, "arctan": 4}
SUM_TERMS = 79

vec6d = wp.types.vector(length=6, dtype=wp.float64)
mat66d = wp.types.matrix(shape=(6, 6), dtype=wp.float64)


@wp.func
def loss_terms(z: wp.float64, loss: int) -> wp.vec3d:
    """(rho, rho', rho'') at z >= 0."""
    one = wp.float64(1.0)
    if loss == 1:
        s = wp.sqrt(one + z)
        return wp.vec3d(wp.float64(2.0) * (s - one), one / s, wp.float64(-0.5) / (s * s * s))
    if loss == 2:
        if z <= one:
            return wp.vec3d(z, one, wp.float64(0.0))
        s = wp.sqrt(z)
        return wp.vec3d(wp.float64(2.0) * s - one, one / s, wp.float64(-0.5) / (s * s * s))
    if loss == 3:
        return wp.vec3d(wp.log(one + z), one / (one + z), -one / ((one + z) * (one + z)))
    if loss == 4:
        q = one + z * z
        return wp.vec3d(wp.atan(z), one / q, wp.float64(-2.0) * z / (q * q))
    return wp.vec3d(z, one, wp.float64(0.0))


@wp.func
def jacobian_row(jacobian: wp.array3d(dtype=float), i: int, c: int) -> vec6d:
    """Row c of sample i's Jacobian, float64."""
    j = vec6d()
    for k in range(6):
        j[k] = wp.float64(jacobian[i, c, k])
    return j


@wp.kernel
def robust_sums(
    residual: wp.array2d(dtype=float),
    jacobian: wp.array3d(dtype=float),
    x: vec6d,
    loss: int,
    f_scale: wp.float64,
    cost_only: int,
    sums: wp.array2d(dtype=wp.float64),
):
    """Sample i's terms into sums[:, i]; with cost_only != 0, sums[0, i] alone (the line search's trials)."""
    i = wp.tid()
    rho_sum = wp.float64(0.0)
    g = vec6d()
    H = mat66d()
    H_irls = mat66d()
    for c in range(residual.shape[1]):
        j = jacobian_row(jacobian, i, c)
        r = wp.float64(residual[i, c]) + wp.dot(j, x)
        z = (r / f_scale) * (r / f_scale)
        terms = loss_terms(z, loss)
        rho_sum += terms[0]
        if cost_only == 0:
            g += (terms[1] * r) * j
            JJ = wp.outer(j, j)
            H += (terms[1] + wp.float64(2.0) * z * terms[2]) * JJ
            H_irls += terms[1] * JJ
    sums[0, i] = rho_sum
    if cost_only != 0:
        return
    for k in range(6):
        sums[1 + k, i] = g[k]
        for m in range(6):
            sums[7 + 6 * k + m, i] = H[k, m]
            sums[43 + 6 * k + m, i] = H_irls[k, m]
