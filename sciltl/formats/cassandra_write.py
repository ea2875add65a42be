"""Writer for Cassandra's ``.POMDP`` format, so a sciltl model can go to pomdp-solve, SARSOP/APPL
or POMDPs.jl (POMDPFiles).

The file is sparse: one ``T: a : s : s' p`` line per nonzero transition and one ``O: a : s' : o p``
line per nonzero observation probability, each number in Python's shortest exact form
(``repr(float)``, with ``.0`` before an exponent that lacks it), so reading the file back
gives the same arrays bit for bit. A row that every action shares is written once with ``*`` as
the action.

What the format cannot say, and what the writer does instead (``write_cassandra`` returns these
as notes, and writes them as ``#`` comments at the top of the file):

- several state variables: the states become one flat list, named ``x3_y4`` after their values
  when such names are identifiers, numbered otherwise;
- names that are not identifiers (``[A-Za-z][A-Za-z0-9_-]*``, not a keyword of the format):
  that list is written as a count and the names go into a comment;
- actions unavailable in a state: a row with no successor becomes a self-loop;
- rewards: a model read from a ``.POMDP`` file keeps its ``R:`` entries (``meta["rewards"]``) and
  gets them back; any other model has none, and ``R: * : * : * : * 0.0`` says so;
- the discount: the model's own (``meta["discount"]``), else ``DEFAULT_DISCOUNT``; sc-iLTL has
  none, but the solvers need one below 1.
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import IO, Any, Sequence

import numpy as np

from sciltl.core.model import Model

DEFAULT_DISCOUNT = 0.95
# pomdp-solve's lexer: a name is a letter followed by letters, digits, '_' and '-'.
_IDENT = re.compile(r"[A-Za-z][A-Za-z0-9_\-]*\Z")
# Its keywords, which a name must not be (the reader would take them for the keyword).
_KEYWORDS = frozenset(("discount", "values", "states", "actions", "observations", "T", "O", "R",
                       "uniform", "identity", "reward", "cost", "start", "include", "exclude",
                       "reset"))
_LIST_IN_COMMENT = 1000   # at most this many original names are listed in a comment


def _names_ok(names: Sequence[str]) -> bool:
    return (len(set(names)) == len(names)
            and all(_IDENT.match(n) and n not in _KEYWORDS for n in names))


def _space(kind: str, names: Sequence[str], notes: list[str]) -> tuple[list[str], str]:
    """(the label of each item in entries, what follows ``kind:`` in the header)."""
    n = len(names)
    if list(names) == [str(k) for k in range(n)]:
        return [str(k) for k in range(n)], str(n)
    if _names_ok(names):
        return list(names), " ".join(names)
    notes.append(f"the {kind} are numbered 0..{n - 1}: their names are not all identifiers "
                 f"(a letter, then letters, digits, '_' or '-'; no keyword of the format)")
    return [str(k) for k in range(n)], str(n)


def _state_names(m: Model, notes: list[str]) -> list[str] | None:
    """The states' names, or None to number them."""
    S, V = m.n_states, len(m.var_names)
    if V == 1:
        dom, col = m.domains[0], m.values[:, 0]
        if m.var_names[0] != "state":
            notes.append(f"the state variable `{m.var_names[0]}` is not named in the file: "
                         f"predicates name its values through `state`")
        if tuple(dom) == tuple(range(S)) and np.array_equal(col, np.arange(S)):
            return None
        names = [str(dom[k]) for k in col.tolist()]
    else:
        names = ["_".join(f"{vn}{m.domains[v][k]}" for v, (vn, k) in
                          enumerate(zip(m.var_names, row))) for row in m.values.tolist()]
        notes.append(f"the {V} state variables ({', '.join(m.var_names)}) are flattened into one "
                     f"list of {S} states" + (", named after their values" if _names_ok(names)
                                              else ""))
    if _names_ok(names):
        return names
    if V == 1:
        notes.append(f"the states are numbered 0..{S - 1}: their names are not all identifiers")
    return None


def _num(x: float) -> str:
    """The shortest exact ``repr``, with a digit after a decimal point before any exponent
    (``1.0e-05``, not ``1e-05``): pomdp-solve's grammar wants both, and the value is the same."""
    r = repr(float(x))
    mant, e, exp = r.partition("e")
    return f"{mant}.0e{exp}" if e and "." not in mant else r


def _rewards(m: Model, notes: list[str]) -> list[list[Any]]:
    """The model's ``R:`` entries, checked (the meta may come from a user's YAML file)."""
    raw = m.meta.get("rewards")
    if not raw:
        return []
    sizes = (m.n_actions, m.n_states, m.n_states, m.n_obs)
    out: list[list[Any]] = []
    for e in raw:
        ok = (isinstance(e, (list, tuple)) and len(e) == 5
              and all(x is None or (isinstance(x, int) and not isinstance(x, bool) and 0 <= x < n)
                      for x, n in zip(e[:4], sizes))
              and isinstance(e[4], (int, float)) and not isinstance(e[4], bool)
              and np.isfinite(e[4]))
        if not ok:
            notes.append("meta.rewards is not a list of [action, state, successor, observation, "
                         "value] entries for this model: the rewards are written as zero")
            return []
        out.append(list(e))
    return out


