"""The criteria of a given motion (:mod:`musclemotion.core.synthesis.motion_criteria`).

The reference values are the optimiser's own: fed the synthesised motion on the
optimiser's grid (``SynthesisResult.grid_motion``), :func:`motion_criteria` must give
``SynthesisResult.criterion_value`` (1e-6 relative; measured: equal to the last bit), and
:func:`stability_summary` the result's S and ZMP-inside fraction. Small settings (one
harmonic, 7 samples, 3 iterations) on the paper's body rising from a half squat
(``benchmarks/bench_synthesis.py``'s ``squat_rise``) keep each synthesis under a second.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from musclemotion.core.builtin_model import default_model
from musclemotion.core.errors import DataMismatchError
from musclemotion.core.synthesis import SynthesisSettings, synthesize
from musclemotion.core.synthesis.criteria import CRITERIA
from musclemotion.core.synthesis.motion_criteria import (
    contact_from_events,
    motion_criteria,
    priced_criteria,
    stability_summary,
)
from musclemotion.core.synthesis.phases import GaitEvent

ROOT = Path(__file__).resolve().parent.parent
SMALL = dict(harmonics=1, samples=7, max_iterations=3)


@pytest.fixture(scope="module")
def model():
    return default_model()


@pytest.fixture(scope="module")
def squat(model):
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        from bench_synthesis import squat_rise
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    return squat_rise(model, 0.5)


def _of(model, boundary, motion, **kw):
    return motion_criteria(model, motion.times, motion.q, motion.qd, motion.qdd,
                           motion.contact, feet=boundary.feet, floor=boundary.floor, **kw)


@pytest.mark.parametrize(("criterion", "balance_weight", "levenberg_marquardt"), [
    ("torque", 0.1, True),
    ("muscle-action", 0.1, True),
    # no balance term, BFGS alone: the optimum leaves the support area, so the stability
    # stage runs and the criterion value is that of the stabilised motion
    ("muscle-action", 0.0, False),
])
def test_the_optimisers_value_on_its_grid(model, squat, criterion, balance_weight,
                                          levenberg_marquardt) -> None:
    result = synthesize(model, squat, SynthesisSettings(
        criterion=criterion, balance_weight=balance_weight,
        levenberg_marquardt=levenberg_marquardt, **SMALL))
    if balance_weight == 0.0:
        assert [s.stage for s in result.stages][-1] == "stability"
    grid = result.grid_motion
    values = _of(model, squat, grid)
    assert set(values) == set(CRITERIA)
    np.testing.assert_allclose(values[criterion], result.criterion_value, rtol=1e-6)
    # every criterion is finite and positive, and an omitted floor is the boundary's
    assert all(np.isfinite(v) and v > 0 for v in values.values())
    default_floor = motion_criteria(model, grid.times, grid.q, grid.qd, grid.qdd,
                                    grid.contact, criteria=[criterion])
    np.testing.assert_allclose(default_floor[criterion], result.criterion_value, rtol=1e-6)
    for motion in (grid, result.motion):
        S, inside = stability_summary(model, motion.times, motion.q, motion.qd, motion.qdd,
                                      motion.contact, feet=squat.feet, floor=squat.floor)
        np.testing.assert_allclose(S, motion.S, rtol=1e-9, atol=1e-12)
        assert inside == pytest.approx(motion.zmp_inside_fraction)
    np.testing.assert_allclose(stability_summary(model, grid.times, grid.q, grid.qd,
                                                 grid.qdd, grid.contact)[0], result.S_after,
                               rtol=1e-9, atol=1e-12)


def test_torque_change_and_a_denser_time_base(model, squat) -> None:
    """The torque change (differences of consecutive samples) is the optimiser's too. On
    the output times (26 samples rather than 7) the torque and the muscle work stay within
    5 % of their values on the optimiser's grid and the muscle action within 20 % (two
    quadratures of one smooth motion; measured 3 %, 2 %, 6 %). Not the torque change: the
    differences of 7 samples miss most of the torques' quick changes (measured 4.7e4 on
    the grid, 1.04e5 on 26 samples, 1.10e5 on 101), so a motion is compared with another
    on one time base only."""
    result = synthesize(model, squat, SynthesisSettings(criterion="torque-change", **SMALL),
                        output_times=np.linspace(0.0, 0.5, 26))
    grid = _of(model, squat, result.grid_motion)
    np.testing.assert_allclose(grid["torque-change"], result.criterion_value, rtol=1e-6)
    dense = _of(model, squat, result.motion)
    for name, rel in (("torque", 0.05), ("muscle-work", 0.05), ("muscle-action", 0.2)):
        assert dense[name] == pytest.approx(grid[name], rel=rel), name
    assert dense["torque-change"] > grid["torque-change"]


def test_contact_from_events_matches_the_synthesis(model) -> None:
    """The paper's kick: the right foot leaves at 0.1 s; the contact the synthesis used at
    its output times, and on its grid, is the one derived from the events."""
    sys.path.insert(0, str(ROOT / "examples"))
    try:
        import kick
        from paper_common import at_rest
    finally:
        sys.path.remove(str(ROOT / "examples"))
    from musclemotion.core.synthesis.boundary import boundary_conditions

    q0, q1 = kick.postures(model)
    boundary = boundary_conditions(model, at_rest(0.0, q0), at_rest(0.5, q1),
                                   events=(GaitEvent(0.1, "right", "off"),),
                                   initial_contact=(True, True))
    result = synthesize(model, boundary, SynthesisSettings(criterion="torque", **SMALL),
                        output_times=np.linspace(0.0, 0.5, 26))
    for motion in (result.motion, result.grid_motion):
        contact = contact_from_events(motion.times, boundary.foot_names,
                                      boundary.initial_contact, boundary.events)
        np.testing.assert_array_equal(contact, motion.contact)
    grid = result.grid_motion
    np.testing.assert_allclose(_of(model, boundary, grid, criteria=["torque"])["torque"],
                               result.criterion_value, rtol=1e-6)


def test_contact_from_events_by_hand() -> None:
    times = np.array([0.0, 0.1, 0.2, 0.3, 0.4])
    events = (GaitEvent(0.1, "right", "off"), GaitEvent(0.3, "right", "strike"),
              GaitEvent(0.35, "nose", "off"), GaitEvent(0.4, "left", "off"))
    contact = contact_from_events(times, ("right", "left"), (True, True), events)
    np.testing.assert_array_equal(contact[:, 0], [True, True, False, True, True])
    np.testing.assert_array_equal(contact[:, 1], True)  # the last time's event is ignored
    with pytest.raises(DataMismatchError, match="initial contacts"):
        contact_from_events(times, ("right", "left"), (True,), events)


def test_wrong_shapes_and_models_without_muscles(model, squat) -> None:
    n = model.n_coordinates
    times = np.array([0.0, 0.1, 0.2])
    q = np.tile(squat.start.q, (3, 1))
    with pytest.raises(DataMismatchError, match="contact must have shape"):
        motion_criteria(model, times, q, np.zeros((3, n)), np.zeros((3, n)),
                        np.ones((3, 3), dtype=bool))
    with pytest.raises(DataMismatchError, match="qd must have shape"):
        motion_criteria(model, times, q, np.zeros((2, n)), np.zeros((3, n)),
                        np.ones((3, 2), dtype=bool))
    with pytest.raises(DataMismatchError, match="increase"):
        motion_criteria(model, times[::-1], q, np.zeros((3, n)), np.zeros((3, n)),
                        np.ones((3, 2), dtype=bool))
    assert priced_criteria(model) == CRITERIA
    from dataclasses import replace

    bare = replace(model, muscles=())
    assert priced_criteria(bare) == ("torque", "torque-change")
    values = motion_criteria(bare, times, q, np.zeros((3, n)), np.zeros((3, n)),
                             np.ones((3, 2), dtype=bool), criteria=priced_criteria(bare))
    # standing still on both feet: the torques hold the posture, they do not change
    assert values["torque"] > 0 and values["torque-change"] == pytest.approx(0.0, abs=1e-9)
