"""The ε-Nash study: task rows against independent recomputations, analysis, the end-to-end command."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import stats

from equilibrium import Empirical, exploitability, interim_exploitability
from equilibrium.presets import preset
from experiments import cli
from experiments.config import load_config
from experiments.epsilon_study import (
    ROW_COLUMNS,
    EpsilonStudyConfig,
    aggregate,
    analyze,
    epsilon_task,
    fit_power_law,
    initial_states,
    mean_ci,
    x0_seed,
)
from experiments.results import read_csv
from experiments.sweep import Task

PRESET = "scalar_binary"
TIMING = {"wall_time_s", "train_time_s"}


def make_task(N: int, seed: int, setting: str, method: str = "exact", profile: str = "quick") -> Task:
    return Task(
        {"preset": PRESET, "n_agents": N, "setting": setting, "method": method, "rl_profile": profile},
        seed=seed,
    )


def draw_x0(N: int, seed: int) -> np.ndarray:
    """The documented recipe of the study's initial states, written out independently."""
    rng = np.random.default_rng(x0_seed(seed, N))
    return preset(PRESET).population().sample(N, rng)


def brute_force_eps(game, X, U, i: int) -> float:
    """ε_i by direct least squares over agent i's K·m controls, one problem per target.

    The others' trajectories X[:, j≠i] are fixed. With S_k the sum of the others' states, agent i's
    discrete cost (docs/conventions.md §1), written out here without the package's cost code, is

        J(u) = Σ_k dt (q/2 |x_k − (x_k + S_k)/N|² + r/2 |u_k|²) + M/2 |x_K − p_j|²,
        x_k = Ad^k x_0 + Σ_{s<k} Ad^{k−1−s} Bd u_s,

    a linear least-squares problem ½|A u − b|² per target j; ε_i = J(given) − min_j min_u J.
    """
    K, N, n = X.shape
    K -= 1
    m = U.shape[2]
    dt, q, r, M = game.dt, game.q, game.r, game.M
    Ad, Bd = game.Ad, game.Bd
    S = X.sum(axis=1) - X[:, i]
    x0 = X[0, i]
    # state map: x_k = Phi_k x0 + G_k u  (G_k: (n, K m))
    Phi = [np.eye(n)]
    for _ in range(K):
        Phi.append(Ad @ Phi[-1])
    G = np.zeros((K + 1, n, K * m))
    for k in range(1, K + 1):
        G[k] = Ad @ G[k - 1]
        G[k][:, (k - 1) * m:k * m] += Bd

    def cost(x_path, u_path, j=None):
        xbar = (x_path + S) / N
        running = dt * (q / 2 * np.sum((x_path[:K] - xbar[:K]) ** 2) + r / 2 * np.sum(u_path**2))
        d2 = np.sum((x_path[K] - game.targets) ** 2, axis=1)
        return running + M / 2 * (d2.min() if j is None else d2[j])

    given = cost(X[:, i], U[:, i])
    best = np.inf
    c = 1.0 - 1.0 / N
    for j in range(game.l):
        rows, rhs = [], []
        for k in range(K):
            rows.append(math.sqrt(dt * q) * c * G[k])
            rhs.append(math.sqrt(dt * q) * (S[k] / N - c * Phi[k] @ x0))
        rows.append(math.sqrt(dt * r) * np.eye(K * m))
        rhs.append(np.zeros(K * m))
        rows.append(math.sqrt(M) * G[K])
        rhs.append(math.sqrt(M) * (game.targets[j] - Phi[K] @ x0))
        A, b = np.vstack(rows), np.concatenate(rhs)
        u = np.linalg.lstsq(A, b, rcond=None)[0]
        x_path = np.stack([Phi[k] @ x0 + G[k] @ u for k in range(K + 1)])
        best = min(best, cost(x_path, u.reshape(K, m)))
    return given - best


def quantile_stats(eps: np.ndarray, prefix: str) -> dict:
    return {
        f"{prefix}_mean": eps.mean(), f"{prefix}_max": eps.max(),
        f"{prefix}_q50": np.percentile(eps, 50), f"{prefix}_q90": np.percentile(eps, 90),
        f"{prefix}_q99": np.percentile(eps, 99),
    }


