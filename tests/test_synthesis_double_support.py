"""Double support in the synthesis: the ground reaction's split between the feet chosen
with the muscle forces (within the floor's limits, or as an internal wrench on the paper's
fractions), the normal ranges of motion, and the analysis pricing it alike."""

import numpy as np
import pytest

from musclemotion.core.builtin_model import default_model
from musclemotion.core.static_opt import muscle_forces, solve_batch
from musclemotion.core.synthesis.criteria import SampleModel
from musclemotion.core.synthesis.forces import BARRIER, free_values, smooth_forces
from musclemotion.core.synthesis.postures import leg_posture, on_floor
from musclemotion.core.synthesis.ranges import normal_ranges
from musclemotion.core.zmp import default_feet


@pytest.fixture(scope="module")
def body():
    return default_model(1.75, 70.0)


def _standing(model, knee_deg=20.0, frames=3):
    """Feet side by side, knees bent, on the floor; slightly different each frame."""
    q = np.tile(leg_posture(model, hip_deg=knee_deg / 2, knee_deg=knee_deg,
                            ankle_deg=knee_deg / 2), (frames, 1))
    q[:, model.coordinate_index("pelvis_tx")] += np.linspace(0.0, 0.02, frames)
    return on_floor(model, q), default_feet(model)


def test_free_unknowns_solve_the_same_problem_as_the_bounded_solver():
    """``min sum z^2 + sum v^2, A z + B v = b, z >= 0``: the smooth dual with free columns
    against the analysis' bounded solver with infinite bounds on v (to the barrier's
    rounding, sqrt(mu))."""
    rng = np.random.default_rng(7)
    F, m, p, r = 4, 5, 12, 3
    A = rng.normal(size=(F, m, p))
    B = rng.normal(size=(F, m, r)) * 0.5
    b = rng.normal(size=(F, m)) * 2.0
    z, lam = smooth_forces(A, b, free=B)
    scale = np.max(np.abs(A), axis=2)
    v = np.einsum("fmr,fm->fr", B / scale[..., None], lam) / 2.0
    assert np.allclose(np.einsum("fmp,fp->fm", A, z) + np.einsum("fmr,fr->fm", B, v), b,
                       atol=1e-6)
    lb = np.concatenate([np.zeros(p), np.full(r, -np.inf)])
    ub = np.full(p + r, np.inf)
    ref = solve_batch(np.concatenate([A, B], axis=2), b, lb, ub, 2.0)
    assert np.max(np.abs(z - ref.z[:, :p])) < 3 * np.sqrt(BARRIER)
    assert np.max(np.abs(v - ref.z[:, p:])) < 3 * np.sqrt(BARRIER)


def test_the_internal_wrench_leaves_the_whole_body_alone(body):
    """A force or moment pair between the feet is internal: nothing on the pelvis's six
    coordinates, only on the legs'."""
    q, feet = _standing(body)
    sm = SampleModel(body, feet, 0.0, "muscle-action", q_reference=q[0])
    acts = sm.internal_wrench_actuators(q, np.ones((q.shape[0], 2), bool))
    assert acts.forces.shape == (q.shape[0], 6, body.n_coordinates)
    root = [body.coordinate_index(c) for c in ("pelvis_tilt", "pelvis_list",
                                                "pelvis_rotation", "pelvis_tx",
                                                "pelvis_ty", "pelvis_tz")]
    assert np.abs(acts.forces[:, :, root]).max() < 1e-9
    legs = [body.coordinate_index(f"{j}_{s}") for j in ("hip_flexion", "hip_adduction",
                                                        "knee_angle", "ankle_angle")
            for s in ("r", "l")]
    assert np.abs(acts.forces[:, :, legs]).max() > 1.0
    one_foot = np.column_stack([np.ones(q.shape[0], bool), np.zeros(q.shape[0], bool)])
    assert sm.internal_wrench_actuators(q, one_foot) is None


