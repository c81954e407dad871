"""The criterion stage as a sum of squares (objective.Objective.least_squares) and
Levenberg-Marquardt before BFGS (optimise.run_least_squares, run_with_restarts)."""

from __future__ import annotations

import numpy as np
import pytest
from test_synthesis_gradients import _problem

from musclemotion.core.builtin_model import default_model
from musclemotion.core.progress import CancelToken
from musclemotion.core.synthesis.objective import Evaluation, Objective
from musclemotion.core.synthesis.optimise import (
    run_least_squares,
    run_stage,
    run_with_restarts,
)


@pytest.fixture(scope="module")
def body():
    return default_model()


@pytest.mark.parametrize("criterion", ["muscle-action", "torque-change"])
def test_residuals_are_the_objective(body, criterion) -> None:
    """``|r|^2`` is the criterion stage's objective (criterion, penalties and balance
    term) and ``2 J'r`` its gradient."""
    evaluator, sm, grid, layout = _problem(body, criterion)
    objective = Objective(evaluator, sm, grid, stage="criterion", reference=2.0,
                          balance_weight=1.0, margin=0.05)
    x = 0.3 * np.random.default_rng(1).normal(size=layout.n_unknowns)
    objective.accept(x)
    ev, r, J = objective.least_squares(x)
    assert ev.parts["penalty"] > 0 and ev.parts["stability_margin"] > 0
    assert r @ r == pytest.approx(ev.value, rel=1e-9, abs=1e-9)
    assert np.allclose(2.0 * J.T @ r, ev.gradient, rtol=1e-7,
                       atol=1e-7 * np.abs(ev.gradient).max())
    # one pass for the Gauss-Newton inverse and the residuals at the same point
    count = objective.evaluations
    objective.gauss_newton_inverse(x)
    objective.least_squares(x)
    assert objective.evaluations == count


def test_no_residuals_for_muscle_work_or_other_stages(body) -> None:
    evaluator, sm, grid, layout = _problem(body, "muscle-work")
    x = np.zeros(layout.n_unknowns)
    assert Objective(evaluator, sm, grid, stage="criterion", reference=1.0
                     ).least_squares(x) is None
    evaluator, sm, grid, layout = _problem(body, "torque")
    assert Objective(evaluator, sm, grid, stage="stability",
                     anchor=x).least_squares(x) is None


class _Rosenbrock:
    """``f = (10 (x1 - x0^2))^2 + (1 - x0)^2`` as an objective with residuals."""

    stage = "criterion"

    def __init__(self) -> None:
        self.cancel = CancelToken()
        self.evaluations = 0

    def _residuals(self, x):
        r = np.array([10.0 * (x[1] - x[0] ** 2), 1.0 - x[0]])
        J = np.array([[-20.0 * x[0], 10.0], [-1.0, 0.0]])
        return r, J

    def evaluate(self, x, gradient=True):
        self.evaluations += 1
        r, J = self._residuals(x)
        return Evaluation(np.array(x, dtype=float), float(r @ r), 2.0 * J.T @ r,
                          {"criterion": float(r @ r)})

    def least_squares(self, x):
        r, J = self._residuals(x)
        return self.evaluate(x), r, J

    def accept(self, x):
        return self.evaluate(x, gradient=False)

    def __call__(self, x):
        ev = self.evaluate(x)
        return ev.value, ev.gradient


class _Linear(_Rosenbrock):
    """``f = |A x - b|^2`` with ``A``'s singular values from 1 to 1000 (20 unknowns)."""

    def __init__(self) -> None:
        super().__init__()
        rng = np.random.default_rng(3)
        u, _ = np.linalg.qr(rng.normal(size=(40, 20)))
        v, _ = np.linalg.qr(rng.normal(size=(20, 20)))
        self.A = (u * np.logspace(0, 3, 20)) @ v.T
        self.b = rng.normal(size=40)

    def _residuals(self, x):
        return self.A @ x - self.b, self.A


def test_levenberg_marquardt_then_bfgs() -> None:
    """Levenberg-Marquardt reaches Rosenbrock's minimum; on an ill-conditioned linear
    least-squares problem it needs a few evaluations where BFGS alone needs many, and
    the stage still ends with BFGS."""
    lm = run_least_squares(_Rosenbrock(), np.array([-1.2, 1.0]), max_iterations=50,
                           stall=1e-12)
    assert np.allclose(lm.x, [1.0, 1.0], atol=1e-6) and "converged" in lm.message
    x0 = np.zeros(20)
    best = float(np.linalg.lstsq(_Linear().A, _Linear().b, rcond=None)[1][0])
    bfgs = run_stage(_Linear(), x0, max_iterations=200, stall=0.0, gtol=1e-5)
    both = run_with_restarts(_Linear(), x0, max_iterations=200, stall=0.0, gtol=1e-5,
                             levenberg_marquardt=True)
    assert both.value_end == pytest.approx(best, rel=1e-8)
    assert both.evaluations < bfgs.evaluations / 2
    assert both.value_start == pytest.approx(float(_Linear().b @ _Linear().b))
    assert "Levenberg" not in both.message  # BFGS's own ending
    # off by default: BFGS alone
    plain = run_with_restarts(_Linear(), x0, max_iterations=200, stall=0.0, gtol=1e-5)
    assert plain.evaluations == bfgs.evaluations and np.allclose(plain.x, bfgs.x)


def test_levenberg_marquardt_stalls() -> None:
    """It stops once a kept step gains less than ``stall`` of the start."""
    stalled = run_least_squares(_Rosenbrock(), np.array([-1.2, 1.0]), max_iterations=50,
                                stall=0.05)
    assert "converged" in stalled.message and stalled.value_end > 1e-6
