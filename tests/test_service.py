"""The workcell service's API (FastAPI TestClient), on SQLite and on a real PostgreSQL."""

from __future__ import annotations

import hashlib
import json
import re
import shutil
from pathlib import Path
from types import SimpleNamespace

import pytest

pytest.importorskip("fastapi", reason="the service tests need the [service] extra")
pytest.importorskip("sqlalchemy", reason="the service tests need the [service] extra")

from fastapi.testclient import TestClient  # noqa: E402
from service_support import CUBE, CUBE_PLAN, SHAFT, cli, make_token, migrate, pg_or_skip, wait_for  # noqa: E402

from gripselect.service.app import create_app  # noqa: E402
from gripselect.service.config import ServiceConfig  # noqa: E402

TEST_GRIPPER = Path(__file__).parent / "data" / "test-gripper.toml"
LIMIT = 256 * 1024


@pytest.fixture(scope="module", params=["sqlite", "postgresql"])
def svc(request, tmp_path_factory):
    data = tmp_path_factory.mktemp(f"svc-{request.param}") / "data"
    url = None
    if request.param == "postgresql":
        cluster = pg_or_skip()
        url = cluster.new_database("api")
    migrate(data, url)
    token = make_token(data, url)
    cfg = ServiceConfig(data=data, db=url, workers=1, lease_s=10, max_upload=LIMIT)
    with TestClient(create_app(cfg)) as client:
        yield SimpleNamespace(client=client, token=token, auth={"Authorization": f"Bearer {token}"}, data=data,
                              url=url, backend=request.param)


def _upload(svc, path: Path, filename: str | None = None, **fields):
    with open(path, "rb") as fh:
        return svc.client.post("/parts", files={"file": (filename or path.name, fh)}, data=fields, headers=svc.auth)


def _wait_done(svc, plan_id: int, timeout: float = 120) -> dict:
    def finished():
        doc = svc.client.get(f"/plans/{plan_id}", headers=svc.auth).json()
        return doc if doc["status"] in ("done", "failed") else None

    return wait_for(finished, timeout, what=f"plan {plan_id} to finish")


def _stored(svc) -> dict:
    """What the service holds: its files (by folder) and its rows (by table)."""
    from sqlalchemy import func, select

    from gripselect.service.db import CellRow, DeviceRow, Job, PartRow, Revision, Token, make_engine

    files = {sub: sorted(str(p.relative_to(svc.data)) for p in (svc.data / sub).rglob("*") if p.is_file())
             for sub in ("blobs", "devices", "cells", "tmp")}
    engine = make_engine(svc.url or f"sqlite:///{svc.data.resolve() / 'gripselect.db'}")
    with engine.connect() as conn:
        rows = {t.__tablename__: conn.execute(select(func.count()).select_from(t)).scalar()
                for t in (PartRow, Revision, DeviceRow, CellRow, Job, Token)}
    engine.dispose()
    return {"files": files, "rows": rows}


def _job_settings(svc, job_id: int) -> dict:
    from gripselect.service.db import Job, make_engine, sessionmaker_for

    engine = make_engine(svc.url or f"sqlite:///{svc.data.resolve() / 'gripselect.db'}")
    with sessionmaker_for(engine)() as session:
        settings = session.get(Job, job_id).settings
    engine.dispose()
    return settings


def _mask_timings(text: str) -> str:
    return re.sub(r'"timings_s": \{[^}]*\}', '"timings_s": {}', text)


def test_openapi_lists_the_fixed_core(svc):
    doc = svc.client.get("/openapi.json").json()
    for path, method in (("/parts", "post"), ("/plans", "post"), ("/plans/{plan_id}", "get"),
                         ("/plans/{plan_id}/report.html", "get")):
        assert method in doc["paths"][path], path


