"""Everything a synthesis between two times of a capture needs, read from its files: what
``musclemotion synthesize`` and each synthesis of ``musclemotion batch`` do before
:func:`musclemotion.core.synthesis.synthesize`.

The capture is markers (``.c3d``, or ``.trc`` with its ground reactions), fitted to the
model by the analysis pipeline's inverse kinematics around the two times (``PAD_S``
beyond each, so that the derivatives see both sides), or a coordinates file
(``.mot``/``.sto``, e.g. an IK result, low-passed at 6 Hz). The boundary states are the
postures, velocities and (optionally) accelerations at the two times; the contact events
between them are the given ones, else the capture's own events, else its force plates'
contacts, else its external loads.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from musclemotion.core.errors import DataMismatchError, InputFileError
from musclemotion.core.model import BodyModel

#: How each source of contact events is named in the notes.
EVENT_ORIGINS = {"capture": "the capture's events",
                 "plates": "force-plate contacts", "loads": "the external loads",
                 "none": "none (no events, plates or loads)"}
#: Frames fitted beyond each chosen time, s, so that the derivatives see both sides.
PAD_S = 0.3
#: The filter of a coordinates file's motion, Hz.
COORDINATES_LOWPASS_HZ = 6.0


@dataclass(frozen=True)
class MotionSource:
    """A captured motion on a model, and what the contact events may come from: what the
    boundary conditions of any two of its times are built from.

    Attributes
    ----------
    model : BodyModel
        The model the motion is of (the subject's, as analysed).
    times : ndarray, shape (N,)
        s, on the motion's clock.
    q, qd, qdd : ndarray, shape (N, n)
        Coordinates and their first two time derivatives, rad / m (per s, per s^2).
    clock : float
        Added to the motion's times to put them on the capture's clock, s.
    events : tuple of Event
        The capture's gait events.
    contacts : tuple of PlateContact
        The force plates' contacts, each given to a foot.
    loads : tuple of ExternalLoad
        The capture's external loads.
    floor : float or None
        Height of the plates' surface, m; None where there are no plates.
    notes : tuple of str
        Where the postures came from, and the analysis' warnings.
    warnings : tuple of str
        What the user should see (also among ``notes``).
    """

    model: BodyModel
    times: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    clock: float = 0.0
    events: tuple = ()
    contacts: tuple = ()
    loads: tuple = ()
    floor: float | None = None
    notes: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True)
class SynthesisInputs:
    """A synthesis ready for :func:`~musclemotion.core.synthesis.synthesize`.

    Attributes
    ----------
    model : BodyModel
    boundary : BoundaryConditions
        States at the two times, feet, contact events and notes.
    reference : tuple of ndarray
        The captured motion: times (N,), s, on the motion's clock, and coordinates
        (N, n), rad / m (for ``initial="motion"`` and the comparison).
    frames : ndarray, shape (F,)
        The captured frames between the two times (the output times), s.
    clock : float
        Added to the motion's times to put them on the capture's clock, s.
    notes : tuple of str
        Where the postures came from, and the analysis' warnings.
    events_origin : str
        Where the contact events came from.
    warnings : tuple of str
        What the user should see (also among ``notes``), e.g. coordinates a coordinates
        file has no column for.
    read_seconds : float
        Wall time of reading and fitting, s.
    """

    model: BodyModel
    boundary: object
    reference: tuple[np.ndarray, np.ndarray]
    frames: np.ndarray
    clock: float
    notes: tuple[str, ...]
    events_origin: str
    warnings: tuple[str, ...]
    read_seconds: float


def load_synthesis_inputs(
    capture_path: str | Path,
    t_from: float,
    t_to: float,
    *,
    model: str | Path | BodyModel = "default",
    grf: str | Path | None = None,
    external_loads: str | Path | None = None,
    events: Sequence[str] | None = None,
    accelerations: str = "capture",
    analysis_settings=None,
) -> SynthesisInputs:
    """Read a capture and build the boundary conditions between two of its times.

    Parameters
    ----------
    capture_path : str or Path
        Markers (``.c3d``, ``.trc``) or coordinates (``.mot``, ``.sto``).
    t_from, t_to : float
        The two times on the capture's clock, s.
    model : str, Path or BodyModel
        ``.osim``, ``.mmodel.json``, ``"default"`` or ``"child"`` (scaled to the capture's
        subject), or a model already made the subject's (used as it is).
    grf, external_loads : str or Path, optional
        Ground reactions ``.mot`` and OpenSim ExternalLoads ``.xml`` of a TRC capture.
    events : sequence of str, optional
        Contact events on the capture's clock, ``"foot:kind@s"`` (e.g. ``"right:off@1.2"``);
        None for the capture's events, plates or loads.
    accelerations : {"capture", "zero"}
        Boundary accelerations from the capture, or zero (postures at rest).
    analysis_settings : AnalysisSettings, optional
        The inverse kinematics' options for a marker capture (marker weights, coordinate
        tasks, accuracy, gap filling); its time range and muscles are set here.

    Raises
    ------
    MuscleMotionError
        A file that cannot be read, loads with a coordinates file, times that are not a
        range within the capture.
    """
    began = time.perf_counter()
    capture_path = Path(capture_path)
    if not capture_path.exists():
        raise InputFileError("no such file", path=capture_path, hint="Check the path.")
    source = _read_motion(capture_path, t_from, t_to, model, grf, external_loads,
                          analysis_settings)
    return _inputs(source, t_from, t_to, events, accelerations, began)


def synthesis_inputs_from_analysis(analysis, capture, t_from: float, t_to: float, *,
                                   events: Sequence[str] | None = None,
                                   accelerations: str = "capture",
                                   event_source: str = "auto") -> SynthesisInputs:
    """The boundary conditions between two times of a capture already analysed (its
    kinematics, plates' contacts and floor), without reading or fitting it again.

    Parameters
    ----------
    analysis : musclemotion.core.pipeline.AnalysisResult
        Covering both times.
    capture : musclemotion.core.capture.Capture
        The analysed capture (its events and external loads).
    t_from, t_to, events, accelerations, event_source
        As :func:`synthesis_inputs_from_source`.

    Raises
    ------
    MuscleMotionError
        Times outside the analysis, events that contradict the postures.
    """
    began = time.perf_counter()
    return synthesis_inputs_from_source(analysis_source(analysis, capture), t_from, t_to,
                                        events=events, accelerations=accelerations,
                                        event_source=event_source, began=began)


def analysis_source(analysis, capture) -> MotionSource:
    """The motion of an analysed capture: its model, kinematics, events, plates' contacts,
    external loads and floor (the plates' surface, where it has plates)."""
    kin = analysis.kinematics
    notes = (f"postures from the trial's analysis "
             f"({1000 * float(np.nanmean(analysis.ik.rms_error)):.1f} mm RMS)",)
    return MotionSource(
        model=analysis.model, times=kin.times, q=kin.q, qd=kin.qd, qdd=kin.qdd,
        events=tuple(capture.events), contacts=tuple(analysis.ground.contacts),
        loads=tuple(capture.external_loads),
        # the analysis' floor: the plates' surface where there are plates (their corners,
        # or an OpenSim GRF file's centres of pressure: core.pipeline._ground_height),
        # or the ground height it was given
        floor=float(analysis.balance.ground_height) if capture.force_plates else None,
        notes=notes + tuple(analysis.warnings))


def synthesis_inputs_from_source(source: MotionSource, t_from: float, t_to: float, *,
                                 events: Sequence[str] | None = None,
                                 accelerations: str = "capture", event_source: str = "auto",
                                 began: float | None = None) -> SynthesisInputs:
    """The boundary conditions between two times of a motion (:class:`MotionSource`).

    Parameters
    ----------
    source : MotionSource
        Covering both times (e.g. :func:`analysis_source`, or one read back by
        :func:`musclemotion.io.synthesis_source.read_synthesis_source`).
    t_from, t_to, events, accelerations
        As :func:`load_synthesis_inputs`; typed ``events`` are named "typed" in the notes.
    event_source : {"auto", "capture", "plates", "loads", "none"}
        Where the contact events come from when ``events`` is None: the capture's events,
        the plates' contacts, the external loads, none, or (``"auto"``) the first of the
        three the source has.
    began : float, optional
        ``time.perf_counter()`` when reading began (for ``read_seconds``); now by default.

    Raises
    ------
    MuscleMotionError
        Times outside the motion, events that contradict the postures.
    """
    began = time.perf_counter() if began is None else began
    return _inputs(source, t_from, t_to, events, accelerations, began, event_source,
                   given_as="typed")


def _inputs(source: MotionSource, t_from: float, t_to: float, events, accelerations: str,
            began: float, event_source: str = "auto",
            given_as: str = "given on the command line") -> SynthesisInputs:
    """Boundary states, contact events and output frames from a motion ``source``."""
    from musclemotion.core.synthesis.boundary import (
        boundary_conditions,
        boundary_states,
        events_from_capture,
        events_from_loads,
        events_from_plate_contacts,
        parse_events,
    )
    from musclemotion.core.zmp import default_feet

    body = source.model
    times, q = source.times, source.q
    start, end = boundary_states(times, q, t_from, t_to, accelerations=accelerations,
                                 qd=source.qd, qdd=source.qdd)
    feet = default_feet(body)
    clock = source.clock  # capture-clock time = motion time + clock
    warnings = tuple(source.warnings)
    if events is not None:
        found = tuple(_shift(e, -clock) for e in parse_events(events))
        origin = given_as
        warnings += tuple(f"contact event {e.foot}:{e.kind}@{e.time + clock:g} is not between "
                          f"{t_from:g} and {t_to:g} s: left out"
                          for e in found if not start.time < e.time < end.time)
    else:
        if event_source == "auto":
            event_source = ("capture" if source.events else "plates" if source.contacts
                            else "loads" if source.loads else "none")
        if event_source == "capture":
            found = events_from_capture(source.events, start.time, end.time)
        elif event_source == "plates":
            if not source.contacts:
                raise DataMismatchError(
                    "the analysis found no force-plate contacts to take the events from",
                    hint="Take the events from the capture or type them.")
            found = events_from_plate_contacts(source.contacts, start.time, end.time)
        elif event_source == "loads":
            if not source.loads:
                raise DataMismatchError("the capture has no external loads to take the "
                                        "events from", hint="Take the events from the "
                                        "capture or type them.")
            found = events_from_loads(body, source.loads, feet, start.time, end.time)
        elif event_source == "none":
            found = ()
        else:
            raise ValueError(f"unknown event source {event_source!r}")
        origin = EVENT_ORIGINS[event_source]
    boundary = boundary_conditions(body, start, end, feet=feet, events=found,
                                   notes=(f"contact events: {origin}",) + source.notes,
                                   floor=source.floor)
    frames = times[(times >= start.time - 1e-9) & (times <= end.time + 1e-9)]
    return SynthesisInputs(model=body, boundary=boundary, reference=(times, q),
                           frames=frames, clock=clock, notes=source.notes,
                           events_origin=origin, warnings=warnings,
                           read_seconds=time.perf_counter() - began)




def _shift(event, dt: float):
    return replace(event, time=event.time + dt)


def _load(model, height_m=None, mass_kg=None) -> BodyModel:
    from .models import load_model

    if isinstance(model, BodyModel):
        return model
    return load_model(model, height_m=height_m, mass_kg=mass_kg)


def _read_motion(path: Path, t_from: float, t_to: float, model, grf, external_loads,
                 analysis_settings) -> MotionSource:
    """The model and the captured coordinates over time, with events, plate contacts and
    external loads where the capture has them; times on the motion's clock (``clock`` is
    added to get the capture's)."""
    from .capture_reader import TABLE_SUFFIXES

    suffix = path.suffix.lower()
    if suffix in TABLE_SUFFIXES:
        if grf is not None or external_loads is not None:
            raise InputFileError("ground reactions go with a marker capture, not a "
                                 "coordinates file", path=grf or external_loads)
        from musclemotion.core.kinematic_derivatives import coordinate_kinematics

        from .coordinates import read_coordinates

        body = _load(model)
        read = read_coordinates(body, path)
        kin = coordinate_kinematics(read.times, read.q, COORDINATES_LOWPASS_HZ)
        warnings = () if not read.missing else (
            f"{len(read.missing)} coordinate(s) not in {path.name} are held at 0, as OpenSim "
            f"does: {', '.join(read.missing)}",)
        notes = (f"coordinates from {path}, low-passed at {COORDINATES_LOWPASS_HZ:g} Hz",)
        return MotionSource(model=body, times=kin.times, q=kin.q, qd=kin.qd, qdd=kin.qdd,
                            notes=notes + warnings, warnings=warnings)
    from musclemotion.core.pipeline import AnalysisSettings, analyze

    from .capture_reader import read_capture

    if external_loads is not None and suffix == ".c3d":
        raise InputFileError("an ExternalLoads file goes with a TRC capture; a C3D carries "
                             "its own force plates", path=external_loads)
    capture = read_capture(path, grf=grf, external_loads=external_loads)
    body = _load(model, height_m=capture.subject.height_m, mass_kg=capture.subject.mass_kg)
    t0 = max(0.0, t_from - PAD_S)
    t1 = min(capture.duration_s, t_to + PAD_S)
    if not t_from < t_to or t_to > capture.duration_s + 1e-9:
        raise DataMismatchError(f"--from {t_from:g} s / --to {t_to:g} s are not a "
                                f"range within the capture (0 to {capture.duration_s:g} s)",
                                path=path)
    settings = analysis_settings or AnalysisSettings()
    analysis = analyze(body, capture, replace(settings, start_s=t0, end_s=t1, muscles=False))
    # the floor is the plates' surface (a fitted toe may sit below it)
    source = analysis_source(analysis, capture)
    return replace(source, notes=(f"postures by inverse kinematics of {path} "
                                  f"({1000 * float(np.nanmean(analysis.ik.rms_error)):.1f} mm "
                                  "RMS)",) + tuple(analysis.warnings))
