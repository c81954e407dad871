"""USD skeletal animation (UsdSkel) of one or more motions, for animation tools.

The core, :func:`write_usd`, takes plain arrays (:class:`SkeletonMotion`): each body's
frame in the model's ground at every frame. :func:`skeleton_motion_from_model` builds
those arrays from a :class:`~musclemotion.core.model.BodyModel` and its coordinates by
forward kinematics.

What the file holds (see ``tests/test_usd_export.py``, which reads every point back):

- root layer metadata: ``upAxis``, ``metersPerUnit`` = 1, ``timeCodesPerSecond`` =
  ``framesPerSecond`` = the motion's rate, ``startTimeCode``/``endTimeCode`` = first and
  last frame, ``defaultPrim``;
- per motion a ``SkelRoot`` (``SkelBindingAPI``, an ``extent`` per frame) holding a
  ``Skeleton`` (one joint per body, parents before children, unique leaf names, rigid
  bind and rest transforms with the rest pose composing to the bind pose,
  ``skel:animationSource`` bound), a ``SkelAnimation`` (``translations``, unit-quaternion
  ``rotations`` and ``scales`` sampled at every frame), a rigidly skinned capsule mesh
  and optionally markers (``Points``) and ground reactions (linear ``BasisCurves``);
- several motions side by side (one ``SkelRoot`` each, offset sideways) or as variants of
  one ``SkelRoot`` (variant set ``motion``), so the user can switch between them.

Conventions. Numpy transforms here act on column vectors (translation in the last
column); USD's ``GfMatrix4d`` acts on row vectors, so matrices are transposed on the way
out. USD quaternions are stored (i, j, k, real). The transform and quaternion maths is in
:mod:`.usd_transforms`, the proxy mesh in :mod:`.usd_mesh`. Time code ``first_frame + i`` is frame
``i``. Every write is atomic.

Blender (checked with 5.0.1, ``tests/test_usd_blender.py``) imports all of this at its
importer's defaults: a Y-up file is turned Z-up by a +90 degree rotation about X of the
root objects, time codes become frames one to one and the scene's frame range is set, but
the scene's frame rate stays at 24 fps: set Output > Frame Rate to the file's
``framesPerSecond`` to play it at its real speed.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from musclemotion.core.errors import (
    DataMismatchError,
    InputFileError,
    ModelError,
    MuscleMotionError,
)
from musclemotion.io.atomic import atomic_path
from musclemotion.io.usd_mesh import ProxyMesh, Segment, proxy_mesh, segments_to_children
from musclemotion.io.usd_transforms import (
    continuous_quaternions,
    local_transforms,
    quaternions_xyzw,
    rigid_defects,
    up_rotation,
    usd_matrices,
)

__all__ = [
    "LAYOUTS",
    "RIGID_TOLERANCE",
    "SUFFIXES",
    "GroundReaction",
    "SkeletonMotion",
    "continuous_quaternions",
    "local_transforms",
    "model_segments",
    "quaternions_xyzw",
    "skeleton_motion_from_model",
    "write_usd",
]

SUFFIXES = (".usda", ".usdc", ".usd", ".usdz")
LAYOUTS = ("side_by_side", "variants")
RIGID_TOLERANCE = 1e-6  # max |R^T R - I| accepted in the input transforms
_LATERAL = {"Y": np.array([0.0, 0.0, 1.0]), "Z": np.array([0.0, 1.0, 0.0])}


@dataclass(frozen=True)
class GroundReaction:
    """One ground reaction force, shown as a line from its point of application.

    Attributes
    ----------
    name : str
    point : ndarray, shape (F, 3)
        Centre of pressure in the model's ground, m; NaN where there is no contact.
    force : ndarray, shape (F, 3)
        Force on the body, N, in the model's ground.
    """

    name: str
    point: np.ndarray
    force: np.ndarray


@dataclass(frozen=True)
class SkeletonMotion:
    """A motion as arrays: every body's frame in the model's ground at every frame.

    Attributes
    ----------
    name : str
        Prim name (``"real"``, ``"synthesized"``); made a valid USD identifier.
    body_names : tuple of str, length B
        One joint per body, parents before children.
    parents : tuple of int, length B
        Index of each body's parent, -1 for roots; ``parents[i] < i``.
    world : ndarray, shape (F, B, 4, 4)
        ground <- body for every frame, rigid, m.
    rate_hz : float
        Frame rate, Hz.
    segments : tuple of Segment
        The proxy mesh's capsules (see :func:`~musclemotion.io.usd_mesh.segments_to_children`).
    bind_world : ndarray, shape (B, 4, 4), optional
        The bind pose (ground <- body); the first frame where not given.
    markers : ndarray, shape (F, K, 3), optional
        Marker positions in the model's ground, m; NaN where unseen.
    marker_names : tuple of str, length K
    ground_reactions : tuple of GroundReaction
    up_axis : {"Y", "Z"}
        The up axis of the model's ground (OpenSim models: ``"Y"``).
    first_frame : int
        Time code of frame 0 (to line up a synthesised stretch with its capture).
    """

    name: str
    body_names: tuple[str, ...]
    parents: tuple[int, ...]
    world: np.ndarray
    rate_hz: float
    segments: tuple[Segment, ...] = ()
    bind_world: np.ndarray | None = None
    markers: np.ndarray | None = None
    marker_names: tuple[str, ...] = ()
    ground_reactions: tuple[GroundReaction, ...] = field(default_factory=tuple)
    up_axis: str = "Y"
    first_frame: int = 0

    def __post_init__(self) -> None:
        _validate(self)

    @property
    def n_frames(self) -> int:
        return int(self.world.shape[0])

    @property
    def bind(self) -> np.ndarray:
        """The bind pose, shape (B, 4, 4)."""
        return self.world[0] if self.bind_world is None else self.bind_world


def _validate(m: SkeletonMotion) -> None:
    b = len(m.body_names)
    world = np.asarray(m.world)
    if world.ndim != 4 or world.shape[1:] != (b, 4, 4) or world.shape[0] < 1:
        raise DataMismatchError(
            f"world transforms have shape {world.shape}, expected (frames, {b}, 4, 4)",
            item=m.name)
    if len(m.parents) != b:
        raise ModelError(f"{len(m.parents)} parents for {b} bodies", item=m.name)
    for i, p in enumerate(m.parents):
        if not -1 <= p < i:
            raise ModelError(
                "parents must come before their children", item=m.body_names[i],
                hint="Order the bodies from the root down.")
    if not m.rate_hz > 0:
        raise DataMismatchError(f"frame rate {m.rate_hz} Hz is not positive", item=m.name)
    if m.up_axis not in _LATERAL:
        raise DataMismatchError(f"up axis {m.up_axis!r} is not 'Y' or 'Z'", item=m.name)
    for label, xf in (("world", world), ("bind_world", m.bind_world)):
        if xf is not None:
            _check_rigid(np.asarray(xf).reshape(-1, b, 4, 4), m, label)
    if m.markers is not None and (m.markers.shape != (world.shape[0], len(m.marker_names), 3)):
        raise DataMismatchError(
            f"markers have shape {m.markers.shape}, expected "
            f"({world.shape[0]}, {len(m.marker_names)}, 3)", item=m.name)
    for grf in m.ground_reactions:
        if grf.point.shape != (world.shape[0], 3) or grf.force.shape != (world.shape[0], 3):
            raise DataMismatchError(
                f"ground reaction has {grf.point.shape} points and {grf.force.shape} forces, "
                f"expected ({world.shape[0]}, 3) each", item=grf.name)
    for seg in m.segments:
        if not 0 <= seg.body < b or not seg.radius > 0:
            raise ModelError("segment body out of range or radius not positive",
                             item=f"segment on body {seg.body}")


def _check_rigid(xf: np.ndarray, m: SkeletonMotion, label: str) -> None:
    finite = np.isfinite(xf).all(axis=(0, 2, 3))
    if not finite.all():
        bad = m.body_names[int(np.argmin(finite))]
        raise DataMismatchError(f"{label} transform is not finite", item=bad,
                                hint="Check that every coordinate of the motion is given.")
    bad = np.flatnonzero(rigid_defects(xf, RIGID_TOLERANCE))
    if len(bad):
        raise DataMismatchError(
            f"{label} transform is not a rotation and translation", item=m.body_names[bad[0]])


# --------------------------------------------------------------------------- up axis


def _to_up_axis(m: SkeletonMotion, up: str) -> SkeletonMotion:
    """The motion re-expressed in a ground frame with ``up`` up (rotation about X)."""
    if m.up_axis == up:
        return m
    rot = up_rotation(m.up_axis, up)
    rot4 = np.eye(4)
    rot4[:3, :3] = rot
    grf = tuple(GroundReaction(g.name, g.point @ rot.T, g.force @ rot.T)
                for g in m.ground_reactions)
    return SkeletonMotion(
        name=m.name, body_names=m.body_names, parents=m.parents, world=rot4 @ m.world,
        rate_hz=m.rate_hz, segments=m.segments,
        bind_world=None if m.bind_world is None else rot4 @ m.bind_world,
        markers=None if m.markers is None else m.markers @ rot.T,
        marker_names=m.marker_names, ground_reactions=grf, up_axis=up,
        first_frame=m.first_frame)


# --------------------------------------------------------------------------- writing


def write_usd(
    path: str | Path,
    motions: Sequence[SkeletonMotion],
    up_axis: str | None = None,
    mesh: bool = True,
    layout: str = "side_by_side",
    spacing: float = 1.0,
    force_scale: float = 0.001,
    root_name: str = "MuscleMotion",
) -> None:
    """Write motions as USD skeletal animation, atomically.

    Parameters
    ----------
    path : str or Path
        ``.usda`` (text), ``.usdc`` or ``.usd`` (binary crate) or ``.usdz`` (package).
    motions : sequence of SkeletonMotion
        At the same frame rate. With ``layout="variants"`` also with the same bodies.
    up_axis : {"Y", "Z"}, optional
        The file's up axis; the motions' own (they must agree) where not given. A
        different axis rotates the data explicitly about X.
    mesh : bool
        Write the skinned capsule mesh.
    layout : {"side_by_side", "variants"}
        Several motions as skeletons next to each other (motion ``i`` offset by ``i *
        spacing`` metres sideways, along ground Z for Y-up and Y for Z-up), or as one
        skeleton with a variant set ``motion`` whose variants pick the animation.
    spacing : float
        m, for ``side_by_side``; 0 overlays the skeletons.
    force_scale : float
        Length of a ground reaction line per newton, m/N (stored on each curve as
        ``musclemotion:forceScale``).
    root_name : str
        Name of the default prim, which holds everything.

    Raises
    ------
    InputFileError
        Unknown extension.
    DataMismatchError
        Motions that cannot share a file (rates, bodies, up axes).
    MuscleMotionError
        The file cannot be written (folder not writable, disk full); any previous file
        at ``path`` is left as it was.
    """
    from pxr import Sdf, Tf, Usd, UsdGeom, UsdUtils

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise InputFileError(f"unknown USD extension {path.suffix!r}", path=path,
                             hint="Use .usda, .usdc, .usd or .usdz.")
    if layout not in LAYOUTS:
        raise DataMismatchError(f"unknown layout {layout!r}", hint="Use one of " +
                                ", ".join(LAYOUTS) + ".")
    motions = _prepared(motions, up_axis)
    up = motions[0].up_axis

    stage = Usd.Stage.CreateInMemory()
    _stage_metadata(stage, motions, up, root_name)
    root = UsdGeom.Xform.Define(stage, f"/{_identifier(root_name)}").GetPrim()
    stage.SetDefaultPrim(root)
    if layout == "side_by_side":
        names = _unique([_identifier(m.name) for m in motions])
        for i, (motion, name) in enumerate(zip(motions, names, strict=True)):
            offset = i * spacing * _LATERAL[up]
            _write_skel_root(stage, root.GetPath().AppendChild(name), [motion], mesh,
                             offset, force_scale)
    else:
        _write_skel_root(stage, root.GetPath().AppendChild("Body"), motions, mesh,
                         np.zeros(3), force_scale)

    try:
        with atomic_path(path) as tmp:
            _readable(tmp, path)
            if suffix == ".usdz":
                with tempfile.TemporaryDirectory(dir=path.parent) as work:
                    inner = Path(work) / f"{_identifier(path.stem)}.usdc"
                    ok = stage.GetRootLayer().Export(str(inner)) and (
                        UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(inner)), str(tmp)))
            else:
                ok = stage.GetRootLayer().Export(str(tmp))
            if not ok:
                raise MuscleMotionError("usd-core could not write the file", path=path)
    except (OSError, Tf.ErrorException) as error:
        raise MuscleMotionError(f"cannot write the file ({error})".replace("\n", " "),
                                path=path, hint="Choose a folder you can write to.") from error


def _readable(tmp: Path, target: Path) -> None:
    """Give the temporary file the target's mode, or rw-r--r-- (mkstemp makes 0600, which
    would hide the export from the animators it is for)."""
    try:
        mode = target.stat().st_mode & 0o777
    except FileNotFoundError:
        mode = 0o644
    os.chmod(tmp, mode)


def _prepared(motions: Sequence[SkeletonMotion], up_axis: str | None) -> list[SkeletonMotion]:
    if not motions:
        raise DataMismatchError("no motion to export")
    ups = {m.up_axis for m in motions}
    if up_axis is None and len(ups) > 1:
        raise DataMismatchError("the motions have different up axes", hint="Pass up_axis.")
    up = up_axis or motions[0].up_axis
    if up not in _LATERAL:
        raise DataMismatchError(f"up axis {up!r} is not 'Y' or 'Z'")
    rates = {m.rate_hz for m in motions}
    if len(rates) > 1:
        raise DataMismatchError(
            f"the motions have different frame rates ({', '.join(map(str, sorted(rates)))} Hz)",
            hint="Resample them to one rate before exporting them together.")
    return [_to_up_axis(m, up) for m in motions]


def _stage_metadata(stage, motions: list[SkeletonMotion], up: str, root_name: str) -> None:
    from pxr import UsdGeom

    rate = float(motions[0].rate_hz)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y if up == "Y" else UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(rate)
    stage.SetFramesPerSecond(rate)
    stage.SetStartTimeCode(float(min(m.first_frame for m in motions)))
    stage.SetEndTimeCode(float(max(m.first_frame + m.n_frames - 1 for m in motions)))
    stage.GetRootLayer().customLayerData = {"creator": "musclemotion"}


def _write_skel_root(stage, path, motions: list[SkeletonMotion], mesh: bool,
                     offset: np.ndarray, force_scale: float) -> None:
    """One SkelRoot at ``path``; several motions become variants of it."""
    from pxr import Gf, UsdGeom, UsdSkel

    first = motions[0]
    for other in motions[1:]:
        if other.body_names != first.body_names or other.parents != first.parents:
            raise DataMismatchError(
                "motions shown as variants must have the same bodies", item=other.name,
                hint="Use the side_by_side layout.")
    skel_root = UsdSkel.Root.Define(stage, path)
    UsdSkel.BindingAPI.Apply(skel_root.GetPrim())
    if np.any(offset):
        UsdGeom.XformCommonAPI(skel_root).SetTranslate(Gf.Vec3d(*map(float, offset)))
    joints = _joint_paths(first.body_names, first.parents)
    # Only the mesh binds skel:skeleton: a binding on the SkelRoot would be inherited by
    # the markers and force lines and make them skinning targets.
    skeleton = _write_skeleton(stage, path.AppendChild("Skeleton"), first, joints)
    proxy = None
    if mesh and first.segments:
        proxy = proxy_mesh(first.segments, first.bind)
        _write_mesh(stage, path.AppendChild("ProxyMesh"), proxy, skeleton)

    anims = []
    names = _unique([_identifier(m.name) for m in motions])
    for motion, name in zip(motions, names, strict=True):
        anim_name = "Animation" if len(motions) == 1 else f"Animation_{name}"
        anims.append(_write_animation(stage, path.AppendChild(anim_name), motion, joints))

    skel_binding = UsdSkel.BindingAPI(skeleton.GetPrim())
    if len(motions) == 1:
        skel_binding.CreateAnimationSourceRel().SetTargets([anims[0].GetPath()])
        _write_motion_extras(stage, skel_root, first, proxy, force_scale)
        return
    vset = skel_root.GetPrim().GetVariantSets().AddVariantSet("motion")
    for motion, name, anim in zip(motions, names, anims, strict=True):
        vset.AddVariant(name)
        vset.SetVariantSelection(name)
        with vset.GetVariantEditContext():
            skel_binding.CreateAnimationSourceRel().SetTargets([anim.GetPath()])
            _write_motion_extras(stage, skel_root, motion, proxy, force_scale)
    vset.SetVariantSelection(names[0])


def _write_skeleton(stage, path, motion: SkeletonMotion, joints: list[str]):
    from pxr import Sdf, UsdSkel, Vt

    skeleton = UsdSkel.Skeleton.Define(stage, path)
    UsdSkel.BindingAPI.Apply(skeleton.GetPrim())
    bind = motion.bind
    rest = local_transforms(bind, motion.parents)
    skeleton.CreateJointsAttr(Vt.TokenArray(joints))
    skeleton.CreateJointNamesAttr(Vt.TokenArray([j.rsplit("/", 1)[-1] for j in joints]))
    skeleton.CreateBindTransformsAttr(Vt.Matrix4dArray.FromNumpy(usd_matrices(bind)))
    skeleton.CreateRestTransformsAttr(Vt.Matrix4dArray.FromNumpy(usd_matrices(rest)))
    body_names = skeleton.GetPrim().CreateAttribute(
        "musclemotion:bodyNames", Sdf.ValueTypeNames.StringArray, custom=True)
    body_names.Set(Vt.StringArray(list(motion.body_names)))
    return skeleton


def _write_animation(stage, path, motion: SkeletonMotion, joints: list[str]):
    """Local joint transforms sampled at every frame."""
    from pxr import UsdSkel, Vt

    anim = UsdSkel.Animation.Define(stage, path)
    anim.CreateJointsAttr(Vt.TokenArray(joints))
    local = local_transforms(motion.world, motion.parents)
    trans = np.ascontiguousarray(local[..., :3, 3], dtype=np.float32)
    quat = np.ascontiguousarray(
        continuous_quaternions(quaternions_xyzw(local[..., :3, :3])), dtype=np.float32)
    scale = Vt.Vec3hArray.FromNumpy(np.ones((len(joints), 3), dtype=np.float16))
    t_attr = anim.CreateTranslationsAttr()
    r_attr = anim.CreateRotationsAttr()
    s_attr = anim.CreateScalesAttr()
    from_vec3f, from_quatf = Vt.Vec3fArray.FromNumpy, Vt.QuatfArray.FromNumpy
    for i in range(motion.n_frames):  # USD takes one call per time sample
        code = float(motion.first_frame + i)
        t_attr.Set(from_vec3f(trans[i]), code)
        r_attr.Set(from_quatf(quat[i]), code)
        s_attr.Set(scale, code)
    return anim


def _write_mesh(stage, path, proxy: ProxyMesh, skeleton) -> None:
    from pxr import Gf, UsdGeom, UsdSkel, Vt

    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(proxy.points.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(proxy.face_counts))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(proxy.face_indices))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    lo, hi = proxy.points.min(0), proxy.points.max(0)
    mesh.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([lo, hi]).astype(np.float32)))
    mesh.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(0.8, 0.62, 0.5)]))
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skeleton.GetPath()])
    binding.CreateJointIndicesPrimvar(False, 1).Set(Vt.IntArray.FromNumpy(proxy.joint_indices))
    binding.CreateJointWeightsPrimvar(False, 1).Set(
        Vt.FloatArray.FromNumpy(np.ones(len(proxy.joint_indices), dtype=np.float32)))
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))


def _write_motion_extras(stage, skel_root, motion: SkeletonMotion, proxy: ProxyMesh | None,
                         force_scale: float) -> None:
    """The SkelRoot's extent per frame, the markers and the ground reaction lines."""
    from pxr import Vt

    lines = [_force_line(g, force_scale) for g in motion.ground_reactions]
    extent = _extents(motion, proxy, lines)
    attr = skel_root.CreateExtentAttr()
    for i in range(motion.n_frames):
        attr.Set(Vt.Vec3fArray.FromNumpy(extent[i]), float(motion.first_frame + i))
    path = skel_root.GetPath()
    if motion.markers is not None and motion.marker_names:
        _write_markers(stage, path.AppendChild("Markers"), motion)
    if motion.ground_reactions:
        from pxr import UsdGeom

        UsdGeom.Scope.Define(stage, path.AppendChild("GroundReactions"))
        names = _unique([_identifier(g.name) for g in motion.ground_reactions])
        for name, line, grf in zip(names, lines, motion.ground_reactions, strict=True):
            _write_force(stage, path.AppendChild("GroundReactions").AppendChild(name), line,
                         grf, motion, force_scale)


