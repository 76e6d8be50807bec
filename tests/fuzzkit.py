"""The fuzzing harness shared by tests/test_fuzz.py and its regression-corpus replay.

- :func:`budget` — example counts: a bounded CI budget, or ``FUZZ_EXAMPLES`` (``make fuzz``).
- :func:`time_limit` — an in-process per-input time limit (SIGALRM raises :class:`Hang`,
  a BaseException so that no ``except Exception`` in the code under test can swallow
  it; a faulthandler backstop kills the run with a traceback if C code never returns).
- :class:`Worker` — a long-lived child process that reads CAD files (OCCT can
  segfault or hang): a crash or a hang there is reported as an outcome, never takes
  pytest down, and the worker is restarted.
- :func:`check_outcome` — the fuzz oracle: a Part / Plan, or a GripselectError whose
  message names the file; anything else fails.
- Writers for meshes (STL binary/ASCII, OBJ, OFF, PLY) and TOML that do not validate,
  so broken data (NaN, bad indices) reaches the readers.
- :data:`STATS` — inputs tried and outcomes per target, printed at the end of the run.
"""

from __future__ import annotations

import contextlib
import faulthandler
import hashlib
import json
import math
import os
import select
import signal
import struct
import subprocess
import sys
import tempfile
import time
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
CORPUS = HERE / "fuzz_corpus"

#: seconds one input may take in-process (read, and plan where planned): a hang is a failure
IN_PROCESS_S = float(os.environ.get("FUZZ_TIME_LIMIT", "10"))
#: seconds one CAD input may take in the worker process
WORKER_S = float(os.environ.get("FUZZ_WORKER_TIME_LIMIT", "20"))
#: ``make fuzz`` sets this: examples per target (the CI budgets are the floor)
LONG = int(os.environ.get("FUZZ_EXAMPLES", "0") or 0)
#: when set, every input that fails is also written here for triage (then minimised
#: and committed to tests/fuzz_corpus/)
SAVE_DIR = os.environ.get("FUZZ_SAVE_DIR")

#: target → Counter of outcomes ("part", "plan:ok", "ReadError", …)
STATS: dict[str, Counter] = defaultdict(Counter)


def budget(ci: int, share: float = 1.0) -> int:
    """Examples for a target: ``ci`` in CI, ``FUZZ_EXAMPLES × share`` (at least ``ci``) in a long run."""
    return max(ci, int(LONG * share)) if LONG else ci


def settings_for(ci: int, share: float = 1.0):
    """Hypothesis settings for one fuzz target: bounded, no deadline (we time inputs
    ourselves), derandomized in CI (reproducible), random in a long run."""
    from hypothesis import HealthCheck, settings

    return settings(
        max_examples=budget(ci, share),
        deadline=None,
        derandomize=not LONG,
        database=None,
        print_blob=True,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
    )


class Hang(BaseException):
    """An input ran over its time limit."""


