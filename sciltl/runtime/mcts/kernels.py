"""The compiled kernels of the MCTS engine (numba), and the bundles of arrays they read.

Every ``@njit`` function of the engine lives in this one file, on purpose. Numba's on-disk
cache (``cache=True``) keeps one index per function, next to its source file, and invalidates
it only when that file changes; a cached function carries the machine code of the kernels it
calls, compiled into it. Were a callee in another file, editing it would leave its callers'
caches stale: they would go on running the old callee. In one file, any edit recompiles them
all together. For the same reason the constants the kernels read (``ST_*``) are defined here:
numba freezes a global's value into the cached code.

The kernels take their arrays as ``NamedTuple`` bundles (``ModelArrays``, ``LabelArrays``,
``DFAArrays``, ``Scratch``, ``Tree``), read by field name; ``engine`` builds them. The leaves
of the hot loop (scatter, read-back, sampling, availability) take the few arrays they touch
one by one, as their callers pick them from the bundles.

A kernel reads the fields it needs into locals at its top, before any loop, and leaves the
bundle alone after that. Numba reference-counts every array of a bundle it copies (an inlined
call copies its arguments) and cancels those counts only when the copy dies in the block that
made it; a bundle still live across ``_letter``'s loops cost every rollout step some fifty
atomic updates, a quarter of the 4×4's throughput (measured against the flat arguments).

Numba compiles a called kernel once per distinct tuple of argument types, and a literal
constant argument (``0``, ``True``) is a type of its own (``Literal[int](0)``): a leaf called
with ``doff = 0`` in one place and an ``int64`` elsewhere was compiled twice, and an ``int32``
field (``node_blen``) against an ``int64`` count once more. So calls pass ``np.int64(0)`` (or a
variable) rather than a literal, the bool variable rather than ``True``, and widen int32 fields
to int64 first: each kernel compiles once (a cold compile spent a fifth of its time on the
duplicates, docs/performance.md).

The same file is compiled ahead of time into ``_kernels_aot`` (``aot.py``, ``aot_build.py``),
and numba's ahead-of-time compiler types each entry kernel after the others in one process,
where a variable that takes an int32 in one place and an int64 in another, or a literal and
then an array element, fails to type or to lower (the JIT, compiling one kernel at a time,
let them through). So such variables are widened at their first assignment
(``np.int64(node_blen[u])``, ``np.int64(ST_STUCK)``) and a loop index is not reused as a float.

Every random draw comes from a xoshiro256** generator whose state is a ``uint64[4]`` array
owned by the engine, so the same seed gives the same tree, bit for bit, independent of any
global state.
"""
from __future__ import annotations

import math
import sys
from typing import Any, NamedTuple

import numpy as np

_aot: Any = sys.modules.get("sciltl.runtime.mcts.aot")
if __name__ == "sciltl.runtime.mcts.kernels" and _aot is not None and \
        _aot.chosen()[0] is not None:
    # The package found the ahead-of-time module built from this file (aot.py) and runs it:
    # the functions below stay plain Python, numba is not imported.
    def njit(*args: Any, **kwargs: Any) -> Any:
        """A stand-in for numba's decorator: leaves the function as it is."""
        return lambda f: f
else:
    from numba import njit

ST_RUNNING, ST_ACCEPT, ST_TRAP, ST_STUCK = 0, 1, 2, 3


# ---------------------------------------------------------------------------------------------
# The bundles. Fields in the order of the positional tuples they replaced (plus eps).

class ModelArrays(NamedTuple):
    """The POMDP: transitions of all actions in one CSR, the same rows padded (ELL); the
    observations in one CSR, and densely too when that is small (``dense_o``)."""

    T_ptr: np.ndarray    # int64 (A, S+1): row (a, s) is T_idx/T_p[T_ptr[a, s]:T_ptr[a, s+1]]
    T_idx: np.ndarray    # int32: successors
    T_p: np.ndarray      # float64: their probabilities
    E_idx: np.ndarray    # uint32 (A, S, K): the rows padded to one length K (when ``ell``)
    E_p: np.ndarray      # float64 (A, S, K): a pad has probability 0
    E_lo: np.ndarray     # int64 (A, S): each row's lowest successor (S for an empty row)
    E_hi: np.ndarray     # int64 (A, S): its highest (-1 for an empty row)
    ell: bool            # whether the padded rows are used (else the CSR)
    O_ptr: np.ndarray    # int64 (A, S+1): row (a, s') is O_idx/O_p[O_ptr[a, s']:O_ptr[a, s'+1]]
    O_idx: np.ndarray    # int32: observations, ascending in a row
    O_p: np.ndarray      # float64: their probabilities (> 0)
    Ot: np.ndarray       # float64 (M, Z, S): O[a, :, o] contiguous, per distinct matrix, when
    #                      dense_o (else (0, Z, 0)): one load per successor instead of a row scan
    dense_o: bool        # whether Ot is there
    o_act: np.ndarray    # int64 (A,): the matrix of Ot that action a uses
    n_obs: int           # Z
    avail: np.ndarray    # uint8 (A, S): 0 where a is unavailable in s ((1, 1) when none are)
    has_avail: bool      # whether the model restricts actions at all


class LabelArrays(NamedTuple):
    """The belief labeling (a ``CompiledLabeling`` as the kernels read it)."""

    inv_ptr: np.ndarray     # int64 (S+1): atoms that name state s are inv_*[inv_ptr[s]:...]
    inv_atom: np.ndarray    # int32: the atom
    inv_coef: np.ndarray    # float64: its coefficient (1 for extreme atoms)
    atom_kind: np.ndarray   # int8: 0 linear, 1 max, 2 min
    atom_op: np.ndarray     # int8: labeling_eval.OP_CODES
    atom_c: np.ndarray      # float64: the threshold
    atom_size: np.ndarray   # int64: distinct states in the atom's index set
    atom_all: np.ndarray    # bool: an extreme over every state (left out of the index)
    any_all: bool           # whether any atom is such
    prog_op: np.ndarray     # int32: postfix programs of all propositions, concatenated
    prog_arg: np.ndarray    # int32
    prop_start: np.ndarray  # int64 (P+1): proposition i is prog_*[prop_start[i]:...]
    prop_atom: np.ndarray   # int32 (P,): the atom proposition i is, when it is one (else -1)
    simple: bool            # every proposition is a bare atom: no program needs to run
    eps: float              # the tolerance of SEMANTICS §4
    act_bits: np.ndarray    # int64 (A,): the did(...) letter bits taking action a sets (0s
    #                         without did): a step's letter is its belief's OR these
    did_mask: int           # the OR of act_bits: the did(...) propositions


class DFAArrays(NamedTuple):
    """The objective's DFA."""

    delta: np.ndarray       # int32 (Q, 2^P)
    accepting: np.ndarray   # bool (Q,)
    trap: int               # the trap state, -1 if none
    dist: np.ndarray        # int32 (Q,): letters needed to reach acceptance


