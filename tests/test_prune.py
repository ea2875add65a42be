"""Impossible letters (issue 12): letters no belief of the simplex produces are found by linear
programs, made don't-cares, left out of the drawing, and never make the DFA larger."""
from __future__ import annotations

import pytest

from sciltl.compiler.frontend import compile_text
from sciltl.compiler.labeling import lower
from sciltl.compiler.prune import impossible_letters

pytest.importorskip("scipy")

TIGER = """pomdp t { var h : {l, r}; action listen { } observations hl, hr;
  observe { when h == l => {0.85: hl, 0.15: hr}; otherwise => {0.15: hl, 0.85: hr}; } }
pred sureL := P(h == l) > 0.9;
pred sureR := P(h == r) > 0.9;
pred leanL := P(h == l) >= 0.5;
"""


def test_two_sure_beliefs_of_disjoint_events_cannot_hold_together():
    c = compile_text(TIGER + "spec s := F sureL | F sureR;", backend="native")
    both = c.dfa.letter({"sureL", "sureR"})
    assert c.pruned == 1 and c.dfa.dont_care == (both,)
    from sciltl.formats.dot import to_dot
    dot = to_dot(c.dfa, c.legend())
    assert "sureL & sureR" not in dot and 'label="sureL | sureR"' in dot


def test_only_what_is_proved_impossible_is_pruned():
    c = compile_text(TIGER + "spec s := F sureL & F leanL & F sureR & F !leanL;",
                     backend="native")
    lab = lower(c.abstraction)
    bad = set(impossible_letters(lab, 2))
    names = c.dfa.props
    for m in range(1 << len(names)):
        on = {p for i, p in enumerate(names) if m >> i & 1}
        # sureL forces leanL; sureR forces !leanL; sureL and sureR exclude each other.
        expect = (("sureL" in on and "leanL" not in on) or ("sureR" in on and "leanL" in on)
                  or {"sureL", "sureR"} <= on)
        assert (m in bad) == expect, on


@pytest.mark.parametrize("backend", ["native", "mona"])
@pytest.mark.parametrize("spec", ["F (sureL & sureR & X leanL)", "F sureL & F sureR",
                                  "!sureR U (sureL & X sureR)", "F leanL", "G[<=2] !sureL"])
def test_the_dfa_never_gets_larger(spec, backend):
    src = TIGER + f"spec s := {spec};"
    full = compile_text(src, backend=backend)
    from sciltl.compiler.frontend import compile_program
    plain = compile_program(full.program, backend=backend, prune_letters=False)
    assert full.dfa.n_states <= plain.dfa.n_states
    if spec.startswith("F (sureL & sureR"):
        assert full.dfa.n_states == 1 < plain.dfa.n_states     # never satisfiable: one state
    # On every possible letter the two automata agree on short words.
    ok = [m for m in range(full.dfa.n_letters) if m not in full.dfa.dont_care]
    import itertools
    for word in itertools.product(ok, repeat=3):
        assert full.dfa.accepts(list(word)) == plain.dfa.accepts(list(word))


def test_lp_work_is_bounded_and_pruning_stays_sound(monkeypatch):
    """Past the LP budget nothing more is proved impossible (pruning less is sound): a model of
    millions of states costs no LP time, and what was pruned within the budget stays right."""
    from sciltl.compiler import prune as P
    calls = []
    real = P._feasible

    def counted(rows, n):
        calls.append(n)
        return real(rows, n)

    c = compile_text(TIGER + "spec s := F sureL | F sureR;", backend="native")
    lab, n = lower(c.abstraction), c.program.model.n_states
    full = P.impossible_letters(lab, n)
    assert full                                   # sureL & sureR: impossible
    monkeypatch.setattr(P, "_feasible", counted)
    monkeypatch.setattr(P, "MAX_LP_WORK", 0)
    assert P.impossible_letters(lab, n) == [] and calls == []


def test_merging_equal_states_keeps_every_verdict():
    """States with equal columns and bounds are merged into one variable before HiGHS runs; on
    random LPs built to have many such states, the verdict is the unmerged LP's."""
    import numpy as np
    from scipy.optimize import linprog

    from sciltl.compiler import prune as P
    rng = np.random.default_rng(7)
    for _ in range(200):
        n, k = int(rng.integers(2, 30)), int(rng.integers(0, 4))
        pool = rng.choice([-1.0, 0.0, 0.5, 1.0], size=(k, 3))
        A = pool[:, rng.integers(0, 3, n)]             # few distinct columns
        t = rng.uniform(-0.6, 0.6, k)
        # Each row names some states (the others' coefficients are 0): the states no
        # constraint names become one column in _feasible, which must not change the answer.
        cons: list = []
        for i in range(k):
            named = np.flatnonzero(rng.random(n) < 0.6)
            A[i, np.setdiff1d(np.arange(n), named)] = 0.0
            cons.append(("row", (named, A[i, named]), float(t[i])))
        lo, hi = np.zeros(n), np.ones(n)
        for kind in rng.choice(["lo", "hi"], size=int(rng.integers(0, 3))):
            idx = np.flatnonzero(rng.random(n) < 0.4)
            v = float(rng.uniform(0, 0.3) if kind == "lo" else rng.uniform(0.05, 1))
            cons.append((str(kind), idx, v))
            if kind == "lo":
                lo[idx] = np.maximum(lo[idx], v)
            else:
                hi[idx] = np.minimum(hi[idx], v)
        if (lo > hi).any():
            continue
        res = linprog(np.zeros(n), A_ub=A if k else None, b_ub=t if k else None,
                      A_eq=np.ones((1, n)), b_eq=[1.0], bounds=np.column_stack([lo, hi]),
                      method="highs")
        assert P._feasible(cons, n) == (res.status != 2)


