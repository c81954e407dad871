"""Forward kinematics of a :class:`~.model.BodyModel`, vectorised over frames.

Every function takes ``q`` of shape (F, n_coordinates) -- or (n_coordinates,) for one
frame, in which case the leading F axis is dropped from the result -- in the order of
``model.coordinates``, in rad and m. Loops run over joints, never over frames.

The joint convention (Simbody's FunctionBased mobilizer, which OpenSim's CustomJoint
uses) is described in :mod:`.model`. Jacobians are analytic: a rotation axis ``w``
(unit, in ground) of a joint whose moving frame M has its origin at ``O_M`` moves a
point ``P`` of any body beyond it with velocity ``w x (P - O_M)`` per unit of its angle,
and a translation axis ``d`` with velocity ``d``; each axis's angle or distance is a
function of the coordinates whose derivatives come from :mod:`.functions`. Coupled
coordinates (:class:`~.model.CoordinateCoupler`) and locked coordinates are then
handled by the chain rule: Jacobians are taken with respect to the independent
coordinates, the columns of dependent and locked coordinates being zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ModelError
from .functions import Function
from .kinematics_plan import KinematicsPlan, kinematics_plan
from .model import BodyModel

__all__ = [
    "AxisValues",
    "KinematicsPlan",
    "body_com_positions",
    "body_fixed_xyz_from_rotation",
    "body_jacobians",
    "body_transforms",
    "body_transforms_and_jacobians",
    "center_of_mass",
    "center_of_mass_jacobian",
    "coupling_matrix",
    "full_coordinates",
    "joint_axis_values",
    "kinematics_plan",
    "marker_jacobians",
    "marker_positions",
    "point_jacobians",
    "point_positions",
    "rotation_about_axis",
    "rotation_from_body_fixed_xyz",
    "transform",
]

_EYE3 = np.eye(3)


# --------------------------------------------------------------------------- helpers


def _frames(model: BodyModel, q) -> tuple[np.ndarray, bool]:
    """``q`` as a float array (F, n) and whether the caller gave a single frame."""
    q = np.asarray(q, dtype=float)
    single = q.ndim == 1
    q2 = q[None, :] if single else q
    if q2.ndim != 2 or q2.shape[1] != model.n_coordinates:
        raise ValueError(
            f"q must have shape (F, {model.n_coordinates}) or ({model.n_coordinates},) "
            f"for model {model.name!r}; got {q.shape}"
        )
    return q2, single


def _out(array: np.ndarray, single: bool) -> np.ndarray:
    return array[0] if single else array


def rotation_about_axis(axis, angle) -> np.ndarray:
    """Right-handed rotation matrices about a fixed unit ``axis`` (3,).

    Parameters
    ----------
    axis : array_like, shape (3,)
        Normalised here.
    angle : array_like, shape (F,) or scalar
        rad.

    Returns
    -------
    ndarray, shape (F, 3, 3) (or (3, 3) for a scalar angle)
        ``cos I + sin [a]x + (1 - cos) a a^T`` (Rodrigues).
    """
    a = np.asarray(axis, dtype=float)
    a = a / np.sqrt(a @ a)
    angle = np.asarray(angle, dtype=float)
    s = np.sin(angle)
    c = np.cos(angle)
    r = np.empty(angle.shape + (3, 3))
    for i in range(3):  # the three unit axes are the common case: no general products
        if a[i] == 1.0:
            j, k = (i + 1) % 3, (i + 2) % 3
            r[..., i, i] = 1.0
            r[..., i, j] = r[..., i, k] = r[..., j, i] = r[..., k, i] = 0.0
            r[..., j, j] = r[..., k, k] = c
            r[..., j, k] = -s
            r[..., k, j] = s
            return r
    t = 1.0 - c
    x, y, z = a
    r[..., 0, 0] = c + t * x * x
    r[..., 0, 1] = t * x * y - s * z
    r[..., 0, 2] = t * x * z + s * y
    r[..., 1, 0] = t * x * y + s * z
    r[..., 1, 1] = c + t * y * y
    r[..., 1, 2] = t * y * z - s * x
    r[..., 2, 0] = t * x * z - s * y
    r[..., 2, 1] = t * y * z + s * x
    r[..., 2, 2] = c + t * z * z
    return r


def rotation_from_body_fixed_xyz(angles) -> np.ndarray:
    """``Rx(a) Ry(b) Rz(c)`` for body-fixed X-Y-Z angles (..., 3) in rad -> (..., 3, 3).

    This is Simbody's ``Rotation(BodyRotationSequence, a, XAxis, b, YAxis, c, ZAxis)``,
    the convention of OpenSim's frame ``orientation`` properties.
    """
    angles = np.asarray(angles, dtype=float)
    ca, cb, cc = np.cos(angles[..., 0]), np.cos(angles[..., 1]), np.cos(angles[..., 2])
    sa, sb, sc = np.sin(angles[..., 0]), np.sin(angles[..., 1]), np.sin(angles[..., 2])
    r = np.empty(angles.shape[:-1] + (3, 3))
    r[..., 0, 0] = cb * cc
    r[..., 0, 1] = -cb * sc
    r[..., 0, 2] = sb
    r[..., 1, 0] = ca * sc + sa * sb * cc
    r[..., 1, 1] = ca * cc - sa * sb * sc
    r[..., 1, 2] = -sa * cb
    r[..., 2, 0] = sa * sc - ca * sb * cc
    r[..., 2, 1] = sa * cc + ca * sb * sc
    r[..., 2, 2] = ca * cb
    return r


def body_fixed_xyz_from_rotation(r) -> np.ndarray:
    """Body-fixed X-Y-Z angles (..., 3), rad, of rotation matrices (..., 3, 3).

    The inverse of :func:`rotation_from_body_fixed_xyz` with the middle angle in
    [-pi/2, pi/2], as Simbody's ``convertRotationToBodyFixedXYZ`` (OpenSim's
    BodyKinematics orientation output).
    """
    r = np.asarray(r, dtype=float)
    b = np.arctan2(r[..., 0, 2], np.hypot(r[..., 0, 0], r[..., 0, 1]))
    a = np.arctan2(-r[..., 1, 2], r[..., 2, 2])
    c = np.arctan2(-r[..., 0, 1], r[..., 0, 0])
    return np.stack([a, b, c], axis=-1)


def transform(rotation=None, translation=None) -> np.ndarray:
    """A homogeneous transform (4, 4) from a rotation (3, 3) and a translation (3,)."""
    x = np.eye(4)
    if rotation is not None:
        x[:3, :3] = rotation
    if translation is not None:
        x[:3, 3] = translation
    return x


# --------------------------------------------------------------------------- coordinates


def _full_plan(plan: KinematicsPlan, q2: np.ndarray) -> np.ndarray:
    qf = np.array(q2, dtype=float, copy=True)
    if plan.locked.size:
        qf[:, plan.locked] = plan.locked_values
    for coupler in plan.couplers:
        args = [qf[:, i] for i in coupler.independent]
        qf[:, coupler.dependent] = coupler.function(*args)
    return qf


def _full(model: BodyModel, q2: np.ndarray) -> np.ndarray:
    return _full_plan(kinematics_plan(model), q2)


def full_coordinates(model: BodyModel, q) -> np.ndarray:
    """The coordinates the kinematics use: locked ones at their default, coupled
    (dependent) ones recomputed from their independent coordinates.

    Parameters
    ----------
    model : BodyModel
    q : ndarray, shape (F, n_coordinates) or (n_coordinates,)
        rad / m; values given for locked or dependent coordinates are ignored.

    Returns
    -------
    ndarray, same shape as ``q``
        A new array.
    """
    q2, single = _frames(model, q)
    return _out(_full(model, q2), single)


def _coupling(plan: KinematicsPlan, qf: np.ndarray) -> np.ndarray:
    """d q_full / d q, shape (F, n, n), evaluated at the full coordinates ``qf``."""
    f, n = qf.shape
    c = np.broadcast_to(np.eye(n), (f, n, n)).copy()
    if plan.locked.size:
        c[:, plan.locked, :] = 0.0
    for coupler in plan.couplers:
        args = [qf[:, i] for i in coupler.independent]
        row = np.zeros((f, n))
        for k, i in enumerate(coupler.independent):
            row += coupler.function.derivative(*args, wrt=k)[:, None] * c[:, i, :]
        c[:, coupler.dependent, :] = row
    return c


def coupling_matrix(model: BodyModel, q) -> np.ndarray:
    """The chain-rule matrix ``d full_coordinates(q) / d q``.

    Returns
    -------
    ndarray, shape (F, n_coordinates, n_coordinates) (or (n, n) for one frame)
        Identity rows for free coordinates, zero rows for locked ones, the coupler
        function's derivatives in the rows of dependent coordinates.
    """
    q2, single = _frames(model, q)
    plan = kinematics_plan(model)
    return _out(_coupling(plan, _full_plan(plan, q2)), single)


def _apply_coupling(plan: KinematicsPlan, jac: np.ndarray, qf: np.ndarray) -> np.ndarray:
    """Columns w.r.t. full coordinates (..., n) -> w.r.t. independent ones, in place.

    ``jac`` has the frame axis first and the coordinate axis last.
    """
    if not plan.constrained:
        return jac
    extra = (slice(None),) + (None,) * (jac.ndim - 2)
    for coupler in reversed(plan.couplers):
        args = [qf[:, i] for i in coupler.independent]
        column = jac[..., coupler.dependent].copy()
        for k, i in enumerate(coupler.independent):
            jac[..., i] += column * coupler.function.derivative(*args, wrt=k)[extra]
        jac[..., coupler.dependent] = 0.0
    if plan.locked.size:
        jac[..., plan.locked] = 0.0
    return jac


# --------------------------------------------------------------------------- joints


@dataclass(frozen=True)
class AxisValues:
    """The TransformAxis outputs of one joint over frames.

    Attributes
    ----------
    joint : int
        Index into ``model.joints``.
    kinds : tuple of str
        ``"rotation"`` or ``"translation"`` for each axis, in the joint's order.
    values : ndarray, shape (F, n_axes)
        Angles (rad) or distances (m) produced by each axis's function.
    derivatives : ndarray, shape (F, n_axes, n_coordinates)
        Their derivatives with respect to the full coordinates (before the chain rule
        through couplers; see :func:`coupling_matrix`), rad/rad, m/m or m/rad.
    """

    joint: int
    kinds: tuple
    values: np.ndarray
    derivatives: np.ndarray


def _frames_vector(v, f: int) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v if v.shape == (f,) else np.broadcast_to(v, (f,))


def _axis_values(plan: KinematicsPlan, qf: np.ndarray, partials: bool):
    """Every axis's value (F, n_axes) and, if ``partials``, the derivatives of the
    spline axes (F, n_splines) and of the other non-linear ones,
    ``{general index: [d / d argument w (F,), ...]}``."""
    f = qf.shape[0]
    values = np.empty((f, plan.n_axes))
    if plan.affine_axes.size:
        x = qf[:, plan.affine_coordinates]
        if not plan.affine_identity:
            x = plan.affine_outer * (plan.affine_slope * x + plan.affine_intercept)
        values[:, plan.affine_axes] = x
    if plan.constant_axes.size:
        values[:, plan.constant_axes] = plan.constant_values
    spline_d = None
    if plan.spline_stack is not None:
        out = plan.spline_stack.evaluate(qf[:, plan.spline_coordinates],
                                         derivatives=1 if partials else 0)
        values[:, plan.spline_axes] = out[0]
        if partials:
            spline_d = out[1]
    derivs = {}
    for g, (k, coords, function) in enumerate(plan.general):
        args = [qf[:, c] for c in coords]
        if len(args) == 1 and isinstance(function, Function):
            out = function.evaluate(args[0], derivatives=1 if partials else 0)
            values[:, k] = out[0]
            if partials:
                derivs[g] = [_frames_vector(out[1], f)]
            continue
        values[:, k] = _frames_vector(function(*args), f)
        if partials:
            derivs[g] = [_frames_vector(function.derivative(*args, wrt=w), f)
                         for w in range(len(args))]
    return values, spline_d, derivs


def _rotations(plan: KinematicsPlan, angles: np.ndarray) -> np.ndarray:
    """The rotation matrices (F, n_rotations, 3, 3) of every rotation axis at
    ``angles`` (F, n_rotations), rad: the exact zeros, ones, cosines and sines of a
    rotation about a coordinate axis written directly, Rodrigues' ``cos (I - a a^T) +
    sin [a]x + a a^T`` for the others."""
    f, nr = angles.shape
    c = np.cos(angles)
    s = np.sin(angles)
    r = np.zeros((f, nr * 9))
    if plan.rotation_ones.size:
        r[:, plan.rotation_ones] = 1.0
        r[:, plan.rotation_cos_at] = c[:, plan.rotation_cos_of]
        r[:, plan.rotation_sin_at] = s[:, plan.rotation_sin_of] * plan.rotation_sin_sign
    r = r.reshape(f, nr, 3, 3)
    g = plan.rotation_general
    if g.size:  # element-wise, so that every frame's result is independent of the others
        p9, s9, q9 = plan.rodrigues  # (m, 9, 1): frames last, the long axis innermost
        r9 = p9 * c[:, g].T[:, None, :]
        r9 += s9 * s[:, g].T[:, None, :]
        r9 += q9
        r[:, g] = r9.transpose(2, 0, 1).reshape(f, g.size, 3, 3)
    return r


def _matvec(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``m @ v`` for stacks of 3 x 3 matrices (..., 3, 3) and vectors (..., 3)."""
    return np.einsum("...ik,...k->...i", m, v)


