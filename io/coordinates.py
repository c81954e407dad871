"""A model's coordinates over time from a ``.mot``/``.sto`` file (an IK result)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from musclemotion.core.errors import InputFileError
from musclemotion.core.model import BodyModel

from .storage import read_storage


@dataclass(frozen=True)
class CoordinatesFile:
    """The coordinates a file gives a model.

    Attributes
    ----------
    times : ndarray, shape (N,)
        s, increasing.
    q : ndarray, shape (N, n)
        Every coordinate of the model, rad / m; 0 where the file has no column.
    missing : tuple of str
        The model's coordinates the file has no column for.
    """

    times: np.ndarray
    q: np.ndarray
    missing: tuple[str, ...]


def read_coordinates(model: BodyModel, path: str | Path) -> CoordinatesFile:
    """The model's coordinates from a ``.mot``/``.sto`` file.

    Columns are matched to coordinates by name, or by OpenSim state name
    (``.../<coordinate>/value``); coordinates missing from the file are 0, as OpenSim's
    ``formCompleteStorages`` leaves them.

    Raises
    ------
    InputFileError
        No column is a coordinate of the model, or the times do not increase.
    """
    path = Path(path)
    rotational = {c.name for c in model.coordinates if c.kind == "rotational"}
    table = read_storage(path, angular=lambda label: coordinate_of(label) in rotational)
    q = np.zeros((table.n_rows, model.n_coordinates))
    labels = [coordinate_of(label) for label in table.labels]
    missing = []
    for j, coord in enumerate(model.coordinates):
        if coord.name in labels:
            q[:, j] = table.data[:, labels.index(coord.name)]
        else:
            missing.append(coord.name)
    if len(missing) == model.n_coordinates:
        raise InputFileError(
            f"no column is a coordinate of model {model.name!r}", path=path,
            hint=f"Columns should be named like {model.coordinates[0].name!r}.")
    if table.n_rows < 2 or not np.all(np.diff(table.time) > 0):
        raise InputFileError("times must increase from row to row", path=path)
    return CoordinatesFile(np.asarray(table.time, dtype=float), q, tuple(missing))


def coordinate_of(label: str) -> str:
    """``hip_flexion_r``, ``hip_flexion_r/value`` or ``/jointset/hip_r/hip_flexion_r/value``
    -> ``hip_flexion_r``."""
    parts = [p for p in label.strip().split("/") if p]
    if len(parts) >= 2 and parts[-1] == "value":
        return parts[-2]
    return parts[-1] if parts else label
