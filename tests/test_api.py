"""The Python API: plan() on paths, Parts, trimesh meshes and OCP shapes; selected_grip /
selected_clamp; part.mass; short reprs; dir(gripselect); the README snippet."""

from __future__ import annotations

import contextlib
import io
import re
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

import gripselect
from gripselect import Part, plan, read_part
from gripselect.errors import UsageError

CUBE = str(resources.files("gripselect") / "examples" / "cube.flat")
README = Path(__file__).resolve().parents[1] / "README.md"


def _box_mesh(x, y, z):
    import trimesh

    return trimesh.creation.box((x, y, z))


def test_selected_grip_and_clamp():
    p = plan(CUBE, gripper="cdws-gripper", vise="cdws-vise", rest_on="f4", expose=["S2"], scoring="seed")
    cand, pose = p.selected_grip
    assert cand.id == p.selection.grip == 2
    assert pose is p.grips[1].poses[p.selection.grip_pose]
    cand, pose = p.selected_clamp
    assert cand.id == p.selection.clamp == 1 and pose is p.clamps[0].poses[p.selection.clamp_pose]
    grip_only = plan(CUBE, gripper="cdws-gripper", rest_on="f4")
    assert grip_only.selected_clamp is None and grip_only.selected_grip is not None
    no_poses = plan(CUBE, gripper="cdws-gripper", rest_on="f4", geometry=False)
    assert no_poses.selected_grip.pose is None


def test_selected_grip_none_without_selection(tmp_path):
    big = tmp_path / "big.stl"
    _box_mesh(200, 200, 200).export(big)
    p = plan(big, gripper="robotiq-2f85", rest_on="auto")
    assert p.selection.status == "no_grip" and p.selected_grip is None


def test_plan_accepts_a_trimesh():
    m = _box_mesh(30, 40, 50)
    p = plan(m, gripper="robotiq-2f85", rest_on="auto")
    assert p.part.format == "mesh" and p.part.volume == pytest.approx(60000)
    assert sorted(round(c.width, 6) for c in p.candidates) == [30, 40, 50]
    assert p.selection.status == "ok"
    # units: the same mesh in cm is ten times larger
    q = plan(_box_mesh(3, 4, 5), gripper="robotiq-2f85", rest_on="auto", units="cm")
    assert sorted(round(c.width, 6) for c in q.candidates) == [30, 40, 50]


def test_plan_accepts_an_ocp_shape_and_wrapped():
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox, BRepPrimAPI_MakeCylinder

    shape = BRepPrimAPI_MakeBox(30.0, 40.0, 50.0).Shape()
    p = plan(shape, gripper="robotiq-2f85", rest_on="auto")
    assert p.part.volume == pytest.approx(60000) and p.part.mass_properties.exact
    assert sorted(round(c.width, 6) for c in p.candidates) == [30, 40, 50]

    class Wrapper:  # what build123d and CadQuery shapes look like
        def __init__(self, s):
            self.wrapped = s

    bar = Wrapper(BRepPrimAPI_MakeCylinder(10.0, 60.0).Shape())
    q = plan(bar, gripper="robotiq-2f85", rest_on="auto")
    assert q.part.kind_counts["cylinder"] == 1
    assert q.part.volume == pytest.approx(np.pi * 100 * 60, rel=1e-6)
    assert any(c.kind == "cylinder" and c.width == pytest.approx(20) for c in q.candidates)


def test_plan_refuses_other_objects_clearly():
    with pytest.raises(UsageError, match=r"expected a part: a file path, a gripselect Part, a trimesh.Trimesh.*found builtins.dict"):
        plan({"not": "a part"}, gripper="robotiq-2f85")
    import trimesh

    with pytest.raises(gripselect.ReadError, match=r"<mesh>"):
        plan(trimesh.Trimesh(vertices=np.eye(3), faces=[[0, 1, 2]]), gripper="robotiq-2f85")


def test_mass_in_kg_and_mass_properties():
    part = read_part(CUBE)
    mp = part.mass_properties
    assert part.mass is mp and part.mass.volume == mp.volume  # the old spelling still works
    assert part.mass(7850) == pytest.approx(mp.volume * 1e-9 * 7850)
    assert part.mass("steel") == part.mass(7850)
    assert part.mass("aluminium") == pytest.approx(5 ** 3 * 25.4 ** 3 * 1e-9 * 2700)
    with pytest.raises(UsageError, match=r"unknown material 'stel' \(did you mean 'steel'\?\)"):
        part.mass("stel")
    with pytest.raises(UsageError, match="density must be a positive number"):
        part.mass(-1)


def test_short_reprs():
    p = plan(CUBE, gripper="cdws-gripper", vise="cdws-vise", rest_on="f4", expose=["S2"], scoring="seed")
    for obj in (p, p.part, p.part.faces[0], p.part.mass, p.candidates[0], p.selected_grip, p.grips[0], p.grips[1],
                p.clamps[0], p.setup, p.setup.gripper, p.setup.vise, p.placement):
        text = repr(obj)
        assert len(text) < 200 and "\n" not in text and "array(" not in text, text
    assert repr(p) == "<gripselect.Plan(part 'Cuboid', 3 candidates, status ok, grip #2, clamp #1)>"
    assert repr(p.grips[0]) == "<Evaluation #1 as grip with 'cdws-gripper': failed: bad_orientation, 0 pose(s)>"
    assert repr(p.setup) == "<gripselect.Setup: gripper 'cdws-gripper', vise 'cdws-vise', rest_on 'f4', expose S2>"
    assert repr(p.setup.gripper) == "<gripselect.Gripper 'cdws-gripper': opens 0–190.5 mm, grip force 200 N>"
    assert re.fullmatch(r"<gripselect.Part 'Cuboid' \(flat, in\): 6 faces \(6 planar\), 12 triangles, 127 × 127 × 127 mm, volume 2\.04838e\+06 mm³>", repr(p.part))


def test_dir_lists_the_public_api():
    names = dir(gripselect)
    for name in ("plan", "read_part", "Plan", "Part", "Selected", "part_from_object", "GripselectError", "__version__"):
        assert name in names
        assert getattr(gripselect, name) is not None
    assert "annotations" not in names


def _readme_snippet() -> str:
    text = README.read_text(encoding="utf-8")
    section = text[text.index("## Python"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


@pytest.mark.parametrize("size, selected", [((30, 40, 50), True), ((200, 200, 200), False)])
def test_readme_snippet_runs(tmp_path, size, selected):
    part = tmp_path / "part.stl"
    _box_mesh(*size).export(part)
    code = _readme_snippet().replace('"part.step"', repr(str(part)))
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {})
    text = out.getvalue()
    assert ("no grip:" in text) is (not selected), text
    assert "kg of steel" in text
    if selected:
        assert "[[" in text  # the 4 × 4 pose


def test_public_functions_document_returns_and_raises():
    from gripselect.part import MassProperties

    funcs = [gripselect.plan, gripselect.part_from_object, gripselect.load_gripper, gripselect.load_vise,
             gripselect.load_setup, Part.face, Part.resolve, MassProperties.mass]
    for f in funcs:
        doc = f.__doc__ or ""
        assert "Returns" in doc and "Raises" in doc, f.__qualname__
