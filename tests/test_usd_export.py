"""USD export read back with usd-core: every point of issue 6 on motions built here.

The motions are trees of rigid bodies whose world transforms are composed in closed form
(scipy rotations of known rotation vectors, fixed offsets), so the expected value of every
joint at every frame is known exactly. Tolerances: joint world positions 0.1 mm (the
issue); rotations 1e-5 (float32 quaternions, about 1e-7 per joint, times the chain depth);
transforms written in double precision (bind, rest) 1e-9.
"""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
from model_fixtures import LEG_BODIES, LEG_OFFSETS, LEG_PARENTS, walking_world
from pxr import Sdf, Usd, UsdGeom, UsdSkel, UsdUtils, UsdValidation
from scipy.spatial.transform import Rotation

from musclemotion.core.errors import (
    DataMismatchError,
    InputFileError,
    ModelError,
    MuscleMotionError,
)
from musclemotion.io.usd_export import (
    GroundReaction,
    SkeletonMotion,
    continuous_quaternions,
    local_transforms,
    quaternions_xyzw,
    write_usd,
)
from musclemotion.io.usd_mesh import capsule, proxy_mesh, segments_to_children

RATE = 60.0
N_FRAMES = 90
POS_TOL = 1e-4  # m, the 0.1 mm
ROT_TOL = 1e-5
BODIES, PARENTS, OFFSETS = LEG_BODIES, LEG_PARENTS, LEG_OFFSETS


def make_world(n_frames: int = N_FRAMES, phase: float = 0.0, rate: float = RATE) -> np.ndarray:
    """The two-legged tree's world transforms (F, 6, 4, 4), see
    :func:`model_fixtures.walking_world`."""
    return walking_world(n_frames, rate, phase)


def make_motion(name: str = "real", world: np.ndarray | None = None, **kwargs) -> SkeletonMotion:
    world = make_world() if world is None else world
    bind = kwargs.pop("bind_world", world[0])
    segments = segments_to_children(bind, PARENTS, range(1, len(BODIES)),
                                    leaf_ends={3: np.array([0.0, -0.42, 0.0]),
                                               5: np.array([0.0, -0.42, 0.0])})
    return SkeletonMotion(name=name, body_names=BODIES, parents=PARENTS, world=world,
                          rate_hz=kwargs.pop("rate_hz", RATE), segments=segments,
                          bind_world=bind, **kwargs)


def _from_usd(matrices) -> np.ndarray:
    """GfMatrix4d array (row vectors) -> numpy column-vector transforms."""
    return np.swapaxes(np.array(matrices), -1, -2)


def _skeleton_query(stage: Usd.Stage, root_path: str):
    root = UsdSkel.Root(stage.GetPrimAtPath(root_path))
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.TraverseInstanceProxies())
    bindings = cache.ComputeSkelBindings(root, Usd.TraverseInstanceProxies())
    skeleton = UsdSkel.Skeleton(stage.GetPrimAtPath(f"{root_path}/Skeleton"))
    return cache.GetSkelQuery(skeleton), bindings


def _world_at_every_frame(stage: Usd.Stage, root_path: str, codes) -> np.ndarray:
    query, _ = _skeleton_query(stage, root_path)
    xf_cache = UsdGeom.XformCache()
    out = []
    for code in codes:
        xf_cache.SetTime(code)
        out.append(_from_usd(query.ComputeJointWorldTransforms(xf_cache)))
    return np.array(out)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """One motion with markers (some unseen) and two ground reactions, as .usda."""
    world = make_world()
    markers = world[:, 1:, :3, 3] + np.array([0.0, 0.0, 0.05])
    markers[10:20, 2] = np.nan
    names = tuple(f"M{i}" for i in range(markers.shape[1]))
    point = world[:, 3, :3, 3] * [1.0, 0.0, 1.0]
    force = np.tile([10.0, 700.0, 5.0], (N_FRAMES, 1))
    point_l = point.copy()
    point_l[40:60] = np.nan
    grf = (GroundReaction("right", point, force), GroundReaction("left", point_l, force))
    motion = make_motion(markers=markers, marker_names=names, ground_reactions=grf)
    path = tmp_path_factory.mktemp("usd") / "motion.usda"
    write_usd(path, [motion])
    return path, motion


