"""Motion synthesis between two postures: the whole method (paper, sections 3.3-5).

:func:`synthesize` takes the boundary conditions (:mod:`.boundary`) and

1. splits the motion into support phases and finds each foot's closed chain
   (:mod:`.phases`);
2. stabilises a boundary posture whose ZMP lies outside its support area (section 4.2,
   :func:`.stabilise.stabilise_posture`);
3. lays out the independent coordinates' trajectories (:mod:`.layout`, :mod:`.trajectory`)
   on a grid of time samples with the contact events among them;
4. starts from the quintics (or from a captured motion, :mod:`.initial`), first making the
   motion feasible where it is not (legs that cannot reach, a foot through the floor), in
   two ways, the start the criterion stage values lower kept (:func:`_feasible_start`);
5. minimises the criterion (:mod:`.optimise`): where it is a sum of squares, first by
   Levenberg-Marquardt on its residuals, then by BFGS from a Gauss-Newton estimate of the
   inverse Hessian (BFGS alone, as the paper, with ``levenberg_marquardt=False``);
6. stabilises the optimal motion by minimising the integral of the stability value
   (section 4.3, by Gauss-Newton, :func:`.optimise.run_gauss_newton`) until the ZMP is
   inside the support area at every sample, and at every output time (the capture's
   frames: those where it is not join the samples and S is minimised again);
7. analyses the result on the output times (:mod:`.result`).
"""

from __future__ import annotations

import numbers
import time
from dataclasses import asdict, dataclass, replace

import numpy as np

from ..errors import DataMismatchError
from ..model import BodyModel
from ..progress import CancelToken, ProgressCallback, no_progress
from .boundary import BoundaryConditions, contact_from_postures
from .criteria import CRITERIA, DEFAULT_CRITERION, SampleModel
from .initial import fit_to_motion
from .layout import build_layout, sample_times
from .objective import Objective, StabilityConstraints
from .optimise import StageReport, run_gauss_newton, run_projection, run_stage, run_with_restarts
from .phases import foot_chains, free_coordinates, support_phases, trunk_coordinates
from .result import SynthesisResult, analyse_motion
from .stabilise import stabilise_posture, zmp_distances
from .state import EvalGrid, MotionEvaluator

__all__ = ["REFINEMENTS", "SynthesisSettings", "synthesize"]

#: Penalties (per unit time, :mod:`.criteria`) below which a motion counts as feasible.
FEASIBLE_PENALTY = 1e-6
#: A smooth excursion beyond the margin below this counts as removed, m.
REACHED_TOLERANCE = 2e-3
#: Times the stabilisation's grid is refined with the output times where the ZMP is out.
#: A round stops as soon as the ZMP is inside at its samples, so a frame beside one may
#: still be out by a fraction of a millimetre: the sample walk's 2.35-2.75 s needed four.
REFINEMENTS = 4


