"""DFA construction: both backends, minimization, the meaning of the automaton (SEMANTICS §5-§6)."""
from __future__ import annotations

import json
import os
import random
import shutil
import stat

import numpy as np
import pytest

from sciltl.compiler.automata import (
    AUTO_NATIVE_MAX_PROPS, build_dfa, build_symbolic, mona, resolve_backend)
from sciltl.core.dfa import (
    DFA, SymbolicDFA, distinguishing_word, equivalent, isomorphism, minimize_arrays,
    symbolic_distinguishing_word)
from sciltl.errors import SciltlError
from sciltl.core.ltl import (
    Always, And, Atom, BoundedEventually, Const, Eventually, Formula, Iff, Implies, Next, Not, Or,
    Prop, Release, Until, WeakNext, WeakUntil, props as formula_props, to_text)
from sciltl.testing.semantics import eval_finite, eval_lasso

from conftest import examples

HAVE_MONA = mona.mona_path() is not None
needs_mona = pytest.mark.skipif(not HAVE_MONA,
                                reason="`mona` is not on PATH (apt-get install mona)")

LOC, LAN = Prop("located"), Prop("landed")
PAPER = And(And(Eventually(LOC), Eventually(LAN)), Until(Not(LAN), LOC))


# ------------------------------------------------------------------ random formulas
UNARY = (Not, Next, WeakNext, Eventually, Always)
BINARY = (And, Or, Implies, Iff, Until, Release, WeakUntil)


def random_formula(rng: random.Random, names: list[str], depth: int) -> Formula:
    """Full LTLf over ``names``: every operator of ``sciltl.core.ltl``."""
    if depth == 0 or rng.random() < 0.25:
        r = rng.random()
        if r < 0.06:
            return Const(rng.random() < 0.5)
        return Prop(rng.choice(names))
    r = rng.random()
    if r < 0.05:
        return BoundedEventually(rng.randint(0, 3), random_formula(rng, names, depth - 1))
    if r < 0.40:
        return rng.choice(UNARY)(random_formula(rng, names, depth - 1))
    return rng.choice(BINARY)(random_formula(rng, names, depth - 1),
                              random_formula(rng, names, depth - 1))


def random_cosafe(rng: random.Random, names: list[str], depth: int) -> Formula:
    """Co-safe formulas as SEMANTICS §5 draws them: ``& | X U F`` over literals."""
    if depth == 0 or rng.random() < 0.25:
        p = Prop(rng.choice(names))
        return Not(p) if rng.random() < 0.4 else p
    op = rng.choice((And, Or, Next, Until, Eventually, Until))
    if op in (Next, Eventually):
        return op(random_cosafe(rng, names, depth - 1))
    return op(random_cosafe(rng, names, depth - 1), random_cosafe(rng, names, depth - 1))


def formulas(seed: int, n: int, cosafe: bool = False, max_props: int = 5, depth: int = 4):
    rng = random.Random(seed)
    for _ in range(n):
        names = [f"p{i}" for i in range(rng.randint(1, max_props))]
        gen = random_cosafe if cosafe else random_formula
        yield gen(rng, names, rng.randint(1, depth))


def random_letter(rng: random.Random, names: list[str]) -> frozenset:
    return frozenset(p for p in names if rng.random() < 0.5)


def assert_same_dfa(a: DFA, b: DFA, what: str) -> None:
    word = distinguishing_word(a, b)
    assert word is None, f"{what}: languages differ on letters {word}"
    assert isomorphism(a, b) is not None, f"{what}: equivalent but not isomorphic (not minimal?)"
    assert a.n_states == b.n_states and (a.delta == b.delta).all(), f"{what}: numbering differs"
    assert (a.accepting == b.accepting).all() and a.trap == b.trap and a.init == b.init == 0


