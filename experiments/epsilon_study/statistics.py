"""The study's statistics: intervals over seeds, power-law fits of ε against N (:mod:`experiments.epsilon_study`)."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from agents.evaluation import mean_ci as agents_mean_ci
from agents.evaluation import ratio_ci_delta
from experiments.epsilon_study.tasks import EXACT, SETTINGS

#: Statistics averaged over seeds in ``summary.csv`` (each with ``_ci_low`` / ``_ci_high``).
AGGREGATED = (
    "eps_mean",
    "eps_max",
    "eps_q50",
    "eps_q90",
    "eps_q99",
    "eps_rel_mean",
    "interim_eps_mean",
    "interim_eps_max",
    "n_equilibria",
    "mean_path_error",
    "rl_gain",
    "exact_gain",
    "recovery_share",
    "train_steps",
    "wall_time_s",
)

#: ε statistics also summarized by their geometric mean over seeds (``<stat>_gmean`` and its
#: ``_ci_low`` / ``_ci_high``), the scale of the log-log fits and of the plot's markers.
GEOMETRIC = (
    "eps_mean", "eps_max", "eps_q50", "eps_q90", "eps_q99", "interim_eps_mean", "interim_eps_max",
)

#: RL statistics whose row carries an episode-level interval (used for single-seed groups).
_EPISODE_CI = ("rl_gain", "exact_gain", "recovery_share")

#: (setting, statistic) pairs fitted against N on log-log axes (exact method).
SLOPE_STATISTICS = (
    ("known", "eps_mean"),
    ("known", "eps_max"),
    ("distribution", "eps_mean"),
    ("distribution", "eps_max"),
    ("distribution", "interim_eps_mean"),
)


# ---------------------------------------------------------------------------------------------
# Analysis
# ---------------------------------------------------------------------------------------------


def _number(value: Any) -> float:
    """A float from a row value (CSV text, None, numbers); NaN when missing or not numeric."""
    if value is None or isinstance(value, bool):
        return float("nan")
    if isinstance(value, int | float | np.integer | np.floating):
        return float(value)
    try:
        return float(value)
    except (TypeError, ValueError):
        return float("nan")


def mean_ci(values: Sequence[float], level: float = 0.95) -> tuple[float, float, float, int]:
    """(mean, low, high, n) of the finite values: the Student-t interval of :func:`agents.mean_ci`
    (the one implementation); NaN bounds when n < 2."""
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    if v.size < 2:
        return (float(v.mean()) if v.size else float("nan")), float("nan"), float("nan"), int(v.size)
    return (*agents_mean_ci(v, level), int(v.size))


def geometric_mean_ci(values: Sequence[float], level: float = 0.95) -> tuple[float, float, float]:
    """Geometric mean of the finite positive values and its interval: 10^(mean ± t·se of log10).

    The scale on which the log-log fits are made (ε is right-skewed over seeds: a few agents near a
    basin boundary dominate some draws), so these markers and the fitted lines are comparable.
    """
    centre, low, high, _ = mean_ci(np.log10([x for x in values if math.isfinite(x) and x > 0]), level)
    return 10.0**centre, 10.0**low, 10.0**high


def _ratio_ci(num: Sequence[float], den: Sequence[float], level: float = 0.95):
    """Ratio of means over seeds with the delta-method t-interval of :func:`agents.ratio_ci_delta`
    (over the seeds where both are finite; NaN bounds with one seed)."""
    pairs = np.array([(a, b) for a, b in zip(num, den, strict=True) if math.isfinite(a) and math.isfinite(b)])
    if pairs.size == 0 or pairs[:, 1].mean() == 0:
        return float("nan"), float("nan"), float("nan")
    if len(pairs) < 2:
        return float(pairs[0, 0] / pairs[0, 1]), float("nan"), float("nan")
    return ratio_ci_delta(pairs[:, 0], pairs[:, 1], level)


def _ok_rows(rows: Iterable[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    return [r for r in rows if r.get("status", "ok") == "ok"]


def _n_of(row: Mapping[str, Any]) -> int:
    return int(_number(row.get("n_agents", row.get("N"))))


def aggregate(rows: Iterable[Mapping[str, Any]], level: float = 0.95) -> list[dict[str, Any]]:
    """Mean over seeds and 95 % t-interval of :data:`AGGREGATED` per (setting, method, N).

    ``rows``: flat result rows (``SweepResult.rows`` or ``results.csv``); rows whose status is not
    "ok" are ignored. ``recovery_share`` is aggregated as the ratio of the seed-mean gains,
    mean(rl_gain) / mean(exact_gain), with a delta-method interval (ratios of means: the exact gain
    is small on some seeds). A group with a single seed has no interval over seeds; for
    ``rl_gain``, ``exact_gain`` and ``recovery_share`` it then gets that run's interval over its
    paired evaluation episodes (evaluation noise only, not training variability). Returns rows
    sorted by setting, method ("exact" first) and N, each with ``setting, method, N, n_seeds``
    and ``<stat>``, ``<stat>_ci_low``, ``<stat>_ci_high``.
    """
    groups: dict[tuple[str, str, int], list[Mapping[str, Any]]] = {}
    for r in _ok_rows(rows):
        groups.setdefault((str(r["setting"]), str(r["method"]), _n_of(r)), []).append(r)

    def order(key: tuple[str, str, int]):
        setting, method, n = key
        s = SETTINGS.index(setting) if setting in SETTINGS else len(SETTINGS)
        return (s, setting, method != EXACT, method, n)

    out = []
    for key in sorted(groups, key=order):
        setting, method, n = key
        members = groups[key]
        agg: dict[str, Any] = {"setting": setting, "method": method, "N": n, "n_seeds": len(members)}
        for stat in AGGREGATED:
            values = [_number(r.get(stat)) for r in members]
            if stat == "recovery_share":
                m, lo, hi = _ratio_ci(
                    [_number(r.get("rl_gain")) for r in members],
                    [_number(r.get("exact_gain")) for r in members],
                    level,
                )
            else:
                m, lo, hi, _ = mean_ci(values, level)
            if len(members) == 1 and stat in _EPISODE_CI:
                # one seed: the run's own interval over its paired evaluation episodes
                lo = _number(members[0].get(f"{stat}_ci_low"))
                hi = _number(members[0].get(f"{stat}_ci_high"))
            agg[stat], agg[f"{stat}_ci_low"], agg[f"{stat}_ci_high"] = (
                _clean(m), _clean(lo), _clean(hi)
            )
        for stat in GEOMETRIC:
            g, glo, ghi = geometric_mean_ci([_number(r.get(stat)) for r in members], level)
            agg[f"{stat}_gmean"], agg[f"{stat}_gmean_ci_low"], agg[f"{stat}_gmean_ci_high"] = (
                _clean(g), _clean(glo), _clean(ghi)
            )
        out.append(agg)
    return out


def _clean(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


@dataclass(frozen=True)
class PowerLawFit:
    """Least-squares fit log10 y = intercept + slope · log10 N over (N, y) points with y > 0.

    ``slope_ci_low`` / ``slope_ci_high``: 95 % t-interval (n − 2 degrees of freedom) from the
    regression's standard error; ``r2``: coefficient of determination; ``n_points``: points used.
    ``band(N)`` is the 95 % confidence band of the fitted line (of E log10 y at N).
    """

    slope: float
    intercept: float
    slope_se: float
    slope_ci_low: float
    slope_ci_high: float
    r2: float
    n_points: int
    n_min: int
    n_max: int
    residual_se: float
    x_mean: float
    sxx: float
    t_quantile: float

    def predict(self, N) -> np.ndarray:
        """The fitted power law 10^intercept · N^slope."""
        return 10.0 ** (self.intercept + self.slope * np.log10(np.asarray(N, dtype=float)))

    def band(self, N) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) of the 95 % confidence band of the fitted line at N (NaN without dof)."""
        x = np.log10(np.asarray(N, dtype=float))
        centre = self.intercept + self.slope * x
        half = self.t_quantile * self.residual_se * np.sqrt(
            1.0 / self.n_points + (x - self.x_mean) ** 2 / self.sxx
        )
        return 10.0 ** (centre - half), 10.0 ** (centre + half)


