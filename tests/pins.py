"""Digests that pin what every model that loads gives, bit for bit: its arrays, the exact
belief updates, the letters, the exact solver's values, the search trees and closed-loop runs.

Written for issue 25 (models stored by their non-zeros) *before* the observation table became
sparse: ``tests/data/pins.json`` holds the digests the dense storage gave, and
``tests/test_pins.py`` recomputes them on the current code. The observation table enters a
digest as the dense ``(A, S, Z)`` array (``sciltl.testing.dense.dense_O``), so a storage change
that keeps every probability keeps the digest.

``python tests/pins.py`` prints the digests as JSON (with ``SCILTL_MATERIAL`` set, the shared
material's models too).
"""
from __future__ import annotations

import hashlib
import json
import os
import sys
from pathlib import Path
from typing import Any, Callable

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

THIRD_PARTY = ("rocksample.sciltl", "rocksample11.sciltl")

# A spec for a model file: a belief that becomes sure of a state other than the first, one
# step or more after the start (so that a model whose start is one known state still searches).
GENERIC = ('model "{path}";\npred sure := any s: b[s] > 0.6;\n'
           'pred away := b[{first}] < 0.3;\nspec s := X F (sure & away);\n')


def _h(*items: object) -> str:
    d = hashlib.sha256()
    for a in items:
        if isinstance(a, np.ndarray):
            d.update(str(a.dtype).encode() + str(a.shape).encode())
            d.update(np.ascontiguousarray(a).tobytes())
        else:
            d.update(repr(a).encode())
    return d.hexdigest()[:24]


def _examples() -> dict[str, Callable[[], Any]]:
    from sciltl.compiler.frontend import compile_file

    out: dict[str, Callable[[], Any]] = {}
    for p in sorted((ROOT / "examples").glob("*.sciltl")):
        if p.name not in THIRD_PARTY:      # the material's (rocksample: RockSample's POMDPX)
            out[f"examples/{p.name}"] = lambda p=p: compile_file(p)
    for p in sorted((ROOT / "bench" / "problems").glob("*.sciltl")):
        out[f"bench/problems/{p.name}"] = lambda p=p: compile_file(p)
    for name, consts in (("prism_line.sciltl", {"N": "3"}),
                         ("prism_tiger.sciltl", {"acc": "0.85"}), ("rover_px.sciltl", None)):
        p = ROOT / "tests" / "data" / name
        out[f"tests/data/{name}"] = lambda p=p, c=consts: compile_file(p, model_consts=c)
    for name in ("features.POMDP", "numeric.POMDP", "start_exclude.POMDP", "start_state.POMDP",
                 "tiger_px.POMDP", "names.yaml", "tiny.yaml", "rover_px.yaml", "rover.pomdpx",
                 "rover_dd.pomdpx", "tiger.pomdpx", "prism_lamp.prism"):
        p = ROOT / "tests" / "data" / name
        out[f"tests/data/{name}"] = lambda p=p: _generic(p)
    out["examples/models/corridor.POMDP"] = lambda: _generic(ROOT / "examples" / "models" /
                                                             "corridor.POMDP")
    return out


def _material() -> dict[str, Callable[[], Any]]:
    root = os.environ.get("SCILTL_MATERIAL")
    out: dict[str, Callable[[], Any]] = {}
    if not root:
        return out
    mat = Path(root)
    for p in sorted((mat / "pomdp").glob("*.POMDP")):
        out[f"material/pomdp/{p.name}"] = lambda p=p: _generic(p)
    for name in ("Tiger.pomdpx", "Hallway.pomdpx", "TagAvoid.pomdpx"):
        out[f"material/pomdpx/{name}"] = lambda p=mat / "pomdpx" / name: _generic(p)
    consts = {"storm-simple.prism": {"slippery": "0"}, "storm-maze2.prism": {"sl": "0.075"},
              "storm-refuel.prism": {"N": "4"}, "paynt-grid-simple-4x4.prism": {},
              "paynt-grid-avoid.prism": {}, "paynt-maze-slip.prism": {},
              "paynt-large-maze-10.prism": {}}
    for name, c in consts.items():
        out[f"material/prism/{name}"] = lambda p=mat / "prism" / name, c=c: _generic(p, c)
    return out


def _generic(path: Path, consts: dict[str, str] | None = None) -> Any:
    from sciltl.compiler.frontend import compile_program
    from sciltl.compiler.check.checker import check_text
    from sciltl.formats import load_model

    m = load_model(path, consts or None)
    text = GENERIC.format(path=path, first=_first_state_ref(m))
    prog = check_text(text, str(ROOT / "pin.sciltl"), None, all_specs=False,
                      model_consts=consts or None)
    return compile_program(prog, "s")


def _first_state_ref(m: Any) -> str:
    """A ``b[...]`` index naming the model's first state by its variables' values."""
    vals = [m.domains[v][int(m.values[0, v])] for v in range(len(m.var_names))]
    out = ", ".join(json.dumps(x) if isinstance(x, str) else str(x) for x in vals)
    return out if len(vals) == 1 else f"({out})"


def _model_digest(m: Any) -> str:
    from sciltl.testing.dense import dense_O

    T = [(np.asarray(m.T_indptr[a]), np.asarray(m.T_indices[a]), np.asarray(m.T_probs[a]))
         for a in range(m.n_actions)]
    avail = None if m.available is None else np.asarray(m.available)
    return _h(m.n_states, m.actions, m.observations, m.var_names, m.domains,
              np.asarray(m.values), *[x for row in T for x in row], dense_O(m),
              np.asarray(m.init), avail)


