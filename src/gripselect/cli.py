"""The ``gripselect`` command line.

Exit codes: 0 a selection was made; 1 nothing is feasible (the reasons are printed);
2 bad input or usage (``error: …`` on stderr).
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path
from typing import List, Optional

import click
import typer
from rich.console import Console

from .errors import GripselectError, UsageError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    # plain click help: it wraps words and never cuts an option name or a path at 80
    # columns (rich's help panels shorten them with "…")
    rich_markup_mode=None,
    help="Choose where a parallel-jaw gripper grasps a part and how a vise clamps it, from its CAD model.",
)

_out = Console()

UNITS_HELP = "Length unit of a file that has none: flat files default to in, meshes to mm; for CAD files it overrides the declared unit."
MAX_FACES_HELP = "Refuse parts with more faces (default 200000, or GRIPSELECT_MAX_FACES; 0 = no limit)."
MAX_FILE_MB_HELP = "Refuse part files larger than this many MiB (default 512, or GRIPSELECT_MAX_FILE_MB; 0 = no limit)."


# options shared by plan and batch (one definition: the same flag, default and help)
GRIPPER_OPT = typer.Option(None, "--gripper", "-g", help="Gripper: a built-in name (see `gripselect devices`) or a device file.")
VISE_OPT = typer.Option(None, "--vise", "-V", help="Vise: a built-in name or a device file.")
SETUP_OPT = typer.Option(None, "--setup", help="Setup (cell) file naming the gripper, vise, pose and exposed entities.")
APPROACH_STEP_OPT = typer.Option(15.0, "--approach-step", min=1.0, max=180.0, help="Degrees between approach directions about the closing axis.")
TABLE_CLEARANCE_OPT = typer.Option(2.0, "--table-clearance", min=0.0, help="Least height (mm) of any gripper part above the table.")
HANDOVER_OPT = typer.Option(None, "--handover", help="Hand-over test between grip and clamp: geometry (default: contact patches apart, no gripper body in the vise at close, release or retreat) or faces (the thesis' shared-face rule; the default with --scoring seed).")
HANDOVER_CLEARANCE_OPT = typer.Option(None, "--handover-clearance", min=0.0, help="Least distance (mm) between the pads' and the jaws' contact patches on the part (default 5).")
MIN_CONTACT_OPT = typer.Option(None, "--min-contact-mm", min=0.0, help="Least contact width (mm) across a patch's narrow side (default: the gripper's pad.min_contact_width, 2 mm).")
MAX_FACES_OPT = typer.Option(None, "--max-faces", min=0, help=MAX_FACES_HELP)
MAX_FILE_MB_OPT = typer.Option(None, "--max-file-mb", min=0.0, help=MAX_FILE_MB_HELP)


def _show_version(value: bool) -> None:
    if value:
        from . import __version__

        sys.stdout.write(f"gripselect {__version__}\n")
        raise typer.Exit()


@app.callback()
def _root(version: bool = typer.Option(False, "--version", callback=_show_version, is_eager=True,
                                       help="Print gripselect's version and exit.")) -> None:
    pass


def _check_choices(material: Optional[str] = None, scoring: Optional[str] = None, posing: Optional[str] = None,
                   rest_on: Optional[str] = None) -> None:
    """Unknown option values fail before any work, with the nearest name ("did you mean")."""
    from .devices import MATERIALS
    from .score import SCORERS
    from .suggest import check_choice, did_you_mean

    check_choice("material", material, sorted(MATERIALS))
    check_choice("scoring", scoring, list(SCORERS))
    check_choice("posing", posing, ["auto", "all", "best"])
    # --rest-on: a face or entity name has a digit (f4, S2), a direction is an axis or x,y,z;
    # a word near auto / all is a typo of one of them
    if rest_on is not None and rest_on not in ("auto", "all") and not any(ch.isdigit() for ch in rest_on) \
            and not re.fullmatch(r"\s*[+-]?\s*[xyzXYZ]\s*", rest_on):
        near = did_you_mean(rest_on, ["auto", "all"])
        if near:
            raise UsageError(f"unknown --rest-on {rest_on!r}{near}; give a face (f4), a direction pointing down "
                             "(-z, 0,0,-1), auto or all")


def _limits(max_faces: Optional[int], max_file_mb: Optional[float]):
    """The reading limits: the environment's (or the defaults), overridden by the options."""
    from .limits import Limits

    return Limits.from_env().with_overrides(max_faces=max_faces, max_file_mb=max_file_mb)


