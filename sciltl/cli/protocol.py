"""The line protocol of ``sciltlc run``, for driving a robot (README "The run protocol").

Plain mode: each step, one line out on standard output, the action's name; then one line in on
standard input, the observation the robot made, as its name or its index (0-based, in the
model's order); blank lines are skipped. ``--json-lines``: each line out is a JSON object
(``"schema": "sciltl/run/1"``, docs/json.md), the
action (``{"step": t, "action": name, "action_index": a}``), then, after the observation is read,
what it did (``{"step": t, "observation": ..., "q": ..., "status": ..., "atoms": {...},
"propositions": {...}}``: the spec's atom values on the new belief, the DFA state and the run's
status); the last line is ``{"outcome": ..., "steps": n}``. The input stays one observation per
line, name or index.

Exit status: 0 accepted, 3 violated, 4 stopped at --horizon, 5 input ended before the run did,
6 stuck (no action available in the belief); 1 an input error (an unknown observation, one the
model says is impossible), 2 a usage error.
"""
from __future__ import annotations

import json
from typing import IO, Any

import numpy as np

from sciltl.core.labels import Labeling, atom_text
from sciltl.core.model import Model
from sciltl.errors import SciltlError
from sciltl.runtime.belief import SparseBelief
from sciltl.runtime.labeling_eval import (action_letter, atom_values, compile_labeling,
                                          letter_of, prop_truths)
from sciltl.runtime.product import ACCEPTED, STUCK, TIMEOUT, VIOLATED

SCHEMA = "sciltl/run/1"
EXIT_CODES = {ACCEPTED: 0, VIOLATED: 3, TIMEOUT: 4, STUCK: 6}
EXIT_INPUT_ENDED = 5
MAX_LINE = 1 << 16          # characters of one input line (an observation's name or index)
MAX_LISTED = 20             # observation names an error lists


def _short(text: str, n: int = 80) -> str:
    return text if len(text) <= n else text[:n] + f"... ({len(text):,} characters)"


class Protocol:
    """Writes actions and reads observations in one of the two modes (module docstring)."""

    def __init__(self, model: Model, labeling: Labeling, out: IO[str], inp: IO[str],
                 json_lines: bool = False) -> None:
        self.m, self.out, self.inp, self.json_lines = model, out, inp, json_lines
        self.cl = compile_labeling(labeling, model.n_states)
        self.labeling = labeling
        self.line_no = 0

    def _emit(self, doc: dict[str, Any]) -> None:
        print(json.dumps({"schema": SCHEMA, **doc}), file=self.out, flush=True)

    def action(self, step: int, a: int) -> None:
        """Announce the action of ``step``."""
        if self.json_lines:
            self._emit({"step": step, "action": self.m.actions[a], "action_index": int(a)})
        else:
            print(self.m.actions[a], file=self.out, flush=True)

    def read(self) -> int | None:
        """The next observation's index; None when the input has ended."""
        raw = self._line()
        while raw and not raw.strip():
            raw = self._line()
        if not raw:
            return None
        text = raw.strip()
        if text in self.m.observations:
            return self.m.observations.index(text)
        # An index is ASCII digits only ('²' and '٣' are digits to str.isdigit, not to int),
        # no longer than the largest index: 5,000 of them cannot be one.
        if (text.isascii() and text.isdigit() and len(text) <= len(str(self.m.n_obs))
                and int(text) < self.m.n_obs):
            return int(text)
        names = self.m.observations
        shown = ", ".join(names[:MAX_LISTED]) + (f", ... ({len(names)} in all)"
                                                 if len(names) > MAX_LISTED else "")
        raise SciltlError(f"<stdin>:{self.line_no}: unknown observation `{_short(text)}` (the "
                          f"model has: {shown}; or their indices 0..{self.m.n_obs - 1})")

    def _line(self) -> str:
        """One line of input, at most MAX_LINE characters, as text."""
        self.line_no += 1
        try:
            raw = self.inp.readline(MAX_LINE + 1)
        except UnicodeDecodeError as e:
            raise SciltlError(f"<stdin>:{self.line_no}: the input is not text in its encoding "
                              f"({e.encoding}: {e.reason})") from None
        if len(raw) > MAX_LINE and not raw.endswith("\n"):
            raise SciltlError(f"<stdin>:{self.line_no}: a line longer than {MAX_LINE:,} "
                              f"characters: an observation is a name or an index")
        return raw

    def observed(self, step: int, a: int, o: int, belief: SparseBelief, q: int, status: str
                 ) -> None:
        """In JSON-lines mode, report the step's observation, the belief's atom values (each
        atom as ``p·b op c``), the letter's propositions, the DFA state and the status."""
        if not self.json_lines:
            return
        vals = np.asarray(atom_values(self.cl, belief)).tolist()
        m = letter_of(prop_truths(self.cl, belief)) | action_letter(self.cl, a)
        atoms = {atom_text(at, self.m): float(v) for at, v in zip(self.labeling.atoms, vals)}
        props = {name: bool(m >> i & 1) for i, name in enumerate(self.labeling.prop_names)}
        self._emit({"step": step, "observation": self.m.observations[o], "q": int(q),
                    "status": str(status), "atoms": atoms, "propositions": props})

    def finish(self, outcome: str, steps: int) -> None:
        """The last line of JSON-lines mode."""
        if self.json_lines:
            self._emit({"outcome": str(outcome), "steps": steps})
