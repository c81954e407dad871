"""External loads on the model's bodies: measured ground reactions and the paper's rule.

Three jobs, all ending in spatial forces per body for :mod:`.dynamics`
(``(F, n_bodies, 6)``, ``[moment about the ground origin (N m); force (N)]`` in ground):

- :func:`body_wrenches`: OpenSim ExternalForces (:class:`~.capture.ExternalLoad`)
  resampled to the kinematics' times and applied to their bodies. OpenSim's
  ``ExternalForce`` fits each force, point and torque component with a ``GCVSpline`` of
  degree 3 and zero error variance (``ExternalForce::extendConnectToModel``; piecewise
  linear for 2-3 samples, constant for one), i.e. the interpolating natural cubic spline,
  evaluated at each time the inverse dynamics asks for: the loads are not filtered
  (``InverseDynamicsTool::run`` filters only the coordinates, and OpenSim 4 ignores an
  ExternalLoads ``external_loads_model_kinematics_file`` with a warning,
  ``ExternalLoads.cpp``). The same is done here; :func:`plate_wrenches` resamples force
  plates the same way for the measured net centre of pressure.
  A force expressed in a body frame is turned into ground with that body's pose; a point
  expressed in a body is placed with that body's pose (``ExternalForce::
  implProduceForces``).
- :func:`assign_plates_to_feet`: for C3D force plates, each contact (vertical force over
  a threshold for consecutive samples) is given to the foot whose sole points are
  nearest the centre of pressure during that contact.
- :func:`feet_loaded`, :func:`feet_over_plates`, :func:`feet_under_loads`: which feet
  the measured reactions load (over 20 N), and where a plate sees a foot (a sole point
  over its corners, or an ExternalLoads file giving the plate to the foot), for the
  analysis' foot contact (:func:`.zmp.plate_foot_contact`).
- :func:`share_ground_reaction`: without force plates, the paper's rule (section 3.5):
  the whole ground reaction the motion needs is given to the support foot, or, in double
  support, shared between the feet in inverse proportion to each foot's distance from
  the centre of mass projected on the ground.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

from .capture import ExternalLoad, ForcePlate
from .dynamics import newton_euler
from .errors import DataMismatchError
from .kinematics import body_transforms, center_of_mass
from .model import BodyModel
from .preprocess import DEFAULT_COP_THRESHOLD_N
from .zmp import (
    Foot,
    center_of_pressure,
    contact_point_positions,
    default_feet,
    foot_contact,
    up_vector,
)

__all__ = [
    "AppliedLoads",
    "PlateContact",
    "SharedGroundReaction",
    "load_wrenches",
    "body_wrenches",
    "plate_wrenches",
    "plates_floor_height",
    "feet_loaded",
    "feet_over_plates",
    "feet_under_loads",
    "resample",
    "assign_plates_to_feet",
    "share_ground_reaction",
]


# --------------------------------------------------------------------------- resampling
def _fill_nan(values: np.ndarray, hold: bool) -> np.ndarray:
    """Columns of (N, 3) with NaNs: interpolated between valid samples (held at the
    ends) when ``hold``, else set to zero."""
    values = np.array(values, dtype=float)
    bad = ~np.isfinite(values)
    if not bad.any():
        return values
    if not hold:
        values[bad] = 0.0
        return values
    idx = np.arange(values.shape[0])
    for k in range(values.shape[1]):
        good = ~bad[:, k]
        if good.any():
            values[bad[:, k], k] = np.interp(idx[bad[:, k]], idx[good], values[good, k])
        else:
            values[:, k] = 0.0
    return values


def resample(times_in: np.ndarray, values: np.ndarray, times: np.ndarray) -> np.ndarray:
    """OpenSim's ExternalForce interpolation of (N, k) samples at ``times`` (F,).

    The natural cubic spline through the samples (``GCVSpline`` of degree 3, zero error
    variance), piecewise linear for 2 or 3 samples, constant for one.
    """
    times_in = np.asarray(times_in, dtype=float)
    values = np.asarray(values, dtype=float)
    if times_in.size == 1:
        return np.repeat(values[:1], len(times), axis=0)
    if times_in.size < 4:
        return np.stack([np.interp(times, times_in, values[:, k])
                         for k in range(values.shape[1])], axis=1)
    return CubicSpline(times_in, values, axis=0, bc_type="natural")(times)


def load_wrenches(
    model: BodyModel,
    q: np.ndarray,
    times: np.ndarray,
    loads: tuple[ExternalLoad, ...],
    *,
    tolerance: float | None = None,
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Each load as a spatial force in ground at the kinematics' times.

    Parameters
    ----------
    model : BodyModel
    q : ndarray, shape (F, n)
        Coordinates at ``times`` (for loads expressed in body frames).
    times : ndarray, shape (F,)
        s.
    loads : tuple of ExternalLoad
    tolerance : float, optional
        How far outside a load's time span (s) it may still be extrapolated; by default
        half the kinematics' frame interval. Frames further out get no load and are
        reported.

    Returns
    -------
    wrench : ndarray, shape (F, L, 6)
        ``[moment about the ground origin; force]`` of each load.
    body : ndarray of int, shape (L,)
        The body index each load acts on.
    uncovered : dict of str to ndarray of int
        For each load whose data do not cover every frame, the frame indices without it.

    Raises
    ------
    DataMismatchError
        A load names a body or frame the model does not have.
    """
    times = np.asarray(times, dtype=float)
    F = times.size
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if tolerance is None:
        tolerance = 0.5 * float(np.median(np.diff(times))) if F > 1 else 0.0
    names = model.body_names
    X = None
    wrench = np.zeros((F, len(loads), 6))
    bodies = np.zeros(len(loads), dtype=int)
    uncovered: dict[str, np.ndarray] = {}

    def body_index(name: str, load: ExternalLoad) -> int:
        if name in names:
            return names.index(name)
        raise DataMismatchError(f"external load acts on or is expressed in {name!r}, which "
                                f"the model {model.name!r} does not have", item=load.name,
                                hint="check applied_to_body / *_expressed_in_body")

    for k, load in enumerate(loads):
        bodies[k] = body_index(load.body, load)
        t_in = np.asarray(load.times, dtype=float)
        out = (times < t_in[0] - tolerance) | (times > t_in[-1] + tolerance)
        if out.any():
            uncovered[load.name] = np.flatnonzero(out)
        force = (np.zeros((F, 3)) if load.force is None
                 else resample(t_in, _fill_nan(load.force, hold=False), times))
        torque = (np.zeros((F, 3)) if load.torque is None
                  else resample(t_in, _fill_nan(load.torque, hold=False), times))
        point = (None if load.point is None
                 else resample(t_in, _fill_nan(load.point, hold=True), times))
        frame_f = load.force_expressed_in
        if frame_f != "ground":
            X = body_transforms(model, q) if X is None else X
            R = X[:, body_index(frame_f, load), :3, :3]
            force = np.einsum("fij,fj->fi", R, force)
            torque = np.einsum("fij,fj->fi", R, torque)
        if point is None:  # OpenSim: the applied body's origin
            X = body_transforms(model, q) if X is None else X
            point = X[:, bodies[k], :3, 3]
        elif load.point_expressed_in != "ground":
            X = body_transforms(model, q) if X is None else X
            Xp = X[:, body_index(load.point_expressed_in, load)]
            point = np.einsum("fij,fj->fi", Xp[:, :3, :3], point) + Xp[:, :3, 3]
        w = np.concatenate((np.cross(point, force) + torque, force), axis=1)
        w[out] = 0.0
        wrench[:, k] = w
    return wrench, bodies, uncovered