def _extents(motion: SkeletonMotion, proxy: ProxyMesh | None,
             lines: list[np.ndarray]) -> np.ndarray:
    """Bounding box per frame of joints, mesh, markers and force lines, shape (F, 2, 3)."""
    world = motion.world
    points = [world[:, :, :3, 3]]
    if proxy is not None:
        has = np.flatnonzero(np.isfinite(proxy.local_min[:, 0]))
        lo, hi = proxy.local_min[has], proxy.local_max[has]
        corners = np.stack([np.where(np.array(c, bool), hi, lo) for c in np.ndindex(2, 2, 2)],
                           1)  # (J, 8, 3) in each joint's frame
        xf = world[:, has]  # (F, J, 4, 4)
        posed = corners[None] @ np.swapaxes(xf[..., :3, :3], -1, -2) + xf[:, :, None, :3, 3]
        points.append(posed.reshape(len(world), -1, 3))
    if motion.markers is not None:
        points.append(motion.markers)
    points.extend(lines)
    allp = np.concatenate(points, axis=1)
    with np.errstate(all="ignore"):
        lo, hi = np.nanmin(allp, axis=1), np.nanmax(allp, axis=1)
    return np.ascontiguousarray(np.stack([lo, hi], 1), dtype=np.float32)


def _write_markers(stage, path, motion: SkeletonMotion) -> None:
    """Markers as Points; unseen markers are left out of the frame (``ids`` say which)."""
    from pxr import Sdf, UsdGeom, Vt

    points = UsdGeom.Points.Define(stage, path)
    names = points.GetPrim().CreateAttribute("musclemotion:markerNames",
                                             Sdf.ValueTypeNames.StringArray, custom=True)
    names.Set(Vt.StringArray(list(motion.marker_names)))
    points.CreateWidthsAttr(Vt.FloatArray([0.015]))
    points.SetWidthsInterpolation(UsdGeom.Tokens.constant)
    points.CreateDisplayColorAttr(Vt.Vec3fArray([(0.1, 0.4, 1.0)]))
    markers = np.asarray(motion.markers, dtype=np.float32)
    seen = np.isfinite(markers).all(-1)
    p_attr, id_attr = points.CreatePointsAttr(), points.CreateIdsAttr()
    all_seen = bool(seen.all())
    if all_seen:
        id_attr.Set(Vt.Int64Array.FromNumpy(np.arange(markers.shape[1], dtype=np.int64)))
    for i in range(motion.n_frames):
        code = float(motion.first_frame + i)
        if all_seen:
            p_attr.Set(Vt.Vec3fArray.FromNumpy(markers[i]), code)
        else:
            p_attr.Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(markers[i][seen[i]])), code)
            id_attr.Set(Vt.Int64Array.FromNumpy(np.flatnonzero(seen[i]).astype(np.int64)), code)


