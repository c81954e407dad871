"""Inverse dynamics: OpenSim's InverseDynamicsTool and ours on the same trial, one run.

    .venv/bin/python benchmarks/bench_id.py [gait2392_walk|gait2354_walk ...] [--repeat N]

OpenSim (the ``opensim`` package, optional) runs ``setup_ID.xml`` from a temporary copy of
the files it needs (model, GRF .mot and ExternalLoads .xml, and OpenSim's own IK result as
``ResultsIK/subject01_walk1_ik.mot``, as the setup names it). Ours does the same work from
the same files: the setup's 6 Hz coordinate filtering and differentiation, the external
loads resampled and applied, and the Newton-Euler pass. Prints wall times, the ratio, the
largest difference from OpenSim's output, and how our time grows for captures 10 and 100
times longer (the trial repeated). Reads ``../shared/reference`` (or
``$MUSCLEMOTION_REFERENCE``); nothing is written outside a temporary folder.
"""

from __future__ import annotations

import sys
import time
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
from musclemotion.io.storage import read_storage

NEEDED = ("subject01_simbody.osim", "subject01_walk1_grf.mot", "subject01_walk1_grf.xml",
          "setup_ID.xml")


def run_opensim(folder: Path):
    """Time OpenSim's ID tool (model loading included) on a temporary copy; returns
    (seconds, output table) or None without the opensim package."""
    osim = opensim_or_none()
    if osim is None:
        return None
    with trial_copy(folder, NEEDED, "bench_id_") as tmp:
        seconds, tool = run_tool(tmp, lambda: osim.InverseDynamicsTool(str(tmp / "setup_ID.xml")))
        output = tmp / tool.getResultsDir() / tool.getOutputGenForceFileName()
        out = read_storage(output, angular=())
    return seconds, out


def run_ours(folder: Path, repeat: int):
    start = time.perf_counter()
    model, ik, loads = read_trial(folder)
    read_s = time.perf_counter() - start

    t_kin, kin = best_of(lambda: coordinate_kinematics(ik.times, ik.q, 6.0, (0.0, 2.5)),
                         repeat)
    t_loads, applied = best_of(lambda: body_wrenches(model, kin.q, kin.times, loads), repeat)
    t_ne, ne = best_of(lambda: newton_euler(model, kin.q, kin.qd, kin.qdd, applied.wrench),
                     repeat)
    return dict(model=model, kin=kin, applied=applied, ne=ne, read=read_s, kin_s=t_kin,
                loads_s=t_loads, ne_s=t_ne)


def scaling(ours, repeat: int):
    model, kin, applied = ours["model"], ours["kin"], ours["applied"]
    rows = []
    for factor in (1, 10, 100):
        q, qd, qdd = (np.tile(a, (factor, 1)) for a in (kin.q, kin.qd, kin.qdd))
        ext = np.tile(applied.wrench, (factor, 1, 1))
        seconds, _ = best_of(lambda q=q, qd=qd, qdd=qdd, ext=ext:
                           newton_euler(model, q, qd, qdd, ext), max(1, repeat // factor))
        rows.append((factor, q.shape[0], seconds))
    return rows


def main(argv=None) -> int:
    args = trial_parser(__doc__, repeat=20).parse_args(argv)
    if reference_missing():
        return 2
    for trial in args.trials:
        folder = REFERENCE / trial
        ours = run_ours(folder, args.repeat)
        frames = ours["kin"].times.size
        compute = ours["kin_s"] + ours["loads_s"] + ours["ne_s"]
        print(f"\n{trial}: {frames} frames, {ours['model'].n_coordinates} coordinates")
        print(f"  ours   read files        {1e3 * ours['read']:8.1f} ms")
        print(f"  ours   filter+derivatives{1e3 * ours['kin_s']:8.2f} ms")
        print(f"  ours   external loads    {1e3 * ours['loads_s']:8.2f} ms")
        print(f"  ours   Newton-Euler      {1e3 * ours['ne_s']:8.2f} ms")
        print(f"  ours   total             {1e3 * (compute + ours['read']):8.1f} ms "
              f"({1e3 * compute:.1f} ms without reading files)")
        osim = run_opensim(folder)
        if osim is None:
            print("  opensim package not installed: no comparison")
        else:
            seconds, table = osim
            print(f"  OpenSim InverseDynamicsTool  {seconds:8.3f} s")
            print(f"  ratio OpenSim / ours: {seconds / (compute + ours['read']):6.0f}x "
                  f"(with our file reading), {seconds / compute:6.0f}x (computation), "
                  f"{seconds / ours['ne_s']:6.0f}x (Newton-Euler pass alone)")
            model, tau = ours["model"], ours["ne"].tau
            worst = 0.0
            for j, c in enumerate(model.coordinates):
                label = f"{c.name}_moment" if f"{c.name}_moment" in table.labels \
                    else f"{c.name}_force"
                ref = table.column(label)
                worst = max(worst, float(np.sqrt(np.mean((tau[:, j] - ref) ** 2))))
            print(f"  largest RMS difference from OpenSim's output: {worst:.4f} N m or N")
        print("  scaling of the Newton-Euler pass (trial repeated):")
        for factor, n, seconds in scaling(ours, args.repeat):
            print(f"    x{factor:<4d} {n:6d} frames  {1e3 * seconds:9.2f} ms  "
                  f"{1e6 * seconds / n:6.1f} us/frame")
    return 0


if __name__ == "__main__":
    sys.exit(main())
