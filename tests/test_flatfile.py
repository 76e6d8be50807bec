"""The AMRF flat-file reader: the seed's cube, our extension, and every kind of error."""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from flatgen import box, prism, round_bar
from gripselect.errors import ReadError
from gripselect.readers import read_part
from gripselect.readers.flatfile import parse_flat, read_flat

CUBE = Path(str(resources.files("gripselect") / "examples" / "cube.flat"))
CUBE_TEXT = CUBE.read_text()


def line_of(text: str, needle: str) -> int:
    for i, line in enumerate(text.splitlines(), start=1):
        if needle in line:
            return i
    raise AssertionError(f"{needle!r} not in text")


def mutate(old: str, new: str, text: str = CUBE_TEXT) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def read_text(tmp_path: Path, text: str, name: str = "part.flat", **kw):
    p = tmp_path / name
    p.write_text(text)
    return read_flat(p, **kw)


# -- the seed's cube -----------------------------------------------------------------------


def test_bundled_cube_is_appendix_a():
    seed = Path(__file__).resolve().parents[2] / "shared" / "seed" / "cube.flat"
    if seed.exists():
        assert CUBE.read_text() == seed.read_text()


def test_cube_counts_and_faces():
    part = read_part(CUBE)
    assert part.counts == {"shells": 1, "faces": 6, "loops": 6, "edges": 12, "surfaces": 6, "curves": 0, "points": 8}
    assert part.label_counts == {"x-y": 2, "y-z": 2, "z-x": 2, "oblique": 0}
    assert part.units == "in"
    assert part.name == "Cuboid"
    # 5 in cube → 127 mm; volume and centroid exact for a polyhedron
    assert part.volume == pytest.approx(127.0**3, rel=1e-12)
    np.testing.assert_allclose(part.centroid, [63.5, 63.5, 63.5], atol=1e-9)
    f1 = part.face("f1")
    np.testing.assert_allclose(f1.normal, [1, 0, 0])
    assert f1.offset == pytest.approx(127.0)
    assert f1.area == pytest.approx(127.0**2)
    np.testing.assert_allclose(f1.centroid, [127, 63.5, 63.5])
    assert part.face("f2").label == "z-x" and part.face("f3").label == "x-y"


def test_cube_mesh_is_closed_and_outward():
    part = read_part(CUBE)
    mesh = part.trimesh
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0
    assert len(part.triangles) == 12
    # every triangle's normal agrees with its face's outward normal
    for t, fi in zip(part.triangles, part.triangle_face):
        a, b, c = part.vertices[t]
        n = np.cross(b - a, c - a)
        assert n @ part.faces[fi].normal > 0


def test_units_mm():
    part = read_part(CUBE, units="mm")
    assert part.volume == pytest.approx(125.0)
    assert part.units == "mm"


def test_entities_resolve_surfaces_edges_loops():
    part = read_part(CUBE)
    assert part.resolve("S2") == ("f2",)
    assert part.resolve("e1") == ("f1", "f3")  # e1 bounds loop1 (f1) and loop3 (f3)
    assert part.resolve("loop4") == ("f4",)
    assert part.resolve("s1") == tuple(f"f{i}" for i in range(1, 7))


def test_records_may_span_lines_and_share_lines(tmp_path):
    text = mutate("P1; 5.0, 0.0, 5.0 .", "P1; 5.0,\n   0.0,\n   5.0 .")
    text = mutate("P7; 0.0, 0.0, 0.0 .\nP8; 0.0, 5.0, 0.0 .", "P7; 0.0, 0.0, 0.0 . P8; 0, 5, 0.", text)
    part = read_text(tmp_path, text)
    assert part.counts["points"] == 8
    assert part.volume == pytest.approx(127.0**3)


# -- our extension: holes and cylinders ------------------------------------------------------------