@dataclass(frozen=True)
class AppliedLoads:
    """External loads per body at the kinematics' times.

    Attributes
    ----------
    wrench : ndarray, shape (F, n_bodies, 6)
        For :func:`.dynamics.newton_euler`.
    per_load : ndarray, shape (F, L, 6)
        Each load's own spatial force.
    uncovered : dict of str to ndarray of int
        Frames each load's data do not reach (no load applied there).
    """

    wrench: np.ndarray
    per_load: np.ndarray
    uncovered: dict = field(default_factory=dict)


def body_wrenches(model: BodyModel, q: np.ndarray, times: np.ndarray,
                  loads: tuple[ExternalLoad, ...],
                  tolerance: float | None = None) -> AppliedLoads:
    """Sum the loads on each body; see :func:`load_wrenches`."""
    per_load, bodies, uncovered = load_wrenches(model, q, times, loads, tolerance=tolerance)
    total = np.zeros((per_load.shape[0], len(model.bodies), 6))
    np.add.at(total, (slice(None), bodies), per_load)
    return AppliedLoads(total, per_load, uncovered)


def plate_wrenches(plates: tuple[ForcePlate, ...], times: np.ndarray) -> np.ndarray:
    """Each plate's spatial force at ``times``, resampled as OpenSim resamples loads.

    Parameters
    ----------
    plates : tuple of ForcePlate
        In the model's frame; sample ``i`` at ``start_time_s + i / rate_hz``.
    times : ndarray, shape (F,)
        s.

    Returns
    -------
    ndarray, shape (F, K, 6)
        ``[moment about the ground origin; force]`` (the plates' ``moment`` and
        ``force``); zero at times a plate's samples do not reach. For the measured net
        centre of pressure: :func:`.zmp.net_center_of_pressure`.
    """
    times = np.asarray(times, dtype=float)
    out = np.zeros((times.size, len(plates), 6))
    for k, plate in enumerate(plates):
        t = getattr(plate, "start_time_s", 0.0) + np.arange(plate.n_samples) / plate.rate_hz
        w = np.concatenate((_fill_nan(plate.moment, hold=False),
                            _fill_nan(plate.force, hold=False)), axis=1)
        inside = (times >= t[0]) & (times <= t[-1])
        out[inside, k] = resample(t, w, times[inside])
    return out


