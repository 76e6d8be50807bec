"""Catalog summaries: what a batch's ``results.jsonl`` says, part by part.

``gripselect summary results.jsonl`` prints one row per part (its status and the
*deciding* reason: the one code that decided it), the counts of statuses and deciding
reasons, and writes ``--csv`` and ``--html`` (plots of statuses, deciding reasons, time
per part and grip widths, and a thumbnail per part linking to its report when there is
one).

The deciding reason of a part:

- ``no_grip`` / ``no_clamp``: the infeasible device's *best refused candidate* is the one
  with the fewest distinct failure codes (it came closest), then the largest contact
  overlap, then the lowest id; its first failure code (the first filter it failed) is
  the reason.  When that device had practical candidates, none of which works with the
  other device, the reason is ``interference``; without candidates, ``no_candidates``.
- ``no_handover`` (practical grips and clamps, but no grip works with the selected
  clamp): the best grip passed over decides; its code says what stopped it
  (``handover_patches``: its pads too near the jaws' patches, ``handover_bodies``: the
  gripper hits the vise, ``shares_face``), else ``no_handover``.
- ``error``: the error type (``ReadError``, …); ``timeout`` / ``memory``: the status;
  ``crashed``: the signal.
- ``ok``: none.

The same rule picks the candidate the PNG of a refused part shows
(:func:`best_refused`).
"""

from __future__ import annotations

import csv
import io
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Mapping, Sequence

from .errors import UsageError

__all__ = [
    "SUMMARY_SCHEMA",
    "PartRow",
    "best_refused",
    "best_refused_of_plan",
    "deciding_reason",
    "compact_plan",
    "read_records",
    "part_rows",
    "summary_table",
    "counts_tables",
    "rows_csv",
    "summary_html",
]

#: the ``schema`` of a compact plan in a batch record (``--full`` keeps gripselect.plan/1)
SUMMARY_SCHEMA = "gripselect.plan-summary/1"
_FAILED = ("error", "timeout", "memory", "crashed")


def _plans(doc) -> list[dict]:
    """The plan documents of a record's ``plan`` (plan/1, plans/1 or their summaries)."""
    if not isinstance(doc, Mapping):
        return []
    if "plans" in doc:
        return [p for p in doc.get("plans") or [] if isinstance(p, Mapping)]
    return [doc]


def best_refused(doc: Mapping, side: str) -> dict | None:
    """The best refused candidate of one device in a plan/1 document: the one with the
    fewest distinct failure codes, then the largest overlap, then the lowest id.

    side : ``grip`` or ``clamp``.
    Returns ``{"candidate", "faces", "code", "message", "codes"}`` (its first failure
    is the code), or None when no candidate of that side failed.
    """
    refused = []
    for c in doc.get("candidates") or []:
        ev = c.get(side) or {}
        fails = ev.get("failures") or []
        if fails:
            codes = list(dict.fromkeys(f.get("code", "?") for f in fails))
            refused.append((len(codes), -float(c.get("overlap_area_mm2") or 0.0), int(c.get("id", 0)), c, fails, codes))
    if not refused:
        return None
    *_, c, fails, codes = min(refused, key=lambda r: r[:3])
    return {"candidate": c.get("id"), "faces": list(c.get("faces") or []), "code": fails[0].get("code", "?"),
            "message": fails[0].get("message", ""), "codes": codes}


def best_refused_of_plan(plan, side: str) -> dict | None:
    """:func:`best_refused` for a :class:`~gripselect.planner.Plan` (no JSON needed)."""
    evals = plan.grips if side == "grip" else plan.clamps
    if evals is None:
        return None
    mini = {"candidates": [{"id": c.id, "faces": list(c.faces), "overlap_area_mm2": c.overlap_area,
                            side: {"failures": [f.to_dict() for f in e.failures]}}
                           for c, e in zip(plan.candidates, evals)]}
    return best_refused(mini, side)


#: what stopped a hand-over (status ``no_handover``), by the words of the skipped grip's reason
_HANDOVER_CODES = (("contact patches", "handover_patches"), ("hits the vise", "handover_bodies"),
                   ("collide with the vise", "handover_bodies"), ("shares face", "shares_face"))


