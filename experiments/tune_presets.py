"""How the paper presets were chosen: a systematic search over the values section 6 leaves unstated.

The paper (Salhab, Malhamé, Le Ny 2018, section ``section: simulation``) gives A, B, the targets and
the initial distribution of each experiment but not T, M (nor q, r for Figs 1–2 and 9–11, nor r for
Fig 3). Every search below runs on the discrete game of this project (``steps`` = 100) and compares
with the numbers the paper reports; ``equilibrium/presets.py`` records the outcome.

* ``binary`` (Figs 9–11): grid over (q, M, T) with r = 1. For A = B = I_2, p = (∓20, 0),
  Σ_0 = 15 I_2, F_s(α)_1 = Φ(z_0 + kα) with k = s/σ (binary module); the paper's S(Σ_0) = {|x_1| <
  15} pins one combination, and the three fixed points at μ_0 = (0.5, 5) follow.
* ``fig12`` (Figs 1–2): for given q (r = 1), solve F_s(λ*) = λ* for (T, M) with λ* the paper's
  Broyden fixed point (0.9162, 0.0258, 0.058) (two equations, two unknowns, least squares), then
  run the exact lattice search on N = 600 draws and compare with λ = (564, 11, 25).
* ``fig3`` (Fig 3): for each T, M/r is fixed by the q = 0 split (0, 0.25, 0.75) (with q = 0 the
  split map is constant and depends on M/r only), r by the q = 4 split (0, 0.16, 0.84); the q = 6
  equilibria then follow.
* ``fig4`` (Fig 4, q = 14, r ∈ {3, 30, 60}): grid over (T, M) scored by the paper's qualitative
  claims (consensus at p_3 for r = 3, some agents to p_1 for r = 30, a group at p_2 for r = 60).

Run ``python -m experiments.tune_presets [binary|fig12|fig3|fig4 ...]`` (all parts by default; a
few minutes on two cores).
"""

from __future__ import annotations

import argparse
import itertools
from collections.abc import Sequence

import numpy as np
from scipy import optimize

from equilibrium import Empirical, binary_analysis
from equilibrium.presets import preset

PAPER_FIG2 = np.array([0.9162, 0.0258, 0.058])
PAPER_FIG1 = np.array([564, 11, 25])
PAPER_FIG3 = {0.0: np.array([0.0, 0.25, 0.75]), 4.0: np.array([0.0, 0.16, 0.84]),
              6.0: np.array([0.0, 0.0, 1.0])}
PAPER_FIG4_R = (3.0, 30.0, 60.0)
_BINARY_TS = tuple(float(t) for t in np.round(np.arange(0.5, 2.51, 0.05), 2))
_FIG4_TS = tuple(float(t) for t in np.round(np.arange(1.20, 1.301, 0.01), 2))
_FIG4_MS = tuple(float(m) for m in np.geomspace(1e3, 1e6, 7))


def _fmt(x) -> str:
    return "(" + ", ".join(f"{v:.4f}" for v in np.asarray(x, dtype=float)) + ")"


def _binary_fixed_points(analysis, mu0, grid: int = 20001) -> list[float]:
    """λ_1 of every fixed point of the closed form F_s(α)_1 (sign changes on a fine grid)."""
    a = np.linspace(0.0, 1.0, grid)
    f = analysis.fs1(a, mu0) - a
    idx = np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) <= 0)
    return [float(a[i]) for i in idx]


def binary_search(qs=(0.25, 0.5, 1.0, 1.5, 1.75, 2.0, 3.0, 5.0), Ms=(5.0, 20.0, 50.0, 200.0),
                  Ts=_BINARY_TS, r: float = 1.0,
                  half_width: float = 15.0, tol: float = 0.1) -> list[dict]:
    """(q, M, T) with S(Σ_0) = {|x_1| < half_width ± tol}, sorted by k = s/σ (smallest first).

    The smallest k gives the stable splits closest to the paper's λ_1 = (0.89, 0.11).
    """
    p = preset("paper_binary")
    pop = p.population()
    rows = []
    for q, M, T in itertools.product(qs, Ms, Ts):
        ba = binary_analysis(p.game(q=q, r=r, M=M, T=T), pop)
        if ba.a is None:
            continue
        hx = ba.b / ba.normal[0]
        if abs(hx - half_width) > tol:
            continue
        rows.append(dict(q=q, r=r, M=M, T=float(T), S=(ba.a / ba.normal[0], hx),
                         k=ba.slope / np.sqrt(ba.sigma2),
                         inside=_binary_fixed_points(ba, (0.5, 5.0)),
                         outside=_binary_fixed_points(ba, (18.0, 5.0))))
    rows.sort(key=lambda d: d["k"])
    return rows


