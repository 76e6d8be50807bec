"""Real gripper and vise geometry: poses, collisions, contact, table, interference."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from flatgen import box, prism
from gripselect.devices import load_gripper, load_vise
from gripselect.planner import plan
from gripselect.readers.flatfile import parse_flat

DATA = Path(__file__).parent / "data"
GRIPPER = load_gripper(DATA / "test-gripper.toml")
VISE = load_vise(DATA / "test-vise.toml")


def part_of(text: str):
    return parse_flat(text, units="mm")


def by_faces(p, a, b):
    for c in p.candidates:
        if set(c.faces) == {a, b}:
            return c
    raise AssertionError(f"no candidate {a}&{b}: {[c.faces for c in p.candidates]}")


def grip_of(p, cand):
    return p.grips[cand.id - 1]


def codes(p, cand):
    return set(grip_of(p, cand).codes)


def test_slot_narrower_than_finger():
    # 40 × 30 × 30 block, a 6 mm slot (x 17–23) from the top down to z = 10, through in y.
    # The pads (2 mm) on fingers (8 mm) need 10 mm in front of a slot wall: only 6 mm.
    slot = [(0, 0), (40, 0), (40, 30), (23, 30), (23, 10), (17, 10), (17, 30), (0, 30)]
    p = plan(part_of(prism(slot, 30)), gripper=GRIPPER, rest_on="f1")
    wall_pair = by_faces(p, "f2", "f4")  # the +x side and the slot's right wall (x = 23)
    assert wall_pair.width == pytest.approx(17)
    assert codes(p, wall_pair) == {"finger_does_not_fit"}
    msg = grip_of(p, wall_pair).failures[0].message
    assert "needs 10.05 mm in front of face f4 but has at most 6.00 mm" in msg
    # the outer sides (40 mm) can be grasped
    outer = by_faces(p, "f2", "f8")
    assert grip_of(p, outer).practical


def test_approach_through_a_flange_is_collision_part():
    # a T: stem x 20–40 up to z = 30 under a bar x 0–60 at z 30–40; 20 deep in y.
    # The stem's sides (f8 at x = 20, f2 at x = 40) pair, but any finger reaching them
    # from above passes through the bar; from the side the palm hits the table.
    tee = [(20, 0), (40, 0), (40, 30), (60, 30), (60, 40), (0, 40), (0, 30), (20, 30)]
    p = plan(part_of(prism(tee, 20)), gripper=GRIPPER, rest_on="f1")
    stem = by_faces(p, "f2", "f8")
    assert stem.width == pytest.approx(20)
    got = codes(p, stem)
    assert "collision_part" in got and not grip_of(p, stem).practical
    part_msg = next(f.message for f in grip_of(p, stem).failures if f.code == "collision_part")
    assert "(approach)" in part_msg


def test_low_part_collision_table():
    # a 3 mm plate lying flat: the pads would have to start 4 mm up (2 mm tip margin +
    # 2 mm clearance) to keep the fingertips off the table: no contact is left
    p = plan(part_of(box(60, 40, 3)), gripper=GRIPPER, rest_on="-z")
    for c in p.candidates:
        if abs(c.axis[2]) > 0.5:
            assert codes(p, c) == {"bad_orientation"}
        else:
            assert codes(p, c) == {"collision_table"}
    assert p.selection.status == "no_grip"


def test_pad_over_narrow_face_small_contact():
    # a 60 × 1.5 × 50 fin standing up: its 1.5 × 50 ends are narrower than the least
    # contact width (2 mm by default): slivers, refused whatever the mechanics say
    p = plan(part_of(box(60, 1.5, 50)), gripper=GRIPPER, rest_on="-z")
    ends = next(c for c in p.candidates if abs(c.axis[0]) > 0.5)
    assert ends.width == pytest.approx(60)
    assert codes(p, ends) == {"small_contact"}
    assert "1.50 and 1.50 mm across their narrow side (minimum 2 mm)" in grip_of(p, ends).failures[0].message
    # the fin is picked across its 1.5 mm thickness instead
    sides = next(c for c in p.candidates if abs(c.axis[1]) > 0.5)
    assert p.selection.grip == sides.id


def test_narrow_but_wide_enough_face_is_judged_by_force():
    # a 3 mm fin end under a 20 mm pad: 15 % of the pad, which the old fixed-fraction rule
    # (25 %) refused; 3 × 20 mm² at 5 MPa carries 300 N, more than the gripper's force, so
    # the contact stands and the mechanics decide
    p = plan(part_of(box(60, 3, 50)), gripper=GRIPPER, rest_on="-z")
    ends = next(c for c in p.candidates if abs(c.axis[0]) > 0.5)
    ev = grip_of(p, ends)
    assert "small_contact" not in codes(p, ends)
    assert ev.poses, ev.failures
    pose = ev.poses[0]
    assert min(pose.details["contact_width_mm"]) == pytest.approx(3.0, abs=1e-6)
    assert pose.details["grip_force_N"] == pytest.approx(GRIPPER.grip_force)


def test_low_block_fingertips_clear_table_pad_overhangs():
    # a 12 mm tall block, 20 mm pads: fingertips (pad centre - 12 mm) must stay 2 mm up,
    # so the pad centre is at z = 14, the pad spans z 4–24 and 8 of its 20 mm touch
    p = plan(part_of(box(40, 30, 12)), gripper=GRIPPER, rest_on="-z")
    assert p.selection.status == "ok"
    g = grip_of(p, p.candidate(p.selection.grip))
    pose = g.poses[0]
    assert pose.approach_world @ [0, 0, -1] == pytest.approx(1)  # from above
    assert pose.clearance == pytest.approx(2.0, abs=1e-6)
    center_world = pose.gripper2world[:3, 3]
    assert center_world[2] == pytest.approx(14.0, abs=1e-6)
    assert pose.contact == (pytest.approx(0.4, abs=1e-6), pytest.approx(0.4, abs=1e-6))
    # the pad overhangs the part's top (z = 12) by 12 mm
    top_of_pad = center_world[2] + GRIPPER.pad_height / 2
    assert top_of_pad - 12.0 == pytest.approx(12.0, abs=1e-6)
    tip = center_world[2] - GRIPPER.tip_z
    assert tip == pytest.approx(2.0, abs=1e-6)


def _handover_free(p, gripper, vise, clearance=5.0):
    """The selected pair passes the geometric hand-over test at its poses."""
    from gripselect.handover import conflict, patch_distance

    s = p.selection
    gc, cc = p.candidate(s.grip), p.candidate(s.clamp)
    gp = p.grips[gc.id - 1].poses[s.grip_pose]
    cp = p.clamps[cc.id - 1].poses[s.clamp_pose]
    assert conflict(gc, gp, cc, cp, gripper, vise, clearance) is None
    return patch_distance(gc.contact2part, gc.width, gp.patches, cc.contact2part, cc.width, cp.patches)


def test_clamp_on_the_held_face(tmp_path):
    # a gripper opening to 30 mm: only the 20 mm pair fits both devices, so the grip
    # and the clamp are on the same faces
    text = (DATA / "test-gripper.toml").read_text().replace('max = "85 mm"', 'max = "30 mm"')
    (tmp_path / "narrow.toml").write_text(text.replace('name = "test-gripper"', 'name = "narrow"'))
    narrow = load_gripper(tmp_path / "narrow.toml")
    part = part_of(box(20, 40, 50))
    # the thesis' rule (--handover faces) refuses the shared faces
    p = plan(part, gripper=narrow, vise=VISE, rest_on="-z", handover="faces")
    both = next(c for c in p.candidates if abs(c.axis[0]) > 0.5)
    assert p.selection.clamp == both.id
    assert p.selection.status == "no_handover"
    assert any(cid == both.id and "shares face" in why for cid, why in p.selection.skipped)
    # by geometry, the 50 mm tall part stands 30 mm above the 20 mm jaws: the pads hold the
    # same faces above them, at least the 5 mm hand-over clearance from the jaws' patches
    q = plan(part, gripper=narrow, vise=VISE, rest_on="-z")
    assert q.selection.status == "ok", q.selection.reasons
    assert q.selection.grip == q.selection.clamp == both.id
    assert _handover_free(q, narrow, VISE) >= 5.0 - 1e-9


def test_clamp_whose_jaws_hit_the_fingers():
    # 16 × 40 × 12 block: the vise (14–30 mm) takes only the 16 mm pair; the gripper on
    # the 40 mm pair has its 20 mm wide fingers stick out past the 16 mm faces, into the
    # 100 mm wide jaws (the thesis' rule with the bodies at the grasp refuses it)
    part = part_of(box(16, 40, 12))
    p = plan(part, gripper=GRIPPER, vise=VISE, rest_on="-z", handover="faces")
    clamp = next(c for c in p.candidates if abs(c.axis[0]) > 0.5)
    grip = next(c for c in p.candidates if abs(c.axis[1]) > 0.5)
    assert p.selection.clamp == clamp.id
    assert grip_of(p, grip).practical
    assert p.selection.status == "no_handover"
    why = dict(p.selection.skipped)[grip.id]
    assert "collide with the vise at handover" in why and "jaw" in why
    # by geometry the part stands on its 16 x 12 end in the vise, 20 mm above the jaws:
    # the grasp on the clamped faces near the free end hands it over
    q = plan(part, gripper=GRIPPER, vise=VISE, rest_on="-z")
    assert q.selection.status == "ok", q.selection.reasons
    assert q.selection.clamp == clamp.id and q.selection.grip == clamp.id
    assert _handover_free(q, GRIPPER, VISE) >= 5.0 - 1e-9


def test_clamp_pose_geometry():
    # 16 × 40 × 12 in the test vise: it stands on a 16-wide face, jaws cover 12 or more mm
    p = plan(part_of(box(16, 40, 12)), vise=VISE)
    clamp = next(c for c in p.candidates if abs(c.axis[0]) > 0.5)
    ev = p.clamps[clamp.id - 1]
    assert ev.practical and ev.poses
    pose = ev.poses[0]
    # the vise's y axis is the closing axis, z is up; the part's lowest point is on z = 0
    part = p.part
    local = (pose.part2vise[:3, :3] @ part.vertices.T).T + pose.part2vise[:3, 3]
    assert local[:, 2].min() == pytest.approx(0, abs=1e-9)
    assert abs(pose.part2vise[:3, :3] @ clamp.axis @ [0, 1, 0]) == pytest.approx(1)
    assert pose.depth == pytest.approx(min(VISE.grip_band, local[:, 2].max()))


def test_shallow_clamp_and_exposed_floor():
    # 20 × 40 × 2 in a vise with a 20 mm jaw band and a 3 mm minimum depth: lying on
    # its big face (f1 or f3) it stands 2 mm tall, too shallow; on an end (f5, f6) 40 mm
    p = plan(part_of(box(20, 40, 2)), vise=VISE)
    pair = next(c for c in p.candidates if abs(c.axis[0]) > 0.5)
    ev = p.clamps[pair.id - 1]
    assert ev.practical
    assert {pose.support for pose in ev.poses} == {("f5",), ("f6",)}
    assert all(pose.depth == pytest.approx(VISE.grip_band) for pose in ev.poses)
    # expose f5: the vise floor would cover it, so the part may only stand on f6
    p2 = plan(part_of(box(20, 40, 2)), vise=VISE, expose=["f5"])
    assert {pose.support for pose in p2.clamps[pair.id - 1].poses} == {("f6",)}
    # a 20 × 2.5 × 2 bar stands at most 2.5 mm tall whichever way: shallow_clamp
    p3 = plan(part_of(box(20, 2.5, 2)), vise=VISE)
    bar = next(c for c in p3.candidates if abs(c.axis[0]) > 0.5)
    assert set(p3.clamps[bar.id - 1].codes) == {"shallow_clamp"}
    assert "of 4 ways to stand in the vise" in p3.clamps[bar.id - 1].failures[0].message


def test_rigid_transform_moves_poses():
    rot = np.array([[math.cos(0.7), -math.sin(0.7), 0], [math.sin(0.7), math.cos(0.7), 0], [0, 0, 1.0]])
    tilt = np.array([[1, 0, 0], [0, math.cos(0.4), -math.sin(0.4)], [0, math.sin(0.4), math.cos(0.4)]])
    R = tilt @ rot
    t = np.array([12.0, -7.0, 30.0])
    a = plan(part_of(box(40, 30, 12)), gripper=GRIPPER, rest_on="f1")
    b = plan(part_of(box(40, 30, 12, rotation=R, translation=t)), gripper=GRIPPER, rest_on="f1")
    assert a.selection.grip == b.selection.grip
    pa = a.grips[a.selection.grip - 1].poses[0]
    pb = b.grips[b.selection.grip - 1].poses[0]
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    np.testing.assert_allclose(pb.gripper2part, T @ pa.gripper2part, atol=1e-6)
    # on the table the part lies on the same face (turned about the vertical, perhaps),
    # so the grasp comes from the same direction at the same height
    np.testing.assert_allclose(pb.approach_world, pa.approach_world, atol=1e-9)
    assert pb.gripper2world[2, 3] == pytest.approx(pa.gripper2world[2, 3], abs=1e-6)
    assert pb.clearance == pytest.approx(pa.clearance, abs=1e-6)


def test_pose_frames_follow_the_design():
    p = plan(part_of(box(40, 30, 20)), gripper=GRIPPER, rest_on="-z")
    c = p.candidate(p.selection.grip)
    pose = p.grips[c.id - 1].poses[0]
    g2p = pose.gripper2part
    # y = closing axis, z = approach (towards the part), origin between the pads
    assert abs(g2p[:3, 1] @ c.axis) == pytest.approx(1)
    assert g2p[:3, 2] @ c.axis == pytest.approx(0, abs=1e-12)
    np.testing.assert_allclose(np.cross(g2p[:3, 0], g2p[:3, 1]), g2p[:3, 2], atol=1e-12)
    # the pre-grasp is the approach distance back along -z
    np.testing.assert_allclose(pose.pregrasp2part[:3, 3], g2p[:3, 3] - GRIPPER.approach * g2p[:3, 2], atol=1e-9)
    assert pose.opening == pytest.approx(c.width)
    assert pose.pre_opening == pytest.approx(min(GRIPPER.max_opening, c.width + 10))
    # approaches never come from below the table
    for ev in p.grips:
        for q in ev.poses:
            assert q.approach_world[2] <= 1e-9


def test_next_clamp_when_no_grip_works_with_the_best():
    # 16 × 28 × 12: the vise's best clamp is across the 16 mm faces (f2/f4), where the
    # 20 mm fingers on the 28 mm pair would hit the jaws; across the 28 mm faces
    # (f5/f6) the gripper can hold the 16 mm pair above the jaws' ends: the selector
    # passes over the best clamp, says why, and takes the next
    # (the selector's fallback over clamps, under the thesis' hand-over rule; by geometry
    # the pads would touch the jaws' patches at the edges: no_handover, see test_handover)
    p = plan(part_of(box(16, 28, 12)), gripper=GRIPPER, vise=VISE, rest_on="-z", handover="faces")
    assert p.selection.status == "ok"
    best_clamp = max((c for c in p.candidates if p.clamps[c.id - 1].practical), key=lambda c: p.clamp_scores[c.id].value)
    assert p.selection.clamp != best_clamp.id
    assert dict(p.selection.skipped_clamps)[best_clamp.id].startswith("all 2 practical grip(s) interfere")
    assert any("rank 2" in r for r in p.selection.reasons)
    # and the pair chosen really is free of interference at its poses
    from gripselect.collision import boxes_collide, gripper_boxes, vise_boxes

    g, c = p.candidate(p.selection.grip), p.candidate(p.selection.clamp)
    gp = p.grips[g.id - 1].poses[p.selection.grip_pose]
    cp = p.clamps[c.id - 1].poses[p.selection.clamp_pose]
    assert boxes_collide(gripper_boxes(GRIPPER, g.width), gp.gripper2part, vise_boxes(VISE, c.width), cp.vise2part) == []


@pytest.mark.parametrize("name,text,devices", [
    ("slot", prism([(0, 0), (40, 0), (40, 30), (23, 30), (23, 10), (17, 10), (17, 30), (0, 30)], 30), ("g",)),
    ("tee", prism([(20, 0), (40, 0), (40, 30), (60, 30), (60, 40), (0, 40), (0, 30), (20, 30)], 20), ("g",)),
    ("bracket", prism([(0, 0), (50, 0), (50, 12), (12, 12), (12, 40), (0, 40)], 20, holes=[(32, 6, 4)]), ("g",)),
    ("block", box(16, 28, 12), ("g", "v")),
    ("tall", box(20, 26, 40), ("g", "v")),
])
def test_best_first_posing_selects_what_posing_everything_selects(name, text, devices):
    kw = {"gripper": GRIPPER, "rest_on": "-z"}
    if "v" in devices:
        kw["vise"] = VISE
    every = plan(part_of(text), posing="all", **kw)
    best = plan(part_of(text), posing="best", **kw)
    a, b = every.selection, best.selection
    assert (a.status, a.grip, a.clamp, a.grip_pose, a.clamp_pose) == (b.status, b.grip, b.clamp, b.grip_pose, b.clamp_pose)
    if a.grip is not None:
        assert best.grip_scores[b.grip].value == pytest.approx(every.grip_scores[a.grip].value)
    # whatever best-first left unposed could not have beaten the selection
    for ev in best.grips:
        if ev.pending and a.grip is not None:
            assert best.grip_scores[ev.candidate].breakdown["upper_bound"] >= 0
            full = every.grips[ev.candidate - 1]
            if full.practical:
                assert every.grip_scores[ev.candidate].value <= every.grip_scores[a.grip].value + 1e-6


def test_pad_exactly_as_wide_as_the_face_does_not_depend_on_the_frame():
    # found by the rigid-motion property test: the 20 mm pad on a 20 mm wide face (a
    # 30 × 20 × 25 box, grasped across x from above) eroded the overlap to a zero-width
    # set, empty or not by float noise; in some frames the search fell back to the
    # overhang grid (pad centre 0.65 mm higher, a lower score)
    from scipy.spatial.transform import Rotation

    R = Rotation.random(random_state=5).as_matrix()
    T = np.array([-27.90126631, -219.57498165, -58.13220813])
    plain = plan(part_of(box(30, 20, 25)), gripper=GRIPPER, rest_on="f1")
    moved = plan(part_of(box(30, 20, 25, rotation=R, translation=T)), gripper=GRIPPER, rest_on="f1")
    a, b = by_faces(plain, "f2", "f4"), by_faces(moved, "f2", "f4")
    pa, pb = grip_of(plain, a).poses[0], grip_of(moved, b).poses[0]
    # from above, the pad centre as low as the table allows: 2 mm clearance + 2 mm tip margin + 10 mm
    np.testing.assert_allclose(pa.gripper2part[:3, 3], [15, 10, 14], atol=1e-6)
    M = np.eye(4)
    M[:3, :3], M[:3, 3] = R, T
    np.testing.assert_allclose(M @ pa.gripper2part, pb.gripper2part, atol=1e-4)
    assert plain.grip_scores[a.id].value == pytest.approx(moved.grip_scores[b.id].value, rel=1e-6)


def test_big_parts_leave_out_pairs_no_device_can_open_to():
    from test_extract import staircase

    # 300 steps (602 faces, over LARGE_PART_FACES): tops pair with the bottom at widths
    # 1…300 mm; the test gripper opens to 85 mm, so 215 of those pairs are left out,
    # and the note says so
    part = part_of(prism(staircase(300), 10.0))
    p = plan(part, gripper=GRIPPER, rest_on="-z", posing="best")
    widths = [c.width for c in p.candidates]
    assert max(widths) <= GRIPPER.max_opening + 0.01
    assert any("pairs wider than the devices open (over 85 mm) were left out" in n for n in p.notes)
    # the risers pair with the back face at 2…600 mm, the tops at 1…300 mm: 42 + 85 kept, and the caps (10 mm)
    assert len(p.candidates) == 42 + 85 + 1
    # (at 2.4 kg of aluminium the staircase is over the test gripper's 2 kg payload)
    assert p.selection.status == "no_grip" and "overload" in p.selection.reasons[-1]


def test_strip_cover_matches_the_polygon_overlay():
    # the pad search over a line contact (a 0.5 mm strip of rectangles) scores positions by
    # chords, not overlays: within 0.1 mm² of the exact area, for any pad turn and place
    import shapely
    from shapely.geometry import box as rect

    from gripselect.poses import _strip_cover, _strip_intervals

    strip = shapely.union_all([rect(-30, -0.25, -5, 0.25), rect(2, -0.25, 40, 0.25)])
    st = _strip_intervals(strip)
    rng = np.random.default_rng(1)
    for _ in range(200):
        phi = rng.uniform(0, 2 * math.pi)
        x2, z2 = np.array([math.sin(phi), -math.cos(phi)]), np.array([math.cos(phi), math.sin(phi)])
        p = rng.uniform([-40, -12], [40, 12], size=(1, 2))
        a, b = x2 * 11, z2 * 10
        ring = np.stack([p - a - b, p + a - b, p + a + b, p - a + b], axis=1)
        exact = float(shapely.area(shapely.intersection(shapely.polygons(ring), strip))[0])
        assert abs(_strip_cover(st, p, x2, z2, 11, 10)[0] - exact) < 0.1
    # a region that is not a strip of rectangles is left to the overlay
    assert _strip_intervals(shapely.Point(0, 0).buffer(3)) is None


def test_coplanar_faces_a_pad_spans_are_one_contact():
    # a 40 x 30 x 30 block whose left side is broken by a 4 mm deep notch (z 12..20)
    # into two coplanar faces: a 20 mm pad over the notch touches both, and its patch on
    # that side is the union, more than the part on the candidate's own face (issue 13.2)
    from flatgen import prism
    from gripselect.readers.flatfile import parse_flat

    part = parse_flat(prism([(0, 0), (40, 0), (40, 30), (0, 30), (0, 20), (4, 20), (4, 12), (0, 12)], 30,
                            name="notched"), units="mm")
    p = plan(part, gripper=load_gripper(DATA / "test-gripper.toml"), vise=load_vise(DATA / "test-vise.toml"),
             rest_on="-z", suggest=False)
    left = {f.name for f in part.faces if f.normal is not None and f.normal[0] < -0.99 and abs(f.centroid[0]) < 1e-6}
    assert len(left) == 2
    joined = 0
    for ev in p.grips:
        c = p.candidate(ev.candidate)
        if not ev.poses or c.kind != "planar" or not set(c.faces) & left:
            continue
        q = ev.poses[0]
        side = 0 if c.faces[0] in left else 1
        other = left - {c.faces[side]}
        assert q.details["coplanar_faces"][side] == sorted(other)
        own = q.patches[side].intersection(c.face_regions[side]).area
        assert q.patches[side].area > own + 1.0  # the pad's patch reaches onto the other face
        joined += 1
    assert joined == 2


def test_a_line_across_a_grooved_shaft_is_one_contact():
    # a 60 mm shaft (r 10) cut by a 4 mm groove: two coaxial faces of one cylinder; the
    # line across the diameter runs over both, 56 mm, as one contact (issue 13.2)
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeCylinder
    from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt

    from gripselect.extract import extract
    from gripselect.readers import part_from_object

    shaft = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(0, 0, 0), gp_Dir(1, 0, 0)), 10.0, 60.0).Shape()
    ring = BRepAlgoAPI_Cut(BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(28, 0, 0), gp_Dir(1, 0, 0)), 12.0, 4.0).Shape(),
                           BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(27, 0, 0), gp_Dir(1, 0, 0)), 8.0, 6.0).Shape()).Shape()
    part = part_from_object(BRepAlgoAPI_Cut(shaft, ring).Shape())
    outer = [f for f in part.faces if f.kind == "cylinder" and abs(f.radius - 10.0) < 1e-6]
    assert len(outer) == 2
    names = {f.name for f in outer}
    across = [c for c in extract(part, kinds=("cylinder",)) if c.kind == "cylinder" and set(c.faces) & names]
    assert across
    for c in across:
        assert c.meta["line_length_mm"] == pytest.approx(56.0, abs=1e-3)
        assert set(c.faces) <= names
        assert c.overlap.area == pytest.approx(56.0 * 0.5, rel=1e-3)  # the 0.5 mm strip over both faces


def _comb(teeth: int = 5, pitch: float = 7.0, tooth: float = 4.0):
    """A comb as a CCW (x, z) profile: a base 6 mm high under ``teeth`` teeth 10 mm
    tall and ``tooth`` wide, ``pitch - tooth`` mm apart (narrower than any finger)."""
    width = teeth * pitch
    top = []
    for i in reversed(range(teeth)):  # right to left along the top of the base
        x0 = i * pitch + (pitch - tooth) / 2
        top += [(x0 + tooth, 6.0), (x0 + tooth, 16.0), (x0, 16.0), (x0, 6.0)]
    return [(0.0, 0.0), (width, 0.0), (width, 6.0), *top, (0.0, 6.0)]


def test_a_faces_room_is_kept_per_face_and_is_each_candidates_own():
    # the teeth of a comb stand 3 mm apart: every pair on a wall facing a gap fails once
    # (finger_does_not_fit over "all"), from the room kept per face on the ray caster,
    # which must be what each candidate's own samples give
    from gripselect.poses import _room, _side_field
    from gripselect.raycast import ray_caster
    from gripselect.tolerances import DEFAULT_TOLERANCES as TOL

    part = part_of(prism(_comb(), 20))
    p = plan(part, gripper=GRIPPER, rest_on="f1")
    planar = [c for c in p.candidates if c.kind == "planar"]
    ray = ray_caster(part)
    looked = 0
    for c in planar:
        for side in (0, 1):
            kept = _room(c, side, GRIPPER, ray, TOL, {})
            own = float(_side_field(c, side, GRIPPER, ray, TOL)[1].max())
            assert kept == pytest.approx(own, abs=1e-9), (c.faces, side)
            looked += 1
    # faces shared by many pairs: far fewer rooms sampled than looked up
    assert len(ray.__dict__["_room_memo"]) < looked / 2
    gap_walls = [c for c in planar if any(grip_of(p, c).failures) and
                 grip_of(p, c).failures[0].code == "finger_does_not_fit" and "anywhere on it" in grip_of(p, c).failures[0].message]
    assert gap_walls, "no pair on a gap wall was refused for room"
    # the comb's outer sides, 35 mm apart, stay graspable
    outer = max(planar, key=lambda c: c.width)
    assert outer.width == pytest.approx(35)


def test_outer_faces_are_those_on_the_extreme_plane_and_found_once_per_part():
    # the faces a part can stand on: on an L-prism the step's two inner faces are not;
    # kept on the part (every clamp candidate asks for them)
    from gripselect.poses import _outer_faces
    from gripselect.tolerances import DEFAULT_TOLERANCES

    part = part_of(prism([(0, 0), (30, 0), (30, 10), (10, 10), (10, 25), (0, 25)], 20.0))
    first = _outer_faces(part, DEFAULT_TOLERANCES)
    assert _outer_faces(part, DEFAULT_TOLERANCES) is first
    names = {f.name for f in first[0]}
    inner = {f.name for f in part.planar_faces
             if (abs(f.normal[2] - 1) < 1e-9 and abs(f.offset - 10) < 1e-9) or (abs(f.normal[0] - 1) < 1e-9 and abs(f.offset - 10) < 1e-9)}
    assert len(inner) == 2
    assert names == {f.name for f in part.planar_faces} - inner


def test_above_floors_empty_agrees_with_shapely():
    # the pad search's shortcut: no pad centre in the box lies above every floor line
    from shapely.geometry import Polygon

    from gripselect.poses import _above_floors_empty, _halfplane

    x2, z2 = np.array([1.0, 0.0]), np.array([0.0, 1.0])
    up = np.array([0.0, 1.0])
    assert _above_floors_empty((0, 10, 0, 10), x2, z2, [(up, 11.0)])
    assert not _above_floors_empty((0, 10, 0, 10), x2, z2, [(up, 9.0)])
    assert not _above_floors_empty((0, 10, 0, 10), x2, z2, [(up, 10.0 + 5e-6)])  # within the margin
    assert not _above_floors_empty((0, 10, 0, 10), x2, z2, [(np.zeros(2), 5.0)])  # a floor the search ignores
    # two floors, each satisfiable in the box, but not both at once
    assert _above_floors_empty((0, 10, 0, 10), x2, z2, [(np.array([1.0, 1.0]), 15.0), (np.array([-1.0, -1.0]), -4.0)])
    rng = np.random.default_rng(3)
    seen = {"empty": 0, "kept": 0}
    for _ in range(400):
        phi = rng.uniform(0, 2 * math.pi)
        x2 = np.array([math.sin(phi), -math.cos(phi)])
        z2 = np.array([math.cos(phi), math.sin(phi)])
        lo_u, lo_v = rng.uniform(-20, 20, 2)
        box_uv = (lo_u, lo_u + rng.uniform(1, 30), lo_v, lo_v + rng.uniform(1, 30))
        lines = [(rng.normal(size=2), float(rng.uniform(-30, 30))) for _ in range(int(rng.integers(1, 3)))]
        corners = [(u, v) for u, v in ((box_uv[0], box_uv[2]), (box_uv[1], box_uv[2]), (box_uv[1], box_uv[3]),
                                       (box_uv[0], box_uv[3]))]
        region = Polygon([u * x2 + v * z2 for u, v in corners])
        for n, off in lines:
            region = region.intersection(_halfplane(n, off, 1e3))
        empty = _above_floors_empty(box_uv, x2, z2, lines)
        if empty:
            assert region.area < 1e-6  # nothing of the box is above every floor
            seen["empty"] += 1
        elif region.area > 1e-3:
            seen["kept"] += 1
    assert seen["empty"] > 50 and seen["kept"] > 50


def _random_face(rng, most: float = 40.0):
    """A random face region for the pad searches: a box up to ``most`` mm a side, half the
    time with a notch or a hole."""
    import shapely

    x0, z0 = rng.uniform(-20, 5, 2)
    f = shapely.box(x0, z0, x0 + rng.uniform(3, most), z0 + rng.uniform(3, most))
    if rng.random() < 0.5:  # a notch or a hole
        hx, hz = rng.uniform(-10, 10, 2)
        f = f.difference(shapely.box(hx, hz, hx + rng.uniform(2, 8), hz + rng.uniform(2, 8)))
    return f


def _direction(phi):
    """The pad's axes (x2, z2) in contact (x, z) for an approach at angle phi."""
    return np.array([math.sin(phi), -math.cos(phi)]), np.array([math.cos(phi), math.sin(phi)])


