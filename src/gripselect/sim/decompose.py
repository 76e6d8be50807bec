"""The part's collision geometry: convex pieces, cached under the mesh's content hash.

MuJoCo collides convex shapes only (a mesh geom is replaced by its convex hull), so a
non-convex part must be split into convex pieces.  The pieces are only for contact:
mass and inertia come from the real mesh.

- A convex part (its volume within :data:`CONVEX_TOLERANCE` of its hull's) is its own
  hull: one piece.
- ``shell`` (the default for non-convex parts): the boundary as a skin of thin convex
  slabs.  Each face's triangles are grouped into patches that are convex in outline
  and nearly flat (every normal within :data:`SHELL_MAX_ANGLE_DEG` of the patch's, or
  the patch within :data:`SHELL_FLATNESS_MM` of its mean plane); each patch becomes
  the hull of its vertices and the same vertices moved inward by a thickness (at most
  :data:`SHELL_THICKNESS_MM`, at most :data:`SHELL_WALL_SHARE` of the wall behind it,
  found by ray casting).  The outer surface of the skin is the part's own surface
  (exactly, on planar faces; within the patch's sagitta on curved ones), so pads
  touch the real faces, fingers fit the real slots and the part rests on its real
  bottom.  Contacts never go deeper than a fraction of a millimetre, so the hollow
  inside is never felt.
- ``coacd`` (optional): a volumetric decomposition by CoACD (Wei et al. 2022) with
  :data:`COACD_PARAMS`.  Measured on the shared parts here it took from 0.3 s to over
  4 minutes a part, with erratic times, and its pieces swelled the part's volume by up
  to 70 % (material filled into pockets), so it is not the default.

Cache: ``$GRIPSELECT_CACHE`` if set, else ``$XDG_CACHE_HOME/gripselect``, else
``~/.cache/gripselect``; pieces go to ``<method>/<sha256>.npz``, the hash taken over the
vertices' and triangles' bytes, the triangles' faces and the method's parameters.
Delete the folder to start afresh.  ``GRIPSELECT_DECOMPOSE=coacd`` makes CoACD the
default method.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["COACD_PARAMS", "CONVEX_TOLERANCE", "METHODS", "SHELL_PARAMS", "Pieces", "cache_dir", "collision_pieces",
           "convex_pieces", "mesh_key", "shell_pieces"]

METHODS = ("shell", "coacd")

#: CoACD parameters: a concavity threshold of 0.05 (relative to the part's size), no
#: merging of the hulls (CoACD's merge step took minutes here), hulls of at most 48
#: vertices, a light tree search and a fixed seed for determinism
COACD_PARAMS = {
    "threshold": 0.05,
    "max_convex_hull": -1,
    "preprocess_mode": "off",
    "resolution": 300,
    "mcts_nodes": 8,
    "mcts_iterations": 20,
    "mcts_max_depth": 1,
    "merge": False,
    "max_ch_vertex": 48,
    "seed": 1,
}

#: the thickest a shell slab is (mm)
SHELL_THICKNESS_MM = 2.0
#: a slab is at most this share of the wall behind it (so it never shows through)
SHELL_WALL_SHARE = 0.45
#: a curved patch spans at most this angle between its normals (deg) …
SHELL_MAX_ANGLE_DEG = 30.0
#: … unless it lies within this distance of its mean plane (mm)
SHELL_FLATNESS_MM = 0.15
#: a patch's outline may fall short of convex by this share of its area plus this
#: many mm² (the slab then bridges a little of a hole's or a notch's edge: an exact
#: partition of a face around a round hole needs a piece per facet of the hole)
SHELL_CONCAVITY = 0.05
SHELL_CONCAVITY_MM2 = 25.0
#: how far a slab's rim stays back from its patch's edges (mm)
SHELL_RIM_MM = 0.5
SHELL_PARAMS = {"rim_mm": SHELL_RIM_MM, "thickness_mm": SHELL_THICKNESS_MM, "wall_share": SHELL_WALL_SHARE, "max_angle_deg": SHELL_MAX_ANGLE_DEG,
                "flatness_mm": SHELL_FLATNESS_MM, "concavity": SHELL_CONCAVITY, "concavity_mm2": SHELL_CONCAVITY_MM2}

#: a part whose volume is at least (1 - this) × its convex hull's is convex
CONVEX_TOLERANCE = 0.01

_FORMAT = 3  # bump when the cached content changes meaning (or the algorithm that makes it)


def cache_dir() -> Path:
    """The gripselect cache folder (see the module docstring)."""
    env = os.environ.get("GRIPSELECT_CACHE")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "gripselect"


def mesh_key(vertices: np.ndarray, triangles: np.ndarray, params: dict = COACD_PARAMS, triangle_face=None) -> str:
    """sha256 of the mesh (float64 vertices, int64 triangles, the triangles' faces) and
    the parameters."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(vertices, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(triangles, dtype="<i8").tobytes())
    if triangle_face is not None:
        h.update(np.ascontiguousarray(triangle_face, dtype="<i8").tobytes())
    h.update(json.dumps({"params": params, "format": _FORMAT}, sort_keys=True).encode())
    return h.hexdigest()


def _hull(points: np.ndarray) -> np.ndarray:
    """The vertices of the convex hull of ``points`` (k, 3), in a deterministic order."""
    from scipy.spatial import ConvexHull

    hull = ConvexHull(points)
    return np.asarray(points)[np.sort(hull.vertices)]


def _is_convex(vertices: np.ndarray, triangles: np.ndarray, volume: float) -> bool:
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull_volume = float(ConvexHull(vertices).volume)
    except (QhullError, ValueError):
        return False
    return hull_volume > 0 and volume >= (1.0 - CONVEX_TOLERANCE) * hull_volume


@dataclass(frozen=True)
class Pieces:
    """A part's collision pieces: ``pieces`` (k, 3) arrays of hull vertices (mm, part
    frame), ``faces`` the index of the face each lies on (-1: a volume piece that
    belongs to no one face), and ``how`` they were made (``hull``, ``shell``,
    ``coacd``, with `` (cache)`` when read from the cache)."""

    pieces: tuple
    faces: np.ndarray
    how: str


def collision_pieces(part, *, method: str | None = None, use_cache: bool = True) -> Pieces:
    """The part's convex collision pieces (see the module docstring).

    method : ``shell`` (default) or ``coacd`` for a non-convex part
    (``$GRIPSELECT_DECOMPOSE`` sets the default)."""
    vertices = np.asarray(part.vertices, dtype=float)
    triangles = np.asarray(part.triangles, dtype=np.int64)
    if _is_convex(vertices, triangles, float(part.volume)):
        return Pieces((_hull(vertices),), np.array([-1]), "hull")
    method = method or os.environ.get("GRIPSELECT_DECOMPOSE") or "shell"
    if method not in METHODS:
        from ..errors import UsageError

        raise UsageError(f"unknown decomposition {method!r}; choose one of {', '.join(METHODS)}")
    params = SHELL_PARAMS if method == "shell" else COACD_PARAMS
    key = mesh_key(vertices, triangles, params, part.triangle_face)
    path = cache_dir() / method / f"{key}.npz"
    if use_cache and path.is_file():
        try:
            with np.load(path) as data:
                n = int(data["count"])
                return Pieces(tuple(np.array(data[f"piece{i}"]) for i in range(n)), np.array(data["faces"]), f"{method} (cache)")
        except Exception:  # a damaged entry (empty: EOFError; truncated: BadZipFile; …): decompose again
            pass
    if method == "shell":
        pieces, faces = shell_pieces(part)
    else:
        pieces = _coacd(vertices, triangles)
        faces = np.full(len(pieces), -1, dtype=np.int64)
    if use_cache:
        _store(path, pieces, faces)
    return Pieces(tuple(pieces), faces, method)


def convex_pieces(part, *, method: str | None = None, use_cache: bool = True) -> tuple[list[np.ndarray], str]:
    """The part's convex pieces, each an (k, 3) array of hull vertices (mm, part frame),
    and how they were made (see :func:`collision_pieces`)."""
    got = collision_pieces(part, method=method, use_cache=use_cache)
    return list(got.pieces), got.how


def shell_pieces(part) -> tuple[list[np.ndarray], np.ndarray]:
    """The boundary as thin convex slabs (see the module docstring), (k, 3) mm each, and
    the index of the face each slab lies on."""
    vertices = np.asarray(part.vertices, dtype=float)
    triangles = np.asarray(part.triangles, dtype=np.int64)
    tri_pts = vertices[triangles]
    cross = np.cross(tri_pts[:, 1] - tri_pts[:, 0], tri_pts[:, 2] - tri_pts[:, 0])
    areas = 0.5 * np.linalg.norm(cross, axis=1)
    normals = np.zeros_like(cross)
    ok = areas > 0
    normals[ok] = cross[ok] / (2 * areas[ok, None])
    patches: list[tuple[np.ndarray, np.ndarray]] = []  # (vertex indices, mean normal)
    owner: list[int] = []
    for f, face_tris in enumerate(part.face_triangles):
        tris = [int(t) for t in face_tris if areas[t] > 0]
        found = _patches(tris, triangles, vertices, normals, areas)
        patches.extend(found)
        owner.extend([f] * len(found))
    size = float(np.ptp(vertices, axis=0).max())
    wall = _walls(patches, owner, part, tri_pts, size)
    pieces = []
    faces = []
    for (idx, n), w, f in zip(patches, wall, owner):
        t = min(SHELL_THICKNESS_MM, SHELL_WALL_SHARE * w)
        t = max(t, 1e-3 * size, 1e-3)
        pts = vertices[idx]
        # pull the rim in a little along the surface, so that a slab does not reach into
        # its neighbours' planes: a pad on a face then touches that face's slabs only,
        # not also the ends of the slabs of every hole or wall meeting it
        c = pts.mean(axis=0)
        lateral = (pts - c) - np.outer((pts - c) @ n, n)
        reach = np.linalg.norm(lateral, axis=1)
        pull = np.minimum(SHELL_RIM_MM, 0.2 * reach)
        pts = pts - lateral * (pull / np.maximum(reach, 1e-12))[:, None]
        cloud = np.vstack([pts, pts - t * n])
        try:
            pieces.append(_hull(cloud))
            faces.append(f)
        except Exception:  # a degenerate patch (no area): nothing to touch
            continue
    return pieces, np.asarray(faces, dtype=np.int64)


def _walls(patches, owner, part, tri_pts: np.ndarray, size: float) -> np.ndarray:
    """For each patch, the depth of material behind its centre (mm, along -normal, to
    the first crossing of another face's triangle; inf beyond the depth that matters)."""
    from scipy.spatial import cKDTree

    from ..raycast import _moller_trumbore

    reach = 1.5 * SHELL_THICKNESS_MM / SHELL_WALL_SHARE
    tri_face = np.asarray(part.triangle_face)
    cent = tri_pts.mean(axis=1)
    rad = np.linalg.norm(tri_pts - cent[:, None, :], axis=2).max(axis=1)
    tri_lo, tri_hi = tri_pts.min(axis=1), tri_pts.max(axis=1)
    small = np.flatnonzero(rad < 5.0)
    big = np.flatnonzero(rad >= 5.0)
    tree = cKDTree(cent[small]) if len(small) else None
    vertices = np.asarray(part.vertices, dtype=float)
    out = np.full(len(patches), np.inf)
    eps = max(1e-6, 1e-6 * size)
    for i, ((idx, n), f) in enumerate(zip(patches, owner)):
        pts = vertices[idx]
        c = pts.mean(axis=0)
        # the centre and up to 8 of the patch's corners (pulled a little towards the
        # centre, so that the rays do not run along the neighbouring faces)
        pick = pts[np.linspace(0, len(pts) - 1, min(len(pts), 8)).round().astype(int)]
        origins = np.vstack([c, c + 0.9 * (pick - c)])
        cand = big
        if tree is not None:
            near = small[np.asarray(tree.query_ball_point(c, reach + 5.0 + float(np.linalg.norm(pts - c, axis=1).max())), dtype=int)]
            cand = np.concatenate([near, big])
        cand = cand[tri_face[cand] != f]
        # only triangles whose box meets the box of the rays' first ``reach`` mm
        ends = origins - reach * np.asarray(n)
        lo = np.minimum(origins.min(axis=0), ends.min(axis=0)) - 1e-6
        hi = np.maximum(origins.max(axis=0), ends.max(axis=0)) + 1e-6
        cand = cand[np.all(tri_hi[cand] >= lo, axis=1) & np.all(tri_lo[cand] <= hi, axis=1)]
        if len(cand) == 0:
            continue
        k, m = len(origins), len(cand)
        s_hit, ok = _moller_trumbore(np.tile(tri_pts[cand], (k, 1, 1)), np.repeat(origins, m, axis=0), -np.asarray(n))
        s_hit = s_hit[ok & (s_hit > eps)]
        if len(s_hit):
            out[i] = float(s_hit.min())
    return out


def _patches(tris: list[int], triangles, vertices, normals, areas) -> list[tuple[np.ndarray, np.ndarray]]:
    """Group one face's triangles into patches convex in outline and nearly flat.

    Greedy and deterministic: from each free triangle in the face's order, grow a patch
    breadth first, adding a neighbour when its normal is within SHELL_MAX_ANGLE_DEG of
    the seed's (or the patch stays within SHELL_FLATNESS_MM of flat) and the patch's
    outline, projected on the seed's plane, stays convex (within the concavity
    allowance).  The convexity test is incremental: the hull of the patch's hull and
    the new triangle against the running area."""
    from collections import deque

    from scipy.spatial import ConvexHull, QhullError

    if not tris:
        return []
    edge_map: dict[tuple[int, int], list[int]] = {}
    for t in tris:
        a, b, c = (int(x) for x in triangles[t])
        for e in ((a, b), (b, c), (c, a)):
            edge_map.setdefault((min(e), max(e)), []).append(t)
    neighbours: dict[int, list[int]] = {t: [] for t in tris}
    for owners in edge_map.values():
        for x in owners:
            for y in owners:
                if x != y:
                    neighbours[x].append(y)
    cos_max = np.cos(np.radians(SHELL_MAX_ANGLE_DEG))
    free = set(tris)
    out = []
    for seed in tris:  # the face's own order: deterministic
        if seed not in free:
            continue
        free.discard(seed)
        group = [seed]
        n0 = normals[seed]
        u, v = _basis(n0)
        pts2 = np.column_stack([vertices[triangles[seed]] @ u, vertices[triangles[seed]] @ v])
        hull_pts = pts2
        proj_area = _area2(pts2)
        frontier = deque(neighbours[seed])
        while frontier:
            t = frontier.popleft()
            if t not in free:
                continue
            if float(normals[t] @ n0) < cos_max and not _flat(group + [t], triangles, vertices, normals, areas):
                continue
            tp = vertices[triangles[t]]
            tri2 = np.column_stack([tp @ u, tp @ v])
            cand = np.vstack([hull_pts, tri2])
            try:
                hull = ConvexHull(cand)
            except (QhullError, ValueError):
                continue
            total = proj_area + _area2(tri2)
            if float(hull.volume) > total * (1 + SHELL_CONCAVITY) + SHELL_CONCAVITY_MM2:
                continue
            free.discard(t)
            group.append(t)
            hull_pts = cand[hull.vertices]
            proj_area = total
            frontier.extend(x for x in neighbours[t] if x in free)
        w = areas[group]
        n = (normals[group] * w[:, None]).sum(axis=0)
        n = n / np.linalg.norm(n) if np.linalg.norm(n) > 0 else n0
        out.append((np.unique(triangles[group].ravel()), n))
    return out


def _area2(tri2: np.ndarray) -> float:
    (x0, y0), (x1, y1), (x2, y2) = tri2
    return 0.5 * abs((x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0))


def _basis(n):
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(n, a)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def _flat(group, triangles, vertices, normals, areas) -> bool:
    w = areas[group]
    n = (normals[group] * w[:, None]).sum(axis=0)
    if np.linalg.norm(n) == 0:
        return False
    n = n / np.linalg.norm(n)
    pts = vertices[np.unique(triangles[group].ravel())]
    h = pts @ n
    return float(h.max() - h.min()) <= SHELL_FLATNESS_MM


def _coacd(vertices: np.ndarray, triangles: np.ndarray) -> list[np.ndarray]:
    from ..extras import require

    coacd = require("coacd", "sim", "verify")

    coacd.set_log_level("error")
    mesh = coacd.Mesh(vertices, triangles)
    parts = coacd.run_coacd(mesh, **COACD_PARAMS)
    out = []
    for verts, _faces in parts:
        v = np.asarray(verts, dtype=float)
        if len(v) >= 4:
            try:
                out.append(_hull(v))
            except Exception:  # a flat sliver: no volume, no use for contact
                continue
    if not out:
        out = [_hull(vertices)]
    # a deterministic order: by the pieces' lowest corner
    out.sort(key=lambda v: tuple(np.round(v.min(axis=0), 6)) + tuple(np.round(v.max(axis=0), 6)))
    return out


def _store(path: Path, pieces: list[np.ndarray], faces: np.ndarray) -> None:
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {f"piece{i}": p for i, p in enumerate(pieces)}
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, count=np.array(len(pieces)), faces=np.asarray(faces, dtype=np.int64), **arrays)
        os.replace(tmp, path)  # atomic: concurrent runs never read half a file
        tmp = None
    except OSError:
        pass  # an unwritable cache only costs time
    finally:
        if tmp is not None:  # a failed write leaves no stray temporary file
            try:
                os.unlink(tmp)
            except OSError:
                pass
