"""Nagurka's trajectory basis: a quintic polynomial plus M harmonics (paper, eqs. 25-27).

On an interval ``[ta, tb]`` of length ``L`` each independent coordinate is

``q(t) = P(t) + sum_m a_m cos(2 pi m tau / L) + b_m sin(2 pi m tau / L)``,  ``tau = t - ta``

(the paper's eq. 27 with ``t0 = 0``; a phase that starts later counts its own time from its
start). The quintic ``P`` has six coefficients; they are fixed by six boundary values:
position, velocity **and acceleration** at both ends. The paper names position and velocity;
the polynomial's remaining two degrees of freedom are fixed here by the acceleration at each
end, taken from the capture (the filtered second derivative at the chosen frames) or set to
zero for postures given at rest -- whatever the boundary state carries. Fixing it keeps the
boundary state continuous to the second derivative where a coordinate changes from
dependent to independent at a contact event, so joint torques do not jump there from the
trajectory itself.

"The coefficients of the polynomial are adjusted so that the boundary conditions are met"
(section 3.7): the Fourier part's own boundary values (``phi(0) = phi(L) = sum a_m``,
``phi'(0) = phi'(L) = sum w_m b_m``, ``phi''(0) = phi''(L) = -sum w_m^2 a_m`` with
``w_m = 2 pi m / L``) are subtracted from the boundary vector the polynomial interpolates.
So with ``H(t)`` the quintic Hermite basis (6 functions) and ``F(t)`` the 2M Fourier
functions, ``E`` their boundary values (6 x 2M):

``q(t) = H(t) b + (F(t) - H(t) E) c``

exactly, for any coefficient vector ``c = (a_1..a_M, b_1..b_M)``: the boundary conditions
hold to rounding error whatever the optimiser does, and ``q`` is linear in ``b`` and ``c``,
so its derivatives with respect to them are the constant matrices :attr:`Basis.fourier`
and :attr:`Basis.hermite` (no finite differences).

Derivatives in time up to the third (for the torque-change criterion) are exact too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BC_LABELS", "Basis", "basis", "harmonic_scale"]

#: Order of the six boundary values in ``b``.
BC_LABELS = ("q_start", "qd_start", "qdd_start", "q_end", "qd_end", "qdd_end")
_ORDERS = 4  # value, first, second, third derivative


def _monomials(u: np.ndarray, order: int) -> np.ndarray:
    """d^order/du^order of ``[1, u, ..., u^5]`` at ``u`` (T,) -> (T, 6)."""
    out = np.zeros((u.size, 6))
    for j in range(order, 6):
        coef = 1.0
        for k in range(order):
            coef *= j - k
        out[:, j] = coef * u ** (j - order)
    return out


def _hermite(u: np.ndarray, length: float) -> np.ndarray:
    """Quintic Hermite basis and its time derivatives, shape (4, T, 6).

    Column k multiplies boundary value k of :data:`BC_LABELS` (in SI units, not scaled by
    ``length``): the monomial coefficients in ``u = tau / L`` solve the 6 x 6 system of the
    boundary conditions, whose velocity rows carry ``1/L`` and acceleration rows ``1/L^2``.
    """
    ends = np.array([0.0, 1.0])
    rows = []
    for e in ends:
        for order in range(3):
            rows.append(_monomials(np.array([e]), order)[0] / length**order)
    A = np.array([rows[0], rows[1], rows[2], rows[3], rows[4], rows[5]])
    inv = np.linalg.inv(A)  # (6 monomials, 6 boundary values)
    return np.stack([_monomials(u, d) @ inv / length**d for d in range(_ORDERS)])


def _fourier(tau: np.ndarray, length: float, harmonics: int) -> np.ndarray:
    """cos/sin(w_m tau) and their time derivatives, shape (4, T, 2M)."""
    m = np.arange(1, harmonics + 1)
    w = 2.0 * np.pi * m / length
    ph = tau[:, None] * w[None, :]
    c, s = np.cos(ph), np.sin(ph)
    out = np.empty((_ORDERS, tau.size, 2 * harmonics))
    out[0, :, :harmonics], out[0, :, harmonics:] = c, s
    out[1, :, :harmonics], out[1, :, harmonics:] = -w * s, w * c
    out[2, :, :harmonics], out[2, :, harmonics:] = -w**2 * c, -w**2 * s
    out[3, :, :harmonics], out[3, :, harmonics:] = w**3 * s, -w**3 * c
    return out


def harmonic_scale(harmonics: int) -> np.ndarray:
    """A scale for the coefficients, shape (2M,): ``1 / m^2`` for harmonic ``m``.

    With ``c = scale * x`` every unit of ``x`` changes the acceleration by the same amount
    whatever the harmonic, which keeps the optimiser's problem well conditioned.
    """
    m = np.arange(1, harmonics + 1, dtype=float)
    return np.concatenate([1.0 / m**2, 1.0 / m**2])


@dataclass(frozen=True)
class Basis:
    """The basis of one interval, evaluated at sample times.

    Attributes
    ----------
    start, end : float
        The interval, s.
    harmonics : int
        M.
    times : ndarray, shape (T,)
        Sample times, s (inside the interval, ends included).
    hermite : ndarray, shape (4, T, 6)
        ``d^k q / d b`` for k = 0..3 (value, velocity, acceleration, jerk).
    fourier : ndarray, shape (4, T, 2M [+ k])
        ``d^k q / d c``: the Fourier functions with the polynomial's correction
        (``F - H E``), so that they vanish, with their first two derivatives, at both ends
        (and, where a layout frees the end accelerations, their Hermite functions after
        them, :func:`.layout.make_grid`).
    """

    start: float
    end: float
    harmonics: int
    times: np.ndarray
    hermite: np.ndarray
    fourier: np.ndarray

    def evaluate(self, b: np.ndarray, c: np.ndarray | None = None, order: int = 2) -> np.ndarray:
        """Coordinates and their time derivatives.

        Parameters
        ----------
        b : ndarray, shape (k, 6)
            Boundary values of k coordinates in the order of :data:`BC_LABELS` (rad, rad/s,
            rad/s^2 or m, m/s, m/s^2).
        c : ndarray, shape (k, 2M), optional
            Fourier coefficients (cosines then sines), rad or m; zero if omitted.
        order : int
            Highest time derivative returned (0-3).

        Returns
        -------
        ndarray, shape (order + 1, T, k)
            ``q``, ``qd``, ``qdd`` (and ``qddd``) at :attr:`times`.
        """
        b = np.atleast_2d(np.asarray(b, dtype=float))
        out = np.einsum("dtj,kj->dtk", self.hermite[: order + 1], b)
        if c is not None and self.fourier.shape[-1]:
            c = np.atleast_2d(np.asarray(c, dtype=float))
            out += np.einsum("dtj,kj->dtk", self.fourier[: order + 1], c)
        return out


def basis(start: float, end: float, harmonics: int, times: np.ndarray) -> Basis:
    """The quintic-plus-Fourier basis of ``[start, end]`` at ``times``.

    Parameters
    ----------
    start, end : float
        s, ``end > start``.
    harmonics : int
        M >= 0.
    times : ndarray, shape (T,)
        s; should lie in ``[start, end]`` (the functions are defined beyond it too).

    Returns
    -------
    Basis
    """
    if not end > start:
        raise ValueError(f"an interval needs end > start, got [{start}, {end}]")
    if harmonics < 0:
        raise ValueError(f"harmonics must be >= 0, got {harmonics}")
    length = float(end - start)
    times = np.asarray(times, dtype=float).reshape(-1)
    tau = times - start
    H = _hermite(tau / length, length)
    if harmonics == 0:
        return Basis(float(start), float(end), 0, times, H, np.zeros((_ORDERS, times.size, 0)))
    F = _fourier(tau, length, harmonics)
    ends = _fourier(np.array([0.0, length]), length, harmonics)  # (4, 2, 2M)
    E = np.concatenate([ends[:3, 0], ends[:3, 1]])  # (6, 2M) in BC_LABELS order
    F = F - np.einsum("dtj,jc->dtc", H, E)
    return Basis(float(start), float(end), int(harmonics), times, H, F)