def test_the_two_stage_cover_chooses_the_pad_the_full_cover_chooses(monkeypatch):
    # the overhanging pad's search measures the second face only where the first leaves a
    # point in the running: on random pairs of faces, approaches and floors it must pick
    # the same pad centre as measuring both faces everywhere
    from gripselect import poses

    rng = np.random.default_rng(8)
    chosen = 0
    for _ in range(120):
        a, b = _random_face(rng, 30.0), _random_face(rng, 30.0)
        if a.is_empty or b.is_empty:
            continue
        x2, z2 = _direction(rng.uniform(0, 2 * math.pi))
        lo_u, lo_v = rng.uniform(-25, 0, 2)
        box_uv = (lo_u, lo_u + rng.uniform(10, 40), lo_v, lo_v + rng.uniform(10, 40))
        lines = [(rng.normal(size=2), float(rng.uniform(-20, 5)))] if rng.random() < 0.6 else []
        target = rng.uniform(-10, 10, 2)
        got = poses._best_overhangs([(box_uv, x2, z2, lines)], a, b, target, GRIPPER)[0]
        monkeypatch.setattr(poses, "COVER_TWO_STAGE", False)
        want = poses._best_overhangs([(box_uv, x2, z2, lines)], a, b, target, GRIPPER)[0]
        monkeypatch.setattr(poses, "COVER_TWO_STAGE", True)
        assert (got is None) == (want is None)
        if got is not None:
            assert np.array_equal(got, want)
            chosen += 1
    assert chosen > 40


