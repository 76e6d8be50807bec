"""A status line on stderr for long plans (issue 14.6).

``status_line()`` is a context manager that yields a ``progress(stage, detail)`` callable
for :func:`gripselect.plan`, or None when stderr is not a terminal.  The line (a rich
spinner with the latest stage, e.g. "posing grip #12 (9 of 47 posed)") appears only once
the plan has run ``GRIPSELECT_PROGRESS_AFTER`` seconds (default 1), so quick plans print
nothing extra; it goes to stderr only, so ``--json`` on stdout stays clean.
``GRIPSELECT_PROGRESS=0`` turns it off, ``=1`` forces it on (for tests, any stderr).
"""

from __future__ import annotations

import os
import sys
import threading
from contextlib import contextmanager

__all__ = ["StatusLine", "status_line"]

#: seconds a plan runs before the status line appears
DEFAULT_AFTER_S = 1.0


class StatusLine:
    """The status line's state: the latest stage text, shown once ``after`` s passed."""

    def __init__(self, stream=None, after: float = DEFAULT_AFTER_S):
        self.stream = stream if stream is not None else sys.stderr
        self.after = after
        self.text = "planning"
        self.shown: list[str] = []  # every text shown (for tests)
        self._status = None
        self._closed = False
        self._lock = threading.Lock()
        self._timer = threading.Timer(after, self._start)
        self._timer.daemon = True

    def __call__(self, stage: str, detail: str) -> None:
        with self._lock:
            self.text = str(detail)
            if self._status is not None:
                self._status.update(self._markup(self.text))
                self.shown.append(self.text)

    @staticmethod
    def _markup(text: str) -> str:
        from rich.markup import escape

        # a part's name is data: no markup from it, and no control characters
        clean = "".join(ch if ch.isprintable() else "?" for ch in text)
        return f"[dim]gripselect:[/dim] {escape(clean)}"

    def _start(self) -> None:
        from rich.console import Console

        with self._lock:
            if self._closed:
                return
            console = Console(file=self.stream, stderr=self.stream is sys.stderr, force_terminal=True)
            self._status = console.status(self._markup(self.text), spinner="dots")
            self._status.start()
            self.shown.append(self.text)

    def start(self) -> "StatusLine":
        self._timer.start()
        return self

    def stop(self) -> None:
        self._timer.cancel()
        with self._lock:
            self._closed = True
            if self._status is not None:
                self._status.stop()
                self._status = None


def _wanted(stream) -> bool:
    flag = os.environ.get("GRIPSELECT_PROGRESS", "").strip()
    if flag == "0":
        return False
    if flag == "1":
        return True
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


@contextmanager
def status_line(stream=None):
    """Yield a progress callable for ``plan(progress=…)`` (None when not wanted)."""
    stream = stream if stream is not None else sys.stderr
    if not _wanted(stream):
        yield None
        return
    try:
        after = float(os.environ.get("GRIPSELECT_PROGRESS_AFTER", DEFAULT_AFTER_S))
    except ValueError:
        after = DEFAULT_AFTER_S
    line = StatusLine(stream, after=max(0.0, after)).start()
    try:
        yield line
    finally:
        line.stop()