def test_the_muscles_share_the_load_cheaper_and_the_analysis_agrees(body):
    """Standing with bent knees: letting the muscles choose the internal wrench costs less
    than the paper's fixed split, and the analysis (bounded solver, same internal wrench)
    gives the optimiser's activations."""
    q, feet = _standing(body)
    qd = np.zeros_like(q)
    both = np.ones((q.shape[0], 2), bool)
    fixed = SampleModel(body, feet, 0.0, "muscle-action", q_reference=q[0],
                        internal_wrench=False)
    free = SampleModel(body, feet, 0.0, "muscle-action", q_reference=q[0])
    a_fixed = fixed.evaluate(q, qd, qd, both).muscles.activation
    out = free.evaluate(q, qd, qd, both)
    a_free = out.muscles.activation
    assert np.sum(a_free ** 2) < np.sum(a_fixed ** 2)
    analysed = muscle_forces(body, q, qd, out.tau, passive_joint_moments=False,
                             extra_actuators=free.internal_wrench_actuators(q, both))
    assert np.max(np.abs(analysed.activation - a_free)) < 0.02


def test_bounded_unknowns_solve_the_same_problem_as_the_bounded_solver():
    """``min sum z^2 + sum u^2 + sum v^2, A z + C u + B v = b, z, u >= 0`` (the floor's
    sole-point pushes ``u``, its free unknowns ``v``), rows of A all zero included (the
    root coordinates'): the smooth dual against the analysis' bounded solver."""
    rng = np.random.default_rng(11)
    F, m, p, s, r = 3, 6, 12, 5, 2
    A = rng.normal(size=(F, m, p))
    A[:, -2:] = 0.0
    C = rng.normal(size=(F, m, s))
    B = rng.normal(size=(F, m, r)) * 0.5
    b = rng.normal(size=(F, m)) * 2.0
    z, lam = smooth_forces(A, b, free=B, bounded=C)
    v = free_values(A, B, lam)
    assert z.shape == (F, p + s) and z.min() > 0.0
    assert np.allclose(np.einsum("fmp,fp->fm", np.concatenate([A, C], axis=2), z)
                       + np.einsum("fmr,fr->fm", B, v), b, atol=1e-6)
    # the bounded solver on the same scaled rows (the smooth problem's scaling)
    scale = np.max(np.abs(A), axis=2)
    scale = np.where(scale > 0, scale, 1.0)[..., None]
    lb = np.concatenate([np.zeros(p + s), np.full(r, -np.inf)])
    ref = solve_batch(np.concatenate([A, C, B], axis=2) / scale, b / scale[..., 0], lb,
                      np.full(p + s + r, np.inf), 2.0)
    assert np.max(np.abs(z - ref.z[:, :p + s])) < 3 * np.sqrt(BARRIER)
    assert np.max(np.abs(v - ref.z[:, p + s:])) < 3 * np.sqrt(BARRIER)