def test_the_pad_searches_of_many_directions_are_those_of_each_alone():
    # issue 14.1: the overhanging pads of all a candidate's approach directions are searched
    # as one array; each direction must get exactly what it gets searched alone, whatever
    # else is in the batch (floors that empty some directions, line contacts on strips)
    import shapely

    from gripselect import poses

    rng = np.random.default_rng(21)
    found = empty = 0
    for case in range(40):
        a = _random_face(rng)
        b = a if rng.random() < 0.25 else _random_face(rng)
        exact = False
        if case % 5 == 0:  # a line contact: a strip of thin rectangles along contact x
            z = float(rng.uniform(-5, 5))
            a = shapely.union_all([shapely.box(x, z, x + rng.uniform(2, 9), z + 0.5) for x in (-12.0, 0.0)])
            exact = (True, False)
        if a.is_empty or b.is_empty:
            continue
        n_lines = int(rng.integers(0, 3))
        target = rng.uniform(-10, 10, 2)
        searches = []
        for k in range(int(rng.integers(2, 25))):
            x2, z2 = _direction(k * 2 * math.pi / 24 + rng.uniform(0, 0.1))
            lo_u, lo_v = rng.uniform(-25, 0, 2)
            box_uv = (lo_u, lo_u + rng.uniform(10, 40), lo_v, lo_v + rng.uniform(10, 40))
            searches.append((box_uv, x2, z2, [(rng.normal(size=2), float(rng.uniform(-20, 8))) for _ in range(n_lines)]))
        together = poses._best_overhangs(searches, a, b, target, GRIPPER, exact)
        assert len(together) == len(searches)
        for (box_uv, x2, z2, lines), got in zip(searches, together):
            alone = poses._best_overhangs([(box_uv, x2, z2, lines)], a, b, target, GRIPPER, exact)[0]
            assert (got is None) == (alone is None)
            if got is None:
                empty += 1
            else:
                assert np.array_equal(got, alone)
                found += 1
    assert found > 200 and empty > 20


