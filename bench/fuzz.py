"""The fuzzer's long mode: ``python bench/fuzz.py [--inputs 10000] [--seed 1]``.

The same harness as tests/test_fuzz.py (``sciltl.testing.fuzz``: one worker under a 2 GiB
address-space limit, 10 s per input), over the examples, the bad-input corpus and, with
``SCILTL_MATERIAL`` set, the shared ``.POMDP`` files. Prints the tally (inputs, accepted, clean
errors, crashes, hangs, out of memory, slowest input, largest memory growth) and every finding
with the seed file and the mutations that reproduce it; exit status 1 when anything was found.
docs/reliability.md records the last result.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sciltl.testing import fuzz  # noqa: E402  (the checkout's sciltl, not an installed one)


def main(argv: list[str] | None = None) -> int:
    """Run the campaign and print what it found."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--inputs", type=int, default=10_000)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    folders = [ROOT / "examples", ROOT / "examples" / "models", ROOT / "tests" / "bad"]
    if os.environ.get("SCILTL_MATERIAL"):
        folders.append(Path(os.environ["SCILTL_MATERIAL"]) / "pomdp")
    else:
        print("SCILTL_MATERIAL is not set: the shared .POMDP files are not among the seeds")
    pool = fuzz.seeds(folders)
    t0 = time.monotonic()

    def progress(t: fuzz.Tally) -> None:
        if t.inputs % 1000 == 0:
            print(f"  {t.inputs} inputs, {len(t.findings)} findings, "
                  f"{time.monotonic() - t0:.0f} s", flush=True)

    tally = fuzz.campaign(pool, args.inputs, seed=args.seed, progress=progress)
    print(f"seeds: {len(pool)} files; seed {args.seed}; {time.monotonic() - t0:.0f} s")
    print(tally.summary())
    for f in tally.findings:
        print(f"{f.outcome}: {f.kind} from {f.seed} via {f.ops}: {f.error}")
        if f.trace:
            print("    " + f.trace.replace("\n", "\n    "))
    return 1 if tally.findings else 0


if __name__ == "__main__":
    sys.exit(main())
