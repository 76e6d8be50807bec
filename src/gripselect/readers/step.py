"""Reader for exact CAD files — STEP (AP203/214/242), IGES and OCCT BREP — through OCP.

:func:`read_cad` turns the file into a :class:`~gripselect.part.Part` in millimetres:

1. **Read and transfer** with ``STEPCAFControl_Reader`` (XCAF: names and colours,
   see :mod:`gripselect.readers.stepmeta`) / ``IGESControl_Reader`` /
   ``BRepTools.Read_s``.  OCCT crashes (SIGSEGV) or hangs on some bad files, so:

   - the file is sniffed first (:mod:`gripselect.readers.sniff`: empty, binary, wrong
     header; IGES: every record's section letter and the terminate record's counts;
     BREP: the TShapes count, the root shape line and that every token is a number or
     a BREP keyword), which catches truncated and garbled files before OCCT sees them;
   - a STEP file whose ``ReadFile`` fails is never transferred (``TransferRoots`` after
     a failed ``ReadFile`` crashes the process);
   - a STEP file is first scanned as text (:func:`_early_scan`): its faces counted in
     the entity table against ``max_faces``, its length units checked and a repeated
     entity name refused, before OCCT's parser (which reads memory it never set, and
     can loop forever, on a file that repeats a name) and its transfer (which alone
     takes minutes on some hostile files);
   - every file is then read entirely in a forked child (:mod:`gripselect.isolation`),
     whose Part comes back pickled, under a parse deadline and a whole-read deadline:
     IGES and BREP parsers build damaged shapes from damaged bytes without any warning
     (and BRepCheck, ShapeFix or the mesher then crash or hang on them),
     ``TransferRoots`` can crash on a STEP file whose ``ReadFile`` reported errors or
     take minutes on a valid one, and OCCT's STEP parser may still loop in ways not
     known yet (it has on a repeated entity name).  A crash or a deadline there is a
     ReadError here, naming the errors the parser reported if it did;
   - where there is no fork, a file is read in this process unless its ``ReadFile``
     reports errors (syntax errors, unresolved references) or its parsed model fails
     OCCT's check on a geometric or topological entity (a reference to an entity of
     the wrong type, which ``ReadFile`` does not report): such a file is read in a
     fresh interpreter (≈ 2 s more).

   OCCT exceptions become ReadErrors.  OCCT's console messages are captured (never
   printed on stdout, where they would mix with gripselect's JSON) and quoted in the
   error when reading fails.
2. **Units.**  OCCT converts STEP and IGES coordinates to mm; ``Part.units`` records the
   unit the file declares (``mm``, ``in``, …).  BREP files have no unit: ``mm``.  An
   explicit ``units`` overrides the declaration (for files that declare it wrongly): the
   shape is scaled by (mm per given unit) / (mm per declared unit) and a warning says so.
3. **One solid.**  Several solids (an assembly) need ``solid=N`` (1-based); without it the
   error lists every solid with its volume and bounding-box size.  Faces and shells
   outside any solid (stray faces) are ignored with a warning.  Closed shells with no
   solid (a surface model, or loose IGES faces sewn together) are made into a solid with
   a warning; open shells are an error.
4. **Check and repair.**  ``BRepCheck_Analyzer``; an invalid solid goes through
   ``ShapeFix_Shape`` (warned).  A solid with free edges, or with no positive volume, is
   an error.  A negative volume (an inside-out solid) is reversed (warned).
5. **Faces** ``f1…fn`` in the order of ``TopExp.MapShapes_s(solid, TopAbs_FACE)`` (a
   deterministic topological exploration; the shape XCAF transfers is the one
   ``STEPControl_Reader`` makes, so the order is the same), each with the file's face
   name and colour (``Face.cad_name``, ``Face.color``: its own colour, else its
   solid's) and with its surface type
   (``BRepAdaptor_Surface.GetType()``: plane, cylinder, cone, sphere, torus, bspline,
   bezier, revolution, extrusion, offset, other) and loops (outer wire first, then the
   inner wires) as (k, 3) mm polylines.  Planes get their outward normal and offset,
   cylinders their axis, origin, radius and ``convex`` (the oriented surface normal at a
   point of the face against the radial direction).  Free-form surfaces (B-spline,
   Bézier, revolution, extrusion, offset) that are a plane or a cylinder within
   ``Tolerances.linear_mm`` are recognised (``ShapeAnalysis_CanonicalRecognition``) and
   get kind plane/cylinder while ``surface_type`` keeps the true type.  Exact area and
   area centroid per face (``BRepGProp.SurfaceProperties_s``); exact volume, centroid and
   inertia about the centroid (``BRepGProp.VolumeProperties_s``), both with the adaptive
   integration (relative accuracy ``GPROP_EPS``), not the fixed Gauss rule, which is
   off by about 1 % on B-spline faces.
6. **Mesh** by ``BRepMesh_IncrementalMesh`` with

   - linear deflection ``max(LINEAR_DEFLECTION_MIN_MM, LINEAR_DEFLECTION_REL × d)``,
     ``d`` the diagonal of the box with the part's volume and inertia,
     ``sqrt(6 trace(I) / V)`` (a box's own diagonal; unlike the bounding box's, the
     same in any frame, so a turned part is meshed the same): 0.05 % of the part's
     size (0.05 mm for a 100 mm diagonal) and never below 0.01 mm (the default linear
     tolerance; finer buys nothing);
   - angular deflection ``ANGULAR_DEFLECTION_RAD`` = 0.25 rad (≈ 14°): at least 26
     segments per full circle, so a hole's polygon has at most ≈ 1 % less area than
     the circle (overlap areas of planar contacts are computed from these polygons)
     and a pad-size arc deviates from its chord by < 0.8 % of its radius.

   Together they keep the NIST parts at ≤ 5·10⁴ triangles meshed in < 1 s (CTC-02:
   49 016 triangles, 0.8 s; 0.02 % and 0.15 rad would double both), while the mesh (used
   for ray casts, collisions and display) stays within 0.05 % of the part size of the
   exact surface (its volume within 0.3 % of the exact one on every corpus part); mass
   properties do not depend on it (they are exact).  Each face's triangulation is moved
   out of its local frame, reversed faces get their triangles flipped, and nodes are
   merged across faces through the shared edges' discretisation
   (``PolygonOnTriangulation``), so the mesh is closed; a mesh that is not watertight,
   a non-manifold solid, or a mesh volume more than ``MESH_VOLUME_TOL_REL`` off the
   exact one is reported in a warning; more than ``MESH_VOLUME_ERROR_REL`` (25 %) off,
   or inside out, is a ReadError (the collision checks and stable poses use the mesh).
7. **Tessellated-only files** (AP242 faces with a triangulation and no surface) go to
   :func:`gripselect.readers.mesh.part_from_mesh`, which segments the triangles into
   planar and cylindrical regions ``r1…rn``.

Entities: faces ``f1…`` (themselves), edges ``e1…`` (``MapShapes_s`` order over the
solid; each maps to the faces it bounds), vertices ``v1…`` (the faces meeting there) and
shells ``s1…`` (their faces), and each face colour ``#rrggbb`` (the faces of that
colour: ``--expose-color``).  Counts: solids (in the file), and the chosen solid's
shells, faces, loops (wires), edges and vertices.  The part is named after its STEP
product (the file's one product, or the product holding the chosen solid), else after
the file (``bracket``; ``assembly#2`` for solid 2 of several).  ``meta``: ``timings`` (seconds
for ``read`` — read, transfer, choose, check — and ``faces`` — face analysis and
meshing), ``declared_units``, ``solid`` and ``solids``, ``deflection`` (``linear_mm``,
``angular_rad``), ``triangles``, ``mesh_volume``, ``watertight``, ``file_name`` (the
file's stem) and ``color`` (the solid's colour, or None).
"""

from __future__ import annotations

import math
import re
import os
import tempfile
import threading
import time
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import numpy as np

from OCP.Bnd import Bnd_Box
from OCP.BRep import BRep_Builder, BRep_Tool
from OCP.BRepAdaptor import BRepAdaptor_Curve, BRepAdaptor_Surface
from OCP.BRepBndLib import BRepBndLib
from OCP.BRepBuilderAPI import BRepBuilderAPI_Sewing, BRepBuilderAPI_Transform
from OCP.BRepCheck import BRepCheck_Analyzer
from OCP.BRepGProp import BRepGProp
from OCP.BRepMesh import BRepMesh_IncrementalMesh
from OCP.BRepTools import BRepTools, BRepTools_WireExplorer
from OCP.collections import (
    IndexedMap_TopoDS_Shape_TopTools_ShapeMapHasher as _IndexedMap,
    Sequence_TCollection_AsciiString as _AsciiSequence,
)
from OCP.GCPnts import GCPnts_QuasiUniformDeflection
from OCP.GeomAbs import GeomAbs_SurfaceType
from OCP.GProp import GProp_GProps
from OCP.gp import gp_Cylinder, gp_Pln, gp_Pnt, gp_Trsf, gp_Vec
from OCP.IFSelect import IFSelect_RetDone
from OCP.IGESControl import IGESControl_Reader
from OCP.Message import Message, Message_Gravity, Message_PrinterOStream
from OCP.ShapeAnalysis import ShapeAnalysis_CanonicalRecognition
from OCP.ShapeFix import ShapeFix_Shape, ShapeFix_Solid
from OCP.TopAbs import (
    TopAbs_EDGE,
    TopAbs_FACE,
    TopAbs_REVERSED,
    TopAbs_SHELL,
    TopAbs_SOLID,
    TopAbs_VERTEX,
    TopAbs_WIRE,
)
from OCP.TopExp import TopExp, TopExp_Explorer
from OCP.TopLoc import TopLoc_Location
from OCP.TopoDS import TopoDS, TopoDS_Shape

