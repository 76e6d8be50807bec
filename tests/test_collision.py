"""Device boxes against the part: the prepared boxes of the posing's hot path give what
the plain query gives."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from flatgen import prism
from gripselect.collision import PreparedBoxes, Scene, approach_boxes, closing_boxes, gripper_boxes
from gripselect.devices import load_gripper
from gripselect.readers.flatfile import parse_flat

DATA = Path(__file__).parent / "data"


def test_prepared_boxes_hit_what_the_boxes_hit():
    # an L-shaped part and the test gripper's boxes (closed, along the approach, while
    # closing) placed at random about it: the same names, in the same order, each time
    part = parse_flat(prism([(0, 0), (50, 0), (50, 12), (14, 12), (14, 40), (0, 40)], 20, name="L"), units="mm")
    g = load_gripper(DATA / "test-gripper.toml")
    scene = Scene(part)
    lists = [gripper_boxes(g, 30.0), approach_boxes(g, 40.0, g.approach), closing_boxes(g, 40.0, 30.0)]
    prepared = [PreparedBoxes(b) for b in lists]
    rng = np.random.default_rng(5)
    hits = misses = 0
    for _ in range(300):
        f = np.eye(4)
        f[:3, :3] = Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()
        f[:3, 3] = rng.uniform([-60, -60, -60], [110, 100, 80])
        for boxes, prep in zip(lists, prepared):
            want = scene.hits(boxes, f)
            assert scene.hits(prep, f) == want
            hits += bool(want)
            misses += not want
    assert hits > 50 and misses > 50
    assert scene.hits(PreparedBoxes([]), np.eye(4)) == []


def test_near_many_keeps_the_boxes_near_keeps_for_each_frame():
    # the near test of many frames at once (every approach direction's first pad) against
    # the test of each frame alone, and the hits found with its masks against the plain ones
    part = parse_flat(prism([(0, 0), (50, 0), (50, 12), (14, 12), (14, 40), (0, 40)], 20, name="L"), units="mm")
    g = load_gripper(DATA / "test-gripper.toml")
    scene = Scene(part)
    prep = PreparedBoxes(gripper_boxes(g, 30.0))
    rng = np.random.default_rng(9)
    frames = []
    for _ in range(400):
        f = np.eye(4)
        f[:3, :3] = Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()
        f[:3, 3] = rng.uniform([-80, -80, -80], [130, 120, 100])
        frames.append(f)
    masks = scene.near_many(prep.centers, prep.sizes, np.array(frames))
    assert masks.shape == (400, len(prep.boxes))
    lo, hi = part.vertices.min(axis=0) - 1e-3, part.vertices.max(axis=0) + 1e-3
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    kept = 0
    for f, mask in zip(frames, masks):
        assert np.array_equal(mask, scene._near(prep.centers, prep.sizes, f))
        # each box's eight corners placed one by one: its box in the part meets the part's
        for b, near in zip(prep.boxes, mask):
            corners = (np.asarray(b.center) + signs * np.asarray(b.size) / 2) @ f[:3, :3].T + f[:3, 3]
            gap = np.maximum(corners.min(axis=0) - hi, lo - corners.max(axis=0)).max()
            if abs(gap) > 1e-9:
                assert near == (gap < 0)
        assert prep.hits(scene, f, near=mask) == prep.hits(scene, f)
        kept += int(mask.sum())
    assert 0 < kept < masks.size
