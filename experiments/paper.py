"""``collective-choice paper``: the paper's simulation section (section 6) as figures and a report.

    collective-choice paper [--out DIR] [--quick] [--seed S]

Reproduces, on the discrete game of this project (docs/conventions.md §1), every experiment
of section ``section: simulation`` of Salhab, Malhamé, Le Ny (2018) and writes into ``--out``
(default ``results/paper``):

=============================  ==============================================================
``fig1_known_states.png``      Fig 1: three targets, N = 600 known initial states drawn from
                               N((−10, 0), 5 I_2); the fixed point of F (eq:finiteop, exact
                               lattice search) closest to the paper's λ = (564, 11, 25); all
                               agents' trajectories coloured by target, anticipated x̂ and
                               realized mean.
``fig2_distribution.png``      Fig 2: only P0 known; the F_s fixed point (Broyden multi-start),
                               trajectories of the same 600 draws, x̂ against the realized mean.
``fig3_effect_of_q.png``       Fig 3: q ∈ {0, 4, 6}, same initial states (agents whose choice
                               changed from the previous panel are ringed).
``fig4_effect_of_r.png``       Fig 4: q = 14, r ∈ {3, 30, 60}.
``fig9_binary_eq1.png`` …      Figs 9–11: binary Gaussian case A = B = I_2, p = (∓20, 0),
``fig11_binary_eq3.png``       μ0 = (0.5, 5) inside S(Σ0): one figure per equilibrium (N = 500).
``fig_binary_outside.png``     μ0 = (18, 5) outside S(Σ0): the unique equilibrium.
``fig_binary_split_maps.png``  F_s(α)_1 inside and outside S(Σ0), and the strip S(Σ0).
``report.md``                  the figures, the parameters used and, for every number or claim
                               the paper reports, what this project finds and whether it
                               matches (``comparisons.json``: the same, machine-readable).
=============================  ==============================================================

The paper leaves T, M (and q, r for some figures) unstated; the presets of
``equilibrium/presets.py`` (``paper_three_targets``, ``paper_three_targets_q``,
``paper_three_targets_r``, ``paper_binary``, ``paper_binary_outside``) hold the values chosen by
the search in ``experiments/tune_presets.py`` and explain them. When a game has several
equilibria, the figure shows the one closest to the split the paper reports (or, where it reports
none, the one of least social cost); the report lists them all.

``--quick`` (for tests) uses N = 120 / 150 agents and skips the extra seeds and scans.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from equilibrium import Empirical, binary_analysis
from equilibrium.presets import Preset, preset
from experiments import plots

__all__ = [
    "FIGURES",
    "Comparison",
    "PaperOptions",
    "PaperResult",
    "add_arguments",
    "main",
    "run",
]

FIG1 = "fig1_known_states.png"
FIG2 = "fig2_distribution.png"
FIG3 = "fig3_effect_of_q.png"
FIG4 = "fig4_effect_of_r.png"
FIG9 = "fig9_binary_eq1.png"
FIG10 = "fig10_binary_eq2.png"
FIG11 = "fig11_binary_eq3.png"
FIG_OUTSIDE = "fig_binary_outside.png"
FIG_BINARY_MAPS = "fig_binary_split_maps.png"
#: every figure ``paper`` writes, in report order
FIGURES = (FIG1, FIG2, FIG3, FIG4, FIG9, FIG10, FIG11, FIG_OUTSIDE, FIG_BINARY_MAPS)
REPORT = "report.md"
COMPARISONS = "comparisons.json"

MATCHED, CLOSE, PARTLY, NOT_MATCHED = "matched", "close", "partly", "not matched"

_PAPER_FIG1 = (564, 11, 25)
_PAPER_FIG2 = ("0.9162", "0.0258", "0.058")
_PAPER_FIG3 = {0.0: ("0", "0.25", "0.75"), 4.0: ("0", "0.16", "0.84")}
_PAPER_BINARY = (("0.89", "0.11"), ("0.4", "0.6"), ("0", "1"))
_THREE_AXES = ("x₁ (position)", "x₂ (velocity)")
_BINARY_AXES = ("x₁", "x₂")


@dataclass(frozen=True)
class Comparison:
    """One number or claim of the paper against this project's result.

    Attributes:
        figure: the paper's figure ("Fig 1", …).
        quantity: what is compared.
        paper: the paper's value or claim, as printed there.
        here: this project's value.
        status: ``matched`` (agrees to the paper's printed precision, or the claim holds),
            ``close`` (within sampling error / 0.02), ``partly`` (part of a claim holds) or
            ``not matched``.
        note: why, when not matched.
    """

    figure: str
    quantity: str
    paper: str
    here: str
    status: str
    note: str = ""


@dataclass(frozen=True)
class PaperOptions:
    """Sizes of the run.

    Attributes:
        quick: small populations, no extra seeds or scans (tests).
        seed: seed of ``numpy.random.default_rng`` drawing the initial states.
        n_three: N of the three-target experiments (paper: 600).
        n_binary: N of the binary experiments (paper: 500).
        extra_seeds: further samples on which the number of fixed points of F is counted (Fig 1).
        consensus_scan: find the q at which Fig 3's game reaches consensus.
    """

    quick: bool = False
    seed: int = 0
    n_three: int = 600
    n_binary: int = 500
    extra_seeds: int = 4
    consensus_scan: bool = True

    @classmethod
    def make(cls, quick: bool = False, seed: int = 0) -> PaperOptions:
        if quick:
            return cls(quick=True, seed=seed, n_three=120, n_binary=150, extra_seeds=0,
                       consensus_scan=False)
        return cls(seed=seed)


@dataclass
class PaperResult:
    """What :func:`run` produced."""

    out: Path
    figures: list[Path]
    comparisons: list[Comparison]
    report: Path
    seconds: float
    sections: list[dict] = field(default_factory=list)


# ---------------------------------------------------------------------------------------------
# Comparison helpers
# ---------------------------------------------------------------------------------------------
def _decimals(text: str) -> int:
    return len(text.split(".")[1]) if "." in text else 0


def _fmt(x, digits: int = 4) -> str:
    return "(" + ", ".join(f"{v:.{digits}f}" for v in np.asarray(x, dtype=float)) + ")"


def compare_split(ours, paper: Sequence[str], decimals: int | None = None) -> str:
    """``matched`` if every component rounds to the paper's printed value, ``close`` within 0.02.

    The precision is that of the paper's strings (their most decimals, at least 2: a printed "0"
    or "1" in a split is read as 0.00 or 1.00); ``decimals`` overrides it.
    """
    ours = np.asarray(ours, dtype=float)
    ref = np.array([float(p) for p in paper])
    d = max(2, *(_decimals(p) for p in paper)) if decimals is None else decimals
    err = np.abs(ours - ref)
    if np.all(err <= 0.5 * 10.0 ** (-d) + 1e-12):
        return MATCHED
    if np.all(err <= 0.02):
        return CLOSE
    return NOT_MATCHED


def _closest(eqs, target) -> object:
    target = np.asarray(target, dtype=float)
    return min(eqs, key=lambda e: float(np.max(np.abs(e.split - target))))


def _params(p: Preset, **over) -> str:
    v = dict(q=p.q, r=p.r, M=p.M, T=p.T, steps=p.steps)
    v.update(over)
    return ", ".join(f"{k} = {val:g}" for k, val in v.items())


def _split_title(lam, counts=None) -> str:
    if counts is not None:
        return "λ = (" + ", ".join(str(int(c)) for c in counts) + ")"
    return "λ = " + _fmt(lam, 3)


def _final_distance(game, X, choice) -> float:
    """Mean distance of the agents' final states to their chosen targets."""
    return float(np.mean(np.linalg.norm(X[-1] - game.targets[choice], axis=1)))


