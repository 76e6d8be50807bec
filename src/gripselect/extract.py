"""EXTRACTOR: the pairs of contact regions a parallel-jaw device can close on.

A planar candidate is a pair of planar faces that

1. have antiparallel outward normals (within ``Tolerances.angular_deg``);
2. have material between them: each lies on the material side of the other (the
   distance between the planes, measured against the first face's normal, is
   positive) and a ray across the pair, through the overlap, runs inside the solid
   for part of its length (``fill`` > 0);
3. truly overlap: the intersection of their projections, holes respected, has an area.

Pairing is done per direction, not over all pairs of faces: normals go into a k-d tree,
faces with parallel normals are grouped, each group meets its antiparallel group, and
within a meeting the projected polygons go into an STR-tree so that only faces whose
projections touch are compared.  The cost is O(n log n) plus the number of overlapping
pairs.

Candidates are numbered in the thesis' order: by the index of their first face, then of
their second.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np

from .geometry import axis_label, frame, plane_basis, readonly, transform_points
from .part import Face, Part
from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ["Candidate", "extract", "CANDIDATE_KINDS"]

CANDIDATE_KINDS = ("planar", "cylinder", "cylinder-plane")


@dataclass(frozen=True, eq=False)
class Candidate:
    """A theoretical grip (or clamp) configuration.

    id : 1…n in the thesis' order.
    faces : the two contact faces' names, the lower-indexed first.
    kind : ``planar`` (two planar faces), ``cylinder`` (across one outer cylinder's
        diameter) or ``cylinder-plane``.
    axis : (3,) unit closing axis, the outward normal of ``faces[0]`` at the contact.
        Jaw 1 presses on faces[0] along -axis, jaw 2 on faces[1] along +axis.
    width : mm, the distance between the contacts along the axis.
    center : (3,) mm, the overlap's centroid, midway between the contacts.
    contact2part : (4, 4) frame at ``center`` with y = axis; its x and z axes span the
        contact plane.  The overlap is given in its (x, z) coordinates.
    overlap : shapely Polygon/MultiPolygon (x, z) mm: where both contacts face each
        other.  For line contacts (cylinders) a thin strip along the line.
    overlap_area : mm².
    label : orientation label of the contact plane (``x-y``, ``y-z``, ``z-x``, ``oblique``).
    fill : 0…1, the fraction of the closing segment through a point of the overlap that
        runs inside the solid (1 for a solid block, less across a slot or pocket).
    face_regions : each contact face's own region in the same (x, z) coordinates, for
        placing pads that overhang the overlap.
    """

    id: int
    faces: tuple[str, str]
    kind: str
    axis: np.ndarray
    width: float
    center: np.ndarray
    contact2part: np.ndarray
    overlap: object
    overlap_area: float
    label: str
    fill: float
    face_regions: tuple[object, object] = field(default=(None, None))
    face_indices: tuple[int, int] = (0, 0)
    meta: dict = field(default_factory=dict)

    @property
    def name(self) -> str:
        return f"{self.faces[0]} & {self.faces[1]}"

    def __repr__(self) -> str:
        ax = ", ".join(f"{x:.3g}" for x in np.asarray(self.axis).ravel())
        return (f"<Candidate #{self.id} {self.name} {self.kind}, width {self.width:.4g} mm, axis ({ax}), "
                f"overlap {self.overlap_area:.4g} mm²>")

    def overlap_loops(self) -> list[list[list[float]]]:
        """The overlap's boundary loops as 3-D points (mm) in the part frame, mid-plane."""
        loops = []
        geoms = getattr(self.overlap, "geoms", [self.overlap])
        for g in geoms:
            if g.is_empty or g.geom_type != "Polygon":
                continue
            for ring in [g.exterior, *g.interiors]:
                xz = np.asarray(ring.coords)[:-1]
                local = np.column_stack([xz[:, 0], np.zeros(len(xz)), xz[:, 1]])
                loops.append(transform_points(self.contact2part, local).tolist())
        return loops


