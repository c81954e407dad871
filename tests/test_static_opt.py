"""Static optimisation: the batched solver (KKT conditions, SciPy, infeasible frames) and
the two muscle force criteria on models built here.

References: SciPy's ``minimize`` (SLSQP), ``linprog`` (HiGHS) and ``lsq_linear``
on the same problems; the KKT conditions themselves; virtual power by finite
differences for the actuators' generalised forces.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import optimize

from musclemotion.core import muscle_mechanics as mm
from musclemotion.core import static_opt as so
from musclemotion.core.builtin_model import hill
from musclemotion.core.errors import Cancelled
from musclemotion.core.kinematics import body_transforms, point_positions
from musclemotion.core.model import (
    Actuator,
    Body,
    BodyModel,
    Coordinate,
    Joint,
    Muscle,
    MusclePath,
    PathPoint,
    TransformAxis,
)
from musclemotion.core.progress import CancelToken

X, Y, Z = np.eye(3)


# ----------------------------------------------------------------------------- problems
def _problem(seed, F=6, m=4, p=12, lb=0.0, ub=1.0):
    """Random feasible problems: b = A z_true with z_true inside the bounds."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(F, m, p)) * rng.uniform(0.5, 50.0, size=(F, m, 1))
    z_true = rng.uniform(0.1, 0.6, size=(F, p)) * (ub - lb) + lb
    b = np.einsum("fmp,fp->fm", A, z_true)
    return A, b, np.full((F, p), lb), np.full((F, p), ub)


def _scipy(A, b, lb, ub, n):
    """The exact problem of one frame with SciPy's SLSQP (an active-set method, exact at
    the bounds)."""
    p = A.shape[1]
    res = optimize.minimize(
        lambda z: np.sum(np.abs(z) ** n), np.clip(np.full(p, 0.3), lb, ub),
        jac=lambda z: n * np.sign(z) * np.abs(z) ** (n - 1), method="SLSQP",
        constraints=[{"type": "eq", "fun": lambda z: A @ z - b, "jac": lambda z: A}],
        bounds=list(zip(lb, ub, strict=True)), options={"ftol": 1e-12, "maxiter": 1000})
    assert res.success, res.message
    return res.x


def _kkt(sol, A, b, lb, ub, n, tol):
    """Feasibility, stationarity of free variables and the sign of the bound multipliers:
    ``n |z|^(n-1) sign(z) - A' lambda`` is 0 between the bounds, >= 0 at the lower and
    <= 0 at the upper one."""
    z, lam = sol.z, sol.multipliers
    np.testing.assert_allclose(np.einsum("fmp,fp->fm", A, z), b, atol=tol * np.abs(b).max())
    g = n * np.sign(z) * np.abs(z) ** (n - 1) - np.einsum("fmp,fm->fp", A, lam)
    scale = np.abs(g).max() + 1.0
    at_lo, at_hi = np.isclose(z, lb, atol=1e-9), np.isclose(z, ub, atol=1e-9)
    free = ~at_lo & ~at_hi
    assert np.all(np.abs(g[free]) <= tol * scale)
    assert np.all(g[at_lo] >= -tol * scale)
    assert np.all(g[at_hi] <= tol * scale)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_quadratic_kkt_and_scipy(seed):
    """n = 2: KKT conditions hold to 1e-7 and the solution equals SciPy's SLSQP
    on the exact problem (tolerance 1e-6; the problem is strictly convex)."""
    A, b, lb, ub = _problem(seed)
    sol = so.solve_batch(A, b, lb, ub, 2.0)
    assert sol.converged.all()
    _kkt(sol, A, b, lb, ub, 2.0, 1e-7)
    for f in range(A.shape[0]):
        np.testing.assert_allclose(sol.z[f], _scipy(A[f], b[f], lb[f], ub[f], 2.0), atol=1e-6)


