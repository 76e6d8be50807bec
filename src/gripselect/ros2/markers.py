"""RViz markers of a plan (``visualization_msgs/MarkerArray``), coloured as the HTML report.

Namespaces (each marker's ``ns``), all in metres:

- ``part``: the part's mesh on the table, one ``TRIANGLE_LIST`` per face role of the
  report's grasp view (grip, clamp, exposed, other: :data:`gripselect.report.html.PALETTE`),
  in the planning frame (``part`` when the part's pose on the table is unknown);
- ``gripper``: the pads (``pad`` colour) and the fingers and palm (``gripper`` colour,
  translucent) of the selected grasp, at its pose and opening, in the same frame;
- ``vise``: the vise jaws (``jaw``), parallels and bed (``vise``) closed on the selected
  clamp, in the vise's ``[tcp] parent`` link (``gripselect_vise`` without one);
- ``part_in_vise``: the part standing in the vise, coloured by the clamp view's roles,
  in that vise frame.

The first marker is a ``DELETEALL``, so a new plan replaces the last one in RViz.
"""

from __future__ import annotations

import numpy as np

__all__ = ["markers", "VISE_FRAME", "GRIPPER_ALPHA", "JAW_ALPHA"]

#: the vise frame's name when its device file has no [tcp]
VISE_FRAME = "gripselect_vise"
#: the fingers and palm are drawn this opaque (the report draws them translucent)
GRIPPER_ALPHA = 0.45
JAW_ALPHA = 0.8


def _rgba(std, hex_colour: str, alpha: float = 1.0):
    h = hex_colour.lstrip("#")
    r, g, b = (int(h[i:i + 2], 16) / 255.0 for i in (0, 2, 4))
    return std.ColorRGBA(r=r, g=g, b=b, a=float(alpha))


def _quat(geometry, rot: np.ndarray):
    from ..geometry import quaternion_xyzw

    q = quaternion_xyzw(np.asarray(rot, dtype=float))
    return geometry.Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))


def _mesh_markers(vis, geometry, std, part, roles, part2frame: np.ndarray, frame: str, ns: str, palette) -> list:
    v = np.asarray(part.vertices, dtype=float)
    v = (v @ part2frame[:3, :3].T + part2frame[:3, 3]) / 1000.0
    tris = np.asarray(part.triangles, dtype=np.int64)
    tri_face = np.asarray(part.triangle_face, dtype=np.int64)
    roles = np.asarray(roles, dtype=object)
    out = []
    for k, role in enumerate(("grip", "clamp", "exposed", "other")):
        sel = tris[roles[tri_face] == role] if len(tris) else tris
        if not len(sel):
            continue
        pts = v[sel.reshape(-1)]
        m = vis.Marker(ns=ns, id=k, type=vis.Marker.TRIANGLE_LIST, action=vis.Marker.ADD)
        m.header.frame_id = frame
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = 1.0
        m.color = _rgba(std, palette[role])
        m.points = [geometry.Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in pts]
        out.append(m)
    return out


def _box_markers(vis, geometry, std, boxes, box2frame: np.ndarray, frame: str, ns: str, colour_alpha) -> list:
    out = []
    rot = box2frame[:3, :3]
    for k, b in enumerate(boxes):
        c = (rot @ np.asarray(b.center, dtype=float) + box2frame[:3, 3]) / 1000.0
        colour, alpha = colour_alpha(b.name)
        m = vis.Marker(ns=ns, id=k, type=vis.Marker.CUBE, action=vis.Marker.ADD, text=b.name)
        m.header.frame_id = frame
        m.pose.position = geometry.Point(x=float(c[0]), y=float(c[1]), z=float(c[2]))
        m.pose.orientation = _quat(geometry, rot)
        s = np.asarray(b.size, dtype=float) / 1000.0
        m.scale.x, m.scale.y, m.scale.z = (float(max(x, 1e-6)) for x in s)
        m.color = _rgba(std, colour, alpha)
        out.append(m)
    return out


def markers(plan, *, frame_id: str = "world"):
    """The plan's ``visualization_msgs/MarkerArray`` (see the module's docstring)."""
    try:
        import geometry_msgs.msg as geometry
        import std_msgs.msg as std
        import visualization_msgs.msg as vis
    except ImportError as exc:
        from . import INSTALL_HINT, Ros2Error

        raise Ros2Error(f"the ROS 2 message packages are not installed ({exc}); {INSTALL_HINT}") from None
    from ..collision import gripper_boxes, vise_boxes
    from ..report.html import PALETTE, face_roles

    part, setup, sel = plan.part, plan.setup, plan.selection
    world = plan.placement is not None
    frame = frame_id if world else "part"
    part2frame = np.asarray(plan.placement.part2world, dtype=float) if world else np.eye(4)
    clear = vis.Marker(action=vis.Marker.DELETEALL)
    clear.header.frame_id = frame
    out = [clear]
    out += _mesh_markers(vis, geometry, std, part, face_roles(plan, "grasp"), part2frame, frame, "part", PALETTE)

    gripper = setup.gripper
    if gripper is not None and sel.grip is not None and plan.grips is not None and plan.grips[sel.grip - 1].poses:
        pose = plan.grips[sel.grip - 1].poses[sel.grip_pose or 0]
        g2f = np.asarray(pose.gripper2world if world else pose.gripper2part, dtype=float)

        def gripper_colour(name):
            return (PALETTE["pad"], 1.0) if name.startswith("pad") else (PALETTE["gripper"], GRIPPER_ALPHA)

        out += _box_markers(vis, geometry, std, gripper_boxes(gripper, pose.opening), g2f, frame, "gripper", gripper_colour)

    vise = setup.vise
    if vise is not None and sel.clamp is not None and plan.clamps is not None and plan.clamps[sel.clamp - 1].poses:
        clamp = plan.clamps[sel.clamp - 1].poses[sel.clamp_pose or 0]
        vise2frame = vise.tcp.device2parent if vise.tcp is not None else np.eye(4)
        vframe = vise.tcp.parent if vise.tcp is not None else VISE_FRAME
        width = plan.candidates[sel.clamp - 1].width

        def vise_colour(name):
            return (PALETTE["jaw"], JAW_ALPHA) if name.startswith("jaw") else (PALETTE["vise"], 1.0)

        out += _box_markers(vis, geometry, std, vise_boxes(vise, width), vise2frame, vframe, "vise", vise_colour)
        out += _mesh_markers(vis, geometry, std, part, face_roles(plan, "clamp"),
                             vise2frame @ np.asarray(clamp.part2vise, dtype=float), vframe, "part_in_vise", PALETTE)
    return vis.MarkerArray(markers=out)
