"""What the 3D view draws of an analysis, computed once as plain arrays (no Qt, no GL).

After an analysis (on the worker thread) the skeleton, the model's markers, the muscle
paths, the ZMP, the measured centre of pressure and the support polygon are computed for
every analysed frame by forward kinematics of the fitted coordinates and converted from
the model's frame to the display frame (:mod:`.scene_geometry`: X forward, Y left, Z
up). A frame change at playback rate then only indexes these arrays.

The pipeline turns the capture into the model's axes with X forward
(:func:`musclemotion.core.axes.convert_capture`, a rotation), so the model's ground
relates to the display frame by the rotation of the convention ``(up=model.up_axis,
forward="X")``, the same rotation the capture's own markers go through.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from musclemotion.core.capture import AxisConvention, Capture
from musclemotion.core.errors import ModelError
from musclemotion.core.kinematics import body_transforms, marker_positions
from musclemotion.core.model import BodyModel
from musclemotion.core.pipeline import AnalysisResult

from .scene_geometry import lab_to_display

#: A leaf body (no child) is drawn from its origin to twice its centre of mass (the far
#: end of a uniform rod), when the centre of mass is at least this far from the origin, m.
MIN_LEAF_LENGTH = 0.01


def model_to_display(model: BodyModel) -> np.ndarray:
    """Rotation from the model's ground (``up_axis`` up, X forward) to display, (3, 3)."""
    return lab_to_display(AxisConvention(up=model.up_axis, forward="X"))


def frame_lookup(times: np.ndarray, n_frames: int, rate_hz: float) -> np.ndarray:
    """For each capture frame, the row of ``times`` (s, capture clock) nearest to it, or
    -1 outside the rows' span (by more than half a frame); shape (n_frames,), int."""
    out = np.full(n_frames, -1, dtype=np.int64)
    times = np.asarray(times, dtype=float)
    if times.size == 0 or n_frames == 0:
        return out
    frame_times = np.arange(n_frames) / rate_hz
    half = 0.5 / rate_hz
    inside = (frame_times >= times[0] - half) & (frame_times <= times[-1] + half)
    right = np.clip(np.searchsorted(times, frame_times[inside]), 1, max(times.size - 1, 1))
    left = right - 1
    if times.size == 1:
        out[inside] = 0
        return out
    nearer_left = (frame_times[inside] - times[left]) <= (times[right] - frame_times[inside])
    out[inside] = np.where(nearer_left, left, right)
    return out


def skeleton_pairs(model: BodyModel) -> list[tuple[int, int]]:
    """Body pairs joined by a line: each joint's parent and child (not ground)."""
    return [(j.parent, j.child) for j in model.joints if j.parent > 0]