@pytest.mark.parametrize("n", [1.5, 3.0, 6.0, 10.0])
def test_other_exponents_kkt_and_scipy(n):
    """n = 1.5, 3, 6 (dual Newton) and 10 (SLSQP on the n-norm): KKT to 1e-6, and
    SciPy's SLSQP solution of the plain objective to 1e-4 (for n = 10, where that
    objective is about 1e-7 and SLSQP stops early, an objective no better than ours)."""
    A, b, lb, ub = _problem(5, F=4)
    sol = so.solve_batch(A, b, lb, ub, n)
    assert sol.converged.all()
    _kkt(sol, A, b, lb, ub, n, 1e-6)
    for f in range(A.shape[0]):
        ref = _scipy(A[f], b[f], lb[f], ub[f], n)
        if n <= 6.0:
            np.testing.assert_allclose(sol.z[f], ref, atol=1e-4)
        else:  # SLSQP on the tiny plain objective stops early: ours is at least as good
            assert np.sum(sol.z[f] ** n) <= np.sum(np.abs(ref) ** n) * (1 + 1e-9)


def test_large_exponent_approaches_min_max():
    """Crowninshield's n = 100: solved, feasible, and its largest variable within 2% of
    the min-max (n = inf) optimum, which it cannot beat."""
    A, b, lb, ub = _problem(1, F=3, m=6, p=24)
    big = so.solve_batch(A, b, lb, ub, 100.0)
    inf = so.solve_batch(A, b, lb, ub, np.inf)
    assert big.converged.all() and set(big.method) == {"slsqp"}
    np.testing.assert_allclose(np.einsum("fmp,fp->fm", A, big.z), b, atol=1e-9 * np.abs(b).max())
    ratio = big.z.max(axis=1) / inf.z.max(axis=1)
    assert np.all(ratio >= 1.0 - 1e-7) and np.all(ratio < 1.02)


def test_signed_variables():
    """Actuator-like variables with bounds of both signs (-1..1): KKT still hold."""
    A, b, lb, ub = _problem(7, lb=-1.0, ub=1.0)
    sol = so.solve_batch(A, b, lb, ub, 2.0)
    assert sol.converged.all()
    assert np.any(sol.z < 0)
    _kkt(sol, A, b, lb, ub, 2.0, 1e-7)


def test_linear_programme_and_min_max():
    """n = 1 and n = inf by HiGHS: objectives equal those of linprog on the exact
    problems (tolerance 1e-7), and the min-max solution has a smaller largest variable
    than the quadratic one."""
    A, b, lb, ub = _problem(3, F=3)
    one = so.solve_batch(A, b, lb, ub, 1.0)
    inf = so.solve_batch(A, b, lb, ub, np.inf)
    two = so.solve_batch(A, b, lb, ub, 2.0)
    assert one.converged.all() and inf.converged.all()
    for f in range(3):
        ref = optimize.linprog(np.ones(12), A_eq=A[f], b_eq=b[f],
                               bounds=list(zip(lb[f], ub[f], strict=True)), method="highs")
        assert one.z[f].sum() == pytest.approx(ref.fun, abs=1e-7)
        c = np.zeros(13)
        c[-1] = 1.0
        A_ub = np.hstack([np.eye(12), -np.ones((12, 1))])
        ref_inf = optimize.linprog(c, A_ub=A_ub, b_ub=np.zeros(12),
                                   A_eq=np.hstack([A[f], np.zeros((4, 1))]), b_eq=b[f],
                                   bounds=list(zip(lb[f], ub[f], strict=True)) + [(0, None)],
                                   method="highs")
        assert inf.z[f].max() == pytest.approx(ref_inf.fun, abs=1e-7)
        assert inf.z[f].max() <= two.z[f].max() + 1e-9
    np.testing.assert_allclose(np.einsum("fmp,fp->fm", A, one.z), b, atol=1e-6)


def test_frames_are_independent():
    """Solving frames together gives what solving each alone gives (tolerance 1e-10)."""
    A, b, lb, ub = _problem(11, F=5)
    together = so.solve_batch(A, b, lb, ub, 2.0)
    for f in range(5):
        alone = so.solve_batch(A[f:f + 1], b[f:f + 1], lb[f:f + 1], ub[f:f + 1], 2.0)
        np.testing.assert_allclose(together.z[f], alone.z[0], atol=1e-10)


