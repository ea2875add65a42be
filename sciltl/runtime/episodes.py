"""Closed-loop runs: MCTS decides, the model plays the environment, statistics over many runs.

A run draws the hidden state from ``s_init``, then repeats: the controller searches and acts,
the model samples ``s' ~ T(s, a, ·)`` and ``o ~ O(a, s', ·)``, the controller updates its
exact belief and DFA state. It ends in ``success`` (acceptance), ``violated`` (the DFA's trap),
``stuck`` (no action allowed in every state of the belief) or ``timeout`` (``horizon`` actions).

Run ``i`` of an experiment with seed ``seed`` takes its random streams from
``SeedSequence(seed, spawn_key=(i, 0))`` (environment) and ``(i, 1)`` (MCTS), so runs are
independent of each other and of how they are spread over processes: ``jobs=N`` or a Dask
cluster gives the same results as ``jobs=1``.
"""
from __future__ import annotations

import math
import multiprocessing as mp
import signal
import time
from dataclasses import asdict, dataclass, field, replace
from typing import Callable, Iterable, Iterator

import numpy as np

from ..compiler.diagnostics import SciltlError
from ..compiler.dfa import DFA
from .controller import Controller, MCTSSettings
from .labeling_eval import CompiledLabeling, compile_labeling
from .labels import Labeling
from .model import Model

OUTCOMES = ("success", "violated", "stuck", "timeout")


@dataclass
class EpisodeResult:
    seed: int
    index: int | None
    outcome: str                    # one of OUTCOMES
    steps: int                      # actions taken
    actions: list[int] = field(default_factory=list)
    observations: list[int] = field(default_factory=list)
    states: list[int] = field(default_factory=list)        # hidden states s_0 … s_steps
    binf: list[float] = field(default_factory=list)        # ‖b_t‖∞ for t = 0 … steps
    decision_times: list[float] = field(default_factory=list)   # seconds per act()
    values: list[float] = field(default_factory=list)      # root estimate at each decision
    sims: list[int] = field(default_factory=list)          # simulations at each decision

    def as_dict(self) -> dict:
        return asdict(self)


def _streams(seed: int, index: int | None) -> tuple[np.random.Generator, int]:
    key = () if index is None else (int(index),)
    env = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key + (0,)))
    planner = int(np.random.SeedSequence(seed, spawn_key=key + (1,))
                  .generate_state(1, np.uint64)[0])
    return env, planner


def _sample_next(model: Model, rng: np.random.Generator, s: int, a: int) -> tuple[int, int]:
    lo, hi = int(model.T_indptr[a][s]), int(model.T_indptr[a][s + 1])
    probs = model.T_probs[a][lo:hi]
    k = int(rng.choice(hi - lo, p=probs / probs.sum()))
    s2 = int(model.T_indices[a][lo + k])
    row = model.O[a, s2]
    o = int(rng.choice(row.shape[0], p=row / row.sum()))
    return s2, o


def run_episode(model: Model, labeling: Labeling | CompiledLabeling, dfa: DFA,
                settings: MCTSSettings | None = None, seed: int = 0, horizon: int = 100,
                index: int | None = None) -> EpisodeResult:
    """One closed-loop run (see the module docstring); ``index`` selects run ``i`` of an
    experiment's seed."""
    settings = settings or MCTSSettings()
    cl = labeling if isinstance(labeling, CompiledLabeling) \
        else compile_labeling(labeling, model.n_states)
    env, planner_seed = _streams(seed, index)
    s = int(env.choice(model.n_states, p=model.init / model.init.sum()))
    ctl = Controller.from_settings(model, cl, dfa, settings, seed=planner_seed)
    res = EpisodeResult(seed=int(seed), index=index, outcome="timeout", steps=0,
                        states=[s], binf=[ctl.belief.max_prob()])
    for _ in range(horizon):
        if ctl.done:
            break
        t0 = time.perf_counter()
        try:
            a = ctl.act()
        except SciltlError:
            res.outcome = "stuck"
            return res
        res.decision_times.append(time.perf_counter() - t0)
        res.values.append(ctl.value)
        res.sims.append(ctl.engine.last_sims)
        s, o = _sample_next(model, env, s, a)
        ctl.observe(a, o)
        res.actions.append(a)
        res.observations.append(o)
        res.states.append(s)
        res.binf.append(ctl.belief.max_prob())
        res.steps += 1
    if ctl.status == "accepted":
        res.outcome = "success"
    elif ctl.status == "trap":
        res.outcome = "violated"
    return res


