"""STEP through XCAF: the product name, face names and face / solid colours, kept in the
Part and the JSON; ``--expose-color``; face ids ``fN`` in the same order as a plain
``STEPControl_Reader`` gives them."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("OCP")

from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut
from OCP.BRepGProp import BRepGProp
from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox, BRepPrimAPI_MakeCylinder
from OCP.collections import IndexedMap_TopoDS_Shape_TopTools_ShapeMapHasher as IndexedMap
from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt
from OCP.GProp import GProp_GProps
from OCP.IFSelect import IFSelect_RetDone
from OCP.Quantity import Quantity_Color, Quantity_TOC_sRGB
from OCP.STEPCAFControl import STEPCAFControl_Writer
from OCP.STEPControl import STEPControl_AsIs, STEPControl_Reader
from OCP.TCollection import TCollection_ExtendedString
from OCP.TDataStd import TDataStd_Name
from OCP.TDocStd import TDocStd_Document
from OCP.TopAbs import TopAbs_FACE, TopAbs_SOLID
from OCP.TopExp import TopExp
from OCP.TopoDS import TopoDS
from OCP.XCAFDoc import XCAFDoc_ColorGen, XCAFDoc_ColorSurf, XCAFDoc_DocumentTool
from typer.testing import CliRunner

from gripselect.cli import app
from gripselect.readers import read_part
from gripselect.readers import step as step_reader
from gripselect.report import validate
from gripselect.report.jsonout import part_to_dict

PARTS = Path(__file__).resolve().parents[2] / "shared" / "parts"


def _rgb(hex_color: str) -> Quantity_Color:
    r, g, b = (int(hex_color[i:i + 2], 16) / 255 for i in (1, 3, 5))
    return Quantity_Color(r, g, b, Quantity_TOC_sRGB)


def _faces(shape) -> list:
    m = IndexedMap()
    TopExp.MapShapes_s(shape, TopAbs_FACE, m)
    return [m.FindKey(i) for i in range(1, m.Size() + 1)]


def write_colored_step(shape, path: Path, *, product: str, color: str, faces: dict[int, tuple[str | None, str]]) -> Path:
    """Write ``shape`` with XCAF: product ``product`` of colour ``color``; ``faces``: face
    number (1-based, MapShapes order) → (face name or None, colour).  OCCT's writer does
    not write face names, so they are put into the file's ADVANCED_FACE records after,
    found through the face's overriding colour (each named face needs its own colour)."""
    doc = TDocStd_Document(TCollection_ExtendedString("XmlXCAF"))
    shapes = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    colors = XCAFDoc_DocumentTool.ColorTool_s(doc.Main())
    label = shapes.AddShape(shape, False)
    TDataStd_Name.Set_s(label, TCollection_ExtendedString(product))
    colors.SetColor(label, _rgb(color), XCAFDoc_ColorGen)
    all_faces = _faces(shape)
    for k, (_, c) in faces.items():
        sub = shapes.AddSubShape(label, all_faces[k - 1])
        colors.SetColor(sub, _rgb(c), XCAFDoc_ColorSurf)
    with step_reader._captured_messages():
        writer = STEPCAFControl_Writer()
        writer.SetColorMode(True)
        writer.SetNameMode(True)
        assert writer.Transfer(doc, STEPControl_AsIs)
        assert writer.Write(str(path)) == IFSelect_RetDone
    text = path.read_text()
    for name, c in (v for v in faces.values() if v[0]):
        # the face's colour record → its style → the OVER_RIDING_STYLED_ITEM naming the face
        r, g, b = (int(c[i:i + 2], 16) / 255 for i in (1, 3, 5))
        entities = dict(re.findall(r"^#(\d+) = (.*?);\s*$", text, flags=re.M | re.S))
        face_id = None
        for eid, body in entities.items():
            m = re.match(r"OVER_RIDING_STYLED_ITEM\('[^']*',\(#(\d+)\),#(\d+),", body)
            if m and _style_color(entities, m.group(1)) == pytest.approx((r, g, b), abs=2e-3):
                face_id = m.group(2)
        assert face_id is not None and entities[face_id].startswith("ADVANCED_FACE(''"), name
        text = re.sub(rf"^#{face_id} = ADVANCED_FACE\(''", f"#{face_id} = ADVANCED_FACE('{name}'", text, flags=re.M)
    path.write_text(text)
    return path