def test_fallbacks_give_the_same_solution():
    """With too few Newton iterations the frames go to the warm start and SciPy's
    ``lsq_linear`` on the elastic problem; the answer is the same (tolerance 1e-6)."""
    A, b, lb, ub = _problem(2, F=4)
    ref = so.solve_batch(A, b, lb, ub, 2.0)
    short = so.solve_batch(A, b, lb, ub, 2.0, max_iter=1)
    assert set(short.method) - {"newton"}
    assert short.converged.all()
    np.testing.assert_allclose(short.z, ref.z, atol=1e-6)


@pytest.mark.parametrize("n", [2.0, 3.0])
def test_fallback_with_equal_bounds(n):
    """Regression: a muscle with no force to give (bounds 0..0) and a control held at
    0.4 (bounds 0.4..0.4) in frames sent straight to SciPy (``max_iter=0``). Fixed
    there exactly, the others equal to the Newton solution and SciPy's SLSQP on the
    exact problem (tolerance 1e-5); ``lsq_linear`` used to raise ValueError."""
    A, b, lb, ub = _problem(6, F=3)
    ub[:, 1] = 0.0
    lb[:, 4] = ub[:, 4] = 0.4
    z_true = np.clip(np.full(lb.shape, 0.3), lb, ub)
    b = np.einsum("fmp,fp->fm", A, z_true)
    newton = so.solve_batch(A, b, lb, ub, n)
    direct = so.solve_batch(A, b, lb, ub, n, max_iter=0)
    assert newton.converged.all() and set(newton.method) == {"newton"}
    assert direct.converged.all() and "newton" not in direct.method
    assert np.all(direct.z[:, 1] == 0.0) and np.all(direct.z[:, 4] == 0.4)
    np.testing.assert_allclose(direct.z, newton.z, atol=1e-5)
    for f in range(A.shape[0]):
        np.testing.assert_allclose(direct.z[f], _scipy(A[f], b[f], lb[f], ub[f], n),
                                   atol=1e-5)


def test_infeasible_frame_reports_violation():
    """A frame whose right-hand side the bounds cannot reach: the solver still returns
    the closest point (the violation equals the bounded least-squares residual of
    lsq_linear, tolerance 1e-6) and the other frames are unaffected."""
    A, b, lb, ub = _problem(4, F=3)
    b_bad = b.copy()
    b_bad[1] *= 50.0
    sol = so.solve_batch(A, b_bad, lb, ub, 2.0)
    good = so.solve_batch(A, b, lb, ub, 2.0)
    viol = np.abs(sol.violation).max(axis=1)
    assert viol[1] > 1.0 and viol[0] < 1e-5 and viol[2] < 1e-5
    np.testing.assert_allclose(sol.z[[0, 2]], good.z[[0, 2]], atol=1e-9)
    scale = np.abs(A[1]).max(axis=1)
    lsq = optimize.lsq_linear(A[1] / scale[:, None], b_bad[1] / scale, bounds=(lb[1], ub[1]))
    assert np.linalg.norm(sol.violation[1] / scale) == pytest.approx(
        np.linalg.norm(lsq.fun), rel=1e-6)


def test_cancel_and_progress():
    A, b, lb, ub = _problem(0)
    calls = []
    so.solve_batch(A, b, lb, ub, 2.0, progress=lambda d, t, s: calls.append((d, t)))
    assert calls[-1] == (6, 6)
    token = CancelToken()
    token.cancel()
    with pytest.raises(Cancelled):
        so.solve_batch(A, b, lb, ub, 2.0, cancel=token)
    with pytest.raises(Cancelled):
        so.solve_batch(A, b, lb, ub, 1.0, cancel=token)