# ---------------------------------------------------------------------------------------------
# Sections
# ---------------------------------------------------------------------------------------------
def _three_known(out: Path, opt: PaperOptions, X0: np.ndarray) -> dict:
    pre = preset("paper_three_targets")
    game = pre.game()
    N = X0.shape[0]
    eqs = game.fixed_points(Empirical(X0))
    target = np.array(_PAPER_FIG1) * N / 600
    eq = min(eqs, key=lambda e: float(np.max(np.abs(e.counts - target))))
    X, _ = eq.rollout(X0)
    realized = X.mean(axis=1)
    dev = float(np.max(np.abs(realized - eq.mean_path)))
    fig, ax = plots.figure(size=(7.0, 5.6))
    plots.plot_trajectories(ax, X, choice=eq.choice(X0), targets=game.targets, anticipated=eq.mean_path,
                            realized=realized)
    ax.set_xlabel(_THREE_AXES[0])
    ax.set_ylabel(_THREE_AXES[1])
    ax.set_title(f"Fig 1 — known initial states, N = {N}: {_split_title(None, eq.counts)}\n"
                 f"({len(eqs)} fixed point(s) of F; max |x̄ − x̂| = {dev:.1e})")
    path = plots.save(fig, out / FIG1)
    counts_per_seed = {opt.seed: len(eqs)}
    for s in range(opt.seed + 1, opt.seed + 1 + opt.extra_seeds):
        Xs = pre.population().sample(N, np.random.default_rng(s))
        counts_per_seed[s] = len(game.fixed_points(Empirical(Xs), allow_empty=True))
    diff = int(np.max(np.abs(eq.counts - target)))
    tol = max(1, round(0.01 * N))
    paper_counts = "(564, 11, 25)" + ("" if N == 600 else f" × {N}/600")
    cmp = [
        Comparison("Fig 1", f"fixed point of F for N = {N} known initial states", paper_counts,
                   "(" + ", ".join(str(int(c)) for c in eq.counts) + ")",
                   CLOSE if diff <= tol else NOT_MATCHED,
                   f"the paper's 600 draws are unknown; here default_rng({opt.seed}); largest "
                   f"difference {diff} agent(s) (close: ≤ 1% of N)"),
        Comparison("Fig 1", "F has multiple fixed points", "yes (λ is one of several)",
                   ", ".join(f"seed {s}: {c}" for s, c in counts_per_seed.items()),
                   MATCHED if counts_per_seed[opt.seed] > 1 else
                   PARTLY if any(c > 1 for c in counts_per_seed.values()) else NOT_MATCHED,
                   "number of fixed points depends on the sample"),
        Comparison("Fig 1", "realized mean replicates the anticipated mean", "yes",
                   f"max |x̄_k − x̂_k| = {dev:.1e}", MATCHED if dev < 1e-8 else NOT_MATCHED),
    ]
    eq_list = [[int(c) for c in e.counts] for e in eqs]
    return dict(title="Fig 1 — three targets, known initial states", figures=[path], comparisons=cmp,
                preset=pre, params=_params(pre) + f", N = {N}, seed {opt.seed}",
                equilibria=f"fixed points of F (counts): {eq_list}; shown: "
                           f"{[int(c) for c in eq.counts]}")


