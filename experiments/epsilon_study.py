"""The ε-Nash study (issue 7): how fast the mean-field strategies' ε-Nash gap shrinks with N.

``collective-choice epsilon`` (``python -m experiments epsilon``) runs one sweep task per
(N × seed × setting × method) through :func:`experiments.sweep.run_sweep`, then aggregates the
rows over seeds, fits ε ∝ N^slope on log-log axes, draws the plots and prints a summary.

What one task measures (:func:`epsilon_task`)
--------------------------------------------
Initial states: X0 (N, n), N i.i.d. draws from the preset's Gaussian P0 with the generator
``numpy.random.default_rng([seed, N])`` (:func:`initial_states`; the same X0 for both settings and
every method of a (seed, N), i.e. common random numbers). For every agent i,

    ε_i = J_i(u_i*, u_{−i}*) − min_{u_i} J_i(u_i, u_{−i}*)  ≥ 0

in the exact discrete game (Theorem ``theorem:nash`` made quantitative), computed by the exact
oracle :mod:`equilibrium.exploitability` (``best_responses``).

* ``setting = "known"`` (paper section 3): the agents know X0. All fixed points of the finite
  split map F for Empirical(X0) are computed (Theorem ``theorem:fixed1`` / eq:finiteop), the
  lowest-social-cost one is selected and every agent plays its laws u = −K_k x − k_k^{c_i}
  (eq:ctr). ``eps_*`` are statistics over the N agents of the exact ε_i. If F has no fixed point
  (possible for l = 2, Theorem ``theorem:fixed1`` (iii)), ``n_equilibria = 0`` and the ε columns are
  empty.
* ``setting = "distribution"`` (section 4): the agents know only P0. The fixed points of F_s for the
  Gaussian P0 are computed once per process (Theorem ``lemma:existance11``), the lowest-social-cost
  one is selected, and the agents play its laws from the drawn X0. Two gaps are reported:
  ``eps_*`` — the realized (ex post) ε_i: agent i's best response knowing the realized X0 (hence
  the others' realized trajectories); ``interim_eps_*`` — the interim ε_i(x_{i,0}): agent i knows
  its own x_{i,0} and P0 only and best-responds in expectation over the others' draws
  (:func:`equilibrium.interim_exploitability`, exact closed form). The interim gap is what a
  deviator that cannot observe the others can at most gain on average; the ex post gap also counts
  what it would gain from knowing the realized sample.
* ``method = "exact"``: the oracle only. ``method`` in ``("ppo", "sac", "td3")``: an RL deviator
  (``agents.deviators``, residual form on the equilibrium's feedback) and ``"ppo_options"``: PPO
  choosing once per episode which target's equilibrium tracking law to follow
  (``agents.target_options``) are trained with stable-baselines3 in the deviation env
  (``envs.deviation``, the others playing the same MFG laws as above: ``known`` — fixed X0 and
  the Empirical(X0) equilibrium, ``distribution`` — X0 resampled from P0 at every episode and the
  Gaussian equilibrium) with the task's seed and the ``rl_profile`` budget, then evaluated on
  paired episodes (the same initial states played by the learned policy, by the equilibrium law
  and by the exact best response): ``rl_gain`` = mean of J^eq − J^RL (95 % t-interval over the
  episodes), ``exact_gain`` = mean of J^eq − J^br = mean ε of the evaluated deviators on the same
  initial states, ``recovery_share`` = rl_gain / exact_gain (delta-method interval).

Columns of ``results.csv`` (one row per task; every row has every column, empty when not
applicable): the sweep's ``task_id, status, seed``, the task parameters ``method, n_agents,
preset, rl_profile, setting``, then :data:`ROW_COLUMNS` (sorted) plus ``split_<j>`` (the selected
equilibrium's split λ_j) and ``realized_split_<j>`` (fraction of the N agents whose basin is j),
then ``wall_time`` (the sweep's) and ``error``. Every column except ``wall_time``,
``wall_time_s`` and ``train_time_s`` is a deterministic function of the task.

After the sweep (:func:`analyze`): the mean over seeds and its 95 % Student-t interval of every
statistic per (setting, method, N), and for the ε statistics also the geometric mean over seeds
(``<stat>_gmean``, interval from the t-interval of log10) → ``summary.csv`` / ``summary.md``.
ε is right-skewed over draws (an agent near a basin boundary gains much more by switching than
the others), so the arithmetic mean is dominated by rare draws and the fits use logarithms: the
least-squares fit of
log10 ε = a + slope · log10 N over the per-seed values with N ≥ ``fit_min_n`` and its 95 %
t-interval from the regression's standard error (one fit per setting × statistic mean / max, and
the interim mean) → ``slopes.csv``; the plots of :mod:`experiments.epsilon_plots`.
"""

