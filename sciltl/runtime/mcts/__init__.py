"""MCTS on the product belief MDP (SEMANTICS §8), compiled with numba."""
