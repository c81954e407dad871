"""Write a synthesised motion and its analysis to disk (OpenSim's formats and names).

Files, each written atomically (a reader never sees a half-written one):

- ``synthesized.mot``: every coordinate of the model at the output frames (OpenSim's
  layout, rotational coordinates in degrees);
- ``inverse_dynamics.sto``: ``<coordinate>_moment`` / ``<coordinate>_force``, N m / N;
- ``zmp.sto``: ``zmp_x/y/z`` (m), ``inside_support`` (0/1), ``stability`` (N m),
  ``com_x/y/z`` (m);
- ``muscle_forces.sto`` (N) and ``activations.sto`` where muscles were computed (where
  they were not, such files of an earlier synthesis into the same folder are removed: they
  would describe another motion);
- ``summary.json``: :meth:`SynthesisResult.summary` with ``time_offset_s`` and any extra
  entries.

Times are the motion's own plus ``clock`` (the capture's clock).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .atomic import atomic_open
from .storage import Table, write_storage

#: The files :func:`write_synthesis` always writes (muscle files only with muscles).
SYNTHESIS_FILES = ("synthesized.mot", "inverse_dynamics.sto", "zmp.sto", "summary.json")
#: The files :func:`write_synthesis` writes only where the motion has muscle forces.
MUSCLE_FILES = ("muscle_forces.sto", "activations.sto")


def write_synthesis(result, out_dir: str | Path, clock: float = 0.0,
                    extra_summary: dict | None = None) -> list[Path]:
    """Write the synthesised motion and its analysis into ``out_dir``.

    Parameters
    ----------
    result : SynthesisResult
        From :func:`musclemotion.core.synthesis.synthesize`.
    out_dir : str or Path
        Created if missing; files already there with the same names are replaced, and
        :data:`MUSCLE_FILES` removed where the motion has no muscle forces.
    clock : float
        Added to the motion's times (s) to put them on the capture's clock.
    extra_summary : dict, optional
        Entries added to ``summary.json`` (JSON-able; numpy values are converted).

    Returns
    -------
    list of Path
        The files written, ``summary.json`` last.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model, motion = result.model, result.motion
    t = motion.times + clock
    written: list[Path] = []

    def store(name: str, table, title: str, in_degrees: bool = False) -> None:
        path = out / name
        write_storage(path, table, in_degrees=in_degrees, name=title)
        written.append(path)

    rotational = tuple(c.kind == "rotational" for c in model.coordinates)
    store("synthesized.mot", Table(t, model.coordinate_names, motion.q, angular=rotational),
          "Coordinates", in_degrees=True)
    labels = tuple(f"{c.name}_{'moment' if c.kind == 'rotational' else 'force'}"
                   for c in model.coordinates)
    store("inverse_dynamics.sto", Table(t, labels, motion.tau),
          "Inverse Dynamics Generalized Forces")
    st = motion.stability
    zmp = np.column_stack([motion.zmp, st.inside.astype(float), st.s, motion.com])
    store("zmp.sto", Table(t, ("zmp_x", "zmp_y", "zmp_z", "inside_support", "stability",
                               "com_x", "com_y", "com_z"), zmp), "Zero Moment Point")
    if motion.muscles is not None:
        mus = motion.muscles
        names = tuple(mus.muscle_names) + tuple(mus.actuator_names)
        store("muscle_forces.sto",
              Table(t, names, np.column_stack([mus.tendon_force, mus.actuator_force])),
              "ModelForces")
        store("activations.sto",
              Table(t, names, np.column_stack([mus.activation, mus.actuator_control])),
              "Static Optimization")
    else:
        for name in MUSCLE_FILES:
            (out / name).unlink(missing_ok=True)
    info = result.summary()
    info["time_offset_s"] = clock
    if extra_summary:
        info.update(extra_summary)
    path = out / "summary.json"
    with atomic_open(path) as handle:
        json.dump(info, handle, indent=2, allow_nan=True, default=_json_default)
        handle.write("\n")
    written.append(path)
    return written


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)
