"""Inverse kinematics on a small synthetic leg: markers made by forward kinematics from
known coordinates (plus noise) must give those coordinates back."""

from __future__ import annotations

import numpy as np
import pytest
from model_fixtures import (
    X,
    Y,
    Z,
    free_axes,
    ground,
    rotation_axis,
    translation,
    translation_axis,
)
from scipy.optimize import least_squares

from musclemotion.core import kinematics
from musclemotion.core.errors import Cancelled, DataMismatchError
from musclemotion.core.functions import LinearFunction
from musclemotion.core.ik import CoordinateTask, solve_ik
from musclemotion.core.model import (
    Body,
    BodyModel,
    Coordinate,
    CoordinateCoupler,
    Joint,
    Marker,
)
from musclemotion.core.progress import CancelToken


def leg_model(knee_range=(-2.0, 0.1), clamped=True, ankle_locked=True) -> BodyModel:
    """ground -> pelvis (free) -> thigh (ball) -> shank (knee pin + coupled slide) -> foot.

    Coordinates: 0-2 pelvis rotations X Y Z, 3-5 pelvis translations, 6-8 hip X Y Z,
    9 knee about Z, 10 knee slide along Y driven by the knee (coupler), 11 ankle (locked).
    """
    body = Body
    bodies = (
        ground(),
        body("pelvis", 10.0, np.zeros(3), np.eye(3) * 0.1),
        body("thigh", 8.0, np.array([0, -0.2, 0]), np.eye(3) * 0.1),
        body("shank", 3.0, np.array([0, -0.2, 0]), np.eye(3) * 0.05),
        body("foot", 1.0, np.array([0.05, 0, 0]), np.eye(3) * 0.01),
    )
    joints = (
        Joint("ground_pelvis", "CustomJoint", 0, 1, translation(), translation(), free_axes(0)),
        Joint("hip", "CustomJoint", 1, 2, translation((0, -0.05, 0.1)), translation(),
              (rotation_axis(6, X), rotation_axis(7, Y), rotation_axis(8, Z))),
        Joint("knee", "CustomJoint", 2, 3, translation((0, -0.4, 0)), translation(),
              (rotation_axis(9, Z), translation_axis(10, Y))),
        Joint("ankle", "CustomJoint", 3, 4, translation((0, -0.4, 0)), translation(),
              (rotation_axis(11, Z),)),
    )
    big = (-np.inf, np.inf)
    coords = (
        Coordinate("pelvis_tilt", 0, "rotational", 0.0, big, clamped=False),
        Coordinate("pelvis_list", 0, "rotational", 0.0, big, clamped=False),
        Coordinate("pelvis_rotation", 0, "rotational", 0.0, big, clamped=False),
        Coordinate("pelvis_tx", 0, "translational", 0.0, big, clamped=False),
        Coordinate("pelvis_ty", 0, "translational", 0.9, big, clamped=False),
        Coordinate("pelvis_tz", 0, "translational", 0.0, big, clamped=False),
        Coordinate("hip_x", 1, "rotational", 0.0, (-1.5, 1.5)),
        Coordinate("hip_y", 1, "rotational", 0.0, (-1.5, 1.5)),
        Coordinate("hip_z", 1, "rotational", 0.0, (-1.5, 1.5)),
        Coordinate("knee", 2, "rotational", 0.0, knee_range, clamped=clamped),
        Coordinate("knee_slide", 2, "translational", 0.0, (-1, 1)),
        Coordinate("ankle", 3, "rotational", 0.1, (-1, 1), locked=ankle_locked),
    )
    couplers = (CoordinateCoupler("slide", 10, (9,), LinearFunction(0.01, 0.002)),)
    m = Marker
    markers = (
        m("ASIS_R", 1, np.array([0.05, 0.0, 0.12])),
        m("ASIS_L", 1, np.array([0.05, 0.0, -0.12])),
        m("SACR", 1, np.array([-0.12, 0.02, 0.0])),
        m("PELV_TOP", 1, np.array([0.0, 0.1, 0.05])),
        m("THI_1", 2, np.array([0.05, -0.15, 0.02])),
        m("THI_2", 2, np.array([-0.02, -0.25, 0.06])),
        m("KNEE", 2, np.array([0.0, -0.4, 0.05])),
        m("SHK_1", 3, np.array([0.04, -0.1, 0.03])),
        m("SHK_2", 3, np.array([0.0, -0.2, 0.05])),
        m("ANK", 3, np.array([0.0, -0.4, 0.04])),
        m("HEEL", 4, np.array([-0.05, -0.03, 0.0])),
        m("TOE", 4, np.array([0.15, -0.03, 0.0])),
    )
    return BodyModel("leg", bodies, joints, coords, markers, couplers=couplers)


