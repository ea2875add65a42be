"""Lower an inline ``pomdp { ... }`` model to the runtime's arrays (``sciltl.core.model.Model``).

Every expression is evaluated once, vectorized over all states. Before the state space is
enumerated, the same code runs on a single probe state, so that name and type errors are found
(and reported together) without building anything large.
"""
from __future__ import annotations

import difflib
from dataclasses import dataclass, field, replace
from typing import Optional

import numpy as np

from sciltl.compiler.syntax import ast as A
from sciltl.errors import Diagnostic, DiagnosticBag, SciltlError, Span
from sciltl.compiler.check.evaluate import Evaluator, ModelView, Scope, V
from sciltl.core.limits import MAX_STATES, entries_problem, size_problem
from sciltl.core.model import ROW_TOL, Model, csr_rows

# A `reachable` model numbers its states in the product of the domains with int64s.
MAX_PRODUCT = 1 << 62

# Table entries ``(row, column, probability)``, rows being the evaluated states (0..n-1) and
# columns states (global numbers) or observations: what the builder produces for T and O
# instead of dense ``(n, S)`` / ``(n, Z)`` tables.
Entries = tuple[np.ndarray, np.ndarray, np.ndarray]


@dataclass
class VarInfo:
    name: str
    kind: str                      # 'range' | 'enum'
    lo: int = 0                    # range: lowest value
    size: int = 0
    symbols: tuple[int, ...] = ()  # enum: symbol ids of the values, in order
    labels: tuple = ()             # the domain values as the runtime shows them
    init: Optional[A.Expr] = None
    span: Optional[Span] = None


@dataclass
class ModelSkeleton:
    """The model's declarations, checked, before any state is enumerated."""

    name: str
    vars: list[VarInfo]
    actions: list[str]
    action_decls: dict[str, A.ActionDecl]
    observations: list[str]
    explicit: bool                 # declared with `states ...;` (one variable `state`)
    decl: A.PomdpDecl
    every: list[A.Assign] = field(default_factory=list)
    inits: list[A.Node] = field(default_factory=list)
    observes: list[A.Observe] = field(default_factory=list)
    tables: dict[str, A.Table] = field(default_factory=dict)   # model-level T / O
    # Errors that do not stop the model from being built; reported with the build's own.
    deferred: list[Diagnostic] = field(default_factory=list)
    # Action families: each member's index binding (``ping[2]``: {"j": 2}), and each family's
    # members in order.
    action_locals: dict[str, dict[str, V]] = field(default_factory=dict)
    families: dict[str, list[str]] = field(default_factory=dict)
    # For each `observe` block (by position): the actions it applies to, with the bindings of
    # `observe after ping[j]`.
    observe_targets: dict[int, dict[str, dict[str, V]]] = field(default_factory=dict)
    obs_lo: Optional[int] = None   # `observations range : lo..hi`: observation k is value lo+k

    @property
    def n_states(self) -> int:
        n = 1
        for v in self.vars:
            n *= v.size
        return n


