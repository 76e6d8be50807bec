"""Multipart uploads read while they stream: the size limit is checked as bytes arrive,
and the file goes straight to a work folder under ``tmp/`` (never into memory)."""

from __future__ import annotations

import hashlib
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import GripselectError
from .store import Store, safe_filename

__all__ = ["Upload", "HTTPProblem", "read_multipart"]

#: bytes of all non-file fields together
MAX_FIELDS = 1 << 20


class HTTPProblem(GripselectError):
    """Bad input with the HTTP status to answer it with."""

    def __init__(self, status: int, message: str):
        self.status = status
        super().__init__(message)


@dataclass
class Upload:
    """The fields of a multipart request and its one file (if any)."""

    fields: dict[str, str] = field(default_factory=dict)
    filename: str | None = None
    folder: Path | None = None
    size: int = 0
    sha256: str | None = None

    @property
    def path(self) -> Path | None:
        return None if self.folder is None or self.filename is None else self.folder / self.filename

    def discard(self) -> None:
        if self.folder is not None:
            shutil.rmtree(self.folder, ignore_errors=True)
            self.folder = None


async def read_multipart(request, store: Store, max_bytes: int, file_field: str = "file") -> Upload:
    """Parse a ``multipart/form-data`` request as it streams.  HTTPProblem (400, 413,
    422) on a malformed body, a file over ``max_bytes`` or a bad filename; nothing is kept then."""
    from python_multipart.multipart import MultipartParser, parse_options_header

    ctype, params = parse_options_header(request.headers.get("content-type", ""))
    if ctype != b"multipart/form-data" or b"boundary" not in params:
        raise HTTPProblem(415, "expected a multipart/form-data body with the part file in the field 'file'")
    length = request.headers.get("content-length")
    if length is not None and length.isdigit() and int(length) > max_bytes + MAX_FIELDS:
        raise HTTPProblem(413, f"the upload is {int(length)} bytes; the limit is {max_bytes} bytes "
                               f"({max_bytes / 1048576:g} MiB)")
    up = Upload()
    state: dict = {"headers": {}, "field": None, "name": None, "value": bytearray(), "fh": None, "hash": None,
                   "hname": b"", "hvalue": b"", "fields_size": 0, "error": None, "seen_file": False}

    def on_part_begin():
        state["headers"] = {}
        state["name"] = None

    def on_header_field(data, start, end):
        state["hname"] += data[start:end]

    def on_header_value(data, start, end):
        state["hvalue"] += data[start:end]

    def on_header_end():
        state["headers"][state["hname"].decode("latin-1").lower()] = state["hvalue"]
        state["hname"], state["hvalue"] = b"", b""

    def on_headers_finished():
        disp, opts = parse_options_header(state["headers"].get("content-disposition", b""))
        name = opts.get(b"name", b"").decode("utf-8", "replace")
        state["name"] = name
        state["value"] = bytearray()
        if name == file_field:
            if state["seen_file"]:
                raise HTTPProblem(422, f"give one file in the field '{file_field}', not several")
            state["seen_file"] = True
            raw = opts.get(b"filename")
            filename = raw.decode("utf-8", "replace") if raw is not None else None
            up.filename = safe_filename(filename)
            up.folder = store.tmp_dir()
            state["fh"] = open(up.folder / up.filename, "xb")
            state["hash"] = hashlib.sha256()

    def on_part_data(data, start, end):
        chunk = data[start:end]
        if state["name"] == file_field and state["fh"] is not None:
            up.size += len(chunk)
            if up.size > max_bytes:
                raise HTTPProblem(413, f"the file {up.filename} is larger than the upload limit of {max_bytes} bytes "
                                       f"({max_bytes / 1048576:g} MiB)")
            state["fh"].write(chunk)
            state["hash"].update(chunk)
        else:
            state["fields_size"] += len(chunk)
            if state["fields_size"] > MAX_FIELDS:
                raise HTTPProblem(413, f"the form fields are larger than {MAX_FIELDS} bytes")
            state["value"] += chunk

    def on_part_end():
        if state["name"] == file_field and state["fh"] is not None:
            state["fh"].close()
            state["fh"] = None
            up.sha256 = state["hash"].hexdigest()
        elif state["name"]:
            up.fields[state["name"]] = bytes(state["value"]).decode("utf-8", "replace")

    parser = MultipartParser(params[b"boundary"], {
        "on_part_begin": on_part_begin, "on_part_data": on_part_data, "on_part_end": on_part_end,
        "on_header_field": on_header_field, "on_header_value": on_header_value, "on_header_end": on_header_end,
        "on_headers_finished": on_headers_finished})
    try:
        async for chunk in request.stream():
            parser.write(chunk)
        parser.finalize()
    except HTTPProblem:
        _close(state)
        up.discard()
        raise
    except GripselectError as exc:
        _close(state)
        up.discard()
        raise HTTPProblem(422, str(exc)) from None
    except Exception as exc:  # a malformed body
        _close(state)
        up.discard()
        raise HTTPProblem(400, f"malformed multipart body: {type(exc).__name__}: {exc}") from None
    if state["fh"] is not None:  # the body ended inside the file
        _close(state)
        up.discard()
        raise HTTPProblem(400, "malformed multipart body: it ends inside the file")
    return up


def _close(state: dict) -> None:
    fh = state.get("fh")
    if fh is not None:
        try:
            fh.close()
        except OSError:
            pass
        state["fh"] = None


