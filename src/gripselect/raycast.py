"""Lines against the part's boundary: where a line crosses the mesh.

Used for "material between" (how much of a closing segment runs inside the solid) and
for finger access (how much free space lies in front of a face).  Triangles are
projected on the plane perpendicular to the line direction and indexed by their 2-D
bounding boxes in an STR-tree, one index per direction (cached), so a batch of k
parallel lines costs O(k log m + hits) instead of O(k·m).
"""

from __future__ import annotations

import numpy as np

from .geometry import plane_basis, unit

__all__ = ["RayCaster", "ray_caster"]

#: below this many lines in a batch, no index is built: the triangles are projected
#: and box-tested directly (an index pays off only over many lines of one direction)
INDEX_MIN_LINES = 32

_CASTERS = None


def ray_caster(part) -> "RayCaster":
    """The part's one RayCaster (cached per part, so every stage shares its indexes)."""
    global _CASTERS
    import weakref

    if _CASTERS is None:
        _CASTERS = weakref.WeakKeyDictionary()
    caster = _CASTERS.get(part)
    if caster is None:
        caster = _CASTERS[part] = RayCaster(part)
    return caster


class RayCaster:
    """Line/mesh crossings for one part.

    part : a :class:`~gripselect.part.Part` (its closed, outward mesh).
    """

    def __init__(self, part):
        self.tris = np.asarray(part.vertices, dtype=float)[np.asarray(part.triangles)]  # (m, 3, 3)
        self.scale = 1.0 + float(np.abs(self.tris).max()) if len(self.tris) else 1.0
        self._index: dict[tuple, tuple] = {}
        self._proj: dict[tuple, tuple] = {}

    def _canonical(self, direction) -> tuple[np.ndarray, float]:
        d = unit(direction)
        # d and -d share the projection; canonical: first non-zero component positive
        for k in range(3):
            if abs(d[k]) > 1e-12:
                return (d, 1.0) if d[k] > 0 else (-d, -1.0)
        return d, 1.0

    def _tree(self, d: np.ndarray):
        key = tuple(np.round(d, 12))
        hit = self._index.get(key)
        if hit is None:
            import shapely

            u, v, lo_u, hi_u, lo_v, hi_v = self._boxes(d)
            hit = (u, v, shapely.STRtree(shapely.box(lo_u, lo_v, hi_u, hi_v)))
            if len(self._index) > 64:
                self._index.clear()
            self._index[key] = hit
        return hit

    def _boxes(self, d: np.ndarray):
        """The triangles' bounding boxes projected on the plane ⟂ d: (u, v, lo_u, hi_u,
        lo_v, hi_v), cached per direction (a part's closing axes repeat)."""
        key = tuple(np.round(d, 12))
        hit = self._proj.get(key)
        if hit is None:
            u, v = plane_basis(d)
            hit = (u, v, *self._projected(self.tris, u, v))
            if len(self._proj) > 64:
                self._proj.clear()
            self._proj[key] = hit
        return hit

    def _projected(self, tris: np.ndarray, u: np.ndarray, v: np.ndarray):
        """Triangles' (m, 3, 3) bounding boxes on the plane spanned by u, v, padded by
        the part's float noise: (lo_u, hi_u, lo_v, hi_v), each (m,)."""
        pad = 1e-9 * self.scale
        out = []
        for p in (tris @ u, tris @ v):
            # the three corners pairwise: what min/max along the axis of 3 give, in half the time
            a, b, c = p[:, 0], p[:, 1], p[:, 2]
            out += [np.minimum(np.minimum(a, b), c) - pad, np.maximum(np.maximum(a, b), c) + pad]
        return out[0], out[1], out[2], out[3]

    def _boxed(self, pts: np.ndarray, d: np.ndarray):
        """(line index, triangle index) pairs whose projected boxes contain the line, by
        direct box tests (no index)."""
        u, v, lo_u, hi_u, lo_v, hi_v = self._boxes(d)
        qu, qv = pts @ u, pts @ v
        mask = (lo_u[None, :] <= qu[:, None]) & (hi_u[None, :] >= qu[:, None]) & \
               (lo_v[None, :] <= qv[:, None]) & (hi_v[None, :] >= qv[:, None])
        return np.nonzero(mask)

    def crossings(self, points: np.ndarray, direction) -> list[np.ndarray]:
        """For each point q (k, 3): sorted s where q + s·direction crosses the boundary.

        Crossings at the same s (a line through a shared edge or vertex) count once.
        """
        import shapely

        pts = np.atleast_2d(np.asarray(points, dtype=float))
        d, sign = self._canonical(direction)
        if len(self.tris) == 0:
            return [np.zeros(0) for _ in pts]
        key = tuple(np.round(d, 12))
        if len(pts) < INDEX_MIN_LINES and key not in self._index:
            qi, ti = self._boxed(pts, d)
        else:
            u, v, tree = self._tree(d)
            pairs = tree.query(shapely.points(pts @ u, pts @ v))
            qi, ti = (pairs[0], pairs[1]) if pairs.size else (np.zeros(0, int), np.zeros(0, int))
        if len(qi) == 0:
            return [np.zeros(0) for _ in pts]
        s, ok = _moller_trumbore(self.tris[ti], pts[qi], d)
        qi, s = qi[ok], s[ok] * sign
        order = np.lexsort((s, qi))
        qi, s = qi[order], s[order]
        bounds = np.searchsorted(qi, np.arange(len(pts) + 1))
        res = []
        tol = 1e-7 * self.scale
        for i in range(len(pts)):
            vals = s[bounds[i] : bounds[i + 1]]
            if len(vals) > 1:
                keep = np.concatenate([[True], np.diff(vals) > tol])
                vals = vals[keep]
            res.append(vals)
        return res

    def inside_fraction(self, point, direction, s_lo: float, s_hi: float, *, nudges=None) -> float:
        """Fraction of {point + s·direction : s_lo ≤ s ≤ s_hi} inside the solid (0…1).

        Uses crossing parity.  A line through mesh edges can break the parity; then the
        point is moved by each of ``nudges`` (3-vectors) in turn until the count of
        crossings is even.  Returns 0 if no nudge helps.
        """
        length = s_hi - s_lo
        if length <= 0:
            return 0.0
        p = np.asarray(point, dtype=float)
        tries = [np.zeros(3)] + [np.asarray(n, dtype=float) for n in (nudges or [])]
        for hits in self.crossings(np.array([p + n for n in tries]), direction):
            if len(hits) % 2 == 0:
                break
        else:
            return 0.0
        inside = 0.0
        for a, b in zip(hits[0::2], hits[1::2]):
            lo, hi = max(a, s_lo), min(b, s_hi)
            if hi > lo:
                inside += hi - lo
        return min(1.0, inside / length)

    def free_distance(self, points: np.ndarray, direction, start: float = 0.0, limit: float = np.inf) -> np.ndarray:
        """For each point (k, 3): distance s > start to the first crossing along direction
        (np.inf where the line leaves the part for good), capped at ``limit``.

        With a finite ``limit`` only the triangles whose boxes meet the box swept by the
        segments are tested (finger access looks a few mm ahead of a face: a handful of
        a part's triangles), with no index to build for the direction."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        out = np.full(len(pts), limit, dtype=float)
        if not np.isfinite(limit) or len(self.tris) == 0 or len(pts) == 0:
            for i, hits in enumerate(self.crossings(pts, direction)):
                ahead = hits[hits > start]
                if len(ahead):
                    out[i] = min(limit, float(ahead[0]))
            return out
        d = unit(direction)
        pad = 1e-9 * self.scale
        ends = pts + limit * d
        lo = np.minimum(pts.min(axis=0), ends.min(axis=0)) - pad
        hi = np.maximum(pts.max(axis=0), ends.max(axis=0)) + pad
        near = self._boxes_meeting(lo, hi)
        if len(near) == 0:
            return out
        tris = self.tris[near]
        u, v = plane_basis(d)
        lo_u, hi_u, lo_v, hi_v = self._projected(tris, u, v)
        qu, qv = pts @ u, pts @ v
        # (points × triangles) box tests, in slices that keep the mask near 4 M entries
        chunk = max(1, 4_000_000 // len(near))
        for a in range(0, len(pts), chunk):
            su, sv = qu[a:a + chunk, None], qv[a:a + chunk, None]
            qi, ti = np.nonzero((lo_u <= su) & (hi_u >= su) & (lo_v <= sv) & (hi_v >= sv))
            if len(qi) == 0:
                continue
            qi = qi + a
            s, ok = _moller_trumbore(tris[ti], pts[qi], d)
            ok &= (s > start) & (s < limit)
            np.minimum.at(out, qi[ok], s[ok])
        return out

    def free_distances(self, points: np.ndarray, directions: np.ndarray, start: float, limit: float) -> np.ndarray:
        """:meth:`free_distance` for many points, each along its own direction (k, 3),
        capped at a finite ``limit``: the triangles whose boxes meet each segment's box,
        found for all the segments in one STR-tree query (the room in front of every
        face of a part with tens of thousands of them)."""
        import shapely

        if not np.isfinite(limit):
            raise ValueError("free_distances needs a finite limit")
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        d = np.atleast_2d(np.asarray(directions, dtype=float))
        d = d / np.linalg.norm(d, axis=1)[:, None]
        out = np.full(len(pts), float(limit))
        if len(self.tris) == 0 or len(pts) == 0:
            return out
        pad = 1e-9 * self.scale
        ends = pts + limit * d
        lo, hi = np.minimum(pts, ends) - pad, np.maximum(pts, ends) + pad
        # (through the STR-tree whatever the mesh's size: the segments are many)
        tri_lo, tri_hi = self._tri_boxes()
        qi, ti = self._box_tree().query(shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1]))
        keep = np.all(tri_hi[ti] >= lo[qi], axis=1) & np.all(tri_lo[ti] <= hi[qi], axis=1)
        qi, ti = qi[keep], ti[keep]
        if len(qi) == 0:
            return out
        s, ok = _moller_trumbore(self.tris[ti], pts[qi], d[qi])
        ok &= (s > start) & (s < limit)
        np.minimum.at(out, qi[ok], s[ok])
        return out

    def _boxes_meeting(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Indices (sorted) of the triangles whose boxes meet the box [lo, hi].  On a big
        mesh through an STR-tree of the boxes' (x, y) extents, built once (a part with
        tens of thousands of triangles has as many faces, each tested once), then the
        same test on the few it returns."""
        tri_lo, tri_hi = self._tri_boxes()
        if len(tri_lo) < BOX_TREE_MIN_TRIANGLES:
            return np.flatnonzero(np.all(tri_hi >= lo, axis=1) & np.all(tri_lo <= hi, axis=1))
        import shapely

        cand = np.sort(self._box_tree().query(shapely.box(lo[0], lo[1], hi[0], hi[1])))
        keep = np.all(tri_hi[cand] >= lo, axis=1) & np.all(tri_lo[cand] <= hi, axis=1)
        return cand[keep]

    def _box_tree(self):
        """An STR-tree of the triangles' boxes' (x, y) extents (built once)."""
        tree = self.__dict__.get("_box_tree_memo")
        if tree is None:
            import shapely

            tri_lo, tri_hi = self._tri_boxes()
            pad = 1e-9 * self.scale
            tree = self._box_tree_memo = shapely.STRtree(shapely.box(tri_lo[:, 0] - pad, tri_lo[:, 1] - pad,
                                                                     tri_hi[:, 0] + pad, tri_hi[:, 1] + pad))
        return tree

    def _tri_boxes(self) -> tuple[np.ndarray, np.ndarray]:
        """The triangles' axis-aligned boxes (m, 3) low and high (built once)."""
        boxes = self.__dict__.get("_tri_box")
        if boxes is None:
            boxes = self._tri_box = (self.tris.min(axis=1), self.tris.max(axis=1))
        return boxes


