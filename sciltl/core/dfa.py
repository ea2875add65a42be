"""The DFA the compiler produces and the runtime consumes: plain arrays.

Contract (shared by both backends, the renderer and the runtime):
- ``props``: the proposition names, in order; letter ``m`` (0 <= m < 2**len(props)) is the set of
  propositions ``i`` with bit ``i`` of ``m`` set.
- ``delta[q, m]``: the successor of state ``q`` on letter ``m`` (complete: every entry is a state).
- ``init``: the initial state (state 0 after canonical numbering); ``accepting[q]``: whether ``q``
  accepts. Words are non-empty traces ``L(b_0) ... L(b_k)``; the initial state itself is never
  accepting (the empty trace is not a trace).
- ``trap``: the rejecting trap (no accepting state reachable), or -1 when there is none.

Besides the explicit ``DFA`` this module holds ``SymbolicDFA``: the same automaton with transitions
given as cubes (partial assignments) over the propositions. Both backends produce it first; it is
what makes formulas over dozens of propositions comparable at all, since ``2**P`` columns would not
fit in memory there.
"""
from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from sciltl.core import display, drawing
from sciltl.core.graph import by_target, steps_back
from sciltl.errors import SciltlError

Letter = int | Iterable[str]

# The explicit DFA has 2**P columns; past this many propositions it does not fit in memory.
EXPLICIT_MAX_PROPS = 20
# A notebook draws DFAs up to this size; larger ones show their text summary.
MAX_DRAWN_STATES = 60
MAX_DRAWN_PROPS = 10
# And at most this many table entries (int32: 512 MiB), whatever the split into states x letters.
EXPLICIT_MAX_ENTRIES = 1 << 27


def check_table_size(n_states: int, n_props: int) -> None:
    """Refuse, with a user-facing error, an explicit table too large for memory."""
    if n_props > EXPLICIT_MAX_PROPS or n_states << n_props > EXPLICIT_MAX_ENTRIES:
        raise SciltlError(f"the explicit DFA would have {n_states} states x 2**{n_props} letters, "
                          f"too large for memory; abstract the formula to fewer propositions")


