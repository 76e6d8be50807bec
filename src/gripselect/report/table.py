"""Terminal output: the thesis' stage table (§6.3) and the candidate table, with rich."""

from __future__ import annotations

from rich import box
from rich.console import Console, Group
from rich.table import Table
from rich.text import Text


def clean(text) -> str:
    """Text from a file, safe for a terminal: control characters (ESC, BEL, …) shown as
    ``\\x1b`` escapes, never sent raw.  (Rich markup in it is neutralised by printing it
    as :class:`rich.text.Text` or with ``markup=False``.)"""
    return "".join(ch if ch.isprintable() or ch == " " else ch.encode("unicode_escape").decode("ascii")
                   for ch in str(text))


def _plain(text) -> Text:
    """A Text of file-derived words: no markup parsed, no control characters."""
    return Text(clean(text))

__all__ = ["stage_rows", "stage_table", "candidate_table", "devices_table", "inspect_table", "print_plan",
           "print_inspect", "NOT_EVALUATED"]

_MAX_LISTED = 12
#: how an unposed candidate (best-first posing stopped before it) is shown: never as a failure
NOT_EVALUATED = "not evaluated (best-first stopped)"


def _counts_line(counts: dict) -> str:
    order = ["solids", "shells", "faces", "loops", "edges", "surfaces", "curves", "points", "vertices", "triangles", "regions"]
    keys = [k for k in order if k in counts] + [k for k in counts if k not in order]
    return "\n".join(f"{counts[k]} {k}" for k in keys)


def stage_rows(plan) -> list[tuple[str, str]]:
    """(OPERATION, result) rows as in the thesis' trial table, as plain text."""
    part = plan.part
    rows = [("PARSER", _counts_line(dict(part.counts)))]
    lc = part.label_counts
    planar = sum(lc.values())
    facer = [f"{planar} planar faces"] + [f"{lc[k]} {k}" for k in ("x-y", "y-z", "z-x", "oblique") if lc[k] or k != "oblique"]
    other = {k: v for k, v in part.kind_counts.items() if k != "plane" and v}
    facer += [f"{v} {k}" for k, v in other.items()]
    rows.append(("FACER", "\n".join(facer)))
    cands = plan.candidates
    ext = [f"{len(cands)} g.c."]
    for c in cands[:_MAX_LISTED]:
        ext.append(f"{c.id}- {c.faces[0]} & {c.faces[1]}")
    if len(cands) > _MAX_LISTED:
        ext.append(f"… {len(cands) - _MAX_LISTED} more")
    scores = plan.grip_scores if plan.grips is not None else plan.clamp_scores
    if cands:
        vals = [scores[c.id].value for c in cands]
        ext.append(f"max g.i.={max(vals):.4g}")
        ext.append(f"min g.i.={min(vals):.4g}")
    rows.append(("EXTRACTOR", "\n".join(ext)))
    filt = []
    for label, evals in (("g.c.", plan.grips), ("c.c.", plan.clamps)):
        if evals is None:
            filt.append(f"{label} not filtered (no device)")
            continue
        by_code: dict[str, list[int]] = {}
        unposed = []
        for e in evals:
            for code in e.codes:
                by_code.setdefault(code, []).append(e.candidate)
            if e.pending:
                unposed.append(e.candidate)
        if not by_code and not unposed:
            filt.append(f"{label} all practical")
        elif not by_code:
            filt.append(f"{label} no failures among those evaluated")
        for code, ids in list(by_code.items()) + ([(NOT_EVALUATED, unposed)] if unposed else []):
            shown = ",".join(str(i) for i in ids[:_MAX_LISTED]) + ("…" if len(ids) > _MAX_LISTED else "")
            from ..constraints import SEED_CODES

            num = SEED_CODES.get(code)
            tag = f"({num}) {code}" if num else code
            filt.append(f"{label} #{shown} {tag}")
    rows.append(("FILTER", "\n".join(filt)))
    sel = plan.selection
    selrows = []
    if plan.clamps is not None:
        selrows.append(f"c.c.= #{sel.clamp}" if sel.clamp is not None else "c.c.= none")
    if plan.grips is not None:
        selrows.append(f"g.c.= #{sel.grip}" if sel.grip is not None else "g.c.= none")
    selrows.append(f"status: {sel.status}")
    if sel.skipped:
        selrows.append("conflict: " + "; ".join(f"#{cid} {why}" for cid, why in sel.skipped[:3]))
    rows.append(("SELECTOR", "\n".join(selrows)))
    return rows


