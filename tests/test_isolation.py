"""gripselect.isolation: work that may crash or hang runs in a child process, and what
goes wrong there comes back as an exception naming it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from gripselect import isolation
from gripselect.isolation import ChildCrashed, ChildFailed, ChildLate

needs_fork = pytest.mark.skipif(not hasattr(os, "fork"), reason="no fork on this platform")


# -- run_forked ----------------------------------------------------------------------------------------


@needs_fork
def test_forked_result_comes_back():
    parent = os.getpid()
    out = isolation.run_forked(lambda: {"pid": os.getpid(), "in_fork": isolation.in_fork(), "x": [1.5, "a"]}, deadline_s=30)
    assert out["pid"] != parent and out["in_fork"] is True and out["x"] == [1.5, "a"]
    assert isolation.in_fork() is False  # only the child was marked


def _segfault():
    """Die of SIGSEGV without leaving a core file behind."""
    import resource

    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    os.kill(os.getpid(), signal.SIGSEGV)


@needs_fork
def test_forked_crash_is_named():
    with pytest.raises(ChildCrashed, match=r"crashed \(SIGSEGV\)") as info:
        isolation.run_forked(_segfault, deadline_s=30)
    assert info.value.how == "SIGSEGV"


@needs_fork
def test_forked_exception_is_named():
    def boom():
        raise ValueError("no such entity #12")

    with pytest.raises(ChildFailed, match=r"failed \(ValueError: no such entity #12\)"):
        isolation.run_forked(boom, deadline_s=30)


@needs_fork
def test_notes_survive_a_crash_and_an_overrun():
    # what the child learnt before it died comes back on the exception (the STEP reader
    # sends the parser's errors this way, so a crash in the transfer is reported with them)
    def crash():
        isolation.note("occt-error\tUnresolved Reference #12")
        isolation.note("second\nline")
        _segfault()

    with pytest.raises(ChildCrashed) as info:
        isolation.run_forked(crash, deadline_s=30)
    assert info.value.notes == ("occt-error\tUnresolved Reference #12", "second line")

    def late():
        isolation.note("parsed")
        time.sleep(60)

    with pytest.raises(ChildLate) as info:
        isolation.run_forked(late, deadline_s=0.3)
    assert info.value.notes == ("parsed",)
    isolation.note("in the parent: nothing")  # not in a child: does nothing, raises nothing


@needs_fork
def test_forked_exit_without_result():
    with pytest.raises(ChildFailed, match=r"exit 3, no result"):
        isolation.run_forked(lambda: os._exit(3), deadline_s=30)


@needs_fork
def test_forked_whole_deadline_kills_the_child():
    t0 = time.monotonic()
    with pytest.raises(ChildLate, match=r"did not finish in 0\.3 s") as info:
        isolation.run_forked(lambda: time.sleep(60), deadline_s=0.3)
    assert info.value.stage is False and info.value.seconds == 0.3
    assert time.monotonic() - t0 < 10  # killed, not waited for


@needs_fork
def test_forked_stage_deadline_and_stage_done():
    # the first stage overruns: killed on the stage deadline, well before the whole one
    with pytest.raises(ChildLate, match=r"did not finish its first stage in 0\.3 s") as info:
        isolation.run_forked(lambda: time.sleep(60), deadline_s=60, stage_s=0.3)
    assert info.value.stage is True

    # a child that reports its first stage done may take longer than the stage deadline
    def staged():
        isolation.stage_done()
        time.sleep(0.6)
        return "parsed, then transferred"

    assert isolation.run_forked(staged, deadline_s=30, stage_s=0.3) == "parsed, then transferred"
    isolation.stage_done()  # outside a child: nothing happens


@needs_fork
def test_forked_child_output_does_not_reach_the_parent(capfd):
    def noisy():
        os.write(1, b"OCCT says hello on stdout\n")
        os.write(2, b"and on stderr\n")
        return 1

    assert isolation.run_forked(noisy, deadline_s=30) == 1
    out, err = capfd.readouterr()
    assert "OCCT says" not in out and "stderr" not in err


# -- run_in_interpreter ----------------------------------------------------------------------------------


def test_interpreter_result_and_errors(tmp_path):
    # a fresh interpreter that imports gripselect from where this one does
    assert isolation.run_in_interpreter("gripselect.isolation:signal_name", {"code": -11}, deadline_s=60) == "SIGSEGV"
    with pytest.raises(ChildFailed, match=r"ModuleNotFoundError"):
        isolation.run_in_interpreter("gripselect.no_such_module:f", {}, deadline_s=60)
    with pytest.raises(ChildLate, match=r"did not finish in 0\.5 s"):
        isolation.run_in_interpreter("signal:pause", {}, deadline_s=0.5)  # waits for ever
    # CPython's own crash helper (it turns core dumps off first)
    with pytest.raises(ChildCrashed, match=r"SIGSEGV"):
        isolation.run_in_interpreter("faulthandler:_sigsegv", {}, deadline_s=60)


# -- the pieces batch's workers use ---------------------------------------------------------------------


def test_signal_name():
    assert isolation.signal_name(-signal.SIGSEGV) == "SIGSEGV"
    assert isolation.signal_name(-signal.SIGKILL) == "SIGKILL"
    assert isolation.signal_name(0) == "exit 0" and isolation.signal_name(2) == "exit 2"
    assert isolation.signal_name(None) == "unknown"
    assert isolation.signal_name(-200) == "signal 200"


def test_kill_group_kills_a_worker_and_its_children():
    # a worker (its own process group) that started a grandchild
    proc = subprocess.Popen(
        [sys.executable, "-c", "import subprocess, sys, time; "
         "p = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)']); "
         "print(p.pid, flush=True); time.sleep(60)"],
        stdout=subprocess.PIPE, text=True, start_new_session=True,
    )
    try:
        grandchild = int(proc.stdout.readline())
        isolation.kill_group(proc.pid)
        assert proc.wait(timeout=10) == -signal.SIGKILL
        for _ in range(500):  # the grandchild is gone too (reaped by init)
            try:
                os.kill(grandchild, 0)
            except ProcessLookupError:
                break
            time.sleep(0.01)
        else:
            pytest.fail("the worker's child survived kill_group")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    isolation.kill_group(proc.pid)  # a group that is gone: fine