def test_plate_with_hole_areas_and_volume():
    part = parse_flat(prism([(0, 0), (50, 0), (50, 40), (0, 40)], 8, holes=[(25, 20, 5)]), units="mm")
    hole = [f for f in part.faces if f.kind == "cylinder"]
    assert len(hole) == 1 and hole[0].convex is False and hole[0].radius == pytest.approx(5)
    # the cylinder's area is exact (integrated on the unrolled surface): 2πrh
    assert hole[0].area == pytest.approx(2 * math.pi * 5 * 8, rel=1e-9)
    np.testing.assert_allclose(hole[0].centroid, [25, 4, 20], atol=1e-9)
    caps = [f for f in part.faces if f.kind == "plane" and abs(f.normal[1]) > 0.5]
    # caps are polygons with the sampled hole subtracted: within the chord error of ≤ 3° segments
    exact = 50 * 40 - math.pi * 25
    for cap in caps:
        assert len(cap.loops) == 2
        assert cap.area == pytest.approx(exact, rel=1e-4)
    assert part.volume == pytest.approx(exact * 8, rel=1e-4)
    assert part.trimesh.is_watertight and part.trimesh.is_winding_consistent


def test_boss_is_convex_cylinder(tmp_path):
    # a round bar (boss) of radius 6 and length 10 along z
    text = round_bar(6, 10)
    part = read_text(tmp_path, text, units="mm")
    cyl = part.face("f1")
    assert cyl.kind == "cylinder" and cyl.convex is True
    assert cyl.area == pytest.approx(2 * math.pi * 6 * 10, rel=1e-9)
    assert part.volume == pytest.approx(math.pi * 36 * 10, rel=2e-3)  # inscribed polygon of ≤ 3° segments
    np.testing.assert_allclose(part.centroid, [0, 0, 5], atol=1e-6)
    assert part.counts["curves"] == 2


def test_other_surface_is_kept_and_warned(tmp_path):
    text = mutate("S3;  PLANE;  0,  0,  1.0;  5.0 .", "S3;  NURBS;  whatever .")
    part = read_text(tmp_path, text)
    f3 = part.face("f3")
    assert f3.kind == "other" and f3.surface_type == "nurbs"
    assert any("NURBS" in w for w in part.warnings)
    assert part.volume == pytest.approx(127.0**3)  # meshed flat from its loops: exact here


# -- errors: each names the file, the line and what was expected -------------------------------------


@pytest.mark.parametrize(
    "old,new,needle,match",
    [
        # unresolved references
        ("f2;  loop2;      S2 + .", "f2;  loop9;      S2 + .", "f2;  loop9", r"face f2 names loop loop9, which is not in /LOOPS"),
        ("f3;  loop3;      S3 + .", "f3;  loop3;      S9 + .", "f3;  loop3", r"face f3 names surface S9, which is not in /SURFACES"),
        ("loop2; e10 +, e8 +, e7 +, e2 + .", "loop2; e10 +, e8 +, e7 +, e13 + .", "loop2; e10", r"loop loop2 names edge e13, which is not in /EDGES"),
        ("e9; v8, v7; C9 + .", "e9; v8, v12; C9 + .", "e9;", r"edge e9 names vertex v12, which has no point P12"),
        ("s1; f1, f2, f3, f4, f5, f6 .", "s1; f1, f2, f3, f4, f5, f6, f7 .", "s1;", r"shell s1 names face f7, which is not in /FACES"),
    ],
)
def test_unresolved_references(tmp_path, old, new, needle, match):
    text = mutate(old, new)
    with pytest.raises(ReadError, match=rf"part\.flat:{line_of(text, needle)}: {match}"):
        read_text(tmp_path, text)


def test_error_message_matches_design_example(tmp_path):
    text = mutate("e9; v8, v7; C9 + .", "e9; v8, v12; C9 + .")
    with pytest.raises(ReadError) as info:
        read_text(tmp_path, text)
    assert str(info.value).endswith(f"part.flat:{line_of(text, 'e9;')}: edge e9 names vertex v12, which has no point P12")
    assert info.value.line == line_of(text, "e9;")


