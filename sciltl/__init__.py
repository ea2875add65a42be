"""sciltl: co-safe linear-inequality LTL over POMDP beliefs.

The public face. Names are loaded on first use, so ``import sciltl`` stays cheap (no numba, no
compiler) and the modules below can import ``sciltl.errors`` without pulling the rest in::

    import sciltl
    spec = sciltl.compile_file("examples/drone.sciltl")
    ctl = sciltl.controller(spec, sims=2000, seed=0)
"""
from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from sciltl._version import __version__
from sciltl.errors import SciltlError

if TYPE_CHECKING:
    from sciltl.api import controller, solve_file, solve_spec
    from sciltl.compiler.frontend import CompiledSpec, compile_file, compile_text
    from sciltl.core.dfa import DFA
    from sciltl.experiments.executors import run_experiment
    from sciltl.formats import load_model
    from sciltl.runtime.controller import Controller
    from sciltl.runtime.exact.solve import solve
    from sciltl.runtime.limits import MCTSSettings
    from sciltl.runtime.product import Outcome

_WHERE = {
    "compile_file": "sciltl.compiler.frontend",
    "compile_text": "sciltl.compiler.frontend",
    "CompiledSpec": "sciltl.compiler.frontend",
    "load_model": "sciltl.formats",
    "Controller": "sciltl.runtime.controller",
    "MCTSSettings": "sciltl.runtime.limits",
    "Outcome": "sciltl.runtime.product",
    "DFA": "sciltl.core.dfa",
    "solve": "sciltl.runtime.exact.solve",
    "run_experiment": "sciltl.experiments.executors",
    "controller": "sciltl.api",
    "solve_file": "sciltl.api",
    "solve_spec": "sciltl.api",
}

__all__ = ["__version__", "SciltlError", "compile_file", "compile_text", "CompiledSpec",
           "load_model", "Controller", "MCTSSettings", "solve", "run_experiment", "controller",
           "solve_file", "solve_spec", "Outcome", "DFA"]


def __getattr__(name: str) -> Any:
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module 'sciltl' has no attribute {name!r}")
    value = getattr(importlib.import_module(where), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
