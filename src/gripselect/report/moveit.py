"""The selected grasps as JSON shaped like ``moveit_msgs/Grasp`` (metres, quaternions).

Each entry follows the message's fields: ``grasp_pose`` (a PoseStamped of the gripper
frame: origin between the pads, z = approach, y = closing), ``pre_grasp_posture`` and
``grasp_posture`` (a JointTrajectory with one point: the opening between the pads, in
metres, on a joint named ``gripselect_opening``; map it to your hand's joints),
``pre_grasp_approach`` (along the gripper's +z, in the gripper frame),
``post_grasp_retreat`` (up, in the world frame), ``grasp_quality`` and
``max_contact_force``.  Poses are in the world frame (table top z = 0) when the part's
pose on the table is known, else in the part frame (``frame_id`` says which).
"""

from __future__ import annotations

import numpy as np

from ..geometry import quaternion_xyzw

__all__ = ["moveit_grasps", "MOVEIT_SCHEMA"]

MOVEIT_SCHEMA = "gripselect.moveit_grasps/1"
JOINT = "gripselect_opening"


def _pose(matrix: np.ndarray, frame_id: str) -> dict:
    m = np.asarray(matrix, dtype=float)
    q = quaternion_xyzw(m[:3, :3])
    p = m[:3, 3] / 1000.0
    return {
        "header": {"frame_id": frame_id},
        "pose": {
            "position": {"x": round(float(p[0]), 9), "y": round(float(p[1]), 9), "z": round(float(p[2]), 9)},
            "orientation": {"x": round(float(q[0]), 9), "y": round(float(q[1]), 9), "z": round(float(q[2]), 9), "w": round(float(q[3]), 9)},
        },
    }


def _posture(opening_mm: float, effort: float | None = None) -> dict:
    point = {"positions": [round(opening_mm / 1000.0, 9)], "time_from_start": {"secs": 0, "nsecs": 0}}
    if effort is not None:
        point["effort"] = [round(float(effort), 6)]
    return {"joint_names": [JOINT], "points": [point]}


def _vector(frame_id: str, v) -> dict:
    return {"header": {"frame_id": frame_id}, "vector": {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}}


def moveit_grasps(plan, *, tool_frame: str = "gripselect_gripper", limit: int | None = None) -> dict:
    """The selected grip's feasible poses (best first) as moveit_msgs/Grasp-shaped dicts."""
    sel = plan.selection
    grasps = []
    gripper = plan.setup.gripper
    # with no_handover the pick grasps (they pick the part, but cannot leave it in the vise)
    gid, gpose = (sel.grip, sel.grip_pose) if sel.grip is not None else (sel.pick_grip, sel.pick_grip_pose)
    if gid is not None and gripper is not None:
        ev = plan.grips[gid - 1]
        poses = list(ev.poses)
        if gpose is not None and poses:
            # the pose chosen with the clamp first
            poses = [poses[gpose]] + [p for i, p in enumerate(poses) if i != gpose]
        score = plan.grip_scores[gid].value
        for k, pose in enumerate(poses[:limit]):
            world = pose.gripper2world is not None
            frame_id = "world" if world else "part"
            g2f = pose.gripper2world if world else pose.gripper2part
            grasps.append({
                "id": f"{plan.part.name}-c{gid}-p{k}",
                "pre_grasp_posture": _posture(pose.pre_opening),
                "grasp_posture": _posture(pose.opening, gripper.grip_force),
                "grasp_pose": _pose(g2f, frame_id),
                "grasp_quality": round(float(score), 6),
                "pre_grasp_approach": {
                    "direction": _vector(tool_frame, (0.0, 0.0, 1.0)),
                    "desired_distance": gripper.approach / 1000.0,
                    "min_distance": gripper.approach / 2000.0,
                },
                "post_grasp_retreat": {
                    "direction": _vector(frame_id if world else tool_frame, (0.0, 0.0, 1.0) if world else (0.0, 0.0, -1.0)),
                    "desired_distance": gripper.retreat / 1000.0,
                    "min_distance": gripper.retreat / 2000.0,
                },
                "post_place_retreat": {
                    "direction": _vector(tool_frame, (0.0, 0.0, -1.0)),
                    "desired_distance": gripper.retreat / 1000.0,
                    "min_distance": gripper.retreat / 2000.0,
                },
                "max_contact_force": gripper.grip_force,
                "allowed_touch_objects": [plan.part.name],
            })
    return {"schema": MOVEIT_SCHEMA, "part": plan.part.name, "candidate": gid, "status": sel.status, "grasps": grasps}
