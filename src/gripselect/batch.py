"""Catalogs: plan many parts, on one machine or on a dask.distributed cluster.

:func:`run_batch` finds the part files under its inputs, plans each one in a separate
worker process, and appends one JSON record per part to a JSONL file as soon as the
part is done (``docs/batch.md`` documents the record).  The worker processes are the
unit of isolation:

- **Crashes.**  OCCT can kill the process that reads a corrupt STEP file (SIGSEGV).  A
  part is planned in a worker process, never in the batch's own process; a worker that
  dies is recorded as ``crashed`` (with its signal and the tail of its stderr) and a new
  worker takes its place.
- **Time.**  The parent kills a worker (its whole process group, so a reader's own
  child goes too) that spends more than ``timeout_s`` on one part: ``timeout``.
- **Memory.**  Each worker caps its own address space with ``RLIMIT_AS`` at
  ``memory_mb`` MiB (Linux).  An allocation beyond it raises ``MemoryError`` in Python
  (or ``Standard_OutOfMemory`` / ``std::bad_alloc`` in OCCT): ``memory``, and the worker
  is replaced.  The cap counts the whole address space, including the ≈ 1.2 GiB that
  Python, NumPy, trimesh and OCP map at start.
- **Nothing is lost.**  The parent appends and flushes each record when its part ends,
  so a crash of the parent itself loses at most the parts in flight; a rerun skips
  every part whose content hash (sha256) and settings hash are already in the output.

Backends: a pool of ``jobs`` long-lived worker processes on this machine (the default),
or ``scheduler="tcp://host:port"``: one dask task per part, each task running its part
in a worker process of the same kind next to the dask worker (so a segfault kills that
process, not the dask worker), with the same limits and the same records.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import errno
import hashlib
import json
import math
import os
import re
import socket
import stat
import sys
import tempfile
import threading
import time
from collections import Counter, deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Iterator, Mapping, Sequence

from . import __version__
from .errors import GripselectError, LimitError, UsageError

__all__ = [
    "RECORD_SCHEMA",
    "STATUSES",
    "FAILED",
    "DEFAULT_TIMEOUT_S",
    "DEFAULT_MEMORY_MB",
    "Settings",
    "WorkerLimits",
    "BatchSummary",
    "discover",
    "file_sha256",
    "load_done",
    "run_batch",
    "summary_tables",
]

#: the ``schema`` of every record
RECORD_SCHEMA = "gripselect.batch/1"
#: every status a record can have; the first three are plans, the rest are failures
STATUSES = ("ok", "no_clamp", "no_grip", "no_handover", "error", "timeout", "memory", "crashed")
#: statuses of parts that were not planned
FAILED = ("error", "timeout", "memory", "crashed")
#: seconds one part may take in a worker (read and plan)
DEFAULT_TIMEOUT_S = 300.0
#: MiB of address space per worker (RLIMIT_AS); a worker maps ≈ 1.2 GiB at start
DEFAULT_MEMORY_MB = 4096
#: a worker whose address space at start leaves less than this under the cap refuses to start
_MEMORY_HEADROOM_MB = 256
#: seconds a worker may take to start (imports: ≈ 1 s, ≈ 2.5 s with OCP)
_START_TIMEOUT_S = 120.0
#: a batch gives up when this many workers in a row die before they are ready
_MAX_START_FAILURES = 3
#: single-threaded numerics in workers: the batch is parallel across parts
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")
_CAD_SUFFIXES = (".step", ".stp", ".p21", ".iges", ".igs", ".brep", ".brp")


# -- settings ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Settings:
    """The planning options of a batch: the same as ``gripselect plan``'s, for every part.

    Device and setup files are kept as absolute paths, so that workers on other
    machines (which must see the same paths) and in other folders find them.
    """

    gripper: str | None = None
    vise: str | None = None
    setup: str | None = None
    rest_on: str | None = None
    expose: tuple[str, ...] = ()
    scoring: str = "default"
    units: str | None = None
    material: str | None = None
    density: float | None = None
    approach_step: float = 15.0
    table_clearance: float = 2.0
    geometry: bool = True
    #: best-first posing (``gripselect.plan(posing=…)``): auto, all or best
    posing: str = "auto"
    #: the hand-over test and its clearance, the least contact width (``gripselect.plan``'s
    #: ``handover``, ``handover_clearance``, ``min_contact_width``); None: the defaults
    handover: str | None = None
    handover_clearance: float | None = None
    min_contact_width: float | None = None
    #: reading limits (``gripselect.limits``); None: the environment's or the defaults.
    #: They decide whether a part is read, not its plan, so they are not in the settings hash.
    max_faces: int | None = None
    max_file_mb: float | None = None

    def __post_init__(self):
        from .arguments import one_or_many

        object.__setattr__(self, "expose", one_or_many("Settings.expose", self.expose))
        # paths made absolute; a value of another type is left for validate() to name
        for name in ("gripper", "vise", "setup"):
            value = getattr(self, name)
            if (isinstance(value, (str, os.PathLike)) and "\0" not in os.fspath(value)
                    and (name == "setup" or _is_path_like(value)) and os.path.exists(value)):
                object.__setattr__(self, name, str(Path(value).resolve()))

    def to_dict(self) -> dict:
        """The options as given (JSON-able); a record's ``options``."""
        d = dataclasses.asdict(self)
        d["expose"] = list(self.expose)
        return d

    @classmethod
    def from_dict(cls, d: Mapping) -> "Settings":
        return cls(**{k: (tuple(v) if k == "expose" else v) for k, v in d.items()})

    def validate(self) -> dict:
        """Load the devices and the setup, check names and numbers; return what was loaded
        as plain data (the input of :meth:`digest`).  Raises a GripselectError."""
        from .devices import MATERIALS, load_gripper, load_setup, load_vise
        from .score import SCORERS

        from .arguments import number, one_or_many

        for name in ("gripper", "vise", "setup", "rest_on", "units", "material"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, (str, os.PathLike)):
                raise UsageError(f"Settings.{name}: expected a name or a path (a string), found {value!r} "
                                 f"({type(value).__name__})")
        one_or_many("Settings.expose", self.expose)
        number("Settings.density", self.density, low=0.0, high=30000.0, unit="kg/m³", low_open=True)
        number("Settings.approach_step", self.approach_step, low=0.0, high=180.0, unit="deg", allow_none=False,
               low_open=True)
        number("Settings.table_clearance", self.table_clearance, low=0.0, high=1000.0, unit="mm", allow_none=False)
        if not isinstance(self.geometry, bool):
            raise UsageError(f"Settings.geometry: expected True or False, found {self.geometry!r}")
        if not isinstance(self.posing, str) or self.posing not in ("auto", "all", "best"):
            raise UsageError(f"unknown posing {self.posing!r}; choose one of auto, all, best")
        if self.scoring not in SCORERS:
            raise UsageError(f"unknown scoring {self.scoring!r}; choose one of {', '.join(SCORERS)}")
        from .handover import HANDOVER_MODES

        if self.handover is not None and self.handover not in HANDOVER_MODES:
            raise UsageError(f"unknown handover {self.handover!r}; choose one of {', '.join(HANDOVER_MODES)}")
        for name in ("handover_clearance", "min_contact_width"):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))
                                      or not 0 <= value <= 1e9 or (isinstance(value, float) and math.isnan(value))):
                shown = value if not isinstance(value, int) or abs(value) < 10**30 else "a huge integer"
                raise UsageError(f"{name} must be a finite length in mm, at least 0 (and at most 1e9), found {shown!r}")
        for name in ("max_faces", "max_file_mb"):  # checked as Limits checks them
            from .limits import Limits

            Limits(**{name: getattr(self, name)})
        if self.material is not None and self.material not in MATERIALS:
            raise UsageError(f"unknown material {self.material!r}; known: {', '.join(sorted(MATERIALS))}")
        if self.density is not None and not (0 < self.density <= 30000):
            raise UsageError(f"--density must be a positive density in kg/m³ (at most 30000), found {self.density!r}")
        setup = load_setup(self.setup) if self.setup is not None else None
        gripper = load_gripper(self.gripper) if self.gripper is not None else (setup.gripper if setup else None)
        vise = load_vise(self.vise) if self.vise is not None else (setup.vise if setup else None)
        if gripper is None and vise is None:
            raise UsageError("give a gripper, a vise or both (or a setup that names them)")
        loaded = {
            "gripper": _device_data(gripper),
            "vise": _device_data(vise),
            "setup": None,
        }
        if setup is not None:
            loaded["setup"] = {
                "rest_on": setup.rest_on, "expose": list(setup.expose), "yaw_deg": setup.yaw_deg,
                "position_mm": list(setup.position_mm), "material": setup.material, "density": setup.density,
                "acceleration": setup.acceleration, "handover_clearance": setup.handover_clearance,
            }
        return loaded

    def digest(self, loaded: Mapping | None = None) -> str:
        """sha256 (hex) of everything that decides a plan besides the part: the gripselect
        version, the devices' and setup's *contents* (not their paths) and the options."""
        loaded = self.validate() if loaded is None else loaded
        opts = self.to_dict()
        for name in ("gripper", "vise", "setup", "max_faces", "max_file_mb"):
            opts.pop(name)
        doc = {"gripselect": __version__, "loaded": loaded, "options": opts}
        text = json.dumps(doc, sort_keys=True, separators=(",", ":"), default=str)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _is_path_like(value) -> bool:
    from .devices import builtin_devices

    return os.fspath(value) not in builtin_devices()