@dataclass
class _JointMotions:
    """Every joint's child body in its parent body (tree order) over frames, with what
    the Jacobians need."""

    local: np.ndarray  # (F, J, 4, 4): X_parent X_FM X_child^-1
    extra: np.ndarray | None  # (F, J, 4, extra_width): axes and (O_M, 1), parent body
    spline_d: np.ndarray | None  # (F, n_splines) spline axes' derivatives
    derivs: dict  # other non-linear axes' derivatives


def _joint_motions(plan: KinematicsPlan, qf: np.ndarray, partials: bool) -> _JointMotions:
    """``X_loc = X_parent X_FM X_child^-1`` of every joint (the child body in the parent
    body) and, with ``partials``, the joint's rotation axes (as turned by its earlier
    rotations), translation axes and ``O_M`` in the parent body
    (:meth:`KinematicsPlan._local_layout`)."""
    f = qf.shape[0]
    nr = plan.n_rotations
    values, spline_d, derivs = _axis_values(plan, qf, partials)
    local = np.broadcast_to(plan.local_template, (f,) + plan.local_template.shape).copy()
    r_loc = local[..., :3, :3]  # views into ``local``
    p_fm = local[..., :3, 3]
    extra = axes = None
    if partials:
        extra = np.broadcast_to(plan.extra_template,
                                (f,) + plan.extra_template.shape).copy()
        axes = extra[..., :3, :len(plan.rotation_slots)]
    # rotations: the running product of each joint's axis rotations
    if nr:
        rot = _rotations(plan, values[:, :nr])
        slots = plan.rotation_slots
        if partials:
            axes[..., 0][:, slots[0].joints] = plan.axis_unit[slots[0].axes]
        cum = rot[:, slots[0].axes]
        for s, slot in enumerate(slots[1:], start=1):
            before = cum[:, slot.rows]
            if partials:
                axes[..., s][:, slot.joints] = _matvec(before, plan.axis_unit[slot.axes])
            cum[:, slot.rows] = before @ rot[:, slot.axes]
        if plan.all_joints_rotate:
            r_loc[...] = cum
        else:
            r_loc[...] = _EYE3
            r_loc[:, plan.rotating_joints] = cum
    else:
        r_loc[...] = _EYE3
    # translations, along axes fixed in F
    if plan.n_translations:
        steps = values[:, nr:, None] * plan.axis_unit[nr:]
        for slot in plan.translation_slots:
            p_fm[:, slot.joints] += steps[:, slot.axes]
    # the joint frames: X_parent X_FM X_child^-1
    if plan.parent_rotated.size:
        sel = plan.parent_rotated
        r_loc[:, sel] = plan.R_parent[sel] @ r_loc[:, sel]
        p_fm[:, sel] = _matvec(plan.R_parent[sel], p_fm[:, sel])
        if partials and axes.shape[-1]:
            axes[:, sel] = plan.R_parent[sel] @ axes[:, sel]
    p_fm += plan.p_parent
    if partials:
        extra[..., :3, -1] = p_fm  # O_M
    if plan.child_rotated.size:
        sel = plan.child_rotated
        r_loc[:, sel] = r_loc[:, sel] @ plan.R_child_T[sel]
    if plan.child_offsets:
        p_fm -= _matvec(r_loc, plan.p_child)
    return _JointMotions(local, extra, spline_d, derivs)