def fit_fig2(q: float, r: float = 1.0, start=(1.31, 1000.0)) -> dict:
    """(T, M) such that the paper's Fig 2 split is an exact fixed point of F_s, for given q and r."""
    p = preset("paper_three_targets")
    pop = p.population()
    lam = PAPER_FIG2 / PAPER_FIG2.sum()

    def residual(theta):
        T, M = np.exp(theta)
        g = p.game(q=q, r=r, M=M, T=T)
        return (pop.basin_probabilities(g.basins, lam) - lam)[:2]

    sol = optimize.least_squares(residual, np.log(start), xtol=1e-14, ftol=1e-14)
    T, M = np.exp(sol.x)
    return dict(q=q, r=r, T=float(T), M=float(M), residual=float(np.max(np.abs(sol.fun))))


def fig12_check(fit: dict, seeds=(0, 1, 2), n_agents: int = 600) -> list[str]:
    """Gaussian and finite-population (exact lattice search) fixed points for a Fig 2 fit."""
    p = preset("paper_three_targets")
    pop = p.population()
    g = p.game(q=fit["q"], r=fit["r"], M=fit["M"], T=fit["T"])
    lines = ["  Gaussian: " + ", ".join(_fmt(e.split) for e in g.fixed_points(pop))]
    for s in seeds:
        X0 = pop.sample(n_agents, np.random.default_rng(s))
        eqs = g.fixed_points(Empirical(X0), allow_empty=True)
        counts = [e.counts.tolist() for e in eqs]
        lines.append(f"  N = {n_agents}, seed {s}: {len(counts)} fixed point(s) {counts}")
    return lines


def _closest_eq(eqs, target):
    return min(eqs, key=lambda e: float(np.max(np.abs(e.split - target))))


def _closest(eqs, target) -> np.ndarray | None:
    return _closest_eq(eqs, target).split if eqs else None


def fig3_family(Ts=(0.6, 0.8, 0.9, 1.0, 1.1, 1.2)) -> list[dict]:
    """For each T: M/r from the q = 0 split, r from the q = 4 split, then the q = 6 equilibria."""
    p = preset("paper_three_targets")
    pop = p.population()
    uniform = np.full(3, 1 / 3)
    rows = []
    for T in Ts:
        def lam3_q0(log_m, T=T):
            g = p.game(q=0.0, r=1.0, M=float(np.exp(log_m)), T=T)
            return pop.basin_probabilities(g.basins, uniform)[2] - 0.75
        grid = np.log(np.logspace(-1, 4, 51))
        vals = np.array([lam3_q0(v) for v in grid])
        ch = np.flatnonzero(np.sign(vals[:-1]) * np.sign(vals[1:]) < 0)
        if ch.size == 0:
            rows.append(dict(T=T, note="no M/r gives 75% at p3 with q = 0"))
            continue
        m_over_r = float(np.exp(optimize.brentq(lam3_q0, grid[ch[0]], grid[ch[0] + 1], xtol=1e-10)))

        def lam2_q4(log_r, T=T, m=m_over_r):
            r = float(np.exp(log_r))
            eqs = p.game(q=4.0, r=r, M=m * r, T=T).fixed_points(pop, allow_empty=True)
            c = _closest(eqs, PAPER_FIG3[4.0])
            return (c[1] if c is not None else 0.0) - 0.16
        try:
            r = float(np.exp(optimize.brentq(lam2_q4, np.log(0.05), np.log(5.0), xtol=1e-4)))
        except ValueError:
            rows.append(dict(T=T, M_over_r=m_over_r, note="no r gives 16% at p2 with q = 4"))
            continue
        splits = {q: [e.split for e in p.game(q=q, r=r, M=m_over_r * r, T=T).fixed_points(pop)]
                  for q in PAPER_FIG3}
        # how close the agents get to their targets (q = 4, 600 draws): larger T, closer
        game = p.game(q=4.0, r=r, M=m_over_r * r, T=T)
        eq = _closest_eq(game.fixed_points(pop), PAPER_FIG3[4.0])
        X0 = pop.sample(600, np.random.default_rng(0))
        choice = eq.choice(X0)
        X, _ = eq.rollout(X0, choice=choice)
        miss = float(np.mean(np.linalg.norm(X[-1] - game.targets[choice], axis=1)))
        rows.append(dict(T=T, M_over_r=m_over_r, r=r, M=m_over_r * r, splits=splits, miss=miss))
    return rows