# -- limits -----------------------------------------------------------------------------------

# The search tree grows by one node per simulation (SEMANTICS §8) and the engine doubles its
# arrays when full, so a decision of ``sims`` simulations holds at most ``sims + 1`` nodes
# (plus what ``reuse`` keeps) in arrays of up to twice that. Each node costs
# ``33 + 21·|A|`` bytes of node arrays and 16 belief-pool entries of 12 bytes (the engine's
# reservation; ~6 are used on the drone), so about 330 bytes on the 5-action drone.
MAX_TREE_NODES = 1 << 24


def tree_bytes_per_node(n_actions: int) -> int:
    """Bytes the MCTS engine reserves per tree node (node arrays and belief pool)."""
    return 33 + 21 * int(n_actions) + 16 * 12


def check_limits(model: Model, settings: MCTSSettings) -> None:
    """Refuse settings past the stated limits, with a ``SciltlError`` that names them."""
    if settings.time_budget is None and settings.sims + 1 > MAX_TREE_NODES:
        per = tree_bytes_per_node(model.n_actions)
        raise SciltlError(f"--sims {settings.sims}: a decision's tree is limited to "
                          f"{MAX_TREE_NODES:,} nodes (one per simulation; {per} bytes each "
                          f"for this model, about {MAX_TREE_NODES * per / 2**30:.0f} GiB)")


# -- experiments ------------------------------------------------------------------------------

_WORKER: dict = {}


def _worker_init(model, cl, dfa, settings, seed, horizon) -> None:
    # Ctrl-C at a terminal reaches the whole process group: the parent stops the pool itself,
    # so the workers ignore SIGINT rather than each print a KeyboardInterrupt traceback; and
    # SIGTERM (how the pool stops them) must end them quietly, whatever the parent installed.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _WORKER.update(model=model, cl=cl, dfa=dfa, settings=settings, seed=seed, horizon=horizon)


def _worker_run(i: int) -> EpisodeResult:
    w = _WORKER
    return run_episode(w["model"], w["cl"], w["dfa"], w["settings"], w["seed"], w["horizon"], i)


def iter_episodes(model: Model, labeling: Labeling | CompiledLabeling, dfa: DFA,
                  settings: MCTSSettings | None = None, indices: Iterable[int] = (),
                  seed: int = 0, horizon: int = 100, jobs: int = 1,
                  scheduler: str | None = None) -> Iterator[EpisodeResult]:
    """Run the episodes ``indices`` of an experiment; yield each result as it finishes.

    In one process (``jobs=1``) they come in order; with ``jobs > 1`` worker processes, or on
    a Dask cluster (``scheduler``: an address or ``local:N``, see ``sciltl.runtime.distributed``)
    they come as they finish. Each result is the same whatever runs it. Closing the generator
    (or an exception in the consumer, such as ``KeyboardInterrupt``) stops the workers."""
    settings = settings or MCTSSettings()
    cl = labeling if isinstance(labeling, CompiledLabeling) \
        else compile_labeling(labeling, model.n_states)
    check_limits(model, settings)
    todo = [int(i) for i in indices]
    if todo and scheduler is None:
        warm_up(model, cl, dfa, settings)
    if scheduler is not None:
        from .distributed import DaskEngine

        with DaskEngine(scheduler) as engine:
            yield from engine.episodes(model, cl, dfa, settings, todo, seed, horizon)
    elif jobs <= 1 or len(todo) <= 1:
        for i in todo:
            yield run_episode(model, cl, dfa, settings, seed, horizon, i)
    else:
        yield from _pool_episodes(model, cl, dfa, settings, todo, seed, horizon, jobs)


