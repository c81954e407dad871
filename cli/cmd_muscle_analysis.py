"""``musclemotion muscle-analysis``: OpenSim's MuscleAnalysis and BodyKinematics, our engine.

Reads an OpenSim model and a coordinates file (an IK result, .mot/.sto), prepares the
coordinates as OpenSim's AnalyzeTool does (``lowpass_cutoff_frequency_for_coordinates``:
padding, resampling to a uniform step, third-order Butterworth forwards and backwards;
see :mod:`musclemotion.core.kinematic_derivatives`), and writes in OpenSim's .sto layout:

- ``muscle_length.sto``: every muscle's musculotendon length, m;
- ``moment_arm_<coordinate>.sto``: for each coordinate that some muscle crosses, every
  muscle's moment arm about it, m (0 for muscles that do not cross it);
- ``body_positions.sto``: as BodyKinematics, each body's centre of mass in ground, m,
  and its orientation as body-fixed X-Y-Z angles, degrees, then the whole-body
  centre of mass.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from musclemotion.core.errors import DataMismatchError, InputFileError
from musclemotion.core.kinematic_derivatives import coordinate_kinematics
from musclemotion.core.kinematics import (
    body_com_positions,
    body_fixed_xyz_from_rotation,
    body_transforms,
    center_of_mass,
)
from musclemotion.core.model import BodyModel
from musclemotion.core.muscle_geometry import crossed_coordinates, muscle_geometry
from musclemotion.io.atomic import atomic_open
from musclemotion.io.coordinates import read_coordinates as coordinates_file
from musclemotion.io.osim_model import read_osim
from musclemotion.io.xml_safe import children, parse_xml

MUSCLE_DESCRIPTION = (
    "This analysis gathers basic information about muscles during a simulation (e.g., "
    "forces, tendon lengths, moment arms, etc).\n"
    "Units are S.I. units (second, meters, Newtons, ...)\n"
    "If the header above contains a line with 'inDegrees', this indicates whether "
    "rotational values are in degrees (yes) or radians (no).\n"
)
BODY_DESCRIPTION = (
    "This file contains the kinematics (positions and orientations,\n"
    "velocities and angular velocities, or accelerations and angular accelerations)\n"
    "of the centers of mass of the body segments in model {model}.\n"
    "\n"
    "Body segment orientations are described using body-fixed X-Y-Z Euler angles.\n"
    "\n"
    "Angular velocities and accelerations are expressed in the ground frame.\n"
    "\n"
    "Units are S.I. units (seconds, meters, Newtons, ...)\n"
    "If the header above contains a line with 'inDegrees', this indicates whether "
    "rotational values are in degrees (yes) or radians (no).\n"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("model", type=Path, help="OpenSim model (.osim)")
    parser.add_argument("motion", type=Path,
                        help="coordinates over time (.mot or .sto, e.g. an IK result)")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR",
                        help="folder for the result files (created if missing)")
    parser.add_argument("--lowpass", type=float, default=None, metavar="HZ",
                        help="low-pass the coordinates first, as OpenSim's Analyze tool "
                        "(lowpass_cutoff_frequency_for_coordinates); default: no filter")
    parser.add_argument("--start", type=float, default=None, metavar="S",
                        help="first time to analyse, s (default: the file's first)")
    parser.add_argument("--end", type=float, default=None, metavar="S",
                        help="last time to analyse, s (default: the file's last)")


def run(args: argparse.Namespace) -> int:
    if args.lowpass is not None and not args.lowpass > 0:
        raise DataMismatchError(f"--lowpass must be a frequency above 0 Hz, not {args.lowpass}",
                                hint="Leave it out to analyse the coordinates unfiltered.")
    began = time.perf_counter()
    model = read_osim(args.model)
    if not model.muscles:
        raise InputFileError("the model has no muscles to analyse", path=args.model)
    times, q = read_coordinates(model, args.motion)
    start = times[0] if args.start is None else args.start
    end = times[-1] if args.end is None else args.end
    if not start < end or end < times[0] or start > times[-1]:
        raise DataMismatchError(
            f"--start {start:g} s / --end {end:g} s are not a range within the motion "
            f"({times[0]:g} to {times[-1]:g} s)", path=args.motion)
    kin = coordinate_kinematics(times, q, args.lowpass, (start, end))
    written = write_results(model, kin.times, kin.q, args.out, body_order=_file_body_order(
        args.model, model))
    print(f"muscle-analysis: {len(model.muscles)} muscles, {len(kin.times)} frames "
          f"({kin.times[0]:.3f} to {kin.times[-1]:.3f} s), {len(written)} files in "
          f"{args.out} ({time.perf_counter() - began:.2f} s)")
    return 0


def read_coordinates(model: BodyModel, path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Times (N,) and coordinates (N, n), rad / m, from a .mot/.sto file
    (:func:`musclemotion.io.coordinates.read_coordinates`), saying on stderr which
    coordinates the file lacks (held at 0, as OpenSim does)."""
    read = coordinates_file(model, path)
    if read.missing:
        print(f"muscle-analysis: note: {len(read.missing)} coordinate(s) not in {path.name} "
              f"are held at 0, as OpenSim does: {', '.join(read.missing)}", file=sys.stderr)
    return read.times, read.q