def joint_axis_values(model: BodyModel, q) -> list[AxisValues]:
    """What every TransformAxis of every joint produces at ``q``, with derivatives.

    Parameters
    ----------
    q : ndarray, shape (F, n_coordinates) or (n_coordinates,)
        rad / m; completed by :func:`full_coordinates` first.

    Returns
    -------
    list of AxisValues, one per joint (in ``model.joints`` order); for one frame the
    arrays lose their leading F axis.
    """
    q2, single = _frames(model, q)
    plan = kinematics_plan(model)
    qf = _full_plan(plan, q2)
    f, n = qf.shape
    values, spline_d, derivs = _axis_values(plan, qf, True)
    gains = {}  # axis -> [(coordinate, d value / d q (F,)), ...]
    for p in range(plan.n_partials):
        k = int(plan.partial_axis[p])
        if not np.isnan(plan.partial_gain[p]):
            c = plan.axis_coordinates[k][0]
            gains.setdefault(k, []).append((c, np.full(f, plan.partial_gain[p])))
    for p, i in zip(plan.partial_spline, plan.partial_spline_column, strict=True):
        k = int(plan.partial_axis[p])
        gains.setdefault(k, []).append((plan.axis_coordinates[k][0], spline_d[:, i]))
    for p, g, w in plan.partial_general:
        k = int(plan.partial_axis[p])
        gains.setdefault(k, []).append((plan.axis_coordinates[k][w], derivs[g][w]))
    result: list = [None] * len(model.joints)
    for jp, joint in enumerate(plan.joints):
        numbers = plan.joint_axis_numbers[jp]
        deriv = np.zeros((f, numbers.size, n))
        for local, k in enumerate(numbers):
            for c, g in gains.get(int(k), []):
                deriv[:, local, c] += g
        j = int(plan.joint_positions[jp])
        kinds = tuple(a.kind for a in joint.axes)
        result[j] = AxisValues(j, kinds, _out(values[:, numbers], single), _out(deriv, single))
    return result


