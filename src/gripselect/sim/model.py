"""The MuJoCo model of one part on the table and one gripper, and the lift-and-shake test.

One model is compiled per (part, gripper, pose on the table, density); each grasp test
only moves the hand, sets the force and chooses which pieces can be touched
(:meth:`GraspSim.run`).  SI units inside MuJoCo (m, kg, s); gripselect's millimetres
are converted on the way in.  docs/verification.md describes the model, the sequence
and how they were checked against physics.

The model (``/work/shared/notes/mujoco-shake.md`` has the measurements behind it):

- the table is the plane z = 0;
- the part is a free body whose mass, centre of mass and inertia come from the real
  mesh and the density; it meets the table with its convex hull and the hand with its
  convex pieces (:func:`gripselect.sim.decompose.collision_pieces`);
- the hand is a body carried by three slide and three hinge joints in the gripper's
  frame at the grasp (origin between the pads, z = approach, y = closing), each driven
  by a position servo critically damped at HAND_OMEGA, with gravity compensation; the
  palm and fingers are the device file's boxes
  (:func:`gripselect.collision.gripper_boxes`), each pad a grid of boxes;
- the fingers slide along ±y, are coupled by a joint equality (they move
  symmetrically, like a rack-and-pinion gripper) and are driven through a fixed
  tendon (their opening) by a force-limited position actuator: each pad presses with
  at most the gripper's force, exactly that once it touches the part;
- contacts: condim 3, friction μ of the gripper's pads (the table μ 0.5), stiff
  (solref 4 ms), elliptic cones, impratio 10, noslip;
- the servos' damping is applied explicitly, as a force each step: MuJoCo integrates
  joint damping implicitly after the contact solve, and a damped hand then creeps
  against the part it holds.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..geometry import compose
from .result import DEFAULT_SETTINGS, SimSettings, VerifyResult

__all__ = ["GraspSim"]

MM = 1e-3
#: finger mass (kg), and the highest natural frequency of the finger servo (rad/s): a
#: 2 ms step integrates springs explicitly, so ω·dt stays below 1
FINGER_MASS = 0.1
FINGER_OMEGA = 400.0
#: damping ratio of the finger servo
FINGER_ZETA = 0.5
#: natural frequency of the hand's servos (rad/s), critically damped
HAND_OMEGA = 80.0

# contact bits.  Hand geoms are of type _HAND and see the table; the table is of type
# _TABLE.  The part meets the table with its convex hull (exact: a plane only ever
# touches a body's hull), and the hand with its pieces; each piece sees the hand only
# when it lies near the hand's path in this test, so a part made of hundreds of pieces
# costs no more than the few that can be touched.  The pads (type _PAD) touch only the
# pieces of the grasp's two contact faces when the test names them: the slabs of the
# walls of a hole or a slot in a contact face end in its plane, and a pad pressing
# there would touch each of them as well (the same surface, many more contacts)
_HAND, _TABLE, _PAD = 2, 4, 8
#: how far beyond the gripper's boxes (and its approach path) a piece still counts as
#: near the hand (mm)
NEAR_MM = 5.0


def _f(x: float) -> str:
    return repr(float(x))


def _vec(v) -> str:
    return " ".join(_f(x) for x in v)


def _quat_wxyz(rot: np.ndarray) -> np.ndarray:
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot, dtype=float).reshape(9))
    return q


def _quiet_mujoco(mujoco) -> None:
    """MuJoCo's warnings go to MUJOCO_LOG.TXT in the working directory (and stderr)
    unless a handler takes them: the verdicts read the warning counters instead
    (``mjData.warning``), so they are dropped here."""
    if not getattr(_quiet_mujoco, "done", False):
        mujoco.set_mju_user_warning(lambda message: None)
        _quiet_mujoco.done = True


def _smooth(x):
    """Minimum-jerk 0 → 1 on x in [0, 1] (clipped)."""
    x = np.clip(x, 0.0, 1.0)
    return x**3 * (10 - 15 * x + 6 * x**2)


def _window(t, total: float, ramp: float):
    """1 in the middle, easing in and out over ``ramp`` seconds at each end."""
    if ramp <= 0:
        return np.ones_like(t)
    up = np.clip(t / ramp, 0.0, 1.0)
    down = np.clip((total - t) / ramp, 0.0, 1.0)
    return (3 * up**2 - 2 * up**3) * (3 * down**2 - 2 * down**3)


#: samples (``SimSettings.sample_every`` steps apart) over which a finger counts as
#: touching: contacts between stiff boxes flicker from step to step
_RECENT = 3


class _Watch:
    """What a test has seen so far."""

    def __init__(self, settings: SimSettings):
        self.fail: tuple[str, str, str] | None = None
        self.stop = False
        self.ref = None
        self.start_com = None
        self.knocked: float | None = None
        self.slip = self.rot = self.max_slip = self.max_rot = 0.0
        self.history: list[tuple[bool, bool]] = []

    def remember(self, contact: tuple[bool, bool]) -> None:
        self.history.append(contact)
        del self.history[:-_RECENT]

    @property
    def recent(self) -> tuple[bool, bool]:
        """Each finger touched the part at one of the last few samples."""
        return (any(c[0] for c in self.history), any(c[1] for c in self.history))


class GraspSim:
    """A compiled model of ``part`` resting on the table at ``part2world`` and the
    ``gripper``; :meth:`run` tests one grasp.

    part2world : (4, 4) mm, the table top is world z = 0.
    density : kg/m³.
    pieces : convex pieces (k, 3) mm in the part frame (default: computed, cached).
    """

    def __init__(self, part, gripper, part2world: np.ndarray, density: float, *,
                 settings: SimSettings = DEFAULT_SETTINGS, pieces=None):
        import mujoco

        from .decompose import Pieces, collision_pieces

        _quiet_mujoco(mujoco)

        t0 = time.perf_counter()
        self.part = part
        self.gripper = gripper
        self.settings = settings
        self.density = float(density)
        self.part2world = np.asarray(part2world, dtype=float)
        if pieces is None:
            pieces = collision_pieces(part)
        elif not isinstance(pieces, Pieces):
            pieces = Pieces(tuple(pieces), np.full(len(pieces), -1, dtype=np.int64), "given")
        self.pieces_source = pieces.how
        self.pieces = [np.asarray(p, dtype=float) for p in pieces.pieces]
        self.piece_faces = np.asarray(pieces.faces, dtype=np.int64)
        self.mass = float(part.volume) * 1e-9 * self.density
        self.decompose_time = time.perf_counter() - t0
        t1 = time.perf_counter()
        self.xml = self._xml()
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self.compile_time = time.perf_counter() - t1
        m = self.model
        name = lambda kind, n: mujoco.mj_name2id(m, kind, n)  # noqa: E731
        self._hand = name(mujoco.mjtObj.mjOBJ_BODY, "hand")
        self._part = name(mujoco.mjtObj.mjOBJ_BODY, "part")
        self._fingers = (name(mujoco.mjtObj.mjOBJ_BODY, "finger1"), name(mujoco.mjtObj.mjOBJ_BODY, "finger2"))
        self._hand_joints = [name(mujoco.mjtObj.mjOBJ_JOINT, j) for j in ("hx", "hy", "hz", "rx", "ry", "rz")]
        self._hand_dofs = [int(m.jnt_dofadr[j]) for j in self._hand_joints]
        self._hand_qpos = [int(m.jnt_qposadr[j]) for j in self._hand_joints]
        self._finger_joints = [name(mujoco.mjtObj.mjOBJ_JOINT, j) for j in ("f1", "f2")]
        self._finger_dofs = [int(m.jnt_dofadr[j]) for j in self._finger_joints]
        self._finger_qpos = [int(m.jnt_qposadr[j]) for j in self._finger_joints]
        self._part_qpos = int(m.jnt_qposadr[name(mujoco.mjtObj.mjOBJ_JOINT, "part")])
        self._grip = name(mujoco.mjtObj.mjOBJ_ACTUATOR, "grip")
        body = m.geom_bodyid
        self._geom_group = np.zeros(m.ngeom, dtype=np.int64)  # 0 table/world, 1 part, 2 finger1, 3 finger2, 4 palm
        self._geom_group[body == self._part] = 1
        self._geom_group[body == self._fingers[0]] = 2
        self._geom_group[body == self._fingers[1]] = 3
        self._geom_group[body == self._hand] = 4
        self._centroid = np.asarray(part.centroid, dtype=float) * MM
        self._badqacc = int(mujoco.mjtWarning.mjWARN_BADQACC)  # a huge or non-finite acceleration
        # the arena or the contact buffer ran out: MuJoCo drops that step's constraints
        # (the part falls through the fingers), so the step says nothing about the grasp
        self._full = (int(mujoco.mjtWarning.mjWARN_CNSTRFULL), int(mujoco.mjtWarning.mjWARN_CONTACTFULL))
        self._hull_geom = name(mujoco.mjtObj.mjOBJ_GEOM, "hull")
        self._piece_geoms = np.array([name(mujoco.mjtObj.mjOBJ_GEOM, f"piece{i}") for i in range(len(self.pieces))], dtype=int)
        self._piece_corners = [np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
                               for lo, hi in ((p.min(axis=0), p.max(axis=0)) for p in self.pieces)]
        self.active_pieces = 0

    # -- the model --------------------------------------------------------------------------
    def _xml(self) -> str:
        s, g, part = self.settings, self.gripper, self.part
        mu = g.friction
        rho = self.density
        inertia = np.asarray(part.mass.inertia, dtype=float) * rho * 1e-15  # mm⁵ · kg/m³ → kg·m²
        com = np.asarray(part.centroid, dtype=float) * MM
        meshes, geoms = [], []
        for i, p in enumerate(self.pieces):
            meshes.append(f'<mesh name="piece{i}" vertex="{_vec((p * MM).ravel())}" inertia="shell"/>')
            geoms.append(f'<geom name="piece{i}" type="mesh" mesh="piece{i}" contype="0" '
                         f'conaffinity="{_HAND | _PAD}" friction="{_f(mu)} 0 0" group="1"/>')
        from .decompose import _hull

        hull = _hull(np.vstack(self.pieces))
        meshes.append(f'<mesh name="hull" vertex="{_vec((hull * MM).ravel())}" inertia="shell"/>')
        geoms.append(f'<geom name="hull" type="mesh" mesh="hull" contype="0" conaffinity="{_TABLE}" '
                     f'friction="{_f(s.table_friction)} 0 0" group="2"/>')
        # hand: palm and fingers, from the device's boxes at opening 0 (pads' faces at y = 0)
        from ..collision import gripper_boxes

        boxes = {b.name: b for b in gripper_boxes(g, 0.0)}
        hand_geoms = []
        palm = boxes["palm"]
        hand_geoms.append(self._box("palm", palm.center, palm.size, mu))
        finger_xml = []
        n_grid = max(1, int(s.pad_grid))
        for k, sign in ((1, 1.0), (2, -1.0)):
            inner = [self._box(b.name, b.center, b.size, mu) for n, b in boxes.items() if n == f"finger{k}"]
            # the pad as a grid of boxes.  Multi-point CCD reports the corners of each
            # box's overlap with the part, so one box pad resists torsion as if pressed
            # at its four corners (mean radius 0.71 a on an a × a pad, against 0.38 a
            # for even pressure: 1.8 × too much); a 2 × 2 grid puts the corners at a
            # mean radius of 0.43 a (11 % too much), and a partial contact (a strip
            # along the pad's edge) is still found exactly
            thick = g.pad_thickness if g.pad_thickness > 0 else 0.5
            cw, ch = g.pad_width / n_grid, g.pad_height / n_grid
            for i in range(n_grid):
                for j in range(n_grid):
                    center = ((i + 0.5) * cw - g.pad_width / 2, sign * thick / 2, (j + 0.5) * ch - g.pad_height / 2)
                    inner.append(self._box(f"pad{k}_{i}_{j}", center, (cw, thick, ch), mu, kind=_PAD))
            finger_xml.append(
                f'<body name="finger{k}" gravcomp="1">'
                f'<joint name="f{k}" type="slide" axis="0 {_f(sign)} 0" range="0 {_f(g.max_opening / 2 * MM + 0.005)}" '
                f'damping="0"/>'
                f'<inertial pos="0 {_f(sign * (g.pad_thickness + g.finger_thickness / 2) * MM)} 0" mass="{_f(FINGER_MASS)}" '
                f'diaginertia="1e-5 1e-5 1e-5"/>'
                + "".join(inner) + "</body>")
        # the hand (and the arm behind it) outweighs the part twice: the servos' explicit
        # damping, sized for hand and part together, then stays stable for the hand alone
        mh = max(s.hand_mass, 2.0 * self.mass)
        ph = np.asarray(palm.size) * MM
        hand_inertia = mh / 12 * np.array([ph[1] ** 2 + ph[2] ** 2, ph[0] ** 2 + ph[2] ** 2, ph[0] ** 2 + ph[1] ** 2])
        joints = []
        for n, kind, axis in (("hx", "slide", "1 0 0"), ("hy", "slide", "0 1 0"), ("hz", "slide", "0 0 1"),
                              ("rx", "hinge", "1 0 0"), ("ry", "hinge", "0 1 0"), ("rz", "hinge", "0 0 1")):
            joints.append(f'<joint name="{n}" type="{kind}" axis="{axis}" damping="0"/>')
        # gains are set per test (run), from the inertia the servos carry
        actuators = [f'<position name="a{n}" joint="{n}" kp="1000"/>' for n in ("hx", "hy", "hz", "rx", "ry", "rz")]
        actuators.append('<position name="grip" tendon="grip" kp="1000" forcerange="-1 1"/>')
        sr = f"{_f(s.solref[0])} {_f(s.solref[1])}"
        si = " ".join(_f(x) for x in s.solimp)
        return f"""<mujoco model="gripselect-verify">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="{_f(s.timestep)}" integrator="{s.integrator}" cone="{s.cone}" impratio="{_f(s.impratio)}"
          noslip_iterations="{s.noslip_iterations}" iterations="{s.iterations}" ls_iterations="{s.ls_iterations}"
          gravity="0 0 -9.80665">{'' if s.multiccd else '<flag multiccd="disable"/>'}</option>
  <size memory="64M"/>
  <default>
    <geom condim="3" solref="{sr}" solimp="{si}"/>
    <equality solref="{sr}" solimp="{si}"/>
  </default>
  <asset>
    {''.join(meshes)}
  </asset>
  <worldbody>
    <geom name="table" type="plane" size="0 0 1" contype="{_TABLE}" conaffinity="0"
          friction="{_f(s.table_friction)} 0 0"/>
    <body name="part">
      <freejoint name="part"/>
      <inertial pos="{_vec(com)}" mass="{_f(self.mass)}"
                fullinertia="{_f(inertia[0, 0])} {_f(inertia[1, 1])} {_f(inertia[2, 2])} {_f(inertia[0, 1])} {_f(inertia[0, 2])} {_f(inertia[1, 2])}"/>
      {''.join(geoms)}
    </body>
    <body name="hand" gravcomp="1">
      {''.join(joints)}
      <inertial pos="{_vec(np.asarray(palm.center) * MM)}" mass="{_f(mh)}" diaginertia="{_vec(hand_inertia)}"/>
      {''.join(hand_geoms)}
      {''.join(finger_xml)}
    </body>
  </worldbody>
  <equality><joint joint1="f1" joint2="f2" polycoef="0 1 0 0 0"/></equality>
  <tendon><fixed name="grip"><joint joint="f1" coef="1"/><joint joint="f2" coef="1"/></fixed></tendon>
  <actuator>
    {''.join(actuators)}
  </actuator>
