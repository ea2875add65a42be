#!/usr/bin/env bash
# Install everything sciltl needs on Debian (MONA, Graphviz, a virtual environment with the
# package and its test tools: pytest, hypothesis, ruff, mypy, nbclient and a Jupyter kernel for
# the tutorial; the plotting, cluster, language-server and docs extras), then run the main job:
# the drone case study on a small default.
#   bash scripts/setup.sh            # install + run the case study (20 runs)
#   bash scripts/setup.sh --no-run   # install only
set -euo pipefail
cd "$(dirname "$0")/.."

run_job=1
[ "${1:-}" = "--no-run" ] && run_job=0

sudo=""
if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
if command -v apt-get >/dev/null 2>&1; then
  $sudo apt-get update -qq
  # C and C++ compilers and the Python headers: the package build compiles the search kernels
  # ahead of time (numba's pycc builds a C extension with numba's C++ runtime; hatch_build.py)
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq mona graphviz python3-venv \
    python3-dev gcc g++ chromium >/dev/null
else
  echo "setup: no apt-get here; install mona and graphviz yourself" >&2
fi

python3 -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
# Editable: the venv runs what this checkout holds, so tests, tools and benchmarks started from
# any folder never run a copy made at setup time (a plain install froze one into site-packages).
.venv/bin/python -m pip install -q -e '.[test,plot,cluster,lsp,docs]'
# Storm is the outside oracle of the solver tests; without it they skip, saying so.
.venv/bin/python -m pip install -q 'stormpy>=1.9' \
  || echo "setup: stormpy could not be installed; the Storm agreement tests will be skipped" >&2
echo "setup: installed sciltl $(.venv/bin/sciltlc --version)"
# The install compiled the search kernels ahead of time (about a minute and a half, once);
# warmup checks that (and builds them if the install could not). The tests also hold them to
# numba's JIT build of the same source: compile that into numba's cache now too, not inside
# the test run.
.venv/bin/sciltlc warmup
.venv/bin/sciltlc warmup --jit

if [ "$run_job" = 1 ]; then
  # The paper's case study (Section V) on a small default: 20 runs instead of 100.
  .venv/bin/sciltlc check examples/drone.sciltl
  .venv/bin/sciltlc synth examples/drone.sciltl --runs 20 --sims 2000 --depth 20 --horizon 100 \
    --jobs 2 --seed 0 --plot drone-figure1.png
fi
