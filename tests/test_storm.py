"""``solve`` against Storm, an outside model checker, on fully observable models.

There every belief is a point, so sc-iLTL is ordinary co-safe LTL over state labels; Storm's
``Pmax=? [φ]`` (with its own automaton from the formula text) must match ``solve --horizon inf``,
and its bounded ``Pmax=? [F<=k "a"]`` our finite horizon ``k``. Skipped only when stormpy is not
installed (the ``verify`` extra).
"""
from __future__ import annotations

import numpy as np
import pytest

from sciltl.errors import SciltlError
from sciltl.compiler.frontend import compile_text
from sciltl.compiler.labeling import lower
from sciltl.verify import storm as sb
from conftest import examples
from sciltl.runtime.exact.solve import solve

stormpy = pytest.importorskip("stormpy", reason="stormpy is not installed (pip install "
                                                 "'sciltl[verify]'): Storm comparisons skipped")

TOL = 1e-6


def ours_and_storm(text: str, spec: str | None = None, horizon=None, bound=None):
    c = compile_text(text, spec=spec)
    lab = lower(c.abstraction)
    ours = solve(c.program.model, lab, c.dfa, horizon, precision=1e-12).value
    theirs = sb.storm_pmax(c.program.model, lab, c.abstraction.formula, list(c.dfa.props),
                           bound=bound)
    return ours, theirs, c


# --- Hand-written fully observable models ---------------------------------------------------

def grid_text(n: int = 3, slip: float = 0.2) -> str:
    """An n×n grid, O = identity: moves succeed with 1 - slip, else the robot stays; a pit."""
    names = [f"c{x}{y}" for x in range(n) for y in range(n)]
    pit = n * n - n        # (n-1, 0)
    moves = {"up": (0, 1), "down": (0, -1), "left": (-1, 0), "right": (1, 0)}
    acts = []
    for a, (dx, dy) in moves.items():
        rows = []
        for i in range(n * n):
            x, y = divmod(i, n)
            r = [0.0] * (n * n)
            if i == pit:
                r[i] = 1.0
            else:
                nx, ny = min(max(x + dx, 0), n - 1), min(max(y + dy, 0), n - 1)
                r[nx * n + ny] += 1 - slip
                r[i] += slip
            rows.append("[" + ", ".join(repr(v) for v in r) + "]")
        acts.append(f"  action {a} {{ T = [{', '.join(rows)}]; }}")
    return (f"pomdp grid {{\n  states {', '.join(names)};\n  actions {', '.join(moves)};\n"
            f"  observations {', '.join('o' + s for s in names)};\n  init {{ c00: 1 }}\n"
            f"  O = identity;\n" + "\n".join(acts) + "\n}\n"
            f"pred goal := P(state == c{n - 1}{n - 1}) >= 1;\n"
            f"pred pit := b[c{n - 1}0] >= 1;\n"
            f"pred corner := P(state == c0{n - 1}) > 0.5;\n"       # not a P(...) >= 1 atom
            "spec reach := F goal;\n"
            "spec safe := !pit U goal;\n"
            "spec tour := F (corner & X F goal) & !pit U corner;\n"
            "spec soon := F[<=4] goal;\n")


GATED = """
pomdp gated {
  var x : 0..3 = 0;
  action step { x' ~ {0.6: min(x + 1, 3), 0.4: x}; }
  action leap requires x == 1 { x' ~ {0.5: 3, 0.5: 0}; }
  observations o0, o1, o2, o3;
  observe { when x == 0 => o0; when x == 1 => o1; when x == 2 => o2; otherwise => o3; }
}
pred top := P(x == 3) >= 1;
pred mid := E[x] >= 1.5;
spec reach := F top;
spec via := F (mid & X top);
"""


@pytest.mark.parametrize("spec", ["reach", "safe", "tour", "soon"])
def test_grid_matches_storm(spec):
    ours, theirs, _ = ours_and_storm(grid_text(), spec)
    assert ours == pytest.approx(theirs, abs=TOL)


@pytest.mark.parametrize("spec", ["reach", "via"])
def test_gated_matches_storm(spec):
    ours, theirs, _ = ours_and_storm(GATED, spec)
    assert ours == pytest.approx(theirs, abs=TOL)


@pytest.mark.parametrize("k", [0, 1, 2, 4, 6, 9])
def test_grid_bounded_matches_storm(k):
    text = grid_text()
    c = compile_text(text, spec="reach")
    lab = lower(c.abstraction)
    ours = solve(c.program.model, lab, c.dfa, k).value
    goal = c.abstraction.formula.arg            # F goal: the proposition under F
    theirs = sb.storm_pmax(c.program.model, lab, goal, list(c.dfa.props), bound=k)
    assert ours == pytest.approx(theirs, abs=TOL)
    # The spec's own F[<=k], solved unbounded, is the same number.
    ck = compile_text(text.replace("F[<=4] goal", f"F[<={k}] goal"), spec="soon")
    assert solve(ck.program.model, lower(ck.abstraction), ck.dfa, None).value == \
        pytest.approx(theirs, abs=TOL)


