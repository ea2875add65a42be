"""Letters that no belief can produce (SEMANTICS §6.1): found by linear programs, then don't-cares.

The abstraction treats propositions as independent, so the DFA reads all ``2**P`` letters; but
``sureL & sureR`` (both ``P(...) > 0.9`` of disjoint events) holds on no belief. A letter is
possible iff some point ``b`` of the belief simplex (``b >= 0``, ``sum b = 1``) satisfies every
proposition it sets and falsifies every other one. Each proposition is a boolean combination of
linear atoms, so a letter is a disjunction of conjunctions of atom literals (its DNF), and it is
possible iff one conjunction is a feasible linear program (``scipy.optimize.linprog``, HiGHS;
a program of at most one row is decided exactly without it, ``_one_row_feasible``).

Soundness comes first: a letter is pruned only when every conjunction is proved infeasible. Strict
comparisons are relaxed to their closure and every threshold is loosened by the tolerance, so a
letter possible at the boundary is kept; a letter whose DNF is too large to check is kept. did(...)
propositions are not about the belief and are left free.

Pruned letters become don't-cares: each is sent where a possible letter goes from the same state
(any target is right, since the letter never occurs), the DFA is minimised again and the smaller
of the two is kept, so the DFA never grows; the drawing leaves them out of its guards.
"""
from __future__ import annotations

import functools
import itertools
from typing import Any, Iterator

import numpy as np

from sciltl.core.dfa import DFA
from sciltl.core.labels import ExtremeAtom, Labeling, LinearAtom, PropExpr

MAX_PROPS = 12            # 2**12 letters: beyond this the letters are not enumerated
MAX_TERMS = 512           # conjunctions per letter before it is kept unchecked
PRUNE_EPS = 1e-3          # thresholds loosened by at least this: sound for runtime eps up to it
# Constraint entries (rows x the states the program names) of all the LPs of one DFA together,
# counted before the rows are built: the rows and the merging of equal columns cost time in
# proportion; past the budget the letters still undecided are kept (pruning less is always
# sound). The states no constraint names are one column (``_feasible``), so a predicate over a
# few variables of a 250,000-state model costs what it names, not 250,000 columns.
MAX_LP_WORK = 1 << 22

# An atom literal: (atom index, True for the atom, False for its negation).
Literal = tuple[int, bool]
_FLIP = {">": "<=", ">=": "<", "<": ">=", "<=": ">"}


def _dnf(e: PropExpr, positive: bool, limit: int) -> list[frozenset[Literal]] | None:
    """The DNF of ``e`` (or of its negation) as sets of atom literals; None past ``limit``."""
    kind = e[0]
    if kind == "atom":
        return [frozenset({(int(e[1]), positive)})]
    if kind == "const":
        return [frozenset()] if bool(e[1]) == positive else []
    if kind == "not":
        return _dnf(e[1], not positive, limit)
    conj = (kind == "and") == positive           # an and, or a negated or: a product
    parts = [_dnf(x, positive, limit) for x in e[1]]
    if any(p is None for p in parts):
        return None
    if not conj:
        out = [t for p in parts for t in p]      # type: ignore[union-attr]
        return out if len(out) <= limit else None
    acc: list[frozenset[Literal]] = [frozenset()]
    for p in parts:
        acc = [a | t for a in acc for t in p]    # type: ignore[union-attr]
        if len(acc) > limit:
            return None
    return acc


# One constraint of an LP over the belief ``b``: ("row", (idx, a), t) is ``a·b[idx] <= t`` (``idx``
# distinct, ascending; the other states' coefficients are 0); ("lo", idx, v) is ``b[s] >= v`` and
# ("hi", idx, v) is ``b[s] <= v`` for every ``s`` in ``idx``. Extreme atoms become bounds, so
# ``all s: b[s] < c`` over n states costs O(n), not n rows.
Constraint = tuple[str, Any, float]