def _style_color(entities: dict[str, str], ref: str, depth: int = 0):
    """Follow a style's references to its COLOUR_RGB (or a predefined colour)."""
    body = entities[ref]
    m = re.match(r"COLOUR_RGB\('[^']*',([-\d.Ee+]+),([-\d.Ee+]+),([-\d.Ee+]+)\)", body)
    if m:
        return tuple(float(x) for x in m.groups())
    named = re.match(r"DRAUGHTING_PRE_DEFINED_COLOUR\('(\w+)'\)", body)
    if named:
        return {"red": (1, 0, 0), "green": (0, 1, 0), "blue": (0, 0, 1), "yellow": (1, 1, 0), "white": (1, 1, 1),
                "black": (0, 0, 0), "magenta": (1, 0, 1), "cyan": (0, 1, 1)}[named.group(1)]
    if depth > 8:
        return None
    for sub in re.findall(r"#(\d+)", body):
        found = _style_color(entities, sub, depth + 1)
        if found is not None:
            return found
    return None


# a 40 × 30 × 20 mm block; MakeBox's faces in MapShapes order: f1 x = 0, f2 x = 40,
# f3 y = 0, f4 y = 30, f5 z = 0, f6 z = 20
BLOCK_FACES = {1: (None, "#0000ff"), 2: ("keep-free", "#0000fe"), 6: ("datum-A", "#00ff00")}


@pytest.fixture(scope="module")
def block(tmp_path_factory) -> Path:
    shape = BRepPrimAPI_MakeBox(40.0, 30.0, 20.0).Shape()
    return write_colored_step(shape, tmp_path_factory.mktemp("colors") / "block.step", product="Clamp block",
                              color="#d02711", faces=BLOCK_FACES)


