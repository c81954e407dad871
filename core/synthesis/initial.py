"""Starting coefficients: zero (the quintics alone) or fitted to a captured motion.

The optimiser may start from the captured motion between the two frames, so that it
searches near what the person did and converges in fewer iterations: for every segment
with coefficients, the least-squares fit of its Fourier part to the captured coordinate
less the segment's quintic (a linear problem, one per segment). A swing segment's
boundary values come from the closed-chain state at its contact events, which depends on
the other coordinates, so the fit is done twice, the second time with the boundary values
of the first fit's motion.
"""

from __future__ import annotations

import numpy as np

from .layout import make_grid
from .state import MotionEvaluator

__all__ = ["fit_to_motion"]


def fit_to_motion(evaluator: MotionEvaluator, times: np.ndarray, q: np.ndarray,
                  passes: int = 2) -> np.ndarray:
    """Unknowns (optimiser units) whose trajectories best fit a captured motion.

    Parameters
    ----------
    evaluator : MotionEvaluator
    times : ndarray, shape (N,)
        s; the frames between the motion's first and last time are used.
    q : ndarray, shape (N, n)
        rad / m.
    passes : int
        Fits, each with the switch states of the previous one.

    Returns
    -------
    ndarray, shape (n_unknowns,)
    """
    layout = evaluator.layout
    times = np.asarray(times, dtype=float)
    keep = (times >= layout.start - 1e-9) & (times <= layout.end + 1e-9)
    t, y = times[keep], np.asarray(q, dtype=float)[keep]
    grid = make_grid(layout, t)
    c = np.zeros(layout.n_unknowns)
    for _ in range(max(1, passes)):
        switch = evaluator.switch_state(c)
        bcs = evaluator.boundary_values(switch)
        for seg, rows, B, b in zip(layout.segments, grid.rows, grid.bases, bcs, strict=True):
            # the Fourier coefficients only: free boundary accelerations stay at the
            # boundary state's (the capture's), as a fit of them is ill-conditioned (their
            # functions are small everywhere but near their end)
            n = 2 * layout.harmonics if seg.coefficients.stop > seg.coefficients.start else 0
            if n == 0 or rows.size < 2 or b is None:
                continue
            target = y[rows, seg.coordinate] - B.hermite[0] @ b
            F = B.fourier[0][:, :n]
            ridge = 1e-8 * np.trace(F.T @ F) / n
            c[seg.coefficients.start:seg.coefficients.start + n] = np.linalg.solve(
                F.T @ F + ridge * np.eye(n), F.T @ target)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.where(layout.scale > 0, c / layout.scale, 0.0)
    return x
