"""The typed syntax tree of a .sciltl file: plain dataclasses, each node with its source span.

Spans are excluded from equality, so two trees compare by structure (the printer/parser round
trip relies on it). Expressions are untyped here; the checker gives them types.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

from sciltl.errors import Span


def _span() -> Any:
    return field(default=None, compare=False, repr=False, kw_only=True)


@dataclass(frozen=True)
class Node:
    """Base of every syntax node: where it was written (``None`` for a node built by code)."""

    # Written out (not through _span) so that type checkers see a keyword-only field.
    span: Optional[Span] = field(default=None, compare=False, repr=False, kw_only=True)


# ---- expressions ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Expr(Node):
    pass


@dataclass(frozen=True)
class Num(Expr):
    """A numeric literal; ``text`` keeps how it was written (``1`` is an int, ``1.0`` a real)."""

    text: str

    @property
    def is_int(self) -> bool:
        return not any(ch in self.text for ch in ".eE")

    @property
    def value(self) -> float | int:
        return int(self.text) if self.is_int else float(self.text)


@dataclass(frozen=True)
class Bool(Expr):
    value: bool


@dataclass(frozen=True)
class Name(Expr):
    id: str


@dataclass(frozen=True)
class Primed(Expr):
    """``x'``: the value a variable takes in the next state."""

    id: str


@dataclass(frozen=True)
class Call(Expr):
    fn: str
    args: tuple[Expr, ...]


@dataclass(frozen=True)
class Unary(Expr):
    """``op`` is one of ``- ! X F G`` (``not`` is read as ``!``)."""

    op: str
    arg: Expr


@dataclass(frozen=True)
class Bounded(Expr):
    """``F[<=bound] arg``, ``G[<=bound] arg`` or ``X[bound] arg`` (``op``: F, G or X)."""

    bound: Expr
    arg: Expr
    op: str = "F"


@dataclass(frozen=True)
class BoundedUntil(Expr):
    """``left U[<=bound] right``: ``right`` within ``bound`` steps, ``left`` until then."""

    bound: Expr
    left: Expr
    right: Expr


@dataclass(frozen=True)
class Str(Expr):
    """``"tiger-left"``: a quoted name, for values that are not identifiers (Cassandra's)."""

    value: str


@dataclass(frozen=True)
class Did(Expr):
    """``did(action)`` or ``did(family[k])``: the step's letter records the action just taken."""

    action: str
    index: Optional[Expr] = None
    name_span: Optional[Span] = _span()


@dataclass(frozen=True)
class Binary(Expr):
    """``op`` is one of ``+ - * / % & | -> <-> U R W`` (``and``/``or`` read as ``&``/``|``)."""

    op: str
    left: Expr
    right: Expr


@dataclass(frozen=True)
class Compare(Expr):
    """A chain ``a op1 b op2 c``: ``ops`` has one fewer element than ``operands``."""

    ops: tuple[str, ...]
    operands: tuple[Expr, ...]


@dataclass(frozen=True)
class Tuple(Expr):
    items: tuple[Expr, ...]


@dataclass(frozen=True)
class IfExpr(Expr):
    cond: Expr
    then: Expr
    orelse: Expr


@dataclass(frozen=True)
class BeliefOf(Expr):
    """``b[state]``: the belief's probability of one state."""

    index: Expr


@dataclass(frozen=True)
class ProbOf(Expr):
    """``P(condition)``, the belief mass of the states meeting a condition; with ``given``,
    the conditional ``P(condition given given)`` (only inside a comparison with a constant)."""

    cond: Expr
    given: Optional[Expr] = None


@dataclass(frozen=True)
class ExpectOf(Expr):
    """``E[expression]``: the expectation of a numeric function of the state."""

    expr: Expr


@dataclass(frozen=True)
class RangeDomain(Node):
    lo: Expr
    hi: Expr


@dataclass(frozen=True)
class ListDomain(Node):
    items: tuple[Expr, ...]


@dataclass(frozen=True)
class Quant(Expr):
    """``any s: body`` over states, or ``all x in 0..3 where c: body`` over values."""

    kind: str                      # 'any' | 'all'
    var: str
    domain: Optional[Node]         # None: over the model's states; else Range/ListDomain
    where: Optional[Expr]
    body: Expr


# ---- choices (random effects and observations) ---------------------------------------------

@dataclass(frozen=True)
class UniformChoice(Node):
    """``uniform [e1 if c1, e2, ...] where cond``: equal weight on the candidates kept."""

    items: tuple[tuple[Expr, Optional[Expr]], ...]
    where: Optional[Expr]


