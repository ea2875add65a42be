"""MCTS throughput on the drone model (4×4, 8×8, 16×16) and the paper's 100-run experiment.

    python bench/bench_mcts.py                      # throughput, POMCP peer, 100-run experiment
    python bench/bench_mcts.py --baseline OLD_ROOT  # also an older checkout's engine, side by side
    python bench/bench_mcts.py --baseline OLD.py    # ... or one self-contained engine module
    python bench/bench_mcts.py --throughput-only    # the throughput table alone
    python bench/bench_mcts.py --case-study         # the experiment, every SEMANTICS §9 reading
    python bench/bench_mcts.py --json out.json      # machine-readable results as well
    python bench/bench_mcts.py --big                # also the big models (below)
    python bench/bench_mcts.py --big-only           # the big models alone

Everything goes through the real pipeline: ``examples/drone.sciltl`` compiled with ``--set N=…``
(model, DFA, lowered labeling), not the test fixture. Throughput is measured from the prior
belief (a fresh tree per decision, 2000 simulations, d_max = 20, one core), as simulations per
CPU second (``time.process_time``: on a shared machine that is what one core gives), best of
several repetitions after a warm-up that compiles or loads the numba code; wall-clock rates are
printed too. pomdp_py's POMCP (``bench/peer_pomcp.py``) is timed on the 4×4 model in the same
run when pomdp_py is importable.

``--big`` adds the models users bring: the Cassandra files of the shared material that are
there (``$SCILTL_MATERIAL/pomdp``: hallway, and hallway2, mit when present; nothing is
fetched), Tag (870 states) as ``bench/tag_model.py`` writes it into a temporary folder (twice:
its states numbered robot-major, and opponent-major as ``tag o-major``), each with a simple
reach spec, and the drone at N = 32. Tag's file is read by the same reader as the
others; its compile time counts the reading, not the writing. Per model: the compile time
(parse, model, DFA, labeling), simulations per CPU second from the prior with the paper's
search and with the default one, and the memory of the 2,000-simulation tree (the bytes its
arrays hold, and of those the bytes in use).

``--baseline`` takes the root of an older checkout (a ``git worktree`` of an older commit, say):
its whole ``sciltl`` package is copied to a fixed temporary folder as ``sciltl_baseline``, with
its absolute ``sciltl`` imports rewritten (relative ones resolve as they are), and imported
beside the current one. It builds the drone from its own ``examples/drone.sciltl`` with its own
pipeline, and both engines are timed interleaved in one process; the table gives the ratio
now/baseline per case and says when the two trees differ. The copy is rewritten only where the
checkout changed, so numba's cache beside it stays valid from one run to the next. A single
``.py`` file is loaded as a module of the current package instead (``sciltl.runtime.mcts.``
plus its stem): that suits an engine module that imports only what the current package still
has, such as the engine before it was split from its kernels.
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import importlib
import importlib.util
import json
import re
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "bench")]

from sciltl.experiments.executors import run_experiment  # noqa: E402
from sciltl.experiments.stats import format_summary  # noqa: E402
from sciltl.runtime.limits import MCTSSettings  # noqa: E402

import tag_model  # noqa: E402

SPEC = ROOT / "examples" / "drone.sciltl"
BASELINE_PACKAGE = "sciltl_baseline"


def _engine_module(pkg: str) -> ModuleType:
    """The module holding ``MCTSEngine`` in package ``pkg`` (its place moved over time)."""
    for name in (f"{pkg}.runtime.mcts.engine", f"{pkg}.runtime.mcts"):
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError:
            continue
        if hasattr(mod, "MCTSEngine"):
            return mod
    raise ImportError(f"no MCTSEngine in {pkg}.runtime.mcts(.engine)")


class Pipeline:
    """One package's way from the drone spec to an engine at the prior: its compiler, its
    labeling, its initial product state and its ``MCTSEngine`` (the current package, or an
    older checkout loaded beside it)."""

    def __init__(self, pkg: str = "sciltl", spec: Path = SPEC,
                 engine: ModuleType | None = None) -> None:
        imp = importlib.import_module
        self.pkg = pkg
        self.spec = spec
        self.compile_file = imp(f"{pkg}.compiler.frontend").compile_file
        self.lower = imp(f"{pkg}.compiler.labeling").lower
        self.compile_labeling = imp(f"{pkg}.runtime.labeling_eval").compile_labeling
        self.initial_state = imp(f"{pkg}.runtime.product").initial_state
        self.engine = engine or _engine_module(pkg)
        self.built: dict = {}

    def build(self, N: int, stay: bool = False, diag: bool = True):
        """``(model, compiled labeling, dfa, compile seconds)`` of the drone from the spec."""
        key = (N, stay, diag)
        if key not in self.built:
            t0 = time.perf_counter()
            c = self.compile_file(self.spec, sets={"N": str(N), "STAY": str(stay).lower(),
                                                   "DIAG": str(diag).lower()})
            m = c.program.model
            cl = self.compile_labeling(self.lower(c.abstraction), m.n_states)
            self.built[key] = (m, cl, c.dfa, time.perf_counter() - t0)
        return self.built[key]


NOW = Pipeline()
_BUILT = NOW.built


def build(N: int, stay: bool = False, diag: bool = True):
    """``(model, compiled labeling, dfa, compile seconds)`` of the drone, current package."""
    return NOW.build(N, stay, diag)


def embedded(N: int = 4, S: int = 65536):
    """The ``N``×``N`` drone with its states at the middle of ``S`` states, the others never
    reached (each loops to itself): the same beliefs, supports and trees in a model of ``S``
    states, to see what the number of states alone costs."""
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
    # Observations the same way, row by row (no dense A·S·Z table): the unreached states
    # observe the last observation surely, the drone's keep their rows.
    o_indptr, o_indices, o_probs = [], [], []
    last = np.full(S, m.n_obs - 1, np.int32)
    for a in range(A):
        ip = np.asarray(m.O_indptr[a], dtype=np.int64)
        deg = np.ones(S, np.int64)
        deg[off:off + n] = np.diff(ip)
        o_indptr.append(np.concatenate([[0], np.cumsum(deg)]))
        block = slice(ip[0], ip[-1])
        o_indices.append(np.concatenate([last[:off], m.O_indices[a][block],
                                         last[off + n:]]).astype(np.int32))
        o_probs.append(np.concatenate([np.ones(off), m.O_probs[a][block],
                                       np.ones(S - off - n)]))
    init = np.zeros(S)
    init[off:off + n] = m.init
    values = np.zeros((S, m.values.shape[1]), np.int32)
    values[off:off + n] = m.values
    big = dataclasses.replace(m, name=m.name + "-embedded", values=values,
                              T_indptr=np.stack(indptr), T_indices=indices, T_probs=probs,
                              O_indptr=np.stack(o_indptr), O_indices=o_indices,
                              O_probs=o_probs, init=init, available=None)
    # The labeling on the new numbering: an extreme atom over every state stays one.
    state_of = np.repeat(np.arange(n), np.diff(cl.inv_ptr)) + off
    inv_ptr = np.zeros(S + 1, np.int64)
    np.cumsum(np.bincount(state_of, minlength=S), out=inv_ptr[1:])
    size = np.where((cl.atom_kind != 0) & (cl.atom_size == n), S, cl.atom_size)
    big_cl = dataclasses.replace(cl, n_states=S, inv_ptr=inv_ptr, atom_size=size)
    return big, big_cl, d


_SCILTL_IMPORT = re.compile(r"\b(from|import)(\s+)sciltl\b")
_SCILTL_NAME = re.compile(r"""(['"])sciltl(\.\w+)?(?=['".])""")


def _rewriter(package: Path) -> Callable[[str], str]:
    """A function that makes a module of the older package import ``sciltl_baseline`` where it
    said ``sciltl``: in import statements, and in strings that name the package or one of its
    modules (lazy imports, ``resources.files``), not in file names such as ``sciltl.lark``."""
    mods = {f.stem for f in package.iterdir() if f.suffix == ".py" or (f / "__init__.py").is_file()}

    def name(m: re.Match) -> str:
        sub = m.group(2)
        if sub is not None and sub[1:] not in mods:
            return m.group(0)
        return f"{m.group(1)}{BASELINE_PACKAGE}{sub or ''}"

    def rewrite(text: str) -> str:
        text = _SCILTL_IMPORT.sub(rf"\1\2{BASELINE_PACKAGE}", text)
        return _SCILTL_NAME.sub(name, text)
    return rewrite


def _sync(src: Path, dest: Path, transform: Callable[[str], str] | None = None) -> None:
    """Mirror the tree ``src`` at ``dest``, writing a file only when its content changes: the
    untouched ones keep their times, which numba's cache index checks."""
    keep = set()
    for f in sorted(src.rglob("*")):
        if "__pycache__" in f.parts or not f.is_file():
            continue
        rel = f.relative_to(src)
        keep.add(rel)
        out = dest / rel
        data = f.read_bytes()
        if transform is not None and f.suffix == ".py":
            data = transform(data.decode("utf-8")).encode("utf-8")
        if out.is_file() and out.read_bytes() == data:
            continue
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(data)
    for f in sorted(dest.rglob("*"), reverse=True):
        if f.is_file() and "__pycache__" not in f.parts and f.relative_to(dest) not in keep:
            f.unlink()


def load_baseline_package(root: Path) -> str:
    """Import an older checkout's ``sciltl`` package as ``sciltl_baseline`` (see the module
    docstring); returns the package name."""
    root = root.resolve()
    if not (root / "sciltl" / "__init__.py").is_file():
        raise SystemExit(f"--baseline {root}: no sciltl/__init__.py there (give the root of "
                         "a checkout, or one engine .py file)")
    tag = hashlib.sha1(str(root).encode()).hexdigest()[:12]
    home = Path(tempfile.gettempdir()) / f"sciltl-bench-baseline-{tag}"
    _sync(root / "sciltl", home / BASELINE_PACKAGE, _rewriter(root / "sciltl"))
    if (root / "grammar").is_dir():      # the parser finds it beside the package
        _sync(root / "grammar", home / "grammar")
    stray = home / BASELINE_PACKAGE / "grammar"
    if stray.exists() and not (root / "sciltl" / "grammar").exists():
        shutil.rmtree(stray)
    sys.path.insert(0, str(home))
    importlib.import_module(BASELINE_PACKAGE)
    return BASELINE_PACKAGE


def load_engine_module(path: str) -> ModuleType:
    """One engine module loaded beside the current one, as ``sciltl.runtime.mcts.<stem>``: its
    imports must resolve in the current package."""
    name = "sciltl.runtime.mcts." + Path(path).stem
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise SystemExit(f"--baseline {path}: not a Python module")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    try:
        spec.loader.exec_module(mod)
    except ImportError as e:
        raise SystemExit(f"--baseline {path}: {e}. Its imports do not resolve in the current "
                         "package; give the root of its checkout instead") from None
    return mod


def load_baseline(path: str) -> Pipeline:
    """The pipeline of ``--baseline``: an older checkout's root, or one engine module."""
    p = Path(path)
    if p.is_dir():
        pkg = load_baseline_package(p)
        spec = p / "examples" / "drone.sciltl"
        return Pipeline(pkg, spec if spec.is_file() else SPEC)
    if p.suffix == ".py" and p.is_file():
        return Pipeline(engine=load_engine_module(str(p)))
    raise SystemExit(f"--baseline {path}: neither a checkout's root nor a .py file")


def side_by_side(cases: dict, sims: int = 2000, depth: int = 20, reps: int = 7,
                 rollout: str = "uniform") -> dict:
    """Simulations per second for each case ``name: (pipeline, model, labeling, dfa)`` from its
    prior (the pipeline's engine and initial state), repetitions interleaved so every case sees
    the same machine."""
    engines, roots = {}, {}
    for k, (pipe, m, cl, d) in cases.items():
        x = pipe.initial_state(m, cl, d)
        e = pipe.engine.MCTSEngine(m, cl, d, depth=depth, seed=0, rollout=rollout,
                                   capacity=2 * sims + 16)
        e.reset(x.belief, x.q)
        e.search(200)    # warm-up: numba compile or cache load
        engines[k], roots[k] = e, x
    cpu: dict = {k: [] for k in cases}
    wall: dict = {k: [] for k in cases}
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
               rollout: str = "uniform", pipelines: dict | None = None) -> dict:
    """Simulations per second for each pipeline's engine on its own ``N``×``N`` drone (the
    current one under ``"now"``)."""
    pipelines = pipelines or {"now": NOW}
    cases = {k: (pipe, *pipe.build(N)[:3]) for k, pipe in pipelines.items()}
    out = side_by_side(cases, sims, depth, reps, rollout)
    m = cases["now"][1]
    out.update(N=N, states=m.n_states, support0=out["now"]["support0"], rollout=rollout,
               best=out["now"]["best"])
    if "baseline" in out:
        out["ratio"] = out["now"]["best"] / out["baseline"]["best"]
        out["ratio_median"] = out["now"]["median"] / out["baseline"]["median"]
    return out


