"""Shared test setup: the --runslow flag, the example counts it sets, and the third-party
material path."""
from __future__ import annotations

import contextlib
import importlib.util
import os
import signal
import sys
from pathlib import Path
from types import ModuleType
from typing import Iterator

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def load_script(relpath: str, name: str) -> ModuleType:
    """The repository's script ``relpath`` (``bench/quality.py``, ...) imported as module
    ``name``: scripts are not packages. Registered in ``sys.modules`` first, since a
    dataclass or NamedTuple looks its module up while it is made."""
    spec = importlib.util.spec_from_file_location(name, ROOT / relpath)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def wheel_in_fresh_venv(tmp_path: Path, env: dict[str, str]) -> tuple[Path, Path]:
    """The checkout's wheel (built with ``env``: the build hook reads SCILTL_NO_AOT) in a new
    venv under ``tmp_path`` (``sciltl.testing.wheel``). Returns the wheel and the venv's
    python."""
    from sciltl.testing.wheel import build_wheel, venv_with

    wheels = tmp_path / "wheels"
    wheels.mkdir()
    whl = build_wheel(ROOT, wheels, env)
    return whl, venv_with(whl, tmp_path / "venv")


@contextlib.contextmanager
def sigint_as_at_a_terminal() -> Iterator[None]:
    """While a test starts a program it will Ctrl-C: SIGINT handled, so that the program
    starts with it at its default, as a terminal's foreground job does. A test run started in
    the background of a non-interactive shell (``cmd &``) inherits SIGINT ignored (POSIX),
    passes that on to what it starts, and its Ctrl-C would never arrive."""
    old = signal.getsignal(signal.SIGINT)
    if old == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        if old == signal.SIG_IGN:
            signal.signal(signal.SIGINT, old)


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


# Examples whose model is a third-party file that sciltl does not ship (its licence): the path
# of that file in the shared material, which tests pass as ``--model``.
THIRD_PARTY_MODELS = {"rocksample.sciltl": "pomdpx/RockSample_7_8.pomdpx",
                      "rocksample11.sciltl": "pomdpx/RockSample_11_11.pomdpx"}


def example_model(path: Path) -> str | None:
    """The ``--model`` an example needs (None: its own); skips when that is third-party
    material and ``SCILTL_MATERIAL`` is unset."""
    rel = THIRD_PARTY_MODELS.get(path.name)
    if rel is None:
        return None
    root = os.environ.get("SCILTL_MATERIAL")
    if not root:
        pytest.skip(f"{path.name} plans on {rel}, third-party material: SCILTL_MATERIAL is "
                    "not set")
    return str(Path(root) / rel)