# --------------------------------------------------------------------------- bodies


@dataclass
class _Pose:
    """Ground poses of all bodies and, for the Jacobians, the twist of each coordinate."""

    transforms: np.ndarray  # (F, nb, 4, 4)  X_G_body
    twists: np.ndarray | None  # (F, 6, n_columns): (w, v) per unit coordinate rate

    @property
    def rotation(self) -> np.ndarray:  # (F, nb, 3, 3)
        return self.transforms[..., :3, :3]

    @property
    def origin(self) -> np.ndarray:  # (F, nb, 3)
        return self.transforms[..., :3, 3]


def _pose(plan: KinematicsPlan, qf: np.ndarray, partials: bool = True) -> _Pose:
    f = qf.shape[0]
    motions = _joint_motions(plan, qf, partials)
    local = motions.local
    x = np.empty((f, plan.n_bodies, 4, 4))
    x[:, 0] = np.eye(4)
    for level in plan.levels:
        if level.from_ground:
            x[:, level.children] = local[:, level.joints]
        else:
            x[:, level.children] = x[:, level.parents] @ local[:, level.joints]
    x[..., 3, :3] = 0.0  # exactly, whatever the numbers above
    x[..., 3, 3] = 1.0
    twists = _twists(plan, motions, x) if partials else None
    return _Pose(x, twists)


