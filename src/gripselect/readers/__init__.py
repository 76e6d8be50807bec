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

from ..errors import ReadError
from ..limits import Limits, check_file_size, resolve_limits
from ..tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ["read_part", "FORMATS", "format_of"]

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
    fmt = format_of(path)
    p = Path(path)
    lim = resolve_limits(limits)
    if not p.exists():
        raise ReadError("no such file", path=str(path))
    if p.is_dir():
        raise ReadError("this is a folder, not a part file", path=str(path))
    try:
        size = p.stat().st_size
    except OSError as exc:
        raise ReadError(f"cannot read the file ({exc.strerror or exc})", path=str(path)) from None
    check_file_size(str(path), size, lim)
    max_faces = lim.active("max_faces")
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
                     max_triangles=lim.active("max_triangles"))
