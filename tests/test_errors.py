"""One test per class of user error: the exact message, where it points, and the caret."""
from __future__ import annotations

import pytest

from sciltl.cli import main

BASE = """pomdp m {
  var x : 0..3 = 0;
  action up { x' = min(x + 1, 3); }
  observations none;
  observe { otherwise => none; }
}
pred done := P(x == 3) >= 1;
"""
ONE = "observations none; observe { otherwise => none; } }\nspec s := F P(x == 3) >= 1;"
EXPLICIT = "pomdp m { states a, c; actions go; observations o; init uniform; "

CASES = [
    # (id, source, line, col, message)
    ("syntax", BASE + "spec s := F (done;", 8, 18,
     "syntax error: unexpected ';' (expected ')', ',')"),
    ("bad character", "pomdp m { var x : 0..3 = 0 @ }", 1, 28, "unexpected character '@'"),
    ("end of input", "pomdp m { var x : 0..3 = 0;", 1, 28, "syntax error: unexpected end of input"),
    ("unknown name", BASE + "spec s := F dne;", 8, 13, "unknown name `dne`; did you mean `done`?"),
    ("duplicate name", BASE + "pred done := P(x == 2) >= 1;\nspec s := F done;", 8, 6,
     "`done` is declared twice (first at line 7)"),
    ("type error", BASE + "spec s := F (done & 3);", 8, 21,
     "the operands of `&` must be booleans or formulas, not an integer"),
    ("value out of range", "pomdp m { var x : 0..3 = 0; action up { x' = x + 1; } " + ONE, 1, 46,
     "`x'` = 4 is outside its range 0..3 under `up` in state (x=3)"),
    ("probabilities do not sum to 1",
     "pomdp m { var x : 0..3 = 0; action up { x' ~ {0.5: min(x+1, 3), 0.4: x}; } " + ONE, 1, 46,
     "the probabilities of this choice under `up` sum to 0.9, not 1, in state (x=0)"),
    ("negative probability",
     "pomdp m { var x : 0..3 = 0; action up { x' ~ {1.5: min(x+1, 3), -0.5: x}; } " + ONE, 1, 65,
     "negative probability -0.5 under `up` in state (x=0)"),
    ("table row does not sum to 1", EXPLICIT + "T = [[0.5, 0.4], [0, 1]]; O = uniform; }\n"
     "spec s := F b[a] > 0.5;", 1, 72, "row 1 of `T` (state `a`) sums to 0.9, not 1"),
    ("table shape", EXPLICIT + "T = [[0.5, 0.5]]; O = uniform; }\nspec s := F b[a] > 0.5;", 1, 66,
     "`T` needs 2 rows (one per state), not 1"),
    ("initial weights do not sum to 1",
     "pomdp m { states a, c; actions go; observations o; init {a: 0.5, c: 0.4} T = identity; "
     "O = uniform; }\nspec s := F b[a] > 0.5;", 1, 52,
     "the initial probabilities sum to 0.9, not 1"),
    ("empty initial distribution",
     "pomdp m { var x : 0..3; init uniform where x > 5; action up { x' = x; } " + ONE, 1, 25,
     "the initial distribution is empty: no state satisfies the initial condition"),
    ("no observation for a state",
     "pomdp m { var x : 0..3 = 0; action up { x' = min(x+1,3); } observations none, some; "
     "observe { when x > 1 => some; } }\nspec s := F P(x == 3) >= 1;", 1, 85,
     "no case of this `observe` applies to state (x=0) (add `otherwise => ...`)"),
    ("nonlinear predicate",
     EXPLICIT + "T = identity; O = uniform; }\npred bad := b[a] * b[c] > 0.1;\nspec s := F bad;",
     2, 13,
     "this product of two belief terms is not linear in the belief: an atom must have the form "
     "p·b ⋈ c"),
    ("G is not co-safe", BASE + "spec s := F done & G !done;", 8, 20,
     "spec `s`: G (always) is not co-safe: its satisfaction can never be seen on a finite "
     "prefix, so no finite run proves it"),
    ("negated F is G", BASE + "spec s := !F done;", 8, 11,
     "spec `s`: `!F done` is `G !done`, and G (always) is not co-safe: its satisfaction can "
     "never be seen on a finite prefix, so no finite run proves it"),
    ("R is not co-safe", BASE + "spec s := done R !done;", 8, 11,
     "spec `s`: R (release) is not co-safe: its satisfaction can never be seen on a finite "
     "prefix, so no finite run proves it"),
    ("W is not co-safe", BASE + "spec s := done W !done;", 8, 11,
     "spec `s`: W (weak until) is not co-safe: its satisfaction can never be seen on a finite "
     "prefix, so no finite run proves it"),
    ("negated until", BASE + "spec s := !(done U !done);", 8, 11,
     "spec `s`: `!(done U !done)` is `!done R done`, and R (release) is not co-safe: its "
     "satisfaction can never be seen on a finite prefix, so no finite run proves it"),
    ("F on the left of an implication", BASE + "spec s := F done -> F !done;", 8, 11,
     "spec `s`: under a negation, `F done` becomes `G !done`, and G (always) is not co-safe: its "
     "satisfaction can never be seen on a finite prefix, so no finite run proves it"),
    ("temporal operator in a predicate", BASE + "pred q := F done;\nspec s := F q;", 8, 11,
     "`F` is a temporal operator: it can only be used in a spec, not in predicate `q`"),
    ("hidden state in a spec", BASE + "spec s := F x == 3;", 8, 13,
     "`x` is a state variable: a predicate speaks of the belief, e.g. `P(x == ...) >= 1` "
     "or `E[x] > ...`"),
    ("next value outside a choice",
     "pomdp m { var x : 0..3 = 0; action up { x' = x' + 1; } " + ONE, 1, 46,
     "`x'` (a next value) can only be used in the `where` of a random choice that assigns it"),
    ("recursive def", "def f(n) = f(n) + 1;\n" + BASE + "spec s := F P(x == f(1)) >= 1;", 1, 12,
     "`f` calls itself (f -> f): defs cannot be recursive"),
    ("mutually recursive defs", "def f(n) = g(n);\ndef g(n) = f(n) + 1;\n" + BASE +
     "spec s := F P(x == f(1)) >= 1;", 2, 12, "`f` calls itself (f -> g -> f): defs cannot be "
     "recursive"),
    ("cyclic constants", "const A = B + 1; const B = A;\n" + BASE + "spec s := F done;", 1, 7,
     "constant `A` depends on itself (A -> B -> A)"),
    ("no model", "pred a := true;", 1, 1,
     "no model: declare `pomdp NAME { ... }` or `model \"file.yaml\";`, or pass --model"),
    ("wrong arity", "def f(a, b) = a + b;\n" + BASE + "spec s := F P(x == f(1)) >= 1;", 9, 20,
     "`f` takes 2 arguments, not 1"),
    ("enum compared with a number",
     "pomdp m { var d : {l, r}; action go { } observations o; observe { otherwise => o; } }\n"
     "spec s := F P(d == 1) > 0.5;", 2, 15, "cannot compare an enumeration value with an integer"),
    ("missing observation function",
     "pomdp m { var x : 0..1; action go { } observations o; }\nspec s := F P(x == 1) > 0.5;", 1,
     25, "no observation function for action `go`: add an `observe` block or `O = ...`"),
    ("model file not found", 'model "nope.yaml";\npred a := true;', 1, 1,
     "model file not found: "),
]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_error_message_and_caret(case, tmp_path, capsys):
    _, src, line, col, message = case
    f = tmp_path / "spec.sciltl"
    f.write_text(src + "\n")
    assert main(["check", str(f)]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err
    first, *rest = err.splitlines()
    assert first.startswith(f"{f}:{line}:{col}: error: {message}"), first
    src_line = src.splitlines()[line - 1]
    assert rest[0] == "    " + src_line
    assert rest[1].index("^") == 4 + col - 1


def test_several_independent_errors_are_reported_together(tmp_path, capsys):
    f = tmp_path / "many.sciltl"
    f.write_text(BASE + "spec s1 := G done;\nspec s2 := F nope;\nspec s3 := F (done & 1);\n")
    assert main(["check", str(f)]) == 1
    err = capsys.readouterr().err
    heads = [ln for ln in err.splitlines() if ": error: " in ln]
    assert [h.split(": error:")[0] for h in heads] == [f"{f}:8:12", f"{f}:9:14", f"{f}:10:22"]
    assert err.rstrip().endswith("3 errors")


def test_unknown_set_constant(tmp_path, capsys):
    f = tmp_path / "s.sciltl"
    f.write_text(BASE + "spec s := F done;\n")
    assert main(["check", str(f), "--set", "Q=3"]) == 2   # the command line is wrong: usage
    assert "--set Q=3: the file declares no constant `Q`" in capsys.readouterr().err


def test_missing_file(capsys):
    assert main(["check", "/nonexistent/x.sciltl"]) == 1
    assert "no such file" in capsys.readouterr().err


def test_model_errors_do_not_enumerate_when_names_are_wrong(tmp_path, capsys):
    """A type error in a 2^40-state model is found on the probe state, before any enumeration."""
    f = tmp_path / "big.sciltl"
    f.write_text("pomdp m { var a, b, c, d : 0..1023; action go { a' = a + true; } "
                 "observations o; observe { otherwise => o; } }\nspec s := F P(a == 1) > 0.5;\n")
    assert main(["check", str(f)]) == 1
    err = capsys.readouterr().err
    assert "has 1099511627776 states, more than the limit" in err


def test_model_and_predicate_errors_are_reported_together(tmp_path, capsys):
    f = tmp_path / "both.sciltl"
    f.write_text("pomdp m {\n  var x : 0..3 = 0;\n  action up { x' = x + 1; }\n"
                 "  observations none;\n  observe { otherwise => none; }\n}\n"
                 "pred done := P(y == 1) > 0;\nspec s := F P(x == 3) >= 1 & G P(x == 0) >= 1;\n")
    assert main(["check", str(f)]) == 1
    heads = [ln for ln in capsys.readouterr().err.splitlines() if ": error: " in ln]
    assert [h.split(": error: ")[1].split(" ")[0] for h in heads] == ["`x'`", "unknown", "spec"]
    assert heads[0].startswith(f"{f}:3:20:") and heads[1].startswith(f"{f}:7:16:")
    assert heads[2].startswith(f"{f}:8:30:")
