"""Benchmark of the DFA backends, measured side by side in one run.

1. The paper objective ``F located & F landed & (!landed U located)`` end to end through both
   backends (warm, many repetitions, median), against ltlf2dfa's own ``to_dfa()`` on the flat
   formula where ``located`` is the 256-way disjunction ``b0 | ... | b255`` (257 propositions,
   no abstraction), run in a subprocess under a cap.
2. The ``lydiasyft_counter`` and ``lydiasyft_random_lydia`` suites: total time of each backend
   (formulas both finish within the per-formula cap) and the ratio.
3. ``--wide LO-HI``: every suite formula with LO to HI propositions (the random LydiaSyft ones of
   15-19 are where a plain progression explodes), one row each: both backends' seconds under
   the cap, side by side, and their ratio.

Usage: python bench/bench_dfa.py [--cap 60] [--suite-cap 2] [--reps 50] [--skip-flat]
       [--skip-suites] [--wide 15-19 [--wide-cap 30]]. Needs MONA for the MONA columns and
       $SCILTL_MATERIAL for the suites.
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import statistics
import subprocess
import sys
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from ltl_suites import SUITE_DIALECT, material_dir, parse, read_suite  # noqa: E402

from sciltl.compiler.automata import build_dfa, build_symbolic, mona  # noqa: E402
from sciltl.compiler.frontend import compile_file  # noqa: E402
from sciltl.errors import SciltlError  # noqa: E402
from sciltl.compiler.passes.nnf import to_nnf  # noqa: E402
from sciltl.core.ltl import And, Eventually, Not, Prop, Until, disj, props  # noqa: E402

PAPER_SPEC = "F located & F landed & (!landed U located)"


def paper_formula():
    """The paper objective, ``PAPER_SPEC``, with ``located`` as one abstracted proposition."""
    loc, lan = Prop("located"), Prop("landed")
    return And(And(Eventually(loc), Eventually(lan)), Until(Not(lan), loc))


def median_ms(fn, reps: int) -> float:
    """Median milliseconds of ``fn()`` over ``reps`` calls, after one warm-up call."""
    fn()  # warm: imports, parser tables, first-call caches
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts) * 1e3


def flat_ltlf2dfa(cap: float) -> tuple[str, float | None]:
    """ltlf2dfa's ``to_dfa()`` on the unabstracted paper formula, in a subprocess."""
    located = " | ".join(f"b{i}" for i in range(256))
    text = f"F({located}) & F(landed) & (!(landed) U ({located}))"
    code = textwrap.dedent(f"""
        import time
        from ltlf2dfa.parser.ltlf import LTLfParser
        f = LTLfParser()({text!r})
        t = time.perf_counter()
        dot = f.to_dfa()
        print("SECONDS", time.perf_counter() - t)
        print("OK" if isinstance(dot, str) and "digraph" in dot else "BAD")
    """)
    t = time.perf_counter()
    try:
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             timeout=cap)
    except subprocess.TimeoutExpired:
        return f"> {cap:g} s (cut)", None
    wall = time.perf_counter() - t
    if res.returncode != 0 or "OK" not in res.stdout:
        tail = (res.stderr.strip().splitlines() or ["?"])[-1]
        return f"failed after {wall:.1f} s ({tail[:60]})", None
    secs = float(res.stdout.split("SECONDS")[1].split()[0])
    return f"{secs:.2f} s", secs


def flat_ours(cap: float) -> list[str]:
    """Our backends on the flat formula: symbolic only (2**257 letters have no table)."""
    located = disj(*[Prop(f"b{i}") for i in range(256)])
    lan = Prop("landed")
    f = And(And(Eventually(located), Eventually(lan)), Until(Not(lan), located))
    out = []
    for b in ("native", "mona"):
        if b == "mona" and not mona.mona_path():
            continue
        t = time.perf_counter()
        try:
            s = build_symbolic(f, b, cap)
            out.append(f"{b} symbolic (unminimized, {s.n_states} states): "
                       f"{time.perf_counter() - t:.3f} s")
        except SciltlError as e:
            out.append(f"{b}: {e}")
    return out


def _timed_build(conn, f, backend: str, cap: float) -> None:
    t0 = time.perf_counter()
    try:
        build_dfa(f, backend, cap)
        conn.send(time.perf_counter() - t0)
    except SciltlError:
        conn.send(None)


def capped_build(f, backend: str, cap: float) -> float | None:
    """Seconds to build the DFA in a forked process, or None when over ``cap`` (killed)."""
    ctx = mp.get_context("fork")
    recv, send = ctx.Pipe(duplex=False)
    p = ctx.Process(target=_timed_build, args=(send, f, backend, cap))
    p.start()
    send.close()
    out = recv.recv() if recv.poll(cap) else None
    if p.is_alive():
        p.kill()
    p.join()
    return out


def suite_totals(suite: str, cap: float) -> None:
    """Print both backends' total time on one suite, formulas each finishes within ``cap``."""
    mat = material_dir()
    if mat is None:
        print(f"  {suite}: SCILTL_MATERIAL not set, skipped")
        return
    tot = {"native": 0.0, "mona": 0.0}
    both = 0
    out_of_cap = {"native": 0, "mona": 0}
    entries = read_suite(mat / f"{suite}.txt")
    for e in entries:
        f = parse(e.text, SUITE_DIALECT[suite])
        t = {}
        for b in ("native", "mona"):
            # A hard cap: the backends' own timeouts do not cover minimization.
            secs = capped_build(f, b, cap)
            if secs is None:
                out_of_cap[b] += 1
            else:
                t[b] = secs
        if len(t) == 2:
            both += 1
            for b in t:
                tot[b] += t[b]
    ratio = tot["mona"] / tot["native"] if tot["native"] else float("nan")
    print(f"  {suite}: {both}/{len(entries)} formulas finished by both within {cap:g} s; "
          f"native {tot['native']:.2f} s, MONA {tot['mona']:.2f} s, MONA/native = {ratio:.2f}; "
          f"over the cap or failed: native {out_of_cap['native']}, MONA {out_of_cap['mona']}",
          flush=True)


