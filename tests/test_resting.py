"""Stable resting poses (--rest-on auto / all), cylinders and the default scorer's choices."""

from __future__ import annotations

import json
from importlib import resources

import numpy as np
import pytest
from typer.testing import CliRunner

from flatgen import box, prism
from gripselect.cli import app
from gripselect.planner import plan, plan_all
from gripselect.readers.flatfile import parse_flat
from gripselect.world import stable_poses
from test_poses import GRIPPER

CUBE = str(resources.files("gripselect") / "examples" / "cube.flat")


def test_box_stable_poses_are_its_faces_largest_most_probable():
    part = parse_flat(box(40, 30, 12), units="mm")
    poses = stable_poses(part)
    assert sorted(p.faces for p in poses) == sorted((f.name,) for f in part.faces)
    assert sum(p.probability for p in poses) == pytest.approx(1.0)
    # the 40 × 30 faces (f1 bottom, f3 top) are the most probable, then 40 × 12, then 30 × 12
    assert {poses[0].faces, poses[1].faces} == {("f1",), ("f3",)}
    areas = [part.face(p.faces[0]).area for p in poses]
    assert areas == sorted(areas, reverse=True)
    for p in poses:
        np.testing.assert_allclose(p.down, part.face(p.faces[0]).normal)


def test_rest_on_auto_uses_the_most_probable():
    part = parse_flat(box(40, 30, 12), units="mm")
    p = plan(part, gripper=GRIPPER, rest_on="auto")
    assert p.placement.faces in (("f1",), ("f3",))
    assert p.placement.probability == pytest.approx(stable_poses(part)[0].probability)
    assert any("most probable of 6 stable poses" in n for n in p.notes)


def test_rest_on_all_plans_each_pose():
    part = parse_flat(box(40, 30, 12), units="mm")
    plans = plan_all(part, gripper=GRIPPER)
    assert len(plans) == 6
    assert [p.placement.probability for p in plans] == sorted((p.placement.probability for p in plans), reverse=True)
    # standing on a 30 × 12 end the part is 40 tall: the 30 mm pair is gripped at mid-height
    r = CliRunner().invoke(app, ["plan", CUBE, "-g", "cdws-gripper", "-V", "cdws-vise", "--rest-on", "all", "--json"])
    assert r.exit_code == 0
    doc = json.loads(r.stdout)
    assert doc["schema"] == "gripselect.plans/1" and len(doc["plans"]) == 6


def test_hex_bar_gets_flat_grasps():
    import math

    r = 10.0  # across corners 20, across flats 10√3
    hexagon = [(r * math.cos(math.radians(60 * k)), r * math.sin(math.radians(60 * k))) for k in range(6)]
    part = parse_flat(prism(hexagon, 50), units="mm")
    p = plan(part, gripper=GRIPPER, rest_on="f1")
    planar = [c for c in p.candidates if c.kind == "planar" and abs(c.axis[1]) < 0.5]
    assert len(planar) == 3
    assert all(c.width == pytest.approx(10 * math.sqrt(3)) for c in planar)
    assert p.selection.status == "ok"
    assert p.candidate(p.selection.grip).kind == "planar"


def test_shaft_gets_a_cylinder_grasp():
    # the bundled shaft: Ø1 in × 3 in along x; it rests on its side
    part = parse_flat((resources.files("gripselect") / "examples" / "shaft.flat").read_text())
    poses = stable_poses(part)
    assert poses[0].faces == ("f1",)  # lying on its cylinder, the whole roll counted once
    assert poses[0].probability > 0.8
    p = plan(part, gripper=GRIPPER, rest_on="auto")
    assert p.selection.status == "ok"
    assert abs(p.placement.down[2]) == pytest.approx(1.0)  # the roll snaps to a candidate's direction
    cyl = {tuple(np.round(c.axis, 3)): c for c in p.candidates if c.kind == "cylinder"}
    across = cyl.get((0.0, 1.0, 0.0)) or cyl[(0.0, -1.0, 0.0)]  # the horizontal diameter
    assert across.width == pytest.approx(25.4)
    assert p.grips[across.id - 1].practical
    # the vertical diameter would put a finger under the shaft; the diagonals hit the table
    vertical = cyl.get((0.0, 0.0, 1.0)) or cyl[(0.0, 0.0, -1.0)]
    assert p.grips[vertical.id - 1].codes == ("bad_orientation",)
    assert all(p.grips[c.id - 1].codes == ("collision_table",) for k, c in cyl.items() if 0.1 < abs(k[2]) < 0.9)
    # the best grip is across the diameter or end to end, both sensible
    assert p.candidate(p.selection.grip).kind in ("cylinder", "planar")


