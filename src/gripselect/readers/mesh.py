"""Reader for triangle meshes (STL, OBJ, PLY, OFF, glTF/GLB, 3MF) through trimesh.

A mesh has no faces, only triangles, so this reader *segments* the closed, outward
triangle mesh into regions ``r1…rn`` and classes each one:

``plane``
    Edge-connected triangles that lie on one plane.  A triangle joins a region only
    when its normal is within ``Tolerances.angular_deg`` of the REGION's normal and its
    three vertices are within ``Tolerances.linear_mm`` of the REGION's plane (not merely
    of its neighbour's), so a finely tessellated cylinder (0.4° between facets) does not
    creep into one "plane".  The region's plane is that of its seed: regions grow from
    the largest exactly-flat patches first (patches of triangles whose neighbours are
    within ``TIGHT_FRACTION × angular_deg``), so the seed is the best-determined part of
    the face.  Loops are the region's boundary edges chained into polygons, outer first
    (counter-clockwise about the outward normal), then holes; area and centroid are
    exact sums over the triangles.
``cylinder``
    A run of facets that together lie on one cylinder: a tessellated shaft, boss, hole
    or fillet.  The rule, so that a hexagonal or octagonal bar (60°, 45° between faces)
    stays real planes, which is what a gripper should see, while a 32- or 64-facet
    cylinder becomes one cylinder:

    - every facet ("strip") subtends at most ``CYL_MAX_FACET_DEG`` (20°) about the axis,
      so neighbouring strips meet at ≤ 20° (18 or more facets per turn);
    - there are at least ``CYL_MIN_FACETS`` (8) strips;
    - every strip's normal is perpendicular to the axis within ``angular_deg``;
    - every vertex lies on the fitted circle within ``linear_mm + r·(1 − cos(span/2))``:
      the chord deviation ("sagitta") of its strip, the looser tolerance a faceted
      cylinder needs;
    - a run that blends smoothly at its ends into facets about another axis (a filleted
      shaft, but also every band of a tessellated sphere or torus, which lies on a
      cylinder within tolerance) must be ``CYL_END_RATIO`` (3) times longer along its axis
      than those end facets, with every vertex within ``linear_mm``.

    Runs are found from links between adjacent planar regions that meet at ≤ 20°: a link's
    axis is n_a × n_b; links that share a region and have parallel axes continue a run.
    A run that holds several surfaces (a slot's two ends and its flats) is split by
    growing cylinders from seeds of three strips.  Smooth patches left over are tried as a
    whole, with the normal test loosened for twisted tessellations (triangles whose corners
    alternate between the rims do not pair into planar strips; a triangle may tilt by
    ``(linear_mm + sagitta) / its axial extent``, at most ``CYL_MAX_TILT_DEG``).  Adjacent
    cylinder regions on one cylinder are joined.  Axis: the smallest singular vector of
    the facet normals; centre and radius: a least-squares circle through the projected
    vertices (a tessellation's vertices lie on the true surface, so this is the true
    radius, within float noise); ``convex`` is True when the facet normals point away from
    the axis (shaft, boss), False for a hole; ``origin`` is the axis point level with the
    region's centroid.
``other`` (``surface_type`` ``mesh``)
    Facets of any other smooth surface (sphere, cone, torus, free form): a planar region
    that meets at least two neighbours at ≤ ``CYL_MAX_FACET_DEG`` and is smaller than
    ``SMOOTH_AREA_RATIO`` (4) times its largest such neighbour.  Edge-connected ``other``
    regions joined at such smooth edges become one region.  (A flat region next to
    fillets is much larger than their strips, so it stays a plane.)

Regions are named ``r1…rn`` by their lowest triangle index, so names are
deterministic for a given file.

The mesh must be closed to have a volume.  Cleaning and repair, each with a warning:
coincident vertices are merged (silently, trimesh's ``merge_vertices``); triangles with a
repeated vertex, zero-area triangles (trimesh's ``nondegenerate_faces`` at a height of
``DEGENERATE_HEIGHT_FRACTION × linear_mm``) and duplicate triangles (``unique_faces``) are
removed — except zero-area "slivers" that close T-junctions, which are kept (and folded
into a neighbouring region) because removing them would open the surface; vertices
closer than ``linear_mm`` are merged when the surface is open; flat holes are closed by a
constrained Delaunay triangulation (a bent four-edge hole by two triangles across its
shorter diagonal); inconsistent winding is re-oriented (``repair.fix_winding``); an
inside-out mesh is flipped.  What cannot be repaired (a non-flat hole, non-manifold
edges, no volume) is a :class:`ReadError` that says how many open and non-manifold edges
there are and where.  NaN or infinite coordinates are an error.

Watertightness, winding, volumes, areas, normals and the edge tables are trimesh's.  The
routines written here (crack closing, hole filling, components, boundary chaining,
segmentation) each name in their docstring the test where trimesh's own routine fails
(docs/readers.md has the list).

A file with several disconnected bodies is refused with a list of the bodies (file
order, volume, size) unless ``solid=N`` picks one; small open pieces (under
``STRAY_AREA_FRACTION`` of the largest piece's area) are dropped with a warning, and
closed inward-facing shells inside a body are kept as its cavities.

Units: the file's numbers are in ``units`` (default ``mm``); formats that declare a
unit (glTF: metres by specification, 3MF) only produce a warning when it differs.

Segmentation is O(n log n) in triangles: adjacency by sorting edge keys, components
with ``scipy.sparse.csgraph``, per-region statistics with ``numpy``; Python loops run
only over regions (not triangle pairs), and over triangles only where smooth surfaces
need region growing.
"""

from __future__ import annotations

import io
import json
import math
import time
from collections import defaultdict, deque
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import ReadError
from ..geometry import plane_basis, readonly
from ..part import Face, Part, make_part, plane_face
from ..tolerances import DEFAULT_TOLERANCES, Tolerances
from .flatfile import UNIT_SCALE

__all__ = [
    "read_mesh",
    "part_from_mesh",
    "MESH_FORMATS",
    "TIGHT_FRACTION",
    "CYL_MAX_FACET_DEG",
    "CYL_MIN_FACETS",
    "CYL_MAX_TILT_DEG",
    "CYL_END_RATIO",
    "SMOOTH_AREA_RATIO",
    "STRAY_AREA_FRACTION",
    "DEGENERATE_HEIGHT_FRACTION",
    "MAX_COORD_MM",
]

#: format name → what the file should be (for messages)
MESH_FORMATS = {
    "stl": "an STL mesh (binary or ASCII)",
    "obj": "a Wavefront OBJ mesh",
    "ply": "a PLY mesh",
    "off": "an OFF mesh",
    "glb": "a binary glTF (GLB) scene",
    "gltf": "a glTF scene",
    "3mf": "a 3MF package",
}
#: exactly-flat patches: neighbours within this fraction of angular_deg seed the regions
TIGHT_FRACTION = 0.1
#: a strip of a tessellated cylinder subtends at most this angle about the axis (degrees)
CYL_MAX_FACET_DEG = 20.0
#: a tessellated cylinder has at least this many strips
CYL_MIN_FACETS = 8
#: the most a triangle of a twisted cylinder tessellation may tilt from the axis (degrees)
CYL_MAX_TILT_DEG = 10.0
#: a cylinder that blends smoothly into other facets at its ends is this many times longer
#: (along its axis) than those facets
CYL_END_RATIO = 3.0
#: a small planar region between smooth neighbours is a facet of a curved surface unless
#: it is this many times larger than its largest smooth neighbour
SMOOTH_AREA_RATIO = 4.0
#: open pieces smaller than this fraction of the largest piece's area are stray and dropped
STRAY_AREA_FRACTION = 0.01
#: a triangle whose height is below this fraction of linear_mm has zero area
DEGENERATE_HEIGHT_FRACTION = 1e-4
#: vertex coordinates beyond ± this (mm, after unit conversion) are refused, as in the flat reader
MAX_COORD_MM = 1e9

_UNIT_WORDS = {
    "mm": "mm", "millimeter": "mm", "millimeters": "mm", "millimetre": "mm", "millimetres": "mm",
    "cm": "cm", "centimeter": "cm", "centimeters": "cm", "centimetre": "cm",
    "m": "m", "meter": "m", "meters": "m", "metre": "m", "metres": "m",
    "in": "in", "inch": "in", "inches": "in",
    "ft": "ft", "foot": "ft", "feet": "ft",
    "um": "um", "micron": "um", "microns": "um", "micrometer": "um",
}


# =============================================================================== reading


