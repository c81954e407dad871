"""Hill-type musculotendon mechanics, vectorised over (frames, muscles).

Three muscle models, as :class:`~.model.Muscle` names them:

``"Thelen2003"``
    OpenSim's ``Thelen2003Muscle`` (opensim-core ``OpenSim/Actuators/Thelen2003Muscle.cpp``;
    Thelen 2003, J Biomech Eng 125:70-77): active force-length
    ``exp(-(l - 1)^2 / KshapeActive)``; passive ``(exp(KshapePassive (l - 1) /
    FmaxMuscleStrain) - 1) / (exp(KshapePassive) - 1)`` above the optimal length; tendon
    exponential toe then linear, with OpenSim's exact toe strain
    ``99 e0 e^3 / (166 e^3 - 67)`` and ``klin = 0.67 / (e0 - toe)`` for
    ``e0 = FmaxTendonStrain``; force-velocity from Thelen's eqs. 6-7 (activation dependent,
    ``0.25 + 0.75 a``), inverted in closed form, with OpenSim's linear extrapolation beyond
    ``fv_linear_extrap_threshold * Flen`` (lengthening) and below zero force
    (``calcdlceN``/``calcfvInv``; the inverse is clamped at zero force as ``calcfvInv``).
``"Millard2012Equilibrium"``
    OpenSim's ``Millard2012EquilibriumMuscle`` (Millard et al. 2013, J Biomech Eng
    135:021005) with its default curves: ``ActiveForceLengthCurve``,
    ``ForceVelocityCurve``, ``FiberForceLengthCurve`` and ``TendonForceLengthCurve``, each
    a ``SmoothSegmentedFunction`` of quintic Bezier segments built from its parameters as
    ``SmoothSegmentedFunctionFactory`` builds them (``OpenSim/Common``; the corner control
    points of ``SegmentedQuinticBezierToolkit::calcQuinticBezierCornerControlPoints``),
    linear beyond its end points (:mod:`.muscle_curves`). The parameter changes the
    muscle makes when it is finalised are applied (``extendFinalizeFromProperties``):
    with fibre damping (the default, 0.1) the active force-length minimum becomes 0 and
    the force-velocity slopes at +-vmax become 0; without damping and with an elastic
    tendon the minimum is at least 0.1 and the slopes at vmax at least half those near
    vmax. The fibre force includes the damping ``beta f0 v_N``.
``"Hill3E"``
    The paper's three-element model (its eqs. 11, 12, 17, 18; constants and sources in
    :mod:`.builtin_model.hill`): linear tendon ``k_T = 37.5 f0 / l_T0`` above the slack
    length, quadratic parallel element ``k_pe (l_M - l_M0)^2`` above the optimal length,
    contractile element ``a f0 f_l f_v``.

All three use the constant-thickness pennation model of OpenSim's
``MuscleFixedWidthPennationModel``: ``l_M sin(alpha) = l_M0 sin(alpha_0)``, the angle held
at ``maximum_pennation_angle`` below the minimum fibre length
``l_M0 sin(alpha_0) / sin(alpha_max)`` (``0.01 l_M0`` for unpennated muscles; for Millard
also at least ``min_norm_active_fiber_length l_M0``).

Conventions: lengths in m, forces in N; normalised fibre length ``l_M / l_M0``,
normalised tendon length ``l_T / l_T0``; normalised fibre velocity
``v_N = v_M / (l_M0 v_max)`` with **lengthening positive** (OpenSim's sign; the paper's
shortening-positive ``v`` is ``-v_N``). Curve functions return the value and its
derivative with respect to their argument; every array argument broadcasts to
``(F, M)`` (frames, muscles) with the muscle axis last.

Rigid-tendon fibre kinematics are ``l_M cos(alpha) = l_MT - l_T0`` and
``v_M = v_MT cos(alpha)`` (``MuscleFixedWidthPennationModel::calcFiberLength`` and
``calcFiberVelocity`` with zero tendon velocity). Compliant-tendon equilibrium solves
``f_T(l_MT - l_M cos(alpha)) = f0 (a f_l f_v + f_pe + beta v_N) cos(alpha)`` for the fibre
length by Newton's method kept inside a bracket (bisection where a step leaves it).

What OpenSim's static optimisation uses
---------------------------------------
``StaticOptimizationTarget::prepareToOptimize`` scales each muscle's control by
``Muscle::calcInextensibleTendonActiveFiberForce(s, 1.0)``, which Thelen2003Muscle and
Millard2012EquilibriumMuscle override: the **rigid-tendon** fibre length and velocity
above from the path length and lengthening speed of the state, activation 1 (for Thelen
it enters the force-velocity curve), ``f0 f_l f_v cos(alpha)``; zero at or below the
minimum fibre length. The muscle's own fibre-length state is *not* used, although it is
what ``getActiveForceLengthMultiplier(s)`` reports (in ``record()`` it is the default,
0.1 m when the file gives none, after ``initStateWithoutRecreatingSystem``): probed with
the ``opensim`` 4.6 package on gait2392_walk, ``calcInextensibleTendonActiveFiberForce``
equals ``so_force / so_activation`` to all printed digits (e.g. rect_fem_r at 0.014 s:
746.4 N, where the state's ``f_l`` is 0.970 and its ``f_v`` 277), and
:func:`max_active_force` reproduces it. One quirk is kept only with
``opensim_compatible=True``: Millard's ``calcActiveFiberForceAlongTendon`` passes the
*normalised* fibre length to ``calcPennationAngle`` (so the angle is that of a fibre
``l_M / l_M0`` metres long, nearly zero).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .builtin_model import hill
from .errors import ModelError
from .model import Muscle
from .muscle_curves import (
    MILLARD_CURVE_DEFAULTS,
    MIN_DAMPING,
    CurveStack,
    SmoothSegmentedCurve,
    active_force_length_curve,
    fiber_force_length_curve,
    force_velocity_curve,
    millard_curves,
    tendon_force_length_curve,
)

__all__ = [
    "HILL3E",
    "MILLARD",
    "MODELS",
    "THELEN",
    "Equilibrium",
    "FiberKinematics",
    "MuscleParameters",
    "SmoothSegmentedCurve",
    "activation_from_force",
    "active_force_length",
    "active_force_length_curve",
    "compliant_fibers",
    "fiber_equilibrium",
    "fiber_force_length_curve",
    "force_velocity",
    "force_velocity_curve",
    "max_active_force",
    "muscle_parameters",
    "passive_force",
    "passive_force_length",
    "pennation",
    "rigid_tendon_fibers",
    "tendon_force_length",
    "tendon_force_length_curve",
    "tendon_length_from_force",
]

THELEN = "Thelen2003"
MILLARD = "Millard2012Equilibrium"
HILL3E = "Hill3E"
MODELS = (THELEN, MILLARD, HILL3E)

_MAX_PENNATION = math.acos(0.1)  # OpenSim's default maximum_pennation_angle
_SIGNIFICANT = 1e-14  # SimTK::SignificantReal (about 1e-14 in double)
_FORCE_EPS = 1e-9  # normalised active force below which the activation is taken as 0

# OpenSim's defaults (Thelen2003Muscle::constructProperties; the Millard curves' are in
# muscle_curves); a Muscle's ``parameters`` override them.
_THELEN_DEFAULTS = {
    "FmaxTendonStrain": 0.04, "FmaxMuscleStrain": 0.6, "KshapeActive": 0.45,
    "KshapePassive": 5.0, "Af": 0.25, "Flen": 1.4, "fv_linear_extrap_threshold": 0.95,
    "minimum_activation": 0.01,
}


# =========================================================================== parameters
@dataclass(frozen=True)
class MuscleParameters:
    """The constants of M muscles as arrays, shape (M,) unless said otherwise.

    Build it with :func:`muscle_parameters`. Model-specific arrays are NaN for muscles of
    other models.

    Attributes
    ----------
    names, models : tuple of str
    max_isometric_force : ndarray
        f0, N.
    optimal_fiber_length, tendon_slack_length : ndarray
        m.
    pennation_angle : ndarray
        At the optimal fibre length, rad.
    max_contraction_velocity : ndarray
        Optimal fibre lengths per second.
    maximum_pennation_angle, min_fiber_length, min_activation : ndarray
        rad, m, dimensionless.
    fiber_damping : ndarray
        Millard's ``beta`` (0 for the others).
    thelen : dict of str to ndarray
        Thelen's constants by OpenSim's names.
    hill : dict of str to ndarray
        Hill3E's normalised constants: ``tendon`` (``k_T l_T0 / f0``), ``parallel``
        (``k_pe l_M0^2 / f0``), ``width``, ``hill_a``, ``lengthening_max``, ``slope_ratio``.
    groups : dict of str to ndarray of int
        Muscle columns of each model present.
    """

    names: tuple[str, ...]
    models: tuple[str, ...]
    max_isometric_force: np.ndarray
    optimal_fiber_length: np.ndarray
    tendon_slack_length: np.ndarray
    pennation_angle: np.ndarray
    max_contraction_velocity: np.ndarray
    maximum_pennation_angle: np.ndarray
    min_fiber_length: np.ndarray
    min_activation: np.ndarray
    fiber_damping: np.ndarray
    thelen: dict
    hill: dict
    groups: dict
    millard: tuple  # (active FL, FV, passive FL, tendon) CurveStack over groups[MILLARD]

    @property
    def n_muscles(self) -> int:
        return len(self.names)

    @property
    def height(self) -> np.ndarray:
        """Constant pennation height ``l_M0 sin(alpha_0)``, m."""
        return self.optimal_fiber_length * np.sin(self.pennation_angle)

    @property
    def min_fiber_length_along_tendon(self) -> np.ndarray:
        """``MuscleFixedWidthPennationModel``'s minimum fibre length along the tendon, m."""
        penn_min = _pennation_min_length(self.optimal_fiber_length, self.pennation_angle,
                                         self.maximum_pennation_angle)
        return penn_min * np.cos(self.maximum_pennation_angle)


