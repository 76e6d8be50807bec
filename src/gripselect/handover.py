"""Hand-over: can the grasp that carried the part leave it clamped in the vise?

The thesis forbids a grip and a clamp that share a face (§5.2).  On real parts that
rule refuses far too much: a round shaft has one cylindrical face, so a grip across
its diameter and a clamp across it always "share" it, though pads and jaws may be
100 mm apart.  ``handover="geometry"`` (the default) judges the hand-over by what
really collides instead:

- the **patches**: a pad's contact patch and a jaw's contact patch must stay
  ``clearance`` apart on the part (default 5 mm), measured in 3-D between the patch
  polygons (exactly when they lie in one plane, else on a 0.5 mm sampling);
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

__all__ = ["HANDOVER_MODES", "HANDOVER_CLEARANCE", "Conflict", "conflict", "patch_distance", "faces_conflict"]

HANDOVER_MODES = ("geometry", "faces")
#: default least distance (mm) between a pad's and a jaw's contact patches on the part
HANDOVER_CLEARANCE = 5.0
#: sampling step (mm) of the patch distance when the patches lie in different planes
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


def faces_conflict(grip_faces, clamp_faces, clamp_id: int) -> Conflict | None:
    """The thesis' rule: a grip and a clamp that share a face interfere."""
    shared = set(grip_faces) & set(clamp_faces)
    if shared:
        return Conflict("faces", f"shares face {', '.join(sorted(shared))} with clamp #{clamp_id}")
    return None


def _patch_3d(poly, contact2part: np.ndarray, y: float) -> list[tuple[np.ndarray, object]]:
    """A patch polygon in contact (x, z) at contact y → [(points (k, 3) in the part, polygon)]."""
    import shapely

    out = []
    for g in getattr(poly, "geoms", [poly]):
        if g.is_empty or g.geom_type != "Polygon" or g.area <= 0:
            continue
        out.append(g)
    if not out:
        return []
    res = []
    for g in out:
        ring = shapely.segmentize(g, SAMPLE_MM)
        pts = [np.asarray(ring.exterior.coords)] + [np.asarray(r.coords) for r in ring.interiors]
        minx, miny, maxx, maxy = g.bounds
        nx = max(2, min(200, int(math.ceil((maxx - minx) / SAMPLE_MM)) + 1))
        ny = max(2, min(200, int(math.ceil((maxy - miny) / SAMPLE_MM)) + 1))
        gx, gy = np.meshgrid(np.linspace(minx, maxx, nx), np.linspace(miny, maxy, ny))
        inner = np.column_stack([gx.ravel(), gy.ravel()])
        inner = inner[shapely.contains_xy(g, inner[:, 0], inner[:, 1])]
        xy = np.vstack(pts + [inner])
        local = np.column_stack([xy[:, 0], np.full(len(xy), y), xy[:, 1]])
        res.append((transform_points(contact2part, local), g))
    return res


def _sides(patches, contact2part, width):
    """[(side sign, polygon list with 3-D samples)] for a candidate's two patches."""
    return [(sign, _patch_3d(p, contact2part, sign * width / 2)) for p, sign in zip(patches, (1.0, -1.0))
            if p is not None]


def patch_distance(grip_c2p: np.ndarray, grip_width: float, grip_patches, clamp_c2p: np.ndarray, clamp_width: float,
                   clamp_patches) -> float:
    """The least distance (mm) on the part between a grasp's pad patches and a clamp's
    jaw patches (each as shapely polygons in its candidate's contact (x, z), at contact
    y = ±width/2).  Patches in one plane are compared exactly in that plane; others on
    a SAMPLE_MM sampling, less the sampling's worst error, so the result never
    overstates the distance."""
    from scipy.spatial import cKDTree

    g2c = compose(invert(clamp_c2p), grip_c2p)  # grip contact → clamp contact
    best = math.inf
    g_sides = _sides(grip_patches, grip_c2p, grip_width)
    c_sides = _sides(clamp_patches, clamp_c2p, clamp_width)
    for gs, gpolys in g_sides:
        for cs, cpolys in c_sides:
            if not gpolys or not cpolys:
                continue
            # the grip patch plane in the clamp frame: its normal is the grip's y axis
            n = g2c[:3, 1]
            y_plane = float(g2c[1, 3] + gs * grip_width / 2 * g2c[1, 1])
            if abs(abs(n[1]) - 1) < 1e-9 and abs(y_plane - cs * clamp_width / 2) < 1e-6:
                import shapely

                for _, gp in gpolys:
                    pts = np.asarray(gp.exterior.coords)
                    local = np.column_stack([pts[:, 0], np.full(len(pts), gs * grip_width / 2), pts[:, 1]])
                    q = transform_points(g2c, local)
                    moved = shapely.Polygon(q[:, [0, 2]], [transform_points(g2c, np.column_stack(
                        [np.asarray(r.coords)[:, 0], np.full(len(r.coords), gs * grip_width / 2),
                         np.asarray(r.coords)[:, 1]]))[:, [0, 2]] for r in gp.interiors])
                    for _, cp in cpolys:
                        best = min(best, float(moved.distance(cp)))
                continue
            a = np.vstack([pts for pts, _ in gpolys])
            b = np.vstack([pts for pts, _ in cpolys])
            d, _ = cKDTree(b).query(a, k=1)
            best = min(best, max(0.0, float(d.min()) - SAMPLE_MM))
    return best


def conflict(grip_cand, grasp, clamp_cand, clamp, gripper, vise, clearance: float = HANDOVER_CLEARANCE) -> Conflict | None:
    """Why this grasp pose cannot hand the part over into this clamp pose, or None.

    grip_cand, clamp_cand : the candidates (contact frames, widths, ids).
    grasp : a :class:`gripselect.poses.GraspPose`; clamp : a :class:`gripselect.poses.ClampPose`.
    """
    d = patch_distance(np.asarray(grip_cand.contact2part), grip_cand.width, grasp.patches,
                       np.asarray(clamp_cand.contact2part), clamp_cand.width, clamp.patches)
    if d < clearance:
        return Conflict("patches", f"the pads come within {d:.1f} mm of the jaws' contact patches on the part "
                                   f"(the hand-over needs {clearance:g} mm)")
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
