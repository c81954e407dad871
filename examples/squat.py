"""The paper's squat (section 5.1): minimum muscle action lifts the heels, minimum torque not.

The rise from the bottom of a squat to standing of ``squat_subject4`` (a real capture,
100 Hz; the subject's own OpenSim model for the inverse kinematics), carried onto the
paper's 94-muscle body at the subject's height and mass by coordinate name, with the soles
levelled (the capture's feet are pitched a few degrees on the flat floor) and the postures
taken at rest. The same boundary conditions are then synthesised under minimum muscle
action and under minimum torque; the paper: "Using the minimum muscle action criteria, the
human model first stands on the toes, extend the knees, and then land the soles on the
ground again. On the other hand, when the minimum torque criteria is used, the sole
consistently contacts with the ground."

Run ``python examples/squat.py`` (about a minute); it prints the largest heel lift under
each criterion and writes both motions (OpenSim .mot) into ``examples/output/``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from paper_common import heel_lift, reference_folder  # noqa: E402

from musclemotion.core.builtin_model import default_model  # noqa: E402
from musclemotion.core.synthesis import SynthesisSettings, synthesize  # noqa: E402
from musclemotion.core.synthesis.boundary import (  # noqa: E402
    boundary_conditions,
    boundary_states,
    level_feet,
    transfer_state,
)

#: The rise: the bottom of the first squat to standing (s, on the capture's clock).
RISE = (1.40, 2.30)
SUBJECT = {"height_m": 1.70, "mass_kg": 62.6}  # squat_subject4: 62.6 kg (README)


def captured_postures(rise=RISE):
    """The two postures on the built-in body, and the notes of their transfer."""
    from musclemotion.core.pipeline import AnalysisSettings, analyze
    from musclemotion.io.capture_reader import read_capture
    from musclemotion.io.osim_model import read_osim

    folder = reference_folder() / "squat_subject4"
    capture = read_capture(folder / "squats1.trc", grf=folder / "squats1_grf.mot",
                           external_loads=folder / "squats1_external_forces.xml")
    subject_model = read_osim(folder / "optimized_scale_and_markers.osim")
    analysis = analyze(subject_model, capture,
                       AnalysisSettings(start_s=rise[0] - 0.3, end_s=rise[1] + 0.3,
                                        muscles=False))
    kin = analysis.kinematics
    start, end = boundary_states(kin.times, kin.q, *rise, accelerations="zero",
                                 qd=kin.qd, qdd=kin.qdd)
    body = default_model(**SUBJECT)
    notes = []
    states = []
    for state in (start, end):
        moved, n = transfer_state(subject_model, body, state, floor=0.0)
        levelled, _ = level_feet(body, moved, floor=0.0)
        states.append(levelled)
        notes += list(n)
    return body, states[0], states[1], tuple(dict.fromkeys(notes))


def run(harmonics: int = 3, samples: int = 21, max_iterations: int = 60,
        criteria=("muscle-action", "torque"), out: Path | None = None) -> dict:
    """Synthesise the rise under each criterion; returns the measurements."""
    body, start, end, notes = captured_postures()
    boundary = boundary_conditions(body, start, end, notes=notes)
    report = {}
    for criterion in criteria:
        settings = SynthesisSettings(criterion=criterion, harmonics=harmonics,
                                     samples=samples, max_iterations=max_iterations)
        began = time.perf_counter()
        result = synthesize(body, boundary, settings)
        lift = heel_lift(body, result.motion.q)
        report[criterion] = {
            "max_heel_lift_m": float(lift.max()),
            "heel_lift_m": lift,
            "seconds": time.perf_counter() - began,
            "zmp_inside_fraction": result.motion.zmp_inside_fraction,
            "result": result,
        }
        if out is not None:
            from musclemotion.io.synthesis_results import write_synthesis

            write_synthesis(result, Path(out) / f"squat_{criterion}")
    return report


def main() -> None:
    out = Path(__file__).resolve().parent / "output"
    report = run(out=out)
    for criterion, r in report.items():
        print(f"squat, {criterion:>13}: largest heel lift {1000 * r['max_heel_lift_m']:5.1f} mm, "
              f"ZMP inside at {100 * r['zmp_inside_fraction']:.0f} % of frames, "
              f"{r['seconds']:.1f} s")
    print(f"motions written to {out}")


if __name__ == "__main__":
    np.set_printoptions(precision=3, suppress=True)
    main()