def test_the_floor_pushes_within_each_foot_and_makes_the_whole_reaction(body):
    """Standing on bent knees: each foot pushes (no pull) with its centre of pressure
    within its sole points' hull, the two feet's wrenches sum to the reaction Newton-Euler
    needs, the muscles pay less than under the paper's fixed fractions, and a heel raised
    above the contact tolerance carries nothing."""
    from musclemotion.core.dynamics import newton_euler
    from musclemotion.core.zmp import center_of_pressure

    q, feet = _standing(body)
    qd = np.zeros_like(q)
    both = np.ones((q.shape[0], 2), bool)
    sm = SampleModel(body, feet, 0.0, "muscle-action", q_reference=q[0], floor_limits=True)
    fixed = SampleModel(body, feet, 0.0, "muscle-action", q_reference=q[0],
                        internal_wrench=False)
    out = sm.evaluate(q, qd, qd, both)
    wrench = out.extra["floor_wrench"]
    root = newton_euler(body, q, qd, qd).root_wrench
    weight = body.mass * 9.81
    assert np.abs(wrench.sum(axis=1) - root).max() < 1e-3 * weight
    up = sm.up
    vertical = wrench[..., 3:] @ up
    assert vertical.min() > 0.05 * weight
    assert out.muscles.floor_push.min() > 0.0
    a = out.muscles.activation
    assert np.sum(a ** 2) < np.sum(fixed.evaluate(q, qd, qd, both).muscles.activation ** 2)
    # each foot's centre of pressure is near its pushes' weighted mean of its sole points
    # (so within their hull): the moments off the soles, at their price, move it 6.7 mm
    # here (4 cm at the internal moment pair's price, 0.2 W m a unit)
    owner = sm._owner
    for k in range(2):
        push = out.muscles.floor_push[:, owner == k]
        mean = (push[..., None] * out.sole[:, owner == k]).sum(axis=1) / push.sum(
            axis=1)[:, None]
        cop, _ = center_of_pressure(wrench[:, k], up, 0.0)
        flat = np.abs(up) < 0.5
        assert np.abs(cop[:, flat] - mean[:, flat]).max() < 0.01
    # the left heel 5 cm up: its push is gone
    heel = [i for i, pt in enumerate(p for f in feet for p in f.points)
            if pt.name.endswith("heel")]
    raised = out.sole.copy()
    raised[:, heel[1]] += 0.05 * up
    weights = sm.centroid_weights(raised @ up)
    assert weights[:, heel[1]].max() <= 1e-3 and weights[:, heel[0]].min() == 1.0


def test_a_zmp_beyond_the_feet_costs_the_criterion_its_moments_off_the_soles(body):
    """Where the reaction's ZMP is outside both feet no split of pushing sole points makes
    it: the floor's moments off the soles make up the rest, and minimum muscle action pays
    for them (a whole weight's centre of pressure 5 cm off costs a muscle at full
    activation), so that the criterion sees a motion out of balance."""
    from musclemotion.core.synthesis.floor import OFF_SOLE_MOMENT_UNIT

    q, feet = _standing(body, frames=2)
    qd = np.zeros_like(q)
    qdd = np.zeros_like(q)
    qdd[1, body.coordinate_index("pelvis_tx")] = 6.0  # m/s^2 forwards: ZMP far behind
    both = np.ones((2, 2), bool)
    sm = SampleModel(body, feet, 0.0, "muscle-action", q_reference=q[0], floor_limits=True)
    out = sm.evaluate(q, qd, qdd, both)
    off = out.extra["off_sole"]
    assert np.abs(off[0]).max() < 0.1 and np.abs(off[1]).max() > 1.0
    full = sm.integrand(out)
    del out.extra["off_sole"]
    assert np.allclose(full - sm.integrand(out), np.sum(off ** 2, axis=1))
    # the moments off the soles move the feet's centres of pressure by what is missing
    wrench = out.extra["floor_wrench"][1].sum(axis=0)
    assert np.allclose(wrench, newton_euler_root(body, q, qd, qdd)[1], atol=0.5)
    assert OFF_SOLE_MOMENT_UNIT * body.mass * 9.81 * np.abs(off[1]).sum() > 10.0


def newton_euler_root(body, q, qd, qdd):
    from musclemotion.core.dynamics import newton_euler

    return newton_euler(body, q, qd, qdd).root_wrench


def test_the_analysis_shares_the_load_as_the_optimiser(body):
    """The analysis of a synthesised motion takes the feet's wrenches the force problem
    chose (:meth:`SampleModel.chosen_split`) and the bounded solver then gives the
    optimiser's activations."""
    q, feet = _standing(body)
    qd = np.zeros_like(q)
    both = np.ones((q.shape[0], 2), bool)
    sm = SampleModel(body, feet, 0.0, "muscle-action", q_reference=q[0], floor_limits=True)
    a_opt = sm.evaluate(q, qd, qd, both).muscles.activation
    tau, wrench = sm.chosen_split(q, qd, qd, both)
    assert sm.internal_wrench_actuators(q, both) is None
    analysed = muscle_forces(body, q, qd, tau, passive_joint_moments=False)
    assert np.max(np.abs(analysed.activation - a_opt)) < 0.02
    assert np.abs(wrench[..., 3:] @ sm.up).min() > 0.0