def test_plan_is_cached_and_byte_identical_to_the_cli(svc, tmp_path):
    up = _upload(svc, CUBE, number="CUBE-A")
    assert up.status_code == 201, up.text
    part = up.json()
    assert part["revision"] == 1 and part["sha256"] == hashlib.sha256(CUBE.read_bytes()).hexdigest()
    req = {"part": part["id"], **CUBE_PLAN, "scoring": "seed"}
    first = svc.client.post("/plans", json=req, headers=svc.auth)
    assert first.status_code == 202, first.text
    assert set(first.json()) == {"id", "status"} and first.json()["status"] in ("queued", "running", "done")
    doc = _wait_done(svc, first.json()["id"])
    assert doc["status"] == "done", doc["error"]
    assert doc["plan"]["schema"] == "gripselect.plan/1" and doc["error"] is None
    sel = doc["plan"]["selection"]
    assert (sel["status"], sel["clamp"]["candidate"], sel["grip"]["candidate"]) == ("ok", 1, 2)  # the thesis' cube trial
    jobs_before = _stored(svc)["rows"]["jobs"]
    again = svc.client.post("/plans", json=req, headers=svc.auth)
    assert again.status_code == 200 and again.json()["id"] == first.json()["id"]
    assert again.json()["plan"] == doc["plan"]
    assert _stored(svc)["rows"]["jobs"] == jobs_before  # nothing planned again
    # the same inputs through `gripselect plan --json`, from the file's folder
    shutil.copy(CUBE, tmp_path / "cube.flat")
    out = cli("plan", "cube.flat", "--gripper", "cdws-gripper", "--vise", "cdws-vise", "--rest-on", "f4", "--expose", "S2",
              "--scoring", "seed", "--json", cwd=tmp_path).stdout
    served = svc.client.get(f"/plans/{first.json()['id']}/plan.json", headers=svc.auth).text
    assert '"timings_s"' in served and _mask_timings(served) == _mask_timings(out)


def test_revisions_are_content_addressed(svc):
    a = _upload(svc, CUBE, number="REV-1", name="bracket").json()
    b = _upload(svc, SHAFT, filename="cube.flat", number="REV-1").json()
    assert (a["id"], a["revision"]) == (b["id"], 1) or (a["revision"], b["revision"]) == (1, 2)
    assert b["revision"] == 2 and b["sha256"] == hashlib.sha256(SHAFT.read_bytes()).hexdigest()
    same = _upload(svc, SHAFT, filename="cube.flat", number="REV-1")
    assert same.status_code == 200 and same.json()["revision"] == 2  # the same file again: no new revision
    part = svc.client.get(f"/parts/{a['id']}", headers=svc.auth).json()
    assert part["name"] == "bracket" and [r["revision"] for r in part["revision_list"]] == [1, 2]
    assert part["revision_list"][0]["summary"]["counts"]["faces"] == 6
    for r in part["revision_list"]:
        blob = svc.data / "blobs" / r["sha256"][:2] / f"{r['sha256']}.flat"
        assert hashlib.sha256(blob.read_bytes()).hexdigest() == r["sha256"]
    assert not list(svc.data.rglob("cube.flat"))  # stored by hash, never by the client's name


def test_operations_name_their_exposed_entities(svc):
    ops = json.dumps([{"name": "deburr top", "expose": ["S2"]}])
    up = _upload(svc, CUBE, number="OPS-1", operations=ops)
    assert up.status_code == 201, up.text
    rev = svc.client.get(f"/parts/{up.json()['id']}", headers=svc.auth).json()["revision_list"][0]
    assert rev["operations"] == [{"name": "deburr top", "expose": ["S2"]}]
    r = svc.client.post("/plans", json={"part": up.json()["id"], "gripper": "cdws-gripper", "vise": "cdws-vise",
                                        "rest_on": "f4", "operation": "deburr top", "scoring": "seed"}, headers=svc.auth)
    doc = _wait_done(svc, r.json()["id"]) if r.status_code == 202 else r.json()
    assert doc["plan"]["setup"]["expose"] == ["S2"]
    bad = svc.client.post("/plans", json={"part": up.json()["id"], "vise": "cdws-vise", "operation": "polish"},
                          headers=svc.auth)
    assert bad.status_code == 422 and "'polish'" in bad.json()["detail"] and "'deburr top'" in bad.json()["detail"]
    before = _stored(svc)
    wrong = _upload(svc, CUBE, number="OPS-2", operations=json.dumps([{"name": "x", "expose": ["S99"]}]))
    assert wrong.status_code == 422 and "S99" in wrong.json()["detail"]
    assert _stored(svc) == before


