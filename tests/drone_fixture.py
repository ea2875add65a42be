"""The paper's drone-probing case study (SEMANTICS §9) built in plain Python, for runtime tests.

Coordinates are ``(x, y)`` with east = +x and north = +y; the drone starts at (0, 0) and lands at
(N-1, N-1). Readings left open by the paper are parameters:

- ``target_stays``: whether the target's possible next cells include its own cell;
- ``view``: ``"3x3"`` (the 8 neighbours and the cell under the drone; a diagonal neighbour NE
  gives NE surely) or ``"plus"`` (the 4 neighbours and the cell under the drone).

The DFA is the hand-derived minimal complete DFA of
``F located & F landed & (!landed U located)`` over props (located, landed):
q0 = nothing yet, q1 = located seen and not landed, q2 = accepting sink, q3 = trap.
"""
from __future__ import annotations

import numpy as np

from sciltl.core.dfa import DFA
from sciltl.core.labels import ExtremeAtom, Labeling, LinearAtom
from sciltl.core.model import Model, obs_from_dense

ACTIONS = ("N", "S", "E", "W", "X")
OBSERVATIONS = ("SW", "NW", "NE", "SE", "None")
_MOVES = {"N": (0, 1), "S": (0, -1), "E": (1, 0), "W": (-1, 0), "X": (0, 0)}


def drone_dfa() -> DFA:
    """Letter m: bit 0 = located, bit 1 = landed."""
    delta = np.array([[0, 1, 3, 2],
                      [1, 1, 2, 2],
                      [2, 2, 2, 2],
                      [3, 3, 3, 3]], dtype=np.int32)
    return DFA(props=("located", "landed"), delta=delta, init=0,
               accepting=np.array([False, False, True, False]), trap=3)


def _quadrant_obs(ddx: int, ddy: int, view: str) -> dict[int, float] | None:
    """Observation distribution for target offset (ddx, ddy) from the drone; None if not in view."""
    SW, NW, NE, SE = 0, 1, 2, 3
    if ddx == 0 and ddy == 0:
        return {SW: 0.25, NW: 0.25, NE: 0.25, SE: 0.25}
    if abs(ddx) + abs(ddy) == 1:
        if ddy == 1:
            return {NE: 0.5, NW: 0.5}
        if ddy == -1:
            return {SE: 0.5, SW: 0.5}
        if ddx == 1:
            return {NE: 0.5, SE: 0.5}
        return {NW: 0.5, SW: 0.5}
    if view == "3x3" and abs(ddx) == 1 and abs(ddy) == 1:
        return {(NE if ddx == 1 else NW) if ddy == 1 else (SE if ddx == 1 else SW): 1.0}
    return None


def drone_model(N: int = 4, target_stays: bool = False, view: str = "3x3") -> Model:
    """The drone POMDP on an ``N×N`` grid: ``N**4`` states ``(dx, dy, tx, ty)``."""
    if view not in ("3x3", "plus"):
        raise ValueError("view is '3x3' or 'plus'")
    cells = [(x, y) for x in range(N) for y in range(N)]
    cid = {c: i for i, c in enumerate(cells)}
    S = N ** 4

    def sid(d: tuple[int, int], t: tuple[int, int]) -> int:
        return cid[d] * N * N + cid[t]

    values = np.array([[d[0], d[1], t[0], t[1]] for d in cells for t in cells], dtype=np.int32)
    tmoves: list[list[tuple[int, int]]] = []
    for (x, y) in cells:
        nxt = [(x + dx, y + dy) for dx, dy in ((0, 1), (0, -1), (1, 0), (-1, 0))
               if 0 <= x + dx < N and 0 <= y + dy < N]
        if target_stays:
            nxt.append((x, y))
        tmoves.append(nxt)
    A = len(ACTIONS)
    T_indptr = np.zeros((A, S + 1), dtype=np.int64)
    T_indices, T_probs = [], []
    for a, name in enumerate(ACTIONS):
        mx, my = _MOVES[name]
        idx, pr, ptr = [], [], [0]
        for d in cells:
            nd = (d[0] + mx, d[1] + my)
            if not (0 <= nd[0] < N and 0 <= nd[1] < N):
                nd = d   # a move off the grid leaves the drone in place
            for t in cells:
                nt = tmoves[cid[t]]
                for c in sorted(sid(nd, tt) for tt in nt):
                    idx.append(c)
                    pr.append(1.0 / len(nt))
                ptr.append(len(idx))
        T_indptr[a] = ptr
        T_indices.append(np.array(idx, dtype=np.int32))
        T_probs.append(np.array(pr, dtype=np.float64))
    # One observation row per state, the same under every action: CSR, observations ascending.
    orow: list[list[tuple[int, float]]] = [[] for _ in range(S)]
    for d in cells:
        for t in cells:
            dist = _quadrant_obs(t[0] - d[0], t[1] - d[1], view)
            orow[sid(d, t)] = sorted(dist.items()) if dist is not None else [(4, 1.0)]
    O_ptr = np.zeros(S + 1, dtype=np.int64)
    np.cumsum([len(r) for r in orow], out=O_ptr[1:])
    O_idx = np.array([o for r in orow for o, _ in r], dtype=np.int32)
    O_pr = np.array([p for r in orow for _, p in r], dtype=np.float64)
    init = np.zeros(S)
    corners = {(0, 0), (0, N - 1), (N - 1, 0), (N - 1, N - 1)}
    starts = [t for t in cells if t not in corners]
    for t in starts:
        init[sid((0, 0), t)] = 1.0 / len(starts)
    return Model(name=f"drone{N}x{N}", var_names=("dx", "dy", "tx", "ty"),
                 domains=tuple(tuple(range(N)) for _ in range(4)), values=values,
                 actions=ACTIONS, observations=OBSERVATIONS, T_indptr=T_indptr,
                 T_indices=T_indices, T_probs=T_probs,
                 O_indptr=np.tile(O_ptr, (A, 1)), O_indices=[O_idx.copy() for _ in range(A)],
                 O_probs=[O_pr.copy() for _ in range(A)], init=init,
                 meta={"N": N, "target_stays": target_stays, "view": view})


