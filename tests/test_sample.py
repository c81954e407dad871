"""The project's synthetic sample (sample_data/): made by the built-in body itself, so an
analysis with the built-in body gives it back. Every bound below is stated with what was
measured when the sample was made (make_sample.py) and why it is the bound."""

from __future__ import annotations

import numpy as np
import pytest

from musclemotion.core import kinematics as kin
from musclemotion.core.builtin_model.registration import scale_to_static
from musclemotion.core.pipeline import AnalysisSettings, analyze
from musclemotion.core.zmp import contact_point_positions, default_feet
from musclemotion.io.capture_reader import read_capture
from musclemotion.io.models import load_model
from musclemotion.sample_data import gait, make_sample, sample_capture_path, sample_static_path

P = make_sample.GaitParameters()


@pytest.fixture(scope="module")
def walk():
    return make_sample.sample_walk(P)


@pytest.fixture(scope="module")
def files():
    return read_capture(sample_capture_path()), read_capture(sample_static_path())


def test_files_are_small_and_say_synthetic():
    for path in (sample_capture_path(), sample_static_path()):
        assert path.stat().st_size < 1_000_000  # the brief: under 1 MB each
    readme = (sample_capture_path().parent / "README.md").read_text(encoding="utf-8")
    assert "**synthetic**" in readme and "Nobody walked" in readme


def test_the_files_are_what_the_generator_makes(files):
    capture, static = files
    truth = make_sample.build_static()
    # float32 millimetres in the file: 1e-6 m
    np.testing.assert_allclose(static.markers, truth.markers, atol=1e-6)
    assert static.subject.mass_kg == 70.0 and static.subject.height_m == pytest.approx(1.75)
    assert capture.marker_labels == static.marker_labels == make_sample.MARKERS
    assert not static.force_plates


def test_coordinates_are_exact_derivatives(walk):
    t = np.linspace(0.3, 3.2, 7)
    h = 1e-5
    for order in (1, 2):
        fd = (walk.coordinates(t + h, order - 1) - walk.coordinates(t - h, order - 1)) / (2 * h)
        # central differences of a smooth series: error ~ h^2 * third derivative, < 1e-5
        np.testing.assert_allclose(walk.coordinates(t, order), fd, atol=1e-5)


def test_joint_curves_stay_near_the_textbook(walk):
    # hip and knee: Winter's key values (gait.KEY_POINTS) within 4.5 deg after the balance
    # step (measured 4.1 and 3.9); the ankle within 3.5 deg (3.4) except toe off, which the
    # balance keeps at -6 deg against Winter's -16
    for joint, bound in (("hip", 4.5), ("knee", 4.5), ("ankle", 3.5)):
        for percent, ours, textbook in gait.key_point_check(walk, joint):
            limit = 10.5 if (joint, percent) == ("ankle", 62.0) else bound
            assert abs(ours - textbook) < limit, (joint, percent)


def _rolling_points(walk, t):
    model = walk.model
    feet = default_feet(model)
    q, qd = walk.coordinates(t), walk.coordinates(t, 1)
    pos, owner = contact_point_positions(model, q, feet)
    bodies = np.array([p.body for f in feet for p in f.points])
    offsets = np.array([p.offset for f in feet for p in f.points])
    vel = np.einsum("fpij,fj->fpi", kin.point_jacobians(model, q, bodies, offsets), qd)
    out = []
    for k in range(len(feet)):
        h = pos[:, owner == k, 1]
        soft = np.exp(-(h - h.min(axis=1, keepdims=True)) / 0.003)
        soft /= soft.sum(axis=1, keepdims=True)
        out.append((h.min(axis=1), np.einsum("fp,fpi->fi", soft, vel[:, owner == k])))
    return out


def test_feet_roll_on_the_floor_without_sliding(walk):
    dt = 0.002
    t = np.arange(walk.first_left_strike_s, walk.first_left_strike_s + walk.stride_s, dt)
    stance = walk.in_stance(t)
    for k, (lowest, velocity) in enumerate(_rolling_points(walk, t)):
        on = stance[:, k]
        slide = np.abs(velocity[on][:, [0, 2]]).sum(axis=0) * dt
        # over a whole stance the rolling point slides under 1.5 cm (measured 8 and 5 mm)
        assert np.all(slide < 0.015)
        # and stays within 1 cm of the floor (measured -4..+7 mm)
        assert np.abs(lowest[on]).max() < 0.01
        # the swing foot clears the floor in mid swing (measured 5 mm; the balance asks 12)
        v = (walk.phase(t) - (0.5 if k == 0 else 0.0)) % 1.0
        assert lowest[(v > walk.stance + 0.03) & (v < 0.97)].min() > 0.0


