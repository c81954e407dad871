"""The stabilisation's pieces: the smooth support polygon against the exact one, the
boundary posture's adjustment, the stabilisation's one-pass check against the analysis,
and stabilised motions checked at dense output times (a kick-like motion, and the app's
default pair of the bundled sample walk)."""

from __future__ import annotations

import sys
import time

import numpy as np
import pytest

from musclemotion.core.builtin_model import default_model
from musclemotion.core.synthesis import SynthesisSettings, synthesize
from musclemotion.core.synthesis.boundary import BoundaryState, boundary_conditions
from musclemotion.core.synthesis.criteria import SampleModel
from musclemotion.core.synthesis.phases import GaitEvent, foot_chains
from musclemotion.core.synthesis.postures import leg_posture
from musclemotion.core.synthesis.result import analyse_motion
from musclemotion.core.synthesis.stabilise import posture_zmp, stabilise_posture, zmp_distances
from musclemotion.core.synthesis.support import smooth_signed_distance
from musclemotion.core.zmp import default_feet
from musclemotion.io.synthesis_inputs import load_synthesis_inputs
from musclemotion.sample_data import sample_capture_path

DEG = np.pi / 180
UP = np.array([0.0, 1.0, 0.0])


def _foot(rng, heights):
    """Six sole points of a 25 x 10 cm foot, at random in-plane offsets and the given
    heights, shape (1, 6, 3)."""
    corners = np.array([[0, 0], [0.25, 0], [0.25, 0.1], [0, 0.1], [0.12, 0.0], [0.12, 0.1]])
    p = np.zeros((1, 6, 3))
    p[0, :, 0] = corners[:, 0] + 0.002 * rng.normal(size=6)
    p[0, :, 2] = corners[:, 1] + 0.002 * rng.normal(size=6)
    p[0, :, 1] = heights
    return p


def test_a_point_rising_through_the_tolerance_leaves_the_smooth_polygon() -> None:
    """The exact polygon counts a sole point while it is within the contact tolerance
    (3 cm); the smooth one lets it go over the last 5 mm below: from the tolerance on, a
    raised heel leaves the smooth distance as if its points were not there at all (to
    0.1 mm), and well below it, as if they were on the floor."""
    rng = np.random.default_rng(0)
    tol = 0.03
    zmps = np.column_stack([rng.uniform(-0.05, 0.3, 300), np.zeros(300),
                            rng.uniform(-0.05, 0.15, 300)])
    heel = np.array([True, False, False, True, False, False])
    flat = _foot(rng, np.zeros(6))

    def smooth(points, keep):
        z = zmps
        P = np.repeat(points[:, keep], z.shape[0], axis=0)
        return smooth_signed_distance(z, P, P @ UP, np.ones(P.shape[:2], bool), 0.0, tol, UP)

    without_heel = smooth(flat, ~heel)
    on_floor = smooth(flat, np.ones(6, bool))
    for height in (tol, tol + 0.005, 0.06):
        raised = flat.copy()
        raised[0, heel, 1] = height
        assert np.abs(smooth(raised, np.ones(6, bool)) - without_heel).max() < 1e-4, height
    low = flat.copy()
    low[0, heel, 1] = tol - 0.01
    assert np.abs(smooth(low, np.ones(6, bool)) - on_floor).max() < 1e-9


@pytest.fixture(scope="module")
def body():
    return default_model()


def _stance(model, hip, knee=25.0, adduction=4.0):
    """Feet flat side by side (the ankles make up for the hips and knees)."""
    return leg_posture(model, hip_deg=hip, knee_deg=knee, ankle_deg=knee - hip,
                       adduction_deg=adduction)


def test_an_unstable_posture_is_adjusted_quickly(body) -> None:
    """On the left foot with the right leg raised forward the ZMP is outside; the
    adjustment (pelvis and trunk move, the support leg follows) puts it the margin inside,
    in well under a second (the whole gradient in one batch of postures)."""
    q = _stance(body, 4.0)
    q[body.coordinate_index("hip_flexion_r")] = 60 * DEG
    q[body.coordinate_index("knee_angle_r")] = -30 * DEG
    q[body.coordinate_index("hip_adduction_r")] = 0.0
    n = body.n_coordinates
    state = BoundaryState(0.5, q, np.zeros(n), np.zeros(n))
    feet = default_feet(body)
    chains, _ = foot_chains(body, feet, q)
    sm = SampleModel(body, feet, 0.0, "torque", q_reference=q,
                     contact_bodies=tuple(c.contact_body for c in chains))
    before, _, _ = posture_zmp(sm, chains, state, (False, True))
    began = time.perf_counter()
    adjusted = stabilise_posture(sm, chains, state, (False, True), "end", margin=0.005)
    seconds = time.perf_counter() - began
    assert before > 0.0 and adjusted.needed
    assert adjusted.distance_after <= -0.005 + 1e-6
    assert np.allclose(adjusted.state.q[body.coordinate_index("hip_flexion_r")], 60 * DEG)
    assert seconds < 2.0


