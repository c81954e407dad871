"""OpenSim's smooth segmented curves (quintic Bezier) and Millard's four muscle curves.

A :class:`SmoothSegmentedCurve` is OpenSim's ``SmoothSegmentedFunction``
(``OpenSim/Common``): C-shaped quintic Bezier corners joined end to end, linear beyond its
end points. The corner control points are those of
``SegmentedQuinticBezierToolkit::calcQuinticBezierCornerControlPoints``, and the four
curves of ``Millard2012EquilibriumMuscle`` are built from their properties as
``SmoothSegmentedFunctionFactory`` builds them. :class:`CurveStack` holds the same curve of
several muscles as arrays, for evaluation and inversion vectorised over (frames, muscles):
the Bezier parameter is found by Newton's method from a sampled table, kept inside its
bracket. Curves act on normalised quantities (fibre length ``l_M / l_M0``, velocity
``v_N``, tendon length ``l_T / l_T0``; forces in ``f0``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import ModelError

__all__ = [
    "MILLARD_CURVE_DEFAULTS",
    "MIN_DAMPING",
    "CurveStack",
    "SmoothSegmentedCurve",
    "active_force_length_curve",
    "fiber_force_length_curve",
    "force_velocity_curve",
    "millard_curves",
    "tendon_force_length_curve",
]

MIN_DAMPING = 0.001  # Millard2012EquilibriumMuscle.cpp MIN_NONZERO_DAMPING_COEFFICIENT

# OpenSim's defaults of the curve classes (their constructProperties); a Muscle's
# ``parameters`` override them.
MILLARD_CURVE_DEFAULTS = {
    "ActiveForceLengthCurve": {
        "min_norm_active_fiber_length": 0.47 - 0.0259, "transition_norm_fiber_length": 0.73,
        "max_norm_active_fiber_length": 1.8123, "shallow_ascending_slope": 0.8616,
        "minimum_value": 0.1},
    "ForceVelocityCurve": {
        "concentric_slope_at_vmax": 0.0, "concentric_slope_near_vmax": 0.25,
        "isometric_slope": 5.0, "eccentric_slope_at_vmax": 0.0,
        "eccentric_slope_near_vmax": 0.15, "max_eccentric_velocity_force_multiplier": 1.4,
        "concentric_curviness": 0.6, "eccentric_curviness": 0.9},
    "FiberForceLengthCurve": {"strain_at_zero_force": 0.0, "strain_at_one_norm_force": 0.7},
    "TendonForceLengthCurve": {"strain_at_one_norm_force": 0.049},
}


def _power_matrix() -> np.ndarray:
    """Bernstein (degree 5) to power basis: ``c_k = sum_i M[k, i] P_i``, with
    ``M[k, i] = C(5, k) C(k, i) (-1)^(k - i)``."""
    M = np.zeros((6, 6))
    for k in range(6):
        for i in range(k + 1):
            M[k, i] = math.comb(5, k) * math.comb(k, i) * (-1.0) ** (k - i)
    return M


_POWER = _power_matrix()
_TABLE = 17  # samples of each segment for the initial guess of the Bezier parameter


def _horner(u: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Value and d/du of the quintic ``sum_k c[..., k] u^k`` (power-basis coefficients)."""
    value = c[..., 5]
    slope = 5.0 * c[..., 5]
    for k in range(4, 0, -1):
        value = value * u + c[..., k]
        slope = slope * u + k * c[..., k]
    return value * u + c[..., 0], slope


