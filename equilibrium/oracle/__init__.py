"""Exact ε-Nash oracle (package): every agent's best unilateral deviation in the finite-N discrete game.

Theorem 9 (``theorem:nash``) states that the MFG strategies u*_i (eq. (8) eq:ctr) are an ε_N-Nash equilibrium
with ε_N → 0 but gives no number. This module computes, for every agent i of a finite population,

    ε_i = J_i(u_i*, u_{−i}) − min_{u_i} J_i(u_i, u_{−i})  ≥ 0,

exactly, in the discrete game of docs/conventions.md §1 (the costs of ``Game.cost``).

Mathematics (docs/conventions.md §1, "Unilateral deviation")
---------------------------------------------------
When the other N − 1 agents play fixed policies whose trajectories x_j (j ≠ i) do not depend on
agent i (the MFG feedback laws u_j = −K_k x_j − k_k^{c_j} of eq. (8) eq:ctr are such policies: they
react only to their own state), the realized mean is x̄_k = (x_{i,k} + (N − 1) z_{i,k}) / N with
z_i the mean of the others, so

    x_i − x̄ = (1 − 1/N)(x_i − z_i),        z_{i,k} = (N x̄_k − x_{i,k}) / (N − 1),

where x̄ and x_i are the realized mean and agent i's own trajectory when everybody plays the given
policies (z_i does not change when i deviates). Agent i's cost is then the tracking cost
(Lemma 1 (``lemma: tracking``)) of the path z_i with running weight q' = q (1 − 1/N)² (r and M
unchanged), and its best response is the best of l tracking problems, one per terminal target
(ties → lowest index, Assumption ``assum-rule``). With Q' = q' dt the discrete value function is
V^j_k(x) = ½ xᵀΓ'_k x + β'^jᵀ_k x + δ'^j_k (``riccati`` module, eq. (6a) eq:abd-1–eq. (6c) eq:abd-3 with q → q'):

    Γ', K', Acl', W', S'   one Riccati recursion with weight Q', shared by all agents and targets;
    β'^j_k = b^j_k + c_{i,k},  b^j_K = −M p_j,  b^j_k = Acl'ᵀ_k b^j_{k+1}       (target part),
                               c_{i,K} = 0,     c_{i,k} = −Q' z_{i,k} + Acl'ᵀ_k c_{i,k+1}  (agent part),
    δ'^j_k = d^j_k + e_{i,k} + f^j_{i,k},
        d^j_k = d^j_{k+1} − ½ b^jᵀ_{k+1} W'_k b^j_{k+1},                  d^j_K = M/2 |p_j|²,
        e_{i,k} = e_{i,k+1} + Q'/2 |z_{i,k}|² − ½ cᵀ_{i,k+1} W'_k c_{i,k+1},   e_{i,K} = 0,
        f^j_{i,k} = f^j_{i,k+1} − b^jᵀ_{k+1} W'_k c_{i,k+1},                 f^j_{i,K} = 0.

The best-response cost is min_j V^j_0(x_{i,0}). Everything is vectorized over agents: one backward
sweep over k carries (N, n) and (N, l) arrays, O(N K n (n + l)) time, no per-agent Riccati solve.

The gap itself is computed as a sum of non-negative terms, accurate even when ε_i is tiny. Let
j_T be the target the given trajectory ends nearest to; by completing the square at every step,

    J_i(given) − V^{j_T}_0(x_{i,0}) = Σ_k ½ (u_{i,k} − μ_{i,k})ᵀ S'_k (u_{i,k} − μ_{i,k}),
        μ_{i,k} = −K'_k x_{i,k} − S'_k⁻¹ Bdᵀ β'^{j_T}_{i,k+1},      S'_k = r dt I + Bdᵀ Γ'_{k+1} Bd,

so ε_i = Σ_k ½ |L'ᵀ_k (u_{i,k} − μ_{i,k})|² + (V^{j_T}_0 − min_j V^j_0) ≥ 0 (L'_k the Cholesky factor
of S'_k). ``equilibrium_cost`` is ``Game.cost`` of the given joint trajectory (the single source
of truth for costs); it equals ``best_response_cost + eps`` up to rounding.

Nonuniform populations (section 5)
----------------------------------
For a :class:`~equilibrium.nonuniform.NonuniformGame` agent i has a type θ_i = (A_θ, B_θ, M_θ1 … M_θl)
(``agent_types``). The reduction above is unchanged (the others' trajectories do not depend on i),
but agent i's tracking problem uses its own (Ad_θ, Bd_θ) and the terminal weight M_θj of target j,
so Γ', K', Acl', W', S' are solved once per type and *distinct* value of M_θj (``deviation_gains``),
and both the target parts b^j, d^j and the agent part c_i, e_i, f^j_i are computed in the recursion
of target j's group (c_i depends on j through Acl'). The sweep loops over (type, distinct M) groups
and masks agents; j_T (the target the given trajectory pays) is argmin_j M_θj |x_{i,K} − p_j|², and
ε_i = Σ_k ½|L'ᵀ_k (u_{i,k} − μ_{i,k})|² (in j_T's group) + V^{j_T}_0 − min_j V^j_0 ≥ 0 as before. The
interim expectations use x_k = Φ_j^θ(k) x_0 + o_j^θ(k) per type and quadric basin with the basin
statistics of ``NonuniformGame.basin_statistics`` (see :func:`interim_exploitability`).

Scope and exactness
-------------------
* Known initial states (section 3, or a sampled X0 with the others playing a Gaussian
  equilibrium's laws): :func:`best_responses` / :func:`exploitability` are exact (ex post: agent i
  knows X0, hence the others' whole trajectories).
* Others playing *any* fixed policies, given as trajectories (X, U): exact if the others'
  trajectories do not depend on agent i (open-loop policies, or feedback on their own state
  only). For policies that react to the realized mean x̄ (which contains agent i), a deviation of
  i moves x̄ by O(1/N) and the others react; the value computed here holds their trajectories
  fixed, so it is the first-order exploitability, accurate to O(1/N) relative to the true one.
* Interim (section 4: agent i knows its own x_{i,0} and P0, not the others' states):
  :func:`interim_exploitability`. Agent i's plan cannot depend on the others' draws, and its cost is
  quadratic in x̄, so E[J_i] = tracking cost of the *expected* others' mean m_k = E z_k with weight
  q' + Q'/2 Σ_k tr Cov(z_k), and the second term does not depend on agent i's plan. Hence the
  interim best response and the interim ε are exact closed forms in m. For others playing the
  equilibrium laws from i.i.d. Gaussian (or Gaussian-mixture) initial states,
  m_k = Φ_k μ0 + Σ_j P_j g^j_k (x_k = Φ_k x_0 + g^{c(x_0)}_k along the equilibrium closed loop) with
  the basin probabilities P_j computed exactly (Gaussian polytope probabilities), and the variance
  term from the basin first moments: exact up to the polytope-probability accuracy, no Monte Carlo.
  :func:`interim_monte_carlo` estimates the same expectations by sampling the others' initial
  states (common random numbers for both plans), with standard errors; it is the independent check
  of the closed form.
"""

from .ceiling import CeilingResult, deviator_ceiling, one_step_ceiling
from .episodes import deviator_best_responses, population_sum_paths
from .gains import DeviationGains, deviation_gains
from .interim import interim_exploitability
from .monte_carlo import InterimEstimate, interim_monte_carlo
from .policy import (
    AffineFeedbackPolicy,
    ExpectedPolicyExploitability,
    PolicyExploitability,
    expected_policy_exploitability,
    exploitability,
    policy_best_responses,
    policy_rollout,
)
from .realized import best_responses
from .sweep import ExploitabilityResult

__all__ = [
    "AffineFeedbackPolicy",
    "CeilingResult",
    "DeviationGains",
    "ExpectedPolicyExploitability",
    "ExploitabilityResult",
    "InterimEstimate",
    "PolicyExploitability",
    "best_responses",
    "deviation_gains",
    "deviator_best_responses",
    "deviator_ceiling",
    "expected_policy_exploitability",
    "exploitability",
    "interim_exploitability",
    "interim_monte_carlo",
    "one_step_ceiling",
    "policy_best_responses",
    "policy_rollout",
    "population_sum_paths",
]
