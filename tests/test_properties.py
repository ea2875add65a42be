"""Laws checked on random inputs: printer/parser round trip, NNF equivalence, parser robustness."""
from __future__ import annotations


from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sciltl.compiler.syntax import ast as A
from sciltl.core import ltl
from sciltl.compiler.passes.cosafe import cosafe_violations
from sciltl.errors import SciltlError
from sciltl.compiler.passes.nnf import is_nnf, to_nnf
from sciltl.compiler.syntax.parser import parse
from sciltl.compiler.syntax.printer import print_program
from sciltl.testing.semantics import eval_lasso

from conftest import EXAMPLES, examples

# ---- random syntax trees --------------------------------------------------------------------

NAMES = st.sampled_from(["a", "bb", "x1", "tx", "foo", "N2", "val", "step", "s_0"])
ACTION_NAMES = st.sampled_from(["N", "X", "W", "go", "listen", "F"])
NUMS = st.one_of(st.integers(0, 99).map(str), st.sampled_from(["0.5", "1.25", "2e3", "1e-3", ".5"]))


def exprs(max_leaves: int = 12):
    leaves = st.one_of(
        NUMS.map(A.Num), st.booleans().map(A.Bool), NAMES.map(A.Name), NAMES.map(A.Primed))

    def extend(children):
        bins = st.sampled_from(["+", "-", "*", "/", "%", "&", "|", "->", "<->", "U", "R",
                                "W"])
        return st.one_of(
            st.builds(A.Binary, bins, children, children),
            st.builds(A.Unary, st.sampled_from(["-", "!", "X", "F", "G"]), children),
            st.builds(A.Bounded, children, children),
            st.builds(lambda ops, xs: A.Compare(tuple(ops[:len(xs) - 1]), tuple(xs)),
                      st.lists(st.sampled_from(["==", "!=", "<", "<=", ">", ">="]), min_size=3,
                               max_size=3),
                      st.lists(children, min_size=2, max_size=3)),
            st.builds(lambda xs: A.Tuple(tuple(xs)), st.lists(children, min_size=2, max_size=3)),
            st.builds(lambda f, xs: A.Call(f, tuple(xs)), NAMES,
                      st.lists(children, max_size=3)),
            st.builds(A.IfExpr, children, children, children),
            st.builds(A.BeliefOf, children), st.builds(A.ProbOf, children),
            st.builds(A.ExpectOf, children),
            st.builds(A.Quant, st.sampled_from(["any", "all"]), NAMES,
                      st.one_of(st.none(), st.builds(A.RangeDomain, children, children),
                                st.builds(lambda xs: A.ListDomain(tuple(xs)),
                                          st.lists(children, min_size=1, max_size=3))),
                      st.one_of(st.none(), children), children),
        )

    return st.recursive(leaves, extend, max_leaves=max_leaves)


E = exprs()
SMALL = exprs(4)


def choices():
    uniform = st.builds(lambda items, w: A.UniformChoice(tuple(items), w),
                        st.lists(st.tuples(SMALL, st.one_of(st.none(), SMALL)), min_size=1,
                                 max_size=3), st.one_of(st.none(), SMALL))
    weighted = st.builds(lambda es: A.WeightedChoice(tuple(es)),
                         st.lists(st.tuples(SMALL, SMALL), min_size=1, max_size=3))
    return uniform, weighted


UNIFORM, WEIGHTED = choices()
TARGETS = st.one_of(NAMES.map(lambda n: (n,)),
                    st.lists(NAMES, min_size=2, max_size=3).map(tuple))
ASSIGN = st.one_of(st.builds(lambda t, e: A.Assign(t, e, False), TARGETS, SMALL),
                   st.builds(lambda t, c: A.Assign(t, c, True), TARGETS,
                             st.one_of(UNIFORM, WEIGHTED)))
TABLE = st.one_of(
    st.builds(lambda w, k: A.Table(w, k), st.sampled_from("TO"),
              st.sampled_from(["identity", "uniform"])),
    st.builds(lambda w, rows: A.Table(w, "matrix", tuple(tuple(r) for r in rows)),
              st.sampled_from("TO"),
              st.lists(st.lists(SMALL, min_size=1, max_size=3), min_size=1, max_size=3)))
STMT = st.one_of(ASSIGN, TABLE)
DOMAIN = st.one_of(st.builds(A.RangeDomain, SMALL, SMALL),
                   st.lists(NAMES, min_size=1, max_size=3).map(lambda v: A.EnumDomain(tuple(v))))
