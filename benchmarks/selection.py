"""How often does gripselect select a grip and a clamp, and are its refusals right? (issue 13)

Run from the repository root::

    .venv/bin/python benchmarks/selection.py [--quick] [--jobs 2] [--no-verify] [--json out/selection.json]

Runs: every readable part of ``../shared/parts`` plus a 50-part sample of
``../shared/catalog/mfcad`` (every 8th file), with every built-in gripper × vise pair
whose openings admit the part (some candidate is within the gripper's opening and some
within the vise's), each part resting on ``--rest-on auto``, aluminium.

For each run it reports the status (``ok``, ``no_grip``, ``no_clamp``, ``no_handover``)
and the deciding reason (the most common failure code of the infeasible side, or what
stopped the hand-over).  For each ``no_grip`` (with the verification, the default) it
checks the refusal in MuJoCo: it plans again with the contact and mechanics rules
relaxed (contacts down to 0.01 mm wide at any pressure, a negligible density), takes
that plan's best grasp, and runs the project's lift-and-shake test with the real
gripper at the real density.  If it holds, the refusal was false; such runs are listed
by name.

Targets (reported, not asserted): no false refusal; a full selection on ≥ 80 % of the
runs where a grip and a clamp each exist on their own (``ok`` / (``ok`` +
``no_handover``)); the grasp success of the selected grasps is measured by
``benchmarks/grasp_success.py``.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import json
import os
import sys
import time
from multiprocessing import get_context
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
PARTS = SHARED / "parts"
CATALOG = SHARED / "catalog" / "mfcad"
ALUMINIUM = 2700.0
#: a density that makes every grasp hold analytically: plans the geometry alone
NO_MECHANICS_DENSITY = 1e-3
SAMPLE_EVERY = 8  # 400 MFCAD parts → 50

_PARTS: dict = {}


def _part(path: str):
    from gripselect.readers import read_part

    if path not in _PARTS:
        _PARTS.clear()
        _PARTS[path] = read_part(path)
    return _PARTS[path]


def _admits(part, device) -> bool:
    from gripselect.planner import _memo
    from gripselect.extract import CANDIDATE_KINDS, extract
    from gripselect.tolerances import DEFAULT_TOLERANCES as tol

    cands, _ = _memo(part, ("candidates", tol, None), lambda: (tuple(extract(part, tol, kinds=CANDIDATE_KINDS)), {}))
    return any(device.min_opening - 1e-9 <= c.width <= device.max_opening + 1e-9 for c in cands)


def _deciding(p) -> str:
    s = p.selection
    if s.status == "ok":
        return "-"
    if s.status == "no_handover":
        text = " ".join(why for _, why in s.skipped) + " " + " ".join(s.reasons)
        for code, key in (("handover_patches", "contact patches"), ("handover_bodies", "hits the vise"),
                          ("shares_face", "shares face")):
            if key in text:
                return code
        return "no_handover"
    evs = p.grips if s.status == "no_grip" else p.clamps
    codes = collections.Counter(f.code for e in (evs or ()) for f in e.failures[:1])
    return codes.most_common(1)[0][0] if codes else "no_candidates"


#: refusals by a device's rating, not by physics: a grasp that holds in simulation is
#: still rightly refused when the part is heavier than the gripper's rated payload
RATINGS = {"overload"}


def _check_refusal(part, gripper, real) -> dict:
    """The best grasp of the geometry alone, simulated with the real gripper at the real
    density: held → the refusal was false, unless the real plan refused that candidate
    by a rating (its payload) only.  ``codes``: why the real plan refused it."""
    from gripselect import plan
    from gripselect.sim import analytic_force, plan_grasps, simulator

    relaxed = dataclasses.replace(gripper, min_contact_width=0.01, max_pressure=1e9)
    free = plan(part, gripper=relaxed, rest_on="auto", density=NO_MECHANICS_DENSITY)
    grasps = plan_grasps(free, 1)
    if not grasps:
        return {"checked": True, "held": False, "why": "no grasp even with the rules relaxed"}
    cid, index = grasps[0]
    cand = free.candidate(cid)
    pose = free.grips[cid - 1].poses[index]
    sim = simulator(part, gripper, free.placement.part2world, ALUMINIUM)
    needed = analytic_force(part, cand, pose, gripper, ALUMINIUM, free.placement.up, sim.settings.shake_accel)
    r = sim.run(pose.gripper2part, opening=pose.opening, pre_opening=pose.pre_opening, candidate=cid, pose=index,
                force_needed=needed, faces=cand.faces)
    codes = sorted(set(real.grips[cid - 1].codes)) if real.grips and cid <= len(real.grips) else []
    rated = bool(codes) and set(codes) <= RATINGS
    return {"checked": True, "held": bool(r.held), "false": bool(r.held) and not rated, "rated": bool(r.held) and rated,
            "candidate": cid, "faces": list(cand.faces), "reason": r.reason, "codes": codes}


def run_one(task: dict) -> dict:
    from gripselect import plan
    from gripselect.devices import load_gripper, load_vise
    from gripselect.errors import GripselectError

    row = dict(task)
    t0 = time.perf_counter()
    try:
        part = _part(task["path"])
        g, v = load_gripper(task["gripper"]), load_vise(task["vise"])
        if not (_admits(part, g) and _admits(part, v)):
            row.update(status="not_admitted")
            return row
        p = plan(part, gripper=g, vise=v, rest_on="auto", suggest=False)
        row.update(status=p.selection.status, deciding=_deciding(p), seconds=round(time.perf_counter() - t0, 3))
        if p.selection.status == "no_grip" and task.get("verify"):
            try:
                row["refusal"] = _check_refusal(part, g, p)
            except Exception as exc:  # a simulator failure is reported, not fatal
                row["refusal"] = {"checked": False, "error": f"{type(exc).__name__}: {exc}"[:200]}
    except GripselectError as exc:
        row.update(status="unreadable", deciding=str(exc).splitlines()[0][:120])
    except Exception as exc:
        row.update(status="error", deciding=f"{type(exc).__name__}: {exc}"[:160])
    return row


def tasks(quick: bool, verify: bool) -> list[dict]:
    from gripselect.devices import Gripper, Vise, builtin_devices, load_device
    from gripselect.readers import FORMATS

    devs = [load_device(n) for n in sorted(builtin_devices())]
    grippers = [d.name for d in devs if isinstance(d, Gripper)]
    vises = [d.name for d in devs if isinstance(d, Vise)]
    parts = sorted(p for p in PARTS.iterdir() if p.suffix.lower() in FORMATS) if PARTS.is_dir() else []
    sample = sorted(CATALOG.glob("*.step"))[::SAMPLE_EVERY] if CATALOG.is_dir() else []
    if quick:
        parts, sample = sorted(parts, key=lambda p: p.stat().st_size)[:6], sample[:6]
        grippers, vises = [g for g in grippers if g in ("robotiq-2f85", "cdws-gripper")], vises[:2]
    out = []
    for path, kind in [(p, "shared") for p in parts] + [(p, "mfcad") for p in sample]:
        for g in grippers:
            for v in vises:
                out.append({"path": str(path), "part": path.name, "set": kind, "gripper": g, "vise": v, "verify": verify})
    return out


def main(argv=None) -> int:
    from rich.console import Console
    from rich.table import Table

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="6 shared parts, 6 MFCAD parts, 2 grippers × 2 vises")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--no-verify", action="store_true", help="skip the MuJoCo check of the refusals")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    work = tasks(args.quick, not args.no_verify)
    # one part's runs go to one worker in a row (its Part is read once)
    t0 = time.perf_counter()
    rows = []
    with get_context("fork").Pool(max(1, args.jobs), maxtasksperchild=200) as pool:
        for i, row in enumerate(pool.imap(run_one, work, chunksize=6), 1):
            rows.append(row)
            if i % 25 == 0:
                print(f"  {i} of {len(work)} runs", file=sys.stderr, flush=True)
    wall = time.perf_counter() - t0
    console = Console(width=160)
    counted = [r for r in rows if r["status"] in ("ok", "no_grip", "no_clamp", "no_handover")]
    table = Table(title=f"status per part set ({len(counted)} runs of {len(rows)}; the rest not admitted or unreadable)")
    for col in ("set", "runs", "ok", "no_grip", "no_clamp", "no_handover", "full selection where both exist"):
        table.add_column(col, justify="left" if col == "set" else "right")
    summary: dict = {}
    for kind in ("shared", "mfcad", "all"):
        rs = [r for r in counted if kind == "all" or r["set"] == kind]
        c = collections.Counter(r["status"] for r in rs)
        both = c["ok"] + c["no_handover"]
        rate = c["ok"] / both if both else None
        summary[kind] = {"runs": len(rs), **{s: c[s] for s in ("ok", "no_grip", "no_clamp", "no_handover")},
                         "full_selection_rate": rate}
        table.add_row(kind, str(len(rs)), str(c["ok"]), str(c["no_grip"]), str(c["no_clamp"]), str(c["no_handover"]),
                      "-" if rate is None else f"{100 * rate:.0f} % of {both}")
    console.print(table)
    reasons = collections.Counter((r["status"], r.get("deciding")) for r in counted if r["status"] != "ok")
    t = Table(title="deciding reasons")
    for col in ("status", "reason", "runs"):
        t.add_column(col)
    for (st, why), n in reasons.most_common():
        t.add_row(st, str(why), str(n))
    console.print(t)
    checked = [r for r in counted if r.get("refusal", {}).get("checked")]
    false = [r for r in checked if r["refusal"].get("false")]
    rated = [r for r in checked if r["refusal"].get("rated")]
    t = Table(title=f"refusals checked in MuJoCo: {len(checked)}; false refusals (the relaxed best grasp held): "
                    f"{len(false)}; held but over the gripper's rated payload (a right refusal): {len(rated)}")
    for col in ("part", "gripper", "vise", "held grasp", "refused in the real plan by"):
        t.add_column(col)
    for r in false:
        t.add_row(r["part"], r["gripper"], r["vise"],
                  f"#{r['refusal'].get('candidate')} {'/'.join(r['refusal'].get('faces', []))}",
                  ", ".join(r["refusal"].get("codes") or ["(not refused)"]))
    console.print(t)
    goals = [
        ("no false refusal", len(false), len(false) == 0),
        ("full selection where a grip and a clamp each exist ≥ 80 %", summary["all"]["full_selection_rate"],
         (summary["all"]["full_selection_rate"] or 0) >= 0.8),
    ]
    t = Table(title=f"targets ({wall:.0f} s on {args.jobs} workers, load {os.getloadavg()[0]:.2f})")
    for col in ("target", "value", "met"):
        t.add_column(col)
    for name, value, met in goals:
        t.add_row(name, "-" if value is None else (f"{100 * value:.0f} %" if isinstance(value, float) else str(value)),
                  str(met))
    console.print(t)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"schema": "gripselect.selection-bench/1", "summary": summary, "rows": rows,
                                         "false_refusals": false, "rated_refusals": rated, "seconds": wall},
                                        indent=1, default=str) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
