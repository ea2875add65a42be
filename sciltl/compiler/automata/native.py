"""The project's own LTLf-to-DFA backend: formula progression, no MONA.

A DFA state is the obligation the rest of the trace must meet: a positive boolean combination
of *next-obligations* ``X ψ`` (strong: a next position must exist) and ``WX ψ`` (weak), where the
``ψ`` are subformulas of the NNF of the input (its closure, so there are finitely many). Reading a
letter replaces every obligation by the progression of its ``ψ``:

    prog(p) = [p in letter]           prog(φ U ψ) = prog(ψ) | prog(φ) & X(φ U ψ)
    prog(X ψ) = X ψ, prog(WX ψ) = WX ψ    prog(φ R ψ) = prog(ψ) & (prog(φ) | WX(φ R ψ))

A state accepts when the trace may end there: every ``X`` obligation false, every ``WX`` true.
The initial state is ``X φ`` (the trace must have a first letter), so it never accepts.

Normal form: states are reduced ordered BDDs over the obligations, with the propositions of the
current letter ordered first. A BDD is canonical for the boolean function, so equal progressed
formulas are the same state, the state set is finite, and the BDD of ``state[obligation :=
prog]`` read down to the first obligation variable gives the transitions as cubes over the
letter, without enumerating ``2**P`` letters. Subformulas are hash-consed and flattened, sorted
and deduplicated under ``&``/``|`` with constants absorbed, so the closure stays small.
"""
from __future__ import annotations

import sys
import time
from typing import Sequence

from sciltl.errors import SciltlError
from sciltl.core.dfa import DFA, EXPLICIT_MAX_PROPS, Cube, SymbolicDFA, product
from sciltl.core.ltl import (
    Always, And, Atom, Const, Eventually, Formula, Next, Not, Or, Prop, Release, Until, WeakNext,
    TEMPORAL, fold, unknown_node)
from sciltl.core.ltl import props as formula_props
from sciltl.compiler.passes.desugar import desugar, desugar_all


class _BDD:
    """A minimal reduced ordered BDD: node 0 is false, 1 is true; lower variable = nearer root."""

    def __init__(self) -> None:
        big = 1 << 60
        self.var = [big, big]
        self.lo = [0, 1]
        self.hi = [0, 1]
        self.unique: dict[tuple[int, int, int], int] = {}
        self.memo: dict[tuple[int, int, int], int] = {}

    def mk(self, v: int, lo: int, hi: int) -> int:
        if lo == hi:
            return lo
        key = (v, lo, hi)
        n = self.unique.get(key)
        if n is None:
            n = len(self.var)
            self.var.append(v)
            self.lo.append(lo)
            self.hi.append(hi)
            self.unique[key] = n
        return n

    def ite(self, f: int, g: int, h: int) -> int:
        if f == 1:
            return g
        if f == 0:
            return h
        if g == h:
            return g
        if g == 1 and h == 0:
            return f
        key = (f, g, h)
        r = self.memo.get(key)
        if r is not None:
            return r
        var = self.var
        v = min(var[f], var[g], var[h])
        f0, f1 = (self.lo[f], self.hi[f]) if var[f] == v else (f, f)
        g0, g1 = (self.lo[g], self.hi[g]) if var[g] == v else (g, g)
        h0, h1 = (self.lo[h], self.hi[h]) if var[h] == v else (h, h)
        r = self.mk(v, self.ite(f0, g0, h0), self.ite(f1, g1, h1))
        self.memo[key] = r
        return r

    def and_(self, f: int, g: int) -> int:
        return self.ite(f, g, 0)

    def or_(self, f: int, g: int) -> int:
        return self.ite(f, 1, g)

    def not_(self, f: int) -> int:
        return self.ite(f, 0, 1)


# Closure nodes are interned ints; _Closure.node[i] = (op, args...).
_T, _F, _P, _N, _AND, _OR, _X, _WX, _U, _R = range(10)


