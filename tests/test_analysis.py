"""What the language server says, without a server: a source's diagnostics, its declared
names, hover texts and definitions (``sciltl.tools.analysis``, which needs no pygls)."""
from __future__ import annotations

from pathlib import Path

import pytest

from sciltl.tools.analysis import analyze

ROOT = Path(__file__).resolve().parents[1]
TIGER = ROOT / "examples" / "tiger.sciltl"
DRONE = ROOT / "examples" / "drone.sciltl"


def _pos(text: str, needle: str, nth: int = 0, offset: int = 0) -> tuple[int, int]:
    """The 0-based (line, column) of the ``nth`` occurrence of ``needle`` in ``text``."""
    at = -1
    for _ in range(nth + 1):
        at = text.index(needle, at + 1)
    at += offset
    line = text.count("\n", 0, at)
    return line, at - (text.rfind("\n", 0, at) + 1)


def test_analysis_of_a_good_file():
    text = TIGER.read_text(encoding="utf-8")
    a = analyze(text, str(TIGER))
    assert a.diagnostics == [] and a.program is not None
    assert {"sure", "opened", "safe", "mission", "tiger", "listen", "tiger_left",
            "hear_left"} <= set(a.symbols)
    # `sure` used in the spec: its definition is the predicate's name.
    line, col = _pos(text, "U sure", offset=2)
    span = a.definition(line, col)
    decl_line, decl_col = _pos(text, "pred sure", offset=5)
    assert (span.line - 1, span.col - 1) == (decl_line, decl_col)
    hover, _ = a.hover(line, col)
    assert "pred sure   := b[tiger_left] > 0.95" in hover
    assert "2 linear atoms" in hover and "b[tiger_left] > 0.95" in hover


def test_analysis_hover_on_a_spec_variable_and_constant():
    text = DRONE.read_text(encoding="utf-8")
    a = analyze(text, str(DRONE))
    assert a.diagnostics == []
    h, _ = a.hover(*_pos(text, "spec mission", offset=5))
    assert "**co-safe**" in h and "NNF: `" in h and "F located" in h
    h, _ = a.hover(*_pos(text, "tx, ty : 0..N-1"))
    assert "variable `tx`" in h and "`0..3` (4 values)" in h
    h, _ = a.hover(*_pos(text, "N = 4"))
    assert "constant `N` = `4`" in h
    h, _ = a.hover(*_pos(text, "located :=", offset=2))
    assert "256 linear atoms" in h and "max of b[s] over 256 states > 0.9" in h  # 4**4 states
    # A def's use jumps to the def; a comment or a number is nothing.
    use = _pos(text, "corner(tx, ty)")
    assert a.definition(*use).line == _pos(text, "def corner")[0] + 1
    assert a.hover(*_pos(text, "grid size")) is None
    assert a.definition(*_pos(text, "0.9;")) is None


def test_analysis_of_a_broken_file_keeps_definitions_and_says_why():
    text = TIGER.read_text(encoding="utf-8").replace("spec listen_only := F sure;",
                                                     "spec listen_only := G sure;")
    a = analyze(text, "tiger.sciltl")
    assert a.program is None and a.diagnostics
    assert any("listen_only" in d.message for d in a.diagnostics)
    h, _ = a.hover(*_pos(text, "spec listen_only", offset=5))
    assert "**not accepted**" in h
    assert a.definition(*_pos(text, "U sure", offset=2)) is not None   # names still resolve


def test_analysis_of_a_syntax_error():
    a = analyze("pred p := b[s] > ;\n", "x.sciltl")
    assert len(a.diagnostics) == 1 and a.diagnostics[0].span.line == 1
    assert a.symbols == {} and a.hover(0, 5) is None


def test_analysis_of_a_parametric_predicate():
    text = ("pomdp m { var t : 0..2; actions a; observations o; init uniform;\n"
            "  action a { } observe { otherwise => o; } }\n"
            "pred found(k) := P(t == k) > 0.9;\n"
            "spec s := F found(2);\n")
    from sciltl.errors import SciltlError
    from sciltl.compiler.syntax.parser import parse

    try:
        parse(text, "p.sciltl")
    except SciltlError:
        pytest.skip("this grammar has no parametric predicates")
    a = analyze(text, "p.sciltl")
    assert a.diagnostics == [], [d.message for d in a.diagnostics]
    h, _ = a.hover(*_pos(text, "found(2)"))
    assert "predicate family `found(k)`" in h
    assert a.definition(*_pos(text, "found(2)")).line == 3


BAD = sorted(p for p in (ROOT / "tests" / "bad").glob("*.sciltl") if not p.name.startswith("_"))


@pytest.mark.parametrize("path", BAD, ids=lambda p: p.name)
def test_analysis_of_every_bad_input_reports_instead_of_raising(path):
    """What an editor may hold: every input of tests/bad gives diagnostics, never an exception,
    and each diagnostic in the file points inside its text."""
    text = path.read_bytes().decode("utf-8", errors="replace")
    a = analyze(text, str(path))
    assert a.diagnostics and a.program is None
    lines = text.splitlines() or [""]
    for d in a.diagnostics:
        if d.span is not None and d.span.file == str(path) and d.span.line > 0:
            assert 1 <= d.span.line <= len(lines) + 1, (d.message, d.span)


def test_completions():
    text = TIGER.read_text(encoding="utf-8")
    a = analyze(text, str(TIGER))
    line, col = _pos(text, "pred opened", offset=3)        # after `pre`
    assert ("pred", "keyword") in a.completions(line, col)
    line, col = _pos(text, "U sure", offset=3)            # after `s` of `sure`
    found = dict(a.completions(line, col))
    assert found["sure"] == "predicate" and found["safe"] == "predicate"
    assert found["states"] == "keyword" and found["spec"] == "keyword"
    assert "mission" not in found
