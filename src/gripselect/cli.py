"""The ``gripselect`` command line.

Exit codes: 0 a selection was made; 1 nothing is feasible (the reasons are printed);
2 bad input or usage (``error: …`` on stderr).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import List, Optional

import typer
from rich.console import Console

from .errors import GripselectError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="Choose where a parallel-jaw gripper grasps a part and how a vise clamps it, from its CAD model.",
)

_out = Console()

UNITS_HELP = "Length unit of a file that has none: flat files default to in, meshes to mm; for CAD files it overrides the declared unit."
MAX_FACES_HELP = "Refuse parts with more faces (default 200000, or GRIPSELECT_MAX_FACES; 0 = no limit)."
MAX_FILE_MB_HELP = "Refuse part files larger than this many MiB (default 512, or GRIPSELECT_MAX_FILE_MB; 0 = no limit)."


# options shared by plan and batch (one definition: the same flag, default and help)
GRIPPER_OPT = typer.Option(None, "--gripper", "-g", help="Gripper: a built-in name (see `gripselect devices`) or a device file.")
VISE_OPT = typer.Option(None, "--vise", "-v", help="Vise: a built-in name or a device file.")
SETUP_OPT = typer.Option(None, "--setup", help="Setup (cell) file naming the gripper, vise, pose and exposed entities.")
APPROACH_STEP_OPT = typer.Option(15.0, "--approach-step", min=1.0, max=180.0, help="Degrees between approach directions about the closing axis.")
TABLE_CLEARANCE_OPT = typer.Option(2.0, "--table-clearance", min=0.0, help="Least height (mm) of any gripper part above the table.")
MAX_FACES_OPT = typer.Option(None, "--max-faces", min=0, help=MAX_FACES_HELP)
MAX_FILE_MB_OPT = typer.Option(None, "--max-file-mb", min=0.0, help=MAX_FILE_MB_HELP)


def _limits(max_faces: Optional[int], max_file_mb: Optional[float]):
    """The reading limits: the environment's (or the defaults), overridden by the options."""
    from .limits import Limits

    return Limits.from_env().with_overrides(max_faces=max_faces, max_file_mb=max_file_mb)


def _fail(message: str, code: int = 2) -> None:
    # plain text, never wrapped: scripts and tests match on it
    sys.stderr.write(f"error: {message}\n")
    raise typer.Exit(code)


def _write(path: Path, text: str) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        _fail(f"cannot write {path}: {exc.strerror or exc}")


