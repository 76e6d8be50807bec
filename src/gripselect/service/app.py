"""The FastAPI application: parts, devices, cells, plans, and the page at ``/``.

The fixed core (docs/service.md): ``POST /parts``, ``POST /plans``, ``GET /plans/{id}``,
``GET /plans/{id}/report.html``.  Everything a client may send is checked before anything
is stored; bad input gets a 4xx with ``{"detail": "<what and where>"}``.
"""

from __future__ import annotations

import hashlib
import math
import json
import secrets
import threading
from collections import OrderedDict
from contextlib import asynccontextmanager
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

from fastapi import Depends, FastAPI, Request
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, RedirectResponse, Response
from fastapi.templating import Jinja2Templates
from sqlalchemy import func, select
from sqlalchemy.exc import IntegrityError

from .. import __version__
from ..errors import GripselectError
from . import jobs
from .config import PASS_KEYS, ServiceConfig
from .db import (CellRow, DeviceRow, Job, PartRow, Revision, Token, check_migrated, is_sqlite, make_engine,
                 sessionmaker_for)
from .store import Store
from .upload import HTTPProblem, read_multipart

__all__ = ["create_app", "create_token", "list_tokens", "revoke_tokens", "hash_token", "new_token"]

COOKIE = "gripselect_token"
#: bytes of one device file or cell
MAX_SMALL = 1 << 20
#: the options of POST /plans besides part, revision and cell
PLAN_KEYS = {"part", "revision", "cell", "gripper", "vise", "rest_on", "expose", "scoring", "material", "density",
             "approach_step", "table_clearance", "geometry", "posing", "operation"}

#: the fields of POST /tasks besides those of POST /plans
TASK_KEYS = {"command", "regrasp", "vise_at"}

CELL_KEYS = {"name", "gripper", "vise", "rest_on", "expose", "yaw_deg", "position_mm", "material", "density", "table"}


def hash_token(token: str) -> str:
    return hashlib.sha256(token.encode("utf-8")).hexdigest()


def new_token() -> str:
    return "gs_" + secrets.token_urlsafe(32)


def create_token(url: str, name: str) -> str:
    """A new API token named ``name`` in the database at ``url`` (its hash is stored; the
    token itself is returned, once).  NotMigrated unless the database is migrated."""
    from ..errors import UsageError

    if not name.strip():
        raise UsageError("--name must not be empty")
    engine = make_engine(url)
    try:
        check_migrated(engine)
        token = new_token()
        with sessionmaker_for(engine)() as session:
            session.add(Token(name=name, sha256=hash_token(token)))
            session.commit()
    finally:
        engine.dispose()
    return token


def list_tokens(url: str) -> list[dict]:
    """The tokens' names, times and states (NotMigrated unless the database is migrated)."""
    engine = make_engine(url)
    try:
        check_migrated(engine)
        with sessionmaker_for(engine)() as session:
            return [{"id": t.id, "name": t.name, "created": t.created, "revoked": t.revoked}
                    for t in session.scalars(select(Token).order_by(Token.id))]
    finally:
        engine.dispose()


def revoke_tokens(url: str, name: str) -> int:
    """Revoke the valid tokens named ``name``; how many."""
    engine = make_engine(url)
    try:
        check_migrated(engine)
        with sessionmaker_for(engine)() as session:
            rows = session.scalars(select(Token).where(Token.name == name, Token.revoked.is_(False))).all()
            for t in rows:
                t.revoked = True
            session.commit()
            return len(rows)
    finally:
        engine.dispose()


def _problem(status: int, message: str) -> JSONResponse:
    return JSONResponse({"detail": message}, status_code=status)