def read_mesh(
    path: str | Path,
    *,
    fmt: str,
    units: str = "mm",
    solid: int | None = None,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    max_faces: int | None = None,
    max_triangles: int | None = None,
    max_file_mb: float | None = None,
) -> Part:
    """Read a triangle mesh file into a :class:`Part` (mm).

    fmt : ``stl``, ``obj``, ``ply``, ``off``, ``glb``, ``gltf`` or ``3mf``.
    units : the unit of the file's numbers (``mm``, ``cm``, ``m``, ``in``, ``ft``).
    solid : which body (1-based, in file order) when the file holds several.
    max_triangles : LimitError when the file holds more triangles (checked after
        parsing, before cleaning and segmentation); None: no limit.
    max_faces : LimitError when the segmentation finds more regions (before their
        faces are built); None: no limit.

    Raises :class:`ReadError` (path, what was expected, what was found) for a missing,
    empty or unparsable file, a scene without triangles, non-finite coordinates, several
    bodies without ``solid``, or a surface that is not closed and cannot be repaired.
    """
    t0 = time.perf_counter()
    p = Path(path)
    source = str(path)
    if fmt not in MESH_FORMATS:
        raise ReadError(f"unknown mesh format {fmt!r}; expected one of {', '.join(MESH_FORMATS)}", path=source)
    if units not in UNIT_SCALE:
        raise ReadError(f"unknown units {units!r}; expected one of {', '.join(UNIT_SCALE)}", path=source)
    if solid is not None and (isinstance(solid, bool) or not isinstance(solid, int) or solid < 1):
        raise ReadError(f"solid must be a body number 1, 2, …, got {solid!r}", path=source)
    if max_triangles:
        from ..limits import check_count

        # a binary STL declares its count: refuse it before parsing (see docs/limits.md)
        check_count(source, "max_triangles", _binary_stl_triangles(p) if fmt == "stl" else 0, max_triangles,
                    "in the mesh file")
    vertices, faces, declared, warns = _load(p, fmt, max_file_mb)
    if max_triangles:
        check_count(source, "max_triangles", len(faces), max_triangles, "in the mesh file")
    if declared and declared != units:
        warns.append(
            f"{source}: the file declares its unit as {declared}, but its numbers are read as {units} "
            f"(units={units!r}); pass the right units if the size looks wrong"
        )
    _check_finite(vertices, source)
    _check_indices(vertices, faces, source)
    vertices = vertices * UNIT_SCALE[units]
    _check_range(vertices, source)
    vertices, faces, orig = _clean(vertices, faces, tolerances, source, warns)
    if len(faces) == 0:
        raise ReadError("expected a solid, found only degenerate triangles (zero area or a vertex used twice)", path=source)
    pieces = _pieces(vertices, faces, orig)
    bodies, strays = _bodies(pieces)
    if strays:
        ntri = sum(len(s.faces) for s in strays)
        warns.append(
            f"{source}: dropped {len(strays)} stray open piece(s) ({ntri} triangles, under "
            f"{STRAY_AREA_FRACTION:.0%} of the largest piece's area)"
        )
    if solid is None:
        if len(bodies) > 1:
            none_closed = not any(b.closed for b in bodies)
            raise ReadError(
                f"expected one solid, found {len(bodies)} disconnected bodies"
                + (" (none of them a closed surface)" if none_closed else "")
                + "; pick one with solid=N (--solid N):\n"
                + _body_list(bodies),
                path=source,
            )
        chosen = bodies[0]
    else:
        if solid > len(bodies):
            raise ReadError(
                f"solid={solid}, but the file holds {len(bodies)} bod{'y' if len(bodies) == 1 else 'ies'}:\n" + _body_list(bodies),
                path=source,
            )
        chosen = bodies[solid - 1]
    read_seconds = time.perf_counter() - t0
    # the body's triangles are clean already: only drop the other bodies' vertices
    body = _unreferenced_removed(vertices, faces[chosen.faces])
    part = _part_from_clean_mesh(
        *body,
        name=p.stem,
        source=source,
        format=fmt,
        units=units,
        tolerances=tolerances,
        warnings=warns,
        counts={"bodies": len(bodies)},
        t0=time.perf_counter(),
        max_faces=max_faces,
    )
    meta = dict(part.meta)
    timings = dict(meta.get("timings", {}))
    timings["read"] = read_seconds + float(timings.get("read", 0.0))
    meta["timings"] = timings
    meta["body"] = solid or 1
    return replace(part, meta=meta)


def part_from_mesh(
    vertices,
    faces,
    *,
    name: str,
    source: str,
    format: str,
    units: str,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    warnings: Sequence[str] = (),
    counts=None,
) -> Part:
    """Segment a closed triangle mesh into regions and build a :class:`Part`.

    vertices : (n, 3) float, mm.  faces : (m, 3) int, indices into vertices.
    The mesh is cleaned and, if needed, repaired (each repair adds a warning to the
    given ``warnings``); it must be one closed solid (several closed shells are taken
    as one solid, e.g. a body and its cavities).  ``counts`` are merged into the
    part's counts (vertices, triangles, regions, shells, bodies).

    part.meta: ``timings`` {"read": s cleaning and repair, "faces": s segmentation},
    ``cylinders`` {region: fit data}, ``mesh`` {zero-area slivers kept, …}.
    """
    tol = tolerances
    t0 = time.perf_counter()
    warns = list(warnings)
    V = np.asarray(vertices, dtype=float).reshape(-1, 3)
    F = np.asarray(faces).reshape(-1, 3)
    if len(F) == 0:
        raise ReadError("expected a triangle mesh, found no triangles", path=source)
    if not np.issubdtype(F.dtype, np.integer):
        raise ReadError("triangle vertex indices must be integers", path=source)
    F = F.astype(np.int64)
    _check_indices(V, F, source)
    _check_finite(V, source)
    _check_range(V, source)
    V, F, _orig = _clean(V, F, tol, source, warns)
    if len(F) == 0:
        raise ReadError("expected a solid, found only degenerate triangles (zero area or a vertex used twice)", path=source)
    return _part_from_clean_mesh(
        V, F, name=name, source=source, format=format, units=units, tolerances=tol, warnings=warns, counts=counts, t0=t0
    )


def _part_from_clean_mesh(V, F, *, name, source, format, units, tolerances, warnings, counts, t0, max_faces=None) -> Part:
    """part_from_mesh after cleaning: close, segment, build the part."""
    tol = tolerances
    warns = list(warnings)
    V, F, info = _close(V, F, tol, source, warns)
    t1 = time.perf_counter()
    seg = _segment(V, F, tol)
    if max_faces:
        from ..limits import check_count

        check_count(source, "max_faces", len(seg.kinds), max_faces, "regions found in the mesh")
    faces_out, tri_face, cyl_meta = _build_faces(V, F, seg, tol)
    t2 = time.perf_counter()
    all_counts = {
        "vertices": len(V),
        "triangles": len(F),
        "regions": len(faces_out),
        "shells": info["shells"],
        "bodies": 1,
    }
    all_counts.update(dict(counts or {}))
    return make_part(
        name=name,
        source=source,
        format=format,
        units=units,
        counts=all_counts,
        faces=faces_out,
        vertices=V,
        triangles=F,
        triangle_face=tri_face,
        warnings=warns,
        meta={
            "timings": {"read": t1 - t0, "faces": t2 - t1},
            "cylinders": cyl_meta,
            "mesh": {"zero_area_kept": int(seg.degenerate.sum())},
        },
        tolerances=tol,
    )


# -- loading ------------------------------------------------------------------------------


def _unpacked_check(data: bytes, source: str, max_file_mb: float | None) -> None:
    """A 3MF package is a zip: its members' unpacked size counts against --max-file-mb
    (a 3 MB package can unpack to 3 GB), read from the zip's directory before unpacking."""
    import zipfile

    from ..limits import _how_to_raise

    try:
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            total = sum(max(0, i.file_size) for i in z.infolist())
    except (zipfile.BadZipFile, OSError, ValueError, EOFError):
        return  # not a zip: trimesh's parser says what is wrong
    if max_file_mb and total > max_file_mb * 2**20:
        from ..errors import LimitError

        raise LimitError(f"{source}: the package unpacks to {total / 2**20:.4g} MiB, over the limit of {max_file_mb:g} "
                         f"MiB; {_how_to_raise('max_file_mb')}")


def _external_buffers(tree: dict, path: Path, source: str, max_file_mb: float | None) -> None:
    """A glTF file's external buffers and images go through the input gate: regular files
    only (a pipe next to the file would be read forever), their sizes within the limit."""
    from ..gate import check_regular

    total = 0
    sizes: list[tuple[int, str]] = []
    for key in ("buffers", "images"):
        items = tree.get(key) or []
        for item in items if isinstance(items, list) else []:
            uri = item.get("uri") if isinstance(item, dict) else None
            if not isinstance(uri, str) or uri.startswith("data:"):
                continue
            ref = path.parent / uri
            st = check_regular(ref, f"glTF {key[:-1]}", lambda m: ReadError(f"{key[:-1]} {uri!r}: {m}", path=source))
            total += st.st_size
            sizes.append((st.st_size, uri))
            declared = item.get("byteLength")
            if key == "buffers" and isinstance(declared, int) and st.st_size < declared:
                raise ReadError(f"buffer {uri!r}: {'empty' if st.st_size == 0 else f'{st.st_size} bytes'}, shorter than "
                                f"the {declared} bytes the glTF declares (byteLength)", path=source)
    if max_file_mb and total > max_file_mb * 2**20:
        from ..errors import LimitError
        from ..limits import _how_to_raise

        largest = ", ".join(f"{uri!r} {n / 2**20:.4g} MiB" for n, uri in sorted(sizes, reverse=True)[:3])
        raise LimitError(f"{source}: its external buffers are {total / 2**20:.4g} MiB ({largest}), over the limit of "
                         f"{max_file_mb:g} MiB; {_how_to_raise('max_file_mb')}")


