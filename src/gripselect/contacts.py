"""Non-planar contacts: parallel jaws on outer cylinders.

``cylinder`` — across one outer cylinder's diameter: two line contacts on opposite sides
of the cylinder, the closing axis perpendicular to the cylinder's axis.  The closing
direction is free about the axis; candidates are made every 45° (4 per face), counted
from a direction the part's geometry gives (towards its centroid, else along its largest
side face; see ``_reference``), so that they turn with the part.  A solid of revolution
counts from the first part axis (z, then y, then x) not parallel to the cylinder, so a
shaft lying along a part axis gets the horizontal and vertical diameters; lying on its
side, it rolls to the nearest of those directions (``world._snap_roll``).

``cylinder-plane`` — a planar face against the far side of an outer cylinder whose axis
is parallel to the plane: a patch on the plane, a line on the cylinder.

Holes (cylinders with the material outside) are never contacts.  Edges and vertices
are not contacts either: a parallel jaw on an edge is an unstable line contact whose
friction depends on the edge radius the CAD model does not give.

A line contact is modelled as a strip ``LINE_WIDTH`` wide, so that the same polygon
operations and patch mechanics apply (ρ → L/4 for a line of length L).
"""

from __future__ import annotations

import math
from typing import Iterable, Sequence

import numpy as np

from .geometry import axis_label, frame, plane_basis, readonly, transform_points, unit
from .part import Face, Part
from .tolerances import Tolerances

__all__ = ["curved_pairs", "LINE_WIDTH", "CYLINDER_DIRECTIONS"]

#: width of the strip that stands for a line contact (mm)
LINE_WIDTH = 0.5
#: closing directions tried about a cylinder's axis
CYLINDER_DIRECTIONS = 4


#: a centroid nearer a cylinder's axis than this fraction of the part's size counts as on it
ON_AXIS_FRACTION = 0.02


def _reference(axis: np.ndarray, part: Part | None = None, origin: np.ndarray | None = None) -> np.ndarray:
    """The direction (⟂ ``axis``) the closing directions about a cylinder are counted from.

    Taken from the part's own geometry, so that it turns with the part (a rigid motion
    of the part gives the same candidates, moved):

    1. towards the part's centroid from the axis, when the centroid is off the axis by
       more than ON_AXIS_FRACTION of the part's size (a boss on a plate, a pin on a lever);
    2. else along the normal of the largest planar face not square to the axis (a flat
       on a shaft, a flange's side; equal areas: the first such face);
    3. else (a solid of revolution about this axis, where every direction is the same
       by symmetry): the first part axis (z, then y, then x) not parallel to the axis.
    """
    axis = unit(axis)
    if part is not None and origin is not None:
        off = np.asarray(part.centroid, dtype=float) - np.asarray(origin, dtype=float)
        off = off - axis * float(off @ axis)
        if float(np.linalg.norm(off)) > ON_AXIS_FRACTION * part.radius:
            return unit(off)
        best, best_area = None, 0.0
        for f in part.planar_faces:
            n = np.asarray(f.normal, dtype=float)
            p = n - axis * float(n @ axis)
            area = float(f"{f.area:.6g}")
            if float(np.linalg.norm(p)) > 0.5 and area > best_area:
                best, best_area = p, area
        if best is not None:
            return unit(best)
    for e in (np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])):
        p = e - axis * float(e @ axis)
        if np.linalg.norm(p) > 0.5:
            return unit(p)
    return plane_basis(axis)[0]


def _param(face: Face):
    """The face in its unrolled (angle, height) coordinates about its own axis basis:
    (u, v, polygon in (θ·r, z)), θ measured from u towards v."""
    from shapely.geometry import Polygon

    axis, origin, r = np.asarray(face.axis), np.asarray(face.origin), float(face.radius)
    u, v = plane_basis(axis)
    rings = []
    for loop in face.loops:
        d = np.asarray(loop) - origin
        theta = np.unwrap(np.arctan2(d @ v, d @ u))
        rings.append((theta, d @ axis))
    return u, v, rings


