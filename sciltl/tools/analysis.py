"""What an editor asks of a ``.sciltl`` source: its diagnostics, what a name means, where it is
declared. The language server (``sciltl.tools.lsp``) is a thin layer over this module, which
needs no pygls, so that it can be used and tested on its own::

    a = analyze(open("examples/tiger.sciltl").read(), "examples/tiger.sciltl")
    a.diagnostics                  # [] : the file checks
    a.hover(36, 6)                 # markdown about `sure` (0-based line and column)
    a.definition(40, 20)           # the Span where the name under the cursor is declared

Positions here are 0-based lines and 0-based columns counted in Python characters; spans are
the compiler's (1-based, ``end_col`` exclusive). The server converts to the protocol's UTF-16
columns.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Optional

from sciltl.compiler.abstraction import abstract
from sciltl.compiler.check.checker import CheckedProgram, check_text
from sciltl.compiler.check.predicates import BeliefPred, ExtAtom, LinAtom, atoms_of
from sciltl.compiler.syntax import ast as A
from sciltl.compiler.syntax.parser import parse
from sciltl.core.ltl import to_text
from sciltl.core.model import Model
from sciltl.errors import Diagnostic, SciltlError, Span, ordered
from sciltl.tools.keywords import KEYWORDS

_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
# How much of a predicate a hover lists: its first atoms, and the first terms of each.
MAX_ATOMS = 8
MAX_TERMS = 6


# The words a completion offers besides the declared names: the grammar's keywords and `did`.
COMPLETION_WORDS = tuple(sorted(set(KEYWORDS) | {"did"}))

# The kinds of name declared inside a model (the rest are top-level declarations).
MODEL_PARTS = ("variable", "action", "state", "observation")


@dataclass(frozen=True)
class Symbol:
    """A declared name: what it is (``constant``, ``def``, ``predicate``, ``spec``, ``model``,
    ``variable``, ``action``, ``state``, ``observation``), where its name is written and the
    source text of its declaration."""

    name: str
    kind: str
    span: Span
    source: str
    params: tuple[str, ...] = ()      # a def's, or a parametric predicate's (``found(k)``)
    decl: Optional[Span] = None       # the whole declaration (for an editor's outline)


@dataclass
class Analysis:
    """One version of a source: its diagnostics, its declared names and, when it checks, the
    checked program."""

    file: str
    text: str
    diagnostics: list[Diagnostic]
    symbols: dict[str, Symbol] = field(default_factory=dict)
    program: Optional[CheckedProgram] = None

    @property
    def lines(self) -> list[str]:
        """The source's lines, without their line ends."""
        return self.text.splitlines()

    def word_at(self, line: int, col: int) -> Optional[tuple[str, Span]]:
        """The identifier under a 0-based position (touching its end counts), with its span;
        None in a comment, a string or between names."""
        lines = self.lines
        if not 0 <= line < len(lines):
            return None
        text = lines[line]
        for m in _WORD.finditer(text):
            if m.start() <= col <= m.end():
                before = text[:m.start()]
                # a line comment, or inside a quoted name: not a reference
                if "//" in before or before.count('"') % 2 == 1:
                    return None
                return m.group(), Span(self.file, line + 1, m.start() + 1, line + 1,
                                       m.end() + 1)
        return None

    def definition(self, line: int, col: int) -> Optional[Span]:
        """Where the name under the position is declared, or None if it names nothing
        declared in this file."""
        hit = self.word_at(line, col)
        if hit is None:
            return None
        sym = self.symbols.get(hit[0])
        return sym.span if sym is not None else None

    def hover(self, line: int, col: int) -> Optional[tuple[str, Span]]:
        """Markdown about the name under the position, with the span of that name: a
        predicate's atoms, a spec's NNF and co-safe verdict, a variable's domain, a constant's
        value, a definition's text. None where there is nothing to say."""
        hit = self.word_at(line, col)
        if hit is None:
            return None
        name, span = hit
        sym = self.symbols.get(name)
        prog = self.program
        parts: list[str] = []
        if sym is not None:
            parts.append(f"```sciltl\n{sym.source}\n```")
        if sym is not None and sym.kind == "predicate" and sym.params:
            # the checker makes such a predicate into a def: its atoms exist per application
            parts.append(f"predicate family `{name}({', '.join(sym.params)})`: its atoms are "
                         f"made where it is applied, e.g. `{name}(...)` in a spec")
        elif sym is not None and sym.kind == "predicate":
            parts.append(self._pred_text(name))
        elif sym is not None and sym.kind == "spec":
            parts.append(self._spec_text(name))
        elif sym is not None and sym.kind == "constant":
            if prog is not None and name in prog.consts:
                parts.append(f"constant `{name}` = `{prog.consts[name]!r}`")
        elif prog is not None and name in prog.model.var_names:
            v = prog.model.var_names.index(name)
            dom = prog.model.domains[v]
            parts.append(f"variable `{name}` of model `{prog.model.name}`: "
                         f"{domain_text(dom)} ({len(dom)} value{'s' if len(dom) != 1 else ''})")
        elif sym is not None:
            parts.append(f"{sym.kind} `{name}`")
        if not parts:
            return None
        return "\n\n".join(p for p in parts if p), span

    def completions(self, line: int, col: int,
                    symbols: Optional[dict[str, Symbol]] = None) -> list[tuple[str, str]]:
        """What may be typed at a position, as (name, kind): the declared names (``symbols``,
        by default this text's) and the language's keywords that start with the word being
        typed (all of them between words)."""
        if symbols is None:
            symbols = self.symbols
        prefix = ""
        lines = self.lines
        if 0 <= line < len(lines):
            m = re.search(r"[A-Za-z_][A-Za-z0-9_]*$", lines[line][:col])
            prefix = m.group() if m else ""
        out = [(n, sym.kind) for n, sym in symbols.items() if n.startswith(prefix)]
        out += [(k, "keyword") for k in COMPLETION_WORDS
                if k.startswith(prefix) and k not in symbols]
        return out

    # ---- hover texts ---------------------------------------------------------------------
    def _pred_text(self, name: str) -> str:
        prog = self.program
        if prog is None or name not in prog.preds:
            return f"predicate `{name}`: not checked ({self._why_unchecked()})"
        return pred_text(prog.preds[name], prog.model)

    def _spec_text(self, name: str) -> str:
        prog = self.program
        if prog is not None and name in prog.specs:
            s = prog.specs[name]
            ab = abstract(s.nnf)
            props = ", ".join(f"`{p}`" for p in ab.props) or "none"
            # the checker's notes about this spec (what it simplifies to, ...)
            notes = [n for n in getattr(prog, "notes", []) if f"spec `{name}`" in n]
            return (f"spec `{name}`: **co-safe**\n\nNNF: `{to_text(s.nnf)}`\n\n"
                    f"{len(ab.props)} proposition{'s' if len(ab.props) != 1 else ''}: {props}"
                    + "".join(f"\n\nnote: {n}" for n in notes))
        # The checker reports each violation of the co-safe fragment as "spec `name`: ...".
        mine = [d.message for d in self.diagnostics
                if d.message.startswith(f"spec `{name}`")]
        if mine:
            return f"spec `{name}`: **not accepted**\n\n" + "\n".join(f"- {m}" for m in mine)
        return f"spec `{name}`: not checked ({self._why_unchecked()})"

    def _why_unchecked(self) -> str:
        n = len(self.diagnostics)
        return f"the file has {n} error{'s' if n != 1 else ''}" if n else "no checked program"


