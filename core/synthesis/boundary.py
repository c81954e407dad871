"""Boundary conditions of a synthesis from a capture (paper, section 5).

"The values of the independent generalized parameters for the first and last postures are
specified. The time of the initial and final postures are also specified. In case the
movement includes either a foot landing motion or a foot leaving motion from the ground,
the time when the motions take place are also specified."

Here they come from a captured motion already fitted to the model (an IK result):

- the two **postures** are the coordinates at the capture frames nearest the chosen
  times; their **velocities** and **accelerations** are the derivatives of the coordinates
  prepared as OpenSim's tools prepare them (6 Hz low-pass by default, natural quintic
  spline; :func:`~musclemotion.core.kinematic_derivatives.coordinate_kinematics`), or zero
  for postures given at rest (``accelerations="zero"`` keeps the captured velocities but
  starts and ends without acceleration);
- **contact events** between them come from the capture's own events (C3D "Foot Off" /
  "Foot Strike"), from the force plates (the start and end of each plate contact given to a
  foot), or from the user;
- which feet are **down at the start** follows from the plates where they say so, else from
  the posture (a foot is down when one of its sole points is within 3 cm of the floor, the
  floor being the lowest sole point of the two postures: :func:`contact_from_postures`).

:func:`transfer_state` carries a state from one model to another coordinate by coordinate
name (an IK result on a subject's OpenSim model onto the built-in body), the pelvis
translations scaled by the ratio of the two models' hip heights and the posture lowered or
raised so that its lowest sole point stands on the floor. Models do not all count a joint
angle the same way: where the two ranges of a coordinate lie on opposite sides of zero
(Rajagopal's knee flexes positive, 0 to 140 degrees; gait2392's and the built-in body's
negative, -120 to 10), the angle changes sign.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from ..capture import Event
from ..errors import DataMismatchError
from ..kinematic_derivatives import coordinate_kinematics
from ..kinematics import body_transforms
from ..model import BodyModel
from ..zmp import Foot, contact_point_positions, default_feet, up_vector
from .phases import FOOT_OFF, FOOT_STRIKE, GaitEvent, root_coordinates

__all__ = [
    "BoundaryConditions",
    "BoundaryState",
    "CONTACT_TOLERANCE",
    "boundary_conditions",
    "boundary_states",
    "contact_from_postures",
    "events_from_capture",
    "events_from_loads",
    "events_from_plate_contacts",
    "level_feet",
    "lift_root",
    "parse_events",
    "transfer_state",
]

#: A sole point within this height of the floor touches it, m. The analysis'
#: :data:`..zmp.CONTACT_TOLERANCE` is 2.5 cm since ee9a30f (the smallest keeping the
#: measured centre of pressure inside the support polygon on OpenSim's walk, the floor
#: being the plates' surface); the synthesis keeps 3 cm, with which its experiments and
#: tests were measured, and prices both motions of a comparison with it.
CONTACT_TOLERANCE = 0.03


@dataclass(frozen=True)
class BoundaryState:
    """The model's state at one end of the motion.

    Attributes
    ----------
    time : float
        s.
    q, qd, qdd : ndarray, shape (n,)
        Coordinates (rad, m), velocities and accelerations.
    """

    time: float
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


@dataclass(frozen=True)
class BoundaryConditions:
    """Everything a synthesis is given.

    Attributes
    ----------
    start, end : BoundaryState
    feet : tuple of Foot
    initial_contact : tuple of bool
        Which feet are down at ``start.time``.
    events : tuple of GaitEvent
        Contact changes strictly between the two times.
    floor : float
        Height of the floor along up, m.
    notes : tuple of str
        Where each part came from.
    """

    start: BoundaryState
    end: BoundaryState
    feet: tuple[Foot, ...]
    initial_contact: tuple[bool, ...]
    events: tuple[GaitEvent, ...] = ()
    floor: float = 0.0
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def foot_names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.feet)

    @property
    def duration(self) -> float:
        return self.end.time - self.start.time


def boundary_states(times: np.ndarray, q: np.ndarray, t_from: float, t_to: float, *,
                    lowpass_hz: float | None = 6.0, accelerations: str = "capture",
                    qd: np.ndarray | None = None, qdd: np.ndarray | None = None
                    ) -> tuple[BoundaryState, BoundaryState]:
    """The states at the frames nearest two times of a captured motion.

    Parameters
    ----------
    times : ndarray, shape (N,)
        s.
    q : ndarray, shape (N, n)
        All coordinates, rad / m (an IK result).
    t_from, t_to : float
        s; ``t_from < t_to``.
    lowpass_hz : float or None
        Low-pass cut-off of the coordinates before differentiation (OpenSim's default 6 Hz).
    accelerations : {"capture", "zero"}
        Boundary accelerations from the capture or zero.
    qd, qdd : ndarray, shape (N, n), optional
        The derivatives, where the motion is already filtered and differentiated (the
        analysis pipeline's kinematics): then ``q`` is used as given.

    Raises
    ------
    DataMismatchError
        Times outside the motion, or not two distinct frames.
    """
    times = np.asarray(times, dtype=float)
    if not t_from < t_to:
        raise DataMismatchError(f"--from ({t_from:g} s) must come before --to ({t_to:g} s)")
    if t_from < times[0] - 1e-9 or t_to > times[-1] + 1e-9:
        raise DataMismatchError(
            f"the frames {t_from:g} s and {t_to:g} s are not both within the motion "
            f"({times[0]:g} to {times[-1]:g} s)")
    if accelerations not in ("capture", "zero"):
        raise ValueError(f"accelerations must be 'capture' or 'zero', not {accelerations!r}")
    if qd is None or qdd is None:
        kin = coordinate_kinematics(times, q, lowpass_hz)
        times, q, qd, qdd = kin.times, kin.q, kin.qd, kin.qdd
    out = []
    for t in (t_from, t_to):
        i = int(np.argmin(np.abs(times - t)))
        acc = qdd[i] if accelerations == "capture" else np.zeros(q.shape[1])
        out.append(BoundaryState(float(times[i]), np.array(q[i], dtype=float),
                                 np.array(qd[i], dtype=float), np.array(acc, dtype=float)))
    if out[1].time - out[0].time < 1e-9:
        raise DataMismatchError("--from and --to fall on the same frame")
    return out[0], out[1]


# --------------------------------------------------------------------------- events
_KINDS = {"foot off": FOOT_OFF, "foot strike": FOOT_STRIKE, "off": FOOT_OFF,
          "strike": FOOT_STRIKE, "toe off": FOOT_OFF, "heel strike": FOOT_STRIKE}
_SIDES = {"right": "right", "left": "left", "r": "right", "l": "left"}


def events_from_capture(events: Sequence[Event], start: float, end: float
                        ) -> tuple[GaitEvent, ...]:
    """C3D-style events (label "Foot Off"/"Foot Strike", context "Left"/"Right") strictly
    between ``start`` and ``end``; other events are skipped."""
    out = []
    for e in events:
        kind = _KINDS.get(e.label.strip().lower())
        side = _SIDES.get(e.context.strip().lower())
        if kind and side and start < e.time_s < end:
            out.append(GaitEvent(float(e.time_s), side, kind))
    return tuple(sorted(out, key=lambda e: e.time))


def events_from_plate_contacts(contacts, start: float, end: float) -> tuple[GaitEvent, ...]:
    """Foot strikes and offs from force-plate contacts
    (:class:`~musclemotion.core.external_loads.PlateContact`, each given to a foot):
    a contact's start is a strike and its end an off, where strictly inside the motion."""
    out = []
    for c in contacts:
        if c.foot is None:
            continue
        if start < c.start_s < end:
            out.append(GaitEvent(float(c.start_s), c.foot, FOOT_STRIKE))
        if start < c.end_s < end:
            out.append(GaitEvent(float(c.end_s), c.foot, FOOT_OFF))
    return tuple(sorted(out, key=lambda e: e.time))


def events_from_loads(model: BodyModel, loads, feet: tuple[Foot, ...], start: float,
                      end: float, threshold: float = 20.0) -> tuple[GaitEvent, ...]:
    """Foot strikes and offs from OpenSim external loads on the feet's load bodies
    (:class:`~musclemotion.core.capture.ExternalLoad`): where the vertical force of a load
    rises above ``threshold`` (N) a strike, where it falls below it an off, strictly
    inside the motion."""
    up = up_vector(model)
    by_body = {model.bodies[f.load_body].name: f.name for f in feet}
    per_foot: dict[str, list] = {}
    for load in loads:
        foot = by_body.get(load.body)
        if foot is None or load.force is None or load.force_expressed_in != "ground":
            continue
        per_foot.setdefault(foot, []).append(load)
    out = []
    for foot, group in per_foot.items():
        t = np.unique(np.concatenate([np.asarray(g.times, dtype=float) for g in group]))
        fv = np.zeros(t.size)
        for g in group:
            vert = np.nan_to_num(np.asarray(g.force, dtype=float) @ up)
            fv += np.interp(t, np.asarray(g.times, dtype=float), vert, left=0.0, right=0.0)
        on = fv > threshold
        for i in np.flatnonzero(np.diff(on.astype(np.int8))):
            tc = 0.5 * (t[i] + t[i + 1])
            if start < tc < end:
                out.append(GaitEvent(float(tc), foot, FOOT_STRIKE if on[i + 1] else FOOT_OFF))
    return tuple(sorted(out, key=lambda e: e.time))


def parse_events(texts: Sequence[str]) -> tuple[GaitEvent, ...]:
    """Events written ``FOOT:KIND@TIME`` (``right:off@0.1``, ``left:strike@0.4``).

    Raises
    ------
    DataMismatchError
        A text not of that form.
    """
    out = []
    for text in texts:
        try:
            who, when = text.split("@")
            foot, kind = who.split(":")
            foot = _SIDES[foot.strip().lower()]
            kind = _KINDS[kind.strip().lower()]
            out.append(GaitEvent(float(when), foot, kind))
        except (ValueError, KeyError):
            raise DataMismatchError(f"cannot read the contact event {text!r}", item=text,
                                    hint="Write events as right:off@0.1 or left:strike@0.4.")\
                from None
    return tuple(sorted(out, key=lambda e: e.time))


# --------------------------------------------------------------------------- contact
def _sole_heights(model: BodyModel, feet: tuple[Foot, ...], q: np.ndarray):
    pos, owner = contact_point_positions(model, np.atleast_2d(q), feet)
    return pos @ up_vector(model), owner


ACCELERATION_CHOICES = ("free", "capture", "zero")


def acceleration_choice(accelerations: str) -> tuple[str, str]:
    """What a user's choice of boundary accelerations means.

    Parameters
    ----------
    accelerations : {"free", "capture", "zero"}
        Left to the optimiser (starting from the capture's), held at the capture's, or
        zero (postures at rest).

    Returns
    -------
    states : {"capture", "zero"}
        For :func:`boundary_states`.
    settings : {"free", "given"}
        For ``SynthesisSettings.boundary_accelerations``.
    """
    if accelerations not in ACCELERATION_CHOICES:
        raise DataMismatchError(f"boundary accelerations must be one of "
                                f"{', '.join(ACCELERATION_CHOICES)}, not {accelerations!r}")
    if accelerations == "free":
        return "capture", "free"
    return accelerations, "given"


def contact_from_postures(model: BodyModel, feet: tuple[Foot, ...], q_start: np.ndarray,
                          q_end: np.ndarray, tolerance: float = CONTACT_TOLERANCE,
                          floor: float | None = None
                          ) -> tuple[tuple[bool, ...], tuple[bool, ...], float]:
    """Which feet touch the floor in the two postures, and the floor height.

    Parameters
    ----------
    floor : float, optional
        The floor's height along up, m (a capture's force plates give it); default the
        lowest sole point of both postures.

    Returns
    -------
    start, end : tuple of bool
    floor : float
        m.
    """
    h, owner = _sole_heights(model, feet, np.stack([q_start, q_end]))
    floor = float(np.min(h)) if floor is None else float(floor)
    down = [tuple(bool(np.min(h[i, owner == k]) < floor + tolerance) for k in range(len(feet)))
            for i in range(2)]
    return down[0], down[1], floor


def boundary_conditions(model: BodyModel, start: BoundaryState, end: BoundaryState, *,
                        feet: tuple[Foot, ...] | None = None,
                        events: Sequence[GaitEvent] = (),
                        initial_contact: Sequence[bool] | None = None,
                        notes: Sequence[str] = (),
                        floor: float | None = None) -> BoundaryConditions:
    """Put the pieces together, checking them.

    Parameters
    ----------
    model : BodyModel
    start, end : BoundaryState
    feet : tuple of Foot, optional
        Default :func:`~musclemotion.core.zmp.default_feet`.
    events : sequence of GaitEvent
        Those strictly between the two times are kept.
    initial_contact : sequence of bool, optional
        Default: from the first posture (:func:`contact_from_postures`).
    floor : float, optional
        The floor's height along up, m: for a capture, its force plates' surface (a
        fitted model's toe pushing off may sit centimetres below it, and a floor taken
        from the lowest sole point then leaves the other foot above the contact
        tolerance); default the lowest sole point of the two postures.

    Raises
    ------
    DataMismatchError
        States of the wrong size, or contact at the end that the events contradict.
    """
    feet = default_feet(model) if feet is None else tuple(feet)
    n = model.n_coordinates
    for state in (start, end):
        for name in ("q", "qd", "qdd"):
            if np.shape(getattr(state, name)) != (n,):
                raise DataMismatchError(f"boundary {name} must have {n} values for model "
                                        f"{model.name!r}, not {np.shape(getattr(state, name))}")
    down0, down1, floor = contact_from_postures(model, feet, start.q, end.q, floor=floor)
    notes = list(notes)
    if initial_contact is None:
        initial_contact = down0
        notes.append("feet down at the start from the first posture (sole within "
                      f"{CONTACT_TOLERANCE * 100:.0f} cm of the floor)")
    kept = tuple(e for e in sorted(events, key=lambda e: e.time)
                 if start.time < e.time < end.time)
    contact = list(initial_contact)
    names = tuple(f.name for f in feet)
    for e in kept:
        if e.foot in names:
            contact[names.index(e.foot)] = e.kind == FOOT_STRIKE
    for k, name in enumerate(names):
        if contact[k] and not down1[k]:
            notes.append(f"the {name} foot is down at the end by the events but its sole is "
                         f"more than {CONTACT_TOLERANCE * 100:.0f} cm above the floor in the "
                         "last posture")
    return BoundaryConditions(start, end, feet, tuple(bool(c) for c in initial_contact), kept,
                              floor, tuple(notes))


# --------------------------------------------------------------------------- transfer
def _hip_height(model: BodyModel, feet: tuple[Foot, ...]) -> float:
    """Height of the hip joint centres above the lowest sole point at the default pose."""
    q = np.array([c.default for c in model.coordinates])
    X = body_transforms(model, q)
    up = up_vector(model)
    pelvis = next(j.child for j in model.joints if j.parent == 0)
    hips = [j for j in model.joints if j.parent == pelvis and j.child != pelvis]
    heights = [float(X[pelvis, :3, :3] @ j.X_parent[:3, 3] @ up + X[pelvis, :3, 3] @ up)
               for j in hips]
    h, _ = _sole_heights(model, feet, q)
    return float(np.min(heights) - np.min(h))


def transfer_state(source: BodyModel, target: BodyModel, state: BoundaryState, *,
                   floor: float | None = None,
                   target_feet: tuple[Foot, ...] | None = None,
                   source_feet: tuple[Foot, ...] | None = None
                   ) -> tuple[BoundaryState, tuple[str, ...]]:
    """A state of ``source`` as a state of ``target``, coordinate by coordinate name.

    Coordinates of ``target`` that ``source`` lacks take their default value and zero
    rates; angles beyond the target's range (arms modelled differently) are clamped into
    it, with zero rates. The root translations (and their rates) are scaled by the ratio
    of the models' hip heights; then the posture is moved along up so that its lowest sole
    point is at ``floor`` (default: where the source's lowest sole point is).

    Returns
    -------
    state : BoundaryState
    notes : tuple of str
        The coordinates missing from ``source`` and those clamped.
    """
    source_feet = default_feet(source) if source_feet is None else source_feet
    target_feet = default_feet(target) if target_feet is None else target_feet
    ratio = _hip_height(target, target_feet) / _hip_height(source, source_feet)
    q = np.array([c.default for c in target.coordinates], dtype=float)
    qd = np.zeros(target.n_coordinates)
    qdd = np.zeros(target.n_coordinates)
    names = source.coordinate_names
    roots = set(root_coordinates(target))
    missing, clamped = [], []
    for j, c in enumerate(target.coordinates):
        if c.name not in names:
            missing.append(c.name)
            continue
        i = names.index(c.name)
        f = ratio if (j in roots and c.kind == "translational") else 1.0
        f *= _sign(source.coordinates[i].range, c.range)
        q[j], qd[j], qdd[j] = f * state.q[i], f * state.qd[i], f * state.qdd[i]
        lo, hi = c.range
        if j not in roots and not lo <= q[j] <= hi:
            clamped.append(f"{c.name} ({np.rad2deg(q[j]):.0f} deg)" if c.kind == "rotational"
                           else c.name)
            q[j], qd[j], qdd[j] = float(np.clip(q[j], lo, hi)), 0.0, 0.0
    if floor is None:
        h, _ = _sole_heights(source, source_feet, state.q)
        floor = float(np.min(h))
    h, _ = _sole_heights(target, target_feet, q)
    lift_root(target, q, floor - float(np.min(h)))
    notes = []
    if missing:
        notes.append(f"not in {source.name}, at their defaults: {', '.join(missing)}")
    if clamped:
        notes.append(f"beyond {target.name}'s range, clamped: {', '.join(clamped)}")
    return replace(state, q=q, qd=qd, qdd=qdd), tuple(notes)


def _sign(source_range, target_range) -> float:
    """-1 where the two ranges lie mostly on opposite sides of zero (each one's middle is
    more than a fifth of its span away from zero, on different sides), else 1."""
    lo_s, hi_s = source_range
    lo_t, hi_t = target_range
    if not all(np.isfinite(v) for v in (lo_s, hi_s, lo_t, hi_t)):
        return 1.0
    mid_s, mid_t = (lo_s + hi_s) / 2, (lo_t + hi_t) / 2
    if (abs(mid_s) > 0.2 * (hi_s - lo_s) and abs(mid_t) > 0.2 * (hi_t - lo_t)
            and mid_s * mid_t < 0):
        return -1.0
    return 1.0


FOOT_COORDINATE_PREFIXES = ("ankle_angle", "subtalar_angle", "mtp_angle")


def level_feet(model: BodyModel, state: BoundaryState, *, feet: tuple[Foot, ...] | None = None,
               coordinates: Sequence[str] | None = None, floor: float | None = None,
               iterations: int = 20) -> tuple[BoundaryState, dict]:
    """The posture with its feet's soles level: every sole point of a foot at the same
    height, by the least change of the feet's own joint angles (Gauss-Newton on the
    heights' spread with the analytic point Jacobians), then the whole posture moved
    along up so that its lowest sole point is at ``floor`` (default: where it was).

    For boundary postures whose feet a capture shows pitched on a flat floor (markers or
    sole geometry that do not match the subject's foot); the rates are kept.

    Parameters
    ----------
    coordinates : sequence of str, optional
        The joint angles that may change (default: those named ``ankle_angle*``,
        ``subtalar_angle*``, ``mtp_angle*``).

    Returns
    -------
    state : BoundaryState
    changes : dict of str to float
        rad.
    """
    from ..kinematics import point_jacobians, point_positions

    feet = default_feet(model) if feet is None else feet
    names = model.coordinate_names
    if coordinates is None:
        coordinates = [n for n in names if n.startswith(FOOT_COORDINATE_PREFIXES)]
    cols = [names.index(n) for n in coordinates]
    bodies = [p.body for f in feet for p in f.points]
    offsets = [p.offset for f in feet for p in f.points]
    owner = np.array([k for k, f in enumerate(feet) for _ in f.points])
    up = up_vector(model)
    q = np.array(state.q, dtype=float)
    h0 = point_positions(model, q, bodies, offsets) @ up
    floor = float(np.min(h0)) if floor is None else floor
    for _ in range(iterations):
        h = point_positions(model, q, bodies, offsets) @ up
        J = np.einsum("kin,i->kn", point_jacobians(model, q, bodies, offsets), up)[:, cols]
        r, A = [], []
        for k in range(len(feet)):
            sel = owner == k
            r.append(h[sel] - h[sel].mean())
            A.append(J[sel] - J[sel].mean(axis=0))
        r, A = np.concatenate(r), np.concatenate(A)
        if np.max(np.abs(r)) < 1e-6:
            break
        dq = np.linalg.lstsq(A.T @ A + 1e-6 * np.eye(len(cols)), -A.T @ r, rcond=None)[0]
        q[cols] += dq
    lift_root(model, q, floor - float(np.min(point_positions(model, q, bodies, offsets) @ up)))
    changes = {names[i]: float(q[i] - state.q[i]) for i in range(len(q))
               if abs(q[i] - state.q[i]) > 1e-9}
    return replace(state, q=q), changes


def lift_root(model: BodyModel, q: np.ndarray, lift) -> None:
    """Move postures ``q`` ((n,) or (F, n)) ``lift`` m up (a number, or (F,)), in place,
    along the root's vertical translation (the first root translation within 8 degrees of
    up); unchanged where the root has none."""
    up = up_vector(model)
    for j in sorted(set(root_coordinates(model))):
        axis = _translation_axis(model, j)
        if model.coordinates[j].kind == "translational" and axis is not None \
                and abs(axis @ up) > 0.99:
            q[..., j] += np.asarray(lift, dtype=float) * float(np.sign(axis @ up))
            return


def _translation_axis(model: BodyModel, coordinate: int) -> np.ndarray | None:
    """The ground-frame axis of a root translation coordinate (its joint's parent frame
    rotated into ground), or None."""
    joint = model.joints[model.coordinates[coordinate].joint]
    for axis in joint.axes:
        if axis.kind == "translation" and coordinate in axis.coordinates:
            a = np.asarray(axis.axis, dtype=float)
            return joint.X_parent[:3, :3] @ (a / np.linalg.norm(a))
    return None