def _pennation_min_length(lm0, alpha0, alpha_max) -> np.ndarray:
    """``MuscleFixedWidthPennationModel``'s minimum fibre length, m."""
    h = lm0 * np.sin(alpha0)
    with np.errstate(divide="ignore", invalid="ignore"):
        pennated = h / np.sin(alpha_max)
    return np.where(alpha_max > _SIGNIFICANT, pennated, 0.01 * lm0)


def muscle_parameters(muscles: Sequence[Muscle]) -> MuscleParameters:
    """Collect the constants of ``muscles`` for vectorised evaluation.

    Parameters
    ----------
    muscles : sequence of Muscle
        Each of model ``"Thelen2003"``, ``"Millard2012Equilibrium"`` or ``"Hill3E"``;
        missing ``parameters`` take OpenSim's defaults (Hill3E: :mod:`.builtin_model.hill`).

    Returns
    -------
    MuscleParameters

    Raises
    ------
    ModelError
        An unknown muscle model, or curve parameters OpenSim would reject.
    """
    muscles = tuple(muscles)
    M = len(muscles)
    nan = np.full(M, np.nan)
    for m in muscles:
        if m.model not in MODELS:
            raise ModelError(f"muscle model {m.model!r} is not supported", item=m.name,
                             hint=f"Supported: {', '.join(MODELS)}.")

    def arr(get):
        return np.array([float(get(m)) for m in muscles], dtype=float).reshape(M)

    f0 = arr(lambda m: m.max_isometric_force)
    lm0 = arr(lambda m: m.optimal_fiber_length)
    lts = arr(lambda m: m.tendon_slack_length)
    alpha0 = arr(lambda m: m.pennation_angle)
    alpha_max = arr(lambda m: m.parameters.get("maximum_pennation_angle", _MAX_PENNATION))
    min_act = arr(lambda m: m.parameters.get(
        "minimum_activation", 0.0 if m.model == HILL3E else 0.01))
    damping = arr(lambda m: m.parameters.get("fiber_damping", 0.1)
                  if m.model == MILLARD else 0.0)
    damping = np.where(damping >= MIN_DAMPING, damping, 0.0)
    groups = {model: np.array([i for i, m in enumerate(muscles) if m.model == model], int)
              for model in MODELS}
    groups = {k: v for k, v in groups.items() if v.size}
    thelen = {k: nan.copy() for k in _THELEN_DEFAULTS}
    hill_c = {k: nan.copy() for k in ("tendon", "parallel", "width", "hill_a",
                                      "lengthening_max", "slope_ratio")}
    millard = []
    min_length = _pennation_min_length(lm0, alpha0, alpha_max)
    for i, m in enumerate(muscles):
        p = m.parameters
        if m.model == THELEN:
            for k, d in _THELEN_DEFAULTS.items():
                thelen[k][i] = p.get(k, d)
            if not thelen["Flen"][i] > 1.0 or not thelen["Af"][i] > 0.0:
                raise ModelError("Thelen2003Muscle needs Flen > 1 and Af > 0", item=m.name)
        elif m.model == HILL3E:
            hp = {**hill.parameters(m.max_isometric_force, m.optimal_fiber_length,
                                    m.tendon_slack_length), **p}
            hill_c["tendon"][i] = hp["tendon_stiffness"] * m.tendon_slack_length / \
                m.max_isometric_force
            hill_c["parallel"][i] = hp["parallel_stiffness"] * m.optimal_fiber_length**2 / \
                m.max_isometric_force
            hill_c["width"][i] = hp["active_width"]
            hill_c["hill_a"][i] = hp["hill_a"]
            hill_c["lengthening_max"][i] = hp["lengthening_max"]
            hill_c["slope_ratio"][i] = hp["eccentric_slope_ratio"]
        else:
            try:
                curves = millard_curves(p)
            except (KeyError, ZeroDivisionError) as exc:
                raise ModelError(f"Millard curve parameters incomplete ({exc})",
                                 item=m.name) from None
            millard.append(curves)
            fal_min = {**MILLARD_CURVE_DEFAULTS["ActiveForceLengthCurve"],
                       **p.get("ActiveForceLengthCurve", {})}["min_norm_active_fiber_length"]
            min_length[i] = max(_SIGNIFICANT, fal_min * lm0[i], min_length[i])
    stacks = tuple(CurveStack.of([c[k] for c in millard]) for k in range(4)) if millard \
        else ()
    return MuscleParameters(
        names=tuple(m.name for m in muscles), models=tuple(m.model for m in muscles),
        max_isometric_force=f0, optimal_fiber_length=lm0, tendon_slack_length=lts,
        pennation_angle=alpha0,
        max_contraction_velocity=arr(lambda m: m.max_contraction_velocity),
        maximum_pennation_angle=alpha_max, min_fiber_length=min_length,
        min_activation=min_act, fiber_damping=damping, thelen=thelen, hill=hill_c,
        groups=groups, millard=stacks)


