"""What static optimisation reports: muscle and actuator forces over the frames, and the
frames it could not satisfy (:class:`MuscleForceResult`, :class:`FrameIssue`)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from .solution import BatchSolution, concat_solutions

__all__ = ["FrameIssue", "MuscleForceResult", "concat_results", "frame_issues"]


@dataclass(frozen=True)
class FrameIssue:
    """A frame the optimisation could not satisfy or did not converge on.

    Attributes
    ----------
    frame : int
    time : float or None
        s, where times were given.
    kind : {"infeasible", "not converged"}
    coordinates : dict of str to float
        Generalised force missed at each coordinate (N m or N), the largest first.
    """

    frame: int
    time: float | None
    kind: str
    coordinates: dict = field(default_factory=dict)


@dataclass(frozen=True)
class MuscleForceResult:
    """Muscle and actuator forces over F frames.

    Attributes
    ----------
    criterion : {"pcsa", "activation"}
    exponent : float
    muscle_names : tuple of str, length M
    tendon_force : ndarray, shape (F, M)
        Musculotendon (tendon) force, N.
    active_force : ndarray, shape (F, M)
        Contractile part along the tendon (``f_con``), N.
    passive_force : ndarray, shape (F, M)
        Passive part (``f_pass``), N.
    activation : ndarray, shape (F, M)
        The criterion's variable for ``activation``; from the Hill model (eq. 24) for
        ``pcsa``.
    max_active_force : ndarray, shape (F, M)
        The bound used for the contractile force, N.
    actuator_names : tuple of str, length K
    actuator_control : ndarray, shape (F, K)
    actuator_force : ndarray, shape (F, K)
        ``control * optimal_force`` (N or N m).
    residual : ndarray, shape (F, n_coordinates)
        Generalised force asked of the muscles and actuators minus that produced (N m or
        N): about zero at the constrained coordinates of feasible frames.
    constrained : ndarray of bool, shape (n_coordinates,)
        Coordinates whose generalised force was required of muscles and actuators.
    coordinate_names : tuple of str
    issues : tuple of FrameIssue
    solution : BatchSolution
    passive_joint_moment : ndarray, shape (F, n_coordinates) or None
        The model's passive elastic joint moments, taken off the inverse-dynamics
        generalised forces before the muscles were asked for the rest
        (:func:`muscle_forces`).
    """

    criterion: str
    exponent: float
    muscle_names: tuple[str, ...]
    tendon_force: np.ndarray
    active_force: np.ndarray
    passive_force: np.ndarray
    activation: np.ndarray
    max_active_force: np.ndarray
    actuator_names: tuple[str, ...]
    actuator_control: np.ndarray
    actuator_force: np.ndarray
    residual: np.ndarray
    constrained: np.ndarray
    coordinate_names: tuple[str, ...]
    issues: tuple[FrameIssue, ...]
    solution: BatchSolution
    passive_joint_moment: np.ndarray | None = None

    @property
    def infeasible_frames(self) -> tuple[int, ...]:
        return tuple(i.frame for i in self.issues if i.kind == "infeasible")

    @property
    def unconverged_frames(self) -> tuple[int, ...]:
        return tuple(i.frame for i in self.issues if i.kind == "not converged")

    def summary(self) -> dict:
        """A JSON-ready account: frames, issues by frame and coordinate, actuator use,
        unbalanced generalised forces of unconstrained coordinates."""
        free = [c for c, k in zip(self.coordinate_names, self.constrained, strict=True)
                if not k]
        rms = np.sqrt(np.mean(self.residual**2, axis=0)) if self.residual.size else []
        use = {}
        for k, name in enumerate(self.actuator_names):
            ctrl = self.actuator_control[:, k]
            use[name] = {"max_abs_control": float(np.max(np.abs(ctrl))) if ctrl.size else 0.0,
                         "rms_force": float(np.sqrt(np.mean(self.actuator_force[:, k] ** 2)))}
        return {
            "criterion": self.criterion,
            "exponent": self.exponent,
            "frames": int(self.tendon_force.shape[0]),
            "infeasible_frames": len(self.infeasible_frames),
            "unconverged_frames": len(self.unconverged_frames),
            "issues": [{"frame": i.frame, "time": i.time, "kind": i.kind,
                        "coordinates": {k: float(v) for k, v in i.coordinates.items()}}
                       for i in self.issues],
            "unconstrained_coordinates": {
                c: float(rms[self.coordinate_names.index(c)]) for c in free},
            "actuators": use,
        }


def frame_issues(sol: BatchSolution, rows: np.ndarray, names, times, tol) -> tuple:
    """The frames of ``sol`` whose constraints (coordinates ``names[rows]``) are missed by
    more than ``tol`` (N m or N), or that did not converge, as :class:`FrameIssue`."""
    out = []
    for f in range(sol.z.shape[0]):
        miss = sol.violation[f]
        bad = np.abs(miss) > tol
        kind = None
        if bad.any():
            kind = "infeasible"
        elif not sol.converged[f]:
            kind = "not converged"
        if kind is None:
            continue
        order = np.argsort(-np.abs(miss))
        coords = {names[rows[j]]: float(miss[j]) for j in order if abs(miss[j]) > tol} or \
            {names[rows[j]]: float(miss[j]) for j in order[:3]}
        out.append(FrameIssue(frame=f, time=None if times is None else float(times[f]),
                              kind=kind, coordinates=coords))
    return tuple(out)


def concat_results(parts, starts) -> MuscleForceResult:
    """The results of consecutive blocks of frames (the first frame of each at
    ``starts``) as one."""
    if len(parts) == 1:
        return parts[0]
    first = parts[0]

    def cat(name):
        return np.concatenate([getattr(p, name) for p in parts])

    issues = tuple(dataclasses.replace(i, frame=i.frame + start)
                   for p, start in zip(parts, starts, strict=True) for i in p.issues)
    return dataclasses.replace(
        first, tendon_force=cat("tendon_force"), active_force=cat("active_force"),
        passive_force=cat("passive_force"), activation=cat("activation"),
        max_active_force=cat("max_active_force"), actuator_control=cat("actuator_control"),
        actuator_force=cat("actuator_force"), residual=cat("residual"), issues=issues,
        solution=concat_solutions([p.solution for p in parts]))