def test_uploaded_device_and_cell(svc):
    r = svc.client.post("/devices", files={"file": ("test-gripper.toml", TEST_GRIPPER.read_bytes())}, headers=svc.auth)
    assert r.status_code == 201, r.text
    assert r.json()["kind"] == "gripper" and r.json()["name"] == "test-gripper"
    names = {d["name"]: d["builtin"] for d in svc.client.get("/devices", headers=svc.auth).json()}
    assert names["test-gripper"] is False and names["cdws-vise"] is True
    cell = svc.client.post("/cells", json={"name": "cell-3", "gripper": "test-gripper", "vise": "cdws-vise",
                                           "rest_on": "f4", "expose": ["S2"], "table": "pallet"}, headers=svc.auth)
    assert cell.status_code == 201, cell.text
    part = _upload(svc, CUBE, number="CELL-1").json()
    r = svc.client.post("/plans", json={"part": part["id"], "cell": "cell-3"}, headers=svc.auth)
    doc = _wait_done(svc, r.json()["id"]) if r.status_code == 202 else r.json()
    assert doc["status"] == "done", doc["error"]
    plan = doc["plan"]
    assert plan["devices"]["gripper"]["name"] == "test-gripper" and plan["setup"]["expose"] == ["S2"]
    assert plan["setup"]["resting_faces"] == ["f4"]
    bad = svc.client.post("/cells", json={"name": "cell-4", "gripper": "no-such"}, headers=svc.auth)
    assert bad.status_code == 422 and "no-such" in bad.json()["detail"]
    bad = svc.client.post("/cells", json={"name": "cell-4", "vise": "cdws-vise", "table": {"clearance_mm": -1}},
                          headers=svc.auth)
    assert bad.status_code == 422 and "cell field table" in bad.json()["detail"]
    # the pallet's clearance is the plan's table clearance: another pallet, another plan
    high = svc.client.post("/cells", json={"name": "cell-5", "gripper": "test-gripper", "vise": "cdws-vise",
                                           "rest_on": "f4", "expose": ["S2"],
                                           "table": {"name": "pallet", "clearance_mm": 12.5}}, headers=svc.auth)
    assert high.status_code == 201, high.text
    other = svc.client.post("/plans", json={"part": part["id"], "cell": "cell-5"}, headers=svc.auth)
    assert other.json()["id"] != doc["id"]
    assert _wait_done(svc, other.json()["id"])["status"] == "done"
    assert _job_settings(svc, other.json()["id"])["table_clearance"] == 12.5
    assert _job_settings(svc, doc["id"])["table_clearance"] == 2.0


def test_a_failed_job_keeps_the_cli_error(svc, tmp_path):
    part = _upload(svc, CUBE, number="FAIL-1").json()
    r = svc.client.post("/plans", json={"part": part["id"], "vise": "cdws-vise", "rest_on": "f99"}, headers=svc.auth)
    assert r.status_code == 202
    doc = _wait_done(svc, r.json()["id"])
    shutil.copy(CUBE, tmp_path / "cube.flat")
    p = cli("plan", "cube.flat", "--vise", "cdws-vise", "--rest-on", "f99", "--json", cwd=tmp_path, check=False)
    assert p.returncode == 2
    assert doc["status"] == "failed" and doc["plan"] is None and doc["error"] == p.stderr.strip()
    assert svc.client.get(f"/plans/{doc['id']}/report.html", headers=svc.auth).status_code == 409


