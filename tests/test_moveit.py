"""--moveit: the selected grasps shaped like moveit_msgs/Grasp, in metres; --setup files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from flatgen import box
from gripselect.cli import app

DATA = Path(__file__).parent / "data"


def test_moveit_file(tmp_path):
    part = tmp_path / "block.flat"
    part.write_text(box(40, 30, 20, name="block"))
    out = tmp_path / "grasps.json"
    plan_json = tmp_path / "plan.json"
    r = CliRunner().invoke(app, ["plan", str(part), "--units", "mm", "-g", str(DATA / "test-gripper.toml"),
                                 "--rest-on", "-z", "--moveit", str(out), "-o", str(plan_json)])
    assert r.exit_code == 0, r.output
    doc = json.loads(out.read_text())
    plan = json.loads(plan_json.read_text())
    assert doc["grasps"], doc
    g = doc["grasps"][0]
    for key in ("grasp_pose", "pre_grasp_posture", "grasp_posture", "pre_grasp_approach", "post_grasp_retreat", "grasp_quality", "max_contact_force"):
        assert key in g
    sel = plan["selection"]["grip"]["pose"]["gripper2world"]
    pos = g["grasp_pose"]["pose"]["position"]
    assert [pos["x"], pos["y"], pos["z"]] == pytest.approx([x / 1000 for x in sel["position"]], abs=1e-9)
    o = g["grasp_pose"]["pose"]["orientation"]
    R = Rotation.from_quat([o["x"], o["y"], o["z"], o["w"]]).as_matrix()
    np.testing.assert_allclose(R, np.array(sel["matrix"])[:3, :3], atol=1e-6)
    assert g["grasp_pose"]["header"]["frame_id"] == "world"
    cand = plan["candidates"][plan["selection"]["grip"]["candidate"] - 1]
    assert g["grasp_posture"]["points"][0]["positions"] == [pytest.approx(cand["width_mm"] / 1000)]
    assert g["pre_grasp_approach"]["desired_distance"] == pytest.approx(0.04)
    assert g["pre_grasp_approach"]["direction"]["vector"] == {"x": 0.0, "y": 0.0, "z": 1.0}
    # ROS 2 durations; a device without [tcp]/[joints] gets gripselect's frame and opening, and says so
    assert g["grasp_posture"]["points"][0]["time_from_start"] == {"sec": 0, "nanosec": 500000000}
    assert doc["frames"]["grasp_pose"] == "gripselect_gripper" and g["grasp_posture"]["joint_names"] == ["gripselect_opening"]
    assert any("no [tcp]" in n for n in doc["frames"]["notes"]) and any("no [joints]" in n for n in doc["frames"]["notes"])


def test_setup_file_runs_a_cell(tmp_path):
    part = tmp_path / "block.flat"
    part.write_text(box(16, 40, 12, name="block"))
    cell = tmp_path / "cell.toml"
    cell.write_text(f'gripper = "{DATA / "test-gripper.toml"}"\nvise = "{DATA / "test-vise.toml"}"\n'
                    '[part]\nrest_on = "-z"\nexpose = ["f3"]\n')
    r = CliRunner().invoke(app, ["plan", str(part), "--units", "mm", "--setup", str(cell), "--json"])
    doc = json.loads(r.stdout)
    assert doc["devices"]["gripper"]["name"] == "test-gripper" and doc["devices"]["vise"]["name"] == "test-vise"
    assert doc["setup"]["rest_on"] == "-z" and doc["setup"]["expose"] == ["f3"]
    # the vise may not stand the part on the exposed top face f3
    for c in doc["candidates"]:
        for pose in (c["clamp"] or {}).get("poses", []):
            assert "f3" not in pose["support_faces"]


# -- device frames: [tcp] and [joints] ------------------------------------------------------------

from gripselect.devices import builtin_devices, gripper2parent, load_device, load_gripper  # noqa: E402
from gripselect.errors import DeviceError  # noqa: E402
from gripselect.planner import plan as run_plan  # noqa: E402
from gripselect.report.moveit import moveit_grasps  # noqa: E402


def _rx(q):
    c, s = np.cos(q), np.sin(q)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _robotiq_pad(q):
    """The right pad of the 2F-85 in robotiq_arg2f_base_link (mm), by forward kinematics
    of the ROS-Industrial description's chain (right_outer_knuckle_joint, outer finger,
    inner_finger_joint mimicking -q, pad joint): (pad centre, pad face y)."""
    knuckle = np.array([0.0, 30.6011, 54.904])
    outer_finger = np.array([0.0, 31.5, -4.1])
    inner_joint = np.array([0.0, 6.1, 47.1])
    pad = np.array([0.0, -22.0203446692936, 32.42])
    r = _rx(q)                    # the knuckle and the outer finger turn by q
    inner = knuckle + r @ (outer_finger + inner_joint)
    r_inner = r @ _rx(-q)         # the inner finger turns back by q: parallel to the base
    centre = inner + r_inner @ pad
    return centre, centre[1] - 6.35 / 2


def test_robotiq_finger_joint_matches_the_linkage_kinematics():
    g = load_gripper("robotiq-2f85")
    assert g.joints.names == ("finger_joint",) and g.joints.joint_type == "revolute"
    assert g.tcp.parent == "robotiq_arg2f_base_link"
    # open: 85 mm is finger_joint = 0.0117 rad, and the forward kinematics give 85 mm back
    (q85,) = g.joints.positions(85.0)
    assert q85 == pytest.approx(0.0117, abs=5e-4)
    assert 2 * _robotiq_pad(q85)[1] == pytest.approx(85.0, abs=1e-3)
    # closed: 0 mm is beyond the linkage's 0.8 rad limit (the pads are then 1.5 mm apart)
    (q0,) = g.joints.positions(0.0)
    assert q0 == pytest.approx(0.8, abs=1e-12)
    assert 2 * _robotiq_pad(0.8)[1] == pytest.approx(1.511, abs=2e-3)
    # in between: the map inverts the forward kinematics, and the [tcp] follows the pads
    for w in (2.0, 10.0, 33.3, 50.0, 70.0, 85.0):
        (q,) = g.joints.positions(w)
        centre, face = _robotiq_pad(q)
        assert 2 * face == pytest.approx(w, abs=1e-3)
        m = gripper2parent(g, w)
        np.testing.assert_allclose(m[:3, 3], [0.0, 0.0, centre[2]], atol=1e-3)
    # the fingertips rise as they close
    assert gripper2parent(g, 10.0)[2, 3] > gripper2parent(g, 80.0)[2, 3] + 5.0


def test_franka_tcp_and_fingers():
    g = load_gripper("franka-hand")
    assert g.joints.names == ("panda_finger_joint1", "panda_finger_joint2")
    assert g.joints.positions(80.0) == pytest.approx((0.04, 0.04))
    assert g.joints.positions(30.0) == pytest.approx((0.015, 0.015))
    m = gripper2parent(g, 30.0)
    c = np.cos(np.pi / 4)
    np.testing.assert_allclose(m[:3, :3], [[c, c, 0], [-c, c, 0], [0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(m[:3, 3], [0, 0, 103.4], atol=1e-12)


def test_every_builtin_device_has_its_frames():
    for name in builtin_devices():
        dev = load_device(name)
        assert dev.tcp is not None, name
        if dev.kind == "gripper":
            assert dev.joints is not None, name
            lo, hi = dev.joints.positions(dev.min_opening), dev.joints.positions(dev.max_opening)
            assert len(lo) == len(dev.joints.names) and lo != hi, name
    # and every built-in value carries its source or 'assumed'
    for name, path in builtin_devices().items():
        text = path.read_text()
        body = text[text.index("[tcp]"):]
        for line in body.splitlines():
            if "=" in line and not line.lstrip().startswith("#"):
                assert "#" in line, f"{name}: {line!r} has no source"


GRIPPER_TOML = (DATA / "test-gripper.toml").read_text()


@pytest.mark.parametrize("tables, match", [
    ('[tcp]\nxyz = ["0 mm", "0 mm", "10 mm"]\n', r"field tcp.parent is missing"),
    ('[tcp]\nparent = "9link"\n', r"field tcp.parent: '9link' is not a ROS link"),
    ('[tcp]\nparent = "flange"\nxyz = ["0 mm", "10 mm"]\n', r"field tcp.xyz: expected three lengths"),
    ('[tcp]\nparent = "flange"\nrpy = ["0 deg", "0 mm", "0 deg"]\n', r"field tcp.rpy\[1\]: expected a angle, found a length"),
    ('[tcp]\nparent = "flange"\nframe = "x"\n', r"unknown field tcp.frame"),
    ('[joints]\nmodel = "belt"\nnames = ["j"]\n', r"field joints.model: expected one of prismatic, linkage"),
    ('[joints]\nmodel = "prismatic"\nnames = ["a", "b"]\nscale = [0.5]\n', r"field joints.scale: expected 2 number"),
    ('[joints]\nmodel = "prismatic"\nnames = ["a", "a"]\nscale = [0.5, 0.5]\n', r"field joints.names: a joint is named twice"),
    ('[joints]\nmodel = "prismatic"\nnames = ["a"]\nscale = [0]\n', r"field joints.scale\[0\]: must be a non-zero"),
    ('[joints]\nmodel = "prismatic"\nnames = ["a"]\nscale = [1]\nlower = "5 mm"\nupper = "1 mm"\n', r"field joints.lower: must be below"),
    ('[joints]\nmodel = "prismatic"\nnames = ["a"]\nscale = [1]\nupper = "40 mm"\n',
     r"field joints.scale: joint a would be at 85 mm at opening.max = 85 mm, outside its limits \(-inf to 40 mm\)"),
    ('[joints]\nmodel = "linkage"\nnames = ["a", "b"]\noffset = "5 mm"\nradius = "50 mm"\nphase = "45 deg"\nlower = "0 rad"\nupper = "0.8 rad"\n',
     r"field joints.names: model 'linkage' drives both fingers from one joint"),
    ('[joints]\nmodel = "linkage"\nnames = ["a"]\noffset = "5 mm"\nradius = "20 mm"\nphase = "45 deg"\nlower = "0 rad"\nupper = "0.8 rad"\n',
     r"field joints.radius: the linkage .* cannot open the pads to opening.max = 85 mm"),
    ('[joints]\nmodel = "linkage"\nnames = ["a"]\noffset = "5 mm"\nradius = "60 mm"\nphase = "150 deg"\nlower = "0 rad"\nupper = "0.8 rad"\n',
     r"field joints.phase: joints.lower \+ phase and joints.upper \+ phase must lie within 0 to 180 deg"),
    ('[joints]\nmodel = "linkage"\nnames = ["a"]\noffset = "5 mm"\nradius = "60 mm"\nphase = "45 deg"\n',
     r"field joints.lower: model 'linkage' needs both joint limits"),
])
def test_bad_frame_tables_name_the_file_and_field(tmp_path, tables, match):
    f = tmp_path / "g.toml"
    f.write_text(GRIPPER_TOML + "\n" + tables)
    with pytest.raises(DeviceError, match=str(f).replace(".", r"\.") + r".*" + match):
        load_device(str(f))


def test_vise_has_no_joints(tmp_path):
    f = tmp_path / "v.toml"
    f.write_text((DATA / "test-vise.toml").read_text() + '\n[joints]\nmodel = "prismatic"\nnames = ["a"]\nscale = [1]\n')
    with pytest.raises(DeviceError, match=r"v\.toml: unknown field joints\.model"):
        load_device(str(f))


# -- the MoveIt JSON: poses through the TCP, joints, frames --------------------------------------


def _block(tmp_path, w=40, d=30, h=20):
    part = tmp_path / "block.flat"
    part.write_text(box(w, d, h, name="block"))
    return part


def _check_poses_compose(p, doc):
    """grasp_pose · gripper2parent(opening) is the plan's gripper2world, grasp by grasp."""
    sel = p.selection
    poses = list(p.grips[sel.grip - 1].poses)
    if sel.grip_pose is not None:
        poses = [poses[sel.grip_pose]] + [x for i, x in enumerate(poses) if i != sel.grip_pose]
    assert len(doc["grasps"]) == len(poses) >= 1
    g = p.setup.gripper
    for entry, pose in zip(doc["grasps"], poses):
        gp = entry["grasp_pose"]["pose"]
        m = np.eye(4)
        o = gp["orientation"]
        m[:3, :3] = Rotation.from_quat([o["x"], o["y"], o["z"], o["w"]]).as_matrix()
        m[:3, 3] = [gp["position"][k] * 1000 for k in "xyz"]
        t = gripper2parent(g, pose.opening)
        t = np.eye(4) if t is None else t
        want = pose.gripper2world if p.placement is not None else pose.gripper2part
        np.testing.assert_allclose(m @ t, want, atol=1e-5)
        if g.joints is not None:
            assert entry["grasp_posture"]["points"][0]["positions"] == pytest.approx(list(g.joints.positions(pose.opening)), abs=1e-9)
            assert entry["pre_grasp_posture"]["points"][0]["positions"] == pytest.approx(list(g.joints.positions(pose.pre_opening)), abs=1e-9)
            # the approach is the gripper frame's +z, in the parent link
            v = entry["pre_grasp_approach"]["direction"]["vector"]
            np.testing.assert_allclose([v["x"], v["y"], v["z"]], t[:3, 2], atol=1e-9)


