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
    """The same solid as flatgen.prism, as STEP."""
    return _write_step(_prism_shape(profile, depth, holes), path)


def _prism_shape(profile, depth, holes):
    """The same solid as flatgen.prism: profile in (x, z) extruded along +y, holes along y."""
    poly = BRepBuilderAPI_MakePolygon()
    for x, z in profile:
        poly.Add(gp_Pnt(x, 0, z))
    poly.Close()
    solid = BRepPrimAPI_MakePrism(BRepBuilderAPI_MakeFace(poly.Wire()).Face(), gp_Vec(0, depth, 0)).Shape()
    for cx, cz, r in holes:
        cyl = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(cx, -1, cz), gp_Dir(0, 1, 0)), r, depth + 2).Shape()
        solid = BRepAlgoAPI_Cut(solid, cyl).Shape()
    return solid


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


# -- flat files dumped from OCCT's own b-rep --------------------------------------------------------
# brep2flat writes each wire's edges in TopExp_Explorer's order with OCCT's seams, as a
# naive exporter does: the eight kinds of part of the issue (blocks, an L-bracket, a hex
# bar, a wedge, a pipe clamp, a shaft) and more read, and plan as their STEP files do.


def _fillet_vertical_edges(shape, radius):
    from OCP.BRepAdaptor import BRepAdaptor_Curve
    from OCP.BRepFilletAPI import BRepFilletAPI_MakeFillet
    from OCP.TopAbs import TopAbs_EDGE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    fillet = BRepFilletAPI_MakeFillet(shape)
    e = TopExp_Explorer(shape, TopAbs_EDGE)
    while e.More():
        edge = TopoDS.Edge(e.Current())
        if abs(BRepAdaptor_Curve(edge).Line().Direction().Z()) > 0.99:
            fillet.Add(radius, edge)
        e.Next()
    return fillet.Shape()


def _split_circles(shape):
    """Every full circle cut into two half circles, as some exporters write them."""
    from OCP.ShapeUpgrade import ShapeUpgrade_ShapeDivideClosedEdges

    split = ShapeUpgrade_ShapeDivideClosedEdges(shape)
    split.SetNbSplitPoints(1)
    split.Perform()
    return split.Result()


def _brep_parts():
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Fuse
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox, BRepPrimAPI_MakeWedge

    def cylinder(x, y, z, r, h):
        return BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(x, y, z), gp_Dir(0, 0, 1)), r, h).Shape()

    return {
        "block": lambda: BRepPrimAPI_MakeBox(40.0, 30.0, 20.0).Shape(),
        "long-block": lambda: BRepPrimAPI_MakeBox(120.0, 25.0, 25.0).Shape(),
        "l-bracket": lambda: _prism_shape([(0, 0), (60, 0), (60, 8), (8, 8), (8, 40), (0, 40)], 30.0, [(34.0, 4.0, 3.0)]),
        "hex-bar": lambda: _prism_shape(HEX, 40.0, [(0.0, 0.0, 6.0)]),
        "wedge": lambda: BRepPrimAPI_MakeWedge(50.0, 30.0, 20.0, 10.0).Shape(),
        "pipe-clamp": lambda: _prism_shape(CLAMP, 20.0, CLAMP_HOLES),
        "shaft": lambda: cylinder(0, 0, 0, 10.0, 50.0),
        "stepped-shaft": lambda: BRepAlgoAPI_Fuse(cylinder(0, 0, 0, 15.0, 20.0), cylinder(0, 0, 20, 8.0, 30.0)).Shape(),
        "filleted-block": lambda: _fillet_vertical_edges(BRepPrimAPI_MakeBox(60.0, 40.0, 20.0).Shape(), 5.0),
        "blind-hole": lambda: BRepAlgoAPI_Cut(BRepPrimAPI_MakeBox(40.0, 40.0, 20.0).Shape(), cylinder(20, 20, 8, 6.0, 20.0)).Shape(),
        "tube": lambda: BRepAlgoAPI_Cut(cylinder(0, 0, 0, 10.0, 50.0), cylinder(0, 0, -1, 7.0, 52.0)).Shape(),
        "d-shaft": lambda: BRepAlgoAPI_Cut(cylinder(0, 0, 0, 10.0, 50.0),
                                           BRepPrimAPI_MakeBox(gp_Pnt(7, -20, -1), 10.0, 40.0, 52.0).Shape()).Shape(),
        "shaft-down": lambda: BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(0, 0, 50), gp_Dir(0, 0, -1)), 10.0, 50.0).Shape(),
        "shaft-half-circles": lambda: _split_circles(cylinder(0, 0, 0, 10.0, 50.0)),
        "plate-half-circles": lambda: _split_circles(
            BRepAlgoAPI_Cut(BRepPrimAPI_MakeBox(40.0, 40.0, 10.0).Shape(), cylinder(20, 20, -1, 6.0, 12.0)).Shape()),
    }


