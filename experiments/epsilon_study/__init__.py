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

in the exact discrete game (Theorem 9 (``theorem:nash``) made quantitative), computed by the exact
oracle :mod:`equilibrium.oracle` (``best_responses``).

* ``setting = "known"`` (paper section 3): the agents know X0. All fixed points of the finite
  split map F for Empirical(X0) are computed (Theorem 5 (``theorem:fixed1``) / eq:finiteop), the
  lowest-social-cost one is selected and every agent plays its laws u = −K_k x − k_k^{c_i}
  (eq. (8) eq:ctr). ``eps_*`` are statistics over the N agents of the exact ε_i. If F has no fixed point
  (possible for l = 2, Theorem 5 (``theorem:fixed1``) (iii)), ``n_equilibria = 0`` and the ε columns are
  empty.
* ``setting = "distribution"`` (section 4): the agents know only P0. The fixed points of F_s for the
  Gaussian P0 are computed once per process (Theorem 6 (``lemma:existance11``)), the lowest-social-cost
  one is selected, and the agents play its laws from the drawn X0. Two gaps are reported:
  ``eps_*`` — the realized (ex post) ε_i: agent i's best response knowing the realized X0 (hence
  the others' realized trajectories); ``interim_eps_*`` — the interim ε_i(x_{i,0}): agent i knows
  its own x_{i,0} and P0 only and best-responds in expectation over the others' draws
  (:func:`equilibrium.interim_exploitability`, exact closed form). The interim gap is what a
  deviator that cannot observe the others can at most gain on average; the ex post gap also counts
  what it would gain from knowing the realized sample.
* ``method = "exact"``: the oracle only. Any other ``method`` is a name of the RL method registry
  ``agents.methods`` (one name = one recipe: algorithm, task form, hyper-parameters; the default
  deviator ``"ppo_hybrid_value"`` chooses a target at k = 1 (seeing causal model-based value features)
  and corrects that target's equilibrium law; ``"ppo_hybrid"`` (the same without the features),
  ``"ppo_options"``, ``"ppo_residual"``, ``"sac_hybrid"`` … are the others). It is trained with
  stable-baselines3 in the deviation env (``envs.deviation``, the others playing the same MFG laws
  as above: ``known`` — fixed X0 and the Empirical(X0) equilibrium, ``distribution`` — X0 resampled
  from P0 at every episode and the Gaussian equilibrium) with the task's seed and the ``rl_profile``
  budget, reporting its training progress under the sweep's bar (``experiments.progress``), then
  evaluated on paired episodes (the same initial states played by the learned policy, by the
  equilibrium law and by the exact best response): ``rl_gain`` = mean of J^eq − J^RL (95 %
  t-interval over the episodes), ``exact_gain`` = mean of J^eq − J^br = mean ε of the evaluated
  deviators on the same initial states, ``recovery_share`` = rl_gain / exact_gain (delta-method
  interval), ``ceiling_gain`` = the mean gain of the one-step ceiling (equilibrium control at k = 0,
  exact best response from k = 1 on; ``equilibrium.oracle.one_step_ceiling``) and ``ceiling_share``
  = rl_gain / ceiling_gain (delta-method interval).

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

from experiments.epsilon_study.report import (
    SLOPES_CSV,
    SUMMARY_CSV,
    SUMMARY_MD,
    add_arguments,
    main,
    report,
    summary_text,
    write_outputs,
)
from experiments.epsilon_study.statistics import (
    AGGREGATED,
    GEOMETRIC,
    SLOPE_STATISTICS,
    PowerLawFit,
    StudyAnalysis,
    aggregate,
    analyze,
    fit_power_law,
    geometric_mean_ci,
    mean_ci,
)
from experiments.epsilon_study.tasks import (
    EXACT,
    RL_METHODS,
    ROW_COLUMNS,
    SETTINGS,
    EpsilonStudyConfig,
    check_methods,
    check_rl_available,
    epsilon_task,
    exact_row,
    initial_states,
    rl_evaluation,
    select_equilibrium,
    x0_seed,
)

__all__ = [
    "AGGREGATED",
    "EXACT",
    "GEOMETRIC",
    "RL_METHODS",
    "ROW_COLUMNS",
    "SETTINGS",
    "SLOPES_CSV",
    "SLOPE_STATISTICS",
    "SUMMARY_CSV",
    "SUMMARY_MD",
    "EpsilonStudyConfig",
    "PowerLawFit",
    "StudyAnalysis",
    "add_arguments",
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
