"""The batched solver of static optimisation: ``min sum |z|^n  s.t.  A z = b,
lb <= z <= ub`` for every frame at once (:func:`solve_batch`).

With the variables scaled so the objective is ``sum |z_i|^n``, each frame's problem has
the dual ``max_lambda min_{lb <= z <= ub} sum |z|^n - lambda' (A z - b)``, whose inner
minimiser is explicit: ``z(lambda) = clip(sign(y) (|y| / n)^(1 / (n - 1)), lb, ub)`` with
``y = A' lambda``. The dual is concave and piecewise smooth, so a semi-smooth Newton
method (generalised Hessian ``A diag(dz/dy) A'``, a batch of m x m solves) with an
exact line search (the root of the monotone directional derivative, Illinois method)
converges in a few steps (3-10 for gait2392's 157 frames, 23 constraints, 98
variables; some 30 where a frame is infeasible). Elastic slacks ``s`` with a large
quadratic weight are added to every constraint (``A z + s = b``): they keep the dual
Hessian non-singular, make every frame solvable, and their size at the solution
measures how far an infeasible frame is from the moments asked for. For ``n = 2`` a last
Newton step without the slacks, on the converged active set, makes feasible frames meet
their constraints to rounding. Frames that do not converge are restarted from their
nearest converged neighbour (warm start), and then solved one by one with SciPy
(:mod:`.fallback`), as are exponents above 8, where ``z(lambda)`` is too flat for
Newton, and ``n = 1`` and ``n = inf`` (linear programmes).
"""

from __future__ import annotations

import math

import numpy as np

from ..progress import CancelToken, ProgressCallback, no_progress
from .fallback import linear_programmes, norm_frames, solve_frame
from .solution import BatchSolution, at, ax

__all__ = ["SLACK_WEIGHT", "solve_batch"]

SLACK_WEIGHT = 1e8
"""Weight of the squared elastic slacks, in row-scaled units (rows scaled to unit
largest coefficient); a feasible frame's constraints hold to about ``1 / SLACK_WEIGHT``
of a unit-variable moment."""
_NEWTON_MAX_EXPONENT = 8.0  # above it the dual Newton stalls; frames go to SLSQP
_LINE_SEARCH_TOL = 1e-4  # relative decrease of the directional derivative accepted


def _inner(y, n, lb, ub):
    """Minimiser of ``|z|^n - y z`` over ``[lb, ub]`` and its slope dz/dy (0 at bounds)."""
    if n == 2.0:
        z0 = 0.5 * y
        slope = np.full(y.shape, 0.5)
    else:
        e = 1.0 / (n - 1.0)
        mag = (np.abs(y) / n) ** e
        z0 = np.sign(y) * mag
        with np.errstate(divide="ignore", invalid="ignore"):
            slope = np.where(np.abs(y) > 0, e * mag / np.abs(y), 0.0 if n < 2 else 1e12)
        slope = np.minimum(slope, 1e12)
    z = np.clip(z0, lb, ub)
    free = (z0 > lb) & (z0 < ub)
    return z, np.where(free, slope, 0.0)


def _dual(lam, A, b, lb, ub, n, w):
    """Dual value, gradient and the inner solution at ``lam`` (all frames of the batch)."""
    y = at(A, lam)
    z, slope = _inner(y, n, lb, ub)
    s = lam / (2.0 * w)
    value = np.sum(np.abs(z) ** n - y * z, axis=1) - np.sum(lam * s, axis=1) / 2.0 \
        + np.sum(lam * b, axis=1)
    grad = b - ax(A, z) - s
    return value, grad, z, slope