def test_a_foot_about_to_leave_or_just_down_has_its_capacity_ramped():
    """The leaving foot's capacity falls to the least at its last sample down, over the
    ramp (or the double support where shorter); a foot just down rises from it; a foot
    alone down, or in a double support with no event at its ends, keeps 1."""
    from musclemotion.core.synthesis.floor import LOAD_RAMP, load_capacity

    t = np.linspace(0.0, 0.6, 25)  # 25 ms apart
    contact = np.ones((t.size, 2), bool)
    off, down = 4, 16  # foot 0 leaves after 0.1 s, lands at 0.4 s
    contact[off + 1:down, 0] = False
    cap = load_capacity(t, contact)
    assert np.allclose(cap[:, 1], 1.0)
    assert cap[off, 0] == pytest.approx(1e-3) and cap[down, 0] == pytest.approx(1e-3)
    assert cap[0, 0] == pytest.approx(1.0)  # the ramp is the 0.1 s double support
    assert cap[2, 0] == pytest.approx(0.5)  # halfway: 3u^2 - 2u^3 at u = 1/2
    assert np.all(np.diff(cap[:off + 1, 0]) < 0)
    assert cap[down + 2, 0] == pytest.approx(0.5)
    assert np.allclose(cap[down + 4:, 0], 1.0)  # LOAD_RAMP after the strike
    assert LOAD_RAMP == pytest.approx(0.1)
    assert np.allclose(load_capacity(t, np.ones((t.size, 2), bool)), 1.0)
    assert np.allclose(load_capacity(t, contact[:, :1]), 1.0)


def test_the_capacity_ramps_to_the_phases_events_between_samples():
    """With the support phases given, the ramps end at the events' own times, not at the
    nearest samples down (frames at 64 Hz: the strike at 0.4 s falls between two)."""
    from musclemotion.core.synthesis.floor import load_capacity
    from musclemotion.core.synthesis.phases import Phase

    phases = (Phase(0.0, 0.1, (True, True)), Phase(0.1, 0.4, (False, True)),
              Phase(0.4, 0.6, (True, True)))
    t = np.arange(0.0, 0.6, 1.0 / 64.0)
    contact = np.ones((t.size, 2), bool)
    contact[(t > 0.1) & (t < 0.4), 0] = False
    first = np.flatnonzero(t >= 0.4)[0]
    u = (t[first] - 0.4) / 0.1
    assert load_capacity(t, contact, phases=phases)[first, 0] == pytest.approx(
        u * u * (3 - 2 * u))
    assert load_capacity(t, contact)[first, 0] == pytest.approx(1e-3)
    last = np.flatnonzero(t <= 0.1)[-1]
    u = (0.1 - t[last]) / 0.1
    assert load_capacity(t, contact, phases=phases)[last, 0] == pytest.approx(
        u * u * (3 - 2 * u))


