import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

SHARED = Path(__file__).resolve().parents[2] / "shared"
PARTS = SHARED / "parts"
CATALOG = SHARED / "catalog" / "mfcad"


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
