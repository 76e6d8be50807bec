"""Task outputs: JSON (schema ``gripselect.task/1``, ``schema/task-1.json``), the
terminal step table, and MoveIt-shaped grasps per grasping step."""

from __future__ import annotations

import json

import numpy as np
from rich import box
from rich.console import Console
from rich.table import Table
from rich.text import Text

from .. import __version__
from ..geometry import invert, pose_dict
from .jsonout import part_to_dict

__all__ = ["task_to_dict", "task_table", "stage_table", "print_task", "task_moveit", "TASK_SCHEMA", "validate_task"]

TASK_SCHEMA = "gripselect.task/1"
_WORLD_KEYS = ("gripper2world", "pregrasp2world", "approach_world")


def _grasp_dict(t, i, gr) -> dict:
    cand = t.base.candidate(gr.candidate)
    pose = {k: v for k, v in gr.pose.to_dict().items() if k not in _WORLD_KEYS}
    start, end = t.grasp_where[i]
    return {"index": i, "role": t.grasp_roles[i], "candidate": gr.candidate, "faces": list(cand.faces),
            "from": start, "to": end, "score": round(float(gr.score), 6), "posed": gr.origin, "pose": pose}


def task_to_dict(t) -> dict:
    """The task plan as a JSON-ready dict (schema gripselect.task/1)."""
    g, v = t.setup.gripper, t.setup.vise
    spec = t.spec.to_dict()
    spec["faces"] = {e: list(fs) for e, fs in t.faces.items()}
    start = t.base.placement
    setup = {
        "gripper": g.name if g is not None else None,
        "vise": v.name if (v is not None and t.spec.verb == "TRANSFER") else None,
        "gripper_file": g.path if g is not None else None,
        "vise_file": v.path if (v is not None and t.spec.verb == "TRANSFER") else None,
        "rest_on": "+".join(start.faces) if start.faces else start.rest,
        "part2world": pose_dict(start.part2world),
        "scoring": t.base.scoring,
        "density_kg_m3": round(float(t.setup.density), 6),
        "handover_clearance_mm": None if t.setup.handover_clearance is None else round(float(t.setup.handover_clearance), 6),
        "vise2world": None if t.vise2world is None else pose_dict(t.vise2world),
    }
    clamp = None
    if t.clamp is not None:
        cand = t.base.candidate(t.clamp.candidate)
        clamp = {"candidate": t.clamp.candidate, "faces": list(cand.faces), "pose_index": t.clamp_pose_index,
                 "score": round(float(t.base.clamp_scores[t.clamp.candidate].value), 6), "pose": t.clamp_pose.to_dict()}
    return {
        "schema": TASK_SCHEMA,
        "gripselect_version": __version__,
        "task": spec,
        "part": part_to_dict(t.part),
        "setup": setup,
        "status": t.status,
        "regrasps": t.regrasps,
        "clamp": clamp,
        "grasps": [_grasp_dict(t, i, gr) for i, gr in enumerate(t.grasps)],
        "placements": [{"label": k, "part2world": pose_dict(p.part2world)} for k, p in t.placements.items()],
        "steps": [s.to_dict() for s in t.steps],
        "failures": [{"step": s, "code": c, "message": m} for s, c, m in t.failures],
        "notes": list(t.notes),
    }


def validate_task(doc: dict) -> None:
    """Raise jsonschema.ValidationError if ``doc`` does not follow schema/task-1.json."""
    from .jsonout import validate

    validate(doc, "task-1.json")


def stage_table(t) -> Table:
    """The task in the style of the thesis' stage table: OPERATION | result."""
    tb = Table(title=f"gripselect task: {t.part.name.strip()}", box=box.SIMPLE_HEAVY, show_lines=True)
    tb.add_column("OPERATION", style="bold")
    tb.add_column((t.part.name.strip() or "PART").upper())
    tb.add_row("TASK", t.spec.text)
    ents = "; ".join(f"{e} → {', '.join(fs)}" for e, fs in t.faces.items())
    if t.spec.operation:
        tb.add_row("OPERATION", f"{t.spec.operation}: {ents}")
    start = t.base.placement
    tb.add_row("PLACEMENT", "rests on " + ("+".join(start.faces) if start.faces else start.rest))
    if t.clamp is not None:
        tb.add_row("CLAMP", f"c.c.= #{t.clamp.candidate} ({' & '.join(t.base.candidate(t.clamp.candidate).faces)}), "
                            f"standing on {', '.join(t.clamp_pose.support)}, {t.clamp_pose.depth:.1f} mm deep")
    if t.grasps:
        rows = []
        for i, gr in enumerate(t.grasps):
            a, b = t.grasp_where[i]
            rows.append(f"g.c.= #{gr.candidate} ({' & '.join(t.base.candidate(gr.candidate).faces)}) "
                        f"{t.grasp_roles[i]}: {a} → {b}")
        tb.add_row("GRASPS", "\n".join(rows))
    if t.spec.verb == "TRANSFER":
        tb.add_row("REGRASPS", str(t.regrasps))
    tb.add_row("STATUS", t.status + (f", {len(t.steps)} steps" if t.steps else ""))
    return tb