@pytest.mark.parametrize("gripper", ["robotiq-2f85", "franka-hand", "schunk-egk40"])
def test_grasp_pose_is_the_parent_link_through_the_tcp(tmp_path, gripper):
    p = run_plan(str(_block(tmp_path, 30, 24, 20)), units="mm", gripper=gripper, rest_on="-z")
    assert p.selection.grip is not None
    doc = moveit_grasps(p, frame_id="cell")
    g = p.setup.gripper
    assert doc["frames"] == {"planning": "cell", "grasp_pose": g.tcp.parent, "joint_names": list(g.joints.names), "notes": []}
    for entry in doc["grasps"]:
        assert entry["grasp_pose"]["header"]["frame_id"] == "cell"
        assert entry["pre_grasp_approach"]["direction"]["header"]["frame_id"] == g.tcp.parent
        assert entry["post_place_retreat"]["direction"]["header"]["frame_id"] == g.tcp.parent
        assert entry["post_grasp_retreat"]["direction"]["header"]["frame_id"] == "cell"
        assert entry["grasp_posture"]["joint_names"] == list(g.joints.names)
    _check_poses_compose(p, doc)


def test_without_rest_on_the_poses_are_in_the_part_frame_and_say_so(tmp_path):
    p = run_plan(str(_block(tmp_path, 30, 24, 20)), units="mm", gripper="robotiq-2f85")
    doc = moveit_grasps(p)
    assert doc["frames"]["planning"] == "part"
    assert any("relative to the part" in n for n in doc["frames"]["notes"])
    assert all(g["grasp_pose"]["header"]["frame_id"] == "part" for g in doc["grasps"])
    _check_poses_compose(p, doc)


