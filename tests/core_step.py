"""Plan a STEP part with the core alone: ``python tests/core_step.py OUT_DIR``.

Every optional library (the sim, cluster and report extras, and VTK, which only
cadquery-ocp carries, not the core's cadquery-ocp-novtk) is made unimportable first,
as on ``pip install gripselect``.  Writes OUT_DIR/block.step (a 40 × 30 × 20 mm block
made with OCP), plans it with the CLI into OUT_DIR/plan.json, checks the plan, and
fails if any optional library was imported.  Run by tests/test_extras.py in the
development venv and by ``make core-check`` in a fresh core-only venv.
"""

import importlib.abc
import json
import sys
from pathlib import Path

HIDDEN = {"mujoco", "coacd", "dask", "distributed", "plotly", "matplotlib", "vtk", "vtkmodules"}


class _Hide(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in HIDDEN:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None


def main(out: Path) -> None:
    sys.meta_path.insert(0, _Hide())
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer

    out.mkdir(parents=True, exist_ok=True)
    step, result = out / "block.step", out / "plan.json"
    w = STEPControl_Writer()
    w.Transfer(BRepPrimAPI_MakeBox(40.0, 30.0, 20.0).Shape(), STEPControl_AsIs)
    w.Write(str(step))

    from gripselect.cli import main as cli

    sys.argv = ["gripselect", "plan", str(step), "-g", "robotiq-2f85", "-V", "orange-vise-ov6-200ds3",
                "--rest-on", "auto", "-o", str(result)]
    try:
        cli()
    except SystemExit as e:
        if e.code:
            raise SystemExit(f"gripselect plan exited {e.code}") from None
    doc = json.loads(result.read_text())
    assert doc["part"]["format"] == "step", doc["part"]
    assert doc["selection"]["status"] == "ok", doc["selection"]
    widths = sorted(round(c["width_mm"], 3) for c in doc["candidates"])
    assert widths == [20.0, 30.0, 40.0], widths
    loaded = sorted({m.split(".")[0] for m in sys.modules} & HIDDEN)
    assert not loaded, f"the core imported {loaded}"
    print(f"core: planned {step.name}: status ok, grip #{doc['selection']['grip']['candidate']}, "
          f"clamp #{doc['selection']['clamp']['candidate']}", file=sys.stderr)


if __name__ == "__main__":
    main(Path(sys.argv[1]))