class Scratch(NamedTuple):
    """Work arrays, allocated once per engine: nothing in the hot loop allocates."""

    acc: np.ndarray     # float64 (S,): the update's dense accumulator, all zero between uses
    ones: np.ndarray    # float64 (S,): 1s, the greedy prediction's observation likelihoods
    rb_idx: np.ndarray  # int32 (2S,): the rollout's two belief buffers
    rb_p: np.ndarray    # float64 (2S,)
    val: np.ndarray     # float64 (atoms,): atom values
    cnt: np.ndarray     # int64 (atoms,): support states seen per extreme atom
    truth: np.ndarray   # bool (atoms,): atom truths
    stack: np.ndarray   # bool: the program stack
    ok: np.ndarray      # uint8 (A,): allowed actions
    cand: np.ndarray    # int32 (A,): the greedy rollout's candidates
    pidx: np.ndarray    # int32 (S,): the greedy rollout's predicted belief
    pp: np.ndarray      # float64 (S,)
    tau: np.ndarray     # float64 (atoms,): fuzzy atom truths (_soft_value)
    mu: np.ndarray      # float64 (props,): fuzzy proposition truths
    fstack: np.ndarray  # float64: the fuzzy program stack
    la: np.ndarray      # float64 (A,): one-step lookahead values (_lookahead)
    vr: np.ndarray      # float64 (atoms,): reach potentials of a posterior (_lookahead)
    cidx: np.ndarray    # int32 (S,): a wide prediction's states, sorted (_lookahead)
    sv: np.ndarray      # float64 (A·Z,): the soft value of each posterior (_lookahead)
    okey: np.ndarray    # int64: a prediction's (observation, state) pairs (_lookahead without
    #                     the dense Ot): S times the longest observation row ((1,) with it)


class HeurArrays(NamedTuple):
    """What the spec-guided heuristic (``_soft_value``, ``_lookahead``) reads: per DFA
    state the letters that bring it closer to acceptance, and each atom's range."""

    good_ptr: np.ndarray    # int64 (Q+1): the good letters of q are good_let[good_ptr[q]:...]
    good_let: np.ndarray    # int64: letters m with dist[delta[q, m]] < dist[q]
    dmax: int               # the largest finite distance to acceptance
    atom_lo: np.ndarray     # float64 (atoms,): the least value the atom can take
    atom_hi: np.ndarray     # float64 (atoms,): the largest
    atom_log: np.ndarray    # bool (atoms,): measure its margin on a log scale (max atoms)
    g_lo: np.ndarray        # float64 (atoms,): lo, c, hi on that scale (computed once: the
    g_c: np.ndarray         # logs cost more than the rest of a lookahead step)
    g_hi: np.ndarray
    reach: np.ndarray       # int64 (atoms,): the atom's row of W, -1 for none
    W: np.ndarray           # float64 (R, S): per reach atom, REACH_GAMMA^(steps from s to
    #                         its set); per sensing atom, the same to where it can be
    #                         confirmed, on its set's states (0 elsewhere); R may be 0
    sense: np.ndarray       # float64 (atoms,): > 0 where the row of W is a sensing
    #                         potential: the weight of the mass it reads (engine.SENSE_WEIGHT)
    gamma: float            # W's factor per step (engine.REACH_GAMMA)
    progress: float         # a guided rollout step whose best action changes the soft
    #                         value by less steps at random (engine.PROGRESS_TOL)


class Tree(NamedTuple):
    """The search tree: per node, per (node, action) at ``node * A + a``, the belief pool."""

    node_q: np.ndarray       # int32: DFA state
    node_status: np.ndarray  # int8: ST_*
    node_N: np.ndarray       # int64: visits
    node_boff: np.ndarray    # int64: its belief is pool_*[node_boff:node_boff+node_blen]
    node_blen: np.ndarray    # int32
    node_obs: np.ndarray     # int32: the observation that led to it (-1 at the root)
    node_sib: np.ndarray     # int32: next child of the same (node, action), -1 at the end
    act_N: np.ndarray        # int64: visits
    act_V: np.ndarray        # float64: running mean of the return
    act_child: np.ndarray    # int32: first child, -1 if none
    act_ok: np.ndarray       # uint8: whether the action is allowed
    act_R: np.ndarray        # float64: running mean of the values backed up by simulations
    #                          alone (act_V mixes in the prior's pseudo-visits)
    act_n: np.ndarray        # int32: the simulations through the action (act_N less those)
    pool_idx: np.ndarray     # int32: belief supports, one slice per node
    pool_p: np.ndarray       # float64: their probabilities
    fill: np.ndarray         # int64 (3,): nodes used, pool entries used, sims that accepted


# ---------------------------------------------------------------------------------------------
# Random numbers: xoshiro256**, state in a uint64[4] array (seeded by engine.seed_state).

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
def _olik(a, j, o, O_ptr, O_idx, O_p):
    """``O(a, j, o)`` from the CSR row (ascending observations; a row holds a few)."""
    for e in range(O_ptr[a, j], O_ptr[a, j + 1]):
        x = O_idx[e]
        if x == o:
            return O_p[e]
        if x > o:
            break
    return 0.0


@njit(cache=True, inline="always")
def _wlik(w, a, j, o, O_ptr, O_idx, O_p):
    """``w · O(a, j, o)``, with the row scanned only for a state that has mass: the product
    the dense table gives (``0 · O`` is 0 there too)."""
    return w * _olik(a, j, o, O_ptr, O_idx, O_p) if w != 0.0 else 0.0


@njit(cache=True)
def _harvest_range_o(lo, hi, a, o, O_ptr, O_idx, O_p, acc, didx, dp, doff):
    """``_harvest_range`` with the likelihoods read from the observation CSR (a model too big
    for the dense ``Ot``): the same loop, the same products in the same four lanes, so the
    same bits; a state without mass does not scan its row."""
    n = 0
    t0 = t1 = t2 = t3 = 0.0
    x0 = x1 = x2 = x3 = 0.0
    m0 = m1 = m2 = m3 = np.inf
    j = lo
    while j + 3 <= hi:
        v0 = _wlik(acc[j], a, j, o, O_ptr, O_idx, O_p)
        v1 = _wlik(acc[j + 1], a, j + 1, o, O_ptr, O_idx, O_p)
        v2 = _wlik(acc[j + 2], a, j + 2, o, O_ptr, O_idx, O_p)
        v3 = _wlik(acc[j + 3], a, j + 3, o, O_ptr, O_idx, O_p)
        acc[j] = 0.0
        acc[j + 1] = 0.0
        acc[j + 2] = 0.0
        acc[j + 3] = 0.0
        didx[doff + n] = j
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
    while j <= hi:
        v0 = _wlik(acc[j], a, j, o, O_ptr, O_idx, O_p)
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
def _harvest_edges_o(bidx, boff, blen, a, o, T_ptr, T_idx, O_ptr, O_idx, O_p, acc, didx, dp,
                     doff):
    """``_harvest_edges`` with the likelihoods read from the observation CSR."""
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
                v = w * _olik(a, j, o, O_ptr, O_idx, O_p)
                if v > 0.0:
                    didx[doff + n] = j
                    dp[doff + n] = v
                    n += 1
                    tot += v
                    vmax = max(vmax, v)
                    vmin = min(vmin, v)
    return n, tot, vmax, vmin


