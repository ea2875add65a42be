"""``sciltlc report``: the page is self-contained, says what the run document says, and works in
a real headless Chromium (Debian's ``chromium``; skipped with the reason where it is absent):
it loads without console errors or network requests, and stepping the replay moves the DFA
state highlighted in the drawing to the one the JSON's trace gives.

The browser is driven over the DevTools protocol on a pipe (``--remote-debugging-pipe``:
NUL-separated JSON messages on file descriptors 3 and 4), with the standard library only, and
started once for the whole module."""
from __future__ import annotations

import fcntl
import io
import json
import os
import re
import select
import shutil
import subprocess
import time
from contextlib import redirect_stdout
from pathlib import Path

import pytest

from sciltl.cli import main

from conftest import EXAMPLES

TIGER = str(EXAMPLES / "tiger.sciltl")
# A target on a 3 x 3 grid, seen only when the robot looks at its row (x and y: the report's
# heat map); the robot must become 90% sure of the target's cell.
GRID = """\
pomdp seek {
  var tx, ty : 0..2;
  var looked : 0..2 = 0;
  init uniform;
  action row0 { looked' = 0; }
  action row1 { looked' = 1; }
  action row2 { looked' = 2; }
  observations here0, here1, here2, none;
  observe {
    when ty != looked => none;
    otherwise => uniform [here0 if tx == 0, here1 if tx == 1, here2 if tx == 2];
  }
}
pred located := any s: b[s] > 0.9;
spec find := F located;
"""


def _run(argv: list[str]) -> int:
    with redirect_stdout(io.StringIO()):
        return main(argv)


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """synth --json --trace on the tiger and on the grid, and their reports."""
    tmp = tmp_path_factory.mktemp("report")
    grid = tmp / "seek.sciltl"
    grid.write_text(GRID)
    out = {}
    for name, spec in (("tiger", TIGER), ("grid", str(grid))):
        js, page = tmp / f"{name}.json", tmp / f"{name}.html"
        assert _run(["synth", spec, "--runs", "3", "--sims", "40", "--horizon", "12", "--quiet",
                     "--json", str(js), "--trace"]) == 0
        assert _run(["report", str(js), "-o", str(page)]) == 0
        out[name], out[name + ".html"] = js, page
    return out


def _embedded(page: Path) -> dict:
    m = re.search(r'<script type="application/json" id="report-data">(.*?)</script>',
                  page.read_text(), re.S)
    assert m
    return json.loads(m.group(1).replace("<\\/", "</"))


def test_the_page_is_self_contained(runs) -> None:
    text = runs["tiger.html"].read_text()
    # The only URLs are XML namespaces (SVG's, XLink's), which are names, never fetched.
    urls = set(re.findall(r"https?://[^\s\"'<>]+", text))
    assert urls <= {"http://www.w3.org/2000/svg", "http://www.w3.org/1999/xlink"}, urls
    assert not re.search(r"<(script|link|img|iframe)[^>]+(src|href)=", text)
    assert "<svg" in text and "class=\"hist\"" in text and 'id="dfa"' in text


def test_the_page_holds_the_runs_traces(runs) -> None:
    doc = json.loads(runs["tiger"].read_text())
    data = _embedded(runs["tiger.html"])
    assert [r["q"] for r in data["runs"]] == [r["trace"]["q"] for r in doc["runs"]]
    assert [a["text"] for a in data["atoms"]] == [a["text"] for a in doc["trace"]["atoms"]]
    text = runs["tiger.html"].read_text()
    s = doc["summary"]
    lo, hi = s["wilson95"]
    assert f"{100 * lo:.1f}–{100 * hi:.1f}%" in text           # the interval, as computed
    # The histogram has one bar per bin and as many runs as were accepted.
    bars = re.findall(r'<rect [^>]*class="bar"><title>[^:]*: (\d+) runs</title>', text)
    assert sum(map(int, bars)) == s["successes"]


