"""Observation modes of ``collective_choice_v0``: what each agent sees, built for all agents at once.

Every mode starts with the agent's own state and the normalized time, so "local" is a prefix of
every other mode. With x_i the agent's state, τ = k/K, x̄_k the realized mean of all N agents,
z_i = (N x̄_0 − x_{i,0}) / (N − 1) the mean of the *others'* initial states (z_i = x_{i,0} when N = 1),
λ the equilibrium split and x̂_k the equilibrium's anticipated mean path:

    ======== ============================== ============
    mode     vector                         size
    ======== ============================== ============
    local    (x_i, τ)                       n + 1
    mean     (x_i, τ, x̄_k)                  2n + 1
    paper    (x_i, τ, z_i, λ)               2n + l + 1
    full     (x_i, τ, x̄_k, z_i, λ, x̂_k)     4n + l + 1
    ======== ============================== ============

"paper" is the information the paper's agents have (section 3: own state and the others' initial
states, summarized by their mean, and the fixed point λ that determines x̂ = R1 x̄_0 + R2 p_λ).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

MODES = ("local", "mean", "paper", "full")
NEEDS_EQUILIBRIUM = ("paper", "full")


def observation_size(mode: str, n: int, l: int) -> int:
    return {"local": n + 1, "mean": 2 * n + 1, "paper": 2 * n + l + 1, "full": 4 * n + l + 1}[mode]


def observation_bounds(mode: str, n: int, l: int) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) float64 arrays: ±inf for states and means, [0, 1] for τ and λ."""
    size = observation_size(mode, n, l)
    low = np.full(size, -np.inf)
    high = np.full(size, np.inf)
    low[n], high[n] = 0.0, 1.0  # τ
    if mode in ("paper", "full"):
        s = 2 * n + 1 if mode == "paper" else 3 * n + 1
        low[s:s + l], high[s:s + l] = 0.0, 1.0  # λ
    return low, high


def make_space(mode: str, n: int, l: int, dtype) -> spaces.Box:
    low, high = observation_bounds(mode, n, l)
    return spaces.Box(low=low.astype(dtype), high=high.astype(dtype), dtype=dtype)


class ObservationBuilder:
    """Fills the (N, d) observation array of one mode for the whole population.

    Args:
        mode: one of :data:`MODES`.
        n, l: state dimension and number of targets.
        steps: K (τ = k / K).
        dtype: numpy dtype of the observations.
        split: (l,) λ (modes "paper" and "full").
        anticipated: (K+1, n) x̂ (mode "full").
    """

    def __init__(self, mode: str, n: int, l: int, steps: int, dtype, split=None, anticipated=None):
        if mode not in MODES:
            raise ValueError(f"observation must be one of {MODES}, got {mode!r}")
        self.mode, self.n, self.l, self.steps = mode, n, l, steps
        self.dtype = np.dtype(dtype)
        self.size = observation_size(mode, n, l)
        self.split = None if split is None else np.asarray(split, dtype=np.float64)
        self.anticipated = None if anticipated is None else np.asarray(anticipated, dtype=np.float64)
        self._others0: np.ndarray | None = None

    def reset(self, X0: np.ndarray) -> None:
        """Store z_i, the mean of the others' initial states (modes "paper" and "full")."""
        if self.mode in NEEDS_EQUILIBRIUM:
            N = X0.shape[0]
            self._others0 = X0.copy() if N == 1 else (X0.sum(axis=0) - X0) / (N - 1)

    def build(self, X: np.ndarray, k: int, mean: np.ndarray) -> np.ndarray:
        """(N, d) observations at step k for states X (N, n) with realized mean ``mean`` (n,)."""
        N, n = X.shape
        obs = np.empty((N, self.size), dtype=self.dtype)
        obs[:, :n] = X
        obs[:, n] = k / self.steps
        mode = self.mode
        if mode == "local":
            return obs
        if mode == "mean":
            obs[:, n + 1:] = mean
            return obs
        if mode == "paper":
            obs[:, n + 1:2 * n + 1] = self._others0
            obs[:, 2 * n + 1:] = self.split
            return obs
        s = n + 1
        obs[:, s:s + n] = mean
        obs[:, s + n:s + 2 * n] = self._others0
        obs[:, s + 2 * n:s + 2 * n + self.l] = self.split
        obs[:, s + 2 * n + self.l:] = self.anticipated[k]
        return obs
