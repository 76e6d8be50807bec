"""One session with the planning node, run by tests/test_ros2_node.py inside `unshare -n`.

It brings up the namespace's loopback, starts `gripselect ros2 node` in a subprocess,
sets its parameters through its parameter service, calls ~/plan, receives ~/grasps,
~/markers and ~/plan, then makes the bad calls, and prints one JSON document on stdout.
Every wait is bounded; the node is killed in a finally.

usage: python ros2_session.py SCRIPT.json   (the steps: see test_ros2_node.py)
"""

from __future__ import annotations

import fcntl
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import time

SIOCGIFFLAGS, SIOCSIFFLAGS, IFF_UP = 0x8913, 0x8914, 0x1


def loopback_up() -> None:
    """`ip link set lo up`, without needing iproute2."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        flags = struct.unpack("16sH", fcntl.ioctl(s, SIOCGIFFLAGS, struct.pack("16sH", b"lo", 0)))[1]
        fcntl.ioctl(s, SIOCSIFFLAGS, struct.pack("16sH", b"lo", flags | IFF_UP))
    finally:
        s.close()


def main() -> int:
    script = json.loads(open(sys.argv[1]).read())
    loopback_up()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    name = script["node_name"]
    log = open(script["node_log"], "w")
    node_proc = subprocess.Popen([sys.executable, "-m", "gripselect.cli", "ros2", "node", "--name", name],
                                 stdout=log, stderr=subprocess.STDOUT, env=os.environ.copy())
    out: dict = {"calls": []}
    try:
        import rclpy
        from geometry_msgs.msg import PoseArray
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters
        from std_msgs.msg import String
        from std_srvs.srv import Trigger
        from visualization_msgs.msg import MarkerArray

        from gripselect.ros2.node import latched_qos

        rclpy.init()
        client = rclpy.create_node("gripselect_test_client")
        got: dict = {"grasps": [], "markers": [], "plan": []}
        qos = latched_qos()
        client.create_subscription(PoseArray, f"/{name}/grasps", got["grasps"].append, qos)
        client.create_subscription(MarkerArray, f"/{name}/markers", got["markers"].append, qos)
        client.create_subscription(String, f"/{name}/plan", got["plan"].append, qos)
        set_params = client.create_client(SetParameters, f"/{name}/set_parameters")
        plan_srv = client.create_client(Trigger, f"/{name}/plan")

        def wait_future(fut, timeout):
            deadline = time.monotonic() + timeout
            while not fut.done():
                if time.monotonic() > deadline:
                    raise TimeoutError(f"no answer in {timeout} s")
                if node_proc.poll() is not None:
                    raise RuntimeError(f"the node exited with {node_proc.returncode}")
                rclpy.spin_once(client, timeout_sec=0.1)
            return fut.result()

        for c in (set_params, plan_srv):
            deadline = time.monotonic() + script["timeout"]
            while not c.wait_for_service(timeout_sec=0.5):
                if time.monotonic() > deadline or node_proc.poll() is not None:
                    raise TimeoutError(f"service {c.srv_name} did not appear in {script['timeout']} s")

        for step in script["steps"]:
            params = []
            for key, value in step["parameters"].items():
                if isinstance(value, list):
                    pv = ParameterValue(type=ParameterType.PARAMETER_STRING_ARRAY, string_array_value=value)
                else:
                    pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
                params.append(Parameter(name=key, value=pv))
            res = wait_future(set_params.call_async(SetParameters.Request(parameters=params)), script["timeout"])
            counts = {k: len(v) for k, v in got.items()}
            resp = wait_future(plan_srv.call_async(Trigger.Request()), script["timeout"])
            call = {"set": [r.successful for r in res.results], "success": resp.success, "message": resp.message}
            if step.get("expect_messages"):
                deadline = time.monotonic() + script["timeout"]
                while any(len(got[k]) <= counts[k] for k in got) and time.monotonic() < deadline:
                    rclpy.spin_once(client, timeout_sec=0.1)
                if any(len(got[k]) <= counts[k] for k in got):
                    call["missing"] = [k for k in got if len(got[k]) <= counts[k]]
                else:
                    pa, ma, text = got["grasps"][-1], got["markers"][-1], got["plan"][-1]
                    call["grasps"] = {"frame_id": pa.header.frame_id, "poses": [
                        [p.position.x, p.position.y, p.position.z, p.orientation.x, p.orientation.y, p.orientation.z,
                         p.orientation.w] for p in pa.poses]}
                    call["markers"] = [{"ns": mk.ns, "id": mk.id, "type": mk.type, "action": mk.action,
                                        "frame_id": mk.header.frame_id, "points": len(mk.points),
                                        "color": [mk.color.r, mk.color.g, mk.color.b, mk.color.a]}
                                       for mk in ma.markers]
                    call["plan"] = json.loads(text.data)
            else:
                # nothing new may arrive for a failed call: give it a moment to show up if it were sent
                deadline = time.monotonic() + 1.0
                while time.monotonic() < deadline:
                    rclpy.spin_once(client, timeout_sec=0.1)
                call["published"] = [k for k in got if len(got[k]) > counts[k]]
            out["calls"].append(call)
        out["node_alive"] = node_proc.poll() is None
        client.destroy_node()
        rclpy.shutdown()
    except Exception as exc:  # reported to the test, which fails with it
        out["error"] = f"{type(exc).__name__}: {exc}"
    finally:
        if node_proc.poll() is None:
            node_proc.send_signal(signal.SIGINT)
            try:
                node_proc.wait(10)
            except subprocess.TimeoutExpired:
                node_proc.kill()
                node_proc.wait(10)
        log.close()
    sys.stdout.write(json.dumps(out) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