def test_grid_variables_give_heat_maps(runs) -> None:
    doc = json.loads(runs["grid"].read_text())
    assert [(g["x"], g["y"]) for g in doc["trace"]["grids"]] == [("tx", "ty")]
    r = doc["runs"][0]
    b0 = r["trace"]["beliefs"][0][0]
    assert b0 == [[pytest.approx(1 / 9)] * 3] * 3                  # init uniform on 9 cells
    for t, b in enumerate(r["trace"]["beliefs"][0]):
        assert sum(map(sum, b)) == pytest.approx(1.0)
        x, y = r["trace"]["cells"][0][t]
        assert b[x][y] > 0                   # the hidden cell is never ruled out by the belief


def test_report_errors(tmp_path, runs, capsys, monkeypatch) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"schema": "sciltl/synth/1",\n "summary": }')
    assert main(["report", str(bad), "-o", str(tmp_path / "x.html")]) == 1
    assert f"{bad}:2:13: not JSON" in capsys.readouterr().err
    doc = json.loads(runs["tiger"].read_text())
    del doc["trace"]
    bad.write_text(json.dumps(doc))
    assert main(["report", str(bad), "-o", str(tmp_path / "x.html")]) == 1
    assert "--trace" in capsys.readouterr().err
    assert main(["report", str(bad), "-o", str(tmp_path / "no" / "x.html")]) == 2
    assert main(["synth", TIGER, "--trace"]) == 2                  # --trace needs --json
    assert "give --json too" in capsys.readouterr().err
    assert not (tmp_path / "x.html").exists()
    import sciltl.cli.report as cli_report
    monkeypatch.setattr(cli_report, "MAX_INPUT_BYTES", 1000)     # read nothing past the limit
    assert main(["report", str(runs["tiger"]), "-o", str(tmp_path / "x.html")]) == 1
    assert "over the limit of" in capsys.readouterr().err


# ---- a real browser ----------------------------------------------------------------------------