def test_stage_metadata(written):
    path, motion = written
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageUpAxis(stage) == "Y"
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == RATE
    assert stage.GetFramesPerSecond() == RATE
    layer = stage.GetRootLayer()
    for key in ("upAxis", "metersPerUnit", "timeCodesPerSecond", "framesPerSecond",
                "startTimeCode", "endTimeCode", "defaultPrim"):
        assert layer.pseudoRoot.HasInfo(key), key
    assert layer.HasTimeCodesPerSecond() and layer.HasFramesPerSecond()
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0.0, N_FRAMES - 1.0)
    assert stage.GetDefaultPrim().GetPath() == Sdf.Path("/MuscleMotion")


def test_usd_validators_report_no_error(written, tmp_path):
    """usd-core's own validators (SkelBindingAPI, stage metadata, usdz packaging...)."""
    path, motion = written
    usdz = tmp_path / "motion.usdz"
    write_usd(usdz, [motion])
    registry = UsdValidation.ValidationRegistry()
    validators = [registry.GetOrLoadValidatorByName(m.name)
                  for m in registry.GetAllValidatorMetadata()]
    context = UsdValidation.ValidationContext([v for v in validators if v])
    for target in (path, usdz):
        errors = context.Validate(Usd.Stage.Open(str(target)))
        assert [e.GetMessage() for e in errors] == []


def test_skel_root_and_skeleton(written):
    path, motion = written
    stage = Usd.Stage.Open(str(path))
    root = stage.GetPrimAtPath("/MuscleMotion/real")
    assert root.IsA(UsdSkel.Root) and root.HasAPI(UsdSkel.BindingAPI)
    skel_prims = [p for p in Usd.PrimRange(root) if p.IsA(UsdSkel.Skeleton)]
    assert len(skel_prims) == 1
    skeleton = UsdSkel.Skeleton(skel_prims[0])
    assert skeleton.GetPrim().HasAPI(UsdSkel.BindingAPI)
    joints = list(skeleton.GetJointsAttr().Get())
    assert joints == ["ground", "ground/pelvis", "ground/pelvis/femur_r",
                      "ground/pelvis/femur_r/tibia_r", "ground/pelvis/femur_l",
                      "ground/pelvis/femur_l/tibia_l"]
    leaves = [j.rsplit("/", 1)[-1] for j in joints]
    assert leaves == list(BODIES) and len(set(leaves)) == len(leaves)
    assert list(skeleton.GetJointNamesAttr().Get()) == leaves
    topology = UsdSkel.Topology(joints)
    assert topology.Validate()[0]
    parents = list(topology.GetParentIndices())
    assert parents == list(PARENTS) and all(p < i for i, p in enumerate(parents))
    source = UsdSkel.BindingAPI(skeleton.GetPrim()).GetAnimationSourceRel().GetTargets()
    assert source == [Sdf.Path("/MuscleMotion/real/Animation")]
    assert stage.GetPrimAtPath(source[0]).IsA(UsdSkel.Animation)


def test_bind_and_rest_transforms(written):
    path, motion = written
    stage = Usd.Stage.Open(str(path))
    skeleton = UsdSkel.Skeleton(stage.GetPrimAtPath("/MuscleMotion/real/Skeleton"))
    bind = _from_usd(skeleton.GetBindTransformsAttr().Get())
    rest = _from_usd(skeleton.GetRestTransformsAttr().Get())
    assert bind.shape == rest.shape == (len(BODIES), 4, 4)
    for xf in (bind, rest):
        rot = xf[:, :3, :3]
        np.testing.assert_allclose(np.swapaxes(rot, 1, 2) @ rot, np.tile(np.eye(3), (6, 1, 1)),
                                   atol=1e-9)
        assert (np.linalg.det(rot) > 0).all()
    composed = rest.copy()
    for i, p in enumerate(PARENTS):
        if p >= 0:
            composed[i] = composed[p] @ rest[i]
    np.testing.assert_allclose(composed, bind, atol=1e-9)
    np.testing.assert_allclose(bind, motion.bind, atol=1e-9)