def _rows(atom: LinearAtom | ExtremeAtom, positive: bool, n: int, eps: float
          ) -> list[list[Constraint]] | None:
    """The literal as alternatives (an or) of conjunctions of constraints; None past MAX_TERMS."""
    op = atom.op if positive else _FLIP[atom.op]
    up = op in (">", ">=")              # relaxed to the closure, loosened by eps
    c = float(atom.c)
    if isinstance(atom, LinearAtom):
        # a state named twice adds its coefficients, in order (as np.add.at on a dense row)
        idx, inv = np.unique(np.asarray(atom.idx, np.int64), return_inverse=True)
        a = np.bincount(inv.ravel(), weights=np.asarray(atom.coef, float), minlength=idx.size)
        # a·b >= c - eps  is  -a·b <= eps - c ;  a·b <= c + eps  as it is
        return [[("row", (idx, -a), eps - c) if up else ("row", (idx, a), c + eps)]]
    idx = np.asarray(atom.idx, np.int64)
    bound: Constraint = ("lo", idx, c - eps) if up else ("hi", idx, c + eps)
    # max > c: some state above c (an or); max < c: every state below (an and); min dually.
    if (atom.kind == "max") != up:
        return [[bound]]
    if len(idx) > MAX_TERMS:
        return None
    return [[(bound[0], idx[k:k + 1], bound[2])] for k in range(len(idx))]


class _NoSolver(Exception):
    """scipy is not installed: nothing can be proved impossible, so nothing is pruned."""


# Slack granted before the one-row test below calls a program infeasible: about HiGHS's own
# feasibility tolerance, so it prunes no letter HiGHS would keep.
_ONE_ROW_TOL = 1e-7