def test_cli_frame_id(tmp_path):
    part = _block(tmp_path)
    out = tmp_path / "grasps.json"
    r = CliRunner().invoke(app, ["plan", str(part), "--units", "mm", "-g", "robotiq-2f85", "--rest-on", "-z",
                                 "--moveit", str(out), "--frame-id", "table_link"])
    assert r.exit_code == 0, r.output
    doc = json.loads(out.read_text())
    assert doc["schema"] == "gripselect.moveit_grasps/2"
    assert {g["grasp_pose"]["header"]["frame_id"] for g in doc["grasps"]} == {"table_link"}
    r = CliRunner().invoke(app, ["plan", str(part), "--units", "mm", "-g", "robotiq-2f85", "--rest-on", "-z",
                                 "--moveit", str(out), "--frame-id", ""])
    assert r.exit_code == 2 and "error: --frame-id" in r.output


# -- the JSON, loaded field by field into the real ROS 2 message classes ----------------------------

#: moveit_msgs/Grasp and GripperTranslation (not on PyPI): their fields and the message each holds
GRASP_FIELDS = {"id": "string", "pre_grasp_posture": "trajectory_msgs/JointTrajectory",
                "grasp_posture": "trajectory_msgs/JointTrajectory", "grasp_pose": "geometry_msgs/PoseStamped",
                "grasp_quality": "double", "pre_grasp_approach": "moveit_msgs/GripperTranslation",
                "post_grasp_retreat": "moveit_msgs/GripperTranslation", "post_place_retreat": "moveit_msgs/GripperTranslation",
                "max_contact_force": "float", "allowed_touch_objects": "sequence<string>"}
