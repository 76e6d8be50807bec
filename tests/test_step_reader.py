"""The CAD reader (STEP, IGES, BREP through OCP): parts built with OCCT itself, written to
files, read back and run through the extractor; units; solids; every kind of bad file;
and the shared corpus of real parts.

Expected numbers are closed forms worked out by hand in the comments next to them.
Tolerances: exact quantities (OCCT's BRepGProp on analytic faces) are compared at 1e-6
relative; quantities that pass through the mesh's polygons (loops → overlap areas)
within the polygon error the mesh deflection allows (documented where used).
"""

from __future__ import annotations

import math
import re
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("OCP")

from OCP.BRep import BRep_Builder
from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut
from OCP.BRepBuilderAPI import (
    BRepBuilderAPI_MakeFace,
    BRepBuilderAPI_MakePolygon,
    BRepBuilderAPI_NurbsConvert,
    BRepBuilderAPI_Transform,
)
from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox, BRepPrimAPI_MakeCylinder, BRepPrimAPI_MakePrism
from OCP.BRepTools import BRepTools
from OCP.gp import gp_Ax1, gp_Ax2, gp_Dir, gp_Pln, gp_Pnt, gp_Trsf, gp_Vec
from OCP.IFSelect import IFSelect_RetDone
from OCP.IGESControl import IGESControl_Writer
from OCP.Interface import Interface_Static
from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer
from OCP.TopAbs import TopAbs_FACE, TopAbs_SHELL
from OCP.TopExp import TopExp_Explorer
from OCP.TopoDS import TopoDS, TopoDS_Compound, TopoDS_Shell

from gripselect.errors import ReadError
from gripselect.extract import extract
from gripselect.readers import read_part
from gripselect.readers import step as step_reader

PARTS = Path(__file__).resolve().parents[2] / "shared" / "parts"
REL = 1e-6  # exact (B-rep) quantities


# -- building and writing parts ----------------------------------------------------------------


def write_step(shape, path: Path, unit: str = "MM") -> Path:
    Interface_Static.SetCVal_s("write.step.unit", unit)
    try:
        with step_reader._captured_messages():  # keep OCCT's writer statistics off stdout
            writer = STEPControl_Writer()
            writer.Transfer(shape, STEPControl_AsIs)
            status = writer.Write(str(path))
    finally:
        Interface_Static.SetCVal_s("write.step.unit", "MM")
    assert status == IFSelect_RetDone
    return path


def write_brep(shape, path: Path) -> Path:
    assert BRepTools.Write_s(shape, str(path))
    return path


def write_iges(shape, path: Path, unit: str = "MM", solid_mode: int = 1) -> Path:
    with step_reader._captured_messages():
        writer = IGESControl_Writer(unit, solid_mode)
        writer.AddShape(shape)
        writer.ComputeModel()
        assert writer.Write(str(path))
    return path


def prism(points, vector):
    """Extrude the closed polygon ``points`` (3-D) along ``vector``."""
    poly = BRepBuilderAPI_MakePolygon()
    for p in points:
        poly.Add(gp_Pnt(*map(float, p)))
    poly.Close()
    face = BRepBuilderAPI_MakeFace(poly.Wire()).Face()
    return BRepPrimAPI_MakePrism(face, gp_Vec(*map(float, vector))).Shape()


def profile_xz(points_xz, depth):
    """A prism of a profile in the x-z plane, extruded along +y by ``depth``."""
    return prism([(x, 0.0, z) for x, z in points_xz], (0.0, depth, 0.0))


def box(dx, dy, dz, origin=(0.0, 0.0, 0.0)):
    return BRepPrimAPI_MakeBox(gp_Pnt(*origin), dx, dy, dz).Shape()


def compound(*shapes):
    comp = TopoDS_Compound()
    builder = BRep_Builder()
    builder.MakeCompound(comp)
    for s in shapes:
        builder.Add(comp, s)
    return comp


def faces_of(shape):
    out = []
    e = TopExp_Explorer(shape, TopAbs_FACE)
    while e.More():
        out.append(TopoDS.Face(e.Current()))
        e.Next()
    return out


def rotation_matrix_x(deg):
    a = math.radians(deg)
    return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


def rotation_matrix_z(deg):
    a = math.radians(deg)
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])


