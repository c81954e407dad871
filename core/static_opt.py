"""Muscle force prediction by static optimisation over all frames at once.

Two criteria, each a small convex problem per frame, solved for every frame together:

``pcsa`` (the paper, section 3.6, after Crowninshield & Brand 1981, J Biomech 14:793-801)
    Passive musculotendon forces first: ``f_pass``, the tendon force at zero activation in
    compliant-tendon equilibrium (:func:`.muscle_mechanics.passive_force`). The
    contractile forces ``f_con >= 0`` then produce what remains of the joint generalised
    forces, ``sum_i r_ij f_con,i = tau_j - sum_i r_ij f_pass,i`` (eqs. 19-21), while
    minimising ``sum_i (f_con,i / A_i)^n`` (eq. 23; ``n = 2`` by default, 1 and 3 as the
    paper cites, ``inf`` for min-max stress). Each ``f_con`` is bounded by what the muscle
    can add at its length and velocity, ``f_T(a = 1) - f_pass`` in the same equilibrium.
    Activations follow from the tendon force ``f_T = f_con + f_pass``, ``l_MT`` and
    ``v_MT`` (eq. 24, :func:`.muscle_mechanics.activation_from_force`).
``activation`` (OpenSim's ``StaticOptimization``, opensim-core ``OpenSim/Analyses``)
    Controls ``p`` within ``[min_control, max_control]`` (muscles: the minimum activation
    to 1) minimise ``sum |p|^n`` (``activation_exponent``) subject to the generalised
    forces. A muscle's force is ``p f0 f_l f_v cos(alpha)`` with rigid-tendon fibre
    kinematics at activation 1 (``calcInextensibleTendonActiveFiberForce``, see
    :mod:`.muscle_mechanics`), an idealised actuator's ``p * optimal_force``. With
    ``opensim_compatible=True`` (the default) that is all, as OpenSim overrides the
    muscle's actuation and so adds no passive force; otherwise the rigid-tendon passive
    fibre force ``f0 f_pe cos(alpha)`` is added (the issue's comparison criterion).

OpenSim constrains accelerations (``udot`` of the unconstrained coordinates equals the
spline's); for an unconstrained tree that is the same set of equations as the
generalised forces equal to the inverse-dynamics ones, written here as
``A(frame) x = b(frame)``. Coordinates with neither a muscle nor an actuator (a pelvis
without residual actuators) are left out of the constraints and their unbalanced
generalised force is reported in :attr:`MuscleForceResult.residual`.

The solver (:func:`solve_batch`) works on all frames at once. With the variables scaled
so the objective is ``sum |z_i|^n``, each frame's problem has the dual
``max_lambda min_{lb <= z <= ub} sum |z|^n - lambda' (A z - b)``, whose inner minimiser
is explicit: ``z(lambda) = clip(sign(y) (|y| / n)^(1 / (n - 1)), lb, ub)`` with
``y = A' lambda``. The dual is concave and piecewise smooth, so a semi-smooth Newton
method (generalised Hessian ``A diag(dz/dy) A'``, a batch of m x m solves) with an
exact line search (the root of the monotone directional derivative, Illinois method)
converges in a few steps (3-10 for gait2392's 157 frames, 23 constraints, 98
variables; some 30 where a frame is infeasible). Elastic slacks ``s`` with a large quadratic
weight are added to every constraint (``A z + s = b``): they keep the dual Hessian
non-singular, make every frame solvable, and their size at the solution measures how
far an infeasible frame is from the moments asked for (reported by frame and
coordinate). For ``n = 2`` a last Newton step without the slacks, on the converged
active set, makes feasible frames meet their constraints to rounding. Frames that do
not converge are restarted from their nearest converged neighbour (warm start), and
then solved one by one with SciPy (``lsq_linear`` for ``n = 2``; otherwise SLSQP on the
n-norm, which has the same minimiser and stays well scaled). Exponents above 8, where
``z(lambda)`` is too flat for Newton, go to SLSQP frame by frame from the batched
quadratic solution; ``n = 1`` and ``n = inf`` are linear programmes solved with HiGHS
(``scipy.optimize.linprog``), one per frame.

On OpenSim's gait2392 walking trial with its residual actuators the first and last
frames are infeasible (the pelvis needs 120 N fore-aft where the FX residual gives at
most 100 N): OpenSim's IPOPT stops at its iteration limit there and writes its last
iterate; here they are reported, with the constraint missed, and the closest solution
(least squares in the row-scaled constraints) is returned.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize

from . import muscle_mechanics as mm
from .builtin_model.hill import SPECIFIC_TENSION
from .dynamics import project_couplers
from .errors import ModelError
from .kinematics import body_jacobians, body_transforms
from .model import Actuator, BodyModel
from .muscle_geometry import MuscleGeometry, muscle_geometry, path_table
from .progress import CancelToken, ProgressCallback, no_progress

__all__ = [
    "ActuatorColumns",
    "BatchSolution",
    "FrameIssue",
    "MuscleForceResult",
    "activation_criterion",
    "actuator_columns",
    "muscle_forces",
    "passive_joint_moment",
    "pcsa_criterion",
    "solve_batch",
]

SLACK_WEIGHT = 1e8
"""Weight of the squared elastic slacks, in row-scaled units (rows scaled to unit
largest coefficient); a feasible frame's constraints hold to about ``1 / SLACK_WEIGHT``
of a unit-variable moment."""
FEASIBILITY_TOL = 1e-3
"""A frame is infeasible where a constraint is missed by more than this (N m or N)."""
BLOCK_FRAMES = 256
"""Frames assembled and solved together."""
_NEWTON_MAX_EXPONENT = 8.0  # above it the dual Newton stalls; frames go to SLSQP
_LINE_SEARCH_TOL = 1e-4  # relative decrease of the directional derivative accepted
_MOMENT_ARM_EPS = 1e-9  # m: smaller moment arms count as zero


# =========================================================================== actuators
@dataclass(frozen=True)
class ActuatorColumns:
    """Idealised actuators as generalised-force columns over F frames.

    Attributes
    ----------
    names, kinds : tuple of str, length K
    forces : ndarray, shape (F, K, n_coordinates)
        Generalised force of each actuator at unit control (its optimal force applied).
    optimal_force : ndarray, shape (K,)
    min_control, max_control : ndarray, shape (K,)
    """

    names: tuple[str, ...]
    kinds: tuple[str, ...]
    forces: np.ndarray
    optimal_force: np.ndarray
    min_control: np.ndarray
    max_control: np.ndarray

    @property
    def n_actuators(self) -> int:
        return len(self.names)


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


def actuator_columns(model: BodyModel, q: np.ndarray, actuators) -> ActuatorColumns:
    """Generalised forces of OpenSim's idealised actuators at unit control.

    ``CoordinateActuator``: ``optimal_force`` on its coordinate. ``PointActuator``:
    the force ``optimal_force * direction`` (in ground where ``force_is_global``, else in
    the body) at ``point`` (in the body, or where ``point_is_global`` the body point at
    that ground location in each frame), mapped by the point's Jacobian.
    ``TorqueActuator``: ``optimal_force * axis`` (in ground where ``torque_is_global``,
    else in ``body_A``) on ``body_A`` and its opposite on ``body_B``
    (opensim-core ``PointActuator``, ``TorqueActuator``, ``CoordinateActuator``
    ``implProduceForces``). Forces on coupled coordinates are folded onto the
    independent ones. Disabled actuators are left out.

    Parameters
    ----------
    model : BodyModel
    q : ndarray, shape (F, n)
        Coordinates, rad / m.
    actuators : sequence of Actuator

    Returns
    -------
    ActuatorColumns

    Raises
    ------
    ModelError
        An actuator naming a coordinate or body the model does not have.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    F, n = q.shape
    acts = [a for a in actuators if a.enabled]
    out = np.zeros((F, len(acts), n))
    needs_bodies = any(a.kind in ("PointActuator", "TorqueActuator") for a in acts)
    jac = body_jacobians(model, q, independent=False) if needs_bodies else None
    poses = body_transforms(model, q) if needs_bodies else None
    for k, act in enumerate(acts):
        if act.kind == "CoordinateActuator":
            if act.coordinate not in model.coordinate_names:
                raise ModelError(f"actuator coordinate {act.coordinate!r} not in the model",
                                 item=act.name)
            out[:, k, model.coordinate_index(act.coordinate)] = act.optimal_force
        elif act.kind == "PointActuator":
            out[:, k] = _point_actuator(model, act, jac, poses) * act.optimal_force
        elif act.kind == "TorqueActuator":
            out[:, k] = _torque_actuator(model, act, jac, poses) * act.optimal_force
        else:
            raise ModelError(f"actuator type {act.kind!r} is not supported", item=act.name)
    folded = np.stack([project_couplers(model, q, out[:, k]) for k in range(len(acts))],
                      axis=1) if acts and model.couplers else out
    return ActuatorColumns(
        names=tuple(a.name for a in acts), kinds=tuple(a.kind for a in acts), forces=folded,
        optimal_force=np.array([a.optimal_force for a in acts], float),
        min_control=np.array([a.min_control for a in acts], float),
        max_control=np.array([a.max_control for a in acts], float))


