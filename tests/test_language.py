"""The language front: examples, the drone model against a hand-built reference, precedence."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from sciltl.compiler.automata import mona
from sciltl.compiler.frontend import compile_text
from sciltl.compiler.syntax import ast as A
from sciltl.compiler.check.checker import check_file, check_text
from sciltl.core.ltl import to_text
from sciltl.compiler.syntax.parser import parse, parse_expr
from sciltl.compiler.check.predicates import ExtAtom, LinAtom
from sciltl.cli import main
from sciltl.testing.dense import dense_O

from conftest import EXAMPLES

EXAMPLE_FILES = sorted(EXAMPLES.glob("*.sciltl"))


def test_there_are_enough_examples():
    assert len(EXAMPLE_FILES) >= 5


@pytest.mark.parametrize("path", EXAMPLE_FILES, ids=lambda p: p.name)
def test_every_example_checks_clean(path, capsys):
    from tests.conftest import example_model

    model = example_model(path)
    assert main(["check", str(path), *(["--model", model] if model else [])]) == 0
    out = capsys.readouterr().out
    assert f"{path}: ok" in out


def test_drone_summary(capsys):
    assert main(["check", str(EXAMPLES / "drone.sciltl"), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["model"]["states"] == 256
    assert len(d["model"]["actions"]) == 5
    assert len(d["model"]["observations"]) == 5
    preds = {p["name"]: p for p in d["predicates"]}
    assert preds["located"]["atoms"] == 256
    assert preds["landed"]["atoms"] == 1
    (mission,) = d["specs"]
    assert mission["name"] == "mission" and mission["cosafe"]
    assert [p["name"] for p in mission["propositions"]] == ["located", "landed"]
    assert mission["nnf"] == "F located & F landed & !landed U located"


def test_drone_text_summary(capsys):
    assert main(["check", str(EXAMPLES / "drone.sciltl")]) == 0
    out = capsys.readouterr().out
    assert "model drone: 256 states, 5 actions, 5 observations" in out
    assert "located    256 atoms" in out
    assert "mission: co-safe" in out and "2 propositions: located, landed" in out


# ---- the drone model against a reference written with plain loops ---------------------------

def _reference_drone(N: int, stay: bool, diag: bool):
    """T[a][s] = {s': p}, O[s'] = {o: p}, init — built cell by cell from SEMANTICS §9."""
    cells = [(x, y) for x in range(N) for y in range(N)]
    idx = {(dx, dy, tx, ty): ((dx * N + dy) * N + tx) * N + ty
           for dx, dy in cells for tx, ty in cells}
    moves = {"N": (0, 1), "S": (0, -1), "E": (1, 0), "W": (-1, 0), "X": (0, 0)}
    T = {}
    for a, (mx, my) in moves.items():
        T[a] = {}
        for (dx, dy, tx, ty), s in idx.items():
            ndx, ndy = min(max(dx + mx, 0), N - 1), min(max(dy + my, 0), N - 1)
            cand = [(tx, ty)] if stay else []
            cand += [(tx + ux, ty + uy) for ux, uy in ((0, 1), (0, -1), (1, 0), (-1, 0))]
            cand = [(x, y) for x, y in cand if 0 <= x < N and 0 <= y < N]
            T[a][s] = {idx[(ndx, ndy, x, y)]: 1 / len(cand) for x, y in cand}
    O = {}
    for (dx, dy, tx, ty), s in idx.items():
        ex, ey = tx - dx, ty - dy
        inview = abs(ex) + abs(ey) <= 1 or (diag and abs(ex) == 1 and abs(ey) == 1)
        if not inview:
            O[s] = {"None": 1.0}
            continue
        quads = [q for q, ok in (("SW", ex <= 0 and ey <= 0), ("NW", ex <= 0 and ey >= 0),
                                 ("NE", ex >= 0 and ey >= 0), ("SE", ex >= 0 and ey <= 0)) if ok]
        O[s] = {q: 1 / len(quads) for q in quads}
    corner = {(0, 0), (0, N - 1), (N - 1, 0), (N - 1, N - 1)}
    start = [idx[(0, 0, tx, ty)] for tx, ty in cells if (tx, ty) not in corner]
    init = {s: 1 / len(start) for s in start}
    return T, O, init


@pytest.mark.parametrize("N,stay,diag", [(4, False, True), (4, True, False), (3, True, True)])
def test_drone_model_matches_reference(N, stay, diag):
    prog = check_file(EXAMPLES / "drone.sciltl",
                      {"N": str(N), "STAY": str(stay).lower(), "DIAG": str(diag).lower()})
    m = prog.model
    T, O, init = _reference_drone(N, stay, diag)
    m_O = dense_O(m)
    assert m.n_states == N ** 4
    assert np.allclose(m.init, [init.get(s, 0.0) for s in range(m.n_states)])
    for ai, a in enumerate(m.actions):
        for s in range(m.n_states):
            lo, hi = m.T_indptr[ai, s], m.T_indptr[ai, s + 1]
            got = dict(zip(m.T_indices[ai][lo:hi].tolist(), m.T_probs[ai][lo:hi].tolist()))
            assert got.keys() == T[a][s].keys(), (a, m.state_name(s))
            assert all(abs(got[k] - T[a][s][k]) < 1e-12 for k in got)
        for s in range(m.n_states):
            want = [O[s].get(o, 0.0) for o in m.observations]
            assert np.allclose(m_O[ai, s], want), (a, m.state_name(s))


def test_drone_state_order_and_names():
    m = check_file(EXAMPLES / "drone.sciltl").model
    assert m.var_names == ("dx", "dy", "tx", "ty")
    assert m.state_name(((1 * 4 + 2) * 4 + 3) * 4 + 0) == "(dx=1, dy=2, tx=3, ty=0)"


def test_drone_predicates_lowered():
    prog = check_file(EXAMPLES / "drone.sciltl")
    located = prog.preds["located"].tree
    assert isinstance(located, ExtAtom) and located.kind == "max" and located.op == ">"
    assert located.c == 0.9 and len(located.idx) == 256
    landed = prog.preds["landed"].tree
    assert isinstance(landed, LinAtom) and landed.op == ">=" and landed.c == 1.0
    # P(dx == 3 and dy == 3): the 16 states with the drone in the corner, coefficient 1.
    assert len(landed.idx) == 16 and set(landed.coef) == {1.0}
    assert all(prog.model.state_name(s).startswith("(dx=3, dy=3") for s in landed.idx)


def test_tiger_tables():
    m = check_file(EXAMPLES / "tiger.sciltl").model
    assert m.domains == (("tiger_left", "tiger_right", "escaped", "eaten"),)
    listen = m.actions.index("listen")
    m_O = dense_O(m)
    assert np.allclose(m_O[listen, 0], [0.85, 0.15])
    assert np.allclose(m_O[listen, 1], [0.15, 0.85])
    opl = m.actions.index("open_left")
    lo, hi = m.T_indptr[opl, 0], m.T_indptr[opl, 1]
    assert m.T_indices[opl][lo:hi].tolist() == [3] and m.T_probs[opl][lo:hi].tolist() == [1.0]
    assert np.allclose(m.init, [0.5, 0.5, 0, 0])


def test_requires_marks_unavailable_actions():
    m = check_file(EXAMPLES / "rover.sciltl").model
    sense = m.actions.index("sense")
    batt = m.var_names.index("battery")
    flat = m.values[:, batt] == 0
    assert m.available is not None
    assert not m.available[sense, flat].any() and m.available[sense, ~flat].all()
    assert (m.T_indptr[sense, 1:] - m.T_indptr[sense, :-1])[flat].sum() == 0


def test_weighted_observations_depend_on_action():
    m = check_file(EXAMPLES / "rover.sciltl").model
    sense, left = m.actions.index("sense"), m.actions.index("left")
    s = next(i for i in range(m.n_states) if m.state_name(i) == "(pos=0, rock=good, battery=2)")
    m_O = dense_O(m)
    assert np.allclose(m_O[sense, s], [0.6, 0.4, 0.0])
    assert np.allclose(m_O[left, s], [0.0, 0.0, 1.0])


def test_set_overrides_constants():
    prog = check_file(EXAMPLES / "drone.sciltl", {"N": "3"})
    assert prog.model.n_states == 81 and prog.preds["located"].n_atoms == 81


def test_quantifier_over_values_expands():
    prog = check_file(EXAMPLES / "patrol.sciltl")
    assert prog.preds["found"].n_atoms == 6
    lost = prog.preds["lost"].tree
    assert isinstance(lost, ExtAtom) and lost.kind == "max" and lost.op == "<"


# ---- precedence ---------------------------------------------------------------------------

def _shape(e: A.Node) -> str:
    if isinstance(e, A.Name):
        return e.id
    if isinstance(e, A.Unary):
        return f"{e.op}({_shape(e.arg)})"
    if isinstance(e, A.Binary):
        return f"({_shape(e.left)} {e.op} {_shape(e.right)})"
    if isinstance(e, A.Compare):
        return "(" + f" {e.ops[0]} ".join(_shape(x) for x in e.operands) + ")"
    if isinstance(e, A.Num):
        return e.text
    return type(e).__name__


@pytest.mark.parametrize("text,shape", [
    ("a -> b -> c", "(a -> (b -> c))"),
    ("a | b & c", "(a | (b & c))"),
    ("a & b | c", "((a & b) | c)"),
    ("a U b U c", "(a U (b U c))"),
    ("a U b & c", "((a U b) & c)"),
    ("!a U b", "(!(a) U b)"),
    ("F a & F b", "(F(a) & F(b))"),
    ("X a U b", "(X(a) U b)"),
    ("a -> b <-> c", "((a -> b) <-> c)"),
    ("not x == 1", "!((x == 1))"),
    ("a or b and c", "(a | (b & c))"),
    ("a - b - c", "((a - b) - c)"),
    ("a + b * c", "(a + (b * c))"),
    ("F G a", "F(G(a))"),
])
def test_precedence(text, shape):
    assert _shape(parse_expr(text)) == shape


def test_iff_is_not_associative():
    from sciltl.errors import SciltlError
    with pytest.raises(SciltlError, match="syntax error"):
        parse_expr("a <-> b <-> c")


def test_chained_comparison():
    e = parse_expr("0 <= x < N")
    assert isinstance(e, A.Compare) and e.ops == ("<=", "<")


def test_actions_may_be_named_like_temporal_operators():
    prog = check_file(EXAMPLES / "drone.sciltl")
    assert prog.model.actions == ("N", "S", "E", "W", "X")


def test_comments_are_ignored():
    p = parse("// one\nconst a = 1; /* two\n lines */ const b = 2; // three")
    assert [d.name for d in p.decls] == ["a", "b"]


def test_inline_atoms_share_a_proposition_with_named_predicates():
    src = (EXAMPLES / "drone.sciltl").read_text()
    src += "\nspec again := F (any s: b[s] > 0.9) & !F !located;\n"
    from sciltl.errors import SciltlError
    with pytest.raises(SciltlError):   # !F !located is G located: not co-safe
        check_text(src, "drone2.sciltl")
    src2 = (EXAMPLES / "drone.sciltl").read_text() + \
        "\nspec again := F (any s: b[s] > 0.9) & (!located U landed);\n"
    from sciltl.compiler.abstraction import abstract
    prog = check_text(src2, "drone2.sciltl")
    ab = abstract(prog.specs["again"].nnf)
    assert len(ab.props) == 2, ab.props


def test_negated_predicate_shares_its_proposition():
    from sciltl.compiler.abstraction import abstract
    prog = check_file(EXAMPLES / "drone.sciltl")
    ab = abstract(prog.specs["mission"].nnf)
    assert ab.props == ("located", "landed")
    assert to_text(ab.formula) == "F located & F landed & !landed U located"


NAMED = """pomdp m {
  var x : 0..3 = 0;
  action up { x' = min(x + 1, 3); }
  action down { x' = max(x - 1, 0); }
  observations none;
  observe { otherwise => none; }
}
pred foundA := P(x == 3) >= 1;
pred Safe_1 := P(x == 0) < 0.5;
pred p1 := P(x == 2) > 0.5;
spec s := F foundA;
spec t := F (foundA & Safe_1) & F p1 & !foundA U Safe_1;
"""


@pytest.mark.parametrize("backend", ["native", "mona"])
def test_named_predicates_keep_their_spelling(backend, tmp_path, capsys):
    """A proposition that is one named predicate is called by its name, in the DFA, the legend,
    `check` and `dfa --dot`; the anonymous ones get p1, p2, ... around the names the spec uses."""
    if backend == "mona" and mona.mona_path() is None:
        pytest.skip("`mona` is not on PATH")
    c = compile_text(NAMED, spec="s", backend=backend)
    assert c.dfa.props == ("foundA",) and c.legend() == {"foundA": "P(x == 3) >= 1"}
    assert c.accepts([set(), {"foundA"}]) and not c.accepts([set(), set()])
    t = compile_text(NAMED, spec="t", backend=backend)
    # The user's p1 keeps its name; the anonymous conjunction is the first free pN.
    assert t.dfa.props == ("p2", "p1", "foundA", "Safe_1")
    assert t.legend()["p2"] == "foundA & Safe_1" and t.legend()["p1"] == "P(x == 2) > 0.5"
    f = tmp_path / "named.sciltl"
    f.write_text(NAMED)
    assert main(["check", str(f)]) == 0
    out = capsys.readouterr().out
    assert "1 proposition: foundA\n" in out and "4 propositions: p2, p1, foundA, Safe_1" in out
    assert main(["dfa", str(f), "--spec", "s", "--dot", "--backend", backend]) == 0
    dot = capsys.readouterr().out
    assert 'label="foundA"' in dot and "p1" not in dot


# ---- the command line ---------------------------------------------------------------------

def test_cli_version_and_help():
    r = subprocess.run([sys.executable, "-m", "sciltl.cli", "--version"], capture_output=True,
                       text=True)
    assert r.returncode == 0 and r.stdout.startswith("sciltlc ")
    r = subprocess.run([sys.executable, "-m", "sciltl.cli", "--help"], capture_output=True,
                       text=True)
    assert r.returncode == 0 and "check" in r.stdout and "dfa" in r.stdout


def test_cli_usage_errors_exit_2():
    r = subprocess.run([sys.executable, "-m", "sciltl.cli", "check"], capture_output=True,
                       text=True)
    assert r.returncode == 2
    r = subprocess.run([sys.executable, "-m", "sciltl.cli", "check", str(EXAMPLES / "drone.sciltl"),
                        "--set", "N"], capture_output=True, text=True)
    assert r.returncode == 2 and "NAME=VALUE" in r.stderr
    r = subprocess.run([sys.executable, "-m", "sciltl.cli"], capture_output=True, text=True)
    assert r.returncode == 2


def test_cli_g_spec_points_at_g(tmp_path):
    f = tmp_path / "g.sciltl"
    src = (EXAMPLES / "drone.sciltl").read_text().replace(
        "spec mission := F located & F landed & (!landed U located);",
        "spec mission := F located & G !landed;")
    f.write_text(src)
    r = subprocess.run([sys.executable, "-m", "sciltl.cli", "check", str(f)], capture_output=True,
                       text=True)
    assert r.returncode == 1
    assert "Traceback" not in r.stderr
    lines = r.stderr.splitlines()
    line_no = next(i for i, ln in enumerate(src.splitlines(), 1) if ln.startswith("spec mission"))
    col = src.splitlines()[line_no - 1].index("G !landed") + 1
    assert lines[0].startswith(f"{f}:{line_no}:{col}: error: spec `mission`: G (always) is not "
                               f"co-safe")
    assert lines[1].strip() == "spec mission := F located & G !landed;"
    assert lines[2].index("^") == lines[1].index("G !landed")


def test_reachable_models_skip_the_unreachable_product(tmp_path):
    src = """pomdp walker reachable {
  var x : 0..1000000 = 0;
  var y : 0..1000000 = 0;
  var lamp : {off, on} = off;
  action step { x' = min(x + 1, 5); }
  action toggle { lamp' ~ {0.5: on, 0.5: off}; }
  observations dark, light;
  observe { when lamp == on => light; otherwise => dark; }
}
pred far := P(x == 5) >= 1;
spec s := F far;
"""
    prog = check_text(src, "walker.sciltl")
    m = prog.model
    assert m.n_states == 12 and m.meta["product_states"] == 1000001 * 1000001 * 2
    names = sorted(m.state_name(s) for s in range(m.n_states))
    assert names[0] == "(x=0, y=0, lamp=off)"
    assert prog.preds["far"].n_atoms == 1 and len(prog.preds["far"].tree.idx) == 2
    step = m.actions.index("step")
    for s in range(m.n_states):
        lo, hi = m.T_indptr[step, s], m.T_indptr[step, s + 1]
        (t,) = m.T_indices[step][lo:hi]
        x = m.domains[0][m.values[s, 0]]
        assert m.domains[0][m.values[t, 0]] == min(x + 1, 5)
    with pytest.raises(Exception, match="more than the limit"):
        check_text(src.replace(" reachable", ""), "walker.sciltl")


def test_reachable_drone_equals_the_full_drone():
    full = check_file(EXAMPLES / "drone.sciltl").model
    src = (EXAMPLES / "drone.sciltl").read_text().replace("pomdp drone {",
                                                          "pomdp drone reachable {")
    reach = check_text(src, "drone_r.sciltl").model
    assert reach.n_states == full.n_states == 256
    assert np.array_equal(reach.values, full.values) and np.allclose(dense_O(reach), dense_O(full))
    for a in range(full.n_actions):
        assert np.array_equal(reach.T_indices[a], full.T_indices[a])
