"""Wrap algorithms: analytic cases, tangency, and OpenSim 4.6 on small models built here.

Analytic values are derived in each test (plane geometry of tangents to a circle); the
OpenSim values come from the ``opensim`` package (4.6) evaluating the same segments on a
two-free-body model with one wrap object, and are compared to 1e-9 m (both compute the
same floating-point algorithm; observed differences are below 1e-11 m).
"""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from musclemotion.core import wrapping as w
from musclemotion.core.kinematics import rotation_from_body_fixed_xyz


def _wrapped_length(p1, p2, sol):
    """Path length p1 -> r1 -> (surface) -> r2 -> p2, or straight where no wrap."""
    straight = np.linalg.norm(p1 - p2, axis=1)
    via = (np.linalg.norm(p1 - sol.r1, axis=1) + sol.length
           + np.linalg.norm(sol.r2 - p2, axis=1))
    return np.where(sol.wraps, via, straight)


def _planar_wrap_length(d, e, radius):
    """Analytic path from (-d, -e) to (d, -e) around a circle of ``radius`` at the
    origin, below it (the segment y = -e crosses the circle when e < radius)."""
    rho = np.hypot(d, e)
    tangent = np.sqrt(rho**2 - radius**2)
    arc = np.pi - 2.0 * np.arctan2(e, d) - 2.0 * np.arccos(radius / rho)
    return 2.0 * tangent + radius * arc


# --------------------------------------------------------------------------- no wrap


@pytest.mark.parametrize("kind", ["cylinder", "sphere", "ellipsoid", "torus"])
def test_segment_clear_of_the_object_does_not_wrap(kind):
    p1 = np.array([[-0.3, 0.2, 0.01], [0.2, 0.25, -0.02]])
    p2 = np.array([[0.3, 0.2, 0.02], [0.25, 0.3, 0.03]])
    sol = {
        "cylinder": lambda: w.wrap_cylinder(p1, p2, 0.05, 0.4),
        "sphere": lambda: w.wrap_sphere(p1, p2, 0.05),
        "ellipsoid": lambda: w.wrap_ellipsoid(p1, p2, (0.05, 0.06, 0.07)),
        # inside the ring, near its axis: on the side the tube wraps from, clear of it
        "torus": lambda: w.wrap_torus(p1 * 0.05, p2 * 0.05, 0.02, 0.08),
    }[kind]()
    assert not sol.wraps.any()
    assert np.all(np.isnan(sol.r1)) and np.all(sol.length == 0.0)


def test_point_inside_is_reported():
    sol = w.wrap_cylinder([[0.01, 0.0, 0.0]], [[0.3, 0.0, 0.0]], 0.05, 0.4)
    assert sol.status[0] == w.INSIDE_RADIUS
    sol = w.wrap_sphere([[0.01, 0.0, 0.0]], [[0.3, 0.0, 0.0]], 0.05)
    assert sol.status[0] == w.INSIDE_RADIUS


# ---------------------------------------------------------------------- analytic arcs


def test_cylinder_planar_wrap_matches_tangent_geometry():
    """Points at equal z: the path is two tangents and an arc of the circle (exact)."""
    radius, d = 0.05, 0.2
    e = np.array([0.0, 0.01, 0.03, 0.049])
    p1 = np.stack([-np.full_like(e, d), -e, np.zeros_like(e)], axis=1)
    p2 = np.stack([np.full_like(e, d), -e, np.zeros_like(e)], axis=1)
    sol = w.wrap_cylinder(p1, p2, radius, 0.5)
    assert np.all(sol.status[1:] == w.MANDATORY_WRAP)
    np.testing.assert_allclose(_wrapped_length(p1, p2, sol)[1:],
                               _planar_wrap_length(d, e[1:], radius), rtol=0, atol=1e-12)


