"""Plots of the ε-Nash study (:mod:`experiments.epsilon_study`), drawn on Agg canvases (no display).

* ``epsilon_vs_n.png``: ε against N on log-log axes, one panel per setting, one series per
  statistic (mean and max over agents of the realized ε; the interim mean for the distribution
  setting). Markers: the geometric mean over seeds with its 95 % interval (the t-interval of
  log10 ε: the scale of the fits; ε is right-skewed over draws); line: the fitted power law
  10^a N^slope (``epsilon_study.fit_power_law``) with its 95 % confidence band; the legend gives
  slope ± the half-width of its 95 % interval.
* ``rl_vs_n.png`` (only when the study has RL methods): left, the RL deviators' gain and the exact
  gain on the same episodes against N (symlog axis: gains can be negative); right, the recovery
  share rl_gain / exact_gain with its interval, reference lines at 0 and 1.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["EPSILON_PNG", "RL_PNG", "plot_epsilon_vs_n", "plot_rl_vs_n", "plot_study"]

EPSILON_PNG = "epsilon_vs_n.png"
RL_PNG = "rl_vs_n.png"

_SERIES = {
    "known": (
        ("eps_mean", "mean over agents", "tab:blue", "o", "-"),
        ("eps_max", "max over agents", "tab:red", "s", "--"),
    ),
    "distribution": (
        ("eps_mean", "realized, mean over agents", "tab:blue", "o", "-"),
        ("eps_max", "realized, max over agents", "tab:red", "s", "--"),
        ("interim_eps_mean", "interim, mean over agents", "tab:green", "^", ":"),
    ),
}
_TITLES = {
    "known": "initial states known (section 3)",
    "distribution": "only P0 known (section 4)",
}


def _figure(size=(7.0, 5.0), ncols: int = 1, sharey: bool = False):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=110)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, ncols, sharey=sharey, squeeze=False)[0]
    return fig, list(axes)


def _values(rows: list, key: str) -> np.ndarray:
    return np.array([np.nan if r.get(key) is None else float(r[key]) for r in rows], dtype=float)


def plot_epsilon_vs_n(analysis: Any, path: str | Path) -> Path | None:
    """ε vs N log-log with fitted slopes and CI bands (module docstring); None if nothing to draw.

    One panel per setting. Markers: the geometric mean over seeds with its 95 % interval (the
    t-interval of log10 ε), the scale of the fits; lines and bands: the fitted power laws.
    """
    exact = [r for r in analysis.summary if r["method"] == "exact"]
    settings = [s for s in _SERIES if any(r["setting"] == s for r in exact)]
    if not settings:
        return None
    fig, axes = _figure(size=(5.5 * len(settings), 4.8), ncols=len(settings), sharey=True)
    drawn = False
    for ax, setting in zip(axes, settings, strict=True):
        rows = sorted((r for r in exact if r["setting"] == setting), key=lambda r: r["N"])
        N = np.array([r["N"] for r in rows], dtype=float)
        for stat, label, color, marker, ls in _SERIES[setting]:
            y = _values(rows, f"{stat}_gmean")
            ok = np.isfinite(y) & (y > 0)
            if not ok.any():
                continue
            lo = _values(rows, f"{stat}_gmean_ci_low")
            hi = _values(rows, f"{stat}_gmean_ci_high")
            err = [np.where(np.isfinite(lo), y - lo, 0.0), np.where(np.isfinite(hi), hi - y, 0.0)]
            fit = analysis.fits.get((setting, stat))
            if fit is not None:
                half = (fit.slope_ci_high - fit.slope_ci_low) / 2
                text = f"{fit.slope:.2f}" + ("" if not np.isfinite(half) else f" ± {half:.2f}")
                label = f"{label}: slope {text}"
            ax.errorbar(N[ok], y[ok], yerr=[err[0][ok], err[1][ok]], color=color, marker=marker,
                        ls="none", ms=5, capsize=2, label=label)
            if fit is not None:
                grid = np.geomspace(fit.n_min, fit.n_max, 100)
                ax.plot(grid, fit.predict(grid), color=color, ls=ls, lw=1.3)
                band_lo, band_hi = fit.band(grid)
                if np.all(np.isfinite(band_lo)):
                    ax.fill_between(grid, band_lo, band_hi, color=color, alpha=0.15, lw=0)
            drawn = True
        _n_axis(ax, sorted({int(n) for n in N}))
        ax.set_yscale("log")
        ax.set_title(_TITLES.get(setting, setting), fontsize=10)
        ax.grid(True, which="major", alpha=0.3)
        ax.legend(fontsize=7, loc="lower left")
    if not drawn:
        return None
    axes[0].set_ylabel("ε  (gain of a unilateral best response)")
    fig.suptitle("ε-Nash gap of the mean-field strategies vs N: geometric mean over seeds (95% CI), "
                 f"power-law fits over N ≥ {analysis.fit_min_n} (95% bands)", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    return path


def plot_rl_vs_n(analysis: Any, path: str | Path) -> Path | None:
    """RL gain, one-step ceiling, exact gain and recovery share vs N (module docstring); None without RL rows."""
    rl = [r for r in analysis.summary if r["method"] != "exact"]
    if not rl:
        return None
    fig, (ax_gain, ax_share) = _figure(size=(11.0, 4.5), ncols=2)
    colors = {"ppo_hybrid": "tab:red", "ppo_hybrid_value": "tab:blue", "sac_hybrid": "tab:purple",
              "td3_hybrid": "tab:brown", "ppo_options": "tab:green", "ppo_residual": "tab:orange"}
    styles = {"known": ("o", "-"), "distribution": ("s", "--")}
    exact_done = set()
    for (method, setting) in sorted({(r["method"], r["setting"]) for r in rl}):
        rows = sorted((r for r in rl if r["method"] == method and r["setting"] == setting),
                      key=lambda r: r["N"])
        N = np.array([r["N"] for r in rows], dtype=float)
        marker, ls = styles.get(setting, ("d", "-."))
        color = colors.get(method, "tab:gray")
        for ax, stat in ((ax_gain, "rl_gain"), (ax_share, "recovery_share")):
            y = _values(rows, stat)
            lo, hi = _values(rows, f"{stat}_ci_low"), _values(rows, f"{stat}_ci_high")
            err = [np.where(np.isfinite(lo), y - lo, 0.0), np.where(np.isfinite(hi), hi - y, 0.0)]
            ax.errorbar(N, y, yerr=err, color=color, marker=marker, ls=ls, ms=5, capsize=2,
                        label=f"{method}, {setting}")
        if setting not in exact_done:
            y = _values(rows, "exact_gain")
            ax_gain.plot(N, y, color="k", marker=marker, ls=ls, ms=4, lw=1,
                         label=f"exact best response (ε), {setting}")
            c = _values(rows, "ceiling_gain")
            if np.any(np.isfinite(c)):
                ax_gain.plot(N, c, color="0.5", marker=marker, ls=":", ms=4, lw=1,
                             label=f"one-step ceiling, {setting}")
                ax_share.plot(N, c / y, color="0.5", marker=marker, ls=":", ms=4, lw=1,
                              label=f"one-step ceiling / ε, {setting}")
            exact_done.add(setting)
    ticks = sorted({r["N"] for r in rl})
    for ax in (ax_gain, ax_share):
        _n_axis(ax, ticks)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    ax_gain.set_yscale("symlog", linthresh=1e-4)
    ax_gain.axhline(0.0, color="k", lw=0.6)
    ax_gain.set_ylabel("gain over the equilibrium policy  J_eq − J")
    ax_gain.set_title("deviator's gain (paired episodes, mean over seeds)", fontsize=10)
    ax_share.set_yscale("symlog", linthresh=1.0)  # linear on [-1, 1], compressed beyond
    ax_share.axhline(0.0, color="k", lw=0.6)
    ax_share.axhline(1.0, color="k", lw=0.8, ls=":", label="_full recovery")
    ax_share.set_ylabel("recovery share  RL gain / exact gain  (symlog)")
    ax_share.set_title("share of the exact ε found by RL", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    return path


def _n_axis(ax, ticks) -> None:
    """Log x axis labelled with the study's N values as plain integers."""
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator, ScalarFormatter

    ax.set_xscale("log")
    ax.set_xlabel("number of agents N")
    if len(ticks) <= 12:
        ax.xaxis.set_major_locator(FixedLocator(ticks))
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_locator(NullLocator())
        ax.xaxis.set_minor_formatter(NullFormatter())


def plot_study(analysis: Any, out_dir: str | Path) -> dict[str, Path]:
    """Draw every plot of the study into ``out_dir``; returns {name: path} of those written."""
    out_dir = Path(out_dir)
    out: dict[str, Path] = {}
    p = plot_epsilon_vs_n(analysis, out_dir / EPSILON_PNG)
    if p is not None:
        out["epsilon_plot"] = p
    p = plot_rl_vs_n(analysis, out_dir / RL_PNG)
    if p is not None:
        out["rl_plot"] = p
    return out
