"""The search kernels compiled ahead of time (``sciltl.runtime.mcts.aot``) against numba's JIT
build of the same ``kernels.py``: the same trees bit for bit, the signatures they were built
for the ones the engine's calls compile, no numba in a process that plans with them, and a
wrong argument refused instead of read as raw memory."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import wheel_in_fresh_venv
from sciltl.runtime import mcts
from sciltl.runtime.mcts import aot

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
_JIT = dict(os.environ, SCILTL_KERNELS="jit")

needs_aot = pytest.mark.skipif(
    mcts.AOT is None and (os.environ.get("SCILTL_NO_AOT", "0") not in ("", "0")
                          or os.environ.get("SCILTL_KERNELS") == "jit"),
    reason="the ahead-of-time kernels are off here (SCILTL_NO_AOT or SCILTL_KERNELS=jit)")


@needs_aot
def test_the_package_runs_the_module_built_from_its_kernels():
    """Installed the way the README says, the package has the module and it is fresh; a
    stale one (kernels.py edited since: `sciltlc warmup` rebuilds it) fails here, loudly."""
    assert mcts.AOT is not None, (f"no ahead-of-time kernels: {mcts.AOT_WHERE}; "
                                  "`sciltlc warmup` builds them")
    assert hasattr(mcts.AOT, "tag_" + aot.source_tag())
    assert set(aot.SIGNATURES) <= set(dir(mcts.AOT))


def test_a_module_of_another_source_is_not_used():
    found, why = aot.find(tag="0" * 16)
    assert found is None
    if os.path.exists(aot.candidates()[0]):
        assert "stale" in why


def test_the_tag_covers_the_signature_tables(monkeypatch):
    """A module is compiled for the types of ``aot.SIGNATURES``, and ``checked`` lets through
    what the tables say: a module built from other tables must count as stale, not run."""
    tag = aot.source_tag()
    changed = dict(aot.SIGNATURES, _allowed=(("int64:1",) + aot.SIGNATURES["_allowed"][0][1:],
                                             aot.SIGNATURES["_allowed"][1]))
    monkeypatch.setattr(aot, "SIGNATURES", changed)
    assert aot.source_tag() != tag


@needs_aot
def test_the_module_releases_the_gil():
    """Built with the JIT's nogil (aot_build sets it on pycc's compile calls): its wrappers
    call PyEval_SaveThread, so --threads runs the trees at once."""
    with open(mcts.AOT_WHERE, "rb") as f:
        assert b"PyEval_SaveThread" in f.read()


@needs_aot
def test_trees_are_the_jit_trees_bit_for_bit():
    from aot_digests import digests

    here = digests()
    assert here["aot"] is True
    res = subprocess.run([sys.executable, str(HERE / "aot_digests.py")], env=_JIT,
                         capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-2000:]
    jit = json.loads(res.stdout)
    assert jit.pop("aot") is False
    here.pop("aot")
    assert here.keys() == jit.keys()
    for case in here:
        assert here[case] == jit[case], case


def test_the_signatures_are_those_the_engine_compiles():
    """After a warm-up through the engine with the JIT (every entry kernel called from Python),
    each signature of ``aot.SIGNATURES`` is one numba compiled: the module is built for the
    argument types the engine really passes."""
    probe = """
import sys
from sciltl.runtime.mcts import aot, cache, kernels
from sciltl.runtime.mcts.aot_build import numba_types
cache.warm_kernels()
bad = [n for n, sig in numba_types(kernels, aot).items()
       if sig.args not in [s for s in getattr(kernels, n).signatures]]
print(bad)
"""
    res = subprocess.run([sys.executable, "-c", probe], env=_JIT, capture_output=True,
                         text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.strip() == "[]"


@needs_aot
def test_planning_imports_no_numba():
    probe = """
import sys
import sciltl
spec = sciltl.compile_file(sys.argv[1])
ctl = sciltl.controller(spec, sims=50, seed=0)
ctl.act()
print(sorted(m for m in sys.modules if m.split('.')[0] in ('numba', 'llvmlite')))
"""
    res = subprocess.run([sys.executable, "-c", probe, str(ROOT / "examples" / "tiger.sciltl")],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.strip() == "[]"


@needs_aot
def test_a_wrong_argument_is_refused_not_read():
    from sciltl.runtime.mcts import engine

    ok = np.zeros(2, np.uint8)
    avail = np.ones((2, 3), np.uint8)
    assert engine._allowed(np.zeros(3, np.int32), 0, 3, avail, True, ok) == 2
    with pytest.raises(TypeError, match="argument 0: expected a writable, aligned, C-contiguous "
                                        "1-d int32"):
        engine._allowed(np.zeros(3, np.float64), 0, 3, avail, True, ok)
    with pytest.raises(TypeError, match="argument 3"):
        engine._allowed(np.zeros(3, np.int32), 0, 3, avail[:, ::2], True, ok)
    with pytest.raises(TypeError, match="argument 4: expected a bool"):
        engine._allowed(np.zeros(3, np.int32), 0, 3, avail, 1, ok)
    with pytest.raises(TypeError, match="takes 6 arguments"):
        engine._allowed(np.zeros(3, np.int32), 0, 3, avail, True)


@pytest.mark.slow
def test_a_wheel_carries_its_module(tmp_path):
    """A standard wheel of the checkout (not the editable install the tests run from) holds a
    fresh module, and installed into a new venv it plans without numba (a minute and a half
    of compiling: --runslow)."""
    env = {k: v for k, v in os.environ.items() if k != "SCILTL_NO_AOT"}
    whl, py = wheel_in_fresh_venv(tmp_path, env)
    assert "py3-none-any" not in whl.name
    probe = ("import sys, sciltl.runtime.mcts as m; print(m.AOT is not None, "
             "str(m.AOT_WHERE).startswith(sys.prefix), 'numba' in sys.modules)")
    clean = {k: v for k, v in env.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    out = subprocess.run([py, "-c", probe], cwd=tmp_path, env=clean, capture_output=True,
                         text=True, check=True).stdout.split()
    assert out == ["True", "True", "False"]
