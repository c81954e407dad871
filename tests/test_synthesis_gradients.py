"""Gradients of the synthesis objectives (core/synthesis/gradient.py, objective.py) against
central finite differences over the coefficients, and the per-sample pieces they rest on
against the project's own reference implementations."""

from __future__ import annotations

import numpy as np
import pytest

from musclemotion.core import muscle_mechanics as mm
from musclemotion.core.builtin_model import default_model
from musclemotion.core.external_loads import share_ground_reaction
from musclemotion.core.muscle_geometry import muscle_geometry
from musclemotion.core.static_opt import solve_batch
from musclemotion.core.synthesis.boundary import BoundaryState, boundary_conditions
from musclemotion.core.synthesis.contact import full_state
from musclemotion.core.synthesis.criteria import SampleModel
from musclemotion.core.synthesis.forces import BARRIER, smooth_forces
from musclemotion.core.synthesis.layout import build_layout, sample_times
from musclemotion.core.synthesis.objective import Objective, StabilityConstraints
from musclemotion.core.synthesis.phases import GaitEvent, foot_chains, support_phases
from musclemotion.core.synthesis.state import MotionEvaluator
from musclemotion.core.zmp import contact_point_positions, default_feet

DEG = np.pi / 180


def _posture(model, **angles):
    q = np.array([c.default for c in model.coordinates])
    for name, value in angles.items():
        q[model.coordinate_index(name)] = value * DEG
    pos, _ = contact_point_positions(model, q[None], default_feet(model))
    q[model.coordinate_index("pelvis_ty")] -= float(pos[0, :, 1].min())
    return q


@pytest.fixture(scope="module")
def body():
    return default_model()


def _problem(model, criterion, events=(), harmonics=2, samples=9, end_angles=None,
             free_accelerations=False):
    bent = dict(hip_flexion_r=15, hip_flexion_l=15, knee_angle_r=-30, knee_angle_l=-30,
                ankle_angle_r=10, ankle_angle_l=10)
    q0 = _posture(model, **bent)
    q1 = q0.copy()
    for name, value in (end_angles or {}).items():
        q1[model.coordinate_index(name)] = value * DEG
    n = model.n_coordinates
    start = BoundaryState(0.0, q0, np.zeros(n), np.zeros(n))
    end = BoundaryState(0.4, q1, np.zeros(n), np.zeros(n))
    bc = boundary_conditions(model, start, end, events=events, initial_contact=(True, True))
    chains, _ = foot_chains(model, bc.feet, q0)
    phases = support_phases(0.0, 0.4, bc.foot_names, bc.initial_contact, bc.events)
    sm = SampleModel(model, bc.feet, bc.floor, criterion, q_reference=q0,
                     contact_bodies=tuple(c.contact_body for c in chains),
                     boundary_postures=(q0, q1), phases=phases)
    arms = [model.coordinate_index(f"{j}_{s}") for s in "rl"
            for j in ("arm_flex", "arm_add", "arm_rot", "elbow_flex")]
    layout = build_layout(model, chains, phases, harmonics,
                          tuple(arms) + (model.coordinate_index("neck_flexion"),),
                          free_accelerations=free_accelerations)
    evaluator = MotionEvaluator(layout, bc)
    grid = evaluator.grid(sample_times(0.0, 0.4, samples, layout.switch_times))
    return evaluator, sm, grid, layout


def _check(objective, x, count=8, step=1e-5, rtol=2e-3):
    """Central differences of ``objective.evaluate`` (step 1e-5 optimiser units) against
    its gradient at ``count`` random coefficients; the tolerance is relative to the
    gradient's largest entry (forward-difference per-sample derivatives: about 1e-5)."""
    objective.accept(x)
    ev = objective.evaluate(x)
    rng = np.random.default_rng(5)
    picks = rng.choice(x.size, size=min(count, x.size), replace=False)
    scale = np.abs(ev.gradient).max()
    for i in picks:
        xp, xm = x.copy(), x.copy()
        xp[i] += step
        xm[i] -= step
        fd = (objective.evaluate(xp, gradient=False).value
              - objective.evaluate(xm, gradient=False).value) / (2 * step)
        assert abs(ev.gradient[i] - fd) <= rtol * scale, (i, ev.gradient[i], fd)


