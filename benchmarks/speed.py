"""Speed of every stage, on the corpus, on generated parts of growing size, and of ``batch``.

Run from the repository root::

    .venv/bin/python benchmarks/speed.py [--quick] [--json out/speed.json] [--verify]

The default section, **compare**, measures issue 14's targets twice in one run: on a
checkout of ``--baseline`` (default 68f406b, before the work on speed) and on this tree,
each part in a fresh process, before and after in turn and ``--repeat`` times (the
fastest run of each side kept, so that a drifting load is not charged to one side), and
prints before, after and their ratio (on a busy machine the ratios, not the absolute
times, are the figures to read).  Each part's CPU time is measured too, in the same
child after its timed plan: ``read_part`` (the forked reader's CPU included) and then
``plan`` of that Part, the least of the rounds.  CPU time grows much less than wall
time with the other work on the machine, so where the two kinds of rows disagree, the
CPU rows are the steadier (not noise-free: on this virtual machine one part's CPU time,
its code unchanged, still moved 1.6× between the sides of one run)::

    .venv/bin/python benchmarks/speed.py [--quick] [--baseline REV]

The older sections (``--sections corpus,scaling,throughput``), each printed as a table
and written to the JSON file:

1. **corpus** — every part of ``../shared/parts/`` planned in a fresh process (so a
   crash or a hang costs one row, not the benchmark): the stage times the planner
   reports (read, faces, extract, filter, score, select; verify with ``--verify``), the
   time OCCT alone takes to read the STEP file (``STEPControl_Reader.ReadFile`` +
   ``TransferRoots``, best of 3: the floor any STEP tool pays), the peak memory, and the
   ratio *planning / read*, where planning is everything ``plan()`` does after the read
   stage (faces … select, without verify) and read is the planner's read stage.
2. **scaling** — generated planar parts (a plate with k × k square bosses, as a flat
   file in mm) with about 10, 100, 1 000, 5 000 and 20 000 faces: stage times, candidate
   count, peak memory (``ru_maxrss`` of a fresh process, and tracemalloc's peak of Python
   allocations), and the growth exponent of each stage fitted on the sizes ≥ 1 000 faces,
   against the exponent of n log n over the same range.
3. **throughput** — ``batch`` over ``../shared/catalog/mfcad/`` (400 machined 10 mm
   parts) with 1 and 2 workers; parts per second and the speed-up.
4. **targets** — the issue's four targets, met or missed and by how much.

``--quick`` runs a subset (the 8 smallest corpus parts, faces up to ≈ 1 000, 40
catalog parts): a smoke run, not the figures to report.
Devices: ``--gripper`` / ``--vise`` (default robotiq-2f85 and orange-vise-ov45-160ss3);
every part rests on its most probable stable pose (``rest_on="auto"``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
CORPUS = SHARED / "parts"
CATALOG = SHARED / "catalog" / "mfcad"
STAGES = ("read", "faces", "extract", "filter", "score", "select")
CHILD_TIMEOUT_S = 900.0


# -- generated parts ------------------------------------------------------------------------------


def boss_plate(k: int, *, pitch: float = 6.0, boss: float = 3.0, height: float = 4.0, thickness: float = 10.0,
               margin: float = 5.0) -> tuple[str, int]:
    """Flat-file text (mm) of a plate with a k × k grid of square bosses; (text, faces).

    Faces: the plate's bottom, 4 sides and top (with k² inner loops) and 5 per boss:
    6 + 5 k² (k = 1: 11, 4: 86, 14: 986, 32: 5 126, 63: 19 851).
    """
    side = 2 * margin + k * pitch
    points: dict[tuple[float, float, float], int] = {}
    edges: dict[tuple[int, int], int] = {}
    loops: list[list[int]] = []
    faces: list[tuple[list[int], int]] = []
    surfaces: list[str] = []

    def pt(x, y, z) -> int:
        key = (round(x, 9), round(y, 9), round(z, 9))
        if key not in points:
            points[key] = len(points) + 1
        return points[key]

    def loop(cycle: list[int]) -> int:
        ids = []
        for a, b in zip(cycle, cycle[1:] + cycle[:1]):
            key = (min(a, b), max(a, b))
            if key not in edges:
                edges[key] = len(edges) + 1
            ids.append(edges[key])
        loops.append(ids)
        return len(loops)

    def face(cycles: list[list[tuple]], normal: tuple, point: tuple) -> None:
        d = sum(n * p for n, p in zip(normal, point))
        surfaces.append(f"PLANE; {normal[0]!r}, {normal[1]!r}, {normal[2]!r}; {float(d)!r}")
        faces.append(([loop([pt(*p) for p in c]) for c in cycles], len(surfaces)))

    def box_sides(x0, x1, y0, y1, z0, z1):
        face([[(x0, y0, z0), (x0, y1, z0), (x0, y1, z1), (x0, y0, z1)]], (-1.0, 0.0, 0.0), (x0, y0, z0))
        face([[(x1, y0, z0), (x1, y1, z0), (x1, y1, z1), (x1, y0, z1)]], (1.0, 0.0, 0.0), (x1, y0, z0))
        face([[(x0, y0, z0), (x1, y0, z0), (x1, y0, z1), (x0, y0, z1)]], (0.0, -1.0, 0.0), (x0, y0, z0))
        face([[(x0, y1, z0), (x1, y1, z0), (x1, y1, z1), (x0, y1, z1)]], (0.0, 1.0, 0.0), (x0, y1, z0))

    t = thickness
    face([[(0, 0, 0), (side, 0, 0), (side, side, 0), (0, side, 0)]], (0.0, 0.0, -1.0), (0, 0, 0))
    box_sides(0.0, side, 0.0, side, 0.0, t)
    footprints = []
    for i in range(k):
        for j in range(k):
            x0 = margin + i * pitch + (pitch - boss) / 2
            y0 = margin + j * pitch + (pitch - boss) / 2
            footprints.append((x0, x0 + boss, y0, y0 + boss))
    top = [[(0, 0, t), (side, 0, t), (side, side, t), (0, side, t)]]
    top += [[(x0, y0, t), (x0, y1, t), (x1, y1, t), (x1, y0, t)] for x0, x1, y0, y1 in footprints]
    face(top, (0.0, 0.0, 1.0), (0, 0, t))
    for x0, x1, y0, y1 in footprints:
        box_sides(x0, x1, y0, y1, t, t + height)
        face([[(x0, y0, t + height), (x1, y0, t + height), (x1, y1, t + height), (x0, y1, t + height)]],
             (0.0, 0.0, 1.0), (x0, y0, t + height))

    inv_edges = {v: k_ for k_, v in edges.items()}
    out = ["/PART MODEL", "/HEADER", f"  PART_NAME = 'boss_plate_{k}x{k}' .", "/END_HEADER", "/TOPOLOGY", "/SHELLS",
           "  s1; " + ", ".join(f"f{i + 1}" for i in range(len(faces))) + " .", "/END_SHELLS", "/FACES"]
    out += [f"  f{i + 1}; " + ", ".join(f"loop{l}" for l in ls) + f"; S{s} + ." for i, (ls, s) in enumerate(faces)]
    out += ["/END_FACES", "/LOOPS"]
    out += [f"  loop{i + 1}; " + ", ".join(f"e{e} +" for e in es) + " ." for i, es in enumerate(loops)]
    out += ["/END_LOOPS", "/EDGES"]
    out += [f"  e{e}; v{inv_edges[e][0]}, v{inv_edges[e][1]}; C{e} + ." for e in range(1, len(edges) + 1)]
    out += ["/END_EDGES", "/END_TOPOLOGY", "/GEOMETRY", "/SURFACES"]
    out += [f"  S{i + 1}; {s} ." for i, s in enumerate(surfaces)]
    out += ["/END_SURFACES", "/CURVES", "/END_CURVES", "/POINTS"]
    out += [f"  P{i}; {p[0]!r}, {p[1]!r}, {p[2]!r} ." for p, i in sorted(points.items(), key=lambda kv: kv[1])]
    out += ["/END_POINTS", "/END_GEOMETRY", "/END_MODEL", ""]
    return "\n".join(out), len(faces)


# -- the child process: one part, measured -----------------------------------------------------


def _maxrss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _raw_step_read(path: str) -> float | None:
    """Seconds OCCT takes to read and transfer a STEP file (best of 3), or None."""
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPControl import STEPControl_Reader

    best = None
    for _ in range(3):
        t0 = time.perf_counter()
        r = STEPControl_Reader()
        if r.ReadFile(path) != IFSelect_RetDone:
            return None
        r.TransferRoots()
        r.OneShape()
        dt = time.perf_counter() - t0
        best = dt if best is None else min(best, dt)
    return best


def _cpu_s() -> float:
    """CPU seconds of this process and of its children that have ended (the forked
    reader's among them: OCCT parses there)."""
    import resource

    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime  # µs resolution (os.times: 10 ms)


def _cpu_split(args, out: dict) -> None:
    """The part's CPU time, read and planning apart: ``read_part`` (its forked child's
    CPU included), then ``plan`` of that Part.  CPU time is what the code costs: the
    wall times beside it grow with whatever else the machine runs."""
    import gc

    from gripselect import plan, read_part
    from gripselect.poses import GraspOptions

    gc.collect()
    c0 = _cpu_s()
    part = read_part(args.path, units=args.units)
    c1 = _cpu_s()
    plan(part, gripper=args.gripper, vise=args.vise, rest_on="auto", grasp_options=GraspOptions())
    c2 = _cpu_s()
    out.update(read_cpu_s=c1 - c0, planning_cpu_s=c2 - c1, plan_cpu_s=c2 - c0)


def _staged(args, out: dict) -> None:
    """The planner's stages one by one, as ``plan()`` runs them, with the filter timed on
    at most ``args.cap`` candidates (evenly spread over the candidate list) and projected
    to all of them: the filter's cost is a sum over candidates, each judged alone."""
    import numpy as np

    from gripselect.collision import Scene
    from gripselect.constraints import filter_clamps, filter_grips
    from gripselect.devices import MATERIALS, load_gripper, load_vise
    from gripselect.extract import CANDIDATE_KINDS, extract
    from gripselect.poses import GraspOptions
    from gripselect.raycast import RayCaster
    from gripselect.readers import read_part
    from gripselect.tolerances import DEFAULT_TOLERANCES as tol
    from gripselect.world import place, stable_poses

    g, v = load_gripper(args.gripper), load_vise(args.vise)
    t0 = time.perf_counter()
    part = read_part(args.path, units=args.units)
    total = time.perf_counter() - t0
    inner = dict(part.meta.get("timings", {}))
    timings = {"read": inner.get("read", total - inner.get("faces", 0.0)), "faces": inner.get("faces", 0.0)}
    t0 = time.perf_counter()
    sp = stable_poses(part, tol)[0]
    placement = place(part, np.asarray(sp.down), tolerances=tol, probability=sp.probability)
    timings["place"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    cands = extract(part, tol, kinds=CANDIDATE_KINDS)
    timings["extract"] = time.perf_counter() - t0
    out["rss_after_extract_mb"] = _maxrss_mb()
    sample = list(cands)
    if len(cands) > args.cap:
        sample = [cands[int(i)] for i in np.linspace(0, len(cands) - 1, args.cap)]
    t0 = time.perf_counter()
    scene, ray = (Scene(part), RayCaster(part)) if cands else (None, None)
    timings["scene"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    grips = filter_grips(part, sample, g, placement, tol, geometry=True, density=MATERIALS["aluminium"],
                         options=GraspOptions(), scene=scene, ray=ray)
    t_grip = time.perf_counter() - t0
    t0 = time.perf_counter()
    filter_clamps(part, sample, v, (), tol, geometry=True, scene=scene)
    t_clamp = time.perf_counter() - t0
    scale = len(cands) / len(sample) if sample else 0.0
    timings["filter_grips"] = t_grip * scale
    timings["filter_clamps"] = t_clamp * scale
    timings["filter"] = timings["scene"] + timings["filter_grips"] + timings["filter_clamps"]
    out.update(
        ok=True, staged=True, timings=timings, faces=len(part.faces), triangles=int(len(part.triangles)),
        candidates=len(cands), filtered=len(sample), projected=len(sample) < len(cands),
        per_candidate_grip_ms=1e3 * t_grip / len(sample) if sample else None,
        per_candidate_clamp_ms=1e3 * t_clamp / len(sample) if sample else None,
        practical_grips_in_sample=sum(1 for e in grips if e.practical),
        total_s=sum(timings[k] for k in ("read", "faces", "place", "extract", "filter")),
    )


def _child(args) -> int:
    """Measure one part; write a JSON result to args.result."""
    import gc

    out: dict = {"path": args.path}
    try:
        import gripselect.planner  # noqa: F401 - imports are not the part's time
        from gripselect.batch import _warm

        cad = Path(args.path).suffix.lower() in (".step", ".stp", ".p21", ".iges", ".igs", ".brep")
        _warm(cad)
        from gripselect import plan
        from gripselect.poses import GraspOptions

        out["rss_after_imports_mb"] = _maxrss_mb()
        if cad and Path(args.path).suffix.lower() in (".step", ".stp", ".p21"):
            _raw_step_read(args.path)  # warm OCCT's one-time initialisation and the file cache
            out["occt_read_s"] = _raw_step_read(args.path)
        if args.tracemalloc:
            import tracemalloc

            tracemalloc.start()
        gc.collect()
        if args.staged:
            _staged(args, out)
            if args.tracemalloc:
                out["tracemalloc_peak_mb"] = tracemalloc.get_traced_memory()[1] / 2**20
            out["maxrss_mb"] = _maxrss_mb()
            Path(args.result).write_text(json.dumps(out))
            return 0
        t0 = time.perf_counter()
        c0 = time.process_time()
        p = plan(args.path, gripper=args.gripper, vise=args.vise, rest_on="auto", units=args.units,
                 grasp_options=GraspOptions())
        total = time.perf_counter() - t0
        out["cpu_s"] = time.process_time() - c0
        if args.tracemalloc:
            out["tracemalloc_peak_mb"] = tracemalloc.get_traced_memory()[1] / 2**20
            tracemalloc.stop()
        out.update(
            ok=True,
            status=p.selection.status,
            timings=dict(p.timings),
            total_s=total,
            other_s=total - sum(p.timings.values()),
            faces=len(p.part.faces),
            planar_faces=len(p.part.planar_faces),
            triangles=int(len(p.part.triangles)),
            candidates=len(p.candidates),
            practical_grips=sum(1 for e in (p.grips or ()) if e.practical),
            practical_clamps=sum(1 for e in (p.clamps or ()) if e.practical),
        )
        if args.cpu:
            # the peak of the timed plan, before the second read and plan raise it
            out["maxrss_mb"] = _maxrss_mb()
            _cpu_split(args, out)
        if args.verify:
            try:
                from gripselect.sim import verify_plan
            except Exception as exc:
                out["verify_s"] = None
                out["verify_error"] = f"{type(exc).__name__}: {exc}"
            else:
                t0 = time.perf_counter()
                verify_plan(p, top=1)
                out["verify_s"] = time.perf_counter() - t0
        if args.profile:
            import cProfile
            import pstats
            import io

            pr = cProfile.Profile()
            pr.enable()
            plan(args.path, gripper=args.gripper, vise=args.vise, rest_on="auto", units=args.units)
            pr.disable()
            s = io.StringIO()
            pstats.Stats(pr, stream=s).sort_stats("cumulative").print_stats(35)
            out["profile"] = s.getvalue()
    except Exception as exc:
        out.update(ok=False, error=f"{type(exc).__name__}: {exc}")
    out.setdefault("maxrss_mb", _maxrss_mb())
    Path(args.result).write_text(json.dumps(out))
    return 0


def _env(src: Path | None = None) -> dict:
    """The child's environment: one BLAS thread; ``src``: the gripselect sources to run
    (a baseline checkout's ``src``), first on the path."""
    env = dict(os.environ)
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(var, "1")
    if src is not None:
        env["PYTHONPATH"] = str(src) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def measure(path: Path, opts, *, units: str | None = None, tracemalloc: bool = False, profile: bool = False,
            staged: bool = False, cap: int = 0, timeout: float = CHILD_TIMEOUT_S, src: Path | None = None,
            cpu: bool = False) -> dict:
    """Run the child on one part, in a fresh process with a time limit (``src``: the
    gripselect sources to measure, default the installed ones; ``cpu``: also the CPU
    time of the read and of the planning, measured apart, see _cpu_split)."""
    with tempfile.TemporaryDirectory(prefix="gripselect-speed-") as tmp:
        result = Path(tmp) / "result.json"
        cmd = [sys.executable, __file__, "--_child", "--path", str(path), "--result", str(result),
               "--gripper", opts.gripper, "--vise", opts.vise]
        if units:
            cmd += ["--units", units]
        if tracemalloc:
            cmd.append("--tracemalloc")
        if profile:
            cmd += ["--profile", str(path)]  # the child reads it as a flag
        if staged:
            cmd += ["--staged", "--cap", str(cap)]
        if cpu:
            cmd.append("--cpu")
        if opts.verify:
            cmd.append("--verify")
        env = _env(src)
        try:
            proc = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=timeout, env=env)
        except subprocess.TimeoutExpired:
            return {"path": str(path), "ok": False, "timeout": timeout, "error": f"timeout after {timeout:g} s"}
        if not result.exists():
            tail = proc.stderr.decode("utf-8", "replace").strip().splitlines()[-1:]
            return {"path": str(path), "ok": False, "error": f"child died ({proc.returncode}): {' '.join(tail)}"}
        return json.loads(result.read_text())


# -- sections ---------------------------------------------------------------------------------------


def _fmt(x, digits=3) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.{digits}f}"
    return str(x)


def _table(title: str, header: list[str], rows: list[list]) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(title=title)
    for i, h in enumerate(header):
        t.add_column(h, justify="left" if i == 0 else "right")
    for r in rows:
        t.add_row(*[_fmt(x) for x in r])
    Console(width=200).print(t)


def corpus_section(opts) -> dict:
    from gripselect.readers import FORMATS

    files = sorted(p for p in CORPUS.iterdir() if p.suffix.lower() in FORMATS)
    if opts.quick:
        files = sorted(files, key=lambda p: p.stat().st_size)[:8]
    rows, parts = [], []
    for f in files:
        r = measure(f, opts)
        parts.append(r)
        name = f.name if len(f.name) <= 36 else f.name[:33] + "..."
        if not r.get("ok"):
            rows.append([name, "-", "-", "-", "-", "-", "-", "-", "-", "-", "-", r.get("error", "")[:40]])
            continue
        t = r["timings"]
        planning = r["total_s"] - t["read"]
        r["planning_s"] = planning
        r["ratio_planning_to_read"] = planning / t["read"] if t["read"] > 0 else None
        r["ratio_planning_to_occt_read"] = (planning / r["occt_read_s"]) if r.get("occt_read_s") else None
        rows.append([name, r["faces"], r.get("occt_read_s"), t["read"], t["faces"], t["extract"], t["filter"],
                     t["score"] + t["select"], r["other_s"], planning, r["ratio_planning_to_read"], r["status"]])
        print(f"  corpus: {f.name}: planning {planning:.2f} s, read {t['read']:.2f} s", file=sys.stderr, flush=True)
    _table("corpus: seconds per stage (fresh process per part)",
           ["part", "faces", "OCCT read", "read", "faces", "extract", "filter", "score+select", "other", "planning",
            "planning/read", "status"], rows)
    good = [p for p in parts if p.get("ok") and p.get("ratio_planning_to_read") is not None]
    step = [p for p in good if Path(p["path"]).suffix.lower() in (".step", ".stp", ".p21")]
    summary = {
        "parts": len(parts),
        "measured": len(good),
        "step_parts": len(step),
        "median_ratio_planning_to_read": statistics.median(p["ratio_planning_to_read"] for p in step) if step else None,
        "median_ratio_planning_to_occt_read": (statistics.median(p["ratio_planning_to_occt_read"] for p in step
                                                                 if p.get("ratio_planning_to_occt_read"))
                                               if step else None),
        "median_stage_s": {s: statistics.median(p["timings"][s] for p in good) for s in STAGES} if good else {},
        "total_stage_s": {s: sum(p["timings"][s] for p in good) for s in STAGES} if good else {},
        "median_planning_s": statistics.median(p["planning_s"] for p in good) if good else None,
        "median_read_s": statistics.median(p["timings"]["read"] for p in good) if good else None,
        "max_rss_mb": max((p["maxrss_mb"] for p in parts if p.get("maxrss_mb")), default=None),
    }
    if opts.verify:
        summary["verify_s"] = [p.get("verify_s") for p in good]
        summary["verify_error"] = next((p["verify_error"] for p in good if p.get("verify_error")), None)
    print(f"median planning/read over {len(step)} STEP parts: {_fmt(summary['median_ratio_planning_to_read'], 2)} "
          f"(target ≤ 0.5); against OCCT's bare read: {_fmt(summary['median_ratio_planning_to_occt_read'], 2)}")
    return {"parts": parts, "summary": summary}


def _fit(ns: list[float], ts: list[float]) -> float | None:
    pts = [(math.log(n), math.log(t)) for n, t in zip(ns, ts) if n > 0 and t and t > 0]
    if len(pts) < 2:
        return None
    mx = sum(p[0] for p in pts) / len(pts)
    my = sum(p[1] for p in pts) / len(pts)
    sxx = sum((p[0] - mx) ** 2 for p in pts)
    return sum((p[0] - mx) * (p[1] - my) for p in pts) / sxx if sxx else None


def scaling_section(opts) -> dict:
    """plan() on each generated part (a fresh process, ``--budget`` seconds at most); for a
    part over the budget, the stages one by one (``_staged``) give the breakdown, with the
    cost of posing every candidate projected from a sample."""
    ks = (1, 4, 8) if opts.quick else (1, 4, 14, 32, 63)
    if opts.sizes:
        ks = tuple(int(x) for x in opts.sizes.split(","))
    rows, runs = [], []
    with tempfile.TemporaryDirectory(prefix="gripselect-scaling-") as tmp:
        for k in ks:
            text, nfaces = boss_plate(k)
            f = Path(tmp) / f"boss_plate_{k}.flat"
            f.write_text(text)
            r = measure(f, opts, units="mm", timeout=opts.budget)
            r.update(k=k, generated_faces=nfaces, faces=r.get("faces", nfaces))
            if r.get("ok") and nfaces <= 1000:
                m = measure(f, opts, units="mm", tracemalloc=True, timeout=opts.budget)
                r["tracemalloc_peak_mb"] = m.get("tracemalloc_peak_mb")
            if not r.get("ok"):
                st = measure(f, opts, units="mm", staged=True, cap=opts.cap, timeout=CHILD_TIMEOUT_S)
                r["staged"] = st
            runs.append(r)
            if r.get("ok"):
                t = r["timings"]
                rows.append([f"{k}×{k}", r["faces"], r["candidates"], t["read"] + t["faces"], r["other_s"], t["extract"],
                             t["filter"], t["score"] + t["select"], r["total_s"],
                             r["maxrss_mb"] - r["rss_after_imports_mb"], r.get("tracemalloc_peak_mb"), r["status"]])
                print(f"  scaling: {nfaces} faces, {r['candidates']} candidates: {r['total_s']:.1f} s",
                      file=sys.stderr, flush=True)
            else:
                st = r.get("staged") or {}
                t = st.get("timings") or {}
                rows.append([f"{k}×{k}", nfaces, st.get("candidates"), (t.get("read", 0) + t.get("faces", 0)) or None,
                             t.get("place"), t.get("extract"), None, None, f"> {opts.budget:g}",
                             (st["maxrss_mb"] - st["rss_after_imports_mb"]) if st.get("ok") else None, None,
                             r.get("error", "")[:40]])
                print(f"  scaling: {nfaces} faces: {r.get('error')}", file=sys.stderr, flush=True)
    _table(f"scaling: plan() on a plate with k × k bosses (flat file, mm); seconds (budget {opts.budget:g} s)",
           ["bosses", "faces", "candidates", "read", "place", "extract", "filter", "score+select", "total s",
            "peak RSS Δ MiB", "tracemalloc MiB", "status"], rows)
    over = [r for r in runs if r.get("staged", {}).get("ok")]
    if over:
        _table(f"scaling: parts over the budget, stage by stage (posing every candidate, projected from ≤ {opts.cap})",
               ["bosses", "faces", "candidates", "read", "extract", "grip ms/cand", "clamp ms/cand",
                "filter (all posed)", "total (all posed)"],
               [[f"{r['k']}×{r['k']}", r["staged"]["faces"], r["staged"]["candidates"],
                 r["staged"]["timings"]["read"] + r["staged"]["timings"]["faces"], r["staged"]["timings"]["extract"],
                 r["staged"]["per_candidate_grip_ms"], r["staged"]["per_candidate_clamp_ms"],
                 r["staged"]["timings"]["filter"], r["staged"]["total_s"]] for r in over])
    good = [r for r in runs if r.get("ok")]
    big = [r for r in good if r["faces"] >= 900]
    exps = {}
    if len(big) >= 2:
        ns = [r["faces"] for r in big]
        exps["total"] = _fit(ns, [r["total_s"] for r in big])
        for s_ in ("read", "extract", "filter"):
            exps[s_] = _fit(ns, [r["timings"][s_] + (r["timings"]["faces"] if s_ == "read" else 0.0) for r in big])
        exps["candidates"] = _fit(ns, [r["candidates"] for r in big])
        exps["extract_per_candidate"] = _fit([r["candidates"] for r in big], [r["timings"]["extract"] for r in big])
        exps["peak_rss"] = _fit(ns, [max(1.0, r["maxrss_mb"] - r["rss_after_imports_mb"]) for r in big])
        lo, hi = min(ns), max(ns)
        exps["n_log_n_reference"] = math.log((hi * math.log(hi)) / (lo * math.log(lo))) / math.log(hi / lo)
        exps["range_faces"] = [lo, hi]
    if exps:
        _table("scaling: fitted exponent k of y ∝ x^k over the planned sizes ≥ 900 faces (x = faces; "
               "x = candidates for extract_per_candidate)",
               ["quantity", "exponent"], [[q, v] for q, v in exps.items()])
    return {"runs": runs, "exponents": exps, "cap": opts.cap, "budget_s": opts.budget}


def throughput_section(opts) -> dict:
    from gripselect.batch import WorkerLimits, Settings, run_batch

    files = sorted(CATALOG.glob("*.step"))
    if opts.quick:
        files = files[:40]
    settings = Settings(gripper=opts.gripper, vise=opts.vise, rest_on="auto")
    out = {}
    rows = []
    with tempfile.TemporaryDirectory(prefix="gripselect-throughput-") as tmp:
        for jobs in (1, 2):
            res = Path(tmp) / f"jobs{jobs}.jsonl"
            load0 = os.getloadavg()
            t0 = time.monotonic()
            c0 = time.process_time()
            s = run_batch(files, res, settings, jobs=jobs, limits=WorkerLimits(timeout_s=300), progress=False)
            wall = time.monotonic() - t0
            parent_cpu = time.process_time() - c0
            recs = [json.loads(line) for line in res.read_text().splitlines()]
            secs = [r["seconds"] for r in recs if r.get("seconds")]
            cpu = sum(r.get("cpu_seconds") or 0.0 for r in recs)
            out[f"jobs_{jobs}"] = {"parts": len(files), "wall_s": wall, "run_s": s.seconds,
                                   "parts_per_s": len(files) / s.seconds if s.seconds else None,
                                   "median_part_s": statistics.median(secs) if secs else None,
                                   "sum_part_s": sum(secs), "sum_cpu_s": cpu,
                                   "cpu_per_part_s": cpu / len(recs) if recs else None,
                                   "cores_used": cpu / s.seconds if s.seconds else None,
                                   "busy_fraction": sum(secs) / (jobs * s.seconds) if s.seconds else None,
                                   "cpu_to_wall_per_part": cpu / sum(secs) if secs else None,
                                   "parent_cpu_s": parent_cpu, "parent_cpu_per_part_ms": 1e3 * parent_cpu / len(files),
                                   "loadavg_before": load0, "loadavg_after": os.getloadavg(),
                                   "statuses": dict(s.statuses)}
            rows.append([jobs, len(files), s.seconds, out[f"jobs_{jobs}"]["parts_per_s"],
                         out[f"jobs_{jobs}"]["median_part_s"], out[f"jobs_{jobs}"]["cpu_per_part_s"],
                         out[f"jobs_{jobs}"]["cores_used"], out[f"jobs_{jobs}"]["parent_cpu_per_part_ms"], f"{load0[0]:.2f}",
                         ", ".join(f"{k} {v}" for k, v in s.statuses.items())])
            print(f"  throughput: {jobs} worker(s): {s.seconds:.1f} s", file=sys.stderr, flush=True)
    a, b = out["jobs_1"]["parts_per_s"], out["jobs_2"]["parts_per_s"]
    out["speedup_2_over_1"] = b / a if a and b else None
    # what two free cores would give: the CPU work per part, not the wall time, under 2 workers
    c1, c2 = out["jobs_1"]["cpu_per_part_s"], out["jobs_2"]["cpu_per_part_s"]
    out["cpu_bound_speedup_estimate"] = 2 * c1 / c2 if c1 and c2 else None
    # busy_fraction: how much of the run the workers spent on parts (the rest: start-up, dispatch);
    # cpu_to_wall_per_part < 1: the workers were preempted (other processes on the cores)
    _table(f"batch throughput on {CATALOG.name} ({len(files)} parts)",
           ["workers", "parts", "seconds", "parts/s", "median s/part", "CPU s/part", "cores used", "batch ms/part", "load before",
            "statuses"], rows)
    print(f"speed-up with 2 workers: {_fmt(out['speedup_2_over_1'], 2)}× (target ≥ 1.8×); from the CPU time per "
          f"part, two free cores would give {_fmt(out['cpu_bound_speedup_estimate'], 2)}×")
    return out


# -- before and after (issue 14's targets, both trees measured in this run) ---------------------------

#: the commit before the work on speed and the hand-over (issues 13 and 14)
DEFAULT_BASELINE = "68f406b"


def _baseline_tree(ref: str, tmp: Path) -> Path:
    """A detached checkout of ``ref`` (this repository's history) under ``tmp``; its src."""
    dest = tmp / "baseline"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "--force", str(dest), ref], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    return dest / "src"