def _line_search(lam, d, A, b, lb, ub, n, w):
    """Exact maximisation of the concave dual along ``d``: the root of the decreasing
    directional derivative (piecewise linear for ``n = 2``) by the Illinois method, after
    growing the bracket [0, 1] where the full step is too short."""
    y0 = at(A, lam)
    e = at(A, d)
    c0 = np.sum(d * b, axis=1) - np.sum(lam * d, axis=1) / (2.0 * w)
    dd = np.sum(d * d, axis=1) / (2.0 * w)

    def dphi(t, rows=slice(None)):
        z, _ = _inner(y0[rows] + t[:, None] * e[rows], n, lb[rows], ub[rows])
        return c0[rows] - np.sum(e[rows] * z, axis=1) - t * dd[rows]

    F = lam.shape[0]
    lo = np.zeros(F)
    flo = dphi(lo)  # d . grad > 0
    hi = np.ones(F)
    fhi = dphi(hi)
    tol = _LINE_SEARCH_TOL * np.abs(flo)
    for _ in range(20):  # grow the bracket
        grow = fhi > 0.0
        if not grow.any():
            break
        lo, flo = np.where(grow, hi, lo), np.where(grow, fhi, flo)
        hi = np.where(grow, 4.0 * hi, hi)
        idx = np.flatnonzero(grow)
        fhi[idx] = dphi(hi[idx], idx)
    t = hi.copy()  # accepted where the directional derivative is already small
    active = (flo > 0.0) & (fhi < -tol)
    side = np.zeros(F)
    for _ in range(60):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        a, fa, bb, fb = lo[idx], flo[idx], hi[idx], fhi[idx]
        c = (a * fb - bb * fa) / (fb - fa)
        c = np.where((c > a) & (c < bb), c, 0.5 * (a + bb))
        fc = dphi(c, idx)
        pos = fc > 0.0
        s_i = side[idx]
        lo[idx] = np.where(pos, c, a)
        flo[idx] = np.where(pos, fc, np.where(s_i == -1, 0.5 * fa, fa))
        hi[idx] = np.where(pos, bb, c)
        fhi[idx] = np.where(pos, np.where(s_i == 1, 0.5 * fb, fb), fc)
        side[idx] = np.where(pos, 1, -1)
        t[idx] = c
        finished = (np.abs(fc) <= tol[idx]) | (hi[idx] - lo[idx] <= 1e-15 * hi[idx])
        active[idx[finished]] = False
    return t


def _newton(A, b, lb, ub, n, lam, *, w, tol, max_iter, cancel, progress, stage):
    """Semi-smooth Newton ascent on the dual for all frames of the batch."""
    F, m, _ = A.shape
    lam = lam.copy()
    iters = np.zeros(F, int)
    _, grad, z, slope = _dual(lam, A, b, lb, ub, n, w)
    eye = np.eye(m) / (2.0 * w)
    for it in range(1, max_iter + 1):
        cancel.check()
        done = np.max(np.abs(grad), axis=1) <= tol
        progress(int(done.sum()), F, stage)
        act = np.flatnonzero(~done)
        if act.size == 0:
            break
        Aa = A[act]
        H = np.matmul(Aa * slope[act][:, None, :], Aa.transpose(0, 2, 1)) + eye
        d = np.linalg.solve(H, grad[act][..., None])[..., 0]
        t = _line_search(lam[act], d, Aa, b[act], lb[act], ub[act], n, w)
        lam[act] += t[:, None] * d
        _, grad[act], z[act], slope[act] = _dual(lam[act], Aa, b[act], lb[act], ub[act], n, w)
        iters[act] = it
    done = np.max(np.abs(grad), axis=1) <= tol
    return lam, z, grad, done, iters


def _scale_rows(A, b):
    scale = np.max(np.abs(A), axis=2)  # (F, m)
    scale = np.where(scale > 0, scale, 1.0)
    return A / scale[..., None], b / scale, scale


