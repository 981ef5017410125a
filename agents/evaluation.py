"""Paired evaluation of a deviator against the equilibrium and the exact best response.

On each evaluation episode e the same initial states (common random numbers) give three costs of
the deviating agent: ``deviator_cost`` J_e^dev (what the learned policy achieved),
``equilibrium_cost`` J_e^eq (had it played the equilibrium policy) and ``best_response_cost``
J_e^br (the exact best response of the ε oracle, :mod:`equilibrium.oracle`). Then

    gain g_e = J_e^eq − J_e^dev,        exact gain ε_e = J_e^eq − J_e^br ≥ 0,

* the mean gain ḡ with a 95 % t-interval on the paired differences, ḡ ± t_{0.975, E−1} s_g/√E;
* the recovery share R = ḡ / ε̄ (ratio of mean gains), with a 95 % interval by the delta method,
  Var(R) ≈ (s_g² − 2R s_gε + R² s_ε²) / (E ε̄²) with a t quantile, and, optionally, a paired
  percentile bootstrap (episodes resampled with their three costs together).

Ratios of means (not means of ratios) are used because ε_e is 0 on many episodes.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
from scipy import stats

__all__ = ["PairedEvaluation", "mean_ci", "paired_evaluation", "ratio_ci_bootstrap", "ratio_ci_delta"]


def _vector(x, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1 or a.size < 2:
        raise ValueError(f"{name} must be a 1-D array of at least 2 episodes, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    return a


def mean_ci(x, level: float = 0.95) -> tuple[float, float, float]:
    """Mean and the two-sided Student-t interval (mean, low, high) of a sample x (E,)."""
    x = _vector(x, "x")
    E = x.size
    mean = float(x.mean())
    half = float(stats.t.ppf(0.5 + level / 2, E - 1) * x.std(ddof=1) / np.sqrt(E))
    return mean, mean - half, mean + half


def ratio_ci_delta(num, den, level: float = 0.95) -> tuple[float, float, float]:
    """R = mean(num) / mean(den) and its delta-method t-interval (paired samples)."""
    num, den = _vector(num, "num"), _vector(den, "den")
    if num.shape != den.shape:
        raise ValueError(f"num and den must have the same shape, got {num.shape} and {den.shape}")
    E = num.size
    mn, md = num.mean(), den.mean()
    if md == 0:
        return float("nan"), float("nan"), float("nan")
    R = mn / md
    C = np.cov(num, den, ddof=1)
    var = (C[0, 0] - 2 * R * C[0, 1] + R * R * C[1, 1]) / (E * md * md)
    half = float(stats.t.ppf(0.5 + level / 2, E - 1) * np.sqrt(max(var, 0.0)))
    return float(R), float(R - half), float(R + half)


def ratio_ci_bootstrap(num, den, rng: np.random.Generator, level: float = 0.95,
                       n_boot: int = 2000) -> tuple[float, float, float]:
    """R = mean(num) / mean(den) and a paired percentile-bootstrap interval."""
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    num, den = _vector(num, "num"), _vector(den, "den")
    E = num.size
    idx = rng.integers(0, E, size=(int(n_boot), E))
    with np.errstate(divide="ignore", invalid="ignore"):
        boots = num[idx].mean(axis=1) / den[idx].mean(axis=1)
    boots = boots[np.isfinite(boots)]
    R = num.mean() / den.mean() if den.mean() != 0 else float("nan")
    if boots.size == 0:
        return float(R), float("nan"), float("nan")
    lo, hi = np.quantile(boots, [0.5 - level / 2, 0.5 + level / 2])
    return float(R), float(lo), float(hi)


@dataclass(frozen=True)
class PairedEvaluation:
    """Paired costs of a deviator and their summary (field names are stable: results files use them).

    Per-episode arrays (E,): ``deviator_cost``, ``equilibrium_cost``, ``best_response_cost``,
    ``gain`` = equilibrium − deviator, ``exact_gain`` = equilibrium − best response.

    Scalars: ``n_episodes``; ``gain_mean``, ``gain_ci_low``, ``gain_ci_high`` (95 % t-interval);
    ``exact_gain_mean``, ``exact_gain_ci_low``, ``exact_gain_ci_high``; ``recovery`` = gain_mean /
    exact_gain_mean with ``recovery_ci_low``, ``recovery_ci_high`` (delta method) and
    ``recovery_boot_low``, ``recovery_boot_high`` (paired bootstrap; NaN when not computed);
    ``deviator_cost_mean``, ``equilibrium_cost_mean``, ``best_response_cost_mean``; ``level``;
    ``label`` (free text: algorithm, N, …); ``extra`` (anything else, e.g. training metadata).
    """

    label: str
    n_episodes: int
    level: float
    deviator_cost: np.ndarray = field(repr=False)
    equilibrium_cost: np.ndarray = field(repr=False)
    best_response_cost: np.ndarray = field(repr=False)
    gain: np.ndarray = field(repr=False)
    exact_gain: np.ndarray = field(repr=False)
    gain_mean: float
    gain_ci_low: float
    gain_ci_high: float
    exact_gain_mean: float
    exact_gain_ci_low: float
    exact_gain_ci_high: float
    recovery: float
    recovery_ci_low: float
    recovery_ci_high: float
    recovery_boot_low: float
    recovery_boot_high: float
    deviator_cost_mean: float
    equilibrium_cost_mean: float
    best_response_cost_mean: float
    extra: dict = field(default_factory=dict, repr=False)

    ARRAY_FIELDS = ("deviator_cost", "equilibrium_cost", "best_response_cost", "gain", "exact_gain")

    def summary(self) -> dict:
        """The scalar fields (and ``extra``) as a flat JSON-friendly dict."""
        d = {k: v for k, v in asdict(self).items() if k not in self.ARRAY_FIELDS and k != "extra"}
        d.update({k: v for k, v in self.extra.items() if np.isscalar(v) or isinstance(v, str)})
        return d

    def to_dict(self) -> dict:
        """Everything, arrays as lists."""
        d = self.summary()
        for k in self.ARRAY_FIELDS:
            d[k] = np.asarray(getattr(self, k)).tolist()
        d["extra"] = dict(self.extra)
        return d

    def __str__(self) -> str:
        return (f"{self.label}: gain {self.gain_mean:.4g} [{self.gain_ci_low:.4g}, {self.gain_ci_high:.4g}], "
                f"exact {self.exact_gain_mean:.4g} [{self.exact_gain_ci_low:.4g}, {self.exact_gain_ci_high:.4g}], "
                f"recovery {self.recovery:.3f} [{self.recovery_ci_low:.3f}, {self.recovery_ci_high:.3f}] "
                f"over {self.n_episodes} paired episodes")


def paired_evaluation(deviator_cost, equilibrium_cost, best_response_cost, *, label: str = "",
                      level: float = 0.95, rng: np.random.Generator | None = None, n_boot: int = 2000,
                      extra: dict | None = None) -> PairedEvaluation:
    """Summarize paired per-episode costs (E,) into a :class:`PairedEvaluation` (module docstring).

    ``rng`` (a numpy Generator) enables the bootstrap interval of the recovery share.
    """
    dev = _vector(deviator_cost, "deviator_cost")
    eqc = _vector(equilibrium_cost, "equilibrium_cost")
    br = _vector(best_response_cost, "best_response_cost")
    if not (dev.shape == eqc.shape == br.shape):
        raise ValueError(f"cost arrays must have equal shapes, got {dev.shape}, {eqc.shape}, {br.shape}")
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")
    gain = eqc - dev
    exact = eqc - br
    g = mean_ci(gain, level)
    e = mean_ci(exact, level)
    R = ratio_ci_delta(gain, exact, level)
    if rng is not None:
        _, blo, bhi = ratio_ci_bootstrap(gain, exact, rng, level, n_boot)
    else:
        blo = bhi = float("nan")
    return PairedEvaluation(
        label=label, n_episodes=int(dev.size), level=float(level),
        deviator_cost=dev, equilibrium_cost=eqc, best_response_cost=br, gain=gain, exact_gain=exact,
        gain_mean=g[0], gain_ci_low=g[1], gain_ci_high=g[2],
        exact_gain_mean=e[0], exact_gain_ci_low=e[1], exact_gain_ci_high=e[2],
        recovery=R[0], recovery_ci_low=R[1], recovery_ci_high=R[2],
        recovery_boot_low=blo, recovery_boot_high=bhi,
        deviator_cost_mean=float(dev.mean()), equilibrium_cost_mean=float(eqc.mean()),
        best_response_cost_mean=float(br.mean()), extra=dict(extra or {}))
