"""The CLI through its entry point: exit codes 0 / 1 / 2, JSON it prints, error messages."""

from __future__ import annotations

import json
import subprocess
import sys
from importlib import resources
from pathlib import Path

import pytest
from typer.testing import CliRunner

from flatgen import box, prism
from gripselect.cli import app
from gripselect.report import validate

CUBE = str(resources.files("gripselect") / "examples" / "cube.flat")
runner = CliRunner()


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


def test_ok_exit_0():
    r = run("plan", CUBE, "--gripper", "cdws-gripper", "--vise", "cdws-vise", "--rest-on", "f4")
    assert r.exit_code == 0, r.output
    assert "SELECTOR" in r.stdout


def test_no_feasible_exit_1(tmp_path):
    # a 10 in cube: wider than both devices open (7.5 in, 5.5 in)
    big = tmp_path / "big.flat"
    big.write_text(box(10, 10, 10, name="big"))
    r = run("plan", big, "--gripper", "cdws-gripper", "--vise", "cdws-vise", "--json")
    assert r.exit_code == 1
    doc = json.loads(r.stdout)
    validate(doc)
    assert doc["selection"]["status"] == "no_clamp"
    assert doc["selection"]["clamp"]["candidate"] is None
    assert all(c["clamp"]["failures"][0]["code"] == "too_wide" for c in doc["candidates"])
    assert "too_wide" in doc["selection"]["reasons"][0]


def test_no_grip_exit_1(tmp_path):
    # an 8 × 8 × 6 in slab lying flat, gripper alone: the 8 in pairs are wider than the
    # gripper opens (7.5 in) and the 6 in pair runs along the table normal; at 17 kg
    # of aluminium it is also over the gripper's 10 kg payload
    part = tmp_path / "slab.flat"
    part.write_text(box(8, 8, 6, name="slab"))
    r = run("plan", part, "--gripper", "cdws-gripper", "--rest-on", "-z", "--json")
    assert r.exit_code == 1, r.output
    doc = json.loads(r.stdout)
    assert doc["selection"]["status"] == "no_grip"
    codes = {f["code"] for c in doc["candidates"] for f in c["grip"]["failures"]}
    assert codes == {"bad_orientation", "too_wide", "overload"}


def test_bad_file_exit_2(tmp_path):
    bad = tmp_path / "bad.flat"
    bad.write_text("/PART MODEL\n/HEADER\n")
    r = run("plan", bad, "--gripper", "cdws-gripper")
    assert r.exit_code == 2
    assert r.stderr.startswith("error: ")
    assert "bad.flat:2: the file ends before /END_HEADER" in r.stderr


def test_usage_errors_exit_2(tmp_path):
    assert run("plan", CUBE).exit_code == 2  # no device at all
    assert "give a gripper, a vise or both" in run("plan", CUBE).stderr
    r = run("plan", CUBE, "--gripper", "no-such-gripper")
    assert r.exit_code == 2 and "no device 'no-such-gripper'" in r.stderr
    r = run("plan", CUBE, "--gripper", "cdws-vise")
    assert r.exit_code == 2 and "is a vise, not a gripper" in r.stderr
    r = run("plan", CUBE, "--gripper", "cdws-gripper", "--rest-on", "f9")
    assert r.exit_code == 2 and "has no entity 'f9'" in r.stderr
    r = run("plan", CUBE, "--vise", "cdws-vise", "--expose", "S9")
    assert r.exit_code == 2 and "has no entity 'S9'" in r.stderr
    r = run("plan", CUBE, "--gripper", "cdws-gripper", "--scoring", "magic")
    assert r.exit_code == 2 and "unknown scoring 'magic'" in r.stderr
    r = run("plan", tmp_path / "x.dwg", "--gripper", "cdws-gripper")
    assert r.exit_code == 2 and "unknown file type '.dwg'" in r.stderr
    assert run("plan").exit_code == 2  # click: missing argument
    assert run("frobnicate").exit_code == 2