def test_animation_samples_every_frame(written):
    path, motion = written
    stage = Usd.Stage.Open(str(path))
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/MuscleMotion/real/Animation"))
    assert list(anim.GetJointsAttr().Get())[-1] == "ground/pelvis/femur_l/tibia_l"
    frames = list(range(N_FRAMES))
    for attr in (anim.GetTranslationsAttr(), anim.GetRotationsAttr(), anim.GetScalesAttr()):
        assert attr.HasAuthoredValue()
        assert attr.GetTimeSamples() == frames
        assert all(len(attr.Get(f)) == len(BODIES) for f in (0, 45, 89))
    quats = np.array([[[q.GetReal(), *q.GetImaginary()] for q in anim.GetRotationsAttr().Get(f)]
                      for f in frames])
    np.testing.assert_allclose(np.linalg.norm(quats, axis=-1), 1.0, atol=1e-6)
    # consecutive samples on the same hemisphere: interpolation takes the short way
    assert (np.sum(quats[1:] * quats[:-1], axis=-1) > 0).all()
    np.testing.assert_array_equal(np.array(anim.GetScalesAttr().Get(30)), 1.0)


def test_joint_world_transforms_match_input_at_every_frame(written):
    """ComputeJointWorldTransforms vs the closed-form world transforms, 0.1 mm."""
    path, motion = written
    stage = Usd.Stage.Open(str(path))
    usd_world = _world_at_every_frame(stage, "/MuscleMotion/real", range(N_FRAMES))
    pos_err = np.abs(usd_world[..., :3, 3] - motion.world[..., :3, 3]).max()
    rot_err = np.abs(usd_world[..., :3, :3] - motion.world[..., :3, :3]).max()
    assert pos_err < POS_TOL, pos_err
    assert rot_err < ROT_TOL, rot_err


def test_extent_per_frame_bounds_skinned_mesh_and_joints(written):
    path, motion = written
    stage = Usd.Stage.Open(str(path))
    root = UsdSkel.Root(stage.GetPrimAtPath("/MuscleMotion/real"))
    extent_attr = root.GetExtentAttr()
    assert extent_attr.GetTimeSamples() == list(range(N_FRAMES))
    query, bindings = _skeleton_query(stage, "/MuscleMotion/real")
    (binding,) = bindings
    (skinning,) = binding.GetSkinningTargets()
    mesh = UsdGeom.Mesh(skinning.GetPrim())
    rest_points = np.array(mesh.GetPointsAttr().Get())
    for frame in (0, 33, 89):
        lo, hi = np.array(extent_attr.Get(frame))
        points = mesh.GetPointsAttr().Get()
        assert skinning.ComputeSkinnedPoints(query.ComputeSkinningTransforms(frame), points,
                                             frame)
        posed = np.array(points)
        joints = motion.world[frame, :, :3, 3]
        for p in (posed, joints):
            assert (p >= lo - 1e-5).all() and (p <= hi + 1e-5).all()
        if frame:
            assert np.abs(posed - rest_points).max() > 0.1  # the mesh moves


def test_proxy_mesh_is_rigidly_skinned_to_its_body(written):
    path, motion = written
    stage = Usd.Stage.Open(str(path))
    query, (binding,) = _skeleton_query(stage, "/MuscleMotion/real")
    (skinning,) = binding.GetSkinningTargets()
    prim = skinning.GetPrim()
    assert prim.HasAPI(UsdSkel.BindingAPI)
    api = UsdSkel.BindingAPI(prim)
    assert api.GetSkeletonRel().GetTargets() == [Sdf.Path("/MuscleMotion/real/Skeleton")]
    assert UsdGeom.Mesh(prim).GetSubdivisionSchemeAttr().Get() == UsdGeom.Tokens.none
    indices = api.GetJointIndicesPrimvar()
    weights = api.GetJointWeightsPrimvar()
    assert indices.GetInterpolation() == UsdGeom.Tokens.vertex
    assert indices.GetElementSize() == weights.GetElementSize() == 1
    np.testing.assert_array_equal(np.array(weights.Get()), 1.0)
    joint_of = np.array(indices.Get())
    assert set(joint_of) == set(range(1, len(BODIES)))  # every body but ground
    rest = np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get(), dtype=float)
    frame = 57
    points = UsdGeom.Mesh(prim).GetPointsAttr().Get()
    skinning.ComputeSkinnedPoints(query.ComputeSkinningTransforms(frame), points, frame)
    # rigid: each vertex keeps its place in its body's frame (float32 points, 10 um)
    inv_bind = np.linalg.inv(motion.bind[joint_of])
    local = np.einsum("pab,pb->pa", inv_bind[:, :3, :3], rest) + inv_bind[:, :3, 3]
    xf = motion.world[frame, joint_of]
    expected = np.einsum("pab,pb->pa", xf[:, :3, :3], local) + xf[:, :3, 3]
    np.testing.assert_allclose(np.array(points), expected, atol=1e-5)


