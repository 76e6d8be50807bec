"""Names and colours of a STEP file, through OCCT's XCAF document.

:func:`read_step_document` reads a STEP file with ``STEPCAFControl_Reader`` into an
XCAF document (``TDocStd_Document``): the shapes as ``STEPControl_Reader`` makes them
(``reader.OneShape()`` is the same compound, so face ids ``fN`` keep their order) plus
labels that carry the product names (``TDataStd_Name``), the face names (a named
``ADVANCED_FACE``) and the colours (``XCAFDoc_ColorTool``: surface colour, else the
generic colour) of solids and faces.

:class:`ShapeLabels` answers "what name and colour has this solid / face?" for shapes
of that compound.  Shapes are matched by their TShape (the same topological entity
whatever its location: an assembly places one product several times), so a face of a
located instance finds the label of the face in its product.

Colours are ``#rrggbb`` (lower case), the file's RGB values as it writes them (STEP
colours are sRGB; ``Quantity_Color.ColorToHex_s`` gives them back unchanged).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from OCP.collections import (
    IndexedMap_TopoDS_Shape_TopTools_ShapeMapHasher as _IndexedMap,
    Sequence_TDF_Label as _LabelSequence,
)
from OCP.Quantity import Quantity_Color
from OCP.STEPCAFControl import STEPCAFControl_Reader
from OCP.TCollection import TCollection_ExtendedString
from OCP.TDataStd import TDataStd_Name
from OCP.TDocStd import TDocStd_Document
from OCP.TopAbs import TopAbs_COMPOUND, TopAbs_FACE, TopAbs_SOLID
from OCP.TopExp import TopExp
from OCP.TopLoc import TopLoc_Location
from OCP.XCAFDoc import XCAFDoc_ColorGen, XCAFDoc_ColorSurf, XCAFDoc_ColorTool, XCAFDoc_DocumentTool, XCAFDoc_ShapeTool

__all__ = ["caf_reader", "transfer", "ShapeLabels"]

#: product names OCCT's own STEP writer gives unnamed shapes: not a name the user chose
_GENERIC_NAMES = ("Open CASCADE STEP translator",)


def caf_reader() -> STEPCAFControl_Reader:
    """A STEPCAFControl_Reader that keeps names and colours (not layers, properties or GD&T).
    Its ``Reader()`` is the STEPControl_Reader (units, model checks, ``OneShape``)."""
    from OCP.Interface import Interface_Static

    caf = STEPCAFControl_Reader()  # registers the read.stepcaf.* parameters
    # face names (named ADVANCED_FACEs) are read only when asked for
    Interface_Static.SetIVal_s("read.stepcaf.subshapes.name", 1)
    caf.SetNameMode(True)
    caf.SetColorMode(True)
    caf.SetLayerMode(False)
    caf.SetPropsMode(False)
    caf.SetGDTMode(False)
    caf.SetMatMode(False)
    caf.SetViewMode(False)
    caf.SetMetaMode(False)
    caf.SetProductMetaMode(False)
    return caf


def transfer(caf: STEPCAFControl_Reader) -> "ShapeLabels":
    """Transfer a read file into a new XCAF document; the shape is then
    ``caf.Reader().OneShape()``.  Returns the document's names and colours."""
    doc = TDocStd_Document(TCollection_ExtendedString("XmlXCAF"))
    caf.Transfer(doc)
    return ShapeLabels.of(doc)


def _key(shape):
    """The shape without its location: equal keys ⇔ the same TShape."""
    return shape.Located(TopLoc_Location())


