"""The database: SQLAlchemy 2 models, engines, and the check that the schema is migrated.

Tables (docs/service.md): ``parts`` (a part number) → ``revisions`` (one uploaded file
each, content-addressed by sha256); ``devices`` (uploaded gripper/vise TOML); ``cells``
(a gripper, a vise, the table and the part's pose, as a setup file); ``jobs`` (plans and
renders: the queue); ``tokens`` (sha256 of API tokens).  Times are UNIX seconds (float).
"""

from __future__ import annotations

import time
from importlib import resources
from pathlib import Path

from sqlalchemy import (JSON, Boolean, Float, ForeignKey, Integer, String, Text, UniqueConstraint, create_engine,
                        event)
from sqlalchemy.engine import Engine
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship, sessionmaker

from ..errors import GripselectError, UsageError

__all__ = ["Base", "PartRow", "Revision", "DeviceRow", "CellRow", "Job", "Token", "make_engine", "sessionmaker_for",
           "upgrade", "check_migrated", "NotMigrated", "JOB_STATUSES", "is_sqlite"]

#: every status of a job
JOB_STATUSES = ("queued", "running", "done", "failed")


class NotMigrated(GripselectError):
    """The database has no schema, or an older one: run ``gripselect db upgrade``."""


class Base(DeclarativeBase):
    pass


def _now() -> float:
    return time.time()


class PartRow(Base):
    __tablename__ = "parts"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    number: Mapped[str] = mapped_column(String(200), unique=True)
    name: Mapped[str] = mapped_column(String(200))
    created: Mapped[float] = mapped_column(Float, default=_now)
    revisions: Mapped[list["Revision"]] = relationship(back_populates="part", order_by="Revision.revision")


class Revision(Base):
    __tablename__ = "revisions"
    __table_args__ = (UniqueConstraint("part_id", "revision"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    part_id: Mapped[int] = mapped_column(ForeignKey("parts.id"), index=True)
    revision: Mapped[int] = mapped_column(Integer)
    sha256: Mapped[str] = mapped_column(String(64), index=True)
    filename: Mapped[str] = mapped_column(String(255))
    format: Mapped[str] = mapped_column(String(20))
    size: Mapped[int] = mapped_column(Integer)
    units: Mapped[str | None] = mapped_column(String(20), nullable=True)  # as given with the upload (None: the file's)
    material: Mapped[str | None] = mapped_column(String(40), nullable=True)
    summary: Mapped[dict] = mapped_column(JSON)  # part_to_dict of the part as read
    entities: Mapped[list] = mapped_column(JSON)  # entity names (faces, surfaces, edges)
    operations: Mapped[list] = mapped_column(JSON)  # [{"name", "expose": [...]}]
    created: Mapped[float] = mapped_column(Float, default=_now)
    part: Mapped[PartRow] = relationship(back_populates="revisions")


class DeviceRow(Base):
    __tablename__ = "devices"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200), unique=True)
    kind: Mapped[str] = mapped_column(String(20))
    sha256: Mapped[str] = mapped_column(String(64))
    toml: Mapped[str] = mapped_column(Text)
    summary: Mapped[dict] = mapped_column(JSON)
    created: Mapped[float] = mapped_column(Float, default=_now)


class CellRow(Base):
    __tablename__ = "cells"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200), unique=True)
    spec: Mapped[dict] = mapped_column(JSON)  # the cell as given
    setup_toml: Mapped[str] = mapped_column(Text)  # the setup file made from it
    sha256: Mapped[str] = mapped_column(String(64))
    created: Mapped[float] = mapped_column(Float, default=_now)


class Job(Base):
    """A plan (kind ``plan``) or a picture/report of a plan (kind ``png``, ``html``): the queue.

    ``dedupe`` is the cache key while the job is queued, running or done, and NULL once
    it failed: a unique column, so two equal requests share one job.
    ``lease_owner``/``lease_until``: who claimed it and until when; a worker finishes
    a job only while it still owns it (so a job completes once).
    """

    __tablename__ = "jobs"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    kind: Mapped[str] = mapped_column(String(10), default="plan")
    parent_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id"), nullable=True)
    revision_id: Mapped[int] = mapped_column(ForeignKey("revisions.id"), index=True)
    cell_id: Mapped[int | None] = mapped_column(ForeignKey("cells.id"), nullable=True)
    request: Mapped[dict] = mapped_column(JSON)  # the request as given (for display)
    settings: Mapped[dict] = mapped_column(JSON)  # batch.Settings.to_dict() with stored paths
    cache_key: Mapped[str] = mapped_column(String(64), index=True)
    dedupe: Mapped[str | None] = mapped_column(String(80), unique=True, nullable=True)
    status: Mapped[str] = mapped_column(String(10), default="queued", index=True)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    max_attempts: Mapped[int] = mapped_column(Integer, default=3)
    lease_owner: Mapped[str | None] = mapped_column(String(120), nullable=True)
    lease_until: Mapped[float | None] = mapped_column(Float, nullable=True)
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    plan_json: Mapped[str | None] = mapped_column(Text, nullable=True)
    selection: Mapped[str | None] = mapped_column(String(20), nullable=True)
    completions: Mapped[int] = mapped_column(Integer, default=0)
    created: Mapped[float] = mapped_column(Float, default=_now)
    started: Mapped[float | None] = mapped_column(Float, nullable=True)
    finished: Mapped[float | None] = mapped_column(Float, nullable=True)
    revision: Mapped[Revision] = relationship()