from ..errors import LimitError, ReadError
from ..geometry import readonly, unit
from ..part import Face, MassProperties, Part, make_part, plane_face
from ..tolerances import DEFAULT_TOLERANCES, Tolerances
from .sniff import FORMAT_LABEL as _FORMAT_LABEL, sniff_cad

__all__ = [
    "read_cad",
    "CAD_FORMATS",
    "UNIT_MM",
    "LINEAR_DEFLECTION_REL",
    "LINEAR_DEFLECTION_MIN_MM",
    "ANGULAR_DEFLECTION_RAD",
    "GPROP_EPS",
    "MESH_VOLUME_TOL_REL",
    "SURFACE_TYPES",
]

CAD_FORMATS = ("step", "iges", "brep")

#: mesh linear deflection, as a fraction of the bounding-box diagonal …
LINEAR_DEFLECTION_REL = 5e-4
#: … and never below this, mm
LINEAR_DEFLECTION_MIN_MM = 0.01
#: mesh angular deflection, radians (≥ 26 segments per full circle)
ANGULAR_DEFLECTION_RAD = 0.25
#: the mesh's volume may differ from the exact one by this fraction before a warning says
#: the B-rep looks inconsistent (the NIST parts agree within 0.3 %)
MESH_VOLUME_TOL_REL = 0.02
#: … and a mesh this far off (or inside out) is a ReadError: the mesh is what the
#: collision, access and stable-pose checks use, so a plan on it would be wrong
MESH_VOLUME_ERROR_REL = 0.25
#: relative accuracy asked of BRepGProp's adaptive integration (areas, volume, inertia).
#: Its default fixed Gauss rule is off by 0.9 % on a NURBS cylinder's volume and by
#: 1.3 % on the M6 screw's; the adaptive rule costs ≈ 0.3 s more on the largest NIST part.
GPROP_EPS = 1e-7

#: millimetres per unit, by gripselect's short unit name
UNIT_MM = {
    "mm": 1.0,
    "cm": 10.0,
    "m": 1000.0,
    "km": 1.0e6,
    "um": 1.0e-3,
    "in": 25.4,
    "ft": 304.8,
    "yd": 914.4,
    "mil": 0.0254,
}
#: unit names as files and users spell them → short name
_UNIT_ALIASES = {
    "mm": "mm", "millimetre": "mm", "millimeter": "mm", "millimetres": "mm", "millimeters": "mm",
    "cm": "cm", "centimetre": "cm", "centimeter": "cm",
    "m": "m", "metre": "m", "meter": "m", "metres": "m", "meters": "m",
    "km": "km", "kilometre": "km", "kilometer": "km",
    "um": "um", "µm": "um", "micron": "um", "microns": "um", "micrometre": "um", "micrometer": "um",
    "in": "in", "inch": "in", "inches": "in",
    "ft": "ft", "foot": "ft", "feet": "ft",
    "yd": "yd", "yard": "yd",
    "mil": "mil", "mils": "mil", "thou": "mil",
}

#: GeomAbs surface type → gripselect's surface-type name
SURFACE_TYPES = {
    GeomAbs_SurfaceType.GeomAbs_Plane: "plane",
    GeomAbs_SurfaceType.GeomAbs_Cylinder: "cylinder",
    GeomAbs_SurfaceType.GeomAbs_Cone: "cone",
    GeomAbs_SurfaceType.GeomAbs_Sphere: "sphere",
    GeomAbs_SurfaceType.GeomAbs_Torus: "torus",
    GeomAbs_SurfaceType.GeomAbs_BSplineSurface: "bspline",
    GeomAbs_SurfaceType.GeomAbs_BezierSurface: "bezier",
    GeomAbs_SurfaceType.GeomAbs_SurfaceOfRevolution: "revolution",
    GeomAbs_SurfaceType.GeomAbs_SurfaceOfExtrusion: "extrusion",
    GeomAbs_SurfaceType.GeomAbs_OffsetSurface: "offset",
    GeomAbs_SurfaceType.GeomAbs_OtherSurface: "other",
}
#: surface types that may in fact be a plane or a cylinder
_RECOGNISABLE = ("bspline", "bezier", "revolution", "extrusion", "offset")

#: set in the child process that reads a file in isolation (see _in_child)
_IN_CHILD = False
#: in that child: the errors OCCT's parser found in the file (see _suspect)
_CHILD_SUSPECT: list[str] = []
#: seconds OCCT's IGES or BREP parser may take in the forked child, plus this many per MiB
#: of file: it loops forever on some damaged files (a BREP vertex missing a line)
PARSE_TIMEOUT_S = 10.0
PARSE_TIMEOUT_S_PER_MB = 2.0
#: seconds a child process may take to read a suspect file
ISOLATED_TIMEOUT_S = 600.0
#: seconds the forked read of an IGES, BREP or suspect STEP file may take (see _in_child)
FORKED_TIMEOUT_S = 600.0


class _NeedsIsolation(Exception):
    """ReadFile reported errors: OCCT's transfer may crash on the file; read it in a child."""

    def __init__(self, errors: list[str]):
        super().__init__("; ".join(errors))
        self.errors = errors


_MESSAGE_LOCK = threading.RLock()
#: at most this many solids are listed in the "which solid?" error
_LIST_SOLIDS = 40


# -- public entry ----------------------------------------------------------------------------------


_FACE_ENTITIES = (b"ADVANCED_FACE(", b"FACE_SURFACE(")
_SOLID_ENTITIES = (b"MANIFOLD_SOLID_BREP(", b"BREP_WITH_VOIDS(")


_UNIT_FACTOR = re.compile(rb"LENGTH_MEASURE_WITH_UNIT\(LENGTH_MEASURE\(([^)]*)\)")
#: bytes of the file the early scan reads at a time
_SCAN_CHUNK = 8 << 20
#: an entity instance's definition in the text with no white space: ``;#41=``
_DEFINITION = re.compile(rb";#0*(\d+)=")
#: in the file as it is: a definition ``#41 =``, or the start of a string or a comment
_TOKEN = re.compile(rb"#(\d+)\s*=|'|/\*")
#: the plausible range of a length unit's conversion factor (1e-6: a micrometre in mm … 1e6: a km in mm)
UNIT_FACTOR_RANGE = (1e-6, 1e6)


def _early_scan(p: Path, src: str, max_faces: int | None) -> list[str]:
    """Checks of the STEP text before OCCT's parser and transfer; the transfer alone can
    take minutes on a hostile file (5,006 faces sharing one bound: over 200 s):

    - ``--max-faces`` on the faces counted in the entity table, for a file with at most
      one solid (with several, the chosen one may be under the limit; those are
      counted after the transfer);
    - every length unit defined by conversion must have a positive, plausible factor: a
      negative one mirrors the part, zero or 1e-12 collapses it, 1e12 blows it up;
    - no entity instance name (``#41``) is defined twice (see :func:`_defined_twice`).
      OCCT's parser numbers the entities in a second pass when a name repeats, and that
      pass reads memory it never set: it looped forever in a process whose freed memory
      held -1s (measured).  A file without ``&SCOPE`` that repeats a name breaks ISO
      10303-21 and is an error here; one with ``&SCOPE`` may repeat names legally, and
      the returned reason asks that it be read in isolation (under a deadline).

    Returns the reasons to read the file in an isolated child (empty for most files)."""
    from ..limits import check_count

    faces = solids = 0
    tail = b""  # the last bytes of the chunk before, upper case with no white space
    names: list[bytes] = []  # every ``#n=`` after a ``;``
    carry = b""  # the text after the last ``;`` so far (a name cut at the chunk edge)
    scope = False
    try:
        with p.open("rb") as fh:
            while True:
                chunk = fh.read(_SCAN_CHUNK)
                if not chunk:
                    break
                flat = chunk.upper()
                for space in (b" ", b"\r", b"\n", b"\t"):
                    flat = flat.replace(space, b"")
                joined = carry + flat
                cut = joined.rfind(b";")
                if cut >= 0:
                    names += _DEFINITION.findall(joined, 0, cut)
                    carry = joined[cut:cut + 64]  # a name starts right after a ``;``
                scope = scope or b"&SCOPE" in joined
                block = tail + flat
                for m in _UNIT_FACTOR.finditer(block):
                    text = m.group(1).decode("latin-1")
                    try:
                        factor = float(text)
                    except ValueError:
                        factor = math.nan
                    lo, hi = UNIT_FACTOR_RANGE
                    if not (math.isfinite(factor) and lo <= factor <= hi):
                        raise ReadError(f"the file defines a length unit as {text} times another unit; a length unit "
                                        f"must be a positive factor between {lo:g} and {hi:g} (a negative one would "
                                        "mirror the part, zero would collapse it)", path=src)
                faces += sum(block.count(k) for k in _FACE_ENTITIES)
                solids += sum(block.count(k) for k in _SOLID_ENTITIES)
                tail = flat[-64:]
                # an entity name cut at the chunk edge is counted in the next block; one whole
                # in the tail is counted twice: subtract those
                faces -= sum(tail.count(k) for k in _FACE_ENTITIES)
                solids -= sum(tail.count(k) for k in _SOLID_ENTITIES)
    except OSError as exc:
        raise ReadError(f"cannot read the file ({exc.strerror or exc})", path=src) from None
    names += _DEFINITION.findall(carry)
    if solids <= 1 and max_faces:
        check_count(src, "max_faces", faces, max_faces, "counted in the file's entity table, before OCCT reads it")
    if not scope and len(set(names)) == len(names):
        return []
    # exact: strings and comments may hold ``;#n=``, and a scope's first name follows ``&SCOPE``
    twice = _defined_twice(p)
    if not twice:
        return []
    name, (first, second) = twice
    if scope:
        return [f"entity #{name} is defined on lines {first} and {second} (in a file with &SCOPE)"]
    raise ReadError(f"entity #{name} is defined twice, on lines {first} and {second}; an entity instance name "
                    "must be unique in a STEP file (ISO 10303-21): is the file damaged?", path=src, line=second)


