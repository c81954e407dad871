"""The optimiser: BFGS over the Fourier coefficients (paper, sections 3.7 and 4).

Stages, each a scipy BFGS minimisation with the gradients of :mod:`.gradient`:

1. **feasibility**, only where the starting trajectory (the quintics, all coefficients
   zero) asks the legs for a pose they cannot reach or puts a foot through the floor: the
   penalties alone are minimised, by Gauss-Newton on their per-sample square roots
   (:func:`run_gauss_newton`; the closed-chain penalty is stiff, and BFGS's line search
   failed on it for a child's body), so that the criterion starts from a motion that
   exists;
2. **criterion** (:mod:`.objective`): the chosen criterion plus penalties;
3. **stability** (section 4.3): the optimal motion stabilised by minimising S, the
   integral of the stability value, stopping as soon as the ZMP is inside the support
   area at every sample (:func:`run_gauss_newton`). S is a sum of squared hinges (the
   ZMP's excursion beyond a margin inside the support area), zero on the stable set:
   written as a sum of squares it is minimised by Gauss-Newton steps in a trust region
   (scipy's ``least_squares``), which drive each excursion to zero where BFGS on the
   same sum stalls (measured on the kick: BFGS left the ZMP outside at 19 of 21 samples,
   Gauss-Newton at none), together with the penalties and a small pull towards the
   optimum so that the stable motion found is the one nearest it.

Progress goes to ``progress(iteration, max_iterations, stage)``; a
:class:`~musclemotion.core.progress.CancelToken` stops the optimiser at its next
evaluation (scipy's callback raises ``StopIteration`` when the token is set, and the
driver then raises :class:`~musclemotion.core.errors.Cancelled`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares, minimize

from ..errors import Cancelled
from ..progress import CancelToken, ProgressCallback, no_progress
from .objective import STABILITY_PULL, Objective, StabilityConstraints, inverse_hessian

__all__ = ["DAMPING", "MAX_DAMPING", "RESTARTS", "STALL", "StageReport", "run_gauss_newton",
           "run_least_squares", "run_projection", "run_stage", "run_with_restarts"]

#: The criterion stage ends when five iterations improved the objective by less than
#: this fraction of its starting value.
STALL = 1e-3
STALL_ITERATIONS = 5
#: The stabilisation's excursions are counted in this unit, m.
MARGIN_UNIT = 0.01
#: How far the final projection may move each unknown (optimiser units).
PROJECTION_RADIUS = 3.0
#: Added under the square root of the penalties, so that its derivative stays finite.
PENALTY_FLOOR = 1e-12


@dataclass
class StageReport:
    """What one BFGS run did.

    Attributes
    ----------
    stage : str
    x : ndarray
        The coefficients it ended at (optimiser units).
    value_start, value_end : float
        The objective at the start and the end.
    iterations, evaluations : int
    seconds : float
    message : str
        scipy's message, or why the stage stopped early.
    parts : dict
        The objective's parts at the end.
    """

    stage: str
    x: np.ndarray
    value_start: float
    value_end: float
    iterations: int
    evaluations: int
    seconds: float
    message: str
    parts: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict, repr=False)


def run_stage(objective: Objective, x0: np.ndarray, *, max_iterations: int = 100,
              gtol: float = 1e-4, stop=None, progress: ProgressCallback = no_progress,
              cancel: CancelToken | None = None, hess_inv0: np.ndarray | None = None,
              stall: float = STALL, stall_reference: float | None = None) -> StageReport:
    """Minimise ``objective`` by BFGS from ``x0``.

    Parameters
    ----------
    objective : Objective
    x0 : ndarray
    max_iterations : int
    gtol : float
        scipy's gradient-norm tolerance (the objective is normalised, order 1).
    hess_inv0 : ndarray, optional
        BFGS's initial inverse Hessian (default the identity), e.g.
        :meth:`.objective.Objective.gauss_newton_inverse`.
    stall : float
        The stage also ends when the objective fell by less than this fraction of its
        start over the last :data:`STALL_ITERATIONS` iterations (converged for every
        practical purpose, BFGS only creeping on).
    stall_reference : float, optional
        The value ``stall`` is a fraction of (default: the objective at ``x0``).
    stop : callable, optional
        ``stop(evaluation) -> bool``: ends the stage after an iteration where it is true
        (the stability stage stops once the ZMP is inside everywhere).
    progress, cancel : see :mod:`musclemotion.core.progress`

    Raises
    ------
    Cancelled
    """
    cancel = cancel or objective.cancel
    began = time.perf_counter()
    start = objective.evaluate(np.asarray(x0, dtype=float))
    objective.accept(np.asarray(x0, dtype=float))
    evaluations0 = objective.evaluations
    state = {"iterations": 0, "message": ""}
    history = [start.value]
    scale = abs(start.value if stall_reference is None else stall_reference)

    def callback(intermediate_result):
        state["iterations"] += 1
        progress(state["iterations"], max_iterations, objective.stage)
        if cancel.cancelled:
            state["message"] = "cancelled"
            raise StopIteration
        ev = objective.accept(np.asarray(intermediate_result.x, dtype=float))
        history.append(ev.value)
        if (stall > 0 and len(history) > STALL_ITERATIONS
                and history[-1 - STALL_ITERATIONS] - history[-1] < stall * scale):
            state["message"] = "stopped: converged (no further progress)"
            raise StopIteration
        if stop is not None:
            if stop(ev):
                state["message"] = "stopped: goal reached"
                raise StopIteration

    if x0.size == 0:
        return StageReport(objective.stage, x0, start.value, start.value, 0, 0, 0.0,
                           "no unknowns", start.parts)
    if stop is not None and stop(start):
        return StageReport(objective.stage, np.array(x0, dtype=float), start.value,
                           start.value, 0, 0, time.perf_counter() - began,
                           "nothing to do", start.parts)
    result = minimize(objective, np.asarray(x0, dtype=float), jac=True, method="BFGS",
                      callback=callback,
                      options={"maxiter": int(max_iterations), "gtol": float(gtol),
                               **({} if hess_inv0 is None else {"hess_inv0": hess_inv0})})
    if state["message"] == "cancelled" or cancel.cancelled:
        raise Cancelled()
    x = np.asarray(result.x, dtype=float)
    end = objective.evaluate(x)
    return StageReport(objective.stage, x, start.value, end.value, int(result.nit),
                       objective.evaluations - evaluations0, time.perf_counter() - began,
                       state["message"] or str(result.message), end.parts,
                       {"hess_inv": getattr(result, "hess_inv", None), "history": history})


def run_gauss_newton(constraints: StabilityConstraints, anchor: np.ndarray, *,
                     x0: np.ndarray | None = None, stability: bool = True,
                     max_evaluations: int = 80, pull: float = STABILITY_PULL,
                     stop=None, progress: ProgressCallback = no_progress,
                     cancel: CancelToken | None = None) -> StageReport:
    """Drive the ZMP excursions and the penalties to zero by Gauss-Newton (see the
    module docstring): the stability stage, or (``stability=False``) the feasibility one.

    The residuals are, at every sample ``t`` (the two ends too: with free boundary
    accelerations their ZMP moves with the unknowns), ``sqrt(w_t / T) (g_t + margin)_+ /
    1 cm`` (the ZMP's excursion beyond the margin, :func:`.support.smooth_signed_distance`;
    left out with ``stability=False``), the square root of the sample's penalties
    ``sqrt(w_t P_t / T)``, and ``sqrt(pull) (x - anchor)``; their Jacobian is exact through
    the basis (:class:`.objective.StabilityConstraints`). scipy's trust-region reflective
    least squares minimises their sum of squares.

    Parameters
    ----------
    constraints : StabilityConstraints
    anchor : ndarray
        The coefficients the pull is towards (the optimum; optimiser units).
    x0 : ndarray, optional
        Where to start (default ``anchor``).
    stability : bool
        Include the ZMP excursions.
    max_evaluations : int
        Residual evaluations at most.
    pull : float
        Weight of the pull towards ``anchor``.
    stop : callable, optional
        ``stop(x) -> bool``, checked at every Jacobian (an accepted iterate): ends the stage
        once true.

    Raises
    ------
    Cancelled
    """
    anchor = np.asarray(anchor, dtype=float)
    stage = "stability" if stability else "feasibility"
    x0 = anchor if x0 is None else np.asarray(x0, dtype=float)
    watch = _Iterates(constraints, stage, max_evaluations, x0, stop, progress, cancel)
    n = anchor.size
    margin = constraints.margin
    w = np.sqrt(constraints.grid.grid.weights / constraints.duration) / MARGIN_UNIT
    if not stability:
        w = np.zeros_like(w)
    root_pull = np.sqrt(pull)
    best = None  # (sum of squares, x, constraints there): trf returns its last iterate

    def residuals(x):
        nonlocal best
        e = constraints.evaluate(x)
        excess = np.clip(e["g"] + margin, 0.0, None)
        r = np.concatenate([w * excess, np.sqrt(np.clip(e["Pt"], 0.0, None) + PENALTY_FLOOR),
                            root_pull * (x - anchor)])
        value = float(r @ r)
        if best is None or value < best[0]:
            best = (value, np.array(x, dtype=float), e)
        return r

    def jacobian(x):
        if watch(x):
            raise _GoalReached()
        e = constraints.evaluate(x)
        active = (e["g"] + margin > 0.0)[:, None]
        root_p = np.sqrt(np.clip(e["Pt"], 0.0, None) + PENALTY_FLOOR)
        return np.vstack([np.where(active, w[:, None] * e["dg"], 0.0),
                          e["dPt"] / (2.0 * root_p[:, None]), root_pull * np.eye(n)])

    if n == 0 or (stop is not None and stop(x0)):
        return watch.report(x0, "nothing to do")
    try:
        result = least_squares(residuals, x0, jac=jacobian, method="trf",
                               max_nfev=int(max_evaluations), xtol=1e-10, ftol=1e-10,
                               gtol=1e-10)
    except _GoalReached:
        return watch.report(watch.x, watch.message)
    if best is None:
        return watch.report(np.asarray(result.x, dtype=float), str(result.message))
    return watch.report(best[1], str(result.message), best[2])


def run_projection(constraints: StabilityConstraints, anchor: np.ndarray, x0: np.ndarray, *,
                   max_iterations: int = 40, radius: float = PROJECTION_RADIUS, stop=None,
                   progress: ProgressCallback = no_progress,
                   cancel: CancelToken | None = None) -> StageReport:
    """Finish a stabilisation that Gauss-Newton left just short: the nearest coefficients
    to ``anchor`` (plus the penalties) with ``g_t + margin <= 0`` at every sample, by
    SLSQP from ``x0`` within a box of ``radius`` optimiser units.

    Near the stable set the linearised constraints are accurate, and SLSQP meets them
    all at once where Gauss-Newton on the squared excursions converges slowly (the
    samples change between active and inactive from step to step). The result is taken
    only where it is better (fewer samples out, or the largest excursion smaller).

    Raises
    ------
    Cancelled
    """
    anchor = np.asarray(anchor, dtype=float)
    x0 = np.asarray(x0, dtype=float)
    watch = _Iterates(constraints, "stability", max_iterations, x0, stop, progress, cancel)

    def objective(x):
        d = x - anchor
        return 0.5 * STABILITY_PULL * float(d @ d) + constraints.evaluate(x)["P"]

    def gradient(x):
        return STABILITY_PULL * (x - anchor) + constraints.evaluate(x)["dP"]

    def callback(intermediate_result):
        if watch(np.asarray(getattr(intermediate_result, "x", intermediate_result),
                            dtype=float)):
            raise StopIteration

    result = minimize(objective, x0, jac=gradient, method="SLSQP",
                      bounds=[(v - radius, v + radius) for v in x0],
                      constraints=[{"type": "ineq",
                                    "fun": lambda x: -(constraints.evaluate(x)["g"]
                                                       + constraints.margin),
                                    "jac": lambda x: -constraints.evaluate(x)["dg"]}],
                      callback=callback,
                      options={"maxiter": int(max_iterations), "ftol": 1e-10})
    x = watch.x if watch.x is not None else np.asarray(result.x, dtype=float)
    message = watch.message or str(result.message)
    end = constraints.evaluate(x) if np.all(np.isfinite(x)) else None
    if (end is None or not np.isfinite(end["P"])
            or np.max(end["g"] + constraints.margin)
            > np.max(watch.start["g"] + constraints.margin)
            or end["P"] > watch.start["P"] + 1e-3):
        return watch.report(x0, message + "; no improvement, the Gauss-Newton result kept",
                            watch.start)
    return watch.report(x, message)


class _Iterates:
    """What :func:`run_gauss_newton` and :func:`run_projection` do at each iterate and at
    the end: count and report it, stop on cancel, warm-start the closed-chain IK from it,
    end the stage once ``stop`` holds, and the stage's report.

    Calling it with an iterate returns True once ``stop`` holds there (then ``x`` and
    ``message`` say where and why); it raises :class:`Cancelled` when the token is set.
    """

    def __init__(self, constraints: StabilityConstraints, stage: str, total: int,
                 x0: np.ndarray, stop, progress: ProgressCallback,
                 cancel: CancelToken | None) -> None:
        self.began = time.perf_counter()
        self.constraints = constraints
        self.stage = stage
        self.total = total
        self.stop = stop
        self.progress = progress
        self.cancel = cancel or constraints.cancel
        self.iterations = 0
        self.message = ""
        self.x: np.ndarray | None = None
        self.start = constraints.evaluate(x0)
        constraints.accept(x0)
        self.evaluations0 = constraints.evaluations

    def __call__(self, x: np.ndarray) -> bool:
        self.iterations += 1
        self.progress(self.iterations, self.total, self.stage)
        if self.cancel.cancelled:
            raise Cancelled()
        self.constraints.accept(x)
        if self.stop is not None and self.stop(np.asarray(x, dtype=float)):
            self.message = "stopped: goal reached"
            self.x = np.array(x, dtype=float)
            return True
        return False

    def report(self, x: np.ndarray, message: str, end: dict | None = None) -> StageReport:
        """The stage's report, ending at ``x`` (``end``: the constraints there as the
        stage saw them, if known). The closed-chain IK's warm start is left at the state
        of ``x`` as the stage saw it: near a straight knee the IK's solution depends on
        where it starts, and the last iterate's (a step the stage did not take, or a
        projection that did not help) put the next stage on another solution (measured:
        a sample's ZMP 2 cm further out)."""
        end = self.constraints.evaluate(x) if end is None else end
        self.constraints.grid.set_guess(end["state"])
        return StageReport(self.stage, x, float(np.max(self.start["g"])),
                           float(np.max(end["g"])), self.iterations,
                           self.constraints.evaluations - self.evaluations0,
                           time.perf_counter() - self.began, message,
                           {"max_zmp_distance_m": float(np.max(end["g"])),
                            "penalty": end["P"]})


class _GoalReached(Exception):
    """Ends :func:`run_gauss_newton` once its goal holds."""


#: Fresh BFGS runs after a loss of precision, at most (:func:`run_with_restarts`).
RESTARTS = 4


def run_with_restarts(objective: Objective, x0: np.ndarray, *, max_iterations: int = 100,
                      restarts: int = RESTARTS, stall: float = STALL,
                      hess_inv0: np.ndarray | None = None, levenberg_marquardt: bool = False,
                      **options) -> StageReport:
    """:func:`run_stage`, started again from where BFGS lost precision; with
    ``levenberg_marquardt``, Levenberg-Marquardt first (:func:`run_least_squares`).

    scipy's BFGS ends with "precision loss" when its line search fails, which on these
    objectives means its inverse-Hessian estimate has gone stale, not that the point is
    a minimum: measured 2026-12-24 on the paper's child walking (PCSA a tenth), the
    criterion stage stopped at 0.113 of its start after 14 of 60 iterations; started
    again from there with the identity it went on to 0.044. The later runs start from
    the identity (``hess_inv0`` only for the first), share the iteration budget, and stop
    when a run gains less than ``stall`` of the stage's starting value.

    After Levenberg-Marquardt, BFGS starts from its end with its last Gauss-Newton
    Hessian (``hess_inv0`` is not used) and stalls on the stage's starting value, so that
    the stage still ends with BFGS's convergence test. Measured 2026-12-24 on the
    benchmark's squat (muscle action, one BLAS thread): BFGS alone took 45 iterations (49
    evaluations) to 0.2412 of the start, the row 12.4-14.5 s and J 1.706 after the
    stabilisation; Levenberg-Marquardt then BFGS 18 iterations (27 evaluations) to
    0.2389, the row 7.4-7.8 s, but J 2.296 after the stabilisation (which does not see
    the criterion; other stopping rules gave 0.2376-0.2388 and J 1.68-1.90).
    :func:`.synthesize.synthesize` takes it by default (``SynthesisSettings.
    levenberg_marquardt``; measured on the paper's experiments in docs/synthesis.md).

    Parameters
    ----------
    objective, x0, max_iterations, hess_inv0, options
        As :func:`run_stage`.
    restarts : int
        Fresh runs at most.
    stall : float
    levenberg_marquardt : bool
        Levenberg-Marquardt first where ``objective.least_squares`` gives residuals (at
        most half the iterations; see above).

    Returns
    -------
    StageReport
        The whole stage: iterations, evaluations and seconds summed, its message that of
        the last run.
    """
    first = None
    if levenberg_marquardt and hasattr(objective, "least_squares"):
        first = run_least_squares(objective, x0, max_iterations=max(max_iterations // 2, 1),
                                  stall=LEAST_SQUARES_STALL * stall / STALL,
                                  progress=options.get("progress", no_progress),
                                  cancel=options.get("cancel"))
    reference = None
    if first is not None:
        x0, hess_inv0, reference = first.x, first.extra["hess_inv"], first.value_start
    report = run_stage(objective, x0, max_iterations=max_iterations - _iterations(first),
                       hess_inv0=hess_inv0, stall=stall, stall_reference=reference, **options)
    if first is not None:
        report = _merged(first, report, report)
    left = max_iterations - report.iterations
    for _ in range(restarts):
        if "precision" not in report.message or left <= 0:
            break
        again = run_stage(objective, report.x, max_iterations=left, stall=stall,
                          stall_reference=reference, **options)
        left -= max(again.iterations, 1)
        gained = report.value_end - again.value_end
        report = _merged(report, again, again if gained > 0 else report)
        if gained < stall * abs(report.value_start):
            break
    return report


def _iterations(report: StageReport | None) -> int:
    return 0 if report is None else report.iterations


def _merged(first: StageReport, then: StageReport, best: StageReport) -> StageReport:
    """One report of two runs in turn, ending at ``best``'s point (one of the two)."""
    return StageReport(
        first.stage, best.x, first.value_start, min(first.value_end, then.value_end),
        first.iterations + then.iterations, first.evaluations + then.evaluations,
        first.seconds + then.seconds, then.message, best.parts, then.extra)


#: Levenberg-Marquardt's starting damping (times the diagonal of J'J), and its bound: a
#: damping above it means no step reduces the objective.
DAMPING = 1e-3
MAX_DAMPING = 1e10
#: Levenberg-Marquardt ends when a kept step gains less than this fraction of the
#: starting value (BFGS's stall rate: :data:`STALL` over :data:`STALL_ITERATIONS`).
LEAST_SQUARES_STALL = STALL / STALL_ITERATIONS


def _gram(J: np.ndarray) -> np.ndarray:
    """``J'J`` (n, n) of a tall ``J`` (R, n), by einsum rather than BLAS: OpenBLAS's
    threads on a busy two-core machine took 160 ms for J (5000, 72) against einsum's 25 ms
    (one thread: 4 ms; measured 2026-12-24)."""
    return np.einsum("ij,ik->jk", J, J)


def run_least_squares(objective: Objective, x0: np.ndarray, *, max_iterations: int = 30,
                      stall: float = LEAST_SQUARES_STALL, progress: ProgressCallback = no_progress,
                      cancel: CancelToken | None = None) -> StageReport | None:
    """Minimise ``f = |r|^2`` (:meth:`.objective.Objective.least_squares`) by
    Levenberg-Marquardt from ``x0``.

    Each step solves ``(J'J + lambda diag(J'J)) d = -J'r`` (Marquardt's scaling) and is
    kept where the objective falls, the damping then shrinking by Nielsen's rule
    (``max(1/3, 1 - (2 rho - 1)^3)`` for the ratio ``rho`` of the actual to the
    predicted fall), doubling (then quadrupling ...) after a failed step. Every trial
    is a full evaluation (value and Jacobian): most steps are kept. The run ends after
    ``max_iterations`` kept steps, when a kept step gains less than ``stall`` of the
    starting value, when its model predicts a fall below 1e-14 of the value, or when no
    step reduces it (damping above :data:`MAX_DAMPING`; at most ``2 max_iterations``
    trials).

    Returns
    -------
    StageReport or None
        None where the objective is not a sum of squares. Its ``extra`` holds
        ``hess_inv``, BFGS's starting inverse Hessian from the last ``2 J'J``
        (:func:`.objective.inverse_hessian`), and ``history``.

    Raises
    ------
    Cancelled
    """
    cancel = cancel or objective.cancel
    began = time.perf_counter()
    x = np.array(x0, dtype=float)
    evaluations0 = objective.evaluations
    start = objective.least_squares(x)
    if start is None or x.size == 0:
        return None
    objective.accept(x)
    ev, r, J = start
    f0 = ev.value
    g, H = J.T @ r, _gram(J)
    damping, grow = DAMPING, 2.0
    history, iterations, message = [f0], 0, "iteration limit reached"
    for _ in range(2 * max_iterations):
        if iterations >= max_iterations:
            break
        if cancel.cancelled:
            raise Cancelled()
        diag = np.maximum(np.diag(H), 1e-12 * max(float(np.max(np.diag(H))), 1e-300))
        step = -np.linalg.solve(H + damping * np.diag(diag), g)
        predicted = -(2.0 * g @ step + step @ H @ step)
        if predicted <= 1e-14 * abs(ev.value):
            message = "converged: the model predicts no gain"
            break
        trial = objective.least_squares(x + step)
        fall = ev.value - trial[0].value if np.isfinite(trial[0].value) else -np.inf
        rho = fall / predicted if predicted > 0 else -1.0
        if rho <= 1e-4:
            damping *= grow
            grow *= 2.0
            if damping > MAX_DAMPING:
                message = "converged: no step reduces the objective"
                break
            continue
        x = x + step
        ev, r, J = trial
        g, H = J.T @ r, _gram(J)
        objective.accept(x)
        iterations += 1
        history.append(ev.value)
        progress(iterations, max_iterations, objective.stage)
        damping *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
        grow = 2.0
        if fall < stall * abs(f0):
            message = "converged (no further progress)"
            break
    return StageReport(objective.stage, x, f0, ev.value, iterations,
                       objective.evaluations - evaluations0, time.perf_counter() - began,
                       "Levenberg-Marquardt: " + message, ev.parts,
                       {"hess_inv": inverse_hessian(2.0 * H, ev.gradient), "history": history})
