"""The analysis' floor (``core.pipeline``): the force plates' surface, for the ZMP, the
measured centre of pressure and the feet's contact alike; and the feet's contact by the
plates' loads where the plates see the feet.

Until 2026-12-24 the analysis took the plates' corners when every plate gave them and else
the lowest sole point of the analysed frames, so that an OpenSim GRF file's plates (no
corners) put the floor of OpenSim's gait2354 walk at a fitted toe 4.9 mm below the plates'
surface (-0.0124 m against -0.0075 m); and it judged the feet's contact above the lowest
sole point whatever the floor (on the bundled sample 1.4 cm below its plates). Then, until
commit "foot contact from the plates' loads", by the sole points' height above the plates'
surface alone: the bundled sample's swing foot, 1.5 cm over its plate, counted as down (a
foot down where its plates carry more than 20 N in 72 % of the foot-frames), and on
BTKData's Plug-in Gait walk, whose fitted built-in body stands 3.8-4.0 cm under the plates,
both feet were down in nearly every frame.
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from musclemotion.core.external_loads import feet_loaded, feet_over_plates
from musclemotion.core.pipeline import AnalysisSettings, analyze, balance, prepare_markers
from musclemotion.core.zmp import (
    contact_point_positions,
    default_feet,
    foot_contact,
    plate_foot_contact,
    stability,
    up_vector,
)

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


def _down_and_loaded(result, contact=None):
    """Each foot down (any sole point in contact) and loaded (its plates' vertical load on
    its bodies over 20 N), (T, 2) each."""
    model = result.model
    feet = default_feet(model)
    _, owner = contact_point_positions(model, result.kinematics.q[:1], feet)
    contact = result.balance.contact if contact is None else contact
    down = np.stack([contact[:, owner == k].any(axis=1) for k in range(len(feet))], axis=1)
    return down, feet_loaded(result.ground.wrench, feet, up_vector(model))


def _balance(sample, plates):
    model, prepared, result = sample
    warnings: list[str] = []
    capture = dataclasses.replace(prepared, force_plates=plates)
    out = balance(model, result.kinematics, result.ground, result.residual, capture, None,
                  warnings)
    return out, warnings


def test_sample_feet_are_down_exactly_where_their_plates_carry_them(sample):
    """The sample's floor is its plates' surface (0 from the corners) and its feet stand
    over the plates in every frame: each foot is down exactly where its plates carry more
    than 20 N (before: by height above the plates alone, down in 608 foot-frames against
    409 loaded, agreeing in 72 %; the swing foot passes 1.5 cm over the plate)."""
    model, prepared, result = sample
    heights = _heights(result)
    assert result.balance.ground_height == pytest.approx(0.0, abs=1e-9)
    assert heights.min() < -0.01
    feet = default_feet(model)
    pos, owner = contact_point_positions(model, result.kinematics.q, feet)
    over = feet_over_plates(pos, owner, len(feet), prepared.force_plates,
                            result.kinematics.times, up_vector(model))
    assert over.all()
    down, loaded = _down_and_loaded(result)
    np.testing.assert_array_equal(down, loaded)
    assert 0 < loaded.sum() < loaded.size
    expected = plate_foot_contact(heights, owner, loaded, over, floor=0.0)
    np.testing.assert_array_equal(result.balance.contact, expected)
    geometric = foot_contact(heights, floor=0.0)
    assert (geometric & ~result.balance.contact).sum() > 200  # the swing foot, near the floor
    assert not [w for w in result.warnings if "soles" in w]


def test_the_support_polygon_holds_the_measured_centre_of_pressure(sample):
    """With the feet down where the plates carry them the measured centre of pressure lies
    inside the support polygon in 94.3 % of the sample's frames (the rest in single
    support, at most 2.6 cm beyond the heel or toe points: the points are the contact
    spheres' bottoms, not the sole's outline); the ZMP inside 92.6 % (before 99.7 %, the
    swing foot widening the polygon)."""
    model, _, result = sample
    bal = result.balance
    feet = default_feet(model)
    pos, _ = contact_point_positions(model, result.kinematics.q, feet)
    cop = bal.cop
    loaded = np.isfinite(cop).all(axis=1)
    measured = stability(np.where(loaded[:, None], cop, 0.0), pos, bal.contact,
                         np.full(len(cop), 700.0), up_vector(model))
    assert measured.inside[loaded].mean() >= 0.93
    assert measured.distance[loaded].max() < 0.03
    assert 0.90 <= bal.stability.inside.mean() <= 0.95


def test_plates_without_corners_give_the_floor_by_their_centres_of_pressure(sample):
    """Plates as an OpenSim GRF file gives them (NaN corners): the floor is where their
    centres of pressure lie, the same 0 as from the corners (before: the lowest sole
    point, -1.4 cm). Without a footprint a plate sees only the foot it carries: the loaded
    feet are down as with corners, the unloaded ones by their height above the floor."""
    _, prepared, result = sample
    plates = tuple(dataclasses.replace(p, corners=np.full((4, 3), np.nan))
                   for p in prepared.force_plates)
    out, warnings = _balance(sample, plates)
    assert out.ground_height == pytest.approx(0.0, abs=1e-6)
    down, loaded = _down_and_loaded(result, out.contact)
    assert down[loaded].all()
    _, owner = contact_point_positions(result.model, result.kinematics.q[:1],
                                       default_feet(result.model))
    by_load = loaded[:, owner]
    np.testing.assert_array_equal(out.contact[by_load], result.balance.contact[by_load])
    np.testing.assert_array_equal(out.contact[~by_load],
                                  foot_contact(_heights(result), floor=0.0)[~by_load])
    assert not warnings


def test_soles_far_from_the_plates_surface_are_warned_of(sample):
    """Plates 4 cm above where the model's feet stand (as the built-in body stands 3.8-4.0
    cm under the plates of BTKData's Plug-in Gait walk): the floor follows the plates, and
    one warning names both feet's offset (the sample's loaded soles are 2 mm under its
    plates: -4.2 cm); the feet are still down exactly where the plates carry them (before:
    by height alone, 81 % of the point-frames down, both feet in nearly every frame), a
    loaded foot with every sole point less than the tolerance over the raised floor."""
    model, prepared, result = sample
    up = up_vector(model)
    plates = tuple(dataclasses.replace(p, corners=p.corners + 0.04 * up)
                   for p in prepared.force_plates)
    out, warnings = _balance(sample, plates)
    assert out.ground_height == pytest.approx(0.04)
    down, loaded = _down_and_loaded(result, out.contact)
    np.testing.assert_array_equal(down, loaded)
    assert out.contact.mean() < 0.6
    assert len(warnings) == 1
    offsets = dict(re.findall(r"(right|left) ([-+][0-9.]+) cm", warnings[0]))
    assert set(offsets) == {"right", "left"}
    assert all(-4.6 <= float(v) <= -4.0 for v in offsets.values())


@pytest.mark.reference
def test_gait2354_floor_is_the_plates_surface_and_contact_follows_the_plates(reference):
    """OpenSim's gait2354 walk (TRC + GRF .mot + ExternalLoads, plates without corners):
    the floor is the plates' surface (-0.0075 m; before, the lowest sole point -0.0124 m),
    the ExternalLoads give each foot a plate for the whole trial, so each foot is down
    exactly where its loads exceed 20 N (before, by height above the plates, in 93.0 % of
    the foot-frames: 21 of 302 down but unloaded), and the measured COP lies inside the
    support polygon in every frame."""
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
    loaded_cop = np.isfinite(bal.cop).all(axis=1)
    assert loaded_cop.all()  # a treadmill: both plates carry someone throughout
    measured = stability(bal.cop, pos, bal.contact, np.full(len(bal.cop), 700.0), up)
    assert measured.inside.all()
    down, loaded = _down_and_loaded(result)
    np.testing.assert_array_equal(down, loaded)
    geometric = foot_contact(pos @ up, floor=PLATE_SURFACE)
    by_load = loaded[:, owner]
    assert (bal.contact[by_load] >= geometric[by_load]).all()  # plus the near-lowest points
    assert not bal.contact[~by_load].any()
    assert 0.64 <= bal.stability.inside.mean() <= 0.66  # 64.9 %; before 62.3 %
    assert not [w for w in result.warnings if "soles" in w]


@pytest.mark.reference
def test_plug_in_gait_feet_follow_the_plates_where_they_stand_on_them(reference):
    """BTKData's Plug-in Gait walk on the built-in body (three C3D plates with corners; the
    fitted soles 3.8-4.0 cm under the plates): where a foot stands over a plate it is down
    exactly where the plate carries it (before, by height, in 61.5 % of those foot-frames,
    the swing foot passing over a plate counted down); off the plates by its height above
    the plates' surface, as before."""
    from musclemotion.io.trial_inputs import load_trial_inputs

    c3d = reference / "c3d"
    trial = load_trial_inputs(c3d / "PiG_Motion3_FF.c3d", static=c3d / "PiG_Calibration3_FF.c3d",
                              muscles=False)
    result = analyze(trial.model, trial.capture, trial.settings)
    model = result.model
    feet = default_feet(model)
    pos, owner = contact_point_positions(model, result.kinematics.q, feet)
    prepared = prepare_markers(model, trial.capture, 10)[0]
    over = feet_over_plates(pos, owner, len(feet), prepared.force_plates,
                            result.kinematics.times, up_vector(model))
    down, loaded = _down_and_loaded(result)
    assert not (loaded & ~over).any()
    assert 100 < over.sum() < over.size  # 330 of 586 foot-frames over a plate
    np.testing.assert_array_equal(down[over], loaded[over])
    off = ~over[:, owner]
    geometric = foot_contact(pos @ up_vector(model), floor=result.balance.ground_height)
    np.testing.assert_array_equal(result.balance.contact[off], geometric[off])
    assert [w for w in result.warnings if "soles" in w]