def test_the_pads_of_many_directions_are_placed_as_each_alone():
    # the three ways a pad is placed (at the point nearest the centre of mass, in the
    # eroded overlap, overhanging) on many directions at once, against each alone
    from gripselect import poses

    rng = np.random.default_rng(5)
    ways = set()
    for _ in range(30):
        a, b = _random_face(rng), _random_face(rng)
        overlap = a.intersection(b)
        if overlap.is_empty or overlap.area <= 0:
            continue
        pts = poses._boundary_points(overlap)
        target = np.asarray(overlap.centroid.coords[0]) + rng.normal(size=2) * 3
        directions = []
        for k in range(24):
            x2, z2 = _direction(k * math.pi / 12)
            lines = [(rng.normal(size=2), float(rng.uniform(-30, 5)))]
            directions.append((x2, z2, lines, lambda lines=lines: poses._halfplane(lines[0][0], lines[0][1], 500.0)))
        together = poses._place_pads(overlap, pts, a, b, target, directions, GRIPPER, slack=1e-4)
        for d, got in zip(directions, together):
            alone = poses._place_pads(overlap, pts, a, b, target, [d], GRIPPER, slack=1e-4)[0]
            assert (got is None) == (alone is None)
            if got is not None:
                assert np.array_equal(got, alone)
                ways.add("nearest" if np.array_equal(got, poses._nearest(overlap, target)) else "other")
    assert ways == {"nearest", "other"}