def skeleton(decl: A.PomdpDecl, ev: Evaluator, sc: Scope, symbols: dict[str, int],
             bag: DiagnosticBag) -> ModelSkeleton:
    """Collect and check declarations; registers enum values and state names in ``symbols``."""
    vars_: list[VarInfo] = []
    actions: list[str] = []
    action_decls: dict[str, A.ActionDecl] = {}
    observations: list[str] = []
    first: dict[tuple[str, str], Span | None] = {}
    explicit = False
    sk = ModelSkeleton(decl.name, vars_, actions, action_decls, observations, False, decl)

    def once(kind: str, name: str, span: Span | None) -> bool:
        key = (kind, name)
        if key in first:
            prev = first[key]
            where = f" (first at line {prev.line})" if prev is not None else ""
            bag.error(f"duplicate {kind} `{name}`{where}", span)
            return False
        first[key] = span
        return True

    def new_symbol(name: str, span: Span | None) -> int:
        if name in sc.consts or name in sc.defs:
            bag.error(f"`{name}` names both a value of the model and a const or def", span)
        return symbols.setdefault(name, len(symbols))

    for item in decl.items:
        if isinstance(item, A.VarDecl):
            for name, nspan in zip(item.names, item.name_spans or [item.span] * len(item.names)):
                if not once("variable", name, nspan):
                    continue
                info = VarInfo(name, "range", init=item.init, span=nspan)
                try:
                    _domain(item.domain, info, ev, sc, new_symbol)
                except SciltlError as e:
                    bag.extend(e)
                    continue
                vars_.append(info)
        elif isinstance(item, A.NamesDecl):
            spans = item.name_spans or [item.span] * len(item.names)
            if item.kind == "states":
                if explicit:
                    bag.error("the states are already listed", item.span)
                    continue
                explicit = True
                ids = []
                for n, s in zip(item.names, spans):
                    if once("state", n, s):
                        ids.append(new_symbol(n, s))
                labels = tuple(n for n in dict.fromkeys(item.names))
                vars_.append(VarInfo("state", "enum", size=len(labels), symbols=tuple(ids),
                                     labels=labels, span=item.span))
            elif item.kind == "actions":
                for n, s in zip(item.names, spans):
                    if once("action", n, s):
                        actions.append(n)
            else:
                for n, s in zip(item.names, spans):
                    if once("observation", n, s):
                        observations.append(n)
        elif isinstance(item, A.ActionDecl) and item.family is not None:
            members = _family_members(item, ev, sc, bag)
            sk.families[item.name] = [m for m, _ in members]
            for mname, k in members:
                if mname in action_decls or not once("action", mname, item.name_span):
                    continue
                action_decls[mname] = item
                sk.action_locals[mname] = {item.family[0]: V("int", np.int64(k))}
                actions.append(mname)
        elif isinstance(item, A.ActionDecl):
            if item.name in action_decls:
                bag.error(f"duplicate action `{item.name}` (first at line "
                          f"{A.span_of(action_decls[item.name]).line})", item.name_span)
                continue
            action_decls[item.name] = item
            if item.name not in actions:
                actions.append(item.name)
        elif isinstance(item, A.EveryStep):
            sk.every.extend(s for s in item.body if isinstance(s, A.Assign))
            for s in item.body:
                if isinstance(s, A.Table):
                    bag.error("a table belongs in an action or at the model's top level, not "
                              "in `every step`", s.span)
        elif isinstance(item, A.ObsRange):
            if observations:
                bag.error("the observations are already listed", item.span)
                continue
            try:
                lo = ev.expect(ev.const_value(item.lo, sc, "an observation range"), ("int",),
                               item.lo, "the low end of `observations range`")
                hi = ev.expect(ev.const_value(item.hi, sc, "an observation range"), ("int",),
                               item.hi, "the high end of `observations range`")
            except SciltlError as e:
                bag.extend(e)
                continue
            if not 1 <= int(hi.data) - int(lo.data) + 1 <= MAX_FAMILY:
                bag.error(f"`observations range : {int(lo.data)}..{int(hi.data)}` must hold 1 to "
                          f"{MAX_FAMILY} values", item.span)
                continue
            sk.obs_lo = int(lo.data)
            observations.extend(str(k) for k in range(int(lo.data), int(hi.data) + 1))
        elif isinstance(item, (A.InitUniform, A.InitWeights, A.InitExpr)):
            sk.inits.append(item)
        elif isinstance(item, A.Observe):
            sk.observes.append(item)
        elif isinstance(item, A.Table):
            if item.which in sk.tables:
                bag.error(f"duplicate model-level `{item.which} = ...`", item.span)
            sk.tables[item.which] = item
        else:
            raise TypeError(f"not a model item: {type(item).__name__}")
    sk.explicit = explicit
    if explicit and len(vars_) > 1:
        bag.error("a model either lists its `states` or declares `var`s, not both", decl.span)
    if not vars_ and not any(isinstance(i, A.VarDecl) for i in decl.items):
        # (A variable whose domain has an error is reported there, not as a missing state.)
        bag.error(f"model `{decl.name}` has no states: declare `var`s or list `states`",
                  decl.name_span)
    if not actions and not any(isinstance(i, A.ActionDecl) for i in decl.items):
        # (A family whose range has an error is reported there, not as a missing action.)
        bag.error(f"model `{decl.name}` has no actions", decl.name_span)
    if not observations:
        bag.error(f"model `{decl.name}` declares no `observations`", decl.name_span)
    for bi, o in enumerate(sk.observes):
        sk.observe_targets[bi] = _observe_targets(o, sk, ev, sc)
    if len(sk.inits) > 1:
        bag.error("the initial distribution is given twice", sk.inits[1].span)
    if sk.vars and sk.n_states > MAX_STATES and not decl.reachable:
        bag.error(f"model `{decl.name}` has {sk.n_states} states, more than the limit of "
                  f"{MAX_STATES}", decl.name_span)
    if sk.vars and sk.n_states > MAX_PRODUCT:
        bag.error(f"the variables of model `{decl.name}` span {sk.n_states:.3g} combinations, "
                  f"more than the limit of 2**62 (MAX_PRODUCT) even for a `reachable` model",
                  decl.name_span)
    return sk


MAX_FAMILY = 10_000     # actions one `action f[j in lo..hi]` may declare


def _family_members(item: A.ActionDecl, ev: Evaluator, sc: Scope, bag: DiagnosticBag
                    ) -> list[tuple[str, int]]:
    """The members ``f[lo]``, ..., ``f[hi]`` of an action family, with their indices."""
    assert item.family is not None
    j, lo_e, hi_e = item.family
    try:
        lo = ev.expect(ev.const_value(lo_e, sc, "an action family's range"), ("int",), lo_e,
                       "the low end of an action family")
        hi = ev.expect(ev.const_value(hi_e, sc, "an action family's range"), ("int",), hi_e,
                       "the high end of an action family")
    except SciltlError as e:
        bag.extend(e)
        return []
    n = int(hi.data) - int(lo.data) + 1
    if n < 1:
        bag.error(f"the action family `{item.name}` is empty ({int(lo.data)}..{int(hi.data)})",
                  item.name_span)
        return []
    if n > MAX_FAMILY:
        bag.error(f"the action family `{item.name}` has {n} actions, more than {MAX_FAMILY}",
                  item.name_span)
        return []
    return [(f"{item.name}[{k}]", k) for k in range(int(lo.data), int(hi.data) + 1)]


def _observe_targets(o: A.Observe, sk: ModelSkeleton, ev: Evaluator, sc: Scope
                     ) -> dict[str, dict[str, V]]:
    """The actions an `observe after` block applies to, each with its index binding; unknown
    names are recorded in ``sk.deferred`` (not fatal: the block applies to no such action, and
    the rest of the model can still be built and its own errors reported with this one)."""
    out: dict[str, dict[str, V]] = {}
    spans = o.after_spans or (o.span,) * len(o.after)
    index = o.after_index or (None,) * len(o.after)
    for a, sp, idx in zip(o.after, spans, index):
        members = sk.families.get(a)
        if idx is None and members is None:
            if a in sk.actions:
                out[a] = {}
                continue
            close = difflib.get_close_matches(a, list(sk.actions) + list(sk.families), n=1)
            hint = f"; did you mean `{close[0]}`?" if close else ""
            sk.deferred.append(Diagnostic(f"unknown action `{a}` in `observe after`{hint}", sp))
        elif members is None:
            sk.deferred.append(Diagnostic(f"`{a}` is not an action family: write `observe "
                                          f"after {a}`", sp))
        elif idx is None:
            out.update((m, {}) for m in members)
        elif isinstance(idx, A.Name) and idx.id not in sc.consts:
            # `observe after ping[j]`: every member, with j bound to its index.
            for m in members:
                out[m] = {idx.id: sk.action_locals[m][next(iter(sk.action_locals[m]))]}
        else:
            try:
                k = ev.expect(ev.const_value(idx, sc, "an action index"), ("int",), idx,
                              "the index of an action family")
            except SciltlError as e:
                sk.deferred.extend(e.diagnostics)
                continue
            m = f"{a}[{int(k.data)}]"
            if m in members:
                out[m] = {}
            else:
                sk.deferred.append(Diagnostic(f"`{m}` is not in the family `{a}` "
                                              f"({members[0]}..{members[-1]})", sp))
    return out


