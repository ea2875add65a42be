"""Cold start: the first ``sciltlc synth`` in a new process, with the search kernels compiled
ahead of time (the install's) and with numba's JIT, side by side (issue 15's target: 5 s cold
in a fresh venv with an empty cache, 2 s warm, wall).

    .venv/bin/python bench/coldstart.py                # drone --runs 1 --sims 100
    .venv/bin/python bench/coldstart.py --fresh-venv   # + a wheel installed into a new venv
    .venv/bin/python bench/coldstart.py --jit          # + the JIT from an empty numba cache

Every run gets a fresh, empty ``NUMBA_CACHE_DIR``, except the warm JIT rows, which reuse the
folder their cold run (or ``sciltlc warmup --jit``) filled. ``--fresh-venv`` builds a wheel
of this checkout (the ahead-of-time build included, ~100 s), installs it into a new venv whose
dependencies come from this one's site-packages (a ``.pth`` line: offline) and whose home and
caches are empty folders, and runs the command there twice: the issue's measurement as it
reads. Besides wall time, the CPU seconds of the child process are reported (the machine is
shared: wall time on a loaded machine says little), with the load average before each row.
Floors: importing the package's search (``import sciltl.runtime.mcts``) both ways, and
numba's own floor for a process that runs JIT code at all: one trivial ``@njit(cache=True)``
function already in the cache, called (numba sets up its code generator and imports its
lowering registries on the first call, whatever the function).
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
from pathlib import Path

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)    # sciltl.testing.wheel: the checkout's, not an installed one

from sciltl.testing.wheel import build_wheel, venv_with  # noqa: E402

DRONE = os.path.join(ROOT, "examples", "drone.sciltl")
SYNTH = ["-m", "sciltl.cli", "synth", DRONE, "--runs", "1", "--sims", "100", "--quiet"]
IMPORT = ["-c", "import sciltl.runtime.mcts"]
WARMUP_JIT = ["-m", "sciltl.cli", "warmup", "--jit", "--quiet"]
TRIVIAL = "from numba import njit\n\n\n@njit(cache=True)\ndef f(x):\n    return x + 1\n\n\nf(1)\n"

Row = tuple[str, float, float, float]


def timed(args: list[str], cache: str, jit: bool = False, python: str = sys.executable,
          env: dict[str, str] | None = None, cwd: str = ROOT) -> tuple[float, float, str]:
    """Wall and CPU seconds (user + system) of ``python args`` with numba's cache at ``cache``
    (``jit``: SCILTL_KERNELS=jit), and its standard error."""
    env = dict(os.environ if env is None else env, NUMBA_CACHE_DIR=cache)
    env.pop("SCILTL_KERNELS", None)
    if jit:
        env["SCILTL_KERNELS"] = "jit"
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run([python, *args], env=env, capture_output=True, text=True, cwd=cwd)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed ({out.returncode}):\n{out.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, out.stderr


def median_row(name: str, runs: list[tuple[float, float, str]], load: float) -> Row:
    """A row of the medians of ``runs``."""
    return (name, statistics.median(w for w, _, _ in runs),
            statistics.median(c for _, c, _ in runs), load)


def fresh_venv(d: str) -> list[Row]:
    """The wheel of this checkout in a new venv with an empty home: its first synth and its
    second."""
    wheels = Path(d) / "wheels"
    wheels.mkdir()
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    whl = build_wheel(Path(ROOT), wheels,
                      {k: v for k, v in os.environ.items() if k != "SCILTL_NO_AOT"})
    rows: list[Row] = [("pip wheel (the ahead-of-time build)", time.perf_counter() - t0,
                        float("nan"), load)]
    py = str(venv_with(whl, Path(d) / "venv"))
    home = os.path.join(d, "home")
    os.makedirs(home)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env.update(HOME=home, XDG_CACHE_HOME=os.path.join(home, ".cache"))
    outside = os.path.join(d, "outside")
    os.makedirs(outside)
    for name in ("first synth in the fresh venv, empty caches", "second synth there"):
        load = os.getloadavg()[0]
        wall, cpu, _ = timed(SYNTH, os.path.join(d, "nc-venv"), python=py, env=env, cwd=outside)
        rows.append((name, wall, cpu, load))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3, help="warm runs (the median is shown)")
    ap.add_argument("--fresh-venv", action="store_true",
                    help="also install a wheel into a new venv and start there")
    ap.add_argument("--jit", action="store_true",
                    help="also the JIT from an empty numba cache (a minute or two)")
    args = ap.parse_args()
    rows: list[Row] = []
    with tempfile.TemporaryDirectory(prefix="sciltl-cold-") as d:
        n = iter(range(10**6))

        def empty() -> str:
            return os.path.join(d, f"nc{next(n)}")

        load = os.getloadavg()[0]
        wall, cpu, err = timed(SYNTH, empty())
        compiled = "compiling the search kernels" in err
        rows.append(("synth, ahead-of-time kernels, empty cache", wall, cpu, load))
        load = os.getloadavg()[0]
        rows.append(median_row("synth, ahead-of-time kernels (median)",
                               [timed(SYNTH, empty()) for _ in range(args.repeat)], load))
        load = os.getloadavg()[0]
        rows.append(median_row("import sciltl.runtime.mcts, ahead of time (median)",
                               [timed(IMPORT, empty()) for _ in range(args.repeat)], load))
        jit_cache = os.path.join(d, "jit")
        if args.jit:
            load = os.getloadavg()[0]
            wall, cpu, _ = timed(SYNTH, jit_cache, jit=True)
            rows.append(("synth, JIT, empty numba cache", wall, cpu, load))
        else:
            timed(WARMUP_JIT, jit_cache, jit=True)
        load = os.getloadavg()[0]
        rows.append(median_row("synth, JIT, warm cache (median)",
                               [timed(SYNTH, jit_cache, jit=True) for _ in range(args.repeat)],
                               load))
        load = os.getloadavg()[0]
        rows.append(median_row("import sciltl.runtime.mcts, JIT (median)",
                               [timed(IMPORT, jit_cache, jit=True) for _ in range(args.repeat)],
                               load))
        floor = os.path.join(d, "trivial.py")
        with open(floor, "w", encoding="utf-8") as f:
            f.write(TRIVIAL)
        timed([floor], os.path.join(d, "triv"))              # fills its cache
        load = os.getloadavg()[0]
        rows.append(median_row("one trivial cached njit call (median)",
                               [timed([floor], os.path.join(d, "triv"))
                                for _ in range(args.repeat)], load))
        if args.fresh_venv:
            rows += fresh_venv(d)
    print(f"{'':52s} {'wall s':>8s} {'CPU s':>8s} {'load':>6s}")
    for name, wall, cpu, load in rows:
        print(f"{name:52s} {wall:8.2f} {cpu:8.2f} {load:6.2f}")
    aot, jit = rows[1][1], next(r[1] for r in rows if r[0].startswith("synth, JIT, warm"))
    print(f"warm JIT / ahead-of-time wall: {jit / aot:.2f}x; the ahead-of-time run said it was "
          f"compiling: {'YES (no module?)' if compiled else 'no'}")


if __name__ == "__main__":
    main()
