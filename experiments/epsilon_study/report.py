"""The study's report: summary tables, files, plots and the ``epsilon`` command (:mod:`experiments.epsilon_study`)."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from experiments.epsilon_study.statistics import AGGREGATED, GEOMETRIC, StudyAnalysis, analyze
from experiments.epsilon_study.tasks import EXACT, EpsilonStudyConfig, check_methods, check_rl_available, epsilon_task
from experiments.results import atomic_write_text, format_table

SUMMARY_CSV = "summary.csv"
SUMMARY_MD = "summary.md"
SLOPES_CSV = "slopes.csv"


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
