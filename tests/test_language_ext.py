"""Constructs users wanted to write (issue 12): bounded G/U/X, conditional probabilities, quoted
names, did(action), action families, abs/min/max over belief terms, parametrised predicates,
model arithmetic, init weights, integer observations."""
from __future__ import annotations

import numpy as np
import pytest

from sciltl.compiler.frontend import compile_text
from sciltl.compiler.check.predicates import LinAtom
from sciltl.errors import SciltlError
from sciltl.testing.dense import dense_O

COUNTER = """pomdp m { var x : 0..3 = 0; action up { x' = min(x + 1, 3); }
  observations o; observe { otherwise => o; } }
pred a := P(x <= 1) >= 1;
pred b := P(x == 2) >= 1;
pred top := P(x == 3) >= 1;
"""
# The word the counter produces: x = 0, 1, 2, 3, 3, ...: a, a, b, top, top, ...
WORD = [{"a"}, {"a"}, {"b"}, {"top"}, {"top"}]


@pytest.mark.parametrize("backend", ["native", "mona"])
@pytest.mark.parametrize("spec, accepted", [
    ("G[<=1] a", True), ("G[<=2] a", False),
    ("X[2] b", True), ("X[1] b", False), ("X[0] a", True),
    ("a U[<=2] b", True), ("a U[<=1] b", False),
    ("F[<=3] top", True), ("F[<=2] top", False),
])
def test_bounded_operators(spec, accepted, backend):
    c = compile_text(COUNTER + f"spec s := {spec};", backend=backend)
    props = set(c.dfa.props)
    word = [x & props for x in WORD]
    assert c.accepts(word) is accepted


def test_bounds_are_refused_past_the_limit():
    with pytest.raises(SciltlError, match=r"the bound 10001 of `G\[<=k\]` is too large"):
        compile_text(COUNTER + "spec s := G[<=10001] a;")
    with pytest.raises(SciltlError, match=r"the bound of `U\[<=k\]` must be >= 0"):
        compile_text(COUNTER + "spec s := a U[<=-1] b;")
    with pytest.raises(SciltlError, match=r"the bound 101 of `U\[<=k\]` is too large \(at most "
                                          r"100: it is unrolled"):
        compile_text(COUNTER + "spec s := a U[<=101] b;")
    for spec in ("a U[<=100] top", "X[100] top"):      # the limit itself compiles
        assert compile_text(COUNTER + f"spec s := {spec};", backend="native").dfa.n_states > 100


HIDDEN = """pomdp m { var h : 0..3; action go { } observations o; observe { otherwise => o; } }
"""


def test_conditional_probability_is_a_linear_atom():
    c = compile_text(HIDDEN + "pred q := P(h == 1 given h <= 1) > 0.4;\nspec s := F q;")
    # P(h==1 and h<=1) - 0.4 P(h<=1) > 0:  0.6 b[1] - 0.4 b[0] > 0
    assert c.program.preds["q"].tree == LinAtom((0, 1), (-0.4, 0.6), ">", 0.0)
    c = compile_text(HIDDEN + "pred q := 0.6 > P(h == 1 given h <= 1);\nspec s := F q;")
    assert c.program.preds["q"].tree == LinAtom((0, 1), (-0.6, 0.4), "<", 0.0)


def test_conditional_probability_where_the_condition_has_mass_zero():
    from sciltl.compiler.labeling import lower
    from sciltl.runtime.belief import SparseBelief
    from sciltl.runtime.labeling_eval import compile_labeling, letter
    c = compile_text(HIDDEN + "pred ge := P(h == 1 given h <= 1) >= 0.5;\n"
                              "pred gt := P(h == 1 given h <= 1) > 0.5;\n"
                              "spec s := F (ge & X gt);")
    cl = compile_labeling(lower(c.abstraction), 4)
    b = SparseBelief(np.array([3]), np.array([1.0]))     # P(h <= 1) = 0
    bits = letter(cl, b)
    # 0 >= 0 holds and 0 > 0 does not: the documented reading of P(B) = 0.
    assert [(bits >> i) & 1 for i in range(2)] == [1, 0]


def test_p_of_a_bar_b_is_refused_with_both_spellings():
    with pytest.raises(SciltlError) as info:
        compile_text(HIDDEN + "pred q := P(h == 1 | h == 2) > 0.1;\nspec s := F q;")
    msg = info.value.diagnostics[0].message
    assert "`P(A or B)`" in msg and "`P(A given B) ⋈ c`" in msg
    compile_text(HIDDEN + "pred q := P(h == 1 or h == 2) > 0.1;\nspec s := F q;")


