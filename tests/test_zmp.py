"""ZMP, centre of pressure, support polygon and the paper's stability value (eq. 31-32).

Values checked against hand-computed geometry, finite differences, and identities that
hold exactly in rigid-body mechanics (tolerances given per test).
"""

from __future__ import annotations

import numpy as np
import pytest
from model_fixtures import walking_coordinates, walking_trial

from musclemotion.core import functions as fn
from musclemotion.core.dynamics import newton_euler
from musclemotion.core.errors import ModelError
from musclemotion.core.kinematics import center_of_mass, transform
from musclemotion.core.model import Body, BodyModel, Coordinate, Joint, TransformAxis
from musclemotion.core.zmp import (
    center_of_pressure,
    default_feet,
    foot_contact,
    net_center_of_pressure,
    stability,
    stability_integral,
    support_polygon,
    up_vector,
    zero_moment_point,
)

X, Y, Z = np.eye(3)
UP = Y


def _body(name, mass, com, diag):
    return Body(name, mass, np.asarray(com, float), np.diag(diag))


def small_model(gravity=(0.0, -9.81, 0.0)) -> BodyModel:
    """Free-floating trunk with two 2-link legs (10 coordinates)."""
    bodies = (
        Body("ground", 0.0, np.zeros(3), np.zeros((3, 3))),
        _body("trunk", 40.0, [0.0, 0.3, 0.0], [1.2, 0.4, 1.1]),
        _body("thigh_r", 8.0, [0.0, -0.2, 0.0], [0.1, 0.02, 0.1]),
        _body("shank_r", 4.0, [0.0, -0.2, 0.0], [0.05, 0.01, 0.05]),
        _body("thigh_l", 8.0, [0.0, -0.2, 0.0], [0.1, 0.02, 0.1]),
        _body("shank_l", 4.0, [0.0, -0.2, 0.0], [0.05, 0.01, 0.05]),
    )
    free = (TransformAxis("rotation", Z, (0,)), TransformAxis("rotation", X, (1,)),
            TransformAxis("rotation", Y, (2,)), TransformAxis("translation", X, (3,)),
            TransformAxis("translation", Y, (4,)), TransformAxis("translation", Z, (5,)))
    knee_x = fn.PolynomialFunction([0.004, -0.01, 0.0])
    joints = (
        Joint("free", "CustomJoint", 0, 1, np.eye(4), np.eye(4), free),
        Joint("hip_r", "CustomJoint", 1, 2, transform(None, [0, 0, 0.1]), np.eye(4),
              (TransformAxis("rotation", Z, (6,)),)),
        Joint("knee_r", "CustomJoint", 2, 3, transform(None, [0, -0.4, 0]), np.eye(4),
              (TransformAxis("rotation", Z, (7,)),
               TransformAxis("translation", X, (7,), knee_x))),
        Joint("hip_l", "CustomJoint", 1, 4, transform(None, [0, 0, -0.1]), np.eye(4),
              (TransformAxis("rotation", Z, (8,)),)),
        Joint("knee_l", "CustomJoint", 4, 5, transform(None, [0, -0.4, 0]), np.eye(4),
              (TransformAxis("rotation", Z, (9,)),)),
    )
    names = ["rz", "rx", "ry", "tx", "ty", "tz", "hip_r", "knee_r", "hip_l", "knee_l"]
    joint_of = [0] * 6 + [1, 2, 3, 4]
    coords = tuple(Coordinate(n, j, "translational" if n.startswith("t") else "rotational")
                   for n, j in zip(names, joint_of, strict=True))
    return BodyModel("small", bodies, joints, coords, gravity=np.asarray(gravity))


def _motion(model, F=7, seed=0):
    rng = np.random.default_rng(seed)
    n = model.n_coordinates
    q = rng.normal(size=(F, n)) * 0.3
    q[:, 4] += 0.9
    return q, rng.normal(size=(F, n)), rng.normal(size=(F, n)) * 5


# --------------------------------------------------------------------------- COP, ZMP
def test_center_of_pressure_of_a_force_at_a_point():
    """A force at a point of the plane plus a vertical free torque: the COP is that point
    and the free moment that torque (1e-12)."""
    p = np.array([0.3, -0.01, 0.1])
    f = np.array([10.0, 500.0, -20.0])
    tau = np.array([0.0, 5.0, 0.0])
    wrench = np.concatenate((np.cross(p, f) + tau, f))
    point, free = center_of_pressure(wrench, UP, height=-0.01)
    assert np.allclose(point, p, atol=1e-12)
    assert np.isclose(free, 5.0, atol=1e-12)


