"""MCTS on the product belief MDP (SEMANTICS §8), compiled with numba.

``engine`` holds the Python side (``MCTSEngine`` and the arrays it builds), ``kernels`` the
compiled code. Importing this package runs the kernels compiled ahead of time when the package
was built with them (``aot``: ``AOT`` is that module, ``AOT_WHERE`` its path) and imports
numba otherwise; only planning imports this package (``sciltl.runtime`` and ``sciltl`` do not).
Without the ahead-of-time module, numba's cache folder is settled first (``cache``): it is
chosen when a kernel is decorated.
"""
from sciltl.runtime.mcts import aot as _aot

AOT, AOT_WHERE = _aot.chosen()    # decided before kernels.py is imported: it reads this

if AOT is None:
    from sciltl.runtime.mcts.cache import configure_cache

    configure_cache()

from sciltl.runtime.mcts.engine import (  # noqa: E402  (after the choice above)
    MCTSEngine, compiled_letter, compiled_update, seed_state)

__all__ = ["AOT", "AOT_WHERE", "MCTSEngine", "compiled_letter", "compiled_update", "seed_state"]
