"""Parameter sweeps (``sciltlc sweep sweep.yaml``): a grid of ``synth`` settings, one table.

The file (docs/scale.md has the whole format)::

    file: drone.sciltl        # the spec file, relative to the sweep file
    spec: mission             # optional: which spec (default: the first)
    runs: 20                  # episodes per grid point
    seed: 0
    jobs: 2                   # or  scheduler: local:2  /  tcp://host:8786
    fixed: {depth: 20, horizon: 100, set: {N: 4}}
    axes:                     # the grid is the product of these lists
      sims: [250, 1000]
      c: [0.5, 1.0, 2.0]
      set.N: [4, 6]           # a constant, as `--set N=...`

Every point runs its episodes on the same engine (one Dask cluster for the whole sweep), with
the run seeding of ``synth``, so a point's results are those ``synth`` gives for its settings.
The table (CSV and JSON) has one row per point; the plot shows, for each axis, the success rate
against that axis with its 95% Wilson band, one line per combination of the other axes.
"""
from __future__ import annotations

import csv
import itertools
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import yaml

from sciltl.compiler.frontend import compile_file
from sciltl.errors import SciltlError
from sciltl.experiments.distributed import DaskEngine
from sciltl.experiments.executors import ExperimentResult, iter_episodes
from sciltl.experiments.figures import new_figure, save_figure
from sciltl.experiments.store import write_json_atomic
from sciltl.runtime.labeling_eval import compile_labeling
from sciltl.runtime.limits import (INIT_NAMES, MAX_DEPTH, MAX_JOBS, MAX_SEED, MAX_SIMS,
                                   MAX_STEPS, ROLLOUT_NAMES, MCTSSettings, check_limits)

# The synth options a sweep may set or vary, with their type checks.
_BACKENDS = ("auto", "mona", "native")


def _int(lo: int, hi: int) -> Callable[[Any], int]:
    def conv(v: Any) -> int:
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise ValueError(f"an integer in {lo:,}..{hi:,}")
        return v
    return conv


