"""Exact finite-N exploitability of any population policy f(k, X, x̄) (learned or hand-written).

A *population policy* is a vectorized numpy callable

    U = f(k, X, xbar)        k: step 0 … K−1, X: (N, n) all states at step k,
                             xbar: (n,) the realized mean x̄_k = (1/N) Σ_i x_{i,k}, U: (N, m),

row i being agent i's control. Every agent plays it in the exact discrete game (``Game.step``;
per-type dynamics for a :class:`~equilibrium.nonuniform.NonuniformGame`, whose f knows the agents'
types, given here as ``agent_types=``). f is called with k = 0, 1, …, K − 1 in this order for every
rollout, so a stateful f (e.g. one that fixes each agent's target at k = 0) may reset at k = 0.
Row i must depend on (k, x_{i,k}, x̄_k) and agent i's type only (a decentralized policy, what
parameter sharing and mean-field learners produce).

Exploitability of agent i (ex post: X0 known; the discrete game of the :mod:`equilibrium.oracle`
module docstring)

    ε_i = J_i(f, f_{−i}) − inf_{u_i} J_i(u_i, f_{−i}).

* f ignores x̄ (detected by probing x̄ along the rollout — a stochastic f is then reported as
  observing it — or declared with ``observes_mean=False``): the others' trajectories do not
  depend on agent i, so the oracle (:func:`~equilibrium.oracle.best_responses` with
  ``trajectories=``) on the realized joint trajectory is **exact**.
* f observes x̄: a deviation of i moves x̄ by O(1/N) and the others react. Two values:
    - ``eps`` — the *first-order* value: the oracle with the others' trajectories held fixed
      (accurate to O(1/N) relative; neither a bound above nor below in general);
    - ``eps_lower`` — a *reaction-aware lower bound*: agent i plays the first-order best response
      (open loop, its controls u^BR_i) while the others keep playing f and react to the moved mean;
      that is a real unilateral deviation, so J_i(f) − J_i(u^BR_i, f_{−i} reacting) ≤ ε_i.
      It costs one population rollout per evaluated agent (O(A N K) for A agents).
  ``eps_lower`` ≤ ``eps`` + O(1/N) (the reaction moves agent i's cost by O(1/N)).

Expected exploitability under P0 (:func:`expected_policy_exploitability`): the mean over draws
X0 ~ P0 (i.i.d. rows; NonuniformGame: types drawn with the game's weights) of the per-draw
population mean ε, with a Student-t confidence interval. By E[min] ≤ min E it is an upper bound on
the interim ε of section 4 (where agent i knows only its own x_{i,0} and commits to a plan before
seeing the others' draws): the ex post deviator knows more.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import stats

from ..nonuniform import NonuniformGame
from .realized import best_responses
from .realized import exploitability as _exploitability_of_fixed_policies
from .sweep import EpsSummary, ExploitabilityResult

__all__ = [
    "AffineFeedbackPolicy",
    "ExpectedPolicyExploitability",
    "PolicyExploitability",
    "expected_policy_exploitability",
    "exploitability",
    "policy_best_responses",
    "policy_rollout",
]

PolicyFn = Callable[[int, np.ndarray, np.ndarray], np.ndarray]


# ---------------------------------------------------------------------------- an affine family
class AffineFeedbackPolicy:
    """u_{i,k} = −G_k x_{i,k} − L_k x̄_k − h_{i,k}: per-step affine feedback on the own state and the mean.

    The equilibrium laws u = −K_k x − k_k^{c_i} (eq. (8) eq:ctr; eq. (31) eq:ctrinit per type) are the case L = 0 with
    h_{i,k} = k_k^{c_i}: :meth:`from_equilibrium`.

    Args:
        gain: G, (K, m, n) shared by all agents, or (K, N, m, n) per agent.
        feedforward: h, (K, N, m) per agent, or (K, m) shared.
        mean_gain: L, optional (K, m, n) (None: the policy ignores x̄).
    """

    def __init__(self, gain, feedforward, mean_gain=None):
        G = np.asarray(gain, dtype=float)
        h = np.asarray(feedforward, dtype=float)
        if G.ndim not in (3, 4):
            raise ValueError(f"gain must have shape (K, m, n) or (K, N, m, n), got {G.shape}")
        K = G.shape[0]
        m, n = G.shape[-2:]
        if h.ndim == 2:
            h = h[:, None, :]
        if h.ndim != 3 or h.shape[0] != K or h.shape[2] != m:
            raise ValueError(f"feedforward must have shape ({K}, N, {m}) or ({K}, {m}), got {np.shape(feedforward)}")
        if G.ndim == 4 and h.shape[1] not in (1, G.shape[1]):
            raise ValueError(f"feedforward has {h.shape[1]} agents, gain has {G.shape[1]}")
        L = None
        if mean_gain is not None:
            L = np.asarray(mean_gain, dtype=float)
            if L.shape != (K, m, n):
                raise ValueError(f"mean_gain must have shape ({K}, {m}, {n}), got {L.shape}")
        for name, a in (("gain", G), ("feedforward", h), ("mean_gain", L)):
            if a is not None and not np.all(np.isfinite(a)):
                raise ValueError(f"{name} must be finite (no NaN or inf)")
        self.gain, self.feedforward, self.mean_gain = G, h, L

    @classmethod
    def from_equilibrium(cls, eq, X0, *, agent_types=None) -> AffineFeedbackPolicy:
        """The equilibrium's own feedback laws for the agents of X0 (targets c_i = ``eq.choice(X0)``;
        per-type gains of ``eq.typed_tracking`` in a NonuniformGame, the shared K_k otherwise)."""
        a = eq._types(agent_types, np.shape(X0)[0])
        ch = eq.choice(X0, agent_types=a)
        tt = eq.typed_tracking
        ff = np.swapaxes(tt.feedforward[a, :, ch], 0, 1)              # (K, N, m)
        if isinstance(eq.game, NonuniformGame):
            return cls(np.swapaxes(tt.gain[a, :, ch], 0, 1), ff)      # (K, N, m, n)
        return cls(eq.game.gains.K, ff)

    @property
    def observes_mean(self) -> bool:
        return self.mean_gain is not None

    def __call__(self, k: int, X: np.ndarray, xbar: np.ndarray) -> np.ndarray:
        G = self.gain[k]
        U = -(X @ G.T) if G.ndim == 2 else -np.einsum("nij,nj->ni", G, X)
        U -= self.feedforward[k]
        if self.mean_gain is not None:
            U -= self.mean_gain[k] @ xbar
        return U


# ---------------------------------------------------------------------------- rollout
def _types(game, agent_types, N: int) -> np.ndarray:
    """(N,) the agents' types (a uniform game is the one-type game: None or zeros)."""
    return game.check_agent_types(agent_types, N)