def extract(part: Part, tolerances: Tolerances = DEFAULT_TOLERANCES, *, kinds: Iterable[str] = ("planar",),
            stats: dict | None = None, max_width: float | None = None, room=None) -> list[Candidate]:
    """Every candidate of the requested kinds on ``part``, numbered in the thesis' order.

    stats : if given, filled with ``planar_faces``, ``meetings`` (direction cells met),
        ``pairs_tested`` (face pairs whose projections' boxes touch, the pairs
        actually compared), ``too_wide`` (pairs left out by ``max_width``),
        ``no_room_faces`` and ``no_room_pairs`` (faces found by ``room`` and the pairs
        of theirs left out).
    max_width : leave out pairs wider than this (mm): no device could close on them.
        On big parts the pairs across many features outnumber the useful ones.
    room : ``room(faces) -> indices`` of the faces (of those planar faces) no finger or
        jaw fits in front of (the planner's, :func:`gripselect.poses.faces_without_room`).
        Asked only when the pairs whose projections touch outnumber the faces in them
        ROOM_PAIRS_PER_FACE times (a row of features a slot apart: the pairs across it
        grow as the cube of its length); their pairs are then left out.
    """
    kinds = tuple(kinds)
    found: list[dict] = []
    stats = stats if stats is not None else {}
    stats["too_wide"] = 0
    if "planar" in kinds:
        found.extend(_planar_pairs(part, tolerances, stats, max_width, room))
    extra = [k for k in kinds if k != "planar"]
    if extra:
        from . import contacts

        curved = contacts.curved_pairs(part, tolerances, extra)
        if max_width is not None:
            stats["too_wide"] += sum(1 for c in curved if c["width"] > max_width + tolerances.linear_mm)
            curved = [c for c in curved if c["width"] <= max_width + tolerances.linear_mm]
        found.extend(curved)
    found.sort(key=lambda c: (c["face_indices"][0], c["face_indices"][1], c.pop("order", 0)))
    return [Candidate(id=i + 1, **c) for i, c in enumerate(found)]


# -- planar pairs -----------------------------------------------------------------------------


#: ``extract(room=…)`` is asked only when the face pairs to compare number more than this
#: many per face in them (a machined part has about one; a plate of 24 × 24 bosses 3 mm
#: apart, ten)
ROOM_PAIRS_PER_FACE = 4


def _planar_pairs(part: Part, tol: Tolerances, stats: dict, max_width: float | None = None, room=None) -> list[dict]:
    """Planar candidates, found per direction cell rather than over all pairs.

    Unit normals are hashed into a grid of cubes with side = the chord of the angular
    tolerance.  A face's antiparallel partners lie in the 27 cells around the cell of
    its reversed normal, so each (cell, partner cell) meeting is handled once, with an
    STR-tree over the partner cell's projected polygons.
    """
    faces = [f for f in part.planar_faces if f.area > tol.area_mm2]
    stats.update(planar_faces=len(faces), meetings=0, pairs_tested=0, no_room_faces=0, no_room_pairs=0)
    if len(faces) < 2:
        return []
    normals = np.array([f.normal for f in faces])
    h = 2.0 * math.sin(math.radians(tol.angular_deg) / 2.0) + 1e-12
    keys = [tuple(k) for k in np.floor(normals / h).astype(np.int64)]
    cells: dict[tuple, list[int]] = {}
    for i, key in enumerate(keys):
        cells.setdefault(key, []).append(i)
    meetings: dict[tuple, None] = {}
    offsets = [(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)]
    for key, members in cells.items():
        targets = {tuple(k) for k in np.floor(-normals[members] / h).astype(np.int64)}
        for t in targets:
            for o in offsets:
                other = (t[0] + o[0], t[1] + o[1], t[2] + o[2])
                if other in cells and other != key:
                    meetings[(min(key, other), max(key, other))] = None
    from .raycast import ray_caster

    ray = ray_caster(part)
    out: list[dict] = []
    stats["meetings"] = len(meetings)
    met = [_touching(faces, cells[ka], cells[kb], _mean_direction(normals[cells[ka]])) for ka, kb in meetings]
    stats["pairs_tested"] = sum(int(m[-1].shape[1]) for m in met)
    if room is not None and met:
        # the faces in the pairs, by their position in ``faces``
        touched = np.unique(np.concatenate([np.concatenate([np.asarray(ga)[pairs[0]], np.asarray(gb)[pairs[1]]])
                                            for ga, gb, _, _, _, _, _, pairs in met]))
        if stats["pairs_tested"] > ROOM_PAIRS_PER_FACE * len(touched):
            no_room = room([faces[i] for i in touched])
            if no_room:
                stats["no_room_faces"] = len(no_room)
                left = np.array([f.index in no_room for f in faces])
                kept = []
                for ga, gb, direction, u, v, polys_a, polys_b, pairs in met:
                    keep = ~(left[np.asarray(ga)[pairs[0]]] | left[np.asarray(gb)[pairs[1]]])
                    stats["no_room_pairs"] += int(np.count_nonzero(~keep))
                    kept.append((ga, gb, direction, u, v, polys_a, polys_b, pairs[:, keep]))
                met = kept
    for m in met:
        out.extend(_meet(part, faces, *m, tol, ray, stats, max_width))
    return out