class Browser:
    """Headless Chromium over the DevTools protocol on a pipe, one page attached."""

    def __init__(self, exe: str, profile: Path) -> None:
        to_chrome_r, self._w = os.pipe()
        self._r, from_chrome_w = os.pipe()

        def fds() -> None:
            # In the child: the pipe ends at 3 and 4, inheritable. Moved above 10 first, as
            # either may already sit at 3 or 4 (and dup2 onto itself would keep close-on-exec).
            a = fcntl.fcntl(to_chrome_r, fcntl.F_DUPFD, 10)
            b = fcntl.fcntl(from_chrome_w, fcntl.F_DUPFD, 10)
            os.dup2(a, 3)
            os.dup2(b, 4)
        self.proc = subprocess.Popen(
            [exe, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
             "--remote-debugging-pipe", f"--user-data-dir={profile}", "about:blank"],
            preexec_fn=fds, close_fds=False, stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(to_chrome_r)
        os.close(from_chrome_w)
        self._buf = b""
        self._id = 0
        self.events: list[dict] = []
        target = self.call("Target.createTarget", url="about:blank")["targetId"]
        self.session = self.call("Target.attachToTarget", targetId=target,
                                 flatten=True)["sessionId"]
        for domain in ("Runtime", "Log", "Network", "Page"):
            self.call(f"{domain}.enable", session=True)

    def _read(self, deadline: float) -> dict:
        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._r], [], [], left)[0]:
                raise TimeoutError("no answer from chromium")
            chunk = os.read(self._r, 1 << 16)
            if not chunk:
                raise RuntimeError("chromium closed the pipe")
            self._buf += chunk
        msg, _, self._buf = self._buf.partition(b"\0")
        return json.loads(msg)

    def call(self, method: str, session: bool = False, timeout: float = 30.0, **params) -> dict:
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params}
        if session:
            msg["sessionId"] = self.session
        os.write(self._w, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            m = self._read(deadline)
            if m.get("id") == self._id:
                if "error" in m:
                    raise RuntimeError(f"{method}: {m['error']}")
                return m["result"]
            self.events.append(m)

    def wait_event(self, method: str, timeout: float = 30.0) -> dict:
        deadline = time.monotonic() + timeout
        for k, m in enumerate(self.events):
            if m.get("method") == method:
                return self.events.pop(k)
        while True:
            m = self._read(deadline)
            if m.get("method") == method:
                return m
            self.events.append(m)

    def navigate(self, url: str) -> None:
        """Open ``url`` and wait for its load event (not an earlier page's)."""
        self.events = [m for m in self.events if m.get("method") != "Page.loadEventFired"]
        self.call("Page.navigate", session=True, url=url)
        self.wait_event("Page.loadEventFired")

    def eval(self, expression: str):
        r = self.call("Runtime.evaluate", session=True, expression=expression,
                      returnByValue=True, awaitPromise=True)
        assert "exceptionDetails" not in r, r
        return r["result"].get("value")

    def problems(self) -> list[str]:
        """Console errors, uncaught exceptions and log errors seen so far."""
        out = []
        for m in self.events:
            p = m.get("params", {})
            if m.get("method") == "Runtime.exceptionThrown":
                out.append(json.dumps(p["exceptionDetails"])[:500])
            elif m.get("method") == "Runtime.consoleAPICalled" and p.get("type") == "error":
                out.append(json.dumps(p.get("args"))[:500])
            elif m.get("method") == "Log.entryAdded" and p["entry"]["level"] == "error":
                out.append(p["entry"].get("text", ""))
        return out

    def requests(self) -> list[str]:
        return [m["params"]["request"]["url"] for m in self.events
                if m.get("method") == "Network.requestWillBeSent"]

    def close(self) -> None:
        try:
            self.call("Browser.close", timeout=5)
        except (TimeoutError, RuntimeError, OSError):
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        os.close(self._r)
        os.close(self._w)


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    exe = shutil.which("chromium")
    if exe is None:
        pytest.skip("Debian's `chromium` is not installed (apt-get install chromium; "
                    "scripts/setup.sh installs it): the report's browser test is skipped")
    b = Browser(exe, tmp_path_factory.mktemp("chromium-profile"))
    yield b
    b.close()


HIGHLIGHTED = ("Array.from(document.querySelectorAll('#dfa g.node.current title'))"
               ".map(t => t.textContent)")


def test_the_replay_in_chromium(browser, runs) -> None:
    doc = json.loads(runs["tiger"].read_text())
    page = runs["tiger.html"].resolve().as_uri()
    browser.navigate(page + "#episode=0&step=0")
    run0 = doc["runs"][0]["trace"]["q"]
    # Step with the page's own "next" button; each step highlights the JSON's state, alone.
    for t, q in enumerate(run0):
        assert browser.eval(HIGHLIGHTED) == [f"q{q}"], (t, run0)
        assert browser.eval("document.getElementById('dfa-state').dataset.q") == str(q)
        assert browser.eval("location.hash") == f"#episode=0&step={t}"
        browser.eval("document.getElementById('next').click()")
    assert len(set(run0)) > 1, "the run never changed its DFA state: nothing was shown"
    # A link to another run's step: the fragment alone moves the replay.
    last = doc["runs"][-1]
    t = min(2, last["steps"])
    browser.eval(f"location.hash = '#episode={last['index']}&step={t}'")
    browser.eval("new Promise(r => setTimeout(r, 50))")
    assert browser.eval(HIGHLIGHTED) == [f"q{last['trace']['q'][t]}"]
    browser.navigate(runs["grid.html"].resolve().as_uri())
    assert browser.eval("document.querySelectorAll('#grids rect.cell').length") == 9
    assert browser.problems() == []
    assert all(u.startswith(("file:", "data:", "about:")) for u in browser.requests()), \
        browser.requests()


HOSTILE = '<img src=x onerror="window.__pwned=1"><script>window.__pwned=1</script>'


def test_a_hostile_run_file_shows_as_text_and_runs_nothing(browser, runs, tmp_path) -> None:
    # A run file is shared: every string of it the page shows (the propositions, the atoms'
    # text, operator and threshold, the actions and observations, the counts, the legend, the
    # model's name) is shown as text, and the page's Content-Security-Policy runs its own
    # script only, so markup in them is inert even where it would reach the page.
    doc = json.loads(runs["tiger"].read_text())
    tr = doc["trace"]
    tr["propositions"] = [HOSTILE + p for p in tr["propositions"]]
    for a in tr["atoms"]:
        a["text"], a["op"], a["threshold"] = HOSTILE, HOSTILE, HOSTILE
    tr["dfa"]["legend"] = {p: HOSTILE for p in tr["dfa"].get("props", [])}
    for r in doc["runs"]:
        r["actions"] = [HOSTILE] * len(r["actions"])
        r["observations"] = [HOSTILE] * len(r["observations"])
    doc["summary"]["successes"] = HOSTILE
    doc["summary"]["model"]["name"] = HOSTILE
    js, page = tmp_path / "hostile.json", tmp_path / "hostile.html"
    js.write_text(json.dumps(doc))
    assert _run(["report", str(js), "-o", str(page)]) == 0
    text = page.read_text()
    assert "Content-Security-Policy" in text and "<img src=x" not in text.split("report-data")[0]
    browser.navigate(page.resolve().as_uri() + "#episode=0&step=1")
    assert browser.eval("String(window.__pwned)") == "undefined"
    assert browser.eval("document.querySelectorAll('#props img, #atoms img, #did img, "
                        "#replay script, #props script').length") == 0
    # What the file says is there, as text.
    assert HOSTILE in browser.eval("document.getElementById('props').textContent")
    assert HOSTILE in browser.eval("document.getElementById('atoms').textContent")
    assert HOSTILE in browser.eval("document.getElementById('did').textContent")
    for _ in range(3):
        browser.eval("document.getElementById('next').click()")
    assert browser.eval("String(window.__pwned)") == "undefined"


def _hostile_docs(doc: dict) -> dict:
    """Run documents a hostile or broken writer could hand to `sciltlc report`, by name."""
    import copy

    def edit(f):
        d = copy.deepcopy(doc)
        f(d)
        return json.dumps(d)
    out = {
        "deep nesting": '{"schema": "sciltl/synth/1", "x": ' + "[" * 100000 + "]" * 100000 + "}",
        "5,000-digit integer": json.dumps(doc).replace('"steps": ', '"steps": ' + "9" * 5000, 1),
        "NaN in a trace": json.dumps(doc).replace('"atoms": [[', '"atoms": [[NaN, ', 1),
        "Infinity in pruned letters": edit(lambda d: d["trace"]["dfa"].update(
            pruned_letters=["INF"])).replace('"INF"', "Infinity"),
    }
    out["integers past int32 in the DFA"] = edit(
        lambda d: d["trace"]["dfa"]["delta"][0].__setitem__(0, 2 ** 40))
    out["a list for failures"] = edit(lambda d: d["summary"].__setitem__("failures", [1, 2]))
    out["a string for the model"] = edit(lambda d: d["summary"].__setitem__("model", "m"))
    out["a string for the interval"] = edit(
        lambda d: d["summary"].__setitem__("wilson95", ["a", "b"]))
    out["a huge step count"] = edit(lambda d: [r.__setitem__("steps", 10 ** 15)
                                               for r in d["runs"]])
    return out


def test_a_malformed_run_file_is_a_clean_error(runs, tmp_path, capsys) -> None:
    # Each ends in one line `RUN.json...: error ...` and exit 1: no traceback (issue 29 lists
    # these as crashes of `sciltlc report`).
    doc = json.loads(runs["tiger"].read_text())
    for name, text in _hostile_docs(doc).items():
        f = tmp_path / "bad.json"
        f.write_text(text)
        rc = _run(["report", str(f), "-o", str(tmp_path / "bad.html")])
        err = capsys.readouterr().err
        assert rc == 1, (name, err[-500:])
        assert "Traceback" not in err and str(f) in err, (name, err[-500:])