def _twists(plan: KinematicsPlan, motions: _JointMotions, x: np.ndarray) -> np.ndarray:
    """Per coordinate (and extra) column, the spatial twist in ground ``(w, v)`` with
    which a unit rate of the coordinate moves the bodies beyond its joint: rotation
    axes ``w`` through the joint's ``O_M`` and translation axes ``d`` give
    ``v = sum d + O_M x sum w``, so that a point ``P`` beyond moves with ``v + w x P``.
    Returns (F, 6, n_columns)."""
    f = x.shape[0]
    nj, c = plan.n_joints, plan.n_columns
    ground = np.zeros((f, nj + 1) + plan.extra_template.shape[1:])  # last block: zeros
    np.matmul(x[:, plan.parent], motions.extra, out=ground[:, :nj])
    flat = ground.reshape(f, -1)
    gains = None
    if not plan.gains_unit:
        gains = np.empty((f, plan.n_partials + 1))
        gains[:, :-1] = plan.partial_gain
        gains[:, -1] = 1.0
        if plan.partial_spline.size:
            gains[:, plan.partial_spline] = motions.spline_d[:, plan.partial_spline_column]
        for p, g, w in plan.partial_general:
            gains[:, p] = motions.derivs[g][w]
    twists = np.empty((f, 6, c))
    w = twists[:, :3]
    v = twists[:, 3:]
    for rounds, out in ((plan.rotation_gather, w), (plan.translation_gather, v)):
        if not rounds:
            out[...] = 0.0
        for r, (at, gain) in enumerate(rounds):
            part = flat[:, at].reshape(f, 3, c)
            if gains is not None:
                part *= gains[:, None, gain]
            if r == 0:
                out[...] = part
            else:
                out += part
    o = flat[:, plan.point_gather].reshape(f, 3, c)  # O_M of each column's joint
    v[:, 0] += o[:, 1] * w[:, 2] - o[:, 2] * w[:, 1]
    v[:, 1] += o[:, 2] * w[:, 0] - o[:, 0] * w[:, 2]
    v[:, 2] += o[:, 0] * w[:, 1] - o[:, 1] * w[:, 0]
    return twists


