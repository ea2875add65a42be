"""One-call helpers over the compiler and the runtime (the public face re-exports them)."""
from __future__ import annotations

import math
from typing import Any

from sciltl.compiler.frontend import CompiledSpec, compile_file
from sciltl.runtime.controller import Controller
from sciltl.runtime.exact.solve import (DEFAULT_MAX_NODES, DEFAULT_PRECISION, SolveResult,
                                        parse_horizon, solve)
from sciltl.runtime.limits import MCTSSettings


def solve_file(path: str, spec: str | None = None, horizon: int | None | str = 10,
               sets: dict[str, str] | None = None, model_path: str | None = None,
               precision: float = DEFAULT_PRECISION,
               max_nodes: int = DEFAULT_MAX_NODES,
               model_consts: dict[str, str] | None = None) -> SolveResult:
    """Compile ``path``'s spec (the first by default) and solve it (``horizon``: steps, or
    None / ``"inf"`` for the infinite horizon); ``model_consts`` define a PRISM model's
    constants, as ``--const`` does."""
    if isinstance(horizon, str):
        horizon = parse_horizon(horizon)
    elif horizon is not None and isinstance(horizon, float) and math.isinf(horizon):
        horizon = None
    c = compile_file(path, spec=spec, sets=sets, model_path=model_path,
                     model_consts=model_consts)
    return solve_spec(c, horizon, precision=precision, max_nodes=max_nodes)


def controller(spec: CompiledSpec, seed: int = 0, settings: MCTSSettings | None = None,
               **options: Any) -> Controller:
    """An online controller for a compiled spec: ``options`` are ``MCTSSettings`` fields
    (``sims``, ``depth``, ``c``, ``rollout``, ...), read as synth reads its options
    (``MCTSSettings.of_options``: ``rollout="uniform", init="none"`` is Algorithm 1 exactly),
    or pass ``settings``."""
    s = settings if settings is not None else MCTSSettings.of_options(**options)
    if settings is not None and options:
        raise TypeError("give either settings or keyword options, not both")
    return Controller.from_settings(spec.program.model, spec.labeling, spec.dfa, s, seed=seed)


def solve_spec(spec: CompiledSpec, horizon: int | None = 10,
               precision: float = DEFAULT_PRECISION,
               max_nodes: int = DEFAULT_MAX_NODES) -> SolveResult:
    """The exact optimum ``V*_horizon`` of a compiled spec (``horizon=None``: unbounded)."""
    return solve(spec.program.model, spec.labeling, spec.dfa, horizon,
                 precision=precision, max_nodes=max_nodes)