def test_default_scorer_on_the_cube_trial_explains_itself():
    r = CliRunner().invoke(app, ["plan", CUBE, "-g", "cdws-gripper", "-V", "cdws-vise", "--rest-on", "f4", "--expose", "S2", "--json"])
    assert r.exit_code == 0
    doc = json.loads(r.stdout)
    assert doc["scoring"] == "default"
    sel = doc["selection"]
    # the same sensible choice as the thesis: clamp across x, grip across y
    assert (sel["clamp"]["candidate"], sel["grip"]["candidate"]) == (1, 2)
    grip = doc["candidates"][1]
    b = grip["score_breakdown"]
    for key in ("term_holding", "term_contact", "term_centring", "term_clearance", "safety_factor", "force_needed_N"):
        assert key in b
    # 5 in aluminium cube: 5.53 kg; 2 × 0.3 × 200 N = 120 N against 1.5 g × 5.53 kg = 81.4 N
    assert b["safety_factor"] == pytest.approx(120 / (127**3 * 1e-9 * 2700 * 1.5 * 9.80665), rel=1e-3)
    assert b["term_contact"] == pytest.approx(1.0) and b["term_centring"] == pytest.approx(1.0)
    assert grip["grip"]["details"]["ferrari_canny_epsilon"] > 0
    # the impossible grip says why it scores nothing
    assert doc["candidates"][0]["score_breakdown"]["reason"] == "no feasible pose"


def test_rest_on_an_entity_whose_faces_face_every_way_is_an_error():
    # found by fuzzing: the shell s1 holds all six faces, whose normals sum to zero
    # (this was a ValueError from normalising the zero vector)
    from gripselect.errors import SetupError

    with pytest.raises(SetupError, match=r"--rest-on s1: its faces are not coplanar-facing; name one face"):
        plan(CUBE, gripper=GRIPPER, rest_on="s1")
    with pytest.raises(SetupError, match=r"--rest-on e1: its faces are not coplanar-facing"):
        plan(CUBE, gripper=GRIPPER, rest_on="e1")  # an edge's two faces, at 90°


def test_centre_of_mass_outside_the_hull_is_an_error_not_a_hang():
    # found by `make fuzz` (damaged BREP files): an inconsistent model whose exact centre
    # of mass lay outside its mesh's convex hull sent trimesh's stable-pose search into an
    # endless loop (it resamples the centre of mass until it is inside)
    from dataclasses import replace

    from gripselect.errors import ReadError
    from gripselect.part import MassProperties

    part = parse_flat(box(4, 3, 2), units="mm")
    mass = part.mass
    outside = replace(part, mass_properties=MassProperties(volume=mass.volume, centroid=np.array([10.0, 1.5, 1.0]),
                                                inertia=mass.inertia, exact=mass.exact))
    with pytest.raises(ReadError, match=r"centre of mass \(10, 1\.5, 1\) mm lies outside the convex hull of its mesh"):
        stable_poses(outside)
    assert stable_poses(part)  # the consistent model still has its poses


def test_box_pose_probabilities_are_the_solid_angles_of_its_faces():
    # every face of a box stands, so its chance is the solid angle it subtends at the
    # centre over 4π: a centred a × b rectangle at distance d subtends
    # 4 asin(ab / sqrt((a² + 4d²)(b² + 4d²)))
    import math

    part = parse_flat(box(40, 30, 12), units="mm")
    poses = {p.faces[0]: p.probability for p in stable_poses(part)}

    def share(a, b, d):
        return math.asin(a * b / math.sqrt((a * a + 4 * d * d) * (b * b + 4 * d * d))) / math.pi

    by_area = {round(part.face(f).area): p for f, p in poses.items()}
    assert by_area[1200] == pytest.approx(share(40, 30, 6), rel=1e-9)
    assert by_area[480] == pytest.approx(share(40, 12, 15), rel=1e-9)
    assert by_area[360] == pytest.approx(share(30, 12, 20), rel=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_quasi_static_poses_agree_with_trimesh(seed):
    # the array version of the quasi-static model gives trimesh's answer, poses that
    # topple included: random convex bodies with the centre of mass off-centre
    import trimesh

    from gripselect.world import _quasi_static

    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(60, 3)) * [30.0, 20.0, 10.0]
    mesh = trimesh.convex.convex_hull(pts)
    com = mesh.centroid + (mesh.vertices[0] - mesh.centroid) * 0.4
    assert np.all(np.einsum("ij,ij->i", com - mesh.triangles_center, mesh.face_normals) < 0)  # inside
    downs, probs = _quasi_static(mesh.convex_hull, com)
    transforms, ref = trimesh.poses.compute_stable_poses(mesh, center_mass=com)
    ref_downs = np.array([np.linalg.inv(T[:3, :3]) @ [0.0, 0.0, -1.0] for T in transforms])
    assert len(downs) == len(ref_downs) < len(mesh.faces)  # some faces topple
    assert probs.sum() == pytest.approx(1.0, abs=1e-9)
    for d, p in zip(ref_downs, ref):
        k = int(np.argmax(downs @ d))
        np.testing.assert_allclose(downs[k], d, atol=1e-9)
        assert probs[k] == pytest.approx(p, abs=1e-12)
