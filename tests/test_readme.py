"""Every code block of README.md runs, and the documents point only inside the repository.

The rule for the README's blocks:

- **Python** blocks are executed, from the repository root. The name ``robot`` (the user's
  robot in the example) is bound to ``SimulatedRobot``: it samples the next hidden state and the
  observation from the compiled model with a seeded numpy generator, as the closed-loop episodes
  do, and refuses to go on past ``ROBOT_MAX_STEPS`` steps so that a loop that never ends fails
  instead of hanging.
- **Shell** blocks are read line by line (``\\`` continuations joined, ``#`` comments dropped).
  Each ``sciltlc ...`` line is run for real, in a scratch folder that links ``examples/``, through
  ``sciltl.cli.main``, and must exit 0 and write every output file it names. The exceptions are
  the lines matched by ``PARSE_ONLY``, each with the reason: they are too long for the default
  test run or need a network or a cluster. Those are parsed with
  ``sciltl.cli.build_parser().parse_args(...)`` and every input file they name must exist in the
  repository; those marked ``shrink`` also run for real with ``--runs 1`` (``--runs 2`` with
  ``--jobs``, so that the worker pool runs) and at most 12 steps, so their options are
  exercised together.
  ``SKIP_BY_NAME`` lines (the installer and the test command itself) are skipped. Any other shell
  line fails the test: a new kind of command needs a rule here. ``PARSE_ONLY`` entries that match
  no README line fail too, so the list cannot go stale.
- The **sciltl** block is the case study: it must equal ``examples/drone.sciltl`` (less the
  file's opening comment) and compile with ``sciltl.compile_text``.

Besides the blocks: the architecture table names every package and top-level module of
``sciltl/`` and nothing that is not there, and the links of README.md and docs/*.md resolve inside
the repository (no ``../shared``, no paper file; anchors into docs/semantics.md exist).
"""
from __future__ import annotations

import io
import re
import shlex
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").glob("*.md"))

# Shell lines that are not commands of sciltlc, skipped by name.
SKIP_BY_NAME = ("bash scripts/setup.sh", ".venv/bin/pytest")

# (pattern, reason, shrink): lines the default test run only parses. With ``shrink`` the line
# is also run with ``--runs 1`` (2 with ``--jobs``) and a short horizon (``_shrunk``).
PARSE_ONLY: list[tuple[str, str, bool]] = [
    (r"--runs 100\b", "the paper's experiment: 100 runs of about 20 decisions of 2000 simulations",
     True),
    (r"--runs 1000 --out\b", "1000 runs", True),
    (r"--model examples/drone\.yaml --runs 20\b",
     "20 runs of the default search on the drone (about a minute)", True),
    (r"--runs 1000 --resume\b", "1000 runs (resuming the --out line's folder)", True),
    (r"--scheduler tcp://", "needs a running Dask scheduler on the network", False),
    (r"--scheduler local:", "1000 runs on a local Dask cluster (it takes seconds to start)",
     False),
    (r"^sciltlc sweep\b", "a grid of 18 settings x 20 runs", False),
]

ROBOT_MAX_STEPS = 500


# -- reading the README ---------------------------------------------------------------------

def _blocks(text: str) -> list[tuple[str, str, int]]:
    """The fenced code blocks: (language, body, line of the opening fence)."""
    out: list[tuple[str, str, int]] = []
    lang: str | None = None
    body: list[str] = []
    start = 0
    for no, line in enumerate(text.splitlines(), 1):
        if lang is None:
            m = re.match(r"^```(\S*)\s*$", line)
            if m:
                lang, body, start = m.group(1), [], no
        elif line.startswith("```"):
            out.append((lang, "\n".join(body) + "\n", start))
            lang = None
        else:
            body.append(line)
    assert lang is None, f"README.md: the block opened at line {start} is never closed"
    return out


BLOCKS = _blocks(README.read_text(encoding="utf-8"))