@pytest.mark.parametrize("criterion", ["torque", "torque-change", "muscle-action",
                                       "muscle-work"])
def test_criterion_gradient_in_double_support(body, criterion) -> None:
    evaluator, sm, grid, layout = _problem(body, criterion,
                                           end_angles={"knee_angle_r": -10,
                                                       "knee_angle_l": -10})
    x = 0.3 * np.random.default_rng(1).normal(size=layout.n_unknowns)
    _check(Objective(evaluator, sm, grid, stage="criterion", reference=1.0), x)


def test_criterion_gradient_within_the_floors_limits(body) -> None:
    """Double support shared within the floor's limits (the sole points' pushes bounded,
    the root coordinates' rows in the force problem, the moments off the soles in the
    criterion): the perturbed copies' linearised dual steps give the derivatives."""
    evaluator, sm, grid, layout = _problem(body, "muscle-action",
                                           end_angles={"knee_angle_r": -10,
                                                       "knee_angle_l": -10})
    sm.floor_limits = True
    x = 0.3 * np.random.default_rng(1).normal(size=layout.n_unknowns)
    objective = Objective(evaluator, sm, grid, stage="criterion", reference=1.0)
    _check(objective, x)
    state = evaluator.solve(grid, evaluator.independent(grid, layout.scale * x, None))
    out = sm.evaluate(*full_state(body, state.q, state.qd, state.qdd), grid.targets.contact)
    assert np.abs(out.extra["off_sole"]).max() > 0.1  # the moments off the soles count


def test_gradient_through_a_swing_within_the_floors_limits(body) -> None:
    """A foot off and on again within the floor's limits: its capacity ramps to its
    foot-off and from its strike (constant per sample, so the derivatives are the force
    problem's), and at those events it is no support for the stability's distance."""
    events = (GaitEvent(0.1, "right", "off"), GaitEvent(0.3, "right", "strike"))
    evaluator, sm, grid, layout = _problem(body, "muscle-action", events=events)
    sm.floor_limits = True
    capacity = sm.capacity(grid.times, grid.targets.contact)
    assert capacity.min() < 0.01 and (capacity < 1).sum() >= 2
    x = 0.3 * np.random.default_rng(2).normal(size=layout.n_unknowns)
    _check(Objective(evaluator, sm, grid, stage="criterion", reference=1.0), x, count=8)
    _check(Objective(evaluator, sm, grid, stage="stability", anchor=np.zeros_like(x)), x,
           count=6)


def test_gradient_through_a_swing(body) -> None:
    """With a foot off and on again, the swing leg's boundary values come from the
    closed-chain state at the events: their derivatives pass into the gradient."""
    events = (GaitEvent(0.1, "right", "off"), GaitEvent(0.3, "right", "strike"))
    evaluator, sm, grid, layout = _problem(body, "torque", events=events)
    assert any(seg.start_source[0] == "switch" for seg in layout.segments)
    x = 0.3 * np.random.default_rng(2).normal(size=layout.n_unknowns)
    _check(Objective(evaluator, sm, grid, stage="criterion", reference=1.0), x, count=10)


