"""The data the compiler hands the runtime: models, formulas, DFAs, labelings."""