def test_a_foot_of_no_capacity_carries_nothing_and_is_no_support(body):
    """Within the floor's limits, a foot at its foot-off carries no load: the other foot
    takes the whole reaction (its centre of pressure moved off its soles if need be) and
    alone makes the support area; by default every foot down is support."""
    q, feet = _standing(body, frames=2)
    qd = np.zeros_like(q)
    both = np.ones((2, 2), bool)
    capacity = np.array([[1.0, 1.0], [1.0, 1e-3]])
    sm = SampleModel(body, feet, 0.0, "muscle-action", q_reference=q[0], floor_limits=True)
    out = sm.evaluate(q, qd, qd, both, capacity=capacity)
    vertical = out.extra["floor_wrench"][..., 3:] @ sm.up  # (F, 2), N
    weight = body.mass * 9.80665
    assert vertical[0].min() > 0.3 * weight  # shared while both may carry
    assert abs(vertical[1, 1]) < 0.01 * weight and vertical[1, 0] > 0.98 * weight
    assert np.array_equal(sm.supporting(both, capacity), [[True, True], [True, False]])
    assert not out.sole_down[1, sm._owner == 1].any() and out.sole_down[1, sm._owner == 0].any()
    plain = SampleModel(body, feet, 0.0, "muscle-action", q_reference=q[0])
    assert np.array_equal(plain.supporting(both, capacity), both)
    torque = SampleModel(body, feet, 0.0, "torque", q_reference=q[0], floor_limits=True)
    assert np.array_equal(torque.supporting(both, capacity), both)  # the paper's fractions


def test_the_knee_stops_at_straight_whichever_way_it_flexes(body):
    """AAOS: knee extension 0. The built-in knee flexes negative (-120 to 10 degrees): its
    range ends at 0; a knee that flexes positive (Rajagopal's, 0 to 140) keeps 0 to 140."""
    from dataclasses import replace

    knee = body.coordinate_index("knee_angle_r")
    lo, hi = normal_ranges(body, np.array([knee]))
    assert hi[0] == 0.0 and lo[0] == body.coordinates[knee].range[0]
    coords = list(body.coordinates)
    coords[knee] = replace(coords[knee], range=(0.0, np.radians(140.0)))
    positive = replace(body, coordinates=tuple(coords))
    lo, hi = normal_ranges(positive, np.array([knee]))
    assert lo[0] == 0.0 and np.isclose(hi[0], np.radians(140.0))


def test_an_extension_stop_beyond_zero_is_on_the_side_away_from_flexion(body, monkeypatch):
    """A stop of 5 degrees' extension: +5 on a knee that flexes negative, -5 on one that
    flexes positive."""
    from dataclasses import replace

    from musclemotion.core.synthesis import ranges

    monkeypatch.setitem(ranges.EXTENSION_STOPS_DEG, "knee_angle", 5.0)
    knee = body.coordinate_index("knee_angle_r")
    assert np.isclose(normal_ranges(body, np.array([knee]))[1][0], np.radians(5.0))
    coords = list(body.coordinates)
    coords[knee] = replace(coords[knee], range=(-np.radians(10.0), np.radians(140.0)))
    positive = replace(body, coordinates=tuple(coords))
    assert np.isclose(normal_ranges(positive, np.array([knee]))[0][0], -np.radians(5.0))


def test_normal_ranges_narrow_the_models_wide_ones(body):
    joints = np.array([body.coordinate_index(c) for c in ("ankle_angle_r", "hip_flexion_l",
                                                          "knee_angle_r", "lumbar_bending")])
    lo, hi = normal_ranges(body, joints)
    assert np.allclose(np.degrees(lo), [-50.0, -30.0,
                                        np.degrees(body.coordinates[joints[2]].range[0]),
                                        -35.0])
    assert np.allclose(np.degrees(hi), [30.0, 120.0, 0.0, 35.0])  # the knee: extension 0
    # the joint-range penalty charges the swing foot hanging at -80 deg, not at -40 deg
    q, feet = _standing(body, frames=1)
    sm = SampleModel(body, feet, 0.0, "torque", q_reference=q[0])
    out = sm.evaluate(q, np.zeros_like(q), np.zeros_like(q), np.ones((1, 2), bool))
    hanging = []
    for angle in (-40.0, -80.0):
        qa = q.copy()
        qa[:, body.coordinate_index("ankle_angle_l")] = np.radians(angle)
        hanging.append(float(sm.penalty(qa, out, np.zeros(1))[0]))
    assert hanging[0] == pytest.approx(0.0, abs=1e-12) and hanging[1] > 1.0
