"""The input gate: what every file gripselect opens must be (issue 20).

- a regular file (after following links): a pipe, a device (``/dev/zero``), a socket or a
  folder is refused at once, never read;
- a link loop is named as one, not as "no such file";
- read with a bound: at most ``limit`` bytes are read, whatever ``st_size`` says;
- an output (a plan's JSON, a report) is never written into a pipe that nobody reads
  (opening it would block for ever), a folder or a link loop; a pipe with a reader
  (``-o >(jq .)``) and a device such as ``/dev/null`` are written as asked.

Each check raises the caller's error class (ReadError for parts, DeviceError for device
and setup files, PlanFileError for plan files) with the path and what is wrong.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

__all__ = ["check_regular", "read_bounded", "read_text", "write_output"]


def check_regular(path, what: str, error) -> os.stat_result:
    """The file's stat, or ``error(message)`` unless it is an existing regular file.

    what : what the file should be ("part file", "device file", …), for the message."""
    p = Path(path)
    try:
        st = os.stat(p)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise error(f"{path}: a symbolic link loop, not a {what}") from None
        if exc.errno == errno.ENOENT:
            dangling = os.path.islink(p)
            raise error(f"{path}: {'a link to a file that does not exist' if dangling else 'no such file'}") from None
        raise error(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None
    if stat.S_ISDIR(st.st_mode):
        raise error(f"{path}: this is a folder, not a {what}")
    if not stat.S_ISREG(st.st_mode):
        kind = ("a pipe (FIFO)" if stat.S_ISFIFO(st.st_mode) else "a character device" if stat.S_ISCHR(st.st_mode)
                else "a block device" if stat.S_ISBLK(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode)
                else "not a regular file")
        raise error(f"{path}: is not a regular file ({kind}); give a {what}")
    return st


def read_bounded(path, limit: int, what: str, error) -> bytes:
    """The bytes of a regular file, at most ``limit``; ``error`` beyond it."""
    check_regular(path, what, error)
    try:
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise error(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None
    if len(data) > limit:
        raise error(f"{path}: more than {limit / 2**20:.4g} MiB; too big for a {what}")
    return data


def read_text(path, limit: int, what: str, error, *, missing: str, not_text: str = "not a text file") -> str:
    """The UTF-8 text of a regular file of at most ``limit`` bytes (see read_bounded);
    ``error`` naming ``path`` when it does not exist (``no such {missing}``) or is not
    UTF-8 text (``not_text``).  The task file, the task plan and the plan file are read so."""
    if not os.path.lexists(path):
        raise error(f"{path}: no such {missing}")
    raw = read_bounded(path, limit, what, error)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise error(f"{path}: {not_text}") from None


def write_output(path, data: bytes, what: str, error) -> Path:
    """Write ``data`` to ``path`` (its folder made); ``error(message)`` for a folder, a
    socket, a link loop, a pipe that no process reads, or a failed write.

    what : what is written ("plan", "HTML report", …), for the message."""
    p = Path(path)
    try:
        st = os.stat(p)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise error(f"{path}: a symbolic link loop, not a file for the {what}") from None
        st = None  # missing (or a dangling link: the file is created where it points)
    if st is not None and stat.S_ISDIR(st.st_mode):
        raise error(f"{path}: this is a folder; give a file name for the {what}")
    if st is not None and stat.S_ISSOCK(st.st_mode):
        raise error(f"{path}: is a socket, not a file for the {what}")
    if st is not None and stat.S_ISFIFO(st.st_mode):
        try:  # without a reader, a plain open would wait for one for ever
            fd = os.open(p, os.O_WRONLY | os.O_NONBLOCK)
        except OSError as exc:
            if exc.errno == errno.ENXIO:
                raise error(f"{path}: a pipe (FIFO) that no process reads; give a file for the {what}") from None
            raise error(f"cannot write {path}: {exc.strerror or exc}") from None
        os.set_blocking(fd, True)
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
        except OSError as exc:
            raise error(f"cannot write {path}: {exc.strerror or exc}") from None
        return p
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
    except OSError as exc:
        raise error(f"cannot write {path}: {exc.strerror or exc}") from None
    return p
