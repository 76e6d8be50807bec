"""The mesh reader (STL, OBJ, PLY, OFF, glTF/GLB, 3MF through trimesh): segmentation into
planar, cylindrical and other regions, repair, bodies, units and every kind of bad file.

Meshes are built with ``trimesh.creation`` (box, cylinder, icosphere, capsule) or by hand
(an extruded plate with a hole, a twisted cylinder), written to ``tmp_path`` in each format
and read back.  Expected numbers are closed forms:

- a tessellated cylinder of n sections is a prism over the regular n-gon inscribed in
  the circle: cross-section area n/2·r²·sin(2π/n), side area n·2r·sin(π/n)·h; its
  vertices lie on the circle, so the fitted radius is r (float noise), and the facets
  deviate from the circle by at most the sagitta r·(1 − cos(π/n));
- STL stores float32, so values read back from STL are compared at 1e-5 relative.
"""

from __future__ import annotations

import json
import math
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely
import trimesh
from scipy.spatial.transform import Rotation
from shapely.geometry import Point, Polygon

from gripselect.errors import ReadError
from gripselect.extract import extract
from gripselect.readers import read_part
from gripselect.readers.mesh import CYL_MAX_FACET_DEG, part_from_mesh, read_mesh
from gripselect.tolerances import DEFAULT_TOLERANCES

TOL = DEFAULT_TOLERANCES
PARTS = Path(__file__).resolve().parents[2] / "shared" / "parts"
F32 = 1e-5  # relative: float32 coordinates in STL


def mesh_part(vertices, faces, **kw):
    return part_from_mesh(vertices, faces, name="t", source="<test>", format="stl", units="mm", **kw)


def of(mesh, **kw):
    return mesh_part(mesh.vertices, mesh.faces, **kw)


def widths(part):
    return sorted(c.width for c in extract(part))


def kinds(part):
    return {k: v for k, v in part.kind_counts.items() if v}


def prism_area(n, r):
    """Area of the regular n-gon inscribed in a circle of radius r."""
    return 0.5 * n * r * r * math.sin(2 * math.pi / n)


def sagitta(n, r):
    return r * (1 - math.cos(math.pi / n))


def extrude(poly: Polygon, height: float):
    """A closed prism over a shapely polygon (holes allowed), z from 0 to height."""
    index: dict[tuple, int] = {}
    vertices: list[tuple] = []

    def vid(x, y, z):
        key = (float(x), float(y), float(z))
        if key not in index:
            index[key] = len(vertices)
            vertices.append(key)
        return index[key]

    faces = []
    for g in shapely.constrained_delaunay_triangles(poly).geoms:
        c = np.asarray(g.exterior.coords)[:3]
        if (c[1, 0] - c[0, 0]) * (c[2, 1] - c[0, 1]) - (c[2, 0] - c[0, 0]) * (c[1, 1] - c[0, 1]) < 0:
            c = c[::-1]
        faces.append([vid(x, y, height) for x, y in c])
        faces.append([vid(x, y, 0.0) for x, y in c[::-1]])
    for ring, outer in [(poly.exterior, True)] + [(r, False) for r in poly.interiors]:
        c = np.asarray(ring.coords)[:-1]
        if shapely.LinearRing(c).is_ccw != outer:
            c = c[::-1]
        for i in range(len(c)):
            (x0, y0), (x1, y1) = c[i], c[(i + 1) % len(c)]
            a, b, cc, d = vid(x0, y0, 0.0), vid(x1, y1, 0.0), vid(x1, y1, height), vid(x0, y0, height)
            faces += [[a, b, cc], [a, cc, d]]
    return np.array(vertices, dtype=float), np.array(faces)


def twisted_cylinder(r=10.0, h=20.0, n=64):
    """A cylinder whose bottom rim is turned half a step: its side triangles do not pair
    into planar strips (some CAD exporters tessellate like this)."""
    t = 2 * np.pi * np.arange(n) / n
    top = np.column_stack([r * np.cos(t), r * np.sin(t), np.full(n, h)])
    bot = np.column_stack([r * np.cos(t + np.pi / n), r * np.sin(t + np.pi / n), np.zeros(n)])
    V = np.vstack([top, bot, [[0, 0, h], [0, 0, 0]]])
    F = []
    for i in range(n):
        j = (i + 1) % n
        F += [[i, n + i, j], [j, n + i, n + j], [2 * n, i, j], [2 * n + 1, n + j, n + i]]
    return V, np.array(F)