def _domain(d: A.Node, info: VarInfo, ev: Evaluator, sc: Scope, new_symbol) -> None:
    if isinstance(d, A.RangeDomain):
        lo = ev.expect(ev.const_value(d.lo, sc, "a range"), ("int",), d.lo, "a range bound")
        hi = ev.expect(ev.const_value(d.hi, sc, "a range"), ("int",), d.hi, "a range bound")
        lo_i, hi_i = int(lo.data), int(hi.data)
        if hi_i < lo_i:
            raise ev.err(f"empty range {lo_i}..{hi_i} for `{info.name}`", d)
        if hi_i - lo_i + 1 > MAX_STATES:   # before its values are listed: 0..10**10 is 80 GB
            raise ev.err(f"`{info.name}` ranges over {hi_i - lo_i + 1:,} values, more than the "
                         f"limit of {MAX_STATES:,} states (MAX_STATES)", d)
        info.kind, info.lo, info.size = "range", lo_i, hi_i - lo_i + 1
        info.labels = tuple(range(lo_i, hi_i + 1))
        return
    if not isinstance(d, A.EnumDomain):
        raise TypeError(f"not a variable domain: {type(d).__name__}")
    if len(set(d.values)) != len(d.values):
        raise ev.err(f"a value repeats in the domain of `{info.name}`", d)
    spans = d.name_spans or [d.span] * len(d.values)
    info.kind, info.size = "enum", len(d.values)
    info.symbols = tuple(new_symbol(n, s) for n, s in zip(d.values, spans))
    info.labels = tuple(d.values)


# ---- the state space ---------------------------------------------------------------------