def test_free_boundary_accelerations(body) -> None:
    """With free boundary accelerations every segment with a boundary end gets one more
    unknown per such end; whatever the unknowns, positions and velocities at both ends are
    the boundary states' while the accelerations move; the gradient still matches central
    differences (a swing included)."""
    events = (GaitEvent(0.1, "right", "off"), GaitEvent(0.3, "right", "strike"))
    fixed = _problem(body, "torque", events=events)[3]
    evaluator, sm, grid, layout = _problem(body, "torque", events=events,
                                           free_accelerations=True)
    ends = sum(sum(seg.free_acceleration) for seg in layout.segments)
    assert ends > 0 and layout.n_unknowns == fixed.n_unknowns + ends
    for seg in layout.segments:  # a swing's ends at the events keep the closed chain's
        for k, source in enumerate((seg.start_source, seg.end_source)):
            free = source[0] == "boundary" and seg.coordinate not in layout.frozen
            assert seg.free_acceleration[k] == free
    x = 0.3 * np.random.default_rng(6).normal(size=layout.n_unknowns)
    state, _ = evaluator.evaluate(grid, layout.scale * x)
    bc = evaluator.boundary
    free = [seg.coordinate for seg in layout.segments if any(seg.free_acceleration)
            and not grid.dependent[0, seg.coordinate]]
    for row, end in ((0, bc.start), (-1, bc.end)):
        assert np.allclose(state.q[row, free], end.q[free], atol=1e-10)
        assert np.allclose(state.qd[row, free], end.qd[free], atol=1e-9)
    assert np.abs(state.qdd[0, free] - bc.start.qdd[free]).max() > 1e-3
    _check(Objective(evaluator, sm, grid, stage="criterion", reference=1.0), x, count=10)


def test_gradient_at_a_nearly_straight_stance_knee(body) -> None:
    """Where the landing leg's knee is 0.005 rad from straight at the foot-strike, its
    closed chain's rates and accelerations vary on the scale of microns of pelvis height:
    the per-sample derivatives of the values that move a foot down are central
    differences (forward ones of 1e-6 put this gradient 6 % off its central
    differences, as the paper's child's criterion stage's 11 %), on the switch grid and
    on the samples alike; with the balance term."""
    events = (GaitEvent(0.1, "right", "off"), GaitEvent(0.3, "right", "strike"))
    evaluator, sm, grid, layout = _problem(body, "torque", events=events,
                                           end_angles={"knee_angle_r": -5})
    knee = body.coordinate_index("knee_angle_r")
    seg = next(s for s in layout.segments if s.coordinate == body.coordinate_index("pelvis_ty"))
    x = 0.05 * np.random.default_rng(9).normal(size=layout.n_unknowns)

    def strike_knee(a):
        x[seg.coefficients.start] = a
        return evaluator.switch_state(layout.scale * x).q[1, knee]

    lo, hi = -1.0, 1.0  # the knee straightens as the pelvis rises (a < 0)
    assert strike_knee(lo) > -0.005 > strike_knee(hi)
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if strike_knee(mid) > -0.005 else (lo, mid)
    assert strike_knee(hi) == pytest.approx(-0.005, abs=1e-4)
    objective = Objective(evaluator, sm, grid, stage="criterion", reference=1.0,
                          balance_weight=1.0)
    _check(objective, x, count=x.size, rtol=1e-3)


def test_gauss_newton_residual_jacobians(body) -> None:
    """The per-sample ZMP distances and penalties the Gauss-Newton stages use
    (StabilityConstraints) have the Jacobians of central differences, and their parts sum
    to the totals."""
    evaluator, sm, grid, layout = _problem(body, "torque",
                                           events=(GaitEvent(0.1, "right", "off"),),
                                           end_angles={"hip_flexion_r": 50},
                                           free_accelerations=True)
    constraints = StabilityConstraints(evaluator, sm, grid, margin=0.005)
    x = 0.3 * np.random.default_rng(7).normal(size=layout.n_unknowns)
    constraints.accept(x)
    e = constraints.evaluate(x)
    assert e["P"] == pytest.approx(e["Pt"].sum()) and np.allclose(e["dP"], e["dPt"].sum(0))
    step = 1e-5
    for i in np.random.default_rng(8).choice(x.size, size=6, replace=False):
        xp, xm = x.copy(), x.copy()
        xp[i] += step
        xm[i] -= step
        ep, em = constraints.evaluate(xp), constraints.evaluate(xm)
        for key, d in (("g", "dg"), ("Pt", "dPt")):
            fd = (ep[key] - em[key]) / (2 * step)
            scale = max(np.abs(e[d]).max(), 1e-12)
            assert np.abs(e[d][:, i] - fd).max() <= 2e-3 * scale + 1e-10, (key, i)