def plate_with_hole(r=5.0, sections=64):
    hole = Point(0, 0).buffer(r, quad_segs=sections // 4)
    plate = Polygon([(-20, -15), (20, -15), (20, 15), (-20, 15)], [list(hole.exterior.coords)[::-1]])
    return plate, hole


def write(mesh, path: Path, file_type: str) -> Path:
    data = mesh.export(file_type=file_type)
    if isinstance(data, dict):  # glTF: the JSON plus its buffers
        for name, blob in data.items():
            (path.parent / name).write_bytes(blob)
        return path.parent / "model.gltf"
    path.write_bytes(data if isinstance(data, bytes) else data.encode())
    return path


# -- boxes in every format ----------------------------------------------------------------------


def test_box_six_planes_three_candidates():
    part = of(trimesh.creation.box([10, 20, 30]))
    assert [f.name for f in part.faces] == ["r1", "r2", "r3", "r4", "r5", "r6"]
    assert kinds(part) == {"plane": 6}
    cands = extract(part)
    assert sorted((round(c.width, 9), round(c.overlap_area, 9)) for c in cands) == [(10, 600), (20, 300), (30, 200)]
    assert sorted(f.label for f in part.faces) == ["x-y", "x-y", "y-z", "y-z", "z-x", "z-x"]
    assert dict(part.counts) == {"vertices": 8, "triangles": 12, "regions": 6, "shells": 1, "bodies": 1}
    assert set(part.meta["timings"]) == {"read", "faces"}
    assert part.warnings == ()


FORMATS = [
    ("stl", "stl", "stl"),
    ("stl_ascii", "stl", "stl"),
    ("obj", "obj", "obj"),
    ("ply", "ply", "ply"),
    ("off", "off", "off"),
    ("glb", "glb", "glb"),
    ("gltf", "gltf", "gltf"),
    ("3mf", "3mf", "3mf"),
]


@pytest.mark.parametrize("file_type, suffix, fmt", FORMATS, ids=[f[0] for f in FORMATS])
def test_every_format_reads_a_box(tmp_path, file_type, suffix, fmt):
    box = trimesh.creation.box([10, 20, 30])
    box.apply_translation([1, 2, 3])
    path = write(box, tmp_path / f"box.{suffix}", file_type)
    part = read_part(path)
    assert part.format == fmt and part.units == "mm" and part.name == path.stem
    assert kinds(part) == {"plane": 6}
    assert widths(part) == pytest.approx([10, 20, 30], rel=F32)
    assert part.volume == pytest.approx(6000, rel=F32)
    assert part.centroid == pytest.approx([1, 2, 3], abs=1e-5)
    assert part.meta["timings"]["read"] > 0 and part.meta["timings"]["faces"] > 0
    if fmt in ("glb", "gltf"):
        # glTF is in metres by specification: the reader says so, and reads mm as asked
        assert any("declares its unit as m" in w for w in part.warnings)
    else:
        assert part.warnings == ()


def test_cylinder_through_obj_and_binary_stl(tmp_path):
    cyl = trimesh.creation.cylinder(radius=10, height=20, sections=64)
    for suffix in ("stl", "obj"):
        part = read_part(write(cyl, tmp_path / f"c.{suffix}", suffix))
        assert kinds(part) == {"plane": 2, "cylinder": 1}
        (c,) = [f for f in part.faces if f.kind == "cylinder"]
        assert c.radius == pytest.approx(10, rel=F32)


def test_rotated_box_keeps_its_widths(tmp_path):
    rot = Rotation.from_euler("xyz", [23, -41, 67], degrees=True).as_matrix()
    box = trimesh.creation.box([10, 20, 30])
    m = np.eye(4)
    m[:3, :3] = rot
    m[:3, 3] = [5, -7, 11]
    box.apply_transform(m)
    part = of(box)
    assert kinds(part) == {"plane": 6}
    assert widths(part) == pytest.approx([10, 20, 30], abs=1e-9)
    assert all(f.label == "oblique" for f in part.faces)
    # through float32 STL: the planes stay planes within linear_mm
    stl = read_part(write(box, tmp_path / "rot.stl", "stl"))
    assert kinds(stl) == {"plane": 6}
    assert widths(stl) == pytest.approx([10, 20, 30], rel=F32)


# -- prisms and cylinders -------------------------------------------------------------------------


def test_hexagonal_bar_is_six_planes_not_a_cylinder():
    r = 10.0
    part = of(trimesh.creation.cylinder(radius=r, height=20, sections=6))
    assert kinds(part) == {"plane": 8}
    across_flats = 2 * r * math.cos(math.pi / 6)
    side = [c for c in extract(part) if c.label != "x-y"]
    assert len(side) == 3
    assert [c.width for c in side] == pytest.approx([across_flats] * 3, abs=1e-9)
    assert widths(part) == pytest.approx(sorted([across_flats] * 3 + [20]), abs=1e-9)


@pytest.mark.parametrize("sections, cylinder", [(8, False), (12, False), (16, False), (18, True), (32, True), (64, True)])
def test_the_facet_rule(sections, cylinder):
    """Strips of at most CYL_MAX_FACET_DEG (20°) make a cylinder; wider facets are planes."""
    part = of(trimesh.creation.cylinder(radius=10, height=20, sections=sections))
    assert (360 / sections <= CYL_MAX_FACET_DEG) == cylinder
    assert kinds(part) == ({"plane": 2, "cylinder": 1} if cylinder else {"plane": sections + 2})


def test_64_segment_cylinder():
    r, h, n = 10.0, 20.0, 64
    part = of(trimesh.creation.cylinder(radius=r, height=h, sections=n))
    assert kinds(part) == {"plane": 2, "cylinder": 1}
    (c,) = [f for f in part.faces if f.kind == "cylinder"]
    caps = [f for f in part.faces if f.kind == "plane"]
    assert abs(c.radius - r) <= sagitta(n, r)
    assert c.radius == pytest.approx(r, abs=1e-9)  # the vertices lie on the circle
    assert c.convex is True
    assert abs(c.axis @ [0, 0, 1]) == pytest.approx(1, abs=1e-12)
    assert np.linalg.norm(c.origin[:2]) < 1e-9
    assert c.area == pytest.approx(n * 2 * r * math.sin(math.pi / n) * h, rel=1e-12)
    assert c.label == "curved" and c.normal is None
    assert sorted(f.normal[2] for f in caps) == pytest.approx([-1, 1])
    assert [f.area for f in caps] == pytest.approx([prism_area(n, r)] * 2, rel=1e-12)
    assert len(c.loops) == 2 and all(len(lp) == n for lp in c.loops)  # the two rims
    meta = part.meta["cylinders"][c.name]
    assert meta["facets"] == n and meta["sagitta_mm"] == pytest.approx(sagitta(n, r))
    # volume and centroid of the prism, closed form
    assert part.volume == pytest.approx(prism_area(n, r) * h, rel=1e-12)
    assert part.centroid == pytest.approx([0, 0, 0], abs=1e-9)
    assert widths(part) == pytest.approx([h])


def test_fine_cylinder_does_not_drift_into_one_plane():
    """0.4° between facets is within angular_deg of a neighbour, but not of the region."""
    n, r = 900, 20.0
    part = of(trimesh.creation.cylinder(radius=r, height=40, sections=n))
    assert kinds(part) == {"plane": 2, "cylinder": 1}
    (c,) = [f for f in part.faces if f.kind == "cylinder"]
    assert c.radius == pytest.approx(r, abs=1e-9)


@pytest.mark.parametrize(
    "mesh",
    [
        lambda: trimesh.creation.cylinder(radius=20, height=40, sections=900),
        lambda: trimesh.creation.cone(radius=10, height=20, sections=200),
        lambda: trimesh.creation.icosphere(subdivisions=3, radius=10),
        lambda: trimesh.creation.torus(major_radius=20, minor_radius=5, major_sections=64, minor_sections=32),
    ],
    ids=["fine-cylinder", "cone", "sphere", "torus"],
)
def test_planar_regions_never_drift(mesh):
    """Every triangle of a planar region is within the tolerances of the region's plane.

    A region grows from its seed's plane with (angular_deg, linear_mm); the face's plane is
    the area-weighted fit of the whole region, which may differ from the seed's by as much
    again, hence the factor 2.
    """
    part = of(mesh())
    V, T = part.vertices, part.triangles
    a, b, c = V[T[:, 0]], V[T[:, 1]], V[T[:, 2]]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1)[:, None]
    for f in part.planar_faces:
        t = part.face_triangles[f.index]
        assert np.min(n[t] @ f.normal) >= math.cos(math.radians(2 * TOL.angular_deg))
        assert np.max(np.abs(V[T[t]].reshape(-1, 3) @ f.normal - f.offset)) <= 2 * TOL.linear_mm