def _mean_direction(normals: np.ndarray) -> np.ndarray:
    m = normals.sum(axis=0)
    n = np.linalg.norm(m)
    return m / n if n > 0 else normals[0]


def _touching(faces: Sequence[Face], ga, gb, direction: np.ndarray):
    """A meeting's faces projected once on the plane across ``direction``, and the pairs
    (2, k: positions in ga, gb) whose projections' boxes touch, from an STR-tree:
    (ga, gb, direction, u, v, polys_a, polys_b, pairs)."""
    import shapely

    u, v = plane_basis(direction)
    origin = np.zeros(3)
    polys_a = [faces[i].polygon(origin, u, v) for i in ga]
    polys_b = [faces[j].polygon(origin, u, v) for j in gb]
    pairs = shapely.STRtree(polys_b).query(polys_a)
    return ga, gb, direction, u, v, polys_a, polys_b, pairs


def _meet(part: Part, faces: Sequence[Face], ga, gb, direction: np.ndarray, u, v, polys_a, polys_b, pairs,
          tol: Tolerances, ray, stats: dict, max_width: float | None = None) -> list[dict]:
    """All planar candidates between a group facing +direction and one facing -direction,
    from the pairs :func:`_touching` found; the fill rays and the transforms are batched
    over the meeting.
    """
    cos_tol = tol.cos_angular
    found = []
    for ka, kb in zip(pairs[0].tolist(), pairs[1].tolist()):
        fa, fb = faces[ga[ka]], faces[gb[kb]]
        pa, pb = polys_a[ka], polys_b[kb]
        if pa.is_empty or float(fa.normal @ fb.normal) > -cos_tol:
            continue  # groups chain; the pair itself must be antiparallel
        if fa.index < fb.index:
            first, second, p_first, p_second = fa, fb, pa, pb
        else:
            first, second, p_first, p_second = fb, fa, pb, pa
        axis = np.array(first.normal)
        s_first = float(first.centroid @ axis)
        width = s_first - float(second.centroid @ axis)
        if width <= tol.linear_mm:
            continue  # not on each other's material side (a slot's walls)
        if max_width is not None and width > max_width + tol.linear_mm:
            stats["too_wide"] += 1
            continue
        # snap-rounded overlay: GEOS can lose an overlap between polygons whose
        # vertices differ by 1e-15 (measured: a∩b empty while b∩a is whole)
        inter = _polygonal(pa.intersection(pb, grid_size=tol.linear_mm * 1e-3))
        if inter.is_empty or inter.area <= tol.area_mm2:
            continue
        found.append((first, second, axis, s_first, width, inter, p_first, p_second))
    if not found:
        return []
    fills = _fills(ray, found, u, v, direction)
    out = []
    for (first, second, axis, s_first, width, inter, p_first, p_second), fill in zip(found, fills):
        if fill > 0.0:
            out.append(_characterise(first, second, axis, s_first, width, inter, p_first, p_second, u, v, direction, tol, fill))
    return out


