"""Applying external loads: OpenSim's resampling, frames, coverage, plate-to-foot
assignment and the paper's double-support sharing (section 3.5)."""

from __future__ import annotations

import numpy as np
import pytest
from model_fixtures import walking_trial

from musclemotion.core.capture import ExternalLoad, ForcePlate
from musclemotion.core.dynamics import newton_euler
from musclemotion.core.errors import DataMismatchError
from musclemotion.core.external_loads import (
    assign_plates_to_feet,
    body_wrenches,
    load_wrenches,
    plate_wrenches,
    resample,
    share_ground_reaction,
)
from musclemotion.core.kinematics import body_transforms, center_of_mass, transform
from musclemotion.core.model import Body, BodyModel, Coordinate, Joint, TransformAxis
from musclemotion.core.zmp import (
    center_of_pressure,
    contact_point_positions,
    default_feet,
    up_vector,
)

X, Y, Z = np.eye(3)


def box_model() -> BodyModel:
    """One free body (6 coordinates) and one pinned to it."""
    free = (TransformAxis("rotation", Z, (0,)), TransformAxis("rotation", X, (1,)),
            TransformAxis("rotation", Y, (2,)), TransformAxis("translation", X, (3,)),
            TransformAxis("translation", Y, (4,)), TransformAxis("translation", Z, (5,)))
    bodies = (Body("ground", 0.0, np.zeros(3), np.zeros((3, 3))),
              Body("box", 5.0, np.array([0.0, 0.1, 0.0]), np.eye(3) * 0.1),
              Body("lid", 1.0, np.array([0.1, 0.0, 0.0]), np.eye(3) * 0.01))
    joints = (Joint("free", "CustomJoint", 0, 1, np.eye(4), np.eye(4), free),
              Joint("hinge", "PinJoint", 1, 2, transform(None, [0, 0.2, 0]), np.eye(4),
                    (TransformAxis("rotation", Z, (6,)),)))
    coords = tuple(Coordinate(n, 0 if i < 6 else 1,
                              "translational" if n.startswith("t") else "rotational")
                   for i, n in enumerate(["rz", "rx", "ry", "tx", "ty", "tz", "hinge"]))
    return BodyModel("box", bodies, joints, coords)


def _q(F=5, seed=0):
    return np.random.default_rng(seed).normal(size=(F, 7)) * 0.4


def test_resample_reproduces_linear_data_and_interpolates():
    """The natural cubic spline reproduces straight lines exactly (1e-12) and passes
    through the samples."""
    t = np.linspace(0.0, 1.0, 11)
    v = np.column_stack([2.0 * t + 1.0, np.sin(3 * t)])
    out = resample(t, v, np.array([0.05, 0.5, 0.95]))
    assert np.allclose(out[:, 0], 2.0 * np.array([0.05, 0.5, 0.95]) + 1.0, atol=1e-12)
    assert np.allclose(resample(t, v, t), v, atol=1e-12)


def test_resample_matches_opensim_gcvspline():
    """OpenSim's ExternalForce uses GCVSpline(3, ...) with zero error variance; ours
    agrees with the opensim package's own at off-sample times to 1e-6 of the signal."""
    osim = pytest.importorskip("opensim")
    rng = np.random.default_rng(1)
    t = np.arange(40) / 600.0
    y = np.cumsum(rng.normal(size=40)) * 50.0
    table = osim.TimeSeriesTable()
    table.setColumnLabels(("y",))  # a tuple: immune to other SWIG modules' vector types
    for ti, yi in zip(t, y, strict=True):
        table.appendRow(float(ti), osim.RowVector(1, float(yi)))
    splines = osim.GCVSplineSet(table, [], 3, 0.0)  # keep it alive
    spline = splines.get(0)
    at = np.sort(rng.uniform(t[0], t[-1], size=25))
    theirs = np.array([spline.calcValue(osim.Vector(1, float(x))) for x in at])
    ours = resample(t, y[:, None], at)[:, 0]
    assert np.allclose(ours, theirs, atol=1e-6 * np.abs(y).max(), rtol=0)


def test_force_and_point_expressed_in_a_body():
    """A force expressed in a body is rotated by that body's orientation; a point
    expressed in a body is placed by its pose (ExternalForce::implProduceForces);
    moment about the ground origin = p x f + torque (1e-12)."""
    model = box_model()
    q = _q()
    F = q.shape[0]
    times = np.arange(F) * 0.01
    f_body = np.array([1.0, 2.0, 3.0])
    p_body = np.array([0.1, -0.2, 0.3])
    torque = np.array([0.5, 0.0, -0.5])
    load = ExternalLoad("push", "lid", times, np.tile(f_body, (F, 1)), np.tile(p_body, (F, 1)),
                        np.tile(torque, (F, 1)), force_expressed_in="box",
                        point_expressed_in="lid")
    w, bodies, uncovered = load_wrenches(model, q, times, (load,))
    Xb = body_transforms(model, q)
    f = Xb[:, 1, :3, :3] @ f_body
    p = Xb[:, 2, :3, :3] @ p_body + Xb[:, 2, :3, 3]
    n = np.cross(p, f) + Xb[:, 1, :3, :3] @ torque
    assert bodies.tolist() == [2] and uncovered == {}
    assert np.allclose(w[:, 0, 3:], f, atol=1e-12)
    assert np.allclose(w[:, 0, :3], n, atol=1e-12)


