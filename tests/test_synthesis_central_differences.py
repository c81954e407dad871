"""Which per-sample copies take central differences (gradient.curvature,
CURVATURE_LIMIT): the closed chain's second-order move over its first-order one, and
forward differences where it is small giving the all-central gradient."""

from __future__ import annotations

import numpy as np
import pytest

from musclemotion.core.builtin_model import default_model
from musclemotion.core.synthesis import gradient
from musclemotion.core.synthesis.boundary import BoundaryState, boundary_conditions
from musclemotion.core.synthesis.criteria import SampleModel
from musclemotion.core.synthesis.layout import build_layout, sample_times
from musclemotion.core.synthesis.objective import Objective
from musclemotion.core.synthesis.phases import foot_chains, support_phases
from musclemotion.core.synthesis.postures import leg_posture
from musclemotion.core.synthesis.state import MotionEvaluator

DEG = np.pi / 180


def test_curvature_is_the_second_order_move_over_the_first() -> None:
    base = np.zeros((3, 4))
    linear = np.array([[1e-6, 2e-6, 0, 0], [1e-6, 0, 0, 0], [0, 0, 0, 0]])
    q = linear + np.array([[0, 0, 4e-10, 0], [0, 0, 0, 0], [0, 0, 0, 0]])
    assert np.allclose(gradient.curvature(base, q, linear), [2e-4, 0.0, 0.0])


def _squat(model, knee_end):
    n = model.n_coordinates
    q0 = leg_posture(model, hip_deg=20, knee_deg=40, ankle_deg=15)
    q1 = leg_posture(model, hip_deg=5, knee_deg=knee_end, ankle_deg=3)
    bc = boundary_conditions(model, BoundaryState(0.0, q0, np.zeros(n), np.zeros(n)),
                             BoundaryState(0.4, q1, np.zeros(n), np.zeros(n)))
    chains, _ = foot_chains(model, bc.feet, q0)
    phases = support_phases(0.0, 0.4, bc.foot_names, bc.initial_contact, bc.events)
    sm = SampleModel(model, bc.feet, bc.floor, "torque", q_reference=q0,
                     contact_bodies=tuple(c.contact_body for c in chains),
                     boundary_postures=(q0, q1))
    layout = build_layout(model, chains, phases, 2, ())
    evaluator = MotionEvaluator(layout, bc)
    grid = evaluator.grid(sample_times(0.0, 0.4, 7, layout.switch_times))
    return Objective(evaluator, sm, grid, stage="criterion", reference=1.0,
                     balance_weight=1.0), layout


@pytest.mark.parametrize("knee_end", [8.0, 0.3])
def test_forward_differences_where_the_chain_is_nearly_linear(monkeypatch, knee_end) -> None:
    """A rise in double support: knees ending flexed 8 degrees leave nearly every pelvis
    copy to forward differences; flexed 0.3 degrees (past the built-in leg's longest, at
    1.8 degrees flexed, where the chain is singular) makes the last samples' central
    (where forward differences are off); either way the gradient is the all-central one
    to 1e-5 of its largest entry."""
    objective, layout = _squat(default_model(), knee_end)
    x = 0.05 * np.random.default_rng(2).normal(size=layout.n_unknowns)
    objective.accept(x)
    calls = []
    original = gradient.curvature

    def spy(*args):
        calls.append(original(*args))
        return calls[-1]

    monkeypatch.setattr(gradient, "curvature", spy)
    adaptive = objective.evaluate(x).gradient
    mirrored = int((np.concatenate(calls) > gradient.CURVATURE_LIMIT).sum())
    objective.reset()
    monkeypatch.setattr(gradient, "CURVATURE_LIMIT", -1.0)  # every such copy central
    central = objective.evaluate(x).gradient
    objective.reset()
    monkeypatch.setattr(gradient, "CURVATURE_LIMIT", np.inf)  # every copy forward
    forward = objective.evaluate(x).gradient
    scale = np.abs(central).max()
    assert np.abs(adaptive - central).max() <= 1e-5 * scale
    if knee_end > 1.0:  # measured: 2 of 42 (the last sample's, 1.8e-4), the rest < 4e-5
        assert mirrored <= 4
    else:  # measured: 7 of 42; all forward 8.6e-5 off, the adaptive choice 2.9e-6
        assert mirrored >= 4
        assert np.abs(forward - central).max() > 3e-5 * scale