def _defined_twice(p: Path) -> tuple[int, tuple[int, int]] | None:
    """The first entity instance name the file defines twice, with the lines of both
    definitions; None when every name is unique.

    Exact, unlike the scan it confirms: names inside strings and comments are skipped
    (an unclosed string or comment runs to the end of the file).  Linear in the file's
    length; run only when that scan found a repeated name (the file is mapped, not read)."""
    import mmap

    with p.open("rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
        seen: dict[int, int] = {}
        at = 0
        while m := _TOKEN.search(mm, at):
            at = m.end()
            if m.group(1) is not None:
                n = int(m.group(1))
                if n in seen:
                    return n, (mm[:seen[n]].count(b"\n") + 1, mm[:m.start()].count(b"\n") + 1)
                seen[n] = m.start()
            elif m.group() == b"'":
                while (at := mm.find(b"'", at)) >= 0 and mm[at + 1:at + 2] == b"'":
                    at += 2  # a quote written twice is a quote in the string
                if at < 0:
                    break
                at += 1
            elif (at := mm.find(b"*/", at)) < 0:
                break
            else:
                at += 2
    return None


def read_cad(
    path: str | Path,
    *,
    fmt: str,
    units: str | None = None,
    solid: int | None = None,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    max_faces: int | None = None,
) -> Part:
    """Read a STEP, IGES or BREP file into a :class:`~gripselect.part.Part` (mm).

    fmt : ``step``, ``iges`` or ``brep``.
    units : override the file's declared length unit (``mm``, ``in``, ``inch``, …): the
        coordinates are taken to be in this unit, whatever the file says.
    solid : which solid (1-based) of a file holding several.
    tolerances : ``linear_mm`` is the recognition tolerance for planes and cylinders
        among free-form surfaces and the sewing tolerance for loose faces.
    max_faces : LimitError when the chosen solid has more faces (checked after the
        transfer, before the faces are analysed and meshed); None: no limit.

    Raises :class:`~gripselect.errors.ReadError` for anything wrong with the file.
    """
    src = str(path)
    p = Path(path)
    if fmt not in CAD_FORMATS:
        raise ReadError(f"unknown CAD format {fmt!r}; expected one of {', '.join(CAD_FORMATS)}", path=src)
    want_unit = None
    if units is not None:
        want_unit = _unit_name(units)
        if want_unit is None:
            raise ReadError(f"unknown units {units!r}; expected one of {', '.join(UNIT_MM)}", path=src)
    if not _IN_CHILD and hasattr(os, "fork"):
        if fmt == "step":
            _early_scan(p, src, max_faces)  # a file it would isolate needs nothing more: all are read in a fork
        sniff_cad(p, fmt, src)  # the structural checks, here: no fork for a plainly bad file
        return _in_child(p, fmt=fmt, units=units, solid=solid, tolerances=tolerances, max_faces=max_faces)
    if fmt == "step" and not _IN_CHILD:
        if isolate := _early_scan(p, src, max_faces):  # no fork here: a fresh interpreter, under a deadline
            return _in_child(p, fmt=fmt, units=units, solid=solid, tolerances=tolerances, max_faces=max_faces,
                             suspect=isolate)
    t0 = time.perf_counter()
    try:
        shape, declared, warnings, occt, labels = _load(p, fmt, src)
    except _NeedsIsolation as need:
        return _in_child(p, fmt=fmt, units=units, solid=solid, tolerances=tolerances, max_faces=max_faces,
                         suspect=need.errors)
    except ReadError:
        raise
    except Exception as exc:
        if not type(exc).__module__.startswith("OCP"):
            raise
        raise ReadError(f"OCCT failed reading the file ({type(exc).__name__}: {exc}); expected {_FORMAT_LABEL[fmt]}", path=src) from None
    if occt:
        warnings.append(f"OCCT reported problems reading the file ({'; '.join(occt[:3])}); entities may be missing")
    try:
        return _build(shape, declared, warnings, occt, p=p, src=src, fmt=fmt, units=units, want_unit=want_unit,
                      solid=solid, tolerances=tolerances, t0=t0, max_faces=max_faces, labels=labels)
    except ReadError as exc:
        if occt and "OCCT:" not in exc.reason:
            raise ReadError(exc.reason + _occt_reason(occt), path=src) from None
        raise
    except Exception as exc:
        if not type(exc).__module__.startswith("OCP"):
            raise
        # an OCCT exception (Standard_Failure and kin) on a malformed shape
        raise ReadError(
            f"OCCT failed on the file's geometry ({type(exc).__name__}: {exc}); expected a valid solid"
            f"{_occt_reason(occt)}",
            path=src,
        ) from None


def _build(shape, declared, warnings, occt, *, p, src, fmt, units, want_unit, solid, tolerances, t0, max_faces=None,
           labels=None) -> Part:
    """Everything after reading: units, the solid, checks, faces, mesh.

    labels : the file's names and colours (STEP through XCAF), or None.
    """

    # units: OCCT already converted the file to mm using its declared unit
    declared_short = _unit_name(declared) if declared else ("mm" if fmt == "brep" else None)
    scale = 1.0
    part_units = declared_short or (declared or "mm")
    if want_unit is not None:
        if declared_short is None:
            raise ReadError(
                f"cannot override the units: the file declares {declared!r}, a unit gripselect does not know "
                f"(it knows {', '.join(UNIT_MM)})",
                path=src,
            )
        scale = UNIT_MM[want_unit] / UNIT_MM[declared_short]
        part_units = want_unit
        if want_unit != declared_short:
            what = "declares no unit (read as mm)" if fmt == "brep" else f"declares {declared}"
            warnings.append(
                f"units overridden: the file {what} but units={units!r} was given, so its coordinates "
                f"were read as {want_unit} (scaled by {scale:g})"
            )

    nsolids, index, chosen = _choose_solid(shape, solid, src, scale, warnings, tolerances)
    tessellated = _tessellated_faces(chosen)
    nfaces = _count(chosen, TopAbs_FACE)
    if max_faces:
        from ..limits import check_count

        check_count(src, "max_faces", nfaces, max_faces, "faces of the solid, before meshing")
    stem = p.stem
    name = stem if nsolids <= 1 else f"{stem}#{index}"
    solid_name = solid_color = None
    face_labels: list[tuple[str | None, str | None]] = []
    face_keys = None
    if labels:
        # the part's name: the file's one product, else the product holding this solid
        solid_name, solid_color = labels.solid(chosen)
        if nsolids == 1 and len(labels.products) == 1:
            solid_name = labels.products[0]
        face_labels = labels.faces(chosen)
        face_keys = _map(chosen, TopAbs_FACE)
        if solid_name:
            name = solid_name
    if tessellated:
        if tessellated < nfaces:
            raise ReadError(
                f"the solid mixes {tessellated} tessellated face(s) (a triangulation, no surface) with "
                f"{nfaces - tessellated} exact face(s); gripselect reads either exact or tessellated geometry",
                path=src,
            )
        return _tessellated_part(
            chosen, name=name, src=src, fmt=fmt, units=part_units, scale=scale, nsolids=nsolids,
            index=index, warnings=warnings, tolerances=tolerances, t0=t0,
        )
    if scale != 1.0:
        chosen = _scaled(chosen, scale)
    chosen, mass, invalid = _check_solid(chosen, src, warnings, tolerances)
    t_read = time.perf_counter() - t0

    t1 = time.perf_counter()
    data = _analyse(chosen, src, warnings, tolerances, mass=mass, invalid=invalid)
    t_faces = time.perf_counter() - t1
    if face_labels:
        data["faces"] = _labelled_faces(data["faces"], chosen, face_keys, face_labels, warnings)
        for color in sorted({f.color for f in data["faces"] if f.color}):
            data["entities"][color] = tuple(f.name for f in data["faces"] if f.color == color)
    tri = data["vertices"][data["triangles"]]
    mesh_volume = float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0)
    if abs(mesh_volume - mass.volume) > MESH_VOLUME_ERROR_REL * mass.volume:
        raise ReadError(
            f"the mesh OCCT makes of the solid encloses {mesh_volume:.6g} mm³ but its exact volume is {mass.volume:.6g} mm³ "
            f"({abs(mesh_volume - mass.volume) / mass.volume:.0%} apart{', inside out' if mesh_volume < 0 else ''}): the B-rep "
            "is inconsistent (edges off their faces, faces missing or reversed) and the collision checks would be wrong; "
            "repair the part in its CAD system",
            path=src,
        )
    if abs(mesh_volume - mass.volume) > MESH_VOLUME_TOL_REL * mass.volume:
        warnings.append(
            f"the mesh encloses {mesh_volume:.6g} mm³ but the exact volume is {mass.volume:.6g} mm³ "
            f"({abs(mesh_volume - mass.volume) / mass.volume:.1%} apart): the B-rep looks inconsistent "
            "(edges off their faces?); check the part"
        )
    counts = {"solids": nsolids, **data["counts"]}
    meta = {
        "timings": {"read": t_read, "faces": t_faces},
        "declared_units": declared or "",
        "solid": index,
        "solids": nsolids,
        "deflection": {"linear_mm": data["linear_deflection"], "angular_rad": ANGULAR_DEFLECTION_RAD},
        "triangles": int(len(data["triangles"])),
        "mesh_volume": mesh_volume,
        "watertight": data["watertight"],
        "file_name": stem,
        "color": solid_color,
    }
    return make_part(
        name=name,
        source=src,
        format=fmt,
        units=part_units,
        counts=counts,
        faces=data["faces"],
        vertices=data["vertices"],
        triangles=data["triangles"],
        triangle_face=data["triangle_face"],
        entities=data["entities"],
        mass=mass,
        warnings=warnings,
        meta=meta,
        tolerances=tolerances,
    )


