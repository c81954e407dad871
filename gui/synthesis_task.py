"""The synthesis as one task for a worker thread: from two frames of the analysed motion to
the optimal motion between them (:mod:`musclemotion.core.synthesis`).

:func:`run_synthesis` takes the analysis result (immutable), the capture (for its events)
and :class:`SynthesisOptions`, and returns a :class:`~.motion.Motion` named
``"synthesised"`` on the analysed frames between the two, with its generalised forces,
muscle forces and activations and the criterion's value, for the comparison view, the 3D
view's overlay and the USD export. As ``musclemotion synthesize`` does, the boundary
states come from the analysis' kinematics (the fitted coordinates low-pass filtered and
differentiated), and the contact events between the two frames from the capture's
events, else its force plates' contacts, else its external loads (``"auto"``), or from
one of those, or typed by the user.

Once per synthesis, on the same worker thread, both motions are priced alike on the
analysed frames between the two (:func:`motion_values`): every criterion the model can
price, S and the fraction of frames with the ZMP in the support area, the real motion's
feet down from the same contact events. They are kept in the synthesised motion's
``info["comparison"]`` (see :func:`motion_values`), so a saved session keeps them with the
motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from musclemotion.core.capture import Capture
from musclemotion.core.errors import MuscleMotionError
from musclemotion.core.pipeline import AnalysisResult
from musclemotion.core.progress import CancelToken, ProgressCallback

from .motion import Motion

#: Where the contact events between the two frames come from.
EVENT_SOURCES = {
    "auto": "the capture's events, plates or loads",
    "capture": "the capture's events",
    "plates": "the force plates' contacts",
    "loads": "the external loads",
    "typed": "typed below",
}
#: The criteria (paper, section 3.7) with their names in the app.
CRITERIA = {
    "muscle-action": "muscle action: sum of squared activations (the paper's)",
    "torque": "joint torques: sum of squared torques",
    "torque-change": "torque change (Uno et al.)",
    "muscle-work": "muscle work: sum of |force x speed|",
}


def available() -> tuple[bool, str]:
    """Whether this musclemotion has the synthesis, and if not, why."""
    try:
        from musclemotion.core.synthesis import SynthesisSettings, synthesize  # noqa: F401
        from musclemotion.core.synthesis.boundary import boundary_conditions  # noqa: F401
    except ImportError as error:
        return False, f"the synthesis is not part of this version of musclemotion ({error})"
    return True, ""


@dataclass(frozen=True)
class SynthesisOptions:
    """What the user chose for a synthesis (see
    :class:`musclemotion.core.synthesis.synthesize.SynthesisSettings`).

    Attributes
    ----------
    start_s, end_s : float
        The two frames, s on the capture's clock.
    criterion : str
        One of :data:`CRITERIA`.
    harmonics, samples, max_iterations : int
    stabilise : bool
    initial : {"auto", "quintic", "motion"}
    accelerations : {"free", "capture", "zero"}
        Boundary accelerations left to the optimiser (starting from the capture's), held
        at the capture's, or zero (postures at rest).
    events : {"auto", "capture", "plates", "loads", "typed"}
    typed_events : tuple of str
        ``right:off@0.1`` ... (capture clock) where ``events="typed"``.
    floor_limits : bool
        Double support within the floor's limits (``SynthesisSettings.floor_limits``).
    """

    start_s: float
    end_s: float
    criterion: str = "muscle-action"
    harmonics: int = 3
    samples: int = 21
    max_iterations: int = 60
    stabilise: bool = True
    initial: str = "auto"
    accelerations: str = "free"
    events: str = "auto"
    typed_events: tuple[str, ...] = ()
    floor_limits: bool = True


def _values(model, times, q, qd, qdd, contact, feet, floor, names,
            floor_limits: bool = False) -> dict:
    from musclemotion.core.synthesis.motion_criteria import motion_criteria, stability_summary

    values = motion_criteria(model, times, q, qd, qdd, contact, feet=feet, floor=floor,
                             criteria=names, floor_limits=floor_limits)
    S, inside = stability_summary(model, times, q, qd, qdd, contact, feet=feet, floor=floor)
    return {**values, "S": S, "zmp_inside_fraction": inside}


def motion_values(out, conditions, kin, inside, cancel: CancelToken) -> dict:
    """The real and the synthesised motion priced alike, for the comparison view.

    Parameters
    ----------
    out : SynthesisResult
        On the analysed frames ``kin.times[inside]``.
    conditions : BoundaryConditions
        As given to the synthesis (feet, floor, feet down at the start, events).
    kin : CoordinateKinematics
        The analysis' kinematics (filtered q, qd, qdd).
    inside : ndarray of bool
        The frames between the two.

    Returns
    -------
    dict
        ``{"criterion", "frames", "start_s", "end_s", "optimiser_value",
        "optimiser_samples", "floor_limits", "real": {...}, "synthesised": {...}}``
        (``floor_limits``: double support priced within the floor's limits, as the
        synthesis did), each of the two a
        dict of every criterion the model prices (:data:`CRITERIA`' keys), ``"S"`` (N m s)
        and ``"zmp_inside_fraction"`` (0-1); JSON-able.
    """
    from musclemotion.core.synthesis.motion_criteria import contact_from_events, priced_criteria

    model = out.model
    names = priced_criteria(model, tuple(CRITERIA))
    feet, floor = conditions.feet, conditions.floor
    times = kin.times[inside]
    contact = contact_from_events(times, conditions.foot_names, conditions.initial_contact,
                                  conditions.events)
    cancel.check()
    floor_limits = bool(out.settings.get("floor_limits", False))
    real = _values(model, times, kin.q[inside], kin.qd[inside], kin.qdd[inside], contact, feet,
                   floor, names, floor_limits)
    cancel.check()
    m = out.motion
    synthesised = _values(model, m.times, m.q, m.qd, m.qdd, m.contact, feet, floor, names,
                          floor_limits)
    return {"criterion": out.criterion, "frames": int(times.size),
            "start_s": float(times[0]), "end_s": float(times[-1]),
            "optimiser_value": float(out.criterion_value),
            "optimiser_samples": int(out.settings.get("grid_samples", 0)),
            "floor_limits": floor_limits,
            "real": {k: float(v) for k, v in real.items()},
            "synthesised": {k: float(v) for k, v in synthesised.items()}}


def run_synthesis(result: AnalysisResult, capture: Capture, options: SynthesisOptions,
                  progress: ProgressCallback, cancel: CancelToken) -> Motion:
    """Synthesise the motion between the two frames of ``options``; a worker task.

    Raises
    ------
    DataMismatchError, ModelError
        Frames outside the analysis, events that contradict the postures, a criterion the
        model cannot price (muscle criteria need muscles).
    Cancelled
    """
    from musclemotion.core.synthesis import SynthesisSettings, boundary, synthesize
    from musclemotion.io.synthesis_inputs import synthesis_inputs_from_analysis

    kin = result.kinematics
    progress(0, 0, "boundary states")
    states, held = boundary.acceleration_choice(options.accelerations)
    typed = options.events == "typed"
    inputs = synthesis_inputs_from_analysis(
        result, capture, options.start_s, options.end_s,
        events=list(options.typed_events) if typed else None, accelerations=states,
        event_source="auto" if typed else options.events)
    conditions, model = inputs.boundary, inputs.model
    start, end = conditions.start, conditions.end
    inside = (kin.times >= start.time - 1e-9) & (kin.times <= end.time + 1e-9)
    settings = SynthesisSettings(criterion=options.criterion, harmonics=options.harmonics,
                                 samples=options.samples, stabilise=options.stabilise,
                                 max_iterations=options.max_iterations,
                                 initial=options.initial,
                                 boundary_accelerations=held,
                                 floor_limits=options.floor_limits)
    cancel.check()
    out = synthesize(model, conditions, settings, reference=inputs.reference,
                     output_times=inputs.frames, progress=progress, cancel=cancel)
    progress(0, 0, "pricing both motions")
    try:
        compared = motion_values(out, conditions, kin, inside, cancel)
    except MuscleMotionError:  # the comparison is extra: keep the synthesis without it
        compared = None
    motion = out.motion
    muscles = motion.muscles
    summary = out.summary()
    # priced where the Compare view prices it (the frames shown), and where the optimiser
    # did (its grid), named so: the two differ, and a bare number would look like an error
    samples = int(out.settings.get("grid_samples", 0))
    criteria = {}
    if compared is not None and options.criterion in compared["synthesised"]:
        criteria[f"{options.criterion} on the frames"] = compared["synthesised"][
            options.criterion]
    criteria[f"{options.criterion} on the optimiser's {samples} samples"] = float(
        out.criterion_value)
    criteria["S (N m s) on the frames"] = float(out.motion.S)
    return Motion(
        name="synthesised", times=np.asarray(motion.times, float), q=motion.q,
        kinetics_times=np.asarray(motion.times, float), tau=motion.tau,
        muscle_names=tuple(muscles.muscle_names) if muscles is not None else (),
        muscle_force=np.asarray(muscles.tendon_force) if muscles is not None else None,
        activation=np.asarray(muscles.activation) if muscles is not None else None,
        criteria=criteria, source=f"synthesis, {options.criterion}",
        info={"iterations": int(summary.get("iterations", out.iterations)),
              "seconds": float(out.seconds),
              "S_before": float(out.S_before), "S_after": float(out.S_after),
              "zmp_inside_fraction": float(motion.zmp_inside_fraction),
              "events": [f"{e.foot}:{e.kind}@{e.time:.3f}" for e in conditions.events],
              "notes": [str(n) for n in conditions.notes],
              "warnings": [str(w) for w in (*inputs.warnings, *out.warnings)],
              "comparison": compared,
              "options": options.__dict__ | {"typed_events": list(options.typed_events)}})
