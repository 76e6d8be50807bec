"""The selected grasps as JSON shaped like ROS 2's ``moveit_msgs/Grasp`` (metres, rad, quaternions).

Each entry of ``grasps`` has the message's fields, named and nested as in the ROS 2
message definitions (so each part loads into the real message class, see
:mod:`gripselect.ros2`):

- ``grasp_pose`` (``geometry_msgs/PoseStamped``): the pose of the end effector's
  *parent link* (the device file's ``[tcp] parent``), in the planning frame
  ``frame_id`` (default ``world``, the table top at z = 0), for the fingers closed to
  the grasp: ``gripper2world · inv(gripper2parent)``.  A gripper without ``[tcp]``
  gives gripselect's own gripper frame (origin between the pads, z = approach, y =
  closing) under the name ``gripselect_gripper``, and ``frames.notes`` says so.
- ``pre_grasp_posture``, ``grasp_posture`` (``trajectory_msgs/JointTrajectory``, one
  point): the device's joint names and positions (``[joints]``: m for prismatic
  joints, rad for revolute ones) at the pre-grasp opening and at the contact opening;
  the grasp point's ``effort`` is the gripper's grip force (N) per joint;
  ``time_from_start`` is a ``builtin_interfaces/Duration`` (``sec``, ``nanosec``).
  Without ``[joints]`` one joint ``gripselect_opening`` carries the opening in metres.
- ``pre_grasp_approach``, ``post_grasp_retreat``, ``post_place_retreat``
  (``moveit_msgs/GripperTranslation``): ``direction`` is a
  ``geometry_msgs/Vector3Stamped`` in the parent link (the approach is the gripper
  frame's +z, expressed there), except ``post_grasp_retreat``, which lifts straight up
  in the planning frame when the part's pose on the table is known.
- ``grasp_quality``, ``max_contact_force`` (N), ``allowed_touch_objects`` (the part's
  name), ``id``.

Without the part's pose on the table (no ``--rest-on``) the poses are relative to the
part, in a frame named ``part``, and ``frames.notes`` says so.
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry import invert, quaternion_xyzw

__all__ = ["moveit_grasps", "MOVEIT_SCHEMA", "OPENING_JOINT", "GRIPPER_FRAME", "PART_FRAME"]

MOVEIT_SCHEMA = "gripselect.moveit_grasps/2"
#: the one joint of a gripper whose device file has no [joints] (the opening, in metres)
OPENING_JOINT = "gripselect_opening"
#: the frame of a gripper whose device file has no [tcp] (gripselect's gripper frame)
GRIPPER_FRAME = "gripselect_gripper"
#: the frame of poses relative to the part (when its pose on the table is unknown)
PART_FRAME = "part"


def _r(x: float, digits: int = 9) -> float:
    return round(float(x), digits) + 0.0


def _duration(seconds: float) -> dict:
    """builtin_interfaces/Duration: whole seconds and the nanoseconds beyond them."""
    ns = int(round(seconds * 1e9))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _pose(matrix: np.ndarray, frame_id: str) -> dict:
    m = np.asarray(matrix, dtype=float)
    q = quaternion_xyzw(m[:3, :3])
    p = m[:3, 3] / 1000.0
    return {
        "header": {"frame_id": frame_id},
        "pose": {
            "position": {"x": _r(p[0]), "y": _r(p[1]), "z": _r(p[2])},
            "orientation": {"x": _r(q[0]), "y": _r(q[1]), "z": _r(q[2]), "w": _r(q[3])},
        },
    }


def _posture(gripper, frame_id: str, opening_mm: float, seconds: float, effort: float | None = None) -> dict:
    if gripper.joints is not None:
        names = list(gripper.joints.names)
        positions = [_r(x) for x in gripper.joints.positions(opening_mm)]
    else:
        names, positions = [OPENING_JOINT], [_r(opening_mm / 1000.0)]
    point: dict = {"positions": positions, "time_from_start": _duration(seconds)}
    if effort is not None:
        point["effort"] = [_r(effort, 6)] * len(names)
    return {"header": {"frame_id": frame_id}, "joint_names": names, "points": [point]}


def _vector(frame_id: str, v) -> dict:
    return {"header": {"frame_id": frame_id}, "vector": {"x": _r(v[0]), "y": _r(v[1]), "z": _r(v[2])}}


def _translation(frame_id: str, v, distance_mm: float) -> dict:
    return {"direction": _vector(frame_id, v), "desired_distance": _r(distance_mm / 1000.0),
            "min_distance": _r(distance_mm / 2000.0)}


def moveit_grasps(plan, *, frame_id: str = "world", limit: int | None = None, posture_time: float = 0.5) -> dict:
    """The selected grip's feasible poses (best first) as moveit_msgs/Grasp-shaped dicts.

    frame_id : the planning frame the poses are given in (the world, table top z = 0).
    limit : at most this many grasps (None: all).
    posture_time : each posture's ``time_from_start`` (s).

    Returns ``{"schema", "part", "candidate", "frames", "grasps"}``; ``frames`` names the
    planning frame, the end effector's parent link, the joints and (``notes``) what the
    poses are when the device file or the plan lacks a frame.
    """
    if not frame_id or not isinstance(frame_id, str):
        from ..errors import UsageError

        raise UsageError(f"--frame-id: expected a frame name like 'world', found {frame_id!r}")
    if not (math.isfinite(posture_time) and posture_time >= 0):
        from ..errors import UsageError

        raise UsageError(f"posture_time: expected a duration >= 0 s, found {posture_time!r}")
    sel = plan.selection
    gripper = plan.setup.gripper
    grasps: list[dict] = []
    notes: list[str] = []
    world = plan.placement is not None
    planning = frame_id if world else PART_FRAME
    parent = GRIPPER_FRAME
    joint_names = [OPENING_JOINT]
    if not world:
        notes.append(f"the part's pose on the table is unknown (no rest_on): poses are relative to the part, in frame "
                     f"'{PART_FRAME}', not in '{frame_id}'")
    if gripper is not None:
        if gripper.tcp is not None:
            parent = gripper.tcp.parent
        else:
            notes.append(f"gripper {gripper.name} has no [tcp]: grasp_pose is gripselect's gripper frame (origin between "
                         f"the pads, z = approach, y = closing), named '{GRIPPER_FRAME}', not a link of your robot")
        if gripper.joints is not None:
            joint_names = list(gripper.joints.names)
        else:
            notes.append(f"gripper {gripper.name} has no [joints]: the postures give the opening between the pads in "
                         f"metres on a joint named '{OPENING_JOINT}'")
    # with no_handover the pick grasps (they pick the part, but cannot leave it in the vise)
    gid, gpose = (sel.grip, sel.grip_pose) if sel.grip is not None else (sel.pick_grip, sel.pick_grip_pose)
    if gid is not None and gripper is not None and plan.grips is not None:
        from ..devices import gripper2parent

        ev = plan.grips[gid - 1]
        poses = list(ev.poses)
        if gpose is not None and poses:
            # the pose chosen with the clamp first
            poses = [poses[gpose]] + [p for i, p in enumerate(poses) if i != gpose]
        score = plan.grip_scores[gid].value
        for k, pose in enumerate(poses[:limit]):
            g2f = np.asarray(pose.gripper2world if world else pose.gripper2part, dtype=float)
            g2p = gripper2parent(gripper, pose.opening)
            if g2p is None:
                g2p = np.eye(4)
            parent2frame = g2f @ invert(g2p)
            approach = g2p[:3, 2]  # the gripper frame's +z, in the parent link
            # the force the contact carries (pad pressure over the patch), at most the gripper's
            force = float(pose.details.get("grip_force_N", gripper.grip_force))
            grasps.append({
                "id": f"{plan.part.name}-c{gid}-p{k}",
                "pre_grasp_posture": _posture(gripper, parent, pose.pre_opening, posture_time),
                "grasp_posture": _posture(gripper, parent, pose.opening, posture_time, force),
                "grasp_pose": _pose(parent2frame, planning),
                "grasp_quality": _r(score, 6),
                "pre_grasp_approach": _translation(parent, approach, gripper.approach),
                "post_grasp_retreat": (_translation(planning, (0.0, 0.0, 1.0), gripper.retreat) if world
                                       else _translation(parent, -approach, gripper.retreat)),
                "post_place_retreat": _translation(parent, -approach, gripper.retreat),
                "max_contact_force": _r(force, 6),
                "allowed_touch_objects": [plan.part.name],
            })
    frames = {"planning": planning, "grasp_pose": parent, "joint_names": joint_names, "notes": notes}
    return {"schema": MOVEIT_SCHEMA, "part": plan.part.name, "candidate": gid, "status": sel.status, "frames": frames,
            "grasps": grasps}
