"""Fuzzing the input gate (issue 20): hostile files wherever a file enters, and the
Python API called with values of the wrong type.

Targets (hypothesis tests with small fixed CI budgets; ``make fuzz`` runs
``FUZZ_EXAMPLES`` × a share per target, see tests/fuzzkit.py):

- ``test_fuzz_hostile_file``: a strategy picks the place a file enters — the part (with
  every reader's suffix; for ``plan``, ``inspect``, ``verify``, ``task`` and ``batch``),
  a gripper device file (``-g``, also for ``verify`` and ``task``), a vise device file
  (``-V``), a ``--setup`` file, the plan file of ``verify``, a glTF part's external
  buffer or image, the ``--task`` file of ``task``, the task plan of ``verify --task``,
  the records file of ``summary``, an existing ``batch -o``, a device file named inside
  a setup file or a task plan, the file ``plan -o`` /
  ``--moveit`` / ``--html``, ``task -o`` or ``summary --csv`` writes — and a hostile
  object made there at test time: a FIFO, a link to /dev/zero or /dev/urandom, a
  folder, a link loop, a dangling link, an empty file, brackets nested 10⁴…10⁵ deep,
  a sparse file past the size limit, a 3MF that unpacks past ``--max-file-mb``, a GLB
  whose PNG texture decodes past it.  The CLI runs on it (``plan`` / ``inspect`` /
  ``verify`` / ``task`` / ``summary`` / ``batch`` as fits the place).  Oracle: exit 2
  (``batch`` of a hostile part: exit 0 and one ``error`` record); the output (the
  record's error) names the file; it says what is wrong (the gate's words for the kind); no traceback;
  done within a few seconds; a bomb is refused without unpacking it (the child's peak
  memory).  FIFOs, device links and bombs run in a subprocess with a timeout (an open
  FIFO or an unbounded read would hang or fill memory in C code, where no alarm
  reaches); the rest in-process with typer's CliRunner under :func:`fuzzkit.time_limit`.
- ``test_fuzz_api_types``: one argument of :func:`gripselect.plan`,
  :func:`gripselect.task`, :func:`gripselect.readers.read_part`,
  :class:`gripselect.batch.Settings` (+ ``validate()``), :func:`gripselect.batch.run_batch`,
  ``load_gripper`` / ``load_vise`` / ``load_setup``, ``part_from_object``,
  :class:`~gripselect.poses.GraspOptions` or :class:`~gripselect.limits.Limits` replaced by
  a hostile value (None, bools, ints, huge ints, NaN / inf / −1, '', a long string, bytes,
  containers of junk, a device in the wrong slot, a folder, ``object()``).  Oracle: the
  call returns, or raises a ``GripselectError``; a ``UsageError`` names the argument.
  Never a bare TypeError / AttributeError / ValueError / RecursionError.
"""

from __future__ import annotations

import io
import json
import math
import os
import re
import struct
import subprocess
import sys
import time
import zipfile
from importlib import resources
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from fuzzkit import IN_PROCESS_S, STATS, Hang, settings_for, time_limit

CUBE = Path(str(resources.files("gripselect") / "examples" / "cube.flat"))
TASK = "TRANSFER part FROM table TO vise FOR deburring f1"
DEVICES = ["-g", "cdws-gripper", "-V", "cdws-vise"]
#: seconds a refusal may take (in-process; a subprocess adds its interpreter's start)
GATE_S = float(os.environ.get("FUZZ_GATE_TIME_LIMIT", "8"))
#: the --max-file-mb the size and bomb cases run under: the bombs stay small on disk
MAX_MB = 1
#: and the same limit for the commands without the option (verify)
ENV = {"GRIPSELECT_MAX_FILE_MB": str(MAX_MB)}

#: the commands whose output file the "output" place replaces (--html needs plotly)
OUTPUT_COMMANDS = ["plan -o", "plan --moveit", "task -o", "summary --csv"] + (
    ["plan --html"] if __import__("importlib.util").util.find_spec("plotly") else [])

PART_SUFFIXES = [".flat", ".step", ".stp", ".p21", ".igs", ".iges", ".brep", ".brp", ".stl", ".obj", ".ply", ".off", ".3mf",
                 ".glb", ".gltf"]

# what the message must say for each kind of hostile object (src/gripselect/gate.py's words)
SAYS = {
    "fifo": r"is not a regular file \(a pipe \(FIFO\)\)",
    "dev-zero": r"is not a regular file \(a character device\)",
    "dev-urandom": r"is not a regular file \(a character device\)",
    "directory": r"this is a folder",
    "link-loop": r"a symbolic link loop",
    "output-fifo": r"a pipe \(FIFO\) that no process reads",
    "dangling-link": r"a link to a file that does not exist",
    "deep": r"nested too deeply",
    "big": r"MiB",
    "bomb": r"unpacks to|decodes to",
}
#: where a place has its own words for a kind (None: any clear refusal)
SAYS_AT = {
    ("batch-output", "big"): r"is not a batch's JSONL records",  # a big file is refused for what it holds
    ("batch-output", "deep"): r"is not a batch's JSONL records",
    ("part:batch", "directory"): None,  # a folder is searched for parts: "no part files found in …"
}
#: kinds run in a subprocess: if the gate let them through, the read would block or fill
#: memory where no alarm reaches
SUBPROCESS_KINDS = {"fifo", "dev-zero", "dev-urandom", "bomb"}


# ======================================================================= places and kinds