def _guard(fn):
    """Run a command body: GripselectError → 'error: …', exit 2."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except GripselectError as exc:
            _fail(str(exc))
        except KeyboardInterrupt:
            _fail("interrupted", 130)

    return wrapper


@app.command()
@_guard
def inspect(
    part: Path = typer.Argument(..., help="Part file (.flat, .step/.stp, .iges/.igs, .brep, .stl, .obj, .ply, .off, .glb, .gltf, .3mf)."),
    units: Optional[str] = typer.Option(None, "--units", help=UNITS_HELP),
    solid: Optional[int] = typer.Option(None, "--solid", help="Which solid of a multi-solid CAD file (1-based)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON instead of tables."),
    faces: bool = typer.Option(False, "--faces", help="With --json, list every face."),
    max_faces: Optional[int] = MAX_FACES_OPT,
    max_file_mb: Optional[float] = MAX_FILE_MB_OPT,
) -> None:
    """Read a part and print the PARSER and FACER rows: entity counts, faces by kind and orientation."""
    from .readers import read_part
    from .report.jsonout import dumps, faces_to_list, part_to_dict

    p = read_part(part, units=units, solid=solid, limits=_limits(max_faces, max_file_mb))
    if as_json:
        doc = {"schema": "gripselect.inspect/1", "part": part_to_dict(p)}
        if faces:
            doc["faces"] = faces_to_list(p)
        sys.stdout.write(dumps(doc))
    else:
        from .report.table import print_inspect

        print_inspect(p, _out)


@app.command()
@_guard
def plan(
    part: Path = typer.Argument(..., help="Part file."),
    gripper: Optional[str] = GRIPPER_OPT,
    vise: Optional[str] = VISE_OPT,
    setup: Optional[Path] = SETUP_OPT,
    rest_on: Optional[str] = typer.Option(None, "--rest-on", help="What lies on the table: a face (f4), the part-frame direction pointing down (-z, 0,0,-1), auto (the most probable stable pose) or all (plan for every stable pose)."),
    expose: List[str] = typer.Option([], "--expose", help="An entity the vise must leave exposed: face fN, surface SN or edge eN. Repeat for more."),
    scoring: str = typer.Option("default", "--scoring", help="Goodness index: default (holding margin, contact, centring, clearance), robust (default under grasp noise) or seed (the thesis' 1/distance to the centroid)."),
    units: Optional[str] = typer.Option(None, "--units", help=UNITS_HELP),
    solid: Optional[int] = typer.Option(None, "--solid", help="Which solid of a multi-solid CAD file (1-based)."),
    as_json: bool = typer.Option(False, "--json", help="Print the plan as JSON (schema gripselect.plan/1)."),
    output: Optional[Path] = typer.Option(None, "--output", "-o", help="Also write the JSON plan to this file."),
    moveit: Optional[Path] = typer.Option(None, "--moveit", help="Write the selected grasps as moveit_msgs/Grasp-shaped JSON (metres)."),
    approach_step: float = APPROACH_STEP_OPT,
    table_clearance: float = TABLE_CLEARANCE_OPT,
    geometry: bool = typer.Option(True, "--geometry/--no-geometry", help="Concrete poses with finger, table, vise and interference checks (--no-geometry: the thesis' filters only)."),
    material: Optional[str] = typer.Option(None, "--material", help="Part material for its mass: aluminium (default), steel, stainless, brass, titanium, abs, … (see docs/mechanics.md)."),
    density: Optional[float] = typer.Option(None, "--density", help="Part density in kg/m³ (overrides --material)."),
    html: Optional[Path] = typer.Option(None, "--html", help="Write a self-contained 3-D HTML report of the plan (works offline)."),
    png: Optional[Path] = typer.Option(None, "--png", help="Write a still picture (PNG) of the selected grip and clamp."),
    verify: bool = typer.Option(False, "--verify", help="Check the best grasps in a MuJoCo lift-and-shake simulation."),
    top: int = typer.Option(1, "--top", min=1, help="With --verify: how many of the best grips to simulate."),
    posing: str = typer.Option("auto", "--posing", help="Which candidates get concrete poses: auto (all when few pass the coarse filters, else best first), all (every one: each lists its poses and failures) or best (best first, stop once nothing unposed can beat the selection; same selection, faster)."),
    max_faces: Optional[int] = MAX_FACES_OPT,
    max_file_mb: Optional[float] = MAX_FILE_MB_OPT,
) -> None:
    """Plan the grip and the clamp for a part: the thesis' five stages, with every candidate's failures."""
    from .planner import plan as run_plan
    from .poses import GraspOptions
    from .report.jsonout import dumps, plan_to_dict

    kwargs = dict(gripper=gripper, vise=vise, setup=setup, expose=expose, scoring=scoring, units=units, solid=solid,
                  geometry=geometry, grasp_options=GraspOptions(approach_step_deg=approach_step, table_clearance=table_clearance),
                  material=material, density=density, limits=_limits(max_faces, max_file_mb), posing=posing)
    wants_all = rest_on == "all" or (rest_on is None and setup is not None and _setup_rest(setup) == "all")
    if wants_all:
        single = [name for name, given in (("--html", html), ("--png", png), ("--moveit", moveit), ("--verify", verify))
                  if given]
        if single:
            _fail(f"{', '.join(single)} draw or test one plan, and --rest-on all makes one per stable pose; "
                  "give the pose (--rest-on auto, a face or a direction)")
        _plan_every_pose(part, kwargs, as_json, output)
        return
    result = run_plan(part, rest_on=rest_on, **kwargs)
    doc = plan_to_dict(result)
    verification = None
    if verify:
        from .sim import verify_plan

        verification = verify_plan(result, top=top)
        doc["verification"] = [v.to_dict() for v in verification]
    text = dumps(doc)
    if output is not None:
        _write(output, text)
    if html is not None:
        from .report.html import write_html

        write_html(result, html, verification=verification)
    if png is not None:
        from .report.html import write_png

        write_png(result, png)
    if moveit is not None:
        from .report.moveit import moveit_grasps

        _write(moveit, json.dumps(moveit_grasps(result), indent=2) + "\n")
    if as_json:
        sys.stdout.write(text)
    else:
        from .report.table import print_plan

        print_plan(result, _out)
        if verification is not None:
            from .report.table import verification_table

            _out.print(verification_table(verification))
        for path in (output, html, png):
            if path is not None:
                _out.print(f"wrote {path}", markup=False, highlight=False)
    if result.selection.status != "ok":
        if not as_json:
            sys.stderr.write(f"no feasible selection ({result.selection.status}): " + "; ".join(result.selection.reasons) + "\n")
        raise typer.Exit(1)


def _setup_rest(path: Path):
    from .devices import load_setup

    return load_setup(path).rest_on


def _plan_every_pose(part, kwargs, as_json: bool, output) -> None:
    """--rest-on all: one plan per stable pose; exit 0 if any is feasible."""
    from rich.table import Table

    from .planner import plan_all
    from .report.jsonout import dumps, plan_to_dict

    plans = plan_all(part, **kwargs)
    doc = {"schema": "gripselect.plans/1", "plans": [plan_to_dict(p) for p in plans]}
    text = dumps(doc)
    if output is not None:
        _write(output, text)
    if as_json:
        sys.stdout.write(text)
    else:
        t = Table(title=f"{plans[0].part.name if plans else part}: every stable pose")
        for col in ("rests on", "probability", "status", "clamp", "grip", "grip score"):
            t.add_column(col)
        for p in plans:
            sel = p.selection
            score = f"{p.grip_scores[sel.grip].value:.4g}" if sel.grip is not None else "-"
            t.add_row(",".join(p.placement.faces) or p.placement.rest, f"{p.placement.probability:.3f}", sel.status,
                      "-" if sel.clamp is None else f"#{sel.clamp}", "-" if sel.grip is None else f"#{sel.grip}", score)
        _out.print(t)
    if not any(p.selection.status == "ok" for p in plans):
        raise typer.Exit(1)


@app.command()
@_guard
def batch(
    inputs: List[Path] = typer.Argument(..., help="Part files and folders (searched recursively for the suffixes gripselect reads)."),
    output: Path = typer.Option(..., "--output", "-o", help="JSONL file: one record per part, appended as each part ends (see docs/batch.md)."),
    jobs: Optional[int] = typer.Option(None, "--jobs", "-j", min=1, help="Worker processes of the local pool (default: the CPUs available)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Run on a dask.distributed cluster: its scheduler address, tcp://HOST:PORT."),
    timeout: float = typer.Option(300.0, "--timeout", min=0.0, help="Seconds one part may take (read and plan); 0 = no limit."),
    memory_limit: float = typer.Option(4096.0, "--memory-limit", min=0.0, help="MiB of address space per worker (RLIMIT_AS, includes ≈1.2 GiB of libraries); 0 = no limit."),
    retry_failed: bool = typer.Option(False, "--retry-failed", help="Plan again the parts whose record in the output is error, timeout, memory or crashed."),
    show_progress: bool = typer.Option(True, "--progress/--no-progress", help="Show a progress bar on stderr."),
    gripper: Optional[str] = GRIPPER_OPT,
    vise: Optional[str] = VISE_OPT,
    setup: Optional[Path] = SETUP_OPT,
    rest_on: Optional[str] = typer.Option(None, "--rest-on", help="What lies on the table: a face, a direction (-z), auto or all (as for plan)."),
    expose: List[str] = typer.Option([], "--expose", help="An entity the vise must leave exposed. Repeat for more."),
    scoring: str = typer.Option("default", "--scoring", help="Goodness index: default, robust or seed."),
    units: Optional[str] = typer.Option(None, "--units", help=UNITS_HELP),
    approach_step: float = APPROACH_STEP_OPT,
    table_clearance: float = TABLE_CLEARANCE_OPT,
    geometry: bool = typer.Option(True, "--geometry/--no-geometry", help="Concrete poses with finger, table, vise and interference checks."),
    material: Optional[str] = typer.Option(None, "--material", help="Part material for its mass (as for plan)."),
    density: Optional[float] = typer.Option(None, "--density", help="Part density in kg/m³ (overrides --material)."),
    posing: str = typer.Option("auto", "--posing", help="Posing of the candidates: auto, all (every candidate posed) or best (best first, stop when nothing can beat the selection)."),
    max_faces: Optional[int] = MAX_FACES_OPT,
    max_file_mb: Optional[float] = MAX_FILE_MB_OPT,
) -> None:
    """Plan a whole catalog: one JSONL record per part (its plan or its error), resumable, in parallel."""
    from rich.console import Console

    from .batch import Settings, WorkerLimits, run_batch, summary_tables

    settings = Settings(gripper=gripper, vise=vise, setup=str(setup) if setup is not None else None, rest_on=rest_on,
                        expose=tuple(expose), scoring=scoring, units=units, material=material, density=density,
                        approach_step=approach_step, table_clearance=table_clearance, geometry=geometry,
                        posing=posing, max_faces=max_faces, max_file_mb=max_file_mb)
    limits = WorkerLimits(timeout_s=timeout or None, memory_mb=memory_limit or None)
    if scheduler is not None and jobs is not None:
        sys.stderr.write("note: --jobs is ignored with --scheduler (the cluster's workers run the parts)\n")
    summary = run_batch(inputs, output, settings, jobs=jobs, scheduler=scheduler, limits=limits,
                        retry_failed=retry_failed, progress=show_progress, console=Console(stderr=True))
    for table in summary_tables(summary):
        _out.print(table)
    if summary.malformed_lines:
        sys.stderr.write(f"note: {summary.malformed_lines} line(s) of {output} are not batch records and were ignored\n")


@app.command()
@_guard
def verify(
    part: Path = typer.Argument(..., help="Part file the plan was made for."),
    plan_file: Path = typer.Argument(..., metavar="PLAN.json", help="A plan written by `gripselect plan --json` (or -o)."),
    top: int = typer.Option(1, "--top", min=1, help="How many grasps to test: the selected one, then the next best practical grips."),
    gripper: Optional[str] = typer.Option(None, "--gripper", "-g", help="Test with this gripper instead of the plan's (built-in name or device file)."),
    units: Optional[str] = typer.Option(None, "--units", help=UNITS_HELP),
    solid: Optional[int] = typer.Option(None, "--solid", help="Which solid of a multi-solid CAD file (1-based)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON (schema gripselect.verify/1) instead of a table."),
) -> None:
    """Test a plan's grasps in a MuJoCo lift-and-shake simulation: approach, close, lift, shake, rotate.

    Exit 0 when every tested grasp held, 1 when any failed, 2 on bad input."""
    from .report.jsonout import dumps
    from .sim.planfile import verify_plan_file
    from .sim.result import DEFAULT_SETTINGS

    results, info = verify_plan_file(part, plan_file, top=top, units=units, solid=solid, gripper=gripper)
    held = all(r.held for r in results)
    if as_json:
        doc = {"schema": "gripselect.verify/1", "plan": str(plan_file), **info, "held": held,
               "settings": DEFAULT_SETTINGS.to_dict(), "verification": [r.to_dict() for r in results]}
        sys.stdout.write(dumps(doc))
    else:
        from .report.table import verification_table

        _out.print(verification_table(results))
        n_held = sum(r.held for r in results)
        _out.print(f"{info['part']}: {n_held} of {len(results)} grasp(s) held ({info['gripper']}, {info['density_kg_m3']:g} kg/m³, "
                   f"resting on {info['rests_on']}, {info['collision_pieces']} convex piece(s))", markup=False, highlight=False)
    if not held:
        raise typer.Exit(1)


@app.command()
@_guard
def devices(as_json: bool = typer.Option(False, "--json", help="Print JSON.")) -> None:
    """List the built-in grippers and vises."""
    from rich.table import Table

    from .devices import builtin_devices, load_device

    rows = []
    for name in builtin_devices():
        d = load_device(name)
        rows.append(d)
    if as_json:
        sys.stdout.write(json.dumps([d.summary() for d in rows], indent=2) + "\n")
        return
    t = Table(title="built-in devices")
    for col in ("name", "kind", "opening mm", "contact mm", "force N", "description"):
        t.add_column(col)
    for d in rows:
        if d.kind == "gripper":
            contact = f"pad {d.pad_width:g} × {d.pad_height:g}"
            force = f"{d.grip_force:g}"
        else:
            contact = f"jaw {d.jaw_width:g} × {d.jaw_height:g}"
            force = f"{d.clamp_force:g}"
        t.add_row(d.name, d.kind, f"{d.min_opening:g}–{d.max_opening:g}", contact, force, d.description)
    _out.print(t)


@app.command()
def examples() -> None:
    """List the bundled example parts (with their paths, to pass to plan or inspect)."""
    from importlib import resources

    root = resources.files("gripselect") / "examples"
    for entry in sorted(root.iterdir(), key=lambda e: e.name):
        if entry.is_file() and not entry.name.startswith(("_", ".")) and not entry.name.endswith(".py"):
            _out.print(f"{entry.name}\t{entry}", markup=False, highlight=False)


@app.command()
@_guard
def demo(
    output: Path = typer.Option(Path("out"), "--output", "-o", help="Folder for the report files."),
) -> None:
    """Run the thesis' cube trial (section 6.3) on the bundled Appendix A cube and write its report."""
    from importlib import resources

    from .planner import plan as run_plan
    from .report.jsonout import dumps, plan_to_dict
    from .report.table import print_plan

    cube = Path(str(resources.files("gripselect") / "examples" / "cube.flat"))
    result = run_plan(cube, gripper="cdws-gripper", vise="cdws-vise", rest_on="f4", expose=["S2"], scoring="seed")
    print_plan(result, _out)
    out = output / "cube-plan.json"
    _write(out, dumps(plan_to_dict(result)))
    _out.print(f"wrote {out}")
    from .report.html import write_html, write_png

    for path, writer in ((output / "cube-report.html", write_html), (output / "cube.png", write_png)):
        writer(result, path)
        _out.print(f"wrote {path}", markup=False, highlight=False)


# the workcell service (serve, db upgrade, token create): gripselect/cli_service.py
from .cli_service import register as _register_service  # noqa: E402

_register_service(app)


def main() -> None:
    """Entry point of the ``gripselect`` script."""
    try:
        app()
    except GripselectError as exc:  # pragma: no cover - commands guard themselves
        sys.stderr.write(f"error: {exc}\n")
        sys.exit(2)


if __name__ == "__main__":  # pragma: no cover
    main()