def _drop_tree(tmp: Path) -> None:
    subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tmp / "baseline")],
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _wall(cmd: list[str], src: Path | None, runs: int = 5) -> float | None:
    """Best wall time (s) of a command over ``runs`` runs (None if it fails)."""
    best = None
    for _ in range(runs):
        t0 = time.perf_counter()
        r = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=_env(src), timeout=300)
        dt = time.perf_counter() - t0
        if r.returncode not in (0, 1):
            return None
        best = dt if best is None else min(best, dt)
    return best


def _startup(src: Path | None) -> dict:
    py = sys.executable
    bare = _wall([py, "-c", "pass"], src)
    imp = _wall([py, "-c", "import gripselect"], src)
    cube = ROOT / "src" / "gripselect" / "examples" / "cube.flat"
    exe = Path(py).with_name("gripselect")
    cmd = [py, "-c", "import sys; from gripselect.cli import main; sys.argv[0] = 'gripselect'; main()"]
    whole = _wall(cmd + ["plan", str(cube), "--gripper", "cdws-gripper", "--vise", "cdws-vise", "--rest-on", "f4",
                         "--expose", "S2", "--json"], src)
    return {"python_s": bare, "import_s": (imp - bare) if imp and bare else None, "cube_command_s": whole,
            "entry_point": str(exe)}