def _three_distribution(out: Path, opt: PaperOptions, X0: np.ndarray) -> dict:
    pre = preset("paper_three_targets")
    game = pre.game()
    eqs = game.fixed_points(pre.population())
    ref = np.array([float(v) for v in _PAPER_FIG2])
    eq = _closest(eqs, ref)
    choice = eq.choice(X0)
    X, _ = eq.rollout(X0, choice=choice)
    realized = X.mean(axis=1)
    dev = float(np.max(np.linalg.norm(realized - eq.mean_path, axis=1)))
    scale = float(np.max(np.linalg.norm(eq.mean_path - eq.mean_path[0], axis=1)))
    share = np.bincount(choice, minlength=game.l) / len(X0)
    fig, ax = plots.figure(size=(7.0, 5.6))
    plots.plot_trajectories(ax, X, choice=choice, targets=game.targets, anticipated=eq.mean_path, realized=realized)
    ax.set_xlabel(_THREE_AXES[0])
    ax.set_ylabel(_THREE_AXES[1])
    ax.set_title(f"Fig 2 — only P0 known: F_s fixed point {_split_title(eq.split)}\n"
                 f"{len(X0)} draws: realized shares {_fmt(share, 3)}; max |x̄ − x̂| = {dev:.2f}")
    path = plots.save(fig, out / FIG2)
    cmp = [
        Comparison("Fig 2", "F_s fixed point (Broyden)", "(0.9162, 0.0258, 0.058)", _fmt(eq.split),
                   compare_split(eq.split, _PAPER_FIG2),
                   "T and M were fitted to this split (tune_presets fig12), so it checks the fit"),
        Comparison("Fig 2", "actual average ≈ anticipated mean", "approximately the same",
                   f"max |x̄ − x̂| = {dev:.2f} ({100 * dev / scale:.1f}% of the path's extent)",
                   MATCHED if dev < 0.05 * scale else NOT_MATCHED),
    ]
    return dict(title="Fig 2 — three targets, distribution only", figures=[path], comparisons=cmp,
                preset=pre, params=_params(pre) + f"; trajectories of {len(X0)} draws (seed {opt.seed})",
                equilibria="F_s fixed points: " + ", ".join(
                    f"{_fmt(e.split)} (ρ = {e.stability:.3g})" for e in eqs))


