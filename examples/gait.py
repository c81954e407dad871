"""The paper's gait (section 5.3): a half cycle of walking for the adult and the child body.

Two frames of OpenSim's walking example (``gait2354_walk``, subject01: OpenSim 4.6's IK
result, 60 Hz) 0.1 s before the left foot leaves the ground and 0.1 s after it lands again
(the contact events from the force plates; a treadmill walk, so the stance foot moves
back with the belt, 1.1 m/s, and the synthesised one does too, between its captured
boundary poses), carried onto the paper's 94-muscle body by
coordinate name (the pelvis translations scaled by the hip heights), and synthesised under
minimum muscle action -- for the adult body at the subject's height and mass and for the
paper's child (its segments in a child's proportions, PCSA a tenth of the adult's). The
paper: "the sinusoidal trajectory of the pelvis ... The sinusoidal trajectory of the pelvis
were also observed in the real motion data"; the child's "trajectory has an arched shape
in contrast with the sinusoidal shape of the adult one. Greater swing of the center of
gravity was observed in the child gait."

Run ``python examples/gait.py`` (a few minutes); it prints, for each body, the vertical
pelvis trajectory's shape (how much of it a single sine over the half cycle explains, and
how high its middle is above its ends), its RMS difference from the captured pelvis, and
the centre of mass's lateral sway, and writes the motions into ``examples/output/``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from paper_common import com, reference_folder  # noqa: E402

from musclemotion.core.synthesis import SynthesisSettings, synthesize  # noqa: E402
from musclemotion.core.synthesis.boundary import (  # noqa: E402
    BoundaryState,
    boundary_conditions,
    boundary_states,
    events_from_plate_contacts,
    transfer_state,
)

SUBJECT = {"height_m": 1.80, "mass_kg": 72.6}  # subject01 (gait2354 README: 72.6 kg)
BEFORE, AFTER = 0.1, 0.1  # s before the left foot-off and after the left foot-strike


def captured_walk():
    """The captured coordinates (6 Hz low-pass, with derivatives), the gait2354 model and
    the left foot's off and strike times from the force plates."""
    from musclemotion.core.axes import convert_capture
    from musclemotion.core.external_loads import assign_plates_to_feet
    from musclemotion.core.kinematic_derivatives import coordinate_kinematics
    from musclemotion.io.capture_reader import read_capture
    from musclemotion.io.coordinates import read_coordinates
    from musclemotion.io.osim_model import read_osim

    folder = reference_folder() / "gait2354_walk"
    source = read_osim(folder / "subject01_simbody.osim")
    read = read_coordinates(source, folder / "opensim_4.6" / "ik.mot")
    times, q = read.times, read.q
    kin = coordinate_kinematics(times, q, 6.0)
    capture = read_capture(folder / "subject01_walk1.trc",
                           grf=folder / "subject01_walk1_grf.mot",
                           external_loads=folder / "subject01_walk1_grf.xml")
    plates = convert_capture(capture, "Y", "X").force_plates
    _, contacts = assign_plates_to_feet(source, kin.q, kin.times, plates)
    events = events_from_plate_contacts(contacts, kin.times[0], kin.times[-1])
    off = next(e.time for e in events if e.foot == "left" and e.kind == "off")
    strike = next(e.time for e in events if e.foot == "left" and e.kind == "strike"
                  and e.time > off)
    return source, kin, (off, strike), contacts


def half_cycle(body: str = "default"):
    """The model, the half cycle's boundary conditions on it and the captured walk
    (``captured_walk``'s four values)."""
    from musclemotion.core.builtin_model import child_model, default_model

    source, kin, (off, strike), contacts = captured_walk()
    model = default_model(**SUBJECT) if body == "default" else child_model()
    start, end = boundary_states(kin.times, kin.q, off - BEFORE, strike + AFTER,
                                 qd=kin.qd, qdd=kin.qdd)
    notes = []
    states = []
    for state in (start, end):
        moved, n = transfer_state(source, model, state, floor=0.0)
        states.append(moved)
        notes += list(n)
    events = events_from_plate_contacts(contacts, start.time, end.time)
    boundary = boundary_conditions(model, states[0], states[1], events=events,
                                   notes=tuple(dict.fromkeys(notes)))
    return model, boundary, (source, kin, (off, strike), contacts)


