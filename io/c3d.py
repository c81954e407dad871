"""C3D files through ezc3d: markers, model outputs, analog channels, force plates, events.

:func:`read_c3d` returns a :class:`~musclemotion.core.capture.Capture` in SI units in the
file's laboratory frame. What it does beyond ezc3d:

- marker coordinates in metres whatever ``POINT:UNITS`` says; samples that the file marks
  invalid (residual < 0) or that are exactly (0, 0, 0) (how masked points are stored) are NaN;
- points listed in ``POINT:ANGLES``, ``FORCES``, ``MOMENTS``, ``POWERS``, ``SCALARS`` and
  ``REACTIONS`` are model outputs, kept apart in their file units; unlabelled trajectories
  (Vicon's ``*12``) are kept apart too;
- force platforms of types 1-4 are turned into the ground reaction on the body in the lab
  frame (force, moment about the lab origin, centre of pressure, free torque), computed here,
  vectorised, from the analog channels and ``FORCE_PLATFORM:CORNERS/ORIGIN/CAL_MATRIX``
  (the same conventions as ezc3d's ``extract_forceplat_data``, which the tests compare with);
- events (``EVENT:LABELS/CONTEXTS/TIMES``) on the capture's clock; subject mass and height
  (``PROCESSING:Bodymass/Height``, ``SUBJECTS``);
- files of more than 65,535 frames: the 16-bit header and ``POINT:FRAMES`` saturate, so the
  frame count comes from ``TRIAL:ACTUAL_START_FIELD/ACTUAL_END_FIELD`` (two 16-bit words each,
  as Vicon writes them) or ``POINT:LONG_FRAMES``, and the frames past 65,535 are read here;
- files that are truncated, corrupt, empty or not C3D at all raise
  :class:`~musclemotion.core.errors.InputFileError` naming the file and the problem.

:func:`write_c3d` writes a capture (markers, model outputs, events, subject, force plates as
type-2 platforms) atomically; the sample generator and the tests use it.

The parts live beside this module: :mod:`.c3d_header` (the checks before ezc3d),
:mod:`.c3d_long` (frame counts, files of more than 65,535 frames), :mod:`.c3d_force_plates`
(the plate maths) and :mod:`.c3d_params` (parameter access, unit tables).
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np

from musclemotion.core.axes import convert_capture, infer_convention
from musclemotion.core.capture import AnalogData, Capture, Event, Subject
from musclemotion.core.errors import DataMismatchError, InputFileError
from musclemotion.core.preprocess import DEFAULT_COP_THRESHOLD_N

from .atomic import atomic_path
from .c3d_force_plates import force_plates, plate_rotation, type2_channels
from .c3d_header import read_raw_header
from .c3d_long import expected_frames, read_long_data
from .c3d_params import (
    FORCE_UNITS,
    LENGTH_UNITS,
    MOMENT_UNITS,
    first_number,
    first_text,
    param_labels,
    param_value,
)

__all__ = [
    "FORCE_UNITS",
    "LENGTH_UNITS",
    "MODEL_OUTPUT_GROUPS",
    "MOMENT_UNITS",
    "plate_rotation",
    "read_c3d",
    "type2_channels",
    "write_c3d",
]

#: POINT groups that list model outputs, with the POINT parameter giving their unit.
MODEL_OUTPUT_GROUPS = {
    "ANGLES": "ANGLE_UNITS",
    "FORCES": "FORCE_UNITS",
    "MOMENTS": "MOMENT_UNITS",
    "POWERS": "POWER_UNITS",
    "SCALARS": "SCALAR_UNITS",
    "REACTIONS": "REACTION_UNITS",
}
_UNLABELLED = re.compile(r"^\*\d+$")


# --------------------------------------------------------------------------- reading


def read_c3d(path: str | Path, cop_threshold_n: float = DEFAULT_COP_THRESHOLD_N) -> Capture:
    """Read a C3D file into a :class:`Capture` (SI units, the file's lab frame).

    Parameters
    ----------
    path : str or Path
    cop_threshold_n : float
        Vertical force under which a plate has no centre of pressure, N (default 20).

    Raises
    ------
    InputFileError
        Missing, empty, truncated or corrupt file, not a C3D file, or no frames.
    """
    path = Path(path)
    raw = read_raw_header(path)
    if 0 < raw["last_frame"] < raw["first_frame"]:
        raise _no_frames(path)
    c3d = _open_with_ezc3d(path)
    params = c3d["parameters"]
    rate = _point_rate(c3d, path)
    points = np.asarray(c3d["data"]["points"], dtype=float)  # (4, P, F)
    residuals = np.asarray(c3d["data"]["meta_points"]["residuals"], dtype=float)  # (1, P, F)
    analogs = np.asarray(c3d["data"]["analogs"], dtype=float)  # (1, C, N)
    expected = expected_frames(raw, params, path)
    if expected > points.shape[2]:
        points, residuals, analogs = read_long_data(path, raw, params, expected)
    n_frames = points.shape[2]
    if n_frames == 0:
        raise _no_frames(path)
    labels = _unique(param_labels(params, "POINT", points.shape[1]))
    scale, units = _length_scale(params, points, path)
    xyz = np.transpose(points[:3], (2, 1, 0))  # (F, P, 3)
    invalid = (residuals[0].T < 0) | np.all(xyz == 0.0, axis=2) | ~np.isfinite(xyz).all(axis=2)
    xyz = np.where(invalid[:, :, None], np.nan, xyz)
    kinds = _model_output_kinds(params)
    marker_idx = [
        i for i, lab in enumerate(labels) if lab not in kinds and not _UNLABELLED.match(lab)
    ]
    first_frame = int(raw["first_frame"]) if raw["first_frame"] > 0 else 1
    start_time = (first_frame - 1) / rate
    analog = _analog_data(params, analogs, rate, c3d)
    plates = force_plates(params, analog, scale, path, cop_threshold_n)
    markers = xyz[:, marker_idx, :] * scale
    capture = Capture(
        source=path,
        format="c3d",
        rate_hz=rate,
        marker_labels=tuple(labels[i] for i in marker_idx),
        markers=markers,
        first_frame=first_frame,
        force_plates=plates,
        events=_events(params, start_time),
        subject=_subject(params),
        analog=analog,
        model_outputs={lab: xyz[:, i, :] for i, lab in enumerate(labels) if lab in kinds},
        model_output_kinds={lab: kinds[lab] for lab in labels if lab in kinds},
        model_output_units=_model_output_units(params, kinds),
        original_units=units,
        unlabelled_points={
            lab: xyz[:, i, :] * scale for i, lab in enumerate(labels) if _UNLABELLED.match(lab)
        },
        start_time_s=start_time,
    )
    axes = infer_convention(capture.markers, capture.force_plates, default_up="Z")
    return dataclasses.replace(capture, axes=axes)


def _no_frames(path: Path) -> InputFileError:
    return InputFileError(
        "the C3D file has no frames", path=path,
        hint="Export the trial again with its marker data.",
    )


def _open_with_ezc3d(path: Path):
    import ezc3d

    try:
        return ezc3d.c3d(str(path))
    except (RuntimeError, OSError, ValueError, IndexError, MemoryError) as error:
        message = str(error)
        if "maximum number of frames is 0" in message:
            raise _no_frames(path) from None
        reason = message.replace(": iostream error", "").strip().rstrip(".")
        reason = (reason[:77] + "...") if len(reason) > 80 else (reason or type(error).__name__)
        raise InputFileError(
            f"corrupt or truncated C3D file ({reason})", path=path,
            hint="Export the trial again.",
        ) from None


def _point_rate(c3d, path: Path) -> float:
    rate = first_number(c3d["parameters"], "POINT", "RATE") or float(
        c3d["header"]["points"]["frame_rate"]
    )
    if not rate or rate <= 0 or not np.isfinite(rate):
        raise InputFileError("the C3D file states no point rate", path=path, item="POINT:RATE")
    return float(rate)


def _unique(labels: list[str]) -> list[str]:
    seen: dict[str, int] = {}
    out = []
    for label in labels:
        label = label or "unnamed"
        if label in seen:
            seen[label] += 1
            out.append(f"{label}#{seen[label]}")
        else:
            seen[label] = 1
            out.append(label)
    return out


def _length_scale(params, points: np.ndarray, path: Path) -> tuple[float, str]:
    unit = first_text(params, "POINT", "UNITS")
    if unit is None:
        # No unit stated: millimetres unless the coordinates are clearly metres.
        finite = np.abs(points[:3][np.isfinite(points[:3])])
        unit = "m" if finite.size and np.percentile(finite, 95) < 20 else "mm"
    key = unit.lower()
    if key not in LENGTH_UNITS:
        raise InputFileError(
            f"unknown length unit {unit!r}", path=path, item="POINT:UNITS",
            hint="Expected mm, cm or m.",
        )
    return LENGTH_UNITS[key], unit


def _model_output_kinds(params) -> dict[str, str]:
    kinds: dict[str, str] = {}
    for group in MODEL_OUTPUT_GROUPS:
        for label in param_value(params, "POINT", group, []) or []:
            label = str(label).strip()
            if label:
                kinds.setdefault(label, group)
    return kinds


def _model_output_units(params, kinds: dict[str, str]) -> dict[str, str]:
    units = {}
    for group in sorted(set(kinds.values())):
        unit = first_text(params, "POINT", MODEL_OUTPUT_GROUPS[group])
        if unit:
            units[group] = unit
    return units


def _analog_data(params, analogs: np.ndarray, point_rate: float, c3d) -> AnalogData | None:
    n_channels, n_samples = analogs.shape[1], analogs.shape[2]
    if n_channels == 0 or n_samples == 0:
        return None
    rate = first_number(params, "ANALOG", "RATE") or float(c3d["header"]["analogs"]["frame_rate"])
    labels = tuple(_unique(param_labels(params, "ANALOG", n_channels)))
    units_list = [str(u).strip() for u in (param_value(params, "ANALOG", "UNITS", []) or [])]
    units = tuple((units_list + [""] * n_channels)[:n_channels])
    return AnalogData(labels=labels, units=units, rate_hz=float(rate or point_rate),
                      values=np.ascontiguousarray(analogs[0].T))


# --------------------------------------------------------------------------- events, subject


def _events(params, start_time: float) -> tuple[Event, ...]:
    used = int(first_number(params, "EVENT", "USED") or 0)
    if used == 0:
        return ()
    labels = list(param_value(params, "EVENT", "LABELS", []) or [])
    contexts = list(param_value(params, "EVENT", "CONTEXTS", []) or [])
    times = np.asarray(param_value(params, "EVENT", "TIMES", np.zeros((2, 0))), dtype=float)
    if times.ndim == 1:
        times = np.vstack([np.zeros_like(times), times])
    n = min(used, len(labels), times.shape[1] if times.ndim == 2 else 0)
    events = []
    for i in range(n):
        seconds = 60.0 * times[0, i] + times[1, i]
        context = str(contexts[i]).strip() if i < len(contexts) else "General"
        # times are float32 in the file (about 7 digits): keep microseconds
        events.append(Event(str(labels[i]).strip(), context, round(seconds - start_time, 6)))
    return tuple(sorted(events, key=lambda e: (e.time_s, e.context, e.label)))


def _subject(params) -> Subject:
    name = first_text(params, "SUBJECTS", "NAMES")
    mass = None
    height = None
    for group, key in (("PROCESSING", "Bodymass"), ("SUBJECTS", "MASS"), ("SUBJECT", "MASS"),
                       ("SUBJECT", "WEIGHT"), ("PROCESSING", "BODYMASS")):
        value = first_number(params, group, key)
        if value is not None and value > 0:
            mass = value
            break
    for group, key in (("PROCESSING", "Height"), ("SUBJECTS", "HEIGHT"), ("SUBJECT", "HEIGHT"),
                       ("PROCESSING", "HEIGHT")):
        value = first_number(params, group, key)
        if value is not None and value > 0:
            # Vicon's Plug-in Gait stores the height in mm; no subject is 3 m tall.
            height = value / 1000.0 if value > 3.0 else value
            break
    return Subject(name=name, mass_kg=mass, height_m=height)


# --------------------------------------------------------------------------- writing


def write_c3d(path: str | Path, capture: Capture, transducer_depth_m: float = 0.04) -> None:
    """Write a capture as a C3D file (Z up, mm, float format), atomically.

    Markers and unlabelled points are written in mm, model outputs as they are (their
    group and unit recorded in ``POINT``), events, subject mass and height
    (``PROCESSING:Bodymass`` kg, ``Height`` mm), and each force plate as a type-2 platform
    whose six channels (N, N mm, at a transducer ``transducer_depth_m`` under the surface
    centre) reproduce its ground reaction. A capture that is not Z-up is converted first
    (to Z up, X forward). Other analog channels are written only when there are no plates.

    Raises
    ------
    DataMismatchError
        Plates without corners, or plate rates that are not a whole multiple of the
        marker rate.
    """
    import ezc3d

    if capture.axes.up.lstrip("+") != "Z":
        capture = convert_capture(capture, up="Z", forward="X")
    c3d = ezc3d.c3d()
    n_frames = capture.n_frames
    point_arrays = [capture.markers * 1000.0]
    labels = list(capture.marker_labels)
    for name, values in capture.unlabelled_points.items():
        point_arrays.append(values[:, None, :] * 1000.0)
        labels.append(name)
    for name, values in capture.model_outputs.items():
        point_arrays.append(np.asarray(values, dtype=float)[:, None, :])
        labels.append(name)
    xyz = np.concatenate(point_arrays, axis=1) if point_arrays else np.zeros((n_frames, 0, 3))
    missing = ~np.isfinite(xyz).all(axis=2)
    xyz = np.where(missing[:, :, None], 0.0, xyz)
    points = np.ones((4, xyz.shape[1], n_frames))
    points[:3] = np.transpose(xyz, (2, 1, 0))
    c3d["parameters"]["POINT"]["RATE"]["value"] = [float(capture.rate_hz)]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = labels
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c3d["data"]["points"] = points
    c3d["data"]["meta_points"]["residuals"] = np.where(missing.T, -1.0, 0.0)[None, :, :]
    c3d["data"]["meta_points"]["camera_masks"] = np.zeros((7, xyz.shape[1], n_frames), bool)
    _write_model_output_groups(c3d, capture)
    _write_analogs(c3d, capture, transducer_depth_m)
    for event in capture.events:
        c3d.add_event(
            time=[0, float(event.time_s + capture.start_time_s)],
            context=event.context, label=event.label,
        )
    _write_subject(c3d, capture)
    _write_trial_range(c3d, capture.first_frame, n_frames)
    c3d["header"]["points"]["first_frame"] = max(int(capture.first_frame) - 1, 0)
    with atomic_path(path, suffix=".c3d") as tmp:
        c3d.write(str(tmp))


def _write_model_output_groups(c3d, capture: Capture) -> None:
    groups: dict[str, list[str]] = {}
    for name, kind in capture.model_output_kinds.items():
        groups.setdefault(kind, []).append(name)
    for kind, names in groups.items():
        c3d.add_parameter("POINT", kind, names)
        unit = capture.model_output_units.get(kind)
        if unit and kind in MODEL_OUTPUT_GROUPS:
            c3d.add_parameter("POINT", MODEL_OUTPUT_GROUPS[kind], [unit])


def _write_subject(c3d, capture: Capture) -> None:
    subject = capture.subject
    if subject.mass_kg is not None:
        c3d.add_parameter("PROCESSING", "Bodymass", [float(subject.mass_kg)])
    if subject.height_m is not None:
        c3d.add_parameter("PROCESSING", "Height", [float(subject.height_m) * 1000.0])
    if subject.name:
        c3d.add_parameter("SUBJECTS", "NAMES", [subject.name])


def _write_trial_range(c3d, first_frame: int, n_frames: int) -> None:
    """TRIAL:ACTUAL_START_FIELD/END_FIELD as two 16-bit words each (as Vicon writes), and
    POINT:LONG_FRAMES, so that files of more than 65,535 frames keep their length."""
    first = max(int(first_frame), 1)
    last = first + n_frames - 1
    for name, value in (("ACTUAL_START_FIELD", first), ("ACTUAL_END_FIELD", last)):
        words = [value & 0xFFFF, value >> 16]
        _int_parameter(c3d, "TRIAL", name, [w - 0x10000 if w >= 0x8000 else w for w in words])
    if n_frames > 0xFFFF:
        c3d.add_parameter("POINT", "LONG_FRAMES", [float(n_frames)])


def _write_analogs(c3d, capture: Capture, depth: float) -> None:
    plates = capture.force_plates
    n_frames = capture.n_frames
    if not plates:
        analog = capture.analog
        if analog is not None and analog.values.shape[1] and n_frames:
            ratio = analog.values.shape[0] / n_frames
            if ratio >= 1 and float(ratio).is_integer():
                c3d["parameters"]["ANALOG"]["RATE"]["value"] = [float(analog.rate_hz)]
                c3d["parameters"]["ANALOG"]["LABELS"]["value"] = list(analog.labels)
                c3d["parameters"]["ANALOG"]["UNITS"]["value"] = list(analog.units)
                c3d["data"]["analogs"] = analog.values.T[None, :, :]
        return
    rate = plates[0].rate_hz
    ratio = rate / capture.rate_hz
    if not float(ratio).is_integer() or any(p.rate_hz != rate for p in plates):
        raise DataMismatchError(
            "force plates must share one rate, a whole multiple of the marker rate",
            item="force_plates",
        )
    n_samples = int(round(ratio)) * n_frames
    channels, labels, units, corners, origins = [], [], [], [], []
    for k, plate in enumerate(plates):
        if not np.isfinite(plate.corners).all() or plate.n_samples != n_samples:
            raise DataMismatchError(
                f"force plate {plate.name} has no corners or not {n_samples} samples",
                item=plate.name, hint="Only plates read from a C3D file can be written.",
            )
        channels.append(type2_channels(plate, depth))
        labels += [f"{q}{k + 1}" for q in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")]
        units += ["N", "N", "N", "Nmm", "Nmm", "Nmm"]
        corners.append(plate.corners.T * 1000.0)
        origins.append([0.0, 0.0, depth * 1000.0])
    values = np.concatenate(channels, axis=1)  # (N, 6 * plates), N and N mm
    values[:, np.tile(np.arange(6) >= 3, len(plates))] *= 1000.0
    c3d["parameters"]["ANALOG"]["RATE"]["value"] = [float(rate)]
    c3d["parameters"]["ANALOG"]["LABELS"]["value"] = labels
    c3d["parameters"]["ANALOG"]["UNITS"]["value"] = units
    c3d["data"]["analogs"] = values.T[None, :, :]
    n = len(plates)
    _int_parameter(c3d, "FORCE_PLATFORM", "USED", [n])
    _int_parameter(c3d, "FORCE_PLATFORM", "TYPE", [2] * n)
    _int_parameter(c3d, "FORCE_PLATFORM", "ZERO", [1, 0])
    _int_parameter(c3d, "FORCE_PLATFORM", "CHANNEL", np.arange(1, 6 * n + 1).reshape(n, 6).T)
    c3d.add_parameter("FORCE_PLATFORM", "CORNERS", np.stack(corners, axis=2))
    c3d.add_parameter("FORCE_PLATFORM", "ORIGIN", np.array(origins).T)


def _int_parameter(c3d, group: str, name: str, values) -> None:
    """An integer parameter (ezc3d's ``add_parameter`` stores Python numbers as floats)."""
    from ezc3d import ezc3d as swig

    array = np.asarray(values, dtype=int)
    parameter = swig.Parameter(name, "")
    parameter.set(swig.VecInt([int(v) for v in array.ravel(order="F")]), list(array.shape))
    c3d["parameters"].add_parameter(group, parameter)