def _polygonal(geom):
    import shapely
    from shapely.geometry import Polygon

    if geom.geom_type in ("Polygon", "MultiPolygon"):
        return geom
    polys = [g for g in getattr(geom, "geoms", []) if g.geom_type in ("Polygon", "MultiPolygon")]
    return shapely.union_all(polys) if polys else Polygon()


_NUDGES = ((3.1830988e-4, 5.772157e-4), (-6.180340e-4, 2.718282e-4), (4.142136e-4, -7.320508e-4))


def _fills(ray, found, u, v, direction) -> list[float]:
    """For each pair: the fraction of its closing segment inside the solid, through an
    interior point of its overlap; all rays of the meeting in one batch.

    A line through mesh edges can break the in/out parity: such a probe is nudged by a
    fraction of a micrometre, staying in the overlap, and cast again on its own.
    """
    import shapely
    from shapely.geometry import Point

    inters = [f[5] for f in found]
    probes = shapely.point_on_surface(inters)
    xy = shapely.get_coordinates(probes)
    pts = xy[:, :1] * u + xy[:, 1:2] * v  # (k, 3) in the plane through the origin
    d = np.asarray(direction, dtype=float)
    out = []
    for (first, second, axis, s_first, width, inter, _, _), hits, (px, py), p in zip(found, ray.crossings(pts, d), xy, pts):
        sign = 1.0 if float(axis @ d) > 0 else -1.0
        if len(hits) % 2:
            nudges = [du * u + dv * v for du, dv in _NUDGES if inter.contains(Point(px + du, py + dv))]
            out.append(ray.inside_fraction(p, axis, s_first - width, s_first, nudges=nudges))
            continue
        # s along the axis = sign × s along the direction
        lo, hi = sorted((sign * (s_first - width), sign * s_first))
        inside = 0.0
        for a, b in zip(hits[0::2], hits[1::2]):
            x0, x1 = max(a, lo), min(b, hi)
            if x1 > x0:
                inside += x1 - x0
        out.append(min(1.0, inside / width))
    return out


def _characterise(first: Face, second: Face, axis, s_first, width, inter_uv, p_first, p_second, u, v, direction,
                  tol: Tolerances, fill: float) -> dict:
    """Turn an overlap found in the (u, v) basis of ``direction`` into candidate data."""
    from shapely import affinity

    mid = s_first - width / 2
    c2 = inter_uv.centroid
    # the candidate frame: y = axis, x ≈ u, z = x × y (= ∓v)
    center = c2.x * u + c2.y * v + direction * (float(direction @ axis) * mid)
    c2p = frame(center, x=u, y=axis)
    # (u, v) → (x, z) of the frame relative to the centre: x = u - cx, z = ±(v - cy)
    zx = 1.0 if float(c2p[:3, 2] @ v) > 0 else -1.0
    matrix = [1.0, 0.0, 0.0, zx, -c2.x, -zx * c2.y]
    return {
        "faces": (first.name, second.name),
        "face_indices": (first.index, second.index),
        "kind": "planar",
        "axis": readonly(axis),
        "width": float(width),
        "center": readonly(center),
        "contact2part": readonly(c2p),
        "overlap": affinity.affine_transform(inter_uv, matrix),
        "overlap_area": float(inter_uv.area),
        "label": axis_label(axis, tol.cos_angular),
        "fill": float(fill),
        "face_regions": (affinity.affine_transform(p_first, matrix), affinity.affine_transform(p_second, matrix)),
    }