def test_many_frames_fast():
    """OpenSim's gait2392 size (157 frames, 23 constraints, 98 variables) in one batch
    converges everywhere by Newton (timings are the benchmark's business)."""
    A, b, lb, ub = _problem(9, F=157, m=23, p=98)
    sol = so.solve_batch(A, b, lb, ub, 2.0)
    assert sol.converged.all() and set(sol.method) == {"newton"}
    assert sol.iterations.max() <= 30


# ----------------------------------------------------------------------------- a model
def _hip_model(with_muscles=True) -> BodyModel:
    """A pelvis on a 6-coordinate root joint and a thigh on a hinge (about Z); two
    Hill3E muscles in front of and behind the hip, one across the back of a second,
    weaker hinge (the knee) that no muscle reaches in front."""
    inertia = np.diag([0.1, 0.05, 0.1])
    bodies = (Body("ground", 0.0, np.zeros(3), np.zeros((3, 3))),
              Body("pelvis", 10.0, np.zeros(3), inertia),
              Body("thigh", 8.0, np.array([0.0, -0.2, 0.0]), inertia),
              Body("shank", 3.0, np.array([0.0, -0.2, 0.0]), inertia))
    eye = np.eye(4)
    knee_frame = eye.copy()
    knee_frame[1, 3] = -0.4
    joints = (
        Joint("root", "CustomJoint", 0, 1, eye, eye, (
            TransformAxis("rotation", Z, (0,)), TransformAxis("rotation", X, (1,)),
            TransformAxis("rotation", Y, (2,)), TransformAxis("translation", X, (3,)),
            TransformAxis("translation", Y, (4,)), TransformAxis("translation", Z, (5,)))),
        Joint("hip", "PinJoint", 1, 2, eye, eye, (TransformAxis("rotation", Z, (6,)),)),
        Joint("knee", "PinJoint", 2, 3, knee_frame, eye, (TransformAxis("rotation", Z, (7,)),)),
    )
    names = ["rz", "rx", "ry", "tx", "ty", "tz", "hip", "knee"]
    kinds = ["rotational"] * 3 + ["translational"] * 3 + ["rotational"] * 2
    joint_of = [0] * 6 + [1, 2]
    coords = tuple(Coordinate(n, j, k) for n, j, k in zip(names, joint_of, kinds, strict=True))
    muscles = ()
    if with_muscles:
        def muscle(name, a, pa, b, pb, f0=1500.0, lm0=0.1, lts=0.15):
            path = MusclePath((PathPoint("o", a, np.array(pa, float)),
                               PathPoint("i", b, np.array(pb, float))))
            return Muscle(name, "Hill3E", f0, lm0, lts, 0.1, 10.0, path,
                          pcsa=f0 / hill.SPECIFIC_TENSION,
                          parameters=hill.parameters(f0, lm0, lts))
        muscles = (muscle("flexor", 1, [0.06, 0.05, 0.0], 2, [0.05, -0.2, 0.0]),
                   muscle("extensor", 1, [-0.06, 0.05, 0.0], 2, [-0.05, -0.2, 0.0],
                          f0=2500.0),
                   muscle("hamstring", 1, [-0.07, 0.0, 0.0], 3, [-0.04, -0.05, 0.0],
                          lts=0.40))
    return BodyModel("hip", bodies, joints, coords, muscles=muscles)


def _motion(model, F=9):
    t = np.linspace(0, 1, F)
    q = np.zeros((F, model.n_coordinates))
    q[:, 0] = 0.1 * np.sin(t)
    q[:, 4] = 0.9
    q[:, 6] = 0.3 * np.sin(2 * t)
    q[:, 7] = -0.4 + 0.2 * t
    qd = np.gradient(q, t, axis=0)
    return t, q, qd