def test_rest_on_direction_equals_face():
    by_face = json.loads(run("plan", CUBE, "-g", "cdws-gripper", "-V", "cdws-vise", "--rest-on", "f4", "--json").stdout)
    for spec in ("-x", "-1,0,0", "-2, 0, 0"):
        by_dir = json.loads(run("plan", CUBE, "-g", "cdws-gripper", "-V", "cdws-vise", "--rest-on", spec, "--json").stdout)
        assert by_dir["selection"] == by_face["selection"]
        assert by_dir["setup"]["table_normal"] == [1.0, 0.0, 0.0]


def test_without_rest_on_no_orientation_filter():
    doc = json.loads(run("plan", CUBE, "-g", "cdws-gripper", "--json").stdout)
    assert all("orientation" not in c["grip"]["checks"] for c in doc["candidates"])
    assert any("orientation filter did not run" in n for n in doc["notes"])


def test_output_file(tmp_path):
    out = tmp_path / "sub" / "plan.json"
    r = run("plan", CUBE, "-g", "cdws-gripper", "-V", "cdws-vise", "--rest-on", "f4", "-o", out)
    assert r.exit_code == 0
    validate(json.loads(out.read_text()))
    assert f"wrote {out}" in r.stdout.replace("\n", "")


def test_inspect_json():
    r = run("inspect", CUBE, "--json", "--faces")
    assert r.exit_code == 0
    doc = json.loads(r.stdout)
    assert doc["part"]["counts"]["faces"] == 6
    assert [f["name"] for f in doc["faces"]] == [f"f{i}" for i in range(1, 7)]
    assert doc["faces"][0]["normal"] == [1.0, 0.0, 0.0]


def test_inspect_table():
    r = run("inspect", CUBE)
    assert r.exit_code == 0 and "PARSER" in r.stdout and "FACER" in r.stdout


def test_devices_lists_builtins():
    r = run("devices", "--json")
    assert r.exit_code == 0
    names = {d["name"] for d in json.loads(r.stdout)}
    assert {"cdws-gripper", "cdws-vise"} <= names


def test_console_script_entry_point():
    # the installed script, as a user runs it
    exe = Path(sys.executable).with_name("gripselect")
    r = subprocess.run([str(exe), "plan", CUBE, "-g", "cdws-gripper", "-V", "cdws-vise", "--rest-on", "f4", "--expose", "S2", "--json"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["selection"]["grip"]["candidate"] == 2
    r = subprocess.run([str(exe), "plan", "missing.flat", "-g", "cdws-gripper"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.startswith("error: ") and "Traceback" not in r.stderr


def test_posing_option_reaches_the_planner_and_selects_the_same(tmp_path):
    from test_extract import staircase

    # a 12-step staircase: 13 grip evaluations pass the coarse filters, few enough that
    # auto and all pose every one; best poses best first (and says so in the notes), and
    # all three select the same grip and pose
    part = tmp_path / "stair.flat"
    part.write_text(prism([(x / 25.4, y / 25.4) for x, y in staircase(12)], 30 / 25.4, name="stair"))
    docs = {}
    for mode in ("auto", "all", "best"):
        r = run("plan", part, "--gripper", "robotiq-2f85", "--rest-on", "-z", "--posing", mode, "--json")
        assert r.exit_code == 0, r.output
        docs[mode] = json.loads(r.stdout)
        validate(docs[mode])
    picked = {mode: (d["selection"]["grip"]["candidate"], d["selection"]["grip"]["pose"]["approach_deg"])
              for mode, d in docs.items()}
    assert picked["auto"] == picked["all"] == picked["best"]
    best_first = "13 candidate evaluations passed the coarse filters: posed best first"
    assert any(n.startswith(best_first) for n in docs["best"]["notes"])
    assert not any(n.startswith(best_first) for n in docs["all"]["notes"] + docs["auto"]["notes"])
    assert not any("not posed" in json.dumps(c) for c in docs["all"]["candidates"])
    r = run("plan", part, "--gripper", "robotiq-2f85", "--posing", "first")
    assert r.exit_code == 2 and "unknown posing 'first'; choose one of auto, all, best" in r.output


def test_rest_on_all_refuses_outputs_that_need_one_plan(tmp_path):
    r = run("plan", CUBE, "--gripper", "cdws-gripper", "--rest-on", "all", "--html", tmp_path / "r.html")
    assert r.exit_code == 2
    assert "--html draw or test one plan, and --rest-on all makes one per stable pose" in r.output
    assert not (tmp_path / "r.html").exists()
