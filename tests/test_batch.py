"""``gripselect batch``: every part gets a record (its plan or its error), bad parts are
marked (error, timeout, memory, crashed), a rerun skips what is done, and the dask path
writes the same records.

Hanging, crashing and memory-hungry readers are simulated without any hook in
gripselect itself: the tests put a ``sitecustomize.py`` on the workers' PYTHONPATH
(``faults`` below).  Python imports it when a worker starts; it wraps
``gripselect.readers.read_part`` so that a file whose name contains ``hang`` sleeps,
``segv`` kills its process with SIGSEGV (as OCCT does on some corrupt STEP files) and
``hog`` asks for 64 GiB.  Real corrupt files (a garbage flat file, a broken STEP file)
go through the real readers.
"""

from __future__ import annotations

import json
import os
import textwrap
from pathlib import Path

import pytest
from typer.testing import CliRunner

from flatgen import box
from gripselect.batch import (
    FAILED,
    RECORD_SCHEMA,
    WorkerLimits,
    Settings,
    discover,
    file_sha256,
    load_done,
    run_batch,
)
from gripselect.cli import app
from gripselect.errors import UsageError

runner = CliRunner()
DEVICES = ["--gripper", "cdws-gripper", "--vise", "cdws-vise", "--rest-on", "auto"]
SETTINGS = Settings(gripper="cdws-gripper", vise="cdws-vise", rest_on="auto")

FAULTS = '''
import os, signal, time
import gripselect.readers as _readers

_read_part = _readers.read_part

def read_part(path, **kwargs):
    name = os.path.basename(str(path))
    if "hang" in name:
        time.sleep(3600)
    if "segv" in name:
        os.kill(os.getpid(), signal.SIGSEGV)
    if "hog" in name:
        hog = bytearray(64 << 30)
    return _read_part(path, **kwargs)

_readers.read_part = read_part
'''

BROKEN_STEP = textwrap.dedent("""\
    ISO-10303-21;
    HEADER;
    FILE_DESCRIPTION((''),'2;1');
    FILE_NAME('broken','',(''),(''),'','','');
    FILE_SCHEMA(('AUTOMOTIVE_DESIGN'));
    ENDSEC;
    DATA;
    #1=CARTESIAN_POINT('',(0.,0.,
    """)


def _has_step() -> bool:
    try:
        import gripselect.readers.step  # noqa: F401
    except Exception:
        return False
    return True


@pytest.fixture
def faults(tmp_path, monkeypatch):
    """Workers started from now on simulate hanging / crashing / hungry readers."""
    hook = tmp_path / "faults"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(FAULTS)
    old = os.environ.get("PYTHONPATH")
    monkeypatch.setenv("PYTHONPATH", str(hook) + (os.pathsep + old if old else ""))
    return hook


def _catalog(root: Path, *, step: bool = False) -> dict[str, str]:
    """A small catalog: name → the status its record must have."""
    (root / "sub" / "deeper").mkdir(parents=True)
    (root / "good.flat").write_text(box(1, 1, 3, name="good"))  # feasible with the CDWS devices
    (root / "sub" / "wide.flat").write_text(box(10, 10, 10, name="wide"))  # wider than the vise opens
    (root / "sub" / "deeper" / "UPPER.FLAT").write_text(box(1, 1, 3, name="upper"))  # suffixes match in any case
    (root / "corrupt.flat").write_text("/PART MODEL\n/HEADER\n  garbage\n")
    (root / "hang.flat").write_text(box(1, 1, 3, name="hang"))
    (root / "segv.flat").write_text(box(1, 1, 3, name="segv"))
    (root / "notes.txt").write_text("not a part")
    (root / ".hidden.flat").write_text("not looked at")
    expected = {"good.flat": "ok", "wide.flat": "no_clamp", "UPPER.FLAT": "ok", "corrupt.flat": "error",
                "hang.flat": "timeout", "segv.flat": "crashed"}
    if step:
        (root / "broken.step").write_text(BROKEN_STEP)
        expected["broken.step"] = "error"
    return expected


