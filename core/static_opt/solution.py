"""What the static-optimisation solvers return (:class:`BatchSolution`), and the
per-frame matrix products they share."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BatchSolution", "at", "ax", "concat_solutions"]


@dataclass(frozen=True)
class BatchSolution:
    """Solutions of ``min sum |z|^n  s.t.  A z = b, lb <= z <= ub`` for F frames.

    Attributes
    ----------
    z : ndarray, shape (F, p)
    multipliers : ndarray, shape (F, m)
        Lagrange multipliers of the constraints (gradient of the optimal objective with
        respect to ``b``).
    violation : ndarray, shape (F, m)
        ``b - A z`` (the elastic slacks): about zero in feasible frames.
    converged : ndarray of bool, shape (F,)
    iterations : ndarray of int, shape (F,)
        Newton iterations (0 for frames solved otherwise).
    method : tuple of str, length F
        ``"newton"``, ``"warm-start"``, ``"lsq_linear"``, ``"slsqp"`` or ``"highs"``.
    """

    z: np.ndarray
    multipliers: np.ndarray
    violation: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray
    method: tuple[str, ...]


def at(A, v):
    """``A' v`` per frame: (F, m, p), (F, m) -> (F, p)."""
    return np.matmul(v[:, None, :], A)[:, 0]


def ax(A, z):
    """``A z`` per frame: (F, m, p), (F, p) -> (F, m)."""
    return np.matmul(A, z[..., None])[..., 0]


def concat_solutions(parts) -> BatchSolution:
    """The solutions of consecutive blocks of frames as one."""
    if len(parts) == 1:
        return parts[0]
    return BatchSolution(
        z=np.concatenate([p.z for p in parts]),
        multipliers=np.concatenate([p.multipliers for p in parts]),
        violation=np.concatenate([p.violation for p in parts]),
        converged=np.concatenate([p.converged for p in parts]),
        iterations=np.concatenate([p.iterations for p in parts]),
        method=tuple(m for p in parts for m in p.method))
