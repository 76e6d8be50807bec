"""The upper bounds best-first posing ranks by (score.grip_bound) are admissible: no pose
of a candidate scores above its bound, so posing best first selects what posing every
candidate selects."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import box as rect

from flatgen import box, prism, round_bar
from gripselect.devices import load_gripper, load_vise
from gripselect.planner import plan
from gripselect.poses import GraspOptions, Load
from gripselect.readers.flatfile import parse_flat
from gripselect.score import _highest_touch, _pad_regions, contact_bound, grip_bound

DATA = Path(__file__).parent / "data"
GRIPPER = load_gripper(DATA / "test-gripper.toml")
VISE = load_vise(DATA / "test-vise.toml")

#: a 40 x 30 x 30 block whose left side a 4 mm notch (z 12..20) breaks into two coplanar
#: faces: a pad over the notch touches both, more than either face alone
NOTCHED = prism([(0, 0), (40, 0), (40, 30), (0, 30), (0, 20), (4, 20), (4, 12), (0, 12)], 30, name="notched")
#: a 14 mm thick plate with a 1.5 mm slit: its two left faces (210 and 189 mm²) are each
#: smaller than the 400 mm² pad, which reaches over the slit onto both
SLIT = prism([(0, 0), (40, 0), (40, 30), (0, 30), (0, 16.5), (4, 16.5), (4, 15), (0, 15)], 14, name="slit")
PARTS = {
    "notched": (NOTCHED, "-z"),
    "slit": (SLIT, "-z"),
    "slit on its side": (SLIT, "-y"),
    "L": (prism([(0, 0), (50, 0), (50, 12), (14, 12), (14, 40), (0, 40)], 20, name="L"), "-z"),
    "thin plate": (box(60, 40, 6), "-z"),
    "bar": (round_bar(10, 60), "auto"),
}


def _bounds_and_scores(text: str, rest: str):
    """The part, its plan with every candidate posed, and (id, bound, score, evaluation)
    for each practical grip, the bound as the planner computes it."""
    part = parse_flat(text, units="mm")
    p = plan(part, gripper=GRIPPER, vise=VISE, rest_on=rest, posing="all", suggest=False)
    load = _load_of(p, part)
    out = []
    for ev in p.grips:
        if ev.practical:
            bound = grip_bound(part, p.candidate(ev.candidate), GRIPPER, load, "default", placement=p.placement,
                               options=GraspOptions())
            out.append((ev.candidate, bound, p.grip_scores[ev.candidate].value, ev))
    return part, p, out


def _load_of(p, part) -> Load:
    # the planner's own load: the part's mass, gravity along the table's normal
    from gripselect.constraints import part_mass

    return Load(part_mass(part, p.setup.density), p.setup.acceleration, None if p.placement is None else p.placement.up)


@pytest.mark.parametrize("name", sorted(PARTS))
def test_no_pose_scores_above_its_bound(name):
    text, rest = PARTS[name]
    _, _, rows = _bounds_and_scores(text, rest)
    assert rows, "the part has practical grips to check"
    for cid, bound, score, _ in rows:
        assert score <= bound + 1e-9, f"grip #{cid} scores {score:.4f} above its bound {bound:.4f}"


def test_a_pad_across_coplanar_faces_is_bounded_by_the_joined_faces():
    # a pad over the slit touches both left faces, and its share of the pad is more than
    # either face alone could give (the bound before counted the candidate's own face
    # only, and ranked such a grip below what it scores): the bound counts the joined faces
    part, p, rows = _bounds_and_scores(SLIT, "-z")
    pad_area = GRIPPER.pad_width * GRIPPER.pad_height
    found = 0
    for cid, bound, score, ev in rows:
        cand = p.candidate(cid)
        joined = ev.poses[0].details.get("coplanar_faces")
        if not joined or not any(joined):
            continue
        own = min(float(r.area) for r in cand.face_regions) / pad_area
        frac = min(ev.poses[0].contact)
        if frac > own + 1e-3:
            found += 1
            assert contact_bound(cand, GRIPPER, _pad_regions(part, cand, GRIPPER, None)) >= frac
            assert score <= bound + 1e-9
    assert found, "a pose whose pad reaches over the slit"


def test_contact_bound_of_a_strip_is_its_width_times_the_pad_diagonal():
    class C:  # the fields contact_bound reads
        meta: dict = {}

    pad_area = GRIPPER.pad_width * GRIPPER.pad_height
    diag = math.hypot(GRIPPER.pad_width, GRIPPER.pad_height)
    wide = rect(-50, -50, 50, 50)
    strip = rect(-40, -1.5, 40, 1.5)  # 3 mm wide, 80 mm long: 240 mm², more than the pad covers
    assert contact_bound(C(), GRIPPER, (wide, wide)) == 1.0
    assert contact_bound(C(), GRIPPER, (wide, strip)) == pytest.approx(3 * diag / pad_area, abs=1e-5)
    # turned, the same
    turned = shapely.affinity.rotate(strip, 33, origin=(0, 0))
    assert contact_bound(C(), GRIPPER, (turned, wide)) == pytest.approx(3 * diag / pad_area, abs=1e-5)
    # a small face: its area
    small = rect(0, 0, 2, 5)
    assert contact_bound(C(), GRIPPER, (small, wide)) == pytest.approx(10 / pad_area, abs=1e-5)
    # a line contact: its length over the pad's shorter side
    line = C()
    line.meta = {"line": (True, False)}
    from gripselect.contacts import LINE_WIDTH

    seg = rect(-2, -LINE_WIDTH / 2, 2, LINE_WIDTH / 2)
    assert contact_bound(line, GRIPPER, (seg, wide)) == pytest.approx(4 / min(GRIPPER.pad_width, GRIPPER.pad_height),
                                                                    abs=1e-5)


def test_the_clearance_bound_is_the_regions_top():
    # a 60 x 40 x 6 plate on the table, held across its 40 mm: no pad can touch the sides
    # with its lowest point above their top edge, 6 mm up; every pose stays below that
    part = parse_flat(box(60, 40, 6), units="mm")
    p = plan(part, gripper=GRIPPER, vise=VISE, rest_on="-z", posing="all", suggest=False)
    checked = 0
    for ev in p.grips:
        cand = p.candidate(ev.candidate)
        if cand.kind != "planar" or abs(float(np.asarray(cand.axis)[2])) > 0.5:
            continue
        c2w = np.asarray(p.placement.part2world) @ np.asarray(cand.contact2part)
        top = _highest_touch(cand, c2w, _pad_regions(part, cand, GRIPPER, None), GraspOptions().contact_gap)
        assert top == pytest.approx(6.0, abs=1e-5)
        for q in ev.poses:
            assert q.clearance <= top + 1e-9
            checked += 1
    assert checked


def test_nist_ftc_10_no_grip_scores_above_its_bound(shared_parts):
    # the shared part where the bound was found wrong: grip #133 (f212 & f214) has a pad
    # reaching onto f109, coplanar with f212, and scored 81.00 against a bound of 80.27
    # counted from f212 alone (203 mm² of the 825 mm² pad); best-first posing could then
    # have left a better grip unposed
    from gripselect.readers import read_part

    part = read_part(shared_parts / "nist_ftc_10_asme1_rb.stp")
    g = load_gripper("robotiq-2f85")
    p = plan(part, gripper=g, rest_on="auto", posing="all", suggest=False)
    load = _load_of(p, part)
    checked = 0
    for ev in p.grips:
        if ev.practical:
            bound = grip_bound(part, p.candidate(ev.candidate), g, load, "default", placement=p.placement,
                               options=GraspOptions())
            assert p.grip_scores[ev.candidate].value <= bound + 1e-9, ev.candidate
            checked += 1
    assert checked >= 20
    assert p.grip_scores[133].value > 81.0 - 0.01
