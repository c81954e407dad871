"""Feet on the ground: prescribed contact-body poses and closed-chain inverse kinematics.

While a foot is down its contact body (:class:`.phases.FootChain`) follows a prescribed
motion (:func:`stance_targets`) that meets its pose, velocity and acceleration in the
boundary states: a foot that rolls off or onto the ground in the capture (push-off, the
foot flattening after heel strike) keeps doing so, and a foot at rest stays put. So every
coordinate, dependent ones included, meets the boundary states exactly. A stance that
begins and ends inside the motion needs its landing pose from the caller.

Closed-chain IK solves ``pose(q) = target`` for the dependent coordinates of every foot
down by Newton's method on the six-component error ``[rotation; position]`` (the rotation
error is ``vee(skew(R R_target^T))``, the sine of the error angle about its axis, in
ground) with the analytic spatial Jacobians of :func:`~musclemotion.core.kinematics.
body_jacobians` (damped normal equations, so a leg near full extension takes bounded
steps), vectorised over all samples, each warm-started from the posture it is given.
Velocities and accelerations of the dependent coordinates follow from the derivatives of
the constraint: ``J_D qd_D = V_target - J_I qd_I`` and
``J_D qdd_D = A_target - J_I qdd_I - Jdot qd``, where ``Jdot qd`` (the velocity-product
acceleration of the contact body) is the central difference of ``J`` along ``qd``
(``(J(q + e qd) - J(q - e qd)) qd / 2e``, truncation error ``O(e^2)``, ``|e qd|`` about
1e-4 rad).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import DataMismatchError
from ..kinematics import (
    body_jacobians,
    body_transforms,
    body_transforms_and_jacobians,
    coupling_matrix,
    full_coordinates,
)
from ..model import BodyModel
from .phases import FootChain, Phase

__all__ = [
    "BodyMotion",
    "ContactTargets",
    "Rates",
    "StanceInterval",
    "body_motion",
    "closed_chain_positions",
    "closed_chain_rates",
    "contact_bias",
    "contact_jacobians",
    "dependent_accelerations",
    "dependent_velocities",
    "edge_damping",
    "full_state",
    "rotation_error",
    "stance_intervals",
    "stance_targets",
    "velocity_product",
]

_JDOT_STEP = 1e-4  # rad (or m) moved along qd for the central difference of C
_JDOT_TIME = 1e-5  # s along the motion for the difference of J
_DAMPING = 1e-10
_EDGE_DAMPING = 1e-4
EDGE_RESIDUAL = 1e-9
"""A closed-chain residual above this means the feet did not reach their targets."""


@dataclass(frozen=True)
class StanceInterval:
    """A foot on the ground from ``start`` to ``end`` (s)."""

    foot: int
    start: float
    end: float


def stance_intervals(phases: tuple[Phase, ...], n_feet: int) -> tuple[StanceInterval, ...]:
    """Each foot's maximal intervals on the ground."""
    out = []
    for k in range(n_feet):
        begin = None
        for phase in phases:
            if phase.contact[k] and begin is None:
                begin = phase.start
            if not phase.contact[k] and begin is not None:
                out.append(StanceInterval(k, begin, phase.start))
                begin = None
        if begin is not None:
            out.append(StanceInterval(k, begin, phases[-1].end))
    return tuple(out)


@dataclass(frozen=True)
class ContactTargets:
    """Prescribed contact-body poses at T sample times for n_f feet.

    Attributes
    ----------
    contact : ndarray of bool, shape (T, n_f)
        Whether the foot is down (its pose prescribed).
    rotation : ndarray, shape (T, n_f, 3, 3)
        Ground <- contact body.
    position : ndarray, shape (T, n_f, 3)
        The contact body's origin, m.
    velocity : ndarray, shape (T, n_f, 6)
        ``[angular velocity (rad/s); origin velocity (m/s)]``, in ground.
    acceleration : ndarray, shape (T, n_f, 6)
        Their time derivatives.
    """

    contact: np.ndarray
    rotation: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    def take(self, rows: np.ndarray) -> ContactTargets:
        """The targets of samples ``rows`` (e.g. a batch of perturbed copies)."""
        return ContactTargets(self.contact[rows], self.rotation[rows], self.position[rows],
                              self.velocity[rows], self.acceleration[rows])

    def _replace_velocity(self, value: float) -> ContactTargets:
        """The same targets with every velocity set to ``value``."""
        return ContactTargets(self.contact, self.rotation, self.position,
                              np.full_like(self.velocity, value), self.acceleration)


