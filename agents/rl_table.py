"""Measure the RL-deviator table of ``docs/rl_table.md``: exact ε vs what PPO / SAC recover.

For each N, one deviation task (:class:`~agents.deviators.DeviationTask`, the paper's binary
set-up ``paper_binary`` by default, initial states redrawn from P0 every episode, the others playing
the distribution's lowest-social-cost equilibrium) and, for each algorithm, one training run with the
profile's budget followed by a paired evaluation on the same evaluation episodes (common random
numbers: every algorithm and baseline sees the same initial states and deviator index):

* exact mean ε: mean exact gain of the ε oracle over the evaluation episodes (± 95 % t-interval);
* RL gain: mean of J_eq − J_dev (± 95 % paired t-interval);
* recovery share: mean gain / mean exact gain (± 95 % delta-method interval);
* training steps and wall time on this machine (one training at a time, torch threads = 1);
* reference rows: the no-social-effect policy (q = 0 best response) used as the deviator.

Run ``python -m agents.rl_table --profile quick`` (``--help`` for options). It writes a Markdown
table (``--out``) and the full results as JSON (``--json``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from . import methods as _methods
from .deviators import (
    PLAIN_FORM,
    DeviationTask,
    evaluate_deviator,
    evaluate_policy_deviation,
)
from .policies import NoSocialPolicy
from .profiles import profile as get_profile
from .target_options import switching_ceiling


def _fmt(x: float, digits: int = 3) -> str:
    if not np.isfinite(x):
        return "nan"
    if x == 0:
        return "0"
    mag = abs(x)
    if mag >= 100:
        return f"{x:.0f}"
    if mag >= 1:
        return f"{x:.{max(digits - 1, 1)}f}".rstrip("0").rstrip(".") if mag < 10 else f"{x:.1f}"
    return f"{x:.{digits}g}"


def _pm(mean: float, lo: float, hi: float) -> str:
    return f"{_fmt(mean)} ± {_fmt((hi - lo) / 2)}"


METHODS = _methods.METHODS
"""The deviators of the table: the registry of :mod:`agents.methods` (one name = one recipe)."""


def same_target_part(task: DeviationTask, n_episodes: int, eval_seed: int) -> float:
    """Mean over the evaluation episodes of J_eq − min over controls *with the equilibrium target kept*.

    The part of the exact gain available without switching targets (the ceiling of a deviator that
    only corrects the equilibrium's trajectory towards its own target), from the oracle's per-target
    costs (``target_costs``).
    """
    from equilibrium import best_responses

    env = replace(task, **PLAIN_FORM).make_env(dtype=np.float64)
    base = env.unwrapped
    vals = []
    for e in range(int(n_episodes)):
        _, info = env.reset(seed=eval_seed + e)
        d, c = base.deviator, info["equilibrium_target"]
        r = best_responses(base.game, trajectories=base.trajectories, agents=[d])
        vals.append(r.equilibrium_cost[0] - r.target_costs[0, c])
    return float(np.mean(vals))


_SETTINGS = ("profile", "task", "eval_episodes", "eval_seed", "seed")
"""The keys of a results dict that must agree for it to be resumed or merged with another."""


def _write_json(path: Path, data: dict) -> None:
    """Write ``data`` to ``path`` atomically (a temporary file renamed over it)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, default=float))
    os.replace(tmp, path)