# -- reading in a child process (gripselect.isolation) -------------------------------------------


def _child_read(path: str, fmt: str, units, solid, tolerances, max_faces) -> tuple:
    """The read, in a child process: ("part", Part), ("error", (reason, path, line)) or
    ("limit", message) — plain data, since not every exception pickles."""
    global _IN_CHILD
    _IN_CHILD = True
    _CHILD_SUSPECT.clear()
    try:
        part = read_cad(path, fmt=fmt, units=units, solid=solid, tolerances=tolerances, max_faces=max_faces)
        if _CHILD_SUSPECT:
            part = replace(part, warnings=(*part.warnings, "read in a separate process because OCCT found errors "
                                                             "in the file (its transfer can crash on such files)"))
        return ("part", part)
    except ReadError as exc:
        return ("error", (exc.reason, exc.path, exc.line))
    except LimitError as exc:
        return ("limit", str(exc))


def _in_child(p: Path, *, fmt, units, solid, tolerances, max_faces, suspect: list[str] | None = None) -> Part:
    """Read the file entirely in a child process and return its Part.

    Every CAD file is read this way where there is a fork; elsewhere, a STEP or IGES
    file OCCT's parser found errors in (``suspect`` holds them).  OCCT's IGES and BREP
    parsers build damaged shapes without a word of warning (a curve of an unknown type,
    an edge without its geometry) and the next OCCT call that walks them (BRepCheck,
    ShapeFix, the mesher) crashes (SIGSEGV) or hangs; nothing tells such a file apart
    beforehand.  ``TransferRoots`` can crash on a STEP file whose ``ReadFile`` reported
    errors, takes minutes on some valid ones (5,006 faces sharing one bound), and the
    STEP parser looped forever, in some processes only, on a file that repeats an
    entity name (:func:`_early_scan` now refuses those, or isolates them when the file
    uses ``&SCOPE``): a parse deadline guards against loops not known yet.

    So the read runs in a fork (:func:`gripselect.isolation.run_forked`; where there is
    no fork, a fresh interpreter, ≈ 2 s more) and its Part or ReadError comes back; a
    crash or a hang there becomes a ReadError here: the parser must return within
    PARSE_TIMEOUT_S (+ PARSE_TIMEOUT_S_PER_MB per MiB), the whole read within
    FORKED_TIMEOUT_S (ISOLATED_TIMEOUT_S in a fresh interpreter).  The child notes the
    errors its parser found (:func:`_suspect`), so that a crash after them is reported
    with them.  The forked child meshes on one thread (OCCT's thread pool does not
    survive a fork).
    """
    from .. import isolation

    src = str(p)
    args = dict(path=src, fmt=fmt, units=units, solid=solid, tolerances=tolerances, max_faces=max_faces)
    forked = hasattr(os, "fork")

    def corrupted(exc: isolation.IsolationError) -> str:
        found = list(suspect or []) + [n.partition("\t")[2] for n in exc.notes if n.startswith("occt-error\t")]
        if not found:
            return ""
        return f"the file is corrupted: OCCT found errors in it (OCCT: {'; '.join(list(dict.fromkeys(found))[:3])}) and "

    try:
        if forked:
            if fmt == "step":
                from . import stepmeta  # noqa: F401  (imported here, not in each child)
            parse_s = PARSE_TIMEOUT_S + PARSE_TIMEOUT_S_PER_MB * p.stat().st_size / 2**20
            kind, payload = isolation.run_forked(lambda: _child_read(**args), deadline_s=FORKED_TIMEOUT_S, stage_s=parse_s)
        else:
            kind, payload = isolation.run_in_interpreter("gripselect.readers.step:_child_read", args,
                                                         deadline_s=ISOLATED_TIMEOUT_S)
    except isolation.ChildLate as late:
        what = (f"OCCT's parser did not finish in {late.seconds:.3g} s (it loops forever on some damaged files)"
                if late.stage else f"OCCT did not finish reading the file in {late.seconds:g} s")
        raise ReadError(f"{corrupted(late)}{what}; is the file damaged? expected {_FORMAT_LABEL[fmt]}", path=src) from None
    except isolation.ChildCrashed as crash:
        if why := corrupted(crash):
            raise ReadError(f"{why}crashed ({crash.how}) while reading it; expected a valid file", path=src) from None
        raise ReadError(f"OCCT crashed ({crash.how}) reading the file: it is damaged; expected {_FORMAT_LABEL[fmt]}",
                        path=src) from None
    except isolation.ChildFailed as failed:
        if failed.detail.startswith(("exit", "no result")):
            if why := corrupted(failed):
                raise ReadError(f"{why}failed ({failed.detail}) while reading it; expected a valid file",
                                path=src) from None
            raise ReadError(f"reading the file failed in a child process ({failed.detail}); "
                            f"expected {_FORMAT_LABEL[fmt]}", path=src) from None
        raise RuntimeError(f"reading {p} failed in the child process: {failed.detail}") from None  # a bug
    if kind == "error":
        message, epath, line = payload
        raise ReadError(message, path=epath, line=line)
    if kind == "limit":
        raise LimitError(payload)
    _freeze(payload)
    return payload


def _freeze(part: Part) -> None:
    """Make the arrays of an unpickled part read-only again."""
    for arr in (part.vertices, part.triangles, part.triangle_face, part.mass_properties.centroid, part.mass_properties.inertia):
        arr.flags.writeable = False
    for f in part.faces:
        for arr in (*f.loops, f.centroid, f.normal, f.axis, f.origin):
            if isinstance(arr, np.ndarray):
                arr.flags.writeable = False


# -- reading ---------------------------------------------------------------------------------------


def _unit_name(text: str | None) -> str | None:
    if text is None:
        return None
    return _UNIT_ALIASES.get(text.strip().strip("'\"").strip().lower())


@contextmanager
def _captured_messages():
    """Route OCCT's default messenger to a temporary file; yield a list filled on exit."""
    lines: list[str] = []
    with _MESSAGE_LOCK:
        messenger = Message.DefaultMessenger_s()
        printers = messenger.Printers()
        saved = [printers.Value(i) for i in range(1, printers.Size() + 1)]
        fd, tmp = tempfile.mkstemp(prefix="gripselect-occt-", suffix=".log")
        os.close(fd)
        printer = Message_PrinterOStream(tmp, False, Message_Gravity.Message_Info)
        for pr in saved:
            messenger.RemovePrinter(pr)
        messenger.AddPrinter(printer)
        try:
            yield lines
        finally:
            messenger.RemovePrinter(printer)
            del printer
            for pr in saved:
                messenger.AddPrinter(pr)
            try:
                with open(tmp, encoding="utf-8", errors="replace") as fh:
                    text = fh.read()
            except OSError:
                text = ""
            try:
                os.unlink(tmp)
            except OSError:
                pass
            for line in text.splitlines():
                line = line.strip().strip("*").strip()
                if line:
                    lines.append(line)


def _labelled_faces(faces: list[Face], final, before: _IndexedMap, labels: list[tuple[str | None, str | None]],
                    warnings: list[str]) -> list[Face]:
    """The faces with the file's face names and colours (``labels``, in the order of
    ``before``: the faces of the solid as transferred).  ``final`` is the solid the
    faces were made from, after scaling or repair: a face it shares with ``before``
    takes that face's label, else (a scaled copy, a repair that kept the face count) the
    label of the face with its index."""
    fmap = _map(final, TopAbs_FACE)
    same_count = fmap.Size() == before.Size()
    out, lost = [], 0
    for i, face in enumerate(faces):
        k = before.FindIndex(fmap.FindKey(i + 1)) if i < fmap.Size() else 0
        if k == 0 and same_count:
            k = i + 1
        if k == 0:
            lost += 1
            out.append(face)
            continue
        cad_name, color = labels[k - 1]
        out.append(replace(face, cad_name=cad_name, color=color) if (cad_name or color) else face)
    if lost and any(n or c for n, c in labels):
        warnings.append(f"the repair changed the solid's faces: {lost} face(s) lost the names and colours the file gave them")
    return out


def _occt_errors(lines: list[str]) -> list[str]:
    """OCCT's error lines among captured messages, colour codes stripped, duplicates dropped."""
    import re

    out = []
    for ln in lines:
        ln = re.sub(r"\x1b\[[0-9;]*m", "", ln).strip().strip("*").strip()
        if ln and ("ERR" in ln or "FAIL" in ln.upper()) and ln not in out:
            out.append(ln)
    return out


def _occt_reason(lines: list[str], n: int = 3) -> str:
    errs = _occt_errors(lines)
    if not errs:
        return ""
    return f" (OCCT: {'; '.join(errs[:n])})"


