"""Input limits: the largest file, and the most faces and triangles, gripselect will read.

A grip planner fed by a robot cell must not exhaust the machine on one huge or hostile
file.  :func:`gripselect.readers.read_part` checks the file size before reading a byte,
and the face (and, for meshes, triangle) count as soon as the reader knows it, before the
expensive stages (meshing, segmentation, pairing).  Going over a limit is a
:class:`~gripselect.errors.LimitError` naming the file, what was found, the limit and how
to raise it.

The limits come, in order of precedence, from

1. a :class:`Limits` object passed to ``read_part(..., limits=…)`` or
   ``gripselect.plan(..., limits=…)`` (the CLI's ``--max-file-mb`` / ``--max-faces``);
2. the environment: ``GRIPSELECT_MAX_FILE_MB``, ``GRIPSELECT_MAX_FACES``,
   ``GRIPSELECT_MAX_TRIANGLES`` (read when no ``Limits`` is given);
3. the defaults below.

A limit of 0 means "no limit".  See docs/limits.md for the memory each limit bounds.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, fields, replace
from typing import Mapping

from .errors import LimitError, UsageError

__all__ = [
    "Limits",
    "DEFAULT_MAX_FILE_MB",
    "DEFAULT_MAX_FACES",
    "DEFAULT_MAX_TRIANGLES",
    "ENV_VARS",
    "resolve_limits",
    "check_file_size",
    "check_count",
]

#: the largest part file read, MiB
DEFAULT_MAX_FILE_MB = 512.0
#: the most faces (CAD faces, flat-file faces, mesh regions) a part may have
DEFAULT_MAX_FACES = 200_000
#: the most triangles a mesh file may hold (checked right after parsing, before cleaning)
DEFAULT_MAX_TRIANGLES = 2_000_000

#: Limits field → environment variable
ENV_VARS = {
    "max_file_mb": "GRIPSELECT_MAX_FILE_MB",
    "max_faces": "GRIPSELECT_MAX_FACES",
    "max_triangles": "GRIPSELECT_MAX_TRIANGLES",
}

#: Limits field → (what is counted, CLI option that raises it or None)
_WHAT = {
    "max_file_mb": ("file size", "--max-file-mb"),
    "max_faces": ("faces", "--max-faces"),
    "max_triangles": ("triangles", None),
}


@dataclass(frozen=True)
class Limits:
    """The largest input gripselect reads.  0 (or None) for a field means no limit.

    max_file_mb : file size, MiB (checked before the file is opened).
    max_faces : faces of the part: flat-file faces (after /FACES is read), CAD faces of
        the chosen solid (after transfer, before meshing), mesh regions (after
        segmentation, before the faces are built).
    max_triangles : triangles of a mesh file (after parsing, before cleaning: the mesh
        reader's memory grows with them, see docs/limits.md).
    """

    max_file_mb: float | None = DEFAULT_MAX_FILE_MB
    max_faces: int | None = DEFAULT_MAX_FACES
    max_triangles: int | None = DEFAULT_MAX_TRIANGLES

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None:
                continue
            if (isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0
                    or (isinstance(value, float) and not math.isfinite(value)) or value > 1e15):
                raise UsageError(f"Limits.{f.name} must be a number ≥ 0 (0 = no limit), found "
                                 f"{value if not isinstance(value, int) or value < 10**30 else 'a huge integer'!r}")
            if f.name != "max_file_mb" and int(value) != value:
                raise UsageError(f"Limits.{f.name} must be a whole number, found {value!r}")

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None) -> "Limits":
        """The defaults, overridden by the ``GRIPSELECT_MAX_*`` environment variables."""
        env = os.environ if environ is None else environ
        values = {}
        for name, var in ENV_VARS.items():
            raw = env.get(var)
            if raw is None or not raw.strip():
                continue
            try:
                value = float(raw) if name == "max_file_mb" else int(raw.strip())
            except ValueError:
                kind = "a number of MiB" if name == "max_file_mb" else "a whole number"
                raise UsageError(f"environment variable {var}={raw!r}: expected {kind} ≥ 0 (0 = no limit)") from None
            if not math.isfinite(value) or value < 0:
                raise UsageError(f"environment variable {var}={raw!r}: expected a number ≥ 0 (0 = no limit)")
            values[name] = value
        return cls(**values)

    def with_overrides(self, **values) -> "Limits":
        """A copy with the given fields replaced, skipping those given as None."""
        return replace(self, **{k: v for k, v in values.items() if v is not None})

    def active(self, name: str):
        """The limit ``name`` or None when it is off (None or 0)."""
        value = getattr(self, name)
        return value if value else None


def resolve_limits(limits: Limits | None) -> Limits:
    """``limits`` itself, or, when None, the environment's (else the default) limits."""
    if limits is None:
        return Limits.from_env()
    if not isinstance(limits, Limits):
        raise UsageError(f"limits must be a gripselect.limits.Limits, found {type(limits).__name__}")
    return limits


def _how_to_raise(name: str) -> str:
    _, option = _WHAT[name]
    ways = ([option] if option else []) + [ENV_VARS[name], f"Limits({name}=…)"]
    return "raise it with " + ", ".join(ways[:-1]) + " or " + ways[-1] + " (0 = no limit)"


def check_file_size(path: str, size_bytes: int, limits: Limits) -> None:
    """LimitError when a file of ``size_bytes`` is over ``limits.max_file_mb``."""
    limit = limits.active("max_file_mb")
    if limit is not None and size_bytes > limit * 2**20:
        raise LimitError(
            f"{path}: the file is {size_bytes / 2**20:.4g} MiB ({size_bytes} bytes), over the limit of "
            f"{limit:g} MiB; {_how_to_raise('max_file_mb')}"
        )


def check_count(path: str, name: str, found: int, limit: int | None, detail: str = "") -> None:
    """LimitError when ``found`` (faces or triangles) is over ``limit`` (None: no limit).

    name : ``max_faces`` or ``max_triangles``; ``detail`` says what was counted."""
    if limit and found > limit:
        what, _ = _WHAT[name]
        raise LimitError(
            f"{path}: the part has {found} {what}{' (' + detail + ')' if detail else ''}, over the limit of "
            f"{int(limit)}; {_how_to_raise(name)}"
        )