class Token(Base):
    __tablename__ = "tokens"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    sha256: Mapped[str] = mapped_column(String(64), unique=True)
    created: Mapped[float] = mapped_column(Float, default=_now)
    revoked: Mapped[bool] = mapped_column(Boolean, default=False)


def _sqlite_pragmas(dbapi_conn, _record) -> None:
    dbapi_conn.isolation_level = None  # SQLAlchemy's "begin" event below starts transactions
    cur = dbapi_conn.cursor()
    cur.execute("PRAGMA journal_mode=WAL")
    cur.execute("PRAGMA busy_timeout=30000")
    cur.execute("PRAGMA foreign_keys=ON")
    cur.close()


def is_sqlite(url: str) -> bool:
    return url.startswith("sqlite")


def make_engine(url: str, *, read_only: bool = False) -> Engine:
    """An engine for ``url``: SQLite in WAL mode with a long busy timeout (many processes
    write one file), PostgreSQL with pre-ping (reconnects after a server restart).

    On SQLite every transaction of the normal engine takes the write lock when it starts
    (``BEGIN IMMEDIATE``): one writer at a time, waiting instead of failing when a read
    turns into a write.  ``read_only``: an engine for transactions that only read
    (plain ``BEGIN``): in WAL mode they read a snapshot and never wait for a writer, so
    reads (tokens, cached plans, listings) do not queue behind the workers' claims."""
    from sqlalchemy.exc import ArgumentError, NoSuchModuleError

    try:
        if is_sqlite(url):
            path = url.split("///", 1)[-1]
            if path and path != ":memory:":
                try:
                    Path(path).parent.mkdir(parents=True, exist_ok=True)
                except OSError as exc:
                    raise UsageError(f"cannot create the folder of the database {path}: {exc.strerror or exc}") from None
            engine = create_engine(url, connect_args={"timeout": 30, "check_same_thread": False}, pool_pre_ping=True)
            event.listen(engine, "connect", _sqlite_pragmas)
            begin = "BEGIN" if read_only else "BEGIN IMMEDIATE"
            event.listen(engine, "begin", lambda conn: conn.exec_driver_sql(begin))
            return engine
        return create_engine(url, pool_pre_ping=True, pool_size=10, max_overflow=20)
    except (ArgumentError, NoSuchModuleError, ImportError, TypeError) as exc:
        raise UsageError(f"--db {_safe(url)}: not a database URL gripselect can use ({type(exc).__name__}: {exc}); "
                         f"give sqlite:///FILE or postgresql+psycopg://USER@HOST:PORT/DB") from None


def sessionmaker_for(engine: Engine):
    return sessionmaker(engine, expire_on_commit=False)


def _alembic_config(url: str):
    from alembic.config import Config

    cfg = Config()
    cfg.set_main_option("script_location", str(resources.files("gripselect.service") / "migrations"))
    cfg.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    return cfg


def head_revision() -> str:
    from alembic.script import ScriptDirectory

    return ScriptDirectory.from_config(_alembic_config("sqlite://")).get_current_head()


def current_revision(engine: Engine) -> str | None:
    from alembic.runtime.migration import MigrationContext

    with engine.connect() as conn:
        return MigrationContext.configure(conn).get_current_revision()


def upgrade(url: str) -> tuple[str | None, str]:
    """Migrate the database at ``url`` to the newest schema: (revision before, after)."""
    from alembic import command

    engine = make_engine(url)
    try:
        before = current_revision(engine)
    except Exception as exc:
        raise GripselectError(f"cannot connect to the database {_safe(url)}: {type(exc).__name__}: {exc}") from None
    finally:
        engine.dispose()
    command.upgrade(_alembic_config(url), "head")
    return before, head_revision()


def check_migrated(engine: Engine) -> None:
    """NotMigrated unless the database is at the newest schema."""
    url = engine.url.render_as_string(hide_password=True)
    try:
        now = current_revision(engine)
    except Exception as exc:
        raise GripselectError(f"cannot connect to the database {url}: {type(exc).__name__}: {exc}") from None
    head = head_revision()
    if now != head:
        state = "has no gripselect schema" if now is None else f"is at schema revision {now}, not {head}"
        raise NotMigrated(f"the database {url} {state}: it is not migrated; run `gripselect db upgrade` "
                          f"with the same --data/--db first")


def _safe(url: str) -> str:
    from sqlalchemy.engine import make_url

    try:
        return make_url(url).render_as_string(hide_password=True)
    except Exception:  # not a URL: show it, unless it may hold a password
        return repr(url) if "@" not in url else "(a URL that cannot be parsed)"
