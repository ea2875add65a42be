"""Parse .sciltl text into the AST (``sciltl.compiler.syntax.ast``) with the lark grammar.

The grammar ships inside the package (``sciltl/grammar/sciltl.lark`` in a wheel); in a source
checkout it is read from the top-level ``grammar/`` folder. Every failure a user can cause comes
out as ``SciltlError`` with a span.
"""
from __future__ import annotations

import dataclasses
import functools
import hashlib
import os
import re
import sys
import tempfile
from importlib import resources
from pathlib import Path

import lark
from lark import Lark, Token, Transformer, v_args

from sciltl.compiler.syntax import ast as A
from sciltl.core.paths import user_cache
from sciltl.errors import SciltlError, Span, read_text

_NOT = {"!": "!", "not": "!"}
_BIN = {"and": "&", "&": "&", "or": "|", "|": "|"}
_TOKEN_TEXT = {
    "SEMICOLON": "';'", "LBRACE": "'{'", "RBRACE": "'}'", "LPAR": "'('", "RPAR": "')'",
    "LSQB": "'['", "RSQB": "']'", "COMMA": "','", "COLON": "':'", "EQUAL": "'='",
    "NAME": "a name", "NUMBER": "a number", "STRING": "a string", "PRIMED": "a primed name (x')",
    "CMPOP": "a comparison", "ADDOP": "'+' or '-'", "MULOP": "'*', '/' or '%'",
    "TEMPORAL": "X, F or G", "UNTIL": "U, R or W", "NOT": "'!'", "AND": "'&'", "OR": "'|'",
    "QUANT": "'any' or 'all'", "TABLE": "T or O", "__ANON_0": "':='", "$END": "end of input",
}


def grammar_text() -> str:
    """The grammar, from the installed package or, in a source checkout, from ``grammar/``."""
    try:
        res = resources.files("sciltl").joinpath("grammar/sciltl.lark")
        if res.is_file():
            return res.read_text(encoding="utf-8")
    except (FileNotFoundError, ModuleNotFoundError):
        pass
    src = Path(__file__).resolve().parents[3] / "grammar" / "sciltl.lark"
    return src.read_text(encoding="utf-8")


_OPTIONS = dict(parser="lalr", propagate_positions=True, maybe_placeholders=True,
                lexer="contextual", start=["start", "expr_start"])


def _cache_path(text: str) -> Path | None:
    """Where the built parser is kept between processes: the user's own cache folder
    (``$XDG_CACHE_HOME/sciltl``, else ``~/.cache/sciltl``), named by a hash of everything the
    tables depend on, so a changed grammar or library never loads stale tables. None when
    ``SCILTL_NO_CACHE`` is set."""
    if os.environ.get("SCILTL_NO_CACHE"):
        return None
    key = hashlib.sha256(repr((text, sorted(_OPTIONS.items()), lark.__version__,
                               sys.version_info[:2])).encode()).hexdigest()[:20]
    return Path(user_cache(f"parser-{key}.lark"))


@functools.lru_cache(maxsize=1)
def _parser() -> Lark:
    # Building the LALR tables takes about 0.4 s of every process that parses; loading them
    # takes a few ms. The cache is only ever an optimisation: any failure reading or writing
    # it (missing, torn, unwritable, read-only home) falls back to building.
    text = grammar_text()
    path = _cache_path(text)
    if path is not None:
        try:
            with open(path, "rb") as f:
                return Lark.load(f)
        except Exception:
            pass
    p = Lark(text, **_OPTIONS)  # type: ignore[arg-type]
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            # Written aside and renamed: a process reading meanwhile sees the old or the new.
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".parser-")
            try:
                with os.fdopen(fd, "wb") as f:
                    p.save(f)
                os.replace(tmp, path)
            finally:
                if os.path.exists(tmp):
                    os.unlink(tmp)
        except OSError:
            pass
    return p


@functools.lru_cache(maxsize=1)
def _literal_terminals() -> dict[str, str]:
    """Terminal name -> its text, for the terminals lark names itself (``__ANON_5`` is ``<=``),
    so that no internal name reaches a message."""
    out = {}
    for t in _parser().terminals:
        if t.pattern.type == "str":
            out[t.name] = t.pattern.value
    return out


