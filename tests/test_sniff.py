"""readers/sniff.py: what a CAD file must look like before OCCT sees it.  Pure Python:
these tests run without OCP, and the module must not import it."""

from __future__ import annotations

import subprocess
import sys

import pytest

from gripselect.errors import ReadError
from gripselect.readers.sniff import sniff_cad

# a minimal well-formed IGES file: one S, one G, two D and one P record, and the
# terminate record that counts them (80 columns, the section letter in column 73)


def _rec(text: str, letter: str, n: int) -> str:
    return f"{text:<72}{letter}{n:>7}\n"


IGES = (_rec("a box", "S", 1) + _rec("1H,,1H;;", "G", 1) + _rec("     110       1", "D", 1)
        + _rec("     110       0", "D", 2) + _rec("110,0.,0.,0.,1.,0.,0.;", "P", 1)
        + _rec("S      1G      1D      2P      1", "T", 1))

BREP = """DBRep_DrawableShape

CASCADE Topology V1, (c) Matra-Datavision
Locations 0
Curve2ds 0
Curves 0
Polygon3D 0
PolygonOnTriangulations 0
Surfaces 0
Triangulations 0

TShapes 1
Ve
1e-07 0 0 0
0 0

0101101
*
+1 0
"""


def sniff(tmp_path, name, text, fmt):
    p = tmp_path / name
    p.write_bytes(text if isinstance(text, bytes) else text.encode("latin-1"))
    sniff_cad(p, fmt, str(p))


def test_good_files_pass(tmp_path):
    sniff(tmp_path, "a.step", "ISO-10303-21;\nHEADER;\n", "step")
    sniff(tmp_path, "bom.step", b"\xef\xbb\xbfISO-10303-21;\n", "step")  # a UTF-8 byte-order mark
    sniff(tmp_path, "a.igs", IGES, "iges")
    sniff(tmp_path, "a.brep", BREP, "brep")


def test_every_format(tmp_path):
    with pytest.raises(ReadError, match=r"empty\.step: the file is empty; expected a STEP file"):
        sniff(tmp_path, "empty.step", "  \n", "step")
    with pytest.raises(ReadError, match=r"bin\.igs: this is a binary file, not an IGES file"):
        sniff(tmp_path, "bin.igs", b"\x00\x01\x02 garbage", "iges")
    with pytest.raises(ReadError, match=r"solid\.step: not a STEP file: expected it to begin with 'ISO-10303-21;', found 'solid cube'"):
        sniff(tmp_path, "solid.step", "solid cube\nendsolid\n", "step")
    with pytest.raises(ReadError, match=r"missing\.step: cannot read the file"):
        sniff_cad(tmp_path / "missing.step", "step", str(tmp_path / "missing.step"))


def test_iges(tmp_path):
    with pytest.raises(ReadError, match=r"not an IGES file: expected 80-column records"):
        sniff(tmp_path, "a.igs", "hello world\n", "iges")
    with pytest.raises(ReadError, match=r"binary or compressed IGES file"):
        sniff(tmp_path, "b.igs", _rec("x", "B", 1), "iges")
    lines = IGES.splitlines(keepends=True)
    with pytest.raises(ReadError, match=r"c\.igs:3: line 3 is not an IGES record \(expected a section letter") as info:
        sniff(tmp_path, "c.igs", "".join(lines[:2] + ["short line\n"] + lines[3:]), "iges")
    assert info.value.line == 3
    with pytest.raises(ReadError, match=r"d\.igs:5: the IGES file has no terminate \(T\) record at its end: it is truncated"):
        sniff(tmp_path, "d.igs", "".join(lines[:-1]), "iges")
    with pytest.raises(ReadError, match=r"e\.igs:5: the IGES terminate record declares 2 D record\(s\) but the file has 1"):
        sniff(tmp_path, "e.igs", "".join(lines[:3] + lines[4:]), "iges")


def test_brep(tmp_path):
    with pytest.raises(ReadError, match=r"not an OCCT BREP file: expected a 'CASCADE Topology V…' header"):
        sniff(tmp_path, "a.brep", "hello\n", "brep")
    with pytest.raises(ReadError, match=r"b\.brep: the BREP file has no TShapes section"):
        sniff(tmp_path, "b.brep", BREP.split("TShapes")[0], "brep")
    with pytest.raises(ReadError, match=r"c\.brep:\d+: the BREP file's TShapes header 'TShapes x' has no count"):
        sniff(tmp_path, "c.brep", BREP.replace("TShapes 1", "TShapes x"), "brep")
    with pytest.raises(ReadError, match=r"d\.brep: the BREP file declares 2 shapes but holds 1: it is truncated"):
        sniff(tmp_path, "d.brep", BREP.replace("TShapes 1", "TShapes 2"), "brep")
    with pytest.raises(ReadError, match=r"e\.brep: the BREP file declares 1 shapes but holds 1 and ends without its root shape"):
        sniff(tmp_path, "e.brep", BREP.replace("+1 0\n", ""), "brep")
    at = BREP.splitlines().index("1e-07 0 0 0") + 1
    with pytest.raises(ReadError, match=rf"f\.brep:{at}: the BREP data holds 'oops' where a number or a shape record should be"):
        sniff(tmp_path, "f.brep", BREP.replace("1e-07 0 0 0", "1e-07 oops 0 0"), "brep")
    with pytest.raises(ReadError, match=rf"g\.brep:{at}: the BREP data holds '1e999'"):
        sniff(tmp_path, "g.brep", BREP.replace("1e-07 0 0 0", "1e-07 1e999 0 0"), "brep")


def test_sniff_imports_no_occt():
    code = "import sys, gripselect.readers.sniff; print('OCP' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "False", out.stderr
