"""Dense references, straight from the definitions: what the tests compare the support-based
belief update and labeling against (SEMANTICS §3, §4)."""
from __future__ import annotations

import numpy as np

from sciltl.core.labels import Labeling, LinearAtom, holds
from sciltl.core.model import Model
from sciltl.errors import SciltlError
from sciltl.runtime.labeling_eval import eval_prop, letter_of


def dense_O(model: Model) -> np.ndarray:
    """The observation probabilities as one dense ``(A, S, Z)`` array: ``O[a, s', o]`` (for
    the tests' small models: it is ``A·S·Z`` floats)."""
    out = np.zeros((model.n_actions, model.n_states, model.n_obs))
    for a in range(model.n_actions):
        rows = np.repeat(np.arange(model.n_states), np.diff(model.O_indptr[a]))
        out[a, rows, model.O_indices[a]] = model.O_probs[a]
    return out


def update_dense(model: Model, b: np.ndarray, a: int, o: int) -> np.ndarray:
    """Reference dense update, straight from the formula of SEMANTICS §3 (for tests).

    Returns the posterior; raises ``SciltlError`` for an impossible observation like ``update``."""
    S = model.n_states
    T = np.zeros((S, S))
    indptr = model.T_indptr[a]
    for s in range(S):
        for k in range(indptr[s], indptr[s + 1]):
            T[s, model.T_indices[a][k]] += model.T_probs[a][k]
    unnorm = dense_O(model)[a, :, o] * (b @ T)
    z = unnorm.sum()
    if not z > 0.0:
        raise SciltlError(f"observation {model.observations[o]!r} is impossible after action "
                          f"{model.actions[a]!r}")
    return unnorm / z


def atom_values_dense(labeling: Labeling, b: np.ndarray) -> np.ndarray:
    """Every atom's left-hand side on the dense belief ``b``, from the atoms' definitions."""
    out = np.empty(len(labeling.atoms))
    for i, at in enumerate(labeling.atoms):
        idx = np.asarray(at.idx, dtype=np.int64)
        if isinstance(at, LinearAtom):
            out[i] = float(np.dot(np.asarray(at.coef, dtype=np.float64), b[idx]))
        elif idx.size == 0:
            out[i] = 0.0
        else:
            out[i] = float(b[idx].max() if at.kind == "max" else b[idx].min())
    return out


def letter_dense(labeling: Labeling, b: np.ndarray) -> int:
    """The letter ``L(b)`` of a dense belief, one atom and one proposition at a time."""
    v = atom_values_dense(labeling, b)
    truths = [holds(at.op, float(v[i]), float(at.c), labeling.eps)
              for i, at in enumerate(labeling.atoms)]
    return letter_of(np.array([eval_prop(e, truths) for e in labeling.props], dtype=bool))
