"""Static optimisation frame by frame with SciPy, where the batched dual Newton method
of :mod:`.solver` does not apply or did not converge.

``lsq_linear`` for ``n = 2`` (the elastic problem as bounded least squares); otherwise
SLSQP on the n-norm, which has the same minimiser and stays well scaled, at the closest
reachable right-hand side; ``n = 1`` and ``n = inf`` as linear programmes solved with
HiGHS (``scipy.optimize.linprog``), one per frame.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize

from .solution import BatchSolution, ax

__all__ = ["linear_programmes", "norm_frame", "norm_frames", "solve_frame"]


def solve_frame(A, b, lb, ub, n, w, z0):
    """One frame with SciPy: for ``n = 2`` the elastic problem
    ``min sum z^2 + w |A z - b|^2`` (a bounded least-squares problem); otherwise the
    smallest n-norm at the closest reachable right-hand side.

    Variables with ``lb == ub`` (a muscle with no force to give at its length and speed,
    equal control bounds) are fixed there and their part moved to the right-hand side:
    ``lsq_linear`` refuses equal bounds, and the problem in the others is the same.
    """
    fixed = lb >= ub
    if fixed.any():
        z = lb.copy()
        free = ~fixed
        if free.any():
            z[free], ok, name = solve_frame(A[:, free], b - A[:, fixed] @ lb[fixed], lb[free],
                                          ub[free], n, w, z0[free])
            return z, ok, name
        return z, True, "lsq_linear" if n == 2.0 else "slsqp"
    m, p = A.shape
    if n == 2.0:
        rw = math.sqrt(w)
        M = np.vstack([rw * A, np.eye(p)])
        rhs = np.concatenate([rw * b, np.zeros(p)])
        res = optimize.lsq_linear(M, rhs, bounds=(lb, ub), method="bvls", tol=1e-14)
        return res.x, bool(res.success), "lsq_linear"

    # the closest reachable right-hand side (bounded least squares), then the smallest
    # n-norm there
    ls = optimize.lsq_linear(A, b, bounds=(lb, ub), method="bvls", tol=1e-14)
    target = A @ ls.x
    start = np.clip(z0, lb, ub)
    if np.max(np.abs(A @ start - target)) > 1e-6:
        start = ls.x
    z, ok = norm_frame(A, target, lb, ub, n, start)
    return z, ok, "slsqp"


def norm_frame(A, target, lb, ub, n, start):
    """``min ||z||_n  s.t.  A z = target`` within the bounds by SLSQP: the n-norm has
    the minimiser of ``sum |z|^n`` and stays well scaled where ``|z|^n`` underflows."""
    def norm(z):
        peak = np.max(np.abs(z))
        if peak == 0.0:
            return 0.0, np.zeros_like(z)
        r = np.abs(z) / peak
        total = np.sum(r**n)
        return peak * total ** (1.0 / n), np.sign(z) * r ** (n - 1) * total ** (1.0 / n - 1)

    res = optimize.minimize(norm, np.clip(start, lb, ub), jac=True, method="SLSQP",
                            bounds=list(zip(lb, ub, strict=True)),
                            constraints=[{"type": "eq", "fun": lambda z: A @ z - target,
                                          "jac": lambda z: A}],
                            options={"ftol": 1e-13, "maxiter": 1000})
    z = np.clip(res.x, lb, ub)
    ok = bool(res.success) and np.max(np.abs(A @ z - target)) <= 1e-7
    return (z if ok else np.clip(start, lb, ub)), ok


def norm_frames(A, b, lb, ub, n, quad: BatchSolution, scale, progress,
                cancel) -> BatchSolution:
    """Large exponents: every frame by SLSQP on the n-norm, from ``quad``, the batched
    quadratic solution, at its right-hand side where a frame is infeasible."""
    F, m, p = A.shape
    z = np.zeros((F, p))
    ok = np.zeros(F, bool)
    for f in range(F):
        cancel.check()
        progress(f, F, "static optimisation")
        feasible = np.max(np.abs(quad.violation[f])) <= 1e-6
        reach = b[f] if feasible else A[f] @ quad.z[f]
        z[f], ok[f] = norm_frame(A[f], reach, lb[f], ub[f], n, quad.z[f])
    lam = np.zeros((F, m))
    for f in range(F):  # multipliers from stationarity on the free variables
        free = (z[f] > lb[f] + 1e-12) & (z[f] < ub[f] - 1e-12)
        grad = n * np.sign(z[f]) * np.abs(z[f]) ** (n - 1)
        if free.any():
            lam[f] = np.linalg.lstsq(A[f][:, free].T, grad[free], rcond=None)[0]
    progress(F, F, "static optimisation")
    return BatchSolution(z=z, multipliers=lam / scale, violation=(b - ax(A, z)) * scale,
                         converged=ok, iterations=np.zeros(F, int), method=("slsqp",) * F)


def linear_programmes(A, b, lb, ub, n, scale, w, progress, cancel) -> BatchSolution:
    """``n = 1``: min sum |z|; ``n = inf``: min max |z|; elastic slacks with an L1
    weight; one HiGHS linear programme per frame."""
    F, m, p = A.shape
    z = np.zeros((F, p))
    lam = np.zeros((F, m))
    viol = np.zeros((F, m))
    ok = np.zeros(F, bool)
    big = math.sqrt(w)
    for f in range(F):
        cancel.check()
        progress(f, F, "static optimisation")
        zf, lf, vf, okf = _lp_frame(A[f], b[f], lb[f], ub[f], n, big)
        z[f], lam[f], viol[f], ok[f] = zf, lf, vf, okf
    progress(F, F, "static optimisation")
    return BatchSolution(z=z, multipliers=lam / scale, violation=viol * scale, converged=ok,
                         iterations=np.zeros(F, int), method=("highs",) * F)


def _lp_frame(A, b, lb, ub, n, big):
    m, p = A.shape
    # variables: z (p), s+ (m), s- (m), and t: |z| (p) for n = 1 or max |z| (1) for inf
    nt = p if n == 1.0 else 1
    c = np.concatenate([np.zeros(p), np.full(2 * m, big), np.ones(nt)])
    A_eq = np.hstack([A, np.eye(m), -np.eye(m), np.zeros((m, nt))])
    eye = np.eye(p)
    tcol = -np.eye(p) if n == 1.0 else -np.ones((p, 1))
    zeros = np.zeros((p, 2 * m))
    A_ub = np.vstack([np.hstack([eye, zeros, tcol]), np.hstack([-eye, zeros, tcol])])
    bounds = [(lo if np.isfinite(lo) else None, hi if np.isfinite(hi) else None)
              for lo, hi in zip(lb, ub, strict=True)]
    bounds += [(0, None)] * (2 * m) + [(0, None)] * nt
    res = optimize.linprog(c, A_ub=A_ub, b_ub=np.zeros(2 * p), A_eq=A_eq, b_eq=b,
                           bounds=bounds, method="highs")
    if res.x is None:
        return np.clip(np.zeros(p), lb, ub), np.zeros(m), b.copy(), False
    zf = res.x[:p]
    viol = res.x[p:p + m] - res.x[p + m:p + 2 * m]
    lam = -res.eqlin.marginals if res.eqlin is not None else np.zeros(m)
    return zf, -lam, viol, res.status == 0
