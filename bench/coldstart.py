"""Cold start: the first ``sciltlc synth`` with an empty numba cache against the same command
warm, side by side (issue 15's target: 5 s cold, 2 s warm, wall).

    .venv/bin/python bench/coldstart.py                # drone --runs 1 --sims 100
    .venv/bin/python bench/coldstart.py --repeat 3     # warm runs repeated, the median

Each cold run gets a fresh ``NUMBA_CACHE_DIR`` (so nothing of the checkout's own cache is
used); the warm runs reuse the folder the cold run filled. Besides wall time, the CPU seconds
of the child process are reported (the machine is shared: wall time on a loaded machine says
little), with the load average before each row. The floor of any start is importing numba
and the package: measured as ``python -c 'import sciltl.runtime.mcts'`` warm; and numba's own
floor for a process that runs compiled code at all: calling one trivial ``@njit(cache=True)``
function already in the cache (numba sets up its code generator and imports its lowering
registries on the first call, whatever the function).
"""
from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SYNTH = ["-m", "sciltl.cli", "synth", os.path.join(ROOT, "examples", "drone.sciltl"),
         "--runs", "1", "--sims", "100", "--quiet"]
IMPORT = ["-c", "import sciltl.runtime.mcts"]
WARMUP = ["-m", "sciltl.cli", "warmup", "--quiet"]
TRIVIAL = "from numba import njit\n\n\n@njit(cache=True)\ndef f(x):\n    return x + 1\n\n\nf(1)\n"


def timed(args: list[str], cache: str) -> tuple[float, float, str]:
    """Wall and CPU seconds (user + system) of ``python args`` with numba's cache at ``cache``,
    and its standard error."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, *args], env=env, capture_output=True, text=True,
                         cwd=ROOT)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed ({out.returncode}):\n{out.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, out.stderr


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3, help="warm runs (the median is shown)")
    args = ap.parse_args()
    rows: list[tuple[str, float, float, float]] = []
    with tempfile.TemporaryDirectory(prefix="sciltl-cold-") as d:
        load = os.getloadavg()[0]
        wall, cpu, err = timed(SYNTH, os.path.join(d, "a"))
        said = "compiling the search kernels, once" in err
        rows.append(("synth, empty cache", wall, cpu, load))
        warm = [timed(SYNTH, os.path.join(d, "a")) for _ in range(args.repeat)]
        rows.append(("synth, warm (median)", statistics.median(w for w, _, _ in warm),
                     statistics.median(c for _, c, _ in warm), os.getloadavg()[0]))
        imp = [timed(IMPORT, os.path.join(d, "a")) for _ in range(args.repeat)]
        rows.append(("import sciltl.runtime.mcts (median)", statistics.median(w for w, _, _ in imp),
                     statistics.median(c for _, c, _ in imp), os.getloadavg()[0]))
        floor = os.path.join(d, "trivial.py")
        with open(floor, "w", encoding="utf-8") as f:
            f.write(TRIVIAL)
        timed([floor], os.path.join(d, "c"))                 # fills its cache
        triv = [timed([floor], os.path.join(d, "c")) for _ in range(args.repeat)]
        rows.append(("one trivial cached njit call (median)",
                     statistics.median(w for w, _, _ in triv),
                     statistics.median(c for _, c, _ in triv), os.getloadavg()[0]))
        load = os.getloadavg()[0]
        wall, cpu, _ = timed(WARMUP, os.path.join(d, "b"))
        rows.append(("sciltlc warmup, empty cache", wall, cpu, load))
        load = os.getloadavg()[0]
        wall, cpu, _ = timed(SYNTH, os.path.join(d, "b"))
        rows.append(("synth after warmup", wall, cpu, load))
    print(f"{'':38s} {'wall s':>8s} {'CPU s':>8s} {'load':>6s}")
    for name, wall, cpu, load in rows:
        print(f"{name:38s} {wall:8.2f} {cpu:8.2f} {load:6.2f}")
    print(f"cold/warm wall: {rows[0][1] / rows[1][1]:.1f}x; the cold run said it was "
          f"compiling: {'yes' if said else 'NO'}")


if __name__ == "__main__":
    main()
