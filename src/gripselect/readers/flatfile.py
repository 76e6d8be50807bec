"""Reader for the AMRF flat file (Connolly 1986, Appendix A), with our cylinder extension.

The format (see docs/flat-file.md):

    /PART MODEL
    /HEADER   PART_NAME = ' Cuboid ' .   /END_HEADER
    /TOPOLOGY
      /SHELLS   s1; f1, f2, … .                     /END_SHELLS
      /FACES    f1; loop1[, loop2 …]; S1 + .        /END_FACES
      /LOOPS    loop1; e1 +, e2 -, … .              /END_LOOPS
      /EDGES    e1; v1, v4; C1 + .                  /END_EDGES
    /END_TOPOLOGY
    /GEOMETRY
      /SURFACES S1; PLANE; nx, ny, nz; d .
                S2; CYLINDER; px, py, pz; ax, ay, az; r; OUT|IN .   /END_SURFACES
      /CURVES   C1; CIRCLE; cx, cy, cz; ax, ay, az; r .             /END_CURVES
      /POINTS   P1; x, y, z .                                        /END_POINTS
    /END_GEOMETRY
    /END_MODEL

Reading is strict: every reference must resolve, every loop must close, every point of
a face must lie on its surface, names are unique per section, sections come in the order
above, and numbers are finite.  A violation raises :class:`ReadError` naming the file
and line.

Two readings the seed's own cube forces, documented here:
- Loop edge senses in Appendix A do not chain head to tail (loop2 lists e10 v7→v2 then
  e8 v7→v6), so a loop is read as a closed cycle of edges that share vertices, listed in
  any order; its direction comes from the face's surface and sense, not from the edge
  senses.  An edge listed twice in one loop is a seam (a b-rep cylinder's side).
- A curve with no /CURVES record is the straight line between its vertices.

The cylinder extension: ``OUT`` means the material is inside the cylinder (a shaft or a
boss), ``IN`` that it is outside (a hole).  A face's sense ``-`` flips that.  A circle
edge runs from its first to its second vertex counter-clockwise about the circle's axis
when its sense is ``+`` and clockwise when it is ``-``; an edge whose two vertices are
the same is the full circle.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import ReadError
from ..geometry import axis_label, plane_basis, readonly, unit
from ..part import Face, Part, make_part, plane_face
from ..tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ["read_flat", "parse_flat", "UNIT_SCALE", "ARC_MAX_STEP_DEG", "ARC_MAX_SAGITTA_MM"]

#: millimetres per source unit
UNIT_SCALE = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "in": 25.4, "ft": 304.8}
#: arcs are sampled with at most this angle per segment …
ARC_MAX_STEP_DEG = 3.0
#: … and at most this chord deviation (sagitta), mm; capped at 720 segments per turn
ARC_MAX_SAGITTA_MM = 0.005

_SECTIONS = [
    "/PART MODEL",
    "/HEADER",
    "/END_HEADER",
    "/TOPOLOGY",
    "/SHELLS",
    "/END_SHELLS",
    "/FACES",
    "/END_FACES",
    "/LOOPS",
    "/END_LOOPS",
    "/EDGES",
    "/END_EDGES",
    "/END_TOPOLOGY",
    "/GEOMETRY",
    "/SURFACES",
    "/END_SURFACES",
    "/CURVES",
    "/END_CURVES",
    "/POINTS",
    "/END_POINTS",
    "/END_GEOMETRY",
    "/END_MODEL",
]
_RECORD_SECTIONS = {"/HEADER", "/SHELLS", "/FACES", "/LOOPS", "/EDGES", "/SURFACES", "/CURVES", "/POINTS"}
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_SIGNED = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\s*([+-])$")


@dataclass
class _Record:
    line: int
    fields: list[str]
    text: str


@dataclass
class _Edge:
    name: str
    line: int
    a: str
    b: str
    curve: str
    sense: int
    samples: list[int] = field(default_factory=list)  # global point indices, a … b inclusive
    loops: list[str] = field(default_factory=list)


class _Reader:
    def __init__(self, text: str, path: str, scale: float, tol: Tolerances, max_faces: int | None = None):
        self.text = text
        self.path = path
        self.scale = scale
        self.tol = tol
        self.max_faces = max_faces
        self.warnings: list[str] = []
        self.units = next((k for k, v in UNIT_SCALE.items() if v == scale), "mm")

    def error(self, line: int | None, message: str) -> ReadError:
        return ReadError(message, path=self.path, line=line)

    # -- lexical ---------------------------------------------------------------------
    def sections(self) -> dict[str, list[_Record]]:
        lines = self.text.splitlines()
        expected = iter(_SECTIONS)
        want = next(expected)
        current: str | None = None
        out: dict[str, list[_Record]] = {s: [] for s in _RECORD_SECTIONS}
        pending: list[str] = []
        pending_line = 0
        extra_faces = 0
        for number, raw in enumerate(lines, start=1):
            line = raw.strip()
            if not line:
                continue
            if line.startswith("/"):
                marker = " ".join(line.split()).upper()
                if pending:
                    raise self.error(pending_line, f"record {_clip(' '.join(pending))!r} does not end with a period")
                if want is None:
                    raise self.error(number, f"unexpected {marker} after /END_MODEL")
                if current == "/FACES":
                    self._check_faces(len(out["/FACES"]) + extra_faces)
                if marker != want:
                    if marker in _SECTIONS:
                        raise self.error(number, f"expected {want}, found {marker} (sections out of order or missing)")
                    raise self.error(number, f"expected {want}, found unknown section {marker}")
                current = marker if marker in _RECORD_SECTIONS else None
                want = next(expected, None)
                continue
            if current is None:
                raise self.error(number, f"record {_clip(line)!r} outside a record section (expected {want})")
            if not pending:
                pending_line = number
            elif re.match(r"^[A-Za-z_][A-Za-z0-9_]*\s*;", line):
                # a new record starts while the last one is still open
                raise self.error(pending_line, f"record {_clip(' '.join(pending))!r} does not end with a period")
            # a record may span lines and several records may share one: split at the
            # terminating periods (a period followed by white space or the line's end,
            # not one inside a number such as 5.0)
            rest = line
            while rest:
                cut = _terminator(rest)
                if cut is None:
                    pending.append(rest)
                    break
                pending.append(rest[:cut])
                body = " ".join(p.strip() for p in pending).strip()
                pending = []
                if body:
                    fields = [f.strip() for f in body.split(";")]
                    if current == "/FACES" and self.max_faces and len(out[current]) >= self.max_faces:
                        extra_faces += 1  # over the limit: counted, not kept (see _check_faces)
                    else:
                        out[current].append(_Record(pending_line, fields, body))
                rest = rest[cut + 1 :].strip()
                pending_line = number
        if pending:
            raise self.error(pending_line, f"record {_clip(' '.join(pending))!r} does not end with a period")
        if want is not None:
            raise self.error(len(lines) or 1, f"the file ends before {want}")
        return out

    def _check_faces(self, count: int) -> None:
        """LimitError when /FACES holds more records than max_faces: checked as the
        section ends, before anything else is built (the records over the limit are
        counted, not kept, so refusing a huge file costs little memory)."""
        if self.max_faces:
            from ..limits import check_count

            check_count(self.path, "max_faces", count, self.max_faces, "records in /FACES")

    # -- numbers -----------------------------------------------------------------------
    def number(self, rec: _Record, text: str, what: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise self.error(rec.line, f"{what}: expected a number, found {text!r}") from None
        if not math.isfinite(value):
            raise self.error(rec.line, f"{what}: expected a finite number, found {text!r}")
        return value

    def vector(self, rec: _Record, text: str, what: str, *, length: bool = False) -> np.ndarray:
        parts = [p.strip() for p in text.split(",")]
        if len(parts) != 3:
            raise self.error(rec.line, f"{what}: expected 3 numbers separated by commas, found {text!r}")
        v = np.array([self.number(rec, p, what) for p in parts])
        if length:
            v = v * self.scale
            if not np.isfinite(v).all() or np.abs(v).max() > 1e9:
                raise self.error(rec.line, f"{what}: coordinates {text!r} are out of range (over 1e9 mm)")
        return v

    def direction(self, rec: _Record, text: str, what: str) -> np.ndarray:
        v = self.vector(rec, text, what)
        u, n = _unit_and_norm(v)
        if n < 1e-12:
            raise self.error(rec.line, f"{what}: expected a direction, found the zero vector {text!r}")
        return u

    # -- structure ----------------------------------------------------------------------
    def named(self, records: list[_Record], section: str, nfields: Sequence[int], example: str) -> dict[str, _Record]:
        out: dict[str, _Record] = {}
        for rec in records:
            if len(rec.fields) not in nfields:
                want = " or ".join(str(n) for n in nfields)
                raise self.error(
                    rec.line,
                    f"{section} record {_clip(rec.text)!r} has {len(rec.fields)} fields separated by ';', "
                    f"expected {want} (like {example!r})",
                )
            name = rec.fields[0]
            if not _NAME.match(name):
                raise self.error(rec.line, f"{section} record name {name!r} is not a name")
            if name in out:
                raise self.error(rec.line, f"duplicate name {name} in {section} (first defined on line {out[name].line})")
            out[name] = rec
        return out

    def parse(self, name_hint: str) -> Part:
        secs = self.sections()
        tol = self.tol
        header: dict[str, str] = {}
        for rec in secs["/HEADER"]:
            if "=" not in rec.text:
                raise self.error(rec.line, f"header record {_clip(rec.text)!r} is not KEY = value")
            key, value = rec.text.split("=", 1)
            header[key.strip().upper()] = value.strip().strip("'\"").strip()

        shells = self.named(secs["/SHELLS"], "/SHELLS", [2], "s1; f1, f2 .")
        faces = self.named(secs["/FACES"], "/FACES", [3], "f1; loop1; S1 + .")
        loops = self.named(secs["/LOOPS"], "/LOOPS", [2], "loop1; e1 +, e2 + .")
        edges_r = self.named(secs["/EDGES"], "/EDGES", [3], "e1; v1, v2; C1 + .")
        surfaces = self.named(secs["/SURFACES"], "/SURFACES", range(2, 12), "S1; PLANE; 0, 0, 1; 5 .")
        curves = self.named(secs["/CURVES"], "/CURVES", range(2, 12), "C1; CIRCLE; 0, 0, 0; 0, 0, 1; 2 .")
        points_r = self.named(secs["/POINTS"], "/POINTS", [2], "P1; 0, 0, 0 .")
        if not faces:
            raise self.error(None, "the /FACES section is empty: a part needs faces")

        # points
        point_names = list(points_r)
        coords: list[np.ndarray] = []
        index_of: dict[str, int] = {}
        for name, rec in points_r.items():
            index_of[name] = len(coords)
            coords.append(self.vector(rec, rec.fields[1], f"point {name}", length=True))

        # shells → faces
        face_shell: dict[str, str] = {}
        for sname, rec in shells.items():
            for fname in _items(rec.fields[1]):
                if fname not in faces:
                    raise self.error(rec.line, f"shell {sname} names face {fname}, which is not in /FACES")
                if fname in face_shell:
                    raise self.error(rec.line, f"face {fname} is listed twice in /SHELLS (shell {face_shell[fname]} and {sname})")
                face_shell[fname] = sname
        for fname, rec in faces.items():
            if fname not in face_shell:
                raise self.error(rec.line, f"face {fname} belongs to no shell in /SHELLS")

        # surfaces
        surf: dict[str, dict] = {}
        for sname, rec in surfaces.items():
            kind = rec.fields[1].upper()
            if kind == "PLANE":
                if len(rec.fields) != 4:
                    raise self.error(rec.line, f"surface {sname}: a PLANE has 4 fields (S1; PLANE; nx, ny, nz; d .), found {len(rec.fields)}")
                raw = self.vector(rec, rec.fields[2], f"surface {sname} normal")
                normal, norm = _unit_and_norm(raw)
                if norm < 1e-12:
                    raise self.error(rec.line, f"surface {sname}: the normal {rec.fields[2]!r} is the zero vector")
                d = self.number(rec, rec.fields[3], f"surface {sname} offset") * self.scale
                d = d / norm if math.isfinite(norm) else 0.0  # n·x = d with n huge: the plane through the origin
                surf[sname] = {"type": "plane", "normal": normal, "offset": d, "line": rec.line}
            elif kind == "CYLINDER":
                if len(rec.fields) != 6:
                    raise self.error(
                        rec.line,
                        f"surface {sname}: a CYLINDER has 6 fields (S1; CYLINDER; px, py, pz; ax, ay, az; r; OUT|IN .), found {len(rec.fields)}",
                    )
                p = self.vector(rec, rec.fields[2], f"surface {sname} point", length=True)
                a = self.direction(rec, rec.fields[3], f"surface {sname} axis")
                r = self.number(rec, rec.fields[4], f"surface {sname} radius") * self.scale
                if r <= tol.linear_mm:
                    raise self.error(rec.line, f"surface {sname}: radius must be positive, found {rec.fields[4]!r}")
                side = rec.fields[5].upper()
                if side not in ("OUT", "IN"):
                    raise self.error(rec.line, f"surface {sname}: expected OUT or IN as the material side, found {rec.fields[5]!r}")
                surf[sname] = {"type": "cylinder", "origin": p, "axis": a, "radius": r, "out": side == "OUT", "line": rec.line}
            else:
                surf[sname] = {"type": "other", "name": kind.lower(), "line": rec.line}
                self.warnings.append(
                    f"{self.path}:{rec.line}: surface {sname} is of type {kind}, which gripselect does not model; "
                    "its faces are meshed flat from their loops and never used as contacts"
                )

        # curves
        curve: dict[str, dict] = {}
        for cname, rec in curves.items():
            kind = rec.fields[1].upper()
            if kind == "CIRCLE":
                if len(rec.fields) != 5:
                    raise self.error(rec.line, f"curve {cname}: a CIRCLE has 5 fields (C1; CIRCLE; cx, cy, cz; ax, ay, az; r .), found {len(rec.fields)}")
                c = self.vector(rec, rec.fields[2], f"curve {cname} centre", length=True)
                a = self.direction(rec, rec.fields[3], f"curve {cname} axis")
                r = self.number(rec, rec.fields[4], f"curve {cname} radius") * self.scale
                if r <= tol.linear_mm:
                    raise self.error(rec.line, f"curve {cname}: radius must be positive, found {rec.fields[4]!r}")
                curve[cname] = {"type": "circle", "center": c, "axis": a, "radius": r, "line": rec.line}
            elif kind == "LINE":
                curve[cname] = {"type": "line", "line": rec.line}
            else:
                curve[cname] = {"type": "other", "line": rec.line}
                self.warnings.append(
                    f"{self.path}:{rec.line}: curve {cname} is of type {kind}, which gripselect does not model; "
                    "its edges are taken as straight lines"
                )

        # edges
        edges: dict[str, _Edge] = {}
        for ename, rec in edges_r.items():
            verts = _items(rec.fields[1])
            if len(verts) != 2:
                raise self.error(rec.line, f"edge {ename}: expected two vertices 'vA, vB', found {rec.fields[1]!r}")
            for v in verts:
                if not re.match(r"^v\d+$", v):
                    raise self.error(rec.line, f"edge {ename}: vertex {v!r} is not a vertex name vN")
                if "P" + v[1:] not in index_of:
                    raise self.error(rec.line, f"edge {ename} names vertex {v}, which has no point P{v[1:]}")
            m = _SIGNED.match(rec.fields[2])
            if not m:
                raise self.error(rec.line, f"edge {ename}: expected a curve and a sense like 'C1 +', found {rec.fields[2]!r}")
            cname, sense = m.group(1), (1 if m.group(2) == "+" else -1)
            edge = _Edge(ename, rec.line, "P" + verts[0][1:], "P" + verts[1][1:], cname, sense)
            c = curve.get(cname)
            ia, ib = index_of[edge.a], index_of[edge.b]
            if c is None or c["type"] != "circle":
                if ia == ib:
                    raise self.error(rec.line, f"edge {ename} starts and ends at {verts[0]} but its curve {cname} is not a circle")
                edge.samples = [ia, ib]
            else:
                edge.samples = self.sample_arc(rec, edge, c, coords, ia, ib)
            edges[ename] = edge

        # loops
        loop_points: dict[str, list[int]] = {}
        loop_edges: dict[str, list[str]] = {}
        for lname, rec in loops.items():
            refs = []
            for item in [i.strip() for i in rec.fields[1].split(",") if i.strip()]:
                m = _SIGNED.match(item) or re.match(r"^([A-Za-z_][A-Za-z0-9_]*)()$", item)
                if not m:
                    raise self.error(rec.line, f"loop {lname}: expected an edge and a sense like 'e1 +', found {item!r}")
                ename = m.group(1)
                if ename not in edges:
                    raise self.error(rec.line, f"loop {lname} names edge {ename}, which is not in /EDGES")
                refs.append(ename)
                edges[ename].loops.append(lname)
            if not refs:
                raise self.error(rec.line, f"loop {lname} has no edges")
            loop_points[lname] = self.chain(rec, lname, [edges[e] for e in refs], point_names, coords)
            loop_edges[lname] = refs
        for ename, edge in edges.items():
            if len(edge.loops) != 2:
                raise self.error(
                    edge.line,
                    f"edge {ename} is used by {len(edge.loops)} loop(s) ({', '.join(edge.loops) or 'none'}); "
                    "a closed shell uses every edge in exactly two loops",
                )

        # faces
        loop_face: dict[str, str] = {}
        out_faces: list[Face] = []
        tri_chunks: list[np.ndarray] = []
        tri_face_chunks: list[np.ndarray] = []
        pts = coords  # every loop point, arc samples included, is already here
        pts_arr = np.asarray(pts)  # once: converting per face was quadratic (15 k points × 5 k faces)
        entities: dict[str, set[str]] = {}
        for index, (fname, rec) in enumerate(faces.items()):
            lnames = _items(rec.fields[1])
            if not lnames:
                raise self.error(rec.line, f"face {fname} has no loops")
            for ln in lnames:
                if ln not in loops:
                    raise self.error(rec.line, f"face {fname} names loop {ln}, which is not in /LOOPS")
                if ln in loop_face:
                    raise self.error(rec.line, f"loop {ln} is used by two faces ({loop_face[ln]} and {fname})")
                loop_face[ln] = fname
            m = _SIGNED.match(rec.fields[2])
            if not m:
                raise self.error(rec.line, f"face {fname}: expected a surface and a sense like 'S1 +', found {rec.fields[2]!r}")
            sname, sense = m.group(1), (1 if m.group(2) == "+" else -1)
            if sname not in surf:
                raise self.error(rec.line, f"face {fname} names surface {sname}, which is not in /SURFACES")
            s = surf[sname]
            idx_loops = [loop_points[ln] for ln in lnames]
            face_edges = tuple(dict.fromkeys(e for ln in lnames for e in loop_edges[ln]))
            if s["type"] == "plane":
                n = s["normal"] * sense
                for ln, idx in zip(lnames, idx_loops):
                    dist = pts_arr[idx] @ s["normal"] - s["offset"]
                    worst = int(np.argmax(np.abs(dist)))
                    if abs(dist[worst]) > tol.linear_mm:
                        pname = _point_label(idx[worst], point_names)
                        raise self.error(
                            rec.line,
                            f"face {fname}: {pname} of {ln} is {abs(dist[worst]) / self.scale:.6g} {self.units} off its plane {sname} "
                            f"(tolerance {tol.linear_mm:g} mm)",
                        )
                face = plane_face(
                    name=fname, index=index, loops=[pts_arr[i] for i in idx_loops], normal=n,
                    surface=sname, edges=face_edges, tolerances=tol,
                )
                tris = _triangulate_plane(idx_loops, pts_arr, face.normal, self, rec, fname)
            elif s["type"] == "cylinder":
                convex = s["out"] if sense > 0 else not s["out"]
                for ln, idx in zip(lnames, idx_loops):
                    d = pts_arr[idx] - s["origin"]
                    radial = np.linalg.norm(d - np.outer(d @ s["axis"], s["axis"]), axis=1)
                    worst = int(np.argmax(np.abs(radial - s["radius"])))
                    if abs(radial[worst] - s["radius"]) > tol.linear_mm:
                        pname = _point_label(idx[worst], point_names)
                        raise self.error(
                            rec.line,
                            f"face {fname}: {pname} of {ln} is {abs(radial[worst] - s['radius']) / self.scale:.6g} {self.units} "
                            f"off its cylinder {sname} (tolerance {tol.linear_mm:g} mm)",
                        )
                face, tris = _cylinder_face(fname, index, sname, s, convex, idx_loops, pts_arr, face_edges, self, rec)
            else:
                face, tris = _other_face(fname, index, sname, s, idx_loops, pts_arr, face_edges, self, rec)
            out_faces.append(face)
            tri_chunks.append(tris)
            tri_face_chunks.append(np.full(len(tris), index))
            entities.setdefault(sname, set()).add(fname)
            entities.setdefault(face_shell[fname], set()).add(fname)
            for ln in lnames:
                entities.setdefault(ln, set()).add(fname)
            for e in face_edges:
                entities.setdefault(e, set()).add(fname)
                for p in (edges[e].a, edges[e].b):
                    entities.setdefault("v" + p[1:], set()).add(fname)
        for lname, rec in loops.items():
            if lname not in loop_face:
                raise self.error(rec.line, f"loop {lname} belongs to no face")

        vertices = np.asarray(pts)
        triangles = np.vstack(tri_chunks)
        triangle_face = np.concatenate(tri_face_chunks)
        if any(f.kind == "other" for f in out_faces):
            triangles = _fix_other_winding(vertices, triangles, triangle_face, out_faces)
        _check_closed(self, vertices, triangles)

        counts = {
            "shells": len(shells),
            "faces": len(faces),
            "loops": len(loops),
            "edges": len(edges),
            "surfaces": len(surfaces),
            "curves": len(curves),
            "points": len(points_r),
        }
        name = header.get("PART_NAME") or name_hint
        order = {f.name: i for i, f in enumerate(out_faces)}
        ents = {k: tuple(sorted(v, key=order.__getitem__)) for k, v in entities.items()}
        return make_part(
            name=name,
            source=self.path,
            format="flat",
            units=self.units,
            counts=counts,
            faces=out_faces,
            vertices=vertices,
            triangles=triangles,
            triangle_face=triangle_face,
            entities=ents,
            warnings=self.warnings,
            meta={"header": header},
            tolerances=tol,
        )

    # -- geometry helpers -----------------------------------------------------------------
    def sample_arc(self, rec: _Record, edge: _Edge, c: dict, coords: list[np.ndarray], ia: int, ib: int) -> list[int]:
        center, axis, r = c["center"], c["axis"], c["radius"]
        u, v = plane_basis(axis)
        ends = []
        for label, i in ((edge.a, ia), (edge.b, ib)):
            d = coords[i] - center
            h = float(d @ axis)
            rad = float(np.linalg.norm(d - h * axis))
            if abs(h) > self.tol.linear_mm or abs(rad - r) > self.tol.linear_mm:
                raise self.error(
                    rec.line,
                    f"edge {edge.name}: its vertex v{label[1:]} is not on circle {edge.curve} "
                    f"(off its plane by {abs(h) / self.scale:.6g} {self.units}, off its radius by {abs(rad - r) / self.scale:.6g} {self.units})",
                )
            ends.append(math.atan2(float(d @ v), float(d @ u)))
        t0, t1 = ends
        if ia == ib:
            sweep = 2 * math.pi
        else:
            sweep = (t1 - t0) % (2 * math.pi)
            if sweep < 1e-12:
                sweep = 2 * math.pi
        if edge.sense < 0:
            sweep = sweep - 2 * math.pi if ia != ib else -2 * math.pi
        step = math.radians(ARC_MAX_STEP_DEG)
        if r > ARC_MAX_SAGITTA_MM:
            step = min(step, 2 * math.acos(max(-1.0, 1 - ARC_MAX_SAGITTA_MM / r)))
        nseg = max(1, min(720, math.ceil(abs(sweep) / step - 1e-9)))
        if ia == ib:
            nseg = max(nseg, 3)
        out = [ia]
        for k in range(1, nseg):
            t = t0 + sweep * k / nseg
            out.append(len(coords))
            coords.append(center + r * (math.cos(t) * u + math.sin(t) * v))
        out.append(ib)
        return out

    def chain(self, rec: _Record, lname: str, edges: list[_Edge], point_names: list[str],
              coords: list[np.ndarray]) -> list[int]:
        """Order a loop's edges into one closed polygon of point indices.

        The edges may be listed in any order and their senses are not used (the seed's
        cube does not chain head to tail); an edge listed twice is a seam, walked once
        each way (the side of a b-rep cylinder: circle, seam, circle, seam reversed).
        Returns the point indices of the closed polygon, its first point not repeated;
        a seam's end points appear twice.  A loop that does not close is a ReadError
        naming the two edges whose ends do not meet and the gap between them.
        """
        uses: dict[str, int] = {}
        for e in edges:
            uses[e.name] = uses.get(e.name, 0) + 1
        for name, n in uses.items():
            if n > 2:
                raise self.error(rec.line, f"loop {lname} lists edge {name} {n} times; an edge is in a loop once, "
                                           "or twice as a seam (once each way)")
        seams = {name for name, n in uses.items() if n == 2}
        for e in edges:
            if e.name in seams and e.samples[0] == e.samples[-1]:
                raise self.error(rec.line, f"loop {lname} lists edge {e.name} twice, but a seam runs between two "
                                           f"vertices and {e.name} starts and ends at v{e.a[1:]}")
        if len(edges) == 1:
            e = edges[0]
            if e.samples[0] != e.samples[-1]:
                raise self.error(rec.line, f"loop {lname} is not closed: its only edge {e.name} runs from v{e.a[1:]} to v{e.b[1:]}")
            return e.samples[:-1]
        walk = self._walk_in_order(edges) if not seams else None
        if walk is None:
            walk = self._walk_any_order(rec, lname, edges, point_names, coords)
            if len(seams) == 1:
                walk = _open_seam(walk, next(iter(seams)), coords)
        out: list[int] = []
        for e, forward in walk:
            s = e.samples if forward else e.samples[::-1]
            out.extend(s[:-1])
        if not seams and len(set(out)) != len(out):
            seen: set[int] = set()
            twice = next(i for i in out if i in seen or seen.add(i))
            raise self.error(rec.line, f"loop {lname} passes through the same vertex twice "
                                       f"({_point_label(twice, point_names).replace('point P', 'v')})")
        return out

    @staticmethod
    def _walk_in_order(edges: list[_Edge]) -> list[tuple[_Edge, bool]] | None:
        """The loop walked in the file's order, each edge forwards or backwards so that
        it meets the next; None when the listed order does not chain."""
        first, second = edges[0], edges[1]
        ends2 = (second.samples[0], second.samples[-1])
        if first.samples[-1] in ends2:
            walk, at = [(first, True)], first.samples[-1]
        elif first.samples[0] in ends2:
            walk, at = [(first, False)], first.samples[0]
        else:
            return None
        start = first.samples[0] if walk[0][1] else first.samples[-1]
        for e in edges[1:]:
            if e.samples[0] == at:
                walk.append((e, True))
                at = e.samples[-1]
            elif e.samples[-1] == at:
                walk.append((e, False))
                at = e.samples[0]
            else:
                return None
        return walk if at == start else None

    def _walk_any_order(self, rec: _Record, lname: str, edges: list[_Edge], point_names: list[str],
                        coords: list[np.ndarray]) -> list[tuple[_Edge, bool]]:
        """One closed walk through every listed edge (an Euler circuit of the loop's
        edges as a graph on its vertices), starting with the first edge as written."""
        at_vertex: dict[int, list[int]] = {}
        for k, e in enumerate(edges):
            at_vertex.setdefault(e.samples[0], []).append(k)
            at_vertex.setdefault(e.samples[-1], []).append(k)
        dangling = [(v, k) for v, ks in at_vertex.items() if len(ks) % 2 for k in ks[:1]]
        if dangling:
            raise self._gap_error(rec, lname, edges, dangling, point_names, coords)
        # Hierholzer: follow unused edges until stuck, splice the sub-circuits together
        used = [False] * len(edges)
        stack: list[tuple[int, int | None, bool]] = [(edges[0].samples[0], None, True)]
        circuit: list[tuple[int, bool]] = []
        while stack:
            v, k_in, fwd_in = stack[-1]
            ks = at_vertex[v]
            while ks and used[ks[-1]]:
                ks.pop()
            if ks:
                k = ks.pop()
                used[k] = True
                e = edges[k]
                forward = e.samples[0] == v
                stack.append((e.samples[-1] if forward else e.samples[0], k, forward))
            else:
                stack.pop()
                if k_in is not None:
                    circuit.append((k_in, fwd_in))
        if not all(used):
            reached = {edges[k].name for k, _ in circuit}
            apart = [e for e in edges if e.name not in reached]
            ends_a = {e.samples[i] for k, _ in circuit for e in (edges[k],) for i in (0, -1)}
            ends_b = {e.samples[i] for e in apart for i in (0, -1)}
            a, b = min(((i, j) for i in ends_a for j in ends_b),
                       key=lambda ij: float(np.linalg.norm(coords[ij[0]] - coords[ij[1]])))
            ea = next(edges[k] for k, _ in circuit if a in (edges[k].samples[0], edges[k].samples[-1]))
            eb = next(e for e in apart if b in (e.samples[0], e.samples[-1]))
            gap = float(np.linalg.norm(coords[a] - coords[b])) / self.scale
            raise self.error(
                rec.line,
                f"loop {lname} is not one closed cycle: edges {', '.join(sorted(reached, key=_natural))} and "
                f"{', '.join(e.name for e in apart)} close separately; the nearest are edge {ea.name} at "
                f"{_vertex(a, point_names)} and edge {eb.name} at {_vertex(b, point_names)}, {gap:.6g} {self.units} apart",
            )
        circuit.reverse()
        return [(edges[k], fwd) for k, fwd in circuit]

    def _gap_error(self, rec: _Record, lname: str, edges: list[_Edge], dangling: list[tuple[int, int]],
                   point_names: list[str], coords: list[np.ndarray]) -> ReadError:
        """The ReadError for a loop with loose ends: the two nearest loose ends of
        different edges (or of one edge), their edges and the gap between them."""
        pairs = [(p, q) for i, p in enumerate(dangling) for q in dangling[i + 1:]] or [(dangling[0], dangling[0])]
        (va, ka), (vb, kb) = min(pairs, key=lambda pq: (float(np.linalg.norm(coords[pq[0][0]] - coords[pq[1][0]])),
                                                       pq[0][1] == pq[1][1]))
        ea, eb = edges[ka], edges[kb]
        gap = float(np.linalg.norm(coords[va] - coords[vb])) / self.scale
        return self.error(
            rec.line,
            f"loop {lname} is not closed: edge {ea.name} (v{ea.a[1:]}–v{ea.b[1:]}) ends at {_vertex(va, point_names)} "
            f"and edge {eb.name} (v{eb.a[1:]}–v{eb.b[1:]}) at {_vertex(vb, point_names)}, {gap:.6g} {self.units} apart",
        )


def _open_seam(walk: list[tuple[_Edge, bool]], seam: str, coords: list[np.ndarray]) -> list[tuple[_Edge, bool]]:
    """A loop with one seam, walked so that it opens the surface along the seam.

    ``walk``: (edge, forwards) pairs of a closed walk.  Rotated to start with the seam,
    it is seam, ring A, seam back, ring B; unrolled along the seam it bounds a band
    only when the two rings run round in opposite senses (the side of a cylinder:
    bottom circle one way, top circle the other), so ring B is reversed when they do
    not (the file's edge senses are not used, see :meth:`_Reader.chain`).
    """
    first = next(i for i, (e, _) in enumerate(walk) if e.name == seam)
    walk = walk[first:] + walk[:first]
    back = next(i for i, (e, _) in enumerate(walk) if i > 0 and e.name == seam)
    ring_a, ring_b = walk[1:back], walk[back + 1:]

    def circulation(ring):
        idx = [i for e, fwd in ring for i in (e.samples if fwd else e.samples[::-1])[:-1]]
        if len(idx) < 3:
            return np.zeros(3)
        p = np.asarray([coords[i] for i in idx])
        return np.cross(p, np.roll(p, -1, axis=0)).sum(axis=0)

    if float(circulation(ring_a) @ circulation(ring_b)) > 0:
        ring_b = [(e, not fwd) for e, fwd in reversed(ring_b)]
    return [walk[0], *ring_a, walk[back], *ring_b]


def _vertex(i: int, point_names: list[str]) -> str:
    """``vN`` for the point index of a vertex PN."""
    return "v" + point_names[i][1:] if i < len(point_names) else "an arc sample"


def _natural(name: str) -> tuple:
    """Sort key putting e2 before e10."""
    return tuple(int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name))


def _unit_and_norm(v: np.ndarray) -> tuple[np.ndarray, float]:
    """(v / |v|, |v|) without overflow: a normal written as 1e308, 0, 0 is +x (its norm,
    computed directly, overflows to inf, and v / inf is the zero vector)."""
    m = float(np.abs(v).max())
    if m == 0.0:
        return v, 0.0
    scaled = v / m
    n = float(np.linalg.norm(scaled))
    return scaled / n, m * n


def _terminator(text: str) -> int | None:
    """Index of the period that ends a record in ``text``, or None.

    A record ends at a period followed by white space or the end of the line, unless
    the period follows a digit in mid-line (``5. 3``), where it belongs to the number.
    """
    for m in re.finditer(r"\.(?=\s|$)", text):
        i = m.start()
        if i == 0 or not text[i - 1].isdigit() or not text[i + 1 :].strip():
            return i
    return None


def _clip(text: str, n: int = 60) -> str:
    return text if len(text) <= n else text[: n - 1] + "…"


def _items(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def _point_label(i: int, point_names: list[str]) -> str:
    if i < len(point_names):
        return f"point {point_names[i]}"
    return "an arc sample"


def _cdt(polygon):
    """Constrained Delaunay triangles of a polygon (with holes): list of (3, 2) arrays."""
    import shapely

    tris = shapely.constrained_delaunay_triangles(polygon)
    if tris.is_empty:
        return np.zeros((0, 3, 2))
    # every triangle's closed ring of 4 points, in one array: the first 3 of each
    parts = shapely.get_parts(tris)
    coords = shapely.get_coordinates(shapely.get_exterior_ring(parts))
    if len(coords) == 4 * len(parts):
        return coords.reshape(-1, 4, 2)[:, :3]
    return np.array([np.asarray(g.exterior.coords)[:3] for g in parts]).reshape(-1, 3, 2)  # (not triangles: kept as found)


def _triangles_from_2d(rings2d: list[np.ndarray], idx_loops: list[list[int]], reader: _Reader, rec: _Record, fname: str):
    """Triangulate rings (outer, holes) in 2-D; return (k, 3) point indices."""
    from shapely.geometry import Polygon

    lookup = {}
    for ring, idx in zip(rings2d, idx_loops):
        lookup.update(zip(map(tuple, np.asarray(ring, dtype=float).tolist()), idx))
    poly = Polygon(rings2d[0], [r for r in rings2d[1:]])
    if not poly.is_valid:
        from shapely.validation import explain_validity

        raise reader.error(rec.line, f"face {fname}: its loops do not bound a valid region ({explain_validity(poly)})")
    if poly.area <= reader.tol.area_mm2:
        raise reader.error(rec.line, f"face {fname} has zero area")
    corners = _cdt(poly)
    try:
        tris = [lookup[xy] for xy in map(tuple, corners.reshape(-1, 2).tolist())]
    except KeyError:
        raise reader.error(rec.line, f"face {fname}: its loops could not be triangulated without new points") from None
    return np.asarray(tris, dtype=np.int64).reshape(-1, 3)


def _triangulate_plane(idx_loops, pts, normal, reader, rec, fname):
    u, v = plane_basis(normal)
    rings = [np.column_stack([pts[idx] @ u, pts[idx] @ v]) for idx in idx_loops]
    tris = _triangles_from_2d(rings, idx_loops, reader, rec, fname)
    return _orient(tris, pts, normal)


def _orient(tris: np.ndarray, pts: np.ndarray, outward) -> np.ndarray:
    a, b, c = pts[tris[:, 0]], pts[tris[:, 1]], pts[tris[:, 2]]
    e1, e2 = b - a, c - a
    # (b - a) × (c - a) row by row: np.cross's arithmetic, without its set-up per face
    n = np.column_stack([e1[:, 1] * e2[:, 2] - e1[:, 2] * e2[:, 1], e1[:, 2] * e2[:, 0] - e1[:, 0] * e2[:, 2],
                         e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]])
    if callable(outward):
        want = np.array([outward(x) for x in (a + b + c) / 3])
    else:
        want = np.broadcast_to(outward, n.shape)
    flip = np.einsum("ij,ij->i", n, want) < 0
    tris = tris.copy()
    tris[flip] = tris[flip][:, ::-1]
    return tris


def _cylinder_face(fname, index, sname, s, convex, idx_loops, pts, face_edges, reader: _Reader, rec):
    axis, origin, r = s["axis"], s["origin"], s["radius"]
    u, v = plane_basis(axis)
    rings, wraps = [], []
    for idx in idx_loops:
        d = pts[idx] - origin
        theta = np.unwrap(np.arctan2(d @ v, d @ u))
        z = d @ axis
        closing = math.atan2(math.sin(theta[0] - theta[-1]), math.cos(theta[0] - theta[-1]))
        net = theta[-1] + closing - theta[0]
        wraps.append(abs(net) > math.pi)
        rings.append((theta, z))
    nwrap = sum(wraps)
    if nwrap not in (0, 2):
        raise reader.error(
            rec.line,
            f"face {fname} on cylinder {sname} has {nwrap} loop(s) that go round the axis; a cylindrical face needs 0 or 2",
        )
    rings2d: list[np.ndarray] = []
    loops_idx: list[list[int]] = []
    if nwrap == 2:
        (ta, za), (tb, zb) = [rings[i] for i in range(len(rings)) if wraps[i]]
        ia, ib = [idx_loops[i] for i in range(len(rings)) if wraps[i]]
        # order both rows by increasing angle, cut at the first row's first point
        if ta[-1] < ta[0]:
            ta, za, ia = ta[::-1], za[::-1], ia[::-1]
        if tb[-1] < tb[0]:
            tb, zb, ib = tb[::-1], zb[::-1], ib[::-1]
        t0 = ta[0]
        shift = 2 * math.pi * round((t0 - tb[0]) / (2 * math.pi))
        tb = tb + shift
        # rotate row b so that it starts at its point nearest to t0 and lies within [t0-π, t0+3π)
        k = int(np.argmin(np.abs(((tb - t0 + math.pi) % (2 * math.pi)) - math.pi)))
        tb = np.concatenate([tb[k:], tb[:k] + 2 * math.pi])
        tb = tb - 2 * math.pi * round((tb[0] - t0) / (2 * math.pi))
        zb = np.concatenate([zb[k:], zb[:k]])
        ib = list(ib[k:]) + list(ib[:k])
        row_a = np.column_stack([np.append(ta, ta[0] + 2 * math.pi) * r, np.append(za, za[0])])
        row_b = np.column_stack([np.append(tb, tb[0] + 2 * math.pi) * r, np.append(zb, zb[0])])
        outer = np.vstack([row_a, row_b[::-1]])
        outer_idx = list(ia) + [ia[0]] + list(reversed(list(ib) + [ib[0]]))
        rings2d.append(outer)
        loops_idx.append(outer_idx)
        holes = [i for i in range(len(rings)) if not wraps[i]]
        center_t = t0 + math.pi
    else:
        theta, z = rings[0]
        rings2d.append(np.column_stack([theta * r, z]))
        loops_idx.append(list(idx_loops[0]))
        holes = list(range(1, len(rings)))
        center_t = float(np.mean(theta))
    for i in holes:
        theta, z = rings[i]
        theta = theta + 2 * math.pi * round((center_t - float(np.mean(theta))) / (2 * math.pi))
        rings2d.append(np.column_stack([theta * r, z]))
        loops_idx.append(list(idx_loops[i]))
    # triangulate in the unrolled (arc length, height) plane; duplicate seam points get
    # distinct 2-D coordinates but the same point index
    from shapely.geometry import Polygon

    lookup = {}
    for ring, idx in zip(rings2d, loops_idx):
        for (x, y), i in zip(ring, idx):
            lookup[(float(x), float(y))] = i
    poly = Polygon(rings2d[0], rings2d[1:])
    if not poly.is_valid:
        from shapely.validation import explain_validity

        raise reader.error(rec.line, f"face {fname}: its loops do not bound a valid region on cylinder {sname} ({explain_validity(poly)})")
    tris2d = _cdt(poly)
    try:
        tris = np.asarray([[lookup[(float(x), float(y))] for x, y in t] for t in tris2d], dtype=np.int64).reshape(-1, 3)
    except KeyError:
        raise reader.error(rec.line, f"face {fname}: its loops could not be triangulated without new points") from None
    sign = 1.0 if convex else -1.0

    def outward(p):
        d = p - origin
        radial = d - (d @ axis) * axis
        return sign * radial

    tris = _orient(tris, pts, outward)
    # exact area and area centroid over the unrolled region (7-point Gauss rule per triangle)
    area = float(poly.area)
    moment = np.zeros(3)
    for t in tris2d:
        a, b, c = t
        jac = abs((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])) / 2
        for (l1, l2, l3), w in _GAUSS7:
            sx, zz = l1 * a + l2 * b + l3 * c
            th = sx / r
            p = origin + r * (math.cos(th) * u + math.sin(th) * v) + zz * axis
            moment += w * jac * p
    centroid = moment / area if area > 0 else pts[idx_loops[0]].mean(axis=0)
    oriented = tuple(readonly(pts[i]) for i in idx_loops)
    face = Face(
        name=fname, index=index, kind="cylinder", surface_type="cylinder", surface=sname,
        loops=oriented, area=area, centroid=readonly(centroid), label="curved",
        axis=readonly(axis), origin=readonly(origin), radius=r, convex=convex, edges=face_edges,
    )
    return face, tris


_A1, _B1 = 0.059715871789770, 0.470142064105115
_A2, _B2 = 0.797426985353087, 0.101286507323456
_GAUSS7 = [
    ((1 / 3, 1 / 3, 1 / 3), 0.225),
    ((_A1, _B1, _B1), 0.132394152788506),
    ((_B1, _A1, _B1), 0.132394152788506),
    ((_B1, _B1, _A1), 0.132394152788506),
    ((_A2, _B2, _B2), 0.125939180544827),
    ((_B2, _A2, _B2), 0.125939180544827),
    ((_B2, _B2, _A2), 0.125939180544827),
]


def _other_face(fname, index, sname, s, idx_loops, pts, face_edges, reader: _Reader, rec):
    from ..geometry import polygon_area_normal

    newell = polygon_area_normal(pts[idx_loops[0]])
    if np.linalg.norm(newell) < 1e-12:
        raise reader.error(rec.line, f"face {fname}: its outer loop encloses no area")
    n = unit(newell)
    u, v = plane_basis(n)
    rings = [np.column_stack([pts[idx] @ u, pts[idx] @ v]) for idx in idx_loops]
    tris = _orient(_triangles_from_2d(rings, idx_loops, reader, rec, fname), pts, n)
    area = float(sum(np.linalg.norm(np.cross(pts[b] - pts[a], pts[c] - pts[a])) / 2 for a, b, c in tris))
    centroid = pts[np.unique(np.concatenate(idx_loops))].mean(axis=0)
    face = Face(
        name=fname, index=index, kind="other", surface_type=s["name"], surface=sname,
        loops=tuple(readonly(pts[i]) for i in idx_loops), area=area, centroid=readonly(centroid),
        label="curved", edges=face_edges,
    )
    return face, tris


def _fix_other_winding(vertices, triangles, triangle_face, faces) -> np.ndarray:
    """Flip each 'other' face whose triangles disagree with their neighbours.

    Planes and cylinders are oriented from their surfaces; an 'other' face was meshed
    from its loops with an arbitrary side.  In a consistently oriented closed mesh every
    edge a face shares with a neighbour is traversed in opposite directions.
    """
    triangles = triangles.copy()
    directed: dict[tuple[int, int], int] = {}
    for t, f in zip(triangles, triangle_face):
        if faces[f].kind != "other":
            for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0])):
                directed[(int(a), int(b))] = f
    for f in [g.index for g in faces if g.kind == "other"]:
        mine = np.flatnonzero(triangle_face == f)
        same = opposite = 0
        for t in triangles[mine]:
            for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0])):
                if (int(a), int(b)) in directed:
                    same += 1
                elif (int(b), int(a)) in directed:
                    opposite += 1
        if same > opposite:
            triangles[mine] = triangles[mine][:, ::-1]
        for t in triangles[mine]:
            for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0])):
                directed[(int(a), int(b))] = f
    return triangles


def _check_closed(reader: _Reader, vertices, triangles) -> None:
    edges = np.sort(np.vstack([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    if (counts != 2).any():
        bad = int((counts != 2).sum())
        raise reader.error(None, f"the faces do not close into a solid: {bad} mesh edge(s) are not shared by exactly two faces")


def parse_flat(text: str, *, path: str = "<string>", units: str = "in", tolerances: Tolerances = DEFAULT_TOLERANCES,
               max_faces: int | None = None) -> Part:
    """Parse flat-file text into a :class:`Part` (mm).  ``units``: the file's length unit;
    ``max_faces``: LimitError when /FACES holds more records (None: no limit)."""
    if units not in UNIT_SCALE:
        raise ReadError(f"unknown units {units!r}; expected one of {', '.join(UNIT_SCALE)}", path=path)
    text = text[1:] if text.startswith("\ufeff") else text  # a byte-order mark is not text
    reader = _Reader(text, path, UNIT_SCALE[units], tolerances, max_faces)
    reader.units = units
    return reader.parse(Path(path).stem)


def read_flat(path: str | Path, *, units: str = "in", tolerances: Tolerances = DEFAULT_TOLERANCES,
              max_faces: int | None = None) -> Part:
    """Read an AMRF flat file.  The format has no units: ``units`` (default inches, as
    the AMRF's parts were) says what its numbers are."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ReadError(f"cannot read the file ({exc.strerror or exc})", path=str(path)) from None
    if b"\x00" in data[:4096]:
        raise ReadError("this is a binary file, not an AMRF flat file", path=str(path))
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]  # a UTF-8 byte-order mark (editors on Windows write one): not part of the text
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    return parse_flat(text, path=str(path), units=units, tolerances=tolerances, max_faces=max_faces)
