"""From the unknown coefficients to the model's full state at sample times.

1. The closed-chain state at the contact events (the switch grid): the coordinates that are
   independent there (all with boundary-posture boundary values) from their trajectories,
   the dependent ones by closed-chain IK (:mod:`.contact`).
2. Each segment's boundary values: boundary postures or those switch states.
3. Every segment's trajectory on the grid asked for, then closed-chain IK for the feet
   down at each sample.

Each grid keeps a solution as the starting guess of the closed-chain IK (warm start along
the optimiser's iterations: the optimiser moves it to each accepted iterate, so that the
points of one line search all start from the same guess and an evaluation is a function
of the unknowns alone); the first guess is the straight line between the postures.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .boundary import BoundaryConditions
from .contact import (
    ContactTargets,
    body_motion,
    closed_chain_positions,
    closed_chain_rates,
    contact_bias,
    contact_jacobians,
    dependent_accelerations,
    dependent_velocities,
    edge_damping,
    stance_targets,
)
from .layout import BOUNDARY, Grid, Layout, make_grid

__all__ = ["Copies", "EvalGrid", "MotionEvaluator", "State"]


@dataclass
class EvalGrid:
    """A grid with its contact targets, dependent mask and warm-start posture.

    The closed-chain IK starts from ``guess`` as it is. Starting it from the guess moved
    to first order along the independent coordinates' change (tried 2026-12-24: two or
    three kinematics passes instead of four or five) changed where the stages end on the
    child's gait: its feasibility stage ended where a leg could not reach (penalty 23.9
    instead of 0.0014). There the IK leaves a residual to a damped least-squares solve,
    the gradient is not the objective's (measured: 400 times its finite differences), and
    the criterion stage could not take a step."""

    grid: Grid
    targets: ContactTargets
    dependent: np.ndarray  # (T, n) bool
    guess: np.ndarray  # (T, n)
    cache: dict = field(default_factory=dict)  # what depends on the grid alone

    @property
    def times(self) -> np.ndarray:
        return self.grid.times

    def set_guess(self, state: State) -> None:
        """Warm-start the closed-chain IK from ``state`` (a :meth:`MotionEvaluator.solve`
        result on this grid)."""
        self.guess = state.q.copy()


@dataclass(frozen=True)
class State:
    """Coordinates at T samples: q, qd, qdd (T, n) (free coordinates; locked and coupled
    ones are completed by :func:`.contact.full_state`), the closed-chain residual (T,),
    and the contact bodies' Jacobians (T, n_f, 6, n), velocity products (T, n_f, 6) and
    rate damping (T,) they were solved with, and the feet's load bodies' Jacobians
    (T, n_f, 6, n). For perturbed copies (:meth:`MotionEvaluator.solve_copies`),
    ``linear`` (T, n) holds the positions to first order in the step (the base's plus
    the closed chain's linear response), ``q`` where the copy's positions were not
    solved again."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    residual: np.ndarray
    jacobian: np.ndarray | None = None
    bias: np.ndarray | None = None
    damping: np.ndarray | None = None
    load_jacobian: np.ndarray | None = None
    linear: np.ndarray | None = None


@dataclass(frozen=True)
class Copies:
    """Copies of grid samples with one trajectory value perturbed.

    Attributes
    ----------
    rows : ndarray of int, shape (C,)
        The sample each copy is of.
    kinds : ndarray of int, shape (C,)
        0, 1, 2: the value, rate or acceleration is perturbed.
    coordinates : ndarray of int, shape (C,)
    steps : ndarray, shape (C,)
    """

    rows: np.ndarray
    kinds: np.ndarray
    coordinates: np.ndarray
    steps: np.ndarray


class MotionEvaluator:
    """Evaluates the layout's trajectories for given unknowns.

    Parameters
    ----------
    layout : Layout
    boundary : BoundaryConditions
    landing : dict of str to ndarray (4, 4), optional
        Contact-body poses for stances inside the motion (see :func:`.contact.stance_targets`).
    """

    def __init__(self, layout: Layout, boundary: BoundaryConditions, landing=None) -> None:
        self.layout = layout
        self.boundary = boundary
        model = layout.model
        self.start_motion = body_motion(model, layout.chains, boundary.start.q,
                                        boundary.start.qd, boundary.start.qdd)
        self.end_motion = body_motion(model, layout.chains, boundary.end.q, boundary.end.qd,
                                      boundary.end.qdd)
        self.landing = landing
        self.switch = self.grid(layout.switch_times) if layout.switch_times.size else None
        self._contact_bodies = [c.contact_body for c in layout.chains]
        self._load_bodies = [c.foot.load_body for c in layout.chains]
        self._bodies = self._contact_bodies + self._load_bodies  # Jacobians kept
        # which coordinates move each contact body (its Jacobian column, or on its chain)
        J = contact_jacobians(model, layout.chains, boundary.start.q[None, :])[0]
        self.moves_foot = np.abs(J).max(axis=1).T > 0.0  # (n, n_f)
        for k, chain in enumerate(layout.chains):
            self.moves_foot[list(chain.chain), k] = True

    # ------------------------------------------------------------------ grids
    def grid(self, times: np.ndarray) -> EvalGrid:
        """An evaluation grid at ``times`` (s)."""
        layout = self.layout
        grid = make_grid(layout, times)
        targets = stance_targets(grid.times, layout.phases, layout.chains, self.start_motion,
                                 self.end_motion, self.landing)
        dependent = layout.dependent_at(targets.contact)
        u = (grid.times - layout.start) / (layout.end - layout.start)
        guess = ((1 - u)[:, None] * self.boundary.start.q[None, :]
                 + u[:, None] * self.boundary.end.q[None, :])
        return EvalGrid(grid, targets, dependent, guess)

    # ------------------------------------------------------------------ values
    def _bc(self, seg, switch: State | None) -> np.ndarray:
        b = np.empty(6)
        k = seg.coordinate
        for j, (kind, idx) in enumerate((seg.start_source, seg.end_source)):
            if kind == BOUNDARY:
                s = self.boundary.start if idx == 0 else self.boundary.end
                b[3 * j: 3 * j + 3] = s.q[k], s.qd[k], s.qdd[k]
            else:
                b[3 * j: 3 * j + 3] = switch.q[idx, k], switch.qd[idx, k], switch.qdd[idx, k]
        return b

    def boundary_values(self, switch: State | None) -> list[np.ndarray | None]:
        """Each segment's six boundary values (see :data:`.trajectory.BC_LABELS`); None
        for segments that need the switch states when ``switch`` is None."""
        out = []
        for seg in self.layout.segments:
            needs = seg.start_source[0] != BOUNDARY or seg.end_source[0] != BOUNDARY
            out.append(None if (needs and switch is None) else self._bc(seg, switch))
        return out

    def independent(self, g: EvalGrid, coefficients: np.ndarray,
                    switch: State | None) -> np.ndarray:
        """Trajectory values (3, T, n): q, qd, qdd of every segment at its samples; other
        entries hold the warm-start guess (q) and zero (rates)."""
        T, n = g.guess.shape
        z = np.zeros((3, T, n))
        z[0] = g.guess
        for seg, rows, B, b in zip(self.layout.segments, g.grid.rows, g.grid.bases,
                                   self.boundary_values(switch), strict=True):
            free = ~g.dependent[rows, seg.coordinate]
            if not free.any():
                continue
            if b is None:
                raise RuntimeError("a swing trajectory was asked for at a contact event")
            c = coefficients[seg.coefficients]
            vals = B.evaluate(b[None, :], c[None, :] if c.size else None, order=2)
            r = rows[free]
            z[:, r, seg.coordinate] = vals[:, free, 0]
        return z

    def solve(self, g: EvalGrid, z: np.ndarray, rows: np.ndarray | None = None,
              guess: np.ndarray | None = None) -> State:
        """Closed-chain state for trajectory values ``z`` (3, F, n) at grid rows ``rows``
        (default all; rows may repeat, for perturbed copies)."""
        rows = np.arange(g.guess.shape[0]) if rows is None else rows
        targets = g.targets.take(rows)
        q0 = np.array(z[0], copy=True)
        if guess is not None:
            dep = g.dependent[rows]
            q0[dep] = guess[dep]
        q, residual, Jall = closed_chain_positions(self.layout.model, self.layout.chains, q0,
                                                   targets, jacobian_bodies=self._bodies)
        J, JL = self._split(Jall)
        r = closed_chain_rates(self.layout.model, self.layout.chains, q, z[1], z[2],
                               targets, jacobian=J, residual=residual)
        return State(q, r.qd, r.qdd, residual, r.jacobian, r.bias, r.damping, JL)

    def _split(self, Jall: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The contact bodies' and the load bodies' Jacobians from those of
        ``self._bodies`` (F, K, 6, n)."""
        nc = len(self._contact_bodies)
        return Jall[:, :nc], Jall[:, nc:]

    def solve_copies(self, g: EvalGrid, base: State, copies: Copies) -> State:
        """The state of perturbed copies of ``base`` (a :meth:`solve` result on ``g``).

        Only what a perturbation changes is recomputed: a coordinate that moves no foot
        down leaves the dependent coordinates as they are; a perturbed rate leaves the
        positions and Jacobians, and a perturbed acceleration the velocity products too.
        """
        chains = self.layout.chains
        model = self.layout.model
        r, k, c = copies.rows, copies.kinds, copies.coordinates
        C = r.size
        q, qd, qdd = base.q[r].copy(), base.qd[r].copy(), base.qdd[r].copy()
        residual = base.residual[r].copy()
        J, bias, damping = base.jacobian[r].copy(), base.bias[r].copy(), base.damping[r].copy()
        JL = base.load_jacobian[r].copy()
        idx = np.arange(C)
        linear = None
        for kind, arr in enumerate((q, qd, qdd)):
            sel = k == kind
            arr[idx[sel], c[sel]] += copies.steps[sel]
        targets = g.targets.take(r)
        hits = (self.moves_foot[c] & targets.contact).any(axis=1)
        pos = np.flatnonzero(hits & (k == 0))
        if pos.size:
            sub = targets.take(pos)
            # the dependent coordinates' first-order response, J_D dq_D = -J_c h, as the
            # starting guess; then Newton to the tolerance, since near a straight knee the
            # second-order term is not negligible against h
            move = np.zeros((pos.size, q.shape[1]))
            move[np.arange(pos.size), c[pos]] = copies.steps[pos]
            q[pos] = dependent_velocities(chains, J[pos], move, sub._replace_velocity(0.0),
                                          damping[pos]) - move + q[pos]
            linear = q.copy()
            q[pos], residual[pos], Jall = closed_chain_positions(
                model, chains, q[pos], sub, jacobian_bodies=self._bodies)
            J[pos], JL[pos] = self._split(Jall)
            damping[pos] = edge_damping(residual[pos], pos.size)
        # new rates where the positions or the rates moved, new accelerations wherever a
        # foot down is moved (each step on all those rows at once, as closed_chain_rates)
        rv = np.flatnonzero(hits & (k <= 1))
        if rv.size:
            sub = targets.take(rv)
            qd[rv] = dependent_velocities(chains, J[rv], qd[rv], sub, damping[rv])
            bias[rv] = contact_bias(model, chains, q[rv], qd[rv], sub, J[rv])
        moved = np.flatnonzero(hits)
        if moved.size:
            qdd[moved] = dependent_accelerations(chains, J[moved], bias[moved], qdd[moved],
                                                 targets.take(moved), damping[moved])
        return State(q, qd, qdd, residual, J, bias, damping, JL,
                     q.copy() if linear is None else linear)

    def switch_state(self, coefficients: np.ndarray) -> State | None:
        """The closed-chain state at the contact events (None without events).

        Always solved from the same starting guess (the straight line between the
        postures), never warm-started: at a foot-off the stance knee is often nearly
        straight, where the closed chain's solution depends on where its IK starts (0.04
        rad of knee angle, measured on the kick), and the switch state fixes the whole
        swing trajectory -- so that every grid (the optimiser's, the output times) sees
        the same swing for the same coefficients."""
        if self.switch is None:
            return None
        z = self.independent(self.switch, coefficients, None)
        return self.solve(self.switch, z)

    def evaluate(self, g: EvalGrid, coefficients: np.ndarray) -> tuple[State, State | None]:
        """The state on grid ``g`` and at the switches; updates ``g``'s warm start."""
        switch = self.switch_state(coefficients)
        z = self.independent(g, coefficients, switch)
        state = self.solve(g, z)
        g.set_guess(state)
        return state, switch