def _records(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def test_batch_every_part_gets_a_record_and_a_rerun_skips(tmp_path, faults):
    parts = tmp_path / "parts"
    parts.mkdir()
    expected = _catalog(parts, step=_has_step())
    out = tmp_path / "out" / "results.jsonl"
    args = ["batch", str(parts), "-o", str(out), "--jobs", "2", "--timeout", "4", "--no-progress", *DEVICES]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    recs = _records(out)
    by_name = {Path(rec["path"]).name: rec for rec in recs}
    assert len(recs) == len(expected) and set(by_name) == set(expected)
    assert {n: rec["status"] for n, rec in by_name.items()} == expected
    for rec in recs:
        assert rec["schema"] == RECORD_SCHEMA
        assert set(rec) >= {"path", "sha256", "settings", "status", "error", "seconds", "plan", "options", "limits"}
        assert rec["sha256"] == file_sha256(rec["path"])
        assert (rec["plan"] is not None) == (rec["status"] not in FAILED)
        assert (rec["error"] is None) == (rec["status"] not in FAILED)
    assert len({rec["settings"] for rec in recs}) == 1
    assert "ReadError" in by_name["corrupt.flat"]["error_type"]
    assert "corrupt.flat" in by_name["corrupt.flat"]["error"]
    assert by_name["hang.flat"]["error_type"] == "LimitError" and "4 s" in by_name["hang.flat"]["error"]
    assert by_name["hang.flat"]["seconds"] >= 4
    assert by_name["segv.flat"]["error_type"] == "SIGSEGV"
    ok = by_name["good.flat"]["plan"]  # compact by default (--full keeps the plan/1 document)
    assert ok["schema"] == "gripselect.plan-summary/1" and ok["selection"]["status"] == "ok"
    assert ok["selection"]["grip"]["pose"]["gripper2world"]["matrix"]
    assert by_name["wide.flat"]["plan"]["deciding"]["code"] == "too_wide"
    # the summary: statuses and reasons
    for word in ("status", "ok", "no_clamp", "error", "timeout", "crashed", "ReadError", "SIGSEGV",
                 "too_wide", "6 / 0" if len(expected) == 6 else "7 / 0"):
        assert word in r.stdout, word

    # a rerun plans nothing and writes nothing
    before = out.read_text()
    r2 = runner.invoke(app, args)
    assert r2.exit_code == 0, r2.output
    assert out.read_text() == before
    assert f"0 / {len(expected)}" in r2.stdout

    # a changed file and changed settings are planned again; --retry-failed retries the failures
    (parts / "good.flat").write_text(box(1, 1, 2.5, name="good"))
    (parts / "hang.flat").unlink()
    r3 = runner.invoke(app, [*args, "--retry-failed"])
    assert r3.exit_code == 0, r3.output
    new = _records(out)[len(recs):]
    retried = {n for n, s in expected.items() if s in FAILED and n != "hang.flat"}
    assert sorted(Path(rec["path"]).name for rec in new) == sorted({"good.flat"} | retried)


def test_memory_limit_is_recorded_and_the_worker_replaced(tmp_path, faults):
    parts = tmp_path / "parts"
    parts.mkdir()
    (parts / "a-hog.flat").write_text(box(1, 1, 3, name="hog"))
    (parts / "b-good.flat").write_text(box(1, 1, 3, name="good"))
    out = tmp_path / "r.jsonl"
    s = run_batch([parts], out, SETTINGS, jobs=1, limits=WorkerLimits(timeout_s=60, memory_mb=2500), progress=False)
    recs = {Path(r["path"]).name: r for r in _records(out)}
    assert recs["a-hog.flat"]["status"] == "memory"
    assert recs["a-hog.flat"]["error_type"] == "LimitError" and "2500 MiB" in recs["a-hog.flat"]["error"]
    assert recs["b-good.flat"]["status"] == "ok"
    assert recs["a-hog.flat"]["worker"] != recs["b-good.flat"]["worker"]  # a fresh worker after MemoryError
    assert s.statuses["memory"] == 1 and s.failed == 1


def test_memory_limit_below_the_worker_baseline_is_a_usage_error(tmp_path):
    part = tmp_path / "a.flat"
    part.write_text(box(1, 1, 3))
    r = runner.invoke(app, ["batch", str(part), "-o", str(tmp_path / "r.jsonl"), "--memory-limit", "200", "--no-progress",
                            *DEVICES])
    assert r.exit_code == 2
    assert "--memory-limit 200 MiB is too low" in r.output


def test_input_limits_are_errors_not_settings(tmp_path):
    part = tmp_path / "a.flat"
    part.write_text(box(1, 1, 3))
    out = tmp_path / "r.jsonl"
    r = runner.invoke(app, ["batch", str(part), "-o", str(out), "--max-faces", "4", "--no-progress", *DEVICES])
    assert r.exit_code == 0, r.output
    (rec,) = _records(out)
    assert rec["status"] == "error" and rec["error_type"] == "LimitError" and "faces" in rec["error"]
    assert rec["settings"] == SETTINGS.digest()  # a limit decides whether a part is read, not its plan
    r = runner.invoke(app, ["batch", str(part), "-o", str(out), "--max-faces", "10", "--retry-failed", "--no-progress",
                            *DEVICES])
    assert r.exit_code == 0, r.output
    assert [x["status"] for x in _records(out)] == ["error", "ok"]


def test_usage_errors_exit_2(tmp_path):
    part = tmp_path / "a.flat"
    part.write_text(box(1, 1, 3))
    out = tmp_path / "r.jsonl"
    r = runner.invoke(app, ["batch", str(part), "-o", str(out), "--gripper", "no-such-gripper"])
    assert r.exit_code == 2 and "no device 'no-such-gripper'" in r.output
    empty = tmp_path / "empty"
    empty.mkdir()
    r = runner.invoke(app, ["batch", str(empty), "-o", str(out), *DEVICES])
    assert r.exit_code == 2 and "no part files found" in r.output
    r = runner.invoke(app, ["batch", str(tmp_path / "missing"), "-o", str(out), *DEVICES])
    assert r.exit_code == 2 and "no such file or folder" in r.output
    r = runner.invoke(app, ["batch", str(part), "-o", str(out), "--scoring", "best", *DEVICES])
    assert r.exit_code == 2 and "unknown scoring" in r.output
    assert not out.exists() or out.read_text() == ""


def test_discover_and_settings_hash(tmp_path):
    _catalog(tmp_path)
    names = [p.name for p in discover([tmp_path])]
    assert names == ["corrupt.flat", "good.flat", "hang.flat", "segv.flat", "wide.flat", "UPPER.FLAT"]
    # a file named explicitly is taken whatever its suffix; the same file twice once
    assert [p.name for p in discover([tmp_path / "notes.txt", tmp_path / "good.flat", tmp_path])][:2] == ["notes.txt", "good.flat"]
    assert len(discover([tmp_path, tmp_path / "good.flat"])) == 6
    with pytest.raises(UsageError, match="no such file or folder"):
        discover([tmp_path / "nope"])
    # the settings hash follows what decides a plan, not how it was spelled
    a = SETTINGS.digest()
    assert a == Settings(gripper="cdws-gripper", vise="cdws-vise", rest_on="auto", expose=()).digest()
    assert a != Settings(gripper="cdws-gripper", vise="cdws-vise", rest_on="auto", scoring="seed").digest()
    # a device file: its content counts, its folder does not
    from importlib import resources

    text = (resources.files("gripselect") / "data" / "devices" / "cdws-gripper.toml").read_text()
    for d in ("x", "y"):
        (tmp_path / d).mkdir()
        (tmp_path / d / "g.toml").write_text(text)
    sx = Settings(gripper=str(tmp_path / "x" / "g.toml"), vise="cdws-vise")
    sy = Settings(gripper=str(tmp_path / "y" / "g.toml"), vise="cdws-vise")
    assert sx.digest() == sy.digest()
    (tmp_path / "y" / "g.toml").write_text(text + "\n# a comment changes nothing that is loaded\n")
    assert sx.digest() == sy.digest()
    (tmp_path / "y" / "g.toml").write_text(text.replace('max = "7.5 in"', 'max = "7 in"'))
    assert sx.digest() != sy.digest()


def test_resume_survives_a_cut_line(tmp_path):
    part = tmp_path / "a.flat"
    part.write_text(box(1, 1, 3, name="a"))
    out = tmp_path / "r.jsonl"
    out.write_text('{"schema": "gripselect.batch/1", "path": "x.flat", "sha')  # a parent killed mid-write
    s = run_batch([part], out, SETTINGS, jobs=1, progress=False)
    assert s.malformed_lines == 1 and s.planned == 1
    lines = out.read_text().splitlines()
    assert len(lines) == 2 and json.loads(lines[1])["status"] == "ok"
    done, bad = load_done(out)
    assert bad == 1 and list(done) == [(str(part), file_sha256(part), SETTINGS.digest())]
    # the progress callback sees each record
    seen = []
    part2 = tmp_path / "b.flat"
    part2.write_text(box(1, 1, 2, name="b"))
    s = run_batch([tmp_path], out, SETTINGS, jobs=1, progress=seen.append)
    assert s.planned == 1 and s.skipped == 1 and [Path(r["path"]).name for r in seen] == ["b.flat"]


@pytest.mark.slow
def test_dask_local_cluster(tmp_path, faults):
    distributed = pytest.importorskip("distributed")
    parts = tmp_path / "parts"
    parts.mkdir()
    (parts / "a-segv.flat").write_text(box(1, 1, 3, name="segv"))
    (parts / "b-good.flat").write_text(box(1, 1, 3, name="good"))
    (parts / "c-corrupt.flat").write_text("nonsense")
    (parts / "d-hang.flat").write_text(box(1, 1, 3, name="hang"))
    (parts / "e-wide.flat").write_text(box(10, 10, 10, name="wide"))
    out = tmp_path / "dask.jsonl"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=50) as cluster:
        s = run_batch([parts], out, SETTINGS, scheduler=cluster.scheduler_address,
                      limits=WorkerLimits(timeout_s=4, memory_mb=4096), progress=False)
        with distributed.Client(cluster.scheduler_address) as client:
            alive = len(client.scheduler_info()["workers"])
    assert alive == 1  # the segfault and the hang killed gripselect's worker processes, not the dask worker
    recs = {Path(r["path"]).name: r for r in _records(out)}
    assert {n: r["status"] for n, r in recs.items()} == {
        "a-segv.flat": "crashed", "b-good.flat": "ok", "c-corrupt.flat": "error", "d-hang.flat": "timeout",
        "e-wide.flat": "no_clamp"}
    assert recs["a-segv.flat"]["error_type"] == "SIGSEGV"
    assert all(r["schema"] == RECORD_SCHEMA and r["settings"] == SETTINGS.digest() for r in recs.values())
    assert s.backend == "dask" and s.planned == 5 and s.failed == 3
    # resumable the same way
    s2 = run_batch([parts], out, SETTINGS, jobs=1, progress=False)
    assert s2.planned == 0 and s2.skipped == 5