@dataclass
class DFA:
    props: tuple[str, ...]
    delta: np.ndarray          # int32, shape (n_states, 2**len(props))
    init: int
    accepting: np.ndarray      # bool, shape (n_states,)
    trap: int = -1
    # Letters no belief can produce (``sciltl.compiler.prune``): their transitions are free
    # choices, and the drawing leaves them out of its guards. Not part of the language compared.
    dont_care: tuple[int, ...] = field(default=(), compare=False)

    def with_dont_care(self, letters: Sequence[int]) -> "DFA":
        """The same automaton, recording ``letters`` as impossible (don't-cares)."""
        return DFA(self.props, self.delta, self.init, self.accepting, self.trap,
                   tuple(sorted(int(m) for m in letters)))

    @property
    def n_states(self) -> int:
        return int(self.delta.shape[0])

    @property
    def n_letters(self) -> int:
        return int(self.delta.shape[1])

    # ---------------------------------------------------------------- running
    def letter(self, letter: Letter) -> int:
        """The letter index of a set of proposition names (an ``int`` is taken as an index).

        Names that are not among ``props`` are ignored: the automaton does not depend on them."""
        if isinstance(letter, (int, np.integer)):
            m = int(letter)
            if not 0 <= m < self.n_letters:
                raise ValueError(f"letter index {m} out of range 0..{self.n_letters - 1}")
            return m
        names = set(letter)
        return sum(1 << i for i, p in enumerate(self.props) if p in names)

    def step(self, q: int, letter: Letter) -> int:
        """The successor of state ``q`` on one letter."""
        return int(self.delta[q, self.letter(letter)])

    def run(self, trace: Sequence[Letter]) -> list[int]:
        """The states visited: ``[init, q_1, ..., q_n]`` for a trace of ``n`` letters."""
        q = self.init
        out = [q]
        for a in trace:
            q = int(self.delta[q, self.letter(a)])
            out.append(q)
        return out

    def accepts(self, trace: Sequence[Letter]) -> bool:
        """Whether the finite trace is accepted (the empty trace never is)."""
        if len(trace) == 0:
            return False
        return bool(self.accepting[self.run(trace)[-1]])

    # ------------------------------------------------------------ structure
    def validate(self) -> None:
        """Raise ``ValueError`` when the arrays break the contract above."""
        d = self.delta
        if d.ndim != 2 or d.shape[1] != 1 << len(self.props):
            raise ValueError(f"delta has shape {d.shape}, expected (Q, {1 << len(self.props)})")
        if d.size and (d.min() < 0 or d.max() >= d.shape[0]):
            raise ValueError("delta points outside the state set")
        if self.accepting.shape != (d.shape[0],):
            raise ValueError("accepting has the wrong shape")
        if not 0 <= self.init < d.shape[0]:
            raise ValueError("init is not a state")
        if self.accepting[self.init]:
            raise ValueError("the initial state accepts (the empty trace is not a trace)")
        if self.trap != -1 and not is_trap(d, self.accepting, self.trap):
            raise ValueError(f"state {self.trap} is marked as trap but can reach acceptance")

    def minimized(self, deadline: float | None = None) -> "DFA":
        """The minimal complete DFA of the same language, numbered canonically, trap marked.

        ``deadline`` (a ``time.monotonic()`` value) stops a long minimization with an error."""
        delta, acc = minimize_arrays(self.delta, self.accepting, self.init, deadline)
        return DFA(tuple(self.props), delta, 0, acc, find_trap(delta, acc))

    def with_props(self, props: Sequence[str]) -> "DFA":
        """The same automaton over another proposition order (a superset is allowed: the
        propositions it adds are ignored by the automaton)."""
        props = tuple(props)
        missing = set(self.props) - set(props)
        if missing:
            raise ValueError(f"with_props drops propositions {sorted(missing)}")
        if props == self.props:
            return self
        check_table_size(self.n_states, len(props))
        ms = np.arange(1 << len(props), dtype=np.int64)
        old = np.zeros_like(ms)
        for i, p in enumerate(self.props):
            j = props.index(p)
            old |= ((ms >> j) & 1) << i
        return DFA(props, np.ascontiguousarray(self.delta[:, old]), self.init,
                   self.accepting.copy(), self.trap)

    def to_networkx(self) -> Any:
        """A ``networkx.DiGraph``: nodes carry ``accepting``/``initial``/``trap``, each edge the
        sorted list of ``letters`` (indices) that take it."""
        import networkx as nx   # lazy: a sixth of a second to import, for this method only

        g = nx.DiGraph(props=tuple(self.props))
        for q in range(self.n_states):
            g.add_node(q, accepting=bool(self.accepting[q]), initial=q == self.init,
                       trap=q == self.trap)
        for q in range(self.n_states):
            for t in np.unique(self.delta[q]):
                letters = np.nonzero(self.delta[q] == t)[0].tolist()
                g.add_edge(q, int(t), letters=letters)
        return g

    def to_json(self) -> dict:
        """The DFA as a JSON-ready dict that ``DFA.from_json`` reads back exactly: ``props``,
        ``init``, ``accepting`` (the accepting states), ``trap`` (a state, or null when there is
        none) and ``delta`` (one row of ``2**len(props)`` successors per state).

        It is the core of every DFA document: ``sciltlc dfa --json`` (``formats.dot.to_json``)
        adds readable parts (legend, states, guarded transitions, spec, backend) beside it."""
        return {"props": list(self.props), "init": int(self.init),
                "accepting": [int(q) for q in np.flatnonzero(self.accepting)],
                "trap": int(self.trap) if self.trap >= 0 else None,
                "delta": self.delta.astype(int).tolist()}

    @classmethod
    def from_json(cls, data: dict) -> "DFA":
        """The DFA of a document written by ``to_json`` (or ``sciltlc dfa --json``; the readable
        parts are ignored). Raises ``ValueError`` naming what is missing or malformed."""
        if not isinstance(data, dict):
            raise ValueError("DFA JSON: expected an object with props, init, accepting, trap "
                             "and delta")
        missing = [k for k in ("props", "init", "accepting", "delta") if k not in data]
        if missing:
            raise ValueError(f"DFA JSON: missing key {missing[0]!r} (a DFA document has props, "
                             "init, accepting, trap and delta)")
        props = data["props"]
        if not isinstance(props, list) or not all(isinstance(p, str) for p in props):
            raise ValueError("DFA JSON: 'props' must be a list of proposition names")
        n_letters = 1 << len(props)
        rows = data["delta"]
        if not isinstance(rows, list) or not rows or not all(
                isinstance(r, list) and len(r) == n_letters for r in rows):
            raise ValueError(f"DFA JSON: 'delta' must be a list of rows of {n_letters} states "
                             f"(one per letter of {len(props)} propositions)")
        if not all(_is_int(x) for r in rows for x in r):
            raise ValueError("DFA JSON: 'delta' must hold state numbers")
        if not all(0 <= x < len(rows) for r in rows for x in r):   # before int32 takes them
            raise ValueError(f"DFA JSON: 'delta' points outside the state set 0..{len(rows) - 1}")
        delta = np.asarray(rows, dtype=np.int32)
        acc_ids = data["accepting"]
        if not isinstance(acc_ids, list) or not all(_is_int(q) for q in acc_ids):
            raise ValueError("DFA JSON: 'accepting' must be a list of state numbers")
        if any(not 0 <= q < len(rows) for q in acc_ids):
            raise ValueError(f"DFA JSON: 'accepting' names a state outside 0..{len(rows) - 1}")
        accepting = np.zeros(len(rows), dtype=bool)
        accepting[np.asarray(acc_ids, dtype=np.int64)] = True
        init, trap = data["init"], data.get("trap")
        if not _is_int(init):
            raise ValueError("DFA JSON: 'init' must be a state number")
        if trap is not None and not (_is_int(trap) and -1 <= trap < len(rows)):
            raise ValueError(f"DFA JSON: 'trap' must be a state in 0..{len(rows) - 1} or null")
        d = cls(tuple(props), delta, int(init), accepting, -1 if trap is None else int(trap))
        d.validate()
        return d

    # ------------------------------------------------------------ display
    def summary_rows(self, max_edges: int = 14) -> list[tuple[str, str]]:
        """The rows of the short summary: propositions, initial, accepting and trap states,
        then the first ``max_edges`` transitions with their guards."""
        acc = [int(q) for q in np.flatnonzero(self.accepting)]
        rows = [("propositions", display.names(self.props) or "(none)"),
                ("initial", str(self.init)), ("accepting", display.names(acc) or "(none)"),
                ("trap", str(self.trap) if self.trap >= 0 else "(none)")]
        if len(self.props) > MAX_DRAWN_PROPS:
            return rows + [("transitions", f"{self.n_letters} letters per state: not listed")]
        es = drawing.edges(self)
        for q, t, letters in es[:max_edges]:
            rows.append((f"{q} -> {t}", drawing.guard_text(letters, self.props)))
        if len(es) > max_edges:
            rows.append(("...", f"{len(es) - max_edges} more transitions"))
        return rows

    def __repr__(self) -> str:
        return display.text(f"DFA: {display.plural(self.n_states, 'state')}, "
                            f"{display.plural(len(self.props), 'proposition')}",
                            self.summary_rows())

    def _repr_svg_(self) -> str | None:
        """The automaton drawn by Graphviz, for notebooks (None, so the text is shown instead,
        when Graphviz is missing or the automaton is too large to read as a picture)."""
        if self.n_states > MAX_DRAWN_STATES or len(self.props) > MAX_DRAWN_PROPS:
            return None
        return drawing.svg(self)


