"""Hand-over: can the grasp that carried the part leave it clamped in the vise?

The thesis forbids a grip and a clamp that share a face (§5.2).  On real parts that
rule refuses far too much: a round shaft has one cylindrical face, so a grip across
its diameter and a clamp across it always "share" it, though pads and jaws may be
100 mm apart.  ``handover="geometry"`` (the default) judges the hand-over by what
really collides instead:

- the **patches**: a pad's contact patch and a jaw's contact patch must stay
  ``clearance`` apart on the part (default 5 mm), measured in 3-D between the patch
  polygons (exactly when they lie in one plane; else from each one's boundary, sampled
  0.5 mm apart, to the other's exact polygon, less half a sample, with a test for
  patches that cut through each other);
- the **bodies**: the gripper's pads, fingers and palm must not intersect the vise's
  jaws, parallels or bed at the moment the vise closes (the gripper closed on the
  part), at release (the gripper open to its pre-grasp opening) and along the retreat
  (the open gripper swept back ``gripper.retreat`` along its approach axis).

``handover="faces"`` is the thesis' rule plus the bodies at the grasp (what
gripselect did before); ``--scoring seed`` uses it, so the thesis' cube trial is
unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .collision import approach_boxes, boxes_collide, gripper_boxes, vise_boxes
from .geometry import compose, invert, transform_points

__all__ = ["HANDOVER_MODES", "HANDOVER_CLEARANCE", "Conflict", "conflict", "patch_distance", "faces_conflict",
           "near_vertices", "patches_conflict"]

HANDOVER_MODES = ("geometry", "faces")
#: default least distance (mm) between a pad's and a jaw's contact patches on the part
HANDOVER_CLEARANCE = 5.0
#: sampling step (mm) of the patch boundaries when the patches lie in different planes
SAMPLE_MM = 0.5


@dataclass(frozen=True)
class Conflict:
    """Why a grasp pose and a clamp pose cannot hand over.

    kind : ``patches`` (too close on the part), ``bodies`` (gripper into the vise) or
        ``faces`` (the thesis' shared-face rule).
    message : what, measured.
    depth : for ``bodies``, how far (mm) the lowest gripper point is below the tops of
        the jaws plus the clearance (what would fix it), else 0.
    """

    kind: str
    message: str
    depth: float = 0.0
    #: False for a ``patches`` conflict measured only until it was known: the distance in
    #: the message is one the patches come within, not necessarily the least
    exact: bool = True


def faces_conflict(grip_faces, clamp_faces, clamp_id: int) -> Conflict | None:
    """The thesis' rule: a grip and a clamp that share a face interfere."""
    shared = set(grip_faces) & set(clamp_faces)
    if shared:
        return Conflict("faces", f"shares face {', '.join(sorted(shared))} with clamp #{clamp_id}")
    return None


def _polygons(patch) -> list:
    """The non-empty polygons of a patch geometry."""
    if patch is None:
        return []
    return [g for g in getattr(patch, "geoms", [patch]) if not g.is_empty and g.geom_type == "Polygon" and g.area > 0]


def _boundary(polys, contact2part: np.ndarray, y: float) -> np.ndarray:
    """Points SAMPLE_MM apart (at most) along the polygons' rings, in the part (k, 3)."""
    import shapely

    pts = []
    for g in polys:
        ring = shapely.segmentize(g, SAMPLE_MM)
        pts.extend([np.asarray(ring.exterior.coords)] + [np.asarray(r.coords) for r in ring.interiors])
    if not pts:
        return np.zeros((0, 3))
    xy = np.vstack(pts)
    return transform_points(contact2part, np.column_stack([xy[:, 0], np.full(len(xy), y), xy[:, 1]]))


def _to_polygons(points: np.ndarray, part2contact: np.ndarray, y: float, polys) -> float:
    """The least exact distance (mm) from part-frame points to polygons lying in a
    contact frame's plane at contact y (``part2contact``: the part → contact frame): the
    height over the plane and the in-plane distance to the polygon, together."""
    if len(points) == 0 or not polys:
        return math.inf
    q = transform_points(part2contact, points)
    h = q[:, 1] - y
    return min(float(np.sqrt(h * h + _plane_distance(q[:, 0], q[:, 2], g) ** 2).min()) for g in polys)


def _plane_distance(x: np.ndarray, z: np.ndarray, poly) -> np.ndarray:
    """Distances (mm) in a plane from points (x, z) to a polygon (or multipolygon): 0 on
    or in it, else to its nearest edge.  What ``shapely.distance`` gives, on arrays: no
    point object per sample (the hand-over measures every grasp pose against every
    clamp pose)."""
    import shapely

    rings = [np.asarray(r.coords, dtype=float)
             for g in getattr(poly, "geoms", [poly]) for r in (g.exterior, *g.interiors)]
    a = np.vstack([r[:-1] for r in rings])
    ab = np.vstack([r[1:] for r in rings]) - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    px, pz = x[:, None] - a[None, :, 0], z[:, None] - a[None, :, 1]
    t = np.clip((px * ab[:, 0] + pz * ab[:, 1]) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    dx, dz = px - t * ab[:, 0], pz - t * ab[:, 1]
    d = np.sqrt((dx * dx + dz * dz).min(axis=1))
    d[shapely.intersects_xy(poly, x, z)] = 0.0
    return d


def _cross(gpolys, gy: float, cpolys, cy: float, g2c: np.ndarray, bounds) -> bool:
    """Whether grip polygons (grip contact (x, z) at y = gy) and clamp polygons (clamp
    contact (x, z) at y = cy), in two planes that are not parallel, cut through each
    other: both meet the planes' common line at a common point.  ``bounds``: the grip
    polygons' (x, z) bounds."""
    import shapely

    # the clamp-frame height over the clamp plane, for grip-plane points (x, z): affine
    a, b = float(g2c[1, 0]), float(g2c[1, 2])
    c = float(g2c[1, 1] * gy + g2c[1, 3]) - cy
    if math.hypot(a, b) < 1e-12:
        return False
    x0, z0, x1, z1 = bounds
    r = math.hypot(x1 - x0, z1 - z0) + 1.0
    # a line that misses the grip polygons' box (by more than float noise) meets none
    # of them: no overlay needed
    slack = CROSS_SLACK * (r + abs(c))
    if _off_line((a, b, c), ((x0, z0), (x1, z0), (x1, z1), (x0, z1)), slack):
        return False
    mx, mz = (x0 + x1) / 2, (z0 + z1) / 2
    # the line a x + b z + c = 0, through the point nearest the box centre
    t = -(a * mx + b * mz + c) / (a * a + b * b)
    px, pz = mx + a * t, mz + b * t
    dx, dz = -b / math.hypot(a, b), a / math.hypot(a, b)
    ends = ((px - r * dx, pz - r * dz), (px + r * dx, pz + r * dz))
    # the same line in the clamp plane: the grip polygons' pieces on it move onto it, so
    # if it misses every clamp polygon's box, no piece can meet one
    (u0, w0), (u1, w1) = transform_points(g2c, np.array([[e[0], gy, e[1]] for e in ends]))[:, [0, 2]].tolist()
    clamp_line = (w1 - w0, u0 - u1, u1 * w0 - u0 * w1)  # through (u0, w0) and (u1, w1)
    scale = math.hypot(clamp_line[0], clamp_line[1])
    if scale > 0 and all(_off_line(clamp_line, ((q[0], q[1]), (q[2], q[1]), (q[2], q[3]), (q[0], q[3])),
                                   CROSS_SLACK * scale * (2 * r + abs(u0) + abs(w0)))
                         for q in (cp.bounds for cp in cpolys)):
        return False
    line = shapely.LineString(ends)
    for gp in gpolys:
        seg = gp.intersection(line)
        if seg.is_empty:
            continue
        for g in getattr(seg, "geoms", [seg]):
            xy = np.asarray(g.coords)
            if len(xy) == 0:
                continue
            q = transform_points(g2c, np.column_stack([xy[:, 0], np.full(len(xy), gy), xy[:, 1]]))[:, [0, 2]]
            moved = shapely.LineString(q) if len(q) > 1 else shapely.Point(q[0])
            if any(moved.intersects(cp) for cp in cpolys):
                return True
    return False


#: the relative margin by which _cross counts a line as missing a box (far above float
#: noise: a line that grazes a box is left to the overlay)
CROSS_SLACK = 1e-9


def _off_line(line, corners, slack: float) -> bool:
    """True if every corner lies on the same side of the line (a x + b z + c = 0) by
    more than ``slack`` (in the line's units): the line misses their box."""
    a, b, c = line
    vals = [a * x + b * z + c for x, z in corners]
    return min(vals) > slack or max(vals) < -slack


def _gap(a, b) -> float:
    """The distance (mm) between two axis-aligned boxes (low, high: 3 floats each), 0
    when they meet (on Python floats: it runs per pose pair)."""
    total = 0.0
    for lo_a, hi_a, lo_b, hi_b in zip(a[0], a[1], b[0], b[1]):
        d = max(0.0, lo_a - hi_b, lo_b - hi_a)
        total += d * d
    return math.sqrt(total)


class _Sides(list):
    """Per contact side of a grasp or clamp: (contact y, its polygons, a thunk giving
    their boundary samples in the part, their bounding box in the part or None, their
    (x, z) bounds or None); with ``box``, the box of all sides (or None), and
    ``inverse``, the part → contact frame."""

    box: tuple | None
    inverse: np.ndarray
    #: every polygon vertex of every side, in the part (k, 3): points of the patches
    vertices: np.ndarray


def _sides(c2p: np.ndarray, width: float, patches, memo_on=None) -> _Sides:
    """The sides of a grasp or clamp (see :class:`_Sides`).  ``memo_on`` (a pose): kept
    on it, since the selection measures each pose against many others."""
    import shapely

    memo = None
    if memo_on is not None:
        memo = memo_on.__dict__.setdefault("_handover_sides", {})
        key = (id(c2p), float(width))
        if key in memo and memo[key][0] is c2p:
            return memo[key][1]
    out = _Sides()
    for patch, sign in zip(patches, (1.0, -1.0)):
        y, polys = sign * width / 2, _polygons(patch)
        cache: list = []

        def boundary(polys=polys, y=y, cache=cache):
            if not cache:
                cache.append(_boundary(polys, c2p, y))
            return cache[0]

        box = bounds = None
        if polys:
            bounds = shapely.union_all(polys).bounds if len(polys) > 1 else polys[0].bounds
            x0, z0, x1, z1 = bounds
            corners = transform_points(np.asarray(c2p, dtype=float),
                                       np.array([[x, y, z] for x in (x0, x1) for z in (z0, z1)]))
            box = (tuple(corners.min(axis=0).tolist()), tuple(corners.max(axis=0).tolist()))
        out.append((y, polys, boundary, box, bounds))
    boxes = [side[3] for side in out if side[3] is not None]
    # (tuples of floats: _gap runs on every pose pair, and reads them faster than arrays)
    out.box = (tuple(min(v) for v in zip(*(b[0] for b in boxes))),
               tuple(max(v) for v in zip(*(b[1] for b in boxes)))) if boxes else None
    out.inverse = invert(np.asarray(c2p, dtype=float))
    corners = [np.column_stack([xy[:, 0], np.full(len(xy), y), xy[:, 1]])
               for y, polys, _, _, _ in out for xy in (shapely.get_coordinates(g) for g in polys) if len(xy)]
    out.vertices = transform_points(np.asarray(c2p, dtype=float), np.vstack(corners)) if corners else np.zeros((0, 3))
    if memo is not None:
        memo[key] = (c2p, out)
    return out


def patch_distance(grip_c2p: np.ndarray, grip_width: float, grip_patches, clamp_c2p: np.ndarray, clamp_width: float,
                   clamp_patches, at_least: float | None = None, *, grip_pose=None, clamp_pose=None,
                   below: float | None = None) -> float:
    """The least distance (mm) on the part between a grasp's pad patches and a clamp's
    jaw patches (each as shapely polygons in its candidate's contact (x, z), at contact
    y = ±width/2).  Patches in one plane are compared exactly in that plane.  Otherwise
    the grasp's patches are sampled SAMPLE_MM apart (boundary and inside) and each
    sample's exact distance to the jaw's patch is taken (its height over the jaw's plane
    and its in-plane distance to the polygon); the least, less SAMPLE_MM (more than the
    sampling can miss), so the result never overstates the distance.

    ``at_least`` (mm): the caller only needs to know whether the distance is below it;
    when the patches' bounding boxes are already that far apart, that lower bound is
    returned without sampling.  ``below`` (mm): the caller only needs to know whether
    the distance is below this; the nearest two vertices of the patches, when nearer
    (an upper bound: they are points of the patches), or else the first pair of sides
    that comes nearer, ends the measure, and that distance (not necessarily the least)
    is returned.
    ``grip_pose`` / ``clamp_pose``: the poses the patches belong to, on which their
    boundary samples are kept for the next call."""
    import shapely

    grips = _sides(grip_c2p, grip_width, grip_patches, grip_pose)
    clamps = _sides(clamp_c2p, clamp_width, clamp_patches, clamp_pose)
    if at_least is not None:
        # the gap between the two sets' bounding boxes (kept per pose)
        if grips.box is None or clamps.box is None:
            return math.inf
        bound = _gap(grips.box, clamps.box)
        if bound >= at_least:
            return bound

    if below is not None and len(grips.vertices) and len(clamps.vertices):
        # the nearest two vertices (points of the patches) bound the least distance from
        # above: nearer than the caller's ``below``, that settles it without measuring
        nearest = float(np.sqrt(_nearest_squared(grips.vertices, clamps.vertices).min()))
        if nearest < below:
            return nearest
    g2c = compose(clamps.inverse, grip_c2p)  # grip contact → clamp contact
    best = math.inf
    # the pairs of sides nearest first (by their bounding boxes), so that the best
    # distance shrinks early and the farther pairs are skipped
    pairs = []
    for gy, gpolys, gbound, gbox, gxz in grips:
        for cy, cpolys, cbound, cbox, _ in clamps:
            if gpolys and cpolys:
                pairs.append((_gap(gbox, cbox), len(pairs), (gy, gpolys, gbound, gxz), (cy, cpolys, cbound)))
    pairs.sort(key=lambda t: t[:2])
    for box_gap, _, (gy, gpolys, gbound, gxz), (cy, cpolys, cbound) in pairs:
        # these two sides' bounding boxes are too far apart for them to give less than
        # the best so far (even less the sampling's allowance): skip them
        if best <= 0.0 or (below is not None and best < below):
            break  # they touch (no pair can come nearer), or near enough for the caller
        if box_gap - SAMPLE_MM / 2 >= best:
            continue
        # the grip patch plane in the clamp frame: its normal is the grip's y axis
        n = g2c[:3, 1]
        y_plane = float(g2c[1, 3] + gy * g2c[1, 1])
        if abs(abs(n[1]) - 1) < 1e-9 and abs(y_plane - cy) < 1e-6:
            for gp in gpolys:  # one plane: exact, in it
                def moved(coords):
                    c = np.asarray(coords)
                    return transform_points(g2c, np.column_stack([c[:, 0], np.full(len(c), gy), c[:, 1]]))[:, [0, 2]]

                poly = shapely.Polygon(moved(gp.exterior.coords), [moved(r.coords) for r in gp.interiors])
                for cp in cpolys:
                    best = min(best, float(poly.distance(cp)))
            continue
        # two planes: the least distance between two plane regions that do not meet is
        # reached at a boundary point of one of them, so each one's boundary samples
        # against the other's exact polygons (less the boundary sampling's error)
        if _cross(gpolys, gy, cpolys, cy, g2c, gxz):
            return 0.0
        d = _to_polygons(gbound(), clamps.inverse, cy, cpolys)
        # the other way round only when it can still matter: not when these samples
        # already touch, nor when the caller's ``below`` is already met
        near = min(best, max(0.0, d - SAMPLE_MM / 2))
        if near > 0.0 and (below is None or near >= below):
            d = min(d, _to_polygons(cbound(), grips.inverse, gy, gpolys))
        best = min(best, max(0.0, d - SAMPLE_MM / 2))
    return best


def _nearest_squared(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """For each point of ``a`` (n, 3), its least squared distance to the points of ``b``."""
    gap = a[:, None, :] - b[None, :, :]
    return np.einsum("ijk,ijk->ij", gap, gap).min(axis=1)


def patches_conflict(d: float, clearance: float, exact: bool) -> Conflict:
    """The conflict of patches that come within ``d`` mm of each other, under the
    hand-over's ``clearance``."""
    return Conflict("patches", f"the pads come within {d:.1f} mm of the jaws' contact patches on the part "
                               f"(the hand-over needs {clearance:g} mm)", exact=exact or d <= 0.0)


def near_vertices(grip_cand, grasps, clamp_cand, clamp, clearance: float = HANDOVER_CLEARANCE) -> list[float | None]:
    """For each of several grasp poses of one candidate against one clamp pose: the
    distance of their patches' nearest two vertices when it settles a ``patches``
    conflict (what :func:`conflict` with ``exact=False`` finds and reports), else None.

    :func:`patch_distance` settles such a pair from its bounding boxes (nearer than the
    clearance) and its nearest vertices (nearer still); here the vertices of every
    grasp pose are measured against the clamp pose's in one array, as a clamp pose is
    tested against every grasp pose of a candidate (a part with no hand-over has all
    of its pairs measured)."""
    clamps = _sides(np.asarray(clamp_cand.contact2part), clamp_cand.width, clamp.patches, clamp)
    out: list[float | None] = [None] * len(grasps)
    if clamps.box is None or not len(clamps.vertices):
        return out
    sides = [_sides(np.asarray(grip_cand.contact2part), grip_cand.width, g.patches, g) for g in grasps]
    live = [k for k, s in enumerate(sides) if s.box is not None and len(s.vertices) and _gap(s.box, clamps.box) < clearance]
    # the grasp poses in groups whose vertex pairs stay under NEAR_VERTICES_PAIRS (curved
    # patches have hundreds of vertices: one array for all would cost memory, not time)
    m = len(clamps.vertices)
    group: list[int] = []
    size = 0
    for n, k in enumerate(live):
        group.append(k)
        size += len(sides[k].vertices) * m
        if n + 1 < len(live) and size + len(sides[live[n + 1]].vertices) * m <= NEAR_VERTICES_PAIRS:
            continue
        nearest = np.sqrt(_nearest_squared(np.vstack([sides[g].vertices for g in group]), clamps.vertices))
        starts = np.cumsum([0] + [len(sides[g].vertices) for g in group[:-1]])
        for g, d in zip(group, np.minimum.reduceat(nearest, starts)):
            if d < clearance:
                out[g] = float(d)
        group, size = [], 0
    return out


#: the most vertex pairs near_vertices measures in one array (3 floats each)
NEAR_VERTICES_PAIRS = 50_000


def conflict(grip_cand, grasp, clamp_cand, clamp, gripper, vise, clearance: float = HANDOVER_CLEARANCE,
             exact: bool = True) -> Conflict | None:
    """Why this grasp pose cannot hand the part over into this clamp pose, or None.

    grip_cand, clamp_cand : the candidates (contact frames, widths, ids).
    grasp : a :class:`gripselect.poses.GraspPose`; clamp : a :class:`gripselect.poses.ClampPose`.
    exact : False when only whether they conflict matters: a ``patches`` conflict is
        then measured only until the patches are known to be too close (its message
        gives a distance they come within, and ``exact`` is False).
    """
    d = patch_distance(np.asarray(grip_cand.contact2part), grip_cand.width, grasp.patches,
                       np.asarray(clamp_cand.contact2part), clamp_cand.width, clamp.patches, at_least=clearance,
                       grip_pose=grasp, clamp_pose=clamp, below=None if exact else clearance)
    if d < clearance:
        return patches_conflict(d, clearance, exact)
    jaws = vise_boxes(vise, clamp_cand.width)
    v2p = clamp.vise2part
    stages = (
        ("when the vise closes", gripper_boxes(gripper, grip_cand.width)),
        ("at release", gripper_boxes(gripper, grasp.pre_opening)),
        ("along the retreat", approach_boxes(gripper, grasp.pre_opening, gripper.retreat)),
    )
    for when, boxes in stages:
        hits = boxes_collide(boxes, grasp.gripper2part, jaws, v2p)
        if hits:
            body, part_of_vise = hits[0]
            return Conflict("bodies", f"{when} the gripper's {body.replace('-approach', '')} hits the vise's "
                                      f"{part_of_vise}", depth=below_jaw_tops(grasp, clamp, gripper, vise))
    return None


def below_jaw_tops(grasp, clamp, gripper, vise) -> float:
    """How far (mm) the lowest point of the gripper (closed, open, or moved back along
    the retreat) is below the tops of the jaws, in the vise (0 when above)."""
    from .collision import lowest_z

    g2v = compose(clamp.part2vise, np.asarray(grasp.gripper2part))
    low = math.inf
    for boxes, dz in ((gripper_boxes(gripper, grasp.opening), 0.0), (gripper_boxes(gripper, grasp.pre_opening), 0.0),
                      (gripper_boxes(gripper, grasp.pre_opening), -gripper.retreat)):
        shift = np.eye(4)
        shift[2, 3] = dz
        f = compose(g2v, shift)
        low = min(low, min(lowest_z(b, f) for b in boxes))
    return max(0.0, vise.grip_band - low)
