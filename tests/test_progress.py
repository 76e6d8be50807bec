"""The status line for long plans (gripselect.progress, plan(progress=...))."""

from __future__ import annotations

import io
import os
import pty
import subprocess
import sys
from pathlib import Path

import pytest

from flatgen import box
from gripselect import plan
from gripselect.errors import UsageError
from gripselect.progress import StatusLine, status_line
from gripselect.readers.flatfile import parse_flat

EXAMPLES = Path(__file__).resolve().parents[1] / "src" / "gripselect" / "examples"


def test_plan_reports_its_stages_in_order_with_counts():
    seen = []
    p = plan(EXAMPLES / "cube.flat", gripper="cdws-gripper", vise="cdws-vise", rest_on="auto",
             progress=lambda stage, detail: seen.append((stage, detail)))
    assert p.selection.status == "ok"
    stages = [s for s, _ in seen]
    order = ["read", "stable poses", "extract", "filter", "pose"]
    assert [s for s in dict.fromkeys(stages) if s in order] == order  # first appearances, in order
    posing = [d for s, d in seen if s == "pose"]
    # "posing grip #N (k of M posed)": k counts up by one, M is the same count throughout
    counts = [tuple(int(x) for x in d.split("(")[1].split(" posed")[0].split(" of ")) for d in posing]
    assert [k for k, _ in counts] == list(range(1, len(counts) + 1))
    assert len({m for _, m in counts}) == 1


def test_progress_must_be_callable():
    with pytest.raises(UsageError, match="progress must be a callable"):
        plan(parse_flat(box(20, 20, 20), units="mm"), gripper="cdws-gripper", rest_on="-z", progress="yes")


def test_status_line_shows_only_after_its_delay_and_escapes_names():
    out = io.StringIO()
    line = StatusLine(out, after=3600).start()
    line("read", "reading a.flat")
    line.stop()
    assert line.shown == [] and out.getvalue() == ""  # a quick plan prints nothing
    out = io.StringIO()
    line = StatusLine(out, after=0.0).start()
    line._timer.join(5)
    line("pose", "posing grip #3 of [bold]evil\x1b]0;title\x07")
    line.stop()
    assert line.shown[-1].startswith("posing grip #3")
    text = out.getvalue()
    assert "\x1b]0;title" not in text and "[bold]evil" in text  # markup shown as text, no raw escapes


def test_not_a_terminal_means_no_status_line(monkeypatch):
    monkeypatch.delenv("GRIPSELECT_PROGRESS", raising=False)
    with status_line(io.StringIO()) as progress:
        assert progress is None
    monkeypatch.setenv("GRIPSELECT_PROGRESS", "1")
    with status_line(io.StringIO()) as progress:
        assert isinstance(progress, StatusLine)


def test_cli_on_a_terminal_draws_the_line_on_stderr_and_keeps_json_clean(tmp_path):
    # stderr on a pseudo-terminal, stdout a pipe: the JSON on stdout is untouched, the
    # status line (forced to appear at once) is on the terminal
    exe = Path(sys.executable).with_name("gripselect")
    master, slave = pty.openpty()
    env = {**os.environ, "GRIPSELECT_PROGRESS_AFTER": "0"}
    env.pop("GRIPSELECT_PROGRESS", None)
    r = subprocess.run([str(exe), "plan", str(EXAMPLES / "cube.flat"), "--gripper", "cdws-gripper", "--vise",
                        "cdws-vise", "--rest-on", "auto", "--json"], stdout=subprocess.PIPE, stderr=slave, env=env,
                       timeout=300)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    import json

    assert r.returncode == 0
    assert json.loads(r.stdout)["selection"]["status"] == "ok"
    assert b"gripselect:" in b"".join(chunks)