def plates_floor_height(plates: tuple[ForcePlate, ...], up: np.ndarray) -> float | None:
    """Height of the force plates' surface along ``up``, m: the floor a capture stands on.

    The median of the plates' corners' heights where every plate gives its corners (as
    the analysis takes its ground height, ``pipeline._ground_height``); otherwise -- the
    plates of an OpenSim GRF file, which has no corners -- the median height of the
    centres of pressure where a plate is loaded, which lie on its surface (OpenSim's
    gait2354 walk: -0.0075 m, while a fitted toe pushing off sits 2 cm lower).

    Parameters
    ----------
    plates : tuple of ForcePlate
        In the model's frame (:func:`.axes.convert_capture`).
    up : ndarray, shape (3,)

    Returns
    -------
    float or None
        None without plates, or where no plate gives corners or a centre of pressure.
    """
    up = np.asarray(up, dtype=float)
    if not plates:
        return None
    corners = np.concatenate([np.asarray(p.corners, dtype=float).reshape(-1, 3)
                              for p in plates])
    if corners.size and np.isfinite(corners).all():
        return float(np.median(corners @ up))
    cop = np.concatenate([np.asarray(p.cop, dtype=float).reshape(-1, 3) for p in plates])
    heights = cop[np.isfinite(cop).all(axis=1)] @ up
    return float(np.median(heights)) if heights.size else None


# --------------------------------------------------------------------------- feet on plates
def feet_loaded(wrench: np.ndarray, feet: tuple[Foot, ...], up: np.ndarray,
                threshold: float = DEFAULT_COP_THRESHOLD_N) -> np.ndarray:
    """Which feet carry a measured load: the vertical force on their bodies over ``threshold``.

    Parameters
    ----------
    wrench : ndarray, shape (F, n_bodies, 6)
        Applied ground reactions per body, ``[moment; force]`` in ground (N m, N), as
        :func:`body_wrenches` gives them.
    feet : tuple of Foot
    up : ndarray, shape (3,)
    threshold : float
        N; the readers' centre-of-pressure threshold by default (20 N), the same
        :func:`assign_plates_to_feet` gives contacts by.

    Returns
    -------
    ndarray of bool, shape (F, n_feet)
    """
    vertical = np.asarray(wrench, dtype=float)[..., 3:] @ np.asarray(up, dtype=float)
    return np.stack([vertical[:, list(foot.bodies)].sum(axis=1) > threshold
                     for foot in feet], axis=1).reshape(vertical.shape[0], len(feet))