def create_app(config: ServiceConfig, *, start_workers: bool = True) -> FastAPI:
    """The application for ``config``.  NotMigrated if the database is not migrated.

    The workers (``config.workers`` processes) start and stop with the application's lifespan."""
    engine = make_engine(config.url)
    check_migrated(engine)
    Session = sessionmaker_for(engine)  # transactions that write
    read_engine = make_engine(config.url, read_only=True) if is_sqlite(config.url) else engine
    Read = sessionmaker_for(read_engine)  # transactions that only read (see db.make_engine)
    store = Store(config.data)
    compact = _CompactPlans()
    templates = Jinja2Templates(directory=str(resources.files("gripselect.service") / "templates"))
    state: dict[str, Any] = {}

    @asynccontextmanager
    async def lifespan(app):
        from .worker import Inspector, Supervisor

        state["inspector"] = Inspector(config.memory_mb, config.timeout_s)
        sup = Supervisor(config, Session) if (start_workers and config.workers > 0) else None
        state["supervisor"] = sup
        if sup is not None:
            sup.start()
        try:
            yield
        finally:
            if sup is not None:
                sup.stop()
            state["inspector"].close()
            engine.dispose()
            read_engine.dispose()

    # no /docs or /redoc: their pages load scripts from a CDN, and no request leaves the machine
    app = FastAPI(title="gripselect", version=__version__, lifespan=lifespan, docs_url=None, redoc_url=None,
                  description="Parts, devices, cells and grip/clamp plans of a workcell (docs/service.md).")
    app.state.config = config
    app.state.Session = Session
    app.state.store = store
    app.state.runtime = state
    if config.cors_origins:
        from fastapi.middleware.cors import CORSMiddleware

        app.add_middleware(CORSMiddleware, allow_origins=list(config.cors_origins), allow_methods=["GET", "POST"],
                           allow_headers=["Authorization", "Content-Type"])

    @app.exception_handler(HTTPProblem)
    async def _http_problem(request: Request, exc: HTTPProblem):
        return _problem(exc.status, str(exc))

    @app.exception_handler(GripselectError)
    async def _bad_input(request: Request, exc: GripselectError):
        return _problem(422, str(exc))

    # -- tokens
    def _token_of(request: Request) -> str | None:
        auth = request.headers.get("authorization")
        if auth:
            scheme, _, value = auth.partition(" ")
            if scheme.lower() != "bearer" or not value.strip():
                raise HTTPProblem(401, "the Authorization header must be 'Bearer <token>'")
            return value.strip()
        return request.cookies.get(COOKIE)

    def _check_token(request: Request, needed: bool) -> str | None:
        token = _token_of(request)
        if token is None:
            if needed:
                raise HTTPProblem(401, "this needs an API token: send 'Authorization: Bearer <token>' "
                                       "(make one with `gripselect token create --name NAME`)")
            return None
        with Read() as session:
            row = session.scalars(select(Token).where(Token.sha256 == hash_token(token))).first()
        if row is None or row.revoked:
            raise HTTPProblem(401, "the API token is not valid (unknown or revoked)")
        return row.name

    def reader(request: Request) -> str | None:
        return _check_token(request, not config.public_read)

    def writer(request: Request) -> str | None:
        return _check_token(request, True)

    # -- parts
    async def _store_part(up, number: str | None, name: str | None, material: str | None, units: str | None,
                          operations_text: str | None) -> dict:
        from starlette.concurrency import run_in_threadpool

        from ..readers import format_of

        try:
            if up.path is None:
                raise HTTPProblem(422, "the upload has no file: give the part file in the multipart field 'file'")
            fmt = format_of(up.filename)
            if up.size == 0:
                raise HTTPProblem(422, f"{up.filename}: the file is empty")
            for field, value in (("number", number), ("name", name)):
                if value is not None and len(value) > 200:
                    raise HTTPProblem(422, f"{field}: at most 200 characters, found {len(value)}")
            operations = _operations(operations_text)
            if material is not None:
                from ..devices import MATERIALS

                if material not in MATERIALS:
                    raise HTTPProblem(422, f"unknown material {material!r}; known: {', '.join(sorted(MATERIALS))}")
            if units is not None and units not in ("mm", "cm", "m", "in", "inch", "ft", "um"):
                raise HTTPProblem(422, f"unknown units {units!r}; give mm, cm, m, in, ft or um")
            read = await run_in_threadpool(state["inspector"].read, up.folder, up.filename, units)
            if "error" in read:
                raise HTTPProblem(422, read["error"])
            entities = set(read["entities"])
            for op in operations:
                bad = [e for e in op["expose"] if e not in entities]
                if bad:
                    raise HTTPProblem(422, f"operation {op['name']!r}: the part has no entity {', '.join(map(repr, bad))}")
            number = number.strip() if number and number.strip() else up.sha256[:12]
            ext = "." + up.filename.rsplit(".", 1)[-1]
            blob = store.blob_path(up.sha256, ext)
            store.put_file(up.path, blob)
            return await run_in_threadpool(_add_revision, number, name, up, fmt, units, material, read, operations)
        finally:
            up.discard()

    def _add_revision(number, name, up, fmt, units, material, read, operations) -> dict:
        for attempt in range(5):
            with Session() as session:
                part = session.scalars(select(PartRow).where(PartRow.number == number)).first()
                if part is None:
                    part = PartRow(number=number, name=name or read["summary"]["name"] or Path(up.filename).stem)
                    session.add(part)
                    session.flush()
                elif name:
                    part.name = name
                last = session.scalars(select(Revision).where(Revision.part_id == part.id)
                                       .order_by(Revision.revision.desc())).first()
                if (last is not None and last.sha256 == up.sha256 and last.filename == up.filename
                        and last.units == units and last.material == material and last.operations == operations):
                    session.commit()
                    return _revision_out(part, last, created=False)
                rev = Revision(part_id=part.id, revision=(last.revision + 1) if last else 1, sha256=up.sha256,
                               filename=up.filename, format=fmt, size=up.size, units=units, material=material,
                               summary=read["summary"], entities=read["entities"], operations=operations)
                session.add(rev)
                try:
                    session.commit()
                except IntegrityError:
                    session.rollback()
                    continue
                return _revision_out(part, rev, created=True)
        raise HTTPProblem(409, f"part {number}: too many uploads at once; try again")

    @app.post("/parts", status_code=201, tags=["parts"])
    async def post_part(request: Request, who=Depends(writer)):
        """Upload a part file (multipart ``file``; optional ``number``, ``name``, ``material``, ``units``,
        ``operations`` = JSON ``[{"name", "expose": [...]}]``): a new revision under the part number."""
        up = await read_multipart(request, store, config.max_upload)
        f = up.fields
        out = await _store_part(up, f.get("number"), f.get("name"), f.get("material") or None,
                                f.get("units") or None, f.get("operations"))
        return JSONResponse(out, status_code=201 if out.pop("created") else 200)

    @app.get("/parts", tags=["parts"])
    def list_parts(who=Depends(reader)):
        with Read() as session:
            parts = session.scalars(select(PartRow).order_by(PartRow.id)).all()
            return [_part_out(p) for p in parts]

    @app.get("/parts/{part_id}", tags=["parts"])
    def get_part(part_id: int, who=Depends(reader)):
        with Read() as session:
            p = session.get(PartRow, part_id)
            if p is None:
                raise HTTPProblem(404, f"no part {part_id}")
            return _part_out(p, full=True)

    # -- devices
    @app.post("/devices", status_code=201, tags=["devices"])
    async def post_device(request: Request, who=Depends(writer)):
        """Upload a gripper or vise TOML file (multipart ``file``), validated as the CLI validates it."""
        from starlette.concurrency import run_in_threadpool

        up = await read_multipart(request, store, MAX_SMALL)
        try:
            if up.path is None:
                raise HTTPProblem(422, "the upload has no file: give the device TOML in the multipart field 'file'")
            if not up.filename.endswith(".toml"):
                raise HTTPProblem(422, f"{up.filename}: a device file is TOML (.toml)")
            return await run_in_threadpool(_add_device, up)
        finally:
            up.discard()

    def _add_device(up) -> dict:
        from ..batch import _device_data
        from ..devices import builtin_devices, load_device

        folder = str(up.folder) + "/"
        try:
            dev = load_device(str(up.path))
        except GripselectError as exc:
            raise HTTPProblem(422, str(exc).replace(folder, "")) from None
        if dev.name in builtin_devices():
            raise HTTPProblem(409, f"{up.filename}: {dev.name!r} is the name of a built-in device; give it another name")
        text = up.path.read_text(encoding="utf-8")
        dest = store.device_path(up.sha256)
        store.put_file(up.path, dest)
        summary = _device_data(dev)
        with Session() as session:
            row = session.scalars(select(DeviceRow).where(DeviceRow.name == dev.name)).first()
            if row is None:
                row = DeviceRow(name=dev.name, kind=dev.kind, sha256=up.sha256, toml=text, summary=summary)
                session.add(row)
            else:
                row.kind, row.sha256, row.toml, row.summary = dev.kind, up.sha256, text, summary
            session.commit()
            return {"id": row.id, "name": row.name, "kind": row.kind, "sha256": row.sha256}

    @app.get("/devices", tags=["devices"])
    def list_devices(who=Depends(reader)):
        from ..batch import _device_data
        from ..devices import builtin_devices, load_device

        out = [dict(_device_data(load_device(n)), builtin=True) for n in builtin_devices()]
        with Read() as session:
            out += [dict(r.summary, builtin=False, sha256=r.sha256) for r in
                    session.scalars(select(DeviceRow).order_by(DeviceRow.id)).all()]
        return out

    def _device_spec(name: Any, kind: str) -> str | None:
        """A built-in name or the stored file of an uploaded device."""
        from ..devices import builtin_devices

        if name is None:
            return None
        if not isinstance(name, str) or not name:
            raise HTTPProblem(422, f"{kind}: expected a device name, found {name!r}")
        if name in builtin_devices():
            return name
        with Read() as session:
            row = session.scalars(select(DeviceRow).where(DeviceRow.name == name)).first()
        if row is None:
            raise HTTPProblem(422, f"{kind}: no device {name!r}: not a built-in ({', '.join(builtin_devices())}) "
                                   f"and not uploaded (POST /devices)")
        if row.kind != kind:
            raise HTTPProblem(422, f"{kind}: device {name!r} is a {row.kind}, not a {kind}")
        return str(store.device_path(row.sha256))

    # -- cells
    @app.post("/cells", status_code=201, tags=["cells"])
    async def post_cell(request: Request, who=Depends(writer)):
        """A cell: JSON ``{"name", "gripper", "vise", "rest_on", "expose", "yaw_deg", "position_mm",
        "material", "density", "table"}``, kept as a setup file and validated as ``--setup`` is.
        ``table``: what the part rests on, a name or ``{"name", "clearance_mm"}`` (the fingertips'
        clearance above it, the plan's ``table_clearance``)."""
        from starlette.concurrency import run_in_threadpool

        body = await _json_body(request)
        return await run_in_threadpool(_add_cell, body)

    def _add_cell(body: dict) -> dict:
        from ..devices import load_setup

        unknown = set(body) - CELL_KEYS
        if unknown:
            raise HTTPProblem(422, f"unknown cell field(s) {', '.join(sorted(unknown))}; known: {', '.join(sorted(CELL_KEYS))}")
        name = body.get("name")
        if not isinstance(name, str) or not name.strip():
            raise HTTPProblem(422, "a cell needs a name")
        toml = _setup_toml(body, _device_spec(body.get("gripper"), "gripper"), _device_spec(body.get("vise"), "vise"))
        sha = hashlib.sha256(toml.encode("utf-8")).hexdigest()
        folder = store.tmp_dir()
        try:
            path = folder / f"{sha[:12]}.toml"
            path.write_text(toml, encoding="utf-8")
            try:
                load_setup(path)
            except GripselectError as exc:
                raise HTTPProblem(422, f"cell {name}: " + str(exc).replace(str(path), "cell")) from None
            store.put_file(path, store.cell_path(sha))
        finally:
            import shutil

            shutil.rmtree(folder, ignore_errors=True)
        with Session() as session:
            row = session.scalars(select(CellRow).where(CellRow.name == name)).first()
            if row is None:
                row = CellRow(name=name, spec=body, setup_toml=toml, sha256=sha)
                session.add(row)
            else:
                row.spec, row.setup_toml, row.sha256 = body, toml, sha
            session.commit()
            return {"id": row.id, "name": row.name, "sha256": sha}

    @app.get("/cells", tags=["cells"])
    def list_cells(who=Depends(reader)):
        with Read() as session:
            return [{"id": c.id, "name": c.name, **c.spec} for c in session.scalars(select(CellRow).order_by(CellRow.id))]

    # -- plans
    @app.post("/plans", tags=["plans"])
    async def post_plan(request: Request, who=Depends(writer)):
        """Plan a part revision in a cell: ``{"part": id, "gripper", "vise", "rest_on", "expose": [...],
        "scoring"}`` or ``{"part", "cell"}``.  202 ``{"id", "status"}``; 200 with the plan when cached."""
        from starlette.concurrency import run_in_threadpool

        body = await _json_body(request)
        return await run_in_threadpool(_plan_request, body)

    def _plan_request(body: dict):
        rev, cell, settings, key = _prepare(body)
        with Read() as session:  # the cached answer, without taking SQLite's write lock
            job = jobs.find(session, kind="plan", cache_key=key)
            if job is not None and job.status == "done":
                return compact.response(job, 200)
        with Session() as session:
            job, _new = jobs.enqueue(session, kind="plan", revision_id=rev.id, cell_id=cell.id if cell else None,
                                     request=body, settings=settings.to_dict(), cache_key=key,
                                     max_attempts=config.max_attempts)
            if job.status == "done":
                return compact.response(job, 200)
            return JSONResponse({"id": job.id, "status": job.status}, status_code=202)

    def _prepare(body: dict):
        """The part revision, cell, batch Settings and cache key of a plan request (the
        CLI's checks: 404 / 422 on failure, nothing stored)."""
        from ..batch import Settings

        import dataclasses

        passed = [k for k in PASS_KEYS if k in {f.name for f in dataclasses.fields(Settings)}]
        unknown = set(body) - PLAN_KEYS - set(passed)
        for k in passed:  # their values are checked by Settings.validate; here only their type
            v = body.get(k)
            if v is not None and (isinstance(v, bool) or not isinstance(v, (str, int, float))):
                raise HTTPProblem(422, f"{k}: expected a name or a number, found {v!r}")
        if unknown:
            raise HTTPProblem(422, f"unknown plan field(s) {', '.join(sorted(unknown))}; known: "
                                   f"{', '.join(sorted(PLAN_KEYS | set(passed)))}")
        part_id = body.get("part")
        if not isinstance(part_id, int) or isinstance(part_id, bool):
            raise HTTPProblem(422, f"part: expected a part id (an integer, from POST /parts), found {part_id!r}")
        with Read() as session:
            part = session.get(PartRow, part_id)
            if part is None:
                raise HTTPProblem(404, f"no part {part_id}")
            q = select(Revision).where(Revision.part_id == part_id)
            if body.get("revision") is not None:
                q = q.where(Revision.revision == body["revision"])
            rev = session.scalars(q.order_by(Revision.revision.desc())).first()
            if rev is None:
                raise HTTPProblem(404, f"part {part_id} has no revision {body.get('revision')}")
            cell = None
            if body.get("cell") is not None:
                c = body["cell"]
                cq = select(CellRow).where(CellRow.id == c if isinstance(c, int) else CellRow.name == c)
                cell = session.scalars(cq).first()
                if cell is None:
                    raise HTTPProblem(404, f"no cell {c!r}")
        expose = body.get("expose") or []
        if not isinstance(expose, list) or not all(isinstance(e, str) for e in expose):
            raise HTTPProblem(422, f"expose: expected a list of entity names like ['S2', 'e5'], found {expose!r}")
        if body.get("operation") is not None:
            ops = {o["name"]: o for o in rev.operations}
            if body["operation"] not in ops:
                raise HTTPProblem(422, f"operation {body['operation']!r}: part {part.number} revision {rev.revision} "
                                       f"has the operations {', '.join(map(repr, ops)) or '(none)'}")
            expose = list(expose) + [e for e in ops[body["operation"]]["expose"] if e not in expose]
        bad = [e for e in expose if e not in set(rev.entities)]
        if bad:
            raise HTTPProblem(422, f"expose: part {part.number} ({rev.filename}) has no entity {', '.join(map(repr, bad))}")
        if body.get("rest_on") == "all":
            raise HTTPProblem(422, "rest_on 'all' makes one plan per stable pose; the service makes one plan: give "
                                   "'auto', a face or a direction")
        for key, typ in (("rest_on", str), ("scoring", str), ("material", str), ("posing", str)):
            if body.get(key) is not None and not isinstance(body[key], typ):
                raise HTTPProblem(422, f"{key}: expected a string, found {body[key]!r}")
        for key in ("density", "approach_step", "table_clearance"):
            v = body.get(key)
            if v is not None and (not isinstance(v, (int, float)) or isinstance(v, bool)):
                raise HTTPProblem(422, f"{key}: expected a number, found {v!r}")
        if body.get("approach_step") is not None and not 1.0 <= body["approach_step"] <= 180.0:
            raise HTTPProblem(422, f"approach_step: expected 1 to 180 degrees, found {body['approach_step']!r}")
        if body.get("table_clearance") is not None and body["table_clearance"] < 0:
            raise HTTPProblem(422, f"table_clearance: expected at least 0 mm, found {body['table_clearance']!r}")
        clearance = body.get("table_clearance")
        if clearance is None:  # the cell's table or pallet, else the CLI's default
            table = _cell_table(cell.spec.get("table")) if cell is not None else None
            clearance = table["clearance_mm"] if table and table["clearance_mm"] is not None else 2.0
        settings = Settings(
            gripper=_device_spec(body.get("gripper"), "gripper"), vise=_device_spec(body.get("vise"), "vise"),
            setup=str(store.cell_path(cell.sha256)) if cell is not None else None, rest_on=body.get("rest_on"),
            expose=tuple(expose), scoring=body.get("scoring") or "default", units=rev.units,
            material=body.get("material") or rev.material, density=body.get("density"),
            approach_step=float(body.get("approach_step", 15.0)), table_clearance=float(clearance),
            geometry=bool(body.get("geometry", True)), posing=body.get("posing") or "auto",
            **{k: body[k] for k in passed if body.get(k) is not None})
        if settings.setup is not None and settings.rest_on is None and "rest_on" in cell.spec and cell.spec["rest_on"] == "all":
            raise HTTPProblem(422, f"cell {cell.name} rests the part on 'all' poses; give rest_on")
        # the CLI's checks of names, numbers and device files (422 on failure), and the digest
        key = hashlib.sha256(json.dumps({"sha256": rev.sha256, "filename": rev.filename,
                                         "settings": _settings_digest(settings)}, sort_keys=True).encode()).hexdigest()
        return rev, cell, settings, key

    @app.post("/tasks", tags=["tasks"])
    async def post_task(request: Request, who=Depends(writer)):
        """A task-level command for a part revision (``gripselect task``): ``{"part": id,
        "command": "TRANSFER part FROM table TO vise FOR deburring e3", "regrasp": true,
        "vise_at": [x, y]}`` plus the device and pose fields of ``POST /plans`` (or a
        ``cell``).  202 ``{"id", "status"}``; 200 with the ``gripselect.task/1`` document
        when it was planned before; 422 for an unknown word or entity (nothing stored)."""
        from starlette.concurrency import run_in_threadpool

        body = await _json_body(request)
        return await run_in_threadpool(_task_request, body)

    def _task_request(body: dict):
        from ..errors import GripselectError
        from ..taskspec import parse_task

        rest = {k: v for k, v in body.items() if k not in TASK_KEYS}
        command = body.get("command")
        if not isinstance(command, str) or not command.strip():
            raise HTTPProblem(422, f"command: expected a task like 'TRANSFER part FROM table TO vise FOR deburring "
                                   f"e3', found {command!r}")
        try:
            spec = parse_task(command, where="command")
        except GripselectError as exc:
            raise HTTPProblem(422, str(exc)) from None
        regrasp = body.get("regrasp", True)
        if not isinstance(regrasp, bool):
            raise HTTPProblem(422, f"regrasp: expected true or false, found {regrasp!r}")
        vise_at = body.get("vise_at")
        if vise_at is not None and (not isinstance(vise_at, list) or len(vise_at) != 2 or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in vise_at)):
            raise HTTPProblem(422, f"vise_at: expected [x, y] in mm, found {vise_at!r}")
        rev, cell, settings, key = _prepare(rest)
        # the part word: what the reader knows (part, the file's stem, the name in the file), or
        # the part's number or name in the service (then the worker says "part")
        known = {"part", rev.filename.rsplit(".", 1)[0].lower(), str((rev.summary or {}).get("name") or "").strip().lower()}
        with Read() as session:
            row = session.get(PartRow, rev.part_id)
            words = (known | {str(row.name or "").strip().lower(), str(row.number or "").strip().lower()}) - {""}
        if spec.part.lower() not in words:
            raise HTTPProblem(422, f"command: unknown part {spec.part!r}; expected one of: {', '.join(sorted(words))}")
        names = [e for e in getattr(spec, "entities", ()) if not str(e).startswith("#")]
        bad = [e for e in names if e not in set(rev.entities)]
        if bad:
            raise HTTPProblem(422, f"command: part {rev.filename} has no entity {', '.join(map(repr, bad))}")
        task = {"command": command, "regrasp": regrasp, "vise_at": vise_at,
                "part_word": spec.part if spec.part.lower() in known else "part"}
        key = hashlib.sha256(json.dumps({"plan": key, "task": task}, sort_keys=True).encode()).hexdigest()
        with Read() as session:
            job = jobs.find(session, kind="task", cache_key=key)
            if job is not None and job.status == "done":
                return _task_out(job)
        with Session() as session:
            job, _new = jobs.enqueue(session, kind="task", revision_id=rev.id, cell_id=cell.id if cell else None,
                                     request=body, settings={"plan": settings.to_dict(), "task": task}, cache_key=key,
                                     max_attempts=config.max_attempts)
            if job.status == "done":
                return _task_out(job)
            return JSONResponse({"id": job.id, "status": job.status}, status_code=202)

    def _task_out(job: Job, status: int = 200):
        return JSONResponse({"id": job.id, "status": job.status, "error": job.error, "selection": job.selection,
                             "task": json.loads(job.plan_json) if job.plan_json else None}, status_code=status)

    @app.get("/tasks/{task_id}", tags=["tasks"])
    def get_task(task_id: int, who=Depends(reader)):
        """``{"id", "status", "task" (gripselect.task/1 or null), "error"}``."""
        with Read() as session:
            job = session.get(Job, task_id)
            if job is None or job.kind != "task":
                raise HTTPProblem(404, f"no task {task_id}")
        if job.status in ("queued", "running"):
            return _not_ready(job, what=f"task {job.id} is {job.status}")
        return _task_out(job)

    @app.get("/tasks", tags=["tasks"])
    def list_tasks(status: str | None = None, limit: int = 100, who=Depends(reader)):
        with Read() as session:
            q = select(Job).where(Job.kind == "task")
            if status is not None:
                q = q.where(Job.status == status)
            rows = session.scalars(q.order_by(Job.id.desc()).limit(max(1, min(limit, 1000)))).all()
            return [_job_out(j, with_plan=False) for j in rows]

    @app.get("/plans", tags=["plans"])
    def list_plans(status: str | None = None, limit: int = 100, who=Depends(reader)):
        with Read() as session:
            q = select(Job).where(Job.kind == "plan")
            if status is not None:
                q = q.where(Job.status == status)
            rows = session.scalars(q.order_by(Job.id.desc()).limit(max(1, min(limit, 1000)))).all()
            return [_job_out(j, with_plan=False) for j in rows]

    def _plan_job(plan_id: int) -> Job:
        with Read() as session:
            job = session.get(Job, plan_id)
            if job is None or job.kind != "plan":
                raise HTTPProblem(404, f"no plan {plan_id}")
            return job

    @app.get("/plans/{plan_id}", tags=["plans"])
    def get_plan(plan_id: int, who=Depends(reader)):
        """``{"id", "status", "plan" (gripselect.plan/1 or null), "error"}``."""
        return compact.response(_plan_job(plan_id), 200)

    @app.get("/plans/{plan_id}/plan.json", tags=["plans"])
    def get_plan_json(plan_id: int, who=Depends(reader)):
        """The plan's JSON, byte for byte what ``gripselect plan --json`` prints."""
        job = _plan_job(plan_id)
        if job.status != "done":
            return _not_ready(job)
        return Response(job.plan_json, media_type="application/json")

    @app.get("/plans/{plan_id}/moveit.json", tags=["plans"])
    def get_moveit(plan_id: int, who=Depends(reader)):
        job = _plan_job(plan_id)
        if job.status != "done":
            return _not_ready(job)
        return FileResponse(store.plan_dir(job.cache_key) / "moveit.json", media_type="application/json")

    def _artifact(plan_id: int, kind: str, filename: str, media: str, html: bool):
        job = _plan_job(plan_id)
        if job.status != "done":
            return _not_ready(job, html)
        path = store.plan_dir(job.cache_key) / filename
        if path.exists():
            return FileResponse(path, media_type=media)
        with Session() as session:
            render, _new = jobs.enqueue(session, kind=kind, revision_id=job.revision_id, cell_id=job.cell_id,
                                        request={"plan": job.id}, settings=job.settings, cache_key=job.cache_key,
                                        max_attempts=config.max_attempts, parent_id=job.id)
        if render.status == "failed":
            return _problem(500, f"drawing plan {plan_id} failed: {render.error}")
        if render.status == "done" and path.exists():
            return FileResponse(path, media_type=media)
        return _not_ready(render, html, what=f"the {filename} of plan {plan_id} is being drawn")

    @app.get("/plans/{plan_id}/report.html", tags=["plans"], response_class=HTMLResponse)
    def get_report(plan_id: int, who=Depends(reader)):
        """The 3-D report (self-contained HTML).  Drawn on first request: until then 202 with a page that reloads."""
        return _artifact(plan_id, "html", "report.html", "text/html", True)

    @app.get("/plans/{plan_id}/plan.png", tags=["plans"])
    def get_png(plan_id: int, who=Depends(reader)):
        """A still picture of the selected grip and clamp.  Drawn on first request: until then 202."""
        return _artifact(plan_id, "png", "plan.png", "image/png", False)

    @app.get("/health", tags=["service"])
    def health():
        with Read() as session:
            counts = dict(session.execute(select(Job.status, func.count()).group_by(Job.status)).all())
        sup = state.get("supervisor")
        return {"gripselect": __version__, "jobs": counts, "workers": sup.pids if sup else [],
                "scheduler": config.scheduler, "worker_error": sup.error if sup else None}

    # -- the page
    @app.get("/", response_class=HTMLResponse, include_in_schema=False)
    def index(request: Request, error: str | None = None):
        try:
            who = _check_token(request, not config.public_read)
        except HTTPProblem as exc:
            return templates.TemplateResponse(request, "login.html", {"error": str(exc) if _token_of(request) else None},
                                              status_code=401 if _token_of(request) else 200)
        return templates.TemplateResponse(request, "index.html", _page(error, signed_in=who is not None))

    @app.get("/login", response_class=HTMLResponse, include_in_schema=False)
    def login_page(request: Request):
        return templates.TemplateResponse(request, "login.html", {"error": None})

    def _page(error: str | None, signed_in: bool = True) -> dict:
        from ..devices import builtin_devices, load_device

        with Read() as session:
            parts = [_part_out(p, full=True) for p in session.scalars(select(PartRow).order_by(PartRow.id.desc()))]
            plans = [_job_out(j, with_plan=False) for j in
                     session.scalars(select(Job).where(Job.kind == "plan").order_by(Job.id.desc()).limit(200))]
            uploaded = [(r.name, r.kind) for r in session.scalars(select(DeviceRow).order_by(DeviceRow.name))]
            cells = [c.name for c in session.scalars(select(CellRow).order_by(CellRow.name))]
        revs = {r["id"]: f"{p['number']} r{r['revision']} ({r['filename']})" for p in parts for r in p["revision_list"]}
        for p in plans:
            p["part_label"] = revs.get(p["revision_id"], f"revision {p['revision_id']}")
        devs = [(n, load_device(n).kind) for n in builtin_devices()] + uploaded
        return {"parts": parts, "plans": plans, "signed_in": signed_in, "grippers": [n for n, k in devs if k == "gripper"],
                "vises": [n for n, k in devs if k == "vise"], "cells": cells, "error": error, "version": __version__,
                "pending": any(p["status"] in ("queued", "running") for p in plans)}

    @app.post("/login", include_in_schema=False)
    async def login(request: Request):
        form = await read_multipart_or_urlencoded(request)
        token = (form.get("token") or "").strip()
        with Read() as session:
            row = session.scalars(select(Token).where(Token.sha256 == hash_token(token))).first() if token else None
        if row is None or row.revoked:
            return templates.TemplateResponse(request, "login.html", {"error": "that token is not valid"}, status_code=401)
        resp = RedirectResponse("/", status_code=303)
        resp.set_cookie(COOKIE, token, httponly=True, samesite="strict")
        return resp

    async def read_multipart_or_urlencoded(request: Request) -> dict:
        from urllib.parse import parse_qs

        body = await _small_body(request, "the form is too large")
        return {k: v[0] for k, v in parse_qs(body.decode("utf-8", "replace")).items()}

    @app.post("/ui/upload", include_in_schema=False)
    async def ui_upload(request: Request):
        """The page's form: upload a part and plan it."""
        from starlette.concurrency import run_in_threadpool

        try:
            writer(request)
        except HTTPProblem as exc:  # the page's answer is a page: sign in
            return templates.TemplateResponse(request, "login.html", {"error": str(exc)}, status_code=401)
        try:
            up = await read_multipart(request, store, config.max_upload)
            f = up.fields
            out = await _store_part(up, f.get("number"), f.get("name"), f.get("material") or None, None, None)
            body: dict[str, Any] = {"part": out["id"]}
            if f.get("cell"):
                body["cell"] = f["cell"]
            for k in ("gripper", "vise", "rest_on", "scoring"):
                if f.get(k):
                    body[k] = f[k]
            if f.get("expose"):
                body["expose"] = [e.strip() for e in f["expose"].replace(",", " ").split() if e.strip()]
            resp = await run_in_threadpool(_plan_request, body)
        except GripselectError as exc:
            status = exc.status if isinstance(exc, HTTPProblem) else 422
            return templates.TemplateResponse(request, "index.html", _page(str(exc)), status_code=status)
        plan_id = json.loads(resp.body)["id"]
        return RedirectResponse(f"/#plan-{plan_id}", status_code=303)

    return app


