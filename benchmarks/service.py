"""The workcell service under load, on loopback only: reported, not asserted.

Run from the repository root::

    .venv/bin/python benchmarks/service.py [--parts 20] [--requests 200] [--workers 2] [--json out/service.json]
        [--db URL | --temp-postgresql]

It starts ``gripselect serve`` on 127.0.0.1 (a free port, a fresh SQLite data folder, or
``--db URL``, or a throw-away PostgreSQL cluster on a loopback port), uploads ``--parts`` distinct generated boxes (tests/flatgen.py, inches, like
the thesis' cube), then:

1. **concurrent new plans** — ``--requests`` plan requests at once (each part asked
   ``requests / parts`` times, from a pool of threads): every request must be answered
   (202 or 200) and every plan must end ``done``; equal requests share one job.
2. **throughput** — new plans per second of the service against ``gripselect batch``
   (:func:`gripselect.batch.run_batch`, in this process) on the same files, options and
   number of workers.  Two rates each: over the wall time (the service's workers are
   already up, the batch's start with it), and steady, from the first plan finished to
   the last (no start-up in either); the target compares the steady rates.
3. **cached latency** — ``--requests`` repeated (cached) plan requests, one client at a
   time and then 8 at once: p50 / p95 / max latency, against the target p95 < 50 ms.

Every request loop is bounded (a count and a deadline) and stops by itself.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "src"))

from flatgen import box  # noqa: E402
from service_support import Server, cli, db_args, make_token, wait_for  # noqa: E402

PLAN = {"gripper": "cdws-gripper", "vise": "cdws-vise", "rest_on": "auto"}
DEADLINE_S = 1800.0


def parts(folder: Path, n: int) -> list[Path]:
    out = []
    for i in range(n):
        a, b, c = 1.0 + 0.1 * (i % 7), 1.0 + 0.15 * (i % 5), 0.8 + 0.1 * (i // 7)
        p = folder / f"box{i:02d}.flat"
        p.write_text(box(a, b, c, name=f"box{i:02d}"))
        out.append(p)
    return out


def pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q * (len(xs) - 1))))]


def _steady(times: list[float]) -> float:
    """Plans per second between the first and the last to finish (no start-up in it)."""
    span = times[-1] - times[0] if len(times) > 1 else 0.0
    return (len(times) - 1) / span if span > 0 else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", type=int, default=20)
    ap.add_argument("--requests", type=int, default=200)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--db", default=None, help="a PostgreSQL URL (default: SQLite in a temp folder)")
    ap.add_argument("--temp-postgresql", action="store_true",
                    help="start a throw-away PostgreSQL cluster on a loopback port (Debian's postgresql, as the tests do)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    cluster = None
    if args.temp_postgresql:
        from service_support import PgCluster, pg_bin

        if pg_bin() is None:
            sys.exit("error: --temp-postgresql needs Debian's postgresql (/usr/lib/postgresql/*/bin/initdb)")
        cluster = PgCluster()
        args.db = cluster.new_database("bench")
    try:
        run(args)
    finally:
        if cluster is not None:
            cluster.close()


def run(args) -> None:
    import httpx

    tmp = Path(tempfile.mkdtemp(prefix="gs-bench-"))
    data = tmp / "data"
    files = parts(tmp, args.parts)
    cli("db", "upgrade", *db_args(data, args.db))
    token = make_token(data, args.db, "bench")
    server = Server(data, args.db, "--workers", str(args.workers))
    results: dict = {"parts": args.parts, "requests": args.requests, "workers": args.workers,
                     "database": "sqlite" if args.db is None else "postgresql"}
    try:
        server.http.headers["Authorization"] = f"Bearer {token}"
        wait_for(lambda: len(server.workers()) == args.workers, 60, what="the workers")
        time.sleep(5.0)  # the workers import the planner before they claim
        ids = []
        for p in files:
            with open(p, "rb") as fh:
                r = server.http.post("/parts", files={"file": (p.name, fh)}, data={"number": p.stem})
            r.raise_for_status()
            ids.append(r.json()["id"])

        # 1. concurrent new plans
        reqs = [{"part": ids[i % len(ids)], **PLAN} for i in range(args.requests)]
        def new_client():  # one per phase: the server closes connections idle for 5 s (uvicorn's keep-alive)
            return httpx.Client(base_url=server.base, timeout=120, headers={"Authorization": f"Bearer {token}"},
                                limits=httpx.Limits(max_connections=64))

        client = new_client()

        def ask(body):  # (status or None if unanswered, job id, seconds)
            t0 = time.perf_counter()
            try:
                r = client.post("/plans", json=body)
            except httpx.TransportError:
                return None, None, time.perf_counter() - t0
            return r.status_code, r.json().get("id"), time.perf_counter() - t0

        t0 = time.perf_counter()
        with ThreadPoolExecutor(64) as pool:
            answers = list(pool.map(ask, reqs))
        codes = [a[0] for a in answers]
        jobs = sorted({a[1] for a in answers if a[1] is not None})

        def all_done():  # one listing a round, so that polling takes little of the server's time
            listed = {p["id"]: p for p in client.get("/plans", params={"limit": 1000}).json()}
            rows = [listed[j] for j in jobs]
            return rows if all(r["status"] in ("done", "failed") for r in rows) else None

        rows = wait_for(all_done, DEADLINE_S, step=0.25, what="every plan")
        t_service = time.perf_counter() - t0
        statuses = [r["status"] for r in rows]
        finished = sorted(r["finished"] or 0.0 for r in rows)
        results["concurrent"] = {"answered": sum(c in (200, 202) for c in codes), "sent": len(codes),
                                 "jobs": len(jobs), "done": statuses.count("done"), "failed": statuses.count("failed")}
        results["service_plans_per_s"] = len(jobs) / t_service
        results["service_steady_plans_per_s"] = _steady(finished)

        # 2. the same plans with gripselect batch (in this process: the time of each record)
        from gripselect.batch import Settings, WorkerLimits, run_batch

        stamps: list[float] = []
        t0 = time.perf_counter()
        summary = run_batch(files, tmp / "batch.jsonl", Settings(**PLAN), jobs=args.workers,
                            limits=WorkerLimits(timeout_s=300.0, memory_mb=4096.0),
                            progress=lambda rec: stamps.append(time.time()))
        t_batch = time.perf_counter() - t0
        results["batch"] = {"planned": summary.planned, "statuses": dict(summary.statuses)}
        results["batch_plans_per_s"] = len(files) / t_batch
        results["batch_steady_plans_per_s"] = _steady(sorted(stamps))

        # 3. cached latency: one client at a time, then 8 at once
        client.close()
        client = new_client()
        for label, width in (("cached", 1), ("cached_8", 8)):
            with ThreadPoolExecutor(width) as pool:
                cached = list(pool.map(ask, reqs))
            lat = [a[2] * 1000 for a in cached]
            results[label] = {"sent": len(cached), "status_200": sum(a[0] == 200 for a in cached),
                              "p50_ms": pct(lat, 0.5), "p95_ms": pct(lat, 0.95), "max_ms": max(lat)}
        client.close()
    finally:
        server.stop()
    c, k, k8 = results["concurrent"], results["cached"], results["cached_8"]
    steady = results["service_steady_plans_per_s"] / results["batch_steady_plans_per_s"]
    rows = [
        ("concurrent plan requests answered", f"{c['answered']} of {c['sent']}", "all"),
        ("their jobs (equal requests share one)", f"{c['jobs']}: {c['done']} done, {c['failed']} failed", "none lost"),
        ("new plans / s, service (first request → last done)", f"{results['service_plans_per_s']:.2f}", ""),
        ("new plans / s, gripselect batch (its wall time)", f"{results['batch_plans_per_s']:.2f}", ""),
        ("new plans / s, service, steady (first → last done)", f"{results['service_steady_plans_per_s']:.2f}", ""),
        ("new plans / s, batch, steady (first → last record)", f"{results['batch_steady_plans_per_s']:.2f}", ""),
        ("service / batch, steady", f"{steady:.2f}", "≥ 0.90"),
        ("cached requests answered 200", f"{k['status_200'] + k8['status_200']} of {k['sent'] + k8['sent']}", "all"),
        ("cached latency p50 / p95 / max (ms), 1 client", f"{k['p50_ms']:.1f} / {k['p95_ms']:.1f} / {k['max_ms']:.1f}",
         "p95 < 50"),
        ("cached latency p50 / p95 / max (ms), 8 at once",
         f"{k8['p50_ms']:.1f} / {k8['p95_ms']:.1f} / {k8['max_ms']:.1f}", ""),
    ]
    w = max(len(r[0]) for r in rows)
    print(f"gripselect service benchmark: {args.parts} parts, {args.requests} requests, {args.workers} workers, "
          f"{results['database']}, {os.cpu_count()} CPUs")
    for name, value, target in rows:
        print(f"  {name:<{w}}  {value:<28} {target}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
