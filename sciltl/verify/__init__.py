"""Outside oracles: the bridge to Storm."""
