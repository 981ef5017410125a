"""The arithmetic of the deviation learners' forms, for one episode (B = 1) or B episodes at once.

Used by the single-env wrappers of :mod:`agents.deviators` (``ResidualAction``, ``EquilibriumFeatures``,
``PotentialShaping``), by their vectorized counterparts in :mod:`agents.vector`, and by
``agents.shared.SharedShaping``: one place for each formula. ``mfg`` is a
:class:`~agents.policies.LinearFeedbackPolicy` (an ``MFGPolicy`` of the equilibrium, or ``NoSocialPolicy``)
whose gains K_k, feedforwards k_k^j and value functions V_k^j(x) = ½xᵀΓ_k x + β_k^jᵀx + δ_k^j are used
(eq:ctr, Lemma ``lemma: tracking``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["RESIDUAL_BASES", "closed_loop_control", "target_features", "value_potential"]

RESIDUAL_BASES = ("feedback", "closed_loop", "nominal")
"""The base actions of the residual form (``agents.deviators.ResidualAction``)."""


def closed_loop_control(mfg, k: int, X: np.ndarray) -> np.ndarray:
    """(B, m) u = −K_k x − k_k^{j*}, j* = argmin_j V_k^j(x): the equilibrium feedback with the target re-chosen
    at step k (``ResidualAction``'s "closed_loop" base; X (B, n), k clamped to K − 1)."""
    k = min(int(k), mfg.game.steps - 1)
    j = np.argmin(mfg.values(k, X), axis=1)
    return -X @ mfg.gains[k].T - mfg.feedforward[k, j]


def value_potential(mfg, k: int, X: np.ndarray) -> np.ndarray:
    """(B,) Φ_k(x) = −min_j V_k^j(x), Φ_K ≡ 0, with the value functions V of a
    :class:`~agents.policies.LinearFeedbackPolicy` ``mfg`` (the potential of ``PotentialShaping`` and of
    ``agents.shared.SharedShaping``; X (B, n))."""
    if k >= mfg.game.steps:
        return np.zeros(X.shape[0])
    return -np.min(mfg.values(k, X), axis=1)


def target_features(mfg, k: int, X: np.ndarray, action_scale) -> np.ndarray:
    """(B, l m) the equilibrium feedback towards every target, (−K_k x − k_k^j) / b (``EquilibriumFeatures``)."""
    k = min(int(k), mfg.game.steps - 1)
    u = -(X @ mfg.gains[k].T)[:, None, :] - mfg.feedforward[k][None]  # (B, l, m)
    return (u / action_scale).reshape(X.shape[0], -1)
