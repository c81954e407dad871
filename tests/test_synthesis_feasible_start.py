"""An infeasible start is made feasible in two ways, each from the same start and IK warm
start, and the one the criterion stage values lower is taken with its own warm start."""

from __future__ import annotations

import importlib
from types import SimpleNamespace

import numpy as np
import pytest

from musclemotion.core.synthesis import SynthesisSettings

synthesize_module = importlib.import_module("musclemotion.core.synthesis.synthesize")

START = np.array([0.0, 0.0])
BFGS_END = np.array([1.0, 0.0])
GAUSS_NEWTON_END = np.array([0.0, 1.0])


class _Grid:
    def __init__(self) -> None:
        self.guess = np.zeros((3, 2))


class _Constraints:
    """The penalty is gone at either way's end."""

    def __init__(self, grid) -> None:
        self.grid = grid
        self.resets = 0

    def evaluate(self, x):
        done = np.allclose(x, BFGS_END) or np.allclose(x, GAUSS_NEWTON_END)
        return {"P": 0.0 if done else 1.0}

    def reset(self) -> None:
        self.resets += 1


def _report(stage, x, penalty):
    return SimpleNamespace(stage=stage, x=np.asarray(x, dtype=float),
                           parts={"penalty": penalty})


@pytest.fixture
def run(monkeypatch):
    """``run(values)``: _feasible_start with the criterion stage's value at each way's end
    given; returns (x, grid, record)."""
    record = SimpleNamespace(starts=[])

    def fake_objective_factory(values):
        class _Objective:
            def __init__(self, evaluator, samples, grid, *, stage="criterion", **kwargs):
                self.grid, self.stage = grid, stage

            def reset(self) -> None:
                pass

            def evaluate(self, x, gradient=True):
                return SimpleNamespace(value=values[tuple(np.asarray(x, dtype=float))])
        return _Objective

    def run_stage(objective, x0, **kwargs):
        record.starts.append(("bfgs", tuple(x0), objective.grid.guess.copy()))
        objective.grid.guess = np.full((3, 2), 1.0)  # the way's own warm start
        return _report("feasibility", BFGS_END, 0.0)

    def run_gauss_newton(constraints, anchor, *, x0, **kwargs):
        record.starts.append(("gauss-newton", tuple(x0), constraints.grid.guess.copy()))
        constraints.grid.guess = np.full((3, 2), 2.0)
        return _report("feasibility", GAUSS_NEWTON_END, 0.0)

    monkeypatch.setattr(synthesize_module, "run_stage", run_stage)
    monkeypatch.setattr(synthesize_module, "run_gauss_newton", run_gauss_newton)

    def go(values):
        monkeypatch.setattr(synthesize_module, "Objective", fake_objective_factory(values))
        grid = _Grid()
        constraints = _Constraints(grid)
        stages: list = []
        x = synthesize_module._feasible_start(
            None, None, grid, constraints, START.copy(), SynthesisSettings(), stages,
            lambda *a: None, SimpleNamespace(cancelled=False))
        return x, grid, record, stages, constraints
    return go


@pytest.mark.parametrize(("bfgs_value", "gauss_newton_value", "taken", "guess"), [
    (3.0, 1.0, GAUSS_NEWTON_END, 2.0),
    (1.0, 3.0, BFGS_END, 1.0),
])
def test_the_lower_valued_feasible_start_is_taken(run, bfgs_value, gauss_newton_value,
                                                  taken, guess) -> None:
    x, grid, record, stages, constraints = run({tuple(BFGS_END): bfgs_value,
                                                tuple(GAUSS_NEWTON_END): gauss_newton_value})
    np.testing.assert_array_equal(x, taken)
    assert np.all(grid.guess == guess), "the warm start is the taken way's"
    # both ways began at the same start with the same warm start, the cache cleared
    assert [s[0] for s in record.starts] == ["bfgs", "gauss-newton"]
    assert all(s[1] == tuple(START) and np.all(s[2] == 0.0) for s in record.starts)
    assert constraints.resets == 2
    assert len(stages) == 2, "both ways' stages are reported"
