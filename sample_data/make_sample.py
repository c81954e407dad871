"""Generate ``sample_walk.c3d`` and ``sample_static.c3d``: a SYNTHETIC capture of the
built-in body walking, made self-consistently by musclemotion itself.

Nobody walked for these files. The walker is the built-in body
(:func:`musclemotion.core.builtin_model.default_model`, 1.75 m, 70 kg):

- its motion is the synthetic walk of :mod:`.gait` (textbook joint-angle curves as small
  Fourier series, balanced so the feet roll without sliding and the zero-moment point
  stays under them), stored in ``walk_design.py``;
- its markers are the model's own Plug-in Gait full-body markers (39: no SACR, the PSIS
  are there) by forward kinematics, with 1 mm of Gaussian noise (seeded) and two gaps
  (:data:`SAMPLE_GAPS`);
- the ground reactions are the model's own inverse dynamics of that motion (the whole
  reaction at the zero-moment point), handed from foot to foot in double support with
  each foot's centre of pressure on its own sole (:mod:`.foot_loads`), and written as
  type-2 force plates (464 x 508 mm, AMTI OR6 size), one under every footprint of the
  capture (:func:`plate_steps`: eight, the first and last stance only partly recorded),
  500 Hz; so plates and motion are dynamically consistent and every stance is measured;
- the gait events are the generated contacts (a foot is on the floor for 60 % of each
  1.05 s stride, Perry & Burnfield 2010);
- the subject's mass and height are in the file (PROCESSING).

``sample_static.c3d`` is the same body standing still (1.5 s, same markers and noise).

Regenerate (deterministic)::

    python -m musclemotion.sample_data.make_sample            # the two C3D files
    python -m musclemotion.sample_data.make_sample --design   # re-balance the walk first
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from musclemotion.core import kinematics as kin
from musclemotion.core.axes import rotation_between
from musclemotion.core.builtin_model import default_model
from musclemotion.core.capture import AxisConvention, Capture, Event, ForcePlate, Subject
from musclemotion.core.model import BodyModel
from musclemotion.core.preprocess import cop_from_wrench
from musclemotion.core.zmp import contact_point_positions, default_feet

from . import gait
from .foot_loads import foot_loads

GRAVITY = 9.80665  # m/s^2, standard gravity (CGPM 1901), the model's gravity
HERE = Path(__file__).resolve().parent
#: Plug-in Gait full-body markers of the sample (Vicon's names, the model's placements).
MARKERS = ("LFHD", "RFHD", "LBHD", "RBHD", "C7", "T10", "CLAV", "STRN", "RBAK",
           "LSHO", "LUPA", "LELB", "LFRM", "LWRA", "LWRB", "LFIN",
           "RSHO", "RUPA", "RELB", "RFRM", "RWRA", "RWRB", "RFIN",
           "LASI", "RASI", "LPSI", "RPSI",
           "LTHI", "LKNE", "LTIB", "LANK", "LHEE", "LTOE",
           "RTHI", "RKNE", "RTIB", "RANK", "RHEE", "RTOE")
#: Gaps put in the sample on purpose: (marker, first frame, frames). The first is short
#: enough for the default gap filling (10 frames), the second is not.
SAMPLE_GAPS = (("RFIN", 120, 6), ("LBHD", 200, 14))
_MODEL_AXES = AxisConvention(up="Y", forward="X")
LAB_AXES = AxisConvention(up="Z", forward="X")  # the C3D lab: Z up, walking along +X
_TO_LAB = rotation_between(_MODEL_AXES, LAB_AXES)


@dataclass(frozen=True)
class GaitParameters:
    """The sample's subject, recording and plates (SI units)."""

    height_m: float = 1.75
    mass_kg: float = 70.0
    duration_s: float = 3.5
    rate_hz: float = 100.0
    analog_rate_hz: float = 500.0  # 5 samples a frame: half the file of 1000 Hz
    static_duration_s: float = 1.5
    marker_noise_m: float = 0.001  # SD of each coordinate, a good optical system
    seed: int = 7
    plate_size: tuple[float, float] = (0.508, 0.464)  # along lab X and Y, m (AMTI OR6)


@lru_cache(maxsize=4)
def subject_model(height_m: float, mass_kg: float) -> BodyModel:
    """The walker: the built-in body for the subject."""
    return default_model(height_m, mass_kg)


def sample_walk(p: GaitParameters) -> gait.Walk:
    """The stored synthetic walk (``walk_design.py``) on the subject's body."""
    from . import walk_design

    if (walk_design.HEIGHT_M, walk_design.MASS_KG) != (p.height_m, p.mass_kg):
        raise ValueError("walk_design.py was made for another subject; run --design")
    return gait.walk_from_design(subject_model(p.height_m, p.mass_kg), walk_design)


def _lab(vectors: np.ndarray) -> np.ndarray:
    return np.asarray(vectors) @ _TO_LAB.T


