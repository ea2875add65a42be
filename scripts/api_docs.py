"""Build the API reference from the docstrings with pdoc: one HTML page per module.

    .venv/bin/python scripts/api_docs.py                 # writes docs/api/ (index.html first)
    .venv/bin/python scripts/api_docs.py -o /tmp/api     # elsewhere

Needs the ``docs`` extra (``pip install 'sciltl[docs]'``). Modules whose optional libraries are
missing (``sciltl.tools.lsp`` without pygls) are left out by pdoc, with a warning, rather than
failing the whole build.
"""
from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def modules() -> list[str]:
    """The package and each of its subpackages and top-level modules. pdoc walks a subpackage's
    modules itself, but not a package with ``__all__`` (the public face), so they are named
    here; a module that cannot be imported (an optional library missing) is left out by pdoc
    with a warning."""
    pkg = ROOT / "sciltl"
    children = sorted(p.stem if p.suffix == ".py" else p.name for p in pkg.iterdir()
                      if (p.suffix == ".py" and p.stem not in ("__init__", "__main__"))
                      or (p.is_dir() and (p / "__init__.py").exists()))
    return ["sciltl"] + [f"sciltl.{c}" for c in children]


def build(out: Path, show_source: bool = True, only: list[str] | None = None) -> Path:
    """Write the reference into ``out``; returns the path of its index page. ``show_source``
    (the default) adds each function's source under its docstring, highlighted: over half the
    build's time; ``only`` builds those modules rather than all of ``modules()``."""
    try:
        import pdoc
        import pdoc.render
    except ImportError:
        sys.exit("api_docs: pdoc is not installed: pip install 'sciltl[docs]'")
    # The docstrings use reStructuredText's ``code`` spans; pdoc renders them as code.
    pdoc.render.configure(docformat="restructuredtext", footer_text="sciltl API reference",
                          show_source=show_source, search=True)
    out.mkdir(parents=True, exist_ok=True)
    with warnings.catch_warnings():
        # pdoc cannot resolve some annotations of third-party bases (pygls's server); they do
        # not concern sciltl's pages.
        warnings.filterwarnings("ignore", module="pdoc.doc_types")
        pdoc.pdoc(*(only or modules()), output_directory=out)
    return out / "index.html"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Build sciltl's API reference with pdoc.")
    ap.add_argument("-o", "--output", type=Path, default=ROOT / "docs" / "api",
                    help="the folder to write (default: docs/api)")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT))       # the source tree's sciltl, not an installed copy
    index = build(args.output)
    print(f"api_docs: wrote {index}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
