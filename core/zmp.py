"""Zero-moment point, centre of pressure, foot contact, support polygon and stability.

Ground plane and directions: "up" is ``-gravity / |gravity|`` of the model; the ground
plane is ``{x : up . x = height}``. Horizontal quantities live in that plane.

Centre of pressure of a spatial force (``[moment about the ground origin n_O; force f]``,
in ground): the point ``p`` of the plane about which the moment has no horizontal
component. With ``c = height * up`` and ``n_c = n_O - c x f``,

``p = c + (up x n_c) / (f . up)``

(derivation: for ``p = c + d`` with ``d`` horizontal the horizontal part of
``n_c - d x f`` is ``n_c,h - (f . up) d x up``, which vanishes for the ``d`` above).
The moment left at ``p`` is vertical: the free moment.

ZMP of a motion (the paper, section 4.1): the centre of pressure of the whole external
wrench the motion needs, i.e. of the Newton-Euler root wrench computed from gravity and
inertia alone (:func:`zero_moment_point`). When the measured ground reactions are applied,
the root wrench that remains is the residual at the pelvis, and the ZMP equals the
centre of pressure of measured reactions plus residual (tested).

Stability (the paper's eq. 31): ``s = |tau+|``, the smallest extra torque at the support
foot that brings the ZMP into the support area, zero inside. Moving the centre of
pressure of the reaction from the ZMP ``z`` to a point ``p`` of the support polygon
changes the horizontal moment about ``p`` by ``(z - p) x F``, whose horizontal part has
magnitude ``F_v |z - p|`` (the vertical force ``F_v = F . up`` times the horizontal lever;
the horizontal force only adds a vertical moment, which the feet resist by friction). The
smallest such torque therefore uses the nearest point of the polygon: ``s = F_v d`` with
``d`` the distance from the ZMP to the polygon (N m). With ``smoothing = eps > 0`` the
value ``F_v (sqrt(d^2 + eps^2) - eps)`` is used instead, continuously differentiable
across the polygon's edge for an optimiser; :func:`stability` returns the gradient with
respect to the ZMP either way. ``S = integral of s dt`` (eq. 32) by the trapezoidal rule.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np

from .dynamics import newton_euler
from .errors import ModelError
from .kinematics import point_positions
from .model import BodyModel

#: A sole point less than this above the floor touches it, m (:func:`foot_contact`).
#: Measured on OpenSim's walking example (gait2354 and gait2392 fits of subject01_walk1,
#: floor the plates' surface y = -0.0075 m; tests/test_zmp.py): the smallest tolerance
#: in 1 mm steps with which the measured net centre of pressure lies inside the support
#: polygon in every frame (2.4 cm: 1 frame of 151 out); each foot is then down where its
#: plate carries more than 20 N in 93 % of the foot-frames (21 down but unloaded, none
#: loaded but up), against 83 % with 3 cm (50 down but unloaded). 3 cm was the same
#: measurement above the lowest sole point, which on these fits is 3.5-4.9 mm below the
#: plates' surface. The analysis applies it only where no plate sees the foot, and to
#: pick a loaded foot's points on a plate (:func:`plate_foot_contact`).
CONTACT_TOLERANCE = 0.025

__all__ = [
    "CONTACT_TOLERANCE",
    "ContactPoint",
    "Foot",
    "ZMPResult",
    "StabilityResult",
    "up_vector",
    "default_feet",
    "contact_point_positions",
    "foot_contact",
    "plate_foot_contact",
    "center_of_pressure",
    "net_center_of_pressure",
    "zero_moment_point",
    "support_polygon",
    "stability",
    "stability_integral",
]


def up_vector(model: BodyModel) -> np.ndarray:
    """Unit vector opposite to the model's gravity, shape (3,)."""
    g = np.asarray(model.gravity, dtype=float)
    n = np.linalg.norm(g)
    if n == 0.0:
        raise ModelError(f"model {model.name!r} has no gravity, so no 'up' for the ZMP")
    return -g / n