def _device_data(dev) -> dict | None:
    if dev is None:
        return None
    d = dict(dev.summary())
    d.pop("source", None)  # a device moved to another folder is the same device
    return d


@dataclass(frozen=True)
class WorkerLimits:
    """Per-part limits: seconds (None: none) and MiB of address space per worker (None: none)."""

    timeout_s: float | None = DEFAULT_TIMEOUT_S
    memory_mb: float | None = DEFAULT_MEMORY_MB

    def to_dict(self) -> dict:
        return {"timeout_s": self.timeout_s, "memory_mb": self.memory_mb}


# -- discovery and hashing -------------------------------------------------------------------------


def discover(inputs: Iterable[str | Path], suffixes: Iterable[str] | None = None) -> list[Path]:
    """The part files named by ``inputs``: files as given, folders searched recursively.

    In folders, regular files whose suffix (case-insensitive) is a known format are
    taken, in sorted order; hidden files and folders (``.name``) are skipped and
    symbolic links to folders are not followed.  A file named explicitly is taken
    whatever its suffix (an unknown one becomes an ``error`` record).  Duplicates
    (the same file reached twice) are dropped.  UsageError for an input that does not exist.
    """
    if suffixes is None:
        from .readers import FORMATS

        suffixes = FORMATS
    wanted = {s.lower() for s in suffixes}
    out: list[Path] = []
    seen: set[str] = set()

    def add(p: Path) -> None:
        key = os.path.realpath(p)
        if key not in seen:
            seen.add(key)
            out.append(p)

    for inp in inputs:
        p = Path(inp)
        if not os.path.lexists(p):
            raise UsageError(f"{inp}: no such file or folder")
        if p.is_dir():
            for root, dirs, files in os.walk(p):
                dirs[:] = sorted(d for d in dirs if not d.startswith("."))
                for name in sorted(files):
                    if name.startswith(".") or Path(name).suffix.lower() not in wanted:
                        continue
                    f = Path(root) / name
                    try:
                        if stat.S_ISREG(f.stat().st_mode):
                            add(f)
                    except OSError:
                        add(f)  # a dangling link: its record says why it cannot be read
        else:
            add(p)
    return out


def file_sha256(path: str | Path) -> str:
    """sha256 (hex) of a file's content.  OSError if it cannot be read, or is not a
    regular file (a pipe would block the batch before any worker starts)."""
    st = os.stat(path)
    if not stat.S_ISREG(st.st_mode):
        kind = "a pipe (FIFO)" if stat.S_ISFIFO(st.st_mode) else "a device" if stat.S_ISCHR(st.st_mode) else "not a file"
        raise OSError(errno.EINVAL, f"not a regular file ({kind})")
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _unreadable(display: str, exc: OSError) -> str:
    """A part that cannot be hashed, in the input gate's words where it has them (a pipe,
    a device, a folder, a link loop, a dangling link), as ``plan`` says it."""
    from .gate import check_regular

    try:
        check_regular(display, "part file", GripselectError)
    except GripselectError as gate:
        return str(gate)
    return f"{display}: cannot read the file ({exc.strerror or exc})"


# -- the output file and resuming ------------------------------------------------------------------


@dataclass
class _Known:
    """What a summary needs of one record (the plan itself is not kept)."""

    path: str
    status: str
    reasons: tuple[str, ...]
    seconds: float


def _reasons(record: Mapping) -> tuple[str, ...]:
    """Why a part was not planned, as one stable code: the deciding reason
    (:func:`gripselect.summary.deciding_reason`: the first failure of the infeasible
    device's best refused candidate, ``interference``, ``no_candidates``), the error's
    type, or the signal of a crash.  () for a part planned ok."""
    from .summary import deciding_reason

    why = deciding_reason(record)
    return (str(why["code"]),) if why else ()