# =========================================================================== dispatch
def _full(mp: MuscleParameters, *arrays) -> list[np.ndarray]:
    """Broadcast arrays to a common (..., M) shape."""
    arrays = [np.asarray(a, dtype=float) for a in arrays]
    shape = np.broadcast_shapes(*(a.shape for a in arrays), (mp.n_muscles,))
    return [np.broadcast_to(a, shape) for a in arrays]


def _dispatch(mp: MuscleParameters, x: np.ndarray, funcs: dict,
              extra: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Evaluate ``funcs[model](mp, cols, x[..., cols], extra[..., cols])`` per model."""
    if len(mp.groups) == 1:  # one model for every muscle: no gathering and scattering
        (model, cols), = mp.groups.items()
        if cols.size == x.shape[-1] and cols.size and cols[-1] == cols.size - 1 \
                and bool(np.all(np.diff(cols) == 1)):
            args = (x,) if extra is None else (x, extra)
            return tuple(r if np.shape(r) == x.shape and r is not x
                         else np.array(np.broadcast_to(r, x.shape), dtype=float)
                         for r in funcs[model](mp, cols, *args))
    value = np.zeros(x.shape)
    slope = np.zeros(x.shape)
    for model, cols in mp.groups.items():
        args = (x[..., cols],) if extra is None else (x[..., cols], extra[..., cols])
        v, d = funcs[model](mp, cols, *args)
        value[..., cols] = v
        slope[..., cols] = d
    return value, slope


# ---------------------------------------------------------------- active force-length
def _thelen_fal(mp, cols, x):
    k = mp.thelen["KshapeActive"][cols]
    f = np.exp(-((x - 1.0) ** 2) / k)
    return f, -2.0 * (x - 1.0) / k * f


def _hill_fal(mp, cols, x):
    w = mp.hill["width"][cols]
    f = np.exp(-((x - 1.0) ** 2) / w)
    return f, -2.0 * (x - 1.0) / w * f


def _millard_fal(mp, cols, x):
    return mp.millard[0].evaluate(x)


def active_force_length(mp: MuscleParameters, norm_fiber_length) -> tuple[np.ndarray,
                                                                           np.ndarray]:
    """Active force-length multiplier ``f_l`` and ``d f_l / d l_N``.

    Parameters
    ----------
    mp : MuscleParameters
    norm_fiber_length : array_like, broadcasting to (..., M)
        ``l_M / l_M0``.

    Returns
    -------
    value, derivative : ndarray, shape (..., M)
    """
    (x,) = _full(mp, norm_fiber_length)
    return _dispatch(mp, x, {THELEN: _thelen_fal, MILLARD: _millard_fal, HILL3E: _hill_fal})


# ---------------------------------------------------------------- passive force-length
def _thelen_fpe(mp, cols, x):
    e0, kp = mp.thelen["FmaxMuscleStrain"][cols], mp.thelen["KshapePassive"][cols]
    stretched = x > 1.0
    e = np.exp(kp * (np.where(stretched, x, 1.0) - 1.0) / e0)
    denom = np.exp(kp) - 1.0
    return (np.where(stretched, (e - 1.0) / denom, 0.0),
            np.where(stretched, kp / e0 * e / denom, 0.0))


def _hill_fpe(mp, cols, x):
    k = mp.hill["parallel"][cols]
    s = np.clip(x - 1.0, 0.0, None)
    return k * s**2, 2.0 * k * s


def _millard_fpe(mp, cols, x):
    return mp.millard[2].evaluate(x)


def passive_force_length(mp: MuscleParameters, norm_fiber_length) -> tuple[np.ndarray,
                                                                            np.ndarray]:
    """Parallel elastic force ``f_pe`` (in f0) and its derivative in ``l_M / l_M0``."""
    (x,) = _full(mp, norm_fiber_length)
    return _dispatch(mp, x, {THELEN: _thelen_fpe, MILLARD: _millard_fpe, HILL3E: _hill_fpe})


# ---------------------------------------------------------------- tendon force-length
def _thelen_tendon_constants(mp, cols):
    e0 = mp.thelen["FmaxTendonStrain"][cols]
    e3 = math.exp(3.0)
    toe = 99.0 * e0 * e3 / (166.0 * e3 - 67.0)
    klin = 0.67 / (e0 - toe)
    return toe, klin, 0.33, 3.0


def _thelen_fse(mp, cols, tln):
    toe, klin, ftoe, ktoe = _thelen_tendon_constants(mp, cols)
    x = tln - 1.0
    c = ftoe / (math.exp(ktoe) - 1.0)
    e = np.exp(ktoe * np.clip(x, None, toe) / toe)
    value = np.where(x > toe, klin * (x - toe) + ftoe, np.where(x > 0.0, c * (e - 1.0), 0.0))
    slope = np.where(x > toe, klin, np.where(x > 0.0, c * ktoe / toe * e, 0.0))
    return value, slope


def _thelen_fse_inverse(mp, cols, f):
    toe, klin, ftoe, ktoe = _thelen_tendon_constants(mp, cols)
    c = ftoe / (math.exp(ktoe) - 1.0)
    toe_strain = toe / ktoe * np.log1p(np.clip(f, 0.0, None) / c)
    return 1.0 + np.where(f > ftoe, toe + (f - ftoe) / klin, toe_strain)


def _hill_fse(mp, cols, tln):
    k = mp.hill["tendon"][cols]
    return k * np.clip(tln - 1.0, 0.0, None), np.where(tln > 1.0, k, 0.0)


def _millard_fse(mp, cols, tln):
    return mp.millard[3].evaluate(tln)


def tendon_force_length(mp: MuscleParameters, norm_tendon_length) -> tuple[np.ndarray,
                                                                           np.ndarray]:
    """Tendon force ``f_T / f0`` and its derivative in ``l_T / l_T0``."""
    (x,) = _full(mp, norm_tendon_length)
    return _dispatch(mp, x, {THELEN: _thelen_fse, MILLARD: _millard_fse, HILL3E: _hill_fse})


def tendon_length_from_force(mp: MuscleParameters, norm_force) -> np.ndarray:
    """Normalised tendon length ``l_T / l_T0`` that carries ``f_T / f0`` (the slack
    length, 1, for zero or negative force)."""
    (f,) = _full(mp, norm_force)
    out = np.ones(f.shape)
    for model, cols in mp.groups.items():
        fc = f[..., cols]
        if model == THELEN:
            x = _thelen_fse_inverse(mp, cols, fc)
        elif model == HILL3E:
            x = 1.0 + np.clip(fc, 0.0, None) / mp.hill["tendon"][cols]
        else:
            x = mp.millard[3].inverse(np.clip(fc, 0.0, None))
        out[..., cols] = np.where(fc > 0.0, x, 1.0)
    return out


# ---------------------------------------------------------------- force-velocity
def _thelen_fv(mp, cols, v, a):
    """Thelen 2003 eqs. 6-7 inverted for the force multiplier, with OpenSim's
    extrapolation (``Thelen2003Muscle::calcdlceN``) and the zero clamp of ``calcfvInv``."""
    af, flen = mp.thelen["Af"][cols], mp.thelen["Flen"][cols]
    thr = mp.thelen["fv_linear_extrap_threshold"][cols]
    a = np.clip(a, mp.thelen["minimum_activation"][cols], 1.0)
    c = 0.25 + 0.75 * a
    k = (2.0 + 2.0 / af) / (flen - 1.0)
    v_thr = c * (thr * flen - 1.0) / (k * flen * (1.0 - thr))
    vc = np.clip(v, -c, 0.0)
    con = (c + vc) / (c - vc / af)
    d_con = c * (1.0 + 1.0 / af) / (c - vc / af) ** 2
    ve = np.clip(v, 0.0, v_thr)
    ecc = (c + ve * k * flen) / (c + ve * k)
    d_ecc = k * c * (flen - 1.0) / (c + ve * k) ** 2
    lin = thr * flen + (v - v_thr) * d_ecc
    value = np.where(v <= -c, 0.0, np.where(v <= 0.0, con, np.where(v < v_thr, ecc, lin)))
    slope = np.where(v <= -c, 0.0, np.where(v <= 0.0, d_con, d_ecc))
    return value, slope


def _hill_fv(mp, cols, v, a):
    """Hill (1938) when shortening, Katz-sloped hyperbola to F_len when lengthening
    (:func:`.builtin_model.hill.force_velocity`, in lengthening-positive units)."""
    ha, flen = mp.hill["hill_a"][cols], mp.hill["lengthening_max"][cols]
    c = (flen - 1.0) / ((1.0 + 1.0 / ha) * mp.hill["slope_ratio"][cols])
    vs = np.clip(v, -1.0, 0.0)
    con = (1.0 + vs) / (1.0 - vs / ha)
    d_con = (1.0 + 1.0 / ha) / (1.0 - vs / ha) ** 2
    vl = np.clip(v, 0.0, None)
    ecc = flen - (flen - 1.0) * c / (c + vl)
    d_ecc = (flen - 1.0) * c / (c + vl) ** 2
    value = np.where(v <= -1.0, 0.0, np.where(v < 0.0, con, ecc))
    slope = np.where(v <= -1.0, 0.0, np.where(v < 0.0, d_con, d_ecc))
    return value, slope


def _millard_fv(mp, cols, v, a):
    return mp.millard[1].evaluate(v)


def force_velocity(mp: MuscleParameters, norm_fiber_velocity, activation=1.0
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Force-velocity multiplier ``f_v`` and ``d f_v / d v_N``.

    Parameters
    ----------
    mp : MuscleParameters
    norm_fiber_velocity : array_like, broadcasting to (..., M)
        ``v_M / (l_M0 v_max)``, lengthening positive.
    activation : array_like
        Only Thelen's curve depends on it (clamped to ``[minimum_activation, 1]`` as
        OpenSim's ``clampActivation``).

    Returns
    -------
    value, derivative : ndarray, shape (..., M)
    """
    v, a = _full(mp, norm_fiber_velocity, activation)
    return _dispatch(mp, v, {THELEN: _thelen_fv, MILLARD: _millard_fv, HILL3E: _hill_fv},
                     extra=a)


# =========================================================================== kinematics
def pennation(mp: MuscleParameters, fiber_length) -> tuple[np.ndarray, np.ndarray]:
    """Cosine and sine of the pennation angle at fibre length ``fiber_length`` (m)
    (``MuscleFixedWidthPennationModel::calcPennationAngle``)."""
    (lm,) = _full(mp, fiber_length)
    h = mp.height
    sin_max = np.sin(mp.maximum_pennation_angle)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(lm > mp.min_fiber_length, h / lm, sin_max)
    s = np.where(s < sin_max, s, sin_max)
    s = np.where(mp.pennation_angle > np.finfo(float).eps, s, 0.0)
    return np.sqrt(1.0 - s**2), s


@dataclass(frozen=True)
class FiberKinematics:
    """Fibre length, velocity and pennation over (frames, muscles).

    Attributes
    ----------
    length : ndarray, shape (F, M)
        m (held at the minimum fibre length where the path is shorter).
    velocity : ndarray, shape (F, M)
        m/s, lengthening positive.
    cos_pennation : ndarray, shape (F, M)
    norm_length, norm_velocity : ndarray, shape (F, M)
        ``l_M / l_M0`` and ``v_M / (l_M0 v_max)``.
    at_minimum : ndarray of bool, shape (F, M)
        Where the fibre is at (or would be below) its minimum length; such a fibre
        produces no active force (OpenSim: ``calcInextensibleTendonActiveFiberForce``).
    """

    length: np.ndarray
    velocity: np.ndarray
    cos_pennation: np.ndarray
    norm_length: np.ndarray
    norm_velocity: np.ndarray
    at_minimum: np.ndarray


def _fibers(mp: MuscleParameters, along: np.ndarray, vmt: np.ndarray,
            tendon_velocity: np.ndarray) -> FiberKinematics:
    """Fibre state from the fibre length along the tendon (m) and the velocities."""
    h = mp.height
    at_min = along < mp.min_fiber_length_along_tendon
    lm = np.where(at_min, mp.min_fiber_length, np.sqrt(h**2 + np.clip(along, 0, None) ** 2))
    cos, _ = pennation(mp, lm)
    vm = (vmt - tendon_velocity) * cos
    lm0 = mp.optimal_fiber_length
    return FiberKinematics(length=lm, velocity=vm, cos_pennation=cos, norm_length=lm / lm0,
                           norm_velocity=vm / (lm0 * mp.max_contraction_velocity),
                           at_minimum=at_min | (lm <= mp.min_fiber_length))


def rigid_tendon_fibers(mp: MuscleParameters, mt_length, mt_velocity=0.0) -> FiberKinematics:
    """Fibre kinematics with an inextensible tendon at its slack length.

    ``l_M cos(alpha) = l_MT - l_T0`` and ``v_M = v_MT cos(alpha)``
    (``MuscleFixedWidthPennationModel::calcFiberLength``, ``calcFiberVelocity``).

    Parameters
    ----------
    mp : MuscleParameters
    mt_length : array_like, (F, M)
        Musculotendon length, m.
    mt_velocity : array_like, (F, M)
        Musculotendon lengthening speed, m/s.

    Returns
    -------
    FiberKinematics
    """
    lmt, vmt = _full(mp, mt_length, mt_velocity)
    return _fibers(mp, lmt - mp.tendon_slack_length, vmt, np.zeros(lmt.shape))


def max_active_force(mp: MuscleParameters, mt_length, mt_velocity=0.0, *,
                     opensim_compatible: bool = False) -> np.ndarray:
    """The active force at full activation along the tendon, rigid tendon:
    ``f0 f_l f_v cos(alpha)`` (N), zero at the minimum fibre length.

    This is OpenSim's ``calcInextensibleTendonActiveFiberForce(s, 1.0)`` (see the module
    docstring), the force per unit control in its static optimisation; with
    ``opensim_compatible`` the pennation of Millard muscles is OpenSim's (computed from
    the normalised fibre length).

    Parameters
    ----------
    mp : MuscleParameters
    mt_length, mt_velocity : array_like, (F, M)
        m, m/s.
    opensim_compatible : bool

    Returns
    -------
    ndarray, shape (F, M)
    """
    fib = rigid_tendon_fibers(mp, mt_length, mt_velocity)
    fl, _ = active_force_length(mp, fib.norm_length)
    fv, _ = force_velocity(mp, fib.norm_velocity, 1.0)
    cos = fib.cos_pennation
    if opensim_compatible and MILLARD in mp.groups:
        cols = mp.groups[MILLARD]
        cos = cos.copy()
        cos[..., cols] = pennation(mp, fib.norm_length)[0][..., cols]
    force = mp.max_isometric_force * fl * fv * cos
    return np.where(fib.at_minimum, 0.0, force)


# =========================================================================== equilibrium
@dataclass(frozen=True)
class Equilibrium:
    """Compliant-tendon equilibrium over (frames, muscles).

    Attributes
    ----------
    tendon_force : ndarray, shape (F, M)
        N.
    fibers : FiberKinematics
        At the equilibrium fibre length (velocity as given).
    tendon_length : ndarray, shape (F, M)
        m.
    converged : ndarray of bool, shape (F, M)
    iterations : int
        Newton iterations of the slowest element.
    """

    tendon_force: np.ndarray
    fibers: FiberKinematics
    tendon_length: np.ndarray
    converged: np.ndarray
    iterations: int


def _fiber_force(mp: MuscleParameters, lm, a, fv, vn):
    """Fibre force along the tendon (N) at fibre length lm and its derivative in lm."""
    lm0, f0 = mp.optimal_fiber_length, mp.max_isometric_force
    fpe, dfpe = passive_force_length(mp, lm / lm0)
    cos, sin = pennation(mp, lm)
    if np.any(a):
        fl, dfl = active_force_length(mp, lm / lm0)
        fm = f0 * (a * fl * fv + fpe + mp.fiber_damping * vn)
        dfm = f0 * (a * dfl * fv + dfpe) / lm0
    else:  # no activation: the same numbers without the active curve
        fm = f0 * (fpe + mp.fiber_damping * vn)
        dfm = f0 * dfpe / lm0
    with np.errstate(divide="ignore", invalid="ignore"):
        dcos = np.where(sin > 0.0, sin**2 / (lm * np.where(cos > 0, cos, 1.0)), 0.0)
    return fm * cos, dfm * cos + fm * dcos, cos


def fiber_equilibrium(mp: MuscleParameters, mt_length, activation, mt_velocity=0.0, *,
                      tol: float = 1e-9, max_iter: int = 100) -> Equilibrium:
    """Fibre length where tendon and fibre forces balance, for every frame and muscle.

    Solves ``f0 f_T((l_MT - l_M cos(alpha)) / l_T0) =
    f0 (a f_l f_v + f_pe + beta v_N) cos(alpha)`` for ``l_M``, with the fibre velocity of
    the rigid-tendon split, ``v_M = v_MT cos(alpha)`` at the solution (zero when
    ``mt_velocity`` is zero: the static equilibrium OpenSim's ``equilibrateMuscles``
    finds at rest). The residual is bracketed between the minimum fibre length and the
    length at which the tendon is slack; Newton steps that leave the bracket are
    replaced by bisection. Where the tendon stays slack (short paths) the tendon force
    is zero and the fibre is at the slack-tendon length (or its minimum); where even the
    minimum fibre length leaves the tendon pulling harder than the fibres (``f_l`` near
    zero), the fibre is held at its minimum, as OpenSim does.

    Parameters
    ----------
    mp : MuscleParameters
    mt_length : array_like, (F, M)
        m.
    activation : array_like, (F, M)
        0..1.
    mt_velocity : array_like, (F, M)
        m/s; enters ``f_v`` and the damping through the fibre velocity.
    tol : float
        On the force residual, in units of f0.
    max_iter : int

    Returns
    -------
    Equilibrium
    """
    lmt, a, vmt = _full(mp, mt_length, activation, mt_velocity)
    f0, lm0 = mp.max_isometric_force, mp.optimal_fiber_length
    residual = _equilibrium_residual(mp, lmt, a, vmt)
    lo = np.broadcast_to(mp.min_fiber_length, lmt.shape).astype(float)
    hi = np.maximum(rigid_tendon_fibers(mp, lmt, vmt).length, lo)
    r_hi = residual(hi)[0]
    r_lo = residual(lo)[0]
    slack = r_hi <= tol * f0  # tendon slack at equilibrium (or fibres cannot pull)
    pinned = ~slack & (r_lo >= 0.0)  # fibre at its minimum length
    x = np.where(slack, hi, np.where(pinned, lo, 0.5 * (lo + hi)))
    done = slack | pinned
    # a few passes over everything, then only the elements still iterating
    x, lo, hi, done, iterations = _bracketed_newton(residual, x, lo, hi, done,
                                                    tol * f0, min(6, max_iter))
    if not done.all() and iterations < max_iter:
        flat = np.flatnonzero(~done)
        cols = np.broadcast_to(np.arange(mp.n_muscles), lmt.shape).reshape(-1)[flat]
        sub = _subset(mp, cols)

        def pick(v):
            return np.reshape(v, -1)[flat][None, :]

        sub_res = _equilibrium_residual(sub, pick(lmt), pick(a), pick(vmt))
        xs, _, _, ds, more = _bracketed_newton(
            sub_res, pick(x), pick(lo), pick(hi), np.zeros((1, flat.size), bool),
            tol * sub.max_isometric_force, max_iter - iterations)
        x, done = x.copy(), done.copy()
        x.reshape(-1)[flat] = xs[0]
        done.reshape(-1)[flat] = ds[0]
        iterations += more
    r, _, ft, lt = residual(x)
    converged = done | (np.abs(r) <= tol * f0)
    cos, _ = pennation(mp, x)
    vm = vmt * cos
    fib = FiberKinematics(length=x, velocity=vm, cos_pennation=cos, norm_length=x / lm0,
                          norm_velocity=vm / (lm0 * mp.max_contraction_velocity),
                          at_minimum=x <= mp.min_fiber_length)
    return Equilibrium(tendon_force=ft, fibers=fib, tendon_length=lt, converged=converged,
                       iterations=iterations)


def _equilibrium_residual(mp: MuscleParameters, lmt, a, vmt):
    """``r(l_M)`` = fibre force along the tendon minus tendon force (N), its slope in
    ``l_M`` (without the small term of ``f_v``'s dependence on the pennation), the
    tendon force and the tendon length."""
    f0, lts = mp.max_isometric_force, mp.tendon_slack_length
    lm0, vmax = mp.optimal_fiber_length, mp.max_contraction_velocity
    moving = bool(np.any(vmt != 0.0))

    def residual(lm):
        if moving:
            vn = vmt * pennation(mp, lm)[0] / (lm0 * vmax)
            fv = force_velocity(mp, vn, a)[0]
        else:  # vn is zero: v_MT is
            vn, fv = np.zeros(np.shape(lm)), 1.0
        fm_at, dfm_at, cos = _fiber_force(mp, lm, a, fv, vn)
        lt = lmt - lm * cos
        ft, dft = tendon_force_length(mp, lt / lts)
        dlt = -1.0 / np.where(cos > 0, cos, 1.0)
        return fm_at - f0 * ft, dfm_at - f0 * dft * dlt / lts, f0 * ft, lt

    return residual


def _bracketed_newton(residual, x, lo, hi, done, tol, max_iter):
    """Newton on an increasing residual kept inside [lo, hi] (bisection where a step
    leaves the bracket or the slope is not positive), elementwise."""
    iterations = 0
    for iterations in range(1, max_iter + 1):  # noqa: B007 (returned)
        r, dr, _, _ = residual(x)
        done = done | (np.abs(r) <= tol)
        if np.all(done):
            break
        lo = np.where(r < 0.0, x, lo)
        hi = np.where(r > 0.0, x, hi)
        step = x - r / np.where(dr > 0.0, dr, np.inf)
        bad = (dr <= 0.0) | (step <= lo) | (step >= hi)
        new = np.where(bad, 0.5 * (lo + hi), step)
        done = done | (hi - lo <= 1e-15 * np.maximum(hi, 1.0))
        x = np.where(done, x, new)
    return x, lo, hi, done, iterations


def passive_force(mp: MuscleParameters, mt_length) -> np.ndarray:
    """``f_pass``: the musculotendon force at zero activation (the paper's first step),
    tendon and parallel elastic element in static equilibrium, N, shape (F, M)."""
    return fiber_equilibrium(mp, mt_length, 0.0).tendon_force


# =========================================================================== activation
def _thelen_activation(mp, cols, target, fl, vn):
    """Activation with ``a f_l f_v(v_N, a) = target`` (monotone in a), by bisection."""
    sub = _subset(mp, cols)

    def active(a):
        return a * fl * force_velocity(sub, vn, a)[0]

    lo = np.zeros(target.shape)
    hi = np.ones(target.shape)
    for _ in range(12):  # grow the bracket where more than full activation is needed
        short = active(hi) < target
        if not np.any(short):
            break
        hi = np.where(short, 2.0 * hi, hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        below = active(mid) < target
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    return 0.5 * (lo + hi)


def _subset(mp: MuscleParameters, cols) -> MuscleParameters:
    """The parameters of the muscles ``cols`` (repeats allowed: one column per element
    of a flattened (frames, muscles) selection)."""
    cols = np.asarray(cols, dtype=int)

    def take(d):
        return {k: v[cols] for k, v in d.items()}
    models = tuple(mp.models[i] for i in cols)
    groups = {m: np.array([i for i, x in enumerate(models) if x == m], int) for m in MODELS}
    millard = ()
    if MILLARD in mp.groups:
        row_of = np.full(mp.n_muscles, -1)
        row_of[mp.groups[MILLARD]] = np.arange(mp.groups[MILLARD].size)
        rows = row_of[cols[groups[MILLARD]]]
        millard = tuple(stack.take(rows) for stack in mp.millard) if rows.size else ()
    return MuscleParameters(
        names=tuple(mp.names[i] for i in cols), models=models,
        max_isometric_force=mp.max_isometric_force[cols],
        optimal_fiber_length=mp.optimal_fiber_length[cols],
        tendon_slack_length=mp.tendon_slack_length[cols],
        pennation_angle=mp.pennation_angle[cols],
        max_contraction_velocity=mp.max_contraction_velocity[cols],
        maximum_pennation_angle=mp.maximum_pennation_angle[cols],
        min_fiber_length=mp.min_fiber_length[cols], min_activation=mp.min_activation[cols],
        fiber_damping=mp.fiber_damping[cols], thelen=take(mp.thelen), hill=take(mp.hill),
        groups={k: v for k, v in groups.items() if v.size}, millard=millard)


def compliant_fibers(mp: MuscleParameters, tendon_force, mt_length, mt_velocity=0.0, *,
                     compliant: bool = True) -> FiberKinematics:
    """Fibre kinematics of a musculotendon carrying ``tendon_force``: the tendon
    stretched by that force through the tendon curve (``compliant``; else at its slack
    length), the fibre the rest of ``l_MT`` (as :func:`activation_from_force`).

    Parameters
    ----------
    mp, tendon_force, mt_length, mt_velocity, compliant
        As :func:`activation_from_force`.

    Returns
    -------
    FiberKinematics
    """
    ft, lmt, vmt = _full(mp, tendon_force, mt_length, mt_velocity)
    lts = mp.tendon_slack_length
    lt = lts * tendon_length_from_force(mp, ft / mp.max_isometric_force) if compliant else \
        np.broadcast_to(lts, ft.shape)
    return _fibers(mp, lmt - lt, vmt, np.zeros(ft.shape))


def activation_from_force(mp: MuscleParameters, tendon_force, mt_length, mt_velocity=0.0, *,
                          compliant: bool = True) -> tuple[np.ndarray, FiberKinematics]:
    """The activation at which the musculotendon carries ``tendon_force`` (paper eq. 24).

    The tendon length follows from the force through the tendon curve (``compliant``;
    else the slack length), the fibre length from ``l_MT`` and the pennation, the fibre
    velocity from ``v_MT`` (``v_M = v_MT cos(alpha)``), and then
    ``a = (f_T / cos(alpha) - f0 (f_pe + beta v_N)) / (f0 f_l f_v)`` (for Thelen, whose
    ``f_v`` depends on ``a``, the root in ``a`` of the same balance).

    Parameters
    ----------
    mp : MuscleParameters
    tendon_force : array_like, (F, M)
        N.
    mt_length, mt_velocity : array_like, (F, M)
        m, m/s.
    compliant : bool

    Returns
    -------
    activation : ndarray, shape (F, M)
        0 where the passive force alone exceeds the tendon force; above 1 where the
        force is more than the muscle can produce; ``inf`` where a positive active
        force is needed but ``f_l f_v`` is zero.
    fibers : FiberKinematics
    """
    ft, lmt, vmt = _full(mp, tendon_force, mt_length, mt_velocity)
    f0 = mp.max_isometric_force
    fib = compliant_fibers(mp, ft, lmt, vmt, compliant=compliant)
    fl, _ = active_force_length(mp, fib.norm_length)
    fpe, _ = passive_force_length(mp, fib.norm_length)
    cos = np.where(fib.cos_pennation > 0.0, fib.cos_pennation, np.nan)
    target = ft / (f0 * cos) - fpe - mp.fiber_damping * fib.norm_velocity
    out = np.zeros(ft.shape)
    fv_full, _ = force_velocity(mp, fib.norm_velocity, 1.0)
    for model, cols in mp.groups.items():
        t, flc, vn = target[..., cols], fl[..., cols], fib.norm_velocity[..., cols]
        if model == THELEN:
            a = _thelen_activation(mp, cols, np.clip(t, 0.0, None), flc, vn)
            capacity = flc * fv_full[..., cols]
        else:
            capacity = flc * fv_full[..., cols]
            with np.errstate(divide="ignore", invalid="ignore"):
                a = t / capacity
        a = np.where(capacity > _SIGNIFICANT, a, np.inf)
        out[..., cols] = np.where(t > _FORCE_EPS, a, 0.0)
    return out, fib


#: The most a fibre makes at full activation, in f0: the eccentric plateau F_len of the
#: force-velocity curve (1.8: Thelen 2003, J Biomech Eng 125:70-77, FMaxLen; the built-in
#: Hill muscles use the same, :mod:`.builtin_model.hill`).
STRETCH_LIMIT = 1.8
#: Width of the smooth transition above :data:`STRETCH_LIMIT`, in f0.
STRETCH_SOFTNESS = 0.5


def stretch_force(mp: MuscleParameters, tendon_force) -> np.ndarray:
    """The tendon force that sets the tendon's stretch in :func:`smooth_activation`, N.

    ``f`` up to ``STRETCH_LIMIT f0``; above, ``L f0 + d f0 tanh((f - L f0) / (d f0))``
    (``L`` :data:`STRETCH_LIMIT`, ``d`` :data:`STRETCH_SOFTNESS`), which meets ``f``
    with equal first and second derivatives and levels off at ``(L + d) f0``. A tendon
    force above what the fibres can make at full activation is a demand the muscle
    cannot meet: stretching the tendon further through its curve (strains beyond
    those measured, where real tendons fail) would shorten the fibre, lower ``f_l`` and
    make the excess look many times larger than it is.

    Parameters
    ----------
    mp : MuscleParameters
    tendon_force : array_like, (F, M)
        N.

    Returns
    -------
    ndarray, shape (F, M)
    """
    ft = np.asarray(tendon_force, dtype=float)
    f0 = mp.max_isometric_force
    knee, soft = STRETCH_LIMIT * f0, STRETCH_SOFTNESS * f0
    over = np.clip(ft - knee, 0.0, None)
    return np.where(ft > knee, knee + soft * np.tanh(over / soft), ft)


def smooth_activation(mp: MuscleParameters, tendon_force, mt_length, mt_velocity=0.0, *,
                      floor: float = 1e-3) -> np.ndarray:
    """Activations from tendon forces, smooth everywhere, for an optimiser's criterion.

    :func:`activation_from_force` gives ``a = t / c`` with ``t = f_T / (f0 cos alpha) -
    f_pe - beta v_N`` the active force the fibres must make (in f0) and ``c = f_l f_v``
    what full activation makes, infinite where ``c`` vanishes. Here ``a = max(t, 0) /
    (c + floor)``: the same to 0.1 % where ``c`` is above 0.5 (for ``floor`` 1e-3), large
    but finite and smooth where it is not (for Thelen's muscles, whose ``f_v`` depends on
    ``a``, with ``c`` at full activation). The tendon is stretched by
    :func:`stretch_force`, so a force beyond what the muscle can make raises ``a`` in
    proportion (the same as :func:`activation_from_force` below ``STRETCH_LIMIT f0``).

    Parameters
    ----------
    mp : MuscleParameters
    tendon_force, mt_length, mt_velocity : array_like, (F, M)
        N, m, m/s.
    floor : float
        Added to ``c``.

    Returns
    -------
    ndarray, shape (F, M)
        Never negative.
    """
    ft, lmt, vmt = _full(mp, tendon_force, mt_length, mt_velocity)
    fib = compliant_fibers(mp, stretch_force(mp, ft), lmt, vmt)
    fl, _ = active_force_length(mp, fib.norm_length)
    fv, _ = force_velocity(mp, fib.norm_velocity, 1.0)
    fpe, _ = passive_force_length(mp, fib.norm_length)
    cos = np.maximum(fib.cos_pennation, 1e-6)
    target = (ft / (mp.max_isometric_force * cos) - fpe
              - mp.fiber_damping * fib.norm_velocity)
    return np.clip(target, 0.0, None) / (np.clip(fl * fv, 0.0, None) + floor)
