"""Peak memory of reading and planning big inputs, and of refusing them at a limit.

Run from the repository root::

    .venv/bin/python benchmarks/memory.py [--quick]

Each case runs in a fresh process (``python benchmarks/memory.py --child …``), so its
peak resident set (``VmHWM``) is its own; the table gives the resident set after the
imports (the baseline every run pays), the peak, and the peak above the baseline.

Cases (generated here, in a temporary folder):

- ``flat``: a long plate with k² square bosses along its diagonal as a flat file (mm):
  6 + 5k² faces, 19 851 for k = 63, and 3 candidates per boss (bosses in a k × k
  grid face each other: O(k³) candidates, a test of time, not memory); read, then
  planned (robotiq-2f85 and orange-vise-ov45-160ss3, resting on its bottom face);
- ``stl``: a closed box whose six sides are each cut into a fine grid of triangles:
  ≈ 1 000 000 triangles in a binary STL; read (cleaning, closing, segmentation into
  regions), then planned;
- ``… refused``: the same files read with a limit below their size (``max_faces``,
  ``max_triangles``): what refusing costs.

``--quick``: k = 20 (2 006 faces) and 30 000 triangles.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

GRIPPER = "robotiq-2f85"
VISE = "orange-vise-ov45-160ss3"


# -- inputs -----------------------------------------------------------------------------------


def boss_plate(k: int, pitch: float = 6.0, boss: float = 3.0, height: float = 4.0, thickness: float = 10.0,
               diagonal: bool = False) -> str:
    """Flat-file text (mm) of a plate with a k × k grid of square bosses on its top
    (6 + 5 k² faces), or with ``diagonal``, of k² bosses along its diagonal, so that no
    two bosses face each other (3 candidates per boss, not O(k³))."""
    side = (k * k if diagonal else k) * pitch
    pts: list[tuple[float, float, float]] = []
    edges: list[tuple[int, int]] = []
    loops: list[list[int]] = []
    faces: list[tuple[list[int], int]] = []
    surfaces: list[str] = []

    def point(x, y, z):
        pts.append((x, y, z))
        return len(pts)

    def edge(a, b):
        edges.append((a, b))
        return len(edges)

    def plane(n, d):
        surfaces.append(f"PLANE; {n[0]}, {n[1]}, {n[2]}; {d!r}")
        return len(surfaces)

    def box_sides(x0, x1, y0, y1, z0, z1, bottom_edges, top_edges, vert):
        """The four side faces between a bottom and a top rectangle (edges in order)."""
        normals = [((0, -1, 0), -y0), ((1, 0, 0), x1), ((0, 1, 0), y1), ((-1, 0, 0), -x0)]
        for i, (n, d) in enumerate(normals):
            loops.append([bottom_edges[i], vert[(i + 1) % 4], top_edges[i], vert[i]])
            faces.append(([len(loops)], plane(n, d)))

    def rectangle(x0, x1, y0, y1, z):
        c = [point(x0, y0, z), point(x1, y0, z), point(x1, y1, z), point(x0, y1, z)]
        return c, [edge(c[i], c[(i + 1) % 4]) for i in range(4)]

    bc, be = rectangle(0.0, side, 0.0, side, 0.0)
    tc, te = rectangle(0.0, side, 0.0, side, thickness)
    vert = [edge(bc[i], tc[i]) for i in range(4)]
    loops.append(be)
    faces.append(([len(loops)], plane((0, 0, -1), 0.0)))
    box_sides(0.0, side, 0.0, side, 0.0, thickness, be, te, vert)
    top_loops = [te]
    cells = [(i, i) for i in range(k * k)] if diagonal else [(i, j) for i in range(k) for j in range(k)]
    for i, j in cells:
        if True:
            x0, y0 = i * pitch + (pitch - boss) / 2, j * pitch + (pitch - boss) / 2
            fc, fe = rectangle(x0, x0 + boss, y0, y0 + boss, thickness)
            uc, ue = rectangle(x0, x0 + boss, y0, y0 + boss, thickness + height)
            v = [edge(fc[n], uc[n]) for n in range(4)]
            top_loops.append(fe)
            box_sides(x0, x0 + boss, y0, y0 + boss, thickness, thickness + height, fe, ue, v)
            loops.append(ue)
            faces.append(([len(loops)], plane((0, 0, 1), thickness + height)))
    first_top = len(loops) + 1
    loops.extend(top_loops)
    faces.append((list(range(first_top, first_top + len(top_loops))), plane((0, 0, 1), thickness)))
    out = ["/PART MODEL", "/HEADER", f"  PART_NAME = 'boss_plate_{k}' .", "/END_HEADER", "/TOPOLOGY", "/SHELLS",
           "  s1; " + ", ".join(f"f{i + 1}" for i in range(len(faces))) + " .", "/END_SHELLS", "/FACES"]
    out += [f"  f{i + 1}; " + ", ".join(f"loop{x}" for x in ls) + f"; S{s} + ." for i, (ls, s) in enumerate(faces)]
    out += ["/END_FACES", "/LOOPS"]
    out += [f"  loop{i + 1}; " + ", ".join(f"e{e} +" for e in es) + " ." for i, es in enumerate(loops)]
    out += ["/END_LOOPS", "/EDGES"]
    out += [f"  e{i + 1}; v{a}, v{b}; C{i + 1} + ." for i, (a, b) in enumerate(edges)]
    out += ["/END_EDGES", "/END_TOPOLOGY", "/GEOMETRY", "/SURFACES"]
    out += [f"  S{i + 1}; {s} ." for i, s in enumerate(surfaces)]
    out += ["/END_SURFACES", "/CURVES", "/END_CURVES", "/POINTS"]
    out += [f"  P{i + 1}; {x!r}, {y!r}, {z!r} ." for i, (x, y, z) in enumerate(pts)]
    out += ["/END_POINTS", "/END_GEOMETRY", "/END_MODEL", ""]
    return "\n".join(out)


def grid_box_stl(n: int, size=(60.0, 40.0, 30.0)) -> bytes:
    """A closed box (mm) whose every side is an n × n grid of squares, two triangles each:
    12 n² triangles, as binary STL."""
    sx, sy, sz = size
    t = np.linspace(0.0, 1.0, n + 1)
    tris = []
    # (origin, u, v): each side spanned so that u × v points outward
    sides = [
        ((0, 0, 0), (0, sy, 0), (sx, 0, 0)), ((0, 0, sz), (sx, 0, 0), (0, sy, 0)),
        ((0, 0, 0), (sx, 0, 0), (0, 0, sz)), ((0, sy, 0), (0, 0, sz), (sx, 0, 0)),
        ((0, 0, 0), (0, 0, sz), (0, sy, 0)), ((sx, 0, 0), (0, sy, 0), (0, 0, sz)),
    ]
    for o, u, v in sides:
        o, u, v = (np.asarray(a, dtype=np.float32) for a in (o, u, v))
        g = o + t[:, None, None] * u + t[None, :, None] * v  # (n+1, n+1, 3)
        a, b, c, d = g[:-1, :-1], g[1:, :-1], g[1:, 1:], g[:-1, 1:]
        tris.append(np.stack([a, b, c], axis=2).reshape(-1, 3, 3))
        tris.append(np.stack([a, c, d], axis=2).reshape(-1, 3, 3))
    tri = np.concatenate(tris).astype(np.float32)
    rec = np.zeros(len(tri), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    rec["v"] = tri
    return b"gripselect memory benchmark".ljust(80, b" ") + struct.pack("<I", len(tri)) + rec.tobytes()


# -- one case in a fresh process ------------------------------------------------------------------


def _status_mb(key: str) -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(key + ":"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def _rss_mb() -> float:
    """Peak resident set of this process, MiB: VmHWM, which exec resets (ru_maxrss does
    not: a child inherits its parent's peak at fork)."""
    peak = _status_mb("VmHWM")
    return peak if peak == peak else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _current_rss_mb() -> float:
    return _status_mb("VmRSS")


def child(args) -> int:
    import gripselect  # noqa: F401
    from gripselect import plan
    from gripselect.errors import GripselectError
    from gripselect.limits import Limits
    from gripselect.readers import read_part
    import gripselect.readers.mesh  # noqa: F401  (trimesh, scipy: in the baseline)
    import gripselect.planner  # noqa: F401

    base = _current_rss_mb()
    limits = Limits(**json.loads(args.limits)) if args.limits else Limits(max_faces=0, max_triangles=0)
    out = {"baseline_mb": base}
    t0 = time.perf_counter()
    try:
        part = read_part(args.child, units="mm", limits=limits)
    except GripselectError as exc:
        out.update(read_s=time.perf_counter() - t0, error=str(exc).split(": ", 1)[-1][:90], peak_mb=_rss_mb())
        print(json.dumps(out))
        return 0
    out.update(read_s=time.perf_counter() - t0, faces=len(part.faces), triangles=int(len(part.triangles)),
               peak_read_mb=_rss_mb())
    if args.plan:
        t1 = time.perf_counter()
        bottom = next(f.name for f in part.faces if f.kind == "plane" and f.normal[2] < -0.999)
        p = plan(part, gripper=GRIPPER, vise=VISE, rest_on=bottom)
        out.update(plan_s=time.perf_counter() - t1, candidates=len(p.candidates), status=p.selection.status)
    out["peak_mb"] = _rss_mb()
    print(json.dumps(out))
    return 0


def run_case(path: Path, *, plan: bool, limits: dict | None = None) -> dict:
    cmd = [sys.executable, __file__, "--child", str(path)] + (["--plan"] if plan else [])
    if limits:
        cmd += ["--limits", json.dumps(limits)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        return {"error": proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else f"exit {proc.returncode}"}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="smaller inputs (a smoke run)")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--plan", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--limits", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        return child(args)
    k, n = (20, 50) if args.quick else (63, 289)
    rows = []
    with tempfile.TemporaryDirectory(prefix="gripselect-memory-") as tmp:
        flat = Path(tmp) / f"boss_plate_{k}.flat"
        flat.write_text(boss_plate(k, diagonal=True))
        stl = Path(tmp) / f"grid_box_{n}.stl"
        stl.write_bytes(grid_box_stl(n))
        nfaces, ntri = 6 + 5 * k * k, 12 * n * n
        cases = [
            (f"flat, {nfaces} faces: read + plan", flat, True, None),
            (f"flat, {nfaces} faces: refused (max_faces=1000)", flat, False, {"max_faces": 1000}),
            (f"STL, {ntri} triangles: read + plan", stl, True, None),
            (f"STL, {ntri} triangles: refused (max_triangles={ntri // 2})", stl, False, {"max_triangles": ntri // 2}),
        ]
        for label, path, plan, limits in cases:
            r = run_case(path, plan=plan, limits=limits)
            r.update(case=label, file_mb=path.stat().st_size / 2**20)
            rows.append(r)
            print(f"  done: {label}", file=sys.stderr)
    header = ["case", "file MiB", "faces", "read s", "plan s", "baseline MiB", "peak read MiB", "peak MiB", "peak - baseline",
              "result"]
    table = []
    for r in rows:
        result = r.get("status") or ("refused: " + r["error"] if "error" in r else "read")
        table.append([
            r["case"], f"{r['file_mb']:.1f}", str(r.get("faces", "-")), f"{r.get('read_s', float('nan')):.2f}",
            f"{r['plan_s']:.2f}" if "plan_s" in r else "-", f"{r.get('baseline_mb', float('nan')):.0f}",
            f"{r['peak_read_mb']:.0f}" if "peak_read_mb" in r else "-",
            f"{r.get('peak_mb', float('nan')):.0f}", f"{r.get('peak_mb', float('nan')) - r.get('baseline_mb', float('nan')):.0f}",
            result[:60],
        ])
    widths = [max(len(h), *(len(row[i]) for row in table)) for i, h in enumerate(header)]
    print(" | ".join(h.ljust(w) for h, w in zip(header, widths)))
    print("-+-".join("-" * w for w in widths))
    for row in table:
        print(" | ".join(c.ljust(w) for c, w in zip(row, widths)))
    print(f"\n(python {sys.version.split()[0]}, {os.cpu_count()} CPUs; peak = VmHWM of a fresh process)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
