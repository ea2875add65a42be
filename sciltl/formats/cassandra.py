"""Reader for Cassandra's ``.POMDP`` format (pomdp-solve, SARSOP/APPL, pomdp.org examples).

The format is free-form: whitespace (newlines included) only separates tokens, ``#`` starts a
comment, and ``:`` is a token of its own (``T:listen``, ``*:``). So the reader tokenizes the whole
file, remembering each token's line and column, and parses the token stream:

    preamble   discount: x | values: reward|cost | states: N|names | actions: .. | observations: ..
    start      start: vector | start: <state> | start: uniform
               start include: s.. | start exclude: s..
    entries    T: a : s : s' p | T: a : s row|uniform|reset | T: a matrix|uniform|identity
               O: a : s' : o p | O: a : s' row|uniform     | O: a matrix|uniform
               R: a : s : s' : o v | R: a : s : s' row     | R: a : s matrix

``*`` is a wildcard in every position; states, actions and observations may be named or numbered
(0-based) even where the header gives names; later entries override earlier ones element by
element (a row or matrix overrides whole rows). The observation table is kept as the entries
written, each one's last write winning at the end (``_Obs``), so its memory and time follow the
non-zeros, never ``A·S·Z``. Rewards are kept as written, in
``meta["rewards"]`` (see ``_Rewards``; ``None`` past ``MAX_WRITTEN`` entries, with a note), for
the writer (``cassandra_write``); no solver here uses them.

Numbers in these files are printed with ~6 digits, so a row of three ``0.333333`` sums to
0.999999. Rows, observation rows and the start vector off by more than ``ROW_TOL`` but within
``RENORM_TOL`` of 1 are rescaled to sum to 1 (noted in ``meta["notes"]``); anything further off
is left for ``validate_model`` to reject with the entry's location.

The result has one state variable ``state``. Its domain is the state names when the header lists
names, and the integers ``0 .. N-1`` when it gives a count ``states: N`` (so ``b[3]`` and
``P(state >= 3)`` both work). Actions and observations are always strings (``"0"``.. for counts).
"""
from __future__ import annotations

import difflib
import re
from pathlib import Path

import numpy as np

from sciltl.errors import SciltlError, Span, read_text
from sciltl.core.limits import (MAX_ACTIONS, MAX_COUNT_DIGITS, MAX_NONZEROS, MAX_OBSERVATIONS,
                                MAX_STATES, MAX_TABLE_ENTRIES, dense_problem, size_problem)
from sciltl.core.model import ROW_TOL, Model
from sciltl.core.validate import validate_model

RENORM_TOL = 1e-5

_TOKEN = re.compile(r"[^\s:#]+|:")
# ASCII digits only (Python's \d and int() also take U+FF11 and other scripts' digits, which no
# other reader of the format accepts), and one way to match each number: ``\d+\.?\d*`` could
# split a run of digits anywhere, so a long digit run that fails at its end backtracked
# quadratically (a 100 KB file took minutes).
_NUMBER = re.compile(r"[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][-+]?[0-9]+)?\Z")
_INT = re.compile(r"[0-9]+\Z")
# Entries the reader may write into its transition rows (dicts: ~300 bytes and 2-30 us an entry,
# the slow end on a loaded machine): a sixteenth of MAX_TABLE_ENTRIES (1,048,576) keeps the
# worst file (``T: * identity`` over 1,048,576 states: 2.2 s, 570 MB) within a few seconds.
MAX_WRITTEN = MAX_TABLE_ENTRIES // 16
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_\-.+']*\Z")
_MOST = {"states": (MAX_STATES, "MAX_STATES"), "actions": (MAX_ACTIONS, "MAX_ACTIONS"),
         "observations": (MAX_OBSERVATIONS, "MAX_OBSERVATIONS")}
_HEADER = ("discount", "values", "states", "actions", "observations")
_ENTRY = ("T", "O", "R")
# Words that begin a line of the format: as names they would make a forgotten ':' swallow the
# rest of the file into a name list (pomdp-solve's lexer reserves them too).
_RESERVED = frozenset(_HEADER + _ENTRY + ("start",))


class _Sel:
    """A resolved reference: one index, or every index (``*``)."""

    __slots__ = ("index",)

    def __init__(self, index: int | None) -> None:
        self.index = index

    def each(self, n: int) -> range:
        return range(n) if self.index is None else range(self.index, self.index + 1)

    @property
    def np(self) -> slice | int:
        return slice(None) if self.index is None else self.index