def _load(path: Path, fmt: str, max_file_mb: float | None = None) -> tuple[np.ndarray, np.ndarray, str | None, list[str]]:
    """(vertices (n, 3) float in file units, faces (m, 3) int, declared unit or None, warnings)."""
    import trimesh

    source = str(path)
    what = MESH_FORMATS[fmt]
    if not path.exists():
        raise ReadError(f"no such file (expected {what})", path=source)
    if path.is_dir():
        raise ReadError(f"this is a folder, not {what}", path=source)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ReadError(f"cannot read the file ({exc.strerror or exc})", path=source) from None
    if not data.strip():
        raise ReadError(f"the file is empty; expected {what}", path=source)
    file_obj: object = io.BytesIO(data)
    if fmt == "stl":
        n = int.from_bytes(data[80:84], "little") if len(data) >= 84 else -1
        if len(data) != 84 + 50 * n:
            text = _text(data)
            if text is None or not text.lstrip().lower().startswith("solid"):
                raise ReadError(
                    f"expected {what}, found neither a binary STL (84-byte header then 50 bytes per "
                    f"triangle: {len(data)} bytes does not fit the {n if n >= 0 else 'missing'} triangles it declares) "
                    "nor an ASCII STL (text starting with 'solid')",
                    path=source,
                )
            file_obj = io.BytesIO(text.encode("utf-8"))
    elif fmt in ("obj", "off"):
        text = _text(data)
        if text is None:
            raise ReadError(f"expected {what} (text), found binary data", path=source)
        file_obj = io.BytesIO(text.encode("utf-8"))
    elif fmt == "gltf":
        text = _text(data)
        try:
            tree = json.loads(text) if text is not None else None
        except ValueError:
            tree = None
        if not isinstance(tree, dict):
            raise ReadError(f"expected {what} (a JSON document), found something that is not JSON", path=source)
        _external_buffers(tree, path, source, max_file_mb)
        file_obj = source  # external buffers resolve relative to the file
    elif fmt in ("glb", "3mf", "ply"):
        if fmt == "3mf":
            _unpacked_check(data, source, max_file_mb)
        file_obj = io.BytesIO(data)
    try:
        # glTF materials are never used, and loading them decodes every texture: a small
        # GLB can hold a PNG that decodes to gigabytes (issue 20's decompression bound)
        extra = {"skip_materials": True} if fmt in ("glb", "gltf") else {}
        scene = trimesh.load_scene(file_obj, file_type=fmt, process=False, **extra)
        geoms = scene.dump()
    except ReadError:
        raise
    except Exception as exc:  # noqa: BLE001 - any parser failure is the file's fault
        text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise ReadError(f"expected {what}, but it could not be parsed ({type(exc).__name__}{': ' + text[:200] if text else ''})", path=source) from None
    vs, fs, others = [], [], []
    offset = 0
    for g in geoms:
        if isinstance(g, trimesh.Trimesh) and len(g.faces) > 0:
            v = np.asarray(g.vertices, dtype=float)
            f = np.asarray(g.faces, dtype=np.int64)
            if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
                # trimesh's text parsers take the columns from the first line: one vertex
                # line short of a coordinate gives every vertex two
                raise ReadError(
                    f"expected {what} with 3 coordinates per vertex and 3 vertices per triangle, found "
                    f"vertices of shape {v.shape} and triangles of shape {f.shape} (a line short of a number?)",
                    path=source,
                )
            vs.append(v)
            fs.append(f + offset)
            offset += len(v)
        else:
            others.append(type(g).__name__)
    if not fs:
        found = f"only {', '.join(sorted(set(others)))}" if others else "an empty scene"
        raise ReadError(f"expected {what} with triangles, found no triangle geometry ({found})", path=source)
    warns: list[str] = []
    if others:
        warns.append(f"{source}: ignored {len(others)} non-mesh geometr{'y' if len(others) == 1 else 'ies'} ({', '.join(sorted(set(others)))})")
    declared = None
    units = getattr(scene, "units", None)
    if isinstance(units, str):
        declared = _UNIT_WORDS.get(units.strip().lower())
    return np.vstack(vs), np.vstack(fs), declared, warns


def _binary_stl_triangles(path: Path) -> int:
    """The triangle count a binary STL's header declares (0 when it is not one)."""
    try:
        size = path.stat().st_size
        with path.open("rb") as fh:
            head = fh.read(84)
    except OSError:
        return 0
    n = int.from_bytes(head[80:84], "little") if len(head) == 84 else -1
    return n if n >= 0 and size == 84 + 50 * n else 0


def _text(data: bytes) -> str | None:
    if b"\x00" in data[:4096]:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def _check_indices(V: np.ndarray, F: np.ndarray, source: str) -> None:
    if len(F) and (F.min() < 0 or F.max() >= len(V)):
        bad = int(F.max() if F.max() >= len(V) else F.min())
        raise ReadError(f"a triangle refers to vertex {bad}, but there are only {len(V)} vertices", path=source)


def _check_finite(V: np.ndarray, source: str) -> None:
    bad = ~np.isfinite(V).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ReadError(
            f"expected finite vertex coordinates, found {int(bad.sum())} vertices with NaN or infinity "
            f"(the first is vertex {i}: {V[i].tolist()})",
            path=source,
        )


def _check_range(V: np.ndarray, source: str) -> None:
    """Coordinates beyond ±MAX_COORD_MM (as in the flat reader) overflow the geometry (squared lengths, k-d trees)."""
    bad = ~(np.abs(V) <= MAX_COORD_MM).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ReadError(
            f"expected vertex coordinates within ±{MAX_COORD_MM:g} mm, found {int(bad.sum())} vertices out of range "
            f"(the first is vertex {i}: {V[i].tolist()} mm)",
            path=source,
        )


# -- edge table -----------------------------------------------------------------------------


def _trimesh(V: np.ndarray, F: np.ndarray):
    """A trimesh.Trimesh of exactly these vertices and triangles (no processing)."""
    import trimesh

    return trimesh.Trimesh(vertices=V, faces=F, process=False, validate=False)


@dataclass
class _Edges:
    """Undirected edges of a triangle list, from trimesh's edge tables.

    directed : (3m, 2) the directed edge of slot k of face f at row 3f+k: (F[f,k], F[f,k+1]).
    eid : (3m,) undirected edge id of each directed edge.  counts : (E,) uses per edge.
    pa, pb : (p,) rows of ``directed`` that pair on a manifold (2-use) edge.
    """

    directed: np.ndarray
    eid: np.ndarray
    counts: np.ndarray
    pa: np.ndarray
    pb: np.ndarray

    @property
    def bad(self) -> int:
        return int(np.count_nonzero(self.counts != 2))


def _edges(V: np.ndarray, F: np.ndarray) -> _Edges:
    from trimesh.grouping import group_rows

    mesh = _trimesh(V, F)
    eid = np.asarray(mesh.edges_unique_inverse, dtype=np.int64)
    pairs = group_rows(mesh.edges_sorted, require_count=2).reshape(-1, 2)
    return _Edges(np.asarray(mesh.edges), eid, np.bincount(eid, minlength=len(mesh.edges_unique)), pairs[:, 0], pairs[:, 1])


def _zero_area(mesh, tol: Tolerances) -> np.ndarray:
    """(m,) bool: triangles of zero area, trimesh's ``nondegenerate_faces`` negated at a
    height of ``DEGENERATE_HEIGHT_FRACTION × linear_mm``."""
    return ~mesh.nondegenerate_faces(height=tol.linear_mm * DEGENERATE_HEIGHT_FRACTION)


def _unique_pairs(p: np.ndarray) -> np.ndarray:
    """The distinct rows of an (n, 2) int array, sorted."""
    return np.unique(np.asarray(p, dtype=np.int64).reshape(-1, 2), axis=0)


# -- cleaning -------------------------------------------------------------------------------


def _clean(V: np.ndarray, F: np.ndarray, tol: Tolerances, source: str, warns: list[str]):
    """Merge coincident vertices, drop degenerate and duplicate triangles, drop unused vertices.

    Returns (V, F, orig): orig[i] is the index in the input of the i-th kept triangle.
    """
    orig = np.arange(len(F))
    # coincident vertices (STL stores every triangle's corners separately): trimesh's
    # merge_vertices (equal to 1e-8 mm, numbered by first occurrence, unused ones dropped)
    mesh = _trimesh(V + 0.0, F)  # -0.0 → 0.0
    mesh.merge_vertices()
    V, F = np.array(mesh.vertices, dtype=float), np.array(mesh.faces, dtype=np.int64)

    F, orig = _drop_bad_triangles(V, F, orig, tol, source, warns)

    if not _trimesh(V, F).is_watertight:
        # vertices closer than linear_mm are the same point: close cracks.  Not trimesh's
        # merge_vertices(digits_vertex=…): it rounds to a grid, and two points 0.004 mm
        # apart on either side of a grid line stay apart
        # (test_mesh_reader.py::test_trimesh_rounding_merge_leaves_a_crack_open)
        e = _edges(V, F)
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components
        from scipy.spatial import cKDTree

        pairs = cKDTree(V).query_pairs(tol.linear_mm, output_type="ndarray")
        if len(pairs):
            g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(V), len(V)))
            _, lab = connected_components(g, directed=False)
            rep = np.full(lab.max() + 1, len(V), dtype=np.int64)
            np.minimum.at(rep, lab, np.arange(len(V)))
            F2 = rep[lab][F]
            F2, orig2 = _drop_bad_triangles(V, F2, orig, tol, source, [], quiet=True)
            if len(F2) and _edges(V, F2).bad < e.bad:
                merged = len(V) - len(np.unique(rep[lab]))
                warns.append(
                    f"{source}: merged {merged} vertices lying within {tol.linear_mm:g} mm of another "
                    f"to close cracks ({len(F) - len(F2)} triangles collapsed)"
                )
                F, orig = F2, orig2
    return (*_unreferenced_removed(V, F), orig)