def _force_line(grf: GroundReaction, force_scale: float) -> np.ndarray:
    """The two ends of the line, shape (F, 2, 3); NaN where there is no contact."""
    return np.stack([grf.point, grf.point + force_scale * grf.force], 1)


def _write_force(stage, path, line: np.ndarray, grf: GroundReaction, motion: SkeletonMotion,
                 force_scale: float) -> None:
    from pxr import Sdf, UsdGeom, Vt

    curve = UsdGeom.BasisCurves.Define(stage, path)
    curve.CreateTypeAttr(UsdGeom.Tokens.linear)
    curve.CreateCurveVertexCountsAttr(Vt.IntArray([2]))
    curve.CreateWidthsAttr(Vt.FloatArray([0.01]))
    curve.SetWidthsInterpolation(UsdGeom.Tokens.constant)
    curve.CreateDisplayColorAttr(Vt.Vec3fArray([(1.0, 0.2, 0.1)]))
    curve.GetPrim().CreateAttribute("musclemotion:forceScale", Sdf.ValueTypeNames.Double,
                                    custom=True).Set(float(force_scale))
    contact = np.isfinite(line).all(axis=(1, 2))
    values = np.ascontiguousarray(np.where(contact[:, None, None], line, 0.0), dtype=np.float32)
    p_attr = curve.CreatePointsAttr()
    v_attr = curve.CreateVisibilityAttr() if not contact.all() else None
    for i in range(motion.n_frames):
        code = float(motion.first_frame + i)
        p_attr.Set(Vt.Vec3fArray.FromNumpy(values[i]), code)
        if v_attr is not None:
            v_attr.Set(UsdGeom.Tokens.inherited if contact[i] else UsdGeom.Tokens.invisible,
                       code)
    extent = np.stack([np.nanmin(values.reshape(-1, 3), 0), np.nanmax(values.reshape(-1, 3), 0)])
    curve.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(extent.astype(np.float32)))