def _load(p: Path, fmt: str, src: str) -> tuple[TopoDS_Shape, str | None, list[str], list[str], object]:
    """Read and transfer the file.

    Returns (shape in mm, the declared unit name or None, warnings, OCCT's error lines,
    the names and colours: a :class:`~gripselect.readers.stepmeta.ShapeLabels` for STEP,
    else None).
    """
    sniff_cad(p, fmt, src)
    warnings: list[str] = []
    occt: list[str] = []
    declared: str | None = None
    labels = None
    if fmt == "step":
        from .stepmeta import caf_reader, transfer

        caf = caf_reader()  # XCAF: keeps names and colours; its Reader() is a STEPControl_Reader
        with _captured_messages() as msgs:
            status = caf.ReadFile(str(p))
        reader = caf.Reader()  # a copy sharing the work session (the model, its checks, units)
        _parsed()
        if status != IFSelect_RetDone:
            hint = " — is the file truncated?" if any("end of file" in m for m in msgs) else ""
            raise ReadError(f"cannot parse the STEP file{_occt_reason(msgs)}{hint}", path=src)
        _suspect(_occt_errors(msgs) + _model_fails(reader))
        occt += msgs
        names, angles, solids = _AsciiSequence(), _AsciiSequence(), _AsciiSequence()
        reader.FileUnits(names, angles, solids)
        found = list(dict.fromkeys(names.Value(i).ToCString() for i in range(1, names.Length() + 1)))
        if len(found) > 1:
            warnings.append(
                f"the file declares several length units ({', '.join(found)}); each representation was converted "
                f"to mm with its own, and {found[0]} is reported as the file's unit"
            )
        declared = found[0] if found else None
        if declared is None:
            warnings.append("the file declares no length unit; read as mm")
            declared = "mm"
        nroots = reader.NbRootsForTransfer()
        if nroots == 0:
            raise ReadError(
                f"the STEP file holds no shape to transfer (expected a solid's shape representation; "
                f"found {reader.StepModel().NbEntities()} entities and no root shape)",
                path=src,
            )
        with _captured_messages() as msgs:
            labels = transfer(caf)
            # Reader() returns a copy: take it after the transfer, for the shapes it made
            shape = caf.Reader().OneShape()
        occt += msgs
    elif fmt == "iges":
        reader = IGESControl_Reader()
        with _captured_messages() as msgs:
            status = reader.ReadFile(str(p))
        _parsed()
        if status != IFSelect_RetDone:
            raise ReadError(f"cannot parse the IGES file{_occt_reason(msgs)}", path=src)
        _suspect(_occt_errors(msgs))
        occt += msgs
        gs = reader.IGESModel().GlobalSection()
        unit_name = gs.UnitName().ToCString() if gs.UnitName() is not None else ""
        declared = _unit_name(unit_name.replace(".", "")) or _unit_from_mm(gs.UnitValue()) or unit_name or "mm"
        if reader.NbRootsForTransfer() == 0:
            raise ReadError("the IGES file holds no entity to transfer (expected surfaces or a solid)", path=src)
        with _captured_messages() as msgs:
            reader.TransferRoots()
            shape = reader.OneShape()
        occt += msgs
    else:
        shape = TopoDS_Shape()
        with _captured_messages() as msgs:
            ok = BRepTools.Read_s(shape, str(p), BRep_Builder())
        _parsed()
        if not ok:
            raise ReadError(f"cannot parse the BREP file{_occt_reason(msgs)}", path=src)
        occt += msgs
        declared = None
    if shape is None or shape.IsNull() or _count(shape, TopAbs_FACE) == 0:
        raise ReadError(f"the file holds no faces (expected a solid; found {_describe(shape)}){_occt_reason(occt)}", path=src)
    return shape, declared, warnings, _occt_errors(occt), labels


def _model_fails(reader) -> list[str]:
    """Failures OCCT's check of the parsed model finds on geometric and topological
    entities, as ``entity 65 (StepGeom_Line): Parameter n0.2 (pnt) : Entity has illegal type``.

    ``ReadFile`` prints nothing about a reference to an entity of the wrong type (a
    LINE whose point is a DIRECTION), but ``TransferRoots`` then crashes (SIGSEGV) on
    it, so such a file is read in the child process like one with syntax errors.
    Failures on other entities (units, styles, PMI: common in real files, and not
    transferred as shape) are left alone.  Costs a model check (≈ 10 ms for 2 MB)."""
    model = reader.StepModel()
    checks = reader.WS().ModelCheckList(True)
    out: list[str] = []
    checks.Start()
    while checks.More():
        check, number = checks.Value(), checks.Number()
        if check.NbFails() and 0 < number <= model.NbEntities():
            kind = model.Value(number).DynamicType().Name()
            if kind.startswith(("StepGeom_", "StepShape_")):
                out.append(f"entity {number} ({kind}): {check.CFail(1, True)}")
        checks.Next()
    return out


def _suspect(errors: list[str]) -> None:
    """The errors OCCT's parser found: OCCT's transfer may crash on such a file.  In the
    child that reads it, note them for the parent (which names them if the child dies)
    and for the Part's warnings; elsewhere raise _NeedsIsolation, to read it in one."""
    if not errors:
        return
    if not _IN_CHILD:
        raise _NeedsIsolation(errors)
    from ..isolation import note

    _CHILD_SUSPECT.extend(errors)
    for e in errors[:3]:
        note(f"occt-error\t{e}")


def _parsed() -> None:
    """In the forked child, tell the parent that OCCT's parser has returned."""
    from ..isolation import stage_done

    stage_done()


def _unit_from_mm(mm: float) -> str | None:
    for k, v in UNIT_MM.items():
        if math.isclose(v, mm, rel_tol=1e-9):
            return k
    return None


def _describe(shape) -> str:
    if shape is None or shape.IsNull():
        return "no shape"
    parts = []
    for typ, label in ((TopAbs_SOLID, "solid"), (TopAbs_SHELL, "shell"), (TopAbs_FACE, "face"), (TopAbs_EDGE, "edge")):
        n = _count(shape, typ)
        if n:
            parts.append(f"{n} {label}{'s' if n != 1 else ''}")
    return ", ".join(parts) or "an empty shape"


# -- topology helpers ------------------------------------------------------------------------------


def _map(shape, typ) -> _IndexedMap:
    m = _IndexedMap()
    TopExp.MapShapes_s(shape, typ, m)
    return m


def _count(shape, typ, avoid=None) -> int:
    if avoid is None:
        return _map(shape, typ).Size()
    m = _IndexedMap()
    e = TopExp_Explorer(shape, typ, avoid)
    while e.More():
        m.Add(e.Current())
        e.Next()
    return m.Size()


def _keys(m: _IndexedMap) -> list:
    return [m.FindKey(i) for i in range(1, m.Size() + 1)]


def _edge_uses(shape, emap=None) -> np.ndarray:
    """(n + 1,) int: how many times each edge (1-based, ``MapShapes_s`` order) bounds a face."""
    emap = emap if emap is not None else _map(shape, TopAbs_EDGE)
    uses = np.zeros(emap.Size() + 1, dtype=np.int64)
    for f in _keys(_map(shape, TopAbs_FACE)):
        e = TopExp_Explorer(f, TopAbs_EDGE)
        while e.More():
            uses[emap.FindIndex(e.Current())] += 1
            e.Next()
    return uses


def _free_edges(shape) -> int:
    """Edges used by exactly one face (seams count twice, degenerated edges are skipped)."""
    emap = _map(shape, TopAbs_EDGE)
    uses = _edge_uses(shape, emap)
    free = 0
    for i in range(1, emap.Size() + 1):
        if uses[i] == 1 and not BRep_Tool.Degenerated_s(TopoDS.Edge(emap.FindKey(i))):
            free += 1
    return free


def _volume(shape) -> tuple[float, np.ndarray, np.ndarray]:
    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, props, GPROP_EPS)
    c = props.CentreOfMass()
    m = props.MatrixOfInertia()
    inertia = np.array([[m.Value(i, j) for j in (1, 2, 3)] for i in (1, 2, 3)])
    return float(props.Mass()), np.array([c.X(), c.Y(), c.Z()]), inertia


def _bbox(shape) -> np.ndarray | None:
    box = Bnd_Box()
    try:
        BRepBndLib.Add_s(shape, box, False)
    except Exception:  # pragma: no cover - OCCT refusal
        BRepBndLib.Add_s(shape, box)
    if box.IsVoid():
        return None
    lo, hi = box.CornerMin(), box.CornerMax()
    return np.array([[lo.X(), lo.Y(), lo.Z()], [hi.X(), hi.Y(), hi.Z()]])


def _scaled(shape, scale: float):
    trsf = gp_Trsf()
    trsf.SetScale(gp_Pnt(0, 0, 0), scale)
    return BRepBuilderAPI_Transform(shape, trsf, True).Shape()


def _tessellated_faces(shape) -> int:
    n = 0
    for f in _keys(_map(shape, TopAbs_FACE)):
        if BRep_Tool.Surface_s(TopoDS.Face(f)) is None:
            n += 1
    return n


# -- choosing the solid ----------------------------------------------------------------------------


def _choose_solid(shape, solid: int | None, src: str, scale: float, warnings: list[str], tol: Tolerances):
    """(number of solids, chosen index 1-based, the chosen solid)."""
    solids = _keys(_map(shape, TopAbs_SOLID))
    if not solids:
        solids = _solids_from_shells(shape, src, warnings, tol)
    else:
        stray = _count(shape, TopAbs_FACE, TopAbs_SOLID)
        if stray:
            warnings.append(
                f"{stray} stray face{'s' if stray != 1 else ''} outside the solid{'s' if len(solids) > 1 else ''} "
                f"{'were' if stray != 1 else 'was'} ignored"
            )
    n = len(solids)
    if solid is None:
        if n > 1:
            raise ReadError(_which_solid(solids, scale), path=src)
        index = 1
    else:
        if isinstance(solid, bool) or not isinstance(solid, (int, np.integer)):
            raise ReadError(f"solid={solid!r}: expected a solid number 1…{n}", path=src)
        if not 1 <= int(solid) <= n:
            raise ReadError(
                f"solid={solid}: the file holds {n} solid{'s' if n != 1 else ''}, expected a number 1…{n}", path=src
            )
        index = int(solid)
    return n, index, TopoDS.Solid(solids[index - 1])