#: place → (file name of the hostile object, kinds that apply, the format of its text)
PLACES = {
    "part": (None, ["fifo", "dev-zero", "dev-urandom", "directory", "link-loop", "dangling-link", "empty", "deep", "big",
                    "bomb"], None),
    "gripper": ("gripper.toml", ["fifo", "dev-zero", "dev-urandom", "directory", "link-loop", "dangling-link", "empty",
                                 "deep", "big"], "toml"),
    "vise": ("vise.toml", ["fifo", "dev-zero", "dev-urandom", "directory", "link-loop", "dangling-link", "empty", "deep",
                           "big"], "toml"),
    "setup": ("cell.toml", ["fifo", "dev-zero", "dev-urandom", "directory", "link-loop", "dangling-link", "empty", "deep",
                            "big"], "toml"),
    # a device file named inside a task plan (setup.vise_file), for verify --task
    "task-plan-device": ("plan-vise.toml", ["fifo", "dev-zero", "dev-urandom", "directory", "link-loop", "dangling-link",
                                            "empty", "deep", "big"], "toml"),
    # a device file named inside a setup file (relative to the setup's folder)
    "setup-device": ("named-vise.toml", ["fifo", "dev-zero", "dev-urandom", "directory", "link-loop", "dangling-link",
                                         "empty", "deep", "big"], "toml"),
    "plan-file": ("plan.json", ["fifo", "dev-zero", "dev-urandom", "directory", "link-loop", "dangling-link", "empty",
                                "deep", "big"], "json"),
    "gltf-buffer": ("buf.bin", ["fifo", "dev-zero", "dev-urandom", "directory", "link-loop", "dangling-link", "empty",
                                "big"], None),
    "task-file": ("job.toml", ["fifo", "dev-zero", "dev-urandom", "directory", "link-loop", "dangling-link", "empty",
                               "deep", "big"], "toml"),
    "task-plan": ("task.json", ["fifo", "dev-zero", "dev-urandom", "directory", "link-loop", "dangling-link", "empty",
                                "deep", "big"], "json"),
    "summary": ("out.jsonl", ["fifo", "dev-zero", "dev-urandom", "directory", "link-loop", "dangling-link", "empty",
                              "deep"], "jsonl"),
    # batch -o: read when it exists (to resume), then appended to; an empty file or a
    # dangling link is a new output, so neither is hostile here
    "batch-output": ("records.jsonl", ["fifo", "dev-zero", "dev-urandom", "directory", "link-loop", "deep", "big"],
                     "jsonl"),
    # what the commands write (-o, --html, --moveit, --csv): a pipe that nobody reads would
    # block the write for ever; a device (/dev/null) and a dangling link are written as asked
    "output": ("written.out", ["fifo", "directory", "link-loop"], None),
}

#: the largest file read at each place (bytes): a "big" case is a sparse file one MiB over
LIMIT_BYTES = {"part": MAX_MB << 20, "gltf-buffer": MAX_MB << 20, "gripper": 4 << 20, "vise": 4 << 20,
               "setup": 4 << 20, "setup-device": 4 << 20, "task-plan-device": 4 << 20, "task-file": 1 << 20, "plan-file": 256 << 20, "task-plan": 256 << 20,
               "batch-output": 4 << 20}


@st.composite
def hostile_case(draw):
    # the part more often (12 readers); repeats last: hypothesis favours the first elements
    place = draw(st.sampled_from(sorted(PLACES) + ["part"] * 2))
    name, kinds, _ = PLACES[place]
    suffix = None
    if place == "part":
        suffix = draw(st.sampled_from(PART_SUFFIXES))
        kinds = [k for k in kinds if k != "bomb" or suffix in (".3mf", ".glb")]
    kind = draw(st.sampled_from(kinds))
    depth = draw(st.integers(10_000, 100_000)) if kind == "deep" else 0
    shape = draw(st.sampled_from(["array", "table"])) if kind == "deep" else None
    bomb_mb = draw(st.integers(48, 128)) if kind == "bomb" else 0
    command = None
    if place == "part":
        command = draw(st.sampled_from(["plan", "inspect", "verify", "task", "batch"]))
    elif place == "gripper":
        command = draw(st.sampled_from(["plan", "verify", "task"]))
    elif place == "setup":
        command = draw(st.sampled_from(["plan", "task"]))
    elif place == "output":
        command = draw(st.sampled_from(OUTPUT_COMMANDS))
    elif place == "gltf-buffer":
        command = draw(st.sampled_from(["plan", "inspect"]))
        name = draw(st.sampled_from(["buf.bin", "tex.png"]))  # the buffer or an image
        if name == "tex.png" and kind == "empty":  # an image is never decoded (materials are not read)
            kind = "dangling-link"
    return {"place": place, "kind": kind, "suffix": suffix, "name": name, "depth": depth, "shape": shape,
            "bomb_mb": bomb_mb, "command": command}


def _deep_text(fmt: str, depth: int, shape: str) -> str:
    if fmt == "toml":
        return ("x = " + "[" * depth + "]" * depth if shape == "array"
                else "x = " + "{a = " * depth + "1" + " }" * depth) + "\n"
    if fmt == "json":
        return "[" * depth + "]" * depth if shape == "array" else '{"a": ' * depth + "1" + "}" * depth
    if fmt == "xml":
        return '<?xml version="1.0"?>' + "<a>" * depth + "</a>" * depth
    if fmt == "step":  # an entity whose parameter list nests
        return ("ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION((''),'2;1');\nFILE_NAME('','',(''),(''),'','','');\n"
                "FILE_SCHEMA(('AUTOMOTIVE_DESIGN'));\nENDSEC;\nDATA;\n#1=CARTESIAN_POINT(''," + "(" * depth + "0."
                + ")" * depth + ");\nENDSEC;\nEND-ISO-10303-21;\n")
    return "[" * depth + "]" * depth


