"""Task-level planning (``gripselect.task``): a command such as ``TRANSFER part FROM
table TO vise FOR deburring S2`` becomes an ordered list of steps with their poses,
commands and collision checks.

    >>> from gripselect import task   # the module is taskplan.py: see docs/design.md
    >>> t = task("cube.flat", "TRANSFER cube FROM table TO vise FOR deburring S2",
    ...          gripper="cdws-gripper", vise="cdws-vise", rest_on="f4")   # doctest: +SKIP
    >>> t.status, t.clamp.candidate, [g.candidate for g in t.grasps]      # doctest: +SKIP
    ('ok', 1, [2, 2])

TRANSFER (the thesis' workstation, §2.1.3): the part is picked from the table,
inserted into the vise, clamped and released; the operation runs; the part is grasped
in the vise, unclamped and put back on the table in a stable pose.  When no single
grasp is valid both at the pick and in the vise, the part is put down in another
stable placement and taken again (:mod:`gripselect.regrasp`): the fewest regrasps
first, then the best total grip score, the clamp chosen first as in the thesis.

GRASP: the best grasp that leaves the operation's faces free (and, for inspection,
visible), with its approach, grasp and lift.

World frame: the table top is z = 0; the part starts at the setup's position; the
vise stands on the table with its frame's origin (the floor, between the jaws) at
``vise_at`` (x, y) mm, its bed on the table; its jaws close along world y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from .collision import VISE_BED_THICKNESS, Scene, approach_boxes, boxes_collide, gripper_boxes, lowest_z, vise_boxes
from .errors import UsageError
from .geometry import compose, invert, pose_dict, transform_points
from .taskspec import TaskSpec, resolve_spec, task_spec
from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = ["task", "TaskPlan", "Step", "Check", "STEP_NAMES", "SCHEMA_ID", "DEFAULT_VISE_AT"]

SCHEMA_ID = "gripselect.task/1"
#: where the vise stands on the table by default (x, y mm of the vise frame's origin)
DEFAULT_VISE_AT = (400.0, 0.0)
#: the step names, in the order they can occur
STEP_NAMES = ("approach", "grasp", "lift", "carry", "insert", "place", "clamp", "release", "retreat", "operation",
              "unclamp", "hold")
#: the vise opens this much wider than the part on each side before the insertion (mm)
INSERT_CLEARANCE = 5.0
#: the insertion and the removal are checked every this many mm of the way (mm)
SWEEP_STEP = 2.0
#: poses checked along each carry between stations
CARRY_SAMPLES = 12
#: clamps tried (best first), each with up to this many of its poses
MAX_CLAMPS = 4
CLAMP_POSES = 2
#: contact gap: bodies that touch by design (pads on the faces, jaws on the faces, the
#: part on the floor) are checked this far apart
GAP = 0.05


@dataclass(frozen=True)
class Check:
    """One collision or task check of a step.

    against : ``table``, ``vise``, ``part`` or ``operation``.
    ok : whether it passes.  message : what was measured.
    clearance_mm : for the table, the lowest point's height above it (mm).
    """

    against: str
    ok: bool
    message: str
    clearance_mm: float | None = None

    def to_dict(self) -> dict:
        out = {"against": self.against, "ok": self.ok, "message": self.message}
        if self.clearance_mm is not None:
            out["clearance_mm"] = round(float(self.clearance_mm), 6)
        return out


@dataclass(frozen=True, eq=False)
class Step:
    """One step of a sequence.

    name : one of :data:`STEP_NAMES`.  where : ``table`` (a placement), ``vise`` or ``above …``.
    grasp : index into :attr:`TaskPlan.grasps` of the grasp in use (None: the gripper is away).
    gripper2world, part2world : (4, 4) mm (gripper2world None when the gripper is away).
    gripper_opening_mm, gripper_force_N : what to command the gripper (force None: open).
    vise_opening_mm, vise_force_N : what to command the vise (force None: open).
    """

    index: int
    name: str
    where: str
    text: str
    grasp: int | None
    gripper2world: np.ndarray | None
    part2world: np.ndarray
    gripper_opening_mm: float | None
    gripper_force_N: float | None
    vise_opening_mm: float | None
    vise_force_N: float | None
    checks: tuple[Check, ...] = ()

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)

    def to_dict(self) -> dict:
        def r(x):
            return None if x is None else round(float(x), 6)

        return {
            "index": self.index, "name": self.name, "where": self.where, "text": self.text, "grasp": self.grasp,
            "gripper2world": None if self.gripper2world is None else pose_dict(self.gripper2world),
            "part2world": pose_dict(self.part2world),
            "gripper_opening_mm": r(self.gripper_opening_mm), "gripper_force_N": r(self.gripper_force_N),
            "vise_opening_mm": r(self.vise_opening_mm), "vise_force_N": r(self.vise_force_N),
            "ok": self.ok, "checks": [c.to_dict() for c in self.checks],
        }


@dataclass(frozen=True, eq=False)
class TaskPlan:
    """The plan of one task.

    status : ``ok`` or ``no_sequence`` (then ``failures`` says why, per step).
    grasps : the grasps used, in order (:class:`gripselect.regrasp.Grasp`), with
        ``grasp_roles`` saying what each does (``pick``, ``regrasp``, ``unload``).
    clamp : the clamp evaluation chosen (TRANSFER), ``clamp_pose`` its pose.
    placements : the table placements the steps use, by label.
    regrasps : how many times the part is put down and taken again on the way in.
    steps : the ordered :class:`Step` list.
    failures : (step, code, message) when there is no sequence.
    """

    spec: TaskSpec
    part: object
    setup: object
    base: object  # the planner's Plan at the start placement (grips, clamps, candidates)
    status: str
    faces: dict
    grasps: tuple = ()
    grasp_roles: tuple = ()
    grasp_where: tuple = ()
    clamp: object = None
    clamp_pose: object = None
    clamp_pose_index: int | None = None
    regrasps: int = 0
    steps: tuple = ()
    failures: tuple = ()
    notes: tuple = ()
    vise2world: np.ndarray | None = None
    placements: dict = field(default_factory=dict)

    @property
    def feasible(self) -> bool:
        return self.status == "ok"


# -- operation checks ---------------------------------------------------------------------------------


#: operation faces are sampled about this far apart (mm), with at most FACE_SAMPLES points
SAMPLE_SPACING_MM = 5.0
FACE_SAMPLES = 400


def _face_samples(part, face_name: str, tol: Tolerances):
    """Points (k, 3) on a face, just off it, and their outward normals (k, 3): a
    barycentric grid on each of its triangles, about SAMPLE_SPACING_MM apart."""
    f = part.face(face_name)
    tris = part.vertices[part.triangles[part.triangle_face == f.index]]
    if len(tris) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    ln = np.linalg.norm(n, axis=1)
    keep = ln > 1e-12
    tris, n = tris[keep], n[keep] / ln[keep, None]
    pts, normals = [], []
    for tri, nn in zip(tris, n):
        edge = max(float(np.linalg.norm(tri[1] - tri[0])), float(np.linalg.norm(tri[2] - tri[0])),
                   float(np.linalg.norm(tri[2] - tri[1])))
        k = int(min(8, max(2, math.ceil(edge / SAMPLE_SPACING_MM))))
        for a in range(k):
            for b in range(k - a):
                u, w = (a + 1 / 3) / k, (b + 1 / 3) / k
                pts.append(tri[0] + u * (tri[1] - tri[0]) + w * (tri[2] - tri[0]))
                normals.append(nn)
    pts, normals = np.asarray(pts), np.asarray(normals)
    if len(pts) > FACE_SAMPLES:
        pick = np.linspace(0, len(pts) - 1, FACE_SAMPLES).round().astype(int)
        pts, normals = pts[pick], normals[pick]
    return pts + normals * tol.linear_mm, normals


def _ray_hits_box(origins: np.ndarray, d: np.ndarray, box, box2frame: np.ndarray) -> np.ndarray:
    """Which rays (origins (k, 3), directions (k, 3), in the frame) meet a box placed by box2frame."""
    inv = invert(box2frame)
    o = transform_points(inv, origins) - np.asarray(box.center)
    dd = d @ inv[:3, :3].T
    h = np.asarray(box.size) / 2
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-h - o) / dd
        t2 = (h - o) / dd
    lo = np.where(np.isnan(t1), -np.inf, np.minimum(t1, t2))
    hi = np.where(np.isnan(t2), np.inf, np.maximum(t1, t2))
    # a ray parallel to a slab: inside it or never
    par = np.abs(dd) < 1e-15
    inside = np.abs(o) <= h
    lo = np.where(par, np.where(inside, -np.inf, np.inf), lo)
    hi = np.where(par, np.where(inside, np.inf, -np.inf), hi)
    tmin = lo.max(axis=1)
    tmax = hi.min(axis=1)
    return (tmax >= np.maximum(tmin, 0.0)) & (tmax > 0)


def _hidden(part, ray, face_name, directions_of, boxes_in_part, tol) -> tuple[int, int, list[str]]:
    """(hidden points, sample points, what hides them) for a face looked at along
    ``directions_of(normals)`` (part frame)."""
    pts, normals = _face_samples(part, face_name, tol)
    if len(pts) == 0:
        return 0, 0, []
    d = directions_of(normals)
    hidden = np.zeros(len(pts), dtype=bool)
    by: list[str] = []
    if ray is not None:
        for i in range(len(pts)):
            free = ray.free_distance(pts[i:i + 1], d[i], start=tol.linear_mm, limit=np.inf)
            if np.isfinite(free[0]):
                hidden[i] = True
        if hidden.any():
            by.append("the part")
    for box, b2p in boxes_in_part:
        hit = _ray_hits_box(pts, d, box, b2p)
        if hit.any():
            hidden |= hit
            by.append(box.name)
    return int(hidden.sum()), len(pts), by


def clamp_operation_failure(spec: TaskSpec, part, faces: dict, cand, cpose, vise, ray, tol) -> tuple[str, str] | None:
    """Why a clamp pose does not serve the operation (machining, inspection), or None.
    The floor and jaws covering the operation's faces are the planner's
    ``jaw_covers_exposed`` and ``exposed_face`` filters (the task's entities are exposed)."""
    op = spec.operation
    if op not in ("machining", "inspection"):
        return None
    names = sorted({f for fs in faces.values() for f in fs}, key=lambda n: part.face(n).index)
    p2v = np.asarray(cpose.part2vise)
    v2p = invert(p2v)
    jaws = [(b, v2p) for b in vise_boxes(vise, cand.width, GAP)]
    up_part = v2p[:3, 2]
    for name in names:
        f = part.face(name)
        if op == "machining":
            if f.kind != "plane":
                return "not_facing_up", f"face {name} is {f.kind}, not planar: it cannot face up for machining"
            up = float((p2v[:3, :3] @ np.asarray(f.normal))[2])
            if up < tol.cos_angular:
                angle = math.degrees(math.acos(max(-1.0, min(1.0, up))))
                return "not_facing_up", f"face {name} faces {angle:.1f}° from up in the vise (standing on {', '.join(cpose.support)})"
            k, n, by = _hidden(part, ray, name, lambda nn: np.tile(up_part, (len(nn), 1)), jaws, tol)
            if k:
                return "not_reachable", f"{k} of {n} points of face {name} have {', '.join(by)} above them"
        else:
            k, n, by = _hidden(part, ray, name, lambda nn: nn, jaws, tol)
            if k:
                return "not_visible", f"{k} of {n} points of face {name} are hidden by {', '.join(by)} in the vise"
    return None


def grip_operation_failure(spec: TaskSpec, part, faces: dict, cand, pose, gripper, ray, tol) -> tuple[str, str] | None:
    """Why a grasp held through the operation (GRASP … FOR op) does not serve it: a pad
    on an operation face, or (inspection) a face hidden by the gripper or the part."""
    names = {f for fs in faces.values() for f in fs}
    on = sorted(set(cand.faces) & names)
    if on:
        return "exposed_face", f"a pad lies on face {', '.join(on)}, which {spec.operation} needs free"
    if spec.operation == "inspection":
        g2p = np.asarray(pose.gripper2part)
        boxes = [(b, g2p) for b in gripper_boxes(gripper, pose.opening + 2 * GAP)]
        for name in sorted(names, key=lambda n: part.face(n).index):
            k, n, by = _hidden(part, ray, name, lambda nn: nn, boxes, tol)
            if k:
                return "not_visible", f"{k} of {n} points of face {name} are hidden by {', '.join(by)}"
    return None


# -- the plan ----------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class _Clamp:
    key: tuple
    rank: int
    evaluation: object
    candidate: object
    pose: object
    index: int


@dataclass(frozen=True, eq=False)
class _Group:
    """One clamp's poses (best first) that serve the operation; ``key`` names it."""

    key: object
    items: tuple


def _pending(p) -> bool:
    """Whether best-first posing left candidates unposed in a plan."""
    return any(e.pending for e in (p.grips or ()) + (p.clamps or ()))


def _translate(m: np.ndarray, dz: float) -> np.ndarray:
    t = np.eye(4)
    t[2, 3] = dz
    return compose(t, m)


def task(
    part,
    command,
    *,
    gripper=None,
    vise=None,
    setup=None,
    rest_on: str | None = None,
    scoring: str = "default",
    units: str | None = None,
    solid: int | None = None,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    grasp_options=None,
    material: str | None = None,
    density: float | None = None,
    limits=None,
    handover_clearance: float | None = None,
    vise_at: Sequence[float] | None = None,
    regrasp: bool = True,
) -> TaskPlan:
    """Plan a task-level command for a part.

    part : a :class:`~gripselect.part.Part` or a path.  command : a task string, a
    :class:`~gripselect.taskspec.TaskSpec` or a task-file path (``.toml``).
    The device, pose and scoring arguments are those of :func:`gripselect.plan`;
    ``rest_on`` defaults to the setup's, else ``auto``.  ``vise_at`` : (x, y) mm of the
    vise on the table (default :data:`DEFAULT_VISE_AT`).  ``regrasp`` : allow putting
    the part down and taking it again (default True).

    Returns a :class:`TaskPlan` (status ``ok`` or ``no_sequence`` with the reasons per
    step).  Bad words, entities or options raise :class:`gripselect.UsageError`.
    """
    from .devices import load_setup
    from .planner import plan as run_plan
    from .poses import GraspOptions

    from .arguments import path_argument, tolerances_argument

    tolerances_argument("tolerances", tolerances)
    spec = task_spec(command)
    source_name = None
    if not hasattr(part, "faces"):
        from .readers import read_part

        path_argument("part", part, "a Part or the path of a part file")
        source_name = str(part)
        part = read_part(part, units=units, solid=solid, tolerances=tolerances, limits=limits)
    else:
        source_name = part.source or None
    faces = resolve_spec(spec, part, source_name)
    if isinstance(setup, (str, Path)):
        setup = load_setup(setup)
    notes: list[str] = []
    rest = rest_on if rest_on is not None else (setup.rest_on if setup is not None else None)
    if rest is None:
        rest = "auto"
        notes.append("no --rest-on given: the part starts in its preferred stable pose (--rest-on auto)")
    if rest == "all":
        raise UsageError("--rest-on all plans one pose at a time; a task starts from one pose: give auto, a face or a direction")
    if vise_at is None:
        vise_at = DEFAULT_VISE_AT
    try:
        vise_at = tuple(float(x) for x in vise_at)
    except (TypeError, ValueError):
        raise UsageError(f"vise_at must be two lengths (x, y) in mm, found {vise_at!r}") from None
    if len(vise_at) != 2 or not all(math.isfinite(x) for x in vise_at):
        raise UsageError(f"vise_at must be two finite lengths (x, y) in mm, found {vise_at!r}")
    if vise is not None and spec.verb == "GRASP":
        notes.append("GRASP uses the gripper only: the vise was not used")
    options = grasp_options or GraspOptions()
    expose = tuple(spec.entities)
    common = dict(setup=setup, scoring=scoring, tolerances=tolerances, grasp_options=options, material=material,
                  density=density, posing="all", handover="geometry", handover_clearance=handover_clearance)
    if spec.verb == "GRASP":
        def grasp_plan(posing):
            return run_plan(part, gripper=gripper if gripper is not None else (setup.gripper if setup else None),
                            vise=None, rest_on=rest, expose=expose, suggest=False,
                            **{**common, "setup": _no_vise(setup), "posing": posing})

        return _grasp_task(spec, part, grasp_plan, faces, tolerances, options, notes)

    def base_plan(posing):
        return run_plan(part, gripper=gripper, vise=vise, rest_on=rest, expose=expose, suggest=False,
                        **{**common, "posing": posing})

    return _transfer_task(spec, part, base_plan, faces, tolerances, options, notes, vise_at, regrasp, common)


def _no_vise(setup):
    if setup is None:
        return None
    import dataclasses

    return dataclasses.replace(setup, vise=None) if setup.gripper is not None else setup


def _load(base):
    from .constraints import part_mass
    from .poses import Load

    return Load(part_mass(base.part, base.setup.density), base.setup.acceleration,
                None if base.placement is None else base.placement.up)


def _grasps_of(p, label: str):
    """The practical grasps of a plan, best first: (Grasp, …)."""
    from .regrasp import Grasp
    from .select import rank

    out = []
    if p.grips is None:
        return out
    for ev in rank(p.grips, p.grip_scores):
        for pose in ev.poses:
            out.append(Grasp(ev.candidate, pose, float(p.grip_scores[ev.candidate].value), label))
    return out


def _failure_summary(evals) -> str:
    counts: dict[str, int] = {}
    for e in evals:
        for code in e.codes:
            counts[code] = counts.get(code, 0) + 1
    return ", ".join(f"{n}× {c}" for c, n in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))) or "no candidates"