def _span(file: str, meta) -> Span | None:
    if getattr(meta, "empty", True):
        return None
    return Span(file, meta.line, meta.column, meta.end_line, meta.end_column)


def _tok_span(file: str, tok: Token) -> Span:
    # Tokens the parser made always carry a position; lark types them as optional.
    line, col = tok.line or 1, tok.column or 1
    return Span(file, line, col, tok.end_line or line, tok.end_column or col + len(tok))


@v_args(meta=True)
class _Build(Transformer):
    """Builds AST nodes bottom-up; each node gets the span lark tracked for its rule."""

    def __init__(self, file: str):
        super().__init__()
        self.file = file

    def _s(self, meta) -> Span | None:
        return _span(self.file, meta)

    def _t(self, tok: Token) -> Span:
        return _tok_span(self.file, tok)

    # declarations
    def start(self, meta, decls):
        return A.Program(tuple(decls), file=self.file, span=self._s(meta))

    def const_decl(self, meta, ch):
        return A.ConstDecl(str(ch[0]), ch[1], span=self._s(meta), name_span=self._t(ch[0]))

    def def_decl(self, meta, ch):
        params = tuple(ch[1]) if ch[1] is not None else ()
        return A.DefDecl(str(ch[0]), params, ch[2], span=self._s(meta), name_span=self._t(ch[0]))

    def params(self, meta, ch):
        return [str(t) for t in ch]

    def model_ref(self, meta, ch):
        return A.ModelRef(str(ch[0])[1:-1], span=self._s(meta))

    def pred_decl(self, meta, ch):
        params = tuple(ch[1]) if ch[1] is not None else None
        return A.PredDecl(str(ch[0]), ch[2], span=self._s(meta), name_span=self._t(ch[0]),
                          params=params)

    def spec_decl(self, meta, ch):
        return A.SpecDecl(str(ch[0]), ch[1], span=self._s(meta), name_span=self._t(ch[0]))

    def pomdp_decl(self, meta, ch):
        return A.PomdpDecl(str(ch[0]), tuple(ch[1:]), span=self._s(meta), name_span=self._t(ch[0]))

    def pomdp_reachable(self, meta, ch):
        return A.PomdpDecl(str(ch[0]), tuple(ch[1:]), True, span=self._s(meta),
                           name_span=self._t(ch[0]))

    # model items
    def names(self, meta, ch):
        return ch  # tokens; consumers keep their spans

    def var_decl(self, meta, ch):
        toks = ch[0]
        return A.VarDecl(tuple(str(t) for t in toks), ch[1], ch[2], span=self._s(meta),
                         name_spans=tuple(self._t(t) for t in toks))

    def range_domain(self, meta, ch):
        return A.RangeDomain(ch[0], ch[1], span=self._s(meta))

    def enum_domain(self, meta, ch):
        toks = ch[0]
        return A.EnumDomain(tuple(str(t) for t in toks), span=self._s(meta),
                            name_spans=tuple(self._t(t) for t in toks))

    def _names_decl(self, kind, meta, ch):
        toks = ch[0]
        return A.NamesDecl(kind, tuple(str(t) for t in toks), span=self._s(meta),
                           name_spans=tuple(self._t(t) for t in toks))

    def states_decl(self, meta, ch):
        return self._names_decl("states", meta, ch)

    def actions_decl(self, meta, ch):
        return self._names_decl("actions", meta, ch)

    def obs_decl(self, meta, ch):
        return self._names_decl("observations", meta, ch)

    def init_uniform(self, meta, ch):
        return A.InitUniform(ch[0], span=self._s(meta))

    def init_expr(self, meta, ch):
        return A.InitExpr(ch[0], ch[1], span=self._s(meta))

    def obs_range(self, meta, ch):
        return A.ObsRange(ch[0], ch[1], span=self._s(meta))

    def init_weights(self, meta, ch):
        return A.InitWeights(tuple(ch), span=self._s(meta))

    def weight_entry(self, meta, ch):
        return (ch[0], ch[1])

    def action_decl(self, meta, ch):
        return A.ActionDecl(str(ch[0]), ch[2], tuple(ch[3:]), span=self._s(meta),
                            name_span=self._t(ch[0]), family=ch[1])

    def action_family(self, meta, ch):
        return (str(ch[0]), ch[1], ch[2])

    def after_names(self, meta, ch):
        return ch

    def after_name(self, meta, ch):
        return (ch[0], ch[1])

    def every_decl(self, meta, ch):
        return A.EveryStep(tuple(ch), span=self._s(meta))

    def assign_det(self, meta, ch):
        return A.Assign(ch[0], ch[1], False, span=self._s(meta))

    def assign_random(self, meta, ch):
        return A.Assign(ch[0], ch[1], True, span=self._s(meta))

    def target_one(self, meta, ch):
        return (str(ch[0])[:-1],)

    def target_tuple(self, meta, ch):
        return tuple(str(t)[:-1] for t in ch)

    def uniform_choice(self, meta, ch):
        *items, where = ch
        return A.UniformChoice(tuple(items), where, span=self._s(meta))

    def choice_item(self, meta, ch):
        return (ch[0], ch[1])

    def weighted_choice(self, meta, ch):
        return A.WeightedChoice(tuple(ch), span=self._s(meta))

    def weighted(self, meta, ch):
        return (ch[0], ch[1])

    def table_stmt(self, meta, ch):
        kind, rows = ch[1]
        return A.Table(str(ch[0]), kind, rows, span=self._s(meta))

    def table_identity(self, meta, ch):
        return ("identity", ())

    def table_uniform(self, meta, ch):
        return ("uniform", ())

    def table_matrix(self, meta, ch):
        return ("matrix", tuple(ch))

    def row(self, meta, ch):
        return tuple(ch)

    def observe_decl(self, meta, ch):
        entries = ch[0] if ch[0] is not None else []
        return A.Observe(tuple(str(t) for t, _ in entries), tuple(ch[1:]), span=self._s(meta),
                         after_spans=tuple(self._t(t) for t, _ in entries),
                         # () when no name has an index: the same tree as code builds it
                         after_index=tuple(i for _, i in entries)
                         if any(i is not None for _, i in entries) else ())

    def obs_when(self, meta, ch):
        return A.ObsCase(ch[0], ch[1], span=self._s(meta))

    def obs_otherwise(self, meta, ch):
        return A.ObsCase(None, ch[0], span=self._s(meta))

    # expressions
    def if_expr(self, meta, ch):
        return A.IfExpr(ch[0], ch[1], ch[2], span=self._s(meta))

    def quant(self, meta, ch):
        return A.Quant(str(ch[0]), str(ch[1]), ch[2], ch[3], ch[4], span=self._s(meta))

    def qrange(self, meta, ch):
        return A.RangeDomain(ch[0], ch[1], span=self._s(meta))

    def qlist(self, meta, ch):
        return A.ListDomain(tuple(ch), span=self._s(meta))

    def iff_op(self, meta, ch):
        return A.Binary("<->", ch[0], ch[1], span=self._s(meta))

    def implies_op(self, meta, ch):
        return A.Binary("->", ch[0], ch[1], span=self._s(meta))

    def or_op(self, meta, ch):
        return A.Binary("|", ch[0], ch[2], span=self._s(meta))

    def and_op(self, meta, ch):
        return A.Binary("&", ch[0], ch[2], span=self._s(meta))

    def until_op(self, meta, ch):
        return A.Binary(str(ch[1]), ch[0], ch[2], span=self._s(meta))

    def not_op(self, meta, ch):
        return A.Unary("!", ch[1], span=self._s(meta))

    def temporal_op(self, meta, ch):
        return A.Unary(str(ch[0]), ch[1], span=self._s(meta))

    def expr_start(self, meta, ch):
        return ch[0]

    def bounded_op(self, meta, ch):
        return A.Bounded(ch[1], ch[2], op=str(ch[0]), span=self._s(meta))

    def next_k_op(self, meta, ch):
        return A.Bounded(ch[1], ch[2], op="X", span=self._s(meta))

    def bounded_until_op(self, meta, ch):
        return A.BoundedUntil(ch[2], ch[0], ch[3], span=self._s(meta))

    def compare(self, meta, ch):
        return A.Compare(tuple(str(t) for t in ch[1::2]), tuple(ch[0::2]), span=self._s(meta))

    def binop(self, meta, ch):
        return A.Binary(str(ch[1]), ch[0], ch[2], span=self._s(meta))

    def neg(self, meta, ch):
        return A.Unary("-", ch[0], span=self._s(meta))

    def number(self, meta, ch):
        return A.Num(str(ch[0]), span=self._s(meta))

    def true(self, meta, ch):
        return A.Bool(True, span=self._s(meta))

    def false(self, meta, ch):
        return A.Bool(False, span=self._s(meta))

    def name(self, meta, ch):
        return A.Name(str(ch[0]), span=self._s(meta))

    def primed(self, meta, ch):
        return A.Primed(str(ch[0])[:-1], span=self._s(meta))

    def call(self, meta, ch):
        args = tuple(ch[1]) if ch[1] is not None else ()
        return A.Call(str(ch[0]), args, span=self._s(meta))

    def args(self, meta, ch):
        return list(ch)

    def tuple(self, meta, ch):
        return A.Tuple(tuple(ch), span=self._s(meta))

    def prob_given(self, meta, ch):
        return A.ProbOf(ch[1], given=ch[2], span=self._s(meta))

    def string(self, meta, ch):
        return A.Str(str(ch[0])[1:-1], span=self._s(meta))

    def did(self, meta, ch):
        return A.Did(str(ch[1]), ch[2], span=self._s(meta), name_span=self._t(ch[1]))

    def belief(self, meta, ch):
        return A.BeliefOf(ch[1], span=self._s(meta))

    def prob(self, meta, ch):
        return A.ProbOf(ch[1], span=self._s(meta))

    def expect(self, meta, ch):
        return A.ExpectOf(ch[1], span=self._s(meta))


