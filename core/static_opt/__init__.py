"""Muscle force prediction by static optimisation over all frames at once.

Two criteria, each a small convex problem per frame, solved for every frame together:

``pcsa`` (the paper, section 3.6, after Crowninshield & Brand 1981, J Biomech 14:793-801)
    Passive musculotendon forces first: ``f_pass``, the tendon force at zero activation in
    compliant-tendon equilibrium (:func:`.muscle_mechanics.passive_force`). The
    contractile forces ``f_con >= 0`` then produce what remains of the joint generalised
    forces, ``sum_i r_ij f_con,i = tau_j - sum_i r_ij f_pass,i`` (eqs. 19-21), while
    minimising ``sum_i (f_con,i / A_i)^n`` (eq. 23; ``n = 2`` by default, 1 and 3 as the
    paper cites, ``inf`` for min-max stress). Each ``f_con`` is bounded by what the muscle
    can add at its length and velocity, ``f_T(a = 1) - f_pass`` in the same equilibrium.
    Activations follow from the tendon force ``f_T = f_con + f_pass``, ``l_MT`` and
    ``v_MT`` (eq. 24, :func:`.muscle_mechanics.activation_from_force`).
``activation`` (OpenSim's ``StaticOptimization``, opensim-core ``OpenSim/Analyses``)
    Controls ``p`` within ``[min_control, max_control]`` (muscles: the minimum activation
    to 1) minimise ``sum |p|^n`` (``activation_exponent``) subject to the generalised
    forces. A muscle's force is ``p f0 f_l f_v cos(alpha)`` with rigid-tendon fibre
    kinematics at activation 1 (``calcInextensibleTendonActiveFiberForce``, see
    :mod:`.muscle_mechanics`), an idealised actuator's ``p * optimal_force``. With
    ``opensim_compatible=True`` (the default) that is all, as OpenSim overrides the
    muscle's actuation and so adds no passive force; otherwise the rigid-tendon passive
    fibre force ``f0 f_pe cos(alpha)`` is added (the issue's comparison criterion).

OpenSim constrains accelerations (``udot`` of the unconstrained coordinates equals the
spline's); for an unconstrained tree that is the same set of equations as the
generalised forces equal to the inverse-dynamics ones, written here as
``A(frame) x = b(frame)``. Coordinates with neither a muscle nor an actuator (a pelvis
without residual actuators) are left out of the constraints and their unbalanced
generalised force is reported in :attr:`MuscleForceResult.residual`.

The modules, one job each: :mod:`.actuators` (OpenSim's idealised actuators as
generalised-force columns), :mod:`.criteria` (the two criteria: the problem ``A x = b``
and its bounds, block by block), :mod:`.solver` (all frames at once by a semi-smooth
Newton method on the dual, :func:`solve_batch`), :mod:`.fallback` (frame by frame with
SciPy, where the Newton method does not apply or did not converge), :mod:`.result`
(what is reported) and :mod:`.model_forces` (a model over a motion: geometry,
mechanics, passive joint moments and the criterion).

On OpenSim's gait2392 walking trial with its residual actuators the first and last
frames are infeasible (the pelvis needs 120 N fore-aft where the FX residual gives at
most 100 N): OpenSim's IPOPT stops at its iteration limit there and writes its last
iterate; here they are reported, with the constraint missed, and the closest solution
(least squares in the row-scaled constraints) is returned.
"""

from __future__ import annotations

from .actuators import ActuatorColumns, actuator_columns
from .criteria import BLOCK_FRAMES, FEASIBILITY_TOL, activation_criterion, pcsa_criterion
from .model_forces import muscle_forces, passive_joint_moment
from .result import FrameIssue, MuscleForceResult
from .solution import BatchSolution
from .solver import SLACK_WEIGHT, solve_batch

__all__ = [
    "BLOCK_FRAMES",
    "FEASIBILITY_TOL",
    "SLACK_WEIGHT",
    "ActuatorColumns",
    "BatchSolution",
    "FrameIssue",
    "MuscleForceResult",
    "activation_criterion",
    "actuator_columns",
    "muscle_forces",
    "passive_joint_moment",
    "pcsa_criterion",
    "solve_batch",
]
