"""The first-order shortcuts of the finite-difference copies give the exact numbers to
second order in the perturbation.

- ``forces.linearised_forces``: one Newton step from a solved force problem against the
  perturbed problem solved afresh;
- ``objective.zmp_support_distance``: copies that keep their base row's sole points get
  the smooth ZMP distance from the base's gradient, against the exact distance.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_synthesis_gradients import _problem

from musclemotion.core.builtin_model import default_model
from musclemotion.core.synthesis.forces import linearised_forces, smooth_forces
from musclemotion.core.synthesis.objective import zmp_support_distance
from musclemotion.core.synthesis.support import smooth_signed_distance


@pytest.fixture(scope="module")
def body():
    return default_model()


def _force_problem(seed=3, G=3, m=5, p=40, r=2):
    """Force problems: 40 random columns in 5 rows meet any moments (no slack needed)."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((G, m, p))
    rows = np.array([0, 0, 1, 2, 2, 1])
    b = rng.standard_normal((rows.size, m))
    free = 0.3 * rng.standard_normal((rows.size, m, r))
    return rng, A, rows, b, free


@pytest.mark.parametrize("with_free", [False, True])
def test_linearised_forces_are_second_order(with_free) -> None:
    rng, A, rows, b, free = _force_problem()
    free = free if with_free else None
    z0, lam, H = smooth_forces(A, b, rows=rows, free=free, hessian=True)
    assert H.shape == (rows.size, A.shape[1], A.shape[1])
    dA, db = rng.standard_normal(A.shape), rng.standard_normal(b.shape)
    df = None if free is None else rng.standard_normal(free.shape)
    errors, moves = [], []
    for eps in (1e-5, 1e-6):  # about the finite differences' steps
        Ae, be = A + eps * dA, b + eps * db
        fe = None if free is None else free + eps * df
        exact, _ = smooth_forces(Ae, be, lam, rows=rows, free=fe)
        fast = linearised_forces(Ae, be, lam, H, rows=rows, free=fe)
        errors.append(np.abs(fast - exact).max())
        moves.append(np.abs(exact - z0).max())
    assert moves[1] > 1e-7  # the perturbation moves the forces (first order) ...
    assert errors[1] <= 1e-4 * moves[1]  # ... and the step leaves a second-order error
    assert errors[1] <= 0.03 * errors[0] + 1e-14  # a tenth of the perturbation: a hundredth


def test_linearised_forces_solve_afresh_where_only_the_slacks_meet_the_moments() -> None:
    rng, A, rows, b, _ = _force_problem(p=14)  # geometry 2's columns miss a direction
    z0, lam, H = smooth_forces(A, b, rows=rows, hessian=True)
    assert np.linalg.cond(H[2]) > 1e7 > np.linalg.cond(H[0])
    Ae, be = A + 1e-5 * rng.standard_normal(A.shape), b + 1e-5 * rng.standard_normal(b.shape)
    exact, _ = smooth_forces(Ae, be, lam, rows=rows)
    fast = linearised_forces(Ae, be, lam, H, rows=rows)
    # the one step would be off by 0.8 there; solved afresh, the two agree to the
    # solver's tolerance on a nearly flat dual
    assert np.abs(fast - exact).max() <= 1e-8


def test_linearised_forces_of_the_solved_problem_are_its_forces() -> None:
    _, A, rows, b, free = _force_problem(seed=4)
    z0, lam, H = smooth_forces(A, b, rows=rows, free=free, hessian=True)
    assert np.allclose(linearised_forces(A, b, lam, H, rows=rows, free=free), z0,
                       rtol=0, atol=1e-12)
    # each row's Hessian given by index (inverted once each): the same step
    b2 = b * (1.0 + 1e-6)
    twice = np.concatenate([np.arange(rows.size)] * 2)
    by_row = linearised_forces(A, b2[twice], lam[twice], H[twice], rows=rows[twice],
                               free=free[twice])
    by_index = linearised_forces(A, b2[twice], lam[twice], H, rows=rows[twice],
                                 free=free[twice], of=twice)
    assert np.allclose(by_index, by_row, rtol=0, atol=1e-13)


def test_zmp_distance_of_copies_from_the_base_gradient(body) -> None:
    evaluator, sm, grid, _ = _problem(body, "torque", samples=5)
    state, _ = evaluator.evaluate(grid, np.zeros(evaluator.layout.n_unknowns))
    from musclemotion.core.synthesis.contact import full_state

    T = state.q.shape[0]
    contact = grid.targets.contact
    rng = np.random.default_rng(2)
    # each base row, then two copies of it with only the ZMP moved, then one with a
    # sole point moved (taken exactly)
    base_of = np.concatenate([np.arange(T), np.repeat(np.arange(T), 3)])
    is_base = np.arange(base_of.size) < T
    q, qd, qdd = full_state(body, state.q[base_of], state.qd[base_of], state.qdd[base_of])
    out = sm.evaluate(q, qd, qdd, contact[base_of])
    move = 1e-6 * rng.standard_normal((base_of.size, 3))
    move -= np.outer(move @ sm.up, sm.up)  # along the floor
    move[is_base] = 0.0
    out.zmp = out.zmp + move
    moved_sole = np.flatnonzero(~is_base)[2::3]
    out.sole = out.sole.copy()
    out.sole[moved_sole, 0] += 1e-7
    fast = zmp_support_distance(sm, q, out, contact[base_of], (base_of, is_base))
    exact = smooth_signed_distance(out.zmp, out.sole, out.sole @ sm.up,
                                   contact[base_of][:, sm._owner], sm.floor, sm.tolerance,
                                   sm.up)
    change = np.abs(exact[~is_base] - exact[base_of[~is_base]])
    assert change.max() > 1e-8  # the moves change the distance ...
    assert np.abs(fast - exact).max() <= 1e-4 * change.max()  # ... to first order
    assert np.array_equal(fast[is_base], exact[is_base])
    assert np.array_equal(fast[moved_sole], exact[moved_sole])
    assert np.array_equal(zmp_support_distance(sm, q, out, contact[base_of]), exact)
