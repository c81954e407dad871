"""Muscle analysis: OpenSim's MuscleAnalysis and ours on the gait2392 walking trial, one run.

    .venv/bin/python benchmarks/bench_muscle_analysis.py [gait2392_walk|gait2354_walk] [--repeat N]

OpenSim (the ``opensim`` package, optional) runs the trial's ``setup_MA.xml`` (MuscleAnalysis
with moment arms about 5 coordinates, and BodyKinematics, 6 Hz low-pass) from a temporary
copy of the model, the setup and its own IK result as ``ResultsIK/subject01_walk1_ik.mot``;
then, for a geometry-only figure, an API loop that asks each muscle for its length and its
5 moment arms at each of the same states. Ours: forward kinematics plus every muscle's
length and its moment arms about all coordinates, for the same frames
(:func:`musclemotion.core.muscle_geometry.muscle_geometry`), and, end to end, the whole
``muscle-analysis`` command (model reading, filtering, files written). Prints wall times,
ratios and the largest differences from OpenSim's output. Reads ``../shared/reference``
(or ``$MUSCLEMOTION_REFERENCE``); writes only into temporary folders.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_common import (
    REFERENCE,
    best_of,
    opensim_or_none,
    opensim_poses,
    quiet,
    run_tool,
    trial_copy,
)

from musclemotion.cli.cmd_muscle_analysis import read_coordinates
from musclemotion.cli.main import main as cli_main
from musclemotion.core.kinematic_derivatives import coordinate_kinematics
from musclemotion.core.kinematics import full_coordinates
from musclemotion.core.muscle_geometry import muscle_geometry, path_table
from musclemotion.io.osim_model import read_osim
from musclemotion.io.storage import read_storage

COORDS = ("hip_flexion_r", "hip_adduction_r", "hip_rotation_r", "knee_angle_r", "ankle_angle_r")
SETUP = """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
  <AnalyzeTool name="subject01_walk1">
    <model_file>subject01_simbody.osim</model_file>
    <replace_force_set>false</replace_force_set>
    <results_directory>ResultsMA</results_directory>
    <output_precision>8</output_precision>
    <initial_time>0</initial_time>
    <final_time>2.5</final_time>
    <solve_for_equilibrium_for_auxiliary_states>false</solve_for_equilibrium_for_auxiliary_states>
    <AnalysisSet name="Analyses"><objects>
      <MuscleAnalysis name="MuscleAnalysis">
        <on>true</on><start_time>0</start_time><end_time>2.5</end_time>
        <step_interval>1</step_interval><in_degrees>true</in_degrees>
        <muscle_list>all</muscle_list>
        <moment_arm_coordinate_list>{coords}</moment_arm_coordinate_list>
        <compute_moments>true</compute_moments>
      </MuscleAnalysis>
      <BodyKinematics name="BodyKinematics">
        <on>true</on><start_time>0</start_time><end_time>2.5</end_time>
        <step_interval>1</step_interval><in_degrees>true</in_degrees><bodies>all</bodies>
        <express_results_in_body_local_frame>false</express_results_in_body_local_frame>
      </BodyKinematics>
    </objects><groups /></AnalysisSet>
    <ControllerSet name="Controllers"><objects /><groups /></ControllerSet>
    <external_loads_file /><states_file />
    <coordinates_file>ResultsIK/subject01_walk1_ik.mot</coordinates_file>
    <speeds_file />
    <lowpass_cutoff_frequency_for_coordinates>6</lowpass_cutoff_frequency_for_coordinates>
  </AnalyzeTool>
