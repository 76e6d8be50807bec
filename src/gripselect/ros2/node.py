"""The planning node: ``gripselect ros2 node`` (rclpy; the extra ``gripselect[ros2]``).

Parameters (all strings, but ``expose``, a string array; an empty string means not
given): ``part`` (a part file), ``gripper``, ``vise`` (built-in names or device files),
``setup`` (a cell file), ``rest_on`` (a face, a direction, ``auto``), ``expose``
(entities the vise must leave free), ``scoring`` (``default``, ``robust``, ``seed``),
``frame_id`` (the planning frame, default ``world``).

Service ``~/plan`` (``std_srvs/Trigger``) plans the part that the parameters name with
:func:`gripselect.plan`.  On a plan (a selection or not) it publishes, with
transient-local durability (a late subscriber gets the last plan):

- ``~/grasps`` (``geometry_msgs/PoseArray``): the selected grip's grasp poses, best
  first: the pose of the gripper's parent link, as ``grasp_pose`` in the MoveIt JSON;
- ``~/markers`` (``visualization_msgs/MarkerArray``): see :mod:`gripselect.ros2.markers`;
- ``~/plan`` (``std_msgs/String``): the plan JSON, as ``gripselect plan --json`` writes it;

and answers ``success=True`` with a one-line summary when a grip (and clamp) was
selected, ``success=False`` with the reasons when nothing is feasible.  Bad input (a
missing part file, an unknown device, a bad parameter) answers ``success=False`` with
the error's message, publishes nothing, and the node keeps serving.
"""

from __future__ import annotations

import json
import traceback
from dataclasses import dataclass

__all__ = ["PARAMETERS", "NodeSettings", "create_node", "run_node"]

#: the node's parameters and their defaults ("" = not given)
PARAMETERS: dict[str, object] = {
    "part": "",
    "gripper": "",
    "vise": "",
    "setup": "",
    "rest_on": "",
    "expose": [],
    "scoring": "default",
    "frame_id": "world",
}


@dataclass(frozen=True)
class NodeSettings:
    """Initial parameter values (the node's parameters can change them at any time)."""

    part: str = ""
    gripper: str = ""
    vise: str = ""
    setup: str = ""
    rest_on: str = ""
    expose: tuple[str, ...] = ()
    scoring: str = "default"
    frame_id: str = "world"


def _imports():
    from . import INSTALL_HINT, Ros2Error

    try:
        import rclpy
        from geometry_msgs.msg import PoseArray
        from rcl_interfaces.msg import ParameterDescriptor, ParameterType
        from rclpy.executors import ExternalShutdownException
        from rclpy.node import Node
        from std_msgs.msg import String
        from std_srvs.srv import Trigger
        from visualization_msgs.msg import MarkerArray
    except ImportError as exc:
        raise Ros2Error(f"rclpy or a ROS 2 message package is not installed ({exc}); {INSTALL_HINT}") from None
    return locals()


