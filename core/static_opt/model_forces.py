"""Muscle forces of a model over a motion (:func:`muscle_forces`): muscle paths,
mechanics, the model's passive joint moments and the optimisation, block by block of
frames."""

from __future__ import annotations

import dataclasses

import numpy as np

from .. import muscle_mechanics as mm
from ..errors import ModelError
from ..model import BodyModel
from ..muscle_geometry import MuscleGeometry, muscle_geometry, path_table
from ..progress import CancelToken, ProgressCallback, no_progress
from .actuators import ActuatorColumns, actuator_columns
from .criteria import BLOCK_FRAMES, activation_criterion, blocks, pcsa_criterion
from .result import MuscleForceResult, concat_results

__all__ = ["muscle_forces", "passive_joint_moment"]


def muscle_forces(model: BodyModel, q, qd, tau, *, criterion: str = "pcsa",
                  exponent: float = 2.0, actuators=(), opensim_compatible: bool = True,
                  geometry: MuscleGeometry | None = None, times=None,
                  passive_joint_moments: bool = True,
                  extra_actuators: ActuatorColumns | None = None,
                  block_frames: int = BLOCK_FRAMES,
                  progress: ProgressCallback = no_progress,
                  cancel: CancelToken | None = None) -> MuscleForceResult:
    """Muscle forces of ``model`` over a motion: geometry, mechanics and optimisation.

    The muscles and actuators are asked for the inverse-dynamics generalised forces less
    the model's passive elastic joint moments (:attr:`.model.BodyModel.passive_moments`,
    the paper's Figure 4; OpenSim's static optimisation likewise keeps the model's other
    forces in its dynamics). Without ``geometry`` the muscle paths are computed block by
    block of frames with the optimisation, so memory does not grow with the length of
    the capture.

    Parameters
    ----------
    model : BodyModel
    q, qd : ndarray, shape (F, n)
        Coordinates and speeds (rad, m, per s).
    tau : ndarray, shape (F, n)
        Inverse-dynamics generalised forces (with the ground reactions applied).
    criterion : {"pcsa", "activation"}
    exponent : float
    actuators : sequence of Actuator
        Residual and reserve actuators (an OpenSim actuator force set), if any.
    opensim_compatible : bool
        For ``criterion="activation"``.
    geometry : MuscleGeometry, optional
        Precomputed :func:`.muscle_geometry.muscle_geometry` of all muscles, with speeds.
    times : ndarray, shape (F,), optional
        For the report.
    passive_joint_moments : bool
        Take the model's passive joint moments off ``tau`` first.
    extra_actuators : ActuatorColumns, optional
        Generalised-force columns over all F frames that join the actuators (the
        synthesis' internal wrench between two feet down), their ``|control|^n`` in the
        objective.
    block_frames : int
    progress, cancel : see :mod:`.progress`

    Returns
    -------
    MuscleForceResult
    """
    if criterion not in ("pcsa", "activation"):
        raise ValueError(f"unknown criterion {criterion!r}")
    if not model.muscles:
        raise ModelError("the model has no muscles", item=model.name,
                         hint="Muscle forces need a model with muscles.")
    cancel = cancel or CancelToken()
    q = np.atleast_2d(np.asarray(q, float))
    qd = np.atleast_2d(np.asarray(qd, float))
    tau = np.atleast_2d(np.asarray(tau, float))
    F = q.shape[0]
    chosen = geometry.muscles if geometry is not None else tuple(range(len(model.muscles)))
    muscles = [model.muscles[i] for i in chosen]
    mp = mm.muscle_parameters(muscles)
    pcsa = [m.pcsa for m in muscles]
    area = None if any(a is None for a in pcsa) else np.array(pcsa, float)
    rows = _independent(model, model.n_coordinates)
    table = path_table(model) if geometry is None else None
    passive = passive_joint_moment(model, q) if passive_joint_moments else np.zeros_like(tau)
    asked = tau - passive
    parts = []
    frame_blocks = [slice(0, F)] if geometry is not None else blocks(F, block_frames)
    for sl in frame_blocks:
        cancel.check()
        geo = geometry if geometry is not None else muscle_geometry(
            model, q[sl], qd[sl], table=table)
        speed = geo.lengthening_speed if geo.lengthening_speed is not None else \
            np.zeros_like(geo.length)
        acts = actuator_columns(model, q[sl], actuators) if actuators else None
        if extra_actuators is not None:
            acts = _merged(acts, extra_actuators, sl)

        def report(done, total, stage, start=sl.start):
            progress(start + done, F, stage)

        common = dict(exponent=exponent, actuators=acts, constrained=rows,
                      coordinate_names=model.coordinate_names,
                      times=None if times is None else np.asarray(times)[sl],
                      block_frames=block_frames, progress=report, cancel=cancel)
        if criterion == "pcsa":
            parts.append(pcsa_criterion(mp, geo.length, speed, geo.moment_arm, asked[sl],
                                        pcsa=area, **common))
        else:
            parts.append(activation_criterion(mp, geo.length, speed, geo.moment_arm,
                                              asked[sl], opensim_compatible=opensim_compatible,
                                              **common))
    result = concat_results(parts, [sl.start for sl in frame_blocks])
    return dataclasses.replace(result, passive_joint_moment=passive)


def passive_joint_moment(model: BodyModel, q) -> np.ndarray:
    """The model's passive elastic joint moments, generalised forces (F, n), N m.

    Each :class:`.model.PassiveJointMoment` adds ``function(q[depends_on...])`` to its
    coordinate (positive in the coordinate's positive direction).
    """
    q = np.atleast_2d(np.asarray(q, float))
    out = np.zeros(q.shape)
    for pm in model.passive_moments:
        args = [q[:, i] for i in pm.depends_on]
        out[:, pm.coordinate] += np.asarray(pm.function(*args), float).reshape(-1)
    return out


def _independent(model: BodyModel | None, n: int) -> np.ndarray:
    """Coordinates OpenSim constrains: neither locked nor driven by a coupler."""
    if model is None:
        return np.ones(n, bool)
    dep = {c.dependent for c in model.couplers}
    return np.array([not (c.locked or i in dep) for i, c in enumerate(model.coordinates)])


def _merged(acts: ActuatorColumns | None, extra: ActuatorColumns, sl: slice) -> ActuatorColumns:
    """``acts`` (frames ``sl``) followed by the frames ``sl`` of ``extra``."""
    part = dataclasses.replace(extra, forces=extra.forces[sl])
    if acts is None:
        return part
    return ActuatorColumns(acts.names + part.names, acts.kinds + part.kinds,
                           np.concatenate([acts.forces, part.forces], axis=1),
                           np.concatenate([acts.optimal_force, part.optimal_force]),
                           np.concatenate([acts.min_control, part.min_control]),
                           np.concatenate([acts.max_control, part.max_control]))