def test_no_point_means_the_body_origin():
    model = box_model()
    q = _q(3)
    times = np.arange(3) * 0.01
    load = ExternalLoad("pull", "lid", times, np.tile([0.0, 10.0, 0.0], (3, 1)), None, None)
    w, _, _ = load_wrenches(model, q, times, (load,))
    origin = body_transforms(model, q)[:, 2, :3, 3]
    assert np.allclose(w[:, 0, :3], np.cross(origin, [0.0, 10.0, 0.0]), atol=1e-12)


def test_uncovered_frames_are_reported_and_get_no_load():
    """Frames more than half a frame interval outside the load's samples are listed by
    the load's name and carry no load; NaN samples (no COP under threshold) do not leak."""
    model = box_model()
    times = np.arange(10) * 0.1
    q = _q(10)
    lt = np.linspace(0.2, 0.6, 41)
    force = np.tile([0.0, 100.0, 0.0], (41, 1))
    point = np.tile([0.1, 0.0, 0.2], (41, 1))
    point[:5] = np.nan
    load = ExternalLoad("plate", "box", lt, force, point, None)
    applied = body_wrenches(model, q, times, (load,))
    assert applied.uncovered["plate"].tolist() == [0, 1, 7, 8, 9]
    assert np.all(applied.wrench[[0, 1, 7, 8, 9]] == 0.0)
    assert np.all(np.isfinite(applied.wrench))
    assert np.allclose(applied.wrench[3, 1, 3:], [0.0, 100.0, 0.0])


def test_unknown_body_is_a_clear_error():
    model = box_model()
    load = ExternalLoad("ExternalForce_1", "calcn_r", np.array([0.0, 1.0]),
                        np.zeros((2, 3)), None, None)
    with pytest.raises(DataMismatchError) as err:
        load_wrenches(model, _q(2), np.array([0.0, 1.0]), (load,))
    assert err.value.item == "ExternalForce_1" and "calcn_r" in str(err.value)


def test_loads_on_one_body_add_up():
    model = box_model()
    times = np.arange(4) * 0.01
    q = _q(4)
    a = ExternalLoad("a", "box", times, np.tile([1.0, 0, 0], (4, 1)), np.zeros((4, 3)), None)
    b = ExternalLoad("b", "box", times, np.tile([0, 2.0, 0], (4, 1)), np.zeros((4, 3)), None)
    applied = body_wrenches(model, q, times, (a, b))
    assert np.allclose(applied.wrench[:, 1, 3:], [1.0, 2.0, 0.0])
    assert np.allclose(applied.per_load.sum(axis=1), applied.wrench[:, 1])


# --------------------------------------------------------------------------- reference trial
@pytest.fixture(scope="module")
def walk(reference):
    return walking_trial(reference / "gait2392_walk")


def _plates_from_loads(loads, shift=None):
    plates = []
    for k, ld in enumerate(loads):
        cop = ld.point + (0.0 if shift is None or k != 0 else shift)
        plates.append(ForcePlate(
            name=f"plate{k + 1}", rate_hz=(len(ld.times) - 1) / (ld.times[-1] - ld.times[0]),
            force=ld.force,
            moment=np.cross(cop, ld.force) + ld.torque, cop=cop, free_torque=ld.torque,
            corners=np.full((4, 3), np.nan)))
    return tuple(plates)


@pytest.mark.reference
def test_plates_go_to_the_feet_the_external_loads_file_names(walk):
    """subject01_walk1_grf.xml gives the first plate to calcn_r and the second to calcn_l;
    the proximity rule finds the same for every contact (the centre of pressure within
    10 cm of that foot's sole points on average; measured 4-5 cm on this trial)."""
    model, kin, loads = walk
    out, contacts = assign_plates_to_feet(model, kin.q, kin.times, _plates_from_loads(loads))
    assert contacts and all(c.foot is not None for c in contacts)
    for c in contacts:
        assert c.foot == {"plate1": "right", "plate2": "left"}[c.plate], c
        assert c.distance < 0.10
    assert {ld.name: ld.body for ld in out} == {"plate1_right": "calcn_r",
                                                "plate2_left": "calcn_l"}
    # where a foot is loaded, it gets the plate's own wrench (zeroing the unloaded samples
    # changes the cubic spline a little near the contact's ends: 1e-3 of the load)
    ours = body_wrenches(model, kin.q, kin.times, out).wrench
    theirs = body_wrenches(model, kin.q, kin.times, loads).wrench
    for body in ("calcn_r", "calcn_l"):
        b = model.body_index(body)
        loaded = theirs[:, b, 4] > 100.0
        assert loaded.sum() > 50
        scale = np.abs(theirs[loaded, b]).max()
        assert np.allclose(ours[loaded, b], theirs[loaded, b], atol=1e-3 * scale, rtol=0)