def _is_int(x: Any) -> bool:
    """A JSON integer (``true``/``false`` are not numbers of states)."""
    return isinstance(x, int) and not isinstance(x, bool)


# ------------------------------------------------------------------ algorithms on arrays
def reachable(delta: np.ndarray, init: int) -> np.ndarray:
    """Boolean mask of the states reachable from ``init``."""
    seen = np.zeros(delta.shape[0], dtype=bool)
    seen[init] = True
    frontier = np.array([init])
    while frontier.size:
        nxt = np.unique(delta[frontier])
        nxt = nxt[~seen[nxt]]
        seen[nxt] = True
        frontier = nxt
    return seen


def coreachable(delta: np.ndarray, accepting: np.ndarray) -> np.ndarray:
    """Boolean mask of the states from which some accepting state is reachable
    (``graph.steps_back`` over the table's edges)."""
    delta = np.asarray(delta)
    live = np.asarray(accepting, dtype=bool).copy()
    n = delta.shape[0]
    if not n or not delta.shape[1]:
        return live
    src = np.repeat(np.arange(n), delta.shape[1])
    return steps_back(by_target(src, delta.ravel(), n), live) >= 0


def is_trap(delta: np.ndarray, accepting: np.ndarray, q: int) -> bool:
    return not coreachable(delta, accepting)[q]