#: from this many triangles on, the boxes met by a finite free-distance query are found
#: through an STR-tree instead of a scan of every box
BOX_TREE_MIN_TRIANGLES = 4096


def _moller_trumbore(tris: np.ndarray, origins: np.ndarray, d: np.ndarray):
    """Line parameters s (n,) where origins[i] + s·d crosses tris[i], and a validity mask
    (d one direction (3,), or one per line (n, 3))."""
    v0, v1, v2 = tris[:, 0], tris[:, 1], tris[:, 2]
    e1, e2 = v1 - v0, v2 - v0
    pvec = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pvec)
    ok = np.abs(det) > 1e-14 * (np.einsum("ij,ij->i", e1, e1) + np.einsum("ij,ij->i", e2, e2) + 1e-300)
    inv = np.zeros_like(det)
    inv[ok] = 1.0 / det[ok]
    tvec = origins - v0
    a = np.einsum("ij,ij->i", tvec, pvec) * inv
    qvec = np.cross(tvec, e1)
    b = (np.einsum("ij,ij->i", qvec, d) if d.ndim == 2 else qvec @ d) * inv
    s = np.einsum("ij,ij->i", e2, qvec) * inv
    eps = 1e-9
    ok &= (a >= -eps) & (b >= -eps) & (a + b <= 1 + eps)
    return s, ok
