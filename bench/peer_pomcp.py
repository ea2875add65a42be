"""Peer: pomdp_py's POMCP (particle beliefs, its Cython core) on the same drone POMDP.

    python bench/peer_pomcp.py            # 4x4, 8x8, 16x16: POMCP and our engine, side by side
    python bench/peer_pomcp.py --n 8

The pomdp_py models are built generically from our compiled ``Model`` arrays (CSR transitions
and observations, the initial distribution), so POMCP plans on exactly the POMDP our engine plans
on: 2000 simulations per decision from the prior, depth 20, UCB constant 1, uniform random
rollouts. POMCP cannot express a belief-labelled objective (its rewards are on hidden states),
so it gets a state-based stand-in: reward 1 on a transition into a state where the DFA's
``landed`` would hold for a point belief (the drone in the landing corner). Its cost per
simulation does not depend on that choice: rollouts run to the depth limit either way, and what
it saves (no exact belief per step) only makes it cheaper than ours, not dearer.

Throughput is simulations per CPU second (``time.process_time``), best of the repetitions, so a
loaded machine skews both sides alike. pomdp_py is the optional ``bench`` extra:
``pip install 'sciltl[bench]'`` (pomdp-py 1.3.5.1).
"""
from __future__ import annotations

import argparse
import bisect
import random
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def available() -> bool:
    """Is pomdp_py importable?"""
    try:
        import pomdp_py  # noqa: F401
    except ImportError:
        return False
    return True


def build_agent(model, reward_states: np.ndarray, n_particles: int = 2000, seed: int = 0):
    """A pomdp_py Agent for ``model`` (a sciltl ``Model``), with a particle prior."""
    import pomdp_py

    A, Z = model.n_actions, model.n_obs

    # States, actions and observations are immutable: POMCP deep-copies particles, and a
    # copy of one is itself.
    class S(pomdp_py.State):
        def __init__(self, i):
            self.i = i

        def __hash__(self):
            return self.i

        def __eq__(self, other):
            return isinstance(other, S) and other.i == self.i

        def __deepcopy__(self, memo):
            return self

    class Act(pomdp_py.Action):
        def __init__(self, i, name):
            self.i, self.name = i, name

        def __hash__(self):
            return self.i

        def __eq__(self, other):
            return isinstance(other, Act) and other.i == self.i

        def __deepcopy__(self, memo):
            return self

        def __repr__(self):
            return self.name

    class Obs(pomdp_py.Observation):
        def __init__(self, i):
            self.i = i

        def __hash__(self):
            return self.i

        def __eq__(self, other):
            return isinstance(other, Obs) and other.i == self.i

        def __deepcopy__(self, memo):
            return self

    states = [S(i) for i in range(model.n_states)]
    actions = [Act(a, model.actions[a]) for a in range(A)]
    observations = [Obs(o) for o in range(Z)]
    # Per (a, s): successor states and their cumulative probabilities; per (a, s'): the
    # possible observations and theirs. Sampling is one random() and a bisection.
    succ = [[None] * model.n_states for _ in range(A)]
    for a in range(A):
        ptr, idx, pr = model.T_indptr[a], model.T_indices[a], model.T_probs[a]
        for s in range(model.n_states):
            lo, hi = int(ptr[s]), int(ptr[s + 1])
            succ[a][s] = ([states[j] for j in idx[lo:hi]], list(np.cumsum(pr[lo:hi])))
    # Observation rows straight from the model's CSR (its positive entries): nothing of size
    # A·S·Z is built for a big model; obs_p[a][s'] answers probability() by one look-up.
    obs = [[None] * model.n_states for _ in range(A)]
    obs_p: list[list[dict[int, float]]] = [[] for _ in range(A)]
    for a in range(A):
        for s in range(model.n_states):
            nz, p = model.obs_row(a, s)
            obs[a][s] = ([observations[o] for o in nz], list(np.cumsum(p)))
            obs_p[a].append(dict(zip(nz.tolist(), p.tolist())))
    good = np.zeros(model.n_states, bool)
    good[reward_states] = True
    good = good.tolist()

    def draw(pair):
        items, cum = pair
        k = bisect.bisect_right(cum, random.random() * cum[-1])
        return items[min(k, len(items) - 1)]

    class Trans(pomdp_py.TransitionModel):
        def sample(self, state, action):
            return draw(succ[action.i][state.i])

        def probability(self, next_state, state, action):
            items, cum = succ[action.i][state.i]
            for k, x in enumerate(items):
                if x.i == next_state.i:
                    return cum[k] - (cum[k - 1] if k else 0.0)
            return 0.0

    class Observe(pomdp_py.ObservationModel):
        def sample(self, next_state, action):
            return draw(obs[action.i][next_state.i])

        def probability(self, observation, next_state, action):
            return obs_p[action.i][next_state.i].get(observation.i, 0.0)

        def get_all_observations(self):
            return observations

    class Reward(pomdp_py.RewardModel):
        def sample(self, state, action, next_state):
            return 1.0 if good[next_state.i] else 0.0

    class Policy(pomdp_py.RolloutPolicy):
        def sample(self, state):
            return actions[random.randrange(A)]

        def rollout(self, state, history=None):
            return actions[random.randrange(A)]

        def get_all_actions(self, state=None, history=None):
            return actions

    rng = np.random.default_rng(seed)
    init = rng.choice(model.n_states, size=n_particles, p=model.init / model.init.sum())
    belief = pomdp_py.Particles([states[i] for i in init])
    return pomdp_py.Agent(belief, Policy(), Trans(), Observe(), Reward())