def test_actuator_generalised_forces_by_virtual_power():
    """PointActuator (body and ground points, force in ground and in the body) and
    TorqueActuator (global and body axes, between two bodies): generalised force . qdot
    equals force . point velocity (torque . relative angular velocity), velocities by
    central differences of the kinematics (tolerance 1e-6)."""
    model = _hip_model()
    rng = np.random.default_rng(0)
    acts = (
        Actuator("p_body", "PointActuator", 2.0, body="thigh", point=np.array([0.1, -0.2, 0]),
                 direction=np.array([0.3, 1.0, 0.2]), force_is_global=False),
        Actuator("p_global", "PointActuator", 3.0, body="pelvis",
                 point=np.array([0.2, 0.5, 0.1]), point_is_global=True,
                 direction=np.array([1.0, 0, 0]), force_is_global=True),
        Actuator("t_global", "TorqueActuator", 1.5, body="thigh", body_b="pelvis",
                 direction=np.array([0.2, 0.1, 1.0]), torque_is_global=True),
        Actuator("t_body", "TorqueActuator", 1.0, body="shank", body_b="ground",
                 direction=np.array([0.0, 1.0, 1.0]), torque_is_global=False),
        Actuator("c_knee", "CoordinateActuator", 7.0, coordinate="knee"),
    )
    q = rng.normal(size=(4, model.n_coordinates)) * 0.4
    qd = rng.normal(size=q.shape)
    cols = so.actuator_columns(model, q, acts)
    h = 1e-6
    X_plus, X_minus = body_transforms(model, q + h * qd), body_transforms(model, q - h * qd)
    X0 = body_transforms(model, q)
    power = np.einsum("fkn,fn->fk", cols.forces, qd)
    for k, act in enumerate(acts):
        b = model.body_index(act.body) if act.body else None
        if act.kind == "PointActuator":
            if act.point_is_global:
                R, o = X0[:, b, :3, :3], X0[:, b, :3, 3]
                local = np.einsum("fji,fj->fi", R, act.point[None] - o)
                pos = [np.einsum("fij,fj->fi", X[:, b, :3, :3], local) + X[:, b, :3, 3]
                       for X in (X_plus, X_minus)]
            else:
                pos = [point_positions(model, qq, [b], act.point[None])[:, 0]
                       for qq in (q + h * qd, q - h * qd)]
            v = (pos[0] - pos[1]) / (2 * h)
            d = act.direction / np.linalg.norm(act.direction)
            force = d if act.force_is_global else np.einsum("fij,j->fi", X0[:, b, :3, :3], d)
            expected = act.optimal_force * np.sum(np.broadcast_to(force, v.shape) * v, axis=1)
        elif act.kind == "TorqueActuator":
            def omega(body):
                if body is None or body == 0:
                    return np.zeros((q.shape[0], 3))
                dR = (X_plus[:, body, :3, :3] - X_minus[:, body, :3, :3]) / (2 * h)
                W = dR @ X0[:, body, :3, :3].transpose(0, 2, 1)
                return np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], axis=1)
            bb = model.body_index(act.body_b) if act.body_b != "ground" else 0
            rel = omega(b) - omega(bb)
            axis = act.direction / np.linalg.norm(act.direction)
            tq = axis if act.torque_is_global else np.einsum("fij,j->fi", X0[:, b, :3, :3], axis)
            expected = act.optimal_force * np.sum(np.broadcast_to(tq, rel.shape) * rel, axis=1)
        else:
            expected = act.optimal_force * qd[:, model.coordinate_index("knee")]
        np.testing.assert_allclose(power[:, k], expected, atol=1e-6)


def test_muscles_do_not_move_the_root():
    """Muscles are internal: their generalised forces on the six root coordinates are
    zero, so without residual actuators the root is left out of the constraints and its
    generalised forces come back as the residual."""
    model = _hip_model()
    t, q, qd = _motion(model)
    rng = np.random.default_rng(1)
    tau = np.zeros_like(q)
    tau[:, :6] = rng.normal(size=(len(t), 6)) * 20
    tau[:, 6] = 5.0 * np.sin(t)
    res = so.muscle_forces(model, q, qd, tau, criterion="activation")
    assert list(res.constrained) == [False] * 6 + [True, True]
    np.testing.assert_allclose(res.residual[:, :6], tau[:, :6], atol=1e-6)
    assert np.abs(res.residual[:, 6:]).max() < 1e-6
    summary = res.summary()
    assert set(summary["unconstrained_coordinates"]) == {"rz", "rx", "ry", "tx", "ty", "tz"}
    json.dumps(summary)


