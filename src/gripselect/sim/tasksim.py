"""Verify a task sequence in MuJoCo: the pick, the carry, the insertion into the vise,
the clamp and the release (``gripselect verify --task``).

The model (SI inside, mm outside):

- the table is the plane z = 0; the vise's bed and parallels are fixed boxes, its two
  jaws bodies on slide joints along the vise's closing axis, coupled (a self-centring
  vise, as the plan assumes: the part between the jaws' centre) and each driven by a
  force-limited position actuator (at most the vise's clamp force);
- the part is a free body (mass, centre of mass and inertia from the mesh and the
  density) colliding through its convex pieces (:func:`gripselect.sim.decompose.collision_pieces`);
- the hand is a mocap body that follows the steps' ``gripper2world`` poses (minimum-jerk
  between them); its fingers are bodies on slide joints, each driven by a
  force-limited position actuator (at most the force the step commands).  Between a
  retreat and the next approach (free-space motion, the robot's planner's job) the
  hand does not collide.

The steps are played up to the retreat after the part is released in the vise; the
part then must lie where the plan's clamp step puts it, within ``position_mm`` (1 mm)
and ``angle_deg`` (2°).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

__all__ = ["TaskVerifyResult", "verify_task", "verify_task_steps", "POSITION_TOL_MM", "ANGLE_TOL_DEG"]

POSITION_TOL_MM = 1.0
ANGLE_TOL_DEG = 2.0
MM = 1e-3
TIMESTEP = 0.0005
#: the fingers and the jaws are driven this far beyond the contact, so that they press
#: with their force limit (mm)
FINGER_SQUEEZE = 2.0
JAW_SQUEEZE = 1.0
FINGER_MASS = 0.2
JAW_MASS = 2.0
#: the hand follows the mocap target through a stiff weld (a mocap body itself moves
#: without velocity, so friction could not carry the part)
HAND_MASS = 5.0
#: hand speed along the steps (m/s) and the least time of a move (s)
SPEED = 0.25
MIN_MOVE = 0.4
_STATIC, _JAW, _HAND, _PART = 1, 2, 4, 8



@dataclass(frozen=True)
class TaskVerifyResult:
    """What the simulation found.

    ok : the part ended clamped within the tolerances.
    position_error_mm, angle_error_deg : the part's final pose against the plan's
        clamp step (its centre of mass; the rotation between the two).
    offset_mm : where its centre of mass ended, less where the plan puts it (world, mm).
    max_slip_mm : the most the part moved in the hand while carried.
    steps : the steps played (their indices).  reason : why not, when not ok.
    sim_time_s, wall_time_s : simulated and real seconds.
    """

    ok: bool
    position_error_mm: float
    angle_error_deg: float
    max_slip_mm: float
    steps: tuple[int, ...]
    reason: str
    sim_time_s: float
    wall_time_s: float
    pieces: int
    offset_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def to_dict(self) -> dict:
        return {"ok": self.ok, "position_error_mm": round(self.position_error_mm, 6),
                "offset_mm": [round(float(x), 6) for x in self.offset_mm],
                "angle_error_deg": round(self.angle_error_deg, 6), "max_slip_mm": round(self.max_slip_mm, 6),
                "tolerance": {"position_mm": POSITION_TOL_MM, "angle_deg": ANGLE_TOL_DEG},
                "steps": list(self.steps), "reason": self.reason, "sim_time_s": round(self.sim_time_s, 4),
                "wall_time_s": round(self.wall_time_s, 3), "collision_pieces": self.pieces}


@dataclass(frozen=True)
class _Step:
    index: int
    name: str
    gripper2world: np.ndarray | None
    part2world: np.ndarray
    opening: float | None
    force: float | None
    vise_opening: float | None
    vise_force: float | None


def _f(x) -> str:
    return repr(float(x))


def _vec(v) -> str:
    return " ".join(_f(x) for x in v)


def _quat(rot) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(np.asarray(rot)[:3, :3]).as_quat()
    return np.array([w, x, y, z])


def _smooth(x: float) -> float:
    x = min(1.0, max(0.0, x))
    return x ** 3 * (10 - 15 * x + 6 * x ** 2)


def _model_xml(part, pieces, gripper, vise, vise2world, vise_open, density, table_mu=0.5) -> str:
    from ..collision import gripper_boxes, vise_boxes

    rho = density
    mass = float(part.volume) * 1e-9 * rho
    inertia = np.asarray(part.mass.inertia, dtype=float) * rho * 1e-15
    com = np.asarray(part.centroid, dtype=float) * MM
    meshes, part_geoms = [], []
    for i, p in enumerate(pieces):
        meshes.append(f'<mesh name="piece{i}" vertex="{_vec((np.asarray(p) * MM).ravel())}" inertia="shell"/>')
        part_geoms.append(f'<geom name="piece{i}" type="mesh" mesh="piece{i}" contype="{_PART}" '
                          f'conaffinity="{_STATIC | _JAW | _HAND}" friction="{_f(min(gripper.friction, 1.0))} 0.005 0.0001"/>')
    v2w = np.asarray(vise2world, dtype=float)
    vq = _quat(v2w)
    static, jaws = [], []
    for b in vise_boxes(vise, vise_open):
        half = np.asarray(b.size) * MM / 2
        if b.name.startswith("jaw"):
            sign = 1.0 if b.name == "jaw1" else -1.0
            jaws.append(
                f'<body name="{b.name}" pos="{_vec(np.asarray(b.center) * MM)}">'
                f'<joint name="{b.name}" type="slide" axis="0 {_f(-sign)} 0" range="-0.01 {_f(vise_open / 2 * MM)}"/>'
                f'<inertial pos="0 0 0" mass="{_f(JAW_MASS)}" diaginertia="0.01 0.01 0.01"/>'
                f'<geom type="box" size="{_vec(half)}" contype="{_JAW}" conaffinity="0" friction="{_f(vise.friction)} 0.005 0.0001"/>'
                f'</body>')
        else:
            static.append(f'<geom name="{b.name}" type="box" pos="{_vec(np.asarray(b.center) * MM)}" size="{_vec(half)}" '
                          f'contype="{_STATIC}" conaffinity="0" friction="{_f(table_mu)} 0.005 0.0001"/>')
    boxes = {b.name: b for b in gripper_boxes(gripper, 0.0)}
    palm = boxes["palm"]
    fingers = []
    for k, sign in ((1, 1.0), (2, -1.0)):
        geoms = "".join(f'<geom name="{n}" type="box" pos="{_vec(np.asarray(b.center) * MM)}" '
                        f'size="{_vec(np.asarray(b.size) * MM / 2)}" contype="{_HAND}" conaffinity="0" '
                        f'friction="{_f(gripper.friction)} 0.005 0.0001"/>'
                        for n, b in boxes.items() if n in (f"pad{k}", f"finger{k}"))
        fingers.append(f'<body name="finger{k}" gravcomp="1"><joint name="f{k}" type="slide" axis="0 {_f(sign)} 0" '
                       f'range="-0.005 {_f(gripper.max_opening / 2 * MM + 0.01)}"/>'
                       f'<inertial pos="0 {_f(sign * 0.01)} 0" mass="{_f(FINGER_MASS)}" diaginertia="1e-4 1e-4 1e-4"/>'
                       f'{geoms}</body>')
    kp_f = gripper.grip_force / (FINGER_SQUEEZE * MM)
    kv_f = 2 * math.sqrt(kp_f * FINGER_MASS)
    kp_j = vise.clamp_force / (JAW_SQUEEZE * MM)
    kv_j = 2 * math.sqrt(kp_j * JAW_MASS)
    acts = [f'<position name="a_f{k}" joint="f{k}" kp="{_f(kp_f)}" kv="{_f(kv_f)}" forcerange="-{_f(gripper.grip_force)} '
            f'{_f(gripper.grip_force)}"/>' for k in (1, 2)]
    acts += [f'<position name="a_{j}" joint="{j}" kp="{_f(kp_j)}" kv="{_f(kv_j)}" forcerange="-{_f(vise.clamp_force)} '
             f'{_f(vise.clamp_force)}"/>' for j in ("jaw1", "jaw2")]
    return f"""<mujoco model="gripselect-task">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="{_f(TIMESTEP)}" integrator="implicitfast" cone="elliptic" impratio="10" noslip_iterations="5"
          gravity="0 0 -9.80665"/>
  <size memory="64M"/>
  <default><geom condim="4" solref="0.004 1" solimp="0.95 0.99 0.001"/></default>
  <asset>{''.join(meshes)}</asset>
  <worldbody>
    <geom name="table" type="plane" size="0 0 1" contype="{_STATIC}" conaffinity="0" friction="{_f(table_mu)} 0.005 0.0001"/>
    <body name="vise" pos="{_vec(v2w[:3, 3] * MM)}" quat="{_vec(vq)}">
      {''.join(static)}
      {''.join(jaws)}
    </body>
    <body name="part">
      <freejoint name="part"/>
      <inertial pos="{_vec(com)}" mass="{_f(mass)}"
                fullinertia="{_f(inertia[0, 0])} {_f(inertia[1, 1])} {_f(inertia[2, 2])} {_f(inertia[0, 1])} {_f(inertia[0, 2])} {_f(inertia[1, 2])}"/>
      {''.join(part_geoms)}
    </body>
    <body name="target" mocap="true"/>
    <body name="hand" gravcomp="1">
      <freejoint name="hand"/>
      <inertial pos="0 0 0" mass="{_f(HAND_MASS)}" diaginertia="0.05 0.05 0.05"/>
      <geom name="palm" type="box" pos="{_vec(np.asarray(palm.center) * MM)}" size="{_vec(np.asarray(palm.size) * MM / 2)}"
            contype="{_HAND}" conaffinity="0"/>
      {''.join(fingers)}
    </body>
  </worldbody>
  <equality><joint joint1="f1" joint2="f2" polycoef="0 1 0 0 0"/>
    <joint joint1="jaw1" joint2="jaw2" polycoef="0 1 0 0 0"/>
    <weld body1="target" body2="hand" solref="0.005 1" solimp="0.99 0.999 0.001"/></equality>
  <actuator>{''.join(acts)}</actuator>
