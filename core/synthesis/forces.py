"""The paper's muscle force prediction, made smooth for the optimiser.

Section 3.6: after the passive forces, the contractile forces ``f_con >= 0`` produce the
remaining joint moments with the least ``sum (f_con / A)^2``. With ``z = f_con / (A sigma)``
and the constraint rows scaled to unit largest coefficient, as in
:func:`musclemotion.core.static_opt.solve_batch`, each sample's problem is

``min sum z_i^2 + w |A z - b|^2``,  ``z >= 0``

(elastic slacks of weight ``w = 1e8`` keep every sample solvable). Its solution is a
piecewise smooth function of ``A`` and ``b``: the bound ``z >= 0`` switches muscles on and
off, and each switch is a kink in any criterion built on the forces, which a quasi-Newton
optimiser over the trajectory stumbles on. Here the bound is replaced by a logarithmic
barrier, ``z^2 - mu log z`` (``mu = 1e-5``): the minimiser of ``z^2 - mu log z - y z`` is
``z(y) = (y + sqrt(y^2 + 8 mu)) / 4``, which is ``max(0, y / 2)`` but for a rounding of
width ``sqrt(mu)`` (0.3 % of a muscle's strength) around zero, and infinitely smooth. The
dual ``max_lambda sum_i min_z (...)(A' lambda) + lambda' b - |lambda|^2 / 4w`` is smooth and
strongly concave; Newton's method with a backtracking line search solves all samples at
once, warm-started from a previous solution's multipliers (a perturbed copy converges in
one or two steps), to a gradient of 1e-13.

The forces differ from the bounded quadratic programme's (:mod:`musclemotion.core.
static_opt`, used for the analysis of the result) by less than ``sqrt(mu)`` in ``z`` for
every muscle (tested).

For the perturbed copies of the finite differences (:mod:`.gradient`),
:func:`linearised_forces` takes one Newton step from the unperturbed solution with its
dual Hessian (:func:`smooth_forces` ``hessian=True``) instead of solving each copy afresh:
the error is second order in the perturbation, as the forward difference's own, so the
differences are the same derivatives.
"""

from __future__ import annotations

import numpy as np

from ..static_opt import SLACK_WEIGHT

__all__ = ["BARRIER", "LINEAR_TOLERANCE", "free_values", "linearised_forces", "smooth_forces"]

BARRIER = 1e-5
_TOL = 1e-13
#: :func:`linearised_forces` solves a problem afresh where its Newton step leaves a dual
#: gradient above this (relative, as ``_TOL``; a step from a problem perturbed by ``d``
#: leaves ``O(d^2)``, about 1e-12 for the finite differences' copies).
LINEAR_TOLERANCE = 1e-9
_MAX_ITER = 50


def _inner(y: np.ndarray, mu: float, slope: bool = True) -> tuple:
    """``z(y)`` and (``slope``) ``dz/dy`` (else None), in forms free of cancellation for
    ``y << 0``."""
    r = np.sqrt(y * y + 8.0 * mu)
    neg = y < 0.0
    denom = np.where(neg, r - y, 1.0)
    z = np.where(neg, 2.0 * mu / denom, (y + r) / 4.0)
    if not slope:
        return z, None
    dz = np.where(neg, 2.0 * mu / (r * denom), (1.0 + y / r) / 4.0)
    return z, dz


def _dual(lam, A, b, mu, w, free=None, value: bool = True):
    """The dual's value (F,), gradient (F, m), and ``z``, ``dz/dy`` (F, p) at the
    multipliers ``lam`` (F, m); without ``value``, the gradient and ``z`` alone (None for
    the others)."""
    y = np.matmul(lam[:, None, :], A)[:, 0]
    z, dz = _inner(y, mu, slope=value)
    v = None
    if value:
        v = (np.sum(z * z - mu * np.log(z) - y * z, axis=1) + np.sum(lam * b, axis=1)
             - np.sum(lam * lam, axis=1) / (4.0 * w))
    grad = b - np.matmul(A, z[..., None])[..., 0] - lam / (2.0 * w)
    if free is not None:  # min v^2 - y_v v at v = y_v / 2
        yv = np.matmul(lam[:, None, :], free)[:, 0]
        if value:
            v = v - np.sum(yv * yv, axis=1) / 4.0
        grad = grad - np.matmul(free, yv[..., None])[..., 0] / 2.0
    return v, grad, z, dz


