"""Fuzzing the input gate (issue 20): hostile files wherever a file enters, and the
Python API called with values of the wrong type.

Targets (hypothesis tests with small fixed CI budgets; ``make fuzz`` runs
``FUZZ_EXAMPLES`` × a share per target, see tests/fuzzkit.py):

- ``test_fuzz_hostile_file``: a strategy picks the place a file enters — the part (with
  every reader's suffix), a gripper device file (``-g``, also for ``verify`` and
  ``task``), a vise device file (``-V``), a ``--setup`` file, the plan file of
  ``verify``, a glTF part's external buffer or image, the ``--task`` file of ``task``,
  the task plan of ``verify --task``, the records file of ``summary`` — and a hostile
  object made there at test time: a FIFO, a link to /dev/zero or /dev/urandom, a
  folder, a link loop, a dangling link, an empty file, brackets nested 10⁴…10⁵ deep,
  a sparse file past the size limit, a 3MF that unpacks past ``--max-file-mb``, a GLB
  whose PNG texture decodes past it.  The CLI runs on it (``plan`` / ``inspect`` /
  ``verify`` / ``task`` / ``summary`` as fits the place).  Oracle: exit 2; the output
  names the file; it says what is wrong (the gate's words for the kind); no traceback;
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

PART_SUFFIXES = [".flat", ".step", ".stp", ".igs", ".brep", ".stl", ".obj", ".ply", ".off", ".3mf", ".glb", ".gltf"]

# what the message must say for each kind of hostile object (src/gripselect/gate.py's words)
SAYS = {
    "fifo": r"is not a regular file \(a pipe \(FIFO\)\)",
    "dev-zero": r"is not a regular file \(a character device\)",
    "dev-urandom": r"is not a regular file \(a character device\)",
    "directory": r"this is a folder",
    "link-loop": r"a symbolic link loop",
    "dangling-link": r"a link to a file that does not exist",
    "deep": r"nested too deeply",
    "big": r"MiB",
    "bomb": r"unpacks to|decodes to",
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
}

#: the largest file read at each place (bytes): a "big" case is a sparse file one MiB over
LIMIT_BYTES = {"part": MAX_MB << 20, "gltf-buffer": MAX_MB << 20, "gripper": 4 << 20, "vise": 4 << 20,
               "setup": 4 << 20, "task-file": 1 << 20, "plan-file": 256 << 20, "task-plan": 256 << 20}


@st.composite
def hostile_case(draw):
    place = draw(st.sampled_from(sorted(PLACES)))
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
        command = draw(st.sampled_from(["plan", "inspect", "verify", "task"]))
    elif place == "gripper":
        command = draw(st.sampled_from(["plan", "verify", "task"]))
    elif place == "setup":
        command = draw(st.sampled_from(["plan", "task"]))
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


_PART_FMT = {".step": "step", ".stp": "step", ".gltf": "json", ".3mf": "xml", ".glb": "glb"}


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
    assert r.exit_code in (0, 1) and task_json.is_file(), r.output
    return {"plan": plan_json, "task": task_json}


def _command(case: dict, d: Path, valid: dict) -> tuple[list[str], Path, list[str]]:
    """(CLI arguments, the hostile object's path, names the message may use for it)."""
    place, cmd = case["place"], case["command"]
    if place == "part":
        target = d / ("part" + case["suffix"])
        args = {"plan": ["plan", str(target), *DEVICES, "--rest-on", "auto"],
                "inspect": ["inspect", str(target)],
                "verify": ["verify", str(target), str(valid["plan"])],
                "task": ["task", str(target), TASK, *DEVICES]}[cmd]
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
    elif place == "plan-file":
        args = ["verify", str(CUBE), str(target)]
    elif place == "task-plan":
        args = ["verify", str(CUBE), str(target), "--task"]
    elif place == "task-file":
        args = ["task", str(CUBE), "--task", str(target), *DEVICES]
    elif place == "summary":
        args = ["summary", str(target)]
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


def check_hostile(d: Path, cube_files: dict, base_rss: dict, case: dict) -> None:
    """Make the hostile object of ``case`` in the folder ``d``, run the CLI on it, apply the oracle."""
    place, kind = case["place"], case["kind"]
    target_name = f"{place}:{kind}"
    args, target, names = _command(case, d, cube_files)
    fmt = PLACES[place][2] or _PART_FMT.get(case["suffix"] or "", "text")
    _make(kind, target, fmt, case)
    if kind in SUBPROCESS_KINDS:
        code, output, seconds, rss = _run_subprocess(args, timeout=max(30.0, 3 * GATE_S))
    else:
        code, output, seconds = _run_in_process(args, " ".join(args))
    problems = []
    # a GLB's texture is never decoded (materials are not read), so its "bomb" may read
    # and plan: the oracle there is the peak memory
    harmless = kind == "bomb" and case["suffix"] == ".glb"
    if code != 2 and not (harmless and code in (0, 1)):
        problems.append(f"exit {code}, not 2")
    if "Traceback" in output or "internal error" in output:
        problems.append("a traceback or an internal error")
    if not harmless and not any(n in output for n in names):
        problems.append(f"the output does not name {target.name}")
    said = SAYS.get(kind)
    deep_here = kind != "deep" or fmt in ("toml", "json")  # other formats: any clear refusal
    if said and deep_here and not harmless and not re.search(said, output):
        problems.append(f"the output does not say /{said}/")
    limit = GATE_S + (3.0 if kind in SUBPROCESS_KINDS else 0.0)
    if kind not in ("empty", "deep") and seconds > limit:
        problems.append(f"took {seconds:.1f} s (limit {limit:g} s)")
    base = base_rss.get(case["suffix"])
    if kind == "bomb" and rss is not None and base is not None and rss > base + (case["bomb_mb"] << 10) // 2:
        problems.append(f"peak memory {rss >> 10} MiB, against {base >> 10} MiB for a small file: "
                        f"the {case['bomb_mb']} MB bomb was unpacked")
    STATS["gate:" + place]["FAILED" if problems else f"{kind} exit {code}"] += 1
    if problems:
        raise AssertionError(f"{target_name}: gripselect {' '.join(args)}: {'; '.join(problems)}\n--- output:\n"
                             f"{output[-3000:]}")


@settings_for(80, 0.5)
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
}


@pytest.mark.parametrize("label", sorted(FOUND))
def test_what_the_gate_fuzzer_found(tmp_path, cube_files, base_rss, label):
    check_hostile(tmp_path, cube_files, base_rss, FOUND[label])

