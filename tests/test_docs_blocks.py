"""Every code block of docs/*.md runs (issue 14: "every code block in the README and docs runs in
the tests"). README.md has tests/test_readme.py; the pages in ``OWN_TEST`` have a test of their
own. For the other pages, by the block's language:

- ``sh``: each line (``\\`` continuations joined, ``#`` comments dropped) is a ``sciltlc`` line,
  a ``python bench/...`` line or one of ``SKIP_BY_NAME``. A ``sciltlc`` line parses, names only
  input files of the repository, and runs for real through ``sciltl.cli.main`` in a scratch folder
  that links ``examples/`` (a ``|`` pipe's later commands are not run), exits 0 and writes what it
  names (the lines of a block one after the other, in one folder, so ``--resume`` finds what
  ``--out`` wrote); ``synth`` lines are shrunk to ``SHRINK``'s sizes, and the lines of
  ``PARSE_ONLY`` only parse, each for its reason. A ``python bench/X.py ...`` line: the
  script's own argument parser accepts the line (the script is run up to its ``parse_args`` and
  stopped there: the experiments take minutes).
- ``python``: executed in that scratch folder, after the page's shell lines (a block may read
  what they wrote; ``SETUP`` gives a page's block the files it reads).
- ``yaml``: parses; a whole model file (``variables`` and ``actions``) loads as a model, a sweep
  plan (``axes``) as a plan.
- untagged blocks are output or diagrams, not code: a command line in one fails the test.
"""
from __future__ import annotations

import argparse
import re
import runpy
import shlex
import sys
from pathlib import Path

import pytest
import yaml

from test_readme import _blocks, _inputs, _outputs, _run

ROOT = Path(__file__).resolve().parents[1]
OWN_TEST = {"index.md": "test_docs.py", "formats.md": "test_formats_docs.py"}
PAGES = sorted(p for p in (ROOT / "docs").glob("*.md") if p.name not in OWN_TEST)
SKIP_BY_NAME = {"pip install": "the installer"}
# (pattern, reason): sciltlc lines of the docs that only parse in the default test run.
PARSE_ONLY = [
    (r"--scheduler tcp://", "needs a running Dask scheduler on the network"),
    (r"--scheduler local:", "a local Dask cluster (seconds to start; tests/test_distributed.py "
                            "runs one)"),
    (r"solve examples/drone\.sciltl --horizon 6\b", "the drone's exact solve at horizon 6 takes "
                                                     "minutes (docs/solver.md's numbers)"),
    (r"--model path/to/RockSample_", "SARSOP's POMDPX is third-party material, not in the "
                                     "repository (tests/test_rocksample.py runs the example on "
                                     "it when SCILTL_MATERIAL is set)"),
]
# Files a page's Python block reads that no shell line of that page writes.
SETUP = {"json.md": ["sciltlc synth examples/tiger.sciltl --runs 2 --sims 50 --seed 0 "
                     "--json run.json"]}


def _lines(body: str) -> list[str]:
    out, pending = [], ""
    for raw in body.splitlines():
        if raw.rstrip().endswith("\\"):
            pending += raw.rstrip()[:-1] + " "
            continue
        words = shlex.split(pending + raw, comments=True)
        pending = ""
        if words:
            out.append(" ".join(shlex.quote(w) if w != "|" and " " in w else w for w in words))
    return out


def _page_blocks(page: Path) -> list[tuple[str, str, int]]:
    return _blocks(page.read_text(encoding="utf-8"))


CASES = [(p, lang, body, n) for p in PAGES for lang, body, n in _page_blocks(p)
         if lang in ("sh", "python", "yaml")]


def test_every_block_has_a_rule():
    for page in PAGES:
        for lang, body, n in _page_blocks(page):
            assert lang in ("", "sh", "python", "yaml"), f"{page.name}:{n}: ```{lang} has no rule"
            if not lang:       # output: a command in it would escape this test
                cmds = [ln for ln in body.splitlines()
                        if re.match(r"(sciltlc|python) (?!\S+: )", ln)]   # not "sciltlc synth: ..."
                assert not cmds, f"{page.name}:{n}: commands in an untagged block: {cmds}"
    for name, test in OWN_TEST.items():
        assert (ROOT / "docs" / name).exists() and (ROOT / "tests" / test).exists()
    shown = [ln for p, lang, b, _ in CASES if lang == "sh" for ln in _lines(b)]
    for pattern, _ in PARSE_ONLY:
        assert any(re.search(pattern, ln) for ln in shown), f"PARSE_ONLY {pattern!r} is stale"