def trajectory(model, F=60, seed=0):
    """A smooth walk-like coordinate trajectory (F, n), full coordinates."""
    t = np.linspace(0, 1, F)
    q = np.zeros((F, model.n_coordinates))
    q[:, 0] = 0.1 * np.sin(2 * np.pi * t)
    q[:, 1] = 0.05 * np.cos(2 * np.pi * t)
    q[:, 2] = 0.2 * np.sin(2 * np.pi * t + 0.3)
    q[:, 3] = 1.2 * t
    q[:, 4] = 0.9 + 0.02 * np.sin(4 * np.pi * t)
    q[:, 5] = 0.03 * np.sin(2 * np.pi * t)
    q[:, 6] = 0.1 * np.sin(2 * np.pi * t)
    q[:, 7] = 0.15 * np.cos(2 * np.pi * t)
    q[:, 8] = 0.5 * np.sin(2 * np.pi * t)
    q[:, 9] = -0.6 - 0.5 * np.sin(2 * np.pi * t)
    return kinematics.full_coordinates(model, q)


def observe(model, q, noise=0.0, seed=0):
    x = kinematics.marker_positions(model, q)
    if noise:
        x = x + np.random.default_rng(seed).normal(scale=noise, size=x.shape)
    return x


def test_recovers_known_coordinates_exactly():
    model = leg_model()
    q = trajectory(model)
    res = solve_ik(model, model.marker_names, observe(model, q), accuracy=1e-9)
    assert res.converged.all()
    # tolerance: noise-free markers; the minimum is exactly q (to the step tolerance)
    np.testing.assert_allclose(res.q, q, atol=1e-7)
    assert res.rms_error.max() < 1e-8
    # couplers honoured and locked coordinate at its default
    np.testing.assert_allclose(res.q[:, 10], 0.01 * res.q[:, 9] + 0.002, atol=1e-12)
    np.testing.assert_allclose(res.q[:, 11], 0.1)
    assert not res.undetermined.any()
    assert not res.rms_flagged.any() and not res.max_flagged.any()


def test_recovers_coordinates_from_noisy_markers():
    model = leg_model()
    q = trajectory(model)
    res = solve_ik(model, model.marker_names, observe(model, q, noise=0.002))
    err = np.sqrt(np.mean((res.q - q) ** 2, axis=0))
    # tolerance: 2 mm noise on markers 5-40 cm apart gives angle errors of ~1 deg
    assert np.degrees(err[[0, 1, 2, 6, 7, 8, 9]]).max() < 1.5
    assert err[[3, 4, 5]].max() < 0.003
    # RMS marker error of a good fit is about the noise (2 mm * sqrt(3 dims) minus dof)
    assert 0.001 < np.nanmean(res.rms_error) < 0.004


def test_matches_independent_least_squares_with_weights_and_tasks():
    """The goal is OpenSim's: sum w |e|^2 / (2 sum w) + sum w_c (q_c - v_c)^2 / 2;
    compare one frame with scipy's least_squares on that goal written independently."""
    model = leg_model()
    q = trajectory(model, F=5)
    x = observe(model, q, noise=0.01, seed=4)
    weights = {name: w for name, w in zip(model.marker_names, [10, 10, 10, 1, 1, 1, 5, 1, 1,
                                                               5, 2, 2], strict=False)}
    tasks = [CoordinateTask("hip_y", 0.5, "manual_value", 0.3)]
    res = solve_ik(model, model.marker_names, x, marker_weights=weights,
                   coordinate_tasks=tasks, accuracy=1e-10)
    w = np.array([weights[n] for n in model.marker_names], dtype=float)
    free = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]

    def resid(z, f):
        qq = np.array([c.default for c in model.coordinates])
        qq[free] = z
        p = kinematics.marker_positions(model, qq)
        r = (np.sqrt(w / w.sum())[:, None] * (p - x[f])).ravel()
        qf = kinematics.full_coordinates(model, qq)
        return np.concatenate((r, [np.sqrt(0.5) * (qf[7] - 0.3)]))

    for f in range(5):
        ref = least_squares(resid, q[f, free], args=(f,), xtol=1e-14, ftol=1e-14, gtol=1e-14)
        # tolerance: both minimise the same smooth goal to ~1e-10
        np.testing.assert_allclose(res.q[f, free], ref.x, atol=1e-6)


