"""Newton's method on the robust cost of a model linear in six parameters: the cost SciPy's least_squares
minimises with the same loss and f_scale, for the feature-metric alignment's linearised solves
(roadreg.refine.features).

Those solves have 256,000 residuals (4,000 samples x 64 descriptor channels), and least_squares' trust region
takes an SVD of the whole M x 6 Jacobian at every step: 13.5 s of a 77 s hku-mlcc registration on this
machine. Newton's steps need only the 6 x 6 Hessian and reach the same minimum (4e-8 apart in the
parameters on hku-mlcc's solves) in three or four steps, 4-7 times sooner (benchmarks/RESULTS.md, stop 26).
HostLinearModel sums the cost's terms in NumPy; on CUDA the alignment's solves sum them by a kernel on the
device instead (DeviceLinearModel), so that the Jacobian does not come to the host.
"""
from __future__ import annotations

import numpy as np

from roadreg.device import init_warp

LOSSES = ("linear", "soft_l1", "huber", "cauchy", "arctan")  # SciPy least_squares' names and definitions


def loss_and_derivatives(z: np.ndarray, loss: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """rho(z), rho'(z) and rho''(z) of SciPy's loss `loss` at z = (r / f_scale)^2 >= 0, each (M,)."""
    if loss == "linear":
        return z, np.ones_like(z), np.zeros_like(z)
    if loss == "soft_l1":
        s = np.sqrt(1.0 + z)
        return 2.0 * (s - 1.0), 1.0 / s, -0.5 / s**3
    if loss == "huber":
        inner = z <= 1.0
        sz = np.sqrt(np.where(inner, 1.0, z))
        return (np.where(inner, z, 2.0 * sz - 1.0), np.where(inner, 1.0, 1.0 / sz),
                np.where(inner, 0.0, -0.5 / sz**3))
    if loss == "cauchy":
        return np.log1p(z), 1.0 / (1.0 + z), -1.0 / (1.0 + z) ** 2
    if loss == "arctan":
        return np.arctan(z), 1.0 / (1.0 + z**2), -2.0 * z / (1.0 + z**2) ** 2
    raise ValueError(f"unknown loss {loss!r}; expected one of {', '.join(LOSSES)}")


class HostLinearModel:
    """The robust cost 0.5 sum f^2 rho(((r0 + J x) / f)^2) of r0 (M,) + J (M, 6) x, f = f_scale, on the host."""

    def __init__(self, r0: np.ndarray, J: np.ndarray, loss: str, f_scale: float):
        self.r0, self.Jt, self.loss, self.f_scale = r0, np.ascontiguousarray(J.T), loss, f_scale

    def at(self, x: np.ndarray) -> tuple[float, tuple]:
        """The cost at x, and there r (M,), z = (r / f)^2, rho'(z) and rho''(z): what the next step needs."""
        r = self.r0 + x @ self.Jt
        z = (r / self.f_scale) ** 2
        rho, rho1, rho2 = loss_and_derivatives(z, self.loss)
        return 0.5 * self.f_scale**2 * float(np.sum(rho)), (r, z, rho1, rho2)

    def step(self, state: tuple) -> np.ndarray:
        """The Newton step (6,) from the point whose `at` state this is."""
        r, z, rho1, rho2 = state
        Jt = self.Jt
        return _newton_step((Jt * (rho1 + 2.0 * z * rho2)) @ Jt.T, lambda: (Jt * rho1) @ Jt.T, Jt @ (rho1 * r))


class DeviceLinearModel:
    """The same cost for residuals (N, C) and their Jacobian (N, C, 6) left in Warp arrays on their device:
    the kernel roadreg.kernels.robust_sums sums each sample's terms there, and only those sums come to the
    host, where they are added in a fixed order (atomics on the device would add them in a varying one)."""

    def __init__(self, residual, jacobian, loss: str, f_scale: float):
        from roadreg.kernels.robust_sums import LOSS_IDS, SUM_TERMS

        if loss not in LOSS_IDS:
            raise ValueError(f"unknown loss {loss!r}; expected one of {', '.join(LOSSES)}")
        self.wp = init_warp()
        self.residual, self.jacobian, self.loss, self.f_scale = residual, jacobian, LOSS_IDS[loss], f_scale
        self.sums = self.wp.empty((SUM_TERMS, residual.shape[0]), dtype=self.wp.float64, device=residual.device)

    def _sums(self, x: np.ndarray, cost_only: bool) -> np.ndarray:
        from roadreg.kernels.robust_sums import robust_sums, vec6d

        self.wp.launch(kernel=robust_sums, dim=self.residual.shape[0],
                       inputs=[self.residual, self.jacobian, vec6d(*np.asarray(x, np.float64)), self.loss,
                               self.wp.float64(self.f_scale), int(cost_only)], outputs=[self.sums],
                       device=self.residual.device)
        return self.sums[0].numpy().sum() if cost_only else self.sums.numpy().sum(axis=1)

    def at(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """The cost at x, and x: the next step sums the rest there."""
        return 0.5 * self.f_scale**2 * float(self._sums(x, cost_only=True)), np.array(x, np.float64)

    def step(self, x: np.ndarray) -> np.ndarray:
        """The Newton step (6,) from x."""
        s = self._sums(x, cost_only=False)
        return _newton_step(s[7:43].reshape(6, 6), lambda: s[43:].reshape(6, 6), s[1:7])


def minimise(model: HostLinearModel | DeviceLinearModel, max_steps: int = 20, tol: float = 1e-8) -> np.ndarray:
    """x (6,) minimising the model's robust cost, from x = 0.

    Each step solves with the cost's Hessian J^T diag(rho' + 2 z rho'') J, or with the always positive
    J^T diag(rho') J (a reweighted least-squares step) where outliers make the first indefinite, and halves
    until the cost does not rise. Stops after max_steps, or when a step changes the cost by less than tol of it
    or x by less than tol (tol + |x|), as least_squares' ftol and xtol do.
    """
    x = np.zeros(6)
    c, state = model.at(x)
    for _ in range(max_steps):
        step = model.step(state)
        t = 1.0
        for _ in range(30):
            trial, trial_state = model.at(x + t * step)
            if trial <= c:
                break
            t *= 0.5
        if not trial <= c:  # no step lowers the cost: x is its minimum to rounding
            break
        dx = t * step
        x = x + dx
        converged = c - trial <= tol * c or np.linalg.norm(dx) <= tol * (tol + np.linalg.norm(x))
        c, state = trial, trial_state
        if converged:
            break
    return x


def _newton_step(H: np.ndarray, H_irls, g: np.ndarray) -> np.ndarray:
    """-H^-1 g where H (6, 6) is positive definite (its Cholesky factor exists), else -H_irls()^-1 g (least
    squares) with the reweighted H_irls() (6, 6)."""
    try:
        np.linalg.cholesky(H)
        return -np.linalg.solve(H, g)
    except np.linalg.LinAlgError:
        return -np.linalg.lstsq(H_irls(), g, rcond=None)[0]