def test_conditional_probability_only_against_a_constant():
    with pytest.raises(SciltlError, match="not a conditional probability"):
        compile_text(HIDDEN + "pred q := P(h == 1 given h <= 1) + 1 > 0.1;\nspec s := F q;")


ROCK = """pomdp r {
  var rock : {good, bad};
  action sense { }
  action sample { }
  observations g, bd, none;
  observe after sense { when rock == good => {0.8: g, 0.2: bd}; otherwise => {0.8: bd, 0.2: g}; }
  observe after sample { otherwise => none; }
}
pred good := P(rock == good) >= 0.8;
spec careful := !did(sample) U (good & X did(sample));
"""


def test_did_is_its_own_proposition_and_the_solver_reads_it():
    from sciltl.compiler.labeling import lower
    from sciltl.runtime.exact.solve import solve
    c = compile_text(ROCK)
    assert set(c.dfa.props) == {"did(sample)", "good"}
    lab = lower(c.abstraction)
    assert lab.did == {c.dfa.props.index("did(sample)"): (1,)}
    # By hand: sense (0.5: g, then P(good) = 0.8: sample) + (0.5: bd, 0.32: g, 0.5: g, sample).
    r = solve(c.program.model, lab, c.dfa, 4)
    assert r.value == pytest.approx(0.5 + 0.5 * 0.32 * 0.5)
    assert r.best_action_names == ["sense"]


def test_did_in_the_product_step():
    from sciltl.compiler.labeling import lower
    from sciltl.runtime.labeling_eval import compile_labeling
    from sciltl.runtime.product import ACCEPTED, VIOLATED, initial_state, step
    c = compile_text(ROCK)
    m = c.program.model
    cl = compile_labeling(lower(c.abstraction), m.n_states)
    x = initial_state(m, cl, c.dfa)
    assert step(m, cl, c.dfa, x, "sample", "none").status == VIOLATED   # sampled too early
    x = step(m, cl, c.dfa, x, "sense", "g")                              # P(good) = 0.8
    assert step(m, cl, c.dfa, x, "sample", "none").status == ACCEPTED


def test_did_errors():
    with pytest.raises(SciltlError, match=r"no action `smaple`; did you mean `sample`"):
        compile_text(ROCK.replace("X did(sample)", "X did(smaple)"))
    with pytest.raises(SciltlError, match=r"can only be used in a spec, not in predicate"):
        compile_text(ROCK + "pred p := did(sample);")


def test_mcts_commands_read_did_and_agree_with_solve(tmp_path, capsys):
    """synth plans with did(...) (tests/test_mcts_did.py checks the planner itself): over 100
    seeded runs of 4 steps its success's 95% Wilson interval holds solve's V*_4 = 0.58."""
    import json
    from sciltl.cli import main
    f = tmp_path / "rock.sciltl"
    f.write_text(ROCK)
    assert main(["solve", str(f), "--horizon", "4"]) == 0
    assert "value: 0.58" in capsys.readouterr().out
    out = tmp_path / "synth.json"
    assert main(["synth", str(f), "--runs", "100", "--sims", "200", "--horizon", "4",
                 "--quiet", "--json", str(out)]) == 0
    summary = json.loads(out.read_text())["summary"]
    lo, hi = summary["wilson95"]
    assert lo <= 0.58 <= hi and summary["failures"].get("violated", 0) == 0


@pytest.mark.parametrize("pred, tree", [
    ("abs(P(h == 0) - 0.5) < 0.1",
     "BAnd(args=(LinAtom(idx=(0,), coef=(1.0,), op='<', c=0.6), "
     "LinAtom(idx=(0,), coef=(-1.0,), op='<', c=-0.4)))"),
    ("max(P(h == 0), P(h == 1)) > 0.9",
     "BOr(args=(LinAtom(idx=(0,), coef=(1.0,), op='>', c=0.9), "
     "LinAtom(idx=(1,), coef=(1.0,), op='>', c=0.9)))"),
    ("min(b[0], b[1]) >= 0.2",
     "BAnd(args=(LinAtom(idx=(0,), coef=(1.0,), op='>=', c=0.2), "
     "LinAtom(idx=(1,), coef=(1.0,), op='>=', c=0.2)))"),
    ("1 - max(b[0], b[1]) < 0.3",        # a negated max is a min: b0 > 0.7 or b1 > 0.7
     "BOr(args=(LinAtom(idx=(0,), coef=(-1.0,), op='<', c=-0.7), "
     "LinAtom(idx=(1,), coef=(-1.0,), op='<', c=-0.7)))"),
])
def test_min_max_abs_of_belief_terms_unfold_into_atoms(pred, tree):
    c = compile_text(HIDDEN + f"pred q := {pred};\nspec s := F q;")
    assert repr(c.program.preds["q"].tree) == tree


