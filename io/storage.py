"""OpenSim tables (.mot, .sto): read and write.

Layout: header lines (an optional name, then ``key=value`` lines and free text) until a line
``endheader``; then a tab-separated row of column labels starting with ``time``; then one
row of numbers per time. ``inDegrees=yes`` means rotational columns are in degrees; inside
the program they are radians, so the reader converts the angular columns and the writer
converts them back when asked to write degrees.

Which columns are angular is not in the file. By default a column is angular in a file that
is ``inDegrees=yes`` unless its label says it is a translation, force, moment, torque,
position, point or speed of one (OpenSim naming: ``pelvis_tx``, ``pelvis_X``,
``ground_force_vx``, ``ground_force_px``, ``ground_torque_x``, ``ground_force_1_mx``,
``hip_flexion_r_moment``...). Pass ``angular=`` (the model's rotational coordinates, or an
empty tuple) to decide it yourself.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from musclemotion.core.errors import InputFileError

from .atomic import atomic_open
from .text_table import numeric_rows, read_lines, split_fields

_NOT_ANGULAR = re.compile(
    r"(_t[xyz](?:$|[_/])"          # translational coordinates (pelvis_tx, pelvis_tx/value)
    r"|_[XYZ]$"                    # BodyKinematics positions (pelvis_X)
    r"|force|torque|moment|power|length|activation|error"
    r"|_[vpm][xyz]$"               # GRF components (ground_force_vx, _px, _1_mx)
    r"|^center_of_mass|_com_)",
    re.IGNORECASE,
)


def is_angular_label(label: str) -> bool:
    """Whether a column is angular in an ``inDegrees=yes`` file, by OpenSim's naming."""
    return not _NOT_ANGULAR.search(label)


@dataclass(frozen=True)
class Table:
    """An OpenSim table, angles in radians.

    Attributes
    ----------
    time : ndarray, shape (N,)
        s.
    labels : tuple of str, length C
        Column labels, time excluded.
    data : ndarray, shape (N, C)
        Angular columns in rad, others as the file gives them.
    metadata : dict of str to str
        The header's ``key=value`` pairs.
    in_degrees : bool
        Whether the file said ``inDegrees=yes``.
    angular : tuple of bool, length C
        Which columns were (or, written in degrees, would be) converted.
    name : str
        The header's first line where it is a name.
    """

    time: np.ndarray
    labels: tuple[str, ...]
    data: np.ndarray
    metadata: dict[str, str] = field(default_factory=dict)
    in_degrees: bool = False
    angular: tuple[bool, ...] = ()
    name: str = ""

    @property
    def n_rows(self) -> int:
        return int(self.data.shape[0])

    def column(self, label: str) -> np.ndarray:
        """One column, shape (N,); raises ``KeyError`` naming a missing label."""
        try:
            return self.data[:, self.labels.index(label)]
        except ValueError:
            raise KeyError(label) from None


