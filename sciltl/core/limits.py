"""The sizes every loader and model builder checks before it allocates anything.

One place for the limits, so the ``.POMDP`` reader, the YAML reader and the inline-model builder
refuse the same sizes with the same words (docs/reliability.md lists them). Each limit is chosen
so that the largest model it admits still loads within seconds (a few on a loaded 2-core machine;
the fuzzer's long mode found 10 s at 16 million entries) and a few hundred MiB: the dense
observation array is ``A·S·Z`` float64s, so ``MAX_TABLE_ENTRIES`` of them is 32 MiB, and the
checks that run once per action and state see at most that many rows.
"""
from __future__ import annotations

MAX_STATES = 1 << 22            # 4,194,304 states
MAX_ACTIONS = 1 << 12           # 4,096 actions (some checks loop over actions in Python)
MAX_OBSERVATIONS = 1 << 16      # 65,536 observations
MAX_TABLE_ENTRIES = 1 << 22     # 4,194,304 entries in O (A·S·Z)
MAX_COUNT_DIGITS = 18           # a count written with more digits cannot be below any limit


def size_problem(states: int, actions: int, observations: int) -> str | None:
    """Why a model of these sizes is refused, naming the limit; None when it fits.

    Checked before the arrays are made: ``O`` alone is ``actions·states·observations`` floats.
    """
    if states > MAX_STATES:
        return f"{states:,} states, more than the limit of {MAX_STATES:,} (MAX_STATES)"
    if actions > MAX_ACTIONS:
        return f"{actions:,} actions, more than the limit of {MAX_ACTIONS:,} (MAX_ACTIONS)"
    if observations > MAX_OBSERVATIONS:
        return (f"{observations:,} observations, more than the limit of {MAX_OBSERVATIONS:,} "
                f"(MAX_OBSERVATIONS)")
    cells = actions * states * observations
    if cells > MAX_TABLE_ENTRIES:
        return (f"an observation table of {actions:,} actions x {states:,} states x "
                f"{observations:,} observations = {cells:,} entries, more than the limit of "
                f"{MAX_TABLE_ENTRIES:,} (MAX_TABLE_ENTRIES)")
    return None


def entries_problem(entries: int, what: str = "the transition table") -> str | None:
    """Why ``entries`` stored entries of a table are refused; None when they fit."""
    if entries > MAX_TABLE_ENTRIES:
        return (f"{what} would hold {entries:,} entries, more than the limit of "
                f"{MAX_TABLE_ENTRIES:,} (MAX_TABLE_ENTRIES)")
    return None
