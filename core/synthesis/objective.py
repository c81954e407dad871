"""The objective functions the optimiser sees: criterion plus penalties, or stability.

``criterion`` stage (paper, section 3.7)
    ``J(x) / J_ref + P(x) [+ b S_margin(x) / S_unit]``: the criterion over its value on the
    starting trajectory plus the penalties of :mod:`.criteria` (floor, joint ranges,
    closed-chain misses), each integrated over time and divided by the duration, and,
    with a balance weight ``b > 0``, the stability term below: the optimum is then sought
    among motions that keep their balance, rather than balance restored afterwards.
``feasibility`` stage (before the criterion, where the starting trajectory asks the legs
    for a pose they cannot reach)
    ``P(x) + mu |x|^2``: the penalties alone, with the same small pull towards zero.
``stability`` stage (section 4.3)
    ``S_margin(x) / S_unit + P(x) + mu |x - x_opt|^2``: the integral of the stability value
    made smooth and required to hold a margin inside the support area
    (:mod:`.support`), in units of ``S_unit = m g (1 cm) (duration)``, plus the same
    penalties and a small pull (``mu = 1e-3``) towards the optimal coefficients so that
    the stabilised motion stays the optimal one where it was stable already.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..progress import CancelToken
from .criteria import SampleModel
from .gradient import (
    PerSample,
    gradient_through_basis,
    moving_coordinates,
    per_sample,
    sample_jacobians,
    switch_sensitivity,
)
from .state import EvalGrid, MotionEvaluator
from .support import support_distance, support_function, support_margin

__all__ = ["Evaluation", "Objective", "SQUARE_ROOT_FLOOR", "STABILITY_PULL", "ZMP_STEP",
           "inverse_hessian", "zmp_support_distance"]

STABILITY_PULL = 1e-3
#: Step of the central differences of the smooth ZMP distance in the ZMP, m
#: (:func:`zmp_support_distance`).
ZMP_STEP = 1e-5
MAX_FIRST_STEP = 2.0  # optimiser units (0.05 rad or 0.01 m each)
#: Added under the square roots of the penalties and stability values
#: (:meth:`Objective.least_squares`), so that their derivatives stay finite.
SQUARE_ROOT_FLOOR = 1e-12


@dataclass
class Evaluation:
    """One evaluation of an objective."""

    x: np.ndarray
    value: float
    gradient: np.ndarray
    parts: dict = field(default_factory=dict)
    per_sample: dict = field(default_factory=dict)


class Objective:
    """``f(x), grad f(x)`` for scipy, with a cache of the last evaluation.

    Parameters
    ----------
    evaluator : MotionEvaluator
    samples : SampleModel
    grid : EvalGrid
    stage : {"criterion", "stability", "feasibility"}
    reference : float, optional
        ``J_ref`` (criterion stage); default: the value at ``x = 0`` (computed on first use).
    anchor : ndarray, optional
        ``x_opt`` for the stability stage's pull.
    margin : float
        m, for the stability stage.
    balance_weight : float
        Weight of the stability term ``S_margin / S_unit`` added to the criterion stage
        (0: the criterion alone, as the paper).
    cancel : CancelToken, optional
        Checked at every evaluation.
    """

    def __init__(self, evaluator: MotionEvaluator, samples: SampleModel, grid: EvalGrid, *,
                 stage: str = "criterion", reference: float | None = None,
                 anchor: np.ndarray | None = None, margin: float = 0.01,
                 balance_weight: float = 0.0,
                 cancel: CancelToken | None = None) -> None:
        if stage not in ("criterion", "stability", "feasibility"):
            raise ValueError(f"unknown stage {stage!r}")
        self.evaluator = evaluator
        self.samples = samples
        self.grid = grid
        # the feet's capacity depends on the grid and the support phases alone
        self.capacity = samples.capacity(grid.times, grid.targets.contact)
        self.stage = stage
        self.reference = reference
        self.anchor = anchor
        self.margin = float(margin)
        self.balance_weight = float(balance_weight)
        self.cancel = cancel or CancelToken()
        layout = evaluator.layout
        self.scale = layout.scale
        self.duration = layout.end - layout.start
        self.coords = moving_coordinates(evaluator, grid)
        self.unit_s = evaluator.layout.model.mass * 9.80665 * 0.01 * self.duration
        self.evaluations = 0
        self.last: Evaluation | None = None
        self._cache: dict = {}
        self._want_residuals = False
        self._residual_pass: tuple | None = None
        if self.stage == "criterion" and self.reference is None:
            self.reference = 1.0
            self.reference = max(self.raw_criterion(np.zeros(layout.n_unknowns)), 1e-12)

    # ------------------------------------------------------------------ per-sample
    def _outputs(self, q, qd, qdd, contact, residual, load_jacobian=None, copies=None,
                 capacity=None) -> dict:
        sm = self.samples
        muscles = self.stage == "criterion" and sm.uses_muscles
        out = sm.evaluate(q, qd, qdd, contact, muscles=muscles, load_jacobian=load_jacobian,
                          copies=copies, capacity=capacity)
        d = {"P": sm.penalty(q, out, residual, contact)}
        if self.stage == "criterion":
            d["L"] = sm.integrand(out)
            if sm.criterion == "torque-change":
                d["tau"] = out.tau[:, sm.joints]
            if self._want_residuals:
                d["r"] = sm.residuals(out)
        if self.stage == "stability" or (self.stage == "criterion" and self.balance_weight):
            g = zmp_support_distance(sm, q, out, sm.supporting(contact, capacity), copies)
            d["s"] = support_margin(g, out.vertical_force, self.margin)
        return d

    def reset(self) -> None:
        """Forget the cached evaluations (the next ones solve the closed chain afresh from
        the grid's current starting guess)."""
        self._cache.clear()

    def raw_criterion(self, x: np.ndarray) -> float:
        """The criterion J (not normalised, no penalties) at ``x``."""
        ev = self.evaluate(x, gradient=False)
        return ev.parts["criterion"]

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, x: np.ndarray, gradient: bool = True) -> Evaluation:
        """Value, gradient and their parts at ``x``."""
        self.cancel.check()
        x = np.asarray(x, dtype=float)
        hit = self._cache.get(x.tobytes())
        if hit is not None and (not gradient or hit.gradient.size):
            return hit
        self.evaluations += 1
        ev = self.evaluator
        c = self.scale * x
        if gradient:
            sw_state, _, sw_coords, sw_deriv = switch_sensitivity(ev, c)
        else:
            sw_state, sw_coords, sw_deriv = ev.switch_state(c), None, None
        z = ev.independent(self.grid, c, sw_state)
        base = ev.solve(self.grid, z)
        coords = self.coords if gradient else self.coords[:, :0]
        ps = per_sample(ev, self.grid, z, base, self._outputs, coords,
                        capacity=self.capacity)
        if self._want_residuals:
            self._residual_pass = (ps, (sw_coords, sw_deriv) if sw_deriv is not None
                                   else None)
        else:
            self._residual_pass = None
        w = self.grid.grid.weights
        parts: dict = {}
        value = float(np.sum(w * ps.values["P"])) / self.duration
        parts["penalty"] = value
        dz = w[:, None, None] * ps.derivative["P"] / self.duration
        if self.stage == "criterion":
            crit = float(np.sum(w * ps.values["L"]))
            dcrit = w[:, None, None] * ps.derivative["L"]
            if "tau" in ps.values:
                tc, dtc_dtau = _torque_change(self.grid.times, ps.values["tau"])
                crit += tc
                dcrit = dcrit + np.einsum("tj,tdpj->tdp", dtc_dtau, ps.derivative["tau"])
            parts["criterion"] = crit
            value += crit / self.reference
            dz = dz + dcrit / self.reference
            if self.balance_weight:
                S = float(np.sum(w * ps.values["s"]))
                parts["stability_margin"] = S
                value += self.balance_weight * S / self.unit_s
                dz = dz + (self.balance_weight * w[:, None, None] * ps.derivative["s"]
                           / self.unit_s)
        elif self.stage == "stability":
            S = float(np.sum(w * ps.values["s"]))
            parts["stability_margin"] = S
            value += S / self.unit_s
            dz = dz + w[:, None, None] * ps.derivative["s"] / self.unit_s
        if self.stage != "criterion" and self.anchor is not None:
            dx = x - self.anchor
            value += STABILITY_PULL * float(dx @ dx)
        grad = np.zeros(0)
        if gradient:
            grad = gradient_through_basis(ev, self.grid, coords, dz,
                                          (sw_coords, sw_deriv) if sw_deriv is not None
                                          else None) * self.scale
            if self.stage != "criterion" and self.anchor is not None:
                grad = grad + 2.0 * STABILITY_PULL * (x - self.anchor)
        values = dict(ps.values)
        values["_switch"] = sw_state
        result = Evaluation(x.copy(), value, grad, parts, values)
        self.last = result
        self._cache[x.tobytes()] = result
        while len(self._cache) > 8:
            self._cache.pop(next(iter(self._cache)))
        return result

    def _residual_evaluation(self, x: np.ndarray) -> tuple[Evaluation, PerSample, tuple | None]:
        """The evaluation at ``x`` with the per-sample residuals and their derivatives
        (:meth:`.criteria.SampleModel.residuals`), and the switch states' sensitivity; the
        last one is kept, so that the Gauss-Newton inverse and a least-squares step at
        the same point share one pass."""
        x = np.asarray(x, dtype=float)
        key = x.tobytes()
        if self._residual_pass is not None and self._residual_pass[0] == key:
            return self._residual_pass[1:]
        self._cache.pop(key, None)
        self._want_residuals = True
        try:
            evaluation = self.evaluate(x)
        finally:
            self._want_residuals = False
        ps, switch = self._residual_pass
        self._residual_pass = (key, evaluation, ps, switch)
        return evaluation, ps, switch

    def _residual_jacobians(self, ps: PerSample, switch, key: str) -> np.ndarray:
        """``d output_t / dx`` (T, K, n_x) of the per-sample output ``key`` (T, K)."""
        Z = sample_jacobians(self.evaluator, self.grid, self.coords, switch) * self.scale
        # einsum, not a batched matmul: OpenBLAS's threads on a busy two-core machine
        # took 208 ms for the squat's residuals against einsum's 35 ms (2026-12-24)
        return np.einsum("tdpk,tdpc->tkc", ps.derivative[key], Z)

    def gauss_newton_inverse(self, x: np.ndarray) -> np.ndarray | None:
        """An initial inverse Hessian for BFGS: the Gauss-Newton approximation
        ``2 sum_t w_t J_t' J_t / J_ref`` of the criterion written as a sum of squares
        (:meth:`.criteria.SampleModel.residuals`), its eigenvalues floored at 1e-4 of the
        largest, and scaled down where its first step would exceed
        :data:`MAX_FIRST_STEP`; None where the criterion is not a sum of squares (muscle
        work) or outside the criterion stage.
        """
        if self.stage != "criterion" or self.samples.criterion == "muscle-work":
            return None
        evaluation, ps, _switch = self._residual_evaluation(x)
        w = self.grid.grid.weights
        if self.samples.criterion == "torque-change":
            A = self._residual_jacobians(ps, _switch, "tau")  # dtau_t / dx
            dt = np.diff(self.grid.times)
            A = (A[1:] - A[:-1]) / np.sqrt(dt)[:, None, None]
            H = 2.0 * np.einsum("tkc,tke->ce", A, A)
        else:
            A = self._residual_jacobians(ps, _switch, "r")  # dr_t / dx
            H = 2.0 * np.einsum("t,tkc,tke->ce", w, A, A)
        return inverse_hessian(0.5 * (H + H.T) / self.reference, evaluation.gradient)

    def least_squares(self, x: np.ndarray) -> tuple[Evaluation, np.ndarray, np.ndarray] | None:
        """The criterion stage's objective as a sum of squares, ``f(x) = |r(x)|^2``, with
        the Jacobian of ``r``: the criterion's residuals
        (:meth:`.criteria.SampleModel.residuals`) times ``sqrt(w_t / J_ref)`` (torque
        change: the torques' differences over ``sqrt(dt J_ref)``), and each sample's
        penalties and (with a balance weight) stability value, both sums of squared
        hinges, by their square roots ``sqrt(w_t P_t / duration)`` and
        ``sqrt(b w_t s_t / S_unit)`` (as :func:`.optimise.run_gauss_newton` takes the
        penalties; 1e-12 under the roots keeps their derivatives finite).

        Returns
        -------
        (Evaluation, r (R,), J (R, n_x)), or None outside the criterion stage or for
        the muscle work (not a sum of squares).
        """
        if self.stage != "criterion" or self.samples.criterion == "muscle-work":
            return None
        evaluation, ps, switch = self._residual_evaluation(x)
        w = self.grid.grid.weights
        v = ps.values
        r, J = [], []
        if self.samples.criterion == "torque-change":
            dt = np.sqrt(np.diff(self.grid.times) * self.reference)[:, None]
            A = self._residual_jacobians(ps, switch, "tau")
            r.append(((v["tau"][1:] - v["tau"][:-1]) / dt).ravel())
            J.append(((A[1:] - A[:-1]) / dt[..., None]).reshape(-1, A.shape[-1]))
        else:
            root_w = np.sqrt(w / self.reference)[:, None]
            A = self._residual_jacobians(ps, switch, "r")
            r.append((root_w * v["r"]).ravel())
            J.append((root_w[..., None] * A).reshape(-1, A.shape[-1]))
        roots = [("P", w / self.duration)]
        if self.balance_weight:
            roots.append(("s", self.balance_weight * w / self.unit_s))
        for key, weight in roots:
            root = np.sqrt(np.clip(v[key], 0.0, None) + SQUARE_ROOT_FLOOR)
            dv = self._residual_jacobians(
                PerSample(v, {key: ps.derivative[key][..., None]}), switch, key)[:, 0]
            r.append(np.sqrt(weight) * root)
            J.append((np.sqrt(weight) / (2.0 * root))[:, None] * dv)
        return evaluation, np.concatenate(r), np.vstack(J)

    def accept(self, x: np.ndarray) -> Evaluation:
        """Make the solution at ``x`` (an accepted iterate) the closed-chain IK's starting
        guess for the evaluations that follow."""
        x = np.asarray(x, dtype=float)
        ev = self._cache.get(x.tobytes()) or self.evaluate(x, gradient=False)
        self.grid.set_guess(ev.per_sample["_state"])
        return ev

    def __call__(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        ev = self.evaluate(x)
        return ev.value, ev.gradient


def inverse_hessian(H: np.ndarray, gradient: np.ndarray) -> np.ndarray:
    """BFGS's initial inverse Hessian from a Gauss-Newton Hessian ``H`` (n, n): its
    eigenvalues floored at 1e-4 of the largest, scaled down where its first step
    ``-inv gradient`` would exceed :data:`MAX_FIRST_STEP` (optimiser units)."""
    vals, vecs = np.linalg.eigh(H)
    floor = 1e-4 * max(vals.max(initial=0.0), 1e-12)
    inv = (vecs / np.maximum(vals, floor)) @ vecs.T
    inv = 0.5 * (inv + inv.T)
    # the first step, -inv g, is kept within MAX_FIRST_STEP units (a few degrees)
    step = float(np.linalg.norm(inv @ gradient))
    if step > MAX_FIRST_STEP:
        inv *= MAX_FIRST_STEP / step
    return inv


def zmp_support_distance(sm: SampleModel, q: np.ndarray, out, contact: np.ndarray,
                         copies: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """:func:`.support.smooth_signed_distance` of each row's ZMP (F,), m.

    With ``copies`` (``(base_of, is_base)``, see :func:`.gradient.per_sample`), a copy
    whose sole points are its base row's (a perturbed rate or acceleration, or a
    coordinate that moves no foot: only the ZMP moves) gets the base's distance plus its
    gradient in the ZMP
    times the ZMP's move, the gradient by central differences of
    :data:`ZMP_STEP` along two horizontal axes at the base rows: four rows per sample
    instead of one per such copy. That is the distance to first order in the move, as
    the forward difference of the exact distance is (its error is second order in the
    move, here third in the differences' step).
    """
    def support(rows):
        sole = out.sole[rows]
        return support_function(sole, sole @ sm.up, contact[rows][:, sm._owner], sm.floor,
                                sm.tolerance, sm.up)

    F = q.shape[0]
    if copies is None:
        return support_distance(out.zmp, support(np.arange(F)), sm.up)
    base_of, is_base = copies
    finite = np.isfinite(out.zmp).all(axis=1)
    same = (~is_base & (out.sole == out.sole[base_of]).all(axis=(1, 2)) & finite
            & finite[base_of] & (contact == contact[base_of]).all(axis=1))
    if not same.any():
        return support_distance(out.zmp, support(np.arange(F)), sm.up)
    other = np.flatnonzero(~same)  # the base rows among them
    bases = np.unique(base_of[same])
    axes = _horizontal_axes(sm.up)  # (2, 3)
    steps = ZMP_STEP * np.array([[1.0], [-1.0]])[:, None, :, None] * axes[None, :, None, :]
    shifted = out.zmp[bases][None, None] + steps  # (2 signs, 2 axes, B, 3)
    # the shifted ZMPs stand on their base rows' soles: one support function each
    h = support(other)
    at = np.empty(F, dtype=int)
    at[other] = np.arange(other.size)
    g_all = support_distance(np.concatenate([out.zmp[other], shifted.reshape(-1, 3)]),
                             np.concatenate([h, np.tile(h[at[bases]], (4, 1))]), sm.up)
    g = np.empty(F)
    g[other] = g_all[:other.size]
    shift = g_all[other.size:].reshape(2, 2, bases.size)
    gradient = np.zeros((F, 2))
    gradient[bases] = ((shift[0] - shift[1]) / (2.0 * ZMP_STEP)).T
    rows = np.flatnonzero(same)
    b = base_of[rows]
    move = (out.zmp[rows] - out.zmp[b]) @ axes.T  # (S, 2)
    g[rows] = g[b] + np.sum(gradient[b] * move, axis=1)
    return g


def _horizontal_axes(up: np.ndarray) -> np.ndarray:
    """Two orthonormal axes perpendicular to ``up`` (3,), shape (2, 3)."""
    trial = np.eye(3)[np.argmin(np.abs(up))]
    e0 = trial - up * (trial @ up)
    e0 /= np.linalg.norm(e0)
    return np.stack((e0, np.cross(up, e0)))


def _torque_change(times: np.ndarray, tau: np.ndarray) -> tuple[float, np.ndarray]:
    """``sum_k |tau_{k+1} - tau_k|^2 / dt_k`` and its gradient in each sample's torques."""
    dt = np.diff(times)
    d = np.diff(tau, axis=0)
    value = float(np.sum(np.sum(d * d, axis=1) / dt))
    g = np.zeros_like(tau)
    term = 2.0 * d / dt[:, None]
    g[1:] += term
    g[:-1] -= term
    return value, g





class StabilityConstraints:
    """Per-sample ZMP distances and penalties with their derivatives, for the
    Gauss-Newton stages (:func:`.optimise.run_gauss_newton`): at each sample ``t`` the
    constraint
    ``g_t(x) + margin <= 0`` (the smooth signed distance of the ZMP beyond the support
    polygon, :func:`.support.smooth_signed_distance`; zero stability value once it holds),
    and the penalties ``P(x)`` of the criterion stage, with exact-through-the-basis
    derivatives of both.
    """

    def __init__(self, evaluator: MotionEvaluator, samples: SampleModel, grid: EvalGrid, *,
                 margin: float | np.ndarray = 0.01, cancel: CancelToken | None = None) -> None:
        self.evaluator = evaluator
        self.samples = samples
        self.grid = grid
        self.capacity = samples.capacity(grid.times, grid.targets.contact)
        self.margin = np.asarray(margin, dtype=float)  # m, or one per sample (T,)
        self.cancel = cancel or CancelToken()
        self.scale = evaluator.layout.scale
        self.duration = evaluator.layout.end - evaluator.layout.start
        self.coords = moving_coordinates(evaluator, grid)
        self.evaluations = 0
        self._cache: dict = {}

    def _outputs(self, q, qd, qdd, contact, residual, load_jacobian=None, copies=None,
                 capacity=None):
        sm = self.samples
        out = sm.evaluate(q, qd, qdd, contact, muscles=False, load_jacobian=load_jacobian,
                          copies=copies, capacity=capacity)
        g = zmp_support_distance(sm, q, out, sm.supporting(contact, capacity), copies)
        return {"g": g, "P": sm.penalty(q, out, residual, contact)}

    def evaluate(self, x: np.ndarray) -> dict:
        """At ``x``: ``g`` (T,), ``dg`` (T, n_x), ``P`` (float), ``dP`` (n_x,), and the
        per-sample parts of ``P``, ``Pt`` (T,) and ``dPt`` (T, n_x) (``P = sum Pt``)."""
        key = np.asarray(x, dtype=float).tobytes()
        if key in self._cache:
            return self._cache[key]
        self.cancel.check()
        self.evaluations += 1
        ev = self.evaluator
        c = self.scale * np.asarray(x, dtype=float)
        sw_state, _, sw_coords, sw_deriv = switch_sensitivity(ev, c)
        z = ev.independent(self.grid, c, sw_state)
        base = ev.solve(self.grid, z)
        ps = per_sample(ev, self.grid, z, base, self._outputs, self.coords,
                        capacity=self.capacity)
        switch = (sw_coords, sw_deriv) if sw_deriv is not None else None
        Z = sample_jacobians(ev, self.grid, self.coords, switch) * self.scale
        w = self.grid.grid.weights / self.duration
        dPt = w[:, None] * np.einsum("tdp,tdpc->tc", ps.derivative["P"], Z)
        out = {
            "g": ps.values["g"],
            "dg": np.einsum("tdp,tdpc->tc", ps.derivative["g"], Z),
            "P": float(np.sum(w * ps.values["P"])),
            "dP": dPt.sum(axis=0),
            "Pt": w * ps.values["P"],
            "dPt": dPt,
            "state": base,
            "switch": sw_state,
        }
        self._cache = {key: out}
        return out

    def reset(self) -> None:
        """Forget the cached evaluation (the next one solves the closed chain afresh from
        the grid's current starting guess)."""
        self._cache = {}

    def accept(self, x: np.ndarray) -> None:
        """Warm-start the closed-chain IK from the solution at ``x``."""
        ev = self.evaluate(x)
        self.grid.set_guess(ev["state"])