def stage_table(plan) -> Table:
    t = Table(title=_plain(f"gripselect: {plan.part.name}"), box=box.SIMPLE_HEAVY, show_lines=True)
    t.add_column("OPERATION", style="bold", no_wrap=True)
    t.add_column(_plain(plan.part.name.upper() or "PART"))
    for op, text in stage_rows(plan):
        t.add_row(op, _plain(text))  # names from the file are data: no markup, no control characters
    return t


def best_first(plan) -> list:
    """The plan's candidates best first (as the terminal and the HTML report list them)."""
    scores = plan.grip_scores if plan.grips is not None else plan.clamp_scores
    grips = {e.candidate: e for e in plan.grips} if plan.grips is not None else {}
    clamps = {e.candidate: e for e in plan.clamps} if plan.clamps is not None else {}
    return _order(plan, scores, grips, clamps)


def _order(plan, scores, grips, clamps) -> list:
    """Candidates best first: practical (by score), then not evaluated (by the upper
    bound of their score), then failed (by id)."""
    def rank(c):
        evs = [e for e in (grips.get(c.id), clamps.get(c.id)) if e is not None]
        if not evs:
            return (3, 0.0, c.id)
        main = evs[0]
        if main.practical:
            return (0, -scores[c.id].value, c.id)
        if main.pending:
            return (1, -float(scores[c.id].breakdown.get("upper_bound", 0.0)), c.id)
        return (2, -scores[c.id].value, c.id)

    return sorted(plan.candidates, key=rank)


def _verdict(role: str, e, selected: bool) -> Text:
    """``grip: ok``, ``clamp: shallow_clamp, collision_part``, ``grip: not evaluated
    (best-first stopped)``: whole codes (the deciding one first), wrapped between words."""
    t = Text(f"{role}: ", style="dim")
    if e is None:
        return t.append("-", style="dim")
    if e.practical:
        t.append("ok", style="green")
    elif e.pending:
        t.append(NOT_EVALUATED, style="yellow")
    else:
        t.append(", ".join(e.codes), style="red")
    if selected:
        t.append(" ◀ selected", style="bold")
    return t


def candidate_table(plan, limit: int = 20) -> Table:
    """The candidates, best first, at most ``limit`` rows (all with limit=None).

    Nothing is cut at 80 columns: ids, faces, widths, axes and scores do not wrap, and
    the verdict column wraps only between whole failure codes."""
    t = Table(title="candidates (best first)", box=box.SIMPLE, padding=(0, 1), collapse_padding=True)
    t.add_column("#", justify="right", no_wrap=True)
    t.add_column("faces / kind", no_wrap=True)
    t.add_column("width mm", justify="right", no_wrap=True)
    t.add_column("axis", no_wrap=True)
    t.add_column("score", justify="right", no_wrap=True)
    t.add_column("grip / clamp", min_width=24, ratio=1, overflow="fold")
    scores = plan.grip_scores if plan.grips is not None else plan.clamp_scores
    grips = {e.candidate: e for e in plan.grips} if plan.grips is not None else {}
    clamps = {e.candidate: e for e in plan.clamps} if plan.clamps is not None else {}
    order = _order(plan, scores, grips, clamps)
    sel = plan.selection
    shown = order if limit is None else order[:limit]
    for c in shown:
        verdict = Text()
        if plan.grips is not None:
            verdict.append_text(_verdict("grip", grips.get(c.id), c.id == sel.grip))
        if plan.clamps is not None:
            if plan.grips is not None:
                verdict.append("\n")
            verdict.append_text(_verdict("clamp", clamps.get(c.id), c.id == sel.clamp))
        main = grips.get(c.id) or clamps.get(c.id)
        score = "-" if main is not None and main.pending else f"{scores[c.id].value:.4g}"
        t.add_row(str(c.id), f"{c.faces[0]} & {c.faces[1]}\n{c.kind}", f"{c.width:.2f}", _axis_text(c.axis),
                  score, verdict)
    if len(order) > len(shown):
        t.caption = f"{len(order) - len(shown)} more candidates: -v lists all; --json has everything"
    return t