@dataclass(frozen=True)
class SynthesisSettings:
    """What the user chose.

    Attributes
    ----------
    criterion : str
        ``"muscle-action"`` (default), ``"torque"``, ``"torque-change"`` or
        ``"muscle-work"``.
    harmonics : int
        M, harmonics of every trajectory.
    samples : int
        Time samples of the optimiser's grid (the contact events are added). The default
        is the command's and the app's, 21 (26 until 2026-12-25, ninth session, which only
        callers of this class and the benchmark took).
    stabilise : bool
        Stabilise the boundary postures and the motion (sections 4.2, 4.3).
    margin : float
        How far inside the support area the stabilisation puts the ZMP, m.
    max_iterations : int
        BFGS iterations of the criterion stage (the others get half as many each).
    gtol : float
        BFGS gradient tolerance (objectives normalised to about 1).
    initial : {"auto", "quintic", "motion"}
        Start from the quintics, or from the captured motion between the two frames
        (needs ``reference``), or (``"auto"``) from whichever of the two the criterion
        stage values lower (the quintics without ``reference``): the objective has local
        minima, and the captured motion is often nearer a good one (on the sample walk the
        optimum from the quintics cost 1.8 times the captured motion).
    frozen : tuple of str, optional
        Coordinates whose trajectories keep the quintic (no Fourier part). Default: the
        arms and head (every free coordinate that is not the pelvis's, a leg's or the
        trunk's): the paper's method and results concern the legs and the trunk, and each
        coordinate left free costs the optimiser; ``()`` frees them all.
    gauss_newton : bool
        Start BFGS from the Gauss-Newton inverse Hessian (the criteria that are sums of
        squares); else from the identity.
    levenberg_marquardt : bool
        Start the criterion stage with Levenberg-Marquardt on the criterion's residuals
        (:func:`.optimise.run_least_squares`, the criteria that are sums of squares), BFGS
        finishing from where it ends; else BFGS alone, as the paper. Measured 2026-12-24
        (M = 3): the benchmark's 0.5 s squat rise under minimum muscle action in 35
        evaluations instead of 55 (7.4-12 s against 12.5-16 s here), the adult gait's
        criterion 89 against 206 (the pelvis 4.4 instead of 5.4 cm RMS from the
        captured), the kick's 0.57 against 0.78; the squat's criterion after the
        stabilisation 2.30 against 1.71, the child's 13633 against 11456.
    boundary_accelerations : {"free", "given"}
        The paper's trajectories meet the boundary positions and velocities; "free" leaves
        the accelerations at the two ends to the optimiser (unknowns of every coordinate
        not frozen), "given" holds them at the boundary states' (the capture's filtered
        accelerations, or zero for postures at rest).
    stability_evaluations : int
        Residual evaluations of each Gauss-Newton round of the motion's stabilisation at
        most (a round ends sooner once the ZMP is inside). 120 since 2026-12-25: the
        kick-like test motion of ``tests/test_synthesis_stability.py`` needed 113 to put
        the ZMP inside 8 ms after its foot-off; with 60 it stopped 3 mm short there, and
        the fallback to BFGS alone (the whole criterion stage again) took 53 s where the
        longer round took 29 s.
    balance_weight : float
        Weight of the stability term in the criterion stage (:mod:`.objective`). The paper
        optimises the criterion alone and stabilises afterwards (0); from an optimum far
        out of balance, local changes often cannot restore it (measured on the kick: the
        ZMP 20-30 cm outside the support foot), so by default the criterion stage already
        prefers balanced motions (0.1: a 1 cm excursion at every sample costs a tenth of
        the starting criterion).
    floor_limits : bool
        Under the muscle criteria, share the ground reaction between two feet down within
        the floor's limits (:mod:`.floor`: every sole point pushes, none pulls; a foot
        unloads before its foot-off and loads after its strike) instead of the paper's
        fractions plus an internal wrench priced per unit (False). The default since
        2026-12-25 (ninth session; ``docs/synthesis.md``, "The leaving foot unloads"):
        the adult gait's pelvis rises in single support, the child's is arched and sways
        more than the adult's, and the kick's capture point is over the support foot at
        lift-off.
    """

    criterion: str = DEFAULT_CRITERION
    harmonics: int = 3
    samples: int = 21
    stabilise: bool = True
    margin: float = 0.005
    max_iterations: int = 60
    gtol: float = 1e-4
    initial: str = "auto"
    frozen: tuple[str, ...] | None = None
    gauss_newton: bool = True
    levenberg_marquardt: bool = True
    balance_weight: float = 0.1
    boundary_accelerations: str = "free"
    stability_evaluations: int = 120
    floor_limits: bool = True

    def __post_init__(self) -> None:
        """Refuse settings the synthesis cannot run with, naming the setting (a float
        for a count failed deep inside the basis with a TypeError)."""
        counts = {"harmonics": 0, "samples": 2, "max_iterations": 1,
                  "stability_evaluations": 1}
        for name, least in counts.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Integral) \
                    or value < least:
                raise DataMismatchError(f"must be a whole number of at least {least}, not "
                                        f"{value!r} (a synthesis setting)", item=name)
        for name in ("margin", "balance_weight", "gtol"):
            value = getattr(self, name)
            if not isinstance(value, numbers.Real) or not np.isfinite(value) or value < 0:
                raise DataMismatchError(f"must be a finite number of 0 or more, not "
                                        f"{value!r} (a synthesis setting)", item=name)
        for name in ("stabilise", "gauss_newton", "levenberg_marquardt", "floor_limits"):
            value = getattr(self, name)
            if not isinstance(value, (bool, np.bool_)):  # "no" would read as True
                raise DataMismatchError(f"must be True or False, not {value!r} (a synthesis "
                                        "setting)", item=name)
        if self.criterion not in CRITERIA:
            raise DataMismatchError(f"unknown criterion {self.criterion!r} (one of "
                                    f"{', '.join(CRITERIA)})", item="criterion")