def test_prism_text_gives_the_same_value(tmp_path):
    c = compile_text(grid_text(), spec="safe")
    lab = lower(c.abstraction)
    m = c.program.model
    labels = sb.point_labels(m, lab)
    names = sb.label_names(list(c.dfa.props))
    path = tmp_path / "grid.prism"
    path.write_text(sb.prism_program(m, labels, names))
    prog = stormpy.parse_prism_program(str(path))
    formula = sb.ltl_formula(c.abstraction.formula, dict(zip(c.dfa.props, names)))
    props = stormpy.parse_properties(f"Pmax=? [{formula}]", prog)
    mdp = stormpy.build_model(prog, props)
    r = stormpy.model_checking(mdp, props[0])
    ours = solve(m, lab, c.dfa, None).value
    assert r.get_value(int(mdp.initial_states[0])) == pytest.approx(ours, abs=TOL)


def test_bridge_refuses_partially_observable_models():
    from conftest import EXAMPLES
    from sciltl.compiler.frontend import compile_file

    c = compile_file(EXAMPLES / "tiger.sciltl")
    with pytest.raises(SciltlError, match="not fully observable"):
        sb.storm_pmax(c.program.model, lower(c.abstraction), c.abstraction.formula,
                      list(c.dfa.props))


# --- Random MDPs × random co-safe formulas --------------------------------------------------

def random_mdp_text(rng: np.random.Generator, props: list[str]) -> str:
    S = int(rng.integers(3, 9))
    A = int(rng.integers(1, 4))
    names = [f"s{i}" for i in range(S)]
    # One or two absorbing states: without them most maximal probabilities are 0 or 1.
    sinks = set(range(S - int(rng.integers(1, 3)), S))
    acts = []
    for a in range(A):
        rows = []
        for s in range(S):
            if s in sinks:
                rows.append("[" + ", ".join("1.0" if j == s else "0.0" for j in range(S)) + "]")
                continue
            k = int(rng.integers(1, 4))
            succ = list(rng.choice(S, size=k, replace=False))
            if rng.random() < 0.6:        # leak into a sink: values strictly between 0 and 1
                succ.append(int(rng.choice(sorted(sinks))))
            w = rng.random(len(succ)) + 0.05
            r = np.zeros(S)
            np.add.at(r, succ, w / w.sum())
            rows.append("[" + ", ".join(repr(float(v)) for v in r) + "]")
        acts.append(f"  action a{a} {{ T = [{', '.join(rows)}]; }}")
    preds = []
    for p in props:
        # s0 (the start) carries no label, so that few formulas hold before any step.
        states = [names[i] for i in range(1, S) if rng.random() < 0.35] \
            or [names[int(rng.integers(1, S))]]
        cond = " or ".join(f"state == {s}" for s in states)
        preds.append(f"pred {p} := P({cond}) >= 1;")
    actions = ", ".join(f"a{a}" for a in range(A))
    return (f"pomdp r {{\n  states {', '.join(names)};\n  actions {actions};\n"
            f"  observations {', '.join('o' + s for s in names)};\n  init {{ s0: 1 }}\n"
            "  O = identity;\n" + "\n".join(acts) + "\n}\n" + "\n".join(preds) + "\n")


def random_cosafe(rng: np.random.Generator, props: list[str], depth: int) -> str:
    """A random formula over & | X U F and literals (co-safe by construction)."""
    if depth == 0 or rng.random() < 0.25:
        p = props[int(rng.integers(len(props)))]
        return f"!{p}" if rng.random() < 0.3 else p
    op = rng.choice(["&", "|", "X", "U", "F", "F"])
    if op in ("X", "F"):
        return f"{op} ({random_cosafe(rng, props, depth - 1)})"
    return f"({random_cosafe(rng, props, depth - 1)}) {op} ({random_cosafe(rng, props, depth - 1)})"


# 100 random MDPs against Storm by default, 200 with --runslow
N_RANDOM = examples(100, 200)


def test_random_mdps_match_storm():
    rng = np.random.default_rng(20240607)
    agree = 0
    nontrivial = 0
    for case in range(N_RANDOM):
        props = ["a", "b", "c"][: int(rng.integers(2, 4))]
        text = random_mdp_text(rng, props)
        f = random_cosafe(rng, props, int(rng.integers(1, 4)))
        ours, theirs, c = ours_and_storm(text + f"spec phi := {f};\n")
        assert ours == pytest.approx(theirs, abs=TOL), (case, f, ours, theirs, text)
        agree += 1
        nontrivial += 0.0 < theirs < 1.0
    assert agree == N_RANDOM
    assert nontrivial >= N_RANDOM // 8       # the generator is not all 0s and 1s


def test_random_mdps_bounded_match_storm():
    rng = np.random.default_rng(99)
    for case in range(60):
        text = random_mdp_text(rng, ["a"]) + "spec phi := F a;\n"
        c = compile_text(text)
        lab = lower(c.abstraction)
        k = int(rng.integers(0, 7))
        ours = solve(c.program.model, lab, c.dfa, k).value
        theirs = sb.storm_pmax(c.program.model, lab, c.abstraction.formula.arg,
                               list(c.dfa.props), bound=k)
        assert ours == pytest.approx(theirs, abs=TOL), (case, k, text)