@njit(cache=True, inline="always")
def _update(bidx, bp, boff, blen, scale, a, o, model, acc, didx, dp, doff):
    """One pass of the exact belief update: ``v(j) = O(a, j, o) · Σ_s scale·b(s) T(s, a, j)``
    for the states ``j`` with ``v(j) > 0``, written unnormalized at ``d[doff:]``.

    A specialised copy of the reference ``sciltl.runtime.belief.update`` (the predicted mass
    times the observation likelihoods, over their sum), which tests/test_mcts_kernels.py
    holds it to. Per successor it forms the same products and adds them in the same order
    (support order, then row order), so the support and the unnormalized ``v`` are the
    reference's bit for bit; the total is summed in another order (four lanes over the index
    range, or the order first reached, against numpy's pairwise sum), so the normalized
    posterior can differ from the reference's in the last bits.

    Returns ``(n, tot, vmax, vmin)``: the support size, ``Σ_j v(j)`` and the largest and
    smallest ``v(j)``, so the caller can normalize or judge labels by ``v / tot``; ``n = 0``
    when ``o`` has probability 0. The belief passed in may itself be unnormalized: ``scale``
    (the reciprocal of its total) is applied once per support state.

    Successors are merged in the dense ``acc`` (all zero between calls). Scattering only adds
    into ``acc`` and widens the range of successors touched (from each row's precomputed
    lowest and highest successor); the merged entries are then read back by scanning that
    range when it is compact (the common case: states whose variables are close have close
    indices: under ``4·blen + 64`` wide), else by walking the edges again. No touched list, no
    sort, one store per edge. With ``model.ell`` the rows are padded to one length (``E_*``; a
    pad adds ``+0.0`` to a real successor of its row, which changes nothing), so the inner
    loop has a fixed trip count and no row pointers to load; otherwise the CSR arrays ``T_*``
    are read. Both give the same sums in the same order, and the choice of read-back depends
    only on the support, so they give the same posterior bit for bit. The pieces are separate
    functions: with both read-backs in one body the compiler made the common one half as
    fast."""
    T_ptr = model.T_ptr
    T_idx = model.T_idx
    if model.ell:
        lo, hi, ne = _scatter_ell(bidx, bp, boff, blen, scale, a, model.E_idx, model.E_p,
                                  model.E_lo, model.E_hi, acc)
    else:
        lo, hi, ne = _scatter_csr(bidx, bp, boff, blen, scale, a, T_ptr, T_idx, model.T_p,
                                  acc)
    if not model.dense_o:
        if hi - lo < 4 * blen + 64:
            n, tot, vmax, vmin = _harvest_range_o(lo, hi, a, o, model.O_ptr, model.O_idx,
                                                  model.O_p, acc, didx, dp, doff)
        else:
            n, tot, vmax, vmin = _harvest_edges_o(bidx, boff, blen, a, o, T_ptr, T_idx,
                                                  model.O_ptr, model.O_idx, model.O_p, acc,
                                                  didx, dp, doff)
    elif hi - lo < 4 * blen + 64:
        n, tot, vmax, vmin = _harvest_range(lo, hi, model.Ot[model.o_act[a], o], acc, didx, dp,
                                            doff)
    else:
        n, tot, vmax, vmin = _harvest_edges(bidx, boff, blen, a, T_ptr, T_idx,
                                            model.Ot[model.o_act[a], o], acc, didx, dp, doff)
    if not tot > 0.0:
        n = 0
    return n, tot, vmax, vmin


@njit(cache=True, inline="always")
def _bupdate(bidx, bp, boff, blen, a, o, model, acc, didx, dp, doff):
    """Exact posterior of the (normalized) belief at ``b[boff:boff+blen]`` after ``(a, o)``,
    normalized at ``d[doff:]``; returns its support size, 0 when ``o`` has probability 0.

    The compiled counterpart of ``sciltl.runtime.belief.update`` (see ``_update`` for how
    closely it follows it)."""
    n, tot, vmax, vmin = _update(bidx, bp, boff, blen, 1.0, a, o, model, acc, didx, dp, doff)
    for k in range(n):
        dp[doff + k] = dp[doff + k] / tot
    return n


@njit(cache=True, inline="always")
def _holds(op, v, c, eps):
    # The compiled copy of the reference sciltl.core.labels.holds (SEMANTICS §4: non-strict
    # comparisons get eps of slack, strict ones need eps of margin), which numba cannot call;
    # op is labeling_eval.OP_CODES[op]. tests/test_mcts_kernels.py pins the two together.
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
def _letter(bidx, bp, boff, blen, slo, shi, tot, vmax, vmin, have_ext, lab, scr):
    """The DFA letter of the belief ``b[boff:boff+blen] / tot`` (``tot = 1`` for a normalized
    one: the values are then exactly those of the plain sums).

    The compiled counterpart of ``sciltl.runtime.labeling_eval.letter``: linear atoms add
    the same products in the same (support) order. Extreme atoms over every state (``‖b‖∞``
    and the like, ``atom_all``) take the support's max/min, which the caller may pass
    (``have_ext``, from the update that produced the belief) or which one tight pass finds;
    the others go through the inverted index (which leaves those out), so a support state
    costs only the atoms that really single it out. An atom's value is its sum or extreme
    over the unnormalized entries, divided by ``tot`` once (for extremes that is exactly the
    extreme of the quotients). ``[slo, shi]`` holds every support state's index: when the
    inverted index has no entry in it, its pass is skipped (a grid's landing atom names a
    block of states the belief is far from). Uses ``scr.val``, ``cnt``, ``truth``, ``stack``."""
    inv_ptr = lab.inv_ptr
    inv_atom = lab.inv_atom
    inv_coef = lab.inv_coef
    atom_kind = lab.atom_kind
    atom_size = lab.atom_size
    atom_all = lab.atom_all
    any_all = lab.any_all
    atom_op = lab.atom_op
    atom_c = lab.atom_c
    eps = lab.eps
    simple = lab.simple
    prop_atom = lab.prop_atom
    prog_op = lab.prog_op
    prog_arg = lab.prog_arg
    prop_start = lab.prop_start
    val = scr.val
    cnt = scr.cnt
    truth = scr.truth
    stack = scr.stack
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
        val[i] = v        # the atom's value, for the spec-guided heuristic (_soft_value)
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
def _sample_O(a, s2, O_ptr, O_idx, O_p, st):
    # The row's observations in ascending order, as a scan of the dense row met them.
    u = _rand(st)
    last = 0
    for e in range(O_ptr[a, s2], O_ptr[a, s2 + 1]):
        p = O_p[e]
        if p > 0.0:
            last = O_idx[e]
            u -= p
            if u < 0.0:
                return last
    return last


# ---------------------------------------------------------------------------------------------
# Rollouts.

