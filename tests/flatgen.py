"""Write AMRF flat files for prisms, for tests.

``prism(profile, height, holes=…)`` extrudes a 2-D profile (counter-clockwise (x, z)
points) along +y from y = 0 to y = height, so the profile's edges become side faces and
the caps are the y = 0 and y = height faces.  Circular holes through the prism (along
y) use the CYLINDER/CIRCLE extension.

``seams=True`` writes each cylinder as b-rep writers do: one loop of circle, seam,
circle, seam reversed (else two loops of one circle each).  ``shuffle=seed`` lists every
loop's edges in a random order (as some exporters do).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass
class _Flat:
    points: list[tuple[float, float, float]] = field(default_factory=list)
    edges: list[tuple[int, int, str]] = field(default_factory=list)
    curves: list[str] = field(default_factory=list)
    loops: list[list[int]] = field(default_factory=list)
    faces: list[tuple[list[int], str]] = field(default_factory=list)
    surfaces: list[str] = field(default_factory=list)
    R: object = None
    T: object = None

    def pt(self, p):
        import numpy as np

        return tuple(float(x) for x in (self.R @ np.asarray(p, dtype=float) + self.T))

    def vec(self, v):
        import numpy as np

        return tuple(float(x) for x in (self.R @ np.asarray(v, dtype=float)))

    def point(self, p) -> int:
        self.points.append(self.pt(p))
        return len(self.points)

    def edge(self, a: int, b: int, curve: str | None = None) -> int:
        if curve is None:
            curve = f"C{len(self.edges) + 1}"
        self.edges.append((a, b, curve))
        return len(self.edges)

    def surface(self, text: str) -> str:
        self.surfaces.append(text)
        return f"S{len(self.surfaces)}"

    def loop(self, edges: list[int]) -> int:
        self.loops.append(edges)
        return len(self.loops)

    def face(self, loops: list[int], surface: str) -> None:
        self.faces.append((loops, surface))

    def text(self, name: str, shuffle: int | None = None) -> str:
        n = len(self.faces)
        out = ["/PART MODEL", "/HEADER", f"  PART_NAME = '{name}' .", "/END_HEADER", "/TOPOLOGY", "/SHELLS"]
        out.append("  s1; " + ", ".join(f"f{i + 1}" for i in range(n)) + " .")
        out += ["/END_SHELLS", "/FACES"]
        for i, (loops, s) in enumerate(self.faces):
            out.append(f"  f{i + 1}; " + ", ".join(f"loop{k}" for k in loops) + f"; {s} + .")
        out += ["/END_FACES", "/LOOPS"]
        rng = None
        if shuffle is not None:
            import random

            rng = random.Random(shuffle)
        for i, edges in enumerate(self.loops):
            edges = list(edges)
            if rng is not None:
                while len(edges) > 1 and edges == list(self.loops[i]):
                    rng.shuffle(edges)
            # a negative number is the edge walked backwards (the second use of a seam)
            out.append(f"  loop{i + 1}; " + ", ".join(f"e{abs(e)} {'+' if e > 0 else '-'}" for e in edges) + " .")
        out += ["/END_LOOPS", "/EDGES"]
        for i, (a, b, c) in enumerate(self.edges):
            out.append(f"  e{i + 1}; v{a}, v{b}; {c} + .")
        out += ["/END_EDGES", "/END_TOPOLOGY", "/GEOMETRY", "/SURFACES"]
        for i, s in enumerate(self.surfaces):
            out.append(f"  S{i + 1}; {s} .")
        out += ["/END_SURFACES", "/CURVES"]
        out += [f"  {c} ." for c in self.curves]
        out += ["/END_CURVES", "/POINTS"]
        for i, p in enumerate(self.points):
            out.append(f"  P{i + 1}; {p[0]!r}, {p[1]!r}, {p[2]!r} .")
        out += ["/END_POINTS", "/END_GEOMETRY", "/END_MODEL", ""]
        return "\n".join(out)


def _plane(normal, point) -> str:
    d = sum(n * p for n, p in zip(normal, point))
    return f"PLANE; {normal[0]!r}, {normal[1]!r}, {normal[2]!r}; {d!r}"


def prism(profile, height: float, *, holes=(), name: str = "prism", rotation=None, translation=(0, 0, 0),
          seams: bool = False, shuffle: int | None = None) -> str:
    """Flat-file text of ``profile`` (CCW list of (x, z)) extruded along y by ``height``.

    holes : (cx, cz, r) circles cut through the whole prism along y.
    seams, shuffle : see the module's docstring.
    rotation, translation : a rigid motion (3×3, 3) applied to the whole part.
    """
    import numpy as np

    R = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    T = np.asarray(translation, dtype=float)
    f = _Flat(R=R, T=T)
    n = len(profile)
    bottom = [f.point((x, 0.0, z)) for x, z in profile]
    top = [f.point((x, height, z)) for x, z in profile]
    bot_e = [f.edge(bottom[i], bottom[(i + 1) % n]) for i in range(n)]
    top_e = [f.edge(top[i], top[(i + 1) % n]) for i in range(n)]
    ver_e = [f.edge(bottom[i], top[i]) for i in range(n)]
    # side faces: outward normal of a CCW (x, z) profile edge (dx, dz) is (dz, -dx) in (x, z)
    for i in range(n):
        (x0, z0), (x1, z1) = profile[i], profile[(i + 1) % n]
        dx, dz = x1 - x0, z1 - z0
        length = math.hypot(dx, dz)
        normal = (dz / length, 0.0, -dx / length)
        s = f.surface(_plane(f.vec(normal), f.pt((x0, 0.0, z0))))
        lp = f.loop([bot_e[i], ver_e[(i + 1) % n], top_e[i], ver_e[i]])
        f.face([lp], s)
    # circular holes: each a cylinder face (material outside) between two circles
    cap_holes_bottom, cap_holes_top = [], []
    for cx, cz, r in holes:
        pb = f.point((cx + r, 0.0, cz))
        pt = f.point((cx + r, height, cz))
        ax = ", ".join(repr(x) for x in f.vec((0, 1, 0)))
        c0 = ", ".join(repr(x) for x in f.pt((cx, 0.0, cz)))
        c1 = ", ".join(repr(x) for x in f.pt((cx, height, cz)))
        f.curves.append(f"C{len(f.edges) + 1}; CIRCLE; {c0}; {ax}; {r!r}")
        cb = f.curves[-1].split(";")[0]
        eb = f.edge(pb, pb, cb)
        f.curves.append(f"C{len(f.edges) + 1}; CIRCLE; {c1}; {ax}; {r!r}")
        ct = f.curves[-1].split(";")[0]
        et = f.edge(pt, pt, ct)
        s = f.surface(f"CYLINDER; {c0}; {ax}; {r!r}; IN")
        if seams:
            es = f.edge(pb, pt)  # a straight seam along the hole
            f.face([f.loop([eb, es, et, -es])], s)
        else:
            lb = f.loop([eb])
            lt = f.loop([et])
            f.face([lb, lt], s)
        cap_holes_bottom.append(f.loop([eb]))
        cap_holes_top.append(f.loop([et]))
    # caps: y = 0 (normal -y) and y = height (normal +y), holes as inner loops
    s0 = f.surface(_plane(f.vec((0.0, -1.0, 0.0)), f.pt((0.0, 0.0, 0.0))))
    l0 = f.loop(bot_e)
    f.face([l0, *cap_holes_bottom], s0)
    s1 = f.surface(_plane(f.vec((0.0, 1.0, 0.0)), f.pt((0.0, height, 0.0))))
    l1 = f.loop(top_e)
    f.face([l1, *cap_holes_top], s1)
    return f.text(name, shuffle)


def box(a: float, b: float, c: float, *, name: str = "box", **motion) -> str:
    """An a (x) × b (y) × c (z) box at the origin (then moved by ``motion``)."""
    return prism([(0, 0), (a, 0), (a, c), (0, c)], b, name=name, **motion)


def shaft(radius: float, length: float, *, name: str = "shaft", shuffle: int | None = None) -> str:
    """A round shaft along +z from the origin as a b-rep writer makes it: the side is one
    face with one loop (bottom circle, seam, top circle, seam reversed), f1 the side,
    f2 the bottom (z = 0), f3 the top."""
    import numpy as np

    f = _Flat(R=np.eye(3), T=np.zeros(3))
    pb = f.point((radius, 0.0, 0.0))
    pt = f.point((radius, 0.0, length))
    f.curves.append(f"C1; CIRCLE; 0.0, 0.0, 0.0; 0.0, 0.0, 1.0; {radius!r}")
    eb = f.edge(pb, pb, "C1")
    f.curves.append(f"C2; CIRCLE; 0.0, 0.0, {length!r}; 0.0, 0.0, 1.0; {radius!r}")
    et = f.edge(pt, pt, "C2")
    es = f.edge(pb, pt, "C3")  # no /CURVES record: a straight line
    side = f.surface(f"CYLINDER; 0.0, 0.0, 0.0; 0.0, 0.0, 1.0; {radius!r}; OUT")
    f.face([f.loop([eb, es, -et, -es])], side)
    f.face([f.loop([eb])], f.surface(_plane((0.0, 0.0, -1.0), (0.0, 0.0, 0.0))))
    f.face([f.loop([et])], f.surface(_plane((0.0, 0.0, 1.0), (0.0, 0.0, length))))
    return f.text(name, shuffle)


def round_bar(radius: float, length: float, *, name: str = "bar") -> str:
    """A round bar (a boss) along +z from the origin: one outer cylinder and two end caps,
    written with the CYLINDER/CIRCLE extension (f1 the cylinder, f2 the bottom, f3 the top)."""
    r, h = f"{radius:g}", f"{length:g}"
    return f"""/PART MODEL
/HEADER
  PART_NAME = '{name}' .
/END_HEADER
/TOPOLOGY
/SHELLS
  s1; f1, f2, f3 .
/END_SHELLS
/FACES
  f1; loop1, loop2; S1 + .
  f2; loop3; S2 + .
  f3; loop4; S3 + .
/END_FACES
/LOOPS
  loop1; e1 + .
  loop2; e2 + .
  loop3; e1 - .
  loop4; e2 + .
/END_LOOPS
/EDGES
  e1; v1, v1; C1 + .
  e2; v2, v2; C2 + .
/END_EDGES
/END_TOPOLOGY
/GEOMETRY
/SURFACES
  S1; CYLINDER; 0, 0, 0; 0, 0, 1; {r}; OUT .
  S2; PLANE; 0, 0, -1; 0 .
  S3; PLANE; 0, 0, 1; {h} .
/END_SURFACES
/CURVES
  C1; CIRCLE; 0, 0, 0; 0, 0, 1; {r} .
  C2; CIRCLE; 0, 0, {h}; 0, 0, 1; {r} .
/END_CURVES
/POINTS
  P1; {r}, 0, 0 .
  P2; {r}, 0, {h} .
/END_POINTS
/END_GEOMETRY
/END_MODEL
"""
