"""Helpers of the service tests: data folders, tokens, servers on 127.0.0.1, a throw-away PostgreSQL."""

from __future__ import annotations

import glob
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
CUBE = SRC / "gripselect" / "examples" / "cube.flat"
SHAFT = SRC / "gripselect" / "examples" / "shaft.flat"
CUBE_PLAN = {"gripper": "cdws-gripper", "vise": "cdws-vise", "rest_on": "f4", "expose": ["S2"]}


def env() -> dict:
    e = dict(os.environ)
    e["PYTHONPATH"] = str(SRC) + (os.pathsep + e["PYTHONPATH"] if e.get("PYTHONPATH") else "")
    return e


def cli(*args: str, cwd: str | Path | None = None, check: bool = True) -> subprocess.CompletedProcess:
    """Run the gripselect entry point."""
    p = subprocess.run([sys.executable, "-c", "from gripselect.cli import main; main()", *args], capture_output=True,
                       text=True, env=env(), cwd=cwd, timeout=300)
    if check and p.returncode != 0:
        raise AssertionError(f"gripselect {' '.join(args)} exited {p.returncode}: {p.stderr}")
    return p


def db_args(data: Path, url: str | None) -> list[str]:
    return ["--data", str(data)] + (["--db", url] if url else [])


def sqlite_url(data: Path) -> str:
    return f"sqlite:///{(Path(data).resolve() / 'gripselect.db').as_posix()}"


def migrate(data: Path, url: str | None) -> None:
    """What `gripselect db upgrade --data DATA [--db URL]` does, in this process (quicker;
    the command itself is tested in test_service.py)."""
    from gripselect.service.db import upgrade

    upgrade(url or sqlite_url(data))


def make_token(data: Path, url: str | None, name: str = "tests") -> str:
    """What `gripselect token create` does, in this process."""
    from gripselect.service.app import create_token

    return create_token(url or sqlite_url(data), name)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(predicate, timeout: float, step: float = 0.2, what: str = "condition"):
    """Poll ``predicate`` until it returns a true value (bounded by ``timeout``)."""
    end = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > end:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(step)


class Server:
    """``gripselect serve`` in a subprocess on 127.0.0.1 and a free port."""

    def __init__(self, data: Path, url: str | None, *args: str):
        import httpx

        self.data, self.url, self.args = data, url, args
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        self.log = open(Path(data).parent / f"server-{self.port}.log", "ab")
        self.proc = subprocess.Popen(
            [sys.executable, "-c", "from gripselect.cli import main; main()", "serve", "--host", "127.0.0.1",
             "--port", str(self.port), *db_args(data, url), *args],
            env=env(), stdout=self.log, stderr=self.log, start_new_session=True)
        self.http = httpx.Client(base_url=self.base, timeout=30)

        def up():
            if self.proc.poll() is not None:
                raise AssertionError(f"the server exited {self.proc.returncode}: {self.log_text()}")
            try:
                return self.http.get("/health").status_code == 200
            except httpx.TransportError:
                return False

        wait_for(up, 120, what="the server to answer")

    def log_text(self) -> str:
        self.log.flush()
        return (Path(self.data).parent / f"server-{self.port}.log").read_text(errors="replace")[-3000:]

    def workers(self) -> list[int]:
        return self.http.get("/health").json()["workers"]

    def kill9(self) -> None:
        os.kill(self.proc.pid, signal.SIGKILL)
        self.proc.wait(timeout=30)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=10)
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)  # anything left of its group (workers)
        except (ProcessLookupError, PermissionError):
            pass
        self.http.close()
        self.log.close()


# -- PostgreSQL -------------------------------------------------------------------------------------


def pg_bin() -> Path | None:
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"))
    return Path(found[-1]).parent if found else None


class PgCluster:
    """A throw-away PostgreSQL cluster in a temp folder on a loopback port, as the
    ``postgres`` user when we are root (the server refuses to run as root)."""

    def __init__(self):
        self.bin = pg_bin()
        self.dir = Path(tempfile.mkdtemp(prefix="gs-pg-"))
        self.port = free_port()
        self.as_root = os.geteuid() == 0
        if self.as_root:
            shutil.chown(self.dir, "postgres")
        self._run("initdb", "-D", str(self.dir / "data"), "-A", "trust", "-U", "gs", "-E", "UTF8")
        self.start()

    def _run(self, tool: str, *args: str) -> None:
        cmd = [str(self.bin / tool), *args]
        if self.as_root:
            cmd = ["runuser", "-u", "postgres", "--", *cmd]
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        if p.returncode != 0:
            raise RuntimeError(f"{tool} failed: {p.stdout}{p.stderr}")

    def start(self) -> None:
        self._run("pg_ctl", "-D", str(self.dir / "data"), "-w", "-l", str(self.dir / "log"), "-o",
                  f"-p {self.port} -k {self.dir} -c listen_addresses=127.0.0.1 -c fsync=off", "start")

    def stop(self, mode: str = "fast") -> None:
        self._run("pg_ctl", "-D", str(self.dir / "data"), "-w", "-m", mode, "stop")

    def restart(self) -> None:
        self._run("pg_ctl", "-D", str(self.dir / "data"), "-w", "-m", "fast", "-l", str(self.dir / "log"), "-o",
                  f"-p {self.port} -k {self.dir} -c listen_addresses=127.0.0.1 -c fsync=off", "restart")

    def new_database(self, prefix: str) -> str:
        import uuid

        import psycopg

        name = f"{prefix}_{uuid.uuid4().hex[:8]}"
        with psycopg.connect(f"host=127.0.0.1 port={self.port} user=gs dbname=postgres", autocommit=True) as conn:
            conn.execute(f'CREATE DATABASE "{name}"')
        return f"postgresql+psycopg://gs@127.0.0.1:{self.port}/{name}"

    def close(self) -> None:
        try:
            self.stop("immediate")
        except Exception:
            pass
        shutil.rmtree(self.dir, ignore_errors=True)


_SHARED: list[PgCluster] = []


def pg_or_skip() -> PgCluster:
    """The test session's throw-away cluster (started once, removed at exit); each test
    makes its own database in it (:meth:`PgCluster.new_database`)."""
    if pg_bin() is None:
        msg = "PostgreSQL tests skipped: no /usr/lib/postgresql/*/bin/initdb (apt-get install postgresql; make test does)"
        print(msg)
        pytest.skip(msg)
    if os.geteuid() == 0 and shutil.which("runuser") is None:
        pytest.skip("PostgreSQL tests skipped: running as root without runuser to become the postgres user")
    if not _SHARED:
        import atexit

        _SHARED.append(PgCluster())
        atexit.register(_SHARED[0].close)
    return _SHARED[0]
