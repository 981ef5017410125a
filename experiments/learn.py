"""``collective-choice learn``: train a whole population and score it by exact exploitability.

Readable top to bottom (CleanRL style): the options are one :class:`LearnConfig`; for every
(learner, N, seed) the population is trained, then evaluated on the evaluation population
X0 ~ P0 (``numpy.random.default_rng(10**6 + seed)``, the same X0 for every learner of that seed),
against every MFG equilibrium of Empirical(X0) (``fixed_points``, paper section 3):

* ``social_cost``: mean J_i of the learned population on X0; ``mfg_cost``: the lowest-cost
  equilibrium's, ``cost_gap`` = social_cost / mfg_cost − 1;
* ``learned_split`` (fractions ending nearest each target) and the equilibria's splits;
* ``mean_eps``, ``max_eps``: exact ε (policies ignoring x̄) or first-order ε (mean-observing
  policies), with the reaction-aware lower bounds ``mean_eps_lower``, ``max_eps_lower`` beside
  them (:mod:`equilibrium.oracle.policy`); ``eps_share`` = mean_eps / social_cost;
* ``interim_eps`` (with a 95 % t-interval): the population's mean ε averaged over fresh draws
  X0 ~ P0 (:func:`equilibrium.expected_policy_exploitability`; an upper bound on section 4's
  interim ε). For the FP learners, whose population policy is specific to X0, each draw re-runs
  the learner on it;
* the curves: mean and max ε and social cost against FP iterations or training env steps.

Learners (``--learners``):

* ``mfg_p0`` — reference, nothing is trained: every agent plays the MFG law of P0's lowest-cost
  equilibrium (section 4's decentralized policy, computed without X0; the base of ``shared_ppo_mfg``);

* ``fp`` — model-based fictitious play with the exact mean-field best response
  (:func:`equilibrium.fictitious_play`): lands on an equilibrium of ``fixed_points``;
* ``fp_finite`` — the same with the exact finite-N best response (the ε oracle): lands on a Nash
  equilibrium of the N-agent game (ε ≈ 0);
* ``rl_fp`` — fictitious play whose best response is a PPO deviator trained in the deviation env
  against the current population (:func:`agents.fictitious_play.rl_fictitious_play`);
* ``shared_ppo``, ``shared_sac`` — parameter sharing (IPPO-style PPO, shared SAC) on the
  PettingZoo env (:func:`agents.shared.train_shared`), observation ``--observation``;
* ``shared_mappo`` — parameter-sharing PPO with a MAPPO-style critic that also sees x̄_k, the actor
  seeing (x_i, τ) only (:mod:`agents.mean_critic`; exact ε);
* ``shared_ppo_mfg`` — shared PPO in residual form around the MFG law of P0's lowest-cost
  equilibrium (``SharedTask(residual="mfg")``): it starts from the mean-field structure;
* ``shared_ppo_no_social`` — shared PPO in residual form around the q = 0 LQR towards the nearest
  target (``SharedTask(residual="no_social")``): it knows the dynamics and the targets, and must learn
  the social term's correction from rewards.

The FP learners know the model (dynamics, costs, X0): they are planners, reported as such. Writes
``learn_results.json`` (one row per run, with curves), ``learn_summary.md`` (means and 95 %
t-intervals over seeds) and ``exploitability_vs_training.png``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["LEARNERS", "LearnConfig", "add_arguments", "evaluate_population", "main", "run_learner"]

LEARNERS = ("mfg_p0", "fp", "fp_finite", "rl_fp", "shared_ppo", "shared_ppo_mfg", "shared_ppo_no_social",
            "shared_mappo", "shared_sac")
RESIDUAL_LEARNERS = {"shared_ppo_mfg": "mfg", "shared_ppo_no_social": "no_social"}
MODEL_LEARNERS = ("mfg_p0", "fp", "fp_finite")
EVAL_SEED_OFFSET = 10**6


@dataclass
class LearnConfig:
    """Options of ``collective-choice learn``."""

    learners: list = field(default_factory=lambda: ["fp", "fp_finite"])
    preset: str = "paper_binary"
    n_agents: list = field(default_factory=lambda: [10])
    seeds: list = field(default_factory=lambda: [0, 1, 2])
    profile: str = "quick"
    timesteps: int | None = None
    observation: str = "local"
    iterations: int = 100
    rl_iterations: int = 3
    interim_draws: int = 8
    eval_every: int | None = None
    steps: int | None = None
    out: str = "results/learn"


# ---------------------------------------------------------------------------- problem
def _preset(cfg: LearnConfig):
    from equilibrium.presets import preset

    p = preset(cfg.preset)  # a uniform or a nonuniform (section 5) preset
    game = p.game() if cfg.steps is None else p.game(steps=cfg.steps)
    return game, p.population()


def _draw(game, pop, N: int, rng):
    """(X0, agent_types or None): the types first (i.i.d. with the game's weights), then the states.
    A one-type game draws no types (None: every agent has the type 0), so its draws are P0's alone."""
    types = rng.choice(game.n_types, size=N, p=game.weights) if game.n_types > 1 else None
    return pop.sample(N, rng), types


def _tkw(types) -> dict:
    return {} if types is None else {"agent_types": types}


# ---------------------------------------------------------------------------- evaluation
def evaluate_population(game, f, X0, types=None, *, observes_mean=None) -> dict:
    """Exact / first-order ε with lower bound, social cost and split of f on X0, against the MFG
    equilibria of Empirical(X0)."""
    from equilibrium import Empirical, exploitability, policy_best_responses

    r = policy_best_responses(game, f, X0, observes_mean=observes_mean, **_tkw(types))
    eqs = game.fixed_points(Empirical(X0), **_tkw(types))
    costs = [float(np.mean(e.anticipated_cost(X0, **_tkw(types)))) for e in eqs]
    best = int(np.argmin(costs))
    N = X0.shape[0]
    split = np.bincount(game.terminal_distance2(r.states[-1]).argmin(axis=1), minlength=game.l) / N
    mfg_eps = exploitability(game, eqs[best], X0, **_tkw(types))
    return {
        "social_cost": r.mean_cost, "mfg_cost": costs[best], "cost_gap": r.mean_cost / costs[best] - 1.0,
        "mfg_costs": costs, "mfg_splits": [np.asarray(e.split).tolist() for e in eqs],
        "learned_split": split.tolist(), "mean_eps": r.mean_eps, "max_eps": r.max_eps,
        "mean_eps_lower": r.mean_eps_lower, "max_eps_lower": r.max_eps_lower, "exact": r.exact,
        "eps_share": r.mean_eps / r.mean_cost, "mfg_mean_eps": float(mfg_eps.mean()),
        "mfg_max_eps": float(mfg_eps.max()),
    }


def _ci(x) -> tuple[float, float, float]:
    from agents.evaluation import mean_ci

    x = np.asarray(x, dtype=float)
    if not np.all(np.isfinite(x)):  # e.g. no lower bound (exact ε)
        return float("nan"), float("nan"), float("nan")
    if x.size < 2:
        return float(x.mean()), float("nan"), float("nan")
    return mean_ci(x)


# ---------------------------------------------------------------------------- learners
def _run_fp(cfg, game, pop, N, seed, X0, types, finite: bool) -> dict:
    from equilibrium import fictitious_play

    br = "finite_n" if finite else "mean_field"
    t0 = time.perf_counter()
    res = fictitious_play(game, X0, iterations=cfg.iterations, best_response=br, **_tkw(types))
    wall = time.perf_counter() - t0
    ev = evaluate_population(game, res.policy, X0, types, observes_mean=False)
    rng = np.random.default_rng([seed, 1])
    draws = []
    for _ in range(cfg.interim_draws):  # the learner re-run on fresh draws of the population
        Xd, td = _draw(game, pop, N, rng)
        draws.append(fictitious_play(game, Xd, iterations=cfg.iterations, best_response=br, **_tkw(td)).final.mean_eps)
    c = res.curve
    curve = {"iteration": c["iteration"].tolist(), "mean_eps": c["mean_eps"].tolist(),
             "max_eps": c["max_eps"].tolist(), "social_cost": c["social_cost"].tolist(),
             "br_mean_eps": c["br_mean_eps"].tolist()}
    extra = {"landed_iteration": res.landed_iteration, "message": res.message, "iterations": len(c["iteration"])}
    return {**ev, "wall_time": wall, "train_steps": 0, "interim": draws, "curve": curve, **extra}


def _run_mfg_p0(cfg, game, pop, N, seed, X0, types) -> dict:
    from agents.policies import MFGPolicy
    from agents.population import policy_of
    from equilibrium import expected_policy_exploitability

    t0 = time.perf_counter()
    eq = game.fixed_points(pop)[0]
    wall = time.perf_counter() - t0

    def make(agent_types):
        return policy_of(MFGPolicy(eq, **_tkw(agent_types)))
    ev = evaluate_population(game, make(types), X0, types, observes_mean=False)
    ex = expected_policy_exploitability(game, make(types), pop, N, np.random.default_rng([seed, 1]),
                                        samples=cfg.interim_draws, observes_mean=False,
                                        policy_for=make if types is not None else None)
    curve = {"iteration": [0], "mean_eps": [ev["mean_eps"]], "max_eps": [ev["max_eps"]],
             "social_cost": [ev["social_cost"]]}
    return {**ev, "wall_time": wall, "train_steps": 0, "interim": ex.per_draw["eps_mean"].tolist(), "curve": curve}


def _run_rl_fp(cfg, game, pop, N, seed, X0, types) -> dict:
    from agents.fictitious_play import rl_fictitious_play
    from equilibrium import expected_policy_exploitability

    # on the evaluation population (X0 and, in a nonuniform game, its agents' types)
    res = rl_fictitious_play(N, preset=cfg.preset, iterations=cfg.rl_iterations, profile=cfg.profile,
                             timesteps=cfg.timesteps, seed=seed, observation=cfg.observation, steps=cfg.steps,
                             X0=X0, agent_types=types)
    obs_mean = cfg.observation == "mean"
    ev = evaluate_population(game, res.policy, X0, types, observes_mean=obs_mean)
    ex = expected_policy_exploitability(game, res.policy, pop, N, np.random.default_rng([seed, 1]),
                                        samples=cfg.interim_draws, observes_mean=obs_mean,
                                        policy_for=res.policy.with_types if types is not None else None)
    c = res.curve
    curve = {"iteration": c["iteration"].tolist(), "train_steps": c["train_steps"].tolist(),
             "mean_eps": c["mean_eps"].tolist(), "max_eps": c["max_eps"].tolist(),
             "social_cost": c["social_cost"].tolist()}
    return {**ev, "wall_time": float(c["wall_time"][-1]), "train_steps": int(c["train_steps"][-1]),
            "interim": ex.per_draw["eps_mean"].tolist(), "curve": curve}


def _run_shared(cfg, game, pop, N, seed, X0, types, algo: str, residual: str | None = None) -> dict:
    from agents.population import exploitability_callback
    from agents.profiles import profile as get_profile
    from agents.shared import SharedTask, train_shared
    from equilibrium import expected_policy_exploitability

    # the default task: no-social potential shaping (each agent's type's q = 0 LQR cost-to-go)
    # mappo: the env observes x̄ for the critic; the actor, hence the learned policy, ignores it (exact ε)
    observation = "mean" if algo == "mappo" else cfg.observation
    task = SharedTask(N, preset=cfg.preset, observation=observation, steps=cfg.steps, residual=residual)
    prof = get_profile(cfg.profile)
    total = int(prof.shared_timesteps if cfg.timesteps is None else cfg.timesteps)
    every = cfg.eval_every or max(1, total // 10)
    env = task.make_env(scaled=False)
    base = env.unwrapped
    from agents.policies import ObservationLayout
    from agents.population import SB3PopulationPolicy

    layout = ObservationLayout.from_env(base)
    bound = base.action_bound if task.action_scale is None else task.action_scale

    res_base = task.residual_base()

    def f_of(model, venv, agent_types=types):
        return SB3PopulationPolicy(model, venv, layout, bound, agent_types=agent_types, base=res_base,
                                   residual_scale=task.residual_scale)
    obs_mean = observation == "mean" and algo != "mappo"
    cb = exploitability_callback(game, X0, f_of, every, agent_types=types, observes_mean=obs_mean)
    learner = train_shared(task, cfg.profile, seed=seed, algo=algo, timesteps=total, callback=cb)
    f = learner.population_policy(agent_types=types, env=env)
    ev = evaluate_population(game, f, X0, types, observes_mean=obs_mean)
    policy_for = (lambda t: learner.population_policy(agent_types=t, env=env)) if types is not None else None
    ex = expected_policy_exploitability(game, f, pop, N, np.random.default_rng([seed, 1]), samples=cfg.interim_draws,
                                        observes_mean=obs_mean, policy_for=policy_for)
    curve = {k: [row[k] for row in cb.curve] for k in ("train_steps", "mean_eps", "max_eps", "social_cost",
                                                       "wall_time")}
    return {**ev, "wall_time": learner.wall_time, "train_steps": learner.timesteps,
            "interim": ex.per_draw["eps_mean"].tolist(), "curve": curve}


def _observation_label(cfg: LearnConfig, learner: str) -> str:
    """What the learned policy observes: "model" (planners), "local" / "mean" (``--observation``), or the
    MAPPO learner's "local (critic: x̄)"."""
    if learner in MODEL_LEARNERS:
        return "model"
    return "local (critic: x̄)" if learner == "shared_mappo" else cfg.observation


def _budget(cfg: LearnConfig, learner: str) -> int | None:
    """The ``--timesteps`` override a learner trains with (None: the profile's; the planners train nothing)."""
    return None if learner in MODEL_LEARNERS else cfg.timesteps


def run_learner(cfg: LearnConfig, learner: str, N: int, seed: int) -> dict:
    """Train ``learner`` for N agents with ``seed`` and evaluate it (module docstring)."""
    if learner not in LEARNERS:
        raise ValueError(f"learner must be one of {LEARNERS}, got {learner!r}")
    game, pop = _preset(cfg)
    X0, types = _draw(game, pop, N, np.random.default_rng(EVAL_SEED_OFFSET + seed))
    if learner == "mfg_p0":
        row = _run_mfg_p0(cfg, game, pop, N, seed, X0, types)
    elif learner in ("fp", "fp_finite"):
        row = _run_fp(cfg, game, pop, N, seed, X0, types, finite=learner == "fp_finite")
    elif learner == "rl_fp":
        row = _run_rl_fp(cfg, game, pop, N, seed, X0, types)
    elif learner in RESIDUAL_LEARNERS:
        row = _run_shared(cfg, game, pop, N, seed, X0, types, "ppo", residual=RESIDUAL_LEARNERS[learner])
    else:
        row = _run_shared(cfg, game, pop, N, seed, X0, types, learner.removeprefix("shared_"))
    m, lo, hi = _ci(row["interim"])
    row.update({"learner": learner, "preset": cfg.preset, "n_agents": N, "seed": seed,
                "observation": _observation_label(cfg, learner), "profile": cfg.profile,
                "budget": _budget(cfg, learner), "interim_eps": m, "interim_eps_ci": [lo, hi]})
    return row


# ---------------------------------------------------------------------------- report
SUMMARY_KEYS = ("cost_gap", "social_cost", "mfg_cost", "mean_eps", "max_eps", "mean_eps_lower", "eps_share",
                "interim_eps", "wall_time")


def summarize(rows: list[dict]) -> list[dict]:
    """One entry per (learner, observation, N): means and 95 % t-intervals over seeds."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["learner"], r["observation"], r["n_agents"]), []).append(r)
    out = []
    for (learner, obs, N), rs in sorted(groups.items(), key=lambda kv: (LEARNERS.index(kv[0][0]), kv[0][2])):
        s = {"learner": learner, "observation": obs, "n_agents": N, "seeds": len(rs),
             "train_steps": int(np.mean([r["train_steps"] for r in rs])),
             "learned_split": np.mean([r["learned_split"] for r in rs], axis=0).tolist(),
             "exact": all(r["exact"] for r in rs)}
        for k in SUMMARY_KEYS:
            s[k] = _ci([r[k] for r in rs])
        out.append(s)
    return out


def _fmt(ci, scale=1.0, digits=3) -> str:
    m, lo, hi = (v * scale for v in ci)
    if not np.isfinite(m):
        return "–"
    if not np.isfinite(lo):
        return f"{m:.{digits}g}"
    return f"{m:.{digits}g} [{lo:.{digits}g}, {hi:.{digits}g}]"


def summary_markdown(summary: list[dict], cfg: LearnConfig) -> str:
    lines = [f"Learned populations on `{cfg.preset}` (profile `{cfg.profile}`); means with 95 % t-intervals "
             "over training seeds; ε exact unless marked first-order (FO).", "",
             "| learner | obs | N | seeds | train steps | social cost vs MFG (gap %) | split | mean ε | max ε "
             "| mean ε lower bound | mean ε / cost (%) | interim ε | training time (s) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in summary:
        fo = "" if s["exact"] else " (FO)"
        split = "(" + ", ".join(f"{v:.2f}" for v in s["learned_split"]) + ")"
        lines.append(
            f"| {s['learner']} | {s['observation']} | {s['n_agents']} | {s['seeds']} | {s['train_steps']} "
            f"| {s['social_cost'][0]:.4g} vs {s['mfg_cost'][0]:.4g} ({_fmt(s['cost_gap'], 100)}) | {split} "
            f"| {_fmt(s['mean_eps'])}{fo} | {_fmt(s['max_eps'])} | {_fmt(s['mean_eps_lower'])} "
            f"| {_fmt(s['eps_share'], 100)} | {_fmt(s['interim_eps'])} | {_fmt(s['wall_time'])} |")
    return "\n".join(lines) + "\n"


def plot_curves(rows: list[dict], path: Path) -> Path | None:
    """Mean ε / social cost against FP iterations (left) and training env steps (right), per run."""
    from experiments.plots import figure, save

    if not rows:
        return None
    fig, (a1, a2) = figure(1, 2, size=(9.0, 3.6))
    colors = {"mfg_p0": "#7f7f7f", "fp": "#1f77b4", "fp_finite": "#2ca02c", "rl_fp": "#d62728", "shared_ppo": "#9467bd",
              "shared_ppo_mfg": "#e377c2", "shared_ppo_no_social": "#bcbd22", "shared_mappo": "#17becf",
              "shared_sac": "#8c564b"}
    seen = set()
    for r in rows:
        c = r["curve"]
        share = np.asarray(c["mean_eps"]) / np.maximum(np.asarray(c["social_cost"]), 1e-300)
        label = f"{r['learner']} N={r['n_agents']}"
        lab = None if label in seen else label
        seen.add(label)
        ls = "-" if r["n_agents"] == min(x["n_agents"] for x in rows) else "--"
        if r["learner"] == "mfg_p0":
            continue
        if r["learner"] in MODEL_LEARNERS:
            # the population playing the latest best response BR^t (the average policy π̄^t sits
            # between the targets while they still move; see equilibrium.fictitious_play)
            br = np.asarray(c.get("br_mean_eps", c["mean_eps"])) / np.maximum(np.asarray(c["social_cost"]), 1e-300)
            a1.plot(c["iteration"], br, ls, color=colors[r["learner"]], lw=1, label=lab)
            a1.plot(c["iteration"][-1], r["eps_share"], "o", color=colors[r["learner"]], ms=3)
        else:
            a2.plot(np.maximum(c["train_steps"], 1), share, ls, color=colors[r["learner"]], lw=1, label=lab)
    a1.set(yscale="log", xlabel="fictitious-play iteration", ylabel="mean ε / social cost",
           title="model-based FP: latest best response (dot: landed policy)")
    a2.set(yscale="log", xscale="log", xlabel="training env steps", ylabel="mean ε / social cost",
           title="RL learners")
    for a in (a1, a2):
        if a.get_legend_handles_labels()[0]:
            a.legend(loc="best")
    return save(fig, path)


# ---------------------------------------------------------------------------- CLI
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``collective-choice learn``."""
    d = LearnConfig()
    parser.add_argument("--learners", default=",".join(d.learners),
                        help=f"comma-separated learners among {', '.join(LEARNERS)} (default {','.join(d.learners)})")
    parser.add_argument("--preset", default=d.preset, help=f"game preset, uniform or nonuniform (default {d.preset})")
    parser.add_argument("--n-agents", default="10", help="population sizes, e.g. 10,100 (default 10)")
    parser.add_argument("--seeds", default="0,1,2", help="training seeds, e.g. 0,1,2 or 0-4 (default 0,1,2)")
    parser.add_argument("--profile", default=d.profile, help="training profile: test, quick, full (default quick)")
    parser.add_argument("--timesteps", type=int, default=None,
                        help="RL budget override: agent-steps (shared) or env steps per FP iteration (rl_fp)")
    parser.add_argument("--observation", default=d.observation, choices=("local", "mean"),
                        help="observation of the RL learners (default local)")
    parser.add_argument("--iterations", type=int, default=d.iterations, help="model-based FP iterations (max)")
    parser.add_argument("--rl-iterations", type=int, default=d.rl_iterations, help="RL fictitious-play iterations")
    parser.add_argument("--interim-draws", type=int, default=d.interim_draws,
                        help="draws X0 ~ P0 for the interim ε (default 8)")
    parser.add_argument("--eval-every", type=int, default=None,
                        help="training steps between curve points of the shared learners (default budget / 10)")
    parser.add_argument("--steps", type=int, default=None, help="override the preset's number of steps K")
    parser.add_argument("--out", default=d.out, help=f"output directory (default {d.out})")
    parser.add_argument("--resume", action="store_true", help="keep the rows already in learn_results.json")


def _config(args) -> LearnConfig:
    from experiments.cli import _int_list

    learners = [s.strip() for s in args.learners.split(",") if s.strip()]
    bad = [x for x in learners if x not in LEARNERS]
    if bad:
        raise ValueError(f"unknown learner(s) {bad}; choose among {LEARNERS}")
    return LearnConfig(learners=learners, preset=args.preset, n_agents=_int_list(args.n_agents),
                       seeds=_int_list(args.seeds), profile=args.profile, timesteps=args.timesteps,
                       observation=args.observation, iterations=args.iterations, rl_iterations=args.rl_iterations,
                       interim_draws=args.interim_draws, eval_every=args.eval_every, steps=args.steps, out=args.out)


def _key(r: dict) -> tuple:
    """What identifies a finished run for ``--resume``: learner, observation, N, seed, preset, profile and the
    ``--timesteps`` override (``budget``; None: the profile's, also for rows written before it was recorded)."""
    return (r["learner"], r["observation"], r["n_agents"], r["seed"], r["preset"], r["profile"], r.get("budget"))


def main(args: argparse.Namespace) -> int:
    try:
        cfg = _config(args)
    except ValueError as exc:
        print(f"collective-choice learn: error: {exc}", file=sys.stderr)
        return 2
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "learn_results.json"
    rows = json.loads(path.read_text())["rows"] if (getattr(args, "resume", False) and path.exists()) else []
    done = {_key(r) for r in rows}
    for learner in cfg.learners:
        for N in cfg.n_agents:
            for seed in cfg.seeds:
                obs = _observation_label(cfg, learner)
                if (learner, obs, N, seed, cfg.preset, cfg.profile, _budget(cfg, learner)) in done:
                    continue
                t0 = time.perf_counter()
                row = run_learner(cfg, learner, N, seed)
                print(f"{learner:10s} N={N:4d} seed={seed}: cost {row['social_cost']:.4g} vs MFG {row['mfg_cost']:.4g} "
                      f"({100 * row['cost_gap']:+.2f} %), mean ε {row['mean_eps']:.3g} "
                      f"({100 * row['eps_share']:.3g} % of cost), interim ε {row['interim_eps']:.3g} "
                      f"[{time.perf_counter() - t0:.0f} s]", flush=True)
                rows.append(row)
                tmp = path.with_suffix(".tmp")
                tmp.write_text(json.dumps({"config": asdict(cfg), "rows": rows}, indent=1, default=float))
                tmp.replace(path)
    summary = summarize(rows)
    (out / "learn_summary.md").write_text(summary_markdown(summary, cfg))
    plot_curves(rows, out / "exploitability_vs_training.png")
    print(summary_markdown(summary, cfg))
    return 0