class _Parser:
    def __init__(self, text: str, file: str) -> None:
        self.file = file
        texts: list[str] = []
        lines: list[int] = []
        cols: list[int] = []
        for ln, line in enumerate(text.splitlines(), 1):
            cut = line.find("#")
            if cut >= 0:
                line = line[:cut]
            for m in _TOKEN.finditer(line):
                texts.append(m.group())
                lines.append(ln)
                cols.append(m.start() + 1)
        self.t, self.ln, self.cl = texts, lines, cols
        self.n = len(texts)
        self.i = 0

    # -- tokens -------------------------------------------------------------------------------
    def span(self, i: int, j: int | None = None) -> Span:
        """Span from token i to token j (inclusive); past the end, the last token."""
        if self.n == 0:
            return Span(self.file, 1, 1, 1, 1)
        i = min(i, self.n - 1)
        j = i if j is None else min(j, self.n - 1)
        return Span(self.file, self.ln[i], self.cl[i], self.ln[j], self.cl[j] + len(self.t[j]))

    def err(self, msg: str, i: int | None = None, j: int | None = None) -> SciltlError:
        return SciltlError(msg, self.span(self.i if i is None else i, j))

    def peek(self, k: int = 0) -> str | None:
        return self.t[self.i + k] if self.i + k < self.n else None

    def what(self, k: int = 0) -> str:
        tok = self.peek(k)
        return "the end of the file" if tok is None else repr(tok)

    def expect_colon(self, after: str) -> None:
        if self.peek() != ":":
            raise self.err(f"expected ':' after {after}, found {self.what()}")
        self.i += 1

    def at_keyword(self) -> bool:
        """Is the next token the start of a header line, a start line or an entry?"""
        tok = self.peek()
        if tok in _HEADER or tok in _ENTRY:
            return self.peek(1) == ":"
        if tok == "start":
            return self.peek(1) == ":" or (self.peek(1) in ("include", "exclude")
                                           and self.peek(2) == ":")
        return False

    def number(self, what: str) -> float:
        tok = self.peek()
        if tok is None or not _NUMBER.match(tok):
            raise self.err(f"expected {what}, found {self.what()}")
        self.i += 1
        return float(tok)

    def numbers(self, count: int, what: str) -> list[float]:
        """Exactly ``count`` numbers; a short list is reported where it stops."""
        i0, stop = self.i, min(self.i + count, self.n)
        out: list[float] = []
        for k in range(i0, stop):
            tok = self.t[k]
            if not _NUMBER.match(tok):
                break
            out.append(float(tok))
        if len(out) < count:
            self.i = i0 + len(out)
            if out:  # point at the short group itself, not at whatever follows it
                raise self.err(f"expected {count} numbers for {what}, found {len(out)} "
                               f"(followed by {self.what()})", i0, self.i - 1)
            raise self.err(f"expected {count} numbers for {what}, found {self.what()}")
        self.i = stop
        return out

    # -- header -------------------------------------------------------------------------------
    def names(self, kind: str) -> tuple[tuple[str, ...] | None, int, list[Span]]:
        """``N`` or a list of names.

        Returns (the names, or None for a count; the count; the declaration spans).
        """
        i0 = self.i
        tok = self.peek()
        if (tok is not None and _INT.match(tok)
                and (self.i + 1 >= self.n or self._keyword_at(self.i + 1))):
            if len(tok.lstrip("0")) > MAX_COUNT_DIGITS:   # before int(): 5,000 digits raise
                most = _MOST[kind]
                raise self.err(f"the header declares a {len(tok):,}-digit number of {kind}, more "
                               f"than the limit of {most[0]:,} ({most[1]})")
            n = int(tok)
            if n < 1:
                raise self.err(f"a model needs at least one {kind[:-1]}, the header says {n}")
            most = _MOST[kind]
            if n > most[0]:
                raise self.err(f"the header declares {n:,} {kind}, more than the limit of "
                               f"{most[0]:,} ({most[1]})")
            self.i += 1
            return None, n, [self.span(i0)]    # one span: the count declares them all
        out: list[str] = []
        spans: list[Span] = []
        seen: dict[str, int] = {}
        while self.i < self.n and not self.at_keyword():
            tok = self.t[self.i]
            if tok in _RESERVED:
                raise self.err(f"{tok!r} starts a header line or an entry and cannot be a name "
                               f"here; expected ':' after it")
            if not _NAME.match(tok):
                raise self.err(f"expected a name in the list of {kind} "
                               f"(names start with a letter), found {tok!r}")
            if tok in seen:
                raise self.err(f"{kind[:-1]} {tok!r} is declared twice")
            seen[tok] = len(out)
            out.append(tok)
            spans.append(self.span(self.i))
            self.i += 1
        if not out:
            raise self.err(f"expected a count or a list of names after '{kind}:', "
                           f"found {self.what()}", i0)
        return tuple(out), len(out), spans

    def _keyword_at(self, i: int) -> bool:
        save, self.i = self.i, i
        try:
            return self.at_keyword()
        finally:
            self.i = save


class _Space:
    """One of the three name spaces: resolves ``*``, indices and names."""

    def __init__(self, kind: str, names: tuple[str, ...] | None, n: int, decl: list[Span]) -> None:
        self.kind, self.names, self.n, self.decl = kind, names, n, decl
        self.index = {nm: k for k, nm in enumerate(names)} if names else {}

    def label(self, k: int) -> str:
        return self.names[k] if self.names else str(k)

    def decl_of(self, k: int) -> Span:
        """Where item ``k`` is declared: its name, or the count that declares them all."""
        return self.decl[k] if self.names else self.decl[0]


