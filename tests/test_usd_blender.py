"""Blender's own USD importer reads the export as a moving skeleton in the right place.

Blender (``bpy`` from PyPI, the optional ``blender`` dependency) runs in a subprocess so
that its bundled USD library never meets usd-core's in one process. The script imports
the file with ``bpy.ops.wm.usd_import`` at its defaults, sets the scene frame rate from
the file's ``framesPerSecond`` (Blender 5.0's importer sets the frame range but leaves
the rate at 24 fps), and prints JSON: the armatures, bones, action keys, bone heads in
Blender's world at sampled frames and the evaluated (armature-deformed) mesh vertices.

Expected values: the closed-form world transforms of the motion (see ``make_world``)
and, where the reference data and the .osim reader are present, OpenSim's gait2392
model driven by OpenSim 4.6's IK result through this project's forward kinematics. Blender
is Z-up: its importer rotates a Y-up stage by +90 degrees about X, so a Y-up point
(x, y, z) lands at (x, -z, y). Tolerance 1 mm (the issue).
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from model_fixtures import LEG_BODIES, LEG_PARENTS, walking_world

from musclemotion.io.usd_export import SkeletonMotion, write_usd
from musclemotion.io.usd_mesh import segments_to_children

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("bpy") is None,
    reason="bpy (Blender as a Python module) is not installed; "
    "install the optional 'blender' dependency to run Blender's USD importer test",
)

TOL = 1e-3  # m, the 1 mm
Y_UP_TO_BLENDER = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
SAMPLED = (0, 17, 45, 89)

BLENDER_SCRIPT = textwrap.dedent("""
    import json, sys
    import bpy

    args = json.loads(sys.argv[1])
    bpy.ops.wm.read_factory_settings(use_empty=True)
    result = bpy.ops.wm.usd_import(filepath=args["path"])
    scene = bpy.context.scene
    fps_on_import = scene.render.fps / scene.render.fps_base
    scene.render.fps = round(args["fps"])
    scene.render.fps_base = round(args["fps"]) / args["fps"]
    out = {"result": sorted(result), "fps_on_import": fps_on_import,
           "fps": scene.render.fps / scene.render.fps_base,
           "frame_range": [scene.frame_start, scene.frame_end]}
    def keys_of(anim):
        keys = {}
        for layer in anim.action.layers:
            for strip in layer.strips:
                for fcurve in strip.channelbag(anim.action_slot).fcurves:
                    keys[f"{fcurve.data_path}[{fcurve.array_index}]"] = sorted(
                        {round(k.co[0]) for k in fcurve.keyframe_points})
        return keys

    armatures = sorted((o for o in bpy.data.objects if o.type == "ARMATURE"),
                       key=lambda o: o.parent.name if o.parent else "")
    meshes = [o for o in bpy.data.objects if o.type == "MESH"]
    out["armatures"] = {}
    for arm in armatures:
        anim = arm.animation_data
        skinned = [o for o in meshes
                   if any(m.type == "ARMATURE" and m.object == arm for m in o.modifiers)]
        out["armatures"][arm.parent.name if arm.parent else arm.name] = entry = {
            "bones": [b.name for b in arm.data.bones],
            "bone_parents": [b.parent.name if b.parent else None for b in arm.data.bones],
            "action_frame_range": list(anim.action.frame_range) if anim and anim.action
            else None,
            "keys": keys_of(anim) if anim and anim.action else {},
            "meshes": [{"vertex_groups": [g.name for g in o.vertex_groups]}
                       for o in skinned],
            "heads": {}, "vertices": {},
        }
        for frame in args["frames"]:
            scene.frame_set(frame)
            entry["heads"][frame] = {pb.name: list(arm.matrix_world @ pb.head)
                                     for pb in arm.pose.bones}
            if skinned:
                depsgraph = bpy.context.evaluated_depsgraph_get()
                evaluated = skinned[0].evaluated_get(depsgraph)
                mesh = evaluated.to_mesh()
                entry["vertices"][frame] = [list(evaluated.matrix_world @ v.co)
                                            for v in mesh.vertices]
                evaluated.to_mesh_clear()
    print("BLENDER-JSON " + json.dumps(out))
""")


def run_blender(path, fps: float, frames) -> tuple[dict, float]:
    """Import ``path`` in Blender; the script's JSON and the wall time, s."""
    start = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-c", BLENDER_SCRIPT,
         json.dumps({"path": str(path), "fps": fps, "frames": list(frames)})],
        capture_output=True, text=True, timeout=120,
    )
    elapsed = time.perf_counter() - start
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("BLENDER-JSON ")]
    assert proc.returncode == 0 and lines, proc.stderr[-3000:]
    return json.loads(lines[-1][len("BLENDER-JSON "):]), elapsed


# The two-legged tree of closed-form transforms that test_usd_export.py also uses.
BODIES, PARENTS = LEG_BODIES, LEG_PARENTS
RATE = 60.0


def make_world(n_frames: int = 90, phase: float = 0.0) -> np.ndarray:
    return walking_world(n_frames, RATE, phase)


def chain_motion(name: str = "real", phase: float = 0.0) -> SkeletonMotion:
    world = make_world(phase=phase)
    segments = segments_to_children(world[0], PARENTS, range(1, len(BODIES)),
                                    leaf_ends={3: np.array([0.0, -0.42, 0.0]),
                                               5: np.array([0.0, -0.42, 0.0])})
    return SkeletonMotion(name, BODIES, PARENTS, world, RATE, segments=segments)