def find_trap(delta: np.ndarray, accepting: np.ndarray) -> int:
    """The unique state that cannot reach acceptance, or -1 (also -1 when there are several,
    which only happens before minimization)."""
    dead = np.nonzero(~coreachable(delta, accepting))[0]
    return int(dead[0]) if dead.size == 1 else -1


def canonical_order(delta: np.ndarray, init: int, deadline: float | None = None) -> np.ndarray:
    """The reachable states in BFS order from ``init``, letters taken in increasing order."""
    order = [init]
    pos = {init: 0}
    i = 0
    while i < len(order):
        if not i & 63:      # a row can have 2**20 letters: a thousand rows take seconds
            check_deadline(deadline)
        # Targets in order of their first letter (dict keeps insertion order): the BFS order.
        # Only the letters where the row changes target can bring a new one; on a wide
        # alphabet the rows are long runs of a few targets.
        row = delta[order[i]]
        firsts = row[np.flatnonzero(row[1:] != row[:-1]) + 1].tolist() if row.size > 1 else []
        for t in dict.fromkeys([int(row[0])] + firsts if row.size else []):
            if t not in pos:
                pos[t] = len(order)
                order.append(t)
        i += 1
    return np.asarray(order, dtype=np.int64)


def renumber(delta: np.ndarray, accepting: np.ndarray, order: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
    """Keep the states in ``order`` (closed under delta), renamed 0.. in that order."""
    new = np.full(delta.shape[0], -1, dtype=np.int64)
    new[order] = np.arange(order.size)
    d = new[delta[order]].astype(np.int32)
    if (d < 0).any():
        raise ValueError("renumber: the kept states are not closed under delta")
    return d, accepting[order].astype(bool)


def check_deadline(deadline: float | None) -> None:
    """Raise the construction's timeout error once ``time.monotonic()`` passes ``deadline``."""
    if deadline is not None and time.monotonic() > deadline:
        raise SciltlError("the DFA construction exceeded its timeout (raise --timeout)")


# Entries of one slice of the signature matrix in a refinement round (64 MiB of int64): a wide
# alphabet is refined a slice of letters at a time, so memory stays bounded and the deadline is
# checked between slices, not only between rounds.
_REFINE_ENTRIES = 1 << 23


def _refine(block: np.ndarray, d: np.ndarray, deadline: float | None) -> np.ndarray:
    """One round of Moore's refinement: states grouped by their block and the blocks of their
    successors on every letter (group ids in no particular order; callers renumber).

    Refining by the letters slice by slice gives the same groups as refining by the whole row
    at once: states agree on every slice iff they agree on the row. Within a slice, rows are
    grouped by a 64-bit hash of their successor blocks (one multiply-add per entry, where a
    row-wise ``np.unique`` sorts whole rows); each state is then compared with its group's
    first member, and a slice where a hash collided is grouped exactly instead. The groups are
    therefore always the exact ones, whatever the hash weights."""
    n, n_letters = d.shape
    width = max(1, _REFINE_ENTRIES // max(n, 1))
    weights = _hash_weights(n_letters)
    cur = block
    for j in range(0, n_letters, width):
        if j:
            check_deadline(deadline)
        sub = block[d[:, j:j + width]]
        with np.errstate(over="ignore"):    # the hash wraps modulo 2**64, on purpose
            h = (sub.astype(np.uint64) * weights[j:j + width]).sum(axis=1, dtype=np.uint64)
        key = np.stack([cur.astype(np.uint64), h], axis=1)
        _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
        inv = inv.ravel()
        rep = first[inv]
        if (cur[rep] == cur).all() and (sub[rep] == sub).all():
            cur = inv
            continue
        sig = np.concatenate([cur[:, None], sub], axis=1)
        _, inv = np.unique(sig, axis=0, return_inverse=True)
        cur = inv.ravel()
    return cur


_WEIGHTS: list[np.ndarray] = []


def _hash_weights(n: int) -> np.ndarray:
    """``n`` odd 64-bit weights of the row hash, from a fixed seed (they change no result)."""
    if not _WEIGHTS or _WEIGHTS[0].size < n:
        rng = np.random.default_rng(0x5C1F7)
        _WEIGHTS[:] = [rng.integers(0, 1 << 63, size=max(n, 1), dtype=np.uint64) * 2 + 1]
    return _WEIGHTS[0][:n]


# Moore rounds before a narrow alphabet goes on by Hopcroft's worklist (``_hopcroft``): a
# round costs a pass over every row, and a chain such as F[<=k]'s needs k rounds (k = 10,000:
# minutes), where the worklist's passes only follow the blocks that split.
_MOORE_ROUNDS = 32
_HOPCROFT_LETTERS = 64


def _hopcroft(block: np.ndarray, d: np.ndarray, deadline: float | None) -> np.ndarray:
    """The coarsest refinement of the partition ``block`` (ids 0..k-1) that is stable under
    every letter of ``d``: the same groups as Moore's rounds repeated to a fixed point.

    Hopcroft's worklist of splitters ``(B, a)``, started with every block (so any starting
    partition coarser than the fixed point is right). The blocks are segments of one
    permutation of the states (``elems``), so a splitter reads only its own members and the
    edges into them (``d`` is a function: each state has one ``a``-edge, so the sources come
    out distinct), and a block splits by moving its sources to the end of its segment. A
    split block's pending splitters stay pending for both halves, otherwise only the smaller
    half is added: each state enters the worklist O(log n) times per letter."""
    n, n_letters = d.shape
    block = block.astype(np.int64, copy=True)
    k = int(block.max()) + 1 if n else 0
    elems = np.argsort(block, kind="stable")
    pos = np.empty(n, dtype=np.int64)
    pos[elems] = np.arange(n)
    start = np.zeros(n + 1, dtype=np.int64)    # at most n blocks
    end = np.zeros(n + 1, dtype=np.int64)
    counts = np.bincount(block, minlength=k)
    end[:k] = np.cumsum(counts)
    start[:k] = end[:k] - counts
    inverse = []                               # per letter: sources grouped by target
    for a in range(n_letters):
        col = d[:, a]
        ptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(np.bincount(col, minlength=n), out=ptr[1:])
        inverse.append((np.argsort(col, kind="stable"), ptr))
    work = [(b, a) for b in range(k) for a in range(n_letters)]
    pending = set(work)
    steps = 0
    while work:
        steps += 1
        if not steps & 255:
            check_deadline(deadline)
        B, a = work.pop()
        pending.discard((B, a))
        src, ptr = inverse[a]
        members = elems[start[B]:end[B]]
        first = ptr[members]
        lens = ptr[members + 1] - first
        total = int(lens.sum())
        if not total:
            continue
        X = src[np.repeat(first - np.cumsum(lens) + lens, lens) + np.arange(total)]
        bx = block[X]
        order = np.argsort(bx, kind="stable")
        X = X[order]
        bx = bx[order]
        cut = np.flatnonzero(bx[1:] != bx[:-1]) + 1
        g0 = np.concatenate(([0], cut))
        g1 = np.concatenate((cut, [bx.size]))
        Ys = bx[g0]
        for g in np.flatnonzero(g1 - g0 < end[Ys] - start[Ys]).tolist():
            Y = int(Ys[g])
            xs = X[g0[g]:g1[g]]
            e = int(end[Y])
            s0 = e - xs.size
            # Move xs to the tail [s0, e) of Y's segment, swapping with what is there.
            p = pos[xs]
            out = p < s0
            held = np.zeros(xs.size, dtype=bool)
            held[p[~out] - s0] = True
            free = np.arange(s0, e)[~held]
            other = elems[free]
            elems[p[out]] = other
            pos[other] = p[out]
            elems[free] = xs[out]
            pos[xs[out]] = free
            Z = k
            k += 1
            start[Z], end[Z], end[Y] = s0, e, s0
            block[xs] = Z
            smaller = Z if xs.size <= s0 - start[Y] else Y
            for c in range(n_letters):
                add = Z if (Y, c) in pending else smaller
                if (add, c) not in pending:
                    pending.add((add, c))
                    work.append((add, c))
    return block


def minimize_arrays(delta: np.ndarray, accepting: np.ndarray, init: int,
                    deadline: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Minimize a complete DFA (Moore's partition refinement, vectorized over letters; past
    ``_MOORE_ROUNDS`` rounds on a narrow alphabet, Hopcroft's worklist from where it got).

    Returns ``(delta, accepting)`` of the minimal DFA with canonical numbering: initial state 0,
    the others in BFS order over letters in increasing order. Two DFAs of the same language come
    out identical."""
    delta = np.asarray(delta)
    accepting = np.asarray(accepting, dtype=bool)
    keep = canonical_order(delta, init, deadline)
    d, acc = renumber(delta, accepting, keep)
    block = acc.astype(np.int64)
    n_blocks = len(np.unique(block))
    rounds = 0
    while True:
        check_deadline(deadline)
        if rounds >= _MOORE_ROUNDS and d.shape[1] <= _HOPCROFT_LETTERS:
            block = _hopcroft(block, d, deadline)
            n_blocks = int(block.max()) + 1 if block.size else 0
            break
        inv = _refine(block, d, deadline)
        rounds += 1
        k = int(inv.max()) + 1 if inv.size else 0
        block = inv
        if k == n_blocks:
            break
        n_blocks = k
    # One representative per block; its row mapped through the blocks is the quotient.
    rep = np.zeros(n_blocks, dtype=np.int64)
    rep[block[::-1]] = np.arange(block.size)[::-1]
    qd = block[d[rep]]
    qacc = acc[rep]
    order = canonical_order(qd, int(block[0]), deadline)
    return renumber(qd, qacc, order)


def product(a: DFA, b: DFA, op: str, deadline: float | None = None) -> DFA:
    """The minimal DFA of ``L(a) op L(b)`` on non-empty words, ``op`` in ``and or implies iff
    xor``; also ``not`` (``b`` ignored). Both must have the same ``props``. ``deadline`` (a
    ``time.monotonic()`` value) stops a long construction with an error."""
    ops: dict[str, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
        "and": np.logical_and, "or": np.logical_or, "iff": np.equal, "xor": np.not_equal,
        "implies": lambda x, y: np.logical_or(~x, y)}
    if op == "not":
        delta, acc = a.delta, ~a.accepting
    else:
        if a.props != b.props:
            raise ValueError("product needs the same proposition order")
        nb = b.n_states
        pairs = {(a.init, b.init): 0}
        order = [(a.init, b.init)]
        rows = []
        i = 0
        while i < len(order):
            if not i & 255:
                check_table_size(len(order), len(a.props))
            check_deadline(deadline)   # a row can have 2**20 letters: check at every one
            p, q = order[i]
            codes = a.delta[p].astype(np.int64) * nb + b.delta[q]
            uniq, inv = np.unique(codes, return_inverse=True)
            ids = np.empty(uniq.size, dtype=np.int64)
            for k, c in enumerate(uniq.tolist()):
                pair = (c // nb, c % nb)
                j = pairs.get(pair)
                if j is None:
                    j = pairs[pair] = len(order)
                    order.append(pair)
                ids[k] = j
            rows.append(ids[inv.ravel()])
            i += 1
        delta = np.asarray(rows, dtype=np.int64)
        pa = np.asarray([p for p, _ in order])
        pb = np.asarray([q for _, q in order])
        acc = ops[op](a.accepting[pa], b.accepting[pb])
    # The empty word is not a word: a fresh initial state, never accepting, with init's row
    # (complement and implication would otherwise make the initial state accept).
    n = delta.shape[0]
    init = a.init if op == "not" else 0
    delta = np.vstack([delta, delta[init][None, :]])
    acc = np.append(acc, False)
    return DFA(tuple(a.props), delta.astype(np.int32), n, acc).minimized(deadline)


def product_pairs(a: DFA, b: DFA) -> tuple[list[tuple[int, int]], dict]:
    """BFS over the reachable pairs of the synchronous product; returns the pairs and parents
    (pair -> (previous pair, letter)), for reading off a distinguishing word."""
    if a.props != b.props:
        allp = tuple(a.props) + tuple(p for p in b.props if p not in a.props)
        a, b = a.with_props(allp), b.with_props(allp)
    nb = b.n_states
    start = (a.init, b.init)
    parent: dict[tuple[int, int], tuple[tuple[int, int], int] | None] = {start: None}
    queue = deque([start])
    order = []
    while queue:
        p, q = queue.popleft()
        order.append((p, q))
        codes = a.delta[p].astype(np.int64) * nb + b.delta[q]
        uniq, first = np.unique(codes, return_index=True)
        for c, m in zip(uniq.tolist(), first.tolist()):
            pair = (c // nb, c % nb)
            if pair not in parent:
                parent[pair] = ((p, q), m)
                queue.append(pair)
    return order, parent


def distinguishing_word(a: DFA, b: DFA) -> list[int] | None:
    """A shortest non-empty word (letter indices, over ``a.props`` extended by ``b``'s) that one
    DFA accepts and the other rejects, or ``None`` when the languages are equal."""
    order, parent = product_pairs(a, b)
    for p, q in order:
        if bool(a.accepting[p]) != bool(b.accepting[q]):
            word = []
            node = (p, q)
            while parent[node] is not None:
                node, m = parent[node]
                word.append(m)
            return word[::-1]
    return None


def equivalent(a: DFA, b: DFA) -> bool:
    """Language equality, by exploring the product automaton."""
    return distinguishing_word(a, b) is None


def isomorphism(a: DFA, b: DFA) -> dict[int, int] | None:
    """A bijection of the states of ``a`` onto those of ``b`` that preserves init, acceptance
    and every transition, or ``None``. For minimal DFAs this holds iff the languages are equal."""
    if a.props != b.props or a.n_states != b.n_states:
        return None
    m = {a.init: b.init}
    queue = deque([a.init])
    while queue:
        p = queue.popleft()
        q = m[p]
        if bool(a.accepting[p]) != bool(b.accepting[q]):
            return None
        for x, y in zip(a.delta[p].tolist(), b.delta[q].tolist()):
            if x in m:
                if m[x] != y:
                    return None
            else:
                m[x] = y
                queue.append(x)
    if len(set(m.values())) != len(m):
        return None
    return m


# ------------------------------------------------------------------ symbolic transitions
Cube = tuple[int, int]  # (care mask, value bits): letter m matches iff m & care == value


def cube_letters(cube: Cube, n_props: int) -> np.ndarray:
    """The letter indices a cube covers."""
    care, val = cube
    ms = np.arange(1 << n_props, dtype=np.int64)
    return ms[(ms & care) == val]


@dataclass
class SymbolicDFA:
    """A complete DFA whose transitions are lists of disjoint cubes covering all letters.

    Unlike ``DFA`` it need not be minimal, and ``accepting[init]`` may be true (MONA's raw
    automaton accepts the empty word for ``G a``); ``to_dfa`` requires it false."""

    props: tuple[str, ...]
    init: int
    accepting: list[bool]
    trans: list[list[tuple[Cube, int]]] = field(default_factory=list)

    @property
    def n_states(self) -> int:
        return len(self.trans)

    def to_arrays(self, deadline: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Explicit ``(delta, accepting)``; only sensible for a modest number of propositions."""
        n = len(self.props)
        check_table_size(self.n_states, n)
        L = 1 << n
        delta = np.full((self.n_states, L), -1, dtype=np.int32)
        # Group the cubes by care mask: all cubes of one mask cover the same free-bit subsets, so
        # one broadcast writes them all (BDD-derived automata have millions of cubes).
        groups: dict[int, list[tuple[int, int, int]]] = {}
        for q, row in enumerate(self.trans):
            for (care, val), t in row:
                groups.setdefault(care, []).append((q, val, t))
        for care, items in groups.items():
            check_deadline(deadline)
            sub = cube_letters((care, 0), n)
            arr = np.asarray(items, dtype=np.int64)
            delta[arr[:, 0:1], arr[:, 1:2] | sub[None, :]] = arr[:, 2:3]
        if (delta < 0).any():
            q = int(np.nonzero((delta < 0).any(axis=1))[0][0])
            raise ValueError(f"symbolic DFA is not complete at state {q}")
        return delta, np.asarray(self.accepting, dtype=bool)

    def to_dfa(self, deadline: float | None = None) -> DFA:
        """The minimal, canonical explicit DFA (``deadline`` as in ``DFA.minimized``)."""
        delta, acc = self.to_arrays(deadline)
        if acc[self.init]:
            raise ValueError("the initial state accepts; normalize the empty trace first")
        return DFA(tuple(self.props), delta, self.init, acc).minimized(deadline)


def symbolic_distinguishing_word(a: SymbolicDFA, b: SymbolicDFA) -> list[Cube] | None:
    """Like ``distinguishing_word`` but over cubes, so that it works for any number of
    propositions: a list of cubes, any letters of which form a word told apart. Both automata
    must use the same ``props``."""
    if a.props != b.props:
        raise ValueError("symbolic comparison needs the same proposition order")
    start = (a.init, b.init)
    parent: dict[tuple[int, int], Any] = {start: None}
    queue = deque([start])
    while queue:
        p, q = queue.popleft()
        if a.accepting[p] != b.accepting[q]:
            word = []
            node = (p, q)
            while parent[node] is not None:
                node, c = parent[node]
                word.append(c)
            return word[::-1]
        for (c1, v1), t1 in a.trans[p]:
            for (c2, v2), t2 in b.trans[q]:
                if (v1 ^ v2) & c1 & c2:
                    continue
                pair = (t1, t2)
                if pair not in parent:
                    parent[pair] = ((p, q), (c1 | c2, v1 | v2))
                    queue.append(pair)
    return None