def test_report_picture_and_moveit(svc):
    part = _upload(svc, CUBE, number="REP-1").json()
    r = svc.client.post("/plans", json={"part": part["id"], **CUBE_PLAN}, headers=svc.auth)
    plan_id = r.json()["id"]
    _wait_done(svc, plan_id)

    def drawn(name):
        resp = svc.client.get(f"/plans/{plan_id}/{name}", headers=svc.auth)
        assert resp.status_code in (200, 202), resp.text
        return resp if resp.status_code == 200 else None

    html = wait_for(lambda: drawn("report.html"), 120, what="the report").text
    assert html.lstrip().lower().startswith("<!doctype html") and "Cuboid" in html
    assert not re.search(r'<(script|link|img)[^>]+(src|href)="https?://', html)  # self-contained
    grasps = svc.client.get(f"/plans/{plan_id}/moveit.json", headers=svc.auth).json()
    assert grasps["grasps"] and grasps["grasps"][0]["grasp_pose"]["header"]["frame_id"]
    if svc.backend == "sqlite":  # the picture takes seconds to draw: once is enough
        png = wait_for(lambda: drawn("plan.png"), 180, what="the picture").content
        assert png[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("case", ["damaged-step", "oversized", "wrong-token", "no-token", "negative-device",
                                  "dotdot-filename", "unknown-suffix"])
def test_bad_input_is_refused_and_nothing_is_stored(svc, tmp_path, case):
    before = _stored(svc)
    if case == "damaged-step":
        bad = tmp_path / "bracket.step"
        bad.write_text("ISO-10303-21;\nHEADER;\nENDSEC;\nDATA;\n#1=CARTESIAN_POINT('',(0.,0.,0.));\n"
                       "#2=ADVANCED_FACE('',(#99),#1,.T.);\nENDSEC;\nEND-ISO-10303-21;\n")
        r = _upload(svc, bad)
        assert r.status_code == 422 and r.json()["detail"].startswith("error: bracket.step: ")
    elif case == "oversized":
        big = tmp_path / "big.stl"
        big.write_bytes(b"solid x\n" + b" " * (LIMIT + 10))
        r = _upload(svc, big)
        assert r.status_code == 413 and "limit" in r.json()["detail"]
    elif case in ("wrong-token", "no-token"):
        headers = {"Authorization": "Bearer gs_not-a-token"} if case == "wrong-token" else {}
        with open(CUBE, "rb") as fh:
            r = svc.client.post("/parts", files={"file": ("cube.flat", fh)}, headers=headers)
        assert r.status_code == 401 and "token" in r.json()["detail"]
        assert svc.client.get("/parts", headers=headers).status_code == 401  # reads are private too
    elif case == "negative-device":
        text = TEST_GRIPPER.read_text().replace('name = "test-gripper"', 'name = "bent"').replace(
            'width = "20 mm"\nheight', 'width = "-20 mm"\nheight', 1)
        r = svc.client.post("/devices", files={"file": ("bent.toml", text.encode())}, headers=svc.auth)
        assert r.status_code == 422 and "pad.width" in r.json()["detail"], r.text
        assert "bent.toml" in r.json()["detail"] and "/tmp" not in r.json()["detail"]
    elif case == "dotdot-filename":
        r = _upload(svc, CUBE, filename="../../etc/cube.flat")
        assert r.status_code == 422 and "'..'" in r.json()["detail"]
    elif case == "unknown-suffix":
        r = _upload(svc, CUBE, filename="cube.docx")
        assert r.status_code == 422 and "unknown file type" in r.json()["detail"]
    assert _stored(svc) == before


def test_the_page_lists_parts_and_plans_escaped(svc):
    up = _upload(svc, CUBE, number="<script>alert(1)</script>")
    assert up.status_code == 201, up.text
    r = svc.client.post("/plans", json={"part": up.json()["id"], "vise": "cdws-vise", "rest_on": "f4"}, headers=svc.auth)
    page = svc.client.get("/", headers=svc.auth)
    assert page.status_code == 200 and "<script>alert(1)" not in page.text
    assert "&lt;script&gt;alert(1)&lt;/script&gt; r1 (cube.flat)" in page.text  # the plan's part and revision
    assert f'id="plan-{r.json()["id"]}"' in page.text
    long = _upload(svc, CUBE, number="x" * 201)
    assert long.status_code == 422 and "number: at most 200" in long.json()["detail"]
    _wait_done(svc, r.json()["id"])  # leave no job running for the next test's "nothing stored"


def test_plan_requests_are_checked_before_queueing(svc):
    part = _upload(svc, CUBE, number="CHK-1").json()
    before = _stored(svc)
    cases = [({"part": part["id"], "gripper": "no-such-gripper"}, 422, "no-such-gripper"),
             ({"part": part["id"], "vise": "cdws-vise", "expose": ["S42"]}, 422, "S42"),
             ({"part": part["id"], "vise": "cdws-vise", "scoring": "best"}, 422, "scoring"),
             ({"part": part["id"], "vise": "cdws-vise", "colour": "red"}, 422, "colour"),
             ({"part": 99999, "vise": "cdws-vise"}, 404, "no part 99999"),
             ({"part": part["id"]}, 422, "gripper, a vise or both")]
    for body, status, words in cases:
        r = svc.client.post("/plans", json=body, headers=svc.auth)
        assert r.status_code == status and words in r.json()["detail"], (body, r.text)
    assert svc.client.post("/plans", content=b"{not json", headers=svc.auth).status_code == 400
    assert _stored(svc) == before


def test_public_read_and_cors_off(tmp_path):
    data = tmp_path / "data"
    migrate(data, None)
    token = make_token(data, None)
    with TestClient(create_app(ServiceConfig(data=data, workers=0, public_read=True))) as client:
        assert client.get("/parts").status_code == 200
        with open(CUBE, "rb") as fh:
            assert client.post("/parts", files={"file": ("cube.flat", fh)}).status_code == 401
        with open(CUBE, "rb") as fh:
            r = client.post("/parts", files={"file": ("cube.flat", fh)}, headers={"Authorization": f"Bearer {token}"})
        assert r.status_code == 201
        pre = client.options("/parts", headers={"Origin": "http://example.org", "Access-Control-Request-Method": "GET"})
        assert "access-control-allow-origin" not in pre.headers
        page = client.get("/")  # readable without a token; uploading asks to sign in
        assert page.status_code == 200 and 'id="signin"' in page.text and 'id="upload-form"' not in page.text
        with open(CUBE, "rb") as fh:
            up = client.post("/ui/upload", files={"file": ("cube.flat", fh)})
        assert up.status_code == 401 and 'id="token"' in up.text and "API token" in up.text
        signed = client.post("/login", data={"token": token}, follow_redirects=False)
        assert signed.status_code == 303
        client.cookies.update(signed.cookies)
        assert 'id="upload-form"' in client.get("/").text


def test_an_unmigrated_database_is_refused(tmp_path):
    from gripselect.service.db import NotMigrated

    with pytest.raises(NotMigrated, match=r"not migrated; run `gripselect db upgrade`"):
        create_app(ServiceConfig(data=tmp_path / "fresh", workers=0))
    p = cli("serve", "--data", str(tmp_path / "fresh2"), "--port", "0", check=False)
    assert p.returncode == 2 and "not migrated" in p.stderr and p.stderr.startswith("error: ")
    p = cli("token", "create", "--name", "x", "--data", str(tmp_path / "fresh3"), check=False)
    assert p.returncode == 2 and "gripselect db upgrade" in p.stderr
    up = cli("db", "upgrade", "--data", str(tmp_path / "fresh3"))
    assert "migrated the database from empty to" in up.stdout
    assert "newest schema" in cli("db", "upgrade", "--data", str(tmp_path / "fresh3")).stdout
    other = f"sqlite:///{tmp_path / 'other.db'}"  # --db takes a URL
    assert "migrated the database from empty to" in cli("db", "upgrade", "--db", other, "--data", str(tmp_path / "d")).stdout
    assert (tmp_path / "other.db").exists() and not (tmp_path / "d" / "gripselect.db").exists()
    token = cli("token", "create", "--name", "cell-3", "--data", str(tmp_path / "fresh3")).stdout.split()[-1]
    assert token.startswith("gs_") and len(token) > 30
    raw = (tmp_path / "fresh3" / "gripselect.db").read_bytes()
    assert token.encode() not in raw and hashlib.sha256(token.encode()).hexdigest().encode() in raw
    with TestClient(create_app(ServiceConfig(data=tmp_path / "fresh3", workers=0))) as client:
        assert client.get("/parts", headers={"Authorization": f"Bearer {token}"}).status_code == 200
        out = cli("token", "revoke", "--name", "cell-3", "--data", str(tmp_path / "fresh3")).stdout
        assert out.strip() == "revoked 1 token named cell-3"
        r = client.get("/parts", headers={"Authorization": f"Bearer {token}"})
        assert r.status_code == 401 and "revoked" in r.json()["detail"]
    listed = cli("token", "list", "--data", str(tmp_path / "fresh3")).stdout
    assert "cell-3" in listed and "revoked" in listed and token not in listed
    again = cli("token", "revoke", "--name", "cell-3", "--data", str(tmp_path / "fresh3"), check=False)
    assert again.returncode == 2 and "no valid token named 'cell-3'" in again.stderr


@pytest.fixture(params=["sqlite", "postgresql"])
def queue_db(request, tmp_path):
    """A migrated database with one part revision, and no server or worker on it."""
    from gripselect.service.db import PartRow, Revision, make_engine, sessionmaker_for

    url = f"sqlite:///{tmp_path / 'queue.db'}" if request.param == "sqlite" else pg_or_skip().new_database("queue")
    migrate(tmp_path, url)
    engine = make_engine(url)
    Session = sessionmaker_for(engine)
    with Session() as session:
        part = PartRow(number="Q-1", name="q")
        session.add(part)
        session.flush()
        rev = Revision(part_id=part.id, revision=1, sha256="0" * 64, filename="q.flat", format="flat", size=1,
                       summary={}, entities=[], operations=[])
        session.add(rev)
        session.commit()
        rev_id = rev.id
    yield Session, rev_id
    engine.dispose()


def test_the_queue_gives_a_dead_workers_job_to_another_at_most_n_times(queue_db):
    from gripselect.service import jobs
    from gripselect.service.db import Job

    Session, rev_id = queue_db
    with Session() as s:
        job, new = jobs.enqueue(s, kind="plan", revision_id=rev_id, cell_id=None, request={}, settings={},
                                cache_key="a" * 64, max_attempts=2)
        again, new2 = jobs.enqueue(s, kind="plan", revision_id=rev_id, cell_id=None, request={}, settings={},
                                   cache_key="a" * 64, max_attempts=2)
        assert new and not new2 and again.id == job.id  # equal requests share the job
    t = 1000.0
    with Session() as s:
        assert jobs.claim(s, "w1", 10.0, now=t).id == job.id
        assert jobs.claim(s, "w2", 10.0, now=t + 5) is None  # leased to w1
        assert jobs.claim(s, "w2", 10.0, now=t + 11).id == job.id  # w1 stopped renewing: w2 takes it
        assert not jobs.complete(s, job.id, "w1", "{}", "ok")  # w1 comes back: it no longer owns the job
        assert not jobs.heartbeat(s, job.id, "w1", 10.0)
        assert jobs.claim(s, "w3", 10.0, now=t + 22) is None  # the second lease ran out: no third claim
        row = s.get(Job, job.id, populate_existing=True)
        assert (row.status, row.attempts, row.completions) == ("failed", 2, 0)
        assert "claimed the most times allowed" in row.error and row.dedupe is None
        fresh, new3 = jobs.enqueue(s, kind="plan", revision_id=rev_id, cell_id=None, request={}, settings={},
                                   cache_key="a" * 64, max_attempts=2)
        assert new3 and fresh.id != job.id  # a failed plan asked again is planned again
        got = jobs.claim(s, "w4", 10.0)
        assert got.id == fresh.id and jobs.complete(s, fresh.id, "w4", "{}", "ok")
        assert not jobs.complete(s, fresh.id, "w4", "{}", "ok")  # done once
        row = s.get(Job, fresh.id, populate_existing=True)
        assert (row.status, row.completions) == ("done", 1)


def test_cors_allows_only_the_configured_origins(tmp_path):
    data = tmp_path / "data"
    migrate(data, None)
    cfg = ServiceConfig(data=data, workers=0, public_read=True, cors_origins=("http://cell-3.local",))
    with TestClient(create_app(cfg)) as client:
        pre = {"Access-Control-Request-Method": "GET"}
        ok = client.options("/parts", headers={"Origin": "http://cell-3.local", **pre})
        assert ok.headers.get("access-control-allow-origin") == "http://cell-3.local"
        other = client.options("/parts", headers={"Origin": "http://example.org", **pre})
        assert "access-control-allow-origin" not in other.headers


def test_serve_names_what_is_wrong(tmp_path):
    import socket

    p = cli("serve", "--db", "nonsense", "--data", str(tmp_path / "d"), check=False)
    assert p.returncode == 2 and p.stderr.startswith("error: --db 'nonsense': not a database URL"), p.stderr
    migrate(tmp_path / "d", None)
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        p = cli("serve", "--data", str(tmp_path / "d"), "--port", str(port), "--workers", "0", check=False)
    assert p.returncode == 2 and f"error: cannot listen on 127.0.0.1:{port}: " in p.stderr, p.stderr
    assert "Traceback" not in p.stderr


def test_the_planners_newer_options_pass_through(svc, tmp_path):
    import dataclasses

    from gripselect.batch import Settings

    if "handover" not in {f.name for f in dataclasses.fields(Settings)}:
        pytest.skip("this gripselect's planner has no handover options (they pass through once it has)")
    part = _upload(svc, CUBE, number="HANDOVER-1").json()
    req = {"part": part["id"], **CUBE_PLAN, "scoring": "seed", "handover": "faces", "min_contact_width": 3.0}
    r = svc.client.post("/plans", json=req, headers=svc.auth)
    assert r.status_code in (200, 202), r.text
    doc = _wait_done(svc, r.json()["id"])
    assert doc["status"] == "done", doc["error"]
    shutil.copy(CUBE, tmp_path / "cube.flat")
    out = cli("plan", "cube.flat", "--gripper", "cdws-gripper", "--vise", "cdws-vise", "--rest-on", "f4", "--expose", "S2",
              "--scoring", "seed", "--handover", "faces", "--min-contact-mm", "3", "--json", cwd=tmp_path).stdout
    served = svc.client.get(f"/plans/{doc['id']}/plan.json", headers=svc.auth).text
    assert _mask_timings(served) == _mask_timings(out)
    for bad, words in (({"handover": "sideways"}, "handover"), ({"handover_clearance": -1}, "handover_clearance"),
                       ({"handover": ["faces"]}, "handover")):
        r = svc.client.post("/plans", json={"part": part["id"], **CUBE_PLAN, **bad}, headers=svc.auth)
        assert r.status_code == 422 and words in r.json()["detail"], (bad, r.text)


def test_serve_without_the_service_extra_names_it(monkeypatch, tmp_path):
    import sys

    from typer.testing import CliRunner

    from gripselect.cli import app

    for name in [m for m in sys.modules if m == "fastapi" or m.startswith("fastapi.")] + ["fastapi"]:
        monkeypatch.setitem(sys.modules, name, None)  # as if not installed
    r = CliRunner().invoke(app, ["serve", "--data", str(tmp_path / "d")])
    assert r.exit_code == 2, r.output
    assert "install gripselect[service] for the workcell service" in r.stderr and "Traceback" not in r.output


def test_serve_listens_without_nagle_delays():
    # found by benchmarks/service.py: without TCP_NODELAY on the socket serve binds itself,
    # every small answer waited ~40 ms for the client's delayed ACK
    import socket

    from gripselect.cli_service import _listen

    sock = _listen("127.0.0.1", 0)
    try:
        assert sock.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY)
        assert sock.getsockname()[0] == "127.0.0.1" and sock.getsockname()[1] > 0
    finally:
        sock.close()