@pytest.mark.corpus
def test_step_corpus_part(tmp_path, shared_parts):
    if not _has_step():
        pytest.skip("the STEP reader is not importable")
    part = shared_parts / "nist_ftc_11_asme1_rb.stp"
    (tmp_path / "broken.step").write_text(BROKEN_STEP)
    out = tmp_path / "r.jsonl"
    s = run_batch([part, tmp_path / "broken.step"], out, SETTINGS, jobs=2, progress=False)
    recs = {Path(r["path"]).name: r for r in _records(out)}
    assert recs["broken.step"]["status"] == "error" and recs["broken.step"]["error_type"] == "ReadError"
    assert recs[part.name]["status"] in ("ok", "no_clamp", "no_grip")
    assert recs[part.name]["plan"]["part"]["format"] == "step"
    assert recs[part.name]["plan"]["schema"] == "gripselect.plan-summary/1"
    assert set(recs[part.name]["timings_s"]) >= {"read", "faces", "extract", "filter", "score", "select"}
    assert s.planned == 2


def test_a_worker_killed_while_idle_is_replaced_not_blamed(tmp_path):
    # found in review: liveness read Popen.returncode, which changes only once the
    # process is reaped, so a dask thread's idle worker killed from outside (the OOM
    # killer) looked alive, the next part's send failed, and every later part on that
    # thread was recorded as crashed without having run
    import signal
    import time

    from gripselect import batch

    part = tmp_path / "good.flat"
    part.write_text(box(1, 1, 3, name="good"))
    task = {"id": 0, "path": str(part), "display": str(part), "sha256": file_sha256(part),
            "options": SETTINGS.to_dict()}
    limits = WorkerLimits(timeout_s=120, memory_mb=4096)
    first = batch._dask_task(task, limits.to_dict(), False)
    assert first["status"] == "ok", first
    w = batch._local.worker
    os.kill(w.proc.pid, signal.SIGKILL)
    deadline = time.monotonic() + 10
    while w.alive and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not w.alive
    again = batch._dask_task(dict(task, id=1), limits.to_dict(), False)
    assert again["status"] == "ok", again
    assert batch._local.worker is not w
    batch._local.worker.stop()
    batch._local.worker = None