def test_activation_criterion_balances_and_bounds():
    """OpenSim's criterion on the hip model: the muscles' moments equal tau at the
    constrained coordinates (1e-6 N m), forces are activation times the rigid-tendon
    strength, activations within [min activation, 1], and with a residual actuator on
    the root the root rows are constrained too."""
    model = _hip_model()
    t, q, qd = _motion(model)
    tau = np.zeros_like(q)
    tau[:, 6] = 10.0 * np.sin(3 * t)
    tau[:, 7] = -2.0
    tau[:, 3] = 15.0
    acts = (Actuator("FX", "PointActuator", 100.0, -1.0, 1.0, body="pelvis",
                     direction=np.array([1.0, 0, 0]), force_is_global=True),)
    res = so.muscle_forces(model, q, qd, tau, criterion="activation", actuators=acts)
    assert res.constrained[3] and not res.constrained[4]
    assert not res.issues
    np.testing.assert_allclose(res.residual[:, [3, 6, 7]], 0.0, atol=1e-6)
    np.testing.assert_allclose(res.actuator_force[:, 0], 15.0, atol=1e-6)
    np.testing.assert_allclose(res.tendon_force, res.activation * res.max_active_force)
    assert res.activation.min() >= 0.0 - 1e-12 and res.activation.max() <= 1.0 + 1e-12


def test_pcsa_criterion_passive_first_then_active():
    """The paper's criterion: tendon force = f_pass + f_con with f_con >= 0 and at most
    the muscle's capacity; the moments balance (1e-6 N m); activations from eq. 24 lie
    in [0, 1] and reproduce the tendon forces through the equilibrium (1e-5 N)."""
    model = _hip_model()
    t, q, qd = _motion(model)
    q[:, 6] = np.linspace(-0.2, 0.9, len(t))  # stretch the extensor: passive force
    tau = np.zeros_like(q)
    tau[:, 6] = np.linspace(-20.0, 30.0, len(t))
    tau[:, 7] = -3.0
    res = so.muscle_forces(model, q, qd, tau, criterion="pcsa")
    assert not res.issues
    assert res.passive_force[:, 1].max() > 1.0  # the extensor is stretched
    assert np.all(res.active_force >= -1e-9)
    assert np.all(res.active_force <= res.max_active_force + 1e-6)
    np.testing.assert_allclose(res.tendon_force, res.active_force + res.passive_force)
    np.testing.assert_allclose(res.residual[:, 6:], 0.0, atol=1e-6)
    assert res.activation.min() >= 0.0 and res.activation.max() <= 1.0 + 1e-6
    from musclemotion.core.muscle_geometry import muscle_geometry
    geo = muscle_geometry(model, q, qd)
    mp = mm.muscle_parameters(model.muscles)
    back = mm.fiber_equilibrium(mp, geo.length, res.activation, geo.lengthening_speed)
    np.testing.assert_allclose(back.tendon_force, res.tendon_force, atol=1e-5)