def closed_mesh_defects(part) -> int:
    t = part.triangles
    edges = np.sort(np.vstack([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return int((counts != 2).sum())


def pairs(cands):
    """Candidates as a multiset of (width, overlap area), rounded."""
    return Counter((round(c.width, 6), round(c.overlap_area, 3)) for c in cands)


# -- (a) a rotated box -----------------------------------------------------------------------------


def test_rotated_box_three_candidates_along_its_axes(tmp_path):
    # 40 × 30 × 20 box centred on the origin, rotated 30° about z, then 20° about x.
    # Its faces pair across the three box axes R·x, R·y, R·z (R = Rx(20°)·Rz(30°)),
    # widths 40, 30, 20; each pair overlaps over the full face: 30×20, 40×20, 40×30 mm².
    shape = box(40, 30, 20, origin=(-20, -15, -10))
    rz, rx = gp_Trsf(), gp_Trsf()
    rz.SetRotation(gp_Ax1(gp_Pnt(0, 0, 0), gp_Dir(0, 0, 1)), math.radians(30))
    rx.SetRotation(gp_Ax1(gp_Pnt(0, 0, 0), gp_Dir(1, 0, 0)), math.radians(20))
    shape = BRepBuilderAPI_Transform(shape, rx.Multiplied(rz), True).Shape()
    part = read_part(write_step(shape, tmp_path / "box.step"))
    assert part.kind_counts == {"plane": 6, "cylinder": 0, "other": 0}
    assert set(part.label_counts) and part.label_counts["oblique"] == 6
    cands = extract(part)
    assert len(cands) == 3
    R = rotation_matrix_x(20) @ rotation_matrix_z(30)
    by_width = {round(c.width, 6): c for c in cands}
    assert sorted(by_width) == [20.0, 30.0, 40.0]
    for width, k, area in ((40.0, 0, 600.0), (30.0, 1, 800.0), (20.0, 2, 1200.0)):
        c = by_width[width]
        assert abs(float(c.axis @ R[:, k])) == pytest.approx(1.0, abs=1e-9)
        assert c.overlap_area == pytest.approx(area, rel=REL)
        assert c.fill == pytest.approx(1.0)
    # mass: a box's centroid is its centre, V = 24000 mm³, I = V (b² + c²)/12 in box axes
    assert part.volume == pytest.approx(24000.0, rel=REL)
    np.testing.assert_allclose(part.centroid, 0.0, atol=1e-9)
    i_box = 24000.0 / 12.0 * np.diag([30**2 + 20**2, 40**2 + 20**2, 40**2 + 30**2])
    np.testing.assert_allclose(part.mass.inertia, R @ i_box @ R.T, rtol=1e-9, atol=1e-3)
    assert part.mass.exact


def test_box_counts_entities_and_closed_mesh(tmp_path):
    part = read_part(write_step(box(40, 30, 20), tmp_path / "box.step"))
    assert part.format == "step" and part.units == "mm"
    assert part.counts == {"solids": 1, "shells": 1, "faces": 6, "loops": 6, "edges": 12, "vertices": 8}
    assert [f.name for f in part.faces] == [f"f{i}" for i in range(1, 7)]
    assert all(f.surface_type == "plane" for f in part.faces)
    # every edge bounds two faces, every vertex three, the shell all six
    edges = {k: v for k, v in part.entities.items() if re.fullmatch(r"e\d+", k)}
    verts = {k: v for k, v in part.entities.items() if re.fullmatch(r"v\d+", k)}
    assert len(edges) == 12 and all(len(v) == 2 for v in edges.values())
    assert len(verts) == 8 and all(len(v) == 3 for v in verts.values())
    assert part.resolve("s1") == tuple(f"f{i}" for i in range(1, 7))
    for f in part.faces:
        assert set(f.edges) == {e for e, fs in edges.items() if f.name in fs}
        assert len(f.loops) == 1 and f.loops[0].shape == (4, 3)
    assert closed_mesh_defects(part) == 0
    assert not part.warnings
    t = part.meta["timings"]
    assert set(t) == {"read", "faces"} and t["read"] >= 0 and t["faces"] >= 0
    d = part.meta["deflection"]
    # the box's diagonal is √(40² + 30² + 20²) = 53.9 mm → 0.05 % of it is below the 0.01 mm floor? no: 0.027 mm
    assert d["linear_mm"] == pytest.approx(max(0.01, 5e-4 * math.sqrt(40**2 + 30**2 + 20**2)), rel=1e-3)
    assert d["angular_rad"] == step_reader.ANGULAR_DEFLECTION_RAD


# -- (b) an L-bracket ----------------------------------------------------------------------------


L_PROFILE = [(0, 0), (60, 0), (60, 10), (10, 10), (10, 50), (0, 50)]  # (x, z), extruded 30 along y


def test_l_bracket_candidates_and_exact_mass(tmp_path):
    part = read_part(write_step(profile_xz(L_PROFILE, 30), tmp_path / "l.step"))
    assert part.kind_counts["plane"] == 8
    # pairs (antiparallel, material between, overlapping):
    #   y caps:                     width 30, overlap = the L's area 60·10 + 10·40 = 1000
    #   bottom z=0 × base top z=10: width 10, x∈[10,60] × 30 = 1500
    #   bottom z=0 × top z=50:      width 50, x∈[0,10]  × 30 = 300
    #   left x=0 × right x=60:      width 60, z∈[0,10]  × 30 = 300
    #   left x=0 × inner x=10:      width 10, z∈[10,50] × 30 = 1200
    assert pairs(extract(part)) == Counter({(30.0, 1000.0): 1, (10.0, 1500.0): 1, (50.0, 300.0): 1, (60.0, 300.0): 1, (10.0, 1200.0): 1})
    # mass: two boxes, A = 60×30×10 centred (30, 15, 5) and B = 10×30×40 centred (5, 15, 30)
    boxes = [(60 * 30 * 10, np.array([60, 30, 10]), np.array([30, 15, 5])), (10 * 30 * 40, np.array([10, 30, 40]), np.array([5, 15, 30]))]
    volume = sum(m for m, _, _ in boxes)
    centroid = sum(m * c for m, _, c in boxes) / volume
    assert part.volume == pytest.approx(30000.0, rel=REL)
    np.testing.assert_allclose(part.centroid, [20, 15, 15], atol=1e-9)
    np.testing.assert_allclose(centroid, [20, 15, 15])
    inertia = np.zeros((3, 3))
    for m, size, c in boxes:
        a, b, h = size
        own = m / 12.0 * np.diag([b**2 + h**2, a**2 + h**2, a**2 + b**2])
        d = c - centroid
        inertia += own + m * (float(d @ d) * np.eye(3) - np.outer(d, d))  # parallel axes
    np.testing.assert_allclose(part.mass.inertia, inertia, rtol=1e-9, atol=1e-3)
    # the mesh agrees with the exact mass (a polyhedron: exact too)
    from gripselect.part import mass_from_mesh

    mesh_mass = mass_from_mesh(part.vertices, part.triangles)
    assert mesh_mass.volume == pytest.approx(part.volume, rel=1e-9)
    # faces: exact area and centroid; the bottom is 60 × 30 at z = 0
    bottom = next(f for f in part.faces if f.normal[2] < -0.5)
    assert bottom.area == pytest.approx(1800.0, rel=REL) and bottom.offset == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(bottom.centroid, [30, 15, 0], atol=1e-9)


def test_face_ids_are_deterministic(tmp_path):
    path = write_step(profile_xz(L_PROFILE, 30), tmp_path / "l.step")
    a, b = read_part(path), read_part(path)
    assert [f.name for f in a.faces] == [f.name for f in b.faces]
    for fa, fb in zip(a.faces, b.faces):
        assert fa.kind == fb.kind and fa.edges == fb.edges
        np.testing.assert_array_equal(fa.normal, fb.normal)
        np.testing.assert_array_equal(fa.centroid, fb.centroid)
    assert a.entities == b.entities
    np.testing.assert_array_equal(a.triangles, b.triangles)
    np.testing.assert_array_equal(a.vertices, b.vertices)
    assert [c.faces for c in extract(a)] == [c.faces for c in extract(b)]


# -- (c) a block with a through slot -------------------------------------------------------------


def test_slot_walls_never_pair(tmp_path):
    # 60 (x) × 40 (y) × 30 (z) block, a slot 20 wide (x∈[20,40]) and 15 deep (z∈[15,30]) along y.
    profile = [(0, 0), (60, 0), (60, 30), (40, 30), (40, 15), (20, 15), (20, 30), (0, 30)]
    part = read_part(write_step(profile_xz(profile, 40), tmp_path / "slot.step"))
    cands = extract(part)
    # expected pairs:
    #   y caps:                         width 40, overlap = 60·30 − 20·15 = 1500
    #   bottom z=0 × right top z=30:    width 30, x∈[40,60] × 40 = 800
    #   bottom z=0 × slot floor z=15:   width 15, x∈[20,40] × 40 = 800
    #   bottom z=0 × left top z=30:     width 30, x∈[0,20]  × 40 = 800
    #   left x=0 × right x=60:          width 60, z∈[0,30]  × 40 = 1200 (fill < 1 across the slot)
    #   left x=0 × slot wall x=20:      width 20, z∈[15,30] × 40 = 600
    #   slot wall x=40 × right x=60:    width 20, 600
    # the slot walls (x=20 facing +x, x=40 facing −x) face each other across empty space: no pair
    assert pairs(cands) == Counter({(40.0, 1500.0): 1, (30.0, 800.0): 2, (15.0, 800.0): 1, (60.0, 1200.0): 1, (20.0, 600.0): 2})
    wall_plus = next(f.name for f in part.faces if f.normal[0] > 0.5 and abs(f.offset - 20) < 1e-9)
    wall_minus = next(f.name for f in part.faces if f.normal[0] < -0.5 and abs(f.offset + 40) < 1e-9)
    assert not any(set(c.faces) == {wall_plus, wall_minus} for c in cands)
    across = next(c for c in cands if round(c.width, 6) == 60.0)
    assert 0.0 < across.fill <= 1.0
    # V = 1500 mm² × 40 mm
    assert part.volume == pytest.approx(60000.0, rel=REL)


# -- (d) a hexagonal bar ---------------------------------------------------------------------------


def test_hexagonal_bar_flat_to_flat(tmp_path):
    # regular hexagon, across flats s = 20 mm (circumradius R = s/√3), 50 mm long along z
    s = 20.0
    r = s / math.sqrt(3)
    hexagon = [(r * math.cos(math.radians(60 * k)), r * math.sin(math.radians(60 * k)), 0.0) for k in range(6)]
    part = read_part(write_step(prism(hexagon, (0, 0, 50)), tmp_path / "hex.step"))
    assert part.kind_counts["plane"] == 8
    cands = extract(part)
    # three flat-to-flat pairs (width = across flats, overlap = side R × 50) and the end caps
    # (width 50, overlap = the hexagon's area 3√3/2 · R²)
    flats = [c for c in cands if abs(c.width - s) < 1e-6]
    assert len(flats) == 3 and len(cands) == 4
    for c in flats:
        assert c.overlap_area == pytest.approx(r * 50, rel=REL)
        assert abs(c.axis[2]) < 1e-9
    caps = next(c for c in cands if abs(c.width - 50) < 1e-6)
    assert caps.overlap_area == pytest.approx(1.5 * math.sqrt(3) * r * r, rel=REL)
    # the three closing axes are 60° apart
    axes = [c.axis for c in flats]
    for i in range(3):
        for j in range(i + 1, 3):
            assert abs(float(axes[i] @ axes[j])) == pytest.approx(0.5, abs=1e-9)


# -- (e) a plate with through holes --------------------------------------------------------------


def plate_with_holes():
    plate = box(80, 60, 10)
    for (x, y, rad) in ((20, 30, 5.0), (60, 30, 4.0)):
        cyl = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(x, y, -1), gp_Dir(0, 0, 1)), rad, 12).Shape()
        plate = BRepAlgoAPI_Cut(plate, cyl).Shape()
    return plate


def test_plate_with_holes(tmp_path):
    part = read_part(write_step(plate_with_holes(), tmp_path / "plate.step"))
    assert part.kind_counts == {"plane": 6, "cylinder": 2, "other": 0}
    holes = sorted((f for f in part.faces if f.kind == "cylinder"), key=lambda f: f.radius)
    assert [h.radius for h in holes] == pytest.approx([4.0, 5.0])
    for h, (x, y) in zip(holes, ((60, 30), (20, 30))):
        assert h.convex is False  # a hole: material outside
        assert abs(float(h.axis[2])) == pytest.approx(1.0)
        np.testing.assert_allclose(h.origin[:2], [x, y], atol=1e-9)
        # lateral area 2π r h, exact
        assert h.area == pytest.approx(2 * math.pi * h.radius * 10, rel=REL)
        assert h.label == "curved"
    holes_area = math.pi * (5.0**2 + 4.0**2)
    cands = extract(part)
    # the big faces pair (width 10) over the plate minus the holes; the x sides (width 80,
    # overlap 60·10) and the y sides (width 60, overlap 80·10) pair too
    assert len(cands) == 3
    big = next(c for c in cands if abs(c.width - 10) < 1e-6)
    # the hole polygons are the mesh's, inscribed with ≥ 26 segments a turn, so they miss
    # at most 1 − sin(2π/26)/(2π/26) ≈ 0.97 % of each hole's area
    exact = 80 * 60 - holes_area
    assert exact <= big.overlap_area <= exact + 0.01 * holes_area
    # the faces themselves carry exact areas
    top = next(f for f in part.faces if f.kind == "plane" and f.normal[2] > 0.5)
    assert top.area == pytest.approx(exact, rel=REL)
    assert len(top.loops) == 3  # the outline and two holes
    assert pairs(c for c in cands if c is not big) == Counter({(80.0, 600.0): 1, (60.0, 800.0): 1})
    assert part.volume == pytest.approx(exact * 10, rel=REL)
    assert closed_mesh_defects(part) == 0 and not part.warnings


def test_shaft_is_convex_and_bspline_surfaces_are_recognised(tmp_path):
    # a Ø20 × 30 shaft, converted to NURBS: every face becomes a B-spline surface, yet the
    # ends are recognised as planes and the mantle as a cylinder (material inside)
    shaft = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(0, 0, 0), gp_Dir(0, 0, 1)), 10, 30).Shape()
    exact = read_part(write_step(shaft, tmp_path / "shaft.step"))
    mantle = next(f for f in exact.faces if f.kind == "cylinder")
    assert mantle.surface_type == "cylinder" and mantle.convex is True and mantle.radius == pytest.approx(10)
    nurbs = BRepBuilderAPI_NurbsConvert(shaft, True).Shape()
    part = read_part(write_step(nurbs, tmp_path / "nurbs.step"))
    assert {f.surface_type for f in part.faces} == {"bspline"}
    assert part.kind_counts == {"plane": 2, "cylinder": 1, "other": 0}
    cyl = next(f for f in part.faces if f.kind == "cylinder")
    assert cyl.convex is True
    assert cyl.radius == pytest.approx(10.0, abs=1e-2)
    assert abs(float(cyl.axis[2])) == pytest.approx(1.0, abs=1e-6)
    ends = [f for f in part.faces if f.kind == "plane"]
    assert sorted(round(float(f.normal[2])) for f in ends) == [-1, 1]  # outward
    assert sorted(round(f.offset * f.normal[2], 6) for f in ends) == [0.0, 30.0]
    # V = π r² h; the NURBS round trip through STEP text (15 significant digits for poles
    # and weights) and the adaptive integration (GPROP_EPS) leave a few 1e-6 of it
    assert part.volume == pytest.approx(math.pi * 100 * 30, rel=1e-5)
    # the caps pair across the shaft's length
    assert [round(c.width, 6) for c in extract(part)] == [30.0]