def _pose_of(model: BodyModel, q, partials: bool):
    q2, single = _frames(model, q)
    plan = kinematics_plan(model)
    qf = _full_plan(plan, q2)
    return plan, qf, _pose(plan, qf, partials), single


def body_transforms(model: BodyModel, q) -> np.ndarray:
    """Pose of every body frame in ground.

    Parameters
    ----------
    q : ndarray, shape (F, n_coordinates) or (n_coordinates,)
        rad / m.

    Returns
    -------
    ndarray, shape (F, n_bodies, 4, 4)
        Homogeneous transforms ground <- body (``p_ground = X @ [p_body, 1]``), m.
    """
    _, _, pose, single = _pose_of(model, q, False)
    return _out(pose.transforms, single)


def _station_jacobians(plan: KinematicsPlan, pose: _Pose, bodies: np.ndarray,
                       positions: np.ndarray, angular: bool) -> np.ndarray:
    """Jacobians w.r.t. the full coordinates of points fixed in ``bodies`` (K,) that are
    at ``positions`` (F, K, 3) in ground: (F, K, 6, n) with the angular velocity of the
    body first if ``angular``, else (F, K, 3, n).

    Each column is the coordinate's twist ``(w, v)`` seen at the point,
    ``(w, v + w x P)``, where the coordinate's joint lies between the point's body and
    ground, else zero: one batched (rows x 6) @ (6 x n) product per frame, masked."""
    f, k = positions.shape[:2]
    n = plan.n_coordinates
    rows = 6 if angular else 3
    lin = 3 if angular else 0
    if angular and k == plan.n_bodies and np.array_equal(bodies, np.arange(k)):
        template = plan.body_template
    else:
        template = np.zeros((k, rows, 6))
        template[:, lin:, 3:] = _EYE3
        if angular:
            template[:, :3, :3] = _EYE3
    a = np.broadcast_to(template, (f,) + template.shape).copy()
    px, py, pz = positions[..., 0], positions[..., 1], positions[..., 2]
    # v + w x P = v - [P]x w
    a[..., lin, 1] = pz
    a[..., lin, 2] = -py
    a[..., lin + 1, 0] = -pz
    a[..., lin + 1, 2] = px
    a[..., lin + 2, 0] = py
    a[..., lin + 2, 1] = -px
    a = a.reshape(f, k * rows, 6)
    twists = pose.twists
    jac = (a @ twists[:, :, :n]).reshape(f, k, rows, n)
    # exact zeros where the coordinate's joint is not between the body and ground
    if k == plan.n_bodies and np.array_equal(bodies, np.arange(k)):
        for b, runs in enumerate(plan.body_zero_ranges):
            for lo, hi in runs:
                jac[:, b, :, lo:hi] = 0.0
    else:
        for b in np.unique(bodies):
            points = np.flatnonzero(bodies == b)
            if points.size == points[-1] - points[0] + 1:
                points = slice(points[0], points[-1] + 1)
            for lo, hi in plan.body_zero_ranges[b]:
                jac[:, points, :, lo:hi] = 0.0
    for e, c in enumerate(plan.extra_coordinates):
        col = n + e
        extra = (a @ twists[:, :, col:col + 1]).reshape(f, k, rows)
        jac[..., c] += extra * plan.column_mask[bodies, col][:, None]
    return jac