def _unreferenced_removed(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(V, F) without the vertices no triangle uses (trimesh's, vertex order kept)."""
    mesh = _trimesh(V, F)
    mesh.remove_unreferenced_vertices()
    return np.array(mesh.vertices, dtype=float), np.array(mesh.faces, dtype=np.int64)


def _drop_bad_triangles(V, F, orig, tol: Tolerances, source: str, warns: list[str], quiet: bool = False):
    """Remove triangles with a repeated vertex, duplicates, and zero-area triangles
    (unless removing the latter opens the surface: T-junction slivers are kept)."""
    repeated = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
    if repeated.any():
        if not quiet:
            warns.append(f"{source}: removed {int(repeated.sum())} degenerate triangles (a vertex used twice)")
        F, orig = F[~repeated], orig[~repeated]
    if len(F) == 0:
        return F, orig
    keep = _trimesh(V, F).unique_faces()  # the first of each set of duplicates
    if not keep.all():
        if not quiet:
            warns.append(f"{source}: removed {int(len(F) - keep.sum())} duplicate triangles")
        F, orig = F[keep], orig[keep]
    zero = _zero_area(_trimesh(V, F), tol)
    if zero.any() and not zero.all():
        before = _edges(V, F).bad
        after = _edges(V, F[~zero]).bad
        if after <= before:
            if not quiet:
                warns.append(f"{source}: removed {int(zero.sum())} zero-area triangles")
            F, orig = F[~zero], orig[~zero]
    return F, orig


# -- bodies -----------------------------------------------------------------------------------


@dataclass
class _Piece:
    faces: np.ndarray  # indices into the cleaned triangle list
    first: int  # lowest input triangle index (file order)
    closed: bool
    volume: float  # signed, mm³ (meaningful when closed)
    area: float
    lo: np.ndarray
    hi: np.ndarray
    cavities: list = None  # type: ignore[assignment]


def _components(V: np.ndarray, F: np.ndarray, e: _Edges | None = None) -> np.ndarray:
    """(m,) label of each triangle's edge-connected component (non-manifold edges connect too).

    Hand-written: trimesh's components (``graph.connected_component_labels`` of
    ``face_adjacency``, ``split``) join triangles only across edges shared by exactly
    two, so two boxes sharing an edge would be two bodies rather than one non-manifold
    surface (test_mesh_reader.py::test_trimesh_components_split_at_a_non_manifold_edge).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    m = len(F)
    e = e or _edges(V, F)
    ne = len(e.counts)
    rows = np.repeat(np.arange(m), 3)
    cols = m + e.eid
    g = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(m + ne, m + ne))
    _, lab = connected_components(g, directed=False)
    return _relabel(lab[:m])  # numbered by first triangle


def _pieces(V: np.ndarray, F: np.ndarray, orig: np.ndarray) -> list[_Piece]:
    e = _edges(V, F)
    lab = _components(V, F, e)
    n = int(lab.max()) + 1
    badedge = e.counts[e.eid] != 2  # per directed edge
    open_ = np.zeros(n, dtype=bool)
    np.logical_or.at(open_, np.repeat(lab, 3), badedge)
    mesh = _trimesh(V, F)
    # signed volume per piece: trimesh's per-triangle volume integrand (its mass_properties)
    vol = np.bincount(lab, np.einsum("ij,ij->i", mesh.triangles[:, 0], mesh.triangles_cross) / 6.0, minlength=n)
    area = np.bincount(lab, mesh.area_faces, minlength=n)
    order = np.argsort(lab, kind="stable")
    splits = np.searchsorted(lab[order], np.arange(n + 1))
    out = []
    for i in range(n):
        idx = order[splits[i] : splits[i + 1]]
        pts = V[F[idx].reshape(-1)]
        out.append(
            _Piece(
                faces=idx, first=int(orig[idx].min()), closed=not open_[i], volume=float(vol[i]), area=float(area[i]),
                lo=pts.min(axis=0), hi=pts.max(axis=0), cavities=[],
            )
        )
    out.sort(key=lambda p: p.first)
    return out


def _bodies(pieces: list[_Piece]) -> tuple[list[_Piece], list[_Piece]]:
    """Bodies in file order (cavity shells folded into their body) and stray open pieces."""
    if len(pieces) == 1:
        return pieces, []
    largest = max(p.area for p in pieces)
    strays = [p for p in pieces if not p.closed and p.area < STRAY_AREA_FRACTION * largest]
    rest = [p for p in pieces if not (not p.closed and p.area < STRAY_AREA_FRACTION * largest)]
    outer = [p for p in rest if p.closed and p.volume > 0]
    bodies = []
    for p in rest:
        if p.closed and p.volume < 0:
            hosts = [q for q in outer if np.all(q.lo < p.lo) and np.all(q.hi > p.hi)]
            if hosts:
                host = min(hosts, key=lambda q: q.volume)
                host.cavities.append(p)
                continue
        bodies.append(p)
    merged = []
    for b in bodies:
        if b.cavities:
            faces = np.concatenate([b.faces] + [c.faces for c in b.cavities])
            merged.append(replace(b, faces=faces, volume=b.volume + sum(c.volume for c in b.cavities)))
        else:
            merged.append(b)
    return merged, strays


def _body_list(bodies: list[_Piece], limit: int = 10) -> str:
    lines = []
    for i, b in enumerate(bodies[:limit], start=1):
        size = b.hi - b.lo
        vol = f"volume {abs(b.volume):.6g} mm³" if b.closed else "open surface (no volume)"
        lines.append(
            f"  {i}: {vol}, size {size[0]:.4g} × {size[1]:.4g} × {size[2]:.4g} mm, "
            f"at ({b.lo[0]:.4g}, {b.lo[1]:.4g}, {b.lo[2]:.4g}) mm, {len(b.faces)} triangles"
        )
    if len(bodies) > limit:
        lines.append(f"  … and {len(bodies) - limit} more")
    return "\n".join(lines)


# -- closing --------------------------------------------------------------------------------------


def _close(V: np.ndarray, F: np.ndarray, tol: Tolerances, source: str, warns: list[str]):
    """Make the mesh closed, consistently wound and outward; ReadError when impossible.

    trimesh checks it (``is_watertight``, ``is_winding_consistent``), re-orients it
    (``repair.fix_winding``) and gives its volume; the holes are filled by
    :func:`_fill_holes`.
    """
    import trimesh

    mesh = _trimesh(V, F)
    if not mesh.is_watertight:
        e = _edges(V, F)
        if np.any(e.counts > 2):
            raise ReadError(_not_closed_message(V, e, "it has non-manifold edges, which cannot be repaired"), path=source)
        V, F, holes, added = _fill_holes(V, F, e, tol, source)
        mesh = _trimesh(V, F)
        if not mesh.is_watertight:
            raise ReadError(_not_closed_message(V, _edges(V, F), "filling its holes did not close it"), path=source)
        warns.append(f"{source}: the surface was open; filled {holes} hole(s) with {added} triangles")
    if not mesh.is_winding_consistent:
        trimesh.repair.fix_winding(mesh)
        F2 = np.array(mesh.faces, dtype=np.int64)
        flipped = int(np.count_nonzero(np.any(F2 != F, axis=1)))
        F = F2
        mesh = _trimesh(V, F)
        if not mesh.is_winding_consistent:
            raise ReadError(
                "expected an orientable closed surface, found triangles whose winding cannot be made "
                "consistent (a one-sided or self-overlapping surface)",
                path=source,
            )
        warns.append(f"{source}: re-oriented {flipped} triangles whose winding disagreed with their neighbours")
    lab = _components(V, F)
    with np.errstate(invalid="ignore", divide="ignore"):  # trimesh divides by a zero volume for the centre
        vol = float(mesh.volume)
    size = float(np.max(V.max(axis=0) - V.min(axis=0))) if len(V) else 0.0
    tiny = tol.linear_mm * max(size, tol.linear_mm) ** 2 * 1e-6
    if not math.isfinite(vol) or abs(vol) <= tiny:
        raise ReadError(f"expected a solid, found a closed surface that encloses no volume ({vol:.3g} mm³)", path=source)
    if vol < 0:
        F = F[:, ::-1].copy()
        warns.append(f"{source}: the mesh was inside out (its triangles faced inward, volume {vol:.6g} mm³); flipped")
    return V, F, {"shells": int(lab.max()) + 1}


def _not_closed_message(V: np.ndarray, e: _Edges, why: str) -> str:
    boundary = np.flatnonzero(e.counts == 1)
    nonman = np.flatnonzero(e.counts > 2)
    # one directed edge per problem edge
    first_row = np.full(len(e.counts), -1, dtype=np.int64)
    first_row[e.eid[::-1]] = np.arange(len(e.eid))[::-1]
    bad = np.concatenate([boundary, nonman])
    rows = first_row[bad]
    mids = (V[e.directed[rows, 0]] + V[e.directed[rows, 1]]) / 2
    lo, hi = mids.min(axis=0), mids.max(axis=0)
    where = ", ".join(f"{ax} {a:.4g}…{b:.4g}" if abs(b - a) > 1e-9 else f"{ax} {a:.4g}" for ax, a, b in zip("xyz", lo, hi))
    a, b = V[e.directed[rows[0], 0]], V[e.directed[rows[0], 1]]
    return (
        f"expected a closed (watertight) surface, found {len(boundary)} open boundary edges (used by one triangle) "
        f"and {len(nonman)} non-manifold edges (used by three or more), around {where} mm "
        f"(e.g. the edge from ({a[0]:.4g}, {a[1]:.4g}, {a[2]:.4g}) to ({b[0]:.4g}, {b[1]:.4g}, {b[2]:.4g})); "
        f"{why}; a mesh needs to be closed to have a volume"
    )


def _fill_holes(V: np.ndarray, F: np.ndarray, e: _Edges, tol: Tolerances, source: str):
    """Close flat holes with a constrained Delaunay triangulation of each boundary loop.

    Hand-written: ``trimesh.repair.fill_holes`` fills only holes of three or four edges,
    and leaves a flat pentagonal hole open
    (test_mesh_reader.py::test_trimesh_fill_holes_leaves_a_pentagon_hole_open).
    """
    import shapely
    from shapely.geometry import Polygon

    rows = np.flatnonzero(e.counts[e.eid] == 1)
    starts = e.directed[rows, 0]
    ends = e.directed[rows, 1]
    loops = _chain_loops(starts, ends, V, None)
    new = []
    for loop, closed in loops:
        if not closed or len(loop) < 3:
            raise ReadError(_not_closed_message(V, e, "its boundary does not form closed loops"), path=source)
        idx = np.asarray(loop)
        pts = V[idx]
        c = pts.mean(axis=0)
        _, _, vt = np.linalg.svd(pts - c)
        n = vt[2]
        dev = float(np.max(np.abs((pts - c) @ n)))
        if dev > tol.linear_mm and len(loop) == 4:
            # a bent quadrilateral: two triangles across its shorter diagonal
            d02 = float(np.linalg.norm(pts[0] - pts[2]))
            d13 = float(np.linalg.norm(pts[1] - pts[3]))
            a, b, c_, d = (int(i) for i in idx)
            quad = [[a, b, c_], [a, c_, d]] if d02 <= d13 else [[b, c_, d], [b, d, a]]
            new.extend(tri[::-1] for tri in quad)  # opposite to the boundary's direction
            continue
        if dev > tol.linear_mm and len(loop) > 3:
            raise ReadError(
                _not_closed_message(V, e, f"a hole of {len(loop)} edges is not flat (it is {dev:.3g} mm off a plane), so it is not filled"),
                path=source,
            )
        u, v = plane_basis(n)
        xy = np.column_stack([(pts - c) @ u, (pts - c) @ v])
        poly = Polygon(xy)
        if not poly.is_valid or poly.area <= 0:
            raise ReadError(_not_closed_message(V, e, "a hole's boundary crosses itself, so it is not filled"), path=source)
        lookup = {(float(x), float(y)): int(i) for (x, y), i in zip(xy, idx)}
        signed = 0.5 * float(np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - np.roll(xy[:, 0], -1) * xy[:, 1]))
        for g in getattr(shapely.constrained_delaunay_triangles(poly), "geoms", []):
            tri_xy = np.asarray(g.exterior.coords)[:3]
            try:
                tri = [lookup[(float(x), float(y))] for x, y in tri_xy]
            except KeyError:
                raise ReadError(_not_closed_message(V, e, "a hole could not be triangulated"), path=source) from None
            ta = 0.5 * ((tri_xy[1, 0] - tri_xy[0, 0]) * (tri_xy[2, 1] - tri_xy[0, 1]) - (tri_xy[2, 0] - tri_xy[0, 0]) * (tri_xy[1, 1] - tri_xy[0, 1]))
            # the patch must run opposite to the boundary half-edges
            if (ta > 0) == (signed > 0):
                tri = tri[::-1]
            new.append(tri)
    if not new:
        return V, F, 0, 0
    return V, np.vstack([F, np.asarray(new, dtype=np.int64)]), len(loops), len(new)


def _chain_loops(starts: np.ndarray, ends: np.ndarray, V: np.ndarray, basis):
    """Chain directed edges (start → end) into loops of vertex indices.

    Hand-written: ``trimesh.Trimesh.outline`` breaks a region's boundary pinched at a
    vertex into open pieces
    (test_mesh_reader.py::test_trimesh_outline_breaks_a_loop_pinched_at_a_vertex).

    At a vertex with several unused outgoing edges, when ``basis`` (u, v) of a plane is
    given, take the one that turns most to the left (the smallest clockwise angle from
    the way back), which keeps each loop simple; otherwise the first.
    Returns [(vertex list, closed?)].
    """
    out = defaultdict(list)
    for k, s in enumerate(starts.tolist()):
        out[s].append(k)
    used = [False] * len(starts)
    ends_l = ends.tolist()
    starts_l = starts.tolist()
    loops = []
    for e0 in range(len(starts_l)):
        if used[e0]:
            continue
        loop = []
        cur = e0
        closed = False
        while True:
            used[cur] = True
            loop.append(starts_l[cur])
            v = ends_l[cur]
            if v == starts_l[e0]:
                closed = True
                break
            cands = [k for k in out[v] if not used[k]]
            if not cands:
                break
            if len(cands) > 1 and basis is not None:
                u, w = basis
                back = V[starts_l[cur]] - V[v]
                b_ang = math.atan2(float(back @ w), float(back @ u))
                best, best_cw = cands[0], 10.0
                for k in cands:
                    d = V[ends_l[k]] - V[v]
                    ang = math.atan2(float(d @ w), float(d @ u))
                    cw = (b_ang - ang) % (2 * math.pi)
                    if cw < best_cw:
                        best, best_cw = k, cw
                cur = best
            else:
                cur = cands[0]
        loops.append((loop, closed))
    return loops


# ===================================================================================== segmentation


@dataclass
class _Segmentation:
    """Regions of a mesh: kind and data per region, region per triangle."""

    region: np.ndarray  # (m,) region index per triangle (final, sorted by first triangle)
    kinds: list[str]
    cylinders: dict  # region index → fit dict
    normals: np.ndarray  # (m, 3) triangle unit normals (0 for degenerate)
    dbl: np.ndarray  # (m,) twice the triangle areas
    degenerate: np.ndarray  # (m,) bool
    adjacency: tuple  # (fa, fb, slot_a, slot_b) manifold face pairs


def _segment(V: np.ndarray, F: np.ndarray, tol: Tolerances) -> _Segmentation:
    """The regions (see the module's docstring).

    Hand-written: ``trimesh.Trimesh.facets`` groups coplanar neighbours by the angle
    between each pair only, so on a finely tessellated cylinder (2000 sections) it makes
    the whole side one "planar" facet; here a triangle must also lie within the
    tolerances of its region's plane
    (test_mesh_reader.py::test_trimesh_facets_drift_on_a_fine_cylinder).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    m = len(F)
    e = _edges(V, F)
    fa, fb = e.pa // 3, e.pb // 3
    sa, sb = e.pa % 3, e.pb % 3
    mesh = _trimesh(V, F)
    A = np.array(mesh.area_faces)
    N = np.array(mesh.face_normals)  # zero where degenerate
    degen = _zero_area(mesh, tol)
    cos_ang = math.cos(math.radians(tol.angular_deg))
    lin = tol.linear_mm
    tri = V[F]  # (m, 3, 3)

    # -- 1. exactly-flat patches ------------------------------------------------------------
    ua = F[fa, (sa + 2) % 3]  # the vertex of fa not on the shared edge
    ub = F[fb, (sb + 2) % 3]
    va = F[fa, sa]
    cosab = np.einsum("ij,ij->i", N[fa], N[fb])
    off_b = np.abs(np.einsum("ij,ij->i", V[ub] - V[va], N[fa]))
    off_a = np.abs(np.einsum("ij,ij->i", V[ua] - V[va], N[fb]))
    tight = (
        ~degen[fa] & ~degen[fb]
        & (cosab >= math.cos(math.radians(tol.angular_deg * TIGHT_FRACTION)))
        & (off_a <= lin) & (off_b <= lin)
    )
    g = coo_matrix((np.ones(int(tight.sum())), (fa[tight], fb[tight])), shape=(m, m))
    _, lab = connected_components(g, directed=False)
    lab = _relabel(lab)
    good = ~degen
    # validate each patch against its own plane; a patch that drifts is split into triangles
    nrm, off, _, _ = _plane_stats(lab, N, A, tri, good)
    dev, cmin = _plane_fit_quality(lab, nrm, off, N, tri, good)
    bad_patch = (dev > lin) | (cmin < cos_ang)
    if bad_patch.any():
        split = bad_patch[lab] & good
        lab = lab.copy()
        lab[split] = lab.max() + 1 + np.arange(int(split.sum()))
        lab = _relabel(lab)
    npatch = int(lab.max()) + 1
    nrm, off, parea, pfirst = _plane_stats(lab, N, A, tri, good)
    pdegen = np.bincount(lab, good.astype(float), minlength=npatch) == 0  # patches of degenerate triangles only

    # -- 2. grow planar regions from the largest patches ---------------------------------------
    cross = (lab[fa] != lab[fb]) & ~pdegen[lab[fa]] & ~pdegen[lab[fb]]
    pa_, pb_ = lab[fa[cross]], lab[fb[cross]]
    cos2 = math.cos(math.radians(min(2 * tol.angular_deg, 90.0)))
    near = np.einsum("ij,ij->i", nrm[pa_], nrm[pb_]) >= cos2 - 1e-12
    pa_, pb_ = pa_[near], pb_[near]
    region_of_patch = np.full(npatch, -1, dtype=np.int64)
    if len(pa_):
        pairs = _unique_pairs(np.concatenate([np.column_stack([pa_, pb_]), np.column_stack([pb_, pa_])]))
        nbr_ptr, nbr = _csr(pairs[:, 0], pairs[:, 1], npatch)
        members_ptr, members = _csr(lab, np.arange(m), npatch)
        cand = np.unique(pairs[:, 0])
        big = float(parea.max()) if len(parea) else 1.0
        keys = cand[np.lexsort((pfirst[cand], -np.round(parea[cand] / big, 9)))].tolist()
        next_id = 0
        # patches of one triangle (most of them on curved surfaces) are tested in plain
        # Python; bigger patches with numpy
        psize = np.diff(members_ptr)
        single = {}
        one = cand[psize[cand] == 1]
        if len(one):
            t1 = members[members_ptr[one]]
            ok1 = good[t1]
            one, t1 = one[ok1], t1[ok1]
            single = dict(zip(one.tolist(), zip(N[t1].tolist(), tri[t1].reshape(-1, 9).tolist())))
        nbr_l = nbr.tolist()
        ptr_l = nbr_ptr.tolist()
        rop = [-1] * npatch
        for s in keys:
            if rop[s] >= 0:
                continue
            rid = next_id
            next_id += 1
            rop[s] = rid
            n_s, d_s = nrm[s], float(off[s])
            nx, ny, nz = (float(x) for x in n_s)
            tested = {s}
            queue = deque(nbr_l[ptr_l[s] : ptr_l[s + 1]])
            while queue:
                k = queue.popleft()
                if k in tested or rop[k] >= 0:
                    continue
                tested.add(k)
                data = single.get(k)
                if data is not None:
                    (a0, a1, a2), p = data
                    ok = (
                        a0 * nx + a1 * ny + a2 * nz >= cos_ang
                        and abs(p[0] * nx + p[1] * ny + p[2] * nz - d_s) <= lin
                        and abs(p[3] * nx + p[4] * ny + p[5] * nz - d_s) <= lin
                        and abs(p[6] * nx + p[7] * ny + p[8] * nz - d_s) <= lin
                    )
                else:
                    idx = members[members_ptr[k] : members_ptr[k + 1]]
                    idx = idx[good[idx]]
                    ok = bool(np.all(N[idx] @ n_s >= cos_ang) and np.all(np.abs(tri[idx].reshape(-1, 3) @ n_s - d_s) <= lin))
                if ok:
                    rop[k] = rid
                    queue.extend(nbr_l[ptr_l[k] : ptr_l[k + 1]])
        region_of_patch = np.asarray(rop, dtype=np.int64)
        rest = np.flatnonzero(region_of_patch < 0)
        region_of_patch[rest] = next_id + np.arange(len(rest))
    else:
        region_of_patch = np.arange(npatch)
    region = region_of_patch[lab]
    region = _attach_degenerate(region, degen, fa, fb, sa, V, F)
    region = _relabel(region)

    # -- 3. cylinders from strips -------------------------------------------------------------------
    nreg = int(region.max()) + 1
    rn, roff, rarea, rfirst = _plane_stats(region, N, A, tri, good)
    adj = (region[fa] != region[fb])
    ra, rb = region[fa[adj]], region[fb[adj]]
    if len(ra):
        rpairs = _unique_pairs(np.column_stack([np.minimum(ra, rb), np.maximum(ra, rb)]))
    else:
        rpairs = np.zeros((0, 2), dtype=np.int64)
    cos_link = math.cos(math.radians(CYL_MAX_FACET_DEG)) - 1e-9
    lc = np.einsum("ij,ij->i", rn[rpairs[:, 0]], rn[rpairs[:, 1]]) if len(rpairs) else np.zeros(0)
    links = rpairs[lc >= cos_link]
    members_ptr, members = _csr(region, np.arange(m), nreg)
    cyl_fits: dict[int, dict] = {}
    cyl_of_region = np.full(nreg, -1, dtype=np.int64)
    next_cyl = 0
    if len(links):
        chains = _Chains(links, rn, nreg, tol)
        ctx = _CylContext(V, F, N, A, good, members_ptr, members, rn, tol, chains)
        taken = np.zeros(nreg, dtype=bool)
        for group, glinks in chains.groups():
            keep = ~taken[glinks[:, 0]] & ~taken[glinks[:, 1]]
            whole = bool(keep.all())
            if not whole:
                glinks = glinks[keep]
                group = np.unique(glinks.reshape(-1))
            for accepted, fit in _cylinders_in_group(group, glinks, ctx, rfirst, connected=whole):
                cid = next_cyl
                next_cyl += 1
                cyl_fits[cid] = fit
                cyl_of_region[accepted] = cid
                taken[accepted] = True

        # smooth patches left over that lie on one cylinder as a whole: any tessellation,
        # including twisted ones whose triangles do not pair into strips
        free = cyl_of_region < 0
        pl = links[free[links[:, 0]] & free[links[:, 1]]]
        if len(pl):
            g = coo_matrix((np.ones(len(pl)), (pl[:, 0], pl[:, 1])), shape=(nreg, nreg))
            _, comp = connected_components(g, directed=False)
            sizes = np.bincount(comp[free], minlength=int(comp.max()) + 1)
            order = np.argsort(comp, kind="stable")
            splits = np.searchsorted(comp[order], np.arange(len(sizes) + 1))
            for c in np.flatnonzero(sizes >= CYL_MIN_FACETS).tolist():
                patch = np.sort(order[splits[c] : splits[c + 1]])
                patch = patch[free[patch]]
                inpatch = np.zeros(nreg, dtype=bool)
                inpatch[patch] = True
                plk = pl[inpatch[pl[:, 0]]]
                for accepted, fit in _cylinders_in_group(patch, plk, ctx, rfirst, connected=True, loose=True):
                    cid = next_cyl
                    next_cyl += 1
                    cyl_fits[cid] = fit
                    cyl_of_region[accepted] = cid

        if len(cyl_fits) > 1:
            _merge_cylinders(cyl_fits, cyl_of_region, rpairs, ctx)

    # -- 4. facets of other smooth surfaces ------------------------------------------------------------
    other = np.zeros(nreg, dtype=bool)
    if len(links):
        la, lb = links[:, 0], links[:, 1]
        deg = np.bincount(np.concatenate([la, lb]), minlength=nreg)
        nmax = np.zeros(nreg)
        np.maximum.at(nmax, la, rarea[lb])
        np.maximum.at(nmax, lb, rarea[la])
        other = (cyl_of_region < 0) & (deg >= 2) & (rarea < SMOOTH_AREA_RATIO * nmax)

    # -- final regions: cylinders merged, smooth "other" facets merged, planes as they are --------------
    rows: list[int] = []
    cols: list[int] = []
    for cid in sorted(cyl_fits):
        mem = np.flatnonzero(cyl_of_region == cid)
        rows.extend([int(mem[0])] * (len(mem) - 1))
        cols.extend(mem[1:].tolist())
    if other.any():
        both = other[links[:, 0]] & other[links[:, 1]]
        rows.extend(links[both, 0].tolist())
        cols.extend(links[both, 1].tolist())
    final = np.arange(nreg)
    if rows:
        g = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(nreg, nreg))
        _, final = connected_components(g, directed=False)
    final_of_tri = _relabel(final[region])
    nfinal = int(final_of_tri.max()) + 1
    map_r2f = np.zeros(nreg, dtype=np.int64)
    map_r2f[region] = final_of_tri
    kinds_f = ["plane"] * nfinal
    fits_f: dict[int, dict] = {}
    for r in np.flatnonzero((cyl_of_region >= 0) | other).tolist():
        f = int(map_r2f[r])
        if cyl_of_region[r] >= 0:
            kinds_f[f] = "cylinder"
            fits_f[f] = cyl_fits[int(cyl_of_region[r])]
        else:
            kinds_f[f] = "other"
    return _Segmentation(
        region=final_of_tri,
        kinds=kinds_f,
        cylinders=fits_f,
        normals=N,
        dbl=2 * A,
        degenerate=degen,
        adjacency=(fa, fb, sa, sb),
    )


def _relabel(lab: np.ndarray) -> np.ndarray:
    """Renumber labels 0…k-1 in order of their first occurrence."""
    _, first, inv = np.unique(lab, return_index=True, return_inverse=True)
    rank = np.empty(len(first), dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(len(first))
    return rank[inv.reshape(-1)]


def _csr(keys: np.ndarray, values: np.ndarray, n: int):
    """Group values by key: (ptr (n+1,), values sorted by key)."""
    order = np.argsort(keys, kind="stable")
    ptr = np.searchsorted(keys[order], np.arange(n + 1))
    return ptr, values[order]


def _plane_stats(lab, N, A, tri, good):
    """Per label: area-weighted unit normal (k, 3), offset (k,), area (k,), first triangle (k,)."""
    k = int(lab.max()) + 1
    w = np.where(good, A, 0.0)
    s = np.column_stack([np.bincount(lab, w * N[:, i], minlength=k) for i in range(3)])
    norm = np.linalg.norm(s, axis=1)
    nrm = np.where(norm[:, None] > 0, s / np.where(norm > 0, norm, 1.0)[:, None], 0.0)
    cen = tri.mean(axis=1)
    area = np.bincount(lab, w, minlength=k)
    proj = np.einsum("ij,ij->i", cen, nrm[lab])
    off = np.bincount(lab, w * proj, minlength=k) / np.where(area > 0, area, 1.0)
    first = np.full(k, len(lab), dtype=np.int64)
    np.minimum.at(first, lab, np.arange(len(lab)))
    return nrm, off, area, first


def _plane_fit_quality(lab, nrm, off, N, tri, good):
    """Per label: the largest vertex distance from its plane and the smallest normal cosine."""
    k = int(lab.max()) + 1
    d = np.abs(np.einsum("ijk,ik->ij", tri, nrm[lab]) - off[lab][:, None]).max(axis=1)
    c = np.einsum("ij,ij->i", N, nrm[lab])
    dev = np.zeros(k)
    cmin = np.ones(k)
    np.maximum.at(dev, lab[good], d[good])
    np.minimum.at(cmin, lab[good], c[good])
    return dev, cmin


def _attach_degenerate(region, degen, fa, fb, sa, V, F):
    """Give each zero-area triangle the region of its neighbour across its longest edge."""
    region = region.copy()
    if not degen.any():
        return region
    region[degen] = -1
    va, vb = F[fa, sa], F[fa, (sa + 1) % 3]
    length = np.linalg.norm(V[va] - V[vb], axis=1)
    for _ in range(len(F)):
        todo = region < 0
        if not todo.any():
            break
        x = np.concatenate([fa, fb])
        y = np.concatenate([fb, fa])
        ln = np.concatenate([length, length])
        sel = todo[x] & (region[y] >= 0)
        if not sel.any():
            region[todo] = region.max() + 1 + np.arange(int(todo.sum()))
            break
        x, y, ln = x[sel], y[sel], ln[sel]
        order = np.lexsort((y, -ln, x))
        x, y = x[order], y[order]
        firsts = np.concatenate([[True], x[1:] != x[:-1]])
        region[x[firsts]] = region[y[firsts]]
    return region


# -- cylinders ------------------------------------------------------------------------------------------


class _Chains:
    """Runs of strips: regions linked (meeting at ≤ CYL_MAX_FACET_DEG) about parallel axes.

    A link between two planar regions a, b has the axis n_a × n_b (their shared edges
    run along it).  Two links that share a region and have parallel axes (within
    ``angular_deg``) continue one run; a run's regions are candidate strips of one
    cylinder.  A region may lie on two runs (a strip of a shaft and of its fillet).
    """

    def __init__(self, links: np.ndarray, rn: np.ndarray, nreg: int, tol: Tolerances):
        self.links = links
        la, lb = links[:, 0], links[:, 1]
        ax = np.cross(rn[la], rn[lb])
        s = np.linalg.norm(ax, axis=1)
        self.has_axis = s >= math.sin(math.radians(0.05))
        self.axes = np.where(self.has_axis[:, None], ax / np.where(s > 0, s, 1.0)[:, None], 0.0)
        self.cos_par = math.cos(math.radians(tol.angular_deg))
        ends = np.concatenate([la, lb])
        lidx = np.concatenate([np.arange(len(la)), np.arange(len(la))])
        self.ptr, self.inc = _csr(ends, lidx, nreg)  # links incident to each region
        self.nreg = nreg

    def groups(self):
        """[(regions, links (k, 2))], largest run first."""
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        L = len(self.links)
        axes = self.axes.tolist()
        has = self.has_axis.tolist()
        ptr = self.ptr.tolist()
        inc = self.inc.tolist()
        cos_par = self.cos_par
        rows, cols = [], []
        for r in range(self.nreg):
            lo, hi = ptr[r], ptr[r + 1]
            if hi - lo < 2:
                continue
            buckets: list[tuple[list[float], int]] = []
            for l in inc[lo:hi]:
                if not has[l]:
                    continue
                a = axes[l]
                for rep, l0 in buckets:
                    if abs(a[0] * rep[0] + a[1] * rep[1] + a[2] * rep[2]) >= cos_par:
                        rows.append(l0)
                        cols.append(l)
                        break
                else:
                    buckets.append((a, l))
        if not rows:
            return []
        g = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(L, L))
        _, comp = connected_components(g, directed=False)
        sizes = np.bincount(comp)
        order = np.argsort(comp, kind="stable")
        splits = np.searchsorted(comp[order], np.arange(len(sizes) + 1))
        out = []
        for c in range(len(sizes)):
            if sizes[c] < 2:
                continue
            lk = self.links[order[splits[c] : splits[c + 1]]]
            regs = np.unique(lk.reshape(-1))
            if len(regs) >= CYL_MIN_FACETS:
                out.append((regs, lk))
        out.sort(key=lambda t: (-len(t[0]), int(t[0][0])))
        return out

    def end_neighbours(self, members: np.ndarray, axis: np.ndarray) -> np.ndarray:
        """Regions the run blends into smoothly (≤ CYL_MAX_FACET_DEG) at its ends: across
        links about another axis (a fillet at a shaft's end; the next band of a sphere)."""
        inside = np.zeros(self.nreg, dtype=bool)
        inside[members] = True
        lk = np.unique(np.concatenate([self.inc[self.ptr[r] : self.ptr[r + 1]] for r in members]))
        a, b = self.links[lk, 0], self.links[lk, 1]
        out = inside[a] != inside[b]
        cross = out & self.has_axis[lk] & (np.abs(self.axes[lk] @ axis) < self.cos_par)
        return np.unique(np.where(inside[a[cross]], b[cross], a[cross]))


class _CylContext:
    def __init__(self, V, F, N, A, good, members_ptr, members, rn, tol, chains: _Chains):
        self.chains = chains
        self.V, self.F, self.N, self.A, self.good = V, F, N, A, good
        self.ptr, self.members = members_ptr, members
        self.rn = rn
        self.tol = tol
        self.sin_ang = math.sin(math.radians(tol.angular_deg))
        self.sin_loose = math.sin(math.radians(CYL_MAX_TILT_DEG))

    def tris(self, regions) -> np.ndarray:
        return np.concatenate([self.members[self.ptr[r] : self.ptr[r + 1]] for r in regions])

    def fit(self, regions, axis=None, loose: bool = False) -> dict | None:
        """Fit a cylinder to regions; None when they do not lie on one (see check)."""
        t = self.tris(regions)
        tg = t[self.good[t]]
        if len(tg) == 0:
            return None
        if axis is None:
            w = np.sqrt(self.A[tg])[:, None] * self.N[tg]
            _, sv, vt = np.linalg.svd(w, full_matrices=False)
            axis = vt[-1]
        axis = _canonical(axis)
        if np.max(np.abs(self.N[tg] @ axis)) > (self.sin_loose if loose else self.sin_ang):
            return None
        vid = np.unique(self.F[t].reshape(-1))
        u, v = plane_basis(axis)
        P = self.V[vid]
        x, y = P @ u, P @ v
        M = np.column_stack([2 * x, 2 * y, np.ones(len(x))])
        try:
            sol, *_ = np.linalg.lstsq(M, x * x + y * y, rcond=None)
        except np.linalg.LinAlgError:
            return None
        cx, cy, c0 = sol
        r2 = c0 + cx * cx + cy * cy
        if not math.isfinite(r2) or r2 <= self.tol.linear_mm**2:
            return None
        r = math.sqrt(r2)
        fit = {"axis": axis, "u": u, "v": v, "cx": float(cx), "cy": float(cy), "radius": r}
        ok, worst, span = self.check(fit, regions, loose=loose)
        if not ok:
            return None
        h = P @ axis
        fit["max_deviation_mm"] = worst
        fit["span_deg"] = span
        fit["length"] = float(h.max() - h.min())
        return fit

    def run_ok(self, members: np.ndarray, fit: dict) -> bool:
        """The rules a fitted run must meet beyond lying on the cylinder.

        At least CYL_MIN_FACETS strips.  A run that blends smoothly at its ends into
        facets about another axis (a filleted shaft or hole, but also any band of a
        tessellated sphere or torus, which lies on a cylinder within tolerance) must be
        at least CYL_END_RATIO times longer along its axis than those end facets are,
        with every vertex within linear_mm of the circle: a shaft is long next to its
        fillet's facets, a band of a torus is as long as the next band.
        """
        if len(members) < CYL_MIN_FACETS:
            return False
        ends = self.chains.end_neighbours(members, fit["axis"])
        if len(ends) == 0:
            return True
        if fit["max_deviation_mm"] > self.tol.linear_mm:
            return False
        t = self.tris(ends)
        h = (self.V[self.F[t]] @ fit["axis"]).reshape(-1, 3)
        lab = np.repeat(np.arange(len(ends)), self.ptr[ends + 1] - self.ptr[ends])
        hi = np.full(len(ends), -np.inf)
        lo = np.full(len(ends), np.inf)
        np.maximum.at(hi, lab, h.max(axis=1))
        np.minimum.at(lo, lab, h.min(axis=1))
        return fit["length"] >= CYL_END_RATIO * float(np.max(hi - lo))

    def check(self, fit, regions, loose: bool = False) -> tuple[bool, float, float]:
        """Do these regions lie on the fitted cylinder?  (ok, worst radial deviation, widest span°).

        Every strip subtends at most CYL_MAX_FACET_DEG about the axis, every vertex lies
        within linear_mm + its strip's sagitta r·(1 − cos(span/2)) of the circle, and
        every triangle's normal is perpendicular to the axis within angular_deg.  With
        ``loose`` (triangles of a twisted tessellation, whose corners alternate between
        the two rims) a triangle may tilt by what its corners' tolerance allows over its
        axial extent h, (linear_mm + sagitta) / h, up to CYL_MAX_TILT_DEG.
        """
        regions = np.asarray(regions, dtype=np.int64)
        counts = self.ptr[regions + 1] - self.ptr[regions]
        t = self.tris(regions)
        lab = np.repeat(np.arange(len(regions)), counts)
        axis, u, v = fit["axis"], fit["u"], fit["v"]
        r = fit["radius"]
        tg = self.good[t]
        tilt = np.abs(self.N[t] @ axis)
        if not loose and tg.any() and np.max(tilt[tg]) > self.sin_ang:
            return False, math.inf, math.inf
        P = self.V[self.F[t]].reshape(-1, 3)
        vl = np.repeat(lab, 3)
        dx, dy = P @ u - fit["cx"], P @ v - fit["cy"]
        rho = np.hypot(dx, dy)
        ang = np.arctan2(dy, dx)
        k = len(regions)
        ref = np.arctan2(np.bincount(vl, np.sin(ang), minlength=k), np.bincount(vl, np.cos(ang), minlength=k))
        rel = (ang - ref[vl] + math.pi) % (2 * math.pi) - math.pi
        hi = np.full(k, -np.inf)
        lo = np.full(k, np.inf)
        np.maximum.at(hi, vl, rel)
        np.minimum.at(lo, vl, rel)
        span = hi - lo
        if np.any(span > math.radians(CYL_MAX_FACET_DEG) + 1e-9):
            return False, math.inf, float(np.degrees(span.max()))
        sag = r * (1 - np.cos(span / 2))
        if loose and tg.any():
            h = np.ptp((P @ axis).reshape(-1, 3), axis=1)
            allowed_tilt = np.minimum(self.sin_loose, self.sin_ang + (self.tol.linear_mm + sag[lab]) / np.maximum(h, 1e-12))
            if np.any(tilt[tg] > allowed_tilt[tg]):
                return False, math.inf, math.inf
        dev = np.abs(rho - r)
        allowed = self.tol.linear_mm + sag
        if np.any(dev > allowed[vl]):
            return False, float(dev.max()), float(np.degrees(span.max()))
        return True, float(dev.max()), float(np.degrees(span.max()))


def _merge_cylinders(fits: dict, cyl_of_region: np.ndarray, rpairs: np.ndarray, ctx: _CylContext) -> None:
    """Join adjacent cylinder regions that lie on one cylinder (pieces of one hole that a
    cross hole or an irregular patch of triangles split), in place."""
    ca, cb = cyl_of_region[rpairs[:, 0]], cyl_of_region[rpairs[:, 1]]
    sel = (ca >= 0) & (cb >= 0) & (ca != cb)
    if not sel.any():
        return
    pairs = _unique_pairs(np.column_stack([np.minimum(ca[sel], cb[sel]), np.maximum(ca[sel], cb[sel])]))
    alias: dict[int, int] = {}

    def find(c: int) -> int:
        while c in alias:
            c = alias[c]
        return c

    for a, b in pairs.tolist():
        a, b = find(a), find(b)
        if a == b:
            continue
        a, b = min(a, b), max(a, b)
        fa, fb = fits[a], fits[b]
        if abs(float(fa["axis"] @ fb["axis"])) < ctx.chains.cos_par:
            continue
        members = np.flatnonzero((cyl_of_region == a) | (cyl_of_region == b))
        fit = ctx.fit(members, loose=True)
        if fit is None or abs(fit["radius"] - fa["radius"]) > ctx.tol.linear_mm + fa["radius"] * 0.01:
            continue
        fit["facets"] = len(members)
        fits[a] = fit
        cyl_of_region[cyl_of_region == b] = a
        alias[b] = a
        del fits[b]


def _canonical(axis: np.ndarray) -> np.ndarray:
    """A unit axis with a deterministic sign: its largest component positive."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    k = int(np.argmax(np.abs(a)))
    return -a if a[k] < 0 else a


def _cylinders_in_group(
    group: np.ndarray, glinks: np.ndarray, ctx: _CylContext, rfirst: np.ndarray, connected: bool = False, loose: bool = False
):
    """Yield (regions, fit) for each cylinder found among a run of linked strips
    (``loose``: a smooth patch of any tessellation, see _CylContext.check)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if len(group) < CYL_MIN_FACETS:
        return
    # a run whose normals are not all perpendicular to one axis (a cone, a ring of a
    # sphere, whose link axes turn slowly) holds no cylinder
    rn = ctx.rn[group]
    sv = np.linalg.svd(rn, compute_uv=False)
    if sv[-1] / math.sqrt(len(group)) > (ctx.sin_loose if loose else ctx.sin_ang):
        return
    # one connected run at a time
    if not connected:
        ia = np.searchsorted(group, glinks[:, 0])
        ib = np.searchsorted(group, glinks[:, 1])
        g = coo_matrix((np.ones(len(ia)), (ia, ib)), shape=(len(group), len(group)))
        ncomp, comp = connected_components(g, directed=False)
        if ncomp > 1:
            for c in range(ncomp):
                sub = group[comp == c]
                lk = glinks[comp[ia] == c]
                yield from _cylinders_in_group(sub, lk, ctx, rfirst, connected=True, loose=loose)
            return
    fit = ctx.fit(group, loose=loose)
    if fit is not None:
        # the whole run lies on one cylinder; if it breaks the run rules, so does any part
        if ctx.run_ok(group, fit):
            fit["facets"] = len(group)
            yield group, fit
        return
    # the run mixes strips of several surfaces (a plane tangent to a fillet, the two ends
    # of a slot): grow cylinders from seeds that fit, strip by strip
    nbrs: dict[int, list[int]] = defaultdict(list)
    for a, b in glinks.tolist():
        nbrs[a].append(b)
        nbrs[b].append(a)
    for k in nbrs:
        nbrs[k].sort()
    taken: set[int] = set()  # in an accepted cylinder
    spent: set[int] = set()  # in a run that failed: not a seed again (keeps this linear-ish)
    seeds = sorted(group.tolist(), key=lambda r: (-len(nbrs[r]), rfirst[r]))
    for s in seeds:
        if s in taken or s in spent:
            continue
        spent.add(s)
        start = [s] + [k for k in nbrs[s] if k not in taken]
        if len(start) < 3:
            continue  # a circle needs three strips
        fit = ctx.fit(start, loose=loose)
        if fit is None:
            continue
        members = list(start)
        inside = set(members)
        last_fit_size = len(members)
        queue = deque(k for r in members for k in nbrs[r])
        rejected: set[int] = set()
        while queue:
            k = queue.popleft()
            if k in inside or k in taken or k in rejected:
                continue
            if ctx.check(fit, [k], loose=loose)[0]:
                members.append(k)
                inside.add(k)
                queue.extend(nbrs[k])
                if len(members) >= 2 * last_fit_size:
                    refit = ctx.fit(members, loose=loose)
                    if refit is not None:
                        fit = refit
                        last_fit_size = len(members)
            else:
                rejected.add(k)
        arr = np.asarray(sorted(members))
        final = ctx.fit(arr, loose=loose) if len(members) >= CYL_MIN_FACETS else None
        if final is None or not ctx.run_ok(arr, final):
            spent.update(members)
            continue
        final["facets"] = len(members)
        taken.update(members)
        yield arr, final


# ===================================================================================== faces


def _build_faces(V: np.ndarray, F: np.ndarray, seg: _Segmentation, tol: Tolerances):
    """Faces r1…rn from the segmentation: (faces, triangle_face, cylinder meta)."""
    region = seg.region
    n = int(region.max()) + 1
    m = len(F)
    A = seg.dbl / 2
    N = seg.normals
    tri = V[F]
    cen = tri.mean(axis=1)
    area = np.bincount(region, A, minlength=n)
    mom = np.column_stack([np.bincount(region, A * cen[:, i], minlength=n) for i in range(3)])
    wn = np.column_stack([np.bincount(region, A * N[:, i], minlength=n) for i in range(3)])
    ptr, members = _csr(region, np.arange(m), n)
    # boundary half-edges of every region
    fa, fb, sa, sb = seg.adjacency
    cut = region[fa] != region[fb]
    b_reg = np.concatenate([region[fa[cut]], region[fb[cut]]])
    b_row = np.concatenate([3 * fa[cut] + sa[cut], 3 * fb[cut] + sb[cut]])
    order = np.lexsort((b_row, b_reg))
    b_reg, b_row = b_reg[order], b_row[order]
    bptr = np.searchsorted(b_reg, np.arange(n + 1))
    directed = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    faces: list[Face] = []
    cyl_meta: dict[str, dict] = {}
    for i in range(n):
        name = f"r{i + 1}"
        rows = b_row[bptr[i] : bptr[i + 1]]
        starts, ends = directed[rows, 0], directed[rows, 1]
        a_i = float(area[i])
        c_i = mom[i] / a_i if a_i > 0 else tri[members[ptr[i]]].mean(axis=0)
        kind = seg.kinds[i]
        if kind == "plane":
            normal = wn[i] / np.linalg.norm(wn[i]) if np.linalg.norm(wn[i]) > 0 else np.array([0.0, 0.0, 1.0])
            basis = plane_basis(normal)
            raw = _chain_loops(starts, ends, V, basis)
            loops = _planar_loops([lp for lp, _ in raw], V, normal, basis)
            if not loops:
                # a closed region with no boundary (cannot happen for a plane): keep its hull
                loops = [V[np.unique(F[members[ptr[i] : ptr[i + 1]]])]]
            faces.append(
                plane_face(name=name, index=i, loops=loops, normal=normal, area=a_i, centroid=c_i, tolerances=tol)
            )
        else:
            raw = _chain_loops(starts, ends, V, None)
            loops = [V[np.asarray(lp)] for lp, _ in raw if len(lp) >= 2]
            loops.sort(key=lambda p: -float(np.sum(np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1))))
            loops_t = tuple(readonly(lp) for lp in loops)
            if kind == "cylinder":
                fit = seg.cylinders[i]
                axis = fit["axis"]
                center = fit["cx"] * fit["u"] + fit["cy"] * fit["v"]
                origin = center + axis * float(c_i @ axis)
                t = members[ptr[i] : ptr[i + 1]]
                radial = cen[t] - center
                radial -= np.outer(radial @ axis, axis)
                out = float(np.sum(A[t] * np.einsum("ij,ij->i", N[t], radial) / np.maximum(np.linalg.norm(radial, axis=1), 1e-300)))
                convex = out > 0
                faces.append(
                    Face(
                        name=name, index=i, kind="cylinder", surface_type="cylinder", surface="",
                        loops=loops_t, area=a_i, centroid=readonly(c_i), label="curved",
                        axis=readonly(axis), origin=readonly(origin), radius=float(fit["radius"]), convex=bool(convex),
                    )
                )
                sag = fit["radius"] * (1 - math.cos(math.radians(fit["span_deg"]) / 2))
                cyl_meta[name] = {
                    "facets": int(fit["facets"]),
                    "radius_mm": float(fit["radius"]),
                    "max_deviation_mm": float(fit["max_deviation_mm"]),
                    "widest_facet_deg": float(fit["span_deg"]),
                    "sagitta_mm": float(sag),
                }
            else:
                faces.append(
                    Face(
                        name=name, index=i, kind="other", surface_type="mesh", surface="",
                        loops=loops_t, area=a_i, centroid=readonly(c_i), label="curved",
                    )
                )
    return faces, region, cyl_meta


def _planar_loops(loops: list[list[int]], V: np.ndarray, normal: np.ndarray, basis) -> list[np.ndarray]:
    """Outer loop first (the largest counter-clockwise one), then holes (largest first).

    Several counter-clockwise loops (a region pinched at a vertex) are spliced at a
    shared vertex into one outer ring.
    """
    u, v = basis
    pos, neg = [], []
    for lp in loops:
        if len(lp) < 3:
            continue
        P = V[np.asarray(lp)]
        x, y = P @ u, P @ v
        s = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
        (pos if s > 0 else neg).append((abs(s), lp))
    pos.sort(key=lambda t: -t[0])
    neg.sort(key=lambda t: -t[0])
    rings = [lp for _, lp in pos]
    while len(rings) > 1:
        merged = False
        for j in range(1, len(rings)):
            shared = set(rings[0]) & set(rings[j])
            if shared:
                w = min(shared)
                a = rings[0].index(w)
                b = rings[j].index(w)
                rings[0] = rings[0][a:] + rings[0][:a] + rings[j][b:] + rings[j][:b]
                del rings[j]
                merged = True
                break
        if not merged:
            break
    out = [V[np.asarray(rings[0])]] if rings else []
    out.extend(V[np.asarray(lp)] for _, lp in neg)
    return out
