"""The optimal policy the exact solver found, over action/observation histories, and the
layers of the unfolded product it reads (``sciltl.runtime.exact.solve`` builds them).

A history ends in one of the run outcomes of ``sciltl.runtime.product`` (``accepted``,
``violated``, ``stuck``) or in ``beyond_horizon``: the DFA state left is farther from acceptance
than the steps left (at the last step, any state that does not accept). That is the solver's
own case, not a run's outcome: a run of ``synth`` that reaches its horizon is a ``timeout``.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any, Protocol, Sequence

import numpy as np

from sciltl.core.dfa import DFA
from sciltl.core.model import Model
from sciltl.errors import SciltlError
from sciltl.runtime.product import ACCEPTED, RUNNING, STUCK, VIOLATED

TIE_TOL = 1e-9            # actions within this of the best are all reported optimal
BEYOND_HORIZON = "beyond_horizon"
# The leaves an edge can end in, with their values: edge target ``n_next + k`` is ``FIXED[k]``
# where ``n_next`` is the number of nodes of the next layer.
FIXED = ((VIOLATED, 0.0), (ACCEPTED, 1.0), (BEYOND_HORIZON, 0.0))
FIXED_VALUES = np.array([v for _, v in FIXED])


class Beliefs(Protocol):
    """What a policy reads of the solver's ``BeliefGraph``: belief ``bid`` is
    ``idx[bid], p[bid]``."""

    idx: list[np.ndarray]
    p: list[np.ndarray]


@dataclass
class Layer:
    """One step of the unfolded product: its nodes and, per node, its choices and their edges.

    Choices of a node are contiguous and by action; ``edge_tgt`` indexes the next layer's nodes,
    or one of the ``FIXED`` slots just past them: ``n_next + k`` is the leaf ``FIXED[k]``.

    A layer is made with its nodes; the solver sets the other arrays as it expands the layer
    (choices, edges, then the pointers) and backs it up (values): a ``Policy`` reads only
    layers that have all of them."""

    bid: np.ndarray                 # per node: belief id
    q: np.ndarray                   # per node: DFA state
    choice_node: np.ndarray = field(init=False)     # per choice
    choice_action: np.ndarray = field(init=False)
    edge_choice: np.ndarray = field(init=False)     # per edge
    edge_prob: np.ndarray = field(init=False)
    edge_tgt: np.ndarray = field(init=False)
    edge_obs: np.ndarray = field(init=False)
    value: np.ndarray = field(init=False)           # per node, after the backward pass
    choice_value: np.ndarray = field(init=False)
    # per node: its choices are choice_ptr[i]:choice_ptr[i+1]
    choice_ptr: np.ndarray = field(init=False)
    # per choice: its edges are edge_ptr[c]:edge_ptr[c+1]
    edge_ptr: np.ndarray = field(init=False)



class Policy:
    """The optimal policy the solver found, over action/observation histories.

    ``action(history)`` gives the optimal actions after a history of ``(action, observation)``
    pairs (indices); ``tree(depth)`` unfolds it as nested dicts, ``to_dot(depth)`` draws it.
    With a finite horizon the policy depends on the steps left; with the infinite horizon it is
    stationary on the ``(belief, q)`` graph and, among tied optimal actions, picks one that
    keeps making progress towards acceptance (a tie may otherwise loop forever)."""

    def __init__(self, model: Model, graph: Beliefs, dfa: DFA, layers: list[Layer],
                 root_value: float, root_q: int, root_bid: int, horizon: int | None,
                 root_status: str, progress: np.ndarray | None = None) -> None:
        self.model = model
        self.graph = graph
        self.dfa = dfa
        self.layers = layers
        self.horizon = horizon
        self.root_value = root_value
        self.root_q = root_q
        self.root_bid = root_bid
        self.root_status = root_status
        self._progress = progress      # infinite horizon: the chosen choice per node

    # Node handles are (layer number, node index); the infinite horizon has one layer.
    def _layer_of(self, depth: int) -> int | None:
        if self.horizon is None:
            return 0
        return depth if depth < len(self.layers) else None

    def _best_choices(self, li: int, i: int) -> list[int]:
        L = self.layers[li]
        lo, hi = int(L.choice_ptr[i]), int(L.choice_ptr[i + 1])
        if lo == hi:
            return []
        cv = L.choice_value[lo:hi]
        best = float(cv.max())
        return [lo + k for k in range(hi - lo) if cv[k] >= best - TIE_TOL]

    def _chosen(self, li: int, i: int) -> int | None:
        if self._progress is not None:
            c = int(self._progress[i])
            return None if c < 0 else c
        best = self._best_choices(li, i)
        return best[0] if best else None

    def _leaf(self, li: int, t: int) -> str | None:
        """The status of edge target ``t`` of layer ``li`` when it is a leaf, else None."""
        k = t - self._n_next(li)
        return FIXED[k][0] if k >= 0 else None

    def _child(self, li: int, c: int, o: int) -> tuple[str, int | None, float]:
        """Where observation ``o`` after choice ``c`` leads: (status, node index, prob)."""
        L = self.layers[li]
        lo, hi = int(L.edge_ptr[c]), int(L.edge_ptr[c + 1])
        for e in range(lo, hi):
            if int(L.edge_obs[e]) == o:
                t = int(L.edge_tgt[e])
                leaf = self._leaf(li, t)
                return leaf or RUNNING, None if leaf else t, float(L.edge_prob[e])
        raise SciltlError(f"observation {self.model.observations[o]!r} is impossible there")

    def _n_next(self, li: int) -> int:
        if self.horizon is None:
            return self.layers[0].bid.shape[0]
        return self.layers[li + 1].bid.shape[0] if li + 1 < len(self.layers) else 0

    def _node(self, history: Sequence[tuple[int, int]]) -> tuple[int, int] | None:
        """The (layer, node) that ``history`` leads to; None when the run has stopped there."""
        if self.root_status != RUNNING:
            return None
        li, i = 0, 0
        for depth, (a, o) in enumerate(history):
            L = self.layers[li]
            cs = [c for c in range(int(L.choice_ptr[i]), int(L.choice_ptr[i + 1]))
                  if int(L.choice_action[c]) == int(a)]
            if not cs:
                raise SciltlError(f"action {self.model.actions[a]!r} is not available there")
            _, t, _ = self._child(li, cs[0], int(o))
            if t is None:
                return None
            nl = self._layer_of(depth + 1)
            if nl is None:
                return None
            li, i = nl, t
        return li, i

    def action(self, history: Sequence[tuple[int, int]] = ()) -> list[int]:
        """The optimal actions after ``history`` (empty when the run has stopped there)."""
        node = self._node(history)
        if node is None:
            return []
        li, i = node
        return [int(self.layers[li].choice_action[c]) for c in self._best_choices(li, i)]

    def action_values(self, history: Sequence[tuple[int, int]] = ()) -> dict[int, float]:
        """``Q*`` per allowed action after ``history``: the best probability of acceptance
        in the steps left after taking it (empty when the run has stopped there)."""
        node = self._node(history)
        if node is None:
            return {}
        li, i = node
        L = self.layers[li]
        return {int(L.choice_action[c]): float(L.choice_value[c])
                for c in range(int(L.choice_ptr[i]), int(L.choice_ptr[i + 1]))}

    def _node_dict(self, li: int | None, i: int, status: str, depth: int,
                   max_depth: int, beliefs: bool, budget: list[int]) -> dict[str, Any]:
        m = self.model
        if li is None:
            return {"status": status}
        L = self.layers[li]
        bid, q = int(L.bid[i]), int(L.q[i])
        d: dict[str, Any] = {"q": q, "value": float(L.value[i])}
        if beliefs:
            d["belief"] = {m.state_name(int(s)): float(pr)
                           for s, pr in zip(self.graph.idx[bid], self.graph.p[bid])}
        c = self._chosen(li, i)
        if c is None:
            d["status"] = STUCK
            return d
        d["status"] = RUNNING
        d["action"] = m.actions[int(L.choice_action[c])]
        d["optimal"] = [m.actions[int(L.choice_action[k])] for k in self._best_choices(li, i)]
        if depth >= max_depth or budget[0] <= 0:
            d["truncated"] = True
            return d
        kids: dict[str, Any] = {}
        nl = self._layer_of(depth + 1)
        for e in range(int(L.edge_ptr[c]), int(L.edge_ptr[c + 1])):
            budget[0] -= 1
            t = int(L.edge_tgt[e])
            o = m.observations[int(L.edge_obs[e])]
            leaf = self._leaf(li, t)
            sub: dict[str, Any]
            if leaf:
                sub = {"status": leaf}
            else:
                sub = self._node_dict(nl, t, RUNNING, depth + 1, max_depth, beliefs, budget)
            sub["p"] = float(L.edge_prob[e])
            kids[o] = sub
        d["observations"] = kids
        return d

    def tree(self, max_depth: int | None = None, beliefs: bool = True,
             max_entries: int = 200_000) -> dict[str, Any]:
        """The policy unfolded over histories, to ``max_depth`` actions (default: the horizon,
        or 20 for the infinite one), as nested dicts: each node has its DFA state ``q``, value,
        belief, the chosen ``action``, all ``optimal`` ones and, per observation of positive
        probability, its probability ``p`` and the next node. ``max_entries`` bounds the size:
        nodes past it are marked ``truncated``."""
        if max_depth is None:
            max_depth = 20 if self.horizon is None else self.horizon
        head: dict[str, Any] = {"horizon": "inf" if self.horizon is None else self.horizon,
                "value": self.root_value,
                "actions": list(self.model.actions), "observations": list(self.model.observations)}
        if self.root_status != RUNNING:
            head["root"] = {"status": self.root_status, "q": self.root_q}
            return head
        head["root"] = self._node_dict(0, 0, RUNNING, 0, max_depth, beliefs, [max_entries])
        return head

    def write_json(self, path: str, max_depth: int | None = None) -> None:
        with open(path, "w", encoding="utf-8") as fh:
            json.dump(self.tree(max_depth), fh, indent=1)
            fh.write("\n")

    def to_dot(self, depth: int = 3, top: int = 3) -> str:
        """Graphviz DOT of the first ``depth`` levels: belief nodes (value, DFA state, the
        ``top`` likeliest states), the chosen action, then one edge per observation."""
        m = self.model
        lines = ["digraph policy {", '  rankdir=TB; node [fontname="Helvetica", fontsize=10];',
                 '  edge [fontname="Helvetica", fontsize=9];']
        counter = [0]

        def new_id() -> str:
            counter[0] += 1
            return f"n{counter[0]}"

        def esc(s: str) -> str:
            return s.replace("\\", "\\\\").replace('"', '\\"')

        def leaf(status: str) -> str:
            nid = new_id()
            # Keyed by str: a status may be BEYOND_HORIZON, which is not an Outcome.
            colors: dict[str, str] = {ACCEPTED: "palegreen", STUCK: "lightgrey"}
            color = colors.get(status, "mistyrose")
            lines.append(f'  {nid} [label="{status}", shape=ellipse, style=filled, '
                         f'fillcolor={color}];')
            return nid

        def node(li: int, i: int, d: int) -> str:
            L = self.layers[li]
            bid = int(L.bid[i])
            idx, p = self.graph.idx[bid], self.graph.p[bid]
            order = np.argsort(-p, kind="stable")[:top]
            bl = "\\n".join(f"{esc(m.state_name(int(idx[k])))}: {p[k]:.3f}" for k in order)
            more = "\\n…" if p.size > top else ""
            nid = new_id()
            lines.append(f'  {nid} [shape=box, label="V={float(L.value[i]):.4f}  q={int(L.q[i])}'
                         f'\\n{bl}{more}"];')
            c = self._chosen(li, i)
            if c is None:
                lines.append(f"  {nid} -> {leaf(STUCK)};")
                return nid
            act = m.actions[int(L.choice_action[c])]
            if d >= depth:
                cut = new_id()
                lines.append(f'  {cut} [label="…", shape=plaintext];')
                lines.append(f'  {nid} -> {cut} [label="{esc(act)}"];')
                return nid
            aid = new_id()
            lines.append(f'  {aid} [label="{esc(act)}", shape=diamond, style=filled, '
                         f'fillcolor=lightblue];')
            lines.append(f"  {nid} -> {aid};")
            nl = self._layer_of(d + 1)
            for e in range(int(L.edge_ptr[c]), int(L.edge_ptr[c + 1])):
                t = int(L.edge_tgt[e])
                status = self._leaf(li, t)
                if status:
                    kid = leaf(status)
                else:
                    assert nl is not None   # the last layer's edges all end in leaves
                    kid = node(nl, t, d + 1)
                o = m.observations[int(L.edge_obs[e])]
                lines.append(f'  {aid} -> {kid} [label="{esc(o)} ({float(L.edge_prob[e]):.3f})"];')
            return nid

        if self.root_status != RUNNING:
            leaf(self.root_status)
        else:
            node(0, 0, 0)
        lines.append("}")
        return "\n".join(lines) + "\n"