def _frozen(model: BodyModel, settings: SynthesisSettings, chains) -> tuple[int, ...]:
    if settings.frozen is not None:
        names = model.coordinate_names
        unknown = [n for n in settings.frozen if n not in names]
        if unknown:
            raise DataMismatchError(f"no coordinate named {', '.join(unknown)}",
                                    item=unknown[0])
        return tuple(names.index(n) for n in settings.frozen)
    keep = set(trunk_coordinates(model, chains)) | {c for ch in chains for c in ch.chain}
    return tuple(c for c in free_coordinates(model) if c not in keep)


def _grid_like(evaluator: MotionEvaluator, grid, times: np.ndarray):
    """An evaluation grid at ``times``, its IK guess interpolated from ``grid``'s."""
    out = evaluator.grid(times)
    out.guess = np.array([np.interp(out.times, grid.times, grid.guess[:, j])
                          for j in range(grid.guess.shape[1])]).T
    return out


def _stabilise_motion(evaluator, samples, grid, out_grid, x_opt, stages, margin,
                      max_evaluations, progress, cancel) -> np.ndarray:
    """Minimise S from the optimum on the optimiser's grid, then check the exact support
    polygon at the grid's samples and at the output times.

    Where the ZMP is still out -- at output times between the grid's samples (as just
    after a foot-off, where the ZMP has to be over the stance foot at once), or where the
    smooth polygon the optimiser sees (:func:`.support.smooth_signed_distance`) is larger
    than the exact one, as along the long edges of a double-support polygon -- those times
    join the grid, their margin raised by how much further out the exact polygon puts the
    ZMP than the smooth one, and S is minimised again (at most :data:`REFINEMENTS` times,
    and only while the optimiser removed the excursions it saw: where it could not, more
    samples will not help). A time the optimiser did not see keeps the plain margin where
    the two distances agree: raising it by the whole excursion, as before, asked the ZMP
    13 cm out 5 ms after the sample walk's foot-off to go 14 cm inside the stance foot,
    which no motion can, and that frame stayed out."""
    scale = evaluator.layout.scale

    def check(g, xx, state=None):
        """Inside (T,), exact distance (T,) and smooth distance (T,) on ``g`` at ``xx``;
        ``state`` where the constraints already solved it."""
        if state is None:
            state, _ = evaluator.evaluate(g, scale * xx)
        return zmp_distances(samples, state.q, state.qd, state.qdd, g.targets.contact,
                             samples.capacity(g.times, g.targets.contact))

    def key(t: float) -> float:
        return round(float(t), 9)

    x = x_opt
    g = grid
    margins: dict[float, float] = {}  # time -> margin there where raised, m
    best = None  # ((frames out, largest excursion), x): a round may make things worse
    for _ in range(REFINEMENTS + 1):
        reached = None
        if not check(g, x)[0].all():
            constraints = StabilityConstraints(
                evaluator, samples, g, margin=np.array([margins.get(key(t), margin)
                                                        for t in g.times]), cancel=cancel)

            def inside(xx, g=g, constraints=constraints) -> bool:
                # the state the constraints solved at ``xx`` (cached), not a new analysis
                return bool(check(g, xx, constraints.evaluate(xx)["state"])[0].all())

            # the paper: S minimised from the optimum (Gauss-Newton on its excursions)
            report = run_gauss_newton(constraints, x_opt, x0=x,
                                      max_evaluations=max_evaluations, stop=inside,
                                      progress=progress, cancel=cancel)
            stages.append(report)
            x = report.x
            if not inside(x):  # then the constraints met at once, from near the set
                report = run_projection(constraints, x_opt, x, stop=inside,
                                        progress=progress, cancel=cancel)
                stages.append(report)
                x = report.x
            excursion = constraints.evaluate(x)["g"] + constraints.margin
            reached = bool(np.max(excursion) <= REACHED_TOLERANCE) or inside(x)
        on_grid = check(g, x)
        out = check(out_grid, x)
        score = (int((~out[0]).sum()), float(np.max(out[1], initial=0.0)))
        if best is None or score < best[0]:
            best = (score, x)
        if on_grid[0].all() and out[0].all():
            break
        if reached is False:
            break  # the smooth excursions were not removed: more samples will not help
        for (ins, distance, smooth), times in ((on_grid, g.times), (out, out_grid.times)):
            for t, d, s in zip(times[~ins], distance[~ins], smooth[~ins], strict=True):
                if np.isfinite(d):
                    margins[key(t)] = max(margins.get(key(t), margin),
                                          margin + max(float(d - s), 0.0))
        g = _grid_like(evaluator, g, np.union1d(g.times, out_grid.times[~out[0]]))
    return best[1]