def _lines_on_face(face: Face, direction: np.ndarray, tol: Tolerances, unrolled=None) -> list[tuple[float, float]] | None:
    """Height intervals (along the axis) where the face covers the line at angle
    ``direction`` (a unit vector ⟂ axis); None if the face does not reach that angle.
    ``unrolled``: the face's :func:`_unrolled` region, when the caller asks for many
    directions of one face (built once)."""
    from shapely.geometry import LineString

    u, v, region, z_lo, z_hi = unrolled if unrolled is not None else _unrolled(face)
    target = math.atan2(float(direction @ v), float(direction @ u))
    out = []
    for turn in (-2, -1, 0, 1, 2):
        t = target + 2 * math.pi * turn
        line = LineString([(t, z_lo - 1.0), (t, z_hi + 1.0)])
        inter = region.intersection(line)
        for g in getattr(inter, "geoms", [inter]):
            if g.is_empty or g.geom_type != "LineString":
                continue
            ys = [p[1] for p in g.coords]
            if max(ys) - min(ys) > tol.linear_mm:
                out.append((min(ys), max(ys)))
    if not out:
        return None
    return sorted(set(out))


def _unrolled(face: Face):
    """The face unrolled about its axis, for :func:`_lines_on_face`: (u, v, the region
    in (θ, z) as a shapely polygon, lowest z, highest z)."""
    from shapely.geometry import Polygon

    u, v, rings = _param(face)
    # build the unrolled region: two wrapping loops make a band, else a patch
    wraps = []
    for theta, z in rings:
        closing = math.atan2(math.sin(theta[0] - theta[-1]), math.cos(theta[0] - theta[-1]))
        wraps.append(abs(theta[-1] + closing - theta[0]) > math.pi)
    zs = np.concatenate([z for _, z in rings])
    if sum(wraps) >= 2:
        # a full band: every angle is covered between the wrapping loops' heights,
        # minus the non-wrapping loops (holes)
        wz = [z for (t, z), w in zip(rings, wraps) if w]
        lo, hi = min(float(np.mean(wz[0])), float(np.mean(wz[1]))), max(float(np.mean(wz[0])), float(np.mean(wz[1])))
        region = Polygon([(-4 * math.pi, lo), (4 * math.pi, lo), (4 * math.pi, hi), (-4 * math.pi, hi)])
        for (t, z), w in zip(rings, wraps):
            if not w:
                for shift in (-2 * math.pi, 0.0, 2 * math.pi):
                    region = region.difference(Polygon(np.column_stack([t + shift, z])))
    else:
        # the patch may sit anywhere in angle: _lines_on_face tests the target at every turn
        theta, z = rings[0]
        region = Polygon(np.column_stack([theta, z])).buffer(0)
        for t, zz in rings[1:]:
            region = region.difference(Polygon(np.column_stack([t, zz])).buffer(0))
    return u, v, region, float(zs.min()), float(zs.max())


def _intersect(a: list[tuple[float, float]], b: list[tuple[float, float]], tol: float) -> list[tuple[float, float]]:
    out = []
    for a0, a1 in a:
        for b0, b1 in b:
            lo, hi = max(a0, b0), min(a1, b1)
            if hi - lo > tol:
                out.append((lo, hi))
    return out


def _strip(intervals: list[tuple[float, float]], offset: float, width: float = LINE_WIDTH):
    """Thin rectangles along contact x over ``intervals`` (heights relative to ``offset``)."""
    import shapely
    from shapely.geometry import box

    return shapely.union_all([box(lo - offset, -width / 2, hi - offset, width / 2) for lo, hi in intervals])


def curved_pairs(part: Part, tol: Tolerances, kinds: Iterable[str]) -> list[dict]:
    kinds = set(kinds)
    out: list[dict] = []
    cylinders = [f for f in part.faces if f.kind == "cylinder" and f.convex]
    if "cylinder" in kinds:
        for group in coaxial_groups(cylinders, tol):
            out.extend(_across(part, group, tol))
    if "cylinder-plane" in kinds:
        for f in cylinders:
            out.extend(_against_planes(part, f, tol))
    return out