def _inside_convex(points: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Whether 2-D points (..., 2) lie in the convex polygon ``corners`` (C, 2), edges
    included, whichever way round the corners go."""
    a = corners
    b = np.roll(corners, -1, axis=0)
    edge = b - a  # (C, 2)
    rel = points[..., None, :] - a  # (..., C, 2)
    cross = edge[:, 0] * rel[..., 1] - edge[:, 1] * rel[..., 0]
    return np.all(cross >= -1e-12, axis=-1) | np.all(cross <= 1e-12, axis=-1)


def feet_over_plates(points: np.ndarray, owner: np.ndarray, n_feet: int,
                     plates: tuple[ForcePlate, ...], times: np.ndarray,
                     up: np.ndarray) -> np.ndarray | None:
    """Which feet stand over a force plate: any sole point inside a plate's footprint.

    A plate sees a foot where one of the foot's sole points, projected along up, lies
    within the plate's corners, at the times the plate's samples cover.

    Parameters
    ----------
    points : ndarray, shape (F, P, 3)
        Sole points in ground at ``times``, m (:func:`.zmp.contact_point_positions`).
    owner : ndarray of int, shape (P,)
        Foot of each point.
    n_feet : int
    plates : tuple of ForcePlate
        In the model's frame.
    times : ndarray, shape (F,)
        s, on the plates' clock.
    up : ndarray, shape (3,)

    Returns
    -------
    ndarray of bool, shape (F, n_feet), or None
        None where a plate gives no corners (an OpenSim GRF file's): no footprint.
    """
    if not plates:
        return None
    corners = [np.asarray(p.corners, dtype=float).reshape(-1, 3) for p in plates]
    if any(c.shape[0] < 3 or not np.isfinite(c).all() for c in corners):
        return None
    up = np.asarray(up, dtype=float)
    e0 = np.eye(3)[np.argmin(np.abs(up))]
    e0 = e0 - up * (e0 @ up)
    e0 /= np.linalg.norm(e0)
    basis = np.stack((e0, np.cross(up, e0)))  # (2, 3), horizontal
    flat = np.asarray(points, dtype=float) @ basis.T  # (F, P, 2)
    times = np.asarray(times, dtype=float)
    over = np.zeros(flat.shape[:2], dtype=bool)
    for plate, c in zip(plates, corners, strict=True):
        t0 = getattr(plate, "start_time_s", 0.0)
        covered = (times >= t0) & (times <= t0 + (plate.n_samples - 1) / plate.rate_hz)
        over |= _inside_convex(flat, c @ basis.T) & covered[:, None]
    owner = np.asarray(owner, dtype=int)
    return np.stack([over[:, owner == k].any(axis=1) for k in range(n_feet)],
                    axis=1).reshape(flat.shape[0], n_feet)


def feet_under_loads(model: BodyModel, feet: tuple[Foot, ...],
                     loads: tuple[ExternalLoad, ...], uncovered: dict,
                     n_frames: int) -> np.ndarray:
    """Which feet an OpenSim ExternalLoads file gives a plate's data to, frame by frame.

    An ExternalForce applied to one of a foot's bodies says that the plate behind it
    records that foot (the lab assigned it); it does so wherever the load's data reach.

    Parameters
    ----------
    model : BodyModel
    feet : tuple of Foot
    loads : tuple of ExternalLoad
    uncovered : dict of str to ndarray of int
        Frames each load's data do not reach (:attr:`AppliedLoads.uncovered`).
    n_frames : int

    Returns
    -------
    ndarray of bool, shape (n_frames, n_feet)
    """
    names = model.body_names
    out = np.zeros((n_frames, len(feet)), dtype=bool)
    for load in loads:
        body = names.index(load.body) if load.body in names else -1
        for k, foot in enumerate(feet):
            if body in foot.bodies:
                reached = np.ones(n_frames, dtype=bool)
                reached[np.asarray(uncovered.get(load.name, []), dtype=int)] = False
                out[:, k] |= reached
    return out


# --------------------------------------------------------------------------- plates -> feet
@dataclass(frozen=True)
class PlateContact:
    """One contact on a plate and the foot it was given to.

    ``foot`` is None when no foot came within ``max_distance`` (reported, not applied).
    ``distance`` is the mean distance (m) from the centre of pressure to that foot.
    """

    plate: str
    start_s: float
    end_s: float
    foot: str | None
    distance: float


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) index pairs of the True runs of a 1-D mask."""
    d = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))


