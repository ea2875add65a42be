"""Short summaries: what a notebook cell or ``repr`` shows of a compiled spec, a DFA, a model, a
controller and an experiment's result (at most 20 lines, never the arrays)."""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

import sciltl
from sciltl.core.dfa import DFA

ROOT = Path(__file__).resolve().parents[1]
TIGER = ROOT / "examples" / "tiger.sciltl"
DRONE = ROOT / "examples" / "drone.sciltl"


@pytest.fixture(scope="module")
def drone():
    return sciltl.compile_file(DRONE)


@pytest.fixture(scope="module")
def tiger():
    return sciltl.compile_file(TIGER)


def _short(text: str) -> None:
    assert len(text.splitlines()) <= 20, text
    assert len(text) < 2500, text


def test_compiled_spec_summary(drone):
    r = repr(drone)
    _short(r)
    assert r.splitlines()[0] == f"CompiledSpec 'mission' of {DRONE}"
    assert "F located & F landed & !landed U located" in r
    assert "any s: b[s] > 0.9" in r                      # the legend
    assert "4 states, initial 0, accepting 3, trap 2" in r
    assert "'drone': 256 states, 5 actions, 5 observations" in r
    html = drone._repr_html_()
    assert "<table>" in html and "located" in html
    if shutil.which("dot"):
        assert "<svg" in html                               # the DFA, drawn with its legend


def test_dfa_summary_and_drawing(drone):
    r = repr(drone.dfa)
    _short(r)
    assert r.splitlines()[0] == "DFA: 4 states, 2 propositions"
    assert "0 -> 1" in r and "located & !landed" in r and "trap          2" in r
    svg = drone.dfa._repr_svg_()
    if shutil.which("dot"):
        assert svg is not None and svg.lstrip().startswith(("<?xml", "<svg", "<!--"))
        assert "<svg" in svg and "located" in svg
    else:
        assert svg is None


def test_a_large_dfa_lists_few_transitions_and_is_not_drawn():
    n = 80
    delta = np.tile((np.arange(n, dtype=np.int32) + 1) % n, (2, 1)).T.copy()
    acc = np.zeros(n, dtype=bool)
    acc[n - 1] = True
    d = DFA(("p",), delta, 0, acc)
    r = repr(d)
    _short(r)
    assert "more transitions" in r
    assert d._repr_svg_() is None


def test_model_summary(tiger, drone):
    r = repr(tiger.program.model)
    _short(r)
    assert r.splitlines()[0] == "Model 'tiger': 4 states, 3 actions, 2 observations"
    assert "state : {tiger_left, tiger_right, escaped, eaten}" in r
    assert "2 states with positive probability" in r
    assert "dx, dy, tx, ty : 0..3" in repr(drone.program.model)
    assert "<table>" in drone.program.model._repr_html_()


def test_controller_summary(tiger):
    ctl = sciltl.controller(tiger, sims=50, depth=5, seed=0)
    r = repr(ctl)
    _short(r)
    assert r.splitlines()[0] == "Controller for 'tiger' (DFA of 5 states)"
    assert "sims=50, depth=5" in r and "running" in r
    assert "tiger_left: 0.500" in r
    a = ctl.act()
    ctl.observe(a, 0)
    r = repr(ctl)
    assert "last search" in r and "history" in r
    assert "<table>" in ctl._repr_html_()


def test_experiment_and_run_summaries(tiger):
    from sciltl.compiler.labeling import lower

    res = sciltl.run_experiment(tiger.program.model, lower(tiger.abstraction), tiger.dfa,
                                sciltl.MCTSSettings(sims=50, depth=6), runs=3, horizon=15)
    r = repr(res)
    _short(r)
    assert r.splitlines()[0] == "ExperimentResult: 3 runs, seed 0, horizon 15"
    assert "95% CI" in r and "time per decision" in r
    assert "<table>" in res._repr_html_()
    one = repr(res.results[0])
    _short(one)
    assert one.startswith("EpisodeResult: run 0, ") and "actions" in one


def test_solve_result_summary(tiger):
    res = sciltl.solve_spec(tiger, 4)
    r = repr(res)
    _short(r)
    assert r.startswith("SolveResult: V* = ") and "within 4 steps" in r
    assert "best first action  listen" in r and "open_left: 0" in r
