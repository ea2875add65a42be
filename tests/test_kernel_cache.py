"""Numba's cache folder for the search kernels (read-only installs), the cold-cache check and
``sciltlc warmup``."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

from sciltl.runtime.mcts import cache


def test_writable_package_keeps_numbas_choice(tmp_path):
    assert cache.cache_dir_for(str(tmp_path), {}) is None


def test_user_choice_is_kept(tmp_path):
    blocked = tmp_path / "pkg"
    blocked.mkdir()
    (blocked / "__pycache__").write_text("")        # no folder can be made there
    assert cache.cache_dir_for(str(blocked), {"NUMBA_CACHE_DIR": "/x"}) is None


def test_read_only_package_goes_to_the_user_cache(tmp_path, monkeypatch):
    # A file where __pycache__ should be: unwritable even for root (permission bits are not).
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__pycache__").write_text("")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.cache_dir_for(str(pkg), {}) == str(tmp_path / "xdg" / "sciltl" / "numba")
    assert (tmp_path / "xdg" / "sciltl" / "numba").is_dir()


def test_unwritable_user_cache_falls_back_to_the_temporary_directory(tmp_path, monkeypatch):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__pycache__").write_text("")
    (tmp_path / "xdg").write_text("")               # XDG_CACHE_HOME is a file: unusable
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.setenv("TMPDIR", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    import tempfile
    monkeypatch.setattr(tempfile, "tempdir", None)  # re-read TMPDIR
    got = cache.cache_dir_for(str(pkg), {})
    assert got is not None and got.startswith(str(tmp_path / "tmp"))
    assert os.path.isdir(got)


# numba's cache is about the JIT kernels: the probes run them (SCILTL_KERNELS=jit), whether
# or not the package has its ahead-of-time module (tests/test_aot.py).
_JIT = dict(os.environ, SCILTL_KERNELS="jit")
_PROBE = [sys.executable, "-c", "from sciltl.runtime.mcts.cache import kernels_cached as k, "
          "ALL_KERNELS as a; print(k(a))"]


def test_cached_after_warming_and_not_in_an_empty_folder(tmp_path):
    """In this checkout's cache the JIT kernels are there once warmed (numba wrote their
    index files); a process pointed at an empty folder finds none."""
    warm = [sys.executable, "-c", "from sciltl.runtime.mcts import cache; cache.warm_kernels(); "
            "print(cache.kernels_cached(cache.ALL_KERNELS))"]
    out = subprocess.run(warm, env=_JIT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True"
    env = dict(_JIT, NUMBA_CACHE_DIR=str(tmp_path / "empty"))
    out = subprocess.run(_PROBE, env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.slow
def test_warmup_fills_a_fresh_cache_folder(tmp_path):
    """After ``sciltlc warmup`` with an empty NUMBA_CACHE_DIR, another process finds the
    kernels there and a second warmup compiles nothing (a minute of compiling: --runslow)."""
    env = dict(_JIT, NUMBA_CACHE_DIR=str(tmp_path / "nc"))
    out = subprocess.run([sys.executable, "-m", "sciltl.cli", "warmup", "--jit"], env=env,
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "compiling the search kernels, once" in out.stderr
    after = subprocess.run(_PROBE, env=env, capture_output=True, text=True, check=True)
    assert after.stdout.strip() == "True"
    again = subprocess.run([sys.executable, "-m", "sciltl.cli", "warmup", "--jit"], env=env,
                           capture_output=True, text=True)
    assert again.returncode == 0 and "compiling" not in again.stderr
    assert "already cached" in again.stderr
