"""The API reference builds from the docstrings (pdoc), with a page for every public module."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytest.importorskip("pdoc", reason="the API reference needs pdoc (extra: docs)")


def test_the_api_reference_builds(tmp_path):
    spec = importlib.util.spec_from_file_location("api_docs", ROOT / "scripts" / "api_docs.py")
    assert spec is not None and spec.loader is not None
    api_docs = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(api_docs)
    index = api_docs.build(tmp_path)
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