# ------------------------------------------------------------------ the paper objective
def check_paper_dfa(d: DFA) -> None:
    assert d.props == ("located", "landed")
    d.validate()
    assert d.n_states == 4 and d.init == 0 and d.accepting.sum() == 1
    # BFS from init: waiting (0); located seen, landed not yet (1); trap (2); won (3).
    assert d.delta.tolist() == [[0, 1, 2, 3], [1, 1, 3, 3], [2, 2, 2, 2], [3, 3, 3, 3]]
    assert d.trap == 2 and d.accepting.tolist() == [False, False, False, True]
    assert d.accepts([{"located"}, {"landed"}])
    assert d.accepts([{"located", "landed"}])
    assert not d.accepts([{"landed"}, {"located"}])
    assert not d.accepts([])


def test_paper_objective_native() -> None:
    check_paper_dfa(build_dfa(PAPER, "native"))


@pytest.mark.mona
@needs_mona
def test_paper_objective_mona() -> None:
    check_paper_dfa(build_dfa(PAPER, "mona"))
    assert_same_dfa(build_dfa(PAPER, "native"), build_dfa(PAPER, "mona"), "paper")


def test_paper_objective_native_fast() -> None:
    import time

    build_dfa(PAPER, "native")
    times = []
    for _ in range(20):
        # CPU seconds of this process, not the wall clock: a loaded machine must not fail it
        t = time.process_time()
        build_dfa(PAPER, "native")
        times.append(time.process_time() - t)
    assert sorted(times)[10] < 0.05


# ------------------------------------------------------------------ backends agree
def _agree(seed: int, n: int) -> None:
    for i, f in enumerate(formulas(seed, n)):
        names = formula_props(f)
        a = build_dfa(f, "native")
        b = build_dfa(f, "mona")
        assert_same_dfa(a, b, f"formula {i}: {to_text(f)}")
        assert a.props == tuple(names)


@pytest.mark.mona
@needs_mona
def test_backends_agree_random() -> None:
    # One MONA process per formula (~60 ms): 80 by default, 150 with --runslow (and the 3000
    # of the slow test below).
    _agree(seed=1, n=examples(80, 150))


@pytest.mark.mona
@pytest.mark.slow
@needs_mona
def test_backends_agree_random_many() -> None:
    _agree(seed=2, n=3000)


@pytest.mark.mona
@needs_mona
def test_backends_agree_symbolic_cubes() -> None:
    """The symbolic automata (before minimization) already accept the same language: 50
    formulas (one MONA process each), 100 with --runslow."""
    for f in formulas(seed=3, n=examples(50, 100)):
        a = build_symbolic(f, "native")
        b = build_symbolic(f, "mona", props=a.props)
        assert symbolic_distinguishing_word(a, b) is None, to_text(f)


def test_compositional_equals_plain_progression() -> None:
    """The native backend's products over the Boolean skeleton give the same minimal DFA as
    progression of the whole formula: 300 formulas, 600 with --runslow."""
    for f in formulas(seed=4, n=examples(300, 600), depth=5):
        a = build_dfa(f, "native")
        b = build_symbolic(f, "native").to_dfa()
        assert_same_dfa(a, b, to_text(f))


# ------------------------------------------------------------------ meaning (SEMANTICS §5)
def test_dfa_matches_ltlf_semantics() -> None:
    """General LTLf (strong X, weak WX, U R W F G F[<=k] -> <->): DFA accepts iff eval_finite,
    on 12 random traces of each of 1000 formulas (2500 with --runslow)."""
    rng = random.Random(11)
    for i, f in enumerate(formulas(seed=10, n=examples(1000, 2500))):
        d = build_dfa(f, "native")
        names = list(d.props) + ["other"]
        for _ in range(12):
            trace = [random_letter(rng, names) for _ in range(rng.randint(1, 7))]
            assert d.accepts(trace) == eval_finite(f, trace), (i, to_text(f), trace)


def accepts_some_prefix(d: DFA, prefix: list, loop: list) -> bool:
    word = list(prefix) + list(loop) * (d.n_states + 1)
    q = d.init
    for a in word:
        q = d.step(q, a)
        if d.accepting[q]:
            return True
    return False