def _body_jacobians(plan, pose, qf, independent, bodies=None):
    if bodies is None:
        jac = _station_jacobians(plan, pose, np.arange(plan.n_bodies), pose.origin, True)
    else:
        jac = _station_jacobians(plan, pose, bodies, pose.origin[:, bodies], True)
    if independent:
        _apply_coupling(plan, jac, qf)
    return jac


def _body_list(plan: KinematicsPlan, bodies) -> np.ndarray | None:
    if bodies is None:
        return None
    bodies = np.asarray(bodies, dtype=int).reshape(-1)
    if bodies.size and (bodies.min() < 0 or bodies.max() >= plan.n_bodies):
        raise ValueError(f"body indices must lie in [0, {plan.n_bodies})")
    return bodies


def body_jacobians(model: BodyModel, q, *, independent: bool = True,
                   bodies=None) -> np.ndarray:
    """Spatial Jacobians of every body frame, in ground.

    Parameters
    ----------
    q : ndarray, shape (F, n_coordinates) or (n_coordinates,)
        rad / m.
    independent : bool, default True
        With respect to the independent coordinates (chain rule through couplers;
        columns of dependent and locked coordinates zero). With ``False``, with respect
        to every coordinate as if it were free (for generalised forces on all
        coordinates).
    bodies : array_like of int, shape (K,), optional
        Only these bodies (the same numbers as their rows of the full result, at a
        fraction of the cost).

    Returns
    -------
    ndarray, shape (F, n_bodies, 6, n_coordinates)
        Rows 0-2: angular velocity of the body in ground per unit coordinate rate
        (rad/s per rad/s or per m/s); rows 3-5: linear velocity of the body's origin in
        ground (m/s per rad/s or per m/s). With ``bodies``, (F, K, 6, n).
    """
    plan, qf, pose, single = _pose_of(model, q, True)
    return _out(_body_jacobians(plan, pose, qf, independent, _body_list(plan, bodies)),
                single)