def _body(model: BodyModel, name: str | None, act: Actuator) -> int:
    if name is None or name == "ground":
        return 0
    if name not in model.body_names:
        raise ModelError(f"actuator body {name!r} not in the model", item=act.name)
    return model.body_index(name)


def _point_actuator(model, act: Actuator, jac, poses) -> np.ndarray:
    """Generalised force of a unit force at a body point: ``J_p' f`` with
    ``J_p = J_origin - [p - o]x J_omega`` (all in ground)."""
    b = _body(model, act.body, act)
    R, o = poses[:, b, :3, :3], poses[:, b, :3, 3]
    point = np.zeros(3) if act.point is None else np.asarray(act.point, float)
    where = point[None, :] if act.point_is_global else o + R @ point
    d = _unit(np.array([1.0, 0, 0]) if act.direction is None else act.direction)
    force = np.broadcast_to(d, o.shape) if act.force_is_global else R @ d
    lever = np.broadcast_to(where, o.shape) - o
    # f . (J_v - [r]x J_w) = f . J_v + (r x f) . J_w
    moment = np.cross(lever, force)
    return (np.einsum("fi,fij->fj", force, jac[:, b, 3:])
            + np.einsum("fi,fij->fj", moment, jac[:, b, :3]))


def _torque_actuator(model, act: Actuator, jac, poses) -> np.ndarray:
    a = _body(model, act.body, act)
    axis = _unit(np.array([0, 0, 1.0]) if act.direction is None else act.direction)
    torque = np.broadcast_to(axis, (jac.shape[0], 3)) if act.torque_is_global else \
        poses[:, a, :3, :3] @ axis
    gen = np.einsum("fi,fij->fj", torque, jac[:, a, :3])
    if act.body_b not in (None, ""):
        b = _body(model, act.body_b, act)
        gen -= np.einsum("fi,fij->fj", torque, jac[:, b, :3])
    return gen


