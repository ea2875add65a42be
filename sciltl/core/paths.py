"""Where sciltl keeps, for one user, what it caches between processes: the built parser, the
search kernels compiled ahead of time, numba's JIT cache (when the package folder is
read-only)."""
from __future__ import annotations

import os


def user_cache(*parts: str) -> str:
    """``$XDG_CACHE_HOME/sciltl/<parts>``, ``~/.cache/sciltl/<parts>`` without it."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "sciltl", *parts)