def iter_records(lines):
    """The records of a batch output's lines, in order: a record dict, or None for a line
    that is not one (cut short by a crash, or another file's); blank lines are skipped."""
    for line in lines:
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except (ValueError, RecursionError):  # RecursionError: brackets nested too deeply
            yield None
            continue
        yield rec if isinstance(rec, dict) and rec.get("schema") == RECORD_SCHEMA else None


def load_done(output: str | Path, *, retry_failed: bool = False) -> tuple[dict[tuple[str, str, str], _Known], int]:
    """The records already in ``output``: (path, sha256, settings) → what the summary
    needs, and the number of lines that are not records (e.g. a line cut short by a crash).
    A later record of the same key replaces an earlier one.

    retry_failed : leave out records whose status is a failure (error, timeout, memory,
        crashed), so that those parts are planned again.
    """
    done: dict[tuple[str, str, str], _Known] = {}
    bad = 0
    p = Path(output)
    if not p.exists():
        return done, 0
    with open(p, "r", encoding="utf-8", errors="replace") as fh:
        for rec in iter_records(fh):
            if rec is None:
                bad += 1
                continue
            key = (str(rec.get("path")), rec.get("sha256"), rec.get("settings"))
            if not all(key):
                continue  # a file that could not be read: never done
            if retry_failed and rec.get("status") in FAILED:
                done.pop(key, None)
                continue
            done[key] = _Known(str(rec.get("path")), str(rec.get("status")), _reasons(rec),
                                           float(rec.get("seconds") or 0.0))
    return done, bad


def _check_output(path: Path, inputs) -> None:
    """Refuse an output that would overwrite or append to anything but a batch's own
    JSONL: one of the inputs, a file that is not JSONL records, or a non-regular file."""
    try:
        target = path.resolve()
    except (OSError, RuntimeError) as exc:
        if isinstance(exc, RuntimeError) or getattr(exc, "errno", None) == errno.ELOOP:  # Python < 3.13: a loop
            raise UsageError(f"-o {path}: a symbolic link loop, not a .jsonl file for the records") from None
        raise UsageError(f"-o {path}: cannot resolve the path ({exc})") from None
    for p in inputs:
        try:
            same = Path(p).resolve() == target
        except (OSError, RuntimeError):
            same = False
        if same:
            raise UsageError(f"-o {path} is one of the parts to plan; give a new .jsonl file for the records")
    if not os.path.lexists(path):
        return
    if os.path.islink(path) and not os.path.exists(path):
        try:
            os.stat(path)
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise UsageError(f"-o {path}: a symbolic link loop, not a .jsonl file for the records") from None
        return  # a dangling link: the records are written where it points, a new file
    if not path.is_file():
        from .gate import check_regular

        check_regular(path, ".jsonl file for the records", lambda m: UsageError(f"-o {m}"))
        raise UsageError(f"-o {path} is not a regular file; give a .jsonl file for the records")
    try:
        with open(path, "rb") as fh:
            head = fh.read(65536)
    except OSError as exc:
        raise UsageError(f"cannot read {path}: {exc.strerror or exc}") from None
    first = next((line for line in head.splitlines() if line.strip()), None)
    if first is None:
        return  # empty: a new output
    try:
        doc = json.loads(first)
    except (ValueError, RecursionError):  # RecursionError: brackets nested too deeply
        doc = None
    # a crash in the middle of the first record leaves its start
    cut_short = doc is None and re.match(rb'\s*\{\s*"schema"\s*:\s*"gripselect\.', first) is not None
    if not cut_short and (not isinstance(doc, dict) or "status" not in doc):
        raise UsageError(f"-o {path} exists and is not a batch's JSONL records (its first line is not a record); "
                         "give a new file, it is never appended to")