def _which_solid(solids, scale: float) -> str:
    lines = [f"the file holds {len(solids)} solids (an assembly); choose one with solid=N (CLI: --solid N):"]
    for i, s in enumerate(solids[:_LIST_SOLIDS], start=1):
        try:
            vol = abs(_volume(s)[0]) * scale**3
            vol_text = f"volume {vol:.6g} mm³"
        except Exception:  # pragma: no cover - OCCT refusal
            vol_text = "volume unknown"
        box = _bbox(s)
        if box is not None:
            size = (box[1] - box[0]) * scale
            size_text = f"box {size[0]:.4g} × {size[1]:.4g} × {size[2]:.4g} mm"
        else:
            size_text = "no bounding box"
        lines.append(f"  {i}: {vol_text}, {size_text}, {_count(s, TopAbs_FACE)} faces")
    if len(solids) > _LIST_SOLIDS:
        lines.append(f"  … and {len(solids) - _LIST_SOLIDS} more")
    return "\n".join(lines)


def _solids_from_shells(shape, src: str, warnings: list[str], tol: Tolerances) -> list:
    """Make solids from the closed shells of a file that has none (sewing loose faces first)."""
    shells = _keys(_map(shape, TopAbs_SHELL))
    loose = _count(shape, TopAbs_FACE, TopAbs_SHELL)
    sewn_note = ""
    if loose:
        sewing = BRepBuilderAPI_Sewing(tol.linear_mm)
        sewing.Add(shape)
        with _captured_messages():
            sewing.Perform()
        sewn = sewing.SewedShape()
        shells = _keys(_map(sewn, TopAbs_SHELL))
        sewn_note = f" (sewn from {loose} loose face{'s' if loose != 1 else ''} with tolerance {tol.linear_mm:g} mm)"
    closed, open_free = [], []
    for sh in shells:
        free = _free_edges(sh)
        if free == 0:
            closed.append(sh)
        else:
            open_free.append(free)
    if not closed:
        if open_free:
            raise ReadError(
                f"the file holds no solid, only {len(open_free)} open shell{'s' if len(open_free) != 1 else ''}"
                f"{sewn_note} with {sum(open_free)} free edge(s); expected a closed solid",
                path=src,
            )
        raise ReadError(f"the file holds no solid and no shell (expected a closed solid; found {_describe(shape)})", path=src)
    solids = []
    for sh in closed:
        fixer = ShapeFix_Solid()
        made = fixer.SolidFromShell(TopoDS.Shell(sh))
        solids.extend(_keys(_map(made, TopAbs_SOLID)))
    warnings.append(
        f"the file holds no solid, only {len(closed)} closed shell{'s' if len(closed) != 1 else ''}{sewn_note}; "
        f"made {'a solid' if len(solids) == 1 else f'{len(solids)} solids'} from {'it' if len(closed) == 1 else 'them'}"
    )
    if open_free:
        warnings.append(f"{len(open_free)} open shell(s) with {sum(open_free)} free edge(s) were ignored")
    return solids


def _check_solid(solid, src: str, warnings: list[str], tol: Tolerances):
    """Check (and if need be repair) the solid.

    Returns (the solid, its exact mass properties, True when it is still invalid).
    """
    invalid = False
    if not BRepCheck_Analyzer(solid).IsValid():
        fixer = ShapeFix_Shape(solid)
        with _captured_messages():
            fixer.Perform()
        fixed = fixer.Shape()
        found = _keys(_map(fixed, TopAbs_SOLID))
        if len(found) == 1:
            candidate = TopoDS.Solid(found[0])
            if BRepCheck_Analyzer(candidate).IsValid():
                warnings.append("BRepCheck found the solid invalid; ShapeFix_Shape repaired it")
            else:
                warnings.append("BRepCheck finds the solid invalid even after ShapeFix_Shape; results may be inaccurate")
                invalid = True
            solid = candidate
        else:
            warnings.append("BRepCheck finds the solid invalid and ShapeFix_Shape could not repair it; results may be inaccurate")
            invalid = True
    free = _free_edges(solid)
    if free:
        raise ReadError(
            f"the solid's boundary is open: {free} free edge{'s' if free != 1 else ''} bound only one face "
            "(expected a closed solid)",
            path=src,
        )
    volume, centroid, inertia = _volume(solid)
    if math.isfinite(volume) and volume < 0:
        solid = TopoDS.Solid(solid.Reversed())
        warnings.append(f"the solid was inside out (volume {volume:.6g} mm³); it was reversed")
        volume, centroid, inertia = _volume(solid)
    box = _bbox(solid)
    size = float(np.linalg.norm(box[1] - box[0])) if box is not None else 0.0
    if not math.isfinite(volume) or volume <= max(tol.linear_mm, 1e-9 * size) ** 3 or not np.isfinite(inertia).all():
        raise ReadError(f"the solid encloses no positive volume (volume {volume:.6g} mm³); expected a closed solid", path=src)
    return solid, MassProperties(volume=volume, centroid=centroid, inertia=inertia, exact=True), invalid


# -- faces, loops, mesh ----------------------------------------------------------------------------


def _linear_deflection(mass: MassProperties) -> float:
    """The mesh's linear deflection from the part's size: the diagonal of the box with
    the part's volume and inertia, sqrt(6 · trace(I) / V) (a box's own diagonal).  Not
    the bounding box's, which grows when the part is turned: the same part must be
    meshed the same in any frame (docs/limits.md, rigid motions)."""
    volume, trace = float(mass.volume), float(np.trace(mass.inertia))
    diag = math.sqrt(6.0 * trace / volume) if volume > 0 and trace > 0 else 0.0
    return max(LINEAR_DEFLECTION_MIN_MM, LINEAR_DEFLECTION_REL * diag)


def _trsf_matrix(loc: TopLoc_Location) -> np.ndarray:
    t = loc.Transformation()
    return np.array([[t.Value(r, c) for c in (1, 2, 3, 4)] for r in (1, 2, 3)])


class _UnionFind:
    def __init__(self, n: int):
        self.parent = np.arange(n)

    def find(self, a: int) -> int:
        parent = self.parent
        root = a
        while parent[root] != root:
            root = parent[root]
        while parent[a] != root:
            parent[a], a = root, parent[a]
        return root

    def union(self, a: int, b: int) -> None:
        ra, rb = self.find(a), self.find(b)
        if ra != rb:
            if ra < rb:
                self.parent[rb] = ra
            else:
                self.parent[ra] = rb