def test_markers_are_animated_points(written):
    path, motion = written
    stage = Usd.Stage.Open(str(path))
    points = UsdGeom.Points(stage.GetPrimAtPath("/MuscleMotion/real/Markers"))
    names = list(points.GetPrim().GetAttribute("musclemotion:markerNames").Get())
    assert names == list(motion.marker_names)
    assert points.GetPointsAttr().GetTimeSamples() == list(range(N_FRAMES))
    for frame in (0, 15, 89):
        ids = np.array(points.GetIdsAttr().Get(frame))
        seen = np.flatnonzero(np.isfinite(motion.markers[frame]).all(-1))
        np.testing.assert_array_equal(ids, seen)
        np.testing.assert_allclose(np.array(points.GetPointsAttr().Get(frame)),
                                   motion.markers[frame, seen], atol=1e-5)
    assert 2 not in np.array(points.GetIdsAttr().Get(15))  # unseen in frames 10-19


def test_ground_reactions_are_animated_lines(written):
    path, motion = written
    stage = Usd.Stage.Open(str(path))
    for grf in motion.ground_reactions:
        curve = UsdGeom.BasisCurves(stage.GetPrimAtPath(
            f"/MuscleMotion/real/GroundReactions/{grf.name}"))
        assert curve.GetTypeAttr().Get() == UsdGeom.Tokens.linear
        assert list(curve.GetCurveVertexCountsAttr().Get()) == [2]
        scale = curve.GetPrim().GetAttribute("musclemotion:forceScale").Get()
        visibility = curve.GetVisibilityAttr()
        for frame in (5, 50):
            start, end = np.array(curve.GetPointsAttr().Get(frame))
            contact = np.isfinite(grf.point[frame]).all()
            assert (visibility.Get(frame) != UsdGeom.Tokens.invisible) == contact
            if contact:
                np.testing.assert_allclose(start, grf.point[frame], atol=1e-5)
                np.testing.assert_allclose((end - start) / scale, grf.force[frame], atol=1e-2)


def _assert_world(stage, root_path, motion, offset=(0.0, 0.0, 0.0)):
    codes = range(motion.first_frame, motion.first_frame + motion.n_frames)
    usd_world = _world_at_every_frame(stage, root_path, codes)
    expected = motion.world.copy()
    expected[..., :3, 3] += offset
    assert np.abs(usd_world[..., :3, 3] - expected[..., :3, 3]).max() < POS_TOL
    assert np.abs(usd_world[..., :3, :3] - expected[..., :3, :3]).max() < ROT_TOL


def test_two_motions_side_by_side(tmp_path):
    real = make_motion("real")
    synth = make_motion("synthesized", world=make_world(60, phase=0.3), first_frame=10,
                        bind_world=real.bind)
    path = tmp_path / "both.usdc"
    write_usd(path, [real, synth], spacing=1.5)
    stage = Usd.Stage.Open(str(path))
    roots = [p for p in stage.Traverse() if p.IsA(UsdSkel.Root)]
    assert [p.GetName() for p in roots] == ["real", "synthesized"]
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0.0, N_FRAMES - 1.0)
    _assert_world(stage, "/MuscleMotion/real", real)
    _assert_world(stage, "/MuscleMotion/synthesized", synth, offset=np.array([0.0, 0.0, 1.5]))


def test_two_motions_as_variants(tmp_path):
    real = make_motion("real")
    synth = make_motion("synthesized", world=make_world(phase=0.7), bind_world=real.bind)
    path = tmp_path / "both.usda"
    write_usd(path, [real, synth], layout="variants")
    stage = Usd.Stage.Open(str(path))
    roots = [p for p in stage.Traverse() if p.IsA(UsdSkel.Root)]
    assert len(roots) == 1
    vset = roots[0].GetVariantSets().GetVariantSet("motion")
    assert vset.GetVariantNames() == ["real", "synthesized"]
    assert vset.GetVariantSelection() == "real"
    skeleton = UsdSkel.BindingAPI(stage.GetPrimAtPath("/MuscleMotion/Body/Skeleton"))
    for motion in (real, synth):
        vset.SetVariantSelection(motion.name)
        target = skeleton.GetAnimationSourceRel().GetTargets()
        assert target == [Sdf.Path(f"/MuscleMotion/Body/Animation_{motion.name}")]
        _assert_world(stage, "/MuscleMotion/Body", motion)


