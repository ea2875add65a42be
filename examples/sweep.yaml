# sciltlc sweep examples/sweep.yaml  — the drone case study's success rate under the paper's
# Algorithm 1 against the search budget, the UCB constant and the grid size (docs/scale.md
# describes every key).
file: drone.sciltl          # relative to this file
spec: mission
runs: 20                    # episodes per grid point
seed: 0
jobs: 2                     # or: scheduler: local:2
fixed:                      # held at every point (any synth option, and constants)
  depth: 20
  horizon: 100
  rollout: uniform          # with init: none, the paper's Algorithm 1 (leave both out
  init: none                # for synth's default, the spec-guided search)
axes:                       # the grid: every combination of these values
  sims: [100, 500, 2000]
  c: [0.5, 1.0, 2.0]
  set.N: [4, 5]
out: sweep-drone            # sweep.csv, sweep.json, sweep.png (relative to this file)
