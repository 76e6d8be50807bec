"""Device geometry as boxes, and collision checks against the part (python-fcl) and the table.

A device is a handful of boxes in its own frame (see :class:`~gripselect.devices.Gripper`
and :class:`~gripselect.devices.Vise` for the exact geometry).  Swept volumes of straight
motions along a box axis are boxes too, so an approach path is checked exactly, not by
sampling.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .devices import Gripper, Vise

__all__ = ["Box", "gripper_boxes", "approach_boxes", "closing_boxes", "vise_boxes", "Scene", "PreparedBoxes",
           "boxes_collide", "lowest_z"]


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in some frame: ``name``, ``center`` (3,), ``size`` (3,) mm."""

    name: str
    center: np.ndarray
    size: np.ndarray

    def extended(self, axis: int, back: float, name: str | None = None) -> "Box":
        """This box swept by ``back`` mm along -axis (the path from a retracted pose)."""
        c = np.array(self.center, dtype=float)
        s = np.array(self.size, dtype=float)
        c[axis] -= back / 2
        s[axis] += back
        return Box(name or self.name, c, s)

    def corners(self) -> np.ndarray:
        h = np.asarray(self.size) / 2
        signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=float)
        return np.asarray(self.center) + signs * h


def _finger_side(g: Gripper, opening: float, sign: float, label: str, inner_gap: float | None = None) -> list[Box]:
    half = opening / 2
    out = []
    if g.pad_thickness > 0:
        out.append(Box(f"pad{label}", np.array([0.0, sign * (half + g.pad_thickness / 2), 0.0]),
                       np.array([g.pad_width, g.pad_thickness, g.pad_height])))
    zc = (g.tip_z + g.root_z) / 2
    out.append(Box(f"finger{label}", np.array([0.0, sign * (half + g.pad_thickness + g.finger_thickness / 2), zc]),
                   np.array([g.finger_width, g.finger_thickness, g.finger_length])))
    return out


def gripper_boxes(g: Gripper, opening: float, *, palm: bool = True) -> list[Box]:
    """Pads, fingers and palm at ``opening`` (distance between the pad faces, mm), in the
    gripper frame.  Finger 1 (at +y) presses on the candidate's first face."""
    boxes = _finger_side(g, opening, +1.0, "1") + _finger_side(g, opening, -1.0, "2")
    if palm:
        boxes.append(Box("palm", np.array([0.0, 0.0, g.root_z - g.palm_height / 2]),
                         np.array([g.palm_depth, g.palm_width, g.palm_height])))
    return boxes


def approach_boxes(g: Gripper, pre_opening: float, distance: float) -> list[Box]:
    """The volume the open gripper sweeps from its pre-grasp pose (``distance`` back along
    -z) to the grasp pose."""
    return [b.extended(2, distance, b.name + "-approach") for b in gripper_boxes(g, pre_opening)]


def closing_boxes(g: Gripper, pre_opening: float, opening: float) -> list[Box]:
    """The volume each pad and finger sweeps while closing from ``pre_opening`` to
    ``opening`` at the grasp pose."""
    out = []
    for sign, label in ((1.0, "1"), (-1.0, "2")):
        lo = opening / 2
        hi = pre_opening / 2 + g.pad_thickness + g.finger_thickness
        if hi <= lo:
            continue
        zc = (g.tip_z + g.root_z) / 2
        out.append(Box(f"finger{label}-closing", np.array([0.0, sign * (lo + hi) / 2, zc]),
                       np.array([max(g.finger_width, g.pad_width), hi - lo, g.finger_length])))
    return out


#: nominal thickness of the vise bed below the floor, for interference checks (mm)
VISE_BED_THICKNESS = 25.0


def vise_boxes(v: Vise, width: float, gap: float = 0.0) -> list[Box]:
    """Jaws (closed on a part ``width`` wide), parallels and bed, in the vise frame.

    Vise frame: origin on top of the floor/parallels midway between the jaws, z up,
    y = closing direction, x along the jaws.  ``gap`` opens each jaw by that much
    (to test the jaws against the part without their touching contact counting).
    """
    half = width / 2 + gap
    z0 = -v.floor_height
    zc = z0 + v.jaw_height / 2
    boxes = [
        Box("jaw1", np.array([0.0, half + v.jaw_thickness / 2, zc]), np.array([v.jaw_width, v.jaw_thickness, v.jaw_height])),
        Box("jaw2", np.array([0.0, -(half + v.jaw_thickness / 2), zc]), np.array([v.jaw_width, v.jaw_thickness, v.jaw_height])),
    ]
    if v.floor_height > 0:
        boxes.append(Box("parallels", np.array([0.0, 0.0, z0 / 2]), np.array([v.body_length, min(v.floor_width, 2 * half), v.floor_height])))
    bed_w = 2 * (half + v.jaw_thickness)
    boxes.append(Box("bed", np.array([0.0, 0.0, z0 - VISE_BED_THICKNESS / 2]), np.array([v.body_length, bed_w, VISE_BED_THICKNESS])))
    return boxes


def lowest_z(box: Box, box2world: np.ndarray) -> float:
    """The lowest world z of a box (mm), for a frame mapping its frame to the world."""
    r = np.asarray(box2world)[:3, :3]
    center = r @ box.center + np.asarray(box2world)[:3, 3]
    return float(center[2] - np.sum(np.abs(r[2, :]) * np.asarray(box.size) / 2))