def test_a_plate_under_every_stance_with_the_cop_on_the_sole(files, walk):
    capture, _ = files
    plates = capture.force_plates
    strikes = sorted((e.time_s, e.context.lower()) for e in capture.events
                     if e.label == "Foot Strike")
    # one plate per foot strike, in walking order: the right stance already under way at
    # 0 s, then the strikes of the events (0.25 s left ... 3.40 s left)
    steps = make_sample.plate_steps(walk, P)
    assert [p.name for p in plates] == [name for name, _, _ in steps]
    assert [(foot, stride) for _, foot, stride in steps][1:] == [
        (foot, make_sample._stride(walk, np.array([t]), foot)[0]) for t, foot in strikes]
    stance = walk.in_stance(plates[0].times)
    feet = [f.name for f in default_feet(walk.model)]
    for plate, (_, foot, stride) in zip(plates, steps, strict=True):
        mine = stance[:, feet.index(foot)] & (
            make_sample._stride(walk, plate.times, foot) == stride)
        loaded = plate.force[:, 2] > 20.0
        # loaded only during its foot's stance (from 2 ms after the strike to 20 ms
        # before the toe off, measured: the shares follow the ZMP from sole to sole)
        assert np.all(mine[loaded]) and np.count_nonzero(loaded) > 0.8 * np.count_nonzero(mine)
        lo, hi = plate.corners.min(axis=0), plate.corners.max(axis=0)
        # whenever loaded, the centre of pressure is on the plate (on its foot's sole)
        assert np.all((plate.cop[loaded] >= lo) & (plate.cop[loaded] <= hi))
        # peak vertical reaction 1.0-1.4 body weights (measured 1.29; the last plate's
        # stance is cut by the end of the capture: 1.11)
        assert 1.0 < plate.force[:, 2].max() / (70.0 * 9.80665) < 1.4
    # the plates touch nowhere (gaps of 10 cm along the walkway, measured)
    x = sorted(p.corners[:, 0].min() for p in plates)
    assert np.all(np.diff(x) > make_sample.GaitParameters().plate_size[0] + 0.05)
    # Newton at every sample: the plates together carry m (g + a_com), so no stance is
    # off the plates (float32 in the file: measured 3e-5 N)
    total = sum(p.force for p in plates)
    needed = 70.0 * (make_sample.com_acceleration(plates[0].times) + [0, 0, 9.80665])
    np.testing.assert_allclose(total, needed, atol=1e-3)


def test_each_foot_stands_on_its_own_load(walk):
    from musclemotion.core.dynamics import newton_euler
    from musclemotion.sample_data.foot_loads import foot_loads

    t = np.arange(0.0, P.duration_s, 0.002)
    loads = foot_loads(walk, t)
    q, qd, qdd = (walk.coordinates(t, d) for d in range(3))
    # the feet together carry exactly what the motion needs (to rounding)
    np.testing.assert_allclose(loads.wrench.sum(axis=1),
                               newton_euler(walk.model, q, qd, qdd).root_wrench, atol=1e-6)
    np.testing.assert_allclose(loads.share.sum(axis=1), 1.0)
    pos, owner = contact_point_positions(walk.model, q, default_feet(walk.model))
    stance = walk.in_stance(t)
    for k in range(2):
        on = loads.share[:, k] > 0
        assert np.all(stance[on, k])
        x = pos[on][:, owner == k, 0]
        # each centre of pressure on its sole: within 1 cm of its heel-to-toe extent
        # (measured 7 mm beyond it, the ZMP at the end of single support)
        cop = loads.cop[on, k, 0]
        assert np.all((cop > x.min(axis=1) - 0.01) & (cop < x.max(axis=1) + 0.01))
    both = stance.all(axis=1)
    # in double support the load passes from foot to foot (the paper's rule would give
    # both feet the ZMP between them): the trailing foot's share falls as the leading
    # foot's rises, with no jump over 0.1 of the weight between 2 ms samples
    assert np.abs(np.diff(loads.share[:, 0])).max() < 0.1
    assert np.all(loads.share[both].min(axis=1) < 1.0)


