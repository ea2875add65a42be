"""One self-contained HTML page about a synthesis experiment (``sciltlc report``, docs/report.md).

The input is the document ``sciltlc synth --json RUN.json --trace`` writes (``sciltl/synth/1``
with its per-step ``trace``). The page needs no network: its CSS, script and pictures are inline.
It shows the summary with the success rate's 95% Wilson interval, the DFA (drawn by Graphviz),
the histogram of the successful runs' steps, and a replay of any run: at each step the action and
observation, the DFA state (highlighted in the drawing, with the edge just taken), each atom's
value against its threshold over the whole run, the propositions, and for models with grid
variables the belief on the grid as a heat map (the hidden state's cell outlined).

The replay's place is in the URL fragment, ``report.html#episode=3&step=5`` (the run's index
and the step), so a link shows one moment of one run; the page keeps the fragment up to date.
"""
from __future__ import annotations

import base64
import hashlib
import html
import json
import math
from typing import Any

from sciltl.core.dfa import DFA
from sciltl.core.drawing import svg as dfa_svg
from sciltl.errors import SciltlError

SCHEMA = "sciltl/synth/1"
DEFAULT_EPISODES = 200      # runs embedded for the replay (all of them count in the summary)
MAX_EPISODES = 10_000
MAX_STEPS = 10 ** 9         # a run's step count past this is no run's (the histogram's bins)


def _esc(x: object) -> str:
    return html.escape(str(x), quote=True)


def _num(x: object, fmt: str = ".3g") -> str:
    return "–" if not isinstance(x, (int, float)) or isinstance(x, bool) \
        or not math.isfinite(x) else format(x, fmt)