@pytest.mark.parametrize("suffix", [".usda", ".usdc", ".usd", ".usdz"])
def test_every_format_reads_back(tmp_path, suffix):
    motion = make_motion(world=make_world(20))
    path = tmp_path / f"m{suffix}"
    write_usd(path, [motion])
    stage = Usd.Stage.Open(str(path))
    _assert_world(stage, "/MuscleMotion/real", motion)
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]  # no temporaries left
    if suffix == ".usdz":
        with zipfile.ZipFile(path) as archive:
            assert archive.namelist() == ["m.usdc"]
    elif suffix in (".usdc", ".usd"):
        assert path.read_bytes()[:8] == b"PXR-USDC"
    else:
        assert path.read_text()[:9] == "#usda 1.0"


@pytest.mark.parametrize("suffix", [".usda", ".usdc", ".usdz"])
def test_written_file_is_readable_by_others(tmp_path, suffix):
    path = tmp_path / f"m{suffix}"
    write_usd(path, [make_motion(world=make_world(5))])
    assert path.stat().st_mode & 0o044 == 0o044


def test_failed_write_keeps_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "m.usdz"
    path.write_bytes(b"old")
    monkeypatch.setattr(UsdUtils, "CreateNewUsdzPackage", lambda *args: False)
    with pytest.raises(MuscleMotionError, match="could not write"):
        write_usd(path, [make_motion(world=make_world(5))])
    assert path.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["m.usdz"]


def test_unwritable_folder_is_a_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(MuscleMotionError, match="cannot write") as info:
        write_usd(blocker / "m.usda", [make_motion(world=make_world(5))])
    assert info.value.path == str(blocker / "m.usda") and info.value.hint


def test_z_up_output_rotates_the_ground_frame(tmp_path):
    motion = make_motion(world=make_world(20))
    path = tmp_path / "z.usda"
    write_usd(path, [motion], up_axis="Z")
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageUpAxis(stage) == "Z"
    usd_world = _world_at_every_frame(stage, "/MuscleMotion/real", range(20))
    # Y-up (x, y, z) is Z-up (x, -z, y): the pelvis height moves from Y to Z
    pelvis = motion.world[:, 1, :3, 3]
    expected = np.stack([pelvis[:, 0], -pelvis[:, 2], pelvis[:, 1]], 1)
    assert np.abs(usd_world[:, 1, :3, 3] - expected).max() < POS_TOL


def test_duplicate_and_invalid_leaf_names_are_made_unique(tmp_path):
    names = ("ground", "pelvis", "leg", "foot", "leg", "foot.l")
    world = make_world(5)
    motion = SkeletonMotion("m", names, PARENTS, world, RATE)
    path = tmp_path / "n.usda"
    write_usd(path, [motion])
    stage = Usd.Stage.Open(str(path))
    skeleton = UsdSkel.Skeleton(stage.GetPrimAtPath("/MuscleMotion/m/Skeleton"))
    leaves = [j.rsplit("/", 1)[-1] for j in skeleton.GetJointsAttr().Get()]
    assert leaves == ["ground", "pelvis", "leg", "foot", "leg_2", "foot_l"]
    assert list(skeleton.GetPrim().GetAttribute("musclemotion:bodyNames").Get()) == list(names)