def wide_rows(lo: int, hi: int, cap: float) -> None:
    """One row per suite formula with ``lo..hi`` propositions: seconds per backend, ratio."""
    mat = material_dir()
    if mat is None:
        print("  SCILTL_MATERIAL not set, skipped")
        return
    print(f"  {'formula':<28} {'P':>3} {'native s':>9} {'MONA s':>9} {'native/MONA':>11}")
    done = {"native": 0, "mona": 0}
    ratios = []
    n = 0
    for suite in ("lydiasyft_counter", "lydiasyft_random_lydia"):
        for e in read_suite(mat / f"{suite}.txt"):
            f = parse(e.text, SUITE_DIALECT[suite])
            k = len(props(f))
            if not lo <= k <= hi:
                continue
            n += 1
            # Same NNF as the pipeline feeds the backends (SEMANTICS §6).
            g = to_nnf(f)
            t = {b: capped_build(g, b, cap) for b in ("native", "mona")}
            cells = []
            for b in ("native", "mona"):
                if t[b] is None:
                    cells.append(f"{'> cap':>9}")
                else:
                    done[b] += 1
                    cells.append(f"{t[b]:>9.2f}")
            tn, tm = t["native"], t["mona"]
            ratio = f"{tn / tm:>11.2f}" if tn is not None and tm is not None else f"{'-':>11}"
            if tn is not None and tm is not None:
                ratios.append(tn / tm)
            print(f"  {suite[10:]}#{e.number:<17} {k:>3} {cells[0]} {cells[1]} {ratio}",
                  flush=True)
    med = statistics.median(ratios) if ratios else float("nan")
    print(f"  {n} formulas; within {cap:g} s: native {done['native']}, MONA {done['mona']}; "
          f"both {len(ratios)}, native/MONA median {med:.2f}, max "
          f"{max(ratios) if ratios else float('nan'):.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cap", type=float, default=60.0, help="cap for ltlf2dfa on the flat formula")
    ap.add_argument("--suite-cap", type=float, default=2.0,
                    help="hard cap per formula and backend (the process is killed)")
    ap.add_argument("--reps", type=int, default=50)
    ap.add_argument("--skip-flat", action="store_true")
    ap.add_argument("--skip-suites", action="store_true")
    ap.add_argument("--wide", metavar="LO-HI", help="only the per-formula table of the suite "
                    "formulas with LO..HI propositions (e.g. 15-19)")
    ap.add_argument("--wide-cap", type=float, default=30.0,
                    help="hard cap per formula and backend for --wide")
    args = ap.parse_args()
    if args.wide:
        try:
            lo, hi = (int(x) for x in args.wide.split("-"))
        except ValueError:
            ap.error(f"--wide wants LO-HI, got {args.wide!r}")
        print(f"suite formulas with {lo}-{hi} propositions, cap {args.wide_cap:g} s per backend:")
        wide_rows(lo, hi, args.wide_cap)
        return

    have_mona = mona.mona_path() is not None
    f = paper_formula()
    spec = ROOT / "examples" / "drone.sciltl"
    print(f"paper objective: {PAPER_SPEC}")
    native_ms = median_ms(lambda: build_dfa(f, "native"), args.reps)
    print(f"  DFA from the abstracted formula, native: {native_ms:.2f} ms "
          f"(median of {args.reps}, warm)")
    mona_ms = float("nan")
    if have_mona:
        mona_ms = median_ms(lambda: build_dfa(f, "mona"), args.reps)
        print(f"  DFA from the abstracted formula, MONA:   {mona_ms:.2f} ms   "
              f"MONA/native = {mona_ms / native_ms:.1f}")
    else:
        print("  MONA backend: mona not on PATH, skipped")
    if not spec.exists():
        print(f"  ({spec} not found: no end-to-end timing from the spec)")
    else:
        for b in ("native", "mona") if have_mona else ("native",):
            ms = median_ms(lambda: compile_file(spec, backend=b), max(5, args.reps // 5))
            print(f"  end to end, {spec.name} (parse, check, NNF, abstraction, DFA), {b}: "
                  f"{ms:.2f} ms")
    if not args.skip_flat:
        print(f"flat formula (257 propositions), ltlf2dfa to_dfa() in a subprocess, "
              f"cap {args.cap:g} s:")
        text, secs = flat_ltlf2dfa(args.cap)
        print(f"  ltlf2dfa to_dfa(): {text}")
        ref = secs if secs is not None else args.cap
        sign = "" if secs is not None else ">"
        print(f"  ratio flat ltlf2dfa / abstracted native: {sign}{ref * 1e3 / native_ms:.0f}x")
        if have_mona:
            print(f"  ratio flat ltlf2dfa / abstracted MONA backend: "
                  f"{sign}{ref * 1e3 / mona_ms:.0f}x")
        for line in flat_ours(args.cap):
            print("  ours, flat,", line)
    if not args.skip_suites and have_mona:
        print(f"suites (per-formula cap {args.suite_cap:g} s per backend):")
        for suite in ("lydiasyft_counter", "lydiasyft_random_lydia"):
            suite_totals(suite, args.suite_cap)
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} CPUs")


if __name__ == "__main__":
    main()
