"""Process isolation: run work that may crash or hang in another process, with deadlines.

OCCT crashes (SIGSEGV) or loops forever on some damaged CAD files, and nothing tells
such a file apart beforehand.  The readers and ``batch`` therefore run that work in a
child process and turn what can go wrong there into an exception here:

- :func:`run_forked` runs a function in a fork of this process (no interpreter start,
  no re-import) and returns its (pickled) result.  The child may call :func:`stage_done`
  once a first stage has finished (a parser has returned): the parent gives that stage
  ``stage_s`` seconds and the whole call ``deadline_s``.  A child that overruns either
  is killed (SIGKILL): :class:`ChildLate`.  A child that dies of a signal:
  :class:`ChildCrashed`; one that leaves no result: :class:`ChildFailed`.  What the
  child learnt before it died (:func:`note`) comes back on the exception's ``notes``,
  so that the parent's message can say more than "it crashed".
- :func:`run_in_interpreter` does the same in a fresh interpreter (where there is no
  fork), calling ``module:function`` with keyword arguments.
- :func:`kill_group`, :func:`signal_name` and :func:`die_with_parent` are the pieces
  ``batch``'s worker processes use: kill a worker and every process it started, name
  the signal that ended one, have the kernel end a worker whose parent died.

The child's result comes back with :mod:`pickle`; a function meant for a child returns
plain data (or its own ``("error", …)`` tuples) rather than raising, since not every
exception pickles.  Exceptions it raises anyway come back as :class:`ChildFailed`
naming them.
"""

from __future__ import annotations

import os
import signal
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

__all__ = [
    "ChildCrashed",
    "ChildFailed",
    "ChildLate",
    "IsolationError",
    "die_with_parent",
    "in_fork",
    "kill_group",
    "note",
    "run_forked",
    "run_in_interpreter",
    "signal_name",
    "stage_done",
]

#: set in a child made by run_forked
_IN_FORK = False
#: in that child: the pipe to write to once the first stage is done (see stage_done)
_STAGE_FD = -1
#: in that child: the file its notes are appended to (see note)
_NOTES_FD = -1


class IsolationError(Exception):
    """Something went wrong in the child process (base class; not a GripselectError: the
    caller says what it means for its input).  ``notes``: what the child told the parent
    with :func:`note` before it went wrong (run_forked only; else empty)."""

    notes: tuple[str, ...] = ()


class ChildCrashed(IsolationError):
    """The child died of a signal: ``how`` is its name (``SIGSEGV``)."""

    def __init__(self, how: str):
        super().__init__(f"crashed ({how})")
        self.how = how


class ChildLate(IsolationError):
    """The child overran a deadline and was killed.  ``stage``: True when the first
    stage (see :func:`stage_done`) overran, False for the whole deadline; ``seconds``:
    that deadline."""

    def __init__(self, stage: bool, seconds: float):
        super().__init__(f"did not finish {'its first stage ' if stage else ''}in {seconds:.3g} s")
        self.stage = stage
        self.seconds = seconds


class ChildFailed(IsolationError):
    """The child ended without a result: ``detail`` says how (its exit status, the
    exception it raised, its last line on stderr)."""

    def __init__(self, detail: str):
        super().__init__(f"failed ({detail})")
        self.detail = detail


def signal_name(code: int | None) -> str:
    """How a process ended, from its ``returncode`` as :mod:`subprocess` gives it:
    ``SIGSEGV`` for -11, ``exit N`` for N ≥ 0, ``unknown`` for None."""
    if code is None:
        return "unknown"
    if code < 0:
        try:
            return signal.Signals(-code).name
        except ValueError:
            return f"signal {-code}"
    return f"exit {code}"


