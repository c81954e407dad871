"""Speed of USD export: a 60 s capture at 120 Hz (7200 frames) must export in under 2 s.

    .venv/bin/python benchmarks/bench_usd_export.py [--frames 7200] [--rate 120]

With the reference data and the .osim/.mot readers present, the motion is OpenSim's
gait2392 subject01 model driven by OpenSim 4.6's IK result (2.5 s of walking, resampled
to the rate and repeated to fill the duration), with its 39 model markers and two
ground reaction lines; otherwise a synthetic 23-body tree of the same size. Prints the
time of forward kinematics (model -> arrays), of the write alone and of both, per format,
and of the whole ``export-usd`` command on a 60 s .mot (in-process, after imports).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_common import REFERENCE

from musclemotion.io.usd_export import GroundReaction, SkeletonMotion, write_usd
from musclemotion.io.usd_mesh import segments_to_children

MODEL = REFERENCE / "gait2392_walk" / "subject01_simbody.osim"
IK = REFERENCE / "gait2392_walk" / "opensim_4.6" / "ik.mot"


def gait2392_motion(n_frames: int, rate: float):
    """(build, description): ``build()`` runs FK and returns the SkeletonMotion."""
    from musclemotion.core.kinematics import marker_positions
    from musclemotion.io.osim_model import read_osim
    from musclemotion.io.storage import read_storage
    from musclemotion.io.usd_export import skeleton_motion_from_model

    model = read_osim(MODEL)
    table = read_storage(IK)
    times = np.asarray(table.time, dtype=float)
    labels = list(table.labels)
    q_file = np.asarray(table.data, dtype=float)
    q = np.array([[c.default for c in model.coordinates]] * n_frames)
    t = times[0] + np.mod(np.arange(n_frames) / rate, times[-1] - times[0])
    for i, coord in enumerate(model.coordinates):
        if coord.name in labels:
            q[:, i] = np.interp(t, times, q_file[:, labels.index(coord.name)])

    def write_mot(path: Path) -> None:
        from musclemotion.io.storage import Table, write_storage

        angular = tuple(c.kind == "rotational" for c in model.coordinates)
        write_storage(path, Table(time=np.arange(n_frames) / rate, labels=model.coordinate_names,
                                  data=q, angular=angular), in_degrees=True)

    def build() -> SkeletonMotion:
        markers = marker_positions(model, q)
        probe = skeleton_motion_from_model(model, q[:1], rate)
        feet = [probe.body_names.index(n) for n in ("calcn_r", "calcn_l")]
        draft = skeleton_motion_from_model(model, q, rate, name="real", markers=markers,
                                           marker_names=model.marker_names)
        grf = tuple(GroundReaction(side, draft.world[:, b, :3, 3] * [1.0, 0.0, 1.0],
                                   np.tile([20.0, 700.0, 10.0], (n_frames, 1)))
                    for side, b in zip(("right", "left"), feet, strict=True))
        return SkeletonMotion(**{**draft.__dict__, "ground_reactions": grf})

    build.write_mot = write_mot  # type: ignore[attr-defined]
    return build, f"gait2392 ({len(model.bodies)} bodies, {len(model.markers)} markers)"


def synthetic_motion(n_frames: int, rate: float):
    from scipy.spatial.transform import Rotation

    n_bodies = 23
    parents = (-1, 0) + tuple(max(1, i - 3) for i in range(2, n_bodies))  # 3 chains
    rng = np.random.default_rng(0)
    offsets = rng.normal(0.0, 0.15, (n_bodies, 3))
    t = np.arange(n_frames) / rate

    def build() -> SkeletonMotion:
        world = np.zeros((n_frames, n_bodies, 4, 4))
        world[:, 0] = np.eye(4)
        for b in range(1, n_bodies):
            local = np.zeros((n_frames, 4, 4))
            rv = 0.6 * np.stack([np.sin(t * (0.5 + b / 7)), np.cos(t + b), np.sin(2 * t)], 1)
            local[:, :3, :3] = Rotation.from_rotvec(rv).as_matrix()
            local[:, :3, 3] = offsets[b] + (b == 1) * np.stack([1.2 * t, 0.9 + 0 * t,
                                                                  0 * t], 1)
            local[:, 3, 3] = 1.0
            world[:, b] = world[:, parents[b]] @ local
        segments = segments_to_children(world[0], parents, range(1, n_bodies))
        markers = world[:, 1:, :3, 3] + 0.03
        return SkeletonMotion("real", tuple(f"body{i}" for i in range(n_bodies)), parents,
                              world, rate, segments=segments, markers=markers,
                              marker_names=tuple(f"m{i}" for i in range(n_bodies - 1)))

    return build, f"synthetic tree ({n_bodies} bodies)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=7200)
    parser.add_argument("--rate", type=float, default=120.0)
    args = parser.parse_args()
    try:
        build, what = gait2392_motion(args.frames, args.rate)
    except (ImportError, FileNotFoundError, OSError) as why:
        print(f"(gait2392 not available: {why}; using a synthetic model)")
        build, what = synthetic_motion(args.frames, args.rate)
    start = time.perf_counter()
    motion = build()
    t_fk = time.perf_counter() - start
    print(f"{what}, {args.frames} frames at {args.rate:g} Hz "
          f"({args.frames / args.rate:g} s)")
    print(f"  forward kinematics and markers: {t_fk:.2f} s")
    with tempfile.TemporaryDirectory() as work:
        for suffix in (".usdc", ".usda", ".usdz"):
            path = Path(work) / f"motion{suffix}"
            start = time.perf_counter()
            write_usd(path, [motion])
            t_write = time.perf_counter() - start
            size = path.stat().st_size / 1e6
            print(f"  {suffix}: write {t_write:.2f} s, with FK {t_fk + t_write:.2f} s "
                  f"(target < 2 s), {size:.1f} MB")
        if hasattr(build, "write_mot"):
            from musclemotion.cli.main import main as cli

            mot = Path(work) / "motion.mot"
            build.write_mot(mot)
            start = time.perf_counter()
            cli(["export-usd", str(mot), "--model", str(MODEL), "--out",
                 str(Path(work) / "cli.usdc")])
            print(f"  musclemotion export-usd (read .osim and .mot, FK, write .usdc): "
                  f"{time.perf_counter() - start:.2f} s")


if __name__ == "__main__":
    main()
