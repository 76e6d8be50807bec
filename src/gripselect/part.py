"""The part model every stage works on (the thesis' FACER output, and more).

A :class:`Part` is read-only plain data: its faces (plane, cylinder or other, each with
loops, area, centroid and normal or axis), a closed triangle mesh of its boundary, and
its mass properties computed from that closed boundary (or given exactly by a CAD
kernel).  Readers build parts with :func:`make_part`; nothing downstream knows which
file format a part came from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Mapping, Sequence

import numpy as np

from .errors import ReadError, SetupError
from .geometry import axis_label, plane_basis, readonly, unit
from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = [
    "Face",
    "Part",
    "MassProperties",
    "make_part",
    "mass_from_mesh",
    "planar_polygon",
    "plane_face",
    "FACE_KINDS",
    "ORIENTATION_LABELS",
]

FACE_KINDS = ("plane", "cylinder", "other")
ORIENTATION_LABELS = ("x-y", "y-z", "z-x", "oblique")


@dataclass(frozen=True, eq=False)
class Face:
    """One face of the part.

    name : the source's name (``f1`` from a flat file or STEP, ``r1`` for a mesh region).
    index : position in ``Part.faces`` (0-based).
    kind : ``plane``, ``cylinder`` or ``other``.
    surface_type : the finer type (``plane``, ``cylinder``, ``cone``, ``sphere``,
        ``torus``, ``bspline``, …).
    surface : the source's surface name (``S1``), or "" when the format has none.
    loops : tuple of (k, 3) float arrays, mm; the outer loop first, then holes.
        Closed polylines: the first point is not repeated.  Outer loops run
        counter-clockwise about the outward normal of a planar face.
    area : mm², holes subtracted.
    centroid : (3,) mm, the area centroid.
    normal : (3,) unit outward normal of a plane, else None.
    offset : plane offset d in normal·x = d (mm), else None.
    axis, origin, radius : a cylinder's unit axis (3,), a point on it (3,) and radius (mm).
    convex : for a cylinder, True when the material is inside it (a shaft or boss),
        False for a hole; None for other kinds.
    label : ``x-y``, ``y-z``, ``z-x`` or ``oblique`` for planes; ``curved`` otherwise.
    edges : names of the edges bounding the face.
    cad_name : the face's own name in the file (a named STEP ADVANCED_FACE), else None.
    color : the face's colour in the file, ``#rrggbb`` (its own, else its solid's), else None.
    """

    name: str
    index: int
    kind: str
    surface_type: str
    surface: str
    loops: tuple[np.ndarray, ...]
    area: float
    centroid: np.ndarray
    label: str
    normal: np.ndarray | None = None
    offset: float | None = None
    axis: np.ndarray | None = None
    origin: np.ndarray | None = None
    radius: float | None = None
    convex: bool | None = None
    edges: tuple[str, ...] = ()
    cad_name: str | None = None
    color: str | None = None

    def __repr__(self) -> str:
        def v(a):
            return "(" + ", ".join(f"{x:.3g}" for x in np.asarray(a).ravel()) + ")"

        geo = (f", normal {v(self.normal)}" if self.normal is not None else
               f", axis {v(self.axis)}, radius {self.radius:.4g} mm" if self.axis is not None and self.radius is not None else "")
        return f"<Face {self.name} {self.surface_type} {self.label}, area {self.area:.4g} mm²{geo}>"

    def __post_init__(self) -> None:
        if self.kind not in FACE_KINDS:
            raise ValueError(f"face {self.name}: kind {self.kind!r} is not one of {FACE_KINDS}")
        if self.kind == "plane" and (self.normal is None or self.offset is None):
            raise ValueError(f"face {self.name}: a plane needs a normal and an offset")
        if self.kind == "cylinder" and (self.axis is None or self.origin is None or self.radius is None):
            raise ValueError(f"face {self.name}: a cylinder needs an axis, an origin and a radius")

    @property
    def is_plane(self) -> bool:
        return self.kind == "plane"

    def polygon(self, origin: np.ndarray, u: np.ndarray, v: np.ndarray):
        """The face's loops projected on the plane (origin, u, v) as a valid shapely geometry.

        Meaningful for planar faces: a Polygon or MultiPolygon in (u, v) mm coordinates,
        holes subtracted.
        """
        return planar_polygon(self.loops, origin, u, v)

    @cached_property
    def basis(self) -> tuple[np.ndarray, np.ndarray]:
        """(u, v): the deterministic in-plane basis of a planar face (see plane_basis)."""
        if self.normal is None:
            raise ValueError(f"face {self.name} is not planar")
        return plane_basis(self.normal)

    @cached_property
    def polygon2d(self):
        """The face in its own basis (origin at the world origin): a shapely geometry."""
        u, v = self.basis
        return self.polygon(np.zeros(3), u, v)


def planar_polygon(loops: Sequence[np.ndarray], origin, u, v, grid: float = DEFAULT_TOLERANCES.linear_mm * 1e-3):
    """Project loops (outer first, then holes) on a plane and build a valid polygon.

    Returns a shapely Polygon or MultiPolygon (possibly empty), mm.  Holes are cut with
    a snap-rounded overlay on a ``grid`` (mm) for robustness.
    """
    from shapely.geometry import Polygon

    origin = np.asarray(origin, dtype=float)
    rings = []
    for loop in loops:
        d = np.asarray(loop, dtype=float) - origin
        rings.append(np.column_stack([d @ u, d @ v]))
    if not rings or len(rings[0]) < 3:
        return Polygon()
    holes = [h for h in rings[1:] if len(h) >= 3]
    direct = Polygon(rings[0], holes)
    if direct.is_valid:
        return direct  # exact: no overlay needed
    result = _valid_area(Polygon(rings[0]))
    for hole in rings[1:]:
        if len(hole) >= 3 and not result.is_empty:
            h = _valid_area(Polygon(hole))
            if not h.is_empty:
                result = _area_part(result.difference(h, grid_size=grid))
    return result


def _area_part(g):
    """The polygonal part of a geometry (Polygon or MultiPolygon, possibly empty)."""
    import shapely
    from shapely.geometry import Polygon

    if g.geom_type in ("Polygon", "MultiPolygon"):
        return g
    polys = [x for x in getattr(g, "geoms", []) if x.geom_type in ("Polygon", "MultiPolygon")]
    return shapely.union_all(polys) if polys else Polygon()


def _valid_area(poly):
    """A polygon made valid, keeping only its area: make_valid turns a self-touching ring
    into a collection of polygons and lines, which the overlay refuses (mixed dimensions)."""
    import shapely

    return poly if poly.is_valid else _area_part(shapely.make_valid(poly))


@dataclass(frozen=True)
class MassProperties:
    """Mass properties of the solid per unit density.

    volume : mm³.
    centroid : (3,) mm, the centre of volume (= centre of mass for uniform density).
    inertia : (3, 3) mm⁵, the second moment of volume about the centroid in part axes;
        multiply by a density (kg/mm³) to get kg·mm².
    exact : True when a CAD kernel computed it from exact geometry, False when it comes
        from the triangle mesh.
    """

    volume: float
    centroid: np.ndarray
    inertia: np.ndarray
    exact: bool

    def mass(self, density: float | str) -> float:
        """The mass at ``density``: kg/m³ (7850) or a material name (``steel``, see
        :data:`gripselect.devices.MATERIALS`).

        Returns
        -------
        float, kg

        Raises
        ------
        UsageError
            for a density that is not a positive finite number, or an unknown material
            (with the nearest name: "did you mean …").
        """
        return self.volume * 1e-9 * _density(density)

    __call__ = mass  # part.mass(7850): part.mass is this object

    def __repr__(self) -> str:
        c = ", ".join(f"{x:.4g}" for x in np.asarray(self.centroid).ravel())
        return f"<MassProperties volume {self.volume:.6g} mm³, centroid ({c}) mm, {'exact' if self.exact else 'from the mesh'}>"


def _density(density) -> float:
    """kg/m³ from a number or a material name; UsageError otherwise."""
    from .errors import UsageError

    if isinstance(density, str):
        from .devices import MATERIALS
        from .suggest import did_you_mean

        if density not in MATERIALS:
            raise UsageError(f"unknown material {density!r}{did_you_mean(density, MATERIALS)}; "
                             f"known: {', '.join(sorted(MATERIALS))}")
        return float(MATERIALS[density])
    if isinstance(density, bool) or not isinstance(density, (int, float)) or not math.isfinite(density) or density <= 0:
        raise UsageError(f"density must be a positive number of kg/m³ or a material name, found {density!r}")
    return float(density)


def mass_from_mesh(vertices: np.ndarray, triangles: np.ndarray) -> MassProperties:
    """Volume, centroid and inertia of a closed, outward-oriented triangle mesh.

    vertices : (n, 3) float mm.  triangles : (m, 3) int.
    The divergence theorem over the boundary: each triangle with the origin spans a
    signed tetrahedron, and the volume integrals of 1, x, x² and xy are sums of
    polynomials of its corners (D. Eberly, "Polyhedral Mass Properties (Revisited)",
    2002; the same integrals as trimesh's ``mass_properties``, in numpy here so the
    flat-file and mesh paths need not import trimesh).  Exact for a polyhedron, and
    independent of how the faces are split into triangles.  The inertia is about the
    centroid, for unit density (mm⁵).
    """
    tri = np.asarray(vertices, dtype=float)[np.asarray(triangles, dtype=np.intp)]  # (m, 3 corners, 3 axes)
    if tri.size == 0:
        raise ValueError("the boundary has no triangles")
    w0, w1, w2 = tri[:, 0], tri[:, 1], tri[:, 2]  # (m, 3): x, y, z of each corner
    d = np.cross(w1 - w0, w2 - w0)
    t0 = w0 + w1
    f1 = t0 + w2
    t1 = w0 * w0
    t2 = t1 + w1 * t0
    f2 = t2 + w2 * f1
    f3 = w0 * t1 + w1 * t2 + w2 * f2
    g0, g1, g2 = f2 + w0 * (f1 + w0), f2 + w1 * (f1 + w1), f2 + w2 * (f1 + w2)
    volume = float((d[:, 0] * f1[:, 0]).sum() / 6.0)
    if not math.isfinite(volume) or volume <= 0:
        raise ValueError(f"the boundary encloses no positive volume (volume {volume:g} mm³)")
    first = (d * f2).sum(axis=0) / 24.0  # ∫x, ∫y, ∫z
    second = (d * f3).sum(axis=0) / 60.0  # ∫x², ∫y², ∫z²
    # ∫xy, ∫yz, ∫zx
    nxt = [1, 2, 0]
    cross = np.array([(d[:, k] * (w0[:, nxt[k]] * g0[:, k] + w1[:, nxt[k]] * g1[:, k] + w2[:, nxt[k]] * g2[:, k])).sum()
                      for k in range(3)]) / 120.0
    c = first / volume
    xx, yy, zz = second - volume * c * c
    xy = cross[0] - volume * c[0] * c[1]
    yz = cross[1] - volume * c[1] * c[2]
    zx = cross[2] - volume * c[2] * c[0]
    inertia = np.array([[yy + zz, -xy, -zx], [-xy, xx + zz, -yz], [-zx, -yz, xx + yy]])
    return MassProperties(volume=volume, centroid=c, inertia=inertia, exact=False)


@dataclass(frozen=True, eq=False)
class Part:
    """A solid part, in millimetres, in its own (part) frame.

    name : the part's name (from the file's header or file name).
    source : the path it was read from.
    format : ``flat``, ``step``, ``iges``, ``brep``, ``stl``, ``obj``, …
    units : the source's units (``in``, ``mm``, …), echoed in outputs.
    counts : the reader's entity counts (the thesis' PARSER row), e.g. shells, faces,
        loops, edges, surfaces, curves, points.
    faces : every face, in the source's order.
    vertices : (n, 3) float mm, mesh vertices.  triangles : (m, 3) int, outward-oriented.
    triangle_face : (m,) int, the index of the face each triangle belongs to.
    mass_properties : volume, centroid, inertia (:class:`MassProperties`, per unit density).
    mass : the same object, callable: ``part.mass(7850)`` or ``part.mass("steel")`` is
        the mass in kg (``part.mass.volume`` also still works).
    trimesh : the boundary as a ``trimesh.Trimesh``.
    entities : maps every nameable entity (faces, surfaces, edges, loops, regions, and
        the file's face colours ``#rrggbb``) to the names of the faces it touches; used to
        resolve ``--expose``, ``--expose-color`` and ``--rest-on``.
    warnings : what the reader repaired or approximated.
    """

    name: str
    source: str
    format: str
    units: str
    counts: Mapping[str, int]
    faces: tuple[Face, ...]
    vertices: np.ndarray
    triangles: np.ndarray
    triangle_face: np.ndarray
    mass_properties: MassProperties
    entities: Mapping[str, tuple[str, ...]]
    warnings: tuple[str, ...] = ()
    meta: Mapping[str, object] = field(default_factory=dict)

    # -- look-ups -----------------------------------------------------------------
    @cached_property
    def face_by_name(self) -> dict[str, Face]:
        return {f.name: f for f in self.faces}

    def face(self, name: str) -> Face:
        """The face called ``name`` (``f4``, ``r2``).

        Returns
        -------
        Face

        Raises
        ------
        SetupError
            when the part has no such face (the message gives the range of its names).
        """
        try:
            return self.face_by_name[name]
        except KeyError:
            raise SetupError(f"part {self.name} has no face {name!r} (faces: {_name_range(self.faces)})") from None

    def resolve(self, entity: str) -> tuple[str, ...]:
        """The faces an entity name touches: a face itself, a surface's faces, an edge's faces.

        Returns
        -------
        tuple of str, face names

        Raises
        ------
        SetupError
            when the part names no such entity (the message lists the kinds it names).
        """
        if entity.startswith("#"):
            return self._faces_of_color(entity)
        try:
            return self.entities[entity]
        except KeyError:
            kinds = sorted({_kind_of(k) for k in self.entities if not k.startswith("#")})
            raise SetupError(
                f"part {self.name} has no entity {entity!r}; it names {', '.join(kinds)}"
            ) from None

    def _faces_of_color(self, color: str) -> tuple[str, ...]:
        """The faces of a colour ``#RRGGBB`` (any case, or ``#rgb``) the file gave them."""
        want = normalise_color(color)
        if want is None:
            raise SetupError(f"{color!r} is not a colour: expected #RRGGBB, like '#ff0000'")
        if want in self.entities:
            return self.entities[want]
        have = sorted(k for k in self.entities if k.startswith("#"))
        if not have:
            raise SetupError(f"part {self.name} has no face of colour {want}: its file gives its faces no colours")
        raise SetupError(f"part {self.name} has no face of colour {want}; its faces' colours are {', '.join(have)}")

    # -- derived geometry -------------------------------------------------------------
    @property
    def mass(self) -> MassProperties:
        """The mass properties, callable for kg: ``part.mass(density)`` with density in
        kg/m³ or a material name returns kg; ``part.mass.volume`` etc. are
        :attr:`mass_properties`' fields."""
        return self.mass_properties

    @property
    def volume(self) -> float:
        """mm³"""
        return self.mass_properties.volume

    @property
    def centroid(self) -> np.ndarray:
        """(3,) mm, the centre of volume."""
        return self.mass_properties.centroid

    def __repr__(self) -> str:
        planar = len(self.planar_faces)
        size = " × ".join(f"{x:.4g}" for x in self.bounds[1] - self.bounds[0])
        return (f"<gripselect.Part {self.name!r} ({self.format}, {self.units}): {len(self.faces)} faces "
                f"({planar} planar), {len(self.triangles)} triangles, {size} mm, volume {self.volume:.6g} mm³>")

    @cached_property
    def bounds(self) -> np.ndarray:
        """(2, 3) mm: min and max corners of the mesh."""
        return readonly(np.vstack([self.vertices.min(axis=0), self.vertices.max(axis=0)]))

    @cached_property
    def radius(self) -> float:
        """mm: the largest distance from the centroid to the boundary (rotation-invariant size)."""
        return float(np.linalg.norm(self.vertices - self.centroid, axis=1).max())

    @cached_property
    def planar_faces(self) -> tuple[Face, ...]:
        return tuple(f for f in self.faces if f.kind == "plane")

    @cached_property
    def label_counts(self) -> dict[str, int]:
        """Planar faces per orientation label (the thesis' FACER row)."""
        out = {k: 0 for k in ORIENTATION_LABELS}
        for f in self.planar_faces:
            out[f.label] += 1
        return out

    @cached_property
    def kind_counts(self) -> dict[str, int]:
        out = {k: 0 for k in FACE_KINDS}
        for f in self.faces:
            out[f.kind] += 1
        return out

    @cached_property
    def surface_type_counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for f in self.faces:
            out[f.surface_type] = out.get(f.surface_type, 0) + 1
        return dict(sorted(out.items(), key=lambda kv: (-kv[1], kv[0])))

    @cached_property
    def trimesh(self):
        """The boundary as a ``trimesh.Trimesh`` (built on first use)."""
        import trimesh

        return trimesh.Trimesh(vertices=np.array(self.vertices), faces=np.array(self.triangles), process=False)

    @cached_property
    def face_triangles(self) -> tuple[np.ndarray, ...]:
        """For each face, the indices (k,) of its triangles in ``triangles``."""
        order = np.argsort(self.triangle_face, kind="stable")
        splits = np.searchsorted(self.triangle_face[order], np.arange(len(self.faces) + 1))
        return tuple(readonly(order[splits[i] : splits[i + 1]]) for i in range(len(self.faces)))

    def summary(self) -> dict:
        """The PARSER and FACER rows as plain data."""
        return {
            "name": self.name,
            "source": self.source,
            "format": self.format,
            "units": self.units,
            "counts": dict(self.counts),
            "faces_by_kind": dict(self.kind_counts),
            "faces_by_surface": dict(self.surface_type_counts),
            "planar_faces": dict(self.label_counts),
            "volume_mm3": self.volume,
            "centroid_mm": self.centroid.tolist(),
            "bounds_mm": self.bounds.tolist(),
            "mass_exact": self.mass_properties.exact,
            "warnings": list(self.warnings),
        }


def _name_range(faces: Sequence[Face]) -> str:
    if not faces:
        return "none"
    if len(faces) <= 6:
        return ", ".join(f.name for f in faces)
    return f"{faces[0].name} … {faces[-1].name}"


def _kind_of(name: str) -> str:
    prefix = name.rstrip("0123456789")
    return {
        "f": "faces f…",
        "S": "surfaces S…",
        "e": "edges e…",
        "loop": "loops loop…",
        "r": "regions r…",
        "s": "shells s…",
    }.get(prefix, f"{prefix}…")


def normalise_color(text: str) -> str | None:
    """``#RRGGBB`` or ``#rgb`` (any case) → ``#rrggbb``; None if ``text`` is not one."""
    t = text.strip().lower()
    h = t[1:] if t.startswith("#") else ""
    if len(h) == 3:
        h = "".join(c * 2 for c in h)
    if len(h) != 6 or any(c not in "0123456789abcdef" for c in h):
        return None
    return "#" + h


def make_part(
    *,
    name: str,
    source: str,
    format: str,
    units: str,
    counts: Mapping[str, int],
    faces: Sequence[Face],
    vertices: np.ndarray,
    triangles: np.ndarray,
    triangle_face: np.ndarray,
    entities: Mapping[str, Sequence[str]] | None = None,
    mass: MassProperties | None = None,
    warnings: Sequence[str] = (),
    meta: Mapping[str, object] | None = None,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
) -> Part:
    """Assemble and check a :class:`Part`.

    Computes the mass properties from the mesh when ``mass`` is None; the mesh must then
    be closed and outward-oriented.  Entity names default to the face names; each face
    also maps to itself.  Raises :class:`ReadError` (with ``source``) when the mesh is
    empty, encloses no volume or a face index is out of range.
    """
    vertices = np.asarray(vertices, dtype=float).reshape(-1, 3)
    triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    triangle_face = np.asarray(triangle_face, dtype=np.int64).reshape(-1)
    if len(faces) == 0:
        raise ReadError("the part has no faces", path=source)
    if len(triangles) == 0:
        raise ReadError("the part's boundary could not be triangulated (no triangles)", path=source)
    if len(triangle_face) != len(triangles):
        raise ValueError("triangle_face must give one face per triangle")
    if triangle_face.min() < 0 or triangle_face.max() >= len(faces):
        raise ValueError("triangle_face refers to a face that does not exist")
    if not np.isfinite(vertices).all():
        raise ReadError("the part's mesh has non-finite coordinates", path=source)
    if mass is None:
        try:
            mass = mass_from_mesh(vertices, triangles)
        except ValueError as exc:
            raise ReadError(f"{exc}; is the shell closed and are its faces oriented outward?", path=source) from None
    ents: dict[str, tuple[str, ...]] = {f.name: (f.name,) for f in faces}
    for key, names in (entities or {}).items():
        if key not in ents:
            ents[key] = tuple(names)
    mass = MassProperties(
        volume=float(mass.volume),
        centroid=readonly(mass.centroid),
        inertia=readonly(mass.inertia),
        exact=mass.exact,
    )
    return Part(
        name=name,
        source=source,
        format=format,
        units=units,
        counts=dict(counts),
        faces=tuple(faces),
        vertices=readonly(vertices),
        triangles=readonly(triangles),
        triangle_face=readonly(triangle_face),
        mass_properties=mass,
        entities=ents,
        warnings=tuple(warnings),
        meta=dict(meta or {}),
    )


def plane_face(
    *,
    name: str,
    index: int,
    loops: Sequence[np.ndarray],
    normal: np.ndarray,
    surface: str = "",
    edges: Sequence[str] = (),
    area: float | None = None,
    centroid: np.ndarray | None = None,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
) -> Face:
    """Build a planar :class:`Face` from its loops and outward normal.

    Area and centroid come from the polygon (holes subtracted) unless given exactly.
    Loops are re-oriented so the outer loop runs counter-clockwise about the normal and
    holes clockwise.
    """
    n = unit(normal)
    loops = [np.asarray(lp, dtype=float) for lp in loops]
    offset = float(np.mean(loops[0] @ n))
    u, v = plane_basis(n)
    origin = n * offset
    oriented = []
    for i, lp in enumerate(loops):
        d = lp - origin
        x, y = d @ u, d @ v
        # the shoelace sum (each point with the next, the last with the first)
        nx, ny = np.concatenate([x[1:], x[:1]]), np.concatenate([y[1:], y[:1]])
        signed = 0.5 * float(np.sum(x * ny - nx * y))
        want_ccw = i == 0
        if (signed > 0) != want_ccw:
            lp = lp[::-1].copy()
        oriented.append(readonly(lp))
    if area is None or centroid is None:
        poly = planar_polygon(oriented, origin, u, v)
        area = float(poly.area)
        if area > 0:
            c = poly.centroid
            centroid = origin + c.x * u + c.y * v
        else:
            centroid = oriented[0].mean(axis=0)
    return Face(
        name=name,
        index=index,
        kind="plane",
        surface_type="plane",
        surface=surface,
        loops=tuple(oriented),
        area=float(area),
        centroid=readonly(centroid),
        label=axis_label(n, tolerances.cos_angular),
        normal=readonly(n),
        offset=offset,
        edges=tuple(edges),
    )