def test_unclosed_loop(tmp_path):
    # loop1 without e4 (v4–v3): e1 ends at v4 and e3 at v3, 5 in apart
    text = mutate("loop1; e1 +, e2 +, e3 +, e4 + .", "loop1; e1 +, e2 +, e3 + .")
    with pytest.raises(ReadError, match=rf"part\.flat:{line_of(text, 'loop1; e1')}: loop loop1 is not closed: "
                                        r"edge e1 \(v1–v4\) ends at v4 and edge e3 \(v3–v2\) at v3, 5 in apart"):
        read_text(tmp_path, text)


def test_unclosed_loop_names_the_small_gap(tmp_path):
    # e4 ends at a new vertex v9, 0.01 in short of v3: the gap is between e4 and e3
    text = mutate("e4; v4, v3; C4 + .", "e4; v4, v9; C4 + .")
    text = mutate("P8; 0.0, 5.0, 0.0 .", "P8; 0.0, 5.0, 0.0 .\nP9; 5.0, 4.99, 0.0 .", text)
    with pytest.raises(ReadError, match=r"loop loop1 is not closed: edge e3 \(v3–v2\) ends at v3 and edge e4 \(v4–v9\) "
                                        r"at v9, 0\.01 in apart"):
        read_text(tmp_path, text)


def test_loop_of_two_cycles(tmp_path):
    # loop1 also lists loop4's edges, which share no vertex with it
    text = mutate("loop1; e1 +, e2 +, e3 +, e4 + .", "loop1; e1 +, e2 +, e3 +, e4 +, e9 +, e8 +, e6 +, e12 + .")
    with pytest.raises(ReadError, match=rf"part\.flat:{line_of(text, 'loop1; e1')}: loop loop1 is not one closed cycle: "
                                        r"edges e\d+, e\d+, e\d+, e\d+ and e\d+, e\d+, e\d+, e\d+ close separately; "
                                        r"the nearest are edge e\d+ at v\d and edge e\d+ at v\d, 5 in apart"):
        read_text(tmp_path, text)


def test_edge_listed_three_times(tmp_path):
    text = mutate("loop1; e1 +, e2 +, e3 +, e4 + .", "loop1; e1 +, e2 +, e3 +, e4 +, e1 -, e1 + .")
    with pytest.raises(ReadError, match=r"loop loop1 lists edge e1 3 times; an edge is in a loop once, or twice as a seam"):
        read_text(tmp_path, text)


def test_figure_eight_loop(tmp_path):
    # loop1 and the triangle v1–v6–v7 (a new diagonal e13) meet only at v1
    text = mutate("loop1; e1 +, e2 +, e3 +, e4 + .", "loop1; e1 +, e2 +, e3 +, e4 +, e7 +, e8 +, e13 + .")
    text = mutate("e12; v5, v8; C12 + .", "e12; v5, v8; C12 + .\n  e13; v1, v7; C13 + .", text)
    with pytest.raises(ReadError, match=rf"part\.flat:{line_of(text, 'loop1; e1')}: loop loop1 passes through the same vertex twice \(v1\)"):
        read_text(tmp_path, text)


# -- loops as b-rep writers make them: any edge order, seams ------------------------------------


def _same_part(a, b):
    assert a.volume == pytest.approx(b.volume, rel=1e-12)
    np.testing.assert_allclose(a.centroid, b.centroid, atol=1e-9)
    assert [f.name for f in a.faces] == [f.name for f in b.faces]
    for fa, fb in zip(a.faces, b.faces):
        assert (fa.kind, fa.label, sorted(fa.edges)) == (fb.kind, fb.label, sorted(fb.edges))
        assert fa.area == pytest.approx(fb.area, rel=1e-9)
        np.testing.assert_allclose(fa.centroid, fb.centroid, atol=1e-9)
        if fa.normal is not None:
            np.testing.assert_allclose(fa.normal, fb.normal, atol=1e-12)
        for la, lb in zip(fa.loops, fb.loops):
            # the same closed polygon, maybe from another start point
            assert len(la) == len(lb)
            assert {tuple(np.round(p, 9)) for p in la} == {tuple(np.round(p, 9)) for p in lb}


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_shuffled_loop_edges_read_the_same(tmp_path, seed):
    profile = [(0, 0), (50, 0), (50, 12), (12, 12), (12, 40), (0, 40)]
    ordered = prism(profile, 20, holes=[(32, 6, 4)], name="l", seams=True)
    shuffled = prism(profile, 20, holes=[(32, 6, 4)], name="l", seams=True, shuffle=seed)
    assert shuffled != ordered
    a, b = parse_flat(ordered, units="mm"), parse_flat(shuffled, units="mm")
    _same_part(a, b)
    from gripselect.planner import plan
    from test_poses import GRIPPER

    def sig(p):
        return sorted((c.kind, c.faces, round(c.width, 6), tuple(np.round(c.center, 6))) for c in plan(p, gripper=GRIPPER, rest_on="-z").candidates)

    assert sig(a) == sig(b)


