"""Newton's method on the robust cost of a model linear in six parameters: the cost SciPy's least_squares
minimises with the same loss and f_scale, for the feature-metric alignment's linearised solves
(roadreg.refine.features).

Those solves have 256,000 residuals (4,000 samples x 64 descriptor channels), and least_squares' trust region
takes an SVD of the whole M x 6 Jacobian at every step: 13.5 s of a 77 s hku-mlcc registration on this
machine. Newton's steps need only the 6 x 6 Hessian and reach the same minimum (4e-8 apart in the
parameters on hku-mlcc's solves) in three or four steps, 4-7 times sooner (benchmarks/RESULTS.md, stop 26).
"""
from __future__ import annotations

import numpy as np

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


def robust_linear_solve(r0: np.ndarray, J: np.ndarray, loss: str, f_scale: float, max_steps: int = 20,
                        tol: float = 1e-8) -> np.ndarray:
    """x (6,) minimising 0.5 sum f^2 rho(((r0 + J x) / f)^2), f = f_scale, from x = 0; r0 (M,), J (M, 6).

    Each step solves with the cost's Hessian J^T diag(rho' + 2 z rho'') J, or with the always positive
    J^T diag(rho') J (a reweighted least-squares step) where outliers make the first indefinite, and halves
    until the cost does not rise. Stops after max_steps, or when a step changes the cost by less than tol of it
    or x by less than tol (tol + |x|), as least_squares' ftol and xtol do.
    """
    Jt = np.ascontiguousarray(J.T)
    x = np.zeros(Jt.shape[0])

    def at(x_: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The cost at x_, and there r (M,), z = (r / f)^2, rho'(z) and rho''(z): what the next step needs."""
        r = r0 + x_ @ Jt
        z = (r / f_scale) ** 2
        rho, rho1, rho2 = loss_and_derivatives(z, loss)
        return 0.5 * f_scale**2 * float(np.sum(rho)), r, z, rho1, rho2

    c, r, z, rho1, rho2 = at(x)
    for _ in range(max_steps):
        step = _newton_step(Jt, rho1 + 2.0 * z * rho2, rho1, Jt @ (rho1 * r))
        t = 1.0
        for _ in range(30):
            trial = at(x + t * step)
            if trial[0] <= c:
                break
            t *= 0.5
        if not trial[0] <= c:  # no step lowers the cost: x is its minimum to rounding
            break
        dx = t * step
        x = x + dx
        converged = c - trial[0] <= tol * c or np.linalg.norm(dx) <= tol * (tol + np.linalg.norm(x))
        c, r, z, rho1, rho2 = trial
        if converged:
            break
    return x


def _newton_step(Jt: np.ndarray, curvature: np.ndarray, rho1: np.ndarray, g: np.ndarray) -> np.ndarray:
    """-H^-1 g with H = Jt diag(curvature) Jt^T where that is positive definite (its Cholesky factor exists), else
    with Jt diag(rho1) Jt^T."""
    H = (Jt * curvature) @ Jt.T
    try:
        np.linalg.cholesky(H)
        return -np.linalg.solve(H, g)
    except np.linalg.LinAlgError:
        return -np.linalg.lstsq((Jt * rho1) @ Jt.T, g, rcond=None)[0]