def _handover_reason(doc: Mapping) -> dict:
    """``no_handover``: practical grips and clamps, but no grip works with the clamp; the
    best grip passed over (the first ``selection.skipped``) decides, with the code of
    what stopped it."""
    sel = doc.get("selection") or {}
    skipped = [x for x in sel.get("skipped") or [] if isinstance(x, Mapping)]
    if not skipped:
        return {"code": "no_handover", "candidate": None, "faces": None,
                "message": "; ".join(sel.get("reasons") or []) or "no grip works with the clamp"}
    first = skipped[0]
    why = str(first.get("reason") or "")
    code = next((c for words, c in _HANDOVER_CODES if words in why), "no_handover")
    cid = first.get("candidate")
    faces = next((c.get("faces") for c in doc.get("candidates") or [] if c.get("id") == cid), None)
    return {"code": code, "candidate": cid, "faces": list(faces) if faces else None, "message": why}


def deciding_reason(record_or_plan: Mapping, status: str | None = None) -> dict | None:
    """The one reason that decided a part (see the module's docstring).

    record_or_plan : a batch record (``gripselect.batch/1``), or a plan/1 document with
        ``status`` given.
    Returns ``{"code", "candidate", "faces", "message"}`` (candidate and faces None when
    no candidate decided it), or None for a part that was planned ``ok``.
    """
    rec = record_or_plan
    if status is None:
        status = rec.get("status")
        plans = _plans(rec.get("plan"))
        if status in _FAILED:
            code = status if status in ("timeout", "memory") else str(rec.get("error_type") or status)
            return {"code": code, "candidate": None, "faces": None, "message": str(rec.get("error") or "")}
    else:
        plans = _plans(rec)
    if status not in ("no_grip", "no_clamp", "no_handover"):
        return None
    doc = plans[0] if plans else {}
    if doc.get("schema") == SUMMARY_SCHEMA:
        return doc.get("deciding")
    if status == "no_handover":
        return _handover_reason(doc)
    side = "grip" if status == "no_grip" else "clamp"
    cands = doc.get("candidates") or []
    if not cands:
        return {"code": "no_candidates", "candidate": None, "faces": None, "message": "no pair of opposite faces"}
    practical = [c for c in cands if (c.get(side) or {}).get("practical")]
    reasons = (doc.get("selection") or {}).get("reasons") or []
    if practical:
        return {"code": "interference", "candidate": practical[0].get("id"), "faces": practical[0].get("faces"),
                "message": reasons[-1] if reasons else "every practical candidate interferes with the other device"}
    best = best_refused(doc, side)
    if best is None:
        return {"code": "not_evaluated", "candidate": None, "faces": None,
                "message": "no candidate was evaluated (best-first stopped)"}
    return {k: best[k] for k in ("code", "candidate", "faces", "message")}


def _chosen(sel: Mapping | None, cands: Mapping[int, Mapping]) -> dict | None:
    if not sel or sel.get("candidate") is None:
        return None
    c = cands.get(sel["candidate"], {})
    out = {"candidate": sel["candidate"], "faces": sel.get("faces") or c.get("faces"),
           "width_mm": c.get("width_mm"), "kind": c.get("kind"), "score": c.get("score")}
    if "pose" in sel:
        out["pose"] = sel["pose"]
    return out


def _status_counts(cands, side) -> dict:
    n = Counter()
    codes = Counter()
    for c in cands:
        ev = c.get(side)
        if not ev:
            continue
        st = ev.get("status") or ("practical" if ev.get("practical") else "failed")
        n[st] += 1
        codes.update(list(dict.fromkeys(f.get("code", "?") for f in ev.get("failures") or [])))
    return {"practical": n["practical"], "failed": n["failed"], "not_evaluated": n["not_evaluated"],
            "codes": dict(codes.most_common())}


def compact_plan(doc: Mapping) -> dict:
    """A batch record's compact plan (``gripselect.plan-summary/1``, a few KB): the part,
    the selection with its poses, the deciding reason, counts of candidates by status
    and failure code per device, and the notes (the record has the timings).  A ``gripselect.plans/1``
    document (``--rest-on all``) becomes ``{"schema": "gripselect.plans-summary/1",
    "plans": [one summary per stable pose]}``.  Returns a new dict."""
    if "plans" in doc:
        return {"schema": "gripselect.plans-summary/1", "plans": [compact_plan(p) for p in doc.get("plans") or []]}
    cands = doc.get("candidates") or []
    by_id = {c.get("id"): c for c in cands}
    sel = doc.get("selection") or {}
    part = doc.get("part") or {}
    devices = doc.get("devices") or {}
    setup = doc.get("setup") or {}
    status = sel.get("status")
    return {
        "schema": SUMMARY_SCHEMA,
        "part": {k: part.get(k) for k in ("name", "format", "units", "volume_mm3", "centroid_mm", "bounds_mm", "counts")},
        "devices": {k: (d or {}).get("name") for k, d in devices.items()},
        "setup": {k: setup.get(k) for k in ("rest_on", "expose", "resting_faces", "rest_probability", "material",
                                            "density_kg_m3", "part2world")},
        "selection": {"status": status, "grip": _chosen(sel.get("grip"), by_id), "clamp": _chosen(sel.get("clamp"), by_id),
                      "reasons": list(sel.get("reasons") or [])},
        "deciding": deciding_reason(doc, status),
        "candidates": {"total": len(cands),
                       **{side: _status_counts(cands, side) for side, dev in (("grip", "gripper"), ("clamp", "vise"))
                          if devices.get(dev)}},
        "notes": list(doc.get("notes") or []),
    }


