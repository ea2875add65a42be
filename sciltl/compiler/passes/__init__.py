"""Formula passes: desugaring, negation normal form, the co-safe check."""
