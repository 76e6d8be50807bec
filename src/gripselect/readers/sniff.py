"""What a CAD file must look like before OCCT sees it (pure Python, no OCP import).

OCCT's IGES and BREP parsers crash (SIGSEGV) or hang on truncated or garbled files, and
its STEP reader has nothing useful to say about a file that is not STEP at all.  So
:func:`sniff_cad` refuses, with a :class:`ReadError` naming the file (and the line where
it can), what :mod:`gripselect.readers.step` should never hand to OCCT:

- every format: unreadable, empty and binary files;
- STEP: a file that does not begin with ``ISO-10303-21``;
- IGES: not the fixed 80-column ASCII form (a section letter in column 73 of every
  record), binary or compressed IGES, no terminate (T) record, or section counts that
  disagree with the terminate record's (a truncated file);
- BREP: no ``CASCADE Topology V…`` header, no ``TShapes`` section, a shape count that
  disagrees with the shapes present, no root shape line, and any token that is neither
  a number, a shape reference, a section name nor a shape keyword (OCCT reads such
  garbage without an error and builds a shape that crashes its checker later).

What gets past this may still crash OCCT: :mod:`gripselect.isolation` deals with that.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..errors import ReadError

__all__ = ["sniff_cad", "FORMAT_LABEL"]

#: what each CAD format should be, for messages
FORMAT_LABEL = {"step": "a STEP file (ISO-10303-21)", "iges": "an IGES file", "brep": "an OCCT BREP file"}


def sniff_cad(p: Path, fmt: str, src: str) -> None:
    """Refuse files OCCT should not see: unreadable, empty, binary, the wrong kind, truncated.

    OCCT's IGES and BREP readers crash or hang on truncated files, so those two formats
    get a structural check (IGES: the terminate record's section counts; BREP: the
    TShapes count and the root shape line) before OCCT reads them.
    """
    expected = FORMAT_LABEL[fmt]
    try:
        size = p.stat().st_size
        with p.open("rb") as fh:
            data = fh.read() if fmt in ("iges", "brep") else fh.read(4096)
    except OSError as exc:
        raise ReadError(f"cannot read the file ({exc.strerror or exc})", path=src) from None
    head = data[:4096]
    if size == 0 or not head.strip():
        raise ReadError(f"the file is empty; expected {expected}", path=src)
    text = head.lstrip(b"\xef\xbb\xbf")
    if b"\x00" in text:
        raise ReadError(f"this is a binary file, not {expected}", path=src)
    first = text.lstrip()[:60].decode("latin-1").splitlines()[0] if text.strip() else ""
    if fmt == "step":
        if not text.lstrip().upper().startswith(b"ISO-10303-21"):
            raise ReadError(f"not a STEP file: expected it to begin with 'ISO-10303-21;', found {first!r}", path=src)
    elif fmt == "iges":
        _check_iges(data.decode("latin-1"), first, src)
    elif fmt == "brep":
        _check_brep(data.decode("latin-1"), first, src)


def _check_iges(text: str, first: str, src: str) -> None:
    import re

    lines = [ln.rstrip("\r\n") for ln in text.splitlines()]
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines or len(lines[0]) < 73 or lines[0][72] not in "SGBC":
        raise ReadError(
            "not an IGES file: expected 80-column records with the section letter (S or G) in column 73, "
            f"found {first!r}",
            path=src,
        )
    if lines[0][72] in "BC":
        raise ReadError("this is a binary or compressed IGES file; gripselect reads the fixed 80-column ASCII form", path=src)
    counts = {k: 0 for k in "SGDPT"}
    for number, ln in enumerate(lines, start=1):
        letter = ln[72] if len(ln) >= 73 else ""
        if letter not in counts:
            raise ReadError(
                f"line {number} is not an IGES record (expected a section letter S, G, D, P or T in column 73, "
                f"found {letter or 'a short line'!r}); is the file truncated or damaged?",
                path=src,
                line=number,
            )
        counts[letter] += 1
    last = lines[-1]
    m = re.match(r"S\s*(\d+)G\s*(\d+)D\s*(\d+)P\s*(\d+)", last[:32])
    if last[72:73] != "T" or not m:
        raise ReadError("the IGES file has no terminate (T) record at its end: it is truncated", path=src, line=len(lines))
    declared = dict(zip("SGDP", (int(g) for g in m.groups())))
    for k in "SGDP":
        if declared[k] != counts[k]:
            raise ReadError(
                f"the IGES terminate record declares {declared[k]} {k} record(s) but the file has {counts[k]}: "
                "it is truncated or damaged",
                path=src,
                line=len(lines),
            )


_BREP_TSHAPE_TYPES = {"Ve", "Ed", "Wi", "Fa", "Sh", "So", "CS", "Co"}
_BREP_SECTIONS = ("Locations", "Curve2ds", "Curves", "Polygon3D", "PolygonOnTriangulations", "Polygon2D", "Surfaces",
                  "Triangulations", "TShapes")
#: a token that is none of: a number, a shape reference (+12, -3, i4, e5), "*", a section
#: name, a shape type, a regularity (CN, 13C0), "p".  OCCT's BREP parser reads such a token as garbage without any
#: error, and the shape it builds crashes BRepCheck later (SIGSEGV).
_BREP_BAD_TOKEN = None


def _check_brep(text: str, first: str, src: str) -> None:
    import re

    if "CASCADE Topology V" not in text[:300]:
        raise ReadError(f"not an OCCT BREP file: expected a 'CASCADE Topology V…' header, found {first!r}", path=src)
    lines = text.splitlines()
    start = next((i for i, ln in enumerate(lines) if ln.startswith("TShapes ")), None)
    if start is None:
        raise ReadError("the BREP file has no TShapes section: it is truncated or damaged", path=src)
    try:
        declared = int(lines[start].split()[1])
    except (IndexError, ValueError):
        raise ReadError(f"the BREP file's TShapes header {lines[start]!r} has no count", path=src, line=start + 1) from None
    found = sum(1 for ln in lines[start + 1 :] if ln.strip() in _BREP_TSHAPE_TYPES)
    tail = [ln for ln in lines[start + 1 :] if ln.strip()]
    _check_brep_tokens(text, lines, src)
    if found != declared or not tail or not re.fullmatch(r"[+\-ie]\d+ \d+", tail[-1].strip()):
        raise ReadError(
            f"the BREP file declares {declared} shapes but holds {found}"
            + ("" if tail and re.fullmatch(r"[+\-ie]\d+ \d+", tail[-1].strip()) else " and ends without its root shape")
            + ": it is truncated or damaged",
            path=src,
        )


def _check_brep_tokens(text: str, lines: list[str], src: str) -> None:
    """Every token after the header must be a number, a shape reference, ``*``, a
    section name or a shape type; numbers must be finite."""
    import re

    global _BREP_BAD_TOKEN
    if _BREP_BAD_TOKEN is None:
        allowed = "|".join([r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?", r"[+\-ie]\d+", r"\*",
                            r"\d*(?:C[0-3N]|G[12])",  # an edge's regularity, glued to the index before it
                            "p",  # "p deflection" of a polygon on a triangulation
                            *_BREP_SECTIONS, *sorted(_BREP_TSHAPE_TYPES)])
        _BREP_BAD_TOKEN = re.compile(rf"(?<!\S)(?!(?:{allowed})(?!\S))\S+")
    head = next((i for i, ln in enumerate(lines) if "CASCADE Topology V" in ln), 0) + 1
    body = "\n".join(lines[head:])
    bad = _BREP_BAD_TOKEN.search(body)
    if bad is None:  # 1e999: not finite
        huge = r"(?<!\S)[-+]?(?:\d+\.?\d*|\.\d+)[eE][-+]?\d{3,}(?!\S)"
        bad = next((m for m in re.finditer(huge, body) if not math.isfinite(float(m.group(0)))), None)
    if bad is not None:
        raise ReadError(
            f"the BREP data holds {bad.group(0)[:40]!r} where a number or a shape record should be: the file is damaged",
            path=src,
            line=head + body.count("\n", 0, bad.start()) + 1,
        )
