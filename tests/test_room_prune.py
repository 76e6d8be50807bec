"""Big parts: the faces no finger or jaw fits in front of are left out of the pairs.

On a part with tens of thousands of faces the walls a slot apart outnumber the rest, and
the pairs across a row of features grow as the cube of the features: when the pairs far
outnumber the faces, the planner finds the faces with less room in front of them than
any device's contact needs, once, and leaves their pairs out (``--posing all`` keeps
every pair).  Here on a comb: a base with
teeth 3 mm apart, far too close for the test gripper's 10 mm finger and pad or the test
vise's 15 mm jaw.
"""

from __future__ import annotations

from pathlib import Path

import pytest

import gripselect.planner as planner
from flatgen import prism
from gripselect.devices import load_gripper, load_vise
from gripselect.planner import plan
from gripselect.poses import faces_without_room
from gripselect.raycast import ray_caster
from gripselect.readers.flatfile import parse_flat
from gripselect.report.jsonout import plan_to_dict

DATA = Path(__file__).parent / "data"
GRIPPER = load_gripper(DATA / "test-gripper.toml")
VISE = load_vise(DATA / "test-vise.toml")


def comb(n: int, tooth: float = 4.0, slot: float = 3.0, margin: float = 15.0, base: float = 5.0, height: float = 8.0):
    """A CCW (x, z) profile: a base with n teeth ``slot`` apart on top."""
    length = 2 * margin + n * tooth + (n - 1) * slot
    pts = [(0.0, 0.0), (length, 0.0), (length, base)]
    for i in range(n - 1, -1, -1):
        x0 = margin + i * (tooth + slot)
        pts += [(x0 + tooth, base), (x0 + tooth, base + height), (x0, base + height), (x0, base)]
    return pts + [(0.0, base)]


def _walls(part):
    """The teeth's side walls: (those facing -x, those facing +x), left to right."""
    walls = [f for f in part.planar_faces if abs(f.normal[0]) > 0.99 and f.centroid[2] > 5.0]
    left = sorted((f for f in walls if f.normal[0] < 0), key=lambda f: f.offset * f.normal[0])
    right = sorted((f for f in walls if f.normal[0] > 0), key=lambda f: f.offset)
    return left, right


def test_the_walls_a_slot_apart_have_no_room():
    part = parse_flat(prism(comb(12), 20.0), units="mm")
    left, right = _walls(part)
    assert len(left) == len(right) == 12
    # every wall but the two outer ones faces its neighbour 3 mm away
    got = faces_without_room(part, ray_caster(part), 10.05, 5.0)
    assert got == {f.index for f in left[1:]} | {f.index for f in right[:-1]}
    # 3 mm is room enough for a contact that needs less
    assert faces_without_room(part, ray_caster(part), 2.9, 5.0) == frozenset()
    # slots wider than what is needed: nothing is left out
    wide = parse_flat(prism(comb(12, slot=12.0), 20.0), units="mm")
    assert faces_without_room(wide, ray_caster(wide), 10.05, 5.0) == frozenset()


def test_the_room_is_asked_only_when_the_pairs_far_outnumber_the_faces():
    # 12 teeth: 195 pairs to compare among 54 faces, under ROOM_PAIRS_PER_FACE a face;
    # 20 teeth: 483 among 86, over it (the pairs across the teeth grow as their square)
    from gripselect.extract import ROOM_PAIRS_PER_FACE, extract

    for teeth, asked in ((12, False), (20, True)):
        part = parse_flat(prism(comb(teeth), 20.0), units="mm")
        calls, stats = [], {}
        plain = extract(part)
        found = extract(part, stats=stats, room=lambda faces: calls.append(len(faces)) or frozenset())
        assert (stats["pairs_tested"] > ROOM_PAIRS_PER_FACE * len(part.planar_faces)) == asked
        assert calls == ([len(part.planar_faces)] if asked else [])
        # a room that leaves nothing out changes nothing
        assert [(c.faces, c.width) for c in found] == [(c.faces, c.width) for c in plain]