def fit_power_law(N: Sequence[float], y: Sequence[float], level: float = 0.95) -> PowerLawFit | None:
    """OLS of log10 y on log10 N (``scipy.stats.linregress``; points with finite y > 0); ``None``
    with < 2 distinct N."""
    from scipy import stats

    N = np.asarray(N, dtype=float)
    y = np.asarray(y, dtype=float)
    keep = np.isfinite(y) & (y > 0) & np.isfinite(N) & (N > 0)
    N, y = N[keep], y[keep]
    if np.unique(N).size < 2:
        return None
    x, z = np.log10(N), np.log10(y)
    n = x.size
    fit = stats.linregress(x, z)
    slope, intercept = float(fit.slope), float(fit.intercept)
    xm = float(x.mean())
    sxx = float(np.sum((x - xm) ** 2))
    r2 = float(fit.rvalue) ** 2 if np.ptp(z) > 0 else 1.0
    if n > 2:
        se = float(fit.stderr)
        s = se * math.sqrt(sxx)
        t = float(stats.t.ppf(0.5 + level / 2, n - 2))
    else:
        s = se = t = float("nan")
    return PowerLawFit(
        slope=slope, intercept=intercept, slope_se=se, slope_ci_low=slope - t * se,
        slope_ci_high=slope + t * se, r2=r2, n_points=int(n), n_min=int(N.min()),
        n_max=int(N.max()), residual_se=s, x_mean=xm, sxx=sxx, t_quantile=t,
    )


