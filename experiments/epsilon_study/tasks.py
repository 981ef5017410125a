"""The study's tasks: its config, the task grid and what one task measures (:mod:`experiments.epsilon_study`)."""

from __future__ import annotations

import functools
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from agents.methods import METHODS as _RL_REGISTRY
from experiments.config import ConfigError
from experiments.sweep import Task, grid

SETTINGS = ("known", "distribution")
EXACT = "exact"
#: The RL deviators: the names of the method registry (``agents.methods``; one name = one recipe).
RL_METHODS = tuple(_RL_REGISTRY)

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
    "ceiling_gain",  # one-step ceiling (equilibrium.oracle.ceiling) on the same evaluation episodes
    "ceiling_share",  # rl_gain / ceiling_gain
    "ceiling_share_ci_low",
    "ceiling_share_ci_high",
    "train_steps",  # learner steps: env steps, or decisions for "ppo_options" / "ppo_hybrid"
    "train_env_steps",  # env steps (decisions × K for "ppo_options")
    "train_time_s",
    "wall_time_s",
)


# ---------------------------------------------------------------------------------------------
# The ε-Nash study (issue 7)
# ---------------------------------------------------------------------------------------------

Setting = Literal["known", "distribution"]


@dataclass(frozen=True)
class EpsilonStudyConfig:
    """Parameters of an ε-Nash study: one run per (N, seed, setting, method).

    Fields
    ------
    preset : name of the game preset (defined in ``equilibrium/presets.py``; not checked here).
    n_agents : population sizes N (each >= 2).
    seeds : run seeds, one run per seed; alternatively give ``n_seeds`` (and optionally
        ``base_seed``) and the seeds become ``base_seed, ..., base_seed + n_seeds - 1``.
    settings : ``"known"``: the agents know all initial states (paper section 3, fixed points of
        F); ``"distribution"``: they only know the initial distribution (section 4, F_s).
    methods : how ε is measured: ``"exact"`` (the exact best-response oracle) or an RL deviator
        (a name of the registry ``agents.methods``, e.g. ``"ppo_hybrid"``, ``"ppo_options"``,
        ``"ppo_residual"``).
    rl_profile : training budget of the RL deviators (``agents.profiles``: ``"quick"``, ``"full"``,
        or ``"test"``, seconds per deviator, for smoke tests only).
    rl_n_agents, rl_settings : the RL methods run only at those of ``n_agents`` / ``settings``
        that are listed here (empty: all); the exact oracle always runs on the whole grid.
    rl_n_seeds : the RL methods run only on the first ``rl_n_seeds`` seeds (None: all).
    fit_min_n : smallest N used in the log-log fits of ε against N (the analysis, not the runs).
    backend, workers : where the runs execute (see :func:`experiments.sweep.run_sweep`).
    out : output directory of the sweep.

    Each field is one flag of ``collective-choice epsilon`` (``n_agents`` → ``--n-agents``), its help
    and metavar in the field's metadata (:mod:`agents.dataclass_cli`); ``cli_group = "execution"``
    marks the fields shown as execution options (they do not count as study options).
    """

    preset: str = field(metadata={"help": "game preset name (equilibrium/presets.py)"})
    n_agents: tuple[int, ...] = field(
        default=(10, 100, 1000),
        metadata={"range": (2, None), "min_items": 1, "metavar": "N", "help": "population sizes"},
    )
    seeds: tuple[int, ...] = field(
        default=(),
        metadata={"range": (0, 2**63 - 1), "metavar": "S", "help": "run seeds, e.g. 0 1 2 or 0-9"},
    )
    n_seeds: int | None = field(
        default=None, metadata={"range": (1, None), "help": "number of seeds (instead of --seeds)"}
    )
    base_seed: int = field(
        default=0,
        metadata={"range": (0, 2**63 - 1), "help": "first seed with --n-seeds (default 0)"},
    )
    settings: tuple[Setting, ...] = field(
        default=("known", "distribution"),
        metadata={
            "min_items": 1,
            "metavar": "SETTING",
            "help": "known (initial states known, paper section 3) and/or distribution (section 4)",
        },
    )
    methods: tuple[str, ...] = field(
        default=("exact",),
        metadata={
            "min_items": 1,
            "metavar": "M",
            "help": "exact and/or RL methods by their registry names (agents/methods.py: ppo_hybrid, "
            "ppo_options, ppo_residual, sac_residual, td3_residual, ...)",
        },
    )
    rl_profile: Literal["quick", "full", "test"] = field(
        default="quick", metadata={"help": "RL training budget (test: smoke)"}
    )
    rl_n_agents: tuple[int, ...] = field(
        default=(), metadata={"range": (2, None), "metavar": "N", "help": "N values of the RL methods"}
    )
    rl_settings: tuple[Setting, ...] = field(
        default=(), metadata={"metavar": "SETTING", "help": "settings of RL methods"}
    )
    rl_n_seeds: int | None = field(
        default=None,
        metadata={"range": (1, None), "help": "RL methods on the first K seeds only"},
    )
    fit_min_n: int = field(
        default=2, metadata={"range": (2, None), "help": "smallest N of the log-log slope fits"}
    )
    # Where the runs execute, not what the study is (the CLI's "execution" options).
    backend: Literal["local", "ray"] = field(
        default="local", metadata={"cli_group": "execution", "help": "local process pool or Ray"}
    )
    workers: int = field(
        default=2,
        metadata={"range": (1, None), "cli_group": "execution", "help": "local worker processes / Ray CPUs"},
    )
    out: str = field(
        default="results/epsilon",
        metadata={"cli_group": "execution", "metavar": "DIR", "help": "output directory of the sweep"},
    )

    def __post_init__(self) -> None:
        problems = []
        if not self.preset:
            problems.append("preset: must be a non-empty game preset name")
        for name in ("n_agents", "seeds", "settings", "methods", "rl_n_agents", "rl_settings"):
            values = getattr(self, name)
            if len(set(values)) != len(values):
                problems.append(f"{name}: duplicate values in {list(values)}")
        if any(not m or m != m.strip() for m in self.methods):
            problems.append(f"methods: names must be non-empty words, got {list(self.methods)}")
        if self.n_seeds is not None:
            expanded = tuple(range(self.base_seed, self.base_seed + self.n_seeds))
            if self.seeds not in ((), expanded):
                problems.append(
                    f"seeds and n_seeds both given and inconsistent: seeds={list(self.seeds)}, "
                    f"n_seeds={self.n_seeds}, base_seed={self.base_seed}; give one of them"
                )
            else:
                # Canonical form: the explicit seed list (so equal studies compare equal).
                object.__setattr__(self, "seeds", expanded)
        elif not self.seeds:
            object.__setattr__(self, "seeds", (self.base_seed,))
        if not problems:
            object.__setattr__(self, "n_seeds", None)
            object.__setattr__(self, "base_seed", 0)
        if problems:
            raise ConfigError(problems)

    def tasks(self) -> list:
        """The study's runs as :class:`experiments.sweep.Task` objects, in a stable order.

        Order: N (outer), then setting, then method, then seed (inner). Every task carries
        ``preset``, ``n_agents``, ``setting``, ``method`` and ``rl_profile`` and the run seed
        (the same seed for every method, so methods are compared on common random numbers).
        Tasks of methods other than ``"exact"`` are kept only at ``rl_n_agents``,
        ``rl_settings`` and the first ``rl_n_seeds`` seeds (when these are given).
        """
        tasks = grid(
            {
                "n_agents": self.n_agents,
                "setting": self.settings,
                "method": self.methods,
            },
            seeds=self.seeds,
            constants={"preset": self.preset, "rl_profile": self.rl_profile},
        )
        rl_seeds = set(self.seeds[: self.rl_n_seeds] if self.rl_n_seeds else self.seeds)

        def keep(t) -> bool:
            return t["method"] == "exact" or (
                (not self.rl_n_agents or t["n_agents"] in self.rl_n_agents)
                and (not self.rl_settings or t["setting"] in self.rl_settings)
                and t.seed in rl_seeds
            )

        return [t for t in tasks if keep(t)]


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
    """(K+1, n) mean of the N agents playing eq's laws from X0 (eq. (8) eq:ctr), in O(K n).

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
    from experiments.progress import task_reporter

    report = task_reporter(task.task_id, f"{method} N={X0.shape[0]} {setting} seed {task.seed}")
    row.update(rl_evaluation(
        method, game, eq, X0, setting=setting, seed=task.seed, profile=task["rl_profile"],
        preset_name=preset_name, progress=report,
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
                  profile: str, preset_name: str | None = None, progress=None) -> dict[str, Any]:
    """Train the registered RL method ``method`` (``agents.methods.train_method``) and evaluate it paired.

    ``known``: the deviation env in "fixed" mode with this X0 (drawn from ``x0_seed(seed, N)``,
    checked) and the Empirical(X0) equilibrium, a deviator index drawn per episode; ``distribution``:
    "resample" mode, X0 ~ P0 per episode, the Gaussian equilibrium. Both: the others play the
    lowest-social-cost equilibrium (``selection=0``), the deviator task's default observation and
    residual form, training seeded with ``seed``, evaluation episodes seeded from
    :func:`_eval_seed` (independent across the study's seeds). ``progress``: an optional
    ``report(done, total)`` called during training (:mod:`experiments.progress`). Returns the RL
    columns of a row, with the one-step ceiling of the same evaluation episodes.
    """
    from agents import _sb3
    from agents.deviators import DeviationTask, evaluate_deviator
    from agents.methods import method as get_method
    from agents.methods import train_method
    from agents.profiles import profile as get_profile

    N = int(X0.shape[0])
    preset_name = preset_name or _preset_of(game)
    mode = "fixed" if setting == "known" else "resample"
    rl = get_method(method)
    base_task = DeviationTask(n_agents=N, preset=preset_name, initial_states=mode, x0_seed=x0_seed(seed, N),
                              selection=0)
    dtask = rl.task(base_task)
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
    total = int(prof.timesteps[rl.budget_key()])
    deviator = train_method(rl, base_task, prof, seed=int(seed), callback=_sb3.progress_callback(progress, total))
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
        "ceiling_gain": ev.ceiling_gain_mean,
        "ceiling_share": ev.ceiling_share,
        "ceiling_share_ci_low": ev.ceiling_share_ci_low,
        "ceiling_share_ci_high": ev.ceiling_share_ci_high,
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


# the public name recorded in run.json ("fn"), resolvable through the package's re-export
epsilon_task.__module__ = "experiments.epsilon_study"
