"""The exact solver: optimal satisfaction probabilities by expectimax."""