def _euler_frames(angles: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For body-fixed X-Y-Z angles (T, 3): the rotation ``Rx Ry Rz`` (T, 3, 3) and the two
    axes ``Rx y`` and ``Rx Ry z`` (T, 3) that map angle rates to angular velocity:
    ``w = a' x + b' (Rx y) + c' (Rx Ry z)`` (in the frame the angles are measured from)."""
    from ..kinematics import rotation_from_body_fixed_xyz

    a, b = angles[:, 0], angles[:, 1]
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    y1 = np.stack([np.zeros_like(a), ca, sa], axis=1)
    z2 = np.stack([sb, -sa * cb, ca * cb], axis=1)
    return rotation_from_body_fixed_xyz(angles), y1, z2


def _euler_motion(e: np.ndarray, de: np.ndarray, dde: np.ndarray):
    """Rotation (T, 3, 3), angular velocity and acceleration (T, 3) of body-fixed X-Y-Z
    angles ``e`` with their first and second time derivatives (all (T, 3)), exactly."""
    R, y1, z2 = _euler_frames(e)
    x = np.broadcast_to(np.array([1.0, 0.0, 0.0]), e.shape)
    w1 = de[:, :1] * x  # angular velocity of the first rotation
    w2 = w1 + de[:, 1:2] * y1
    w = w2 + de[:, 2:3] * z2
    # axes move with the rotations before them: d(y1)/dt = w1 x y1, d(z2)/dt = w2 x z2
    alpha = (dde[:, :1] * x + dde[:, 1:2] * y1 + dde[:, 2:3] * z2
             + de[:, 1:2] * np.cross(w1, y1) + de[:, 2:3] * np.cross(w2, z2))
    return R, w, alpha


def _euler_rates(e: np.ndarray, w: np.ndarray, alpha: np.ndarray):
    """Angle rates and their derivatives (3,) giving angular velocity ``w`` and
    acceleration ``alpha`` (3,) at angles ``e`` (3,): the inverse of :func:`_euler_motion`."""
    _, y1, z2 = _euler_frames(e[None, :])
    E = np.stack([np.array([1.0, 0.0, 0.0]), y1[0], z2[0]], axis=1)
    de = np.linalg.solve(E, w)
    _, _, bias = _euler_motion(e[None, :], de[None, :], np.zeros((1, 3)))
    dde = np.linalg.solve(E, alpha - bias[0])
    return de, dde


@dataclass(frozen=True)
class BodyMotion:
    """Poses (n_f, 4, 4), spatial velocities and accelerations (n_f, 6) of the contact
    bodies in one state (``[angular; origin linear]``, ground)."""

    pose: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


def velocity_product(model: BodyModel, q: np.ndarray, qd: np.ndarray,
                     bodies: list[int], jacobian: np.ndarray | None = None) -> np.ndarray:
    """``Jdot qd`` of the given bodies (F, k, 6).

    Without ``jacobian``: the central difference of the bodies' spatial Jacobians along
    ``qd``, ``(J(q + e qd) - J(q - e qd)) qd / 2e``. With ``jacobian`` (the bodies'
    ``J(q)``, (F, k, 6, n)): the forward difference ``(J(q + e qd) - J(q)) qd / e``, half the
    cost. ``e = 1e-5 s``: the configuration a moment along the motion (truncation error
    about ``e |qd|`` relative, 1e-4 at 10 rad/s).
    """
    q, qd = np.atleast_2d(q), np.atleast_2d(qd)
    step = _JDOT_TIME * qd
    Jp = body_jacobians(model, q + step, bodies=bodies)
    if jacobian is None:
        Jm = body_jacobians(model, q - step, bodies=bodies)
        return np.einsum("fkij,fj->fki", Jp - Jm, qd) / (2.0 * _JDOT_TIME)
    return np.einsum("fkij,fj->fki", Jp - jacobian, qd) / _JDOT_TIME


def body_motion(model: BodyModel, chains: tuple[FootChain, ...], q: np.ndarray,
                qd: np.ndarray, qdd: np.ndarray) -> BodyMotion:
    """The contact bodies' motion in the state ``q, qd, qdd`` (n,)."""
    bodies = [c.contact_body for c in chains]
    X = body_transforms(model, q)[bodies]
    J = body_jacobians(model, q)[bodies]
    V = J @ qd
    A = J @ qdd + velocity_product(model, q, qd, bodies)[0]
    return BodyMotion(X, V, A)


def _pose_track(tau: np.ndarray, X: np.ndarray, p, v, a, e, de, dde):
    """Pose, velocity, acceleration at (T,) from a position polynomial ``p, v, a`` (T, 3)
    and body-fixed X-Y-Z angles ``e, de, dde`` (T, 3) measured from the rotation ``X``."""
    R, w, alpha = _euler_motion(e, de, dde)
    R0 = X[:3, :3]
    return R0 @ R, p, np.concatenate([w @ R0.T, v], axis=1), np.concatenate(
        [alpha @ R0.T, a], axis=1)


def _taylor(tau: np.ndarray, m: BodyMotion, k: int):
    """The contact body's motion continued from one boundary state for times ``tau``
    (T,) after it (negative: before): second-order in position and in the angles."""
    X, V, A = m.pose[k], m.velocity[k], m.acceleration[k]
    R0 = X[:3, :3]
    de0, dde0 = _euler_rates(np.zeros(3), R0.T @ V[:3], R0.T @ A[:3])
    t = tau[:, None]
    e = de0 * t + 0.5 * dde0 * t**2
    de = de0 + dde0 * t
    dde = np.broadcast_to(dde0, e.shape)
    p = X[:3, 3] + V[3:] * t + 0.5 * A[3:] * t**2
    v = V[3:] + A[3:] * t
    acc = np.broadcast_to(A[3:], p.shape)
    return _pose_track(tau, X, p, v, acc, e, de, dde)


def _quintic(tau: np.ndarray, length: float, y0, y1):
    """Quintic Hermite interpolation (value, rate, acceleration) of (3,)-vectors with
    boundary triples ``y0 = (value, rate, acc)`` and ``y1``; returns three (T, 3)."""
    from .trajectory import basis

    B = basis(0.0, length, 0, tau)
    b = np.stack([np.concatenate([y0[0][i:i + 1], y0[1][i:i + 1], y0[2][i:i + 1],
                                  y1[0][i:i + 1], y1[1][i:i + 1], y1[2][i:i + 1]])
                  for i in range(3)])
    out = B.evaluate(b, order=2)
    return out[0], out[1], out[2]


def _spanning(tau: np.ndarray, length: float, m0: BodyMotion, m1: BodyMotion, k: int):
    """The contact body moved from its state in the first posture to that in the last."""
    X0, X1 = m0.pose[k], m1.pose[k]
    R0 = X0[:3, :3]
    from ..kinematics import body_fixed_xyz_from_rotation

    e1 = body_fixed_xyz_from_rotation(R0.T @ X1[:3, :3])
    de0, dde0 = _euler_rates(np.zeros(3), R0.T @ m0.velocity[k, :3],
                             R0.T @ m0.acceleration[k, :3])
    de1, dde1 = _euler_rates(e1, R0.T @ m1.velocity[k, :3], R0.T @ m1.acceleration[k, :3])
    e, de, dde = _quintic(tau, length, (np.zeros(3), de0, dde0), (e1, de1, dde1))
    p, v, a = _quintic(tau, length, (X0[:3, 3], m0.velocity[k, 3:], m0.acceleration[k, 3:]),
                       (X1[:3, 3], m1.velocity[k, 3:], m1.acceleration[k, 3:]))
    return _pose_track(tau, X0, p, v, a, e, de, dde)


def stance_targets(times: np.ndarray, phases: tuple[Phase, ...], chains: tuple[FootChain, ...],
                   start: BodyMotion, end: BodyMotion,
                   landing: dict[str, np.ndarray] | None = None) -> ContactTargets:
    """Contact-body targets at ``times``.

    The contact body's motion while its foot is down: where the stance spans the whole
    motion, a quintic (in the origin's position and in body-fixed X-Y-Z angles from the
    first pose) meeting its pose, velocity and acceleration in both boundary states; where
    the stance touches one end, its motion in that boundary state continued to second
    order (a foot rolling off or onto the ground as it did in the capture, still where
    given at rest); where it touches neither, fixed at a given landing pose.

    Parameters
    ----------
    times : ndarray, shape (T,)
        s.
    phases : tuple of Phase
    chains : tuple of FootChain
    start, end : BodyMotion
        The contact bodies' motion in the first and the last state.
    landing : dict of str to ndarray (4, 4), optional
        For a stance that neither starts at the first time nor ends at the last, the pose
        of that foot's contact body (by foot name).

    Returns
    -------
    ContactTargets
        For a sample exactly at a contact event, the foot counts as down.

    Raises
    ------
    DataMismatchError
        A stance inside the motion without a landing pose.
    """
    times = np.asarray(times, dtype=float)
    T, nf = times.size, len(chains)
    t0, tf = phases[0].start, phases[-1].end
    contact = np.zeros((T, nf), dtype=bool)
    R = np.broadcast_to(np.eye(3), (T, nf, 3, 3)).copy()
    p = np.zeros((T, nf, 3))
    V = np.zeros((T, nf, 6))
    A = np.zeros((T, nf, 6))
    landing = landing or {}
    for stance in stance_intervals(phases, nf):
        k = stance.foot
        name = chains[k].foot.name
        rows = (times >= stance.start - 1e-12) & (times <= stance.end + 1e-12)
        contact[rows, k] = True
        if not rows.any():
            continue
        at_start, at_end = stance.start <= t0, stance.end >= tf
        if at_start and at_end:
            track = _spanning(times[rows] - t0, tf - t0, start, end, k)
        elif at_start:
            track = _taylor(times[rows] - t0, start, k)
        elif at_end:
            track = _taylor(times[rows] - tf, end, k)
        elif name in landing:
            X = np.asarray(landing[name], dtype=float)
            R[rows, k], p[rows, k] = X[:3, :3], X[:3, 3]
            continue
        else:
            raise DataMismatchError(
                f"the {name} foot is on the ground from {stance.start:g} to {stance.end:g} s, "
                "neither at the start nor at the end of the motion, and no landing pose was "
                "given", item=name,
                hint="Choose frames so that every stance includes one of them.")
        R[rows, k], p[rows, k], V[rows, k], A[rows, k] = track
    return ContactTargets(contact, R, p, V, A)


# --------------------------------------------------------------------------- solver
def rotation_error(R: np.ndarray, R_target: np.ndarray) -> np.ndarray:
    """``vee(skew(R R_target^T))`` (..., 3): the sine of the error angle about its axis,
    in ground; zero exactly where ``R == R_target``."""
    M = R @ np.swapaxes(R_target, -1, -2)
    return 0.5 * np.stack([M[..., 2, 1] - M[..., 1, 2], M[..., 0, 2] - M[..., 2, 0],
                           M[..., 1, 0] - M[..., 0, 1]], axis=-1)


def _errors(model, chains, q, targets, bodies=None):
    """The feet's pose errors (F, nf, 6); with ``bodies`` (K,) also those bodies'
    Jacobians at ``q`` (F, K, 6, n), from the same kinematics pass."""
    contact = [c.contact_body for c in chains]
    if bodies is None:
        X = body_transforms(model, q)[:, contact]  # (F, nf, 4, 4)
        J = None
    else:
        X, J = body_transforms_and_jacobians(model, q, bodies=bodies)
        X = X[:, contact]
    e = np.concatenate([rotation_error(X[..., :3, :3], targets.rotation),
                        X[..., :3, 3] - targets.position], axis=-1)  # (F, nf, 6)
    e = np.where(targets.contact[..., None], e, 0.0)
    return e if bodies is None else (e, J)


def _solve(J: np.ndarray, rhs: np.ndarray, damping=_DAMPING) -> np.ndarray:
    """Damped least-squares solution of ``J x = rhs`` for (F, 6, k) and (F, 6); the
    damping (scalar or (F,)) is relative to the mean diagonal of ``J' J``."""
    k = J.shape[-1]
    JT = np.swapaxes(J, -1, -2)
    N = JT @ J
    scale = np.trace(N, axis1=-2, axis2=-1)[:, None, None] / k + 1e-300
    d = np.asarray(damping, dtype=float).reshape(-1, 1, 1) if np.ndim(damping) else damping
    N = N + d * scale * np.eye(k)
    return np.linalg.solve(N, (JT @ rhs[..., None]))[..., 0]


def closed_chain_positions(model: BodyModel, chains: tuple[FootChain, ...], q: np.ndarray,
                           targets: ContactTargets, *, tolerance: float = 1e-12,
                           max_iterations: int = 40, max_step: float = 0.3,
                           jacobian_bodies=None):
    """Dependent coordinates that put every foot down on its target.

    Levenberg-Marquardt on each foot's six-component error: a step is kept only where it
    reduces the squared error, the damping shrinking after a success and growing after a
    failure, so a pose the legs cannot reach converges to the nearest reachable one (the
    least-squares solution) instead of wandering. Every step is projected onto the
    coordinates' ranges, so that the solution never jumps to a branch the joints cannot
    take (a foot turned over its toes, a knee bent backwards).

    Parameters
    ----------
    model : BodyModel
    chains : tuple of FootChain
    q : ndarray, shape (F, n)
        Independent coordinates set; the dependent ones are the starting guess.
    targets : ContactTargets
        F rows.
    tolerance : float
        On the largest error component (rad or m).
    max_iterations : int
    max_step : float
        Largest change of a coordinate in one step, rad or m.
    jacobian_bodies : sequence of int, optional
        Bodies whose Jacobians at the solution to return as well (from the passes the
        solution takes anyway).

    Returns
    -------
    q : ndarray, shape (F, n)
        A new array with the dependent coordinates of the feet down solved.
    residual : ndarray, shape (F,)
        The error left, ``sqrt(sum e^2)`` over the feet down (rad and m together; about 0
        where the feet reach their targets, and a smooth function of the pose where they
        cannot).
    jacobians : ndarray, shape (F, K, 6, n)
        With ``jacobian_bodies``: theirs (:func:`~musclemotion.core.kinematics.
        body_jacobians`) at ``q``.
    """
    q = np.array(q, dtype=float, copy=True)
    F = q.shape[0]
    bodies = [c.contact_body for c in chains]
    ranges = [(np.array([model.coordinates[c].range[0] for c in ch.dependent]),
               np.array([model.coordinates[c].range[1] for c in ch.dependent]))
              for ch in chains]
    for k, (ch, (lo, hi)) in enumerate(zip(chains, ranges, strict=True)):
        rows = np.flatnonzero(targets.contact[:, k])
        q[np.ix_(rows, ch.dependent)] = np.clip(q[np.ix_(rows, ch.dependent)], lo, hi)
    # the Jacobians come with the errors, at every trial posture: an accepted trial's are
    # the next step's (one kinematics pass per iteration)
    want = list(bodies) + [b for b in (jacobian_bodies or ()) if b not in bodies]
    e, Jw = _errors(model, chains, q, targets, want)
    sq = np.sum(e * e, axis=(1, 2))
    lam = np.full(F, _DAMPING)
    active = np.flatnonzero(np.abs(e).max(axis=(1, 2), initial=0.0) > tolerance)
    for _ in range(max_iterations):
        if active.size == 0:
            break
        sub = targets.take(active)
        J = Jw[active]  # (Fa, K, 6, n): the feet's contact bodies first
        trial = q[active].copy()
        for k, chain in enumerate(chains):
            down = sub.contact[:, k]
            if not down.any():
                continue
            dep = list(chain.dependent)
            dq = _solve(J[down, k][:, :, dep], -e[active[down], k], lam[active[down]])
            big = np.abs(dq).max(axis=1, keepdims=True)
            dq *= np.minimum(1.0, max_step / np.maximum(big, 1e-300))
            rows_k = np.flatnonzero(down)
            lo, hi = ranges[k]
            trial[np.ix_(rows_k, dep)] = np.clip(trial[np.ix_(rows_k, dep)] + dq, lo, hi)
        e_new, J_new = _errors(model, chains, trial, sub, want)
        sq_new = np.sum(e_new * e_new, axis=(1, 2))
        better = sq_new < sq[active]
        gain = (sq[active] - sq_new) / np.maximum(sq[active], 1e-300)
        rows = active[better]
        q[rows], e[rows], sq[rows] = trial[better], e_new[better], sq_new[better]
        Jw[rows] = J_new[better]
        lam[rows] = np.maximum(lam[rows] / 10.0, _DAMPING)
        lam[active[~better]] *= 10.0
        err = np.abs(e[active]).max(axis=(1, 2))
        # at a least-squares minimum: no step helps, or the last one barely did
        stalled = ((~better) & (lam[active] > 1e4)) | (better & (gain < 1e-10))
        active = active[(err > tolerance) & ~stalled]
    if jacobian_bodies is None:
        return q, np.sqrt(sq)
    return q, np.sqrt(sq), Jw[:, [want.index(b) for b in jacobian_bodies]]


@dataclass(frozen=True)
class Rates:
    """Dependent rates with the pieces that produced them (for reuse by copies whose
    positions are the same).

    Attributes
    ----------
    qd, qdd : ndarray, shape (F, n)
    jacobian : ndarray, shape (F, n_f, 6, n)
        Spatial Jacobians of the contact bodies.
    bias : ndarray, shape (F, n_f, 6)
        ``Jdot qd`` of the contact bodies (zero for feet not down).
    damping : ndarray, shape (F,)
    """

    qd: np.ndarray
    qdd: np.ndarray
    jacobian: np.ndarray
    bias: np.ndarray
    damping: np.ndarray


def contact_jacobians(model: BodyModel, chains: tuple[FootChain, ...], q: np.ndarray
                      ) -> np.ndarray:
    """Spatial Jacobians of the contact bodies, shape (F, n_f, 6, n)."""
    return body_jacobians(model, q, bodies=[c.contact_body for c in chains])


def edge_damping(residual: np.ndarray | None, F: int) -> np.ndarray:
    """The damping of the rate solves: tiny where the feet reach their targets, rising
    smoothly to 1e-4 as the residual grows to 1 mm (the legs beyond the edge of their
    reach, where the rates are singular), so the rates stay finite and continuous."""
    damping = np.full(F, _DAMPING)
    if residual is not None:
        u = np.clip(np.asarray(residual, dtype=float) / 1e-3, 0.0, 1.0)
        damping = damping + _EDGE_DAMPING * u * u
    return damping


def dependent_velocities(chains, J, qd, targets, damping) -> np.ndarray:
    """``qd`` (F, n) with the dependent entries of the feet down solved from
    ``J_D qd_D = V_target - J_I qd_I``."""
    qd = np.array(qd, dtype=float, copy=True)
    for k, chain in enumerate(chains):
        down = targets.contact[:, k]
        if down.any():
            qd[np.ix_(down, chain.dependent)] = 0.0
    for k, chain in enumerate(chains):
        down = targets.contact[:, k]
        if not down.any():
            continue
        JD = J[down, k][:, :, list(chain.dependent)]
        known = np.einsum("fij,fj->fi", J[down, k], qd[down])
        qd[np.ix_(down, chain.dependent)] = _solve(JD, targets.velocity[down, k] - known,
                                                   damping[down])
    return qd


def dependent_accelerations(chains, J, bias, qdd, targets, damping) -> np.ndarray:
    """``qdd`` (F, n) with the dependent entries of the feet down solved from
    ``J_D qdd_D = A_target - J_I qdd_I - Jdot qd``."""
    qdd = np.array(qdd, dtype=float, copy=True)
    for k, chain in enumerate(chains):
        down = targets.contact[:, k]
        if down.any():
            qdd[np.ix_(down, chain.dependent)] = 0.0
    for k, chain in enumerate(chains):
        down = targets.contact[:, k]
        if not down.any():
            continue
        JD = J[down, k][:, :, list(chain.dependent)]
        known = np.einsum("fij,fj->fi", J[down, k], qdd[down]) + bias[down, k]
        qdd[np.ix_(down, chain.dependent)] = _solve(JD, targets.acceleration[down, k] - known,
                                                    damping[down])
    return qdd


def contact_bias(model: BodyModel, chains: tuple[FootChain, ...], q: np.ndarray,
                 qd: np.ndarray, targets: ContactTargets, jacobian: np.ndarray) -> np.ndarray:
    """``Jdot qd`` of the contact bodies (F, n_f, 6) where a foot is down, by the forward
    difference of :func:`velocity_product` from their Jacobians ``jacobian`` at ``q``."""
    bias = np.zeros((q.shape[0], len(chains), 6))
    rows = np.flatnonzero(targets.contact.any(axis=1))
    if rows.size:
        bias[rows] = velocity_product(model, q[rows], qd[rows],
                                      [c.contact_body for c in chains], jacobian[rows])
    return bias


def closed_chain_rates(model: BodyModel, chains: tuple[FootChain, ...], q: np.ndarray,
                       qd: np.ndarray, qdd: np.ndarray, targets: ContactTargets,
                       jacobian: np.ndarray | None = None,
                       residual: np.ndarray | None = None) -> Rates:
    """Velocities and accelerations of the dependent coordinates of the feet down.

    Parameters
    ----------
    q : ndarray, shape (F, n)
        A solution of :func:`closed_chain_positions`.
    qd, qdd : ndarray, shape (F, n)
        Independent rates set (dependent entries are ignored).
    targets : ContactTargets
    jacobian : ndarray, shape (F, n_f, 6, n), optional
        :func:`contact_jacobians` at ``q`` if already computed.
    residual : ndarray, shape (F,), optional
        The position residual (see :func:`edge_damping`).

    Returns
    -------
    Rates
        New arrays with the dependent entries of the feet down filled.
    """
    J = contact_jacobians(model, chains, q) if jacobian is None else jacobian
    damping = edge_damping(residual, q.shape[0])
    qd = dependent_velocities(chains, J, qd, targets, damping)
    bias = contact_bias(model, chains, q, qd, targets, J)
    qdd = dependent_accelerations(chains, J, bias, qdd, targets, damping)
    return Rates(qd, qdd, J, bias, damping)


def full_state(model: BodyModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every coordinate's value, rate and acceleration for the dynamics: locked ones at
    their default with zero rates, coupled ones from their couplers by the chain rule
    (``qd_full = C qd``, ``qdd_full = C qdd + Cdot qd`` with ``Cdot qd`` the central
    difference of the coupling matrix along ``qd``)."""
    q_full = full_coordinates(model, q)
    if not model.couplers:
        locked = [i for i, c in enumerate(model.coordinates) if c.locked]
        qd_full, qdd_full = np.array(qd, dtype=float), np.array(qdd, dtype=float)
        qd_full[:, locked] = 0.0
        qdd_full[:, locked] = 0.0
        return q_full, qd_full, qdd_full
    C = coupling_matrix(model, q)
    speed = np.abs(qd).max(axis=1)
    eps = _JDOT_STEP / np.maximum(speed, 1e-12)
    step = eps[:, None] * qd
    dC = (coupling_matrix(model, q + step) - coupling_matrix(model, q - step)) / (
        2.0 * eps[:, None, None])
    qd_full = np.einsum("fij,fj->fi", C, qd)
    qdd_full = np.einsum("fij,fj->fi", C, qdd) + np.einsum("fij,fj->fi", dC, qd)
    return q_full, qd_full, qdd_full
