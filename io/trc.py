"""TRC marker files (OpenSim's marker format): read and write.

Layout (tab-separated)::

    PathFileType  4  (X/Y/Z)  name.trc
    DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame ...
    60.00     60.00       151        41          mm     60.00         1                  ...
    Frame#  Time  R.ASIS  <tab> <tab>  L.ASIS ...
            X1    Y1    Z1    X2 ...
    <blank line>
    1  0.000  x  y  z  x  y  z ...

An empty field is a missing marker (NaN). TRC files are Y-up, X-forward (OpenSim's ground);
the reader states ``up="Y"`` and takes the forward axis from the walking direction where
the subject clearly walks (X otherwise). Coordinates are converted to metres from the
``Units`` the header states (mm, cm or m).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from musclemotion.core.axes import convert_capture, infer_convention
from musclemotion.core.capture import Capture
from musclemotion.core.errors import InputFileError

from .atomic import atomic_open
from .text_table import numeric_rows, read_lines, split_fields

TRC_LENGTH_UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}
_REQUIRED = ("DataRate", "NumFrames", "NumMarkers", "Units")


def read_trc(path: str | Path) -> Capture:
    """Read a TRC file into a :class:`Capture` (metres, Y up).

    Raises
    ------
    InputFileError
        Missing file, wrong header (naming the line), rows whose number of values does
        not match the header (naming the line), values that are not numbers.
    """
    path = Path(path)
    lines = read_lines(path, "not a TRC file (it is not text)",
                       "Open a .trc file exported by the motion-capture software.")
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise InputFileError(
            "not a TRC file: line 1 does not start with 'PathFileType'", path=path,
            hint="A TRC file starts with the PathFileType, DataRate and Frame# lines.",
        )
    header = _header_values(path, lines[1], lines[2])
    rate = _positive_number(path, header, "DataRate")
    n_frames = int(_positive_number(path, header, "NumFrames", allow_zero=True))
    n_markers = int(_positive_number(path, header, "NumMarkers"))
    units = header["Units"].strip()
    if units.lower() not in TRC_LENGTH_UNITS:
        raise InputFileError(
            f"line 3: unknown Units {units!r}", path=path, hint="Expected mm, cm or m.",
        )
    labels = _marker_labels(path, lines[3], n_markers)
    n_fields = 2 + 3 * n_markers
    values = numeric_rows(path, _data_rows(lines), n_fields,
                          f"where the header implies {n_fields} (Frame#, Time and 3 per marker)",
                          "The file is ragged or truncated; export it again.")
    if values.shape[0] != n_frames:
        raise InputFileError(
            f"the header says NumFrames={n_frames} but the file has {values.shape[0]} "
            "rows of data", path=path, item="line 3",
        )
    if n_frames == 0:
        raise InputFileError("the TRC file has no frames", path=path)
    markers = values[:, 2:].reshape(n_frames, n_markers, 3) * TRC_LENGTH_UNITS[units.lower()]
    frame_numbers = values[:, 0]
    first_frame = int(frame_numbers[0]) if np.isfinite(frame_numbers[0]) else 1
    start_time = float(values[0, 1]) if np.isfinite(values[0, 1]) else 0.0
    capture = Capture(
        source=path,
        format="trc",
        rate_hz=rate,
        marker_labels=tuple(labels),
        markers=markers,
        first_frame=first_frame,
        original_units=units,
        start_time_s=start_time,
    )
    axes = infer_convention(markers, (), default_up="Y", default_forward="X")
    return dataclasses.replace(capture, axes=axes)


def _header_values(path: Path, keys_line: str, values_line: str) -> dict[str, str]:
    keys = [k for k in split_fields(keys_line) if k]
    values = split_fields(values_line)
    missing = [k for k in _REQUIRED if k not in keys]
    if missing:
        raise InputFileError(
            f"line 2: the header lacks {', '.join(missing)}", path=path,
            hint="Line 2 must name DataRate, CameraRate, NumFrames, NumMarkers, Units...",
        )
    if len(values) < len(keys):
        raise InputFileError(
            f"line 3 has {len(values)} values for the {len(keys)} names of line 2", path=path,
        )
    return dict(zip(keys, values, strict=False))


def _positive_number(path: Path, header: dict, key: str, allow_zero: bool = False) -> float:
    try:
        value = float(header[key])
    except ValueError:
        raise InputFileError(
            f"line 3: {key} is not a number ({header[key]!r})", path=path
        ) from None
    if not np.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        raise InputFileError(f"line 3: {key} must be positive, not {header[key]}", path=path)
    return value


def _marker_labels(path: Path, line: str, n_markers: int) -> list[str]:
    fields = split_fields(line)
    if len(fields) < 2 or fields[0] != "Frame#" or fields[1].lower() != "time":
        raise InputFileError(
            "line 4 must start with 'Frame#' and 'Time'", path=path,
        )
    labels = [f for f in fields[2:] if f]
    if len(labels) != n_markers:
        raise InputFileError(
            f"line 4 names {len(labels)} markers but the header says NumMarkers={n_markers}",
            path=path,
        )
    return labels


def _data_rows(lines: list[str]) -> list[tuple[int, str]]:
    """Non-blank lines after the coordinate-names line, with their 1-based line numbers."""
    return [(number + 1, line) for number, line in enumerate(lines[5:], start=5) if line.strip()]


def write_trc(path: str | Path, capture: Capture, units: str = "mm") -> None:
    """Write the capture's markers as a TRC file (Y up, X forward), atomically.

    A capture in another convention is converted first. Missing samples are written as
    empty fields (OpenSim reads them as NaN).

    Parameters
    ----------
    path : str or Path
    capture : Capture
    units : {"mm", "m", "cm"}
    """
    if units not in TRC_LENGTH_UNITS:
        raise ValueError(f"units must be one of {sorted(TRC_LENGTH_UNITS)}, not {units!r}")
    path = Path(path)
    if (capture.axes.up, capture.axes.forward) != ("Y", "X"):
        capture = convert_capture(capture, up="Y", forward="X")
    n_frames, n_markers = capture.n_frames, capture.n_markers
    rate = f"{capture.rate_hz:.10g}"
    values = capture.markers.reshape(n_frames, 3 * n_markers) / TRC_LENGTH_UNITS[units]
    frames = capture.first_frame + np.arange(n_frames)
    times = capture.start_time_s + np.arange(n_frames) / capture.rate_hz
    with atomic_open(path) as handle:
        handle.write(f"PathFileType\t4\t(X/Y/Z)\t{path.name}\n")
        handle.write("DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\t"
                     "OrigDataStartFrame\tOrigNumFrames\n")
        handle.write(f"{rate}\t{rate}\t{n_frames}\t{n_markers}\t{units}\t{rate}\t"
                     f"{capture.first_frame}\t{n_frames}\n")
        handle.write("Frame#\tTime\t" + "\t".join(f"{m}\t\t" for m in capture.marker_labels))
        handle.write("\n\t\t" + "\t".join(f"X{i}\tY{i}\tZ{i}" for i in range(1, n_markers + 1)))
        handle.write("\n\n")
        for frame, time, row in zip(frames, times, values, strict=True):
            cells = ["" if not np.isfinite(v) else f"{v:.10g}" for v in row]
            handle.write(f"{frame}\t{time:.10g}\t" + "\t".join(cells) + "\n")