# --- the task function ---------------------------------------------------------------------------


@pytest.mark.parametrize("N", [2, 5])
@pytest.mark.parametrize("seed", [0, 1])
def test_known_setting_rows_equal_oracle_recomputation(N, seed):
    row = epsilon_task(make_task(N, seed, "known"))
    assert set(ROW_COLUMNS) <= set(row)
    p = preset(PRESET)
    game = p.game()
    X0 = draw_x0(N, seed)
    np.testing.assert_array_equal(initial_states(PRESET, N, seed), X0)
    eqs = game.fixed_points(Empirical(X0))
    eq = min(eqs, key=lambda e: e.social_cost)
    eps = exploitability(game, eq, X0)
    for key, value in quantile_stats(eps, "eps").items():
        assert row[key] == pytest.approx(value, rel=1e-12, abs=1e-15), key
    assert row["n_equilibria"] == len(eqs) and row["N"] == N
    assert row["split_0"] == pytest.approx(eq.split[0]) and row["split_1"] == pytest.approx(eq.split[1])
    assert row["interim_eps_mean"] is None and row["rl_gain"] is None
    assert row["mean_path_error"] < 1e-9  # an Empirical fixed point replicates its mean path


@pytest.mark.parametrize("N", [2, 5])
@pytest.mark.parametrize("seed", [0, 1])
def test_distribution_setting_rows_equal_oracle_recomputation(N, seed):
    row = epsilon_task(make_task(N, seed, "distribution"))
    p = preset(PRESET)
    game = p.game()
    X0 = draw_x0(N, seed)
    eqs = game.fixed_points(p.population())
    eq = min(eqs, key=lambda e: e.social_cost)
    expected = quantile_stats(exploitability(game, eq, X0), "eps")
    expected.update(quantile_stats(interim_exploitability(game, eq, X0, N).eps, "interim_eps"))
    for key, value in expected.items():
        assert row[key] == pytest.approx(value, rel=1e-12, abs=1e-15), key
    assert row["n_equilibria"] == len(eqs)
    realized = np.bincount(eq.choice(X0), minlength=2) / N
    assert row["realized_split_0"] == pytest.approx(realized[0])
    X, _ = eq.rollout(X0)  # the realized mean path of the whole population, simulated
    gap = np.linalg.norm(X.mean(axis=1) - eq.mean_path, axis=1).max()
    assert row["mean_path_error"] == pytest.approx(gap, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("setting", ["known", "distribution"])
def test_every_agents_eps_by_brute_force_least_squares(setting):
    """All N = 5 agents' ε from direct minimization of the cost: mean, max and median of the row."""
    N, seed = 5, 3
    row = epsilon_task(make_task(N, seed, setting))
    p = preset(PRESET)
    game = p.game()
    X0 = draw_x0(N, seed)
    eqs = game.fixed_points(Empirical(X0) if setting == "known" else p.population())
    eq = min(eqs, key=lambda e: e.social_cost)
    X, U = eq.rollout(X0)
    eps = np.array([brute_force_eps(game, X, U, i) for i in range(N)])
    assert np.all(eps > -1e-9)
    scale = max(float(eps.max()), 1e-12)
    assert row["eps_mean"] == pytest.approx(eps.mean(), abs=1e-7 * scale + 1e-11)
    assert row["eps_max"] == pytest.approx(eps.max(), abs=1e-7 * scale + 1e-11)
    assert row["eps_q50"] == pytest.approx(np.median(eps), abs=1e-7 * scale + 1e-11)


def test_task_is_deterministic_and_draws_differ_across_seeds_and_n():
    for setting in ("known", "distribution"):
        a = epsilon_task(make_task(5, 7, setting))
        b = epsilon_task(make_task(5, 7, setting))
        assert {k: v for k, v in a.items() if k not in TIMING} == {
            k: v for k, v in b.items() if k not in TIMING
        }
    assert not np.array_equal(initial_states(PRESET, 5, 0), initial_states(PRESET, 5, 1))
    # different N use independent streams: the first agents are not shared
    assert not np.array_equal(initial_states(PRESET, 5, 0), initial_states(PRESET, 6, 0)[:5])


def test_bad_task_parameters_are_reported():
    with pytest.raises(ValueError, match="setting"):
        epsilon_task(make_task(5, 0, "knwn"))
    with pytest.raises(ValueError, match="unknown method"):
        epsilon_task(make_task(5, 0, "known", method="dqn"))
    with pytest.raises(ValueError, match="n_agents"):
        initial_states(PRESET, 1, 0)


# --- analysis ------------------------------------------------------------------------------------


def test_fit_power_law_matches_scipy_linregress():
    rng = np.random.default_rng(0)
    N = np.repeat([2, 5, 10, 20, 50, 100], 4).astype(float)
    y = 3.0 * N**-1.7 * np.exp(rng.normal(0, 0.3, N.size))
    fit = fit_power_law(N, y)
    ref = stats.linregress(np.log10(N), np.log10(y))
    assert fit.slope == pytest.approx(ref.slope, rel=1e-10)
    assert fit.intercept == pytest.approx(ref.intercept, rel=1e-10)
    assert fit.slope_se == pytest.approx(ref.stderr, rel=1e-10)
    t = stats.t.ppf(0.975, N.size - 2)
    assert fit.slope_ci_low == pytest.approx(ref.slope - t * ref.stderr, rel=1e-10)
    assert fit.r2 == pytest.approx(ref.rvalue**2, rel=1e-10)
    # exact power law: slope exact, zero-width interval; non-positive values are ignored
    exact = fit_power_law([10, 100, 1000, 1000], [1e-2, 1e-4, 1e-6, 0.0])
    assert exact.slope == pytest.approx(-2.0) and exact.n_points == 3
    assert exact.slope_ci_high - exact.slope_ci_low == pytest.approx(0.0, abs=1e-9)
    assert fit_power_law([10, 10], [1.0, 2.0]) is None


def test_aggregate_means_and_t_intervals():
    rows = []
    rng = np.random.default_rng(1)
    values = {N: rng.uniform(0, 1, 5) for N in (10, 100)}
    for N, vals in values.items():
        for s, v in enumerate(vals):
            rows.append({"status": "ok", "setting": "known", "method": "exact", "n_agents": N,
                         "seed": s, "eps_mean": float(v)})
    rows.append({"status": "error", "setting": "known", "method": "exact", "n_agents": 10,
                 "seed": 9, "eps_mean": 100.0})
    rows.append({"status": "ok", "setting": "known", "method": "ppo", "n_agents": 10, "seed": 0,
                 "rl_gain": 1.0, "exact_gain": 4.0})
    rows.append({"status": "ok", "setting": "known", "method": "ppo", "n_agents": 10, "seed": 1,
                 "rl_gain": 2.0, "exact_gain": 2.0})
    summary = aggregate(rows)
    exact = {r["N"]: r for r in summary if r["method"] == "exact"}
    for N, vals in values.items():
        lo, hi = stats.t.interval(0.95, len(vals) - 1, loc=vals.mean(), scale=stats.sem(vals))
        assert exact[N]["n_seeds"] == 5
        assert exact[N]["eps_mean"] == pytest.approx(vals.mean())
        assert exact[N]["eps_mean_ci_low"] == pytest.approx(lo)
        assert exact[N]["eps_mean_ci_high"] == pytest.approx(hi)
    (ppo,) = [r for r in summary if r["method"] == "ppo"]
    assert ppo["recovery_share"] == pytest.approx(1.5 / 3.0)  # ratio of the seed-mean gains
    assert mean_ci([1.0])[1] != mean_ci([1.0])[1]  # NaN interval with one value


def test_rl_filters_of_the_config_keep_exact_everywhere():
    cfg = EpsilonStudyConfig(preset=PRESET, n_agents=(2, 5, 10), seeds=(0, 1, 2),
                             methods=("exact", "ppo"), rl_n_agents=(2, 5, 99), rl_settings=("known",),
                             rl_n_seeds=2)
    tasks = cfg.tasks()
    exact = [t for t in tasks if t["method"] == "exact"]
    rl = [t for t in tasks if t["method"] == "ppo"]
    assert len(exact) == 3 * 2 * 3
    assert sorted((t["n_agents"], t.seed) for t in rl) == [(2, 0), (2, 1), (5, 0), (5, 1)]
    assert {t["setting"] for t in rl} == {"known"}


def test_no_study_option_runs_the_quick_config():
    args = cli.build_parser().parse_args(["epsilon", "--workers", "1", "--out", "x"])
    cfg = cli.epsilon_config_from_args(args)
    quick = load_config("epsilon_quick", EpsilonStudyConfig)
    assert cfg.preset == quick.preset and cfg.n_agents == quick.n_agents and cfg.out == "x"
    assert cfg.methods == quick.methods and cfg.seeds == quick.seeds


# --- end to end ----------------------------------------------------------------------------------


def rl_available() -> bool:
    """agents.deviators, envs.deviation and stable-baselines3 installed (found, not imported)."""
    from importlib.util import find_spec

    return all(find_spec(m) is not None for m in ("stable_baselines3", "agents.deviators", "envs.deviation"))


def test_epsilon_command_end_to_end_and_resume(tmp_path, capsys):
    out = tmp_path / "study"
    rl = rl_available()  # one tiny PPO task through the pool when the RL stack is installed
    methods = "exact,ppo" if rl else "exact"
    argv = ["epsilon", "--preset", PRESET, "--n-agents", "2,5,10,20", "--seeds", "0-1",
            "--methods", methods, "--rl-profile", "test", "--rl-n-agents", "2",
            "--rl-settings", "known", "--rl-n-seeds", "1", "--workers", "2", "--out", str(out),
            "--no-progress"]
    assert cli.main(argv) == 0
    printed = capsys.readouterr().out
    assert "Log-log slopes" in printed and "eps_mean" in printed
    pngs = ["epsilon_vs_n.png", *(["rl_vs_n.png"] if rl else [])]
    for name in ("results.csv", "run.json", "summary.csv", "summary.md", "slopes.csv", *pngs):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    for name in pngs:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert name in (out / "summary.md").read_text()
    run = json.loads((out / "run.json").read_text())
    assert run["config"]["preset"] == PRESET and run["config"]["n_agents"] == [2, 5, 10, 20]
    assert run["config"]["methods"] == methods.split(",")
    assert run["environment"]["versions"]["numpy"] == np.__version__
    all_rows = read_csv(out / "results.csv")
    assert len(all_rows) == 4 * 2 * 2 + rl and all(r["status"] == "ok" for r in all_rows)
    if rl:
        (ppo,) = [r for r in all_rows if r["method"] == "ppo"]
        assert (ppo["n_agents"], ppo["setting"], ppo["seed"]) == ("2", "known", "0")
        assert float(ppo["exact_gain"]) >= 0 and ppo["rl_gain"] != "" and ppo["eps_mean"] == ""
    rows = [r for r in all_rows if r["method"] == "exact"]
    # rows written by the worker processes equal this process's recomputation of the same task
    for r in rows[:3] + rows[-3:]:
        again = epsilon_task(make_task(int(r["n_agents"]), int(r["seed"]), r["setting"]))
        for key in ("eps_mean", "eps_max", "eps_q99", "interim_eps_mean", "n_equilibria"):
            if again[key] is None:
                assert r[key] == ""
            else:
                assert float(r[key]) == pytest.approx(again[key], rel=1e-12, abs=1e-300), key
    summary = read_csv(out / "summary.csv")
    assert {(s["setting"], int(s["N"])) for s in summary} == {
        (s, N) for s in ("known", "distribution") for N in (2, 5, 10, 20)
    }
    known10 = [float(r["eps_mean"]) for r in rows if r["setting"] == "known" and r["n_agents"] == "10"]
    (s10,) = [s for s in summary if s["setting"] == "known" and s["N"] == "10"]
    assert float(s10["eps_mean"]) == pytest.approx(np.mean(known10))
    slopes = read_csv(out / "slopes.csv")
    assert {(s["setting"], s["statistic"]) for s in slopes} >= {("known", "eps_mean")}
    # resume: nothing to run, the same results
    before = (out / "results.csv").read_text()
    assert cli.main([*argv, "--resume"]) == 0
    assert f"ran 0, skipped {16 + rl}" in capsys.readouterr().out
    assert (out / "results.csv").read_text() == before
    # rerunning into a finished study without --resume / --overwrite: a clear error, no traceback
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "--resume" in err and "Traceback" not in err


def test_analyze_fits_only_exact_rows_above_fit_min_n():
    rows = [{"status": "ok", "setting": "known", "method": "exact", "n_agents": N, "seed": 0,
             "eps_mean": 1.0 / N**2, "eps_max": 2.0 / N**2} for N in (2, 10, 100)]
    rows.append({"status": "ok", "setting": "known", "method": "exact", "n_agents": 1000, "seed": 0,
                 "eps_mean": 1.0, "eps_max": 1.0})  # an outlier at large N
    a = analyze(rows, fit_min_n=2)
    b = analyze(rows[:3], fit_min_n=10)
    assert a.fits[("known", "eps_mean")].slope > -2.0
    assert b.fits[("known", "eps_mean")].slope == pytest.approx(-2.0)
    assert b.fits[("known", "eps_mean")].n_min == 10


# --- RL deviator through the task function -------------------------------------------------------


@pytest.mark.skipif(not rl_available(), reason="needs agents.deviators, envs.deviation and stable-baselines3")
def test_rl_deviator_smoke_through_the_task_function():
    row = epsilon_task(make_task(2, 0, "known", method="ppo", profile="test"))
    from agents.profiles import profile

    prof = profile("test")
    assert row["train_steps"] >= prof.timesteps["ppo"]
    assert row["eval_episodes"] == prof.eval_episodes
    assert row["exact_gain"] >= 0 and math.isfinite(row["rl_gain"])
    assert row["rl_gain_ci_low"] <= row["rl_gain"] <= row["rl_gain_ci_high"]
    assert row["recovery_share"] == pytest.approx(row["rl_gain"] / row["exact_gain"])
    assert row["rl_gain"] == pytest.approx(
        row["rl_equilibrium_cost_mean"] - row["rl_deviator_cost_mean"], rel=1e-9, abs=1e-12
    )
    # the known setting's evaluation is on the study's X0: its mean exact gain is a mean of the
    # exact ε_i of this X0's agents, so it lies between their min and max
    exact = epsilon_task(make_task(2, 0, "known"))
    X0 = draw_x0(2, 0)
    game = preset(PRESET).game()
    eq = min(game.fixed_points(Empirical(X0)), key=lambda e: e.social_cost)
    eps = exploitability(game, eq, X0)
    assert eps.min() - 1e-9 <= row["exact_gain"] <= eps.max() + 1e-9
    assert exact["eps_max"] == pytest.approx(eps.max())


@pytest.mark.skipif(not rl_available(), reason="needs agents.deviators, envs.deviation and stable-baselines3")
def test_target_options_deviator_through_the_task_function():
    row = epsilon_task(make_task(2, 0, "distribution", method="ppo_options", profile="test"))
    from agents.profiles import profile

    prof = profile("test")
    K = preset(PRESET).game().steps
    assert row["train_steps"] >= prof.timesteps["ppo_options"]
    assert row["train_env_steps"] == row["train_steps"] * K  # one decision = one K-step episode
    assert row["exact_gain"] >= 0 and math.isfinite(row["rl_gain"])
    # an option is one control sequence among all: it cannot beat the exact best response
    assert row["rl_gain"] <= row["exact_gain"] + 1e-9
    assert row["recovery_share"] == pytest.approx(row["rl_gain"] / row["exact_gain"])
