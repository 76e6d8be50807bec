"""Simulated grasp success: how good are gripselect's choices, against baselines?

Run from the repository root:

    .venv/bin/python benchmarks/grasp_success.py [--quick] [--json out/grasp_success.json]

Corpus (issue 7):

- ``shared``: every file in ``../shared/parts`` (every distinct solid of an
  assembly), following the peer-baseline protocol (``../shared/notes/peer-baselines.md``):
  scaled to a largest side of 60 mm, aluminium, resting on its most probable stable
  pose, judged with a gripper like theirs (``benchmarks/bench-gripper.toml``: 20 × 20 mm
  pads, 50 N per finger, μ 0.8, 80 mm maximum opening).  Files that cannot be read are
  listed with the reason.
- ``generated``: parts with known answers (boxes above and below the slip force, a
  centred bar, an off-centre paddle whose only grasp is on its handle, an L-bracket).

Ways of choosing, all among the same planner's practical candidates and poses:
``default`` (gripselect's default scorer), ``seed`` (the thesis' 1/distance score) and
``random`` (a seeded random practical candidate, a random one of its feasible poses).
For each: top-1 success (the first choice held in the MuJoCo lift-and-shake test) and
top-5 success (the share of the first five choices that held).  A part with no
practical grasp is a refusal; the benchmark then checks it in simulation: it plans
again with the mechanics switched off (a negligible density) and simulates that plan's
best grasp at the real density — if it holds, the refusal missed a working grasp.

Prints a table per part, a summary per part set and the targets; writes the same as
JSON with ``--json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import sys
import time
import zlib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "tests"))  # flatgen: the flat-file writer of the tests

from gripselect.errors import GripselectError  # noqa: E402

SHARED_PARTS = ROOT.parent / "shared" / "parts"
GRIPPER_FILE = ROOT / "benchmarks" / "bench-gripper.toml"
LARGEST_SIDE_MM = 60.0
ALUMINIUM = 2700.0
TOP_K = 5
SEED = 7
#: a density that makes every grasp hold analytically: plans the geometry alone
NO_MECHANICS_DENSITY = 1e-3
#: parts for --quick (a spread of shapes; the generated parts always run)
QUICK = ("0-1-3-10-10-23.step", "cyl_w_rect_hole.stl", "face_recognition_sample_part.stp", "gehause_rohteil.stp",
         "io1-ug-214.stp", "isolated-heuristics-test.stp", "nist_ftc_11_asme1_rb.stp", "screw.step")
#: targets of issue 7 (reported, not asserted)
TARGET_TOP1 = 0.98
TARGET_TEST_S = 0.2


# -- parts ------------------------------------------------------------------------------------


@dataclasses.dataclass
class Item:
    name: str
    set: str
    part: object = None
    density: float = ALUMINIUM
    expected: str | None = None  # "holds" / "none": the known answer of a generated part
    note: str = ""
    error: str | None = None
    read_s: float = 0.0


def scaled_part(part, factor: float):
    """A copy of ``part`` scaled by ``factor`` about its frame's origin (faces, mesh and
    mass properties: volume × f³, inertia × f⁵)."""
    from gripselect.part import MassProperties, make_part

    f = float(factor)
    faces = []
    for face in part.faces:
        changes = {"loops": tuple(np.asarray(lp) * f for lp in face.loops), "area": face.area * f * f,
                   "centroid": np.asarray(face.centroid) * f}
        if face.offset is not None:
            changes["offset"] = face.offset * f
        if face.origin is not None:
            changes["origin"] = np.asarray(face.origin) * f
        if face.radius is not None:
            changes["radius"] = face.radius * f
        faces.append(dataclasses.replace(face, **changes))
    m = part.mass
    mass = MassProperties(volume=m.volume * f**3, centroid=np.asarray(m.centroid) * f, inertia=np.asarray(m.inertia) * f**5,
                          exact=m.exact)
    return make_part(name=part.name, source=part.source, format=part.format, units=part.units, counts=dict(part.counts),
                     faces=faces, vertices=np.asarray(part.vertices) * f, triangles=part.triangles,
                     triangle_face=part.triangle_face, entities=dict(part.entities), mass=mass,
                     warnings=tuple(part.warnings) + (f"scaled ×{f:.6g} to a largest side of {LARGEST_SIDE_MM:g} mm",),
                     meta=dict(part.meta))


def _to_60(part):
    size = float(np.ptp(np.asarray(part.vertices), axis=0).max())
    return scaled_part(part, LARGEST_SIDE_MM / size)


def _solid_count(message: str) -> int | None:
    import re

    m = re.search(r"holds (\d+) solids", message)
    return int(m.group(1)) if m else None


def shared_items(quick: bool) -> list[Item]:
    from gripselect.readers import FORMATS, read_part

    if not SHARED_PARTS.is_dir():
        print(f"note: {SHARED_PARTS} is not here; only the generated parts run", file=sys.stderr)
        return []
    items: list[Item] = []
    files = sorted(p for p in SHARED_PARTS.iterdir() if p.suffix.lower() in FORMATS)
    if quick:
        files = [p for p in files if p.name in QUICK]
    for path in files:
        t0 = time.perf_counter()
        try:
            items.append(Item(path.name, "shared", _to_60(read_part(path)), read_s=time.perf_counter() - t0))
            continue
        except GripselectError as exc:
            n = _solid_count(str(exc))
            if n is None:
                items.append(Item(path.name, "shared", error=_first_line(exc), read_s=time.perf_counter() - t0))
                continue
        # an assembly: every distinct solid (instances of one solid are the same part)
        seen: set = set()
        for k in range(1, n + 1):
            t0 = time.perf_counter()
            try:
                solid = read_part(path, solid=k)
            except GripselectError as exc:
                items.append(Item(f"{path.name}#{k}", "shared", error=_first_line(exc), read_s=time.perf_counter() - t0))
                continue
            key = (round(float(solid.volume), 0), tuple(np.round(np.sort(np.ptp(np.asarray(solid.vertices), axis=0)), 1)))
            if key in seen:
                continue
            seen.add(key)
            items.append(Item(f"{path.name}#{k}", "shared", _to_60(solid), note=f"solid {k} of {n}",
                              read_s=time.perf_counter() - t0))
    return items


def _first_line(exc) -> str:
    return str(exc).splitlines()[0]


def generated_items() -> list[Item]:
    """Parts whose answer is known from closed-form mechanics (bench gripper: 50 N per
    pad, μ 0.8; the simulated shake peaks at 5.3 m/s² on top of gravity)."""
    from flatgen import box, prism

    from gripselect.readers.flatfile import parse_flat

    def flat(text, name):
        return parse_flat(text, path=f"<generated {name}>", units="mm")

    g = 9.80665
    items = []

    def box_item(name, a, density, expected, why):
        part = flat(box(a, a, a, name=name), name)
        m = part.volume * 1e-9 * density
        f_star = m * g / (2 * 0.8)
        items.append(Item(name, "generated", part, density, expected,
                          f"{why}: {m:.2f} kg, slip force m·g/(2μ) = {f_star:.1f} N vs 50 N"))

    items.append(Item("box-light", "generated", flat(box(40, 30, 20, name="box-light"), "box-light"), ALUMINIUM, "holds",
                      "40 × 30 × 20 mm aluminium: 0.06 kg, slip force 0.4 N vs 50 N"))
    box_item("box-above", 76.0, 9000.0, "holds", "a 76 mm cube at 9000 kg/m³, above its slip force with the shake")
    box_item("box-below", 76.0, 23000.0, "none", "a 76 mm cube at 23000 kg/m³, below its slip force")
    items.append(Item("bar-centred", "generated", flat(box(150, 20, 20, name="bar-centred"), "bar-centred"), 7850.0, "holds",
                      "steel bar 150 × 20 × 20 mm: grasped at its middle"))
    # a 100 × 100 × 10 mm steel plate (too wide for 80 mm, too flat to hold upright)
    # with an 80 mm handle: the only grasps are on the handle, 60 mm and more from the
    # centre of mass, and gravity's torque there beats the pads' torsional friction
    items.append(Item("paddle-offcentre", "generated",
                      flat(_paddle(), "paddle-offcentre"), 7850.0, "none",
                      "steel plate 100 × 100 × 10 mm with an 80 × 20 × 10 mm handle: only off-centre grasps"))
    items.append(Item("l-bracket", "generated",
                      flat(prism([(0, 0), (50, 0), (50, 8), (8, 8), (8, 40), (0, 40)], 30, name="l-bracket"), "l-bracket"),
                      ALUMINIUM, "holds", "aluminium L-bracket 50 × 40 × 30 mm, 8 mm walls (non-convex: shell pieces)"))
    return items


def _paddle() -> str:
    """Flat text of the paddle: plate x 0…100, y 0…100, z 0…10; handle x 100…180, y 40…60."""
    from flatgen import prism

    # the outline in (x, y), extruded 10 mm: flatgen extrudes an (x, z) profile along y,
    # so turn it: part (x, y, z) = (x, z', -y') with z' the profile's second coordinate
    profile = [(0, 0), (100, 0), (100, 40), (180, 40), (180, 60), (100, 60), (100, 100), (0, 100)]
    rot = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    return prism(profile, 10, name="paddle-offcentre", rotation=rot, translation=(0, 0, 10))


# -- choosing ---------------------------------------------------------------------------------


def ranked_grasps(plan, k: int) -> list[tuple[int, int]]:
    from gripselect.sim import plan_grasps

    return plan_grasps(plan, k)


def random_grasps(plan, k: int, name: str) -> list[tuple[int, int]]:
    """k distinct practical candidates in a seeded random order, each with a random one
    of its feasible poses."""
    practical = [e for e in plan.grips if e.practical and e.poses]
    rng = np.random.default_rng(SEED * 1_000_003 + zlib.crc32(name.encode()))
    order = rng.permutation(len(practical))[:k]
    return [(practical[i].candidate, int(rng.integers(len(practical[i].poses)))) for i in order]


def thesis_grasps(plan, k: int) -> list[tuple[int, np.ndarray]]:
    """The thesis' rule, as the peer baselines ran it: the candidates that pass the
    thesis' own filters (width, orientation; plus the payload), best seed score first
    (closest to the centroid), each grasped with the pads centred on the candidate's
    centre, approaching straight down.  (candidate id, gripper2part) pairs."""
    from gripselect.geometry import frame
    from gripselect.select import rank

    down = np.linalg.inv(np.asarray(plan.placement.part2world)[:3, :3]) @ np.array([0.0, 0.0, -1.0])
    out = []
    for ev in rank(plan.grips, plan.grip_scores)[:k]:
        c = plan.candidate(ev.candidate)
        y = np.asarray(c.axis, dtype=float)
        z = down - (down @ y) * y
        if np.linalg.norm(z) < 1e-6:
            continue
        out.append((ev.candidate, frame(np.asarray(c.center), y=y, z=z / np.linalg.norm(z))))
    return out


# -- running ----------------------------------------------------------------------------------


def run_item(item: Item, gripper, verbose: bool) -> dict:
    from gripselect import plan as make_plan
    from gripselect.sim import analytic_force, simulator

    row: dict = {"part": item.name, "set": item.set, "note": item.note, "expected": item.expected, "read_s": round(item.read_s, 3)}
    if item.error is not None:
        row.update(status="unreadable", reason=item.error)
        return row
    part = item.part
    row["size_mm"] = [round(float(x), 2) for x in np.ptp(np.asarray(part.vertices), axis=0)]
    row["mass_kg"] = round(part.volume * 1e-9 * item.density, 4)
    t0 = time.perf_counter()
    try:
        plans = {s: make_plan(part, gripper=gripper, rest_on="auto", scoring=s, density=item.density) for s in ("default", "seed")}
    except GripselectError as exc:
        row.update(status="error", reason=_first_line(exc))
        return row
    row["plan_s"] = round((time.perf_counter() - t0) / 2, 3)
    p = plans["default"]
    row["rests_on"] = ",".join(p.placement.faces) or p.placement.rest
    row["candidates"] = len(p.candidates)
    practical = [e for e in p.grips if e.practical and e.poses]
    row["practical"] = len(practical)
    t1 = time.perf_counter()
    sim = simulator(part, gripper, p.placement.part2world, item.density)
    row["model_s"] = round(time.perf_counter() - t1, 3)
    row["pieces"] = len(sim.pieces)
    row["pieces_from"] = sim.pieces_source
    cache: dict = {}
    tests: list = []

    def run(key, g2p, cand, opening, pre_opening, needed, test_gripper=None):
        if key not in cache:
            r = sim.run(g2p, opening=opening, pre_opening=pre_opening, candidate=cand.id, pose=key[1] if isinstance(key[1], int) else None,
                        force_needed=needed, faces=cand.faces)
            tests.append(r)
            cache[key] = r
        return cache[key]

    def test(plan, cid, index):
        pose = plan.grips[cid - 1].poses[index]
        needed = analytic_force(part, plan.candidate(cid), pose, gripper, item.density, p.placement.up, sim.settings.shake_accel)
        return run((id(plan), cid, index), pose.gripper2part, plan.candidate(cid), pose.opening, pose.pre_opening, needed)

    # the thesis' rule (the peers' baseline): its own filters, centred pads, from above
    thesis_plan = make_plan(part, gripper=gripper, rest_on="auto", scoring="seed", density=item.density, geometry=False)
    thesis = [run(("thesis", cid), g2p, thesis_plan.candidate(cid), thesis_plan.candidate(cid).width,
                  min(gripper.max_opening, thesis_plan.candidate(cid).width + 10.0), None)
              for cid, g2p in thesis_grasps(thesis_plan, TOP_K)]
    row["thesis"] = _method(thesis, [(r.candidate, None) for r in thesis]) if thesis else None
    if not practical:
        row["status"] = "refused"
        row["reason"] = "; ".join(p.selection.reasons)
        # is the refusal right?  the best grasp of the geometry alone (no mechanics, and
        # contacts as narrow as 0.01 mm at any pad pressure), simulated with the real
        # gripper at the real density
        relaxed = dataclasses.replace(gripper, min_contact_width=0.01, max_pressure=1e9)
        free = make_plan(part, gripper=relaxed, rest_on="auto", density=NO_MECHANICS_DENSITY)
        grasps = ranked_grasps(free, 1)
        if grasps:
            cid, index = grasps[0]
            r = test(free, cid, index)
            row["refusal_check"] = {"candidate": cid, "pose": index, "contact": [round(x, 3) for x in free.grips[cid - 1].poses[index].contact],
                                    **_brief(r)}
            row["refusal_right"] = not r.held
        else:
            row["refusal_check"] = None
            row["refusal_right"] = None  # not checked: no grasp the gripper can even reach
    else:
        row["status"] = "feasible"
        choices = {"default": ranked_grasps(plans["default"], TOP_K), "seed": ranked_grasps(plans["seed"], TOP_K),
                   "random": random_grasps(p, TOP_K, item.name)}
        for method, grasps in choices.items():
            plan = plans["seed"] if method == "seed" else p
            results = [test(plan, cid, index) for cid, index in grasps]
            row[method] = _method(results, grasps)
    row["tests"] = len(tests)
    row["test_times"] = [[round(r.wall_time, 4), round(r.cpu_time, 4)] for r in tests]
    for what in ("wall", "cpu"):
        vals = [getattr(r, f"{what}_time") for r in tests]
        row[f"test_{what}_s_mean"] = round(float(np.mean(vals)), 4) if vals else None
        row[f"test_{what}_s_max"] = round(float(np.max(vals)), 4) if vals else None
    if verbose:
        print(f"  {item.name}: {row['status']} ({row['tests']} tests, plan {row.get('plan_s')} s)", file=sys.stderr)
    return row


def _method(results, grasps) -> dict:
    return {
        "top1": bool(results[0].held),
        "top5": round(sum(r.held for r in results) / len(results), 4),
        "tested": len(results),
        "grasps": [{"candidate": c, "pose": i, **_brief(r)} for (c, i), r in zip(grasps, results)],
    }


def _brief(r) -> dict:
    d = r.to_dict()
    return {k: d[k] for k in ("held", "reason", "detail", "slip_mm", "rotation_deg", "force_needed_N")} | {
        "test_wall_s": round(r.wall_time, 4), "test_cpu_s": round(r.cpu_time, 4), "steps": r.steps}


# -- reporting --------------------------------------------------------------------------------

METHODS = ("default", "seed", "random", "thesis")


def summarise(rows: list[dict]) -> dict:
    out = {}
    for name in ("shared", "generated", "all"):
        sel = [r for r in rows if name == "all" or r["set"] == name]
        feas = [r for r in sel if r.get("status") == "feasible"]
        refused = [r for r in sel if r.get("status") == "refused"]
        s = {"parts": len(sel), "unreadable": sum(r.get("status") in ("unreadable", "error") for r in sel),
             "feasible": len(feas), "refused": len(refused),
             "refusals_confirmed": sum(r.get("refusal_right") is True for r in refused),
             "refusals_missed": sum(r.get("refusal_right") is False for r in refused),
             "refusals_unchecked": sum(r.get("refusal_right") is None for r in refused)}
        for m in METHODS:
            got = [r[m] for r in feas if r.get(m)]
            s[f"{m}_parts"] = len(got)
            s[f"{m}_top1"] = round(sum(x["top1"] for x in got) / len(feas), 4) if feas else None
            s[f"{m}_top5"] = round(float(np.sum([x["top5"] for x in got])) / len(feas), 4) if feas else None
        # the thesis' rule also picks on the parts gripselect refuses
        th = [r["thesis"] for r in sel if r.get("thesis")]
        s["thesis_top1_where_it_picks"] = round(sum(x["top1"] for x in th) / len(th), 4) if th else None
        s["thesis_picks"] = len(th)
        times = np.array([t for r in sel for t in r.get("test_times", [])]) if any(r.get("test_times") for r in sel) else np.zeros((0, 2))
        s["tests"] = int(len(times))
        for k, what in enumerate(("wall", "cpu")):
            col = times[:, k] if len(times) else None
            s[f"{what}_s_mean"] = round(float(col.mean()), 4) if col is not None else None
            s[f"{what}_s_p95"] = round(float(np.percentile(col, 95)), 4) if col is not None else None
            s[f"{what}_s_max"] = round(float(col.max()), 4) if col is not None else None
            s[f"{what}_over_target"] = int((col > TARGET_TEST_S).sum()) if col is not None else 0
        known = [r for r in sel if r.get("expected")]
        s["known_answers"] = len(known)
        s["known_answers_right"] = sum(_known_right(r) for r in known)
        out[name] = s
    return out


def _known_right(r: dict) -> bool:
    if r.get("expected") == "holds":
        return r.get("status") == "feasible" and r["default"]["top1"]
    if r.get("expected") == "none":
        return r.get("status") == "refused" and r.get("refusal_right") is not False
    return False


def targets(summary: dict) -> list[dict]:
    out = []
    for name in ("shared", "generated", "all"):
        s = summary[name]
        if s["default_top1"] is not None:
            out.append({"target": f"{name}: default top-1 ≥ {TARGET_TOP1:.0%} (parts with a feasible grasp)", "value": s["default_top1"],
                        "met": s["default_top1"] >= TARGET_TOP1})
            out.append({"target": f"{name}: default top-1 ≥ seed top-1", "value": [s["default_top1"], s["seed_top1"]],
                        "met": s["default_top1"] >= s["seed_top1"]})
    s = summary["all"]
    if s["cpu_s_max"] is not None:
        out.append({"target": f"every simulated test ≤ {TARGET_TEST_S:g} s (CPU time of the test)", "value": s["cpu_s_max"],
                    "met": s["cpu_s_max"] <= TARGET_TEST_S, "over": s["cpu_over_target"], "of": s["tests"],
                    "wall_max": s["wall_s_max"], "wall_over": s["wall_over_target"]})
    return out


def _mark(ok) -> str:
    return "[green]✓[/]" if ok else "[red]✗[/]"


def _cell(x) -> str:
    if not x:
        return "-"
    first = x["grasps"][0]
    return f"{_mark(x['top1'])} {x['top5']:.0%}" + ("" if x["top1"] else f" {first['reason']}")


def print_tables(rows, summary, goals, console) -> None:
    from rich import box
    from rich.table import Table

    t = Table(title=f"grasp success in the lift-and-shake test (top-1 ✓/✗, share of the top {TOP_K} that held)", box=box.SIMPLE_HEAD)
    for col in ("part", "set", "grips", "default", "seed", "random", "thesis rule", "ms/test", "note"):
        t.add_column(col, justify="right" if col in ("grips", "ms/test") else "left", overflow="fold")
    for r in rows:
        status = r.get("status")
        ms = "-" if r.get("test_cpu_s_mean") is None else f"{1000 * r['test_cpu_s_mean']:.0f}"
        if status == "feasible":
            t.add_row(r["part"], r["set"], f"{r['practical']}/{r['candidates']}", *(_cell(r.get(m)) for m in METHODS[:3]),
                      _cell(r.get("thesis")), ms, r.get("note", ""))
        elif status == "refused":
            chk = r.get("refusal_check")
            if chk is None:
                why = "no reachable grasp"
            elif chk["held"]:
                why = f"[red]missed: a {min(chk['contact']):.0%}-contact grasp held[/]"
            else:
                why = f"confirmed: {chk['reason']}"
            t.add_row(r["part"], r["set"], f"0/{r['candidates']}", f"refused ({why})", "", "", _cell(r.get("thesis")), ms,
                      (r.get("note", "") + " " + _short(r.get("reason", ""))).strip())
        else:
            t.add_row(r["part"], r["set"], "-", f"[yellow]{status}[/]", "", "", "", "-", _short(r.get("reason", "")))
    console.print(t)
    pct = lambda v: "-" if v is None else f"{v:.1%}"  # noqa: E731
    sec = lambda v: "-" if v is None else f"{v:.3f}"  # noqa: E731
    s = Table(title="success per part set (over the parts with a feasible grasp)", box=box.SIMPLE_HEAD)
    for col in ["set", "parts", "feasible"] + [f"{m} top-1" for m in METHODS] + [f"{m} top-{TOP_K}" for m in METHODS] + ["thesis top-1, all it picks"]:
        s.add_column(col, justify="left" if col == "set" else "right")
    for name, x in summary.items():
        s.add_row(name, str(x["parts"]), str(x["feasible"]), *(pct(x[f"{m}_top1"]) for m in METHODS),
                  *(pct(x[f"{m}_top5"]) for m in METHODS), f"{pct(x['thesis_top1_where_it_picks'])} of {x['thesis_picks']}")
    console.print(s)
    s = Table(title="refusals, known answers and time per simulated test", box=box.SIMPLE_HEAD)
    for col in ("set", "unreadable", "refused", "confirmed", "missed", "unchecked", "known answers right", "tests",
                "CPU s mean", "CPU s p95", "CPU s max", f"> {TARGET_TEST_S:g} s", "wall s mean", "wall s max"):
        s.add_column(col, justify="left" if col == "set" else "right")
    for name, x in summary.items():
        s.add_row(name, str(x["unreadable"]), str(x["refused"]), str(x["refusals_confirmed"]), str(x["refusals_missed"]),
                  str(x["refusals_unchecked"]), f"{x['known_answers_right']}/{x['known_answers']}", str(x["tests"]),
                  sec(x["cpu_s_mean"]), sec(x["cpu_s_p95"]), sec(x["cpu_s_max"]), str(x["cpu_over_target"]),
                  sec(x["wall_s_mean"]), sec(x["wall_s_max"]))
    console.print(s)
    for gl in goals:
        extra = f" ({gl['over']} of {gl['of']} tests over; wall clock max {gl['wall_max']} s, {gl['wall_over']} over)" if "over" in gl else ""
        console.print(f"{_mark(gl['met'])} {gl['target']}: {gl['value']}{extra}")


def _short(text: str, n: int = 90) -> str:
    text = text.replace("[", "(").replace("]", ")")
    return text if len(text) <= n else text[: n - 1] + "…"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help=f"only {len(QUICK)} of the shared parts (plus the generated ones)")
    ap.add_argument("--json", type=Path, help="also write the results as JSON here")
    ap.add_argument("--only", action="append", default=[], help="only parts whose name contains this (repeatable)")
    ap.add_argument("-v", "--verbose", action="store_true", help="progress on stderr")
    args = ap.parse_args(argv)
    from rich.console import Console

    from gripselect.devices import load_gripper
    from gripselect.sim import DEFAULT_SETTINGS

    console = Console(width=max(160, Console().width))
    gripper = load_gripper(GRIPPER_FILE)
    t0 = time.perf_counter()
    load_before = os.getloadavg()
    items = shared_items(args.quick) + generated_items()
    if args.only:
        items = [i for i in items if any(s in i.name for s in args.only)]
    rows = []
    for item in items:
        try:
            rows.append(run_item(item, gripper, args.verbose))
        except GripselectError as exc:  # a part the planner rejects: listed, not fatal
            rows.append({"part": item.name, "set": item.set, "status": "error", "reason": _first_line(exc)})
    summary = summarise(rows)
    goals = targets(summary)
    print_tables(rows, summary, goals, console)
    elapsed = time.perf_counter() - t0
    load_after = os.getloadavg()
    console.print(f"{len(rows)} parts in {elapsed:.0f} s on {os.cpu_count()} CPU(s); load average {load_before[0]:.1f} before, "
                  f"{load_after[0]:.1f} after (above 1, other work shared the CPUs: the CPU times are the better measure)")
    if args.json is not None:
        import mujoco

        doc = {"schema": "gripselect.bench.grasp_success/1", "quick": args.quick, "elapsed_s": round(elapsed, 1),
               "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "mujoco": mujoco.__version__,
                           "load_average": [round(load_before[0], 2), round(load_after[0], 2)]},
               "protocol": {"largest_side_mm": LARGEST_SIDE_MM, "density_kg_m3": ALUMINIUM, "rest_on": "auto", "top_k": TOP_K,
                            "seed": SEED, "gripper": gripper.summary()},
               "settings": DEFAULT_SETTINGS.to_dict(), "summary": summary, "targets": goals, "parts": rows}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(doc, indent=2, default=_json_default) + "\n", encoding="utf-8")
        console.print(f"wrote {args.json}")
    return 0


def _json_default(x):
    if isinstance(x, (np.floating,)):
        return float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    raise TypeError(type(x).__name__)


if __name__ == "__main__":
    sys.exit(main())