def _belief_digest(m: Any, cl: Any) -> tuple[str, str]:
    """Every child of ``b_0`` and of its first children (the reference update), and the
    letters of all of them (the reference labeling)."""
    from sciltl.runtime.belief import initial_belief, successors
    from sciltl.runtime.labeling_eval import batch_letters

    b0 = initial_belief(m)
    parts: list[object] = []
    lets: list[object] = []
    ptr = np.array([0, b0.support_size], np.int64)
    idx, p = b0.idx, b0.p
    for level in range(2):
        nxt_ptr, nxt_idx, nxt_p = [0], [], []
        for a in range(m.n_actions):
            ch = successors(m, ptr, idx, p, a)
            parts += [ch.parent, ch.obs, ch.prob, ch.ptr, ch.idx, ch.p]
            if len(ch):
                lets.append(batch_letters(cl, ch.ptr, ch.idx, ch.p))
            if level == 0:
                for c in range(min(len(ch), 4)):
                    lo, hi = int(ch.ptr[c]), int(ch.ptr[c + 1])
                    nxt_idx.append(ch.idx[lo:hi])
                    nxt_p.append(ch.p[lo:hi])
                    nxt_ptr.append(nxt_ptr[-1] + hi - lo)
        if level == 0:
            if not nxt_idx:
                break
            ptr = np.asarray(nxt_ptr, np.int64)
            idx = np.concatenate(nxt_idx)
            p = np.concatenate(nxt_p)
    return _h(*parts), _h(*lets)


def _tree_digest(eng: Any) -> str:
    t = eng._tree
    n, pool = int(t.fill[0]), int(t.fill[1])
    A = eng.A
    return _h(t.node_q[:n], t.node_status[:n], t.node_N[:n], t.node_boff[:n], t.node_blen[:n],
              t.node_obs[:n], t.node_sib[:n], t.act_N[:n * A], t.act_V[:n * A],
              t.act_child[:n * A], t.act_ok[:n * A], t.act_R[:n * A], t.act_n[:n * A],
              t.pool_idx[:pool], t.pool_p[:pool], t.fill)


SEARCHES = [("uniform", "none", 1.0), ("greedy", "none", 1.0),
            ("lookahead", "lookahead2", 0.5)]


def _search_digests(m: Any, cl: Any, dfa: Any) -> dict[str, str]:
    from sciltl.runtime.mcts.engine import MCTSEngine
    from sciltl.runtime.product import initial_state

    out = {}
    x0 = initial_state(m, cl, dfa)
    b0, q0 = x0.belief, x0.q
    if x0.status != "running":
        return {"root": x0.status}
    for rollout, init, lam in SEARCHES:
        eng = MCTSEngine(m, cl, dfa, depth=8, rollout=rollout, init=init, seed=7,
                         n_init=10, backup_lambda=lam)
        eng.reset(b0, q0)
        a = eng.search(200)
        lk = eng.lookahead(b0, q0, 1) if init != "none" else np.zeros(0)
        out[f"{rollout}/{init}"] = _h(a, _tree_digest(eng), lk)
    return out


def _solve_digest(spec: Any) -> str:
    from sciltl.api import solve_spec
    from sciltl.errors import SciltlError

    try:
        r = solve_spec(spec, horizon=3, max_nodes=20000)
    except SciltlError as e:
        return "refused: " + str(e).splitlines()[0][:60]
    return _h(r.value, r.best_actions, sorted(r.action_values.items()), r.nodes, r.beliefs)


def _episode_digest(m: Any, cl: Any, dfa: Any) -> str:
    from sciltl.experiments.episodes import run_episode
    from sciltl.runtime.limits import MCTSSettings

    s = MCTSSettings.of_options(sims=100, depth=8)
    parts = []
    for i in range(2):
        r = run_episode(m, cl, dfa, s, seed=3, horizon=8, index=i)
        parts.append((r.outcome, r.actions, r.observations, r.states, r.binf, r.values))
    return _h(parts)


def case_digest(spec: Any) -> dict[str, Any]:
    """The digests of one compiled spec's model, updates, letters, values, trees and runs."""
    from sciltl.compiler.labeling import lower
    from sciltl.runtime.labeling_eval import compile_labeling

    m = spec.program.model
    cl = compile_labeling(lower(spec.abstraction), m.n_states)
    upd, lets = _belief_digest(m, cl)
    return {"model": _model_digest(m), "updates": upd, "letters": lets,
            "solve": _solve_digest(spec), "search": _search_digests(m, cl, spec.dfa),
            "episodes": _episode_digest(m, cl, spec.dfa)}


def cases() -> dict[str, Callable[[], Any]]:
    """Every case: a name and how to compile its spec."""
    return {**_examples(), **_material()}


def digests(names: list[str] | None = None) -> dict[str, Any]:
    """The digests of every case (or those named)."""
    out = {}
    for name, make in cases().items():
        if names is None or name in names:
            print(name, file=sys.stderr, flush=True)
            out[name] = case_digest(make())
    return out


if __name__ == "__main__":
    print(json.dumps(digests(sys.argv[1:] or None), indent=1, sort_keys=True))
