"""Static optimisation: OpenSim's and ours on the same trial, one run.

    .venv/bin/python benchmarks/bench_so.py [gait2392_walk|gait2354_walk ...] [--repeat N]
                                            [--no-opensim]

OpenSim (the ``opensim`` package, optional) runs ``setup_SO.xml`` (AnalyzeTool with
StaticOptimization) from a temporary copy of the files it needs, OpenSim's own IK result
standing in as ``ResultsIK/subject01_walk1_ik.mot``. Ours does the same work from the
same files: the setup's 6 Hz filtering and derivatives, the ground reactions, inverse
dynamics, muscle paths (lengths, speeds, moment arms), the muscles' force per control and
the optimisation with the setup's actuators and exponent. Prints wall times per step,
the ratio, the agreement with OpenSim's forces (muscles peaking above 10% of f0, over the
frames both could solve), the paper's criterion for comparison, and how the muscle-force
step grows, in time and traced memory, for captures 10 and 100 times longer (the trial
repeated). Nothing is written outside a temporary folder.
"""

from __future__ import annotations

import re
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
from bench_common import (
    REFERENCE,
    best_of,
    opensim_or_none,
    read_trial,
    reference_missing,
    run_tool,
    trial_copy,
    trial_parser,
)

from musclemotion.core.dynamics import newton_euler
from musclemotion.core.external_loads import body_wrenches
from musclemotion.core.kinematic_derivatives import coordinate_kinematics
from musclemotion.core.muscle_geometry import muscle_geometry, path_table
from musclemotion.core.static_opt import muscle_forces
from musclemotion.io.opensim_setup import read_so_setup
from musclemotion.io.osim_model import read_actuators
from musclemotion.io.storage import read_storage


def run_opensim(folder: Path):
    """Time OpenSim's AnalyzeTool + StaticOptimization (model loading included) on a
    temporary copy; returns (seconds, forces table) or None without the package."""
    osim = opensim_or_none()
    if osim is None:
        return None
    names = [p.name for p in folder.iterdir()
             if p.is_file() and p.suffix in (".osim", ".xml", ".mot")]
    with trial_copy(folder, names, "bench_so_") as tmp:
        seconds, tool = run_tool(tmp, lambda: osim.AnalyzeTool(str(tmp / "setup_SO.xml")))
        results = tmp / tool.getResultsDir()
        forces = next(p for p in results.iterdir() if re.search(r"_force\.sto$", p.name))
        table = read_storage(forces, angular=())
    return seconds, table


def run_ours(folder: Path, repeat: int) -> dict:
    start = time.perf_counter()
    setup = read_so_setup(folder / "setup_SO.xml")
    model, ik, loads = read_trial(folder)
    actuators = [a for p in setup.force_set_files for a in read_actuators(p)]
    out = dict(model=model, setup=setup, actuators=actuators, read=time.perf_counter() - start)
    steps = {}
    steps["filter+derivatives"], kin = best_of(lambda: coordinate_kinematics(
        ik.times, ik.q, setup.lowpass_cutoff_frequency, setup.time_range), repeat)
    steps["external loads"], applied = best_of(
        lambda: body_wrenches(model, kin.q, kin.times, loads), repeat)
    steps["inverse dynamics"], ne = best_of(
        lambda: newton_euler(model, kin.q, kin.qd, kin.qdd, applied.wrench), repeat)
    table = path_table(model)
    steps["muscle paths"], geo = best_of(
        lambda: muscle_geometry(model, kin.q, kin.qd, table=table), repeat)
    steps["static optimisation"], res = best_of(lambda: muscle_forces(
        model, kin.q, kin.qd, ne.tau, criterion="activation",
        exponent=setup.activation_exponent, actuators=actuators, geometry=geo,
        times=kin.times), repeat)
    out["paper_s"], out["paper"] = best_of(lambda: muscle_forces(
        model, kin.q, kin.qd, ne.tau, criterion="pcsa", actuators=actuators, geometry=geo),
        repeat)
    out.update(kin=kin, tau=ne.tau, geo=geo, result=res, steps=steps)
    return out


