"""Worker processes: they claim jobs from the database and plan them, under limits.

Each worker is a process of its own (started by :class:`Supervisor` inside ``gripselect
serve``), like ``gripselect batch``'s workers and with the same limits: its address space
is capped with ``RLIMIT_AS`` (``memory_mb``), the kernel kills it when the server dies
(``PR_SET_PDEATHSIG``), and the supervisor kills it (its process group) when one job
takes longer than ``timeout_s``; that job fails with the time limit's message.

With a dask.distributed scheduler (``gripselect serve --scheduler``) one dispatcher
process (:func:`dask_main`) takes the workers' place: it claims up to ``workers`` jobs,
holds their leases, and runs each as a dask task that does the job in a process of its
own next to the dask worker (:func:`dask_job`), under the same limits.  The cluster's
machines must see the data directory at the same path.

A job is planned as ``gripselect plan FILE --json`` would plan it: in a folder where the
stored file is linked under the client's filename, with the same options, through
:func:`gripselect.plan` and the same JSON writer (:func:`gripselect.report.jsonout.dumps`
of :func:`~gripselect.report.jsonout.plan_to_dict`).  So the plan's JSON is byte for
byte the CLI's, timings aside.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

from ..errors import GripselectError, LimitError

__all__ = ["plan_in_folder", "run_job", "worker_main", "Supervisor", "inspect_upload", "inspect_main", "Inspector",
           "check_scheduler", "dask_main", "dask_job", "job_main"]


def _cli_error(exc: BaseException) -> str:
    return f"error: {exc}"


def _passed(s) -> dict:
    """The options the service passes as they are (app.PASS_KEYS) that these settings set."""
    from .config import PASS_KEYS

    return {k: getattr(s, k) for k in PASS_KEYS if getattr(s, k, None) is not None}


def plan_in_folder(store, blob: Path, filename: str, settings: dict):
    """(Plan, JSON text) of ``settings`` (a batch Settings dict) for the stored file, as the CLI makes it."""
    from ..batch import Settings
    from ..limits import Limits
    from ..planner import plan
    from ..poses import GraspOptions
    from ..report.jsonout import dumps, plan_to_dict
    s = Settings.from_dict(settings)
    work = store.tmp_dir()
    link = work / filename
    os.symlink(blob, link)
    here = os.getcwd()
    os.chdir(work)  # the part's source is the bare filename, as `gripselect plan FILE` from its folder
    try:
        result = plan(filename, gripper=s.gripper, vise=s.vise, setup=s.setup, rest_on=s.rest_on,
                      expose=list(s.expose), scoring=s.scoring, units=s.units, solid=None, geometry=s.geometry,
                      grasp_options=GraspOptions(approach_step_deg=s.approach_step, table_clearance=s.table_clearance),
                      material=s.material, density=s.density,
                      limits=Limits.from_env().with_overrides(max_faces=s.max_faces, max_file_mb=s.max_file_mb),
                      posing=s.posing, **_passed(s))
    finally:
        os.chdir(here)
        link.unlink(missing_ok=True)
        work.rmdir()
    return result, dumps(plan_to_dict(result))


def task_in_folder(store, blob: Path, filename: str, settings: dict) -> tuple[str, str]:
    """(the gripselect.task/1 JSON text, the task's status) of a task job's settings
    (``{"plan": batch Settings dict, "task": {"command", "regrasp", "vise_at"}}``), as
    ``gripselect task`` makes it from the file's folder."""
    import dataclasses

    from ..batch import Settings
    from ..limits import Limits
    from ..poses import GraspOptions
    from ..report.jsonout import dumps
    from ..report.taskout import task_to_dict
    from ..taskplan import task
    from ..taskspec import parse_task

    s = Settings.from_dict(settings["plan"])
    t = settings["task"]
    # the service checked the part word against the part's names; the reader knows only its own
    spec = parse_task(t["command"], where="command")
    if t.get("part_word") and t["part_word"] != spec.part:
        spec = dataclasses.replace(spec, part=t["part_word"])
    work = store.tmp_dir()
    link = work / filename
    os.symlink(blob, link)
    here = os.getcwd()
    os.chdir(work)
    try:
        result = task(filename, spec, gripper=s.gripper, vise=s.vise, setup=s.setup, rest_on=s.rest_on,
                      scoring=s.scoring, units=s.units,
                      grasp_options=GraspOptions(approach_step_deg=s.approach_step, table_clearance=s.table_clearance),
                      material=s.material, density=s.density,
                      limits=Limits.from_env().with_overrides(max_faces=s.max_faces, max_file_mb=s.max_file_mb),
                      handover_clearance=s.handover_clearance, vise_at=t.get("vise_at"), regrasp=t.get("regrasp", True))
    finally:
        os.chdir(here)
        link.unlink(missing_ok=True)
        work.rmdir()
    return dumps(task_to_dict(result)), result.status


def run_job(store, job: dict) -> dict:
    """Do one job (a dict of the job's columns): {"status": done|failed, "plan_json", "selection", "error"}."""
    blob = Path(job["blob"])
    out_dir = store.plan_dir(job["cache_key"])
    try:
        if job["kind"] == "task":
            doc, status = task_in_folder(store, blob, job["filename"], job["settings"])
            return {"status": "done", "plan_json": doc, "selection": status, "error": None}
        result, text = plan_in_folder(store, blob, job["filename"], job["settings"])
        if job["kind"] == "plan":
            from ..report.moveit import moveit_grasps

            store.write_text(out_dir / "moveit.json", json.dumps(moveit_grasps(result), indent=2) + "\n")
            return {"status": "done", "plan_json": text, "selection": result.selection.status, "error": None}
        if job["kind"] == "html":
            from ..report.html import html_report

            store.write_text(out_dir / "report.html", html_report(result))
        elif job["kind"] == "png":
            from ..report.html import write_png

            tmp = store.tmp_dir()
            try:
                write_png(result, tmp / "plan.png")
                out_dir.mkdir(parents=True, exist_ok=True)
                os.replace(tmp / "plan.png", out_dir / "plan.png")
            finally:
                for f in tmp.iterdir():
                    f.unlink()
                tmp.rmdir()
        return {"status": "done", "plan_json": None, "selection": result.selection.status, "error": None}
    except MemoryError:
        return {"status": "failed", "error": _cli_error(LimitError(
            "ran out of memory (MemoryError) under the worker's limit of address space")), "restart": True}
    except GripselectError as exc:
        return {"status": "failed", "error": _cli_error(exc)}
    except Exception as exc:  # a bug: say which, keep the worker
        return {"status": "failed", "error": f"error: internal error: {type(exc).__name__}: {exc}"}


def _job_dict(session, job) -> dict:
    from .db import Revision

    rev = session.get(Revision, job.revision_id)
    ext = "." + rev.filename.rsplit(".", 1)[-1]
    return {"id": job.id, "kind": job.kind, "cache_key": job.cache_key, "settings": job.settings,
            "filename": rev.filename, "sha256": rev.sha256, "ext": ext}


def worker_main(config_json: str, parent: int | None = None) -> None:
    """A worker process: claim, do, finish, until the parent dies or SIGTERM."""
    from ..batch import _die_with_parent, _set_memory_limit, _warm
    from . import jobs
    from .config import ServiceConfig
    from .db import is_sqlite, make_engine, sessionmaker_for
    from .store import Store

    _die_with_parent(parent)
    cfg = ServiceConfig.from_dict(json.loads(config_json))
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    _warm(False)  # the CAD reader (OCP, ~2 s of imports) loads with the first CAD part
    store = Store(cfg.data)
    engine = make_engine(cfg.url)
    Session = sessionmaker_for(engine)
    Read = sessionmaker_for(make_engine(cfg.url, read_only=True)) if is_sqlite(cfg.url) else Session
    problem = _set_memory_limit(cfg.memory_mb)
    if problem:
        sys.stderr.write(f"error: {problem}\n")
        sys.exit(2)
    me = f"{socket.gethostname()}:{os.getpid()}:"
    idle = 0.05
    while not stop.is_set():
        if parent is not None and os.getppid() != parent:
            return
        owner = me + uuid.uuid4().hex[:12]
        try:
            with Read() as session:  # idle: look without taking SQLite's write lock
                waiting = jobs.claimable(session)
            task = None
            if waiting:
                with Session() as session:
                    job = jobs.claim(session, owner, cfg.lease_s)
                    task = _job_dict(session, job) if job is not None else None
        except Exception as exc:  # the database is away (restarting): wait and try again
            sys.stderr.write(f"note: cannot claim a job ({type(exc).__name__}: {exc}); retrying\n")
            time.sleep(1.0)
            continue
        if task is None:
            time.sleep(idle)
            idle = min(0.5, idle * 1.5)
            continue
        idle = 0.05
        task["blob"] = str(store.blob_path(task["sha256"], task["ext"]))
        done = threading.Event()
        beat = threading.Thread(target=_heartbeats, args=(Session, task["id"], owner, cfg.lease_s, done), daemon=True)
        beat.start()
        reply = run_job(store, task)
        done.set()
        beat.join()
        _finish(Session, task["id"], owner, reply)
        if reply.get("restart"):
            return


def _heartbeats(Session, job_id: int, owner: str, lease_s: float, done: threading.Event) -> None:
    from . import jobs

    while not done.wait(max(0.2, lease_s / 3.0)):
        try:
            with Session() as session:
                if not jobs.heartbeat(session, job_id, owner, lease_s):
                    return
        except Exception:
            pass  # the database is away: the next beat tries again


def _finish(Session, job_id: int, owner: str, reply: dict) -> None:
    from . import jobs

    for attempt in range(60):  # the database may be restarting: keep the result for a minute
        try:
            with Session() as session:
                if reply["status"] == "done":
                    jobs.complete(session, job_id, owner, reply.get("plan_json"), reply.get("selection"))
                else:
                    jobs.fail(session, job_id, owner, reply["error"])
            return
        except Exception as exc:
            sys.stderr.write(f"note: cannot record job {job_id} ({type(exc).__name__}); retrying\n")
            time.sleep(1.0)


# -- the supervisor -----------------------------------------------------------------------------


class Supervisor:
    """Starts ``config.workers`` worker processes, replaces the dead, kills the overdue.

    A worker that dies in a job leaves the job running under its lease; it is claimed again
    once the lease runs out (at most ``max_attempts`` claims).  A job over the time limit
    fails with the limit's message (it would take as long again)."""

    def __init__(self, config, Session):
        self.config = config
        self.Session = Session
        # with a dask scheduler: one dispatcher process (config.workers jobs in flight on the cluster)
        self.procs: list[subprocess.Popen | None] = [None] * (1 if config.scheduler else config.workers)
        self.logs: list[Path] = []
        self.stop_event = threading.Event()
        self.thread: threading.Thread | None = None
        self.error: str | None = None  # why no worker runs (a refusal, see _refusal)
        n = len(self.procs)
        self.born, self.quick, self.not_before = [0.0] * n, [0] * n, [0.0] * n
        self.host = socket.gethostname()

    def _spawn(self, i: int) -> subprocess.Popen:
        import gripselect

        from ..batch import _THREAD_VARS

        self.born[i] = time.monotonic()
        env = dict(os.environ)
        for var in _THREAD_VARS:
            env.setdefault(var, "1")
        root = str(Path(gripselect.__file__).resolve().parents[1])
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        cfg = json.dumps(self.config.to_dict())
        main = "dask_main" if self.config.scheduler else "worker_main"
        code = f"from gripselect.service.worker import {main}; {main}({cfg!r}, {os.getpid()!r})"
        logdir = Path(self.config.data).resolve() / "logs"
        logdir.mkdir(parents=True, exist_ok=True)
        with open(self._log(i), "ab") as log:
            return subprocess.Popen([sys.executable, "-c", code], env=env, stdin=subprocess.DEVNULL,
                                    stdout=subprocess.DEVNULL, stderr=log, start_new_session=True, close_fds=True)

    def start(self) -> None:
        for i in range(len(self.procs)):
            self.procs[i] = self._spawn(i)
        self.thread = threading.Thread(target=self._loop, name="gripselect-supervisor", daemon=True)
        self.thread.start()

    def _log(self, i: int) -> Path:
        return Path(self.config.data).resolve() / "logs" / f"worker-{i}.log"

    def _refusal(self, i: int, p: subprocess.Popen) -> str | None:
        """The message of a worker that exited by itself with exit code 2 (its settings cannot
        work, e.g. a memory limit below what it maps at start), else None."""
        if p.returncode != 2:
            return None
        try:
            with open(self._log(i), "rb") as fh:
                fh.seek(max(0, fh.seek(0, os.SEEK_END) - 2000))
                lines = fh.read().decode("utf-8", "replace").strip().splitlines()
        except OSError:
            return None
        return lines[-1] if lines and lines[-1].startswith("error: ") else None

    @property
    def pids(self) -> list[int]:
        return [p.pid for p in self.procs if p is not None]

    def _loop(self) -> None:
        from sqlalchemy import select

        from .db import Job

        while not self.stop_event.wait(0.25):
            for i, p in enumerate(self.procs):
                if p is not None and p.poll() is not None and not self.stop_event.is_set():
                    problem = self._refusal(i, p)
                    if problem:  # it would refuse again: no new one, and /health says why
                        self.error = problem
                        self.procs[i] = None
                        sys.stderr.write(f"gripselect serve: a worker cannot run, so none is started: {problem}\n")
                    elif time.monotonic() >= self.not_before[i]:
                        quick = time.monotonic() - self.born[i] < 10.0  # died young: crashing at start?
                        self.quick[i] = self.quick[i] + 1 if quick else 0
                        self.procs[i] = self._spawn(i)
                        # from the second quick death on, wait 1, 2, 4 … 30 s before the next one
                        self.not_before[i] = time.monotonic() + (min(30.0, 2.0 ** (self.quick[i] - 2))
                                                                 if self.quick[i] >= 2 else 0.0)
            timeout = self.config.timeout_s
            if not timeout or self.config.scheduler:  # on a cluster, each dask task keeps the time limit
                continue
            try:
                with self.Session() as session:
                    now = time.time()
                    for i, p in enumerate(self.procs):
                        if p is None:
                            continue
                        prefix = f"{self.host}:{p.pid}:"
                        late = session.scalars(select(Job).where(
                            Job.status == "running", Job.lease_owner.startswith(prefix, autoescape=True),
                            Job.started < now - timeout)).all()
                        for job in late:
                            self._kill(p)
                            from . import jobs

                            msg = LimitError(f"planning took longer than the limit of {timeout:g} s; the worker was killed")
                            jobs.fail(session, job.id, job.lease_owner, _cli_error(msg))
            except Exception:
                pass  # the database is away; the next round tries again

    @staticmethod
    def _kill(p: subprocess.Popen) -> None:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        try:
            p.wait(timeout=10)
        except Exception:
            pass

    def stop(self) -> None:
        """Stop the workers; their running jobs go back to the queue (the attempt does not count)."""
        from . import jobs

        self.stop_event.set()
        if self.thread is not None:
            self.thread.join(timeout=5)
        for p in self.procs:
            if p is not None:
                self._kill(p)
        try:
            with self.Session() as session:
                for p in self.procs:
                    if p is not None:
                        jobs.release(session, f"{self.host}:{p.pid}:")
        except Exception:
            pass  # the leases run out instead


# -- reading uploads in a separate process -------------------------------------------------------


def inspect_upload(folder: str, filename: str, units: str | None) -> dict:
    """Read the upload ``folder/filename`` as ``gripselect inspect`` would: {"summary", "entities"} or {"error"}."""
    from ..limits import Limits
    from ..readers import read_part
    from ..report.jsonout import part_to_dict

    here = os.getcwd()
    os.chdir(folder)
    try:
        part = read_part(filename, units=units, limits=Limits.from_env())
        return {"summary": part_to_dict(part), "entities": sorted(part.entities)}
    except MemoryError:
        return {"error": _cli_error(LimitError("ran out of memory reading the part"))}
    except GripselectError as exc:
        return {"error": _cli_error(exc)}
    except Exception as exc:
        return {"error": f"error: {filename}: the file could not be read ({type(exc).__name__}: {exc})"}
    finally:
        os.chdir(here)


def inspect_main(memory_mb: float | None) -> None:
    """The reader process: one JSON request per line on stdin, one JSON reply per line."""
    from ..batch import _set_memory_limit, _warm

    out = os.fdopen(os.dup(1), "w", encoding="utf-8")
    os.dup2(2, 1)  # whatever a library prints goes to stderr, not into the replies
    _warm(False)  # the CAD reader (OCP, ~2 s of imports) loads with the first CAD part
    problem = _set_memory_limit(memory_mb)
    for line in sys.stdin:
        req = json.loads(line)
        reply = {"error": f"error: {problem}"} if problem else inspect_upload(req["folder"], req["filename"], req["units"])
        out.write(json.dumps(reply) + "\n")
        out.flush()


class Inspector:
    """A reader process kept for uploads, so that a reader crash (OCCT on a damaged file)
    or a runaway read costs that process, not the server: it is replaced."""

    def __init__(self, memory_mb: float | None, timeout_s: float | None):
        self.memory_mb = memory_mb
        self.timeout_s = timeout_s
        self.lock = threading.Lock()
        self.proc: subprocess.Popen | None = None

    def _start(self) -> subprocess.Popen:
        import gripselect

        if self.proc is None or self.proc.poll() is not None:
            env = dict(os.environ)
            root = str(Path(gripselect.__file__).resolve().parents[1])
            env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
            code = f"from gripselect.service.worker import inspect_main; inspect_main({self.memory_mb!r})"
            self.proc = subprocess.Popen([sys.executable, "-c", code], env=env, stdin=subprocess.PIPE,
                                         stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                                         start_new_session=True)
        return self.proc

    def _reset(self) -> None:
        proc, self.proc = self.proc, None
        if proc is not None:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            proc.wait()
            for f in (proc.stdin, proc.stdout):
                try:
                    f.close()
                except Exception:
                    pass

    def read(self, folder: Path, filename: str, units: str | None) -> dict:
        import select

        with self.lock:
            proc = self._start()
            try:
                proc.stdin.write(json.dumps({"folder": str(folder), "filename": filename, "units": units}) + "\n")
                proc.stdin.flush()
            except (BrokenPipeError, OSError):
                self._reset()
                return {"error": f"error: {filename}: the file reader could not start"}
            limit = (self.timeout_s or 0) + 120.0 if self.timeout_s else None  # + the reader's start
            ready, _, _ = select.select([proc.stdout], [], [], limit)
            if not ready:
                self._reset()
                return {"error": _cli_error(LimitError(f"{filename}: reading took longer than {self.timeout_s:g} s"))}
            line = proc.stdout.readline()
            if not line:
                self._reset()
                return {"error": f"error: {filename}: the file crashed the reader (a damaged file?)"}
            return json.loads(line)

    def close(self) -> None:
        with self.lock:
            if self.proc is not None:
                try:
                    self.proc.stdin.close()
                    self.proc.wait(timeout=5)
                except Exception:
                    pass
            self._reset()


# -- a dask.distributed cluster as the workers (gripselect serve --scheduler) --------------------


def check_scheduler(address: str, timeout_s: float = 10.0) -> None:
    """UsageError unless dask.distributed is installed and a scheduler answers at ``address``."""
    from ..errors import UsageError
    from ..extras import require

    Client = require("distributed", "cluster", "serve --scheduler").Client
    try:
        client = Client(address, timeout=f"{timeout_s}s")
    except Exception as exc:
        raise UsageError(f"cannot connect to the dask scheduler at {address}: {type(exc).__name__}: {exc}") from None
    client.close()


def job_main(memory_mb: float | None) -> None:
    """A one-job process next to a dask worker: a job (JSON) on stdin, its reply (JSON) on stdout."""
    from ..batch import _set_memory_limit
    from .store import Store

    out = os.fdopen(os.dup(1), "w", encoding="utf-8")
    os.dup2(2, 1)  # whatever a library prints goes to stderr, not into the reply
    task = json.loads(sys.stdin.read())
    problem = _set_memory_limit(memory_mb)
    reply = {"status": "failed", "error": f"error: {problem}"} if problem else run_job(Store(task["data"]), task)
    out.write(json.dumps(reply) + "\n")
    out.flush()


def dask_job(task: dict, timeout_s: float | None, memory_mb: float | None) -> dict:
    """A dask task: do one job in a process of its own, under the time and memory limits
    (a crash or a runaway job costs that process, never the dask worker)."""
    import gripselect

    env = dict(os.environ)
    root = str(Path(gripselect.__file__).resolve().parents[1])
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    code = f"from gripselect.service.worker import job_main; job_main({memory_mb!r})"
    proc = subprocess.Popen([sys.executable, "-c", code], env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, err = proc.communicate(json.dumps(task), timeout=timeout_s or None)
    except subprocess.TimeoutExpired:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        proc.communicate()
        msg = LimitError(f"planning took longer than the limit of {timeout_s:g} s; the worker was killed")
        return {"status": "failed", "error": _cli_error(msg)}
    if proc.returncode != 0 or not out.strip():
        from ..batch import _signal_name

        last = " | ".join(err.strip().splitlines()[-3:])
        return {"status": "retry", "error": f"error: the job's process died ({_signal_name(proc.returncode)}) on "
                                            f"{socket.gethostname()}" + (f": {last}" if last else "")}
    return json.loads(out.strip().splitlines()[-1])


def dask_main(config_json: str, parent: int | None = None) -> None:
    """The dispatcher of ``--scheduler``: claim up to ``workers`` jobs, run each as a dask
    task, renew their leases while they run, finish them as they end.  It holds the leases,
    so if it dies its jobs are claimed again when the leases run out."""
    from distributed import Client

    from ..batch import _die_with_parent
    from . import jobs
    from .config import ServiceConfig
    from .db import is_sqlite, make_engine, sessionmaker_for
    from .store import Store

    _die_with_parent(parent)
    cfg = ServiceConfig.from_dict(json.loads(config_json))
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    store = Store(cfg.data)
    Session = sessionmaker_for(make_engine(cfg.url))
    Read = sessionmaker_for(make_engine(cfg.url, read_only=True)) if is_sqlite(cfg.url) else Session
    client = Client(cfg.scheduler, timeout="30s")
    capacity = max(1, cfg.workers)
    me = f"{socket.gethostname()}:{os.getpid()}:"
    running: dict = {}  # future -> (job id, owner)
    last_beat = time.monotonic()
    try:
        while not stop.is_set():
            if parent is not None and os.getppid() != parent:
                return
            try:
                while len(running) < capacity:
                    with Read() as session:
                        if not jobs.claimable(session):
                            break
                    owner = me + uuid.uuid4().hex[:12]
                    with Session() as session:
                        job = jobs.claim(session, owner, cfg.lease_s)
                        task = _job_dict(session, job) if job is not None else None
                    if task is None:
                        break
                    task["blob"] = str(store.blob_path(task["sha256"], task["ext"]))
                    task["data"] = str(store.root)
                    fut = client.submit(dask_job, task, cfg.timeout_s, cfg.memory_mb, pure=False, retries=0,
                                        key=f"gripselect-job-{task['id']}-{owner.rsplit(':', 1)[-1]}")
                    running[fut] = (task["id"], owner)
                if time.monotonic() - last_beat > max(0.2, cfg.lease_s / 3.0):
                    with Session() as session:
                        for job_id, owner in list(running.values()):
                            jobs.heartbeat(session, job_id, owner, cfg.lease_s)
                    last_beat = time.monotonic()
            except Exception as exc:  # the database is away (restarting): try again
                sys.stderr.write(f"note: cannot claim or renew jobs ({type(exc).__name__}: {exc}); retrying\n")
                time.sleep(1.0)
            if not running:
                time.sleep(0.25)
                continue
            done = [f for f in running if f.done()]
            if not done:
                time.sleep(0.1)
            for fut in done:
                job_id, owner = running.pop(fut)
                try:
                    reply = fut.result()
                except Exception as exc:  # the dask worker was lost, or the task could not run
                    reply = {"status": "retry", "error": f"error: the dask task failed ({type(exc).__name__}: {exc})"}
                fut.release()
                if reply["status"] == "retry":
                    _retry(Session, job_id, owner, reply["error"])
                else:
                    _finish(Session, job_id, owner, reply)
    finally:
        for fut in running:
            fut.cancel()
        client.close()


def _retry(Session, job_id: int, owner: str, error: str) -> None:
    """Queue the job again (if attempts remain; else it fails with ``error``)."""
    from . import jobs

    for attempt in range(60):
        try:
            with Session() as session:
                jobs.fail(session, job_id, owner, error, retry=True)
            return
        except Exception:
            time.sleep(1.0)