def _fcl_box(box: Box, frame2part: np.ndarray):
    import fcl

    r = np.asarray(frame2part)[:3, :3]
    t = r @ box.center + np.asarray(frame2part)[:3, 3]
    return fcl.CollisionObject(fcl.Box(*[float(x) for x in box.size]), fcl.Transform(r, t))


class Scene:
    """The part as an fcl BVH, built once, for box queries in the part frame."""

    def __init__(self, part):
        import fcl

        model = fcl.BVHModel()
        verts = np.asarray(part.vertices, dtype=float)
        tris = np.asarray(part.triangles, dtype=np.int32)
        model.beginModel(len(verts), len(tris))
        model.addSubModel(verts, tris)
        model.endModel()
        self._part = fcl.CollisionObject(model, fcl.Transform())
        self._request = fcl.CollisionRequest()
        # the part's box, a micrometre wider: a device box whose own box misses it
        # cannot touch a triangle, and is not handed to fcl
        if len(verts):
            self._lo, self._hi = verts.min(axis=0) - 1e-3, verts.max(axis=0) + 1e-3
        else:
            self._lo, self._hi = np.full(3, np.inf), np.full(3, -np.inf)

    def _near(self, centers: np.ndarray, sizes: np.ndarray, f2p: np.ndarray) -> np.ndarray:
        """Which boxes (centres and sizes (n, 3) in a frame placed by ``f2p``) have a
        bounding box that meets the part's: the others cannot touch a triangle."""
        return self.near_many(centers, sizes, np.asarray(f2p, dtype=float)[None])[0]

    def near_many(self, centers: np.ndarray, sizes: np.ndarray, frames: np.ndarray) -> np.ndarray:
        """:meth:`_near` for the same boxes placed by many frames (k, 4, 4) at once: (k, n)
        (every approach direction's first pad of a candidate)."""
        r, t = frames[:, :3, :3], frames[:, :3, 3]
        c = np.einsum("nj,kij->kni", centers, r) + t[:, None, :]
        half = np.einsum("nj,kij->kni", sizes, np.abs(r)) / 2
        return np.all(c - half <= self._hi, axis=2) & np.all(c + half >= self._lo, axis=2)

    def hits(self, boxes: "list[Box] | PreparedBoxes", frame2part: np.ndarray) -> list[str]:
        """Names of the boxes (in a frame placed by ``frame2part``) that touch the part.
        ``boxes``: a list, or the same boxes prepared once (:class:`PreparedBoxes`) when
        they are placed many times (every pad position of a candidate)."""
        import fcl

        if isinstance(boxes, PreparedBoxes):
            return boxes.hits(self, frame2part)
        if not boxes:
            return []
        f2p = np.asarray(frame2part, dtype=float)
        near = self._near(np.array([b.center for b in boxes], dtype=float), np.array([b.size for b in boxes], dtype=float),
                          f2p)
        out = []
        for b, ok in zip(boxes, near):
            if not ok:
                continue
            result = fcl.CollisionResult()
            if fcl.collide(_fcl_box(b, frame2part), self._part, self._request, result):
                out.append(b.name)
        return out


class PreparedBoxes:
    """Boxes to be placed many times against a :class:`Scene`: their centres and sizes
    as arrays and an fcl object each, made once and moved per query (what
    :meth:`Scene.hits` gives for the list, the same tests on the same numbers)."""

    def __init__(self, boxes: list[Box]):
        import fcl

        self.boxes = list(boxes)
        self.centers = np.array([b.center for b in self.boxes], dtype=float)
        self.sizes = np.array([b.size for b in self.boxes], dtype=float)
        self._centers = [np.asarray(b.center) for b in self.boxes]
        self._objects = [fcl.CollisionObject(fcl.Box(*[float(x) for x in b.size]), fcl.Transform()) for b in self.boxes]

    def hits(self, scene: Scene, frame2part: np.ndarray, near: np.ndarray | None = None) -> list[str]:
        """Names of the boxes that touch the part, placed by ``frame2part``; ``near``:
        which of them come near it there, when already known (:meth:`Scene.near_many`)."""
        import fcl

        if not self.boxes:
            return []
        f2p = np.asarray(frame2part, dtype=float)
        r = f2p[:3, :3]
        out = []
        if near is None:
            near = scene._near(self.centers, self.sizes, f2p)
        for k in np.flatnonzero(near):
            obj = self._objects[k]
            # (the box's own frame, as _fcl_box places it)
            obj.setTransform(fcl.Transform(r, r @ self._centers[k] + f2p[:3, 3]))
            if fcl.collide(obj, scene._part, scene._request, fcl.CollisionResult()):
                out.append(self.boxes[k].name)
        return out


def boxes_collide(a: list[Box], a2part: np.ndarray, b: list[Box], b2part: np.ndarray) -> list[tuple[str, str]]:
    """Pairs of boxes (one from each set, placed in a common frame) that intersect."""
    import fcl

    fa = [(x.name, _fcl_box(x, a2part)) for x in a]
    fb = [(y.name, _fcl_box(y, b2part)) for y in b]
    out = []
    req = fcl.CollisionRequest()
    for na, oa in fa:
        for nb, ob in fb:
            if fcl.collide(oa, ob, req, fcl.CollisionResult()):
                out.append((na, nb))
    return out
