"""Inverse kinematics: OpenSim's InverseKinematicsTool and ours on the same trial, one run.

    .venv/bin/python benchmarks/bench_ik.py [gait2392_walk|gait2354_walk ...] [--repeat N]
                                            [--longer 10 100]

OpenSim (the ``opensim`` package, optional) runs ``setup_IK.xml`` from a temporary copy of
the model, the TRC and the setup. Ours does the same work from the same files: the TRC
read, the IK tasks of the setup, every frame of the time range. Prints wall times (best
of ``--repeat``), the ratio, the agreement (largest coordinate RMS difference, mean
marker RMS of both), and how our time grows for captures 10 and 100 times longer (the
trial repeated back and forth so that it stays continuous). Reads ``../shared/reference``
(or ``$MUSCLEMOTION_REFERENCE``); nothing is written outside a temporary folder.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from bench_common import REFERENCE, best_of, opensim_or_none, run_tool, trial_copy, trial_parser

from musclemotion.core.ik import solve_ik
from musclemotion.io.opensim_setup import read_ik_setup
from musclemotion.io.osim_model import read_osim
from musclemotion.io.storage import read_storage
from musclemotion.io.trc import read_trc

NEEDED = ("subject01_simbody.osim", "subject01_walk1.trc", "setup_IK.xml")


def run_opensim(folder: Path):
    """Time OpenSim's IK tool (model loading included) on a temporary copy; returns
    (seconds, coordinates table, marker-error table) or None without opensim."""
    osim = opensim_or_none()
    if osim is None:
        return None
    with trial_copy(folder, NEEDED, "bench_ik_", ik_result=False) as tmp:
        seconds, tool = run_tool(tmp,
                                 lambda: osim.InverseKinematicsTool(str(tmp / "setup_IK.xml")))
        motion = read_storage(tmp / tool.getOutputMotionFileName())
        errors = next(tmp.rglob("*_ik_marker_errors.sto"), None)
        errors = read_storage(errors, angular=()) if errors is not None else None
    return seconds, motion, errors


def run_ours(folder: Path, repeat: int):
    """Read the setup, model and TRC and solve every frame, as OpenSim's tool does."""
    def once():
        setup = read_ik_setup(folder / "setup_IK.xml")
        model = read_osim(setup.model_file)
        capture = read_trc(setup.marker_file)
        t0, t1 = setup.time_range
        keep = (capture.times >= t0 - 1e-9) & (capture.times <= t1 + 1e-9)
        result = solve_ik(model, capture.marker_labels, capture.markers[keep],
                          times=capture.times[keep], marker_weights=setup.marker_weights,
                          coordinate_tasks=setup.coordinate_tasks, accuracy=setup.accuracy)
        return model, capture, setup, result
    return best_of(once, repeat)


def longer(model, capture, setup, factor: int, repeat: int) -> float:
    """Seconds of the IK alone on the trial repeated ``factor`` times (forwards then
    backwards, so the motion stays continuous)."""
    t0, t1 = setup.time_range
    x = capture.markers[(capture.times >= t0 - 1e-9) & (capture.times <= t1 + 1e-9)]
    tiles = [x if k % 2 == 0 else x[::-1] for k in range(factor)]
    markers = np.concatenate(tiles, axis=0)
    times = np.arange(markers.shape[0]) / capture.rate_hz

    def once():
        return solve_ik(model, capture.marker_labels, markers, times=times,
                        marker_weights=setup.marker_weights,
                        coordinate_tasks=setup.coordinate_tasks, accuracy=setup.accuracy)
    return best_of(once, repeat)[0]


def compare(model, result, motion) -> float:
    """Largest RMS difference over the unlocked rotational coordinates, degrees."""
    worst = 0.0
    for name in motion.labels:
        if name not in model.coordinate_names:
            continue
        i = model.coordinate_index(name)
        c = model.coordinates[i]
        if c.locked or c.kind != "rotational":
            continue
        theirs = motion.data[:, motion.labels.index(name)]
        rms = np.degrees(np.sqrt(np.mean((result.q[:, i] - theirs) ** 2)))
        worst = max(worst, float(rms))
    return worst


def main(argv=None) -> int:
    parser = trial_parser(__doc__, repeat=3)
    parser.add_argument("--longer", type=int, nargs="*", default=[10, 100])
    args = parser.parse_args(argv)
    for trial in args.trials:
        folder = REFERENCE / trial
        if not folder.is_dir():
            print(f"{trial}: not found under {REFERENCE}")
            continue
        ours_s, (model, capture, setup, result) = run_ours(folder, args.repeat)
        solve_s = longer(model, capture, setup, 1, args.repeat)
        print(f"{trial}: {result.n_frames} frames, {len(result.marker_names)} markers, "
              f"{model.n_coordinates} coordinates")
        print(f"  ours     {ours_s:7.3f} s (IK alone {solve_s:.3f} s, "
              f"{1000 * solve_s / result.n_frames:.2f} ms/frame), mean marker RMS "
              f"{1000 * np.mean(result.rms_error):.3f} mm")
        osim = run_opensim(folder)
        if osim is None:
            print("  opensim  not installed (pip install opensim) -- no ratio")
        else:
            os_s, motion, errors = osim
            line = f"  opensim  {os_s:7.3f} s"
            if errors is not None and "marker_error_RMS" in errors.labels:
                rms = errors.data[:, errors.labels.index("marker_error_RMS")]
                line += f", mean marker RMS {1000 * np.mean(rms):.3f} mm"
            print(line)
            print(f"  ratio    {os_s / ours_s:7.1f}x faster (tool to tool), "
                  f"{os_s / solve_s:.1f}x (IK alone)")
            print(f"  largest rotational coordinate difference {compare(model, result, motion):.3f}"
                  " deg RMS")
        for factor in args.longer:
            s = longer(model, capture, setup, factor, max(1, args.repeat // 2))
            print(f"  {factor:4d}x longer ({factor * result.n_frames} frames): {s:7.3f} s, "
                  f"{s / solve_s / factor:.2f} of linear")
    return 0


if __name__ == "__main__":
    sys.exit(main())