def _sweep_panels(pre: Preset, name: str, values, X0, paper_splits, fig_label, out_name):
    """Rollouts and panels for a parameter sweep of a three-target preset (Figs 3–4)."""
    pop = pre.population()
    rows = []
    fig, axes = plots.figure(1, len(values), size=(5.0 * len(values), 4.8))
    prev = None
    for ax, v in zip(axes, values, strict=True):
        game = pre.game(**{name: v})
        eqs = game.fixed_points(pop)
        ref = paper_splits.get(v)
        eq = _closest(eqs, [float(x) for x in ref]) if ref is not None else eqs[0]
        choice = eq.choice(X0)
        X, _ = eq.rollout(X0, choice=choice)
        changed = None if prev is None else choice != prev
        plots.plot_trajectories(ax, X, choice=choice, targets=game.targets, anticipated=eq.mean_path,
                                realized=X.mean(axis=1), highlight=changed,
                                highlight_label=f"changed since {name} = {rows[-1]['value']:g}"
                                if rows else "")
        ax.set_title(f"{fig_label}: {name} = {v:g}: {_split_title(eq.split)}")
        ax.set_xlabel(_THREE_AXES[0])
        ax.set_ylabel(_THREE_AXES[1])
        rows.append(dict(value=v, eqs=eqs, eq=eq, choice=choice,
                         distance=_final_distance(game, X, choice)))
        prev = choice
    lims = np.array([[ax.get_xlim(), ax.get_ylim()] for ax in axes])
    for ax in axes:
        ax.set_xlim(lims[:, 0, 0].min(), lims[:, 0, 1].max())
        ax.set_ylim(lims[:, 1, 0].min(), lims[:, 1, 1].max())
    return plots.save(fig, out_name), rows


def _effect_of_q(out: Path, opt: PaperOptions, X0: np.ndarray) -> dict:
    pre = preset("paper_three_targets_q")
    name, values = pre.extra["sweep"]
    path, rows = _sweep_panels(pre, name, values, X0, _PAPER_FIG3, "Fig 3", out / FIG3)
    cmp = []
    for row in rows:
        q, lam = row["value"], row["eq"].split
        if q in _PAPER_FIG3:
            paper = _PAPER_FIG3[q]
            cmp.append(Comparison("Fig 3", f"split at q = {q:g}", "(" + ", ".join(paper) + ")",
                                  _fmt(lam, 3), compare_split(lam, paper),
                                  "r, M, T were fitted to q = 0 and q = 4 (tune_presets fig3)"))
    lam6 = rows[-1]["eq"].split
    consensus_q = None
    if opt.consensus_scan:
        for q in np.arange(8.0, 40.1, 2.0):
            eqs = pre.game(q=q).fixed_points(pre.population())
            if max(e.split[2] for e in eqs) >= 0.995:
                consensus_q = float(q)
                break
    note = ("with q = 0 and q = 4 matched, the q = 6 split is (0, 0.11-0.12, 0.89) for every T in "
            "[0.6, 1.2] (tune_presets fig3): the split moves almost linearly in q here")
    if consensus_q is not None:
        note += f"; with these values consensus (λ3 ≥ 0.995) first occurs at q = {consensus_q:g} (q step 2)"
    cmp.append(Comparison("Fig 3", "q = 6: consensus at p3", "consensus (0, 0, 1)", _fmt(lam6, 3),
                          MATCHED if lam6[2] >= 0.995 else NOT_MATCHED, note))
    gained = [bool(rows[i + 1]["eq"].split[2] > rows[i]["eq"].split[2]) for i in range(len(rows) - 1)]
    cmp.append(Comparison("Fig 3", "larger q: agents switch to the majority (p3)", "yes",
                          "p3 share " + " → ".join(f"{r['eq'].split[2]:.3f}" for r in rows),
                          MATCHED if all(gained) else NOT_MATCHED))
    return dict(title="Fig 3 — effect of the social weight q", figures=[path], comparisons=cmp,
                preset=pre, params=_params(pre, q=float("nan")).replace("q = nan", "q ∈ {0, 4, 6}")
                + f"; the same {len(X0)} initial states as Figs 1–2",
                equilibria="; ".join(f"q = {r['value']:g}: " + ", ".join(_fmt(e.split, 3) for e in r["eqs"])
                                     for r in rows))