@njit(cache=True)
def _greedy(bidx, bp, boff, blen, scale, q, model, lab, dfa, scr, st):
    """The informed rollout choice: uniform over the allowed actions (``scr.ok``) whose
    predicted belief (after the action, before the observation) has a letter that takes the
    DFA closest to acceptance (distance in the DFA graph; the trap is farthest).

    The prediction is the update's own pass with every observation likelihood 1 (``ones``),
    on the rollout's unnormalized belief (``scale``), judged by its total like a real step."""
    T_ptr = model.T_ptr
    T_idx = model.T_idx
    T_p = model.T_p
    E_idx = model.E_idx
    E_p = model.E_p
    E_lo = model.E_lo
    E_hi = model.E_hi
    ell = model.ell
    has_avail = model.has_avail
    delta = dfa.delta
    dist = dfa.dist
    act_bits = lab.act_bits
    ok = scr.ok
    cand = scr.cand
    acc = scr.acc
    pidx = scr.pidx
    pp = scr.pp
    ones = scr.ones
    A = ok.shape[0]
    zero = np.int64(0)   # not a literal: see the module docstring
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
            n, tot, vmax, vmin = _harvest_range(lo, hi, ones, acc, pidx, pp, zero)
        else:
            n, tot, vmax, vmin = _harvest_edges(bidx, boff, blen, a, T_ptr, T_idx, ones, acc,
                                                pidx, pp, zero)
        if n == 0 or not tot > 0.0:   # no successors: a stochastic model has none such
            n, lo, hi, tot = 0, 0, 0, 1.0
        m = _letter(pidx, pp, 0, n, lo, hi, tot, vmax, vmin, n > 0, lab, scr) | act_bits[a]
        d = dist[delta[q, m]]
        if d < best:
            best = d
            nbest = 0
        if d == best:
            cand[nbest] = a
            nbest += 1
    return cand[_randint(st, nbest)]


@njit(cache=True, inline="always")
def _partial(v, a, b):
    """Where ``v`` lies from ``a`` (0) to ``b`` (1), clipped."""
    if b == a:
        return 1.0 if (v - a) * (b - a) >= 0.0 else 0.0
    x = (v - a) / (b - a)
    return min(max(x, 0.0), 1.0)


# Inlined: a call passing the four bundles cost ~50 atomic reference-count updates, more than
# the value itself on the drone (_lookahead calls it once per action and observation).
@njit(cache=True, inline="always")
def _soft_value(q, m0, n, lab, dfa, heur, scr):
    """The spec-guided value of a belief whose atoms ``_letter`` has just evaluated (their
    values in ``scr.val``, truths in ``scr.truth``, letter ``m0``) and whose DFA state is
    ``q``: 1 at
    acceptance, 0 at the trap (or with no belief), else
    ``(dmax + 1 - dist[q] + phi) / (dmax + 2)``, which orders first by the DFA distance to
    acceptance, then by ``phi`` in [0, 1]: how close the atoms are to a letter that would
    bring the DFA closer.

    Each atom gets a fuzzy truth ``tau`` (above 0.5 iff it holds): its margin ``p·b - c``
    as a fraction of the way from the far end of its range to the threshold (a max atom,
    like ``‖b‖∞ > c``, or a group of atoms that is a max over a marginal, on a log scale:
    the min-entropy still missing, which prefers splitting the suspects evenly; a false
    reach atom ``P(set) > c`` reads its reach potential ``scr.vr`` where that is larger:
    the mass near the set, discounted per step, ``engine.reach_potentials``; a false
    sensing atom's fuzzy truth is at least its weight times ``scr.vr``, the set's mass where
    an action can confirm it, discounted per step from there, ``engine.sense_potentials``,
    at most 0.5); propositions
    combine them by mean (``and``), max (``or``) and 1-x (``not``); ``phi`` is the
    best mean agreement of the propositions with one of ``q``'s good letters, where a
    proposition that already has the letter's truth agrees fully (a margin pushed past its
    threshold is worth nothing more) and one that must flip agrees by its fuzzy truth."""
    accepting = dfa.accepting
    if accepting[q]:
        return 1.0
    if q == dfa.trap or n == 0:
        return 0.0
    g0 = heur.good_ptr[q]
    g1 = heur.good_ptr[q + 1]
    if g1 == g0:
        return 0.0
    val = scr.val
    truth = scr.truth
    tau = scr.tau
    mu = scr.mu
    atom_op = lab.atom_op
    lo = heur.g_lo
    hi = heur.g_hi
    gc = heur.g_c
    lg = heur.atom_log
    reach = heur.reach
    sense = heur.sense
    vr = scr.vr
    na = atom_op.shape[0]
    for i in range(na):
        v = val[i]
        sensed = 0.0
        if reach[i] >= 0 and not truth[i]:
            if sense[i] > 0.0:
                # the set's mass where it can be confirmed (a few steps from there,
                # discounted), times the weight: a fuzzy truth it can reach by looking there
                sensed = min(0.5, sense[i] * vr[i])
            else:
                v = max(v, vr[i])   # mass a few steps from the set counts, discounted
        if lg[i]:
            v = math.log(max(v, 1e-300))
        c = gc[i]
        up = atom_op[i] <= 1
        if truth[i]:
            if up:
                tau[i] = 0.5 + 0.5 * _partial(v, c, hi[i])
            else:
                tau[i] = 0.5 + 0.5 * _partial(v, c, lo[i])
        else:
            if up:
                tau[i] = max(0.5 * _partial(v, lo[i], c), sensed)
            else:
                tau[i] = 0.5 * _partial(v, hi[i], c)
    P = mu.shape[0]
    if lab.simple:
        for p in range(P):
            mu[p] = tau[lab.prop_atom[p]]
    else:
        prog_op = lab.prog_op
        prog_arg = lab.prog_arg
        prop_start = lab.prop_start
        fs = scr.fstack
        bs = scr.stack      # the operands' truths (free again: _letter has run)
        for p in range(P):
            sp = 0
            for k in range(prop_start[p], prop_start[p + 1]):
                op = prog_op[k]
                arg = prog_arg[k]
                if op == 0:
                    fs[sp] = tau[arg]
                    bs[sp] = truth[arg]
                    sp += 1
                elif op == 1:
                    fs[sp] = 1.0 if arg != 0 else 0.0
                    bs[sp] = arg != 0
                    sp += 1
                elif op == 2:
                    fs[sp - 1] = 1.0 - fs[sp - 1]
                    bs[sp - 1] = not bs[sp - 1]
                elif op == 3:
                    # `and`: the mean of its operands, not their min: with the min, progress
                    # on one operand counts for nothing until every other has some
                    # (`found_a & found_b`: looking for A was worth nothing before B). While
                    # it is false, an operand that holds counts 1: pushing its margin further
                    # brings the conjunction no closer (twotargets, A found: looking again
                    # where A had been ruled out beat moving on toward B)
                    allt = True
                    for j in range(sp - arg, sp):
                        allt = allt and bs[j]
                    x = 0.0
                    for j in range(sp - arg, sp):
                        x += fs[j] if allt or not bs[j] else 1.0
                    sp -= arg
                    fs[sp] = x / arg
                    bs[sp] = allt
                    sp += 1
                else:
                    x = fs[sp - arg]
                    anyt = bs[sp - arg]
                    for j in range(sp - arg + 1, sp):
                        x = max(x, fs[j])
                        anyt = anyt or bs[j]
                    sp -= arg
                    fs[sp] = x
                    bs[sp] = anyt
                    sp += 1
            mu[p] = fs[0]
    # A did(...) proposition of the next letter is the next action's to set, not the
    # belief's to approach: it agrees fully with every good letter.
    did_mask = lab.did_mask
    phi = 0.0
    for g in range(g0, g1):
        m = heur.good_let[g]
        t = 0.0
        for p in range(P):
            want = (m >> p) & 1
            if want == (m0 >> p) & 1 or (did_mask >> p) & 1:
                t += 1.0
            else:
                t += mu[p] if want else 1.0 - mu[p]
        if P > 0:
            t /= P
        phi = max(phi, t)
    d = dfa.dist[q]
    D = heur.dmax
    return (D + 1 - d + phi) / (D + 2)


