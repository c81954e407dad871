"""A trial's motion as its syntheses need it, saved beside the trial's analysis.

``musclemotion batch`` writes :func:`~.synthesis_inputs.analysis_source` of each analysed
trial into ``<trial>/synthesis_source/`` so that a later batch can synthesise a new or a
failed pair without reading and fitting the capture again. Three files, no pickles:

- ``model.mmodel.json``: the model as analysed (scaled to the subject), :mod:`.model_file`;
- ``motion.npz``: ``times`` (N,), s; ``q``, ``qd``, ``qdd`` (N, n), rad / m (per s, per
  s^2); and each external load's ``load<i>_times``, ``_force``, ``_point``, ``_torque``;
- ``source.json``: the format and its version, the clock, the floor (m), the notes and
  warnings, the capture's events, the plates' contacts and the loads' names and bodies.

Numbers are stored exactly (float64 arrays; JSON floats round-trip), so a source read back
gives the boundary conditions the analysis itself gives.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from musclemotion.core.capture import Event, ExternalLoad
from musclemotion.core.errors import InputFileError
from musclemotion.core.external_loads import PlateContact

from .atomic import atomic_open
from .model_file import read_model_file, write_model_file
from .synthesis_inputs import MotionSource

FOLDER = "synthesis_source"
FORMAT = "musclemotion-synthesis-source"
FORMAT_VERSION = 1
MODEL_FILE = "model.mmodel.json"
ARRAYS_FILE = "motion.npz"
DESCRIPTION_FILE = "source.json"
_LOAD_ARRAYS = ("times", "force", "point", "torque")


def write_synthesis_source(source: MotionSource, folder: str | Path) -> Path:
    """Write ``source`` into ``folder/synthesis_source/`` (each file atomically).

    Returns
    -------
    Path
        The ``synthesis_source`` folder.

    Raises
    ------
    ValueError
        A model the model file cannot hold (a function with no plain-data form, a NaN).
    OSError
    """
    out = Path(folder) / FOLDER
    out.mkdir(parents=True, exist_ok=True)
    write_model_file(out / MODEL_FILE, source.model)
    arrays = {"times": source.times, "q": source.q, "qd": source.qd, "qdd": source.qdd}
    for i, load in enumerate(source.loads):
        for name in _LOAD_ARRAYS:
            value = getattr(load, name)
            if value is not None:
                arrays[f"load{i}_{name}"] = value
    with atomic_open(out / ARRAYS_FILE, "wb") as handle:
        np.savez(handle, **{k: np.asarray(v, dtype=float) for k, v in arrays.items()})
    described = {
        "format": FORMAT, "format_version": FORMAT_VERSION, "clock": source.clock,
        "floor": source.floor, "notes": list(source.notes), "warnings": list(source.warnings),
        "events": [[e.label, e.context, e.time_s] for e in source.events],
        "contacts": [[c.plate, c.start_s, c.end_s, c.foot, c.distance]
                     for c in source.contacts],
        "loads": [{"name": load.name, "body": load.body,
                   "force_expressed_in": load.force_expressed_in,
                   "point_expressed_in": load.point_expressed_in} for load in source.loads],
    }
    with atomic_open(out / DESCRIPTION_FILE) as handle:
        json.dump(described, handle, indent=1, allow_nan=True)
        handle.write("\n")
    return out


def read_synthesis_source(folder: str | Path) -> MotionSource:
    """The source :func:`write_synthesis_source` wrote into ``folder``.

    Raises
    ------
    InputFileError
        Missing, unreadable or inconsistent files, or another format version (naming the
        file; the caller analyses the trial again instead).
    """
    out = Path(folder) / FOLDER
    path = out / DESCRIPTION_FILE
    try:
        described = json.loads(path.read_text(encoding="utf-8"))
        if (described.get("format"), described.get("format_version")) != (FORMAT,
                                                                          FORMAT_VERSION):
            raise InputFileError(f"is not a {FORMAT} file of version {FORMAT_VERSION}",
                                 path=path)
        model = read_model_file(out / MODEL_FILE)
        path = out / ARRAYS_FILE
        with np.load(path, allow_pickle=False) as stored:
            arrays = {name: stored[name] for name in stored.files}
        path = out / DESCRIPTION_FILE
        loads = tuple(
            ExternalLoad(name=d["name"], body=d["body"],
                         **{k: arrays.get(f"load{i}_{k}") for k in _LOAD_ARRAYS},
                         force_expressed_in=d["force_expressed_in"],
                         point_expressed_in=d["point_expressed_in"])
            for i, d in enumerate(described["loads"]))
        source = MotionSource(
            model=model, times=arrays["times"], q=arrays["q"], qd=arrays["qd"],
            qdd=arrays["qdd"], clock=float(described["clock"]),
            events=tuple(Event(str(a), str(b), float(t)) for a, b, t in described["events"]),
            contacts=tuple(PlateContact(str(p), float(a), float(b), f, float(d))
                           for p, a, b, f, d in described["contacts"]),
            loads=loads,
            floor=None if described["floor"] is None else float(described["floor"]),
            notes=tuple(described["notes"]), warnings=tuple(described["warnings"]))
    except InputFileError:
        raise
    except FileNotFoundError:
        raise InputFileError("not found", path=path) from None
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as error:
        raise InputFileError(f"cannot be read back ({type(error).__name__}: {error})",
                             path=path) from None
    n = len(model.coordinates)
    if not (source.q.shape == source.qd.shape == source.qdd.shape == (len(source.times), n)):
        raise InputFileError(f"holds coordinates of shape {source.q.shape}, not "
                             f"({len(source.times)}, {n})", path=out / ARRAYS_FILE)
    return source
