"""Issue 20: exit codes keep their meaning.  Every CLI command, run on every input of the
fuzz corpus (inputs that once broke a reader), exits 0, 1 or 2: never 3 (an internal
error), never a traceback, never a signal."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

CORPUS = Path(__file__).parent / "fuzz_corpus"
DATA = Path(__file__).parent / "data"
EXAMPLES = Path(__file__).resolve().parents[1] / "src" / "gripselect" / "examples"
EXE = Path(sys.executable).with_name("gripselect")
PARTS = sorted(p for p in CORPUS.rglob("*") if p.is_file() and p.suffix not in (".json", ".md", ".toml"))
SETUPS = sorted(p for p in CORPUS.rglob("*.toml"))


def _commands(tmp: Path) -> list[tuple[str, list[str]]]:
    out = []
    dev = ["-g", str(DATA / "test-gripper.toml"), "-V", str(DATA / "test-vise.toml")]
    for p in PARTS:
        out.append((f"inspect {p.name}", ["inspect", str(p), "--units", "mm"]))
        out.append((f"plan {p.name}", ["plan", str(p), "--units", "mm", *dev, "--rest-on", "auto", "--json"]))
    for p in PARTS[::4]:  # the task command reads and plans as plan does: a sample
        out.append((f"task {p.name}", ["task", str(p), "TRANSFER part FROM table TO vise FOR deburring f1",
                                       "--units", "mm", *dev]))
    for s in SETUPS:
        out.append((f"plan --setup {s.name}", ["plan", str(EXAMPLES / "cube.flat"), "--setup", str(s)]))
    out.append(("batch corpus", ["batch", str(CORPUS), "-o", str(tmp / "out.jsonl"), *dev, "--no-progress", "-j", "1",
                                 "--timeout", "60"]))
    out.append(("verify a part as its plan", ["verify", str(EXAMPLES / "cube.flat"), str(PARTS[0])]))
    return out


def test_every_command_on_the_fuzz_corpus_exits_0_1_or_2(tmp_path):
    # in this process (the readers fork where a file may crash OCCT); batch in its own
    from typer.testing import CliRunner

    from gripselect.cli import app

    runner = CliRunner()
    bad = []
    for label, args in _commands(tmp_path):
        if args[0] == "batch":
            r = subprocess.run([str(EXE), *args], capture_output=True, text=True, timeout=600)
            code, err = r.returncode, r.stderr
        else:
            res = runner.invoke(app, args)
            code, err = res.exit_code, res.output
            if res.exception is not None and not isinstance(res.exception, SystemExit):
                bad.append(f"{label}: {type(res.exception).__name__}: {res.exception}")
                continue
        if code not in (0, 1, 2) or "Traceback" in err or "internal error" in err:
            bad.append(f"{label}: exit {code}: {(err.strip().splitlines() or [''])[-1][:200]}")
    assert not bad, "\n".join(bad)