@njit(cache=True, inline="always")
def _la_value(pidx, pp, n, lo, hi, tot, vmax, vmin, a, o, Z, q, lab, dfa, heur, scr, thr_r,
              thr_s):
    """``_lookahead``'s value of one posterior ``pp[:n] / tot`` (after ``a``, ``o``): its soft
    value, with the reach potentials of its support; kept in ``scr.sv[a·Z + o]``."""
    m = _letter(pidx, pp, 0, n, lo, hi, tot, vmax, vmin, True, lab, scr) | lab.act_bits[a]
    reach = heur.reach
    W = heur.W
    vr = scr.vr
    sense = heur.sense
    if W.shape[0] > 0:
        for i in range(reach.shape[0]):
            r = reach[i]
            if r >= 0:
                thr = thr_s if sense[i] > 0.0 else thr_r
                x = 0.0
                for k in range(n):
                    w = W[r, pidx[k]]
                    if w >= thr:
                        x += pp[k] * w
                vr[i] = x / tot
    x = _soft_value(dfa.delta[q, m], m, n, lab, dfa, heur, scr)
    scr.sv[a * Z + o] = x
    return x


@njit(cache=True)
def _lookahead(bidx, bp, boff, blen, scale, q, model, lab, dfa, heur, scr, left):
    """One-step lookahead on the exact belief: ``scr.la[a]`` = the expectation, over the
    observation, of ``_soft_value`` of the posterior after ``a`` (-1 for an action not
    allowed, per ``scr.ok`` when the model restricts actions). The prediction is scattered
    once per action and read back once per observation (without clearing it in between);
    each posterior's potentials (``heur.W``) are summed over its support, counting only the
    mass that can still use them in the ``left`` steps after the action: a reach atom's mass
    at most ``left`` steps from its set, a sensing atom's at most ``left - 1`` steps from
    where it can be sensed (a look that cannot come before the deadline is worth nothing:
    on twotargets, with two steps left, the rollout looked again at the cell it had found
    empty instead of moving on to the next one)."""
    T_ptr = model.T_ptr
    T_idx = model.T_idx
    T_p = model.T_p
    Ot = model.Ot
    dense_o = model.dense_o
    O_ptr = model.O_ptr
    O_idx = model.O_idx
    O_p = model.O_p
    o_act = model.o_act
    has_avail = model.has_avail
    ok = scr.ok
    acc = scr.acc
    pidx = scr.pidx
    pp = scr.pp
    la = scr.la
    cidx = scr.cidx
    okey = scr.okey
    A = ok.shape[0]
    Z = model.n_obs
    # W = gamma^d: d <= k iff W >= gamma^k (less a rounding margin); 2 counts nothing
    thr_r = heur.gamma ** left * (1.0 - 1e-9) if left >= 0 else 2.0
    thr_s = heur.gamma ** (left - 1) * (1.0 - 1e-9) if left >= 1 else 2.0
    for a in range(A):
        if has_avail and ok[a] == 0:
            la[a] = -1.0
            continue
        if model.ell:
            lo, hi, ne = _scatter_ell(bidx, bp, boff, blen, scale, a, model.E_idx, model.E_p,
                                      model.E_lo, model.E_hi, acc)
        else:
            lo, hi, ne = _scatter_csr(bidx, bp, boff, blen, scale, a, T_ptr, T_idx, T_p, acc)
        # The prediction's states: its index range [lo, hi] when that is compact, else (as
        # the update's read-back) the successors found by walking the edges, each once, sorted:
        # the same states in the same order, so the same bits, but Z scans of the support
        # rather than of a span that can be 30 times wider (Tag numbered opponent-major).
        wide = hi - lo >= 4 * blen + 64
        nc = hi - lo + 1
        if wide:
            nc = 0
            for k in range(blen):
                s = bidx[boff + k]
                for e in range(T_ptr[a, s], T_ptr[a, s + 1]):
                    j = T_idx[e]
                    if acc[j] > 0.0:
                        cidx[nc] = j
                        nc += 1
                        acc[j] = -acc[j]        # seen: flipped back below
            for t in range(nc):
                acc[cidx[t]] = -acc[cidx[t]]
            cidx[:nc].sort()
        tw = 0.0
        tv = 0.0
        if dense_o:
            for o in range(Z):
                Ow = Ot[o_act[a], o]
                n = 0
                tot = 0.0
                vmax = 0.0
                vmin = np.inf
                for t in range(nc):
                    j = np.int64(cidx[t]) if wide else lo + t
                    v = acc[j] * Ow[j]
                    if v > 0.0:
                        pidx[n] = j
                        pp[n] = v
                        n += 1
                        tot += v
                        vmax = max(vmax, v)
                        vmin = min(vmin, v)
                if n == 0 or not tot > 0.0:
                    continue
                x = _la_value(pidx, pp, n, lo, hi, tot, vmax, vmin, a, o, Z, q, lab, dfa,
                              heur, scr, thr_r, thr_s)
                tv += tot * x
                tw += tot
        else:
            # Only the observations some predicted state can give, ascending, each with its
            # states in the prediction's order: the dense loop's posteriors and sums, without
            # its Z scans of the prediction.
            ne = 0
            for t in range(nc):
                j = np.int64(cidx[t]) if wide else lo + t
                if acc[j] > 0.0:
                    for e in range(O_ptr[a, j], O_ptr[a, j + 1]):
                        okey[ne] = np.int64(O_idx[e]) * nc + t
                        ne += 1
            okey[:ne].sort()
            k = 0
            while k < ne:
                o = okey[k] // nc
                n = 0
                tot = 0.0
                vmax = 0.0
                vmin = np.inf
                while k < ne and okey[k] // nc == o:
                    t = okey[k] - o * nc
                    k += 1
                    j = np.int64(cidx[t]) if wide else lo + t
                    v = acc[j] * _olik(a, j, o, O_ptr, O_idx, O_p)
                    if v > 0.0:
                        pidx[n] = j
                        pp[n] = v
                        n += 1
                        tot += v
                        vmax = max(vmax, v)
                        vmin = min(vmin, v)
                if n == 0 or not tot > 0.0:
                    continue
                x = _la_value(pidx, pp, n, lo, hi, tot, vmax, vmin, a, o, Z, q, lab, dfa,
                              heur, scr, thr_r, thr_s)
                tv += tot * x
                tw += tot
        for t in range(nc):
            acc[cidx[t] if wide else lo + t] = 0.0
        la[a] = tv / tw if tw > 0.0 else 0.0
    return la