def _glb(doc: dict, binary: bytes) -> bytes:
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    binary += b"\0" * (-len(binary) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(binary), 0x004E4942) + binary
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


def _box_buffers() -> tuple[bytes, dict]:
    """A 10 mm cube's triangles as glTF buffer bytes and the accessors/views describing them."""
    import numpy as np
    import trimesh

    m = trimesh.creation.box(extents=(10, 10, 10))
    v = np.asarray(m.vertices, dtype="<f4").tobytes()
    f = np.asarray(m.faces, dtype="<u4").tobytes()
    lo, hi = m.vertices.min(axis=0).tolist(), m.vertices.max(axis=0).tolist()
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "material": 0}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": len(m.vertices), "type": "VEC3", "min": lo, "max": hi},
            {"bufferView": 1, "componentType": 5125, "count": 3 * len(m.faces), "type": "SCALAR"},
        ],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": len(v)},
                        {"buffer": 0, "byteOffset": len(v), "byteLength": len(f)}],
        "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1]}}],
    }
    return v + f, doc


def _png_bomb(mb: int) -> bytes:
    """A grey PNG of about ``mb`` million pixels: a few KB packed, ``mb`` MB decoded (4× as RGBA)."""
    import zlib

    side = int(math.sqrt(mb * 1e6))
    raw = zlib.compress((b"\0" + b"\0" * side) * side, 9)

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", side, side, 8, 0, 0, 0, 0))
            + chunk(b"IDAT", raw) + chunk(b"IEND", b""))


def _bomb(suffix: str, mb: int) -> bytes:
    if suffix == ".3mf":  # a member of zeros, deflated about 1000:1
        out = io.BytesIO()
        with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as z:
            z.writestr("3D/3dmodel.model", b"\0" * (mb << 20))
        return out.getvalue()
    # a GLB with a box and a texture that decodes to mb megapixels
    data, doc = _box_buffers()
    png = _png_bomb(mb)
    doc["bufferViews"].append({"buffer": 0, "byteOffset": len(data), "byteLength": len(png)})
    doc["buffers"] = [{"byteLength": len(data) + len(png)}]
    doc["images"] = [{"bufferView": 2, "mimeType": "image/png"}]
    doc["textures"] = [{"source": 0}]
    doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = {"index": 0}
    doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = 0  # any VEC… accessor: decoding is the point
    return _glb(doc, data + png)


def _make(kind: str, path: Path, fmt: str | None, case: dict) -> None:
    """The hostile object ``kind`` at ``path``."""
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "dev-zero":
        path.symlink_to("/dev/zero")
    elif kind == "dev-urandom":
        path.symlink_to("/dev/urandom")
    elif kind == "directory":
        path.mkdir()
    elif kind == "link-loop":
        other = path.with_name(path.name + ".other")
        path.symlink_to(other)
        other.symlink_to(path)
    elif kind == "dangling-link":
        path.symlink_to(path.with_name("gone-" + path.name))
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "deep":
        text = _deep_text(fmt, case["depth"], case["shape"]).encode()
        if fmt == "xml":  # a 3MF package: the model is XML inside a zip
            out = io.BytesIO()
            with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as z:
                z.writestr("3D/3dmodel.model", text)
            text = out.getvalue()
        elif fmt == "glb":
            text = _glb_with_json(text)
        path.write_bytes(text)
    elif kind == "big":  # sparse: nothing on disk
        with open(path, "wb") as fh:
            fh.truncate(LIMIT_BYTES[case["place"]] + (1 << 20))
    elif kind == "bomb":
        path.write_bytes(_bomb(case["suffix"], case["bomb_mb"]))
    else:
        raise AssertionError(kind)


def _glb_with_json(js: bytes) -> bytes:
    js += b" " * (-len(js) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


_PART_FMT = {".step": "step", ".stp": "step", ".p21": "step", ".gltf": "json", ".3mf": "xml", ".glb": "glb"}


@pytest.fixture(scope="module")
def cube_files(tmp_path_factory):
    """A valid plan file and task plan of the cube, for the places beside a hostile one."""
    from typer.testing import CliRunner

    from gripselect.cli import app

    d = tmp_path_factory.mktemp("gate-valid")
    runner = CliRunner()
    plan_json, task_json = d / "cube-plan.json", d / "cube-task.json"
    r = runner.invoke(app, ["plan", str(CUBE), *DEVICES, "--rest-on", "f4", "-o", str(plan_json)])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["task", str(CUBE), TASK, *DEVICES, "-o", str(task_json)])
    assert r.exit_code == 0 and task_json.is_file(), r.output  # a sequence: verify --task reads its devices
    records = d / "cube-records.jsonl"
    r = runner.invoke(app, ["batch", str(CUBE), "-o", str(records), *DEVICES, "--rest-on", "f4", "--no-progress", "-j", "1"])
    assert r.exit_code == 0 and records.is_file(), r.output
    return {"plan": plan_json, "task": task_json, "records": records}


