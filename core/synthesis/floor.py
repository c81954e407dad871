"""The floor's own limits in double support: how two feet down share the ground reaction.

With both feet down the ground reaction's split between them is a closed chain's
indeterminacy. The paper fixes it by a rule (each foot a fraction, from the centre of
mass's projection: :func:`~musclemotion.core.external_loads.share_ground_reaction`).
Here, under the muscle criteria, the split is an unknown of the muscle-force problem, as
the floor allows it:

- each sole point of a foot down pushes along up with a force ``f_p >= 0`` (bounded as a
  muscle's force is, costing ``(f_p / U_s)^2``, :data:`SOLE_FORCE_UNIT` body weights: so
  cheap that the muscles, not this cost, choose the split), so each foot's centre of
  pressure stays within its sole points' hull and no foot pulls;
- each foot takes a horizontal force (friction) and a moment about up, free in sign
  (:data:`FRICTION_UNIT`, :data:`FREE_MOMENT_UNIT`);
- each foot may also take a moment about the horizontal axes, moving its centre of
  pressure off its sole points, at the price of a muscle at full activation per
  :data:`OFF_SOLE_MOMENT_UNIT`, in the force problem and in minimum muscle action (where the ZMP
  is outside both feet no split of pushing points makes the whole reaction: this prices
  that instead of failing, and the criterion sees a motion out of balance; the
  stabilisation is what moves the ZMP inside).

The sum over both feet must be the reaction the motion needs, Newton-Euler's root wrench:
those six equations are the root coordinates' rows of the force problem. A sole point
raised above the contact tolerance cannot push: its column is scaled by its smooth
contact weight (:meth:`.criteria.SampleModel.centroid_weights`, relative to the foot's
largest), so a rising heel gives its load up smoothly.

A foot about to leave the floor, or just down, may carry only a share that goes to zero
at its foot-off or strike (:func:`load_capacity`): every column of that foot is scaled by
its capacity, so a load it keeps to the last costs ``1 / capacity^2`` as much and the
muscles shift the body over the other foot beforehand, as the paper's fractions make
them (its anticipatory postural adjustment, section 5.2).

The synthesis' default since 2026-12-25 (ninth session; ``SynthesisSettings(floor_limits=
False)`` or ``--no-floor-limits`` instead take the paper's fractions plus an internal
wrench between the feet, force, moment and vertical pairs, priced per unit and not
limited: :meth:`.criteria.SampleModel.internal_wrench_columns`). Measured in
``docs/synthesis.md``, "The floor's own limits" and "The leaving foot unloads".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .phases import Phase

__all__ = [
    "FREE_PER_FOOT",
    "OFF_SOLE_COLUMNS",
    "FRICTION_UNIT",
    "FREE_MOMENT_UNIT",
    "OFF_SOLE_MOMENT_UNIT",
    "SOLE_FORCE_UNIT",
    "LOAD_RAMP",
    "SUPPORT_CAPACITY",
    "FloorColumns",
    "floor_columns",
    "load_capacity",
]

#: Body weights of one sole point's push that cost what one muscle at full activation
#: costs in the force problem (our choice: cheap, so that the split is the muscles').
SOLE_FORCE_UNIT = 1.0
#: Body weights of horizontal force on one foot per unit.
FRICTION_UNIT = 1.0
#: Body weight times metres of moment about up on one foot per unit.
FREE_MOMENT_UNIT = 0.2
#: Body weight times metres of moment about a horizontal axis on one foot per unit: the
#: whole weight's centre of pressure 5 cm off the sole points costs what a muscle at full
#: activation costs, in the force problem and in minimum muscle action. Dear, as it
#: stands in for what the floor cannot do: at 0.2 (the internal moment pair's unit,
#: ``criteria.INTERNAL_MOMENT_UNIT``) the muscles of a body standing on bent knees moved
#: each foot's centre of pressure 4 cm off its sole points' pushes to spare themselves
#: (6.7 mm at 0.05; ``tests/test_synthesis_double_support.py``). Not dearer: at 0.01 the
#: adult gait's criterion stage stopped on a loss of precision after 7 iterations and
#: its stabilised optimum cost J 146 (J 9.9 at 0.05; ``docs/synthesis.md``).
OFF_SOLE_MOMENT_UNIT = 0.05
#: Free unknowns per foot: horizontal force along two axes, moment about up, moment about
#: the two horizontal axes.
FREE_PER_FOOT = 5
#: The free unknowns that move a centre of pressure off its sole points (both feet's).
OFF_SOLE_COLUMNS = (3, 4, FREE_PER_FOOT + 3, FREE_PER_FOOT + 4)
#: Seconds over which a foot about to leave gives up its capacity, and a foot just down
#: takes it up (or the whole double support where shorter): about the double support of
#: a walk at a natural pace, 10-12 % of a 1 s stride (Winter, *Biomechanics and Motor
#: Control of Human Movement*, 4th ed., 2009, section 4.3).
LOAD_RAMP = 0.1
#: The smallest capacity (a column is never exactly zero).
_LEAST_CAPACITY = 1e-3
#: A foot of less capacity does not count in the support area (it is at, or within a
#: few milliseconds of, its foot-off or strike).
SUPPORT_CAPACITY = 0.02


@dataclass
class FloorColumns:
    """The floor's unknowns at F samples: their generalised forces and ground wrenches.

    Attributes
    ----------
    bounded : ndarray, shape (F, n, P)
        Generalised force per unit of each sole point's push, N m (N), on every
        coordinate; zero where not both feet are down.
    free : ndarray, shape (F, n, 2 * FREE_PER_FOOT)
        The same for the free unknowns.
    bounded_wrench : ndarray, shape (F, P, 6)
        Ground wrench on the point's foot per unit, ``[moment about O; force]``.
    free_wrench : ndarray, shape (F, 2 * FREE_PER_FOOT, 6)
    point_foot, free_foot : ndarray of int, shape (P,), (2 * FREE_PER_FOOT,)
        The foot each unknown acts on.
    """

    bounded: np.ndarray
    free: np.ndarray
    bounded_wrench: np.ndarray
    free_wrench: np.ndarray
    point_foot: np.ndarray
    free_foot: np.ndarray

    def foot_wrenches(self, z: np.ndarray, v: np.ndarray, n_feet: int = 2) -> np.ndarray:
        """Each foot's ground wrench (F, n_f, 6) from the sole points' pushes ``z`` (F, P)
        and the free unknowns ``v`` (F, 2 * FREE_PER_FOOT), in their units."""
        F = z.shape[0]
        out = np.zeros((F, n_feet, 6))
        for k in range(n_feet):
            pk = self.point_foot == k
            fk = self.free_foot == k
            out[:, k] = (np.einsum("fp,fpi->fi", z[:, pk], self.bounded_wrench[:, pk])
                         + np.einsum("fj,fji->fi", v[:, fk], self.free_wrench[:, fk]))
        return out


def _generalised(J, o, load_bodies, wrench, foot_of):
    """``J_k' w`` (F, n, K) of ground wrenches ``wrench`` (F, K, 6) about O on the feet
    ``foot_of`` (K,) (their load bodies' Jacobians ``J`` (F, n_f, 6, n), origins ``o``
    (F, nb, 3))."""
    F, K = wrench.shape[:2]
    cols = np.zeros((F, J.shape[-1], K))
    for k, body in enumerate(load_bodies):
        sel = np.flatnonzero(foot_of == k)
        if sel.size == 0:
            continue
        w = wrench[:, sel]
        n_body = w[..., :3] - np.cross(o[:, body, None, :], w[..., 3:])
        cols[:, :, sel] = (np.einsum("fin,fji->fnj", J[:, k, :3], n_body)
                           + np.einsum("fin,fji->fnj", J[:, k, 3:], w[..., 3:]))
    return cols


def floor_columns(J: np.ndarray, o: np.ndarray, load_bodies, sole: np.ndarray,
                  owner: np.ndarray, use: np.ndarray, centroids: np.ndarray,
                  up: np.ndarray, horizontal: np.ndarray, weight: float,
                  both: np.ndarray, capacity: np.ndarray | None = None) -> FloorColumns:
    """The floor's unknowns of two feet down (see the module docstring).

    Parameters
    ----------
    J : ndarray, shape (F, 2, 6, n)
        The feet's load bodies' spatial Jacobians (angular rows first).
    o : ndarray, shape (F, nb, 3)
        Body origins in ground, m.
    load_bodies : sequence of int
        Each foot's load body.
    sole : ndarray, shape (F, P, 3)
        Sole points in ground, m.
    owner : ndarray of int, shape (P,)
        Each sole point's foot.
    use : ndarray, shape (F, P)
        Each sole point's smooth contact weight (1 on the floor, 1e-3 above it).
    centroids : ndarray, shape (F, 2, 3)
        Each foot's contact centroid, where its horizontal force acts, m.
    up : ndarray, shape (3,)
    horizontal : ndarray, shape (2, 3)
        Two horizontal unit axes.
    weight : float
        Body weight, N.
    both : ndarray of bool, shape (F,)
        Samples with both feet down; the columns are zero elsewhere.
    capacity : ndarray, shape (F, 2), optional
        Each foot's capacity (:func:`load_capacity`; default 1): its columns are scaled
        by it.
    """
    F, P = use.shape
    rel = use / np.stack([use[:, owner == k].max(axis=1) for k in range(2)], axis=1)[:, owner]
    force = (SOLE_FORCE_UNIT * weight) * rel[..., None] * up  # (F, P, 3)
    bw = np.concatenate([np.cross(sole, force), force], axis=2)
    fw = np.zeros((F, 2 * FREE_PER_FOOT, 6))
    free_foot = np.repeat(np.arange(2), FREE_PER_FOOT)
    for k in range(2):
        j = k * FREE_PER_FOOT
        for a in range(2):
            f = FRICTION_UNIT * weight * horizontal[a]
            fw[:, j + a, 3:] = f
            fw[:, j + a, :3] = np.cross(centroids[:, k], f)
            fw[:, j + 3 + a, :3] = OFF_SOLE_MOMENT_UNIT * weight * horizontal[a]
        fw[:, j + 2, :3] = FREE_MOMENT_UNIT * weight * up
    mask = both[:, None, None]
    bw = np.where(mask, bw, 0.0)
    fw = np.where(mask, fw, 0.0)
    if capacity is not None:
        capacity = np.asarray(capacity, dtype=float)
        bw = bw * capacity[:, owner, None]
        fw = fw * capacity[:, free_foot, None]
    bounded = _generalised(J, o, load_bodies, bw, owner)
    free = _generalised(J, o, load_bodies, fw, free_foot)
    return FloorColumns(bounded, free, bw, fw, np.asarray(owner), free_foot)


def load_capacity(times: np.ndarray, contact: np.ndarray, ramp: float = LOAD_RAMP,
                  phases=None) -> np.ndarray:
    """Each foot's capacity to carry load (T, n_f) in [1e-3, 1].

    In a double support that ends with a foot's foot-off, that foot's capacity falls from
    1 to 0 over the last ``ramp`` seconds (or the whole double support where shorter),
    with a cubic smooth step; in one that begins with a foot's strike, that foot's rises
    from 0 over the first. Elsewhere it is 1. The events are the support phases' ends
    where ``phases`` are given, else the last and the first sample down.

    Parameters
    ----------
    times : ndarray, shape (T,)
        s, increasing.
    contact : ndarray of bool, shape (T, n_f)
        Feet down.
    ramp : float
        s.
    phases : sequence of :class:`.phases.Phase`, optional
        The motion's support phases (a sample exactly at an event counts as down).
    """
    times = np.asarray(times, dtype=float)
    contact = np.asarray(contact, dtype=bool)
    T, nf = contact.shape
    cap = np.ones((T, nf))
    if nf < 2 or T < 1:
        return cap
    phases = _sampled_phases(times, contact) if phases is None else tuple(phases)
    for i, phase in enumerate(phases):
        span = phase.end - phase.start
        if not all(phase.contact) or span <= 0:
            continue
        width = min(float(ramp), span)
        rows = (times >= phase.start - 1e-12) & (times <= phase.end + 1e-12)
        t = times[rows]
        for k in range(nf):
            if i + 1 < len(phases) and not phases[i + 1].contact[k]:  # leaves after it
                cap[rows, k] *= _smooth_step((phase.end - t) / width)
            if i > 0 and not phases[i - 1].contact[k]:  # came down at its start
                cap[rows, k] *= _smooth_step((t - phase.start) / width)
    return np.maximum(cap, _LEAST_CAPACITY)


def _sampled_phases(times: np.ndarray, contact: np.ndarray) -> tuple[Phase, ...]:
    """The runs of samples with the same feet down, each from its first sample's time to
    its last's (the events taken at the first and the last sample down)."""
    change = np.flatnonzero((contact[1:] != contact[:-1]).any(axis=1)) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change - 1, [contact.shape[0] - 1]])
    return tuple(Phase(float(times[a]), float(times[b]), tuple(bool(c) for c in contact[a]))
                 for a, b in zip(starts, ends, strict=True))


def _smooth_step(u: np.ndarray) -> np.ndarray:
    """``3u^2 - 2u^3`` of ``u`` clipped to [0, 1]."""
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)
