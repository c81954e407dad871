"""The analysis' floor (``core.pipeline``): the force plates' surface, for the ZMP, the
measured centre of pressure and the feet's contact alike.

Until 2026-12-24 the analysis took the plates' corners when every plate gave them and else
the lowest sole point of the analysed frames, so that an OpenSim GRF file's plates (no
corners) put the floor of OpenSim's gait2354 walk at a fitted toe 4.9 mm below the plates'
surface (-0.0124 m against -0.0075 m); and it judged the feet's contact above the lowest
sole point whatever the floor (on the bundled sample 1.4 cm below its plates).
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from musclemotion.core.pipeline import AnalysisSettings, analyze, balance, prepare_markers
from musclemotion.core.zmp import contact_point_positions, default_feet, foot_contact, up_vector

#: The gait2354 GRF file's centre-of-pressure height (ground_force_py), m.
PLATE_SURFACE = -0.0075


@pytest.fixture(scope="module")
def sample():
    """The bundled sample (C3D plates with corners, floor y = 0) on the built-in body:
    the model, the capture in the model's axes and the analysis without muscles."""
    from musclemotion.core.builtin_model import default_model
    from musclemotion.io.capture_reader import read_capture
    from musclemotion.sample_data import sample_capture_path

    model = default_model()
    capture = read_capture(sample_capture_path())
    result = analyze(model, capture, AnalysisSettings(muscles=False))
    return model, prepare_markers(model, capture, 10)[0], result


def _heights(result) -> np.ndarray:
    model = result.model
    pos, _ = contact_point_positions(model, result.kinematics.q, default_feet(model))
    return pos @ up_vector(model)


def _balance(sample, plates):
    model, prepared, result = sample
    warnings: list[str] = []
    capture = dataclasses.replace(prepared, force_plates=plates)
    out = balance(model, result.kinematics, result.ground, result.residual, capture, None,
                  warnings)
    return out, warnings


def test_sample_contact_is_judged_from_the_plates_surface(sample):
    """The sample's floor is its plates' surface (0 from the corners) and the contact is
    judged from it, not from the lowest sole point (1.4 cm lower: there fewer points
    were down)."""
    _, _, result = sample
    heights = _heights(result)
    assert result.balance.ground_height == pytest.approx(0.0, abs=1e-9)
    assert heights.min() < -0.01
    assert np.array_equal(result.balance.contact, foot_contact(heights, floor=0.0))
    assert not np.array_equal(result.balance.contact, foot_contact(heights))
    assert not [w for w in result.warnings if "soles" in w]


def test_plates_without_corners_give_the_floor_by_their_centres_of_pressure(sample):
    """Plates as an OpenSim GRF file gives them (NaN corners): the floor is where their
    centres of pressure lie, the same 0 as from the corners (before: the lowest sole
    point, -1.4 cm)."""
    _, prepared, result = sample
    plates = tuple(dataclasses.replace(p, corners=np.full((4, 3), np.nan))
                   for p in prepared.force_plates)
    out, warnings = _balance(sample, plates)
    assert out.ground_height == pytest.approx(0.0, abs=1e-6)
    assert np.array_equal(out.contact, result.balance.contact)
    np.testing.assert_allclose(out.stability.inside, result.balance.stability.inside)
    assert not warnings


def test_soles_far_from_the_plates_surface_are_warned_of(sample):
    """Plates 4 cm above where the model's feet stand (as the built-in body stands 3.8-4.0
    cm under the plates of BTKData's Plug-in Gait walk): the floor follows the plates,
    more sole points are down (81 % of point-frames against 58 %), and one warning names
    both feet's offset (the sample's loaded soles are 2 mm under its plates: -4.2 cm)."""
    model, prepared, _ = sample
    up = up_vector(model)
    plates = tuple(dataclasses.replace(p, corners=p.corners + 0.04 * up)
                   for p in prepared.force_plates)
    out, warnings = _balance(sample, plates)
    assert out.ground_height == pytest.approx(0.04)
    assert out.contact.mean() > 0.75 > 0.6 > sample[2].balance.contact.mean()
    assert len(warnings) == 1
    offsets = dict(re.findall(r"(right|left) ([-+][0-9.]+) cm", warnings[0]))
    assert set(offsets) == {"right", "left"}
    assert all(-4.6 <= float(v) <= -4.0 for v in offsets.values())


@pytest.mark.reference
def test_gait2354_floor_is_the_plates_surface_and_contact_follows_the_plates(reference):
    """OpenSim's gait2354 walk (TRC + GRF .mot + ExternalLoads, plates without corners):
    the floor is the plates' surface (-0.0075 m; before, the lowest sole point -0.0124 m),
    the contact is judged from it, the measured COP lies inside the support polygon in
    every loaded frame, and each foot is down where its loads exceed 20 N in at least 92 %
    of the foot-frames (measured 93.0 %, 21 of 302 down but unloaded, none loaded but up;
    83.4 % with a 3 cm tolerance)."""
    from musclemotion.core.zmp import stability
    from musclemotion.io.trial_inputs import load_trial_inputs

    ref = reference / "gait2354_walk"
    trial = load_trial_inputs(ref / "subject01_walk1.trc", model=ref / "subject01_simbody.osim",
                              grf=ref / "subject01_walk1_grf.mot",
                              external_loads=ref / "subject01_walk1_grf.xml",
                              ik_setup=ref / "setup_IK.xml", muscles=False)
    result = analyze(trial.model, trial.capture, trial.settings)
    bal = result.balance
    assert bal.ground_height == pytest.approx(PLATE_SURFACE, abs=1e-6)
    model = result.model
    up = up_vector(model)
    feet = default_feet(model)
    pos, owner = contact_point_positions(model, result.kinematics.q, feet)
    assert np.array_equal(bal.contact, foot_contact(pos @ up, floor=PLATE_SURFACE))
    loaded_cop = np.isfinite(bal.cop).all(axis=1)
    assert loaded_cop.all()  # a treadmill: both plates carry someone throughout
    measured = stability(bal.cop, pos, bal.contact, np.full(len(bal.cop), 700.0), up)
    assert measured.inside.all()
    vertical = result.ground.wrench[..., 3:] @ up
    loaded = np.stack([vertical[:, list(f.bodies)].sum(axis=1) > 20.0 for f in feet], axis=1)
    down = np.stack([bal.contact[:, owner == k].any(axis=1) for k in range(len(feet))],
                    axis=1)
    assert np.mean(down == loaded) >= 0.92
    assert not [w for w in result.warnings if "soles" in w]