def run(n_agents=(2, 5, 10), methods=("ppo", "sac"), profile: str = "quick", seed: int = 0,
        eval_episodes: int | None = None, eval_seed: int = 10**6, task: DeviationTask | None = None,
        log=print, checkpoint: str | Path | None = None) -> dict:
    """Train and evaluate every (N, method); returns a JSON-friendly dict of all results.

    ``checkpoint``: a JSON file rewritten (atomically) after every finished reference block and
    deviator, so an interrupted run loses no finished result; if it exists, its finished entries are
    reused (it must come from a run with the same profile, seed, evaluation episodes and task).
    """
    prof = get_profile(profile)
    E = int(eval_episodes if eval_episodes is not None else prof.eval_episodes)
    base_task = task or DeviationTask(n_agents=2)
    for m in methods:
        _methods.method(m)  # ValueError naming the known methods
    results = {"profile": prof.name, "task": asdict(base_task), "eval_episodes": E, "eval_seed": eval_seed,
               "seed": seed, "machine": {"platform": platform.platform(), "python": sys.version.split()[0]},
               "rows": []}
    path = None if checkpoint is None else Path(checkpoint)
    rows: dict[int, dict] = {}  # by N: finished blocks, from the checkpoint and this run
    if path is not None and path.exists():
        old = json.loads(path.read_text())
        if any(old.get(k) != results[k] for k in _SETTINGS):
            theirs = ", ".join(f"{k}={old.get(k)!r}" for k in _SETTINGS)
            raise ValueError(f"checkpoint {path} comes from another run ({theirs}); remove it or use the same "
                             "settings")
        rows = {int(r["n_agents"]): r for r in old.get("rows", [])}
        if "shared" in old:
            results["shared"] = old["shared"]

    def save():
        if path is not None:
            _write_json(path, {**results, "rows": [rows[n] for n in sorted(rows)]})

    for N in map(int, n_agents):
        t_ref = replace(base_task, n_agents=N)
        if N not in rows:
            ref = evaluate_policy_deviation(NoSocialPolicy(t_ref.game()), t_ref, n_episodes=E, eval_seed=eval_seed,
                                            label=f"no-social N={N}")
            log(f"N={N}: exact mean eps {ref.exact_gain_mean:.4g}; no-social deviator: {ref}")
            same = same_target_part(t_ref, E, eval_seed)
            ceiling = switching_ceiling(replace(t_ref, **PLAIN_FORM).make_env(dtype=np.float64), E, eval_seed)
            log(f"N={N}: switching ceiling (cheapest target option every episode) {ceiling}")
            rows[N] = {"n_agents": N, "exact": {"mean": ref.exact_gain_mean, "ci_low": ref.exact_gain_ci_low,
                                                "ci_high": ref.exact_gain_ci_high, "same_target": same,
                                                "ceiling_gain": ref.ceiling_gain_mean,
                                                "ceiling_recovery": ref.ceiling_recovery,
                                                "exact_switch_rate": ref.extra["exact_switch_rate"],
                                                "switching_ceiling": ceiling},
                       "no_social": ref.summary(), "methods": {}}
            save()
        entry = rows[N]
        for name in methods:
            if name in entry["methods"]:
                log(f"N={N} {name}: kept from {path}")
                continue
            t0 = time.perf_counter()
            dev = _methods.train_method(name, t_ref, prof, seed=seed)
            t = dev.task
            ev = evaluate_deviator(dev, n_episodes=E, eval_seed=eval_seed)
            log(f"N={N} {name}: {ev} | {dev.timesteps} steps, train {dev.wall_time:.0f} s, "
                f"total {time.perf_counter() - t0:.0f} s, switch rate {ev.extra['switch_rate']:.3f} "
                f"(exact {ev.extra['exact_switch_rate']:.3f})")
            summary = ev.summary()
            summary["task"] = asdict(t)
            summary["recipe"] = dev.recipe
            entry["methods"][name] = summary
            save()
    results["rows"] = [rows[n] for n in sorted(rows)]
    return results


def merge(results: list[dict]) -> dict:
    """One results dict from several :func:`run` results of the same settings (rows sorted by N)."""
    if not results:
        raise ValueError("merge needs at least one results dict")
    first = results[0]
    rows: dict[int, dict] = {}
    shared = []
    for r in results:
        if any(r.get(k) != first.get(k) for k in _SETTINGS):
            raise ValueError(f"cannot merge results of different settings: {', '.join(_SETTINGS)} must agree")
        for row in r.get("rows", []):
            N = int(row["n_agents"])
            if N in rows:
                rows[N]["methods"].update(row["methods"])
            else:
                rows[N] = row
        shared += r.get("shared", [])
    out = {k: first[k] for k in (*_SETTINGS, "machine") if k in first}
    out["rows"] = [rows[N] for N in sorted(rows)]
    if shared:
        out["shared"] = shared
    return out