def _effect_of_r(out: Path, opt: PaperOptions, X0: np.ndarray) -> dict:
    pre = preset("paper_three_targets_r")
    name, values = pre.extra["sweep"]
    path, rows = _sweep_panels(pre, name, values, X0, {}, "Fig 4", out / FIG4)
    s = {row["value"]: row["eq"].split for row in rows}
    d = [row["distance"] for row in rows]
    s3, s30, s60 = s[3.0], s[30.0], s[60.0]
    cmp = [
        Comparison("Fig 4", "r = 3: consensus at p3", "consensus", _fmt(s3, 3),
                   MATCHED if s3[2] >= 0.995 else PARTLY if s3[2] >= 0.9 else NOT_MATCHED,
                   "near-consensus: in the (T, M) search (tune_presets fig4), games with >= 1% "
                   "at p1 for r = 30 keep at most 96% at p3 for r = 3"),
        Comparison("Fig 4", "r = 30: some agents go to p1", "yes", f"p1 share {s30[0]:.3f}",
                   MATCHED if s30[0] > 0.005 and s30[0] > s3[0] else NOT_MATCHED),
        Comparison("Fig 4", "r = 30: nobody at p2 yet (implied)", "p2 empty", f"p2 share {s30[1]:.3f}",
                   MATCHED if s30[1] <= 0.005 else NOT_MATCHED,
                   "in the (T, M) search (tune_presets fig4), games with >= 1% at p1 for r = 30 "
                   "have >= 4.7% at p2"),
        Comparison("Fig 4", "r = 60: a third group goes to p2", "yes",
                   f"p2 share {s60[1]:.3f} (r = 30: {s30[1]:.3f}); p1 {s60[0]:.3f}",
                   MATCHED if s60[1] > 0.005 and s30[1] <= 0.005 else
                   PARTLY if s60[1] > s30[1] else NOT_MATCHED,
                   "the p2 group grows with r but exists already at r = 30"),
        Comparison("Fig 4", "smaller r: agents end in smaller neighbourhoods of the targets", "yes",
                   "mean final distance " + " < ".join(f"{x:.3g}" for x in d) + " for r = "
                   + ", ".join(f"{v:g}" for v in values),
                   MATCHED if all(d[i] < d[i + 1] for i in range(len(d) - 1)) else NOT_MATCHED),
    ]
    return dict(title="Fig 4 — effect of the control weight r (q = 14)", figures=[path],
                comparisons=cmp, preset=pre,
                params=_params(pre, r=float("nan")).replace("r = nan", "r ∈ {3, 30, 60}")
                + f"; the same {len(X0)} initial states",
                equilibria="; ".join(f"r = {r['value']:g}: " + ", ".join(_fmt(e.split, 3) for e in r["eqs"])
                                     for r in rows))