def com_acceleration(times: np.ndarray, p: GaitParameters | None = None) -> np.ndarray:
    """Acceleration of the walker's centre of mass, lab frame (Z up), m/s^2, (N, 3): the
    total ground reaction the motion needs is ``m (a + g)`` (Newton)."""
    p = p or GaitParameters()
    walk = sample_walk(p)
    times = np.asarray(times, dtype=float)
    q, qd, qdd = (walk.coordinates(times, d) for d in range(3))
    from musclemotion.core.dynamics import newton_euler

    force = newton_euler(walk.model, q, qd, qdd).root_wrench[:, 3:]
    return _lab(force / walk.model.mass + walk.model.gravity)


def _stride(walk: gait.Walk, times: np.ndarray, foot: str) -> np.ndarray:
    u = walk.phase(times) - (0.5 if foot == "right" else 0.0)
    return np.floor(u).astype(int)


def _strike_s(walk: gait.Walk, foot: str, stride: int) -> float:
    return walk.first_left_strike_s + (stride + (0.5 if foot == "right" else 0.0)) * walk.stride_s


def plate_steps(walk: gait.Walk, p: GaitParameters) -> tuple[tuple[str, str, int], ...]:
    """One plate per foot strike: ``(name, foot, stride)`` for every stance that is on the
    floor at some time of the capture (the first and last only in part), named FP1, FP2...
    in the order they are stepped on (along the walkway, +X)."""
    steps = []
    for foot in ("left", "right"):
        for stride in range(-2, int(p.duration_s / walk.stride_s) + 2):
            start = _strike_s(walk, foot, stride)
            if start < p.duration_s and start + walk.stance * walk.stride_s > 0.0:
                steps.append((start, foot, stride))
    return tuple((f"FP{i + 1}", foot, stride)
                 for i, (_, foot, stride) in enumerate(sorted(steps)))


def plate_centres(walk: gait.Walk, p: GaitParameters) -> dict[str, np.ndarray]:
    """Each plate's surface centre (lab frame, m): under the middle of its footprint over
    the whole stance (the walk is known beyond the capture's ends)."""
    feet = default_feet(walk.model)
    names = [f.name for f in feet]
    out = {}
    for name, foot, stride in plate_steps(walk, p):
        k = names.index(foot)
        start = _strike_s(walk, foot, stride)
        times = np.linspace(start, start + walk.stance * walk.stride_s, 64)
        pos, owner = contact_point_positions(walk.model, walk.coordinates(times), feet)
        centre = _lab(pos[:, owner == k].mean(axis=(0, 1)))
        centre[2] = 0.0  # the floor
        out[name] = centre
    return out


def _corners(centre: np.ndarray, size: tuple[float, float]) -> np.ndarray:
    """C3D corner order for a plate whose x is lab +X and y lab -Y (z down), (4, 3)."""
    a, b = 0.5 * size[0], 0.5 * size[1]
    cx, cy, cz = centre
    return np.array([[cx + a, cy - b, cz], [cx - a, cy - b, cz],
                     [cx - a, cy + b, cz], [cx + a, cy + b, cz]])


def force_plates(walk: gait.Walk, p: GaitParameters) -> tuple[ForcePlate, ...]:
    """The plates' ground reactions at the analog rate (lab frame, Z up): each plate
    carries the load of the foot standing on it (:func:`.foot_loads.foot_loads`) during
    that stance, nothing else."""
    n = int(round(p.duration_s * p.analog_rate_hz))
    times = np.arange(n) / p.analog_rate_hz
    loads = foot_loads(walk, times)
    names = [f.name for f in default_feet(walk.model)]
    centres = plate_centres(walk, p)
    plates = []
    for name, foot, stride in plate_steps(walk, p):
        k = names.index(foot)
        on = (walk.in_stance(times)[:, k] & (_stride(walk, times, foot) == stride))[:, None]
        wrench = np.where(on, loads.wrench[:, k], 0.0)
        moment, force = _lab(wrench[:, :3]), _lab(wrench[:, 3:])
        corners = _corners(centres[name], p.plate_size)
        cop, free = cop_from_wrench(force, moment, corners.mean(axis=0),
                                    np.array([0.0, 0.0, 1.0]))
        plates.append(ForcePlate(name, p.analog_rate_hz, force, moment, cop, free, corners,
                                 plate_type=2))
    return tuple(plates)


def gait_events(walk: gait.Walk, p: GaitParameters) -> tuple[Event, ...]:
    """Foot Strike and Foot Off of both feet: where the generated contacts begin and end."""
    events = []
    for context, offset in (("Left", 0.0), ("Right", 0.5)):
        strike = walk.first_left_strike_s + offset * walk.stride_s
        for k in range(-2, int(p.duration_s / walk.stride_s) + 2):
            for label, t in (("Foot Strike", strike + k * walk.stride_s),
                             ("Foot Off", strike + (k + walk.stance) * walk.stride_s)):
                if 0.0 <= t < p.duration_s - 0.5 / p.rate_hz:
                    events.append(Event(label, context, round(t, 6)))
    return tuple(sorted(events, key=lambda e: e.time_s))