def _analyse(solid, src: str, warnings: list[str], tol: Tolerances, *, mass: MassProperties, invalid: bool = False) -> dict:
    """Faces, loops, the merged mesh, entities and counts of a checked solid.

    invalid : BRepCheck still finds the solid invalid; then a mesh that does not close
        (faces left untriangulated, open mesh edges) makes the part unusable: ReadError.
    """
    fmap = _map(solid, TopAbs_FACE)
    emap = _map(solid, TopAbs_EDGE)
    vmap = _map(solid, TopAbs_VERTEX)
    smap = _map(solid, TopAbs_SHELL)
    wmap = _map(solid, TopAbs_WIRE)
    nf = fmap.Size()
    edge_uses = _edge_uses(solid, emap)

    BRepTools.Clean_s(solid)
    deflection = _linear_deflection(mass)
    with _captured_messages():
        # not in parallel in a forked child: OCCT's thread pool, made before the fork,
        # has no threads there, and the mesher would wait for them forever
        from ..isolation import in_fork

        BRepMesh_IncrementalMesh(solid, deflection, False, ANGULAR_DEFLECTION_RAD, not in_fork())

    # per-face triangulations in part coordinates
    face_shapes = [TopoDS.Face(fmap.FindKey(i)) for i in range(1, nf + 1)]
    node_chunks: list[np.ndarray] = []
    tri_chunks: list[np.ndarray] = []
    tri_face_chunks: list[np.ndarray] = []
    tris_of: list = []  # (Poly_Triangulation, TopLoc_Location, node offset) per face
    offset = 0
    untriangulated = []
    for fi, face in enumerate(face_shapes):
        loc = TopLoc_Location()
        tri = BRep_Tool.Triangulation_s(face, loc)
        if tri is None or tri.NbTriangles() == 0:
            tris_of.append((None, loc, offset))
            untriangulated.append(f"f{fi + 1}")
            continue
        n = tri.NbNodes()
        nodes = np.array([tri.Node(k).Coord() for k in range(1, n + 1)], dtype=float)
        if not loc.IsIdentity():
            m = _trsf_matrix(loc)
            nodes = nodes @ m[:, :3].T + m[:, 3]
        t = np.array([tri.Triangle(k).Get() for k in range(1, tri.NbTriangles() + 1)], dtype=np.int64) - 1
        if face.Orientation() == TopAbs_REVERSED:
            t = t[:, [0, 2, 1]]
        node_chunks.append(nodes)
        tri_chunks.append(t + offset)
        tri_face_chunks.append(np.full(len(t), fi, dtype=np.int64))
        tris_of.append((tri, loc, offset))
        offset += n
    if untriangulated:
        warnings.append(f"BRepMesh could not triangulate {len(untriangulated)} face(s) ({_clip_names(untriangulated)})")
    if not node_chunks:
        raise ReadError("the solid's boundary could not be triangulated (BRepMesh made no triangles)", path=src)
    nodes = np.vstack(node_chunks)
    uf = _UnionFind(len(nodes))

    # merge nodes through shared edge discretisations and vertices
    vpoint = {}
    vnode: dict[int, int] = {}
    edge_canon: dict[int, np.ndarray] = {}
    face_edge_nodes: list[list[tuple]] = [[] for _ in range(nf)]  # (edge index, oriented edge, global node ids or None)
    for fi, face in enumerate(face_shapes):
        tri, loc, off = tris_of[fi]
        e = TopExp_Explorer(face, TopAbs_EDGE)
        while e.More():
            edge = TopoDS.Edge(e.Current())
            ei = emap.FindIndex(edge)
            ids = None
            if tri is not None:
                poly = BRep_Tool.PolygonOnTriangulation_s(edge, tri, loc)
                if poly is not None and poly.NbNodes() >= 2:
                    ids = np.array([poly.Node(k) for k in range(1, poly.NbNodes() + 1)], dtype=np.int64) - 1 + off
            face_edge_nodes[fi].append((ei, edge, ids))
            if ids is not None:
                if BRep_Tool.Degenerated_s(edge):
                    for a in ids[1:]:
                        uf.union(int(ids[0]), int(a))
                else:
                    canon = edge_canon.get(ei)
                    if canon is None:
                        edge_canon[ei] = ids
                    elif len(canon) == len(ids):
                        fwd = float(np.abs(nodes[canon] - nodes[ids]).max())
                        rev = float(np.abs(nodes[canon] - nodes[ids[::-1]]).max())
                        pair = ids if fwd <= rev else ids[::-1]
                        for a, b in zip(canon, pair):
                            uf.union(int(a), int(b))
                    else:
                        _weld_nearest(uf, nodes, canon, ids)
                # the polygon's ends are the edge's vertices
                v1 = TopExp.FirstVertex_s(edge)
                v2 = TopExp.LastVertex_s(edge)
                ends = [int(ids[0]), int(ids[-1])]
                verts = []
                for v in (v1, v2):
                    if v is None or v.IsNull():
                        verts.append(None)
                        continue
                    vi = vmap.FindIndex(v)
                    if vi not in vpoint:
                        pt = BRep_Tool.Pnt_s(v)
                        vpoint[vi] = np.array([pt.X(), pt.Y(), pt.Z()])
                    verts.append(vi)
                if verts[0] is not None and verts[1] is not None and verts[0] != verts[1]:
                    d_same = np.linalg.norm(nodes[ends[0]] - vpoint[verts[0]]) + np.linalg.norm(nodes[ends[1]] - vpoint[verts[1]])
                    d_swap = np.linalg.norm(nodes[ends[0]] - vpoint[verts[1]]) + np.linalg.norm(nodes[ends[1]] - vpoint[verts[0]])
                    if d_swap < d_same:
                        verts = verts[::-1]
                for node, vi in zip(ends, verts):
                    if vi is None:
                        continue
                    if vi in vnode:
                        uf.union(vnode[vi], node)
                    else:
                        vnode[vi] = node
            e.Next()

    roots = np.array([uf.find(i) for i in range(len(nodes))], dtype=np.int64)
    triangles = np.vstack(tri_chunks)
    triangle_face = np.concatenate(tri_face_chunks)
    triangles = roots[triangles]
    keep = (triangles[:, 0] != triangles[:, 1]) & (triangles[:, 1] != triangles[:, 2]) & (triangles[:, 0] != triangles[:, 2])
    triangles, triangle_face = triangles[keep], triangle_face[keep]
    used, inverse = np.unique(triangles, return_inverse=True)
    compact = np.full(len(nodes), -1, dtype=np.int64)
    compact[used] = np.arange(len(used))
    vertices = nodes[used]
    triangles = inverse.reshape(-1, 3)

    def node_index(ids: np.ndarray) -> np.ndarray:
        return compact[roots[ids]]

    once, many = _mesh_edge_defects(triangles)
    watertight = once == 0 and many == 0
    if invalid and (untriangulated or once):
        problems = []
        if untriangulated:
            problems.append(f"face(s) {_clip_names(untriangulated)} cannot be triangulated")
        if once:
            problems.append(f"{once} mesh edge(s) bound only one triangle")
        raise ReadError(
            "the solid is invalid (BRepCheck) and ShapeFix_Shape could not repair it: "
            + " and ".join(problems) + "; expected a valid closed solid",
            path=src,
        )
    if once:
        warnings.append(
            f"the mesh is not watertight: {once} mesh edge(s) bound only one triangle "
            "(mass properties are exact anyway; ray casts near them may miss)"
        )
    if many:
        shared = [f"e{ei}" for ei in range(1, emap.Size() + 1) if edge_uses[ei] > 2]
        where = f" along B-rep edge(s) {_clip_names(shared)}, which bound more than two faces" if shared else ""
        warnings.append(
            f"the solid is non-manifold: {many} mesh edge(s) are shared by more than two triangles{where}"
        )

    # faces
    faces: list[Face] = []
    entities: dict[str, set[int]] = {}
    for si, sh in enumerate(_keys(smap), start=1):
        for f in _keys(_map(sh, TopAbs_FACE)):
            entities.setdefault(f"s{si}", set()).add(fmap.FindIndex(f) - 1)
    for fi, face in enumerate(face_shapes):
        name = f"f{fi + 1}"
        loops = _face_loops(face, face_edge_nodes[fi], node_index, vertices, deflection, emap)
        edge_names = tuple(dict.fromkeys(f"e{ei}" for ei, _, _ in face_edge_nodes[fi]))
        for en in edge_names:
            entities.setdefault(en, set()).add(fi)
        for ei, edge, _ in face_edge_nodes[fi]:
            for v in (TopExp.FirstVertex_s(edge), TopExp.LastVertex_s(edge)):
                if v is not None and not v.IsNull():
                    entities.setdefault(f"v{vmap.FindIndex(v)}", set()).add(fi)
        tri, _, _ = tris_of[fi]
        faces.append(_make_face(face, fi, name, loops, edge_names, tri, warnings, tol))
    prefix_order = {"s": 0, "e": 1, "v": 2}
    keys = sorted(entities, key=lambda k: (prefix_order[k[0]], int(k[1:])))
    ents = {k: tuple(f"f{i + 1}" for i in sorted(entities[k])) for k in keys}
    counts = {
        "shells": smap.Size(),
        "faces": nf,
        "loops": wmap.Size(),
        "edges": emap.Size(),
        "vertices": vmap.Size(),
    }
    return {
        "faces": faces,
        "vertices": vertices,
        "triangles": triangles,
        "triangle_face": triangle_face,
        "entities": ents,
        "counts": counts,
        "linear_deflection": deflection,
        "watertight": watertight,
    }


def _weld_nearest(uf: _UnionFind, nodes: np.ndarray, canon: np.ndarray, ids: np.ndarray) -> None:
    """Two discretisations of one edge with different node counts: weld coincident nodes."""
    from scipy.spatial import cKDTree

    tree = cKDTree(nodes[canon])
    scale = float(np.abs(nodes[canon]).max()) + 1.0
    dist, idx = tree.query(nodes[ids])
    for d, i, b in zip(dist, idx, ids):
        if d <= 1e-7 * scale:
            uf.union(int(canon[i]), int(b))