# -- helpers -------------------------------------------------------------------------------------


async def _small_body(request: Request, too_large: str) -> bytes:
    """A request's body, read as it streams in: 413 ``too_large`` past MAX_SMALL bytes."""
    body = b""
    async for chunk in request.stream():
        body += chunk
        if len(body) > MAX_SMALL:
            raise HTTPProblem(413, too_large)
    return body


async def _json_body(request: Request) -> dict:
    body = await _small_body(request, f"the JSON body is larger than {MAX_SMALL} bytes")
    try:
        doc = json.loads(body or b"null")
    except ValueError as exc:
        raise HTTPProblem(400, f"the body is not JSON: {exc}") from None
    if not isinstance(doc, dict):
        raise HTTPProblem(422, "expected a JSON object")
    return doc


def _operations(text: str | None) -> list[dict]:
    if not text:
        return []
    try:
        doc = json.loads(text)
    except ValueError as exc:
        raise HTTPProblem(422, f"operations: not JSON ({exc})") from None
    if not isinstance(doc, list):
        raise HTTPProblem(422, 'operations: expected a list like [{"name": "deburr top", "expose": ["S2"]}]')
    out = []
    for i, op in enumerate(doc):
        if (not isinstance(op, dict) or not isinstance(op.get("name"), str) or not op["name"]
                or not isinstance(op.get("expose", []), list) or not all(isinstance(e, str) for e in op.get("expose", []))
                or set(op) - {"name", "expose"}):
            raise HTTPProblem(422, f'operations[{i}]: expected {{"name": "…", "expose": ["S2", …]}}, found {op!r}')
        out.append({"name": op["name"], "expose": list(op.get("expose", []))})
    return out