def _grasp_task(spec, part, base_plan, faces, tol, options, notes) -> TaskPlan:
    from .raycast import ray_caster

    base = base_plan("auto")
    g = base.setup.gripper
    if g is None:
        raise UsageError("GRASP needs a gripper (--gripper, or a setup that names one)")
    ray = ray_caster(part) if spec.operation == "inspection" else None

    def first_serving(p):
        refused: list[str] = []
        for gr in _grasps_of(p, p.placement.rest):
            cand = p.candidate(gr.candidate)
            why = grip_operation_failure(spec, part, faces, cand, gr.pose, g, ray, tol) if spec.operation else None
            if why is None:
                return gr, refused
            refused.append(f"grip #{gr.candidate}: {why[0]}: {why[1]}")
        return None, refused

    chosen, refused = first_serving(base)
    if chosen is None and _pending(base):
        base = base_plan("all")  # the best-first grips all fail: pose every one
        chosen, refused = first_serving(base)
    label = _label(base.placement)
    if chosen is None:
        failures = []
        if not any(ev.practical for ev in base.grips):
            failures.append(("grasp", "no_grip", f"no practical grip at the pick, resting on {label} "
                                                 f"({_failure_summary(base.grips)})"))
        else:
            uniq = list(dict.fromkeys(refused))
            failures.append(("grasp", "operation", "every practical grip fails the operation's needs: "
                                                   + "; ".join(uniq[:6])))
        return TaskPlan(spec=spec, part=part, setup=base.setup, base=base, status="no_sequence", faces=faces,
                        failures=tuple(failures), notes=tuple(notes) + base.notes,
                        placements={label: base.placement})
    builder = _Steps(part, base, None, None, tol, options, Scene(part))
    builder.pick(0, chosen, base.placement, label)
    builder.hold(0, chosen, base.placement, spec, faces)
    return TaskPlan(spec=spec, part=part, setup=base.setup, base=base, status="ok", faces=faces, grasps=(chosen,),
                    grasp_roles=("pick",), grasp_where=((label, "air"),), steps=tuple(builder.steps),
                    notes=tuple(notes) + base.notes, placements={label: base.placement})


