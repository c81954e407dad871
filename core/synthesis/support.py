"""The support area and the distance of the ZMP to it, for the optimiser.

:func:`musclemotion.core.zmp.stability` is the paper's s (``F_v`` times the distance from
the ZMP to the support polygon, zero inside). An optimiser pushing a ZMP inside needs more:
a value that keeps decreasing until the ZMP is some way inside (so that the result is not
left on the edge), and that is smooth enough for BFGS. Here:

- ``g`` = the largest signed distance of the ZMP beyond the polygon's edges,
  ``max_i n_i . (z - v_i)`` with ``n_i`` the outward normal of edge ``i``: the exact
  signed distance inside a convex polygon (negative), positive outside (there a lower
  bound of the distance, equal to it except in the corner regions); for a polygon of one
  or two points (a line contact) the distance to it;
- ``s_margin = F_v max(0, g + margin)^2 / (1 cm)``: zero exactly when the ZMP is at least
  ``margin`` inside the polygon, the paper's ``F_v d`` at 1 cm beyond it, continuously
  differentiable, and growing quadratically so that a quasi-Newton method sees the
  curvature of large excursions (a linear penalty is flat there).

For the optimiser :func:`smooth_signed_distance` goes further: the polygon is described by
its support function in 128 directions ``u`` (the largest ``u . p`` over the sole points),
the distance is the largest ``u . z - h(u)`` (the intersection of 128 supporting half-planes
circumscribes the hull: along an edge of length ``L`` whose normal falls between two
directions it lies up to ``L sin(1.4 deg)`` outside, 1.5 cm on the 60 cm edge between two
feet in double support, so the stabilisation checks the exact polygon and raises the margin
where they differ), both maxima are log-sum-exp maxima with a
1 mm temperature, and a sole point rising towards the contact tolerance leaves the
support gradually over its last 5 mm (its ``u . p`` lowered by a hundred times its
Huber-ramped height above 5 mm below the tolerance: 25 cm, more than a foot's length, by
the time it reaches the tolerance, where :func:`signed_distance` drops it), so that the
smooth polygon is never larger than the exact one -- a ZMP inside it is inside the exact
one -- while the value stays smooth in the posture and cheap for thousands of samples at
once (no hull is built).
"""

from __future__ import annotations

import numpy as np

from ..zmp import support_polygon

__all__ = ["huber_ramp", "signed_distance", "smooth_signed_distance", "support_distance",
           "support_function", "support_margin"]

_HUBER = 0.005  # m
_DIRECTIONS = 128
_TEMPERATURE = 1e-3  # m
_MARGIN_UNIT = 0.01  # m
_LIFT_GAIN = 100.0


def _plane_basis(up: np.ndarray) -> np.ndarray:
    """Horizontal axes (2, 3) with ``e0 x e1 = up``, built as
    :func:`~musclemotion.core.zmp.support_polygon` builds them (its vertices are
    counter-clockwise in this basis)."""
    trial = np.eye(3)[np.argmin(np.abs(up))]
    e0 = trial - up * (trial @ up)
    e0 /= np.linalg.norm(e0)
    return np.stack((e0, np.cross(up, e0)))


def huber_ramp(x: np.ndarray, width: float = _HUBER) -> np.ndarray:
    """0 for x <= 0, ``x^2 / (2 width)`` up to ``width``, then ``x - width / 2``."""
    x = np.asarray(x, dtype=float)
    return np.where(x <= 0.0, 0.0, np.where(x < width, x * x / (2.0 * width),
                                            x - 0.5 * width))