def test_shuffled_cube_reads_the_same(tmp_path):
    text = mutate("loop1; e1 +, e2 +, e3 +, e4 + .", "loop1; e3 -, e1 +, e4 +, e2 - .")
    text = mutate("loop4; e9 +, e8 +, e6 +, e12 + .", "loop4; e6 +, e9 +, e12 +, e8 + .", text)
    _same_part(read_part(CUBE), read_text(tmp_path, text))


def test_flat_cylinder_with_a_seam(tmp_path):
    from flatgen import shaft

    text = shaft(0.5, 3.0)
    assert "e3 +" in text and "e3 -" in text  # the seam, once each way, in the side's one loop
    part = read_text(tmp_path, text)
    assert part.volume == pytest.approx(math.pi * 12.7**2 * 76.2, rel=1e-3)  # 3° chords
    side = part.face("f1")
    assert side.kind == "cylinder" and side.convex
    assert side.radius == pytest.approx(12.7)
    assert side.area == pytest.approx(2 * math.pi * 12.7 * 76.2, rel=1e-9)
    np.testing.assert_allclose(side.centroid, [0, 0, 38.1], atol=1e-6)
    # the same shaft as two circle loops (our older form) reads the same
    two_loops = read_text(tmp_path, round_bar(0.5, 3.0), name="bar.flat")
    assert two_loops.volume == pytest.approx(part.volume, rel=1e-9)
    assert two_loops.face("f1").area == pytest.approx(side.area, rel=1e-9)


def test_hole_with_a_seam_in_any_order(tmp_path):
    ordered = parse_flat(prism([(0, 0), (40, 0), (40, 30), (0, 30)], 20, holes=[(20, 15, 8)], name="b"), units="mm")
    for seed in (None, 4, 5):
        seamed = parse_flat(prism([(0, 0), (40, 0), (40, 30), (0, 30)], 20, holes=[(20, 15, 8)], name="b", seams=True,
                                  shuffle=seed), units="mm")
        assert seamed.volume == pytest.approx(ordered.volume, rel=1e-9)
        hole = next(f for f in seamed.faces if f.kind == "cylinder")
        assert hole.convex is False and hole.area == pytest.approx(2 * math.pi * 8 * 20, rel=1e-9)


def test_seam_edge_that_is_a_circle(tmp_path):
    text = round_bar(0.5, 3.0).replace("loop1; e1 + .", "loop1; e1 +, e1 - .")
    with pytest.raises(ReadError, match=r"loop loop1 lists edge e1 twice, but a seam runs between two vertices"):
        read_text(tmp_path, text)


def test_open_shell_edge_used_once(tmp_path):
    # drop f6 entirely: its edges are then used by one loop only
    text = mutate("s1; f1, f2, f3, f4, f5, f6 .", "s1; f1, f2, f3, f4, f5 .")
    text = mutate("  f6;  loop6;      S6 + .\n", "", text)
    text = mutate("  loop6; e9 +, e10 +, e3 +, e11 + .\n", "", text)
    with pytest.raises(ReadError, match=r"part\.flat:\d+: edge e3 is used by 1 loop\(s\) \(loop1\); a closed shell uses every edge in exactly two loops"):
        read_text(tmp_path, text)