def test_pcsa_criterion_is_the_papers_objective():
    """Two flexors of different PCSA sharing one moment: with n = 2 the stresses
    f / A are shared as A (force proportional to A^2 r), with n = 1 the whole moment
    goes to one muscle; compared with the closed form (tolerance 1e-6)."""
    F = 3
    R = np.zeros((F, 2, 1))
    R[:, 0, 0], R[:, 1, 0] = 0.05, 0.04
    tau = np.full((F, 1), 20.0)
    muscles = [Muscle(n, "Hill3E", f0, 0.1, 0.2, 0.0, 10.0, MusclePath(()),
                      pcsa=f0 / hill.SPECIFIC_TENSION, parameters=hill.parameters(f0, 0.1, 0.2))
               for n, f0 in (("a", 1000.0), ("b", 3000.0))]
    mp = mm.muscle_parameters(muscles)
    lmt = np.full((F, 2), 0.29)  # slack: no passive force
    area = np.array([m.pcsa for m in muscles])
    res = so.pcsa_criterion(mp, lmt, np.zeros((F, 2)), R, tau, pcsa=area)
    # minimise sum (f_i / A_i)^2 s.t. sum r_i f_i = tau: f_i = tau A_i^2 r_i / sum A^2 r^2
    w = area**2 * R[0, :, 0]
    expected = 20.0 * w / np.sum(w * R[0, :, 0])
    np.testing.assert_allclose(res.active_force, np.broadcast_to(expected, (F, 2)), atol=1e-6)
    lin = so.pcsa_criterion(mp, lmt, np.zeros((F, 2)), R, tau, pcsa=area, exponent=1.0)
    # n = 1: cost per unit moment is 1 / (A r): the stronger muscle b alone
    np.testing.assert_allclose(lin.active_force[:, 0], 0.0, atol=1e-6)
    np.testing.assert_allclose(lin.active_force[:, 1], 20.0 / 0.04, rtol=1e-6)


def test_infeasible_frames_reported_by_coordinate():
    """A knee moment the single hamstring cannot make (extension, or more flexion than
    it has) is reported for those frames and that coordinate, never silently; the
    summary is JSON."""
    model = _hip_model()
    t, q, qd = _motion(model)
    tau = np.zeros_like(q)
    tau[:, 7] = -2.0
    tau[3, 7] = +40.0  # extension: no muscle in front of the knee
    tau[5, 7] = -5e3  # far more flexion than the hamstring has (and so at the hip too)
    res = so.muscle_forces(model, q, qd, tau, criterion="activation", times=t)
    assert res.infeasible_frames == (3, 5)
    for issue in res.issues:
        assert list(issue.coordinates)[0] == "knee"  # the largest miss first
        assert issue.time == pytest.approx(t[issue.frame])
    assert list(res.issues[0].coordinates) == ["knee"]
    assert res.issues[0].coordinates["knee"] == pytest.approx(40.0, abs=1e-3)
    assert res.issues[1].coordinates["knee"] < -4e3
    out = json.loads(json.dumps(res.summary()))
    assert out["infeasible_frames"] == 2


def test_exponent_large_approaches_min_max():
    """Larger exponents spread the load: with three muscles of different PCSA and
    moment arm sharing one moment, the largest stress f / A falls from n = 2 to n = 6 to
    n = inf, where all three stresses are equal (min-max; tolerance 1e-6)."""
    F = 2
    f0 = np.array([1000.0, 2000.0, 3000.0])
    muscles = [Muscle(f"m{i}", "Hill3E", f, 0.1, 0.2, 0.0, 10.0, MusclePath(()),
                      parameters=hill.parameters(f, 0.1, 0.2)) for i, f in enumerate(f0)]
    mp = mm.muscle_parameters(muscles)
    R = np.broadcast_to(np.array([0.05, 0.04, 0.03])[None, :, None], (F, 3, 1))
    lmt = np.full((F, 3), 0.29)
    peaks = []
    for n in (2.0, 6.0, np.inf):
        res = so.pcsa_criterion(mp, lmt, np.zeros((F, 3)), R, np.full((F, 1), 60.0),
                                exponent=n)
        assert not res.issues
        peaks.append((res.active_force / f0).max(axis=1))
        last = res.active_force / f0
    assert np.all(peaks[1] < peaks[0] - 1e-4) and np.all(peaks[2] < peaks[1] - 1e-4)
    np.testing.assert_allclose(last, last[:, :1] * np.ones((1, 3)), atol=1e-6)


def test_blocks_of_frames_give_the_same_result():
    """Frames solved (and paths computed) in blocks of 2 give the same forces and the
    same infeasible frame numbers as all frames together (tolerance 1e-9 N)."""
    model = _hip_model()
    t, q, qd = _motion(model)
    tau = np.zeros_like(q)
    tau[:, 6] = 8.0 * np.cos(t)
    tau[:, 7] = -2.0
    tau[5, 7] = 30.0
    whole = so.muscle_forces(model, q, qd, tau, criterion="pcsa")
    calls = []
    parts = so.muscle_forces(model, q, qd, tau, criterion="pcsa", block_frames=2,
                             progress=lambda d, n, s: calls.append((d, n)))
    np.testing.assert_allclose(parts.tendon_force, whole.tendon_force, atol=1e-9)
    assert parts.infeasible_frames == whole.infeasible_frames == (5,)
    assert calls[-1] == (len(t), len(t))