def _mesh_edge_defects(triangles: np.ndarray) -> tuple[int, int]:
    """(mesh edges used by one triangle, mesh edges used by more than two); (0, 0) = watertight."""
    if len(triangles) == 0:
        return 0, 0
    edges = np.sort(np.vstack([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return int((counts == 1).sum() + ((counts > 2) & (counts % 2 == 1)).sum()), int((counts > 2).sum())


def _clip_names(names: list[str], n: int = 8) -> str:
    return ", ".join(names) if len(names) <= n else ", ".join(names[:n]) + f", … ({len(names)} in all)"


def _face_loops(face, edge_nodes, node_index, vertices: np.ndarray, deflection: float, emap) -> list[np.ndarray]:
    """The face's loops as (k, 3) polylines (outer wire first), from the mesh's edge polygons.

    ``BRepTools_WireExplorer`` gives each wire's edges in order, head to tail (the merged
    mesh vertices make the joints exact); planar loops are re-oriented later (outer
    counter-clockwise about the normal).
    """
    ids_of: dict[int, np.ndarray] = {}
    for ei, _, ids in edge_nodes:
        if ids is not None and ei not in ids_of:
            ids_of[ei] = ids
    wires = []
    outer = BRepTools.OuterWire_s(face)
    if outer is not None and not outer.IsNull():
        wires.append(outer)
    e = TopExp_Explorer(face, TopAbs_WIRE)
    while e.More():
        w = TopoDS.Wire(e.Current())
        if not any(w.IsSame(x) for x in wires):
            wires.append(w)
        e.Next()
    loops = []
    for w in wires:
        chunks: list[np.ndarray] = []  # (k, 3) points per edge, in wire order
        keys: list[tuple] = []  # (start id, end id) or None for sampled chunks
        wexp = BRepTools_WireExplorer(w, face)
        while wexp.More():
            edge = TopoDS.Edge(wexp.Current())
            reversed_ = edge.Orientation() == TopAbs_REVERSED
            ids = ids_of.get(emap.FindIndex(edge))
            if ids is not None:
                vidx = node_index(ids)
                vidx = vidx[vidx >= 0]
                if reversed_:
                    vidx = vidx[::-1]
                if len(vidx):
                    chunks.append(vertices[vidx])
            else:
                pts = _sample_edge(edge, deflection)
                if pts:
                    chunks.append(np.asarray(pts))
            wexp.Next()
        loop = _chain(chunks)
        if len(loop) >= 2:
            loops.append(loop)
    return loops


def _chain(chunks: list[np.ndarray]) -> np.ndarray:
    """Join a wire's edge polylines into one closed polyline (closing point dropped).

    ``chunks`` come in ``BRepTools_WireExplorer``'s order, each already in its edge's
    direction in the wire (reversed edges reversed), so each starts where the last one
    ended: the joints (and points repeated by degenerated edges) are dropped.
    """
    chunks = [c for c in chunks if len(c)]
    if not chunks:
        return np.zeros((0, 3))
    pts = np.vstack(chunks)
    eps = 1e-9 * (1.0 + float(np.abs(pts).max()))
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(pts, axis=0), axis=1) > eps
    pts = pts[keep]
    if len(pts) >= 2 and float(np.linalg.norm(pts[0] - pts[-1])) <= eps:
        pts = pts[:-1]
    return pts


def _sample_edge(edge, deflection: float) -> list[np.ndarray]:
    """Points along an edge in its wire's direction (for faces the mesher left out)."""
    if BRep_Tool.Degenerated_s(edge):
        v = TopExp.FirstVertex_s(edge)
        p = BRep_Tool.Pnt_s(v)
        return [np.array([p.X(), p.Y(), p.Z()])]
    curve = BRepAdaptor_Curve(edge)
    sampler = GCPnts_QuasiUniformDeflection(curve, deflection)
    out = []
    if sampler.IsDone():
        for k in range(1, sampler.NbPoints() + 1):
            p = sampler.Value(k)
            out.append(np.array([p.X(), p.Y(), p.Z()]))
    if edge.Orientation() == TopAbs_REVERSED:
        out.reverse()
    return out


def _surface_point(face, adaptor: BRepAdaptor_Surface, tri) -> tuple[np.ndarray, np.ndarray] | None:
    """A point inside the face and the outward unit normal there (face orientation applied)."""
    uvs = []
    if tri is not None and tri.HasUVNodes() and tri.NbTriangles() > 0:
        # the centroids (in uv) of the face's largest triangles lie inside it
        ntri = tri.NbTriangles()
        step = max(1, ntri // 16)
        cand = []
        for k in range(1, ntri + 1, step):
            a, b, c = tri.Triangle(k).Get()
            pa, pb, pc = tri.Node(a), tri.Node(b), tri.Node(c)
            area = gp_Vec(pa, pb).Crossed(gp_Vec(pa, pc)).Magnitude()
            cand.append((area, k, (a, b, c)))
        cand.sort(key=lambda x: -x[0])
        for _, _, (a, b, c) in cand[:4]:
            ua, ub, uc = tri.UVNode(a), tri.UVNode(b), tri.UVNode(c)
            uvs.append(((ua.X() + ub.X() + uc.X()) / 3, (ua.Y() + ub.Y() + uc.Y()) / 3))
    uvs.append((0.5 * (adaptor.FirstUParameter() + adaptor.LastUParameter()), 0.5 * (adaptor.FirstVParameter() + adaptor.LastVParameter())))
    for u, v in uvs:
        if not (math.isfinite(u) and math.isfinite(v)):
            continue
        p, du, dv = gp_Pnt(), gp_Vec(), gp_Vec()
        try:
            adaptor.D1(u, v, p, du, dv)
        except Exception:
            continue
        n = du.Crossed(dv)
        if n.Magnitude() < 1e-12:
            continue
        normal = np.array([n.X(), n.Y(), n.Z()]) / n.Magnitude()
        if face.Orientation() == TopAbs_REVERSED:
            normal = -normal
        return np.array([p.X(), p.Y(), p.Z()]), normal
    return None


def _make_face(face, index: int, name: str, loops, edge_names, tri, warnings: list[str], tol: Tolerances) -> Face:
    adaptor = BRepAdaptor_Surface(face, True)
    stype = SURFACE_TYPES.get(adaptor.GetType(), "other")
    props = GProp_GProps()
    BRepGProp.SurfaceProperties_s(face, props, GPROP_EPS)
    area = abs(float(props.Mass()))
    c = props.CentreOfMass()
    centroid = np.array([c.X(), c.Y(), c.Z()])
    plane = cylinder = None
    if stype == "plane":
        plane = adaptor.Plane()
    elif stype == "cylinder":
        cylinder = adaptor.Cylinder()
    elif stype in _RECOGNISABLE:
        rec = ShapeAnalysis_CanonicalRecognition(face)
        pln, cyl = gp_Pln(), gp_Cylinder()
        try:
            if rec.IsPlane(tol.linear_mm, pln):
                plane = pln
            elif rec.IsCylinder(tol.linear_mm, cyl):
                cylinder = cyl
        except Exception:  # pragma: no cover - OCCT refusal: keep the face as "other"
            pass
    if not loops:
        loops = [centroid[None, :].copy()]
    if plane is not None or cylinder is not None:
        at = _surface_point(face, adaptor, tri)
        if at is None:
            warnings.append(f"face {name}: no surface normal could be evaluated; kept as 'other'")
            plane = cylinder = None
    if plane is not None:
        p0, n_at = at
        ax = plane.Axis().Direction()
        n = np.array([ax.X(), ax.Y(), ax.Z()])
        if float(n @ n_at) < 0:
            n = -n
        if len(loops) > 1:
            # the outer loop encloses the largest area (BRepTools.OuterWire_s guesses in uv)
            from ..geometry import polygon_area_normal

            areas = [abs(float(polygon_area_normal(lp) @ n)) if len(lp) >= 3 else 0.0 for lp in loops]
            k = int(np.argmax(areas))
            if k:
                loops = [loops[k]] + loops[:k] + loops[k + 1 :]
        loc = plane.Location()
        offset = float(n @ np.array([loc.X(), loc.Y(), loc.Z()]))
        if len(loops[0]) >= 3:
            f = plane_face(
                name=name, index=index, loops=loops, normal=n, edges=edge_names, area=area,
                centroid=centroid, tolerances=tol,
            )
            return replace(f, surface_type=stype, offset=offset)
        warnings.append(f"face {name}: its outer loop has fewer than 3 points; kept as 'other'")
    if cylinder is not None:
        p, n_at = at
        ax = cylinder.Axis()
        axis = unit([ax.Direction().X(), ax.Direction().Y(), ax.Direction().Z()])
        o = np.array([ax.Location().X(), ax.Location().Y(), ax.Location().Z()])
        origin = o + axis * float((centroid - o) @ axis)  # the axis point level with the centroid
        d = p - origin
        radial = d - (d @ axis) * axis
        convex = bool(float(radial @ n_at) > 0)
        return Face(
            name=name, index=index, kind="cylinder", surface_type=stype, surface="",
            loops=tuple(readonly(lp) for lp in loops), area=area, centroid=readonly(centroid), label="curved",
            axis=readonly(axis), origin=readonly(origin), radius=float(cylinder.Radius()), convex=convex,
            edges=tuple(edge_names),
        )
    return Face(
        name=name, index=index, kind="other", surface_type=stype, surface="",
        loops=tuple(readonly(lp) for lp in loops), area=area, centroid=readonly(centroid), label="curved",
        edges=tuple(edge_names),
    )


# -- tessellated-only geometry ---------------------------------------------------------------------


def _tessellated_part(solid, *, name, src, fmt, units, scale, nsolids, index, warnings, tolerances, t0) -> Part:
    """A solid whose faces carry only triangulations: hand the triangles to the mesh reader."""
    faces = _keys(_map(solid, TopAbs_FACE))
    chunks, tchunks = [], []
    offset = 0
    for f in faces:
        face = TopoDS.Face(f)
        loc = TopLoc_Location()
        tri = BRep_Tool.Triangulation_s(face, loc)
        if tri is None or tri.NbTriangles() == 0:
            continue
        nodes = np.array([tri.Node(k).Coord() for k in range(1, tri.NbNodes() + 1)], dtype=float)
        if not loc.IsIdentity():
            m = _trsf_matrix(loc)
            nodes = nodes @ m[:, :3].T + m[:, 3]
        t = np.array([tri.Triangle(k).Get() for k in range(1, tri.NbTriangles() + 1)], dtype=np.int64) - 1
        if face.Orientation() == TopAbs_REVERSED:
            t = t[:, [0, 2, 1]]
        chunks.append(nodes * scale)
        tchunks.append(t + offset)
        offset += len(nodes)
    what = f"the file holds only tessellated geometry ({len(faces)} triangulated faces, no exact surfaces)"
    if not chunks:
        raise ReadError(f"{what}, and the faces carry no triangles", path=src)
    vertices = np.vstack(chunks)
    triangles = np.vstack(tchunks)
    vertices, triangles = _weld(vertices, triangles, tolerances.linear_mm * 1e-2)
    try:
        from .mesh import part_from_mesh
    except ImportError:
        raise ReadError(
            f"{what}; reading it needs gripselect's mesh segmenter (gripselect.readers.mesh.part_from_mesh), "
            "which is not available",
            path=src,
        ) from None
    t_read = time.perf_counter() - t0
    counts = {"solids": nsolids, "shells": _count(solid, TopAbs_SHELL), "faces": len(faces), "triangles": int(len(triangles))}
    warn = list(warnings) + [f"{what}: segmented its {len(triangles)} triangles into regions r1…rn; mass properties come from the mesh"]
    t1 = time.perf_counter()
    part = part_from_mesh(
        vertices, triangles, name=name, source=src, format=fmt, units=units, tolerances=tolerances,
        warnings=tuple(warn), counts=counts,
    )
    t_faces = time.perf_counter() - t1
    meta = dict(part.meta)
    meta.update({"timings": {"read": t_read, "faces": t_faces}, "solid": index, "solids": nsolids, "tessellated": True})
    return replace(part, meta=meta)


def _weld(vertices: np.ndarray, triangles: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Merge vertices closer than ``radius`` and drop the triangles that collapse."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    n = len(vertices)
    pairs = cKDTree(vertices).query_pairs(radius, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)) if len(pairs) else coo_matrix((n, n))
    _, labels = connected_components(graph, directed=False)
    _, first = np.unique(labels, return_index=True)
    order = np.argsort(first)  # label numbering by first occurrence, for determinism
    relabel = np.empty_like(order)
    relabel[order] = np.arange(len(order))
    new = relabel[labels]
    merged = vertices[first[order]]
    tris = new[triangles]
    keep = (tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])
    return merged, tris[keep]