def _grasp_lines(plan) -> list[str]:
    """The selected (or, with no_handover, the pick) grasp's contact: area per pad, the
    narrow width, and the grasp centre's distance from the centre of mass."""
    import numpy as np

    sel = plan.selection
    out = []
    for label, cid, idx in (("grip", sel.grip, sel.grip_pose), ("pick grip", sel.pick_grip, sel.pick_grip_pose)):
        if cid is None or idx is None or plan.grips is None:
            continue
        ev = plan.grips[cid - 1]
        if not ev.poses:
            continue
        pose = ev.poses[idx]
        areas = " and ".join(f"{float(p.area):.1f}" for p in pose.patches)
        widths = pose.details.get("contact_width_mm")
        d = float(np.linalg.norm(np.asarray(pose.gripper2part)[:3, 3] - plan.part.centroid))
        w = f", {min(widths):.1f} mm wide" if widths else ""
        out.append(f"{label} #{cid}: contact {areas} mm²{w}, {d:.1f} mm from the centre of mass, "
                   f"{pose.details.get('grip_force_N', 0):.0f} N per pad")
    return out


def _axis_text(axis) -> str:
    """'+x', '-y' for an axis along a coordinate axis, else '(.71,.71,0)' (no spaces:
    it never wraps)."""
    import numpy as np

    a = np.asarray(axis, dtype=float)
    k = int(np.argmax(np.abs(a)))
    if abs(abs(a[k]) - 1.0) < 1e-9:
        return ("+" if a[k] > 0 else "-") + "xyz"[k]

    def short(x):
        s = f"{x:.2f}".rstrip("0").rstrip(".")
        s = s.replace("0.", ".", 1) if s.startswith(("0.", "-0.")) else s
        return "0" if s in ("", "-0", "-", ".") else s

    return "(" + ",".join(short(x) for x in a) + ")"


def print_plan(plan, console: Console | None = None, *, verbose: bool = False) -> None:
    """The stage table, the candidates (the best 20; every one with ``verbose``, then also
    the seconds per stage), the selection's reasons and the notes."""
    console = console or Console()
    console.print(stage_table(plan))
    if plan.candidates:
        console.print(candidate_table(plan, limit=None if verbose else 20))
    if verbose and plan.timings:
        console.print("seconds per stage: " + ", ".join(f"{k} {v:.3g}" for k, v in plan.timings.items()),
                      markup=False, highlight=False)
    for reason in plan.selection.reasons:
        console.print(_plain(f"  {reason}"))
    for line in _grasp_lines(plan):
        console.print(_plain(f"  {line}"))
    for s in plan.selection.suggestions:
        console.print(_plain(f"  to fix: {s}"))
    for note in plan.notes:
        console.print(Text(clean(f"note: {note}"), style="yellow"))


