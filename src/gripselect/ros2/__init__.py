"""ROS 2 messages from a plan, and a planning node (the optional extra ``gripselect[ros2]``).

:func:`to_messages` turns a plan's MoveIt grasps (:func:`gripselect.report.moveit.moveit_grasps`,
the same data the ``--moveit`` file holds) into real ROS 2 message objects: every field
that the installed message packages define is a ``geometry_msgs/PoseStamped``,
``trajectory_msgs/JointTrajectory``, ``geometry_msgs/Vector3Stamped`` or
``builtin_interfaces/Duration``.  ``moveit_msgs`` itself is not on PyPI, so each grasp is
a :class:`Grasp` with the fields of ``moveit_msgs/Grasp``, ready to copy into one.

:func:`pose_array`, :func:`marker_array` and :func:`plan_string` build what the node
(:mod:`gripselect.ros2.node`) publishes.  The ROS 2 packages are imported only when
one of these runs; without them the call raises :class:`Ros2Error`, saying how to
install them.  See ``docs/ros2.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..errors import GripselectError

__all__ = ["Ros2Error", "Grasp", "GripperTranslation", "to_messages", "grasp_messages", "pose_array",
           "marker_array", "plan_string", "INSTALL_HINT"]

INSTALL_HINT = "pip install 'gripselect[ros2]' (the ros-* wheels from PyPI, Python 3.11)"


class Ros2Error(GripselectError):
    """The ROS 2 Python packages are missing, or a message could not be built."""


def _msgs():
    """The message modules, imported on first use."""
    try:
        import builtin_interfaces.msg as builtin
        import geometry_msgs.msg as geometry
        import std_msgs.msg as std
        import trajectory_msgs.msg as trajectory
    except ImportError as exc:
        raise Ros2Error(f"the ROS 2 message packages are not installed ({exc}); {INSTALL_HINT}") from None
    return builtin, geometry, std, trajectory


@dataclass(frozen=True)
class GripperTranslation:
    """``moveit_msgs/GripperTranslation``: direction (Vector3Stamped), distances in m."""

    direction: Any
    desired_distance: float
    min_distance: float


@dataclass(frozen=True)
class Grasp:
    """``moveit_msgs/Grasp`` with real ROS 2 messages in every field that has one."""

    id: str
    pre_grasp_posture: Any
    grasp_posture: Any
    grasp_pose: Any
    grasp_quality: float
    pre_grasp_approach: GripperTranslation
    post_grasp_retreat: GripperTranslation
    post_place_retreat: GripperTranslation
    max_contact_force: float
    allowed_touch_objects: tuple[str, ...]


def _header(m, d: dict):
    _, _, std, _ = m
    return std.Header(frame_id=str(d["frame_id"]), check_fields=True)


def _duration(m, d: dict):
    builtin = m[0]
    return builtin.Duration(sec=int(d["sec"]), nanosec=int(d["nanosec"]), check_fields=True)


def _pose(m, d: dict):
    geometry = m[1]
    p, q = d["position"], d["orientation"]
    return geometry.Pose(
        position=geometry.Point(x=float(p["x"]), y=float(p["y"]), z=float(p["z"]), check_fields=True),
        orientation=geometry.Quaternion(x=float(q["x"]), y=float(q["y"]), z=float(q["z"]), w=float(q["w"]),
                                        check_fields=True),
        check_fields=True)


def _pose_stamped(m, d: dict):
    return m[1].PoseStamped(header=_header(m, d["header"]), pose=_pose(m, d["pose"]), check_fields=True)


def _trajectory(m, d: dict):
    trajectory = m[3]
    points = []
    for pt in d["points"]:
        points.append(trajectory.JointTrajectoryPoint(
            positions=[float(x) for x in pt.get("positions", [])],
            velocities=[float(x) for x in pt.get("velocities", [])],
            accelerations=[float(x) for x in pt.get("accelerations", [])],
            effort=[float(x) for x in pt.get("effort", [])],
            time_from_start=_duration(m, pt["time_from_start"]),
            check_fields=True))
    return trajectory.JointTrajectory(header=_header(m, d["header"]), joint_names=[str(n) for n in d["joint_names"]],
                                      points=points, check_fields=True)


def _translation(m, d: dict) -> GripperTranslation:
    geometry = m[1]
    v = d["direction"]
    direction = geometry.Vector3Stamped(
        header=_header(m, v["header"]),
        vector=geometry.Vector3(x=float(v["vector"]["x"]), y=float(v["vector"]["y"]), z=float(v["vector"]["z"]),
                                check_fields=True),
        check_fields=True)
    return GripperTranslation(direction=direction, desired_distance=float(d["desired_distance"]),
                              min_distance=float(d["min_distance"]))


def grasp_messages(doc: dict) -> list[Grasp]:
    """The grasps of a MoveIt JSON document (``moveit_grasps(...)`` or a ``--moveit``
    file, schema ``gripselect.moveit_grasps/2``) as :class:`Grasp` objects."""
    from ..report.moveit import MOVEIT_SCHEMA

    if doc.get("schema") != MOVEIT_SCHEMA:
        raise Ros2Error(f"expected a MoveIt grasps document with schema {MOVEIT_SCHEMA!r}, found {doc.get('schema')!r}")
    m = _msgs()
    out = []
    for i, g in enumerate(doc["grasps"]):
        try:
            out.append(Grasp(
                id=str(g["id"]),
                pre_grasp_posture=_trajectory(m, g["pre_grasp_posture"]),
                grasp_posture=_trajectory(m, g["grasp_posture"]),
                grasp_pose=_pose_stamped(m, g["grasp_pose"]),
                grasp_quality=float(g["grasp_quality"]),
                pre_grasp_approach=_translation(m, g["pre_grasp_approach"]),
                post_grasp_retreat=_translation(m, g["post_grasp_retreat"]),
                post_place_retreat=_translation(m, g["post_place_retreat"]),
                max_contact_force=float(g["max_contact_force"]),
                allowed_touch_objects=tuple(str(x) for x in g["allowed_touch_objects"]),
            ))
        except (KeyError, TypeError, ValueError, AssertionError) as exc:
            raise Ros2Error(f"grasps[{i}]: cannot build its messages ({type(exc).__name__}: {exc})") from None
    return out


def to_messages(plan, *, frame_id: str = "world", limit: int | None = None) -> list[Grasp]:
    """The plan's selected grasps (best first) as ROS 2 messages, from the same data as
    the ``--moveit`` file: poses in ``frame_id``, of the gripper's parent link."""
    from ..report.moveit import moveit_grasps

    return grasp_messages(moveit_grasps(plan, frame_id=frame_id, limit=limit))


def pose_array(doc: dict):
    """``geometry_msgs/PoseArray``: every grasp's ``grasp_pose`` (best first) from a MoveIt
    JSON document, in its planning frame."""
    m = _msgs()
    frame = doc["frames"]["planning"]
    poses = [_pose(m, g["grasp_pose"]["pose"]) for g in doc["grasps"]]
    return m[1].PoseArray(header=m[2].Header(frame_id=frame), poses=poses, check_fields=True)


def plan_string(plan):
    """``std_msgs/String`` holding the plan JSON, written as the CLI writes ``--json``."""
    from ..report.jsonout import dumps, plan_to_dict

    m = _msgs()
    return m[2].String(data=dumps(plan_to_dict(plan)), check_fields=True)


def marker_array(plan, *, frame_id: str = "world"):
    """``visualization_msgs/MarkerArray`` for RViz; see :func:`gripselect.ros2.markers.markers`."""
    from .markers import markers

    return markers(plan, frame_id=frame_id)