def _fail(message: str, code: int = 2) -> None:
    # plain text, never wrapped: scripts and tests match on it; control characters from a
    # file's bytes are escaped, never sent to the terminal raw
    from .report.table import clean

    sys.stderr.write(f"error: {clean(message)}\n")
    raise typer.Exit(code)


def _write(path: Path, text: str) -> None:
    from .gate import write_output

    # never into a pipe nobody reads (that would block for ever), a folder or a link loop
    write_output(path, text.encode("utf-8"), "output", UsageError)


#: the exit code of an uncaught exception (a bug); 0, 1 and 2 keep their meanings
INTERNAL_ERROR_EXIT = 3


# -- --expose-color (faces the file colours; see docs/readers.md) --------------------------------------
EXPOSE_COLOR_OPT = typer.Option([], "--expose-color", help="Leave exposed every face of this colour in the (STEP) file, '#RRGGBB'. Repeat for more.")


def _with_colors(expose: List[str], colors: List[str]) -> List[str]:
    """The --expose entities and the --expose-color colours (as ``#rrggbb`` entities)."""
    from .part import normalise_color

    out = list(expose)
    for c in colors:
        norm = normalise_color(c)
        if norm is None:
            _fail(f"--expose-color {c!r}: expected a colour #RRGGBB, like '#ff0000'")
        out.append(norm)
    return out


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
        except (typer.Exit, typer.Abort, click.exceptions.ClickException):
            raise
        except Exception as exc:  # a bug: say so, with its own exit code (1 means "nothing feasible")
            sys.stderr.write(f"internal error: {type(exc).__name__}: {exc} (please report it, with the command and "
                             "the input)\n")
            raise typer.Exit(INTERNAL_ERROR_EXIT)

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
    expose_color: List[str] = EXPOSE_COLOR_OPT,
    scoring: str = typer.Option("default", "--scoring", help="Goodness index: default (holding margin, contact, centring, clearance), robust (default under grasp noise) or seed (the thesis' 1/distance to the centroid)."),
    units: Optional[str] = typer.Option(None, "--units", help=UNITS_HELP),
    solid: Optional[int] = typer.Option(None, "--solid", help="Which solid of a multi-solid CAD file (1-based)."),
    as_json: bool = typer.Option(False, "--json", help="Print the plan as JSON (schema gripselect.plan/1)."),
    output: Optional[Path] = typer.Option(None, "--output", "-o", help="Also write the JSON plan to this file."),
    moveit: Optional[Path] = typer.Option(None, "--moveit", help="Write the selected grasps as moveit_msgs/Grasp-shaped JSON (metres)."),
    frame_id: str = typer.Option("world", "--frame-id", help="With --moveit: the planning frame the grasp poses are given in (default world: the table top is z = 0)."),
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
    handover: Optional[str] = HANDOVER_OPT,
    handover_clearance: Optional[float] = HANDOVER_CLEARANCE_OPT,
    min_contact_mm: Optional[float] = MIN_CONTACT_OPT,
    max_faces: Optional[int] = MAX_FACES_OPT,
    max_file_mb: Optional[float] = MAX_FILE_MB_OPT,
    verbose: bool = typer.Option(False, "--verbose", "-v", help="List every candidate (not only the best 20) and the seconds per stage."),
) -> None:
    """Plan the grip and the clamp for a part: the thesis' five stages, with every candidate's failures."""
    _check_choices(material=material, scoring=scoring, posing=posing, rest_on=rest_on)
    from .planner import plan as run_plan
    from .poses import GraspOptions
    from .report.jsonout import dumps, plan_to_dict

    expose = _with_colors(expose, expose_color)
    kwargs = dict(gripper=gripper, vise=vise, setup=setup, expose=expose, scoring=scoring, units=units, solid=solid,
                  geometry=geometry, grasp_options=GraspOptions(approach_step_deg=approach_step, table_clearance=table_clearance),
                  material=material, density=density, limits=_limits(max_faces, max_file_mb), posing=posing,
                  handover=handover, handover_clearance=handover_clearance, min_contact_width=min_contact_mm)
    wants_all = rest_on == "all" or (rest_on is None and setup is not None and _setup_rest(setup) == "all")
    if wants_all:
        single = [name for name, given in (("--html", html), ("--png", png), ("--moveit", moveit), ("--verify", verify))
                  if given]
        if single:
            _fail(f"{', '.join(single)} draw or test one plan, and --rest-on all makes one per stable pose; "
                  "give the pose (--rest-on auto, a face or a direction)")
        _plan_every_pose(part, kwargs, as_json, output)
        return
    from .extras import check_outputs
    from .progress import status_line

    check_outputs(html=html is not None, png=png is not None, verify=verify)
    with status_line() as progress:
        result = run_plan(part, rest_on=rest_on, progress=progress, **kwargs)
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

        grasps = moveit_grasps(result, frame_id=frame_id)
        _write(moveit, json.dumps(grasps, indent=2) + "\n")
        if result.selection.status != "ok" or not grasps["grasps"]:
            what = (f"the pick grasps of grip #{grasps['candidate']}, which cannot hand the part over into the vise"
                    if grasps["grasps"] else "no grasps: no practical grip")
            sys.stderr.write(f"warning: {moveit}: {what} (status {result.selection.status})\n")
    if as_json:
        sys.stdout.write(text)
    else:
        from .report.table import print_plan

        print_plan(result, _out, verbose=verbose)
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

    from .progress import status_line

    with status_line() as progress:
        plans = plan_all(part, progress=progress, **kwargs)
    doc = {"schema": "gripselect.plans/1", "plans": [plan_to_dict(p) for p in plans]}
    text = dumps(doc)
    if output is not None:
        _write(output, text)
    if as_json:
        sys.stdout.write(text)
    else:
        t = Table(title=f"{plans[0].part.name if plans else part}: every stable pose")
        for col in ("rests on", "probability", "margin", "status", "clamp", "grip", "grip score"):
            t.add_column(col)
        for p in plans:
            sel = p.selection
            score = f"{p.grip_scores[sel.grip].value:.4g}" if sel.grip is not None else "-"
            sp = p.stable_poses[0] if p.stable_poses else None
            t.add_row(sp.label if sp is not None else (",".join(p.placement.faces) or p.placement.rest),
                      f"{p.placement.probability:.3f}", "-" if sp is None else f"{sp.margin:.3f}", sel.status,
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
    expose_color: List[str] = EXPOSE_COLOR_OPT,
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
    handover: Optional[str] = HANDOVER_OPT,
    handover_clearance: Optional[float] = HANDOVER_CLEARANCE_OPT,
    min_contact_mm: Optional[float] = MIN_CONTACT_OPT,
    full: bool = typer.Option(False, "--full", help="Keep each part's whole plan (gripselect.plan/1) in its record, not the compact summary."),
    reports: Optional[Path] = typer.Option(None, "--reports", help="Also write each planned part's HTML report and PNG into this folder, as STEM.html and STEM.png, for `gripselect summary --html` (needs gripselect[report])."),
) -> None:
    """Plan a whole catalog: one JSONL record per part (its plan or its error), resumable, in parallel."""
    _check_choices(material=material, scoring=scoring, posing=posing, rest_on=rest_on)
    from rich.console import Console

    from .batch import Settings, WorkerLimits, run_batch, summary_tables

    settings = Settings(gripper=gripper, vise=vise, setup=str(setup) if setup is not None else None, rest_on=rest_on,
                        expose=tuple(_with_colors(expose, expose_color)), scoring=scoring, units=units, material=material, density=density,
                        approach_step=approach_step, table_clearance=table_clearance, geometry=geometry,
                        posing=posing, max_faces=max_faces, max_file_mb=max_file_mb, handover=handover,
                        handover_clearance=handover_clearance, min_contact_width=min_contact_mm)
    limits = WorkerLimits(timeout_s=timeout or None, memory_mb=memory_limit or None)
    if scheduler is not None and jobs is not None:
        sys.stderr.write("note: --jobs is ignored with --scheduler (the cluster's workers run the parts)\n")
    summary = run_batch(inputs, output, settings, jobs=jobs, scheduler=scheduler, limits=limits,
                        retry_failed=retry_failed, progress=show_progress, console=Console(stderr=True), full=full,
                        reports=reports)
    for table in summary_tables(summary):
        _out.print(table)
    if summary.malformed_lines:
        sys.stderr.write(f"note: {summary.malformed_lines} line(s) of {output} are not batch records and were ignored\n")


