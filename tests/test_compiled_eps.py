"""A compiled spec keeps its tolerance (issue 28): ``sciltl.compile_file(f, eps=e)`` labels
beliefs with ``e`` in the controller, the solver and the letters, as ``sciltlc ... --eps e``
does. Before, the spec forgot ``eps`` and the API labeled with 1e-9 (only the command line,
which lowered the spec a second time, was right)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import sciltl
from sciltl.cli import main
from sciltl.compiler.frontend import compile_file, compile_text
from sciltl.runtime.belief import initial_belief, successors
from sciltl.runtime.labeling_eval import batch_letters, compile_labeling

ROOT = Path(__file__).resolve().parents[1]
SPECS = ["examples/tiger.sciltl", "bench/problems/diagnose.sciltl",
         "bench/problems/careful.sciltl", "bench/problems/probe.sciltl"]
H = 4


def _cli_value(capsys, f: str, eps: float) -> float:
    assert main(["solve", f, "--horizon", str(H), "--eps", str(eps), "--json"]) == 0
    return float(json.loads(capsys.readouterr().out)["value"])


@pytest.mark.parametrize("f", SPECS)
def test_api_solves_and_labels_with_the_specs_eps_as_the_cli_does(f, capsys):
    path = str(ROOT / f)
    vals = {}
    for eps in (1e-9, 0.05):
        c = compile_file(path, eps=eps)
        assert c.eps == eps and c.labeling.eps == eps
        vals[eps] = sciltl.solve_spec(c, horizon=H).value
        assert vals[eps] == _cli_value(capsys, path, eps)
        # The letters of b0's children: the compiled spec's labeling against a fresh lowering
        # at the same eps (the CLI's path).
        from sciltl.compiler.labeling import lower

        m = c.program.model
        b0 = initial_belief(m)
        ch = successors(m, np.array([0, b0.support_size]), b0.idx, b0.p, 0)
        got = batch_letters(compile_labeling(c.labeling, m.n_states), ch.ptr, ch.idx, ch.p)
        ref = batch_letters(compile_labeling(lower(c.abstraction, eps), m.n_states), ch.ptr,
                            ch.idx, ch.p)
        assert np.array_equal(got, ref)
        # The controller labels with it too.
        ctl = sciltl.controller(c, sims=20, depth=4, seed=0)
        assert ctl.cl.eps == eps
    # The tolerance matters on these specs (else the test would show nothing).
    assert vals[1e-9] != vals[0.05]


def test_compile_text_takes_what_compile_file_takes():
    text = (ROOT / "examples" / "tiger.sciltl").read_text()
    a = compile_text(text, file=str(ROOT / "examples" / "tiger.sciltl"), eps=0.05, timeout=10.0)
    b = compile_file(ROOT / "examples" / "tiger.sciltl", eps=0.05, timeout=10.0)
    assert (a.eps, a.timeout) == (b.eps, b.timeout) == (0.05, 10.0)
    assert np.array_equal(a.dfa.delta, b.dfa.delta)
    assert sciltl.solve_spec(a, horizon=H).value == sciltl.solve_spec(b, horizon=H).value