def _throughput(src: Path | None, files: list[Path], opts, jobs: int = 2) -> dict:
    """``batch`` over ``files`` with ``jobs`` workers, in a child process running ``src``."""
    with tempfile.TemporaryDirectory(prefix="gripselect-tp-") as tmp:
        lst = Path(tmp) / "files.json"
        lst.write_text(json.dumps([str(f) for f in files]))
        out = Path(tmp) / "out.jsonl"
        code = ("import json, sys, time\n"
                "from gripselect.batch import Settings, WorkerLimits, run_batch\n"
                f"files = json.load(open({str(lst)!r}))\n"
                f"s = run_batch(files, {str(out)!r}, Settings(gripper={opts.gripper!r}, vise={opts.vise!r}, "
                f"rest_on='auto'), jobs={jobs}, limits=WorkerLimits(timeout_s=300), progress=False)\n"
                "print(json.dumps({'seconds': s.seconds, 'statuses': dict(s.statuses)}))\n")
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env(src), timeout=3600)
        if r.returncode != 0:
            return {"error": (r.stderr.strip().splitlines() or ["?"])[-1]}
        doc = json.loads(r.stdout.strip().splitlines()[-1])
        doc["parts_per_s"] = len(files) / doc["seconds"] if doc["seconds"] else None
        return doc