def marker_positions(model: BodyModel, q: np.ndarray) -> np.ndarray:
    """The :data:`MARKERS` of ``model`` at poses ``q`` (F, n), lab frame, m, (F, 39, 3)."""
    index = [model.marker_names.index(n) for n in MARKERS]
    return _lab(kin.marker_positions(model, q)[:, index])


def _noisy(markers: np.ndarray, p: GaitParameters, stream: int) -> np.ndarray:
    rng = np.random.default_rng([p.seed, stream])
    return markers + rng.normal(0.0, p.marker_noise_m, markers.shape)


def _subject(p: GaitParameters) -> Subject:
    return Subject(name="synthetic walker", mass_kg=p.mass_kg, height_m=p.height_m)


def build_capture(params: GaitParameters | None = None, gaps=SAMPLE_GAPS) -> Capture:
    """The synthetic walking capture (SI units, lab frame Z up, X forward)."""
    capture = _build_capture(params or GaitParameters(), tuple(gaps))
    return dataclasses.replace(capture, markers=capture.markers.copy())


@lru_cache(maxsize=2)
def _build_capture(p: GaitParameters, gaps: tuple) -> Capture:
    walk = sample_walk(p)
    times = np.arange(int(round(p.duration_s * p.rate_hz))) / p.rate_hz
    markers = _noisy(marker_positions(walk.model, walk.coordinates(times)), p, 1)
    for name, start, length in gaps:
        markers[start : start + length, MARKERS.index(name), :] = np.nan
    return Capture(source=None, format="c3d", rate_hz=p.rate_hz, marker_labels=MARKERS,
                   markers=markers, first_frame=1, axes=LAB_AXES,
                   force_plates=force_plates(walk, p), events=gait_events(walk, p),
                   subject=_subject(p), original_units="mm")


def standing_pose(model: BodyModel, walk: gait.Walk) -> np.ndarray:
    """The static trial's pose: the walk's mean pelvis tilt and trunk, legs straight with
    the feet flat on the floor, arms hanging, (n,)."""
    q = np.zeros(model.n_coordinates)
    mean = walk.coefficients[:, 0]
    for name in ("pelvis_tilt", "lumbar_extension"):
        q[model.coordinate_index(name)] = mean[model.coordinate_index(name)]
    for side in ("r", "l"):
        q[model.coordinate_index(f"arm_add_{side}")] = np.deg2rad(-gait.ARM_ABDUCTION)
        q[model.coordinate_index(f"elbow_flex_{side}")] = np.deg2rad(5.0)
        calcn = model.body_index(f"calcn_{side}")
        for _ in range(3):  # ankle turned so the foot lies flat despite the pelvis tilt
            x = kin.body_transforms(model, q)[calcn, :3, 0]
            q[model.coordinate_index(f"ankle_angle_{side}")] -= np.arctan2(x[1], x[0])
    pos, _ = contact_point_positions(model, q[None], default_feet(model))
    q[model.coordinate_index("pelvis_ty")] = -pos[0, :, 1].min()
    q[model.coordinate_index("pelvis_tx")] = 0.3
    return q


def build_static(params: GaitParameters | None = None) -> Capture:
    """The synthetic static trial: the walker standing still (lab frame Z up)."""
    p = params or GaitParameters()
    walk = sample_walk(p)
    n = int(round(p.static_duration_s * p.rate_hz))
    q = np.repeat(standing_pose(walk.model, walk)[None], n, axis=0)
    markers = _noisy(marker_positions(walk.model, q), p, 2)
    return Capture(source=None, format="c3d", rate_hz=p.rate_hz, marker_labels=MARKERS,
                   markers=markers, first_frame=1, axes=LAB_AXES, subject=_subject(p),
                   original_units="mm")


def redesign(p: GaitParameters) -> Path:
    """Balance the walk again (:func:`.gait.design_walk`, about 30 s) and rewrite
    ``walk_design.py``."""
    from musclemotion.io.atomic import atomic_open

    walk = gait.design_walk(subject_model(p.height_m, p.mass_kg))
    target = HERE / "walk_design.py"
    with atomic_open(target, "w", encoding="utf-8") as f:
        f.write(gait.design_source(walk, p.height_m, p.mass_kg))
    return target


def main(argv: list[str] | None = None) -> int:
    from musclemotion.io.c3d import write_c3d

    parser = argparse.ArgumentParser(description="Write the synthetic sample capture.")
    parser.add_argument("folder", nargs="?", type=Path, default=HERE,
                        help="where to write the two C3D files (default: beside this script)")
    parser.add_argument("--design", action="store_true",
                        help="balance the walk again and rewrite walk_design.py first")
    args = parser.parse_args(argv)
    p = GaitParameters()
    if args.design:
        print(f"wrote {redesign(p)}")
        import importlib

        from . import walk_design

        importlib.reload(walk_design)
        _build_capture.cache_clear()
    for name, capture in (("sample_walk.c3d", build_capture(p)),
                          ("sample_static.c3d", build_static(p))):
        write_c3d(args.folder / name, capture)
        print(f"wrote {args.folder / name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