def test_events_are_the_generated_contacts(files, walk):
    capture, _ = files
    t = np.arange(capture.n_frames) / capture.rate_hz
    stance = walk.in_stance(t)
    for k, context in enumerate(("Right", "Left")):
        strikes = t[1:][np.diff(stance[:, k].astype(int)) == 1]
        labelled = [e.time_s for e in capture.events
                    if e.context == context and e.label == "Foot Strike"]
        # every contact that starts between frames is an event within one frame (10 ms)
        assert len(strikes) == len(labelled)
        np.testing.assert_allclose(strikes, labelled, atol=0.0101)


@pytest.fixture(scope="module")
def analysis(files):
    capture, static = files
    model = load_model("default", height_m=capture.subject.height_m,
                       mass_kg=capture.subject.mass_kg)
    scaled = scale_to_static(model, static, subject=capture.subject)
    return scaled, analyze(scaled.model, capture, AnalysisSettings(muscles=False))


def test_analysis_gives_the_sample_back(analysis):
    scaled, result = analysis
    assert scaled.warnings == ("built-in marker set 'plug_in_gait_full'",)
    # marker RMS a few millimetres: 1 mm of noise and the registration's own joint-centre
    # estimates (Harrington's hips) against the body that made the markers; measured 4.3 mm
    assert result.ik.rms_error.mean() < 0.006
    assert result.ik.max_error.max() < 0.03  # measured 17 mm
    feet = [(c.plate, c.foot) for c in result.ground.contacts]
    assert feet == [(f"FP{k + 1}", ("right", "left")[k % 2]) for k in range(8)]


def test_pelvis_residuals_are_small_with_every_stance_on_a_plate(analysis):
    _, result = analysis
    t = result.times
    weight = 70.0 * 9.80665
    force = np.linalg.norm(result.residual[:, 3:], axis=1)
    com = kin.center_of_mass(result.model, result.kinematics.q)
    moment = np.linalg.norm(result.residual[:, :3] - np.cross(com, result.residual[:, 3:]),
                            axis=1)
    # over the whole trial as the analyze command reports them: force RMS about 5 % of
    # body weight (measured 4.9 %; the first and last 0.1 s, where the 6 Hz filter's end
    # padding corrupts the accelerations, carry most of it: 15 N RMS without them), the
    # moment about the centre of mass under 1 N m/kg (measured 0.13)
    assert np.sqrt(np.mean(force**2)) < 0.055 * weight
    assert np.sqrt(np.mean(moment**2)) < 1.0 * 70.0
    # away from those ends (one period of the cut-off, 0.17 s) the peak force is under
    # 5 % of body weight (measured 30 N, 4.4 %) and the moment about the centre of mass
    # under 20 N m (measured 15.6): the registered body is not exactly the one that
    # walked (its centre of mass 12 mm ahead), and the filter takes a little off the
    # motion's accelerations
    inner = (t > t[0] + 1 / 6) & (t < t[-1] - 1 / 6)
    assert force[inner].max() < 0.05 * weight
    assert moment[inner].max() < 20.0
    # the ends do carry the filter's error: the check above is not vacuous
    assert force[~inner].max() > 0.1 * weight


def test_the_app_grades_the_sample_green():
    """As the app analyses the sample on first start (the built-in body for the file's
    subject, the whole trial, muscles): every quality check green."""
    from musclemotion.gui.quality import GREEN, quality_checks

    capture = read_capture(sample_capture_path())
    model = load_model("default", height_m=capture.subject.height_m,
                       mass_kg=capture.subject.mass_kg)
    result = analyze(model, capture, AnalysisSettings())
    checks = quality_checks(result, 70.0 * 9.80665)
    assert {c.name for c in checks} >= {"Residual force", "Residual moment", "Muscle forces"}
    assert [(c.name, c.grade) for c in checks if c.grade != GREEN] == []