from __future__ import annotations

import argparse
import functools
import math
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from experiments.config import ConfigError, EpsilonStudyConfig
from experiments.results import atomic_write_text, format_table
from experiments.sweep import Task

__all__ = [
    "AGGREGATED",
    "EXACT",
    "GEOMETRIC",
    "RL_METHODS",
    "ROW_COLUMNS",
    "SETTINGS",
    "SLOPE_STATISTICS",
    "PowerLawFit",
    "StudyAnalysis",
    "aggregate",
    "analyze",
    "check_methods",
    "check_rl_available",
    "epsilon_task",
    "exact_row",
    "fit_power_law",
    "geometric_mean_ci",
    "initial_states",
    "main",
    "mean_ci",
    "report",
    "rl_evaluation",
    "select_equilibrium",
    "summary_text",
    "write_outputs",
    "x0_seed",
]

SETTINGS = ("known", "distribution")
EXACT = "exact"
RL_METHODS = ("ppo", "sac", "td3", "ppo_options")

#: The stable-baselines3 algorithm of each RL method; "ppo_options" is PPO on the task with
#: ``agents.deviators.TARGET_OPTIONS_FORM``, the others the task's default residual form.
_RL_ALGO: dict[str, str] = {"ppo": "ppo", "sac": "sac", "td3": "td3", "ppo_options": "ppo"}

_QUANTILES = (("q50", 0.5), ("q90", 0.9), ("q99", 0.99))
_EPS_STATS = ("mean", "max", *(name for name, _ in _QUANTILES))

#: Row columns of every task (besides ``split_<j>`` / ``realized_split_<j>``), stable names.
ROW_COLUMNS = (
    "N",
    # exact ε over the N agents (realized / ex post)
    *(f"eps_{s}" for s in _EPS_STATS),
    "eps_rel_mean",  # eps_mean / eq_cost_mean
    "eq_cost_mean",  # mean over agents of J_i when all play the equilibrium
    "br_switch_share",  # fraction of agents whose best response heads to another target
    # interim ε (distribution setting)
    *(f"interim_eps_{s}" for s in _EPS_STATS),
    # the selected equilibrium
    "n_equilibria",
    "social_cost",
    "residual",
    "mean_path_error",  # max_k |x̄_k − x̂_k|: realized mean vs the anticipated path
    # RL deviators (paired evaluation)
    "rl_gain",
    "rl_gain_ci_low",
    "rl_gain_ci_high",
    "exact_gain",
    "exact_gain_ci_low",
    "exact_gain_ci_high",
    "recovery_share",
    "recovery_share_ci_low",
    "recovery_share_ci_high",
    "rl_deviator_cost_mean",
    "rl_equilibrium_cost_mean",
    "eval_episodes",
    "train_steps",  # learner steps: env steps, or decisions for "ppo_options"
    "train_env_steps",  # env steps (decisions × K for "ppo_options")
    "train_time_s",
    "wall_time_s",
)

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

SUMMARY_CSV = "summary.csv"
SUMMARY_MD = "summary.md"
SLOPES_CSV = "slopes.csv"


# ---------------------------------------------------------------------------------------------
# Game, population, equilibria (cached per worker process)
# ---------------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=8)
def _setup(preset_name: str):
    """(Preset, Game, Gaussian P0) of a game preset; one Game per process (gains are cached)."""
    from equilibrium.presets import preset

    p = preset(preset_name)
    return p, p.game(), p.population()


