"""Every model that loads gives the same bits as before its observation table became sparse
(issue 25): arrays, exact updates, letters, exact values, search trees and closed-loop runs,
against the digests in ``tests/data/pins.json`` that the dense storage gave (``tests/pins.py``
computes them and says what each covers)."""
from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from tests import pins

PINNED = json.loads((Path(__file__).parent / "data" / "pins.json").read_text())
CASES = pins.cases()


def _ids() -> list[str]:
    return sorted(n for n in PINNED if not n.startswith("material/"))


def test_every_case_in_the_repository_is_pinned():
    # A case added without a digest would pass unchecked.
    assert sorted(n for n in CASES if not n.startswith("material/")) == _ids()


@pytest.mark.parametrize("name", _ids())
def test_same_bits_as_the_dense_storage(name):
    assert pins.case_digest(CASES[name]()) == PINNED[name]


@pytest.mark.parametrize("name", sorted(n for n in PINNED if n.startswith("material/")))
def test_same_bits_on_the_shared_material(name):
    if not os.environ.get("SCILTL_MATERIAL"):
        pytest.skip("SCILTL_MATERIAL is unset: the shared test material's models are not "
                    "checked")
    assert pins.case_digest(CASES[name]()) == PINNED[name]


@pytest.mark.parametrize("name", [n for n in _ids() if n.startswith(("examples/", "bench/"))])
def test_the_kernels_sparse_path_gives_the_dense_paths_bits(name, monkeypatch):
    # The kernels keep a dense copy of a small observation table (engine.DENSE_O_*); a
    # big model's searches read the CSR rows instead, and must grow the same trees.
    import sciltl.runtime.mcts.engine as engine

    monkeypatch.setattr(engine, "DENSE_O_LIMIT", -1)
    monkeypatch.setattr(engine, "DENSE_O_MAX", -1)
    got = pins.case_digest(CASES[name]())
    assert got["search"] == PINNED[name]["search"]
    assert got["episodes"] == PINNED[name]["episodes"]