def drone_labeling(N: int = 4, threshold: float = 0.9) -> Labeling:
    """``located := any s: b[s] > threshold``, ``landed := P(drone == (N-1, N-1)) >= 1``."""
    S = N ** 4
    land = np.flatnonzero(np.arange(S) // (N * N) == (N - 1) * N + (N - 1))
    atoms = [ExtremeAtom("max", np.arange(S, dtype=np.int64), ">", threshold,
                         text=f"any s: b[s] > {threshold}", n_atoms=S),
             LinearAtom(land.astype(np.int64), np.ones(land.size), ">=", 1.0,
                        text=f"P(drone == ({N-1},{N-1})) >= 1")]
    return Labeling(atoms=atoms, props=[("atom", 0), ("atom", 1)],
                    prop_names=["located", "landed"],
                    prop_texts=[atoms[0].text, atoms[1].text])


def drone(N: int = 4, target_stays: bool = False, view: str = "3x3"):
    """``(model, labeling, dfa)`` of the case study under one reading."""
    return drone_model(N, target_stays, view), drone_labeling(N), drone_dfa()


def dense_model(T: np.ndarray, O: np.ndarray, init: np.ndarray, name: str = "m",
                actions: tuple[str, ...] | None = None,
                observations: tuple[str, ...] | None = None,
                available: np.ndarray | None = None) -> Model:
    """A one-variable Model from dense ``T[a, s, s']``, ``O[a, s', o]`` (zeros dropped), for
    small hand-made and random test models."""
    A, S, _ = T.shape
    Z = O.shape[2]
    T_indptr = np.zeros((A, S + 1), dtype=np.int64)
    T_indices, T_probs = [], []
    for a in range(A):
        rows = [np.flatnonzero(T[a, s] > 0) for s in range(S)]
        T_indptr[a, 1:] = np.cumsum([r.size for r in rows])
        T_indices.append(np.concatenate(rows).astype(np.int32) if rows else np.zeros(0, np.int32))
        T_probs.append(np.concatenate([T[a, s, r] for s, r in enumerate(rows)]).astype(np.float64))
    return Model(name=name, var_names=("s",), domains=(tuple(f"s{i}" for i in range(S)),),
                 values=np.arange(S, dtype=np.int32)[:, None],
                 actions=actions or tuple(f"a{i}" for i in range(A)),
                 observations=observations or tuple(f"o{i}" for i in range(Z)),
                 T_indptr=T_indptr, T_indices=T_indices, T_probs=T_probs,
                 **obs_from_dense(O),
                 init=np.asarray(init, dtype=np.float64), available=available)


def tiger(accuracy: float = 0.85) -> Model:
    """Tiger without the doors: states (left, right), one action 'listen' and an uninformative
    'wait'; observations 'hear-left', 'hear-right'."""
    T = np.stack([np.eye(2), np.eye(2)])
    O = np.array([[[accuracy, 1 - accuracy], [1 - accuracy, accuracy]],
                  [[0.5, 0.5], [0.5, 0.5]]])
    return dense_model(T, O, np.array([0.5, 0.5]), "tiger", ("listen", "wait"),
                       ("hear-left", "hear-right"))


def obs_column(model: Model, a: int, o: int) -> np.ndarray:
    """``O(a, ·, o)`` over every state as one ``(S,)`` vector, read off the CSR rows (what the
    dense ``O[a, :, o]`` was; costs the action's stored entries, not ``S·Z``)."""
    col = np.zeros(model.n_states)
    rows = np.repeat(np.arange(model.n_states), np.diff(model.O_indptr[a]))
    hit = model.O_indices[a] == o
    col[rows[hit]] = model.O_probs[a][hit]
    return col