@pytest.mark.reference
def test_plate_wrenches_give_the_same_net_cop_as_the_loads(walk):
    """The plates' own wrenches, resampled, give the net COP of the ExternalLoads path
    within 0.5 mm, measured 0.13 mm (the plates' moment is interpolated as a whole, OpenSim's loads
    interpolate point, force and torque apart, and the file's times are rounded to
    0.1 ms), and nothing outside the plates' time span."""
    model, kin, loads = walk
    from musclemotion.core.zmp import net_center_of_pressure

    up = up_vector(model)
    from_plates = net_center_of_pressure(plate_wrenches(_plates_from_loads(loads), kin.times),
                                         up, -0.0075)
    from_loads = net_center_of_pressure(body_wrenches(model, kin.q, kin.times, loads).per_load,
                                        up, -0.0075)
    inside = kin.times >= 0.0
    assert np.max(np.linalg.norm(from_plates[inside] - from_loads[inside], axis=1)) < 5e-4
    assert np.all(np.isnan(from_plates[~inside]))


@pytest.mark.reference
def test_contact_far_from_any_foot_is_left_unassigned(walk):
    model, kin, loads = walk
    plates = _plates_from_loads(loads, shift=np.array([3.0, 0.0, 0.0]))
    out, contacts = assign_plates_to_feet(model, kin.q, kin.times, plates)
    assert all(c.foot is None for c in contacts if c.plate == "plate1")
    assert all(not ld.name.startswith("plate1") for ld in out)


@pytest.mark.reference
def test_double_support_sharing_follows_the_papers_rule(walk):
    """Section 3.5: the needed wrench is shared in inverse proportion to each foot's
    distance from the centre of gravity's projection: vertically (the default) or along
    the reaction (the ZMP, ``about="zmp"``). Checked: shares sum to the needed wrench
    (1e-9 relative), two-foot weights are d_l / (d_r + d_l), pelvis residual vanishes in
    contact (1e-6 of body weight), single support takes all."""
    model, kin, _ = walk
    q, qd, qdd = kin.q, kin.qd, kin.qdd
    both = np.ones((q.shape[0], 2), bool)
    shared = share_ground_reaction(model, q, qd, qdd, contact=both)
    need = newton_euler(model, q, qd, qdd).root_wrench
    scale = np.abs(need).max()
    assert np.allclose(shared.foot_wrench.sum(axis=1), need, atol=1e-9 * scale)
    feet = default_feet(model)
    pos, owner = contact_point_positions(model, q, feet)
    up = up_vector(model)
    com = center_of_mass(model, q)
    floor = (pos @ up).min()  # foot_contact's default: the lowest point of the capture
    zmp, _ = center_of_pressure(need, up, floor)
    about_zmp = share_ground_reaction(model, q, qd, qdd, contact=both, about="zmp")
    for centre, result in ((com, shared), (zmp, about_zmp)):
        d = []
        for k in range(2):  # distance from the projection to the centroid of low points
            pts = pos[:, owner == k]
            low = pts @ up < floor + 0.03
            use = np.where(low.any(axis=1, keepdims=True), low, True)
            c = (pts * use[..., None]).sum(1) / use.sum(1, keepdims=True)
            rel = c - centre
            d.append(np.linalg.norm(rel - (rel @ up)[:, None] * up, axis=1))
        assert np.allclose(result.weights[:, 0], d[1] / (d[0] + d[1]), atol=1e-12)
    assert not np.allclose(shared.weights, about_zmp.weights, atol=0.05)
    weight = model.mass * 9.80665
    pelvis = [model.coordinate_index(c) for c in ("pelvis_tx", "pelvis_ty", "pelvis_tz")]
    assert np.abs(shared.tau[:, pelvis]).max() < 1e-6 * weight
    single = share_ground_reaction(model, q, qd, qdd,
                                   contact=np.column_stack([both[:, 0], ~both[:, 1]]))
    assert np.allclose(single.weights, [1.0, 0.0])
    flight = share_ground_reaction(model, q, qd, qdd, contact=~both)
    assert np.allclose(flight.weights, 0.0)
    assert np.allclose(flight.tau, newton_euler(model, q, qd, qdd).tau)