def test_activation_criterion_with_passive_forces():
    """With ``opensim_compatible=False`` the rigid-tendon passive fibre force
    ``f0 f_pe cos(alpha)`` is part of each tendon force and of the moment balance
    (1e-6 N m); OpenSim's own criterion has none."""
    model = _hip_model()
    t, q, qd = _motion(model)
    q[:, 6] = np.linspace(-0.2, 0.9, len(t))
    tau = np.zeros_like(q)
    tau[:, 6] = -5.0
    tau[:, 7] = -1.0
    plain = so.muscle_forces(model, q, qd, tau, criterion="activation")
    passive = so.muscle_forces(model, q, qd, tau, criterion="activation",
                               opensim_compatible=False)
    assert np.all(plain.passive_force == 0.0)
    assert passive.passive_force[:, 1].max() > 1.0
    from musclemotion.core.muscle_geometry import muscle_geometry
    geo = muscle_geometry(model, q, qd)
    mp = mm.muscle_parameters(model.muscles)
    fib = mm.rigid_tendon_fibers(mp, geo.length, geo.lengthening_speed)
    fpe, _ = mm.passive_force_length(mp, fib.norm_length)
    np.testing.assert_allclose(passive.passive_force,
                               mp.max_isometric_force * fpe * fib.cos_pennation, rtol=1e-12)
    np.testing.assert_allclose(passive.residual[:, 6:], 0.0, atol=1e-6)
    np.testing.assert_allclose(passive.tendon_force,
                               passive.active_force + passive.passive_force)


def test_no_constraints_means_no_force():
    """Variables nothing asks for stay at their smallest magnitude."""
    sol = so.solve_batch(np.zeros((3, 0, 4)), np.zeros((3, 0)), 0.01, 1.0)
    assert sol.converged.all()
    np.testing.assert_allclose(sol.z, 0.01)


def test_builtin_body_holds_a_posture():
    """The paper's own body (94 Hill3E leg muscles with PCSA, passive joint moments):
    at its default posture with the gravity moments, the muscles plus the passive joint
    moments balance every leg coordinate (1e-6 N m), coordinates no muscle crosses
    (trunk, arms, the pelvis without residuals) are left out, and the activations from
    eq. 24 lie in [0, 1]."""
    from musclemotion.core.builtin_model import default_model
    from musclemotion.core.dynamics import bias_forces
    model = default_model()
    q = np.tile([c.default for c in model.coordinates], (3, 1))
    q[:, model.coordinate_index("knee_angle_r")] = [-0.1, -0.3, -0.5]
    qd = np.zeros_like(q)
    tau = bias_forces(model, q, qd)
    res = so.muscle_forces(model, q, qd, tau, criterion="pcsa")
    assert not res.issues
    legs = [i for i, n in enumerate(model.coordinate_names)
            if n.startswith(("hip_", "knee_", "ankle_"))]
    assert res.constrained[legs].all()
    assert not res.constrained[model.coordinate_index("arm_flex_r")]
    assert not res.constrained[model.coordinate_index("pelvis_ty")]
    produced = np.einsum("fm,fmn->fn", res.tendon_force,
                         _geometry(model, q).moment_arm) + res.passive_joint_moment
    np.testing.assert_allclose(produced[:, legs], tau[:, legs], atol=1e-6)
    assert np.abs(res.passive_joint_moment).max() > 0.1
    assert res.activation.min() >= 0.0 and res.activation.max() <= 1.0


def _geometry(model, q):
    from musclemotion.core.muscle_geometry import muscle_geometry
    return muscle_geometry(model, q)