</OpenSimDocument>
"""


def run_opensim_tool(folder: Path):
    """Time OpenSim's AnalyzeTool on setup_MA (model loading included); returns
    (seconds, length table, {coordinate: moment-arm table}) or None without opensim."""
    osim = opensim_or_none()
    if osim is None:
        return None
    with trial_copy(folder, ["subject01_simbody.osim"], "bench_ma_") as tmp:
        (tmp / "setup_MA.xml").write_text(SETUP.format(coords=" ".join(COORDS)))
        seconds, _ = run_tool(tmp, lambda: osim.AnalyzeTool(str(tmp / "setup_MA.xml")))
        prefix = tmp / "ResultsMA" / "subject01_walk1_MuscleAnalysis_"
        lengths = read_storage(f"{prefix}Length.sto", angular=())
        arms = {c: read_storage(f"{prefix}MomentArm_{c}.sto", angular=()) for c in COORDS}
    return seconds, lengths, arms


def run_opensim_loop(folder: Path, model, q_full):
    """Time an OpenSim API loop doing geometry only: set the coordinates, then each
    muscle's length and its moment arms about the 5 coordinates."""
    osim = opensim_or_none()
    if osim is None:
        return None
    with quiet():
        om = osim.Model(str(folder / "subject01_simbody.osim"))
        state = om.initSystem()
    coords = om.getCoordinateSet()
    handles = [coords.get(c.name) for c in model.coordinates]
    chosen = [coords.get(c) for c in COORDS]
    muscles = om.getMuscles()
    paths = [muscles.get(i).getGeometryPath() for i in range(muscles.getSize())]
    start = time.perf_counter()
    for _ in opensim_poses(om, state, handles, q_full):
        for path in paths:
            path.getLength(state)
            for c in chosen:
                path.computeMomentArm(state, c)
    return time.perf_counter() - start


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trial", nargs="?", default="gait2392_walk")
    parser.add_argument("--repeat", type=int, default=7, help="best of N for our timings")
    args = parser.parse_args(argv)
    folder = REFERENCE / args.trial
    if not folder.is_dir():
        print(f"reference trial not found: {folder}")
        return 1
    model = read_osim(folder / "subject01_simbody.osim")
    times, q = read_coordinates(model, folder / "opensim_4.6" / "ik.mot")
    kin = coordinate_kinematics(times, q, 6.0, (0.0, 2.5))
    table = path_table(model)
    n_frames = len(kin.times)

    ours, geo = best_of(lambda: muscle_geometry(model, kin.q, table=table), args.repeat)
    cold, _ = best_of(lambda: muscle_geometry(model, kin.q), 1)
    with tempfile.TemporaryDirectory(prefix="bench_ma_ours_") as tmp:
        command = ["muscle-analysis", str(folder / "subject01_simbody.osim"),
                   str(folder / "opensim_4.6" / "ik.mot"), "--out", tmp, "--lowpass", "6"]
        with quiet():
            end_to_end, _ = best_of(lambda: cli_main(command), 3)

    print(f"{args.trial}: {len(model.muscles)} muscles, {model.n_coordinates} coordinates, "
          f"{n_frames} frames")
    print(f"ours, FK + lengths + moment arms about all {model.n_coordinates} coordinates: "
          f"{ours * 1e3:.1f} ms (first call, with path set-up: {cold * 1e3:.1f} ms)")
    print(f"ours, whole muscle-analysis command (read, filter, compute, write 19 files): "
          f"{end_to_end:.3f} s")
    result = run_opensim_tool(folder)
    if result is None:
        print("opensim package not installed: no OpenSim timing")
        return 0
    seconds, lengths, arms = result
    print(f"OpenSim AnalyzeTool (MuscleAnalysis with 5 moment-arm coordinates + "
          f"BodyKinematics): {seconds:.2f} s")
    print(f"ratio OpenSim / ours: {seconds / ours:.0f}x (geometry), "
          f"{seconds / end_to_end:.0f}x (whole command)")
    loop = run_opensim_loop(folder, model, full_coordinates(model, kin.q))
    print(f"OpenSim API loop, lengths + 5 moment arms only: {loop:.2f} s; "
          f"ratio {loop / ours:.0f}x")
    names = list(model.muscle_names)
    order = [names.index(n) for n in lengths.labels]
    rows = np.searchsorted(kin.times, lengths.time - 1e-9)
    d_len = np.abs(geo.length[rows][:, order] - lengths.data).max()
    d_arm = max(np.abs(geo.moment_arm[rows][:, order, model.coordinate_index(c)]
                       - arms[c].data).max() for c in COORDS)
    print(f"largest difference from OpenSim: length {d_len * 1e3:.2e} mm, "
          f"moment arm {d_arm * 1e3:.2e} mm (OpenSim prints 8 decimals)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
