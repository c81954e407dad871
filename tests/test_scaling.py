"""Scaling (OpenSim's ScaleTool semantics) on small models built here, and on OpenSim's
gait2354 example against the scaled model it ships and against OpenSim 4.6 itself."""

from __future__ import annotations

import dataclasses
import shutil

import numpy as np
import pytest
from model_fixtures import X, Y, Z, free_axes, ground, translation

from musclemotion.core import kinematics
from musclemotion.core.capture import AxisConvention, Capture
from musclemotion.core.errors import DataMismatchError
from musclemotion.core.functions import Constant, LinearFunction, SimmSpline
from musclemotion.core.model import (
    Body,
    BodyModel,
    Coordinate,
    CoordinateCoupler,
    Joint,
    Marker,
    Muscle,
    MusclePath,
    PathPoint,
    TransformAxis,
    WrapObject,
)
from musclemotion.core.scaling import (
    ManualScale,
    MarkerDefinition,
    Measurement,
    ScaleSettings,
    apply_scale,
    scale_inertia,
    scale_subject,
)


def two_segment_model() -> BodyModel:
    """ground -> pelvis (free) -> thigh (pin about Z, with a knee-like translation
    function along Y of the parent) and a straight two-point muscle, a cylinder wrap."""
    bodies = (
        ground(),
        Body("pelvis", 10.0, np.array([0.0, 0.05, 0.0]), np.diag([0.1, 0.08, 0.09])),
        Body("thigh", 8.0, np.array([0.0, -0.2, 0.0]), np.diag([0.12, 0.02, 0.12])),
    )
    slide = SimmSpline([-2.0, 0.0, 2.0], [0.01, 0.0, 0.01])
    joints = (
        Joint("free", "CustomJoint", 0, 1, translation(), translation(), free_axes(0)),
        Joint("hip", "CustomJoint", 1, 2, translation((0.0, -0.1, 0.08)),
              translation((0.0, 0.02, 0.0)),
              (TransformAxis("rotation", Z, (6,)),
               TransformAxis("translation", Y, (6,), slide),
               TransformAxis("translation", X, (7,), LinearFunction(1.0, 0.0)))),
    )
    big = (-10.0, 10.0)
    coords = tuple(Coordinate(n, 0, k, 0.0, big, clamped=False) for n, k in (
        ("rx", "rotational"), ("ry", "rotational"), ("rz", "rotational"),
        ("tx", "translational"), ("ty", "translational"), ("tz", "translational"))) + (
        Coordinate("hip", 1, "rotational", 0.0, big, clamped=False),
        Coordinate("hip_slide", 1, "coupled", 0.0, big, clamped=False),
    )
    couplers = (CoordinateCoupler("slide", 7, (6,), LinearFunction(0.02, 0.0)),)
    markers = (
        Marker("P1", 1, np.array([0.1, 0.0, 0.1])),
        Marker("P2", 1, np.array([0.1, 0.0, -0.1])),
        Marker("P3", 1, np.array([-0.1, 0.05, 0.0])),
        Marker("T1", 2, np.array([0.05, -0.1, 0.05])),
        Marker("T2", 2, np.array([0.0, -0.4, 0.05])),
        Marker("T3", 2, np.array([-0.05, -0.25, 0.0]), fixed=True),
    )
    moving = PathPoint("m2", 2, np.array([0.03, -0.3, 0.02]), kind="moving", coordinate=6,
                       moving_functions=(Constant(0.03), None, Constant(0.02)),
                       moving_coordinates=(6, None, 6))
    muscle = Muscle("mus", "Thelen2003", 1000.0, 0.1, 0.2, 0.0, 10.0,
                    MusclePath((PathPoint("m1", 1, np.array([0.02, -0.05, 0.05])), moving)))
    wrap = WrapObject("cyl", 2, "cylinder", translation((0.0, -0.1, 0.0)),
                      {"radius": 0.04, "length": 0.2})
    return BodyModel("two", bodies, joints, coords, markers, (muscle,), (wrap,), couplers)


