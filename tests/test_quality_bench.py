"""The planning-quality benchmark runs (a smoke test: two small problems, a few runs)."""
from __future__ import annotations

import json
from pathlib import Path

from conftest import load_script

ROOT = Path(__file__).resolve().parents[1]


def _load():
    return load_script("bench/quality.py", "bench_quality")


def test_quality_smoke(tmp_path, capsys):
    q = _load()
    out = tmp_path / "q.json"
    assert q.main(["--smoke", "--equal-time", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert set(doc["problems"]) == {"tiger", "careful"}
    for row in doc["problems"].values():
        assert 0.0 <= row["vstar"] <= 1.0
        for c in ("old", "new", "old@t", "new@t"):
            r = row[c]
            assert r["runs"] == 3 and 0 <= r["successes"] <= 3
            assert r["ci"][0] <= r["rate"] <= r["ci"][1]
    text = capsys.readouterr().out
    assert "| problem | H | V*_H | old | new |" in text
    assert "| problem | time per decision | old | new |" in text


def test_problems_compile():
    q = _load()
    from sciltl.compiler.frontend import compile_file
    assert len([p for p in q.PROBLEMS if p.solve]) >= 8
    for p in q.PROBLEMS:
        assert compile_file(p.file, sets=dict(p.sets)).dfa.n_states >= 2


def test_regret_accounts_for_the_loss_against_the_optimum(capsys):
    """bench/regret.py reads each decision against the exact policy: the regrets are
    non-negative and their mean sum is what the runs lose against V*_H (the performance
    difference law), to within the runs' sampling error."""
    r = load_script("bench/regret.py", "bench_regret")
    q = _load()
    by_name = {p.name: p for p in q.PROBLEMS}
    for name, sims in (("diagnose", 100), ("tiger", 50)):
        m = r.measure(by_name[name], q.old_default(sims=sims), runs=100, seed=0, jobs=1)
        assert all(v >= 0.0 for v in m["regret"].values())
        lost = sum(m["regret"].values())
        rate = m["successes"] / m["runs"]
        se = (max(rate * (1 - rate), 0.01) / m["runs"]) ** 0.5
        assert abs(rate - (m["vstar"] - lost)) <= 3 * se, (name, rate, m["vstar"], lost)
    assert r.main(["tiger", "--runs", "3", "--sims", "20", "--config", "old"]) == 0
    assert "tiger (old): V*_8" in capsys.readouterr().out
