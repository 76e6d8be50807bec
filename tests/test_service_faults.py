"""The service under faults, on real servers (``gripselect serve`` on 127.0.0.1, a free port):
a worker killed in a job, the server killed and restarted, PostgreSQL restarted, a
too-large upload sent in chunks."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

pytest.importorskip("fastapi", reason="the service tests need the [service] extra")
pytest.importorskip("httpx", reason="the service tests need the [service] extra")

from service_support import CUBE, SHAFT, Server, make_token, migrate, pg_or_skip, wait_for  # noqa: E402

#: a plan of the cube that takes seconds (every candidate posed, 1° approach steps)
SLOW = {"gripper": "cdws-gripper", "vise": "cdws-vise", "rest_on": "f4", "posing": "all", "approach_step": 1.0}


def _backend(request, tmp_path, name: str):
    data = tmp_path / "data"
    url = None
    if name == "postgresql":
        cluster = pg_or_skip()
        url = cluster.new_database("faults")
    else:
        cluster = None
    migrate(data, url)
    token = make_token(data, url)
    servers: list[Server] = []

    def start(*args: str) -> Server:
        s = Server(data, url, *args)
        servers.append(s)
        s.http.headers["Authorization"] = f"Bearer {token}"
        return s

    yield {"data": data, "url": url, "start": start, "cluster": cluster, "name": name}
    for s in servers:
        s.stop()


@pytest.fixture(params=["sqlite", "postgresql"])
def backend(request, tmp_path):
    yield from _backend(request, tmp_path, request.param)


@pytest.fixture
def sqlite_backend(request, tmp_path):
    yield from _backend(request, tmp_path, "sqlite")


@pytest.fixture
def pg_backend(request, tmp_path):
    yield from _backend(request, tmp_path, "postgresql")


def _jobs(data: Path, url: str | None) -> dict[int, tuple]:
    """job id → (status, attempts, completions), read from the database itself."""
    from sqlalchemy import select

    from gripselect.service.db import Job, make_engine

    engine = make_engine(url or f"sqlite:///{data.resolve() / 'gripselect.db'}")
    with engine.connect() as conn:
        rows = conn.execute(select(Job.id, Job.status, Job.attempts, Job.completions)).all()
    engine.dispose()
    return {r[0]: tuple(r[1:]) for r in rows}


def _upload(server: Server, number: str) -> int:
    with open(CUBE, "rb") as fh:
        r = server.http.post("/parts", files={"file": ("cube.flat", fh)}, data={"number": number})
    assert r.status_code in (200, 201), r.text
    return r.json()["id"]


def _status(server: Server, plan_id: int) -> str:
    return server.http.get(f"/plans/{plan_id}").json()["status"]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is dead
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(") ")[-1][0] != "Z"
    except OSError:
        return False


def test_a_worker_killed_in_a_job_finishes_the_job_once(backend):
    server = backend["start"]("--workers", "1", "--lease", "2")
    part = _upload(server, "KILL-W")
    plan_id = server.http.post("/plans", json={"part": part, **SLOW}).json()["id"]
    wait_for(lambda: _status(server, plan_id) == "running", 120, step=0.05, what="the job to start")
    (worker,) = server.workers()
    os.kill(worker, 9)
    wait_for(lambda: _status(server, plan_id) == "done", 240, what="the job to be done by a new worker")
    status, attempts, completions = _jobs(backend["data"], backend["url"])[plan_id]
    assert (status, attempts, completions) == ("done", 2, 1)
    assert worker not in server.workers()
    doc = server.http.get(f"/plans/{plan_id}").json()
    assert doc["plan"]["selection"]["status"] == "ok" and doc["error"] is None


def test_the_server_killed_and_restarted_loses_no_job(backend):
    server = backend["start"]("--workers", "1", "--lease", "2")
    part = _upload(server, "KILL-S")
    requests = [{"part": part, **SLOW}, {"part": part, "vise": "cdws-vise", "rest_on": "f4"},
                {"part": part, "gripper": "cdws-gripper", "rest_on": "f4"}]
    ids = [server.http.post("/plans", json=r).json()["id"] for r in requests]
    wait_for(lambda: _status(server, ids[0]) == "running", 120, step=0.05, what="the first job to start")
    workers = server.workers()
    server.kill9()
    wait_for(lambda: not any(_alive(w) for w in workers), 30, what="the workers to die with the server")
    assert {j: s[0] for j, s in _jobs(backend["data"], backend["url"]).items()} == \
        {ids[0]: "running", ids[1]: "queued", ids[2]: "queued"}
    again = backend["start"]("--workers", "2", "--lease", "2")
    wait_for(lambda: all(_status(again, i) == "done" for i in ids), 300, step=0.5, what="every job to be done")
    jobs = _jobs(backend["data"], backend["url"])
    assert all(jobs[i][2] == 1 for i in ids), jobs  # each completed exactly once
    assert jobs[ids[0]][1] == 2 and jobs[ids[1]][1] == jobs[ids[2]][1] == 1


def test_postgresql_restarted_under_a_running_server(pg_backend):
    backend = pg_backend
    server = backend["start"]("--workers", "1", "--lease", "5")
    part = _upload(server, "PG-RESTART")
    first = server.http.post("/plans", json={"part": part, "vise": "cdws-vise", "rest_on": "f4"}).json()["id"]
    wait_for(lambda: _status(server, first) == "done", 120, what="the first plan")
    backend["cluster"].restart()
    # the pool's stale connections are replaced: the next request answers
    assert server.http.get("/parts").status_code == 200
    second = server.http.post("/plans", json={"part": part, "gripper": "cdws-gripper", "rest_on": "f4"})
    assert second.status_code == 202, second.text
    wait_for(lambda: _status(server, second.json()["id"]) == "done", 120, what="a plan after the restart")
    assert _jobs(backend["data"], backend["url"])[second.json()["id"]] == ("done", 1, 1)


def test_a_chunked_upload_over_the_limit_is_stopped_while_streaming(sqlite_backend):
    backend = sqlite_backend
    server = backend["start"]("--workers", "0", "--max-upload-mb", "0.25")
    boundary = "gsboundary"
    sent = {"bytes": 0}

    def body():  # no Content-Length: the server must count while it reads
        yield (f"--{boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"big.stl\"\r\n"
               f"Content-Type: application/octet-stream\r\n\r\n").encode()
        for _ in range(64):  # 4 MiB in all, far over the limit
            sent["bytes"] += 65536
            yield b"x" * 65536
        yield f"\r\n--{boundary}--\r\n".encode()

    import httpx

    try:
        r = server.http.post("/parts", content=body(), headers={"Content-Type": f"multipart/form-data; boundary={boundary}"})
        assert r.status_code == 413 and "upload limit" in r.json()["detail"]
    except httpx.TransportError:  # the server answered 413 and closed before the client finished sending
        pass
    assert server.http.get("/parts").json() == []
    assert not [p for p in (backend["data"] / "tmp").iterdir()]
    assert not [p for p in (backend["data"] / "blobs").rglob("*") if p.is_file()]


def test_a_dask_scheduler_plans_the_jobs(sqlite_backend):
    distributed = pytest.importorskip("distributed", reason="--scheduler needs dask.distributed")
    from service_support import free_port

    from gripselect.errors import UsageError
    from gripselect.service.worker import check_scheduler

    with pytest.raises(UsageError, match="cannot connect to the dask scheduler at tcp://127.0.0.1:"):
        check_scheduler(f"tcp://127.0.0.1:{free_port()}", timeout_s=1.0)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp://",
                                  host="127.0.0.1", dashboard_address=None, silence_logs=50) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        server = sqlite_backend["start"]("--workers", "2", "--scheduler", cluster.scheduler_address, "--timeout", "120")
        assert server.http.get("/health").json()["scheduler"] == cluster.scheduler_address
        part = _upload(server, "DASK-1")
        good = server.http.post("/plans", json={"part": part, "gripper": "cdws-gripper", "vise": "cdws-vise",
                                                "rest_on": "f4", "expose": ["S2"], "scoring": "seed"}).json()["id"]
        bad = server.http.post("/plans", json={"part": part, "vise": "cdws-vise", "rest_on": "f99"}).json()["id"]
        wait_for(lambda: {_status(server, good), _status(server, bad)} <= {"done", "failed"}, 180, step=0.25,
                 what="both plans on the cluster")
        with distributed.Client(cluster.scheduler_address) as client:
            assert len(client.scheduler_info()["workers"]) == 1
        prefix = cluster.scheduler.task_prefixes.get("gripselect-job")  # the jobs ran as dask tasks
        assert prefix is not None and sum(prefix.state_counts.values()) >= 2, dict(cluster.scheduler.task_prefixes)
    doc = server.http.get(f"/plans/{good}").json()
    sel = doc["plan"]["selection"]
    assert doc["status"] == "done" and (sel["status"], sel["clamp"]["candidate"], sel["grip"]["candidate"]) == ("ok", 1, 2)
    failed = server.http.get(f"/plans/{bad}").json()
    assert failed["status"] == "failed" and failed["error"].startswith("error: ") and "f99" in failed["error"]
    jobs = _jobs(sqlite_backend["data"], None)
    assert jobs[good] == ("done", 1, 1) and jobs[bad][0] == "failed"
    assert server.http.get(f"/plans/{good}/moveit.json").json()["grasps"]


def test_the_time_limit_fails_a_job_and_a_refused_memory_limit_is_reported(sqlite_backend):
    server = sqlite_backend["start"]("--workers", "1", "--timeout", "0.2", "--lease", "5")
    with open(SHAFT, "rb") as fh:  # its slow plan takes seconds, far over the limit on any machine
        part = server.http.post("/parts", files={"file": ("shaft.flat", fh)}, data={"number": "LIMITS"}).json()["id"]
    (worker,) = wait_for(lambda: server.workers(), 30, what="a worker")
    plan_id = server.http.post("/plans", json={"part": part, **SLOW, "rest_on": "auto"}).json()["id"]
    wait_for(lambda: _status(server, plan_id) == "failed", 120, step=0.1, what="the job over its time limit")
    doc = server.http.get(f"/plans/{plan_id}").json()
    assert doc["error"] == "error: planning took longer than the limit of 0.2 s; the worker was killed", doc
    assert _jobs(sqlite_backend["data"], None)[plan_id] == ("failed", 1, 0)  # not retried
    wait_for(lambda: server.workers() and worker not in server.workers(), 30, what="a new worker")
    server.stop()
    # a memory limit below what a worker maps at start: no worker loop, /health says why
    low = sqlite_backend["start"]("--workers", "1", "--memory-limit", "64")
    health = wait_for(lambda: (h := low.http.get("/health").json())["worker_error"] and h, 60, what="the refusal")
    assert "--memory-limit 64 MiB is too low" in health["worker_error"] and health["workers"] == []
    assert "a worker cannot run" in low.log_text()