@pytest.fixture
def scratch(tmp_path, monkeypatch):
    (tmp_path / "examples").symlink_to(ROOT / "examples", target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    return tmp_path


class _Parsed(Exception):
    """Raised right after a bench script's parser accepted the line: nothing more runs."""


def _bench_line(words: list[str], monkeypatch) -> None:
    script = ROOT / words[1]
    assert script.is_file(), f"{words[1]} is not in the repository"
    real = argparse.ArgumentParser.parse_args

    def parse_then_stop(self, args=None, namespace=None):
        real(self, args, namespace)
        raise _Parsed()

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", parse_then_stop)
    monkeypatch.setattr(sys, "argv", [str(script), *words[2:]])
    with pytest.raises(_Parsed):
        runpy.run_path(str(script), run_name="__main__")


SHRINK = {"--runs": 1, "--sims": 200, "--horizon": 30}


def _shrink(argv: list[str]) -> list[str]:
    """The line at most ``SHRINK``'s sizes, every option it names kept."""
    out = list(argv)
    for opt, most in SHRINK.items():
        if opt in out:
            i = out.index(opt) + 1
            out[i] = str(min(int(out[i]), most))
        elif opt == "--sims":
            out += [opt, str(most)]
    return out


def _sciltlc_line(line: str, monkeypatch, capsys, scratch: Path) -> None:
    from sciltl.cli import build_parser

    argv = shlex.split(line)[1:]
    args = build_parser().parse_args(argv)
    parse_only = any(re.search(p, line) for p, _ in PARSE_ONLY)
    for f in _inputs(args):
        if parse_only and str(f).startswith("path/to/"):
            continue        # a third-party file the reader brings (PARSE_ONLY says which)
        assert (ROOT / f).is_file() or (scratch / f).is_file(), \
            f"{line}: names {f}, which is neither in the repository nor written by a line above"
    if parse_only:
        return
    if args.command in ("synth", "run"):
        argv = _shrink(argv)
        args = build_parser().parse_args(argv)
    _run(argv, monkeypatch, capsys)
    for f in _outputs(args):
        assert (scratch / f).exists(), f"{line}: {f} was not written"


def _shell_block(body: str, monkeypatch, capsys, scratch: Path) -> None:
    for line in _lines(body):
        if line.startswith(tuple(SKIP_BY_NAME)):
            continue
        first = line.split(" | ")[0]
        words = shlex.split(first)
        if words[0] == "sciltlc":
            _sciltlc_line(first, monkeypatch, capsys, scratch)
        elif words[0] == "python" and len(words) > 1 and words[1].startswith("bench/"):
            with monkeypatch.context() as m:
                _bench_line(words, m)
        else:
            pytest.fail(f"a shell line with no rule in this test: {line!r}")


@pytest.mark.parametrize("page,lang,body,line", CASES,
                         ids=[f"{p.name}:{n}" for p, _, _, n in CASES])
def test_block_runs(page, lang, body, line, scratch, monkeypatch, capsys):
    if lang == "sh":
        _shell_block(body, monkeypatch, capsys, scratch)
    elif lang == "python":
        for setup in SETUP.get(page.name, []):
            _sciltlc_line(setup, monkeypatch, capsys, scratch)
        for _, other, b, n in CASES:
            if _ is page and other == "sh" and n < line:
                _shell_block(b, monkeypatch, capsys, scratch)
        exec(compile(body, f"{page.name}:{line}", "exec"), {"__name__": "__docs__"})
    else:
        doc = yaml.safe_load(body)
        if isinstance(doc, dict) and {"variables", "actions"} <= doc.keys():
            from sciltl.formats import load_model

            (scratch / "model.yaml").write_text(body, encoding="utf-8")
            assert load_model(scratch / "model.yaml").n_states > 0
        elif isinstance(doc, dict) and "axes" in doc:
            from sciltl.experiments.sweep import load_plan

            (scratch / "plan.yaml").write_text(body, encoding="utf-8")
            (scratch / doc["file"]).symlink_to(ROOT / "examples" / doc["file"])
            plan = load_plan(scratch / "plan.yaml")
            assert plan.file.is_file()
        else:
            assert doc is not None, f"{page.name}:{line}: an empty yaml block"
