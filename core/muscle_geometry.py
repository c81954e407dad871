"""Musculotendon path geometry: lengths, lengthening speeds and moment arms, all frames.

This follows OpenSim 4.6's ``GeometryPath`` (opensim-core ``OpenSim/Simulation/Model``):

- the path is the model's path points that are active in the frame: fixed points
  always, ConditionalPathPoints while their coordinate lies in their range (within
  1e-5, ``ConditionalPathPoint::isActive``), MovingPathPoints always, at the location
  their functions give for the coordinate clamped to its range
  (``MovingPathPoint::getLocation``);
- wrap objects then insert pairs of tangent points (``GeometryPath::applyWrapObjects``:
  for each PathWrap in order, over the segments within its ``range``, the first
  mandatory wrap or else the wrap that lengthens the path least; with two or more
  wraps, up to 8 passes until the length changes by less than 0.5 mm, swapping the
  first two wraps once where OpenSim does); the algorithms are in :mod:`.wrapping`;
- the length is the sum of the straight segments and the wrapped arcs
  (``calcLengthAfterPathComputation``);
- the moment arm about a coordinate is OpenSim's ``MomentArmSolver``: the generalised
  force that a unit tension produces (``GeometryPath::produceForces``: a unit force
  along each segment joining points on different bodies, at both ends, plus the work
  of MovingPathPoints through ``getdPointdQ``), mapped through the coupling of the
  coordinates (coordinate couplers by the chain rule; the coordinate of interest
  unlocked). For a path that is smooth in q this equals ``-dL/dq``;
- the lengthening speed is ``GeometryPath::computeLengtheningSpeed``: the relative
  velocity of consecutive points along each segment, summed, which is ``dL/dq . qdot``;
- with two or more wraps on a path, OpenSim's cached ground locations of tangent
  points (see :class:`_Node`) are reproduced: lengths and directions use where each
  tangent point was first placed, forces act where it ends up.

Everything is vectorised over frames; muscles without wrap objects are also
vectorised across muscles. Frames are grouped by the discrete shape of their path
(which conditional points are active, where wraps attach), so a path that changes
discontinuously between two frames is simply two groups. Units are SI; angles rad.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from . import wrapping
from .functions import SimmSpline, SimmSplineStack
from .kinematics import (
    body_transforms_and_jacobians,
    coupling_matrix,
    full_coordinates,
)
from .model import BodyModel, Muscle

__all__ = [
    "CONDITIONAL_TOLERANCE",
    "MuscleGeometry",
    "PathTable",
    "crossed_coordinates",
    "muscle_geometry",
    "muscle_path_points",
    "path_table",
]

CONDITIONAL_TOLERANCE = 1e-5
"""ConditionalPathPoint::isActive accepts the coordinate within this of its range."""
CONVERGENCE = 0.0005
"""GeometryPath::applyWrapObjects stops iterating when the length changes less, m."""
CHUNK = 512
"""Frames evaluated together (bounds the working memory to some 100 MB for 100 muscles)."""


@dataclass(frozen=True)
class MuscleGeometry:
    """Path geometry of a set of muscles over F frames.

    Attributes
    ----------
    muscles : tuple of int
        Indices into ``model.muscles`` of the M columns.
    length : ndarray, shape (F, M)
        Musculotendon length, m.
    moment_arm : ndarray, shape (F, M, n_coordinates)
        Moment arm about each coordinate (OpenSim's sign: positive where tension
        drives the coordinate positive), m for rotational coordinates and
        dimensionless for translational ones.
    lengthening_speed : ndarray, shape (F, M) or None
        dL/dt, m/s, where speeds were given.
    """

    muscles: tuple[int, ...]
    length: np.ndarray
    moment_arm: np.ndarray
    lengthening_speed: np.ndarray | None = None


@dataclass(frozen=True)
class PathTable:
    """The constant part of the computation for a model: every path point of the chosen
    muscles in one table, and the candidate straight segments between them.

    Build it with :func:`path_table` and pass it to :func:`muscle_geometry` to save the
    set-up when the same model is evaluated many times.
    """

    muscles: tuple[int, ...]
    point_body: np.ndarray  # (K,)
    point_location: np.ndarray  # (K, 3) location at the default pose
    point_muscle: np.ndarray  # (K,) column of the muscle
    muscle_points: tuple[np.ndarray, ...]  # per column, its point indices in order
    conditional: tuple[tuple[int, int, float, float], ...]  # (point, coordinate, lo, hi)
    moving: tuple[tuple[int, int, object, int], ...]  # (point, axis, function, coordinate)
    seg_a: np.ndarray  # (S,) candidate segments of muscles without wraps
    seg_b: np.ndarray
    seg_muscle: np.ndarray
    seg_between: tuple[np.ndarray, ...]  # conditional points that must be inactive
    wrapped: tuple[int, ...]  # columns of muscles with active wrap objects
    # the moving points' functions in one pass where all are SIMM splines of a coordinate
    # (:class:`~.functions.SimmSplineStack`, the same numbers as one by one), else None
    moving_stack: SimmSplineStack | None = None
    # per body of the points: the body, its fixed points and its moving points (int arrays)
    point_groups: tuple = ()


def path_table(model: BodyModel, muscles=None) -> PathTable:
    """Index the path points of ``muscles`` (default: all) of ``model``.

    Parameters
    ----------
    model : BodyModel
    muscles : sequence of int or str, optional
        Muscle indices or names.

    Returns
    -------
    PathTable
    """
    chosen = _muscle_indices(model, muscles)
    body, loc, owner, per_muscle, cond, moving = [], [], [], [], [], []
    seg_a, seg_b, seg_m, seg_between, wrapped = [], [], [], [], []
    for col, mi in enumerate(chosen):
        muscle = model.muscles[mi]
        start = len(body)
        for j, point in enumerate(muscle.path.points):
            k = start + j
            body.append(point.body)
            loc.append(np.asarray(point.location, dtype=float))
            owner.append(col)
            if point.kind == "conditional":
                lo, hi = point.active_range
                cond.append((k, point.coordinate, float(lo), float(hi)))
            elif point.kind == "moving":
                coords = point.moving_coordinates or (point.coordinate,) * 3
                for axis, function in enumerate(point.moving_functions or ()):
                    if function is not None:
                        moving.append((k, axis, function, coords[axis]))
        indices = np.arange(start, len(body))
        per_muscle.append(indices)
        if any(model.wrap_objects[w.wrap_object].active for w in muscle.path.wraps):
            wrapped.append(col)
            continue
        is_cond = [p.kind == "conditional" for p in muscle.path.points]
        n = len(muscle.path.points)
        for i in range(n):
            for j in range(i + 1, n):
                seg_a.append(start + i)
                seg_b.append(start + j)
                seg_m.append(col)
                seg_between.append(np.arange(start + i + 1, start + j))
                if not is_cond[j]:
                    break
    return PathTable(
        muscles=tuple(chosen),
        point_body=np.array(body, dtype=int),
        point_location=np.array(loc, dtype=float).reshape(-1, 3),
        point_muscle=np.array(owner, dtype=int),
        muscle_points=tuple(per_muscle),
        conditional=tuple(cond),
        moving=tuple(moving),
        seg_a=np.array(seg_a, dtype=int),
        seg_b=np.array(seg_b, dtype=int),
        seg_muscle=np.array(seg_m, dtype=int),
        seg_between=tuple(seg_between),
        wrapped=tuple(wrapped),
        moving_stack=(SimmSplineStack([f for _, _, f, _ in moving])
                      if moving and all(type(f) is SimmSpline and c is not None
                                        for _, _, f, c in moving) else None),
        point_groups=_point_groups(np.array(body, dtype=int), {m[0] for m in moving}),
    )


def _point_groups(point_body: np.ndarray, moving: set) -> tuple:
    """For each body of the points: (body, its fixed points, its moving points)."""
    groups = []
    for b in np.unique(point_body):
        k = np.flatnonzero(point_body == b)
        is_moving = np.isin(k, list(moving))
        groups.append((int(b), k[~is_moving], k[is_moving]))
    return tuple(groups)


def _muscle_indices(model: BodyModel, muscles) -> list[int]:
    if muscles is None:
        return list(range(len(model.muscles)))
    names = model.muscle_names
    out = []
    for m in muscles:
        if isinstance(m, str):
            if m not in names:
                raise KeyError(f"model {model.name!r} has no muscle {m!r}")
            out.append(names.index(m))
        else:
            out.append(int(m))
    return out


def crossed_coordinates(model: BodyModel, muscle: Muscle | int | str) -> tuple[int, ...]:
    """The coordinates a muscle spans: those of the joints on the tree path between
    the bodies of its first and last path points, without locked or coupled
    (dependent) ones (``GeometryPath::findIndependentCoordinates``).

    Returns
    -------
    tuple of int
        Indices into ``model.coordinates``, in model order.
    """
    if not isinstance(muscle, Muscle):
        muscle = model.muscles[_muscle_indices(model, [muscle])[0]]
    first, last = muscle.path.points[0].body, muscle.path.points[-1].body
    joints = set()
    for chain in (_chain(model, first), _chain(model, last)):
        joints ^= set(chain)  # joints on the path between the two bodies
    dependent = {c.dependent for c in model.couplers}
    return tuple(i for i, c in enumerate(model.coordinates)
                 if c.joint in joints and not c.locked and i not in dependent)


def _chain(model: BodyModel, body: int) -> list[int]:
    """Joint indices from ``body`` down to ground."""
    by_child = {j.child: k for k, j in enumerate(model.joints)}
    out = []
    while body in by_child:
        k = by_child[body]
        out.append(k)
        body = model.joints[k].parent
    return out


# ------------------------------------------------------------------------ evaluation


@dataclass
class _Frames:
    """Per-call arrays shared by all muscles."""

    qf: np.ndarray  # (F, n) full coordinates
    transforms: np.ndarray  # (F, nb, 4, 4)
    ground: np.ndarray  # (F, K, 3) path points in ground
    active: np.ndarray  # (F, K) bool
    dlocal: dict  # point -> list of (axis, coordinate, d location / d q (F,))
    jacobians: np.ndarray  # (F, J, 6, n) Jacobians of the bodies the paths touch
    jacobian_of: np.ndarray  # (nb,) body -> its row in ``jacobians`` (-1: none)


def _frames(model: BodyModel, table: PathTable, q: np.ndarray) -> _Frames:
    qf = full_coordinates(model, q)
    touched = _touched_bodies(model, table)
    x, jac = body_transforms_and_jacobians(model, q, independent=False, bodies=touched)
    jacobian_of = np.full(len(model.bodies), -1)
    jacobian_of[touched] = np.arange(touched.size)
    n_frames = qf.shape[0]
    local = np.broadcast_to(table.point_location, (n_frames,) + table.point_location.shape)
    dlocal: dict = {}
    if table.moving:
        local = local.copy()
    if table.moving_stack is not None:
        points, axes, coords = (np.array([m[i] for m in table.moving]) for i in (0, 1, 3))
        value = qf[:, coords]
        lo = np.array([model.coordinates[c].range[0] for c in coords])
        hi = np.array([model.coordinates[c].range[1] for c in coords])
        local[:, points, axes] = table.moving_stack.evaluate(np.clip(value, lo, hi))[0]
        # OpenSim clamps the location's argument but not its derivative's.
        slopes = table.moving_stack.evaluate(value, derivatives=1)[1]
        for s, (k, axis, c) in enumerate(zip(points, axes, coords, strict=True)):
            dlocal.setdefault(int(k), []).append((int(axis), int(c), slopes[:, s]))
    for k, axis, function, c in () if table.moving_stack is not None else table.moving:
        if c is None:  # OpenSim evaluates a function without coordinate at 0
            local[:, k, axis] = function(np.zeros(n_frames))
            continue
        lo, hi = model.coordinates[c].range
        value = qf[:, c]
        local[:, k, axis] = function(np.clip(value, lo, hi))
        # OpenSim clamps the location's argument but not its derivative's.
        dlocal.setdefault(k, []).append((axis, c, function.derivative(value)))
    ground = np.empty(local.shape)
    for b, fixed, moved in table.point_groups:
        R, o = x[:, b, :3, :3], x[:, b, None, :3, 3]
        if fixed.size:  # one product (3 F, 3) @ (3, k) for the points fixed in the body
            rotated = np.ascontiguousarray(R).reshape(-1, 3) @ table.point_location[fixed].T
            ground[:, fixed] = rotated.reshape(n_frames, 3, -1).transpose(0, 2, 1) + o
        if moved.size:
            ground[:, moved] = local[:, moved] @ np.swapaxes(R, 1, 2) + o
    active = np.ones((n_frames, len(table.point_body)), dtype=bool)
    for k, c, lo, hi in table.conditional:
        v = qf[:, c]
        active[:, k] = (v >= lo - CONDITIONAL_TOLERANCE) & (v <= hi + CONDITIONAL_TOLERANCE)
    return _Frames(qf, x, ground, active, dlocal, jac, jacobian_of)


def _touched_bodies(model: BodyModel, table: PathTable) -> np.ndarray:
    """The bodies of the table's path points and of its muscles' wrap objects, sorted."""
    wraps = [model.wrap_objects[w.wrap_object].body for col in table.wrapped
             for w in model.muscles[table.muscles[col]].path.wraps]
    return np.unique(np.concatenate([table.point_body, np.array(wraps, dtype=int)]))


@dataclass
class _Block:
    """Straight path segments that have the same end points in a set of frames.

    ``rows`` selects frames (a slice for all); segment ``s`` runs from a point on body
    ``body_a[s]`` to one on ``body_b[s]`` of the muscle in column ``muscle[s]``;
    ``point_a``/``point_b`` index the point table (-1 for tangent points); ``mask``
    says in which frames a segment is part of the path (None: all). ``da``/``db``
    are where OpenSim takes the segment's ends to be for its length and direction
    when they differ from the points ``pa``/``pb`` (see :class:`_Node`)."""

    rows: np.ndarray | slice
    muscle: np.ndarray  # (S,)
    body_a: np.ndarray
    body_b: np.ndarray
    point_a: np.ndarray
    point_b: np.ndarray
    pa: np.ndarray  # (G, S, 3)
    pb: np.ndarray
    mask: np.ndarray | None = None  # (G, S)
    da: np.ndarray | None = None  # (G, S, 3)
    db: np.ndarray | None = None


class _Sums:
    """Accumulates lengths, generalised forces and speeds over blocks."""

    def __init__(self, model: BodyModel, fr: _Frames, n_muscles: int, qd_full) -> None:
        self.model, self.fr, self.n_muscles = model, fr, n_muscles
        n_frames, n = fr.qf.shape
        self.length = np.zeros((n_frames, n_muscles))
        # the generalised forces are summed on the coordinates that move a body the paths
        # touch (or a moving path point): the others' are zero (a leg's muscles and the
        # arms' coordinates), and :meth:`generalised_forces` puts them back
        jac = fr.jacobians  # (F, J, 6, n)
        moved = np.any(jac != 0.0, axis=(0, 1, 2))
        for parts in fr.dlocal.values():
            moved[[c for _, c, _ in parts]] = True
        self.columns = np.flatnonzero(moved)
        self.column_of = np.full(n, -1)
        self.column_of[self.columns] = np.arange(self.columns.size)
        self.force = np.zeros((n_frames, n_muscles, self.columns.size))
        self._force_zero = True  # nothing added to force yet
        # Spatial Jacobians about the ground origin: [w; v_o + w x (0 - o)].
        self.jac_of = fr.jacobian_of
        o = fr.transforms[:, np.flatnonzero(fr.jacobian_of >= 0)][:, :, :3, 3, None]
        w = jac[:, :, :3]
        jac[:, :, 3] -= w[:, :, 1] * o[:, :, 2] - w[:, :, 2] * o[:, :, 1]
        jac[:, :, 4] -= w[:, :, 2] * o[:, :, 0] - w[:, :, 0] * o[:, :, 2]
        jac[:, :, 5] -= w[:, :, 0] * o[:, :, 1] - w[:, :, 1] * o[:, :, 0]
        self.jac0 = jac[..., self.columns] if self.columns.size < n else jac
        self.speed = None
        self.qd_full = qd_full
        if qd_full is not None:
            self.speed = np.zeros((n_frames, n_muscles))
            self.velocity0 = np.einsum("fbkn,fn->fbk", jac, qd_full)  # (F, J, 6)

    def generalised_forces(self) -> np.ndarray:
        """The summed generalised forces of a unit tension, (F, M, n)."""
        n = self.fr.qf.shape[1]
        if self.columns.size == n:
            return self.force
        out = np.zeros(self.force.shape[:2] + (n,))
        out[..., self.columns] = self.force
        return out

    def add_arc(self, rows, col: int, arc: np.ndarray) -> None:
        self.length[rows, col] += arc

    def add(self, blk: _Block, arcs: bool = False) -> None:
        """Add straight segments; with ``arcs``, the chords of wrapped arcs, which count
        only in the speed (OpenSim's calcSpeedBetween over every consecutive pair)."""
        d = (blk.pb if blk.db is None else blk.db) - (blk.pa if blk.da is None else blk.da)
        seg_len = np.sqrt(np.einsum("gsi,gsi->gs", d, d))
        if blk.mask is not None:
            seg_len = np.where(blk.mask, seg_len, 0.0)
        if arcs:
            if self.speed is not None:
                self._speeds(blk, _direction(d, seg_len, blk.mask, None), seg_len)
            return
        self._scatter(self.length, blk, seg_len)
        cross = np.flatnonzero(blk.body_a != blk.body_b)
        if self.speed is None:
            self._forces(blk, cross, _direction(d[:, cross], seg_len[:, cross], blk.mask, cross))
            return
        u = _direction(d, seg_len, blk.mask, None)
        self._forces(blk, cross, u[:, cross])
        self._speeds(blk, u, seg_len)

    def _scatter(self, target, blk: _Block, values: np.ndarray) -> None:
        """target[rows, muscle[s]] += values[:, s] summed over segments."""
        cols, starts = _runs(blk.muscle)
        sums = np.add.reduceat(values[:, np.argsort(blk.muscle, kind="stable")], starts, axis=1)
        if isinstance(blk.rows, slice):
            target[:, cols] += sums
        else:
            target[blk.rows[:, None], cols[None, :]] += sums

    def _forces(self, blk: _Block, cross: np.ndarray, f_a: np.ndarray) -> None:
        """Unit tension along every segment joining two bodies (``cross``, with unit
        directions ``f_a``), at both ends (as GeometryPath::produceForces), mapped to
        generalised forces: the spatial forces are summed per (muscle, body) and
        multiplied by that body's Jacobian."""
        if cross.size == 0:
            return
        G, E = f_a.shape[0], cross.size
        cols = np.concatenate([blk.muscle[cross], blk.muscle[cross]])
        bodies, body_of = np.unique(np.concatenate([blk.body_a[cross], blk.body_b[cross]]),
                                    return_inverse=True)
        nb = len(bodies)
        key = cols * nb + body_of.reshape(-1)
        order = np.argsort(key, kind="stable")
        pairs, starts = _runs(key)
        pair_of = np.cumsum(np.r_[True, key[order][1:] != key[order][:-1]]) - 1
        rank = np.arange(2 * E) - starts[pair_of]  # each end's place in its pair
        used, col_of = np.unique(pairs // nb, return_inverse=True)
        slot = col_of.reshape(-1) * nb + pairs % nb
        # [p x f; f] at every end (+u at a, -u at b), summed per (muscle, body) pair in
        # layers: the first end of every pair, then the second ... (the order reduceat
        # would add them in)
        pos = np.concatenate([blk.pa[:, cross], blk.pb[:, cross]], axis=1)
        f_end = np.concatenate([f_a, -f_a], axis=1)
        dense = np.zeros((G, len(used) * nb, 6))
        for r in range(int(rank.max()) + 1):
            layer = rank == r
            ends = order[layer]
            p, f = pos[:, ends], f_end[:, ends]
            wrench = np.empty(p.shape[:2] + (6,))
            wrench[..., 0] = p[..., 1] * f[..., 2] - p[..., 2] * f[..., 1]
            wrench[..., 1] = p[..., 2] * f[..., 0] - p[..., 0] * f[..., 2]
            wrench[..., 2] = p[..., 0] * f[..., 1] - p[..., 1] * f[..., 0]
            wrench[..., 3:] = f
            if r == 0:
                dense[:, slot[pair_of[layer]]] = wrench
            else:
                dense[:, slot[pair_of[layer]]] += wrench
        n = self.columns.size
        local = self.jac_of[bodies]
        if isinstance(blk.rows, slice) and np.array_equal(local, np.arange(self.jac0.shape[1])):
            jac0 = self.jac0
        else:
            rows = np.arange(self.jac0.shape[0])[blk.rows]
            jac0 = self.jac0[rows[:, None], local[None, :]]
        contribution = np.matmul(dense.reshape(-1, len(used), nb * 6),
                                 jac0.reshape(-1, nb * 6, n))  # (G, C, n)
        if isinstance(blk.rows, slice):
            if used.size == self.force.shape[1] and self._force_zero:
                self.force = contribution  # the first block, every muscle
            elif used.size == self.force.shape[1]:
                self.force += contribution  # every muscle: no fancy indexing
            else:
                self.force[:, used] += contribution
        else:
            self.force[blk.rows[:, None], used[None, :]] += contribution
        self._force_zero = False
        # MovingPathPoints also do work through their motion on their body.
        for sign, body, point in ((1.0, blk.body_a, blk.point_a),
                                  (-1.0, blk.body_b, blk.point_b)):
            for e in np.flatnonzero(point[cross] >= 0):
                s = cross[e]
                parts = self.fr.dlocal.get(int(point[s]))
                if not parts:
                    continue
                rot = self.fr.transforms[blk.rows, body[s], :3, :3]
                for axis, c, dloc in parts:
                    self.force[blk.rows, blk.muscle[s], self.column_of[c]] += sign * np.einsum(
                        "gi,gi->g", rot[:, :, axis], f_a[:, e]) * dloc[blk.rows]

    def _point_velocity(self, blk: _Block, body, point, pos) -> np.ndarray:
        vel0 = self.velocity0[blk.rows][:, self.jac_of[body]]  # (G, S, 6)
        v = vel0[..., 3:] + _cross(vel0[..., :3], pos)
        for s in np.flatnonzero(point >= 0):
            for axis, c, dloc in self.fr.dlocal.get(int(point[s]), ()):
                rot = self.fr.transforms[blk.rows, body[s], :3, :3]
                rate = dloc[blk.rows] * self.qd_full[blk.rows, c]
                v[:, s] += rot[:, :, axis] * rate[:, None]
        return v

    def _speeds(self, blk: _Block, u: np.ndarray, seg_len: np.ndarray) -> None:
        rel = (self._point_velocity(blk, blk.body_b, blk.point_b, blk.pb)
               - self._point_velocity(blk, blk.body_a, blk.point_a, blk.pa))
        # Point::calcSpeedBetween: the relative speed itself for coincident points
        rate = np.where(seg_len < np.finfo(float).eps, np.linalg.norm(rel, axis=-1),
                        np.einsum("gsi,gsi->gs", rel, u))
        if blk.mask is not None:
            rate = np.where(blk.mask, rate, 0.0)
        self._scatter(self.speed, blk, rate)


def _direction(d, seg_len, mask, columns):
    """Unit vectors along segments ``d`` (G, S, 3); NaN for coincident ends, as
    GeometryPath gives (so NaN moment arms); zero where the segment is masked out."""
    with np.errstate(all="ignore"):
        u = d / np.where(seg_len >= np.finfo(float).eps, seg_len, np.nan)[..., None]
    if mask is not None:
        m = mask if columns is None else mask[:, columns]
        u = np.where(m[..., None], u, 0.0)
    return u


def _cross(a, b):
    """Cross products along the last axis (faster than np.cross for small vectors)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _runs(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct values of ``keys`` and where each starts once sorted (stably)."""
    ordered = np.sort(keys, kind="stable")
    starts = np.flatnonzero(np.r_[True, ordered[1:] != ordered[:-1]])
    return ordered[starts], starts


def muscle_geometry(model: BodyModel, q, qd=None, *, muscles=None,
                    table: PathTable | None = None) -> MuscleGeometry:
    """Lengths, moment arms and (given speeds) lengthening speeds of muscle paths.

    Parameters
    ----------
    model : BodyModel
    q : ndarray, shape (F, n_coordinates) or (n_coordinates,)
        Coordinates, rad / m. Values of locked and coupled coordinates are replaced
        as :func:`~.kinematics.full_coordinates` does.
    qd : ndarray, same shape as ``q``, optional
        Coordinate speeds, rad/s / m/s (those of coupled coordinates are derived from
        their independent coordinates, those of locked ones are zero).
    muscles : sequence of int or str, optional
        Which muscles (default all), ignored when ``table`` is given.
    table : PathTable, optional
        From :func:`path_table`, to reuse.

    Returns
    -------
    MuscleGeometry
        For one frame of ``q`` (shape (n,)), the leading F axis is dropped.
    """
    q = np.asarray(q, dtype=float)
    single = q.ndim == 1
    q2 = q[None, :] if single else q
    if q2.ndim != 2 or q2.shape[1] != model.n_coordinates:
        raise ValueError(f"q must have shape (F, {model.n_coordinates}); got {q.shape}")
    qd2 = None
    if qd is not None:
        qd2 = np.asarray(qd, dtype=float)
        if qd2.shape != q.shape:
            raise ValueError(f"qd has shape {qd2.shape}; q has {q.shape}")
        qd2 = qd2.reshape(q2.shape)
    if table is None:
        table = path_table(model, muscles)
    parts = [_evaluate(model, table, q2[i: i + CHUNK], None if qd2 is None else qd2[i: i + CHUNK])
             for i in range(0, q2.shape[0], CHUNK)]
    length = np.concatenate([p[0] for p in parts])
    arm = np.concatenate([p[1] for p in parts])
    speed = None if qd2 is None else np.concatenate([p[2] for p in parts])
    if single:
        length, arm = length[0], arm[0]
        speed = None if speed is None else speed[0]
    return MuscleGeometry(muscles=table.muscles, length=length, moment_arm=arm,
                          lengthening_speed=speed)


def _evaluate(model: BodyModel, table: PathTable, q2: np.ndarray, qd2):
    """Lengths (F, M), moment arms (F, M, n) and speeds (F, M) or None, for one chunk."""
    fr = _frames(model, table, q2)
    qd_full = None
    if qd2 is not None:
        qd_full = np.einsum("fij,fj->fi", coupling_matrix(model, q2), qd2)
    sums = _Sums(model, fr, len(table.muscles), qd_full)
    if table.seg_a.size:
        sums.add(_straight_block(table, fr))
    for col in table.wrapped:
        for g in _wrapped_groups(model, table, fr, col):
            _add_group(sums, g, col)
    coupling = _moment_arm_coupling(model, q2)
    force = sums.generalised_forces()
    arm = force if coupling is None else np.matmul(force, coupling)
    return sums.length, arm, sums.speed


def _straight_block(table: PathTable, fr: _Frames) -> _Block:
    """The candidate segments of the muscles without wraps, masked by activity."""
    act = fr.active
    mask = act[:, table.seg_a] & act[:, table.seg_b]
    for s, between in enumerate(table.seg_between):
        if between.size:
            mask[:, s] &= ~act[:, between].any(axis=1)
    a, b = table.seg_a, table.seg_b
    return _Block(slice(None), table.seg_muscle, table.point_body[a], table.point_body[b],
                  a, b, fr.ground[:, a], fr.ground[:, b], None if mask.all() else mask)


def _moment_arm_coupling(model: BodyModel, q2: np.ndarray) -> np.ndarray | None:
    """(F, n, n): column i maps generalised forces to the moment arm about coordinate
    i (MomentArmSolver::computeCouplingVector: coordinate i unlocked, its speed 1,
    the constraints satisfied); None for the identity (no couplers, nothing locked)."""
    if not model.couplers and not any(c.locked for c in model.coordinates):
        return None
    unlocked = dataclasses.replace(
        model, coordinates=tuple(dataclasses.replace(c, locked=False) for c in model.coordinates))
    return coupling_matrix(unlocked, full_coordinates(model, q2))


# ------------------------------------------------------------------------- wrapping


@dataclass
class _Node:
    """A point of a path being built: a path point (``wrap`` None, ``index`` into the
    muscle's PathPointSet) or a tangent point (``wrap``, ``index`` 1 or 2).

    ``frozen`` is where OpenSim believes the point is in ground. OpenSim caches a
    point's ground location (``Point::getLocationInGround``) until the pose changes,
    but applyWrapObjects moves tangent points after that cache is filled (at their
    first insertion): with two or more wraps, segment lengths, length changes and
    force directions use the first location of each tangent point while the wrap
    algorithms and the points where forces act use the current one. We do the
    same."""

    wrap: int | None
    index: int
    body: int
    ground: np.ndarray  # (G, 3)
    point: int  # index into the point table, -1 for tangent points
    frozen: np.ndarray | None = None  # (G, 3); None: same as ground

    @property
    def seen(self) -> np.ndarray:
        return self.ground if self.frozen is None else self.frozen


@dataclass
class _Group:
    """Frames whose path has the same shape."""

    frames: np.ndarray  # (G,)
    nodes: list
    arcs: dict  # wrap -> (G,)
    order: tuple
    result: np.ndarray  # (G, W) last wrap status of each position
    last_length: np.ndarray  # (G,)
    first_seen: dict = dataclasses.field(default_factory=dict)  # (wrap, 1|2) -> (G, 3)

    def take(self, sel: np.ndarray) -> _Group:
        return _Group(
            frames=self.frames[sel],
            nodes=[dataclasses.replace(n, ground=n.ground[sel],
                                       frozen=None if n.frozen is None else n.frozen[sel])
                   for n in self.nodes],
            arcs={w: a[sel] for w, a in self.arcs.items()},
            order=self.order,
            result=self.result[sel],
            last_length=self.last_length[sel],
            first_seen={k: v[sel] for k, v in self.first_seen.items()},
        )

    def tangent_node(self, wrap: int, index: int, body: int, ground: np.ndarray) -> _Node:
        """A tangent point inserted now, remembering where it was first seen."""
        seen = self.first_seen.get((wrap, index))
        seen = ground.copy() if seen is None else np.where(np.isnan(seen), ground, seen)
        self.first_seen[(wrap, index)] = seen
        return _Node(wrap, index, body, ground, -1, seen)

    def length(self) -> np.ndarray:
        total = np.zeros(len(self.frames))
        for a, b in zip(self.nodes[:-1], self.nodes[1:], strict=True):
            if a.wrap is not None and a.wrap == b.wrap:
                total += self.arcs[a.wrap]
            else:
                total += np.linalg.norm(b.seen - a.seen, axis=1)
        return total


def _split(group: _Group, labels: np.ndarray):
    for value in np.unique(labels):
        yield value, group.take(labels == value)


def _add_group(sums: _Sums, g: _Group, col: int) -> None:
    """Add the segments and arcs of a finished group of wrapped paths."""
    segments, chords = [], []
    for a, b in zip(g.nodes[:-1], g.nodes[1:], strict=True):
        if a.wrap is not None and a.wrap == b.wrap:
            sums.add_arc(g.frames, col, g.arcs[a.wrap])
            chords.append((a, b))
        else:
            segments.append((a, b))
    for pairs, arcs in ((segments, False), (chords, True)):
        if pairs:
            sums.add(_pair_block(g, col, pairs), arcs=arcs)


def _pair_block(g: _Group, col: int, pairs: list) -> _Block:
    def ints(values):
        return np.array(values, dtype=int)

    return _Block(
        rows=g.frames, muscle=np.full(len(pairs), col),
        body_a=ints([a.body for a, _ in pairs]), body_b=ints([b.body for _, b in pairs]),
        point_a=ints([a.point for a, _ in pairs]), point_b=ints([b.point for _, b in pairs]),
        pa=np.stack([a.ground for a, _ in pairs], axis=1),
        pb=np.stack([b.ground for _, b in pairs], axis=1),
        da=np.stack([a.seen for a, _ in pairs], axis=1),
        db=np.stack([b.seen for _, b in pairs], axis=1))


def _wrapped_groups(model: BodyModel, table: PathTable, fr: _Frames, col: int) -> list:
    """The wrapped paths of one muscle (GeometryPath::applyWrapObjects), as groups of
    frames with the same path shape."""
    muscle = model.muscles[table.muscles[col]]
    points = table.muscle_points[col]
    n_wraps = len(muscle.path.wraps)
    active = fr.active[:, points]
    groups, finished = [], []
    patterns, inverse = np.unique(active, axis=0, return_inverse=True)
    for p, pattern in enumerate(patterns):
        frames = np.flatnonzero(inverse.reshape(-1) == p)
        nodes = [_Node(None, j, int(table.point_body[k]), fr.ground[frames, k], int(k))
                 for j, k in enumerate(points) if pattern[j]]
        groups.append(_Group(frames, nodes, {}, tuple(range(n_wraps)),
                             np.zeros((len(frames), n_wraps), dtype=int),
                             np.full(len(frames), np.inf)))
    for kk in range(1 if n_wraps < 2 else 8):
        for position in range(n_wraps):
            stepped = []
            for g in groups:
                stepped.extend(_wrap_step(model, fr, muscle, g, position, n_wraps, finished))
            groups = stepped
        still = []
        for g in groups:
            length = g.length()
            converged = np.abs(length - g.last_length) < CONVERGENCE
            g.last_length = length
            for value, sub in _split(g, converged):
                if value or n_wraps < 2:
                    finished.append(sub)
                else:
                    still.append(sub)
        groups = still
        if kk == 0 and n_wraps > 1:
            swapped = []
            for g in groups:
                swap = (g.result[:, 0] == wrapping.NO_WRAP) & (
                    g.result[:, 1] == wrapping.INSIDE_RADIUS)
                for value, sub in _split(g, swap):
                    if value:
                        order = list(sub.order)
                        order[0], order[1] = 1, 0
                        sub.order = tuple(order)
                        sub.nodes = [n for n in sub.nodes if n.wrap != 0]
                        sub.arcs.pop(0, None)
                    swapped.append(sub)
            groups = swapped
    return finished + groups


def _wrap_step(model, fr, muscle, g: _Group, position: int, n_wraps: int, finished: list):
    """One PathWrap of one pass of applyWrapObjects, for the frames of group ``g``.

    Returns the groups that go on; frames whose pass ends here go to ``finished``."""
    w = g.order[position]
    pathwrap = muscle.path.wraps[w]
    obj = model.wrap_objects[pathwrap.wrap_object]
    g.nodes = [n for n in g.nodes if n.wrap != w]
    g.arcs.pop(w, None)
    g.result[:, position] = wrapping.NO_WRAP
    if not obj.active:
        return [g]
    n_points = len(muscle.path.points)
    lo, hi = pathwrap.range
    wrap_start = 0 if lo < 1 else lo - 1
    wrap_end = n_points - 1 if hi < 1 else hi - 1
    present = [n.index for n in g.nodes if n.wrap is None]
    inside = [j for j in present if wrap_start <= j <= wrap_end]
    if not inside:  # no active point in range: OpenSim leaves applyWrapObjects
        finished.append(g)
        return []
    start = next(i for i, n in enumerate(g.nodes) if n.wrap is None and n.index == inside[0])
    end = next(i for i, n in enumerate(g.nodes) if n.wrap is None and n.index == inside[-1])
    x_gw = fr.transforms[g.frames, obj.body] @ obj.X_body  # ground <- wrap frame
    rot, org = x_gw[:, :3, :3], x_gw[:, :3, 3]

    def to_wrap(p):
        return np.einsum("gji,gj->gi", rot, p - org)

    def to_ground(p):
        return np.einsum("gij,gj->gi", rot, p) + org

    size = len(g.frames)
    best = np.full(size, -1)
    best_r1 = np.full((size, 3), np.nan)
    best_r2 = np.full((size, 3), np.nan)
    best_arc = np.zeros(size)
    min_change = np.full(size, np.inf)
    decided = np.zeros(size, dtype=bool)
    for pt1 in range(start, end):
        n1, n2 = g.nodes[pt1], g.nodes[pt1 + 1]
        if n1.wrap is not None and n1.wrap == n2.wrap:
            continue
        sol = _wrap(obj, pathwrap.method, to_wrap(n1.ground), to_wrap(n2.ground), n_wraps == 1)
        open_ = ~decided
        g.result[open_, position] = sol.status[open_]
        r1, r2 = to_ground(sol.r1), to_ground(sol.r2)
        mandatory = open_ & (sol.status == wrapping.MANDATORY_WRAP)
        with np.errstate(invalid="ignore"):
            change = (np.linalg.norm(n1.seen - r1, axis=1) + sol.length
                      + np.linalg.norm(n2.seen - r2, axis=1)
                      - np.linalg.norm(n1.seen - n2.seen, axis=1))
            better = open_ & ~mandatory & (sol.status == wrapping.WRAPPED) & (change < min_change)
        take = mandatory | better
        best = np.where(take, pt1, best)
        best_r1 = np.where(take[:, None], r1, best_r1)
        best_r2 = np.where(take[:, None], r2, best_r2)
        best_arc = np.where(take, sol.length, best_arc)
        min_change = np.where(better, change, min_change)
        decided |= mandatory
    out = []
    body = obj.body
    for value, sub in _split(g, best):
        if value >= 0:
            sel = best == value
            t1 = sub.tangent_node(w, 1, body, best_r1[sel])
            t2 = sub.tangent_node(w, 2, body, best_r2[sel])
            sub.nodes = sub.nodes[: value + 1] + [t1, t2] + sub.nodes[value + 1:]
            sub.arcs[w] = best_arc[sel]
        out.append(sub)
    return out


def _wrap(obj, method: str, p1: np.ndarray, p2: np.ndarray, single: bool):
    dims = obj.dimensions
    if obj.kind == "cylinder":
        return wrapping.wrap_cylinder(p1, p2, dims["radius"], dims["length"], obj.quadrant,
                                      adjust_tangents=not single)
    if obj.kind == "sphere":
        return wrapping.wrap_sphere(p1, p2, dims["radius"], obj.quadrant)
    if obj.kind == "ellipsoid":
        return wrapping.wrap_ellipsoid(p1, p2, dims["radii"], obj.quadrant, method)
    if obj.kind == "torus":
        return wrapping.wrap_torus(p1, p2, dims["inner_radius"], dims["outer_radius"],
                                   obj.quadrant, adjust_tangents=not single)
    raise ValueError(f"wrap object {obj.name!r} has unknown kind {obj.kind!r}")


# ------------------------------------------------------------------------- drawing


def muscle_path_points(model: BodyModel, q, muscle) -> np.ndarray:
    """The points of one muscle's path in ground, frame by frame, for drawing.

    Active path points and wrap tangent points in path order (the surface between a
    pair of tangent points is not sampled).

    Parameters
    ----------
    q : ndarray, shape (F, n_coordinates)
    muscle : int or str

    Returns
    -------
    ndarray, shape (F, P, 3)
        m; frames with fewer points are padded with NaN at the end.
    """
    q2 = np.atleast_2d(np.asarray(q, dtype=float))
    table = path_table(model, [muscle])
    fr = _frames(model, table, q2)
    n_frames = q2.shape[0]
    if table.wrapped:
        groups = _wrapped_groups(model, table, fr, 0)
        width = max(len(g.nodes) for g in groups)
        out = np.full((n_frames, width, 3), np.nan)
        for g in groups:
            for i, node in enumerate(g.nodes):
                out[g.frames, i] = node.ground
        return out
    points = table.muscle_points[0]
    act = fr.active[:, points]
    out = np.full((n_frames, len(points), 3), np.nan)
    slot = np.cumsum(act, axis=1) - 1
    f_idx, j_idx = np.nonzero(act)
    out[f_idx, slot[f_idx, j_idx]] = fr.ground[f_idx, points[j_idx]]
    return out[:, : int(act.sum(axis=1).max())]
