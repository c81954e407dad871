"""The shortcuts of one synthesis objective evaluation give the numbers of the long way.

- ``dynamics.acceleration_response``: ``tau`` and the root wrench are linear in ``qdd``,
  with the response from the body Jacobians, against two Newton-Euler passes;
- ``kinematics.body_jacobians(bodies=...)``: the rows of the full result, bitwise;
- ``closed_chain_positions(jacobian_bodies=...)``: the Jacobians at the solution;
- ``smooth_forces(rows=...)``: a shared matrix per sample, as the gathered matrices;
- ``SampleModel.evaluate(copies=...)``: perturbed copies of base rows (accelerations
  only, rates, positions) as evaluated one by one without the copies' shortcuts
  (geometry shared per posture, ``tau + M d``, warm-started force solves).
"""

from __future__ import annotations

import numpy as np
import pytest
from test_synthesis_gradients import _problem

from musclemotion.core.builtin_model import default_model
from musclemotion.core.dynamics import acceleration_response, mass_matrix, newton_euler
from musclemotion.core.kinematics import body_jacobians, body_transforms_and_jacobians
from musclemotion.core.synthesis.contact import closed_chain_positions, full_state
from musclemotion.core.synthesis.forces import smooth_forces
from musclemotion.core.synthesis.gradient import perturbations
from musclemotion.core.synthesis.state import Copies


@pytest.fixture(scope="module")
def body():
    return default_model()


def _states(model, frames, seed=0):
    rng = np.random.default_rng(seed)
    n = model.n_coordinates
    q = np.array([c.default for c in model.coordinates]) + 0.3 * rng.standard_normal((frames, n))
    return q, rng.standard_normal((frames, n)), rng.standard_normal((frames, n))


def test_acceleration_response_is_the_newton_euler_difference(body) -> None:
    q, qd, qdd = _states(body, 6)
    d = np.random.default_rng(1).standard_normal(q.shape)
    M, W = acceleration_response(body, q)
    a, b = newton_euler(body, q, qd, qdd), newton_euler(body, q, qd, qdd + d)
    dtau = b.tau - a.tau
    droot = b.root_wrench - a.root_wrench
    assert np.abs(np.einsum("fij,fj->fi", M, d) - dtau).max() <= 1e-12 * np.abs(dtau).max()
    assert np.abs(np.einsum("fij,fj->fi", W, d) - droot).max() <= 1e-12 * np.abs(droot).max()
    assert np.allclose(M, mass_matrix(body, q), rtol=0, atol=1e-12 * np.abs(M).max())


def test_jacobians_of_some_bodies_are_rows_of_all(body) -> None:
    q, _, _ = _states(body, 40)
    full = body_jacobians(body, q)
    for bodies in ([3, 7], [7, 3, 3], [0], list(range(len(body.bodies)))):
        assert np.array_equal(body_jacobians(body, q, bodies=bodies), full[:, bodies])
    X, J = body_transforms_and_jacobians(body, q, independent=False, bodies=[4, 9])
    assert np.array_equal(J, body_jacobians(body, q, independent=False)[:, [4, 9]])
    assert X.shape == (40, len(body.bodies), 4, 4)
    with pytest.raises(ValueError):
        body_jacobians(body, q, bodies=[len(body.bodies)])


def test_closed_chain_jacobians_at_the_solution(body) -> None:
    evaluator, _, grid, _ = _problem(body, "torque")
    chains = evaluator.layout.chains
    wanted = [c.contact_body for c in chains] + [c.foot.load_body for c in chains] + [2]
    q0 = grid.guess + 0.01
    q, residual, J = closed_chain_positions(body, chains, q0, grid.targets,
                                            jacobian_bodies=wanted)
    q_plain, residual_plain = closed_chain_positions(body, chains, q0, grid.targets)
    assert np.array_equal(q, q_plain) and np.array_equal(residual, residual_plain)
    assert np.allclose(J, body_jacobians(body, q, bodies=wanted), rtol=0, atol=1e-14)


def test_smooth_forces_with_shared_matrices() -> None:
    rng = np.random.default_rng(3)
    A = rng.standard_normal((4, 5, 12))
    rows = np.array([0, 0, 1, 3, 3, 3, 2])
    b = rng.standard_normal((rows.size, 5))
    z, lam = smooth_forces(A[rows], b)
    z2, lam2 = smooth_forces(A, b, rows=rows)
    assert np.array_equal(z, z2) and np.array_equal(lam, lam2)
    z3, lam3 = smooth_forces(A, b * 1.0001, lam, rows=rows)  # warm started
    z4, lam4 = smooth_forces(A[rows], b * 1.0001, lam)
    assert np.array_equal(z3, z4) and np.array_equal(lam3, lam4)


@pytest.mark.parametrize("criterion", ["torque", "muscle-action"])
def test_copies_evaluate_as_rows_of_their_own(body, criterion) -> None:
    evaluator, sm, grid, _ = _problem(body, criterion, samples=5)
    z = evaluator.independent(grid, np.zeros(evaluator.layout.n_unknowns), None)
    base = evaluator.solve(grid, z)
    coords = np.array([[c for c in range(body.n_coordinates)
                        if not grid.dependent[t, c]][:3] for t in range(grid.times.size)])
    pert = perturbations(coords, z, step=1e-4)  # value, rate and acceleration copies
    copies = evaluator.solve_copies(
        grid, base, Copies(pert.rows, pert.kinds, coords[pert.rows, pert.slots], pert.steps))
    T = base.q.shape[0]
    q, qd, qdd = full_state(body, np.concatenate([base.q, copies.q]),
                            np.concatenate([base.qd, copies.qd]),
                            np.concatenate([base.qdd, copies.qdd]))
    contact = grid.targets.contact[np.concatenate([np.arange(T), pert.rows])]
    base_of = np.concatenate([np.arange(T), pert.rows])
    is_base = np.arange(base_of.size) < T
    fast = sm.evaluate(q, qd, qdd, contact, copies=(base_of, is_base))
    plain = sm.evaluate(q, qd, qdd, contact)
    scale = np.abs(plain.tau).max()
    assert np.abs(fast.tau - plain.tau).max() <= 1e-11 * scale
    assert np.abs(fast.zmp - plain.zmp).max() <= 1e-11
    assert np.array_equal(fast.sole, plain.sole)
    if criterion == "muscle-action":
        fm, pm = fast.muscles, plain.muscles
        assert np.allclose(fm.length, pm.length, rtol=0, atol=1e-15)
        assert np.allclose(fm.moment_arm, pm.moment_arm, rtol=0, atol=1e-15)
        # the copies' passive forces are first order in the length change (1e-4 here)
        assert np.abs(fm.tendon_force - pm.tendon_force).max() <= 1e-6 * np.abs(
            pm.tendon_force).max()
        assert np.abs(fm.activation - pm.activation).max() <= 1e-6


def test_geometry_calls_grouped_where_one_call_is_cheaper() -> None:
    from musclemotion.core.synthesis.criteria import _GEOMETRY_CALL, _call_groups

    small = [np.arange(5), np.arange(3, 9)]  # few rows: one call on both
    assert sorted(map(sorted, _call_groups([10, 10], small))) == [[0, 1]]
    big = [np.arange(40), np.arange(40, 80)]  # many rows each, disjoint muscles: two calls
    rows = 2 * _GEOMETRY_CALL // 40
    assert sorted(map(sorted, _call_groups([rows, rows], big))) == [[0], [1]]
    assert _call_groups([3], [np.arange(2)]) == [[0]]