def test_gradient_and_gauss_newton_matrix_match_finite_differences():
    """The per-body assembly of the goal's gradient and J^T J against central
    differences of the goal and of the residuals written out directly."""
    from musclemotion.core import ik

    model = leg_model()
    q = trajectory(model, F=3)
    x = observe(model, q, noise=0.01)
    x[1, 3] = np.nan
    tasks = [CoordinateTask("knee_slide", 2.0, "manual_value", 0.0),
             CoordinateTask("hip_z", 1.0)]
    free, lo, hi = ik._coordinate_sets(model)
    t_idx, t_w, t_tg = ik._task_arrays(model, tasks, 3)
    m_idx, c_idx, w, _, _ = ik._match_markers(model, model.marker_names, None)
    prob = ik._Problem(model, np.array(m_idx), np.array(w, dtype=float),
                       np.array([model.markers[i].body for i in m_idx]),
                       np.array([model.markers[i].offset for i in m_idx]),
                       free, lo, hi, t_idx, t_w, t_tg, x[:, c_idx])
    frames = np.arange(3)
    q0 = q + 0.05
    sysm = ik._system(prob, frames, q0)

    def residual(qq):
        p = kinematics.marker_positions(model, qq)
        seen = np.isfinite(x).all(axis=2)
        sw = np.where(seen, 1.0, 0.0)
        s2 = sw / sw.sum(axis=1, keepdims=True)  # all weights 1 here
        e = np.where(seen[..., None], p - np.nan_to_num(x), 0.0)
        qf = kinematics.full_coordinates(model, qq)
        d = qf[:, t_idx] - t_tg
        return np.concatenate((np.sqrt(s2)[..., None] * e).reshape(3, -1), axis=0).reshape(
            3, -1), np.sqrt(t_w) * d

    def stacked(qq):
        a, b = residual(qq)
        return np.concatenate((a, b), axis=1)

    r0 = stacked(q0)
    np.testing.assert_allclose(sysm.cost, 0.5 * (r0**2).sum(axis=1), rtol=1e-12)
    h = 1e-6
    J = np.zeros((3, r0.shape[1], model.n_coordinates))
    for c in np.flatnonzero(free):
        dq = np.zeros_like(q0)
        dq[:, c] = h
        J[:, :, c] = (stacked(q0 + dq) - stacked(q0 - dq)) / (2 * h)
        fd_cost = (ik._system(prob, frames, q0 + dq, False).cost
                   - ik._system(prob, frames, q0 - dq, False).cost) / (2 * h)
        # tolerance: central differences, O(h^2) with h = 1e-6
        np.testing.assert_allclose(sysm.g[:, c], fd_cost, atol=1e-9)
    np.testing.assert_allclose(sysm.H, np.einsum("fki,fkj->fij", J, J), atol=1e-8)
    assert np.all(sysm.g[:, ~free] == 0) and np.all(sysm.H[:, ~free, :] == 0)


def test_joint_limits_respected():
    model = leg_model(knee_range=(-2.0, -0.5))
    q = trajectory(model)  # knee goes from -1.1 to -0.1: above -0.5 in part of the cycle
    res = solve_ik(model, model.marker_names, observe(model, q))
    assert res.q[:, 9].max() <= -0.5 + 1e-12
    over = q[:, 9] > -0.45
    np.testing.assert_allclose(res.q[over, 9], -0.5, atol=1e-12)
    inside = q[:, 9] < -0.55
    np.testing.assert_allclose(res.q[inside], q[inside], atol=1e-6)
    assert (res.rms_error[over] > 1e-4).all()


def test_unclamped_coordinates_ignore_range():
    model = leg_model(knee_range=(-2.0, -0.5), clamped=False)
    q = trajectory(model)
    res = solve_ik(model, model.marker_names, observe(model, q))
    np.testing.assert_allclose(res.q, q, atol=1e-6)


def test_missing_markers_dropped_per_frame():
    model = leg_model()
    q = trajectory(model)
    x = observe(model, q)
    x[10:20, model.marker_names.index("THI_2")] = np.nan
    x[30:35, model.marker_names.index("SACR")] = np.nan
    res = solve_ik(model, model.marker_names, x)
    np.testing.assert_allclose(res.q, q, atol=1e-6)
    k = res.marker_names.index("THI_2")
    assert np.isnan(res.marker_errors[10:20, k]).all()
    assert np.isfinite(res.marker_errors[:10, k]).all()
    assert not res.undetermined.any()


