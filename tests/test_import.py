"""`import gripselect` and the flat-file path stay light: no OCP, no MuJoCo."""

import subprocess
import sys
from importlib import resources

CUBE = str(resources.files("gripselect") / "examples" / "cube.flat")

CHECK = f"""
import sys
import gripselect
assert not any(m == "OCP" or m.startswith("OCP.") for m in sys.modules), "OCP on import"
assert "mujoco" not in sys.modules, "mujoco on import"
p = gripselect.plan({CUBE!r}, gripper="cdws-gripper", vise="cdws-vise", rest_on="f4", expose=["S2"])
assert (p.selection.clamp, p.selection.grip) == (1, 2)
# (trimesh itself imports python-fcl when present; that one is cheap)
heavy = sorted(m for m in sys.modules if m.split(".")[0] in ("OCP", "mujoco", "coacd", "dask", "distributed", "plotly", "matplotlib"))
assert not heavy, heavy
print("light")
"""


def _prints_light(code: str) -> None:
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "light"


def test_import_is_light():
    _prints_light(CHECK)


CLI_CHECK = f"""
import contextlib, io, sys
from gripselect.cli import main
sys.argv = ["gripselect", "plan", {CUBE!r}, "--gripper", "cdws-gripper", "--vise", "cdws-vise", "--rest-on", "f4",
            "--expose", "S2", "--json"]
out = io.StringIO()
try:
    with contextlib.redirect_stdout(out):
        main()
except SystemExit as exc:
    assert not exc.code, exc.code
assert '"status": "ok"' in out.getvalue()
# typer 0.29 and later coerce every option through pydantic (0.1 s of every command:
# pyproject keeps typer below 0.29); the service's and the CAD stack's modules load only
# when a command needs them
heavy = sorted({{m.split(".")[0] for m in sys.modules}} & {{"pydantic", "fastapi", "sqlalchemy", "uvicorn", "OCP", "mujoco",
                                                        "trimesh", "plotly", "matplotlib", "dask"}})
assert not heavy, heavy
print("light")
"""


def test_the_flat_file_cube_command_loads_no_service_or_cad_stack():
    _prints_light(CLI_CHECK)