class _Output:
    """The JSONL output: appended, one flushed line per record, locked against a second batch."""

    def __init__(self, path: Path):
        self.path = path
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self.fh = open(path, "a+b")
        except OSError as exc:
            raise UsageError(f"cannot write {path}: {exc.strerror or exc}") from None
        try:
            import fcntl

            fcntl.flock(self.fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:  # pragma: no cover - not POSIX
            pass
        except OSError:
            self.fh.close()
            raise UsageError(f"{path} is being written by another batch") from None
        # a line cut short by a crash must not swallow the next record
        self.fh.seek(0, os.SEEK_END)
        if self.fh.tell() > 0:
            self.fh.seek(-1, os.SEEK_END)
            if self.fh.read(1) != b"\n":
                self.fh.write(b"\n")
        self.fh.flush()

    def write(self, record: Mapping) -> None:
        try:
            text = json.dumps(record, allow_nan=False, separators=(",", ":"))
        except (TypeError, ValueError) as exc:
            record = dict(record, status="error", plan=None, error_type="internal",
                          error=f"the plan could not be written as JSON ({type(exc).__name__}: {exc})")
            text = json.dumps(record, allow_nan=False, separators=(",", ":"), default=str)
        self.fh.write(text.encode("utf-8") + b"\n")
        self.fh.flush()

    def close(self) -> None:
        self.fh.close()


# -- the worker process ----------------------------------------------------------------------------


def _warm(cad: bool) -> None:
    """Import what planning needs before the first part, so that it is not charged to a part."""
    import importlib

    for name in ("gripselect.planner", "gripselect.readers.flatfile", "gripselect.collision", "gripselect.raycast",
                 "gripselect.poses", "gripselect.constraints", "gripselect.contacts", "gripselect.mechanics",
                 "gripselect.score", "gripselect.world", "gripselect.report.jsonout", "shapely", "trimesh",
                 "scipy.spatial", "fcl"):
        try:
            importlib.import_module(name)
        except ImportError:
            pass
    if cad:
        try:
            importlib.import_module("gripselect.readers.step")
        except Exception:  # the CAD reader is optional here: its parts fail with their own error
            pass


def _address_space_mb() -> float:
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmSize:"):
                    return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return 0.0


def _set_memory_limit(memory_mb: float | None) -> str | None:
    """Cap this process's address space; a message if the cap cannot work."""
    if not memory_mb:
        return None
    try:
        import resource
    except ImportError:  # pragma: no cover - not POSIX
        return None
    now = _address_space_mb()
    if now and now + _MEMORY_HEADROOM_MB > memory_mb:
        return (f"--memory-limit {memory_mb:g} MiB is too low: a worker already maps {now:.0f} MiB of address space "
                f"when it starts (Python, NumPy, trimesh, OCP); give at least {now + _MEMORY_HEADROOM_MB + 512:.0f} MiB")
    limit = int(memory_mb * 1024 * 1024)
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    if hard != resource.RLIM_INFINITY and hard < limit:
        limit = hard
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    return None


def _write_reports(result, reports: Mapping[str, str] | None, out: dict) -> None:
    """Write the part's HTML report and PNG picture (``reports``: {"html": path, "png":
    path}) for the plan ``result``; put the paths written in ``out["reports"]`` and any
    failure in ``out["report_error"]`` (the plan stands either way)."""
    if not reports or result is None:
        return
    from .report.html import write_html, write_png

    written = {}
    try:
        for kind, writer in (("html", write_html), ("png", write_png)):
            if reports.get(kind):
                writer(result, reports[kind])
                written[kind] = reports[kind]
    except MemoryError:
        raise
    except Exception as exc:  # a report that cannot be drawn must not lose the plan
        out["report_error"] = f"{type(exc).__name__}: {exc}"
    out["reports"] = written or None


def _plan_part(path: str, options: Mapping, reports: Mapping[str, str] | None = None,
               out: dict | None = None) -> tuple[str, dict, dict]:
    """Plan one part in this process: (status, the plan/1 dict (or plans/1), timings).
    With ``reports`` ({"html": path, "png": path}) also write the report and picture of
    the plan (for ``--rest-on all``: the first stable pose with status ok, else the
    first), noting the paths in ``out``."""
    out = {} if out is None else out
    from .planner import plan, plan_all
    from .poses import GraspOptions
    from .readers import read_part
    from .report.jsonout import plan_to_dict

    s = Settings.from_dict(options)
    kwargs = dict(gripper=s.gripper, vise=s.vise, setup=s.setup, expose=list(s.expose), scoring=s.scoring,
                  geometry=s.geometry, material=s.material, density=s.density, handover=s.handover,
                  handover_clearance=s.handover_clearance, min_contact_width=s.min_contact_width,
                  suggest=False,  # the other-vise suggestion is one plan per built-in vise
                  grasp_options=GraspOptions(approach_step_deg=s.approach_step, table_clearance=s.table_clearance))
    rest = s.rest_on
    read_kwargs = {}
    if s.max_faces is not None or s.max_file_mb is not None:
        from .limits import Limits

        read_kwargs["limits"] = Limits.from_env().with_overrides(max_faces=s.max_faces, max_file_mb=s.max_file_mb)
    kwargs.update(read_kwargs, posing=s.posing)
    if rest is None and s.setup is not None:
        from .devices import load_setup

        rest = load_setup(s.setup).rest_on
    if rest == "all":
        t0 = time.perf_counter()
        part = read_part(path, units=s.units, **read_kwargs)
        total = time.perf_counter() - t0
        inner = dict(part.meta.get("timings", {}))
        timings = {"read": inner.get("read", total - inner.get("faces", 0.0)), "faces": inner.get("faces", 0.0)}
        kwargs.pop("limits", None)
        plans = plan_all(part, **kwargs)
        for p in plans:
            for k, v in p.timings.items():
                if k not in ("read", "faces"):
                    timings[k] = timings.get(k, 0.0) + v
        statuses = [p.selection.status for p in plans]
        status = "ok" if "ok" in statuses else (statuses[0] if statuses else "no_grip")
        if plans:
            _write_reports(plans[statuses.index(status)] if status in statuses else plans[0], reports, out)
        return status, {"schema": "gripselect.plans/1", "plans": [plan_to_dict(p) for p in plans]}, timings
    result = plan(path, rest_on=s.rest_on, units=s.units, **kwargs)
    doc = plan_to_dict(result)
    _write_reports(result, reports, out)
    return result.selection.status, doc, dict(result.timings)


def _run_task(task: Mapping) -> dict:
    """One part, caught: the worker's reply."""
    import gc
    import traceback

    t0 = time.perf_counter()
    c0 = time.process_time()
    out: dict = {"op": "result", "id": task["id"], "status": "error", "error": None, "error_type": None,
                 "plan": None, "timings": None, "restart": False}
    try:
        if not task.get("sha256"):
            try:
                out["sha256"] = file_sha256(task["path"])
            except OSError:
                pass  # the reader names what is wrong with the file
        status, doc, timings = _plan_part(task["path"], task["options"], task.get("reports"), out)
        out.update(status=status, plan=doc, timings=timings)
    except MemoryError:
        gc.collect()
        out.update(status="memory", error_type="LimitError", restart=True,
                   error=str(LimitError(f"ran out of memory (MemoryError) under the worker's limit of "
                                        f"{task.get('memory_mb') or 'no'} MiB of address space")))
    except GripselectError as exc:
        out.update(error=str(exc), error_type=type(exc).__name__)
    except Exception as exc:  # a bug, or an OCCT exception that escaped the reader
        name = type(exc).__name__
        if "OutOfMemory" in name or "bad_alloc" in str(exc):
            out.update(status="memory", error_type="LimitError", restart=True,
                       error=str(LimitError(f"ran out of memory ({name}) under the worker's limit of "
                                            f"{task.get('memory_mb') or 'no'} MiB of address space")))
        else:
            out.update(error=f"internal error: {name}: {exc}", error_type=f"internal:{name}",
                       traceback=traceback.format_exc(limit=20)[-4000:])
    out["seconds"] = time.perf_counter() - t0
    out["cpu_seconds"] = time.process_time() - c0
    return out


def _die_with_parent(parent: int | None) -> None:
    """The kernel kills this worker when the batch that started it dies (see
    :func:`gripselect.isolation.die_with_parent`)."""
    from .isolation import die_with_parent

    die_with_parent(parent)


def _worker_main(fd: int, memory_mb: float | None, cad: bool, parent: int | None = None) -> None:
    """Entry of a worker process: ready, then one part per message until EOF or None."""
    from multiprocessing.connection import Connection

    _die_with_parent(parent)
    conn = Connection(fd)
    _warm(cad)
    problem = _set_memory_limit(memory_mb)
    conn.send({"op": "ready", "pid": os.getpid(), "host": socket.gethostname(), "vm_mb": _address_space_mb(),
               "error": problem})
    if problem:
        return
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        reply = _run_task(task)
        try:
            conn.send(reply)
        except (BrokenPipeError, OSError):
            return
        except MemoryError:  # the plan fits, its pickle does not
            conn.send(dict(reply, status="memory", plan=None, timings=None, error_type="LimitError", restart=True,
                           error=str(LimitError("ran out of memory sending the plan, under the worker's limit of "
                                                f"{task.get('memory_mb') or 'no'} MiB of address space"))))
            return
        except Exception as exc:  # the plan cannot be pickled: say so instead of dying
            conn.send(dict(reply, status="error", plan=None, error_type="internal",
                           error=f"internal error: the result could not be sent ({type(exc).__name__}: {exc})"))
        if reply.get("restart"):
            return


def _signal_name(returncode: int | None) -> str:
    from .isolation import signal_name

    return signal_name(returncode)


_MEMORY_MARKS = ("MemoryError", "bad_alloc", "Cannot allocate memory", "out of memory", "Standard_OutOfMemory")


class _Worker:
    """A worker process and the parent's end of its socket."""

    def __init__(self, limits: WorkerLimits, cad: bool):
        import subprocess
        from multiprocessing.connection import Connection

        import gripselect

        self.limits = limits
        parent_sock, child_sock = socket.socketpair()
        log_fd, self.log_path = tempfile.mkstemp(prefix="gripselect-worker-", suffix=".log")
        os.close(log_fd)
        env = dict(os.environ)
        for var in _THREAD_VARS:
            env.setdefault(var, "1")
        root = str(Path(gripselect.__file__).resolve().parents[1])
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        fd = child_sock.fileno()
        code = (f"from gripselect.batch import _worker_main; "
                f"_worker_main({fd}, {limits.memory_mb!r}, {cad!r}, {os.getpid()!r})")
        log = open(self.log_path, "ab")  # O_APPEND: the parent may truncate it between parts
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-c", code], pass_fds=(fd,), env=env, stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL, stderr=log, start_new_session=True, close_fds=True,
            )
        except BaseException:
            parent_sock.close()
            try:
                os.unlink(self.log_path)
            except OSError:
                pass
            raise
        finally:
            log.close()
            child_sock.close()
        self.conn = Connection(os.dup(parent_sock.fileno()))
        parent_sock.close()
        self.started = time.monotonic()
        self.ready = False
        self.task: dict | None = None
        self.t0 = 0.0
        self.pid = self.proc.pid
        self.host = socket.gethostname()

    # -- lifecycle
    def on_ready(self, msg: Mapping) -> None:
        if msg.get("error"):
            self.kill()
            raise UsageError(msg["error"])
        self.ready = True
        self.host = msg.get("host", self.host)

    def send(self, task: dict) -> None:
        try:
            os.truncate(self.log_path, 0)
        except OSError:
            pass
        self.task = task
        self.t0 = time.monotonic()
        self.conn.send(dict(task, memory_mb=self.limits.memory_mb))

    def overdue(self, now: float) -> bool:
        t = self.limits.timeout_s
        return self.task is not None and bool(t) and now - self.t0 > t

    def kill(self) -> None:
        from .isolation import kill_group

        kill_group(self.proc.pid)
        try:
            self.proc.wait(timeout=10)
        except Exception:
            pass
        self.close()

    def stop(self) -> None:
        """Ask the worker to exit (it ends after its current part); kill it if it lingers."""
        try:
            self.conn.send(None)
        except Exception:
            pass
        try:
            self.proc.wait(timeout=5)
        except Exception:
            pass
        self.kill()

    def close(self) -> None:
        try:
            self.conn.close()
        except Exception:
            pass
        try:
            os.unlink(self.log_path)
        except OSError:
            pass

    def stderr_tail(self, n: int = 1500) -> str:
        try:
            with open(self.log_path, "rb") as fh:
                fh.seek(0, os.SEEK_END)
                size = fh.tell()
                fh.seek(max(0, size - n))
                return fh.read().decode("utf-8", "replace").strip()
        except OSError:
            return ""

    # -- results a dead or overdue worker leaves
    def timeout_reply(self) -> dict:
        assert self.task is not None
        seconds = time.monotonic() - self.t0
        self.kill()
        msg = LimitError(f"planning took longer than the limit of {self.limits.timeout_s:g} s; the worker was killed")
        return {"op": "result", "id": self.task["id"], "status": "timeout", "error": str(msg),
                "error_type": "LimitError", "plan": None, "timings": None, "seconds": seconds}

    def death_reply(self) -> dict:
        assert self.task is not None
        seconds = time.monotonic() - self.t0
        try:
            self.proc.wait(timeout=10)
        except Exception:
            pass
        tail = self.stderr_tail()
        self.kill()
        how = _signal_name(self.proc.returncode)
        last = " | ".join(tail.splitlines()[-4:])
        if any(mark in tail for mark in _MEMORY_MARKS):
            msg = LimitError(f"the worker ran out of memory under its limit of {self.limits.memory_mb or 'no'} MiB "
                             f"of address space and died ({how}): {last}")
            return {"op": "result", "id": self.task["id"], "status": "memory", "error": str(msg),
                    "error_type": "LimitError", "plan": None, "timings": None, "seconds": seconds}
        text = f"the worker process died ({how}) while planning this part"
        if how == "SIGKILL":
            text += " (killed from outside, e.g. by the kernel's out-of-memory killer)"
        if last:
            text += f"; its last words: {last}"
        return {"op": "result", "id": self.task["id"], "status": "crashed", "error": text, "error_type": how,
                "plan": None, "timings": None, "seconds": seconds}

    # -- synchronous use (dask tasks)
    def wait_ready(self) -> None:
        from multiprocessing.connection import wait

        if self.ready:
            return
        if not wait([self.conn], _START_TIMEOUT_S):
            self.kill()
            raise GripselectError(f"a gripselect worker did not start within {_START_TIMEOUT_S:g} s")
        try:
            msg = self.conn.recv()
        except (EOFError, OSError):
            tail = self.stderr_tail()
            self.kill()
            raise GripselectError(f"a gripselect worker died while starting ({_signal_name(self.proc.returncode)}): "
                                  f"{tail[-600:]}") from None
        self.on_ready(msg)

    def run(self, task: dict) -> dict:
        """Plan one part and wait for it, within the time limit."""
        from multiprocessing.connection import wait

        self.wait_ready()
        self.send(task)
        timeout = self.limits.timeout_s or None
        if not wait([self.conn], timeout):
            return self.timeout_reply()
        try:
            reply = self.conn.recv()
        except (EOFError, OSError):
            return self.death_reply()
        self.task = None
        if reply.get("restart"):
            self.stop()
        return reply

    @property
    def alive(self) -> bool:
        # poll(): returncode changes only once the process is reaped, and an idle worker
        # killed from outside (the out-of-memory killer) is reaped by no one else
        return self.proc.poll() is None and not self.conn.closed


