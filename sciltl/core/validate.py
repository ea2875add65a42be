"""Checking that a :class:`Model` is a POMDP (SEMANTICS §2): every distribution sums to 1.

Used by both file loaders and by the compiler's inline models. All problems are collected and
raised together as one :class:`SciltlError`, each naming the state, action (and observation)
concerned and the offending sum, and pointing at the source entry where the caller can say where
that is (``spans``).
"""
from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Union

import numpy as np

from sciltl.errors import Diagnostic, SciltlError, Span
from sciltl.core.model import ROW_TOL, Model

# Where a problem is in the source. Keys (kind, a, s):
#   ("T", a, s)     the row T(s, a, ·)
#   ("O", a, s)     the row O(a, s, ·)   (s is the state reached)
#   ("init", -1, s) the entry of state s in the initial distribution; ("init", -1, -1) the whole.
SpanLookup = Union[Callable[[str, int, int], "Span | None"], Mapping[tuple[str, int, int], Span]]

# A broken 65536-state model would otherwise print hundreds of thousands of lines.
MAX_PER_KIND = 20


def _lookup(spans: SpanLookup | None, kind: str, a: int, s: int) -> Span | None:
    if spans is None:
        return None
    if callable(spans):
        return spans(kind, a, s)
    return spans.get((kind, a, s))


def _fmt(x: float) -> str:
    return f"{x:.12g}"


def _check_csr(t: str, indptr: np.ndarray, indices: list[np.ndarray],
               probs: list[np.ndarray], A: int, S: int, n_cols: int, what: str) -> None:
    """The CSR rows of table ``t`` (T or O): one pointer row per action over S states, and
    column indices in ``0..n_cols-1``."""
    if indptr.shape != (A, S + 1):
        raise ValueError(f"Model.{t}_indptr has shape {indptr.shape}, expected {(A, S + 1)}")
    if len(indices) != A or len(probs) != A:
        raise ValueError(f"Model.{t}_indices / {t}_probs need one array per action")
    for a in range(A):
        n = int(indptr[a, -1])
        if indptr[a, 0] != 0 or np.any(np.diff(indptr[a]) < 0):
            raise ValueError(f"Model.{t}_indptr[{a}] is not a CSR pointer array")
        if indices[a].shape != (n,) or probs[a].shape != (n,):
            raise ValueError(f"Model.{t}_indices/{t}_probs[{a}] do not match {t}_indptr")
        if n and (indices[a].min() < 0 or indices[a].max() >= n_cols):
            raise ValueError(f"Model.{t}_indices[{a}] has {what} index out of range")


def _check_shapes(m: Model) -> None:
    """Array shapes are the producer's contract, not the user's: a mismatch is a bug."""
    S, A, Z = m.n_states, m.n_actions, m.n_obs
    if (m.values.ndim != 2 or m.values.shape[1] != len(m.var_names)
            or len(m.domains) != len(m.var_names)):
        raise ValueError("Model.values must be (S, V) with one domain per variable")
    _check_csr("T", m.T_indptr, m.T_indices, m.T_probs, A, S, S, "a state")
    _check_csr("O", m.O_indptr, m.O_indices, m.O_probs, A, S, Z, "an observation")
    for a in range(A):
        # Observations ascend within each row: a step down only where a row starts.
        ptr, ix = m.O_indptr[a], m.O_indices[a]
        if int(ptr[-1]) > 1:
            same_row = np.diff(np.repeat(np.arange(S, dtype=np.int32), np.diff(ptr))) == 0
            if np.any(same_row & (np.diff(ix) <= 0)):
                raise ValueError(f"Model.O_indices[{a}] is not ascending within its rows")
    if m.init.shape != (S,):
        raise ValueError(f"Model.init has shape {m.init.shape}, expected {(S,)}")
    if m.available is not None and m.available.shape != (A, S):
        raise ValueError(f"Model.available has shape {m.available.shape}, expected {(A, S)}")
    for v, dom in enumerate(m.domains):
        if S and (m.values[:, v].min() < 0 or m.values[:, v].max() >= len(dom)):
            raise ValueError(f"Model.values[:, {v}] indexes outside domain of {m.var_names[v]!r}")


class _Collector:
    """Diagnostics by kind, keeping the first ``MAX_PER_KIND`` of each and counting the rest."""

    def __init__(self) -> None:
        self.items: list[Diagnostic] = []
        self._counts: dict[str, int] = {}
        self._skipped: dict[str, int] = {}     # counted by take(), never built

    def add(self, kind: str, message: str, span: Span | None) -> None:
        k = self._counts.get(kind, 0)
        self._counts[kind] = k + 1
        if k < MAX_PER_KIND:
            self.items.append(Diagnostic(message, span))

    def take(self, kind: str, n: int) -> int:
        """How many of ``n`` problems still get a message of their own; the rest are counted.

        A 4-million-state model with no transitions would otherwise build (and drop) millions of
        messages: 15 s for 200,000 states."""
        room = max(MAX_PER_KIND - self._counts.get(kind, 0) - self._skipped.get(kind, 0), 0)
        if n > room:
            self._skipped[kind] = self._skipped.get(kind, 0) + n - room
            return room
        return n

    def finish(self) -> None:
        for kind in {**self._counts, **self._skipped}:
            k = self._counts.get(kind, 0) + self._skipped.get(kind, 0)
            if k > MAX_PER_KIND:
                what = {"T": "transition rows", "O": "observation rows",
                        "init": "initial entries"}[kind]
                self.items.append(
                    Diagnostic(f"... and {k - MAX_PER_KIND} more {what} with problems"))
        if self.items:
            raise SciltlError(self.items)


