"""Concrete grasp and clamp poses for a candidate, with their geometric checks.

Grasps (gripper frame: origin between the pads, z = approach, y = closing):

- approach directions are perpendicular to the closing axis, every
  ``GraspOptions.approach_step_deg`` (15° by default), leaving out those that come
  from below the table;
- for each direction the pad centre is placed in the candidate's contact plane: the
  point nearest the part's centre of mass (projected) where the whole pad lies on
  both faces and every gripper box clears the table by ``table_clearance``; where no
  such point exists (a face smaller than the pad, a part lower than the pad is tall)
  the pad overhangs the face: it slides until the fingertips clear the table and the
  contact that remains is judged by force: ``small_contact`` when a patch is narrower
  than ``Gripper.min_contact_width`` across its narrow side, or cannot carry the
  gripper's least force within ``Gripper.max_pressure`` (see :func:`contact_width`,
  :func:`pad_force`); the force commanded is at most the pressure limit times the
  patch area, and the mechanics judge whether that holds (``slips``);
- then the fingers and palm are checked against the part along the approach, while
  closing and at the grasp (``collision_part``, ``finger_does_not_fit``) and against
  the table (``collision_table``).

Clamps (vise frame: origin on the floor midway between the jaws, z up, y = closing):
the part stands on a face perpendicular to the closing axis that lies on its extreme
plane; the jaws cover the band above the floor; the clamp depth, the floor, exposed
entities and jaw/part collisions are checked.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .collision import Box, PreparedBoxes, Scene, approach_boxes, closing_boxes, gripper_boxes, lowest_z, vise_boxes
from .devices import Gripper, Vise
from .extract import Candidate, _polygonal
from .geometry import compose, frame, invert, pose_dict, readonly, transform_points
from .part import Part
from .tolerances import DEFAULT_TOLERANCES, Tolerances, significant
from .world import Placement

__all__ = ["GraspOptions", "GraspPose", "ClampPose", "PoseTrial", "Load", "grasp_poses", "clamp_poses", "pad_polygon",
           "faces_without_room", "pose_quality", "clamp_quality", "QUALITY_WEIGHTS", "CLAMP_WEIGHTS", "Floor",
           "contact_width", "pad_force", "pad_regions"]


@dataclass(frozen=True)
class GraspOptions:
    """How grasp poses are generated and checked (lengths mm, angles deg).

    approach_step_deg : spacing of the approach directions about the closing axis.
    table_clearance : the least height of any gripper box above the table.
    contact_gap : the pads are checked against the part this far open, so that their
        touching the contact faces does not count as a collision.
    approach_clearance : the fingers open this much wider than the part on each side
        before approaching (limited by the maximum opening).
    max_poses : feasible poses kept per candidate, best first.
    """

    approach_step_deg: float = 15.0
    table_clearance: float = 2.0
    contact_gap: float = 0.05
    approach_clearance: float = 5.0
    max_poses: int = 8

    def __post_init__(self):
        from .arguments import number
        from .errors import UsageError

        number("approach_step_deg (--approach-step)", self.approach_step_deg, low=0.0, high=180.0, unit="deg",
               allow_none=False, low_open=True)
        number("table_clearance (--table-clearance)", self.table_clearance, low=0.0, high=1000.0, unit="mm",
               allow_none=False)
        number("contact_gap", self.contact_gap, low=0.0, high=10.0, unit="mm", allow_none=False)
        number("approach_clearance", self.approach_clearance, low=0.0, high=1000.0, unit="mm", allow_none=False)
        if isinstance(self.max_poses, bool) or not isinstance(self.max_poses, int) or self.max_poses < 1:
            raise UsageError(f"max_poses: expected a whole number at least 1, found {self.max_poses!r}")


@dataclass(frozen=True, eq=False)
class GraspPose:
    """A concrete grasp.  Frames are 4×4 (mm); ``*2world`` only when the pose on the
    table is known.

    approach_deg : angle of the approach direction about the closing axis: from
        straight down (0°) when the part's pose on the table is known, else from the
        candidate's contact-frame x axis.
    opening : the width to close to (mm), the candidate's width.
    pre_opening : how far to open before approaching (mm).
    contact : (fraction of pad 1 on its face, fraction of pad 2), 0…1.
    patches : the two contact patches as shapely polygons in the candidate's contact
        (x, z) coordinates (mm), for the mechanics.
    clearance : height of the lowest gripper point above the table (mm), or None.
    offset : distance from the pad centre to the centre of mass's projection (mm).
    """

    candidate: int
    approach_deg: float
    gripper2part: np.ndarray
    pregrasp2part: np.ndarray
    opening: float
    pre_opening: float
    contact: tuple[float, float]
    patches: tuple[object, object]
    pad_center: tuple[float, float]
    offset: float
    clearance: float | None
    gripper2world: np.ndarray | None = None
    pregrasp2world: np.ndarray | None = None
    approach_world: np.ndarray | None = None
    quality: float = 0.0
    details: dict = field(default_factory=dict)
    holding: object = None

    def to_dict(self) -> dict:
        out = {
            "approach_deg": round(self.approach_deg, 6),
            "opening_mm": round(self.opening, 6),
            "pre_opening_mm": round(self.pre_opening, 6),
            "contact_fraction": [round(float(x), 6) for x in self.contact],
            "contact_span": [round(float(x), 6) for x in self.details.get("span", (0.0, 0.0))],
            "contact_area_mm2": [round(float(p.area), 6) for p in self.patches],
            "pad_offset_mm": round(self.offset, 6),
            "table_clearance_mm": None if self.clearance is None else round(self.clearance, 6),
            "quality": round(self.quality, 6),
            "gripper2part": pose_dict(self.gripper2part),
            "pregrasp2part": pose_dict(self.pregrasp2part),
        }
        if self.gripper2world is not None:
            out["gripper2world"] = pose_dict(self.gripper2world)
            out["pregrasp2world"] = pose_dict(self.pregrasp2world)
            out["approach_world"] = [round(float(x), 6) for x in self.approach_world]
        if self.details:
            out.update({k: v for k, v in self.details.items() if k != "span"})
        return out


@dataclass(frozen=True, eq=False)
class ClampPose:
    """A concrete clamp: the part standing in the vise.

    part2vise : (4, 4) frame (mm).  support : the faces on the floor.
    depth : how far the jaws cover the contact faces vertically (mm, the lesser side).
    contact_area : (jaw 1, jaw 2) contact areas (mm²).
    """

    candidate: int
    part2vise: np.ndarray
    support: tuple[str, ...]
    depth: float
    contact_area: tuple[float, float]
    patches: tuple[object, object]
    quality: float = 0.0
    terms: dict = field(default_factory=dict)

    @property
    def vise2part(self) -> np.ndarray:
        return invert(self.part2vise)

    def to_dict(self) -> dict:
        return {
            "support_faces": list(self.support),
            "clamp_depth_mm": round(self.depth, 6),
            "contact_area_mm2": [round(float(a), 6) for a in self.contact_area],
            "quality": round(self.quality, 6),
            "quality_terms": {k: round(v, 6) for k, v in self.terms.items()},
            "part2vise": pose_dict(self.part2vise),
        }


@dataclass(frozen=True)
class PoseTrial:
    """One pose tried: the approach angle (or support) and the failures found."""

    label: str
    failures: tuple[tuple[str, str], ...]


# -- 2-D helpers ------------------------------------------------------------------------------------


def pad_polygon(center, x_dir, z_dir, width: float, height: float):
    """The pad rectangle in contact (x, z) coordinates: ``width`` along the gripper x
    direction ``x_dir`` (2,), ``height`` along the approach direction ``z_dir`` (2,)."""
    from shapely.geometry import Polygon

    c = np.asarray(center, dtype=float)
    a = np.asarray(x_dir) * width / 2
    b = np.asarray(z_dir) * height / 2
    return Polygon([c - a - b, c + a - b, c + a + b, c - a + b])


def _edges(geom) -> list[np.ndarray]:
    out = []
    for g in getattr(geom, "geoms", [geom]):
        if g.is_empty or g.geom_type != "Polygon":
            continue
        for ring in [g.exterior, *g.interiors]:
            xy = np.asarray(ring.coords)
            out.extend(np.stack([xy[:-1], xy[1:]], axis=1))
    return out


def _boundary_sweep(geom, kernel: np.ndarray):
    """The union over the boundary edges of ``geom`` of (edge ⊕ kernel), kernel convex (k, 2)."""
    import shapely

    edges = _edges(geom)
    if not edges:
        return shapely.Polygon()
    e = np.asarray(edges)  # (n, 2, 2)
    pts = (e[:, :, None, :] + kernel[None, None, :, :]).reshape(len(e), -1, 2)
    hulls = shapely.convex_hull(shapely.multipoints(pts))
    return shapely.union_all(hulls)


def erode(geom, kernel: np.ndarray):
    """{p : p + K ⊂ geom} for a centrally symmetric convex kernel K given by its corners."""
    if geom.is_empty:
        return geom
    return geom.difference(_boundary_sweep(geom, kernel))


def dilate(geom, kernel: np.ndarray):
    """geom ⊕ K for a convex kernel K given by its corners."""
    import shapely

    if geom.is_empty:
        return geom
    return shapely.union_all([geom, _boundary_sweep(geom, kernel)])


# -- grasps -----------------------------------------------------------------------------------------


def _halfplane(normal2: np.ndarray, offset: float, bound: float):
    """{p : normal2·p ≥ offset} clipped to a square of half-size ``bound``: a polygon."""
    from shapely.geometry import Polygon, box

    n = np.asarray(normal2, dtype=float)
    nn = float(np.linalg.norm(n))
    square = box(-bound, -bound, bound, bound)
    if nn < 1e-12:
        return square if offset <= 0 else Polygon()
    n = n / nn
    off = offset / nn
    t = np.array([-n[1], n[0]])
    p0 = n * off
    big = 4 * bound
    poly = Polygon([p0 - t * big, p0 + t * big, p0 + t * big + n * big, p0 - t * big + n * big])
    return square.intersection(poly)


@dataclass(frozen=True, eq=False)
class _Contacts:
    """A pad's contacts as a grasp's judge measures them (see grasp_poses' contacts):
    the pad, its patch on each face, the patches that carry the squeeze and their
    widths (mm), which of the gripper's prepared boxes come near the part (one mask per
    box set; None when not measured) and the gripper frame in the part (or None)."""

    pad: object
    patch_a: object
    patch_b: object
    carrying: tuple
    widths: tuple[float, float]
    near: list
    g2p: np.ndarray | None


@dataclass(frozen=True)
class Load:
    """What the grasp must hold: the part's mass (kg) and a handling acceleration (m/s²)
    in the worst direction, on top of gravity along -up (``up`` None: unknown)."""

    mass: float
    acceleration: float
    up: np.ndarray | None


def grasp_poses(
    part: Part,
    cand: Candidate,
    gripper: Gripper,
    placement: Placement | None,
    scene: Scene | None,
    ray,
    options: GraspOptions = GraspOptions(),
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    load: Load | None = None,
    floors: Sequence["Floor"] = (),
    refine: bool = True,
    report: dict | None = None,
    resume: dict | None = None,
) -> tuple[list[GraspPose], list[PoseTrial]]:
    """Feasible grasp poses for a candidate (best first) and every pose tried.

    ``refine``: with no feasible approach at the coarse step, try the directions
    REFINE_STEP_DEG apart around each near miss (an approach whose pad found a place and
    failed only by a collision).  The planner first poses without it and refines only
    when nothing is selected.  ``report`` (a dict) receives ``near_misses`` (how many
    approaches were near misses) and ``refined`` (how many refined directions were
    tried), and, when the coarse step found nothing and was not refined, ``resume``:
    the state to refine from later.  ``resume`` (such a report's) continues that
    search with the refinement alone, as if it had run at once: the coarse trials, the
    near misses and the slides' budget are taken over, not posed again.

    With a ``load`` each pose is also judged by the mechanics (``slips`` when the
    patches cannot hold it) and ranked by :func:`pose_quality`.

    ``floors``: more planes every gripper box must stay above, besides the table (e.g.
    the tops of the vise jaws at the hand-over, see :class:`Floor`); the pad placement
    solves against all of them at once, each being a half-plane of pad centres."""
    c2p = np.asarray(cand.contact2part)
    overlap = cand.overlap
    if cand.face_regions[0] is None or overlap.is_empty:
        return [], [PoseTrial("all", (("small_contact", "the faces do not face each other"),))]
    # a face with too little free space in front of it everywhere (a slot narrower than
    # the finger): no approach can fit, so say so once instead of posing every approach.
    # First of all, and from the face's room kept on the ray caster: on a part whose
    # walls stand a slot apart (a plate of bosses) most pairs end here, each for the
    # price of a lookup
    needed = gripper.pad_thickness + gripper.finger_thickness + options.contact_gap
    fields: dict = {}
    for side in (0, 1):
        most = _room(cand, side, gripper, ray, tolerances, fields)
        if most is not None and most < needed:
            return [], [PoseTrial("all", (("finger_does_not_fit", f"finger {side + 1} needs {needed:.2f} mm in front of "
                                                                  f"face {cand.faces[side]} but has at most "
                                                                  f"{most:.2f} mm anywhere on it "
                                                                  "(a slot or pocket)"),))]
    access = _access_field(part, cand, gripper, ray, tolerances, fields)
    # each contact face with the faces coplanar with it, facing the same way (a hub
    # split by a groove, a face broken by a slot): a pad across them touches them all
    region_a, region_b, joined, regions_by_face = pad_regions(part, cand, gripper, tolerances)
    width = cand.width
    pre_opening = min(gripper.max_opening, width + 2 * options.approach_clearance)
    gap = options.contact_gap
    # the part's centre of mass in contact (x, z) coordinates
    com_local = transform_points(invert(c2p), part.centroid[None])[0]
    target = np.array([com_local[0], com_local[2]])
    bound = 4 * (float(np.ptp(part.vertices, axis=0).max()) + gripper.finger_length + gripper.pad_height + gripper.pad_width)
    pad_area = gripper.pad_width * gripper.pad_height
    lines = cand.meta.get("line", (False, False))
    overlap_pts = _boundary_points(overlap)
    # the search for a pad position works on regions simplified to 0.05 mm (a hole's
    # 120-gon becomes a ~20-gon); the chosen pad is then cut from the exact regions
    coarse_overlap = overlap.simplify(SEARCH_SIMPLIFY_MM)
    coarse_a = region_a.simplify(SEARCH_SIMPLIFY_MM)
    coarse_b = coarse_a if region_b is region_a else region_b.simplify(SEARCH_SIMPLIFY_MM)

    c2w = None
    if placement is not None:
        c2w = compose(placement.part2world, c2p)
    poses: list[GraspPose] = []
    trials: list[PoseTrial] = []
    step = options.approach_step_deg
    n_dirs = max(1, int(round(360.0 / step)))
    # approach angles are counted from "straight down" when the pose on the table is
    # known (so the sampling turns with the part), else from the contact frame's x axis
    phi0 = 0.0
    if c2w is not None:
        up = np.linalg.inv(c2w[:3, :3]) @ np.array([0.0, 0.0, 1.0])
        if math.hypot(up[0], up[2]) > 1e-9:
            phi0 = math.atan2(-up[2], -up[0])
    half_w, half_h = gripper.pad_width / 2, gripper.pad_height / 2
    budget = [RELOCATE_BUDGET]  # pad positions the slides around features may still judge
    device_boxes: list = []  # the gripper's boxes closed, along the approach and closing (PreparedBoxes)

    def boxes_prepared() -> list:
        """The gripper's boxes closed, along the approach and closing, prepared once for
        every pad position of the candidate (:class:`PreparedBoxes`)."""
        if not device_boxes:
            device_boxes.extend(PreparedBoxes(b) for b in (
                gripper_boxes(gripper, width + 2 * gap), approach_boxes(gripper, pre_opening, gripper.approach),
                closing_boxes(gripper, pre_opening, width + 2 * gap)))
        return device_boxes

    def grasp_frame(rot: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The gripper frame in the part for an approach's rotation and a pad centre p."""
        g2c = np.eye(4)
        g2c[:3, :3] = rot
        g2c[:3, 3] = [p[0], 0.0, p[1]]
        return compose(c2p, g2c)

    def contacts(items, pads=None, frames=None) -> list["_Contacts"]:
        """For pads at many positions ((x2, z2, p) each: an approach's pad axes and the
        pad centre), each pad's patch on each face, the patches that carry the squeeze
        and their widths, all pads in one array (see :func:`_patches`); with ``frames``
        (the gripper frames in the part), also which of the gripper's boxes come near
        the part there.  ``pads``: the pad polygons, when already made."""
        import shapely

        if not len(items):
            return []
        if pads is None:
            rings = []
            for x2, z2, p in items:
                a, b = x2 * gripper.pad_width / 2, z2 * gripper.pad_height / 2  # as pad_polygon
                rings.append([p - a - b, p + a - b, p + a + b, p - a + b])
            pads = shapely.polygons(np.array(rings, dtype=float))
        pads = np.asarray(pads, dtype=object)
        # the pad on each face (see _patches: the pad itself when wholly on the face, else
        # the overlay, on the grid; polygons only, as an overlay can leave stray lines)
        grid = tolerances.linear_mm * 1e-3
        gridded: dict = {}

        def on_grid(idx):
            todo = [int(i) for i in idx if int(i) not in gridded]
            if todo:
                gridded.update(zip(todo, _on_grid(pads[todo], grid)))
            return [gridded[int(i)] for i in idx]

        patch_a = _patches(pads, region_a, grid, on_grid)
        patch_b = patch_a if region_b is region_a else _patches(pads, region_b, grid, on_grid)
        # the squeeze passes where the two patches face each other: on two flat faces the
        # pads' pressure resultants must line up, so the width and the force that count are
        # those of the patches' common part (a line contact is judged on its own patch)
        if not lines[0] and not lines[1]:
            common = list(patch_a)
            apart = [i for i, (a, b) in enumerate(zip(patch_a, patch_b)) if a is not b]
            if apart:
                for i, g in zip(apart, _overlays(np.asarray([patch_a[i] for i in apart], dtype=object),
                                                 np.asarray([patch_b[i] for i in apart], dtype=object), grid)):
                    common[i] = g
            carrying = [(g, g) for g in common]
        else:
            carrying = list(zip(patch_a, patch_b))
        first = _contact_widths([c[0] for c in carrying], lines[0])
        second = first.copy()
        other = [i for i, c in enumerate(carrying) if not (c[1] is c[0] and lines[1] == lines[0])]
        if other:
            second[other] = _contact_widths([carrying[i][1] for i in other], lines[1])
        near = [None] * len(pads)
        if frames is not None and scene is not None and len(frames):
            masks = [scene.near_many(boxes.centers, boxes.sizes, np.asarray(frames)) for boxes in boxes_prepared()]
            near = [[m[k] for m in masks] for k in range(len(pads))]
        return [_Contacts(pads[k], patch_a[k], patch_b[k], carrying[k], (float(first[k]), float(second[k])), near[k],
                          None if frames is None else frames[k]) for k in range(len(pads))]

    def direction(phi_deg: float):
        """One approach direction's frame and floors, or None for a direction from below
        the table: (angle, label, x2, z2, rot, approach_world, constraints, lines_c,
        halfplane)."""
        phi = phi0 + math.radians(phi_deg)
        z2 = np.array([math.cos(phi), math.sin(phi)])  # approach direction in (x, z)
        x2 = np.array([math.sin(phi), -math.cos(phi)])  # gripper x in (x, z)
        # gripper frame in the contact frame: x_g, y_g = y, z_g
        rot = np.column_stack([[x2[0], 0.0, x2[1]], [0.0, 1.0, 0.0], [z2[0], 0.0, z2[1]]])
        label = f"{phi_deg:g}°"
        approach_world = None
        if c2w is not None:
            approach_world = c2w[:3, :3] @ rot[:, 2]
            if approach_world[2] > math.sin(math.radians(tolerances.angular_deg)):
                return None  # comes from below the table
        # table (and other floors): the lowest gripper point is linear in the pad centre p,
        # so each floor is a half-plane of pad centres
        g2c0 = np.eye(4)
        g2c0[:3, :3] = rot
        constraints = []  # (floor, slope (2,), lowest z at p = 0)
        if c2w is not None:
            constraints.append((Floor("table", c2w, options.table_clearance, gripper.approach), *_lowest_linear(
                gripper, compose(c2w, g2c0), c2w, width + 2 * gap, pre_opening, gripper.approach)))
        for fl in floors:
            constraints.append((fl, *_lowest_linear(gripper, compose(fl.contact2floor, g2c0), fl.contact2floor,
                                                   width + 2 * gap, pre_opening, fl.back)))
        lines_c = [(slope, fl.clearance - low) for fl, slope, low in constraints]

        def halfplane(lines_c=lines_c):
            # the floors' half-planes of pad centres, built only when the erosion needs them
            out = None
            for ln in lines_c:
                hp = _halfplane(ln[0], ln[1], bound)
                out = hp if out is None else out.intersection(hp)
            return out

        return phi_deg, label, x2, z2, rot, approach_world, constraints, lines_c, halfplane

    def approaches(angles):
        """(angle, PoseTrial, near miss) for each approach angle in turn (see approach):
        the pads of all the directions placed together (:func:`_place_pads`)."""
        dirs = [direction(a) for a in angles]
        live = [d for d in dirs if d is not None]
        placed = _place_pads(coarse_overlap, overlap_pts, coarse_a, coarse_b, target,
                             [(d[2], d[3], d[7], d[8]) for d in live], gripper, exact=tuple(lines),
                             slack=tolerances.linear_mm)
        # every direction's first pad measured together: its patches, widths and boxes
        at = [(d, p) for d, p in zip(live, placed) if p is not None]
        measured = iter(contacts([(d[2], d[3], p) for d, p in at], frames=[grasp_frame(d[4], p) for d, p in at]))
        placed = iter(placed)
        for a, d in zip(angles, dirs):
            if d is None:
                yield a, None, False
                continue
            p = next(placed)
            yield (a, *approach(d, p, None if p is None else next(measured)))

    def approach(d, p, pre=None) -> tuple[PoseTrial, bool]:
        """Pose the gripper for one approach direction (``d`` from :func:`direction`) with
        its pad placed at p (None: no place; ``pre``: its contacts measured, see
        :func:`contacts`): a GraspPose appended to poses and (its PoseTrial, whether it
        was a near miss: its pad found a place and failed only by a collision)."""
        phi_deg, label, x2, z2, rot, approach_world, constraints, lines_c, _ = d
        if p is None:
            # (no direction near this one is likely to do better: not a near miss)
            where = " and ".join(fl.name for fl, _, _ in constraints) or "table"
            return PoseTrial(label, (("collision_table", f"no pad position touches the faces with the fingers above the {where}"),)), False

        def tight_at(p: np.ndarray) -> list[str]:
            """The fingers without room in front of their face over the pad at p."""
            tight = []
            for side, (gap_pts, free) in enumerate(access):
                if len(gap_pts) == 0:
                    continue
                # inside the pad rectangle (its interior, as shapely's contains_xy)
                rel = gap_pts - p
                inside = (np.abs(rel @ x2) < half_w) & (np.abs(rel @ z2) < half_h)
                if inside.any():
                    worst = float(free[inside].min())
                    if worst < needed:
                        tight.append(f"finger {side + 1} needs {needed:.2f} mm in front of face {cand.faces[side]} "
                                     f"but has {worst:.2f} mm")
            return tight

        def judge(p: np.ndarray, full: bool = True, pre=None, tight: list[str] | None = None):
            """The failures of the pad at p (contact, floors, finger access, part) and what a
            pose needs; ``full=False`` stops at the first test that fails, cheapest first
            (then what a pose needs is None).  ``pre``: this pad's contacts as
            :func:`contacts` measured them with other pads (every direction's first
            pad, or a direction's slides); ``tight``: :func:`tight_at` p, when known."""
            pad = pad_polygon(p, x2, z2, gripper.pad_width, gripper.pad_height) if pre is None else pre.pad
            # finger access: free space in front of each face over the pad (cheap: first)
            tight = tight_at(p) if tight is None else tight
            # one failure per approach, however many fingers (counts stay per approach)
            access_failure = [("finger_does_not_fit", "; ".join(tight) + " (a slot or pocket)")] if tight else []
            if access_failure and not full:
                return access_failure, None
            c = contacts([(x2, z2, p)], [pad])[0] if pre is None else pre
            patch_a, patch_b, carrying, widths = c.patch_a, c.patch_b, c.carrying, c.widths
            failures: list[tuple[str, str]] = []
            force = pad_force(gripper, carrying, lines)
            if min(widths) < gripper.min_contact_width - 1e-9:
                failures.append(("small_contact", f"the contacts are {widths[0]:.2f} and {widths[1]:.2f} mm across their "
                                                  f"narrow side (minimum {gripper.min_contact_width:g} mm)"))
            elif force < gripper.min_grip_force - 1e-9 or force <= 0:
                areas = [float(x.area) for x in carrying]
                failures.append(("small_contact", f"the contacts of {areas[0]:.2f} and {areas[1]:.2f} mm² carry at most "
                                                  f"{force:.1f} N at the pad's {gripper.max_pressure:g} MPa; the gripper's "
                                                  f"least force is {gripper.min_grip_force:g} N"))
            clearance = None
            for fl, slope, low in constraints:
                height = low + float(slope @ p)
                if fl.name == "table":
                    clearance = height
                if height < fl.clearance - 1e-6:
                    failures.append(("collision_table", f"the {'fingertips' if height > -1 else 'gripper'} would be "
                                                        f"{height:.2f} mm above the {fl.name} (minimum {fl.clearance:g} mm)"))
            failures += access_failure
            g2p = grasp_frame(rot, p) if pre is None else pre.g2p
            if scene is not None and not access_failure and (full or not failures):
                near = pre.near if pre is not None and pre.near is not None else [None] * len(boxes_prepared())
                hit = [name for boxes, ok in zip(boxes_prepared(), near) for name in boxes.hits(scene, g2p, near=ok)]
                if hit:
                    names = sorted({h.replace("-approach", " (approach)").replace("-closing", " (closing)") for h in hit})
                    failures.append(("collision_part", "hits the part: " + ", ".join(names)))
            return failures, (pad, patch_a, patch_b, widths, force, clearance, g2p)

        failures, judged = judge(p, pre=pre)
        moved = None
        if failures and {code for code, _ in failures} <= _FEATURE_FAILURES:
            # the pad hit a rim, a boss or a groove wall: slide it about the face, deeper,
            # back and sideways, to a position whose contact still holds (see _around)
            # (as many as the budget allows, their contacts measured together where the
            # fingers have room: most slides run to the end of the list or of the budget)
            slides = list(itertools.islice(_around(p, x2, z2, gripper, lines_c), max(0, budget[0])))
            tights = [tight_at(q) for q, _ in slides]
            room = [k for k, tight in enumerate(tights) if not tight]
            measured = dict(zip(room, contacts([(x2, z2, slides[k][0]) for k in room],
                                               frames=[grasp_frame(rot, slides[k][0]) for k in room])))
            for k, (q, shift) in enumerate(slides):
                budget[0] -= 1
                f2, j2 = judge(q, full=False, pre=measured.get(k), tight=tights[k])
                if not f2:
                    p, failures, judged, moved = q, f2, j2, shift
                    break
        pad, patch_a, patch_b, widths, force, clearance, g2p = judged
        offset = float(np.linalg.norm(p - target))
        hold = None
        if not failures and load is not None:
            from .mechanics import holding

            hold = holding((patch_a, patch_b), c2p, part.centroid, load.mass, friction=gripper.friction,
                           force=force, up=load.up, acceleration=load.acceleration)
            if not hold.holds:
                limited = "" if force >= gripper.grip_force - 1e-9 else f" (its {gripper.grip_force:g} N limited by the pad pressure)"
                failures.append(("slips", f"holds {hold.safety:.2f}× the worst load ({load.mass:.3f} kg at "
                                          f"{load.acceleration / 9.80665:.2g} g extra): needs {hold.force_needed:.1f} N per pad, "
                                          f"the gripper gives {force:.1f} N{limited}"))
        if failures:
            return PoseTrial(label, tuple(failures)), {code for code, _ in failures} <= _WINDOW_FAILURES
        back = np.eye(4)
        back[2, 3] = -gripper.approach
        pre2p = compose(g2p, back)
        frac = (_fraction(patch_a, pad_area, lines[0], x2, z2, gripper), _fraction(patch_b, pad_area, lines[1], x2, z2, gripper))
        reach = tuple(min(1.0, w / min(gripper.pad_width, gripper.pad_height)) for w in widths)
        g2w = pre2w = None
        if c2w is not None:
            g2w = compose(placement.part2world, g2p)
            pre2w = compose(placement.part2world, pre2p)
        from_above = 0.0 if approach_world is None else float(-approach_world[2])
        center3 = g2p[:3, 3]
        quality, terms = pose_quality(part, gripper, hold, frac, center3, clearance, from_above)
        details = {"holding": hold.to_dict()} if hold is not None else {}
        details["span"] = reach
        details["contact_width_mm"] = [round(float(w), 6) for w in widths]
        details["grip_force_N"] = round(float(force), 6)
        if floors:
            details["floors"] = [fl.name for fl in floors]
        if moved is not None:
            details["pad_moved"] = moved
        if any(joined):
            touched = [sorted(n for n in names if not patch.is_empty and _touches(patch, regions_by_face[n]))
                       for names, patch in zip(joined, (patch_a, patch_b))]
            if any(touched):
                details["coplanar_faces"] = touched
        details["quality_terms"] = {k: round(v, 6) for k, v in terms.items()}
        poses.append(GraspPose(
            candidate=cand.id, approach_deg=phi_deg, gripper2part=readonly(g2p), pregrasp2part=readonly(pre2p),
            opening=width, pre_opening=pre_opening, contact=(float(frac[0]), float(frac[1])), patches=(patch_a, patch_b),
            pad_center=(float(p[0]), float(p[1])), offset=offset, clearance=clearance,
            gripper2world=None if g2w is None else readonly(g2w), pregrasp2world=None if pre2w is None else readonly(pre2w),
            approach_world=None if approach_world is None else readonly(approach_world), quality=quality,
            details=details, holding=hold,
        ))
        return PoseTrial(label, ()), False

    near_misses = []
    if resume is not None and resume.get("resume") is not None:
        coarse_trials, near_misses, budget[0] = resume["resume"]
        trials.extend(coarse_trials)
    else:
        for phi_deg, trial, near in approaches([k * 360.0 / n_dirs for k in range(n_dirs)]):
            if trial is not None:
                trials.append(trial)
                if near:
                    near_misses.append(phi_deg)
    # a feasible window narrower than the step can fall between two directions that
    # both collide: with none feasible, try the directions REFINE_STEP_DEG apart
    # around each whose pad found a place but failed only by a collision
    refinable = not poses and near_misses and step > REFINE_STEP_DEG + 1e-9
    extra = []
    if refinable and refine:
        tried = {round(k * 360.0 / n_dirs, 6) for k in range(n_dirs)}
        fine = max(1, int(math.ceil(step / REFINE_STEP_DEG)))
        extra = sorted({round((phi + s * step / fine) % 360.0, 6) for phi in near_misses
                        for s in range(-(fine - 1), fine) if s} - tried)
        for _, trial, _ in approaches(extra):
            if trial is not None:
                trials.append(trial)
    if report is not None:
        report["near_misses"] = len(near_misses) if refinable else 0
        report["refined"] = len(extra)
        report["resume"] = (tuple(trials), tuple(near_misses), budget[0]) if refinable and not refine else None
    poses.sort(key=lambda q: (-significant(q.quality), q.approach_deg))
    return poses[: options.max_poses], trials


#: the failures a pad that slides about the face may clear: it hit the part (a rim, a
#: boss, a groove wall) or a finger had no room in front of the face there
_FEATURE_FAILURES = frozenset({"collision_part", "finger_does_not_fit"})
#: the failures of an approach next to which a narrow feasible window may lie
_WINDOW_FAILURES = frozenset({"collision_part", "collision_table", "finger_does_not_fit"})
#: the slides tried around a pad that hit the part, as fractions of the pad's size along
#: each of its axes (both ways), smallest first
RELOCATE_FRACTIONS = (1 / 16, 1 / 8, 1 / 4, 1 / 2)
#: pad positions the slides may judge per candidate (they cost a collision test each)
RELOCATE_BUDGET = 48
#: the approach step (deg) tried near directions that failed by a collision when a
#: candidate has no feasible approach at the coarse step (the judge's io1 grasp lay in
#: a window narrower than 15°)
REFINE_STEP_DEG = 5.0


def _around(p: np.ndarray, x2: np.ndarray, z2: np.ndarray, gripper: Gripper, lines):
    """Pad centres near p, each slid along one pad axis by RELOCATE_FRACTIONS of the pad's
    size (both ways, smallest slide first) and kept above every floor (``lines``: n·q ≥
    offset), each with its slide as ``{"deeper_mm": along the approach, "sideways_mm":
    along the gripper's x}``."""
    steps = []
    for frac in RELOCATE_FRACTIONS:
        for axis, size, key in ((z2, gripper.pad_height, "deeper_mm"), (x2, gripper.pad_width, "sideways_mm")):
            for sign in (-1.0, 1.0):
                d = sign * frac * size
                steps.append((abs(d), key, d, axis))
    steps.sort(key=lambda t: t[0])
    for _, key, d, axis in steps:
        q = p + d * axis
        if all(float(n @ q) >= off - 1e-6 for n, off in lines):
            yield q, {"deeper_mm": round(d, 6) if key == "deeper_mm" else 0.0,
                      "sideways_mm": round(d, 6) if key == "sideways_mm" else 0.0}


def pad_regions(part: Part, cand: Candidate, gripper: Gripper, tol: Tolerances = DEFAULT_TOLERANCES):
    """The regions a pad of this gripper touches on the candidate's faces: each face
    joined with the coplanar faces within the pad's diagonal (:func:`_joined_regions`,
    kept on the part).  What the posing uses, and so what the scores' upper bounds must
    count (:func:`gripselect.score.grip_bound`)."""
    return _joined_regions(part, cand, tol, reach=math.hypot(gripper.pad_width, gripper.pad_height))


def _joined_regions(part: Part, cand: Candidate, tol: Tolerances, reach: float = math.inf):
    """The candidate's two face regions (contact x, z), each joined with the planar faces
    coplanar with its face and facing the same way (a hub split by a groove, a face
    broken by a slot) that come within ``reach`` (the pad's diagonal) of it: a flat pad
    across them touches them all, so they are one contact.  Farther ones are left out
    (no pad spans the gap, and each would make every pad's overlay dearer).
    Returns (region_a, region_b, (joined names a, joined names b), {name: region});
    kept on the part per candidate and reach.  Other kinds of candidate (line contacts
    on cylinders) are returned as they are."""
    region_a, region_b = cand.face_regions
    if cand.kind != "planar":
        return region_a, region_b, ((), ()), {}
    memo = part.__dict__.setdefault("_joined_memo", {})
    key = (id(cand), cand.id, float(reach), tol.linear_mm, tol.cos_angular)
    if key in memo and memo[key][0] is cand:
        return memo[key][1]
    if len(memo) > 4096:
        memo.clear()
    out = _join(part, cand, tol, reach)
    memo[key] = (cand, out)
    return out


def _join(part: Part, cand: Candidate, tol: Tolerances, reach: float):
    from shapely.ops import unary_union

    region_a, region_b = cand.face_regions

    c2p = np.asarray(cand.contact2part)
    origin, u, v = c2p[:3, 3], c2p[:3, 0], c2p[:3, 2]
    out, names, by_face = [], [], {}
    lo, hi = _face_boxes(part)
    for region, index in zip((region_a, region_b), cand.face_indices):
        others = [part.faces[j] for j in _coplanar(part, index, tol)]
        # a face whose box is farther than the reach from this face's box is farther
        # in the plane too (the boxes hold the faces, and coplanar faces stand at most
        # the linear tolerance off the plane): left out before it is projected
        if others:
            idx = np.array([g.index for g in others])
            apart = np.maximum(0.0, np.maximum(lo[idx] - hi[index], lo[index] - hi[idx]))
            near = np.linalg.norm(apart, axis=1) <= reach + 2 * tol.linear_mm
            others = [g for g, ok in zip(others, near) if ok]
        polys = []
        for g in others:
            poly = _polygonal(g.polygon(origin, u, v))
            if not poly.is_empty and poly.area > 0 and float(poly.distance(region)) <= reach:
                by_face[g.name] = poly
                polys.append(poly)
        out.append(unary_union([region, *polys]) if polys else region)
        names.append(tuple(g.name for g in others if g.name in by_face))
    return out[0], out[1], tuple(names), by_face


def _face_boxes(part: Part) -> tuple[np.ndarray, np.ndarray]:
    """Every face's axis-aligned box (low, high), (n, 3) each, from its loops; kept on
    the part.  A face without loops gets an unbounded box."""
    boxes = part.__dict__.get("_face_box_memo")
    if boxes is None:
        lo = np.full((len(part.faces), 3), -np.inf)
        hi = np.full((len(part.faces), 3), np.inf)
        for f in part.faces:
            pts = [np.asarray(loop, dtype=float).reshape(-1, 3) for loop in (f.loops or ()) if len(loop)]
            if pts:
                allp = np.concatenate(pts)
                lo[f.index], hi[f.index] = allp.min(axis=0), allp.max(axis=0)
        boxes = part.__dict__["_face_box_memo"] = (lo, hi)
    return boxes


def _coplanar(part: Part, index: int, tol: Tolerances) -> tuple[int, ...]:
    """Indices of the other planar faces in the plane of face ``index``, facing its way
    (normals within the angular tolerance, offsets within the linear one); kept on the part."""
    memo = part.__dict__.setdefault("_coplanar_memo", {})
    key = (tol.linear_mm, tol.cos_angular)
    if key not in memo:
        planes = [(f.index, np.asarray(f.normal, dtype=float), float(f.offset)) for f in part.faces if f.kind == "plane"]
        groups: dict[int, tuple[int, ...]] = {}
        if planes:
            idx = np.array([i for i, _, _ in planes])
            normals = np.array([n for _, n, _ in planes])
            offsets = np.array([d for _, _, d in planes])
            for k, (i, n, d) in enumerate(planes):
                same = (normals @ n >= tol.cos_angular) & (np.abs(offsets - d) <= tol.linear_mm)
                same[k] = False
                if same.any():
                    groups[i] = tuple(int(j) for j in idx[same])
        memo[key] = groups
    return memo[key].get(index, ())


def _overlay(a, b, grid: float):
    """a ∩ b with its vertices on the grid: a plain overlay rounded to the grid (see
    _on_grid), or GEOS's snap-rounded overlay when the plain one fails on a
    near-degenerate input (a TopologyException) or its rounding is not valid."""
    import shapely

    try:
        out = _on_grid(a.intersection(b), grid)
        if shapely.is_valid(out):
            return out
    except shapely.errors.GEOSException:
        pass
    # (rounding can also leave a sliver that crosses itself: then the robust overlay)
    return a.intersection(b, grid_size=grid)


def _patches(pads: np.ndarray, region, grid: float, on_grid) -> list:
    """The part of each pad (an array of polygons) on a face region: the pad itself on
    the grid (``on_grid(indices)`` gives those pads so) when it lies wholly on the
    region (the region prepared once, as every pad of a candidate meets it), else the
    overlay of the pad with the region, clipped first to the pad's box when the region
    is complex (a face with many holes is cut to the few edges near the pad).  The
    predicates, the overlays and their rounding are one call for all the pads."""
    import shapely

    shapely.prepare(region)
    covered = shapely.covers(region, pads)
    meets = covered | shapely.intersects(region, pads)
    out: list = [None] * len(pads)
    inside = np.flatnonzero(covered)
    for i, g in zip(inside, on_grid(inside)):
        out[i] = g
    for i in np.flatnonzero(~meets):
        out[i] = _polygonal(shapely.Polygon())
    rest = np.flatnonzero(meets & ~covered)
    if len(rest):
        if shapely.get_num_coordinates(region) > CLIP_MIN_COORDS:
            # (clip_by_rect takes one rectangle at a time; the overlays are still one call)
            clipped = np.empty(len(rest), dtype=object)
            clipped[:] = [shapely.clip_by_rect(region, *pads[i].bounds) for i in rest]
            got = _overlays(pads[rest], clipped, grid)
        else:
            got = _overlays(pads[rest], region, grid)
        for i, g in zip(rest, got):
            out[i] = _polygonal(g)
    return out


def _overlays(a: np.ndarray, b, grid: float) -> list:
    """:func:`_overlay` of each polygon of ``a`` with ``b`` (one geometry, or an array
    of them, pairwise): the plain overlays and their rounding in one call each, and
    :func:`_overlay` itself for any the plain overlay fails on."""
    import shapely

    others = b if isinstance(b, np.ndarray) else [b] * len(a)
    try:
        got = list(_on_grid(shapely.intersection(a, b), grid))
    except shapely.errors.GEOSException:
        return [_overlay(x, y, grid) for x, y in zip(a, others)]
    for i in np.flatnonzero(~shapely.is_valid(np.asarray(got, dtype=object))):
        got[i] = _overlay(a[i], others[i], grid)
    return got


def _on_grid(geom, grid: float):
    """The overlay's vertices rounded to the grid (half up, as GEOS's fixed precision
    model rounds): what a snap-rounded overlay gives in the generic case, at a seventh
    of its cost on a pad."""
    import shapely

    scale = 1.0 / grid
    return shapely.transform(geom, lambda c: np.floor(c * scale + 0.5) / scale)


#: a face region with more vertices than this is clipped to the pad's box before the
#: overlay (a face with many holes); a simpler one is overlaid as it is
CLIP_MIN_COORDS = 64


def _touches(patch, region) -> bool:
    """A pad patch lies partly on this region (more than a sliver of float noise)."""
    return bool(patch.intersects(region)) and float(patch.intersection(region).area) > 1e-6


#: weights of the pose quality (and the default grip score): see docs/scoring.md
QUALITY_WEIGHTS = {"holding": 0.45, "contact": 0.20, "centring": 0.20, "clearance": 0.15}
#: a safety factor of this or more earns full marks for holding
SAFETY_FULL = 3.0
#: table clearance (mm) that earns full marks
CLEARANCE_FULL = 10.0


def pose_quality(part: Part, gripper: Gripper, hold, frac, center, clearance, from_above: float) -> tuple[float, dict]:
    """The goodness of one grasp pose, 0…100, and its terms (each 0…1).

    holding : (λ - 1) / (SAFETY_FULL - 1), clipped to 0…1 (1 without mechanics);
    contact : the smaller pad's fraction on its face;
    centring : 1 / (1 + d / R), d the distance from the grasp centre to the centre of
        mass, R the part's radius (largest distance from the centroid to its boundary);
    clearance : table clearance / CLEARANCE_FULL, clipped (1 when the pose on the table
        is unknown); coming straight from above breaks ties (+0.001 at most).
    """
    size = part.radius
    terms = {
        "holding": 1.0 if hold is None else float(np.clip((hold.safety - 1) / (SAFETY_FULL - 1), 0, 1)),
        "contact": float(min(frac)),
        "centring": 1.0 / (1.0 + float(np.linalg.norm(np.asarray(center) - part.centroid)) / max(size, 1e-9)),
        "clearance": 1.0 if clearance is None else float(np.clip(clearance / CLEARANCE_FULL, 0, 1)),
    }
    value = 100 * sum(QUALITY_WEIGHTS[k] * v for k, v in terms.items()) + 0.1 * from_above
    return value, terms


def _fraction(patch, pad_area: float, line: bool, x2, z2, gripper: Gripper) -> float:
    """How much of the pad is in contact: its area on the face over its area, or for a
    line contact the length of line under the pad over the pad's chord along the line
    (contact x)."""
    if not line:
        return float(patch.area / pad_area)
    from .contacts import LINE_WIDTH

    cx = abs(float(x2[0]))
    cz = abs(float(z2[0]))
    chord = min(gripper.pad_width / cx if cx > 1e-12 else math.inf, gripper.pad_height / cz if cz > 1e-12 else math.inf)
    return float(min(1.0, patch.area / (LINE_WIDTH * chord)))


def _nearest(geom, target: np.ndarray) -> np.ndarray:
    from shapely.geometry import Point
    from shapely.ops import nearest_points

    t = Point(float(target[0]), float(target[1]))
    if geom.contains(t):
        return np.array(target, dtype=float)
    q = nearest_points(geom, t)[0]
    return np.array([q.x, q.y])


#: tolerance (mm) of the simplified regions the pad-position search works on
SEARCH_SIMPLIFY_MM = 0.05


def _boundary_points(geom) -> np.ndarray:
    """All boundary vertices (k, 2) of a polygonal geometry."""
    pts = [np.asarray(r.coords) for g in getattr(geom, "geoms", [geom]) if g.geom_type == "Polygon"
           for r in [g.exterior, *g.interiors]]
    return np.vstack(pts) if pts else np.zeros((0, 2))


def _satisfies(p: np.ndarray, lines) -> bool:
    return all(float(n @ p) >= off - 1e-9 for n, off in lines)


@dataclass(frozen=True)
class Floor:
    """A plane every gripper box must stay above: the table at the pick, or the tops
    of the vise jaws at the hand-over.

    contact2floor : (4, 4) the candidate's contact frame in a frame whose z is up and
        whose z = 0 is the floor.
    clearance : the least height of any box above it (mm).
    back : how far the open gripper moves back along -z from the grasp (approach at
        the table, retreat at the vise), mm.
    """

    name: str
    contact2floor: np.ndarray
    clearance: float
    back: float


def _lowest_linear(gripper: Gripper, g2f0: np.ndarray, c2f: np.ndarray, closed: float, pre_opening: float,
                   back: float) -> tuple[np.ndarray, float]:
    """(slope (2,), lowest z at p = 0): the lowest point of every gripper box (closed,
    open, and open moved back by ``back``) above a floor is ``low + slope · p`` for a
    pad centre p in contact (x, z): the boxes translate with p, their orientation does
    not change."""
    centers, halves = _box_arrays(gripper, closed, pre_opening, back)
    g = np.asarray(g2f0, dtype=float)
    low = float((centers @ g[2, :3] + g[2, 3] - halves @ np.abs(g[2, :3])).min())
    return np.array([c2f[2, 0], c2f[2, 2]]), low


_BOX_ARRAYS: dict = {}


def _box_arrays(gripper: Gripper, closed: float, pre_opening: float, back: float) -> tuple[np.ndarray, np.ndarray]:
    """The centres and half sizes (n, 3) of the gripper's boxes closed, open, and open
    moved back by ``back`` along -z, in the gripper frame (kept per gripper and sizes:
    every approach of a candidate uses the same)."""
    key = (id(gripper), closed, pre_opening, back)
    hit = _BOX_ARRAYS.get(key)
    if hit is None or hit[0] is not gripper:
        centers, halves = [], []
        for opening, dz in ((closed, 0.0), (pre_opening, 0.0), (pre_opening, -back)):
            for b in gripper_boxes(gripper, opening):
                centers.append(np.asarray(b.center, dtype=float) + np.array([0.0, 0.0, dz]))
                halves.append(np.asarray(b.size, dtype=float) / 2)
        if len(_BOX_ARRAYS) > 256:
            _BOX_ARRAYS.clear()
        hit = _BOX_ARRAYS[key] = (gripper, np.array(centers), np.array(halves))
    return hit[1], hit[2]


def contact_width(patch, line: bool) -> float:
    """How wide a contact patch is (mm), the measure ``small_contact`` uses: for a patch
    on a face the short side of its minimum rotated rectangle, for a line contact the
    length of line under the pad (see :func:`_contact_widths`)."""
    return float(_contact_widths([patch], line)[0])


def _contact_widths(patches, line: bool) -> np.ndarray:
    """:func:`contact_width` of each patch (None, empty or without area: 0), the
    minimum rotated rectangles in one call."""
    import shapely

    out = np.zeros(len(patches))
    geoms = np.empty(len(patches), dtype=object)
    geoms[:] = list(patches)
    areas = shapely.area(geoms)  # NaN for None, 0 for an empty patch
    idx = np.flatnonzero(areas > 0)
    if not len(idx):
        return out
    if line:
        from .contacts import LINE_WIDTH

        out[idx] = areas[idx] / LINE_WIDTH
        return out
    rects = shapely.oriented_envelope(geoms[idx])
    poly = np.flatnonzero(shapely.get_type_id(rects) == 3)  # a degenerate patch gives a line or a point: 0
    if len(poly):
        xy, which = shapely.get_coordinates(rects[poly], return_index=True)
        starts = np.searchsorted(which, np.arange(len(poly)))
        corners = xy[starts[:, None] + np.arange(4)[None, :]]  # (k, 4, 2): each rectangle's first four
        closed = np.concatenate([corners, corners[:, :1]], axis=1)
        sides = np.linalg.norm(np.diff(closed, axis=1), axis=2)
        out[idx[poly]] = sides.min(axis=1)
    return out


def pad_force(gripper: Gripper, patches, lines=(False, False)) -> float:
    """The force (N per pad) to command on these patches: the gripper's grip force, at
    most the pad's allowed pressure times the smaller patch area.  Line contacts (a pad
    on a cylinder) carry the full force: their real patch is the elastic flattening of
    the pad, not the nominal strip."""
    cap = math.inf
    for patch, line in zip(patches, lines):
        if not line:
            cap = min(cap, gripper.max_pressure * float(patch.area))
    return float(min(gripper.grip_force, cap))


def _place_pads(overlap, overlap_pts, region_a, region_b, target, directions, gripper: Gripper, exact=False,
                slack: float = 0.0) -> list:
    """The pad centre (contact x, z) for each of several approach directions of one
    candidate, or None where no position touches the faces above the table.
    ``directions``: per direction (x2, z2, lines, halfplane): the pad's axes, its floor
    constraints (n, offset: n·p ≥ offset) and a thunk giving their half-planes' polygon.

    1. If the overlap is at least pad-sized along both pad axes, try the point of the
       overlap nearest the target (the centre of mass): if the pad fits there, wholly
       on the overlap and above the table, take it.
    2. Else, still if pad-sized, the exact set of full-contact positions (the overlap
       eroded by the pad, cut by the table half-plane): its point nearest the target.
    3. Else the pad overhangs: the best covering position (see _best_overhangs).

    The point nearest the target is found once for all directions, the pads of step 1
    are tested in one call, and the overhanging pads of every direction are searched
    together (:func:`_best_overhangs`); each direction gets what it would alone.

    ``slack`` (mm, the linear tolerance): an overlap as wide as the pad within ``slack``
    (round design numbers: a 20 mm pad on a 20 mm face) goes to step 3 when the pad
    does not fit at the target (step 1): eroding it by the pad leaves a zero-width set
    that float noise makes empty in one frame and not in another, and the result must
    not depend on the part's frame.
    """
    import shapely

    out: list = [None] * len(directions)
    spans = []
    for x2, z2, _, _ in directions:
        pu, pv = overlap_pts @ x2, overlap_pts @ z2
        spans.append((pu, pv, float(np.ptp(pu)), float(np.ptp(pv))))
    fits = [span_u >= gripper.pad_width - 1e-9 and span_v >= gripper.pad_height - 1e-9 for _, _, span_u, span_v in spans]
    placed = [False] * len(directions)
    if any(fits):
        q = _nearest(overlap, target)
        tried = [k for k, (ok, (_, _, lines, _)) in enumerate(zip(fits, directions)) if ok and _satisfies(q, lines)]
        if tried:
            pads = [pad_polygon(q, directions[k][0], directions[k][1], gripper.pad_width, gripper.pad_height) for k in tried]
            for k, inside in zip(tried, shapely.contains(overlap, pads)):
                if inside:
                    out[k], placed[k] = q.copy(), True
    overhang = []
    for k, ((x2, z2, lines, halfplane), (pu, pv, span_u, span_v)) in enumerate(zip(directions, spans)):
        if placed[k]:
            continue
        if fits[k] and span_u >= gripper.pad_width + slack and span_v >= gripper.pad_height + slack:
            kernel = np.array([x2 * s1 * gripper.pad_width / 2 + z2 * s2 * gripper.pad_height / 2
                               for s1, s2 in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
            full = erode(overlap, kernel)
            hp = halfplane() if callable(halfplane) else halfplane
            if hp is not None and not full.is_empty:
                full = full.intersection(hp)
            if not full.is_empty:
                out[k] = _nearest(full, target)
                continue
        # the positions where the pad can touch the overlap lie in this box (pad axes)
        lo_u, hi_u = float(pu.min()) - gripper.pad_width / 2, float(pu.max()) + gripper.pad_width / 2
        lo_v, hi_v = float(pv.min()) - gripper.pad_height / 2, float(pv.max()) + gripper.pad_height / 2
        overhang.append((k, ((lo_u, hi_u, lo_v, hi_v), x2, z2, lines)))
    if overhang:
        found = _best_overhangs([search for _, search in overhang], region_a, region_b, target, gripper, exact)
        for (k, _), point in zip(overhang, found):
            out[k] = point
    return out


def _best_overhangs(searches, region_a, region_b, target, gripper: Gripper, exact=False) -> list:
    """For each of several approach directions of one candidate, where the pad,
    overhanging, covers the most of both faces (ties: nearest target); None where no
    position above the table touches both.  All directions are searched together, as
    arrays: every array step and every point test runs once for all of them, and each
    direction's answer is the one it would get alone.

    ``searches``: per direction (box_uv, x2, z2, lines): ``box_uv`` bounds the pad
    centres that can touch the overlap, in pad axes (low and high along x2, then along
    z2); ``lines`` are the floor constraints (n, offset): n·p ≥ offset.
    Per direction, a coarse 7 × 7 grid and the target, each point pushed onto the floor
    lines if below them (where the best overhang usually is), then a 5 × 5 refinement
    around the best point.  Points are kept flat, each with the index of its direction
    (``seg``), since the floors leave each direction a different number of them.
    """
    import shapely

    out: list = [None] * len(searches)
    # no pad centre that can touch the faces is above every floor (a part below the jaw
    # tops at the hand-over): the search below would find none either
    live = [k for k, (box_uv, x2, z2, lines) in enumerate(searches)
            if not (lines and _above_floors_empty(box_uv, x2, z2, lines))]
    if not live:
        return out
    target = np.asarray(target, dtype=float)
    boxes = np.array([searches[k][0] for k in live], dtype=float)  # (d, 4): lo_u, hi_u, lo_v, hi_v
    x2s = np.array([searches[k][1] for k in live], dtype=float)  # (d, 2)
    z2s = np.array([searches[k][2] for k in live], dtype=float)
    n_lines = len(searches[live[0]][3])
    if any(len(searches[k][3]) != n_lines for k in live):
        raise ValueError("every direction of one search has the same floors")
    # the floors as arrays: normals (d, L, 2) and offsets (d, L)
    normals = np.array([[np.asarray(n, dtype=float) for n, _ in searches[k][3]] for k in live]).reshape(len(live), n_lines, 2)
    offsets = np.array([[float(off) for _, off in searches[k][3]] for k in live]).reshape(len(live), n_lines)
    half = np.array([gripper.pad_width / 2, gripper.pad_height / 2])

    def dot(pts, seg, vecs):
        # pts · vecs[seg], as each direction alone computes it (a matrix product per
        # direction, whose rounding an element-wise product would not repeat): the
        # points of a direction are contiguous, as every step keeps them in order
        got = np.empty(len(pts))
        ends = np.searchsorted(seg, np.arange(len(live) + 1))
        for k in np.flatnonzero(ends[1:] > ends[:-1]):
            got[ends[k]:ends[k + 1]] = pts[ends[k]:ends[k + 1]] @ vecs[k]
        return got

    # per floor: each direction's n / (n·n), None where the floor is parallel to the
    # contact plane (it is not snapped to)
    units = [np.array([normals[k, i] / nn if (nn := float(normals[k, i] @ normals[k, i])) >= 1e-18 else np.zeros(2)
                       for k in range(len(live))]).reshape(len(live), 2) for i in range(n_lines)]

    def snap(pts, seg):
        # push each point onto every floor's line it is below (twice round with two
        # floors), then keep those that satisfy all
        for _ in range(2 if n_lines > 1 else 1):
            for i in range(n_lines):
                gap = offsets[seg, i] - dot(pts, seg, normals[:, i])
                pts = pts + np.where(gap > 0, gap + 1e-9, 0.0)[:, None] * units[i][seg]
        if n_lines > 1:
            ok = np.ones(len(pts), dtype=bool)
            for i in range(n_lines):
                ok &= dot(pts, seg, normals[:, i]) >= offsets[seg, i] - 1e-6
            pts, seg = pts[ok], seg[ok]
        return pts, seg

    # cover is estimated from a 12 × 12 grid of cell centres over each pad: point
    # tests on prepared geometry are ~100× cheaper than polygon overlays, and the
    # chosen pad is then cut exactly
    n = 12
    # the cells' centres drawn in towards the pad's centre by a hair (CELL_SHRINK): at
    # round design numbers a centre fell exactly on a face's edge, and float noise then
    # decided whether it counted (the estimate, and so the pad, changed when the part
    # was turned); drawn in, a pad that fits a face exactly covers it wholly, and the
    # grid stays symmetric about the pad's axes (a mirrored feature poses mirrored)
    t = ((np.arange(n) + 0.5) / n - 0.5) * (1.0 - CELL_SHRINK)
    su, sv = np.tile(t * gripper.pad_width, n), np.repeat(t * gripper.pad_height, n)
    cells = su[None, :, None] * x2s[:, None, :] + sv[None, :, None] * z2s[:, None, :]  # (d, n², 2)
    shapely.prepare(region_a)
    shapely.prepare(region_b)
    cell = gripper.pad_width * gripper.pad_height / (n * n)
    sides = (bool(exact), bool(exact)) if isinstance(exact, bool) else tuple(bool(e) for e in exact)
    strips = [_strip_intervals(r) if line else None for r, line in zip((region_a, region_b), sides)]

    def cover_exact(pts, seg):
        a, b = x2s[seg] * gripper.pad_width / 2, z2s[seg] * gripper.pad_height / 2
        pads = shapely.polygons(np.stack([pts - a - b, pts + a - b, pts + a + b, pts - a + b], axis=1))
        ca = shapely.area(shapely.intersection(pads, region_a))
        cb = ca if region_b is region_a else shapely.area(shapely.intersection(pads, region_b))
        return np.minimum(ca, cb)

    def cover_one(region, strip, pts, seg):
        if strip is not None:
            got = np.empty(len(pts))
            for k in np.unique(seg):
                mine = seg == k
                got[mine] = _strip_cover(strip, pts[mine], x2s[k], z2s[k], half[0], half[1])
            return got
        q = (pts[:, None, :] + cells[seg]).reshape(-1, 2)
        return shapely.contains_xy(region, q[:, 0], q[:, 1]).reshape(len(pts), -1).sum(axis=1) * cell

    def cover(pts, seg):
        if any(s is None for s, line in zip(strips, sides) if line):
            return cover_exact(pts, seg)  # a line region that is not a strip of rectangles
        ca = cover_one(region_a, strips[0], pts, seg)
        if region_b is region_a:
            return ca
        if strips[1] is not None or not COVER_TWO_STAGE:
            return np.minimum(ca, cover_one(region_b, strips[1], pts, seg))
        # the cover is min(a, b): b is needed only where a is not already below what the
        # point of most a achieves (rounded as best_of ranks); elsewhere a stands in, an
        # overestimate that still ranks below that point, so the choice is the same.
        # Per direction: its point of most a (the first, as argmax) and its floor
        firsts = _segment_starts(seg)
        order = np.lexsort((np.arange(len(ca)), -ca, seg))
        top = order[firsts]  # each direction's first point of most a
        floor = np.round(np.minimum(ca[top], cover_one(region_b, None, pts[top], seg[top])), 6)
        need = np.round(ca, 6) >= floor[np.searchsorted(seg[top], seg)]
        got = ca.copy()
        got[need] = np.minimum(ca[need], cover_one(region_b, None, pts[need], seg[need]))
        return got

    def best_of(pts, seg):
        """Per direction (of those with points left) its best point and its cover."""
        pts, seg = snap(pts, seg)
        uu, vv = dot(pts, seg, x2s), dot(pts, seg, z2s)
        box = boxes[seg]
        keep = (uu >= box[:, 0] - 1e-9) & (uu <= box[:, 1] + 1e-9) & (vv >= box[:, 2] - 1e-9) & (vv <= box[:, 3] + 1e-9)
        pts, seg = pts[keep], seg[keep]
        if len(pts) == 0:
            return {}
        c = cover(pts, seg)
        dist = np.linalg.norm(pts - target, axis=1)
        order = np.lexsort((dist, -np.round(c, 6), seg))
        first = order[_segment_starts(seg[order])]
        return {int(seg[k]): (pts[k], float(c[k])) for k in first}

    # the coarse grid: 7 × 7 over each direction's box (as meshgrid lays it out), and the target
    lin_u = np.array([np.linspace(lo_u, hi_u, 7) for lo_u, hi_u, _, _ in boxes])  # (d, 7)
    lin_v = np.array([np.linspace(lo_v, hi_v, 7) for _, _, lo_v, hi_v in boxes])
    gu, gv = np.tile(lin_u, (1, 7)), np.repeat(lin_v, 7, axis=1)  # (d, 49)
    grid = gu[:, :, None] * x2s[:, None, :] + gv[:, :, None] * z2s[:, None, :]
    pts = np.concatenate([grid, np.broadcast_to(target, (len(live), 1, 2))], axis=1)  # (d, 50, 2)
    seg = np.repeat(np.arange(len(live)), pts.shape[1])
    coarse = {k: v for k, v in best_of(pts.reshape(-1, 2), seg).items() if v[1] > 0}
    if not coarse:
        return out
    # the refinement: 5 × 5 around each direction's best point, a sixth of its box apart
    alive = np.array(sorted(coarse))
    hu, hv = (boxes[alive, 1] - boxes[alive, 0]) / 6, (boxes[alive, 3] - boxes[alive, 2]) / 6
    fu = np.tile(np.array([np.linspace(-h, h, 5) for h in hu]), (1, 5))  # (a, 25)
    fv = np.repeat(np.array([np.linspace(-h, h, 5) for h in hv]), 5, axis=1)
    best = np.array([coarse[k][0] for k in alive])
    fine_pts = best[:, None, :] + fu[:, :, None] * x2s[alive][:, None, :] + fv[:, :, None] * z2s[alive][:, None, :]
    fine = best_of(fine_pts.reshape(-1, 2), np.repeat(alive, 25))
    for k in alive:
        point, score = coarse[k]
        if k in fine and round(fine[k][1], 6) > round(score, 6):
            point = fine[k][0]
        out[live[k]] = point
    return out


def _segment_starts(seg: np.ndarray) -> np.ndarray:
    """The index of the first element of each run of equal values in a sorted array."""
    if len(seg) == 0:
        return np.zeros(0, dtype=int)
    return np.concatenate([[0], np.flatnonzero(seg[1:] != seg[:-1]) + 1])


#: the pad search measures the second face's cover only where the first's leaves a point
#: in the running (see _best_overhangs); False measures both everywhere (the same choice)
COVER_TWO_STAGE = True

#: the margin (mm, in the floors' units) by which _above_floors_empty widens the box and
#: relaxes the floors, far above the 1e-6 the search accepts a point below a floor by
FLOOR_EMPTY_MARGIN = 1e-5


def _above_floors_empty(box_uv, x2: np.ndarray, z2: np.ndarray, lines, margin: float = FLOOR_EMPTY_MARGIN) -> bool:
    """True if no point of the box of pad centres (``box_uv``: low and high along x2,
    then along z2) satisfies every floor line (n·p ≥ offset), even with the box widened
    and the lines relaxed by ``margin``: the box clipped by each line in turn (a convex
    polygon cut by a half-plane).  A True answer is exact for :func:`_best_overhangs`,
    whose candidates all lie in the box and above the lines within 1e-6.  (The same
    as overlaying the box with :func:`_halfplane`'s polygons, on four to six points
    without shapely's objects: it runs before every overhanging pad's search.)"""
    lo_u, hi_u, lo_v, hi_v = box_uv
    corners = ((lo_u - margin, lo_v - margin), (hi_u + margin, lo_v - margin), (hi_u + margin, hi_v + margin),
               (lo_u - margin, hi_v + margin))
    pts = [(u * float(x2[0]) + v * float(z2[0]), u * float(x2[1]) + v * float(z2[1])) for u, v in corners]
    for n, off in lines:
        n0, n1 = float(n[0]), float(n[1])
        if n0 * n0 + n1 * n1 < 1e-18:
            continue  # a floor parallel to the contact plane: the search does not snap to it
        side = [x * n0 + y * n1 - (off - margin) for x, y in pts]
        out = []
        for i in range(len(pts)):
            j = (i + 1) % len(pts)
            if side[i] >= 0:
                out.append(pts[i])
            if (side[i] >= 0) != (side[j] >= 0):
                t = side[i] / (side[i] - side[j])
                out.append((pts[i][0] + t * (pts[j][0] - pts[i][0]), pts[i][1] + t * (pts[j][1] - pts[i][1])))
        if not out:
            return True
        pts = out
    return False


#: how far (a fraction of their distance) the cell centres that estimate a pad's cover
#: are drawn in towards the pad's centre, off the pad's own grid of 24ths: irrational,
#: so that no round design number meets them, and far above float noise
CELL_SHRINK = (2**0.5 - 1) * 1e-4


def _strip_intervals(region):
    """A line contact's region (a union of thin rectangles along contact x, see
    contacts._strip) as (intervals (k, 2) along x, z low, z high), or None if it is not
    made of axis-aligned rectangles."""
    geoms = [g for g in getattr(region, "geoms", [region]) if not g.is_empty]
    if not geoms:
        return None
    out = []
    for g in geoms:
        if g.geom_type != "Polygon" or g.interiors:
            return None
        x0, z0, x1, z1 = g.bounds
        if abs(g.area - (x1 - x0) * (z1 - z0)) > 1e-9 * max(1.0, g.area):
            return None
        out.append((x0, x1, z0, z1))
    a = np.array(out)
    return a[:, :2], float(a[:, 2].min()), float(a[:, 3].max())


def _strip_cover(strip, pts: np.ndarray, x2: np.ndarray, z2: np.ndarray, half_u: float, half_v: float,
                 slices: int = 4) -> np.ndarray:
    """The area (mm², per pad centre (n, 2)) of a pad (half sizes half_u along x2,
    half_v along z2) over a thin strip: the pad's chords along the strip at the middles
    of ``slices`` sub-strips, clipped to the strip's intervals, times their thickness
    (the midpoint rule: exact unless a pad corner falls inside the 0.5 mm strip, and then
    within a few hundredths of a mm²).  Vectorised over pad centres: no polygon overlay."""
    intervals, z_lo, z_hi = strip
    h = (z_hi - z_lo) / slices
    px, pz = pts[:, 0], pts[:, 1]
    total = np.zeros(len(pts))
    for k in range(slices):
        zc = z_lo + (k + 0.5) * h
        t0 = np.full(len(pts), -np.inf)
        t1 = np.full(len(pts), np.inf)
        for axis, half in ((x2, half_u), (z2, half_v)):
            # the line point (t, zc) relative to the pad, along this pad axis: c·t + off
            c = float(axis[0])
            off = (zc - pz) * float(axis[1]) - px * c
            if abs(c) > 1e-12:
                lo, hi = (-half - off) / c, (half - off) / c
                t0, t1 = np.maximum(t0, np.minimum(lo, hi)), np.minimum(t1, np.maximum(lo, hi))
            else:
                t1 = np.where(np.abs(off) <= half, t1, t0)
        total += np.clip(np.minimum(t1[:, None], intervals[None, :, 1]) - np.maximum(t0[:, None], intervals[None, :, 0]),
                         0.0, None).sum(axis=1)
    return total * h


def _access_field(part: Part, cand: Candidate, gripper: Gripper, ray, tol: Tolerances, fields: dict | None = None):
    """For each contact face: sample points (n, 2) in contact (x, z) and the free
    distance (n,) in front of the face there (mm, capped).  ``fields`` holds sides
    already sampled (by :func:`_room`), by side."""
    fields = {} if fields is None else fields
    return [fields[side] if side in fields else _side_field(cand, side, gripper, ray, tol) for side in (0, 1)]


def _side_field(cand: Candidate, side: int, gripper: Gripper, ray, tol: Tolerances):
    """One face's samples (n, 2) in contact (x, z) and the free distances (n,) in front
    of it: a grid over the face region, a quarter of the pad's smaller side apart (at
    most 40 × 40), just inside the face, cast along the face's outward normal."""
    if ray is None:
        return np.zeros((0, 2)), np.zeros(0)
    c2p = np.asarray(cand.contact2part)
    limit = gripper.pad_thickness + gripper.finger_thickness + 10.0
    step = max(min(gripper.pad_width, gripper.pad_height) / 4, 0.5)
    _, x, z = _face_samples(np.array([cand.face_regions[side]], dtype=object), step)
    pts = np.column_stack([x, z])
    sign = 1.0 if side == 0 else -1.0
    local = np.column_stack([pts[:, 0], np.full(len(pts), sign * cand.width / 2), pts[:, 1]])
    world = transform_points(c2p, local)
    normal = sign * np.asarray(cand.axis)  # outward normal of this face
    free = ray.free_distance(world, normal, start=tol.linear_mm, limit=limit)
    return pts, free


def _face_samples(regions: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points on each of ``regions`` (an array of polygons, each in its own plane's
    coordinates) where the room in front of a face is sampled: a grid ``step`` apart
    over its bounds (at most 40 × 40, as ``np.linspace`` spaces it), kept where it lies
    just inside the region, or one point on the region when the grid misses it (a
    region narrower than the step).  (region index (n,), x (n,), y (n,)): the grids in
    the regions' order, row by row, then the single points."""
    import shapely

    bounds = shapely.bounds(regions)
    nx = np.clip(np.ceil((bounds[:, 2] - bounds[:, 0]) / step) + 1, 2, 40).astype(int)
    ny = np.clip(np.ceil((bounds[:, 3] - bounds[:, 1]) / step) + 1, 2, 40).astype(int)
    # sample k of region i is column k mod nx, row k div nx of its grid
    count = nx * ny
    fid = np.repeat(np.arange(len(regions)), count)
    k = np.arange(len(fid)) - np.repeat(np.cumsum(count) - count, count)
    gx, gy = k % nx[fid], k // nx[fid]
    # np.linspace's arithmetic: start + i × ((stop - start) / (n - 1)), the last one stop
    x = gx * ((bounds[:, 2] - bounds[:, 0]) / (nx - 1))[fid] + bounds[fid, 0]
    y = gy * ((bounds[:, 3] - bounds[:, 1]) / (ny - 1))[fid] + bounds[fid, 1]
    x = np.where(gx == nx[fid] - 1, bounds[fid, 2], x)
    y = np.where(gy == ny[fid] - 1, bounds[fid, 3], y)
    inner = shapely.buffer(regions, -min(step / 4, 0.25))
    shapely.prepare(inner)
    keep = shapely.contains_xy(inner[fid], x, y)
    fid, x, y = fid[keep], x[keep], y[keep]
    bare = np.setdiff1d(np.arange(len(regions)), fid)
    if len(bare):
        c = shapely.get_coordinates(shapely.point_on_surface(regions[bare]))
        fid, x, y = np.concatenate([fid, bare]), np.concatenate([x, c[:, 0]]), np.concatenate([y, c[:, 1]])
    return fid, x, y


def _room(cand: Candidate, side: int, gripper: Gripper, ray, tol: Tolerances, fields: dict) -> float | None:
    """The most free space in front of a contact face anywhere on it (mm, capped; None
    without a ray caster): the largest free distance of :func:`_side_field`.

    For a planar face it is kept on the ray caster per face, direction cast (on the
    second face, the first face's normal reversed, which varies with the partner within
    the angular tolerance), plane of the samples and sampling (the contact frame's x
    axis, the grid step and the cap): the region is then the whole face, moved in that
    plane from one candidate to the next, so its samples are the same points and their
    room the same.  The side's field, when sampled here, is left in ``fields`` for
    :func:`_access_field`."""
    if ray is None:
        return None
    memo = key = None
    if cand.kind == "planar":
        memo = ray.__dict__.setdefault("_room_memo", {})
        c2p = np.asarray(cand.contact2part)
        sign = 1.0 if side == 0 else -1.0
        normal = sign * np.asarray(cand.axis, dtype=float)  # the direction cast (the partner's, on side 2)
        plane = float(normal @ c2p[:3, 3]) + cand.width / 2  # where the samples lie along it
        key = (cand.face_indices[side], tuple(normal.tolist()), tuple(np.round(c2p[:3, 0], 12).tolist()), round(plane, 9),
               max(min(gripper.pad_width, gripper.pad_height) / 4, 0.5),
               gripper.pad_thickness + gripper.finger_thickness + 10.0, tol.linear_mm)
        if key in memo:
            return memo[key]
    pts, free = fields[side] = _side_field(cand, side, gripper, ray, tol)
    most = float(free.max()) if len(pts) else None
    if memo is not None:
        memo[key] = most
    return most


def faces_without_room(part: Part, ray, need: float, step: float, tol: Tolerances = DEFAULT_TOLERANCES,
                       faces: Sequence | None = None) -> frozenset[int]:
    """The planar faces (their indices) with less than ``need`` mm free in front of them
    everywhere: no finger or jaw that needs that much can touch them, so no pair of
    theirs can have a pose.  ``faces``: those to test (default: every planar face).

    Each face is sampled as :func:`_side_field` samples a contact face
    (:func:`_face_samples`; here in the face's own basis, not a candidate's frame) and
    cast along its outward normal; every face's samples in one
    :meth:`~gripselect.raycast.RayCaster.free_distances` pass.  On a part with tens of
    thousands of faces the walls a slot apart outnumber the rest, and their pairs grow as
    the cube of the features in a row."""
    # (a face whose loops give no region in its plane is never left out)
    faces = [f for f in (part.planar_faces if faces is None else faces)
             if f.area > tol.area_mm2 and not f.polygon2d.is_empty]
    if not faces or ray is None:
        return frozenset()
    fid, x, y = _face_samples(np.array([f.polygon2d for f in faces], dtype=object), step)
    basis = np.array([np.concatenate(f.basis) for f in faces]).reshape(-1, 2, 3)
    normals = np.array([f.normal for f in faces], dtype=float)
    offsets = np.array([f.offset for f in faces], dtype=float)
    world = x[:, None] * basis[fid, 0] + y[:, None] * basis[fid, 1] + offsets[fid, None] * normals[fid]
    free = ray.free_distances(world, normals[fid], start=tol.linear_mm, limit=need)
    room = np.zeros(len(faces))
    np.maximum.at(room, fid, free)
    return frozenset(faces[i].index for i in np.flatnonzero(room < need))


# -- clamps -----------------------------------------------------------------------------------------

#: mm each jaw is opened by when the jaws are tested against the part (so that their
#: touching the contact faces does not count)
CLAMP_GAP = 0.05


def clamp_poses(
    part: Part,
    cand: Candidate,
    vise: Vise,
    exposed: dict[str, list[str]],
    scene: Scene | None,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    gap: float = CLAMP_GAP,
) -> tuple[list[ClampPose], list[PoseTrial]]:
    """Feasible clamp poses (best first) and every support tried."""
    import shapely
    from shapely.geometry import Polygon

    axis = np.asarray(cand.axis)
    c2p = np.asarray(cand.contact2part)
    sin_tol = math.sin(math.radians(tolerances.angular_deg))
    # support directions: planar faces perpendicular to the axis on the part's extreme plane
    supports = _supports(part, axis, sin_tol, tolerances)
    poses: list[ClampPose] = []
    trials: list[PoseTrial] = []
    if not supports:
        return [], [PoseTrial("all", (("no_floor", "no flat face perpendicular to the closing axis can stand on the vise floor"),))]
    band = vise.grip_band
    center = np.asarray(cand.center)
    # the jaw rectangle (x along the jaws, z up) in the contact (x, z) coordinates
    corners_v = np.array([[-vise.jaw_width / 2, 0.0, 0.0], [vise.jaw_width / 2, 0.0, 0.0],
                          [vise.jaw_width / 2, 0.0, band], [-vise.jaw_width / 2, 0.0, band]])
    frames, jaws = [], []
    for faces, _ in supports:
        down = np.array(faces[0].normal)
        origin = center + (faces[0].offset - float(center @ down)) * down
        v2p = frame(origin, y=axis, z=-down)
        frames.append((v2p, invert(v2p)))
        jaws.append(Polygon(transform_points(compose(invert(c2p), v2p), corners_v)[:, [0, 2]]))
    # every support's jaws on both faces in one overlay call (on the grid as the pads'
    # patches are: a plain overlay rounded, see _overlays)
    regions = np.empty(2 * len(jaws), dtype=object)
    regions[:] = [r for _ in jaws for r in cand.face_regions]
    cut = _overlays(np.array([j for j in jaws for _ in (0, 1)], dtype=object), regions, tolerances.linear_mm * 1e-3)
    for k, ((faces, label), (v2p, p2v), jaw) in enumerate(zip(supports, frames, jaws)):
        failures: list[tuple[str, str]] = []
        patches = cut[2 * k:2 * k + 2]
        depths = []
        for ptc in patches:
            if ptc.is_empty or ptc.area <= tolerances.area_mm2:
                depths.append(0.0)
                continue
            ring = np.vstack([np.asarray(g.exterior.coords) for g in getattr(ptc, "geoms", [ptc]) if g.geom_type == "Polygon"])
            pts3 = transform_points(compose(p2v, c2p), np.column_stack([ring[:, 0], np.zeros(len(ring)), ring[:, 1]]))
            depths.append(float(pts3[:, 2].max() - max(0.0, pts3[:, 2].min())))
        depth = min(depths)
        if depth < vise.min_clamp_depth:
            failures.append(("shallow_clamp", f"standing {label}, the jaws cover {depth:.2f} mm of the faces "
                                              f"(minimum {vise.min_clamp_depth:g} mm)"))
        covered = [f.name for f in faces if f.name in exposed] if exposed else []
        if covered:
            failures.append(("jaw_covers_exposed", f"the floor covers exposed face {', '.join(covered)}"))
        for name, ents in exposed.items():
            if name in cand.faces or name in covered:
                continue
            f = part.face(name)
            if f.kind == "plane" and abs(abs(float(f.normal @ axis)) - 1) < 1 - tolerances.cos_angular + 1e-12:
                # coplanar with a contact face and under a jaw?
                for side, sign in ((0, 1.0), (1, -1.0)):
                    plane_s = float(center @ axis) + sign * cand.width / 2
                    if abs(f.offset * float(f.normal @ axis) - plane_s) <= tolerances.linear_mm:
                        poly = f.polygon(np.zeros(3), *_contact_basis(c2p))
                        poly = shapely.affinity.translate(poly, *_contact_shift(c2p))
                        if poly.intersection(jaw).area > tolerances.area_mm2:
                            failures.append(("jaw_covers_exposed", f"jaw {side + 1} covers exposed face {name}"))
        if scene is not None:
            hit = scene.hits([b for b in vise_boxes(vise, cand.width, gap) if b.name.startswith("jaw")], v2p)
            if hit:
                failures.append(("collision_part", "the part hits " + ", ".join(hit) + " (something stands out of a contact face under the jaw)"))
        if failures:
            trials.append(PoseTrial(label, tuple(failures)))
            continue
        area = (float(patches[0].area), float(patches[1].area))
        com_v = transform_points(p2v, part.centroid[None])[0]
        quality, terms = clamp_quality(part, vise, depth, area, com_v)
        poses.append(ClampPose(candidate=cand.id, part2vise=readonly(p2v), support=tuple(f.name for f in faces),
                               depth=depth, contact_area=area, patches=tuple(patches), quality=quality, terms=terms))
        trials.append(PoseTrial(label, ()))
    # ties go by the support faces' positions in the part, never by their names
    by_name = part.face_by_name
    poses.sort(key=lambda q: (-significant(q.quality), tuple(by_name[n].index for n in q.support)))
    return poses, trials


def _supports(part: Part, axis: np.ndarray, sin_tol: float, tol: Tolerances) -> list[tuple[list, str]]:
    """The supports of a clamp across ``axis``: the outer faces perpendicular to it
    (within ``sin_tol``), grouped by their rounded normal in the part's face order, each
    as (faces, label); kept on the part per axis (a part has few closing axes)."""
    memo = part.__dict__.setdefault("_supports_memo", {})
    key = (np.asarray(axis, dtype=float).tobytes(), sin_tol, tol.linear_mm, tol.area_mm2)
    if key not in memo:
        groups: dict[tuple, list] = {}
        outer, normals, keys = _outer_faces(part, tol)
        if outer:
            for i in np.flatnonzero(np.abs(normals @ axis) <= sin_tol):
                groups.setdefault(keys[i], []).append(outer[i])
        memo[key] = [(faces, "on " + ",".join(f.name for f in faces)) for faces in groups.values()]
    return memo[key]


def _outer_faces(part: Part, tol: Tolerances) -> tuple[list, np.ndarray, list]:
    """The planar faces (of more than the least area) that lie on the part's extreme
    plane along their own normal: those a part can stand on, on a floor; with their
    normals (n, 3) and each normal rounded to 6 decimals (the key that groups them into
    supports).  Kept on the part: a clamp candidate's supports are those among them
    perpendicular to its axis, and finding them per candidate cost a pass over every
    vertex per face (a plate of 1,296 bosses has as many tops on its top plane)."""
    memo = part.__dict__.setdefault("_outer_faces_memo", {})
    key = (tol.linear_mm, tol.area_mm2)
    if key not in memo:
        out = []
        extremes: dict[bytes, float] = {}  # per normal: faces in a plane share a few normals
        for f in part.planar_faces:
            if f.area <= tol.area_mm2:
                continue
            along = np.asarray(f.normal, dtype=float).tobytes()
            extreme = extremes.get(along)
            if extreme is None:
                extreme = extremes[along] = float(np.max(part.vertices @ f.normal))
            if extreme - f.offset <= tol.linear_mm:
                out.append(f)
        normals = np.array([f.normal for f in out], dtype=float).reshape(-1, 3)
        memo[key] = (out, normals, [tuple(np.round(f.normal, 6)) for f in out])
    return memo[key]


#: weights of the clamp quality (and the default clamp score): see docs/scoring.md
CLAMP_WEIGHTS = {"depth": 0.35, "contact": 0.35, "centring": 0.30}


def clamp_quality(part: Part, vise: Vise, depth: float, area, com_vise) -> tuple[float, dict]:
    """The goodness of one clamp pose, 0…100, and its terms (each 0…1).

    depth : clamp depth / the jaws' band above the floor;
    contact : the smaller jaw contact area / the jaw area in that band;
    centring : 1 / (1 + |x| / R), x the centre of mass's offset along the jaws from
        their middle, R the part's radius.
    """
    size = part.radius
    terms = {
        "depth": float(np.clip(depth / vise.grip_band, 0, 1)),
        "contact": float(np.clip(min(area) / (vise.jaw_width * vise.grip_band), 0, 1)),
        "centring": 1.0 / (1.0 + abs(float(com_vise[0])) / max(size, 1e-9)),
    }
    return 100 * sum(CLAMP_WEIGHTS[k] * v for k, v in terms.items()), terms


def _contact_basis(c2p):
    """(u, v) vectors such that projecting a part point gives contact (x, z)."""
    return np.asarray(c2p)[:3, 0], np.asarray(c2p)[:3, 2]


def _contact_shift(c2p):
    o = np.asarray(c2p)[:3, 3]
    return (-float(o @ np.asarray(c2p)[:3, 0]), -float(o @ np.asarray(c2p)[:3, 2]))