def test_center_of_pressure_with_z_up_and_no_vertical_force():
    """Any up direction works (Z here); no upward force gives NaN."""
    p = np.array([0.2, -0.4, 0.0])
    f = np.array([3.0, -4.0, 700.0])
    w = np.stack([np.concatenate((np.cross(p, f), f)), np.array([0, 0, 0, 1.0, 0, -5.0])])
    point, _ = center_of_pressure(w, Z)
    assert np.allclose(point[0], p, atol=1e-12)
    assert np.all(np.isnan(point[1]))


def test_net_cop_of_two_plates_is_force_weighted():
    """Two vertical forces: the net COP is their force-weighted mean (1e-12)."""
    p1, p2 = np.array([0.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.5])
    f1, f2 = np.array([0.0, 300.0, 0.0]), np.array([0.0, 100.0, 0.0])
    w = np.array([[np.r_[np.cross(p1, f1), f1], np.r_[np.cross(p2, f2), f2]]])
    assert np.allclose(net_center_of_pressure(w, UP), [[0.25, 0.0, 0.125]], atol=1e-12)


def test_static_posture_zmp_is_com_projection():
    """At rest the needed wrench is the weight at the centre of mass, so the ZMP is the
    COM projected on the ground (1e-12 m), for any up direction."""
    for gravity in ((0.0, -9.81, 0.0), (0.0, 0.0, -9.81), (-3.0, -9.0, 1.0)):
        model = small_model(gravity)
        q, _, _ = _motion(model)
        zero = np.zeros_like(q)
        up = up_vector(model)
        zmp = zero_moment_point(model, q, zero, zero, height=0.05)
        com = center_of_mass(model, q)
        expected = com - ((com @ up) - 0.05)[:, None] * up
        assert np.allclose(zmp.point, expected, atol=1e-12)
        assert np.allclose(zmp.free_moment, 0.0, atol=1e-9)


def test_zmp_equals_cop_of_external_loads_plus_residual():
    """For any external loads, the ZMP of the motion is the COP of the loads plus the
    root residual (1e-9 m): the identity the issue asks to hold to 1 mm."""
    model = small_model()
    q, qd, qdd = _motion(model, seed=3)
    rng = np.random.default_rng(4)
    ext = np.zeros((q.shape[0], len(model.bodies), 6))
    ext[:, 3] = rng.normal(size=(q.shape[0], 6)) * [20, 20, 20, 50, 400, 50]
    ext[:, 5] = rng.normal(size=(q.shape[0], 6)) * [20, 20, 20, 50, 400, 50]
    residual = newton_euler(model, q, qd, qdd, ext).root_wrench
    zmp = zero_moment_point(model, q, qd, qdd)
    cop, _ = center_of_pressure(ext.sum(axis=1) + residual, up_vector(model))
    ok = np.isfinite(zmp.point[:, 0])
    assert ok.sum() >= 3
    assert np.allclose(cop[ok], zmp.point[ok], atol=1e-9)


# --------------------------------------------------------------------------- polygon and s
SQUARE = np.array([[0.1, 0.0, 0.05], [-0.1, 0.0, 0.05], [-0.1, 0.0, -0.05],
                   [0.1, 0.0, -0.05], [0.0, 0.0, 0.0]])  # 4 corners and a middle point


def _frames(zmps):
    F = len(zmps)
    pts = np.broadcast_to(SQUARE, (F, 5, 3))
    return np.asarray(zmps, float), pts, np.ones((F, 5), bool), np.full(F, 600.0)