def test_colored_step_keeps_names_and_colors(block):
    part = read_part(block)
    assert part.name == "Clamp block"
    assert part.meta["color"] == "#d02711"
    assert [f.name for f in part.faces] == ["f1", "f2", "f3", "f4", "f5", "f6"]
    assert [f.color for f in part.faces] == ["#0000ff", "#0000fe", "#d02711", "#d02711", "#d02711", "#00ff00"]
    assert [f.cad_name for f in part.faces] == [None, "keep-free", None, None, None, "datum-A"]
    # the faces are where MakeBox puts them: the ids did not move
    np.testing.assert_allclose(part.face("f2").normal, [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(part.face("f6").normal, [0, 0, 1], atol=1e-12)
    assert part.resolve("#0000FF") == ("f1",) and part.resolve("#d02711") == ("f3", "f4", "f5")


def test_colors_in_the_json(block):
    doc = part_to_dict(read_part(block))
    assert doc["name"] == "Clamp block" and doc["color"] == "#d02711"
    assert doc["faces"][1] == {"id": "f2", "name": "keep-free", "color": "#0000fe"}
    assert doc["faces"][2] == {"id": "f3", "name": None, "color": "#d02711"}
    # a part without names or colours has neither key
    plain = part_to_dict(read_part(Path(__file__).parents[1] / "src" / "gripselect" / "examples" / "cube.flat"))
    assert "faces" not in plain and "color" not in plain


runner = CliRunner()


def _plan(*args):
    return runner.invoke(app, ["plan", *[str(a) for a in args]])


def test_expose_color_exposes_the_faces_of_that_color(block):
    r = _plan(block, "--vise", "cdws-vise", "--rest-on", "-z", "--expose-color", "#0000FF", "--json")
    assert r.exit_code in (0, 1), r.output
    doc = json.loads(r.stdout)
    validate(doc)
    assert doc["setup"]["expose"] == ["#0000ff"]
    assert doc["part"]["faces"][0]["color"] == "#0000ff"
    by_faces = {tuple(c["faces"]): c for c in doc["candidates"]}
    # f1 (blue) is exposed: the clamp across x (f1, f2) is refused for it; f2 is #0000fe,
    # another colour, and the y pair is free
    codes = {k: [f["code"] for f in c["clamp"]["failures"]] for k, c in by_faces.items()}
    assert "exposed_face" in codes[("f1", "f2")]
    assert "exposed_face" not in codes[("f3", "f4")]
    # both blues: the same as --expose f1 --expose f2
    r2 = _plan(block, "--vise", "cdws-vise", "--rest-on", "-z", "--expose-color", "#00f", "--expose-color", "#0000fe", "--json")
    r3 = _plan(block, "--vise", "cdws-vise", "--rest-on", "-z", "--expose", "f1", "--expose", "f2", "--json")
    d2, d3 = json.loads(r2.stdout), json.loads(r3.stdout)
    assert [[f["code"] for f in c["clamp"]["failures"]] for c in d2["candidates"]] == \
        [[f["code"] for f in c["clamp"]["failures"]] for c in d3["candidates"]]
    assert "contact face f2 belongs to exposed #0000fe" in json.dumps(d2["candidates"])
    assert d2["selection"]["clamp"] == d3["selection"]["clamp"]


def test_expose_color_errors(block, tmp_path):
    r = _plan(block, "--vise", "cdws-vise", "--expose-color", "red")
    assert r.exit_code == 2 and "error: --expose-color 'red': expected a colour #RRGGBB" in r.output
    r = _plan(block, "--vise", "cdws-vise", "--expose-color", "#123456")
    assert r.exit_code == 2
    assert "has no face of colour #123456; its faces' colours are #0000fe, #0000ff, #00ff00, #d02711" in r.output
    cube = Path(__file__).parents[1] / "src" / "gripselect" / "examples" / "cube.flat"
    r = _plan(cube, "--vise", "cdws-vise", "--expose-color", "#123456")
    assert r.exit_code == 2 and "its file gives its faces no colours" in r.output


def test_setup_file_exposes_by_color(block, tmp_path):
    # a cell file lists colours among its exposed entities, as --expose-color does
    cell = tmp_path / "cell.toml"
    cell.write_text('vise = "cdws-vise"\n[part]\nrest_on = "-z"\nexpose = ["#0000FF", "f6"]\n')
    r = _plan(block, "--setup", cell, "--json")
    assert r.exit_code in (0, 1), r.output
    by_setup = json.loads(r.stdout)
    r2 = _plan(block, "--vise", "cdws-vise", "--rest-on", "-z", "--expose-color", "#0000ff", "--expose", "f6", "--json")
    by_options = json.loads(r2.stdout)
    failures = [[f["code"] for f in c["clamp"]["failures"]] for c in by_setup["candidates"]]
    assert failures == [[f["code"] for f in c["clamp"]["failures"]] for c in by_options["candidates"]]
    assert "exposed_face" in failures[0]  # f1 & f2: f1 is blue
    assert by_setup["selection"]["clamp"] == by_options["selection"]["clamp"]
    # a colour no face has is an error naming the colours there are
    cell.write_text('vise = "cdws-vise"\n[part]\nrest_on = "-z"\nexpose = ["#123456"]\n')
    r = _plan(block, "--setup", cell)
    assert r.exit_code == 2 and "has no face of colour #123456; its faces' colours are" in r.output


def test_inspect_lists_the_file_s_colors_and_face_names(block):
    r = runner.invoke(app, ["inspect", str(block)], env={"COLUMNS": "120"})
    assert r.exit_code == 0, r.output
    assert "Clamp block (step, mm)" in r.stdout
    lines = [ln.strip() for ln in r.stdout.splitlines()]
    assert "face colours (--expose-color):" in lines
    assert {"#0000fe f2", "#0000ff f1", "#00ff00 f6", "#d02711 f3, f4, f5"} <= set(lines)
    assert "named faces: f2 keep-free, f6 datum-A" in lines
    cube = Path(__file__).parents[1] / "src" / "gripselect" / "examples" / "cube.flat"
    plain = runner.invoke(app, ["inspect", str(cube)])
    assert plain.exit_code == 0 and "colours" not in plain.stdout and "named faces" not in plain.stdout


def _plain_faces(path: Path):
    """(area, centroid) of each face of the file's solid in a plain STEPControl_Reader's
    MapShapes order: gripselect's order before it read through XCAF."""
    reader = STEPControl_Reader()
    with step_reader._captured_messages():
        assert reader.ReadFile(str(path)) == IFSelect_RetDone
        reader.TransferRoots()
    solids = IndexedMap()
    TopExp.MapShapes_s(reader.OneShape(), TopAbs_SOLID, solids)
    out = []
    for f in _faces(solids.FindKey(1)):
        props = GProp_GProps()
        BRepGProp.SurfaceProperties_s(TopoDS.Face(f), props)
        out.append((props.Mass(), np.array(props.CentreOfMass().Coord())))
    return out


def _assert_same_order(part, plain):
    assert len(part.faces) == len(plain)
    for f, (area, centroid) in zip(part.faces, plain):
        assert f.area == pytest.approx(area, rel=1e-5, abs=1e-6), f.name
        np.testing.assert_allclose(f.centroid, centroid, atol=1e-4 * max(1.0, float(np.abs(centroid).max())), err_msg=f.name)


def test_face_ids_keep_the_plain_reader_s_order(tmp_path, block):
    shape = BRepPrimAPI_MakeBox(60.0, 40.0, 25.0).Shape()
    for x, y, r in ((15, 20, 5), (45, 20, 8)):
        cyl = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(x, y, -1), gp_Dir(0, 0, 1)), r, 27).Shape()
        shape = BRepAlgoAPI_Cut(shape, cyl).Shape()
    path = write_colored_step(shape, tmp_path / "plate.step", product="plate", color="#808080",
                              faces={7: (None, "#ff0000")})
    part = read_part(path)
    assert part.counts["faces"] == 8
    _assert_same_order(part, _plain_faces(path))
    _assert_same_order(read_part(block), _plain_faces(block))