def _has_seam(text: str) -> bool:
    loops = text.split("/LOOPS")[1].split("/END_LOOPS")[0]
    for rec in loops.split(" .")[:-1]:
        edges = [use.split()[0] for use in rec.split(";")[1].split(",")]
        if len(set(edges)) < len(edges):
            return True
    return False


BREP_PARTS = ["block", "long-block", "l-bracket", "hex-bar", "wedge", "pipe-clamp", "shaft", "stepped-shaft",
              "filleted-block", "blind-hole", "tube", "d-shaft", "shaft-down", "shaft-half-circles", "plate-half-circles"]


@pytest.mark.parametrize("name", BREP_PARTS)
def test_flat_dumped_from_brep_plans_as_its_step(tmp_path, name):
    from brep2flat import flat_from_shape

    shape = _brep_parts()[name]()
    text = flat_from_shape(shape, name)
    # OCCT's seams: an edge listed twice in one loop, once each way
    assert _has_seam(text) == (name not in ("block", "long-block", "wedge", "filleted-block", "d-shaft"))
    flat = tmp_path / f"{name}.flat"
    flat.write_text(text)
    shuffled = tmp_path / f"{name}-shuffled.flat"
    shuffled.write_text(flat_from_shape(shape, name, shuffle=3))
    parts = {"flat": read_part(flat, units="mm"), "step": read_part(_write_step(shape, tmp_path / f"{name}.step"))}
    same = read_part(shuffled, units="mm")
    assert [(f.kind, round(f.area, 6)) for f in same.faces] == [(f.kind, round(f.area, 6)) for f in parts["flat"].faces]
    assert same.volume == pytest.approx(parts["flat"].volume, rel=1e-12)
    assert parts["flat"].volume == pytest.approx(parts["step"].volume, rel=2e-3)
    assert [f.kind for f in parts["flat"].faces] == [f.kind for f in parts["step"].faces]  # the same faces, in order
    cands = {fmt: plan(p, gripper=GRIPPER, rest_on="-z").candidates for fmt, p in parts.items()}
    assert cands["flat"], name
    _assert_same_candidates(cands["flat"], cands["step"])


def _assert_same_candidates(flat, step, center_mm=0.05):
    """The same candidates: kind, width (0.01 mm), closing axis, and centres within
    ``center_mm``.  Not the rounded signatures: a STEP face's loops are its mesh's
    polygons (0.25 rad) and a flat file's arcs are sampled every 3°, so the centre of an
    overlap bounded by arcs moves by a few µm, and rounding can split it (a D-shaft's
    ends: x = -0.8523 mm flat, -0.8499 mm STEP)."""
    def key(c):
        kind, width, axis, _ = signature(c)
        return kind, width, axis

    assert len(flat) == len(step)
    left = list(step)
    for c in flat:
        match = next((d for d in left if key(d) == key(c) and np.linalg.norm(np.subtract(d.center, c.center)) <= center_mm), None)
        assert match is not None, f"no STEP candidate like flat {signature(c)}; STEP has {sorted(signature(d) for d in left)}"
        left.remove(match)
