"""The same part as a flat file, a STEP file and an STL file gives the same candidates
(compared by geometry: widths, axes, centres) and the same selection."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("OCP")

from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut
from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace, BRepBuilderAPI_MakePolygon
from OCP.BRepPrimAPI import BRepPrimAPI_MakeCylinder, BRepPrimAPI_MakePrism
from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt, gp_Vec
from OCP.IFSelect import IFSelect_RetDone
from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer

from flatgen import prism
from gripselect.planner import plan
from gripselect.readers import read_part
from test_poses import GRIPPER

# an L-bracket in (x, z), extruded 20 mm along y, with a Ø8 hole through the foot (along y)
PROFILE = [(0, 0), (50, 0), (50, 12), (12, 12), (12, 40), (0, 40)]
DEPTH = 20.0
HOLE = (32.0, 6.0, 4.0)  # cx, cz, r: the hole runs along y through the foot


def step_of(path):
    poly = BRepBuilderAPI_MakePolygon()
    for x, z in PROFILE:
        poly.Add(gp_Pnt(x, 0, z))
    poly.Close()
    face = BRepBuilderAPI_MakeFace(poly.Wire()).Face()
    solid = BRepPrimAPI_MakePrism(face, gp_Vec(0, DEPTH, 0)).Shape()
    cx, cz, r = HOLE
    cyl = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(cx, -1, cz), gp_Dir(0, 1, 0)), r, DEPTH + 2).Shape()
    solid = BRepAlgoAPI_Cut(solid, cyl).Shape()
    writer = STEPControl_Writer()
    writer.Transfer(solid, STEPControl_AsIs)
    assert writer.Write(str(path)) == IFSelect_RetDone
    return path


@pytest.fixture(scope="module")
def parts(tmp_path_factory):
    d = tmp_path_factory.mktemp("xfmt")
    flat = d / "bracket.flat"
    flat.write_text(prism(PROFILE, DEPTH, holes=[HOLE], name="bracket"))
    flat_part = read_part(flat, units="mm")
    stl = d / "bracket.stl"
    # the STL is the STEP part's tessellation, as a CAD system would export it
    step_part = read_part(step_of(d / "bracket.step"))
    step_part.trimesh.export(stl)
    return {"flat": flat_part, "step": step_part, "stl": read_part(stl)}


def signature(cand):
    """A candidate by geometry: width, closing axis up to sign, centre (mm)."""
    axis = np.asarray(cand.axis)
    if axis[np.argmax(np.abs(axis))] < 0:
        axis = -axis
    return cand.kind, round(cand.width, 2), tuple(np.round(axis, 3)), tuple(np.round(cand.center, 1))


def test_same_volume_and_centroid(parts):
    exact = (50 * 12 + 12 * 28) * DEPTH - math.pi * HOLE[2] ** 2 * DEPTH
    for fmt, p in parts.items():
        # flat and STL sample the hole with chords: within 0.2 % of the exact volume
        assert p.volume == pytest.approx(exact, rel=2e-3), fmt
    np.testing.assert_allclose(parts["flat"].centroid, parts["step"].centroid, atol=0.05)
    np.testing.assert_allclose(parts["stl"].centroid, parts["step"].centroid, atol=0.05)


def test_same_candidates(parts):
    sigs = {fmt: sorted(signature(c) for c in plan(p, gripper=GRIPPER, rest_on="-z").candidates if c.kind == "planar")
            for fmt, p in parts.items()}
    assert sigs["flat"] == sigs["step"] == sigs["stl"]
    # worked by hand: foot 12 (bottom/foot top), 40 (bottom/upright top), 50 (x sides, foot),
    # 12 (upright's sides), 20 (y caps)
    widths = sorted(w for _, w, _, _ in sigs["step"])
    assert widths == [12.0, 12.0, 20.0, 40.0, 50.0]


def test_same_selection(parts):
    chosen, scores = {}, {}
    for fmt, p in parts.items():
        pl = plan(p, gripper=GRIPPER, rest_on="-z")
        assert pl.selection.status == "ok", (fmt, pl.selection.reasons)
        c = pl.candidate(pl.selection.grip)
        pose = pl.grips[c.id - 1].poses[pl.selection.grip_pose]
        # two approaches mirror each other about the bracket's middle plane and tie: the
        # formats number their faces differently, so either may come first; compare
        # what does not depend on that choice
        chosen[fmt] = (signature(c), round(pose.gripper2world[2, 3], 1), round(abs(pose.gripper2world[0, 3]), 1),
                       round(float(pose.approach_world[2]), 3))
        scores[fmt] = pl.grip_scores[c.id].value
    assert chosen["flat"] == chosen["step"] == chosen["stl"]
    # the hole is sampled differently (flat: 3° chords; STEP, STL: the mesh deflection)
    assert scores["flat"] == pytest.approx(scores["step"], abs=0.05) and scores["stl"] == pytest.approx(scores["step"], abs=0.05)
