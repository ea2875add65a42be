"""Issue 13, one test per class of bad input: memory from tiny files, numbers, time, depth.

Each input runs in the fuzzer's worker (``sciltl.testing.fuzz.Runner``: a 2 GiB address-space
limit, 10 s an input), so a regression shows as ``memory`` or ``hang`` instead of taking the test
run down. Every one must fail with ``SciltlError`` naming the limit, or load. Before the fixes:
the memory cases allocated gigabytes (MemoryError, 'Unable to allocate 7.45 GiB'), the numbers
raised ValueError/OverflowError/AssertionError, the time cases ran for minutes and the depth
cases raised RecursionError (MONA: inside ltlf2dfa's parser).
"""
from __future__ import annotations

import re
import shutil

import pytest

from sciltl.compiler.automata import build_dfa
from sciltl.compiler.frontend import compile_text
from sciltl.compiler.syntax.parser import MAX_NESTING
from sciltl.core import dfa as dfa_mod
from sciltl.testing import fuzz

HOST = ("pomdp m { states a, b; actions go; observations o; T = identity; O = uniform; }\n"
        "pred p := b[a] > 0.5;\npred q := b[b] > 0.5;\n")


def pomdp(s: int | str, a: int | str, z: int | str, body: str = "") -> bytes:
    return f"states: {s}\nactions: {a}\nobservations: {z}\n{body}".encode()


YAML_PRODUCT = ("name: g\nvariables:\n{doms}states: product\nactions: [go]\nobservations: [o]\n"
                "initial: uniform\ntransitions: {{}}\nobservation: []\n")
YAML_BASE = ("name: m\nstates: [a, b]\nactions: [go]\nobservations: [o]\ninitial: uniform\n"
             "transitions:\n  go: {table}\nobservation:\n  go: [[a, o, 1], [b, o, 1]]\n")
DOUBLING = "def f0(x) = x;\n" + "".join(f"def f{i}(x) = f{i - 1}(x) + f{i - 1}(x);\n"
                                        for i in range(1, 41))