def solve_batch(A, b, lb, ub, exponent: float = 2.0, *, tol: float = 1e-9,
                max_iter: int = 60, slack_weight: float = SLACK_WEIGHT,
                progress: ProgressCallback = no_progress,
                cancel: CancelToken | None = None) -> BatchSolution:
    """Solve ``min sum |z_i|^n  s.t.  A z = b,  lb <= z <= ub`` for every frame.

    Parameters
    ----------
    A : ndarray, shape (F, m, p)
    b : ndarray, shape (F, m)
    lb, ub : ndarray, broadcasting to (F, p)
        ``lb <= ub``; infinite bounds allowed (not for ``n = 1`` variables).
    exponent : float
        ``n``: 1 (linear programme), ``> 1`` (dual Newton), or ``inf`` (min-max).
    tol : float
        On the constraint residual in row-scaled units (rows scaled so their largest
        coefficient is 1).
    max_iter : int
        Newton iterations per pass.
    slack_weight : float
        Weight of the squared elastic slacks (row-scaled units).
    progress : callable ``(done, total, stage)``
    cancel : CancelToken, optional

    Returns
    -------
    BatchSolution
    """
    cancel = cancel or CancelToken()
    A = np.asarray(A, dtype=float)
    F, m, p = A.shape
    b = np.asarray(b, dtype=float).reshape(F, m)
    lb = np.broadcast_to(np.asarray(lb, float), (F, p)).copy()
    ub = np.broadcast_to(np.asarray(ub, float), (F, p)).copy()
    if np.any(lb > ub):
        raise ValueError("lower bounds above upper bounds")
    n = float(exponent)
    if not n >= 1.0:
        raise ValueError(f"exponent must be at least 1, got {exponent}")
    if m == 0 or F == 0:  # nothing asked of the variables: each at its smallest |z|
        z = np.clip(np.zeros((F, p)), lb, ub)
        return BatchSolution(z=z, multipliers=np.zeros((F, m)), violation=b.copy(),
                             converged=np.ones(F, bool), iterations=np.zeros(F, int),
                             method=("newton",) * F)
    As, bs, scale = _scale_rows(A, b)
    if n == 1.0 or math.isinf(n):
        return linear_programmes(As, bs, lb, ub, n, scale, slack_weight, progress, cancel)
    w = slack_weight
    if n > _NEWTON_MAX_EXPONENT:  # z(lambda) too flat for Newton: frame by frame
        quad = solve_batch(As, bs, lb, ub, 2.0, slack_weight=w, cancel=cancel)
        return norm_frames(As, bs, lb, ub, n, quad, scale, progress, cancel)
    # start: the bound-free quadratic solution, lambda = 2 (A A' + I / W)^-1 b
    gram = np.matmul(As, As.transpose(0, 2, 1)) / 2.0 + np.eye(m) / (2.0 * w)
    lam0 = np.linalg.solve(gram, bs[..., None])[..., 0]
    lam, z, grad, done, iters = _newton(As, bs, lb, ub, n, lam0, w=w, tol=tol,
                                        max_iter=max_iter, cancel=cancel, progress=progress,
                                        stage="static optimisation")
    method = np.array(["newton"] * F, dtype=object)
    if not done.all() and done.any():  # warm start from the nearest converged frame
        bad = np.flatnonzero(~done)
        good = np.flatnonzero(done)
        nearest = good[np.abs(good[None, :] - bad[:, None]).argmin(axis=1)]
        l2, z2, g2, d2, i2 = _newton(As[bad], bs[bad], lb[bad], ub[bad], n, lam[nearest],
                                     w=w, tol=tol, max_iter=max_iter, cancel=cancel,
                                     progress=no_progress, stage="")
        better = d2 | (np.max(np.abs(g2), 1) < np.max(np.abs(grad[bad]), 1))
        sel = bad[better]
        lam[sel], z[sel], grad[sel], done[sel] = l2[better], z2[better], g2[better], \
            d2[better]
        iters[sel] += i2[better]
        method[bad[d2]] = "warm-start"
    if n == 2.0 and done.any():
        lam, z = _polish(As, bs, lb, ub, lam, z, done)
    for f in np.flatnonzero(~done):  # one by one with SciPy
        cancel.check()
        z[f], ok, name = solve_frame(As[f], bs[f], lb[f], ub[f], n, w, z[f])
        method[f] = name
        grad[f] = bs[f] - As[f] @ z[f]
        lam[f] = 2.0 * w * grad[f]
        done[f] = ok
    violation = (bs - ax(As, z)) * scale  # the slacks, N m / N
    progress(F, F, "static optimisation")
    return BatchSolution(z=z, multipliers=lam / scale, violation=violation, converged=done,
                         iterations=iters, method=tuple(method))


def _polish(A, b, lb, ub, lam, z, done):
    """One Newton step without the slacks on the converged, feasible quadratic frames:
    with the active set fixed this solves the exact equality-constrained problem, so
    they meet their constraints to rounding; kept only where it keeps the active set and
    reduces the violation."""
    near = np.max(np.abs(b - ax(A, z)), axis=1) <= 1e-5  # feasible frames only
    idx = np.flatnonzero(done & near)
    Ai, bi, li, ui, zi, lami = A[idx], b[idx], lb[idx], ub[idx], z[idx], lam[idx]
    free = (zi > li) & (zi < ui)
    H = np.matmul(Ai * (0.5 * free)[:, None, :], Ai.transpose(0, 2, 1))
    m = H.shape[1]
    H += np.eye(m) * (1e-14 * np.trace(H, axis1=1, axis2=2))[:, None, None] + 1e-300
    miss = bi - ax(Ai, zi)
    d = np.linalg.solve(H, miss[..., None])[..., 0]
    lam_new = lami + d
    z0 = 0.5 * at(Ai, lam_new)
    z_new = np.clip(z0, li, ui)
    same = np.all(((z0 > li) & (z0 < ui)) == free, axis=1)
    better = np.max(np.abs(bi - ax(Ai, z_new)), axis=1) < np.max(np.abs(miss), axis=1)
    ok = same & better
    lam, z = lam.copy(), z.copy()
    lam[idx[ok]], z[idx[ok]] = lam_new[ok], z_new[ok]
    return lam, z
