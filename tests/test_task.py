"""Task-level commands (issue 16): the vocabulary, the thesis' cube sequence, regrasps,
no-sequence reasons and operation faces left free."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from flatgen import box, prism
from gripselect.cli import app
from gripselect.devices import load_gripper, load_vise
from gripselect.errors import UsageError
from gripselect.readers.flatfile import parse_flat
from gripselect.report.taskout import task_to_dict, validate_task
from gripselect.taskplan import task
from gripselect.taskspec import load_task_file, parse_task

CUBE = str(resources.files("gripselect") / "examples" / "cube.flat")
CUBE_TASK = "TRANSFER cube FROM table TO vise FOR deburring S2"
CUBE_ARGS = ["task", CUBE, CUBE_TASK, "--gripper", "cdws-gripper", "--vise", "cdws-vise", "--rest-on", "f4"]
DATA = Path(__file__).parent / "data"
TASK_GRIPPER = load_gripper(DATA / "task-gripper.toml")
TEST_VISE = load_vise(DATA / "test-vise.toml")
SEQUENCE = ["approach", "grasp", "lift", "carry", "insert", "clamp", "release", "retreat", "operation",
            "approach", "grasp", "unclamp", "lift", "carry", "place", "release", "retreat"]


def run(args):
    return CliRunner().invoke(app, args)


@pytest.fixture(scope="module")
def cube_doc():
    result = run(CUBE_ARGS + ["--json"])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


# -- vocabulary --------------------------------------------------------------------------------------


def test_parse_transfer_and_grasp():
    s = parse_task("transfer part from pallet to vise for deburring e3 e7 S2")
    assert (s.verb, s.part, s.source, s.target, s.operation, s.entities) == (
        "TRANSFER", "part", "table", "vise", "deburring", ("e3", "e7", "S2"))
    g = parse_task("GRASP part FOR painting f4,f5")
    assert (g.verb, g.source, g.operation, g.entities) == ("GRASP", None, "painting", ("f4", "f5"))
    assert parse_task("GRASP part").operation is None


@pytest.mark.parametrize("text, match", [
    ("", "empty task"),
    ("TRANSFR part", r"unknown verb 'TRANSFR'; expected one of: TRANSFER, GRASP"),
    ("TRANSFER part FROM table TO oven", r"word 6: unknown place 'oven'; expected one of: table, vise"),
    ("TRANSFER part FROM table", r"needs 'TO <place>'"),
    ("TRANSFER part TO vise", r"word 3: expected FROM, found 'TO'"),
    ("TRANSFER part FROM vise TO table", r"from the table to the vise"),
    ("TRANSFER part FROM table TO vise FOR welding e1", r"unknown operation 'welding'; expected one of: deburring, "
                                                        r"painting, machining, inspection"),
    ("TRANSFER part FROM table TO vise FOR deburring", r"needs the entities"),
    ("GRASP part WITH care", r"word 3: expected FOR, found 'WITH'"),
    ("GRASP part FOR machining f3", r"machining happens in the vise"),
])
def test_parse_errors_name_the_word(text, match):
    with pytest.raises(UsageError, match=match):
        parse_task(text)


@pytest.mark.parametrize("command, match", [
    ("TRANSFER cube FROM table TO vise FOR deburring e99", r"has no entity 'e99'; deburring takes edges .*e12"),
    ("GRASP cube FOR painting e1", r"'e1' is an edge; painting takes faces .*f6"),
    ("GRASP widget FOR painting f1", r"unknown part 'widget'; expected one of: cube, cuboid, part"),
    ("TRANSFER cube FROM table TO kiln", r"unknown place 'kiln'"),
])
def test_cli_bad_words_exit_2(command, match):
    result = run(["task", CUBE, command, "-g", "cdws-gripper", "-v", "cdws-vise", "--rest-on", "f4"])
    assert result.exit_code == 2
    assert "Traceback" not in result.output
    import re

    assert re.search(match, result.stderr), result.stderr


def test_task_file_forms(tmp_path):
    a = tmp_path / "a.toml"
    a.write_text('command = "TRANSFER part FROM table TO vise FOR deburring S2"\n')
    b = tmp_path / "b.toml"
    b.write_text('[task]\nverb = "TRANSFER"\npart = "cube"\nfrom = "table"\nto = "vise"\noperation = "deburring"\n'
                 'entities = ["S2"]\n')
    sa, sb = load_task_file(a), load_task_file(b)
    assert (sa.verb, sa.operation, sa.entities) == (sb.verb, sb.operation, sb.entities) == ("TRANSFER", "deburring", ("S2",))
    bad = tmp_path / "bad.toml"
    bad.write_text('verb = "TRANSFER"\ncolour = "red"\n')
    with pytest.raises(UsageError, match=r"bad.toml: unknown field 'colour'"):
        load_task_file(bad)
    result = run(["task", CUBE, "--task", str(b), "-g", "cdws-gripper", "-v", "cdws-vise", "--rest-on", "f4", "--json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["clamp"]["candidate"] == 1


# -- the thesis' cube ------------------------------------------------------------------------------


def test_cube_transfer_is_the_trial(cube_doc):
    validate_task(cube_doc)
    assert cube_doc["schema"] == "gripselect.task/1"
    assert cube_doc["status"] == "ok" and cube_doc["regrasps"] == 0
    assert cube_doc["clamp"]["candidate"] == 1  # c.c. #1 (f1 & f4)
    assert [g["candidate"] for g in cube_doc["grasps"]] == [2, 2]  # g.c. #2 in and out
    assert [g["role"] for g in cube_doc["grasps"]] == ["pick", "unload"]
    assert [s["name"] for s in cube_doc["steps"]] == SEQUENCE
    assert [s["index"] for s in cube_doc["steps"]] == list(range(1, len(SEQUENCE) + 1))


def test_cube_steps_checked_and_commanded(cube_doc):
    steps = cube_doc["steps"]
    for s in steps:
        assert s["ok"], s
        against = {c["against"] for c in s["checks"]}
        if s["gripper2world"] is not None:
            assert "table" in against, s["name"]
    grasp = steps[1]
    assert grasp["gripper_opening_mm"] == pytest.approx(127.0) and grasp["gripper_force_N"] > 0
    clamp = steps[5]
    assert clamp["vise_opening_mm"] == pytest.approx(127.0) and clamp["vise_force_N"] > 0
    # the part ends clamped where the clamp pose says, in the world
    v2w = np.array(cube_doc["setup"]["vise2world"]["matrix"])
    p2v = np.array(cube_doc["clamp"]["pose"]["part2vise"]["matrix"])
    assert np.allclose(np.array(clamp["part2world"]["matrix"]), v2w @ p2v, atol=1e-5)
    # the grasp in the part is the same before and after the insertion
    g2w, p2w = np.array(steps[1]["gripper2world"]["matrix"]), np.array(steps[1]["part2world"]["matrix"])
    g2w_v, p2w_v = np.array(clamp["gripper2world"]["matrix"]), np.array(clamp["part2world"]["matrix"])
    assert np.allclose(np.linalg.inv(p2w) @ g2w, np.linalg.inv(p2w_v) @ g2w_v, atol=1e-5)


def test_cube_terminal_table_and_python_api():
    result = run(CUBE_ARGS)
    assert result.exit_code == 0, result.output
    for word in ("TASK", "CLAMP", "GRASPS", "steps", "insert", "unclamp", "c.c.= #1", "g.c.= #2"):
        assert word in result.stdout
    import gripselect

    t = gripselect.task(CUBE, CUBE_TASK, gripper="cdws-gripper", vise="cdws-vise", rest_on="f4")
    assert t.status == "ok" and t.clamp.candidate == 1 and [g.candidate for g in t.grasps] == [2, 2]


def test_output_file_and_moveit(tmp_path):
    out, mv = tmp_path / "t.json", tmp_path / "m.json"
    result = run(CUBE_ARGS + ["-o", str(out), "--moveit", str(mv)])
    assert result.exit_code == 0, result.output
    doc = json.loads(out.read_text())
    validate_task(doc)
    grasps = json.loads(mv.read_text())["grasps"]
    grasp_steps = [s for s in doc["steps"] if s["name"] == "grasp"]
    assert [g["step"] for g in grasps] == [s["index"] for s in grasp_steps]
    from gripselect.devices import gripper2parent

    g2parent = gripper2parent(load_gripper("cdws-gripper"), 127.0)
    g2parent = np.eye(4) if g2parent is None else g2parent
    for g, s in zip(grasps, grasp_steps):  # the parent link's pose in the world, in metres
        pos = g["grasp_pose"]["pose"]["position"]
        assert g["grasp_pose"]["header"]["frame_id"] == "world"
        parent2world = np.array(s["gripper2world"]["matrix"]) @ np.linalg.inv(g2parent)
        assert np.allclose([pos["x"], pos["y"], pos["z"]], parent2world[:3, 3] / 1000, atol=1e-6)


# -- regrasp -----------------------------------------------------------------------------------------


def block(z: float):
    """A 24 × 60 × z mm block; the test vise clamps only its 24 mm pair."""
    return parse_flat(box(24, 60, z, name="block"), units="mm")


@pytest.fixture(scope="module")
def regrasp_plan():
    # machining f1, the face the block lies on: it must face up in the vise, so the
    # gripper comes, in the vise, from the side that lies on the table at the pick
    return task(block(40), "TRANSFER block FROM table TO vise FOR machining f1", gripper=TASK_GRIPPER, vise=TEST_VISE,
                rest_on="f1")


def test_regrasp_one_put_down(regrasp_plan):
    t = regrasp_plan
    assert t.status == "ok", t.failures
    assert t.regrasps == 1
    assert t.grasp_roles == ("pick", "regrasp", "unload")
    assert t.grasp_where[0][0] == "f1" and t.grasp_where[1][1] == "vise"
    mid = t.grasp_where[0][1]
    assert mid not in ("f1", "vise")
    names = [s.name for s in t.steps]
    assert names[:7] == ["approach", "grasp", "lift", "carry", "place", "release", "retreat"]
    assert names[7:15] == ["approach", "grasp", "lift", "carry", "insert", "clamp", "release", "retreat"]
    # every step is checked against the table, and every one passes
    for s in t.steps:
        assert s.ok, (s.index, s.name, [c.message for c in s.checks if not c.ok])
        if s.gripper2world is not None:
            assert any(c.against == "table" for c in s.checks)
        if s.where == "vise" or s.where == "above the vise":
            assert any(c.against == "vise" for c in s.checks)
    # the intermediate placement rests on the table, and is a stable pose
    place = t.steps[4]
    low = (place.part2world[:3, :3] @ t.part.vertices.T + place.part2world[:3, 3:4])[2].min()
    assert low == pytest.approx(0.0, abs=1e-6)
    doc = task_to_dict(t)
    validate_task(doc)
    assert doc["regrasps"] == 1 and len(doc["grasps"]) == 3


def test_regrasp_legs_valid_at_both_ends(regrasp_plan):
    # each grasp picks and sets down without touching the table, and the one that goes
    # into the vise (and the one that comes out) hands over into the clamp
    from gripselect.handover import conflict
    from gripselect.poses import GraspOptions
    from gripselect.regrasp import valid_at

    t = regrasp_plan
    cc = t.base.candidate(t.clamp.candidate)
    for gr, (a, b) in zip(t.grasps, t.grasp_where):
        cand = t.base.candidate(gr.candidate)
        for end in (a, b):
            if end == "vise":
                assert conflict(cand, gr.pose, cc, t.clamp_pose, TASK_GRIPPER, TEST_VISE, 5.0) is None
            else:
                assert valid_at(t.part, cand, gr.pose, t.placements[end], TASK_GRIPPER, GraspOptions(),
                                t.base.tolerances) is None, (end, gr.candidate)
    # the direct way is refused at the pick: the vise grasps come from below the table there
    pick = t.placements["f1"]
    vise_grasp = t.grasps[1]
    why = valid_at(t.part, t.base.candidate(vise_grasp.candidate), vise_grasp.pose, pick, TASK_GRIPPER, GraspOptions(),
                   t.base.tolerances)
    assert why is not None and why[0] in ("collision_table", "bad_orientation")


def test_machined_face_up_and_free(regrasp_plan):
    t = regrasp_plan
    up = np.asarray(t.clamp_pose.part2vise)[:3, :3] @ t.part.face("f1").normal
    assert up[2] == pytest.approx(1.0, abs=1e-9)
    assert "f1" not in t.clamp_pose.support and "f1" not in t.base.candidate(t.clamp.candidate).faces


def test_no_regrasp_allowed_says_why():
    t = task(block(40), "TRANSFER block FROM table TO vise FOR machining f1", gripper=TASK_GRIPPER, vise=TEST_VISE,
             rest_on="f1", regrasp=False)
    assert t.status == "no_sequence"
    codes = {(s, c) for s, c, _ in t.failures}
    assert ("insert", "no_handover") in codes and ("regrasp", "no_regrasp") in codes


def test_no_sequence_measured_reason():
    # 22 mm tall: standing on f3 (f1 up, for machining) it stands 2 mm above the 20 mm jaws
    t = task(block(22), "TRANSFER block FROM table TO vise FOR machining f1", gripper=TASK_GRIPPER, vise=TEST_VISE,
             rest_on="f1")
    assert t.status == "no_sequence" and not t.steps
    (step, code, message), *rest = t.failures
    assert (step, code) == ("insert", "no_handover")
    assert "leaves 2.0 mm of the part above the jaws" in message and "needs at least 6.0 mm" in message
    assert any(s == "regrasp" for s, _, _ in rest)
    doc = task_to_dict(t)
    validate_task(doc)


def test_no_sequence_cli_exit_1(tmp_path):
    p = tmp_path / "block.flat"
    p.write_text(box(24, 60, 22, name="block"))
    out, page, mv = tmp_path / "t.json", tmp_path / "t.html", tmp_path / "m.json"
    result = run(["task", str(p), "TRANSFER block FROM table TO vise FOR machining f1", "--units", "mm",
                  "-g", str(DATA / "task-gripper.toml"), "-v", str(DATA / "test-vise.toml"), "--rest-on", "f1",
                  "--no-regrasp", "-o", str(out), "--html", str(page), "--moveit", str(mv)])
    assert result.exit_code == 1
    assert "no_handover" in result.stdout and "no sequence" in result.stderr
    doc = json.loads(out.read_text())
    validate_task(doc)
    assert doc["status"] == "no_sequence" and doc["steps"] == [] and doc["failures"]
    assert "Why there is no sequence" in page.read_text()
    assert json.loads(mv.read_text())["grasps"] == [] and "no grasps" in result.stderr


# -- operation faces ------------------------------------------------------------------------------


@pytest.mark.parametrize("entities", ["S2", "e1", "f3 f6"])
def test_operation_faces_never_under_jaws_or_floor(entities):
    t = task(CUBE, f"TRANSFER cube FROM table TO vise FOR deburring {entities}", gripper="cdws-gripper",
             vise="cdws-vise", rest_on="f4")
    op_faces = {f for fs in t.faces.values() for f in fs}
    if entities == "e1":
        assert op_faces == {"f1", "f3"}  # an edge frees the faces that meet at it
    if t.status != "ok":
        assert t.failures
        return
    jaws = set(t.base.candidate(t.clamp.candidate).faces)
    assert not (jaws & op_faces) and not (set(t.clamp_pose.support) & op_faces)
    op = next(s for s in t.steps if s.name == "operation")
    assert op.ok


def test_grasp_for_painting_leaves_faces_free():
    t = task(CUBE, "GRASP cube FOR painting f2 f5", gripper="cdws-gripper", rest_on="f4")
    assert t.status == "ok"
    assert [s.name for s in t.steps] == ["approach", "grasp", "lift", "hold"]
    assert not set(t.base.candidate(t.grasps[0].candidate).faces) & {"f2", "f5"}
    doc = task_to_dict(t)
    validate_task(doc)
    assert doc["setup"]["vise"] is None and doc["clamp"] is None and doc["grasps"][0]["role"] == "pick"
    # painting every face a practical grip could use leaves none
    t2 = task(CUBE, "GRASP cube FOR painting f2 f3", gripper="cdws-gripper", rest_on="f4")
    assert t2.status == "no_sequence"
    assert t2.failures[0][1] == "operation" and "f2" in t2.failures[0][2]


def test_grasp_for_inspection_keeps_face_visible():
    t = task(block(40), "GRASP block FOR inspection f3", gripper=TASK_GRIPPER, rest_on="f1")
    assert t.status == "ok"
    assert "f3" not in t.base.candidate(t.grasps[0].candidate).faces
    # the gripper comes from above, over f3, unless its boxes leave f3 visible
    from gripselect.taskplan import grip_operation_failure
    from gripselect.raycast import ray_caster

    gr = t.grasps[0]
    assert grip_operation_failure(t.spec, t.part, t.faces, t.base.candidate(gr.candidate), gr.pose, TASK_GRIPPER,
                                  ray_caster(t.part), t.base.tolerances) is None


def channel():
    """A C-channel: the top face of its lower flange (f3) lies under its upper flange."""
    profile = [(0, 0), (40, 0), (40, 5), (10, 5), (10, 25), (40, 25), (40, 30), (0, 30)]
    return parse_flat(prism(profile, 30, name="channel"), units="mm")


def test_machining_needs_the_face_up_and_open_above():
    part = channel()
    assert part.face("f3").normal[2] == pytest.approx(1.0) and part.face("f3").centroid[2] == pytest.approx(5.0)
    t = task(part, "TRANSFER channel FROM table TO vise FOR machining f3", gripper=TASK_GRIPPER, vise=TEST_VISE,
             rest_on="-z")
    assert t.status == "no_sequence"
    (step, code, message), = t.failures
    assert (step, code) == ("clamp", "operation")
    assert "not_facing_up: face f3 faces 90.0° from up" in message
    assert "not_reachable" in message and "of face f3 have the part above them" in message
    # the top of the upper flange is open above: it is machined standing on the bottom
    top = task(part, "TRANSFER channel FROM table TO vise FOR machining f7", gripper=TASK_GRIPPER, vise=TEST_VISE,
               rest_on="-z")
    assert top.status == "ok"
    up = np.asarray(top.clamp_pose.part2vise)[:3, :3] @ part.face("f7").normal
    assert up[2] == pytest.approx(1.0, abs=1e-9)


def test_inspection_needs_the_face_visible():
    t = task(channel(), "TRANSFER channel FROM table TO vise FOR inspection f3", gripper=TASK_GRIPPER, vise=TEST_VISE,
             rest_on="-z")
    assert t.status == "no_sequence"
    assert "not_visible" in t.failures[0][2] and "hidden by the part" in t.failures[0][2]


def test_setup_file_names_devices_and_pose(tmp_path):
    cell = tmp_path / "cell.toml"
    cell.write_text('gripper = "cdws-gripper"\nvise = "cdws-vise"\n[part]\nrest_on = "f4"\n')
    result = run(["task", CUBE, CUBE_TASK, "--setup", str(cell), "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["setup"]["gripper"] == "cdws-gripper" and doc["setup"]["rest_on"] == "f4"
    assert doc["clamp"]["candidate"] == 1 and [g["candidate"] for g in doc["grasps"]] == [2, 2]
    # the vise stands where --vise-at says
    moved = run(["task", CUBE, CUBE_TASK, "--setup", str(cell), "--vise-at", "500,100", "--json"])
    assert json.loads(moved.stdout)["setup"]["vise2world"]["position"][:2] == [500.0, 100.0]


def test_cli_needs_exactly_one_task(tmp_path):
    f = tmp_path / "t.toml"
    f.write_text('command = "GRASP part"\n')
    for args in ([], [CUBE_TASK, "--task", str(f)]):
        r = run(["task", CUBE, *args, "-g", "cdws-gripper", "-v", "cdws-vise", "--rest-on", "f4"])
        assert r.exit_code == 2 and "either as the second argument or with --task" in r.stderr
    help_text = run(["task", "--help"]).stdout
    for opt in ("--gripper", "--vise", "--setup", "--rest-on", "--json", "--output", "--html", "--moveit", "--task"):
        assert opt in help_text


def test_cube_trial_pair_with_the_thesis_scoring():
    t = task(CUBE, CUBE_TASK, gripper="cdws-gripper", vise="cdws-vise", rest_on="f4", scoring="seed")
    assert t.status == "ok" and t.regrasps == 0
    assert t.clamp.candidate == 1 and [g.candidate for g in t.grasps] == [2, 2]