def _corner(x0, y0, dydx0, x1, y1, dydx1, curviness) -> tuple[np.ndarray, np.ndarray]:
    """``SegmentedQuinticBezierToolkit::calcQuinticBezierCornerControlPoints``."""
    if abs(dydx0 - dydx1) > math.sqrt(np.finfo(float).eps):
        xc = (y1 - y0 - x1 * dydx1 + x0 * dydx0) / (dydx0 - dydx1)
    else:
        xc = 0.5 * (x1 + x0)
    yc = (xc - x1) * dydx1 + y1
    a = (xc - x0) ** 2 + (yc - y0) ** 2
    b = (xc - x1) ** 2 + (yc - y1) ** 2
    c = (x1 - x0) ** 2 + (y1 - y0) ** 2
    if not (c > a and c > b):
        raise ModelError("muscle curve parameters do not make a C-shaped Bezier corner",
                         hint="Check the curve's slopes and end points.")
    x0m, y0m = x0 + curviness * (xc - x0), y0 + curviness * (yc - y0)
    x1m, y1m = x1 + curviness * (xc - x1), y1 + curviness * (yc - y1)
    return (np.array([x0, x0m, x0m, x1m, x1m, x1]), np.array([y0, y0m, y0m, y1m, y1m, y1]))


def _curviness(c: float) -> float:
    """``SmoothSegmentedFunctionFactory::scaleCurviness``."""
    return 0.1 + 0.8 * c