def test_stability_inside_outside_and_corner():
    """Inside: s = 0. Beside an edge: s = F_v d with d to the edge. Beyond a corner: d to
    the corner. (Hand-computed, 1e-12.)"""
    zmp, pts, contact, fv = _frames([[0.0, 0.0, 0.01], [0.2, 0.0, 0.0],
                                     [0.2, 0.0, 0.15], [0.1, 0.0, 0.05]])
    r = stability(zmp, pts, contact, fv, UP)
    assert r.inside.tolist() == [True, False, False, True]
    assert np.allclose(r.distance, [0.0, 0.1, np.hypot(0.1, 0.1), 0.0], atol=1e-12)
    assert np.allclose(r.s, 600.0 * r.distance, atol=1e-9)
    assert np.allclose(r.nearest[1], [0.1, 0.0, 0.0], atol=1e-12)
    assert np.allclose(r.nearest[2], [0.1, 0.0, 0.05], atol=1e-12)


@pytest.mark.parametrize("smoothing", [0.0, 0.01])
def test_stability_gradient_matches_finite_differences(smoothing):
    """ds/dZMP against central differences (h = 1e-7 m), 1e-5 relative, outside."""
    zmp, pts, contact, fv = _frames([[0.23, 0.0, 0.02], [-0.16, 0.0, 0.11],
                                     [0.02, 0.0, -0.09]])
    r = stability(zmp, pts, contact, fv, UP, smoothing=smoothing)
    h = 1e-7
    for axis in (0, 2):
        e = np.zeros(3)
        e[axis] = h
        sp = stability(zmp + e, pts, contact, fv, UP, smoothing=smoothing).s
        sm = stability(zmp - e, pts, contact, fv, UP, smoothing=smoothing).s
        assert np.allclose(r.gradient[:, axis], (sp - sm) / (2 * h), rtol=1e-5, atol=1e-6)
    assert np.allclose(r.gradient[:, 1], 0.0)


def test_smoothed_stability_is_continuously_differentiable_at_the_edge():
    """With smoothing the value and gradient go to 0 at the polygon's edge from outside
    (1 micrometre out: s < 1e-6 N m, |grad| < 0.1 N); without, the gradient jumps to F_v."""
    zmp, pts, contact, fv = _frames([[0.100001, 0.0, 0.0]])
    smooth = stability(zmp, pts, contact, fv, UP, smoothing=0.01)
    sharp = stability(zmp, pts, contact, fv, UP)
    assert smooth.s[0] < 1e-6 and np.linalg.norm(smooth.gradient[0]) < 0.1
    assert np.isclose(np.linalg.norm(sharp.gradient[0]), 600.0)


def test_support_polygon_vertices_and_degenerate_frames():
    """The middle point is not a vertex; the 4 corners come counter-clockwise about up;
    a frame without contact is all NaN; two points in contact give a segment."""
    pts = np.broadcast_to(SQUARE, (3, 5, 3)).copy()
    contact = np.array([[True] * 5, [False] * 5, [True, True, False, False, False]])
    poly = support_polygon(pts, contact, UP)
    first = poly[0][np.isfinite(poly[0, :, 0])]
    assert len(first) == 4
    assert {tuple(p) for p in first.round(9)} == {tuple(p) for p in SQUARE[:4]}
    rel = first - first.mean(axis=0)
    turn = np.cross(rel, np.roll(rel, -1, axis=0)) @ UP
    assert np.all(turn > 0)  # counter-clockwise seen from above
    assert np.all(np.isnan(poly[1]))
    assert np.isfinite(poly[2, :, 0]).sum() == 2


def test_no_contact_means_no_support():
    """No point in contact: s = 0, not inside, flagged."""
    zmp, pts, _, fv = _frames([[0.3, 0.0, 0.0]])
    r = stability(zmp, pts, np.zeros((1, 5), bool), fv, UP)
    assert r.s[0] == 0.0 and not r.inside[0] and not r.in_contact[0]


def test_stability_integral():
    """S = integral of s dt: 2 N m for 1 s plus a ramp 0 to 4 over 1 s = 4 N m s."""
    t = np.linspace(0.0, 2.0, 201)
    s = np.where(t <= 1.0, 2.0, 2.0 + 2.0 * (t - 1.0))
    assert np.isclose(stability_integral(s, t), 2.0 + 3.0, rtol=1e-12)


def test_foot_contact_floor_and_speed():
    heights = np.array([[0.00, 0.05], [0.01, 0.019], [0.03, 0.00]])
    c = foot_contact(heights, tolerance=0.02)
    assert c.tolist() == [[True, False], [True, True], [False, True]]
    assert foot_contact(heights).tolist() == [[True, False], [True, True], [False, True]]
    c = foot_contact(heights, floor=-0.01, tolerance=0.02)
    assert c.tolist() == [[True, False], [False, False], [False, True]]
    speeds = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 0.0]])
    c = foot_contact(heights, speeds=speeds, max_speed=0.5)
    assert c.tolist() == [[True, False], [False, True], [False, True]]


