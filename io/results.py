"""Write an analysis to disk in OpenSim's file formats and column names.

Files (each written atomically):

- ``kinematics.mot``: the IK coordinates at the marker frames, degrees for rotations
  (as OpenSim's ``ik.mot``);
- ``marker_errors.sto``: ``total_squared_error``, ``marker_error_RMS``,
  ``marker_error_max`` per frame (as OpenSim's ``ik_marker_errors.sto``), m;
- ``inverse_dynamics.sto``: ``<coordinate>_moment`` / ``<coordinate>_force`` (as
  ``id.sto``);
- ``muscle_forces.sto`` and ``activations.sto`` where muscles were computed;
- ``zmp.sto``: ``zmp_x/y/z``, ``cop_x/y/z``, ``inside_support`` (0/1), ``stability`` (N m);
- ``summary.json``: frames, marker errors, residuals, seconds per step, versions.

Times are written on the file's own clock (the capture's ``start_time_s`` added).
"""

from __future__ import annotations

import json
import platform
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from musclemotion.core.pipeline import AnalysisResult, residual_about_root

from .atomic import atomic_open
from .storage import Table, write_storage


def _version(package: str) -> str | None:
    try:
        return version(package)
    except PackageNotFoundError:
        return None


def versions() -> dict:
    """Versions of musclemotion and the libraries its numbers depend on."""
    return {
        "musclemotion": _version("musclemotion"),
        "numpy": np.__version__,
        "scipy": _version("scipy"),
        "python": platform.python_version(),
    }


def generalized_force_labels(result: AnalysisResult) -> tuple[str, ...]:
    """``<coordinate>_moment`` or ``<coordinate>_force``, as OpenSim's ID tool names them
    (``_moment`` for rotational coordinates only; coupled ones count as forces)."""
    return tuple(
        f"{c.name}_{'moment' if c.kind == 'rotational' else 'force'}"
        for c in result.model.coordinates
    )


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.nanmean(np.square(values)))) if values.size else float("nan")


def summary(result: AnalysisResult, start_time_s: float = 0.0) -> dict:
    """The numbers a lab checks first, as plain JSON-able values."""
    ik = result.ik
    residual = result.residual
    s = result.balance.stability
    zmp_cop = np.linalg.norm(result.balance.zmp - result.balance.cop, axis=1)
    out = {
        "frames": int(ik.q.shape[0]),
        "kinetics_frames": int(result.times.size),
        "time_range_s": [float(ik.times[0] + start_time_s), float(ik.times[-1] + start_time_s)],
        "model": result.model.name,
        "marker_rms_m": {"mean": float(np.nanmean(ik.rms_error)),
                         "max": float(np.nanmax(ik.rms_error))},
        "marker_max_error_m": float(np.nanmax(ik.max_error)),
        "worst_marker": max(set(ik.worst_marker), key=ik.worst_marker.count)
        if ik.worst_marker else None,
        "frames_over_rms_threshold": int(np.count_nonzero(ik.rms_flagged)),
        "frames_over_max_threshold": int(np.count_nonzero(ik.max_flagged)),
        "ik_not_converged_frames": np.flatnonzero(~ik.converged).tolist(),
        "missing_markers": list(ik.missing_markers),
        "unused_markers": list(ik.unused_markers),
        "residual_force_rms_n": _rms(np.linalg.norm(residual[:, 3:], axis=1)),
        "residual_moment_rms_nm": _rms(np.linalg.norm(residual[:, :3], axis=1)),
        # about the pelvis origin, where OpenSim reports pelvis moments and the app grades
        "residual_moment_about_pelvis_rms_nm": _rms(np.linalg.norm(
            residual_about_root(result)[:, :3], axis=1)),
        "ground_reactions": result.ground.source,
        "zmp_cop_distance_rms_m": _rms(zmp_cop[np.isfinite(zmp_cop)]),
        "zmp_inside_fraction": float(np.mean(s.inside[s.in_contact])) if s.in_contact.any()
        else None,
        "seconds": {k: round(v, 6) for k, v in result.seconds.items()},
        "seconds_total": round(sum(result.seconds.values()), 6),
        "warnings": list(result.warnings),
        "versions": versions(),
    }
    muscles = result.muscles
    if muscles is not None:
        out["muscles"] = muscles.summary() if hasattr(muscles, "summary") else {}
    return out


def write_analysis(result: AnalysisResult, out_dir: str | Path, start_time_s: float = 0.0,
                   extra_summary: dict | None = None) -> list[Path]:
    """Write every result file of an analysis into ``out_dir``; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model = result.model
    ik = result.ik
    written: list[Path] = []

    def store(name: str, table: Table, title: str, in_degrees: bool = False) -> None:
        path = out / name
        write_storage(path, table, in_degrees=in_degrees, name=title)
        written.append(path)

    # OpenSim converts only rotational coordinates to degrees (coupled ones stay as is).
    rotational = tuple(c.kind == "rotational" for c in model.coordinates)
    store("kinematics.mot", Table(ik.times + start_time_s, model.coordinate_names, ik.q,
                                  angular=rotational), "Coordinates", in_degrees=True)
    errors = ik.marker_errors
    total_sq = np.nansum(np.square(errors), axis=1)
    store("marker_errors.sto",
          Table(ik.times + start_time_s,
                ("total_squared_error", "marker_error_RMS", "marker_error_max"),
                np.column_stack([total_sq, ik.rms_error, ik.max_error])),
          "Model Marker Errors from IK")
    kin_times = result.times + start_time_s
    store("inverse_dynamics.sto",
          Table(kin_times, generalized_force_labels(result), result.tau),
          "Inverse Dynamics Generalized Forces")
    bal = result.balance
    zmp_table = np.column_stack([bal.zmp, bal.cop, bal.stability.inside.astype(float),
                                 bal.stability.s])
    store("zmp.sto", Table(kin_times, ("zmp_x", "zmp_y", "zmp_z", "cop_x", "cop_y", "cop_z",
                                       "inside_support", "stability"), zmp_table),
          "Zero Moment Point")
    muscles = result.muscles
    if muscles is not None:
        # As OpenSim's static optimisation: muscles then actuators, forces in N (N m),
        # activations beside the actuators' controls.
        names = tuple(muscles.muscle_names) + tuple(muscles.actuator_names)
        forces = np.column_stack([muscles.tendon_force, muscles.actuator_force])
        store("muscle_forces.sto", Table(kin_times, names, forces), "ModelForces")
        acts = np.column_stack([muscles.activation, muscles.actuator_control])
        store("activations.sto", Table(kin_times, names, acts), "Static Optimization")
    info = summary(result, start_time_s)
    if extra_summary:
        info.update(extra_summary)
    path = out / "summary.json"
    with atomic_open(path) as handle:
        json.dump(info, handle, indent=2, allow_nan=True)
        handle.write("\n")
    written.append(path)
    return written