def _plane_basis(up: np.ndarray) -> np.ndarray:
    """Two orthonormal horizontal axes (2, 3), with ``e0 x e1 = up``."""
    trial = np.eye(3)[np.argmin(np.abs(up))]
    e0 = trial - up * (trial @ up)
    e0 /= np.linalg.norm(e0)
    e1 = np.cross(up, e0)
    return np.stack((e0, e1))


# --------------------------------------------------------------------------- feet
@dataclass(frozen=True)
class ContactPoint:
    """A point of a foot's sole: ``offset`` (3,) m in the frame of body ``body``."""

    name: str
    body: int
    offset: np.ndarray


@dataclass(frozen=True)
class Foot:
    """A foot: its sole points and the body ground reactions are applied to.

    Attributes
    ----------
    name : str
        ``"right"``, ``"left"`` or the model's own name.
    load_body : int
        The body that receives the foot's ground reaction (OpenSim's ExternalLoads use
        the calcaneus).
    points : tuple of ContactPoint
        Heel and toe points; the support polygon is the convex hull of those in contact.
    """

    name: str
    load_body: int
    points: tuple[ContactPoint, ...]

    @property
    def bodies(self) -> tuple[int, ...]:
        return tuple(sorted({self.load_body, *(p.body for p in self.points)}))


# Sole points of the gait2392/gait2354 foot, right side, in the calcn and toes frames of
# the generic model (m): the six contact-sphere centres of Falisse, Serrancoli, Dembia,
# Gillis, Jonkers & De Groote (2019), "Rapid predictive simulations with complex
# musculoskeletal models suggest that diverse healthy and pathological human gaits can
# emerge from similar control strategies", J. R. Soc. Interface 16: 20190402 (their
# gait2392-based model, sphere centres at y = -0.01 m, radius 0.032 m), taken at the
# bottom of each sphere (y = -0.042 m). Scaled by the model's foot length (the mtp
# joint's x offset in calcn, 0.1788 m in the generic gait2392_simbody.osim); the left
# foot mirrors z.
_GENERIC_MTP_X = 0.1788
_SOLE_POINTS = (
    ("heel", "calcn", (0.0019, -0.042, -0.0038)),
    ("midfoot_lateral", "calcn", (0.0662, -0.042, 0.0264)),
    ("forefoot_medial", "calcn", (0.1483, -0.042, -0.0287)),
    ("forefoot_lateral", "calcn", (0.1330, -0.042, 0.0516)),
    ("toe_medial", "toes", (0.0600, -0.042, -0.0188)),
    ("toe_lateral", "toes", (0.0450, -0.042, 0.0619)),
)


def default_feet(model: BodyModel) -> tuple[Foot, ...]:
    """Sole points for OpenSim gait models (bodies ``calcn_r``/``toes_r``, ``_l``).

    Models of other shapes (the built-in paper model) supply their own :class:`Foot`
    tuples. See ``_SOLE_POINTS`` for the published source of the points.

    Raises
    ------
    ModelError
        If the model has no ``calcn_r``/``calcn_l`` and ``toes_r``/``toes_l`` bodies.
    """
    names = model.body_names
    feet = []
    for side, name in (("r", "right"), ("l", "left")):
        calcn, toes = f"calcn_{side}", f"toes_{side}"
        if calcn not in names or toes not in names:
            raise ModelError(
                f"model {model.name!r} has no {calcn}/{toes} bodies for the default feet",
                item=calcn, hint="give the feet's contact points explicitly")
        ic, it = names.index(calcn), names.index(toes)
        scale = 1.0
        for joint in model.joints:
            if joint.parent == ic and joint.child == it:
                scale = abs(float(joint.X_parent[0, 3])) / _GENERIC_MTP_X or 1.0
        mirror = np.array([1.0, 1.0, 1.0 if side == "r" else -1.0])
        points = tuple(
            ContactPoint(f"{name}_{label}", ic if seg == "calcn" else it,
                         scale * mirror * np.asarray(offset))
            for label, seg, offset in _SOLE_POINTS)
        feet.append(Foot(name, ic, points))
    return tuple(feet)