def domain_text(dom: tuple) -> str:
    """A variable's domain as written: ``0..3`` for a run of integers, else ``{a, b, ...}``."""
    if dom and all(isinstance(x, int) for x in dom) and \
            list(dom) == list(range(dom[0], dom[0] + len(dom))):
        return f"`{dom[0]}..{dom[-1]}`"
    shown = ", ".join(map(str, dom[:8])) + (", ..." if len(dom) > 8 else "")
    return "`{" + shown + "}`"


def atom_text(atom: LinAtom | ExtAtom, model: Model) -> str:
    """One atom in the notation of the paper, with the model's state names."""
    if isinstance(atom, ExtAtom):
        # one linear atom per state: name the count and the first few
        n = len(atom.idx)
        states = ", ".join(model.state_name(s) for s in atom.idx[:3]) + (", ..." if n > 3 else "")
        return (f"{atom.kind} of b[s] over {n} state{'s' if n != 1 else ''} {atom.op} "
                f"{atom.c:g}` (s in {states})`")
    terms = []
    for s, k in list(zip(atom.idx, atom.coef))[:MAX_TERMS]:
        coef = "" if k == 1 else ("-" if k == -1 else f"{k:g}·")
        terms.append(f"{coef}b[{model.state_name(s)}]")
    more = f" + ... ({len(atom.idx)} terms)" if len(atom.idx) > MAX_TERMS else ""
    return f"{' + '.join(terms) or '0'}{more} {atom.op} {atom.c:g}"