def synthesize(model: BodyModel, boundary: BoundaryConditions,
               settings: SynthesisSettings | None = None, *,
               reference: tuple[np.ndarray, np.ndarray] | None = None,
               output_times: np.ndarray | None = None, landing=None,
               progress: ProgressCallback = no_progress,
               cancel: CancelToken | None = None) -> SynthesisResult:
    """Synthesise the optimal motion between two boundary states.

    Parameters
    ----------
    model : BodyModel
    boundary : BoundaryConditions
    settings : SynthesisSettings, optional
    reference : (times (N,), q (N, n)), optional
        The captured motion (for ``initial="motion"`` or ``"auto"``).
    output_times : ndarray, optional
        Times to analyse the result at (default: the optimiser's grid); the capture's
        frames between the two chosen ones, so that it shares the capture's time base.
    landing : dict, optional
        Contact-body poses for stances inside the motion.
    progress : callable
        ``progress(done, total, stage)``.
    cancel : CancelToken, optional

    Returns
    -------
    SynthesisResult

    Raises
    ------
    DataMismatchError, ModelError
        Inconsistent inputs.
    Cancelled
    """
    settings = settings or SynthesisSettings()
    cancel = cancel or CancelToken()
    began = time.perf_counter()
    prepared = _prepare(model, boundary, settings, reference=reference, landing=landing,
                        progress=progress, cancel=cancel)
    result = _optimise(prepared, settings, output_times, began, progress, cancel)
    if result.motion.stability.inside.all() or not settings.levenberg_marquardt:
        return result
    # Levenberg-Marquardt's optimum could not be stabilised: BFGS alone from the same
    # feasible start, and the better of the two (fewer frames out, then the lower criterion)
    plain = _optimise(prepared, replace(settings, levenberg_marquardt=False), output_times,
                      began, progress, cancel)

    def score(r):
        return (int((~r.motion.stability.inside).sum()), r.criterion_value)

    best = min((result, plain), key=score)
    note = ("the ZMP left the support area after Levenberg-Marquardt's optimum was "
            f"stabilised ({score(result)[0]} frames); BFGS alone gave {score(plain)[0]}"
            f"{': taken' if best is plain else ''}")
    return replace(best, seconds=time.perf_counter() - began,
                   warnings=tuple(best.warnings) + (note,))


@dataclass
class _Prepared:
    """What the criterion stage starts from: the stabilised boundary, the phases and
    chains, the evaluator and its grid, and the feasible starting coefficients (with the
    grid's IK warm start there, so that another optimiser starts from the same state)."""

    model: BodyModel
    boundary: BoundaryConditions
    samples: SampleModel
    phases: tuple
    adjustments: list
    warnings: list[str]
    evaluator: MotionEvaluator
    grid: EvalGrid
    x: np.ndarray
    guess: np.ndarray
    stages: list[StageReport]