def _binary(out: Path, opt: PaperOptions) -> dict:
    pre_in, pre_out = preset("paper_binary"), preset("paper_binary_outside")
    game = pre_in.game()
    pop_in, pop_out = pre_in.population(), pre_out.population()
    ba = binary_analysis(game, pop_in)
    N = opt.n_binary
    by_cost = game.fixed_points(pop_in)  # sorted by social cost: `solve` numbers them 1, 2, … in this order
    number = {id(e): i for i, e in enumerate(by_cost, 1)}
    eqs_in = sorted(by_cost, key=lambda e: -e.split[0])  # the paper's figure order (left split first)
    eqs_out = game.fixed_points(pop_out)
    X_in = pop_in.sample(N, np.random.default_rng(opt.seed))
    X_out = pop_out.sample(N, np.random.default_rng(opt.seed))
    paths = []
    names = (FIG9, FIG10, FIG11)
    for k, eq in enumerate(eqs_in):
        choice = eq.choice(X_in)
        X, _ = eq.rollout(X_in, choice=choice)
        fig, ax = plots.figure(size=(6.6, 5.4))
        plots.plot_trajectories(ax, X, choice=choice, targets=game.targets, anticipated=eq.mean_path,
                                realized=X.mean(axis=1))
        ax.set_xlabel(_BINARY_AXES[0])
        ax.set_ylabel(_BINARY_AXES[1])
        label = f"Fig {9 + k}" if k < 3 else f"equilibrium #{number[id(eq)]}"
        stab = "stable" if eq.stability < 1 else "unstable"
        ax.set_title(f"{label} — binary Gaussian case, μ0 = (0.5, 5) ∈ S(Σ0): equilibrium #{number[id(eq)]} of "
                     f"{len(eqs_in)}\n{_split_title(eq.split)} ({stab}, ρ = {eq.stability:.3g}); "
                     f"{N} draws")
        name = names[k] if k < 3 else f"fig_binary_eq{k + 1}.png"
        paths.append(plots.save(fig, out / name))
    eq_o = eqs_out[0]
    choice = eq_o.choice(X_out)
    X, _ = eq_o.rollout(X_out, choice=choice)
    fig, ax = plots.figure(size=(6.6, 5.4))
    plots.plot_trajectories(ax, X, choice=choice, targets=game.targets, anticipated=eq_o.mean_path,
                            realized=X.mean(axis=1))
    ax.set_xlabel(_BINARY_AXES[0])
    ax.set_ylabel(_BINARY_AXES[1])
    ax.set_title(f"Binary Gaussian case, μ0 = (18, 5) ∉ S(Σ0): {len(eqs_out)} equilibrium\n"
                 f"{_split_title(eq_o.split)}; {N} draws")
    paths.append(plots.save(fig, out / FIG_OUTSIDE))
    paths.append(_binary_maps(out, game, ba, pop_in, pop_out, eqs_in, eqs_out))
    lo, hi = sorted((ba.a / ba.normal[0], ba.b / ba.normal[0]))
    cmp = [Comparison("Figs 9–11", "S(Σ0) delimited by", "x = −15 and x = 15",
                      f"x = {lo:.2f} and x = {hi:.2f}",
                      MATCHED if abs(lo + 15) <= 0.5 and abs(hi - 15) <= 0.5 else NOT_MATCHED,
                      "q was tuned for this (tune_presets binary)"),
           Comparison("Figs 9–11", "number of equilibria at μ0 = (0.5, 5)", "3", str(len(eqs_in)),
                      MATCHED if len(eqs_in) == 3 else NOT_MATCHED)]
    why = {0: "S(Σ0) = ±15 with Σ0 = 15 I_2 forces s/σ ≥ 5.3, hence a stable left split ≥ 0.99",
           1: "with μ0 right of 0 the reflection x1 → −x1 puts the unstable split above 0.5",
           2: ""}
    for k, paper in enumerate(_PAPER_BINARY):
        if k < len(eqs_in):
            st = compare_split(eqs_in[k].split, paper, decimals=2)
            cmp.append(Comparison(f"Fig {9 + k}", f"equilibrium #{number[id(eqs_in[k])]} (solve's numbering, by "
                                  "social cost) at μ0 = (0.5, 5)",
                                  "(" + ", ".join(paper) + ")", _fmt(eqs_in[k].split, 4), st,
                                  "" if st == MATCHED else why[k]))
    cmp.append(Comparison("Figs 9–11", "μ0 = (18, 5) outside S(Σ0): unique equilibrium λ = (0, 1)",
                          "unique, (0, 1)", f"{len(eqs_out)}: " + ", ".join(_fmt(e.split, 4) for e in eqs_out),
                          MATCHED if len(eqs_out) == 1 and compare_split(eqs_out[0].split, ("0", "1"), 2)
                          == MATCHED else NOT_MATCHED))
    return dict(title="Figs 9–11 — binary Gaussian case: multiplicity inside S(Σ0), uniqueness outside",
                figures=paths, comparisons=cmp, preset=pre_in,
                params=_params(pre_in) + f"; Σ0 = 15 I_2; trajectories of {N} draws (seed {opt.seed})",
                equilibria=("μ0 = (0.5, 5): " + ", ".join(f"{_fmt(e.split)} (ρ = {e.stability:.3g})"
                                                          for e in eqs_in)
                            + "; μ0 = (18, 5): " + ", ".join(_fmt(e.split) for e in eqs_out)
                            + f"; s = {ba.slope:.4g}, σ² = {ba.sigma2:.4g}"))


