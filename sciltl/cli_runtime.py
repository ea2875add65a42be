"""The runtime's commands (``synth``, ``run``, ``model export``); imported by ``sciltl.cli``.

Heavy modules (numba) are imported inside the command functions, so that ``sciltlc check`` and
``sciltlc dfa`` start fast.
"""
from __future__ import annotations


def register(sub, add_common, parse_sets) -> None:
    """Add the runtime's subcommands to the ``sciltlc`` parser."""
