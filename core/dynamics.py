"""Inverse dynamics by the recursive Newton-Euler algorithm, vectorised over frames.

The joints are OpenSim CustomJoints (Simbody's FunctionBased mobilizer; conventions in
:mod:`.model`): the child's joint frame M moves in the parent's joint frame F by
``R_FM = R(v0, a0) R(v1, a1) R(v2, a2)`` and ``p_FM = v3 a3 + v4 a4 + v5 a5`` with
``v_k = f_k(q)``. The mobilities are the coordinates' time derivatives (``u = qdot``, as
Simbody's FunctionBased mobilizer has ``nq == nu``), so the generalised force of a
coordinate is the one conjugate to its rate in the power balance: a moment (N m) for a
rotational coordinate, a force (N) for a translational one, ``N m / unit`` in general.

Joint velocity and acceleration include the derivatives of the transform functions
(Simbody's ``FunctionBasedImpl::buildH`` / ``buildHdot``): with ``W = [a0, R0 a1,
R0 R1 a2]`` the rotation axes in F,

``w_FM = sum_i W_i dv_i/dt``,  ``dw_FM/dt = sum_i (W_i d2v_i/dt2 + dW_i/dt dv_i/dt)``,
``dW_i/dt = (sum_{j<i} W_j dv_j/dt) x W_i``,  ``dv/dt = f' qd``,
``d2v/dt2 = f' qdd + qd' f'' qd``.

Constraints are handled as OpenSim's ``InverseDynamicsSolver`` does, which calls
``SimbodyMatterSubsystem::calcResidualForceIgnoringConstraints``: every coordinate,
locked or coupled, is a free mobility moving as ``q, qd, qdd`` say, and receives its own
generalised force (a locked coordinate's is what the lock must supply; a coupled one's
is what the coupler must supply). :func:`project_couplers` folds the dependent
coordinates' forces onto the independent ones where a caller wants that instead.

Sign and units: ``tau = M(q) qdd + C(q, qd) - G(q) - J' f_ext``, the generalised forces
that, applied by the joints, produce the motion (OpenSim's ``id.sto``).

External loads are spatial forces per body in ground coordinates, shape
``(F, n_bodies, 6)``: ``[moment about the ground origin (N m); force (N)]`` (the
[angular; linear] order of :func:`.kinematics.body_jacobians`);
:mod:`.external_loads` builds them.

The cost is O(n) per frame (one outward and one inward pass over the bodies); every
operation works on all frames at once.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np

from .errors import ModelError
from .functions import LinearFunction
from .model import BodyModel, Joint, TransformAxis

__all__ = [
    "NewtonEulerResult",
    "inverse_dynamics",
    "newton_euler",
    "mass_matrix",
    "acceleration_response",
    "bias_forces",
    "project_couplers",
    "residual_wrench",
    "wrench_about",
]

_FD_STEP = 1e-6  # for mixed second partials of multi-argument transform functions only
_BLOCK = 1024  # frames per vectorised pass (keeps the working set in cache)


# --------------------------------------------------------------------------- small algebra
def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (..., 3) arrays (faster than ``np.cross`` here)."""
    out = np.empty(a.shape if a.shape == b.shape else np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _mv(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``R @ v`` for (F, 3, 3) (or (3, 3)) and (F, 3) (or (3,))."""
    return np.matmul(R, v[..., None])[..., 0]


def _mtv(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``R.T @ v`` row-wise."""
    return np.matmul(v[..., None, :], R)[..., 0, :]


def _axis_rotation(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Right-handed rotation by ``angle`` (F,) about the unit ``axis`` (3,): (F, 3, 3)."""
    c = np.cos(angle)[:, None, None]
    s = np.sin(angle)[:, None, None]
    x, y, z = axis
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return c * np.eye(3) + s * K + (1.0 - c) * np.outer(axis, axis)


def _principal(unit: np.ndarray) -> tuple[int, float] | None:
    """``(i, sign)`` for a unit vector ``sign e_i``, else None."""
    nonzero = np.flatnonzero(unit)
    if nonzero.size != 1:
        return None
    i = int(nonzero[0])
    return i, float(unit[i])


def _principal_rotation(principal: tuple[int, float], angle: np.ndarray) -> np.ndarray:
    """:func:`_axis_rotation` about ``sign e_i``, entry by entry the numbers its formula
    ``c I + s K + (1 - c) a a'`` gives (the axis's diagonal entry is ``c + (1 - c)``)."""
    i, sign = principal
    j, k = (i + 1) % 3, (i + 2) % 3
    c = np.cos(angle)
    s = np.sin(angle) * sign
    R = np.zeros((angle.shape[0], 3, 3))
    R[:, i, i] = c + (1.0 - c)
    R[:, j, j] = c
    R[:, k, k] = c
    R[:, k, j] = s
    R[:, j, k] = -s
    return R


def wrench_about(wrench: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Move the moment of a spatial force from the ground origin to ``point``.

    Parameters
    ----------
    wrench : ndarray, shape (..., 6)
        ``[moment about the ground origin (N m); force (N)]``.
    point : ndarray, shape (..., 3)
        m, in ground.

    Returns
    -------
    ndarray, shape (..., 6)
        ``[moment about point; force]``: ``n_p = n_O - p x f``.
    """
    wrench = np.asarray(wrench, dtype=float)
    out = wrench.copy()
    out[..., :3] = wrench[..., :3] - _cross(np.asarray(point, dtype=float), wrench[..., 3:])
    return out


# --------------------------------------------------------------------------- joint motion
@dataclass
class _AxisValue:
    """One TransformAxis at every frame: value, rate, acceleration, partials."""

    value: np.ndarray  # (F,)
    rate: np.ndarray  # (F,)
    accel: np.ndarray  # (F,)
    partials: list  # [(coordinate index, d value / d q (F,)), ...]


def _frames_of(value, F: int) -> np.ndarray:
    value = np.asarray(value, dtype=float)
    return value if value.shape == (F,) else np.broadcast_to(value, (F,))


def _eval_axis(axis: TransformAxis, q, qd, qdd) -> _AxisValue:
    F = q.shape[0]
    coords = axis.coordinates
    f = axis.function
    if not coords:
        zero = np.zeros(F)
        value = zero if f is None else _frames_of(f(), F)
        return _AxisValue(value, zero, zero, [])
    if f is None or isinstance(f, LinearFunction):  # the usual case, done directly
        if len(coords) != 1:
            raise ModelError(f"a transform axis without a function must take one "
                             f"coordinate, not {len(coords)}")
        c = coords[0]
        if f is None or (f.slope == 1.0 and f.intercept == 0.0):
            return _AxisValue(q[:, c], qd[:, c], qdd[:, c], [(c, np.ones(F))])
        return _AxisValue(f.slope * q[:, c] + f.intercept, f.slope * qd[:, c],
                          f.slope * qdd[:, c], [(c, np.full(F, f.slope))])
    x = [q[:, c] for c in coords]
    value = _frames_of(f(*x), F)
    d1 = [_frames_of(f.derivative(*x, wrt=j, order=1), F) for j in range(len(coords))]
    rate = sum(d1[j] * qd[:, c] for j, c in enumerate(coords))
    accel = sum(d1[j] * qdd[:, c] for j, c in enumerate(coords))
    for j, cj in enumerate(coords):
        d2 = np.asarray(f.derivative(*x, wrt=j, order=2), dtype=float)
        accel = accel + d2 * qd[:, cj] ** 2
        for k in range(j + 1, len(coords)):
            # mixed partial by a central difference of the analytic first derivative
            xp = list(x)
            xm = list(x)
            xp[k] = x[k] + _FD_STEP
            xm[k] = x[k] - _FD_STEP
            d2jk = (f.derivative(*xp, wrt=j, order=1)
                    - f.derivative(*xm, wrt=j, order=1)) / (2 * _FD_STEP)
            accel = accel + 2.0 * d2jk * qd[:, cj] * qd[:, coords[k]]
    partials: dict[int, np.ndarray] = {}
    for j, c in enumerate(coords):
        partials[c] = partials.get(c, 0.0) + d1[j]
    return _AxisValue(value, _frames_of(rate, F), _frames_of(accel, F),
                      list(partials.items()))


@dataclass
class _JointMotion:
    """Relative motion of M in F (everything expressed in F)."""

    R: np.ndarray  # (F, 3, 3)  R_FM
    p: np.ndarray  # (F, 3)     p_FM
    w: np.ndarray  # (F, 3)     angular velocity of M in F
    v: np.ndarray  # (F, 3)     velocity of M's origin in F
    dw: np.ndarray  # (F, 3)    d w / dt (in F)
    a: np.ndarray  # (F, 3)     acceleration of M's origin in F
    columns: dict  # coordinate -> (Sw (F, 3), Sv (F, 3)): d(w, v) / d qdot_c


def _unit(axis) -> np.ndarray:
    a = np.asarray(axis, dtype=float)
    n = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    if n == 0.0:
        raise ModelError("a joint transform axis has zero length")
    return a / n


def _joint_motion(joint: Joint, q, qd, qdd) -> _JointMotion:
    F = q.shape[0]
    R = None  # None: identity so far
    p = np.zeros((F, 3))
    w = None  # None: zero so far
    v = np.zeros((F, 3))
    dw = np.zeros((F, 3))
    a = np.zeros((F, 3))
    columns: dict[int, list] = {}

    def column(c):
        if c not in columns:
            columns[c] = [np.zeros((F, 3)), np.zeros((F, 3))]
        return columns[c]

    for axis in joint.axes:
        if axis.kind not in ("rotation", "translation"):
            raise ModelError(f"joint {joint.name}: unknown transform axis kind {axis.kind!r}",
                             item=joint.name)
        unit = _unit(axis.axis)
        if not axis.coordinates:  # a constant rotation or translation
            value = 0.0 if axis.function is None else float(np.asarray(axis.function()))
            if value == 0.0:
                continue
            if axis.kind == "translation":
                p = p + unit * value
            else:
                Rc = _axis_rotation(unit, np.array([value]))[0]
                R = np.broadcast_to(Rc, (F, 3, 3)) if R is None else np.matmul(R, Rc)
            continue
        val = _eval_axis(axis, q, qd, qdd)
        if axis.kind == "rotation":
            principal = _principal(unit)
            if R is None:
                W = np.broadcast_to(unit, (F, 3))
            elif principal is not None:  # R @ (+-e_i), exactly
                W = R[:, :, principal[0]] * principal[1]
            else:
                W = _mv(R, unit)
            rate = val.rate[:, None]
            if w is None:
                w = W * rate
            else:
                dw = dw + _cross(w, W) * rate  # w: angular velocity of the preceding rotations
                w = w + W * rate
            dw = dw + W * val.accel[:, None]
            for c, d in val.partials:
                column(c)[0] += W * d[:, None]
            Ri = (_axis_rotation(unit, val.value) if principal is None
                  else _principal_rotation(principal, val.value))
            R = Ri if R is None else np.matmul(R, Ri)
        else:
            p = p + unit * val.value[:, None]
            v = v + unit * val.rate[:, None]
            a = a + unit * val.accel[:, None]
            for c, d in val.partials:
                column(c)[1] += unit * d[:, None]
    R = np.broadcast_to(np.eye(3), (F, 3, 3)) if R is None else R
    w = np.zeros((F, 3)) if w is None else w
    return _JointMotion(R, p, w, v, dw, a, {c: tuple(cols) for c, cols in columns.items()})


def _frame_parts(joint: Joint):
    """The joint's parent-frame rotation and offset and child-frame rotation and offset,
    each None where it is the identity or zero."""
    Rpf, tpf = joint.X_parent[:3, :3], joint.X_parent[:3, 3]
    Rc, tc = joint.X_child[:3, :3], joint.X_child[:3, 3]
    eye = np.eye(3)
    return (None if np.array_equal(Rpf, eye) else Rpf, None if not np.any(tpf) else tpf,
            None if np.array_equal(Rc, eye) else Rc, None if not np.any(tc) else tc)


# --------------------------------------------------------------------------- the algorithm
@dataclass(frozen=True)
class NewtonEulerResult:
    """What one Newton-Euler pass computes over all frames.

    Attributes
    ----------
    tau : ndarray, shape (F, n)
        Generalised forces of the model's coordinates (N m or N).
    joint_wrench : ndarray, shape (F, n_bodies, 6)
        For each body, the spatial force its parent joint applies to it (and so to the
        whole subtree it carries), in ground, ``[moment about the ground origin; force]``;
        row 0 (ground) is zero.
    root_wrench : ndarray, shape (F, 6)
        The spatial force ground applies through the joints of its children: with no
        external loads this is the whole external wrench the motion needs (gravity and
        inertia); with measured loads applied it is the residual wrench.
    body_rotation : ndarray, shape (F, n_bodies, 3, 3)
        Ground <- body rotations.
    body_origin : ndarray, shape (F, n_bodies, 3)
        Body origins in ground, m.
    joint_origin : ndarray, shape (F, n_bodies, 3)
        Origin of each body's joint frame M in ground, m (row 0: zero).
    """

    tau: np.ndarray
    joint_wrench: np.ndarray
    root_wrench: np.ndarray
    body_rotation: np.ndarray
    body_origin: np.ndarray
    joint_origin: np.ndarray


def _as_frames(model: BodyModel, *arrays):
    n = model.n_coordinates
    out = []
    single = np.asarray(arrays[0]).ndim == 1
    for arr in arrays:
        arr = np.asarray(arr, dtype=float)
        if arr.ndim == 1:
            arr = arr[None, :]
        if arr.ndim != 2 or arr.shape[1] != n:
            raise ValueError(f"expected coordinates of shape (F, {n}), got {arr.shape}")
        out.append(arr)
    F = out[0].shape[0]
    for arr in out:
        if arr.shape[0] != F:
            raise ValueError("q, qd and qdd must have the same number of frames")
    return single, out


def _check_tree(model: BodyModel) -> list[Joint | None]:
    """The parent joint of each body (None for ground), checking the tree order."""
    by_child: list[Joint | None] = [None] * len(model.bodies)
    for joint in model.joints:
        if not 0 <= joint.parent < joint.child < len(model.bodies):
            raise ModelError(f"joint {joint.name}: bodies must be stored parents first",
                             item=joint.name)
        if by_child[joint.child] is not None:
            raise ModelError(f"body {model.bodies[joint.child].name} has two parent joints",
                             item=joint.name)
        by_child[joint.child] = joint
    for b in range(1, len(model.bodies)):
        if by_child[b] is None:
            raise ModelError(f"body {model.bodies[b].name} has no parent joint",
                             item=model.bodies[b].name)
    return by_child


def newton_euler(
    model: BodyModel,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    external: np.ndarray | None = None,
    *,
    gravity: bool = True,
    block: int = _BLOCK,
) -> NewtonEulerResult:
    """Recursive Newton-Euler inverse dynamics over all frames.

    Parameters
    ----------
    model : BodyModel
    q, qd, qdd : ndarray, shape (F, n)
        Every coordinate's value (rad or m), rate and acceleration, couplers and locks
        already applied (:func:`.kinematics.full_coordinates`).
    external : ndarray, shape (F, n_bodies, 6), optional
        External spatial forces on the bodies, in ground,
        ``[moment about the ground origin (N m); force (N)]``.
    gravity : bool
        Include the model's gravity.
    block : int
        Frames per vectorised pass: long captures go through in blocks of this many
        frames, so the working memory does not grow with the capture.

    Returns
    -------
    NewtonEulerResult
    """
    _, (q, qd, qdd) = _as_frames(model, q, qd, qdd)
    F = q.shape[0]
    nb = len(model.bodies)
    if external is not None:
        external = np.asarray(external, dtype=float)
        if external.shape != (F, nb, 6):
            raise ValueError(f"external loads must have shape {(F, nb, 6)}, "
                             f"got {external.shape}")
    if F <= block:
        return _newton_euler_block(model, q, qd, qdd, external, gravity)
    parts = [_newton_euler_block(model, q[k:k + block], qd[k:k + block], qdd[k:k + block],
                                 None if external is None else external[k:k + block], gravity)
             for k in range(0, F, block)]
    return NewtonEulerResult(*(np.concatenate([getattr(p, name) for p in parts])
                               for name in NewtonEulerResult.__dataclass_fields__))


def _levels(by_child: list) -> list[np.ndarray]:
    """The bodies (but ground) grouped by depth in the tree, each group in index order."""
    depth = [0] * len(by_child)
    for b in range(1, len(by_child)):
        depth[b] = depth[by_child[b].parent] + 1
    return [np.array([b for b in range(1, len(by_child)) if depth[b] == d])
            for d in range(1, max(depth, default=0) + 1)]


def _stacked_frames(joints: list):
    """:func:`_frame_parts` of several joints stacked, (k, 3, 3), (k, 3), (k, 3, 3),
    (k, 3); None where every joint has the identity or zero (the others' identities and
    zeros are exact in the products)."""
    parts = [_frame_parts(j) for j in joints]
    out = []
    for i, neutral in enumerate((np.eye(3), np.zeros(3), np.eye(3), np.zeros(3))):
        if all(p[i] is None for p in parts):
            out.append(None)
        else:
            out.append(np.stack([neutral if p[i] is None else p[i] for p in parts]))
    return tuple(out)


@dataclass(frozen=True)
class _Tree:
    """What the passes need of a model's tree, built once per model object: each body's
    parent joint, the bodies by depth, and for each depth its joints, their parents
    and their stacked frames (:func:`_stacked_frames`)."""

    by_child: list
    levels: list
    joints: list
    parents: list
    frames: list


_TREES: dict = {}


def _tree(model: BodyModel) -> _Tree:
    """The :class:`_Tree` of ``model``, cached for as long as the model object lives."""
    key = id(model)
    entry = _TREES.get(key)
    if entry is not None and entry[0]() is model:
        return entry[1]
    by_child = _check_tree(model)
    levels = _levels(by_child)
    joints = [[by_child[b] for b in bodies] for bodies in levels]
    tree = _Tree(by_child, levels, joints, [np.array([j.parent for j in js]) for js in joints],
                 [_stacked_frames(js) for js in joints])

    def forget(ref, key=key):
        current = _TREES.get(key)
        if current is not None and current[0] is ref:
            del _TREES[key]

    _TREES[key] = (weakref.ref(model, forget), tree)
    return tree


def _newton_euler_block(model, q, qd, qdd, external, gravity) -> NewtonEulerResult:
    """One vectorised outward and inward pass over all frames given."""
    tree = _tree(model)
    by_child = tree.by_child
    F = q.shape[0]
    nb = len(model.bodies)
    g = np.asarray(model.gravity, dtype=float) if gravity else np.zeros(3)

    # body-major arrays (a level's parents are whole blocks): (nb, F, ...)
    Rb = np.empty((nb, F, 3, 3))
    ob = np.zeros((nb, F, 3))
    pm = np.zeros((nb, F, 3))
    Rb[0] = np.eye(3)
    RF = np.empty((nb, F, 3, 3))  # ground <- each joint's parent frame F
    w = np.zeros((nb, F, 3))  # angular velocities (linear velocities are not needed)
    al = np.zeros((nb, F, 3))
    ac = np.zeros((nb, F, 3))
    motions: list = [None] * nb
    levels = tree.levels

    # outward pass, the bodies of one depth at a time: poses, angular velocities,
    # accelerations of every body's origin (ground, a parent at rest, is all zeros)
    for bodies, joints, parents, frames in zip(levels, tree.joints, tree.parents,
                                               tree.frames, strict=True):
        jms = [_joint_motion(j, q, qd, qdd) for j in joints]
        Rpf, tpf, Rc, tc = frames
        R_GP = Rb[parents]
        # identity rotations and zero offsets (most joint frames) cost nothing
        R_GF = R_GP if Rpf is None else np.matmul(R_GP, Rpf[:, None])
        p_F = ob[parents] if tpf is None else ob[parents] + _mv(R_GP, tpf[:, None])
        R_GM = np.matmul(R_GF, np.stack([jm.R for jm in jms]))
        # the joints' relative motion, turned into ground in one product
        rel = np.matmul(R_GF, np.stack([np.stack((jm.p, jm.w, jm.v, jm.dw, jm.a), axis=-1)
                                        for jm in jms]))
        r_FM, w_rel, v_rel, al_rel, a_rel = (rel[..., k] for k in range(5))
        p_M = p_F + r_FM
        R_GB = R_GM if Rc is None else np.matmul(R_GM, Rc.transpose(0, 2, 1)[:, None])
        o_B = p_M if tc is None else p_M - _mv(R_GB, tc[:, None])
        Rb[bodies] = R_GB
        ob[bodies] = o_B
        pm[bodies] = p_M
        RF[bodies] = R_GF

        r_MB = o_B - p_M
        w_P, al_P = w[parents], al[parents]
        r_PM = p_M - ob[parents]
        w_B = w_P + w_rel
        al_B = al_P + al_rel + _cross(w_P, w_rel)
        a_M = (ac[parents] + _cross(al_P, r_PM)
               + _cross(w_P, _cross(w_P, r_PM) + 2.0 * v_rel) + a_rel)
        w[bodies] = w_B
        al[bodies] = al_B
        ac[bodies] = a_M + _cross(al_B, r_MB) + _cross(w_B, _cross(w_B, r_MB))
        for b, jm in zip(bodies, jms, strict=True):
            motions[b] = jm

    # each body's own wrench needed (inertia and gravity, less external loads), about O
    mass, com, inertia = _inertial_arrays(model)
    sub = np.zeros((nb, F, 6))
    R, wb, alb = Rb[1:], w[1:], al[1:]
    r = _mv(R, com[:, None])
    c = ob[1:] + r
    a_com = ac[1:] + _cross(alb, r) + _cross(wb, _cross(wb, r))
    f = mass[:, None, None] * (a_com - g)
    # I_G [w, alpha] = R I R' [w, alpha], both at once
    Iwa = np.matmul(R, np.matmul(inertia[:, None], np.matmul(R.transpose(0, 1, 3, 2),
                                                             np.stack((wb, alb), axis=-1))))
    Iw, Ial = Iwa[..., 0], Iwa[..., 1]
    sub[1:, :, :3] = Ial + _cross(wb, Iw) + _cross(c, f)
    sub[1:, :, 3:] = f
    if external is not None:
        sub -= external.transpose(1, 0, 2)
        sub[0] = 0.0

    # inward pass: subtree wrenches (the children of a body, deeper by one, added from
    # the last body to the first) and their projection on the joint axes
    n_F = np.zeros((nb, F, 3))
    f_F = np.zeros((nb, F, 3))
    for bodies in reversed(levels):
        fb = sub[bodies, :, 3:]
        n_M = sub[bodies, :, :3] - _cross(pm[bodies], fb)
        f_F[bodies] = _mtv(RF[bodies], fb)
        n_F[bodies] = _mtv(RF[bodies], n_M)
        for b in bodies[::-1]:
            sub[by_child[b].parent] += sub[b]
    tau = np.zeros((F, model.n_coordinates))
    for b in range(nb - 1, 0, -1):
        for cc, (Sw, Sv) in motions[b].columns.items():
            tau[:, cc] += np.sum(Sw * n_F[b], axis=1) + np.sum(Sv * f_F[b], axis=1)
    root = sub[0].copy()
    sub[0] = 0.0
    joint_wrench = np.ascontiguousarray(sub.transpose(1, 0, 2))
    Rb = np.ascontiguousarray(Rb.transpose(1, 0, 2, 3))
    ob = np.ascontiguousarray(ob.transpose(1, 0, 2))
    pm = np.ascontiguousarray(pm.transpose(1, 0, 2))
    return NewtonEulerResult(tau=tau, joint_wrench=joint_wrench, root_wrench=root,
                             body_rotation=Rb, body_origin=ob, joint_origin=pm)


def inverse_dynamics(
    model: BodyModel,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    external: np.ndarray | None = None,
) -> np.ndarray:
    """Generalised forces that produce the motion, as OpenSim's inverse dynamics.

    Parameters
    ----------
    model : BodyModel
    q, qd, qdd : ndarray, shape (F, n) or (n,)
        Coordinates (rad, m), their rates and accelerations.
    external : ndarray, shape (F, n_bodies, 6), optional
        External spatial forces (see :func:`newton_euler`).

    Returns
    -------
    ndarray, shape (F, n) or (n,)
        N m for rotational coordinates, N for translational ones.
    """
    single, _ = _as_frames(model, q, qd, qdd)
    tau = newton_euler(model, q, qd, qdd, external).tau
    return tau[0] if single else tau


def bias_forces(model: BodyModel, q: np.ndarray, qd: np.ndarray,
                gravity: bool = True) -> np.ndarray:
    """``C(q, qd) - G(q)``: the generalised forces needed at zero acceleration.

    Parameters
    ----------
    q, qd : ndarray, shape (F, n) or (n,)

    Returns
    -------
    ndarray, shape (F, n) or (n,)
    """
    single, (q, qd) = _as_frames(model, q, qd)
    tau = newton_euler(model, q, qd, np.zeros_like(q), gravity=gravity).tau
    return tau[0] if single else tau


def mass_matrix(model: BodyModel, q: np.ndarray) -> np.ndarray:
    """The joint-space mass matrix ``M(q)``.

    Column ``j`` is the Newton-Euler result for a unit acceleration of coordinate ``j``
    at rest without gravity; all columns and frames go through one vectorised pass.

    Parameters
    ----------
    q : ndarray, shape (F, n) or (n,)

    Returns
    -------
    ndarray, shape (F, n, n) or (n, n)
        kg m^2, kg m or kg according to the coordinates' units.
    """
    single, (q,) = _as_frames(model, q)
    F, n = q.shape
    qq = np.repeat(q, n, axis=0)
    acc = np.tile(np.eye(n), (F, 1))
    tau = newton_euler(model, qq, np.zeros_like(qq), acc, gravity=False).tau
    M = tau.reshape(F, n, n).transpose(0, 2, 1)
    M = 0.5 * (M + M.transpose(0, 2, 1))
    return M[0] if single else M


def acceleration_response(model: BodyModel, q: np.ndarray,
                          jacobians: np.ndarray | None = None,
                          transforms: np.ndarray | None = None
                          ) -> tuple[np.ndarray, np.ndarray]:
    """How the generalised forces and the root wrench of :func:`newton_euler` change with
    the accelerations at a fixed state: both are linear in ``qdd``, so
    ``tau(q, qd, qdd + d) = tau(q, qd, qdd) + M d`` and likewise for the root wrench.

    Computed from the body Jacobians (``M = sum_b J_b' I_b J_b``, the composite inertia
    of each body about the ground origin), not by a Newton-Euler pass per column; the
    same numbers as the differences of two Newton-Euler passes but for rounding.

    Parameters
    ----------
    q : ndarray, shape (F, n)
        Every coordinate's value (as :func:`newton_euler` takes it).
    jacobians : ndarray, shape (F, n_bodies, 6, n), optional
        ``body_jacobians(model, q, independent=False)`` if known.
    transforms : ndarray, shape (F, n_bodies, 4, 4), optional
        ``body_transforms(model, q)`` if known.

    Returns
    -------
    M : ndarray, shape (F, n, n)
        ``d tau / d qdd`` (kg m^2, kg m or kg), every coordinate a free mobility.
    root : ndarray, shape (F, 6, n)
        ``d root_wrench / d qdd``, ``[moment about the ground origin; force]`` rows.
    """
    from .kinematics import body_transforms_and_jacobians

    q = np.atleast_2d(np.asarray(q, dtype=float))
    if jacobians is None or transforms is None:
        transforms, jacobians = body_transforms_and_jacobians(model, q, independent=False)
    mass, com, inertia = _inertial_arrays(model)
    R = transforms[:, 1:, :3, :3]
    o = transforms[:, 1:, :3, 3]
    Jw = jacobians[:, 1:, :3]  # (F, nb-1, 3, n)
    Jv = jacobians[:, 1:, 3:]
    r = np.einsum("fbij,bj->fbi", R, com)  # origin to centre of mass, in ground
    # d a_com = Jv d + (Jw d) x r;  d f = m d a_com;  d n_O = I_G d alpha + c x d f
    Jc = Jv - _cross_columns(r, Jw)
    Fm = mass[None, :, None, None] * Jc
    IG = np.matmul(np.matmul(R, inertia[None]), R.transpose(0, 1, 3, 2))
    Nm = np.matmul(IG, Jw) + _cross_columns(o + r, Fm)
    root = np.concatenate([Nm.sum(axis=1), Fm.sum(axis=1)], axis=1)
    J0 = Jv + _cross_columns(o, Jw)  # velocity of the body point at the ground origin
    F, nb1, _, n = Jw.shape
    Jall = np.concatenate([Jw, J0], axis=2).transpose(0, 3, 1, 2).reshape(F, n, nb1 * 6)
    Wall = np.concatenate([Nm, Fm], axis=2).reshape(F, nb1 * 6, n)
    return np.matmul(Jall, Wall), root


def _cross_columns(a: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``a x B[..., :, j]`` for every column j: a (..., 3), B (..., 3, n)."""
    out = np.empty(np.broadcast_shapes(a[..., None].shape, B.shape))
    a0, a1, a2 = a[..., 0, None], a[..., 1, None], a[..., 2, None]
    out[..., 0, :] = a1 * B[..., 2, :] - a2 * B[..., 1, :]
    out[..., 1, :] = a2 * B[..., 0, :] - a0 * B[..., 2, :]
    out[..., 2, :] = a0 * B[..., 1, :] - a1 * B[..., 0, :]
    return out


def _inertial_arrays(model: BodyModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Masses (nb-1,), centres of mass (nb-1, 3) and inertias about them (nb-1, 3, 3) of
    the bodies but ground."""
    bodies = model.bodies[1:]
    return (np.array([b.mass for b in bodies], dtype=float),
            np.array([b.com for b in bodies], dtype=float).reshape(-1, 3),
            np.array([b.inertia for b in bodies], dtype=float).reshape(-1, 3, 3))


def project_couplers(model: BodyModel, q: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Fold the generalised forces of coupled coordinates onto their independent ones.

    With ``q_d = f(q_i...)`` the virtual work ``tau_d dq_d`` is
    ``tau_d (df/dq_i) dq_i``, so ``tau_i += tau_d df/dq_i`` and ``tau_d`` becomes 0.
    Couplers are folded from the last to the first so chains of couplers add up.

    Parameters
    ----------
    q : ndarray, shape (F, n)
    tau : ndarray, shape (F, n)

    Returns
    -------
    ndarray, shape (F, n)
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    out = np.atleast_2d(np.array(tau, dtype=float))
    for coupler in reversed(model.couplers):
        x = [q[:, i] for i in coupler.independent]
        t_dep = out[:, coupler.dependent].copy()
        for j, i in enumerate(coupler.independent):
            out[:, i] += t_dep * coupler.function.derivative(*x, wrt=j, order=1)
        out[:, coupler.dependent] = 0.0
    return out


def residual_wrench(model: BodyModel, q: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """The spatial force that the generalised forces of the root joints stand for.

    For the joints that hang bodies from ground (a 6-coordinate pelvis joint in gait
    models), the wrench ``W`` on the child, with ``tau_c = S_c' W`` for each root
    coordinate ``c`` (``S_c`` its spatial axis), is solved for; this turns a pelvis
    residual reported as generalised forces (OpenSim's ``pelvis_*_moment`` /
    ``pelvis_*_force`` in ``id.sto``) back into a force and moment. With fewer than six
    root coordinates the least-norm wrench is returned.

    Parameters
    ----------
    q : ndarray, shape (F, n)
    tau : ndarray, shape (F, n)
        Only the root joints' coordinates are read.

    Returns
    -------
    ndarray, shape (F, 6)
        Sum over the root joints, ``[moment about the ground origin; force]``, in ground.
    """
    _, (q, tau) = _as_frames(model, q, tau)
    F = q.shape[0]
    zero = np.zeros_like(q)
    out = np.zeros((F, 6))
    for joint in model.joints:
        if joint.parent != 0:
            continue
        jm = _joint_motion(joint, q, zero, zero)
        if not jm.columns:
            continue
        Rpf = joint.X_parent[:3, :3]
        coords = sorted(jm.columns)
        S = np.zeros((F, 6, len(coords)))
        for k, c in enumerate(coords):
            Sw, Sv = jm.columns[c]
            S[:, :3, k] = _mv(Rpf, Sw)
            S[:, 3:, k] = _mv(Rpf, Sv)
        p_M = joint.X_parent[:3, 3] + _mv(Rpf, jm.p)
        St = S.transpose(0, 2, 1)  # (F, k, 6): tau = St @ [n_M; f]
        W = np.matmul(np.linalg.pinv(St), tau[:, coords, None])[..., 0]
        W[:, :3] += _cross(p_M, W[:, 3:])
        out += W
    return out