def test_bad_input_raises_clear_errors(tmp_path):
    world = make_world(5)
    with pytest.raises(InputFileError, match="unknown USD extension"):
        write_usd(tmp_path / "m.fbx", [make_motion(world=world)])
    with pytest.raises(ModelError, match="parents must come before"):
        SkeletonMotion("m", BODIES, (-1, 0, 3, 2, 1, 4), world, RATE)
    bad = world.copy()
    bad[2, 3, :3, :3] *= 1.01
    with pytest.raises(DataMismatchError, match="not a rotation") as info:
        SkeletonMotion("m", BODIES, PARENTS, bad, RATE)
    assert info.value.item == "tibia_r"
    bad = world.copy()
    bad[1, 2, 0, 3] = np.nan
    with pytest.raises(DataMismatchError, match="not finite"):
        SkeletonMotion("m", BODIES, PARENTS, bad, RATE)
    with pytest.raises(DataMismatchError, match="frame rates"):
        write_usd(tmp_path / "m.usda", [make_motion(world=world),
                                        make_motion("s", world=world, rate_hz=100.0)])
    other = SkeletonMotion("s", BODIES[:3], PARENTS[:3], world[:, :3], RATE)
    with pytest.raises(DataMismatchError, match="same bodies"):
        write_usd(tmp_path / "m.usda", [make_motion(world=world), other], layout="variants")
    assert not list(tmp_path.iterdir())


def test_quaternions_match_scipy_including_half_turns():
    """Against scipy's Rotation (scalar-last), up to sign, 1e-12; with rotations of
    pi about each axis, where the trace-based formula alone would divide by zero."""
    rng = np.random.default_rng(1)
    rv = rng.normal(size=(500, 3))
    rv[:3] = np.pi * np.eye(3)
    rv[3] = [0.999999 * np.pi, 0.0, 0.0]
    rot = Rotation.from_rotvec(rv)
    q = quaternions_xyzw(rot.as_matrix())
    ref = rot.as_quat()
    assert np.abs(np.abs(np.sum(q * ref, axis=1)) - 1.0).max() < 1e-12


def test_continuous_quaternions_keep_the_short_way():
    rv = np.linspace(0, 4 * np.pi, 200)[:, None] * np.array([0.0, 0.0, 1.0])
    q = continuous_quaternions(quaternions_xyzw(Rotation.from_rotvec(rv).as_matrix()))
    assert (np.sum(q[1:] * q[:-1], -1) > 0).all() and q[0, 3] >= 0


def test_local_transforms_compose_back_to_world():
    world = make_world(10)
    local = local_transforms(world, PARENTS)
    composed = local.copy()
    for i, p in enumerate(PARENTS):
        if p >= 0:
            composed[:, i] = composed[:, p] @ local[:, i]
    np.testing.assert_allclose(composed, world, atol=1e-12)


def test_capsule_is_closed_and_faces_outward():
    """Closed: every edge in exactly two faces, once each way. Outward: the divergence
    theorem gives a positive volume close to the true capsule's (pi r^2 L + 4/3 pi r^3),
    within 15% (12 facets around and 3 rings per cap undershoot it)."""
    start, end, radius = np.array([0.1, 0.2, 0.3]), np.array([0.1, -0.2, 0.5]), 0.05
    points, counts, indices = capsule(start, end, radius)
    faces = np.split(indices, np.cumsum(counts)[:-1])
    edges = [(f[i], f[(i + 1) % len(f)]) for f in faces for i in range(len(f))]
    assert len(set(edges)) == len(edges)
    assert {(b, a) for a, b in edges} == set(edges)
    volume = 0.0
    for f in faces:
        for i in range(1, len(f) - 1):
            volume += np.dot(points[f[0]], np.cross(points[f[i]], points[f[i + 1]])) / 6.0
    length = np.linalg.norm(end - start)
    exact = np.pi * radius**2 * length + 4.0 / 3.0 * np.pi * radius**3
    assert 0.85 * exact < volume < exact
    # every vertex at ``radius`` from the segment
    d = points - start
    axis = (end - start) / length
    s = np.clip(d @ axis, 0, length)
    np.testing.assert_allclose(np.linalg.norm(d - s[:, None] * axis, axis=1), radius, atol=1e-12)


def test_proxy_mesh_reaches_children_and_leaf_ends():
    world = make_world(1)
    segments = segments_to_children(world[0], PARENTS, [1, 2, 3],
                                    leaf_ends={3: np.array([0.0, -0.42, 0.0])})
    assert [s.body for s in segments] == [1, 1, 2, 3]  # pelvis has two children
    np.testing.assert_allclose(segments[2].end, OFFSETS[3], atol=1e-12)
    mesh = proxy_mesh(segments, world[0])
    assert mesh.points.shape[0] == len(mesh.joint_indices)
    assert np.isnan(mesh.local_min[0]).all() and np.isfinite(mesh.local_min[1]).all()