def fig4_loss(s3, s30, s60) -> float:
    """Distance from the paper's qualitative Fig 4 (0 = all claims met).

    r = 3: consensus at p_3; r = 30: some agents (≥ 5%) at p_1 and none at p_2; r = 60: a group at
    p_2 that was not there at r = 30, p_1 kept.
    """
    return float((1 - s3[2]) + 10 * max(0.0, 0.05 - s30[0]) + s30[1]
                 + max(0.0, s30[1] + 0.02 - s60[1]) + max(0.0, s30[0] - s60[0]))


def fig4_scan(Ts=_FIG4_TS, Ms=_FIG4_MS) -> list[dict]:
    """Grid over (T, M) for q = 14, r ∈ {3, 30, 60}, sorted by :func:`fig4_loss` (best first).

    With several equilibria per r the combination with the smallest loss is kept.
    """
    p = preset("paper_three_targets")
    pop = p.population()
    rows = []
    for T, M in itertools.product(Ts, Ms):
        eqs = [[e.split for e in p.game(q=14.0, r=r, M=M, T=T).fixed_points(pop, allow_empty=True)]
               for r in PAPER_FIG4_R]
        if not all(eqs):
            continue
        best = min(itertools.product(*eqs), key=lambda c: fig4_loss(*c))
        rows.append(dict(T=float(T), M=float(M), loss=fig4_loss(*best), splits=best))
    rows.sort(key=lambda d: d["loss"])
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.tune_presets", description=__doc__.split("\n")[0])
    ap.add_argument("parts", nargs="*", metavar="PART", help="binary, fig12, fig3, fig4 (default: all)")
    args = ap.parse_args(argv)
    parts = ("binary", "fig12", "fig3", "fig4")
    unknown = set(args.parts) - set(parts)
    if unknown:
        ap.error(f"unknown part(s) {sorted(unknown)}; choose from {', '.join(parts)}")
    args.parts = args.parts or list(parts)
    if "binary" in args.parts:
        rows = binary_search()
        print(f"binary: {len(rows)} (q, M, T) with S(Σ0) = |x1| < 15 ± 0.1 (r = 1); smallest k = s/σ first")
        for d in rows[:8]:
            print(f"  q={d['q']:<5} M={d['M']:<6} T={d['T']:<5} S=({d['S'][0]:.2f}, {d['S'][1]:.2f}) "
                  f"k={d['k']:.2f}  λ1 at μ0=(0.5,5): {[round(v, 4) for v in d['inside']]}  "
                  f"at (18,5): {[round(v, 4) for v in d['outside']]}")
        if rows:
            print(f"  every candidate has a stable left split λ1 ≥ {min(max(d['inside']) for d in rows):.4f} "
                  "(paper: 0.89) and a middle one ≥ 0.5 (paper: 0.4)")
    if "fig12" in args.parts:
        print("fig12: (T, M) making the paper's Fig 2 split an exact F_s fixed point (r = 1)")
        start = (1.33, 800.0)
        for q in (0.5, 1.0, 2.0):
            fit = fit_fig2(q, start=start)
            start = (fit["T"], fit["M"])
            print(f"  q={q}: T={fit['T']:.4f} M={fit['M']:.2f} residual={fit['residual']:.1e}")
            for line in fig12_check(fit):
                print("  " + line)
    if "fig3" in args.parts:
        print("fig3: M/r from q = 0 -> (0, 0.25, 0.75), r from q = 4 -> (0, 0.16, 0.84); q = 6 follows")
        for d in fig3_family():
            if "note" in d:
                print(f"  T={d['T']}: {d['note']}")
                continue
            s = "; ".join(f"q={q:g}: " + ", ".join(_fmt(x) for x in v) for q, v in d["splits"].items())
            print(f"  T={d['T']} r={d['r']:.4f} M={d['M']:.2f}  {s}; mean final distance to the "
                  f"target {d['miss']:.2f}")
    if "fig4" in args.parts:
        rows = fig4_scan()
        print("fig4: q = 14, best (T, M) by the qualitative loss (r = 3 | 30 | 60)")
        for d in rows[:8]:
            print(f"  T={d['T']:.2f} M={d['M']:.0f} loss={d['loss']:.3f}  "
                  + " | ".join(_fmt(s) for s in d["splits"]))
        p1 = [d for d in rows if d["splits"][1][0] >= 0.01]
        full = [d for d in rows if d["splits"][0][2] >= 0.98]
        if p1:
            print(f"  over the {len(rows)} games: with >= 1% at p1 for r = 30, p3 gets at most "
                  f"{max(d['splits'][0][2] for d in p1):.3f} for r = 3 and p2 at least "
                  f"{min(d['splits'][1][1] for d in p1):.3f} for r = 30")
        if full:
            print(f"  the {len(full)} games with >= 98% at p3 for r = 3 send at most "
                  f"{max(d['splits'][1][0] for d in full):.4f} to p1 for r = 30")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