def _obs_rows(m: Model, a: int) -> list[tuple[list[int], list[float]]]:
    """Action ``a``'s observation rows from the sparse table: ``(observations, probabilities)``
    per state, ascending, zeros left out (the file is sparse)."""
    ptr = np.asarray(m.O_indptr[a], np.int64)
    idx, prb = np.asarray(m.O_indices[a]), np.asarray(m.O_probs[a], float)
    keep = prb != 0.0
    if not keep.all():    # a model built by hand may store a zero
        rows = np.repeat(np.arange(m.n_states), np.diff(ptr))
        ptr = np.concatenate(([0], np.cumsum(np.bincount(rows[keep], minlength=m.n_states))))
        idx, prb = idx[keep], prb[keep]
    bounds = ptr.tolist()
    i_l, p_l = idx.tolist(), prb.tolist()
    return [(i_l[bounds[s]:bounds[s + 1]], p_l[bounds[s]:bounds[s + 1]])
            for s in range(m.n_states)]


def write_cassandra(model: Model, out: str | Path | IO[str],
                    discount: float | None = None) -> list[str]:
    """Write ``model`` as a ``.POMDP`` file (see the module doc); returns the notes on what the
    format could not say. ``discount`` overrides the model's own."""
    if isinstance(out, (str, Path)):
        with open(out, "w", encoding="utf-8") as fh:
            return write_cassandra(model, fh, discount)
    m = model
    S, A = m.n_states, m.n_actions
    notes: list[str] = []
    names = _state_names(m, notes)
    st = names if names is not None else [str(k) for k in range(S)]
    st_head = " ".join(names) if names is not None else str(S)
    ac, ac_head = _space("actions", m.actions, notes)
    ob, ob_head = _space("observations", m.observations, notes)
    if discount is None:
        d = m.meta.get("discount")
        if isinstance(d, (int, float)) and not isinstance(d, bool) and 0 <= d <= 1:
            discount = float(d)
        else:
            discount = DEFAULT_DISCOUNT
            notes.append(f"the model has no discount: {DEFAULT_DISCOUNT} is written (sc-iLTL "
                         f"does not discount; the solvers need one)")
    values = "cost" if m.meta.get("values") == "cost" else "reward"
    rewards = _rewards(m, notes)
    if not rewards:
        notes.append("the model has no rewards: every reward is 0")

    # Transition rows: (indices, probabilities) per action and state; an unavailable action's
    # empty row becomes a self-loop (every row of the format sums to 1).
    loops = 0
    rows: list[list[tuple[list[int], list[float]]]] = []
    for a in range(A):
        ptr = m.T_indptr[a]
        idx, prb = m.T_indices[a], m.T_probs[a]
        ra = []
        for s in range(S):
            i, p = idx[ptr[s]:ptr[s + 1]], prb[ptr[s]:ptr[s + 1]]
            keep = p != 0.0
            r = (i[keep].tolist(), p[keep].tolist())
            if not r[0]:
                r = ([s], [1.0])
                loops += 1
            ra.append(r)
        rows.append(ra)
    if loops:
        notes.append(f"{loops} (action, state) pairs have no successor (the action is unavailable "
                     f"there): each is written as a self-loop")

    w = out.write
    w(f"# {m.name}: written by sciltl (sciltlc model export --to pomdp)\n")
    for n in notes:
        w(f"# note: {n}\n")
    for kind, labels, orig in (("action", ac, m.actions), ("observation", ob, m.observations)):
        if labels != list(orig) and len(orig) <= _LIST_IN_COMMENT:
            for k, nm in enumerate(orig):
                w(f"# {kind} {k}: {nm!r}\n")
    if names is None and len(m.var_names) > 1 and S <= _LIST_IN_COMMENT:
        for s in range(S):
            w(f"# state {s}: {m.state_name(s)}\n")
    w(f"discount: {_num(discount)}\nvalues: {values}\nstates: {st_head}\n"
      f"actions: {ac_head}\nobservations: {ob_head}\n")
    init = np.asarray(m.init, float)
    nz = np.flatnonzero(init)
    if np.array_equal(init, np.full(S, 1.0 / S)):
        w("start: uniform\n")
    elif nz.size == 1 and init[nz[0]] == 1.0 and names is not None:
        # Only a name: "start: 3" would be read as the first number of a start vector.
        w(f"start: {st[int(nz[0])]}\n")
    elif np.array_equal(init, (init > 0) / nz.size):
        w("start include: " + " ".join(st[k] for k in nz.tolist()) + "\n")
    else:
        w("start: " + " ".join(_num(x) for x in init.tolist()) + "\n")
    w("\n")
    every: list[int | None] = [None]    # one line for all actions: '*'
    for s in range(S):
        shared = A > 1 and all(rows[a][s] == rows[0][s] for a in range(1, A))
        for aa in (every if shared else range(A)):
            succ, prob = rows[0 if aa is None else aa][s]
            lab = "*" if aa is None else ac[aa]
            w("".join(f"T: {lab} : {st[s]} : {st[t]} {_num(q)}\n" for t, q in zip(succ, prob)))
    w("\n")
    orows = [_obs_rows(m, a) for a in range(A)]
    for s in range(S):
        shared = A > 1 and all(orows[a][s] == orows[0][s] for a in range(1, A))
        for aa in (every if shared else range(A)):
            obs, prob = orows[0 if aa is None else aa][s]
            lab = "*" if aa is None else ac[aa]
            w("".join(f"O: {lab} : {st[s]} : {ob[o]} {_num(q)}\n" for o, q in zip(obs, prob)))
    w("\n")
    if not rewards:
        w("R: * : * : * : * 0.0\n")
    spaces = (ac, st, st, ob)
    for e in rewards:
        w("R: " + " : ".join("*" if x is None else sp[x] for x, sp in zip(e[:4], spaces))
          + f" {_num(e[4])}\n")
    return notes


__all__ = ["write_cassandra", "DEFAULT_DISCOUNT"]