def kill_group(pid: int) -> None:
    """SIGKILL the process group ``pid`` leads (a worker and every process it started);
    a group that is already gone is fine."""
    try:
        os.killpg(pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def die_with_parent(parent: int | None) -> None:
    """Linux: have the kernel kill this process when the process ``parent`` (that
    started it) dies, so that a child stuck in OCCT does not outlive a killed parent.
    Exits at once if the parent is already gone; does nothing elsewhere."""
    if parent is None or not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
    except Exception:  # pragma: no cover - no prctl
        return
    if os.getppid() != parent:  # the parent died before prctl
        os._exit(1)


def in_fork() -> bool:
    """True in a child made by :func:`run_forked` (OCCT's thread pool, made before the
    fork, has no threads there: run OCCT on one thread)."""
    return _IN_FORK


def stage_done() -> None:
    """In a child of :func:`run_forked`: tell the parent that the first stage (a parser)
    has returned, so that its stage deadline no longer applies.  Elsewhere: nothing."""
    global _STAGE_FD
    if _STAGE_FD >= 0:
        try:
            os.write(_STAGE_FD, b"p")
            os.close(_STAGE_FD)
        except OSError:
            pass
        _STAGE_FD = -1


def note(text: str) -> None:
    """In a child of :func:`run_forked`: leave a line of text for the parent, kept even if
    the child then crashes or is killed (written straight to a file, unbuffered).  The
    parent finds the lines on the exception's ``notes``.  Elsewhere: nothing."""
    if _NOTES_FD >= 0:
        try:
            os.write(_NOTES_FD, text.replace("\n", " ").encode("utf-8", "replace") + b"\n")
        except OSError:
            pass


def _read_notes(path: str) -> tuple[str, ...]:
    try:
        with open(path, "rb") as fh:
            data = fh.read(1 << 20)
    except OSError:
        return ()
    return tuple(ln for ln in data.decode("utf-8", "replace").splitlines() if ln)


def run_forked(fn: Callable[[], Any], *, deadline_s: float, stage_s: float | None = None) -> Any:
    """``fn()`` run in a forked child; its return value, pickled back.

    deadline_s : seconds the whole call may take.
    stage_s : seconds the child may take before it calls :func:`stage_done` (None: no
        such deadline).
    The child's stdout and stderr go to /dev/null and it leaves with ``os._exit``
    (no Python clean-up, no atexit handlers of the parent's).  Raises
    :class:`ChildLate`, :class:`ChildCrashed` or :class:`ChildFailed`.
    """
    import pickle

    fd, tmp = tempfile.mkstemp(prefix="gripselect-child-", suffix=".pickle")
    os.close(fd)
    notes_fd, notes = tempfile.mkstemp(prefix="gripselect-child-", suffix=".notes")
    stage_r, stage_w = os.pipe()
    import gc

    try:
        # the objects that exist now are left out of the child's garbage collections: a
        # collection touches every object it tracks, and so copies the parent's heap page
        # by page (copy-on-write); the parent unfreezes them once the child exists
        gc.freeze()
        try:
            pid = os.fork()
        except BaseException:
            gc.unfreeze()
            raise
        if pid == 0:  # the child: run, write the result, leave without any Python clean-up
            code = 0
            try:
                global _IN_FORK, _STAGE_FD, _NOTES_FD
                _IN_FORK = True
                os.close(stage_r)
                _STAGE_FD = stage_w
                _NOTES_FD = notes_fd
                import faulthandler

                faulthandler.disable()  # a crash here is expected and reported by the parent
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, 1)
                os.dup2(devnull, 2)
                try:
                    out = ("ok", fn())
                except BaseException as exc:  # reported by the parent as ChildFailed
                    out = ("raised", f"{type(exc).__name__}: {exc}")
                with open(tmp, "wb") as fh:
                    pickle.dump(out, fh)
            except BaseException:
                code = 1
            finally:
                os._exit(code)
        gc.unfreeze()
        os.close(stage_w)
        stage_w = -1
        try:
            return _wait_forked(pid, tmp, deadline_s=deadline_s, stage_s=stage_s, stage_r=stage_r)
        except IsolationError as exc:
            exc.notes = _read_notes(notes)
            raise
        except BaseException:  # Ctrl-C while waiting: the child must not outlive the call
            try:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
            except (ProcessLookupError, ChildProcessError):
                pass
            raise
    finally:
        for fd_ in (stage_r, stage_w, notes_fd):
            if fd_ >= 0:
                os.close(fd_)
        for path in (tmp, notes):
            try:
                os.unlink(path)
            except OSError:
                pass