def test_cylinder_half_arc_with_quadrant():
    """Both points above (y > 0) a cylinder constrained to -y: the path goes round the
    bottom, tangent at (-R, 0) and (R, 0): half the circumference."""
    radius, h = 0.04, 0.1
    sol = w.wrap_cylinder([[-radius, h, 0.0]], [[radius, h, 0.0]], radius, 0.3, "-y")
    assert sol.status[0] == w.WRAPPED
    np.testing.assert_allclose(sol.length[0], np.pi * radius, atol=1e-12)
    np.testing.assert_allclose(sol.r1[0], [-radius, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(sol.r2[0], [radius, 0.0, 0.0], atol=1e-12)


def test_cylinder_helix_length():
    """With the ends at different heights the surface path is a helix:
    sqrt((R theta)^2 + dz^2) from the tangent points' angle and heights."""
    rng = np.random.default_rng(3)
    p1 = np.column_stack([-np.full(50, 0.2), rng.uniform(-0.04, 0.04, 50),
                          rng.uniform(-0.1, 0.1, 50)])
    p2 = np.column_stack([np.full(50, 0.2), rng.uniform(-0.04, 0.04, 50),
                          rng.uniform(-0.1, 0.1, 50)])
    sol = w.wrap_cylinder(p1, p2, 0.05, 1.0)
    ok = sol.wraps
    assert ok.sum() > 20
    x1, y1, x2, y2 = sol.r1[ok, 0], sol.r1[ok, 1], sol.r2[ok, 0], sol.r2[ok, 1]
    theta = np.abs(np.arctan2(x1 * y2 - y1 * x2, x1 * x2 + y1 * y2))
    expected = np.hypot(0.05 * theta, sol.r2[ok, 2] - sol.r1[ok, 2])
    np.testing.assert_allclose(sol.length[ok], expected, atol=1e-12)
    np.testing.assert_allclose(np.hypot(sol.r1[ok, 0], sol.r1[ok, 1]), 0.05, atol=1e-12)


def test_sphere_great_circle_any_orientation():
    """The planar case rotated arbitrarily: the great-circle path length is invariant."""
    radius, d = 0.05, 0.2
    e = np.array([0.005, 0.02, 0.045])
    p1 = np.stack([-np.full_like(e, d), -e, np.zeros_like(e)], axis=1)
    p2 = np.stack([np.full_like(e, d), -e, np.zeros_like(e)], axis=1)
    rot = rotation_from_body_fixed_xyz(np.array([0.4, -1.1, 2.0]))
    sol = w.wrap_sphere(p1 @ rot.T, p2 @ rot.T, radius)
    assert np.all(sol.wraps)
    np.testing.assert_allclose(_wrapped_length(p1 @ rot.T, p2 @ rot.T, sol),
                               _planar_wrap_length(d, e, radius), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(sol.r1, axis=1), radius, atol=1e-12)


def test_tangent_points_are_tangent():
    """Straight segments meet each surface at its tangent plane (within 1e-9 for the
    sphere, whose tangents are exact; the ellipsoid's iteration stops at a residual of
    about 1e-4 in normalised units, so a looser 1e-3 on the cosine)."""
    rng = np.random.default_rng(7)
    p1 = rng.uniform(-0.15, 0.15, (400, 3))
    p2 = rng.uniform(-0.15, 0.15, (400, 3))
    sol = w.wrap_sphere(p1, p2, 0.05)
    ok = sol.wraps
    assert ok.sum() > 30
    for p, r in ((p1, sol.r1), (p2, sol.r2)):
        cosine = np.einsum("ij,ij->i", (p - r)[ok], r[ok]) / np.linalg.norm((p - r)[ok], axis=1)
        np.testing.assert_allclose(cosine / 0.05, 0.0, atol=1e-9)
    radii = np.array([0.04, 0.06, 0.08])
    sol = w.wrap_ellipsoid(p1, p2, radii)
    ok = sol.wraps
    assert ok.sum() > 30
    for p, r in ((p1, sol.r1), (p2, sol.r2)):
        normal = r[ok] / radii**2
        normal /= np.linalg.norm(normal, axis=1)[:, None]
        line = (p - r)[ok] / np.linalg.norm((p - r)[ok], axis=1)[:, None]
        assert np.abs(np.einsum("ij,ij->i", normal, line)).max() < 1e-3
        np.testing.assert_allclose(np.sum((r[ok] / radii) ** 2, axis=1), 1.0, atol=1e-4)


def test_quadrant_names():
    assert w.parse_quadrant("all") == (0, 0)
    assert w.parse_quadrant("-y") == (1, -1)
    assert w.parse_quadrant("Z") == (2, 1)
    with pytest.raises(ValueError):
        w.parse_quadrant("+w")


# ---------------------------------------------------------------- against OpenSim 4.6


def _opensim_wrap_model(osim, kind, dims, quadrant, method, rotation, translation,
                        extra_wrap=False):
    model = osim.Model()
    ground = model.getGround()
    bodies = []
    for name in ("A", "B"):
        body = osim.Body(name, 1.0, osim.Vec3(0), osim.Inertia(0.1))
        model.addBody(body)
        model.addJoint(osim.FreeJoint("j" + name, ground, body))
        bodies.append(body)
    actuator = osim.PathActuator()
    actuator.setName("m")
    actuator.addNewPathPoint("p1", bodies[0], osim.Vec3(0))
    actuator.addNewPathPoint("p2", bodies[1], osim.Vec3(0))
    model.addForce(actuator)
    if kind == "cylinder":
        obj = osim.WrapCylinder()
        obj.set_radius(dims[0])
        obj.set_length(dims[1])
    elif kind == "sphere":
        obj = osim.WrapSphere()
        obj.set_radius(dims[0])
    elif kind == "ellipsoid":
        obj = osim.WrapEllipsoid()
        obj.set_dimensions(osim.Vec3(*dims))
    else:
        obj = osim.WrapTorus()
        obj.set_inner_radius(dims[0])
        obj.set_outer_radius(dims[1])
    obj.setName("wrap")
    obj.set_xyz_body_rotation(osim.Vec3(*rotation))
    obj.set_translation(osim.Vec3(*translation))
    obj.set_quadrant(quadrant)
    ground.addWrapObject(obj)
    objects = [obj]
    if extra_wrap:  # a second wrap far away: OpenSim then iterates the tangent points
        far = osim.WrapSphere()
        far.set_radius(0.01)
        far.setName("far")
        far.set_translation(osim.Vec3(5, 5, 5))
        ground.addWrapObject(far)
        objects.append(far)
    model.finalizeConnections()
    path = actuator.updGeometryPath()
    for o in objects:
        path.addPathWrap(o)
    path.updWrapSet().get(0).set_method(method)
    state = model.initSystem()
    return model, state, actuator


def _opensim_lengths(osim, model, state, actuator, g1, g2):
    coords = model.getCoordinateSet()
    out = []
    for a, b in zip(g1, g2, strict=True):
        for body, p in (("A", a), ("B", b)):
            for k in range(3):
                coords.get(f"j{body}_coord_{k + 3}").setValue(state, float(p[k]), False)
        model.realizePosition(state)
        out.append(actuator.getLength(state))
    return np.array(out)


CASES = [
    ("cylinder", (0.05, 0.15), "all", "hybrid", False),
    ("cylinder", (0.05, 0.15), "+x", "hybrid", False),
    ("cylinder", (0.05, 0.15), "-y", "hybrid", True),
    ("sphere", (0.05,), "all", "hybrid", False),
    ("sphere", (0.05,), "-z", "hybrid", False),
    ("ellipsoid", (0.04, 0.06, 0.08), "all", "hybrid", False),
    ("ellipsoid", (0.04, 0.06, 0.08), "+y", "midpoint", False),
    ("ellipsoid", (0.04, 0.06, 0.08), "-x", "axial", False),
    ("torus", (0.02, 0.08), "all", "hybrid", False),
    ("torus", (0.02, 0.08), "+x", "hybrid", True),
]


@pytest.mark.parametrize("kind, dims, quadrant, method, extra", CASES)
def test_against_opensim(kind, dims, quadrant, method, extra):
    """Random segments around the object, placed by a rotated and shifted wrap frame."""
    osim = pytest.importorskip("opensim")
    rotation, translation = (0.3, -0.2, 0.5), np.array([0.01, 0.02, -0.03])
    # a seed of the case's own (str hashes change from run to run with PYTHONHASHSEED)
    rng = np.random.default_rng(zlib.crc32(f"{kind} {quadrant} {method}".encode()))
    n, scale = 80, (0.15 if kind == "torus" else 0.12)
    q1 = rng.uniform(-scale, scale, (n, 3))
    q2 = rng.uniform(-scale, scale, (n, 3))
    if kind == "torus":
        q1[:, 2] *= 0.3
        q2[:, 2] *= 0.3
    rot = rotation_from_body_fixed_xyz(np.array(rotation))
    model, state, actuator = _opensim_wrap_model(osim, kind, dims, quadrant, method, rotation,
                                                 translation, extra)
    expected = _opensim_lengths(osim, model, state, actuator, q1 @ rot.T + translation,
                                q2 @ rot.T + translation)
    adjust = extra  # OpenSim iterates the cylinder's tangency when a path has 2+ wraps
    sol = {
        "cylinder": lambda: w.wrap_cylinder(q1, q2, dims[0], dims[1], quadrant, adjust),
        "sphere": lambda: w.wrap_sphere(q1, q2, dims[0], quadrant),
        "ellipsoid": lambda: w.wrap_ellipsoid(q1, q2, dims, quadrant, method),
        "torus": lambda: w.wrap_torus(q1, q2, dims[0], dims[1], quadrant, adjust),
    }[kind]()
    ours = _wrapped_length(q1, q2, sol)
    assert sol.wraps.sum() >= 10, "the test should exercise wrapping"
    both = np.isfinite(expected)
    np.testing.assert_array_equal(np.isfinite(ours), both)  # OpenSim's NaN cases too
    np.testing.assert_allclose(ours[both], expected[both], rtol=0, atol=1e-9)
