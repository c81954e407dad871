"""The synthesised motion, analysed like a capture.

The optimal coefficients give the motion at any times; :func:`analyse_motion` evaluates it
on the capture's own time base (its frames between the two chosen ones), on the same
model, and analyses it as :mod:`musclemotion.core.pipeline` analyses a capture: joint
torques by inverse dynamics with the ground reaction shared between the feet by the paper's
rule (:func:`~musclemotion.core.external_loads.share_ground_reaction`, the exact rule),
muscle forces and activations by the paper's static optimisation
(:func:`musclemotion.core.static_opt.muscle_forces`, criterion ``pcsa``), the ZMP, the
support polygon and the stability value (:func:`musclemotion.core.zmp.stability`), so the
app can show the synthesised and the real motion side by side.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..external_loads import share_ground_reaction
from ..kinematics import center_of_mass
from ..model import BodyModel
from ..static_opt import MuscleForceResult, muscle_forces
from ..zmp import StabilityResult, support_polygon
from .boundary import BoundaryConditions
from .contact import full_state
from .criteria import SampleModel
from .phases import Phase
from .stabilise import PostureAdjustment, motion_stability

__all__ = ["MotionAnalysis", "SynthesisResult", "analyse_motion"]


@dataclass(frozen=True)
class MotionAnalysis:
    """A motion on a model at T times, analysed.

    Attributes
    ----------
    times : ndarray, shape (T,)
        s.
    q, qd, qdd : ndarray, shape (T, n)
        Every coordinate (locked and coupled ones completed), rad / m and rates.
    tau : ndarray, shape (T, n)
        Generalised forces with the shared ground reaction, N m / N.
    contact : ndarray of bool, shape (T, n_f)
        Feet down.
    foot_wrench : ndarray, shape (T, n_f, 6)
        Each foot's share of the ground reaction.
    zmp : ndarray, shape (T, 3)
    support_polygon : ndarray, shape (T, P, 3)
    stability : StabilityResult
    S : float
        The integral of the stability value, N m s.
    com : ndarray, shape (T, 3)
        Whole-body centre of mass, m.
    muscles : MuscleForceResult or None
    closed_chain_residual : ndarray, shape (T,)
        How far the feet down are from their prescribed poses (rad and m together).
    notes : tuple of str
        What could not be computed.
    """

    times: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    contact: np.ndarray
    foot_wrench: np.ndarray
    zmp: np.ndarray
    support_polygon: np.ndarray
    stability: StabilityResult
    S: float
    com: np.ndarray
    muscles: MuscleForceResult | None = None
    closed_chain_residual: np.ndarray | None = None
    notes: tuple[str, ...] = ()

    @property
    def zmp_inside_fraction(self) -> float:
        """Fraction of the samples with the ZMP inside the support area."""
        return float(np.mean(self.stability.inside)) if self.times.size else 0.0


def analyse_motion(model: BodyModel, samples: SampleModel, times: np.ndarray, q: np.ndarray,
                   qd: np.ndarray, qdd: np.ndarray, contact: np.ndarray, *,
                   muscles: bool = True, residual: np.ndarray | None = None
                   ) -> MotionAnalysis:
    """Analyse a motion like a capture.

    Parameters
    ----------
    model : BodyModel
    samples : SampleModel
        Its feet, floor and contact tolerance.
    times : ndarray, shape (T,)
    q, qd, qdd : ndarray, shape (T, n)
        Free coordinates (completed here).
    contact : ndarray of bool, shape (T, n_f)
    muscles : bool
        Predict muscle forces where the model has muscles.
    residual : ndarray, shape (T,), optional
        The closed-chain residual, passed through.
    """
    qf, qdf, qddf = full_state(model, q, qd, qdd)
    share = share_ground_reaction(model, qf, qdf, qddf, samples.feet, contact=contact,
                                  floor=samples.floor, tolerance=samples.tolerance,
                                  about="zmp" if samples.zmp_sharing else "com")
    st, S, zmp, sole = motion_stability(samples, times, qf, qdf, qddf, contact)
    out = samples.evaluate(qf, qdf, qddf, contact, muscles=False)
    polygon = support_polygon(out.sole, out.sole_down, samples.up, samples.floor)
    mus = None
    notes: list[str] = []
    tau, foot_wrench = share.tau, share.foot_wrench
    if muscles and model.muscles:
        if samples.within_floor_limits:  # the feet's shares as the force problem chose
            tau, foot_wrench = samples.chosen_split(qf, qdf, qddf, contact,
                                                    samples.capacity(times, contact))
        try:
            # as the optimiser prices it: the split between two feet down chosen with
            # the forces, and the muscles' own passive forces only (:mod:`.criteria`)
            mus = muscle_forces(model, qf, qdf, tau, criterion="pcsa", times=times,
                                passive_joint_moments=False,
                                extra_actuators=samples.internal_wrench_actuators(
                                    qf, contact))
        except ValueError as error:  # a solver failure on some frame: report, go on
            notes.append(f"muscle forces not computed: {error}")
    return MotionAnalysis(np.asarray(times, dtype=float), qf, qdf, qddf, tau, contact,
                          foot_wrench, zmp, polygon, st, S, center_of_mass(model, qf),
                          mus, residual, tuple(notes))


@dataclass
class SynthesisResult:
    """A synthesised motion and how it was found.

    Attributes
    ----------
    model : BodyModel
    criterion : str
    motion : MotionAnalysis
        On the output times (the capture's frames).
    boundary : BoundaryConditions
        As used (boundary postures after any stabilisation).
    phases : tuple of Phase
    adjustments : tuple of PostureAdjustment
    stages : list of StageReport
    criterion_value : float
        The criterion (not normalised, penalties apart) of the final motion on the
        optimiser's grid.
    S_before, S_after : float
        The stability integral of the optimal motion before and after stabilisation,
        N m s (on the optimiser's grid).
    seconds : float
    coefficients : ndarray
        The Fourier coefficients (rad / m), in the layout's order.
    warnings : tuple of str
    """

    model: BodyModel
    criterion: str
    motion: MotionAnalysis
    boundary: BoundaryConditions
    phases: tuple[Phase, ...]
    adjustments: tuple[PostureAdjustment, ...]
    stages: list
    criterion_value: float
    S_before: float
    S_after: float
    seconds: float
    coefficients: np.ndarray
    settings: dict = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    grid_motion: MotionAnalysis | None = None

    @property
    def iterations(self) -> int:
        return int(sum(s.iterations for s in self.stages))

    def boundary_errors(self) -> dict:
        """Largest differences between the motion's ends and the boundary states:
        positions in degrees (m for translations) and velocities in deg/s (m/s)."""
        m = self.motion
        rot = np.array([c.kind != "translational" for c in self.model.coordinates])
        out = {}
        for name, i, s in (("start", 0, self.boundary.start), ("end", -1, self.boundary.end)):
            if abs(m.times[i] - s.time) > 1e-9:
                continue
            dq = np.abs(m.q[i] - s.q)
            dv = np.abs(m.qd[i] - s.qd)
            out[name] = {"position_deg": float(np.rad2deg(dq[rot].max(initial=0.0))),
                         "translation_m": float(dq[~rot].max(initial=0.0)),
                         "velocity_deg_s": float(np.rad2deg(dv[rot].max(initial=0.0))),
                         "velocity_m_s": float(dv[~rot].max(initial=0.0))}
        return out

    def summary(self) -> dict:
        """JSON-ready account for ``summary.json``."""
        grid = self.grid_motion or self.motion
        return {
            "criterion": self.criterion,
            "criterion_value": float(self.criterion_value),
            "iterations": self.iterations,
            "evaluations": int(sum(s.evaluations for s in self.stages)),
            "seconds": float(self.seconds),
            "stages": [{"stage": s.stage, "iterations": s.iterations,
                        "evaluations": s.evaluations, "seconds": round(s.seconds, 3),
                        "objective_start": s.value_start, "objective_end": s.value_end,
                        "message": s.message} for s in self.stages],
            "boundary_adjustment": [a.summary() for a in self.adjustments],
            "boundary_adjustment_applied": any(a.needed for a in self.adjustments),
            "zmp_inside_fraction": self.motion.zmp_inside_fraction,
            "zmp_inside_fraction_optimiser_grid": grid.zmp_inside_fraction,
            "S_before": float(self.S_before),
            "S_after": float(self.S_after),
            "S_output": float(self.motion.S),
            "boundary_errors": self.boundary_errors(),
            "phases": [{"start": p.start, "end": p.end,
                        "kind": p.kind(self.boundary.foot_names)} for p in self.phases],
            "events": [{"time": e.time, "foot": e.foot, "kind": e.kind}
                       for e in self.boundary.events],
            "settings": self.settings,
            "notes": list(self.boundary.notes),
            "warnings": list(self.warnings) + list(self.motion.notes),
        }
