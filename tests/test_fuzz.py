"""Fuzzing: every input ends in a Part / Plan or a GripselectError naming the file, in time.

Targets (each a hypothesis test with a bounded CI budget; ``make fuzz`` runs
``FUZZ_EXAMPLES`` per target, see tests/fuzzkit.py):

- flat files: valid seeds (the Appendix A cube, prisms with holes, a boss) mutated
  record-wise (deleted, duplicated, reordered, moved records; swapped references;
  NaN, inf, huge and malformed numbers; flipped senses and keywords) and byte-wise
  (garbage, truncation, flipped bits) — read and, when they read, planned, in-process;
- STEP, IGES and BREP files written by OCCT (and small files of the shared corpus),
  truncated, byte-flipped and mutated entity-wise — read in a worker process, because
  OCCT can segfault: a crash or a hang is a failure of the test, not a dead pytest;
- meshes: boxes, cylinders, rings and spheres made non-manifold, degenerate, open,
  inside out, with zero-area triangles, NaN / inf / huge vertices and bad indices,
  written as STL (binary, ASCII), OBJ, OFF and PLY, then maybe byte-mutated;
- device and setup files: fields deleted, of the wrong type, negative, NaN, inf, huge,
  with unknown units or keys — loaded and, when they load, used to plan.

The inputs that once failed are in tests/fuzz_corpus/ and replayed by
:func:`test_regression_corpus` (see tests/fuzz_corpus/README.md).
"""

from __future__ import annotations

import math
import re
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from flatgen import box as flat_box, prism as flat_prism, round_bar
from fuzzkit import (
    CORPUS,
    MESH_SUFFIX,
    Worker,
    check_outcome,
    check_worker_outcome,
    settings_for,
    toml_dumps,
    write_mesh,
)
from gripselect.part import Part

DATA = Path(__file__).parent / "data"
SHARED_PARTS = Path(__file__).resolve().parents[2] / "shared" / "parts"
CUBE_TEXT = (resources.files("gripselect") / "examples" / "cube.flat").read_text()
GRIPPER_FILE = DATA / "test-gripper.toml"
VISE_FILE = DATA / "test-vise.toml"


@pytest.fixture(scope="module")
def devices():
    from gripselect.devices import load_gripper, load_vise

    return load_gripper(GRIPPER_FILE), load_vise(VISE_FILE)


def _write(tmp_path_factory, name: str, data: bytes) -> Path:
    d = tmp_path_factory.mktemp("fuzz", numbered=True)
    p = d / name
    p.write_bytes(data)
    return p


# ==================================================================== generic text mutations

_WEIRD_NUMBERS = [
    "nan", "NaN", "-nan", "inf", "-inf", "Infinity", "1e308", "-1e308", "1e400", "-1e400", "1e-320", "0", "-0.0",
    "5e9", "9" * 40, "", " ", "x", "1.2.3", "0x10", "1_000", "\u0661\u0662", "+-1", "1e", "--5", "1,5", ";", ".",
]


def _surrogate(b: bytes) -> str:
    return b.decode("utf-8", "surrogateescape")


def _bytes(s: str) -> bytes:
    return s.encode("utf-8", "surrogateescape")


@st.composite
def byte_mutation(draw, data: bytes) -> bytes:
    """Truncate, flip bits, delete / insert / overwrite bytes."""
    op = draw(st.sampled_from(["truncate", "flip", "delete", "insert", "overwrite"]))
    n = len(data)
    if n == 0:
        return draw(st.binary(max_size=64))
    i = draw(st.integers(0, n - 1))
    if op == "truncate":
        return data[:i]
    if op == "flip":
        bit = draw(st.integers(0, 7))
        return data[:i] + bytes([data[i] ^ (1 << bit)]) + data[i + 1 :]
    if op == "delete":
        k = draw(st.integers(1, 16))
        return data[:i] + data[i + k :]
    if op == "insert":
        return data[:i] + draw(st.binary(min_size=1, max_size=32)) + data[i:]
    k = draw(st.integers(1, 16))
    return data[:i] + draw(st.binary(min_size=k, max_size=k)) + data[i + k :]


