"""Motion synthesis: wall time per criterion, and how it grows with M and with duration.

The motions are synthetic, so the benchmark needs no reference data: the paper's 94-muscle
body rising from a half squat (knees 70 degrees, hips 40, ankles 25; its centre of mass
2 cm inside the heels) to standing, postures at rest, both feet
down; and the paper's kick (``examples/kick.py``: 0.5 s, the right foot off at 0.1 s, the
final posture stabilised first). For each run it prints the stages (iterations, objective
evaluations, seconds) and the whole time; the machine's load changes the seconds, not the
ratios, so the report gives both.

    python benchmarks/bench_synthesis.py            # all tables (a few minutes)
    python benchmarks/bench_synthesis.py criteria   # one table: criteria, harmonics,
                                                    # durations, kick or floor

``floor`` (not in the default run) compares, under minimum muscle action, the paper's
fractions plus the internal wrench (``SynthesisSettings(floor_limits=False)``) with the
default double support within the floor's limits on the 0.5 s and 0.25 s rises.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "examples"))

from musclemotion.core.builtin_model import default_model  # noqa: E402
from musclemotion.core.synthesis import SynthesisSettings, synthesize  # noqa: E402
from musclemotion.core.synthesis.boundary import BoundaryState, boundary_conditions  # noqa: E402
from musclemotion.core.synthesis.postures import leg_posture  # noqa: E402

DEG = np.pi / 180


def squat_rise(model, duration: float):
    """Boundary conditions of a rise from a half squat to standing in ``duration`` s."""
    n = model.n_coordinates
    start = BoundaryState(0.0, leg_posture(model, hip_deg=40, knee_deg=70, ankle_deg=25),
                          np.zeros(n), np.zeros(n))
    end = BoundaryState(duration, leg_posture(model, hip_deg=5, knee_deg=8, ankle_deg=3),
                        np.zeros(n), np.zeros(n))
    return boundary_conditions(model, start, end)


def timed(model, boundary, **settings) -> dict:
    began, cpu = time.perf_counter(), time.process_time()
    result = synthesize(model, boundary, SynthesisSettings(**settings))
    seconds = time.perf_counter() - began
    stages = ", ".join(f"{s.stage} {s.iterations} it/{s.evaluations} ev {s.seconds:.1f} s"
                       for s in result.stages)
    return {"seconds": seconds, "cpu": time.process_time() - cpu, "stages": stages,
            "result": result, "evaluations": sum(s.evaluations for s in result.stages)}


def table(title: str, rows) -> None:
    """Wall time (its ratio to the first row's), this process's CPU time (what the other
    processes on a shared machine do not change as much), evaluations and CPU ms each,
    the criterion's value and the ZMP inside the support area."""
    print(f"\n{title}")
    base = None
    for label, r in rows:
        base = base or r["seconds"]
        per = r["cpu"] / max(r["evaluations"], 1)
        res = r["result"]
        print(f"  {label:<28} {r['seconds']:6.1f} s  (x{r['seconds'] / base:4.2f}, "
              f"CPU {r['cpu']:5.1f} s)  {r['evaluations']:4d} evaluations, "
              f"{1000 * per:5.0f} ms CPU each; J {res.criterion_value:.5g}; "
              f"ZMP inside {100 * res.motion.zmp_inside_fraction:3.0f} %; {r['stages']}")


def criteria(model) -> None:
    boundary = squat_rise(model, 0.5)
    rows = [(c, timed(model, boundary, criterion=c))
            for c in ("muscle-action", "torque", "torque-change", "muscle-work")]
    table(f"0.5 s squat rise, 94 muscles, M = 3, {SynthesisSettings().samples} samples: "
          "time per criterion", rows)


def harmonics(model) -> None:
    boundary = squat_rise(model, 0.5)
    rows = [(f"M = {m}", timed(model, boundary, harmonics=m)) for m in (1, 2, 3, 4, 6)]
    table("0.5 s squat rise, muscle action: growth with the harmonics M", rows)


def durations(model) -> None:
    rows = []
    for duration, samples in ((0.25, 11), (0.5, 21), (1.0, 41)):
        rows.append((f"{duration:.2f} s, {samples} samples",
                     timed(model, squat_rise(model, duration), samples=samples)))
    table("squat rise, muscle action, M = 3, samples every 25 ms: growth with the "
          "motion's length", rows)


def kick(model) -> None:
    boundary = _kick_boundary(model)
    rows = [(c, timed(model, boundary, criterion=c)) for c in ("muscle-action", "torque")]
    table("the paper's kick (0.5 s, single support from 0.1 s, stabilised)", rows)


def _kick_boundary(model):
    import kick as kick_example  # examples/kick.py

    q0, q1 = kick_example.postures(model)
    from paper_common import at_rest

    from musclemotion.core.synthesis.phases import GaitEvent

    return boundary_conditions(model, at_rest(0.0, q0), at_rest(0.5, q1),
                               events=(GaitEvent(0.1, "right", "off"),),
                               initial_contact=(True, True))


def floor(model) -> None:
    rows = []
    for duration, samples in ((0.5, SynthesisSettings().samples), (0.25, 11)):
        boundary = squat_rise(model, duration)
        for limits in (False, True):
            label = f"{duration:.2f} s, {'floor limits' if limits else 'internal wrench'}"
            rows.append((label, timed(model, boundary, samples=samples,
                                      floor_limits=limits)))
    table("squat rise, muscle action, M = 3: double support's split", rows)


def main() -> None:
    which = sys.argv[1:] or ["criteria", "harmonics", "durations", "kick"]
    print(f"bench_synthesis: {os.cpu_count()} CPUs, load average "
          f"{', '.join(f'{v:.2f}' for v in os.getloadavg())}")
    began = time.perf_counter()
    model = default_model()
    print(f"  built-in body: {len(model.muscles)} muscles, {model.n_coordinates} "
          f"coordinates ({time.perf_counter() - began:.1f} s to build)")
    for name in which:
        {"criteria": criteria, "harmonics": harmonics, "durations": durations,
         "kick": kick, "floor": floor}[name](model)


if __name__ == "__main__":
    main()