def _call(policy, k, X, xbar, N: int, m: int) -> np.ndarray:
    U = np.asarray(policy(k, X, xbar), dtype=float)
    if U.shape != (N, m):
        raise ValueError(f"policy(k, X, xbar) must return an (N, m) = ({N}, {m}) array, got shape {U.shape} at k = {k}")
    if not np.all(np.isfinite(U)):
        raise ValueError(f"policy(k, X, xbar) returned non-finite controls at k = {k}")
    return U


def _probe_direction(n: int) -> np.ndarray:
    v = np.cos(1.0 + np.arange(n))  # a fixed direction with no zero entry
    return v / np.linalg.norm(v)


def policy_rollout(game, policy: PolicyFn, X0, *, agent_types=None, detect_mean: bool = False):
    """Every agent plays ``policy`` from X0 (N, n) in the exact discrete game.

    Returns:
        X (K+1, N, n), U (K, N, m); with ``detect_mean`` also a bool: whether some output changed
        when x̄_k was moved (probe x̄_k + s v, s = 1e-3 (1 + |x̄_k|_∞), v a fixed unit vector).
    """
    if not callable(policy):
        raise TypeError(f"policy must be a callable f(k, X, xbar) -> U, got {type(policy).__name__}")
    X0 = game._check_states(X0)
    N = X0.shape[0]
    a = _types(game, agent_types, N)
    K, n, m = game.steps, game.n, game.m
    X = np.empty((K + 1, N, n))
    U = np.empty((K, N, m))
    X[0] = X0
    seen = False
    v = _probe_direction(n)
    for k in range(K):
        xbar = X[k].mean(axis=0)
        if detect_mean and not seen:
            probe = _call(policy, k, X[k], xbar + 1e-3 * (1.0 + np.abs(xbar).max()) * v, N, m)
        U[k] = _call(policy, k, X[k], xbar, N, m)
        if detect_mean and not seen:
            seen = not np.array_equal(probe, U[k])
        X[k + 1] = game.step(X[k], U[k], agent_types=a)
    return (X, U, seen) if detect_mean else (X, U)


