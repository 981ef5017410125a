"""``collective-choice solve``: every equilibrium of a game preset, a table and a plot of the split map.

    collective-choice solve --preset NAME [--config FILE] [--population gaussian|empirical
                            --n-agents N --seed S] [--out DIR]

For the preset's game (``equilibrium/presets.py``, values overridable by a TOML/YAML ``--config``)
and its initial distribution P0 = N(μ0, Σ0) — or, with ``--population empirical``, N initial
states drawn from P0 with ``numpy.random.default_rng(seed)`` and known to everyone (section 3) —
it computes all fixed points of the split map (F_s of section 4, or F of eq:finiteop) with
:meth:`Game.fixed_points` and prints, for each equilibrium, the split λ, the social cost
(population-average optimal cost, the selection criterion), the residual |F(λ) − λ|∞ and the
stability (spectral radius ρ of the Jacobian of F_s on the simplex: ρ < 1 stable under λ ← F_s(λ)),
plus the search method and its number of split-map evaluations. For l = 2 it adds the binary
analysis of ``equilibrium.binary``: the slope s = ξ_12ᵀ(p_1 − p_2), σ² = β_12ᵀΣ0β_12, the region
S(Σ0) of Theorem ``Flat`` and whether a theorem guarantees uniqueness.

Files written to ``--out`` (default ``results/solve/<preset>``):

* ``fixed_point_map.png`` — l = 2: α ↦ F(α, 1−α)_1 with the diagonal and the fixed points
  (filled: stable, open: unstable; a finite population's map is a step function); l = 3: the
  residual field |F(λ) − λ|∞ on the simplex with the fixed points;
* ``equilibria.json`` — everything printed, at full precision.

Config file keys (all optional): ``preset``, ``population``, ``n_agents``, ``seed``, ``out``, a
``[game]`` table (``q``, ``r``, ``M``, ``T``, ``steps``, ``A``, ``B``, ``targets``) and an
``[initial]`` table (``mean``, ``cov``). Command-line options override the file.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from equilibrium import Empirical, Gaussian, NonuniformGame, binary_analysis, simplex_lattice
from equilibrium.binary import BinaryAnalysis
from equilibrium.presets import DEFAULT_PRESET, PRESETS, Preset, preset
from equilibrium.result import Equilibria
from experiments import plots
from experiments.config import ConfigError, from_mapping, load_mapping

__all__ = [
    "GameOverrides",
    "InitialOverrides",
    "SolveConfig",
    "SolveReport",
    "add_arguments",
    "format_report",
    "main",
    "plot_fixed_point_map",
    "solve",
]

MAP_PNG = "fixed_point_map.png"
JSON_NAME = "equilibria.json"


@dataclass(frozen=True)
class GameOverrides:
    """Values replacing the preset's game parameters (None: keep the preset's)."""

    q: float | None = field(default=None, metadata={"range": (0.0, None)})
    r: float | None = field(default=None, metadata={"range": (0.0, None)})
    M: float | None = field(default=None, metadata={"range": (0.0, None)})
    T: float | None = field(default=None, metadata={"range": (0.0, None)})
    steps: int | None = field(default=None, metadata={"range": (1, None)})
    A: tuple[tuple[float, ...], ...] | None = None
    B: tuple[tuple[float, ...], ...] | None = None
    targets: tuple[tuple[float, ...], ...] | None = None

    def as_dict(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if v is not None}


@dataclass(frozen=True)
class InitialOverrides:
    """Mean and/or covariance replacing those of the preset's P0."""

    mean: tuple[float, ...] | None = None
    cov: tuple[tuple[float, ...], ...] | None = None

    def as_dict(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if v is not None}