def read_storage(
    path: str | Path,
    angular: Iterable[str] | Callable[[str], bool] | None = None,
) -> Table:
    """Read a .mot or .sto file.

    Parameters
    ----------
    path : str or Path
    angular : iterable of str, callable, or None
        Columns to convert from degrees when the file is ``inDegrees=yes``: a collection
        of labels, a predicate on the label, or None for :func:`is_angular_label`.

    Raises
    ------
    InputFileError
        Missing file, no ``endheader``, no time column, rows whose number of values does
        not match the labels, ``nRows``/``nColumns`` that do not match the table, values
        that are not numbers.
    """
    path = Path(path)
    lines = read_lines(path, "not an OpenSim table (it is not text)")
    end = next((i for i, line in enumerate(lines) if line.strip().lower() == "endheader"), None)
    if end is None:
        raise InputFileError(
            "not an OpenSim table: no 'endheader' line", path=path,
            hint="A .mot/.sto file has header lines, 'endheader', then labelled columns.",
        )
    name, metadata = _header(lines[:end])
    label_index = next((i for i in range(end + 1, len(lines)) if lines[i].strip()), None)
    if label_index is None:
        raise InputFileError("no column labels after 'endheader'", path=path)
    labels = _split_labels(lines[label_index])
    if not labels or labels[0].lower() != "time":
        raise InputFileError(
            f"line {label_index + 1}: the first column must be 'time', not "
            f"{labels[0] if labels else 'nothing'!r}", path=path,
        )
    rows = [(i + 1, lines[i]) for i in range(label_index + 1, len(lines)) if lines[i].strip()]
    values = numeric_rows(path, rows, len(labels), f"but the labels name {len(labels)} columns",
                          "The columns do not match the header; export the file again.")
    _check_counts(path, metadata, values.shape[0], len(labels))
    in_degrees = metadata.get("inDegrees", "no").strip().lower() in ("yes", "true", "1")
    column_labels = tuple(labels[1:])
    mask = _angular_mask(column_labels, angular)
    data = values[:, 1:].copy()
    if in_degrees and any(mask):
        data[:, np.array(mask)] = np.deg2rad(data[:, np.array(mask)])
    return Table(
        time=values[:, 0].copy(), labels=column_labels, data=data, metadata=metadata,
        in_degrees=in_degrees, angular=mask, name=name,
    )


def _header(lines: list[str]) -> tuple[str, dict[str, str]]:
    name = ""
    metadata: dict[str, str] = {}
    for index, line in enumerate(lines):
        text = line.strip()
        if "=" in text:
            key, _, value = text.partition("=")
            metadata[key.strip()] = value.strip()
        elif index == 0 and text:
            name = text
    return name, metadata


def _split_labels(line: str) -> list[str]:
    fields = split_fields(line)
    while fields and fields[-1] == "":
        fields.pop()
    return fields


def _check_counts(path: Path, metadata: dict[str, str], n_rows: int, n_columns: int) -> None:
    for key, actual, what in (("nRows", n_rows, "rows"), ("nColumns", n_columns, "columns")):
        if key not in metadata:
            continue
        try:
            stated = int(float(metadata[key]))
        except ValueError:
            raise InputFileError(f"{key}={metadata[key]!r} is not a number", path=path) from None
        if stated != actual:
            raise InputFileError(
                f"the header says {key}={stated} but the table has {actual} {what}",
                path=path, hint="The columns do not match the header; export the file again.",
            )


def _angular_mask(labels: tuple[str, ...], angular) -> tuple[bool, ...]:
    if angular is None:
        return tuple(is_angular_label(label) for label in labels)
    if callable(angular):
        return tuple(bool(angular(label)) for label in labels)
    chosen = set(angular)
    return tuple(label in chosen for label in labels)


def write_storage(
    path: str | Path,
    table: Table,
    in_degrees: bool | None = None,
    name: str | None = None,
) -> None:
    """Write a table in OpenSim's layout, atomically.

    ``name``, ``version=1``, ``nRows``, ``nColumns`` (time included), ``inDegrees``,
    ``endheader``, then tab-separated labels and rows, time first. Angular columns
    (``table.angular``) are written in degrees when ``in_degrees`` (default: as the table
    was read).
    """
    in_degrees = table.in_degrees if in_degrees is None else in_degrees
    data = np.array(table.data, dtype=float, copy=True)
    mask = np.array(table.angular, dtype=bool) if table.angular else np.zeros(data.shape[1], bool)
    if in_degrees and mask.any():
        data[:, mask] = np.rad2deg(data[:, mask])
    values = np.column_stack([np.asarray(table.time, dtype=float), data])
    with atomic_open(path) as handle:
        handle.write(f"{name or table.name or Path(path).name}\n")
        handle.write("version=1\n")
        handle.write(f"nRows={values.shape[0]}\n")
        handle.write(f"nColumns={values.shape[1]}\n")
        handle.write(f"inDegrees={'yes' if in_degrees else 'no'}\n")
        handle.write("endheader\n")
        handle.write("\t".join(("time",) + tuple(table.labels)) + "\n")
        np.savetxt(handle, values, fmt="%.10g", delimiter="\t")