def _shell_lines() -> list[str]:
    lines: list[str] = []
    for lang, body, _ in BLOCKS:
        if lang not in ("sh", "bash", "shell", "console"):
            continue
        pending = ""
        for raw in body.splitlines():
            if raw.rstrip().endswith("\\"):
                pending += raw.rstrip()[:-1] + " "
                continue
            line = " ".join(shlex.split(pending + raw, comments=True))
            pending = ""
            if line:
                lines.append(line)
    return lines


SHELL_LINES = _shell_lines()
SCILTLC_LINES = [ln for ln in SHELL_LINES if not ln.startswith(SKIP_BY_NAME)]


def _parse_only(line: str) -> tuple[str, bool] | None:
    for pattern, reason, shrink in PARSE_ONLY:
        if re.search(pattern, line):
            return reason, shrink
    return None


def _argv(line: str) -> list[str]:
    words = shlex.split(line)
    assert words[0] == "sciltlc", f"a shell line of README.md with no rule in this test: {line!r}"
    return words[1:]


SHRUNK_HORIZON = "12"   # a shrunk run's steps: the options run together, not the mission


def _shrunk(argv: list[str]) -> list[str]:
    """``--runs 2`` where the line spreads runs over ``--jobs`` (so the pool itself runs), else
    ``--runs 1``; and at most ``SHRUNK_HORIZON`` steps (the same for a line that resumes a
    folder: it must give the folder's settings). A drone run of the default search is about
    20 decisions of half a second; nothing else changed."""
    out = list(argv)
    i = out.index("--runs")
    out[i + 1] = "2" if "--jobs" in out else "1"
    if "--horizon" in out:
        j = out.index("--horizon") + 1
        out[j] = str(min(int(out[j]), int(SHRUNK_HORIZON)))
    else:
        out += ["--horizon", SHRUNK_HORIZON]
    return out


def _outputs(args) -> list[str]:
    """The files and folders a parsed command line says it writes."""
    names = ["output", "svg", "png", "plot", "out", "policy"]
    found = [getattr(args, n, None) for n in names]
    js = getattr(args, "json", None)
    if isinstance(js, str):
        found.append(js)
    return [f for f in found if isinstance(f, str)]


def _inputs(args) -> list[str]:
    return [f for f in (getattr(args, "file", None), getattr(args, "model", None)) if f]


# -- the robot of the Python example -----------------------------------------------------------

class SimulatedRobot:
    """A stand-in for the user's robot: hidden state drawn from ``s_init``; ``step(action name)``
    samples ``s' ~ T(s, a, ·)`` and ``o ~ O(a, s', ·)`` and returns the observation's name."""

    def __init__(self, model, seed: int = 0) -> None:
        self.model = model
        self.rng = np.random.default_rng(seed)
        init = model.init / model.init.sum()
        self.state = int(self.rng.choice(model.n_states, p=init))
        self.steps = 0

    def step(self, action: str) -> str:
        m = self.model
        self.steps += 1
        if self.steps > ROBOT_MAX_STEPS:
            raise AssertionError(f"the README's loop went on past {ROBOT_MAX_STEPS} steps")
        a = m.actions.index(action)
        lo, hi = int(m.T_indptr[a][self.state]), int(m.T_indptr[a][self.state + 1])
        probs = m.T_probs[a][lo:hi]
        k = int(self.rng.choice(hi - lo, p=probs / probs.sum()))
        self.state = int(m.T_indices[a][lo + k])
        # The positive entries alone: the same draw as over the whole dense row.
        obs, p = m.obs_row(a, self.state)
        return m.observations[int(obs[self.rng.choice(obs.size, p=p / p.sum())])]


# -- the blocks ------------------------------------------------------------------------------

def test_the_readme_has_its_blocks():
    langs = [lang for lang, _, _ in BLOCKS]
    assert "python" in langs and "sciltl" in langs and "sh" in langs, langs
    assert all(lang for lang in langs), "every block names its language (```sh, ```python, ...)"
    assert set(langs) <= {"sh", "python", "sciltl"}, f"a block with no rule in this test: {langs}"