# --------------------------------------------------------------------------- feet
def test_default_feet_need_calcn_and_toes():
    with pytest.raises(ModelError, match="calcn_r"):
        default_feet(small_model())


@pytest.mark.reference
def test_default_feet_on_gait_model(reference):
    """Six sole points per foot on calcn/toes, mirrored in z, scaled by the foot length
    (mtp at 0.1836 m in the scaled model vs 0.1788 m generic)."""
    read_osim = pytest.importorskip("musclemotion.io.osim_model").read_osim
    model = read_osim(reference / "gait2392_walk" / "subject01_simbody.osim")
    right, left = default_feet(model)
    assert model.body_names[right.load_body] == "calcn_r"
    assert model.body_names[left.load_body] == "calcn_l"
    assert {model.body_names[b] for b in right.bodies} == {"calcn_r", "toes_r"}
    heel_r, heel_l = right.points[0].offset, left.points[0].offset
    assert np.allclose(heel_r * [1, 1, -1], heel_l)
    assert np.isclose(heel_r[1], -0.042 * 0.183643 / 0.1788)


@pytest.mark.reference
def test_static_zmp_on_gait_model_is_com_projection(reference):
    """Same identity on the real model at OpenSim's IK poses (1e-12 m)."""
    model, ik = walking_coordinates(reference / "gait2392_walk")
    q = ik.q[::10]
    zero = np.zeros_like(q)
    zmp = zero_moment_point(model, q, zero, zero)
    com = center_of_mass(model, q)
    assert np.allclose(zmp.point, com * [1, 0, 1], atol=1e-12)


@pytest.mark.reference
def test_support_polygon_holds_the_measured_cop_on_the_walking_trial(reference):
    """OpenSim's walking example (gait2392, OpenSim's IK filtered at 6 Hz), on the floor
    the analysis takes, the plates' surface (y = -0.0075 m, every centre of pressure in
    the GRF file): the sole points' lowest heights are within 1.5 cm of it; with the
    default sole points and contact tolerance (2.5 cm) the measured net COP lies inside
    the support polygon in every frame, and not with 2.4 cm (2 frames out: the default is
    the smallest in 1 mm steps); each foot is down where its loads exceed 20 N in at least
    92 % of the foot-frames (measured 93.3 %; 84.4 % with 3 cm); the ZMP of the motion is
    inside in at least half of the frames (measured 60 %)."""
    from musclemotion.core.external_loads import body_wrenches
    from musclemotion.core.zmp import CONTACT_TOLERANCE, contact_point_positions

    plates = -0.0075
    model, kin, loads = walking_trial(reference / "gait2392_walk")
    up = up_vector(model)
    feet = default_feet(model)
    pos, owner = contact_point_positions(model, kin.q, feet)
    heights = pos @ up
    assert np.all(np.abs(heights.min(axis=0) - plates) < 0.015)
    contact = foot_contact(heights, floor=plates)
    applied = body_wrenches(model, kin.q, kin.times, loads)
    cop = net_center_of_pressure(applied.per_load, up, plates)
    measured = stability(cop, pos, contact, np.full(len(cop), 700.0), up)
    assert measured.inside.all()
    tighter = foot_contact(heights, floor=plates, tolerance=CONTACT_TOLERANCE - 0.001)
    assert not stability(cop, pos, tighter, np.full(len(cop), 700.0), up).inside.all()
    vertical = applied.wrench[..., 3:] @ up
    loaded = np.stack([vertical[:, list(f.bodies)].sum(axis=1) > 20.0 for f in feet], axis=1)
    down = np.stack([contact[:, owner == k].any(axis=1) for k in range(len(feet))], axis=1)
    assert np.mean(down == loaded) >= 0.92
    zmp = zero_moment_point(model, kin.q, kin.qd, kin.qdd, height=plates)
    ours = stability(zmp.point, pos, contact, zmp.force @ up, up)
    assert ours.inside.mean() >= 0.5
    assert stability_integral(ours.s, kin.times) > 0.0
