"""Value and gradient of an integral criterion over the trajectory coefficients.

The criteria are integrals of per-sample quantities: ``J = sum_t w_t L(y_t)`` (or, for the
torque change, a function of consecutive samples' torques), where the sample's state
``y_t`` depends on the unknowns ``x`` only through the values, rates and accelerations of
its independent coordinates, ``z_t`` -- closed-chain IK, inverse dynamics and muscle force
prediction all act sample by sample. So the chain rule splits the gradient into

- ``dJ/dz_t``: per-sample derivatives, by forward differences of the per-sample
  computation -- one perturbed copy of each sample per independent quantity that moves
  with the unknowns at that sample (3 x the number of such coordinates), all samples and
  all copies evaluated in one vectorised batch. Their number does not grow with the
  number of harmonics or unknowns;
- ``dz_t/dx``: exact, the constant matrices of the trajectory basis
  (:class:`.trajectory.Basis`), plus, for a swing leg, the dependence of its boundary values
  on the closed-chain state at the contact events, whose own per-sample derivatives come
  from the same finite differences on the switch grid.

So one gradient costs about ``1 + 3 p`` evaluations of the per-sample computation on the
grid (p independent coordinates with unknowns), not ``1 + n_unknowns`` of the whole
motion as blind finite differences over every coefficient would.

The step of the differences is ``1e-6 (1 + |z|)`` (rad, rad/s, rad/s^2 or m ...); the
closed-chain IK is solved to 1e-12 for every copy, warm-started from the unperturbed
solution, so the differences are not swamped by solver noise. The values of coordinates
that move a foot down (the closed chain's dependent coordinates move with them) take
central differences of a hundredth of that step instead, one more copy each, where their
closed chain is curved on the step's scale (:func:`curvature`: the copy's second-order
move over its first-order one, the forward difference's relative error, above
:data:`CURVATURE_LIMIT`, 1e-4; the accelerations' error is about ten times the
positions', so about 1e-3 there): near a straight stance knee the dependent
coordinates' rates and accelerations vary on the scale of the distance to full
extension. On the paper's child at its foot-strike (knee 0.0057 rad
from straight, 7 um of pelvis height from it; d knee / d pelvis_ty 389 rad/m, of its
acceleration 1.27e7 rad/s^2 per m) the forward difference of 1.7e-6 m was 3 % off in
the knee's derivative and 26 % in its acceleration's, and the criterion stage's
gradient 11 % off its central differences; now 2e-6 (the copies' first-order error,
``O(h^2)`` alike at ``+h`` and ``-h``, cancels; their IK error, at most 1e-12 in the
feet's poses, stays below 1e-4 of a derivative of order one). Elsewhere the forward
differences stand (measured 2026-12-24 on the benchmark's squat, knees 70 to 8 degrees:
the largest curvature 1.8e-4, at 4 of 156 copies, the rest below 1e-5; the gradient
within 1e-6 of all-central differences' and 213 instead of 289 ms an evaluation).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .contact import full_state
from .layout import BOUNDARY, SWITCH
from .state import Copies, EvalGrid, MotionEvaluator, State

__all__ = ["CENTRAL_FRACTION", "CURVATURE_LIMIT", "FD_STEP", "PerSample", "Perturbations",
           "gradient_through_basis", "jacobian_through_basis", "moving_coordinates",
           "per_sample", "perturbations", "sample_jacobians", "switch_sensitivity"]

FD_STEP = 1e-6
#: Copies of the values that move a foot down whose closed chain's second-order move is
#: more than this fraction of the first-order one (:func:`curvature`) take central
#: differences (see the module docstring).
CURVATURE_LIMIT = 1e-4
#: The central differences' step of the values that move a foot down, as a fraction of
#: the forward differences' (see the module docstring).
CENTRAL_FRACTION = 0.01


@dataclass
class PerSample:
    """Per-sample values at the base rows and their derivatives.

    Attributes
    ----------
    values : dict of str to ndarray (T, ...)
        Each output at the unperturbed samples.
    derivative : dict of str to ndarray (T, 3, P, ...)
        ``d output / d z[kind, coordinate]`` for each sample's P moving coordinates (zero
        for padding).
    """

    values: dict
    derivative: dict


@dataclass
class Perturbations:
    """The moving independent coordinates of each sample and the perturbed copies.

    Attributes
    ----------
    coords : ndarray of int, shape (T, P)
        Coordinate index of each sample's moving coordinates, -1 for padding.
    rows, kinds, slots : ndarray of int, shape (C,)
        For each copy: its sample, which of q/qd/qdd is perturbed, which of the P.
    steps : ndarray, shape (C,)
    """

    coords: np.ndarray
    rows: np.ndarray
    kinds: np.ndarray
    slots: np.ndarray
    steps: np.ndarray


def moving_coordinates(evaluator: MotionEvaluator, g: EvalGrid) -> np.ndarray:
    """For each row of ``g``: the independent coordinates there whose trajectory depends on
    the unknowns (a segment with coefficients, or with boundary values from the switch
    states), padded with -1, shape (T, P)."""
    T = g.guess.shape[0]
    moving = [[] for _ in range(T)]
    for seg, rows in zip(evaluator.layout.segments, g.grid.rows, strict=True):
        has = (seg.coefficients.stop > seg.coefficients.start
               or seg.start_source[0] == SWITCH or seg.end_source[0] == SWITCH)
        if not has:
            continue
        for r in rows:
            if not g.dependent[r, seg.coordinate] and seg.coordinate not in moving[r]:
                moving[r].append(seg.coordinate)
    P = max((len(m) for m in moving), default=0)
    out = -np.ones((T, max(P, 0)), dtype=int)
    for r, m in enumerate(moving):
        out[r, :len(m)] = m
    return out


def perturbations(coords: np.ndarray, z: np.ndarray, step: float = FD_STEP) -> Perturbations:
    """Copies: every (sample, kind, moving coordinate)."""
    T, P = coords.shape
    r, s = np.nonzero(coords >= 0)
    rows = np.tile(r, 3)
    slots = np.tile(s, 3)
    kinds = np.repeat(np.arange(3), r.size)
    c = coords[rows, slots]
    steps = step * (1.0 + np.abs(z[kinds, rows, c]))
    return Perturbations(coords, rows, kinds, slots, steps)


def per_sample(evaluator: MotionEvaluator, g: EvalGrid, z: np.ndarray, base: State,
               outputs: Callable, coords: np.ndarray | None = None,
               step: float = FD_STEP, capacity: np.ndarray | None = None) -> PerSample:
    """Outputs at the base rows and their finite-difference derivatives in ``z``
    (forward; central for the values that move a foot down where its closed chain is
    curved, see the module docstring).

    Parameters
    ----------
    evaluator : MotionEvaluator
    g : EvalGrid
    z : ndarray, shape (3, T, n)
        The trajectory values that gave ``base``.
    base : State
    outputs : callable
        ``outputs(q_full, qd_full, qdd_full, contact, residual, load_jacobian=...,
        copies=(base_of, is_base), capacity=...) -> dict`` of per-row arrays (F, ...), for
        any batch of rows (the first T are the base rows, the others their perturbed
        copies); ``capacity`` is the feet's (:func:`.floor.load_capacity`).
    coords : ndarray, shape (T, P), optional
        Default :func:`moving_coordinates`.
    capacity : ndarray, shape (T, n_f), optional
        The feet's capacity at the base rows (:meth:`.criteria.SampleModel.capacity`),
        passed on to ``outputs`` for every row.
    """
    coords = moving_coordinates(evaluator, g) if coords is None else coords
    pert = perturbations(coords, z, step)
    T, n = base.q.shape
    cc = coords[pert.rows, pert.slots]
    copies = evaluator.solve_copies(g, base, Copies(pert.rows, pert.kinds, cc, pert.steps))
    # values that move a foot down where the closed chain is curved on the step's scale:
    # central differences of CENTRAL_FRACTION of the step (the module docstring); their
    # copies at +h replace pert's own, those at -h come last
    moved = np.flatnonzero((pert.kinds == 0) & (evaluator.moves_foot[cc]
                                                & g.targets.contact[pert.rows]).any(axis=1))
    mirror = moved[curvature(base.q[pert.rows[moved]], copies.q[moved],
                             copies.linear[moved]) > CURVATURE_LIMIT]
    steps = pert.steps.copy()
    steps[mirror] *= CENTRAL_FRACTION
    c_rows = np.concatenate([pert.rows, pert.rows[mirror]])
    if mirror.size:
        fine = evaluator.solve_copies(g, base, Copies(
            np.tile(pert.rows[mirror], 2), np.zeros(2 * mirror.size, dtype=int),
            np.tile(cc[mirror], 2), np.concatenate([steps[mirror], -steps[mirror]])))
        copies = _joined(copies, mirror, fine)
    rows_all = np.concatenate([np.arange(T), c_rows])
    q = np.concatenate([base.q, copies.q])
    qd = np.concatenate([base.qd, copies.qd])
    qdd = np.concatenate([base.qdd, copies.qdd])
    residual = np.concatenate([base.residual, copies.residual])
    full = full_state(evaluator.layout.model, q, qd, qdd)
    load = np.concatenate([base.load_jacobian, copies.load_jacobian])
    base_of = rows_all
    is_base = np.zeros(base_of.size, dtype=bool)
    is_base[:T] = True
    out = outputs(*full, g.targets.contact[rows_all], residual, load_jacobian=load,
                  copies=(base_of, is_base),
                  capacity=None if capacity is None else capacity[rows_all])
    values, derivative = {}, {}
    P, C = coords.shape[1], pert.rows.size
    width = steps.copy()
    width[mirror] *= 2.0
    for key, arr in out.items():
        arr = np.asarray(arr, dtype=float)
        b = arr[:T]
        values[key] = b
        lower = b[pert.rows]
        lower[mirror] = arr[T + C:]
        d = np.zeros((T, 3, P) + arr.shape[1:])
        d[pert.rows, pert.kinds, pert.slots] = (arr[T:T + C] - lower) / width.reshape(
            (-1,) + (1,) * (arr.ndim - 1))
        derivative[key] = d
    values["_state"] = base
    values["_full"] = tuple(f[:T] for f in full)
    return PerSample(values, derivative)


def curvature(q_base: np.ndarray, q: np.ndarray, q_linear: np.ndarray) -> np.ndarray:
    """How far perturbed copies' closed-chain positions are from linear in their step (F,):
    ``max_j |q_j - q_linear_j| / max_j |q_linear_j - q_base_j|``, the second-order part of
    the move over its first-order part, which is the forward difference's relative error
    in the derivative (``h q''/2`` over ``q'``). Zero for copies whose positions are
    linear in the step (no closed chain moved).

    Parameters
    ----------
    q_base, q, q_linear : ndarray, shape (F, n)
        The base rows' positions, the copies' solved positions and their first-order
        prediction (:attr:`.state.State.linear`), rad or m.
    """
    first = np.abs(q_linear - q_base).max(axis=1, initial=0.0)
    second = np.abs(q - q_linear).max(axis=1, initial=0.0)
    return np.where(first > 0.0, second / np.where(first > 0.0, first, 1.0), 0.0)


def _joined(copies: State, at: np.ndarray, fine: State) -> State:
    """``copies`` with the rows ``at`` replaced by the first half of ``fine``'s rows and its
    second half appended (the fields :func:`per_sample` uses)."""
    m = at.size

    def join(a, b):
        a = a.copy()
        a[at] = b[:m]
        return np.concatenate([a, b[m:]])

    return State(join(copies.q, fine.q), join(copies.qd, fine.qd),
                 join(copies.qdd, fine.qdd), join(copies.residual, fine.residual),
                 load_jacobian=join(copies.load_jacobian, fine.load_jacobian))


def switch_sensitivity(evaluator: MotionEvaluator, coefficients: np.ndarray):
    """The switch states and their derivatives in the switch grid's moving coordinates.

    Returns
    -------
    state : State or None
    z : ndarray (3, S, n) or None
    coords : ndarray (S, P) or None
    derivative : ndarray, shape (S, 3, P, 3, n) or None
        ``d (q, qd, qdd)[., coordinate] / d z[kind, moving coordinate]``.
    """
    sw = evaluator.switch
    if sw is None:
        return None, None, None, None
    z = evaluator.independent(sw, coefficients, None)
    state = evaluator.solve(sw, z)

    def outputs(q, qd, qdd, contact, residual, load_jacobian=None, copies=None,
                capacity=None):
        return {"state": np.stack([q, qd, qdd], axis=1)}

    coords = moving_coordinates(evaluator, sw)
    res = per_sample(evaluator, sw, z, state, outputs, coords)
    return state, z, coords, res.derivative["state"]


def gradient_through_basis(evaluator: MotionEvaluator, g: EvalGrid, coords: np.ndarray,
                           dz: np.ndarray, switch: tuple | None) -> np.ndarray:
    """``dJ/dc`` from the per-sample gradient ``dJ/dz`` (T, 3, P) on grid ``g``.

    ``switch`` is ``(coords_s, derivative_s)`` from :func:`switch_sensitivity` (or None):
    the boundary values of swing segments taken from switch states pass their gradient on
    through the switch states' own derivatives.
    """
    return jacobian_through_basis(evaluator, g, coords, dz[..., None], switch)[:, 0]


def jacobian_through_basis(evaluator: MotionEvaluator, g: EvalGrid, coords: np.ndarray,
                           dz: np.ndarray, switch: tuple | None) -> np.ndarray:
    """:func:`gradient_through_basis` for K outputs at once: ``dz`` (T, 3, P, K) gives
    their derivatives in the unknowns' coefficients, shape (n_unknowns, K)."""
    layout = evaluator.layout
    K = dz.shape[-1]
    grad = np.zeros((layout.n_unknowns, K))
    n = layout.model.n_coordinates
    S = layout.switch_times.size
    g_switch = np.zeros((S, 3, n, K))
    _accumulate(layout, g, coords, dz, grad, g_switch)
    if S and switch is not None and np.any(g_switch):
        coords_s, deriv_s = switch
        dz_s = np.einsum("sknK,sdpkn->sdpK", g_switch, deriv_s)
        _accumulate(layout, evaluator.switch, coords_s, dz_s, grad, None)
    return grad


def sample_jacobians(evaluator: MotionEvaluator, g: EvalGrid, coords: np.ndarray,
                     switch: tuple | None) -> np.ndarray:
    """``dz_t / dc``: each sample's moving trajectory values in the coefficients, shape
    (T, 3, P, n_unknowns) (zero for padding).

    The part through the grid's own bases does not depend on the unknowns: it is
    computed once per grid and moving coordinates (kept in ``g.cache``); only the part
    through the switch states' derivatives is added at each call."""
    T, P = coords.shape
    layout = evaluator.layout
    key = ("sample_jacobians", coords.tobytes(), coords.shape)
    if key not in g.cache:
        eye = np.zeros((T, 3, P, T * 3 * P))
        idx = np.arange(T * 3 * P).reshape(T, 3, P)
        t, d, p = np.meshgrid(np.arange(T), np.arange(3), np.arange(P), indexing="ij")
        eye[t, d, p, idx] = 1.0
        grad = np.zeros((layout.n_unknowns, T * 3 * P))
        g_switch = np.zeros((layout.switch_times.size, 3, layout.model.n_coordinates,
                             T * 3 * P))
        _accumulate(layout, g, coords, eye, grad, g_switch)
        g.cache[key] = (grad, g_switch if np.any(g_switch) else None)
    grad, g_switch = g.cache[key]
    Z = grad
    if g_switch is not None and switch is not None:
        coords_s, deriv_s = switch
        dz_s = np.einsum("sknK,sdpkn->sdpK", g_switch, deriv_s)
        Z = grad.copy()
        _accumulate(layout, evaluator.switch, coords_s, dz_s, Z, None)
    return Z.T.reshape(T, 3, P, -1)


def _accumulate(layout, g: EvalGrid, coords, dz, grad, g_switch) -> None:
    """Add ``dJ/dz`` (T, 3, P, ...) through every segment's basis into ``grad``
    (coefficients, ...) and, for switch-sourced boundary values, into ``g_switch``
    (S, 3, n, ...)."""
    for seg, rows, B in zip(layout.segments, g.grid.rows, g.grid.bases, strict=True):
        if rows.size == 0:
            continue
        slot = coords[rows] == seg.coordinate  # (r, P)
        if not slot.any():
            continue
        # dJ/dz for this coordinate at each row: (r, 3, ...)
        gz = np.einsum("rdp...,rp->rd...", dz[rows], slot.astype(float))
        nc = seg.coefficients.stop - seg.coefficients.start
        if nc:
            grad[seg.coefficients] += np.einsum("rd...,drc->c...", gz, B.fourier[:3])
        if g_switch is None:
            continue
        sources = (seg.start_source, seg.end_source)
        if all(s[0] == BOUNDARY for s in sources):
            continue
        gb = np.einsum("rd...,drj->j...", gz, B.hermite[:3])  # (6, ...)
        for j, (kind, idx) in enumerate(sources):
            if kind == SWITCH:
                g_switch[idx, :, seg.coordinate] += gb[3 * j: 3 * j + 3]