def skinned_vertices(motion: SkeletonMotion, frame: int) -> np.ndarray:
    """The proxy mesh's vertices at ``frame`` by rigid skinning, Y-up, m."""
    from musclemotion.io.usd_mesh import proxy_mesh

    mesh = proxy_mesh(motion.segments, motion.bind)
    joint = mesh.joint_indices
    moved = motion.world[frame, joint] @ np.linalg.inv(motion.bind[joint])
    return np.einsum("pab,pb->pa", moved[:, :3, :3], mesh.points) + moved[:, :3, 3]


def check_armature(entry: dict, motion: SkeletonMotion, frames, offset=(0.0, 0.0, 0.0)):
    """One imported armature against ``motion`` (Y-up, shifted by ``offset``)."""
    # one bone per joint, names kept (Blender lists them depth first), same tree
    assert sorted(entry["bones"]) == sorted(motion.body_names)
    assert len(entry["bones"]) == len(motion.body_names)
    expected_parents = {n: motion.body_names[p] if p >= 0 else None
                        for n, p in zip(motion.body_names, motion.parents, strict=True)}
    assert dict(zip(entry["bones"], entry["bone_parents"], strict=True)) == expected_parents
    first, last = motion.first_frame, motion.first_frame + motion.n_frames - 1
    assert entry["action_frame_range"] == [first, last]
    bone = motion.body_names[-1]
    for channel in ("location", "rotation_quaternion", "scale"):
        keyed = entry["keys"][f'pose.bones["{bone}"].{channel}[0]']
        assert keyed == list(range(first, last + 1)), channel  # a key at every frame
    for frame in frames:
        heads = np.array([entry["heads"][str(frame)][name] for name in motion.body_names])
        expected = (motion.world[frame - first, :, :3, 3] + offset) @ Y_UP_TO_BLENDER.T
        err = np.abs(heads - expected).max()
        assert err < TOL, (frame, err)
    if motion.segments:
        (mesh,) = entry["meshes"]
        assert set(mesh["vertex_groups"]) == {motion.body_names[s.body] for s in motion.segments}
        for frame in frames:
            vertices = np.array(entry["vertices"][str(frame)])
            expected = (skinned_vertices(motion, frame - first) + offset) @ Y_UP_TO_BLENDER.T
            assert vertices.shape == expected.shape
            assert np.abs(vertices - expected).max() < TOL, frame


def check_scene(out: dict, motions, n_armatures: int) -> None:
    assert out["result"] == ["FINISHED"]
    assert len(out["armatures"]) == n_armatures
    first = min(m.first_frame for m in motions)
    last = max(m.first_frame + m.n_frames - 1 for m in motions)
    assert out["frame_range"] == [first, last]
    assert out["fps_on_import"] == 24.0  # Blender ignores the file's rate; the script sets it
    assert out["fps"] == pytest.approx(motions[0].rate_hz)


def test_blender_imports_a_moving_skeleton(tmp_path):
    motion = chain_motion()
    path = tmp_path / "chain.usdc"
    write_usd(path, [motion])
    out, elapsed = run_blender(path, motion.rate_hz, SAMPLED)
    print(f"Blender import and checks: {elapsed:.1f} s")
    check_scene(out, [motion], 1)
    check_armature(out["armatures"]["real"], motion, SAMPLED)
    assert elapsed < 60


def test_blender_imports_two_motions_side_by_side(tmp_path):
    real = chain_motion()
    synth = chain_motion(name="synthesized", phase=0.4)
    path = tmp_path / "both.usda"
    write_usd(path, [real, synth], spacing=1.0)
    out, _ = run_blender(path, real.rate_hz, SAMPLED)
    check_scene(out, [real, synth], 2)
    check_armature(out["armatures"]["real"], real, SAMPLED)
    check_armature(out["armatures"]["synthesized"], synth, SAMPLED, offset=(0.0, 0.0, 1.0))


def test_blender_imports_the_selected_variant(tmp_path):
    real = chain_motion()
    synth = chain_motion(name="synthesized", phase=0.4)
    path = tmp_path / "variants.usdc"
    write_usd(path, [real, synth], layout="variants")
    out, _ = run_blender(path, real.rate_hz, SAMPLED)
    check_scene(out, [real, synth], 1)
    check_armature(out["armatures"]["Body"], real, SAMPLED)


def test_blender_imports_gait2392_walking(reference, tmp_path):
    """gait2392 subject01 driven by OpenSim 4.6's IK (151 frames, 60 Hz), with markers:
    bone heads and skinned mesh against this project's forward kinematics."""
    from musclemotion.core.kinematics import marker_positions
    from musclemotion.io.osim_model import read_osim
    from musclemotion.io.storage import read_storage
    from musclemotion.io.usd_export import skeleton_motion_from_model

    folder = reference / "gait2392_walk"
    model = read_osim(folder / "subject01_simbody.osim")
    rotational = [c.name for c in model.coordinates if c.kind == "rotational"]
    table = read_storage(folder / "opensim_4.6" / "ik.mot", angular=rotational)
    q = np.stack([table.column(c.name) for c in model.coordinates], 1)
    motion = skeleton_motion_from_model(model, q, 60.0, name="walk",
                                        markers=marker_positions(model, q),
                                        marker_names=model.marker_names)
    path = tmp_path / "walk.usdc"
    write_usd(path, [motion])
    frames = (0, 50, 100, 150)
    out, elapsed = run_blender(path, 60.0, frames)
    print(f"Blender import of gait2392 and checks: {elapsed:.1f} s")
    check_scene(out, [motion], 1)
    check_armature(out["armatures"]["walk"], motion, frames)