def _bins(values: list[int], max_bins: int = 40) -> tuple[int, int, list[int]]:
    """Integer bins covering ``values``: the first bin's start, the width, the counts."""
    lo, hi = min(values), max(values)
    width = max(1, math.ceil((hi - lo + 1) / max_bins))
    counts = [0] * ((hi - lo) // width + 1)
    for v in values:
        counts[(v - lo) // width] += 1
    return lo, width, counts


def histogram_svg(steps: list[int], width: int = 520, height: int = 200) -> str:
    """Inline SVG: how many successful runs took each number of steps (bins of equal width)."""
    if not steps:
        return '<p class="note">No successful run: no steps to show.</p>'
    lo, bw, counts = _bins(steps)
    left, bottom, top, right = 40, 34, 12, 10
    pw, ph = width - left - right, height - top - bottom
    peak = max(counts)
    bar = pw / len(counts)
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" class="hist" width="{width}" '
             f'height="{height}" viewBox="0 0 {width} {height}" role="img" '
             f'aria-label="histogram of the steps of successful runs">']
    for k, c in enumerate(counts):
        h = ph * c / peak
        x = left + k * bar
        a, b = lo + k * bw, lo + (k + 1) * bw - 1
        label = f"{a}" if a == b else f"{a}–{b}"
        parts.append(f'<rect x="{x + 1:.1f}" y="{top + ph - h:.1f}" width="{max(bar - 2, 1):.1f}" '
                     f'height="{h:.1f}" class="bar"><title>{label} steps: {c} runs</title></rect>')
    ticks = sorted({0, len(counts) // 2, len(counts) - 1})
    for k in ticks:
        x = left + (k + 0.5) * bar
        parts.append(f'<text x="{x:.1f}" y="{height - bottom + 16}" class="tick" '
                     f'text-anchor="middle">{lo + k * bw}</text>')
    for frac in (0.0, 0.5, 1.0):
        y = top + ph * (1 - frac)
        parts.append(f'<text x="{left - 6}" y="{y + 4:.1f}" class="tick" text-anchor="end">'
                     f'{_num(peak * frac, ".0f") if frac != 0.5 or peak > 1 else ""}</text>')
    parts.append(f'<line x1="{left}" y1="{top + ph}" x2="{left + pw}" y2="{top + ph}" '
                 f'class="axis"/>')
    parts.append(f'<text x="{left + pw / 2:.1f}" y="{height - 4}" class="label" '
                 f'text-anchor="middle">steps to acceptance</text></svg>')
    return "".join(parts)


def interval_svg(rate: float, lo: float, hi: float, width: int = 520) -> str:
    """Inline SVG: the success rate on [0, 1] with its 95% interval as a band."""
    left, right = 10, 10
    pw = width - left - right

    def x(v: float) -> float:
        return left + pw * min(max(v, 0.0), 1.0)
    anchor = "start" if rate < 0.3 else "end" if rate > 0.7 else "middle"   # stays inside
    return (f'<svg xmlns="http://www.w3.org/2000/svg" class="ci" width="{width}" height="54" '
            f'viewBox="0 0 {width} 54" role="img" aria-label="success rate and its interval">'
            f'<text x="{x(rate):.1f}" y="12" class="tick" text-anchor="{anchor}">'
            f'{100 * rate:.1f}% (95% interval {100 * lo:.1f}–{100 * hi:.1f}%)</text>'
            f'<line x1="{left}" y1="28" x2="{left + pw}" y2="28" class="axis"/>'
            f'<rect x="{x(lo):.1f}" y="21" width="{max(x(hi) - x(lo), 1):.1f}" height="14" '
            f'class="band"/><circle cx="{x(rate):.1f}" cy="28" r="5" class="point"/>'
            f'<text x="{left}" y="50" class="tick">0</text>'
            f'<text x="{left + pw}" y="50" class="tick" text-anchor="end">1</text></svg>')


def _drawing(dfa: DFA, legend: dict[str, str], timeout: float) -> str:
    """The DFA drawn by Graphviz, as an inline ``<svg>`` element (no XML prolog), or a note."""
    text = dfa_svg(dfa, legend, timeout=timeout)
    if text is None:
        return ('<p class="note">Graphviz\'s <code>dot</code> is not installed (or took longer '
                f'than {timeout:g} s): the DFA is not drawn; the replay names its states.</p>')
    return text[text.index("<svg"):]


def _rows(pairs: list[tuple[str, str]]) -> str:
    return "".join(f"<tr><th>{_esc(k)}</th><td>{v}</td></tr>" for k, v in pairs)


def _summary_rows(s: dict[str, Any]) -> list[tuple[str, str]]:
    lo, hi = s["wilson95"]
    rows = [("runs", _esc(s["runs"])),
            ("successes", f"{_esc(s['successes'])} ({100 * s['success_rate']:.1f}%; 95% "
                          f"Wilson interval {100 * lo:.1f}–{100 * hi:.1f}%)"),
            ("steps of successes", f"{_num(s['steps_success_mean'], '.2f')} mean, "
                                   f"{_num(s['steps_success_std'], '.2f')} standard deviation")]
    rows += [(f"failures: {k}", _esc(v)) for k, v in s["failures"].items()]
    rows += [("decisions", _esc(s["decisions"])),
             ("time per decision", f"{_num(1e3 * s['decision_time_mean'], '.2f')} ms mean"
              if isinstance(s["decision_time_mean"], (int, float)) else "–"),
             ("settings", _esc(", ".join(f"{k}={v}" for k, v in s["settings"].items()))),
             ("seed, horizon", f"{_esc(s['seed'])}, {_esc(s['horizon'])}")]
    return rows


def _replay_data(doc: dict[str, Any], episodes: int) -> dict[str, Any]:
    """What the page's script reads: the DFA's states, the atoms, the propositions, the grids
    and the first ``episodes`` runs with their traces."""
    tr = doc["trace"]
    d = tr["dfa"]
    runs = []
    for r in doc["runs"][:episodes]:
        t = r["trace"]
        n = r["steps"] + 1
        if not (len(t["q"]) == len(t["letters"]) == len(t["atoms"]) == n):
            raise SciltlError(f"run {r['index']}: its trace has {len(t['q'])} steps where the run "
                              f"has {n} (the initial belief and one per action)")
        runs.append({"index": r["index"], "outcome": r["outcome"], "steps": r["steps"],
                     "actions": r["actions"], "observations": r["observations"],
                     "q": t["q"], "letters": t["letters"], "atoms": t["atoms"],
                     "beliefs": t["beliefs"], "cells": t["cells"]})
    return {"states": d["states"], "props": tr["propositions"], "atoms": tr["atoms"],
            "grids": tr["grids"], "runs": runs}


def build_report(doc: dict[str, Any], title: str = "", episodes: int = DEFAULT_EPISODES,
                 timeout: float = 30.0) -> str:
    """The HTML page of a ``synth --json --trace`` document (the module docstring). Raises
    ``SciltlError`` for a document that is not one, naming what is missing."""
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA:
        got = doc.get("schema") if isinstance(doc, dict) else None
        raise SciltlError(f"not a `sciltlc synth --json` document (its \"schema\" is {got!r}, "
                          f"expected {SCHEMA!r})")
    if "trace" not in doc:
        raise SciltlError("the runs have no per-step trace: write them with `sciltlc synth ... "
                          "--json RUN.json --trace`")
    try:
        s = doc["summary"]
        tr = doc["trace"]
        dfa = DFA.from_json(tr["dfa"]).with_dont_care(tr["dfa"].get("pruned_letters", []))
        legend = tr["dfa"].get("legend", {})
        data = _replay_data(doc, episodes)
        steps = [int(r["steps"]) for r in doc["runs"] if r["outcome"] == "accepted"]
        head = _summary_rows(s)
        rate, (lo, hi) = float(s["success_rate"]), s["wilson95"]
        # Every value the page is made of is read here, so a malformed one (a string for a
        # number, a list for a mapping, a number past float's range) is this error too.
        lo, hi = float(lo), float(hi)
        if not all(math.isfinite(v) for v in (rate, lo, hi)):
            raise ValueError("the success rate and its interval must be finite numbers")
        if steps and max(steps) - min(steps) > MAX_STEPS:
            raise ValueError(f"steps of successful runs span more than {MAX_STEPS:,}")
        name = title or f"{s['file']}: spec {tr['spec']} on model {s['model']['name']}"
        shown = len(data["runs"])
        more = (f" (the first {shown} of {len(doc['runs'])} runs; <code>--episodes</code> "
                f"embeds more)" if shown < len(doc["runs"]) else "")
        payload = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
        hist = histogram_svg(steps)
        legend_rows = _rows([(p, _esc(legend.get(p, ""))) for p in dfa.props])
    except (KeyError, TypeError, IndexError, ValueError, OverflowError, AttributeError) as e:
        raise SciltlError(f"not a complete `sciltlc synth --json --trace` document ({e!r} "
                          f"missing or malformed; docs/json.md)") from None
    return _PAGE.format(
        title=_esc(name), summary=_rows(head), ci=interval_svg(rate, lo, hi),
        dfa=_drawing(dfa, legend, timeout), hist=hist, legend=legend_rows,
        more=more, data=payload, css=_CSS, js=_JS, csp=CSP)


_CSS = """
body { font: 14px/1.45 system-ui, sans-serif; margin: 24px auto; max-width: 1100px;
       color: #222; padding: 0 16px; }
h1 { font-size: 20px; } h2 { font-size: 16px; margin-top: 28px; }
table.kv th { text-align: left; font-weight: 600; padding-right: 16px; vertical-align: top; }
table.kv td, table.kv th { padding: 2px 8px 2px 0; }
.note { color: #666; }
svg text.tick, svg text.label { font-size: 11px; fill: #444; }
svg.ci { overflow: visible; }
svg .axis { stroke: #888; stroke-width: 1; }
svg .bar { fill: #4c72b0; }
svg .band { fill: #4c72b0; opacity: .3; }
svg .point { fill: #4c72b0; }
#dfa svg { max-width: 100%; height: auto; }
#dfa g.node.current ellipse, #dfa g.node.current polygon { fill: #ffd54f; stroke: #c77700;
       stroke-width: 3; }
#dfa g.edge.taken path { stroke: #c77700; stroke-width: 3; }
#dfa g.edge.taken polygon { fill: #c77700; stroke: #c77700; }
.controls { display: flex; gap: 8px; align-items: center; flex-wrap: wrap; margin: 8px 0; }
.controls input[type=range] { width: 320px; }
#step-info td, #step-info th { padding: 2px 10px 2px 0; text-align: left; }
.true { color: #1b7f3b; font-weight: 600; } .false { color: #999; }
.charts { display: flex; flex-wrap: wrap; gap: 12px; }
.chart { border: 1px solid #ddd; padding: 4px; }
.chart .line { fill: none; stroke: #4c72b0; stroke-width: 1.6; }
.chart .thr { stroke: #c44e52; stroke-dasharray: 4 3; }
.chart .cursor { stroke: #c77700; stroke-width: 1.5; }
.grids { display: flex; gap: 16px; flex-wrap: wrap; }
.grids .cell { stroke: #ccc; stroke-width: .5; }
.grids .hidden { fill: none; stroke: #c44e52; stroke-width: 2.5; }
"""

_JS = r"""
"use strict";
(function () {
  const D = JSON.parse(document.getElementById("report-data").textContent);
  const NS = "http://www.w3.org/2000/svg";
  const $ = (id) => document.getElementById(id);
  const at = { pos: 0, step: 0 };
  let timer = null;
  if (!D.runs.length) { $("replay").textContent = "No runs to replay."; return; }

  function el(tag, attrs, text) {
    const e = document.createElementNS(NS, tag);
    for (const k in attrs) e.setAttribute(k, attrs[k]);
    if (text !== undefined) e.textContent = text;
    return e;
  }
  function clamp(v, lo, hi) { return Math.max(lo, Math.min(hi, v)); }
  function run() { return D.runs[at.pos]; }
  function statusOf(q) {
    const s = D.states[q];
    return s.accepting ? "accepted" : (s.trap ? "violated" : "running");
  }

  // The place in the URL fragment: #episode=<run index>&step=<t>.
  function fromHash() {
    const h = new URLSearchParams(location.hash.replace(/^#/, ""));
    const e = parseInt(h.get("episode") || "", 10), s = parseInt(h.get("step") || "0", 10);
    const pos = D.runs.findIndex((r) => r.index === e);
    at.pos = pos >= 0 ? pos : 0;
    at.step = clamp(isNaN(s) ? 0 : s, 0, run().steps);
  }
  function toHash() {
    const h = "#episode=" + run().index + "&step=" + at.step;
    if (location.hash !== h) history.replaceState(null, "", h);
  }

  const select = $("episode");
  D.runs.forEach((r, k) => {
    const o = document.createElement("option");
    o.value = String(k);
    o.textContent = "run " + r.index + ": " + r.outcome + " after " + r.steps + " steps";
    select.appendChild(o);
  });

  function charts() {
    const box = $("charts");
    box.replaceChildren();
    const r = run(), W = 340, H = 120, L = 36, B = 18, T = 8;
    D.atoms.forEach((a, i) => {
      const vals = r.atoms.map((row) => row[i]).filter((v) => v !== null);
      let lo = Math.min(0, a.threshold, ...vals), hi = Math.max(1, a.threshold, ...vals);
      if (hi - lo < 1e-12) hi = lo + 1;
      const x = (t) => L + (W - L - 6) * (r.steps ? t / r.steps : 0);
      const y = (v) => T + (H - T - B) * (1 - (v - lo) / (hi - lo));
      const svg = el("svg", { width: W, height: H + 16, viewBox: "0 0 " + W + " " + (H + 16),
                              class: "chart", "data-atom": i });
      svg.appendChild(el("text", { x: 4, y: H + 12, class: "label" }, a.text));
      svg.appendChild(el("line", { x1: L, y1: y(a.threshold), x2: W - 6, y2: y(a.threshold),
                                   class: "thr" }));
      svg.appendChild(el("text", { x: L - 4, y: y(hi) + 4, class: "tick",
                                   "text-anchor": "end" }, String(+hi.toFixed(3))));
      svg.appendChild(el("text", { x: L - 4, y: y(lo) + 4, class: "tick",
                                   "text-anchor": "end" }, String(+lo.toFixed(3))));
      const pts = r.atoms.map((row, t) => row[i] === null ? null : x(t) + "," + y(row[i]))
        .filter((p) => p !== null).join(" ");
      svg.appendChild(el("polyline", { points: pts, class: "line" }));
      svg.appendChild(el("line", { x1: x(at.step), y1: T, x2: x(at.step), y2: H - B,
                                   class: "cursor" }));
      box.appendChild(svg);
    });
  }

  function grids() {
    const box = $("grids");
    box.replaceChildren();
    const r = run();
    D.grids.forEach((g, k) => {
      const nx = g.x_values.length, ny = g.y_values.length, c = Math.max(8, 240 / Math.max(nx, ny));
      const b = r.beliefs[k][at.step], cell = r.cells[k][at.step];
      const svg = el("svg", { width: Math.max(nx * c + 40, 300), height: ny * c + 40, class: "grid",
                              "data-grid": k });
      for (let i = 0; i < nx; i++) {
        for (let j = 0; j < ny; j++) {
          const p = b[i][j];
          const rect = el("rect", { x: 30 + i * c, y: 10 + (ny - 1 - j) * c, width: c, height: c,
                                    class: "cell", fill: "#08519c",
                                    "fill-opacity": Math.sqrt(Math.max(p, 0)).toFixed(4) });
          rect.appendChild(el("title", {}, "(" + g.x_values[i] + ", " + g.y_values[j] + "): "
                                              + p.toFixed(4)));
          svg.appendChild(rect);
        }
      }
      if (cell) {
        svg.appendChild(el("rect", { x: 30 + cell[0] * c, y: 10 + (ny - 1 - cell[1]) * c,
                                     width: c, height: c, class: "hidden" }));
      }
      svg.appendChild(el("text", { x: 30, y: ny * c + 30, class: "label" },
                         "belief over (" + g.x + ", " + g.y + "); outlined: the hidden state"));
      box.appendChild(svg);
    });
  }

  function highlight(q, prev) {
    document.querySelectorAll("#dfa g.node").forEach((g) => {
      const t = g.querySelector("title");
      g.classList.toggle("current", !!t && t.textContent === "q" + q);
    });
    document.querySelectorAll("#dfa g.edge").forEach((g) => {
      const t = g.querySelector("title");
      g.classList.toggle("taken", prev !== null && !!t && t.textContent === "q" + prev + "->q" + q);
    });
  }

  function render(rebuild) {
    const r = run(), t = at.step, q = r.q[t];
    select.value = String(at.pos);
    const slider = $("step");
    slider.max = String(r.steps);
    slider.value = String(t);
    $("step-label").textContent = "step " + t + " of " + r.steps;
    $("dfa-state").textContent = "q" + q + " (" + statusOf(q) + ")";
    $("dfa-state").dataset.q = String(q);
    $("did").textContent = t === 0 ? "(the initial belief)"
      : r.actions[t - 1] + ", then observed " + r.observations[t - 1];
    // The run file's strings go in as text, never as markup: a shared run file must not be
    // able to put elements (or script) into the page.
    const props = $("props");
    props.replaceChildren();
    D.props.forEach((p, i) => {
      const on = (r.letters[t] >> i) & 1;
      const span = document.createElement("span");
      span.className = on ? "true" : "false";
      span.textContent = (on ? "" : "!") + p;
      if (i) props.append(" ");
      props.append(span);
    });
    if (!D.props.length) props.textContent = "(none)";
    const atoms = $("atoms");
    atoms.replaceChildren();
    D.atoms.forEach((a, i) => {
      const v = r.atoms[t][i];
      const tr = document.createElement("tr");
      for (const cell of [a.text, v === null ? "–" : Number(v).toFixed(4),
                          a.op + " " + a.threshold]) {
        const td = document.createElement("td");
        td.textContent = String(cell);
        tr.append(td);
      }
      atoms.append(tr);
    });
    highlight(q, t > 0 ? r.q[t - 1] : null);
    if (rebuild) charts();
    else {
      document.querySelectorAll("#charts .cursor").forEach((c) => {
        const W = 340, L = 36, x = L + (W - L - 6) * (r.steps ? t / r.steps : 0);
        c.setAttribute("x1", x); c.setAttribute("x2", x);
      });
    }
    grids();
    toHash();
  }

  function go(step) { at.step = clamp(step, 0, run().steps); render(false); }
  $("prev").addEventListener("click", () => go(at.step - 1));
  $("next").addEventListener("click", () => go(at.step + 1));
  $("first").addEventListener("click", () => go(0));
  $("last").addEventListener("click", () => go(run().steps));
  $("step").addEventListener("input", (e) => go(parseInt(e.target.value, 10)));
  select.addEventListener("change", () => { at.pos = parseInt(select.value, 10); at.step = 0;
                                            render(true); });
  $("play").addEventListener("click", () => {
    if (timer) { clearInterval(timer); timer = null; $("play").textContent = "play"; return; }
    $("play").textContent = "pause";
    timer = setInterval(() => {
      if (at.step >= run().steps) { clearInterval(timer); timer = null;
                                    $("play").textContent = "play"; return; }
      go(at.step + 1);
    }, 600);
  });
  document.addEventListener("keydown", (e) => {
    if (e.target.tagName === "SELECT") return;
    if (e.key === "ArrowRight") go(at.step + 1);
    if (e.key === "ArrowLeft") go(at.step - 1);
  });
  window.addEventListener("hashchange", () => { fromHash(); render(true); });
  fromHash();
  render(true);
})();
"""

# The page runs its one script, named by its hash, and nothing else: no inline handler, no
# javascript: link, no script that a run file's strings could smuggle into the markup; nothing
# is fetched (the page is self-contained), styles are inline.
CSP = ("default-src 'none'; script-src 'sha256-"
       + base64.b64encode(hashlib.sha256(_JS.encode("utf-8")).digest()).decode("ascii")
       + "'; style-src 'unsafe-inline'; img-src data:; base-uri 'none'; form-action 'none'")

_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="{csp}">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<style>{css}</style>
</head>
<body>
<h1>{title}</h1>
<h2>Summary</h2>
<table class="kv">{summary}</table>
{ci}
<h2>The DFA</h2>
<div id="dfa">{dfa}</div>
<table class="kv">{legend}</table>
<h2>Steps of the successful runs</h2>
{hist}
<h2>Replay</h2>
<div id="replay">
<p class="note">Choose a run and step through it{more}; the address keeps the place
(<code>#episode=RUN&amp;step=T</code>). Arrow keys step too.</p>
<div class="controls">
<select id="episode" aria-label="run"></select>
<button id="first" type="button">first</button>
<button id="prev" type="button">previous</button>
<input id="step" type="range" min="0" max="0" value="0" aria-label="step">
<button id="next" type="button">next</button>
<button id="last" type="button">last</button>
<button id="play" type="button">play</button>
<span id="step-label"></span>
</div>
<table id="step-info">
<tr><th>what happened</th><td id="did"></td></tr>
<tr><th>DFA state</th><td><output id="dfa-state"></output></td></tr>
<tr><th>propositions</th><td id="props"></td></tr>
</table>
<h3>Atoms at this step</h3>
<table id="step-info-atoms"><thead><tr><th>atom</th><th>value</th><th>threshold</th></tr>
</thead><tbody id="atoms"></tbody></table>
<h3>Atoms over the run, against their thresholds (dashed)</h3>
<div id="charts" class="charts"></div>
<div id="grids" class="grids"></div>
</div>
<script type="application/json" id="report-data">{data}</script>
<script>{js}</script>
</body>
</html>
"""
