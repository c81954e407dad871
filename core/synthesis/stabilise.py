"""Postural stability: the boundary postures (paper, section 4.2) and the motion (4.3).

A posture is stable when its ZMP -- the centre of pressure of the ground reaction its
motion needs (:func:`musclemotion.core.zmp.zero_moment_point`) -- lies in the support area,
the convex hull of the sole points on the floor (:func:`.support.signed_distance`).

**Boundary postures** whose ZMP lies outside are adjusted first, "by minimising s until
the ZMP enters the support area" (Figure 7): the independent coordinates of the posture's
support phase that are not part of a leg -- the pelvis pose and the joints above the
pelvis -- move, the legs of the feet down follow by closed-chain IK (so "the ankle and knee
joints are bent to bring the ZMP under the support area"), and a swinging leg keeps its
angles (it is the movement asked for). Of the postures that put the ZMP ``margin`` inside
the support area the nearest to the given one is taken: the least sum of squared changes
of every coordinate, those the legs follow with included (rad, or units of 0.1 m for
translations), subject to the smooth signed distance of the ZMP beyond the support
polygon (:func:`.support.smooth_signed_distance`) being at most ``-margin`` (SLSQP; both
gradients by central differences over one batch of postures). Counting the changes of
the moved coordinates alone, as until 2026-12-25, let the legs take up what the pelvis
was spared: the paper's child's end posture (``examples/gait.py``) straightened its
landing knee 4.6 degrees, to 0.4 degrees from its extension stop, and the child's
synthesised walk then cost 13633 and sagged 4.0 cm; counting every coordinate the knee
moves 1.3 degrees, and the walk costs 722 and sags 1.1 cm. Where the smooth polygon
(larger than the exact one along a double support's long edges) has the ZMP inside and
the exact one does not, the margin asked of the smooth one is raised by the difference
and the posture solved again (at most :data:`ADJUSTMENT_ROUNDS` times). The velocities
and accelerations of the given state are kept for the independent coordinates and
re-solved for the dependent ones.

**The motion** is stabilised by minimising S, the integral of the stability value over the
motion, by Gauss-Newton on its squared excursions and a final SLSQP projection
(:func:`.optimise.run_gauss_newton`, :func:`.optimise.run_projection`, driven by
:func:`.synthesize.synthesize`). :func:`motion_stability` reports the paper's s (eq. 31)
and S (eq. 32) of a synthesised motion exactly as the analysis does
(:func:`musclemotion.core.zmp.stability`); :func:`zmp_distances` is what the
stabilisation checks at every iterate (inside or not, as the analysis decides it, and the
smooth distance its optimiser sees), in one pass.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import minimize

from ..dynamics import newton_euler
from ..zmp import StabilityResult, center_of_pressure, stability, stability_integral
from .boundary import BoundaryState
from .contact import (
    ContactTargets,
    body_motion,
    closed_chain_positions,
    closed_chain_rates,
    full_state,
)
from .criteria import SampleModel
from .objective import zmp_support_distance
from .phases import FootChain, trunk_coordinates
from .support import signed_distance

__all__ = ["PostureAdjustment", "motion_stability", "posture_zmp", "stabilise_posture",
           "zmp_distances"]

#: Central-difference step of the posture stabilisation's gradient (units of ``unit``:
#: 1e-6 rad or 0.1 um); the closed-chain IK converges far below it.
POSTURE_STEP = 1e-6
#: Times a posture's adjustment is solved at most, its margin raised where the exact
#: support polygon is smaller than the smooth one (:func:`stabilise_posture`).
ADJUSTMENT_ROUNDS = 3


@dataclass(frozen=True)
class PostureAdjustment:
    """What stabilising one boundary posture did.

    Attributes
    ----------
    which : {"start", "end"}
    needed : bool
        Whether the ZMP was outside the support area (by less than the margin inside).
    distance_before, distance_after : float
        Signed distance of the ZMP beyond the support polygon, m (negative inside).
    changes : dict of str to float
        Coordinate changes (independent and dependent), rad or m, those above 1e-6.
    state : BoundaryState
        The posture used.
    iterations : int
    """

    which: str
    needed: bool
    distance_before: float
    distance_after: float
    changes: dict = field(default_factory=dict)
    state: BoundaryState | None = None
    iterations: int = 0

    def summary(self) -> dict:
        model_free = {k: float(v) for k, v in self.changes.items()}
        return {"posture": self.which, "adjusted": self.needed,
                "zmp_distance_outside_before_m": float(self.distance_before),
                "zmp_distance_outside_after_m": float(self.distance_after),
                "iterations": int(self.iterations), "changes": model_free}


def _targets(chains: tuple[FootChain, ...], motion, contact: tuple[bool, ...]
             ) -> ContactTargets:
    nf = len(chains)
    X = motion.pose
    return ContactTargets(np.array([contact], dtype=bool), X[None, :, :3, :3].copy(),
                          X[None, :, :3, 3].copy(), motion.velocity[None].copy(),
                          motion.acceleration[None].copy()) if nf else None


def posture_zmp(samples: SampleModel, chains, state: BoundaryState, contact: tuple[bool, ...]
                ) -> tuple[float, np.ndarray, np.ndarray]:
    """Signed distance of a state's ZMP beyond its support polygon (m), the ZMP (3,) and
    the vertical force (N)."""
    model = samples.model
    full = full_state(model, state.q[None], state.qd[None], state.qdd[None])
    out = samples.evaluate(*full, np.array([contact], dtype=bool), muscles=False)
    g, _ = signed_distance(out.zmp, out.sole, out.sole_down, samples.up)
    return float(g[0]), out.zmp[0], out.vertical_force


def stabilise_posture(samples: SampleModel, chains: tuple[FootChain, ...],
                      state: BoundaryState, contact: tuple[bool, ...], which: str, *,
                      margin: float = 0.01, max_iterations: int = 100) -> PostureAdjustment:
    """Adjust a boundary posture until its ZMP is ``margin`` inside the support area.

    Parameters
    ----------
    samples : SampleModel
    chains : tuple of FootChain
    state : BoundaryState
    contact : tuple of bool
        The feet down in that posture.
    which : {"start", "end"}
    margin : float
        m.

    Returns
    -------
    PostureAdjustment
        ``needed`` False (and the state unchanged) where the ZMP is inside already.
    """
    model = samples.model
    g0, _, _ = posture_zmp(samples, chains, state, contact)
    if g0 <= -margin:
        return PostureAdjustment(which, False, g0, g0, {}, state, 0)
    motion = body_motion(model, chains, state.q, state.qd, state.qdd)
    targets = _targets(chains, motion, contact)
    movable = list(trunk_coordinates(model, chains))
    # rad, or units of 0.1 m for translations: the moved coordinates' and every one's
    per_unit = np.array([0.1 if c.kind == "translational" else 1.0
                         for c in model.coordinates])
    unit = per_unit[movable]

    def poses(V: np.ndarray):
        """The postures of the changes ``V`` (B, k): q, qd, qdd (B, n) and the residual."""
        B = V.shape[0]
        q = np.repeat(state.q[None], B, axis=0)
        q[:, movable] += V * unit
        rows = np.zeros(B, dtype=int)
        sub = targets.take(rows) if targets is not None else None
        q2, res = closed_chain_positions(model, chains, q, sub)
        r = closed_chain_rates(model, chains, q2, np.repeat(state.qd[None], B, axis=0),
                               np.repeat(state.qdd[None], B, axis=0), sub, residual=res)
        return q2, r.qd, r.qdd, res

    def measured(V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For each row of ``V`` (B,): the smooth signed ZMP distance
        (:func:`.support.smooth_signed_distance`, which has a gradient everywhere; it
        can be short of the exact one along a double support's long edges, see below)
        plus the penalties, and the posture's change (the sum of squared changes of every
        coordinate, in ``per_unit``)."""
        q, qd, qdd, res = poses(V)
        down = np.repeat(np.array([contact], dtype=bool), V.shape[0], axis=0)
        full = full_state(model, q, qd, qdd)
        out = samples.evaluate(*full, down, muscles=False)
        g = zmp_support_distance(samples, full[0], out, down)
        change = np.sum(((q - state.q[None]) / per_unit) ** 2, axis=1)
        return g + samples.penalty(full[0], out, res, down), change  # unreachable is out

    cache: dict = {}

    def linearised(v: np.ndarray) -> tuple[tuple[float, np.ndarray], tuple[float, np.ndarray]]:
        """The distance and the change at ``v``, each with its central-difference
        gradient, all the postures in one batch."""
        key = v.tobytes()
        if key not in cache:
            k = v.size
            steps = POSTURE_STEP * np.eye(k)
            both = measured(np.vstack([v[None], v + steps, v - steps]))
            cache.clear()
            cache[key] = tuple((float(d[0]), (d[1:k + 1] - d[k + 1:]) / (2.0 * POSTURE_STEP))
                               for d in both)
        return cache[key]

    def pose(v: np.ndarray):
        q, qd, qdd, res = poses(v[None])
        return q[0], qd[0], qdd[0], res

    # the smooth polygon can be larger than the exact one along a double support's long
    # edges (:mod:`.support`): where the exact ZMP is still short of the margin, the
    # margin asked of the smooth one is raised by the difference and the posture solved
    # again from there
    v = np.zeros(len(movable))
    asked = margin
    iterations = 0
    for _ in range(ADJUSTMENT_ROUNDS):
        result = minimize(lambda v: linearised(v)[1][0], v,
                          jac=lambda v: linearised(v)[1][1], method="SLSQP",
                          constraints=[{"type": "ineq",
                                        "fun": lambda v, a=asked: -a - linearised(v)[0][0],
                                        "jac": lambda v: -linearised(v)[0][1]}],
                          options={"maxiter": max_iterations, "ftol": 1e-10})
        v, iterations = result.x, iterations + int(result.nit)
        q, qd, qdd, _ = pose(v)
        new = replace(state, q=q, qd=qd, qdd=qdd)
        g1, _, _ = posture_zmp(samples, chains, new, contact)
        smooth = linearised(v)[0][0]
        if g1 <= -margin + 1e-6 or g1 - smooth <= 1e-6:
            break
        asked = margin + (g1 - smooth)
    names = model.coordinate_names
    changes = {names[i]: float(q[i] - state.q[i]) for i in range(model.n_coordinates)
               if abs(q[i] - state.q[i]) > 1e-6}
    return PostureAdjustment(which, True, g0, g1, changes, new, iterations)


