"""'Did you mean …?' for mistyped names: devices, materials and option values."""

from __future__ import annotations

import difflib
from typing import Iterable

from .errors import UsageError

__all__ = ["did_you_mean", "check_choice"]


def did_you_mean(value: str, choices: Iterable[str]) -> str:
    """`` (did you mean 'robotiq-2f85'?)`` for the nearest of ``choices`` (difflib's
    ratio at least 0.6, case-insensitive), else ``""``.  Returns a string to append to a
    message."""
    names = list(choices)
    lowered = {n.lower(): n for n in names}
    near = difflib.get_close_matches(str(value).lower(), list(lowered), n=1, cutoff=0.6)
    if not near:
        return ""
    quoted = " or ".join(repr(lowered[n]) for n in near)
    return f" (did you mean {quoted}?)"


def check_choice(what: str, value: str | None, choices: Iterable[str]) -> None:
    """Raises UsageError ``unknown {what} 'x' (did you mean 'y'?); choose one of …`` when
    ``value`` (not None) is not one of ``choices``."""
    names = list(choices)
    if value is None or value in names:
        return
    raise UsageError(f"unknown {what} {value!r}{did_you_mean(value, names)}; choose one of {', '.join(names)}")
