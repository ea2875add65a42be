"""The sizes every loader and model builder checks before it allocates anything.

One place for the limits, so the ``.POMDP``, YAML, POMDPX and PRISM readers and the inline-model
builder refuse the same sizes with the same words (docs/reliability.md lists them, docs/scale.md
says what they cost). Models are stored by their non-zeros (``sciltl.core.model``), so the
limits are on states, (action, state) rows and stored entries, never on ``A·S·Z``. A model at
the limits is ``MAX_NONZEROS`` transitions and as many observation entries, 12 bytes each (an
int32 index and a float64), and ``MAX_ROWS`` rows with an 8-byte pointer in each table: about
1 GiB. ``MAX_STATES`` is bound by the peak of building: the inline builder holds about 220
bytes per state while it enumerates and evaluates them (0.9 GB at 4,194,304 states, 1.7 GB at
8,388,608), and every load must stay within the 2 GiB the reliability harness gives it.
"""
from __future__ import annotations

MAX_STATES = 1 << 22            # 4,194,304 states: docs/scale.md says why not more
MAX_ACTIONS = 1 << 12           # 4,096 actions (some checks loop over actions in Python)
MAX_OBSERVATIONS = 1 << 16      # 65,536 observations
MAX_NONZEROS = 1 << 25          # 33,554,432 stored entries of T, and as many of O
MAX_ROWS = 1 << 23              # 8,388,608 (action, state) rows of T (and of O)
MAX_TABLE_ENTRIES = 1 << 24     # 16,777,216 entries of one table a file spells out densely
#                                 (a POMDPX factor's CPT) or a reader expands (a wildcard)
MAX_COUNT_DIGITS = 18           # a count written with more digits cannot be below any limit


def size_problem(states: int, actions: int, observations: int) -> str | None:
    """Why a model of these sizes is refused, naming the limit; None when it fits.

    Checked before the arrays are made. Every (action, state) has a row of transitions (and
    one of observations), each a row pointer per table and at least one entry, so
    ``actions·states`` is checked against ``MAX_ROWS``."""
    if states > MAX_STATES:
        return f"{states:,} states, more than the limit of {MAX_STATES:,} (MAX_STATES)"
    if actions > MAX_ACTIONS:
        return f"{actions:,} actions, more than the limit of {MAX_ACTIONS:,} (MAX_ACTIONS)"
    if observations > MAX_OBSERVATIONS:
        return (f"{observations:,} observations, more than the limit of {MAX_OBSERVATIONS:,} "
                f"(MAX_OBSERVATIONS)")
    rows = actions * states
    if rows > MAX_ROWS:
        return (f"{actions:,} actions x {states:,} states = {rows:,} rows of transitions (and "
                f"as many of observations), more than the limit of {MAX_ROWS:,} (MAX_ROWS)")
    return None


def entries_problem(entries: int, what: str = "the transition table") -> str | None:
    """Why ``entries`` stored (non-zero) entries of a table are refused; None when they fit."""
    if entries > MAX_NONZEROS:
        return (f"{what} would hold {entries:,} non-zero entries, more than the limit of "
                f"{MAX_NONZEROS:,} (MAX_NONZEROS)")
    return None


def dense_problem(entries: int, what: str) -> str | None:
    """Why a table of ``entries`` entries spelled out (or expanded) densely is refused."""
    if entries > MAX_TABLE_ENTRIES:
        return (f"{what} has {entries:,} entries, more than the limit of "
                f"{MAX_TABLE_ENTRIES:,} (MAX_TABLE_ENTRIES)")
    return None