</mujoco>
"""

    def _box(self, name, center, size, mu, kind: int = _HAND) -> str:
        return (f'<geom name="{name}" type="box" pos="{_vec(np.asarray(center) * MM)}" size="{_vec(np.asarray(size) * MM / 2)}" '
                f'contype="{kind}" conaffinity="{_TABLE}" friction="{_f(mu)} 0 0"/>')

    # -- one test ---------------------------------------------------------------------------
    def run(self, gripper2part: np.ndarray, *, opening: float, pre_opening: float | None = None,
            force: float | None = None, friction: float | None = None, candidate: int | None = None,
            pose: int | None = None, force_needed: float | None = None, faces=None) -> VerifyResult:
        """Approach, close, lift, shake and rotate one grasp; the verdict.

        gripper2part : (4, 4) mm, the grasp pose.  opening : the part's width there
        (mm).  pre_opening : how far the fingers open before approaching (mm; default
        opening + 10, at most the gripper's maximum).  force : per-pad force (N,
        default the gripper's).  friction : μ (default the gripper's pads').
        faces : the names of the grasp's two contact faces, when known: the pads then
        touch those faces only (the fingers and palm still touch everything).
        """
        import mujoco

        t_wall, t_cpu = time.perf_counter(), time.process_time()
        s, g, m, d = self.settings, self.gripper, self.model, self.data
        F = float(g.grip_force if force is None else force)
        mu = float(g.friction if friction is None else friction)
        pre = float(min(g.max_opening, opening + 10.0) if pre_opening is None else pre_opening)
        pre = max(pre, float(opening))
        # -- per-test settings
        m.geom_friction[self._geom_group > 0, 0] = mu
        m.geom_friction[self._hull_geom, 0] = s.table_friction
        m.geom_conaffinity[self._hull_geom] = _TABLE
        # the finger servo saturates (each pad presses with exactly F) once it lags its
        # target by F / kp_f; the target stops 3 F / kp_f inside the part
        kp_f = min(3 * F / 0.01, FINGER_OMEGA**2 * FINGER_MASS / 2)
        m.actuator_gainprm[self._grip, 0] = kp_f
        m.actuator_biasprm[self._grip, 1] = -kp_f
        m.actuator_forcerange[self._grip] = (-F, F)
        # servo damping: MuJoCo's joint damping, integrated implicitly (unconditionally
        # stable); or, with SimSettings.explicit_damping, applied as a force each step
        self._damping = np.zeros(m.nv)
        for dof in self._finger_dofs:
            self._damping[dof] = 2 * FINGER_ZETA * FINGER_MASS * math.sqrt(2 * kp_f / FINGER_MASS)
        g2w = compose(self.part2world, gripper2part)
        rot = g2w[:3, :3]
        self._select_pieces(gripper2part, pre, faces)
        # the part stands on the table by its pieces' lowest point (pieces may lie a little
        # off the mesh's surface); the hand moves with it, so the grasp stays the planned one
        p2w = self.part2world
        lowest = min(float((p @ p2w[:3, :3].T + p2w[:3, 3])[:, 2].min()) for p in self.pieces)
        drop = np.array([0.0, 0.0, lowest])
        m.body_pos[self._hand] = (g2w[:3, 3] - drop) * MM
        m.body_quat[self._hand] = _quat_wxyz(rot)
        # -- initial state: the part where it rests, the hand backed off, the fingers open
        mujoco.mj_resetData(m, d)
        d.qpos[self._part_qpos:self._part_qpos + 3] = (p2w[:3, 3] - drop) * MM
        d.qpos[self._part_qpos + 3:self._part_qpos + 7] = _quat_wxyz(p2w[:3, :3])
        back = min(s.approach_mm, g.approach) * MM
        d.qpos[self._hand_qpos[2]] = -back
        for q in self._finger_qpos:
            d.qpos[q] = pre / 2 * MM
        # -- the schedule: hand targets (6, local) and grip target per step
        dt = s.timestep
        close_target = opening * MM - 3 * F / kp_f
        phases: list[tuple[str, int]] = []

        def add(name, seconds):
            phases.append((name, max(1, int(round(seconds / dt)))))

        close_s = (pre * MM - close_target) / (2 * s.close_speed)
        add("settle", s.settle_s)
        add("approach", s.approach_s)
        add("close", close_s + s.squeeze_s)
        add("lift", s.lift_s)
        for ax in s.shake_axes:
            add(f"shake-{ax}", s.shake_s)
        for ax in s.rotate_axes:
            add(f"rotate-{ax}", s.rotate_s)
        n = sum(k for _, k in phases)
        targets = np.zeros((n, 6))
        grip = np.full(n, pre * MM)
        names = []
        world = np.zeros((n, 3))
        i = 0
        axis_index = {"x": 0, "y": 1, "z": 2}
        lifted = s.lift_mm * MM
        for name, k in phases:
            t = np.arange(1, k + 1) * dt
            sl = slice(i, i + k)
            names.append((name, i, i + k))
            if name == "settle":
                targets[sl, 2] = -back
            elif name == "approach":
                targets[sl, 2] = -back * (1 - _smooth(t / s.approach_s))
            elif name == "close":
                grip[sl] = np.maximum(close_target, pre * MM - 2 * s.close_speed * t)
            elif name == "lift":
                grip[sl] = close_target
                world[sl, 2] = lifted * _smooth(t / s.lift_s)
            elif name.startswith("shake"):
                grip[sl] = close_target
                world[sl, 2] = lifted
                world[sl, axis_index[name[-1]]] += s.shake_mm * MM * np.sin(2 * math.pi * s.shake_hz * t) * _window(t, s.shake_s, s.ramp_s)
            elif name.startswith("rotate"):
                grip[sl] = close_target
                world[sl, 2] = lifted
                targets[sl, 3 + axis_index[name[-1]]] = math.radians(s.rotate_deg) * np.sin(2 * math.pi * s.rotate_hz * t) * _window(t, s.rotate_s, s.ramp_s)
            i += k
        targets[:, :3] += world @ rot  # world displacement → gripper-local slides (Rᵀ D)
        ctrl = np.zeros((n, m.nu))
        ctrl[:, :6] = targets
        ctrl[:, self._grip] = grip
        # -- run
        mujoco.mj_forward(m, d)
        self._set_servos(gripper2part, loaded=False)
        damping = self._apply_damping()
        state = _Watch(s)
        steps = 0
        tail = n - _RECENT * s.sample_every  # the last samples: are both fingers still on?
        for name, a, b in names:
            if name == "lift":  # the part is in the hand: servos for the load
                self._set_servos(gripper2part, loaded=True)
                damping = self._apply_damping()
            if name.startswith(("shake", "rotate")) and m.geom_conaffinity[self._hull_geom]:
                # lifted 100 mm: the table is out of reach (a plane against a hull of
                # many vertices costs as much as all the rest of a step)
                m.geom_conaffinity[self._hull_geom] = 0
            for j in range(a, b):
                d.ctrl[:] = ctrl[j]
                if damping is not None:
                    np.multiply(damping, d.qvel, out=d.qfrc_applied)
                mujoco.mj_step(m, d)
                steps += 1
                last = j == b - 1
                if last or (j - a) % s.sample_every == 0:
                    if self._sample(state, name, last, opening, j >= tail):
                        break
            if state.stop:
                break
        if state.fail is None and not all(state.recent):
            state.fail = ("dropped", names[-1][0], "at the end of the test a finger no longer touches the part")
        wall, cpu = time.perf_counter() - t_wall, time.process_time() - t_cpu
        common = dict(candidate=candidate, pose=pose, force=F, friction=mu, mass=self.mass, force_needed=force_needed,
                      contact=tuple(bool(c) for c in state.recent), knocked_mm=state.knocked, sim_time=steps * dt, steps=steps,
                      pieces=len(self.pieces), wall_time=wall, cpu_time=cpu)
        closed = state.ref is not None
        moved = dict(slip_mm=state.max_slip if closed else None, rotation_deg=state.max_rot if closed else None,
                     final_slip_mm=state.slip if closed else None, final_rotation_deg=state.rot if closed else None)
        if state.fail is None:
            return VerifyResult(held=True, reason="held", phase=None,
                                detail=f"held: at most {state.max_slip:.2f} mm of slip and {state.max_rot:.2f}° of rotation in the hand",
                                **moved, **common)
        code, phase, detail = state.fail
        return VerifyResult(held=False, reason=code, phase=phase, detail=detail, **moved, **common)

    def _sample(self, w: "_Watch", name: str, last: bool, opening: float, tail: bool) -> bool:
        """Look at the state after a step; True to stop this phase (the verdict is in).

        Contacts are looked at only where they decide something (they cost more than
        the rest): before the lift (the table), at the end of the close (both fingers
        on the part?), at the end of the test, and to tell a drop from a slip."""
        d, s = self.data, self.settings
        if d.warning[self._badqacc].number > 0 or not (np.isfinite(d.qacc).all() and np.isfinite(d.qpos).all()):
            w.fail, w.stop = ("unstable", name, "the simulation diverged (non-finite accelerations)"), True
            return True
        if any(d.warning[i].number > 0 for i in self._full):
            w.fail, w.stop = ("unstable", name, f"MuJoCo ran out of constraint memory ({len(self.pieces)} collision "
                                                "pieces): it dropped contacts, so the step is no verdict"), True
            return True
        if name in ("settle", "approach", "close"):
            pairs = self._pairs()
            hit = self._table_hit(pairs)
            if hit is not None:
                w.fail, w.stop = ("table_collision", name, f"{hit} touched the table during the {name}"), True
                return True
            w.remember(self._finger_contact(pairs))
            if name == "settle" and last:
                w.start_com = self._com()
            elif name == "approach" and last and w.start_com is not None:
                w.knocked = float(np.linalg.norm(self._com() - w.start_com)) / MM
                if w.knocked > s.knock_limit_mm:
                    w.fail = ("knocked", name, f"the fingers pushed the part {w.knocked:.1f} mm on the table during the approach")
                    w.stop = True
                    return True
            elif name == "close" and last:
                recent = w.recent
                if not all(recent):
                    which = " and ".join(f"finger {k + 1}" for k in range(2) if not recent[k])
                    opening_now = sum(d.qpos[q] for q in self._finger_qpos) / MM
                    w.fail = ("no_contact", name, f"after closing, {which} {'does' if sum(recent) == 1 else 'do'} not touch the part "
                                                  f"(the fingers are {opening_now:.1f} mm apart; the grasp is {opening:.1f} mm wide)")
                    w.stop = True
                    return True
                w.ref = self._relative()
                w.history.clear()
                self._keep_touching()
            return False
        w.slip, w.rot = self._moved(w.ref)
        w.max_slip, w.max_rot = max(w.max_slip, w.slip), max(w.max_rot, w.rot)
        if tail:
            w.remember(self._finger_contact(self._pairs()))
        if w.fail is None and w.slip > s.slip_limit_mm:
            w.fail = ("slipped", name, f"the part slid {w.slip:.1f} mm in the hand during the {name} (limit {s.slip_limit_mm:g} mm)")
        if w.fail is None and w.rot > s.rotation_limit_deg:
            w.fail = ("rotated", name, f"the part turned {w.rot:.1f}° in the hand during the {name} (limit {s.rotation_limit_deg:g}°)")
        if w.fail is not None and (w.slip > 3 * s.slip_limit_mm or w.rot > 3 * s.rotation_limit_deg):
            # far past the limits: the verdict is certain; dropped if no finger touches
            if not any(self._finger_contact(self._pairs())):
                w.fail = ("dropped", name, f"the part fell out of the hand during the {name} (after sliding {w.slip:.1f} mm)")
            w.stop = True
            return True
        return False

    def _select_pieces(self, gripper2part: np.ndarray, pre_opening: float, faces=None) -> None:
        """Let only the pieces that can be touched collide with the hand: those near the
        fingers and pads at the grasp, open, and along the approach (in the gripper
        frame, NEAR_MM around; the palm, which the planner keeps clear of the part,
        is not looked at).  With ``faces`` (contact face names), the pads touch
        only the pieces of those faces (and pieces of no one face).  (The table meets
        the part's hull.)"""
        from ..collision import gripper_boxes

        g, m = self.gripper, self.model
        back = min(self.settings.approach_mm, g.approach)
        boxes = gripper_boxes(g, pre_opening, palm=False)
        lo = np.min([b.center - b.size / 2 for b in boxes], axis=0) - NEAR_MM
        hi = np.max([b.center + b.size / 2 for b in boxes], axis=0) + NEAR_MM
        lo[2] -= back
        p2g = np.linalg.inv(np.asarray(gripper2part, dtype=float))
        pad_ok = np.ones(len(self.pieces), dtype=bool)
        if faces:
            index = {f.name: f.index for f in self.part.faces}
            wanted = [index[n] for n in faces if n in index]
            if wanted:
                pad_ok = (self.piece_faces < 0) | np.isin(self.piece_faces, wanted)
        mask = np.zeros(len(self.pieces), dtype=np.int32)
        for i, corners in enumerate(self._piece_corners):
            c = corners @ p2g[:3, :3].T + p2g[:3, 3]
            if np.all(c.max(axis=0) >= lo) and np.all(c.min(axis=0) <= hi):
                mask[i] = _HAND | (_PAD if pad_ok[i] else 0)
        m.geom_conaffinity[self._piece_geoms] = mask
        self.active_pieces = int(np.count_nonzero(mask))

    def _keep_touching(self) -> None:
        """Once the part is in the hand: only the pieces the pads may touch and those
        something of the hand touches now keep colliding (the fingers' other near
        misses cost time for nothing: the part does not move in the hand unless the
        grasp fails)."""
        m, d = self.model, self.data
        mask = m.geom_conaffinity[self._piece_geoms].copy()
        touching = np.zeros(m.ngeom, dtype=bool)
        if d.ncon:
            geom = np.asarray(d.contact.geom)[: d.ncon]
            touching[geom.ravel()] = True
        keep = touching[self._piece_geoms] | ((mask & _PAD) != 0)
        mask[~keep] = 0
        m.geom_conaffinity[self._piece_geoms] = mask

    def _apply_damping(self):
        """Put the servos' damping in place: the model's joint damping (implicit), or the
        negated coefficients to apply as forces each step (explicit)."""
        if self.settings.explicit_damping:
            self.model.dof_damping[:] = 0.0
            return -self._damping
        self.model.dof_damping[:] = self._damping
        return None

    def _set_servos(self, gripper2part: np.ndarray, loaded: bool) -> None:
        """Critically damped hand servos at about HAND_OMEGA.

        Each joint's gains come from the inertia it moves when the other joints are
        free (1 / (M⁻¹)ᵢᵢ of the hand and fingers: the smallest, so no mode is faster
        than HAND_OMEGA) plus, once ``loaded``, the part held at this grasp (its mass;
        its inertia about its centre of mass).  The damping is explicit, so the free
        hand must not get the loaded hand's damping (it would be unstable)."""
        import mujoco

        m, d = self.model, self.data
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full)
        dofs = self._hand_dofs + self._finger_dofs
        inv = np.linalg.inv(full[np.ix_(dofs, dofs)])
        inertia = np.asarray(self.part.mass.inertia, dtype=float) * self.density * 1e-15
        r_g = np.asarray(gripper2part, dtype=float)[:3, :3]
        inertia_g = r_g.T @ inertia @ r_g  # about the part's centre of mass, gripper axes
        for k, dof in enumerate(self._hand_dofs):
            carried = 1.0 / inv[k, k]
            if loaded:
                carried += self.mass if k < 3 else float(inertia_g[k - 3, k - 3])
            kp = carried * HAND_OMEGA**2
            m.actuator_gainprm[k, 0] = kp  # actuators 0…5 drive the hand joints in order
            m.actuator_biasprm[k, 1] = -kp
            self._damping[dof] = 2 * carried * HAND_OMEGA

    # -- measurements -----------------------------------------------------------------------
    def _com(self) -> np.ndarray:
        d = self.data
        return d.xpos[self._part] + d.xmat[self._part].reshape(3, 3) @ self._centroid

    def _relative(self) -> tuple[np.ndarray, np.ndarray]:
        """The part's centre of mass and orientation in the hand frame."""
        d = self.data
        rh = d.xmat[self._hand].reshape(3, 3)
        rp = d.xmat[self._part].reshape(3, 3)
        return rh.T @ (self._com() - d.xpos[self._hand]), rh.T @ rp

    def _moved(self, ref) -> tuple[float, float]:
        pos, rot = self._relative()
        slip = float(np.linalg.norm(pos - ref[0])) / MM
        c = (float(np.trace(ref[1].T @ rot)) - 1.0) / 2.0
        return slip, math.degrees(math.acos(max(-1.0, min(1.0, c))))

    def _pairs(self) -> np.ndarray:
        d = self.data
        if d.ncon == 0:
            return np.zeros((0, 2), dtype=np.int64)
        geom = np.asarray(d.contact.geom)[: d.ncon]
        dist = np.asarray(d.contact.dist)[: d.ncon]
        geom = geom[dist < 0]
        return self._geom_group[geom]

    def _finger_contact(self, pairs) -> tuple[bool, bool]:
        out = []
        for grp in (2, 3):
            out.append(bool(np.any(((pairs[:, 0] == 1) & (pairs[:, 1] == grp)) | ((pairs[:, 0] == grp) & (pairs[:, 1] == 1)))))
        return out[0], out[1]

    def _table_hit(self, pairs) -> str | None:
        for grp, label in ((2, "finger 1"), (3, "finger 2"), (4, "the palm")):
            if np.any(((pairs[:, 0] == 0) & (pairs[:, 1] == grp)) | ((pairs[:, 0] == grp) & (pairs[:, 1] == 0))):
                return label
        return None