def _wait_task(svc, task_id: int, timeout: float = 180) -> dict:
    def finished():
        r = svc.client.get(f"/tasks/{task_id}", headers=svc.auth)
        return r.json() if r.status_code == 200 else None

    return wait_for(finished, timeout, what=f"task {task_id} to finish")


def test_tasks_are_planned_like_the_cli_and_bad_words_store_nothing(svc, tmp_path):
    up = _upload(svc, CUBE, number="CUBE-T")
    assert up.status_code == 201, up.text
    part = up.json()["id"]
    command = "TRANSFER cube FROM table TO vise FOR deburring S2"
    req = {"part": part, "command": command, "gripper": "cdws-gripper", "vise": "cdws-vise", "rest_on": "f4"}
    first = svc.client.post("/tasks", json=req, headers=svc.auth)
    assert first.status_code == 202, first.text
    doc = _wait_task(svc, first.json()["id"])
    assert doc["status"] == "done", doc["error"]
    task = doc["task"]
    assert task["schema"] == "gripselect.task/1" and task["steps"]
    # the thesis' trial: clamp #1, grip #2, one grasp in and out
    assert task["clamp"]["candidate"] == 1
    # the same as `gripselect task --json` from the file's folder, timings aside
    shutil.copy(CUBE, tmp_path / "cube.flat")
    out = json.loads(cli("task", "cube.flat", command, "--gripper", "cdws-gripper", "--vise", "cdws-vise", "--rest-on",
                         "f4", "--json", cwd=tmp_path).stdout)
    strip = lambda d: json.loads(_mask_timings(json.dumps(d, sort_keys=True)))  # noqa: E731
    assert strip(task) == strip(out)
    again = svc.client.post("/tasks", json=req, headers=svc.auth)
    assert again.status_code == 200 and again.json()["id"] == first.json()["id"]
    # bad words and entities: 422, nothing stored
    before = _stored(svc)
    for bad, words in ((dict(command="TRANSFER cube FROM table TO kiln"), "unknown place 'kiln'"),
                       (dict(command="TRANSFER cube FROM table TO vise FOR deburring e99"), "e99"),
                       (dict(command="TRANSFER widget FROM table TO vise"), "unknown part 'widget'"),
                       (dict(command=""), "command: expected a task"),
                       (dict(regrasp="yes"), "regrasp: expected true or false"),
                       (dict(vise_at=[1, "x"]), "vise_at: expected [x, y]")):
        r = svc.client.post("/tasks", json={**req, **bad}, headers=svc.auth)
        assert r.status_code == 422 and words in r.text, (bad, r.text)
    assert svc.client.get("/tasks/999999", headers=svc.auth).status_code == 404
    assert _stored(svc) == before