@pytest.mark.parametrize("body", [b for lang, b, _ in BLOCKS if lang == "python"],
                         ids=[f"line{n}" for lang, _, n in BLOCKS if lang == "python"])
def test_python_block_runs(body, monkeypatch, capsys):
    import sciltl

    monkeypatch.chdir(ROOT)
    first = re.search(r"compile_file\(\"([^\"]+)\"", body)
    assert first, "the example compiles a file: the robot simulates that file's model"
    model = sciltl.compile_file(first.group(1)).program.model
    ns = {"robot": SimulatedRobot(model, seed=1), "__name__": "__readme__"}
    exec(compile(body, "README.md", "exec"), ns)
    printed = capsys.readouterr().out
    assert printed.strip(), "the example prints its results"
    ctl = ns.get("ctl")
    if ctl is not None:
        assert ctl.done and ctl.steps > 0
    r = ns.get("r")
    if r is not None:
        assert 0.0 <= r.value <= 1.0 + 1e-12 and r.best_action_names


def test_sciltl_block_is_the_example_file():
    import sciltl

    blocks = [b for lang, b, _ in BLOCKS if lang == "sciltl"]
    assert len(blocks) == 1
    text = (ROOT / "examples" / "drone.sciltl").read_text(encoding="utf-8").splitlines()
    while text and (text[0].startswith("//") or not text[0].strip()):
        text.pop(0)                                   # the file's opening comment
    assert blocks[0] == "\n".join(text) + "\n", "README's case study differs from the example"
    c = sciltl.compile_text(blocks[0], file="README.md")
    assert c.name == "mission" and c.dfa.delta.shape[0] == 4     # the paper's 4-state DFA


def test_every_shell_line_has_a_rule():
    assert SCILTLC_LINES, "README.md shows sciltlc commands"
    for line in SCILTLC_LINES:
        _argv(line)                                   # asserts it is a sciltlc command
    unused = [p for p, _, _ in PARSE_ONLY if not any(re.search(p, ln) for ln in SCILTLC_LINES)]
    assert not unused, f"PARSE_ONLY entries that match no README line: {unused}"
    for name in SKIP_BY_NAME:
        assert any(ln.startswith(name) for ln in SHELL_LINES), f"{name!r} is no longer shown"