def smooth_forces(A: np.ndarray, b: np.ndarray, multipliers: np.ndarray | None = None, *,
                  mu: float = BARRIER, slack_weight: float = SLACK_WEIGHT,
                  rows: np.ndarray | None = None,
                  free: np.ndarray | None = None, bounded: np.ndarray | None = None,
                  hessian: bool = False) -> tuple:
    """Solve the barrier-smoothed force problem for every sample.

    With ``free`` the problem has unbounded unknowns ``v`` besides the forces, costing
    ``sum v^2`` (their units set by the columns of ``free``): ``min sum z^2 + sum v^2``
    with ``A z + free v = b`` (the internal wrench between two feet down,
    :meth:`.criteria.SampleModel.internal_wrench_columns`). They enter the dual as
    ``-|free' lambda|^2 / 4``, smooth and concave, and are ``v = free' lambda / 2``.

    Parameters
    ----------
    A : ndarray, shape (F, m, p) (or (G, m, p) with ``rows``)
        Constraint matrix: moment arm times ``A_i sigma`` for each muscle (unscaled).
    b : ndarray, shape (F, m)
        Moments the contractile forces must produce, N m.
    multipliers : ndarray, shape (F, m), optional
        A starting guess (the multipliers a previous call returned, same row scaling).
    rows : ndarray of int, shape (F,), optional
        Sample ``f`` has the matrix ``A[rows[f]]`` (samples sharing a matrix: its row
        scaling is computed once).
    free : ndarray, shape (F, m, r), optional
        Each sample's columns of the free unknowns (in the units of ``A``'s rows, per
        unit of ``v``); never shared through ``rows``.
    bounded : ndarray, shape (F, m, s), optional
        Each sample's columns of further unknowns bounded below by zero and costing
        their square, as the forces (the floor's sole-point forces,
        :meth:`.criteria.SampleModel.floor_columns`); never shared through ``rows``.
        They are ``z``'s last ``s`` columns.
    hessian : bool
        Also return the dual's Hessian at the solution, for :func:`linearised_forces`.

    Returns
    -------
    z : ndarray, shape (F, p) (``p + s`` with ``bounded``)
        ``f_con / (A sigma)``, positive.
    multipliers : ndarray, shape (F, m)
        For warm starts.
    hessian : ndarray, shape (F, m, m)
        With ``hessian=True``: the negated dual Hessian at the solution (positive
        definite, in the scaled rows' units).
    """
    As, bs, fs, eye = _scaled(A, b, rows, free, slack_weight, bounded=bounded)
    F = bs.shape[0]
    if multipliers is None:
        gram = np.matmul(As, As.transpose(0, 2, 1)) / 2.0 + eye
        lam = np.linalg.solve(gram, bs[..., None])[..., 0]
    else:
        lam = np.array(multipliers, dtype=float, copy=True)
    value, grad, z, dz = _dual(lam, As, bs, mu, slack_weight, fs)
    tol = _TOL * (1.0 + np.max(np.abs(bs), axis=1))
    active = np.arange(F)
    for _ in range(_MAX_ITER):
        done = np.max(np.abs(grad[active]), axis=1) <= tol[active]
        if done.any() or active.size < F:
            active = active[~done]
            if active.size == 0:
                break
            Aa, ba, dza, ga, la, va = (As[active], bs[active], dz[active], grad[active],
                                       lam[active], value[active])
            fa = None if fs is None else fs[active]
            ea = eye if eye.ndim == 2 else eye[active]
        else:  # every sample still iterating: no copies
            Aa, ba, dza, ga, la, va, fa, ea = As, bs, dz, grad, lam, value, fs, eye
        H = np.matmul(Aa * dza[:, None, :], Aa.transpose(0, 2, 1)) + ea
        d = np.linalg.solve(H, ga[..., None])[..., 0]
        t = np.ones(active.size)
        for _ in range(30):  # backtracking: the dual must not decrease
            trial = la + t[:, None] * d
            v, g, zz, dzz = _dual(trial, Aa, ba, mu, slack_weight, fa)
            ok = v >= va - 1e-12 * np.abs(va)
            if ok.all():
                break
            t = np.where(ok, t, 0.5 * t)
        lam[active], value[active], grad[active] = trial, v, g
        z[active], dz[active] = zz, dzz
    if hessian:
        return z, lam, np.matmul(As * dz[:, None, :], As.transpose(0, 2, 1)) + eye
    return z, lam


def free_values(A: np.ndarray, free: np.ndarray, multipliers: np.ndarray, *,
                rows: np.ndarray | None = None) -> np.ndarray:
    """The free unknowns ``v = free' lambda / 2`` (F, r) at a solution of
    :func:`smooth_forces` (its ``multipliers``; ``A``, ``rows`` and ``free`` as given to
    it), in units of ``free``'s columns."""
    A = np.asarray(A, dtype=float)
    scale = np.max(np.abs(A), axis=2)
    scale = np.where(scale > 0, scale, 1.0)
    if rows is not None:
        scale = scale[rows]
    fs = np.asarray(free, dtype=float) / scale[..., None]
    return np.matmul(np.asarray(multipliers)[:, None, :], fs)[:, 0] / 2.0