def test_segment_without_markers_is_marked_not_filled():
    model = leg_model()
    q = trajectory(model)
    x = observe(model, q)
    shank = [model.marker_names.index(n) for n in ("SHK_1", "SHK_2", "ANK", "HEEL", "TOE")]
    x[20:26][:, shank] = np.nan
    res = solve_ik(model, model.marker_names, x)
    knee = model.coordinate_index("knee")
    assert res.undetermined[20:26, knee].all()
    assert not res.undetermined[:20].any() and not res.undetermined[26:].any()
    seg = res.poorly_tracked_segments()
    np.testing.assert_array_equal(seg["shank"], np.arange(20, 26))
    # held at the warm start (the previous frame's solution), not interpolated
    np.testing.assert_allclose(res.q[20:26, knee], res.q[19, knee], atol=1e-9)
    assert res.summary()["poorly_tracked_segments"]["shank"] == list(range(20, 26))
    # the other segments are still fitted exactly
    np.testing.assert_allclose(res.q[20:26, :9], q[20:26, :9], atol=1e-6)


def test_markers_missing_from_capture_are_listed():
    model = leg_model()
    q = trajectory(model, F=10)
    x = observe(model, q)
    keep = [i for i, n in enumerate(model.marker_names) if n != "THI_2"]
    names = [model.marker_names[i] for i in keep] + ["EXTRA"]
    xx = np.concatenate((x[:, keep], np.zeros((10, 1, 3))), axis=1)
    res = solve_ik(model, names, xx)
    assert res.missing_markers == ("THI_2",)
    assert res.unused_markers == ("EXTRA",)
    np.testing.assert_allclose(res.q, q, atol=1e-6)


def test_too_few_markers_for_a_segment_stops_with_a_clear_message():
    model = leg_model()
    q = trajectory(model, F=5)
    x = observe(model, q)
    drop = {"SHK_1", "SHK_2", "ANK", "HEEL", "TOE"}
    keep = [i for i, n in enumerate(model.marker_names) if n not in drop]
    with pytest.raises(DataMismatchError, match="shank") as info:
        solve_ik(model, [model.marker_names[i] for i in keep], x[:, keep])
    assert "SHK_1" in str(info.value)


def test_coordinate_task_holds_a_coordinate():
    model = leg_model()
    q = trajectory(model, F=10)
    x = observe(model, q)
    res = solve_ik(model, model.marker_names, x,
                   coordinate_tasks=[CoordinateTask("hip_y", 1e8, "manual_value", 0.4)])
    np.testing.assert_allclose(res.q[:, 7], 0.4, atol=1e-4)
    with pytest.raises(DataMismatchError, match="nope"):
        solve_ik(model, model.marker_names, x, coordinate_tasks=[CoordinateTask("nope", 1.0)])
    with pytest.raises(DataMismatchError, match="file"):
        solve_ik(model, model.marker_names, x,
                 coordinate_tasks=[CoordinateTask("hip_y", 1.0, "from_file")])
    tgt = np.linspace(0, 0.3, 10)
    res = solve_ik(model, model.marker_names, x,
                   coordinate_tasks=[CoordinateTask("hip_y", 1e8, "from_file", values=tgt)])
    np.testing.assert_allclose(res.q[:, 7], tgt, atol=1e-4)


def test_error_report_and_thresholds():
    model = leg_model()
    q = trajectory(model, F=20)
    x = observe(model, q)
    k = model.marker_names.index("TOE")
    x[5, k, 1] += 0.30  # a marker 30 cm off in frame 5
    res = solve_ik(model, model.marker_names, x)
    assert res.max_flagged[5] and res.worst_marker[5] == "TOE"
    assert not np.delete(res.max_flagged, 5).any()
    assert res.rms_flagged[5]
    s = res.summary()
    assert s["frames_max_over_threshold"] == [5]
    assert s["max_marker_error_m"]["marker"] == "TOE"
    # rms is over the markers seen, unweighted: check against the per-marker errors
    np.testing.assert_allclose(res.rms_error, np.sqrt(np.mean(res.marker_errors**2, axis=1)))


def test_progress_and_cancel():
    model = leg_model()
    q = trajectory(model, F=30)
    x = observe(model, q)
    calls = []
    solve_ik(model, model.marker_names, x, progress=lambda d, t, s: calls.append((d, t, s)))
    assert calls[-1] == (30, 30, "inverse kinematics")
    assert all(b[0] >= a[0] for a, b in zip(calls, calls[1:], strict=False))
    token = CancelToken()
    token.cancel()
    with pytest.raises(Cancelled):
        solve_ik(model, model.marker_names, x, cancel=token)


def test_bad_shapes_and_no_common_markers():
    model = leg_model()
    with pytest.raises(DataMismatchError):
        solve_ik(model, ["A"], np.zeros((3, 2, 3)))
    with pytest.raises(DataMismatchError, match="no marker"):
        solve_ik(model, ["A", "B"], np.zeros((3, 2, 3)))
