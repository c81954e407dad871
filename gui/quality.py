"""How good is an analysis? Checks graded green / amber / red against published guidance.

Thresholds (green below the limit; amber up to twice the limit, the app's own choice of
a warning band; red beyond):

- Marker errors: "Is the maximum marker error less than 4 cm? Is the RMS error less
  than ~2 cm?" (OpenSim documentation, *Simulation with OpenSim - Best Practices*,
  checklist for inverse kinematics).
- Residual force and moment at the pelvis: peak residual force under 5 % of the peak
  net external force, peak residual moment under 1 % of the centre of mass height times
  that force (Hicks, Uchida, Seth, Rajagopal & Delp 2015, "Is my model good enough?
  Best practices for verification and validation of musculoskeletal models and
  simulations of movement", J. Biomech. Eng. 137: 020905, their table of residual
  thresholds). Without measured ground reactions the net external force is the body
  weight. The moment is taken about the root body's origin (the pelvis; OpenSim's
  inverse dynamics reports its pelvis moments there), not the lab's origin, where a
  small residual force would give a moment growing with the distance walked. Frames
  within one period of the low-pass cut-off (1/fc) of the analysed range's ends are not
  graded: the filter's end padding (OpenSim's) corrupts the accelerations there whatever
  the data (the note gives their peak).
- Reserve actuators: "Are the peak reserve actuator torques less than 10 % of the
  corresponding peak joint torques?" (the same OpenSim checklist, for static
  optimisation).
- Muscle forces: frames where muscles and actuators could not produce the joint
  torques (red), or where the optimiser did not converge (amber).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from musclemotion.core.pipeline import AnalysisResult, residual_about_root

GREEN, AMBER, RED, INFO = "green", "amber", "red", "info"

MARKER_RMS_LIMIT_M = 0.02
MARKER_MAX_LIMIT_M = 0.04
RESIDUAL_FORCE_FRACTION = 0.05
RESIDUAL_MOMENT_FRACTION = 0.01
RESERVE_FRACTION = 0.10
#: Amber band: up to this many times the limit.
AMBER_FACTOR = 2.0

OPENSIM_BEST_PRACTICES = "OpenSim, Simulation with OpenSim - Best Practices"
HICKS_2015 = "Hicks et al. 2015, J. Biomech. Eng. 137: 020905"
STANDARD_GRAVITY = 9.80665


@dataclass(frozen=True)
class Check:
    """One graded number.

    Attributes
    ----------
    name : str
    value : str
        The number with its unit, as shown.
    limit : str
        What it is compared with.
    grade : {"green", "amber", "red", "info"}
    source : str
        Where the limit comes from.
    note : str
        More detail (frames, worst marker...).
    """

    name: str
    value: str
    limit: str
    grade: str
    source: str = ""
    note: str = ""


def grade(value: float, limit: float) -> str:
    """Green below ``limit``, amber up to ``AMBER_FACTOR`` times it, red beyond."""
    if not np.isfinite(value):
        return INFO
    if value < limit:
        return GREEN
    return AMBER if value < AMBER_FACTOR * limit else RED


def worst(grades) -> str:
    """The worst of several grades (info counts as green)."""
    order = {INFO: 0, GREEN: 0, AMBER: 1, RED: 2}
    return max(grades, key=lambda g: order[g], default=INFO)


def quality_checks(result: AnalysisResult, body_weight_n: float | None = None) -> list[Check]:
    """Every check that applies to ``result``; see the module docstring."""
    checks = marker_checks(result) + residual_checks(result, body_weight_n)
    checks += muscle_checks(result)
    return checks


def marker_checks(result: AnalysisResult) -> list[Check]:
    ik = result.ik
    rms = ik.rms_error[np.isfinite(ik.rms_error)]
    big = ik.max_error[np.isfinite(ik.max_error)]
    if not rms.size:
        return [Check("Marker errors", "no marker seen", "", RED, OPENSIM_BEST_PRACTICES)]
    worst_rms = float(rms.max())
    frame = int(np.nanargmax(ik.max_error))
    over = int(np.count_nonzero(ik.rms_error > MARKER_RMS_LIMIT_M))
    out = [Check("Marker RMS", f"{100 * worst_rms:.1f} cm",
                 f"< {100 * MARKER_RMS_LIMIT_M:.0f} cm", grade(worst_rms, MARKER_RMS_LIMIT_M),
                 OPENSIM_BEST_PRACTICES,
                 f"the largest frame's; mean {100 * float(rms.mean()):.1f} cm; {over} of "
                 f"{ik.n_frames} frames at or above the limit"),
           Check("Max marker error", f"{100 * float(big.max()):.1f} cm",
                 f"< {100 * MARKER_MAX_LIMIT_M:.0f} cm", grade(float(big.max()),
                                                             MARKER_MAX_LIMIT_M),
                 OPENSIM_BEST_PRACTICES,
                 f"{ik.worst_marker[frame]} at {ik.times[frame]:.2f} s")]
    bad = int(np.count_nonzero(~ik.converged))
    if bad:
        out.append(Check("Inverse kinematics", f"{bad} unconverged", "none",
                         AMBER, "", "those frames keep the best pose found"))
    return out


def _up(result: AnalysisResult) -> np.ndarray:
    g = np.asarray(result.model.gravity, float)
    norm = np.linalg.norm(g)
    return -g / norm if norm > 0 else np.array([0.0, 1.0, 0.0])


def peak_external_force(result: AnalysisResult, body_weight_n: float | None = None) -> float:
    """Peak magnitude of the measured net external force, N; the body weight where no
    reaction was measured (``body_weight_n``, else model mass times g)."""
    measured = np.linalg.norm(result.ground.measured[:, 3:], axis=1)
    if result.ground.source in ("external_loads", "force_plates") and np.nanmax(
            measured, initial=0.0) > 0:
        return float(np.nanmax(measured))
    return float(body_weight_n or result.model.mass * STANDARD_GRAVITY)


def unsupported_fraction(result: AnalysisResult, body_weight_n: float | None = None) -> float:
    """Share of the frames in which the measured vertical reaction is under half the
    body weight (``body_weight_n``, else model mass times g)."""
    weight = float(body_weight_n or result.model.mass * STANDARD_GRAVITY)
    vertical = result.ground.measured[:, 3:] @ _up(result)
    return float(np.mean(vertical < 0.5 * weight)) if vertical.size else 0.0


def com_height(result: AnalysisResult) -> float:
    """Mean height of the whole-body centre of mass above the floor, m."""
    from musclemotion.core.kinematics import center_of_mass

    com = center_of_mass(result.model, result.kinematics.q)
    return float(np.mean(com @ _up(result)) - result.balance.ground_height)


def graded_frames(result: AnalysisResult) -> np.ndarray:
    """Frames the residual checks grade, (T,) bool: all but those within 1/fc of either
    end of the analysed range when the coordinates were low-pass filtered at fc (its end
    effects), unless that would leave fewer than half of the frames."""
    t = np.asarray(result.times, dtype=float)
    keep = np.ones(t.shape, dtype=bool)
    fc = getattr(result.kinematics, "lowpass_hz", None)
    if fc and t.size:
        inner = (t >= t[0] + 1.0 / fc) & (t <= t[-1] - 1.0 / fc)
        if 2 * np.count_nonzero(inner) >= t.size:
            keep = inner
    return keep


def residual_checks(result: AnalysisResult, body_weight_n: float | None = None) -> list[Check]:
    residual = residual_about_root(result)
    keep = graded_frames(result)
    if not keep.any():
        return []
    times = result.times[keep]
    force = np.linalg.norm(residual[keep, 3:], axis=1)
    moment = np.linalg.norm(residual[keep, :3], axis=1)
    ends = ""
    if not keep.all():
        edge = float(np.nanmax(np.linalg.norm(residual[~keep, 3:], axis=1)))
        ends = (f" from {times[0]:.2f} to {times[-1]:.2f} s (the first and last "
                f"{1.0 / result.kinematics.lowpass_hz:.2f} s, a period of the low-pass "
                f"cut-off, carry its end effects: peak force there {edge:.0f} N)")
    external = peak_external_force(result, body_weight_n)
    measured = result.ground.source in ("external_loads", "force_plates")
    what = "peak measured external force" if measured else "body weight (no force plates)"
    force_limit = RESIDUAL_FORCE_FRACTION * external
    peak_force = float(np.nanmax(force))
    note = f"at {times[int(np.nanargmax(force))]:.2f} s"
    unsupported = unsupported_fraction(result, body_weight_n) if measured else 0.0
    if unsupported > 0.05:
        note += (f"; in {100 * unsupported:.0f} % of the frames the plates carry less than "
                 "half the body weight (a foot off the plates?): the residual carries the "
                 "rest. Analyse a time range with the feet on the plates")
    note = (f"the peak over the frames{ends}; RMS {_rms(force):.0f} N; the limit is 5 % of "
            f"the {what} ({external:.0f} N); " + note)
    out = [Check("Residual force", f"{peak_force:.0f} N", f"< {force_limit:.0f} N",
                 grade(peak_force, force_limit), HICKS_2015, note)]
    height = com_height(result)
    moment_limit = RESIDUAL_MOMENT_FRACTION * height * external
    peak_moment = float(np.nanmax(moment))
    out.append(Check("Residual moment", f"{peak_moment:.0f} N m",
                     f"< {moment_limit:.0f} N m", grade(peak_moment, moment_limit), HICKS_2015,
                     f"the peak over the graded frames, about the pelvis origin; RMS "
                     f"{_rms(moment):.0f} N m; the limit is 1 % of the centre of mass "
                     f"height ({height:.2f} m) times {external:.0f} N; at "
                     f"{times[int(np.nanargmax(moment))]:.2f} s"))
    if not measured:
        out.append(Check("Ground reactions", "none measured", "plates", AMBER, "",
                         "the reactions were shared between the feet as in the paper; "
                         "residuals say little"))
    return out


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.nanmean(np.square(values)))) if values.size else float("nan")


def muscle_checks(result: AnalysisResult) -> list[Check]:
    muscles = result.muscles
    if muscles is None:
        return []
    out = []
    infeasible = len(getattr(muscles, "infeasible_frames", ()))
    unconverged = len(getattr(muscles, "unconverged_frames", ()))
    frames = int(np.shape(muscles.tendon_force)[0])
    if infeasible:
        out.append(Check("Muscle forces", f"{infeasible}/{frames} infeasible",
                         "none", RED, "", "muscles and actuators cannot produce the "
                         "joint torques there; add reserve actuators or check the model"))
    elif unconverged:
        out.append(Check("Muscle forces", f"{unconverged}/{frames} unconverged",
                         "none", AMBER))
    else:
        out.append(Check("Muscle forces", f"all {frames} frames solved", "", GREEN))
    out += reserve_checks(result)
    return out


def reserve_checks(result: AnalysisResult) -> list[Check]:
    """Peak coordinate-actuator (reserve) force against the peak generalised force of its
    coordinate, the worst one shown."""
    muscles = result.muscles
    names = result.model.coordinate_names
    actuators = {a.name: a for a in result.settings.actuators}
    ratios = []
    for k, name in enumerate(getattr(muscles, "actuator_names", ())):
        actuator = actuators.get(name)
        if actuator is None or actuator.kind != "CoordinateActuator" or \
                actuator.coordinate not in names:
            continue
        column = names.index(actuator.coordinate)
        peak_tau = float(np.nanmax(np.abs(result.tau[:, column]), initial=0.0))
        peak = float(np.nanmax(np.abs(muscles.actuator_force[:, k]), initial=0.0))
        if peak_tau > 0:
            ratios.append((peak / peak_tau, name, peak, peak_tau))
    if not ratios:
        return []
    ratio, name, peak, peak_tau = max(ratios)
    return [Check("Reserves", f"{100 * ratio:.0f} % ({name})",
                  f"< {100 * RESERVE_FRACTION:.0f} %", grade(ratio, RESERVE_FRACTION),
                  OPENSIM_BEST_PRACTICES,
                  f"{name}: peak {peak:.1f} of the joint's peak {peak_tau:.1f} (N m or N); "
                  f"the worst of {len(ratios)} reserves")]
