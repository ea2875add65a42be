"""``sciltlc warmup``: have the search kernels compiled before the first decision needs them.

The package build compiles them ahead of time (``sciltl.runtime.mcts.aot``); then there is
nothing to do. When it did not (a pure-Python install) or the module is stale (``kernels.py``
edited since), ``warmup`` builds it, into the package folder or, when that is read-only, into
``$XDG_CACHE_HOME/sciltl/aot``; with ``--jit``, or when no folder can take it, it compiles
numba's JIT kernels into numba's cache instead (the old way, and what ``SCILTL_KERNELS=jit``
runs). ``scripts/setup.sh`` runs it after installing, and a Dask worker warms the same at its
start (``sciltl.experiments.distributed.WarmupPlugin``). ``announce_compile`` is the one line
``synth`` and ``run`` print before they would compile.
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import time

from sciltl.cli.common import add_subcommand


def announce_compile(prog: str) -> None:
    """Say once on standard error that the kernels are about to compile, when no
    ahead-of-time module runs them and numba's cache does not hold them (a cheap look at two
    index files)."""
    from sciltl.runtime.mcts.cache import COMPILE_SECONDS, kernels_cached

    if not kernels_cached():
        from sciltl.runtime.mcts import aot

        why = aot.chosen()[1]
        print(f"{prog}: compiling the search kernels, once: ~{COMPILE_SECONDS} s "
              f"(no ahead-of-time module: {why}; `sciltlc warmup` builds one)",
              file=sys.stderr, flush=True)


def _writable_dir(candidates: list[str]) -> str | None:
    from sciltl.runtime.mcts.cache import _writable

    for path in candidates:
        folder = os.path.dirname(path)
        if _writable(folder):
            return folder
    return None


def _cause(stderr: str) -> str:
    """The line of a failed build's standard error that says what failed: the exception's
    (numba's toolchain errors end with advice of their own, not the cause)."""
    lines = [x.strip() for x in stderr.strip().splitlines() if x.strip()]
    for line in reversed(lines):
        if re.match(r"^[A-Za-z_.]*(Error|Exception)\b", line):
            return line
    return lines[-1] if lines else "no output"


def _build_aot(quiet: bool) -> bool:
    """Build the ahead-of-time module in a fresh process (this one imported the JIT kernels);
    False when no folder can take it or the build fails."""
    from sciltl.runtime.mcts import aot

    folder = _writable_dir(aot.candidates())
    if folder is None:
        if not quiet:
            print("sciltlc warmup: no folder can take an ahead-of-time module (the package "
                  f"folder and {aot.user_dir()} are read-only); compiling numba's JIT kernels "
                  "instead", file=sys.stderr, flush=True)
        return False
    if not quiet:
        print(f"sciltlc warmup: compiling the search kernels ahead of time into {folder}, "
              "once: ~100 s", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    script = os.path.join(aot.HERE, "aot_build.py")
    res = subprocess.run([sys.executable, script, "--out", folder], capture_output=True,
                         text=True)
    if res.returncode != 0:
        if not quiet:
            print(f"sciltlc warmup: the ahead-of-time build failed ({_cause(res.stderr)}); "
                  "compiling numba's JIT kernels instead", file=sys.stderr, flush=True)
        return False
    # Asked in a fresh process: this one loaded the stale module, and an extension module
    # once loaded stays what it was under its name.
    probe = "from sciltl.runtime.mcts import aot; m, why = aot.find(); print(m is not None, why)"
    check = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    if not check.stdout.startswith("True"):
        if not quiet:
            print(f"sciltlc warmup: the module built does not load: {check.stdout.strip()} "
                  f"{check.stderr.strip()[-300:]}", file=sys.stderr)
        return False
    if not quiet:
        print(f"sciltlc warmup: search kernels compiled ahead of time in "
              f"{time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return True


def cmd_warmup(args: argparse.Namespace) -> int:
    """Make sure the kernels the commands run are compiled; say which, where and how long."""
    from sciltl.runtime import mcts
    from sciltl.runtime.mcts.cache import ALL_KERNELS, COMPILE_SECONDS, configure_cache, \
        kernels_cached, warm_kernels

    if mcts.AOT is not None and not args.jit:
        took = warm_kernels()
        if not args.quiet:
            print(f"sciltlc warmup: the search kernels are compiled ahead of time "
                  f"({mcts.AOT_WHERE}); nothing to compile ({took:.1f} s)", file=sys.stderr)
        return 0
    if not args.jit and os.environ.get("SCILTL_KERNELS", "auto") != "jit":
        if not args.quiet:
            print(f"sciltlc warmup: no ahead-of-time kernels: {mcts.AOT_WHERE}",
                  file=sys.stderr, flush=True)
        if _build_aot(args.quiet):
            return 0
    if mcts.AOT is not None:
        # --jit in a process that runs the ahead-of-time module: numba's kernels compile in a
        # process of their own, told to use the JIT.
        env = dict(os.environ, SCILTL_KERNELS="jit")
        cmd = [sys.executable, "-m", "sciltl.cli", "warmup", "--jit"]
        if args.quiet:
            cmd.append("--quiet")
        return subprocess.run(cmd, env=env).returncode
    where = configure_cache()
    cached = kernels_cached(ALL_KERNELS)
    if not cached and not args.quiet:
        print(f"sciltlc warmup: compiling the search kernels, once: ~{COMPILE_SECONDS} s",
              file=sys.stderr, flush=True)
    took = warm_kernels()
    if not args.quiet:
        state = "already cached" if cached else "compiled"
        print(f"sciltlc warmup: numba's search kernels {state} in {where} ({took:.1f} s)",
              file=sys.stderr)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``warmup``."""
    p = add_subcommand(sub, "warmup", help="have the search kernels compiled now",
                       description="Make sure the search kernels are compiled before a "
                                   "command needs them: the ahead-of-time module the package "
                                   "build makes (built now when missing or stale: into the "
                                   "package folder, else $XDG_CACHE_HOME/sciltl/aot), or with "
                                   "--jit numba's JIT kernels in its on-disk cache "
                                   "(NUMBA_CACHE_DIR; else next to the package, or "
                                   "$XDG_CACHE_HOME/sciltl/numba when the package folder is "
                                   "read-only).")
    p.add_argument("--jit", action="store_true",
                   help="compile numba's JIT kernels into numba's cache (what "
                        "SCILTL_KERNELS=jit and a stale module run)")
    p.add_argument("--quiet", action="store_true", help="print nothing")
    p.set_defaults(func=cmd_warmup)
