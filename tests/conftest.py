"""Shared test setup: the --runslow flag, the example counts it sets, and the third-party
material path."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", default=False,
                     help="also run the long experiments marked slow")


RUNSLOW = False     # set from --runslow before the test modules are imported


def pytest_configure(config):
    global RUNSLOW
    RUNSLOW = bool(config.getoption("--runslow"))


def examples(default: int, slow: int) -> int:
    """How many random examples a property test draws: ``default`` in the default run, ``slow``
    (the full count) with ``--runslow``. Read when a test module is imported (collection comes
    after ``pytest_configure``), so it can size ``hypothesis.settings(max_examples=...)``."""
    return slow if RUNSLOW else default


def pytest_collection_modifyitems(config, items):
    if config.getoption("--runslow"):
        return
    skip = pytest.mark.skip(reason="slow: run with --runslow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def material() -> Path:
    """The third-party material folder (``$SCILTL_MATERIAL``); skips when unset."""
    path = os.environ.get("SCILTL_MATERIAL")
    if not path:
        pytest.skip("SCILTL_MATERIAL is not set: third-party material tests skipped "
                    "(.ci/run sets it to ../shared/material)")
    p = Path(path)
    if not p.is_dir():
        pytest.skip(f"SCILTL_MATERIAL={path} is not a folder")
    return p