def test_twisted_tessellation_is_still_a_cylinder():
    V, F = twisted_cylinder(r=10, h=20, n=64)
    part = mesh_part(V, F)
    assert kinds(part) == {"plane": 2, "cylinder": 1}
    (c,) = [f for f in part.faces if f.kind == "cylinder"]
    assert c.radius == pytest.approx(10, abs=1e-9) and c.convex is True


def test_sphere_is_one_other_region_and_capsule_has_a_cylinder():
    sphere = of(trimesh.creation.icosphere(subdivisions=3, radius=10))
    assert kinds(sphere) == {"other": 1}
    assert sphere.faces[0].surface_type == "mesh" and sphere.faces[0].kind == "other"
    assert extract(sphere) == []
    capsule = of(trimesh.creation.capsule(height=20, radius=5, count=[32, 32]))
    (c,) = [f for f in capsule.faces if f.kind == "cylinder"]
    assert c.radius == pytest.approx(5, abs=1e-6) and c.convex is True
    assert capsule.kind_counts["other"] == 2  # the two domes
    # every band of a torus lies on a cylinder within tolerance, but is as long as the next
    # band: no cylinders (CYL_END_RATIO)
    torus = of(trimesh.creation.torus(major_radius=20, minor_radius=5, major_sections=64, minor_sections=32))
    assert kinds(torus) == {"other": 1}


# -- a plate with a hole ---------------------------------------------------------------------------