def body_transforms_and_jacobians(model: BodyModel, q, *, independent: bool = True,
                                  bodies=None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`body_transforms` and :func:`body_jacobians` from one pose computation.

    Parameters
    ----------
    q : ndarray, shape (F, n_coordinates) or (n_coordinates,)
        rad / m.
    independent : bool, default True
        See :func:`body_jacobians`.
    bodies : array_like of int, shape (K,), optional
        Jacobians of these bodies only (the transforms are every body's).

    Returns
    -------
    transforms : ndarray, shape (F, n_bodies, 4, 4)
        As :func:`body_transforms`, m.
    jacobians : ndarray, shape (F, n_bodies, 6, n_coordinates)
        As :func:`body_jacobians` ((F, K, 6, n) with ``bodies``).
    """
    plan, qf, pose, single = _pose_of(model, q, True)
    jac = _body_jacobians(plan, pose, qf, independent, _body_list(plan, bodies))
    return _out(pose.transforms, single), _out(jac, single)


def _points(bodies, offsets) -> tuple[np.ndarray, np.ndarray]:
    bodies = np.asarray(bodies, dtype=int).reshape(-1)
    offsets = np.asarray(offsets, dtype=float).reshape(-1, 3)
    if bodies.shape[0] != offsets.shape[0]:
        raise ValueError(f"{bodies.shape[0]} bodies for {offsets.shape[0]} offsets")
    return bodies, offsets


def _point_positions(pose: _Pose, bodies, offsets) -> np.ndarray:
    """``X_body @ [offset, 1]`` per point: (F, K, 3). Whole contiguous 4 x 4 blocks
    are gathered and multiplied (three times faster than their 3 x 3 views)."""
    homogeneous = np.empty((offsets.shape[0], 4))
    homogeneous[:, :3] = offsets
    homogeneous[:, 3] = 1.0
    p = np.einsum("fkij,kj->fki", pose.transforms[:, bodies], homogeneous)
    return np.ascontiguousarray(p[..., :3])


def point_positions(model: BodyModel, q, bodies, offsets) -> np.ndarray:
    """Ground positions of points fixed in bodies.

    Parameters
    ----------
    q : ndarray, shape (F, n_coordinates) or (n_coordinates,)
    bodies : array_like of int, shape (K,)
        Body index of each point.
    offsets : array_like, shape (K, 3)
        Each point in its body's frame, m.

    Returns
    -------
    ndarray, shape (F, K, 3)
        m, in ground.
    """
    bodies, offsets = _points(bodies, offsets)
    _, _, pose, single = _pose_of(model, q, False)
    return _out(_point_positions(pose, bodies, offsets), single)


def _point_jacobians(model, q2, bodies, offsets, independent=True):
    plan = kinematics_plan(model)
    qf = _full_plan(plan, q2)
    pose = _pose(plan, qf)
    jp = _station_jacobians(plan, pose, bodies, _point_positions(pose, bodies, offsets),
                            False)
    if independent:
        _apply_coupling(plan, jp, qf)
    return jp


def point_jacobians(model: BodyModel, q, bodies, offsets, *,
                    independent: bool = True) -> np.ndarray:
    """Jacobians of the ground positions of points fixed in bodies.

    Parameters
    ----------
    q : ndarray, shape (F, n_coordinates) or (n_coordinates,)
    bodies : array_like of int, shape (K,)
    offsets : array_like, shape (K, 3)
        m, in each body's frame.
    independent : bool, default True
        See :func:`body_jacobians`.

    Returns
    -------
    ndarray, shape (F, K, 3, n_coordinates)
        m/rad or m/m: ``d p_k / d q_c``.
    """
    q2, single = _frames(model, q)
    bodies, offsets = _points(bodies, offsets)
    return _out(_point_jacobians(model, q2, bodies, offsets, independent), single)


def _marker_points(model: BodyModel):
    bodies = np.array([m.body for m in model.markers], dtype=int)
    offsets = np.array([m.offset for m in model.markers], dtype=float).reshape(-1, 3)
    return bodies, offsets


def marker_positions(model: BodyModel, q) -> np.ndarray:
    """Ground positions of the model's markers, shape (F, n_markers, 3), m."""
    return point_positions(model, q, *_marker_points(model))


def marker_jacobians(model: BodyModel, q) -> np.ndarray:
    """Jacobians of the marker positions, shape (F, n_markers, 3, n_coordinates)."""
    return point_jacobians(model, q, *_marker_points(model))


def _com_points(model: BodyModel):
    bodies = np.arange(len(model.bodies))
    offsets = np.array([b.com for b in model.bodies], dtype=float).reshape(-1, 3)
    masses = np.array([b.mass for b in model.bodies], dtype=float)
    return bodies, offsets, masses


def body_com_positions(model: BodyModel, q) -> np.ndarray:
    """Ground position of every body's centre of mass, shape (F, n_bodies, 3), m
    (what OpenSim's BodyKinematics reports as a body's position)."""
    bodies, offsets, _ = _com_points(model)
    return point_positions(model, q, bodies, offsets)


def center_of_mass(model: BodyModel, q) -> np.ndarray:
    """Whole-body centre of mass in ground, shape (F, 3), m: ``sum m_b c_b / sum m_b``."""
    bodies, offsets, masses = _com_points(model)
    if masses.sum() <= 0.0:
        raise ModelError(f"model {model.name!r} has no mass; no centre of mass")
    c = point_positions(model, q, bodies, offsets)
    return np.tensordot(c, masses, axes=([-2], [0])) / masses.sum()


def center_of_mass_jacobian(model: BodyModel, q, *, independent: bool = True) -> np.ndarray:
    """Jacobian of :func:`center_of_mass`, shape (F, 3, n_coordinates), m/rad or m/m."""
    q2, single = _frames(model, q)
    bodies, offsets, masses = _com_points(model)
    if masses.sum() <= 0.0:
        raise ModelError(f"model {model.name!r} has no mass; no centre of mass")
    jp = _point_jacobians(model, q2, bodies, offsets, independent)
    return _out(np.einsum("fkin,k->fin", jp, masses) / masses.sum(), single)