# -- units ---------------------------------------------------------------------------------------


def test_inch_file_is_read_in_mm(tmp_path):
    shape = box(40, 30, 20)
    path = write_step(shape, tmp_path / "inch.step", unit="INCH")
    assert "INCH" in path.read_text().upper()
    part = read_part(path)
    assert part.units == "in"
    # OCCT wrote the mm geometry as inches and converts back: the part is 40 × 30 × 20 mm
    np.testing.assert_allclose(part.bounds[1] - part.bounds[0], [40, 30, 20], rtol=1e-6)
    assert part.volume == pytest.approx(24000.0, rel=1e-6)
    assert not part.warnings


def test_units_override(tmp_path):
    inch = write_step(box(40, 30, 20), tmp_path / "inch.step", unit="INCH")
    # "its numbers are mm": the file's numbers (40/25.4 …) are taken as mm → 1/25.4 the size
    part = read_part(inch, units="mm")
    assert part.units == "mm"
    np.testing.assert_allclose(part.bounds[1] - part.bounds[0], np.array([40, 30, 20]) / 25.4, rtol=1e-6)
    assert part.volume == pytest.approx(24000.0 / 25.4**3, rel=1e-6)
    assert any(re.search(r"units overridden: the file declares INCH .* read as mm \(scaled by 0\.03937", w) for w in part.warnings)
    mm = write_step(box(4, 3, 2), tmp_path / "mm.step")
    big = read_part(mm, units="inch")
    assert big.units == "in"
    np.testing.assert_allclose(big.bounds[1] - big.bounds[0], np.array([4, 3, 2]) * 25.4, rtol=1e-6)
    assert big.volume == pytest.approx(24 * 25.4**3, rel=1e-6)
    same = read_part(mm, units="mm")
    assert same.units == "mm" and not same.warnings
    with pytest.raises(ReadError, match=r"unknown units 'furlong'"):
        read_part(mm, units="furlong")


