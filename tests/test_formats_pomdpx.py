"""POMDPX: Tiger and a factored rover (a fully observable and a hidden variable) read from the
XML tables (TBL, and the rover again as decision diagrams, DD) give exactly the arrays of the
same models written as ``.POMDP`` and YAML; the variables are nameable in predicates;
current-step parents; observations as the product of their factors, stored by their non-zeros;
rows rounded to 6 digits rescaled and noted, exact ones kept bit for bit; the refusals
(entities, sizes, counted before anything is made) and located errors."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sciltl.cli import main
from sciltl.compiler.check.checker import check_file
from sciltl.core.limits import MAX_STATES
from sciltl.errors import SciltlError
from sciltl.formats import load_model
from sciltl.formats.pomdpx import parse_pomdpx
from sciltl.testing.dense import dense_O

from conftest import ROOT
from test_formats_cassandra import assert_same_arrays

DATA = ROOT / "tests" / "data"


def test_tiger_equals_its_pomdp_file():
    m = load_model(DATA / "tiger.pomdpx")
    ref = load_model(DATA / "tiger_px.POMDP")
    # A .POMDP file has one variable, `state`; the POMDPX one names it.
    assert_same_arrays(m, dataclasses.replace(ref, var_names=("tiger",)))
    assert m.var_names == ("tiger",) and m.meta["discount"] == 0.95 and m.name == "tiger"


def test_factored_rover_equals_its_yaml_file():
    m = load_model(DATA / "rover.pomdpx")
    assert_same_arrays(m, load_model(DATA / "rover_px.yaml"))
    assert m.var_names == ("rover", "rock") and m.domains == ((0, 1, 2), ("good", "bad"))


def test_rover_variables_are_nameable_and_solved(tmp_path, capsys):
    # From cell 1, one check is right with 0.75 only (not > 0.85); going west to the rock and
    # checking there is right with 0.9 whatever it shows: V*_1 = 0, V*_2 = 1.
    spec = tmp_path / "rover.sciltl"
    spec.write_text(f'model "{DATA / "rover.pomdpx"}";\n'
                    'pred sure := P(rock == good) > 0.85 or P(rock == bad) > 0.85;\n'
                    'pred home := P(rover == 1) >= 1;\n'
                    'spec know := F sure;\n')
    prog = check_file(spec)
    assert prog.preds["home"].n_atoms == 1
    for h, want in ((1, 0.0), (2, 1.0)):
        assert main(["solve", str(spec), "--horizon", str(h)]) == 0
        assert f"value: {want:g}\n" in capsys.readouterr().out


def _px(variables: str, init: str, trans: str, obs: str = "") -> str:
    return (f"<pomdpx><Variable>{variables}<ActionVar vname='a'><ValueEnum>go</ValueEnum>"
            f"</ActionVar></Variable><InitialStateBelief>{init}</InitialStateBelief>"
            f"<StateTransitionFunction>{trans}</StateTransitionFunction>"
            f"<ObsFunction>{obs}</ObsFunction></pomdpx>")


def _cp(var: str, parents: str, *entries: tuple[str, str]) -> str:
    es = "".join(f"<Entry><Instance>{i}</Instance><ProbTable>{p}</ProbTable></Entry>"
                 for i, p in entries)
    return (f"<CondProb><Var>{var}</Var><Parent>{parents}</Parent>"
            f"<Parameter type='TBL'>{es}</Parameter></CondProb>")


def _dd(dag: str, templates: str = "") -> str:
    return (f"<CondProb><Var>x1</Var><Parent>x0</Parent><Parameter type='DD'><DAG>{dag}</DAG>"
            f"{templates}</Parameter></CondProb>")


TWO = ("<StateVar vnamePrev='x0' vnameCurr='x1'><NumValues>2</NumValues></StateVar>"
       "<StateVar vnamePrev='y0' vnameCurr='y1'><NumValues>2</NumValues></StateVar>")
INIT = _cp("x0", "null", ("-", "1 0")) + _cp("y0", "null", ("-", "1 0"))


def test_decision_diagrams_equal_the_tables():
    assert_same_arrays(load_model(DATA / "rover_dd.pomdpx"), load_model(DATA / "rover.pomdpx"))


def test_a_current_step_parent():
    # x' flips with 0.5; y' copies x' (a parent of the same step): the successors of (0, 0)
    # are (0, 0) and (1, 1), each 0.5, and never (0, 1) or (1, 0).
    text = _px(TWO, INIT, _cp("y1", "x1", ("- -", "identity"))
               + _cp("x1", "x0", ("* -", "uniform")))
    m = parse_pomdpx(text)
    assert m.var_names == ("x", "y") and m.observations == ("none",)
    ptr = m.T_indptr[0]
    for s in range(4):
        assert m.T_indices[0][ptr[s]:ptr[s + 1]].tolist() == [0, 3]
        assert m.T_probs[0][ptr[s]:ptr[s + 1]].tolist() == [0.5, 0.5]
    assert m.init.tolist() == [1.0, 0.0, 0.0, 0.0]


def _error(text: str) -> tuple[str, int, int]:
    with pytest.raises(SciltlError) as e:
        parse_pomdpx(text, "m.pomdpx")
    d = e.value.diagnostics[0]
    assert d.span is not None and d.span.file == "m.pomdpx"
    return d.message, d.span.line, d.span.col


def test_the_declared_encoding_is_used(tmp_path):
    f = tmp_path / "t.pomdpx"
    text = (DATA / "tiger.pomdpx").read_text().replace("The tiger problem", "Le tigre \u00e9")
    f.write_bytes(text.encode("iso-8859-1"))     # as tiger.pomdpx declares
    assert_same_arrays(load_model(f), load_model(DATA / "tiger.pomdpx"))


def test_entities_are_refused():
    laughs = ('<?xml version="1.0"?>\n<!DOCTYPE lolz [\n <!ENTITY lol "lol">\n'
              ' <!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">\n]>\n'
              '<pomdpx>&lol2;</pomdpx>\n')
    msg, line, _ = _error(laughs)
    assert "document type declaration" in msg and line == 2


@pytest.mark.parametrize("trans, words", [
    (_cp("x1", "x0", ("- -", "identity"), ("s0 s2", "1")), "'s2' is not a value of x1"),
    (_cp("x1", "x0", ("- -", "1 0 0")), "expected 4 numbers for the 2 '-' positions, found 3"),
    (_cp("x1", "x0", ("- -", "1 0 0 0.5")), "sums to 0.5, not 1 when x0=s1"),
    (_cp("x1", "x0", ("- -", "identity"), ("s1 -", "1.5 -0.5")),
     "the table of x1 in <StateTransitionFunction> has a negative probability when x0=s1"),
    (_cp("x1", "x0", ("-", "1 0")), "the instance names 1 values"),
    (_cp("x1", "x0 z", ("- -", "identity")), "unknown variable 'z'"),
    (_dd("<Node var='x0'><Edge val='*'><SubDAG type='template' idref='t'/></Edge></Node>",
         "<SubDAGTemplate id='t'><SubDAG type='template' idref='t'/></SubDAGTemplate>"),
     "the template 't' uses itself"),
    (_dd("<SubDAG type='bell' var='x1'/>"), "unknown <SubDAG> type 'bell'"),
    (_dd("<Node var='y1'><Edge val='s0'><Terminal>1</Terminal></Edge></Node>"),
     "the diagram tests 'y1', which is not among the table's variables (x0 x1)"),
    (_dd("<Node var='x0'><Edge val='s0'><SubDAG type='persistent' var='x1'/></Edge></Node>"),
     "sums to 0, not 1 when x0=s1"),
])
def test_bad_tables_are_located(trans, words):
    one = "<StateVar vnamePrev='x0' vnameCurr='x1'><NumValues>2</NumValues></StateVar>"
    msg, line, col = _error(_px(one, _cp("x0", "null", ("-", "uniform")), trans))
    assert words in msg and line == 1 and col > 1


def test_missing_table_and_bad_xml():
    msg, _, _ = _error(_px(TWO, INIT, _cp("x1", "x0", ("- -", "identity"))))
    assert "gives no table for y1" in msg
    msg, line, _ = _error("<pomdpx>\n  <Variable>\n</pomdpx>\n")
    assert msg.startswith("not well-formed XML: mismatched tag") and line == 3


def test_sizes_are_checked_before_allocating():
    big = (f"<StateVar vnamePrev='x0' vnameCurr='x1'><NumValues>{MAX_STATES}"
           "</NumValues></StateVar><StateVar vnamePrev='y0' vnameCurr='y1'><NumValues>4"
           "</NumValues></StateVar>")
    msg, _, _ = _error(_px(big, "", ""))
    assert "more than the limit" in msg and "MAX_STATES" in msg
    # A table the file spells out densely: 5,000 x 5,000 entries.
    wide = ("<StateVar vnamePrev='x0' vnameCurr='x1'><NumValues>5000</NumValues></StateVar>")
    msg, _, _ = _error(_px(wide, _cp("x0", "null", ("-", "uniform")),
                           _cp("x1", "x0", ("- -", "identity"))))
    assert "the table of x1 given x0 has 25,000,000 entries, more than the limit" in msg
    assert "MAX_TABLE_ENTRIES" in msg
    # 2^20 states, each reaching 1,024 successors: refused while the rows grow, not after.
    grid = ("<StateVar vnamePrev='x0' vnameCurr='x1'><NumValues>1024</NumValues></StateVar>"
            "<StateVar vnamePrev='y0' vnameCurr='y1'><NumValues>1024</NumValues></StateVar>")
    init = _cp("x0", "null", ("-", "uniform")) + _cp("y0", "null", ("-", "uniform"))
    trans = _cp("x1", "x0", ("* -", "uniform")) + _cp("y1", "y0", ("- -", "identity"))
    msg, _, _ = _error(_px(grid, init, trans))
    assert ("expanding the transitions of x1 (action go): the transition table would hold "
            "1,073,741,824 non-zero entries, more than the limit") in msg
    # The same states with deterministic moves, but 64 equally likely readings in each: the
    # observation table's 2^26 entries are counted and refused before any is made.
    obs = ("<ObsVar vname='o'><NumValues>64</NumValues></ObsVar>")
    trans = _cp("x1", "x0", ("- -", "identity")) + _cp("y1", "y0", ("- -", "identity"))
    text = _px(grid + obs, init, trans, _cp("o", "null", ("-", "uniform")))
    msg, _, _ = _error(text)
    assert ("the observation table would hold 67,108,864 non-zero entries, more than the "
            "limit of 33,554,432 (MAX_NONZEROS)") in msg


def test_model_option(tmp_path, capsys):
    spec = tmp_path / "s.sciltl"
    # Values such as tiger-left are not identifiers: predicates reach them through b[s].
    spec.write_text("pred unsure := all s: b[s] <= 0.9;\nspec s := F !unsure;\n")
    assert main(["check", str(spec), "--model", str(DATA / "tiger.pomdpx")]) == 0
    capsys.readouterr()


def _px2(variables: str, init: str, trans: str, obs: str) -> str:
    """As ``_px``, with two actions."""
    return (f"<pomdpx><Variable>{variables}<ActionVar vname='a'><ValueEnum>go stay</ValueEnum>"
            f"</ActionVar></Variable><InitialStateBelief>{init}</InitialStateBelief>"
            f"<StateTransitionFunction>{trans}</StateTransitionFunction>"
            f"<ObsFunction>{obs}</ObsFunction></pomdpx>")


def test_observations_are_the_product_of_their_factors():
    # x (fully observable, 2 values), y (3, hidden); o reads y, p depends on the action and x.
    # The joint O(a, s', (o, p, x)) is the product of the rows, zeros left out, the first
    # factor slowest and the fully observable variable fastest.
    variables = ("<StateVar vnamePrev='x0' vnameCurr='x1' fullyObs='true'><NumValues>2"
                 "</NumValues></StateVar><StateVar vnamePrev='y0' vnameCurr='y1'><NumValues>3"
                 "</NumValues></StateVar><ObsVar vname='o'><ValueEnum>lo hi</ValueEnum></ObsVar>"
                 "<ObsVar vname='p'><NumValues>3</NumValues></ObsVar>")
    init = _cp("x0", "null", ("-", "uniform")) + _cp("y0", "null", ("-", "0.5 0.25 0.25"))
    trans = (_cp("x1", "a x0", ("go - -", "0.5 0.5 0.5 0.5"), ("stay - -", "identity"))
             + _cp("y1", "y0", ("- -", "identity")))
    o_t = np.array([[1.0, 0.0], [0.2, 0.8], [0.0, 1.0]])                  # P(o | y')
    p_t = np.array([[[0.7, 0.3, 0.0], [0.0, 0.0, 1.0]],                   # P(p | a, x')
                    [[1 / 3, 1 / 3, 1 / 3], [0.0, 0.6, 0.4]]])
    obs = (_cp("o", "y1", ("- -", " ".join(map(repr, o_t.ravel().tolist()))))
           + _cp("p", "a x1", ("- - -", " ".join(map(repr, p_t.ravel().tolist())))))
    m = parse_pomdpx(_px2(variables, init, trans, obs))
    assert m.n_obs == 12 and m.observations[:3] == ("o=lo,p=o0,x=0", "o=lo,p=o0,x=1",
                                                    "o=lo,p=o1,x=0")
    want = np.zeros((2, 6, 12))
    for a in range(2):
        for s, (x, y) in enumerate(m.values.tolist()):
            for o in range(2):
                for q in range(3):
                    want[a, s, (o * 3 + q) * 2 + x] = 1.0 * o_t[y, o] * p_t[a, x, q]
    assert np.array_equal(dense_O(m), want)
    assert m.obs_nnz == int((want > 0).sum())          # the zeros are not stored


def test_observations_never_dense():
    # 65,536 states x 65,536 observations would be 2^32 cells per action; each state has one.
    variables = ("<StateVar vnamePrev='x0' vnameCurr='x1' fullyObs='true'><NumValues>256"
                 "</NumValues></StateVar><StateVar vnamePrev='y0' vnameCurr='y1'><NumValues>256"
                 "</NumValues></StateVar><ObsVar vname='o'><NumValues>256</NumValues></ObsVar>")
    init = _cp("x0", "null", ("-", "uniform")) + _cp("y0", "null", ("-", "uniform"))
    trans = _cp("x1", "x0", ("- -", "identity")) + _cp("y1", "y0", ("- -", "identity"))
    m = parse_pomdpx(_px(variables, init, trans, _cp("o", "y1", ("- -", "identity"))))
    assert (m.n_states, m.n_obs, m.obs_nnz) == (65536, 65536, 65536)
    s = int(np.ravel_multi_index((3, 200), (256, 256)))
    assert [x.tolist() for x in m.obs_row(0, s)] == [[200 * 256 + 3], [1.0]]


THREE = "<StateVar vnamePrev='x0' vnameCurr='x1'><NumValues>3</NumValues></StateVar>"
THIRDS = "0.333333 0.333333 0.333333"        # a row as 6 digits write it: it sums to 0.999999


def test_rows_rounded_to_six_digits_are_rescaled_and_noted():
    init = _cp("x0", "null", ("-", "1 0 0"))
    trans = _cp("x1", "x0", ("- -", "identity"), ("s0 -", THIRDS))
    m = parse_pomdpx(_px(THREE, init, trans))
    third = 0.333333 / (0.333333 + 0.333333 + 0.333333)      # each divided by the row's sum
    assert m.T_probs[0][:3].tolist() == [third] * 3
    assert m.T_probs[0][3:].tolist() == [1.0, 1.0]
    assert m.meta["notes"] == ["1 row of the table of x1 in <StateTransitionFunction> summed "
                               "to within 1e-06 of 1 (rounded numbers in the file) and was "
                               "rescaled to sum to 1"]
    # An observation row: 1/6 as 0.166667 six times sums to 1.000002.
    obs = "<ObsVar vname='o'><NumValues>6</NumValues></ObsVar>"
    m = parse_pomdpx(_px(THREE + obs, init, _cp("x1", "x0", ("- -", "identity")),
                         _cp("o", "null", ("-", " ".join(["0.166667"] * 6)))))
    sixth = 0.166667 / np.full(6, 0.166667).sum()
    assert [x.tolist() for x in m.obs_row(0, 0)] == [list(range(6)), [sixth] * 6]
    assert len(m.meta["notes"]) == 1 and "table of o in <ObsFunction>" in m.meta["notes"][0]


def test_rows_within_the_tolerance_keep_their_bits():
    # 0.1 + 0.2 + 0.7 is not exactly 1 in floats, but within ROW_TOL: kept as written.
    m = parse_pomdpx(_px(THREE, _cp("x0", "null", ("-", "0.1 0.2 0.7")),
                         _cp("x1", "x0", ("- -", "identity"), ("s0 -", "0.1 0.2 0.7"))))
    assert m.init.tolist() == [0.1, 0.2, 0.7] and m.T_probs[0][:3].tolist() == [0.1, 0.2, 0.7]
    assert m.meta["notes"] == []


def test_rows_beyond_the_rounding_are_located():
    # 0.33333 three times is 1e-5 short: more than 3 numbers rounded to 6 digits can be.
    trans = _cp("x1", "x0", ("- -", "identity"), ("s1 -", "0.33333 0.33333 0.33333"))
    text = _px(THREE, _cp("x0", "null", ("-", "uniform")), trans)
    msg, line, col = _error(text)
    assert msg == ("the distribution of x1 in <StateTransitionFunction> sums to 0.99999, not 1 "
                   "when x0=s1 (off by 1e-05: more than rounding its 3 non-zero numbers to 6 "
                   "digits explains, 1.5e-06)")
    # At the entry that wrote the row (the second of the table), not at the table.
    first = text.index("<Entry>", text.index("<StateTransitionFunction>"))
    assert (line, col) == (1, text.index("<Entry>", first + 1) + 1)
