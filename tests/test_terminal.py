"""The terminal at 80 columns (and piped): nothing cut; --version; -V / -v; "did you mean";
unposed candidates shown as not evaluated, never as failures."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from importlib import resources
from pathlib import Path

import pytest
from typer.testing import CliRunner

from flatgen import box, prism
from gripselect import __version__, plan
from gripselect.cli import app
from gripselect.report import validate
from gripselect.report.table import NOT_EVALUATED, stage_rows

CUBE = str(resources.files("gripselect") / "examples" / "cube.flat")
SRC = str(Path(__file__).resolve().parents[1] / "src")
runner = CliRunner()


def cli80(*args) -> subprocess.CompletedProcess:
    """The real entry point, output piped (not a terminal), COLUMNS=80."""
    env = dict(os.environ, COLUMNS="80", PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-c", "from gripselect.cli import main; main()", *map(str, args)],
                          capture_output=True, text=True, env=env, timeout=300)


@pytest.fixture(scope="module")
def slab(tmp_path_factory) -> Path:
    # 2 × 3 × 4 in on its 2 × 3 face: the 4 in pair is along the table normal and too wide
    # for the 2F-85; posed best first, the 3 in pair is never posed
    p = tmp_path_factory.mktemp("slab") / "slab.flat"
    p.write_text(box(2, 3, 4, name="slab"))
    return p


def _codes(doc) -> set[str]:
    return {f["code"] for c in doc["candidates"] for role in ("grip", "clamp") if c[role]
            for f in c[role]["failures"]}


def test_plan_table_at_80_columns_cuts_nothing(tmp_path):
    # a channel with a narrow slot and a thin lip (in): many kinds of failure
    part = tmp_path / "channel.flat"
    profile = [(0, 0), (1.6, 0), (1.6, 1.0), (0.95, 1.0), (0.95, 0.2), (0.65, 0.2), (0.65, 1.0), (0.05, 1.0),
               (0.05, 0.9), (0, 0.9)]
    part.write_text(prism(profile, 1.5, name="channel"))
    args = ["plan", part, "-g", "robotiq-2f85", "-V", "orange-vise-ov45-160ss3", "--rest-on", "-z", "--posing", "all"]
    js = cli80(*args, "--json")
    doc = json.loads(js.stdout)
    codes = _codes(doc)
    assert {"finger_does_not_fit", "small_contact", "collision_part", "shallow_clamp"} <= codes, codes
    r = cli80(*args, "-v")
    assert r.returncode in (0, 1), r.stderr
    lines = r.stdout.splitlines()
    assert max(len(line) for line in lines) <= 80
    for code in codes:
        assert re.search(rf"\b{code}\b", r.stdout), code
    # nothing ends in an ellipsis but the FILTER row's shortened id lists ("#1,2,…")
    for line in lines:
        for m in re.finditer(r"(\S*)…", line):
            assert re.fullmatch(r"#[\d,]+", m.group(1)), line
    # the devices (what the user types) are whole, and -v listed every candidate
    for c in doc["candidates"]:
        assert re.search(rf"^\s+{c['id']}\s+{c['faces'][0]} & {c['faces'][1]}\s", r.stdout, re.M), c["id"]


def test_devices_and_help_at_80_columns():
    r = cli80("devices")
    assert r.returncode == 0, r.stderr
    assert max(len(line) for line in r.stdout.splitlines()) <= 80
    for name in ("orange-vise-ov45-160ss3", "orange-vise-ov6-200ds3", "schunk-egk40"):
        assert re.search(rf"^\s+{name}\s", r.stdout, re.M), name
    assert "…" not in r.stdout
    for cmd, words in (("plan", ["gripselect.plan/1", "docs/mechanics.md", "--max-file-mb", "--table-clearance",
                                 "moveit_msgs/Grasp-shaped", "GRIPSELECT_MAX_FILE_MB;"]),
                       ("batch", ["--memory-limit", "--retry-failed", "--progress", "--no-progress", "--scheduler"])):
        h = cli80(cmd, "--help")
        assert h.returncode == 0, h.stderr
        assert max(len(line) for line in h.stdout.splitlines()) <= 80
        for w in words:
            assert w in h.stdout, (cmd, w)


def test_version():
    r = runner.invoke(app, ["--version"])
    assert r.exit_code == 0
    assert r.stdout.strip() == f"gripselect {__version__}"


def test_short_options():
    r = runner.invoke(app, ["plan", CUBE, "-g", "cdws-gripper", "-V", "cdws-vise", "--rest-on", "f4", "--expose", "S2", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["devices"]["vise"]["name"] == "cdws-vise"
    quiet = runner.invoke(app, ["plan", CUBE, "-g", "cdws-gripper", "--rest-on", "f4"])
    loud = runner.invoke(app, ["plan", CUBE, "-g", "cdws-gripper", "--rest-on", "f4", "-v"])
    assert loud.exit_code == quiet.exit_code == 0
    assert "seconds per stage" in loud.stdout and "seconds per stage" not in quiet.stdout


@pytest.mark.parametrize("args, message", [
    (["-g", "robotiq-2f86"], "no device 'robotiq-2f86' (did you mean 'robotiq-2f85'?)"),
    (["-g", "cdws-gripper", "-V", "orange-vise-ov6-200ds"], "(did you mean 'orange-vise-ov6-200ds3'?)"),
    (["-g", "cdws-gripper", "--material", "stel"], "unknown material 'stel' (did you mean 'steel'?)"),
    (["-g", "cdws-gripper", "--scoring", "robst"], "unknown scoring 'robst' (did you mean 'robust'?)"),
    (["-g", "cdws-gripper", "--posing", "bets"], "unknown posing 'bets' (did you mean 'best'?)"),
    (["-g", "cdws-gripper", "--rest-on", "autoo"], "unknown --rest-on 'autoo' (did you mean 'auto'?)"),
    (["-g", "cdws-gripper", "--materal", "steel"], "No such option: --materal (Possible options: --material)"),
])
def test_did_you_mean(args, message):
    r = runner.invoke(app, ["plan", CUBE, *args])
    assert r.exit_code == 2, r.output
    assert message in r.stderr


def test_rest_on_faces_and_directions_are_not_taken_for_typos():
    for rest in ("f4", "-z", "z", "0,0,-1", "auto", "all"):
        r = runner.invoke(app, ["plan", CUBE, "-g", "cdws-gripper", "--rest-on", rest, "--json"])
        assert "unknown --rest-on" not in r.stderr, (rest, r.stderr)


def test_no_suggestion_for_a_far_name():
    r = runner.invoke(app, ["plan", CUBE, "-g", "zzzz"])
    assert r.exit_code == 2
    assert "did you mean" not in r.stderr and "no device 'zzzz'" in r.stderr


def test_unposed_are_not_evaluated_not_failures(slab):
    p = plan(slab, gripper="robotiq-2f85", rest_on="-z", posing="best")
    pending = [e.candidate for e in p.grips if e.pending]
    assert pending, "the slab should leave a candidate unposed"
    filt = dict(stage_rows(p))["FILTER"]
    assert f"{NOT_EVALUATED}" in filt and "all practical" not in filt
    r = runner.invoke(app, ["plan", str(slab), "-g", "robotiq-2f85", "--rest-on", "-z", "--posing", "best", "--json"])
    doc = json.loads(r.stdout)
    validate(doc)
    by_id = {c["id"]: c for c in doc["candidates"]}
    for cid in pending:
        g = by_id[cid]["grip"]
        assert g["status"] == "not_evaluated" and not g["practical"] and g["failures"] == []
    assert {c["grip"]["status"] for c in doc["candidates"]} == {"practical", "failed", "not_evaluated"}
    t = cli80("plan", slab, "-g", "robotiq-2f85", "--rest-on", "-z", "--posing", "best")
    row = re.search(rf"^\s+{pending[0]}\s.*$\n.*$", t.stdout, re.M).group(0)
    assert "not evaluated" in row and "(best-first" in row
    assert re.search(rf"^\s+{pending[0]}\s+\S+ & \S+\s+[\d.]+\s+\S+\s+-\s", t.stdout, re.M), "score shown as -"
