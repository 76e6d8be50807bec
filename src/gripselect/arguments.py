"""Type checks for the Python API's arguments (issue 20): a wrong type is a
:class:`~gripselect.errors.UsageError` that names the argument and the type expected,
never a bare AttributeError or TypeError from deep inside a stage.

A single string where a list is expected is one item (``expose="S2"`` is ``("S2",)``),
never its characters.
"""

from __future__ import annotations

import math
import os
from typing import Any

from .errors import UsageError

__all__ = ["check_plan_arguments", "number", "one_or_many", "path_argument", "tolerances_argument", "rest_on_argument"]


def _kind(value: Any) -> str:
    name = type(value).__name__
    dev = getattr(value, "name", None)
    return f"a {name} ({dev!r})" if isinstance(dev, str) and name in ("Gripper", "Vise") else f"{value!r} ({name})"


def one_or_many(name: str, value, *, item: str = "an entity name like 'f4' or 'S2'") -> tuple[str, ...]:
    """A tuple of strings from a string (one item) or an iterable of strings."""
    if value is None:
        return ()
    if isinstance(value, (str, os.PathLike)):
        return (str(value),)
    try:
        items = tuple(value)
    except TypeError:
        raise UsageError(f"{name}: expected {item} or a list of them, found {_kind(value)}") from None
    for x in items:
        if not isinstance(x, str):
            raise UsageError(f"{name}: expected {item} or a list of them, found an item {_kind(x)}")
    return items


def number(name: str, value, *, low: float | None = None, high: float | None = None, unit: str = "",
           allow_none: bool = True, low_open: bool = False) -> float | None:
    """A finite real number within [low, high] (``low_open``: > low), or None."""
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise UsageError(f"{name}: expected a number{(' in ' + unit) if unit else ''}, found {_kind(value)}")
    try:
        v = float(value)
    except OverflowError:  # an int beyond any float (10**400)
        v = math.inf
    shown = value if isinstance(value, float) or abs(value) < 10**30 else f"an integer of {len(str(abs(value)))} digits"
    bad = not math.isfinite(v) or (low is not None and (v <= low if low_open else v < low)) or (high is not None and v > high)
    if bad:
        rng = []
        if low is not None:
            rng.append(f"{'above' if low_open else 'at least'} {low:g}")
        if high is not None:
            rng.append(f"at most {high:g}")
        raise UsageError(f"{name}: expected a finite number{(' in ' + unit) if unit else ''}"
                         f"{(', ' + ' and '.join(rng)) if rng else ''}, found {shown!r}")
    return v


def path_argument(name: str, value, what: str = "the path of a part file") -> None:
    """UsageError unless ``value`` is a path (a str or an os.PathLike) without a NUL character."""
    if not isinstance(value, (str, os.PathLike)):
        raise UsageError(f"{name}: expected {what}, found {_kind(value)}")
    try:
        text = os.fspath(value)
    except TypeError:
        raise UsageError(f"{name}: expected {what}, found {_kind(value)}") from None
    if not isinstance(text, str):
        raise UsageError(f"{name}: expected {what} (a str), found {_kind(value)}")
    if "\0" in text:
        raise UsageError(f"{name}: expected {what}, found a path with a NUL character: {text!r}")


def tolerances_argument(name: str, value) -> None:
    from .tolerances import Tolerances

    if not isinstance(value, Tolerances):
        raise UsageError(f"{name}: expected a Tolerances (gripselect.tolerances.DEFAULT_TOLERANCES), found {_kind(value)}")


def rest_on_argument(value):
    """``rest_on`` as the planner takes it: None, a string, or 3 finite numbers as 'x,y,z'."""
    if value is None or isinstance(value, str):
        return value
    vals = [number("rest_on", x, allow_none=False) for x in value]  # check_plan_arguments checked the shape
    return ",".join(repr(v) for v in vals)


def _path_or_name(name: str, value, what: str, cls) -> None:
    if value is None or isinstance(value, (str, os.PathLike)) or (cls is not None and isinstance(value, cls)):
        return
    raise UsageError(f"{name}: expected {what}, found {_kind(value)}")


def check_plan_arguments(*, gripper, vise, setup, rest_on, scoring, units, solid, tolerances, geometry,
                         grasp_options, material, posing, suggest) -> None:
    """Raise a UsageError for an argument of :func:`gripselect.plan` of the wrong type."""
    from .devices import Gripper, Setup, Vise
    from .poses import GraspOptions

    _path_or_name("gripper", gripper, "a gripper: a built-in name, a device file or a Gripper", Gripper)
    _path_or_name("vise", vise, "a vise: a built-in name, a device file or a Vise", Vise)
    _path_or_name("setup", setup, "a setup: a setup file or a Setup", Setup)
    if rest_on is not None and not isinstance(rest_on, str):
        try:
            vals = [float(x) for x in rest_on]
        except (TypeError, ValueError):
            vals = None
        if vals is None or len(vals) != 3 or any(isinstance(x, bool) for x in rest_on):
            raise UsageError(f"rest_on: expected a face name ('f4'), a direction ('-z', '0,0,-1' or 3 numbers), 'auto' "
                             f"or 'all', found {_kind(rest_on)}")
    if not isinstance(scoring, str):
        raise UsageError(f"scoring: expected a name (default, robust or seed), found {_kind(scoring)}")
    if units is not None and (not isinstance(units, str) or not units.strip()):
        raise UsageError(f"units: expected a length unit name like 'mm' or 'in', found {_kind(units)}")
    if solid is not None and (isinstance(solid, bool) or not isinstance(solid, int) or solid < 1):
        raise UsageError(f"solid: expected a solid number 1, 2, …, found {_kind(solid)}")
    tolerances_argument("tolerances", tolerances)
    for flag, value in (("geometry", geometry), ("suggest", suggest)):
        if not isinstance(value, bool):
            raise UsageError(f"{flag}: expected True or False, found {_kind(value)}")
    if grasp_options is not None and not isinstance(grasp_options, GraspOptions):
        raise UsageError(f"grasp_options: expected a GraspOptions, found {_kind(grasp_options)}")
    if material is not None and not isinstance(material, str):
        raise UsageError(f"material: expected a material name like 'steel', found {_kind(material)}")
    if not isinstance(posing, str):
        raise UsageError(f"posing: expected auto, all or best, found {_kind(posing)}")