@st.composite
def line_mutation(draw, text: str, name_pattern: str, keywords: list[str]) -> str:
    """Record-level edits of a line-oriented text format."""
    lines = text.split("\n")
    op = draw(st.sampled_from(["delete", "duplicate", "swap", "swap_similar", "swap_similar", "move", "ref", "number",
                               "nudge", "keyword", "garbage", "char"]))
    if not lines:
        return text
    i = draw(st.integers(0, len(lines) - 1))
    if op == "delete":
        del lines[i]
    elif op == "duplicate":
        lines.insert(draw(st.integers(0, len(lines))), lines[i])
    elif op == "swap":
        j = draw(st.integers(0, len(lines) - 1))
        lines[i], lines[j] = lines[j], lines[i]
    elif op == "swap_similar":  # reorder two records of one kind: often still a valid file
        head = re.match(r"\s*([A-Za-z#_]+)", lines[i])
        if head:
            similar = [j for j, ln in enumerate(lines) if re.match(r"\s*" + re.escape(head.group(1)) + r"\d", ln)]
            if similar:
                j = draw(st.sampled_from(similar))
                lines[i], lines[j] = lines[j], lines[i]
    elif op == "move":
        line = lines.pop(i)
        lines.insert(draw(st.integers(0, len(lines))), line)
    elif op == "ref":
        names = sorted(set(re.findall(name_pattern, text)))
        found = list(re.finditer(name_pattern, text))
        if found:
            m = found[draw(st.integers(0, len(found) - 1))]
            prefix = re.match(r"[^\d]*", m.group(0)).group(0)
            new = draw(st.one_of(
                st.sampled_from(names),
                st.integers(0, 2 * len(names) + 3).map(lambda k: f"{prefix}{k}"),
            ))
            return text[: m.start()] + new + text[m.end() :]
    elif op == "number":
        found = list(re.finditer(r"(?<![A-Za-z_\d#])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?", text))
        if found:
            m = found[draw(st.integers(0, len(found) - 1))]
            new = draw(st.one_of(
                st.sampled_from(_WEIRD_NUMBERS),
                st.floats(allow_nan=False, allow_infinity=False).map(repr),
                st.floats(min_value=-1e3, max_value=1e3).map(lambda x: f"{x:.6g}"),
            ))
            return text[: m.start()] + new + text[m.end() :]
    elif op == "nudge":  # a number moved by a little: still valid, or just over a tolerance
        found = list(re.finditer(r"(?<![A-Za-z_\d#])[-+]?(?:\d+\.\d*|\d+)(?:[eE][-+]?\d+)?(?![\d#])", text))
        if found:
            m = found[draw(st.integers(0, len(found) - 1))]
            try:
                x = float(m.group(0).rstrip("."))
            except ValueError:
                return text
            x += draw(st.sampled_from([1e-12, -1e-9, 1e-6, 5e-4, 0.02, -1.0, 10.0]))
            return text[: m.start()] + repr(x) + text[m.end() :]
    elif op == "keyword":
        found = [m for k in keywords for m in re.finditer(re.escape(k), text)]
        if found:
            m = found[draw(st.integers(0, len(found) - 1))]
            new = draw(st.one_of(st.sampled_from(keywords), st.text(max_size=8)))
            return text[: m.start()] + new + text[m.end() :]
    elif op == "garbage":
        lines.insert(i, draw(st.text(max_size=40)))
    else:  # delete or insert one structural character
        line = lines[i]
        if line:
            j = draw(st.integers(0, len(line) - 1))
            lines[i] = line[:j] + draw(st.sampled_from(["", ";", ",", ".", "(", ")", "'", "=", "\\", "/"])) + line[j + 1 :]
    return "\n".join(lines)


@st.composite
def mutated_text(draw, seeds: list[bytes], name_pattern: str, keywords: list[str], max_edits: int = 4):
    """(seed index, mutated bytes): 1 … max_edits record or byte edits of a seed."""
    k = draw(st.integers(0, len(seeds) - 1))
    data = seeds[k]
    for _ in range(draw(st.sampled_from([1, 1, 1, 2, 2, 3, 4][: max(1, 3 + max_edits)])) if max_edits > 1 else 1):
        if draw(st.integers(0, 5)) == 0:
            data = draw(byte_mutation(data))
        else:
            data = _bytes(draw(line_mutation(_surrogate(data), name_pattern, keywords)))
    return k, data


# ========================================================================== flat files