def _toml_str(s: Any, field: str) -> str:
    if not isinstance(s, str):
        raise HTTPProblem(422, f"cell field {field}: expected a string, found {s!r}")
    return json.dumps(s)


def _setup_toml(body: dict, gripper: str | None, vise: str | None) -> str:
    """The setup file (gripselect --setup format) of a cell."""
    lines = []
    if gripper is not None:
        lines.append(f"gripper = {_toml_str(gripper, 'gripper')}")
    if vise is not None:
        lines.append(f"vise = {_toml_str(vise, 'vise')}")
    lines.append("[part]")
    if body.get("rest_on") is not None:
        lines.append(f"rest_on = {_toml_str(body['rest_on'], 'rest_on')}")
    if body.get("expose") is not None:
        ex = body["expose"]
        if not isinstance(ex, list):
            raise HTTPProblem(422, f"cell field expose: expected a list of entity names, found {ex!r}")
        lines.append("expose = [" + ", ".join(_toml_str(e, "expose") for e in ex) + "]")
    for key, unit, toml_key in (("yaw_deg", "deg", "yaw"), ("density", "kg/m3", "density")):
        v = body.get(key)
        if v is not None:
            if not isinstance(v, (int, float)) or isinstance(v, bool):
                raise HTTPProblem(422, f"cell field {key}: expected a number, found {v!r}")
            lines.append(f'{toml_key} = "{float(v)!r} {unit}"')
    if body.get("position_mm") is not None:
        pos = body["position_mm"]
        if not (isinstance(pos, list) and len(pos) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in pos)):
            raise HTTPProblem(422, f"cell field position_mm: expected [x, y] in mm, found {pos!r}")
        lines.append(f'position = ["{float(pos[0])!r} mm", "{float(pos[1])!r} mm"]')
    if body.get("material") is not None:
        lines.append(f"material = {_toml_str(body['material'], 'material')}")
    _cell_table(body.get("table"))
    return "\n".join(lines) + "\n"