def test_a_big_part_leaves_out_the_pairs_without_room_and_selects_what_posing_all_selects(monkeypatch):
    # (20 teeth: 86 planar faces; the threshold lowered so that the comb counts as big)
    monkeypatch.setattr(planner, "LARGE_PART_FACES", 10)
    text = prism(comb(20), 20.0)
    part = parse_flat(text, units="mm")
    left, right = _walls(part)
    inner = {f.name for f in left[1:]} | {f.name for f in right[:-1]}
    pruned = plan(part, gripper=GRIPPER, vise=VISE, rest_on="-z")
    every = plan(parse_flat(text, units="mm"), gripper=GRIPPER, vise=VISE, rest_on="-z", posing="all")
    assert not any(set(c.faces) & inner for c in pruned.candidates)
    note = [n for n in pruned.notes if "free in front of them" in n]
    assert len(note) == 1 and "86 planar faces: 38 have less than 10.05 mm free in front of them everywhere" in note[0]
    assert not any("free in front of them" in n for n in every.notes)
    # posing all keeps the pairs across the teeth (all 210 of them), and refuses every
    # one that has an inner wall: no finger or jaw fits
    across = [c for c in every.candidates if set(c.faces) <= {f.name for f in left + right}]
    assert len(across) == 20 * 21 // 2
    for evs in (every.grips, every.clamps):
        for ev in evs:
            if set(every.candidates[ev.candidate - 1].faces) & inner:
                assert not ev.practical, (ev.candidate, ev.codes)
    # and the two plans select the same grasp and clamp, scored the same
    for p in (pruned, every):
        assert p.selection.status == "ok"
    a, b = pruned.selection, every.selection
    assert pruned.candidates[a.grip - 1].faces == every.candidates[b.grip - 1].faces
    assert pruned.candidates[a.clamp - 1].faces == every.candidates[b.clamp - 1].faces
    assert pruned.grip_scores[a.grip].value == pytest.approx(every.grip_scores[b.grip].value, abs=1e-9)
    assert pruned.clamp_scores[a.clamp].value == pytest.approx(every.clamp_scores[b.clamp].value, abs=1e-9)


def test_plans_of_one_part_with_the_same_gripper_and_other_candidates_do_not_share_poses(monkeypatch):
    # on a big part the candidates depend on the devices (the widest opening) and on the
    # posing; the gripper's poses, kept by candidate number for the next plan with the
    # same gripper, must not be handed to another list of candidates.  (They were: the
    # second plan below, with a vise that opens wider, selected another plan's pair.)
    monkeypatch.setattr(planner, "LARGE_PART_FACES", 10)
    text = prism(comb(12, slot=12.0), 20.0)
    wide_vise = load_vise("orange-vise-ov6-200ds3")
    part = parse_flat(text, units="mm")
    first = plan(part, gripper=GRIPPER, vise=VISE, rest_on="-z")
    second = plan(part, gripper=GRIPPER, vise=wide_vise, rest_on="-z")
    assert len(first.candidates) != len(second.candidates)
    fresh = plan(parse_flat(text, units="mm"), gripper=GRIPPER, vise=wide_vise, rest_on="-z")
    a, b = plan_to_dict(second), plan_to_dict(fresh)
    for d in (a, b):
        d.pop("timings_s", None)
    assert a == b


def test_face_samples_known_grid_and_the_same_in_a_batch():
    # a 10 × 4 region sampled 2 mm apart: the grid 0, 2, … 10 by 0, 2, 4, kept where it
    # lies 0.25 mm inside: x = 2, 4, 6, 8 at y = 2; a 0.4 mm strip gets one point on it
    import numpy as np
    import shapely

    from gripselect.poses import _face_samples

    block, strip = shapely.box(0, 0, 10, 4), shapely.box(20, 0, 20.4, 30)
    fid, x, y = _face_samples(np.array([block], dtype=object), 2.0)
    assert fid.tolist() == [0] * 4 and x.tolist() == [2, 4, 6, 8] and y.tolist() == [2] * 4
    fid, x, y = _face_samples(np.array([strip], dtype=object), 2.0)
    assert len(x) == 1 and strip.contains(shapely.Point(x[0], y[0]))
    both = _face_samples(np.array([block, strip], dtype=object), 2.0)
    assert both[0].tolist() == [0] * 4 + [1]
    assert both[1].tolist() == [2, 4, 6, 8, x[0]] and both[2].tolist() == [2] * 4 + [y[0]]
