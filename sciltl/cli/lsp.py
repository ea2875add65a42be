"""``sciltlc lsp``: the language server for editors, over standard input and output."""
from __future__ import annotations

import argparse

from sciltl.cli.common import add_subcommand
from sciltl.errors import SciltlError


def cmd_lsp(args: argparse.Namespace) -> int:
    """Serve the language server protocol on stdin/stdout until the editor says exit."""
    try:
        # pygls is the `lsp` extra: loaded only here, so that every other command works
        # without it.
        from sciltl.tools import lsp
    except ImportError as e:
        if (e.name or "").split(".")[0] in ("pygls", "lsprotocol"):
            raise SciltlError(f"sciltlc lsp needs pygls, which is not installed ({e.name}): "
                              "pip install 'sciltl[lsp]'") from None
        raise
    lsp.serve()
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``lsp`` to the ``sciltlc`` subcommands."""
    p = add_subcommand(sub, "lsp", help="the language server for editors (stdin/stdout)",
                       description="Run the sc-iLTL language server on standard input and "
                                   "output: diagnostics as you type, hover, go to definition "
                                   "(editors/README.md shows how to configure an editor). "
                                   "Needs the `lsp` extra: pip install 'sciltl[lsp]'.")
    p.set_defaults(func=cmd_lsp)