def coaxial_groups(cylinders: Sequence[Face], tol: Tolerances) -> list[list[Face]]:
    """The cylinders grouped by their surface: one axis line and one radius (within the
    tolerances).  A shaft split into two half-cylinders at its seams, or a hub cut by a
    groove, is one group; each group is in face order, groups by their first face."""
    groups: list[list[Face]] = []
    for f in cylinders:
        axis, origin = unit(f.axis), np.asarray(f.origin, dtype=float)
        for g in groups:
            h = g[0]
            ha, ho = unit(h.axis), np.asarray(h.origin, dtype=float)
            off = origin - ho
            off = off - ha * float(off @ ha)
            if (abs(float(f.radius) - float(h.radius)) <= tol.linear_mm and abs(float(axis @ ha)) >= tol.cos_angular
                    and float(np.linalg.norm(off)) <= tol.linear_mm):
                g.append(f)
                break
        else:
            groups.append([f])
    return groups


def _merged(intervals: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Intervals with the overlapping and touching ones joined, in order."""
    out: list[list[float]] = []
    for lo, hi in sorted(intervals):
        if out and lo <= out[-1][1]:
            out[-1][1] = max(out[-1][1], hi)
        else:
            out.append([lo, hi])
    return [(a, b) for a, b in out]


def _across(part: Part, group: Sequence[Face], tol: Tolerances) -> list[dict]:
    """Grips across the diameter of one cylindrical surface: its faces (``group``, see
    coaxial_groups) together, so that a line running from one face onto the next (a
    shaft split at its seams, a hub cut by a groove) is one contact.  Heights are along
    the first face's axis from its origin; the jaw on each side presses on the face that
    carries the most of that side's line."""
    from .raycast import ray_caster

    f = group[0]
    axis, origin, r = unit(f.axis), np.asarray(f.origin), float(f.radius)
    ref = _reference(axis, part, origin)
    other = np.cross(axis, ref)
    out = []
    ray = None
    # each face's unrolled region, and how its own heights map to the first face's
    faces = [(g, _unrolled(g), float((np.asarray(g.origin) - origin) @ axis), 1.0 if float(unit(g.axis) @ axis) > 0 else -1.0)
             for g in group]

    def lines(d):
        """The heights covered at angle d, and the face covering the most of them (or None)."""
        if len(faces) == 1:
            return _lines_on_face(f, d, tol, faces[0][1]), f
        found, best, most = [], None, 0.0
        for g, unrolled, shift, sign in faces:
            iv = _lines_on_face(g, d, tol, unrolled)
            if iv is None:
                continue
            iv = [tuple(sorted((shift + sign * a, shift + sign * b))) for a, b in iv]
            found += iv
            length = sum(b - a for a, b in iv)
            if length > most:
                best, most = g, length
        return (_merged(found) if found else None), best

    for k in range(CYLINDER_DIRECTIONS):
        t = math.pi * k / CYLINDER_DIRECTIONS
        d = math.cos(t) * ref + math.sin(t) * other
        near, near_face = lines(d)
        far, far_face = lines(-d)
        if near is None or far is None:
            continue
        both = _intersect(near, far, tol.linear_mm)
        if not both:
            continue
        if near_face.index > far_face.index:
            # the lower-indexed face first, and the closing axis its outward normal
            d, near_face, far_face = -d, far_face, near_face
        lo = min(a for a, _ in both)
        hi = max(b for _, b in both)
        mid = (lo + hi) / 2
        center = origin + axis * mid
        c2p = frame(center, x=axis, y=d)
        strip = _strip(both, mid)
        if ray is None:
            ray = ray_caster(part)
        fill = ray.inside_fraction(center, d, -r, r, nudges=[axis * 3.1e-4, axis * -5.7e-4])
        if fill <= 0:
            continue
        out.append({
            "faces": (near_face.name, far_face.name),
            "face_indices": (near_face.index, far_face.index),
            "order": k,
            "kind": "cylinder",
            "axis": readonly(d),
            "width": 2 * r,
            "center": readonly(center),
            "contact2part": readonly(c2p),
            "overlap": strip,
            "overlap_area": float(strip.area),
            "label": axis_label(d, tol.cos_angular),
            "fill": float(fill),
            "face_regions": (strip, strip),
            "meta": {"line_length_mm": float(sum(b - a for a, b in both)), "radius_mm": r, "line": (True, True)},
        })
    return out


def _against_planes(part: Part, cyl: Face, tol: Tolerances) -> list[dict]:
    import shapely

    from .raycast import ray_caster

    axis, origin, r = unit(cyl.axis), np.asarray(cyl.origin), float(cyl.radius)
    sin_tol = math.sin(math.radians(tol.angular_deg))
    out = []
    ray = None
    unrolled = None
    seen: dict[tuple, list | None] = {}  # the cylinder's lines per plane normal (machined parts repeat a few)
    for p in part.planar_faces:
        n = np.asarray(p.normal)
        if abs(float(n @ axis)) > sin_tol:
            continue
        # the cylinder's far tangent line, behind the plane (on its material side)
        far = origin - r * n
        width = float(p.offset - far @ n)
        if width <= tol.linear_mm:
            continue
        key = tuple(np.round(n, 12))
        if key not in seen:
            unrolled = unrolled or _unrolled(cyl)
            seen[key] = _lines_on_face(cyl, -n, tol, unrolled)
        lines = seen[key]
        if lines is None:
            continue
        first_is_plane = p.index < cyl.index
        axis_c = n if first_is_plane else -n
        # contact frame at the mid-plane: x along the cylinder axis, y = closing axis
        mid_s = float(p.offset) - width / 2
        lo = min(a for a, _ in lines)
        hi = max(b for _, b in lines)
        center_line = far + axis * ((lo + hi) / 2)
        center = center_line + n * (mid_s - float(center_line @ n))
        c2p = frame(center, x=axis, y=axis_c)
        # the plane's own region in the same coordinates; first its outer loop's bounding
        # box against the strip's, which drops most planes of a machined part at once
        u_c, v_c = np.asarray(c2p)[:3, 0], np.asarray(c2p)[:3, 2]
        outer = np.asarray(p.loops[0], dtype=float) - center
        pu, pv = outer @ u_c, outer @ v_c
        half = (hi - lo) / 2
        if (pu.max() < -half - tol.linear_mm or pu.min() > half + tol.linear_mm
                or pv.max() < -LINE_WIDTH or pv.min() > LINE_WIDTH):
            continue
        strip = _strip(lines, (lo + hi) / 2)
        plane_region = p.polygon(np.asarray(c2p)[:3, 3], u_c, v_c)
        overlap = plane_region.intersection(strip, grid_size=tol.linear_mm * 1e-3)
        if overlap.is_empty or overlap.area <= tol.area_mm2 * 1e-3:
            continue
        if ray is None:
            ray = ray_caster(part)
        probe = overlap.representative_point()
        q = center + probe.x * u_c + probe.y * v_c
        fill = ray.inside_fraction(q - n * float(q @ n), n, float(p.offset) - width, float(p.offset))
        if fill <= 0:
            continue
        faces = (p, cyl) if first_is_plane else (cyl, p)
        regions = (plane_region, strip) if first_is_plane else (strip, plane_region)
        out.append({
            "faces": (faces[0].name, faces[1].name),
            "face_indices": (faces[0].index, faces[1].index),
            "kind": "cylinder-plane",
            "axis": readonly(axis_c),
            "width": width,
            "center": readonly(center),
            "contact2part": readonly(c2p),
            "overlap": overlap,
            "overlap_area": float(overlap.area),
            "label": axis_label(axis_c, tol.cos_angular),
            "fill": float(fill),
            "face_regions": regions,
            "meta": {"line_length_mm": float(sum(b - a for a, b in lines)), "radius_mm": r,
                     "line": (False, True) if first_is_plane else (True, False)},
        })
    return out