def _scaled(A, b, rows, free, slack_weight, constant: bool = True, bounded=None):
    """The rows scaled to unit largest coefficient of ``A``: ``A`` (F, m, p) with the
    bounded columns (F, m, s) after its own, ``b`` (F, m), the free columns (F, m, r) or
    None, and (``constant``) the dual's constant Hessian part ((m, m) or (F, m, m)).
    Rows where ``A`` is zero keep their units."""
    A = np.asarray(A, dtype=float)
    b = np.asarray(b, dtype=float)
    m = A.shape[1]
    scale = np.max(np.abs(A), axis=2)
    scale = np.where(scale > 0, scale, 1.0)
    As = A / scale[..., None]
    if rows is not None:
        As, scale = As[rows], scale[rows]
    bs = b / scale
    if bounded is not None:
        As = np.concatenate([np.broadcast_to(As, (bs.shape[0],) + As.shape[1:]),
                             np.asarray(bounded, dtype=float) / scale[..., None]], axis=2)
    eye = np.eye(m) / (2.0 * slack_weight) if constant else None
    fs = None
    if free is not None:
        fs = np.asarray(free, dtype=float) / scale[..., None]
        if constant:
            eye = eye + np.matmul(fs, fs.transpose(0, 2, 1)) / 2.0  # (F, m, m)
    return As, bs, fs, eye


def linearised_forces(A: np.ndarray, b: np.ndarray, multipliers: np.ndarray,
                      hessian: np.ndarray, *, mu: float = BARRIER,
                      slack_weight: float = SLACK_WEIGHT, rows: np.ndarray | None = None,
                      free: np.ndarray | None = None, bounded: np.ndarray | None = None,
                      of: np.ndarray | None = None, with_multipliers: bool = False):
    """The forces of problems near solved ones: one Newton step of the dual from the
    solved problem's multipliers with its Hessian.

    For a problem that differs by ``d`` from one whose solution gave ``multipliers`` and
    ``hessian`` (:func:`smooth_forces` with ``hessian=True``), the step's error is
    ``O(d^2)`` (the Hessian's own change is ``O(d)``): the perturbed copies of a forward
    difference get forces whose differences are the derivatives, to the difference's
    own truncation error, at the cost of two dual evaluations and no factorisation of
    their own.

    Parameters
    ----------
    A, b, rows, free, bounded : as :func:`smooth_forces`
        The perturbed problems, F of them.
    multipliers : ndarray, shape (F, m)
        The solved problem's multipliers for each row.
    hessian : ndarray, shape (F, m, m) (or (K, m, m) with ``of``)
        The solved problem's dual Hessian for each row.
    of : ndarray of int, shape (F,), optional
        Row ``f``'s Hessian is ``hessian[of[f]]`` (each inverted once).
    with_multipliers : bool
        Also return the multipliers after the step (for :func:`free_values`).

    Returns
    -------
    z : ndarray, shape (F, p) (``p + s`` with ``bounded``)
    multipliers : ndarray, shape (F, m)
        With ``with_multipliers``.
    """
    As, bs, fs, _ = _scaled(A, b, rows, free, slack_weight, constant=False, bounded=bounded)
    lam = np.asarray(multipliers, dtype=float)
    _, grad, _, _ = _dual(lam, As, bs, mu, slack_weight, fs, value=False)
    if of is None:
        lam = lam + np.linalg.solve(hessian, grad[..., None])[..., 0]
    else:
        lam = lam + np.matmul(np.linalg.inv(hessian)[of], grad[..., None])[..., 0]
    _, grad, z, _ = _dual(lam, As, bs, mu, slack_weight, fs, value=False)
    # where the step was not small (a problem the forces cannot meet but by the slacks,
    # whose dual is nearly flat), the problem solved from there instead
    far = np.flatnonzero(np.max(np.abs(grad), axis=1)
                         > LINEAR_TOLERANCE * (1.0 + np.max(np.abs(bs), axis=1)))
    if far.size:  # the scaled rows again (their largest coefficient of A is 1 already)
        p = np.shape(A)[2]
        z[far], lam[far] = smooth_forces(
            As[far][..., :p], bs[far], lam[far], mu=mu, slack_weight=slack_weight,
            free=None if fs is None else fs[far],
            bounded=None if bounded is None else As[far][..., p:])
    return (z, lam) if with_multipliers else z