def _label(placement) -> str:
    return "+".join(placement.faces) if placement.faces else placement.rest


def _transfer_task(spec, part, base_plan, faces, tol, options, notes, vise_at, allow_regrasp, common) -> TaskPlan:
    from .handover import conflict
    from .planner import plan as run_plan
    from .poses import Floor, grasp_poses
    from .raycast import ray_caster
    from .regrasp import MAX_PLACEMENTS, MAX_REGRASPS, Graph, Grasp, Node, valid_at
    from .select import rank
    from .world import stable_poses

    base = base_plan("auto")
    if base.setup.gripper is None or base.setup.vise is None:
        raise UsageError("TRANSFER … TO vise needs a gripper and a vise (--gripper, --vise, or a setup that names them)")
    g, v = base.setup.gripper, base.setup.vise
    clearance = base.setup.handover_clearance
    by_id = {c.id: c for c in base.candidates}
    scene = Scene(part)
    ray = ray_caster(part)
    load = _load(base)
    failures: list[tuple[str, str, str]] = []

    from .regrasp import Leg

    chosen = None  # (clamp pose, legs, regrasps)
    label0 = _label(base.placement)
    sel = base.selection
    if sel.status == "ok" and sel.grip_pose is not None and sel.clamp_pose is not None:
        # the planner's own selection (the same search as below, done best first) is the
        # one-grasp sequence when its clamp pose serves the operation
        ev = base.clamps[sel.clamp - 1]
        cp = ev.poses[sel.clamp_pose]
        if clamp_operation_failure(spec, part, faces, by_id[sel.clamp], cp, v, ray, tol) is None:
            item = _Clamp((sel.clamp, sel.clamp_pose), 0, ev, by_id[sel.clamp], cp, sel.clamp_pose)
            pose = base.grips[sel.grip - 1].poses[sel.grip_pose]
            chosen = (item, [Leg(0, None, Grasp(sel.grip, pose, float(base.grip_scores[sel.grip].value), label0))], 0)
    if chosen is None and _pending(base):
        base = base_plan("all")  # search them all: every candidate posed
    # the clamps, best first, with the operation's own checks on each pose; one group of
    # poses per clamp, as the selector tries them (clamp first, then the best grip)
    groups: list[_Group] = []
    op_refused: list[str] = []
    for rank_c, ev in enumerate(rank(base.clamps, base.clamp_scores)):
        cand = by_id[ev.candidate]
        items = []
        for j, cp in enumerate(ev.poses):
            why = clamp_operation_failure(spec, part, faces, cand, cp, v, ray, tol)
            if why is not None:
                op_refused.append(f"clamp #{ev.candidate} standing on {', '.join(cp.support)}: {why[0]}: {why[1]}")
                continue
            items.append(_Clamp((ev.candidate, j), rank_c, ev, cand, cp, j))
        if items:
            groups.append(_Group(ev.candidate, tuple(items)))
        if len(groups) >= MAX_CLAMPS:
            break
    clamps = [c for grp in groups for c in grp.items]
    if chosen is not None and chosen[0].key not in {c.key for c in clamps}:
        clamps.append(chosen[0])
    if not any(ev.practical for ev in base.grips):
        failures.append(("grasp", "no_grip", f"no practical grip at the pick, resting on {label0} "
                                             f"({_failure_summary(base.grips)})"))
    if not clamps:
        if not any(ev.practical for ev in base.clamps):
            failures.append(("clamp", "no_clamp", f"no practical clamp ({_failure_summary(base.clamps)})"))
        else:
            failures.append(("clamp", "operation", "no clamp pose serves " + spec.operation + ": "
                             + "; ".join(list(dict.fromkeys(op_refused))[:6])))
    if failures and chosen is None:
        return TaskPlan(spec=spec, part=part, setup=base.setup, base=base, status="no_sequence", faces=faces,
                        failures=tuple(failures), notes=tuple(notes) + base.notes, placements={label0: base.placement})
    failures = []

    # the nodes: the start, then (lazily) the other stable placements
    nodes = [Node(0, label0, base.placement, base.placement.probability, base)]
    repose_cache: dict = {}

    def grasps_at(i: int):
        return _grasps_of(nodes[i].plan, nodes[i].label)

    def valid(gr, node):
        return valid_at(part, by_id[gr.candidate], gr.pose, node.placement, g, options, tol, load)

    def reposed(node, cid, clamp):
        key = (node.index, cid, clamp.key)
        if key not in repose_cache:
            cand = by_id[cid]
            c2v = compose(clamp.pose.part2vise, np.asarray(cand.contact2part))
            lift = max(options.table_clearance, clearance - g.tip_margin)
            floor = Floor("vise jaws", c2v, v.grip_band + lift, g.retreat)
            found, _ = grasp_poses(part, cand, g, node.placement, scene, ray, options, tol, load, floors=(floor,))
            score = float(node.plan.grip_scores[cid].value)
            repose_cache[key] = [Grasp(cid, p, score, f"{node.label}, re-posed for the vise") for p in found]
        return repose_cache[key]

    def handover(node, group):
        """The best grasp at this node that hands over into one of the group's clamp
        poses, as the selector finds it: grips in rank order; for each, its table poses
        against every clamp pose, then re-posed against the jaw tops of the best two."""
        first = None
        order: dict[int, list] = {}
        for gr in grasps_at(node.index):
            order.setdefault(gr.candidate, []).append(gr)
        for cid, grs in order.items():
            for clamp in group.items:
                for gr in grs:
                    why = conflict(by_id[cid], gr.pose, clamp.candidate, clamp.pose, g, v, clearance)
                    if why is None:
                        return (gr, clamp), None
                    first = first or (gr, why)
            for clamp in group.items[:CLAMP_POSES]:
                for rg in reposed(node, cid, clamp):
                    why = conflict(by_id[cid], rg.pose, clamp.candidate, clamp.pose, g, v, clearance)
                    if why is None:
                        return (rg, clamp), None
                    first = first or (rg, why)
        return None, first

    graph = Graph(part, nodes, grasps_at, valid, handover)

    if chosen is None:
        for group in groups:
            res = graph.goal_edge(0, group)
            if res is not None:
                chosen = (res[1], [Leg(0, None, res[0])], 0)
                break
    if chosen is None and allow_regrasp:
        start_down = np.asarray(base.placement.down)
        for sp in stable_poses(part, tol)[:MAX_PLACEMENTS]:
            if float(np.asarray(sp.down) @ start_down) > tol.cos_angular:
                continue
            # posing auto: every grip on small parts, the best first on big ones
            p = run_plan(part, gripper=g, vise=None, rest_on="all", stable=sp, expose=(), suggest=False,
                         **{**common, "setup": _no_vise(base.setup), "posing": "auto"})
            nodes.append(Node(len(nodes), sp.label, p.placement, sp.probability, p))
        dist = graph.distances(MAX_REGRASPS)
        for n_re in range(1, MAX_REGRASPS + 1):
            at = [i for i, d in dist.items() if d[0] == n_re]
            for group in groups:
                best = None
                for i in at:
                    res = graph.goal_edge(i, group)
                    if res is None:
                        continue
                    total = dist[i][1] + res[0].score
                    if best is None or total > best[0] + 1e-12:
                        best = (total, dist[i][2] + [Leg(i, None, res[0])], res[1])
                if best is not None:
                    chosen = (best[2], best[1], n_re)
                    break
            if chosen is not None:
                break
    if chosen is None:
        failures.extend(_explain(graph, nodes, groups, part, v, allow_regrasp, g, options))
        return TaskPlan(spec=spec, part=part, setup=base.setup, base=base, status="no_sequence", faces=faces,
                        failures=tuple(failures), notes=tuple(notes) + base.notes,
                        placements={n.label: n.placement for n in nodes})
    clamp, legs, n_re = chosen
    # the way back: a grasp in the vise that puts the part down at the start placement,
    # else the reverse of the last leg (valid by construction)
    back_node = 0
    out = graph.goal_edge(0, _Group(("out", clamp.key), (clamp,)))
    exit_grasp = None if out is None else out[0]
    if exit_grasp is None:
        back_node = legs[-1].start
        exit_grasp = legs[-1].grasp
        notes.append(f"after the operation the part goes back resting on {nodes[back_node].label}, not on "
                     f"{nodes[0].label}: no grasp that takes it out of the vise can set it down that way")
    vise2world = np.eye(4)
    vise2world[:3, 3] = [vise_at[0], vise_at[1], VISE_BED_THICKNESS + v.floor_height]
    builder = _Steps(part, base, v, vise2world, tol, options, scene, clamp=clamp)
    grasps, roles, where = [], [], []
    for k, leg in enumerate(legs):
        gi = len(grasps)
        grasps.append(leg.grasp)
        roles.append("pick" if k == 0 else "regrasp")
        start = nodes[leg.start]
        builder.pick(gi, leg.grasp, start.placement, start.label)
        if leg.end is None:
            where.append((start.label, "vise"))
            builder.insert(gi, leg.grasp)
        else:
            end = nodes[leg.end]
            where.append((start.label, end.label))
            builder.place(gi, leg.grasp, end.placement, end.label)
    builder.operation(spec, faces)
    gi = len(grasps)
    grasps.append(exit_grasp)
    roles.append("unload")
    where.append(("vise", nodes[back_node].label))
    builder.unload(gi, exit_grasp, nodes[back_node].placement, nodes[back_node].label)
    if n_re:
        mid = ", ".join(nodes[leg.end].label for leg in legs if leg.end is not None)
        notes.append(f"no single grasp picks the part resting on {label0} and hands it over into clamp "
                     f"#{clamp.evaluation.candidate}: it is put down resting on {mid} and taken again "
                     f"({n_re} regrasp{'s' if n_re > 1 else ''})")
    steps = tuple(builder.steps)
    status = "ok" if all(s.ok for s in steps) else "no_sequence"
    if status != "ok":
        failures.extend((s.name, "collision", "; ".join(c.message for c in s.checks if not c.ok)) for s in steps if not s.ok)
    return TaskPlan(spec=spec, part=part, setup=base.setup, base=base, status=status, faces=faces, grasps=tuple(grasps),
                    grasp_roles=tuple(roles), grasp_where=tuple(where), clamp=clamp.evaluation, clamp_pose=clamp.pose,
                    clamp_pose_index=clamp.index, regrasps=n_re, steps=steps, failures=tuple(failures),
                    notes=tuple(notes) + base.notes, vise2world=vise2world,
                    placements={n.label: n.placement for n in nodes})


