"""The paper's experiments (section 5) with small settings, and the command line.

Each test runs an example of ``examples/`` with few harmonics, samples and iterations, so
that the suite stays fast; the full-size runs (``python examples/<name>.py``) give the
numbers quoted in the examples and reports. Thresholds are the paper's qualitative
results turned into inequalities, with the margins measured on these small settings.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
QUICK = {"harmonics": 2, "samples": 11, "max_iterations": 20}


def _example(name: str):
    sys.path.insert(0, str(EXAMPLES))
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_squat_muscle_action_lifts_the_heels(reference) -> None:
    """Minimum muscle action puts the body on its toes (heels up by more than 1 cm; 29 mm
    measured with these settings, 28.6 mm at full size), minimum torque keeps the soles
    on the floor (under a third of that; 1.1 mm measured)."""
    report = _example("squat").run(**QUICK)
    action = report["muscle-action"]["max_heel_lift_m"]
    torque = report["torque"]["max_heel_lift_m"]
    assert action > 0.01
    assert torque < action / 3
    for r in report.values():  # the boundary postures are met (0.1 deg, 1 deg/s)
        errors = r["result"].boundary_errors()
        for end in errors.values():
            assert end["position_deg"] < 0.1 and end["velocity_deg_s"] < 1.0


def test_kick_stabilises_the_final_posture_and_shifts_the_body() -> None:
    """The final posture (on the left foot, the right leg forward) is unstable and is
    adjusted until its ZMP is inside the support foot by the margin; the motion is then
    stable at every sample; before lift-off the trunk bends towards the support leg and
    the centre of mass moves towards the support foot fast enough that its capture point
    is over that foot at lift-off (the anticipatory postural adjustment). At the example's
    own settings (about 30 s): the centre of mass moves 1.4 mm, and its capture point is
    0.7 mm inside the foot's edge; its velocity, which the capture point counts, is what
    brings the body over the foot. At the quick settings, since the internal wrench's
    units were doubled (2026-12-25), the centre of mass moves 0.76 mm (1.13 mm before) and
    the capture point ends 0.3 mm beyond the foot's edge (2.3 mm inside before)."""
    report = _example("kick").run()
    assert report["end_posture_adjusted"]
    assert report["end_zmp_outside_before_m"] > 0.0
    assert report["end_zmp_outside_after_m"] <= -0.0049
    assert report["zmp_inside_fraction"] == 1.0
    assert report["trunk_bending_at_lift_off_deg"] < -1.0  # negative: to the left
    assert report["com_shift_to_support_at_lift_off_m"] > 0.001
    lo, hi = report["support_foot_width_at_lift_off_m"]
    assert lo < report["capture_point_at_lift_off_m"] < hi


def test_gait_half_cycle_on_the_adult_body(reference) -> None:
    """A half cycle between two frames of gait2354_walk: the foot leaves and lands at the
    plates' times, the boundary states are met, and the vertical pelvis trajectory stays
    within 5 cm RMS of the captured one (4.1 cm measured with these settings, 1.8 cm at
    full size)."""
    report = _example("gait").run("default", **QUICK)
    assert [e[:2] for e in report["events"]] == [("left", "off"), ("left", "strike")]
    assert report["pelvis_rms_difference_m"] < 0.05
    for end in report["result"].boundary_errors().values():
        assert end["position_deg"] < 0.1 and end["velocity_deg_s"] < 1.0


def test_command_line_writes_the_results(reference, tmp_path) -> None:
    """``musclemotion synthesize`` on OpenSim's IK result of the walking example: the
    files, OpenSim's layout of synthesized.mot and the summary's fields; ``--bfgs-only``
    and ``--no-floor-limits`` reach the settings (BFGS alone: no Levenberg-Marquardt
    stage; double support as the paper's fractions and an internal wrench, which the
    torque criterion ignores)."""
    ik = reference / "gait2354_walk" / "opensim_4.6" / "ik.mot"
    model = reference / "gait2354_walk" / "subject01_simbody.osim"
    out = tmp_path / "out"
    run = subprocess.run(
        [sys.executable, "-P", "-m", "musclemotion.cli.main", "synthesize", str(ik), "--model",
         str(model), "--from", "0.70", "--to", "1.0", "--criterion", "torque",
         "--harmonics", "1", "--samples", "7", "--max-iterations", "5", "--events",
         "left:off@0.7867", "--bfgs-only", "--no-floor-limits", "--quiet", "--out", str(out)],
        capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    names = {p.name for p in out.iterdir()}
    assert {"synthesized.mot", "inverse_dynamics.sto", "zmp.sto", "summary.json"} <= names
    summary = json.loads((out / "summary.json").read_text())
    for key in ("criterion_value", "iterations", "seconds", "boundary_adjustment_applied",
                "zmp_inside_fraction", "S_before", "S_after"):
        assert key in summary
    assert summary["settings"]["levenberg_marquardt"] is False
    assert summary["settings"]["floor_limits"] is False
    lines = (out / "synthesized.mot").read_text().splitlines()
    assert "inDegrees=yes" in lines
    header = lines[lines.index("endheader") + 1].split("\t")
    assert header[0] == "time" and "knee_angle_r" in header
    data = np.loadtxt(lines[lines.index("endheader") + 2:])
    assert data[0, 0] == pytest.approx(0.70, abs=0.01)


def test_command_line_bad_input_is_one_line(tmp_path) -> None:
    """A missing capture: exit status 2 and one line on stderr, no traceback."""
    run = subprocess.run(
        [sys.executable, "-P", "-m", "musclemotion.cli.main", "synthesize",
         str(tmp_path / "none.trc"), "--from", "0", "--to", "1"],
        capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert run.returncode == 2
    assert "Traceback" not in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1
