"""The performance indices of the synthesis (paper, section 3.7) and their penalties.

At every time sample the motion's state gives (:class:`SampleModel`):

- joint torques by Newton-Euler inverse dynamics with the ground reaction the motion needs
  given to the feet on the ground -- all of it to the support foot, shared between the feet
  in double support in inverse proportion to their distances from the centre of mass's
  projection (the paper's section 3.5; from the ZMP with ``zmp_sharing``; the rule of
  :func:`~musclemotion.core.external_loads.share_ground_reaction`, computed here from one
  Newton-Euler pass: its root wrench is the reaction needed, its body poses give the
  centre of mass and the soles, and the shares act through the load bodies' Jacobians,
  ``tau = tau_free - sum_k J_k' w_k``; the same numbers, tested); on top of that split the
  muscle-force problem chooses the feet's internal wrench
  (:meth:`SampleModel.internal_wrench_columns`): the split of a closed chain's load is
  the muscles' to choose, not a fixed rule's (``tools/double_support_rules.py`` prices
  the alternatives). With ``floor_limits`` the split between two feet down is the
  muscle-force problem's to choose whole, within the floor's limits (:mod:`.floor`:
  every sole point pushes, none pulls);
- the ZMP (the centre of pressure of that ground reaction) and the support polygon of the
  sole points on the floor;
- muscle forces and activations (the paper's section 3.6): passive forces first
  (:func:`musclemotion.core.muscle_mechanics.passive_force`), then the contractile forces
  ``f_con >= 0`` that produce the remaining joint torques with the least
  ``sum (f_con / A)^2`` (:mod:`.forces`: the same problem as
  :func:`musclemotion.core.static_opt.pcsa_criterion` solves, its bound smoothed by a
  barrier so that the forces are smooth functions of the motion), and activations from the
  Hill model (:func:`musclemotion.core.muscle_mechanics.activation_from_force`). Unlike the
  analysis, which caps each ``f_con`` at what the muscle can produce, the force is not
  capped: the paper's criterion penalises activations above 1 instead (its ``w(a)``), so
  a motion too strong for the muscles costs more rather than failing.

The criteria (``J = integral of L dt``, trapezoidal rule over the samples):

``torque``
    ``L = sum_j tau_j^2`` over the joint coordinates (N^2 m^2; the pelvis residual is zero
    while a foot is down).
``torque-change``
    ``integral sum_j (dtau_j/dt)^2 dt`` (Uno et al.'s minimum torque change), as the sum of
    squared differences of consecutive samples over their spacing.
``muscle-work``
    ``L = sum_i |f_i v_i|`` (W), muscle force times the musculotendon lengthening speed
    (Chow & Jacobson's muscle work; the absolute value so that lengthening, negative work,
    is not a gain), smoothed as ``sqrt(p^2 + 1 W^2) - 1 W``.
``muscle-action`` (the default)
    ``L = sum_i a_i^2 + w(a_i)`` (the paper's eq. 30) with the penalty
    ``w(a) = 100 e^2`` for an excess ``e = a - 1`` up to 1 and ``100 (2 e - 1)`` beyond
    (quadratic, then linear so that one muscle far beyond its strength does not swamp the
    rest; the paper gives no value for the penalty's weight); activations are never
    negative here (:meth:`SampleModel.activations`).

The paper's body has muscles in the legs only. Joints no muscle crosses but that move (the
trunk) are driven, under the muscle criteria, by ideal torque actuators as OpenSim's
reserve actuators: ``(tau / tau_opt)^2`` joins the activations' sum (their power
``|tau qd|`` the muscle work), with ``tau_opt = 100 N m`` -- a choice, not a measurement
(the paper's model has no trunk muscles to compare with): a trunk moment of 100 N m costs
what one muscle at full activation costs.

Every criterion is divided by its value on the starting trajectory, so that the penalties
below, added to it, have the same meaning whatever the criterion:

- the floor: ``1e4 / m^2`` times the squared depth of every sole point below the floor
  (but those of a foot down on its contact body, which is where it is prescribed to be);
- joint ranges: ``100 / rad^2`` (``1e4 / m^2``) times the squared excursion beyond the
  model's range, narrowed to the normal ranges of motion of hips, ankles and back
  (:mod:`.ranges`), for every joint coordinate;
- closed-chain misses: ``1e9 / m^2`` times the squared residual of the closed-chain IK
  (a pelvis pose the legs cannot reach);
- the floor can push, not pull: ``1e3`` times the squared shortfall of the vertical ground
  reaction below a fifth of body weight, in body weights (a body that falls freely costs
  its muscles nothing and has no ZMP, so without this a criterion would choose it);

each integrated over time and divided by the motion's duration.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import muscle_mechanics as mm
from ..builtin_model.hill import SPECIFIC_TENSION
from ..dynamics import acceleration_response, newton_euler
from ..errors import ModelError
from ..kinematics import body_jacobians, body_transforms
from ..model import BodyModel
from ..muscle_geometry import muscle_geometry
from ..synthesis_names import CRITERIA, DEFAULT_CRITERION
from ..zmp import Foot, center_of_pressure, up_vector
from .boundary import CONTACT_TOLERANCE
from .floor import (
    OFF_SOLE_COLUMNS,
    SUPPORT_CAPACITY,
    FloorColumns,
    floor_columns,
    load_capacity,
)
from .forces import free_values, linearised_forces, smooth_forces
from .phases import free_coordinates, root_coordinates
from .ranges import normal_ranges

__all__ = [
    "CRITERIA",
    "DEFAULT_CRITERION",
    "MuscleOutputs",
    "PenaltyWeights",
    "SampleModel",
    "SampleOutputs",
]

MUSCLE_CRITERIA = ("muscle-action", "muscle-work")
ACTIVATION_PENALTY = 100.0
RESERVE_OPTIMAL_TORQUE = 100.0  # N m, see the module docstring
WORK_SMOOTHING = 1.0  # W
_CAPACITY_FLOOR = 1e-3  # added to f_l f_v so that activations stay finite and smooth
_MOMENT_ARM_EPS = 1e-9
_SHARE_BAND = 0.01  # m: width of the smooth step of the load-sharing centroids
_PASSIVE_STEP = 1e-7  # m: forward difference of the passive force in the length
#: One-sided differences of the copies' activations: this fraction of the muscle's maximum
#: isometric force in the force, of (1 m/s + |v|) in the lengthening speed.
_ACTIVATION_STEP = 1e-6


@dataclass(frozen=True)
class PenaltyWeights:
    """Weights of the penalties (see the module docstring)."""

    floor: float = 1e4  # per m^2
    joint_range: float = 100.0  # per rad^2 (translations per 0.01 m^2)
    closed_chain: float = 1e9  # per m^2
    push: float = 1e3  # per (body weight)^2 of pull below a fifth of body weight
    min_push: float = 0.2  # the vertical reaction kept above this fraction of body weight


@dataclass
class MuscleOutputs:
    """Muscle quantities at F samples for M muscles.

    Attributes
    ----------
    tendon_force, activation, length, lengthening_speed : ndarray, shape (F, M)
        N, 1, m, m/s.
    arms : ndarray, shape (G, M, n)
        The moment arms of G geometries (m or m/m).
    arm_index : ndarray of int, shape (F,)
        Each sample's geometry (the perturbed copies of a finite difference share their
        base row's where no muscle's path moves).
    passive : ndarray, shape (F, M)
        N.
    active_set : ndarray of bool, shape (F, M)
    floor_push : ndarray, shape (F, P), optional
        With the floor's limits (:mod:`.floor`): each sole point's push, in units of
        :data:`.floor.SOLE_FORCE_UNIT` body weights (zero where one foot is down).
    floor_free : ndarray, shape (F, 2 * FREE_PER_FOOT), optional
        With the floor's limits: its free unknowns, in their units.
    """

    tendon_force: np.ndarray
    activation: np.ndarray
    length: np.ndarray
    lengthening_speed: np.ndarray
    arms: np.ndarray
    arm_index: np.ndarray
    passive: np.ndarray
    active_set: np.ndarray
    floor_push: np.ndarray | None = None
    floor_free: np.ndarray | None = None

    @property
    def moment_arm(self) -> np.ndarray:
        """Each sample's moment arms, shape (F, M, n)."""
        return self.arms[self.arm_index]