def test_stability_gradient(body) -> None:
    evaluator, sm, grid, layout = _problem(body, "torque",
                                           events=(GaitEvent(0.1, "right", "off"),),
                                           end_angles={"hip_flexion_r": 50})
    x = 0.3 * np.random.default_rng(3).normal(size=layout.n_unknowns)
    objective = Objective(evaluator, sm, grid, stage="stability", anchor=np.zeros_like(x))
    _check(objective, x)


def test_fast_load_sharing_is_the_papers_rule(body) -> None:
    """The criteria's one-pass load sharing gives share_ground_reaction's torques and
    foot wrenches to 1e-9 (N m, N) where no sole point is near the contact tolerance."""
    q0 = _posture(body, hip_flexion_r=20, knee_angle_r=-40, ankle_angle_r=15)
    rng = np.random.default_rng(4)
    F = 6
    q = np.repeat(q0[None], F, 0) + 0.01 * rng.normal(size=(F, q0.size))
    qd, qdd = rng.normal(size=q.shape), rng.normal(size=q.shape)
    contact = np.array([[True, True], [True, False], [False, True]] * 2)
    feet = default_feet(body)
    floor = float(contact_point_positions(body, q, feet)[0][..., 1].min()) - 0.1
    for about in ("com", "zmp"):  # the torque criteria's default, the muscle criteria's
        sm = SampleModel(body, feet, floor, "torque", smooth_sharing=False, tolerance=0.2,
                         zmp_sharing=about == "zmp")
        out = sm.evaluate(q, qd, qdd, contact)
        ref = share_ground_reaction(body, q, qd, qdd, feet, contact=contact, floor=floor,
                                    tolerance=0.2, about=about)
        assert np.abs(out.tau - ref.tau).max() < 1e-9
        assert np.abs(out.foot_wrench - ref.foot_wrench).max() < 1e-9


def test_smooth_forces_match_the_static_optimisation(body) -> None:
    """The barrier-smoothed forces differ from static_opt.solve_batch's bounded quadratic
    programme by less than sqrt(mu) = 0.32 % of a muscle's strength (z = f_con / f0)."""
    q0 = _posture(body, hip_flexion_r=20, hip_flexion_l=20, knee_angle_r=-40,
                  knee_angle_l=-40, ankle_angle_r=15, ankle_angle_l=15)
    q = np.repeat(q0[None], 4, 0)
    q[:, 4] -= np.linspace(0.0, 0.02, 4)
    sm = SampleModel(body, default_feet(body), 0.0, "muscle-action")
    n = body.n_coordinates
    qf, qdf, qddf = full_state(body, q, np.zeros_like(q), np.zeros_like(q))
    out = sm.evaluate(qf, qdf, qddf, np.ones((4, 2), bool), muscles=False)
    geo = muscle_geometry(body, qf)
    passive = mm.passive_force(sm.muscle_params, geo.length)
    rows = np.flatnonzero(sm.actuated)
    A, moments = sm._so_parts(geo.moment_arm, passive, rows)
    b = out.tau[:, rows] - moments
    z, _ = smooth_forces(A, b)
    reference = solve_batch(A, b, 0.0, np.inf, 2.0).z
    assert np.abs(z - reference).max() < np.sqrt(BARRIER)
    assert n == 30


def test_smooth_activations_match_the_hill_model(body) -> None:
    """Where f_l f_v is above 0.5 the smooth activations equal activation_from_force's to
    0.2 % (the added 1e-3 in the capacity)."""
    q0 = _posture(body, knee_angle_r=-20, knee_angle_l=-20)
    geo = muscle_geometry(body, q0[None])
    sm = SampleModel(body, default_feet(body), 0.0, "muscle-action")
    mp = sm.muscle_params
    force = 0.3 * mp.max_isometric_force[None, :] + mm.passive_force(mp, geo.length)
    v = np.zeros_like(geo.length)
    ours = sm.activations(force, geo.length, v)
    theirs, fib = mm.activation_from_force(mp, force, geo.length, v)
    fl, _ = mm.active_force_length(mp, fib.norm_length)
    ok = fl > 0.5
    assert ok.sum() > 20
    assert np.allclose(ours[ok], theirs[ok], rtol=2e-3)