def latched_qos():
    """Reliable, transient-local, keep the last message: late subscribers get it."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def create_node(settings: NodeSettings = NodeSettings(), *, name: str = "gripselect", namespace: str = ""):
    """A ready node (call ``rclpy.init()`` first); spin it with rclpy."""
    m = _imports()
    Node = m["Node"]
    ParameterDescriptor, ParameterType = m["ParameterDescriptor"], m["ParameterType"]
    Trigger, PoseArray, MarkerArray, String = m["Trigger"], m["PoseArray"], m["MarkerArray"], m["String"]

    class GripselectNode(Node):
        """Plans on ``~/plan`` and publishes ``~/grasps``, ``~/markers`` and ``~/plan``."""

        def __init__(self):
            super().__init__(name, namespace=namespace)
            for key in PARAMETERS:
                value = getattr(settings, key)
                if key == "expose":
                    self.declare_parameter(key, list(value) or [""],
                                           ParameterDescriptor(type=ParameterType.PARAMETER_STRING_ARRAY,
                                                               description="entities the vise must leave exposed"))
                    if not value:
                        from rclpy.parameter import Parameter

                        self.set_parameters([Parameter(key, Parameter.Type.STRING_ARRAY, [])])
                else:
                    self.declare_parameter(key, str(value),
                                           ParameterDescriptor(type=ParameterType.PARAMETER_STRING))
            qos = latched_qos()
            self.grasps_pub = self.create_publisher(PoseArray, "~/grasps", qos)
            self.markers_pub = self.create_publisher(MarkerArray, "~/markers", qos)
            self.plan_pub = self.create_publisher(String, "~/plan", qos)
            self.plan_srv = self.create_service(Trigger, "~/plan", self._on_plan)

        def _value(self, key):
            return self.get_parameter(key).value

        def plan_once(self) -> tuple[bool, str]:
            """Plan with the current parameters and publish; (success, message)."""
            from ..planner import plan as run_plan
            from ..errors import GripselectError, UsageError
            from ..report.moveit import moveit_grasps
            from . import marker_array, plan_string, pose_array

            try:
                part = str(self._value("part")).strip()
                if not part:
                    raise UsageError("parameter part: no part file given (set it, e.g. part:=/path/part.step)")
                frame_id = str(self._value("frame_id")).strip() or "world"
                expose = [e for e in (self._value("expose") or []) if str(e).strip()]
                kwargs = {k: (str(self._value(k)).strip() or None) for k in ("gripper", "vise", "setup", "rest_on")}
                if kwargs["rest_on"] == "all":
                    raise UsageError("parameter rest_on: 'all' makes one plan per stable pose, and the node publishes one "
                                     "plan; give auto, a face (f4) or a direction (-z)")
                result = run_plan(part, expose=expose, scoring=str(self._value("scoring")).strip() or "default", **kwargs)
                doc = moveit_grasps(result, frame_id=frame_id)
                grasps = pose_array(doc)
                markers = marker_array(result, frame_id=frame_id)
                text = plan_string(result)
            except GripselectError as exc:
                self.get_logger().warning(f"plan: {exc}")
                return False, f"error: {exc}"
            except Exception as exc:  # noqa: BLE001 - a bug must not take the node down
                self.get_logger().error("plan: internal error\n" + traceback.format_exc())
                return False, f"error: internal error ({type(exc).__name__}: {exc})"
            stamp = self.get_clock().now().to_msg()
            grasps.header.stamp = stamp
            for mk in markers.markers:
                mk.header.stamp = stamp
            self.grasps_pub.publish(grasps)
            self.markers_pub.publish(markers)
            self.plan_pub.publish(text)
            sel = result.selection
            if sel.status != "ok":
                return False, f"no feasible selection ({sel.status}): " + "; ".join(sel.reasons)
            summary = {"part": result.part.name, "grip": sel.grip, "clamp": sel.clamp, "scoring": result.scoring,
                       "grasps": len(doc["grasps"]),
                       "frame_id": doc["frames"]["planning"], "grasp_pose": doc["frames"]["grasp_pose"]}
            return True, json.dumps(summary)

        def _on_plan(self, request, response):
            response.success, response.message = self.plan_once()
            return response

    return GripselectNode()


def run_node(settings: NodeSettings = NodeSettings(), *, name: str = "gripselect", args: list[str] | None = None) -> None:
    """Start rclpy, create the node and spin until Ctrl-C (or SIGTERM)."""
    m = _imports()
    rclpy = m["rclpy"]
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

    from . import Ros2Error

    rclpy.init(args=args)
    node = None
    try:
        try:
            node = create_node(settings, name=name)
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            raise Ros2Error(f"node parameters: {exc}") from None
        node.get_logger().info(f"ready: call the service {node.get_fully_qualified_name()}/plan (std_srvs/Trigger)")
        rclpy.spin(node)
    except (KeyboardInterrupt, m["ExternalShutdownException"]):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