def test_min_max_that_cannot_unfold_is_refused():
    with pytest.raises(SciltlError, match="does not unfold into atoms"):
        compile_text(HIDDEN + "pred q := max(b[0], b[1]) + min(b[2], b[3]) > 0.5;\n"
                              "spec s := F q;")


def test_model_arithmetic_pow_exp_sqrt_log():
    c = compile_text("""const D0 = 2;
    def eff(d) = pow(2, -d / D0);            // RockSample's sensor: 2^(-d/d0)
    pomdp m { var h : {good, bad}; var d : 0..4 = 2;
      action sense { } observations g, b;
      observe { when h == good => {eff(d): g, 1 - eff(d): b};
                otherwise => {eff(d): b, 1 - eff(d): g}; } }
    pred q := P(h == good) > 0.6 & sqrt(4) == 2 & log(exp(1.5)) > 1.49;
    spec s := F q;""")
    m = c.program.model
    assert m.obs_prob(0, 2, 0) == pytest.approx(0.5)    # state (good, d=2): 2^(-2/2)
    for bad, msg in [("sqrt(-1)", "`sqrt` of a negative"), ("log(0)", "`log` of a number"),
                     ("pow(0, -1)", "divides by zero"), ("pow(2, 3, 4)", "takes 2 arguments")]:
        with pytest.raises(SciltlError, match=msg):
            compile_text(HIDDEN + f"const X = {bad};\npred q := P(h == 0) > 0.5;\n"
                                  "spec s := F q;")


def test_parametrised_predicates_keep_their_spelling():
    c = compile_text(HIDDEN + "pred found(k) := P(h == k) > 0.9;\n"
                              "spec s := !found(1) U found(2);", backend="native")
    assert c.dfa.props == ("found(1)", "found(2)")
    assert c.accepts([set(), {"found(2)"}]) and not c.accepts([{"found(1)"}, {"found(2)"}])


SONAR = """def dist(a, b) = abs(a - b);
pomdp s {
  var x : 0..3 = 0;
  var t : 0..3;
  init weights t + 1 where t != 0;
  action left { x' = max(x - 1, 0); }
  action right { x' = min(x + 1, 3); }
  observations range : 0..3;
  observe { otherwise => {0.8: dist(x, t), 0.2: min(dist(x, t) + 1, 3)}; }
}
pred found := any k in 0..3: P(t == k) > 0.9;
spec locate := F found;
"""


def test_init_weights_and_integer_observations():
    m = compile_text(SONAR).program.model
    # t = 1, 2, 3 weighted 2 : 3 : 4 (t = 0 excluded), x = 0 known
    assert m.init[:4] == pytest.approx([0, 2 / 9, 3 / 9, 4 / 9])
    assert m.observations == ("0", "1", "2", "3")
    assert dense_O(m)[0, 1].tolist() == pytest.approx([0, 0.8, 0.2, 0])    # x = 0, t = 1
    with pytest.raises(SciltlError, match=r"observation 4 is outside `observations range`"):
        compile_text(SONAR.replace("min(dist(x, t) + 1, 3)", "dist(x, t) + 1"))
    with pytest.raises(SciltlError, match="weights must be >= 0"):
        compile_text(SONAR.replace("init weights t + 1", "init weights t - 2"))


def test_the_python_controller_reads_did_too():
    """sciltl.controller plans with did(...): it senses first (solve's only optimal first
    action); sampling at once, with P(good) = 0.5, makes the until fail there: violated."""
    import sciltl
    ctl = sciltl.controller(compile_text(ROCK), sims=200, depth=4)
    assert ctl.model.actions[ctl.act()] == "sense"
    assert ctl.observe("sample", "none") == "violated"