def _planar_leg_model():
    """ground -> pelvis (tx, ty, rz) -> thigh (hip rz, 0.1 m below the pelvis origin)
    -> shank (knee rz, 0.4 m below the hip); masses and centres of mass of a leg."""
    from musclemotion.core.model import Body, BodyModel, Coordinate, Joint, TransformAxis

    def body(name, mass, com):
        return Body(name, mass, np.array(com, float), np.eye(3) * 0.01 * mass)

    def shift(y):
        xf = np.eye(4)
        xf[1, 3] = y
        return xf

    z, x, y = np.array([0.0, 0, 1]), np.array([1.0, 0, 0]), np.array([0.0, 1, 0])
    bodies = (body("ground", 0.0, [0, 0, 0]), body("pelvis", 11.0, [0, 0, 0]),
              body("thigh", 9.0, [0, -0.17, 0]), body("shank", 3.7, [0, -0.19, 0]))
    joints = (
        Joint("ground_pelvis", "CustomJoint", 0, 1, np.eye(4), np.eye(4),
              (TransformAxis("rotation", z, (2,)), TransformAxis("translation", x, (0,)),
               TransformAxis("translation", y, (1,)))),
        Joint("hip", "PinJoint", 1, 2, shift(-0.1), np.eye(4),
              (TransformAxis("rotation", z, (3,)),)),
        Joint("knee", "PinJoint", 2, 3, shift(-0.4), np.eye(4),
              (TransformAxis("rotation", z, (4,)),)),
    )
    coords = (Coordinate("pelvis_tx", 0, "translational"),
              Coordinate("pelvis_ty", 0, "translational", default=0.95),
              Coordinate("pelvis_tilt", 0, "rotational"), Coordinate("hip", 1, "rotational"),
              Coordinate("knee", 2, "rotational"))
    return BodyModel("planar_leg", bodies, joints, coords)


def test_skeleton_motion_from_model_follows_forward_kinematics(tmp_path):
    """Closed form of the planar leg: pelvis at (tx, ty) turned by tilt; the hip 0.1 m
    below it; the knee 0.4 m below the hip along the thigh turned by tilt + hip."""
    from musclemotion.io.usd_export import skeleton_motion_from_model

    model = _planar_leg_model()
    t = np.arange(40) / RATE
    q = np.stack([1.2 * t, 0.95 + 0.01 * np.sin(5 * t), 0.2 * np.sin(3 * t),
                  0.7 * np.sin(4 * t), -0.5 * (1 + np.sin(4 * t))], 1)
    motion = skeleton_motion_from_model(model, q, RATE, name="real")
    assert motion.body_names == ("ground", "pelvis", "thigh", "shank")
    assert motion.parents == (-1, 0, 1, 2)
    a1, a2 = q[:, 2], q[:, 2] + q[:, 3]
    down = lambda a, d: np.stack([d * np.sin(a), -d * np.cos(a)], 1)  # noqa: E731
    hip = q[:, :2] + down(a1, 0.1)
    knee = hip + down(a2, 0.4)
    np.testing.assert_allclose(motion.world[:, 2, :2, 3], hip, atol=1e-12)
    np.testing.assert_allclose(motion.world[:, 3, :2, 3], knee, atol=1e-12)
    # bind pose: the default coordinates (standing straight, pelvis 0.95 m up)
    np.testing.assert_allclose(motion.bind[3, :3, 3], [0.0, 0.45, 0.0], atol=1e-12)
    # capsules: pelvis -> hip, thigh -> knee, shank -> twice its centre of mass
    ends = {s.body: s.end for s in motion.segments}
    assert sorted(ends) == [1, 2, 3]
    np.testing.assert_allclose(ends[2], [0.0, -0.4, 0.0], atol=1e-12)
    np.testing.assert_allclose(ends[3], [0.0, -0.38, 0.0], atol=1e-12)
    thigh = next(s for s in motion.segments if s.body == 2)
    assert thigh.radius == pytest.approx(np.sqrt(9.0 / (1000.0 * np.pi * 0.4)))
    path = tmp_path / "leg.usdc"
    write_usd(path, [motion])
    _assert_world(Usd.Stage.Open(str(path)), "/MuscleMotion/real", motion)
    with pytest.raises(DataMismatchError, match="coordinates have shape"):
        skeleton_motion_from_model(model, q[:, :4], RATE)
