"""Catalog summaries: compact batch records (``--full`` keeps the plan), the deciding
reason per part, and ``gripselect summary`` (table, CSV, JSON, HTML)."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from flatgen import box
from gripselect.batch import RECORD_SCHEMA
from gripselect.cli import app
from gripselect.planner import plan
from gripselect.report import plan_to_dict, validate
from gripselect.summary import best_refused, compact_plan, deciding_reason

runner = CliRunner()
DEVICES = ["--gripper", "cdws-gripper", "--vise", "cdws-vise", "--rest-on", "auto"]


@pytest.fixture(scope="module")
def catalog(tmp_path_factory):
    root = tmp_path_factory.mktemp("catalog")
    parts = root / "parts"
    parts.mkdir()
    (parts / "good.flat").write_text(box(1, 1, 3, name="good"))
    (parts / "wide.flat").write_text(box(10, 10, 10, name="wide"))  # wider than both devices open
    (parts / "corrupt.flat").write_text("/PART MODEL\n/HEADER\n  garbage\n")
    compact, full = root / "compact.jsonl", root / "full.jsonl"
    for out, extra in ((compact, []), (full, ["--full"])):
        r = runner.invoke(app, ["batch", str(parts), "-o", str(out), "-j", "1", "--no-progress", *DEVICES, *extra])
        assert r.exit_code == 0, r.output
    return root, parts, compact, full


def _records(path: Path) -> dict[str, dict]:
    return {Path(r["path"]).name: r for r in map(json.loads, path.read_text().splitlines())}


def test_records_are_compact_unless_full(catalog):
    _, _, compact, full = catalog
    c, f = _records(compact), _records(full)
    assert f["good.flat"]["plan"]["schema"] == "gripselect.plan/1"
    validate(f["good.flat"]["plan"])
    s = c["good.flat"]["plan"]
    assert s["schema"] == "gripselect.plan-summary/1"
    assert s == compact_plan(f["good.flat"]["plan"])  # the same plan, summarised
    sel = f["good.flat"]["plan"]["selection"]
    assert s["selection"]["grip"]["candidate"] == sel["grip"]["candidate"]
    assert s["selection"]["grip"]["pose"] == sel["grip"]["pose"]
    assert s["candidates"]["total"] == len(f["good.flat"]["plan"]["candidates"])
    assert len(json.dumps(c["good.flat"])) < len(json.dumps(f["good.flat"])) / 2
    assert c["corrupt.flat"]["plan"] is None and c["corrupt.flat"]["status"] == "error"


def test_deciding_reason_is_one_code_per_part(catalog):
    _, parts, compact, full = catalog
    for out in (compact, full):
        recs = _records(out)
        assert deciding_reason(recs["good.flat"]) is None
        assert deciding_reason(recs["wide.flat"])["code"] == "too_wide"
        assert deciding_reason(recs["corrupt.flat"])["code"] == "ReadError"


def test_best_refused_prefers_the_candidate_that_came_closest(tmp_path):
    # a 2 × 3 × 4 in slab lying on its 2 × 3 face, a 2F-85 (85 mm): 4 in along the table
    # normal (bad_orientation) and too wide; 3 in fits but is… the closest refusal
    part = tmp_path / "slab.flat"
    part.write_text(box(2, 3, 4, name="slab"))
    doc = plan_to_dict(plan(part, gripper="robotiq-2f85", rest_on="-z", posing="all"))
    best = best_refused(doc, "grip")
    fewest = min(len({f["code"] for f in c["grip"]["failures"]}) for c in doc["candidates"] if c["grip"]["failures"])
    assert len(best["codes"]) == fewest
    chosen = next(c for c in doc["candidates"] if c["id"] == best["candidate"])
    assert best["code"] == chosen["grip"]["failures"][0]["code"]


@pytest.mark.extra("report")
def test_summary_command(catalog, tmp_path):
    root, parts, compact, full = catalog
    csv_path, html_path = tmp_path / "s.csv", tmp_path / "s.html"
    # a report beside a part: its picture becomes the thumbnail, linking to the report
    from PIL import Image

    Image.new("RGB", (8, 4), "white").save(parts / "good.png")
    (parts / "good.html").write_text("<html></html>")
    r = runner.invoke(app, ["summary", str(compact), "--csv", str(csv_path), "--html", str(html_path)])
    assert r.exit_code == 0, r.output
    out = r.stdout
    for word in ("good.flat", "wide.flat", "corrupt.flat", "too_wide", "ReadError", "deciding reason", "no_clamp"):
        assert word in out, word
    rows = {row["name"]: row for row in csv.DictReader(io.StringIO(csv_path.read_text()))}
    assert rows["good.flat"]["status"] == "ok" and rows["good.flat"]["deciding_reason"] == ""
    assert float(rows["good.flat"]["grip_width_mm"]) > 0
    assert rows["wide.flat"]["deciding_reason"] == "too_wide"
    assert rows["corrupt.flat"]["deciding_reason"] == "ReadError"
    page = html_path.read_text()
    for plot in ("plot-statuses", "plot-reasons", "plot-seconds", "plot-widths"):
        assert f'id="{plot}"' in page
    assert 'href="' in page and "good.html" in page and "data:image/png;base64," in page
    assert "http://" not in page.split("<script>")[0] and "Plotly.newPlot" in page
    # full records give the same table
    j1 = json.loads(runner.invoke(app, ["summary", str(compact), "--json"]).stdout)
    j2 = json.loads(runner.invoke(app, ["summary", str(full), "--json"]).stdout)
    strip = lambda d: [{k: v for k, v in p.items() if k != "seconds"} for p in d["parts"]]  # noqa: E731
    assert strip(j1) == strip(j2)


def test_summary_bad_input(tmp_path):
    r = runner.invoke(app, ["summary", str(tmp_path / "none.jsonl")])
    assert r.exit_code == 2 and "no such batch output" in r.stderr
    junk = tmp_path / "junk.jsonl"
    junk.write_text('{"a": 1}\nnot json\n')
    r = runner.invoke(app, ["summary", str(junk)])
    assert r.exit_code == 2 and "no gripselect.batch/1 records (2 other line(s))" in r.stderr


def test_batch_reports_become_the_summary_thumbnails(tmp_path):
    pytest.importorskip("plotly", reason="batch --reports needs gripselect[report] (plotly)")
    pytest.importorskip("matplotlib", reason="batch --reports needs gripselect[report] (matplotlib)")
    from PIL import Image

    parts = tmp_path / "parts"
    (parts / "a").mkdir(parents=True)
    (parts / "b").mkdir()
    (parts / "a" / "block.flat").write_text(box(1, 1, 3, name="block"))
    (parts / "b" / "block.flat").write_text(box(1, 2, 3, name="block"))  # the same stem
    (parts / "wide.flat").write_text(box(10, 10, 10, name="wide"))  # refused: its picture shows why
    out, reports = tmp_path / "r.jsonl", tmp_path / "reports"
    r = runner.invoke(app, ["batch", str(parts), "-o", str(out), "-j", "1", "--no-progress", "--reports", str(reports),
                            *DEVICES])
    assert r.exit_code == 0, r.output
    recs = _records(out)
    by_path = {rec["path"]: rec for rec in map(json.loads, out.read_text().splitlines())}
    names = sorted(Path(rec["reports"]["html"]).name for rec in by_path.values())
    assert len(set(names)) == 3 and "wide.html" in names
    assert sum(n.startswith("block-") for n in names) == 2  # disambiguated by the path
    for rec in by_path.values():
        html, png = Path(rec["reports"]["html"]), Path(rec["reports"]["png"])
        assert html.parent == reports.resolve() and html.read_text(encoding="utf-8").startswith("<!DOCTYPE html>")
        assert Image.open(png).width == 1600 and "report_error" not in rec
    assert recs["wide.flat"]["status"] in ("no_clamp", "no_grip")
    page = tmp_path / "summary.html"
    r = runner.invoke(app, ["summary", str(out), "--html", str(page)])
    assert r.exit_code == 0, r.output
    text = page.read_text(encoding="utf-8")
    import base64
    import re

    thumbs = re.findall(r'<a href="([^"]+)"><img class="thumb" alt="[^"]+" src="data:image/png;base64,([^"]+)">', text)
    assert len(thumbs) == 3
    for href, data in thumbs:
        assert (tmp_path / href).resolve() in {Path(rec["reports"]["html"]) for rec in by_path.values()}
        assert Image.open(io.BytesIO(base64.b64decode(data))).width == 320  # a thumbnail, not the 1600 px picture
    # without the report extra, --reports is refused before any part is planned
    import sys

    saved = sys.modules.get("plotly")
    sys.modules["plotly"] = None
    try:
        r = runner.invoke(app, ["batch", str(parts), "-o", str(tmp_path / "x.jsonl"), "--no-progress",
                                "--reports", str(tmp_path / "x"), *DEVICES])
    finally:
        if saved is None:
            sys.modules.pop("plotly", None)
        else:
            sys.modules["plotly"] = saved
    assert r.exit_code == 2 and "install gripselect[report]" in r.stderr
    assert not (tmp_path / "x.jsonl").exists() or not (tmp_path / "x.jsonl").read_text()


def test_deciding_reason_of_a_failed_hand_over():
    # status no_handover (from the hand-over check): the best grip passed over decides
    doc = {"candidates": [{"id": 1, "faces": ["f1", "f4"]}, {"id": 2, "faces": ["f2", "f5"]}],
           "selection": {"status": "no_handover", "clamp": {"candidate": 1}, "grip": None,
                         "reasons": ["no practical grip works with clamp #1"],
                         "skipped": [{"candidate": 2, "reason": "its contact patches come within 5 mm of the jaws'"},
                                     {"candidate": 1, "reason": "shares face f1 with clamp #1"}]}}
    why = deciding_reason(doc, "no_handover")
    assert why == {"code": "handover_patches", "candidate": 2, "faces": ["f2", "f5"],
                   "message": "its contact patches come within 5 mm of the jaws'"}
    doc["selection"]["skipped"] = [{"candidate": 2, "reason": "the gripper hits the vise at release"}]
    assert deciding_reason(doc, "no_handover")["code"] == "handover_bodies"
    doc["selection"]["skipped"] = []
    assert deciding_reason(doc, "no_handover") == {"code": "no_handover", "candidate": None, "faces": None,
                                                   "message": "no practical grip works with clamp #1"}
    # a batch record, compact or full, gives the same deciding reason
    doc["selection"]["skipped"] = [{"candidate": 2, "reason": "shares face f2 with clamp #1"}]
    for plan_doc in (doc, compact_plan(doc)):
        rec = {"schema": "gripselect.batch/1", "status": "no_handover", "plan": plan_doc}
        assert deciding_reason(rec)["code"] == "shares_face" and deciding_reason(rec)["candidate"] == 2
