"""The field's large benchmarks, side by side in one run (issue 25: models stored by their
non-zeros): per model its load time, peak memory against its file's size, the prior belief's
support, and simulations per CPU second of the default search and of Algorithm 1, with the
support law's figure, sims/s x support, against the 4x4 drone's measured in the same run.

    SCILTL_MATERIAL=/path/to/material python bench/bench_big.py            # every model
    python bench/bench_big.py --only drone4 drone32 --sims 500

Each model runs in a fresh process (its peak RSS is its own) and the 4x4 drone runs first and
last: the machine's drift shows in its two figures, and the law compares against the better.
The shared material (SARSOP's POMDPX files, the `.POMDP` files, PAYNT's PRISM model) is read
through ``SCILTL_MATERIAL``; a model that is not there, or that the limits refuse, is reported
as such (the drone at N = 64 has 16.7 million states and about 330 million transitions:
past MAX_NONZEROS, and refused before anything is allocated).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

# A belief spec for a model file without one of its own: be 90% sure of the state, after at
# least one step (so that a model whose start is known still plans).
GENERIC = 'model "{path}";\npred sure := any s: b[s] > 0.9;\nspec s := X F sure;\n'

# name: (source, what). source: ("spec", path-in-repo, consts) | ("file", material path, consts)
CASES: dict[str, tuple] = {
    "drone4": (("spec", "examples/drone.sciltl", {"N": "4"}), "the reference: 4x4 drone"),
    "rocksample78": (("spec", "examples/rocksample.sciltl", None, "pomdpx/RockSample_7_8.pomdpx"),
                     "SARSOP's RockSample(7,8), POMDPX"),
    "rocksample1111": (("spec", "examples/rocksample11.sciltl", None,
                        "pomdpx/RockSample_11_11.pomdpx"), "SARSOP's RockSample(11,11), POMDPX"),
    "tagavoid": (("file", "pomdp/TagAvoid.POMDP", None), "Tag (TagAvoid.POMDP)"),
    "hallway2": (("file", "pomdp/hallway2.POMDP", None), "hallway2.POMDP"),
    "mit": (("file", "pomdp/mit.POMDP", None), "mit.POMDP"),
    "rocks-4-20": (("file", "prism/paynt-large-rocks-4-20.prism", {}),
                   "PAYNT's rocks-4-20, PRISM"),
    "drone32": (("spec", "examples/drone.sciltl", {"N": "32"}), "the drone at N = 32"),
    "drone64": (("spec", "examples/drone.sciltl", {"N": "64"}), "the drone at N = 64"),
}


def _rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _compile(name: str, material: str | None) -> tuple:
    """The compiled spec of a case and the size of the file(s) it reads."""
    from sciltl.compiler.check.checker import check_text
    from sciltl.compiler.frontend import compile_file, compile_program

    src = CASES[name][0]
    if src[0] == "spec":
        path = ROOT / src[1]
        model_path = None
        if len(src) > 3:
            if not material:
                raise FileNotFoundError("SCILTL_MATERIAL is unset")
            model_path = Path(material) / src[3]
        size = (model_path or path).stat().st_size
        spec = compile_file(path, sets=src[2],
                            model_path=str(model_path) if model_path else None)
        return spec, size
    if not material:
        raise FileNotFoundError("SCILTL_MATERIAL is unset")
    path = Path(material) / src[1]
    text = GENERIC.format(path=path)
    prog = check_text(text, str(ROOT / "bench.sciltl"), None, all_specs=False,
                      model_consts=src[2] or None)
    return compile_program(prog, "s"), path.stat().st_size


def one(name: str, sims: int, depth: int, material: str | None) -> dict:
    """Measure one case in this process."""
    from sciltl.compiler.labeling import lower
    from sciltl.errors import SciltlError
    from sciltl.runtime.labeling_eval import compile_labeling
    from sciltl.runtime.limits import MCTSSettings
    from sciltl.runtime.mcts.engine import MCTSEngine
    from sciltl.runtime.product import initial_state

    base = _rss_mib()
    t0 = time.perf_counter()
    try:
        spec, size = _compile(name, material)
    except FileNotFoundError as e:
        return {"name": name, "skipped": str(e)}
    except SciltlError as e:
        return {"name": name, "refused": str(e).splitlines()[0][:160]}
    load = time.perf_counter() - t0
    m = spec.program.model
    out: dict = {"name": name, "states": m.n_states, "actions": m.n_actions,
                 "observations": m.n_obs, "file_bytes": size, "load_s": load,
                 "rss_load_mib": _rss_mib(), "rss_base_mib": base,
                 "T_nnz": sum(len(x) for x in m.T_indices), "O_nnz": m.obs_nnz}
    cl = compile_labeling(lower(spec.abstraction), m.n_states)
    x = initial_state(m, cl, spec.dfa)
    out["support"] = x.belief.support_size
    if x.status != "running":
        out["status"] = x.status
        return out
    for mode, s in (("default", MCTSSettings()), ("paper", MCTSSettings.paper())):
        eng = MCTSEngine(m, cl, spec.dfa, depth=depth, rollout=s.rollout, init=s.init,
                         seed=0, n_init=s.n_init, backup_lambda=s.backup_lambda,
                         capacity=2 * sims + 16)
        eng.reset(x.belief, x.q)
        eng.search(min(50, sims))          # warm-up: the kernels' first call
        best = 0.0
        for _ in range(3):
            eng.reset(x.belief, x.q)
            c0 = time.process_time()
            eng.search(sims)
            best = max(best, sims / max(time.process_time() - c0, 1e-9))
        out[f"sims_per_cpu_s_{mode}"] = best
        del eng        # before the next engine: the peak is one engine's, as in synth
    out["rss_peak_mib"] = _rss_mib()
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", default=None, help="cases to run (default: all)")
    ap.add_argument("--sims", type=int, default=1000)
    ap.add_argument("--depth", type=int, default=20)
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--json", default=None, help="write the rows to this file")
    a = ap.parse_args(argv)
    material = os.environ.get("SCILTL_MATERIAL")
    if a.one:
        print(json.dumps(one(a.one, a.sims, a.depth, material)))
        return 0
    names = a.only or list(CASES)
    unknown = [n for n in names if n not in CASES]
    if unknown:
        ap.error(f"unknown case(s): {', '.join(unknown)}; known: {', '.join(CASES)}")
    order = ["drone4"] + [n for n in names if n != "drone4"] + ["drone4"]
    rows: list[dict] = []
    for n in order:
        r = subprocess.run([sys.executable, __file__, "--one", n, "--sims", str(a.sims),
                            "--depth", str(a.depth)], capture_output=True, text=True)
        if r.returncode != 0:
            rows.append({"name": n, "failed": r.stderr.strip().splitlines()[-1:]})
        else:
            rows.append(json.loads(r.stdout.strip().splitlines()[-1]))
        _print(rows[-1])
    ref = [r for r in rows if r["name"] == "drone4" and "sims_per_cpu_s_paper" in r]
    if ref:
        law4 = max(r["sims_per_cpu_s_paper"] * r["support"] for r in ref)
        print(f"\nsupport law (Algorithm 1): sims/s x prior support, against the 4x4 drone's "
              f"{law4:,.0f}")
        for r in rows[1:-1]:
            if "sims_per_cpu_s_paper" in r:
                law = r["sims_per_cpu_s_paper"] * r["support"]
                print(f"  {r['name']:15s} {law:14,.0f}  = {law / law4:6.2f} x the 4x4's")
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1))
    return 0


def _print(r: dict) -> None:
    n = r["name"]
    for why in ("skipped", "refused", "failed"):
        if why in r:
            print(f"{n:15s} {why}: {r[why]}")
            return
    line = (f"{n:15s} {r['states']:>10,} states {r['actions']:3d} actions "
            f"{r['observations']:6,} obs | T {r['T_nnz']:>11,} O {r['O_nnz']:>11,} non-zeros"
            f" | file {r['file_bytes'] / 1e6:7.2f} MB, load {r['load_s']:6.2f} s, RSS "
            f"{r['rss_load_mib']:7.0f} MiB | support {r['support']:6,}")
    if "sims_per_cpu_s_paper" in r:
        line += (f" | sims/CPU s default {r['sims_per_cpu_s_default']:9,.0f}, Algorithm 1 "
                 f"{r['sims_per_cpu_s_paper']:9,.0f}, peak RSS {r['rss_peak_mib']:6.0f} MiB")
    print(line, flush=True)


if __name__ == "__main__":
    raise SystemExit(main())