def sample_model(model: BodyModel, boundary: BoundaryConditions, chains,
                 criterion: str, floor_limits: bool = False,
                 phases: tuple | None = None) -> SampleModel:
    """The model of every time sample the synthesis prices (:class:`.criteria.SampleModel`)
    for these boundary conditions and the feet's closed chains
    (:func:`.phases.foot_chains`), double support within the floor's limits with
    ``floor_limits`` (:attr:`SynthesisSettings.floor_limits`), its feet's capacity ramped
    to the events of ``phases`` (:func:`.phases.support_phases`)."""
    lowest = contact_from_postures(model, boundary.feet, boundary.start.q,
                                   boundary.end.q)[2]
    return SampleModel(model, boundary.feet, boundary.floor, criterion,
                       q_reference=boundary.start.q,
                       contact_bodies=tuple(c.contact_body for c in chains),
                       boundary_postures=(boundary.start.q, boundary.end.q),
                       penalty_floor=lowest, floor_limits=floor_limits, phases=phases)


def _prepare(model: BodyModel, boundary: BoundaryConditions, settings: SynthesisSettings, *,
             reference, landing, progress: ProgressCallback,
             cancel: CancelToken) -> _Prepared:
    """Steps 1-4 of the module docstring: phases and chains, the boundary postures'
    stabilisation, the layout, the start and its feasibility."""
    warnings: list[str] = []
    feet = boundary.feet
    names = boundary.foot_names
    chains, chain_notes = foot_chains(model, feet, boundary.start.q)
    boundary = replace(boundary, notes=tuple(boundary.notes) + tuple(chain_notes))
    phases = support_phases(boundary.start.time, boundary.end.time, names,
                            boundary.initial_contact, boundary.events)
    samples = sample_model(model, boundary, chains, settings.criterion,
                           settings.floor_limits, phases)

    # boundary postures (section 4.2)
    adjustments = []
    if settings.stabilise:
        progress(0, 1, "boundary postures")
        start_adj = stabilise_posture(samples, chains, boundary.start, phases[0].contact,
                                      "start", margin=settings.margin)
        end_adj = stabilise_posture(samples, chains, boundary.end, phases[-1].contact,
                                    "end", margin=settings.margin)
        adjustments = [start_adj, end_adj]
        boundary = replace(boundary, start=start_adj.state, end=end_adj.state)
        for a in adjustments:
            if a.needed and a.distance_after > 0:
                warnings.append(f"the {a.which} posture's ZMP is still {a.distance_after:.3f} m "
                                "outside the support area after stabilisation")
    cancel.check()

    if settings.boundary_accelerations not in ("free", "given"):
        raise ValueError("boundary_accelerations must be 'free' or 'given', not "
                         f"{settings.boundary_accelerations!r}")
    layout = build_layout(model, chains, phases, settings.harmonics,
                          _frozen(model, settings, chains),
                          free_accelerations=settings.boundary_accelerations == "free")
    evaluator = MotionEvaluator(layout, boundary, landing)
    grid = evaluator.grid(sample_times(boundary.start.time, boundary.end.time,
                                       settings.samples, layout.switch_times))
    x = np.zeros(layout.n_unknowns)
    if settings.initial not in ("auto", "quintic", "motion"):
        raise ValueError(f"initial must be 'auto', 'quintic' or 'motion', not "
                         f"{settings.initial!r}")
    if settings.initial == "motion" and reference is None:
        raise DataMismatchError("initial='motion' needs the captured motion")
    probe = None  # the criterion stage's objective, made where starts are compared
    if settings.initial != "quintic" and reference is not None:
        fitted = fit_to_motion(evaluator, *reference)
        if settings.initial == "motion":
            x = fitted
        else:  # the better start of the two, by the criterion stage's own objective
            probe = _criterion_probe(evaluator, samples, grid, settings, cancel)
            a, b = probe.evaluate(x, gradient=False), probe.evaluate(fitted, gradient=False)
            # a start the legs cannot follow (a captured motion carried onto another body)
            # is not taken: the criterion is only compared between feasible motions
            if (b.parts["penalty"] <= max(a.parts["penalty"], FEASIBLE_PENALTY)
                    and b.value < a.value):
                x = fitted
    stages: list[StageReport] = []
    feasible = StabilityConstraints(evaluator, samples, grid, margin=settings.margin,
                                    cancel=cancel)
    if feasible.evaluate(x)["P"] > FEASIBLE_PENALTY:
        x = _feasible_start(evaluator, samples, grid, feasible, x, settings, stages,
                            progress, cancel, probe=probe)
    return _Prepared(model=model, boundary=boundary, samples=samples, phases=phases,
                     adjustments=adjustments, warnings=warnings, evaluator=evaluator,
                     grid=grid, x=x, guess=grid.guess.copy(), stages=stages)