def test_plate_with_a_through_hole():
    plate, hole = plate_with_hole(r=5.0, sections=64)
    V, F = extrude(plate, 4.0)
    part = mesh_part(V, F)
    assert kinds(part) == {"plane": 6, "cylinder": 1}
    (h,) = [f for f in part.faces if f.kind == "cylinder"]
    assert h.convex is False and abs(h.radius - 5) <= sagitta(64, 5)
    big = [f for f in part.planar_faces if f.label == "x-y"]
    assert len(big) == 2
    for f in big:
        assert len(f.loops) == 2  # outer boundary, then the hole
        assert Polygon(f.loops[0][:, :2]).area == pytest.approx(1200)
        assert Polygon(f.loops[1][:, :2]).area == pytest.approx(hole.area)
        assert f.area == pytest.approx(1200 - hole.area, rel=1e-12)
        # (the polygon goes through a GEOS difference, whose overlay moves it by ~1e-6 mm²)
        assert f.polygon2d.area == pytest.approx(1200 - hole.area, rel=1e-8)
    (pair,) = [c for c in extract(part) if c.label == "x-y"]
    assert pair.width == pytest.approx(4)
    # the overlap is the plate minus the (polygonal) hole; against the true circle it is off by
    # at most the sagitta times the hole's perimeter
    assert pair.overlap_area == pytest.approx(1200 - hole.area, rel=1e-8)
    assert abs(pair.overlap_area - (1200 - math.pi * 25)) <= sagitta(64, 5) * 2 * math.pi * 5
    assert part.volume == pytest.approx((1200 - hole.area) * 4, rel=1e-12)
    assert part.centroid == pytest.approx([0, 0, 2], abs=1e-9)


# -- the real file -------------------------------------------------------------------------------


@pytest.mark.corpus
def test_cylinder_with_a_rectangular_hole():
    """build123d's cyl_w_rect_hole.stl: Ø40 × 40 with an off-centre rectangular through-hole.

    Expected: the outer cylinder (120 facets), the two end faces, each with the rectangle as
    a hole, and the hole's four walls.  The walls face each other across the empty hole, so
    the planar extractor must not pair them; their partners across material are the outer
    cylinder (a cylinder–plane grip), which is not a planar candidate.  The one planar
    candidate is the two end faces, 40 apart.
    """
    path = PARTS / "cyl_w_rect_hole.stl"
    if not path.exists():
        pytest.skip("../shared/parts is not here")
    part = read_part(path)
    assert part.format == "stl" and part.units == "mm" and part.warnings == ()
    assert kinds(part) == {"plane": 6, "cylinder": 1}
    # 46 zero-area triangles close T-junctions on the walls' edges: kept, not reported
    assert part.meta["mesh"]["zero_area_kept"] == 46
    (cyl,) = [f for f in part.faces if f.kind == "cylinder"]
    assert cyl.radius == pytest.approx(20, abs=1e-4) and cyl.convex is True
    assert abs(cyl.axis[2]) == pytest.approx(1, abs=1e-6)
    assert part.meta["cylinders"][cyl.name]["facets"] == 120
    ends = [f for f in part.planar_faces if f.label == "x-y"]
    walls = [f for f in part.planar_faces if f.label != "x-y"]
    assert len(ends) == 2 and len(walls) == 4
    assert all(len(f.loops) == 2 for f in ends)  # the outline, then the rectangular hole
    assert all(len(f.loops) == 1 for f in walls)
    xs = sorted(float(f.offset * f.normal[0]) for f in walls if abs(f.normal[0]) > 0.5)
    ys = sorted(float(f.offset * f.normal[1]) for f in walls if abs(f.normal[1]) > 0.5)
    w, d = xs[1] - xs[0], ys[1] - ys[0]
    assert (w, d) == pytest.approx((11.535, 16.737), abs=1e-3)
    # each wall's outward normal points into the hole, towards the wall opposite
    for f in walls:
        mid_to_wall = f.centroid[:2] - np.array([(xs[0] + xs[1]) / 2, (ys[0] + ys[1]) / 2])
        assert float(mid_to_wall @ f.normal[:2]) < 0
    cands = extract(part)
    assert [set(c.faces) for c in cands] == [{f.name for f in ends}]
    (c,) = cands
    assert c.width == pytest.approx(40, rel=F32)
    ring = prism_area(120, 20) - w * d
    assert c.overlap_area == pytest.approx(ring, rel=1e-5)
    assert not {f.name for f in walls} & {n for c in cands for n in c.faces}
    # volume and centroid of (120-gon − rectangle) × 40
    assert part.volume == pytest.approx(ring * 40, rel=1e-5)
    yc = -(w * d) * (ys[0] + ys[1]) / 2 / ring
    assert part.centroid == pytest.approx([0, yc, 20], abs=1e-3)


# -- units ----------------------------------------------------------------------------------------