def pred_text(pred: BeliefPred, model: Model) -> str:
    """A checked predicate: how many linear atoms it stands for, and its first atoms."""
    atoms = atoms_of(pred.tree)
    n = pred.n_atoms
    head = f"predicate `{pred.text}`: {n} linear atom{'s' if n != 1 else ''}"
    if not atoms:
        return head + " (a constant)"
    shown = "\n".join(f"- `{atom_text(a, model)}`" for a in atoms[:MAX_ATOMS])
    more = f"\n- ... ({len(atoms) - MAX_ATOMS} more)" if len(atoms) > MAX_ATOMS else ""
    return f"{head}\n\n{shown}{more}"


def _source(text_lines: list[str], span: Span, max_lines: int = 6) -> str:
    """The source text of a span (a long declaration: its first lines, then ``...``)."""
    out = []
    for ln in range(span.line, min(span.end_line, span.line + max_lines - 1) + 1):
        if not 1 <= ln <= len(text_lines):
            break
        t = text_lines[ln - 1]
        start = span.col - 1 if ln == span.line else 0
        end = span.end_col - 1 if ln == span.end_line else len(t)
        out.append(t[start:end])
    if span.end_line > span.line + max_lines - 1:
        out.append("...")
    return "\n".join(out)


def symbols_of(program: A.Program, text: str) -> dict[str, Symbol]:
    """Every name the source declares, with where (first declaration wins, as in the checker)."""
    lines = text.splitlines()
    out: dict[str, Symbol] = {}

    def add(name: str, kind: str, name_span: Optional[Span], decl: A.Node) -> None:
        if name_span is None or name in out:
            return
        src = _source(lines, decl.span) if decl.span is not None else name
        params = getattr(decl, "params", None) if isinstance(decl, (A.DefDecl, A.PredDecl)) \
            else None
        out[name] = Symbol(name, kind, name_span, src, tuple(params or ()), decl.span)

    kinds = {A.ConstDecl: "constant", A.DefDecl: "def", A.PredDecl: "predicate",
             A.SpecDecl: "spec", A.PomdpDecl: "model"}
    for d in program.decls:
        kind = kinds.get(type(d))
        if kind is None:
            continue
        add(getattr(d, "name"), kind, A.name_span(d), d)
        if isinstance(d, A.PomdpDecl):
            for item in d.items:
                if isinstance(item, A.VarDecl):
                    for n, sp in zip(item.names, item.name_spans or ()):
                        add(n, "variable", sp, item)
                elif isinstance(item, A.NamesDecl):
                    kind = {"states": "state", "actions": "action",
                            "observations": "observation"}[item.kind]
                    for n, sp in zip(item.names, item.name_spans or ()):
                        add(n, kind, sp, item)
                elif isinstance(item, A.ActionDecl):
                    add(item.name, "action", item.name_span, item)
    return out


def analyze(text: str, file: str) -> Analysis:
    """Parse and check ``text`` (read as the file ``file``: a ``model "x.yaml";`` is found
    beside it). Never raises for a bad source: its errors are the diagnostics."""
    try:
        program = parse(text, file)
    except SciltlError as e:
        return Analysis(file, text, ordered(e.diagnostics))
    symbols = symbols_of(program, text)
    try:
        checked = check_text(text, file)
    except SciltlError as e:
        return Analysis(file, text, ordered(e.diagnostics), symbols)
    except (RecursionError, MemoryError, ValueError, TypeError, KeyError, IndexError) as e:
        # A bug in the checker must not take the editor's server down with it: say so where
        # the user looks, at the top of the file.
        msg = f"internal error of the checker ({type(e).__name__}: {e}); please report it"
        return Analysis(file, text, [Diagnostic(msg, Span(file, 1, 1, 1, 2))], symbols)
    return Analysis(file, text, [], symbols, checked)
