"""Pieces of the small models the tests build: axes, transforms, a free joint, and a
two-legged tree of closed-form world transforms (for the USD tests); and OpenSim's
walking example read from a reference trial folder.

Imported by test modules as ``model_fixtures`` (conftest.py puts this folder on
``sys.path``; pytest's importlib mode does not).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from musclemotion.core.model import Body, TransformAxis

X, Y, Z = np.eye(3)


def translation(p=(0.0, 0.0, 0.0)) -> np.ndarray:
    """A transform (4, 4) that only translates by ``p``, m."""
    t = np.eye(4)
    t[:3, 3] = p
    return t


def ground() -> Body:
    """The massless ground body (index 0 of every model)."""
    return Body("ground", 0.0, np.zeros(3), np.zeros((3, 3)))


def rotation_axis(coordinate: int, axis) -> TransformAxis:
    """Rotation about ``axis`` by the coordinate's value (rad)."""
    return TransformAxis("rotation", np.asarray(axis, float), (coordinate,))


def translation_axis(coordinate: int, axis) -> TransformAxis:
    """Translation along ``axis`` by the coordinate's value (m)."""
    return TransformAxis("translation", np.asarray(axis, float), (coordinate,))


def free_axes(first: int = 0) -> tuple[TransformAxis, ...]:
    """A free joint's six axes: rotations about X, Y, Z (coordinates ``first`` to
    ``first + 2``), then translations along X, Y, Z (``first + 3`` to ``first + 5``)."""
    return tuple([rotation_axis(first + i, a) for i, a in enumerate((X, Y, Z))]
                 + [translation_axis(first + 3 + i, a) for i, a in enumerate((X, Y, Z))])


# --------------------------------------------------------------------- a two-legged tree
LEG_BODIES = ("ground", "pelvis", "femur_r", "tibia_r", "femur_l", "tibia_l")
LEG_PARENTS = (-1, 0, 1, 2, 1, 4)
LEG_OFFSETS = {  # child origin in the parent frame, m
    1: (0.0, 0.0, 0.0), 2: (-0.07, -0.07, 0.08), 3: (0.0, -0.40, 0.0),
    4: (-0.07, -0.07, -0.08), 5: (0.0, -0.40, 0.0),
}


def rigid(rot: np.ndarray, trans: np.ndarray) -> np.ndarray:
    """Transforms (..., 4, 4) from rotations (..., 3, 3) and translations (..., 3)."""
    xf = np.zeros(rot.shape[:-2] + (4, 4))
    xf[..., :3, :3] = rot
    xf[..., :3, 3] = trans
    xf[..., 3, 3] = 1.0
    return xf


def walking_world(n_frames: int, rate: float, phase: float = 0.0) -> np.ndarray:
    """World transforms (F, 6, 4, 4) of :data:`LEG_BODIES`: a pelvis walking along X at
    1.3 m/s that also turns through large angles (beyond 90 degrees, to exercise
    quaternion signs), and two legs; ``phase`` in s shifts the motion."""
    t = np.arange(n_frames) / rate + phase
    world = np.zeros((n_frames, len(LEG_BODIES), 4, 4))
    world[:, 0] = np.eye(4)
    pelvis_rot = Rotation.from_rotvec(
        np.stack([0.3 * np.sin(2 * t), 2.5 * np.sin(0.8 * t), 0.2 * np.cos(3 * t)], 1))
    pelvis_pos = np.stack([1.3 * t, 0.93 + 0.02 * np.sin(4 * t), 0.05 * np.sin(2 * t)], 1)
    world[:, 1] = rigid(pelvis_rot.as_matrix(), pelvis_pos)
    angles = {2: 0.6 * np.sin(4 * t), 3: -0.7 * (1 + np.sin(4 * t)),
              4: -0.6 * np.sin(4 * t), 5: -0.7 * (1 - np.sin(4 * t))}
    for body in range(2, len(LEG_BODIES)):
        rv = np.stack([0.1 * np.cos(t + body), 0.15 * np.sin(t), angles[body]], 1)
        local = rigid(Rotation.from_rotvec(rv).as_matrix(),
                      np.broadcast_to(LEG_OFFSETS[body], (n_frames, 3)))
        world[:, body] = world[:, LEG_PARENTS[body]] @ local
    return world


# ------------------------------------------------------------- OpenSim's walking example
def walking_coordinates(folder: Path):
    """The subject model of a reference trial folder (``gait2392_walk``...) and OpenSim
    4.6's IK result on it (:class:`~musclemotion.io.coordinates.CoordinatesFile`: times
    (F,) s, q (F, n) rad / m)."""
    from musclemotion.io.coordinates import read_coordinates
    from musclemotion.io.osim_model import read_osim

    model = read_osim(folder / "subject01_simbody.osim")
    return model, read_coordinates(model, folder / "opensim_4.6" / "ik.mot")


def walking_trial(folder: Path):
    """The model, the IK coordinates filtered and differentiated as OpenSim's setups do
    (6 Hz, 0 to 2.5 s; :func:`~musclemotion.core.kinematic_derivatives.coordinate_kinematics`)
    and the ground reactions (ExternalLoad tuple) of a reference trial folder."""
    from musclemotion.core.kinematic_derivatives import coordinate_kinematics
    from musclemotion.io.external_loads import read_external_loads

    model, ik = walking_coordinates(folder)
    kin = coordinate_kinematics(ik.times, ik.q, 6.0, (0.0, 2.5))
    return model, kin, read_external_loads(folder / "subject01_walk1_grf.xml")