_COMMENT = re.compile(r"//[^\n]*|/\*(?:.|\n)*?\*/")


def _describe(tok) -> str:
    if tok is None or getattr(tok, "type", None) == "$END":
        return "end of input"
    return repr(str(tok))


def _token_text(name: str) -> str:
    """How a message shows a terminal: its text or a description, never lark's own name."""
    if name in _TOKEN_TEXT:
        return _TOKEN_TEXT[name]
    lit = _literal_terminals().get(name)
    if lit is not None:
        return repr(lit)
    if name.isupper() and not name.startswith("__"):
        return f"'{name.lower()}'"
    return "a token"


def _expected(names) -> str:
    pretty = sorted({_token_text(n) for n in names})
    if len(pretty) > 8:
        return ""
    return " (expected " + ", ".join(pretty) + ")"


def _syntax_error(file: str, text: str, err: lark.exceptions.UnexpectedInput) -> SciltlError:
    line = getattr(err, "line", None) or 1
    col = getattr(err, "column", None) or 1
    if isinstance(err, lark.exceptions.UnexpectedCharacters):
        pos = err.pos_in_stream
        ch = text[pos] if pos is not None and 0 <= pos < len(text) else "?"
        msg = f"unexpected character {ch!r}"
        end = col + 1
    elif isinstance(err, lark.exceptions.UnexpectedEOF):
        lines = text.splitlines() or [""]
        line, col = len(lines), len(lines[-1]) + 1
        msg = "unexpected end of input" + _expected(err.expected)
        end = col + 1
    else:
        # UnexpectedToken (the one other kind lark raises) has these; the base class does not.
        tok = getattr(err, "token", None)
        expected = getattr(err, "expected", ())
        if tok is None or getattr(tok, "type", None) == "$END":
            lines = text.splitlines() or [""]
            line, col = len(lines), len(lines[-1]) + 1
            end = col + 1
        else:
            end = (tok.end_column or col + 1) if (tok.end_line or line) == line else col + 1
        msg = f"syntax error: unexpected {_describe(tok)}" + _expected(expected)
        prev = _previous_token_end(text, getattr(tok, "start_pos", None))
        if "SEMICOLON" in expected and prev is not None and prev[0] < line:
            # A `;` forgotten at the end of a line: point there, not at the next declaration.
            pline, pcol = prev
            return SciltlError(f"syntax error: missing ';' (found {_describe(tok)} on line "
                               f"{line})", Span(file, pline, pcol, pline, pcol + 1))
    return SciltlError(msg, Span(file, line, col, line, max(end, col + 1)))