_FLAT_KEYWORDS = ["PLANE", "CYLINDER", "CIRCLE", "LINE", "OUT", "IN", "+", "-", "/FACES", "/END_FACES", "/LOOPS",
                  "/EDGES", "/SURFACES", "/POINTS", "/CURVES", "/HEADER", "/END_MODEL", "PART_NAME", "=", "'"]
_FLAT_NAMES = r"\b(?:loop|[fesSCPv])\d+\b"

_BOSS = round_bar(12, 30)

_L = [(0, 0), (40, 0), (40, 10), (12, 10), (12, 25), (0, 25)]
#: (text, units) — the cube in inches (as the AMRF's parts), the rest in mm for the test devices
FLAT_SEEDS = [
    (CUBE_TEXT, "in"),
    (flat_box(30, 20, 25, name="box"), "mm"),
    (flat_prism(_L, 20, holes=[(6, 5, 2.5)], name="l-hole"), "mm"),
    (flat_prism([(0, 0), (50, 0), (50, 20), (0, 20)], 28, holes=[(25, 10, 5), (8, 10, 2)], name="plate"), "mm"),
    (_BOSS, "mm"),
]
_FLAT_BYTES = [_bytes(t) for t, _ in FLAT_SEEDS]
_REST = st.sampled_from([None, "auto", "f1", "f2", "-z", "S1", "s1", "e1", "0,0,-1"])


def _plan_flat(path: Path, units: str, devices, rest_on, scoring="default"):
    from gripselect import plan
    from gripselect.readers import read_part

    part = read_part(path, units=units)
    assert isinstance(part, Part)
    if rest_on is False:
        return part
    g, v = devices
    return plan(part, gripper=g, vise=v, rest_on=rest_on, scoring=scoring)


@settings_for(300, 1.0)
@given(case=mutated_text(_FLAT_BYTES, _FLAT_NAMES, _FLAT_KEYWORDS),
       rest_on=st.one_of(st.just(False), _REST), scoring=st.sampled_from(["default", "seed"]))
def test_fuzz_flat_file(tmp_path_factory, devices, case, rest_on, scoring):
    k, data = case
    path = _write(tmp_path_factory, "part.flat", data)
    check_outcome("flat", path, lambda: _plan_flat(path, FLAT_SEEDS[k][1], devices, rest_on, scoring))


@settings_for(100, 0.5)
@given(data=st.one_of(st.binary(max_size=400), st.text(max_size=400).map(_bytes)))
def test_fuzz_flat_garbage(tmp_path_factory, devices, data):
    """Not a flat file at all: random bytes and text."""
    path = _write(tmp_path_factory, "junk.flat", data)
    check_outcome("flat-garbage", path, lambda: _plan_flat(path, "mm", devices, "auto"))


# ======================================================================= CAD (OCCT in a worker)


def _occt_seeds(tmp_path_factory) -> dict[str, list[bytes]]:
    """STEP / IGES / BREP seeds written by OCCT: a box, an L with a hole (inches), a shaft,
    a box with a product name, face names and colours (XCAF); plus the two smallest files
    of the shared corpus when it is there."""
    pytest.importorskip("OCP")
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeFace, BRepBuilderAPI_MakePolygon
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox, BRepPrimAPI_MakeCylinder, BRepPrimAPI_MakePrism
    from OCP.BRepTools import BRepTools
    from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt, gp_Vec
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.IGESControl import IGESControl_Writer
    from OCP.Interface import Interface_Static
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer

    from gripselect.readers import step as step_reader

    d = tmp_path_factory.mktemp("occt-seeds")
    box = BRepPrimAPI_MakeBox(gp_Pnt(0, 0, 0), 30, 20, 10).Shape()
    poly = BRepBuilderAPI_MakePolygon()
    for x, z in _L:
        poly.Add(gp_Pnt(float(x), 0.0, float(z)))
    poly.Close()
    ell = BRepPrimAPI_MakePrism(BRepBuilderAPI_MakeFace(poly.Wire()).Face(), gp_Vec(0, 20, 0)).Shape()
    hole = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(25, 10, -1), gp_Dir(0, 0, 1)), 3, 20).Shape()
    ell = BRepAlgoAPI_Cut(ell, hole).Shape()
    shaft = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(0, 0, 0), gp_Dir(0, 0, 1)), 8, 30).Shape()

    def step(shape, unit):
        Interface_Static.SetCVal_s("write.step.unit", unit)
        try:
            with step_reader._captured_messages():
                w = STEPControl_Writer()
                w.Transfer(shape, STEPControl_AsIs)
                p = d / f"s{len(list(d.iterdir()))}.step"
                assert w.Write(str(p)) == IFSelect_RetDone
        finally:
            Interface_Static.SetCVal_s("write.step.unit", "MM")
        return p.read_bytes()

    def iges(shape):
        p = d / f"i{len(list(d.iterdir()))}.igs"
        with step_reader._captured_messages():
            w = IGESControl_Writer("MM", 1)
            w.AddShape(shape)
            w.ComputeModel()
            assert w.Write(str(p))
        return p.read_bytes()

    def brep(shape):
        p = d / f"b{len(list(d.iterdir()))}.brep"
        assert BRepTools.Write_s(shape, str(p))
        return p.read_bytes()

    from test_step_colors import BLOCK_FACES, write_colored_step

    colored = write_colored_step(BRepPrimAPI_MakeBox(40.0, 30.0, 20.0).Shape(), d / "colored.step",
                                 product="Clamp block", color="#d02711", faces=BLOCK_FACES).read_bytes()
    seeds = {"step": [step(box, "MM"), step(ell, "IN"), step(shaft, "MM"), colored], "iges": [iges(box)],
             "brep": [brep(ell)]}
    for name in ("nist_ftc_11_asme1_rb.stp", "io1-ug-214.stp"):
        if (SHARED_PARTS / name).is_file():
            seeds["step"].append((SHARED_PARTS / name).read_bytes())
    return seeds