#: the CPU figures of a part (see _cpu_split)
_CPU_KEYS = ("read_cpu_s", "planning_cpu_s", "plan_cpu_s")


def compare_section(opts) -> dict:
    """Every issue-14 target measured on the baseline tree and on this one, in this run."""
    from gripselect.readers import FORMATS

    files = sorted(p for p in CORPUS.iterdir() if p.suffix.lower() in FORMATS)
    if opts.quick:
        files = sorted(files, key=lambda p: p.stat().st_size)[:8]
    catalog = sorted(CATALOG.glob("*.step"))[: (40 if opts.quick else None)]
    out: dict = {"baseline": opts.baseline}
    with tempfile.TemporaryDirectory(prefix="gripselect-compare-") as tmp:
        tmp = Path(tmp)
        trees = {"before": _baseline_tree(opts.baseline, tmp), "after": None}
        try:
            # each part: before, after, before, after, … (--repeat rounds), the fastest
            # run of each side kept: on a shared machine the load drifts over minutes,
            # and measuring one side after the other would charge the drift to a side
            for label in trees:
                out[label] = {"parts": []}
            for f in files:
                best: dict = {}
                for _ in range(max(1, opts.repeat)):
                    for label, src in trees.items():
                        r = measure(f, opts, src=src, timeout=opts.budget, cpu=True)
                        if r.get("ok"):
                            # read_part is the read stage and the faces stage (the mesh
                            # and the faces): what plan() does after it is the planning
                            r["read_part_s"] = r["timings"]["read"] + r["timings"].get("faces", 0.0)
                            r["planning_s"] = r["total_s"] - r["read_part_s"]
                        kept = best.get(label)
                        if kept is None or (r.get("ok") and (not kept.get("ok") or r["total_s"] < kept["total_s"])):
                            best[label] = {**r, **{k: kept[k] for k in _CPU_KEYS if kept and k in kept}}
                        # the round of least CPU, kept apart from the fastest wall run
                        if r.get("plan_cpu_s") is not None and (best[label].get("plan_cpu_s") is None
                                                                or r["plan_cpu_s"] < best[label]["plan_cpu_s"]):
                            best[label].update({k: r[k] for k in _CPU_KEYS})
                        print(f"  compare {label}: {f.name}: {r.get('total_s', r.get('error'))}", file=sys.stderr,
                              flush=True)
                for label in trees:
                    out[label]["parts"].append(best[label])
            for label, src in trees.items():
                side = out[label]
                side["startup"] = _startup(src)
                text, nfaces = boss_plate(8 if opts.quick else 63)
                plate = tmp / "boss_plate.flat"
                plate.write_text(text)
                side["boss_plate"] = measure(plate, opts, units="mm", src=src, timeout=opts.plate_budget)
                side["boss_plate"]["generated_faces"] = nfaces
                # a plate a size that both sides finish: 24 × 24 bosses, 2,886 faces
                text, nfaces = boss_plate(4 if opts.quick else 24)
                plate.write_text(text)
                side["boss_plate_mid"] = measure(plate, opts, units="mm", src=src, timeout=opts.plate_budget)
                side["boss_plate_mid"]["generated_faces"] = nfaces
                if catalog:
                    side["throughput"] = _throughput(src, catalog, opts)
                out[label] = side
        finally:
            _drop_tree(tmp)
    rows = []
    for label in ("before", "after"):
        side = out[label]
        good = [p for p in side["parts"] if p.get("ok")]
        ratios = [p["planning_s"] / p["read_part_s"] for p in good if p["read_part_s"] > 0]
        # the figure the tables before December 22 printed: the faces stage (part of
        # read_part) counted as planning, over the read stage alone
        stage_ratios = [(p["total_s"] - p["timings"]["read"]) / p["timings"]["read"] for p in good
                        if p["timings"]["read"] > 0]
        ftc10 = next((p for p in side["parts"] if "nist_ftc_10" in p["path"]), {})
        cpu = [p for p in good if p.get("plan_cpu_s") is not None]
        cpu_ratios = [p["planning_cpu_s"] / p["read_cpu_s"] for p in cpu if p["read_cpu_s"] > 0]
        side["summary"] = {
            "measured": len(good), "parts": len(side["parts"]),
            "median_plan_s": statistics.median(p["total_s"] for p in good) if good else None,
            "max_plan_s": max((p["total_s"] for p in good), default=None),
            "slowest": max(good, key=lambda p: p["total_s"])["path"].rsplit("/", 1)[-1] if good else None,
            "over_1s": sum(1 for p in good if p["total_s"] >= 1.0) + (len(side["parts"]) - len(good)),
            "median_planning_over_read": statistics.median(ratios) if ratios else None,
            "median_after_read_stage_over_read_stage": statistics.median(stage_ratios) if stage_ratios else None,
            "median_read_part_s": statistics.median(p["read_part_s"] for p in good) if good else None,
            "median_plan_cpu_s": statistics.median(p["plan_cpu_s"] for p in cpu) if cpu else None,
            "max_plan_cpu_s": max((p["plan_cpu_s"] for p in cpu), default=None),
            "sum_plan_cpu_s": sum(p["plan_cpu_s"] for p in cpu) if cpu else None,
            "median_planning_cpu_over_read_cpu": statistics.median(cpu_ratios) if cpu_ratios else None,
            "median_read_cpu_s": statistics.median(p["read_cpu_s"] for p in cpu) if cpu else None,
            "import_s": side["startup"]["import_s"], "cube_command_s": side["startup"]["cube_command_s"],
            "boss_plate_s": side["boss_plate"].get("total_s"),
            "boss_plate_candidates": side["boss_plate"].get("candidates"),
            "boss_plate_mid_s": side["boss_plate_mid"].get("total_s"),
            "ftc10_peak_rss_mb": ftc10.get("maxrss_mb"),
            "mfcad_parts_per_s_2_workers": (side.get("throughput") or {}).get("parts_per_s"),
            "statuses": {s_: sum(1 for p in good if p.get("status") == s_) for s_ in ("ok", "no_grip", "no_clamp", "no_handover")},
        }
    b, a = out["before"]["summary"], out["after"]["summary"]
    budget = f"> {opts.plate_budget:g}"
    spec = [
        ("median plan, in-process after imports (s)", "median_plan_s", "< 0.3", lambda v: v < 0.3),
        ("slowest plan (s)", "max_plan_s", "< 1", lambda v: v < 1.0),
        ("parts planned in ≥ 1 s (or not at all)", "over_1s", "0", lambda v: v == 0),
        ("median (plan − read_part) / read_part", "median_planning_over_read", "≤ 1.0 (then 0.5)", lambda v: v <= 1.0),
        ("  the same over the read stage alone (tables before Dec 22)", "median_after_read_stage_over_read_stage", "–",
         None),
        ("  median read_part (s)", "median_read_part_s", "–", None),
        ("median plan, CPU seconds (read included)", "median_plan_cpu_s", "–", None),
        ("  slowest plan, CPU seconds", "max_plan_cpu_s", "–", None),
        ("  all parts, CPU seconds", "sum_plan_cpu_s", "–", None),
        ("  median planning CPU / read_part CPU", "median_planning_cpu_over_read_cpu", "–", None),
        ("  median read_part, CPU seconds", "median_read_cpu_s", "–", None),
        ("import gripselect (s)", "import_s", "< 0.1", lambda v: v < 0.1),
        ("flat-file cube, whole command (s)", "cube_command_s", "< 0.4", lambda v: v < 0.4),
        (f"boss plate, {out['after']['boss_plate'].get('generated_faces')} faces (s)", "boss_plate_s", "< 10",
         lambda v: v < 10),
        (f"  boss plate, {out['after']['boss_plate_mid'].get('generated_faces')} faces (s)", "boss_plate_mid_s", "–",
         None),
        ("peak RSS on nist_ftc_10 (MiB)", "ftc10_peak_rss_mb", "< 300", lambda v: v < 300),
        ("MFCAD on 2 workers (parts/s)", "mfcad_parts_per_s_2_workers", "≥ 15", lambda v: v >= 15),
    ]
    targets_ = []
    for name, key, goal, ok in spec:
        bv, av = b.get(key), a.get(key)
        ratio = (av / bv) if isinstance(av, (int, float)) and isinstance(bv, (int, float)) and bv else None
        met = None if ok is None else (ok(av) if isinstance(av, (int, float)) else False)  # None: no goal of its own
        targets_.append({"target": name, "before": bv, "after": av, "after/before": ratio, "goal": goal, "met": met})
        def shown(side, v):
            if v is not None:
                return v
            if key in ("boss_plate_s", "boss_plate_mid_s"):
                return budget  # measured, over the budget
            return "-"  # not measured in this run (e.g. --quick leaves the part out)

        rows.append([name, shown(b, bv), shown(a, av), ratio, goal, "–" if met is None else str(met)])
    _table(f"issue 14 targets: before ({opts.baseline}) and after (this tree), measured in one run "
           f"(load average at start {out.get('load', os.getloadavg()[0]):.2f})",
           ["target", "before", "after", "after/before", "goal", "met"], rows)
    per = []
    for pb, pa in zip(out["before"]["parts"], out["after"]["parts"]):
        per.append([Path(pa["path"]).name[:34], pb.get("total_s"), pa.get("total_s"),
                    (pa["total_s"] / pb["total_s"]) if pa.get("total_s") and pb.get("total_s") else None,
                    pb.get("plan_cpu_s"), pa.get("plan_cpu_s"),
                    (pa["plan_cpu_s"] / pb["plan_cpu_s"]) if pa.get("plan_cpu_s") and pb.get("plan_cpu_s") else None,
                    pb.get("status", pb.get("error", "")[:20]), pa.get("status", pa.get("error", "")[:20])])
    _table("per part: plan() seconds, read included, after imports: wall (fastest round) and CPU (least)",
           ["part", "wall before", "wall after", "ratio", "CPU before", "CPU after", "ratio", "status before",
            "status after"], per)
    out["targets"] = targets_
    return out