def _cell_table(table: Any) -> dict | None:
    """A cell's support: ``"table"``/``"pallet"``/any name, or ``{"name", "clearance_mm"}``,
    the clearance the fingertips keep above it (the plan's ``table_clearance``)."""
    if table is None:
        return None
    if isinstance(table, str) and table.strip():
        return {"name": table, "clearance_mm": None}
    if isinstance(table, dict) and not set(table) - {"name", "clearance_mm"} and isinstance(table.get("name"), str):
        c = table.get("clearance_mm")
        if c is None or (isinstance(c, (int, float)) and not isinstance(c, bool) and 0 <= c <= 1000):
            return {"name": table["name"], "clearance_mm": None if c is None else float(c)}
    raise HTTPProblem(422, f'cell field table: expected a name like "pallet" or {{"name": "pallet", "clearance_mm": 2}} '
                           f"(0 to 1000 mm), found {table!r}")


def _revision_out(part: PartRow, rev: Revision, created: bool) -> dict:
    return {"id": part.id, "number": part.number, "revision": rev.revision, "sha256": rev.sha256,
            "revision_id": rev.id, "name": part.name, "created": created}


def _part_out(p: PartRow, full: bool = False) -> dict:
    revs = p.revisions
    out = {"id": p.id, "number": p.number, "name": p.name, "revisions": len(revs),
           "latest": revs[-1].revision if revs else None}
    if full:
        out["revision_list"] = [{"revision": r.revision, "id": r.id, "sha256": r.sha256, "filename": r.filename,
                                 "format": r.format, "size": r.size, "units": r.summary.get("units"),
                                 "material": r.material, "operations": r.operations, "created": r.created,
                                 "entities": r.entities, "summary": r.summary} for r in revs]
    return out


