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


@pytest.mark.parametrize("factor,ok", [("25.4", True), ("-25.4", False), ("0.", False), ("1.E12", False),
                                       ("1.E-12", False)])
def test_step_length_unit_factor_must_be_positive_and_plausible(tmp_path, factor, ok):
    pytest.importorskip("OCP")
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox
    from OCP.gp import gp_Pnt
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer

    from gripselect.errors import ReadError
    from gripselect.readers import read_part

    base = tmp_path / "box.step"
    w = STEPControl_Writer()
    w.Transfer(BRepPrimAPI_MakeBox(gp_Pnt(0, 0, 0), 1, 2, 3).Shape(), STEPControl_AsIs)
    w.Write(str(base))
    text = base.read_text()
    import re

    m = re.search(r"#(\d+) = \( LENGTH_UNIT\(\) NAMED_UNIT\(\*\) SI_UNIT\(\.MILLI\.,\.METRE\.\) \);", text)
    assert m, "the writer's mm unit entity"
    n = m.group(1)
    text = text.replace(m.group(0), f"#{n} = ( CONVERSION_BASED_UNIT('INCH',#990001) LENGTH_UNIT() NAMED_UNIT(#990002) );\n"
                        f"#990001 = LENGTH_MEASURE_WITH_UNIT(LENGTH_MEASURE({factor}),#990003);\n"
                        "#990003 = ( LENGTH_UNIT() NAMED_UNIT(*) SI_UNIT(.MILLI.,.METRE.) );\n"
                        "#990002 = DIMENSIONAL_EXPONENTS(1.,0.,0.,0.,0.,0.,0.);")
    f = tmp_path / "unit.step"
    f.write_text(text)
    if ok:
        part = read_part(f)
        assert part.volume == pytest.approx(6 * 25.4 ** 3, rel=1e-6)  # inches, converted to mm
    else:
        with pytest.raises(ReadError, match="a length unit must be a positive factor"):
            read_part(f)


def test_a_byte_order_mark_does_not_break_a_flat_file(tmp_path):
    from gripselect.readers import read_part

    f = tmp_path / "bom.flat"
    f.write_bytes(b"\xef\xbb\xbf" + CUBE.read_bytes())
    assert len(read_part(f).faces) == len(read_part(CUBE).faces) == 6


@pytest.mark.parametrize("fmt", ["flat", "stl"])
def test_empty_units_are_an_error_not_the_default(tmp_path, fmt):
    import trimesh

    f = CUBE if fmt == "flat" else tmp_path / "b.stl"
    if fmt == "stl":
        trimesh.creation.box((10, 10, 10)).export(f)
    r = runner.invoke(app, ["inspect", str(f), "--units", ""])
    assert r.exit_code == 2 and "expected a length unit name" in r.output


def test_png_keeps_matplotlib_out_of_the_home_folder(tmp_path):
    pytest.importorskip("matplotlib")
    home, cache = tmp_path / "home", tmp_path / "cache"
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("MPLCONFIGDIR", "XDG_CACHE_HOME", "XDG_CONFIG_HOME")}
    env.update(HOME=str(home), GRIPSELECT_CACHE=str(cache))
    r = subprocess.run([str(EXE), "plan", str(CUBE), "-g", "cdws-gripper", "-V", "cdws-vise", "--rest-on", "f4",
                        "--png", str(tmp_path / "p.png")], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode in (0, 1), r.stderr
    assert (tmp_path / "p.png").stat().st_size > 1000
    assert not (home / ".config" / "matplotlib").exists() and not (home / ".cache" / "matplotlib").exists()
    assert (cache / "matplotlib").is_dir()


def test_a_3mf_that_unpacks_past_the_limit_is_refused_unpacked(tmp_path):
    import zipfile

    from gripselect.errors import LimitError
    from gripselect.limits import Limits
    from gripselect.readers import read_part

    f = tmp_path / "bomb.3mf"
    with zipfile.ZipFile(f, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("3D/3dmodel.model", b"\0" * (24 << 20))  # 24 MiB of zeros, some 24 KB packed
    assert f.stat().st_size < 1 << 20
    with pytest.raises(LimitError, match=r"unpacks to 24 MiB, over the limit of 8 MiB"):
        read_part(f, limits=Limits(max_file_mb=8))


def test_a_gltf_buffer_that_is_a_pipe_is_refused(fifo, tmp_path):
    import json

    fifo("buf.bin")
    f = tmp_path / "part.gltf"
    f.write_text(json.dumps({"asset": {"version": "2.0"}, "buffers": [{"uri": "buf.bin", "byteLength": 36}]}))
    r = _run("plan", f, "-g", "cdws-gripper")
    assert r.returncode == 2 and "buffer 'buf.bin'" in r.stderr and "is not a regular file" in r.stderr
