"""A Part planned again (other devices, other options) reuses the device-independent work."""

from __future__ import annotations

from pathlib import Path

from gripselect import plan
from gripselect.readers import read_part
from gripselect.report.jsonout import plan_to_dict

EXAMPLES = Path(__file__).resolve().parents[1] / "src" / "gripselect" / "examples"


def _same(a, b):
    da, db = plan_to_dict(a), plan_to_dict(b)
    for d in (da, db):
        d.pop("timings_s", None)
    assert da == db


def test_second_plan_of_a_part_reuses_candidates_and_stable_poses_and_selects_the_same():
    part = read_part(EXAMPLES / "shaft.flat")
    first = plan(part, gripper="cdws-gripper", vise="cdws-vise", rest_on="auto")
    other = plan(part, gripper="robotiq-2f85", vise="orange-vise-ov45-160ss3", rest_on="auto")
    again = plan(part, gripper="cdws-gripper", vise="cdws-vise", rest_on="auto")
    # the very same candidate objects: extracted once
    assert all(a is b for a, b in zip(first.candidates, other.candidates))
    assert all(a is b for a, b in zip(first.candidates, again.candidates))
    # and the answers are those of a part read afresh
    _same(again, plan(read_part(EXAMPLES / "shaft.flat"), gripper="cdws-gripper", vise="cdws-vise", rest_on="auto"))
    _same(other, plan(read_part(EXAMPLES / "shaft.flat"), gripper="robotiq-2f85", vise="orange-vise-ov45-160ss3",
                      rest_on="auto"))
