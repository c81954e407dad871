"""Postures from a few joint angles, standing on the floor."""

from __future__ import annotations

import numpy as np
import pytest

from musclemotion.core.builtin_model import default_model
from musclemotion.core.synthesis.postures import leg_posture, on_floor
from musclemotion.core.zmp import contact_point_positions, default_feet, up_vector


@pytest.fixture(scope="module")
def body():
    return default_model()


def _lowest(model, q):
    pos, _ = contact_point_positions(model, np.atleast_2d(q), default_feet(model))
    return (pos @ up_vector(model)).min(axis=1)


def test_a_squat_posture_stands_on_the_floor_with_both_legs_alike(body):
    q = leg_posture(body, hip_deg=40, knee_deg=70, ankle_deg=25, adduction_deg=4, floor=0.02)
    assert np.isclose(_lowest(body, q)[0], 0.02, atol=1e-12)
    for side in "rl":
        assert np.isclose(q[body.coordinate_index(f"knee_angle_{side}")], -np.radians(70))
        assert np.isclose(q[body.coordinate_index(f"hip_flexion_{side}")], np.radians(40))
        assert np.isclose(q[body.coordinate_index(f"ankle_angle_{side}")], np.radians(25))
        assert np.isclose(q[body.coordinate_index(f"hip_adduction_{side}")], np.radians(4))
    deeper = leg_posture(body, hip_deg=60, knee_deg=100, ankle_deg=30)
    ty = body.coordinate_index("pelvis_ty")
    assert deeper[ty] < q[ty] - 0.02  # a deeper squat sits lower


def test_on_floor_moves_each_frame_alone(body):
    q = np.tile(leg_posture(body), (3, 1))
    q[:, body.coordinate_index("pelvis_ty")] += [0.1, -0.05, 0.0]
    q[1, body.coordinate_index("knee_angle_r")] = -np.radians(30)
    assert np.allclose(_lowest(body, on_floor(body, q)), 0.0, atol=1e-12)
    single = on_floor(body, q[1])
    assert single.shape == q[1].shape and np.allclose(single, on_floor(body, q)[1])