def test_the_motion_is_stable_at_every_output_frame(body) -> None:
    """A stabilised kick-like motion (the right foot off at 0.1 s) evaluated at 61 output
    times, three times denser than the optimiser's samples (with 11 samples, measured:
    the ZMP leaves between them at 5 of 61 frames): the ZMP is inside the support
    area at every one of them, and the postures and velocities are met at both ends."""
    q0 = _stance(body, 4.0)
    q1 = q0.copy()
    q1[body.coordinate_index("hip_flexion_r")] = 40 * DEG
    q1[body.coordinate_index("knee_angle_r")] = -40 * DEG
    q1[body.coordinate_index("hip_adduction_r")] = 0.0
    n = body.n_coordinates
    bc = boundary_conditions(body, BoundaryState(0.0, q0, np.zeros(n), np.zeros(n)),
                             BoundaryState(0.5, q1, np.zeros(n), np.zeros(n)),
                             events=(GaitEvent(0.1, "right", "off"),),
                             initial_contact=(True, True))
    result = synthesize(body, bc, SynthesisSettings(criterion="torque", harmonics=2,
                                                    samples=21, max_iterations=15),
                        output_times=np.linspace(0.0, 0.5, 61))
    assert result.motion.zmp_inside_fraction == 1.0, result.warnings
    for end in result.boundary_errors().values():
        assert end["position_deg"] < 0.1 and end["velocity_deg_s"] < 1.0


def test_the_one_pass_check_decides_as_the_analysis(body) -> None:
    """The stabilisation's check at every iterate (one pass of the sample model) says
    inside exactly where the analysis of the motion does, with the same distance outside:
    a stance whose pelvis accelerates forwards and sideways by up to 8 m/s^2 (its ZMP
    moving from inside to well outside), on both feet and on the left foot."""
    q0 = _stance(body, 4.0)
    n = body.n_coordinates
    T = 24
    q = np.repeat(q0[None], T, axis=0)
    qd = np.zeros((T, n))
    qdd = np.zeros((T, n))
    a = np.linspace(-8.0, 8.0, T)
    qdd[:, body.coordinate_index("pelvis_tx")] = a
    qdd[:, body.coordinate_index("pelvis_tz")] = a[::-1] / 2
    contact = np.array([(True, True), (False, True)] * (T // 2))
    feet = default_feet(body)
    chains, _ = foot_chains(body, feet, q0)
    sm = SampleModel(body, feet, 0.0, "torque", q_reference=q0,
                     contact_bodies=tuple(c.contact_body for c in chains))
    st = analyse_motion(body, sm, np.linspace(0, 1, T), q, qd, qdd, contact,
                        muscles=False).stability
    inside, distance, smooth = zmp_distances(sm, q, qd, qdd, contact)
    assert 0 < inside.sum() < T
    assert np.array_equal(inside, st.inside)
    assert np.allclose(distance, st.distance, atol=1e-9)
    assert np.all(smooth[inside] < 0)


def test_the_sample_walks_default_pair_is_stable_at_every_frame() -> None:
    """The app's default pair on the bundled sample (1.30-1.70 s, the right foot off at
    1.405 s), minimum muscle action: the ZMP is inside the support area at all 41 frames.
    Before, the frame 5 ms after the foot-off stayed 11 cm outside the stance foot (the
    stabilisation raised that frame's margin by the whole excursion, asking for the ZMP
    14 cm inside a foot) and the result was inside at 39 of 41 frames."""
    from musclemotion.core.synthesis.boundary import acceleration_choice

    states, held = acceleration_choice("free")
    inputs = load_synthesis_inputs(sample_capture_path(), 1.30, 1.70, accelerations=states)
    result = synthesize(inputs.model, inputs.boundary,
                        SynthesisSettings(samples=21, boundary_accelerations=held),
                        reference=inputs.reference, output_times=inputs.frames)
    assert result.motion.times.size == 41
    assert result.motion.zmp_inside_fraction == 1.0, result.warnings
    for end in result.boundary_errors().values():
        assert end["position_deg"] < 0.1 and end["velocity_deg_s"] < 1.0


def test_a_double_support_posture_reaches_the_margin_on_the_exact_polygon(reference) -> None:
    """The paper's child 0.1 s after its foot-strike (``examples/gait.py``): its ZMP is
    1.1 cm outside its feet. The smooth polygon the adjustment sees is larger than the
    exact one along the long edges of a double support (measured: the exact ZMP 0.2 mm
    out where the smooth one was 5 mm inside); the margin is raised until the exact ZMP
    is 5 mm inside. The legs follow with small changes (the landing knee straightened
    4.6 degrees while only the moved coordinates' changes counted)."""
    import importlib.util
    from pathlib import Path

    from musclemotion.core.synthesis.phases import support_phases
    from musclemotion.core.synthesis.synthesize import sample_model

    path = Path(__file__).resolve().parent.parent / "examples" / "gait.py"
    sys.path.insert(0, str(path.parent))
    try:
        spec = importlib.util.spec_from_file_location("example_gait", path)
        gait = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(gait)
        model, bc, _ = gait.half_cycle("child")
    finally:
        sys.path.remove(str(path.parent))
    chains, _ = foot_chains(model, bc.feet, bc.start.q)
    phases = support_phases(bc.start.time, bc.end.time, bc.foot_names, bc.initial_contact,
                            bc.events)
    assert all(phases[-1].contact)  # double support
    samples = sample_model(model, bc, chains, "torque")
    adjusted = stabilise_posture(samples, chains, bc.end, phases[-1].contact, "end",
                                 margin=0.005)
    assert adjusted.needed and adjusted.distance_before > 0.005
    assert adjusted.distance_after <= -0.005 + 1e-6
    assert abs(adjusted.changes["knee_angle_l"]) < 2 * DEG
