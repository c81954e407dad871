"""The 3D view's support polygon is the analysis' own (``result.balance.contact``).

Until commit "foot contact from the plates' loads" the view judged the contact itself,
above the lowest sole point of the motion, while the analysis judged it from the plates'
surface (and now by the plates' loads where they see the feet): the polygon drawn was not
the one the ZMP-inside fraction was counted against.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from musclemotion.core.pipeline import AnalysisSettings, analyze
from musclemotion.core.zmp import (
    contact_point_positions,
    default_feet,
    foot_contact,
    support_polygon,
    up_vector,
)
from musclemotion.gui.views.analysis_geometry import (
    model_to_display,
    polygon_segments,
    support_outline,
)


@pytest.fixture(scope="module")
def result():
    from musclemotion.core.builtin_model import default_model
    from musclemotion.io.capture_reader import read_capture
    from musclemotion.sample_data import sample_capture_path

    return analyze(default_model(), read_capture(sample_capture_path()),
                   AnalysisSettings(muscles=False))


def _drawn(result, contact):
    model = result.model
    up = up_vector(model)
    points = contact_point_positions(model, result.kinematics.q, default_feet(model))[0]
    polygon = support_polygon(points, contact, up, result.balance.ground_height)
    segments, valid = polygon_segments(polygon)
    return (segments @ model_to_display(model).T).astype(np.float32), valid


def test_the_view_draws_the_analysis_contact(result):
    rotation = model_to_display(result.model)
    segments, valid = support_outline(result, rotation)
    want, want_valid = _drawn(result, result.balance.contact)
    np.testing.assert_array_equal(valid, want_valid)
    np.testing.assert_allclose(segments, want, atol=1e-6)
    model = result.model
    points = contact_point_positions(model, result.kinematics.q, default_feet(model))[0]
    lowest = foot_contact(points @ up_vector(model))  # what the view drew before
    assert not np.array_equal(lowest, result.balance.contact)
    assert not np.array_equal(_drawn(result, lowest)[1], valid)


def test_the_view_follows_a_changed_contact_and_falls_back_without_one(result):
    rotation = model_to_display(result.model)
    none = np.zeros_like(result.balance.contact)
    quiet = dataclasses.replace(result, balance=dataclasses.replace(result.balance,
                                                                    contact=none))
    assert not support_outline(quiet, rotation)[1].any()
    missing = dataclasses.replace(result, balance=dataclasses.replace(result.balance,
                                                                      contact=None))
    model = result.model
    points = contact_point_positions(model, result.kinematics.q, default_feet(model))[0]
    by_height = foot_contact(points @ up_vector(model), floor=result.balance.ground_height)
    np.testing.assert_array_equal(support_outline(missing, rotation)[1],
                                  _drawn(result, by_height)[1])
