"""The API reference builds from the docstrings (pdoc), with a page for every public module.

The whole reference with each function's highlighted source (what ``scripts/api_docs.py``
writes) runs with ``--runslow``; the default run builds every page without the source (the
highlighting is over half of the ~20 s build) and one page with it."""
from __future__ import annotations

from pathlib import Path

import pytest

import conftest

ROOT = Path(__file__).resolve().parents[1]

pytest.importorskip("pdoc", reason="the API reference needs pdoc (extra: docs)")


def _api_docs():
    return conftest.load_script("scripts/api_docs.py", "api_docs")


def test_the_api_reference_builds(tmp_path):
    index = _api_docs().build(tmp_path, show_source=conftest.RUNSLOW)
    assert index.is_file()
    for page in ("sciltl.html", "sciltl/compiler/frontend.html", "sciltl/core/dfa.html",
                 "sciltl/runtime/controller.html", "sciltl/api.html"):
        assert (tmp_path / page).is_file(), page
    frontend = (tmp_path / "sciltl/compiler/frontend.html").read_text(encoding="utf-8")
    # the docstrings are there, as text and as code
    assert "compile_file" in frontend and "Check a .sciltl file and compile" in frontend
    for page in ("sciltl/errors.html", "sciltl/experiments/executors.html",
                 "sciltl/tools/analysis.html"):
        assert (tmp_path / page).is_file(), page
    if conftest.RUNSLOW:        # and the source of every function, highlighted
        assert "View Source" in frontend and '<span class="nf">compile_file</span>' in frontend


def test_a_page_shows_its_source(tmp_path):
    """The source view of the full build, on one module's page."""
    _api_docs().build(tmp_path, only=["sciltl.compiler.frontend"])
    frontend = (tmp_path / "sciltl/compiler/frontend.html").read_text(encoding="utf-8")
    assert "Check a .sciltl file and compile" in frontend and "View Source" in frontend
    assert '<span class="k">def</span><span class="w"> </span><span class="nf">compile_file' \
        in frontend
