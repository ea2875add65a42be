"""Editor support: the Pygments lexer and the TextMate grammar agree with the lark grammar."""
from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from lark import Lark

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.sciltl"))
TM = ROOT / "editors" / "vscode" / "syntaxes" / "sciltl.tmLanguage.json"

pygments = pytest.importorskip("pygments", reason="the lexer needs Pygments (extra: docs)")


def _grammar_words() -> set[str]:
    """Every word the lark grammar reserves: its keyword literals (``"const"``) and the words
    inside its operator terminals (``QUANT: /(any|all)\\b/``, ``DID: /did(?=...)/``)."""
    lark = Lark((ROOT / "grammar" / "sciltl.lark").read_text(encoding="utf-8"),
                parser="lalr", start=["start", "expr_start"])
    words = set()
    for t in lark.terminals:
        if t.pattern.type == "str" and t.pattern.value.isalpha():
            words.add(t.pattern.value)
        elif t.pattern.type == "re" and t.name not in ("NAME", "PRIMED"):
            words.update(re.findall(r"(?<![\\a-z])[a-z]{2,}", t.pattern.value))
    return words


GRAMMAR_WORDS = _grammar_words()


def test_the_grammar_words_are_found():
    """A check of the extraction itself: declarations, model words and word operators."""
    assert {"const", "pomdp", "observe", "otherwise", "given", "any", "and", "not",
            "did"} <= GRAMMAR_WORDS
    assert "b" not in GRAMMAR_WORDS and "s" not in GRAMMAR_WORDS


def test_lexer_keywords_are_the_grammar_keywords():
    from sciltl.tools.keywords import KEYWORDS

    # `did` is lexed as a builtin (it is one only before `(`), the others as keywords.
    assert set(KEYWORDS) | {"did"} == GRAMMAR_WORDS


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_lexer_reads_every_example_without_errors(path):
    from pygments.token import Error

    from sciltl.tools.lexer import SciltlLexer

    text = path.read_text(encoding="utf-8")
    tokens = list(SciltlLexer().get_tokens(text))
    bad = [v for t, v in tokens if t in Error]
    assert not bad, f"{path.name}: error tokens {bad[:10]}"
    # The tokens cover the text (Pygments adds a final newline when there is none).
    assert "".join(v for _, v in tokens).rstrip("\n") == text.rstrip("\n")


def test_lexer_token_kinds():
    from pygments.token import Keyword, Name, Operator

    from sciltl.tools.lexer import SciltlLexer

    text = ("action X { }\npred p := b[s] > 0.5 and P(x' == 1) >= 1 and max(b[s], 1) > 0;\n"
            "spec m := F p U G[<=3] p;")
    kinds = {}
    for t, v in SciltlLexer().get_tokens(text):
        kinds.setdefault(v, t)      # the first occurrence of each text
    assert kinds["action"] in Keyword and kinds["X"] in Name.Label
    assert kinds["pred"] in Keyword.Declaration and kinds["p"] in Name.Function
    assert kinds["b"] in Name.Builtin and kinds["P"] in Name.Builtin
    assert kinds["x'"] in Name.Variable
    assert kinds["F"] in Operator.Word and kinds["U"] in Operator.Word
    assert kinds["G"] in Operator.Word and kinds["and"] in Operator.Word
    assert kinds["max"] in Name.Function


def test_pygments_finds_the_lexer_by_name_and_file_name():
    from pygments.lexers import get_lexer_by_name, get_lexer_for_filename
    from pygments.util import ClassNotFound

    try:
        lexer = get_lexer_by_name("sciltl")
    except ClassNotFound:
        pytest.skip("the sciltl Pygments entry point is not installed (pip install -e . again)")
    assert type(lexer).__name__ == "SciltlLexer"
    assert type(get_lexer_for_filename("drone.sciltl")).__name__ == "SciltlLexer"


# ---- TextMate grammar -------------------------------------------------------------------------

def _tm_patterns(node) -> list[dict]:
    out = []
    if isinstance(node, dict):
        if "match" in node or "begin" in node:
            out.append(node)
        for v in node.values():
            out.extend(_tm_patterns(v))
    elif isinstance(node, list):
        for v in node:
            out.extend(_tm_patterns(v))
    return out


def test_vscode_extension_files_are_valid_json():
    for name in ("package.json", "language-configuration.json", "syntaxes/sciltl.tmLanguage.json"):
        json.loads((ROOT / "editors" / "vscode" / name).read_text(encoding="utf-8"))
    pkg = json.loads((ROOT / "editors" / "vscode" / "package.json").read_text(encoding="utf-8"))
    grammar = pkg["contributes"]["grammars"][0]
    assert (ROOT / "editors" / "vscode" / grammar["path"]).resolve() == TM.resolve()
    assert json.loads(TM.read_text(encoding="utf-8"))["scopeName"] == grammar["scopeName"]


def test_textmate_keywords_are_the_grammar_keywords():
    """The words of the grammar's alternations ``\\b(a|b|...)\\b`` in keyword, storage and
    operator scopes are exactly the lark grammar's keywords."""
    tm = json.loads(TM.read_text(encoding="utf-8"))
    words: set[str] = set()
    for p in _tm_patterns(tm["repository"]):
        words.update(w for group in re.findall(r"\\b\(([A-Za-z|]+)\)", p.get("match", ""))
                     for w in group.split("|") if len(w) > 1)
    want = GRAMMAR_WORDS
    assert words == want, f"missing: {sorted(want - words)}, extra: {sorted(words - want)}"


def test_textmate_regexes_compile_and_match_the_examples():
    """Every pattern compiles (Python's ``re`` reads this Oniguruma subset), and the keyword
    rules match keywords in the examples but not inside longer names."""
    tm = json.loads(TM.read_text(encoding="utf-8"))
    regexes = []
    for p in _tm_patterns(tm):
        for key in ("match", "begin", "end"):
            if key in p:
                regexes.append((p.get("name", key), re.compile(p[key], re.M)))
    assert regexes
    kw = next(r for n, r in regexes if n == "keyword.other.sciltl")
    assert kw.search("  observe after move {") and not kw.search("observed stepping")
    temporal = next(r for n, r in regexes if n == "keyword.operator.temporal.sciltl")
    assert [m.group() for m in temporal.finditer("F p & G[<=3] q U r; x' Fx X")] == \
        ["F", "G", "U", "X"]