# -- backends ----------------------------------------------------------------------------------------


def _local_pool(tasks: Sequence[dict], jobs: int, limits: WorkerLimits, cad: bool) -> Iterator[tuple[dict, dict]]:
    """Run the tasks on ``jobs`` worker processes; yield (task, reply) as each ends."""
    from multiprocessing.connection import wait

    pending = deque(tasks)
    n = max(1, min(jobs, len(tasks)))
    workers: list[_Worker] = []
    start_failures = 0
    try:
        for _ in range(n):  # inside the try: if one cannot start, the others are cleaned up
            workers.append(_Worker(limits, cad))
        while pending or any(w.task is not None for w in workers):
            for i, w in enumerate(workers):
                if w.ready and w.task is None and pending:
                    try:
                        w.send(pending.popleft())
                    except (BrokenPipeError, OSError):
                        pending.appendleft(w.task)  # never started: give it to another worker
                        w.task = None
                        w.kill()
                        workers[i] = _Worker(limits, cad)
            now = time.monotonic()
            waits = [limits.timeout_s - (now - w.t0) for w in workers if w.task is not None and limits.timeout_s]
            timeout = max(0.0, min([0.5, *waits]))
            ready = wait([w.conn for w in workers if not w.conn.closed], timeout)
            for i, w in enumerate(workers):
                if w.conn.closed:
                    workers[i] = _Worker(limits, cad)
                    continue
                if w.conn in ready:
                    try:
                        msg = w.conn.recv()
                    except (EOFError, OSError):
                        if w.task is None:  # died while starting or idle
                            start_failures += 1
                            if start_failures >= _MAX_START_FAILURES:
                                tail = w.stderr_tail()
                                w.kill()
                                raise GripselectError(
                                    f"gripselect workers keep dying before they are ready "
                                    f"({_signal_name(w.proc.returncode)}): {tail[-600:]}")
                            w.kill()
                        else:
                            yield w.task, w.death_reply()
                        workers[i] = _Worker(limits, cad)
                        continue
                    if msg.get("op") == "ready":
                        w.on_ready(msg)
                        start_failures = 0
                        continue
                    task, w.task = w.task, None
                    if task is not None:
                        yield task, dict(msg, worker=f"{w.host}:{w.pid}")
                    if msg.get("restart"):
                        w.stop()
                        workers[i] = _Worker(limits, cad)
                elif w.overdue(time.monotonic()):
                    task = w.task
                    yield task, dict(w.timeout_reply(), worker=f"{w.host}:{w.pid}")
                    workers[i] = _Worker(limits, cad)
                elif not w.ready and time.monotonic() - w.started > _START_TIMEOUT_S:
                    w.kill()
                    raise GripselectError(f"a gripselect worker did not start within {_START_TIMEOUT_S:g} s")
    finally:
        for w in workers:
            if w.task is None and w.ready:
                w.stop()
            else:
                w.kill()


