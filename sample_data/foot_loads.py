"""Each foot's ground reaction in the SYNTHETIC sample walk: the body's own inverse dynamics,
handed from foot to foot as the plates under the feet would see it.

The total reaction is what the motion needs (:func:`musclemotion.core.dynamics.newton_euler`'s
root wrench: gravity and inertia): the feet together carry exactly the wrench an inverse
dynamics of the motion asks of the ground, at its zero-moment point (ZMP) on the floor.

- Single support: the stance foot takes it all, its centre of pressure (COP) at the ZMP
  (as the paper's rule, :func:`musclemotion.core.external_loads.share_ground_reaction`).
- Double support: each foot's COP is the point of its sole nearest the ZMP along the
  walking direction (the trailing foot's toes, the leading foot's heel while the ZMP runs
  between the feet), and the shares follow from where the ZMP is between the two COPs
  (``(1 - w) c_trail + w c_lead = zmp``): the leading foot takes load as the ZMP leaves
  the trailing foot and all of it once the ZMP is under the leading sole. Sideways each
  COP moves from the middle of its sole by the least amounts (in proportion to its share)
  that meet the ZMP. Force, moment about any
  point and free torque then add up to the total exactly.

The paper's rule would put both shares at the ZMP, between the feet; under a plate that is
the striking heel carrying half the weight 10-20 cm behind it, ankle torques no muscle
makes (the analysis of the sample would flag those frames).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from musclemotion.core.dynamics import newton_euler
from musclemotion.core.zmp import contact_point_positions, default_feet

from . import gait


@dataclass(frozen=True)
class FootLoads:
    """Each foot's ground reaction, model frame (Y up), at ``times``.

    Attributes
    ----------
    wrench : ndarray, shape (N, 2, 6)
        ``[moment about the ground origin (N m); force (N)]`` per foot (right, left:
        :func:`~musclemotion.core.zmp.default_feet`'s order); zero in swing.
    share : ndarray, shape (N, 2)
        Each foot's fraction of the total (sums to 1).
    cop : ndarray, shape (N, 2, 3)
        Each foot's centre of pressure on the floor (height 0), m; NaN in swing.
    zmp : ndarray, shape (N, 3)
        The zero-moment point of the whole reaction on the floor, m.
    """

    wrench: np.ndarray
    share: np.ndarray
    cop: np.ndarray
    zmp: np.ndarray


def _soles(walk: gait.Walk, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each foot's sole along the walking direction X: rear and front ends (N, 2, 2) and
    its mean sideways position Z (N, 2), from its contact points, m."""
    feet = default_feet(walk.model)
    pos, owner = contact_point_positions(walk.model, q, feet)
    ends = np.stack([np.stack([pos[:, owner == k, 0].min(axis=1),
                               pos[:, owner == k, 0].max(axis=1)], axis=1)
                     for k in range(len(feet))], axis=1)
    side = np.stack([pos[:, owner == k, 2].mean(axis=1) for k in range(len(feet))], axis=1)
    return ends, side


def _double_support(ends, side, zmp, trail, lead):
    """Shares and COPs of a double support, frames (D,) with feet ``trail`` and ``lead``."""
    D = zmp.shape[0]
    rows = np.arange(D)
    x_t = np.clip(zmp[:, 0], ends[rows, trail, 0], ends[rows, trail, 1])
    x_l = np.clip(zmp[:, 0], ends[rows, lead, 0], ends[rows, lead, 1])
    gap = x_l - x_t
    w = np.where(gap > 1e-9, (zmp[:, 0] - x_t) / np.where(gap > 1e-9, gap, 1.0),
                 (zmp[:, 0] > x_t).astype(float))
    w = np.clip(w, 0.0, 1.0)
    # sideways: the least moves (each in proportion to its share) that meet the ZMP
    miss = (zmp[:, 2] - ((1 - w) * side[rows, trail] + w * side[rows, lead])) \
        / ((1 - w) ** 2 + w**2)
    cop_t = np.stack([x_t, np.zeros(D), side[rows, trail] + (1 - w) * miss], axis=1)
    cop_l = np.stack([x_l, np.zeros(D), side[rows, lead] + w * miss], axis=1)
    return w, cop_t, cop_l


def foot_loads(walk: gait.Walk, times: np.ndarray) -> FootLoads:
    """The feet's ground reactions of ``walk`` at ``times`` (N,) (module docstring)."""
    times = np.asarray(times, dtype=float)
    q, qd, qdd = (walk.coordinates(times, d) for d in range(3))
    total = newton_euler(walk.model, q, qd, qdd).root_wrench  # needed from the ground
    moment, force = total[:, :3], total[:, 3:]
    # on the floor (y = 0): moment = zmp x force + free torque along Y
    zmp = np.stack([moment[:, 2] / force[:, 1], np.zeros(len(times)),
                    -moment[:, 0] / force[:, 1]], axis=1)
    free = moment[:, 1] - (zmp[:, 2] * force[:, 0] - zmp[:, 0] * force[:, 2])
    stance = walk.in_stance(times)
    share = stance / np.maximum(stance.sum(axis=1, keepdims=True), 1)
    cop = np.where(stance[..., None], zmp[:, None, :], np.nan)
    both = stance.all(axis=1)
    if both.any():
        ends, side = _soles(walk, q[both])
        lead = (ends.mean(axis=2)[:, 1] > ends.mean(axis=2)[:, 0]).astype(int)
        w, cop_t, cop_l = _double_support(ends, side, zmp[both], 1 - lead, lead)
        rows = np.arange(w.size)
        s, c = share[both], cop[both]
        s[rows, lead], s[rows, 1 - lead] = w, 1 - w
        c[rows, lead], c[rows, 1 - lead] = cop_l, cop_t
        share[both], cop[both] = s, c
    f = share[..., None] * force[:, None, :]
    m = np.cross(np.nan_to_num(cop), f)
    m[..., 1] += share * free[:, None]
    return FootLoads(np.concatenate((m, f), axis=2), share, cop, zmp)