@contextlib.contextmanager
def time_limit(seconds: float, what: str):
    """Raise :class:`Hang` in the main thread when the block runs over ``seconds``."""
    if seconds <= 0 or not hasattr(signal, "setitimer"):
        yield
        return

    def on_alarm(signum, frame):
        raise Hang(f"{what}: still running after {seconds:g} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    # backstop: C code that never returns to Python cannot see the alarm
    faulthandler.dump_traceback_later(max(60.0, 6 * seconds), exit=True)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
        faulthandler.cancel_dump_traceback_later()


def save_failure(data: bytes, suffix: str, target: str) -> Path | None:
    if not SAVE_DIR:
        return None
    d = Path(SAVE_DIR) / target
    d.mkdir(parents=True, exist_ok=True)
    p = d / (hashlib.sha1(data).hexdigest()[:12] + suffix)
    p.write_bytes(data)
    return p


def names_file(message: str, *paths) -> bool:
    return any(str(p) in message or Path(str(p)).name in message for p in paths if p is not None)


def check_outcome(target: str, path: Path, fn, *, names=None):
    """Run ``fn()`` (read, maybe plan) on the input at ``path`` under the in-process
    time limit and apply the oracle.  Returns the result or the GripselectError."""
    from gripselect.errors import GripselectError, ReadError, LimitError, DeviceError

    names = names or (path,)
    try:
        with time_limit(IN_PROCESS_S, str(path)):
            result = fn()
    except GripselectError as exc:
        STATS[target][type(exc).__name__] += 1
        if isinstance(exc, (ReadError, LimitError, DeviceError)) and not names_file(str(exc), *names):
            _fail(target, path, f"{type(exc).__name__} does not name the file: {exc}")
        return exc
    except BaseException as exc:
        if isinstance(exc, KeyboardInterrupt):
            raise
        STATS[target]["FAILED"] += 1
        saved = save_failure(path.read_bytes(), path.suffix, target) if path.exists() else None
        if saved:
            sys.stderr.write(f"\nfuzz: saved failing input to {saved}\n")
        raise
    STATS[target][outcome_name(result)] += 1
    return result


def outcome_name(result) -> str:
    status = getattr(getattr(result, "selection", None), "status", None)
    if status is not None:
        return f"plan:{status}"
    return type(result).__name__.lower()


def _fail(target, path, message):
    STATS[target]["FAILED"] += 1
    if path.exists():
        save_failure(path.read_bytes(), path.suffix, target)
    raise AssertionError(message)


# -- the CAD worker -----------------------------------------------------------------------------

_WORKER_CODE = r"""
import json, os, sys, traceback
resp = os.fdopen(int(sys.argv[1]), "w", buffering=1)
from gripselect.errors import GripselectError
from gripselect.readers import read_part
import gripselect.readers.step  # load OCP now, not inside the first input's time
resp.write(json.dumps({"ready": True}) + "\n")
for line in sys.stdin:
    req = json.loads(line)
    try:
        part = read_part(req["path"], **req.get("kw", {}))
        res = {"outcome": "part", "faces": len(part.faces)}
        if req.get("plan"):
            from gripselect import plan
            p = plan(part, gripper=req["gripper"], vise=req["vise"], rest_on=req.get("rest_on"))
            res = {"outcome": "plan:" + p.selection.status, "faces": len(part.faces)}
    except GripselectError as exc:
        res = {"outcome": "error", "type": type(exc).__name__, "message": str(exc)}
    except BaseException as exc:
        res = {"outcome": "bug", "type": type(exc).__name__, "message": str(exc), "traceback": traceback.format_exc()}
    resp.write(json.dumps(res) + "\n")
"""


class Worker:
    """A child Python that reads (and plans) part files on request, one JSON line each.

    ``run`` returns the child's answer, or ``{"outcome": "crash"}`` (the child died: a
    segfault in OCCT) or ``{"outcome": "hang"}`` (no answer within the time limit; the
    child is killed).  Either way the next ``run`` starts a fresh child."""

    def __init__(self):
        self.proc: subprocess.Popen | None = None
        self.log = None
        self.rfd = -1
        self.buf = b""
        self.starts = 0

    def start(self) -> None:
        r, w = os.pipe()
        self.log = tempfile.TemporaryFile()
        self.proc = subprocess.Popen(
            [sys.executable, "-c", _WORKER_CODE, str(w)], stdin=subprocess.PIPE, stdout=self.log,
            stderr=subprocess.STDOUT, pass_fds=(w,), text=True,
            start_new_session=True,  # its own process group: a hang kills the reader's children too
        )
        os.close(w)
        self.rfd, self.buf = r, b""
        self.starts += 1
        ready = self._readline(180.0)
        if ready is None or not json.loads(ready).get("ready"):
            raise RuntimeError(f"the fuzz worker did not start: {self._log_tail()}")

    def _readline(self, timeout: float) -> str | None:
        """The next line from the child, None at end of file; TimeoutError after ``timeout``."""
        deadline = time.monotonic() + timeout
        while b"\n" not in self.buf:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError
            ready, _, _ = select.select([self.rfd], [], [], left)
            if not ready:
                continue
            chunk = os.read(self.rfd, 65536)
            if not chunk:
                return None
            self.buf += chunk
        line, self.buf = self.buf.split(b"\n", 1)
        return line.decode()

    def _log_tail(self, n: int = 2000) -> str:
        if self.log is None:
            return ""
        self.log.seek(0)
        return self.log.read().decode("utf-8", "replace")[-n:]

    def run(self, path: Path, timeout: float = WORKER_S, **request) -> dict:
        if self.proc is None or self.proc.poll() is not None:
            self.stop()
            self.start()
        t0 = time.monotonic()
        self.proc.stdin.write(json.dumps({"path": str(path), **request}) + "\n")
        self.proc.stdin.flush()
        try:
            line = self._readline(timeout)
        except TimeoutError:
            self._kill()
            out = {"outcome": "hang", "seconds": time.monotonic() - t0, "log": self._log_tail()}
            self.stop()
            return out
        if line is None:
            rc = self.proc.wait()
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            out = {"outcome": "crash", "returncode": rc, "log": self._log_tail()}
            self.stop()
            return out
        out = json.loads(line)
        out["seconds"] = time.monotonic() - t0
        return out

    def _kill(self) -> None:
        """Kill the worker and every process it started (its process group)."""
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.proc.wait()

    def stop(self) -> None:
        if self.proc is not None:
            if self.proc.poll() is None:
                try:
                    self.proc.stdin.close()
                    self.proc.wait(timeout=30)
                except (OSError, subprocess.TimeoutExpired):
                    self._kill()
            try:  # stray grandchildren (a reader's fork) go with it
                os.killpg(self.proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            self.proc = None
        if self.rfd >= 0:
            os.close(self.rfd)
            self.rfd = -1
        if self.log is not None:
            self.log.close()
            self.log = None


def check_worker_outcome(target: str, path: Path, out: dict) -> dict:
    """The fuzz oracle for an answer of the :class:`Worker`."""
    kind = out["outcome"]
    if kind == "error":
        STATS[target][out["type"]] += 1
        if out["type"] in ("ReadError", "LimitError") and not names_file(out["message"], path):
            _fail(target, path, f"{out['type']} does not name the file: {out['message']}")
        return out
    if kind == "part" or kind.startswith("plan:"):
        STATS[target][kind] += 1
        return out
    STATS[target]["FAILED"] += 1
    saved = save_failure(path.read_bytes(), path.suffix, target) if path.exists() else None
    detail = {
        "crash": lambda: f"the reader crashed the process (return code {out.get('returncode')}); log:\n{out.get('log', '')}",
        "hang": lambda: f"no result after {out.get('seconds', 0):.1f} s (limit {WORKER_S:g} s); log:\n{out.get('log', '')}",
        "bug": lambda: f"{out.get('type')} (not a GripselectError): {out.get('message')}\n{out.get('traceback', '')}",
    }[kind]()
    raise AssertionError(f"{path}{' (saved to ' + str(saved) + ')' if saved else ''}: {detail}")


# -- writers that do not validate -------------------------------------------------------------------


def _num(x: float) -> str:
    return repr(float(x))


def write_mesh(V, F, fmt: str) -> bytes:
    """Bytes of a mesh in ``fmt`` (stl, stl_ascii, obj, off, ply), written as given: NaN
    coordinates, out-of-range indices and degenerate triangles are kept."""
    V = np.asarray(V, dtype=float).reshape(-1, 3)
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    if fmt == "stl":
        out = [b"fuzz".ljust(80, b" "), struct.pack("<I", len(F))]
        for tri in F:
            pts = [V[i] if 0 <= i < len(V) else np.full(3, np.nan) for i in tri]
            out.append(struct.pack("<12fH", 0.0, 0.0, 0.0, *np.concatenate(pts).astype(np.float32).tolist(), 0))
        return b"".join(out)
    if fmt == "stl_ascii":
        lines = ["solid fuzz"]
        for tri in F:
            lines.append(" facet normal 0 0 0\n  outer loop")
            for i in tri:
                p = V[i] if 0 <= i < len(V) else (math.nan,) * 3
                lines.append("   vertex " + " ".join(_num(x) for x in p))
            lines.append("  endloop\n endfacet")
        lines.append("endsolid fuzz\n")
        return "\n".join(lines).encode()
    if fmt == "obj":
        lines = ["v " + " ".join(_num(x) for x in p) for p in V]
        lines += ["f " + " ".join(str(int(i) + 1) for i in tri) for tri in F]
        return ("\n".join(lines) + "\n").encode()
    if fmt == "off":
        lines = ["OFF", f"{len(V)} {len(F)} 0"]
        lines += [" ".join(_num(x) for x in p) for p in V]
        lines += ["3 " + " ".join(str(int(i)) for i in tri) for tri in F]
        return ("\n".join(lines) + "\n").encode()
    if fmt == "ply":
        head = ["ply", "format ascii 1.0", f"element vertex {len(V)}", "property float x", "property float y",
                "property float z", f"element face {len(F)}", "property list uchar int vertex_indices", "end_header"]
        lines = head + [" ".join(_num(x) for x in p) for p in V] + ["3 " + " ".join(str(int(i)) for i in tri) for tri in F]
        return ("\n".join(lines) + "\n").encode()
    raise ValueError(fmt)


MESH_SUFFIX = {"stl": ".stl", "stl_ascii": ".stl", "obj": ".obj", "off": ".off", "ply": ".ply"}


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(str(k), ensure_ascii=False)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def toml_dumps(doc: dict) -> str:
    """TOML text of a dict (tables for nested dicts; NaN and inf as TOML's nan/inf)."""
    lines: list[str] = []

    def emit(table: dict, prefix: list[str]) -> None:
        subs = []
        for k, v in table.items():
            if isinstance(v, dict) and v and all(not isinstance(x, dict) or x for x in v.values()):
                subs.append((k, v))
            else:
                lines.append(f"{json.dumps(str(k), ensure_ascii=False)} = {_toml_value(v)}")
        for k, v in subs:
            path = prefix + [k]
            lines.append("")
            lines.append("[" + ".".join(json.dumps(str(p), ensure_ascii=False) for p in path) + "]")
            emit(v, path)

    emit(doc, [])
    return "\n".join(lines) + "\n"


def print_stats(write_line) -> None:
    """One line per fuzz target: inputs tried and outcomes."""
    if not STATS:
        return
    write_line("")
    write_line("fuzz inputs tried per target" + (f" (FUZZ_EXAMPLES={LONG})" if LONG else " (CI budget)") + ":")
    total = 0
    for target in sorted(STATS):
        c = STATS[target]
        n = sum(c.values())
        total += n
        write_line(f"  {target:<22} {n:>6}  " + ", ".join(f"{k} {v}" for k, v in c.most_common()))
    write_line(f"  {'total':<22} {total:>6}")
