"""Where the part is: its resting pose on the table, resolved against the part.

The table is the world plane z = 0, its normal world +z.  ``--rest-on`` names what
points down onto the table, in the part frame: a planar face (its outward normal
points down), or a direction (``-z``, ``0,0,-1``).  The part is turned so that
direction points to world -z, turned by the setup's yaw about world z, and put down so
that its lowest point touches z = 0 with its centroid over the setup's (x, y).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from .errors import ReadError, SetupError
from .geometry import compose, readonly, rotation_between, transform_points, unit
from .part import Part
from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ["Placement", "place", "parse_direction", "StablePose", "stable_poses"]

_NAMED = {
    "x": (1, 0, 0), "+x": (1, 0, 0), "-x": (-1, 0, 0),
    "y": (0, 1, 0), "+y": (0, 1, 0), "-y": (0, -1, 0),
    "z": (0, 0, 1), "+z": (0, 0, 1), "-z": (0, 0, -1),
}


@dataclass(frozen=True)
class Placement:
    """The part on the table.

    down : (3,) unit, part frame: the direction that points onto the table.
    up : (3,) unit, part frame: the table normal (= -down).
    part2world : (4, 4) frame; the table top is world z = 0.
    rest : what was asked (``f4``, ``-z``, …) and ``faces``, the faces lying on the table.
    probability : for computed stable poses, the pose's probability (else None).
    """

    down: np.ndarray
    up: np.ndarray
    part2world: np.ndarray
    rest: str
    faces: tuple[str, ...]
    probability: float | None = None

    def to_world(self, points: np.ndarray) -> np.ndarray:
        return transform_points(self.part2world, points)

    def __repr__(self) -> str:
        d = ", ".join(f"{x:.3g}" for x in np.asarray(self.down, dtype=float).ravel())
        prob = "" if self.probability is None else f", probability {self.probability:.3f}"
        return f"<Placement rest {self.rest!r} on {', '.join(self.faces) or 'no face'}, down ({d}){prob}>"


def parse_direction(text: str) -> np.ndarray | None:
    """``-z``, ``+x`` or ``0,0,-1`` → unit vector; None when it is not a direction."""
    t = text.strip().lower()
    if t in _NAMED:
        return np.array(_NAMED[t], dtype=float)
    parts = [p for p in re.split(r"[,\s]+", t) if p]
    if len(parts) == 3:
        try:
            v = np.array([float(p) for p in parts])
        except ValueError:
            return None
        if not np.isfinite(v).all() or np.linalg.norm(v) < 1e-12:
            raise SetupError(f"--rest-on {text!r}: a direction must be finite and non-zero")
        return unit(v)
    return None


@dataclass(frozen=True)
class StablePose:
    """A way the part can rest on the table.

    down : (3,) unit, part frame, pointing onto the table.
    probability : the chance of landing this way when dropped (quasi-static: the
        fraction of orientations that roll into it), 0…1.
    faces : the faces lying on the table (a curved face gathers all the rolling
        positions on it; ``down`` is then the most probable of them).
    """

    down: np.ndarray
    probability: float
    faces: tuple[str, ...]
    margin: float = 0.0
    planar: bool = False

    @property
    def label(self) -> str:
        return "+".join(self.faces) if self.faces else "(" + ",".join(f"{x:.3f}" for x in self.down) + ")"


def stable_poses(part: Part, tolerances: Tolerances = DEFAULT_TOLERANCES) -> list[StablePose]:
    """The part's stable resting poses on a flat table, most probable first.

    The quasi-static model of Goldberg et al. ("Part pose statistics", 1999), on the
    convex hull with the part's real centre of mass: each hull triangle first meets the
    table with the probability of its solid angle seen from the centre of mass; a
    triangle the centre of mass does not stand over topples across the edge it leans
    past, until it reaches one it stands on (:func:`_quasi_static`, array work; the
    same model and answers as ``trimesh.poses.compute_stable_poses``, which loops in
    Python).  Poses that rest on the same faces are then gathered (a cylinder lying on
    its side gives one pose, not one per facet of its hull).
    """
    com = np.asarray(part.centroid, dtype=float)
    hull = part.trimesh.convex_hull
    # the model needs the centre of mass inside the hull: only an inconsistent model
    # has it outside (trimesh loops forever there)
    if not np.all(np.einsum("ij,ij->i", com - hull.triangles_center, hull.face_normals) < 0):
        raise ReadError(
            f"the part's centre of mass ({', '.join(f'{x:.6g}' for x in com)}) mm lies outside the convex hull of its "
            "mesh: the model is inconsistent (its mesh and its exact mass properties disagree), so its stable poses "
            "cannot be computed; repair the part, or give the face it rests on (--rest-on fN)",
            path=part.source or None,
        )
    downs, probs = _quasi_static(hull, com)
    groups: dict[tuple[str, ...], list] = {}
    order: list[tuple[str, ...]] = []
    verts = np.asarray(part.vertices, dtype=float)
    tri_idx = np.asarray(part.triangles)
    tris = verts[tri_idx]
    normals = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    real = np.linalg.norm(normals, axis=1) > 0
    scale = max(1.0, float(np.ptp(verts, axis=0).max()))
    tol = max(tolerances.linear_mm, 1e-6 * scale)
    face_of = np.asarray(part.triangle_face)
    # which vertices touch the table in each pose: (n, 64) at a time keeps memory flat
    for start in range(0, len(downs), 64):
        block = downs[start:start + 64]
        h = verts @ block.T  # (n, k)
        near = h >= h.max(axis=0) - tol
        for j in range(len(block)):
            on = near[:, j][tri_idx].all(axis=1)
            hit = np.unique(face_of[on & real])
            if not len(hit):
                hit = np.unique(face_of[near[:, j][tri_idx].any(axis=1)])
            faces = tuple(part.faces[i].name for i in hit)
            if faces not in groups:
                groups[faces] = []
                order.append(faces)
            groups[faces].append((float(probs[start + j]), block[j]))
    out = []
    for faces in order:
        items = groups[faces]
        total = sum(p for p, _ in items)
        best = max(items, key=lambda x: x[0])[1]
        planar = [part.face(n) for n in faces if part.face(n).kind == "plane"]
        if len(faces) == 1 and planar:
            best = np.asarray(planar[0].normal)
        elif len(faces) == 1 and part.face(faces[0]).kind == "cylinder":
            top = max(p for p, _ in items)
            best = _snap_roll(part, part.face(faces[0]), [d for p, d in items if p >= top - 1e-9])
        on_plane = bool(planar) and len(faces) == 1
        out.append(StablePose(down=readonly(unit(best)), probability=total, faces=faces,
                              margin=stability_margin(part, best, tolerances), planar=on_plane))
    out.sort(key=lambda sp: (-round(sp.probability, 9), sp.faces))
    return out


def _quasi_static(hull, com: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rest directions (k, 3) (outward normals of the hull triangles the part
    rests on, pointing onto the table) and their probabilities (k,), most probable
    first, for a convex hull (a watertight ``trimesh.Trimesh``) and a centre of mass
    inside it.

    Each triangle's chance of meeting the table first is its solid angle seen from the
    centre of mass over 4π (Van Oosterom and Strackee's formula).  A triangle the
    centre of mass does not project into topples across the edge whose wedge (the
    triangle's centroid, the edge's ends, along the normal) holds the projection; the
    chance flows down those links (pointer doubling) to the triangles that stand.
    Directions equal to 3 decimals are one pose, as in trimesh."""
    from trimesh.triangles import points_to_barycentric

    tri = np.asarray(hull.triangles, dtype=float)  # (F, 3, 3)
    n = np.asarray(hull.face_normals, dtype=float)
    F = len(tri)
    a, b, c = (tri[:, k] - com for k in range(3))
    la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
    num = np.abs(np.einsum("ij,ij->i", a, np.cross(b, c)))
    den = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", a, c) * lb
           + np.einsum("ij,ij->i", b, c) * la)
    prob = 2.0 * np.arctan2(num, den) / (4.0 * np.pi)
    dist = np.einsum("ij,ij->i", n, com - tri[:, 0])
    proj = com - dist[:, None] * n
    unstable = np.any(points_to_barycentric(tri, proj) < 0, axis=1)
    # the neighbour across each of a triangle's three edges
    faces = np.asarray(hull.faces)
    nv = int(faces.max()) + 1
    adj = np.asarray(hull.face_adjacency)
    adj_edges = np.sort(np.asarray(hull.face_adjacency_edges), axis=1)
    keys = adj_edges[:, 0] * nv + adj_edges[:, 1]
    order = np.argsort(keys)
    keys = keys[order]
    succ = np.arange(F)
    idx = np.flatnonzero(unstable)
    if len(idx):
        cen = tri[idx].mean(axis=1)
        nn = n[idx]
        p = proj[idx]
        score = np.full((len(idx), 3), -np.inf)
        across = np.zeros((len(idx), 3), dtype=int)
        for k in range(3):
            i1, i2 = faces[idx, k], faces[idx, (k + 1) % 3]
            v1, v2 = hull.vertices[i1], hull.vertices[i2]
            # orient the edge counter-clockwise about the normal, as seen from outside
            flip = np.einsum("ij,ij->i", np.cross(v1 - cen, v2 - cen), nn) < 0
            v1, v2 = np.where(flip[:, None], v2, v1), np.where(flip[:, None], v1, v2)
            o1 = _orient(cen, v1, v1 + nn, p)
            o2 = _orient(cen, v2 + nn, v2, p)
            e = np.sort(np.stack([i1, i2], axis=1), axis=1)
            want = e[:, 0] * nv + e[:, 1]
            at = np.clip(np.searchsorted(keys, want), 0, max(len(keys) - 1, 0))
            found = (keys[at] == want) if len(keys) else np.zeros(len(idx), dtype=bool)
            pair = adj[order[at]] if len(keys) else np.zeros((len(idx), 2), dtype=int)
            across[:, k] = np.where(pair[:, 0] == idx, pair[:, 1], pair[:, 0])
            # (an edge with no neighbour, in a hull that is not closed, is never crossed)
            score[:, k] = np.where(found, np.minimum(o1, o2), -np.inf)
        # the edge whose wedge holds the projection (the nearest one, numerically)
        pick = np.argmax(score, axis=1)
        crossed = np.isfinite(score[np.arange(len(idx)), pick])
        succ[idx[crossed]] = across[np.arange(len(idx)), pick][crossed]
    root = succ.copy()
    for _ in range(max(1, int(np.ceil(np.log2(F + 1)))) + 1):
        root = root[root]
    total = np.bincount(root, weights=prob, minlength=F)
    sinks = np.flatnonzero(total > 0)
    merged: dict[tuple, list] = {}
    for s in sinks:
        key = tuple(np.around(n[s], decimals=3))
        if key in merged:
            merged[key][1] += total[s]
        else:
            merged[key] = [n[s], total[s]]
    downs = np.array([v[0] for v in merged.values()]).reshape(-1, 3)
    probs = np.array([v[1] for v in merged.values()], dtype=float)
    first = np.argsort(-probs, kind="stable")
    return downs[first], probs[first]


