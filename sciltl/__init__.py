"""sciltl: co-safe linear-inequality LTL over POMDP beliefs."""

__version__ = "0.1.0"