def _previous_token_end(text: str, pos: int | None) -> tuple[int, int] | None:
    """(line, column) just after the last non-blank, non-comment text before offset ``pos``."""
    if pos is None:
        return None
    # Blank out comments so that the text before ``pos`` ends with the previous token.
    head = _COMMENT.sub(lambda m: " " * len(m.group(0)), text[:pos]).rstrip()
    if not head:
        return None
    line = head.count("\n") + 1
    col = len(head) - (head.rfind("\n") + 1) + 1
    return line, col


# Levels of syntax a file may nest (an operator, a parenthesis, a declaration each count one).
# Every later pass (the checker, desugaring, NNF, both automaton backends) is checked to handle
# this depth (tests/test_reliability_depth.py); deeper input is refused here, where it is cheap.
MAX_NESTING = 200


def _check_nesting(prog: A.Program, file: str) -> None:
    """Refuse a tree deeper than MAX_NESTING, pointing at its deepest node (walked iteratively)."""
    stack: list[tuple[object, int]] = [(prog, 1)]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_NESTING:
            span = getattr(node, "span", None) or Span(file, 1, 1, 1, 2)
            raise SciltlError(f"the input is nested too deeply: more than {MAX_NESTING} levels "
                              f"of nested operators here (MAX_NESTING)", span)
        for f in dataclasses.fields(node):     # type: ignore[arg-type]
            if f.name == "span":
                continue
            val = getattr(node, f.name)
            items = val if isinstance(val, (list, tuple)) else (val,)
            for x in items:
                if isinstance(x, A.Node):
                    stack.append((x, depth + 1))
                elif isinstance(x, (list, tuple)):
                    stack.extend((y, depth + 1) for y in x if isinstance(y, A.Node))