def markdown(results: dict) -> str:
    """The Markdown table of :func:`run`'s results (one line per N and deviator)."""
    lines = ["| N | exact mean ε (same-target part) | one-step ceiling (share of ε) | deviator | gain | recovery share "
             "| ceiling share | switch rate (exact) | training steps | wall time (s) |",
             "|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|"]
    for row in results["rows"]:
        ex = row["exact"]
        exact = _pm(ex["mean"], ex["ci_low"], ex["ci_high"])
        if "same_target" in ex:
            exact += f" ({_fmt(ex['same_target'])})"
        ns = row["no_social"]
        cg = ex.get("ceiling_gain", float("nan"))
        exact += f" | {_fmt(cg)} ({_fmt(ex.get('ceiling_recovery', float('nan')))})"

        def cshare(s):
            return _pm(s["ceiling_share"], s["ceiling_share_ci_low"], s["ceiling_share_ci_high"]) \
                if "ceiling_share" in s else "–"
        lines.append(f"| {row['n_agents']} | {exact} | no-social policy (q = 0 LQR, no learning) | "
                     f"{_pm(ns['gain_mean'], ns['gain_ci_low'], ns['gain_ci_high'])} | "
                     f"{_pm(ns['recovery'], ns['recovery_ci_low'], ns['recovery_ci_high'])} | {cshare(ns)} | "
                     f"{ns['switch_rate']:.2f} ({ns['exact_switch_rate']:.2f}) | – | – |")
        ceil = ex.get("switching_ceiling")
        if ceil is not None:
            lines.append(f"| {row['n_agents']} | {exact} | switching ceiling (cheapest target option, no learning) | "
                         f"{_fmt(ceil['gain'])} | {_fmt(ceil['share'])} | {_fmt(ceil['gain'] / cg)} | "
                         f"{ceil['switch_rate']:.2f} "
                         f"({ns['exact_switch_rate']:.2f}) | – | – |")
        for name, s in row["methods"].items():
            gain = _pm(s["gain_mean"], s["gain_ci_low"], s["gain_ci_high"])
            steps = f"{int(s['timesteps']):,}"
            if "env_steps" in s:
                steps = f"{steps} decisions ({int(s['env_steps']):,} env steps)"
            lines.append(f"| {row['n_agents']} | {exact} | {name} | {gain}"
                         f" | {_pm(s['recovery'], s['recovery_ci_low'], s['recovery_ci_high'])} | {cshare(s)} | "
                         f"{s['switch_rate']:.2f} ({s['exact_switch_rate']:.2f}) | {steps} | "
                         f"{s['wall_time']:.0f} |")
    task = results["task"]
    head = (f"Profile `{results['profile']}`, preset `{task['preset']}`, initial states `{task['initial_states']}`, "
            f"observation `{task['observation']}`, {results['eval_episodes']} paired evaluation episodes (seeds "
            f"{results['eval_seed']}…, the same for every deviator), training seed {results['seed']}. "
            "± are 95 % half-widths (paired t-interval for the gain, delta method for the recovery share "
            "= mean gain / mean exact gain). Same-target part: the mean gain available without switching "
            "targets (the exact best response constrained to the equilibrium target). Switching ceiling: "
            "the gain of picking, in every episode, the cheapest target option (the equilibrium's tracking "
            "law towards one target, kept for the whole episode), the best a `ppo_options` deviator can do. "
            "One-step ceiling: the mean gain of playing the equilibrium control at k = 0 and the exact best "
            "response from k = 1 on (`equilibrium.oracle.ceiling`; in parentheses its share of the exact gain); "
            "ceiling share = gain / ceiling gain (delta method). Deviator names are those of `agents.methods`. "
            "Switch rate: fraction of episodes in which the deviator ends nearest another target than its "
            "equilibrium one (in parentheses: the exact best response).")
    return head + "\n\n" + "\n".join(lines) + "\n"


