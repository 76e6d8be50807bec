"""Selections frozen on shared real parts (issue 14.8): the faster code must select what
the code before it selected, to 1e-6 in the scores, or say here why a change is right.

The "before" values were measured with gripselect at 68f406b (before issues 13 and 14),
with --rest-on auto.  Each changed row names the rule that changed it.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from gripselect import plan
from gripselect.readers import read_part

PARTS = Path(__file__).resolve().parents[2] / "shared" / "parts"
TWO = ("robotiq-2f85", "orange-vise-ov45-160ss3")
CDWS = ("cdws-gripper", "cdws-vise")

# (file, devices, status, rests on, grip faces, clamp faces, grip score, clamp score, why changed)
FROZEN = [
    ("io1-ug-214.stp", TWO, "ok", ("f4",), ("f7", "f7"), ("f5", "f5"), 86.2925810623529, 36.862713449944806,
     "was no_grip resting on its rim and hub (p 0.382, margin 0.01): --rest-on auto now lays the flange flat on f4 "
     "(p 0.361, margin 3.46; issue 13.5).  The grasp across the hub f7 put its pad on the 4 mm rim and hit it; the "
     "pad now slides 5.5 mm sideways off the rim (13.2, the judge's io1 case), and that grasp hands over into the "
     "4.5 in vise (it was no_handover before the slide).  The hub is two faces, f7 and f11 (one cylinder, r 31, "
     "cut by the groove f9): the line across it is one contact of 22 mm over both (13.2), 86.3 where f7 alone gave 80.5"),
    ("io1-ug-214.stp", CDWS, "ok", ("f4",), ("f7", "f7"), ("f5", "f5"), 79.47886044407319, 52.11957757248848,
     "was no_grip on its rim; flat on f4 (13.5).  Across the hub f7 the pad hit the rim at every 15° approach; it "
     "now backs off 4.8 mm (13.2), so the grasp across "
     "the hub, f7 with f11 (one cylinder cut by a groove, now one line contact: 13.2), scores 79.5 and beats the "
     "grasp across f11 alone (64.2) chosen before; the clamp across f5 is unchanged"),
    ("nist_ftc_11_asme1_rb.stp", TWO, "no_clamp", ("f2",), None, None, None, None,
     "unchanged status; it now rests flat on f2 (13.5), not on a hull facet"),
    ("isolated-heuristics-test.stp", TWO, "no_grip", ("f3",), None, ("f3", "f5"), None, 99.9923718883393, None),
    ("isolated-heuristics-test.stp", CDWS, "ok", ("f3",), ("f7", "f9"), ("f3", "f5"), 76.17525658379674,
     93.24039333984729, None),
    ("cyl_w_rect_hole.stl", TWO, "ok", (), ("r1", "r1"), ("r1", "r1"), 90.10508301099192, 65.15310586176726,
     "was no_grip: grip and clamp on the one cylindrical side r1 shared a face (the thesis' rule); by geometry the "
     "pads and the jaws are apart on it (13.1, the round-shaft case)"),
    ("0041_isolated_blends_test_09_colored.stp", CDWS, "ok", ("f80",), ("f23", "f31"), ("f79", "f80"),
     55.85197756545403, 98.7008863826136,
     "was f22 & f31 (43.6): f22 and f23 are coplanar faces of one plane; a pad across both now counts both as one "
     "contact (13.2), so the grasp on f23 carries a 19.8 mm wide contact (0.52 of the pad) and scores 55.9.  "
     "55.851850 → 55.851978 (+1.3e-4) when the patches' mean radius ρ became exact (mechanics.patch_radius in "
     "closed form; the quadrature it replaces erred by up to 1.5e-4 of ρ, and this grasp's holding term is not "
     "saturated)"),
    ("face_recognition_sample_part.stp", TWO, "no_grip", ("f6",), None, ("f1", "f6"), None, 95.75399571421784, None),
    ("ANC101.stp", TWO, "no_grip", ("f8",), None, ("f6", "f8"), None, 99.48982205940547, None),
    ("0-1-3-10-10-23.step", TWO, "no_handover", ("f14",), None, ("f2", "f5"), None, 45.62700408849431,
     "was no_grip: the 22 mm pads cover under 25 % of this 10 mm MFCAD part's faces; contact is now judged by "
     "force (13.3) and grips exist, but none hands over into the vise: no_handover (13.4)"),
    ("nist_ftc_10_asme1_rb.stp", ("franka-hand", "orange-vise-ov45-160ss3"), "ok", ("f211",), ("f212", "f214"),
     ("f109", "f214"), 93.92437223337551, 83.97847404196676,
     "was f72 & f167 (91.06), which --posing all never selected: best-first posing left f212 & f214 unposed, "
     "its bound (score.grip_bound) counting the contact of f212 alone (203 mm² of the 289 mm² pad), though the "
     "pad reaches onto f109, coplanar with it (13.2), and the grasp scores 93.92.  The bound now counts the "
     "joined faces, and best-first selects what posing every candidate selects"),
    # (a pad's overlay with one of this part's faces is near-degenerate: the plain overlay
    # raises a TopologyException and the snap-rounded one must take over, see poses._overlay)
    ("gehause_rohteil.stp", ("franka-hand", "cdws-vise"), "ok", ("f21", "f32", "f43", "f48", "f64", "f65", "f71"),
     ("f12", "f45"), ("f48", "f85"), 60.91435613013272, 64.97538560419773, None),
]


def _id(row):
    return f"{row[0]}-{row[1][0]}"


@pytest.mark.parametrize("row", FROZEN, ids=_id)
def test_selection_is_frozen(row):
    name, (gripper, vise), status, rest, grip, clamp, grip_score, clamp_score, _why = row
    path = PARTS / name
    if not path.exists():
        pytest.skip(f"{path} is missing (../shared/parts)")
    p = plan(read_part(path), gripper=gripper, vise=vise, rest_on="auto")
    s = p.selection
    assert s.status == status, s.reasons
    assert (tuple(p.placement.faces) if p.placement else None) == rest
    assert (tuple(p.candidate(s.grip).faces) if s.grip else None) == grip
    assert (tuple(p.candidate(s.clamp).faces) if s.clamp else None) == clamp
    if grip_score is not None:
        assert abs(p.grip_scores[s.grip].value - grip_score) < 1e-6
    if clamp_score is not None:
        assert abs(p.clamp_scores[s.clamp].value - clamp_score) < 1e-6