@pytest.fixture(scope="module")
def occt_seeds(tmp_path_factory):
    return _occt_seeds(tmp_path_factory)


@pytest.fixture(scope="module")
def worker():
    w = Worker()
    yield w
    w.stop()


_STEP_KEYWORDS = ["CARTESIAN_POINT", "DIRECTION", "AXIS2_PLACEMENT_3D", "PLANE", "CYLINDRICAL_SURFACE", "EDGE_CURVE",
                  "ORIENTED_EDGE", "EDGE_LOOP", "FACE_BOUND", "FACE_OUTER_BOUND", "ADVANCED_FACE", "CLOSED_SHELL",
                  "MANIFOLD_SOLID_BREP", "VERTEX_POINT", "LINE", "VECTOR", "CIRCLE", ".T.", ".F.", ".MILLI.", ".INCH.",
                  "ENDSEC", "DATA", "HEADER", "END-ISO-10303-21", "$", "*", "''",
                  # the names and colours XCAF reads
                  "COLOUR_RGB", "STYLED_ITEM", "OVER_RIDING_STYLED_ITEM", "SURFACE_STYLE_USAGE",
                  "FILL_AREA_STYLE_COLOUR", "PRESENTATION_STYLE_ASSIGNMENT", "PRODUCT", "'keep-free'"]
_STEP_NAMES = r"#\d+"
_IGES_KEYWORDS = ["S", "G", "D", "P", "T", ",", ";", "H"]
_BREP_KEYWORDS = ["Ve", "Ed", "Wi", "Fa", "Sh", "So", "Co", "TShapes", "Curves", "Surfaces", "Locations", "+", "-"]
_TRIVIAL = r"(?!x)x"  # matches nothing


def _cad_case(seeds, fmt):
    if fmt == "step":
        return mutated_text(seeds, _STEP_NAMES, _STEP_KEYWORDS, max_edits=3)
    if fmt == "iges":
        return mutated_text(seeds, _TRIVIAL, _IGES_KEYWORDS, max_edits=2)
    return mutated_text(seeds, r"\b\d+\b", _BREP_KEYWORDS, max_edits=2)


_CAD_SUFFIX = {"step": ".step", "iges": ".igs", "brep": ".brep"}


@pytest.mark.parametrize("fmt,ci", [("step", 20), ("iges", 6), ("brep", 6)])
def test_fuzz_cad(tmp_path_factory, occt_seeds, worker, fmt, ci):
    """STEP / IGES / BREP mutants, each read (and, when it reads, planned) in the worker."""
    seeds = occt_seeds[fmt]

    @settings_for(ci, 0.1 if fmt == "step" else 0.03)
    @given(case=_cad_case(seeds, fmt), plan=st.booleans(), rest_on=st.sampled_from([None, "auto", "-z"]))
    def run(case, plan, rest_on):
        _, data = case
        path = _write(tmp_path_factory, "part" + _CAD_SUFFIX[fmt], data)
        out = worker.run(path, plan=plan, gripper=str(GRIPPER_FILE), vise=str(VISE_FILE), rest_on=rest_on)
        check_worker_outcome(fmt, path, out)

    run()