class _Closure:
    """Hash-consed NNF subformulas over proposition indices."""

    def __init__(self) -> None:
        self.node: list[tuple] = []
        self.ids: dict[tuple, int] = {}
        self.true = self._intern((_T,))
        self.false = self._intern((_F,))

    def _intern(self, key: tuple) -> int:
        i = self.ids.get(key)
        if i is None:
            i = len(self.node)
            self.node.append(key)
            self.ids[key] = i
        return i

    def lit(self, i: int, pos: bool) -> int:
        return self._intern((_P if pos else _N, i))

    def junction(self, op: int, args: Sequence[int]) -> int:
        unit, zero = (self.true, self.false) if op == _AND else (self.false, self.true)
        flat: set[int] = set()
        for a in args:
            if a == zero:
                return zero
            if a == unit:
                continue
            k = self.node[a]
            if k[0] == op:
                flat.update(k[1:])
            else:
                flat.add(a)
        for a in flat:
            k = self.node[a]
            # p and !p side by side: the junction is constant.
            if k[0] in (_P, _N) and self.ids.get((_N if k[0] == _P else _P, k[1])) in flat:
                return zero
        if not flat:
            return unit
        if len(flat) == 1:
            return next(iter(flat))
        return self._intern((op, *sorted(flat)))

    def unary(self, op: int, a: int) -> int:
        return self._intern((op, a))

    def binary(self, op: int, a: int, b: int) -> int:
        if op == _U:
            if b in (self.true, self.false) or a == self.false:
                return b                       # φ U true = true, φ U false = false, false U ψ = ψ
        else:
            if b in (self.true, self.false) or a == self.true:
                return b                       # φ R true = true, φ R false = false, true R ψ = ψ
        return self._intern((op, a, b))


def _operands(g: Formula, pos: bool) -> tuple[tuple[Formula, bool], ...]:
    """The (subformula, polarity) pairs the LTLf NNF of ``g`` (or ``!g``) is built from."""
    match g:
        case Const() | Prop():
            return ()
        case Not():
            return ((g.arg, not pos),)
        case Next() | WeakNext() | Eventually() | Always():
            return ((g.arg, pos),)
        case And() | Or() | Until() | Release():
            return ((g.left, pos), (g.right, pos))
        case Atom():
            raise TypeError("build_dfa needs an abstracted formula (Prop/Const leaves), "
                            "got an Atom")
    raise unknown_node(g)


def _nnf(f: Formula, cl: _Closure, index: dict[str, int]) -> int:
    """The closure node of ``f`` in LTLf negation normal form.

    ``desugar_all`` first; then the LTLf dualities, where negation turns ``X`` into ``WX`` (and
    ``WX`` into ``X``). Built bottom-up with an explicit stack and memoised by node identity: the
    unrolled ``F[<=k]`` is ``k`` levels deep and shares its argument across them."""
    root = desugar_all(f)
    memo: dict[tuple[int, bool], int] = {}
    stack: list[tuple[Formula, bool]] = [(root, True)]
    while stack:
        g, pos = stack[-1]
        if (id(g), pos) in memo:
            stack.pop()
            continue
        todo = [(h, p) for h, p in _operands(g, pos) if (id(h), p) not in memo]
        if todo:
            stack += todo
            continue
        stack.pop()
        memo[(id(g), pos)] = _build(g, pos, cl, index, memo)
    return memo[(id(root), True)]


def _build(g: Formula, pos: bool, cl: _Closure, index: dict[str, int],
           memo: dict[tuple[int, bool], int]) -> int:
    """The closure node of ``g`` (``pos``) or ``!g``, its operands already in ``memo``."""

    def sub(h: Formula, p: bool = pos) -> int:
        return memo[(id(h), p)]

    match g:
        case Const():
            return cl.true if g.value == pos else cl.false
        case Prop():
            return cl.lit(index[g.name], pos)
        case Not():
            return sub(g.arg, not pos)
        case And() | Or():
            op = _AND if isinstance(g, And) == pos else _OR
            return cl.junction(op, [sub(g.left), sub(g.right)])
        case Next() | WeakNext():
            strong = isinstance(g, Next) == pos   # !X φ = WX !φ and !WX φ = X !φ in LTLf
            return cl.unary(_X if strong else _WX, sub(g.arg))
        case Until():
            return cl.binary(_U if pos else _R, sub(g.left), sub(g.right))
        case Release():
            return cl.binary(_R if pos else _U, sub(g.left), sub(g.right))
        case Eventually():
            a = sub(g.arg)
            return cl.binary(_U, cl.true, a) if pos else cl.binary(_R, cl.false, a)
        case Always():
            a = sub(g.arg)
            return cl.binary(_R, cl.false, a) if pos else cl.binary(_U, cl.true, a)
    raise unknown_node(g)


