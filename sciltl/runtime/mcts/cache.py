"""Where numba keeps the compiled search kernels, whether they are there, and warming them.

(All of it is about numba's JIT, which runs when the package has no ahead-of-time module built
from its kernels: ``aot.py``. With one, ``kernels_cached`` is true and ``warm_kernels`` only
runs a small search through it.)

Numba's ``cache=True`` writes next to the module (``mcts/__pycache__``), else to the user-wide
cache directory, and when neither can be written, decorating a kernel fails with "no locator
available" (a read-only install in a container whose home is read-only too: a robot's
image, a Dask worker). ``configure_cache`` runs before the kernels are imported
(``sciltl.runtime.mcts`` calls it first) and, unless ``NUMBA_CACHE_DIR`` already says where,
points numba at ``$XDG_CACHE_HOME/sciltl/numba`` (``~/.cache/sciltl/numba``) when the package
folder is read-only, or at a folder of the temporary directory when that is read-only too.

``kernels_cached`` tells cheaply (two index files read, nothing compiled) whether the entry
kernels of a search are in the cache for this source and this CPU, so a command can say
once that it is about to compile. ``warm_kernels`` compiles (or loads) every kernel a
search from Python can call, on a three-state model made here.
"""
from __future__ import annotations

import os
import tempfile
import time

import numpy as np

from sciltl.core.dfa import DFA
from sciltl.core.labels import ExtremeAtom, Labeling
from sciltl.core.model import Model, obs_from_dense
from sciltl.core.paths import user_cache
from sciltl.runtime.belief import SparseBelief

# Compiling every kernel from an empty cache, on one core of the 2-core machine the
# measurements of docs/performance.md come from (CPU seconds of `sciltlc warmup`).
COMPILE_SECONDS = 60
# What every search calls from Python; ``_reroot`` only keeps a subtree (``reuse``).
SEARCH_KERNELS = ("_new_root", "_search")
ALL_KERNELS = SEARCH_KERNELS + ("_reroot",)


def _writable(path: str) -> bool:
    """Whether ``path`` is (or can be made) a folder this process can create files in: the
    test numba itself makes (permission bits say nothing to root on a read-only mount)."""
    try:
        os.makedirs(path, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    return True


def user_cache_dir() -> str:
    """``$XDG_CACHE_HOME/sciltl/numba``, ``~/.cache/sciltl/numba`` without it."""
    return user_cache("numba")


def cache_dir_for(package_dir: str, environ: "os._Environ[str] | dict[str, str]") -> str | None:
    """The folder to give numba as its cache directory for kernels in ``package_dir``: None
    to leave numba's choice (``NUMBA_CACHE_DIR`` set, or the package's ``__pycache__``
    writable), else the first writable of the user's cache folder and the temporary
    directory's ``sciltl-numba-<uid>``."""
    if environ.get("NUMBA_CACHE_DIR"):
        return None
    if _writable(os.path.join(package_dir, "__pycache__")):
        return None
    uid = os.getuid() if hasattr(os, "getuid") else 0
    for cand in (user_cache_dir(), os.path.join(tempfile.gettempdir(), f"sciltl-numba-{uid}")):
        if _writable(cand):
            return cand
    return None


def configure_cache() -> str:
    """Make numba's cache writable for the kernels (see the module docstring) and return
    the folder it will use. Must run before ``kernels`` is imported: numba picks the folder
    when a kernel is decorated."""
    here = os.path.dirname(os.path.abspath(__file__))
    chosen = cache_dir_for(here, os.environ)
    from numba.core import config     # numba reads NUMBA_CACHE_DIR once, at its import

    if chosen is not None:
        # Both: config for this process, the environment for the processes it starts
        # (worker processes of --jobs, whose numba is imported afresh).
        os.environ["NUMBA_CACHE_DIR"] = chosen
        config.CACHE_DIR = chosen  # type: ignore[attr-defined]
    return str(getattr(config, "CACHE_DIR", "") or os.path.join(here, "__pycache__"))


def kernels_cached(names: tuple[str, ...] = SEARCH_KERNELS) -> bool:
    """Whether the kernels ``names`` are in numba's cache, fresh for this source and this
    CPU (read from their index files; nothing is compiled or loaded)."""
    import sciltl.runtime.mcts.aot as aot

    if aot.chosen()[0] is not None:     # compiled ahead of time: nothing to compile or load
        return True
    from numba.core.registry import cpu_target

    import sciltl.runtime.mcts.kernels as kernels

    codegen = cpu_target.target_context.codegen()
    for name in names:
        cache = getattr(kernels, name)._cache
        try:
            index = cache._cache_file._load_index()
        except Exception:       # an unreadable or foreign index: numba will recompile
            return False
        # A key is (signature, CPU, bytecode and closure hashes): fresh when the same
        # signature keys the same now.
        if not any(cache._index_key(key[0], codegen) == key for key in index):
            return False
    return True


def warm_kernels() -> float:
    """Compile (or load from the cache) every kernel a search from Python calls; returns
    the seconds it took. Draws from a generator of its own."""
    from sciltl.runtime.mcts.engine import (  # numba: only when warming
        MCTSEngine, compiled_letter, compiled_update)
    from sciltl.runtime.labeling_eval import compile_labeling

    t0 = time.perf_counter()
    # Three states, two actions, two observations; a restricted action (the availability
    # path), ``F ‖b‖∞ > 0.9`` (an extreme atom over every state).
    S, A = 3, 2
    T_indptr = np.tile(np.arange(0, 2 * S + 1, 2, dtype=np.int64), (A, 1))
    T_indices = [np.array([0, 1, 1, 2, 2, 0], np.int32) for _ in range(A)]
    T_probs = [np.full(2 * S, 0.5) for _ in range(A)]
    O = np.zeros((A, S, 2))
    O[:, :, 0] = [0.9, 0.2, 0.5]
    O[:, :, 1] = 1.0 - O[:, :, 0]
    avail = np.ones((A, S), np.bool_)
    avail[1, 2] = False
    model = Model(name="warmup", var_names=("s",), domains=(("s0", "s1", "s2"),),
                  values=np.arange(S, dtype=np.int32)[:, None], actions=("a", "b"),
                  observations=("x", "y"), T_indptr=T_indptr, T_indices=T_indices,
                  T_probs=T_probs, **obs_from_dense(O), init=np.full(S, 1.0 / S), available=avail)
    lab = Labeling([ExtremeAtom("max", np.arange(S), ">", 0.9)], [("atom", 0)], ["located"])
    dfa = DFA(props=("located",), delta=np.array([[0, 1], [1, 1]], dtype=np.int32), init=0,
              accepting=np.array([False, True]), trap=-1)
    b = SparseBelief(np.arange(S, dtype=np.int64), np.full(S, 1.0 / S))
    # Every policy and initialisation is a run-time argument of the same kernels: one
    # search compiles them all.
    eng = MCTSEngine(model, lab, dfa, depth=4, rollout="lookahead", init="lookahead", seed=0,
                     capacity=16)
    eng.reset(b, 0)
    eng.search(sims=64)
    # What Python calls besides the search: the built-in prior and rollouts on their own (the
    # node-initialisation hook's view), and the compiled belief update and letter.
    eng.lookahead(b, 0)
    eng.lookahead(b, 0, steps=2)
    eng.rollout_mean(b, 0, 0, 3, n=4)
    compiled_update(model, b, 0, 0)
    compiled_letter(compile_labeling(lab, S), b)
    for a in range(A):              # keep a subtree (_reroot): the first child found
        if eng.advance(a, 0, b, 0, reuse=True):
            break
    return time.perf_counter() - t0