_local = threading.local()


def _dask_task(task: dict, limits: dict, cad: bool) -> dict:
    """A dask task: plan one part in this dask worker's own gripselect worker process
    (one per dask worker thread, kept between tasks, replaced when it dies or overruns)."""
    lim = WorkerLimits(**limits)
    for attempt in (1, 2):
        w = getattr(_local, "worker", None)
        if w is None or not w.alive or w.limits != lim:
            if w is not None:
                w.kill()
            w = _local.worker = _Worker(lim, cad)
        try:
            reply = w.run(task)
            break
        except OSError:  # the worker died between the check and the send: the part never ran
            w.kill()
            _local.worker = None
            if attempt == 2:
                raise
    reply["worker"] = f"{w.host}:{w.pid}"
    if not w.alive:
        _local.worker = None
    return reply


def _dask_pool(tasks: Sequence[dict], scheduler: str, limits: WorkerLimits, cad: bool) -> Iterator[tuple[dict, dict]]:
    """Run the tasks on a dask.distributed cluster; yield (task, reply) as each ends."""
    from .extras import require

    distributed = require("distributed", "cluster", "batch --scheduler")
    Client, as_completed = distributed.Client, distributed.as_completed
    try:
        client = Client(scheduler, timeout="30s")
    except Exception as exc:
        raise UsageError(f"cannot connect to the dask scheduler at {scheduler}: {type(exc).__name__}: {exc}") from None
    try:
        futures = {}
        for task in tasks:
            key = f"gripselect-part-{task['id']}-{(task.get('sha256') or 'nohash')[:12]}-{os.getpid()}"
            fut = client.submit(_dask_task, task, limits.to_dict(), cad, key=key, pure=False, retries=0)
            futures[fut] = task
        for fut in as_completed(futures):
            task = futures[fut]
            try:
                reply = fut.result()
            except Exception as exc:  # the dask worker itself was lost, or the task raised
                reply = {"op": "result", "id": task["id"], "status": "crashed", "plan": None, "timings": None,
                         "error": f"the dask task failed ({type(exc).__name__}: {exc})",
                         "error_type": f"dask:{type(exc).__name__}", "seconds": None}
            yield task, reply
            fut.release()
    finally:
        client.close()


# -- the batch -----------------------------------------------------------------------------------------


@dataclass
class BatchSummary:
    """What a batch did.  ``statuses`` and ``reasons`` count every part of the batch,
    planned now or found in the output; ``planned`` and ``skipped`` say which."""

    output: str
    parts: int
    planned: int
    skipped: int
    statuses: Counter = field(default_factory=Counter)
    reasons: Counter = field(default_factory=Counter)
    seconds: float = 0.0
    malformed_lines: int = 0
    backend: str = "local"
    jobs: int | None = None

    @property
    def failed(self) -> int:
        return sum(self.statuses[s] for s in FAILED)

    @property
    def throughput(self) -> float:
        """Parts planned per second of this run's wall time."""
        return self.planned / self.seconds if self.seconds > 0 else 0.0

    def to_dict(self) -> dict:
        return {
            "output": self.output, "parts": self.parts, "planned": self.planned, "skipped": self.skipped,
            "statuses": {s: self.statuses.get(s, 0) for s in STATUSES},
            "reasons": dict(self.reasons.most_common()), "seconds": self.seconds,
            "throughput_parts_per_s": self.throughput, "malformed_lines": self.malformed_lines,
            "backend": self.backend, "jobs": self.jobs,
        }


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds").replace("+00:00", "Z")