def assign_plates_to_feet(
    model: BodyModel,
    q: np.ndarray,
    times: np.ndarray,
    plates: tuple[ForcePlate, ...],
    feet: tuple[Foot, ...] | None = None,
    *,
    threshold: float = DEFAULT_COP_THRESHOLD_N,
    max_distance: float = 0.3,
) -> tuple[tuple[ExternalLoad, ...], tuple[PlateContact, ...]]:
    """Give each force-plate contact to the nearest foot.

    Parameters
    ----------
    model : BodyModel
    q : ndarray, shape (F, n)
        Coordinates at ``times``.
    times : ndarray, shape (F,)
        s, on the same clock as the plates.
    plates : tuple of ForcePlate
        Already in the model's frame (:func:`.axes.convert_capture`); sample ``i`` is at
        ``start_time_s + i / rate_hz`` on the capture's clock.
    feet : tuple of Foot, optional
        Default: :func:`.zmp.default_feet`.
    threshold : float
        Vertical force (along up) above which a plate is loaded, N (the readers'
        centre-of-pressure threshold).
    max_distance : float
        A contact whose nearest foot is further than this from the centre of pressure
        (mean horizontal distance, m) is left unassigned.

    Returns
    -------
    loads : tuple of ExternalLoad
        One per (plate, foot) pair that has contacts, named ``"<plate>_<foot>"``, acting
        on the foot's load body, force zero outside its contacts; force, centre of
        pressure and free torque in ground.
    contacts : tuple of PlateContact
        Every contact found, with its foot.
    """
    feet = default_feet(model) if feet is None else feet
    up = up_vector(model)
    times = np.asarray(times, dtype=float)
    pos, owner = contact_point_positions(model, q, feet)
    loads: list[ExternalLoad] = []
    contacts: list[PlateContact] = []
    for plate in plates:
        t = getattr(plate, "start_time_s", 0.0) + np.arange(plate.n_samples) / plate.rate_hz
        force = _fill_nan(plate.force, hold=False)
        loaded = force @ up > threshold
        cop = _fill_nan(plate.cop, hold=True)
        free = _fill_nan(plate.free_torque, hold=False)
        gone = ~np.all(np.isfinite(plate.cop), axis=1) & loaded
        if gone.any():  # no COP given where loaded: from the plate's wrench
            w = np.concatenate((_fill_nan(plate.moment, hold=False), force), axis=1)
            height = float(np.nanmean(plate.corners @ up)) if plate.corners.size else 0.0
            cop[gone] = center_of_pressure(w[gone], up, height)[0]
        masks = {foot.name: np.zeros(plate.n_samples, dtype=bool) for foot in feet}
        for i0, i1 in _runs(loaded):
            ts = t[i0:i1]
            within = (ts >= times[0]) & (ts <= times[-1])
            best, best_d = None, np.inf
            if within.any():
                for k, foot in enumerate(feet):
                    pts = pos[:, owner == k]  # (F, Pk, 3)
                    pk = np.stack([np.stack([np.interp(ts[within], times, pts[:, j, a])
                                             for a in range(3)], axis=-1)
                                   for j in range(pts.shape[1])], axis=1)
                    rel = pk - cop[i0:i1][within][:, None, :]
                    rel -= (rel @ up)[..., None] * up
                    d = float(np.mean(np.min(np.linalg.norm(rel, axis=-1), axis=1)))
                    if d < best_d:
                        best, best_d = foot.name, d
            if best is not None and best_d > max_distance:
                best = None
            contacts.append(PlateContact(plate.name, float(t[i0]), float(t[i1 - 1]),
                                         best, best_d))
            if best is not None:
                masks[best][i0:i1] = True
        for foot in feet:
            m = masks[foot.name]
            if not m.any():
                continue
            loads.append(ExternalLoad(
                name=f"{plate.name}_{foot.name}",
                body=model.bodies[foot.load_body].name,
                times=t,
                force=np.where(m[:, None], force, 0.0),
                point=cop,
                torque=np.where(m[:, None], free, 0.0),
            ))
    return tuple(loads), tuple(contacts)


# --------------------------------------------------------------------------- paper's rule
@dataclass(frozen=True)
class SharedGroundReaction:
    """Ground reactions from the paper's rule and the torques they give.

    Attributes
    ----------
    foot_wrench : ndarray, shape (F, n_feet, 6)
        Each foot's share, ``[moment about the ground origin; force]``.
    weights : ndarray, shape (F, n_feet)
        Each foot's share of the total (0 to 1; all 0 in flight).
    contact : ndarray of bool, shape (F, n_feet)
        Which feet are on the ground.
    wrench : ndarray, shape (F, n_bodies, 6)
        The shares as external loads on the feet's load bodies.
    tau : ndarray, shape (F, n)
        Generalised forces with those loads applied (the pelvis residual is zero
        wherever a foot is on the ground).
    """

    foot_wrench: np.ndarray
    weights: np.ndarray
    contact: np.ndarray
    wrench: np.ndarray
    tau: np.ndarray