def _binary_maps(out, game, ba, pop_in, pop_out, eqs_in, eqs_out) -> Path:
    fig, axes = plots.figure(1, 3, size=(15.0, 4.9))
    alpha = np.linspace(0.0, 1.0, 801)
    for ax, pop, eqs, where in ((axes[0], pop_in, eqs_in, "μ0 = (0.5, 5) ∈ S(Σ0)"),
                                (axes[1], pop_out, eqs_out, "μ0 = (18, 5) ∉ S(Σ0)")):
        F1 = pop.basin_probabilities(game.basins, np.stack([alpha, 1 - alpha], axis=1))[:, 0]
        plots.plot_split_map(ax, alpha, F1, [(float(e.split[0]), bool(e.stability < 1)) for e in eqs],
                             label="F_s(α, 1−α)₁")
        ax.set_title(f"F_s for {where}: {len(eqs)} fixed point(s)")
    ax = axes[2]
    lo, hi = sorted((ba.a / ba.normal[0], ba.b / ba.normal[0]))
    ax.axvspan(lo, hi, color="#1f77b4", alpha=0.12, label=f"S(Σ0): {lo:.2f} < μ0,1 < {hi:.2f}")
    for x in (lo, hi):
        ax.axvline(x, color="#1f77b4", linewidth=1.0)
    for k, p in enumerate(game.targets):
        ax.scatter(*p, s=170, marker="*", color=plots.target_color(k), edgecolors="black", zorder=5)
        ax.annotate(f"p{k + 1}", p, xytext=(6, 6), textcoords="offset points", fontweight="bold")
    for mu, lab, mk in (((0.5, 5.0), "μ0 = (0.5, 5): 3 equilibria", "o"),
                        ((18.0, 5.0), "μ0 = (18, 5): unique", "s")):
        ax.scatter(*mu, s=60, marker=mk, color="black", zorder=6, label=lab)
    ax.set_xlim(-28, 28)
    ax.set_ylim(-12, 14)
    ax.set_xlabel("μ0,1")
    ax.set_ylabel("μ0,2")
    ax.set_title("the region S(Σ0) of Theorem Flat (Σ0 = 15 I_2)")
    ax.legend(loc="lower left", framealpha=0.85)
    return plots.save(fig, out / FIG_BINARY_MAPS)


