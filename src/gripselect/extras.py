"""Optional features and the pyproject extras that install them.

The core (read, plan, JSON, terminal) needs none of these.  Each optional feature
imports its library through :func:`require`, so a missing extra is a clear
:class:`~gripselect.errors.MissingExtraError` ("install gripselect[sim] for verify"),
never an ImportError traceback.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from .errors import MissingExtraError

__all__ = ["EXTRAS", "require", "available"]

#: extra name → the importable modules it provides (its pip packages are in pyproject.toml)
EXTRAS: dict[str, tuple[str, ...]] = {
    "sim": ("mujoco", "coacd"),
    "cluster": ("distributed",),
    "report": ("plotly", "matplotlib"),
    "service": ("fastapi", "uvicorn", "sqlalchemy", "alembic", "jinja2", "python_multipart"),
}


def matplotlib_config() -> None:
    """matplotlib writes its font cache and config under ~/.cache and ~/.config unless
    MPLCONFIGDIR says otherwise: point it at gripselect's own cache folder (unless the
    user set it), so drawing a picture leaves nothing in the home folder's other places."""
    import os
    import sys
    from pathlib import Path

    if "MPLCONFIGDIR" in os.environ or "matplotlib" in sys.modules:
        return
    env = os.environ.get("GRIPSELECT_CACHE")
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(env) if env else (Path(xdg) if xdg else Path.home() / ".cache") / "gripselect"
    folder = base / "matplotlib"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        import tempfile

        folder = Path(tempfile.mkdtemp(prefix="gripselect-mpl-"))
    os.environ["MPLCONFIGDIR"] = str(folder)


def require(module: str, extra: str, feature: str) -> ModuleType:
    """Import ``module`` for ``feature``, which the pyproject extra ``extra`` installs.

    Returns the imported module.
    Raises MissingExtraError (a UsageError: the CLI prints ``error: …`` and exits 2)
    when the module is not installed, naming the extra to install.
    """
    if module.split(".")[0] == "matplotlib":
        matplotlib_config()
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingExtraError(
            f"{feature} needs {module.split('.')[0]}, which is not installed: "
            f"install gripselect[{extra}] for {feature} (pip install 'gripselect[{extra}]')",
            extra=extra, feature=feature) from exc


def available(extra: str) -> bool:
    """True when every module of the extra ``extra`` can be imported (without importing it)."""
    from importlib.util import find_spec

    def found(module: str) -> bool:
        try:
            return find_spec(module) is not None
        except (ImportError, ValueError):  # a finder that refuses it, or a broken install
            return False

    return all(found(m) for m in EXTRAS[extra])


def check_outputs(*, html: bool = False, png: bool = False, verify: bool = False) -> None:
    """Before a long plan: raises MissingExtraError for the first asked-for output whose
    extra is missing (``--html``/``--png``: report; ``--verify``: sim)."""
    if html:
        require("plotly", "report", "the HTML report")
    if png:
        require("matplotlib", "report", "the PNG picture")
    if verify:
        require("mujoco", "sim", "verify")
        require("coacd", "sim", "verify")