@dataclass
class SampleOutputs:
    """What the state at F samples gives.

    Attributes
    ----------
    tau : ndarray, shape (F, n)
        Generalised forces with the shared ground reaction applied, N m / N.
    foot_wrench : ndarray, shape (F, n_f, 6)
        Each foot's share of the ground reaction, ``[moment about O; force]``, in ground.
    zmp : ndarray, shape (F, 3)
        m, on the floor.
    vertical_force : ndarray, shape (F,)
        N.
    sole : ndarray, shape (F, P, 3)
        Sole points, m.
    sole_down : ndarray of bool, shape (F, P)
        The sole points that support the body (of a foot down, within the contact
        tolerance of the floor).
    muscles : MuscleOutputs or None
    """

    tau: np.ndarray
    foot_wrench: np.ndarray
    zmp: np.ndarray
    vertical_force: np.ndarray
    sole: np.ndarray
    sole_down: np.ndarray
    muscles: MuscleOutputs | None = None
    extra: dict = field(default_factory=dict)


#: Columns of the feet's internal wrench in double support
#: (:meth:`SampleModel.internal_wrench_columns`).
INTERNAL_COLUMNS = 6
#: Body weights of internal force (horizontal or vertical pair) that cost as much as a
#: muscle at full activation. 1 and :data:`INTERNAL_MOMENT_UNIT` 0.2 since 2026-12-25;
#: before, 0.5 and 0.1 and no vertical pair, under which the captured walk of
#: ``examples/gait.py`` cost J 30.8 (its push-off asked the trailing gastrocnemius for
#: 3.6 times its strength), and 1.43 with these (``docs/synthesis.md``).
INTERNAL_FORCE_UNIT = 1.0
#: Body weight times metres of internal moment that cost as much as a muscle at full
#: activation (the whole weight's centre of pressure moved 20 cm, most of a foot).
INTERNAL_MOMENT_UNIT = 0.2