@pytest.fixture
def scratch(tmp_path, monkeypatch):
    """A folder where the README's relative paths work: ``examples/`` links the repository's."""
    (tmp_path / "examples").symlink_to(ROOT / "examples", target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _run(argv: list[str], monkeypatch, capsys, stdin: str = "") -> None:
    from sciltl.cli import main

    monkeypatch.setattr(sys, "stdin", io.StringIO(stdin))
    rc = main(argv)
    out = capsys.readouterr()
    assert rc == 0, f"sciltlc {' '.join(argv)} exited {rc}:\n{out.err[-2000:]}"


def _stdin_for(argv: list[str]) -> str:
    """``sciltlc run`` reads observations: feed the model's first one (tiger: hear_left) until
    the run ends."""
    if argv[0] != "run":
        return ""
    import sciltl

    obs = sciltl.compile_file(argv[1]).program.model.observations[0]
    return f"{obs}\n" * 50


@pytest.mark.parametrize("line", SCILTLC_LINES, ids=[ln.removeprefix("sciltlc ")[:60]
                                                    for ln in SCILTLC_LINES])
def test_shell_line(line, scratch, monkeypatch, capsys):
    from sciltl.cli import build_parser

    argv = _argv(line)
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as e:
        pytest.fail(f"the command line does not parse ({e}): {line}")
    for f in _inputs(args):
        assert (ROOT / f).is_file(), f"{line}: names {f}, which is not in the repository"
    rule = _parse_only(line)
    if rule is not None:
        reason, shrink = rule
        if argv[0] == "sweep":
            from sciltl.experiments.sweep import load_plan

            plan = load_plan(ROOT / args.file)
            assert plan.file.is_file() and (plan.model is None or plan.model.is_file())
        if not shrink:
            return                                    # parse-only, for `reason`
        argv = _shrunk(argv)
        args = build_parser().parse_args(argv)
        if args.resume:                               # first the run it resumes, shrunk too
            first = next(ln for ln in SCILTLC_LINES if f"--out {args.resume}" in ln)
            _run(_shrunk(_argv(first)), monkeypatch, capsys)
    if argv[0] == "dfa" and (args.svg or args.png) and shutil.which("dot") is None:
        pytest.skip("Graphviz's dot is not installed")
    _run(argv, monkeypatch, capsys, _stdin_for(argv))
    for f in _outputs(args):
        assert (scratch / f).exists(), f"{line}: {f} was not written"


# -- the architecture table --------------------------------------------------------------------

def _architecture_rows() -> list[list[str]]:
    text = README.read_text(encoding="utf-8")
    section = text.split("## Architecture", 1)[1].split("\n## ", 1)[0]
    rows = [ln for ln in section.splitlines() if ln.startswith("| ") and "`sciltl/" in ln]
    return [[c.strip() for c in ln.strip("|").split("|")] for ln in rows]


def test_architecture_table_matches_the_tree():
    pkg = ROOT / "sciltl"
    rows = _architecture_rows()
    named: set[str] = set()
    for cells in rows:
        assert len(cells) == 4, f"a row of README's architecture table: {cells}"
        _rank, layer, holds, _imports = cells
        for path in re.findall(r"`(sciltl/[^`]*)`", layer):
            assert (ROOT / path).exists(), f"README's architecture names {path}, which is gone"
            named.add(path)
            if path.endswith("/"):
                # the row lists the package's modules and subpackages
                listed = set(re.findall(r"`(\w+\.py|\w+/)`", holds))
                there = {p.name + ("/" if p.is_dir() else "") for p in (ROOT / path).iterdir()
                         if p.name not in ("__init__.py", "__main__.py", "__pycache__")
                         and (p.is_dir() or p.suffix == ".py")}
                assert listed <= there, f"{path}: the README lists {sorted(listed - there)}"
                assert there <= listed, f"{path}: the README does not list {sorted(there - listed)}"
    packages = {f"sciltl/{p.name}/" for p in pkg.iterdir()
                if p.is_dir() and (p / "__init__.py").exists()}
    modules = {f"sciltl/{p.name}" for p in pkg.glob("*.py")}
    missing = (packages | modules) - named
    assert not missing, f"README's architecture table does not name {sorted(missing)}"


# -- links stay inside the repository ------------------------------------------------------------

def _anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    h = heading.strip().lower()
    h = re.sub(r"[^\w\- ]", "", h)
    return h.replace(" ", "-")


@pytest.mark.parametrize("doc", [README, *DOCS], ids=lambda p: p.name)
def test_links_stay_inside_the_repository(doc):
    text = doc.read_text(encoding="utf-8")
    for bad in ("../shared", "shared/design", "SEMANTICS.md", "paper.tex"):
        assert bad not in text, f"{doc.name} sends the reader outside the repository: {bad}"
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+://", target):
            continue
        path, _, anchor = target.partition("#")
        dest = (doc.parent / path).resolve() if path else doc
        assert dest.exists(), f"{doc.name}: the link {target} leads nowhere"
        assert ROOT in dest.parents or dest == ROOT, f"{doc.name}: {target} is outside"
        if anchor and dest.suffix == ".md":
            heads = [_anchor(h) for h in re.findall(r"^#+ (.*)$", dest.read_text(encoding="utf-8"),
                                                     re.M)]
            assert anchor in heads, f"{doc.name}: no heading #{anchor} in {dest.name}"


def test_semantics_keeps_its_numbering():
    """Code and docs cite "SEMANTICS §N": docs/semantics.md has sections 1 to 9, in order."""
    text = (ROOT / "docs" / "semantics.md").read_text(encoding="utf-8")
    numbers = [int(n) for n in re.findall(r"^## (\d+)\. ", text, re.M)]
    assert numbers == list(range(1, 10))
