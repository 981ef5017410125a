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

For a :class:`~equilibrium.NonuniformGame` with T > 1 types, every mode appends the one-hot
encoding of the agent's type θ_i (T entries): the paper's agents know their own parameters θ_i
(section 5), and a shared policy needs them.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

MODES = ("local", "mean", "paper", "full")
NEEDS_EQUILIBRIUM = ("paper", "full")

#: The one observation-layout table of the project (``collective_choice_v0``, the deviation env and
#: ``agents.ObservationLayout``): each mode's fields in order. Field sizes: x, x̄ (``mean``), z
#: (``others0``), x̂ (``anticipated``): n; τ: 1; λ (``split``), e_c (``target``): l. The deviation env
#: also has ``target`` (x, τ, x̄_k, e_c); ``collective_choice_v0`` appends the type one-hot (T > 1 types).
LAYOUTS: dict[str, tuple[str, ...]] = {
    "local": ("x", "tau"),
    "mean": ("x", "tau", "mean"),
    "paper": ("x", "tau", "others0", "split"),
    "full": ("x", "tau", "mean", "others0", "split", "anticipated"),
    "target": ("x", "tau", "mean", "target"),
}
_UNIT_FIELDS = ("tau", "split", "target", "types")  # entries in [0, 1]; the others are unbounded


def field_slices(mode: str, n: int, l: int, n_types: int = 0) -> dict[str, slice]:
    """Where each field of ``mode`` sits in the observation vector (``types``: the one-hot, if any)."""
    if mode not in LAYOUTS:
        raise ValueError(f"observation must be one of {tuple(LAYOUTS)}, got {mode!r}")
    sizes = {"x": n, "tau": 1, "mean": n, "others0": n, "split": l, "anticipated": n, "target": l,
             "types": n_types}
    out, start = {}, 0
    for name in (*LAYOUTS[mode], *(("types",) if n_types else ())):
        out[name] = slice(start, start + sizes[name])
        start += sizes[name]
    return out


def observation_size(mode: str, n: int, l: int, n_types: int = 0) -> int:
    """Length of the observation vector; ``n_types`` one-hot entries are appended (0: none)."""
    return max(s.stop for s in field_slices(mode, n, l, n_types).values())


def observation_bounds(mode: str, n: int, l: int, n_types: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) float64 arrays: ±inf for states and means, [0, 1] for τ, λ, e_c and the type one-hot."""
    slices = field_slices(mode, n, l, n_types)
    size = observation_size(mode, n, l, n_types)
    low = np.full(size, -np.inf)
    high = np.full(size, np.inf)
    for name in _UNIT_FIELDS:
        if name in slices:
            low[slices[name]], high[slices[name]] = 0.0, 1.0
    return low, high


def make_space(mode: str, n: int, l: int, dtype, n_types: int = 0) -> spaces.Box:
    low, high = observation_bounds(mode, n, l, n_types)
    return spaces.Box(low=low.astype(dtype), high=high.astype(dtype), dtype=dtype)


def check_representable(X: np.ndarray, dtype) -> None:
    """States must fit the observation dtype: a float32 observation of |x| > 3.4e38 would be ±inf, silently.

    One max-reduction over X (N, n) per step, and only for dtypes narrower than float64.
    """
    dtype = np.dtype(dtype)
    if dtype == np.float64 or X.size == 0:
        return
    limit = float(np.finfo(dtype).max)
    worst = float(np.abs(X).max())
    if worst > limit:
        raise ValueError(f"the states reached |x| = {worst:.3g}, beyond the observation dtype {dtype.name}'s range "
                         f"({limit:.3g}); the observation would be ±inf: bound the actions (clip_actions=True) "
                         "or use dtype=np.float64")


class ObservationBuilder:
    """Fills the (N, d) observation array of one mode for the whole population.

    Args:
        mode: one of :data:`MODES`.
        n, l: state dimension and number of targets.
        steps: K (τ = k / K).
        dtype: numpy dtype of the observations.
        split: (l,) λ (modes "paper" and "full").
        anticipated: (K+1, n) x̂ (mode "full").
        n_types: number of types whose one-hot is appended (0: none).
    """

    def __init__(self, mode: str, n: int, l: int, steps: int, dtype, split=None, anticipated=None,
                 n_types: int = 0):
        if mode not in MODES:
            raise ValueError(f"observation must be one of {MODES}, got {mode!r}")
        self.mode, self.n, self.l, self.steps = mode, n, l, steps
        self.n_types = int(n_types)
        self.dtype = np.dtype(dtype)
        self.size = observation_size(mode, n, l, self.n_types)
        self._slices = field_slices(mode, n, l, self.n_types)
        self._onehot: np.ndarray | None = None
        self.split = None if split is None else np.asarray(split, dtype=np.float64)
        self.anticipated = None if anticipated is None else np.asarray(anticipated, dtype=np.float64)
        self._others0: np.ndarray | None = None

    def set_types(self, agent_types: np.ndarray | None) -> None:
        """Store the (N, T) one-hot of the agents' types (ignored when no one-hot is appended)."""
        if self.n_types:
            self._onehot = np.eye(self.n_types, dtype=self.dtype)[agent_types]

    def reset(self, X0: np.ndarray) -> None:
        """Store z_i, the mean of the others' initial states (modes "paper" and "full")."""
        if self.mode in NEEDS_EQUILIBRIUM:
            N = X0.shape[0]
            self._others0 = X0.copy() if N == 1 else (X0.sum(axis=0) - X0) / (N - 1)

    def build(self, X: np.ndarray, k: int, mean: np.ndarray) -> np.ndarray:
        """(N, d) observations at step k for states X (N, n) with realized mean ``mean`` (n,)."""
        check_representable(X, self.dtype)
        sl = self._slices
        obs = np.empty((X.shape[0], self.size), dtype=self.dtype)
        obs[:, sl["x"]] = X
        obs[:, sl["tau"]] = k / self.steps
        if "mean" in sl:
            obs[:, sl["mean"]] = mean
        if "others0" in sl:
            obs[:, sl["others0"]] = self._others0
            obs[:, sl["split"]] = self.split
        if "anticipated" in sl:
            obs[:, sl["anticipated"]] = self.anticipated[k]
        if self.n_types:
            obs[:, sl["types"]] = self._onehot
        return obs
