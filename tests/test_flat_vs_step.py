"""Flat files as b-rep writers make them (cylinders with seams, loop edges in any order)
give the same candidates as the same part written as STEP by OpenCASCADE."""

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

from flatgen import prism, shaft
from gripselect.planner import plan
from gripselect.readers import read_part
from test_poses import GRIPPER

# a hexagon 24 mm across the flats in (x, z), counter-clockwise
HEX = [(12 / math.cos(math.pi / 6) * math.cos(a), 12 / math.cos(math.pi / 6) * math.sin(a))
       for a in (math.pi / 6 + k * math.pi / 3 for k in range(6))]
# a pipe clamp's body: a 60 × 30 block (x, z), 20 deep (y), bored for a Ø20 pipe, with
# two Ø6 bolt holes
CLAMP = [(0, 0), (60, 0), (60, 30), (0, 30)]
CLAMP_HOLES = [(30.0, 15.0, 10.0), (8.0, 15.0, 3.0), (52.0, 15.0, 3.0)]


def _write_step(shape, path):
    writer = STEPControl_Writer()
    writer.Transfer(shape, STEPControl_AsIs)
    assert writer.Write(str(path)) == IFSelect_RetDone
    return path


def _prism_step(profile, depth, holes, path):
    """The same solid as flatgen.prism: profile in (x, z) extruded along +y, holes along y."""
    poly = BRepBuilderAPI_MakePolygon()
    for x, z in profile:
        poly.Add(gp_Pnt(x, 0, z))
    poly.Close()
    solid = BRepPrimAPI_MakePrism(BRepBuilderAPI_MakeFace(poly.Wire()).Face(), gp_Vec(0, depth, 0)).Shape()
    for cx, cz, r in holes:
        cyl = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(cx, -1, cz), gp_Dir(0, 1, 0)), r, depth + 2).Shape()
        solid = BRepAlgoAPI_Cut(solid, cyl).Shape()
    return _write_step(solid, path)


PARTS = {
    "shaft": (lambda: shaft(10.0, 50.0),
              lambda p: _write_step(BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(0, 0, 0), gp_Dir(0, 0, 1)), 10.0, 50.0).Shape(), p)),
    "hex-bar": (lambda: prism(HEX, 40.0, holes=[(0.0, 0.0, 6.0)], seams=True, name="hex-bar"),
                lambda p: _prism_step(HEX, 40.0, [(0.0, 0.0, 6.0)], p)),
    "pipe-clamp": (lambda: prism(CLAMP, 20.0, holes=CLAMP_HOLES, seams=True, shuffle=7, name="pipe-clamp"),
                   lambda p: _prism_step(CLAMP, 20.0, CLAMP_HOLES, p)),
}


def signature(cand):
    """A candidate by geometry: kind, width, closing axis up to sign, centre (mm)."""
    axis = np.asarray(cand.axis)
    if axis[np.argmax(np.abs(axis))] < 0:
        axis = -axis
    return cand.kind, round(cand.width, 2), tuple(np.round(axis, 3) + 0.0), tuple(np.round(cand.center, 1) + 0.0)


@pytest.mark.parametrize("name", sorted(PARTS))
def test_flat_and_step_give_the_same_candidates(tmp_path, name):
    flat_text, step_writer = PARTS[name]
    flat = tmp_path / f"{name}.flat"
    flat.write_text(flat_text())
    parts = {"flat": read_part(flat, units="mm"), "step": read_part(step_writer(tmp_path / f"{name}.step"))}
    assert parts["flat"].volume == pytest.approx(parts["step"].volume, rel=2e-3)
    assert sorted(f.kind for f in parts["flat"].faces) == sorted(f.kind for f in parts["step"].faces)
    sigs = {fmt: sorted(signature(c) for c in plan(p, gripper=GRIPPER, rest_on="-z").candidates) for fmt, p in parts.items()}
    assert sigs["flat"], name
    assert sigs["flat"] == sigs["step"]
    if name == "shaft":
        # across the diameter, and end to end
        assert {(k, w) for k, w, _, _ in sigs["flat"]} >= {("cylinder", 20.0), ("planar", 50.0)}
    if name == "hex-bar":
        # three pairs of flats 24 mm apart, the ends 40 mm apart
        assert sorted(w for k, w, _, _ in sigs["flat"] if k == "planar") == [24.0, 24.0, 24.0, 40.0]