def test_units_inches_scale_by_25_4(tmp_path):
    path = write(trimesh.creation.box([1, 2, 3]), tmp_path / "inch.stl", "stl")
    part = read_part(path, units="in")
    assert part.units == "in"
    assert widths(part) == pytest.approx([25.4, 50.8, 76.2], rel=F32)
    assert part.volume == pytest.approx(6 * 25.4**3, rel=F32)
    assert read_part(path).volume == pytest.approx(6, rel=F32)  # the default is mm
    with pytest.raises(ReadError, match=r"inch\.stl: unknown units 'furlong'"):
        read_mesh(path, fmt="stl", units="furlong")


def test_a_declared_unit_that_differs_is_a_warning(tmp_path):
    path = write(trimesh.creation.box([1, 2, 3]), tmp_path / "b.3mf", "3mf")  # 3MF says millimetre
    assert read_part(path).warnings == ()
    part = read_part(path, units="in")
    assert part.volume == pytest.approx(6 * 25.4**3, rel=1e-9)
    assert any("declares its unit as mm" in w and "read as in" in w for w in part.warnings)


# -- repair and refusal ----------------------------------------------------------------------------


def test_open_box_is_closed_with_a_warning():
    box = trimesh.creation.box([10, 20, 30])
    top = box.face_normals[:, 2] > 0.5
    part = mesh_part(box.vertices, box.faces[~top])
    assert part.volume == pytest.approx(6000)
    assert kinds(part) == {"plane": 6}
    assert widths(part) == pytest.approx([10, 20, 30])
    assert any("was open; filled 1 hole(s) with 2 triangles" in w for w in part.warnings)


def test_cylinder_missing_a_cap_is_closed():
    cyl = trimesh.creation.cylinder(radius=10, height=20, sections=64)
    part = mesh_part(cyl.vertices, cyl.faces[cyl.face_normals[:, 2] < 0.5])
    assert part.volume == pytest.approx(prism_area(64, 10) * 20)
    assert kinds(part) == {"plane": 2, "cylinder": 1}
    assert any("filled 1 hole(s)" in w for w in part.warnings)


def test_a_hole_that_is_not_flat_is_refused():
    cyl = trimesh.creation.cylinder(radius=10, height=20, sections=64)
    side = np.flatnonzero(np.abs(cyl.face_normals[:, 2]) < 0.5)
    keep = np.ones(len(cyl.faces), dtype=bool)
    keep[side[:8]] = False  # a window through the wall
    with pytest.raises(ReadError, match=r"found \d+ open boundary edges .* not flat .* so it is not filled"):
        mesh_part(cyl.vertices, cyl.faces[keep])


def test_non_manifold_edge_is_refused():
    a = trimesh.creation.box([10, 10, 10])
    b = trimesh.creation.box([10, 10, 10])
    b.apply_translation([10, 10, 0])  # shares one edge with a
    both = trimesh.util.concatenate([a, b])
    with pytest.raises(ReadError, match=r"0 open boundary edges .* 1 non-manifold edges .* around x 5, y 5, z 0 mm .*cannot be repaired"):
        of(both)


def test_inside_out_and_inconsistent_winding_are_fixed():
    box = trimesh.creation.box([10, 20, 30])
    inv = mesh_part(box.vertices, box.faces[:, ::-1])
    assert inv.volume == pytest.approx(6000) and widths(inv) == pytest.approx([10, 20, 30])
    assert any("inside out" in w for w in inv.warnings)
    faces = box.faces.copy()
    faces[3] = faces[3][::-1]
    fixed = mesh_part(box.vertices, faces)
    assert fixed.volume == pytest.approx(6000) and widths(fixed) == pytest.approx([10, 20, 30])
    assert any("re-oriented 1 triangles" in w for w in fixed.warnings)


def test_triangle_soup_is_refused(tmp_path):
    rng = np.random.default_rng(7)
    soup = trimesh.Trimesh(rng.normal(size=(60, 3)) * 10, np.arange(60).reshape(-1, 3), process=False)
    path = write(soup, tmp_path / "soup.stl", "stl")
    with pytest.raises(ReadError, match=r"soup\.stl: expected one solid, found 20 disconnected bodies \(none of them a closed surface\)"):
        read_part(path)
    tangled = trimesh.Trimesh(rng.normal(size=(12, 3)) * 10, rng.integers(0, 12, size=(40, 3)), process=False)
    with pytest.raises(ReadError, match=r"closed|non-manifold|disconnected"):
        read_part(write(tangled, tmp_path / "tangled.ply", "ply"))


def test_nan_vertex_is_refused(tmp_path):
    box = trimesh.creation.box([10, 20, 30])
    v = box.vertices.copy()
    v[3, 1] = np.nan
    with pytest.raises(ReadError, match=r"expected finite vertex coordinates, found 1 vertices with NaN or infinity \(the first is vertex 3"):
        mesh_part(v, box.faces)
    obj = tmp_path / "nan.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 inf 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    with pytest.raises(ReadError, match=r"nan\.obj: expected finite vertex coordinates"):
        read_part(obj)


