"""Light installs: the core plans without the optional extras, and a missing extra is a
clear error naming it (exit 2), never an ImportError traceback."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from importlib import resources
from pathlib import Path

import pytest
from typer.testing import CliRunner

from gripselect.cli import app
from gripselect.errors import MissingExtraError, UsageError
from gripselect.extras import EXTRAS, require

CUBE = str(resources.files("gripselect") / "examples" / "cube.flat")
ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


def _hide(monkeypatch, *names):
    """Make ``import name`` fail as if the package were not installed."""
    for name in names:
        for mod in [m for m in sys.modules if m == name or m.startswith(name + ".")]:
            monkeypatch.setitem(sys.modules, mod, None)
        monkeypatch.setitem(sys.modules, name, None)


def test_require_names_the_extra(monkeypatch):
    _hide(monkeypatch, "mujoco")
    with pytest.raises(MissingExtraError, match=r"install gripselect\[sim\] for verify") as info:
        require("mujoco", "sim", "verify")
    assert isinstance(info.value, UsageError)
    assert info.value.extra == "sim"


def test_verify_without_sim_exit_2(monkeypatch, tmp_path):
    _hide(monkeypatch, "mujoco")
    plan_file = tmp_path / "plan.json"
    plan_file.write_text("{}")
    r = runner.invoke(app, ["verify", CUBE, str(plan_file)])
    assert r.exit_code == 2, r.output
    assert "install gripselect[sim] for verify" in r.stderr
    assert "Traceback" not in r.output


def test_plan_html_without_report_exit_2_before_planning(monkeypatch, tmp_path):
    _hide(monkeypatch, "plotly")
    out = tmp_path / "r.html"
    r = runner.invoke(app, ["plan", CUBE, "-g", "cdws-gripper", "--rest-on", "f4", "--html", str(out)])
    assert r.exit_code == 2, r.output
    assert "install gripselect[report] for the HTML report" in r.stderr
    assert not out.exists()


def test_png_without_matplotlib(monkeypatch, tmp_path):
    from gripselect import plan
    from gripselect.report.html import write_png

    p = plan(CUBE, gripper="cdws-gripper", rest_on="f4")
    _hide(monkeypatch, "matplotlib")
    with pytest.raises(MissingExtraError, match=r"install gripselect\[report\] for the PNG picture"):
        write_png(p, tmp_path / "p.png")


def test_scheduler_without_cluster(monkeypatch, tmp_path):
    _hide(monkeypatch, "distributed")
    r = runner.invoke(app, ["batch", CUBE, "-o", str(tmp_path / "r.jsonl"), "-g", "cdws-gripper",
                            "--scheduler", "tcp://127.0.0.1:1", "--no-progress"])
    assert r.exit_code == 2, r.output
    assert "install gripselect[cluster] for batch --scheduler" in r.stderr


def test_pyproject_extras():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    core = " ".join(meta["dependencies"]).lower()
    for heavy in ("mujoco", "coacd", "dask", "plotly", "matplotlib"):
        assert heavy not in core, heavy
    extras = meta["optional-dependencies"]
    assert {"sim", "cluster", "report", "service", "ros2", "all"} <= set(extras)
    assert any(x.startswith("mujoco") for x in extras["sim"]) and any(x.startswith("coacd") for x in extras["sim"])
    assert any(x.startswith("dask[distributed]") for x in extras["cluster"])
    assert {x.split(">")[0] for x in extras["report"]} == {"plotly", "matplotlib"}
    named = extras["all"][0].split("[")[1].rstrip("]").split(",")
    assert set(named) == {"sim", "cluster", "report", "service", "ros2"}
    assert set(EXTRAS) <= set(named)
    assert "'.[all,test]'" in (ROOT / "Makefile").read_text()


LIGHT = f"""
import sys
from gripselect.cli import main
sys.argv = ["gripselect", "plan", {CUBE!r}, "-g", "cdws-gripper", "-V", "cdws-vise", "--rest-on", "f4", "--json"]
try:
    main()
except SystemExit as e:
    assert not e.code, e.code
heavy = sorted({{m.split(".")[0] for m in sys.modules}} & {{"OCP", "mujoco", "coacd", "dask", "distributed", "plotly", "matplotlib"}})
assert not heavy, heavy
"""


def test_cli_plan_of_flat_file_is_light():
    r = subprocess.run([sys.executable, "-c", LIGHT], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert '"schema": "gripselect.plan/1"' in r.stdout



def test_core_alone_plans_a_step_part(tmp_path):
    # tests/core_step.py hides every optional library (and VTK) as on a core-only install;
    # `make core-check` runs the same script in a fresh core-only venv
    pytest.importorskip("OCP", reason="the STEP reader needs OCP (cadquery-ocp-novtk, a core dependency)")
    r = subprocess.run([sys.executable, str(ROOT / "tests" / "core_step.py"), str(tmp_path)], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "core: planned block.step: status ok" in r.stderr
    assert (tmp_path / "plan.json").is_file()


def test_demo_without_report_runs_the_trial_and_says_what_to_install(tmp_path):
    r = subprocess.run([sys.executable, "-c", """
import importlib.abc, sys
class Hide(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("plotly", "matplotlib"):
            raise ModuleNotFoundError(name, name=name)
sys.meta_path.insert(0, Hide())
from gripselect.cli import main
sys.argv = ["gripselect", "demo", "--output", sys.argv[1]]
main()
""", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "SELECTOR" in r.stdout and (tmp_path / "cube-plan.json").is_file()
    assert "need gripselect[report]" in r.stderr and not (tmp_path / "cube.png").exists()
