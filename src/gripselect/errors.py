"""The exceptions gripselect raises for bad input.

Every error a user can cause derives from :class:`GripselectError`.  Its message says
what was expected, what was found and where (``part.flat:23: edge e9 names vertex v12,
which has no point P12``).  The CLI prints ``error: <message>`` and exits with code 2.
"""

from __future__ import annotations

__all__ = [
    "GripselectError",
    "ReadError",
    "DeviceError",
    "SetupError",
    "UsageError",
    "LimitError",
    "MissingExtraError",
]


class GripselectError(Exception):
    """Base class of every error caused by bad input or bad usage."""


class ReadError(GripselectError):
    """A part file cannot be read: unreadable, malformed, inconsistent or unsupported."""

    def __init__(self, message: str, *, path: str | None = None, line: int | None = None):
        self.path = path
        self.line = line
        self.reason = message
        where = ""
        if path is not None:
            where = f"{path}:{line}: " if line is not None else f"{path}: "
        super().__init__(where + message)


class DeviceError(GripselectError):
    """A gripper, vise or setup description is missing a field or has a bad value."""


class SetupError(GripselectError):
    """A setup (rest pose, exposed entities) does not fit the part."""


class UsageError(GripselectError):
    """The arguments of a call do not fit together."""


class LimitError(GripselectError):
    """An input exceeds a configured limit (file size, face count, time or memory)."""


class MissingExtraError(UsageError):
    """An optional feature's library is not installed: the message names the pyproject
    extra to install (``install gripselect[sim] for verify``)."""

    def __init__(self, message: str, *, extra: str, feature: str):
        self.extra = extra
        self.feature = feature
        super().__init__(message)