# -- reading a batch output -------------------------------------------------------------------------


@dataclass(frozen=True)
class PartRow:
    """One part of a batch output: path, status, deciding reason (code, candidate,
    message), the selected grip's width (mm), seconds, and the selected candidates."""

    path: str
    name: str
    status: str
    reason: str
    reason_candidate: int | None
    reason_message: str
    seconds: float | None
    grip: int | None
    grip_width_mm: float | None
    clamp: int | None
    #: the part's report and picture as the batch wrote them (``batch --reports``), or None
    report_html: str | None = None
    report_png: str | None = None


def read_records(path: str | Path) -> tuple[list[dict], int]:
    """The records of a batch output, the last one per part path (a rerun's record
    replaces the earlier one), in the order first seen; and the count of lines that are
    not batch records.  Raises UsageError when the file is missing or holds no record."""

    import os

    from .gate import check_regular

    p = Path(path)
    if not os.path.lexists(p):
        raise UsageError(f"{path}: no such batch output (a JSONL file written by `gripselect batch -o`)")
    # the input gate: a pipe, a device, a folder or a link loop is named as such, never read
    check_regular(p, "batch output (a JSONL file written by `gripselect batch -o`)", UsageError)
    records: dict[str, dict] = {}
    bad = 0
    from .batch import iter_records

    with open(p, "r", encoding="utf-8", errors="replace") as fh:
        for rec in iter_records(fh):
            if rec is None:
                bad += 1
                continue
            records.pop(str(rec.get("path")), None)
            records[str(rec.get("path"))] = rec
    if not records:
        raise UsageError(f"{path}: no gripselect.batch/1 records ({bad} other line(s))")
    return list(records.values()), bad


def _selected(rec: Mapping, role: str) -> tuple[int | None, float | None]:
    plans = _plans(rec.get("plan"))
    if not plans:
        return None, None
    doc = plans[0]
    s = (doc.get("selection") or {}).get(role) or {}
    cid = s.get("candidate")
    if cid is None:
        return None, None
    width = s.get("width_mm")
    if width is None:
        width = next((c.get("width_mm") for c in doc.get("candidates") or [] if c.get("id") == cid), None)
    return cid, width


def part_rows(records: Iterable[Mapping]) -> list[PartRow]:
    """One :class:`PartRow` per record."""
    rows = []
    for rec in records:
        why = deciding_reason(rec) or {}
        grip, width = _selected(rec, "grip")
        clamp, _ = _selected(rec, "clamp")
        path = str(rec.get("path"))
        written = rec.get("reports") if isinstance(rec.get("reports"), Mapping) else {}
        rows.append(PartRow(path=path, name=Path(path).name, status=str(rec.get("status")), reason=why.get("code") or "",
                            reason_candidate=why.get("candidate"), reason_message=why.get("message") or "",
                            seconds=rec.get("seconds"), grip=grip, grip_width_mm=width, clamp=clamp,
                            report_html=written.get("html"), report_png=written.get("png")))
    return rows


# -- outputs ------------------------------------------------------------------------------------------


def summary_table(rows: Sequence[PartRow]):
    """A rich table, one row per part: name, status, deciding reason (whole), seconds.
    Codes never wrap; long file names fold."""
    from rich import box
    from rich.table import Table
    from rich.text import Text

    t = Table(title=f"{len(rows)} parts", box=box.SIMPLE)
    t.add_column("part", overflow="fold", ratio=1)
    t.add_column("status", no_wrap=True)
    t.add_column("deciding reason", no_wrap=True)
    t.add_column("s", justify="right", no_wrap=True)
    style = {"ok": "green", "no_grip": "yellow", "no_clamp": "yellow", "no_handover": "yellow"}
    for r in rows:
        why = r.reason + (f" (#{r.reason_candidate})" if r.reason_candidate is not None else "")
        t.add_row(r.name, Text(r.status, style=style.get(r.status, "red")), why,
                  "-" if r.seconds is None else f"{r.seconds:.1f}")
    return t