# =========================================================================== the solver
@dataclass(frozen=True)
class BatchSolution:
    """Solutions of ``min sum |z|^n  s.t.  A z = b, lb <= z <= ub`` for F frames.

    Attributes
    ----------
    z : ndarray, shape (F, p)
    multipliers : ndarray, shape (F, m)
        Lagrange multipliers of the constraints (gradient of the optimal objective with
        respect to ``b``).
    violation : ndarray, shape (F, m)
        ``b - A z`` (the elastic slacks): about zero in feasible frames.
    converged : ndarray of bool, shape (F,)
    iterations : ndarray of int, shape (F,)
        Newton iterations (0 for frames solved otherwise).
    method : tuple of str, length F
        ``"newton"``, ``"warm-start"``, ``"lsq_linear"``, ``"trust-constr"`` or
        ``"highs"``.
    """

    z: np.ndarray
    multipliers: np.ndarray
    violation: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray
    method: tuple[str, ...]


def _at(A, v):
    """``A' v`` per frame: (F, m, p), (F, m) -> (F, p)."""
    return np.matmul(v[:, None, :], A)[:, 0]


def _ax(A, z):
    """``A z`` per frame: (F, m, p), (F, p) -> (F, m)."""
    return np.matmul(A, z[..., None])[..., 0]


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
    y = _at(A, lam)
    z, slope = _inner(y, n, lb, ub)
    s = lam / (2.0 * w)
    value = np.sum(np.abs(z) ** n - y * z, axis=1) - np.sum(lam * s, axis=1) / 2.0 \
        + np.sum(lam * b, axis=1)
    grad = b - _ax(A, z) - s
    return value, grad, z, slope


def _line_search(lam, d, A, b, lb, ub, n, w):
    """Exact maximisation of the concave dual along ``d``: the root of the decreasing
    directional derivative (piecewise linear for ``n = 2``) by the Illinois method, after
    growing the bracket [0, 1] where the full step is too short."""
    y0 = _at(A, lam)
    e = _at(A, d)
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
        return _solve_lp(As, bs, lb, ub, n, scale, slack_weight, progress, cancel)
    w = slack_weight
    if n > _NEWTON_MAX_EXPONENT:  # z(lambda) too flat for Newton: frame by frame
        return _solve_frames(As, bs, lb, ub, n, w, scale, progress, cancel)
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
        z[f], ok, name = _fallback(As[f], bs[f], lb[f], ub[f], n, w, z[f])
        method[f] = name
        grad[f] = bs[f] - As[f] @ z[f]
        lam[f] = 2.0 * w * grad[f]
        done[f] = ok
    violation = (bs - _ax(As, z)) * scale  # the slacks, N m / N
    progress(F, F, "static optimisation")
    return BatchSolution(z=z, multipliers=lam / scale, violation=violation, converged=done,
                         iterations=iters, method=tuple(method))


def _polish(A, b, lb, ub, lam, z, done):
    """One Newton step without the slacks on the converged, feasible quadratic frames:
    with the active set fixed this solves the exact equality-constrained problem, so
    they meet their constraints to rounding; kept only where it keeps the active set and
    reduces the violation."""
    near = np.max(np.abs(b - _ax(A, z)), axis=1) <= 1e-5  # feasible frames only
    idx = np.flatnonzero(done & near)
    Ai, bi, li, ui, zi, lami = A[idx], b[idx], lb[idx], ub[idx], z[idx], lam[idx]
    free = (zi > li) & (zi < ui)
    H = np.matmul(Ai * (0.5 * free)[:, None, :], Ai.transpose(0, 2, 1))
    m = H.shape[1]
    H += np.eye(m) * (1e-14 * np.trace(H, axis1=1, axis2=2))[:, None, None] + 1e-300
    miss = bi - _ax(Ai, zi)
    d = np.linalg.solve(H, miss[..., None])[..., 0]
    lam_new = lami + d
    z0 = 0.5 * _at(Ai, lam_new)
    z_new = np.clip(z0, li, ui)
    same = np.all(((z0 > li) & (z0 < ui)) == free, axis=1)
    better = np.max(np.abs(bi - _ax(Ai, z_new)), axis=1) < np.max(np.abs(miss), axis=1)
    ok = same & better
    lam, z = lam.copy(), z.copy()
    lam[idx[ok]], z[idx[ok]] = lam_new[ok], z_new[ok]
    return lam, z


