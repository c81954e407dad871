"""The two static-optimisation criteria on precomputed muscle geometry: the paper's
(:func:`pcsa_criterion`) and OpenSim's (:func:`activation_criterion`).

Each asks the muscles (and actuators) for the generalised forces ``tau`` at the
coordinates they act on, as ``A(frame) x = b(frame)``, and solves block by block of
frames with :func:`.solver.solve_batch`; the package docstring states both criteria.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import muscle_mechanics as mm
from ..builtin_model.hill import SPECIFIC_TENSION
from ..errors import ModelError
from ..progress import CancelToken, ProgressCallback, no_progress
from .actuators import ActuatorColumns
from .result import MuscleForceResult, frame_issues
from .solution import BatchSolution, concat_solutions
from .solver import solve_batch

__all__ = ["BLOCK_FRAMES", "FEASIBILITY_TOL", "activation_criterion", "blocks",
           "pcsa_criterion"]

FEASIBILITY_TOL = 1e-3
"""A frame is infeasible where a constraint is missed by more than this (N m or N)."""
BLOCK_FRAMES = 256
"""Frames assembled and solved together."""
_MOMENT_ARM_EPS = 1e-9  # m: smaller moment arms count as zero


def _constraint_rows(moment_arm, actuator_forces, constrained):
    acts = np.any(np.abs(moment_arm) > _MOMENT_ARM_EPS, axis=(0, 1))
    if actuator_forces is not None and actuator_forces.size:
        acts |= np.any(np.abs(actuator_forces) > 0, axis=(0, 1))
    rows = acts if constrained is None else acts & np.asarray(constrained, bool)
    return rows


@dataclass(frozen=True)
class _Inputs:
    moment_arm: np.ndarray  # (F, M, n)
    tau: np.ndarray  # (F, n)
    acts: ActuatorColumns | None
    rows: np.ndarray  # (n,) bool
    names: tuple


def _inputs(moment_arm, tau, actuators, constrained, coordinate_names) -> _Inputs:
    R = np.asarray(moment_arm, dtype=float)
    tau = np.asarray(tau, dtype=float)
    F, M, n = R.shape
    if tau.shape != (F, n):
        raise ValueError(f"tau must have shape {(F, n)}, got {tau.shape}")
    G = None if actuators is None or actuators.n_actuators == 0 else actuators.forces
    if G is not None and G.shape != (F, actuators.n_actuators, n):
        raise ValueError(f"actuator forces must have shape {(F, actuators.n_actuators, n)}")
    rows = _constraint_rows(R, G, constrained)
    names = tuple(coordinate_names) if coordinate_names is not None else \
        tuple(f"q{i}" for i in range(n))
    return _Inputs(R, tau, actuators if G is not None else None, rows, names)


def _assemble(inp: _Inputs, sl: slice, muscle_cols, muscle_lb, muscle_ub, rhs):
    """A, b and bounds of the frames ``sl``, muscles first, then actuators."""
    rows = np.flatnonzero(inp.rows)
    A = inp.moment_arm[sl][:, :, rows].transpose(0, 2, 1) * muscle_cols[sl][:, None, :]
    lb, ub = [muscle_lb[sl]], [muscle_ub[sl]]
    if inp.acts is not None:
        A = np.concatenate([A, inp.acts.forces[sl][:, :, rows].transpose(0, 2, 1)], axis=2)
        F, K = A.shape[0], inp.acts.n_actuators
        lb.append(np.broadcast_to(inp.acts.min_control, (F, K)))
        ub.append(np.broadcast_to(inp.acts.max_control, (F, K)))
    return A, rhs[sl][:, rows], np.concatenate(lb, axis=1), np.concatenate(ub, axis=1)


def blocks(n_frames: int, size: int) -> list[slice]:
    """Consecutive slices of at most ``size`` frames (one empty slice for no frames)."""
    return [slice(a, min(n_frames, a + size)) for a in range(0, n_frames, size)] or \
        [slice(0, 0)]


def _solve(inp: _Inputs, muscle_cols, muscle_lb, muscle_ub, rhs, exponent, progress,
           cancel, block_frames) -> tuple[BatchSolution, np.ndarray]:
    """Solve block by block of frames (memory bounded by the block, not the trial)."""
    F = rhs.shape[0]
    parts = []
    for sl in blocks(F, block_frames):
        A, b, lb, ub = _assemble(inp, sl, muscle_cols, muscle_lb, muscle_ub, rhs)

        def report(done, total, stage, start=sl.start):
            progress(start + done, F, stage)

        parts.append(solve_batch(A, b, lb, ub, exponent, progress=report, cancel=cancel))
    return concat_solutions(parts), np.flatnonzero(inp.rows)



def _finish(criterion, n, names, inp, sol, rows, M, tendon, active, passive, activation,
            bound, times, feasibility_tol) -> MuscleForceResult:
    F = tendon.shape[0]
    K = 0 if inp.acts is None else inp.acts.n_actuators
    ctrl = sol.z[:, M:M + K] if K else np.zeros((F, 0))
    produced = np.einsum("fm,fmn->fn", tendon, inp.moment_arm)
    if K:
        produced += np.einsum("fk,fkn->fn", ctrl, inp.acts.forces)
    return MuscleForceResult(
        criterion=criterion, exponent=n, muscle_names=tuple(names), tendon_force=tendon,
        active_force=active, passive_force=passive, activation=activation,
        max_active_force=bound,
        actuator_names=() if not K else inp.acts.names, actuator_control=ctrl,
        actuator_force=ctrl * (inp.acts.optimal_force if K else 1.0),
        residual=inp.tau - produced, constrained=inp.rows.copy(),
        coordinate_names=inp.names,
        issues=frame_issues(sol, rows, inp.names, times, feasibility_tol), solution=sol)


def pcsa_criterion(mp: mm.MuscleParameters, mt_length, mt_velocity, moment_arm, tau, *,
                   exponent: float = 2.0, pcsa=None, actuators: ActuatorColumns | None = None,
                   constrained=None, coordinate_names=None, times=None,
                   feasibility_tol: float = FEASIBILITY_TOL, block_frames: int = BLOCK_FRAMES,
                   progress: ProgressCallback = no_progress,
                   cancel: CancelToken | None = None) -> MuscleForceResult:
    """The paper's muscle force prediction (section 3.6; see the module docstring).

    Parameters
    ----------
    mp : MuscleParameters
        For the M muscles.
    mt_length, mt_velocity : ndarray, shape (F, M)
        Musculotendon length (m) and lengthening speed (m/s).
    moment_arm : ndarray, shape (F, M, n)
        Generalised force per unit tension (m, or 1 for translations).
    tau : ndarray, shape (F, n)
        Generalised forces the muscles and actuators must produce (inverse dynamics).
    exponent : float
        ``n`` of ``sum (f_con / A)^n``: 2 (default), 1, 3, ... or ``inf``.
    pcsa : array_like, shape (M,), optional
        Physiological cross-sectional areas, m^2 (default: the muscles' f0 divided by
        the paper's specific tension, 30 N/cm^2, so the criterion is in ``f_con / f0``).
    actuators : ActuatorColumns, optional
        Residual and reserve actuators; their ``|control|^n`` joins the objective
        beside the muscles' ``(f_con / (A sigma))^n``, ``sigma`` = 30 N/cm^2.
    constrained : array_like of bool, shape (n,), optional
        Coordinates to constrain (default: all that a muscle or actuator acts on).
    coordinate_names, times : optional
        For the report.
    feasibility_tol : float
        N m / N.
    block_frames : int
        Frames solved together (memory is proportional to it, not to the trial).
    progress, cancel : see :mod:`.progress`

    Returns
    -------
    MuscleForceResult
    """
    inp = _inputs(moment_arm, tau, actuators, constrained, coordinate_names)
    lmt, vmt = np.asarray(mt_length, float), np.asarray(mt_velocity, float)
    passive = mm.passive_force(mp, lmt)
    full = mm.fiber_equilibrium(mp, lmt, 1.0, vmt).tendon_force
    bound = np.clip(full - passive, 0.0, None)
    area = mp.max_isometric_force / SPECIFIC_TENSION if pcsa is None else \
        np.asarray(pcsa, float)
    if np.any(~(area > 0)):
        raise ModelError("every muscle needs a positive PCSA",
                         item=", ".join(n for n, a in zip(mp.names, area, strict=True)
                                        if not a > 0))
    cols = np.broadcast_to(area * SPECIFIC_TENSION, lmt.shape)  # N per unit stress ratio
    rhs = inp.tau - np.einsum("fm,fmn->fn", passive, inp.moment_arm)
    sol, rows = _solve(inp, cols, np.zeros(lmt.shape), bound / cols, rhs, exponent,
                       progress, cancel or CancelToken(), block_frames)
    M = lmt.shape[1]
    active = np.clip(sol.z[:, :M], 0.0, None) * cols
    tendon = active + passive
    activation, _ = mm.activation_from_force(mp, tendon, lmt, vmt)
    return _finish("pcsa", float(exponent), mp.names, inp, sol, rows, M, tendon, active,
                   passive, activation, bound, times, feasibility_tol)


def activation_criterion(mp: mm.MuscleParameters, mt_length, mt_velocity, moment_arm, tau,
                         *, exponent: float = 2.0, actuators: ActuatorColumns | None = None,
                         opensim_compatible: bool = True, min_control=None, max_control=None,
                         constrained=None, coordinate_names=None, times=None,
                         feasibility_tol: float = FEASIBILITY_TOL,
                         block_frames: int = BLOCK_FRAMES,
                         progress: ProgressCallback = no_progress,
                         cancel: CancelToken | None = None) -> MuscleForceResult:
    """OpenSim's static optimisation criterion (see the module docstring).

    Parameters
    ----------
    mp : MuscleParameters
    mt_length, mt_velocity : ndarray, shape (F, M)
        m, m/s.
    moment_arm : ndarray, shape (F, M, n)
    tau : ndarray, shape (F, n)
    exponent : float
        OpenSim's ``activation_exponent``.
    actuators : ActuatorColumns, optional
        From an OpenSim actuator force set (:func:`actuator_columns`).
    opensim_compatible : bool
        True: force ``p f0 f_l f_v cos(alpha)`` only, as OpenSim; False: plus the
        rigid-tendon passive fibre force.
    min_control, max_control : array_like, shape (M,), optional
        Muscle control bounds (default: the minimum activation, OpenSim's default
        ``min_control`` of its muscles, and 1).
    constrained, coordinate_names, times, feasibility_tol, block_frames, progress, cancel
        As :func:`pcsa_criterion`.

    Returns
    -------
    MuscleForceResult
    """
    inp = _inputs(moment_arm, tau, actuators, constrained, coordinate_names)
    lmt, vmt = np.asarray(mt_length, float), np.asarray(mt_velocity, float)
    strength = mm.max_active_force(mp, lmt, vmt, opensim_compatible=opensim_compatible)
    if opensim_compatible:
        passive = np.zeros(lmt.shape)
    else:
        fib = mm.rigid_tendon_fibers(mp, lmt, vmt)
        fpe, _ = mm.passive_force_length(mp, fib.norm_length)
        passive = mp.max_isometric_force * fpe * fib.cos_pennation
    lo = mp.min_activation if min_control is None else np.asarray(min_control, float)
    hi = np.ones(mp.n_muscles) if max_control is None else np.asarray(max_control, float)
    F = lmt.shape[0]
    rhs = inp.tau - np.einsum("fm,fmn->fn", passive, inp.moment_arm)
    sol, rows = _solve(inp, strength, np.broadcast_to(lo, (F, mp.n_muscles)),
                       np.broadcast_to(hi, (F, mp.n_muscles)), rhs, exponent, progress,
                       cancel or CancelToken(), block_frames)
    M = mp.n_muscles
    activation = sol.z[:, :M]
    active = activation * strength
    return _finish("activation", float(exponent), mp.names, inp, sol, rows, M,
                   active + passive, active, passive, activation, strength, times,
                   feasibility_tol)