class SampleModel:
    """The per-sample part of the criteria for one model and one set of feet.

    Parameters
    ----------
    model : BodyModel
    feet : tuple of Foot
    floor : float
        Floor height along up, m.
    criterion : str
        One of :data:`CRITERIA`.
    tolerance : float
        A sole point of a foot down supports the body while within this of the floor, m
        (default the synthesis' :data:`.boundary.CONTACT_TOLERANCE`).
    q_reference : ndarray, shape (n,), optional
        A posture at which the muscle-actuated coordinates are found (default: the
        model's defaults).
    penalties : PenaltyWeights, optional
    contact_bodies : tuple of int, optional
        Each foot's contact body (:class:`.phases.FootChain`), whose sole points are left
        out of the floor penalty while the foot is down.
    smooth_sharing : bool
        The load-sharing centroids as :meth:`centroid_weights` describes (True, for the
        optimiser), or exactly as ``share_ground_reaction`` (False, for analysis).
    boundary_postures : tuple of ndarray (n,)
        The joint-range penalty's ranges are widened to include these postures (a given
        posture is never penalised).
    internal_wrench : bool
        The muscle-force problem chooses how two feet down share the ground reaction:
        within the floor's limits (``floor_limits``, :mod:`.floor`), or as the paper's
        fractions plus an internal wrench between the feet priced per unit
        (:meth:`internal_wrench_columns`).
    floor_limits : bool
        See ``internal_wrench`` (:attr:`.synthesize.SynthesisSettings.floor_limits`).
    zmp_sharing : bool
        Measure the double-support fractions' distances from the ZMP (``about="zmp"`` of
        :func:`~musclemotion.core.external_loads.share_ground_reaction`) rather than, as
        the paper, from the centre of mass's vertical projection (the default). Measured
        2026-12-23: from the ZMP the captured walk prices 6.3 s instead of 31.4 s and the
        adult gait's pelvis rises +1.3 cm instead of +0.35 cm, but the fractions then
        reward a ZMP kept between the feet before a foot-off (two legs sharing a load
        cost less than one carrying it), against the shift onto the stance foot: the
        kick's ZMP ended out at 1 of 26 samples (the benchmark's settings) and the
        kick-like motion of ``tests/test_synthesis_stability.py`` under minimum torque at
        8 of 61 frames.
    penalty_floor : float, optional
        Height below which a sole point costs the floor penalty, m, where lower than
        ``floor``: a capture's fitted toe may stand below its force plates' surface, and a
        swing foot must be allowed to leave from where its stance held it.
    phases : tuple of Phase, optional
        The motion's support phases, whose events :meth:`capacity` ramps the feet's
        capacity to (default: the contact's own first and last samples down).
    """

    def __init__(self, model: BodyModel, feet: tuple[Foot, ...], floor: float,
                 criterion: str = DEFAULT_CRITERION, tolerance: float = CONTACT_TOLERANCE,
                 q_reference: np.ndarray | None = None,
                 penalties: PenaltyWeights | None = None,
                 contact_bodies: tuple[int, ...] | None = None,
                 smooth_sharing: bool = True,
                 internal_wrench: bool = True,
                 floor_limits: bool = False,
                 zmp_sharing: bool = False,
                 boundary_postures: tuple[np.ndarray, ...] = (),
                 penalty_floor: float | None = None,
                 phases: tuple | None = None) -> None:
        if criterion not in CRITERIA:
            raise ValueError(f"unknown criterion {criterion!r}; use one of {CRITERIA}")
        self.model = model
        self.feet = feet
        self.floor = float(floor)
        self.penalty_floor = (self.floor if penalty_floor is None
                              else min(self.floor, float(penalty_floor)))
        self.criterion = criterion
        self.tolerance = float(tolerance)
        self.penalties = penalties or PenaltyWeights()
        self.phases = None if phases is None else tuple(phases)
        self.up = up_vector(model)
        # two horizontal unit axes (the ground axes least along up), for the internal wrench
        flat = np.eye(3) - np.outer(np.eye(3) @ self.up, self.up)
        flat = flat[np.argsort(-np.linalg.norm(flat, axis=1))[:2]]
        self._horizontal = flat / np.linalg.norm(flat, axis=1, keepdims=True)
        roots = set(root_coordinates(model))
        self.joints = np.array([c for c in free_coordinates(model) if c not in roots],
                               dtype=int)
        lo, hi = normal_ranges(model, self.joints)
        for qb in boundary_postures:
            qb = np.asarray(qb, dtype=float)[self.joints]
            lo, hi = np.minimum(lo, qb), np.maximum(hi, qb)
        self.range_lo, self.range_hi = lo, hi
        self.range_unit = np.array([0.01 if model.coordinates[c].kind == "translational"
                                    else 1.0 for c in self.joints])
        self._owner = np.array([k for k, f in enumerate(feet) for _ in f.points], dtype=int)
        self._on_contact_body = np.zeros(self._owner.size, dtype=bool)
        if contact_bodies is not None:
            bodies = np.array([p.body for f in feet for p in f.points])
            self._on_contact_body = bodies == np.asarray(contact_bodies)[self._owner]
        self.smooth_sharing = bool(smooth_sharing)
        self.internal_wrench = bool(internal_wrench) and len(feet) == 2
        self.floor_limits = bool(floor_limits)
        self._roots = np.array(sorted(roots), dtype=int)
        self.weight = model.mass * float(np.linalg.norm(model.gravity))
        self.uses_muscles = criterion in MUSCLE_CRITERIA
        self.zmp_sharing = bool(zmp_sharing)
        self.reserves = np.zeros(0, dtype=int)
        self.muscle_params = None
        self.actuated = np.zeros(model.n_coordinates, dtype=bool)
        if self.uses_muscles:
            if not model.muscles:
                raise ModelError(f"the {criterion} criterion needs a model with muscles",
                                 item=model.name,
                                 hint="Use --criterion torque, or a model with muscles.")
            self.muscle_params = mm.muscle_parameters(model.muscles)
            q0 = (np.array([c.default for c in model.coordinates]) if q_reference is None
                  else np.asarray(q_reference, dtype=float))
            geo = muscle_geometry(model, q0[None, :])
            self.actuated = np.any(np.abs(geo.moment_arm[0]) > _MOMENT_ARM_EPS, axis=0)
            self.actuated[list(roots)] = False
            self.reserves = np.array([c for c in self.joints if not self.actuated[c]], dtype=int)
            pcsa = [m.pcsa for m in model.muscles]
            area = (self.muscle_params.max_isometric_force / SPECIFIC_TENSION
                    if any(a is None for a in pcsa) else np.array(pcsa, dtype=float))
            self.columns = area * SPECIFIC_TENSION  # N per unit of the scaled variable

    # ------------------------------------------------------------------ dynamics
    def _points(self):
        if not hasattr(self, "_sole_cache"):
            bodies = np.array([p.body for f in self.feet for p in f.points], dtype=int)
            offsets = np.array([p.offset for f in self.feet for p in f.points], dtype=float)
            owner = np.array([k for k, f in enumerate(self.feet) for _ in f.points])
            masses = np.array([b.mass for b in self.model.bodies])
            coms = np.array([b.com for b in self.model.bodies], dtype=float)
            self._sole_cache = (bodies, offsets, owner, masses, coms)
        return self._sole_cache

    def centroid_weights(self, heights: np.ndarray) -> np.ndarray:
        """Weight of each sole point in its foot's centroid for the load sharing (F, P).

        ``share_ground_reaction`` counts the points within the contact tolerance of the
        floor (all of the foot's points where none is); that switch makes the torques jump
        when a heel rises through the tolerance, which an optimiser cannot follow. Here
        the count is smooth: ``1`` up to 5 mm below the tolerance, ``0`` 5 mm above it,
        a cubic smooth step between, and never under 1e-3 (so a foot with no point near
        the floor takes the mean of its points, smoothly). Away from that 1 cm band the
        two rules agree exactly.
        """
        if self.smooth_sharing:
            u = np.clip((self.floor + self.tolerance + _SHARE_BAND / 2 - heights)
                        / _SHARE_BAND, 0.0, 1.0)
            return np.maximum(u * u * (3.0 - 2.0 * u), 1e-3)
        near = heights < self.floor + self.tolerance
        use = np.zeros(near.shape)
        owner = self._owner
        for k in range(len(self.feet)):
            cols = owner == k
            sub = near[:, cols]
            use[:, cols] = np.where(sub.any(axis=1, keepdims=True), sub, True)
        return use

    def contact_centroids(self, sole: np.ndarray) -> np.ndarray:
        """Each foot's centroid of its sole points (F, P, 3) weighted by
        :meth:`centroid_weights`, m, shape (F, n_f, 3)."""
        owner = self._owner
        use = self.centroid_weights(sole @ self.up)
        return np.stack([(sole[:, owner == k] * use[:, owner == k, None]).sum(axis=1)
                         / use[:, owner == k].sum(axis=1, keepdims=True)
                         for k in range(len(self.feet))], axis=1)

    def load_jacobians(self, q: np.ndarray) -> np.ndarray:
        """Spatial Jacobians of the feet's load bodies, shape (F, n_f, 6, n)."""
        return body_jacobians(self.model, q, bodies=[f.load_body for f in self.feet])

    def evaluate(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, contact: np.ndarray,
                 *, muscles: bool | None = None,
                 load_jacobian: np.ndarray | None = None,
                 copies: tuple[np.ndarray, np.ndarray] | None = None,
                 capacity: np.ndarray | None = None) -> SampleOutputs:
        """Outputs at F samples.

        Parameters
        ----------
        q, qd, qdd : ndarray, shape (F, n)
            Full state (locked and coupled coordinates completed).
        contact : ndarray of bool, shape (F, n_f)
            Feet down.
        muscles : bool, optional
            Compute muscle forces (default: when the criterion needs them).
        load_jacobian : ndarray, shape (F, n_f, 6, n), optional
            :meth:`load_jacobians` at ``q`` if known.
        copies : (base_of, is_base), optional
            Which rows are perturbed copies of which (see :meth:`muscle_state`).
        capacity : ndarray, shape (F, n_f), optional
            Each foot's capacity within the floor's limits
            (:func:`.floor.load_capacity`; default 1).
        """
        bodies, offsets, owner, masses, coms = self._points()
        ne_tau, root, R, o = self._dynamics(q, qd, qdd, copies)
        sole = np.einsum("fkij,kj->fki", R[:, bodies], offsets) + o[:, bodies]
        com = (np.einsum("fbij,bj,b->fi", R, coms, masses)
               + np.einsum("fbi,b->fi", o, masses)) / masses.sum()
        h = sole @ self.up
        near = h < self.floor + self.tolerance
        nf = len(self.feet)
        standing = self.supporting(contact, capacity)
        centroids = self.contact_centroids(sole)
        if self.zmp_sharing:
            centre = center_of_pressure(root, self.up, self.floor)[0]
            centre = np.where(np.isfinite(centre), centre, com)
        else:
            centre = com
        rel = centroids - centre[:, None, :]
        rel -= (rel @ self.up)[..., None] * self.up
        dist = np.linalg.norm(rel, axis=2)
        inv = np.where(contact, 1.0 / np.maximum(dist, 1e-9), 0.0)
        total_inv = inv.sum(axis=1, keepdims=True)
        weights = np.where(total_inv > 0, inv / np.where(total_inv > 0, total_inv, 1.0), 0.0)
        need = root
        foot_wrench = weights[..., None] * need[:, None, :]
        J = self.load_jacobians(q) if load_jacobian is None else load_jacobian
        tau = self._minus_feet(ne_tau, J, o, foot_wrench)
        total = foot_wrench.sum(axis=1)
        zmp, _ = center_of_pressure(total, self.up, self.floor)
        down = standing[:, owner] & near
        for k in range(nf):  # a foot down with no point near the floor: its lowest points
            cols = owner == k
            lost = standing[:, k] & ~down[:, cols].any(axis=1)
            if lost.any():
                hk = h[np.ix_(lost, cols)]
                sub = down[:, cols]
                sub[lost] = hk < hk.min(axis=1, keepdims=True) + self.tolerance
                down[:, cols] = sub
        out = SampleOutputs(tau, foot_wrench, zmp, total[:, 3:] @ self.up, sole, down)
        out.extra["weights"] = weights
        out.extra["com"] = com
        out.extra["qd"] = qd
        if self.uses_muscles if muscles is None else muscles:
            free = floor = None
            tau_m = tau
            both = contact.all(axis=1)
            if self.internal_wrench and both.any():
                if self.floor_limits:  # the feet's shares are unknowns: none given
                    floor = self._floor_columns(J, o, sole, centroids, contact, q, copies,
                                                capacity)
                    tau_m = np.where(both[:, None], ne_tau, tau)
                else:
                    free = self._internal_wrench(J, o, centroids, contact, q, copies)
            out.muscles = self.muscle_state(q, qd, tau_m, copies, free, floor)
            if floor is not None:
                # what chosen_split needs besides the wrenches: references, no work
                out.extra["newton_euler"] = (ne_tau, J, o)
                chosen = floor.foot_wrenches(out.muscles.floor_push, out.muscles.floor_free)
                out.extra["floor_wrench"] = np.where(both[:, None, None], chosen,
                                                     foot_wrench)
                out.extra["off_sole"] = np.where(
                    both[:, None], out.muscles.floor_free[:, list(OFF_SOLE_COLUMNS)], 0.0)
        return out

    @property
    def within_floor_limits(self) -> bool:
        """Whether two feet down share the ground reaction within the floor's limits: the
        option set, a muscle criterion and two feet (the torque criteria take the paper's
        fractions whatever the option)."""
        return self.floor_limits and self.uses_muscles and self.internal_wrench

    def capacity(self, times: np.ndarray, contact: np.ndarray) -> np.ndarray:
        """The feet's capacity (T, n_f) at ``times`` (T,) with ``contact`` (T, n_f)
        (:func:`.floor.load_capacity`, at this model's support phases' events)."""
        return load_capacity(times, contact, phases=self.phases)

    def supporting(self, contact: np.ndarray, capacity: np.ndarray | None = None
                   ) -> np.ndarray:
        """The feet down (F, n_f) that count in the support area: where the split is
        within the floor's limits (:attr:`within_floor_limits`), not a foot whose
        ``capacity`` (F, n_f) is below :data:`.floor.SUPPORT_CAPACITY` (at its foot-off or
        strike it carries nothing, so the ZMP must be over the other foot); otherwise
        every foot down (the paper's fractions load a foot to the instant it leaves)."""
        if not self.within_floor_limits or capacity is None:
            return contact
        return contact & (capacity > SUPPORT_CAPACITY)

    def _floor_columns(self, J, o, sole, centroids, contact, q, copies,
                       capacity=None) -> FloorColumns:
        """:func:`.floor.floor_columns` at every row, computed once for a base row and
        the copies (see :meth:`muscle_state`) in its posture."""
        both = contact.all(axis=1)
        loads = [f.load_body for f in self.feet]

        def at(rows):
            return floor_columns(J[rows], o[rows], loads, sole[rows], self._owner,
                                 self.centroid_weights(sole[rows] @ self.up),
                                 centroids[rows], self.up, self._horizontal, self.weight,
                                 both[rows], None if capacity is None else capacity[rows])

        if copies is None:
            return at(slice(None))
        own, shared, base = _posture_rows(q, contact, copies)
        part = at(own)
        arrays = []
        for a in (part.bounded, part.free, part.bounded_wrench, part.free_wrench):
            full = np.empty((q.shape[0],) + a.shape[1:])
            full[own] = a
            full[shared] = full[base]
            arrays.append(full)
        return FloorColumns(*arrays, part.point_foot, part.free_foot)

    def chosen_split(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                     contact: np.ndarray, capacity: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
        """The generalised forces (F, n) and each foot's ground wrench (F, n_f, 6) with
        the ground reaction shared as the muscle-force problem shares it (the floor's
        limits, :mod:`.floor`; the paper's fractions where one foot is down, or without
        the floor's limits), for the analysis of a synthesised motion (full state), with
        the feet's ``capacity`` (F, n_f) as :meth:`evaluate` takes it."""
        contact = np.asarray(contact, dtype=bool)
        chosen = self.within_floor_limits and contact.all(axis=1).any()
        out = self.evaluate(q, qd, qdd, contact, muscles=chosen, capacity=capacity)
        if not chosen:
            return out.tau, out.foot_wrench
        wrench = out.extra["floor_wrench"]
        ne_tau, J, o = out.extra["newton_euler"]
        return self._minus_feet(ne_tau, J, o, wrench), wrench

    def _minus_feet(self, tau_free: np.ndarray, J: np.ndarray, o: np.ndarray,
                    wrench: np.ndarray) -> np.ndarray:
        """``tau_free - sum_k J_k' w_k`` (F, n): the generalised forces with the feet's
        ground wrenches ``wrench`` (F, n_f, 6; about the origin) applied at their load
        bodies (Jacobians ``J`` (F, n_f, 6, n), body origins ``o`` (F, nb, 3))."""
        tau = tau_free.copy()
        for k, foot in enumerate(self.feet):
            w = wrench[:, k]
            n_body = w[:, :3] - np.cross(o[:, foot.load_body], w[:, 3:])
            tau -= (np.einsum("fin,fi->fn", J[:, k, :3], n_body)
                    + np.einsum("fin,fi->fn", J[:, k, 3:], w[:, 3:]))
        return tau

    def _dynamics(self, q, qd, qdd, copies):
        """Newton-Euler's generalised forces, root wrench, body rotations and origins
        (F, n), (F, 6), (F, nb, 3, 3), (F, nb, 3). Copies (see :meth:`muscle_state`) that
        differ from their base row in the accelerations alone take the base row's poses
        and ``tau + M d``, ``root + W d`` for the difference ``d``
        (:func:`~musclemotion.core.dynamics.acceleration_response`): both are linear in
        the accelerations, so this is the Newton-Euler result but for rounding."""
        if copies is None:
            ne = newton_euler(self.model, q, qd, qdd)
            return ne.tau, ne.root_wrench, ne.body_rotation, ne.body_origin
        base_of, is_base = copies
        same = ~is_base & (q == q[base_of]).all(axis=1) & (qd == qd[base_of]).all(axis=1)
        lin = np.flatnonzero(same)
        rest = np.flatnonzero(~same)
        ne = newton_euler(self.model, q[rest], qd[rest], qdd[rest])
        F, n = q.shape
        tau = np.empty((F, n))
        root = np.empty((F, 6))
        R = np.empty((F,) + ne.body_rotation.shape[1:])
        o = np.empty((F,) + ne.body_origin.shape[1:])
        tau[rest], root[rest] = ne.tau, ne.root_wrench
        R[rest], o[rest] = ne.body_rotation, ne.body_origin
        if lin.size:
            B = np.flatnonzero(is_base)  # every base row is among ``rest``
            M, W = acceleration_response(self.model, q[B])
            at = np.empty(F, dtype=int)
            at[B] = np.arange(B.size)
            k = at[base_of[lin]]
            b = base_of[lin]
            d = qdd[lin] - qdd[b]
            tau[lin] = tau[b] + np.matmul(M[k], d[..., None])[..., 0]
            root[lin] = root[b] + np.matmul(W[k], d[..., None])[..., 0]
            R[lin], o[lin] = R[b], o[b]
        return tau, root, R, o

    def internal_wrench_columns(self, J: np.ndarray, o: np.ndarray, centroids: np.ndarray,
                                contact: np.ndarray) -> np.ndarray:
        """What the internal wrench between two feet down asks of the joints (F, n, 6).

        In double support the ground reaction's split between the feet is a closed chain's
        indeterminacy: the paper's rule fixes it, each foot taking a fraction of the whole
        wrench. On top of that split the feet may exert on each other, through the ground,
        a horizontal force pair (equal and opposite, at their contact centroids), a moment
        pair, and a vertical force pair (at the point midway between the centroids, so
        that it makes no couple): none changes the whole reaction or its ZMP; the vertical
        pair moves load from one foot to the other. The muscle-force problem chooses them
        with the forces (:func:`.forces.smooth_forces`' free unknowns), each costing
        ``(f / F_u)^2`` and ``(m / M_u)^2``, :data:`INTERNAL_FORCE_UNIT` and
        :data:`INTERNAL_MOMENT_UNIT` times body weight: a unit costs what one muscle at full
        activation costs -- our choice, standing in for the floor's limits (a foot only
        pushes, its centre of pressure stays on its sole), so that the muscles, not a fixed
        rule, decide how the legs share the load. A horizontal force pair lets a wide
        stance's legs push apart along themselves; a moment pair moves each foot's centre
        of pressure from the ZMP onto its own sole; the vertical pair unloads a foot about
        to leave (with the paper's fractions the trailing foot still carries 41 % of the
        weight 0.1 s before it leaves the ground).

        Columns: the force pair along the two horizontal axes, the moment pair about x, y
        and z, in ground, then the vertical force pair; zero where a foot is up.
        """
        F = J.shape[0]
        weight = self.weight
        unit = np.zeros((INTERNAL_COLUMNS, 6))  # [moment about the origin; force] per unit
        unit[:2, 3:] = INTERNAL_FORCE_UNIT * weight * self._horizontal
        unit[2:5, :3] = INTERNAL_MOMENT_UNIT * weight * np.eye(3)
        unit[5, 3:] = INTERNAL_FORCE_UNIT * weight * self.up
        middle = centroids.mean(axis=1)
        cols = np.zeros((F, J.shape[-1], INTERNAL_COLUMNS))
        both = contact.all(axis=1)
        for k, sign in ((0, 1.0), (1, -1.0)):
            w = sign * np.broadcast_to(unit, (F, INTERNAL_COLUMNS, 6)).copy()
            w[:, :2, :3] = np.cross(centroids[:, k, None, :], w[:, :2, 3:])
            w[:, 5, :3] = np.cross(middle, w[:, 5, 3:])
            n_origin = w[..., :3] - np.cross(o[:, self.feet[k].load_body, None, :], w[..., 3:])
            # the muscles supply what the wrench on the foot takes off: + J' w
            cols += (np.einsum("fin,fji->fnj", J[:, k, :3], n_origin)
                     + np.einsum("fin,fji->fnj", J[:, k, 3:], w[..., 3:]))
        return np.where(both[:, None, None], cols, 0.0)

    def _internal_wrench(self, J, o, centroids, contact, q, copies) -> np.ndarray:
        """:meth:`internal_wrench_columns`, computed once for a base row and the copies
        (see :meth:`muscle_state`) in its posture (a perturbed rate or acceleration)."""
        if copies is None:
            return self.internal_wrench_columns(J, o, centroids, contact)
        own, shared, base = _posture_rows(q, contact, copies)
        cols = np.empty((q.shape[0], J.shape[-1], INTERNAL_COLUMNS))
        cols[own] = self.internal_wrench_columns(J[own], o[own], centroids[own], contact[own])
        cols[shared] = cols[base]
        return cols

    def internal_wrench_actuators(self, q: np.ndarray, contact: np.ndarray):
        """The internal wrench of :meth:`internal_wrench_columns` at the postures ``q``
        (F, n) as actuators for :func:`musclemotion.core.static_opt.muscle_forces`, on
        the coordinates the muscles act on (so that the analysis of a synthesised motion
        shares its load between the feet as the optimiser did), or None where the model
        or the feet have none."""
        from ..static_opt import ActuatorColumns

        if not (self.internal_wrench and self.uses_muscles) or self.floor_limits:
            return None  # with the floor's limits the split itself is given: chosen_split
        contact = np.asarray(contact, dtype=bool)
        if not contact.all(axis=1).any():
            return None
        X = body_transforms(self.model, q)
        o = X[..., :3, 3]
        bodies, offsets, _, _, _ = self._points()
        sole = np.einsum("fkij,kj->fki", X[:, bodies, :3, :3], offsets) + o[:, bodies]
        cols = self.internal_wrench_columns(self.load_jacobians(q), o,
                                            self.contact_centroids(sole), contact)
        cols[:, ~self.actuated] = 0.0
        names = tuple(f"internal_{a}" for a in ("force_1", "force_2", "moment_x",
                                                "moment_y", "moment_z", "force_vertical"))
        K = len(names)
        return ActuatorColumns(names, ("internal",) * K, cols.transpose(0, 2, 1),
                               np.ones(K), np.full(K, -np.inf), np.full(K, np.inf))

    def muscle_state(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray,
                     copies: tuple[np.ndarray, np.ndarray] | None = None,
                     free: np.ndarray | None = None,
                     floor: FloorColumns | None = None) -> MuscleOutputs:
        """Passive forces, the uncapped ``sum (f_con/A)^2`` forces, activations.

        Parameters
        ----------
        q, qd, tau : ndarray, shape (F, n)
        copies : (base_of (F,) int, is_base (F,) bool), optional
            Rows that are perturbed copies of base rows (finite differences): their
            muscle geometry is the base row's except for the muscles crossing a
            coordinate whose value differs, their passive forces the base's to first order
            in the length change (``f_pass + k dL``, ``k`` by a forward difference at the
            base), and their contractile forces one Newton step of the force problem's
            dual from the base row's solution (:func:`.forces.linearised_forces`) --
            all exact to first order in the perturbation, so the
            differences are the derivatives. Rows of one geometry (a base row and its
            copies whose geometry is the base's) share their lengths, moment arms and
            passive forces: those are computed once per geometry.
        free : ndarray, shape (F, n, r), optional
            Generalised forces per unit of unknowns the force problem may choose besides
            the forces, at unit cost each (:meth:`internal_wrench_columns`).
        floor : FloorColumns, optional
            The floor's unknowns (:mod:`.floor`): the force problem then also meets the
            root coordinates' rows (in body weights), where ``tau`` must be the
            generalised forces with no ground reaction given to two feet down.
        """
        mp = self.muscle_params
        cols = self.columns
        p = cols.size
        rows_c = np.flatnonzero(self.actuated)
        extra = 0 if floor is None else self._roots.size
        fr = bd = None
        if floor is not None:  # the root rows after the muscles', in body weights
            rows_x = np.concatenate([rows_c, self._roots])
            unit = np.ones(rows_x.size)
            unit[rows_c.size:] = 1.0 / self.weight
            tau_x = tau[:, rows_x] * unit
            fr = floor.free[:, rows_x] * unit[:, None]
            bd = floor.bounded[:, rows_x] * unit[:, None]
        else:
            tau_x = tau[:, rows_c]
            if free is not None:
                fr = free[:, rows_c]
        floor_free = None
        if copies is None:
            geo = muscle_geometry(self.model, q, table=self._table())
            L, R = geo.length, geo.moment_arm
            passive = mm.passive_force(mp, L)
            A, bp = self._so_parts(R, passive, rows_c)
            A, bp = _with_rows(A, bp, extra)
            z, lam = smooth_forces(A, tau_x - bp, free=fr, bounded=bd)
            if floor is not None:
                floor_free = free_values(A, fr, lam)
            gi = np.arange(q.shape[0])
        else:
            base_of, is_base = copies
            B = np.flatnonzero(is_base)
            C = np.flatnonzero(~is_base)
            bi = np.empty(q.shape[0], dtype=int)
            bi[B] = np.arange(B.size)
            bi = bi[base_of]
            # geometry rows: the base rows, then the copies whose geometry differs
            L_b, R_b, rows_g, L_g, R_g = self._update_geometry(q, B, bi, ~is_base)
            gi = bi.copy()
            gi[rows_g] = B.size + np.arange(rows_g.size)
            of_g = np.concatenate([np.arange(B.size), bi[rows_g]])  # base of each
            L_all = np.concatenate([L_b, L_g])
            R_all = np.concatenate([R_b, R_g])
            both = mm.passive_force(mp, np.concatenate([L_b, L_b + _PASSIVE_STEP]))
            pb, k = both[:B.size], (both[B.size:] - both[:B.size]) / _PASSIVE_STEP
            passive_g = pb[of_g] + k[of_g] * (L_all - L_b[of_g])
            A_g, bp_g = self._so_parts(R_all, passive_g, rows_c)
            A_g, bp_g = _with_rows(A_g, bp_g, extra)
            b = tau_x - bp_g[gi]
            z = np.empty((q.shape[0], p + (0 if bd is None else bd.shape[2])))
            z[B], lam, H = smooth_forces(A_g[:B.size], b[B],
                                         free=None if fr is None else fr[B],
                                         bounded=None if bd is None else bd[B],
                                         hessian=True)
            lam_all = np.empty((q.shape[0], lam.shape[1]))
            lam_all[B] = lam
            if C.size:  # one Newton step from the base row's solution: exact to first order
                z[C], lam_all[C] = linearised_forces(
                    A_g, b[C], lam[bi[C]], H, rows=gi[C], free=None if fr is None else fr[C],
                    bounded=None if bd is None else bd[C], of=bi[C], with_multipliers=True)
            if floor is not None:
                floor_free = free_values(A_g, fr, lam_all, rows=gi)
            L, R, passive = L_all[gi], R_all, passive_g[gi]
        floor_push = z[:, p:] if floor is not None else None
        z = z[:, :p]
        active = z > 0.0
        force = passive + z * cols
        # v = -R qd over the coordinates some moment arm is not zero for
        moving = np.flatnonzero(np.any(R != 0.0, axis=(0, 1)))
        v = -np.einsum("fmk,fk->fm", R[:, :, moving][gi], qd[:, moving])
        if copies is None:
            a = self.activations(force, L, v)
        else:
            a = self._copied_activations(force, L, v, B, bi, gi == bi)
        return MuscleOutputs(force, a, L, v, R, gi, passive, active, floor_push, floor_free)

    def _copied_activations(self, force, L, v, B, bi, same) -> np.ndarray:
        """:meth:`activations` (F, M) where the copies whose geometry is their base
        row's (``same`` (F,); the base rows ``B`` (T,), ``bi`` each row's base's place
        among them) take the base's plus its derivatives in the force and the
        lengthening speed times their changes, the derivatives by one-sided differences
        at the base rows on the side each copy moved to (:data:`_ACTIVATION_STEP`; each
        muscle's activation depends on its own force and speed alone, so one step of all
        muscles at once): four rows per sample instead of one per such copy, exact to
        first order as the forward differences of the exact activations are, across
        the activations' kinks too."""
        same = same.copy()
        same[B] = False
        own = np.flatnonzero(~same)
        rows = np.flatnonzero(same)
        if rows.size == 0:
            return self.activations(force, L, v)
        bases = np.unique(bi[rows])
        b = B[bases]
        hf = _ACTIVATION_STEP * self.muscle_params.max_isometric_force  # N
        hv = _ACTIVATION_STEP * (1.0 + np.abs(v[b]))  # m/s
        f5 = np.concatenate([force[own], force[b] + hf, force[b] - hf, force[b], force[b]])
        v5 = np.concatenate([v[own], v[b], v[b], v[b] + hv, v[b] - hv])
        L5 = np.concatenate([L[own], np.tile(L[b], (4, 1))])
        a5 = self.activations(f5, L5, v5)
        a = np.empty_like(force)
        a[own] = a5[:own.size]
        # one-sided slopes (T, 4, M): up and down the force, up and down the speed, each
        # copy taking the side it moved to (the activations have kinks: at zero speed
        # the force-velocity curve changes branch, at zero active force the clip)
        steps = np.stack([np.broadcast_to(hf, hv.shape), -np.broadcast_to(hf, hv.shape),
                          hv, -hv])  # (4, B', M)
        slopes = np.zeros((B.size, 4, force.shape[1]))
        slopes[bases] = ((a5[own.size:].reshape(4, bases.size, -1) - a[b][None])
                         / steps).transpose(1, 0, 2)
        k = bi[rows]
        base = B[k]
        df, dv = force[rows] - force[base], v[rows] - v[base]
        sf = np.where(df >= 0.0, slopes[k, 0], slopes[k, 1])
        sv = np.where(dv >= 0.0, slopes[k, 2], slopes[k, 3])
        a[rows] = a[base] + sf * df + sv * dv
        return a

    def activations(self, force: np.ndarray, L: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Activations from tendon forces, smooth everywhere (F, M):
        :func:`musclemotion.core.muscle_mechanics.smooth_activation` (the Hill inverse
        with the capacity floor, and the tendon stretched no further than by the force
        full activation can make). Measured 2026-12-24 on the paper's child (PCSA a tenth)
        walking the captured half cycle: without that limit a gastrocnemius asked for
        5.6 f0 stretched its tendon through the extrapolated curve until ``f_l`` fell to
        0.16 (activation 35 instead of 7.6), the criterion of the motion was 901 s
        instead of 576 s, and BFGS stopped after 5 iterations on a loss of precision."""
        return mm.smooth_activation(self.muscle_params, force, L, v, floor=_CAPACITY_FLOOR)

    def _table(self):
        """The path table of every muscle (built once)."""
        if not hasattr(self, "_path_table"):
            from ..muscle_geometry import path_table

            self._path_table = path_table(self.model)
        return self._path_table

    def _so_parts(self, R, passive, rows):
        """The force problem's matrix (G, m, p) and the passive forces' moments (G, m)
        for each geometry, on the actuated coordinates ``rows``."""
        Ra = np.ascontiguousarray(R[:, :, rows])  # (G, p, m)
        A = Ra.transpose(0, 2, 1) * self.columns[None, None, :]
        return A, np.matmul(passive[:, None, :], Ra)[:, 0]

    def _update_geometry(self, q, B, base_row, candidates):
        """The geometry of the base rows ``B`` (lengths (T, M), moment arms (T, M, n)),
        the other rows whose geometry differs from their base row's (the candidates
        with a coordinate some muscle crosses changed) and theirs (G, M), (G, M, n): the
        base row's, recomputed for the muscles crossing a changed coordinate. Rows with
        the same changed coordinates are computed together, and such patterns (the base
        rows, with every muscle, among them) share a call where one call costs less
        than two (:func:`_call_groups`)."""
        if not hasattr(self, "_crossing"):
            from ..muscle_geometry import crossed_coordinates

            cross = np.zeros((len(self.model.muscles), self.model.n_coordinates), dtype=bool)
            for i, muscle in enumerate(self.model.muscles):
                cross[i, list(crossed_coordinates(self.model, muscle))] = True
            self._crossing = cross
            self._tables: dict = {}
        changed = (q != q[B][base_row]) & candidates[:, None]
        relevant = changed & self._crossing.any(axis=0)[None, :]
        rows = np.flatnonzero(relevant.any(axis=1))
        every = np.arange(len(self.model.muscles))
        # pattern 0: the base rows, every muscle; then the copies' patterns
        frames, members = [B], [every]
        if rows.size:
            patterns, inverse = np.unique(relevant[rows], axis=0, return_inverse=True)
            inverse = inverse.ravel()
            for k, pattern in enumerate(patterns):
                frames.append(rows[inverse == k])
                members.append(np.flatnonzero(self._crossing[:, pattern].any(axis=1)))
        results = {}
        for group in _call_groups([f.size for f in frames], members):
            muscles = np.unique(np.concatenate([members[k] for k in group]))
            geo = muscle_geometry(self.model, q[np.concatenate([frames[k] for k in group])],
                                  table=self._path_table_of(muscles))
            at = 0
            for k in group:
                span = slice(at, at + frames[k].size)
                at += frames[k].size
                if members[k].size == muscles.size:  # the call's muscles: no gather
                    results[k] = (geo.length[span], geo.moment_arm[span])
                else:
                    cols = np.searchsorted(muscles, members[k])
                    results[k] = (geo.length[span][:, cols], geo.moment_arm[span][:, cols])
        L_b, R_b = results[0]
        L = np.empty((rows.size,) + L_b.shape[1:])
        R = np.empty((rows.size,) + R_b.shape[1:])
        position = np.empty(q.shape[0], dtype=int)
        position[rows] = np.arange(rows.size)
        for k in range(1, len(frames)):  # each row only its own pattern's muscles
            at = position[frames[k]]
            if members[k].size == every.size:
                L[at], R[at] = results[k]
                continue
            L[at], R[at] = L_b[base_row[frames[k]]], R_b[base_row[frames[k]]]
            L[np.ix_(at, members[k])], R[np.ix_(at, members[k])] = results[k]
        return L_b, R_b, rows, L, R

    def _path_table_of(self, muscles: np.ndarray):
        """The path table of ``muscles`` (sorted indices), built once."""
        if muscles.size == len(self.model.muscles):
            return self._table()
        key = tuple(muscles)
        if key not in self._tables:
            from ..muscle_geometry import path_table

            self._tables[key] = path_table(self.model, list(muscles))
        return self._tables[key]

    # ------------------------------------------------------------------ integrands
    def integrand(self, out: SampleOutputs) -> np.ndarray:
        """The criterion's ``L`` at each sample (zero for torque change)."""
        if self.criterion == "torque":
            return np.sum(out.tau[:, self.joints] ** 2, axis=1)
        if self.criterion == "torque-change":
            return np.zeros(out.tau.shape[0])
        m = out.muscles
        reserve = out.tau[:, self.reserves]
        if self.criterion == "muscle-work":
            p = np.concatenate([m.tendon_force * m.lengthening_speed,
                                reserve * out.extra["qd"][:, self.reserves]], axis=1)
            return np.sum(np.sqrt(p * p + WORK_SMOOTHING**2) - WORK_SMOOTHING, axis=1)
        a = m.activation
        return (np.sum(a * a + ACTIVATION_PENALTY * _excess(a), axis=1)
                + np.sum((reserve / RESERVE_OPTIMAL_TORQUE) ** 2, axis=1)
                + np.sum(self._off_sole(out) ** 2, axis=1))

    def residuals(self, out: SampleOutputs) -> np.ndarray:
        """``r`` with ``integrand = sum r^2`` (F, K), for a Gauss-Newton Hessian: the joint
        torques (torque, torque change), or the activations and their penalised
        excursions (muscle action)."""
        if self.criterion in ("torque", "torque-change"):
            return out.tau[:, self.joints]
        a = out.muscles.activation
        w = np.sqrt(ACTIVATION_PENALTY)
        return np.concatenate([a, w * np.sqrt(_excess(a)),
                               out.tau[:, self.reserves] / RESERVE_OPTIMAL_TORQUE,
                               self._off_sole(out)], axis=1)

    def _off_sole(self, out: SampleOutputs) -> np.ndarray:
        """The floor's moments off the sole points (F, 4), in units of
        :data:`.floor.OFF_SOLE_MOMENT_UNIT`: what the floor cannot do, so the criterion
        pays for it as for a muscle (zero where one foot is down; (F, 0) without the
        floor's limits, so that the residuals are as they were)."""
        off = out.extra.get("off_sole")
        if off is None or not self.floor_limits:
            return np.zeros((out.tau.shape[0], 0))
        return off

    def penalty(self, q: np.ndarray, out: SampleOutputs, residual: np.ndarray,
                contact: np.ndarray | None = None) -> np.ndarray:
        """Floor, joint-range and closed-chain penalties at each sample (see the module
        docstring), per unit time. With ``contact`` (F, n_f), the sole points on the contact
        body of a foot down are left out of the floor penalty: their pose is prescribed."""
        w = self.penalties
        depth = np.clip(self.penalty_floor - out.sole @ self.up, 0.0, None)
        if contact is not None:
            depth = np.where(contact[:, self._owner] & self._on_contact_body, 0.0, depth)
        qj = q[:, self.joints]
        excess = (np.clip(qj - self.range_hi, 0.0, None) + np.clip(self.range_lo - qj, 0.0,
                                                                     None)) / self.range_unit
        weight = self.weight
        pull = np.clip(w.min_push - out.vertical_force / weight, 0.0, None)
        return (w.floor * np.sum(depth**2, axis=1) + w.joint_range * np.sum(excess**2, axis=1)
                + w.closed_chain * residual**2 + w.push * pull**2)


#: What one muscle_geometry call costs besides its work, in muscle-frames of work
#: (measured on the 94-muscle body: 1.6 ms a call, 1.1 us a muscle and frame).
_GEOMETRY_CALL = 1500


def _call_groups(rows: list[int], muscles: list[np.ndarray]) -> list[list[int]]:
    """Patterns of changed coordinates (``rows[k]`` copies needing the muscles
    ``muscles[k]``) grouped into muscle_geometry calls: two groups merge while one call
    on the union of their muscles costs less than two calls (:data:`_GEOMETRY_CALL`)."""
    groups = [([k], rows[k], set(m.tolist())) for k, m in enumerate(muscles)]

    def cost(r, m):
        return _GEOMETRY_CALL + r * len(m)

    while len(groups) > 1:
        best, pair = 0.0, None
        for i in range(len(groups)):
            for j in range(i + 1, len(groups)):
                (_, ri, mi), (_, rj, mj) = groups[i], groups[j]
                gain = cost(ri, mi) + cost(rj, mj) - cost(ri + rj, mi | mj)
                if gain > best:
                    best, pair = gain, (i, j)
        if pair is None:
            break
        i, j = pair
        merged = (groups[i][0] + groups[j][0], groups[i][1] + groups[j][1],
                  groups[i][2] | groups[j][2])
        groups = [g for k, g in enumerate(groups) if k not in pair] + [merged]
    return [g[0] for g in groups]


def _posture_rows(q: np.ndarray, contact: np.ndarray, copies) -> tuple:
    """Rows to compute (``own``) and rows that take their base row's result (``shared``,
    copies in their base row's posture and contact, a perturbed rate or acceleration),
    with those base rows (``base``), for quantities of the posture alone."""
    base_of, is_base = copies
    same = (~is_base & (q == q[base_of]).all(axis=1)
            & (contact == contact[base_of]).all(axis=1))
    shared = np.flatnonzero(same)
    return np.flatnonzero(~same), shared, base_of[shared]


def _with_rows(A: np.ndarray, bp: np.ndarray, extra: int) -> tuple:
    """The force problem's matrix (G, m, p) and passive moments (G, m) with ``extra`` rows
    of zeros after (the root coordinates' rows, which no muscle acts on)."""
    if not extra:
        return A, bp
    G, _, p = A.shape
    return (np.concatenate([A, np.zeros((G, extra, p))], axis=1),
            np.concatenate([bp, np.zeros((G, extra))], axis=1))


def _excess(a: np.ndarray) -> np.ndarray:
    """The penalty shape of activations above 1: ``e^2`` up to ``e = 1``, then ``2 e - 1``."""
    e = np.clip(np.asarray(a) - 1.0, 0.0, None)
    return np.where(e < 1.0, e * e, 2.0 * e - 1.0)