_MAX_WILD_SCAN = 64


class _Rewards:
    """The R: entries in file order, ``[action, state, successor, observation, value]`` with
    ``None`` for ``*``: later entries override earlier ones, as in the file, so the list means
    what the file means without a dense A x S x S x Z array. A zero no earlier entry covers
    says nothing (rewards default to 0) and is not kept."""

    def __init__(self) -> None:
        self.entries: list[list] | None = []
        self._exact: set[tuple[int | None, ...]] = set()
        self._wild: list[tuple[int | None, ...]] = []

    def add(self, a: int | None, s: int | None, t: int | None, o: int | None, v: float) -> None:
        if self.entries is None:
            return
        key = (a, s, t, o)
        # Past a few wildcard entries the overlap test would cost O(entries^2) on a crafted
        # file; keeping a zero is always right, only longer.
        if (v == 0.0 and key not in self._exact and len(self._wild) <= _MAX_WILD_SCAN
                and not any(all(x is None or y is None or x == y for x, y in zip(key, w))
                            for w in self._wild)):
            if None not in key or not self.entries:
                return
        if len(self.entries) >= MAX_WRITTEN:
            # ~100 bytes an entry: past the limit the rewards, which no solver here uses, are
            # dropped (with a note) rather than the file refused.
            self.entries = None
            self._exact.clear()
            self._wild.clear()
            return
        self.entries.append([a, s, t, o, v])
        (self._exact.add(key) if None not in key else self._wild.append(key))


# Expansions up to this many entries go into the lists of single entries, not a chunk each:
# ``O: * : s' : o p`` lines (a few actions each) are most of some files.
_SMALL = 64
# Single entries wait in Python lists (~100 bytes an entry) up to this many, then become arrays
# (20 bytes an entry).
_FLUSH = 1 << 16