@lru_cache(maxsize=512)
def _settings_digest(settings) -> str:
    """``settings.digest()`` after ``settings.validate()`` (a GripselectError if invalid).

    Kept per settings: their device and setup paths are built-in names or content-addressed
    files that never change, so the same settings always validate and digest the same."""
    return settings.digest(settings.validate())


class _CompactPlans:
    """The plans of done jobs as compact JSON, kept for the last ``size`` jobs asked for (a
    done job's plan never changes; parsing and writing 100 kB of plan again costs milliseconds)."""

    def __init__(self, size: int = 256):
        self.size = size
        self.kept: OrderedDict[int, str] = OrderedDict()
        self.lock = threading.Lock()

    def get(self, job: Job) -> str:
        with self.lock:
            text = self.kept.get(job.id)
            if text is not None:
                self.kept.move_to_end(job.id)
                return text
        text = json.dumps(json.loads(job.plan_json), separators=(",", ":"))
        with self.lock:
            self.kept[job.id] = text
            while len(self.kept) > self.size:
                self.kept.popitem(last=False)
        return text

    def response(self, job: Job, status: int) -> Response:
        """``_job_out(job, with_plan=True)`` as a response, the plan spliced in compact."""
        head = json.dumps(_job_out(job, with_plan=False), separators=(",", ":"))
        plan = self.get(job) if job.status == "done" and job.plan_json else "null"
        return Response(head[:-1] + ',"plan":' + plan + "}", status_code=status, media_type="application/json")


def _job_out(job: Job, with_plan: bool) -> dict:
    out = {"id": job.id, "status": job.status, "error": job.error, "selection": job.selection,
           "revision_id": job.revision_id, "cell_id": job.cell_id, "request": job.request,
           "attempts": job.attempts, "created": job.created, "finished": job.finished}
    if with_plan:
        out["plan"] = json.loads(job.plan_json) if job.plan_json else None
    return out


def _not_ready(job: Job, html: bool = False, what: str | None = None):
    if job.status == "failed":
        return _problem(409, f"plan {job.id} failed: {job.error}")
    what = what or f"plan {job.id} is {job.status}"
    if html:
        page = (f"<!doctype html><meta charset=utf-8><meta http-equiv=refresh content=1><title>{what}</title>"
                f"<p>{what}; this page reloads by itself.</p>")
        return HTMLResponse(page, status_code=202, headers={"Retry-After": "1"})
    return JSONResponse({"id": job.id, "status": job.status, "detail": what}, status_code=202,
                        headers={"Retry-After": "1"})
