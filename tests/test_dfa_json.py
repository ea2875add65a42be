"""One DFA document: ``sciltlc dfa --json`` reads back through ``DFA.from_json`` into the DFA the
compiler built, and a malformed document is refused with the key named."""
from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import EXAMPLES
from sciltl.cli import main
from sciltl.compiler.frontend import compile_file
from sciltl.core.dfa import DFA


def _same(a: DFA, b: DFA) -> None:
    assert a.props == b.props and a.init == b.init and a.trap == b.trap
    assert a.delta.dtype == b.delta.dtype and np.array_equal(a.delta, b.delta)
    assert a.accepting.dtype == b.accepting.dtype and np.array_equal(a.accepting, b.accepting)


@pytest.mark.parametrize("path,spec,backend", [
    ("drone.sciltl", None, "auto"), ("drone.sciltl", None, "native"),
    ("tiger.sciltl", "mission", "native"), ("patrol.sciltl", None, "auto"),
    ("rover.sciltl", None, "native")])
def test_dfa_json_reads_back_into_the_compiled_dfa(path, spec, backend, capsys):
    args = ["dfa", str(EXAMPLES / path), "--json", "--backend", backend]
    assert main(args + (["--spec", spec] if spec else [])) == 0
    doc = json.loads(capsys.readouterr().out)
    compiled = compile_file(EXAMPLES / path, spec=spec, backend=backend)
    back = DFA.from_json(doc)
    _same(back, compiled.dfa)
    # The readable parts sit beside the table and agree with it.
    assert doc["spec"] == compiled.name and doc["backend"] == compiled.backend
    assert set(doc["legend"]) <= set(doc["props"])
    assert [s["id"] for s in doc["states"]] == list(range(back.n_states))
    assert [s["id"] for s in doc["states"] if s["accepting"]] == doc["accepting"]
    for t in doc["transitions"]:
        assert all(back.delta[t["from"], m] == t["to"] for m in t["letters"])
    # And DFA.to_json is the same core.
    assert {k: doc[k] for k in back.to_json()} == back.to_json()


def test_to_json_round_trips_a_dfa_without_trap():
    d = DFA(("a",), np.array([[0, 1], [1, 1]], dtype=np.int32), 0, np.array([False, True]))
    doc = json.loads(json.dumps(d.to_json()))
    assert doc["trap"] is None and doc["accepting"] == [1]
    _same(DFA.from_json(doc), d)


@pytest.mark.parametrize("key", ["props", "init", "accepting", "delta"])
def test_a_missing_key_is_named(key):
    doc = DFA(("a",), np.array([[0, 1], [1, 1]], dtype=np.int32), 0,
              np.array([False, True])).to_json()
    del doc[key]
    with pytest.raises(ValueError, match=f"missing key '{key}'"):
        DFA.from_json(doc)


@pytest.mark.parametrize("change,message", [
    ({"delta": [[0, 1]]}, "one per letter"),                   # rows of 2 letters, 2 props
    ({"delta": [[0, 1, 1, 0], [1, 1, 1]]}, "rows of 4 states"),
    ({"delta": [[0, 1, 1, 0.5], [1, 1, 1, 1]]}, "state numbers"),
    ({"accepting": [True, False]}, "'accepting' must be a list of state numbers"),
    ({"accepting": [7]}, "outside 0..1"),
    ({"init": "0"}, "'init' must be a state number"),
    ({"trap": 9}, "'trap' must be a state"),
    ({"props": "ab"}, "'props' must be a list"),
    ({"delta": [[0, 9, 0, 0], [1, 1, 1, 1]]}, "outside the state set"),
])
def test_malformed_documents_are_refused_clearly(change, message):
    doc = dict({"props": ["a", "b"], "init": 0, "accepting": [1], "trap": None,
                "delta": [[0, 1, 1, 0], [1, 1, 1, 1]]}, **change)
    with pytest.raises(ValueError, match=message):
        DFA.from_json(doc)
    with pytest.raises(ValueError, match="expected an object"):
        DFA.from_json([1, 2])