class _Obs:
    """The O: entries as the file writes them, resolved once at the end (``finish``): for each
    entry ``(a, s', o)`` the last write wins, as the format says, and what is kept follows the
    entries written (what a wildcard, ``uniform`` or ``identity`` sets included), never
    ``A·S·Z``.

    A write is logged as ``key = (a·S + s')·Z + o`` with its probability and the index of the
    entry that wrote it. An entry that replaces whole rows (a row, a matrix, ``uniform``,
    ``identity``, a zero over ``*`` observations) logs only its non-zeros and marks the rows
    ``cleared`` by it: a write older than its row's clearing entry is dropped at the end. A zero
    written into one entry is logged like any write (it overrides an earlier non-zero), and
    dropped once the last writes are known."""

    def __init__(self, A: int, S: int, Z: int) -> None:
        self.A, self.S, self.Z = A, S, Z
        self.cleared = np.full((A, S), -1, np.int32)    # per row: the entry that replaced it
        self.src = np.full((A, S), -1, np.int32)        # per row: the entry that wrote it last
        # Chunks in the order written: (keys, probabilities, entry). The probabilities may be
        # one row's, repeated over the chunk's rows; the entry one index for the whole chunk.
        self._chunks: list[tuple[np.ndarray, np.ndarray, int | np.ndarray]] = []
        self._k: list[int] = []          # single entries not yet in a chunk
        self._v: list[float] = []
        self._s: list[int] = []

    def _flush(self) -> None:
        if self._k:
            self._chunks.append((np.array(self._k, np.int64), np.array(self._v, np.float64),
                                 np.array(self._s, np.int32)))
            self._k, self._v, self._s = [], [], []

    def _grid(self, rows: np.ndarray, cols: np.ndarray, vals: np.ndarray, sid: int) -> None:
        """Log every ``(row, col)`` of ``rows x cols`` (rows ``a·S + s'``, ascending; cols
        ascending), ``vals`` being one row's probabilities (one per column, or one for all)."""
        n = rows.size * cols.size
        if n == 0:
            return
        keys = (rows[:, None] * self.Z + cols[None, :]).ravel()
        if n <= _SMALL:
            self._k += keys.tolist()
            self._v += np.broadcast_to(vals, (rows.size, cols.size)).ravel().tolist()
            self._s += [sid] * n
            return
        self._flush()      # the log stays in the order written: the last write wins
        self._chunks.append((keys, np.broadcast_to(vals, cols.shape).copy(), sid))

    def _rows(self, a_sel: _Sel, s_sel: _Sel) -> np.ndarray:
        a = np.atleast_1d(np.arange(self.A, dtype=np.int64)[a_sel.np])
        s = np.atleast_1d(np.arange(self.S, dtype=np.int64)[s_sel.np])
        return (a[:, None] * self.S + s[None, :]).ravel()

    def entry(self, a_sel: _Sel, s_sel: _Sel, o_sel: _Sel, prob: float, sid: int) -> None:
        """``O: a : s' : o prob``, any of the three a wildcard."""
        self.src[a_sel.np, s_sel.np] = sid
        if o_sel.index is None and prob == 0.0:
            self.cleared[a_sel.np, s_sel.np] = sid      # zeros over whole rows: clear them
        elif a_sel.index is not None and s_sel.index is not None and o_sel.index is not None:
            self._k.append((a_sel.index * self.S + s_sel.index) * self.Z + o_sel.index)
            self._v.append(prob)
            self._s.append(sid)
            if len(self._k) >= _FLUSH:
                self._flush()
        else:
            cols = np.atleast_1d(np.arange(self.Z, dtype=np.int64)[o_sel.np])
            self._grid(self._rows(a_sel, s_sel), cols, np.array([prob]), sid)

    def row(self, a_sel: _Sel, s_sel: _Sel, vals: np.ndarray, sid: int) -> None:
        """Whole rows ``O(a, s', ·) = vals``."""
        self.src[a_sel.np, s_sel.np] = sid
        self.cleared[a_sel.np, s_sel.np] = sid
        nz = np.flatnonzero(vals)
        self._grid(self._rows(a_sel, s_sel), nz, vals[nz], sid)

    def identity(self, a_sel: _Sel, sid: int) -> None:
        """``O: a identity`` (S == Z): observation s' in state s'."""
        self.src[a_sel.np, :] = sid
        self.cleared[a_sel.np, :] = sid
        s = np.arange(self.S, dtype=np.int64)
        for a in a_sel.each(self.A):
            if self.S <= _SMALL:
                self._k += ((a * self.S + s) * self.Z + s).tolist()
                self._v += [1.0] * self.S
                self._s += [sid] * self.S
            else:
                self._flush()
                self._chunks.append(((a * self.S + s) * self.Z + s, np.ones(self.S), sid))

    def finish(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The entries that stand, zeros dropped, as CSR over all rows ``a·S + s'``:
        ``(pointers (A·S + 1), observations ascending within each row, probabilities)``."""
        self._flush()
        chunks, self._chunks = self._chunks[::-1], []
        total = sum(c[0].size for c in chunks)
        key = np.empty(total, np.int64)
        val = np.empty(total)
        cleared = self.cleared.ravel()
        n = 0
        while chunks:        # one chunk at a time, each freed once copied: no second log
            k, v, sid = chunks.pop()
            # A chunk of p probabilities repeated is rows of p entries each: test each row once.
            p = v.size if v.size != k.size else 1
            live = sid >= cleared[k[::p] // self.Z]
            if live.all():
                m = k.size
                key[n:n + m] = k
                val[n:n + m].reshape(-1, v.size)[...] = v     # repeats v without a copy
            else:
                at = np.flatnonzero(np.repeat(live, p) if p > 1 else live)
                m = at.size
                key[n:n + m] = k[at]
                val[n:n + m] = v[at % v.size]
                del at
            n += m
            del k, v, live
        key, val = key[:n], val[:n]
        if n > 1 and not (key[1:] > key[:-1]).all():
            order = np.argsort(key, kind="stable")   # stable: equal keys stay as written
            key, val = key[order], val[order]
            del order
            last = np.ones(n, bool)
            last[:-1] = key[1:] != key[:-1]
            keep = last & (val != 0.0)
        else:
            keep = val != 0.0      # in order already, and no key twice
        if n < total or not keep.all():     # (and no buffer larger than the entries kept)
            key, val = key[keep], val[keep]
        del keep
        ptr = np.searchsorted(key, np.arange(self.A * self.S + 1, dtype=np.int64) * self.Z)
        np.remainder(key, self.Z, out=key)
        return ptr.astype(np.int64, copy=False), key.astype(np.int32), val


def _pairwise_sums(row: np.ndarray, col: np.ndarray, val: np.ndarray, lo: int,
                   n: int) -> tuple[np.ndarray, np.ndarray]:
    """The sums numpy's ``sum`` over the last axis gives for dense rows of ``n`` float64s
    starting at column ``lo``, from their non-zero entries only (entries sorted by row, then
    column): ``(the rows, their sums)``.

    numpy adds a contiguous row pairwise (``pairwise_sum`` in its loops): under 8 numbers in
    order; up to 128 in 8 interleaved partial sums, combined as a tree, then the rest in order;
    past 128 the two halves (split at a multiple of 8) separately. Adding a zero changes no
    bits, so leaving the zeros out keeps every sum's bits, and the cost is the entries', not
    the columns'. The rescaled observation rows then have the bits the dense table gave."""
    if not row.size:
        return row, val
    first = np.ones(row.size, bool)
    first[1:] = row[1:] != row[:-1]
    urow = row[first]
    inv = np.cumsum(first) - 1
    R = urow.size
    if n < 8:
        return urow, np.bincount(inv, weights=val, minlength=R)   # adds in order, from 0.0
    if n <= 128:
        full = n - n % 8
        off = col - lo
        body = off < full
        # (float64 even when no entry is in the body: bincount gives int64 for no input)
        acc = np.bincount(inv[body] * 8 + off[body] % 8, weights=val[body],
                          minlength=8 * R).astype(np.float64, copy=False).reshape(R, 8)
        res = (((acc[:, 0] + acc[:, 1]) + (acc[:, 2] + acc[:, 3]))
               + ((acc[:, 4] + acc[:, 5]) + (acc[:, 6] + acc[:, 7])))
        for k in range(full, n):
            at = off == k
            res[inv[at]] += val[at]        # one entry a row and column: no repeated index
        return urow, res
    half = n // 2
    half -= half % 8
    left = col < lo + half
    out = np.zeros((2, R))
    for side, (m, start, size) in enumerate(((left, lo, half), (~left, lo + half, n - half))):
        r, sm = _pairwise_sums(row[m], col[m], val[m], start, size)
        out[side, np.searchsorted(urow, r)] = sm
    return urow, out[0] + out[1]


def _rescale_rows(ptr: np.ndarray, col: np.ndarray, val: np.ndarray,
                  width: int) -> tuple[int, float]:
    """Rescale, in place, the CSR rows (``ptr``, ``col``, ``val``; ``width`` columns) whose sum
    is off 1 by more than ``ROW_TOL`` but within ``RENORM_TOL`` and that have no negative (or
    NaN) entry, dividing each entry by the sum the dense row gave: ``(rows rescaled, the
    largest deviation)``. Its memory is the rows' and the rows it looks at closely, not
    another copy of the entries."""
    lens = np.diff(ptr)
    full = np.flatnonzero(lens)
    if not full.size:
        return 0, 0.0
    # A sum in any order is within ~1e-11 of the pairwise one (at most 65,536 terms near 1):
    # the pairwise sums are needed only for rows near the window, taken wide.
    dev = np.abs(np.add.reduceat(val, ptr[full]) - 1.0)
    near = full[(dev > ROW_TOL / 2) & (dev <= 2 * RENORM_TOL)]
    del dev
    neg = np.flatnonzero(~(val >= 0))
    if neg.size:
        near = np.setdiff1d(near, np.searchsorted(ptr, neg, side="right") - 1)
    if not near.size:
        return 0, 0.0
    n = lens[near]
    ent = np.repeat(ptr[near] - (np.cumsum(n) - n), n) + np.arange(int(n.sum()))
    _, sums = _pairwise_sums(np.repeat(np.arange(near.size), n), col[ent], val[ent], 0, width)
    dev = np.abs(sums - 1.0)
    fix = (dev <= RENORM_TOL) & (dev > ROW_TOL)
    if not fix.any():
        return 0, 0.0
    at = np.repeat(fix, n)
    val[ent[at]] /= np.repeat(sums, n)[at]
    return int(fix.sum()), float(dev[fix].max())


def _ref(p: _Parser, space: _Space, allow_star: bool = True) -> _Sel:
    tok = p.peek()
    if tok is None or tok == ":":
        raise p.err(f"expected a {space.kind}, found {p.what()}")
    if tok == "*" and allow_star:
        p.i += 1
        return _Sel(None)
    if _INT.match(tok):
        k = int(tok) if len(tok.lstrip("0")) <= MAX_COUNT_DIGITS else space.n
        if k >= space.n:
            raise p.err(f"{space.kind} index {tok[:30]} is out of range: the header declares "
                        f"{space.n} {space.kind}s (numbered from 0)")
        p.i += 1
        return _Sel(k)
    named = space.index.get(tok)
    if named is None:
        hint = difflib.get_close_matches(tok, space.index, n=1)
        extra = f"; did you mean {hint[0]!r}?" if hint else ""
        if not space.names:
            extra = f"; the header gives only a count ({space.n}), so use 0..{space.n - 1}"
        raise p.err(f"unknown {space.kind} {tok!r}{extra}")
    p.i += 1
    return _Sel(named)


def parse_cassandra(text: str, file: str = "<string>", name: str | None = None) -> Model:
    """Parse the text of a ``.POMDP`` file into a validated Model (see the module doc)."""
    p = _Parser(text, file)
    if p.n == 0:
        raise SciltlError("empty .POMDP file: no header (states:, actions:, observations:)",
                          Span(file, 1, 1, 1, 1))
    header: dict[str, object] = {}
    spaces: dict[str, _Space] = {}
    while p.i < p.n and p.peek() in _HEADER and p.peek(1) == ":":
        key_i = p.i
        key = p.t[p.i]
        if key in header or key in spaces:
            raise p.err(f"'{key}:' is given twice", key_i)
        p.i += 2
        if key == "discount":
            header[key] = p.number("a discount factor")
        elif key == "values":
            tok = p.peek()
            if tok not in ("reward", "rewards", "cost", "costs"):
                raise p.err(f"expected 'reward' or 'cost' after 'values:', found {p.what()}")
            header[key] = tok.rstrip("s")
            p.i += 1
        else:
            names, n, decl = p.names(key)
            spaces[key] = _Space(key[:-1], names, n, decl)
    for key in ("states", "actions", "observations"):
        if key not in spaces:
            raise p.err(f"the header does not declare '{key}:' (it must come before start: and the "
                        f"T:/O:/R: entries), found {p.what()}")
    St, Ac, Ob = spaces["states"], spaces["actions"], spaces["observations"]
    S, A, Z = St.n, Ac.n, Ob.n
    # Every array below is sized from these three counts: check them before the first one.
    too_big = size_problem(S, A, Z)
    if too_big is not None:
        # Point at the count that is too large; for the product, at the states.
        culprit = (Ac if size_problem(1, A, 1) else Ob if size_problem(1, 1, Z) else St)
        raise SciltlError(f"the model has {too_big}", culprit.decl[0])
    spans: list[Span] = []
    notes: list[str] = []

    # -- start ------------------------------------------------------------------------------------
    init = np.full(S, 1.0 / S)
    init_span = -1
    if p.peek() == "start":
        i0 = p.i
        p.i += 1
        mode = None
        if p.peek() in ("include", "exclude"):
            mode = p.t[p.i]
            p.i += 1
        p.expect_colon("'start'" if mode is None else f"'start {mode}'")
        if mode is None:
            tok = p.peek()
            if tok is not None and _NUMBER.match(tok):
                init = np.array(p.numbers(S, f"the start vector ({S} states)"))
            elif tok == "uniform":
                p.i += 1
            else:
                init = np.zeros(S)
                init[_ref(p, St, allow_star=False).index] = 1.0
        else:
            chosen = np.zeros(S, bool)
            while p.i < p.n and not p.at_keyword():
                chosen[_ref(p, St, allow_star=False).index] = True
            if not chosen.any():
                raise p.err(f"expected a list of states after 'start {mode}:', found {p.what()}")
            if mode == "exclude":
                chosen = ~chosen
                if not chosen.any():
                    raise p.err("'start exclude:' excludes every state", i0, p.i - 1)
            init = chosen / chosen.sum()
        spans.append(p.span(i0, p.i - 1))
        init_span = len(spans) - 1

    # -- entries --------------------------------------------------------------------------------
    # Per action, the rows an entry touched (state -> {successor: probability}): rows no entry
    # touches cost nothing, so a large header with few entries is cheap.
    rows: list[dict[int, dict[int, float]]] = [{} for _ in range(A)]
    T_src = np.full((A, S), -1, np.int32)
    obs = _Obs(A, S, Z)
    last = "the header"
    rewards = _Rewards()
    written = 0   # entries written into rows so far (overwritten ones too: it bounds the time)
    o_written = 0     # the same for O: entries (and rows an entry clears)

    def charge(n: int, i0: int) -> None:
        """Count ``n`` more written entries, refusing the entry at token i0 past MAX_WRITTEN."""
        nonlocal written
        written += max(n, 1)
        if written > MAX_WRITTEN:
            raise p.err(f"the transition entries would exceed the limit of {MAX_WRITTEN:,} "
                        f"(MAX_TABLE_ENTRIES / 16, for this reader's rows): wildcards and uniform "
                        f"rows count every entry they set", i0, p.i - 1)

    def charge_obs(n: int, i0: int) -> None:
        """Count the ``n`` entries (rows, for an entry that only clears rows) the O: entry at
        token i0 sets, refusing it before they are set."""
        nonlocal o_written
        # What one entry's wildcards, 'uniform' or 'identity' expand to is a table this reader
        # builds for it: the limit of tables built at once (MAX_TABLE_ENTRIES). Together the
        # entries are what the reader keeps until the last write of each is known, sorts, and
        # stores: the limit of stored entries (MAX_NONZEROS), counting overwritten ones, which
        # also bounds the time a file of short wildcard lines can take.
        problem = dense_problem(n, "this O: entry, expanded,")
        if problem is None and o_written + n > MAX_NONZEROS:
            problem = (f"the O: entries would set {o_written + n:,} observation entries, more "
                       f"than the limit of {MAX_NONZEROS:,} (MAX_NONZEROS): wildcards, uniform "
                       f"and identity count every entry they set, overwritten ones too")
        if problem is not None:
            raise p.err(problem, i0, p.i - 1)
        o_written += n

    def nsel(sel: _Sel, n: int) -> int:
        return n if sel.index is None else 1

    def set_row(a_sel: _Sel, s_sel: _Sel, row: dict[int, float], sid: int, i0: int,
                charged: bool = False) -> None:
        if not charged:
            charge(nsel(a_sel, A) * nsel(s_sel, S) * len(row), i0)
        for a in a_sel.each(A):
            r = rows[a]
            for s in s_sel.each(S):
                r[s] = dict(row)
        T_src[a_sel.np, s_sel.np] = sid

    while p.i < p.n:
        i0 = p.i
        kw = p.peek()
        if kw not in _ENTRY or p.peek(1) != ":":
            if kw == "start" or (kw in _HEADER and p.peek(1) == ":"):
                raise p.err(f"'{kw}:' must come before the T:/O:/R: entries")
            if kw is not None and _NUMBER.match(kw):
                raise p.err(f"unexpected number {kw!r}: {last} already has all its values")
            raise p.err(f"expected an entry 'T:', 'O:' or 'R:', found {p.what()}")
        p.i += 2
        a_sel = _ref(p, Ac)
        if kw == "T":
            if p.peek() == ":":
                p.i += 1
                s_sel = _ref(p, St)
                if p.peek() == ":":
                    p.i += 1
                    t_sel = _ref(p, St)
                    prob = p.number("a probability")
                    spans.append(p.span(i0, p.i - 1))
                    sid = len(spans) - 1
                    # A zero clears entries instead of writing them: one unit a row.
                    per_row = 1 if prob == 0.0 else nsel(t_sel, S)
                    charge(nsel(a_sel, A) * nsel(s_sel, S) * per_row, i0)
                    for a in a_sel.each(A):
                        for s in s_sel.each(S):
                            r = rows[a].setdefault(s, {})
                            if t_sel.index is None:
                                # Zeros are dropped: "T: * : * : * 0.0" then clears in O(A*S).
                                if prob == 0.0:
                                    r.clear()
                                else:
                                    r.update(dict.fromkeys(range(S), prob))
                            elif prob == 0.0:
                                r.pop(t_sel.index, None)
                            else:
                                r[t_sel.index] = prob
                    T_src[a_sel.np, s_sel.np] = sid
                    last = "the entry at " + str(spans[sid])
                    continue
                tok = p.peek()
                if tok == "uniform":
                    p.i += 1
                    charge(nsel(a_sel, A) * nsel(s_sel, S) * S, i0)  # before the row is built
                    row = dict.fromkeys(range(S), 1.0 / S)
                elif tok == "reset":
                    p.i += 1
                    nz = np.flatnonzero(init)
                    row = dict(zip(nz.tolist(), init[nz].tolist()))
                else:
                    vals = p.numbers(S, f"a row of T ({S} states)")
                    row = {j: v for j, v in enumerate(vals) if v != 0.0}
                spans.append(p.span(i0, p.i - 1))
                set_row(a_sel, s_sel, row, len(spans) - 1, i0, charged=tok == "uniform")
            else:
                tok = p.peek()
                if tok in ("uniform", "identity"):
                    p.i += 1
                    spans.append(p.span(i0, p.i - 1))
                    sid = len(spans) - 1
                    charge(nsel(a_sel, A) * S * (S if tok == "uniform" else 1), i0)
                    for s in range(S):
                        row = dict.fromkeys(range(S), 1.0 / S) if tok == "uniform" else {s: 1.0}
                        set_row(a_sel, _Sel(s), row, sid, i0, charged=True)
                else:
                    for s in range(S):
                        r0 = p.i
                        vals = p.numbers(S, f"row {s} of the {S}x{S} matrix of T")
                        spans.append(p.span(i0, p.i - 1) if s == 0 else p.span(r0, p.i - 1))
                        set_row(a_sel, _Sel(s), {j: v for j, v in enumerate(vals) if v != 0.0},
                                len(spans) - 1, i0)
        elif kw == "O":
            if p.peek() == ":":
                p.i += 1
                s_sel = _ref(p, St)
                rows_set = nsel(a_sel, A) * nsel(s_sel, S)
                if p.peek() == ":":
                    p.i += 1
                    o_sel = _ref(p, Ob)
                    prob = p.number("a probability")
                    spans.append(p.span(i0, p.i - 1))
                    # A zero over every observation clears the rows: one unit a row.
                    charge_obs(rows_set * (1 if prob == 0.0 and o_sel.index is None
                                           else nsel(o_sel, Z)), i0)
                    obs.entry(a_sel, s_sel, o_sel, prob, len(spans) - 1)
                else:
                    if p.peek() == "uniform":
                        p.i += 1
                        charge_obs(rows_set * Z, i0)      # before the row is built
                        ovals = np.full(Z, 1.0 / Z)
                    else:
                        ovals = np.array(p.numbers(Z, f"a row of O ({Z} observations)"))
                        charge_obs(rows_set * max(int(np.count_nonzero(ovals)), 1), i0)
                    spans.append(p.span(i0, p.i - 1))
                    obs.row(a_sel, s_sel, ovals, len(spans) - 1)
            else:
                tok = p.peek()
                n_a = nsel(a_sel, A)
                if tok == "uniform" or (tok == "identity" and S == Z):
                    p.i += 1
                    charge_obs(n_a * S * (Z if tok == "uniform" else 1), i0)
                    spans.append(p.span(i0, p.i - 1))
                    if tok == "uniform":
                        obs.row(a_sel, _Sel(None), np.full(Z, 1.0 / Z), len(spans) - 1)
                    else:
                        obs.identity(a_sel, len(spans) - 1)
                elif tok == "identity":
                    raise p.err(f"'identity' needs as many observations as states ({Z} vs {S})")
                else:
                    for s in range(S):
                        r0 = p.i
                        ovals = np.array(p.numbers(Z, f"row {s} of the {S}x{Z} matrix of O"))
                        charge_obs(n_a * max(int(np.count_nonzero(ovals)), 1), i0)
                        spans.append(p.span(i0, p.i - 1) if s == 0 else p.span(r0, p.i - 1))
                        obs.row(a_sel, _Sel(s), ovals, len(spans) - 1)
        else:  # R: kept as written (see _Rewards), for the writer; no solver here reads it
            p.expect_colon("the action of an R: entry")
            s_sel = _ref(p, St)
            if p.peek() == ":":
                p.i += 1
                t_sel = _ref(p, St)
                if p.peek() == ":":
                    p.i += 1
                    o_sel = _ref(p, Ob)
                    rewards.add(a_sel.index, s_sel.index, t_sel.index, o_sel.index,
                                p.number("a reward value"))
                else:
                    for o, v in enumerate(p.numbers(Z, f"a row of R ({Z} observations)")):
                        rewards.add(a_sel.index, s_sel.index, t_sel.index, o, v)
            else:
                vals = p.numbers(S * Z, f"an {S}x{Z} matrix of R")
                for k, v in enumerate(vals):
                    rewards.add(a_sel.index, s_sel.index, k // Z, k % Z, v)
        last = f"the {kw}: entry at {p.span(i0)}"

    if rewards.entries is None:
        notes.append(f"more than {MAX_WRITTEN:,} R: entries (MAX_TABLE_ENTRIES / 16): the "
                     f"rewards are not kept")

    # -- rounding repair ------------------------------------------------------------------------
    def rescale_note(kind: str, count: int, worst: float) -> None:
        if count:
            notes.append(f"{count} {kind} summed to within {worst:.2g} of 1 (rounded numbers in "
                         f"the file) and were rescaled to sum to 1")

    tot = float(init.sum())
    if init_span >= 0 and ROW_TOL < abs(tot - 1.0) <= RENORM_TOL and (init >= 0).all():
        init = init / tot
        notes.append(f"the start vector summed to {tot:.12g} and was rescaled to sum to 1")
    count, worst = 0, 0.0
    for a in range(A):
        for r in rows[a].values():
            if r:
                sm = sum(r.values())
                dev = abs(sm - 1.0)
                if ROW_TOL < dev <= RENORM_TOL and min(r.values()) >= 0:
                    for k in r:
                        r[k] /= sm
                    count, worst = count + 1, max(worst, dev)
    rescale_note("transition rows", count, worst)
    # Stored entries are at most the o_written entries logged: within MAX_NONZEROS already.
    o_ptr, o_col, o_val = obs.finish()
    rescale_note("observation rows", *_rescale_rows(o_ptr, o_col, o_val, Z))

    # -- arrays -----------------------------------------------------------------------------------
    indptr = np.zeros((A, S + 1), np.int64)
    T_indices: list[np.ndarray] = []
    T_probs: list[np.ndarray] = []
    for a in range(A):
        idx: list[int] = []
        prb: list[float] = []
        counts = np.zeros(S, np.int64)
        for s in sorted(rows[a]):
            r = rows[a][s]
            counts[s] = len(r)
            for k in sorted(r):
                idx.append(k)
                prb.append(r[k])
        indptr[a, 1:] = np.cumsum(counts)
        T_indices.append(np.array(idx, np.int32))
        T_probs.append(np.array(prb, np.float64))

    O_indptr = np.zeros((A, S + 1), np.int64)
    starts = o_ptr[::S]          # where each action's rows start
    for a in range(A):
        O_indptr[a] = o_ptr[a * S:(a + 1) * S + 1] - starts[a]
    O_indices = [o_col[starts[a]:starts[a + 1]] for a in range(A)]
    O_probs = [o_val[starts[a]:starts[a + 1]] for a in range(A)]

    domain: tuple = St.names if St.names else tuple(range(S))
    model = Model(
        name=name if name is not None else _stem(file),
        var_names=("state",),
        domains=(domain,),
        values=np.arange(S, dtype=np.int32)[:, None],
        actions=tuple(Ac.label(k) for k in range(A)),
        observations=tuple(Ob.label(k) for k in range(Z)),
        T_indptr=indptr,
        T_indices=T_indices,
        T_probs=T_probs,
        O_indptr=O_indptr,
        O_indices=O_indices,
        O_probs=O_probs,
        init=init,
        meta={"format": "cassandra", "source": file, "discount": header.get("discount"),
              "values": header.get("values"), "rewards": rewards.entries, "notes": notes},
    )

    def where(kind: str, a: int, s: int) -> Span | None:
        if kind == "init":
            return spans[init_span] if init_span >= 0 else None
        src = (T_src if kind == "T" else obs.src)[a, s]
        # A row no entry touched: point at the action's declaration.
        return spans[src] if src >= 0 else Ac.decl_of(a)

    validate_model(model, where)
    return model


def _stem(file: str) -> str:
    return Path(file).stem


def load_cassandra(path: str | Path) -> Model:
    """Read a ``.POMDP`` file.

    The model's name is the file's stem (``tiger.95`` for tiger.95.POMDP).
    """
    path = Path(path)
    text = read_text(path, "model file")
    return parse_cassandra(text, str(path), path.stem)