# A reach spec per Cassandra model: its goal states (the hallways mark them with their own
# observation). Tag is ours (bench/tag_model.py), in both its numberings: the same model and
# spec, the robot's cell major (a belief that knows it spans 30 consecutive states) or the
# opponent's (it spans ~800): the lookahead's cost follows that span, not the support.
CASSANDRA = {"hallway": "P(state >= 56) >= 0.9", "hallway2": "P(state >= 88) >= 0.9",
             "mit": "P(state >= 200) >= 0.9"}
GENERATED = {"tag": "robot", "tag o-major": "opponent"}
# The drone at N = 32 (1,048,576 states) is refused by the model's table limit (its dense
# observation table, A x S x Z = 26M entries); N = 20 is the largest the limits take.
DRONE_BIG = (32, 20)


def big_cases() -> dict:
    """``name: (model, compiled labeling, dfa, compile seconds)`` for the big models here."""
    import os

    from sciltl.compiler.frontend import compile_text

    def compile_case(name: str, path: Path, goal: str) -> None:
        t0 = time.perf_counter()
        c = compile_text(f'model "{path}";\npred goal := {goal};\nspec reach := F goal;\n',
                         file=str(ROOT / "bench" / f"{name}.sciltl"))
        m = c.program.model
        cl = NOW.compile_labeling(NOW.lower(c.abstraction), m.n_states)
        cases[name] = (m, cl, c.dfa, time.perf_counter() - t0)

    cases: dict = {}
    material = os.environ.get("SCILTL_MATERIAL")
    folder = Path(material) / "pomdp" if material else None
    for name, goal in CASSANDRA.items():
        path = next((p for p in sorted(folder.glob("*.POMDP"))
                     if p.stem.split(".")[0].lower() == name), None) if folder else None
        if path is not None:
            compile_case(name, path, goal)
    if folder is None:
        print("  (SCILTL_MATERIAL is not set: no Cassandra models from the material)")
    with tempfile.TemporaryDirectory(prefix="sciltl-bench-") as tmp:
        for name, order in GENERATED.items():
            path = tag_model.write_tag(Path(tmp) / f"tag-{order}.POMDP", order)
            compile_case(name, path, tag_model.GOAL[order] + " >= 0.9")
    from sciltl.errors import SciltlError

    for N in DRONE_BIG:
        try:
            cases[f"drone {N}x{N}"] = build(N)
        except SciltlError as e:
            print(f"  drone {N}x{N}: refused: {str(e).splitlines()[-1]}")
    return cases