def targets(result: dict) -> list[dict]:
    out = []
    c = result.get("corpus", {}).get("summary", {})
    if c.get("median_ratio_planning_to_read") is not None:
        v = c["median_ratio_planning_to_read"]
        out.append({"target": "median planning / STEP read ≤ 0.5", "value": v, "met": v <= 0.5,
                    "by": f"{v / 0.5:.1f}× the allowed ratio" if v > 0.5 else "met"})
    sc = result.get("scaling", {})
    largest = max(sc.get("runs", []), key=lambda r: r.get("generated_faces", 0), default=None)
    if largest is not None and largest.get("generated_faces", 0) >= 15000:
        n = largest["generated_faces"]
        if largest.get("ok"):
            v = largest["total_s"]
            out.append({"target": f"a {n}-face part planned in < 5 s", "value": v, "met": v < 5,
                        "by": f"{v / 5:.1f}× the allowed time" if v >= 5 else "met"})
        else:
            st = largest.get("staged") or {}
            upto = (st.get("timings") or {})
            known = sum(upto.get(k, 0.0) for k in ("read", "faces", "place", "extract")) if st.get("ok") else None
            out.append({"target": f"a {n}-face part planned in < 5 s", "value": f"> {sc.get('budget_s'):g}",
                        "met": False,
                        "by": (f"over the {sc.get('budget_s'):g} s budget; read+extract alone take {known:.0f} s"
                               if known else f"over the {sc.get('budget_s'):g} s budget")})
    th = result.get("throughput", {})
    if th.get("speedup_2_over_1") is not None:
        v = th["speedup_2_over_1"]
        est = th.get("cpu_bound_speedup_estimate")
        note = f" (CPU time per part says {est:.2f}× on two free cores)" if est else ""
        out.append({"target": "2 workers ≥ 1.8× the throughput of 1", "value": v, "met": v >= 1.8,
                    "by": (f"{1.8 - v:.2f} short" if v < 1.8 else "met") + note})
    ex = sc.get("exponents", {})
    if ex.get("total") is not None:
        v, ref = ex["total"], ex["n_log_n_reference"]
        out.append({"target": f"time grows no faster than n log n (exponent ≤ {ref:.2f} over this range)", "value": v,
                    "met": v <= ref + 0.05, "by": f"exponent {v:.2f} vs {ref:.2f}" if v > ref + 0.05 else "met"})
    if out:
        _table("targets", ["target", "value", "met", "by"], [[t["target"], t["value"], str(t["met"]), t["by"]] for t in out])
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="a subset: a smoke run")
    ap.add_argument("--json", type=Path, help="write the figures as JSON here")
    ap.add_argument("--verify", action="store_true", help="also time the MuJoCo verification of the best grasp")
    ap.add_argument("--gripper", default="robotiq-2f85")
    ap.add_argument("--vise", default="orange-vise-ov45-160ss3")
    ap.add_argument("--sections", default="compare", help="comma-separated sections: compare (issue 14's "
                    "targets, before and after in one run; the default), corpus, scaling, throughput")
    ap.add_argument("--plate-budget", type=float, default=120.0, help="compare: seconds the boss plate may take "
                    "(default 120; the baseline needs more than 900)")
    ap.add_argument("--repeat", type=int, default=2, help="compare: rounds of before/after per part; the fastest "
                    "run of each side is kept (default 2)")
    ap.add_argument("--baseline", default=DEFAULT_BASELINE, help="compare: the git revision measured as 'before' "
                    f"(default {DEFAULT_BASELINE}, before issues 13 and 14)")
    ap.add_argument("--budget", type=float, default=900.0, help="scaling: seconds plan() may take per part "
                    "(default 900); over it, the stages are timed one by one")
    ap.add_argument("--sizes", default=None, help="scaling: the k of the k × k boss plates, comma-separated "
                    "(default 1,4,14,32,63: 11 to 19 851 faces)")
    ap.add_argument("--profile", type=Path, help="profile one part with cProfile (prints the top functions) and exit")
    ap.add_argument("--units", default=None, help=argparse.SUPPRESS)
    # the child process
    ap.add_argument("--_child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--path", help=argparse.SUPPRESS)
    ap.add_argument("--result", help=argparse.SUPPRESS)
    ap.add_argument("--tracemalloc", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--staged", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--cpu", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--cap", type=int, default=600, help="scaling: filter at most this many candidates per part and "
                    "project the filter's time to all of them (default 600)")
    args = ap.parse_args(argv)
    if args._child:
        args.profile = bool(args.profile)
        return _child(args)
    if args.profile:
        r = measure(args.profile, args, units=args.units, profile=True)
        print(r.get("profile") or r)
        return 0
    sections = {s.strip() for s in args.sections.split(",") if s.strip()}
    result: dict = {
        "schema": "gripselect.speed/1",
        "quick": args.quick,
        "machine": {"python": platform.python_version(), "platform": platform.platform(), "cpus": os.cpu_count()},
        "devices": {"gripper": args.gripper, "vise": args.vise, "rest_on": "auto"},
        "started": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }
    try:
        import gripselect

        result["gripselect_version"] = gripselect.__version__
    except Exception:
        pass
    result["loadavg_start"] = os.getloadavg()
    if os.getloadavg()[0] > 0.5:
        print(f"warning: the machine is busy (load average {os.getloadavg()[0]:.2f}): wall times are inflated",
              file=sys.stderr)
    if "compare" in sections and CORPUS.is_dir():
        result["compare"] = compare_section(args)
    if "corpus" in sections and CORPUS.is_dir():
        result["corpus"] = corpus_section(args)
    if "scaling" in sections:
        result["scaling"] = scaling_section(args)
    if "throughput" in sections and CATALOG.is_dir():
        result["throughput"] = throughput_section(args)
    result["loadavg_end"] = os.getloadavg()
    result["targets"] = targets(result)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        for part in result.get("corpus", {}).get("parts", []):
            part.pop("profile", None)
        args.json.write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