class StateSpace:
    """States as mixed-radix numbers over the variables (the first variable most significant)."""

    def __init__(self, sk: ModelSkeleton, states: Optional[np.ndarray] = None):
        self.sk = sk
        self.sizes = [v.size for v in sk.vars]
        self.strides = [1] * len(self.sizes)
        for i in range(len(self.sizes) - 2, -1, -1):
            self.strides[i] = self.strides[i + 1] * self.sizes[i + 1]
        self.n_total = sk.n_states
        # ``states``: the state numbers evaluated (all of them, or a single probe state).
        self.states = np.arange(self.n_total, dtype=np.int64) if states is None else states
        self.idx = [(self.states // st) % sz for st, sz in zip(self.strides, self.sizes)]
        self.sym_pos: dict[int, dict[int, int]] = {}
        for i, v in enumerate(sk.vars):
            if v.kind == "enum":
                self.sym_pos[i] = {sid: k for k, sid in enumerate(v.symbols)}

    def var_value(self, i: int, idx: np.ndarray) -> V:
        v = self.sk.vars[i]
        if v.kind == "range":
            return V("int", (idx + v.lo).astype(np.int64))
        return V("sym", np.asarray(v.symbols, dtype=np.int64)[idx])

    def env(self) -> dict[str, V]:
        return {v.name: self.var_value(i, self.idx[i]) for i, v in enumerate(self.sk.vars)}

    def name(self, k: int) -> str:
        """A readable name for the k-th evaluated state."""
        parts = [f"{v.name}={v.labels[int(self.idx[i][k])]}" for i, v in enumerate(self.sk.vars)]
        if self.sk.explicit:
            return f"`{self.sk.vars[0].labels[int(self.idx[0][k])]}`"
        return "(" + ", ".join(parts) + ")"

    def to_index(self, i: int, val: V, node: A.Node, ev: Evaluator, ctx: str,
                 live: np.ndarray) -> np.ndarray:
        """Domain positions of ``val`` for variable ``i``; errors where ``live`` and invalid."""
        v = self.sk.vars[i]
        data = np.broadcast_to(np.asarray(val.data), self.states.shape)
        if v.kind == "range":
            if val.kind != "int":
                raise ev.err(f"`{v.name}'` must be an integer, not {ev.kind_name(val)}", node)
            pos = data - v.lo
            bad = ((pos < 0) | (pos >= v.size)) & live
            if bad.any():
                k = int(np.flatnonzero(bad)[0])
                raise ev.err(f"`{v.name}'` = {int(data[k])} is outside its range "
                             f"{v.lo}..{v.lo + v.size - 1} {ctx} in state {self.name(k)}", node)
            return pos.astype(np.int64)
        if val.kind != "sym":
            raise ev.err(f"`{v.name}'` must be one of {', '.join(map(str, v.labels))}, not "
                         f"{ev.kind_name(val)}", node)
        table = self.sym_pos[i]
        pos = np.fromiter((table.get(int(x), -1) for x in data), dtype=np.int64,
                          count=data.size)
        bad = (pos < 0) & live
        if bad.any():
            raise ev.err(f"this value is not in the domain of `{v.name}` "
                         f"({', '.join(map(str, v.labels))})", node)
        return pos

    def const_state(self, vals: list[V], span: Span | None, ev: Evaluator) -> int:
        """The state number of constant variable values (``b[...]``, ``init {...}``)."""
        s = 0
        for i, (v, x) in enumerate(zip(self.sk.vars, vals)):
            if v.kind == "range":
                if x.kind != "int":
                    raise ev.err(f"`{v.name}` is an integer, not {ev.kind_name(x)}", None)
                p = int(x.data) - v.lo
                if not 0 <= p < v.size:
                    raise SciltlError(f"no such state: `{v.name}` = {int(x.data)} is outside "
                                      f"{v.lo}..{v.lo + v.size - 1}", span)
            else:
                p = self.sym_pos[i].get(int(x.data), -1) if x.kind == "sym" else -1
                if p < 0:
                    raise SciltlError(f"no such state: not a value of `{v.name}` "
                                      f"({', '.join(map(str, v.labels))})", span)
            s += p * self.strides[i]
        return s


def probe_view(sk: ModelSkeleton, ev: Evaluator) -> ModelView:
    """A one-state stand-in for a model that failed to build: predicates' names and types can
    still be checked against it (state references still against the domains)."""
    space = StateSpace(sk, np.zeros(1, dtype=np.int64))

    def state_index(vals: list[V], span: Span | None) -> int:
        space.const_state(vals, span, ev)
        return 0

    return ModelView(1, tuple(v.name for v in sk.vars), space.env(), state_index,
                     single_var="state" if sk.explicit else None, actions=tuple(sk.actions))


# ---- building ------------------------------------------------------------------------------

class _Builder:
    def __init__(self, sk: ModelSkeleton, space: StateSpace, ev: Evaluator, sc: Scope,
                 bag: DiagnosticBag, probe: bool):
        self.sk, self.space, self.ev, self.bag, self.probe = sk, space, ev, bag, probe
        self.env = space.env()
        self.n = space.states.size
        self.sc = self.base_sc = replace(sc, vars=self.env, where="the model")
        self.obs_index = {o: i for i, o in enumerate(sk.observations)}

    def _for_action(self, a: str, extra: dict[str, V] | None = None) -> None:
        """Evaluate what follows with the index of ``a``'s family (and ``extra``) bound."""
        bound = {**self.sk.action_locals.get(a, {}), **(extra or {})}
        self.sc = replace(self.base_sc, locals={**self.base_sc.locals, **bound}) if bound \
            else self.base_sc

    def _bool_mask(self, e: A.Expr, sc: Scope, what: str) -> np.ndarray:
        v = self.ev.ev(e, sc)
        self.ev.expect(v, ("bool",), e, what)
        return np.broadcast_to(np.asarray(v.data, dtype=bool), (self.n,))

    def _numbers(self, e: A.Expr, sc: Scope, what: str) -> np.ndarray:
        v = self.ev.ev(e, sc)
        self.ev.expect(v, ("int", "real"), e, what)
        return np.broadcast_to(np.asarray(v.data, dtype=np.float64), (self.n,))

    def _check_sum(self, total: np.ndarray, live: np.ndarray, node: A.Node, what: str) -> None:
        bad = (np.abs(total - 1.0) > ROW_TOL) & live
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise self.ev.err(f"the probabilities of {what} sum to {total[k]:.12g}, not 1, in "
                              f"state {self.space.name(k)}", node)

    # -- initial distribution
    def init(self) -> np.ndarray:
        self._for_action("")
        fixed = np.ones(self.n, dtype=bool)
        csc = replace(self.sc, vars=None, where="a variable's initial value")
        for i, v in enumerate(self.sk.vars):
            if v.init is None:
                continue
            val = self.ev.ev(v.init, csc)
            pos = self.space.to_index(i, val, v.init, self.ev, "as an initial value",
                                      np.ones(self.n, dtype=bool))
            fixed &= self.space.idx[i] == pos
        item = self.sk.inits[0] if self.sk.inits else None
        if isinstance(item, A.InitWeights):
            return self._init_weights(item, fixed)
        mask = fixed.copy()
        if isinstance(item, A.InitExpr):
            return self._init_expr(item, fixed)
        if isinstance(item, A.InitUniform) and item.where is not None:
            mask &= self._bool_mask(item.where, replace(self.sc, where="the initial condition"),
                                    "the initial condition")
        if self.probe:
            return np.zeros(self.n)
        count = int(mask.sum())
        if count == 0:
            raise self.ev.err("the initial distribution is empty: no state satisfies the "
                              "initial condition", item if item is not None else self.sk.decl)
        return mask / count

    def _init_expr(self, item: A.InitExpr, fixed: np.ndarray) -> np.ndarray:
        """``init weights EXPR where COND``: b0 proportional to EXPR where COND holds."""
        mask = fixed.copy()
        if item.where is not None:
            mask &= self._bool_mask(item.where, replace(self.sc, where="the initial condition"),
                                    "the initial condition")
        w = self._numbers(item.weight, replace(self.sc, where="the initial weights"),
                          "the initial weights")
        w = np.where(mask, w, 0.0)
        bad = np.flatnonzero(~np.isfinite(w) | (w < 0))
        if bad.size:
            raise self.ev.err(f"the initial weight is {w[bad[0]]:g} in state "
                              f"{self.space.name(int(bad[0]))}: weights must be >= 0", item)
        if self.probe:
            return np.zeros(self.n)
        total = float(w.sum())
        if not total > 0:
            raise self.ev.err("the initial distribution is empty: every initial weight is 0",
                              item)
        return w / total

    def init_keys(self, item: A.InitWeights) -> list[tuple[int, float, A.Expr]]:
        """The listed initial states (global numbers) with their probabilities."""
        csc = replace(self.sc, vars=None, where="the initial distribution")
        out, seen = [], set()
        for key, pe in item.entries:
            kv = self.ev.ev(key, csc)
            vals = kv.data if kv.kind == "tuple" else [kv]
            if len(vals) != len(self.sk.vars):
                raise self.ev.err(f"a state is given by the values of its {len(self.sk.vars)} "
                                  f"variables, here {len(vals)}", key)
            s = self.space.const_state(vals, key.span, self.ev)
            p = self.ev.expect(self.ev.ev(pe, csc), ("int", "real"), pe, "a probability")
            pv = float(p.data)
            if pv < 0:
                raise self.ev.err(f"negative probability {pv:g}", pe)
            if s in seen:
                raise self.ev.err("this state is listed twice", key)
            seen.add(s)
            out.append((s, pv, key))
        return out

    def _init_weights(self, item: A.InitWeights, fixed: np.ndarray) -> np.ndarray:
        entries = self.init_keys(item)
        if self.probe:
            return np.zeros(self.n)
        local = {int(g): k for k, g in enumerate(self.space.states)}
        out = np.zeros(self.n)
        total = 0.0
        for s, pv, key in entries:
            k = local.get(s)
            if k is None or not fixed[k]:
                raise self.ev.err("this state contradicts a variable's initial value", key)
            out[k] = pv
            total += pv
        if abs(total - 1.0) > ROW_TOL:
            raise self.ev.err(f"the initial probabilities sum to {total:.12g}, not 1", item)
        return out

    # -- transitions
    def transitions(self, a: str) -> tuple[Entries, np.ndarray]:
        """The transitions of ``a``: entries ``(state, next state, prob)`` with a positive
        probability in the states where ``a`` is available, and that availability."""
        self._for_action(a)
        decl = self.sk.action_decls.get(a)
        live = np.ones(self.n, dtype=bool)
        if decl is not None and decl.requires is not None:
            live = self._bool_mask(decl.requires, replace(self.sc, where="a `requires`"),
                                   f"the `requires` of `{a}`").copy()
        body = list(decl.body) if decl is not None else []
        tables = [s for s in body if isinstance(s, A.Table) and s.which == "T"]
        assigns = [s for s in body if isinstance(s, A.Assign)]
        if tables or (not assigns and not self.sk.every and "T" in self.sk.tables):
            table = tables[0] if tables else self.sk.tables["T"]
            if len(tables) > 1:
                raise self.ev.err(f"`T` is given twice for `{a}`", tables[1])
            if assigns or self.sk.every:
                raise self.ev.err("a `T` table and assignments cannot be mixed in one action",
                                  table)
            return self._keep(self._table_T(table), live), live
        owner: dict[str, A.Assign] = {}
        outcomes = [(np.ones(self.n), self.space.states.copy())]
        for st in assigns + self.sk.every:
            for t in st.targets:
                if t in owner:
                    raise self.ev.err(f"`{t}'` is assigned twice under `{a}` (also at line "
                                      f"{A.span_of(owner[t]).line})", st)
                owner[t] = st
            outcomes = self._apply(st, outcomes, live, a)
        return self._flatten(outcomes, live), live

    def _flatten(self, outcomes: list[tuple[np.ndarray, np.ndarray]], live: np.ndarray
                 ) -> Entries:
        """The outcomes ``(prob, next state)`` (each over the evaluated states) as entries,
        outcome by outcome (the order in which their probabilities are summed), those with a
        positive probability in a live state only; counted before they are gathered (equal
        ones are merged later, and the stored total checked again)."""
        keeps = [live & (p > 0) for p, _ in outcomes]
        problem = entries_problem(sum(int(k.sum()) for k in keeps))
        if problem is not None:
            raise SciltlError(f"in model `{self.sk.name}`, {problem}", self.sk.decl.name_span)
        rows = np.arange(self.n)
        if not outcomes:
            return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
        return (np.concatenate([rows[k] for k in keeps]),
                np.concatenate([np.asarray(s, np.int64)[k] for (_, s), k in zip(outcomes, keeps)]),
                np.concatenate([p[k] for (p, _), k in zip(outcomes, keeps)]))

    @staticmethod
    def _keep(e: Entries, live: np.ndarray) -> Entries:
        """The entries with a positive probability in a live state."""
        rows, cols, ps = e
        k = live[rows] & (ps > 0)
        return rows[k], cols[k], ps[k]

    def _apply(self, st: A.Assign, outcomes, live: np.ndarray, a: str):
        var_pos = {v.name: i for i, v in enumerate(self.sk.vars)}
        for t in st.targets:
            if t not in var_pos:
                raise self.ev.err(f"`{t}'` is not a state variable of the model", st)
        cands = self._candidates(st, live, a)   # list of (prob, [V per target], node)
        out = []
        ctx = f"under `{a}`"
        for prob, vals, node in cands:
            nz = live & (prob > 0)
            delta = np.zeros(self.n, dtype=np.int64)
            for t, val in zip(st.targets, vals):
                i = var_pos[t]
                pos = self.space.to_index(i, val, node, self.ev, ctx, nz)
                delta += (np.where(nz, pos, self.space.idx[i]) - self.space.idx[i]) \
                    * self.space.strides[i]
            for p0, s0 in outcomes:
                out.append((p0 * prob, s0 + delta))
        return out

    def _split(self, v: V, n: int, node: A.Node) -> list[V]:
        if n == 1:
            if v.kind == "tuple":
                raise self.ev.err("one variable is assigned, but this is a tuple", node)
            return [v]
        if v.kind != "tuple" or len(v.data) != n:
            raise self.ev.err(f"{n} variables are assigned: give a tuple of {n} values", node)
        return list(v.data)

    def _weights(self, ch, sc: Scope, live: np.ndarray, ctx: str, value, where=None):
        """``(weight, value, node)`` per alternative of a uniform or weighted choice, with its
        probabilities checked in every live state; ``where`` filters candidate values."""
        if isinstance(ch, A.UniformChoice):
            items = []
            for val_e, cond_e in ch.items:
                v = value(val_e)
                mask = np.ones(self.n, dtype=bool)
                if cond_e is not None:
                    mask = mask & self._bool_mask(cond_e, sc, "the condition of a candidate")
                if ch.where is not None:
                    if where is None:
                        raise self.ev.err("`where` filters next values; for observations use "
                                          "`o if condition` items", ch.where)
                    mask = mask & where(v)
                items.append((mask, v, val_e))
            count = sum(m.astype(np.int64) for m, _, _ in items)
            bad = (count == 0) & live
            if bad.any() and not self.probe:
                k = int(np.flatnonzero(bad)[0])
                raise self.ev.err(f"no candidate of this choice is left {ctx} in state "
                                  f"{self.space.name(k)}", ch)
            safe = np.maximum(count, 1)
            return [(m / safe, v, node) for m, v, node in items]
        items, total = [], np.zeros(self.n)
        for pe, val_e in ch.entries:
            p = self._numbers(pe, sc, "a probability")
            neg = (p < 0) & live
            if neg.any():
                k = int(np.flatnonzero(neg)[0])
                raise self.ev.err(f"negative probability {p[k]:g} {ctx} in state "
                                  f"{self.space.name(k)}", pe)
            total = total + p
            items.append((p, value(val_e), val_e))
        self._check_sum(total, live, ch, f"this choice {ctx}")
        return items

    def _candidates(self, st: A.Assign, live: np.ndarray, a: str):
        n = len(st.targets)
        ch = st.choice
        if not isinstance(ch, (A.UniformChoice, A.WeightedChoice)):
            return [(np.ones(self.n), self._split(self.ev.ev(ch, self.sc), n, ch), ch)]

        def where(vals: list[V]) -> np.ndarray:
            # Called only for a choice that has a ``where``: a uniform one.
            assert isinstance(ch, A.UniformChoice) and ch.where is not None
            psc = replace(self.sc, primed=dict(zip(st.targets, vals)),
                          where="the `where` of a choice")
            return self._bool_mask(ch.where, psc, "the `where` of a choice")

        return self._weights(ch, self.sc, live, f"under `{a}`",
                             lambda e: self._split(self.ev.ev(e, self.sc), n, e), where)

    def _const_entries(self, t: A.Table, n_cols: int, cols: str) -> Entries:
        """The non-zero entries of a table written out in the source, one row per state (all
        of the product's states), as ``(state, column, prob)`` by state then column."""
        S = self.space.n_total
        if len(t.rows) != S:
            raise self.ev.err(f"`{t.which}` needs {S} rows (one per state), not {len(t.rows)}",
                              t)
        csc = replace(self.sc, vars=None, where="a table")
        rs: list[np.ndarray] = []
        cs: list[np.ndarray] = []
        ps: list[np.ndarray] = []
        for r, row in enumerate(t.rows):
            if len(row) != n_cols:
                raise self.ev.err(f"row {r + 1} of `{t.which}` has {len(row)} entries, not "
                                  f"{n_cols} (one per {cols})", row[0] if row else t)
            vals = np.zeros(n_cols)     # one row at a time: the source spells it out anyway
            for c, x in enumerate(row):
                v = self.ev.expect(self.ev.ev(x, csc), ("int", "real"), x, "a table entry")
                if float(v.data) < 0:
                    raise self.ev.err(f"negative probability {float(v.data):g}", x)
                vals[c] = float(v.data)
            total = vals.sum()
            if abs(total - 1.0) > ROW_TOL:
                name = self.sk.vars[0].labels[r] if self.sk.explicit else r
                raise self.ev.err(f"row {r + 1} of `{t.which}` (state `{name}`) sums to "
                                  f"{total:.12g}, not 1", row[0])
            nz = np.flatnonzero(vals)
            rs.append(np.full(nz.size, r, np.int64))
            cs.append(nz)
            ps.append(vals[nz])
        return np.concatenate(rs), np.concatenate(cs), np.concatenate(ps)

    def _at_states(self, e: Entries) -> Entries:
        """Entries of all the product's states (rows ascending) restricted to the evaluated
        states, rows renumbered to them."""
        r, c, p = e
        counts = np.bincount(r, minlength=self.space.n_total)
        ptr = np.concatenate([[0], np.cumsum(counts)])
        st = self.space.states
        lens = counts[st]
        total = int(lens.sum())
        take = np.repeat(ptr[st], lens) + np.arange(total) - np.repeat(np.cumsum(lens) - lens,
                                                                       lens)
        return np.repeat(np.arange(self.n), lens), c[take], p[take]

    def _uniform_rows(self, n_cols: int, what: str) -> Entries:
        """Every evaluated state to every column with probability ``1/n_cols`` (``uniform``):
        ``n · n_cols`` entries, counted first."""
        problem = entries_problem(self.n * n_cols, what)
        if problem is not None:
            raise SciltlError(f"in model `{self.sk.name}`, {problem}", self.sk.decl.name_span)
        return (np.repeat(np.arange(self.n), n_cols), np.tile(np.arange(n_cols), self.n),
                np.full(self.n * n_cols, 1.0 / n_cols))

    def _table_T(self, t: A.Table) -> Entries:
        states = self.space.states
        if t.kind == "identity":
            return np.arange(self.n), states.copy(), np.ones(self.n)
        if t.kind == "uniform":
            return self._uniform_rows(self.space.n_total, "the transition table")
        return self._at_states(self._const_entries(t, self.space.n_total, "state"))

    # -- observations
    def observation(self, a: str) -> Entries:
        """The observations of action ``a`` over the evaluated states: entries ``(s', o,
        prob)``, an ``(s', o)`` given more than once to be summed in the order given."""
        self._for_action(a)
        decl = self.sk.action_decls.get(a)
        tables = [s for s in (decl.body if decl else ()) if isinstance(s, A.Table)
                  and s.which == "O"]
        if len(tables) > 1:
            raise self.ev.err(f"`O` is given twice for `{a}`", tables[1])
        if tables:
            return self._table_O(tables[0])
        targets = self.sk.observe_targets
        chosen = [i for i, o in enumerate(self.sk.observes) if a in targets.get(i, {})] or \
                 [i for i, o in enumerate(self.sk.observes) if not o.after]
        if len(chosen) > 1:
            raise self.ev.err(f"two `observe` blocks apply to `{a}`",
                              self.sk.observes[chosen[1]])
        if chosen:
            self._for_action(a, targets.get(chosen[0], {}).get(a))
            return self._observe(self.sk.observes[chosen[0]], a)
        if "O" in self.sk.tables:
            return self._table_O(self.sk.tables["O"])
        raise self.ev.err(f"no observation function for action `{a}`: add an `observe` block or "
                          f"`O = ...`", decl if decl is not None else self.sk.decl)

    def _table_O(self, t: A.Table) -> Entries:
        Z = len(self.sk.observations)
        states = self.space.states
        if t.kind == "uniform":
            return self._uniform_rows(Z, "the observation table")
        if t.kind == "identity":
            if Z != self.space.n_total:
                raise self.ev.err(f"`O = identity` needs one observation per state ({Z} "
                                  f"observations, {self.space.n_total} states)", t)
            return np.arange(self.n), states.copy(), np.ones(self.n)
        return self._at_states(self._const_entries(t, Z, "observation"))

    def _observe(self, block: A.Observe, a: str) -> Entries:
        done = np.zeros(self.n, dtype=bool)
        osc = replace(self.sc, observations=self.obs_index, where="an observation")
        errors: list[Diagnostic] = []
        parts: list[Entries] = []
        count = 0
        for case in block.cases:
            # Each case is checked even after an error in an earlier one: their errors are
            # independent, and all of them are reported.
            try:
                g = np.ones(self.n, dtype=bool) if case.guard is None else \
                    self._bool_mask(case.guard, osc, "the guard of `when`")
                take = g & ~done
                parts.append(self._obs_outcome(case.outcome, osc, take, a))
            except SciltlError as e:
                errors.extend(e.diagnostics)
                continue
            done |= take
            count += parts[-1][0].size
            problem = entries_problem(count, "the observation table")
            if problem is not None:     # entries as given, before equal ones are merged
                raise SciltlError(f"in model `{self.sk.name}`, {problem}",
                                  self.sk.decl.name_span)
        if errors:
            raise SciltlError(errors)
        if not done.all() and not self.probe:
            k = int(np.flatnonzero(~done)[0])
            raise self.ev.err(f"no case of this `observe` applies to state {self.space.name(k)}"
                              f" (add `otherwise => ...`)", block)
        return _concat(parts)

    def _obs_outcome(self, ch, sc: Scope, live: np.ndarray, a: str) -> Entries:
        """The entries of one case's outcome in the states ``live`` (those the case takes),
        alternative by alternative: a state's observation given twice is summed in this order,
        as the dense table accumulated it."""
        Z = len(self.sk.observations)
        rows = np.arange(self.n)
        parts: list[Entries] = []
        if isinstance(ch, (A.UniformChoice, A.WeightedChoice)):
            alts = self._weights(ch, sc, live, f"(an observation after `{a}`)",
                                 lambda e: self.ev.ev(e, sc))
        else:
            alts = [(np.ones(self.n), self.ev.ev(ch, sc), ch)]
        for weight, v, node in alts:
            if self.sk.obs_lo is not None and v.kind == "int":
                # An integer observation: its value, checked against the declared range.
                idx = np.broadcast_to(np.asarray(v.data, dtype=np.int64) - self.sk.obs_lo,
                                      (self.n,))
                off = np.flatnonzero((weight > 0) & live & ((idx < 0) | (idx >= Z)))
                if off.size:
                    k = int(off[0])
                    raise self.ev.err(f"observation {int(idx[k]) + self.sk.obs_lo} is outside "
                                      f"`observations range` ({self.sk.observations[0]}.."
                                      f"{self.sk.observations[-1]}) in state "
                                      f"{self.space.name(k)}", node)
            else:
                self.ev.expect(v, ("obs",), node, "an observation outcome")
                idx = np.broadcast_to(np.asarray(v.data, dtype=np.int64), (self.n,))
            # A zero adds nothing to a sum that starts at 0.0: only the others are kept.
            keep = live & (weight != 0)
            parts.append((rows[keep], idx[keep], np.broadcast_to(weight, (self.n,))[keep]))
        return _concat(parts)


def _concat(parts: list[Entries]) -> Entries:
    """Entries one after the other."""
    if not parts:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
    return (np.concatenate([q[0] for q in parts]), np.concatenate([q[1] for q in parts]),
            np.concatenate([q[2] for q in parts]))


def build_model(sk: ModelSkeleton, ev: Evaluator, sc: Scope) -> Model:
    """Check the model on a probe state, then enumerate it and build the arrays.

    A model declared ``pomdp NAME reachable { ... }`` keeps only the states reachable from the
    initial distribution, found breadth-first without enumerating the product."""
    bag = DiagnosticBag()
    probe_space = StateSpace(sk, np.zeros(1, dtype=np.int64))
    _run(_Builder(sk, probe_space, ev, sc, bag, probe=True), sk, bag)
    bag.raise_if_any()
    states = _reachable(sk, ev, sc, bag) if sk.decl.reachable else None
    bag.raise_if_any()
    n = sk.n_states if states is None else int(states.size)
    too_big = size_problem(n, len(sk.actions), len(sk.observations))
    if too_big is not None:     # before the (A, S) availability and row pointers
        raise SciltlError(f"model `{sk.name}` has {too_big}", sk.decl.name_span)
    space = StateSpace(sk, states)
    b = _Builder(sk, space, ev, sc, bag, probe=False)
    model = _run(b, sk, bag)
    bag.raise_if_any()
    assert model is not None
    return model


def _init_candidates(sk: ModelSkeleton, ev: Evaluator, sc: Scope, bag: DiagnosticBag) -> np.ndarray:
    """Global numbers of the states the initial distribution may put mass on."""
    space = StateSpace(sk, np.zeros(1, dtype=np.int64))
    b = _Builder(sk, space, ev, sc, bag, probe=True)
    item = sk.inits[0] if sk.inits else None
    if isinstance(item, A.InitWeights):
        return np.array(sorted(s for s, _, _ in b.init_keys(item)), dtype=np.int64)
    csc = replace(sc, vars=None, where="a variable's initial value")
    grids = []
    for i, v in enumerate(sk.vars):
        if v.init is None:
            grids.append(np.arange(v.size, dtype=np.int64))
        else:
            val = ev.ev(v.init, csc)
            pos = space.to_index(i, val, v.init, ev, "as an initial value", np.ones(1, bool))
            grids.append(np.asarray(pos[:1], dtype=np.int64))
    count = int(np.prod([g.size for g in grids], dtype=np.float64))
    if count > MAX_STATES:
        raise ev.err(f"the initial distribution ranges over {count} states, more than the limit "
                     f"of {MAX_STATES}", item if item is not None else sk.decl)
    out = np.zeros(1, dtype=np.int64)
    for g, stride in zip(grids, space.strides):
        out = (out[:, None] + g[None, :] * stride).ravel()
    return np.sort(out)


def _reachable(sk: ModelSkeleton, ev: Evaluator, sc: Scope, bag: DiagnosticBag) -> np.ndarray:
    """The states reachable from the initial support under any actions, sorted."""
    try:
        cands = _init_candidates(sk, ev, sc, bag)
        b = _Builder(sk, StateSpace(sk, cands), ev, sc, bag, probe=False)
        init = b.init()
    except SciltlError as e:
        bag.extend(e)
        return np.zeros(0, dtype=np.int64)
    seen = np.unique(cands[init > 0])
    frontier = seen
    while frontier.size:
        b = _Builder(sk, StateSpace(sk, frontier), ev, sc, bag, probe=False)
        succ = []
        for a in sk.actions:
            try:
                (_, nxt, _), _ = b.transitions(a)
            except SciltlError as e:
                bag.extend(e)
                return seen
            succ.append(nxt)
        new = np.setdiff1d(np.unique(np.concatenate(succ)), seen, assume_unique=True)
        seen = np.union1d(seen, new)
        if seen.size > MAX_STATES:
            bag.error(f"model `{sk.name}` has more than {MAX_STATES} reachable states",
                      sk.decl.name_span)
            return seen
        frontier = new
    return seen


def _run(b: _Builder, sk: ModelSkeleton, bag: DiagnosticBag) -> Optional[Model]:
    S = b.n
    A_ = len(sk.actions)
    init = None
    try:
        init = b.init()
    except SciltlError as e:
        bag.extend(e)
    indptr = np.zeros((A_, S + 1), dtype=np.int64)
    T_idx: list[np.ndarray] = []
    T_p: list[np.ndarray] = []
    O_indptr = np.zeros((A_, S + 1), dtype=np.int64)
    O_idx: list[np.ndarray] = []
    O_p: list[np.ndarray] = []
    t_total = o_total = 0      # stored entries so far, checked against MAX_NONZEROS
    avail = np.ones((A_, S), dtype=bool)
    for ai, a in enumerate(sk.actions):
        try:
            (rows, cols, ps), live = b.transitions(a)
            avail[ai] = live
            ncol = sk.n_states
            if not b.probe and S != sk.n_states:   # reachable states only: renumber
                # First, so the key below is rows * S + local (< 2**44): with the product's
                # numbers, rows * n_states overflowed int64 past 2**41 combinations.
                local = np.searchsorted(b.space.states, cols)
                if np.any(local >= S) or np.any(b.space.states[np.minimum(local, S - 1)] != cols):
                    raise AssertionError("a successor outside the reachable states")
                cols, ncol = local, S
            key = rows * ncol + cols
            del rows, cols
            uniq, inv = np.unique(key, return_inverse=True)
            del key
            problem = entries_problem(t_total + uniq.size)
            if problem is not None:     # stored entries, all actions together
                raise SciltlError(f"in model `{sk.name}`, {problem}", sk.decl.name_span)
            probs = np.bincount(inv, weights=ps)
            del inv, ps
            r = uniq // ncol
            indptr[ai, 1:] = np.cumsum(np.bincount(r, minlength=S))
            nxt = uniq % ncol
            del uniq
            T_idx.append(nxt.astype(np.int32))
            T_p.append(probs)
            t_total += probs.size
            if not b.probe:
                sums = np.bincount(r, weights=probs, minlength=S)
                bad = live & (np.abs(sums - 1.0) > ROW_TOL)
                if bad.any():
                    k = int(np.flatnonzero(bad)[0])
                    decl = sk.action_decls.get(a, sk.decl)
                    raise b.ev.err(f"the transition probabilities of `{a}` sum to "
                                   f"{sums[k]:.12g}, not 1, in state {b.space.name(k)}", decl)
            del r
        except SciltlError as e:
            bag.extend(e)
            continue
        try:
            o_rows, o_obs, o_ps = b.observation(a)
            ptr, ix, op = csr_rows(1, S, np.zeros(o_rows.size, np.int64), o_rows, o_obs, o_ps)
            del o_rows, o_obs, o_ps
            problem = entries_problem(o_total + ix[0].size, "the observation table")
            if problem is not None:     # stored entries, all actions together
                raise SciltlError(f"in model `{sk.name}`, {problem}", sk.decl.name_span)
            O_indptr[ai] = ptr[0]
            O_idx.append(ix[0])
            O_p.append(op[0])
            o_total += ix[0].size
        except SciltlError as e:
            bag.extend(e)
    if b.probe:
        # A block whose `observe after` names no action of the model is never used, but its
        # own errors are independent of that one and reported with it.
        for bi, block in enumerate(sk.observes):
            if block.after and not sk.observe_targets.get(bi):
                try:
                    b._for_action("")
                    b._observe(block, block.after[0])
                except SciltlError as e:
                    bag.extend(e)
    if bag or b.probe or init is None:    # init is None only with its error in the bag
        return None
    names = tuple(v.name for v in sk.vars)
    domains = tuple(tuple(v.labels) for v in sk.vars)
    values = np.stack([i.astype(np.int32) for i in b.space.idx], axis=1)
    return Model(sk.name, names, domains, values, tuple(sk.actions), tuple(sk.observations),
                 indptr, T_idx, T_p, O_indptr, O_idx, O_p, init,
                 avail if not avail.all() else None,
                 meta={"source": "inline", "explicit": sk.explicit,
                       "product_states": sk.n_states})
