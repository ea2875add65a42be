"""The built wheel is the package a user gets with ``pip install sciltl``: it holds the grammar,
the JSON Schemas and the ``sciltlc`` entry point (the default test builds it in process with
hatchling, the project's build backend), and, installed into a fresh venv with no repository
checkout on its path, it checks an example and loads the grammar from the installed package
(about 5 s)."""
from __future__ import annotations

import os
import subprocess
import zipfile
from pathlib import Path

import pytest

from sciltl.schemas import KINDS

from conftest import EXAMPLES, ROOT, wheel_in_fresh_venv


# The wheels built here leave out the ahead-of-time kernels (a minute and a half of compiling
# each; hatch_build.py): the install of the checkout itself built them, and tests/test_aot.py
# holds them to the JIT.
_NO_AOT = dict(os.environ, SCILTL_NO_AOT="1")


def _build(out: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    wheel = pytest.importorskip("hatchling.builders.wheel",
                                reason="hatchling (the build backend; the test extra) is missing")
    monkeypatch.setenv("SCILTL_NO_AOT", "1")
    built = list(wheel.WheelBuilder(str(ROOT)).build(directory=str(out), versions=["standard"]))
    assert len(built) == 1 and built[0].endswith(".whl")
    return Path(built[0])


def test_the_wheel_holds_the_grammar_schemas_and_entry_point(tmp_path, monkeypatch) -> None:
    whl = _build(tmp_path, monkeypatch)
    with zipfile.ZipFile(whl) as z:
        names = set(z.namelist())
        grammar = z.read("sciltl/grammar/sciltl.lark").decode()
        entry = next(z.read(n).decode() for n in names if n.endswith(".dist-info/entry_points.txt"))
    assert grammar == (ROOT / "grammar" / "sciltl.lark").read_text()
    assert {f"sciltl/schemas/{k}.json" for k in KINDS} <= names
    assert "sciltl/py.typed" in names
    assert "sciltlc = sciltl.cli:main" in entry
    # Every module of the source tree is in it, and nothing of the tests or the repository.
    modules = {p.relative_to(ROOT).as_posix() for p in (ROOT / "sciltl").rglob("*.py")}
    assert modules <= names
    assert not [n for n in names if n.startswith(("tests/", "examples/", "docs/", "grammar/"))]


def test_the_installed_wheel_runs_without_the_checkout(tmp_path) -> None:
    """pip wheel, then pip install into a new venv; the dependencies come from this venv's
    site-packages (a .pth line: offline, and the editable sciltl's own .pth is not read there),
    sciltl itself only from the wheel."""
    _, py = wheel_in_fresh_venv(tmp_path, _NO_AOT)
    venv = py.parent.parent
    work = tmp_path / "outside"          # not the repository, nor under it
    work.mkdir()
    (work / "tiger.sciltl").write_text((EXAMPLES / "tiger.sciltl").read_text())
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    probe = ("import importlib.resources as r, sciltl; print(sciltl.__file__); "
             "print(len((r.files('sciltl') / 'grammar' / 'sciltl.lark').read_text()))")
    out = subprocess.run([py, "-c", probe], cwd=work, env=env, check=True, capture_output=True,
                         text=True).stdout.split()
    assert Path(out[0]).is_relative_to(venv), out[0]          # the wheel's, not the checkout's
    assert int(out[1]) == len((ROOT / "grammar" / "sciltl.lark").read_text())
    res = subprocess.run([venv / "bin" / "sciltlc", "check", "tiger.sciltl"], cwd=work, env=env,
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith("tiger.sciltl: ok")
    assert "model tiger: 4 states, 3 actions, 2 observations" in res.stdout