TRANSLATION_FIELDS = {"direction": "geometry_msgs/Vector3Stamped", "desired_distance": "float", "min_distance": "float"}


def _load(type_name, value):
    """Build ``type_name`` from JSON the way set_message_fields does: every key must be a
    field of the real class, every value of its type (check_fields=True)."""
    import importlib

    if type_name.startswith("sequence<"):
        assert isinstance(value, list), (type_name, value)
        return [_load(type_name[len("sequence<"):-1], v) for v in value]
    if type_name == "moveit_msgs/GripperTranslation":
        assert set(value) == set(TRANSLATION_FIELDS), value
        return {k: _load(t, value[k]) for k, t in TRANSLATION_FIELDS.items()}
    if "/" in type_name:
        pkg, name = type_name.split("/")
        cls = getattr(importlib.import_module(f"{pkg}.msg"), name)
        types = cls.get_fields_and_field_types()
        unknown = set(value) - set(types)
        assert not unknown, f"{type_name} has no field(s) {sorted(unknown)}"
        return cls(check_fields=True, **{k: _load(types[k], v) for k, v in value.items()})
    if type_name in ("double", "float"):
        assert isinstance(value, float), (type_name, value)
    elif type_name == "string":
        assert isinstance(value, str), (type_name, value)
    return value