def run_shared(n_agents=(4,), profile: str = "quick", seed: int = 0, eval_episodes: int = 50,
               log=print, **task_kw) -> list[dict]:
    """Parameter-sharing PPO (:mod:`agents.shared`) for each N: learned split, distance to x̂, ε."""
    from .shared import SharedTask, evaluate_shared, train_shared

    out = []
    for N in n_agents:
        task = SharedTask(n_agents=int(N), **task_kw)
        learner = train_shared(task, profile, seed=seed)
        res = evaluate_shared(learner, n_episodes=eval_episodes)
        log(f"shared N={N}: {res.summary()}")
        d = res.summary()
        d["task"] = asdict(task)
        out.append(d)
    return out


def markdown_shared(rows: list[dict]) -> str:
    lines = ["| N | learned split | MFG split (closest eq.) | RMS / max distance of x̄ to x̂ | ε of the learned "
             "behaviour (mean over agents) | ε of the MFG policy | mean cost learned / MFG | agent-steps | wall "
             "time (s) |",
             "|---:|---|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        split = "(" + ", ".join(f"{v:.2f}" for v in r["learned_split"]) + ")"
        msplit = "(" + ", ".join(f"{v:.2f}" for v in r["mfg_split"]) + ")"
        eps = _pm(r["exploitability_mean"], r["exploitability_ci_low"], r["exploitability_ci_high"])
        lines.append(f"| {r['n_agents']} | {split} | {msplit} | {_fmt(r['mean_path_rms'])} / {_fmt(r['mean_path_max'])}"
                     f" | {eps} | {_fmt(r['mfg_exploitability_mean'])} | {_fmt(r['learned_cost_mean'])} / "
                     f"{_fmt(r['mfg_cost_mean'])} | {int(r['timesteps']):,} | {r['wall_time']:.0f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.rl_table", description=__doc__.split("\n\n")[0])
    ap.add_argument("--profile", default="quick", help="training profile: test, quick, full")
    ap.add_argument("--n-agents", type=int, nargs="+", default=[2, 5, 10])
    ap.add_argument("--methods", nargs="+", default=["ppo_hybrid_value", "ppo_hybrid", "ppo_residual", "ppo_options"],
                    help=f"deviators, among {sorted(METHODS)}")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--eval-episodes", type=int, default=None)
    ap.add_argument("--preset", default="paper_binary")
    ap.add_argument("--observation", default=DeviationTask.observation)
    ap.add_argument("--shared-n-agents", type=int, nargs="*", default=[],
                    help="also train parameter-sharing PPO for these N (e.g. 4)")
    ap.add_argument("--no-deviators", action="store_true", help="skip the deviator table")
    ap.add_argument("--out", default=None, help="Markdown file to write the table to")
    ap.add_argument("--json", default=None,
                    help="JSON file for the full results, rewritten after every finished deviator")
    ap.add_argument("--resume", action="store_true", help="keep the finished results of an existing --json file")
    ap.add_argument("--from-json", nargs="+", default=None, metavar="FILE",
                    help="train nothing: merge these results files (same settings, e.g. one per N run in "
                         "parallel) and write the table (--out) and the merged JSON (--json)")
    args = ap.parse_args(argv)
    if args.from_json:
        res = merge([json.loads(Path(f).read_text()) for f in args.from_json])
    else:
        if args.json and Path(args.json).exists() and not args.resume:
            ap.error(f"--json {args.json} exists: pass --resume to keep its finished results, or remove it")
        task = DeviationTask(n_agents=2, preset=args.preset, observation=args.observation)
        t0 = time.perf_counter()
        log = lambda s: print(s, flush=True)  # noqa: E731
        res = {"rows": [], "task": asdict(task)}
        if not args.no_deviators:
            res = run(args.n_agents, args.methods, args.profile, args.seed, args.eval_episodes, task=task, log=log,
                      checkpoint=args.json)
        if args.shared_n_agents:
            res["shared"] = run_shared(args.shared_n_agents, args.profile, args.seed, log=log)
        res["total_wall_time"] = time.perf_counter() - t0
    table = markdown(res) if res.get("rows") else ""
    if res.get("shared"):
        table += "\nParameter-sharing PPO (all N agents learn one policy):\n\n" + markdown_shared(res["shared"])
    print(table)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(table)
    if args.json:
        _write_json(Path(args.json), res)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
