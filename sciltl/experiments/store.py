"""A run's folder (``sciltlc synth --out DIR`` / ``--resume DIR``): nothing finished is lost.

    DIR/settings.json    the settings that decide the results (written once, atomically)
    DIR/episodes.jsonl   one JSON object per finished episode, appended and flushed as each
                         finishes; each holds its ``index`` and the whole ``EpisodeResult``
    DIR/summary.json     the summary, written atomically (temporary file, then rename) at the
                         end, or on interruption with ``"complete": false``

Reading tolerates what a crash leaves: a torn (unterminated or unparsable) line is dropped, so
its episode is run again, and an index seen twice counts once (a worker that died after
writing, or Dask rerunning a task). Floats are written with ``repr`` (what ``json`` does), so
they read back bit for bit and a resumed run ends with the same summary as an uninterrupted one.
Outcomes are read through ``product.outcome_of``, so a folder written before the vocabulary was
one (``"outcome": "success"``) resumes as ``accepted``.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import fields
from pathlib import Path
from typing import Any, IO

from sciltl.errors import SciltlError
from sciltl.experiments.episodes import EpisodeResult
from sciltl.runtime.product import outcome_of

SETTINGS = "settings.json"
EPISODES = "episodes.jsonl"
SUMMARY = "summary.json"
FORMAT = 1          # bumped when the files' layout changes; part of the settings

_FIELDS = {f.name for f in fields(EpisodeResult)}


def _clean(x: Any) -> Any:
    """JSON has no NaN or infinity: write them as null."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    return x


def write_json_atomic(path: str | os.PathLike, doc: Any) -> None:
    """Write ``doc`` to ``path`` so that a reader sees the old file or the new one, never half."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(_clean(doc), fh, indent=1)
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as e:
        raise SciltlError(f"cannot write {path}: {e.strerror}") from None


def _episode_from(d: dict) -> EpisodeResult[int]:
    if not isinstance(d, dict) or not isinstance(d.get("index"), int) \
            or not isinstance(d.get("outcome"), str) or not _FIELDS <= d.keys():
        raise ValueError("not an episode record")
    return EpisodeResult(**{k: d[k] for k in _FIELDS if k != "outcome"},
                         outcome=outcome_of(d["outcome"]))


def read_episodes(path: str | os.PathLike) -> tuple[dict[int, EpisodeResult[int]], int, int]:
    """The episodes of a JSON-lines file by index, the byte length of its good prefix (up to
    the first bad line) and the number of bad lines (torn or corrupt: to be run again)."""
    out: dict[int, EpisodeResult[int]] = {}
    bad, good_end, pos = 0, 0, 0
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        return out, 0, 0
    for raw in data.splitlines(keepends=True):
        pos += len(raw)
        if not raw.endswith(b"\n"):          # the write was torn: the line never finished
            bad += 1
            continue
        try:
            r = _episode_from(json.loads(raw))
        except (ValueError, TypeError, UnicodeDecodeError):
            bad += 1
            continue
        out.setdefault(r.index, r)           # a rerun gives the same record: keep the first
        if bad == 0:
            good_end = pos
    return out, good_end, bad


class RunStore:
    """The folder of one run: its settings, its finished episodes, its summary."""

    def __init__(self, folder: str | os.PathLike) -> None:
        self.dir = Path(folder)
        self._fh: IO[str] | None = None

    @property
    def settings_path(self) -> Path:
        return self.dir / SETTINGS

    @property
    def episodes_path(self) -> Path:
        return self.dir / EPISODES

    @property
    def summary_path(self) -> Path:
        return self.dir / SUMMARY

    # -- starting ---------------------------------------------------------------------------
    def create(self, settings: dict) -> None:
        """A new run: the folder must not already hold one (that is what ``--resume`` is for)."""
        if self.settings_path.exists() or self.episodes_path.exists():
            raise SciltlError(f"{self.dir} already holds a run; continue it with --resume "
                              f"{self.dir}, or choose another folder")
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise SciltlError(f"cannot create {self.dir}: {e.strerror}") from None
        write_json_atomic(self.settings_path, dict(settings, format=FORMAT))

    def resume(self, settings: dict) -> dict[int, EpisodeResult[int]]:
        """Check that ``settings`` are the run's own; return its finished episodes. Bad lines
        are removed from the file (rewritten atomically) so that appends start cleanly."""
        if not self.settings_path.exists():
            raise SciltlError(f"{self.dir}: nothing to resume (no {SETTINGS}); start the run "
                              f"with --out {self.dir}")
        try:
            stored = json.loads(self.settings_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as e:
            raise SciltlError(f"{self.settings_path}: unreadable ({e})") from None
        want = json.loads(json.dumps(_clean(dict(settings, format=FORMAT))))
        if not isinstance(stored, dict):
            raise SciltlError(f"{self.settings_path}: not a settings object")
        diff = sorted(k for k in stored.keys() | want.keys() if stored.get(k) != want.get(k))
        if diff:
            shown = "; ".join(f"{k}: run has {stored.get(k)!r}, now {want.get(k)!r}"
                              for k in diff[:6])
            raise SciltlError(f"cannot resume {self.dir} with different settings ({shown}); "
                              "give the run's own settings, or start a new folder with --out")
        done, good_end, bad = read_episodes(self.episodes_path)
        if bad:
            # Keep the good records only, so the next append does not extend a torn line.
            lines = [json.dumps(_clean(done[i].as_dict())) + "\n" for i in sorted(done)]
            tmp = self.episodes_path.with_name(f".{EPISODES}.tmp{os.getpid()}")
            with open(tmp, "w", encoding="utf-8") as fh:
                fh.writelines(lines)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, self.episodes_path)
        self.dropped = bad
        runs = stored.get("runs")
        return {i: r for i, r in done.items() if not isinstance(runs, int) or 0 <= i < runs}

    # -- recording --------------------------------------------------------------------------
    def append(self, result: EpisodeResult[int]) -> None:
        """One finished episode: one line, flushed to the OS at once (a kill keeps it)."""
        if self._fh is None:
            try:
                self._fh = open(self.episodes_path, "a", encoding="utf-8")
            except OSError as e:
                raise SciltlError(f"cannot write {self.episodes_path}: {e.strerror}") from None
        self._fh.write(json.dumps(_clean(result.as_dict())) + "\n")
        self._fh.flush()

    def write_summary(self, summary: dict) -> None:
        write_json_atomic(self.summary_path, summary)

    def close(self) -> None:
        if self._fh is not None:
            try:
                os.fsync(self._fh.fileno())
            except OSError:
                pass
            self._fh.close()
            self._fh = None