@njit(cache=True)
def _lookahead2(bidx, bp, boff, blen, q, model, lab, dfa, heur, scr, out, left):
    """Two-step lookahead on the exact (normalized) belief: ``out[a]`` = the expectation,
    over the observation, of the value of the posterior after ``a``: 1 at acceptance, 0 at
    the trap, else the best ``_lookahead`` value of its allowed actions (-1 for ``a`` not
    allowed). Up to ``(A·Z)²`` posteriors: for a root, once per decision, not for every node. It
    sees what one step cannot: a test whose answer makes the next treatment right, a move
    that makes the next measurement sharper. ``left``: the steps after ``a`` (``_lookahead``'s).
    Leaves ``scr.ok`` as it found it."""
    has_avail = model.has_avail
    avail = model.avail
    accepting = dfa.accepting
    delta = dfa.delta
    act_bits = lab.act_bits
    ok = scr.ok
    acc = scr.acc
    rb_idx = scr.rb_idx
    rb_p = scr.rb_p
    A = ok.shape[0]
    Z = model.n_obs
    S = acc.shape[0]
    ok0 = ok.copy()
    zero = np.int64(0)
    # Per action only the observations some successor can give, ascending: the others' updates
    # are empty and add nothing (RockSample(11,11): 2 to 4 of 244). Once per decision, so the
    # two arrays are allocated here.
    seen = np.zeros(Z, np.uint8)
    obs = np.zeros(Z, np.int64)
    T_ptr = model.T_ptr
    T_idx = model.T_idx
    O_ptr = model.O_ptr
    O_idx = model.O_idx
    for a in range(A):
        if has_avail and ok0[a] == 0:
            out[a] = -1.0
            continue
        tw = 0.0
        tv = 0.0
        no = 0
        for k in range(blen):
            s = bidx[boff + k]
            for e in range(T_ptr[a, s], T_ptr[a, s + 1]):
                j = T_idx[e]
                for f in range(O_ptr[a, j], O_ptr[a, j + 1]):
                    x = O_idx[f]
                    if seen[x] == 0:
                        seen[x] = 1
                        obs[no] = x
                        no += 1
        obs[:no].sort()
        for t in range(no):
            seen[obs[t]] = 0
        for t in range(no):
            o = obs[t]
            n, tot, vmax, vmin = _update(bidx, bp, boff, blen, 1.0, a, o, model, acc, rb_idx,
                                         rb_p, zero)
            if n == 0:
                continue
            for k in range(n):
                rb_p[k] = rb_p[k] / tot
            q2 = delta[q, _letter(rb_idx, rb_p, zero, n, zero, S - 1, 1.0, 0.0, 0.0, False,
                                  lab, scr) | act_bits[a]]
            v = 0.0
            if accepting[q2]:
                v = 1.0
            elif q2 != dfa.trap:
                nok = A
                if has_avail:
                    nok = _allowed(rb_idx, zero, n, avail, has_avail, ok)
                if nok > 0:
                    la = _lookahead(rb_idx, rb_p, zero, n, 1.0, q2, model, lab, dfa, heur, scr,
                                    left - 1)
                    for b in range(A):
                        if not has_avail or ok[b] == 1:
                            v = max(v, la[b])
            tv += tot * v
            tw += tot
        out[a] = tv / tw if tw > 0.0 else 0.0
    for b in range(A):
        ok[b] = ok0[b]
    return out


@njit(cache=True)
def _pick_lookahead(la, ok, has_avail, st):
    """The allowed action of largest lookahead value ``la`` (``_lookahead``'s), ties
    uniformly at random."""
    best = -2.0
    a = -1
    nties = 0
    for b in range(ok.shape[0]):
        if has_avail and ok[b] == 0:
            continue
        v = la[b]
        if v > best + 1e-12:
            best = v
            a = b
            nties = 1
        elif v >= best - 1e-12:
            nties += 1
            if _randint(st, nties) == 0:
                a = b
    return a


