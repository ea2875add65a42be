"""Shared test setup: the --runslow flag, the example counts it sets, and the third-party
material path."""
from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import sysconfig
from pathlib import Path
from types import ModuleType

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
    """``pip wheel`` of the checkout (with ``env``: the build hook reads SCILTL_NO_AOT), then
    ``pip install`` into a new venv under ``tmp_path`` whose dependencies come from this venv's
    site-packages (a .pth line: offline; the editable sciltl's own .pth is not read there).
    Returns the wheel and the new venv's python."""
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps",
                    "--no-build-isolation", "--no-index", str(ROOT), "-w", str(wheels)],
                   check=True, cwd=tmp_path, env=env)
    (whl,) = wheels.glob("sciltl-*.whl")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    site = Path(subprocess.run([py, "-c", "import sysconfig; print(sysconfig.get_paths()"
                                "['purelib'])"], check=True, capture_output=True,
                               text=True).stdout.strip())
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "-q",
                    "--no-index", str(whl)], check=True)
    return whl, py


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
