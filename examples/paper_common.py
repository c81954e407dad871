"""Shared pieces of the paper's experiments (section 5): reference data, postures, reports.

The examples need the reference captures in ``../shared/reference`` beside the checkout
(or the folder named by ``MUSCLEMOTION_REFERENCE``); the kick needs none.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from musclemotion.core.kinematics import center_of_mass
from musclemotion.core.model import BodyModel
from musclemotion.core.synthesis.boundary import BoundaryState
from musclemotion.core.zmp import contact_point_positions, default_feet, up_vector

REPO = Path(__file__).resolve().parent.parent


def reference_folder() -> Path:
    """The reference data folder; raises FileNotFoundError saying where it looked."""
    folder = Path(os.environ.get("MUSCLEMOTION_REFERENCE", REPO.parent / "shared" / "reference"))
    if not folder.is_dir():
        raise FileNotFoundError(f"reference data not found at {folder} "
                                "(set MUSCLEMOTION_REFERENCE)")
    return folder


def at_rest(time: float, q: np.ndarray) -> BoundaryState:
    """A posture given at rest (zero velocity and acceleration)."""
    n = q.size
    return BoundaryState(float(time), np.array(q, dtype=float), np.zeros(n), np.zeros(n))


def heel_lift(model: BodyModel, q: np.ndarray) -> np.ndarray:
    """Height of each heel point above its height in the first frame, m, shape (T, 2)
    (right, left)."""
    feet = default_feet(model)
    pos, owner = contact_point_positions(model, q, feet)
    up = up_vector(model)
    heels = [int(np.flatnonzero(owner == k)[0]) for k in range(len(feet))]  # first point
    h = pos[:, heels] @ up
    return h - h[0]


def com(model: BodyModel, q: np.ndarray) -> np.ndarray:
    """Whole-body centre of mass, m, shape (T, 3)."""
    return center_of_mass(model, q)
