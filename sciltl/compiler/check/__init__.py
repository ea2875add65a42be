"""The checker: names, types, the model, the predicates and the specs."""
