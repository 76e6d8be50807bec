"""Files under the data directory, named by their sha256, never by a client's filename.

Layout: ``blobs/<2 hex>/<sha256><suffix>`` (uploaded parts; the suffix, from the list of
formats gripselect reads, tells the reader the format), ``devices/<sha256>.toml``,
``cells/<sha256>.toml``, ``plans/<cache key>/`` (a plan's report, picture and MoveIt
grasps), ``tmp/`` (uploads in progress).  Files are written to ``tmp/`` and renamed into
place, so a reader never sees half a file and two writers of the same content agree.
"""

from __future__ import annotations

import hashlib
import os
import re
import tempfile
from pathlib import Path

from ..errors import UsageError

__all__ = ["Store", "safe_filename"]

_NAME_OK = re.compile(r"^[A-Za-z0-9][A-Za-z0-9 ._+()-]{0,199}$")


def safe_filename(name: str | None) -> str:
    """The client's filename if it is a plain file name (no folders, no ``..``), else UsageError.

    It is kept only as the part's name in the plan (as ``gripselect plan`` would show it)."""
    if not name:
        raise UsageError("the upload has no filename: give the part file as the multipart field 'file' with its name")
    if "/" in name or "\\" in name or ".." in name or "\x00" in name:
        raise UsageError(f"filename {name!r}: a filename must not contain a folder, '/', '\\' or '..'")
    if not _NAME_OK.match(name):
        raise UsageError(f"filename {name!r}: use letters, digits, spaces and . _ + ( ) - only (at most 200)")
    return name


class Store:
    """The data directory's files."""

    def __init__(self, root: str | Path):
        self.root = Path(root).resolve()
        for sub in ("blobs", "devices", "cells", "plans", "tmp"):
            try:
                (self.root / sub).mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise UsageError(f"--data {root}: cannot create {self.root / sub}: {exc.strerror or exc}") from None

    # -- paths (always inside root)
    def blob_path(self, sha256: str, suffix: str) -> Path:
        _check_hex(sha256)
        return self.root / "blobs" / sha256[:2] / f"{sha256}{suffix.lower()}"

    def device_path(self, sha256: str) -> Path:
        _check_hex(sha256)
        return self.root / "devices" / f"{sha256}.toml"

    def cell_path(self, sha256: str) -> Path:
        _check_hex(sha256)
        return self.root / "cells" / f"{sha256}.toml"

    def plan_dir(self, key: str) -> Path:
        _check_hex(key)
        return self.root / "plans" / key

    def tmp_file(self) -> tuple[int, Path]:
        fd, name = tempfile.mkstemp(dir=self.root / "tmp", prefix="upload-")
        return fd, Path(name)

    def tmp_dir(self) -> Path:
        return Path(tempfile.mkdtemp(dir=self.root / "tmp", prefix="work-"))

    # -- writing
    def put_file(self, src: Path, dest: Path) -> Path:
        """Move ``src`` (in tmp/) to ``dest`` unless it exists already (same name, same content)."""
        dest.parent.mkdir(parents=True, exist_ok=True)
        if dest.exists():
            src.unlink(missing_ok=True)
        else:
            os.replace(src, dest)
        return dest

    def put_bytes(self, data: bytes, dest: Path) -> Path:
        fd, tmp = self.tmp_file()
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, dest) if not dest.exists() else tmp.unlink()
        return dest

    def write_text(self, dest: Path, text: str) -> Path:
        """Write (or overwrite) ``dest`` atomically."""
        dest.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = self.tmp_file()
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, dest)
        return dest


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _check_hex(s: str) -> None:
    if not re.fullmatch(r"[0-9a-f]{16,64}", s or ""):
        raise ValueError(f"not a hex digest: {s!r}")