def signed_distance(zmp: np.ndarray, points: np.ndarray, down: np.ndarray, up: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance of the ZMP beyond the support polygon (see the module docstring).

    Parameters
    ----------
    zmp : ndarray, shape (F, 3)
        m, in ground (NaN gives NaN).
    points : ndarray, shape (F, P, 3)
        Sole points, m.
    down : ndarray of bool, shape (F, P)
        Which points support the body.
    up : ndarray, shape (3,)

    Returns
    -------
    g : ndarray, shape (F,)
        m: negative inside, positive outside; +inf where no point is down.
    polygon : ndarray, shape (F, P, 3)
        The support polygon (:func:`~musclemotion.core.zmp.support_polygon`).
    """
    up = np.asarray(up, dtype=float)
    poly = support_polygon(points, down, up)
    basis = _plane_basis(up)
    v = poly @ basis.T  # (F, P, 2), NaN rows after the vertices
    z = np.asarray(zmp, dtype=float) @ basis.T  # (F, 2)
    valid = np.all(np.isfinite(v), axis=-1)
    k = valid.sum(axis=1)
    F, P, _ = v.shape
    idx = np.arange(P)[None, :]
    nxt = np.where(idx + 1 < k[:, None], idx + 1, 0)
    w = np.take_along_axis(v, nxt[..., None], axis=1)
    e = w - v
    length = np.linalg.norm(e, axis=-1)
    normal = np.stack([e[..., 1], -e[..., 0]], axis=-1) / np.where(length > 0, length,
                                                                     1.0)[..., None]
    d = np.sum(normal * (z[:, None, :] - v), axis=-1)
    d = np.where(valid & (length > 1e-12), d, -np.inf)
    g = np.max(d, axis=1)
    # one or two points: the distance to the point or the segment
    few = k <= 2
    if few.any():
        a = v[few, 0]
        b = np.where((k[few] == 2)[:, None], v[few, 1], a)
        ab = b - a
        L2 = np.sum(ab * ab, axis=-1)
        t = np.clip(np.sum((z[few] - a) * ab, axis=-1) / np.where(L2 > 0, L2, 1.0), 0, 1)
        g[few] = np.linalg.norm(z[few] - (a + t[:, None] * ab), axis=-1)
    g = np.where(k == 0, np.inf, g)
    return g, poly


def _soft_max(x: np.ndarray, axis: int, tau: float) -> np.ndarray:
    m = np.max(x, axis=axis, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    return (m + tau * np.log(np.sum(np.exp((x - m) / tau), axis=axis, keepdims=True))
            ).squeeze(axis)


def smooth_signed_distance(zmp: np.ndarray, points: np.ndarray, heights: np.ndarray,
                           foot_down: np.ndarray, floor: float, tolerance: float,
                           up: np.ndarray) -> np.ndarray:
    """A smooth version of :func:`signed_distance` (see the module docstring).

    Parameters
    ----------
    zmp : ndarray, shape (F, 3)
    points : ndarray, shape (F, P, 3)
        Sole points, m.
    heights : ndarray, shape (F, P)
        Their heights along up, m.
    foot_down : ndarray of bool, shape (F, P)
        Whether each point's foot is down.
    floor, tolerance : float
        m.
    up : ndarray, shape (3,)

    Returns
    -------
    ndarray, shape (F,)
        m.
    """
    return support_distance(zmp, support_function(points, heights, foot_down, floor,
                                                  tolerance, up), up)


#: The support function's horizontal directions, (2, D).
_ANGLES = np.linspace(0.0, 2.0 * np.pi, _DIRECTIONS, endpoint=False)
_U = np.stack([np.cos(_ANGLES), np.sin(_ANGLES)])


def support_function(points: np.ndarray, heights: np.ndarray, foot_down: np.ndarray,
                     floor: float, tolerance: float, up: np.ndarray) -> np.ndarray:
    """The smooth support function of the sole points in :data:`_DIRECTIONS` horizontal
    directions (F, D), m: the first half of :func:`smooth_signed_distance` (arguments
    as there), which depends on the sole points alone."""
    up = np.asarray(up, dtype=float)
    p = np.asarray(points, dtype=float) @ _plane_basis(up).T  # (F, P, 2)
    lift = _LIFT_GAIN * huber_ramp(np.asarray(heights) - floor - tolerance + _HUBER)
    proj = p @ _U - lift[..., None]  # (F, P, D)
    proj = np.where(np.asarray(foot_down)[..., None], proj, -np.inf)
    return _soft_max(proj, axis=1, tau=_TEMPERATURE)  # (F, D)


def support_distance(zmp: np.ndarray, support: np.ndarray, up: np.ndarray) -> np.ndarray:
    """:func:`smooth_signed_distance` of ZMPs (F, 3) from their rows' support functions
    (F, D) (:func:`support_function`), m, shape (F,)."""
    z = np.nan_to_num(np.asarray(zmp, dtype=float)) @ _plane_basis(
        np.asarray(up, dtype=float)).T  # (F, 2)
    return _soft_max(z @ _U - support, axis=1, tau=_TEMPERATURE)


def support_margin(g: np.ndarray, vertical_force: np.ndarray, margin: float) -> np.ndarray:
    """``F_v max(0, g + margin)^2 / (1 cm)`` (N m): zero once the ZMP is ``margin`` (m)
    inside."""
    fv = np.clip(np.nan_to_num(np.asarray(vertical_force, dtype=float)), 0.0, None)
    gg = np.where(np.isfinite(g), g, 0.0)
    return fv * np.clip(gg + margin, 0.0, None) ** 2 / _MARGIN_UNIT