def _command(case: dict, d: Path, valid: dict) -> tuple[list[str], Path, list[str]]:
    """(CLI arguments, the hostile object's path, names the message may use for it)."""
    place, cmd = case["place"], case["command"]
    if place == "part":
        target = d / ("part" + case["suffix"])
        args = {"plan": ["plan", str(target), *DEVICES, "--rest-on", "auto"],
                "inspect": ["inspect", str(target)],
                "verify": ["verify", str(target), str(valid["plan"])],
                "task": ["task", str(target), TASK, *DEVICES],
                "batch": ["batch", str(target), "-o", str(d / "records.jsonl"), *DEVICES, "--rest-on", "auto",
                          "--no-progress", "-j", "1", "--timeout", "60"]}[cmd]
        return args + ["--max-file-mb", str(MAX_MB)] if cmd != "verify" else args, target, [str(target), target.name]
    target = d / case["name"]
    names = [str(target), target.name]
    if place == "gripper":
        args = {"plan": ["plan", str(CUBE), "-g", str(target), "-V", "cdws-vise", "--rest-on", "f4"],
                "verify": ["verify", str(CUBE), str(valid["plan"]), "-g", str(target)],
                "task": ["task", str(CUBE), TASK, "-g", str(target), "-V", "cdws-vise"]}[cmd]
    elif place == "vise":
        args = ["plan", str(CUBE), "-g", "cdws-gripper", "-V", str(target), "--rest-on", "f4"]
    elif place == "setup":
        args = (["plan", str(CUBE), "--setup", str(target)] if cmd == "plan"
                else ["task", str(CUBE), TASK, "--setup", str(target)])
    elif place == "setup-device":
        cell = d / "cell.toml"
        cell.write_text(f'gripper = "cdws-gripper"\nvise = "{target.name}"\n[part]\nrest_on = "f4"\n')
        args = ["plan", str(CUBE), "--setup", str(cell)]
    elif place == "task-plan-device":
        doc = json.loads(valid["task"].read_text())
        doc["setup"]["vise_file"] = str(target)
        (d / "task.json").write_text(json.dumps(doc))
        args = ["verify", str(CUBE), str(d / "task.json"), "--task"]
    elif place == "plan-file":
        args = ["verify", str(CUBE), str(target)]
    elif place == "task-plan":
        args = ["verify", str(CUBE), str(target), "--task"]
    elif place == "task-file":
        args = ["task", str(CUBE), "--task", str(target), *DEVICES]
    elif place == "summary":
        args = ["summary", str(target)]
    elif place == "output":
        args = {"plan -o": ["plan", str(CUBE), *DEVICES, "--rest-on", "f4", "-o", str(target)],
                "plan --moveit": ["plan", str(CUBE), *DEVICES, "--rest-on", "f4", "--moveit", str(target)],
                "plan --html": ["plan", str(CUBE), *DEVICES, "--rest-on", "f4", "--html", str(target)],
                "task -o": ["task", str(CUBE), TASK, *DEVICES, "-o", str(target)],
                "summary --csv": ["summary", str(valid["records"]), "--csv", str(target)]}[cmd]
    elif place == "batch-output":
        args = ["batch", str(CUBE), "-o", str(target), "-g", "cdws-gripper", "--rest-on", "f4", "--no-progress", "-j", "1"]
    elif place == "gltf-buffer":
        part = d / "part.gltf"
        data, doc = _box_buffers()
        if target.suffix == ".bin":  # the hostile object is the buffer holding the triangles
            doc["buffers"] = [{"uri": target.name, "byteLength": len(data)}]
        else:
            (d / "box.bin").write_bytes(data)
            doc["buffers"] = [{"uri": "box.bin", "byteLength": len(data)}]
            doc["images"] = [{"uri": target.name}]
            doc["textures"] = [{"source": 0}]
            doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = {"index": 0}
        part.write_text(json.dumps(doc))
        args = ([cmd, str(part)] + (DEVICES + ["--rest-on", "auto"] if cmd == "plan" else [])
                + ["--max-file-mb", str(MAX_MB)])
    else:
        raise AssertionError(place)
    return args, target, names


def _run_in_process(args: list[str], what: str) -> tuple[int, str, float]:
    from typer.testing import CliRunner

    from gripselect.cli import app

    t0 = time.monotonic()
    with time_limit(IN_PROCESS_S, what):
        res = CliRunner().invoke(app, args, env=ENV)
    seconds = time.monotonic() - t0
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        if isinstance(res.exception, Hang):
            raise res.exception
        import traceback

        tb = "".join(traceback.format_exception(res.exception))
        return 99, f"{res.output}\nTraceback (in-process):\n{tb}", seconds
    return res.exit_code, res.output, seconds


#: the child: gripselect's CLI, then its own peak RSS (VmHWM: a fork's inherited maxrss would
#: hide it) on stderr at exit
_CHILD = r"""
import atexit, sys
def _peak():
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    sys.stderr.write("\nFUZZ-PEAK-KIB " + line.split()[1] + "\n")
    except OSError:
        pass
atexit.register(_peak)
sys.argv = ["gripselect"] + sys.argv[1:]
from gripselect.cli import main
main()
"""