ITEM = st.one_of(
    st.builds(lambda ns, d, i: A.VarDecl(tuple(ns), d, i), st.lists(NAMES, min_size=1, max_size=3),
              DOMAIN, st.one_of(st.none(), SMALL)),
    st.builds(lambda k, ns: A.NamesDecl(k, tuple(ns)),
              st.sampled_from(["states", "actions", "observations"]),
              st.lists(NAMES, min_size=1, max_size=3)),
    st.builds(A.InitUniform, st.one_of(st.none(), SMALL)),
    st.builds(lambda es: A.InitWeights(tuple(es)), st.lists(st.tuples(SMALL, SMALL), min_size=1,
                                                            max_size=3)),
    st.builds(lambda n, r, b: A.ActionDecl(n, r, tuple(b)), ACTION_NAMES,
              st.one_of(st.none(), SMALL), st.lists(STMT, max_size=3)),
    st.builds(lambda b: A.EveryStep(tuple(b)), st.lists(STMT, max_size=2)),
    st.builds(lambda after, cases: A.Observe(tuple(after), tuple(cases)),
              st.lists(ACTION_NAMES, max_size=2),
              st.lists(st.builds(A.ObsCase, st.one_of(st.none(), SMALL),
                                 st.one_of(SMALL, UNIFORM, WEIGHTED)), max_size=3)),
    TABLE,
)
DECL = st.one_of(
    st.builds(A.ConstDecl, NAMES, E),
    st.builds(lambda n, ps, b: A.DefDecl(n, tuple(ps), b), NAMES, st.lists(NAMES, max_size=3), E),
    st.builds(A.PredDecl, NAMES, E),
    st.builds(A.SpecDecl, NAMES, E),
    st.builds(A.ModelRef, st.sampled_from(["m.yaml", "models/x.POMDP", "a b.yaml"])),
    st.builds(lambda n, items, r: A.PomdpDecl(n, tuple(items), r), NAMES,
              st.lists(ITEM, max_size=6), st.booleans()),
)
PROGRAMS = st.lists(DECL, max_size=5).map(lambda ds: A.Program(tuple(ds)))


