"""The whole analysis (IK, ID, SO) against OpenSim's three tools, side by side in one run.

    .venv/bin/python benchmarks/bench_analyze.py [gait2392_walk|gait2354_walk ...]
                                                 [--repeat N] [--longer 10 100]

OpenSim (the ``opensim`` package) runs its IK, ID and SO tools on a temporary copy of the
reference folder's setups (the runners of ``bench_ik.py``, ``bench_id.py`` and
``bench_so.py``). Ours runs :func:`musclemotion.core.pipeline.analyze` on the same trial
with the same marker weights, actuators and criterion (``activation``, exponent 2), model
reading excluded on both sides' compute lines and included in the totals. Prints the
times, the ratio, and how our time and peak traced memory per frame grow for captures 10
and 100 times longer (the trial repeated end to end).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
from bench_common import REFERENCE, best_of, reference_missing, trial_parser

from musclemotion.core.pipeline import AnalysisSettings, analyze
from musclemotion.io.capture_reader import read_capture
from musclemotion.io.opensim_setup import read_ik_setup, read_so_setup
from musclemotion.io.osim_model import read_actuators, read_osim

HERE = Path(__file__).resolve().parent


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, HERE / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def session(folder: Path):
    """Model, capture and settings of a reference trial, as ``analyze`` takes them."""
    ik = read_ik_setup(folder / "setup_IK.xml")
    so = read_so_setup(folder / "setup_SO.xml")
    model = read_osim(folder / "subject01_simbody.osim")
    capture = read_capture(folder / "subject01_walk1.trc",
                           grf=folder / "subject01_walk1_grf.mot",
                           external_loads=folder / "subject01_walk1_grf.xml")
    actuator_file = folder / so.force_set_files[0] if so.force_set_files else None
    actuators = tuple(read_actuators(actuator_file)) if actuator_file else ()
    settings = AnalysisSettings(marker_weights=ik.marker_weights,
                                coordinate_tasks=tuple(ik.coordinate_tasks),
                                criterion="activation", exponent=so.activation_exponent,
                                actuators=actuators, ik_accuracy=ik.accuracy)
    return model, capture, settings


def repeated(capture, factor: int):
    """The capture played ``factor`` times end to end (markers and loads)."""
    n = capture.n_frames
    markers = np.concatenate([capture.markers] * factor)
    period = n / capture.rate_hz
    loads = []
    for load in capture.external_loads:
        reps = [dataclasses.replace(load, times=load.times + k * period) for k in range(factor)]
        loads.append(dataclasses.replace(
            load,
            times=np.concatenate([r.times for r in reps]),
            force=np.concatenate([load.force] * factor),
            point=None if load.point is None else np.concatenate([load.point] * factor),
            torque=None if load.torque is None else np.concatenate([load.torque] * factor)))
    return dataclasses.replace(capture, markers=markers, external_loads=tuple(loads),
                               force_plates=())


def main(argv=None) -> int:
    parser = trial_parser(__doc__, repeat=3, trials=["gait2392_walk"])
    parser.add_argument("--longer", type=int, nargs="*", default=[10, 100])
    parser.add_argument("--no-opensim", action="store_true")
    args = parser.parse_args(argv)
    if reference_missing():
        return 1
    runners = {name: _load(name) for name in ("bench_ik", "bench_id", "bench_so")}
    for trial in args.trials:
        folder = REFERENCE / trial
        print(f"== {trial}")
        start = time.perf_counter()
        model, capture, settings = session(folder)
        read_s = time.perf_counter() - start
        ours_s, result = best_of(lambda m=model, c=capture, s=settings: analyze(m, c, s),
                                 args.repeat)
        steps = ", ".join(f"{k} {v * 1000:.0f} ms" for k, v in result.seconds.items())
        print(f"ours: {ours_s:.3f} s compute ({steps}); reading {read_s:.3f} s")
        if not args.no_opensim:
            osim = {}
            for tool, runner in (("IK", "bench_ik"), ("ID", "bench_id"), ("SO", "bench_so")):
                out = runners[runner].run_opensim(folder)
                if out is None:
                    print("opensim package not installed: no side-by-side run")
                    break
                osim[tool] = out[0]
            if len(osim) == 3:
                total = sum(osim.values())
                print("OpenSim 4.6: " + ", ".join(f"{k} {v:.2f} s" for k, v in osim.items())
                      + f"; total {total:.2f} s")
                print(f"ratio: ours {total / ours_s:.0f}x faster on compute, "
                      f"{total / (ours_s + read_s):.0f}x with our file reading")
        for factor in args.longer:
            long_capture = repeated(capture, factor)
            t, long_result = best_of(
                lambda c=long_capture, m=model, s=settings: analyze(m, c, s), 1)
            tracemalloc.start()  # a second run: tracing slows Python down
            analyze(model, long_capture, settings)
            peak = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
            frames = long_result.ik.q.shape[0]
            print(f"{factor:>4}x longer: {frames} frames, {t:.2f} s ({t / ours_s:.1f}x the "
                  f"time), {1e6 * t / frames:.0f} us/frame, peak traced memory "
                  f"{peak / 2**20:.0f} MiB ({peak / frames / 1024:.1f} KiB/frame)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
