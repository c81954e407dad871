"""Postures built from a few joint angles, for boundary conditions that are not captured
(the paper's squat and kick, the benchmark, tests): both legs alike, standing on the
floor."""

from __future__ import annotations

import numpy as np

from ..model import BodyModel
from ..zmp import contact_point_positions, default_feet, up_vector
from .boundary import lift_root

__all__ = ["leg_posture", "on_floor"]


def on_floor(model: BodyModel, q: np.ndarray, floor: float = 0.0) -> np.ndarray:
    """Postures moved along the root's vertical translation (:func:`.boundary.lift_root`)
    so that each one's lowest sole point (of :func:`..zmp.default_feet`) is on the floor.

    Parameters
    ----------
    model : BodyModel
    q : ndarray, shape (n,) or (T, n)
        Coordinates, rad or m.
    floor : float
        Height of the floor along the model's up axis, m.

    Returns
    -------
    ndarray, shape of ``q``
    """
    q = np.array(q, dtype=float)
    frames = np.atleast_2d(q)
    pos, _ = contact_point_positions(model, frames, default_feet(model))
    lift_root(model, frames, floor - (pos @ up_vector(model)).min(axis=1))
    return frames.reshape(q.shape)


def leg_posture(model: BodyModel, *, hip_deg: float = 0.0, knee_deg: float = 0.0,
                ankle_deg: float = 0.0, adduction_deg: float | None = None,
                floor: float = 0.0) -> np.ndarray:
    """The model's default posture with both legs set alike, lowered onto the floor.

    Parameters
    ----------
    model : BodyModel
        With OpenSim gait-model coordinate names (``hip_flexion_r``, ``knee_angle_r``,
        ``ankle_angle_r``, ``hip_adduction_r`` and the left side's).
    hip_deg : float
        Hip flexion, degrees.
    knee_deg : float
        Knee flexion, degrees, positive bent (set as ``-knee_deg``: these models' knees
        flex negative).
    ankle_deg : float
        Ankle dorsiflexion, degrees.
    adduction_deg : float, optional
        Hip adduction, degrees (default: the model's default).
    floor : float
        m.

    Returns
    -------
    ndarray, shape (n,)
        Coordinates, rad or m.
    """
    q = np.array([c.default for c in model.coordinates], dtype=float)
    index = model.coordinate_index
    for side in ("r", "l"):
        q[index(f"hip_flexion_{side}")] = np.radians(hip_deg)
        q[index(f"knee_angle_{side}")] = -np.radians(knee_deg)
        q[index(f"ankle_angle_{side}")] = np.radians(ankle_deg)
        if adduction_deg is not None:
            q[index(f"hip_adduction_{side}")] = np.radians(adduction_deg)
    return on_floor(model, q, floor)