def devices_table(devices, width: int = 80):
    """The built-in devices (a list of Gripper / Vise): a table whose names are never cut
    (they are what the user types), and the descriptions, under the table when the
    console is narrower than 120 columns.  Returns a renderable."""
    wide = width >= 120
    t = Table(title="built-in devices", box=box.SIMPLE_HEAVY)
    t.add_column("name", no_wrap=True, style="bold")
    t.add_column("kind", no_wrap=True)
    t.add_column("opening mm", no_wrap=True)
    t.add_column("contact mm")
    t.add_column("force N", justify="right", no_wrap=True)
    if wide:
        t.add_column("description", ratio=1)
    notes = []
    for d in devices:
        if d.kind == "gripper":
            contact, force = f"pad {d.pad_width:g} × {d.pad_height:g}", f"{d.grip_force:g}"
        else:
            contact, force = f"jaw {d.jaw_width:g} × {d.jaw_height:g}", f"{d.clamp_force:g}"
        row = [d.name, d.kind, f"{d.min_opening:g}–{d.max_opening:g}", contact, force]
        t.add_row(*row, *([d.description] if wide else []))
        notes.append(Text.assemble((d.name, "bold"), f": {d.description}"))
    return t if wide else Group(t, *notes)


def inspect_table(part) -> Table:
    t = Table(title=_plain(f"{part.name} ({part.format}, {part.units})"), box=box.SIMPLE_HEAVY, show_lines=True)
    t.add_column("OPERATION", style="bold")
    t.add_column("result")
    t.add_row("PARSER", _plain("\n".join([_counts_line(dict(part.counts)), *_file_labels(part)])))
    lc = part.label_counts
    lines = [f"{sum(lc.values())} planar faces"] + [f"{lc[k]} {k}" for k in ("x-y", "y-z", "z-x", "oblique")]
    lines.append("faces by surface: " + ", ".join(f"{v} {k}" for k, v in part.surface_type_counts.items()))
    rows = part.summary()
    lines.append(f"volume {rows['volume_mm3']:.6g} mm³, centroid ({', '.join(f'{x:.4g}' for x in rows['centroid_mm'])}) mm")
    lo, hi = rows["bounds_mm"]
    lines.append("size " + " × ".join(f"{h - l:.4g}" for l, h in zip(lo, hi)) + " mm")
    t.add_row("FACER", _plain("\n".join(lines)))
    return t


def _file_labels(part, most: int = 6) -> list[str]:
    """The face colours and face names the file gives (STEP), for ``inspect``: what
    ``--expose-color`` can name."""
    def faces(names):
        return ", ".join(names) if len(names) <= most else ", ".join(names[:most]) + f", … ({len(names)} faces)"

    out = []
    colors = sorted((k, v) for k, v in part.entities.items() if k.startswith("#"))
    if colors:
        out.append("face colours (--expose-color):")
        out += [f"  {c} {faces(list(v))}" for c, v in colors]
    named = [f"{f.name} {f.cad_name}" for f in part.faces if f.cad_name]
    if named:
        out.append("named faces: " + faces(named))
    return out


def print_inspect(part, console: Console | None = None) -> None:
    console = console or Console()
    console.print(inspect_table(part))
    for w in part.warnings:
        console.print(Text(clean(f"note: {w}"), style="yellow"))


def verification_table(results) -> Table:
    """The simulated grasp tests (:class:`gripselect.sim.VerifyResult`, best grasp first)
    as a table: verdict, slip and rotation of the part in the hand, the force per pad
    used and the force the mechanics say is needed; why, in words, under the table."""
    t = Table(title="lift-and-shake simulation (MuJoCo)", box=box.SIMPLE, caption_justify="left")
    for col in ("#", "grip", "pose", "result", "slip mm", "turn °", "force N", "needs N"):
        t.add_column(col, justify="left" if col == "result" else "right")

    def num(x, fmt="{:.2f}"):
        return "-" if x is None else fmt.format(x)

    lines = []
    for i, r in enumerate(results, 1):
        verdict = Text("held", style="green") if r.held else Text(r.reason, style="red")
        t.add_row(str(i), "-" if r.candidate is None else f"#{r.candidate}", "-" if r.pose is None else str(r.pose), verdict,
                  num(r.slip_mm), num(r.rotation_deg), num(r.force, "{:g}"), num(r.force_needed, "{:.3g}"))
        lines.append(f"{i}: {r.detail}")
    t.caption = "\n".join(lines) if lines else "no grasp to test: the plan has no feasible grip"
    return t