def test_degenerate_and_duplicate_triangles_are_removed():
    box = trimesh.creation.box([10, 20, 30])
    # a zero-area triangle along an edge, through a new vertex at the edge's midpoint
    v = np.vstack([box.vertices, (box.vertices[0] + box.vertices[1]) / 2])  # 0–1 is an edge of the box
    part = mesh_part(v, np.vstack([box.faces, [[0, 8, 1]]]))
    assert part.volume == pytest.approx(6000) and kinds(part) == {"plane": 6}
    assert any("removed 1 zero-area triangles" in w for w in part.warnings)
    part = mesh_part(box.vertices, np.vstack([box.faces, [[0, 0, 1]], box.faces[:2]]))
    assert len(part.triangles) == 12 and kinds(part) == {"plane": 6}
    assert any("removed 1 degenerate triangles (a vertex used twice)" in w for w in part.warnings)
    assert any("removed 2 duplicate triangles" in w for w in part.warnings)


def test_cracks_within_linear_tolerance_are_merged():
    box = trimesh.creation.box([10, 20, 30])
    tris = box.vertices[box.faces].reshape(-1, 3)  # every corner separate, as in STL
    tris[::4] += 0.2 * TOL.linear_mm  # … and some of them a little off
    part = mesh_part(tris, np.arange(len(tris)).reshape(-1, 3))
    assert part.volume == pytest.approx(6000, rel=1e-5) and kinds(part) == {"plane": 6}
    assert any("merged" in w and "within 0.01 mm" in w for w in part.warnings)


# -- bodies -------------------------------------------------------------------------------------


def test_two_bodies_need_a_choice(tmp_path):
    a = trimesh.creation.box([10, 20, 30])
    b = trimesh.creation.box([5, 5, 5])
    b.apply_translation([30, 0, 0])
    path = write(trimesh.util.concatenate([a, b]), tmp_path / "two.stl", "stl")
    with pytest.raises(ReadError, match=r"(?s)two\.stl: expected one solid, found 2 disconnected bodies.*solid=N.*1: volume 6000 mm³, size 10 × 20 × 30 mm.*2: volume 125 mm³, size 5 × 5 × 5 mm"):
        read_part(path)
    second = read_part(path, solid=2)
    assert second.volume == pytest.approx(125, rel=F32) and widths(second) == pytest.approx([5, 5, 5])
    assert second.counts["bodies"] == 2
    assert read_mesh(path, fmt="stl", solid=1).volume == pytest.approx(6000, rel=F32)
    with pytest.raises(ReadError, match=r"solid=3, but the file holds 2 bodies"):
        read_part(path, solid=3)


def test_a_cavity_stays_with_its_body_and_stray_pieces_are_dropped(tmp_path):
    outer = trimesh.creation.box([10, 20, 30])
    cavity = trimesh.creation.box([4, 4, 4])
    cavity.invert()
    part = read_part(write(trimesh.util.concatenate([outer, cavity]), tmp_path / "hollow.stl", "stl"))
    assert part.volume == pytest.approx(6000 - 64, rel=F32)
    assert part.counts["shells"] == 2 and part.counts["bodies"] == 1
    stray = trimesh.Trimesh([[50, 0, 0], [50.1, 0, 0], [50, 0.1, 0]], [[0, 1, 2]])
    part = read_part(write(trimesh.util.concatenate([outer, stray]), tmp_path / "stray.stl", "stl"))
    assert part.volume == pytest.approx(6000, rel=F32)
    assert any("dropped 1 stray open piece(s)" in w for w in part.warnings)


def test_region_names_are_deterministic(tmp_path):
    plate, _ = plate_with_hole()
    V, F = extrude(plate, 4.0)
    path = write(trimesh.Trimesh(V, F, process=False), tmp_path / "plate.ply", "ply")
    a, b = read_part(path), read_part(path)
    assert [(f.name, f.kind, round(f.area, 9)) for f in a.faces] == [(f.name, f.kind, round(f.area, 9)) for f in b.faces]
    assert np.array_equal(a.triangle_face, b.triangle_face)
    # r1…rn in the order of each region's first triangle
    firsts = [int(t.min()) for t in a.face_triangles]
    assert firsts == sorted(firsts) and [f.name for f in a.faces] == [f"r{i}" for i in range(1, len(a.faces) + 1)]


# -- bad files -------------------------------------------------------------------------------------


def test_missing_and_empty_files(tmp_path):
    with pytest.raises(ReadError, match=r"nope\.stl: no such file"):
        read_part(tmp_path / "nope.stl")
    with pytest.raises(ReadError, match=r"nope\.obj: no such file \(expected a Wavefront OBJ mesh\)"):
        read_mesh(tmp_path / "nope.obj", fmt="obj")
    (tmp_path / "empty.stl").write_bytes(b"")
    with pytest.raises(ReadError, match=r"empty\.stl: the file is empty; expected an STL mesh"):
        read_part(tmp_path / "empty.stl")
    (tmp_path / "blank.off").write_text("  \n\n")
    with pytest.raises(ReadError, match=r"blank\.off: the file is empty; expected an OFF mesh"):
        read_part(tmp_path / "blank.off")