def test_a_pad_that_fits_the_overlap_is_placed_wholly_on_it_nearest_the_centre_of_mass():
    # an L-shaped face, the centre of mass off it at the inner corner: the nearest point of
    # the face does not leave room for the pad there, so every direction's pad moves onto
    # the face (the eroded overlap's nearest point), wholly on it, and the pads of the
    # directions square to the L sit where the known erosion puts them
    import shapely

    from gripselect import poses

    w, h = GRIPPER.pad_width, GRIPPER.pad_height
    size = 4 * max(w, h)  # arms twice the pad's larger side wide: it fits them at any angle
    face = shapely.box(0, 0, size, size).difference(shapely.box(size / 2, size / 2, size, size))
    pts = poses._boundary_points(face)
    target = np.array([size / 2 + 5.0, size / 2 + 8.0])
    directions = []
    for k in range(8):
        x2, z2 = _direction(k * math.pi / 4)
        directions.append((x2, z2, [], lambda: None))
    got = poses._place_pads(face, pts, face, face, target, directions, GRIPPER, slack=1e-4)
    for (x2, z2, _, _), p in zip(directions, got):
        assert p is not None
        pad = poses.pad_polygon(p, x2, z2, w, h)
        assert face.buffer(1e-6).covers(pad)
        assert np.linalg.norm(p - target) > 5.0
    # approach 0 (z2 = +x): the pad is h along x and w along z; in the arm along x (0…size,
    # 0…size/2) its nearest centre to the target is (size/2 + 5, size/2 - w/2), in the arm
    # along z (size/2 - h/2, size/2 + 8): the nearer of the two
    want = min([np.array([size / 2 + 5.0, size / 2 - w / 2]), np.array([size / 2 - h / 2, size / 2 + 8.0])],
               key=lambda q: float(np.linalg.norm(q - target)))
    assert np.allclose(got[0], want, atol=1e-6)