def test_apply_scale_geometry():
    model = two_segment_model()
    f_p, f_t = np.array([1.1, 1.2, 1.3]), np.array([1.5, 1.5, 1.5])
    s = apply_scale(model, {"pelvis": f_p, "thigh": f_t})
    hip = s.joints[1]
    np.testing.assert_allclose(hip.X_parent[:3, 3], [0.0, -0.1 * 1.2, 0.08 * 1.3])
    np.testing.assert_allclose(hip.X_child[:3, 3], [0.0, 0.02 * 1.5, 0.0])
    # SpatialTransform::scale: the spline translation along the parent's Y by f_p . |Y|;
    # the identity LinearFunction is a degree of freedom and is not scaled
    x = np.linspace(-1, 1, 5)
    np.testing.assert_allclose(hip.axes[1].function(x), 1.2 * model.joints[1].axes[1].function(x))
    assert hip.axes[2].function is model.joints[1].axes[2].function
    np.testing.assert_allclose(s.bodies[2].com, model.bodies[2].com * f_t)
    np.testing.assert_allclose(s.markers[4].offset, model.markers[4].offset * f_t)
    np.testing.assert_allclose(s.markers[0].offset, model.markers[0].offset * f_p)
    # a moving point: components with a coordinate scaled, the one without not
    moving = s.muscles[0].path.points[1]
    np.testing.assert_allclose(moving.location, [0.03 * 1.5, -0.3, 0.02 * 1.5])
    np.testing.assert_allclose(moving.moving_functions[0](0.0), 0.045)
    w = s.wrap_objects[0]
    np.testing.assert_allclose(w.X_body[:3, 3], [0.0, -0.15, 0.0])
    assert w.dimensions["radius"] == pytest.approx(0.06)
    assert w.dimensions["length"] == pytest.approx(0.3)
    assert s.couplers[0].function is model.couplers[0].function  # not translational


def test_translational_coupler_scaling():
    """A coupler driving a translational coordinate: scaled by the parent's uniform
    factor (CoordinateCouplerConstraint::extendScale); non-uniform is refused."""
    model = two_segment_model()
    model = dataclasses.replace(model, coordinates=tuple(
        dataclasses.replace(c, kind="translational") if c.name == "hip_slide" else c
        for c in model.coordinates))
    uniform = apply_scale(model, {"pelvis": np.full(3, 1.25)})
    np.testing.assert_allclose(uniform.couplers[0].function(1.0), 0.02 * 1.25)
    with pytest.raises(DataMismatchError, match="coupler"):
        apply_scale(model, {"pelvis": np.array([1.0, 1.1, 1.2])})


def test_muscle_lengths_follow_the_path():
    model = two_segment_model()
    model = dataclasses.replace(model, wrap_objects=())  # straight path: L scales exactly
    s = apply_scale(model, {"pelvis": np.full(3, 1.2), "thigh": np.full(3, 1.2)})
    # all lengths of a uniformly scaled straight path scale by 1.2, except the moving
    # point's component without a coordinate, so compare with the path length ratio
    from musclemotion.core.muscle_geometry import muscle_geometry

    q0 = np.zeros(model.n_coordinates)
    ratio = muscle_geometry(s, q0).length[0] / muscle_geometry(model, q0).length[0]
    assert 1.0 < ratio < 1.2
    assert s.muscles[0].optimal_fiber_length == pytest.approx(0.1 * ratio, rel=1e-12)
    assert s.muscles[0].tendon_slack_length == pytest.approx(0.2 * ratio, rel=1e-12)


def test_inertia_scaling_rules():
    body = Body("b", 2.0, np.zeros(3), np.diag([0.5, 0.1, 0.5]))
    # uniform: I * k^2 (mass preserved), I * k^5 with the mass scaled by volume
    np.testing.assert_allclose(scale_inertia(body, np.full(3, 1.1), False).inertia,
                               body.inertia * 1.1**2)
    b2 = scale_inertia(body, np.full(3, 1.1), True)
    assert b2.mass == pytest.approx(2.0 * 1.1**3)
    np.testing.assert_allclose(b2.inertia, body.inertia * 1.1**5)
    # non-uniform: a cylinder about its smallest axis (Y): I_yy = m r^2 / 2 and
    # I_xx = m (l^2 / 12 + r^2 / 4) with r scaled by sqrt(fx fz) and l by fy
    f = np.array([1.2, 2.0, 1.2])
    b3 = scale_inertia(body, f, False)
    r2 = 2 * 0.1 / 2.0
    l2 = 12 * (0.5 - 0.25 * 2.0 * r2) / 2.0
    assert b3.inertia[1, 1] == pytest.approx(0.5 * 2.0 * r2 * 1.44)
    assert b3.inertia[0, 0] == pytest.approx(2.0 * (l2 * 4.0 / 12 + 0.25 * r2 * 1.44))