def skeleton_segments(model: BodyModel, world: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Lines between joint origins, and from each leaf body to twice its centre of mass.

    Parameters
    ----------
    world : ndarray, shape (F, B, 4, 4)
        Body transforms in ground (:func:`musclemotion.core.kinematics.body_transforms`).
    rotation : ndarray, shape (3, 3)
        Model ground to display.

    Returns
    -------
    ndarray, shape (F, 2 S, 3)
        Segment end points in the display frame, m.
    """
    origins = world[:, :, :3, 3]
    pairs = skeleton_pairs(model)
    starts = [origins[:, p] for p, _ in pairs]
    ends = [origins[:, c] for _, c in pairs]
    parents = {p for p, _ in pairs} | {j.parent for j in model.joints}
    for index, body in enumerate(model.bodies):
        com = np.asarray(body.com, dtype=float)
        if index == 0 or index in parents or body.mass <= 0 or \
                np.linalg.norm(com) < MIN_LEAF_LENGTH:
            continue
        starts.append(origins[:, index])
        ends.append(origins[:, index] + world[:, index, :3, :3] @ (2.0 * com))
    if not starts:
        return np.zeros((world.shape[0], 0, 3))
    segments = np.stack([np.stack(starts, 1), np.stack(ends, 1)], axis=2)   # (F, S, 2, 3)
    return segments.reshape(world.shape[0], -1, 3) @ rotation.T


def polygon_segments(polygon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closed outlines of per-frame polygons as line segments.

    Parameters
    ----------
    polygon : ndarray, shape (F, P, 3)
        Vertices in order, then NaN rows (:func:`musclemotion.core.zmp.support_polygon`).

    Returns
    -------
    segments : ndarray, shape (F, 2 P, 3)
        Segment ``i`` joins vertex ``i`` to the next (the last to the first); unused
        segments repeat vertex 0 (or are zero).
    valid : ndarray of bool, shape (F, 2 P)
        Which end points belong to real edges (at least two vertices).
    """
    F, P, _ = polygon.shape
    finite = np.isfinite(polygon).all(axis=2)
    count = finite.sum(axis=1)                                        # vertices are first
    index = np.arange(P)
    following = np.where(index[None, :] + 1 < count[:, None], index[None, :] + 1, 0)
    filled = np.where(finite[:, :, None], polygon, np.nan_to_num(polygon[:, :1]))
    ends = np.take_along_axis(filled, following[:, :, None], axis=1)
    segments = np.stack([filled, ends], axis=2).reshape(F, 2 * P, 3)
    edge = finite & (count[:, None] >= 2)
    return np.nan_to_num(segments), np.repeat(edge, 2, axis=1)


def muscle_segments(model: BodyModel, q: np.ndarray, rotation: np.ndarray):
    """Every muscle's path as line segments between consecutive path points.

    Returns
    -------
    segments : ndarray, shape (F, 2 G, 3)
        Display frame, m; segments missing in a frame sit at the muscle's first point.
    valid : ndarray of bool, shape (F, 2 G)
    owner : ndarray of int, shape (G,)
        Index of the model muscle each segment belongs to.
    """
    from musclemotion.core.muscle_geometry import muscle_path_points

    parts, masks, owners = [], [], []
    for m in range(len(model.muscles)):
        points = muscle_path_points(model, q, m)                       # (F, P, 3)
        if points.shape[1] < 2:
            continue
        finite = np.isfinite(points).all(axis=2)
        first = np.nan_to_num(points[:, :1])
        points = np.where(finite[:, :, None], points, first)
        pairs = np.stack([points[:, :-1], points[:, 1:]], axis=2)      # (F, P-1, 2, 3)
        ok = finite[:, :-1] & finite[:, 1:]
        parts.append(pairs.reshape(q.shape[0], -1, 3))
        masks.append(np.repeat(ok, 2, axis=1))
        owners.append(np.full(points.shape[1] - 1, m))
    if not parts:
        return np.zeros((q.shape[0], 0, 3), np.float32), np.zeros((q.shape[0], 0), bool), \
            np.zeros(0, int)
    segments = (np.concatenate(parts, axis=1) @ rotation.T).astype(np.float32)
    return segments, np.concatenate(masks, axis=1), np.concatenate(owners)


@dataclass(frozen=True)
class AnalysisDisplay:
    """An analysis' drawable geometry in the display frame, for every analysed frame.

    Rows ``ik_row[f]`` (inverse-kinematics rows) and ``kin_row[f]`` (kinetics rows) give,
    for capture frame ``f``, the row to draw, -1 where the frame was not analysed.

    Attributes
    ----------
    ik_row, kin_row : ndarray of int, shape (F_capture,)
    skeleton : ndarray, shape (A, 2 S, 3)
        Lines between joint origins, m.
    model_markers : ndarray, shape (A, K, 3)
        The tracked model markers, m.
    marker_errors : ndarray, shape (A, 2 K, 3)
        Lines from each model marker to its measured position (zero length where unseen).
    muscles : ndarray, shape (A, 2 G, 3)
        Muscle path segments, m; ``muscle_valid`` (A, 2 G) which are drawn.
    muscle_owner : ndarray of int, shape (G,)
        The model muscle of each segment.
    activation : ndarray, shape (T, n_muscles) or None
        Each model muscle's activation (0-1) at the kinetics rows; NaN where not
        computed; None without muscle results.
    zmp, cop : ndarray, shape (T, 3)
        m; NaN where undefined.
    polygon : ndarray, shape (T, 2 P, 3)
        Support polygon outline; ``polygon_valid`` (T, 2 P).
    pelvis : ndarray, shape (A, 3)
        Origin of the root body (the pelvis), m.
    """

    ik_row: np.ndarray
    kin_row: np.ndarray
    skeleton: np.ndarray
    model_markers: np.ndarray
    marker_errors: np.ndarray
    muscles: np.ndarray
    muscle_valid: np.ndarray
    muscle_owner: np.ndarray
    activation: np.ndarray | None
    zmp: np.ndarray
    cop: np.ndarray
    polygon: np.ndarray
    polygon_valid: np.ndarray
    pelvis: np.ndarray


def root_body(model: BodyModel) -> int:
    """The first body whose joint hangs from ground (the pelvis of gait models)."""
    for joint in model.joints:
        if joint.parent == 0:
            return joint.child
    return 1 if len(model.bodies) > 1 else 0


def support_outline(result: AnalysisResult, rotation: np.ndarray):
    """The support polygon of every kinetics frame in the display frame, with its mask.

    Its points are the analysis' own foot contact (``result.balance.contact``: by the
    force plates where they see the foot, else by height above the analysis' floor), so
    the polygon drawn is the one the ZMP-inside fraction was judged against."""
    from musclemotion.core.zmp import (
        contact_point_positions,
        default_feet,
        foot_contact,
        support_polygon,
        up_vector,
    )

    model = result.model
    n = result.times.size
    try:
        feet = default_feet(model)
    except ModelError:
        return np.zeros((n, 0, 3)), np.zeros((n, 0), bool)
    up = up_vector(model)
    floor = result.balance.ground_height
    points = contact_point_positions(model, result.kinematics.q, feet)[0]
    contact = result.balance.contact
    if contact is None or contact.shape != points.shape[:2]:
        contact = foot_contact(points @ up, floor=floor)
    polygon = support_polygon(points, contact, up, floor)
    segments, valid = polygon_segments(polygon)
    return (segments @ rotation.T).astype(np.float32), valid


def analysis_display(capture: Capture, result: AnalysisResult,
                     muscles: bool = True) -> AnalysisDisplay:
    """Precompute everything the 3D view draws of ``result`` (see the module docstring).

    ``muscles=False`` leaves the muscle paths out (they cost most: about 1 ms per frame
    for 92 muscles).
    """
    model = result.model
    ik = result.ik
    rotation = model_to_display(model)
    world = body_transforms(model, ik.q)
    lab = lab_to_display(capture.axes)
    names = list(model.marker_names)
    tracked = [names.index(n) for n in ik.marker_names]
    model_markers = marker_positions(model, ik.q)[:, tracked] @ rotation.T
    ik_row = frame_lookup(ik.times, capture.n_frames, capture.rate_hz)
    frames = np.clip(np.rint(ik.times * capture.rate_hz).astype(int), 0,
                     max(capture.n_frames - 1, 0))
    measured = np.full_like(model_markers, np.nan)
    for k, name in enumerate(ik.marker_names):
        if name in capture.marker_labels:
            measured[:, k] = capture.markers[frames, capture.marker_index(name)] @ lab.T
    measured = np.where(np.isfinite(measured), measured, model_markers)
    errors = np.stack([model_markers, measured], axis=2).reshape(ik.n_frames, -1, 3)
    if muscles and model.muscles:
        segs, valid, owner = muscle_segments(model, ik.q, rotation)
    else:
        segs = np.zeros((ik.n_frames, 0, 3), np.float32)
        valid, owner = np.zeros((ik.n_frames, 0), bool), np.zeros(0, int)
    polygon, polygon_valid = support_outline(result, rotation)
    return AnalysisDisplay(
        ik_row=ik_row,
        kin_row=frame_lookup(result.times, capture.n_frames, capture.rate_hz),
        skeleton=skeleton_segments(model, world, rotation).astype(np.float32),
        model_markers=model_markers.astype(np.float32),
        marker_errors=errors.astype(np.float32),
        muscles=segs, muscle_valid=valid, muscle_owner=owner,
        activation=model_activation(result),
        zmp=(result.balance.zmp @ rotation.T).astype(np.float32),
        cop=(result.balance.cop @ rotation.T).astype(np.float32),
        polygon=polygon, polygon_valid=polygon_valid,
        pelvis=(world[:, root_body(model), :3, 3] @ rotation.T).astype(np.float32))


def model_activation(result: AnalysisResult) -> np.ndarray | None:
    """Activation of every model muscle at the kinetics rows, (T, n_muscles); NaN for
    muscles left out of the muscle analysis; None without one."""
    muscles = result.muscles
    if muscles is None:
        return None
    names = list(result.model.muscle_names)
    out = np.full((result.times.size, len(names)), np.nan, np.float32)
    activation = np.asarray(muscles.activation)
    for k, name in enumerate(muscles.muscle_names):
        if name in names and k < activation.shape[1]:
            out[:, names.index(name)] = activation[:, k]
    return out