# --------------------------------------------------------------------------- names


def _identifier(name: str) -> str:
    """A valid USD prim name: ``1_ground_force`` -> ``_1_ground_force``, ``foot.l`` ->
    ``foot_l``."""
    from pxr import Tf

    name = name or "unnamed"
    return Tf.MakeValidIdentifier(f"_{name}" if name[0].isdigit() else name)


def _unique(names: list[str]) -> list[str]:
    """Suffix repeats with ``_2``, ``_3`` ... so every name is distinct."""
    seen: set[str] = set()
    out = []
    for name in names:
        candidate, k = name, 2
        while candidate in seen:
            candidate, k = f"{name}_{k}", k + 1
        seen.add(candidate)
        out.append(candidate)
    return out


def _joint_paths(body_names: Sequence[str], parents: Sequence[int]) -> list[str]:
    """UsdSkel joint paths (``ground/pelvis/femur_r``) with unique valid leaf names."""
    leaves = _unique([_identifier(n) for n in body_names])
    paths: list[str] = []
    for leaf, parent in zip(leaves, parents, strict=True):
        paths.append(leaf if parent < 0 else f"{paths[parent]}/{leaf}")
    return paths


# --------------------------------------------------------------------------- from a model


def skeleton_motion_from_model(
    model,
    q: np.ndarray,
    rate_hz: float,
    name: str = "motion",
    markers: np.ndarray | None = None,
    marker_names: Sequence[str] = (),
    ground_reactions: Sequence[GroundReaction] = (),
    first_frame: int = 0,
) -> SkeletonMotion:
    """A :class:`SkeletonMotion` of a model driven by coordinates, by forward kinematics.

    The bind pose is the model's default pose. Each body with mass gets capsules to its
    children's joint origins; a childless body's capsule reaches twice its centre of mass
    (the far end of a uniform rod). Capsule radii are those of a cylinder of water
    density (1000 kg/m^3) with the body's mass and capsule length, clipped to
    [1, 12] cm: a visual proxy only, not a model parameter.

    Parameters
    ----------
    model : BodyModel
    q : ndarray, shape (F, n_coordinates)
        Every coordinate of the model, rad or m.
    rate_hz : float
    name : str
    markers, marker_names, ground_reactions, first_frame
        As in :class:`SkeletonMotion`, in the model's ground.

    Returns
    -------
    SkeletonMotion
    """
    from musclemotion.core.kinematics import body_transforms

    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != model.n_coordinates:
        raise DataMismatchError(
            f"coordinates have shape {q.shape}, expected (frames, {model.n_coordinates})",
            item=model.name)
    world = body_transforms(model, q)
    default = np.array([[c.default for c in model.coordinates]])
    bind = body_transforms(model, default)[0]
    parents = tuple(model.parent_of(i) for i in range(len(model.bodies)))
    segments = model_segments(model, bind, parents)
    return SkeletonMotion(
        name=name, body_names=model.body_names, parents=parents, world=world,
        rate_hz=float(rate_hz), segments=segments, bind_world=bind,
        markers=None if markers is None else np.asarray(markers, dtype=float),
        marker_names=tuple(marker_names), ground_reactions=tuple(ground_reactions),
        up_axis=model.up_axis, first_frame=first_frame)


WATER_DENSITY = 1000.0  # kg/m^3, for proxy capsule radii only


def model_segments(model, bind: np.ndarray, parents: Sequence[int]) -> tuple[Segment, ...]:
    """Capsules of every body with mass, sized from its mass (see
    :func:`skeleton_motion_from_model`)."""
    bodies = [i for i, b in enumerate(model.bodies) if b.mass > 0]
    leaf_ends = {i: 2.0 * np.asarray(model.bodies[i].com, dtype=float) for i in bodies}
    shapes = segments_to_children(bind, parents, bodies, leaf_ends=leaf_ends)
    lengths: dict[int, float] = {}
    for seg in shapes:
        lengths[seg.body] = lengths.get(seg.body, 0.0) + float(np.linalg.norm(seg.end - seg.start))
    radii = {
        body: float(np.clip(np.sqrt(model.bodies[body].mass /
                                    (WATER_DENSITY * np.pi * max(length, 0.05))), 0.01, 0.12))
        for body, length in lengths.items()
    }
    return tuple(Segment(s.body, s.start, s.end, radii[s.body]) for s in shapes)
