"""Issue 20's input gate: a pipe, a device or a link loop anywhere is exit 2 at once."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from gripselect.cli import app

EXAMPLES = Path(__file__).resolve().parents[1] / "src" / "gripselect" / "examples"
CUBE = EXAMPLES / "cube.flat"
runner = CliRunner()
EXE = Path(sys.executable).with_name("gripselect")


def _run(*args, timeout=60):
    # a subprocess with a deadline: a hang is a failure, not a stuck test run
    return subprocess.run([str(EXE), *map(str, args)], capture_output=True, text=True, timeout=timeout)


@pytest.fixture
def fifo(tmp_path):
    def make(name):
        p = tmp_path / name
        os.mkfifo(p)
        return p
    return make


@pytest.mark.parametrize("name", ["part.step", "part.flat", "part.stl", "part.igs", "part.3mf"])
def test_a_pipe_as_the_part_is_refused_at_once(fifo, name):
    r = _run("plan", fifo(name), "-g", "cdws-gripper")
    assert r.returncode == 2, r.stderr
    assert "is not a regular file (a pipe (FIFO))" in r.stderr and "Traceback" not in r.stderr


def test_dev_zero_and_a_link_loop_as_the_part(tmp_path):
    z = tmp_path / "zero.stl"
    z.symlink_to("/dev/zero")
    r = _run("plan", z, "-g", "cdws-gripper")
    assert r.returncode == 2 and "a character device" in r.stderr
    loop = tmp_path / "loop.step"
    loop.symlink_to(tmp_path / "loop.step")
    r = _run("plan", loop, "-g", "cdws-gripper")
    assert r.returncode == 2 and "symbolic link loop" in r.stderr


def test_a_pipe_as_a_device_setup_or_plan_file(fifo, tmp_path):
    r = _run("plan", CUBE, "-g", fifo("g.toml"))
    assert r.returncode == 2 and "is not a regular file" in r.stderr
    r = _run("plan", CUBE, "--setup", fifo("cell.toml"))
    assert r.returncode == 2 and "is not a regular file" in r.stderr
    r = _run("verify", CUBE, fifo("plan.json"))
    assert r.returncode == 2 and "is not a regular file" in r.stderr
    z = tmp_path / "zero.toml"
    z.symlink_to("/dev/zero")
    r = _run("plan", CUBE, "-g", z)
    assert r.returncode == 2 and "a character device" in r.stderr


def test_batch_with_a_pipe_records_an_error_and_goes_on(fifo, tmp_path):
    out = tmp_path / "out.jsonl"
    r = _run("batch", fifo("p.flat"), CUBE, "-o", out, "-g", "cdws-gripper", "--no-progress", "-j", "1")
    assert r.returncode in (0, 1), r.stderr
    import json

    recs = [json.loads(line) for line in out.read_text().splitlines()]
    by = {Path(x["path"]).name: x for x in recs}
    assert by["p.flat"]["status"] == "error" and "not a regular file" in by["p.flat"]["error"]
    assert by["cube.flat"]["status"] in ("ok", "no_grip", "no_clamp", "no_handover")


def test_deeply_nested_device_toml(tmp_path):
    f = tmp_path / "deep.toml"
    f.write_text("x = " + "[" * 50000 + "]" * 50000 + "\n")
    r = runner.invoke(app, ["plan", str(CUBE), "-g", str(f)])
    assert r.exit_code == 2 and ("nested too deeply" in r.output or "not valid TOML" in r.output)


def test_max_faces_refuses_a_step_file_before_occt_transfers_it(tmp_path):
    pytest.importorskip("OCP")
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox
    from OCP.gp import gp_Pnt
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer

    from gripselect.errors import LimitError
    from gripselect.limits import Limits
    from gripselect.readers import read_part

    shape = BRepPrimAPI_MakeBox(gp_Pnt(0, 0, 0), 64, 20, 10).Shape()
    for i in range(15):  # 15 slots: 6 + 4 x 15 = 66 faces
        shape = BRepAlgoAPI_Cut(shape, BRepPrimAPI_MakeBox(gp_Pnt(2 + 4 * i, -1, 5), 2, 22, 6).Shape()).Shape()
    path = tmp_path / "slots.step"
    w = STEPControl_Writer()
    w.Transfer(shape, STEPControl_AsIs)
    w.Write(str(path))
    with pytest.raises(LimitError, match=r"has 66 faces \(counted in the file's entity table, before OCCT reads it\)"):
        read_part(path, limits=Limits(max_faces=20))
    assert len(read_part(path, limits=Limits(max_faces=100)).faces) == 66