def _run_subprocess(args: list[str], timeout: float) -> tuple[int, str, float, int | None]:
    """(exit code, stderr + stdout, seconds, the child's peak RSS in KiB or None); exit -1
    when it ran over ``timeout`` (then it and its children are killed)."""
    import tempfile

    env = dict(os.environ, **ENV)
    src = str(Path(__file__).resolve().parents[1] / "src")
    env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    with tempfile.TemporaryFile() as log:
        t0 = time.monotonic()
        proc = subprocess.Popen([sys.executable, "-c", _CHILD, *args], stdin=subprocess.DEVNULL, stdout=log,
                                stderr=subprocess.STDOUT, env=env, start_new_session=True)
        try:
            code = proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            code = -1
        finally:
            try:  # the child and anything it started
                os.killpg(proc.pid, 9)
            except (ProcessLookupError, PermissionError):
                pass
            proc.wait()
        seconds = time.monotonic() - t0
        log.seek(0)
        output = log.read().decode("utf-8", "replace")
    peak = None
    m = re.search(r"\nFUZZ-PEAK-KIB (\d+)\n", output)
    if m:
        peak = int(m.group(1))
        output = output[: m.start()] + output[m.end():]
    if code == -1:
        output = f"no result after {timeout:g} s\n{output}"
    return code, output, seconds, peak


@pytest.fixture(scope="module")
def base_rss(tmp_path_factory):
    """Peak RSS (KiB) of `inspect` on a small valid 3MF and GLB: what a bomb is measured against."""
    import trimesh

    d = tmp_path_factory.mktemp("gate-base")
    peaks = {}
    for suffix in (".3mf", ".glb"):
        f = d / ("box" + suffix)
        trimesh.creation.box(extents=(10, 10, 10)).export(f)
        code, output, _, rss = _run_subprocess(["inspect", str(f)], timeout=120)
        assert code == 0, output
        peaks[suffix] = rss
    return peaks


def _batch_record(records: Path, code: int, output: str, harmless: bool) -> tuple[str, list[str]]:
    """(the text the oracle reads: the part's record's error, problems so far) after a batch
    of one hostile part."""
    problems = [] if code == 0 else [f"batch exit {code}, not 0 (a part that cannot be planned is a record)"]
    try:
        recs = [json.loads(line) for line in records.read_text().splitlines() if line.strip()]
    except (OSError, ValueError) as exc:
        return output, problems + [f"no records ({exc})"]
    if len(recs) != 1:
        return output, problems + [f"{len(recs)} records, not 1"]
    rec = recs[0]
    if harmless:
        return rec.get("error") or rec["path"], problems
    if rec.get("status") != "error":
        problems.append(f"record status {rec.get('status')!r}, not error")
    return f"{rec.get('error')}\n--- batch output:\n{output}", problems


def check_hostile(d: Path, cube_files: dict, base_rss: dict, case: dict) -> None:
    """Make the hostile object of ``case`` in the folder ``d``, run the CLI on it, apply the oracle."""
    place, kind = case["place"], case["kind"]
    target_name = f"{place}:{kind}"
    args, target, names = _command(case, d, cube_files)
    fmt = PLACES[place][2] or _PART_FMT.get(case["suffix"] or "", "text")
    _make(kind, target, fmt, case)
    batch = place == "part" and case["command"] == "batch"
    rss = None
    if kind in SUBPROCESS_KINDS or batch:  # batch: its worker processes, as on the command line
        code, output, seconds, rss = _run_subprocess(args, timeout=max(60.0 if batch else 30.0, 3 * GATE_S))
    else:
        code, output, seconds = _run_in_process(args, " ".join(args))
    problems = []
    # a GLB's texture is never decoded (materials are not read), so its "bomb" may read
    # and plan: the oracle there is the peak memory
    harmless = kind == "bomb" and case["suffix"] == ".glb"
    if batch and kind != "directory":
        # batch goes on: the part's record says what is wrong with it (a folder is searched
        # for parts instead, and an empty one is exit 2)
        output, problems = _batch_record(d / "records.jsonl", code, output, harmless)
    elif code != 2 and not (harmless and code in (0, 1)):
        problems.append(f"exit {code}, not 2")
    if "Traceback" in output or "internal error" in output:
        problems.append("a traceback or an internal error")
    if not harmless and not any(n in output for n in names):
        problems.append(f"the output does not name {target.name}")
    said = SAYS_AT.get(("part:batch" if batch else place, kind), SAYS.get(kind))
    if place == "output" and kind == "fifo":
        said = SAYS["output-fifo"]
    deep_here = kind != "deep" or fmt in ("toml", "json")  # other formats: any clear refusal
    if said and deep_here and not harmless and not re.search(said, output):
        problems.append(f"the output does not say /{said}/")
    limit = GATE_S + (3.0 if kind in SUBPROCESS_KINDS else 0.0) + (15.0 if batch else 0.0)  # a pool's start
    if kind not in ("empty", "deep") and seconds > limit:
        problems.append(f"took {seconds:.1f} s (limit {limit:g} s)")
    base = base_rss.get(case["suffix"])
    if kind == "bomb" and rss is not None and base is not None and rss > base + (case["bomb_mb"] << 10) // 2:
        problems.append(f"peak memory {rss >> 10} MiB, against {base >> 10} MiB for a small file: "
                        f"the {case['bomb_mb']} MB bomb was unpacked")
    STATS["gate:" + place]["FAILED" if problems else f"{kind} {'batch ' if batch else ''}exit {code}"] += 1
    if problems:
        raise AssertionError(f"{target_name}: gripselect {' '.join(args)}: {'; '.join(problems)}\n--- output:\n"
                             f"{output[-3000:]}")


@settings_for(60, 0.5)
@given(case=hostile_case())
def test_fuzz_hostile_file(tmp_path_factory, cube_files, base_rss, case):
    check_hostile(tmp_path_factory.mktemp("gate", numbered=True), cube_files, base_rss, case)


