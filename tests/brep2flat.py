"""Write an OCCT solid as an AMRF flat file, the way a b-rep exporter does (for tests).

The flat file is a direct dump of the b-rep's topology: every vertex, every edge (a line,
or a circle with the edge running along the curve's parameter), every face with its
wires (outer first) and each wire's edges **in the order TopExp_Explorer visits them**,
with their orientation in the wire, not re-ordered head to tail. A cylinder's side keeps
OCCT's seam edge, used twice in its one wire. So this is what a naive exporter writes
from any b-rep modeller, and what the flat reader has to accept.

Only planes and cylinders, lines and circles are written (the flat file's geometry);
anything else raises ValueError.
"""

from __future__ import annotations

from OCP.BRepAdaptor import BRepAdaptor_Curve, BRepAdaptor_Surface
from OCP.BRepTools import BRepTools
from OCP.collections import IndexedMap_TopoDS_Shape_TopTools_ShapeMapHasher as IndexedMap
from OCP.GeomAbs import GeomAbs_CurveType, GeomAbs_SurfaceType
from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_FORWARD, TopAbs_REVERSED, TopAbs_VERTEX, TopAbs_WIRE
from OCP.TopExp import TopExp, TopExp_Explorer
from OCP.TopoDS import TopoDS


def _xyz(p) -> tuple[float, float, float]:
    return (p.X(), p.Y(), p.Z())


def _num(v) -> str:
    return ", ".join(repr(float(x)) for x in v)


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _map(shape, kind) -> IndexedMap:
    m = IndexedMap()
    TopExp.MapShapes_s(shape, kind, m)
    return m


def flat_from_shape(shape, name: str = "part", shuffle: int | None = None) -> str:
    """The flat-file text of ``shape`` (one closed solid, mm).  ``shuffle=seed`` lists
    each loop's edges in a random order instead (as some exporters do)."""
    import random

    rng = random.Random(shuffle) if shuffle is not None else None
    vmap, emap, fmap = _map(shape, TopAbs_VERTEX), _map(shape, TopAbs_EDGE), _map(shape, TopAbs_FACE)
    from OCP.BRep import BRep_Tool

    points = [_xyz(BRep_Tool.Pnt_s(TopoDS.Vertex(vmap.FindKey(i)))) for i in range(1, vmap.Size() + 1)]
    edges, curves = [], []
    for i in range(1, emap.Size() + 1):
        edge = TopoDS.Edge(emap.FindKey(i).Oriented(TopAbs_FORWARD))
        a = vmap.FindIndex(TopExp.FirstVertex_s(edge))
        b = vmap.FindIndex(TopExp.LastVertex_s(edge))
        curve = BRepAdaptor_Curve(edge)
        kind = curve.GetType()
        if kind == GeomAbs_CurveType.GeomAbs_Circle:
            # the edge runs along the circle's parameter: counter-clockwise about its axis
            circ = curve.Circle()
            curves.append(f"C{i}; CIRCLE; {_num(_xyz(circ.Location()))}; {_num(_xyz(circ.Axis().Direction()))}; "
                          f"{circ.Radius()!r}")
        elif kind != GeomAbs_CurveType.GeomAbs_Line:
            raise ValueError(f"edge {i}: a {kind} curve has no flat-file form")
        edges.append(f"e{i}; v{a}, v{b}; C{i} +")
    faces, loops, surfaces = [], [], []
    for i in range(1, fmap.Size() + 1):
        face = TopoDS.Face(fmap.FindKey(i))
        forward = face.Orientation() != TopAbs_REVERSED
        surf = BRepAdaptor_Surface(face)
        kind = surf.GetType()
        if kind == GeomAbs_SurfaceType.GeomAbs_Plane:
            pos = surf.Plane().Position()
            n = _cross(_xyz(pos.XDirection()), _xyz(pos.YDirection()))  # the surface's normal (D1u × D1v)
            if not forward:
                n = tuple(-x for x in n)
            d = sum(x * y for x, y in zip(n, _xyz(pos.Location())))
            surfaces.append(f"S{i}; PLANE; {_num(n)}; {d!r}")
        elif kind == GeomAbs_SurfaceType.GeomAbs_Cylinder:
            cyl = surf.Cylinder()
            pos = cyl.Position()
            # D1u × D1v points away from the axis for a right-handed frame: then a forward
            # face has the material inside
            inside = pos.Direct() == forward
            surfaces.append(f"S{i}; CYLINDER; {_num(_xyz(pos.Location()))}; {_num(_xyz(pos.Direction()))}; "
                            f"{cyl.Radius()!r}; {'OUT' if inside else 'IN'}")
        else:
            raise ValueError(f"face {i}: a {kind} surface has no flat-file form")
        wires = [BRepTools.OuterWire_s(face)]
        w = TopExp_Explorer(face, TopAbs_WIRE)
        while w.More():
            if not any(w.Current().IsSame(x) for x in wires):
                wires.append(TopoDS.Wire(w.Current()))
            w.Next()
        names = []
        for wire in wires:
            uses = []
            e = TopExp_Explorer(wire, TopAbs_EDGE)
            while e.More():
                sense = "+" if e.Current().Orientation() == TopAbs_FORWARD else "-"
                uses.append(f"e{emap.FindIndex(e.Current())} {sense}")
                e.Next()
            if rng is not None:
                rng.shuffle(uses)
            loops.append(f"loop{len(loops) + 1}; " + ", ".join(uses))
            names.append(f"loop{len(loops)}")
        faces.append(f"f{i}; {', '.join(names)}; S{i} +")

    def section(tag, records):
        return [f"/{tag}", *(f"  {r} ." for r in records), f"/END_{tag}"]

    out = ["/PART MODEL", "/HEADER", f"  PART_NAME = '{name}' .", "/END_HEADER", "/TOPOLOGY"]
    out += section("SHELLS", ["s1; " + ", ".join(f"f{i}" for i in range(1, fmap.Size() + 1))])
    out += section("FACES", faces) + section("LOOPS", loops) + section("EDGES", edges)
    out += ["/END_TOPOLOGY", "/GEOMETRY"]
    out += section("SURFACES", surfaces) + section("CURVES", curves)
    out += section("POINTS", [f"P{k}; {_num(p)}" for k, p in enumerate(points, start=1)])
    out += ["/END_GEOMETRY", "/END_MODEL", ""]
    return "\n".join(out)