# ---------------------------------------------------------------------------- result
@dataclass(frozen=True, eq=False)
class PolicyExploitability(EpsSummary):
    """Exploitability of a population policy on known initial states (module docstring).

    Attributes (N agents, A evaluated):
        agents: (A,) evaluated agent indices.
        eps: (A,) first-order ε_i (exact when ``exact``).
        realized_cost: (A,) J_i when everybody plays the policy.
        best_response_cost: (A,) the oracle's best-response cost (others' trajectories held fixed).
        eps_lower: (A,) reaction-aware lower bound (None if not computed; equals ``eps`` up to rounding
            when the policy ignores x̄).
        deviation_cost: (A,) J_i of the first-order best response re-simulated with the others
            reacting through f (None if not computed).
        observes_mean: whether f reacts to x̄.
        exact: ``eps`` is the exact ε (f ignores x̄).
        oracle: the :class:`ExploitabilityResult` of the trajectories form.
        states, controls: (K+1, N, n), (K, N, m) the joint rollout.
    """

    agents: np.ndarray
    eps: np.ndarray
    realized_cost: np.ndarray
    best_response_cost: np.ndarray
    eps_lower: np.ndarray | None
    deviation_cost: np.ndarray | None
    observes_mean: bool
    exact: bool
    oracle: ExploitabilityResult
    states: np.ndarray
    controls: np.ndarray

    @property
    def n_agents(self) -> int:
        return self.states.shape[1]

    @property
    def mean_cost(self) -> float:
        """Social cost: the mean realized J_i of the evaluated agents."""
        return float(np.mean(self.realized_cost))

    @property
    def mean_eps_lower(self) -> float:
        return float("nan") if self.eps_lower is None else float(np.mean(self.eps_lower))

    @property
    def max_eps_lower(self) -> float:
        return float("nan") if self.eps_lower is None else float(np.max(self.eps_lower))

    def __repr__(self) -> str:
        low = "" if self.eps_lower is None else f", mean_eps_lower={self.mean_eps_lower:.6g}"
        return (f"PolicyExploitability(N={self.n_agents}, exact={self.exact}, mean_cost={self.mean_cost:.6g}, "
                f"mean_eps={self.mean_eps:.6g}, max_eps={self.max_eps:.6g}{low})")