def _one_row_feasible(a: np.ndarray, t: float, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Whether ``a·x <= t`` has a solution with ``lo <= x <= hi`` and ``sum x = 1`` (``a`` may be
    empty: no row). Exact, without an LP solver: the least ``a·x`` over the box and the
    hyperplane is a fractional knapsack, met by starting from ``lo`` and filling the rest of
    the mass into the variables of smallest ``a`` first. False only past a slack of
    ``_ONE_ROW_TOL``."""
    if np.any(lo > hi + _ONE_ROW_TOL):
        return False
    slo, shi = float(lo.sum()), float(hi.sum())
    if slo > 1.0 + _ONE_ROW_TOL or shi < 1.0 - _ONE_ROW_TOL:
        return False
    if a.size == 0:
        return True
    order = np.argsort(a, kind="stable")
    caps = np.maximum(hi - lo, 0.0)[order]
    # what each variable takes of the mass left, smallest coefficients first
    take = np.clip(max(1.0 - slo, 0.0) - (np.cumsum(caps) - caps), 0.0, caps)
    least = float(a @ lo + a[order] @ take)
    return least <= t + _ONE_ROW_TOL * max(1.0, abs(t), float(np.abs(a).max()))


def _feasible(cons: list[Constraint], n: int) -> bool:
    """Whether some point of the belief simplex meets every constraint (False only when it is
    proved infeasible: by ``_one_row_feasible`` for at most one row or for one row that fails
    alone, else by HiGHS)."""
    if not cons:
        return True
    # The program over the states it names, and one column for all the others: they have the
    # same column (coefficients 0, bounds [0, 1]), so they enter only through their sum, a
    # variable in [0, their count] (the merging below, done before anything is n long).
    named = np.unique(np.concatenate([np.asarray(x[0] if kind == "row" else x, np.int64)
                                      for kind, x, _ in cons]))
    rest = n - int(named.size)
    m = int(named.size) + (rest > 0)
    rows = []
    for kind, x, t in cons:
        if kind == "row":
            a = np.zeros(m)
            a[np.searchsorted(named, x[0])] = x[1]
            rows.append((a, t))
    lo, hi = np.zeros(m), np.ones(m)
    if rest > 0:
        hi[-1] = float(rest)
    for kind, x, v in cons:
        if kind == "lo":
            pos = np.searchsorted(named, np.asarray(x, np.int64))
            lo[pos] = np.maximum(lo[pos], v)
        elif kind == "hi":
            pos = np.searchsorted(named, np.asarray(x, np.int64))
            hi[pos] = np.minimum(hi[pos], v)
    n = m
    k = len(rows)
    if k <= 1:
        # Most specs' letters are one row and bounds (the drone's all 244): no solver, and no
        # import of scipy.optimize (about a second of a warm start).
        return _one_row_feasible(rows[0][0] if k else np.zeros(0), rows[0][1] if k else 0.0,
                                 lo, hi)
    # One row that fails alone proves the whole program infeasible, still without a solver.
    if not all(_one_row_feasible(a, t, lo, hi) for a, t in rows):
        return False
    # The values A·b over the simplex are the convex hull of A's columns, and states whose column
    # and bounds are all equal enter only through their sum: merging them into one variable whose
    # bounds are the sums leaves the LP exactly as feasible. Predicates over a few variables of a
    # big model leave a handful of distinct columns.
    cols, inv = np.unique(np.vstack([np.array([r[0] for r in rows]).reshape(k, n), lo, hi]),
                          axis=1, return_inverse=True)
    inv = inv.reshape(-1)
    m = cols.shape[1]
    lo_m, hi_m = np.bincount(inv, lo, m), np.bincount(inv, hi, m)
    try:
        from scipy.optimize import linprog  # type: ignore[import-untyped]  # heavy: on first use
    except ImportError:
        raise _NoSolver() from None
    res = linprog(np.zeros(m), A_ub=cols[:k], b_ub=np.array([r[1] for r in rows]),
                  A_eq=np.ones((1, m)), b_eq=[1.0], bounds=np.column_stack([lo_m, hi_m]),
                  method="highs")
    # Only a proof of infeasibility (status 2) prunes; anything else keeps the letter.
    return res.status != 2


def _conjunctions(term: frozenset[Literal], lab: Labeling, n: int, eps: float
                  ) -> Iterator[list[Constraint]] | None:
    """The LPs of one DNF term: extreme atoms may add alternatives of their own."""
    choices = []
    for a, positive in sorted(term):
        r = _rows(lab.atoms[a], positive, n, eps)
        if r is None:
            return None
        choices.append(r)
    count = 1
    for c in choices:
        count *= len(c)
        if count > MAX_TERMS:
            return None

    def gen() -> Iterator[list[Constraint]]:
        for pick in itertools.product(*choices):
            yield [r for rows in pick for r in rows]
    return gen()


def impossible_letters(lab: Labeling, n_states: int, eps: float = PRUNE_EPS) -> list[int]:
    """The letters no belief of the simplex produces (sorted); [] when there are too many
    propositions to enumerate. Sound: see the module docstring."""
    P = len(lab.props)
    if P == 0 or P > MAX_PROPS:
        return []
    try:
        return _impossible(lab, n_states, eps, P)
    except _NoSolver:
        return []


def _impossible(lab: Labeling, n_states: int, eps: float, P: int) -> list[int]:
    eps = max(eps, PRUNE_EPS)
    belief_props = [i for i in range(P) if i not in lab.did]
    seen: dict[frozenset[Literal], bool] = {}
    work = [0]

    @functools.lru_cache(maxsize=None)
    def prop_dnf(i: int, value: bool) -> tuple[frozenset[Literal], ...] | None:
        d = _dnf(lab.props[i], value, MAX_TERMS)
        return None if d is None else tuple(d)

    def term_possible(term: frozenset[Literal]) -> bool:
        if term in seen:
            return seen[term]
        if work[0] > MAX_LP_WORK:      # spent: keep the letter without building its rows
            return True
        lps = _conjunctions(term, lab, n_states, eps)
        ok = lps is None
        for rows in lps or ():
            named = sum(len(x[0]) if kind == "row" else len(x) for kind, x, _ in rows)
            work[0] += (sum(kind == "row" for kind, _, _ in rows) + 2) * min(n_states,
                                                                              named + 1)
            if work[0] > MAX_LP_WORK or _feasible(rows, n_states):
                ok = True
                break
        seen[term] = ok
        return ok

    out = []
    # Letters that differ only in did(...) bits share their belief part: decide it once.
    decided: dict[int, bool] = {}
    mask = sum(1 << i for i in belief_props)
    for m in range(1 << P):
        key = m & mask
        if key not in decided:
            terms: list[frozenset[Literal]] | None = [frozenset()]
            for i in belief_props:
                d = prop_dnf(i, bool(m >> i & 1))
                if d is None or terms is None:
                    terms = None
                    break
                terms = [t | u for t in terms for u in d]
                if len(terms) > MAX_TERMS:
                    terms = None
                    break
            decided[key] = True if terms is None else any(term_possible(t) for t in terms)
        if not decided[key]:
            out.append(m)
    return out


def prune(dfa: DFA, impossible: list[int]) -> DFA:
    """``dfa`` with the ``impossible`` letters as don't-cares (see the module docstring); never
    more states than ``dfa``. The result records them in ``dont_care``."""
    if not impossible:
        return dfa
    bad = np.zeros(dfa.delta.shape[1], dtype=bool)
    bad[impossible] = True
    if bad.all():
        return dfa
    rep = int(np.flatnonzero(~bad)[0])
    delta = dfa.delta.copy()
    delta[:, bad] = delta[:, [rep]]
    cand = DFA(dfa.props, delta, dfa.init, dfa.accepting.copy(), dfa.trap).minimized()
    best = cand if cand.n_states <= dfa.n_states else dfa
    return best.with_dont_care(tuple(int(m) for m in impossible))
