import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

SHARED = Path(__file__).resolve().parents[2] / "shared"
PARTS = SHARED / "parts"
CATALOG = SHARED / "catalog" / "mfcad"


def pytest_configure(config):
    config.addinivalue_line("markers", "extra(name, ...): needs the optional extra gripselect[name]; "
                                       "skipped, saying so, when it is not installed")


def pytest_collection_modifyitems(config, items):
    # a test marked extra("report") is skipped, with the reason, on an install without
    # that extra (gripselect.extras.EXTRAS names each extra's modules)
    from importlib.util import find_spec

    from gripselect.extras import EXTRAS

    for item in items:
        for mark in item.iter_markers("extra"):
            for extra in mark.args:
                missing = [m for m in EXTRAS[extra] if find_spec(m) is None]
                if missing:
                    item.add_marker(pytest.mark.skip(
                        reason=f"needs gripselect[{extra}]: {', '.join(missing)} not installed "
                               f"(pip install 'gripselect[{extra}]'; make test installs every extra)"))


@pytest.fixture
def shared_parts() -> Path:
    if not PARTS.is_dir():
        pytest.skip("../shared/parts is not here")
    return PARTS


def pytest_terminal_summary(terminalreporter):
    # the fuzz targets' counts of inputs tried and outcomes (tests/fuzzkit.py)
    fuzzkit = sys.modules.get("fuzzkit")
    if fuzzkit is not None:
        fuzzkit.print_stats(terminalreporter.write_line)