@dataclass(frozen=True)
class SmoothSegmentedCurve:
    """OpenSim's ``SmoothSegmentedFunction``: quintic Bezier segments, linear outside.

    Attributes
    ----------
    x, y : ndarray, shape (S, 6)
        Control points of the S segments.
    x0, x1, y0, y1, dydx0, dydx1 : float
        End points and end slopes; the curve is ``y0 + dydx0 (x - x0)`` below ``x0`` and
        ``y1 + dydx1 (x - x1)`` above ``x1``.
    """

    x: np.ndarray
    y: np.ndarray
    x0: float
    x1: float
    y0: float
    y1: float
    dydx0: float
    dydx1: float

    @classmethod
    def from_corners(cls, corners, x0, x1, y0, y1, dydx0, dydx1) -> SmoothSegmentedCurve:
        pts = [_corner(*c) for c in corners]
        return cls(np.array([p[0] for p in pts]), np.array([p[1] for p in pts]),
                   float(x0), float(x1), float(y0), float(y1), float(dydx0), float(dydx1))

    def __call__(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Value and dy/dx at ``x`` (any shape)."""
        value, slope = CurveStack.of([self]).evaluate(np.asarray(x, float)[..., None])
        return value[..., 0], slope[..., 0]

    def inverse(self, y) -> np.ndarray:
        """x at which an increasing curve takes the value ``y`` (any shape)."""
        return CurveStack.of([self]).inverse(np.asarray(y, float)[..., None])[..., 0]


@dataclass(frozen=True)
class CurveStack:
    """Curves of the same construction for several muscles, stacked for evaluation.

    ``cx``, ``cy`` are the segments' power-basis coefficients (M, S, 6); ``tx``, ``ty``
    the coordinates at ``_TABLE`` uniform parameter values (M, S, T), from which the
    Newton iteration for the parameter starts (OpenSim starts from a spline of u(x))."""

    cx: np.ndarray
    cy: np.ndarray
    tx: np.ndarray
    ty: np.ndarray
    lo: np.ndarray  # (M,) x0, x1, y0, y1, dydx0, dydx1
    hi: np.ndarray
    y_lo: np.ndarray
    y_hi: np.ndarray
    slope_lo: np.ndarray
    slope_hi: np.ndarray

    @classmethod
    def of(cls, curves: Sequence[SmoothSegmentedCurve]) -> CurveStack:
        def arr(name):
            return np.array([getattr(c, name) for c in curves], dtype=float)
        cx, cy = arr("x") @ _POWER.T, arr("y") @ _POWER.T
        u = np.linspace(0.0, 1.0, _TABLE)
        tx = _horner(u[None, None, :], cx[..., None, :])[0]
        ty = _horner(u[None, None, :], cy[..., None, :])[0]
        return cls(cx, cy, tx, ty, arr("x0"), arr("x1"), arr("y0"), arr("y1"),
                   arr("dydx0"), arr("dydx1"))

    def evaluate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Value and dy/dx at ``x`` (..., M)."""
        u, idx = self._parameter(self.cx, self.tx, x, self.lo, self.hi)
        y, dy = _horner(u, self._take(self.cy, idx))
        _, dx = _horner(u, self._take(self.cx, idx))
        slope = dy / np.where(dx == 0.0, np.finfo(float).tiny, dx)
        below, above = x < self.lo, x > self.hi
        y = np.where(below, self.y_lo + self.slope_lo * (x - self.lo), y)
        y = np.where(above, self.y_hi + self.slope_hi * (x - self.hi), y)
        slope = np.where(below, self.slope_lo, np.where(above, self.slope_hi, slope))
        return y, slope

    def inverse(self, y: np.ndarray) -> np.ndarray:
        """x where the (increasing) curve takes the value ``y`` (..., M); below ``y0``
        the curve's start ``x0`` where it is flat there."""
        lo_y, hi_y = self.y_lo, self.y_hi
        u, idx = self._parameter(self.cy, self.ty, y, lo_y, hi_y)
        x, _ = _horner(u, self._take(self.cx, idx))
        flat = self.slope_lo <= 0.0
        below = np.where(flat, self.lo, self.lo + (y - lo_y) / np.where(flat, 1.0,
                                                                        self.slope_lo))
        above = self.hi + (y - hi_y) / np.where(self.slope_hi > 0, self.slope_hi, np.inf)
        x = np.where(y < lo_y, below, x)
        return np.where(y > hi_y, above, x)

    def take(self, rows) -> CurveStack:
        """The curves of the muscles ``rows`` of the stack."""
        return CurveStack(*(getattr(self, f.name)[rows]
                             for f in dataclasses.fields(self)))

    @staticmethod
    def _take(stack: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """``stack[m, idx[..., m]]`` for a (M, S, K) stack: shape idx.shape + (K,)."""
        M = stack.shape[0]
        return stack[np.arange(M), idx]

    @staticmethod
    def _parameter(coef: np.ndarray, table: np.ndarray, value: np.ndarray, lo, hi):
        """Segment and Bezier parameter u where the coordinate with power coefficients
        ``coef`` equals ``value`` (clamped to the curve's range): a start interpolated in
        the sampled ``table``, then Newton kept inside its bracket (bisection where a
        step leaves it)."""
        vc = np.clip(value, lo, hi)
        starts = table[:, 1:, 0]  # (M, S-1) first x of every segment but the first
        idx = np.sum(vc[..., None] >= starts, axis=-1)
        seg = CurveStack._take(coef, idx)
        samples = CurveStack._take(table, idx)  # (..., T)
        k = np.clip(np.sum(samples <= vc[..., None], axis=-1) - 1, 0, _TABLE - 2)
        a = np.take_along_axis(samples, k[..., None], -1)[..., 0]
        b = np.take_along_axis(samples, k[..., None] + 1, -1)[..., 0]
        frac = np.clip((vc - a) / np.where(b > a, b - a, 1.0), 0.0, 1.0)
        ulo, uhi = k / (_TABLE - 1), (k + 1) / (_TABLE - 1)
        u = ulo + frac * (uhi - ulo)
        tol = 100.0 * np.finfo(float).eps * np.maximum(1.0, np.abs(vc))
        for _ in range(60):
            f, df = _horner(u, seg)
            r = f - vc
            done = np.abs(r) <= tol
            if np.all(done):
                break
            ulo = np.where(r < 0, u, ulo)
            uhi = np.where(r > 0, u, uhi)
            step = np.where(df > 0, u - r / np.where(df > 0, df, 1.0), -1.0)
            inside = (step > ulo) & (step < uhi)
            u = np.where(done, u, np.where(inside, step, 0.5 * (ulo + uhi)))
        return u, idx


def active_force_length_curve(p: dict) -> SmoothSegmentedCurve:
    """Millard's ``ActiveForceLengthCurve`` from its properties
    (``SmoothSegmentedFunctionFactory::createFiberActiveForceLengthCurve`` with
    ``x2 = 1`` and curviness 1, as ``ActiveForceLengthCurve::createSimTKFunction``)."""
    x0, x1 = p["min_norm_active_fiber_length"], p["transition_norm_fiber_length"]
    x2, x3 = 1.0, p["max_norm_active_fiber_length"]
    ylow, dydx, c = p["minimum_value"], p["shallow_ascending_slope"], _curviness(1.0)
    xdelta = 0.05 * x2
    xs = x2 - xdelta
    y0, dydx0 = 0.0, 0.0
    y1 = 1.0 - dydx * (xs - x1)
    dydx01 = 1.25 * (y1 - y0) / (x1 - x0)
    x01, y01 = x0 + 0.5 * (x1 - x0), y0 + 0.5 * (y1 - y0)
    x1s, y1s = x1 + 0.5 * (xs - x1), y1 + 0.5 * (1.0 - y1)
    y2, dydx2, y3, dydx3 = 1.0, 0.0, 0.0, 0.0
    x23 = (x2 + xdelta) + 0.5 * (x3 - (x2 + xdelta))
    y23 = y2 + 0.5 * (y3 - y2)
    dydx23 = (y3 - y2) / ((x3 - xdelta) - (x2 + xdelta))
    corners = [(x0, ylow, dydx0, x01, y01, dydx01, c), (x01, y01, dydx01, x1s, y1s, dydx, c),
               (x1s, y1s, dydx, x2, y2, dydx2, c), (x2, y2, dydx2, x23, y23, dydx23, c),
               (x23, y23, dydx23, x3, ylow, dydx3, c)]
    return SmoothSegmentedCurve.from_corners(corners, x0, x3, ylow, ylow, 0.0, 0.0)


def force_velocity_curve(p: dict) -> SmoothSegmentedCurve:
    """Millard's ``ForceVelocityCurve`` (``createFiberForceVelocityCurve``)."""
    fmax = p["max_eccentric_velocity_force_multiplier"]
    dydx_c, dydx_near_c = p["concentric_slope_at_vmax"], p["concentric_slope_near_vmax"]
    dydx_iso = p["isometric_slope"]
    dydx_e, dydx_near_e = p["eccentric_slope_at_vmax"], p["eccentric_slope_near_vmax"]
    cc, ce = _curviness(p["concentric_curviness"]), _curviness(p["eccentric_curviness"])
    xc, yc = -1.0, 0.0
    xnc = -0.9
    ync = yc + 0.5 * dydx_near_c * (xnc - xc) + 0.5 * dydx_c * (xnc - xc)
    xe, ye = 1.0, fmax
    xne = 0.9
    yne = ye + 0.5 * dydx_near_e * (xne - xe) + 0.5 * dydx_e * (xne - xe)
    corners = [(xc, yc, dydx_c, xnc, ync, dydx_near_c, cc),
               (xnc, ync, dydx_near_c, 0.0, 1.0, dydx_iso, cc),
               (0.0, 1.0, dydx_iso, xne, yne, dydx_near_e, ce),
               (xne, yne, dydx_near_e, xe, ye, dydx_e, ce)]
    return SmoothSegmentedCurve.from_corners(corners, xc, xe, yc, ye, dydx_c, dydx_e)


def fiber_force_length_curve(p: dict) -> SmoothSegmentedCurve:
    """Millard's ``FiberForceLengthCurve`` (``createFiberForceLengthCurve``); without
    the optional stiffnesses and curviness, ``FiberForceLengthCurve::ensureCurveUpToDate``'s
    ``k_iso = 2 / (e1 - e0)``, ``k_low = 0.2``, curviness 0.75."""
    e0, e1 = p["strain_at_zero_force"], p["strain_at_one_norm_force"]
    k_iso = p.get("stiffness_at_one_norm_force", 2.0 / (e1 - e0))
    k_low = p.get("stiffness_at_low_force", 0.2)
    c = _curviness(p.get("curviness", 0.75))
    x_zero, x_iso = 1.0 + e0, 1.0 + e1
    dx = min(0.1 * (1.0 / k_iso), 0.1 * (x_iso - x_zero))
    x_low = x_zero + dx
    x_foot = x_zero + 0.5 * (x_low - x_zero)
    y_low = k_low * (x_low - x_foot)
    corners = [(x_zero, 0.0, 0.0, x_low, y_low, k_low, c),
               (x_low, y_low, k_low, x_iso, 1.0, k_iso, c)]
    return SmoothSegmentedCurve.from_corners(corners, x_zero, x_iso, 0.0, 1.0, 0.0, k_iso)


def tendon_force_length_curve(p: dict) -> SmoothSegmentedCurve:
    """Millard's ``TendonForceLengthCurve`` (``createTendonForceLengthCurve``); without
    the optional values, ``TendonForceLengthCurve::ensureCurveUpToDate``'s
    ``k_iso = 1.375 / e_iso``, toe force 2/3, curviness 0.5."""
    e_iso = p["strain_at_one_norm_force"]
    k_iso = p.get("stiffness_at_one_norm_force", 1.375 / e_iso)
    f_toe = p.get("norm_force_at_toe_end", 2.0 / 3.0)
    c = _curviness(p.get("curviness", 0.5))
    x_iso = 1.0 + e_iso
    x_toe = (f_toe - 1.0) / k_iso + x_iso
    x_foot = 1.0 + (x_toe - 1.0) / 10.0
    y_toe_mid = 0.5 * f_toe
    x_toe_mid = (y_toe_mid - 1.0) / k_iso + x_iso
    dydx_toe_mid = y_toe_mid / (x_toe_mid - x_foot)
    x_ctrl = x_foot + 0.5 * (x_toe_mid - x_foot)
    y_ctrl = dydx_toe_mid * (x_ctrl - x_foot)
    corners = [(1.0, 0.0, 0.0, x_ctrl, y_ctrl, dydx_toe_mid, c),
               (x_ctrl, y_ctrl, dydx_toe_mid, x_toe, f_toe, k_iso, c)]
    return SmoothSegmentedCurve.from_corners(corners, 1.0, x_toe, 0.0, f_toe, 0.0, k_iso)


def millard_curves(params: dict) -> tuple[SmoothSegmentedCurve, ...]:
    """The four curves of one Millard muscle, with the changes
    ``Millard2012EquilibriumMuscle::extendFinalizeFromProperties`` makes."""
    curves = {k: {**v, **params.get(k, {})} for k, v in MILLARD_CURVE_DEFAULTS.items()}
    fal, fv = curves["ActiveForceLengthCurve"], curves["ForceVelocityCurve"]
    damped = params.get("fiber_damping", 0.1) >= MIN_DAMPING
    if not params.get("ignore_tendon_compliance", False) and not damped:
        fal["minimum_value"] = max(fal["minimum_value"], 0.1)
        fv["concentric_slope_at_vmax"] = max(fv["concentric_slope_at_vmax"],
                                             0.5 * fv["concentric_slope_near_vmax"])
        fv["eccentric_slope_at_vmax"] = max(fv["eccentric_slope_at_vmax"],
                                            0.5 * fv["eccentric_slope_near_vmax"])
    else:
        fal["minimum_value"] = min(fal["minimum_value"], 0.0)
        fv["concentric_slope_at_vmax"] = min(fv["concentric_slope_at_vmax"], 0.0)
        fv["eccentric_slope_at_vmax"] = min(fv["eccentric_slope_at_vmax"], 0.0)
    return (active_force_length_curve(fal), force_velocity_curve(fv),
            fiber_force_length_curve(curves["FiberForceLengthCurve"]),
            tendon_force_length_curve(curves["TendonForceLengthCurve"]))
