"""Test-side readers of the third-party formula suites in ``$SCILTL_MATERIAL/ltlf/``.

One Pratt parser covers the syntaxes; the dialect decides what a bare ``X`` means (SOURCES.md):

- ``lydia``    (lydiasyft_*): ``X[!]`` strong next, bare ``X`` weak next; ``&& || ! -> <->``.
- ``lisa``     (lydia_lisa_examples): bare ``X`` strong next.
- ``ltlf2dfa`` (ltlf2dfa_mona_examples): ``X`` strong, ``WX`` weak.
- ``spot``     (spot_kind): infinite-word LTL; ``X`` read as strong next for the LTLf reading,
  constants ``0``/``1``, ``xor``, ``M`` (``a M b = b U (a & b)``), ``W``, ``R``/``V``, operator
  letters glued to names (``GFa`` = ``G F a``); PSL/SERE lines are refused with ``Unsupported``.

Precedence, loosest first: ``<->``, ``->`` (right), ``|``, ``xor``, ``&``, ``U R W M V`` (right),
then the prefix operators ``! X X[!] WX F G``: the same order as Spot's and Lydia's grammars.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

from sciltl.core.ltl import (
    Always, And, Const, Eventually, Formula, Iff, Implies, Next, Not, Or, Prop, Release, Until,
    WeakNext, WeakUntil)

DIALECTS = ("lydia", "lisa", "ltlf2dfa", "spot")
SUITE_DIALECT = {
    "ltlf2dfa_mona_examples": "ltlf2dfa",
    "lydia_lisa_examples": "lisa",
    "lydiasyft_counter": "lydia",
    "lydiasyft_random_lydia": "lydia",
    "spot_kind": "spot",
}


class Unsupported(ValueError):
    """A line outside what the LTLf reading covers (PSL/SERE)."""


class ParseError(ValueError):
    """A line that is not a formula of its dialect."""


_TOKEN = re.compile(r"""\s*(?:
    (?P<xs>X\[!\])
  | (?P<op><->|<=>|->|=>|&&|\|\||[&|!~()])
  | (?P<num>[01](?![A-Za-z0-9_]))
  | (?P<id>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<sere>[{}\[\];:*+.])
)""", re.X)

_BINARY = {  # token -> (binding power, right associative)
    "<->": (1, True), "<=>": (1, True),
    "->": (2, True), "=>": (2, True),
    "|": (3, False), "||": (3, False),
    "xor": (4, False),
    "&": (5, False), "&&": (5, False),
    "U": (6, True), "R": (6, True), "W": (6, True), "M": (6, True), "V": (6, True),
}
_PREFIX = {"!", "~", "X", "X[!]", "WX", "F", "G"}
_CONST = {"true": True, "false": False, "True": True, "False": False}


def tokenize(text: str, dialect: str) -> list[str]:
    """The tokens of a suite formula, with Spot's glued operators (``GFa``) split apart."""
    toks: list[str] = []
    pos = 0
    text = text.strip()
    keywords = set(_BINARY) | set(_PREFIX) | set(_CONST)
    if dialect != "ltlf2dfa":
        keywords.discard("WX")
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if not m or m.end() == pos:
            raise ParseError(f"cannot read {text[pos:pos + 10]!r}")
        pos = m.end()
        if m.group("sere"):
            raise Unsupported("PSL/SERE syntax")
        if m.group("xs"):
            toks.append("X[!]")
        elif m.group("op"):
            toks.append(m.group("op"))
        elif m.group("num"):
            if dialect != "spot":
                raise ParseError(f"numeric constant {m.group('num')} outside Spot syntax")
            toks.append("true" if m.group("num") == "1" else "false")
        else:
            word = m.group("id")
            if dialect == "spot" and word not in keywords:
                # Spot reads operator letters glued to a name: GFa = G F a, XXXc = X X X c.
                g = re.fullmatch(r"([FGX]+)([a-z_][A-Za-z0-9_]*)?", word)
                if g:
                    toks.extend(g.group(1))
                    if g.group(2):
                        toks.append(g.group(2))
                    continue
            toks.append(word)
    return toks