def _cmd(opening, force) -> str:
    if opening is None:
        return "-"
    return f"{opening:.1f}" + (f" / {force:.0f} N" if force is not None else " open")


def task_table(t) -> Table:
    """One row per step: what it does, where, the commands and whether its checks pass
    (the table, the vise, the part, the operation; failures are listed below the table)."""
    tb = Table(title="steps", box=box.SIMPLE)
    for col in ("#", "step", "where", "grip", "gripper mm", "vise mm", "checks"):
        tb.add_column(col, no_wrap=col in ("#", "step", "checks"))
    tb.add_column("what", ratio=1)
    for s in t.steps:
        bad = [c for c in s.checks if not c.ok]
        mark = Text(f"ok {len(s.checks)}", style="green") if not bad else Text(f"FAIL {len(bad)}", style="red")
        grasp = "-" if s.grasp is None else f"#{t.grasps[s.grasp].candidate}"
        tb.add_row(str(s.index), s.name, s.where, grasp, _cmd(s.gripper_opening_mm, s.gripper_force_N),
                   _cmd(s.vise_opening_mm, s.vise_force_N), mark, s.text)
    return tb


def print_task(t, console: Console | None = None) -> None:
    console = console or Console()
    console.print(stage_table(t))
    if t.steps:
        console.print(task_table(t))
        for st in t.steps:
            for c in st.checks:
                if not c.ok:
                    console.print(Text(f"  step {st.index} {st.name}: {c.against}: {c.message}", style="red"))
    for step, code, message in t.failures:
        console.print(Text(f"  {step}: {code}: {message}", style="red"))
    for note in t.notes:
        console.print(Text(f"note: {note}", style="yellow"))


def task_moveit(t, *, frame_id: str = "world", posture_time: float = 0.5) -> dict:
    """One moveit_msgs/Grasp-shaped grasp per grasping step (metres), in step order.

    Each grasp is the gripper's pose at that step in the world (the table top z = 0),
    with its pre-grasp approach, its post-grasp retreat (up, along world +z, as the
    lift does) and its posture; ``step`` names the step it belongs to."""
    from ..devices import gripper2parent
    from .moveit import GRIPPER_FRAME, OPENING_JOINT, _pose, _posture, _r, _translation

    if not frame_id or not isinstance(frame_id, str):
        from ..errors import UsageError

        raise UsageError(f"--frame-id: expected a frame name like 'world', found {frame_id!r}")
    g = t.setup.gripper
    parent = g.tcp.parent if g.tcp is not None else GRIPPER_FRAME
    joints = list(g.joints.names) if g.joints is not None else [OPENING_JOINT]
    notes = []
    if g.tcp is None:
        notes.append(f"gripper {g.name} has no [tcp]: grasp_pose is gripselect's gripper frame (origin between the pads, "
                     f"z = approach, y = closing), named '{GRIPPER_FRAME}', not a link of your robot")
    grasps = []
    for s in t.steps:
        if s.name != "grasp" or s.grasp is None:
            continue
        gr = t.grasps[s.grasp]
        pose = gr.pose
        g2p = gripper2parent(g, pose.opening)
        if g2p is None:
            g2p = np.eye(4)
        parent2world = np.asarray(s.gripper2world) @ invert(g2p)
        approach = g2p[:3, 2]
        force = s.gripper_force_N if s.gripper_force_N is not None else g.grip_force
        grasps.append({
            "id": f"{t.part.name.strip()}-step{s.index}-c{gr.candidate}",
            "step": s.index,
            "where": s.where,
            "role": t.grasp_roles[s.grasp],
            "pre_grasp_posture": _posture(g, parent, pose.pre_opening, posture_time),
            "grasp_posture": _posture(g, parent, pose.opening, posture_time, force),
            "grasp_pose": _pose(parent2world, frame_id),
            "grasp_quality": _r(gr.score, 6),
            "pre_grasp_approach": _translation(parent, approach, g.approach),
            "post_grasp_retreat": _translation(frame_id, (0.0, 0.0, 1.0), g.retreat),
            "post_place_retreat": _translation(parent, -approach, g.retreat),
            "max_contact_force": _r(force, 6),
            "allowed_touch_objects": [t.part.name.strip()],
        })
    return {"schema": "gripselect.task-moveit/1", "part": t.part.name.strip(), "task": t.spec.text, "status": t.status,
            "frames": {"planning": frame_id, "grasp_pose": parent, "joint_names": joints, "notes": notes},
            "grasps": grasps}
