"""``gripselect task``: task-level commands (TRANSFER, GRASP) on the command line.

Exit codes as for ``plan``: 0 a sequence was found; 1 none exists (the reasons per
step are printed); 2 bad input (an unknown word, entity or option).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Optional

import typer


def _vise_at(text: Optional[str]):
    from .errors import UsageError

    if text is None:
        return None
    parts = [p for p in text.replace(" ", "").split(",") if p]
    try:
        xy = tuple(float(p) for p in parts)
    except ValueError:
        xy = ()
    if len(xy) != 2:
        raise UsageError(f"--vise-at: expected two lengths in mm like 400,0, found {text!r}")
    return xy


def register(app: typer.Typer) -> None:
    from .cli import (APPROACH_STEP_OPT, GRIPPER_OPT, HANDOVER_CLEARANCE_OPT, MAX_FACES_OPT, MAX_FILE_MB_OPT, SETUP_OPT,
                      TABLE_CLEARANCE_OPT, UNITS_HELP, VISE_OPT, _fail, _guard, _limits, _out, _write)

    @app.command("task")
    @_guard
    def task_command(
        part: Path = typer.Argument(..., help="Part file."),
        command: Optional[str] = typer.Argument(None, help="The task, e.g. \"TRANSFER part FROM table TO vise FOR deburring e3 S2\" or \"GRASP part FOR painting f4 f5\" (see docs/tasks.md)."),
        task_file: Optional[Path] = typer.Option(None, "--task", help="Read the task from a TOML task file instead (command = \"…\", or verb/part/from/to/operation/entities)."),
        gripper: Optional[str] = GRIPPER_OPT,
        vise: Optional[str] = VISE_OPT,
        setup: Optional[Path] = SETUP_OPT,
        rest_on: Optional[str] = typer.Option(None, "--rest-on", help="How the part starts on the table: a face (f4), a direction (-z) or auto (default: the setup's, else auto)."),
        scoring: str = typer.Option("default", "--scoring", help="Goodness index: default, robust or seed."),
        units: Optional[str] = typer.Option(None, "--units", help=UNITS_HELP),
        solid: Optional[int] = typer.Option(None, "--solid", help="Which solid of a multi-solid CAD file (1-based)."),
        as_json: bool = typer.Option(False, "--json", help="Print the task plan as JSON (schema gripselect.task/1)."),
        output: Optional[Path] = typer.Option(None, "--output", "-o", help="Also write the JSON task plan to this file."),
        html: Optional[Path] = typer.Option(None, "--html", help="Write a self-contained HTML report with step buttons that move the part, the gripper and the vise."),
        moveit: Optional[Path] = typer.Option(None, "--moveit", help="Write one moveit_msgs/Grasp-shaped grasp per grasping step (metres)."),
        frame_id: str = typer.Option("world", "--frame-id", help="With --moveit: the planning frame (default world: the table top is z = 0)."),
        vise_at: Optional[str] = typer.Option(None, "--vise-at", help="Where the vise stands on the table: x,y of its frame in mm (default 400,0)."),
        regrasp: bool = typer.Option(True, "--regrasp/--no-regrasp", help="Allow putting the part down in another stable pose and taking it again."),
        approach_step: float = APPROACH_STEP_OPT,
        table_clearance: float = TABLE_CLEARANCE_OPT,
        material: Optional[str] = typer.Option(None, "--material", help="Part material for its mass (as for plan)."),
        density: Optional[float] = typer.Option(None, "--density", help="Part density in kg/m³ (overrides --material)."),
        handover_clearance: Optional[float] = HANDOVER_CLEARANCE_OPT,
        max_faces: Optional[int] = MAX_FACES_OPT,
        max_file_mb: Optional[float] = MAX_FILE_MB_OPT,
    ) -> None:
        """Plan a task-level command: the ordered steps (approach, grasp, lift, carry, insert, clamp, release, retreat, …) with their poses and checks."""
        from .poses import GraspOptions
        from .report.jsonout import dumps
        from .report.taskout import print_task, task_moveit, task_to_dict
        from .taskplan import task as run_task
        from .taskspec import load_task_file

        if (command is None) == (task_file is None):
            _fail("give the task either as the second argument or with --task FILE (not both)")
        spec = load_task_file(task_file) if task_file is not None else command
        result = run_task(part, spec, gripper=gripper, vise=vise, setup=setup, rest_on=rest_on, scoring=scoring, units=units,
                          solid=solid, grasp_options=GraspOptions(approach_step_deg=approach_step,
                                                                  table_clearance=table_clearance),
                          material=material, density=density, limits=_limits(max_faces, max_file_mb),
                          handover_clearance=handover_clearance, vise_at=_vise_at(vise_at), regrasp=regrasp)
        doc = task_to_dict(result)
        text = dumps(doc)
        if output is not None:
            _write(output, text)
        if html is not None:
            from .report.taskhtml import write_task_html

            write_task_html(result, html)
        if moveit is not None:
            grasps = task_moveit(result, frame_id=frame_id)
            _write(moveit, json.dumps(grasps, indent=2) + "\n")
            if not grasps["grasps"]:
                sys.stderr.write(f"warning: {moveit}: no grasps (status {result.status})\n")
        if as_json:
            sys.stdout.write(text)
        else:
            print_task(result, _out)
            for path in (output, html, moveit):
                if path is not None:
                    _out.print(f"wrote {path}", markup=False, highlight=False)
        if result.status != "ok":
            if not as_json:
                sys.stderr.write("no sequence: " + "; ".join(f"{s}: {c}" for s, c, _ in result.failures) + "\n")
            raise typer.Exit(1)


def verify_task_command(part: Path, task_file: Path, *, units, solid, gripper, as_json: bool) -> None:
    """``gripselect verify PART TASK.json --task``: exit 0 when the part ends clamped
    within the tolerances, 1 when not."""
    from .cli import _out
    from .report.jsonout import dumps
    from .sim.tasksim import verify_task_file

    result, info = verify_task_file(part, task_file, units=units, solid=solid, gripper=gripper)
    if as_json:
        sys.stdout.write(dumps({"schema": "gripselect.verify-task/1", "task_file": str(task_file), **info,
                                "verification": result.to_dict()}))
    else:
        verdict = "clamped as planned" if result.ok else "NOT clamped as planned: " + result.reason
        _out.print(f"{info['part']}: {info['task']}: {verdict} (position error {result.position_error_mm:.2f} mm, "
                   f"angle error {result.angle_error_deg:.2f}°, slip in the hand {result.max_slip_mm:.2f} mm; steps "
                   f"{result.steps[0]}-{result.steps[-1]} played, {result.sim_time_s:.1f} s simulated)",
                   markup=False, highlight=False)
    if not result.ok:
        raise typer.Exit(1)