def warm_up(model: Model, cl: CompiledLabeling, dfa: DFA, settings: MCTSSettings) -> None:
    """Compile (or load from numba's cache) the search code before any decision is timed;
    forked workers inherit it. Draws from a generator of its own: no run's result changes."""
    ctl = Controller.from_settings(model, cl, dfa, replace(settings, sims=1, time_budget=None,
                                                           reuse=False), seed=0)
    if not ctl.done:
        try:
            ctl.act()
        except SciltlError:
            pass   # a stuck prior belief: run_episode reports it


MAX_WORKER_DEATHS = 2   # an episode whose worker dies this often is an error, not bad luck


def _pool_episodes(model, cl, dfa, settings, todo: list[int], seed: int, horizon: int,
                   jobs: int) -> Iterator[EpisodeResult]:
    """Episodes on local worker processes. A worker that dies (killed, out of memory) breaks
    the pool: the episodes it had not returned are run again on a new pool, and since an
    episode depends only on its index, the rerun gives the result the lost run would have."""
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    methods = mp.get_all_start_methods()
    ctx = mp.get_context("fork" if "fork" in methods else "spawn")
    left = list(todo)
    deaths: dict[int, int] = {}
    while left:
        ex = ProcessPoolExecutor(min(jobs, len(left)), mp_context=ctx, initializer=_worker_init,
                                 initargs=(model, cl, dfa, settings, seed, horizon))
        futures = {ex.submit(_worker_run, i): i for i in left}
        broken = False
        try:
            pending = set(futures)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in done:
                    try:
                        r = f.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    left.remove(futures[f])
                    yield r
                if broken:
                    break
        finally:
            # On interruption or a broken pool, stop the workers now rather than after their
            # current episode.
            procs = list(getattr(ex, "_processes", {}).values())
            ex.shutdown(wait=False, cancel_futures=True)
            for p in procs:
                if p.is_alive():
                    p.terminate()
            for p in procs:
                p.join()
        if broken:
            for i in left:
                deaths[i] = deaths.get(i, 0) + 1
            worst = max(left, key=lambda i: deaths[i])
            if deaths[worst] > MAX_WORKER_DEATHS:
                raise SciltlError(f"worker processes died {deaths[worst]} times while episode "
                                  f"{worst} was running or waiting (out of memory? killed?)")


@dataclass
class ExperimentResult:
    settings: MCTSSettings
    seed: int
    horizon: int
    results: list[EpisodeResult]
    wall_time: float

    def summary(self) -> dict:
        d = summarize(self.results)
        d.update(settings=self.settings.as_dict(), seed=self.seed, horizon=self.horizon,
                 wall_time=self.wall_time)
        return d


def run_experiment(model: Model, labeling: Labeling | CompiledLabeling, dfa: DFA,
                   settings: MCTSSettings | None = None, runs: int = 100, seed: int = 0,
                   horizon: int = 100, jobs: int = 1,
                   progress: Callable[[int, EpisodeResult], None] | None = None,
                   scheduler: str | None = None) -> ExperimentResult:
    """``runs`` independent runs; ``jobs`` worker processes or a Dask ``scheduler`` (results do
    not depend on either).

    ``progress(done, result)`` is called as each run finishes; ``results`` are in run order."""
    settings = settings or MCTSSettings()
    t0 = time.perf_counter()
    results: list[EpisodeResult] = []
    for r in iter_episodes(model, labeling, dfa, settings, range(runs), seed, horizon, jobs,
                           scheduler):
        results.append(r)
        if progress:
            progress(len(results), r)
    # Sorted so that the summary (float sums included) does not depend on finishing order.
    results.sort(key=lambda r: r.index)
    return ExperimentResult(settings, seed, horizon, results, time.perf_counter() - t0)