# -- solids: assemblies, stray faces, shells --------------------------------------------------


def two_solids():
    return compound(box(40, 30, 20), BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(100, 0, 0), gp_Dir(0, 0, 1)), 5, 10).Shape())


def test_several_solids_need_a_choice(tmp_path):
    path = write_step(two_solids(), tmp_path / "two.step")
    with pytest.raises(ReadError, match=r"holds 2 solids \(an assembly\); choose one with solid=N") as info:
        read_part(path)
    text = str(info.value)
    assert re.search(r"1: volume 24000 mm³, box 40 × 30 × 20 mm, 6 faces", text)
    assert re.search(r"2: volume 785\.39\d* mm³, box 10 × 10 × 10 mm, 3 faces", text)
    second = read_part(path, solid=2)
    assert second.volume == pytest.approx(math.pi * 25 * 10, rel=REL)
    assert second.kind_counts == {"plane": 2, "cylinder": 1, "other": 0}
    assert second.counts["solids"] == 2 and second.meta["solid"] == 2
    first = read_part(path, solid=1)
    assert first.volume == pytest.approx(24000.0, rel=REL)
    with pytest.raises(ReadError, match=r"solid=3: the file holds 2 solids, expected a number 1…2"):
        read_part(path, solid=3)
    with pytest.raises(ReadError, match=r"solid=0"):
        read_part(path, solid=0)