def test_extreme_atoms_over_every_state_cost_linear_memory():
    """`all s: b[s] < c` over n states is n bounds, not n dense rows of n (which took 3.2 GB at
    20,000 states); merged, the LP has two variables."""
    import tracemalloc

    from sciltl.compiler.check.checker import check_text
    from sciltl.compiler.frontend import compile_program
    src = ("pomdp m { var x : 0..29999; action go { } observations o; "
           "observe { otherwise => o; } }\n"
           "pred flat := all s: b[s] < 0.9;\npred high := P(x == 0) > 0.95;\n"
           "spec s := F flat & F high;")
    c = compile_program(check_text(src, all_specs=False), backend="native", prune_letters=False)
    lab = lower(c.abstraction)
    tracemalloc.start()
    try:
        bad = impossible_letters(lab, 30_000)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 64 * 2 ** 20, peak
    flat, high = (c.dfa.props.index(p) for p in ("flat", "high"))
    assert bad == [1 << flat | 1 << high]            # b[0] > 0.95 is not flat


def test_check_counts_the_pruned_letters_in_words(tmp_path, capsys):
    from sciltl.cli import main
    f = tmp_path / "t.sciltl"
    f.write_text(TIGER + "spec s := F sureL | F sureR;")
    assert main(["check", str(f)]) == 0
    assert "DFA of 2 states (1 impossible letter pruned)" in capsys.readouterr().out


def test_one_row_programs_are_decided_as_highs_decides_them():
    """A program of at most one row is decided without HiGHS (a fractional knapsack); on random
    ones, boxes that may be empty or miss the simplex included, the verdict is HiGHS's
    wherever HiGHS's answer is not within its tolerance of the boundary."""
    import numpy as np
    from scipy.optimize import linprog

    from sciltl.compiler import prune as P
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(600):
        n = int(rng.integers(1, 12))
        a = rng.normal(size=n) * (rng.random() < 0.9)
        lo = np.where(rng.random(n) < 0.3, rng.uniform(0, 0.5, n), 0.0)
        hi = np.where(rng.random(n) < 0.3, rng.uniform(0, 1, n), 1.0)
        t = float(rng.normal())
        # the least a·x over the box and the simplex, or +inf where they do not meet
        ref = linprog(a, A_eq=np.ones((1, n)), b_eq=[1.0],
                      bounds=np.column_stack([lo, np.maximum(hi, lo)]), method="highs")
        empty = bool((lo > hi).any()) or ref.status == 2
        if not empty and abs(ref.fun - t) < 1e-6:
            continue                     # on the boundary: either answer is sound
        assert P._one_row_feasible(a, t, lo, hi) == (not empty and ref.fun <= t)
        checked += 1
    assert checked > 500


@pytest.mark.parametrize("folder", ["examples", "bench/problems"])
def test_every_shipped_spec_prunes_the_letters_highs_prunes(folder, monkeypatch):
    """The one-row shortcut changes no verdict on the specs the project ships: each one's
    impossible letters are those found with every program sent to HiGHS."""
    from pathlib import Path

    from scipy.optimize import linprog

    from sciltl.compiler import prune as P
    from sciltl.compiler.frontend import compile_file

    def highs(a, t, lo, hi):
        m = len(lo)
        res = linprog(np.zeros(m), A_ub=a[None, :] if a.size else None,
                      b_ub=[t] if a.size else None, A_eq=np.ones((1, m)), b_eq=[1.0],
                      bounds=np.column_stack([lo, hi]), method="highs")
        return res.status != 2

    import numpy as np
    root = Path(__file__).resolve().parents[1]
    from tests.conftest import THIRD_PARTY_MODELS

    for f in sorted((root / folder).glob("*.sciltl")):
        if f.name in THIRD_PARTY_MODELS:
            continue        # its model is third-party material (tests/test_rocksample.py)
        fast = compile_file(f)
        with monkeypatch.context() as mp:
            mp.setattr(P, "_one_row_feasible", highs)
            ref = compile_file(f)
        assert fast.pruned == ref.pruned and fast.dfa.dont_care == ref.dfa.dont_care, f.name
        assert np.array_equal(fast.dfa.delta, ref.dfa.delta), f.name