# ---------------------------------------------------------------------------- realized
def policy_best_responses(game, policy: PolicyFn, X0, *, agent_types=None, observes_mean: bool | None = None,
                          lower_bound: bool = True, agents=None) -> PolicyExploitability:
    """Exact (f ignores x̄) or first-order plus lower-bound (f observes x̄) ε of a population policy.

    Args:
        game: a :class:`~equilibrium.game.Game` or :class:`~equilibrium.nonuniform.NonuniformGame`.
        policy: f(k, X, xbar) -> U (module docstring).
        X0: (N, n) initial states.
        agent_types: NonuniformGame only: (N,) the agents' types (f must play them).
        observes_mean: whether f reacts to x̄; None: detected by probing x̄ along the rollout.
        lower_bound: compute the reaction-aware lower bound when f observes x̄ (one population
            rollout per evaluated agent).
        agents: indices of the agents to evaluate (default all).

    Returns:
        :class:`PolicyExploitability`.
    """
    if observes_mean is None:
        X, U, observes = policy_rollout(game, policy, X0, agent_types=agent_types, detect_mean=True)
    else:
        X, U = policy_rollout(game, policy, X0, agent_types=agent_types)
        observes = bool(observes_mean)
    kw = {"agent_types": agent_types} if isinstance(game, NonuniformGame) else {}
    want_lb = observes and lower_bound
    br = best_responses(game, trajectories=(X, U), agents=agents, return_trajectories=want_lb, **kw)
    eps_lower = dev_cost = None
    if want_lb:
        dev_cost = _reacting_costs(game, policy, X[0], br.agents, br.best_response_controls, agent_types)
        eps_lower = br.equilibrium_cost - dev_cost
    return PolicyExploitability(
        agents=br.agents, eps=br.eps, realized_cost=br.equilibrium_cost, best_response_cost=br.best_response_cost,
        eps_lower=eps_lower, deviation_cost=dev_cost, observes_mean=observes, exact=not observes, oracle=br,
        states=X, controls=U)


def _reacting_costs(game, policy, X0, agents, Ub, agent_types) -> np.ndarray:
    """J_i when agent i plays the open-loop controls Ub[:, a] (K, m) and the others play f, reacting
    to the realized mean (one rollout per evaluated agent: a loop over deviation scenarios)."""
    K, n, m = game.steps, game.n, game.m
    N = X0.shape[0]
    a = _types(game, agent_types, N)
    out = np.empty(agents.size)
    X = np.empty((K + 1, N, n))
    U = np.empty((K, N, m))
    for s, i in enumerate(agents):  # loop over deviation scenarios (each one a population rollout)
        X[0] = X0
        for k in range(K):
            U[k] = _call(policy, k, X[k], X[k].mean(axis=0), N, m)
            U[k, i] = Ub[k, s]
            X[k + 1] = game.step(X[k], U[k], agent_types=a)
        xbar = X.mean(axis=1)
        out[s] = game.cost(X[:, i:i + 1], U[:, i:i + 1], mean=xbar, agent_types=a[i:i + 1])[0]
    return out


def exploitability(game, eq=None, X0=None, *, trajectories=None, policy=None, agent_types=None) -> np.ndarray:
    """(N,) ε_i = J_i(all play the given policies) − min_{u_i} J_i(u_i, others unchanged) ≥ 0.

    ``exploitability(game, eq, X0)`` for the equilibrium laws from known initial states (exact),
    ``exploitability(game, trajectories=(X, U))`` for any fixed policies
    (:func:`~equilibrium.oracle.realized.best_responses`; ``agent_types`` (N,) for a NonuniformGame), or
    ``exploitability(game, policy=f, X0=X0)`` for a population policy U = f(k, X, xbar) played by every
    agent from X0: exact if f ignores x̄, else the first-order value (module docstring;
    :func:`policy_best_responses` has the details form and the reaction-aware lower bound).
    """
    if policy is None:
        return _exploitability_of_fixed_policies(game, eq, X0, trajectories=trajectories, agent_types=agent_types)
    if eq is not None or trajectories is not None:
        raise ValueError("give exactly one of eq (with X0), trajectories=(X, U) or policy=f (with X0); got "
                         f"eq={'given' if eq is not None else None}, "
                         f"trajectories={'given' if trajectories is not None else None}, policy=given")
    if X0 is None:
        raise ValueError("X0 (N, n) must be given with policy=")
    return policy_best_responses(game, policy, X0, agent_types=agent_types, lower_bound=False).eps