@dataclass(frozen=True)
class WeightedChoice(Node):
    """``{p1: e1, p2: e2}``: value ``e_i`` with probability ``p_i``."""

    entries: tuple[tuple[Expr, Expr], ...]


Choice = Any  # Expr | UniformChoice | WeightedChoice


# ---- model items ---------------------------------------------------------------------------

@dataclass(frozen=True)
class VarDecl(Node):
    names: tuple[str, ...]
    domain: Node                   # RangeDomain | EnumDomain
    init: Optional[Expr]
    name_spans: tuple = _span()


@dataclass(frozen=True)
class EnumDomain(Node):
    values: tuple[str, ...]
    name_spans: tuple = _span()


@dataclass(frozen=True)
class NamesDecl(Node):
    """``states a, b;`` / ``actions ...;`` / ``observations ...;``."""

    kind: str                      # 'states' | 'actions' | 'observations'
    names: tuple[str, ...]
    name_spans: tuple = _span()


@dataclass(frozen=True)
class InitUniform(Node):
    where: Optional[Expr]


@dataclass(frozen=True)
class InitExpr(Node):
    """``init weights EXPR [where COND];``: b0(s) proportional to EXPR on the states meeting
    COND (and the variables' known values)."""

    weight: Expr
    where: Optional[Expr]


@dataclass(frozen=True)
class ObsRange(Node):
    """``observations range : lo..hi;``: integer observations, named by their values; an
    outcome is then an integer expression."""

    lo: Expr
    hi: Expr


@dataclass(frozen=True)
class InitWeights(Node):
    entries: tuple[tuple[Expr, Expr], ...]     # (state, probability)


@dataclass(frozen=True)
class Assign(Node):
    """``x' = e;`` (choice is an Expr) or ``(x', y') ~ choice;``."""

    targets: tuple[str, ...]
    choice: Choice
    random: bool


@dataclass(frozen=True)
class Table(Node):
    """``T = ...`` / ``O = ...``: ``kind`` 'identity' | 'uniform' | 'matrix'."""

    which: str                     # 'T' | 'O'
    kind: str
    rows: tuple[tuple[Expr, ...], ...] = ()


@dataclass(frozen=True)
class ActionDecl(Node):
    name: str
    requires: Optional[Expr]
    body: tuple[Node, ...]         # Assign | Table
    name_span: Optional[Span] = _span()
    # ``action ping[j in lo..hi]``: (j, lo, hi); the family's actions are ping[lo], ..., ping[hi]
    family: Optional[tuple[str, Expr, Expr]] = None


@dataclass(frozen=True)
class EveryStep(Node):
    body: tuple[Node, ...]


@dataclass(frozen=True)
class ObsCase(Node):
    guard: Optional[Expr]          # None for ``otherwise``
    outcome: Choice


@dataclass(frozen=True)
class Observe(Node):
    after: tuple[str, ...]         # the actions it applies to; () = all
    cases: tuple[ObsCase, ...]
    after_spans: tuple = _span()   # where each name of ``after`` is written
    # For each name of ``after``: None, or the index of a family member (``ping[2]``), or a
    # bare name that binds the index over the whole family (``ping[j]``).
    after_index: tuple = ()


# ---- declarations --------------------------------------------------------------------------

@dataclass(frozen=True)
class ConstDecl(Node):
    name: str
    value: Expr
    name_span: Optional[Span] = _span()


@dataclass(frozen=True)
class DefDecl(Node):
    name: str
    params: tuple[str, ...]
    body: Expr
    name_span: Optional[Span] = _span()


@dataclass(frozen=True)
class PomdpDecl(Node):
    name: str
    items: tuple[Node, ...]
    reachable: bool = False        # keep only the states reachable from the initial ones
    name_span: Optional[Span] = _span()


@dataclass(frozen=True)
class ModelRef(Node):
    path: str


@dataclass(frozen=True)
class PredDecl(Node):
    name: str
    body: Expr
    name_span: Optional[Span] = _span()
    params: Optional[tuple[str, ...]] = None   # ``pred found(k) := ...``: called as found(2)


@dataclass(frozen=True)
class SpecDecl(Node):
    name: str
    body: Expr
    name_span: Optional[Span] = _span()


@dataclass(frozen=True)
class Program(Node):
    decls: tuple[Node, ...]
    file: str = field(default="<input>", compare=False)


def name_span(decl: Node) -> Span:
    """Where a declaration's name is written (the declaration's own span when unknown)."""
    return getattr(decl, "name_span", None) or span_of(decl)


def span_of(node: Node) -> Span:
    """A parsed node's span; a node built by code has none, and asking for it is a bug."""
    if node.span is None:
        raise ValueError(f"{type(node).__name__} has no source position")
    return node.span