# ---------------------------------------------------------------------------------------------
# Report
# ---------------------------------------------------------------------------------------------
def _write_report(out: Path, sections: list[dict], opt: PaperOptions, seconds: float) -> Path:
    comps = [c for s in sections for c in s["comparisons"]]
    tally = {st: sum(c.status == st for c in comps) for st in (MATCHED, CLOSE, PARTLY, NOT_MATCHED)}
    cmd = "collective-choice paper" + (" --quick" if opt.quick else "") + (
        f" --seed {opt.seed}" if opt.seed else "") + f" --out {out}"
    lines = [
        "# The paper's simulation section (section 6), reproduced",
        "",
        f"Salhab, Malhamé, Le Ny, *A Dynamic Game Model of Collective Choice in Multi-Agent Systems* "
        f"(IEEE TAC 2018), on this project's discrete game ({'quick mode, ' if opt.quick else ''}"
        f"generated by `{cmd}` in {seconds:.0f} s).",
        "",
        "The paper leaves T and M (and q, r for several figures) unstated. The values used here were "
        "chosen by the systematic search of `experiments/tune_presets.py` and are recorded, with the "
        "reasons, in the presets of `equilibrium/presets.py` (quoted per section below). Where a game "
        "has several equilibria the figure shows the one closest to the split the paper reports.",
        "",
        f"**Summary**: {tally[MATCHED]} matched, {tally[CLOSE]} close, {tally[PARTLY]} partly, "
        f"{tally[NOT_MATCHED]} not matched (of {len(comps)} reported numbers and claims). "
        "*matched*: equal to the paper's printed precision, or the claim holds; *close*: within "
        "sampling error (finite samples) or 0.02; *partly*: part of the claim holds.",
        "",
        "| figure | quantity | paper | here | status |",
        "|---|---|---|---|---|",
    ]
    def cell(text: str) -> str:
        return text.replace("|", "\\|")

    lines += [f"| {c.figure} | {cell(c.quantity)} | {cell(c.paper)} | {cell(c.here)} | **{c.status}** |"
              for c in comps]
    for s in sections:
        lines += ["", f"## {s['title']}", "",
                  f"Preset `{s['preset'].name}`: {s['params']}.", "",
                  f"> {s['preset'].description}", ""]
        lines += [f"![{p.stem}]({p.name})" for p in s["figures"]]
        lines += ["", f"Equilibria: {s['equilibria']}.", ""]
        for c in s["comparisons"]:
            note = f" — {c.note}" if c.note else ""
            lines.append(f"- {c.quantity}: paper {c.paper}; here {c.here}: **{c.status}**{note}.")
    lines += ["", "## Not reproduced", ""]
    bad = [c for c in comps if c.status in (NOT_MATCHED, PARTLY)]
    lines += [f"- {c.figure}, {c.quantity}: paper {c.paper}, here {c.here} ({c.status}). {c.note}"
              for c in bad] or ["- nothing"]
    path = out / REPORT
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    (out / COMPARISONS).write_text(json.dumps([asdict(c) for c in comps], indent=2, ensure_ascii=False),
                                   encoding="utf-8")
    return path


def run(out: str | Path = "results/paper", *, quick: bool = False, seed: int = 0,
        options: PaperOptions | None = None,
        progress: Callable[[str], None] | None = print) -> PaperResult:
    """Compute every experiment, write the figures, ``report.md`` and ``comparisons.json``."""
    opt = options if options is not None else PaperOptions.make(quick=quick, seed=seed)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda _msg: None)
    t0 = time.perf_counter()
    X0 = preset("paper_three_targets").population().sample(opt.n_three, np.random.default_rng(opt.seed))
    steps = [("Fig 1 (known initial states, exact lattice search)", lambda: _three_known(out, opt, X0)),
             ("Fig 2 (distribution only)", lambda: _three_distribution(out, opt, X0)),
             ("Fig 3 (effect of q)", lambda: _effect_of_q(out, opt, X0)),
             ("Fig 4 (effect of r)", lambda: _effect_of_r(out, opt, X0)),
             ("Figs 9–11 (binary Gaussian case)", lambda: _binary(out, opt))]
    sections = []
    for i, (label, fn) in enumerate(steps, 1):
        t = time.perf_counter()
        sections.append(fn())
        say(f"[{i}/{len(steps)}] {label}: {time.perf_counter() - t:.1f} s")
    seconds = time.perf_counter() - t0
    report = _write_report(out, sections, opt, seconds)
    comps = [c for s in sections for c in s["comparisons"]]
    figures = [p for s in sections for p in s["figures"]]
    return PaperResult(out=out, figures=figures, comparisons=comps, report=report, seconds=seconds,
                       sections=sections)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``collective-choice paper``."""
    parser.add_argument("--out", metavar="DIR", default="results/paper",
                        help="output folder (default results/paper)")
    parser.add_argument("--quick", action="store_true",
                        help="small populations, no extra seeds or scans (about 15 s)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the initial-state draws (default 0)")


def main(args: argparse.Namespace) -> int:
    """``collective-choice paper``: run, print the comparison table, exit 0."""
    if args.seed < 0:
        from experiments.config import ConfigError

        raise ConfigError(f"--seed must be a non-negative integer, got {args.seed}")
    res = run(args.out, quick=args.quick, seed=args.seed)
    width = max(len(c.quantity) for c in res.comparisons)
    print(f"{'figure':<10} {'quantity':<{width}}  status")
    for c in res.comparisons:
        print(f"{c.figure:<10} {c.quantity:<{width}}  {c.status}: paper {c.paper}; here {c.here}")
    print(f"wrote {len(res.figures)} figures and {res.report} in {res.seconds:.0f} s")
    return 0