@pytest.mark.parametrize("gripper, rest_on", [("robotiq-2f85", "-z"), ("franka-hand", "-z"), ("test", "-z"),
                                              ("robotiq-2f85", None), ("onrobot-rg2", "auto")])
def test_moveit_json_loads_into_ros2_messages(tmp_path, gripper, rest_on):
    pytest.importorskip("geometry_msgs.msg", reason="the ROS 2 extra is not installed: pip install -e '.[ros2]'")
    pytest.importorskip("trajectory_msgs.msg", reason="the ROS 2 extra is not installed: pip install -e '.[ros2]'")
    spec = str(DATA / "test-gripper.toml") if gripper == "test" else gripper
    p = run_plan(str(_block(tmp_path, 32, 26, 18)), units="mm", gripper=spec, rest_on=rest_on)
    doc = json.loads(json.dumps(moveit_grasps(p, frame_id="world")))  # as read back from the file
    assert doc["grasps"]
    for g in doc["grasps"]:
        assert set(g) == set(GRASP_FIELDS)
        msgs = {k: _load(t, g[k]) for k, t in GRASP_FIELDS.items()}
        ps = msgs["grasp_pose"]
        q = ps.pose.orientation
        assert np.linalg.norm([q.x, q.y, q.z, q.w]) == pytest.approx(1.0, abs=1e-8)
        for key in ("pre_grasp_posture", "grasp_posture"):
            jt = msgs[key]
            assert len(jt.points) == 1 and len(jt.points[0].positions) == len(jt.joint_names)
            assert type(jt.points[0].time_from_start).__name__ == "Duration"
            assert jt.points[0].time_from_start.nanosec == 500000000
        assert len(msgs["grasp_posture"].points[0].effort) == len(msgs["grasp_posture"].joint_names)
    _check_poses_compose(p, doc)
