"""gripselect.ros2: real ROS 2 message objects from a plan; the CLI without ROS 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from flatgen import box
from gripselect.cli import app
from gripselect.planner import plan as run_plan
from gripselect.report.html import PALETTE
from gripselect.report.moveit import moveit_grasps

SRC = Path(__file__).parent.parent / "src"
NEEDS = "the ROS 2 extra is not installed: pip install -e '.[ros2]'"


@pytest.fixture(scope="module")
def block_plan(tmp_path_factory):
    part = tmp_path_factory.mktemp("ros2") / "block.flat"
    part.write_text(box(36, 28, 20, name="block"))
    return run_plan(str(part), units="mm", gripper="robotiq-2f85", vise="orange-vise-ov6-200ds3", rest_on="-z")


def _rgb(hex_colour):
    h = hex_colour.lstrip("#")
    return [int(h[i:i + 2], 16) / 255.0 for i in (0, 2, 4)]


def test_to_messages_builds_real_messages(block_plan):
    geometry = pytest.importorskip("geometry_msgs.msg", reason=NEEDS)
    trajectory = pytest.importorskip("trajectory_msgs.msg", reason=NEEDS)
    builtin = pytest.importorskip("builtin_interfaces.msg", reason=NEEDS)
    from gripselect.ros2 import GripperTranslation, to_messages

    grasps = to_messages(block_plan, frame_id="cell")
    doc = moveit_grasps(block_plan, frame_id="cell")
    assert len(grasps) == len(doc["grasps"]) >= 1
    for g, d in zip(grasps, doc["grasps"]):
        assert isinstance(g.grasp_pose, geometry.PoseStamped)
        assert g.grasp_pose.header.frame_id == "cell"
        p = d["grasp_pose"]["pose"]
        assert [g.grasp_pose.pose.position.x, g.grasp_pose.pose.position.y, g.grasp_pose.pose.position.z] == \
            [p["position"][k] for k in "xyz"]
        for key in ("pre_grasp_posture", "grasp_posture"):
            jt = getattr(g, key)
            assert isinstance(jt, trajectory.JointTrajectory)
            assert list(jt.joint_names) == ["finger_joint"]
            assert isinstance(jt.points[0].time_from_start, builtin.Duration)
            assert list(jt.points[0].positions) == d[key]["points"][0]["positions"]
        assert list(g.grasp_posture.points[0].effort) == [235.0]
        for key in ("pre_grasp_approach", "post_grasp_retreat", "post_place_retreat"):
            t = getattr(g, key)
            assert isinstance(t, GripperTranslation) and isinstance(t.direction, geometry.Vector3Stamped)
        assert g.pre_grasp_approach.direction.header.frame_id == "robotiq_arg2f_base_link"
        assert g.post_grasp_retreat.direction.header.frame_id == "cell"
        assert g.allowed_touch_objects == ("block",)


def test_grasp_messages_reject_other_documents(block_plan):
    pytest.importorskip("geometry_msgs.msg", reason=NEEDS)
    from gripselect.ros2 import Ros2Error, grasp_messages

    doc = moveit_grasps(block_plan)
    with pytest.raises(Ros2Error, match=r"schema 'gripselect.moveit_grasps/2', found 'gripselect.moveit_grasps/1'"):
        grasp_messages(dict(doc, schema="gripselect.moveit_grasps/1"))
    bad = json.loads(json.dumps(doc))
    bad["grasps"][0]["grasp_posture"]["points"][0]["time_from_start"] = {"secs": 0, "nsecs": 0}
    with pytest.raises(Ros2Error, match=r"grasps\[0\]: cannot build its messages \(KeyError: 'sec'\)"):
        grasp_messages(bad)


def test_pose_array_and_markers(block_plan):
    geometry = pytest.importorskip("geometry_msgs.msg", reason=NEEDS)
    vis = pytest.importorskip("visualization_msgs.msg", reason=NEEDS)
    from gripselect.ros2 import marker_array, plan_string, pose_array

    doc = moveit_grasps(block_plan, frame_id="world")
    pa = pose_array(doc)
    assert isinstance(pa, geometry.PoseArray) and pa.header.frame_id == "world"
    assert len(pa.poses) == len(doc["grasps"])
    first = doc["grasps"][0]["grasp_pose"]["pose"]
    assert pa.poses[0].orientation.w == first["orientation"]["w"] and pa.poses[0].position.z == first["position"]["z"]

    ma = marker_array(block_plan, frame_id="world")
    assert isinstance(ma, vis.MarkerArray)
    assert ma.markers[0].action == vis.Marker.DELETEALL
    by_ns: dict = {}
    for m in ma.markers[1:]:
        by_ns.setdefault(m.ns, []).append(m)
        assert m.color.a > 0 and m.header.frame_id
    # the part's mesh: every triangle once, coloured by role, the grip faces as the report colours them
    part = block_plan.part
    assert sum(len(m.points) for m in by_ns["part"]) == 3 * len(part.triangles)
    colours = {tuple(round(c, 6) for c in (m.color.r, m.color.g, m.color.b)) for m in by_ns["part"]}
    assert tuple(round(c, 6) for c in _rgb(PALETTE["grip"])) in colours
    pts = np.array([[p.x, p.y, p.z] for m in by_ns["part"] for p in m.points])
    assert pts[:, 2].min() == pytest.approx(0.0, abs=1e-6)  # the part stands on the table
    assert pts[:, 2].max() == pytest.approx(0.020, abs=1e-6)  # 20 mm high, in metres
    # pads and fingers at the selected grasp: the pads' centres between them are the grasp centre
    sel = block_plan.selection
    pose = block_plan.grips[sel.grip - 1].poses[sel.grip_pose or 0]
    pads = [m for m in by_ns["gripper"] if m.text.startswith("pad")]
    assert len(pads) == 2 and all(m.type == vis.Marker.CUBE for m in pads)
    centre = np.mean([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for m in pads], axis=0)
    np.testing.assert_allclose(centre, np.asarray(pose.gripper2world)[:3, 3] / 1000.0, atol=1e-9)
    assert [m.color.r for m in pads] == [pytest.approx(_rgb(PALETTE["pad"])[0])] * 2
    assert any(m.text.startswith("finger") for m in by_ns["gripper"])
    # the vise: two jaws, in the vise's base link
    jaws = [m for m in by_ns["vise"] if m.text.startswith("jaw")]
    assert len(jaws) == 2 and {m.header.frame_id for m in by_ns["vise"]} == {"orange_vise_ov6_200ds3_base_link"}
    assert jaws[0].color.b == pytest.approx(_rgb(PALETTE["jaw"])[2])
    assert by_ns["part_in_vise"]
    # the plan JSON on ~/plan is the CLI's --json
    text = plan_string(block_plan).data
    r = json.loads(text)
    assert r["schema"] == "gripselect.plan/1" and r["selection"]["grip"]["candidate"] == sel.grip


def test_missing_ros2_is_a_clear_error(block_plan, monkeypatch):
    from gripselect.ros2 import Ros2Error, to_messages

    monkeypatch.setitem(sys.modules, "geometry_msgs.msg", None)
    with pytest.raises(Ros2Error, match=r"the ROS 2 message packages are not installed .*gripselect\[ros2\]"):
        to_messages(block_plan)
    monkeypatch.setitem(sys.modules, "rclpy", None)
    r = CliRunner().invoke(app, ["ros2", "node", "--part", "x.step"])
    assert r.exit_code == 2
    assert "error: rclpy or a ROS 2 message package is not installed" in r.output


def test_cli_does_not_load_rclpy():
    code = "import sys, gripselect.cli, gripselect.ros2; sys.exit(1 if 'rclpy' in sys.modules or 'geometry_msgs' in sys.modules else 0)"
    r = subprocess.run([sys.executable, "-c", code], env={"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin"}, timeout=120)
    assert r.returncode == 0
    r = CliRunner().invoke(app, ["ros2", "--help"])
    assert r.exit_code == 0 and "node" in r.output
