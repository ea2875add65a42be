"""The desugaring pass (``sciltl.compiler.passes.desugar``): the one definition of ``->``, ``<->``,
``W``, ``F[<=k]`` and ``G[<=k]``, checked against the reference evaluators, and its consumers."""
from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sciltl.compiler.automata import build_dfa, mona
from sciltl.compiler.frontend import compile_text
from sciltl.compiler.passes.cosafe import cosafe_violations
from sciltl.compiler.passes.desugar import desugar, desugar_all, unroll_bounded
from sciltl.compiler.passes.nnf import is_nnf, to_nnf
from sciltl.errors import SciltlError
from sciltl.core import ltl
from sciltl.core.ltl import (
    And, BoundedAlways, BoundedEventually, Eventually, Iff, Implies, Next, Not, Or, Prop, Release,
    Until, WeakUntil, fold, to_text)
from sciltl.testing.semantics import eval_finite, eval_lasso

from conftest import examples

HAVE_MONA = mona.mona_path() is not None
PROPS = ["a", "b", "c"]
A, B, C = (Prop(p) for p in PROPS)
SUGAR = (Implies, Iff, WeakUntil)
BOUNDED = (BoundedEventually, BoundedAlways)


def formulas(max_leaves: int = 10):
    """Every operator of ``sciltl.core.ltl``, the bounded ones with bounds 0..3."""
    leaves = st.one_of(st.sampled_from(PROPS).map(Prop), st.booleans().map(ltl.Const))

    def extend(ch):
        return st.one_of(
            st.builds(Not, ch), st.builds(Next, ch), st.builds(ltl.WeakNext, ch),
            st.builds(Eventually, ch), st.builds(ltl.Always, ch), st.builds(And, ch, ch),
            st.builds(Or, ch, ch), st.builds(Implies, ch, ch), st.builds(Iff, ch, ch),
            st.builds(Until, ch, ch), st.builds(Release, ch, ch), st.builds(WeakUntil, ch, ch),
            st.builds(BoundedEventually, st.integers(0, 3), ch),
            st.builds(BoundedAlways, st.integers(0, 3), ch))

    return st.recursive(leaves, extend, max_leaves=max_leaves)


LETTER = st.frozensets(st.sampled_from(PROPS))
LASSO = st.tuples(st.lists(LETTER, max_size=3), st.lists(LETTER, min_size=1, max_size=3))
TRACE = st.lists(LETTER, min_size=1, max_size=6)


@settings(max_examples=examples(200, 400), deadline=None)
@given(formulas(), st.lists(LASSO, min_size=1, max_size=6), st.lists(TRACE, min_size=1,
                                                                     max_size=6))
def test_desugaring_keeps_the_meaning(f, lassos, traces):
    """On infinite words (lassos) and on finite LTLf traces alike: 200 examples, 400 with
    --runslow."""
    rewrites = (desugar(f), unroll_bounded(f), desugar_all(f))
    for prefix, loop in lassos:
        want = eval_lasso(f, prefix, loop)
        assert [eval_lasso(g, prefix, loop) for g in rewrites] == [want] * 3, to_text(f)
    for trace in traces:
        want = eval_finite(f, trace)
        assert [eval_finite(g, trace) for g in rewrites] == [want] * 3, (to_text(f), trace)


@settings(max_examples=300, deadline=None)
@given(formulas())
def test_desugaring_is_idempotent_and_leaves_no_sugar(f):
    d, u, full = desugar(f), unroll_bounded(f), desugar_all(f)
    # A second pass finds nothing to do and gives back the very same object.
    assert desugar(d) is d and unroll_bounded(u) is u and desugar_all(full) is full
    assert not any(isinstance(g, SUGAR) for g in ltl.walk(d))
    # Bounded operators stay (W and <-> may repeat an operand, so compare as sets).
    assert {(type(g), g.bound) for g in ltl.walk(d) if isinstance(g, BOUNDED)} == \
        {(type(g), g.bound) for g in ltl.walk(f) if isinstance(g, BOUNDED)}
    assert not any(isinstance(g, BOUNDED) for g in ltl.walk(u))
    assert not any(isinstance(g, SUGAR + BOUNDED) for g in ltl.walk(full))
    assert is_nnf(to_nnf(f))