# ================================================================================== meshes


def _mesh_seeds():
    import trimesh

    out = [
        trimesh.creation.box(extents=(30, 20, 10)),
        trimesh.creation.cylinder(radius=8, height=30, sections=24),
        trimesh.creation.annulus(r_min=4, r_max=10, height=6, sections=24),
        trimesh.creation.icosphere(subdivisions=1, radius=10),
    ]
    return [(np.asarray(m.vertices, dtype=float), np.asarray(m.faces, dtype=np.int64)) for m in out]


MESH_SEEDS = _mesh_seeds()
_BAD_COORDS = [math.nan, math.inf, -math.inf, 1e300, -1e300, 1e38, 3.5e38, 1e-300, 0.0]


@st.composite
def mesh_mutation(draw, V: np.ndarray, F: np.ndarray):
    """One geometric or topological defect."""
    V, F = V.copy(), F.copy()
    op = draw(st.sampled_from(["bad_coord", "collapse", "zero_area", "duplicate", "delete", "fin", "flip", "bad_index",
                               "flatten", "one_point", "jitter", "second_body", "sliver", "empty", "shuffle"]))
    nv, nf = len(V), len(F)
    if op == "empty" or nf == 0:
        return V[:0], F[:0]
    i = draw(st.integers(0, max(nv - 1, 0)))
    t = draw(st.integers(0, nf - 1))
    if op in ("zero_area", "fin", "sliver") and not (F.min() >= 0 and F.max() < nv):
        op = "duplicate"  # an earlier bad index: these need real vertices
    if op == "bad_coord" and nv:
        V[i, draw(st.integers(0, 2))] = draw(st.sampled_from(_BAD_COORDS))
    elif op == "collapse":  # a repeated vertex
        F[t, 2] = F[t, 1]
    elif op == "zero_area" and nv:  # a vertex moved onto its opposite edge
        a, b, c = F[t]
        V[c] = (V[a] + V[b]) / 2
    elif op == "duplicate":
        F = np.vstack([F, F[t : t + draw(st.integers(1, 4))]])
    elif op == "delete":
        k = draw(st.integers(1, max(1, nf // 2)))
        F = np.delete(F, range(t, min(nf, t + k)), axis=0)
    elif op == "fin":  # a third triangle on an edge: non-manifold
        a, b, _ = F[t]
        V = np.vstack([V, V[a] + np.array([0.0, 0.0, 7.0]) + V[b] * 0.1])
        F = np.vstack([F, [[a, b, nv]]])
    elif op == "flip":
        k = draw(st.integers(1, nf))
        F[:k] = F[:k, ::-1]
    elif op == "bad_index":
        F[t, draw(st.integers(0, 2))] = draw(st.sampled_from([-1, nv, nv + 5, 2**31 - 1]))
    elif op == "flatten":
        V[:, draw(st.integers(0, 2))] = 0.0
    elif op == "one_point" and nv:
        V[:] = V[0]
    elif op == "jitter":
        rng = np.random.default_rng(draw(st.integers(0, 2**16)))
        V = V + rng.normal(scale=draw(st.sampled_from([1e-9, 1e-4, 1e-2, 0.5])), size=V.shape)
    elif op == "second_body":
        V2, F2 = MESH_SEEDS[draw(st.integers(0, len(MESH_SEEDS) - 1))]
        shift = draw(st.sampled_from([0.0, 5.0, 100.0]))
        F = np.vstack([F, F2 + nv])
        V = np.vstack([V, V2 + shift])
    elif op == "sliver":  # a T-junction: split an edge's triangle at a point on the edge
        a, b, c = F[t]
        V = np.vstack([V, (V[a] + V[b]) / 2])
        F = np.vstack([np.delete(F, t, axis=0), [[a, nv, c], [nv, b, c]]])
    elif op == "shuffle":
        rng = np.random.default_rng(draw(st.integers(0, 2**16)))
        F = F[rng.permutation(nf)]
    return V, F


@st.composite
def mutated_mesh(draw):
    k = draw(st.integers(0, len(MESH_SEEDS) - 1))
    V, F = MESH_SEEDS[k]
    for _ in range(draw(st.integers(0, 3))):
        V, F = draw(mesh_mutation(V, F))
    fmt = draw(st.sampled_from(sorted(MESH_SUFFIX)))
    data = write_mesh(V, F, fmt)
    if draw(st.integers(0, 3)) == 0:
        data = draw(byte_mutation(data))
    return fmt, data


@settings_for(60, 0.5)
@given(case=mutated_mesh(), rest_on=st.sampled_from([False, None, "auto", "-z", "r1"]))
def test_fuzz_mesh(tmp_path_factory, devices, case, rest_on):
    fmt, data = case
    path = _write(tmp_path_factory, "part" + MESH_SUFFIX[fmt], data)
    check_outcome("mesh", path, lambda: _plan_flat(path, "mm", devices, rest_on))


# ======================================================================= devices and setups


def _flatten(d: dict, prefix=()) -> list[tuple]:
    out = []
    for k, v in d.items():
        if isinstance(v, dict):
            out += _flatten(v, prefix + (k,))
        else:
            out.append(prefix + (k,))
    return out


_QUANTITY_NUMBERS = ["-5", "-0", "0", "nan", "inf", "1e400", "1e308", "1e-300", "5", "+3.5", ".5", "5.", "1e3", "-1e308",
                     "85", "0.001", "99999999"]
_UNITS = ["mm", "in", "m", "um", "N", "kN", "kg", "g", "lb", "deg", "rad", "mm/s", "kg/m3", "m/s2", "g0", "parsec", "",
          "MM", "mm mm"]
_EXTREME = ["0", "1e-9", "0.001", "0.3", "1", "3", "50", "84.9999", "85", "1000", "1e6", "1e9", "1e12", "-1", "-1e-9"]
_ODD = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.text(max_size=12),
    st.lists(st.one_of(st.integers(-5, 5), st.text(max_size=4)), max_size=3),
    st.dictionaries(st.text(min_size=1, max_size=4), st.integers(), max_size=2),
    st.builds(lambda n, u: f"{n} {u}".strip(), st.sampled_from(_QUANTITY_NUMBERS), st.sampled_from(_UNITS)),
)


@st.composite
def mutated_doc(draw, base: dict, extra_keys: list[tuple] = ()):
    """1 … 3 field edits of a TOML document: delete, wrong type / value, unknown key."""
    import copy

    doc = copy.deepcopy(base)
    keys = _flatten(base) + list(extra_keys)
    for _ in range(draw(st.integers(1, 3))):
        key = draw(st.sampled_from(keys))
        op = draw(st.sampled_from(["delete", "set", "set", "extreme", "extreme", "unknown", "table"]))
        node = doc
        for part in key[:-1]:
            if not isinstance(node.get(part), dict):
                node[part] = {}
            node = node[part]
        if op == "delete":
            node.pop(key[-1], None)
        elif op == "set":
            node[key[-1]] = draw(_ODD)
        elif op == "extreme":  # a value of the right kind, but tiny, huge, zero or negative: often still loads
            old = node.get(key[-1])
            number = draw(st.sampled_from(_EXTREME))
            m = re.fullmatch(r"\s*[-+0-9.eE]+\s*(\S+)\s*", old) if isinstance(old, str) else None
            node[key[-1]] = f"{number} {m.group(1)}" if m else (float(number) if isinstance(old, (int, float)) else number)
        elif op == "unknown":
            node[draw(st.text(min_size=1, max_size=6))] = draw(_ODD)
        else:  # a scalar where a table was (or a table where a scalar was)
            if len(key) > 1:
                parent = doc
                for part in key[:-2]:
                    parent = parent[part]
                parent[key[-2]] = draw(_ODD)
            else:
                node[key[-1]] = {"x": 1}
    return doc


_GRIPPER = tomllib.loads(GRIPPER_FILE.read_text())
_VISE = tomllib.loads(VISE_FILE.read_text())
_GRIPPER_EXTRA = [("pad", "min_contact_width"), ("pad", "max_pressure"), ("force", "min"), ("mass",)]


@settings_for(70, 0.5)
@given(which=st.sampled_from(["gripper", "vise"]), data=st.data(),
       rest_on=st.sampled_from([None, "f1", "auto"]), raw=st.integers(0, 5))
def test_fuzz_device_file(tmp_path_factory, which, data, rest_on, raw):
    """A mutated gripper or vise file: loaded; when it loads, a plan is made with it."""
    from gripselect import plan
    from gripselect.devices import load_gripper, load_vise
    from gripselect.readers.flatfile import parse_flat

    base, extra = (_GRIPPER, _GRIPPER_EXTRA) if which == "gripper" else (_VISE, [])
    doc = data.draw(mutated_doc(base, extra))
    text = _bytes(toml_dumps(doc))
    if raw == 0:  # now and then a broken TOML text
        text = data.draw(byte_mutation(text))
    path = _write(tmp_path_factory, f"{which}.toml", text)
    part = parse_flat(FLAT_SEEDS[2][0], units="mm")

    def run():
        if which == "gripper":
            return plan(part, gripper=load_gripper(path), vise=load_vise(VISE_FILE), rest_on=rest_on)
        return plan(part, gripper=load_gripper(GRIPPER_FILE), vise=load_vise(path), rest_on=rest_on)

    check_outcome("device", path, run)


_SETUP = {
    "gripper": str(GRIPPER_FILE),
    "vise": str(VISE_FILE),
    "part": {"rest_on": "f1", "expose": ["S2"], "yaw": "30 deg", "position": ["100 mm", "50 mm"], "material": "steel"},
    "task": {"acceleration": "4.9 m/s2"},
}
_SETUP_EXTRA = [("part", "density"), ("task", "expose")]
_SETUP_VALUES = st.one_of(
    _ODD,
    st.sampled_from(["cdws-gripper", "cdws-vise", "robotiq-2f85", "nope", "", "f99", "S2", "e1", "auto", "all", "-z"]),
    st.lists(st.sampled_from(["S1", "f2", "e3", "loop1", "nope", "", "s1"]), max_size=3),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=2, max_size=4),
)


@settings_for(40, 0.3)
@given(doc=mutated_doc(_SETUP, _SETUP_EXTRA), data=st.data())
def test_fuzz_setup_file(tmp_path_factory, doc, data):
    """A mutated setup file, used to plan the L-bracket."""
    from gripselect import plan

    # setup-specific values too: device names, face names, direction lists
    for _ in range(data.draw(st.integers(0, 2))):
        key = data.draw(st.sampled_from(_flatten(_SETUP) + _SETUP_EXTRA))
        node = doc
        for part in key[:-1]:
            node = node.setdefault(part, {}) if isinstance(node.get(part, {}), dict) else {}
        node[key[-1]] = data.draw(_SETUP_VALUES)
    path = _write(tmp_path_factory, "setup.toml", _bytes(toml_dumps(doc)))
    part_path = _write(tmp_path_factory, "l-hole.flat", _bytes(FLAT_SEEDS[2][0]))
    check_outcome("setup", path, lambda: plan(part_path, setup=path, units="mm"),
                  names=(path, GRIPPER_FILE, VISE_FILE, part_path))


# ====================================================================== regression corpus


def _corpus_files() -> list[Path]:
    if not CORPUS.is_dir():
        return []
    return sorted(p for p in CORPUS.rglob("*") if p.is_file() and p.name != "README.md" and p.suffix != ".json")


@pytest.mark.parametrize("path", _corpus_files(), ids=lambda p: str(p.relative_to(CORPUS)))
def test_regression_corpus(path, tmp_path, devices, worker):
    """Every input that once failed (a crash, a hang, another exception, a message without
    the file) now gives a Part / Plan or a GripselectError naming the file."""
    import json

    from gripselect import plan

    suffix = path.suffix.lower()
    sidecar = path.with_name(path.name + ".json")
    args = json.loads(sidecar.read_text()) if sidecar.exists() else {}
    if suffix in _CAD_SUFFIX.values() or suffix in (".stp", ".iges"):
        out = worker.run(path, plan=True, gripper=str(GRIPPER_FILE), vise=str(VISE_FILE),
                         rest_on=args.get("rest_on", "auto"), kw={"units": args["units"]} if "units" in args else {})
        check_worker_outcome("corpus", path, out)
    elif suffix == ".toml":
        part_path = tmp_path / "l-hole.flat"
        part_path.write_text(FLAT_SEEDS[2][0])
        check_outcome("corpus", path, lambda: plan(part_path, setup=path, units="mm"))
    else:
        check_outcome("corpus", path, lambda: _plan_flat(path, args.get("units", "mm"), devices, args.get("rest_on", "auto")))
