"""A capture in, every joint angle, torque, muscle force and the ZMP out: the analysis.

:func:`analyze` chains the steps a lab runs on a trial, in the model's frame:

1. markers converted into the model's axis convention and short gaps filled;
2. inverse kinematics (:func:`.ik.solve_ik`) over the chosen time range;
3. coordinates low-pass filtered and differentiated as OpenSim's tools do
   (:func:`.kinematic_derivatives.coordinate_kinematics`);
4. ground reactions: the ExternalLoads of a TRC + GRF session as OpenSim applies them, or
   the C3D's force plates assigned to the nearest foot, or, without any, the paper's
   double-support load sharing;
5. Newton-Euler inverse dynamics, pelvis residuals, ZMP beside the measured centre of
   pressure, support polygon and stability (a foot a force plate sees is down exactly
   when the plate carries it, a foot off the plates by its height above the floor);
6. muscle forces and activations (:mod:`.static_opt`), when the model has muscles.

Every step reports progress and honours the cancel token; the result is a new object,
so a cancelled run leaves whatever the caller held untouched.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from .axes import convert_capture
from .capture import Capture, ExternalLoad
from .dynamics import newton_euler, residual_wrench
from .errors import DataMismatchError
from .external_loads import (
    PlateContact,
    assign_plates_to_feet,
    body_wrenches,
    feet_loaded,
    feet_over_plates,
    feet_under_loads,
    plate_wrenches,
    plates_floor_height,
    share_ground_reaction,
)
from .ik import CoordinateTask, IKResult, solve_ik
from .kinematic_derivatives import CoordinateKinematics, coordinate_kinematics
from .model import BodyModel
from .preprocess import DEFAULT_COP_THRESHOLD_N, fill_gaps
from .progress import CancelToken, ProgressCallback, no_progress
from .zmp import (
    CONTACT_TOLERANCE,
    StabilityResult,
    center_of_pressure,
    contact_point_positions,
    default_feet,
    foot_contact,
    net_center_of_pressure,
    plate_foot_contact,
    stability,
    up_vector,
)

STAGES = ("markers", "inverse kinematics", "derivatives", "ground reactions",
          "inverse dynamics", "muscles")


@dataclass(frozen=True)
class AnalysisSettings:
    """What the user chose for an analysis.

    Attributes
    ----------
    start_s, end_s : float or None
        Time range on the capture's clock (from its first frame), s; None for all.
    lowpass_hz : float or None
        Cut-off of the coordinates' low-pass filter before differentiation, Hz
        (OpenSim's setups use 6); None for no filtering.
    marker_weights : mapping of str to float, optional
        IK marker weights (an IK setup's IKTaskSet); default every model marker, 1.
    coordinate_tasks : tuple of CoordinateTask
    max_gap_frames : int
        Longest marker gap filled by spline before IK, frames.
    muscles : bool
        Whether to predict muscle forces.
    criterion : {"pcsa", "activation"}
        ``"pcsa"``: the paper's sum (f/PCSA)^n after passive forces;
        ``"activation"``: OpenSim's sum of activation^n, rigid tendon.
    exponent : float
        n.
    actuators : tuple
        Residual and reserve actuators (:class:`.model.Actuator`), as an OpenSim
        actuator force set file gives them.
    ground_height : float or None
        Height of the floor along up, m: the plane of the ZMP and the measured centre of
        pressure, and the floor the feet's contact is judged from. Default the force
        plates' surface (their corners, or the centres of pressure of an OpenSim GRF
        file's plates), else the lowest foot contact point of the motion.
    ik_accuracy : float
        IK convergence tolerance (OpenSim's ``accuracy``), rad or m.
    """

    start_s: float | None = None
    end_s: float | None = None
    lowpass_hz: float | None = 6.0
    marker_weights: Mapping[str, float] | None = None
    coordinate_tasks: tuple[CoordinateTask, ...] = ()
    max_gap_frames: int = 10
    muscles: bool = True
    criterion: str = "pcsa"
    exponent: float = 2.0
    actuators: tuple = ()
    ground_height: float | None = None
    ik_accuracy: float = 1e-5


@dataclass(frozen=True)
class GroundReactions:
    """The external loads applied in the inverse dynamics.

    Attributes
    ----------
    source : {"external_loads", "force_plates", "load_sharing", "none"}
    wrench : ndarray, shape (T, n_bodies, 6)
        Per body, in ground, ``[moment about O; force]``.
    measured : ndarray, shape (T, 6)
        Sum of the measured reactions (zero with load sharing).
    contacts : tuple of PlateContact
        For C3D force plates: which foot each contact went to.
    uncovered : dict of str to ndarray of int
        Frames each load's data do not reach.
    """

    source: str
    wrench: np.ndarray
    measured: np.ndarray
    contacts: tuple[PlateContact, ...] = ()
    uncovered: dict = field(default_factory=dict)


@dataclass(frozen=True)
class BalanceResult:
    """ZMP, measured centre of pressure and stability at the kinetics' times.

    Attributes
    ----------
    zmp : ndarray, shape (T, 3)
        From the model's dynamics (reactions plus pelvis residual), m.
    cop : ndarray, shape (T, 3)
        The measured net centre of pressure, m (NaN where unloaded or unmeasured).
    stability : StabilityResult
    ground_height : float
        m, along up.
    contact : ndarray of bool, shape (T, P), or None
        Which sole points (:func:`.zmp.contact_point_positions` of the default feet)
        touch the ground: the support polygon's points. Where a force plate sees a
        foot, the foot is down exactly when the plate carries it; elsewhere by the sole
        points' height above ``ground_height`` (:func:`_feet_contact`). None without
        feet.
    """

    zmp: np.ndarray
    cop: np.ndarray
    stability: StabilityResult
    ground_height: float
    contact: np.ndarray | None = None


@dataclass(frozen=True)
class AnalysisResult:
    """Everything :func:`analyze` computed.

    Attributes
    ----------
    model : BodyModel
    settings : AnalysisSettings
    ik : IKResult
        At the marker frames of the chosen range.
    kinematics : CoordinateKinematics
        Filtered q, qd, qdd at the kinetics' times ``kinematics.times``.
    tau : ndarray, shape (T, n)
        Generalised forces of every coordinate, N m or N.
    residual : ndarray, shape (T, 6)
        The pelvis residual wrench ``[moment about O; force]`` in ground.
    ground : GroundReactions
    balance : BalanceResult
    muscles : MuscleForceResult or None
        Muscle and actuator forces and activations (:mod:`.static_opt`), or None.
    seconds : dict of str to float
        Wall time of each stage.
    warnings : tuple of str
    """

    model: BodyModel
    settings: AnalysisSettings
    ik: IKResult
    kinematics: CoordinateKinematics
    tau: np.ndarray
    residual: np.ndarray
    ground: GroundReactions
    balance: BalanceResult
    muscles: object | None
    seconds: dict
    warnings: tuple[str, ...] = ()

    @property
    def times(self) -> np.ndarray:
        return self.kinematics.times


class _Stages:
    """Times each stage and reports it as progress."""

    def __init__(self, progress: ProgressCallback, cancel: CancelToken | None) -> None:
        self.progress = progress
        self.cancel = cancel
        self.seconds: dict[str, float] = {}
        self._t = time.perf_counter()
        self._done = 0

    def start(self, name: str) -> None:
        if self.cancel is not None:
            self.cancel.check()
        self.progress(self._done, len(STAGES), name)
        self._t = time.perf_counter()
        self._name = name

    def finish(self) -> None:
        self.seconds[self._name] = time.perf_counter() - self._t
        self._done += 1
        self.progress(self._done, len(STAGES), self._name)


def _frame_range(capture: Capture, start_s: float | None, end_s: float | None) -> slice:
    times = capture.times
    if times.size == 0:
        raise DataMismatchError("the capture has no frames", path=capture.source)
    lo = 0 if start_s is None else int(np.searchsorted(times, start_s - 1e-9))
    hi = times.size if end_s is None else int(np.searchsorted(times, end_s + 1e-9, "right"))
    if hi - lo < 6:
        raise DataMismatchError(
            f"the time range {start_s}-{end_s} s holds {max(hi - lo, 0)} frames; at least 6 "
            f"are needed (the capture covers 0-{times[-1]:.3f} s)",
            path=capture.source, hint="Widen --start/--end.",
        )
    return slice(lo, hi)


def prepare_markers(model: BodyModel, capture: Capture, max_gap: int) -> tuple[Capture, list]:
    """The capture in the model's axis convention with short gaps filled."""
    notes: list[str] = []
    converted = convert_capture(capture, up=model.up_axis, forward="X")
    filled, remaining = fill_gaps(converted.markers, max_gap=max_gap)
    long_gaps = [g for g in getattr(remaining, "markers", ()) if g]
    if long_gaps:
        notes.append(f"{len(long_gaps)} marker(s) keep gaps longer than {max_gap} frames")
    return Capture(**{**converted.__dict__, "markers": filled}), notes


def ground_reactions(model: BodyModel, capture: Capture,
                     kin: CoordinateKinematics) -> GroundReactions:
    """The reactions to apply, by what the session has (see the module docstring).

    Everything is on the capture's clock (0 at its first frame), as the readers put it."""
    q, times = kin.q, kin.times
    n_frames = times.size
    loads: tuple[ExternalLoad, ...] = capture.external_loads
    contacts: tuple[PlateContact, ...] = ()
    if not loads and capture.force_plates:
        loads, contacts = assign_plates_to_feet(model, q, times, capture.force_plates)
    if loads:
        applied = body_wrenches(model, q, times, loads)
        measured = applied.per_load.sum(axis=1)
        source = "external_loads" if capture.external_loads else "force_plates"
        return GroundReactions(source, applied.wrench, measured, contacts, applied.uncovered)
    if n_frames and default_feet(model):
        shared = share_ground_reaction(model, kin.q, kin.qd, kin.qdd)
        return GroundReactions("load_sharing", shared.wrench, np.zeros((n_frames, 6)))
    return GroundReactions("none", np.zeros((n_frames, len(model.bodies), 6)),
                           np.zeros((n_frames, 6)))


def balance(model: BodyModel, kin: CoordinateKinematics, ground: GroundReactions,
            residual: np.ndarray, capture: Capture, height: float | None,
            warnings: list[str] | None = None) -> BalanceResult:
    """ZMP of the whole external wrench the motion needs, beside the measured COP.

    ``capture`` is in the model's axes; ``height`` the floor (None: :func:`_ground_height`).
    Where a force plate sees a foot, the foot is down exactly when the plate carries it
    (more than 20 N); elsewhere its sole points touch the floor where they are within
    :func:`.zmp.foot_contact`'s tolerance above that same floor (:func:`_feet_contact`).
    When that floor is the plates' surface, a note is added to ``warnings`` where the
    loaded feet's soles are far from it (:func:`_sole_offset_note`)."""
    up = up_vector(model)
    feet = default_feet(model)
    points, owner = contact_point_positions(model, kin.q, feet) if feet else (None, None)
    on_plates = height is None and bool(capture.force_plates)
    if height is None:
        height = _ground_height(capture, points, up)
    needed = ground.measured + residual
    zmp, _ = center_of_pressure(needed, up, height)
    if capture.force_plates:
        cop = net_center_of_pressure(plate_wrenches(capture.force_plates, kin.times), up,
                                     height)
    elif ground.source == "external_loads":
        cop, _ = center_of_pressure(ground.measured, up, height, min_force=1.0)
    else:
        cop = np.full_like(zmp, np.nan)
    if points is None:
        zeros = np.zeros(zmp.shape[0])
        stab = StabilityResult(zeros, zeros.astype(bool), zeros, zmp, np.zeros_like(zmp),
                               zeros.astype(bool))
        return BalanceResult(zmp, cop, stab, float(height))
    heights = points @ up
    contact = _feet_contact(model, feet, points, owner, kin.times, ground, capture,
                            float(height))
    stab = stability(zmp, points, contact, needed[:, 3:] @ up, up)
    if warnings is not None and on_plates:
        note = _sole_offset_note(heights, owner, feet, ground.wrench @ np.r_[0, 0, 0, up],
                                 float(height))
        if note:
            warnings.append(note)
    return BalanceResult(zmp, cop, stab, float(height), contact)


def _feet_contact(model: BodyModel, feet, points: np.ndarray, owner: np.ndarray,
                  times: np.ndarray, ground: GroundReactions, capture: Capture,
                  floor: float) -> np.ndarray:
    """Which sole points touch the ground: by the plates where they see the foot, else by
    height above ``floor`` (:func:`.zmp.plate_foot_contact`).

    With measured reactions (ExternalLoads, or C3D plates given to the feet), a foot is
    loaded where the vertical reaction applied to its bodies exceeds 20 N
    (:func:`.external_loads.feet_loaded`, the threshold the plates are assigned by), and
    seen by a plate where one of its sole points lies over a plate's corners
    (:func:`.external_loads.feet_over_plates`); plates without corners (an OpenSim GRF
    file's) see the feet their ExternalLoads give them to, wherever the loads' data
    reach (:func:`.external_loads.feet_under_loads`), and C3D plates without corners only
    the foot they carry. With the paper's load sharing or no reactions, the height alone.

    Parameters
    ----------
    points : ndarray, shape (T, P, 3)
        Sole points in ground, m.
    owner : ndarray of int, shape (P,)
    times : ndarray, shape (T,)
        s, on the capture's clock.
    ground : GroundReactions
    capture : Capture
        In the model's axes.
    floor : float
        m along up.

    Returns
    -------
    ndarray of bool, shape (T, P)
    """
    up = up_vector(model)
    heights = points @ up
    if ground.source not in ("external_loads", "force_plates"):
        return foot_contact(heights, floor=floor)
    loaded = feet_loaded(ground.wrench, feet, up)
    seen = feet_over_plates(points, owner, len(feet), capture.force_plates, times, up)
    if seen is None:
        seen = (feet_under_loads(model, feet, capture.external_loads, ground.uncovered,
                                 times.size)
                if ground.source == "external_loads" else loaded)
    return plate_foot_contact(heights, owner, loaded, seen, floor=floor)


def _ground_height(capture: Capture, points: np.ndarray | None, up: np.ndarray) -> float:
    """The floor, m along up: the force plates' surface
    (:func:`.external_loads.plates_floor_height`), else the lowest sole point of the
    analysed frames, else 0.

    Not the lowest sole point where there are plates: on OpenSim's gait2354 walk (GRF
    .mot plates, no corners) that is a fitted toe 4.9 mm below the plates' surface
    (-0.0124 m against -0.0075 m; 19 mm in the synthesis' 0.7-1.2 s window)."""
    height = plates_floor_height(capture.force_plates, up)
    if height is not None:
        return height
    if points is not None:
        return float(np.nanmin(points @ up))
    return 0.0


#: Loaded feet whose soles sit further than this from the plates' surface (median over the
#: loaded frames of the foot's lowest sole point), m, get a warning: the contact and the
#: support polygon are then judged against a floor the model does not stand on. The
#: contact tolerance: beyond it a foot on its plate would not touch the floor, or, below
#: it, a foot in swing would (the built-in body fitted to BTKData's Plug-in Gait walk
#: stands 3.8-4.0 cm under the plates, both feet then down in every frame).
SOLE_OFFSET_WARNING = CONTACT_TOLERANCE


def _sole_offset_note(heights: np.ndarray, owner: np.ndarray, feet, vertical: np.ndarray,
                      floor: float, threshold: float = SOLE_OFFSET_WARNING) -> str:
    """A warning where loaded feet's soles are off the floor by more than ``threshold``.

    Parameters
    ----------
    heights : ndarray, shape (T, P)
        Sole points' heights along up, m.
    owner : ndarray of int, shape (P,)
        Foot of each point.
    feet : tuple of Foot
    vertical : ndarray, shape (T, n_bodies)
        Applied ground reaction along up on each body, N.
    floor : float
        m.
    threshold : float
        m.

    Returns
    -------
    str
        Empty when every loaded foot stands within ``threshold`` of the floor.
    """
    parts = []
    for k, foot in enumerate(feet):
        loaded = vertical[:, list(foot.bodies)].sum(axis=1) > DEFAULT_COP_THRESHOLD_N
        if not loaded.any():
            continue
        offset = float(np.median(heights[loaded][:, owner == k].min(axis=1))) - floor
        if abs(offset) > threshold:
            parts.append(f"{foot.name} {100 * offset:+.1f} cm")
    if not parts:
        return ""
    return ("the model's soles stand off the force plates' surface while loaded "
            f"({', '.join(parts)}; median lowest sole point): foot contact and the support "
            "polygon are judged against that surface")


def unobserved_coordinates(model: BodyModel, observed: Sequence[str],
                           weights: Mapping[str, float] | None = None) -> list[int]:
    """Free coordinates that no tracked marker can see.

    A coordinate is seen when some tracked marker (in the model, observed in the capture,
    with a positive weight) sits on the body its joint moves or on a body further down
    the chain. Segments without markers (toes in Plug-in Gait) are the usual case.
    """
    observed = set(observed)
    parent = {j.child: j.parent for j in model.joints}
    seen_bodies: set[int] = set()
    for marker in model.markers:
        if marker.name not in observed:
            continue
        if weights is not None and float(weights.get(marker.name, 0.0)) <= 0.0:
            continue
        body = marker.body
        while body > 0 and body not in seen_bodies:
            seen_bodies.add(body)
            body = parent.get(body, 0)
    coupled = {c.dependent for c in model.couplers}
    return [i for i, c in enumerate(model.coordinates)
            if not c.locked and i not in coupled
            and model.joints[c.joint].child not in seen_bodies]


def _hold_unobserved(model: BodyModel, labels: Sequence[str], settings: AnalysisSettings,
                     warnings: list[str]) -> tuple[CoordinateTask, ...]:
    """Coordinate tasks holding unseen coordinates at their defaults (with a warning)."""
    tasks = tuple(settings.coordinate_tasks)
    tasked = {t.name for t in tasks}
    held = [i for i in unobserved_coordinates(model, labels, settings.marker_weights)
            if model.coordinates[i].name not in tasked]
    if held:
        names = [model.coordinates[i].name for i in held]
        warnings.append(f"no marker moves with {', '.join(names)}: held at the model's "
                        "default values")
        tasks += tuple(CoordinateTask(name, weight=1.0) for name in names)
    return tasks


def _tasks_in_range(tasks: tuple[CoordinateTask, ...], frames: slice,
                    n_frames: int) -> tuple[CoordinateTask, ...]:
    """Per-frame task targets given for the whole capture, cut to the analysed frames."""
    out = []
    for task in tasks:
        if task.values is not None and len(task.values) == n_frames:
            task = dataclasses.replace(task, values=np.asarray(task.values)[frames])
        out.append(task)
    return tuple(out)


def analyze(
    model: BodyModel,
    capture: Capture,
    settings: AnalysisSettings | None = None,
    *,
    progress: ProgressCallback | None = None,
    cancel: CancelToken | None = None,
) -> AnalysisResult:
    """Run the whole analysis of one trial.

    Parameters
    ----------
    model : BodyModel
        Already scaled to the subject.
    capture : Capture
        In its own lab convention; with force plates or external loads where measured.
    settings : AnalysisSettings, optional
    progress : callable, optional
        ``progress(done, total, stage)``.
    cancel : CancelToken, optional

    Returns
    -------
    AnalysisResult

    Raises
    ------
    DataMismatchError
        Markers and model do not fit, too few frames, loads not covering the trial.
    Cancelled
        When ``cancel`` was set.
    """
    settings = settings or AnalysisSettings()
    stages = _Stages(progress or no_progress, cancel)
    warnings: list[str] = []

    stages.start("markers")
    prepared, notes = prepare_markers(model, capture, settings.max_gap_frames)
    warnings += notes
    frames = _frame_range(prepared, settings.start_s, settings.end_s)
    times = prepared.times[frames]
    stages.finish()

    stages.start("inverse kinematics")
    seen = [label for k, label in enumerate(prepared.marker_labels)
            if np.isfinite(prepared.markers[frames, k]).any()]
    tasks = _tasks_in_range(_hold_unobserved(model, seen, settings, warnings), frames,
                            prepared.n_frames)
    ik = solve_ik(model, prepared.marker_labels, prepared.markers[frames], times=times,
                  marker_weights=settings.marker_weights, coordinate_tasks=tasks,
                  accuracy=settings.ik_accuracy, cancel=cancel)
    warnings += list(ik.warnings)
    stages.finish()

    stages.start("derivatives")
    kin = coordinate_kinematics(times, ik.q, settings.lowpass_hz)
    stages.finish()

    stages.start("ground reactions")
    ground = ground_reactions(model, prepared, kin)
    for name, missing in ground.uncovered.items():
        if len(missing):
            warnings.append(f"ground reaction {name} does not cover {len(missing)} frame(s) "
                            f"({kin.times[missing[0]]:.3f}-{kin.times[missing[-1]]:.3f} s)")
    stages.finish()

    stages.start("inverse dynamics")
    ne = newton_euler(model, kin.q, kin.qd, kin.qdd, ground.wrench)
    residual = residual_wrench(model, kin.q, ne.tau)
    bal = balance(model, kin, ground, residual, prepared, settings.ground_height,
                  warnings)
    stages.finish()

    stages.start("muscles")
    muscles = None
    if settings.muscles and model.muscles:
        muscles = _muscle_forces(model, kin, ne.tau, settings, cancel)
    stages.finish()

    return AnalysisResult(model, settings, ik, kin, ne.tau, residual, ground, bal, muscles,
                          stages.seconds, tuple(warnings))


def _muscle_forces(model, kin, tau, settings, cancel):
    from .static_opt import muscle_forces

    # The muscles' own passive forces are taken off first (the paper, eqs. 19-21). The
    # built-in body's passive joint moments (its Figure 4) are the whole in-vivo passive
    # moment, which those muscle forces already make up (the tendon slack lengths were
    # chosen by Hoy's method to reproduce it), so subtracting them too would count it twice.
    return muscle_forces(model, kin.q, kin.qd, tau, criterion=settings.criterion,
                         exponent=settings.exponent, actuators=settings.actuators,
                         times=kin.times, passive_joint_moments=False, cancel=cancel)


def residual_about_root(result: AnalysisResult) -> np.ndarray:
    """The pelvis residual ``[moment; force]`` (T, 6) with the moment about the origin of
    the body hanging from ground (the pelvis), N m and N, in ground."""
    from .kinematics import body_transforms

    model = result.model
    roots = [j.child for j in model.joints if j.parent == 0]
    out = np.array(result.residual, dtype=float)
    if roots and out.size:
        origin = body_transforms(model, result.kinematics.q)[:, roots[0], :3, 3]
        out[:, :3] -= np.cross(origin, out[:, 3:])
    return out
