import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

ROOT = Path(__file__).resolve().parent.parent


def pytest_addoption(parser):
    parser.addoption("--golden-update", action="store_true",
                     help="rewrite the reference images in tests/golden/")


@pytest.fixture
def golden_update(request):
    return request.config.getoption("--golden-update")


@pytest.fixture
def repo_root():
    return ROOT