def parse(text: str, file: str = "<input>") -> A.Program:
    """Parse a whole .sciltl source into a ``Program``; raises ``SciltlError`` on bad input."""
    prog = _parse(text, file, "start")
    assert isinstance(prog, A.Program)     # what the `start` rule builds
    return prog


def _parse(text: str, file: str, start: str) -> A.Node:
    """The AST of ``text`` read from the grammar rule ``start``."""
    if text.startswith("\ufeff"):   # a byte-order mark some editors write: not part of the text
        text = text[1:]
    try:
        tree = _parser().parse(text, start=start)
    except lark.exceptions.UnexpectedInput as err:
        raise _syntax_error(file, text, err) from None
    except RecursionError:
        raise SciltlError("the input is nested too deeply", Span(file, 1, 1, 1, 2)) from None
    try:
        prog = _Build(file).transform(tree)
        _check_nesting(prog, file)
        return prog
    except RecursionError:
        raise SciltlError("the input is nested too deeply", Span(file, 1, 1, 1, 2)) from None
    except lark.exceptions.VisitError as err:
        if isinstance(err.orig_exc, SciltlError):
            raise err.orig_exc from None
        if isinstance(err.orig_exc, RecursionError):
            raise SciltlError("the input is nested too deeply", Span(file, 1, 1, 1, 2)) from None
        raise


def parse_file(path: str | Path) -> tuple[A.Program, str]:
    """Read and parse a file; returns the program and its text."""
    text = read_text(path)
    return parse(text, str(path)), text


def parse_expr(text: str, file: str = "<expr>") -> A.Expr:
    """Parse one expression (e.g. a spec given on the command line); its spans are columns of
    ``text`` itself."""
    e = _parse(text, file, "expr_start")
    assert isinstance(e, A.Expr)    # what the `expr_start` rule builds
    return e