def share_ground_reaction(
    model: BodyModel,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    feet: tuple[Foot, ...] | None = None,
    *,
    contact: np.ndarray | None = None,
    floor: float | None = None,
    tolerance: float = 0.03,
    about: str = "com",
) -> SharedGroundReaction:
    """The paper's distribution of the ground reaction between the feet (section 3.5).

    The whole external wrench the motion needs (the Newton-Euler root wrench of gravity
    and inertia) goes to the feet in contact, foot ``i`` receiving the fraction
    ``w_i = (1 / d_i) / sum_j (1 / d_j)`` where ``d_i`` is the horizontal distance from
    "the position where the body's center of gravity is projected to the ground" to the
    centroid of that foot's points in contact (for two feet, ``w_r = d_l / (d_r + d_l)``).
    That position is the centre of mass's vertical projection (``about="com"``, the
    default, the paper's), or (``about="zmp"``) the centre of mass projected along the
    reaction it needs -- the ZMP, where the reaction's line of action meets the floor --
    the same for a body at rest and, moving, nearer where the load is: a foot about to
    leave the ground while the ZMP has moved onto the other foot gets nearly nothing
    (measured on the captured walk of ``gait2354_walk``: the trailing foot's share 0.1 s
    before it leaves, 41 % about the centre of mass, 14 % about the ZMP). Force and moment
    are shared alike, so each foot's share is ``w_i`` times the total wrench: the force
    ``w_i f`` acting at the ZMP plus ``w_i`` of its free moment. A foot at the projection
    itself takes all.

    Parameters
    ----------
    model : BodyModel
    q, qd, qdd : ndarray, shape (F, n)
    feet : tuple of Foot, optional
        Default :func:`.zmp.default_feet`.
    contact : ndarray of bool, shape (F, n_feet), optional
        Which feet are on the ground; by default a foot is when any of its points is
        (:func:`.zmp.foot_contact` with ``floor`` and ``tolerance``).
    about : {"zmp", "com"}
        The point the distances are measured from (see above).

    Returns
    -------
    SharedGroundReaction
    """
    feet = default_feet(model) if feet is None else feet
    q = np.atleast_2d(np.asarray(q, dtype=float))
    qd = np.atleast_2d(np.asarray(qd, dtype=float))
    qdd = np.atleast_2d(np.asarray(qdd, dtype=float))
    up = up_vector(model)
    F = q.shape[0]
    pos, owner = contact_point_positions(model, q, feet)
    point_contact = foot_contact(pos @ up, floor=floor, tolerance=tolerance)
    if contact is None:
        contact = np.stack([point_contact[:, owner == k].any(axis=1)
                            for k in range(len(feet))], axis=1)
    contact = np.asarray(contact, dtype=bool).reshape(F, len(feet))
    need = newton_euler(model, q, qd, qdd).root_wrench
    centre = center_of_mass(model, q)
    if about == "zmp":
        height = float((pos @ up).min()) if floor is None else float(floor)
        zmp = center_of_pressure(need, up, height)[0]
        centre = np.where(np.isfinite(zmp), zmp, centre)
    elif about != "com":
        raise ValueError(f"about must be 'zmp' or 'com', not {about!r}")
    dist = np.zeros((F, len(feet)))
    for k in range(len(feet)):
        pts = pos[:, owner == k]
        use = point_contact[:, owner == k]
        use = np.where(use.any(axis=1, keepdims=True), use, True)
        centroid = (pts * use[..., None]).sum(axis=1) / use.sum(axis=1, keepdims=True)
        rel = centroid - centre
        rel -= (rel @ up)[:, None] * up
        dist[:, k] = np.linalg.norm(rel, axis=1)
    inv = np.where(contact, 1.0 / np.maximum(dist, 1e-9), 0.0)
    total_inv = inv.sum(axis=1, keepdims=True)
    weights = np.where(total_inv > 0, inv / np.where(total_inv > 0, total_inv, 1.0), 0.0)

    foot_wrench = weights[..., None] * need[:, None, :]
    wrench = np.zeros((F, len(model.bodies), 6))
    for k, foot in enumerate(feet):
        wrench[:, foot.load_body] += foot_wrench[:, k]
    tau = newton_euler(model, q, qd, qdd, wrench).tau
    return SharedGroundReaction(foot_wrench, weights, contact, wrench, tau)