# -- statistics -------------------------------------------------------------------------------

def wilson_interval(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The Wilson score interval for ``k`` successes in ``n`` trials (95% by default)."""
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, mid - half), min(1.0, mid + half))


def binf_curve(results: list[EpisodeResult], threshold: float = 0.9,
               only_success: bool = True) -> np.ndarray:
    """Mean ``‖b_t‖∞`` over runs at each ``t``, each run's value held once it passes
    ``threshold`` and held at its last value after the run ends (the paper's Figure 1)."""
    rs = [r for r in results if r.outcome == "success" or not only_success]
    if not rs:
        return np.zeros(0)
    T = max(len(r.binf) for r in rs)
    out = np.zeros((len(rs), T))
    for i, r in enumerate(rs):
        v = np.array(r.binf, dtype=float)
        hit = np.flatnonzero(v > threshold)
        if hit.size:
            v[hit[0]:] = v[hit[0]]
        out[i, :v.size] = v
        out[i, v.size:] = v[-1]
    return out.mean(axis=0)


def summarize(results: list[EpisodeResult]) -> dict:
    """Success rate with its 95% Wilson interval, steps of successful runs, failures by cause,
    time per decision and simulation throughput."""
    n = len(results)
    succ = [r for r in results if r.outcome == "success"]
    k = len(succ)
    steps = np.array([r.steps for r in succ], dtype=float)
    times = np.array([t for r in results for t in r.decision_times], dtype=float)
    sims = np.array([s for r in results for s in r.sims], dtype=float)
    lo, hi = wilson_interval(k, n)
    return {
        "runs": n,
        "successes": k,
        "success_rate": k / n if n else 0.0,
        "wilson95": (lo, hi),
        "steps_success_mean": float(steps.mean()) if k else float("nan"),
        "steps_success_std": float(steps.std(ddof=1)) if k > 1 else float("nan"),
        "steps_success": [int(x) for x in steps],
        "failures": {c: sum(r.outcome == c for r in results) for c in OUTCOMES[1:]},
        "decisions": int(times.size),
        "decision_time_mean": float(times.mean()) if times.size else float("nan"),
        "decision_time_median": float(np.median(times)) if times.size else float("nan"),
        "sims_per_second": float(sims.sum() / times.sum()) if times.size and times.sum() > 0
        else float("nan"),
    }


def format_summary(summary: dict, title: str | None = None) -> str:
    """The summary as an aligned text table."""
    s = summary
    lo, hi = s["wilson95"]
    rows = [
        ("runs", f"{s['runs']}"),
        ("successes", f"{s['successes']} ({100 * s['success_rate']:.1f}%, "
                      f"95% CI {100 * lo:.1f}–{100 * hi:.1f}%)"),
        ("steps (successes)", f"{s['steps_success_mean']:.2f} ± {s['steps_success_std']:.2f}"),
    ]
    for cause, cnt in s["failures"].items():
        rows.append((f"failures: {cause}", f"{cnt}"))
    rows += [
        ("decisions", f"{s['decisions']}"),
        ("time per decision", f"{1e3 * s['decision_time_mean']:.2f} ms mean, "
                              f"{1e3 * s['decision_time_median']:.2f} ms median"),
        ("simulations / s", f"{s['sims_per_second']:,.0f}"),
    ]
    if "wall_time" in s:
        rows.append(("wall time", f"{s['wall_time']:.2f} s"))
    if "settings" in s:
        st = s["settings"]
        rows.append(("settings", ", ".join(f"{k}={v}" for k, v in st.items()
                                          if v is not None)))
    w = max(len(r[0]) for r in rows)
    lines = [title] if title else []
    lines += [f"{name.ljust(w)}  {val}" for name, val in rows]
    return "\n".join(lines)