def test_patches_of_many_pads_are_the_pads_parts_on_the_face():
    # the pads of many positions cut from a face with a hole in one call: a pad wholly on
    # the face is itself (on the grid), one off it is empty, and the others are exactly the
    # part of the pad on the face, to the grid's rounding
    import shapely

    from gripselect import poses

    face = shapely.box(0, 0, 40, 30).difference(shapely.box(15, 10, 25, 20))
    grid = 1e-5
    rng = np.random.default_rng(3)
    centres = rng.uniform([-15, -15], [55, 45], size=(300, 2))
    pads = np.array([poses.pad_polygon(c, (1.0, 0.0), (0.0, 1.0), 8.0, 6.0) for c in centres], dtype=object)
    gridded = {}

    def on_grid(idx):
        return [gridded.setdefault(int(i), poses._on_grid(pads[int(i)], grid)) for i in idx]

    got = poses._patches(pads, face, grid, on_grid)
    kinds = set()
    for pad, patch in zip(pads, got):
        want = pad.intersection(face)
        assert abs(patch.area - want.area) < 1e-3
        if face.covers(pad):
            assert patch.equals(poses._on_grid(pad, grid)) and patch.area == pytest.approx(48.0)
            kinds.add("whole")
        elif not face.intersects(pad):
            assert patch.is_empty
            kinds.add("off")
        else:
            assert 0 < patch.area < 48.0 and patch.geom_type in ("Polygon", "MultiPolygon")
            kinds.add("part")
    assert kinds == {"whole", "off", "part"}
    # one pad alone gets the same patch
    for k in (0, 1, 2, 100):
        alone = poses._patches(pads[k:k + 1], face, grid, lambda idx, k=k: [poses._on_grid(pads[k], grid)])[0]
        assert alone.equals_exact(got[k], 0.0) or (alone.is_empty and got[k].is_empty)


def test_contact_widths_are_the_short_sides_of_the_patches():
    import shapely

    from gripselect import poses
    from gripselect.contacts import LINE_WIDTH

    rect = shapely.box(0, 0, 3, 7)
    turned = shapely.affinity.rotate(shapely.box(0, 0, 2.5, 9), 30, origin=(0, 0))
    ell = shapely.box(0, 0, 10, 2).union(shapely.box(0, 0, 2, 10))  # its least rectangle: 10 × 10
    sliver = shapely.LineString([(0, 0), (5, 0)]).buffer(0)  # empty
    widths = poses._contact_widths([rect, turned, ell, sliver, None, shapely.Polygon()], False)
    assert widths == pytest.approx([3.0, 2.5, 10.0, 0.0, 0.0, 0.0])
    for g, w in zip([rect, turned, ell], widths):
        assert poses.contact_width(g, False) == w
    strip = shapely.box(0, 0, 12, LINE_WIDTH)
    assert poses._contact_widths([strip, None], True) == pytest.approx([12.0, 0.0])