GARBAGE = {
    "stl": r"expected an STL mesh \(binary or ASCII\), found neither a binary STL .* nor an ASCII STL",
    "obj": r"expected a Wavefront OBJ mesh \(text\), found binary data",
    "ply": r"expected a PLY mesh, but it could not be parsed",
    "off": r"expected an OFF mesh \(text\), found binary data",
    "glb": r"expected a binary glTF \(GLB\) scene, but it could not be parsed",
    "gltf": r"expected a glTF scene \(a JSON document\), found something that is not JSON",
    "3mf": r"expected a 3MF package, but it could not be parsed",
}


@pytest.mark.parametrize("suffix", sorted(GARBAGE))
def test_garbage_bytes(tmp_path, suffix):
    path = tmp_path / f"junk.{suffix}"
    path.write_bytes(np.random.default_rng(3).integers(0, 256, 3000, dtype=np.uint8).tobytes())
    with pytest.raises(ReadError, match=rf"junk\.{suffix}: " + GARBAGE[suffix]):
        read_part(path)


def test_text_without_triangles(tmp_path):
    (tmp_path / "words.obj").write_text("# just a comment\nhello world\n")
    with pytest.raises(ReadError, match=r"words\.obj: expected a Wavefront OBJ mesh with triangles, found no triangle geometry"):
        read_part(tmp_path / "words.obj")
    (tmp_path / "words.stl").write_text("solid nothing\nendsolid nothing\n")
    with pytest.raises(ReadError, match=r"words\.stl: expected an STL mesh .*"):
        read_part(tmp_path / "words.stl")


def test_scenes_without_geometry(tmp_path):
    doc = json.dumps({"asset": {"version": "2.0"}, "scenes": [{"nodes": []}], "scene": 0}).encode()
    doc += b" " * (-len(doc) % 4)
    glb = b"glTF" + struct.pack("<II", 2, 12 + 8 + len(doc)) + struct.pack("<I", len(doc)) + b"JSON" + doc
    (tmp_path / "empty.glb").write_bytes(glb)
    with pytest.raises(ReadError, match=r"empty\.glb: expected a binary glTF \(GLB\) scene with triangles, found no triangle geometry \(an empty scene\)"):
        read_part(tmp_path / "empty.glb")
    trimesh.PointCloud(np.random.default_rng(0).random((10, 3))).export(tmp_path / "points.ply")
    with pytest.raises(ReadError, match=r"points\.ply: expected a PLY mesh with triangles, found no triangle geometry \(only PointCloud\)"):
        read_part(tmp_path / "points.ply")


def test_bad_arguments(tmp_path):
    path = write(trimesh.creation.box([1, 1, 1]), tmp_path / "b.stl", "stl")
    with pytest.raises(ReadError, match=r"unknown mesh format 'dxf'"):
        read_mesh(path, fmt="dxf")
    with pytest.raises(ReadError, match=r"solid must be a body number"):
        read_mesh(path, fmt="stl", solid=0)
    with pytest.raises(ReadError, match=r"a triangle refers to vertex 9, but there are only 8 vertices"):
        part_from_mesh(np.zeros((8, 3)), [[0, 1, 9]], name="t", source="<test>", format="stl", units="mm")
    with pytest.raises(ReadError, match=r"found no triangles"):
        part_from_mesh(np.zeros((8, 3)), np.zeros((0, 3), dtype=int), name="t", source="<test>", format="stl", units="mm")


def test_mesh_reader_loads_only_when_used():
    code = "import sys, gripselect.readers; assert 'trimesh' not in sys.modules and 'gripselect.readers.mesh' not in sys.modules"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("value", [1e300, -1e10, 3.4e38])
def test_coordinates_out_of_range_are_refused(tmp_path, value):
    # found by fuzzing: a vertex at 1e300 overflowed the closing check (OverflowError)
    # and the k-d tree that merges cracks (ValueError)
    mesh = trimesh.creation.box([30, 20, 10])
    V = np.array(mesh.vertices)
    V[0, 2] = value
    path = tmp_path / "far.obj"
    path.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in V.tolist()) + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in mesh.faces))
    with pytest.raises(ReadError, match=r"far\.obj: expected vertex coordinates within ±1e\+09 mm, found 1 vertices out of range "
                                        r"\(the first is vertex 0: "):
        read_part(path)
    with pytest.raises(ReadError, match=r"expected vertex coordinates within ±1e\+09 mm"):
        part_from_mesh(V, mesh.faces, name="t", source="<test>", format="stl", units="mm")
    # in inches, 1e8 in is 2.54e9 mm: out of range too
    V[0, 2] = 1e8
    path.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in V.tolist()) + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in mesh.faces))
    with pytest.raises(ReadError, match=r"out of range"):
        read_part(path, units="in")