def validate_model(model: Model, spans: SpanLookup | None = None) -> None:
    """Raise SciltlError listing every distribution of ``model`` that is not one.

    Checks, each within ``ROW_TOL``: for every action available in ``s``, ``T(s, a, ·)`` sums to 1;
    every ``O(a, s', ·)`` sums to 1; ``init`` sums to 1; no entry is negative or NaN/infinite, and
    no transition row names a successor twice. ``spans(kind, a, s)`` (or a mapping with those
    keys, see ``SpanLookup``) says where each row was written. Malformed arrays (wrong shapes) are
    a programming error and raise ValueError instead.
    """
    _check_shapes(model)
    m = model
    S, A = m.n_states, m.n_actions
    out = _Collector()
    sname = m.state_name

    for a in range(A):
        act = m.actions[a]
        indptr = m.T_indptr[a]
        idx, p = m.T_indices[a], m.T_probs[a]
        counts = np.diff(indptr)
        rows = np.repeat(np.arange(S), counts)
        bad_entry = ~np.isfinite(p) | (p < 0)
        bad_rows = set(np.unique(rows[bad_entry]).tolist())
        sums = np.bincount(rows, weights=np.where(bad_entry, 0.0, p), minlength=S)
        # A repeated successor makes the CSR ambiguous to solvers that scatter-assign.
        if idx.size:
            key = rows.astype(np.int64) * S + idx
            order = np.argsort(key, kind="stable")
            dup = np.flatnonzero(np.diff(key[order]) == 0)
            dup_rows = np.unique(rows[order][dup]).tolist()
        else:
            dup_rows = []
        avail = np.ones(S, bool) if m.available is None else m.available[a]
        listed = sorted(bad_rows)
        for s in listed[:out.take("T", len(listed))]:
            q = p[indptr[s]:indptr[s + 1]]
            j = int(np.flatnonzero(~np.isfinite(q) | (q < 0))[0])
            to = int(idx[indptr[s] + j])
            out.add("T", f"transition T({sname(s)}, {act}, {sname(to)}) = {_fmt(float(q[j]))} "
                         "is not a probability", _lookup(spans, "T", a, s))
        for s in dup_rows[:out.take("T", len(dup_rows))]:
            out.add("T", f"transition row T({sname(s)}, {act}, ·) lists a successor twice",
                    _lookup(spans, "T", a, s))
        off = np.flatnonzero(avail & (np.abs(sums - 1.0) > ROW_TOL))
        off_rows = [s for s in off.tolist() if s not in bad_rows]
        for s in off_rows[:out.take("T", len(off_rows))]:
            if counts[s] == 0:
                msg = (f"no transitions for action {act} in state {sname(s)}: "
                       f"T({sname(s)}, {act}, ·) sums to 0, not 1")
            else:
                msg = (f"transition row T({sname(s)}, {act}, ·) sums to {_fmt(float(sums[s]))}, "
                       f"not 1 (tolerance {ROW_TOL:g})")
            out.add("T", msg, _lookup(spans, "T", a, s))

    for a in range(A):
        act = m.actions[a]
        indptr = m.O_indptr[a]
        ix, p = m.O_indices[a], m.O_probs[a]
        rows = np.repeat(np.arange(S), np.diff(indptr))
        bad = ~np.isfinite(p) | (p < 0)
        for k in np.flatnonzero(bad)[:out.take("O", int(bad.sum()))].tolist():
            s = int(rows[k])
            out.add("O", f"observation probability O({act}, {sname(s)}, "
                         f"{m.observations[int(ix[k])]}) = {_fmt(float(p[k]))} is not a "
                         "probability", _lookup(spans, "O", a, s))
        osums = np.bincount(rows, weights=np.where(bad, 0.0, p), minlength=S)
        rowbad = np.zeros(S, bool)
        rowbad[rows[bad]] = True
        off_o = np.flatnonzero((np.abs(osums - 1.0) > ROW_TOL) & ~rowbad)
        for s in off_o[:out.take("O", int(off_o.size))].tolist():
            out.add("O", f"observation row O({act}, {sname(s)}, ·) sums to "
                         f"{_fmt(float(osums[s]))}, not 1 (tolerance {ROW_TOL:g})",
                    _lookup(spans, "O", a, s))

    b = m.init
    badI = ~np.isfinite(b) | (b < 0)
    for s in np.flatnonzero(badI)[:out.take("init", int(badI.sum()))].tolist():
        out.add("init", f"initial probability of state {sname(s)} is {_fmt(float(b[s]))}, "
                        "not a probability",
                _lookup(spans, "init", -1, s) or _lookup(spans, "init", -1, -1))
    if not badI.any():
        tot = float(b.sum())
        if abs(tot - 1.0) > ROW_TOL:
            out.add("init", f"initial distribution sums to {_fmt(tot)}, "
                            f"not 1 (tolerance {ROW_TOL:g})",
                    _lookup(spans, "init", -1, -1))
    out.finish()
