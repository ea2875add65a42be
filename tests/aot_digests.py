"""Digests of searches, run by tests/test_aot.py twice: in its own process (the ahead-of-time
kernels) and as ``python tests/aot_digests.py`` with ``SCILTL_KERNELS=jit`` (numba's JIT), so
that the two builds of ``kernels.py`` can be compared bit for bit. Every entry kernel is called:
``_new_root``, ``_search`` (each rollout policy and initialisation), ``_reroot`` (a kept
subtree), ``_rollouts``, ``_lookahead``/``_lookahead2``, ``_allowed`` (a model with
``requires``), ``_bupdate`` and ``_letter``."""
from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

CASES = [("drone", "uniform", "none"), ("drone", "greedy", "none"),
         ("drone", "lookahead", "lookahead"), ("drone", "lookahead", "lookahead2"),
         ("rover", "lookahead", "lookahead2"), ("clinic", "lookahead", "lookahead2"),
         ("tag", "lookahead", "lookahead2")]


def _tag():
    """bench/tag_model.py's Tag numbered opponent-major: its beliefs span wide index ranges
    (the lookahead's wide read-back)."""
    import tempfile

    from conftest import load_script
    from sciltl.compiler.frontend import compile_text

    mod = load_script("bench/tag_model.py", "bench_tag_model")
    with tempfile.TemporaryDirectory() as d:
        path = mod.write_tag(Path(d) / "tag.POMDP", "opponent")
        return compile_text(f'model "{path}";\npred goal := {mod.GOAL["opponent"]} >= 0.9;\n'
                            f'spec reach := F goal;\n', file=str(Path(d) / "tag.sciltl"))


def _h(*arrays: object) -> str:
    d = hashlib.sha256()
    for a in arrays:
        d.update(np.ascontiguousarray(a).tobytes() if isinstance(a, np.ndarray)
                 else repr(a).encode())
    return d.hexdigest()[:20]


def digests() -> dict[str, object]:
    """Per case: the tree after a search, after a kept subtree's second search, and the
    prior, rollout, update and letter values at the root (see the module docstring)."""
    from sciltl.compiler.frontend import compile_file
    from sciltl.compiler.labeling import lower
    from sciltl.runtime import mcts
    from sciltl.runtime.labeling_eval import compile_labeling
    from sciltl.runtime.mcts import compiled_letter, compiled_update
    from sciltl.runtime.mcts.engine import MCTSEngine
    from sciltl.runtime.product import initial_state, step

    out: dict[str, object] = {"aot": mcts.AOT is not None}
    specs = {}
    for name, rollout, init in CASES:
        if name == "tag" and not (ROOT / "bench" / "tag_model.py").exists():
            continue        # an sdist has no bench/
        if name not in specs:
            c = _tag() if name == "tag" else compile_file(ROOT / "examples" / f"{name}.sciltl")
            m = c.program.model
            specs[name] = (m, compile_labeling(lower(c.abstraction), m.n_states), c.dfa)
        m, cl, dfa = specs[name]
        eng = MCTSEngine(m, cl, dfa, depth=12, rollout=rollout, init=init, seed=7)
        x = initial_state(m, cl, dfa)
        eng.reset(x.belief, x.q)
        a = eng.search(sims=300)
        t = eng._tree
        n, A = eng.n_nodes, eng.A
        rec = {"action": a, "tree": _h(t.node_q[:n], t.node_N[:n], t.node_status[:n],
                                       t.act_N[:n * A], t.act_V[:n * A])}
        rec["prior"] = _h(eng.lookahead(x.belief, x.q), eng.lookahead(x.belief, x.q, steps=2))
        s0 = int(np.flatnonzero(x.belief.p > 0)[0])
        s0 = int(x.belief.idx[s0])
        rec["rollouts"] = repr(eng.rollout_mean(x.belief, x.q, s0, 8, n=50))
        # the real step the search chose, the observation its first child saw: keep that subtree
        o = None
        v = int(t.act_child[a])
        if v >= 0:
            o = int(t.node_obs[v])
        if o is not None:
            nxt = step(m, cl, dfa, x, a, o)
            if nxt is not None:
                kept = eng.advance(a, o, nxt.belief, nxt.q, reuse=True)
                eng.search(sims=100)
                t = eng._tree
                n = eng.n_nodes
                rec["kept"] = [kept, _h(t.node_q[:n], t.node_N[:n], t.act_N[:n * A],
                                        t.act_V[:n * A])]
                upd = compiled_update(m, x.belief, a, o)
                rec["update"] = _h(upd.idx, upd.p) if upd is not None else None
                rec["letter"] = compiled_letter(cl, nxt.belief)
        out[f"{name}/{rollout}/{init}"] = rec
    return out


if __name__ == "__main__":
    print(json.dumps(digests()))