def counts_tables(rows: Sequence[PartRow]) -> list:
    """Rich tables: parts per status, and parts per deciding reason."""
    from rich import box
    from rich.table import Table

    from .batch import STATUSES

    n = len(rows)
    st = Counter(r.status for r in rows)
    t = Table(title="parts by status", box=box.SIMPLE)
    t.add_column("status", no_wrap=True)
    t.add_column("parts", justify="right")
    t.add_column("share", justify="right")
    for s in list(STATUSES) + sorted(set(st) - set(STATUSES)):
        if st.get(s):
            t.add_row(s, str(st[s]), f"{100.0 * st[s] / n:.1f} %")
    out = [t]
    reasons = Counter(r.reason for r in rows if r.reason)
    if reasons:
        r = Table(title="deciding reasons (one per part)", box=box.SIMPLE)
        r.add_column("reason", no_wrap=True)
        r.add_column("parts", justify="right")
        for code, k in reasons.most_common():
            r.add_row(code, str(k))
        out.append(r)
    return out


CSV_COLUMNS = ("path", "name", "status", "deciding_reason", "deciding_candidate", "deciding_message", "seconds",
               "grip", "grip_width_mm", "clamp")


def rows_csv(rows: Sequence[PartRow]) -> str:
    """The rows as CSV text (a header, then one line per part)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for r in rows:
        w.writerow([r.path, r.name, r.status, r.reason, "" if r.reason_candidate is None else r.reason_candidate,
                    r.reason_message, "" if r.seconds is None else f"{r.seconds:.3f}", "" if r.grip is None else r.grip,
                    "" if r.grip_width_mm is None else f"{r.grip_width_mm:.4g}", "" if r.clamp is None else r.clamp])
    return buf.getvalue()


def _report_files(row: PartRow, reports: Path | None) -> tuple[Path | None, Path | None]:
    """(report.html, picture.png) for a part: the files its record names (``batch
    --reports``), else ``<stem>.html`` / ``<stem>.png`` (also ``<stem>-report.html``) in
    ``reports`` or beside the part file."""
    stem = Path(row.path).stem
    html = Path(row.report_html) if row.report_html and Path(row.report_html).is_file() else None
    png = Path(row.report_png) if row.report_png and Path(row.report_png).is_file() else None
    for folder in [d for d in (reports, Path(row.path).parent) if d is not None]:
        for name in (f"{stem}.html", f"{stem}-report.html"):
            if html is None and (folder / name).is_file():
                html = folder / name
        if png is None and (folder / f"{stem}.png").is_file():
            png = folder / f"{stem}.png"
    return html, png


THUMB_PX = 320  # the width of a part's thumbnail on the summary page


def _thumbnail(png: Path) -> bytes:
    """The PNG at most THUMB_PX wide (the pictures are 1600 px: a catalog page of full
    pictures would weigh ~200 KB a part), or the file as it is when pillow is missing."""
    data = png.read_bytes()
    try:
        from PIL import Image
    except ImportError:
        return data
    try:
        with Image.open(io.BytesIO(data)) as img:
            if img.width <= THUMB_PX:
                return data
            img.thumbnail((THUMB_PX, THUMB_PX * img.height // max(img.width, 1) + 1))
            buf = io.BytesIO()
            img.save(buf, format="PNG", optimize=True)
            return buf.getvalue()
    except OSError:  # not a picture pillow can read: show it as it is
        return data


def summary_html(rows: Sequence[PartRow], *, title: str = "gripselect catalog", reports: Path | None = None,
                 base: Path | None = None) -> str:
    """One self-contained HTML page: plots (statuses, deciding reasons, seconds per part,
    grip widths; plotly, inlined) and a table of the parts with a thumbnail of each
    part's picture linking to its report, when ``reports`` (or the part's folder) holds
    them.  Links are relative to ``base`` (the page's folder) when given.

    Raises MissingExtraError without plotly (``install gripselect[report] for summary --html``)."""
    import base64
    import html as _h
    import os

    from .extras import require
    from .report.html import _script_json

    get_plotlyjs = require("plotly.offline", "report", "summary --html").get_plotlyjs
    st = Counter(r.status for r in rows)
    reasons = Counter(r.reason for r in rows if r.reason)
    timed = [r for r in rows if r.seconds is not None]
    widths = [r.grip_width_mm for r in rows if r.grip_width_mm is not None]
    figs = {
        "statuses": {"data": [{"type": "bar", "x": list(st), "y": list(st.values())}],
                     "layout": {"title": {"text": "parts by status"}, "yaxis": {"title": {"text": "parts"}}}},
        "reasons": {"data": [{"type": "bar", "orientation": "h", "y": [k for k, _ in reasons.most_common()][::-1],
                              "x": [v for _, v in reasons.most_common()][::-1]}],
                    "layout": {"title": {"text": "deciding reasons (one per part)"}, "xaxis": {"title": {"text": "parts"}},
                               "margin": {"l": 160}}},
        "seconds": {"data": [{"type": "bar", "x": [r.name for r in timed], "y": [r.seconds for r in timed],
                              "marker": {"color": ["#009e73" if r.status == "ok" else "#d55e00" for r in timed]}}],
                    "layout": {"title": {"text": "seconds per part"}, "yaxis": {"title": {"text": "s"}}}},
        "widths": {"data": [{"type": "histogram", "x": widths, "nbinsx": 20}],
                   "layout": {"title": {"text": "selected grip widths"}, "xaxis": {"title": {"text": "mm"}},
                              "yaxis": {"title": {"text": "parts"}}}},
    }

    def link(p: Path) -> str:
        if base is not None:
            try:
                return os.path.relpath(p, base)
            except ValueError:
                pass
        return p.resolve().as_uri()

    trs = []
    for r in rows:
        report, png = _report_files(r, reports)
        thumb = ""
        if png is not None:
            data = base64.b64encode(_thumbnail(png)).decode("ascii")
            thumb = f'<img class="thumb" alt="{_h.escape(r.name)}" src="data:image/png;base64,{data}">'
        if report is not None:
            thumb = f'<a href="{_h.escape(link(report))}">{thumb or "report"}</a>'
        why = _h.escape(r.reason) + (f" (#{r.reason_candidate})" if r.reason_candidate is not None else "")
        trs.append(
            f'<tr data-status="{_h.escape(r.status)}"><td>{thumb}</td><td title="{_h.escape(r.path)}">{_h.escape(r.name)}</td>'
            f'<td class="st-{_h.escape(r.status)}">{_h.escape(r.status)}</td><td>{why}</td>'
            f'<td>{_h.escape(r.reason_message)}</td><td class="num">{"" if r.seconds is None else f"{r.seconds:.2f}"}</td>'
            f'<td class="num">{"" if r.grip_width_mm is None else f"{r.grip_width_mm:.4g}"}</td></tr>')
    plots = "".join(f'<div class="plot" id="plot-{k}"></div>' for k in figs)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{_h.escape(title)}</title>
<style>
body{{font-family:system-ui,sans-serif;margin:1.5em;color:#222}}
.plots{{display:grid;grid-template-columns:repeat(auto-fit,minmax(420px,1fr));gap:1em}}
.plot{{height:320px}} table{{border-collapse:collapse;margin-top:1em}}
td,th{{border-bottom:1px solid #ddd;padding:.3em .6em;text-align:left;vertical-align:middle}}
.num{{text-align:right}} .thumb{{width:160px;display:block}}
.st-ok{{color:#00795a}} .st-no_grip,.st-no_clamp,.st-no_handover{{color:#a05a00}} .st-error,.st-timeout,.st-memory,.st-crashed{{color:#b00020}}
</style>
<script>{get_plotlyjs()}</script></head>
<body><h1>{_h.escape(title)}</h1>
<p>{len(rows)} parts: {", ".join(f"{v} {_h.escape(k)}" for k, v in st.items())}</p>
<div class="plots">{plots}</div>
<table id="parts"><thead><tr><th>picture</th><th>part</th><th>status</th><th>deciding reason</th><th>why</th>
<th>s</th><th>grip mm</th></tr></thead><tbody>
{"".join(trs)}
</tbody></table>
<script id="figs" type="application/json">{_script_json(figs)}</script>
<script>
const figs = JSON.parse(document.getElementById("figs").textContent);
for (const [k, f] of Object.entries(figs)) {{
  Plotly.newPlot("plot-" + k, f.data, Object.assign({{margin: {{t: 40, r: 10, b: 60}}}}, f.layout), {{displaylogo: false, responsive: true}});
}}
</script></body></html>
"""