class _Progression:
    """Progression over symbolic letters: BDD variables 0..P-1 are the propositions, P.. the
    next-obligations, allocated as they are met."""

    def __init__(self, n_props: int) -> None:
        self.P = n_props
        self.bdd = _BDD()
        self.cl = _Closure()
        self.obl: list[tuple[bool, int]] = []          # var - P -> (strong, closure node)
        self.obl_var: dict[tuple[bool, int], int] = {}
        self.prog_memo: dict[int, int] = {}
        self.compose_memo: dict[int, int] = {}
        self.cube_memo: dict[int, list[tuple[int, int, int]]] = {}
        self.deadline: float | None = None
        self.timeout: float | None = None
        self._ticks = 0

    def tick(self) -> None:
        """Check the deadline now and then: one state's progression can itself take long."""
        self._ticks += 1
        if self.deadline is not None and not self._ticks & 1023 \
                and time.monotonic() > self.deadline:
            raise SciltlError(f"native DFA construction exceeded the timeout of {self.timeout} s")

    def obligation(self, strong: bool, node: int) -> int:
        key = (strong, node)
        v = self.obl_var.get(key)
        if v is None:
            v = self.P + len(self.obl)
            self.obl.append(key)
            self.obl_var[key] = v
        return self.bdd.mk(v, 0, 1)

    def prog(self, n: int) -> int:
        """BDD over current letter and next-obligations of the progression of closure node n."""
        r = self.prog_memo.get(n)
        if r is not None:
            return r
        b = self.bdd
        k = self.cl.node[n]
        op = k[0]
        if op == _T:
            r = 1
        elif op == _F:
            r = 0
        elif op == _P:
            r = b.mk(k[1], 0, 1)
        elif op == _N:
            r = b.mk(k[1], 1, 0)
        elif op == _AND:
            r = 1
            for a in k[1:]:
                r = b.and_(r, self.prog(a))
        elif op == _OR:
            r = 0
            for a in k[1:]:
                r = b.or_(r, self.prog(a))
        elif op == _X:
            r = self.obligation(True, k[1])
        elif op == _WX:
            r = self.obligation(False, k[1])
        elif op == _U:
            r = b.or_(self.prog(k[2]), b.and_(self.prog(k[1]), self.obligation(True, n)))
        elif op == _R:
            r = b.and_(self.prog(k[2]), b.or_(self.prog(k[1]), self.obligation(False, n)))
        else:
            raise TypeError(f"unknown closure operator {op}")
        self.prog_memo[n] = r
        return r

    def compose(self, s: int) -> int:
        """``s[obligation := prog(its formula)]`` for a state BDD ``s`` (obligations only)."""
        if s < 2:
            return s
        r = self.compose_memo.get(s)
        if r is None:
            self.tick()
            b = self.bdd
            _, node = self.obl[b.var[s] - self.P]
            r = b.ite(self.prog(node), self.compose(b.hi[s]), self.compose(b.lo[s]))
            self.compose_memo[s] = r
        return r

    def cubes(self, t: int) -> list[tuple[int, int, int]]:
        """The letter cubes of a composed BDD: (care, value, successor state BDD)."""
        r = self.cube_memo.get(t)
        if r is not None:
            return r
        self.tick()
        b = self.bdd
        v = b.var[t]
        if t < 2 or v >= self.P:
            r = [(0, 0, t)]
        else:
            bit = 1 << v
            r = [(c | bit, val, s) for c, val, s in self.cubes(b.lo[t])]
            r += [(c | bit, val | bit, s) for c, val, s in self.cubes(b.hi[t])]
        self.cube_memo[t] = r
        return r

    def accepting(self, s: int) -> bool:
        """The trace may end here: strong obligations false, weak ones true."""
        b = self.bdd
        while s > 1:
            strong, _ = self.obl[b.var[s] - self.P]
            s = b.lo[s] if strong else b.hi[s]
        return s == 1