def measure(model, reward_states: np.ndarray, sims: int = 2000, depth: int = 20,
            reps: int = 3, seed: int = 0) -> dict:
    """POMCP simulations per CPU second from the prior (a fresh tree per decision)."""
    import pomdp_py

    random.seed(seed)
    rates = []
    for r in range(reps + 1):
        agent = build_agent(model, reward_states, seed=seed + r)
        planner = pomdp_py.POMCP(max_depth=depth, discount_factor=1.0, num_sims=sims,
                                 exploration_const=1.0, rollout_policy=agent.policy_model,
                                 show_progress=False)
        t0 = time.process_time()
        planner.plan(agent)
        dt = time.process_time() - t0
        if r:                       # the first is a warm-up
            rates.append(planner.last_num_sims / dt)
    rates.sort()
    return {"best": rates[-1], "median": rates[len(rates) // 2], "sims": sims, "depth": depth}


def landing_states(model) -> np.ndarray:
    """States with the drone in the landing corner (the stand-in reward's states)."""
    N = len(model.domains[0])
    v = model.values
    return np.flatnonzero((v[:, 0] == N - 1) & (v[:, 1] == N - 1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", default="4,8,16",
                    help="grid sizes, comma-separated, measured one after the other in this run")
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args()
    try:
        sizes = [int(x) for x in args.n.split(",")]
    except ValueError:
        ap.error(f"--n takes grid sizes such as 4,8,16, not {args.n!r}")
    if not available():
        print("pomdp_py not importable (pip install 'sciltl[bench]'): nothing to compare")
        return
    sys.path.insert(0, str(ROOT / "bench"))
    # Not at the top: bench_mcts imports this module for its POMCP column, so there this import
    # would load bench_mcts a second time (as ``bench_mcts``, beside ``__main__``).
    from bench_mcts import build, throughput

    print("drone NxN, 2000 sims from the prior, depth 20, simulations per CPU second "
          "(best of the repetitions):")
    for n in sizes:
        m, cl, d, _ = build(n)
        peer = measure(m, landing_states(m), reps=args.reps)
        ours = throughput(n, reps=5)
        print(f"  {n}x{n}: pomdp_py POMCP {peer['best']:10,.0f}   sciltl MCTS {ours['best']:10,.0f}"
              f"   ours / POMCP = {ours['best'] / peer['best']:.1f}x", flush=True)


if __name__ == "__main__":
    main()
