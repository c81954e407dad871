"""The paper's kick (section 5.2): an unstable final posture stabilised first, then the
anticipatory postural adjustment before the foot leaves the ground.

The paper's 94-muscle body stands on both feet, close together (hips adducted 3 degrees,
knees and hips slightly bent), and, 0.5 s later, holds its right leg forward (hip flexed
60 degrees, knee bent 30) with the trunk upright and the pelvis where it was: on the left
foot alone, a posture whose centre of mass is outside the support foot. The right foot
leaves the ground 0.1 s after the start. The paper: "Since the final posture is
unstable, the stabilization algorithm has been applied ... Before the lift-off, the trunk
is bent to the side of the support leg to shift the center of gravity."

Run ``python examples/kick.py``; it prints the boundary adjustment, the lateral shift of
the centre of mass towards the support foot and the trunk's lean before lift-off, and
writes the motion into ``examples/output/``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from paper_common import at_rest, com, on_floor  # noqa: E402

from musclemotion.core.builtin_model import default_model  # noqa: E402
from musclemotion.core.synthesis import SynthesisSettings, synthesize  # noqa: E402
from musclemotion.core.synthesis.boundary import boundary_conditions  # noqa: E402
from musclemotion.core.synthesis.phases import GaitEvent  # noqa: E402

DURATION = 0.5  # s (paper)
LIFT_OFF = 0.1  # s after the start (paper)
DEG = np.pi / 180.0


def postures(model):
    """The standing start and the kicking end (rad / m)."""
    q = np.array([c.default for c in model.coordinates])
    index = model.coordinate_index
    for side in ("r", "l"):
        q[index(f"hip_adduction_{side}")] = 3 * DEG  # feet close together
        q[index(f"hip_flexion_{side}")] = 10 * DEG
        q[index(f"knee_angle_{side}")] = -15 * DEG
        q[index(f"ankle_angle_{side}")] = 5 * DEG
    start = on_floor(model, q)
    end = start.copy()
    end[index("hip_flexion_r")] = 60 * DEG
    end[index("knee_angle_r")] = -30 * DEG
    end[index("ankle_angle_r")] = -10 * DEG
    end[index("hip_adduction_r")] = 0.0
    return start, end


def run(harmonics: int = 3, samples: int = 21, max_iterations: int = 60,
        criterion: str = "muscle-action", out: Path | None = None,
        balance_weight: float | None = None) -> dict:
    """Synthesise the kick; returns the measurements."""
    body = default_model()
    q0, q1 = postures(body)
    boundary = boundary_conditions(body, at_rest(0.0, q0), at_rest(DURATION, q1),
                                   events=(GaitEvent(LIFT_OFF, "right", "off"),),
                                   initial_contact=(True, True))
    extra = {} if balance_weight is None else {"balance_weight": balance_weight}
    settings = SynthesisSettings(criterion=criterion, harmonics=harmonics, samples=samples,
                                 max_iterations=max_iterations, **extra)
    began = time.perf_counter()
    result = synthesize(body, boundary, settings)
    motion = result.motion
    times = motion.times
    c = com(body, motion.q)
    i_off = int(np.argmin(np.abs(times - LIFT_OFF)))
    left_foot = np.mean([p.offset for p in result.boundary.feet[1].points], axis=0)
    lateral = body.coordinate_index("lumbar_bending")
    end_adj = next(a for a in result.adjustments if a.which == "end")
    report = {
        "end_posture_adjusted": end_adj.needed,
        "end_zmp_outside_before_m": end_adj.distance_before,
        "end_zmp_outside_after_m": end_adj.distance_after,
        # z is to the right: the support (left) foot is at negative z
        "com_shift_to_support_at_lift_off_m": float(c[0, 2] - c[i_off, 2]),
        "trunk_bending_at_lift_off_deg": float(np.rad2deg(motion.q[i_off, lateral]
                                                          - motion.q[0, lateral])),
        "pelvis_shift_to_support_at_lift_off_m": float(
            motion.q[0, body.coordinate_index("pelvis_tz")]
            - motion.q[i_off, body.coordinate_index("pelvis_tz")]),
        "zmp_inside_fraction": motion.zmp_inside_fraction,
        "seconds": time.perf_counter() - began,
        "result": result,
        "_foot": left_foot,
    }
    if out is not None:
        from musclemotion.io.synthesis_results import write_synthesis

        write_synthesis(result, Path(out) / f"kick_{criterion}")
    return report


def main() -> None:
    out = Path(__file__).resolve().parent / "output"
    r = run(out=out, balance_weight=float(sys.argv[1]) if len(sys.argv) > 1 else None)
    print(f"kick: final posture adjusted {r['end_posture_adjusted']} (ZMP "
          f"{100 * r['end_zmp_outside_before_m']:.1f} cm outside -> "
          f"{100 * r['end_zmp_outside_after_m']:.1f} cm)")
    print(f"kick: before lift-off the centre of mass moves "
          f"{100 * r['com_shift_to_support_at_lift_off_m']:.1f} cm towards the support foot, "
          f"the trunk bends {r['trunk_bending_at_lift_off_deg']:.1f} deg "
          f"(lumbar_bending), the pelvis {100 * r['pelvis_shift_to_support_at_lift_off_m']:.1f} "
          f"cm; ZMP inside at {100 * r['zmp_inside_fraction']:.0f} % of frames, "
          f"{r['seconds']:.1f} s")
    print(f"motion written to {out}")


if __name__ == "__main__":
    main()