def parse(text: str, dialect: str) -> Formula:
    """A suite formula as ``sciltl.core.ltl`` nodes."""
    if dialect not in DIALECTS:
        raise ValueError(f"unknown dialect {dialect!r}")
    if dialect == "spot":
        text = _spot_fusion(text)
    toks = tokenize(text, dialect)
    i = 0

    def peek() -> str | None:
        return toks[i] if i < len(toks) else None

    def take() -> str:
        nonlocal i
        if i >= len(toks):
            raise ParseError("unexpected end of formula")
        i += 1
        return toks[i - 1]

    def prefix() -> Formula:
        t = take()
        if t == "(":
            inner = expr(1)
            if take() != ")":
                raise ParseError("expected )")
            return inner
        if t in ("!", "~"):
            return Not(prefix())
        if t == "X[!]":
            return Next(prefix())
        if t == "X":
            return WeakNext(prefix()) if dialect == "lydia" else Next(prefix())
        if t == "WX":
            return WeakNext(prefix())
        if t == "F":
            return Eventually(prefix())
        if t == "G":
            return Always(prefix())
        if t in _CONST:
            return Const(_CONST[t])
        if t in _BINARY or t == ")":
            raise ParseError(f"unexpected {t!r}")
        return Prop(t)

    def expr(min_bp: int) -> Formula:
        """Parse a formula whose binary operators all bind at least ``min_bp``."""
        left = prefix()
        while True:
            t = peek()
            if t is None or t not in _BINARY or _BINARY[t][0] < min_bp:
                return left
            bp, right_assoc = _BINARY[t]
            take()
            right = expr(bp if right_assoc else bp + 1)
            left = _binary(t, left, right)

    out = expr(1)
    if i != len(toks):
        raise ParseError(f"unexpected {toks[i]!r}")
    return out


def _binary(t: str, a: Formula, b: Formula) -> Formula:
    if t in ("<->", "<=>"):
        return Iff(a, b)
    if t in ("->", "=>"):
        return Implies(a, b)
    if t in ("|", "||"):
        return Or(a, b)
    if t in ("&", "&&"):
        return And(a, b)
    if t == "xor":
        return Not(Iff(a, b))
    if t == "U":
        return Until(a, b)
    if t in ("R", "V"):
        return Release(a, b)
    if t == "W":
        return WeakUntil(a, b)
    if t == "M":
        return Until(b, And(a, b))
    raise ParseError(t)


def _spot_fusion(text: str) -> str:
    """``{b1:b2:...}!`` over Boolean ``bi`` (the one SERE line Spot calls pure LTL) is their
    conjunction: the fusion of single-letter sequences overlaps them on one letter."""
    m = re.fullmatch(r"\s*\{([^{}\[\];*]*)\}!\s*", text)
    if m and ":" in m.group(1):
        return " & ".join(f"({p})" for p in m.group(1).split(":"))
    return text


@dataclass
class Entry:
    """One formula of a suite file, with where it stands."""

    suite: str
    number: int          # 1-based among the suite's formulas
    line: int            # 1-based line in the file
    text: str
    label: str           # the nearest comment above, if any (a file name in lydia_lisa)


def material_dir() -> Path | None:
    """``$SCILTL_MATERIAL/ltlf`` or None when the variable is unset."""
    root = os.environ.get("SCILTL_MATERIAL")
    if not root:
        return None
    return Path(root) / "ltlf"


def read_suite(path: Path) -> list[Entry]:
    """The formulas of a suite file, one per non-blank, non-comment line."""
    out = []
    label = ""
    for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        s = line.strip()
        if not s:
            continue
        if s.startswith("#"):
            label = s.lstrip("# ").strip()
            continue
        out.append(Entry(path.stem, len(out) + 1, k, s, label))
    return out


def read_tsv(path: Path) -> list[dict[str, str]]:
    """Rows of an ``.expected.tsv``: comment lines skipped, the first other line is the header."""
    rows = [ln for ln in path.read_text(encoding="utf-8").splitlines()
            if ln.strip() and not ln.startswith("#")]
    head = rows[0].split("\t")
    return [dict(zip(head, r.split("\t"))) for r in rows[1:]]