def run(body: str = "default", harmonics: int = 3, samples: int = 21,
        max_iterations: int = 60, criterion: str = "muscle-action",
        out: Path | None = None, **settings) -> dict:
    """Synthesise the half cycle on the ``"default"`` (adult) or ``"child"`` body."""
    from musclemotion.core.builtin_model.anthropometry import CHILD_REFERENCE

    model, boundary, (source, kin, _, _) = half_cycle(body)
    start, end = boundary.start, boundary.end
    stature = SUBJECT["height_m"] if body == "default" else CHILD_REFERENCE["stature_m"]
    settings = SynthesisSettings(criterion=criterion, harmonics=harmonics, samples=samples,
                                 max_iterations=max_iterations, **settings)
    between = (kin.times >= start.time - 1e-9) & (kin.times <= end.time + 1e-9)
    # the captured motion on this body: the optimiser may start from it (initial="auto")
    moved = np.array([transfer_state(source, model, BoundaryState(
        t, kin.q[i], kin.qd[i], kin.qdd[i]), floor=0.0)[0].q
        for i, t in enumerate(kin.times) if between[i]])
    began = time.perf_counter()
    result = synthesize(model, boundary, settings, reference=(kin.times[between], moved),
                        output_times=kin.times[between])
    motion = result.motion
    ty = model.coordinate_index("pelvis_ty")
    captured = moved[:, ty]
    y = motion.q[:, ty]
    c = com(model, motion.q)
    report = {
        "pelvis_height_m": y,
        "captured_pelvis_height_m": captured,
        "pelvis_rms_difference_m": float(np.sqrt(np.mean((y - captured) ** 2))),
        "pelvis_shape_m": sine_components(motion.times, y),
        "captured_shape_m": sine_components(motion.times, captured),
        "pelvis_arch_m": arch(y),
        "com_lateral_sway_m": float(np.ptp(c[:, 2])),
        # sway over stature: the child is smaller, so the paper's "greater swing" is
        # compared in body sizes
        "com_lateral_sway_per_height": float(np.ptp(c[:, 2]) / stature),
        "zmp_inside_fraction": motion.zmp_inside_fraction,
        "seconds": time.perf_counter() - began,
        "events": [(e.foot, e.kind, round(e.time - start.time, 3)) for e in boundary.events],
        "result": result,
    }
    if out is not None:
        from musclemotion.io.synthesis_results import write_synthesis

        write_synthesis(result, Path(out) / f"gait_{body}_{criterion}")
    return report


def sine_components(times: np.ndarray, y: np.ndarray) -> dict:
    """The shape of ``y`` about the straight line between its ends: least-squares
    amplitudes (m) of a half sine (one arch, ``sin(pi u)``) and of a full sine (up then
    down, ``sin(2 pi u)``) over the interval, and the fraction of the variance the two
    explain."""
    t = (times - times[0]) / (times[-1] - times[0])
    r = y - (y[0] + (y[-1] - y[0]) * t)
    A = np.stack([np.sin(np.pi * t), np.sin(2 * np.pi * t)], axis=1)
    coef, *_ = np.linalg.lstsq(A, r, rcond=None)
    total = float(np.sum(r * r))
    explained = float(1.0 - np.sum((r - A @ coef) ** 2) / total) if total > 0 else 1.0
    return {"half_sine": float(coef[0]), "full_sine": float(coef[1]),
            "explained": explained}


def arch(y: np.ndarray) -> float:
    """Height of the trajectory's middle above the straight line between its ends, m."""
    mid = y.size // 2
    return float(y[mid] - 0.5 * (y[0] + y[-1]))


def main() -> None:
    out = Path(__file__).resolve().parent / "output"
    for body in ("default", "child"):
        r = run(body, out=out)
        shape, cap = r["pelvis_shape_m"], r["captured_shape_m"]
        print(f"gait, {body:>7}: pelvis height arch {100 * r['pelvis_arch_m']:+.1f} cm "
              f"(half sine {100 * shape['half_sine']:+.1f} cm, full sine "
              f"{100 * shape['full_sine']:+.1f} cm; captured {100 * cap['half_sine']:+.1f} / "
              f"{100 * cap['full_sine']:+.1f} cm), RMS difference from "
              f"the captured pelvis {100 * r['pelvis_rms_difference_m']:.1f} cm; centre of mass "
              f"sways {100 * r['com_lateral_sway_m']:.1f} cm sideways "
              f"({100 * r['com_lateral_sway_per_height']:.2f} % of its height); ZMP inside at "
              f"{100 * r['zmp_inside_fraction']:.0f} % of frames; {r['seconds']:.0f} s")
    print(f"motions written to {out}")


if __name__ == "__main__":
    main()
