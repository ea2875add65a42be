"""Every code block of docs/index.md runs: Python blocks are executed from the repository root,
and each ``sciltlc`` line of a shell block runs for real (through ``sciltl.cli.main``, in a
scratch folder that links ``examples/``), must exit 0 and write the files it names. The lines in
``SKIP`` are not sciltlc commands and are skipped by name, each for its reason."""
from __future__ import annotations

import io
import re
import shlex
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
INDEX = ROOT / "docs" / "index.md"

SKIP = {
    "bash scripts/setup.sh": "the installer (CI runs it before the tests)",
    ". .venv/bin/activate": "the shell's environment",
    "python scripts/api_docs.py": "built by tests/test_api_docs.py",
}


def _blocks(text: str) -> list[tuple[str, str]]:
    out, lang, body = [], None, []
    for line in text.splitlines():
        if lang is None:
            m = re.match(r"^```(\S*)\s*$", line)
            if m:
                lang, body = m.group(1), []
        elif line.startswith("```"):
            out.append((lang, "\n".join(body) + "\n"))
            lang = None
        else:
            body.append(line)
    assert lang is None, "a block of docs/index.md is never closed"
    return out


BLOCKS = _blocks(INDEX.read_text(encoding="utf-8"))
SHELL = [" ".join(shlex.split(ln, comments=True)) for lang, b in BLOCKS if lang == "sh"
         for ln in b.splitlines() if shlex.split(ln, comments=True)]
COMMANDS = [ln for ln in SHELL if not ln.startswith(tuple(SKIP))]


def test_every_block_has_a_rule():
    assert {lang for lang, _ in BLOCKS} <= {"sh", "python"}
    assert COMMANDS and all(ln.startswith("sciltlc ") for ln in COMMANDS), COMMANDS
    for name in SKIP:
        assert any(ln.startswith(name) for ln in SHELL), f"{name!r} is no longer shown"


@pytest.mark.parametrize("body", [b for lang, b in BLOCKS if lang == "python"])
def test_python_block_runs(body, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    exec(compile(body, str(INDEX), "exec"), {"__name__": "__docs__"})
    assert capsys.readouterr().out.strip(), "the example prints its results"


@pytest.mark.parametrize("line", COMMANDS, ids=[ln[8:60] for ln in COMMANDS])
def test_shell_line(line, tmp_path, monkeypatch, capsys):
    from sciltl.cli import build_parser, main

    (tmp_path / "examples").symlink_to(ROOT / "examples", target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    argv = shlex.split(line)[1:]
    args = build_parser().parse_args(argv)
    if argv[0] == "dfa" and (args.svg or args.png) and shutil.which("dot") is None:
        pytest.skip("Graphviz's dot is not installed")
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))
    rc = main(argv)
    out = capsys.readouterr()
    assert rc == 0, f"{line} exited {rc}:\n{out.err[-2000:]}"
    for f in (getattr(args, n, None) for n in ("svg", "png", "output", "plot", "policy")):
        if isinstance(f, str):
            assert (tmp_path / f).exists(), f"{line}: {f} was not written"
