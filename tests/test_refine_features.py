"""Feature-metric refinement: the residual and robust-sum kernels vs their twins, the Jacobian vs finite
differences, the dense map's cell convention, the linearised robust solve vs least_squares (on the host, and
summed by the kernel), convergence on a geometry-only cloud and failure with a reason."""
import numpy as np
import pytest
from conftest import warp_devices
from roadreg.kernels import reference as ref
from scipy.optimize import least_squares

from roadreg.errors import InputError
from roadreg.match.base import DenseFeatures
from roadreg.pose import Pose, se3_exp
from roadreg.refine import RefineOptions, refine
from roadreg.refine.robust import LOSSES, DeviceLinearModel, HostLinearModel, loss_and_derivatives, minimise

FX, FY, CX, CY = 500.0, 505.0, 319.5, 239.5  # a 640 x 480 pinhole camera
SX = SY = 1.0 / 8.0  # one cell per 8 x 8 px: an 80 x 60 map


def _points(rng, n):
    """World points in front of the identity camera, some projecting off the map and some behind it."""
    pts = np.c_[rng.uniform(-0.7, 0.7, (n, 2)) * 12.0, rng.uniform(4.0, 30.0, n)]
    pts[: n // 10, 2] *= -1.0  # behind
    return pts


def _affine_maps(rng, channels=8):
    """Maps linear in the cell coordinates: bilinear sampling and central differences are exact on them."""
    y, x = np.mgrid[0:60, 0:80].astype(np.float64)
    a, b, d = rng.normal(size=(3, channels))
    feats = x[..., None] * a + y[..., None] * b + d
    return feats, np.broadcast_to(a, feats.shape).copy(), np.broadcast_to(b, feats.shape).copy()


@pytest.mark.parametrize("device", warp_devices())
def test_feature_residual_kernel_matches_twin(device, rng):
    import warp as wp
    from roadreg.kernels.feature_residual import feature_residual

    pts = _points(rng, 3000)
    feats = rng.normal(size=(60, 80, 16))
    gx, gy = np.gradient(feats, axis=1), np.gradient(feats, axis=0)
    refs = rng.normal(size=(len(pts), 16))
    R = se3_exp(np.r_[0, 0, 0, 0.05, -0.1, 0.02])[:3, :3]
    t = np.array([0.2, -0.1, 0.5])
    n, c = refs.shape
    res = wp.zeros((n, c), dtype=float, device=device)
    jac = wp.zeros((n, c, 6), dtype=float, device=device)
    inside = wp.zeros(n, dtype=int, device=device)
    f32 = [a.astype(np.float32) for a in (pts, R, t, feats, gx, gy, refs)]
    wp.launch(kernel=feature_residual, dim=n,
              inputs=[wp.array(f32[0], dtype=wp.vec3, device=device), wp.mat33(*f32[1].ravel()), wp.vec3(*f32[2]),
                      FX, FY, CX, CY, SX, SY] + [wp.array(a, dtype=float, device=device) for a in f32[3:]],
              outputs=[res, jac, inside], device=device)
    r_ref, J_ref, in_ref = ref.feature_residual(*f32[:3], FX, FY, CX, CY, SX, SY, *f32[3:])
    in_warp = inside.numpy().astype(bool)
    # the random cases hold samples behind, off and on the map; a cell coordinate within float32 rounding of a
    # cell's edge may fall either side, so the flags may differ on a handful
    assert 0.3 * n < in_ref.sum() < 0.95 * n and np.count_nonzero(in_warp != in_ref) <= 3
    both = in_warp & in_ref
    assert np.abs(res.numpy()[both] - r_ref[both]).max() < 1e-4 * np.abs(r_ref).max()
    assert np.abs(jac.numpy()[both] - J_ref[both]).max() < 1e-4 * np.abs(J_ref).max()
    assert not res.numpy()[~in_warp].any() and not jac.numpy()[~in_warp].any()


def test_feature_jacobian_matches_finite_differences(rng):
    pts = _points(rng, 400)
    feats, gx, gy = _affine_maps(rng)
    refs = rng.normal(size=(len(pts), feats.shape[2]))
    T = se3_exp(np.r_[0.1, -0.05, 0.2, 0.02, 0.03, -0.01])

    def residual(delta):
        Td = se3_exp(delta) @ T
        return ref.feature_residual(pts, Td[:3, :3], Td[:3, 3], FX, FY, CX, CY, SX, SY, feats, gx, gy, refs)

    r, J, inside = residual(np.zeros(6))
    h = 1e-6
    numeric = np.stack([(residual(h * e)[0] - residual(-h * e)[0]) / (2 * h) for e in np.eye(6)], 2)
    assert inside.sum() > 200
    # exact on affine maps up to the central difference's rounding: 1e-6 of the Jacobian's scale
    assert np.abs(numeric[inside] - J[inside]).max() < 1e-6 * np.abs(J).max()


def test_dense_map_cells_sit_as_in_an_area_resize():
    """A map of 80 x 60 cells over a 640 x 480 image: cell (i, j) covers pixels 8i..8i+7, so its centre is at
    pixel 8i + 3.5, and the map's own derivatives are one per cell."""
    y, x = np.mgrid[0:60, 0:80].astype(np.float32)
    dense = DenseFeatures.from_map(np.stack([x + 1.0, y + 1.0]), (640, 480))
    assert dense.cells_per_px == (0.125, 0.125)
    # from_map makes each cell a unit vector; the ratio of the two channels is then the cells' ratio
    uv = np.array([[3.5, 3.5], [43.5, 83.5], [300.0, 200.0]])
    at = dense.at(uv)
    cell = (uv + 0.5) * 0.125 - 0.5
    assert np.allclose(at[:, 1] / at[:, 0], (cell[:, 1] + 1) / (cell[:, 0] + 1), rtol=2e-3)
    assert np.allclose(np.linalg.norm(dense.feats, axis=2), 1.0, atol=1e-6)
    # derivatives are per cell: at cell (5, 10)'s centre, half the difference of its two neighbours
    d = dense.at(np.array([[8 * 10 + 3.5, 8 * 5 + 3.5]]), dense.grad_x)[0]
    assert np.allclose(d, (dense.feats[5, 11] - dense.feats[5, 9]) / 2, atol=1e-6)


@pytest.mark.parametrize("loss", LOSSES)
def test_loss_derivatives_match_finite_differences(loss):
    z = np.r_[np.linspace(0.01, 0.99, 25), np.linspace(1.01, 40.0, 25)]  # either side of huber's kink at 1
    h = 1e-6
    _, d1, d2 = loss_and_derivatives(z, loss)
    up, down = loss_and_derivatives(z + h, loss), loss_and_derivatives(z - h, loss)
    assert np.allclose(d1, (up[0] - down[0]) / (2 * h), rtol=1e-6, atol=1e-9)
    assert np.allclose(d2, (up[1] - down[1]) / (2 * h), rtol=1e-5, atol=1e-8)
    assert np.allclose(loss_and_derivatives(np.zeros(1), loss)[:2], [[0.0], [1.0]])  # SciPy's normalisation


def robust_linear_solve(r0: np.ndarray, J: np.ndarray, loss: str, f_scale: float, max_steps: int = 20,
                        tol: float = 1e-8) -> np.ndarray:
    """x (6,) minimising the robust cost of r0 (M,) + J (M, 6) x on the host."""
    return minimise(HostLinearModel(r0, J, loss, f_scale), max_steps, tol)


@pytest.mark.parametrize("loss", LOSSES)
def test_robust_linear_solve_finds_least_squares_minimum(loss, rng):
    m, f = 20_000, 0.2
    J = rng.normal(size=(m, 6)) * np.r_[30.0, 30.0, 10.0, 800.0, 800.0, 300.0]  # a pose Jacobian's spread of scales
    x_true = rng.normal(size=6) * 1e-3
    r0 = -J @ x_true + rng.normal(scale=0.05, size=m)
    outliers = rng.random(m) < 0.3
    r0[outliers] += rng.uniform(-3.0, 3.0, outliers.sum())
    x = robust_linear_solve(r0, J, loss, f)
    ls = least_squares(lambda d: r0 + J @ d, np.zeros(6), jac=lambda d: J, loss=loss, f_scale=f, method="trf",
                       x_scale="jac", ftol=1e-14, xtol=1e-14, gtol=1e-14, max_nfev=500)

    def cost(d):
        return 0.5 * f**2 * loss_and_derivatives(((r0 + J @ d) / f) ** 2, loss)[0].sum()

    assert ls.success
    # one minimum: the parameters agree to 1e-6 of their size, and Newton's cost is not above least_squares'
    assert np.abs(x - ls.x).max() < 1e-6 * np.abs(ls.x).max()
    assert cost(x) <= cost(ls.x) * (1 + 1e-12)
    if loss != "linear":  # the robust losses see through 30 % outliers to within 2 % of the offset
        assert np.abs(x - x_true).max() < 0.02 * np.abs(x_true).max()


def test_robust_linear_solve_leaves_an_unseen_parameter_alone(rng):
    J = rng.normal(size=(5000, 6)) * np.r_[30.0, 30.0, 10.0, 800.0, 800.0, 0.0]  # the residuals do not see x[5]
    x_true = np.r_[rng.normal(size=5) * 1e-3, 0.0]
    r0 = -J @ x_true + rng.normal(scale=0.05, size=5000)
    x = robust_linear_solve(r0, J, "cauchy", 0.2)
    # a singular Hessian: the minimum-norm step leaves x[5] at 0; with every residual and row zero, no step at all
    assert x[5] == 0.0 and np.abs(x - x_true).max() < 0.02 * np.abs(x_true).max()
    assert not robust_linear_solve(np.zeros(100), np.zeros((100, 6)), "cauchy", 0.2).any()


def _float32_problem(rng, n: int, c: int):
    """Residuals (n, c) and Jacobian (n, c, 6), float32 as the feature kernel leaves them, of a pose offset with
    30 % outliers, so that huber and arctan are tested past their bends."""
    J = (rng.normal(size=(n, c, 6)) * np.r_[30.0, 30.0, 10.0, 800.0, 800.0, 300.0]).astype(np.float32)
    r0 = -J @ (rng.normal(size=6) * 1e-3) + rng.normal(scale=0.05, size=(n, c))
    outliers = rng.random((n, c)) < 0.3
    r0[outliers] += rng.uniform(-3.0, 3.0, outliers.sum())
    return r0.astype(np.float32), J


@pytest.mark.parametrize("device", warp_devices())
@pytest.mark.parametrize("loss", LOSSES)
def test_robust_sums_kernel_matches_twin(device, loss, rng):
    import warp as wp
    from roadreg.kernels.robust_sums import LOSS_IDS, SUM_TERMS, robust_sums, vec6d

    assert tuple(LOSS_IDS) == LOSSES
    n, f = 400, 0.2
    r0, J = _float32_problem(rng, n, 16)
    x = rng.normal(size=6) * 1e-3
    want = ref.robust_sums(r0, J, x, loss, f)
    inputs = [wp.array(r0, dtype=float, device=device), wp.array(J, dtype=float, device=device), vec6d(*x),
              LOSS_IDS[loss], wp.float64(f)]
    for cost_only in (0, 1):
        sums = wp.zeros((SUM_TERMS, n), dtype=wp.float64, device=device)
        wp.launch(kernel=robust_sums, dim=n, inputs=inputs + [cost_only], outputs=[sums], device=device)
        got = sums.numpy()
        if cost_only:  # the cost's terms alone, the others left as they were
            assert np.allclose(got[0], want[0], rtol=1e-12, atol=0.0) and not got[1:].any()
        else:  # float64 sums of the same float32 inputs: equal to rounding, term by term (scales differ by 1e7)
            assert np.all(np.abs(got - want) <= 1e-11 * np.abs(want).max(axis=1, keepdims=True))


@pytest.mark.parametrize("device", warp_devices())
@pytest.mark.parametrize("loss", LOSSES)
def test_device_model_finds_the_host_model_minimum(device, loss, rng):
    import warp as wp

    r0, J = _float32_problem(rng, 2000, 16)
    host = robust_linear_solve(r0.reshape(-1).astype(np.float64), J.reshape(-1, 6).astype(np.float64), loss, 0.2,
                               max_steps=50, tol=1e-14)
    model = DeviceLinearModel(wp.array(r0, dtype=float, device=device), wp.array(J, dtype=float, device=device),
                              loss, 0.2)
    assert np.abs(minimise(model, 50, 1e-14) - host).max() < 1e-8 * np.abs(host).max()
    with pytest.raises(ValueError, match="unknown loss"):
        DeviceLinearModel(model.residual, model.jacobian, "l1", 0.2)


def test_features_bring_a_geometry_only_pose_back(shaded_scene):
    s, renderer, photo, start = shaded_scene
    out = refine(renderer, s.camera, photo, start, RefineOptions(method="features"))
    assert out.success, out.reason
    # from 1 deg / 0.19 m: measured 0.050 deg / 0.016 m, 97 % of the 4,000 samples within 4 px, 1.38 px RMS
    assert out.pose.rotation_error_deg(s.pose) < 0.1 and out.pose.centre_error_m(s.pose) < 0.04
    assert out.samples > 3000 and out.inlier_fraction > 0.9 and out.rms_px < 2.0
    assert 0 < out.sigma_rot_deg < 0.05 and 0 < out.sigma_trans_m < 0.02


def test_features_fail_with_a_reason(shaded_scene):
    s, renderer, photo, start = shaded_scene
    sky = Pose.from_heading(s.pose.centre_world, 0.0, -89.0, 0.0)  # looking straight up: nothing to lift
    out = refine(renderer, s.camera, photo, sky, RefineOptions(method="features", work_side=480))
    assert not out.success and out.pose is None and "pixels of the view show the cloud" in out.reason
    blank = np.full(photo.shape, 0.5, np.float32)
    flat = refine(renderer, s.camera, blank, start, RefineOptions(method="features", work_side=480))
    # a blank photo's map still varies a little (the network's borders): 4 % of the samples fit by chance
    assert not flat.success and flat.pose is None and "samples within 4.0 px" in flat.reason


def test_features_options_are_checked():
    for bad, named in (({"features_stride_px": 0}, "features_stride_px"),
                       ({"features_change_quantile": 1.0}, "features_change_quantile"),
                       ({"features_samples": 10}, "features_samples"), ({"features_lifts": 0}, "features_lifts"),
                       ({"features_rounds": 0}, "features_rounds"), ({"features_f_scale": 0.0}, "features_f_scale"),
                       ({"features_inlier_px": -1.0}, "features_inlier_px"),
                       ({"features_min_inliers": 1.0}, "features_min_inliers"),
                       ({"features_solver": "lm"}, "features_solver")):
        with pytest.raises(InputError, match=f"features options: need [^;]*{named}"):
            RefineOptions(**bad)