def test_stray_faces_are_ignored(tmp_path):
    stray = BRepBuilderAPI_MakeFace(gp_Pln(gp_Pnt(0, 0, 100), gp_Dir(0, 0, 1)), 0, 10, 0, 10).Face()
    part = read_part(write_brep(compound(box(40, 30, 20), stray), tmp_path / "stray.brep"))
    assert part.format == "brep" and part.units == "mm"
    assert part.counts["faces"] == 6 and part.volume == pytest.approx(24000.0, rel=REL)
    assert any(re.fullmatch(r"1 stray face outside the solid was ignored", w) for w in part.warnings)


def test_closed_shell_becomes_a_solid(tmp_path):
    shell = TopExp_Explorer(box(40, 30, 20), TopAbs_SHELL).Current()
    part = read_part(write_brep(shell, tmp_path / "shell.brep"))
    assert part.volume == pytest.approx(24000.0, rel=REL)
    assert any(re.search(r"holds no solid, only 1 closed shell; made a solid from it", w) for w in part.warnings)


def test_open_shell_is_an_error(tmp_path):
    shell = TopoDS_Shell()
    builder = BRep_Builder()
    builder.MakeShell(shell)
    for f in faces_of(box(40, 30, 20))[:5]:  # a box with its lid off
        builder.Add(shell, f)
    with pytest.raises(ReadError, match=r"open\.brep: the file holds no solid, only 1 open shell with 4 free edge\(s\); expected a closed solid"):
        read_part(write_brep(shell, tmp_path / "open.brep"))


# -- IGES and BREP ---------------------------------------------------------------------------------


def test_iges_solid_and_loose_faces(tmp_path):
    shape = profile_xz(L_PROFILE, 30)
    part = read_part(write_iges(shape, tmp_path / "l.igs", unit="IN"))
    assert part.format == "iges" and part.units == "in"
    assert part.volume == pytest.approx(30000.0, rel=1e-6)
    assert pairs(extract(part)) == pairs(extract(read_part(write_step(shape, tmp_path / "l.step"))))
    loose = read_part(write_iges(shape, tmp_path / "faces.igs", solid_mode=0))
    assert loose.volume == pytest.approx(30000.0, rel=1e-6)
    assert any(re.search(r"sewn from 8 loose faces", w) for w in loose.warnings)


def test_brep_round_trip(tmp_path):
    part = read_part(write_brep(plate_with_holes(), tmp_path / "plate.brep"))
    assert part.units == "mm" and part.kind_counts["cylinder"] == 2
    scaled = read_part(tmp_path / "plate.brep", units="in")
    assert scaled.volume == pytest.approx(part.volume * 25.4**3, rel=1e-6)
    assert any("declares no unit (read as mm)" in w for w in scaled.warnings)


# -- bad files ---------------------------------------------------------------------------------------


def test_empty_file(tmp_path):
    (tmp_path / "empty.step").write_bytes(b"")
    with pytest.raises(ReadError, match=r"empty\.step: the file is empty; expected a STEP file"):
        read_part(tmp_path / "empty.step")
    (tmp_path / "blank.igs").write_text("\n  \n")
    with pytest.raises(ReadError, match=r"the file is empty; expected an IGES file"):
        read_part(tmp_path / "blank.igs")


def test_garbage_files(tmp_path):
    (tmp_path / "text.step").write_text("solid cube\n  facet normal 0 0 1\n")
    with pytest.raises(ReadError, match=r"not a STEP file: expected it to begin with 'ISO-10303-21;', found 'solid cube'"):
        read_part(tmp_path / "text.step")
    (tmp_path / "bin.stp").write_bytes(bytes(range(256)) * 8)
    with pytest.raises(ReadError, match=r"this is a binary file, not a STEP file"):
        read_part(tmp_path / "bin.stp")
    (tmp_path / "x.igs").write_text("hello\n")
    with pytest.raises(ReadError, match=r"not an IGES file"):
        read_part(tmp_path / "x.igs")
    (tmp_path / "x.brep").write_text("hello\n")
    with pytest.raises(ReadError, match=r"not an OCCT BREP file"):
        read_part(tmp_path / "x.brep")
    # a STEP header with nothing after it
    (tmp_path / "header.step").write_text("ISO-10303-21;\nHEADER;\nENDSEC;\n")
    with pytest.raises(ReadError, match=r"cannot parse the STEP file|holds no"):
        read_part(tmp_path / "header.step")


