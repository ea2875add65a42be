"""MCTS on the product belief MDP (SEMANTICS §8, the paper's Algorithm 1), compiled with numba.

The tree lives in preallocated arrays: per node its DFA state, status, visit count, the slice of
a shared pool that holds its exact belief (support indices and probabilities), the observation
that led to it and its next sibling; per (node, action) the visit count, the running mean of the
return and the first child. Children of an action are a linked list of observation nodes, so a
model with many observations costs only the children actually seen. When an array is full the
compiled search stops before the next simulation, the Python side doubles it and the search goes
on: nothing in the hot loop allocates.

A simulation samples ``s ~ B(root)``, descends by UCB1 (untried actions first, ties broken at
random), samples ``s' ~ T(s, a, ·)`` and ``o ~ O(a, s', ·)``, adds one node with its exact
belief, then rolls out to ``d_max`` actions from the root, updating the exact belief and the DFA
state at every step. The return is 1 if the DFA reaches acceptance within ``d_max`` actions (the
path ends there), 0 on the trap or at the depth limit.

Every random draw comes from a xoshiro256** generator whose state is an array owned by the
engine, so the same seed gives the same tree, bit for bit, independent of any global state.

Importing this module imports numba (compiled functions are cached on disk; the first call in a
fresh checkout compiles them, which takes a while once). ``sciltl.runtime`` does not import it.
"""
from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

from sciltl.core.dfa import DFA
from sciltl.runtime.belief import SparseBelief
from sciltl.runtime.limits import MAX_TREE_NODES
from sciltl.runtime.labeling_eval import CompiledLabeling, compile_labeling
from sciltl.core.labels import Labeling
from sciltl.core.model import Model
from sciltl.runtime.product import dfa_distance

ROLLOUTS = {"uniform": 0, "greedy": 1}
# sqrt(log N) and 1/sqrt(n) for small counts, looked up by UCB1 (index 0 unused: max(N, 1)).
_NTAB = 1 << 14
_SQLOG = np.sqrt(np.log(np.maximum(np.arange(_NTAB), 1).astype(np.float64)))
_RSQ = 1.0 / np.sqrt(np.maximum(np.arange(_NTAB), 1).astype(np.float64))
ST_RUNNING, ST_ACCEPT, ST_TRAP, ST_STUCK = 0, 1, 2, 3
_MASK64 = (1 << 64) - 1


# ---------------------------------------------------------------------------------------------
# Random numbers: xoshiro256**, state in a uint64[4] array.

def seed_state(seed: int) -> np.ndarray:
    """A xoshiro256** state from an integer seed, by splitmix64 (as its authors recommend)."""
    x = int(seed) & _MASK64
    out = np.empty(4, dtype=np.uint64)
    for i in range(4):
        x = (x + 0x9E3779B97F4A7C15) & _MASK64
        z = x
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
        out[i] = z ^ (z >> 31)
    return out


@njit(cache=True, inline="always")
def _rotl(x, k):
    return (x << np.uint64(k)) | (x >> np.uint64(64 - k))