def test_point_off_plane(tmp_path):
    text = mutate("P3; 5.0, 5.0, 0.0 .", "P3; 5.0, 5.0, 0.5 .")
    # P3 (v3) is on f1 (x = 5) still, but not on f6 (z = 0): loop6 reports it
    with pytest.raises(ReadError, match=rf"part\.flat:{line_of(text, 'f5;')}: face f5: point P3 of loop5 is 0\.5 in off its plane S5|"
                                        rf"part\.flat:{line_of(text, 'f6;')}: face f6: point P3 of loop6 is 0\.5 in off its plane S6"):
        read_text(tmp_path, text)


def test_duplicate_name(tmp_path):
    text = mutate("P8; 0.0, 5.0, 0.0 .", "P8; 0.0, 5.0, 0.0 .\nP8; 1.0, 5.0, 0.0 .")
    first = line_of(text, "P8;")
    with pytest.raises(ReadError, match=rf"part\.flat:{first + 1}: duplicate name P8 in /POINTS \(first defined on line {first}\)"):
        read_text(tmp_path, text)


def test_missing_section(tmp_path):
    text = mutate("/CURVES\n/END_CURVES\n", "")
    with pytest.raises(ReadError, match=rf"part\.flat:{line_of(text, '/POINTS')}: expected /CURVES, found /POINTS"):
        read_text(tmp_path, text)


def test_misordered_sections(tmp_path):
    lines = CUBE_TEXT.splitlines()
    i, j = lines.index("/GEOMETRY"), lines.index("/END_GEOMETRY")
    k, m = lines.index("/TOPOLOGY"), lines.index("/END_TOPOLOGY")
    swapped = lines[:k] + lines[i : j + 1] + lines[m + 1 : i] + lines[k : m + 1] + lines[j + 1 :]
    text = "\n".join(swapped) + "\n"
    with pytest.raises(ReadError, match=rf"part\.flat:{line_of(text, '/GEOMETRY')}: expected /TOPOLOGY, found /GEOMETRY \(sections out of order or missing\)"):
        read_text(tmp_path, text)


def test_file_ends_early(tmp_path):
    text = CUBE_TEXT.split("/END_GEOMETRY")[0]
    with pytest.raises(ReadError, match=r"part\.flat:\d+: the file ends before /END_GEOMETRY"):
        read_text(tmp_path, text)


@pytest.mark.parametrize("bad", ["five", "nan", "inf", "1e999", "5..0"])
def test_bad_numbers(tmp_path, bad):
    text = mutate("P4; 5.0, 5.0, 5.0 .", f"P4; 5.0, {bad}, 5.0 .")
    with pytest.raises(ReadError, match=rf"part\.flat:{line_of(text, 'P4;')}: point P4: expected a (finite )?number, found '{bad}'"):
        read_text(tmp_path, text)


def test_huge_coordinates(tmp_path):
    text = mutate("P4; 5.0, 5.0, 5.0 .", "P4; 5.0, 5e300, 5.0 .")
    with pytest.raises(ReadError, match=rf"part\.flat:{line_of(text, 'P4;')}: point P4: coordinates .* out of range"):
        read_text(tmp_path, text)


def test_record_without_period(tmp_path):
    text = mutate("P4; 5.0, 5.0, 5.0 .", "P4; 5.0, 5.0, 5.0")
    with pytest.raises(ReadError, match=rf"part\.flat:{line_of(text, 'P4;')}: record 'P4; 5\.0, 5\.0, 5\.0' does not end with a period"):
        read_text(tmp_path, text)


def test_wrong_field_count(tmp_path):
    text = mutate("e5; v5, v4; C5 + .", "e5; v5, v4 .")
    with pytest.raises(ReadError, match=rf"part\.flat:{line_of(text, 'e5;')}: /EDGES record 'e5; v5, v4' has 2 fields separated by ';', expected 3"):
        read_text(tmp_path, text)


def test_zero_normal(tmp_path):
    text = mutate("S1;  PLANE;  1.0,  0,  0;  5.0 .", "S1;  PLANE;  0,  0,  0;  5.0 .")
    with pytest.raises(ReadError, match=rf"part\.flat:{line_of(text, 'S1;')}: surface S1: the normal .* is the zero vector"):
        read_text(tmp_path, text)


