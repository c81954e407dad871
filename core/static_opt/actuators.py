"""OpenSim's idealised actuators (coordinate, point and torque actuators) as the
generalised forces they produce at unit control, frame by frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..dynamics import project_couplers
from ..errors import ModelError
from ..kinematics import body_jacobians, body_transforms
from ..model import Actuator, BodyModel

__all__ = ["ActuatorColumns", "actuator_columns"]


@dataclass(frozen=True)
class ActuatorColumns:
    """Idealised actuators as generalised-force columns over F frames.

    Attributes
    ----------
    names, kinds : tuple of str, length K
    forces : ndarray, shape (F, K, n_coordinates)
        Generalised force of each actuator at unit control (its optimal force applied).
    optimal_force : ndarray, shape (K,)
    min_control, max_control : ndarray, shape (K,)
    """

    names: tuple[str, ...]
    kinds: tuple[str, ...]
    forces: np.ndarray
    optimal_force: np.ndarray
    min_control: np.ndarray
    max_control: np.ndarray

    @property
    def n_actuators(self) -> int:
        return len(self.names)


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v)
    return v / n if n > 0 else v


def actuator_columns(model: BodyModel, q: np.ndarray, actuators) -> ActuatorColumns:
    """Generalised forces of OpenSim's idealised actuators at unit control.

    ``CoordinateActuator``: ``optimal_force`` on its coordinate. ``PointActuator``:
    the force ``optimal_force * direction`` (in ground where ``force_is_global``, else in
    the body) at ``point`` (in the body, or where ``point_is_global`` the body point at
    that ground location in each frame), mapped by the point's Jacobian.
    ``TorqueActuator``: ``optimal_force * axis`` (in ground where ``torque_is_global``,
    else in ``body_A``) on ``body_A`` and its opposite on ``body_B``
    (opensim-core ``PointActuator``, ``TorqueActuator``, ``CoordinateActuator``
    ``implProduceForces``). Forces on coupled coordinates are folded onto the
    independent ones. Disabled actuators are left out.

    Parameters
    ----------
    model : BodyModel
    q : ndarray, shape (F, n)
        Coordinates, rad / m.
    actuators : sequence of Actuator

    Returns
    -------
    ActuatorColumns

    Raises
    ------
    ModelError
        An actuator naming a coordinate or body the model does not have.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    F, n = q.shape
    acts = [a for a in actuators if a.enabled]
    out = np.zeros((F, len(acts), n))
    needs_bodies = any(a.kind in ("PointActuator", "TorqueActuator") for a in acts)
    jac = body_jacobians(model, q, independent=False) if needs_bodies else None
    poses = body_transforms(model, q) if needs_bodies else None
    for k, act in enumerate(acts):
        if act.kind == "CoordinateActuator":
            if act.coordinate not in model.coordinate_names:
                raise ModelError(f"actuator coordinate {act.coordinate!r} not in the model",
                                 item=act.name)
            out[:, k, model.coordinate_index(act.coordinate)] = act.optimal_force
        elif act.kind == "PointActuator":
            out[:, k] = _point_actuator(model, act, jac, poses) * act.optimal_force
        elif act.kind == "TorqueActuator":
            out[:, k] = _torque_actuator(model, act, jac, poses) * act.optimal_force
        else:
            raise ModelError(f"actuator type {act.kind!r} is not supported", item=act.name)
    folded = np.stack([project_couplers(model, q, out[:, k]) for k in range(len(acts))],
                      axis=1) if acts and model.couplers else out
    return ActuatorColumns(
        names=tuple(a.name for a in acts), kinds=tuple(a.kind for a in acts), forces=folded,
        optimal_force=np.array([a.optimal_force for a in acts], float),
        min_control=np.array([a.min_control for a in acts], float),
        max_control=np.array([a.max_control for a in acts], float))


def _body(model: BodyModel, name: str | None, act: Actuator) -> int:
    if name is None or name == "ground":
        return 0
    if name not in model.body_names:
        raise ModelError(f"actuator body {name!r} not in the model", item=act.name)
    return model.body_index(name)


def _point_actuator(model, act: Actuator, jac, poses) -> np.ndarray:
    """Generalised force of a unit force at a body point: ``J_p' f`` with
    ``J_p = J_origin - [p - o]x J_omega`` (all in ground)."""
    b = _body(model, act.body, act)
    R, o = poses[:, b, :3, :3], poses[:, b, :3, 3]
    point = np.zeros(3) if act.point is None else np.asarray(act.point, float)
    where = point[None, :] if act.point_is_global else o + R @ point
    d = _unit(np.array([1.0, 0, 0]) if act.direction is None else act.direction)
    force = np.broadcast_to(d, o.shape) if act.force_is_global else R @ d
    lever = np.broadcast_to(where, o.shape) - o
    # f . (J_v - [r]x J_w) = f . J_v + (r x f) . J_w
    moment = np.cross(lever, force)
    return (np.einsum("fi,fij->fj", force, jac[:, b, 3:])
            + np.einsum("fi,fij->fj", moment, jac[:, b, :3]))


def _torque_actuator(model, act: Actuator, jac, poses) -> np.ndarray:
    a = _body(model, act.body, act)
    axis = _unit(np.array([0, 0, 1.0]) if act.direction is None else act.direction)
    torque = np.broadcast_to(axis, (jac.shape[0], 3)) if act.torque_is_global else \
        poses[:, a, :3, :3] @ axis
    gen = np.einsum("fi,fij->fj", torque, jac[:, a, :3])
    if act.body_b not in (None, ""):
        b = _body(model, act.body_b, act)
        gen -= np.einsum("fi,fij->fj", torque, jac[:, b, :3])
    return gen
