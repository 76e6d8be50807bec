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