def _fallback(A, b, lb, ub, n, w, z0):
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
            z[free], ok, name = _fallback(A[:, free], b - A[:, fixed] @ lb[fixed], lb[free],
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
    z, ok = _norm_frame(A, target, lb, ub, n, start)
    return z, ok, "slsqp"


def _norm_frame(A, target, lb, ub, n, start):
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


def _solve_frames(A, b, lb, ub, n, w, scale, progress, cancel) -> BatchSolution:
    """Large exponents: every frame by SLSQP on the n-norm, from the batched quadratic
    solution, at its right-hand side where a frame is infeasible."""
    F, m, p = A.shape
    quad = solve_batch(A, b, lb, ub, 2.0, slack_weight=w, cancel=cancel)
    z = np.zeros((F, p))
    ok = np.zeros(F, bool)
    for f in range(F):
        cancel.check()
        progress(f, F, "static optimisation")
        feasible = np.max(np.abs(quad.violation[f])) <= 1e-6
        reach = b[f] if feasible else A[f] @ quad.z[f]
        z[f], ok[f] = _norm_frame(A[f], reach, lb[f], ub[f], n, quad.z[f])
    lam = np.zeros((F, m))
    for f in range(F):  # multipliers from stationarity on the free variables
        free = (z[f] > lb[f] + 1e-12) & (z[f] < ub[f] - 1e-12)
        grad = n * np.sign(z[f]) * np.abs(z[f]) ** (n - 1)
        if free.any():
            lam[f] = np.linalg.lstsq(A[f][:, free].T, grad[free], rcond=None)[0]
    progress(F, F, "static optimisation")
    return BatchSolution(z=z, multipliers=lam / scale, violation=(b - _ax(A, z)) * scale,
                         converged=ok, iterations=np.zeros(F, int), method=("slsqp",) * F)


def _solve_lp(A, b, lb, ub, n, scale, w, progress, cancel) -> BatchSolution:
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


# =========================================================================== results
@dataclass(frozen=True)
class FrameIssue:
    """A frame the optimisation could not satisfy or did not converge on.

    Attributes
    ----------
    frame : int
    time : float or None
        s, where times were given.
    kind : {"infeasible", "not converged"}
    coordinates : dict of str to float
        Generalised force missed at each coordinate (N m or N), the largest first.
    """

    frame: int
    time: float | None
    kind: str
    coordinates: dict = field(default_factory=dict)


@dataclass(frozen=True)
class MuscleForceResult:
    """Muscle and actuator forces over F frames.

    Attributes
    ----------
    criterion : {"pcsa", "activation"}
    exponent : float
    muscle_names : tuple of str, length M
    tendon_force : ndarray, shape (F, M)
        Musculotendon (tendon) force, N.
    active_force : ndarray, shape (F, M)
        Contractile part along the tendon (``f_con``), N.
    passive_force : ndarray, shape (F, M)
        Passive part (``f_pass``), N.
    activation : ndarray, shape (F, M)
        The criterion's variable for ``activation``; from the Hill model (eq. 24) for
        ``pcsa``.
    max_active_force : ndarray, shape (F, M)
        The bound used for the contractile force, N.
    actuator_names : tuple of str, length K
    actuator_control : ndarray, shape (F, K)
    actuator_force : ndarray, shape (F, K)
        ``control * optimal_force`` (N or N m).
    residual : ndarray, shape (F, n_coordinates)
        Generalised force asked of the muscles and actuators minus that produced (N m or
        N): about zero at the constrained coordinates of feasible frames.
    constrained : ndarray of bool, shape (n_coordinates,)
        Coordinates whose generalised force was required of muscles and actuators.
    coordinate_names : tuple of str
    issues : tuple of FrameIssue
    solution : BatchSolution
    passive_joint_moment : ndarray, shape (F, n_coordinates) or None
        The model's passive elastic joint moments, taken off the inverse-dynamics
        generalised forces before the muscles were asked for the rest
        (:func:`muscle_forces`).
    """

    criterion: str
    exponent: float
    muscle_names: tuple[str, ...]
    tendon_force: np.ndarray
    active_force: np.ndarray
    passive_force: np.ndarray
    activation: np.ndarray
    max_active_force: np.ndarray
    actuator_names: tuple[str, ...]
    actuator_control: np.ndarray
    actuator_force: np.ndarray
    residual: np.ndarray
    constrained: np.ndarray
    coordinate_names: tuple[str, ...]
    issues: tuple[FrameIssue, ...]
    solution: BatchSolution
    passive_joint_moment: np.ndarray | None = None

    @property
    def infeasible_frames(self) -> tuple[int, ...]:
        return tuple(i.frame for i in self.issues if i.kind == "infeasible")

    @property
    def unconverged_frames(self) -> tuple[int, ...]:
        return tuple(i.frame for i in self.issues if i.kind == "not converged")

    def summary(self) -> dict:
        """A JSON-ready account: frames, issues by frame and coordinate, actuator use,
        unbalanced generalised forces of unconstrained coordinates."""
        free = [c for c, k in zip(self.coordinate_names, self.constrained, strict=True)
                if not k]
        rms = np.sqrt(np.mean(self.residual**2, axis=0)) if self.residual.size else []
        use = {}
        for k, name in enumerate(self.actuator_names):
            ctrl = self.actuator_control[:, k]
            use[name] = {"max_abs_control": float(np.max(np.abs(ctrl))) if ctrl.size else 0.0,
                         "rms_force": float(np.sqrt(np.mean(self.actuator_force[:, k] ** 2)))}
        return {
            "criterion": self.criterion,
            "exponent": self.exponent,
            "frames": int(self.tendon_force.shape[0]),
            "infeasible_frames": len(self.infeasible_frames),
            "unconverged_frames": len(self.unconverged_frames),
            "issues": [{"frame": i.frame, "time": i.time, "kind": i.kind,
                        "coordinates": {k: float(v) for k, v in i.coordinates.items()}}
                       for i in self.issues],
            "unconstrained_coordinates": {
                c: float(rms[self.coordinate_names.index(c)]) for c in free},
            "actuators": use,
        }


def _issues(sol: BatchSolution, rows: np.ndarray, names, times, tol) -> tuple:
    out = []
    for f in range(sol.z.shape[0]):
        miss = sol.violation[f]
        bad = np.abs(miss) > tol
        kind = None
        if bad.any():
            kind = "infeasible"
        elif not sol.converged[f]:
            kind = "not converged"
        if kind is None:
            continue
        order = np.argsort(-np.abs(miss))
        coords = {names[rows[j]]: float(miss[j]) for j in order if abs(miss[j]) > tol} or \
            {names[rows[j]]: float(miss[j]) for j in order[:3]}
        out.append(FrameIssue(frame=f, time=None if times is None else float(times[f]),
                              kind=kind, coordinates=coords))
    return tuple(out)


# =========================================================================== criteria
def _constraint_rows(moment_arm, actuator_forces, constrained):
    acts = np.any(np.abs(moment_arm) > _MOMENT_ARM_EPS, axis=(0, 1))
    if actuator_forces is not None and actuator_forces.size:
        acts |= np.any(np.abs(actuator_forces) > 0, axis=(0, 1))
    rows = acts if constrained is None else acts & np.asarray(constrained, bool)
    return rows


def _independent(model: BodyModel | None, n: int) -> np.ndarray:
    """Coordinates OpenSim constrains: neither locked nor driven by a coupler."""
    if model is None:
        return np.ones(n, bool)
    dep = {c.dependent for c in model.couplers}
    return np.array([not (c.locked or i in dep) for i, c in enumerate(model.coordinates)])


@dataclass(frozen=True)
class _Inputs:
    moment_arm: np.ndarray  # (F, M, n)
    tau: np.ndarray  # (F, n)
    acts: ActuatorColumns | None
    rows: np.ndarray  # (n,) bool
    names: tuple


def _inputs(moment_arm, tau, actuators, constrained, coordinate_names) -> _Inputs:
    R = np.asarray(moment_arm, dtype=float)
    tau = np.asarray(tau, dtype=float)
    F, M, n = R.shape
    if tau.shape != (F, n):
        raise ValueError(f"tau must have shape {(F, n)}, got {tau.shape}")
    G = None if actuators is None or actuators.n_actuators == 0 else actuators.forces
    if G is not None and G.shape != (F, actuators.n_actuators, n):
        raise ValueError(f"actuator forces must have shape {(F, actuators.n_actuators, n)}")
    rows = _constraint_rows(R, G, constrained)
    names = tuple(coordinate_names) if coordinate_names is not None else \
        tuple(f"q{i}" for i in range(n))
    return _Inputs(R, tau, actuators if G is not None else None, rows, names)


def _assemble(inp: _Inputs, sl: slice, muscle_cols, muscle_lb, muscle_ub, rhs):
    """A, b and bounds of the frames ``sl``, muscles first, then actuators."""
    rows = np.flatnonzero(inp.rows)
    A = inp.moment_arm[sl][:, :, rows].transpose(0, 2, 1) * muscle_cols[sl][:, None, :]
    lb, ub = [muscle_lb[sl]], [muscle_ub[sl]]
    if inp.acts is not None:
        A = np.concatenate([A, inp.acts.forces[sl][:, :, rows].transpose(0, 2, 1)], axis=2)
        F, K = A.shape[0], inp.acts.n_actuators
        lb.append(np.broadcast_to(inp.acts.min_control, (F, K)))
        ub.append(np.broadcast_to(inp.acts.max_control, (F, K)))
    return A, rhs[sl][:, rows], np.concatenate(lb, axis=1), np.concatenate(ub, axis=1)


def _blocks(n_frames: int, size: int):
    return [slice(a, min(n_frames, a + size)) for a in range(0, n_frames, size)] or \
        [slice(0, 0)]


def _solve(inp: _Inputs, muscle_cols, muscle_lb, muscle_ub, rhs, exponent, progress,
           cancel, block_frames) -> tuple[BatchSolution, np.ndarray]:
    """Solve block by block of frames (memory bounded by the block, not the trial)."""
    F = rhs.shape[0]
    parts = []
    for sl in _blocks(F, block_frames):
        A, b, lb, ub = _assemble(inp, sl, muscle_cols, muscle_lb, muscle_ub, rhs)

        def report(done, total, stage, start=sl.start):
            progress(start + done, F, stage)

        parts.append(solve_batch(A, b, lb, ub, exponent, progress=report, cancel=cancel))
    return _concat_solutions(parts), np.flatnonzero(inp.rows)


def _concat_solutions(parts) -> BatchSolution:
    if len(parts) == 1:
        return parts[0]
    return BatchSolution(
        z=np.concatenate([p.z for p in parts]),
        multipliers=np.concatenate([p.multipliers for p in parts]),
        violation=np.concatenate([p.violation for p in parts]),
        converged=np.concatenate([p.converged for p in parts]),
        iterations=np.concatenate([p.iterations for p in parts]),
        method=tuple(m for p in parts for m in p.method))


def _finish(criterion, n, names, inp, sol, rows, M, tendon, active, passive, activation,
            bound, times, feasibility_tol) -> MuscleForceResult:
    F = tendon.shape[0]
    K = 0 if inp.acts is None else inp.acts.n_actuators
    ctrl = sol.z[:, M:M + K] if K else np.zeros((F, 0))
    produced = np.einsum("fm,fmn->fn", tendon, inp.moment_arm)
    if K:
        produced += np.einsum("fk,fkn->fn", ctrl, inp.acts.forces)
    return MuscleForceResult(
        criterion=criterion, exponent=n, muscle_names=tuple(names), tendon_force=tendon,
        active_force=active, passive_force=passive, activation=activation,
        max_active_force=bound,
        actuator_names=() if not K else inp.acts.names, actuator_control=ctrl,
        actuator_force=ctrl * (inp.acts.optimal_force if K else 1.0),
        residual=inp.tau - produced, constrained=inp.rows.copy(),
        coordinate_names=inp.names,
        issues=_issues(sol, rows, inp.names, times, feasibility_tol), solution=sol)


def pcsa_criterion(mp: mm.MuscleParameters, mt_length, mt_velocity, moment_arm, tau, *,
                   exponent: float = 2.0, pcsa=None, actuators: ActuatorColumns | None = None,
                   constrained=None, coordinate_names=None, times=None,
                   feasibility_tol: float = FEASIBILITY_TOL, block_frames: int = BLOCK_FRAMES,
                   progress: ProgressCallback = no_progress,
                   cancel: CancelToken | None = None) -> MuscleForceResult:
    """The paper's muscle force prediction (section 3.6; see the module docstring).

    Parameters
    ----------
    mp : MuscleParameters
        For the M muscles.
    mt_length, mt_velocity : ndarray, shape (F, M)
        Musculotendon length (m) and lengthening speed (m/s).
    moment_arm : ndarray, shape (F, M, n)
        Generalised force per unit tension (m, or 1 for translations).
    tau : ndarray, shape (F, n)
        Generalised forces the muscles and actuators must produce (inverse dynamics).
    exponent : float
        ``n`` of ``sum (f_con / A)^n``: 2 (default), 1, 3, ... or ``inf``.
    pcsa : array_like, shape (M,), optional
        Physiological cross-sectional areas, m^2 (default: the muscles' f0 divided by
        the paper's specific tension, 30 N/cm^2, so the criterion is in ``f_con / f0``).
    actuators : ActuatorColumns, optional
        Residual and reserve actuators; their ``|control|^n`` joins the objective
        beside the muscles' ``(f_con / (A sigma))^n``, ``sigma`` = 30 N/cm^2.
    constrained : array_like of bool, shape (n,), optional
        Coordinates to constrain (default: all that a muscle or actuator acts on).
    coordinate_names, times : optional
        For the report.
    feasibility_tol : float
        N m / N.
    block_frames : int
        Frames solved together (memory is proportional to it, not to the trial).
    progress, cancel : see :mod:`.progress`

    Returns
    -------
    MuscleForceResult
    """
    inp = _inputs(moment_arm, tau, actuators, constrained, coordinate_names)
    lmt, vmt = np.asarray(mt_length, float), np.asarray(mt_velocity, float)
    passive = mm.passive_force(mp, lmt)
    full = mm.fiber_equilibrium(mp, lmt, 1.0, vmt).tendon_force
    bound = np.clip(full - passive, 0.0, None)
    area = mp.max_isometric_force / SPECIFIC_TENSION if pcsa is None else \
        np.asarray(pcsa, float)
    if np.any(~(area > 0)):
        raise ModelError("every muscle needs a positive PCSA",
                         item=", ".join(n for n, a in zip(mp.names, area, strict=True)
                                        if not a > 0))
    cols = np.broadcast_to(area * SPECIFIC_TENSION, lmt.shape)  # N per unit stress ratio
    rhs = inp.tau - np.einsum("fm,fmn->fn", passive, inp.moment_arm)
    sol, rows = _solve(inp, cols, np.zeros(lmt.shape), bound / cols, rhs, exponent,
                       progress, cancel or CancelToken(), block_frames)
    M = lmt.shape[1]
    active = np.clip(sol.z[:, :M], 0.0, None) * cols
    tendon = active + passive
    activation, _ = mm.activation_from_force(mp, tendon, lmt, vmt)
    return _finish("pcsa", float(exponent), mp.names, inp, sol, rows, M, tendon, active,
                   passive, activation, bound, times, feasibility_tol)


def activation_criterion(mp: mm.MuscleParameters, mt_length, mt_velocity, moment_arm, tau,
                         *, exponent: float = 2.0, actuators: ActuatorColumns | None = None,
                         opensim_compatible: bool = True, min_control=None, max_control=None,
                         constrained=None, coordinate_names=None, times=None,
                         feasibility_tol: float = FEASIBILITY_TOL,
                         block_frames: int = BLOCK_FRAMES,
                         progress: ProgressCallback = no_progress,
                         cancel: CancelToken | None = None) -> MuscleForceResult:
    """OpenSim's static optimisation criterion (see the module docstring).

    Parameters
    ----------
    mp : MuscleParameters
    mt_length, mt_velocity : ndarray, shape (F, M)
        m, m/s.
    moment_arm : ndarray, shape (F, M, n)
    tau : ndarray, shape (F, n)
    exponent : float
        OpenSim's ``activation_exponent``.
    actuators : ActuatorColumns, optional
        From an OpenSim actuator force set (:func:`actuator_columns`).
    opensim_compatible : bool
        True: force ``p f0 f_l f_v cos(alpha)`` only, as OpenSim; False: plus the
        rigid-tendon passive fibre force.
    min_control, max_control : array_like, shape (M,), optional
        Muscle control bounds (default: the minimum activation, OpenSim's default
        ``min_control`` of its muscles, and 1).
    constrained, coordinate_names, times, feasibility_tol, block_frames, progress, cancel
        As :func:`pcsa_criterion`.

    Returns
    -------
    MuscleForceResult
    """
    inp = _inputs(moment_arm, tau, actuators, constrained, coordinate_names)
    lmt, vmt = np.asarray(mt_length, float), np.asarray(mt_velocity, float)
    strength = mm.max_active_force(mp, lmt, vmt, opensim_compatible=opensim_compatible)
    if opensim_compatible:
        passive = np.zeros(lmt.shape)
    else:
        fib = mm.rigid_tendon_fibers(mp, lmt, vmt)
        fpe, _ = mm.passive_force_length(mp, fib.norm_length)
        passive = mp.max_isometric_force * fpe * fib.cos_pennation
    lo = mp.min_activation if min_control is None else np.asarray(min_control, float)
    hi = np.ones(mp.n_muscles) if max_control is None else np.asarray(max_control, float)
    F = lmt.shape[0]
    rhs = inp.tau - np.einsum("fm,fmn->fn", passive, inp.moment_arm)
    sol, rows = _solve(inp, strength, np.broadcast_to(lo, (F, mp.n_muscles)),
                       np.broadcast_to(hi, (F, mp.n_muscles)), rhs, exponent, progress,
                       cancel or CancelToken(), block_frames)
    M = mp.n_muscles
    activation = sol.z[:, :M]
    active = activation * strength
    return _finish("activation", float(exponent), mp.names, inp, sol, rows, M,
                   active + passive, active, passive, activation, strength, times,
                   feasibility_tol)


def muscle_forces(model: BodyModel, q, qd, tau, *, criterion: str = "pcsa",
                  exponent: float = 2.0, actuators=(), opensim_compatible: bool = True,
                  geometry: MuscleGeometry | None = None, times=None,
                  passive_joint_moments: bool = True, block_frames: int = BLOCK_FRAMES,
                  progress: ProgressCallback = no_progress,
                  cancel: CancelToken | None = None) -> MuscleForceResult:
    """Muscle forces of ``model`` over a motion: geometry, mechanics and optimisation.

    The muscles and actuators are asked for the inverse-dynamics generalised forces less
    the model's passive elastic joint moments (:attr:`.model.BodyModel.passive_moments`,
    the paper's Figure 4; OpenSim's static optimisation likewise keeps the model's other
    forces in its dynamics). Without ``geometry`` the muscle paths are computed block by
    block of frames with the optimisation, so memory does not grow with the length of
    the capture.

    Parameters
    ----------
    model : BodyModel
    q, qd : ndarray, shape (F, n)
        Coordinates and speeds (rad, m, per s).
    tau : ndarray, shape (F, n)
        Inverse-dynamics generalised forces (with the ground reactions applied).
    criterion : {"pcsa", "activation"}
    exponent : float
    actuators : sequence of Actuator
        Residual and reserve actuators (an OpenSim actuator force set), if any.
    opensim_compatible : bool
        For ``criterion="activation"``.
    geometry : MuscleGeometry, optional
        Precomputed :func:`.muscle_geometry.muscle_geometry` of all muscles, with speeds.
    times : ndarray, shape (F,), optional
        For the report.
    passive_joint_moments : bool
        Take the model's passive joint moments off ``tau`` first.
    block_frames : int
    progress, cancel : see :mod:`.progress`

    Returns
    -------
    MuscleForceResult
    """
    if criterion not in ("pcsa", "activation"):
        raise ValueError(f"unknown criterion {criterion!r}")
    if not model.muscles:
        raise ModelError("the model has no muscles", item=model.name,
                         hint="Muscle forces need a model with muscles.")
    cancel = cancel or CancelToken()
    q = np.atleast_2d(np.asarray(q, float))
    qd = np.atleast_2d(np.asarray(qd, float))
    tau = np.atleast_2d(np.asarray(tau, float))
    F = q.shape[0]
    chosen = geometry.muscles if geometry is not None else tuple(range(len(model.muscles)))
    muscles = [model.muscles[i] for i in chosen]
    mp = mm.muscle_parameters(muscles)
    pcsa = [m.pcsa for m in muscles]
    area = None if any(a is None for a in pcsa) else np.array(pcsa, float)
    rows = _independent(model, model.n_coordinates)
    table = path_table(model) if geometry is None else None
    passive = passive_joint_moment(model, q) if passive_joint_moments else np.zeros_like(tau)
    asked = tau - passive
    parts = []
    blocks = [slice(0, F)] if geometry is not None else _blocks(F, block_frames)
    for sl in blocks:
        cancel.check()
        geo = geometry if geometry is not None else muscle_geometry(
            model, q[sl], qd[sl], table=table)
        speed = geo.lengthening_speed if geo.lengthening_speed is not None else \
            np.zeros_like(geo.length)
        acts = actuator_columns(model, q[sl], actuators) if actuators else None

        def report(done, total, stage, start=sl.start):
            progress(start + done, F, stage)

        common = dict(exponent=exponent, actuators=acts, constrained=rows,
                      coordinate_names=model.coordinate_names,
                      times=None if times is None else np.asarray(times)[sl],
                      block_frames=block_frames, progress=report, cancel=cancel)
        if criterion == "pcsa":
            parts.append(pcsa_criterion(mp, geo.length, speed, geo.moment_arm, asked[sl],
                                        pcsa=area, **common))
        else:
            parts.append(activation_criterion(mp, geo.length, speed, geo.moment_arm,
                                              asked[sl], opensim_compatible=opensim_compatible,
                                              **common))
    result = _concat_results(parts, [sl.start for sl in blocks])
    return dataclasses.replace(result, passive_joint_moment=passive)


def passive_joint_moment(model: BodyModel, q) -> np.ndarray:
    """The model's passive elastic joint moments, generalised forces (F, n), N m.

    Each :class:`.model.PassiveJointMoment` adds ``function(q[depends_on...])`` to its
    coordinate (positive in the coordinate's positive direction).
    """
    q = np.atleast_2d(np.asarray(q, float))
    out = np.zeros(q.shape)
    for pm in model.passive_moments:
        args = [q[:, i] for i in pm.depends_on]
        out[:, pm.coordinate] += np.asarray(pm.function(*args), float).reshape(-1)
    return out


def _concat_results(parts, starts) -> MuscleForceResult:
    if len(parts) == 1:
        return parts[0]
    first = parts[0]

    def cat(name):
        return np.concatenate([getattr(p, name) for p in parts])

    issues = tuple(dataclasses.replace(i, frame=i.frame + start)
                   for p, start in zip(parts, starts, strict=True) for i in p.issues)
    return dataclasses.replace(
        first, tendon_force=cat("tendon_force"), active_force=cat("active_force"),
        passive_force=cat("passive_force"), activation=cat("activation"),
        max_active_force=cat("max_active_force"), actuator_control=cat("actuator_control"),
        actuator_force=cat("actuator_force"), residual=cat("residual"), issues=issues,
        solution=_concat_solutions([p.solution for p in parts]))
