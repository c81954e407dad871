"""The paper's kick (section 5.2): an unstable final posture stabilised first, then the
anticipatory postural adjustment before the foot leaves the ground.

The paper's 94-muscle body stands on both feet, side by side 9 mm apart (hips adducted
4 degrees, knees bent 25, its centre of mass over the feet), and, 0.5 s later, holds its
right leg forward (hip flexed 60 degrees, knee bent 30) with the trunk upright and the
pelvis where it was: on the left foot alone, a posture whose centre of mass is outside
the support foot. (The paper's figures give the postures only as drawings; these are
ours. With the feet 3 cm apart, the centre of mass cannot reach the left foot in the
0.1 s before lift-off with the ZMP inside the feet: the linear inverted pendulum's
capture point stays outside it.) The right foot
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
from scipy.optimize import brentq

sys.path.insert(0, str(Path(__file__).resolve().parent))

from paper_common import at_rest, com  # noqa: E402

from musclemotion.core.builtin_model import default_model  # noqa: E402
from musclemotion.core.synthesis import SynthesisSettings, synthesize  # noqa: E402
from musclemotion.core.synthesis.boundary import boundary_conditions  # noqa: E402
from musclemotion.core.synthesis.phases import GaitEvent  # noqa: E402
from musclemotion.core.synthesis.postures import leg_posture  # noqa: E402
from musclemotion.core.zmp import contact_point_positions, default_feet  # noqa: E402

DURATION = 0.5  # s (paper)
LIFT_OFF = 0.1  # s after the start (paper)
DEG = np.pi / 180.0
KNEE_BEND = 25 * DEG
ADDUCTION = 4 * DEG  # the feet side by side, touching


def _standing(model, hip: float) -> np.ndarray:
    """Both feet flat and close together (hips adducted 5 degrees), knees bent 25 degrees,
    the hips flexed by ``hip`` (rad) and the ankles so that the soles stay flat."""
    return leg_posture(model, hip_deg=np.degrees(hip), knee_deg=np.degrees(KNEE_BEND),
                       ankle_deg=np.degrees(KNEE_BEND - hip),
                       adduction_deg=np.degrees(ADDUCTION))


def postures(model):
    """The standing start and the kicking end (rad / m).

    The start stands with its centre of mass over the feet, 40 % of their length in front
    of the heels (a quiet stance, slightly back of mid-foot), found by the hip flexion;
    the end holds the right leg forward (hip flexed 60 degrees, knee bent 30), the rest of
    the body as it was: on the left foot alone its centre of mass is outside that foot.
    """
    feet = default_feet(model)

    def com_ahead(hip: float) -> float:
        q = _standing(model, hip)
        x = contact_point_positions(model, q[None], feet)[0][0, :, 0]
        return float(com(model, q[None])[0, 0] - (x.min() + 0.4 * (x.max() - x.min())))

    start = _standing(model, brentq(com_ahead, -20 * DEG, 40 * DEG))
    index = model.coordinate_index
    end = start.copy()
    end[index("hip_flexion_r")] = 60 * DEG
    end[index("knee_angle_r")] = -30 * DEG
    end[index("ankle_angle_r")] = -10 * DEG
    end[index("hip_adduction_r")] = 0.0
    return start, end


def run(harmonics: int = 3, samples: int = 21, max_iterations: int = 60,
        criterion: str = "muscle-action", out: Path | None = None,
        balance_weight: float | None = None, **settings) -> dict:
    """Synthesise the kick; returns the measurements."""
    body = default_model()
    q0, q1 = postures(body)
    boundary = boundary_conditions(body, at_rest(0.0, q0), at_rest(DURATION, q1),
                                   events=(GaitEvent(LIFT_OFF, "right", "off"),),
                                   initial_contact=(True, True))
    extra = dict(settings)
    if balance_weight is not None:
        extra["balance_weight"] = balance_weight
    settings = SynthesisSettings(criterion=criterion, harmonics=harmonics, samples=samples,
                                 max_iterations=max_iterations, **extra)
    began = time.perf_counter()
    result = synthesize(body, boundary, settings)
    motion = result.motion
    times = motion.times
    c = com(body, motion.q)
    i_off = int(np.argmin(np.abs(times - LIFT_OFF)))
    left_foot = np.mean([p.offset for p in result.boundary.feet[1].points], axis=0)
    # the capture point (the linear inverted pendulum's: c + v / omega, omega =
    # sqrt(g / h)) at lift-off, against the support foot's width: where the body would
    # come to rest over its support, whether or not the centre of mass is there yet
    c_dot = np.gradient(c, times, axis=0)
    height = c[i_off, 1] - result.boundary.floor
    capture = c[i_off, 2] + c_dot[i_off, 2] / np.sqrt(9.80665 / height)
    sole, owner = contact_point_positions(body, motion.q[i_off][None], result.boundary.feet)
    support_z = sole[0, owner == 1, 2]
    lateral = body.coordinate_index("lumbar_bending")
    end_adj = next(a for a in result.adjustments if a.which == "end")
    report = {
        "end_posture_adjusted": end_adj.needed,
        "end_zmp_outside_before_m": end_adj.distance_before,
        "end_zmp_outside_after_m": end_adj.distance_after,
        # z is to the right: the support (left) foot is at negative z
        "com_shift_to_support_at_lift_off_m": float(c[0, 2] - c[i_off, 2]),
        "com_speed_to_support_at_lift_off_m_s": float(-c_dot[i_off, 2]),
        "capture_point_at_lift_off_m": float(capture),
        "support_foot_width_at_lift_off_m": (float(support_z.min()), float(support_z.max())),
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
          f"{100 * r['com_shift_to_support_at_lift_off_m']:.1f} cm towards the support foot "
          f"at {100 * r['com_speed_to_support_at_lift_off_m_s']:.0f} cm/s (capture point "
          f"z {100 * r['capture_point_at_lift_off_m']:.1f} cm, the support foot from "
          f"{100 * r['support_foot_width_at_lift_off_m'][0]:.1f} to "
          f"{100 * r['support_foot_width_at_lift_off_m'][1]:.1f} cm), "
          f"the trunk bends {r['trunk_bending_at_lift_off_deg']:.1f} deg "
          f"(lumbar_bending), the pelvis {100 * r['pelvis_shift_to_support_at_lift_off_m']:.1f} "
          f"cm; ZMP inside at {100 * r['zmp_inside_fraction']:.0f} % of frames, "
          f"{r['seconds']:.1f} s")
    print(f"motion written to {out}")


if __name__ == "__main__":
    main()