@njit(cache=True)
def _rollout(s, bidx, bp, boff, blen, q, depth, dmax, policy, geps, lsteps, fresh, model, lab,
             dfa, heur, scr, st):
    """Return of a rollout from the belief at ``b[boff:boff+blen]`` (DFA state ``q``, hidden
    state ``s``, ``depth`` actions from the root): 1 if acceptance comes within ``dmax``.
    ``fresh``: ``scr.la`` already holds ``_lookahead`` of that belief (the prior the search
    has just given the node the rollout starts from), so the first guided step reads it.

    Policies: ``0`` uniform over the allowed actions; ``1`` the greedy choice of ``_greedy``
    with probability ``1 - geps``, uniform otherwise; ``2`` the best one-step lookahead
    (``_pick_lookahead``) with probability ``1 - geps``, uniform otherwise, for the first
    ``lsteps`` steps of the rollout, uniform after them; a guided step whose best action is
    expected to change the soft value of the current belief (the one its last lookahead gave
    for the posterior it reached) by less than ``heur.progress`` is uniform too (a fall in
    value is guidance: the steps left no longer allow what the potentials counted on).

    The rollout's beliefs stay unnormalized (the update's total is carried along and folded
    into the next update, once per support state), and their labels come from the update's
    own max/min: one pass over the successors per step, plus the inverted index for the
    atoms that need it."""
    T_ptr = model.T_ptr
    T_idx = model.T_idx
    T_p = model.T_p
    E_idx = model.E_idx
    E_p = model.E_p
    E_lo = model.E_lo
    E_hi = model.E_hi
    O_ptr = model.O_ptr
    O_idx = model.O_idx
    O_p = model.O_p
    dense_o = model.dense_o
    Ot = model.Ot
    o_act = model.o_act
    ell = model.ell
    avail = model.avail
    has_avail = model.has_avail
    delta = dfa.delta
    accepting = dfa.accepting
    trap = dfa.trap
    act_bits = lab.act_bits
    acc = scr.acc
    rb_idx = scr.rb_idx
    rb_p = scr.rb_p
    ok = scr.ok
    S = acc.shape[0]
    A = ok.shape[0]
    buf = 0
    scale = 1.0
    Z = model.n_obs
    # the soft value of the current belief, from the lookahead that led to it; none (so the
    # next step is guided) after a step no lookahead chose
    cur = -np.inf
    while depth < dmax:
        nok = A
        if has_avail:
            nok = _allowed(bidx, boff, blen, avail, has_avail, ok)
            if nok == 0:
                return 0.0
        looked = False
        stay = True
        if policy == 1 and (geps <= 0.0 or _rand(st) >= geps):
            a = _greedy(bidx, bp, boff, blen, scale, q, model, lab, dfa, scr, st)
            stay = False
        elif policy == 2 and lsteps > 0 and (geps <= 0.0 or _rand(st) >= geps):
            lsteps -= 1
            if fresh:
                la = scr.la
            else:
                la = _lookahead(bidx, bp, boff, blen, scale, q, model, lab, dfa, heur, scr,
                                dmax - depth - 1)
            looked = True
            a = _pick_lookahead(la, ok, has_avail, st)
            # no action expected to move the spec-guided value: the guidance has nothing to
            # say here, and a step at random explores where looking again would not
            stay = abs(la[a] - cur) < heur.progress
        if stay:
            a = _randint(st, nok)
            if has_avail:
                for b in range(A):
                    if ok[b] == 1:
                        if a == 0:
                            a = b
                            break
                        a -= 1
        s2 = _sample_T(s, a, T_ptr, T_idx, T_p, st)
        o = _sample_O(a, s2, O_ptr, O_idx, O_p, st)
        doff = buf * S
        # _update's steps, written out: through the extra call this loop ran at half speed
        if ell:
            lo, hi, ne = _scatter_ell(bidx, bp, boff, blen, scale, a, E_idx, E_p, E_lo, E_hi,
                                      acc)
        else:
            lo, hi, ne = _scatter_csr(bidx, bp, boff, blen, scale, a, T_ptr, T_idx, T_p, acc)
        if not dense_o:
            if hi - lo < 4 * blen + 64:
                n, tot, vmax, vmin = _harvest_range_o(lo, hi, a, o, O_ptr, O_idx, O_p, acc,
                                                      rb_idx, rb_p, doff)
            else:
                n, tot, vmax, vmin = _harvest_edges_o(bidx, boff, blen, a, o, T_ptr, T_idx,
                                                      O_ptr, O_idx, O_p, acc, rb_idx, rb_p,
                                                      doff)
        elif hi - lo < 4 * blen + 64:
            n, tot, vmax, vmin = _harvest_range(lo, hi, Ot[o_act[a], o], acc, rb_idx, rb_p, doff)
        else:
            n, tot, vmax, vmin = _harvest_edges(bidx, boff, blen, a, T_ptr, T_idx,
                                                Ot[o_act[a], o], acc, rb_idx, rb_p, doff)
        if not tot > 0.0:
            n = 0
        if n == 0:
            return 0.0
        m = _letter(rb_idx, rb_p, doff, n, lo, hi, tot, vmax, vmin, True, lab, scr) | act_bits[a]
        q = delta[q, m]
        if accepting[q]:
            return 1.0
        if q == trap:
            return 0.0
        cur = scr.sv[a * Z + o] if looked else -np.inf
        bidx = rb_idx
        bp = rb_p
        boff = doff
        blen = n
        scale = 1.0 / tot
        buf = 1 - buf
        s = s2
        depth += 1
        fresh = False
    return 0.0


@njit(cache=True)
def _rollouts(n, s, bidx, bp, blen, q, dmax, policy, geps, lsteps, model, lab, dfa, heur, scr,
              st):
    """Sum of the returns of ``n`` rollouts from one belief (a hook for tests and tuning)."""
    tot = 0.0
    fresh = False
    for _ in range(n):
        tot += _rollout(s, bidx, bp, np.int64(0), blen, q, np.int64(0), dmax, policy, geps,
                        lsteps, fresh, model, lab, dfa, heur, scr, st)
    return tot


# ---------------------------------------------------------------------------------------------
# The tree.

@njit(cache=True, inline="always")
def _status(q, n, accepting, trap):
    if accepting[q]:
        return ST_ACCEPT
    if q == trap:
        return ST_TRAP
    if n == 0:
        return ST_STUCK
    return ST_RUNNING


@njit(cache=True)
def _init_node(node, n_init, left, model, lab, dfa, heur, scr, tree):
    """The built-in node initialisation ⟨V̂_init, N_init⟩: every allowed action of ``node``
    (``scr.ok``, when the model restricts actions) starts with ``n_init`` pseudo-visits of
    value ``_lookahead`` (the expected spec-guided value one step ahead; ``left``: the steps
    the search has after the node's action)."""
    A = scr.ok.shape[0]
    la = _lookahead(tree.pool_idx, tree.pool_p, tree.node_boff[node],
                    np.int64(tree.node_blen[node]), 1.0,
                    tree.node_q[node], model, lab, dfa, heur, scr, left)
    act_N = tree.act_N
    act_V = tree.act_V
    act_ok = tree.act_ok
    for b in range(A):
        k = node * A + b
        if act_ok[k] == 1:
            act_N[k] = n_init
            act_V[k] = la[b]
            tree.node_N[node] += n_init


@njit(cache=True)
def _new_root(q, n, init, n_init, dmax, model, lab, dfa, heur, scr, tree):
    """Node 0 of an empty tree, whose belief the caller has written at the start of the pool;
    with ``init`` 1, its actions get the built-in prior (``_init_node``), for a search of
    depth ``dmax``."""
    avail = model.avail
    has_avail = model.has_avail
    accepting = dfa.accepting
    trap = dfa.trap
    ok = scr.ok
    node_status = tree.node_status
    act_N = tree.act_N
    act_V = tree.act_V
    act_child = tree.act_child
    act_ok = tree.act_ok
    pool_idx = tree.pool_idx
    fill = tree.fill
    A = ok.shape[0]
    tree.node_q[0] = q
    tree.node_N[0] = 0
    tree.node_obs[0] = -1
    tree.node_sib[0] = -1
    tree.node_boff[0] = 0
    tree.node_blen[0] = n
    act_R = tree.act_R
    act_n = tree.act_n
    for b in range(A):
        act_N[b] = 0
        act_V[b] = 0.0
        act_child[b] = -1
        act_ok[b] = 1
        act_R[b] = 0.0
        act_n[b] = 0
    fill[0] = 1
    fill[1] = n
    node_status[0] = _status(q, n, accepting, trap)
    if node_status[0] == ST_RUNNING and has_avail:
        if _allowed(pool_idx, np.int64(0), n, avail, has_avail, ok) == 0:
            node_status[0] = ST_STUCK
        for b in range(A):
            act_ok[b] = ok[b]
    if init >= 1 and node_status[0] == ST_RUNNING:
        _init_node(np.int64(0), n_init, dmax - 1, model, lab, dfa, heur, scr, tree)
        if init == 2:
            # the root's prior looks two steps ahead: its pseudo-visits keep their count
            la2 = _lookahead2(pool_idx, tree.pool_p, np.int64(0), n, q, model, lab, dfa, heur,
                              scr, np.empty(A), dmax - 1)
            for b in range(A):
                if act_ok[b] == 1:
                    act_V[b] = la2[b]