def _explain(graph, nodes, groups, part, vise, allow_regrasp, gripper, options) -> list[tuple[str, str, str]]:
    """Why no sequence exists, per step, in measured terms."""
    out = []
    for clamp in groups[:MAX_CLAMPS]:
        cp = clamp.items[0].pose
        top = float(transform_points(cp.part2vise, part.vertices)[:, 2].max())
        free = max(0.0, top - vise.grip_band)
        whys = []
        for n in nodes:
            w = graph.goal_why.get((n.index, clamp.key))
            if w is not None:
                whys.append(f"from {n.label}: grip #{w[0].candidate}: {w[1].message}")
            elif (n.index, clamp.key) in graph._goal and not graph.grasps_at(n.index):
                whys.append(f"from {n.label}: no practical grip there")
        detail = "; ".join(whys[:4]) or "no practical grip reaches it"
        need = options.table_clearance + gripper.tip_margin + gripper.min_contact_width
        out.append(("insert", "no_handover",
                    f"clamp #{clamp.key} standing on {', '.join(cp.support)} leaves {free:.1f} mm of the "
                    f"part above the jaws, and a grasp above them needs at least {need:.1f} mm "
                    f"({options.table_clearance:g} mm clearance + {gripper.tip_margin:g} mm fingertip margin + "
                    f"{gripper.min_contact_width:g} mm of contact); no grasp hands the part over into it ({detail})"))
    if allow_regrasp and len(nodes) > 1:
        linked = []
        for k in range(1, len(nodes)):
            w = graph.table_why.get((0, k))
            if w is None and graph._table.get((0, k)) is not None:
                linked.append(nodes[k].label)
        if linked:
            out.append(("regrasp", "no_handover", f"the part can be put down resting on {', '.join(linked)}, but no "
                                                  "grasp from there hands it over into the vise either"))
        else:
            reasons = []
            for k in range(1, len(nodes)):
                w = graph.table_why.get((0, k))
                if w is not None:
                    reasons.append(f"{nodes[k].label}: grip #{w[0].candidate}: {w[2][0]}: {w[2][1]}")
            out.append(("regrasp", "no_regrasp", f"no grasp sets the part down in another of its {len(nodes) - 1} stable "
                                                 f"placements" + (" (" + "; ".join(reasons[:4]) + ")" if reasons else "")))
    elif not allow_regrasp:
        out.append(("regrasp", "no_regrasp", "regrasping was not allowed (--no-regrasp)"))
    return out