</mujoco>
"""


def verify_task(t, **kw) -> TaskVerifyResult:
    """Simulate a :class:`gripselect.taskplan.TaskPlan` (status ok, TRANSFER)."""
    from ..errors import UsageError

    if t.status != "ok" or t.vise2world is None:
        raise UsageError(f"only a TRANSFER plan with a sequence can be verified (status {t.status})")
    steps = [_Step(s.index, s.name, s.gripper2world, s.part2world, s.gripper_opening_mm, s.gripper_force_N,
                   s.vise_opening_mm, s.vise_force_N) for s in t.steps]
    return verify_task_steps(t.part, steps, t.setup.gripper, t.setup.vise, t.vise2world, t.setup.density, **kw)


def steps_from_doc(doc: dict) -> list[_Step]:
    """The steps of a task JSON document (gripselect.task/1)."""
    out = []
    for s in doc["steps"]:
        g = s.get("gripper2world")
        out.append(_Step(int(s["index"]), s["name"], None if g is None else np.array(g["matrix"], dtype=float),
                         np.array(s["part2world"]["matrix"], dtype=float), s.get("gripper_opening_mm"),
                         s.get("gripper_force_N"), s.get("vise_opening_mm"), s.get("vise_force_N")))
    return out


def verify_task_steps(part, steps, gripper, vise, vise2world, density: float) -> TaskVerifyResult:
    """Play the steps up to the retreat after the release in the vise; compare the
    part's pose then with the clamp step's."""
    import mujoco

    from ..errors import UsageError
    from .decompose import collision_pieces
    from .model import _quiet_mujoco

    _quiet_mujoco(mujoco)
    t0 = time.perf_counter()
    names = [s.name for s in steps]
    if "clamp" not in names:
        raise UsageError("the task has no clamp step: only a TRANSFER to the vise can be verified in the vise")
    k_clamp = names.index("clamp")
    k_end = next((i for i in range(k_clamp, len(steps)) if steps[i].name == "retreat"), k_clamp)
    played = steps[: k_end + 1]
    clamp = steps[k_clamp]
    vise_open = max(s.vise_opening for s in played if s.vise_opening is not None)
    pieces = collision_pieces(part).pieces
    xml = _model_xml(part, pieces, gripper, vise, vise2world, vise_open, density)
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    aid = {n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in ("a_f1", "a_f2", "a_jaw1", "a_jaw2")}
    jq = {n: int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)]) for n in ("f1", "f2", "jaw1", "jaw2")}
    part_q = int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "part")])
    part_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "part")
    part_geoms = [i for i in range(model.ngeom) if model.geom_bodyid[i] == part_body]
    com = np.asarray(part.centroid, dtype=float)

    # initial state: the part as the first step says, the hand at the first pose, open
    p2w = np.asarray(played[0].part2world)
    data.qpos[part_q:part_q + 3] = p2w[:3, 3] * MM
    data.qpos[part_q + 3:part_q + 7] = _quat(p2w)
    hand = np.asarray(played[0].gripper2world)
    open0 = (played[0].opening or gripper.max_opening) / 2 * MM
    data.qpos[jq["f1"]] = data.qpos[jq["f2"]] = open0
    hand_q = int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "hand")])
    data.qpos[hand_q:hand_q + 3] = hand[:3, 3] * MM
    data.qpos[hand_q + 3:hand_q + 7] = _quat(hand)
    data.ctrl[aid["a_f1"]] = data.ctrl[aid["a_f2"]] = open0
    mujoco.mj_forward(model, data)
    state = {"finger": open0, "jaw": 0.0, "hand": hand, "t": 0.0, "slip": 0.0, "held": False, "rel": None}

    def set_hand(m):
        data.mocap_pos[0] = m[:3, 3] * MM
        data.mocap_quat[0] = _quat(m)

    def part_pose():
        m = np.eye(4)
        q = data.qpos[part_q + 3:part_q + 7]
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, q)
        m[:3, :3] = mat.reshape(3, 3)
        m[:3, 3] = data.qpos[part_q:part_q + 3] / MM
        return m

    def run(duration, hand_to=None, finger_to=None, jaw_to=None, finger_force=None, jaw_force=None, contact=True):
        n = max(1, int(round(duration / TIMESTEP)))
        h0, f0, j0 = state["hand"], state["finger"], state["jaw"]
        if finger_force is not None:
            for a in ("a_f1", "a_f2"):
                model.actuator_forcerange[aid[a]] = [-finger_force, finger_force]
        if jaw_force is not None:
            for a in ("a_jaw1", "a_jaw2"):
                model.actuator_forcerange[aid[a]] = [-jaw_force, jaw_force]
        aff = (_STATIC | _JAW | _HAND) if contact else (_STATIC | _JAW)
        for gi in part_geoms:
            model.geom_conaffinity[gi] = aff
        from scipy.spatial.transform import Rotation, Slerp

        slerp = None
        if hand_to is not None:
            slerp = Slerp([0.0, 1.0], Rotation.from_matrix([h0[:3, :3], hand_to[:3, :3]]))
        for i in range(n):
            s = _smooth((i + 1) / n)
            if hand_to is not None:
                m = np.eye(4)
                m[:3, :3] = slerp([s]).as_matrix()[0]
                m[:3, 3] = (1 - s) * h0[:3, 3] + s * hand_to[:3, 3]
                set_hand(m)
            else:
                set_hand(h0)
            if finger_to is not None:
                data.ctrl[aid["a_f1"]] = data.ctrl[aid["a_f2"]] = (1 - s) * f0 + s * finger_to
            if jaw_to is not None:
                data.ctrl[aid["a_jaw1"]] = data.ctrl[aid["a_jaw2"]] = (1 - s) * j0 + s * jaw_to
            mujoco.mj_step(model, data)
            if state["held"] and i % 20 == 0:
                cur = np.linalg.inv(_mocap()) @ part_pose()
                state["slip"] = max(state["slip"], float(np.linalg.norm(cur[:3, :3] @ com + cur[:3, 3]
                                                                       - (state["rel"][:3, :3] @ com + state["rel"][:3, 3]))))
        state["t"] += n * TIMESTEP
        if hand_to is not None:
            state["hand"] = hand_to
        if finger_to is not None:
            state["finger"] = finger_to
        if jaw_to is not None:
            state["jaw"] = jaw_to

    hand_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "hand")

    def _mocap():  # the hand body's pose (it follows the mocap target)
        m = np.eye(4)
        m[:3, :3] = data.xmat[hand_body].reshape(3, 3)
        m[:3, 3] = data.xpos[hand_body] / MM
        return m

    def move_time(a, b):
        d = float(np.linalg.norm(np.asarray(a)[:3, 3] - np.asarray(b)[:3, 3])) * MM
        return max(MIN_MOVE, d / SPEED)

    set_hand(hand)
    mujoco.mj_forward(model, data)
    run(0.2)  # settle on the table
    prev = None
    for s in played:
        if s.gripper2world is None:
            prev = s
            continue
        target = np.asarray(s.gripper2world)
        if s.name == "approach":
            transit = prev is not None and prev.name == "retreat"
            run(move_time(state["hand"], target) + (0.5 if transit else 0.0), hand_to=target, contact=not transit,
                finger_to=(s.opening or 0.0) / 2 * MM, finger_force=gripper.grip_force)
        elif s.name in ("grasp",):
            run(move_time(state["hand"], target), hand_to=target)
            close = max(0.0, (s.opening - 2 * FINGER_SQUEEZE) / 2) * MM
            run(0.3, finger_to=close, finger_force=s.force or gripper.grip_force)
            run(0.2)
            state["held"] = True
            state["rel"] = np.linalg.inv(_mocap()) @ part_pose()
        elif s.name in ("lift", "carry", "insert", "place"):
            run(move_time(state["hand"], target), hand_to=target)
            if s.name == "insert":
                run(0.2)
        elif s.name == "clamp":
            run(move_time(state["hand"], target), hand_to=target)
            jaw = max(0.0, (vise_open - s.vise_opening) / 2 + JAW_SQUEEZE) * MM
            run(0.3, jaw_to=jaw, jaw_force=s.vise_force or vise.clamp_force)
            run(0.3)
        elif s.name == "release":
            state["held"] = False
            run(0.25, hand_to=target, finger_to=(s.opening or 0.0) / 2 * MM, finger_force=gripper.grip_force)
            run(0.1)
        elif s.name == "retreat":
            run(move_time(state["hand"], target), hand_to=target)
        elif s.name == "unclamp":
            run(0.3, jaw_to=0.0)
        prev = s
    run(0.3)
    final = part_pose()
    plan = np.asarray(clamp.part2world)
    delta = (final[:3, :3] @ com + final[:3, 3]) - (plan[:3, :3] @ com + plan[:3, 3])
    dp = float(np.linalg.norm(delta))
    rel = plan[:3, :3].T @ final[:3, :3]
    angle = math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(rel) - 1) / 2))))
    ok = dp <= POSITION_TOL_MM and angle <= ANGLE_TOL_DEG and bool(np.all(np.isfinite(final)))
    reason = "" if ok else (f"the part ended {dp:.2f} mm and {angle:.2f}° from its planned clamp pose "
                            f"(tolerance {POSITION_TOL_MM:g} mm, {ANGLE_TOL_DEG:g}°)")
    return TaskVerifyResult(ok=ok, position_error_mm=dp, angle_error_deg=angle, max_slip_mm=state["slip"],
                            steps=tuple(s.index for s in played), reason=reason, sim_time_s=state["t"],
                            wall_time_s=time.perf_counter() - t0, pieces=len(pieces),
                            offset_mm=tuple(float(x) for x in delta))


def verify_task_file(part_path, task_path, *, units: str | None = None, solid: int | None = None,
                     gripper=None) -> tuple[TaskVerifyResult, dict]:
    """Verify a task JSON written by ``gripselect task -o`` for the part file it was made
    for.  Returns (result, info); bad files raise :class:`gripselect.UsageError`."""
    import json
    from pathlib import Path

    from ..devices import load_gripper, load_vise
    from ..errors import DeviceError, UsageError
    from ..readers import read_part

    from ..gate import read_text
    from .planfile import PLAN_FILE_MAX_BYTES

    p = Path(task_path)
    # the input gate: a regular file, read with a bound (a pipe would be read forever)
    text = read_text(p, PLAN_FILE_MAX_BYTES, "task plan (the JSON of `gripselect task -o`)", UsageError,
                     missing="task file", not_text="not a text file; expected the JSON of `gripselect task -o`")
    try:
        doc = json.loads(text)
    except RecursionError:
        raise UsageError(f"{p}: the JSON is nested too deeply; not a task plan") from None
    except json.JSONDecodeError as exc:
        raise UsageError(f"{p}: not JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(doc, dict) or doc.get("schema") != "gripselect.task/1":
        found = doc.get("schema") if isinstance(doc, dict) else type(doc).__name__
        raise UsageError(f"{p}: not a gripselect task plan (schema gripselect.task/1 expected, found {found!r}); "
                         "write one with `gripselect task PART \"TRANSFER …\" -o FILE`")
    try:
        from ..report.taskout import validate_task

        validate_task(doc)
    except Exception as exc:  # jsonschema.ValidationError
        raise UsageError(f"{p}: does not follow schema gripselect.task/1: {getattr(exc, 'message', exc)}") from None
    if doc["status"] != "ok" or not doc["steps"]:
        raise UsageError(f"{p}: the task has no sequence (status {doc['status']}): nothing to verify")
    setup = doc["setup"]
    if setup.get("vise") is None:
        raise UsageError(f"{p}: a GRASP task has no vise: only a TRANSFER to the vise can be verified")
    part = read_part(part_path, units=units, solid=solid)
    if part.name.strip() != str(doc["part"]["name"]).strip():
        raise UsageError(f"{p}: the task was made for part {doc['part']['name']!r}, not {part.name.strip()!r} ({part_path})")
    try:
        g = load_gripper(gripper) if gripper is not None else load_gripper(setup.get("gripper_file") or setup["gripper"])
        v = load_vise(setup.get("vise_file") or setup["vise"])
    except DeviceError as exc:
        raise UsageError(f"{p}: its devices cannot be loaded: {exc}") from None
    v2w = np.array(setup["vise2world"]["matrix"], dtype=float)
    result = verify_task_steps(part, steps_from_doc(doc), g, v, v2w, float(setup.get("density_kg_m3") or 2700.0))
    info = {"part": part.name.strip(), "task": doc["task"]["text"], "gripper": g.name, "vise": v.name}
    return result, info
