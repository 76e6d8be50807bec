"""gripselect: where a parallel-jaw gripper should grasp a part, and how a vise should
clamp it, from the part's CAD model (after Connolly's 1986 Automatic Grip Selection
Module).

The pipeline: read → faces → extract → filter → score → select (→ verify), one module
per stage.  ``import gripselect`` is light: the CAD kernel (OCP) and the physics engine
(MuJoCo) load only when a STEP file is read or a grasp is verified.
"""

from __future__ import annotations

__version__ = "0.1.0"

from .errors import (
    DeviceError,
    GripselectError,
    LimitError,
    MissingExtraError,
    ReadError,
    SetupError,
    UsageError,
)
from .tolerances import DEFAULT_TOLERANCES, Tolerances

__all__ = [
    "__version__",
    "plan",
    "task",
    "read_part",
    "Plan",
    "Part",
    "Tolerances",
    "DEFAULT_TOLERANCES",
    "GripselectError",
    "ReadError",
    "DeviceError",
    "SetupError",
    "UsageError",
    "LimitError",
    "MissingExtraError",
    "Selected",
    "part_from_object",
    "load_gripper",
    "load_vise",
    "load_setup",
]


def __getattr__(name: str):
    # heavier submodules load on first use
    if name in ("plan", "Plan", "Selected"):
        # the module is planner.py, not plan.py: a submodule named like the function
        # would replace the function in this namespace once imported
        from . import planner

        return getattr(planner, name)
    if name == "task":
        from .taskplan import task

        return task
    if name in ("read_part", "part_from_object"):
        from . import readers

        return getattr(readers, name)
    if name == "Part":
        from .part import Part

        return Part
    if name in ("load_gripper", "load_vise", "load_setup"):
        from . import devices

        return getattr(devices, name)
    raise AttributeError(f"module 'gripselect' has no attribute {name!r}")


def __dir__() -> list[str]:
    # the public API, with the lazily loaded names (plan, read_part, …), so that dir()
    # and completion show them
    return sorted(__all__)
