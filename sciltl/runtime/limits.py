"""Search settings and the limits every planner checks before it allocates (SEMANTICS §8)."""
from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any

from sciltl.core.model import Model
from sciltl.errors import SciltlError

# The search tree grows by one node per simulation (SEMANTICS §8) and the engine doubles its
# arrays when full, so a decision of ``sims`` simulations holds at most ``sims + 1`` nodes
# (plus what ``reuse`` keeps, never past MAX_TREE_NODES: a search that would pass it drops the
# kept subtree) in arrays of up to twice that. Each node costs
# ``33 + 33·|A|`` bytes of node arrays and 16 belief-pool entries of 12 bytes (the engine's
# reservation; ~6 are used on the drone), so about 390 bytes on the 5-action drone.
MAX_TREE_NODES = 1 << 24
# The most simulations of one decision: its tree then fills MAX_TREE_NODES (the root and one
# node per simulation), so `--sims` and `check_limits` refuse the same values.
MAX_SIMS = MAX_TREE_NODES - 1
# The numbers every settings source (the command line, sweep files, the API) bounds the same:
MAX_SEED = 2**63 - 1
MAX_DEPTH = 1_000_000        # search depth: far past any horizon a decision can search
MAX_STEPS = 10**9            # horizons and run counts
MAX_JOBS = 1024              # worker processes of one experiment
# Trees searched at once for one decision (``--threads``; each holds its share of the tree).
MAX_THREADS = 256
# ``lookahead_steps`` meaning every step of a rollout (a rollout never runs past its depth)
# that LOOKAHEAD_POSTERIORS allow: a guided step costs a posterior per action and observation,
# so a rollout is guided for max(3, LOOKAHEAD_POSTERIORS // (A·Z)) steps. That is every step
# on the benchmark problems and the drone (A·Z ≤ 36: 14 steps or more, past their horizons or
# the depth of 20); an observation-heavy model gets fewer (hallway, 5 × 21: 4).
EVERY_STEP = 1 << 30
# The rollout policies and node initialisations by name, in the order of the kernels' codes
# (``mcts.engine.ROLLOUTS`` and ``INITS`` number them so).
ROLLOUT_NAMES = ("uniform", "greedy", "lookahead")
INIT_NAMES = ("none", "lookahead", "lookahead2")
LOOKAHEAD_POSTERIORS = 512


def tree_bytes_per_node(n_actions: int) -> int:
    """Bytes the MCTS engine reserves per tree node (node arrays and belief pool)."""
    return 33 + 33 * int(n_actions) + 16 * 12


def check_limits(model: Model, settings: MCTSSettings) -> None:
    """Refuse settings past the stated limits, with a ``SciltlError`` that names them."""
    if settings.time_budget is None and settings.sims > MAX_SIMS:
        per = tree_bytes_per_node(model.n_actions)
        raise SciltlError(f"--sims {settings.sims}: a decision's tree is limited to "
                          f"{MAX_TREE_NODES:,} nodes (one per simulation; {per} bytes each "
                          f"for this model, about {MAX_TREE_NODES * per / 2**30:.0f} GiB)")


@dataclass
class MCTSSettings:
    """Search settings (SEMANTICS §8). ``time_budget`` (seconds per decision) replaces ``sims``
    when set; runs are then no longer reproducible bit for bit. The defaults are the
    spec-guided search of docs/quality.md; ``MCTSSettings.paper()`` is Algorithm 1."""

    sims: int = 2000
    depth: int = 20
    c: float = 1.0
    rollout: str = "lookahead"      # 'uniform' (Algorithm 1) | 'greedy' | 'lookahead'
    reuse: bool = True              # keep the subtree under the real (action, observation)
    time_budget: float | None = None
    greedy_eps: float = 0.25        # 'greedy' rollouts: chance of a uniform action instead
    lookahead_eps: float = 0.0      # 'lookahead' rollouts: the same
    lookahead_steps: int = EVERY_STEP   # 'lookahead' rollouts: steps guided, uniform after
    init: str = "lookahead2"        # node initialisation ⟨V̂_init, N_init⟩: 'none' |
    #                                 'lookahead' | 'lookahead2' (two steps at the root)
    n_init: int = 10                # its pseudo-visits per action
    horizon_depth: bool = True      # at real step t of a run of H steps, search at most H - t
    threads: int = 1                # trees searched at once per decision (mcts.parallel)
    backup_lambda: float = 0.5      # the backup's weight of the sampled return: 1 is
    #                                 Algorithm 1's mean, 0 the best action's (MaxMCTS(λ))

    @classmethod
    def paper(cls, **kw: object) -> "MCTSSettings":
        """The paper's Algorithm 1 as it is: uniform rollouts, no node initialisation, the
        search depth fixed at ``depth``, the mean of returns backed up, a fresh tree at each
        real step (``--rollout uniform --init none``)."""
        base: dict = dict(rollout="uniform", init="none", horizon_depth=False,
                          backup_lambda=1.0, reuse=False)
        base.update(kw)
        return cls(**base)

    @classmethod
    def of_options(cls, **opts: Any) -> "MCTSSettings":
        """The settings that synth's options give: an option left unset (None) falls back to
        Algorithm 1's (``paper()``) when ``rollout`` is 'uniform' and ``init`` 'none', and to
        the defaults otherwise (the one rule of ``sciltlc synth``, ``run`` and ``sweep``)."""
        fields = cls.__dataclass_fields__
        unknown = sorted(set(opts) - set(fields))
        if unknown:
            raise TypeError(f"unknown search settings: {', '.join(unknown)}")
        given = {k: v for k, v in opts.items() if v is not None}
        d = cls()
        paper = given.get("rollout", d.rollout) == "uniform" and given.get("init", d.init) == "none"
        return replace(cls.paper() if paper else d, **given)

    def as_dict(self) -> dict:
        """The settings as a plain dict (for JSON)."""
        return asdict(self)
