"""A Pygments lexer for ``.sciltl`` files (registered as the ``sciltl`` Pygments lexer).

    from pygments import highlight
    from pygments.formatters import HtmlFormatter
    from sciltl.tools.lexer import SciltlLexer
    html = highlight(open("examples/tiger.sciltl").read(), SciltlLexer(), HtmlFormatter())

The token rules follow ``grammar/sciltl.lark``: its keywords are those of
``sciltl.tools.keywords`` (the tests check them against the grammar), and the single letters
``X F G U R W`` are temporal operators only where the grammar reads them so (not followed by a
name character), ``b``/``E`` before ``[``, ``P``/``did`` before ``(`` and ``T``/``O`` before
``=`` are the builtin belief, expectation, probability, action and table forms; any other name
before ``(`` is a call.
"""
from __future__ import annotations

from pygments.lexer import RegexLexer, bygroups, words
from pygments.token import (Comment, Keyword, Name, Number, Operator, Punctuation, String,
                            Whitespace)

from sciltl.tools.keywords import (CONSTANTS, DECLARATIONS, EXPR_KEYWORDS, MODEL_KEYWORDS,
                                   WORD_OPERATORS)

_NAME = r"[A-Za-z_][A-Za-z0-9_]*"


class SciltlLexer(RegexLexer):
    """Pygments lexer for the sc-iLTL specification language."""

    name = "sciltl"
    aliases = ["sciltl", "sc-iltl"]
    filenames = ["*.sciltl"]
    mimetypes = ["text/x-sciltl"]

    tokens = {
        "root": [
            (r"\s+", Whitespace),
            (r"//[^\n]*", Comment.Single),
            (r"/\*(.|\n)*?\*/", Comment.Multiline),
            (r'"[^"\n]*"', String.Double),
            # Declarations name what they declare: give the name its own token.
            (r"(const)(\s+)(" + _NAME + ")", bygroups(Keyword.Declaration, Whitespace,
                                                   Name.Constant)),
            (r"(def|pred|spec)(\s+)(" + _NAME + ")", bygroups(Keyword.Declaration, Whitespace,
                                                          Name.Function)),
            (r"(pomdp)(\s+)(" + _NAME + ")", bygroups(Keyword.Declaration, Whitespace,
                                                   Name.Class)),
            (r"(action)(\s+)(" + _NAME + ")", bygroups(Keyword, Whitespace, Name.Label)),
            (words(DECLARATIONS, suffix=r"\b"), Keyword.Declaration),
            (words(MODEL_KEYWORDS + EXPR_KEYWORDS, suffix=r"\b"), Keyword),
            (words(CONSTANTS, suffix=r"\b"), Keyword.Constant),
            (words(WORD_OPERATORS, suffix=r"\b"), Operator.Word),
            # The grammar's lookaheads: `b[`, `E[`, `P(`, `did(`, `T =`, `O =`.
            (r"(b|E)(?=\s*\[)", Name.Builtin),
            (r"(P|did)(?=\s*\()", Name.Builtin),
            (r"[TO](?=\s*=[^=])", Name.Builtin),
            (r"[XFGURW](?![A-Za-z0-9_'])", Operator.Word),
            # A call: a def or a builtin (min, max, abs, div, ...); not listed, so that the
            # lexer need not follow the checker's list of builtins.
            (_NAME + r"(?=\s*\()", Name.Function),
            (_NAME + "'", Name.Variable),       # x': the next state's value
            (_NAME, Name),
            (r"(\d+\.\d+|\.\d+|\d+)[eE][+-]?\d+", Number.Float),
            (r"\d+\.\d+|\.\d+", Number.Float),
            (r"\d+", Number.Integer),
            (r":=|<->|->|=>|==|!=|<=|>=|\.\.|[<>=!&|+\-*/%~]", Operator),
            (r"[;,:()\[\]{}]", Punctuation),
        ],
    }
