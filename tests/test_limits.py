"""Input limits: file size and face / triangle counts, from Limits, the environment and the CLI."""

from __future__ import annotations

import re
from importlib import resources
from pathlib import Path

import pytest
from typer.testing import CliRunner

from flatgen import box
from gripselect.cli import app
from gripselect.errors import LimitError, UsageError
from gripselect.limits import DEFAULT_MAX_FACES, DEFAULT_MAX_FILE_MB, DEFAULT_MAX_TRIANGLES, Limits, resolve_limits
from gripselect.readers import read_part

CUBE = Path(str(resources.files("gripselect") / "examples" / "cube.flat"))
RAISE = r"raise it with --max-faces, GRIPSELECT_MAX_FACES or Limits\(max_faces=…\) \(0 = no limit\)"


@pytest.fixture(autouse=True)
def _no_env(monkeypatch):
    for var in ("GRIPSELECT_MAX_FILE_MB", "GRIPSELECT_MAX_FACES", "GRIPSELECT_MAX_TRIANGLES"):
        monkeypatch.delenv(var, raising=False)


def test_defaults():
    lim = Limits()
    assert (lim.max_file_mb, lim.max_faces, lim.max_triangles) == (DEFAULT_MAX_FILE_MB, DEFAULT_MAX_FACES, DEFAULT_MAX_TRIANGLES)
    assert (DEFAULT_MAX_FILE_MB, DEFAULT_MAX_FACES) == (512.0, 200_000)
    assert resolve_limits(None) == lim


def test_flat_face_count():
    with pytest.raises(LimitError, match=rf"cube\.flat: the part has 6 faces \(records in /FACES\), over the limit of 5; {RAISE}"):
        read_part(CUBE, limits=Limits(max_faces=5))
    assert len(read_part(CUBE, limits=Limits(max_faces=6)).faces) == 6
    assert len(read_part(CUBE, limits=Limits(max_faces=0)).faces) == 6  # 0: no limit


def test_file_size_is_checked_before_reading(tmp_path):
    big = tmp_path / "big.flat"
    big.write_bytes(b"\0" * (3 * 2**20))  # not a flat file: the size check comes first
    with pytest.raises(LimitError, match=r"big\.flat: the file is 3 MiB \(3145728 bytes\), over the limit of 2 MiB; "
                                         r"raise it with --max-file-mb, GRIPSELECT_MAX_FILE_MB or Limits\(max_file_mb=…\)"):
        read_part(big, limits=Limits(max_file_mb=2))


def test_environment(monkeypatch):
    monkeypatch.setenv("GRIPSELECT_MAX_FACES", "4")
    with pytest.raises(LimitError, match="over the limit of 4"):
        read_part(CUBE)
    assert len(read_part(CUBE, limits=Limits()).faces) == 6  # an explicit Limits wins
    monkeypatch.setenv("GRIPSELECT_MAX_FACES", "many")
    with pytest.raises(UsageError, match=r"GRIPSELECT_MAX_FACES='many': expected a whole number ≥ 0"):
        read_part(CUBE)
    monkeypatch.setenv("GRIPSELECT_MAX_FACES", "0")
    monkeypatch.setenv("GRIPSELECT_MAX_FILE_MB", "0.0001")
    with pytest.raises(LimitError, match=r"over the limit of 0.0001 MiB"):
        read_part(CUBE)


@pytest.mark.parametrize("kw", [{"max_faces": -1}, {"max_faces": 2.5}, {"max_file_mb": float("nan")}, {"max_triangles": True}])
def test_bad_limits(kw):
    with pytest.raises(UsageError, match=r"Limits\.\w+ must be"):
        Limits(**kw)


def test_cli_options(tmp_path):
    runner = CliRunner()
    r = runner.invoke(app, ["inspect", str(CUBE), "--max-faces", "3"])
    assert r.exit_code == 2 and re.search(r"error: .*cube\.flat: the part has 6 faces .* over the limit of 3", r.stderr)
    part = tmp_path / "box.flat"
    part.write_text(box(30, 20, 25))
    r = runner.invoke(app, ["plan", str(part), "--units", "mm", "--gripper", "cdws-gripper", "--max-file-mb", "0.0005"])
    assert r.exit_code == 2 and "over the limit of 0.0005 MiB" in r.stderr
    r = runner.invoke(app, ["plan", str(part), "--units", "mm", "--gripper", "cdws-gripper", "--rest-on", "all", "--max-faces", "2"])
    assert r.exit_code == 2 and "over the limit of 2" in r.stderr
    r = runner.invoke(app, ["inspect", str(part), "--units", "mm", "--max-faces", "6", "--max-file-mb", "1", "--json"])
    assert r.exit_code == 0, r.output


def test_plan_takes_limits():
    from gripselect import plan

    with pytest.raises(LimitError):
        plan(CUBE, gripper="cdws-gripper", limits=Limits(max_faces=1))


def test_mesh_triangles_and_regions(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    path = tmp_path / "ring.stl"
    trimesh.creation.annulus(r_min=4, r_max=10, height=5, sections=32).export(path)
    with pytest.raises(LimitError, match=r"ring\.stl: the part has 256 triangles \(in the mesh file\), over the limit of 100; "
                                         r"raise it with GRIPSELECT_MAX_TRIANGLES or Limits\(max_triangles=…\)"):
        read_part(path, limits=Limits(max_triangles=100))
    part = read_part(path)
    n = len(part.faces)
    with pytest.raises(LimitError, match=rf"the part has {n} faces \(regions found in the mesh\), over the limit of {n - 1}"):
        read_part(path, limits=Limits(max_faces=n - 1))


def test_cad_faces_before_meshing(tmp_path):
    pytest.importorskip("OCP")
    from test_step_reader import box as occt_box, write_brep, write_step

    step = write_step(occt_box(10, 20, 30), tmp_path / "b.step")
    # (a single-solid STEP file: counted in its entity table, before OCCT's transfer)
    with pytest.raises(LimitError, match=r"b\.step: the part has 6 faces \(counted in the file's entity table, before OCCT reads it\), over the limit of 5"):
        read_part(step, limits=Limits(max_faces=5))
    # read in a forked child (BREP), and in the isolated child (a damaged STEP): the limit comes back
    brep = write_brep(occt_box(10, 20, 30), tmp_path / "b.brep")
    with pytest.raises(LimitError, match=r"b\.brep: the part has 6 faces"):
        read_part(brep, limits=Limits(max_faces=5))
    text = step.read_text()
    damaged = tmp_path / "damaged.step"
    damaged.write_text(re.sub(r"#(\d+) = PRODUCT_RELATED_PRODUCT_CATEGORY\('part',\$,\(#(\d+)\)\);",
                              r"#\1 = PRODUCT_RELATED_PRODUCT_CATEGORY('part',$,(#99999));", text))
    assert damaged.read_text() != text
    with pytest.raises(LimitError, match=r"damaged\.step: the part has 6 faces"):
        read_part(damaged, limits=Limits(max_faces=5))