def big_models(sims: int = 2000, reps: int = 3) -> list[dict]:
    """The throughput lines of the big models: compile time, simulations per CPU second
    (the paper's search and the default one) and the tree's memory after ``sims``."""
    out = []
    for name, (m, cl, d, comp) in big_cases().items():
        x = NOW.initial_state(m, cl, d)
        row: dict = {"model": name, "states": m.n_states, "actions": m.n_actions,
                     "observations": m.n_obs, "support0": x.belief.support_size,
                     "compile_s": comp}
        for label, st in (("paper", MCTSSettings.paper()), ("default", MCTSSettings())):
            e = NOW.engine.MCTSEngine(m, cl, d, depth=st.depth, seed=0, rollout=st.rollout,
                                      init=st.init, n_init=st.n_init,
                                      lookahead_steps=st.lookahead_steps,
                                      capacity=2 * sims + 16)
            e.reset(x.belief, x.q)
            e.search(50)                     # numba compile or cache load
            best = 0.0
            for _ in range(reps):
                e.reset(x.belief, x.q)
                c0 = time.process_time()
                e.search(sims)
                best = max(best, sims / max(time.process_time() - c0, 1e-9))
            t = e._tree
            used = (int(t.fill[0]) * (33 + 21 * m.n_actions) + int(t.fill[1]) * 12)
            row[label] = {"sims_per_s": best, "tree_bytes": e.tree_nbytes,
                          "tree_used_bytes": used, "nodes": e.n_nodes}
        out.append(row)
        p, dft = row["paper"], row["default"]
        print(f"  {name:14s} {m.n_states:8d} states {m.n_actions:2d} actions {m.n_obs:3d} obs, "
              f"support {row['support0']:6d}: compile {comp:6.2f} s; sims/s paper "
              f"{p['sims_per_s']:9,.0f}, default {dft['sims_per_s']:9,.0f}; 2000-sim tree "
              f"{dft['tree_bytes'] / 2**20:6.2f} MiB held, {dft['tree_used_bytes'] / 2**20:6.2f}"
              f" MiB used", flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--case-study", action="store_true")
    ap.add_argument("--reps", type=int, default=7)
    ap.add_argument("--baseline", type=str, default=None,
                    help="an older checkout's root (or one engine .py file) to time beside "
                         "the current engine")
    ap.add_argument("--greedy", action="store_true", help="also time the greedy rollout")
    ap.add_argument("--throughput-only", action="store_true",
                    help="the throughput table alone: no embedded case, POMCP or experiment")
    ap.add_argument("--no-peer", action="store_true")
    ap.add_argument("--big", action="store_true",
                    help="also the big models: Cassandra files, the drone at N = 32")
    ap.add_argument("--big-only", action="store_true", help="the big models alone")
    ap.add_argument("--json", type=str, default=None)
    args = ap.parse_args()
    out: dict = {"jobs": args.jobs}
    if args.big_only:
        print("big models, one core, from the prior (2000 sims, d_max 20):")
        out["big"] = big_models(reps=args.reps)
        if args.json:
            Path(args.json).write_text(json.dumps(out, indent=1, default=str))
        return

    build(4)    # the first compile pays for imports
    _BUILT.clear()
    for N in (4, 8, 16):
        build(N)
    print("compile examples/drone.sciltl (parse, check, model, DFA, labeling): " + ", ".join(
        f"{N}x{N} {_BUILT[(N, False, True)][3]:.2f} s" for N in (4, 8, 16)))
    out["compile_s"] = {N: _BUILT[(N, False, True)][3] for N in (4, 8, 16)}

    pipelines = {"now": NOW}
    if args.baseline:
        pipelines = {"baseline": load_baseline(args.baseline), "now": NOW}
        base = pipelines["baseline"]
        print(f"baseline: {args.baseline} ({base.engine.__name__}, drone from {base.spec})")
    print("\nsimulations per CPU second, one core, from the prior (2000 sims, d_max 20):")
    tp = {}
    for rollout in ("uniform", "greedy") if args.greedy else ("uniform",):
        for N in (4, 8, 16):
            r = throughput(N, reps=args.reps, rollout=rollout, pipelines=pipelines)
            tp[(rollout, N)] = r
            line = (f"  {rollout:8s} {N:2d}x{N:<2d} ({r['states']:6d} states, support "
                    f"{r['support0']:3d}): {r['now']['best']:10,.0f}  (median "
                    f"{r['now']['median']:,.0f}, wall {r['now']['wall_best']:,.0f})")
            if args.baseline:
                line += (f"   baseline {r['baseline']['best']:,.0f}: now/baseline "
                         f"x{r['ratio']:.3f} (medians x{r['ratio_median']:.3f})"
                         f"{'' if r['same_tree'] else ' (trees differ)'}")
            print(line, flush=True)
        base4 = tp[(rollout, 4)]["best"]
        print(f"  {rollout:8s} ratios: 8x8/4x4 = {tp[(rollout, 8)]['best'] / base4:.3f}, "
              f"16x16/4x4 = {tp[(rollout, 16)]['best'] / base4:.3f}")
    out["throughput"] = list(tp.values())
    # The support law (docs/performance.md): the 16x16's cost per simulation follows its
    # prior's support, so sims/s x support must not fall below the 4x4's.
    for rollout in ("uniform", "greedy") if args.greedy else ("uniform",):
        law = {N: tp[(rollout, N)]["best"] * tp[(rollout, N)]["support0"] for N in (4, 16)}
        print(f"  {rollout:8s} support law: sims/s x prior support, 16x16 {law[16]:,.0f} "
              f"against 4x4 {law[4]:,.0f}: ratio {law[16] / law[4]:.2f} (at least 1)")
        out.setdefault("support_law", {})[rollout] = law
    if args.big:
        print("\nbig models, one core, from the prior (2000 sims, d_max 20):")
        out["big"] = big_models(reps=min(args.reps, 3))
    if args.throughput_only:
        if args.json:
            Path(args.json).write_text(json.dumps(out, indent=1, default=str))
        return
    # The number of states alone: the 4x4 drone inside a model of 65,536 states.
    m4, cl4, d4, _ = build(4)
    both = side_by_side({"4x4": (NOW, m4, cl4, d4),
                         "4x4 in 65536": (NOW, *embedded(4, 65536))}, reps=args.reps)
    r4, rb = both["4x4"]["best"], both["4x4 in 65536"]["best"]
    print(f"  the 4x4 drone (256 states) inside 65,536 states (the rest unreachable), "
          f"side by side: {rb:,.0f} against {r4:,.0f}: ratio {rb / r4:.3f}"
          f"{'' if both['same_tree'] else ' (trees differ)'}")
    out["embedded"] = {"4x4": r4, "4x4_in_65536": rb, "same_tree": both["same_tree"]}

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