def test_cosafe_lasso_semantics() -> None:
    """Co-safe φ: an infinite lasso word satisfies φ iff the DFA accepts one of its prefixes
    (10 lassos of each of 600 formulas, 1500 with --runslow)."""
    rng = random.Random(21)
    for i, f in enumerate(formulas(seed=20, n=examples(600, 1500), cosafe=True)):
        d = build_dfa(f, "native")
        names = list(d.props)
        for _ in range(10):
            prefix = [random_letter(rng, names) for _ in range(rng.randint(0, 4))]
            loop = [random_letter(rng, names) for _ in range(rng.randint(1, 4))]
            assert accepts_some_prefix(d, prefix, loop) == eval_lasso(f, prefix, loop), \
                (i, to_text(f), prefix, loop)


@pytest.mark.mona
@needs_mona
def test_cosafe_lasso_semantics_mona() -> None:
    """The same with MONA's DFA: 75 formulas (one MONA process each), 150 with --runslow."""
    rng = random.Random(31)
    for i, f in enumerate(formulas(seed=30, n=examples(75, 150), cosafe=True)):
        d = build_dfa(f, "mona")
        for _ in range(10):
            prefix = [random_letter(rng, list(d.props)) for _ in range(rng.randint(0, 4))]
            loop = [random_letter(rng, list(d.props)) for _ in range(rng.randint(1, 4))]
            assert accepts_some_prefix(d, prefix, loop) == eval_lasso(f, prefix, loop)


# ------------------------------------------------------------------ canonical form
def rewrite(f: Formula, rng: random.Random) -> Formula:
    """An equivalent formula (LTLf), by a random choice of textbook identities at each node."""
    kids = [rewrite(c, rng) for c in f.children()]
    r = rng.random()
    if isinstance(f, (And, Or)):
        a, b = kids
        if r < 0.4:
            return type(f)(b, a)
        if r < 0.7:  # De Morgan
            dual = Or if isinstance(f, And) else And
            return Not(dual(Not(a), Not(b)))
        return type(f)(a, b)
    if isinstance(f, Eventually):
        return Until(Const(True), kids[0]) if r < 0.5 else Not(Always(Not(kids[0])))
    if isinstance(f, Always):
        return Release(Const(False), kids[0]) if r < 0.5 else Not(Eventually(Not(kids[0])))
    if isinstance(f, Until):
        a, b = kids
        # Expansion law: a U b = b | (a & X(a U b)).
        return Or(b, And(a, Next(Until(a, b)))) if r < 0.5 else Not(Release(Not(a), Not(b)))
    if isinstance(f, Release):
        a, b = kids
        return And(b, Or(a, WeakNext(Release(a, b)))) if r < 0.5 else Not(Until(Not(a), Not(b)))
    if isinstance(f, Next):
        return Not(WeakNext(Not(kids[0])))
    if isinstance(f, WeakNext):
        return Not(Next(Not(kids[0]))) if r < 0.5 else Or(Next(kids[0]), Not(Next(Const(True))))
    if isinstance(f, Implies):
        return Or(Not(kids[0]), kids[1])
    if isinstance(f, Iff):
        return And(Implies(kids[0], kids[1]), Implies(kids[1], kids[0]))
    if isinstance(f, WeakUntil):
        a, b = kids
        return Or(Until(a, b), Always(a))
    if isinstance(f, Not) and r < 0.3:
        return Not(Not(Not(kids[0])))
    if isinstance(f, BoundedEventually):
        out = kids[0]
        for _ in range(f.bound):
            out = Or(kids[0], Next(out))
        return out
    from sciltl.core.ltl import rebuild
    return rebuild(f, tuple(kids))


def test_equivalent_formulas_give_identical_dfas() -> None:
    """A formula and a random rewrite of it by identities give the same minimal DFA, state
    numbering included: 400 formulas, 800 with --runslow."""
    rng = random.Random(41)
    for i, f in enumerate(formulas(seed=40, n=examples(400, 800))):
        g = rewrite(f, rng)
        props = formula_props(f)
        a = build_dfa(f, "native")
        b = build_dfa(g, "native", props=props)
        assert_same_dfa(a, b, f"{to_text(f)}  vs  {to_text(g)}")