def build_symbolic(formula: Formula, props: Sequence[str], timeout: float | None = 30.0,
                   max_states: int = 200_000) -> SymbolicDFA:
    """The progression automaton of an LTLf formula (not minimized), transitions as cubes."""
    props = tuple(props)
    index = {p: i for i, p in enumerate(props)}
    deadline = None if timeout is None else time.monotonic() + timeout
    pr = _Progression(len(props))
    pr.deadline, pr.timeout = deadline, timeout
    old_limit = sys.getrecursionlimit()
    # BDD recursion goes one frame per variable level: props plus obligations can pass 1000.
    sys.setrecursionlimit(max(old_limit, 20_000))
    try:
        root = _nnf(formula, pr.cl, index)
        init = pr.obligation(True, root)
        ids = {init: 0}
        states = [init]
        trans: list[list[tuple[Cube, int]]] = []
        i = 0
        while i < len(states):
            if deadline is not None and (i & 15) == 0 and time.monotonic() > deadline:
                raise SciltlError(f"native DFA construction exceeded the timeout of {timeout} s "
                                  f"({len(states)} states so far)")
            row = []
            for care, val, s in pr.cubes(pr.compose(states[i])):
                j = ids.get(s)
                if j is None:
                    j = ids[s] = len(states)
                    states.append(s)
                    if len(states) > max_states:
                        raise SciltlError(f"native DFA construction passed {max_states} states")
                row.append(((care, val), j))
            trans.append(row)
            i += 1
        accepting = [pr.accepting(s) for s in states]
    finally:
        sys.setrecursionlimit(old_limit)
    return SymbolicDFA(props, 0, accepting, trans)


def build_dfa(formula: Formula, props: Sequence[str], timeout: float | None = 30.0) -> DFA:
    """The minimal DFA, built compositionally over the Boolean skeleton of the formula.

    Each maximal subformula that is not a Boolean combination of temporal ones goes through
    progression over its own propositions and is minimized; the Boolean connectives above are
    products of minimal DFAs, minimized again. Progression alone tracks every combination of the
    conjuncts' obligations (thousands of states for LydiaSyft's conjunctions of implications
    whose minimal DFA has five); minimizing the parts first keeps every step small. The
    skeleton is read after ``desugar`` (``->``, ``<->`` are ``!``, ``&``, ``|``; the two sides of
    a ``<->`` are shared objects, built once)."""
    props = tuple(props)
    if len(props) > EXPLICIT_MAX_PROPS:
        raise SciltlError(f"{len(props)} propositions: the explicit DFA would need 2**{len(props)} "
                          f"letters per state; abstract the formula to fewer propositions "
                          f"(at most {EXPLICIT_MAX_PROPS})")
    deadline = None if timeout is None else time.monotonic() + timeout
    rank = {p: i for i, p in enumerate(props)}
    core = desugar(formula)
    temporal: dict[int, bool] = {}

    def note(g: Formula, kids: tuple[bool, ...]) -> bool:
        temporal[id(g)] = r = isinstance(g, TEMPORAL) or any(kids)
        return r

    fold(core, note)
    built: dict[int, DFA] = {}

    def left() -> float | None:
        if deadline is None:
            return None
        rest = deadline - time.monotonic()
        if rest <= 0:
            raise SciltlError(f"native DFA construction exceeded the timeout of {timeout} s")
        return rest

    def align(a: DFA, b: DFA) -> tuple[DFA, DFA]:
        union = tuple(sorted(set(a.props) | set(b.props), key=rank.__getitem__))
        return a.with_props(union), b.with_props(union)

    def go(f: Formula) -> DFA:
        d = built.get(id(f))
        if d is None:
            d = built[id(f)] = part(f)
        return d

    def part(f: Formula) -> DFA:
        if isinstance(f, Not) and temporal[id(f)]:
            a = go(f.arg)
            left()
            return product(a, a, "not", deadline)
        if isinstance(f, (And, Or)) and temporal[id(f)]:
            a, b = align(go(f.left), go(f.right))
            left()
            return product(a, b, "and" if isinstance(f, And) else "or", deadline)
        own = tuple(sorted(formula_props(f), key=rank.__getitem__))
        return build_symbolic(f, own, left()).to_dfa(deadline)

    return go(core).with_props(props)