@app.command()
@_guard
def summary(
    results: Path = typer.Argument(..., metavar="RESULTS.jsonl", help="A batch output (gripselect batch -o)."),
    csv_out: Optional[Path] = typer.Option(None, "--csv", help="Write one CSV line per part: status, deciding reason, seconds, grip."),
    html_out: Optional[Path] = typer.Option(None, "--html", help="Write an HTML page with plots and a thumbnail per part (needs gripselect[report])."),
    reports: Optional[Path] = typer.Option(None, "--reports", help="Folder of per-part reports: STEM.html and STEM.png (default: beside each part)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON (schema gripselect.summary/1) instead of tables."),
) -> None:
    """Summarise a batch output: each part's status and deciding reason, counts, CSV and HTML."""
    from .summary import counts_tables, part_rows, read_records, rows_csv, summary_html, summary_table

    if html_out is not None:
        from .extras import require

        require("plotly", "report", "summary --html")
    records, bad = read_records(results)
    rows = part_rows(records)
    if csv_out is not None:
        _write(csv_out, rows_csv(rows))
    if html_out is not None:
        _write(html_out, summary_html(rows, title=f"gripselect: {results.name}", reports=reports,
                                      base=html_out.resolve().parent))
    if as_json:
        import dataclasses

        sys.stdout.write(json.dumps({"schema": "gripselect.summary/1", "results": str(results),
                                     "parts": [dataclasses.asdict(r) for r in rows]}, indent=2) + "\n")
    else:
        _out.print(summary_table(rows))
        for t in counts_tables(rows):
            _out.print(t)
        for path in (csv_out, html_out):
            if path is not None:
                _out.print(f"wrote {path}", markup=False, highlight=False)
    if bad:
        sys.stderr.write(f"note: {bad} line(s) of {results} are not batch records and were ignored\n")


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
    task: bool = typer.Option(False, "--task", help="PLAN.json is a task plan (`gripselect task -o`): play its pick, carry, insertion, clamp and release in MuJoCo and check that the part ends clamped within 1 mm and 2° of the plan."),
) -> None:
    """Test a plan's grasps in a MuJoCo lift-and-shake simulation: approach, close, lift, shake, rotate.

    Exit 0 when every tested grasp held, 1 when any failed, 2 on bad input."""
    if task:
        from .cli_task import verify_task_command

        verify_task_command(part, plan_file, units=units, solid=solid, gripper=gripper, as_json=as_json)
        return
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
    from .devices import builtin_devices, load_device

    rows = []
    for name in builtin_devices():
        d = load_device(name)
        rows.append(d)
    if as_json:
        sys.stdout.write(json.dumps([d.summary() for d in rows], indent=2) + "\n")
        return
    from .report.table import devices_table

    _out.print(devices_table(rows, _out.width))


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
    from .extras import available

    if not available("report"):  # a core install: the trial and its JSON, and what would add the pictures
        sys.stderr.write("note: the HTML report and the picture need gripselect[report] (plotly, matplotlib), "
                         "which is not installed: pip install 'gripselect[report]'\n")
        return
    from .report.html import write_html, write_png

    for path, writer in ((output / "cube-report.html", write_html), (output / "cube.png", write_png)):
        writer(result, path)
        _out.print(f"wrote {path}", markup=False, highlight=False)


from .cli_ros2 import register as _register_ros2  # noqa: E402  (gripselect ros2 …; rclpy loads only when it runs)

_register_ros2(app)

from .cli_task import register as _register_task  # noqa: E402  (gripselect task …)

_register_task(app)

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
