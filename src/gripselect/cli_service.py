"""The service's commands: ``gripselect serve``, ``gripselect db upgrade``, ``gripselect token create``.

Registered on the main app by :mod:`gripselect.cli`; the service's modules (FastAPI,
SQLAlchemy, …, the ``[service]`` extra) load only when one of these commands runs.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import List, Optional

import typer

from .errors import GripselectError, UsageError

DATA_OPT = typer.Option(Path("gripselect-data"), "--data", help="Data directory: stored files, and the SQLite database unless --db is given.")
DB_OPT = typer.Option(None, "--db", help="Database URL (default: sqlite:///DATA/gripselect.db; PostgreSQL: postgresql+psycopg://USER@HOST:PORT/DB).")

db_app = typer.Typer(no_args_is_help=True, help="The service's database.")
token_app = typer.Typer(no_args_is_help=True, help="API tokens of the service.")


def _need_service():
    """MissingExtraError (exit 2, naming the extra) unless the [service] extra is installed."""
    from .extras import EXTRAS, require

    for module in EXTRAS["service"]:
        require(module, "service", "the workcell service")


def _fail(message: str) -> None:
    from .report.table import clean  # control characters escaped, as the other commands do

    sys.stderr.write(f"error: {clean(message)}\n")
    raise typer.Exit(2)


def _config(data: Path, db: Optional[str], **kw):
    from .service.config import ServiceConfig

    return ServiceConfig(data=data, db=db, **kw)


def serve(
    host: str = typer.Option("127.0.0.1", "--host", help="Address to bind (default loopback only)."),
    port: int = typer.Option(8765, "--port", min=0, max=65535, help="Port to bind."),
    data: Path = DATA_OPT,
    db: Optional[str] = DB_OPT,
    workers: int = typer.Option(2, "--workers", "-j", min=0, help="Worker processes that plan (0: queue only)."),
    timeout: float = typer.Option(300.0, "--timeout", min=0.0, help="Seconds one job may take; 0 = no limit."),
    memory_limit: float = typer.Option(4096.0, "--memory-limit", min=0.0, help="MiB of address space per worker (RLIMIT_AS); 0 = no limit."),
    lease: float = typer.Option(30.0, "--lease", min=0.5, help="Seconds a claimed job stays claimed without its worker's heartbeat."),
    retries: int = typer.Option(3, "--max-attempts", min=1, help="Claims of one job before it is failed (a worker that dies uses one)."),
    public_read: bool = typer.Option(False, "--public-read", help="Allow reads without a token (writes always need one)."),
    cors: List[str] = typer.Option([], "--cors-origin", help="Allow this origin by CORS (repeat; default: CORS off)."),
    max_upload_mb: float = typer.Option(64.0, "--max-upload-mb", min=0.001, help="Largest upload, MiB."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Plan on a dask.distributed cluster (its scheduler, tcp://HOST:PORT) instead of local workers; --workers is then the jobs in flight on it. Its machines must see --data at the same path."),
) -> None:
    """Run the workcell service: parts, devices, cells and plans behind an HTTP API, and a page at /."""
    try:
        _need_service()
        import uvicorn

        from .service.app import create_app

        cfg = _config(data, db, workers=workers, timeout_s=timeout or None, memory_mb=memory_limit or None,
                      lease_s=lease, max_attempts=retries, public_read=public_read, cors_origins=tuple(cors),
                      max_upload=int(max_upload_mb * 1024 * 1024), scheduler=scheduler or None)
        if cfg.scheduler:
            from .service.worker import check_scheduler

            if cfg.workers < 1:
                raise UsageError("--scheduler needs --workers of at least 1 (the jobs in flight on the cluster)")
            check_scheduler(cfg.scheduler)
        app = create_app(cfg)
        sock = _listen(host, port)
    except GripselectError as exc:
        _fail(str(exc))
    port = sock.getsockname()[1]
    shown = f"[{host}]" if ":" in host else host
    sys.stderr.write(f"gripselect serve: http://{shown}:{port}/ (data {Path(data).resolve()}, "
                     f"database {app.state.Session.kw['bind'].url.render_as_string(hide_password=True)})\n")
    uvicorn.Server(uvicorn.Config(app, log_level="warning")).run(sockets=[sock])


def _listen(host: str, port: int):
    """A socket bound to host:port (port 0: a free one), or UsageError saying why not."""
    import socket

    try:
        family = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0][0]
        sock = socket.socket(family, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        # accepted connections inherit it: without it a small answer waits ~40 ms for the
        # client's delayed ACK (Nagle), as measured by benchmarks/service.py
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.bind((host, port))
    except OSError as exc:
        raise UsageError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
    return sock


@db_app.command("upgrade")
def db_upgrade(data: Path = DATA_OPT, db: Optional[str] = DB_OPT) -> None:
    """Create or migrate the database schema (Alembic) to this gripselect's version."""
    try:
        _need_service()
        from .service.db import upgrade

        cfg = _config(data, db)
        before, after = upgrade(cfg.url)
    except GripselectError as exc:
        _fail(str(exc))
    except Exception as exc:  # a driver's error: unreachable server, bad URL
        _fail(f"cannot migrate the database: {type(exc).__name__}: {exc}")
    if before == after:
        print(f"the database is at the newest schema ({after})")
    else:
        print(f"migrated the database from {before or 'empty'} to {after}")


@token_app.command("create")
def token_create(
    name: str = typer.Option(..., "--name", help="Who the token is for (e.g. cell-3)."),
    data: Path = DATA_OPT,
    db: Optional[str] = DB_OPT,
) -> None:
    """Create an API token; it is printed once, as the last word (only its hash is stored)."""
    try:
        _need_service()
        from .service.app import create_token

        token = create_token(_config(data, db).url, name)
    except GripselectError as exc:
        _fail(str(exc))
    print(f"token for {name} (shown once; send it as 'Authorization: Bearer TOKEN'): {token}")


@token_app.command("list")
def token_list(data: Path = DATA_OPT, db: Optional[str] = DB_OPT) -> None:
    """List the API tokens: name, when made, revoked or not (the tokens themselves are not stored)."""
    try:
        _need_service()
        from .service.app import list_tokens

        rows = list_tokens(_config(data, db).url)
    except GripselectError as exc:
        _fail(str(exc))
    import datetime as dt

    for r in rows:
        when = dt.datetime.fromtimestamp(r["created"], dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
        print(f"{r['id']:>4}  {r['name']:<24} {when}  {'revoked' if r['revoked'] else 'valid'}")
    if not rows:
        print("no tokens (make one with `gripselect token create --name NAME`)")


@token_app.command("revoke")
def token_revoke(
    name: str = typer.Option(..., "--name", help="Revoke every token of this name."),
    data: Path = DATA_OPT,
    db: Optional[str] = DB_OPT,
) -> None:
    """Revoke the tokens of a name: the service refuses them from the next request on."""
    try:
        _need_service()
        from .service.app import revoke_tokens

        n = revoke_tokens(_config(data, db).url, name)
        if n == 0:
            raise UsageError(f"no valid token named {name!r} (see `gripselect token list`)")
    except GripselectError as exc:
        _fail(str(exc))
    print(f"revoked {n} token{'s' if n != 1 else ''} named {name}")


def register(app: typer.Typer) -> None:
    """Add serve, db and token to the main command line."""
    app.command()(serve)
    app.add_typer(db_app, name="db")
    app.add_typer(token_app, name="token")
