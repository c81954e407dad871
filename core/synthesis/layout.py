"""Which coordinate is whose trajectory where: segments, sample grids, unknowns.

A **segment** is one coordinate's maximal interval as an independent coordinate, with its
own quintic-plus-Fourier trajectory (:mod:`.trajectory`):

- coordinates that are never dependent (the pelvis pose, the joints above the pelvis, leg
  joints left independent, see :mod:`.phases`) have one segment over the whole motion,
  whose boundary values are the two boundary postures';
- a leg coordinate that is dependent while its foot is down has a segment for each swing of
  that foot. At a foot-off time its boundary values (position, velocity, acceleration) are
  the closed-chain values at that instant, so the swing starts exactly where the stance
  leaves off; at a foot-strike time they are the closed-chain values with the foot on its
  landing pose, so the foot lands there at rest; at the motion's ends they are the boundary
  posture's.

Closed-chain values at an event depend on the other coordinates at that instant. They are
computed on a separate small grid of the event times (the **switch grid**); every
coordinate independent there must have boundary-posture boundary values (a foot may only
leave or land while the other foot is down), which :func:`build_layout` checks.

The unknowns are the Fourier coefficients of the segments that have them; a coordinate may be
**frozen** (quintic only).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import DataMismatchError
from ..model import BodyModel
from .phases import FootChain, Phase, free_coordinates
from .trajectory import basis

__all__ = ["Grid", "Layout", "Segment", "build_layout", "make_grid", "sample_times"]

BOUNDARY = "boundary"
SWITCH = "switch"
ANGLE_UNIT = 0.05  # rad per unit of the optimiser's variable (first harmonic)
TRANSLATION_UNIT = 0.01  # m


@dataclass(frozen=True)
class Segment:
    """One coordinate's trajectory on one interval.

    Attributes
    ----------
    coordinate : int
    start, end : float
        s.
    start_source, end_source : (str, int)
        ``("boundary", 0 or 1)`` (first or last posture) or ``("switch", j)`` (row j of the
        switch grid).
    coefficients : slice
        Its unknowns in the unknown vector (empty when frozen): the 2M Fourier
        coefficients, then the free boundary accelerations (``free_acceleration``).
    free_acceleration : (bool, bool)
        Whether the acceleration at the start / end is an unknown (an offset to the
        boundary state's), rather than fixed by the boundary state.
    """

    coordinate: int
    start: float
    end: float
    start_source: tuple[str, int]
    end_source: tuple[str, int]
    coefficients: slice
    free_acceleration: tuple[bool, bool] = (False, False)


@dataclass
class Layout:
    """Segments and the unknown vector.

    Attributes
    ----------
    model : BodyModel
    chains : tuple of FootChain
    phases : tuple of Phase
    harmonics : int
    segments : tuple of Segment
    n_unknowns : int
    switch_times : ndarray, shape (S,)
        The event times, s.
    scale : ndarray, shape (n_unknowns,)
        The coefficient of each unknown per unit of the optimiser's variable (``1/m^2``
        for harmonic m, times 0.05 rad or 0.01 m): a unit step of the optimiser changes a
        trajectory by a few degrees or a centimetre, so that its first trial steps stay
        in the region where the legs can follow.
    """

    model: BodyModel
    chains: tuple[FootChain, ...]
    phases: tuple[Phase, ...]
    harmonics: int
    segments: tuple[Segment, ...]
    n_unknowns: int
    switch_times: np.ndarray
    scale: np.ndarray
    frozen: tuple[int, ...] = ()

    @property
    def start(self) -> float:
        return self.phases[0].start

    @property
    def end(self) -> float:
        return self.phases[-1].end

    def dependent_at(self, contact: np.ndarray) -> np.ndarray:
        """Dependent-coordinate mask (T, n) from the feet-down mask (T, n_f)."""
        dep = np.zeros((contact.shape[0], self.model.n_coordinates), dtype=bool)
        for k, chain in enumerate(self.chains):
            dep[np.ix_(contact[:, k], chain.dependent)] = True
        return dep


def _swing_intervals(phases: tuple[Phase, ...], k: int) -> list[tuple[float, float]]:
    out, begin = [], None
    for phase in phases:
        if not phase.contact[k] and begin is None:
            begin = phase.start
        if phase.contact[k] and begin is not None:
            out.append((begin, phase.start))
            begin = None
    if begin is not None:
        out.append((begin, phases[-1].end))
    return out


def build_layout(model: BodyModel, chains: tuple[FootChain, ...], phases: tuple[Phase, ...],
                 harmonics: int, frozen: tuple[int, ...] = (),
                 free_accelerations: bool = False) -> Layout:
    """Segments for every free coordinate.

    Parameters
    ----------
    model : BodyModel
    chains : tuple of FootChain
    phases : tuple of Phase
    harmonics : int
        M, the number of harmonics of every segment.
    frozen : tuple of int
        Coordinates whose trajectories have no Fourier part (the quintic only).
    free_accelerations : bool
        The accelerations at the motion's two ends are unknowns of every coordinate that
        is not frozen (the paper's boundary conditions are positions and velocities): a
        body at rest may start to accelerate at once, its ZMP jumping to where the motion
        needs it, as muscles do. A swing's ends at contact events keep the closed-chain
        values, so the state stays continuous there.

    Raises
    ------
    DataMismatchError
        A contact event while no other foot is down.
    """
    t0, tf = phases[0].start, phases[-1].end
    switch = sorted({p.start for p in phases[1:]})
    switch_index = {t: j for j, t in enumerate(switch)}
    dependent_of = {c: k for k, chain in enumerate(chains) for c in chain.dependent}
    segments: list[Segment] = []
    offset = 0
    scale: list[np.ndarray] = []
    m = np.arange(1, harmonics + 1, dtype=float)
    for c in free_coordinates(model):
        if c in dependent_of:
            intervals = _swing_intervals(phases, dependent_of[c])
        else:
            intervals = [(t0, tf)]
        unit = TRANSLATION_UNIT if model.coordinates[c].kind == "translational" else ANGLE_UNIT
        for a, b in intervals:
            src_a = (BOUNDARY, 0) if a <= t0 else (SWITCH, switch_index[a])
            src_b = (BOUNDARY, 1) if b >= tf else (SWITCH, switch_index[b])
            free = (bool(free_accelerations and c not in frozen and src_a[0] == BOUNDARY),
                    bool(free_accelerations and c not in frozen and src_b[0] == BOUNDARY))
            n = 0 if c in frozen else 2 * harmonics + sum(free)
            segments.append(Segment(c, a, b, src_a, src_b, slice(offset, offset + n), free))
            if n:
                # an acceleration unknown's unit: the first harmonic's acceleration
                acc = unit * (2.0 * np.pi / (b - a)) ** 2
                scale.append(np.concatenate([unit / m**2, unit / m**2,
                                             np.full(sum(free), acc)]))
            offset += n
    layout = Layout(model, chains, phases, harmonics, tuple(segments), offset,
                    np.array(switch, dtype=float),
                    np.concatenate(scale) if scale else np.zeros(0), tuple(frozen))
    _check_switches(layout)
    return layout


def _check_switches(layout: Layout) -> None:
    for seg in layout.segments:
        if seg.start_source[0] == BOUNDARY and seg.end_source[0] == BOUNDARY:
            continue
        for t in layout.switch_times:
            if seg.start < t < seg.end:
                name = layout.model.coordinates[seg.coordinate].name
                raise DataMismatchError(
                    f"a foot leaves or lands at {t:g} s while {name} swings",
                    hint="A foot may only leave or land while the other foot is down.")


def sample_times(start: float, end: float, n: int, events: np.ndarray = ()) -> np.ndarray:
    """``n`` evenly spaced times from ``start`` to ``end`` with the event times put in
    (a grid time closer than a third of the spacing to an event gives way to it)."""
    if n < 3:
        raise DataMismatchError(f"at least 3 time samples are needed, not {n}")
    grid = np.linspace(start, end, n)
    events = np.asarray([e for e in events if start < e < end], dtype=float)
    if events.size:
        dt = (end - start) / (n - 1)
        near = np.min(np.abs(grid[:, None] - events[None, :]), axis=1) < dt / 3
        near[0] = near[-1] = False
        grid = np.union1d(grid[~near], events)
    return grid


@dataclass
class Grid:
    """A layout evaluated at a set of times.

    Attributes
    ----------
    times : ndarray, shape (T,)
    weights : ndarray, shape (T,)
        Trapezoidal quadrature weights, s.
    rows : list of ndarray
        For each segment, the rows of this grid inside it (ends included).
    bases : list of Basis
        For each segment, its basis at those rows.
    """

    times: np.ndarray
    weights: np.ndarray
    rows: list = field(default_factory=list)
    bases: list = field(default_factory=list)


def make_grid(layout: Layout, times: np.ndarray) -> Grid:
    """The bases of every segment at ``times``."""
    times = np.asarray(times, dtype=float)
    if times.size > 1:
        dt = np.diff(times)
        weights = np.zeros(times.size)
        weights[:-1] += dt / 2
        weights[1:] += dt / 2
    else:
        weights = np.zeros(times.size)
    rows, bases = [], []
    for seg in layout.segments:
        r = np.flatnonzero((times >= seg.start - 1e-12) & (times <= seg.end + 1e-12))
        rows.append(r)
        fourier = seg.coefficients.stop - seg.coefficients.start > sum(seg.free_acceleration)
        B = basis(seg.start, seg.end, layout.harmonics if fourier else 0, times[r])
        if any(seg.free_acceleration):
            # the Hermite functions of the end accelerations: zero value and rate at both
            # ends, unit acceleration at their own end and none at the other
            columns = [j for j, free in zip((2, 5), seg.free_acceleration, strict=True)
                       if free]
            B = replace(B, fourier=np.concatenate([B.fourier, B.hermite[..., columns]],
                                                  axis=-1))
        bases.append(B)
    return Grid(times, weights, rows, bases)