CASES = {
    # -- memory from tiny files: every size checked before allocation ---------------------------
    "pomdp 80000 states x 100 actions": (
        "pomdp", pomdp(80000, 100, 2, "T: * uniform\n"), r"MAX_TABLE_ENTRIES"),
    "pomdp 4,000,000 states, 1,000,000 observations": (
        "pomdp", pomdp(4000000, 1, 1000000), r"1,000,000 observations.*MAX_OBSERVATIONS"),
    "pomdp 10**20 states": ("pomdp", pomdp(10 ** 20, 1, 1), r"MAX_STATES"),
    "pomdp wildcard over 4000 x 4000": (
        "pomdp", pomdp(4000, 2, 1, "T: * : * : * 0.00025\n"), r"MAX_TABLE_ENTRIES"),
    "pomdp uniform matrix 4096 states": (
        "pomdp", pomdp(4096, 1, 1, "T: * uniform\n"), r"MAX_TABLE_ENTRIES"),
    "pomdp identity over 4,000,000 states": (
        "pomdp", pomdp(4000000, 1, 1, "T: * identity\n"), r"MAX_TABLE_ENTRIES"),
    "pomdp 4096 actions x 8193 states": (
        "pomdp", pomdp(8193, 4096, 2), r"33,558,528 rows of transitions.*MAX_ROWS"),
    "pomdp 4,194,305 states": (
        "pomdp", pomdp(4194305, 1, 1), r"4,194,305 states.*MAX_STATES"),
    # The observation table is stored by its non-zeros: what a wildcard, 'uniform' or
    # 'identity' sets is counted before it is set, and all the O: entries together.
    "pomdp O wildcard over 200,000 states x 100 observations": (
        "pomdp", pomdp(200000, 1, 100, "O: * : * : * 0.01\n"),
        r"this O: entry, expanded, has 20,000,000 entries.*MAX_TABLE_ENTRIES"),
    "pomdp O uniform rows past the table limit": (
        "pomdp", pomdp(1000000, 4, 5, "O: * : * uniform\n"), r"20,000,000 entries.*MAX_TABLE"),
    "pomdp O uniform matrix past the table limit": (
        "pomdp", pomdp(1000000, 4, 5, "O: * uniform\n"), r"20,000,000 entries.*MAX_TABLE"),
    # An identity sets one entry a row: past the table limit only past MAX_ROWS, said first.
    "pomdp O identity over 300 actions x 65,536 states": (
        "pomdp", pomdp(65536, 300, 65536, "O: * identity\n"),
        r"19,660,800 rows of transitions.*MAX_ROWS"),
    "pomdp O wildcard lines past the stored-entry limit": (
        "pomdp", pomdp(4000000, 2, 1, "O: * : * : * 0\n" * 5),
        r"would set 40,000,000 observation entries.*MAX_NONZEROS"),
    "pomdp 5000 actions": ("pomdp", pomdp(2, 5000, 1), r"MAX_ACTIONS"),
    "yaml range 0..10**12": (
        "yaml", YAML_PRODUCT.format(doms="  x: {min: 0, max: 1000000000000}\n").encode(),
        r"1,000,000,000,001 values.*MAX_STATES"),
    "yaml product of 8*10**9 states": (
        "yaml", YAML_PRODUCT.format(doms="".join(f"  {v}: {{min: 0, max: 2000}}\n"
                                                 for v in "xyz")).encode(),
        r"product' has 8,012,006,001 states.*MAX_STATES"),
    "inline var 0..10**10": (
        "sciltl", b"pomdp m { var x : 0..10000000000; action go { } observations o; "
                  b"observe { otherwise => o; } }\npred p := P(x == 0) > 0.5;\nspec s := F p;\n",
        r"10,000,000,001 values.*MAX_STATES"),
    "inline model past A*S rows": (
        "sciltl", b"pomdp m { var x : 0..2999999; " + b" ".join(
            f"action a{i} {{ }}".encode() for i in range(4)) + b" observations "
        + b", ".join(f"o{i}".encode() for i in range(20)) + b"; observe { otherwise => o0; } }\n"
        b"pred p := P(x == 0) > 0.5;\nspec s := F p;\n", r"12,000,000 rows.*MAX_ROWS"),
    # -- numbers --------------------------------------------------------------------------------
    "pomdp count of 5000 digits": (
        "pomdp", pomdp("9" * 5000, 1, 1), r"5,000-digit number of states.*MAX_STATES"),
    "pomdp index of 5000 digits": (
        "pomdp", pomdp(2, 1, 1, "T: 0 : " + "9" * 5000 + " : 0 1\n"), r"index 9+ is out of"),
    "pomdp full-width count": ("pomdp", pomdp("\uff12", 1, 1), r"expected a name"),
    "pomdp probability too large for a float": (
        "pomdp", pomdp(2, 1, 1, "T: 0 : 0 : 0 " + "9" * 400 + "\n"), r"inf is not a probab"),
    "yaml integer probability 10**400": (
        "yaml", YAML_BASE.format(table="[[a, a, 1" + "0" * 400 + "], [b, b, 1]]").encode(),
        r"expected a probability"),
    "yaml full-width digit in a packed table": (
        "yaml", YAML_BASE.format(table="|\n    0 0 1\n    1 \uff11 1").encode(),
        r"must be an index"),
    "reachable model over 2**62 combinations": (
        "sciltl", b"pomdp m reachable { var x, y, z, w : 0..1000000 = 0; action go "
                  b"{ x' = min(x + 1, 3); } observations o; observe { otherwise => o; } }\n"
                  b"pred p := P(x == 3) >= 1;\nspec s := F p;\n", r"MAX_PRODUCT"),
    # -- time: linear scanning, expansion counted as it grows -----------------------------------
    "pomdp 100 KB digit run": (
        "pomdp", pomdp(2, 1, 1, "T: 0 " + "1" * 100_000 + "x\n"), r"expected 2 numbers"),
    "doubling defs (2**40 calls)": (
        "sciltl", (HOST + DOUBLING + "pred r := b[a] > f40(1);\nspec s := F r;\n").encode(),
        r"MAX_EXPANSION"),
    # A chain of n distinct disjuncts: simplification's repeat check was O(n^3) (13 s at 667).
    "a disjunction of 800 temporal operands": (
        "sciltl", b"pomdp m { var x : 0..799; action go { } observations o; "
                  b"observe { otherwise => o; } }\n"
                  b"spec s := F (any k in 0..799: (P(x == k) > 0.9 & X P(x == k) > 0.5));\n",
        r"1600 propositions.*at most"),
    # -- paths ----------------------------------------------------------------------------------
    "a model file name past the file system's limit": (
        "sciltl", b'model "' + b"m" * 5000 + b'.POMDP";\npred p := b[0] > 0.5;\nspec s := F p;\n',
        r"cannot read model file .*m\.POMDP: File name too long"),
    "nested quantifiers (10**8 cases)": (
        "sciltl", (HOST + "pred r := " + "any i in 0..99: " * 4 + "b[a] > 0.5;\n"
                   "spec s := F r;\n").encode(), r"MAX_EXPANSION"),
}
DEPTH = {
    "&": lambda n: " & ".join(["F p"] * n),
    "or": lambda n: " or ".join(["F p"] * n),
    "->": lambda n: "(p -> " * n + "F q" + ")" * n,
    "X": lambda n: "X " * n + "p",
    "F": lambda n: "F " * n + "p",
    "U": lambda n: " U ".join(["p"] * n),
}
for op, make in DEPTH.items():
    for n in (340, 480):
        CASES[f"{n} nested {op}"] = ("sciltl", (HOST + f"spec s := {make(n)};\n").encode(),
                                     r"nested too deeply.*MAX_NESTING")


