"""BFGS started again where it lost precision (core/synthesis/optimise.run_with_restarts)."""

from __future__ import annotations

import numpy as np

from musclemotion.core.progress import CancelToken
from musclemotion.core.synthesis.objective import Evaluation
from musclemotion.core.synthesis.optimise import run_stage, run_with_restarts


class _Valley:
    """Rosenbrock's valley with a kinked floor, ``100 |x1 - x0^2| + (1 - x0)^2``: BFGS's
    line search fails on the kink long before the minimum (1, 1)."""

    stage = "criterion"

    def __init__(self) -> None:
        self.cancel = CancelToken()
        self.evaluations = 0

    def evaluate(self, x, gradient=True):
        self.evaluations += 1
        u = x[1] - x[0] ** 2
        v = np.sqrt(u * u + 1e-30)
        f = 100 * v + (1 - x[0]) ** 2
        du = 100 * u / v
        g = np.array([-2 * x[0] * du - 2 * (1 - x[0]), du])
        return Evaluation(np.array(x, dtype=float), float(f), g, {"criterion": float(f)})

    def accept(self, x):
        return self.evaluate(x, gradient=False)

    def __call__(self, x):
        ev = self.evaluate(x)
        return ev.value, ev.gradient


def test_restarts_go_on_where_bfgs_lost_precision() -> None:
    x0 = np.array([-1.2, 1.0])
    once = run_stage(_Valley(), x0, max_iterations=200, stall=0)
    assert "precision" in once.message and once.iterations < 50
    again = run_with_restarts(_Valley(), x0, max_iterations=200, stall=0)
    assert again.value_end < 0.5 * once.value_end
    assert again.iterations <= 200  # one budget for all the runs
    assert again.evaluations > once.evaluations
    assert np.isclose(_Valley().evaluate(again.x).value, again.value_end)


def test_no_restart_after_a_clean_finish() -> None:
    """A run that converges is returned as it is."""
    class Bowl(_Valley):
        def evaluate(self, x, gradient=True):
            self.evaluations += 1
            return Evaluation(np.array(x, dtype=float), float(x @ x), 2 * x, {})

    once = run_stage(Bowl(), np.array([3.0, -2.0]), max_iterations=50)
    again = run_with_restarts(Bowl(), np.array([3.0, -2.0]), max_iterations=50)
    assert again.iterations == once.iterations and again.evaluations == once.evaluations
    assert np.allclose(again.x, once.x)