def motion_stability(samples: SampleModel, times: np.ndarray, q: np.ndarray, qd: np.ndarray,
                     qdd: np.ndarray, contact: np.ndarray
                     ) -> tuple[StabilityResult, float, np.ndarray, np.ndarray]:
    """The paper's s at every sample and S, as the analysis computes them.

    Parameters
    ----------
    times : ndarray, shape (T,)
    q, qd, qdd : ndarray, shape (T, n)
        Full state.
    contact : ndarray of bool, shape (T, n_f)

    Returns
    -------
    stability : StabilityResult
    S : float
        N m s.
    zmp : ndarray, shape (T, 3)
    polygon_points : ndarray, shape (T, P, 3)
        The sole points (with ``stability``'s ``in_contact``).
    """
    need = newton_euler(samples.model, q, qd, qdd).root_wrench
    zmp, _ = center_of_pressure(need, samples.up, samples.floor)
    out = samples.evaluate(q, qd, qdd, contact, muscles=False,
                           capacity=samples.capacity(times, contact))
    st = stability(zmp, out.sole, out.sole_down, need[:, 3:] @ samples.up, samples.up)
    return st, stability_integral(st.s, times), zmp, out.sole


def zmp_distances(samples: SampleModel, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                  contact: np.ndarray, capacity: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where the ZMP is inside the exact support polygon, how far outside, and the smooth
    signed distance the optimiser sees, in one pass of the sample model (what the
    stabilisation checks, without the rest of :func:`.result.analyse_motion`).

    Parameters
    ----------
    samples : SampleModel
    q, qd, qdd : ndarray, shape (T, n)
        Free coordinates (completed here), rad / m and rates.
    contact : ndarray of bool, shape (T, n_f)
        Feet down.
    capacity : ndarray, shape (T, n_f), optional
        The feet's capacity (:func:`.floor.load_capacity`; default 1).

    Returns
    -------
    inside : ndarray of bool, shape (T,)
        As :func:`motion_stability` decides it (False without support).
    distance : ndarray, shape (T,)
        From the ZMP to the exact polygon, m: 0 inside, +inf without support.
    smooth : ndarray, shape (T,)
        :func:`.support.smooth_signed_distance`, m (negative inside).
    """
    full = full_state(samples.model, q, qd, qdd)
    out = samples.evaluate(*full, contact, muscles=False, capacity=capacity)
    st = stability(out.zmp, out.sole, out.sole_down, out.vertical_force, samples.up)
    distance = np.where(st.in_contact, st.distance, np.inf)
    smooth = zmp_support_distance(samples, full[0], out,
                                  samples.supporting(contact, capacity))
    return st.inside, distance, smooth
