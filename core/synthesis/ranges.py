"""Normal ranges of motion for the synthesis' joint-range penalty.

The leg and back joints of OpenSim's gait models (and of the built-in body, which takes its
leg joints from gait2392) are given ranges of +-90 degrees or so: wide enough for any
capture's inverse kinematics, not where a body can go. A synthesised motion is only kept
off positions no body can take by the joint-range penalty (:mod:`.criteria`), so it
penalises excursions beyond the normal ranges of motion of the American Academy of
Orthopaedic Surgeons (AAOS 1965, *Joint Motion: Method of Measuring and Recording*; the
values as tabulated by Norkin & White, *Measurement of Joint Motion*), in the sign
conventions of OpenSim's gait models:

========================  =======================================  ================
coordinate                AAOS normal range                        range, deg
========================  =======================================  ================
``hip_flexion``           flexion 120, extension 30                -30 to 120
``hip_adduction``         adduction 30, abduction 45               -45 to 30
``hip_rotation``          internal 45, external 45                 -45 to 45
``knee_angle``            flexion 135, extension 0                 model's to 0 (below)
``ankle_angle``           dorsiflexion 20-30, plantar flexion 50   -50 to 30 (see below)
``lumbar_extension``      thoracolumbar extension 25, flexion 80   -80 to 25
``lumbar_bending``        lateral flexion 35 each side             -35 to 35
``lumbar_rotation``       rotation 45 each side                    -45 to 45
========================  =======================================  ================

Without them, minimum muscle action lets the swing foot hang at the ankle's +-90 degree
limit (measured on the gait example: -82 degrees, where no muscle of the model resists).
The knee's extension stops at 0 (:data:`EXTENSION_STOPS_DEG`; AAOS: extension 0, flexion
135; the model's flexion range is kept, of either sign: gait2392's and the built-in knee
flex negative, Rajagopal's positive). Without that stop, on the adult gait example
(2026-12-24) minimum muscle action held the stance and landing knees up to 9 degrees past
straight (their models allow 10), where the closed chain is nearly singular: 10 ms after
the foot-strike the landing knee's IK solution went from -7.5 degrees to +7.2 and back to
-5.1, and the ZMP spiked 13 cm outside the feet at that frame. The ankle's dorsiflexion
stops at 30 degrees, the upper end of Kapandji's 20-30 (*The Physiology of the Joints*,
vol. 2) rather than AAOS's 20, which is measured unloaded: a body leaning over its stance
foot to keep its ZMP inside needed more than 20 on the kick-like test motion of
``tests/test_synthesis_stability.py`` (a 20 degree limit left its ZMP out at 9 of 61
frames), and with no limit minimum muscle action crouched over a stance ankle dorsiflexed
41 degrees (the gait example). Each range is intersected with the model's, and widened by
the caller to include the given boundary postures.
"""

from __future__ import annotations

import numpy as np

from ..model import BodyModel

__all__ = ["EXTENSION_STOPS_DEG", "NORMAL_RANGES_DEG", "normal_ranges"]

#: Coordinate name (without the side suffix) -> (low, high), degrees.
NORMAL_RANGES_DEG = {
    "hip_flexion": (-30.0, 120.0),
    "hip_adduction": (-45.0, 30.0),
    "hip_rotation": (-45.0, 45.0),
    "ankle_angle": (-50.0, 30.0),  # dorsiflexion: see the module docstring
    "lumbar_extension": (-80.0, 25.0),
    "lumbar_bending": (-35.0, 35.0),
    "lumbar_rotation": (-45.0, 45.0),
}

#: Coordinate name -> its normal extension beyond zero, degrees, for joints whose flexion
#: sign differs between models: flexion is the side of zero the model's range reaches
#: further to, and keeps the model's limit; extension stops this far on the other side.
EXTENSION_STOPS_DEG = {
    "knee_angle": 0.0,  # AAOS: extension 0, flexion 135
}


def normal_ranges(model: BodyModel, coordinates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The model's ranges of ``coordinates`` (rad or m), narrowed to the normal ranges of
    motion where one is known for the coordinate's name.

    Parameters
    ----------
    model : BodyModel
    coordinates : ndarray of int, shape (J,)

    Returns
    -------
    low, high : ndarray, shape (J,)
    """
    low = np.array([model.coordinates[c].range[0] for c in coordinates], dtype=float)
    high = np.array([model.coordinates[c].range[1] for c in coordinates], dtype=float)
    for j, c in enumerate(coordinates):
        coordinate = model.coordinates[c]
        if coordinate.kind == "translational":
            continue
        name = coordinate.name
        for suffix in ("_r", "_l"):
            if name.endswith(suffix):
                name = name[: -len(suffix)]
        if name in EXTENSION_STOPS_DEG:
            stop = np.radians(EXTENSION_STOPS_DEG[name])
            if -low[j] > high[j]:  # flexes negative
                high[j] = min(high[j], stop)
            else:
                low[j] = max(low[j], -stop)
        elif name in NORMAL_RANGES_DEG:
            lo, hi = np.radians(np.asarray(NORMAL_RANGES_DEG[name], dtype=float))
            low[j], high[j] = max(low[j], lo), min(high[j], hi)
            if low[j] > high[j]:  # a model whose range misses the normal one: keep its own
                low[j] = model.coordinates[c].range[0]
                high[j] = model.coordinates[c].range[1]
    return low, high