@njit(cache=True, nogil=True)   # lets a Dask worker's event loop run during a search
def _search(n_sims, dmax, c, lam, policy, geps, lsteps, init, n_init, model, lab, dfa, heur, scr,
            tree, path, cdf, sqlog, rsq, st):
    """Run up to ``n_sims`` simulations from node 0; returns how many ran. ``init`` 1 or 2
    gives every new node the built-in prior (``_init_node``, ``n_init`` pseudo-visits); 0
    none (2 differs at the root only, which ``_new_root`` initialises). ``lam`` is the
    backup's weight of the sampled return (1: the mean of Algorithm 1; 0: the best action's
    simulated mean, as in a Bellman backup; MaxMCTS(λ) of Khandelwal et al. 2016).
    ``tree.fill[2]`` counts the simulations that reached acceptance.

    Stops early, before a simulation, when the node arrays or the belief pool could overflow
    during it; the caller grows them and calls again."""
    T_ptr = model.T_ptr
    T_idx = model.T_idx
    T_p = model.T_p
    O_ptr = model.O_ptr
    O_idx = model.O_idx
    O_p = model.O_p
    avail = model.avail
    has_avail = model.has_avail
    delta = dfa.delta
    accepting = dfa.accepting
    trap = dfa.trap
    act_bits = lab.act_bits
    acc = scr.acc
    ok = scr.ok
    node_q = tree.node_q
    node_status = tree.node_status
    node_N = tree.node_N
    node_boff = tree.node_boff
    node_blen = tree.node_blen
    node_obs = tree.node_obs
    node_sib = tree.node_sib
    act_N = tree.act_N
    act_V = tree.act_V
    act_child = tree.act_child
    act_ok = tree.act_ok
    act_R = tree.act_R
    act_n = tree.act_n
    pool_idx = tree.pool_idx
    pool_p = tree.pool_p
    fill = tree.fill
    S = acc.shape[0]
    A = ok.shape[0]
    ntab = sqlog.shape[0]
    if node_status[0] != ST_RUNNING:
        return 0
    # Cumulative root belief, for s ~ B(root) by bisection.
    off = node_boff[0]
    nr = np.int64(node_blen[0])
    tot = 0.0
    for k in range(nr):
        tot += pool_p[off + k]
        cdf[k] = tot
    done = 0
    for _ in range(n_sims):
        if fill[0] + 1 > node_q.shape[0] or fill[1] + S > pool_idx.shape[0]:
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
            a = np.int64(-1)   # a literal -1 got the leaves compiled for it (module docstring)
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
            o = _sample_O(a, s2, O_ptr, O_idx, O_p, st)
            child = act_child[ka]
            while child >= 0 and node_obs[child] != o:
                child = node_sib[child]
            depth += 1
            if child >= 0:
                stc = np.int64(node_status[child])
                if stc != ST_RUNNING:
                    node_N[child] += 1
                    if stc == ST_ACCEPT:
                        R = 1.0
                    break
                node = child
                s = s2
                continue
            # Expand: the new node (node, a, o) with its exact belief and DFA state.
            child = fill[0]
            fill[0] += 1
            boff = fill[1]
            n = _bupdate(pool_idx, pool_p, node_boff[node], np.int64(node_blen[node]), a, o,
                         model, acc,
                         pool_idx, pool_p, boff)
            fill[1] += n
            q = node_q[node]
            if n > 0:
                # the step's letter: the new belief's, and did(a) for the action taken
                q = delta[q, _letter(pool_idx, pool_p, boff, n, 0, S - 1, 1.0, 0.0, 0.0, False,
                                     lab, scr) | act_bits[a]]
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
                act_R[child * A + b] = 0.0
                act_n[child * A + b] = 0
            stc = _status(q, n, accepting, trap)
            if stc == ST_RUNNING and has_avail:
                if _allowed(pool_idx, boff, n, avail, has_avail, ok) == 0:
                    stc = np.int64(ST_STUCK)
                for b in range(A):
                    act_ok[child * A + b] = ok[b]
            node_status[child] = stc
            if stc == ST_ACCEPT:
                R = 1.0
            elif stc == ST_RUNNING:
                # the prior's lookahead is the rollout's first guided step, on the same
                # belief: computed once (a quarter of the default search's lookaheads)
                fresh = init >= 1
                if fresh:
                    _init_node(child, n_init, dmax - depth - 1, model, lab, dfa, heur, scr,
                               tree)
                R = _rollout(s2, pool_idx, pool_p, boff, n, q, depth, dmax, policy, geps, lsteps,
                             fresh, model, lab, dfa, heur, scr, st)
            break
        # Back up from the deepest step. With lam < 1 the value a step passes to the one
        # above is lam·(what it received) + (1 - lam)·(the best simulated mean of its node's
        # actions): a mean over every simulation through a node counts the exploration of
        # its bad actions too, and under a narrow plan that drags the value of the step
        # into it far below what the plan is worth (docs/quality.md, eighth round).
        G = R
        for k in range(plen - 1, -1, -1):
            kk = path[k]
            nd = kk // A
            node_N[nd] += 1
            act_N[kk] += 1
            act_V[kk] += (G - act_V[kk]) / act_N[kk]
            act_n[kk] += 1
            act_R[kk] += (G - act_R[kk]) / act_n[kk]
            if lam < 1.0:
                bv = -1.0
                for b in range(A):
                    kb = nd * A + b
                    if act_ok[kb] == 1 and act_n[kb] > 0 and act_R[kb] > bv:
                        bv = act_R[kb]
                if bv >= 0.0:
                    G = lam * G + (1.0 - lam) * bv
        if R > 0.0:
            fill[2] += 1
        done += 1
    return done


@njit(cache=True)
def _reroot(new_root, A, tree, out, queue):
    """Copy the subtree under ``new_root`` into the empty tree ``out`` (node 0 = new root)."""
    node_q = tree.node_q
    node_status = tree.node_status
    node_N = tree.node_N
    node_boff = tree.node_boff
    node_blen = tree.node_blen
    node_obs = tree.node_obs
    node_sib = tree.node_sib
    act_N = tree.act_N
    act_V = tree.act_V
    act_child = tree.act_child
    act_ok = tree.act_ok
    act_R = tree.act_R
    act_n = tree.act_n
    pool_idx = tree.pool_idx
    pool_p = tree.pool_p
    q2 = out.node_q
    st2 = out.node_status
    N2 = out.node_N
    boff2 = out.node_boff
    blen2 = out.node_blen
    obs2 = out.node_obs
    sib2 = out.node_sib
    aN2 = out.act_N
    aV2 = out.act_V
    ach2 = out.act_child
    aok2 = out.act_ok
    aR2 = out.act_R
    an2 = out.act_n
    pidx2 = out.pool_idx
    pp2 = out.pool_p
    fill2 = out.fill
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
        n = np.int64(node_blen[u])
        o0 = node_boff[u]
        boff2[nu] = used
        blen2[nu] = n
        for j in range(n):
            pidx2[used + j] = pool_idx[o0 + j]
            pp2[used + j] = pool_p[o0 + j]
        used += n
        for b in range(A):
            k = u * A + b
            k2 = nu * A + b
            aN2[k2] = act_N[k]
            aV2[k2] = act_V[k]
            aR2[k2] = act_R[k]
            an2[k2] = act_n[k]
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
    fill2[0] = tail
    fill2[1] = used
    return tail