def test_props_superset_and_order() -> None:
    a, b = Prop("a"), Prop("b")
    d = build_dfa(Until(a, b), "native", props=("b", "c", "a"))
    assert d.props == ("b", "c", "a") and d.n_letters == 8
    assert d.accepts([{"a"}, {"a", "c"}, {"b"}]) and not d.accepts([{"a", "c"}, {"c"}])
    e = build_dfa(Until(a, b), "native")
    assert equivalent(d, e)                 # compared over the union of the alphabets
    assert equivalent(e.with_props(("b", "c", "a")), d)
    with pytest.raises(ValueError):
        build_dfa(Until(a, b), "native", props=("a",))


# ------------------------------------------------------------------ the DFA type
def test_minimize_and_canonical_numbering() -> None:
    # a U b as MONA prints it: 4 states, two equivalent (SOURCES.md), in a scrambled numbering.
    # letters: bit0 = a, bit1 = b
    delta = np.array([[3, 3, 3, 3],      # 0: fresh init -> like 3
                      [1, 1, 1, 1],      # 1: accept sink
                      [2, 2, 2, 2],      # 2: reject sink
                      [2, 3, 1, 1],      # 3: waiting
                      [2, 4, 1, 1]])     # 4: waiting, duplicate, unreachable
    acc = np.array([False, True, False, False, False])
    d = DFA(("a", "b"), delta, 3, acc).minimized()
    assert d.n_states == 3
    assert d.delta.tolist() == [[1, 0, 2, 2], [1, 1, 1, 1], [2, 2, 2, 2]]
    assert d.trap == 1 and d.accepting.tolist() == [False, False, True]
    d2, acc2 = minimize_arrays(delta, acc, 4)
    assert d2.tolist() == d.delta.tolist() and acc2.tolist() == d.accepting.tolist()


def test_run_accepts_step_letters() -> None:
    d = build_dfa(PAPER, "native")
    assert d.letter({"landed"}) == 2 and d.letter(3) == 3 and d.letter({"zzz"}) == 0
    assert d.run([{"located"}, set()]) == [0, 1, 1]
    assert d.step(1, {"landed", "whatever"}) == 3
    with pytest.raises(ValueError):
        d.letter(4)


def test_equivalence_and_counterexample() -> None:
    a, b = Prop("a"), Prop("b")
    d1 = build_dfa(Eventually(a), "native", props=("a", "b"))
    d2 = build_dfa(Eventually(And(a, b)), "native", props=("a", "b"))
    w = distinguishing_word(d1, d2)
    assert w is not None and d1.accepts(w) != d2.accepts(w)
    assert isomorphism(d1, d2) is None
    assert not equivalent(d1, d2)
    assert isomorphism(d1, d1) == {q: q for q in range(d1.n_states)}


def test_json_round_trip_and_networkx() -> None:
    d = build_dfa(PAPER, "native")
    data = json.loads(json.dumps(d.to_json()))
    e = DFA.from_json(data)
    assert_same_dfa(d, e, "json")
    g = d.to_networkx()
    assert g.number_of_nodes() == 4 and g.nodes[2]["trap"] and g.nodes[3]["accepting"]
    assert sorted(g.edges[0, 1]["letters"]) == [1]
    assert sorted(g.edges[1, 3]["letters"]) == [2, 3]
    bad = dict(data, accepting=[True, False, False, True])
    with pytest.raises(ValueError):
        DFA.from_json(bad)


def test_trap_absent_and_constant_formulas() -> None:
    d = build_dfa(WeakNext(Prop("a")), "native")
    assert d.trap != -1
    t = build_dfa(Const(True), "native")
    assert t.props == () and t.n_states == 2 and t.trap == -1 and t.accepts([set()])
    f = build_dfa(Const(False), "native")
    assert f.n_states == 1 and f.trap == 0 and not f.accepts([set()])
    # No trap: every state can still reach acceptance.
    g = build_dfa(Eventually(Prop("a")), "native")
    assert g.trap == -1


def test_symbolic_to_dfa_requires_nonaccepting_init() -> None:
    s = SymbolicDFA(("a",), 0, [True], [[((0, 0), 0)]])
    with pytest.raises(ValueError):
        s.to_dfa()


