"""The sciltl runtime: models as arrays, exact beliefs, the product with a DFA, MCTS."""