# ---------------------------------------------------------------------------- expected under P0
@dataclass(frozen=True, eq=False)
class ExpectedPolicyExploitability:
    """ε and cost of a population policy averaged over draws X0 ~ P0 (module docstring).

    Attributes (S draws):
        mean_eps, mean_eps_ci: mean over draws of the population mean ε, and its (low, high) interval.
        max_eps: mean over draws of max_i ε_i.
        mean_cost, mean_cost_ci: mean over draws of the population mean cost J_i.
        mean_eps_lower: mean over draws of the population mean lower bound (NaN if not computed).
        per_draw: dict of (S,) arrays ``eps_mean``, ``eps_max``, ``cost_mean``, ``eps_lower_mean``.
        samples: S.  level: confidence level.  observes_mean: whether f reacts to x̄ (any draw).
    """

    mean_eps: float
    mean_eps_ci: tuple[float, float]
    max_eps: float
    mean_cost: float
    mean_cost_ci: tuple[float, float]
    mean_eps_lower: float
    per_draw: dict
    samples: int
    level: float
    observes_mean: bool


def _t_interval(x: np.ndarray, level: float) -> tuple[float, float]:
    if x.size < 2:
        return float("nan"), float("nan")
    half = float(stats.t.ppf(0.5 + level / 2, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size))
    m = float(x.mean())
    return m - half, m + half


def expected_policy_exploitability(game, policy: PolicyFn, population, n_agents: int, rng: np.random.Generator, *,
                                   samples: int = 16, level: float = 0.95, lower_bound: bool = False,
                                   observes_mean: bool | None = None, policy_for=None) -> ExpectedPolicyExploitability:
    """Mean over draws X0 ~ P0 (``population.sample(N, rng)``) of the population's ε, with a t-interval.

    NonuniformGame: each draw also draws the N types i.i.d. with the game's weights (before the
    states); then ``policy_for(agent_types)`` must return the f of those types (a policy that
    knows each row's type). ``policy_for`` may also be given for a uniform game (called with None).
    An upper bound on section 4's interim ε (module docstring).
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    samples = int(samples)
    if samples < 2:
        raise ValueError(f"samples must be >= 2, got {samples}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level!r}")
    if isinstance(n_agents, bool) or not isinstance(n_agents, int | np.integer) or n_agents < 2:
        raise ValueError(f"n_agents must be an integer >= 2, got {n_agents!r}")
    if not hasattr(population, "sample"):
        raise TypeError(f"population must have a sample(size, rng) method, got {type(population).__name__}")
    nonuniform = isinstance(game, NonuniformGame)
    if nonuniform and policy_for is None:
        raise ValueError("a NonuniformGame needs policy_for(agent_types) -> f (the policy must know the types)")
    per = {k: np.empty(samples) for k in ("eps_mean", "eps_max", "cost_mean", "eps_lower_mean")}
    observes = False
    for s in range(samples):  # loop over draws of the population
        types = rng.choice(game.n_types, size=n_agents, p=game.weights) if nonuniform else None
        X0 = population.sample(int(n_agents), rng)
        f = policy if policy_for is None else policy_for(types)
        kw = {"agent_types": types} if nonuniform else {}
        r = policy_best_responses(game, f, X0, observes_mean=observes_mean, lower_bound=lower_bound, **kw)
        observes |= r.observes_mean
        per["eps_mean"][s], per["eps_max"][s], per["cost_mean"][s] = r.mean_eps, r.max_eps, r.mean_cost
        per["eps_lower_mean"][s] = r.mean_eps_lower
    return ExpectedPolicyExploitability(
        mean_eps=float(per["eps_mean"].mean()), mean_eps_ci=_t_interval(per["eps_mean"], level),
        max_eps=float(per["eps_max"].mean()), mean_cost=float(per["cost_mean"].mean()),
        mean_cost_ci=_t_interval(per["cost_mean"], level), mean_eps_lower=float(np.mean(per["eps_lower_mean"])),
        per_draw=per, samples=samples, level=level, observes_mean=observes)
