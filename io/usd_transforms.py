"""Rigid transforms and rotations for USD skeletal animation.

Numpy transforms here act on column vectors (translation in the last column), shape
(..., 4, 4); USD's ``GfMatrix4d`` acts on row vectors (:func:`usd_matrices` transposes).
Quaternions are (x, y, z, w), as USD stores them (i, j, k, real). Lengths in m.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

_UP_ROTATION = {  # column-vector rotation taking a frame with key[0] up to key[1] up
    ("Y", "Z"): np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]),
    ("Z", "Y"): np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),
}


def inverse_rigid(xf: np.ndarray) -> np.ndarray:
    """Inverse of rigid transforms, shape (..., 4, 4)."""
    out = np.zeros_like(xf)
    rot_t = np.swapaxes(xf[..., :3, :3], -1, -2)
    out[..., :3, :3] = rot_t
    out[..., :3, 3] = -(rot_t @ xf[..., :3, 3, None])[..., 0]
    out[..., 3, 3] = 1.0
    return out


def local_transforms(world: np.ndarray, parents: Sequence[int]) -> np.ndarray:
    """Each joint relative to its parent (roots: relative to the skeleton).

    Parameters
    ----------
    world : ndarray, shape (..., B, 4, 4)
    parents : sequence of int, length B

    Returns
    -------
    ndarray, shape (..., B, 4, 4)
        parent <- body.
    """
    parents = np.asarray(parents)
    local = world.copy()
    child = np.flatnonzero(parents >= 0)
    local[..., child, :, :] = inverse_rigid(world[..., parents[child], :, :]) @ world[
        ..., child, :, :]
    return local


def usd_matrices(xf: np.ndarray) -> np.ndarray:
    """Column-vector transforms (..., 4, 4) as USD's row-vector ``GfMatrix4d`` layout."""
    return np.ascontiguousarray(np.swapaxes(xf, -1, -2), dtype=np.float64)


def quaternions_xyzw(rot: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation matrices (column-vector convention).

    Shepperd's method: of the four equivalent formulas, use the one with the largest
    pivot, which is always >= 1/4 of the trace sum, so no cancellation.

    Parameters
    ----------
    rot : ndarray, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (..., 4)
        ``w >= 0`` is not enforced; see :func:`continuous_quaternions`.
    """
    r = rot
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    pivots = np.stack([1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22,
                       1 + m00 + m11 + m22], -1)
    s01, d01 = r[..., 0, 1] + r[..., 1, 0], r[..., 1, 0] - r[..., 0, 1]
    s02, d02 = r[..., 0, 2] + r[..., 2, 0], r[..., 0, 2] - r[..., 2, 0]
    s12, d12 = r[..., 1, 2] + r[..., 2, 1], r[..., 2, 1] - r[..., 1, 2]
    cand = np.stack([
        np.stack([pivots[..., 0], s01, s02, d12], -1),
        np.stack([s01, pivots[..., 1], s12, d02], -1),
        np.stack([s02, s12, pivots[..., 2], d01], -1),
        np.stack([d12, d02, d01, pivots[..., 3]], -1),
    ], -2)  # (..., 4 formulas, 4 components)
    k = np.argmax(pivots, -1)
    q = np.take_along_axis(cand, k[..., None, None], -2)[..., 0, :]
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def continuous_quaternions(q: np.ndarray) -> np.ndarray:
    """Flip signs along axis 0 (frames) so consecutive quaternions have a positive dot
    product (interpolation then takes the short way); frame 0 has ``w >= 0``.

    Parameters
    ----------
    q : ndarray, shape (F, ..., 4)
    """
    sign0 = np.where(q[:1, ..., 3:] < 0, -1.0, 1.0)
    dots = np.sum(q[1:] * q[:-1], axis=-1, keepdims=True)
    steps = np.where(dots < 0, -1.0, 1.0)
    signs = np.concatenate([sign0, sign0 * np.cumprod(steps, axis=0)], 0)
    return q * signs


def up_rotation(source: str, target: str) -> np.ndarray:
    """The rotation (3, 3) taking a ground with ``source`` up ("Y" or "Z") to one with
    ``target`` up, about X (column vectors); the identity where they are the same."""
    return np.eye(3) if source == target else _UP_ROTATION[(source, target)]


def rigid_defects(xf: np.ndarray, tol: float) -> np.ndarray:
    """Which bodies' transforms are not a rotation and a translation, at any frame.

    Parameters
    ----------
    xf : ndarray, shape (F, B, 4, 4)
    tol : float
        Largest ``|R' R - I|`` accepted.

    Returns
    -------
    ndarray of bool, shape (B,)
        True where ``R`` is not orthonormal to ``tol``, is a reflection, or the bottom row
        is not ``(0, 0, 0, 1)``.
    """
    rot = xf[..., :3, :3]
    err = np.abs(np.swapaxes(rot, -1, -2) @ rot - np.eye(3)).max(axis=(0, 2, 3))
    det = np.linalg.det(rot).min(axis=0)
    bottom = np.abs(xf[..., 3, :] - [0.0, 0.0, 0.0, 1.0]).max(axis=(0, 2))
    return (err > tol) | (det <= 0) | (bottom > 0)