def test_truncated_step(tmp_path):
    text = write_step(plate_with_holes(), tmp_path / "full.step").read_text()
    (tmp_path / "cut.step").write_text(text[: len(text) // 2])
    with pytest.raises(ReadError, match=r"cut\.step: cannot parse the STEP file \(OCCT: .*end of file.*\) — is the file truncated\?"):
        read_part(tmp_path / "cut.step")


def test_corrupted_step_that_parses(tmp_path):
    text = write_step(plate_with_holes(), tmp_path / "full.step").read_text()
    # an entity with a syntax error: OCCT still returns RetDone but loses a face
    m = re.search(r"^(#\d+ = ADVANCED_FACE\(.*)\);$", text, re.M)
    (tmp_path / "syntax.step").write_text(text.replace(m.group(0), m.group(1) + ";", 1))
    with pytest.raises(ReadError, match=r"open shell .* free edge.*expected a closed solid \(OCCT: .*Incorrect Syntax"):
        read_part(tmp_path / "syntax.step")
    # a face put on the wrong plane: reads, but BRepCheck fails and ShapeFix cannot repair it
    planes = re.findall(r"PLANE\('',(#\d+)\)", text)
    bad = text.replace(f"PLANE('',{planes[0]})", f"PLANE('',{planes[1]})", 1)
    (tmp_path / "plane.step").write_text(bad)
    with pytest.raises(ReadError, match=r"the solid is invalid \(BRepCheck\) and ShapeFix_Shape could not repair it"):
        read_part(tmp_path / "plane.step")


def test_step_that_crashes_occt_is_a_read_error(tmp_path):
    # a LINE whose direction entity is gone: ReadFile reports an unresolved reference and
    # returns RetDone, and TransferRoots then dies with SIGSEGV.  The reader transfers
    # such files in a child process, so the crash is an error message here.
    text = write_step(plate_with_holes(), tmp_path / "full.step").read_text()
    direction = re.search(r"^#\d+ = VECTOR\('',(#\d+),", text, re.M).group(1)
    damaged = re.sub(rf"^{direction} = DIRECTION\(.*\n", "", text, count=1, flags=re.M)
    (tmp_path / "crash.step").write_text(damaged)
    with pytest.raises(
        ReadError,
        match=r"crash\.step: the file is corrupted: OCCT found errors in it \(OCCT: .*Unresolved Reference.*\) "
        r"and crashed \(SIGSEGV\) while reading it",
    ):
        read_part(tmp_path / "crash.step")


def test_damaged_step_that_still_reads(tmp_path):
    # a dangling entity the geometry does not use: read (in a child process) with warnings
    text = write_step(box(40, 30, 20), tmp_path / "box.step").read_text()
    (tmp_path / "extra.step").write_text(text.replace("ENDSEC;\nEND-ISO", "#99999 = CARTESIAN_POINT('',#88888);\nENDSEC;\nEND-ISO"))
    part = read_part(tmp_path / "extra.step")
    assert part.volume == pytest.approx(24000.0, rel=REL)
    assert any(re.search(r"OCCT reported problems reading the file \(.*Unresolved Reference", w) for w in part.warnings)
    assert any("read in a separate process" in w for w in part.warnings)
    assert not part.vertices.flags.writeable and not part.faces[0].loops[0].flags.writeable


def test_truncated_iges_and_brep(tmp_path):
    iges = write_iges(box(40, 30, 20), tmp_path / "box.igs").read_text()
    lines = iges.splitlines(keepends=True)
    (tmp_path / "cut.igs").write_text("".join(lines[: len(lines) // 2]))
    with pytest.raises(ReadError, match=r"cut\.igs:\d+: the IGES file has no terminate \(T\) record at its end: it is truncated"):
        read_part(tmp_path / "cut.igs")
    (tmp_path / "short.igs").write_text("".join(lines[:5] + lines[6:]))
    with pytest.raises(ReadError, match=r"the IGES terminate record declares \d+ \w record\(s\) but the file has \d+"):
        read_part(tmp_path / "short.igs")
    brep = write_brep(box(40, 30, 20), tmp_path / "box.brep").read_text()
    (tmp_path / "cut.brep").write_text(brep[: int(len(brep) * 0.9)])
    with pytest.raises(ReadError, match=r"cut\.brep: the BREP file declares \d+ shapes but holds \d+.*: it is truncated or damaged"):
        read_part(tmp_path / "cut.brep")


def test_nothing_is_printed_on_stdout(tmp_path, capfd):
    text = write_step(box(1, 2, 3), tmp_path / "b.step").read_text()
    capfd.readouterr()
    read_part(tmp_path / "b.step")
    (tmp_path / "cut.step").write_text(text[:300])
    with pytest.raises(ReadError):
        read_part(tmp_path / "cut.step")
    out, _ = capfd.readouterr()
    assert out == ""


# -- the shared corpus -------------------------------------------------------------------------------


def corpus_files():
    if not PARTS.is_dir():
        return []
    return sorted(p for p in PARTS.iterdir() if p.suffix.lower() in (".stp", ".step"))


@pytest.mark.corpus
@pytest.mark.parametrize("path", corpus_files(), ids=lambda p: p.name)
def test_corpus_reads_or_fails_cleanly(path):
    try:
        part = read_part(path)
    except ReadError as exc:
        assert str(exc).startswith(str(path))
        return
    assert part.faces and part.volume > 0
    assert len(part.triangles) > 0
    assert part.units in ("mm", "in")


@pytest.fixture
def corpus():
    if not PARTS.is_dir():
        pytest.skip("../shared/parts is not here")
    return PARTS


@pytest.mark.corpus
def test_corpus_traps(corpus):
    # an assembly: the error lists its solids; --solid picks one
    with pytest.raises(ReadError, match=r"holds 3 solids .*\n  1: volume .*\n  2: .*\n  3: "):
        read_part(corpus / "Mechanism_Example.stp")
    pin = read_part(corpus / "Mechanism_Example.stp", solid=3)
    assert pin.kind_counts["cylinder"] >= 1
    # B-spline cylinders are recognised as cylinders and keep their true surface type
    plate = read_part(corpus / "as1-oc-214.stp", solid=10)
    assert plate.surface_type_counts.get("bspline", 0) > 0
    assert all(f.kind == "cylinder" for f in plate.faces if f.surface_type == "bspline")
    # the AP203 copy declares INCH for mm numbers: units="mm" reads it at its true size
    wrong = read_part(corpus / "as1_pe_203.stp", solid=1)
    right = read_part(corpus / "as1_pe_203.stp", solid=1, units="mm")
    assert wrong.units == "in" and right.units == "mm"
    np.testing.assert_allclose(right.bounds[1] - right.bounds[0], (wrong.bounds[1] - wrong.bounds[0]) / 25.4, rtol=1e-6)
    assert any("units overridden" in w for w in right.warnings)
    # one stray planar face outside the solid
    ctc = read_part(corpus / "nist_ctc_05_asme1_rd.stp")
    assert ctc.units == "in" and "1 stray face outside the solid was ignored" in ctc.warnings
    # tessellated only: either the mesh segmenter reads it or a clear error says why not
    try:
        tess = read_part(corpus / "nist_ftc_08_asme1_ap242-e1-tg.stp")
    except ReadError as exc:
        assert "only tessellated geometry" in str(exc)
    else:
        assert any("only tessellated geometry" in w for w in tess.warnings)
        assert tess.volume > 0


# -- found by fuzzing (tests/fuzz_corpus/) ------------------------------------------------------------

CORPUS = Path(__file__).parent / "fuzz_corpus"


def test_step_reference_to_an_entity_of_the_wrong_type(tmp_path):
    # a LINE whose point is #1 (an APPLICATION_PROTOCOL_DEFINITION): ReadFile says nothing,
    # TransferRoots crashed the process (SIGSEGV); OCCT's model check flags it, so the file
    # is read in the isolated child and the crash is a ReadError
    text = write_step(BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(0, 0, 0), gp_Dir(0, 0, 1)), 8, 30).Shape(),
                      tmp_path / "shaft.step").read_text()
    bad, n = re.subn(r"(#\d+ = LINE\('',)#\d+,", r"\1#1,", text, count=1)
    assert n == 1
    (tmp_path / "bad.step").write_text(bad)
    with pytest.raises(ReadError, match=r"bad\.step: the file is corrupted: OCCT found errors in it \(OCCT: entity \d+ "
                                        r"\(StepGeom_Line\): Parameter n0\.2 \(pnt\) : Entity has illegal type\)"):
        read_part(tmp_path / "bad.step")
    assert not step_reader._model_fails(_parsed_step(tmp_path / "shaft.step"))  # the clean file is not suspect


def _parsed_step(path):
    from OCP.STEPControl import STEPControl_Reader

    reader = STEPControl_Reader()
    with step_reader._captured_messages():
        assert reader.ReadFile(str(path)) == IFSelect_RetDone
    return reader


def test_brep_token_that_is_not_a_number(tmp_path):
    lines = write_brep(profile_xz(L_PROFILE, 30), tmp_path / "l.brep").read_text().splitlines()
    at = lines.index(next(ln for ln in lines if ln.startswith("Curves "))) + 1
    tokens = lines[at].split()
    tokens[2] = "Ve1"
    lines[at] = " ".join(tokens)
    (tmp_path / "bad.brep").write_text("\n".join(lines) + "\n")
    with pytest.raises(ReadError, match=rf"bad\.brep:{at + 1}: the BREP data holds 'Ve1' where a number or a shape record "
                                        r"should be: the file is damaged"):
        read_part(tmp_path / "bad.brep")


def test_brep_that_crashes_occt_after_parsing_is_a_read_error():
    # an edge without its 3-D curve: parsed without a word, then BRepCheck crashed (SIGSEGV)
    with pytest.raises(ReadError, match=r"edge-without-curve\.brep: OCCT crashed \(SIGSEGV\) reading the file: it is damaged"):
        read_part(CORPUS / "brep" / "edge-without-curve.brep")


def test_brep_that_hangs_occt_s_parser_is_a_read_error(monkeypatch):
    # a vertex record missing its tolerance line: OCCT's parser loops forever
    monkeypatch.setattr(step_reader, "PARSE_TIMEOUT_S", 2.0)
    with pytest.raises(ReadError, match=r"vertex-missing-its-tolerance\.brep: OCCT's parser did not finish in 2[.0-9]* s \(it loops forever"):
        read_part(CORPUS / "brep" / "vertex-missing-its-tolerance.brep")


def test_forked_read_after_parallel_meshing(tmp_path, monkeypatch):
    # the forked child once waited forever on OCCT's thread pool, made by an earlier
    # (parallel) meshing in this process: the child meshes on one thread
    read_part(write_step(box(40, 30, 20), tmp_path / "b.step"))
    monkeypatch.setattr(step_reader, "FORKED_TIMEOUT_S", 60.0)
    part = read_part(write_brep(plate_with_holes(), tmp_path / "plate.brep"))
    assert part.kind_counts["cylinder"] == 2
    part = read_part(write_iges(box(40, 30, 20), tmp_path / "b.igs"))
    assert part.counts["faces"] == 6


@pytest.mark.skipif(not hasattr(step_reader.os, "fork"), reason="no fork on this platform")
def test_every_step_transfer_is_under_the_deadline(tmp_path, monkeypatch):
    # a valid STEP file is read in the forked child too (issue 20): OCCT's transfer can
    # take minutes on a valid file, and its parser looped in a process that had parsed
    # damaged files; an overrun is a ReadError naming the file, and this process lives on
    path = write_step(plate_with_holes(), tmp_path / "plate.step")
    monkeypatch.setattr(step_reader, "FORKED_TIMEOUT_S", 0.001)
    with pytest.raises(ReadError, match=r"plate\.step: OCCT did not finish reading the file in 0\.001 s"):
        read_part(path)
    monkeypatch.setattr(step_reader, "FORKED_TIMEOUT_S", 600.0)
    assert read_part(path).kind_counts["cylinder"] == 2


@pytest.mark.parametrize("how", ["forked", "no fork"])
def test_step_entity_defined_twice_never_reaches_occts_parser(monkeypatch, how):
    # found by `make fuzz`: a damaged STEP file (#41 defined twice, a record cut in half,
    # an unresolved reference).  OCCT's parser looped forever on it, but only in some
    # processes: its second pass over the entity names (run when a name repeats) reads
    # memory it never set, and loops where that memory holds -1s.  Measured: 6 of 6
    # forks looped after freeing blocks of 1.5-6 KB filled with 0xFF, none without the
    # repeated #41 or with glibc zeroing new blocks.  The tests hit it about once in
    # three full runs, in a fork of the pytest process, and once in this process where
    # there is no fork (and no deadline).  The text scan now refuses the file before
    # OCCT parses it, so it must never reach `_load`.
    path = CORPUS / "step" / "entity-defined-twice.step"
    monkeypatch.setattr(step_reader, "PARSE_TIMEOUT_S", 10.0)  # a regression: a ReadError, not a hang

    def parse(*args):
        raise AssertionError("OCCT parsed the file")

    monkeypatch.setattr(step_reader, "_load", parse)
    if how == "no fork":
        monkeypatch.delattr(step_reader.os, "fork")
    with pytest.raises(ReadError, match=r"entity-defined-twice\.step:638: entity #41 is defined twice, on lines 53 "
                                        r"and 638; an entity instance name must be unique in a STEP file"):
        read_part(path)


def _scan(tmp_path, text: str):
    path = tmp_path / "t.step"
    path.write_bytes(text.encode())
    return step_reader._early_scan(path, str(path), None)


#: a file's entity table as the early scan sees it (not a valid model: the scan reads text)
_TABLE = "ISO-10303-21;\nHEADER;\nFILE_SCHEMA(('X'));\nENDSEC;\nDATA;\n{}\nENDSEC;\nEND-ISO-10303-21;\n"


@pytest.mark.parametrize("chunk", [1, 2, 3, 5, 7, 13, 64, 100, 8 << 20])
def test_early_scan_finds_a_repeated_name_at_any_chunk_edge(tmp_path, monkeypatch, chunk):
    # the scan reads the file in chunks: a name cut at a chunk's edge is still found, and
    # a name is never found twice because it lies on an edge
    monkeypatch.setattr(step_reader, "_SCAN_CHUNK", chunk)
    body = "#1 = A('',#2);\n#2 = B(\n  #3);\n#3=C();\n#20 = D();\n#200 = E(#20);\n"
    assert _scan(tmp_path, _TABLE.format(body)) == []
    with pytest.raises(ReadError, match=r"t\.step:12: entity #20 is defined twice, on lines 10 and 12"):
        _scan(tmp_path, _TABLE.format(body + "#20 = D();\n"))
    with pytest.raises(ReadError, match=r"entity #3 is defined twice, on lines 9 and 12"):
        _scan(tmp_path, _TABLE.format(body + "#003\t=C();\n"))  # leading zeros: the same name


def test_early_scan_skips_names_in_strings_and_comments(tmp_path):
    assert _scan(tmp_path, _TABLE.format("#1 = A('x;#2=y',#2);\n#2 = B('it''s;#1=');\n")) == []
    assert _scan(tmp_path, _TABLE.format("#1 = A(#2);\n/* ;#1 = A(#2); */\n#2 = B();\n")) == []
    # an unclosed string or comment runs to the end of the file
    assert _scan(tmp_path, _TABLE.format("#1 = A('x);\n#1 = A();\n")) == []
    assert _scan(tmp_path, _TABLE.format("#1 = A();\n/* #1 = A();\n")) == []
    with pytest.raises(ReadError, match=r"entity #1 is defined twice, on lines 6 and 8"):
        _scan(tmp_path, _TABLE.format("#1 = A('a');\n/* #1 = */ #2 = B('#1 =');\n#1 = A();\n"))


def test_early_scan_sends_a_scoped_file_that_repeats_a_name_to_isolation(tmp_path, monkeypatch):
    # names may repeat legally inside &SCOPE … ENDSCOPE: not refused, but OCCT's second
    # pass runs on it, so where there is no fork it is read in a fresh interpreter
    text = _TABLE.format("#1 = &SCOPE\n#2 = B();\nENDSCOPE A(#2);\n#2 = C();\n")
    assert _scan(tmp_path, text) == ["entity #2 is defined on lines 7 and 9 (in a file with &SCOPE)"]
    sent = []
    monkeypatch.setattr(step_reader, "_in_child", lambda p, **kw: sent.append(kw["suspect"]) or "read in isolation")
    monkeypatch.delattr(step_reader.os, "fork")
    assert read_part(tmp_path / "t.step") == "read in isolation"
    assert sent == [["entity #2 is defined on lines 7 and 9 (in a file with &SCOPE)"]]
