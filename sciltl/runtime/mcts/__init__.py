"""MCTS on the product belief MDP (SEMANTICS §8), compiled with numba.

``engine`` holds the Python side (``MCTSEngine`` and the arrays it builds), ``kernels`` the
compiled code. Importing this package imports numba: only planning does (``sciltl.runtime``
and ``sciltl`` do not import it).
"""
from sciltl.runtime.mcts.engine import MCTSEngine, compiled_letter, compiled_update, seed_state

__all__ = ["MCTSEngine", "compiled_letter", "compiled_update", "seed_state"]