def _static_capture(model, q, names=None, scale=1.0, frames=20):
    x = kinematics.marker_positions(model, q) * scale
    x = np.repeat(x[None], frames, axis=0)
    names = model.marker_names if names is None else names
    return Capture(source=None, format="test", rate_hz=60.0, marker_labels=tuple(names),
                   markers=x, axes=AxisConvention(up="Y", forward="X"))


def _measured_settings(**kw):
    measurements = (
        Measurement("pelvis", (("P1", "P2"),), (("pelvis", "XYZ"),)),
        Measurement("thigh", (("T1", "T2"),), (("thigh", "Y"),)),
    )
    return ScaleSettings(measurements=measurements, scaling_order=("measurements",),
                         preserve_mass_distribution=True, **kw)


def test_measurement_factors_and_marker_placement():
    generic = two_segment_model()
    truth = apply_scale(generic, {"pelvis": np.full(3, 1.1), "thigh": np.array([1, 1.2, 1])})
    # the subject's markers sit 1 cm from the generic ones (scaled) on the thigh
    shifted = dataclasses.replace(truth, markers=tuple(
        dataclasses.replace(m, offset=m.offset + (np.array([0.01, 0.0, 0.0]) if m.body == 2
                                                  else 0.0)) for m in truth.markers))
    q = np.zeros(generic.n_coordinates)
    q[[0, 2, 3, 4, 6]] = [0.05, -0.1, 0.4, 0.95, 0.3]
    static = _static_capture(shifted, q)
    res = scale_subject(generic, static, settings=_measured_settings(subject_mass=70.0))
    pelvis = next(r for r in res.measurements if r.name == "pelvis")
    assert pelvis.factor == pytest.approx(1.1, rel=1e-12)  # P1-P2 is 0.2 m, then 0.22 m
    np.testing.assert_allclose(res.scale_factors["pelvis"], 1.1, rtol=1e-12)
    np.testing.assert_allclose(res.scale_factors["thigh"][[0, 2]], 1.0)
    assert res.model.mass == pytest.approx(70.0)
    np.testing.assert_allclose([b.mass / 70.0 for b in res.model.bodies],
                               [b.mass / 18.0 for b in generic.bodies], rtol=1e-12)
    # marker placement: the non-fixed markers land on the observed ones in the fitted
    # pose; the fixed one keeps its scaled offset
    fit_q = res.static_pose.q[0]
    placed = kinematics.marker_positions(res.model, fit_q)
    x = static.markers[0]
    for i, m in enumerate(res.model.markers):
        if m.fixed:
            np.testing.assert_allclose(m.offset, generic.markers[i].offset
                                       * res.scale_factors["thigh"])
        else:
            np.testing.assert_allclose(placed[i], x[i], atol=1e-9)
    assert "T3" not in res.moved_markers and "T1" in res.moved_markers


def test_manual_scales_after_measurements_and_marker_set():
    generic = dataclasses.replace(two_segment_model(), markers=())
    marker_set = tuple(MarkerDefinition(m.name, ("ground", "pelvis", "thigh")[m.body],
                                        m.offset, m.fixed)
                       for m in two_segment_model().markers)
    q = np.zeros(generic.n_coordinates)
    q[4] = 0.9
    static = _static_capture(dataclasses.replace(generic, markers=two_segment_model().markers),
                             q, scale=1.0)
    settings = dataclasses.replace(
        _measured_settings(marker_set=marker_set),
        scaling_order=("measurements", "manualScale"),
        manual_scales=(ManualScale("thigh", np.array([0.9, 0.8, 0.7])),))
    res = scale_subject(generic, static, settings=settings)
    np.testing.assert_allclose(res.scale_factors["thigh"], [0.9, 0.8, 0.7])
    np.testing.assert_allclose(res.scale_factors["pelvis"], 1.0, rtol=1e-9)
    assert len(res.model.markers) == 6


def test_static_trial_of_someone_else_is_refused():
    generic = two_segment_model()
    q = np.zeros(generic.n_coordinates)
    static = _static_capture(generic, q, scale=3.0)  # e.g. a trial in the wrong units
    with pytest.raises(DataMismatchError, match="pelvis 3.00") as info:
        scale_subject(generic, static, settings=_measured_settings())
    assert "static trial" in str(info.value)


def test_missing_measurement_markers_are_reported_and_skipped():
    generic = two_segment_model()
    q = np.zeros(generic.n_coordinates)
    q[4] = 0.9
    keep = [i for i, n in enumerate(generic.marker_names) if n != "T2"]
    full = _static_capture(generic, q)
    static = dataclasses.replace(full, markers=full.markers[:, keep],
                                 marker_labels=tuple(generic.marker_names[i] for i in keep))
    res = scale_subject(generic, static, settings=_measured_settings())
    assert any("thigh" in w and "T2" in w for w in res.warnings)
    np.testing.assert_allclose(res.scale_factors["thigh"], 1.0)
    assert res.deleted_markers == ("T2",) and "T2" not in res.model.marker_names