@njit(cache=True, inline="always")
def _next_u64(st):
    s0 = st[0]
    s1 = st[1]
    s2 = st[2]
    s3 = st[3]
    result = _rotl(s1 * np.uint64(5), 7) * np.uint64(9)
    t = s1 << np.uint64(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = _rotl(s3, 45)
    st[0] = s0
    st[1] = s1
    st[2] = s2
    st[3] = s3
    return result


@njit(cache=True, inline="always")
def _rand(st):
    """Uniform in [0, 1) with 53 random bits."""
    return np.float64(_next_u64(st) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True, inline="always")
def _randint(st, n):
    k = np.int64(_rand(st) * n)
    return k if k < n else n - 1


# ---------------------------------------------------------------------------------------------
# Beliefs and labels on supports.

@njit(cache=True)
def _scatter_ell(bidx, bp, boff, blen, scale, a, E_idx, E_p, E_lo, E_hi, acc):
    """``acc += Σ_s scale·b(s) T(s, a, ·)`` over padded rows; returns the range of
    successors touched and the number of entries read."""
    lo = acc.shape[0]
    hi = -1
    K = E_idx.shape[2]
    Ei = E_idx[a]
    Ep = E_p[a]
    rl = E_lo[a]
    rh = E_hi[a]
    for k in range(blen):
        s = np.uint32(bidx[boff + k])
        p = bp[boff + k] * scale
        for i in range(K):
            acc[Ei[s, i]] += p * Ep[s, i]
        lo = min(lo, rl[s])
        hi = max(hi, rh[s])
    return lo, hi, K * blen


@njit(cache=True)
def _scatter_csr(bidx, bp, boff, blen, scale, a, T_ptr, T_idx, T_p, acc):
    """As ``_scatter_ell``, over the CSR rows."""
    lo = acc.shape[0]
    hi = -1
    ne = 0
    for k in range(blen):
        s = bidx[boff + k]
        p = bp[boff + k] * scale
        e0 = T_ptr[a, s]
        e1 = T_ptr[a, s + 1]
        ne += e1 - e0
        for e in range(e0, e1):
            j = T_idx[e]
            acc[j] += p * T_p[e]
            lo = min(lo, j)
            hi = max(hi, j)
    return lo, hi, ne


@njit(cache=True)
def _harvest_range(lo, hi, Ow, acc, didx, dp, doff):
    """Read the merged successors back from ``acc[lo:hi+1]`` (and zero it), weighted by the
    observation likelihoods ``Ow``: the positive ones go to ``d[doff:]`` in index order.

    Four lanes of total, max and min: with one, every entry waited for the previous one's
    floating-point add (4 cycles each; on a 16×16 grid the range is ~256 wide). The lanes'
    totals are added once at the end, a fixed order: the same input gives the same bits."""
    n = 0
    t0 = t1 = t2 = t3 = 0.0
    x0 = x1 = x2 = x3 = 0.0
    m0 = m1 = m2 = m3 = np.inf
    j = lo
    while j + 3 <= hi:
        v0 = acc[j] * Ow[j]
        v1 = acc[j + 1] * Ow[j + 1]
        v2 = acc[j + 2] * Ow[j + 2]
        v3 = acc[j + 3] * Ow[j + 3]
        acc[j] = 0.0
        acc[j + 1] = 0.0
        acc[j + 2] = 0.0
        acc[j + 3] = 0.0
        didx[doff + n] = j     # branch-free (room: doff + hi - lo < len(didx))
        dp[doff + n] = v0
        n += v0 > 0.0
        didx[doff + n] = j + 1
        dp[doff + n] = v1
        n += v1 > 0.0
        didx[doff + n] = j + 2
        dp[doff + n] = v2
        n += v2 > 0.0
        didx[doff + n] = j + 3
        dp[doff + n] = v3
        n += v3 > 0.0
        t0 += v0
        t1 += v1
        t2 += v2
        t3 += v3
        x0 = max(x0, v0)
        x1 = max(x1, v1)
        x2 = max(x2, v2)
        x3 = max(x3, v3)
        m0 = min(m0, v0 if v0 > 0.0 else np.inf)
        m1 = min(m1, v1 if v1 > 0.0 else np.inf)
        m2 = min(m2, v2 if v2 > 0.0 else np.inf)
        m3 = min(m3, v3 if v3 > 0.0 else np.inf)
        j += 4
    # The last entries, one lane. Written out like _harvest_edges' body rather than through
    # a shared helper: the helper made the 16×16 5–20% slower (measured side by side).
    while j <= hi:
        v0 = acc[j] * Ow[j]
        acc[j] = 0.0
        didx[doff + n] = j
        dp[doff + n] = v0
        n += v0 > 0.0
        t0 += v0
        x0 = max(x0, v0)
        m0 = min(m0, v0 if v0 > 0.0 else np.inf)
        j += 1
    return n, (t0 + t1) + (t2 + t3), max(max(x0, x1), max(x2, x3)), \
        min(min(m0, m1), min(m2, m3))


@njit(cache=True)
def _harvest_edges(bidx, boff, blen, a, T_ptr, T_idx, Ow, acc, didx, dp, doff):
    """As ``_harvest_range``, finding the successors by walking the edges again (for a wide
    range); they come in the order first reached."""
    n = 0
    tot = 0.0
    vmax = 0.0
    vmin = np.inf
    for k in range(blen):
        s = bidx[boff + k]
        for e in range(T_ptr[a, s], T_ptr[a, s + 1]):
            j = T_idx[e]
            w = acc[j]
            if w != 0.0:
                acc[j] = 0.0
                v = w * Ow[j]
                didx[doff + n] = j
                dp[doff + n] = v
                n += v > 0.0
                tot += v
                vmax = max(vmax, v)
                vmin = min(vmin, v if v > 0.0 else np.inf)
    return n, tot, vmax, vmin


@njit(cache=True, inline="always")
def _update(bidx, bp, boff, blen, scale, a, o, T_ptr, T_idx, T_p, E_idx, E_p, E_lo, E_hi, ell,
            Ot, o_act, acc, didx, dp, doff):
    """One pass of the exact belief update: ``v(j) = O(a, j, o) · Σ_s scale·b(s) T(s, a, j)``
    for the states ``j`` with ``v(j) > 0``, written unnormalized at ``d[doff:]``.

    Returns ``(n, tot, vmax, vmin)``: the support size, ``Σ_j v(j)`` and the largest and
    smallest ``v(j)``, so the caller can normalize or judge labels by ``v / tot``; ``n = 0``
    when ``o`` has probability 0. The belief passed in may itself be unnormalized: ``scale``
    (the reciprocal of its total) is applied once per support state.

    Successors are merged in the dense ``acc`` (all zero between calls). Scattering only adds
    into ``acc`` and widens the range of successors touched (from each row's precomputed
    lowest and highest successor); the merged entries are then read back by scanning that
    range when it is compact (the common case: states whose variables are close have close
    indices: under ``4·blen + 64`` wide), else by walking the edges again. No touched list, no sort, one store per edge.
    With ``ell`` the rows are padded to one length (``E_*``; a pad adds ``+0.0`` to a real
    successor of its row, which changes nothing), so the inner loop has a fixed trip count
    and no row pointers to load; otherwise the CSR arrays ``T_*`` are read. Both give the
    same sums in the same order, and the choice of read-back depends only on the support, so
    they give the same posterior bit for bit. The pieces are separate functions: with both read-backs in
    one body the compiler made the common one half as fast."""
    if ell:
        lo, hi, ne = _scatter_ell(bidx, bp, boff, blen, scale, a, E_idx, E_p, E_lo, E_hi, acc)
    else:
        lo, hi, ne = _scatter_csr(bidx, bp, boff, blen, scale, a, T_ptr, T_idx, T_p, acc)
    Ow = Ot[o_act[a], o]
    if hi - lo < 4 * blen + 64:
        n, tot, vmax, vmin = _harvest_range(lo, hi, Ow, acc, didx, dp, doff)
    else:
        n, tot, vmax, vmin = _harvest_edges(bidx, boff, blen, a, T_ptr, T_idx, Ow, acc, didx,
                                            dp, doff)
    if not tot > 0.0:
        n = 0
    return n, tot, vmax, vmin


@njit(cache=True, inline="always")
def _bupdate(bidx, bp, boff, blen, a, o, T_ptr, T_idx, T_p, E_idx, E_p, E_lo, E_hi, ell, Ot,
             o_act, acc, didx, dp, doff):
    """Exact posterior of the (normalized) belief at ``b[boff:boff+blen]`` after ``(a, o)``,
    normalized at ``d[doff:]``; returns its support size, 0 when ``o`` has probability 0."""
    n, tot, vmax, vmin = _update(bidx, bp, boff, blen, 1.0, a, o, T_ptr, T_idx, T_p, E_idx,
                                 E_p, E_lo, E_hi, ell, Ot, o_act, acc, didx, dp, doff)
    for k in range(n):
        dp[doff + k] = dp[doff + k] / tot
    return n


@njit(cache=True, inline="always")
def _holds(op, v, c, eps):
    if op == 0:
        return v > c + eps
    if op == 1:
        return v >= c - eps
    if op == 2:
        return v < c - eps
    return v <= c + eps


@njit(cache=True)
def _run_programs(prog_op, prog_arg, prop_start, truth, stack):
    """The letter from atom truths, by running every proposition's postfix program."""
    m = 0
    for pi in range(prop_start.shape[0] - 1):
        sp = 0
        for k in range(prop_start[pi], prop_start[pi + 1]):
            op = prog_op[k]
            arg = prog_arg[k]
            if op == 0:
                stack[sp] = truth[arg]
                sp += 1
            elif op == 1:
                stack[sp] = arg != 0
                sp += 1
            elif op == 2:
                stack[sp - 1] = not stack[sp - 1]
            else:
                nt = 0   # true operands among the top ``arg``
                for t in range(sp - arg, sp):
                    if stack[t]:
                        nt += 1
                sp -= arg
                stack[sp] = (nt == arg) if op == 3 else (nt > 0)
                sp += 1
        if stack[0]:
            m |= 1 << pi
    return m


@njit(cache=True, inline="always")
def _letter(bidx, bp, boff, blen, slo, shi, tot, vmax, vmin, have_ext, inv_ptr, inv_atom,
            inv_coef,
            atom_kind, atom_op, atom_c, atom_size, atom_all, any_all, prog_op, prog_arg,
            prop_start, prop_atom, simple, eps, val, cnt, truth, stack):
    """The DFA letter of the belief ``b[boff:boff+blen] / tot`` (``tot = 1`` for a normalized
    one: the values are then exactly those of the plain sums).

    Extreme atoms over every state (``‖b‖∞`` and the like, ``atom_all``) take the support's
    max/min, which the caller may pass (``have_ext``, from the update that produced the
    belief) or which one tight pass finds; the others go through the inverted index (which
    leaves those out), so a support state costs only the atoms that really single it out.
    An atom's value is its sum or extreme over the unnormalized entries, divided by ``tot``
    once (for extremes that is exactly the extreme of the quotients). ``[slo, shi]`` holds
    every support state's index: when the inverted index has no entry in it, its pass is
    skipped (a grid's landing atom names a block of states the belief is far from)."""
    na = atom_kind.shape[0]
    gmax = vmax
    gmin = vmin
    if any_all and not have_ext:
        gmax = -1.0
        gmin = np.inf
        for k in range(blen):
            p = bp[boff + k]
            gmax = max(gmax, p)
            gmin = min(gmin, p)
    for i in range(na):
        k = atom_kind[i]
        if atom_all[i]:
            cnt[i] = blen
            val[i] = gmax if k == 1 else gmin
        else:
            cnt[i] = 0
            if k == 0:
                val[i] = 0.0
            elif k == 1:
                val[i] = -1.0    # below every probability
            else:
                val[i] = np.inf  # above every probability
    if inv_ptr[shi + 1] > inv_ptr[slo]:
        for k in range(blen):
            s = bidx[boff + k]
            e0 = inv_ptr[s]
            e1 = inv_ptr[s + 1]
            if e0 == e1:
                continue
            p = bp[boff + k]
            for e in range(e0, e1):
                i = inv_atom[e]
                kd = atom_kind[i]
                if kd == 0:
                    val[i] += inv_coef[e] * p
                elif kd == 1:
                    cnt[i] += 1
                    if p > val[i]:
                        val[i] = p
                else:
                    cnt[i] += 1
                    if p < val[i]:
                        val[i] = p
    for i in range(na):
        v = val[i]
        kd = atom_kind[i]
        if kd != 0:
            if cnt[i] < atom_size[i]:
                # A state of the index set outside the support has probability 0.
                v = max(v, 0.0) if kd == 1 else 0.0
            elif cnt[i] == 0:
                v = 0.0
        if tot != 1.0:
            v = v / tot
        truth[i] = _holds(atom_op[i], v, atom_c[i], eps)
    if simple:
        m = 0
        for pi in range(prop_atom.shape[0]):
            if truth[prop_atom[pi]]:
                m |= 1 << pi
        return m
    return _run_programs(prog_op, prog_arg, prop_start, truth, stack)


@njit(cache=True)
def _allowed(bidx, boff, blen, avail, has_avail, ok):
    """Mark the actions available in every support state; returns how many."""
    A = ok.shape[0]
    cntok = 0
    for a in range(A):
        good = True
        if has_avail:
            for k in range(blen):
                if avail[a, bidx[boff + k]] == 0:
                    good = False
                    break
        ok[a] = 1 if good else 0
        if good:
            cntok += 1
    return cntok


@njit(cache=True, inline="always")
def _sample_T(s, a, T_ptr, T_idx, T_p, st):
    u = _rand(st)
    lo = T_ptr[a, s]
    hi = T_ptr[a, s + 1]
    for e in range(lo, hi):
        u -= T_p[e]
        if u < 0.0:
            return T_idx[e]
    return T_idx[hi - 1]   # u left over by rounding


@njit(cache=True, inline="always")
def _sample_O(a, s2, O, st):
    u = _rand(st)
    Z = O.shape[2]
    last = 0
    for o in range(Z):
        p = O[a, s2, o]
        if p > 0.0:
            last = o
            u -= p
            if u < 0.0:
                return o
    return last


# ---------------------------------------------------------------------------------------------
# Rollouts.

@njit(cache=True)
def _greedy(bidx, bp, boff, blen, scale, q, ok, has_avail, T_ptr, T_idx, T_p, E_idx, E_p,
            E_lo, E_hi, ell, ones, inv_ptr, inv_atom, inv_coef, atom_kind, atom_op, atom_c,
            atom_size, atom_all, any_all, prog_op, prog_arg, prop_start, prop_atom, simple, eps,
            delta, dist, acc, val, cnt, truth, stack, cand, pidx, pp, st):
    """The informed rollout choice: uniform over the allowed actions whose predicted belief
    (after the action, before the observation) has a letter that takes the DFA closest to
    acceptance (distance in the DFA graph; the trap is farthest).

    The prediction is the update's own pass with every observation likelihood 1 (``ones``),
    on the rollout's unnormalized belief (``scale``), judged by its total like a real step."""
    A = ok.shape[0]
    best = 1 << 30
    nbest = 0
    for a in range(A):
        if has_avail and ok[a] == 0:
            continue
        # _update's steps, written out as in _rollout: through _update (inlined or not) the
        # 4x4's greedy rollout ran 26% slower, measured side by side
        if ell:
            lo, hi, ne = _scatter_ell(bidx, bp, boff, blen, scale, a, E_idx, E_p, E_lo, E_hi,
                                      acc)
        else:
            lo, hi, ne = _scatter_csr(bidx, bp, boff, blen, scale, a, T_ptr, T_idx, T_p, acc)
        if hi - lo < 4 * blen + 64:
            n, tot, vmax, vmin = _harvest_range(lo, hi, ones, acc, pidx, pp, 0)
        else:
            n, tot, vmax, vmin = _harvest_edges(bidx, boff, blen, a, T_ptr, T_idx, ones, acc,
                                                pidx, pp, 0)
        if n == 0 or not tot > 0.0:   # no successors: a stochastic model has none such
            n, lo, hi, tot = 0, 0, 0, 1.0
        m = _letter(pidx, pp, 0, n, lo, hi, tot, vmax, vmin, n > 0, inv_ptr, inv_atom,
                    inv_coef, atom_kind, atom_op, atom_c, atom_size, atom_all, any_all, prog_op,
                    prog_arg, prop_start, prop_atom, simple, eps, val, cnt, truth, stack)
        d = dist[delta[q, m]]
        if d < best:
            best = d
            nbest = 0
        if d == best:
            cand[nbest] = a
            nbest += 1
    return cand[_randint(st, nbest)]


@njit(cache=True)
def _rollout(s, bidx, bp, boff, blen, q, depth, dmax, policy, geps,
             T_ptr, T_idx, T_p, E_idx, E_p, E_lo, E_hi, ell, O, Ot, o_act, avail,
             has_avail,
             inv_ptr, inv_atom, inv_coef, atom_kind, atom_op, atom_c, atom_size, atom_all,
             any_all, prog_op, prog_arg, prop_start, prop_atom, simple, eps,
             delta, accepting, trap, dist,
             acc, ones, rb_idx, rb_p, val, cnt, truth, stack, ok, cand, pidx, pp, st):
    """Return of a rollout from the belief at ``b[boff:boff+blen]`` (DFA state ``q``, hidden
    state ``s``, ``depth`` actions from the root): 1 if acceptance comes within ``dmax``.

    Policies: ``0`` uniform over the allowed actions; ``1`` the greedy choice of ``_greedy``
    with probability ``1 - geps``, uniform otherwise. Everything is passed as plain arrays:
    tuples of arrays cost reference counting at every call, which showed in profiles.

    The rollout's beliefs stay unnormalized (the update's total is carried along and folded
    into the next update, once per support state), and their labels come from the update's
    own max/min: one pass over the successors per step, plus the inverted index for the
    atoms that need it."""
    S = acc.shape[0]
    A = ok.shape[0]
    buf = 0
    scale = 1.0
    while depth < dmax:
        nok = A
        if has_avail:
            nok = _allowed(bidx, boff, blen, avail, True, ok)
            if nok == 0:
                return 0.0
        if policy == 1 and (geps <= 0.0 or _rand(st) >= geps):
            a = _greedy(bidx, bp, boff, blen, scale, q, ok, has_avail, T_ptr, T_idx, T_p,
                        E_idx, E_p, E_lo, E_hi, ell, ones, inv_ptr, inv_atom, inv_coef,
                        atom_kind, atom_op, atom_c, atom_size, atom_all, any_all, prog_op,
                        prog_arg, prop_start, prop_atom, simple, eps, delta, dist, acc, val,
                        cnt, truth, stack, cand, pidx, pp, st)
        else:
            a = _randint(st, nok)
            if has_avail:
                for b in range(A):
                    if ok[b] == 1:
                        if a == 0:
                            a = b
                            break
                        a -= 1
        s2 = _sample_T(s, a, T_ptr, T_idx, T_p, st)
        o = _sample_O(a, s2, O, st)
        doff = buf * S
        # _update's steps, written out: through the extra call this loop ran at half speed
        if ell:
            lo, hi, ne = _scatter_ell(bidx, bp, boff, blen, scale, a, E_idx, E_p, E_lo, E_hi,
                                      acc)
        else:
            lo, hi, ne = _scatter_csr(bidx, bp, boff, blen, scale, a, T_ptr, T_idx, T_p, acc)
        if hi - lo < 4 * blen + 64:
            n, tot, vmax, vmin = _harvest_range(lo, hi, Ot[o_act[a], o], acc, rb_idx, rb_p, doff)
        else:
            n, tot, vmax, vmin = _harvest_edges(bidx, boff, blen, a, T_ptr, T_idx,
                                                Ot[o_act[a], o], acc, rb_idx, rb_p, doff)
        if not tot > 0.0:
            n = 0
        if n == 0:
            return 0.0
        m = _letter(rb_idx, rb_p, doff, n, lo, hi, tot, vmax, vmin, True, inv_ptr, inv_atom, inv_coef,
                    atom_kind, atom_op, atom_c, atom_size, atom_all, any_all, prog_op, prog_arg,
                    prop_start, prop_atom, simple, eps, val, cnt, truth, stack)
        q = delta[q, m]
        if accepting[q]:
            return 1.0
        if q == trap:
            return 0.0
        bidx = rb_idx
        bp = rb_p
        boff = doff
        blen = n
        scale = 1.0 / tot
        buf = 1 - buf
        s = s2
        depth += 1
    return 0.0


# ---------------------------------------------------------------------------------------------
# The tree.

@njit(cache=True)
def _new_root(q, n, model, dfa, scr, tree):
    """Node 0 of an empty tree, whose belief the caller has written at the start of the pool."""
    T_ptr, T_idx, T_p, E_idx, E_p, E_lo, E_hi, ell, O, Ot, o_act, avail, has_avail = model
    delta, accepting, trap, dist = dfa
    node_q, node_status, node_N, node_boff, node_blen, node_obs, node_sib, \
        act_N, act_V, act_child, act_ok, pool_idx, pool_p, ctr = tree
    ok = scr[8]
    A = ok.shape[0]
    node_q[0] = q
    node_N[0] = 0
    node_obs[0] = -1
    node_sib[0] = -1
    node_boff[0] = 0
    node_blen[0] = n
    for b in range(A):
        act_N[b] = 0
        act_V[b] = 0.0
        act_child[b] = -1
        act_ok[b] = 1
    ctr[0] = 1
    ctr[1] = n
    node_status[0] = _status(q, n, accepting, trap)
    if node_status[0] == ST_RUNNING and has_avail:
        if _allowed(pool_idx, 0, n, avail, True, ok) == 0:
            node_status[0] = ST_STUCK
        for b in range(A):
            act_ok[b] = ok[b]


@njit(cache=True, inline="always")
def _status(q, n, accepting, trap):
    if accepting[q]:
        return ST_ACCEPT
    if q == trap:
        return ST_TRAP
    if n == 0:
        return ST_STUCK
    return ST_RUNNING


@njit(cache=True, nogil=True)   # lets a Dask worker's event loop run during a search
def _search(n_sims, dmax, c, policy, geps, model, lab, eps, dfa, scr, tree, path, cdf, sqlog,
            rsq, st):
    """Run up to ``n_sims`` simulations from node 0; returns how many ran.

    Stops early, before a simulation, when the node arrays or the belief pool could overflow
    during it; the caller grows them and calls again. The tuples are unpacked once, here."""
    T_ptr, T_idx, T_p, E_idx, E_p, E_lo, E_hi, ell, O, Ot, o_act, avail, has_avail = model
    inv_ptr, inv_atom, inv_coef, atom_kind, atom_op, atom_c, atom_size, atom_all, any_all, \
        prog_op, prog_arg, prop_start, prop_atom, simple = lab
    delta, accepting, trap, dist = dfa
    acc, ones, rb_idx, rb_p, val, cnt, truth, stack, ok, cand, pidx, pp = scr
    node_q, node_status, node_N, node_boff, node_blen, node_obs, node_sib, \
        act_N, act_V, act_child, act_ok, pool_idx, pool_p, ctr = tree
    S = acc.shape[0]
    A = ok.shape[0]
    ntab = sqlog.shape[0]
    if node_status[0] != ST_RUNNING:
        return 0
    # Cumulative root belief, for s ~ B(root) by bisection.
    off = node_boff[0]
    nr = node_blen[0]
    tot = 0.0
    for k in range(nr):
        tot += pool_p[off + k]
        cdf[k] = tot
    done = 0
    for _ in range(n_sims):
        if ctr[0] + 1 > node_q.shape[0] or ctr[1] + S > pool_idx.shape[0]:
            break
        u = _rand(st) * tot
        lo = 0
        hi = nr - 1
        while lo < hi:
            mid = (lo + hi) // 2
            if cdf[mid] > u:
                hi = mid
            else:
                lo = mid + 1
        s = pool_idx[off + lo]
        node = 0
        depth = 0
        plen = 0
        R = 0.0
        while depth < dmax:
            # UCB1 over the allowed actions; untried ones score +inf; ties uniformly at random.
            nn = node_N[node]
            sl = sqlog[nn] if nn < ntab else math.sqrt(math.log(nn))
            best = -1.0
            a = -1
            nties = 0
            for b in range(A):
                k = node * A + b
                if act_ok[k] == 0:
                    continue
                nb = act_N[k]
                if nb == 0:
                    score = np.inf
                else:
                    # c·sqrt(log N / n) with both roots from tables: this loop runs at every
                    # tree level of every simulation and sqrt/log dominated it
                    score = act_V[k] + c * sl * (rsq[nb] if nb < ntab else 1.0 / math.sqrt(nb))
                if a < 0 or score > best:
                    best = score
                    a = b
                    nties = 1
                elif score == best:
                    nties += 1
                    if _randint(st, nties) == 0:
                        a = b
            ka = node * A + a
            path[plen] = ka
            plen += 1
            s2 = _sample_T(s, a, T_ptr, T_idx, T_p, st)
            o = _sample_O(a, s2, O, st)
            child = act_child[ka]
            while child >= 0 and node_obs[child] != o:
                child = node_sib[child]
            depth += 1
            if child >= 0:
                stc = node_status[child]
                if stc != ST_RUNNING:
                    node_N[child] += 1
                    if stc == ST_ACCEPT:
                        R = 1.0
                    break
                node = child
                s = s2
                continue
            # Expand: the new node (node, a, o) with its exact belief and DFA state.
            child = ctr[0]
            ctr[0] += 1
            boff = ctr[1]
            n = _bupdate(pool_idx, pool_p, node_boff[node], node_blen[node], a, o,
                         T_ptr, T_idx, T_p, E_idx, E_p, E_lo, E_hi, ell, Ot, o_act, acc,
                         pool_idx, pool_p, boff)
            ctr[1] += n
            q = node_q[node]
            if n > 0:
                q = delta[q, _letter(pool_idx, pool_p, boff, n, 0, S - 1, 1.0, 0.0, 0.0, False, inv_ptr,
                                     inv_atom, inv_coef, atom_kind, atom_op, atom_c, atom_size,
                                     atom_all, any_all, prog_op, prog_arg, prop_start,
                                     prop_atom, simple, eps, val, cnt, truth, stack)]
            node_q[child] = q
            node_N[child] = 1
            node_obs[child] = o
            node_boff[child] = boff
            node_blen[child] = n
            node_sib[child] = act_child[ka]
            act_child[ka] = child
            for b in range(A):
                act_N[child * A + b] = 0
                act_V[child * A + b] = 0.0
                act_child[child * A + b] = -1
                act_ok[child * A + b] = 1
            stc = _status(q, n, accepting, trap)
            if stc == ST_RUNNING and has_avail:
                if _allowed(pool_idx, boff, n, avail, True, ok) == 0:
                    stc = ST_STUCK
                for b in range(A):
                    act_ok[child * A + b] = ok[b]
            node_status[child] = stc
            if stc == ST_ACCEPT:
                R = 1.0
            elif stc == ST_RUNNING:
                R = _rollout(s2, pool_idx, pool_p, boff, n, q, depth, dmax, policy, geps,
                             T_ptr, T_idx, T_p, E_idx, E_p, E_lo, E_hi, ell, O, Ot, o_act, avail,
                             has_avail,
                             inv_ptr, inv_atom, inv_coef, atom_kind, atom_op, atom_c, atom_size,
                             atom_all, any_all, prog_op, prog_arg, prop_start, prop_atom, simple,
                             eps, delta, accepting, trap, dist,
                             acc, ones, rb_idx, rb_p, val, cnt, truth, stack, ok, cand,
                             pidx, pp, st)
            break
        for k in range(plen):
            kk = path[k]
            node_N[kk // A] += 1
            act_N[kk] += 1
            act_V[kk] += (R - act_V[kk]) / act_N[kk]
        done += 1
    return done


@njit(cache=True)
def _rollouts(n, s, bidx, bp, blen, q, dmax, policy, geps, model, lab, eps, dfa, scr, st):
    """Sum of the returns of ``n`` rollouts from one belief (a hook for tests and tuning)."""
    T_ptr, T_idx, T_p, E_idx, E_p, E_lo, E_hi, ell, O, Ot, o_act, avail, has_avail = model
    inv_ptr, inv_atom, inv_coef, atom_kind, atom_op, atom_c, atom_size, atom_all, any_all, \
        prog_op, prog_arg, prop_start, prop_atom, simple = lab
    delta, accepting, trap, dist = dfa
    acc, ones, rb_idx, rb_p, val, cnt, truth, stack, ok, cand, pidx, pp = scr
    tot = 0.0
    for _ in range(n):
        tot += _rollout(s, bidx, bp, 0, blen, q, 0, dmax, policy, geps,
                        T_ptr, T_idx, T_p, E_idx, E_p, E_lo, E_hi, ell, O, Ot, o_act, avail,
                        has_avail,
                        inv_ptr, inv_atom, inv_coef, atom_kind, atom_op, atom_c, atom_size,
                        atom_all, any_all, prog_op, prog_arg, prop_start, prop_atom, simple,
                        eps, delta, accepting, trap, dist,
                        acc, ones, rb_idx, rb_p, val, cnt, truth, stack, ok, cand,
                        pidx, pp, st)
    return tot


@njit(cache=True)
def _reroot(new_root, A, tree, out, queue):
    """Copy the subtree under ``new_root`` into the empty tree ``out`` (node 0 = new root)."""
    node_q, node_status, node_N, node_boff, node_blen, node_obs, node_sib, \
        act_N, act_V, act_child, act_ok, pool_idx, pool_p, ctr = tree
    q2, st2, N2, boff2, blen2, obs2, sib2, aN2, aV2, ach2, aok2, pidx2, pp2, ctr2 = out
    queue[0] = new_root
    head = 0
    tail = 1
    used = 0
    while head < tail:
        u = queue[head]
        nu = head
        head += 1
        q2[nu] = node_q[u]
        st2[nu] = node_status[u]
        N2[nu] = node_N[u]
        obs2[nu] = node_obs[u]
        if nu == 0:
            sib2[nu] = -1
        n = node_blen[u]
        o0 = node_boff[u]
        boff2[nu] = used
        blen2[nu] = n
        for k in range(n):
            pidx2[used + k] = pool_idx[o0 + k]
            pp2[used + k] = pool_p[o0 + k]
        used += n
        for b in range(A):
            k = u * A + b
            k2 = nu * A + b
            aN2[k2] = act_N[k]
            aV2[k2] = act_V[k]
            aok2[k2] = act_ok[k]
            v = act_child[k]
            prev = -1
            first = -1
            while v >= 0:
                nv = tail
                queue[tail] = v
                tail += 1
                if prev < 0:
                    first = nv
                else:
                    sib2[prev] = nv
                sib2[nv] = -1
                prev = nv
                v = node_sib[v]
            ach2[k2] = first
    ctr2[0] = tail
    ctr2[1] = used
    return tail


# ---------------------------------------------------------------------------------------------
# Python side.

def model_arrays(model: Model) -> tuple:
    """The model as the tuple the compiled code reads: transitions flattened into one CSR."""
    A, S = model.n_actions, model.n_states
    offs = np.cumsum([0] + [len(x) for x in model.T_indices])
    T_ptr = (np.asarray(model.T_indptr, dtype=np.int64) + offs[:-1, None]).astype(np.int64)
    T_idx = np.concatenate([np.asarray(x, dtype=np.int32) for x in model.T_indices]) \
        if A else np.zeros(0, np.int32)
    T_p = np.concatenate([np.asarray(x, dtype=np.float64) for x in model.T_probs]) \
        if A else np.zeros(0)
    O = np.ascontiguousarray(model.O, dtype=np.float64)
    # O[a, :, o] contiguous for updates, one copy per distinct observation matrix (a model
    # whose sensor ignores the action, like the drone's, keeps one: a fifth of the memory).
    o_act = np.zeros(A, np.int64)
    keep: list[int] = []
    for a in range(A):
        for i, b in enumerate(keep):
            if np.array_equal(O[a], O[b]):
                o_act[a] = i
                break
        else:
            o_act[a] = len(keep)
            keep.append(a)
    Ot = np.ascontiguousarray(O[keep].transpose(0, 2, 1)) if keep else np.zeros((0, 0, 0))
    if model.available is None:
        avail = np.ones((1, 1), dtype=np.uint8)
        has = False
    else:
        avail = np.ascontiguousarray(np.asarray(model.available, dtype=np.uint8))
        has = True
    E_idx, E_p, E_lo, E_hi, ell = _padded(T_ptr, T_idx, T_p, A, S)
    return (T_ptr, T_idx, T_p, E_idx, E_p, E_lo, E_hi, ell, O, Ot, o_act, avail, has)


def _padded(T_ptr: np.ndarray, T_idx: np.ndarray, T_p: np.ndarray, A: int, S: int) -> tuple:
    """The transitions with every row padded to the longest one (ELL layout), with each row's
    lowest and highest successor, when padding costs at most half again the entries; else
    empty arrays and ``ell = False``. A pad repeats the row's first successor with
    probability 0 (a row without successors is padded with state 0: nothing reaches it with
    positive mass)."""
    deg = np.diff(T_ptr, axis=1) if A else np.zeros((0, S), np.int64)
    K = int(deg.max()) if deg.size else 0
    nnz = int(deg.sum())
    if K == 0 or A * S * K > 1.5 * nnz + 64 or S >= 2 ** 31:
        return (np.zeros((1, 1, 1), np.uint32), np.zeros((1, 1, 1)), np.zeros((1, 1), np.int64),
                np.zeros((1, 1), np.int64), False)
    start = T_ptr[:, :S]
    slot = np.arange(K)
    real = slot[None, None, :] < deg[:, :, None]
    pos = start[:, :, None] + np.where(real, slot[None, None, :], 0)
    pos = np.minimum(pos, max(len(T_idx) - 1, 0))
    first = T_idx[pos] if len(T_idx) else np.zeros(pos.shape, np.int32)
    E_idx = np.where(real | (deg[:, :, None] > 0), first, 0).astype(np.uint32)
    E_p = np.where(real, T_p[pos] if len(T_p) else 0.0, 0.0).astype(np.float64)
    succ = E_idx.astype(np.int64)
    E_lo = np.where(real, succ, S).min(axis=2)
    E_hi = np.where(real, succ, -1).max(axis=2)
    # Rows without successors leave the range as it is.
    E_lo[deg == 0] = S
    E_hi[deg == 0] = -1
    return (np.ascontiguousarray(E_idx), np.ascontiguousarray(E_p), E_lo, E_hi, True)


def labeling_arrays(cl: CompiledLabeling) -> tuple:
    """The labeling as the tuple the compiled code reads.

    Extreme atoms over all states are flagged (``atom_all``) and left out of the inverted
    index; ``prop_atom[i]`` is the atom that proposition ``i`` is when it is a bare atom (-1
    otherwise), and ``simple`` says that all are, so no program needs to run."""
    S = cl.n_states
    atom_all = (cl.atom_kind != 0) & (cl.atom_size == S)
    keep = ~atom_all[cl.inv_atom] if cl.inv_atom.size else np.zeros(0, np.bool_)
    state_of = np.repeat(np.arange(S), np.diff(cl.inv_ptr))
    inv_ptr = np.zeros(S + 1, np.int64)
    np.cumsum(np.bincount(state_of[keep], minlength=S), out=inv_ptr[1:])
    P = cl.n_props
    prop_atom = np.full(P, -1, dtype=np.int32)
    for i in range(P):
        a, b = int(cl.prop_start[i]), int(cl.prop_start[i + 1])
        if b - a == 1 and int(cl.prog_op[a]) == 0:
            prop_atom[i] = cl.prog_arg[a]
    simple = bool((prop_atom >= 0).all())
    return (inv_ptr, np.ascontiguousarray(cl.inv_atom[keep]),
            np.ascontiguousarray(cl.inv_coef[keep]), cl.atom_kind, cl.atom_op, cl.atom_c,
            cl.atom_size, atom_all, bool(atom_all.any()), cl.prog_op, cl.prog_arg,
            cl.prop_start, prop_atom, simple)


def _scratch(S: int, A: int, cl: CompiledLabeling) -> tuple:
    na = max(cl.n_atoms, 1)
    # acc, ones (the greedy rollout's prediction: every likelihood 1), the rollout's two
    # belief buffers, atom values and counts, truths, the program stack, allowed actions,
    # candidates, the greedy rollout's predicted belief
    return (np.zeros(S), np.ones(S), np.zeros(2 * S, np.int32), np.zeros(2 * S), np.zeros(na),
            np.zeros(na, np.int64), np.zeros(na, np.bool_), np.zeros(max(len(cl.prog_op), 1) + 1, np.bool_),
            np.zeros(A, np.uint8), np.zeros(A, np.int32), np.zeros(S, np.int32), np.zeros(S))


def _tree(nodes: int, pool: int, A: int) -> tuple:
    return (np.zeros(nodes, np.int32), np.zeros(nodes, np.int8), np.zeros(nodes, np.int64),
            np.zeros(nodes, np.int64), np.zeros(nodes, np.int32), np.zeros(nodes, np.int32),
            np.zeros(nodes, np.int32), np.zeros(nodes * A, np.int64), np.zeros(nodes * A),
            np.zeros(nodes * A, np.int32), np.zeros(nodes * A, np.uint8),
            np.zeros(pool, np.int32), np.zeros(pool), np.zeros(2, np.int64))


def _grow(tree: tuple, A: int, nodes: int, pool: int) -> tuple:
    """A copy of ``tree`` with room for ``nodes`` nodes and ``pool`` belief entries."""
    new = _tree(nodes, pool, A)
    n_used, p_used = int(tree[13][0]), int(tree[13][1])
    for i in range(7):
        new[i][:n_used] = tree[i][:n_used]
    for i in range(7, 11):
        new[i][:n_used * A] = tree[i][:n_used * A]
    new[11][:p_used] = tree[11][:p_used]
    new[12][:p_used] = tree[12][:p_used]
    new[13][:] = tree[13]
    return new


class MCTSEngine:
    """The search tree and its settings for one product belief MDP.

    ``reset(belief, q)`` starts a tree at a product state, ``search`` runs simulations and
    returns ``argmax_a V̂(root, a)``, ``advance`` moves the root after a real step (keeping the
    subtree when ``reuse`` is on)."""

    def __init__(self, model: Model, labeling: Labeling | CompiledLabeling, dfa: DFA,
                 depth: int = 20, c: float = 1.0, rollout: str = "uniform", seed: int = 0,
                 greedy_eps: float = 0.25, capacity: int = 4096) -> None:
        if rollout not in ROLLOUTS:
            raise ValueError(f"unknown rollout policy {rollout!r}; choose from {sorted(ROLLOUTS)}")
        if depth < 1:
            raise ValueError("depth (d_max) must be at least 1")
        self.model = model
        self.cl = labeling if isinstance(labeling, CompiledLabeling) \
            else compile_labeling(labeling, model.n_states)
        self.dfa = dfa
        self.depth = int(depth)
        self.c = float(c)
        self.rollout = rollout
        self.greedy_eps = float(greedy_eps)
        self.A = model.n_actions
        self.S = model.n_states
        self._model = model_arrays(model)
        self._lab = labeling_arrays(self.cl)
        self._dfa = (np.ascontiguousarray(dfa.delta, dtype=np.int32),
                     np.ascontiguousarray(dfa.accepting, dtype=np.bool_), int(dfa.trap),
                     dfa_distance(dfa))
        self._scr = _scratch(self.S, self.A, self.cl)
        self._path = np.zeros(self.depth + 2, np.int64)
        self._cdf = np.zeros(self.S)
        self._rng = seed_state(seed)
        self._cap_nodes = max(int(capacity), 16)
        self._cap_pool = 2 * self.S + 16 * self._cap_nodes
        self._tree = _tree(self._cap_nodes, self._cap_pool, self.A)
        self.total_sims = 0
        self.last_sims = 0

    # -- the tree ----------------------------------------------------------------------------
    def reset(self, belief: SparseBelief, q: int) -> None:
        """A fresh tree whose root is the product state ``(belief, q)``."""
        n = belief.support_size
        if self._cap_pool < n + self.S:
            self._cap_pool = 2 * (n + self.S)
            self._tree = _tree(self._cap_nodes, self._cap_pool, self.A)
        self._tree[11][:n] = belief.idx
        self._tree[12][:n] = belief.p
        _new_root(int(q), n, self._model, self._dfa, self._scr, self._tree)

    def advance(self, a: int, o: int, belief: SparseBelief, q: int, reuse: bool) -> bool:
        """Move the root to the real successor ``(belief, q)`` reached by ``(a, o)``.

        With ``reuse`` the subtree under the matching child is kept (when it exists and its DFA
        state agrees); otherwise, or when it does not, the tree starts afresh. Returns whether
        the subtree was kept."""
        if reuse:
            child = self._find_child(0, a, o)
            if child >= 0 and int(self._tree[0][child]) == int(q):
                out = _tree(self._cap_nodes, self._cap_pool, self.A)
                queue = np.zeros(int(self._tree[13][0]), np.int64)
                _reroot(child, self.A, self._tree, out, queue)
                self._tree = out
                return True
        self.reset(belief, q)
        return False

    def _find_child(self, node: int, a: int, o: int) -> int:
        t = self._tree
        v = int(t[9][node * self.A + a])
        while v >= 0 and int(t[5][v]) != o:
            v = int(t[6][v])
        return v

    # -- search ------------------------------------------------------------------------------
    def search(self, sims: int | None = 2000, time_budget: float | None = None) -> int:
        """Run ``sims`` simulations (or as many as fit in ``time_budget`` seconds) and return
        the chosen root action. Bit-for-bit reproducible for a simulation count; a time budget
        makes the count, hence the run, depend on the machine."""
        if sims is None and time_budget is None:
            raise ValueError("give a number of simulations or a time budget")
        done = 0
        t0 = time.perf_counter()
        while True:
            if time_budget is not None:
                if time.perf_counter() - t0 >= time_budget:
                    break
                want = 256 if sims is None else min(256, sims - done)
                # A time budget alone must not grow the tree without bound: stop at the cap.
                want = min(want, MAX_TREE_NODES - 1 - self.n_nodes)
            else:
                want = sims - done
            if want <= 0:
                break
            ran = _search(want, self.depth, self.c, ROLLOUTS[self.rollout], self.greedy_eps,
                          self._model, self._lab, self.cl.eps, self._dfa, self._scr, self._tree,
                          self._path, self._cdf, _SQLOG, _RSQ, self._rng)
            done += ran
            if ran < want:
                if self.root_status != ST_RUNNING:
                    break
                self._make_room()
        self.last_sims = done
        self.total_sims += done
        return self.best_action()

    def _make_room(self) -> None:
        n_used, p_used = int(self._tree[13][0]), int(self._tree[13][1])
        nodes, pool = self._cap_nodes, self._cap_pool
        if n_used + 1 > nodes:
            nodes *= 2
        if p_used + self.S > pool:
            pool = max(2 * pool, p_used + 2 * self.S)
        self._tree = _grow(self._tree, self.A, nodes, pool)
        self._cap_nodes, self._cap_pool = nodes, pool

    def rollout_mean(self, belief: SparseBelief, q: int, state: int, steps: int,
                     n: int = 1000) -> float:
        """Mean return of ``n`` rollouts of at most ``steps`` actions from ``(belief, q)`` with
        hidden state ``state`` (draws from the engine's generator)."""
        tot = _rollouts(int(n), int(state), belief.idx.astype(np.int32), belief.p.copy(),
                        belief.support_size, int(q), int(steps), ROLLOUTS[self.rollout],
                        self.greedy_eps, self._model, self._lab, self.cl.eps, self._dfa,
                        self._scr, self._rng)
        return float(tot) / n

    # -- results -----------------------------------------------------------------------------
    @property
    def root_status(self) -> int:
        return int(self._tree[1][0])

    @property
    def n_nodes(self) -> int:
        return int(self._tree[13][0])

    @property
    def capacity(self) -> int:
        """Nodes the tree's arrays hold before they grow (by doubling)."""
        return int(self._cap_nodes)

    @property
    def tree_nbytes(self) -> int:
        """Bytes held by the tree's arrays (nodes, children, belief pool)."""
        return int(sum(a.nbytes for a in self._tree))

    def action_counts(self) -> np.ndarray:
        """``N(root, a)`` per action."""
        return self._tree[7][:self.A].copy()

    def action_values(self) -> np.ndarray:
        """``V̂(root, a)`` per action (nan for actions never tried or not allowed)."""
        n = self._tree[7][:self.A]
        v = self._tree[8][:self.A].copy()
        v[(n == 0) | (self._tree[10][:self.A] == 0)] = np.nan
        return v

    def best_action(self) -> int:
        """``argmax_a V̂(root, a)`` over tried actions; ties go to more visits, then lower index.

        Before any simulation: the first allowed action (-1 if none)."""
        n = self._tree[7][:self.A]
        v = self._tree[8][:self.A]
        ok = self._tree[10][:self.A] == 1
        best, key = -1, None
        for a in range(self.A):
            if not ok[a]:
                continue
            k = (1, float(v[a]), int(n[a])) if n[a] > 0 else (0, 0.0, 0)
            if key is None or k > key:
                best, key = a, k
        return best

    @property
    def root_value(self) -> float:
        """The estimate of the chosen action, ``max_a V̂(root, a)`` (0 before any search)."""
        a = self.best_action()
        if a < 0 or self._tree[7][a] == 0:
            return 0.0
        return float(self._tree[8][a])


# ---------------------------------------------------------------------------------------------
# Hooks for tests: the compiled belief update and labels on a SparseBelief.

def compiled_update(model: Model, b: SparseBelief, a: int, o: int,
                    arrays: tuple | None = None) -> SparseBelief | None:
    """The engine's own posterior (None for an impossible observation)."""
    T_ptr, T_idx, T_p, E_idx, E_p, E_lo, E_hi, ell, O, Ot, o_act, avail, has = \
        arrays or model_arrays(model)
    S = model.n_states
    acc = np.zeros(S)
    didx, dp = np.zeros(S, np.int32), np.zeros(S)
    n = _bupdate(b.idx.astype(np.int32), b.p, 0, b.support_size, a, o, T_ptr, T_idx, T_p,
                 E_idx, E_p, E_lo, E_hi, ell, Ot, o_act, acc, didx, dp, 0)
    if n == 0:
        return None
    order = np.argsort(didx[:n])
    return SparseBelief(didx[:n][order].astype(np.int64), dp[:n][order].copy())


def compiled_letter(cl: CompiledLabeling, b: SparseBelief) -> int:
    """The engine's letter of ``b``."""
    scr = _scratch(cl.n_states, 1, cl)
    return int(_letter(b.idx.astype(np.int32), b.p, 0, b.support_size, 0, cl.n_states - 1, 1.0, 0.0, 0.0, False,
                       *labeling_arrays(cl),
                       cl.eps, scr[4], scr[5], scr[6], scr[7]))
