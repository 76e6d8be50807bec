"""Readers: a part file in, a :class:`~gripselect.part.Part` (millimetres) out.

:func:`read_part` picks the reader from the file's suffix.  The flat-file reader is
pure Python; the CAD reader loads OCP and the mesh reader loads trimesh only when used.

One module per concern (docs/readers.md walks through them):

- :mod:`.flatfile` — the AMRF flat file (docs/flat-file.md);
- :mod:`.step` — STEP, IGES and BREP through OCCT: reading, the solid, its faces, loops
  and mesh; with :mod:`.sniff` (the checks a file passes before OCCT sees it) and
  :mod:`.stepmeta` (XCAF: product name, face names and colours);
- :mod:`.mesh` — STL, OBJ, PLY, OFF, glTF and 3MF through trimesh, segmented into regions;
- :mod:`gripselect.isolation` — the child processes and deadlines that keep an OCCT crash
  or hang from taking gripselect down (also used by ``batch``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ReadError
from ..limits import Limits, check_file_size, resolve_limits
from ..tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ["read_part", "part_from_object", "FORMATS", "format_of"]

#: suffix → format name
FORMATS = {
    ".flat": "flat",
    ".step": "step",
    ".stp": "step",
    ".p21": "step",
    ".iges": "iges",
    ".igs": "iges",
    ".brep": "brep",
    ".brp": "brep",
    ".stl": "stl",
    ".obj": "obj",
    ".ply": "ply",
    ".off": "off",
    ".glb": "glb",
    ".gltf": "gltf",
    ".3mf": "3mf",
}


def format_of(path: str | Path) -> str:
    """The format name for a path, from its suffix; ReadError if unknown."""
    suffix = Path(path).suffix.lower()
    try:
        return FORMATS[suffix]
    except KeyError:
        known = ", ".join(sorted(FORMATS))
        raise ReadError(f"unknown file type {suffix or '(no suffix)'!r}; gripselect reads {known}", path=str(path)) from None


def read_part(
    path: str | Path,
    *,
    units: str | None = None,
    solid: int | None = None,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    limits: Limits | None = None,
):
    """Read any supported part file into a :class:`~gripselect.part.Part` in mm.

    units : the file's length unit where the format has none (flat file: default
        ``in``; meshes: default ``mm``).  CAD files carry their own; giving ``units``
        for them overrides what the file declares (for files that declare it wrongly).
    solid : for a CAD or mesh file with several solids (bodies), which one (1-based).
    limits : the largest file size and face / triangle counts read (a
        :class:`~gripselect.limits.Limits`); None: from the ``GRIPSELECT_MAX_*``
        environment variables, else the defaults.  Over a limit: LimitError.
    """
    from ..arguments import path_argument, tolerances_argument

    path_argument("path", path)
    tolerances_argument("tolerances", tolerances)
    fmt = format_of(path)
    p = Path(path)
    if units is not None and (not isinstance(units, str) or not units.strip()):
        from ..errors import UsageError

        raise UsageError(f"--units: expected a length unit name like 'mm' or 'in', found {units!r}")
    lim = resolve_limits(limits)
    from ..gate import check_regular

    def gate_error(message: str):
        # the gate's message starts with the path; ReadError adds it again
        return ReadError(message.split(": ", 1)[1] if message.startswith(f"{path}: ") else message, path=str(path))

    size = check_regular(p, "part file", gate_error).st_size
    check_file_size(str(path), size, lim)
    max_faces = lim.active("max_faces")
    try:
        return _read(p, fmt, units, solid, tolerances, max_faces, lim)
    except RecursionError:
        raise ReadError("the file is nested too deeply to be a part file", path=str(path)) from None


def _read(p: Path, fmt: str, units, solid, tolerances, max_faces, lim):
    path = p
    if fmt == "flat":
        from .flatfile import read_flat

        if solid not in (None, 1):
            raise ReadError(f"--solid {solid}: a flat file holds one solid", path=str(path))
        return read_flat(p, units=units or "in", tolerances=tolerances, max_faces=max_faces)
    if fmt in ("step", "iges", "brep"):
        from .step import read_cad

        return read_cad(p, fmt=fmt, units=units, solid=solid, tolerances=tolerances, max_faces=max_faces)
    from .mesh import read_mesh

    return read_mesh(p, fmt=fmt, units=units or "mm", solid=solid, tolerances=tolerances, max_faces=max_faces,
                     max_triangles=lim.active("max_triangles"), max_file_mb=lim.active("max_file_mb"))


def _ocp_shape(obj):
    """The OCP TopoDS_Shape of ``obj`` (itself, or its ``.wrapped``), else None; never
    imports OCP for an object that does not come from it."""
    for cand in (obj, getattr(obj, "wrapped", None)):
        if cand is not None and type(cand).__module__.split(".")[0] == "OCP":
            from OCP.TopoDS import TopoDS_Shape

            if isinstance(cand, TopoDS_Shape):
                return cand
    return None


def part_from_object(
    obj,
    *,
    units: str | None = None,
    solid: int | None = None,
    name: str | None = None,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    limits: Limits | None = None,
):
    """A :class:`~gripselect.part.Part` (mm) from an in-memory model.

    obj : a ``trimesh.Trimesh`` (a closed mesh), an OCP ``TopoDS_Shape`` (a solid, or a
        compound holding solids), or any object whose ``.wrapped`` is one (build123d
        and CadQuery shapes).
    units : the unit of the object's coordinates (default mm, as in build123d,
        CadQuery and trimesh).
    solid : which solid (1-based) of a shape holding several.
    name : the part's name (default: the mesh's ``metadata["name"]``, else ``mesh``
        or ``shape``).

    Returns the Part, with the same faces, checks and warnings as reading the model
    from a file.
    Raises UsageError for an object of another type; ReadError for a model that is not
    one closed solid (or OCCT fails on it); LimitError past ``limits``' face count.
    """
    import time

    from ..arguments import tolerances_argument
    from ..errors import UsageError

    if units is not None and (not isinstance(units, str) or not units.strip()):
        raise UsageError(f"units: expected a length unit name like 'mm' or 'in', found {units!r} ({type(units).__name__})")
    if name is not None and not isinstance(name, str):
        raise UsageError(f"name: expected the part's name (a string), found {name!r} ({type(name).__name__})")
    tolerances_argument("tolerances", tolerances)
    lim = resolve_limits(limits)
    max_faces = lim.active("max_faces")
    shape = _ocp_shape(obj)
    if shape is not None:
        from . import step

        label = name or "shape"
        src = f"<{label}>"
        want = None
        if units is not None:
            want = step._unit_name(units)
            if want is None:
                raise ReadError(f"unknown units {units!r}; expected one of {', '.join(step.UNIT_MM)}", path=src)
        if shape.IsNull():
            raise ReadError("expected a solid, found a null shape", path=src)
        try:
            return step._build(shape, None, [], [], p=Path(label), src=src, fmt="brep", units=units, want_unit=want,
                               solid=solid, tolerances=tolerances, t0=time.perf_counter(), max_faces=max_faces)
        except Exception as exc:
            if not type(exc).__module__.startswith("OCP"):
                raise
            raise ReadError(f"OCCT failed on the shape ({type(exc).__name__}: {exc}); expected a valid solid",
                            path=src) from None
    if type(obj).__module__.split(".")[0] == "trimesh":
        import trimesh

        if isinstance(obj, trimesh.Trimesh):
            from .flatfile import UNIT_SCALE
            from .mesh import part_from_mesh

            label = name or str((obj.metadata or {}).get("name") or "mesh")
            src = f"<{label}>"
            u = units or "mm"
            if u not in UNIT_SCALE:
                raise ReadError(f"unknown units {u!r}; expected one of {', '.join(UNIT_SCALE)}", path=src)
            if solid not in (None, 1):
                raise ReadError(f"solid={solid}: a trimesh.Trimesh is read as one solid", path=src)
            if lim.active("max_triangles"):
                from ..limits import check_count

                check_count(src, "max_triangles", len(obj.faces), lim.active("max_triangles"), "in the mesh")
            V = np.asarray(obj.vertices, dtype=float) * UNIT_SCALE[u]
            part = part_from_mesh(V, np.asarray(obj.faces), name=label, source=src, format="mesh", units=u,
                                  tolerances=tolerances)
            if max_faces:
                from ..limits import check_count

                check_count(src, "max_faces", len(part.faces), max_faces, "regions of the mesh")
            return part
    raise UsageError(
        f"expected a part: a file path, a gripselect Part, a trimesh.Trimesh, an OCP TopoDS_Shape or an object "
        f"with a .wrapped OCP shape (build123d, CadQuery); found {type(obj).__module__}.{type(obj).__qualname__}")