# --------------------------------------------------------------------------- reference


@pytest.fixture(scope="module")
def gait2354_scaled(reference):
    from musclemotion.io.opensim_setup import read_scale_setup
    from musclemotion.io.osim_model import read_osim
    from musclemotion.io.trc import read_trc

    folder = reference / "gait2354_walk"
    setup = read_scale_setup(folder / "subject01_Setup_Scale.xml")
    generic = read_osim(setup.model_file)
    static = read_trc(setup.scaler.marker_file)
    return setup, scale_subject(generic, static, setup=setup), read_osim(
        folder / "subject01_simbody.osim")


def test_gait2354_against_the_shipped_subject_model(gait2354_scaled):
    _, res, ref = gait2354_scaled
    model = res.model
    # scale factors: OpenSim's log of this setup (OpenSim 4.6) prints these
    factors = {r.name: r.factor for r in res.measurements}
    assert factors["shank"] == pytest.approx(1.1139780740531091, rel=1e-12)
    assert factors["foot"] == pytest.approx(1.027084768282156, rel=1e-12)
    assert model.mass == pytest.approx(72.6, rel=1e-12)
    for ours, theirs in zip(model.joints, ref.joints, strict=True):
        # the scaled joint frames of the shipped model (written to 1e-8 m or so)
        np.testing.assert_allclose(ours.X_parent, theirs.X_parent, atol=1e-6)
        np.testing.assert_allclose(ours.X_child, theirs.X_child, atol=1e-6)
    for ours, theirs in zip(model.bodies, ref.bodies, strict=True):
        assert ours.mass == pytest.approx(theirs.mass, rel=1e-9, abs=1e-12)
        np.testing.assert_allclose(ours.com, theirs.com, atol=1e-6)
    for ours, theirs in zip(model.muscles, ref.muscles, strict=True):
        assert ours.optimal_fiber_length == pytest.approx(theirs.optimal_fiber_length, rel=1e-9)
        assert ours.tendon_slack_length == pytest.approx(theirs.tendon_slack_length, rel=1e-9)
    # markers: the shipped model's static fit came from an older OpenSim whose IK stops
    # at accuracy 1e-4; OpenSim 4.6's own result differs from it by up to 3.2 cm
    # (median 6 mm), ours likewise
    diffs = np.array([np.linalg.norm(m.offset - ref.markers[ref.marker_names.index(m.name)]
                                     .offset) for m in model.markers])
    assert len(diffs) == 39 and np.median(diffs) < 0.01 and diffs.max() < 0.04


def test_gait2354_against_opensim_46(gait2354_scaled, reference, tmp_path):
    osim = pytest.importorskip("opensim")
    from musclemotion.io.osim_model import read_osim

    setup, res, _ = gait2354_scaled
    folder = reference / "gait2354_walk"
    for name in ("subject01_Setup_Scale.xml", "gait2354_simbody.osim",
                 "gait2354_Scale_MarkerSet.xml", "subject01_static.trc"):
        shutil.copy(folder / name, tmp_path / name)
    text = (tmp_path / "subject01_Setup_Scale.xml").read_text()
    text = text.replace("<output_model_file> subject01_simbody.osim </output_model_file>",
                        "<output_model_file> os46.osim </output_model_file>")
    (tmp_path / "subject01_Setup_Scale.xml").write_text(text)
    assert osim.ScaleTool(str(tmp_path / "subject01_Setup_Scale.xml")).run()
    theirs = read_osim(tmp_path / "os46.osim")
    for a, b in zip(res.model.bodies, theirs.bodies, strict=True):
        np.testing.assert_allclose(a.inertia, b.inertia, rtol=1e-9, atol=1e-12)
    diffs = np.array([np.linalg.norm(m.offset - theirs.markers[theirs.marker_names.index(
        m.name)].offset) for m in res.model.markers])
    # OpenSim's static IK stops early (gradient 7e-6 where ours is 2e-10; its weighted
    # goal 2.01657e-4 against our 2.01592e-4): the torso markers, tracked with low
    # weights, differ by up to 1 cm, the others by under 1 mm
    assert np.median(diffs) < 1e-3 and diffs.max() < 0.015