@dataclass
class ShapeLabels:
    """Names and colours by shape (TShape), read from an XCAF document.

    name_of / color_of : by index in ``keys`` (an IndexedMap, 1-based), the label's
        name (never empty or OCCT's generic product name) and ``#rrggbb``.
    product_of : by index in ``keys``, the name of the product whose shape that is (a
        product's shape is its solid, or a compound holding one solid).
    products : the names of the free (top-level) products, in the file's order.
    """

    keys: _IndexedMap = field(default_factory=_IndexedMap)
    name_of: dict[int, str] = field(default_factory=dict)
    color_of: dict[int, str] = field(default_factory=dict)
    product_of: dict[int, str] = field(default_factory=dict)
    products: list[str] = field(default_factory=list)

    @classmethod
    def of(cls, doc: TDocStd_Document) -> "ShapeLabels":
        out = cls()
        shapes: XCAFDoc_ShapeTool = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
        colors: XCAFDoc_ColorTool = XCAFDoc_DocumentTool.ColorTool_s(doc.Main())
        free = _LabelSequence()
        shapes.GetFreeShapes(free)
        seen: set[str] = set()
        compounds = []

        def visit(label) -> None:
            if XCAFDoc_ShapeTool.IsReference_s(label):
                from OCP.TDF import TDF_Label

                ref = TDF_Label()
                if XCAFDoc_ShapeTool.GetReferredShape_s(label, ref):
                    visit(ref)
                return
            tag = _entry(label)
            if tag in seen:
                return
            seen.add(tag)
            shape = XCAFDoc_ShapeTool.GetShape_s(label)
            if not shape.IsNull():
                out._record(shape, label, colors)
                name = _name(label)
                if name:
                    out.product_of.setdefault(out.keys.Add(_key(shape)), name)
                if shape.ShapeType() == TopAbs_COMPOUND:
                    compounds.append(shape)
            if XCAFDoc_ShapeTool.IsAssembly_s(label):
                comps = _LabelSequence()
                XCAFDoc_ShapeTool.GetComponents_s(label, comps, False)
                for i in range(1, comps.Length() + 1):
                    visit(comps.Value(i))
            subs = _LabelSequence()
            XCAFDoc_ShapeTool.GetSubShapes_s(label, subs)
            for i in range(1, subs.Length() + 1):
                sub = subs.Value(i)
                s = XCAFDoc_ShapeTool.GetShape_s(sub)
                if not s.IsNull():
                    out._record(s, sub, colors)

        for i in range(1, free.Length() + 1):
            label = free.Value(i)
            name = _name(label)
            if name:
                out.products.append(name)
            visit(label)
        # a product whose shape is a compound of solids: each solid without a label of
        # its own takes the product's name and colour
        for comp in compounds:
            idx = out.keys.FindIndex(_key(comp))
            solids = _IndexedMap()
            TopExp.MapShapes_s(comp, TopAbs_SOLID, solids)
            if solids.Size() != 1:
                continue
            k = out.keys.Add(_key(solids.FindKey(1)))
            if idx in out.product_of:
                out.product_of.setdefault(k, out.product_of[idx])
            if idx in out.color_of:
                out.color_of.setdefault(k, out.color_of[idx])
        return out

    def _record(self, shape, label, colors: XCAFDoc_ColorTool) -> None:
        name, color = _name(label), _color(label)
        if name is None and color is None:
            return
        k = self.keys.Add(_key(shape))
        if name is not None:
            self.name_of.setdefault(k, name)
        if color is not None:
            self.color_of.setdefault(k, color)

    def _lookup(self, shape) -> int:
        return self.keys.FindIndex(_key(shape)) if self.keys.Size() else 0

    def solid(self, solid) -> tuple[str | None, str | None]:
        """(its product's name, its colour) for a solid of ``OneShape()``."""
        k = self._lookup(solid)
        return self.product_of.get(k), self.color_of.get(k)

    def faces(self, solid) -> list[tuple[str | None, str | None]]:
        """(name, colour) of each face of ``solid`` in ``TopExp.MapShapes_s`` order (the
        order of the ids ``fN``); a face without a colour of its own takes the solid's."""
        _, solid_color = self.solid(solid)
        fmap = _IndexedMap()
        TopExp.MapShapes_s(solid, TopAbs_FACE, fmap)
        out = []
        for i in range(1, fmap.Size() + 1):
            k = self._lookup(fmap.FindKey(i))
            out.append((self.name_of.get(k), self.color_of.get(k, solid_color)))
        return out

    def __bool__(self) -> bool:
        return bool(self.name_of or self.color_of or self.products)


def _entry(label) -> str:
    """A label's entry, ``0:1:1:2``: its identity in the document."""
    from OCP.TCollection import TCollection_AsciiString
    from OCP.TDF import TDF_Tool

    text = TCollection_AsciiString()
    TDF_Tool.Entry_s(label, text)
    return text.ToCString()


def _name(label) -> str | None:
    # IsAttribute first: OCP's FindAttribute crashes (SIGSEGV) on a label without one
    if not label.IsAttribute(TDataStd_Name.GetID_s()):
        return None
    attr = TDataStd_Name()
    if not label.FindAttribute(TDataStd_Name.GetID_s(), attr):
        return None
    text = attr.Get().ToExtString().strip()
    if not text or text.startswith(_GENERIC_NAMES) or text in ("NONE", "none", "''"):
        return None
    return text


def _color(label) -> str | None:
    c = Quantity_Color()
    for kind in (XCAFDoc_ColorSurf, XCAFDoc_ColorGen):
        if XCAFDoc_ColorTool.GetColor_s(label, kind, c):
            return Quantity_Color.ColorToHex_s(c, True).ToCString().lower()
    return None