def contact_point_positions(model: BodyModel, q: np.ndarray,
                            feet: tuple[Foot, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Ground positions of all feet's contact points.

    Returns
    -------
    positions : ndarray, shape (F, P, 3)
        m.
    foot_of_point : ndarray of int, shape (P,)
        Index into ``feet`` of each point.
    """
    bodies = [p.body for foot in feet for p in foot.points]
    offsets = [p.offset for foot in feet for p in foot.points]
    owner = np.array([k for k, foot in enumerate(feet) for _ in foot.points], dtype=int)
    pos = point_positions(model, np.atleast_2d(q), bodies, offsets)
    return pos, owner


def foot_contact(
    heights: np.ndarray,
    *,
    floor: float | None = None,
    tolerance: float = CONTACT_TOLERANCE,
    speeds: np.ndarray | None = None,
    max_speed: float | None = None,
) -> np.ndarray:
    """Which contact points touch the ground.

    Parameters
    ----------
    heights : ndarray, shape (F, P)
        Height of each point along up, m.
    floor : float, optional
        Height of the floor, m: the force plates' surface where there are plates
        (:func:`.external_loads.plates_floor_height`, as the analysis passes it). By
        default the lowest point height of the capture, for motions without plates.
    tolerance : float
        A point is in contact when it is less than this above the floor, m. The default,
        :data:`CONTACT_TOLERANCE` (2.5 cm), is the smallest with which the measured
        centre of pressure of OpenSim's walking example lies inside the support polygon
        in every frame, the floor being the plates' surface (tests).
    speeds, max_speed : optional
        Speeds (F, P) in m/s; when given, a point faster than ``max_speed`` is not in
        contact (a swinging foot passing low).

    Returns
    -------
    ndarray of bool, shape (F, P)
    """
    heights = np.asarray(heights, dtype=float)
    if floor is None:
        floor = float(np.nanmin(heights))
    contact = heights < floor + tolerance
    if speeds is not None and max_speed is not None:
        contact &= np.asarray(speeds) < max_speed
    return contact


def plate_foot_contact(
    heights: np.ndarray,
    owner: np.ndarray,
    loaded: np.ndarray,
    seen: np.ndarray,
    *,
    floor: float,
    tolerance: float = CONTACT_TOLERANCE,
) -> np.ndarray:
    """Which sole points touch the ground, by the force plates where they see the foot.

    Where a plate sees a foot (``seen``) the foot is down exactly when the plate carries
    it (``loaded``): then its sole points within ``tolerance`` of the floor are down, and
    so are those within ``tolerance`` of the foot's own lowest sole point (a loaded foot
    touches the plate with its lowest part even where the model's sole stands off the
    plate's surface: the built-in body on BTKData's Plug-in Gait walk stands 3.8-4.0 cm
    under it, the bundled sample's swing foot 1.5 cm over it); unloaded, none is. A
    loaded foot counts as seen. Elsewhere (off the plates) the geometric rule of
    :func:`foot_contact` decides.

    Parameters
    ----------
    heights : ndarray, shape (F, P)
        Sole points' heights along up, m.
    owner : ndarray of int, shape (P,)
        Foot of each point (:func:`contact_point_positions`).
    loaded : ndarray of bool, shape (F, n_feet)
        Whether the plates' measured load on the foot exceeds the threshold
        (:func:`.external_loads.feet_loaded`).
    seen : ndarray of bool, shape (F, n_feet)
        Whether a plate sees the foot (:func:`.external_loads.feet_over_plates`,
        :func:`.external_loads.feet_under_loads`).
    floor : float
        m along up.
    tolerance : float
        m.

    Returns
    -------
    ndarray of bool, shape (F, P)
    """
    heights = np.asarray(heights, dtype=float)
    owner = np.asarray(owner, dtype=int)
    loaded = np.asarray(loaded, dtype=bool)
    seen = np.asarray(seen, dtype=bool)
    F, P = heights.shape
    if loaded.shape != seen.shape or loaded.shape[0] != F or owner.shape != (P,):
        raise ValueError(f"heights {heights.shape}, owner {owner.shape}, loaded "
                         f"{loaded.shape} and seen {seen.shape} do not match")
    seen = seen | loaded
    geometric = foot_contact(heights, floor=floor, tolerance=tolerance)
    lowest = np.full(loaded.shape, np.inf)
    for k in range(loaded.shape[1]):
        mine = owner == k
        if mine.any():
            lowest[:, k] = np.nanmin(heights[:, mine], axis=1)
    near_lowest = heights < lowest[:, owner] + tolerance
    on_plate = loaded[:, owner] & (geometric | near_lowest)
    return np.where(seen[:, owner], on_plate, geometric)


# --------------------------------------------------------------------------- COP and ZMP
def center_of_pressure(wrench: np.ndarray, up: np.ndarray, height: float = 0.0,
                       min_force: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """Centre of pressure of spatial forces on the plane ``up . x = height``.

    Parameters
    ----------
    wrench : ndarray, shape (..., 6)
        ``[moment about the ground origin (N m); force (N)]``, in ground.
    up : ndarray, shape (3,)
    height : float
        m.
    min_force : float
        Where ``f . up`` is below this (N), the point is NaN.

    Returns
    -------
    point : ndarray, shape (..., 3)
        m, in ground, on the plane.
    free_moment : ndarray, shape (...,)
        The moment about the point along up, N m.
    """
    wrench = np.asarray(wrench, dtype=float)
    up = np.asarray(up, dtype=float)
    f = wrench[..., 3:]
    c = height * up
    n_c = wrench[..., :3] - np.cross(c, f)
    fv = f @ up
    ok = fv > min_force
    safe = np.where(ok, fv, 1.0)
    d = np.cross(up, n_c) / safe[..., None]
    point = np.where(ok[..., None], c + d, np.nan)
    free = (n_c - np.cross(d, f)) @ up
    return point, np.where(ok, free, np.nan)


def net_center_of_pressure(wrenches: np.ndarray, up: np.ndarray, height: float = 0.0,
                           min_force: float = 1.0) -> np.ndarray:
    """Net centre of pressure of several plates' (or feet's) wrenches.

    Parameters
    ----------
    wrenches : ndarray, shape (F, K, 6)
        ``[moment about the ground origin; force]`` of each of K plates.
    up, height : see :func:`center_of_pressure`.
    min_force : float
        N; below it (nothing on the plates) the point is NaN.

    Returns
    -------
    ndarray, shape (F, 3)
    """
    total = np.nansum(np.asarray(wrenches, dtype=float), axis=1)
    return center_of_pressure(total, up, height, min_force)[0]


@dataclass(frozen=True)
class ZMPResult:
    """The ZMP of a motion.

    Attributes
    ----------
    point : ndarray, shape (F, 3)
        On the ground plane, m (NaN where the needed vertical force is not upward).
    wrench : ndarray, shape (F, 6)
        The whole external wrench the motion needs, ``[moment about O; force]``.
    free_moment : ndarray, shape (F,)
        Vertical moment about the ZMP, N m.
    """

    point: np.ndarray
    wrench: np.ndarray
    free_moment: np.ndarray

    @property
    def force(self) -> np.ndarray:
        """The needed force, shape (F, 3), N (its component along up is the vertical
        reaction that :func:`stability` takes)."""
        return self.wrench[:, 3:]


def zero_moment_point(model: BodyModel, q, qd, qdd, height: float = 0.0) -> ZMPResult:
    """The ZMP of the model's motion from its Newton-Euler root wrench.

    Parameters
    ----------
    q, qd, qdd : ndarray, shape (F, n)
    height : float
        Height of the ground plane along up, m.

    Returns
    -------
    ZMPResult
    """
    need = newton_euler(model, q, qd, qdd).root_wrench
    point, free = center_of_pressure(need, up_vector(model), height)
    return ZMPResult(point, need, free)


# --------------------------------------------------------------------------- polygon
def _to_plane(points: np.ndarray, basis: np.ndarray) -> np.ndarray:
    return np.asarray(points, dtype=float) @ basis.T


def _segment_nearest(z, a, b):
    """Nearest points to z (F, 1, 2) on segments a-b (F, S, 2)."""
    ab = b - a
    L2 = np.sum(ab * ab, axis=-1)
    t = np.sum((z - a) * ab, axis=-1) / np.where(L2 > 0, L2, 1.0)
    t = np.clip(np.where(L2 > 0, t, 0.0), 0.0, 1.0)
    return a + t[..., None] * ab


def _inside_hull(z, pts, contact):
    """Whether z (F, 2) lies in the convex hull of the contact points (F, P, 2):
    inside some triangle of contact points (Caratheodory), edges included."""
    F, P, _ = pts.shape
    if P < 3:
        return np.zeros(F, dtype=bool)
    tri = np.array(list(combinations(range(P), 3)))
    a, b, c = pts[:, tri[:, 0]], pts[:, tri[:, 1]], pts[:, tri[:, 2]]
    zz = z[:, None, :]

    def side(p, q_):
        return (q_[..., 0] - p[..., 0]) * (zz[..., 1] - p[..., 1]) - \
               (q_[..., 1] - p[..., 1]) * (zz[..., 0] - p[..., 0])

    s1, s2, s3 = side(a, b), side(b, c), side(c, a)
    area = (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - \
           (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])
    tol = 1e-12 * np.maximum(1.0, np.abs(area))
    inside = (((s1 >= -tol) & (s2 >= -tol) & (s3 >= -tol))
              | ((s1 <= tol) & (s2 <= tol) & (s3 <= tol))) & (np.abs(area) > 1e-14)
    ok = contact[:, tri[:, 0]] & contact[:, tri[:, 1]] & contact[:, tri[:, 2]]
    return np.any(inside & ok, axis=1)


def _nearest_on_hull(z, pts, contact):
    """Nearest point (F, 2) to z of the convex hull's boundary, and its distance:
    the minimum over all segments (and single points) between contact points."""
    F, P, _ = pts.shape
    pairs = np.array([(i, i) for i in range(P)] + list(combinations(range(P), 2)))
    a, b = pts[:, pairs[:, 0]], pts[:, pairs[:, 1]]
    near = _segment_nearest(z[:, None, :], a, b)
    dist = np.linalg.norm(near - z[:, None, :], axis=-1)
    ok = contact[:, pairs[:, 0]] & contact[:, pairs[:, 1]]
    dist = np.where(ok, dist, np.inf)
    k = np.argmin(dist, axis=1)
    rows = np.arange(F)
    return near[rows, k], dist[rows, k]


def support_polygon(points: np.ndarray, contact: np.ndarray, up: np.ndarray,
                    height: float = 0.0) -> np.ndarray:
    """The support polygon: convex hull of the contact points, per frame.

    Parameters
    ----------
    points : ndarray, shape (F, P, 3)
        Contact points in ground, m.
    contact : ndarray of bool, shape (F, P)
    up : ndarray, shape (3,)
    height : float
        The polygon is drawn on the plane ``up . x = height``.

    Returns
    -------
    ndarray, shape (F, P, 3)
        The hull's vertices counter-clockwise about up, projected on the plane, then
        NaN rows (frames without contact are all NaN).
    """
    basis = _plane_basis(np.asarray(up, dtype=float))
    pts = _to_plane(points, basis)
    contact = np.asarray(contact, dtype=bool)
    F, P, _ = pts.shape
    vertex = contact.copy()
    for i in range(P):  # a point is a vertex unless it lies in the hull of the others
        others = contact.copy()
        others[:, i] = False
        inside = _inside_hull(pts[:, i], pts, others)
        # or it duplicates an earlier point
        dup = np.zeros(F, dtype=bool)
        for j in range(i):
            dup |= vertex[:, j] & (np.linalg.norm(pts[:, j] - pts[:, i], axis=-1) < 1e-12)
        vertex[:, i] &= ~inside & ~dup
    w = vertex[..., None].astype(float)
    count = np.maximum(vertex.sum(axis=1), 1)
    centre = (pts * w).sum(axis=1) / count[:, None]
    rel = pts - centre[:, None, :]
    angle = np.where(vertex, np.arctan2(rel[..., 1], rel[..., 0]), np.inf)
    order = np.argsort(angle, axis=1)
    sorted_pts = np.take_along_axis(pts, order[..., None], axis=1)
    keep = np.take_along_axis(vertex, order, axis=1)
    out = sorted_pts @ basis + height * np.asarray(up, dtype=float)
    out[~keep] = np.nan
    return out


@dataclass(frozen=True)
class StabilityResult:
    """The paper's stability value per frame.

    Attributes
    ----------
    s : ndarray, shape (F,)
        N m; zero where the ZMP is inside the support polygon.
    inside : ndarray of bool, shape (F,)
    distance : ndarray, shape (F,)
        Horizontal distance from the ZMP to the polygon, m (0 inside).
    nearest : ndarray, shape (F, 3)
        The polygon point nearest the ZMP, on the plane (the ZMP itself inside).
    gradient : ndarray, shape (F, 3)
        ds / d(ZMP), N (horizontal).
    in_contact : ndarray of bool, shape (F,)
        Whether any point is in contact; where not, there is no support: ``s`` is 0
        and ``inside`` is False.
    """

    s: np.ndarray
    inside: np.ndarray
    distance: np.ndarray
    nearest: np.ndarray
    gradient: np.ndarray
    in_contact: np.ndarray


def stability(
    zmp: np.ndarray,
    points: np.ndarray,
    contact: np.ndarray,
    vertical_force: np.ndarray,
    up: np.ndarray,
    *,
    smoothing: float = 0.0,
) -> StabilityResult:
    """The paper's stability value s (eq. 31): ``F_v d`` outside the support polygon.

    Parameters
    ----------
    zmp : ndarray, shape (F, 3)
        m, in ground.
    points : ndarray, shape (F, P, 3)
        Contact points, m.
    contact : ndarray of bool, shape (F, P)
    vertical_force : ndarray, shape (F,)
        ``F . up`` of the reaction, N (negative values count as 0).
    up : ndarray, shape (3,)
    smoothing : float
        m; see the module docstring.

    Returns
    -------
    StabilityResult
    """
    up = np.asarray(up, dtype=float)
    basis = _plane_basis(up)
    z3 = np.asarray(zmp, dtype=float)
    z = _to_plane(np.nan_to_num(z3), basis)
    pts = _to_plane(points, basis)
    contact = np.asarray(contact, dtype=bool) & np.all(np.isfinite(pts), axis=-1)
    any_contact = contact.any(axis=1) & np.all(np.isfinite(z3), axis=-1)
    inside = _inside_hull(z, pts, contact) & any_contact
    near2, dist = _nearest_on_hull(z, pts, contact)
    dist = np.where(inside | ~any_contact, 0.0, dist)
    near2 = np.where((inside | ~any_contact)[:, None], z, near2)
    fv = np.clip(np.nan_to_num(np.asarray(vertical_force, dtype=float)), 0.0, None)
    eps = float(smoothing)
    if eps > 0.0:
        root = np.sqrt(dist**2 + eps**2)
        s = fv * (root - eps)
        g2 = fv[:, None] * (z - near2) / root[:, None]
    else:
        s = fv * dist
        g2 = fv[:, None] * (z - near2) / np.where(dist > 0, dist, 1.0)[:, None]
    s = np.where(inside | ~any_contact, 0.0, s)
    g2 = np.where((inside | ~any_contact)[:, None], 0.0, g2)
    heights = np.nan_to_num(z3) @ up
    nearest = near2 @ basis + heights[:, None] * up
    return StabilityResult(s, inside, dist, nearest, g2 @ basis, any_contact)


def stability_integral(s: np.ndarray, times: np.ndarray) -> float:
    """``S = integral of s dt`` (the paper's eq. 32), trapezoidal rule, N m s."""
    return float(np.trapezoid(np.asarray(s, dtype=float), np.asarray(times, dtype=float)))