@functools.lru_cache(maxsize=8)
def _distribution_equilibria(preset_name: str):
    """All fixed points of F_s for the preset's Gaussian P0, sorted by social cost (computed once)."""
    _, game, population = _setup(preset_name)
    return game.fixed_points(population)


def select_equilibrium(equilibria: Sequence[Any]):
    """The selection rule of the study: the lowest-social-cost equilibrium (``None`` if empty).

    ``Game.fixed_points`` returns the equilibria sorted by social cost, so this is the first one.
    """
    if len(equilibria) == 0:
        return None
    return min(equilibria, key=lambda e: e.social_cost)


def x0_seed(seed: int, n_agents: int) -> int:
    """Seed of the initial-state draw of a task: a 63-bit integer derived from (seed, N).

    ``numpy.random.SeedSequence([seed, N])``'s first 64-bit word, shifted to 63 bits. Deriving it
    from the pair makes the draws of different N independent (the residuals of the log-log
    regression over N are then independent) while every (seed, N) stays reproducible.
    """
    if isinstance(n_agents, bool) or not isinstance(n_agents, int | np.integer) or n_agents < 2:
        raise ValueError(f"n_agents must be an integer >= 2, got {n_agents!r}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    word = np.random.SeedSequence([int(seed), int(n_agents)]).generate_state(1, np.uint64)[0]
    return int(word) >> 1


def initial_states(preset_name: str, n_agents: int, seed: int) -> np.ndarray:
    """X0 (N, n): ``P0.sample(N, numpy.random.default_rng(x0_seed(seed, N)))``, P0 the preset's.

    The deviation env (``envs.deviation``, ``initial_states="fixed"``) draws its X0 the same way
    from ``x0_seed``, so the RL deviators of the known setting face exactly this X0.
    """
    _, _, population = _setup(preset_name)
    rng = np.random.default_rng(x0_seed(seed, n_agents))
    return np.asarray(population.sample(int(n_agents), rng), dtype=float)


# ---------------------------------------------------------------------------------------------
# Rows
# ---------------------------------------------------------------------------------------------


def _eps_stats(values: np.ndarray, prefix: str) -> dict[str, float]:
    v = np.asarray(values, dtype=float)
    out = {f"{prefix}_mean": float(v.mean()), f"{prefix}_max": float(v.max())}
    qs = np.quantile(v, [q for _, q in _QUANTILES])
    out.update({f"{prefix}_{name}": float(x) for (name, _), x in zip(_QUANTILES, qs, strict=True)})
    return out


def _realized_mean_path(eq, X0: np.ndarray, choice: np.ndarray) -> np.ndarray:
    """(K+1, n) mean of the N agents playing eq's laws from X0 (eq:ctr), in O(K n).

    The laws are affine in the state, so the mean obeys x̄_{k+1} = Acl_k x̄_k − Bd Σ_j ν_j k_k^j with
    ν_j = counts_j / N (the same recursion as each agent's, with the feedforwards averaged).
    """
    game = eq.game
    K = game.steps
    nu = np.bincount(choice, minlength=game.l) / len(choice)
    ff = np.einsum("j,kjm->km", nu, eq.tracking.feedforward)
    path = np.empty((K + 1, game.n))
    path[0] = X0.mean(axis=0)
    for k in range(K):
        path[k + 1] = game.gains.Acl[k] @ path[k] - game.Bd @ ff[k]
    return path


def _equilibrium_fields(eq, X0: np.ndarray, n_equilibria: int) -> dict[str, Any]:
    game = eq.game
    choice = eq.choice(X0)
    realized = np.bincount(choice, minlength=game.l) / len(X0)
    path = _realized_mean_path(eq, X0, choice)
    out: dict[str, Any] = {
        "n_equilibria": int(n_equilibria),
        "social_cost": float(eq.social_cost),
        "residual": float(eq.residual),
        "mean_path_error": float(np.max(np.linalg.norm(path - eq.mean_path, axis=1))),
    }
    out.update({f"split_{j}": float(eq.split[j]) for j in range(game.l)})
    out.update({f"realized_split_{j}": float(realized[j]) for j in range(game.l)})
    return out


def _study_equilibrium(preset_name: str, setting: str, X0: np.ndarray):
    """(selected equilibrium or None, number of equilibria) for a setting (module docstring)."""
    from equilibrium import Empirical

    _, game, _ = _setup(preset_name)
    if setting == "known":
        eqs = game.fixed_points(Empirical(X0), allow_empty=True)
    elif setting == "distribution":
        eqs = _distribution_equilibria(preset_name)
    else:
        raise ValueError(f"setting must be one of {SETTINGS}, got {setting!r}")
    return select_equilibrium(eqs), len(eqs)


def exact_row(preset_name: str, setting: str, X0: np.ndarray) -> dict[str, Any]:
    """The exact-oracle columns of one task (module docstring): ε statistics, equilibrium fields.

    ``eps_*``: realized ε_i over the N agents of X0 (``best_responses``); for the distribution
    setting also ``interim_eps_*`` (``interim_exploitability`` at each agent's own x_{i,0}).
    """
    from equilibrium import best_responses, interim_exploitability

    _, game, _ = _setup(preset_name)
    X0 = np.asarray(X0, dtype=float)
    N = X0.shape[0]
    eq, n_eq = _study_equilibrium(preset_name, setting, X0)
    row: dict[str, Any] = {"N": N, "n_equilibria": n_eq}
    if eq is None:
        return row
    row.update(_equilibrium_fields(eq, X0, n_eq))
    res = best_responses(game, eq, X0)
    row.update(_eps_stats(res.eps, "eps"))
    eq_cost = float(np.mean(res.equilibrium_cost))
    row["eq_cost_mean"] = eq_cost
    row["eps_rel_mean"] = row["eps_mean"] / eq_cost if eq_cost > 0 else float("nan")
    row["br_switch_share"] = float(np.mean(res.best_response_target != eq.choice(X0)))
    if setting == "distribution":
        interim = interim_exploitability(game, eq, X0, N)
        row.update(_eps_stats(interim.eps, "interim_eps"))
    return row


def _rl_row(task: Task, preset_name: str, setting: str, method: str, X0: np.ndarray) -> dict:
    """Train and evaluate an RL deviator for the task (module docstring); its row columns."""
    _, game, _ = _setup(preset_name)
    eq, n_eq = _study_equilibrium(preset_name, setting, X0)
    row: dict[str, Any] = {"N": X0.shape[0], "n_equilibria": n_eq}
    if eq is None:
        return row
    row.update(_equilibrium_fields(eq, X0, n_eq))
    row.update(rl_evaluation(
        method, game, eq, X0, setting=setting, seed=task.seed, profile=task["rl_profile"],
        preset_name=preset_name,
    ))
    return row


def check_rl_available() -> None:
    """ConfigError naming what is missing if the RL deviators (``agents.deviators``) cannot run."""
    try:
        import agents.deviators  # noqa: F401
        import envs.deviation  # noqa: F401
    except ImportError as exc:
        raise ConfigError(
            f"the RL methods need agents.deviators, envs.deviation and stable-baselines3 "
            f"(pip install -e '.[rl]'); import failed: {exc}"
        ) from exc


def _eval_seed(seed: int) -> int:
    """First evaluation-episode seed of a task: (seed + 1) · 10⁶, disjoint from training's seeds
    (seed, seed + 1, …) and from other tasks' evaluation seeds (fewer than 10⁶ episodes)."""
    return (int(seed) + 1) * 10**6


def rl_evaluation(method: str, game, eq, X0: np.ndarray, *, setting: str, seed: int,
                  profile: str, preset_name: str | None = None) -> dict[str, Any]:
    """Train an RL deviator (``agents.deviators.train_deviator``) and evaluate it paired.

    ``known``: the deviation env in "fixed" mode with this X0 (drawn from ``x0_seed(seed, N)``,
    checked) and the Empirical(X0) equilibrium, a deviator index drawn per episode; ``distribution``:
    "resample" mode, X0 ~ P0 per episode, the Gaussian equilibrium. Both: the others play the
    lowest-social-cost equilibrium (``selection=0``), the deviator task's default observation and
    residual form, training seeded with ``seed``, evaluation episodes seeded from
    :func:`_eval_seed` (independent across the study's seeds). Returns the RL columns of a row.
    """
    from agents.deviators import TARGET_OPTIONS_FORM, DeviationTask, evaluate_deviator, train_deviator
    from agents.profiles import profile as get_profile

    N = int(X0.shape[0])
    preset_name = preset_name or _preset_of(game)
    mode = "fixed" if setting == "known" else "resample"
    algo = _RL_ALGO[method]
    form = TARGET_OPTIONS_FORM if method == "ppo_options" else {}
    dtask = DeviationTask(
        n_agents=N, preset=preset_name, initial_states=mode, x0_seed=x0_seed(seed, N), selection=0, **form
    )
    env = dtask.make_env()
    base = env.unwrapped
    if mode == "fixed" and not np.array_equal(base.fixed_initial_states, X0):
        raise RuntimeError("the deviation env drew other initial states than the study's X0")
    if not np.allclose(base.equilibrium.split, eq.split, rtol=0, atol=1e-9):
        raise RuntimeError(
            f"the deviation env's equilibrium (split {base.equilibrium.split}) is not the study's "
            f"(split {eq.split})"
        )
    prof = get_profile(profile)
    deviator = train_deviator(dtask, algo, prof, seed=int(seed))
    ev = evaluate_deviator(deviator, n_episodes=prof.eval_episodes, eval_seed=_eval_seed(seed), env=env)
    return {
        "rl_gain": ev.gain_mean,
        "rl_gain_ci_low": ev.gain_ci_low,
        "rl_gain_ci_high": ev.gain_ci_high,
        "exact_gain": ev.exact_gain_mean,
        "exact_gain_ci_low": ev.exact_gain_ci_low,
        "exact_gain_ci_high": ev.exact_gain_ci_high,
        "recovery_share": ev.recovery,
        "recovery_share_ci_low": ev.recovery_ci_low,
        "recovery_share_ci_high": ev.recovery_ci_high,
        "rl_deviator_cost_mean": ev.deviator_cost_mean,
        "rl_equilibrium_cost_mean": ev.equilibrium_cost_mean,
        "eval_episodes": ev.n_episodes,
        "train_steps": int(deviator.timesteps),
        "train_env_steps": int(deviator.extra.get("env_steps", deviator.timesteps)),
        "train_time_s": float(deviator.wall_time),
    }


def _preset_of(game) -> str:
    from equilibrium.presets import PRESETS

    for name in PRESETS:
        if _setup(name)[1] is game:
            return name
    raise ValueError("game is not the cached game of a preset; pass preset_name")


def _blank_row(l: int) -> dict[str, Any]:
    row = dict.fromkeys(ROW_COLUMNS)
    row.update({f"split_{j}": None for j in range(l)})
    row.update({f"realized_split_{j}": None for j in range(l)})
    return row


def check_methods(methods: Iterable[str]) -> None:
    """ConfigError for a method that is neither ``"exact"`` nor one of :data:`RL_METHODS`."""
    bad = [m for m in methods if m != EXACT and m not in RL_METHODS]
    if bad:
        raise ConfigError(
            f"methods: unknown method(s) {bad}; allowed: {EXACT!r} and the RL deviators "
            f"{', '.join(repr(m) for m in RL_METHODS)}"
        )


def epsilon_task(task: Task) -> dict[str, Any]:
    """The sweep task function of the study: one (N, seed, setting, method) → one row.

    Task parameters: ``preset`` (game preset), ``n_agents`` (N ≥ 2), ``setting`` ("known" or
    "distribution"), ``method`` ("exact" or an RL algorithm), ``rl_profile``; ``task.seed``.
    Deterministic given the task, except the timing columns (module docstring).
    """
    t0 = time.perf_counter()
    preset_name = task["preset"]
    N = task["n_agents"]
    setting = task["setting"]
    method = task["method"]
    if setting not in SETTINGS:
        raise ValueError(f"setting must be one of {SETTINGS}, got {setting!r}")
    check_methods([method])
    _, game, _ = _setup(preset_name)
    X0 = initial_states(preset_name, N, task.seed)
    row = _blank_row(game.l)
    if method == EXACT:
        row.update(exact_row(preset_name, setting, X0))
    else:
        row.update(_rl_row(task, preset_name, setting, method, X0))
    row["wall_time_s"] = time.perf_counter() - t0
    return row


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
    """(mean, low, high, n) of the finite values: Student-t interval; NaN bounds when n < 2."""
    from scipy import stats

    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    n = int(v.size)
    if n == 0:
        return float("nan"), float("nan"), float("nan"), 0
    mean = float(v.mean())
    if n < 2:
        return mean, float("nan"), float("nan"), n
    half = float(stats.t.ppf(0.5 + level / 2, n - 1) * v.std(ddof=1) / math.sqrt(n))
    return mean, mean - half, mean + half, n


def geometric_mean_ci(values: Sequence[float], level: float = 0.95) -> tuple[float, float, float]:
    """Geometric mean of the finite positive values and its interval: 10^(mean ± t·se of log10).

    The scale on which the log-log fits are made (ε is right-skewed over seeds: a few agents near a
    basin boundary dominate some draws), so these markers and the fitted lines are comparable.
    """
    from scipy import stats

    v = np.asarray([x for x in values if math.isfinite(x) and x > 0], dtype=float)
    if v.size == 0:
        return float("nan"), float("nan"), float("nan")
    z = np.log10(v)
    centre = float(z.mean())
    if v.size < 2:
        return 10.0**centre, float("nan"), float("nan")
    half = float(stats.t.ppf(0.5 + level / 2, v.size - 1) * z.std(ddof=1) / math.sqrt(v.size))
    return 10.0**centre, 10.0 ** (centre - half), 10.0 ** (centre + half)


def _ratio_ci(num: Sequence[float], den: Sequence[float], level: float = 0.95):
    """Ratio of means over seeds with its delta-method t-interval (as ``agents.ratio_ci_delta``)."""
    from scipy import stats

    pairs = [(a, b) for a, b in zip(num, den, strict=True) if math.isfinite(a) and math.isfinite(b)]
    if not pairs:
        return float("nan"), float("nan"), float("nan")
    a = np.array([p[0] for p in pairs])
    b = np.array([p[1] for p in pairs])
    if b.mean() == 0:
        return float("nan"), float("nan"), float("nan")
    R = float(a.mean() / b.mean())
    if a.size < 2:
        return R, float("nan"), float("nan")
    C = np.cov(a, b, ddof=1)
    var = (C[0, 0] - 2 * R * C[0, 1] + R * R * C[1, 1]) / (a.size * b.mean() ** 2)
    half = float(stats.t.ppf(0.5 + level / 2, a.size - 1) * math.sqrt(max(var, 0.0)))
    return R, R - half, R + half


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
    """OLS of log10 y on log10 N (points with finite y > 0); ``None`` with < 2 distinct N."""
    from scipy import stats

    N = np.asarray(N, dtype=float)
    y = np.asarray(y, dtype=float)
    keep = np.isfinite(y) & (y > 0) & np.isfinite(N) & (N > 0)
    N, y = N[keep], y[keep]
    if np.unique(N).size < 2:
        return None
    x, z = np.log10(N), np.log10(y)
    n = x.size
    xm = float(x.mean())
    sxx = float(np.sum((x - xm) ** 2))
    slope = float(np.sum((x - xm) * (z - z.mean())) / sxx)
    intercept = float(z.mean() - slope * xm)
    resid = z - (intercept + slope * x)
    sst = float(np.sum((z - z.mean()) ** 2))
    r2 = 1.0 - float(np.sum(resid**2)) / sst if sst > 0 else 1.0
    if n > 2:
        s = float(np.sqrt(np.sum(resid**2) / (n - 2)))
        se = s / math.sqrt(sxx)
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


# ---------------------------------------------------------------------------------------------
# Output
# ---------------------------------------------------------------------------------------------

_EXACT_TABLE = (
    "setting", "N", "n_seeds", "eps_mean", "eps_mean_ci_low", "eps_mean_ci_high", "eps_mean_gmean",
    "eps_max", "eps_q50", "interim_eps_mean", "eps_rel_mean", "n_equilibria",
)
_RL_TABLE = (
    "setting", "method", "N", "n_seeds", "rl_gain", "rl_gain_ci_low", "rl_gain_ci_high",
    "exact_gain", "recovery_share", "recovery_share_ci_low", "recovery_share_ci_high",
    "train_steps", "train_env_steps",
)
_SLOPE_TABLE = (
    "setting", "statistic", "slope", "slope_ci_low", "slope_ci_high", "r2", "n_points", "n_min",
    "n_max",
)


def _csv_text(rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> str:
    import csv
    import io

    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for r in rows:
        writer.writerow(["" if r.get(c) is None else (repr(r[c]) if isinstance(r[c], float)
                         else r[c]) for c in columns])
    return buffer.getvalue()


def _markdown_table(rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> str:
    def cell(v: Any) -> str:
        if v is None:
            return ""
        if isinstance(v, float):
            return format(v, ".4g")
        return str(v)

    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(cell(r.get(c)) for c in columns) + " |" for r in rows]
    return "\n".join(lines)


def _tables(analysis: StudyAnalysis) -> dict[str, tuple[list, tuple]]:
    exact = [r for r in analysis.summary if r["method"] == EXACT]
    rl = [r for r in analysis.summary if r["method"] != EXACT]
    out = {"exact": (exact, _EXACT_TABLE), "rl": (rl, _RL_TABLE)}
    out["slopes"] = (analysis.slopes, _SLOPE_TABLE)
    return out


def summary_text(analysis: StudyAnalysis) -> str:
    """The printed summary: ε per setting × N, the RL table (if any) and the fitted slopes."""
    parts = []
    tables = _tables(analysis)
    rows, cols = tables["exact"]
    if rows:
        parts.append("Exact ε over agents (mean over seeds, 95% CI):\n" + format_table(rows, cols))
    rows, cols = tables["rl"]
    if rows:
        parts.append("RL deviators (mean over seeds, 95% CI):\n" + format_table(rows, cols))
    rows, cols = tables["slopes"]
    if rows:
        parts.append(
            f"Log-log slopes of ε vs N (per-seed values, N >= {analysis.fit_min_n}, 95% CI):\n"
            + format_table(rows, cols)
        )
    if analysis.n_failed:
        parts.append(f"{analysis.n_failed} task(s) failed and are not included (see results.csv)")
    return "\n\n".join(parts)


def write_outputs(
    analysis: StudyAnalysis, out_dir: str | Path, config: EpsilonStudyConfig | None = None,
    plots: bool = True,
) -> dict[str, Path]:
    """Write ``summary.csv``, ``slopes.csv``, ``summary.md`` and the plots into ``out_dir``."""
    out_dir = Path(out_dir)
    paths: dict[str, Path] = {}
    columns = ["setting", "method", "N", "n_seeds"]
    for stat in AGGREGATED:
        columns += [stat, f"{stat}_ci_low", f"{stat}_ci_high"]
    for stat in GEOMETRIC:
        columns += [f"{stat}_gmean", f"{stat}_gmean_ci_low", f"{stat}_gmean_ci_high"]
    paths["summary_csv"] = atomic_write_text(
        out_dir / SUMMARY_CSV, _csv_text(analysis.summary, columns)
    )
    slope_cols = [
        "setting", "method", "statistic", "slope", "slope_ci_low", "slope_ci_high", "slope_se",
        "intercept_log10", "r2", "n_points", "n_min", "n_max",
    ]
    paths["slopes_csv"] = atomic_write_text(out_dir / SLOPES_CSV, _csv_text(analysis.slopes, slope_cols))
    figures: dict[str, Path] = {}
    if plots:
        from experiments import epsilon_plots

        figures = epsilon_plots.plot_study(analysis, out_dir)
        paths.update(figures)
    md = ["# ε-Nash study", ""]
    if config is not None:
        md += [
            f"Game preset `{config.preset}`; N = {list(config.n_agents)}; seeds "
            f"{list(config.seeds)}; settings {list(config.settings)}; methods "
            f"{list(config.methods)} (RL profile `{config.rl_profile}`).",
            "",
        ]
    md += [
        "ε_i = J_i(equilibrium) − min over agent i's controls of J_i (others unchanged), exact. "
        "`eps_*`: realized (ex post) ε over the N agents; `interim_eps_*` (distribution setting): "
        "the agent knows only its own initial state and P0. Mean over seeds with 95% t-intervals; "
        "`*_gmean`: geometric mean over seeds (the scale of the log-log fits and of the plot). "
        "RL rows with a single seed carry that run's interval over its paired evaluation episodes. "
        "`recovery_share` = rl_gain / exact_gain on the same evaluation episodes.",
        "",
    ]
    for title, key in (("Exact ε", "exact"), ("RL deviators", "rl"), ("Log-log slopes", "slopes")):
        rows, cols = _tables(analysis)[key]
        if rows:
            md += [f"## {title}", "", _markdown_table(rows, cols), ""]
    for name, path in figures.items():
        md += [f"![{name}]({path.name})", ""]
    paths["summary_md"] = atomic_write_text(out_dir / SUMMARY_MD, "\n".join(md))
    return paths


def report(out_dir: str | Path, fit_min_n: int | None = None, plots: bool = True) -> StudyAnalysis:
    """Re-analyze a finished (or partial) study directory: read its task records, rewrite
    ``summary.csv``, ``slopes.csv``, ``summary.md`` and the plots, and return the analysis.

    ``fit_min_n`` defaults to the value of the study config stored in ``run.json``.
    """
    import json

    from experiments.config import from_mapping
    from experiments.results import RUN_FILE, flatten_record
    from experiments.sweep import load_records, load_tasks

    out_dir = Path(out_dir)
    run = json.loads((out_dir / RUN_FILE).read_text(encoding="utf-8"))
    config = None
    if run.get("config"):
        config = from_mapping(EpsilonStudyConfig, run["config"], where=str(out_dir / RUN_FILE))
    if fit_min_n is None:
        fit_min_n = config.fit_min_n if config is not None else 2
    tasks = load_tasks(out_dir)
    records = [r for r in load_records(out_dir, tasks) if r is not None]
    analysis = analyze([flatten_record(r) for r in records], fit_min_n=fit_min_n)
    write_outputs(analysis, out_dir, config, plots=plots)
    return analysis


# ---------------------------------------------------------------------------------------------
# Command
# ---------------------------------------------------------------------------------------------


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``epsilon`` beyond those of :func:`experiments.cli.add_epsilon_arguments`."""
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")


def main(args: argparse.Namespace) -> int:
    """``collective-choice epsilon``: run the study's sweep, analyze, write and print the summary."""
    from experiments.cli import sweep_options
    from experiments.sweep import SweepDirError, SweepLockedError, run_sweep

    study: EpsilonStudyConfig = args.study
    check_methods(study.methods)
    if any(m != EXACT for m in study.methods):
        check_rl_available()
    tasks = study.tasks()
    t0 = time.perf_counter()
    options = sweep_options(args)
    options["summary"] = False
    try:
        result = run_sweep(tasks, epsilon_task, study.out, **options)
    except (SweepDirError, SweepLockedError) as exc:
        print(f"collective-choice epsilon: error: {exc}", file=sys.stderr)
        return 2
    analysis = analyze(result.rows, fit_min_n=study.fit_min_n)
    paths = write_outputs(analysis, study.out, study, plots=not getattr(args, "no_plots", False))
    elapsed = time.perf_counter() - t0
    print(summary_text(analysis))
    for r in result.failed[:10]:
        err = r.get("error") or {}
        print(f"  error in {r['task_id']} {r['params']}: {err.get('type')}: {err.get('message')}")
    print(
        f"\n{len(tasks)} task(s): ran {result.n_run}, skipped {result.n_skipped} (already done), "
        f"{len(result.failed)} failed; {elapsed:.1f} s. Results in {study.out}/: results.csv, "
        f"run.json, {', '.join(sorted(p.name for p in paths.values()))}"
    )
    sys.stdout.flush()
    return 0 if result.ok else 1