@dataclass(frozen=True)
class SolveConfig:
    """What ``solve`` computes.

    Fields:
        preset: game preset name (``equilibrium.presets.PRESETS``).
        population: ``"gaussian"`` (P0 itself, section 4) or ``"empirical"`` (``n_agents`` draws
            from P0, known initial states, section 3).
        n_agents: size of the empirical population (default: the preset's ``n_agents``).
        seed: seed of ``numpy.random.default_rng`` drawing the empirical population.
        out: output folder (default ``results/solve/<preset>``).
        game, initial: overrides of the preset's values.
    """

    preset: str = DEFAULT_PRESET
    population: Literal["gaussian", "empirical"] = "gaussian"
    n_agents: int | None = field(default=None, metadata={"range": (1, None)})
    seed: int = field(default=0, metadata={"range": (0, 2**63 - 1)})
    out: str | None = None
    game: GameOverrides = field(default_factory=GameOverrides)
    initial: InitialOverrides = field(default_factory=InitialOverrides)

    def __post_init__(self) -> None:
        if self.preset not in PRESETS:
            preset(self.preset)  # raises ValueError naming the known presets

    @property
    def out_dir(self) -> Path:
        return Path(self.out) if self.out else Path("results") / "solve" / self.preset


@dataclass(frozen=True, eq=False)
class SolveReport:
    """The result of :func:`solve`.

    Attributes:
        config: the resolved :class:`SolveConfig`.
        preset: the :class:`Preset` used (before overrides).
        game: the solved :class:`~equilibrium.game.Game`.
        population: the population the split map was built on (Gaussian or Empirical).
        distribution: the Gaussian P0 (sampled from, for an empirical population).
        equilibria: every fixed point found, sorted by social cost (with method, message and the
            number of split-map evaluations).
        binary: the binary analysis for l = 2 (computed with ``distribution``), else None.
        seconds: wall time of the fixed-point search.
    """

    config: SolveConfig
    preset: Preset
    game: Any
    population: Any
    distribution: Gaussian
    equilibria: Equilibria
    binary: BinaryAnalysis | None
    seconds: float


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``collective-choice solve`` (they override ``--config``)."""
    parser.add_argument("--preset", help=f"game preset ({', '.join(sorted(PRESETS))}); "
                        f"default {DEFAULT_PRESET}")
    parser.add_argument("--config", metavar="FILE", help="TOML/YAML file (see the module docstring)")
    parser.add_argument("--population", choices=["gaussian", "empirical"],
                        help="the preset's Gaussian P0 (default) or N known draws from it")
    parser.add_argument("--n-agents", type=int, metavar="N",
                        help="size of the empirical population (default: the preset's)")
    parser.add_argument("--seed", type=int, help="seed of the empirical draws (default 0)")
    parser.add_argument("--out", metavar="DIR", help="output folder (default results/solve/<preset>)")
    parser.add_argument("--no-plot", action="store_true", help="print only, write no PNG")


def config_from_args(args: argparse.Namespace) -> SolveConfig:
    """``--config`` file (if any) with the command-line options on top; ConfigError if invalid."""
    mapping: dict[str, Any] = {}
    where = "command line"
    if getattr(args, "config", None):
        mapping = load_mapping(args.config)
        where = f"{args.config} + command line"
    for key in ("preset", "population", "n_agents", "seed", "out"):
        value = getattr(args, key, None)
        if value is not None:
            mapping[key] = value
    try:
        return from_mapping(SolveConfig, mapping, where=where)
    except ConfigError:
        raise
    except (TypeError, ValueError) as exc:  # pragma: no cover - from_mapping wraps these
        raise ConfigError(f"{where}: {exc}") from None


def solve(config: SolveConfig) -> SolveReport:
    """Build the game and population of ``config`` and compute every fixed point."""
    pre = preset(config.preset)
    game = pre.game(**config.game.as_dict())
    initial = config.initial.as_dict()
    # section 5's P0 comes with the type weights, and an Empirical population would need each agent's type
    if isinstance(game, NonuniformGame) and (initial or config.population == "empirical"):
        raise ConfigError(f"preset {config.preset!r} is nonuniform (section 5): its population is the preset's "
                          "Gaussian P0 with the type weights; [initial] overrides and --population empirical "
                          "are for the uniform presets")
    distribution = pre.population(**initial)
    if distribution.n != game.n:
        raise ConfigError(f"initial: the distribution has dimension {distribution.n}, the game "
                          f"has n = {game.n}")
    if config.population == "empirical":
        n_agents = config.n_agents if config.n_agents is not None else pre.n_agents
        population = Empirical(distribution.sample(n_agents, np.random.default_rng(config.seed)))
    else:
        population = distribution
    t0 = time.perf_counter()
    eqs = game.fixed_points(population, allow_empty=True)
    seconds = time.perf_counter() - t0
    binary = binary_analysis(game, distribution) if game.l == 2 and _has_split_map(game) else None
    return SolveReport(config=config, preset=pre, game=game, population=population,
                       distribution=distribution, equilibria=eqs, binary=binary, seconds=seconds)


# ---------------------------------------------------------------------------------------------
# Text
# ---------------------------------------------------------------------------------------------
def _has_split_map(game) -> bool:
    """``game`` has the split map λ ↦ F_s(λ) of sections 2–4: plotted by :func:`plot_fixed_point_map`
    (l = 2, 3) and, for l = 2, analysed by the binary theory ξ₁₂, S(Σ0) (:func:`binary_analysis`)."""
    return not isinstance(game, NonuniformGame)  # section 5's split map is G_p on the mean paths, not F_s(λ)


def _m(game) -> str:
    """M, one number when the game has one type weighing every target alike, else the (types, l)
    terminal weights M_θj and the type weights."""
    M = game.type_arrays.M
    if game.n_types == 1 and np.all(M == M.flat[0]):
        return f"{M.flat[0]:g}"
    return f"{[_short(row) for row in M]} per type (weights {_short(game.weights)})"


def _vec(x, digits: int = 6) -> str:
    return "(" + ", ".join(f"{v:.{digits}f}" for v in np.asarray(x, dtype=float)) + ")"


def _short(x) -> str:
    return "(" + ", ".join(f"{v:g}" for v in np.asarray(x, dtype=float)) + ")"


def stability_label(stability: float | None) -> str:
    if stability is None:
        return "n/a (finite population)"
    return f"{stability:.3g} ({'stable' if stability < 1 else 'unstable'})"


def _s_region(ba: BinaryAnalysis) -> str:
    """S(Σ0) as an interval of one coordinate of μ0 when the normal is a coordinate axis."""
    if ba.a is None:
        return "empty (no multiplicity possible)"
    nrm = ba.normal
    big = np.flatnonzero(np.abs(nrm) > 1e-9 * np.max(np.abs(nrm)))
    if big.size == 1:
        i = int(big[0])
        lo, hi = sorted((ba.a / nrm[i], ba.b / nrm[i]))
        return f"{{μ0 : {lo:.4g} < μ0_{i + 1} < {hi:.4g}}}"
    return f"{{μ0 : {ba.a:.6g} < nᵀμ0 < {ba.b:.6g}}}, n = β12 − θ12 = {_short(np.round(nrm, 6))}"


def _table(rows: list[list[str]], header: list[str]) -> list[str]:
    widths = [max(len(header[c]), *(len(r[c]) for r in rows)) for c in range(len(header))]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    lines = [fmt.format(*header), fmt.format(*("-" * w for w in widths))]
    lines += [fmt.format(*r) for r in rows]
    return [s.rstrip() for s in lines]


def format_report(rep: SolveReport) -> str:
    """The printed report: game, population, search, the equilibrium table, binary analysis."""
    g, cfg = rep.game, rep.config
    lines = [f"preset {cfg.preset}: {rep.preset.description.split('. ')[0]}."]
    if cfg.game.as_dict() or cfg.initial.as_dict():
        lines.append(f"overrides: {dict(cfg.game.as_dict(), **cfg.initial.as_dict())}")
    lines.append(f"game: n = {g.n}, m = {g.m}, l = {g.l} targets {[_short(p) for p in g.targets]}; "
                 f"q = {g.q:g}, r = {g.r:g}, M = {_m(g)}, T = {g.T:g}, {g.steps} steps (dt = {g.dt:g})")
    d = rep.distribution
    if isinstance(rep.population, Empirical):
        lines.append(f"population: {rep.population.size} known initial states drawn from "
                     f"N({_short(d.mean)}, Σ0) with default_rng({cfg.seed}); "
                     f"x̄0 = {_vec(rep.population.mean, 4)}")
    else:
        lines.append(f"population: Gaussian P0 = N(μ0 = {_short(d.mean)}, Σ0 = "
                     f"{[_short(row) for row in d.cov]})")
    eqs = rep.equilibria
    lines.append(f"search: {eqs.method}; {eqs.n_evaluations} split-map evaluations; "
                 f"{rep.seconds:.2f} s")
    lines.append(f"{len(eqs)} equilibri{'um' if len(eqs) == 1 else 'a'} (sorted by social cost):")
    header = ["#", "split λ"] + (["counts"] if isinstance(rep.population, Empirical) else []) + [
        "social cost", "residual", "stability ρ"]
    rows = []
    for i, e in enumerate(eqs, 1):
        row = [str(i), _vec(e.split)]
        if isinstance(rep.population, Empirical):
            row.append("(" + ", ".join(str(int(c)) for c in e.counts) + ")")
        row += [f"{e.social_cost:.6g}", f"{e.residual:.2e}", stability_label(e.stability)]
        rows.append(row)
    if rows:
        lines += ["  " + s for s in _table(rows, header)]
    else:
        lines.append("  (none) " + eqs.message)
    if rep.binary is not None:
        lines += ["binary analysis (l = 2, equilibrium.binary):"] + [
            "  " + s for s in _binary_lines(rep)]
    return "\n".join(lines)


def _binary_lines(rep: SolveReport) -> list[str]:
    ba = rep.binary
    mu = rep.population.mean
    empirical = isinstance(rep.population, Empirical)
    sign = ("> 0: positive feedback, several fixed points possible" if ba.slope > 0
            else "≤ 0: at most one fixed point (Theorems fixed1 (3), existance11 (iii))")
    out = [f"s = ξ12ᵀ(p1 − p2) = {ba.slope:.6g} ({sign})",
           f"σ² = β12ᵀΣ0β12 = {ba.sigma2:.6g}; s²/(2π) = {ba.slope ** 2 / (2 * np.pi):.6g} "
           f"(σ² ≥ s²/(2π): {'yes' if ba.flat else 'no'})",
           f"S(Σ0) = {_s_region(ba)}"]
    where = "x̄0 of the sample" if empirical else "μ0"
    out.append(f"{where} = {_short(np.round(mu, 6))} is {'inside' if ba.in_S(mu) else 'outside'} S(Σ0)")
    if empirical:
        out.append("uniqueness guaranteed (finite population): "
                   + ("yes, s < 0 (Theorem fixed1 (3): at most one)" if ba.slope < 0 else
                      "no (s ≥ 0: Theorem fixed1 (2) guarantees existence only)"))
    else:
        why = ("s ≤ 0 (Theorem existance11 (iii))" if ba.slope <= 0 else
               "σ² ≥ s²/(2π) (Theorem Flat, 1)" if ba.flat else
               "μ0 ∉ S(Σ0) (Theorem Flat, 2)")
        out.append("uniqueness guaranteed: " + (f"yes, {why}" if ba.unique_guaranteed(mu) else
                                                "no (μ0 ∈ S(Σ0) and σ² < s²/(2π))"))
    return out


def report_dict(rep: SolveReport) -> dict[str, Any]:
    """Everything printed, as JSON-ready plain values (full precision)."""
    g = rep.game
    d: dict[str, Any] = {
        "preset": rep.config.preset,
        "overrides": dict(rep.config.game.as_dict(), **rep.config.initial.as_dict()),
        "game": dict(A=g.A.tolist(), B=g.B.tolist(), targets=g.targets.tolist(), q=g.q, r=g.r,
                     M=np.asarray(g.M).tolist(), T=g.T, steps=g.steps),
        "population": {"kind": rep.config.population, "mean": rep.distribution.mean.tolist(),
                       "cov": rep.distribution.cov.tolist()},
        "method": rep.equilibria.method,
        "message": rep.equilibria.message,
        "n_evaluations": int(rep.equilibria.n_evaluations),
        "equilibria": [
            {"split": e.split.tolist(),
             "counts": None if e.counts is None else [int(c) for c in e.counts],
             "social_cost": float(e.social_cost), "residual": float(e.residual),
             "stability": None if e.stability is None else float(e.stability),
             "stable": None if e.stability is None else bool(e.stability < 1)}
            for e in rep.equilibria],
    }
    if isinstance(rep.population, Empirical):
        d["population"].update(n_agents=rep.population.size, seed=rep.config.seed,
                               xbar0=rep.population.mean.tolist())
    ba = rep.binary
    if ba is not None:
        mu = rep.population.mean
        d["binary"] = {"slope": ba.slope, "sigma2": ba.sigma2, "flat": bool(ba.flat),
                       "S": None if ba.a is None else [ba.a, ba.b], "normal": ba.normal.tolist(),
                       "in_S": bool(ba.in_S(mu)),
                       "unique_guaranteed": bool(ba.slope < 0) if isinstance(rep.population, Empirical)
                       else bool(ba.unique_guaranteed(mu))}
    return d


# ---------------------------------------------------------------------------------------------
# Plots
# ---------------------------------------------------------------------------------------------
def split_map_values(game, population, alpha: np.ndarray) -> np.ndarray:
    """F(α, 1−α)_1 on a grid (F_s for a distribution, F/N for an Empirical population)."""
    lam = np.stack([alpha, 1.0 - alpha], axis=-1)
    return population.basin_probabilities(game.basins, lam)[..., 0]


def plot_fixed_point_map(rep: SolveReport, path: str | Path, *, resolution: int = 90) -> Path | None:
    """The split map with its fixed points (l = 2) or its residual field on Δ_3 (l = 3)."""
    game, pop, eqs = rep.game, rep.population, rep.equilibria
    if not _has_split_map(game):
        return None
    empirical = isinstance(pop, Empirical)
    title = f"{rep.config.preset}: {len(eqs)} fixed point(s)"
    if game.l == 2:
        fig, ax = plots.figure(size=(5.6, 5.2))
        if empirical:
            alpha = np.arange(pop.size + 1) / pop.size
        else:
            alpha = np.linspace(0.0, 1.0, 801)
        F1 = split_map_values(game, pop, alpha)
        fixed = [(float(e.split[0]), None if e.stability is None else bool(e.stability < 1))
                 for e in eqs]
        plots.plot_split_map(ax, alpha, F1, fixed, step=empirical,
                             label="F(α, 1−α)₁ / N" if empirical else "F_s(α, 1−α)₁")
        sub = ""
        if rep.binary is not None and rep.binary.a is not None:
            sub = f"\nS(Σ0) = {_s_region(rep.binary)}; s = {rep.binary.slope:.4g}"
        ax.set_title(title + sub)
    elif game.l == 3:
        fig, ax = plots.figure(size=(6.4, 5.2))
        lam = simplex_lattice(3, resolution)
        res = np.max(np.abs(pop.basin_probabilities(game.basins, lam) - lam), axis=1)
        pts = [(e.split, None if e.stability is None else bool(e.stability < 1)) for e in eqs]
        plots.plot_simplex_field(ax, lam, res, pts, fig=fig,
                                 label="|F(λ) − λ|∞" if empirical else "|F_s(λ) − λ|∞")
        ax.set_title(title + "\nresidual of the split map on the simplex Δ₃", pad=14)
    else:
        return None
    return plots.save(fig, path)


# ---------------------------------------------------------------------------------------------
# Entry point
# ---------------------------------------------------------------------------------------------
def main(args: argparse.Namespace) -> int:
    """``collective-choice solve``: print the report, write the plot and the JSON; exit code."""
    try:
        config = config_from_args(args)
        rep = solve(config)
    except (ConfigError, ValueError, TypeError) as exc:
        raise ConfigError(str(exc)) from None
    print(format_report(rep))
    out = config.out_dir
    out.mkdir(parents=True, exist_ok=True)
    (out / JSON_NAME).write_text(json.dumps(report_dict(rep), indent=2), encoding="utf-8")
    written = [out / JSON_NAME]
    if not getattr(args, "no_plot", False):
        png = plot_fixed_point_map(rep, out / MAP_PNG)
        if png is None:
            what = (f"l = {rep.game.l} targets" if _has_split_map(rep.game)
                    else "a nonuniform game (section 5)")
            print(f"(no fixed-point plot for {what})")
        else:
            written.append(png)
    print("wrote " + ", ".join(str(p) for p in written))
    return 0 if len(rep.equilibria) else 1