def test_a_vertex_line_short_of_a_coordinate(tmp_path):
    # found by fuzzing: trimesh takes an OBJ's columns from its first vertex line, so one
    # short line gave every vertex two coordinates (an AxisError in the cleaning)
    path = Path(__file__).parent / "fuzz_corpus" / "mesh" / "first-vertex-short.obj"
    with pytest.raises(ReadError, match=r"first-vertex-short\.obj: expected a Wavefront OBJ mesh with 3 coordinates per vertex "
                                        r"and 3 vertices per triangle, found vertices of shape \(8, 2\)"):
        read_part(path)


# -- where trimesh's own routine does not do the job (named in readers/mesh.py) ---------------------


def test_trimesh_fill_holes_leaves_a_pentagon_hole_open():
    # a pentagonal prism without its bottom: trimesh fills holes of 3 or 4 edges only
    ang = np.linspace(0, 2 * np.pi, 6)[:-1]
    bot = np.column_stack([10 * np.cos(ang), 10 * np.sin(ang), np.zeros(5)])
    V = np.vstack([bot, bot + [0, 0, 5]])
    F = np.array([t for i in range(5) for t in ([i, (i + 1) % 5, 5 + (i + 1) % 5], [i, 5 + (i + 1) % 5, 5 + i])]
                 + [[5, 6, 7], [5, 7, 8], [5, 8, 9]])
    mesh = trimesh.Trimesh(V, F, process=False)
    trimesh.repair.fill_holes(mesh)
    assert not mesh.is_watertight
    part = mesh_part(V, F)
    assert part.volume == pytest.approx(prism_area(5, 10) * 5, rel=1e-12)
    assert any("filled 1 hole(s) with 3 triangles" in w for w in part.warnings)


def test_trimesh_components_split_at_a_non_manifold_edge():
    from gripselect.readers.mesh import _components

    a = trimesh.creation.box([10, 10, 10])
    b = trimesh.creation.box([10, 10, 10])
    b.apply_translation([10, 10, 0])  # shares one edge with a
    both = trimesh.util.concatenate([a, b])
    both.merge_vertices()
    labels = trimesh.graph.connected_component_labels(both.face_adjacency, node_count=len(both.faces))
    assert len(set(labels.tolist())) == 2  # trimesh: two bodies …
    assert len(set(_components(np.asarray(both.vertices), np.asarray(both.faces)).tolist())) == 1  # … here one surface
    with pytest.raises(ReadError, match=r"1 non-manifold edges .*cannot be repaired"):
        of(both)


def test_trimesh_facets_drift_on_a_fine_cylinder():
    cyl = trimesh.creation.cylinder(radius=20, height=40, sections=2000)
    side = np.flatnonzero(np.abs(cyl.face_normals[:, 2]) < 0.5)
    assert max(len(f) for f in cyl.facets) == len(side)  # trimesh: the whole side is one "plane"
    part = of(cyl)
    assert kinds(part) == {"plane": 2, "cylinder": 1}


def test_trimesh_outline_breaks_a_loop_pinched_at_a_vertex():
    from gripselect.readers.mesh import _chain_loops, _edges

    # two unit squares in z = 0 touching at (1, 1)
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 1, 0], [2, 2, 0], [1, 2, 0]], dtype=float)
    F = np.array([[0, 1, 2], [0, 2, 3], [2, 4, 5], [2, 5, 6]])
    path = trimesh.Trimesh(V, F, process=False).outline()
    assert not all(e.closed for e in path.entities)  # trimesh: open pieces
    e = _edges(V, F)
    rows = np.flatnonzero(e.counts[e.eid] == 1)
    loops = _chain_loops(e.directed[rows, 0], e.directed[rows, 1], V, (np.array([1.0, 0, 0]), np.array([0, 1.0, 0])))
    assert sorted(sorted(lp) for lp, closed in loops if closed) == [[0, 1, 2, 3], [2, 4, 5, 6]]
    assert all(closed for _, closed in loops)


def test_trimesh_rounding_merge_leaves_a_crack_open():
    # corners 0.0038 mm apart on either side of trimesh's 0.01 mm rounding grid line (0.005)
    box = trimesh.creation.box([10, 20, 30])
    box.apply_translation([5.0031, 10, 15])
    tris = box.vertices[box.faces].reshape(-1, 3)
    moved = np.flatnonzero(np.isclose(tris[:, 0], 0.0031))[::2]
    tris[moved, 0] += 0.0038
    rounded = trimesh.Trimesh(tris, np.arange(len(tris)).reshape(-1, 3), process=False)
    rounded.merge_vertices(digits_vertex=2)
    assert not rounded.is_watertight
    part = mesh_part(tris, np.arange(len(tris)).reshape(-1, 3))
    assert part.volume == pytest.approx(6000, rel=4e-4) and kinds(part) == {"plane": 6}  # x = 0 moved ≤ 0.0038 mm
    assert any("merged" in w and "within 0.01 mm" in w for w in part.warnings)