def test_the_rewrites_themselves():
    assert desugar(Implies(A, B)) == Or(Not(A), B)
    assert desugar(Iff(A, B)) == Or(And(A, B), And(Not(A), Not(B)))
    assert desugar(WeakUntil(A, B)) == Release(B, Or(A, B))
    assert unroll_bounded(BoundedEventually(0, A)) == A
    assert unroll_bounded(BoundedEventually(2, A)) == Or(A, Next(Or(A, Next(A))))
    # Strong next: G[<=2] a needs three positions.
    assert unroll_bounded(BoundedAlways(2, A)) == And(A, Next(And(A, Next(A))))
    assert not eval_finite(BoundedAlways(2, A), [{"a"}, {"a"}])
    assert eval_finite(BoundedAlways(2, A), [{"a"}, {"a"}, {"a"}])
    # Nothing to do: the same object back.
    f = Until(A, Eventually(B))
    assert desugar(f) is f and unroll_bounded(f) is f


def test_nnf_keeps_bounded_operators_and_dualizes_them():
    assert to_nnf(Not(BoundedEventually(3, A))) == BoundedAlways(3, Not(A))
    assert to_nnf(Not(BoundedAlways(3, A))) == BoundedEventually(3, Not(A))
    assert to_text(to_nnf(Not(BoundedEventually(3, Not(A))))) == "G[<=3] a"
    assert to_nnf(WeakUntil(A, B)) == Release(B, Or(A, B))
    assert to_nnf(Not(WeakUntil(A, B))) == Until(Not(B), And(Not(A), Not(B)))
    assert cosafe_violations(Not(BoundedEventually(3, A))) == []


def test_desugared_nodes_remember_the_users_node():
    w = WeakUntil(A, B)
    imp = Implies(Eventually(A), w)
    origins: dict[int, ltl.Formula] = {}
    d = desugar(imp, origins)
    assert origins[id(d)] is imp and origins[id(d.left)] is imp   # the `!` of `->` is not a user's
    assert origins[id(d.right)] is w and origins[id(d.right.right)] is w


def test_a_weak_until_is_reported_as_the_users_w():
    w = WeakUntil(A, B)
    (node, msg), = cosafe_violations(Eventually(w))
    assert node is w and msg.startswith("W (weak until) is not co-safe")
    # Under a negation, the message shows the user's W, not its desugaring.
    f = Not(Until(Not(WeakUntil(A, B)), C))
    msgs = [m for _, m in cosafe_violations(f)]
    assert msgs[0].startswith("`!(!(a W b) U c)` is `(a W b) R !c`, and R (release)")
    assert msgs[1].startswith("W (weak until) is not co-safe")


def _ids(f: ltl.Formula) -> set[int]:
    seen: set[int] = set()
    fold(f, lambda g, kids: seen.add(id(g)))
    return seen


def test_large_bounds_share_their_argument_and_need_no_stack():
    k = 10_000
    arg = And(A, Next(B))
    u = unroll_bounded(BoundedEventually(k, arg))
    # k Or's and k Next's above one shared argument (4 nodes), however deep the chain.
    assert len(_ids(u)) == 2 * k + 4
    text = mona.to_ltlf2dfa_text(BoundedEventually(k, A), {"a": 0})
    assert text.count("X(") == k and text.count("p0") == k + 1