def agreement(ours: dict, table) -> tuple[int, float, float]:
    res, model = ours["result"], ours["model"]
    keep = np.ones(res.tendon_force.shape[0], bool)
    keep[list(res.infeasible_frames)] = False
    times = np.asarray(table.time)
    worst_c, worst_r, n = 1.0, 0.0, 0
    for j, name in enumerate(res.muscle_names):
        ref = np.interp(ours["kin"].times, times, table.column(name))[keep]
        peak = ref.max()
        if peak <= 0.1 * model.muscles[j].max_isometric_force:
            continue
        ours_j = res.tendon_force[keep, j]
        worst_c = min(worst_c, float(np.corrcoef(ref, ours_j)[0, 1]))
        worst_r = max(worst_r, float(np.sqrt(np.mean((ref - ours_j) ** 2)) / peak))
        n += 1
    return n, worst_c, worst_r


def scaling(ours: dict, repeat: int):
    """The muscle-force step from q, qd and tau (paths computed block by block inside)."""
    model, kin, tau = ours["model"], ours["kin"], ours["tau"]
    rows = []
    for factor in (1, 10, 100):
        q, qd, tt = (np.tile(a, (factor, 1)) for a in (kin.q, kin.qd, tau))

        def run(q=q, qd=qd, tt=tt):
            return muscle_forces(model, q, qd, tt, criterion="activation",
                                 exponent=ours["setup"].activation_exponent,
                                 actuators=ours["actuators"])

        seconds, _ = best_of(run, max(1, repeat // (10 * factor)))
        tracemalloc.start()
        run()
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        rows.append((factor, q.shape[0], seconds, peak))
    return rows


def main(argv=None) -> int:
    parser = trial_parser(__doc__, repeat=10)
    parser.add_argument("--no-opensim", action="store_true", help="skip OpenSim's run")
    args = parser.parse_args(argv)
    if reference_missing():
        return 2
    for trial in args.trials:
        folder = REFERENCE / trial
        ours = run_ours(folder, args.repeat)
        res = ours["result"]
        frames, muscles = res.tendon_force.shape
        print(f"\n{trial}: {frames} frames, {muscles} muscles, "
              f"{len(res.actuator_names)} actuators, "
              f"{int(res.constrained.sum())} constrained coordinates")
        print(f"  ours   read files          {1e3 * ours['read']:8.1f} ms")
        for name, seconds in ours["steps"].items():
            print(f"  ours   {name:20s}{1e3 * seconds:8.1f} ms")
        compute = sum(ours["steps"].values())
        total = compute + ours["read"]
        print(f"  ours   total               {1e3 * total:8.1f} ms "
              f"({1e3 * compute:.1f} ms without reading files)")
        print(f"  ours   paper's criterion   {1e3 * ours['paper_s']:8.1f} ms (instead of "
              f"OpenSim's; {len(ours['paper'].infeasible_frames)} infeasible frames)")
        print(f"  frames OpenSim's problem cannot satisfy: {list(res.infeasible_frames)}")
        osim = None if args.no_opensim else run_opensim(folder)
        if osim is None:
            print("  OpenSim not run: no comparison")
        else:
            seconds, table = osim
            so_s = ours["steps"]["static optimisation"]
            print(f"  OpenSim AnalyzeTool + StaticOptimization {seconds:8.3f} s")
            print(f"  ratio OpenSim / ours: {seconds / total:6.0f}x (with file reading), "
                  f"{seconds / compute:6.0f}x (computation), "
                  f"{seconds / so_s:6.0f}x (optimisation step alone)")
            n, corr, rms = agreement(ours, table)
            print(f"  agreement with this run's so_force.sto ({n} muscles above 10% f0): "
                  f"worst correlation {corr:.4f}, worst RMS {100 * rms:.2f}% of peak")
        print("  scaling of the muscle-force step from q, qd, tau (trial repeated):")
        for factor, n, seconds, peak in scaling(ours, args.repeat):
            print(f"    x{factor:<4d} {n:6d} frames  {seconds:8.3f} s  "
                  f"{1e6 * seconds / n:7.1f} us/frame  peak memory {peak / 2**20:6.1f} MiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