def _file_body_order(path: Path, model: BodyModel) -> list[int]:
    """Bodies in the order of the file's BodySet (OpenSim writes them so), ground left
    out; bodies not found there follow in model order."""
    try:
        root = parse_xml(path)
    except InputFileError:
        root = None
    names: list[str] = []
    if root is not None:
        for body_set in root.iter("BodySet"):
            objects = body_set.find("objects")
            names += [e.get("name", "") for e in children(objects if objects is not None
                                                          else body_set, "Body")]
    index = {n: i for i, n in enumerate(model.body_names)}
    order = [index[n] for n in names if n in index and index[n] != 0]
    return order + [i for i in range(1, len(model.bodies)) if i not in order]


def write_results(model: BodyModel, times: np.ndarray, q: np.ndarray, out: Path,
                  body_order: list[int] | None = None) -> list[Path]:
    """Compute and write the three kinds of result file; returns the paths written."""
    geometry = muscle_geometry(model, q)
    names = list(model.muscle_names)
    written = [out / "muscle_length.sto"]
    write_sto(written[0], "Length", times, names, geometry.length, MUSCLE_DESCRIPTION)
    crossed = sorted(set().union(*(crossed_coordinates(model, m) for m in model.muscles)))
    for c in crossed:
        name = model.coordinates[c].name
        path = out / f"moment_arm_{name}.sto"
        write_sto(path, f"MomentArm_{name}", times, names, geometry.moment_arm[:, :, c],
                  MUSCLE_DESCRIPTION)
        written.append(path)
    labels, values = body_kinematics(model, q, body_order)
    path = out / "body_positions.sto"
    write_sto(path, "Positions", times, labels, values,
              BODY_DESCRIPTION.format(model=model.name), in_degrees=True)
    written.append(path)
    return written


def body_kinematics(model: BodyModel, q: np.ndarray, body_order: list[int] | None = None):
    """BodyKinematics positions: labels and values (F, 6 n_bodies + 3), m and degrees."""
    order = list(range(1, len(model.bodies))) if body_order is None else body_order
    com = body_com_positions(model, q)
    angles = np.rad2deg(body_fixed_xyz_from_rotation(body_transforms(model, q)[..., :3, :3]))
    labels, columns = [], []
    for b in order:
        name = model.bodies[b].name
        labels += [f"{name}_{s}" for s in ("X", "Y", "Z", "Ox", "Oy", "Oz")]
        columns += [com[:, b], angles[:, b]]
    labels += ["center_of_mass_X", "center_of_mass_Y", "center_of_mass_Z"]
    columns.append(center_of_mass(model, q))
    return labels, np.concatenate(columns, axis=1)


def write_sto(path: Path, name: str, times: np.ndarray, labels: list[str], values: np.ndarray,
              description: str, in_degrees: bool = False) -> None:
    """Write a table as OpenSim's Storage::print does (8 decimals, 16 wide), atomically.

    A private writer because :func:`musclemotion.io.storage.write_storage` writes neither
    the description block nor OpenSim's fixed-width numbers."""
    values = np.column_stack([np.asarray(times, dtype=float), np.asarray(values, dtype=float)])
    with atomic_open(path) as handle:
        handle.write(f"{name}\nversion=1\nnRows={values.shape[0]}\n"
                     f"nColumns={values.shape[1]}\ninDegrees={'yes' if in_degrees else 'no'}\n\n")
        handle.write(description)
        handle.write("\nendheader\n")
        handle.write("\t".join(["time", *labels]) + "\n")
        np.savetxt(handle, values, fmt="%16.8f", delimiter="\t")
