"""Issue 13: hand-over by geometry, contact judged by force, honest partial answers,
resting poses people use, counts that add up."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flatgen import box, prism, round_bar
from gripselect.extract import extract
from gripselect.devices import load_gripper, load_vise
from gripselect.handover import SAMPLE_MM, conflict, patch_distance
from gripselect.planner import plan
from gripselect.readers.flatfile import parse_flat

DATA = Path(__file__).parent / "data"
GRIPPER = load_gripper(DATA / "test-gripper.toml")
VISE = load_vise(DATA / "test-vise.toml")
PARTS = Path(__file__).resolve().parents[2] / "shared" / "parts"


def part_of(text: str):
    return parse_flat(text, units="mm")


def chosen(p):
    s = p.selection
    gc, cc = p.candidate(s.grip), p.candidate(s.clamp)
    gp = p.grips[s.grip - 1].poses[s.grip_pose]
    cp = p.clamps[s.clamp - 1].poses[s.clamp_pose]
    return gc, gp, cc, cp


def test_round_shaft_grip_and_clamp_on_one_cylindrical_face_apart():
    # a 203 mm long, 25.4 mm round shaft lying on the table: its side is one face, f1, so
    # the thesis' rule forbids every pair; the pads and the jaws are far apart on it
    shaft = part_of(round_bar(12.7, 203.2, name="shaft"))
    p = plan(shaft, gripper="cdws-gripper", vise="cdws-vise", rest_on="auto")
    assert p.selection.status == "ok", p.selection.reasons
    gc, gp, cc, cp = chosen(p)
    assert gc.faces == ("f1", "f1") and cc.faces == ("f1", "f1")
    d = patch_distance(gc.contact2part, gc.width, gp.patches, cc.contact2part, cc.width, cp.patches)
    assert d >= 5.0
    # the thesis' rule, kept as handover="faces", refuses the same pair
    faces = plan(shaft, gripper="cdws-gripper", vise="cdws-vise", rest_on="auto", handover="faces")
    assert faces.selection.status == "no_handover"
    assert any("shares face f1" in why for _, why in faces.selection.skipped)


def test_seed_scoring_keeps_the_thesis_rule():
    shaft = part_of(round_bar(12.7, 203.2, name="shaft"))
    p = plan(shaft, gripper="cdws-gripper", vise="cdws-vise", rest_on="auto", scoring="seed")
    assert p.selection.status == "no_handover"


def test_fingers_hitting_the_jaws_are_refused_and_a_higher_pad_is_accepted():
    # a 60 x 20 x 40 block: the best grasps on the table hold it at mid-height, where the
    # 20 mm jaws of the vise would be; with no patch clearance asked, what refuses them is
    # the fingers inside the jaws; a pad raised above the jaw tops hands over
    part = part_of(box(60, 20, 40))
    p = plan(part, gripper=GRIPPER, vise=VISE, rest_on="-z", handover_clearance=0.0)
    assert p.selection.status == "ok", p.selection.reasons
    gc, gp, cc, cp = chosen(p)
    ev = p.grips[p.selection.grip - 1]
    assert gp.details.get("floors") == ["vise jaws"]  # found for the hand-over
    table_poses = [q for q in ev.poses if "floors" not in q.details]
    assert table_poses
    for q in table_poses:
        why = conflict(gc, q, cc, cp, GRIPPER, VISE, 0.0)
        assert why is not None and why.kind == "bodies" and "jaw" in why.message
    assert conflict(gc, gp, cc, cp, GRIPPER, VISE, 0.0) is None
    # the raised pad: its lower edge above the jaw tops (20 mm) in the vise
    g2v = cp.part2vise @ np.asarray(gp.gripper2part)
    assert g2v[2, 3] - GRIPPER.pad_height / 2 >= VISE.grip_band
    # and the patch clearance (default 5 mm) holds for the default plan
    d = plan(part, gripper=GRIPPER, vise=VISE, rest_on="-z")
    assert d.selection.status == "ok"
    gc, gp, cc, cp = chosen(d)
    assert conflict(gc, gp, cc, cp, GRIPPER, VISE, 5.0) is None
    # the pad's lower edge is 5 mm above the jaws' patch, on the next face: measured on
    # the boundary samples, less their documented error
    d = patch_distance(gc.contact2part, gc.width, gp.patches, cc.contact2part, cc.width, cp.patches)
    assert 5.0 - SAMPLE_MM / 2 - 1e-9 <= d <= 5.0 + 1e-9


def test_ten_mm_block_is_gripped_by_the_2f85():
    # the 22 mm pads cover less than a quarter of their width on a 10 mm block: the old
    # fixed-fraction rule refused it; the patch carries the force and the part holds
    p = plan(part_of(box(10, 10, 10)), gripper="robotiq-2f85", rest_on="-z")
    assert p.selection.status == "ok", p.selection.reasons
    pose = p.grips[p.selection.grip - 1].poses[p.selection.grip_pose]
    assert pose.holding.holds
    assert min(pose.details["contact_width_mm"]) >= 2.0


def _sliver_part(overlap: float):
    # a Z-shaped prism, 50 mm tall: its faces x = 0 (y 0…10) and x = 30 (y 10-overlap…20)
    # face each other over a strip `overlap` wide
    lo = 10 - overlap
    return part_of(prism([(0, 0), (15, 0), (15, lo), (30, lo), (30, 20), (10, 20), (10, 10), (0, 10)], 50))


def test_a_sliver_contact_is_refused():
    p = plan(_sliver_part(0.25), gripper=GRIPPER, rest_on="f1")
    cand = next(c for c in p.candidates if abs(c.axis[0]) > 0.99 and abs(c.width - 30) < 1e-6)
    ev = p.grips[cand.id - 1]
    assert not ev.practical
    msg = next(f.message for f in ev.failures if f.code == "small_contact")
    assert "0.25 and 0.25 mm across their narrow side (minimum 2 mm)" in msg
    # the same pair 3 mm wide is accepted on its width, and its force is limited by the pad
    # pressure (3 x 20 mm² at 5 MPa = 300 N is above the test gripper's 50 N: full force)
    q = plan(_sliver_part(3.0), gripper=GRIPPER, rest_on="f1")
    cand = next(c for c in q.candidates if abs(c.axis[0]) > 0.99 and abs(c.width - 30) < 1e-6)
    assert "small_contact" not in q.grips[cand.id - 1].codes


def test_min_contact_width_option_and_pressure_limit():
    part = part_of(box(60, 3, 50))
    ends = lambda p: next(c for c in p.candidates if abs(c.axis[0]) > 0.5)  # noqa: E731
    p = plan(part, gripper=GRIPPER, rest_on="-z", min_contact_width=4.0)
    assert "small_contact" in p.grips[ends(p).id - 1].codes
    # a pad allowed only 0.5 MPa on the 3 mm wide ends: a 20 mm pad covers at most 3 mm x
    # its 28.3 mm diagonal (turned 45°), 85 mm², so it carries at most 42.4 N, less than a
    # 45 N least force; at 40 N the turned pad is enough, and the force it commands is
    # what the patch carries, not the gripper's full 50 N
    import dataclasses

    soft = dataclasses.replace(GRIPPER, max_pressure=0.5, min_grip_force=45.0)
    p = plan(part, gripper=soft, rest_on="-z")
    ev = p.grips[ends(p).id - 1]
    assert not ev.practical
    msg = next(f.message for f in ev.failures if f.code == "small_contact")
    assert "least force is 45 N" in msg
    assert float(re.search(r"carry at most ([0-9.]+) N", msg).group(1)) <= 3 * 20 * 2 ** 0.5 * 0.5 + 1e-6
    p = plan(part, gripper=dataclasses.replace(soft, min_grip_force=40.0), rest_on="-z")
    ev = p.grips[ends(p).id - 1]
    assert ev.practical
    for pose in ev.poses:
        assert 40.0 - 1e-6 <= pose.details["grip_force_N"] <= 0.5 * min(x.area for x in pose.patches) + 1e-6 < 50.0


def test_pads_clear_of_the_jaws_patches_by_the_handover_clearance():
    # 16 x 28 x 11 standing 7 mm above the test vise's jaws: a grasp above them has its
    # pads within 5 mm of the jaws' patches (no_handover, with the measured reason), but
    # passes with a 2 mm clearance (a setup option, task.handover_clearance).
    part = part_of(box(16, 28, 11))
    p = plan(part, gripper=GRIPPER, vise=VISE, rest_on="-z", suggest=False)
    assert p.selection.status == "no_handover"
    assert any("no hand-over" in r for r in p.selection.reasons)
    q = plan(part, gripper=GRIPPER, vise=VISE, rest_on="-z", handover_clearance=2.0)
    assert q.selection.status == "ok", q.selection.reasons
    gc, gp, cc, cp = chosen(q)
    d = patch_distance(gc.contact2part, gc.width, gp.patches, cc.contact2part, cc.width, cp.patches)
    assert 2.0 - SAMPLE_MM / 2 - 1e-9 <= d < 5.0
    assert conflict(gc, gp, cc, cp, GRIPPER, VISE, 2.0) is None


def test_refined_approaches_only_when_the_coarse_pass_selects_nothing():
    # a T-section bar (stem 20 wide, 12 tall, under an 80 mm bar): a grasp across the
    # stem hits the bar at nearly every approach (near misses)
    import dataclasses

    part = part_of(prism([(-10, 0), (10, 0), (10, 12), (40, 12), (40, 22), (-40, 22), (-40, 12), (-10, 12)], 60))
    stem = next(c for c in extract(part) if c.kind == "planar" and c.width == pytest.approx(20.0))
    # other grasps exist (across the bar's ends, end to end): the coarse pass selects
    # one, and the stem's near misses are only counted, not refined
    p = plan(part, gripper=GRIPPER, vise=VISE, rest_on="-z", suggest=False)
    assert p.selection.status == "ok"
    ev = p.grips[stem.id - 1]
    assert not ev.poses and ev.details["near_misses"] > 0 and "approaches_refined" not in ev.details
    assert ev.details["approaches_tried"] == 13
    assert not any(n.startswith("nothing was selected") for n in p.notes)
    # a gripper that opens only to 30 mm has the stem alone: nothing is selected at 15°,
    # so the second pass tries 5° steps next to its near misses and says so
    narrow = dataclasses.replace(GRIPPER, max_opening=30.0)
    q = plan(part, gripper=narrow, vise=VISE, rest_on="-z", suggest=False)
    ev = q.grips[stem.id - 1]
    assert ev.details["approaches_refined"] > 0
    assert ev.details["approaches_tried"] == 13 + ev.details["approaches_refined"]
    assert "near_misses" not in ev.details
    assert any(n.startswith("nothing was selected with approaches 15° apart") and "(1 grip)" in n
               and n.endswith(f"the selection is {q.selection.status}") for n in q.notes)


def test_handover_options_are_validated():
    from gripselect.errors import UsageError

    part = part_of(box(20, 20, 20))
    with pytest.raises(UsageError, match="unknown handover 'nope'"):
        plan(part, gripper=GRIPPER, vise=VISE, rest_on="-z", handover="nope")
    with pytest.raises(UsageError, match="handover_clearance must be"):
        plan(part, gripper=GRIPPER, vise=VISE, rest_on="-z", handover_clearance=float("inf"))


def test_retired_min_contact_field_is_a_clear_error(tmp_path):
    from gripselect.errors import DeviceError

    text = (DATA / "test-gripper.toml").read_text().replace('friction = 0.8', 'friction = 0.8\nmin_contact = 0.25')
    f = tmp_path / "g.toml"
    f.write_text(text)
    with pytest.raises(DeviceError, match=r"pad.min_contact: .*no longer used.*pad.min_contact_width"):
        load_gripper(f)


def test_counts_add_up():
    # every "N of M" in a failure message counts the same thing on both sides
    p = plan(part_of(prism([(0, 0), (40, 0), (40, 30), (25, 30), (25, 10), (15, 10), (15, 30), (0, 30)], 20)),
             gripper=GRIPPER, vise=VISE, rest_on="f1", posing="all")
    seen = 0
    for ev in list(p.grips) + list(p.clamps):
        for f in ev.failures:
            for n, m in re.findall(r"(\d+) of (\d+)", f.message):
                seen += 1
                assert int(n) <= int(m), f.message
    assert seen > 0


def test_stable_poses_have_margins_and_names(tmp_path):
    from gripselect.report.jsonout import plan_to_dict

    p = plan(part_of(box(40, 30, 10)), gripper=GRIPPER, rest_on="auto")
    doc = plan_to_dict(p)
    poses = doc["setup"]["stable_poses"]
    assert poses and poses[0]["name"] == "+".join(poses[0]["faces"])
    # a 40 x 30 x 10 block flat on its big face: the centre of mass is 15 mm from the
    # nearest edge of the support and 5 mm up, so the margin is 3
    assert poses[0]["margin"] == pytest.approx(3.0, rel=1e-6)


@pytest.mark.corpus
@pytest.mark.slow
def test_flange_rests_flat_and_is_handed_over():
    # the issue's case: io1 with the 2F-85 and the 6 in vise was refused ("every grip
    # interferes with clamp #5"); flat on f4 the pad slides 5.5 mm sideways off the
    # hub's rim (13.2) and the grasp across the hub hands over
    src = PARTS / "io1-ug-214.stp"
    if not src.exists():
        pytest.skip(f"{src} is missing (../shared/parts)")
    from gripselect.readers import read_part

    p = plan(read_part(src), gripper="robotiq-2f85", vise="orange-vise-ov6-200ds3", rest_on="auto")
    # --rest-on auto lays the flange flat on f4, not rolling on its rim and hub
    assert p.placement.faces == ("f4",)
    assert p.selection.status == "ok", p.selection.reasons
    assert p.selected_grip.pose.details["pad_moved"]["sideways_mm"] != 0


def test_hand_over_failure_is_honest(tmp_path):
    # a 10 mm MFCAD block in the 4.5 in vise: the 2F-85 grips it on the table, but the
    # jaws cover it to the top, so no grasp hands it over
    src = PARTS / "0-1-3-10-10-23.step"
    if not src.exists():
        pytest.skip(f"{src} is missing (../shared/parts)")
    from gripselect.readers import read_part

    devices = ["--gripper", "robotiq-2f85", "--vise", "orange-vise-ov45-160ss3"]
    p = plan(read_part(src), gripper="robotiq-2f85", vise="orange-vise-ov45-160ss3", rest_on="auto")
    assert p.selection.status == "no_handover"
    assert p.selection.pick_grip is not None  # it gets a grip on its own
    assert any("free above the jaws" in s for s in p.selection.suggestions)
    # the CLI: exit 1, the pick grasps in the MoveIt file, and a warning
    out = tmp_path / "grasps.json"
    r = subprocess.run([str(Path(sys.executable).with_name("gripselect")), "plan", str(src), *devices,
                        "--rest-on", "auto", "--moveit", str(out)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 1, r.stderr
    doc = json.loads(out.read_text())
    assert doc["status"] == "no_handover" and doc["grasps"]
    assert "warning:" in r.stderr and "pick grasps" in r.stderr
    assert "to fix:" in r.stdout


def test_patch_distance_is_exact_in_one_plane_and_safe_across_planes():
    from shapely.geometry import box as rect

    eye = np.eye(4)
    # one plane (both at contact y = +5): two 10 x 10 squares 7 mm apart along x
    a = (rect(0, 0, 10, 10), None)
    b = (rect(17, 0, 27, 10), None)
    assert patch_distance(eye, 10.0, a, eye, 10.0, b) == pytest.approx(7.0, abs=1e-9)
    # perpendicular planes.  Grip patch A: x 0..10, z 0..10 in the plane y = 5.  Clamp
    # frame: its x along x, its y along -z, its z along y, at z = 2, so its patch (contact
    # y = +5) lies in the plane z = -3; its polygon (x 0..10, contact z 10..20) spans
    # y 10..20.  Nearest points (x, 5, 0) and (x, 10, -3): sqrt(34) apart
    turn = np.eye(4)
    turn[:3, :3] = np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], dtype=float)
    turn[:3, 3] = [0.0, 0.0, 2.0]
    d = patch_distance(eye, 10.0, (rect(0, 0, 10, 10), None), turn, 10.0, (rect(0, 10, 10, 20), None))
    assert math.sqrt(34) - SAMPLE_MM / 2 - 1e-9 <= d <= math.sqrt(34) + 1e-9
    # B moved to the plane z = 5, spanning y 0..10, x 2..8: it cuts through A (z -5..15)
    # along y = 5, so they are 0 apart, though no boundary point of one touches the other
    turn[:3, 3] = [0.0, 0.0, 10.0]
    assert patch_distance(eye, 10.0, (rect(0, -5, 10, 15), None), turn, 10.0, (rect(2, 0, 8, 10), None)) == 0.0


def test_plane_distance_is_shapelys_on_arrays():
    # the in-plane distance of the patch test: 0 on or in the polygon, else to the
    # nearest edge of any ring, as shapely.distance gives it point by point
    import shapely
    from shapely import affinity

    from gripselect.handover import _plane_distance

    rng = np.random.default_rng(3)
    shapes = [shapely.Point(0, 0).buffer(6.0, quad_segs=3).difference(shapely.box(-1, -1, 1, 1)),  # a hole
              affinity.rotate(shapely.box(-5, -2, 5, 2), 33.0),
              shapely.MultiPolygon([shapely.box(-8, -8, -4, -4), shapely.box(3, 3, 9, 5)])]
    for poly in shapes:
        x, z = rng.uniform(-12, 12, 400), rng.uniform(-12, 12, 400)
        want = shapely.distance(shapely.points(x, z), poly)
        got = _plane_distance(x, z, poly)
        assert got == pytest.approx(want, abs=1e-12)
        assert np.any(got == 0.0) and np.any(got > 1.0)
    # a point on an edge, and one in the hole (1 mm from its rim)
    assert _plane_distance(np.array([6.0, 0.0]), np.array([0.0, 0.0]), shapes[0]) == pytest.approx([0.0, 1.0])


def test_patch_distance_below_stops_only_when_the_answer_is_known():
    # with ``below`` the measure may stop at the first pair of sides nearer than it (the
    # hand-over's other pose pairs only count), so it returns a distance the patches come
    # within; otherwise, and whenever the least distance is not below, the exact one
    from scipy.spatial.transform import Rotation
    from shapely.geometry import box as rect

    rng = np.random.default_rng(11)
    seen = {"stopped": 0, "full": 0}
    for _ in range(150):
        g2p = np.eye(4)
        c2p = np.eye(4)
        c2p[:3, :3] = Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()
        c2p[:3, 3] = rng.uniform(-15, 15, 3)
        def patches():
            out = []
            for _ in range(2):
                x0, z0 = rng.uniform(-15, 10, 2)
                out.append(rect(x0, z0, x0 + rng.uniform(2, 12), z0 + rng.uniform(2, 12)))
            return tuple(out)
        gw, cw = rng.uniform(5, 30), rng.uniform(5, 30)
        gp, cp = patches(), patches()
        exact = patch_distance(g2p, gw, gp, c2p, cw, cp)
        assert exact >= 0.0
        for b in (exact / 2, exact + 1.0, 5.0):
            got = patch_distance(g2p, gw, gp, c2p, cw, cp, below=b)
            if exact < b:
                assert exact - 1e-12 <= got < b
                seen["stopped"] += got > exact
            else:
                assert got == exact
                seen["full"] += 1
    assert seen["full"] > 50 and seen["stopped"] > 0


def test_cross_skips_only_lines_that_miss_the_boxes(monkeypatch):
    # _cross answers "no" without an overlay when the planes' common line misses the grip
    # polygons' box or every clamp polygon's box; on random pairs of planes it must
    # answer what the overlays answer (CROSS_SLACK = inf turns the shortcut off)
    import shapely
    from scipy.spatial.transform import Rotation

    from gripselect import handover

    rng = np.random.default_rng(21)
    seen = {True: 0, False: 0}
    off = handover._off_line
    skipped = []
    monkeypatch.setattr(handover, "_off_line", lambda *a: skipped.append(off(*a)) or skipped[-1])
    for _ in range(400):
        g2c = np.eye(4)
        g2c[:3, :3] = Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()
        g2c[:3, 3] = rng.uniform(-5, 5, 3)

        def polys():
            x0, z0 = rng.uniform(-15, 0, 2)
            p = shapely.box(x0, z0, x0 + rng.uniform(5, 25), z0 + rng.uniform(5, 25))
            if rng.random() < 0.3:
                p = p.difference(p.centroid.buffer(1.0))
            return [p]

        gp, cp = polys(), polys()
        gy, cy = rng.uniform(-5, 5), rng.uniform(-5, 5)
        bounds = gp[0].bounds
        got = handover._cross(gp, gy, cp, cy, g2c, bounds)
        monkeypatch.setattr(handover, "CROSS_SLACK", math.inf)
        want = handover._cross(gp, gy, cp, cy, g2c, bounds)
        monkeypatch.setattr(handover, "CROSS_SLACK", 1e-9)
        assert got == want
        seen[want] += 1
    assert seen[True] > 40 and seen[False] > 40
    assert sum(skipped) > 40  # the shortcut answered many of the "no"s


def test_patch_distance_below_settles_on_the_nearest_vertices_when_they_are_near_enough():
    # pads and jaws in the same two planes (both contact frames the part's, both widths
    # 10 mm): on the side at y = +5 the pad's patch ends at x = 4 and the jaw's begins at
    # x = 5 (1 mm apart, exactly); their nearest vertices are √2 mm apart.  Below 5 mm the
    # vertices settle it (√2, a distance the patches come within); below 1.2 mm they do
    # not, and the exact 1 mm is measured; without ``below``, the exact distance
    from shapely.geometry import box as rect

    eye = np.eye(4)
    grip = (rect(0, 0, 4, 4), rect(-50, -50, -46, -46))
    clamp = (rect(5, 1, 9, 3), rect(60, 60, 64, 64))
    assert patch_distance(eye, 10.0, grip, eye, 10.0, clamp) == pytest.approx(1.0, abs=1e-12)
    assert patch_distance(eye, 10.0, grip, eye, 10.0, clamp, below=5.0) == pytest.approx(2 ** 0.5, abs=1e-12)
    assert patch_distance(eye, 10.0, grip, eye, 10.0, clamp, below=1.2) == pytest.approx(1.0, abs=1e-12)
    # a shared corner: 0, exactly, either way
    touching = (rect(4, 4, 8, 8), clamp[1])
    assert patch_distance(eye, 10.0, grip, eye, 10.0, touching, below=5.0) == 0.0
    assert patch_distance(eye, 10.0, grip, eye, 10.0, touching) == 0.0


def test_near_vertices_settles_what_conflict_settles_on_the_nearest_vertices():
    # three grasp poses against one clamp pose, in the frames of the test above: the
    # first's nearest vertices are √2 mm from the jaw's (settled); the second's patches
    # are far (their boxes more than the clearance apart: the full test says so); the
    # third's patch passes 1 mm from the jaw's, but its vertices are over 20 mm away
    # (not settled: the full test measures the 1 mm)
    from types import SimpleNamespace as NS

    from shapely.geometry import box as rect

    from gripselect.handover import near_vertices

    eye = np.eye(4)
    cand = NS(contact2part=eye, width=10.0)
    clamp = NS(patches=(rect(5, 1, 9, 3), rect(60, 60, 64, 64)))
    grasps = [NS(patches=(rect(0, 0, 4, 4), rect(-50, -50, -46, -46))),
              NS(patches=(rect(100, 100, 104, 104), rect(200, 200, 204, 204))),
              NS(patches=(rect(-20, 4, 30, 10), rect(-50, -50, -46, -46)))]
    got = near_vertices(cand, grasps, cand, clamp, clearance=5.0)
    assert got[0] == pytest.approx(2 ** 0.5, abs=1e-12) and got[1:] == [None, None]
    assert patch_distance(eye, 10.0, grasps[2].patches, eye, 10.0, clamp.patches, below=5.0) == pytest.approx(1.0)


def test_near_vertices_agrees_with_conflict_on_every_pose_pair_of_a_plan(monkeypatch):
    # a 10 × 10 × 40 mm bar upright in the 4.5 in vise: most pose pairs conflict, some
    # hand over.  Each clamp pose against all grasp poses of each grip, at once: where
    # near_vertices settles a pair, conflict() (counting only) gives the same conflict;
    # where it does not, the pair's boxes or nearest vertices are not near (192 pairs,
    # 162 settled when this was written)
    from gripselect import handover
    from gripselect.handover import HANDOVER_CLEARANCE as C, _gap, _sides, near_vertices, patches_conflict

    p = plan(part_of(box(10, 10, 40)), gripper="robotiq-2f85", vise="orange-vise-ov45-160ss3", rest_on="-z",
             posing="all")
    g, v = load_gripper("robotiq-2f85"), load_vise("orange-vise-ov45-160ss3")
    settled = []
    for ge in p.grips:
        for ce in p.clamps:
            gc, cc = p.candidate(ge.candidate), p.candidate(ce.candidate)
            for cp in ce.poses:
                got = near_vertices(gc, list(ge.poses), cc, cp)
                # measured in groups of poses (to bound the arrays' memory), the same
                with monkeypatch.context() as m:
                    m.setattr(handover, "NEAR_VERTICES_PAIRS", 1)
                    assert near_vertices(gc, list(ge.poses), cc, cp) == got
                for gp, d in zip(ge.poses, got):
                    if d is not None:
                        assert conflict(gc, gp, cc, cp, g, v, exact=False) == patches_conflict(d, C, False)
                    else:
                        a = _sides(np.asarray(gc.contact2part), gc.width, gp.patches)
                        b = _sides(np.asarray(cc.contact2part), cc.width, cp.patches)
                        gap = a.vertices[:, None, :] - b.vertices[None, :, :]
                        assert a.box is None or b.box is None or _gap(a.box, b.box) >= C \
                            or np.sqrt((gap ** 2).sum(axis=2)).min() >= C
                    settled.append(d is not None)
    assert any(settled) and not all(settled), (sum(settled), len(settled))