def _record(task: Mapping, reply: Mapping, settings: Settings, digest: str, limits: WorkerLimits,
            full: bool = False) -> dict:
    """The record of one part; its plan compact (gripselect.plan-summary/1) unless ``full``."""
    plan = reply.get("plan")
    if plan is not None and not full:
        from .summary import compact_plan

        plan = compact_plan(plan)
    sha = task.get("sha256") or reply.get("sha256")
    if sha is None and reply.get("status") in FAILED and reply.get("error_type") != "ReadError":
        # the worker died or was killed before it could say (a crash, a timeout): the
        # part is a regular file it could open, hashed here so that a rerun skips it (one
        # within the reading limit: a file over it is an error the rerun tells again)
        from .limits import Limits

        cap = settings.max_file_mb if settings.max_file_mb is not None else Limits.from_env().max_file_mb
        try:
            if cap is None or os.stat(task["path"]).st_size <= cap * 2**20:
                sha = file_sha256(task["path"])
        except OSError:
            pass
    rec = {
        "schema": RECORD_SCHEMA,
        "path": task["display"],
        "sha256": sha,
        "settings": digest,
        "status": reply.get("status", "error"),
        "error": reply.get("error"),
        "error_type": reply.get("error_type"),
        "seconds": round(float(reply["seconds"]), 6) if reply.get("seconds") is not None else None,
        "cpu_seconds": round(float(reply["cpu_seconds"]), 6) if reply.get("cpu_seconds") is not None else None,
        "timings_s": ({k: round(float(v), 6) for k, v in reply["timings"].items()} if reply.get("timings") else None),
        "plan": plan,
        "worker": reply.get("worker"),
        "finished": _now(),
        "options": settings.to_dict(),
        "limits": limits.to_dict(),
        "gripselect_version": __version__,
    }
    if reply.get("traceback"):
        rec["traceback"] = reply["traceback"]
    if task.get("reports") is not None:  # batch --reports
        rec["reports"] = reply.get("reports")
        if reply.get("report_error"):
            rec["report_error"] = reply["report_error"]
    return rec


def _check_batch_arguments(inputs, output, jobs, scheduler, limits, retry_failed, progress, full, reports) -> None:
    """UsageError for an argument of :func:`run_batch` of the wrong type, naming it (a
    scheduler that is not an address string is never handed to dask)."""
    from .arguments import _kind, number

    from .arguments import path_argument

    if isinstance(inputs, (bytes, str, os.PathLike)) or not hasattr(inputs, "__iter__"):
        raise UsageError(f"inputs: expected a part file or folder, or a list of them, found {_kind(inputs)}")
    items = list(inputs)
    if not items:
        raise UsageError("inputs: no part files or folders given")
    for x in items:
        path_argument("inputs", x, "paths of part files or folders")
    path_argument("output", output, "the path of a .jsonl file for the records")
    if not os.fspath(output).strip():
        raise UsageError(f"output: expected the path of a .jsonl file for the records, found {output!r}")
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int)):
        raise UsageError(f"jobs: expected a whole number of worker processes (at least 1), found {_kind(jobs)}")
    if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
        raise UsageError(f"scheduler: expected a dask scheduler address like 'tcp://host:8786', found {_kind(scheduler)}")
    if not isinstance(limits, WorkerLimits):
        raise UsageError(f"limits: expected a gripselect.batch.WorkerLimits, found {_kind(limits)}")
    number("limits.timeout_s (--timeout)", limits.timeout_s, low=0.0, unit="s", low_open=True)
    number("limits.memory_mb (--memory-limit)", limits.memory_mb, low=0.0, unit="MiB", low_open=True)
    for name, value in (("retry_failed", retry_failed), ("full", full)):
        if not isinstance(value, bool):
            raise UsageError(f"{name}: expected True or False, found {_kind(value)}")
    if not isinstance(progress, bool) and not callable(progress):
        raise UsageError(f"progress: expected True, False or a function taking each record, found {_kind(progress)}")
    if reports is not None:
        path_argument("reports", reports, "the path of a folder")
        if not os.fspath(reports).strip():  # '' would be the current folder
            raise UsageError(f"reports: expected the path of a folder, found {reports!r}")


