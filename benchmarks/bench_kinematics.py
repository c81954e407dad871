"""Forward kinematics speed: musclemotion against OpenSim 4.6 on the same 151 frames.

    .venv/bin/python benchmarks/bench_kinematics.py [--repeat 5] [--model gait2392]

The motion is OpenSim 4.6's IK result of the reference walking trial (151 frames,
``opensim_4.6/ik.mot``) on the scaled subject01 model. Both sides compute, for every
frame, every body's pose in ground, every model marker's position and the whole-body
centre of mass. musclemotion does all frames in one vectorised call; OpenSim (the
``opensim`` package, Python bindings) sets the coordinates of each frame, realises
positions and queries the bodies and markers, which is how a Python user drives it.
Prints the best-of-N wall times and their ratio, and for information the time of our
analytic Jacobians of all bodies and markers (which OpenSim has no bulk call for) and of
every body's pose and Jacobian from one pass (``body_transforms_and_jacobians``, what
inverse kinematics calls at each iteration).
Needs ../shared/reference; the OpenSim column is skipped without the ``opensim`` package.
"""

from __future__ import annotations

import argparse

from bench_common import REFERENCE, best_of, opensim_poses

from musclemotion.core import kinematics as K
from musclemotion.io.coordinates import read_coordinates
from musclemotion.io.osim_model import read_osim

MODELS = {"gait2392": "gait2392_walk", "gait2354": "gait2354_walk"}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--model", choices=sorted(MODELS), default="gait2392")
    args = parser.parse_args()
    folder = REFERENCE / MODELS[args.model]
    if not folder.is_dir():
        print(f"reference data not found at {folder}")
        return 1
    model_path = folder / "subject01_simbody.osim"
    model = read_osim(model_path)
    q = K.full_coordinates(model, read_coordinates(model, folder / "opensim_4.6" / "ik.mot").q)
    n_frames = q.shape[0]

    def ours():
        K.body_transforms(model, q)
        K.marker_positions(model, q)
        K.center_of_mass(model, q)

    def ours_jacobians():
        K.body_jacobians(model, q)
        K.marker_jacobians(model, q)

    def ours_one_pass():
        K.body_transforms_and_jacobians(model, q)

    t_ours = best_of(ours, args.repeat)[0]
    t_jac = best_of(ours_jacobians, args.repeat)[0]
    t_both = best_of(ours_one_pass, args.repeat)[0]
    print(f"{args.model} subject01, {n_frames} frames, {len(model.bodies) - 1} bodies, "
          f"{len(model.markers)} markers, {model.n_coordinates} coordinates")
    print(f"musclemotion FK (poses, markers, COM):      {t_ours * 1e3:8.2f} ms")
    print(f"musclemotion Jacobians (bodies, markers):   {t_jac * 1e3:8.2f} ms")
    print(f"musclemotion body poses + Jacobians, 1 pass:{t_both * 1e3:8.2f} ms")
    try:
        import opensim as osim
    except ImportError:
        print("opensim package not installed: no OpenSim column")
        return 0
    osim.Logger.setLevelString("error")
    om = osim.Model(str(model_path))
    state = om.initSystem()
    coordinates = [om.getCoordinateSet().get(i) for i in range(model.n_coordinates)]
    bodies = [om.getBodySet().get(i) for i in range(om.getBodySet().getSize())]
    markers = [om.getMarkerSet().get(i) for i in range(om.getMarkerSet().getSize())]

    def theirs():
        for _ in opensim_poses(om, state, coordinates, q):
            for body in bodies:
                body.getTransformInGround(state)
            for marker in markers:
                marker.getLocationInGround(state)
            om.calcMassCenterPosition(state)

    t_theirs = best_of(theirs, args.repeat)[0]
    print(f"OpenSim 4.6 (Python bindings), frame loop:  {t_theirs * 1e3:8.2f} ms")
    print(f"ratio OpenSim / musclemotion:               {t_theirs / t_ours:8.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
