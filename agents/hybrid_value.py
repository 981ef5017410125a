"""Model-based value features for the hybrid chooser, computed causally at the decision step k = 1.

The ``ppo_hybrid`` chooser (:mod:`agents.hybrid_train`) sees the others' mean gaps z_0 − x̂_0 and
z_1 − x̂_1 and must learn, from rewards alone, in which rare episodes heading for another target pays.
At N = 5 the attainable gain is almost all such switches, in a few % of episodes, and the chooser
never learns them. ``ppo_hybrid_value`` gives it what a causal deviator can *compute* from what it
observes and from the game's model (a learner with model-based value features, like the
:class:`~agents.deviators.EquilibriumFeatures` form of the whole-control learners):

1. **The others' mean path, predicted.** Every other agent plays the equilibrium law (eq. (8) eq:ctr) of its
   basin, x_k = Φ_k x_0 + g^j_k (:attr:`~equilibrium.result.Equilibrium.closed_loop_affine`), so their
   mean is z_k = Φ_k z_0 + Σ_j π_j g^j_k with π the others' split between the targets (Σ_j π_j = 1,
   g^j_0 = 0). From z_0 and z_1 = Φ_1 z_0 + Σ_j π_j g^j_1,

       Σ_{j ≥ 1} π_j (g^j_1 − g^0_1) = z_1 − Φ_1 z_0 − g^0_1,

   n equations in the l − 1 unknowns π_1 … π_{l−1}: solved by least squares (the pseudo-inverse of
   G = [g^j_1 − g^0_1]_{j≥1}, n × (l − 1)). The split is identified when rank G = l − 1, and then the
   predicted path equals the realized one (the others do not react to the deviator): ``paper_binary``
   (n = 2, l = 2, rank 1). Otherwise the minimum-norm split is a prediction, not the truth:
   ``paper_three_targets`` has m = 1, so g^j_1 = −Bd k^j_0 all lie along Bd and rank G = 1 < 2 (the
   predicted target costs are then within ≈ 0.5 % of the hindsight ones on 256 sampled episodes).
   z_k = (N x̄_k − x_k)/(N − 1) is computed from the observed x̄_k and the own state x_k.
2. **The cost-to-go of each target against that path.** J^j = the cost of "the equilibrium control
   at k = 0, then the best response towards p_j from k = 1 on, tracking the predicted path": the
   oracle's one-step ceiling (:func:`equilibrium.oracle.deviator_ceiling`, ``ceiling_target_costs``)
   evaluated on the *predicted* others' path and the deviator's own equilibrium trajectory (a function
   of its x_0, :meth:`~equilibrium.result.Equilibrium.rollout`); no second Riccati recursion.
3. **Normalized.** With c the equilibrium target and s = 10⁻³ |J^c| (a relative scale: the
   differences are per-mille of the cost),

       φ_j = symlog((J^c − J^j) / s),   ι_j = 1[J^j < J^c],   symlog(y) = sign(y) log(1 + |y|),

   2 l features (φ_c = 0, ι_c = 0): φ_j > 0 iff target j is predicted to beat the best correction of
   c. The chooser still *learns* the decision (PPO over target scores, stay bias β).

Causality: :func:`value_costs` takes only (x_0, x_1, x̄_0, x̄_1), the equilibrium target (the
deviator's own policy), N and the model; never the realized future x̄_{k≥2}, the others' states or the
oracle's hindsight answer. When the split is identified the features equal the hindsight ceiling's
target costs, because the model predicts that future exactly (tested against the oracle on the realized
path); the prediction is the model's, not the future's.
"""

from __future__ import annotations

import numpy as np

__all__ = ["predicted_others_mean", "value_costs", "value_features", "value_features_size"]


def value_features_size(l: int) -> int:
    """Number of value features (2 l: φ and ι of the module docstring)."""
    return 2 * l


def predicted_others_mean(equilibrium, z0: np.ndarray, z1: np.ndarray) -> np.ndarray:
    """(K+1, B, n) the others' mean path z_k predicted from z_0, z_1 (B, n) (module docstring, step 1)."""
    Phi, off = equilibrium.closed_loop_affine
    Phi, g = Phi[0, 0], off[0]                                  # (K+1, n, n), (l, K+1, n)
    z0, z1 = np.atleast_2d(np.asarray(z0, np.float64)), np.atleast_2d(np.asarray(z1, np.float64))
    base = np.einsum("kij,bj->kbi", Phi, z0) + g[0][:, None, :]  # Φ_k z_0 + g^0_k
    if g.shape[0] == 1:
        return base
    G1 = (g[1:, 1] - g[0, 1]).T                                  # (n, l−1)
    r = z1 - z0 @ Phi[1].T - g[0, 1]
    pi = r @ np.linalg.pinv(G1).T                                # (B, l−1)
    return base + np.einsum("bj,jki->kbi", pi, g[1:] - g[0][None])


def value_costs(game, equilibrium, *, n_agents: int, x0, x1, xbar0, xbar1, eq_target) -> np.ndarray:
    """(B, l) J^j, the one-step-ceiling cost of each target against the predicted others' path.

    Args (B episodes): x0, x1 (B, n) the deviator's own states at k = 0, 1; xbar0, xbar1 (B, n) the
    observed population means; eq_target (B,) its equilibrium target; n_agents N.
    """
    from equilibrium.oracle import deviator_ceiling

    N = int(n_agents)
    x0, x1 = np.atleast_2d(np.asarray(x0, np.float64)), np.atleast_2d(np.asarray(x1, np.float64))
    xbar0, xbar1 = np.atleast_2d(np.asarray(xbar0, np.float64)), np.atleast_2d(np.asarray(xbar1, np.float64))
    z0, z1 = (N * xbar0 - x0) / (N - 1), (N * xbar1 - x1) / (N - 1)
    z = predicted_others_mean(equilibrium, z0, z1)
    X, U = equilibrium.rollout(x0, choice=np.asarray(eq_target, dtype=np.int64))
    return deviator_ceiling(game, X, U, (N - 1) * z, N, commit_steps=1).ceiling_target_costs


def value_features(costs: np.ndarray, eq_target: np.ndarray) -> np.ndarray:
    """(B, 2 l) float32 [φ, ι] of the target costs ``costs`` (B, l) (module docstring, step 3)."""
    costs = np.asarray(costs, np.float64)
    rows = np.arange(costs.shape[0])
    jc = costs[rows, np.asarray(eq_target)]
    d = jc[:, None] - costs
    s = 1e-3 * np.abs(jc)[:, None] + np.finfo(np.float64).tiny
    phi = np.sign(d) * np.log1p(np.abs(d) / s)
    return np.concatenate([phi, (d > 0).astype(np.float64)], axis=1).astype(np.float32)