def _float(v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError("a finite number")
    return float(v)


def _in_range(lo: float, hi: float) -> Callable[[Any], float]:
    def conv(v: Any) -> float:
        x = _float(v)
        if not lo <= x <= hi:
            raise ValueError(f"a number in [{lo:g}, {hi:g}]" if math.isfinite(hi)
                             else f"a number >= {lo:g}")
        return x
    return conv


def _pos_float_or_none(v: Any) -> float | None:
    if v is None:
        return None
    x = _float(v)
    if x <= 0:
        raise ValueError("a positive number of seconds (or null)")
    return x


def _choice(options: tuple[str, ...]) -> Callable[[Any], str]:
    def conv(v: Any) -> str:
        if v not in options:
            raise ValueError("one of " + ", ".join(options))
        return v
    return conv


def _bool(v: Any) -> bool:
    if not isinstance(v, bool):
        raise ValueError("true or false")
    return v


# A search option's default None is synth's: MCTSSettings.of_options fills it in at each point
# (Algorithm 1's where the point's rollout is uniform and its init none).
_D = MCTSSettings()
OPTIONS: dict[str, tuple[Callable[[Any], Any], Any]] = {
    "sims": (_int(1, MAX_SIMS), _D.sims), "depth": (_int(1, MAX_DEPTH), _D.depth),
    "c": (_in_range(0.0, math.inf), _D.c),
    "rollout": (_choice(ROLLOUT_NAMES), _D.rollout), "init": (_choice(INIT_NAMES), _D.init),
    "reuse": (_bool, None), "horizon_depth": (_bool, None),
    "backup_lambda": (_in_range(0.0, 1.0), None),
    "horizon": (_int(1, MAX_STEPS), 100), "time_budget": (_pos_float_or_none, None),
    "eps": (_float, 1e-9), "backend": (_choice(_BACKENDS), "auto"),
    "seed": (_int(0, MAX_SEED), 0),
}
_SEARCH = ("sims", "depth", "c", "rollout", "init", "reuse", "horizon_depth", "backup_lambda")
SCHEMA = "sciltl/sweep/1"        # the JSON Schema kind of sweep.json (docs/json.md)
_TOP = {"file", "spec", "model", "runs", "seed", "jobs", "scheduler", "fixed", "axes", "out"}


@dataclass
class SweepPlan:
    """A parsed sweep file: where the spec is, what is fixed, and the grid's axes."""

    path: Path
    file: Path
    spec: str | None
    model: Path | None
    runs: int
    jobs: int
    scheduler: str | None
    fixed: dict[str, Any]
    sets: dict[str, str]
    axes: dict[str, list]           # name -> values; constants are named `set.NAME`
    out: Path

    def points(self) -> list[dict[str, Any]]:
        """The grid, the last axis varying fastest."""
        names = list(self.axes)
        return [dict(zip(names, vals)) for vals in itertools.product(*self.axes.values())]


def _err(path: Path, msg: str) -> SciltlError:
    return SciltlError(f"{path}: {msg}")


def _const_text(path: Path, name: str, v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
        return repr(v)
    if isinstance(v, str) and v.strip():
        return v
    raise _err(path, f"constant `{name}`: expected a number, true/false or an expression text, "
                     f"got {v!r}")


def load_plan(path: str | Path) -> SweepPlan:
    """Read and check a sweep file; every mistake is a ``SciltlError`` naming the key."""
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise SciltlError(f"{path}: cannot read: {e.strerror}") from None
    except UnicodeDecodeError:
        raise SciltlError(f"{path}: not UTF-8 text") from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f":{mark.line + 1}:{mark.column + 1}" if mark else ""
        raise SciltlError(f"{path}{where}: error: not valid YAML "
                          f"({getattr(e, 'problem', None) or e})") from None
    if not isinstance(doc, dict):
        raise _err(path, "a sweep file is a mapping with `file:` and `axes:`")
    unknown = sorted(set(map(str, doc)) - _TOP)
    if unknown:
        raise _err(path, f"unknown key `{unknown[0]}` (known: {', '.join(sorted(_TOP))})")
    if not isinstance(doc.get("file"), str):
        raise _err(path, "`file:` must name the .sciltl file (relative to the sweep file)")
    base = path.parent
    file = base / doc["file"]
    if not file.is_file():
        raise _err(path, f"`file:` {doc['file']}: no such file ({file})")
    model = doc.get("model")
    if model is not None and not isinstance(model, str):
        raise _err(path, "`model:` must be a file name")
    runs, seed = doc.get("runs", 20), doc.get("seed", 0)
    jobs = doc.get("jobs", 1)
    for key, v, lo, hi in (("runs", runs, 1, MAX_STEPS), ("seed", seed, 0, MAX_SEED),
                           ("jobs", jobs, 1, MAX_JOBS)):
        try:
            _int(lo, hi)(v)
        except ValueError as e:
            raise _err(path, f"`{key}:` must be {e}") from None
    sched = doc.get("scheduler")
    if sched is not None and not isinstance(sched, str):
        raise _err(path, "`scheduler:` must be an address or local:N")

    fixed: dict[str, Any] = {k: d for k, (_, d) in OPTIONS.items()}
    fixed["seed"] = seed
    sets: dict[str, str] = {}
    raw_fixed = doc.get("fixed") or {}
    if not isinstance(raw_fixed, dict):
        raise _err(path, "`fixed:` must map synth options to values")
    for k, v in raw_fixed.items():
        if k == "set":
            if not isinstance(v, dict):
                raise _err(path, "`fixed: set:` must map constant names to values")
            sets.update({str(n): _const_text(path, str(n), x) for n, x in v.items()})
            continue
        fixed[k] = _option(path, f"fixed: {k}", k, v)

    raw_axes = doc.get("axes")
    if not isinstance(raw_axes, dict) or not raw_axes:
        raise _err(path, "`axes:` must map at least one option (or set.NAME) to a list of values")
    axes: dict[str, list] = {}
    for k, vals in raw_axes.items():
        k = str(k)
        if not isinstance(vals, list) or not vals:
            raise _err(path, f"axis `{k}`: expected a non-empty list of values")
        if len({repr(v) for v in vals}) != len(vals):
            raise _err(path, f"axis `{k}`: a value is listed twice")
        if k.startswith("set."):
            name = k[4:]
            if not name.isidentifier():
                raise _err(path, f"axis `{k}`: `set.` must be followed by a constant's name")
            axes[k] = [_const_text(path, name, v) for v in vals]
        elif k in OPTIONS:
            axes[k] = [_option(path, f"axis {k}", k, v) for v in vals]
        else:
            hint = f"; a constant is written set.{k}" if k.isidentifier() else ""
            raise _err(path, f"axis `{k}`: not a synth option (one of "
                             f"{', '.join(OPTIONS)}){hint}")
    n = math.prod(len(v) for v in axes.values())
    if n > 10_000:
        raise _err(path, f"the grid has {n:,} points; the limit is 10,000")
    out = base / str(doc["out"]) if doc.get("out") else base / f"{path.stem}-out"
    return SweepPlan(path, file, doc.get("spec"), base / model if model else None, runs, jobs,
                     sched, fixed, sets, axes, out)


def _option(path: Path, where: str, key: str, v: Any) -> Any:
    if key not in OPTIONS:
        raise _err(path, f"`{where}`: not a synth option (one of {', '.join(OPTIONS)})")
    try:
        return OPTIONS[key][0](v)
    except ValueError as e:
        raise _err(path, f"`{where}`: expected {e}, got {v!r}") from None


@dataclass
class SweepResult:
    """The rows of the points run so far; ``complete`` is false after an interruption."""

    plan: SweepPlan
    rows: list[dict] = field(default_factory=list)
    complete: bool = True


def run_sweep(plan: SweepPlan, jobs: int | None = None, scheduler: str | None = None,
              progress: Callable[[int, int, dict], None] | None = None,
              result: SweepResult | None = None) -> SweepResult:
    """Run every grid point; ``progress(done, total, row)`` after each. Rows are appended to
    ``result`` as points finish, so a caller that catches ``KeyboardInterrupt`` keeps them."""
    jobs = plan.jobs if jobs is None else jobs
    scheduler = plan.scheduler if scheduler is None else scheduler
    result = result or SweepResult(plan)
    compiled: dict[tuple, tuple] = {}
    points = plan.points()
    engine = DaskEngine(scheduler) if scheduler is not None else None
    try:
        for n, point in enumerate(points):
            opts = dict(plan.fixed)
            sets = dict(plan.sets)
            for k, v in point.items():
                if k.startswith("set."):
                    sets[k[4:]] = v
                else:
                    opts[k] = v
            key = (tuple(sorted(sets.items())), opts["backend"], opts["eps"])
            if key not in compiled:     # a model or DFA is compiled once per distinct setting
                # pruned at the point's own tolerance, as synth --eps prunes
                c = compile_file(plan.file, plan.spec, sets, opts["backend"],
                                 str(plan.model) if plan.model else None, eps=opts["eps"])
                m = c.program.model
                compiled[key] = (c, m, compile_labeling(c.labeling, m.n_states))
            c, m, cl = compiled[key]
            settings = MCTSSettings.of_options(
                **{k: opts[k] for k in _SEARCH}, time_budget=opts["time_budget"])
            check_limits(m, settings)
            t0 = time.perf_counter()
            if engine is not None:
                it = engine.episodes(m, cl, c.dfa, settings, list(range(plan.runs)),
                                     opts["seed"], opts["horizon"])
            else:
                it = iter_episodes(m, cl, c.dfa, settings, range(plan.runs), opts["seed"],
                                   opts["horizon"], jobs)
            try:
                byidx = {r.index: r for r in it}
            finally:
                it.close()
            exp = ExperimentResult(settings, opts["seed"], opts["horizon"],
                                   [byidx[i] for i in sorted(byidx)], time.perf_counter() - t0)
            s = exp.summary()
            row = {"point": n, **{k: point[k] for k in plan.axes},
                   "runs": s["runs"], "successes": s["successes"],
                   "success_rate": s["success_rate"], "wilson_lo": s["wilson95"][0],
                   "wilson_hi": s["wilson95"][1], "steps_success_mean": s["steps_success_mean"],
                   **{f"failures_{k}": v for k, v in s["failures"].items()},
                   "decision_time_mean": s["decision_time_mean"], "wall_time": s["wall_time"],
                   "states": m.n_states}
            result.rows.append(row)
            if progress:
                progress(n + 1, len(points), row)
    finally:
        if engine is not None:
            engine.close()
    return result


def write_tables(res: SweepResult, out: Path) -> tuple[Path, Path]:
    """``sweep.csv`` and ``sweep.json`` in ``out`` (both written atomically)."""
    out.mkdir(parents=True, exist_ok=True)
    plan = res.plan
    doc = {"schema": SCHEMA, "sweep": str(plan.path), "file": str(plan.file), "spec": plan.spec,
           "runs": plan.runs, "fixed": plan.fixed, "set": plan.sets, "axes": plan.axes,
           "complete": res.complete, "rows": res.rows}
    js = out / "sweep.json"
    write_json_atomic(js, doc)
    cs = out / "sweep.csv"
    tmp = out / f".sweep.csv.tmp{os.getpid()}"
    cols = list(res.rows[0]) if res.rows else ["point", *plan.axes]
    with open(tmp, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for r in res.rows:
            w.writerow({k: ("" if isinstance(v, float) and not math.isfinite(v) else v)
                        for k, v in r.items()})
    os.replace(tmp, cs)
    return cs, js


def plot_sweep(res: SweepResult, path: Path | None = None) -> Any:
    """Success rate against each axis with its Wilson band, as a matplotlib ``Figure`` (written
    to ``path`` when given); one line per combination of the other axes (at most 8 lines per
    panel, the rest summarized in the table)."""
    axes = list(res.plan.axes)
    fig = new_figure((4.6 * len(axes), 3.6))
    panels = fig.subplots(1, len(axes), squeeze=False)
    for ax, name in zip(panels[0], axes):
        values = res.plan.axes[name]
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
        pos = {repr(v): (float(v) if numeric else i) for i, v in enumerate(values)}
        others = [a for a in axes if a != name]
        groups: dict[tuple, list[dict]] = {}
        for r in res.rows:
            groups.setdefault(tuple(r[a] for a in others), []).append(r)
        for g, rows in list(groups.items())[:8]:
            rows = sorted(rows, key=lambda r: pos[repr(r[name])])
            x = [pos[repr(r[name])] for r in rows]
            label = ", ".join(f"{a}={v}" for a, v in zip(others, g)) or None
            line, = ax.plot(x, [r["success_rate"] for r in rows], marker="o", label=label)
            ax.fill_between(x, [r["wilson_lo"] for r in rows], [r["wilson_hi"] for r in rows],
                            color=line.get_color(), alpha=0.18, linewidth=0)
        if numeric:
            if all(v > 0 for v in values) and max(values) / min(values) >= 8:
                ax.set_xscale("log")
        else:
            ax.set_xticks(range(len(values)), [str(v) for v in values])
        ax.set_xlabel(name)
        ax.set_ylabel("success rate (95% Wilson band)")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
        if len(groups) > 1:
            ax.legend(fontsize=7)
    fig.suptitle(f"{res.plan.file.name}: {res.plan.runs} runs per point"
                 + ("" if res.complete else " (interrupted)"))
    fig.tight_layout()
    if path is not None:
        save_figure(fig, path, dpi=120)
    return fig
