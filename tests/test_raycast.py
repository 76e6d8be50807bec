"""Ray casts against the part's mesh: free distances, known and against the crossings."""

from __future__ import annotations

import numpy as np
import pytest

from flatgen import box, shaft
from gripselect import raycast
from gripselect.readers.flatfile import parse_flat


def test_free_distance_known_values():
    ray = raycast.RayCaster(parse_flat(box(40, 30, 20), units="mm"))
    pts = np.array([[-5.0, 15.0, 10.0],   # 5 mm in front of the x = 0 face
                    [1.0, 15.0, 10.0],    # inside: the far side at x = 40
                    [-5.0, 45.0, 10.0]])  # passes beside the block
    assert ray.free_distance(pts, [1, 0, 0], limit=60.0) == pytest.approx([5.0, 39.0, 60.0])
    assert ray.free_distance(pts, [1, 0, 0], limit=10.0) == pytest.approx([5.0, 10.0, 10.0])
    # start: crossings nearer than it do not count
    assert ray.free_distance(pts[:1], [1, 0, 0], start=6.0, limit=60.0) == pytest.approx([45.0])


def _shaft(monkeypatch, tree: bool):
    """A shaft's ray caster, its finite free distances through the STR-tree or not, and
    the box round the shaft with 5 mm to spare."""
    part = parse_flat(shaft(12.0, 50.0), units="mm")
    monkeypatch.setattr(raycast, "BOX_TREE_MIN_TRIANGLES", 0 if tree else 10**9)
    return raycast.RayCaster(part), part.vertices.min(axis=0) - 5, part.vertices.max(axis=0) + 5


@pytest.mark.parametrize("tree", [False, True])
def test_free_distance_agrees_with_the_crossings(monkeypatch, tree):
    # the finite-limit path (triangle boxes scanned, or found through the STR-tree) gives
    # what the crossings along the whole line give
    ray, lo, hi = _shaft(monkeypatch, tree)
    rng = np.random.default_rng(7)
    for _ in range(40):
        pts = rng.uniform(lo, hi, size=(int(rng.integers(1, 25)), 3))
        d = rng.normal(size=3)
        limit = float(rng.uniform(2.0, 40.0))
        got = ray.free_distance(pts, d, start=0.01, limit=limit)
        want = []
        for hits in ray.crossings(pts, d / np.linalg.norm(d)):
            ahead = hits[hits > 0.01]
            want.append(min(limit, float(ahead[0])) if len(ahead) else limit)
        assert got == pytest.approx(np.array(want), abs=1e-9)


@pytest.mark.parametrize("tree", [False, True])
def test_free_distances_each_along_its_own_direction(monkeypatch, tree):
    # many points, each with its own direction, in one pass: what free_distance gives
    # point by point (itself with the triangle boxes scanned, or through the STR-tree)
    ray, lo, hi = _shaft(monkeypatch, tree)
    rng = np.random.default_rng(11)
    pts = rng.uniform(lo, hi, size=(300, 3))
    dirs = rng.normal(size=(300, 3))
    got = ray.free_distances(pts, dirs, start=0.01, limit=15.0)
    want = [ray.free_distance(p[None], d, start=0.01, limit=15.0)[0] for p, d in zip(pts, dirs)]
    assert got == pytest.approx(np.array(want), abs=1e-9)
    assert 0 < np.count_nonzero(got < 15.0) < len(got)  # some blocked, some free
    # known values on a block: 5 mm to the x = 0 face; the far side from inside; beside it
    block = raycast.RayCaster(parse_flat(box(40, 30, 20), units="mm"))
    got = block.free_distances([[-5, 15, 10], [1, 15, 10], [20, 15, 25]], [[1, 0, 0], [1, 0, 0], [0, 0, -2]],
                               start=0.0, limit=60.0)
    assert got == pytest.approx([5.0, 39.0, 5.0])
    with pytest.raises(ValueError, match="finite limit"):
        block.free_distances([[0, 0, 0]], [[1, 0, 0]], start=0.0, limit=np.inf)
