"""EXTRACTOR: opposite normals, material between, true overlap, thesis numbering."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flatgen import box, prism
from gripselect.extract import extract
from gripselect.readers.flatfile import parse_flat
from gripselect.tolerances import Tolerances


def pairs(cands):
    return [c.faces for c in cands]


def rot(axis: str, deg: float) -> np.ndarray:
    t = math.radians(deg)
    c, s = math.cos(t), math.sin(t)
    return {
        "x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


SLOT = [(0, 0), (30, 0), (30, 20), (18, 20), (18, 8), (12, 8), (12, 20), (0, 20)]


def test_slot_walls_never_pair():
    # f4 is the slot's right wall (x = 18, normal -x), f6 its left wall (x = 12, normal +x):
    # each faces the other across empty space, so each lies outside the other's material side
    part = parse_flat(prism(SLOT, 10), units="mm")
    got = {c.faces: c for c in extract(part)}
    assert ("f4", "f6") not in got
    # every other pair, worked out by hand (see the profile): bottom with the three tops,
    # the right side with the slot's right wall and the left side, the slot's left wall with
    # the left side, and the two caps
    assert list(got) == [("f1", "f3"), ("f1", "f5"), ("f1", "f7"), ("f2", "f4"), ("f2", "f8"), ("f6", "f8"), ("f9", "f10")]
    widths = {k: round(c.width, 9) for k, c in got.items()}
    assert widths == {("f1", "f3"): 20, ("f1", "f5"): 8, ("f1", "f7"): 20, ("f2", "f4"): 12,
                      ("f2", "f8"): 30, ("f6", "f8"): 12, ("f9", "f10"): 10}
    # the outer sides pair across the slot: the full 20 × 10 side overlaps
    assert got[("f2", "f8")].overlap_area == pytest.approx(200)
    # the slot's right wall and the right side overlap over the wall's 12 × 10
    assert got[("f2", "f4")].overlap_area == pytest.approx(120)
    # material fills the whole segment except across the slot (6 of 30 mm) or all of it
    assert got[("f2", "f8")].fill in (pytest.approx(1.0), pytest.approx(24 / 30))


def test_true_overlap_not_centroid_distance():
    # two blocks joined at a step: A = [0,10]×[0,10], B = [10,20]×[5,15] in (x, z)
    z = [(0, 0), (10, 0), (10, 5), (20, 5), (20, 15), (10, 15), (10, 10), (0, 10)]
    part = parse_flat(prism(z, 10), units="mm")
    f1, f5 = part.face("f1"), part.face("f5")  # A's bottom (z = 0) and B's top (z = 15)
    assert f1.normal @ f5.normal == pytest.approx(-1)
    # their centroids are only 10 mm apart in projection, well within a 38 mm pad: the
    # thesis' centroid test would pair them; their projections share only the line x = 10
    d = f1.centroid - f5.centroid
    assert math.hypot(d[0], d[1]) == pytest.approx(10)
    got = pairs(extract(part))
    assert ("f1", "f5") not in got
    assert got == [("f1", "f7"), ("f2", "f8"), ("f3", "f5"), ("f4", "f6"), ("f4", "f8"), ("f9", "f10")]


def test_partial_overlap_centre_and_area():
    part = parse_flat(prism([(0, 0), (30, 0), (30, 10), (10, 10), (10, 25), (0, 25)], 20), units="mm")
    c = {c.faces: c for c in extract(part)}
    # the foot: bottom f1 (x 0–30) with the foot's top f3 (x 10–30), 20 mm deep in y
    foot = c[("f1", "f3")]
    assert foot.overlap_area == pytest.approx(20 * 20)
    assert foot.width == pytest.approx(10)
    np.testing.assert_allclose(foot.center, [20, 10, 5], atol=1e-9)
    np.testing.assert_allclose(foot.axis, [0, 0, -1])
    assert foot.label == "x-y"


def test_rotated_box_any_orientation():
    R = rot("x", 20) @ rot("z", 30)
    part = parse_flat(box(40, 30, 20, rotation=R, translation=(5, -3, 7)), units="mm")
    assert all(f.label == "oblique" for f in part.faces)
    cands = extract(part)
    assert len(cands) == 3
    by_width = sorted(cands, key=lambda c: c.width)
    np.testing.assert_allclose([c.width for c in by_width], [20, 30, 40], atol=1e-9)
    # the closing axes are the rotated box axes (up to sign)
    for c, axis in zip(by_width, (R[:, 2], R[:, 1], R[:, 0])):
        assert abs(c.axis @ axis) == pytest.approx(1, abs=1e-12)
        # overlaps are snap-rounded to a 1e-5 mm grid (robust overlay), hence atol
        np.testing.assert_allclose(c.center, R @ [20, 15, 10] + [5, -3, 7], atol=1e-4)


def test_thesis_numbering_is_by_face_index():
    part = parse_flat(box(10, 20, 30), units="mm")
    cands = extract(part)
    assert [c.id for c in cands] == [1, 2, 3]
    keys = [(part.face(a).index, part.face(b).index) for a, b in pairs(cands)]
    assert keys == sorted(keys)


def test_drafted_faces_need_the_tolerance():
    # a trapezoid whose sides lean 1°: not antiparallel at the default 0.5°, paired at 2°
    h, w, lean = 20.0, 30.0, math.tan(math.radians(1.0))
    profile = [(0, 0), (w, 0), (w - h * lean, h), (h * lean, h)]
    part = parse_flat(prism(profile, 10), units="mm")
    assert ("f2", "f4") not in pairs(extract(part))
    wide = extract(part, Tolerances(angular_deg=2.0))
    assert ("f2", "f4") in pairs(wide)


def _brute_force(part, tol=Tolerances()):
    """All pairs of planar faces, compared directly: the reference for extract()."""
    from gripselect.geometry import plane_basis

    out = set()
    faces = part.planar_faces
    for i, a in enumerate(faces):
        for b in faces[i + 1 :]:
            if a.normal @ b.normal > -tol.cos_angular:
                continue
            width = float(a.centroid @ a.normal - b.centroid @ a.normal)
            if width <= tol.linear_mm:
                continue
            u, v = plane_basis(a.normal)
            inter = a.polygon(np.zeros(3), u, v).intersection(b.polygon(np.zeros(3), u, v))
            if inter.area > tol.area_mm2:
                out.add((a.name, b.name, round(width, 6)))
    return out


@st.composite
def skylines(draw):
    n = draw(st.integers(2, 9))
    heights = draw(st.lists(st.integers(1, 6), min_size=n, max_size=n))
    widths = draw(st.lists(st.integers(1, 4), min_size=n, max_size=n))
    pts = [(0.0, 0.0), (float(sum(widths)), 0.0)]
    x = float(sum(widths))
    for i in reversed(range(n)):
        pts.append((x, float(heights[i])))
        x -= widths[i]
        pts.append((x, float(heights[i])))
    # drop collinear points (equal neighbouring heights)
    clean = []
    for p in pts:
        if len(clean) >= 2 and (clean[-2][0] == clean[-1][0] == p[0] or clean[-2][1] == clean[-1][1] == p[1]):
            clean[-1] = p
        else:
            clean.append(p)
    if clean[-1][0] == clean[0][0] == clean[1][0] or clean[-1][1] == clean[0][1]:
        pass
    return clean


@settings(max_examples=40, deadline=None, derandomize=True)
@given(skylines(), st.sampled_from([0.0, 17.0, 45.0]))
def test_extract_matches_brute_force(profile, angle):
    # drop a final point collinear with the first two
    if len(profile) > 3 and profile[-1][0] == profile[0][0]:
        profile = profile[:-1] if profile[-2][0] == profile[0][0] else profile
    part = parse_flat(prism(profile, 3.0, rotation=rot("y", angle) @ rot("x", angle / 2)), units="mm")
    got = {(c.faces[0], c.faces[1], round(c.width, 6)) for c in extract(part)}
    assert got == _brute_force(part)


def staircase(n: int, w: float = 2.0, h: float = 1.0):
    """A profile of n steps: 2n + 2 side faces once extruded."""
    pts = [(0.0, 0.0), (n * w, 0.0)]
    for i in range(n, 0, -1):
        pts += [(i * w, i * h), ((i - 1) * w, i * h)]
    return pts


def test_five_thousand_faces_without_an_all_pairs_loop():
    # 2,500 steps: 5,002 side faces + 2 caps. All pairs would be 12.5 million; the
    # direction cells and the STR-tree compare only faces whose projections' boxes touch
    part = parse_flat(prism(staircase(2500), 10.0), units="mm")
    assert len(part.faces) == 5004
    stats = {}
    cands = extract(part, stats=stats)
    n = stats["planar_faces"]
    assert n == 5004
    assert stats["pairs_tested"] <= 4 * n, stats  # linear, not n²/2 = 12.5 M
    # by hand: each step's top pairs with the bottom, each riser with the back face,
    # and the two caps: 2 × 2500 + 1
    assert len(cands) == 5001
    tops = [c for c in cands if abs(c.axis[2]) > 0.5]
    assert sorted(round(c.width, 6) for c in tops) == [float(i) for i in range(1, 2501)]


def test_face_loop_with_a_spike_and_a_hole():
    # found by `make fuzz` (a STEP coordinate changed): a spike on the outer loop made
    # make_valid return a polygon plus a line, and cutting the hole from it raised
    # GEOSException "Overlay input is mixed-dimension"
    from gripselect.part import planar_polygon

    spike = np.array([[0, 0, 0], [10, 0, 0], [10, 10, 0], [5, 10, 0], [5, 15, 0], [5, 10, 0], [0, 10, 0]], dtype=float)
    hole = np.array([[2, 2, 0], [2, 4, 0], [4, 4, 0], [4, 2, 0]], dtype=float)
    poly = planar_polygon([spike, hole], np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))
    assert poly.geom_type == "Polygon" and poly.is_valid
    assert poly.area == pytest.approx(96.0)
    assert len(poly.interiors) == 1