def _case(place, kind, *, suffix=None, name=None, command=None, depth=0, shape=None, bomb_mb=0):
    return {"place": place, "kind": kind, "suffix": suffix, "name": name or PLACES[place][0], "depth": depth,
            "shape": shape, "bomb_mb": bomb_mb, "command": command}


#: what this fuzzer found (each failed the oracle before its fix; see tests/fuzz_corpus/README.md)
FOUND = {
    "plan-file-link-loop": _case("plan-file", "link-loop"),
    "plan-file-dangling-link": _case("plan-file", "dangling-link"),
    "plan-file-fifo": _case("plan-file", "fifo"),
    "task-file-fifo": _case("task-file", "fifo"),
    "task-file-dev-zero": _case("task-file", "dev-zero"),
    "task-file-deep": _case("task-file", "deep", depth=20_000, shape="array"),
    "task-file-big": _case("task-file", "big"),
    "task-file-directory": _case("task-file", "directory"),
    "task-plan-fifo": _case("task-plan", "fifo"),
    "task-plan-deep": _case("task-plan", "deep", depth=20_000, shape="table"),
    "summary-deep": _case("summary", "deep", depth=20_000, shape="array"),
    "summary-link-loop": _case("summary", "link-loop"),
    "summary-dev-urandom": _case("summary", "dev-urandom"),
    "gltf-buffer-empty": _case("gltf-buffer", "empty", name="buf.bin", command="inspect"),
    "gltf-buffer-big": _case("gltf-buffer", "big", name="buf.bin", command="inspect"),
    "glb-texture-bomb": _case("part", "bomb", suffix=".glb", command="inspect", bomb_mb=96),
    "batch-output-deep": _case("batch-output", "deep", depth=20_000, shape="array"),  # was exit 3 (RecursionError)
    "batch-output-link-loop": _case("batch-output", "link-loop"),
    "batch-output-fifo": _case("batch-output", "fifo"),
    "batch-part-link-loop": _case("part", "link-loop", suffix=".step", command="batch"),
    "batch-part-dev-zero": _case("part", "dev-zero", suffix=".stl", command="batch"),
    "output-fifo-plan": _case("output", "fifo", command="plan -o"),  # blocked for ever in open()
    "output-fifo-task": _case("output", "fifo", command="task -o"),
    "output-directory-summary": _case("output", "directory", command="summary --csv"),
    "output-link-loop-moveit": _case("output", "link-loop", command="plan --moveit"),
}


@pytest.mark.parametrize("label", sorted(FOUND))
def test_what_the_gate_fuzzer_found(tmp_path, cube_files, base_rss, label):
    check_hostile(tmp_path, cube_files, base_rss, FOUND[label])



# ===================================================================== the API with wrong types


class _Opaque:
    """An object of no type gripselect knows."""

    def __repr__(self):
        return "<opaque>"


@pytest.fixture(scope="module")
def hostile_values(tmp_path_factory):
    """(label, value) pairs: wrong types, out-of-range numbers, junk containers, devices in
    the wrong slot, a folder."""
    from gripselect.batch import Settings, WorkerLimits
    from gripselect.devices import load_gripper, load_setup, load_vise
    from gripselect.limits import Limits
    from gripselect.poses import GraspOptions
    from gripselect.readers import read_part
    from gripselect.tolerances import DEFAULT_TOLERANCES

    folder = tmp_path_factory.mktemp("a-folder")
    setup_file = folder / "cell.toml"
    setup_file.write_text('gripper = "cdws-gripper"\nvise = "cdws-vise"\n')
    values = [
        ("None", None), ("True", True), ("False", False), ("0", 0), ("1", 1), ("-1", -1), ("2**64", 2**64),
        ("-2**100", -(2**100)), ("10**400", 10**400), ("nan", math.nan), ("inf", math.inf), ("-inf", -math.inf),
        ("-1.0", -1.0), ("0.0", 0.0), ("1e308", 1e308), ("1e-320", 1e-320), ("1j", 1j), ("''", ""), ("' '", " "),
        ("'x'*10000", "x" * 10000), ("NUL", "\0"), ("'f4\\n'", "f4\n"), ("b'f4'", b"f4"), ("b''", b""),
        ("[]", []), ("[None]", [None]), ("[1, 'a']", [1, "a"]), ("()", ()), ("(1, 2, 3)", (1, 2, 3)),
        ("(nan, 0, 0)", (math.nan, 0.0, 0.0)), ("{}", {}), ("{'a': 1}", {"a": 1}), ("{1, 2}", {1, 2}),
        ("object()", object()), ("opaque", _Opaque()), ("Ellipsis", ...),
        ("a lambda", lambda *a, **k: None), ("int type", int),
        ("folder Path", folder), ("folder str", str(folder)),
        ("a Vise", load_vise("cdws-vise")), ("a Gripper", load_gripper("cdws-gripper")),
        ("a Setup", load_setup(setup_file)), ("Tolerances", DEFAULT_TOLERANCES), ("GraspOptions", GraspOptions()),
        ("Limits", Limits()), ("WorkerLimits", WorkerLimits()), ("Settings", Settings(gripper="cdws-gripper")),
        ("a Part", read_part(CUBE)),
    ]
    return values