@pytest.mark.corpus
@pytest.mark.parametrize("name,colors", [
    # every face of the NIST test part in the one colour the file gives its solid
    ("nist_ctc_01_asme1_rd.stp", {"#98aaaf": 139}),
    # a part whose faces are coloured by feature: three colours
    ("0041_isolated_blends_test_09_colored.stp", {"#03a6a6": 10, "#27ff18": 45, "#d02711": 29}),
])
def test_corpus_part_keeps_its_colors(name, colors):
    path = PARTS / name
    if not path.exists():
        pytest.skip("../shared/parts is not here")
    part = read_part(path)
    assert {k: len(v) for k, v in part.entities.items() if k.startswith("#")} == colors
    assert all(f.color for f in part.faces)
    assert part.name == path.stem  # the product's name in both files
    _assert_same_order(part, _plain_faces(path))


# -- the HTML report offers the file's colours ------------------------------------------------------


def test_html_report_offers_the_file_s_colors(block, tmp_path):
    from gripselect.planner import plan
    from gripselect.report.html import html_report, view_model

    pl = plan(read_part(block), vise="cdws-vise", rest_on="-z")
    view = view_model(pl)
    assert view["part"]["face_colors"] == ["#0000ff", "#0000fe", "#d02711", "#d02711", "#d02711", "#00ff00"]
    assert 'id="gs-file-colors"' in html_report(pl)
    cube = plan(Path(__file__).parents[1] / "src" / "gripselect" / "examples" / "cube.flat", vise="cdws-vise", rest_on="f4")
    assert view_model(cube)["part"]["face_colors"] is None
    assert 'id="gs-file-colors"' not in html_report(cube)


def test_html_file_colors_in_the_browser(block, tmp_path):
    from test_report_html import _chromium, Chromium, _load  # the report tests' headless Chromium

    from gripselect.planner import plan
    from gripselect.report.html import write_html

    exe = _chromium()
    if exe is None:
        pytest.skip("headless Chromium is not installed (Debian: apt-get install chromium)")
    path = write_html(plan(read_part(block), vise="cdws-vise", rest_on="-z"), tmp_path / "block.html")
    b = Chromium(exe)
    try:
        try:
            b.send("Browser.getVersion", timeout=30)
        except Exception as exc:  # pragma: no cover - a broken install
            pytest.skip(f"{exe} does not start headless: {exc}")
        page, url = _load(b, path)
        names = "JSON.stringify(document.getElementById('gs-grasp').data.map(t => t.name))"
        assert not any(n.startswith("file colour") for n in json.loads(page.eval(names)))
        page.eval("(() => { const c = document.getElementById('gs-file-colors'); c.click(); return true })()")
        page.wait_for("window.gripselect.state.fileColors === true")
        page.wait_for("document.getElementById('gs-grasp').data.some(t => t.name === 'file colour #0000ff')")
        shown = json.loads(page.eval(names))
        assert {"file colour #0000ff", "file colour #0000fe", "file colour #d02711", "file colour #00ff00"} <= set(shown)
        colors = json.loads(page.eval("JSON.stringify(document.getElementById('gs-grasp').data"
                                      ".filter(t => t.name.startsWith('file colour')).map(t => t.color))"))
        assert sorted(colors) == ["#0000fe", "#0000ff", "#00ff00", "#d02711"]
        # and back to the roles
        page.eval("(() => { document.getElementById('gs-file-colors').click(); return true })()")
        page.wait_for("window.gripselect.state.fileColors === false")
        page.wait_for("!document.getElementById('gs-grasp').data.some(t => t.name.startsWith('file colour'))")
        assert page.errors() == [] and page.requests(url) == []
    finally:
        b.close()