@dataclass(frozen=True)
class StudyAnalysis:
    """What :func:`analyze` derives from the rows of a study.

    ``rows``: the ok rows used; ``summary``: :func:`aggregate`'s rows; ``fits``: (setting,
    statistic) → :class:`PowerLawFit` (exact method, N ≥ ``fit_min_n``); ``slopes``: the fits as
    flat rows (``slopes.csv``); ``n_failed``: rows whose status was not "ok".
    """

    rows: list
    summary: list
    fits: dict
    slopes: list
    fit_min_n: int
    n_failed: int


def analyze(rows: Iterable[Mapping[str, Any]], fit_min_n: int = 2) -> StudyAnalysis:
    """Aggregate the rows over seeds and fit ε ∝ N^slope for :data:`SLOPE_STATISTICS`.

    The fits use every seed's value (not the seed means) of the exact method at N ≥ ``fit_min_n``.
    """
    rows = list(rows)
    ok = _ok_rows(rows)
    fits: dict[tuple[str, str], PowerLawFit] = {}
    slopes = []
    for setting, stat in SLOPE_STATISTICS:
        pts = [
            (_n_of(r), _number(r.get(stat)))
            for r in ok
            if r.get("setting") == setting and r.get("method") == EXACT and _n_of(r) >= fit_min_n
        ]
        if not pts:
            continue
        fit = fit_power_law([p[0] for p in pts], [p[1] for p in pts])
        if fit is None:
            continue
        fits[(setting, stat)] = fit
        slopes.append({
            "setting": setting, "method": EXACT, "statistic": stat, "slope": fit.slope,
            "slope_ci_low": _clean(fit.slope_ci_low), "slope_ci_high": _clean(fit.slope_ci_high),
            "slope_se": _clean(fit.slope_se), "intercept_log10": fit.intercept, "r2": fit.r2,
            "n_points": fit.n_points, "n_min": fit.n_min, "n_max": fit.n_max,
        })
    return StudyAnalysis(
        rows=ok, summary=aggregate(ok), fits=fits, slopes=slopes, fit_min_n=fit_min_n,
        n_failed=len(rows) - len(ok),
    )