def test_refusals_after_the_checker_point_at_their_spec(tmp_path):
    """The DFA builders and the model loader know no source; their refusals carry the line."""
    from sciltl.compiler.frontend import compile_file
    from sciltl.errors import SciltlError
    for name in ("a disjunction of 800 temporal operands",
                 "a model file name past the file system's limit"):
        path = tmp_path / "spec.sciltl"
        path.write_bytes(CASES[name][1])
        with pytest.raises(SciltlError) as e:
            compile_file(path)
        spans = [d.span for d in e.value.diagnostics]
        assert spans and all(s is not None and s.line > 0 for s in spans), (name, spans)


@pytest.fixture(scope="module")
def runner():
    with fuzz.Runner() as r:
        yield r


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_input_is_a_clean_error_within_limits(runner, name):
    kind, data, pattern = CASES[name]
    ans = runner.run(kind, data)
    assert ans["outcome"] == "clean", f"{name}: {ans}"
    assert re.search(pattern, ans["error"]), f"{name}: {ans['error']!r} lacks {pattern!r}"
    assert ans["secs"] < 10 and ans["rss_mb"] < 2048, ans


def test_a_large_pomdp_within_the_limits_loads(runner):
    # One action, 1,048,576 states (the reader's limit of written transition entries,
    # MAX_TABLE_ENTRIES / 16), identity moves: inside every limit, so it must load, within the
    # time limit.
    from sciltl.formats.cassandra import MAX_WRITTEN
    ans = runner.run("pomdp", pomdp(MAX_WRITTEN, 1, 1, "T: 0 identity\nO: 0 uniform\n"))
    assert ans["outcome"] == "accepted", ans


