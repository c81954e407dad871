"""Foot contact by the force plates where they see the foot (``core.zmp.plate_foot_contact``
and the plate-foot relations of ``core.external_loads``), on small made-up cases."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from musclemotion.core.capture import ExternalLoad, ForcePlate
from musclemotion.core.external_loads import feet_loaded, feet_over_plates, feet_under_loads
from musclemotion.core.zmp import CONTACT_TOLERANCE, ContactPoint, Foot, plate_foot_contact

UP = np.array([0.0, 1.0, 0.0])
#: Two feet of two points each (heel, toe), point owner 0, 0, 1, 1.
OWNER = np.array([0, 0, 1, 1])


def _plate(corners, n=11, rate=10.0, start=0.0) -> ForcePlate:
    zeros = np.zeros((n, 3))
    return ForcePlate("FP1", rate, zeros, zeros, np.full((n, 3), np.nan), zeros,
                      np.asarray(corners, dtype=float), 2, start)


def test_a_seen_foot_is_down_exactly_when_loaded_whatever_its_height():
    """Frame 0: the right foot loaded but 3 cm over the floor (down by its lowest point, the
    toe 4 cm higher not), the left unloaded at the floor (up). Frame 1: neither seen, so
    the geometric rule."""
    heights = np.array([[0.03, 0.07, 0.0, 0.0],
                        [0.03, 0.07, 0.0, 0.0]])
    loaded = np.array([[True, False], [False, False]])
    seen = np.array([[True, True], [False, False]])
    c = plate_foot_contact(heights, OWNER, loaded, seen, floor=0.0)
    assert c.tolist() == [[True, False, False, False], [False, False, True, True]]


def test_a_loaded_foot_sunk_under_the_floor_keeps_its_points_near_the_floor_or_its_lowest():
    """A loaded foot 4 cm under the plates (as the built-in body on BTKData's Plug-in Gait
    walk) with its toe raised 5 cm: the heel and toe both within the tolerance of the
    floor, so both down; a loaded foot is seen even where no plate is said to see it."""
    heights = np.array([[-0.04, 0.01, 0.2, 0.2]])
    c = plate_foot_contact(heights, OWNER, np.array([[True, False]]),
                           np.array([[False, False]]), floor=0.0)
    assert c.tolist() == [[True, True, False, False]]
    raised = np.array([[-0.04, 0.03, 0.2, 0.2]])  # toe beyond both tolerances
    c = plate_foot_contact(raised, OWNER, np.array([[True, False]]),
                           np.array([[True, True]]), floor=0.0)
    assert c.tolist() == [[True, False, False, False]]


def test_plate_foot_contact_refuses_mismatched_shapes():
    with pytest.raises(ValueError, match="do not match"):
        plate_foot_contact(np.zeros((2, 4)), OWNER, np.zeros((2, 2), bool),
                           np.zeros((3, 2), bool), floor=0.0)


def test_feet_loaded_sums_the_vertical_load_on_each_foots_bodies():
    feet = (Foot("right", 1, (ContactPoint("h", 1, np.zeros(3)),
                              ContactPoint("t", 2, np.zeros(3)))),
            Foot("left", 3, (ContactPoint("h", 3, np.zeros(3)),)))
    wrench = np.zeros((3, 4, 6))
    wrench[0, 1, 4] = 15.0
    wrench[0, 2, 4] = 10.0  # 25 N on the right foot's two bodies
    wrench[1, 3, 4] = 20.0  # exactly the threshold: not loaded
    wrench[2, 3, 3] = 500.0  # horizontal only
    assert feet_loaded(wrench, feet, UP).tolist() == [[True, False], [False, False],
                                                      [False, False]]
    assert feet_loaded(wrench, feet, UP, threshold=19.0)[1].tolist() == [False, True]


def test_feet_over_plates_by_any_sole_point_inside_the_corners_while_the_plate_records():
    """A 0.5 x 0.4 m plate from x 0 to 0.5, z 0 to 0.4 (corners clockwise), sampled
    0-1 s: the right foot's toe over it, the left foot beside it; in frame 1 the right
    foot's heel on the edge; frame 2 after the plate's samples end."""
    plate = _plate([[0, 0, 0], [0, 0, 0.4], [0.5, 0, 0.4], [0.5, 0, 0]])
    pts = np.array([
        [[-0.2, 0.05, 0.1], [0.05, 0.0, 0.1], [0.3, 0.0, 0.5], [0.6, 0.0, 0.2]],
        [[0.5, 0.3, 0.2], [0.7, 0.0, 0.2], [0.3, 0.0, -0.01], [0.6, 0.0, 0.2]],
        [[0.2, 0.0, 0.2], [0.3, 0.0, 0.2], [0.2, 0.0, 0.2], [0.3, 0.0, 0.2]],
    ])
    over = feet_over_plates(pts, OWNER, 2, (plate,), np.array([0.0, 0.5, 1.5]), UP)
    assert over.tolist() == [[True, False], [True, False], [False, False]]


def test_plates_without_corners_have_no_footprint():
    plate = _plate(np.full((4, 3), np.nan))
    assert feet_over_plates(np.zeros((1, 4, 3)), OWNER, 2, (plate,), np.zeros(1), UP) is None
    assert feet_over_plates(np.zeros((1, 4, 3)), OWNER, 2, (), np.zeros(1), UP) is None


def test_feet_under_loads_where_an_external_load_on_their_bodies_reaches():
    """OpenSim's ExternalLoads: plate 1 given to calcn_r, its data missing at frame 2;
    a load on the pelvis sees no foot."""
    model = SimpleNamespace(body_names=("ground", "pelvis", "calcn_r", "toes_r", "calcn_l",
                                        "toes_l"))
    feet = (Foot("right", 2, (ContactPoint("h", 2, np.zeros(3)),
                              ContactPoint("t", 3, np.zeros(3)))),
            Foot("left", 4, (ContactPoint("h", 4, np.zeros(3)),
                             ContactPoint("t", 5, np.zeros(3)))))
    t = np.linspace(0, 1, 3)
    loads = (ExternalLoad("right", "calcn_r", t, np.zeros((3, 3)), None, None),
             ExternalLoad("push", "pelvis", t, np.zeros((3, 3)), None, None))
    seen = feet_under_loads(model, feet, loads, {"right": np.array([2])}, 3)
    assert seen.tolist() == [[True, False], [True, False], [False, False]]


def test_the_tolerance_is_the_geometric_rules():
    """Where no plate sees a foot the rule is :func:`foot_contact`'s: a point less than
    :data:`CONTACT_TOLERANCE` over the floor."""
    heights = np.array([[CONTACT_TOLERANCE - 1e-4, CONTACT_TOLERANCE + 1e-4, 1.0, 1.0]])
    none = np.zeros((1, 2), bool)
    c = plate_foot_contact(heights, OWNER, none, none, floor=0.0)
    assert c.tolist() == [[True, False, False, False]]