@settings(max_examples=examples(150, 300), deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(PROGRAMS)
def test_print_then_parse_gives_the_same_tree(program):
    """150 random programs, 300 with --runslow."""
    text = print_program(program)
    assert parse(text, "<printed>") == program, text


@settings(max_examples=300, deadline=None)
@given(E)
def test_expression_round_trip(e):
    program = A.Program((A.SpecDecl("s", e),))
    assert parse(print_program(program)) == program


def test_examples_round_trip():
    for path in EXAMPLES.glob("*.sciltl"):
        p = parse(path.read_text(), str(path))
        assert parse(print_program(p)) == p, path


# ---- NNF is equivalent on infinite words ---------------------------------------------------

PROPS = ["a", "b", "c"]


def formulas(max_leaves: int = 10):
    leaves = st.one_of(st.sampled_from(PROPS).map(ltl.Prop), st.booleans().map(ltl.Const))

    def extend(ch):
        return st.one_of(
            st.builds(ltl.Not, ch), st.builds(ltl.Next, ch), st.builds(ltl.Eventually, ch),
            st.builds(ltl.Always, ch), st.builds(ltl.And, ch, ch), st.builds(ltl.Or, ch, ch),
            st.builds(ltl.Implies, ch, ch), st.builds(ltl.Iff, ch, ch),
            st.builds(ltl.Until, ch, ch), st.builds(ltl.Release, ch, ch),
            st.builds(ltl.WeakUntil, ch, ch),
            st.builds(ltl.BoundedEventually, st.integers(0, 3), ch),
            st.builds(ltl.BoundedAlways, st.integers(0, 3), ch))

    return st.recursive(leaves, extend, max_leaves=max_leaves)


LETTER = st.frozensets(st.sampled_from(PROPS))
LASSO = st.tuples(st.lists(LETTER, max_size=3), st.lists(LETTER, min_size=1, max_size=3))


@settings(max_examples=examples(300, 600), deadline=None)
@given(formulas(), st.lists(LASSO, min_size=1, max_size=8))
def test_nnf_is_equivalent_on_lasso_words(f, words):
    """300 formulas, 600 with --runslow."""
    g = to_nnf(f)
    assert is_nnf(g)
    for prefix, loop in words:
        assert eval_lasso(f, prefix, loop) == eval_lasso(g, prefix, loop), ltl.to_text(f)


def test_negated_next_is_next_negated_only_on_infinite_words():
    from sciltl.testing.semantics import eval_finite
    a = ltl.Prop("a")
    f, g = ltl.Not(ltl.Next(a)), ltl.Next(ltl.Not(a))
    assert to_nnf(f) == g
    # On the one-letter finite word {a}: !X a holds (no next), X !a does not.
    assert eval_finite(f, [{"a"}]) and not eval_finite(g, [{"a"}])
    assert eval_lasso(f, [], [{"a"}]) == eval_lasso(g, [], [{"a"}])


def cosafe_formulas(max_leaves: int = 10):
    lits = st.one_of(st.sampled_from(PROPS).map(ltl.Prop),
                     st.sampled_from(PROPS).map(lambda p: ltl.Not(ltl.Prop(p))))

    def extend(ch):
        return st.one_of(st.builds(ltl.And, ch, ch), st.builds(ltl.Or, ch, ch),
                         st.builds(ltl.Next, ch), st.builds(ltl.Until, ch, ch),
                         st.builds(ltl.Eventually, ch),
                         st.builds(ltl.BoundedEventually, st.integers(0, 3), ch),
                         st.builds(ltl.BoundedAlways, st.integers(0, 3), ch),
                         # negations that NNF turns back into co-safe operators
                         st.builds(lambda x: ltl.Not(ltl.Always(ltl.Not(x))), ch),
                         st.builds(lambda x, y: ltl.Not(ltl.Release(ltl.Not(x), ltl.Not(y))),
                                   ch, ch))

    return st.recursive(lits, extend, max_leaves=max_leaves)


@settings(max_examples=300, deadline=None)
@given(cosafe_formulas())
def test_cosafe_formulas_pass_the_check(f):
    assert cosafe_violations(f) == []


@settings(max_examples=300, deadline=None)
@given(formulas())
def test_check_rejects_exactly_what_nnf_shows(f):
    bad = cosafe_violations(f)
    nnf_ops = {type(g) for g in ltl.walk(to_nnf(f))}
    assert bool(bad) == bool(nnf_ops & {ltl.Always, ltl.Release, ltl.WeakUntil})


# ---- the parser never fails with anything but SciltlError -----------------------------------

ALPHABET = st.sampled_from(list("abxyzFGXURW01239.,;:=<>!&|-+*/%()[]{}'\"~ \n") +
                           ["pomdp ", "var ", "spec ", ":=", "->", "<->", "..", "uniform ",
                            "where ", "any ", "if ", "then ", "else ", "action ", "observe ",
                            "when ", "=>", "P(", "b[", "E[", "F[<=", "//", "/*", "*/"])


@settings(max_examples=500, deadline=None)
@given(st.lists(ALPHABET, max_size=60).map("".join))
def test_parser_only_raises_its_own_error_on_random_text(text):
    try:
        parse(text)
    except SciltlError as e:
        assert e.diagnostics and e.diagnostics[0].span is not None


@settings(max_examples=300, deadline=None)
@given(st.randoms(use_true_random=False), st.integers(1, 6))
def test_parser_and_checker_only_raise_their_own_error_on_mutated_examples(rnd, n_edits):
    from sciltl.compiler.check.checker import check_text
    paths = sorted(p for p in EXAMPLES.glob("*.sciltl") if "corridor" not in p.name)
    text = rnd.choice(paths).read_text()
    pieces = list("();{}[],:=<>!&|+-*/'0123456789 ") + ["F ", "G ", "X ", "b[s]", "P(", "true"]
    for _ in range(n_edits):
        i = rnd.randrange(len(text))
        op = rnd.random()
        if op < 0.4:
            text = text[:i] + text[i + 1:]
        elif op < 0.7:
            text = text[:i] + rnd.choice(pieces) + text[i:]
        else:
            text = text[:i] + rnd.choice(pieces) + text[i + 1:]
    try:
        check_text(text, "mutated.sciltl")
    except SciltlError:
        pass


def test_deep_nesting_is_a_clean_error():
    text = "spec s := " + "(" * 5000 + "a" + ")" * 5000 + ";"
    try:
        parse(text)
    except SciltlError as e:
        assert "nested too deeply" in str(e)