def _orient(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Row-wise orientation of d against the plane through a, b, c: det[a−d, b−d, c−d]
    (positive above)."""
    return np.einsum("ij,ij->i", a - d, np.cross(b - d, c - d))


#: ``--rest-on auto`` takes a pose flat on a planar face over the most probable one when
#: it is at least 1 / REST_PREFERENCE_FACTOR as probable and stands more stably (a
#: larger margin): people lay a flange on its face, not rolling on its rim and hub
REST_PREFERENCE_FACTOR = 1.25


def stability_margin(part: Part, down: np.ndarray, tolerances: Tolerances = DEFAULT_TOLERANCES) -> float:
    """How stably the part stands resting along ``down`` (part frame, onto the table):
    the smallest distance from the centre of mass's projection to the edge of the
    support polygon (the convex hull of the points on the table), over the centre of
    mass's height above the table; 0 for a line or point of support (a part rolling on
    a cylinder), negative when the projection falls outside (not a rest at all).
    Dimensionless: tan of the tilt that would topple it."""
    import shapely
    from shapely.geometry import Point

    from .geometry import plane_basis

    d = unit(np.asarray(down, dtype=float))
    h = part.vertices @ d
    top = float(h.max())
    scale = max(1.0, float(np.ptp(part.vertices, axis=0).max()))
    on = part.vertices[h >= top - max(tolerances.linear_mm, 1e-6 * scale)]
    u, v = plane_basis(d)
    hull = shapely.multipoints(np.column_stack([on @ u, on @ v])).convex_hull  # one array, not a point object each
    height = top - float(part.centroid @ d)
    if hull.geom_type != "Polygon" or hull.area <= tolerances.area_mm2 or height <= 0:
        return 0.0
    c = Point(float(part.centroid @ u), float(part.centroid @ v))
    dist = float(hull.exterior.distance(c))
    return (dist if hull.contains(c) else -dist) / height


def preferred_pose(poses: list[StablePose]) -> StablePose:
    """The pose ``--rest-on auto`` uses: the most probable, unless a pose flat on a
    planar face is within REST_PREFERENCE_FACTOR of its probability and has a larger
    stability margin (then the most probable such pose)."""
    best = poses[0]
    if best.planar:
        return best
    for sp in poses[1:]:
        if sp.planar and sp.probability * REST_PREFERENCE_FACTOR >= best.probability and sp.margin > best.margin:
            return sp
    return best


def _snap_roll(part, face, downs) -> np.ndarray:
    """A part lying on a cylinder can roll: take, of the directions the cylinder
    candidates use (every 45° about the axis, see contacts.py), the one nearest the
    most probable rolling position, so that one of those candidates closes
    horizontally.  ``downs`` are the most probable positions; when several are equally
    probable (a solid of revolution: every roll the same), the direction counted first
    from the cylinder's reference wins, so the answer does not hang on the order in
    which the hull's facets were found."""
    from .contacts import CYLINDER_DIRECTIONS, _reference

    axis = unit(face.axis)
    ref = _reference(axis, part, np.asarray(face.origin))
    other = np.cross(axis, ref)
    options = []
    for k in range(2 * CYLINDER_DIRECTIONS):
        t = np.pi * k / CYLINDER_DIRECTIONS
        options.append(np.cos(t) * ref + np.sin(t) * other)
    options = np.array(options)
    return options[min(int(np.argmax(options @ d)) for d in np.atleast_2d(downs))]