def test_inside_out_cube_is_an_error(tmp_path):
    # every face's sense flipped: the shell encloses a negative volume
    text = CUBE_TEXT
    for i in range(1, 7):
        text = mutate(f"S{i} + .", f"S{i} - .", text)
    with pytest.raises(ReadError, match=r"part\.flat: the boundary encloses no positive volume"):
        read_text(tmp_path, text)


def test_missing_file_and_binary(tmp_path):
    with pytest.raises(ReadError, match=r"nope\.flat: no such file"):
        read_part(tmp_path / "nope.flat")
    b = tmp_path / "bin.flat"
    b.write_bytes(b"\x00\x01\x02garbage")
    with pytest.raises(ReadError, match=r"bin\.flat: this is a binary file"):
        read_part(b)


def test_empty_file(tmp_path):
    with pytest.raises(ReadError, match=r"part\.flat:1: the file ends before /PART MODEL"):
        read_text(tmp_path, "")


def test_unknown_units(tmp_path):
    with pytest.raises(ReadError, match=r"unknown units 'furlong'"):
        read_text(tmp_path, CUBE_TEXT, units="furlong")


def test_loop_shared_by_two_faces(tmp_path):
    text = mutate("f2;  loop2;      S2 + .", "f2;  loop1;      S2 + .")
    with pytest.raises(ReadError, match=rf"part\.flat:{line_of(text, 'f2;')}: loop loop1 is used by two faces \(f1 and f2\)"):
        read_text(tmp_path, text)


def test_face_in_no_shell(tmp_path):
    text = mutate("s1; f1, f2, f3, f4, f5, f6 .", "s1; f1, f2, f3, f4, f5 .")
    with pytest.raises(ReadError, match=rf"part\.flat:{line_of(text, 'f6;')}: face f6 belongs to no shell"):
        read_text(tmp_path, text)


def test_vertex_off_circle(tmp_path):
    text = prism([(0, 0), (20, 0), (20, 20), (0, 20)], 5, holes=[(10, 10, 3)])
    # move the hole's seam point off the circle
    text = text.replace("P9; 13.0, 0.0, 10.0 .", "P9; 13.5, 0.0, 10.0 .")
    assert "13.5" in text
    with pytest.raises(ReadError, match=r"edge e13: its vertex v9 is not on circle C13"):
        parse_flat(text, units="mm")


def test_generated_box_is_a_box():
    part = parse_flat(box(30, 20, 10), units="mm")
    assert part.volume == pytest.approx(6000)
    np.testing.assert_allclose(part.centroid, [15, 10, 5])
    assert part.label_counts == {"x-y": 2, "y-z": 2, "z-x": 2, "oblique": 0}


def test_huge_normals_and_axes_are_directions(tmp_path):
    # found by fuzzing: a normal of 1e308, 0, 0 has a norm that overflows to inf, and
    # dividing by it gave the zero vector (a ValueError deep in plane_face)
    text = mutate("S1;  PLANE;  1.0,  0,  0;  5.0 .", "S1;  PLANE;  2e300,  0,  0;  1e301 .")  # x = 5, scaled
    part = read_text(tmp_path, text)
    np.testing.assert_allclose(part.face("f1").normal, [1, 0, 0])
    assert part.face("f1").offset == pytest.approx(127.0)
    assert part.volume == pytest.approx(127.0**3)
    text = mutate("S1;  PLANE;  1.0,  0,  0;  5.0 .", "S1;  PLANE;  1e308,  1e308,  0;  5.0 .")  # x + y = ~0
    with pytest.raises(ReadError, match=r"part\.flat:\d+: face f1: point P\d of loop1 is [\d.]+ in off its plane S1"):
        read_text(tmp_path, text)
    bar = prism([(0, 0), (30, 0), (30, 20), (0, 20)], 10, holes=[(15, 10, 4)]).replace("0.0, 1.0, 0.0; 4", "0.0, 1e308, 0.0; 4")
    assert "1e308" in bar
    part = parse_flat(bar, units="mm")
    hole = next(f for f in part.faces if f.kind == "cylinder")
    np.testing.assert_allclose(np.abs(hole.axis), [0, 1, 0])