#: entry point → the arguments a hostile value may replace
API_ARGS = {
    "plan": ["part", "gripper", "vise", "setup", "rest_on", "expose", "scoring", "units", "solid", "tolerances",
             "geometry", "grasp_options", "stable", "material", "density", "limits", "posing", "handover",
             "handover_clearance", "min_contact_width", "suggest", "progress"],
    "task": ["part", "command", "gripper", "vise", "setup", "rest_on", "scoring", "units", "solid", "tolerances",
             "grasp_options", "material", "density", "limits", "handover_clearance", "vise_at", "regrasp"],
    "read_part": ["path", "units", "solid", "tolerances", "limits"],
    "Settings": ["gripper", "vise", "setup", "rest_on", "expose", "scoring", "units", "material", "density",
                 "approach_step", "table_clearance", "geometry", "posing", "handover", "handover_clearance",
                 "min_contact_width", "max_faces", "max_file_mb"],
    # scheduler: a string would be an address dask connects to; only the types are fuzzed
    "run_batch": ["inputs", "output", "settings", "jobs", "scheduler", "limits", "retry_failed", "progress", "full",
                  "reports"],
    "load_gripper": ["source"], "load_vise": ["source"], "load_setup": ["source"],
    "part_from_object": ["obj", "units", "solid", "name", "tolerances", "limits"],
    "GraspOptions": ["approach_step_deg", "table_clearance", "contact_gap", "approach_clearance", "max_poses"],
    "Limits": ["max_faces", "max_triangles", "max_file_mb"],
}
#: words a UsageError may use for an argument besides its name (the CLI option it mirrors)
ALIASES = {"units": ["--units"], "jobs": ["--jobs"], "solid": ["--solid"], "density": ["--density"],
           "approach_step_deg": ["--approach-step"], "table_clearance": ["--table-clearance"],
           "max_faces": ["--max-faces"], "max_triangles": ["--max-triangles"], "max_file_mb": ["--max-file-mb"],
           "handover": ["handover"], "posing": ["posing"], "scoring": ["scoring"], "material": ["material"],
           "command": ["task"]}


def _call(entry: str, arg: str, value, tmp: Path):
    """Call ``entry`` with its fast, valid base arguments and ``arg`` = ``value``."""
    import gripselect
    from gripselect.batch import Settings, run_batch
    from gripselect.devices import load_gripper, load_setup, load_vise
    from gripselect.limits import Limits
    from gripselect.poses import GraspOptions
    from gripselect.readers import part_from_object, read_part

    if entry == "plan":
        kw = dict(part=CUBE, gripper="cdws-gripper", vise="cdws-vise", rest_on="f4", geometry=False)
        kw[arg] = value
        return gripselect.plan(kw.pop("part"), **kw)
    if entry == "task":
        kw = dict(part=CUBE, command=TASK, gripper="cdws-gripper", vise="cdws-vise", rest_on="f4")
        kw[arg] = value
        return gripselect.task(kw.pop("part"), kw.pop("command"), **kw)
    if entry == "read_part":
        kw = dict(path=CUBE)
        kw[arg] = value
        return read_part(kw.pop("path"), **kw)
    if entry == "Settings":
        s = Settings(**{"gripper": "cdws-gripper", arg: value})
        return s.validate()
    if entry == "run_batch":
        kw = dict(inputs=[str(CUBE)], output=tmp / "out.jsonl",
                  settings=Settings(gripper="cdws-gripper", rest_on="f4", geometry=False), jobs=1, progress=False)
        kw[arg] = value
        if arg == "inputs" and isinstance(value, (str, os.PathLike)) and os.path.isdir(value):
            return None  # a folder of inputs is valid: it would be searched, and this one is empty
        return run_batch(kw.pop("inputs"), kw.pop("output"), kw.pop("settings"), **kw)
    if entry in ("load_gripper", "load_vise", "load_setup"):
        return {"load_gripper": load_gripper, "load_vise": load_vise, "load_setup": load_setup}[entry](value)
    if entry == "part_from_object":
        import trimesh

        kw = dict(obj=trimesh.creation.box(extents=(10, 10, 10)))
        kw[arg] = value
        return part_from_object(kw.pop("obj"), **kw)
    if entry == "GraspOptions":
        return GraspOptions(**{arg: value})
    if entry == "Limits":
        return Limits(**{arg: value})
    raise AssertionError(entry)


#: the entry points drawn, the main ones more often
_ENTRIES = sorted(API_ARGS) + ["plan"] * 3 + ["task", "read_part", "Settings", "run_batch"]  # repeats last


@st.composite
def api_case(draw, n_values: int):
    entry = draw(st.sampled_from(_ENTRIES))
    arg = draw(st.sampled_from(API_ARGS[entry]))
    return entry, arg, draw(st.integers(0, n_values - 1))


def check_api(entry: str, arg: str, label: str, value, tmp: Path):
    """Call, apply the oracle; return the GripselectError raised, or the call's result."""
    from gripselect.errors import GripselectError, UsageError

    if entry == "run_batch" and arg == "scheduler" and isinstance(value, str):
        value = None if not value.strip() else 3  # never an address: see API_ARGS
    if arg == "progress" and callable(value) and not isinstance(value, bool):
        return None  # a progress callback that raises is the caller's exception: not fuzzed
    target = f"api:{entry}"
    call = f"{entry}({arg}={label})"
    cwd = os.getcwd()
    os.chdir(tmp)  # a relative junk path (' ', 'f4\n') that is created lands in the test's folder
    try:
        with time_limit(IN_PROCESS_S, call):
            result = _call(entry, arg, value, tmp)
    except GripselectError as exc:
        STATS[target][type(exc).__name__] += 1
        if type(exc) is UsageError:  # names the argument, or shows the value it refuses
            words = [arg, *ALIASES.get(arg, [])]
            if isinstance(value, (str, os.PathLike)) and os.fspath(value).strip():
                words.append(os.fspath(value).strip()[:200])
            if not any(w in str(exc) for w in words) and repr(value)[:200] not in str(exc):
                STATS[target]["FAILED"] += 1
                raise AssertionError(f"{call}: the UsageError does not name {arg!r}: {exc}") from None
        return exc
    except Hang:
        STATS[target]["FAILED"] += 1
        raise
    except BaseException as exc:
        if isinstance(exc, KeyboardInterrupt):
            raise
        STATS[target]["FAILED"] += 1
        raise AssertionError(f"{call}: {type(exc).__name__} (not a GripselectError): {exc}") from exc
    finally:
        os.chdir(cwd)
    STATS[target]["returned"] += 1
    return result


