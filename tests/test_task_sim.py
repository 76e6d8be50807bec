"""`gripselect verify --task`: the pick, carry, insertion, clamp and release in MuJoCo."""

from __future__ import annotations

import json
from importlib import resources

import numpy as np
import pytest
from typer.testing import CliRunner

from gripselect.cli import app

pytest.importorskip("mujoco")

CUBE = str(resources.files("gripselect") / "examples" / "cube.flat")


@pytest.fixture(scope="module")
def cube_task_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("task") / "cube-task.json"
    result = CliRunner().invoke(app, ["task", CUBE, "TRANSFER cube FROM table TO vise FOR deburring S2", "-g",
                                      "cdws-gripper", "-v", "cdws-vise", "--rest-on", "f4", "-o", str(path)])
    assert result.exit_code == 0, result.output
    return path


def test_cube_ends_clamped_as_planned(cube_task_file):
    result = CliRunner().invoke(app, ["verify", CUBE, str(cube_task_file), "--task", "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    v = doc["verification"]
    assert v["ok"] is True
    assert v["position_error_mm"] <= 1.0 and v["angle_error_deg"] <= 2.0
    # the steps played: the pick, the carry, the insertion, the clamp, the release, the retreat
    steps = json.loads(cube_task_file.read_text())["steps"]
    assert [steps[i - 1]["name"] for i in v["steps"]] == ["approach", "grasp", "lift", "carry", "insert", "clamp",
                                                          "release", "retreat"]


def test_a_wrong_plan_is_caught(cube_task_file, tmp_path):
    # the plan claims the part ends 4 mm further along x than the gripper takes it
    doc = json.loads(cube_task_file.read_text())
    clamp = next(s for s in doc["steps"] if s["name"] == "clamp")
    m = np.array(clamp["part2world"]["matrix"])
    m[0, 3] += 4.0
    clamp["part2world"]["matrix"] = m.tolist()
    clamp["part2world"]["position"] = m[:3, 3].tolist()
    bad = tmp_path / "moved.json"
    bad.write_text(json.dumps(doc))
    result = CliRunner().invoke(app, ["verify", CUBE, str(bad), "--task", "--json"])
    assert result.exit_code == 1, result.output
    v = json.loads(result.stdout)["verification"]
    assert v["ok"] is False and v["position_error_mm"] == pytest.approx(4.0, abs=1.0)
    assert "from its planned clamp pose" in v["reason"]


def test_bad_task_files_exit_2(tmp_path, cube_task_file):
    plan_like = tmp_path / "plan.json"
    plan_like.write_text(json.dumps({"schema": "gripselect.plan/1"}))
    r = CliRunner().invoke(app, ["verify", CUBE, str(plan_like), "--task"])
    assert r.exit_code == 2 and "not a gripselect task plan" in r.stderr
    r = CliRunner().invoke(app, ["verify", CUBE, str(tmp_path / "none.json"), "--task"])
    assert r.exit_code == 2 and "no such task file" in r.stderr
    shaft = str(resources.files("gripselect") / "examples" / "shaft.flat")
    r = CliRunner().invoke(app, ["verify", shaft, str(cube_task_file), "--task"])
    assert r.exit_code == 2 and "was made for part" in r.stderr


def test_regrasp_sequence_ends_clamped():
    # the block that is put down once and taken again (test_task.py): the whole way in,
    # both legs, is played
    from pathlib import Path

    from flatgen import box
    from gripselect.devices import load_gripper, load_vise
    from gripselect.readers.flatfile import parse_flat
    from gripselect.sim.tasksim import verify_task
    from gripselect.taskplan import task

    data = Path(__file__).parent / "data"
    t = task(parse_flat(box(24, 60, 40, name="block"), units="mm"), "TRANSFER block FROM table TO vise FOR machining f1",
             gripper=load_gripper(data / "task-gripper.toml"), vise=load_vise(data / "test-vise.toml"), rest_on="f1")
    assert t.regrasps == 1
    r = verify_task(t)
    assert r.ok, r.reason
    names = [s.name for s in t.steps if s.index in r.steps]
    assert names.count("grasp") == 2 and "place" in names and names[-2:] == ["release", "retreat"]