def test_a_sparse_pomdp_past_the_old_dense_limit_loads():
    # 20,000 states x 4 actions x 100 observations (8,000,000 entries densely, past the old
    # limit of 4,194,304), one observation a row: it loads, and its memory is the non-zeros'.
    # A worker of its own: its peak memory is a high-water mark, which other inputs would set.
    body = "T: * identity\n" + "".join(f"O: {a} : * : {a} 1.0\n" for a in range(4))
    with fuzz.Runner() as r:
        ans = r.run("pomdp", pomdp(20000, 4, 100, body))
    assert ans["outcome"] == "accepted", ans
    assert ans["rss_mb"] < 64, ans      # the dense table alone was 64 MB


# -- depth: what the parser accepts, both backends build ------------------------------------------

def _deepest(make) -> str:
    """The deepest formula of this shape the parser accepts."""
    from sciltl.compiler.syntax.parser import parse
    from sciltl.errors import SciltlError
    n = MAX_NESTING
    while n > 0:
        text = HOST + f"spec s := {make(n)};\n"
        try:
            parse(text)
            return text
        except SciltlError:
            n -= 5
    raise AssertionError("nothing parses")


@pytest.mark.skipif(shutil.which("mona") is None, reason="MONA is not installed")
@pytest.mark.parametrize("op", ["&", "X", "U", "->"])
def test_both_backends_take_the_deepest_accepted_formula(op):
    text = _deepest(DEPTH[op])
    native = compile_text(text, None, "deep.sciltl", backend="native")
    mona = compile_text(text, None, "deep.sciltl", backend="mona")
    assert dfa_mod.equivalent(native.dfa, mona.dfa)


@pytest.mark.skipif(shutil.which("mona") is None, reason="MONA is not installed")
def test_mona_takes_bounded_eventually_past_ltlf2dfas_limit():
    # F[<=200] crashed inside ltlf2dfa's parser (k >= ~165): our own MONA text has no such limit.
    text = HOST + "spec s := F[<=200] p;\n"
    native = compile_text(text, None, "fk.sciltl", backend="native")
    mona = compile_text(text, None, "fk.sciltl", backend="mona")
    assert dfa_mod.equivalent(native.dfa, mona.dfa)


def test_mona_program_matches_ltlf2dfas_own():
    """Our MONA text is ltlf2dfa's encoding, line for line, where ltlf2dfa can build it."""
    from hypothesis import given, settings, strategies as st
    from sciltl.compiler.automata import mona
    from sciltl.core import ltl

    props = st.sampled_from([ltl.Prop("a"), ltl.Prop("b"), ltl.Const(True), ltl.Const(False)])
    unary = [ltl.Not, ltl.Next, ltl.WeakNext, ltl.Eventually, ltl.Always]
    binary = [ltl.And, ltl.Or, ltl.Until, ltl.Release]
    formulas = st.recursive(props, lambda kids: st.one_of(
        st.builds(lambda c, f: c(f), st.sampled_from(unary), kids),
        st.builds(lambda c, f, g: c(f, g), st.sampled_from(binary), kids, kids)), max_leaves=12)

    @settings(max_examples=150, deadline=None, derandomize=True, database=None)
    @given(formulas)
    def same(f):
        ours = [x for x in mona.mona_program(f, ["a", "b"]).splitlines()[1:]
                if not x.startswith("var2 P")]
        theirs = [x for x in mona.ltlf2dfa_program(f, ["a", "b"]).splitlines()[1:]
                  if not x.startswith("var2 P")]
        assert ours == theirs

    same()


def test_the_mona_text_is_bounded():
    from sciltl.compiler.automata import mona
    from sciltl.core import ltl
    from sciltl.errors import SciltlError
    f: ltl.Formula = ltl.Prop("a")
    for _ in range(40):          # the text doubles under each G
        f = ltl.Always(f)
    with pytest.raises(SciltlError, match="MAX_MONA_TEXT"):
        mona.mona_program(f, ["a"])
    assert build_dfa  # the backend entry point the program feeds