def _criterion_probe(evaluator: MotionEvaluator, samples: SampleModel, grid: EvalGrid,
                     settings: SynthesisSettings, cancel: CancelToken) -> Objective:
    """The criterion stage's objective for comparing starts (its ``J_ref`` the quintics'
    criterion, computed once, when it is made)."""
    return Objective(evaluator, samples, grid, stage="criterion", cancel=cancel,
                     margin=settings.margin,
                     balance_weight=settings.balance_weight if settings.stabilise else 0.0)


def _feasible_start(evaluator: MotionEvaluator, samples: SampleModel, grid: EvalGrid,
                    feasible: StabilityConstraints, x: np.ndarray,
                    settings: SynthesisSettings, stages: list[StageReport],
                    progress: ProgressCallback, cancel: CancelToken, *,
                    probe: Objective | None = None) -> np.ndarray:
    """A start with the penalties removed, from an infeasible ``x`` (legs that cannot
    reach, a foot through the floor): the better of two ways, by the criterion stage's
    own objective there (``probe``, :func:`_criterion_probe`, if one was made already),
    with the grid's IK warm start left at the one taken.

    - BFGS on the penalties, then Gauss-Newton from where it stalls (the closed-chain
      penalty has kinks where a leg straightens, which either can stall on);
    - Gauss-Newton first (the least change of the coefficients that removes the
      penalties), then the first way from where it stops if penalties are left. (Gauss-
      Newton again instead of BFGS there, which takes no or few steps, ended the adult's
      walk at J 249 instead of 14.4: where the stages end is sensitive to small changes
      of the path, as the closed chain's IK depends on its warm start.)

    Which one starts the criterion stage nearer a good optimum differs from motion to
    motion: measured 2026-12-25 (``examples/gait.py``, before the internal wrench's units
    were doubled), the adult's walk from the first way ends at J 88.9 and from the second
    at J 14.4 (their starts value 863 and 301), the child's at 722 and 1020 (3431 and
    3797). Both ways' stages are reported.
    """
    side = max(settings.max_iterations // 2, 10)
    if probe is None:
        probe = _criterion_probe(evaluator, samples, grid, settings, cancel)
    guess0 = grid.guess.copy()

    def done(xx) -> bool:
        return feasible.evaluate(xx)["P"] < FEASIBLE_PENALTY

    def bfgs_then_gauss_newton(x0: np.ndarray) -> np.ndarray:
        bfgs = Objective(evaluator, samples, grid, stage="feasibility", anchor=x0.copy(),
                         cancel=cancel)
        report = run_stage(bfgs, x0, max_iterations=side, gtol=settings.gtol,
                           stop=lambda e: e.parts["penalty"] < FEASIBLE_PENALTY,
                           progress=progress, cancel=cancel)
        stages.append(report)
        if report.parts["penalty"] > FEASIBLE_PENALTY:
            again = run_gauss_newton(feasible, x0, x0=report.x, stability=False,
                                     max_evaluations=2 * side, stop=done,
                                     progress=progress, cancel=cancel)
            stages.append(again)
            if again.parts["penalty"] < report.parts["penalty"]:
                report = again
        return report.x

    def gauss_newton_first(x0: np.ndarray) -> np.ndarray:
        first = run_gauss_newton(feasible, x0, x0=x0, stability=False,
                                 max_evaluations=2 * side, stop=done, progress=progress,
                                 cancel=cancel)
        stages.append(first)
        if first.parts["penalty"] <= FEASIBLE_PENALTY:
            return first.x
        return bfgs_then_gauss_newton(first.x)

    candidates = []
    for way in (bfgs_then_gauss_newton, gauss_newton_first):
        grid.guess = guess0.copy()
        feasible.reset()
        xx = way(x)
        probe.reset()
        candidates.append((probe.evaluate(xx, gradient=False).value, xx, grid.guess.copy()))
    _, x, grid.guess = min(candidates, key=lambda c: c[0])
    return x


def _optimise(prepared: _Prepared, settings: SynthesisSettings, output_times, began: float,
              progress: ProgressCallback, cancel: CancelToken) -> SynthesisResult:
    """Steps 5-7 of the module docstring with the settings' optimiser, from the prepared
    start (its grid's warm start restored first, so that each call starts alike)."""
    model, samples, evaluator, grid = (prepared.model, prepared.samples,
                                       prepared.evaluator, prepared.grid)
    layout = evaluator.layout
    grid.guess = prepared.guess.copy()
    warnings = list(prepared.warnings)
    stages = list(prepared.stages)
    x = prepared.x.copy()
    # the criterion
    crit = Objective(evaluator, samples, grid, stage="criterion", cancel=cancel,
                     reference=1.0, margin=settings.margin,
                     balance_weight=settings.balance_weight if settings.stabilise else 0.0)
    crit.reference = max(crit.evaluate(x, gradient=False).parts["criterion"], 1e-12)
    crit.reset()
    h0 = crit.gauss_newton_inverse(x) if settings.gauss_newton else None
    report = run_with_restarts(crit, x, max_iterations=settings.max_iterations,
                               gtol=settings.gtol, progress=progress, cancel=cancel,
                               hess_inv0=h0, levenberg_marquardt=settings.levenberg_marquardt)
    stages.append(report)
    x = report.x
    x_opt = x.copy()
    criterion_value = report.parts.get("criterion", np.nan)

    # stability (section 4.3): on the grid, then at the output times too
    times = grid.times if output_times is None else np.asarray(output_times, dtype=float)
    out_grid = _grid_like(evaluator, grid, times)

    def analysis(g, xx, muscles: bool = False):
        state, _ = evaluator.evaluate(g, layout.scale * xx)
        return analyse_motion(model, samples, g.times, state.q, state.qd, state.qdd,
                              g.targets.contact, muscles=muscles, residual=state.residual)

    before = analysis(grid, x_opt)
    S_before = before.S
    if settings.stabilise:
        x = _stabilise_motion(evaluator, samples, grid, out_grid, x_opt, stages,
                              settings.margin, settings.stability_evaluations, progress,
                              cancel)
        after = analysis(grid, x)
        crit.reset()  # evaluated from the IK solution of ``after``, not a cached one
        criterion_value = crit.evaluate(x, gradient=False).parts["criterion"]
    else:
        after = before

    # the result on the output times
    motion = analysis(out_grid, x, muscles=True)
    if not motion.stability.inside.all():
        warnings.append(f"the ZMP leaves the support area at "
                        f"{int((~motion.stability.inside).sum())} of {times.size} frames")
    result = SynthesisResult(
        model=model, criterion=settings.criterion, motion=motion, boundary=prepared.boundary,
        phases=prepared.phases, adjustments=tuple(prepared.adjustments), stages=stages,
        criterion_value=float(criterion_value), S_before=float(S_before),
        S_after=float(after.S), seconds=time.perf_counter() - began,
        coefficients=layout.scale * x,
        settings={**asdict(settings), "unknowns": layout.n_unknowns,
                  "grid_samples": int(grid.times.size),
                  "frozen": [model.coordinates[c].name for c in layout.frozen]},
        warnings=tuple(warnings), grid_motion=after)
    progress(1, 1, "done")
    return result