def place(
    part: Part,
    rest_on: str | np.ndarray,
    *,
    yaw_deg: float = 0.0,
    position_mm: tuple[float, float] = (0.0, 0.0),
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    probability: float | None = None,
) -> Placement:
    """Resolve ``rest_on`` (a face, entity, direction text or (3,) vector) into a :class:`Placement`."""
    if isinstance(rest_on, np.ndarray):
        direction = unit(rest_on)
        rest_on = ",".join(f"{x:.6g}" for x in direction)
    else:
        direction = parse_direction(rest_on)
    if direction is None:
        faces = part.resolve(rest_on)
        planar = [part.face(n) for n in faces if part.face(n).kind == "plane"]
        if not planar:
            raise SetupError(
                f"--rest-on {rest_on}: {', '.join(faces)} {'is' if len(faces) == 1 else 'are'} not planar; "
                "give a planar face or a direction such as -z or 0,0,-1"
            )
        normals = np.array([f.normal for f in planar])
        total = normals.sum(axis=0)
        if float(np.linalg.norm(total)) < 1e-6:  # faces facing every way (a shell's): the normals cancel
            raise SetupError(f"--rest-on {rest_on}: its faces are not coplanar-facing; name one face")
        direction = unit(total)
        if np.min(normals @ direction) < tolerances.cos_angular:
            raise SetupError(f"--rest-on {rest_on}: its faces are not coplanar-facing; name one face")
    down = unit(direction)
    up = -down
    rot = rotation_between(down, np.array([0.0, 0.0, -1.0]))
    yaw = math.radians(yaw_deg)
    c, s = math.cos(yaw), math.sin(yaw)
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    rot = rz @ rot
    turned = part.vertices @ rot.T
    centroid = rot @ part.centroid
    t = np.array([position_mm[0] - centroid[0], position_mm[1] - centroid[1], -turned[:, 2].min()])
    part2world = np.eye(4)
    part2world[:3, :3] = rot
    part2world[:3, 3] = t
    # the faces that lie on the table: planar, facing down, at the lowest level
    low = turned[:, 2].min()
    on_table = []
    for f in part.planar_faces:
        if float(f.normal @ down) >= tolerances.cos_angular:
            z = float((rot @ f.centroid)[2])
            if abs(z - low) <= max(tolerances.linear_mm, 1e-6 * float(np.ptp(turned[:, 2]) or 1.0)):
                on_table.append(f.name)
    return Placement(
        down=readonly(down),
        up=readonly(up),
        part2world=readonly(part2world),
        rest=rest_on,
        faces=tuple(on_table),
        probability=probability,
    )