class _Steps:
    """Builds the steps with their poses, commands and collision checks."""

    def __init__(self, part, base, vise, vise2world, tol, options, scene, clamp=None):
        self.part = part
        self.base = base
        self.g = base.setup.gripper
        self.v = vise
        self.vise2world = vise2world
        self.tol = tol
        self.options = options
        self.scene = scene
        self.clamp = clamp
        self.steps: list[Step] = []
        self.lift = max(self.g.retreat, 30.0)
        # carries run with the part's lowest point this high: above the jaw tops by the
        # lift, so that the way between the table and the vise is free
        self.carry_z = self.lift
        if vise is not None:
            self.carry_z = float(np.asarray(vise2world)[2, 3]) + vise.grip_band + self.lift
        if clamp is not None:
            self.width = clamp.candidate.width
            self.part2world_vise = compose(vise2world, np.asarray(clamp.pose.part2vise))
            self.vise_open = min(vise.max_opening, self.width + 2 * INSERT_CLEARANCE)

    # -- checks --
    def _table(self, boxes, g2w) -> Check:
        low = min(lowest_z(b, g2w) for b in boxes)
        need = self.options.table_clearance
        ok = low >= need - 1e-6
        return Check("table", ok, f"the gripper's lowest point is {low:.1f} mm above the table"
                                  + ("" if ok else f" (minimum {need:g} mm)"), clearance_mm=low)

    def _part_table(self, p2w, resting: bool) -> Check:
        low = float(transform_points(p2w, self.part.vertices)[:, 2].min())
        if resting:
            ok = abs(low) <= 1e-3
            return Check("table", ok, "the part rests on the table" if ok else f"the part's lowest point is {low:.3f} mm "
                                                                              "above the table, not on it",
                         clearance_mm=low)
        ok = low > 0
        return Check("table", ok, f"the part is {low:.1f} mm above the table" if ok else
                     f"the part goes {-low:.1f} mm into the table", clearance_mm=low)

    def _vise(self, boxes, frame2world, opening, what="the gripper") -> Check:
        if self.v is None:
            return None
        hits = boxes_collide(boxes, frame2world, vise_boxes(self.v, opening), self.vise2world)
        if hits:
            a, b = hits[0]
            return Check("vise", False, f"{what}'s {a.replace('-approach', '')} hits the vise's {b}")
        return Check("vise", True, f"{what} clears the vise")

    def _part_vise(self, p2w, opening, lift_gap=GAP) -> Check:
        # the part on the floor touches it: checked GAP above; the jaws GAP open
        v2p = compose(invert(_translate(p2w, lift_gap)), self.vise2world)
        hit = self.scene.hits(vise_boxes(self.v, opening, GAP if opening <= self.width + 1e-9 else 0.0), v2p)
        if hit:
            return Check("vise", False, f"the part hits the vise's {', '.join(hit)}")
        return Check("vise", True, "the part clears the vise's jaws, floor and bed")

    def _part(self, boxes, g2p, what="the gripper") -> Check:
        hit = self.scene.hits(boxes, g2p)
        if hit:
            return Check("part", False, f"{what}'s {', '.join(h.replace('-approach', ' (approach)') for h in hit)} "
                                        "hit the part")
        return Check("part", True, f"{what} touches the part only with its pads")

    def _path(self, p_from, p_to, g2p, boxes, vopen, samples: int = CARRY_SAMPLES) -> list[Check]:
        """The part (and the gripper holding it) carried from one pose to another: the
        part's centre of mass on a straight line, its orientation turning evenly
        (slerp); the worst clearances over ``samples`` poses along the way."""
        from scipy.spatial.transform import Rotation, Slerp

        a, b = np.asarray(p_from, dtype=float), np.asarray(p_to, dtype=float)
        c = np.asarray(self.part.centroid, dtype=float)
        ca, cb = a[:3, :3] @ c + a[:3, 3], b[:3, :3] @ c + b[:3, 3]
        slerp = Slerp([0.0, 1.0], Rotation.from_matrix([a[:3, :3], b[:3, :3]]))
        low_part = low_grip = math.inf
        hit_part = hit_grip = None
        for s in np.linspace(0.0, 1.0, samples):
            m = np.eye(4)
            m[:3, :3] = slerp([s]).as_matrix()[0]
            m[:3, 3] = (1 - s) * ca + s * cb - m[:3, :3] @ c
            low_part = min(low_part, float(transform_points(m, self.part.vertices)[:, 2].min()))
            g2w = compose(m, g2p)
            low_grip = min(low_grip, min(lowest_z(bx, g2w) for bx in boxes))
            if self.v is not None:
                if hit_part is None and not self._part_vise(m, vopen, 0.0).ok:
                    hit_part = f"{s * 100:.0f} % of the way: " + self._part_vise(m, vopen, 0.0).message
                if hit_grip is None:
                    cg = self._vise(boxes, g2w, vopen)
                    if not cg.ok:
                        hit_grip = f"{s * 100:.0f} % of the way: {cg.message}"
        need = self.options.table_clearance
        out = [Check("table", low_part > 0 and low_grip >= need - 1e-6,
                     f"along the carry ({samples} poses) the part stays {low_part:.1f} mm and the gripper {low_grip:.1f} mm "
                     "above the table", clearance_mm=min(low_part, low_grip))]
        if self.v is not None:
            out.append(Check("vise", hit_part is None and hit_grip is None,
                             hit_part or hit_grip or f"along the carry ({samples} poses) the part and the gripper clear "
                                                     "the open vise"))
        return out

    def _add(self, name, where, text, gi, g2w, p2w, gop, gf, vop, vf, checks):
        checks = [c for c in checks if c is not None]
        if g2w is not None:
            # every step with the gripper in the cell is checked against the table, the
            # part and the vise: the checks a step did not make itself are made here, on
            # the gripper at this pose and opening (closed on the part: GAP open)
            have = {c.against for c in checks}
            boxes = gripper_boxes(self.g, gop + 2 * GAP if gf is not None else gop)
            if "table" not in have:
                checks.append(self._table(boxes, g2w))
            if "part" not in have:
                checks.append(self._part(boxes, compose(invert(np.asarray(p2w)), np.asarray(g2w))))
            if "vise" not in have and self.v is not None:
                checks.append(self._vise(boxes, g2w, vop if vop is not None else self.vise_open))
        self.steps.append(Step(len(self.steps) + 1, name, where, text, gi, None if g2w is None else np.asarray(g2w),
                               np.asarray(p2w), gop, gf, vop, vf, tuple(c for c in checks if c is not None)))

    def _vise_cmd(self, state):
        if self.v is None:
            return None, None
        if state == "closed":
            return self.width, self.v.clamp_force
        return self.vise_open, None

    # -- sequences --
    def pick(self, gi, gr, placement, label, vise_state="open"):
        g, pose = self.g, gr.pose
        p2w = np.asarray(placement.part2world)
        g2p = np.asarray(pose.gripper2part)
        g2w = compose(p2w, g2p)
        pre2w = compose(p2w, np.asarray(pose.pregrasp2part))
        force = float(pose.details.get("grip_force_N", g.grip_force))
        vop, vf = self._vise_cmd(vise_state)
        vopen = self.vise_open if self.v is not None else None
        ab = approach_boxes(g, pose.pre_opening, g.approach)
        self._add("approach", f"table ({label})", f"open to {pose.pre_opening:.1f} mm and approach grip "
                  f"#{gr.candidate} from {g.approach:g} mm back", gi, pre2w, p2w, pose.pre_opening, None, vop, vf,
                  [self._table(ab, g2w), self._part(ab, g2p), self._vise(ab, g2w, vopen) if vopen else None])
        closed = gripper_boxes(g, pose.opening + 2 * GAP)
        self._add("grasp", f"table ({label})", f"close to {pose.opening:.1f} mm with {force:.1f} N per pad", gi, g2w,
                  p2w, pose.opening, force, vop, vf,
                  [self._table(closed, g2w), self._part(closed, g2p), self._part_table(p2w, True),
                   self._vise(closed, g2w, vopen) if vopen else None])
        dz = self.carry_z - float(transform_points(p2w, self.part.vertices)[:, 2].min())
        up_p2w, up_g2w = _translate(p2w, dz), _translate(g2w, dz)
        self._add("lift", "above the table", f"lift the part {dz:.1f} mm", gi, up_g2w, up_p2w, pose.opening, force,
                  vop, vf, [self._table(closed, up_g2w), self._part_table(up_p2w, False),
                            self._vise(closed, up_g2w, vopen) if vopen else None])

    def place(self, gi, gr, placement, label):
        """Carry to a table placement, set the part down, release, retreat."""
        g, pose = self.g, gr.pose
        p2w = np.asarray(placement.part2world)
        g2p = np.asarray(pose.gripper2part)
        g2w = compose(p2w, g2p)
        force = float(pose.details.get("grip_force_N", g.grip_force))
        closed = gripper_boxes(g, pose.opening + 2 * GAP)
        dz = self.carry_z - float(transform_points(p2w, self.part.vertices)[:, 2].min())
        up_p2w, up_g2w = _translate(p2w, dz), _translate(g2w, dz)
        vopen = self.vise_open if self.v is not None else None
        path = self._path(self.steps[-1].part2world, up_p2w, g2p, closed, vopen)
        self._add("carry", "above the table", f"turn the part to rest on {label}", gi, up_g2w, up_p2w, pose.opening,
                  force, vopen, None, path)
        self._add("place", f"table ({label})", f"lower the part {dz:.1f} mm and set it down resting on {label}", gi, g2w,
                  p2w, pose.opening,
                  force, vopen, None, [self._table(closed, g2w), self._part(closed, g2p), self._part_table(p2w, True)])
        self._release_retreat(gi, pose, g2w, p2w, g2p, f"table ({label})", vopen, None)

    def _release_retreat(self, gi, pose, g2w, p2w, g2p, where, vop, vf):
        g = self.g
        opened = gripper_boxes(g, pose.pre_opening)
        self._add("release", where, f"open to {pose.pre_opening:.1f} mm", gi, g2w, p2w, pose.pre_opening, None, vop, vf,
                  [self._table(opened, g2w), self._part(opened, g2p),
                   self._vise(opened, g2w, vop) if self.v is not None else None])
        back = np.eye(4)
        back[2, 3] = -g.retreat
        ret2w = compose(g2w, back)
        swept = approach_boxes(g, pose.pre_opening, g.retreat)
        self._add("retreat", where, f"move {g.retreat:g} mm back along the approach", None, ret2w, p2w, pose.pre_opening,
                  None, vop, vf, [self._table(swept, g2w), self._part(swept, g2p),
                                  self._vise(swept, g2w, vop) if self.v is not None else None])

    def _sweep(self, g2w_at, p2w_at, heights, opening, closed):
        """The worst checks over the vertical way into (or out of) the open vise."""
        bad_part = bad_grip = None
        for dz in heights:
            cp = self._part_vise(p2w_at(dz), opening)
            if not cp.ok and bad_part is None:
                bad_part = Check("vise", False, f"{dz:.1f} mm above its place: {cp.message}")
            cg = self._vise(closed, g2w_at(dz), opening)
            if not cg.ok and bad_grip is None:
                bad_grip = Check("vise", False, f"{dz:.1f} mm above its place: {cg.message}")
        n = len(heights)
        return [bad_part or Check("vise", True, f"the part clears the open jaws all the way ({n} positions, every "
                                                f"{SWEEP_STEP:g} mm)"),
                bad_grip or Check("vise", True, f"the gripper clears the open jaws all the way ({n} positions)")]

    def insert(self, gi, gr):
        from .handover import conflict

        g, v, pose = self.g, self.v, gr.pose
        g2p = np.asarray(pose.gripper2part)
        p2w = self.part2world_vise
        g2w = compose(p2w, g2p)
        force = float(pose.details.get("grip_force_N", g.grip_force))
        closed = gripper_boxes(g, pose.opening + 2 * GAP)
        rise = v.grip_band + self.lift
        up_p2w, up_g2w = _translate(p2w, rise), _translate(g2w, rise)
        path = self._path(self.steps[-1].part2world, up_p2w, g2p, closed, self.vise_open)
        self._add("carry", "above the vise", f"carry the part over the vise, open to {self.vise_open:.1f} mm", gi,
                  up_g2w, up_p2w, pose.opening, force, self.vise_open, None, path)
        heights = list(np.arange(rise, 0.0, -SWEEP_STEP)) + [0.0]
        sweep = self._sweep(lambda dz: _translate(g2w, dz), lambda dz: _translate(p2w, dz), heights, self.vise_open,
                            closed)
        cp = self.clamp.pose
        self._add("insert", "vise", f"lower the part {rise:.1f} mm onto the vise floor, standing on "
                  f"{', '.join(cp.support)}", gi, g2w, p2w, pose.opening, force, self.vise_open, None,
                  sweep + [self._part_vise(p2w, self.vise_open)])
        why = conflict(self.base.candidate(gr.candidate), pose, self.clamp.candidate, cp, g, v,
                       self.base.setup.handover_clearance)
        hand = Check("vise", why is None, "the pads stay clear of the jaws' patches and the gripper of the vise at close, "
                                          "release and retreat" if why is None else why.message)
        self._add("clamp", "vise", f"close the vise to {self.width:.1f} mm with {v.clamp_force:g} N (clamp "
                  f"#{self.clamp.evaluation.candidate}, {cp.depth:.1f} mm deep)", gi, g2w, p2w, pose.opening, force,
                  self.width, v.clamp_force, [self._part_vise(p2w, self.width), hand, self._table(closed, g2w)])
        self._release_retreat(gi, pose, g2w, p2w, g2p, "vise", self.width, v.clamp_force)

    def operation(self, spec, faces):
        p2w = self.part2world_vise
        names = sorted({f for fs in faces.values() for f in fs}, key=lambda n: self.part.face(n).index)
        cp = self.clamp.pose
        covered = _covered(self.part, self.clamp.candidate, cp, names, self.v, self.tol)
        text = (f"{spec.operation} {' '.join(spec.entities)} (faces {', '.join(names)})" if spec.operation
                else "the part waits clamped in the vise")
        checks = [Check("operation", not covered, "the jaws and the floor leave " + (", ".join(names) or "the part")
                        + " free" if not covered else "the jaws or the floor cover " + ", ".join(covered)),
                  self._part_vise(p2w, self.width)]
        self._add("operation", "vise", text, None, None, p2w, None, None, self.width, self.v.clamp_force, checks)

    def unload(self, gi, gr, placement, label):
        g, v, pose = self.g, self.v, gr.pose
        g2p = np.asarray(pose.gripper2part)
        p2w = self.part2world_vise
        g2w = compose(p2w, g2p)
        pre2w = compose(p2w, np.asarray(pose.pregrasp2part))
        force = float(pose.details.get("grip_force_N", g.grip_force))
        back = np.eye(4)
        back[2, 3] = -g.retreat
        swept = approach_boxes(g, pose.pre_opening, g.retreat)
        self._add("approach", "vise", f"open to {pose.pre_opening:.1f} mm and approach grip #{gr.candidate} in the vise",
                  gi, compose(g2w, back), p2w, pose.pre_opening, None, self.width, v.clamp_force,
                  [self._table(swept, g2w), self._part(swept, g2p), self._vise(swept, g2w, self.width)])
        closed = gripper_boxes(g, pose.opening + 2 * GAP)
        self._add("grasp", "vise", f"close to {pose.opening:.1f} mm with {force:.1f} N per pad", gi, g2w, p2w,
                  pose.opening, force, self.width, v.clamp_force,
                  [self._part(closed, g2p), self._vise(closed, g2w, self.width), self._table(closed, g2w)])
        self._add("unclamp", "vise", f"open the vise to {self.vise_open:.1f} mm", gi, g2w, p2w, pose.opening, force,
                  self.vise_open, None, [self._part_vise(p2w, self.vise_open), self._vise(closed, g2w, self.vise_open)])
        rise = v.grip_band + self.lift
        heights = [0.0] + list(np.arange(SWEEP_STEP, rise, SWEEP_STEP)) + [rise]
        sweep = self._sweep(lambda dz: _translate(g2w, dz), lambda dz: _translate(p2w, dz), heights, self.vise_open,
                            closed)
        up_p2w, up_g2w = _translate(p2w, rise), _translate(g2w, rise)
        self._add("lift", "above the vise", f"lift the part {rise:.1f} mm out of the vise", gi, up_g2w, up_p2w,
                  pose.opening, force, self.vise_open, None, sweep + [self._table(closed, up_g2w)])
        self.place_back(gi, gr, placement, label)

    def place_back(self, gi, gr, placement, label):
        self.place(gi, gr, placement, label)
        self.steps[-4] = _renamed(self.steps[-4], f"carry the part back to the table, to rest on {label}")

    def hold(self, gi, gr, placement, spec, faces):
        """GRASP: the part held up in the gripper for the operation."""
        pose = gr.pose
        p2w = _translate(np.asarray(placement.part2world), self.lift)
        g2w = compose(p2w, np.asarray(pose.gripper2part))
        force = float(pose.details.get("grip_force_N", self.g.grip_force))
        names = sorted({f for fs in faces.values() for f in fs}, key=lambda n: self.part.face(n).index)
        on = sorted(set(self.base.candidate(gr.candidate).faces) & set(names))
        text = (f"hold the part for {spec.operation} {' '.join(spec.entities)} (faces {', '.join(names)})"
                if spec.operation else "hold the part")
        checks = [Check("operation", not on, ("the pads and fingers leave " + (", ".join(names) or "the part") + " free")
                        if not on else "a pad covers " + ", ".join(on))]
        self._add("hold", "above the table", text, gi, g2w, p2w, pose.opening, force, None, None, checks)


def _renamed(step: Step, text: str) -> Step:
    import dataclasses

    return dataclasses.replace(step, text=text)


def _covered(part, cand, cpose, names, vise, tol) -> list[str]:
    """The operation faces the clamp's jaw patches or the floor touch."""
    out = []
    support = set(cpose.support)
    jaw_faces = set(cand.faces)
    for n in names:
        if n in support or n in jaw_faces:
            out.append(n)
    return out