def _wait_forked(pid: int, tmp: str, *, deadline_s: float, stage_s: float | None, stage_r: int) -> Any:
    """run_forked's parent side: wait for the child within the deadlines, load its result."""
    import pickle
    import select

    start = time.monotonic()
    staged = stage_s is None
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        now = time.monotonic()
        if not staged and select.select([stage_r], [], [], 0)[0]:
            staged = bool(os.read(stage_r, 1))
        late = None
        if not staged and now - start > stage_s:
            late = ChildLate(True, stage_s)
        elif now - start > deadline_s:
            late = ChildLate(False, deadline_s)
        if late is not None:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            raise late
        time.sleep(0.002)
    if os.WIFSIGNALED(status):
        raise ChildCrashed(signal_name(-os.WTERMSIG(status)))
    try:
        with open(tmp, "rb") as fh:
            kind, payload = pickle.load(fh)
    except (OSError, EOFError, pickle.UnpicklingError):
        raise ChildFailed(f"exit {os.WEXITSTATUS(status)}, no result") from None
    if kind == "raised":
        raise ChildFailed(payload)
    return payload


def run_in_interpreter(target: str, kwargs: dict, *, deadline_s: float) -> Any:
    """``module.function(**kwargs)`` (``target`` = ``"module:function"``) run in a fresh
    interpreter that imports gripselect from where this one does; its return value,
    pickled back.  Costs an interpreter start and the imports (≈ 2 s with OCP).
    Raises :class:`ChildLate`, :class:`ChildCrashed` or :class:`ChildFailed`.
    """
    import pickle
    import subprocess

    import gripselect

    with tempfile.TemporaryDirectory(prefix="gripselect-child-") as tmp:
        request, result = Path(tmp) / "request.pickle", Path(tmp) / "result.pickle"
        request.write_bytes(pickle.dumps({"target": target, "kwargs": kwargs, "result": str(result)}))
        env = dict(os.environ)
        root = str(Path(gripselect.__file__).resolve().parents[1])
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        try:
            proc = subprocess.run(
                # not ``-m module``: that runs the module twice (as __main__ and when
                # imported).  (A loop of OCCT's STEP parser once blamed on it came from
                # a repeated entity name: see readers.step._early_scan.)
                [sys.executable, "-c", "import sys; from gripselect.isolation import _interpreter_main; "
                 "sys.exit(_interpreter_main(sys.argv[1]))", str(request)],
                env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                timeout=deadline_s,
            )
        except subprocess.TimeoutExpired:
            raise ChildLate(False, deadline_s) from None
        if proc.returncode < 0:
            raise ChildCrashed(signal_name(proc.returncode))
        if proc.returncode != 0 or not result.exists():
            tail = proc.stderr.decode("utf-8", "replace").strip().splitlines()[-1:] or [""]
            raise ChildFailed(f"exit {proc.returncode}{': ' + tail[0] if tail[0] else ''}")
        kind, payload = pickle.loads(result.read_bytes())
    if kind == "raised":
        raise ChildFailed(payload)
    return payload


def _interpreter_main(request_path: str) -> int:
    """Entry of run_in_interpreter's child: call the target, pickle what it returns."""
    import importlib
    import pickle

    req = pickle.loads(Path(request_path).read_bytes())
    module, _, name = req["target"].partition(":")
    try:
        out = ("ok", getattr(importlib.import_module(module), name)(**req["kwargs"]))
    except BaseException as exc:
        out = ("raised", f"{type(exc).__name__}: {exc}")
    Path(req["result"]).write_bytes(pickle.dumps(out))
    return 0
