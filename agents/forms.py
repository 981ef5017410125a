"""The arithmetic of the deviation learners' forms, for one episode (B = 1) or B episodes at once.

Used by the single-env wrappers of :mod:`agents.deviators` (``ResidualAction``, ``EquilibriumFeatures``,
``PotentialShaping``), by their vectorized counterparts in :mod:`agents.vector`, and by
``agents.shared.SharedShaping``: one place for each formula. ``mfg`` is a
:class:`~agents.policies.TrackingPolicy` (an ``MFGPolicy`` of the equilibrium, or ``NoSocialPolicy``)
whose tracking controls −K_k^θ x − k_k^{θ j} and value functions V_k^{θ j}(x) = ½xᵀΓ_k^{θ j}x + β_k^{θ j}ᵀx + δ_k^{θ j}
are used
(eq. (8) eq:ctr, Lemma 1 (``lemma: tracking``)).
"""

from __future__ import annotations

import numpy as np

__all__ = ["RESIDUAL_BASES", "closed_loop_control", "target_features", "value_potential"]

RESIDUAL_BASES = ("feedback", "closed_loop", "nominal")
"""The base actions of the residual form (``agents.deviators.ResidualAction``)."""


def closed_loop_control(mfg, k: int, X: np.ndarray, *, agent_types=None) -> np.ndarray:
    """(B, m) u = −K_k^θ x − k_k^{θ, j*}, j* = argmin_j V_k^{θ j}(x): the equilibrium feedback with the target
    re-chosen at step k (``ResidualAction``'s "closed_loop" base; X (B, n), k clamped to K − 1; ``agent_types``
    (B,) the rows' types θ, default those of ``mfg``)."""
    k = min(int(k), mfg.game.steps - 1)
    j = np.argmin(mfg.values(k, X, agent_types=agent_types), axis=1)
    U = mfg.target_controls(k, X, agent_types=agent_types)  # (B, l, m)
    return U[np.arange(U.shape[0]), j]


def value_potential(mfg, k: int, X: np.ndarray, *, agent_types=None) -> np.ndarray:
    """(B,) Φ_k(x) = −min_j V_k^{θ j}(x), Φ_K ≡ 0, with the value functions V of a
    :class:`~agents.policies.TrackingPolicy` ``mfg`` (the potential of ``PotentialShaping`` and of
    ``agents.shared.SharedShaping``; X (B, n), ``agent_types`` (B,))."""
    if k >= mfg.game.steps:
        return np.zeros(X.shape[0])
    phi = mfg.values(k, X, agent_types=agent_types).min(axis=1)
    return np.negative(phi, out=phi)


def target_features(mfg, k: int, X: np.ndarray, action_scale, *, agent_types=None) -> np.ndarray:
    """(B, l m) the equilibrium feedback towards every target, (−K_k^θ x − k_k^{θ j}) / b (``EquilibriumFeatures``)."""
    u = mfg.target_controls(k, X, agent_types=agent_types)  # (B, l, m), k clamped to K − 1
    return (u / action_scale).reshape(X.shape[0], -1)