# ------------------------------------------------------------------ errors
def test_atom_leaves_rejected() -> None:
    with pytest.raises(TypeError):
        build_dfa(Eventually(Atom("pred")), "native")


def test_unknown_backend() -> None:
    with pytest.raises(SciltlError):
        build_dfa(Prop("a"), "spot")


def test_mona_missing(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(mona, "mona_path", lambda: None)
    assert resolve_backend("auto") == "native"
    assert resolve_backend("auto", AUTO_NATIVE_MAX_PROPS + 1) == "native"
    assert build_dfa(PAPER).n_states == 4           # auto falls back to native
    with pytest.raises(SciltlError, match="apt-get install mona"):
        build_dfa(PAPER, "mona")


def test_mona_timeout(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    fake = tmp_path / "mona"
    fake.write_text("#!/bin/sh\nsleep 10\n")
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setenv("PATH", f"{tmp_path}{os.pathsep}{os.environ['PATH']}")
    with pytest.raises(SciltlError, match="did not finish within 0.5 s"):
        build_dfa(PAPER, "mona", timeout=0.5)


def test_mona_failure_reported(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    fake = tmp_path / "mona"
    fake.write_text("#!/bin/sh\necho 'BDD too large' >&2\nexit 3\n")
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setenv("PATH", f"{tmp_path}{os.pathsep}{os.environ['PATH']}")
    with pytest.raises(SciltlError, match="MONA failed: BDD too large"):
        build_dfa(PAPER, "mona")


def test_native_timeout() -> None:
    # A counter-like formula with many independent obligations: far more states than 0 s allows.
    ps = [Prop(f"p{i}") for i in range(12)]
    f = Const(True)
    for p in ps:
        f = And(f, Eventually(p))
    with pytest.raises(SciltlError, match="timeout"):
        build_dfa(f, "native", timeout=0.0)


@pytest.mark.mona
@needs_mona
def test_mona_runs_in_private_directory(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    import ltlf2dfa

    pkg = os.path.dirname(ltlf2dfa.__file__)
    before = os.path.getmtime(os.path.join(pkg, "automa.mona")) \
        if os.path.exists(os.path.join(pkg, "automa.mona")) else None
    monkeypatch.chdir(tmp_path)
    build_dfa(PAPER, "mona")
    after = os.path.getmtime(os.path.join(pkg, "automa.mona")) \
        if os.path.exists(os.path.join(pkg, "automa.mona")) else None
    assert before == after and list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ rendering (dot.py)
from sciltl.formats import dot as dotmod  # noqa: E402

LEGEND = {"located": "max_s b(s) > 0.9", "landed": "P(drone == (3,3)) >= 1"}


def test_guard_cover_is_exact_and_prime() -> None:
    rng = random.Random(51)
    for _ in range(400):
        n = rng.randint(1, 5)
        letters = {m for m in range(1 << n) if rng.random() < 0.5}
        if not letters:
            continue
        cubes = dotmod.guard_cubes(letters, n)
        covered = {m for m in range(1 << n) if any(m & c == v for c, v in cubes)}
        assert covered == letters
        primes = set(dotmod.prime_implicants(letters, n))
        assert all(c in primes for c in cubes) or cubes == [(0, 0)]
        # No prime can be widened by dropping a literal and stay inside the set.
        for care, val in primes:
            for b in range(n):
                if care >> b & 1:
                    wider = (care & ~(1 << b), val & ~(1 << b))
                    assert not {m for m in range(1 << n) if m & wider[0] == wider[1]} <= letters
    assert dotmod.guard_text(range(8), ("a", "b", "c")) == "true"
    assert dotmod.guard_text([1, 3, 5, 7], ("a", "b", "c")) == "a"
    assert dotmod.guard_text([0, 3], ("a", "b")) == "!a & !b | a & b"


def test_to_dot_paper() -> None:
    d = build_dfa(PAPER, "native")
    s = dotmod.to_dot(d, LEGEND)
    assert "__start -> q0;" in s and "style=invis" in s
    assert 'q3 [label="3", shape=doublecircle]' in s
    assert 'q2 [label="2\\ntrap", style="dashed,filled"' in s
    assert 'q0 -> q1 [label="located & !landed"]' in s
    assert 'q1 -> q3 [label="landed"]' in s and 'q3 -> q3 [label="true"]' in s
    assert "P(drone == (3,3)) &gt;= 1" in s and "legend [shape=plaintext" in s
    assert s.count(" -> ") == 9    # start arrow + 8 merged edges
    assert "legend" not in dotmod.to_dot(d)


def test_to_json_paper() -> None:
    d = build_dfa(PAPER, "native")
    j = json.loads(json.dumps(dotmod.to_json(d, LEGEND)))
    assert j["props"] == ["located", "landed"] and j["init"] == 0
    assert j["accepting"] == [3] and j["trap"] == 2 and j["legend"] == LEGEND
    guards = {(t["from"], t["to"]): t["guard"] for t in j["transitions"]}
    assert guards[(1, 3)] == "landed" and guards[(0, 2)] == "!located & landed"
    assert sum(len(t["letters"]) for t in j["transitions"]) == 4 * 4


def test_render_svg_png(tmp_path) -> None:
    import shutil

    if shutil.which("dot") is None:
        pytest.skip("Graphviz `dot` is not on PATH (apt-get install graphviz)")
    d = build_dfa(PAPER, "native")
    svg = dotmod.render(d, tmp_path / "d.svg", "svg", LEGEND)
    assert "<svg" in svg.read_text() and "trap" in svg.read_text()
    png = dotmod.render(d, tmp_path / "d.png", "png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(SciltlError, match="unknown drawing format"):
        dotmod.render(d, tmp_path / "d.gif", "gif")


def test_render_without_dot(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(SciltlError, match="apt-get install graphviz"):
        dotmod.render(build_dfa(PAPER, "native"), tmp_path / "d.svg")


@pytest.mark.skipif(shutil.which("mona") is None, reason="MONA is not installed")
def test_mona_memory_limit_is_a_clear_error(monkeypatch):
    from sciltl.compiler.automata import build_symbolic
    from sciltl.core.ltl import And, Eventually, Next, Prop, conj
    ps = [Prop(f"p{i}") for i in range(14)]
    f = conj(*[Eventually(And(ps[i], Next(Eventually(ps[(i + 3) % 14])))) for i in range(14)])
    monkeypatch.setenv("SCILTL_MONA_MEMORY_MB", "16")
    with pytest.raises(SciltlError, match="memory limit of 16 MiB"):
        build_symbolic(f, "mona", 60)
    monkeypatch.setenv("SCILTL_MONA_MEMORY_MB", "lots")
    with pytest.raises(SciltlError, match="whole number of MiB"):
        build_symbolic(f, "mona", 60)


def test_native_timeout_covers_products_and_minimization():
    """A conjunction of many temporal parts spends its time in products; the timeout holds."""
    import time as _time
    from sciltl.core.ltl import And, Eventually, Next, Prop, Until, conj
    ps = [Prop(f"p{i}") for i in range(12)]
    f = conj(*[Until(ps[i], And(ps[(i + 1) % 12], Next(Eventually(ps[(i + 5) % 12]))))
               for i in range(12)])
    t0 = _time.process_time()     # CPU seconds: the work stopped, whatever the machine's load
    try:
        build_dfa(f, "native", timeout=0.5)
    except SciltlError as e:
        assert "timeout" in str(e)
    assert _time.process_time() - t0 < 5.0


@pytest.mark.skipif(mona.mona_path() is None, reason="MONA is not installed (apt-get install mona)")
def test_auto_chooses_by_the_number_of_propositions() -> None:
    # docs/dfa.md: native on small alphabets, MONA on wide ones; the DFA is the same either way.
    assert resolve_backend("auto", 2) == "native"
    assert resolve_backend("auto", AUTO_NATIVE_MAX_PROPS) == "native"
    assert resolve_backend("auto", AUTO_NATIVE_MAX_PROPS + 1) == "mona"
    assert resolve_backend("auto") == "mona"          # size unknown: MONA, as before
    assert resolve_backend("mona", 2) == "mona" and resolve_backend("native", 30) == "native"
