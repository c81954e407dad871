"""Synthesis on an imported OpenSim model: gait2354's scaled subject01 on OpenSim's walking
example (a treadmill walk: markers in mm, Y up; two plates read from an OpenSim GRF .mot,
which gives no plate corners; the ExternalLoads file puts them on calcn_r/calcn_l).

The floor is the plates' surface, the height of the GRF file's centres of pressure
(-0.0075 m). Until 2026-12-23 it was the analysis' ground height, which without corners is
the lowest sole point of the fitted frames: the left toe pushing off at 0.7 s, 1.9 cm below
the plates. The right foot, flat on the plates, then stood 2.6-3.5 cm above that floor,
beyond the 3 cm contact tolerance at most of its sole points; its support polygon shrank to
the two toe points in mid and late stance and the synthesis' ZMP was out at 14 of the 31
frames of 0.7-1.2 s (defaults and the small settings below alike).
"""

from __future__ import annotations

import numpy as np
import pytest

from musclemotion.core.capture import ForcePlate
from musclemotion.core.external_loads import plates_floor_height
from musclemotion.core.synthesis.boundary import CONTACT_TOLERANCE
from musclemotion.core.zmp import contact_point_positions, up_vector

T_FROM, T_TO = 0.7, 1.2
#: The GRF file's centre-of-pressure height (ground_force_py), m.
PLATE_SURFACE = -0.0075
SMALL = {"harmonics": 1, "samples": 7, "max_iterations": 5}


def _plate(cop_height: float, corners: np.ndarray) -> ForcePlate:
    n = 5
    force = np.tile([0.0, 700.0, 0.0], (n, 1))
    force[0, 1] = 0.0  # unloaded: no centre of pressure
    cop = np.tile([0.3, cop_height, 0.1], (n, 1))
    cop[0] = np.nan
    return ForcePlate("p", 100.0, force, np.zeros((n, 3)), cop, np.zeros((n, 3)), corners)


def test_plates_floor_from_corners_else_centres_of_pressure():
    up = np.array([0.0, 1.0, 0.0])
    no_corners = np.full((4, 3), np.nan)
    assert plates_floor_height((_plate(-0.0075, no_corners),), up) == pytest.approx(-0.0075)
    corners = np.array([[0, 0.01, 0], [0.6, 0.01, 0], [0.6, 0.01, 0.4], [0, 0.01, 0.4]])
    both = (_plate(-0.0075, corners), _plate(0.5, corners))
    assert plates_floor_height(both, up) == pytest.approx(0.01)  # the corners win
    assert plates_floor_height((), up) is None


@pytest.fixture(scope="module")
def inputs(reference):
    from musclemotion.io.synthesis_inputs import load_synthesis_inputs

    folder = reference / "gait2354_walk"
    return load_synthesis_inputs(folder / "subject01_walk1.trc", T_FROM, T_TO,
                                 model=folder / "subject01_simbody.osim",
                                 grf=folder / "subject01_walk1_grf.mot",
                                 external_loads=folder / "subject01_walk1_grf.xml")


def test_floor_is_the_plates_surface(inputs):
    """The floor is where the GRF file's centres of pressure lie, and in mid stance
    (0.8-1.0 s) the right foot's whole sole is within the contact tolerance of it: its
    support polygon is the foot, not its toes (with the lowest sole point as the floor
    only its two toe points were from 0.95 s on)."""
    boundary = inputs.boundary
    assert boundary.floor == pytest.approx(PLATE_SURFACE, abs=1e-9)
    assert [(e.foot, e.kind) for e in boundary.events] == [("left", "off")]
    times, q = inputs.reference
    stance = (times > 0.8 - 1e-9) & (times < 1.0 + 1e-9)
    pos, owner = contact_point_positions(inputs.model, q[stance], boundary.feet)
    heights = pos[:, owner == boundary.foot_names.index("right")] @ up_vector(inputs.model)
    above = heights - boundary.floor
    assert np.all((above > 0.0) & (above < CONTACT_TOLERANCE)), above


def test_synthesis_is_stable_at_every_frame(inputs):
    """The small settings' synthesis keeps the ZMP inside at every captured frame (before
    the floor fix: 17 of 31, S 7.2 -> 6.7 N m s, 186 evaluations; after: 31 of 31, S 1.06
    -> 0, 14 evaluations, about 10 s)."""
    from musclemotion.core.synthesis import SynthesisSettings, synthesize

    result = synthesize(inputs.model, inputs.boundary, SynthesisSettings(**SMALL),
                        reference=inputs.reference, output_times=inputs.frames)
    inside = result.motion.stability.inside
    assert inside.size == 31
    assert inside.all(), np.flatnonzero(~inside)
    assert result.S_after == 0.0
    assert not result.warnings
