"""MCTS throughput on the drone model (4×4, 8×8, 16×16) and the paper's 100-run experiment.

    python bench/bench_mcts.py                    # throughput, POMCP peer, the 100-run experiment
    python bench/bench_mcts.py --baseline OLD.py  # also an older mcts.py, side by side
    python bench/bench_mcts.py --case-study       # the experiment under every SEMANTICS §9 reading
    python bench/bench_mcts.py --json out.json    # machine-readable results as well

Everything goes through the real pipeline: ``examples/drone.sciltl`` compiled with ``--set N=…``
(model, DFA, lowered labeling), not the test fixture. Throughput is measured from the prior
belief (a fresh tree per decision, 2000 simulations, d_max = 20, one core), as simulations per
CPU second (``time.process_time``: on a shared machine that is what one core gives), best of
several repetitions after a warm-up that compiles or loads the numba code; wall-clock rates are
printed too. pomdp_py's POMCP (``bench/peer_pomcp.py``) is timed on the 4×4 model in the same
run when pomdp_py is importable.
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "bench")]

from sciltl.compiler.frontend import compile_file  # noqa: E402
from sciltl.compiler.labeling import lower  # noqa: E402
from sciltl.runtime.limits import MCTSSettings  # noqa: E402
from sciltl.experiments.stats import format_summary
from sciltl.experiments.executors import run_experiment  # noqa: E402
from sciltl.runtime.labeling_eval import compile_labeling  # noqa: E402
from sciltl.runtime.mcts import engine as mcts_now  # noqa: E402
from sciltl.runtime.product import initial_state  # noqa: E402

SPEC = ROOT / "examples" / "drone.sciltl"
_BUILT: dict = {}


def build(N: int, stay: bool = False, diag: bool = True):
    """``(model, compiled labeling, dfa, compile seconds)`` of the drone from its spec file."""
    key = (N, stay, diag)
    if key not in _BUILT:
        t0 = time.perf_counter()
        c = compile_file(SPEC, sets={"N": str(N), "STAY": str(stay).lower(),
                                     "DIAG": str(diag).lower()})
        m = c.program.model
        cl = compile_labeling(lower(c.abstraction), m.n_states)
        _BUILT[key] = (m, cl, c.dfa, time.perf_counter() - t0)
    return _BUILT[key]


def embedded(N: int = 4, S: int = 65536):
    """The ``N``×``N`` drone with its states at the middle of ``S`` states, the others never
    reached (each loops to itself): the same beliefs, supports and trees in a model of ``S``
    states, to see what the number of states alone costs."""
    import dataclasses

    import numpy as np

    m, cl, d, _ = build(N)
    n, A = m.n_states, m.n_actions
    off = (S - n) // 2
    indptr, indices, probs = [], [], []
    for a in range(A):
        ip = np.asarray(m.T_indptr[a], dtype=np.int64)
        deg = np.ones(S, np.int64)
        deg[off:off + n] = np.diff(ip)
        indptr.append(np.concatenate([[0], np.cumsum(deg)]))
        idx = np.arange(S, dtype=np.int32)
        pr = np.ones(S)
        block = slice(ip[0], ip[-1])
        indices.append(np.concatenate([idx[:off], m.T_indices[a][block] + off,
                                       idx[off + n:]]).astype(np.int32))
        probs.append(np.concatenate([pr[:off], m.T_probs[a][block], pr[off + n:]]))
    O = np.zeros((A, S, m.n_obs))
    O[:, :, m.n_obs - 1] = 1.0
    O[:, off:off + n, :] = m.O
    init = np.zeros(S)
    init[off:off + n] = m.init
    values = np.zeros((S, m.values.shape[1]), np.int32)
    values[off:off + n] = m.values
    big = dataclasses.replace(m, name=m.name + "-embedded", values=values,
                              T_indptr=np.stack(indptr), T_indices=indices, T_probs=probs,
                              O=O, init=init, available=None)
    # The labeling on the new numbering: an extreme atom over every state stays one.
    state_of = np.repeat(np.arange(n), np.diff(cl.inv_ptr)) + off
    inv_ptr = np.zeros(S + 1, np.int64)
    np.cumsum(np.bincount(state_of, minlength=S), out=inv_ptr[1:])
    size = np.where((cl.atom_kind != 0) & (cl.atom_size == n), S, cl.atom_size)
    big_cl = dataclasses.replace(cl, n_states=S, inv_ptr=inv_ptr, atom_size=size)
    return big, big_cl, d


def load_engine_module(path: str):
    """An older ``mcts.py`` loaded beside the current one (as ``sciltl.runtime.<stem>``)."""
    name = "sciltl.runtime." + Path(path).stem
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def side_by_side(cases: dict, sims: int = 2000, depth: int = 20, reps: int = 7,
                 rollout: str = "uniform") -> dict:
    """Simulations per second for each case ``name: (engine module, model, labeling, dfa)``
    from its prior, repetitions interleaved so every case sees the same machine."""
    engines, roots = {}, {}
    for k, (mod, m, cl, d) in cases.items():
        x = initial_state(m, cl, d)
        e = mod.MCTSEngine(m, cl, d, depth=depth, seed=0, rollout=rollout,
                           capacity=2 * sims + 16)
        e.reset(x.belief, x.q)
        e.search(200)    # warm-up: numba compile or cache load
        engines[k], roots[k] = e, x
    cpu = {k: [] for k in cases}
    wall = {k: [] for k in cases}
    counts = {}
    for _ in range(reps):
        for k, e in engines.items():
            e.reset(roots[k].belief, roots[k].q)
            t0, c0 = time.perf_counter(), time.process_time()
            e.search(sims)
            c1, t1 = time.process_time(), time.perf_counter()
            cpu[k].append(sims / max(c1 - c0, 1e-9))
            wall[k].append(sims / (t1 - t0))
            counts[k] = e.action_counts().tolist()
    out: dict = {}
    for k in cases:
        cpu[k].sort()
        out[k] = {"best": cpu[k][-1], "median": cpu[k][len(cpu[k]) // 2],
                  "wall_best": max(wall[k]), "counts": counts[k],
                  "support0": roots[k].belief.support_size}
    out["same_tree"] = len({tuple(v) for v in counts.values()}) == 1
    return out


def throughput(N: int, sims: int = 2000, depth: int = 20, reps: int = 7,
               rollout: str = "uniform", modules: dict | None = None) -> dict:
    """Simulations per second for each engine module on the ``N``×``N`` drone."""
    modules = modules or {"now": mcts_now}
    m, cl, d, _ = build(N)
    out = side_by_side({k: (mod, m, cl, d) for k, mod in modules.items()}, sims, depth, reps,
                       rollout)
    out.update(N=N, states=m.n_states, support0=out["now"]["support0"], rollout=rollout,
               best=out["now"]["best"])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--case-study", action="store_true")
    ap.add_argument("--reps", type=int, default=7)
    ap.add_argument("--baseline", type=str, default=None,
                    help="an older mcts.py to time beside the current engine")
    ap.add_argument("--greedy", action="store_true", help="also time the greedy rollout")
    ap.add_argument("--no-peer", action="store_true")
    ap.add_argument("--json", type=str, default=None)
    args = ap.parse_args()
    out: dict = {"jobs": args.jobs}

    build(4)    # the first compile pays for imports
    _BUILT.clear()
    for N in (4, 8, 16):
        build(N)
    print("compile examples/drone.sciltl (parse, check, model, DFA, labeling): " + ", ".join(
        f"{N}x{N} {_BUILT[(N, False, True)][3]:.2f} s" for N in (4, 8, 16)))
    out["compile_s"] = {N: _BUILT[(N, False, True)][3] for N in (4, 8, 16)}

    modules = {"now": mcts_now}
    if args.baseline:
        modules = {"baseline": load_engine_module(args.baseline), "now": mcts_now}
    print("\nsimulations per CPU second, one core, from the prior (2000 sims, d_max 20):")
    tp = {}
    for rollout in ("uniform", "greedy") if args.greedy else ("uniform",):
        for N in (4, 8, 16):
            r = throughput(N, reps=args.reps, rollout=rollout, modules=modules)
            tp[(rollout, N)] = r
            line = (f"  {rollout:8s} {N:2d}x{N:<2d} ({r['states']:6d} states, support "
                    f"{r['support0']:3d}): {r['now']['best']:10,.0f}  (median "
                    f"{r['now']['median']:,.0f}, wall {r['now']['wall_best']:,.0f})")
            if args.baseline:
                b = r["baseline"]["best"]
                line += (f"   baseline {b:,.0f}: x{r['now']['best'] / b:.2f}"
                         f"{'' if r['same_tree'] else ' (trees differ)'}")
            print(line)
        base = tp[(rollout, 4)]["best"]
        print(f"  {rollout:8s} ratios: 8x8/4x4 = {tp[(rollout, 8)]['best'] / base:.3f}, "
              f"16x16/4x4 = {tp[(rollout, 16)]['best'] / base:.3f}")
    # The number of states alone: the 4x4 drone inside a model of 65,536 states.
    m4, cl4, d4, _ = build(4)
    both = side_by_side({"4x4": (mcts_now, m4, cl4, d4),
                         "4x4 in 65536": (mcts_now, *embedded(4, 65536))}, reps=args.reps)
    r4, rb = both["4x4"]["best"], both["4x4 in 65536"]["best"]
    print(f"  the 4x4 drone (256 states) inside 65,536 states (the rest unreachable), "
          f"side by side: {rb:,.0f} against {r4:,.0f}: ratio {rb / r4:.3f}"
          f"{'' if both['same_tree'] else ' (trees differ)'}")
    out["embedded"] = {"4x4": r4, "4x4_in_65536": rb, "same_tree": both["same_tree"]}
    out["throughput"] = list(tp.values())

    import peer_pomcp
    if args.no_peer:
        pass
    elif peer_pomcp.available():
        m, _, _, _ = build(4)
        peer = peer_pomcp.measure(m, peer_pomcp.landing_states(m))
        ours = tp[("uniform", 4)]["best"]
        print(f"\npomdp_py POMCP, 4x4, same model, 2000 sims, depth 20: {peer['best']:,.0f} "
              f"sims per CPU second; ours / POMCP = {ours / peer['best']:.1f}")
        out["pomcp"] = dict(peer, ratio=ours / peer["best"])
    else:
        print("\npomdp_py not importable (pip install 'sciltl[bench]'): POMCP comparison skipped")
        out["pomcp"] = None

    readings = [(False, True)]
    if args.case_study:
        readings = [(False, True), (False, False), (True, True), (True, False)]
    out["experiments"] = []
    for stays, diag in readings:
        for reuse in ((False, True) if args.case_study else (False,)):
            m, cl, d, _ = build(4, stays, diag)
            st = MCTSSettings(sims=2000, depth=20, c=1.0, reuse=reuse)
            t0 = time.perf_counter()
            ex = run_experiment(m, cl, d, st, runs=args.runs, seed=0, horizon=100,
                                jobs=args.jobs)
            wall = time.perf_counter() - t0
            s = ex.summary()
            title = (f"\ndrone 4x4, target {'may stay' if stays else 'always moves'}, view "
                     f"{'3x3' if diag else 'plus'}, c=1, reuse={'on' if reuse else 'off'}, "
                     f"{args.runs} runs, {args.jobs} jobs: {wall:.1f} s wall")
            print(format_summary(s, title))
            s = dict(s, target_stays=stays, diag=diag, wall_s=wall)
            s.pop("steps_success", None)
            out["experiments"].append(s)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1, default=str))


if __name__ == "__main__":
    main()