@settings_for(100, 0.5)
@given(data=st.data())
def test_fuzz_api_types(tmp_path_factory, hostile_values, data):
    entry, arg, i = data.draw(api_case(len(hostile_values)))
    label, value = hostile_values[i]
    check_api(entry, arg, label, value, tmp_path_factory.mktemp("api", numbered=True))


def test_an_output_pipe_with_a_reader_and_dev_null_are_written(tmp_path):
    """What the output gate must not refuse: a pipe that a process reads (``-o >(jq .)``)
    gets the whole plan; ``-o /dev/null`` is written (and discarded)."""
    import threading

    from typer.testing import CliRunner

    from gripselect.cli import app

    fifo = tmp_path / "plan.pipe"
    os.mkfifo(fifo)
    rfd = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)  # the reader is there before the writer
    os.set_blocking(rfd, True)
    hold = os.open(fifo, os.O_WRONLY)  # a second writer: no end of file before the CLI has written
    got = []

    def read_all():
        with os.fdopen(rfd, "rb") as fh:
            got.append(fh.read())

    reader = threading.Thread(target=read_all)
    reader.start()
    with time_limit(IN_PROCESS_S, "plan -o PIPE"):
        r = CliRunner().invoke(app, ["plan", str(CUBE), *DEVICES, "--rest-on", "f4", "-o", str(fifo)])
    os.close(hold)
    reader.join(IN_PROCESS_S)
    assert r.exit_code == 0, r.output
    assert json.loads(got[0])["schema"] == "gripselect.plan/1"
    r = CliRunner().invoke(app, ["plan", str(CUBE), *DEVICES, "--rest-on", "f4", "-o", os.devnull])
    assert r.exit_code == 0, r.output


#: (entry, argument, the value) the API fuzzer found ending in a bare exception (or, for
#: rest_on, a crash where the value is valid); each is now a GripselectError naming it
FOUND_API = [
    ("plan", "rest_on", (0, 0, -1)),  # 3 numbers, as documented: was AttributeError 'tuple' … 'strip'
    ("plan", "rest_on", (math.nan, 0.0, 0.0)),
    ("plan", "density", 10**400),  # OverflowError: int too large to convert to float
    ("plan", "handover_clearance", 10**400),
    ("plan", "gripper", "x" * 10000),  # OSError: File name too long
    ("task", "part", 3),  # TypeError from Path()
    ("task", "command", 3),  # "task: empty task": the value never named (see _FOUND_SAYS)
    ("task", "tolerances", None),  # AttributeError
    ("read_part", "path", None),
    ("read_part", "tolerances", 1.0),
    ("load_setup", "source", 3),
    ("load_gripper", "source", "x" * 10000),
    ("part_from_object", "units", [None]),  # TypeError: unhashable type
    ("part_from_object", "tolerances", None),
    ("GraspOptions", "table_clearance", 10**400),
    ("Limits", "max_faces", 10**400),
    ("Settings", "gripper", 3),
    ("Settings", "vise", []),  # TypeError: unhashable type
    ("Settings", "setup", 3),
    ("Settings", "min_contact_width", 10**400),
    ("run_batch", "inputs", []),  # "no part files found in " (nothing named)
    ("run_batch", "output", "o\0.jsonl"),  # ValueError: embedded null byte
    ("run_batch", "output", "x" * 10000),
    ("run_batch", "reports", "r\0"),
    ("run_batch", "scheduler", 3),  # handed to dask's Client (see _FOUND_SAYS)
    ("run_batch", "jobs", "2"),  # TypeError: '<' not supported
]


#: what the message must say where the oracle's "names the argument" held before the fix
_FOUND_SAYS = {("task", "command"): r"^command: expected a task .* found 3 \(int\)$",
               ("run_batch", "scheduler"): r"^scheduler: expected a dask scheduler address"}


@pytest.mark.parametrize("entry,arg,value", FOUND_API, ids=lambda v: repr(v)[:24])
def test_what_the_api_fuzzer_found(tmp_path, entry, arg, value):
    from gripselect.errors import GripselectError

    out = check_api(entry, arg, repr(value)[:40], value, tmp_path)
    if entry == "plan" and value == (0, 0, -1):  # the direction as numbers plans as the same direction in text
        same = _call("plan", "rest_on", "0,0,-1", tmp_path)
        import numpy as np

        assert np.allclose(out.placement.down, same.placement.down) and out.placement.faces == same.placement.faces
        assert out.selection.status == same.selection.status
    else:
        assert isinstance(out, GripselectError), out
        if (entry, arg) in _FOUND_SAYS:
            assert re.search(_FOUND_SAYS[entry, arg], str(out)), str(out)