def run_batch(
    inputs: Sequence[str | Path],
    output: str | Path,
    settings: Settings,
    *,
    jobs: int | None = None,
    scheduler: str | None = None,
    limits: WorkerLimits = WorkerLimits(),
    retry_failed: bool = False,
    progress: bool | Callable[[Mapping], None] = True,
    console=None,
    full: bool = False,
    reports: str | Path | None = None,
) -> BatchSummary:
    """Plan every part under ``inputs``, appending one record per part to ``output``.

    jobs : worker processes of the local pool (default: the CPUs this process may use).
    scheduler : a dask.distributed scheduler address (``tcp://host:port``) or a
        ``distributed.Client``/cluster address; the parts' paths must be readable at the
        same (absolute) path on the cluster's machines.
    limits : per-part time and memory limits.
    retry_failed : plan again the parts whose earlier record is a failure.
    full : keep each part's whole plan (gripselect.plan/1, ≈ 30 KB) in its record; by
        default a record keeps the compact summary (gripselect.plan-summary/1: the
        selection with its poses, the deciding reason, counts per status and code).
    reports : a folder: each planned part's HTML report and PNG picture are also
        written there, as ``STEM.html`` and ``STEM.png`` (``STEM-<8 hex digits of the path's sha256>``
        when two parts of the batch share a stem), and the record's ``reports`` names them
        (``gripselect summary`` links them).  Needs the report extra (plotly, matplotlib).
    progress : True for a rich progress bar on stderr, False for none, or a callable
        that receives each record as it is written.
    Raises a GripselectError (UsageError, DeviceError, …) for bad settings or inputs
    before any part is planned.
    """
    if not isinstance(settings, Settings):
        raise UsageError(f"settings: expected a gripselect.batch.Settings, found {settings!r} ({type(settings).__name__})")
    if isinstance(inputs, (str, os.PathLike)):
        inputs = [inputs]  # one file or folder, not its characters
    elif isinstance(inputs, Mapping):
        raise UsageError(f"inputs: expected a part file or folder, or a list of them, found a {type(inputs).__name__}")
    _check_batch_arguments(inputs, output, jobs, scheduler, limits, retry_failed, progress, full, reports)
    loaded = settings.validate()
    digest = settings.digest(loaded)
    paths = discover(inputs)
    if not paths:
        raise UsageError("no part files found in " + ", ".join(str(i) for i in inputs)
                         + " (looked for the suffixes gripselect reads; see `gripselect plan --help`)")
    if jobs is not None and jobs < 1:
        raise UsageError(f"--jobs must be at least 1, found {jobs}")
    if limits.timeout_s is not None and limits.timeout_s <= 0:
        raise UsageError(f"--timeout must be positive, found {limits.timeout_s:g}")
    report_dir = None
    if reports is not None:
        from .extras import check_outputs

        check_outputs(html=True, png=True)
        report_dir = Path(reports).resolve()
        try:
            report_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UsageError(f"--reports {reports}: cannot create the folder ({exc.strerror or exc})") from None
        stems = Counter(p.stem for p in paths)
    out_path = Path(output)
    try:
        _check_output(out_path, paths)
    except OSError as exc:  # a name too long, a folder we may not search
        raise UsageError(f"-o {output}: cannot use this path ({exc.strerror or exc})") from None
    out = _Output(out_path)
    try:
        done, malformed = load_done(out_path, retry_failed=retry_failed)
        summary = BatchSummary(output=str(out_path), parts=len(paths), planned=0, skipped=0, malformed_lines=malformed,
                               backend="dask" if scheduler else "local")
        tasks: list[dict] = []
        # only a part with a record for these settings is hashed here, to tell whether it
        # changed since; every other part is hashed by its worker, under --timeout, so
        # that a slow or hostile input never holds up the batch before the workers start
        recorded = {k[0] for k in done if k[2] == digest}
        for i, p in enumerate(paths):
            display = os.path.abspath(p)
            sha = None
            try:
                if display in recorded:
                    sha = file_sha256(p)
            except OSError as exc:
                rec = _record({"display": display}, {"status": "error", "error_type": "ReadError", "seconds": 0.0,
                                                      "error": _unreadable(display, exc)},
                              settings, digest, limits)
                out.write(rec)
                summary.planned += 1
                summary.statuses[rec["status"]] += 1
                summary.reasons.update(_reasons(rec))
                continue
            known = done.get((display, sha, digest))
            if known is not None:
                summary.skipped += 1
                summary.statuses[known.status] += 1
                summary.reasons.update(known.reasons)
                continue
            task = {"id": i, "path": display, "display": display, "sha256": sha, "options": settings.to_dict()}
            if report_dir is not None:
                tag = hashlib.sha256(display.encode("utf-8")).hexdigest()[:8]  # of the path: stable on reruns
                stem = p.stem if stems[p.stem] == 1 else f"{p.stem}-{tag}"
                task["reports"] = {"html": str(report_dir / f"{stem}.html"), "png": str(report_dir / f"{stem}.png")}
            tasks.append(task)
        cad = any(Path(t["path"]).suffix.lower() in _CAD_SUFFIXES for t in tasks)
        if not tasks:
            source: Iterator[tuple[dict, dict]] = iter(())
        elif scheduler:
            source = _dask_pool(tasks, scheduler, limits, cad)
        else:
            jobs = jobs or _cpus()
            summary.jobs = jobs
            source = _local_pool(tasks, jobs, limits, cad)
        bar = _Progress(len(tasks), console) if progress is True and tasks else None
        t_run = time.monotonic()
        try:
            if bar:
                bar.start()
            for task, reply in source:
                rec = _record(task, reply, settings, digest, limits, full)
                out.write(rec)
                summary.planned += 1
                summary.statuses[rec["status"]] += 1
                summary.reasons.update(_reasons(rec))
                if bar:
                    bar.advance(rec["status"])
                elif callable(progress):
                    progress(rec)
        finally:
            if bar:
                bar.stop()
            close = getattr(source, "close", None)
            if close:
                close()
        summary.seconds = time.monotonic() - t_run if tasks else 0.0
    finally:
        out.close()
    return summary


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


# -- progress and the summary ----------------------------------------------------------------------


class _Progress:
    """A rich progress bar on stderr: done/total, ETA, parts per second, failures."""

    def __init__(self, total: int, console=None):
        from rich.console import Console
        from rich.progress import (BarColumn, MofNCompleteColumn, Progress, ProgressColumn, TextColumn,
                                   TimeElapsedColumn, TimeRemainingColumn)
        from rich.text import Text

        class Rate(ProgressColumn):
            def render(self, task):
                speed = task.finished_speed or task.speed
                if not speed:
                    return Text("– parts/s", style="progress.data.speed")
                return Text(f"{speed:.2f} parts/s" if speed >= 0.1 else f"{speed * 60:.1f} parts/min",
                            style="progress.data.speed")

        self.progress = Progress(
            TextColumn("[bold]planning"), BarColumn(bar_width=24), MofNCompleteColumn(), TextColumn("•"), TimeElapsedColumn(),
            TextColumn("ETA"), TimeRemainingColumn(), TextColumn("•"), Rate(), TextColumn("•"),
            TextColumn("{task.fields[failed]} failed, {task.fields[infeasible]} infeasible"),
            console=console or Console(stderr=True), speed_estimate_period=120.0, transient=False,
        )
        self.task = self.progress.add_task("planning", total=total, failed=0, infeasible=0)
        self.failed = self.infeasible = 0

    def start(self):
        self.progress.start()

    def stop(self):
        self.progress.stop()

    def advance(self, status: str) -> None:
        if status in FAILED:
            self.failed += 1
        elif status != "ok":
            self.infeasible += 1
        self.progress.update(self.task, advance=1, failed=self.failed, infeasible=self.infeasible)


def summary_tables(summary: BatchSummary) -> list:
    """Rich tables: parts by status, and the reasons (failure codes, error types) of the rest."""
    from rich.table import Table

    t = Table(title=f"batch: {summary.parts} parts → {summary.output}")
    t.add_column("status")
    t.add_column("parts", justify="right")
    t.add_column("share", justify="right")
    for s in STATUSES:
        n = summary.statuses.get(s, 0)
        if n or s == "ok":
            t.add_row(s, str(n), f"{100.0 * n / summary.parts:.1f} %" if summary.parts else "-")
    t.add_row("[dim]planned now / already done[/dim]", f"{summary.planned} / {summary.skipped}", "")
    if summary.planned and summary.seconds:
        t.add_row("[dim]throughput[/dim]", f"{summary.throughput:.2f} parts/s", f"{summary.seconds:.1f} s")
    tables = [t]
    if summary.reasons:
        r = Table(title="deciding reasons (one per part)", min_width=36)
        r.add_column("code")
        r.add_column("parts", justify="right")
        for code, n in summary.reasons.most_common():
            r.add_row(code, str(n))
        tables.append(r)
    return tables


if __name__ == "__main__":  # pragma: no cover - workers start through -c, not here
    sys.exit("gripselect.batch is a library; use `gripselect batch`")