def test_native_backend_takes_large_bounds():
    d = build_dfa(BoundedEventually(2000, A), "native", timeout=120)
    assert d.n_states == 2003
    src = """pomdp m { var x : 0..3 = 0; action up { x' = min(x + 1, 3); }
      observations none; observe { otherwise => none; } }
    pred done := P(x == 3) >= 1;
    spec s := !F[<=500] !done;
    """
    c = compile_text(src, backend="native")
    assert isinstance(c.spec.nnf, BoundedAlways) and c.dfa.n_states == 503
    assert c.dfa.accepts([{"done"}] * 501) and not c.dfa.accepts([{"done"}] * 500)


def test_bounds_past_monas_limit_are_refused_by_name_or_built_natively():
    """MONA's time grows faster than k**2 in F[<=k] (k = 400 ran past 30 s, 1000 past 4 GiB):
    past MONA_MAX_BOUND `--backend mona` names the limit, and `auto` builds natively even on
    an alphabet wide enough for MONA."""
    from sciltl.compiler.automata import MONA_MAX_BOUND, max_bound, resolve_backend
    k = MONA_MAX_BOUND + 1
    f = ltl.And(BoundedEventually(k, A), ltl.Eventually(ltl.Prop("b")))
    assert max_bound(f) == k and max_bound(A) == 0
    with pytest.raises(SciltlError, match=r"up to 256 \(MONA_MAX_BOUND\).*k = 257"):
        build_dfa(f, "mona")
    assert resolve_backend("auto", 19, k) == "native"
    assert resolve_backend("mona", 1, MONA_MAX_BOUND) == "mona"
    src = """pomdp m { var x : 0..3; action go { x' = x; } observations o;
      observe { otherwise => o; } }
    pred sure := P(x == 0) > 0.9;
    spec b := F[<=1000] sure;
    """
    with pytest.raises(SciltlError) as e:
        compile_text(src, backend="mona")
    assert e.value.diagnostics[0].span.line == 4            # at the spec
    assert compile_text(src, backend="auto").dfa.n_states == 1003


def random_bounded(rng: random.Random, depth: int) -> ltl.Formula:
    """Small formulas rich in bounded operators, for the backends."""
    if depth == 0 or rng.random() < 0.2:
        p = Prop(rng.choice(PROPS))
        return Not(p) if rng.random() < 0.3 else p
    r = rng.random()
    if r < 0.45:
        return rng.choice(BOUNDED)(rng.randint(0, 4), random_bounded(rng, depth - 1))
    if r < 0.6:
        return rng.choice((Not, Next, Eventually))(random_bounded(rng, depth - 1))
    op = rng.choice((And, Or, Until, Implies, WeakUntil))
    return op(random_bounded(rng, depth - 1), random_bounded(rng, depth - 1))


def test_bounded_operators_mean_what_the_reference_says():
    """The native DFA (raw LTLf, and through NNF as the compiler builds it) against
    ``eval_finite``; with MONA, both backends give the same DFA. 150 formulas, 300 with
    --runslow."""
    rng = random.Random(5)
    for i in range(examples(150, 300)):
        f = random_bounded(rng, rng.randint(1, 4))
        names = ltl.props(f)
        for g in (f, to_nnf(f)):
            d = build_dfa(g, "native", props=names)
            for _ in range(10):
                trace = [frozenset(p for p in names if rng.random() < 0.5)
                         for _ in range(rng.randint(1, 8))]
                assert d.accepts(trace) == eval_finite(g, trace), (i, to_text(g), trace)
            if HAVE_MONA and i % 3 == 0:
                m = build_dfa(g, "mona", props=names)
                assert (m.delta == d.delta).all() and (m.accepting == d.accepting).all(), \
                    to_text(g)


@pytest.mark.skipif(not HAVE_MONA, reason="`mona` is not on PATH")
def test_mona_takes_the_bounds_it_took_before():
    """ltlf2dfa's parser recurses once per parenthesis level; F[<=k] costs one level per step
    (it took k <= 122 before the text lost its redundant parentheses)."""
    for k in (100, 130):
        assert build_dfa(BoundedEventually(k, A), "mona").n_states == k + 3
        assert build_dfa(Not(BoundedEventually(k, A)), "mona").n_states == k + 3
