"""Benchmark of the uniform equilibrium solver (issue 2), ratios measured in one run.

Prints:

* F_s evaluations per second (one split per call, and a batch of splits per call) for l = 2
  (paper_binary) and l = 3 (paper_three_targets), n = 2, and the ratio against one Riccati solve
  (``riccati_gains``, the same K steps) — an F_s evaluation after the precomputation should cost
  far less than a Riccati solve;
* the time to all Gaussian fixed points of paper_three_targets (l = 3, n = 2, steps = 100), from a
  fresh Game (Riccati, basins and the search) and with the Game's precomputation cached;
* the time of the finite-N search at N = 600, l = 3 (an Empirical sample of paper_three_targets),
  against a bare numpy baseline: one argmin over the (N, l) scores, times the number of lattice
  points (what a plain exhaustive search would cost);
* the exhaustive finite-N search of the nonuniform game (issue 16), scalar binary set-up with two
  types of quadric basins (30% M = (0.5, 20), 70% M = (20, 8), q = 4, K = 50): time against N, the
  number of candidate assignments (O(N⁴): Π over types of G(G+1)/2 + 1 interval runs) and, as the
  peer measured in the same run, the multi-start best-response search on the same population
  (which is not exhaustive), with the equilibria each finds;
* the half-space count enumeration of the nonuniform game (two half-space types, N = 60, n = 2,
  paper_binary dynamics), unchanged by issue 16.

``--untouched`` prints only result digests (SHA-1 of the mean paths and splits) and times of the
half-space count enumeration (N = 200) and of the uniform solver (paper_binary,
paper_three_targets; Gaussian and N = 600 Empirical), to compare two checkouts in one session::

    PYTHONPATH=/work/main python benchmarks/bench_equilibrium.py --untouched
    PYTHONPATH=. python benchmarks/bench_equilibrium.py --untouched

Times are the best of ``--repeats`` runs. Usage::

    python benchmarks/bench_equilibrium.py [--steps 100] [--repeats 5] [--N 600] [--quadric-N 20 50 100 150]
"""

from __future__ import annotations

import argparse
import hashlib
import time
from math import comb

import numpy as np

from equilibrium import AgentType, Empirical, NonuniformGame
from equilibrium.presets import preset
from equilibrium.riccati import riccati_gains


def best_time(fn, repeats: int, inner: int = 1) -> float:
    """Best over ``repeats`` of the mean time of ``inner`` consecutive calls."""
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(inner):
            fn()
        out.append((time.perf_counter() - t) / inner)
    return min(out)


def bench_F_s(name: str, steps: int, repeats: int) -> None:
    p = preset(name)
    game, pop = p.game(steps=steps), p.population()
    basins = game.basins  # precomputation: both Riccati recursions and the basin coefficients
    pop.basin_probabilities(basins, np.full(game.l, 1.0 / game.l))  # per-basin polytope set-up
    rng = np.random.default_rng(0)
    lams = rng.dirichlet(np.ones(game.l), size=1000)
    it = iter(np.tile(lams, (100, 1)))
    t_one = best_time(lambda: pop.basin_probabilities(basins, next(it)), repeats, inner=200)
    t_batch = best_time(lambda: pop.basin_probabilities(basins, lams), repeats) / len(lams)
    t_ric = best_time(lambda: riccati_gains(game.Ad, game.Bd, game.q * game.dt, game.r * game.dt, game.M,
                                            game.steps), repeats, inner=5)
    print(f"F_s {name:<20} l = {game.l}, n = {game.n}, K = {game.steps}: "
          f"{1 / t_one:>9.0f} evals/s single ({t_one * 1e6:7.1f} us), "
          f"{1 / t_batch:>9.0f} evals/s batched ({t_batch * 1e6:6.2f} us); "
          f"one Riccati solve {t_ric * 1e6:7.1f} us = {t_ric / t_one:6.1f}x single, {t_ric / t_batch:7.1f}x batched")


def bench_gaussian_fixed_points(steps: int, repeats: int) -> None:
    p = preset("paper_three_targets")
    pop = p.population()
    t_fresh = best_time(lambda: p.game(steps=steps).fixed_points(pop), repeats)
    game = p.game(steps=steps)
    eqs = game.fixed_points(pop)
    t_warm = best_time(lambda: game.fixed_points(pop), repeats)
    t_ric = best_time(lambda: riccati_gains(game.Ad, game.Bd, game.q * game.dt, game.r * game.dt, game.M,
                                            game.steps), repeats, inner=5)
    print(f"all Gaussian fixed points, paper_three_targets (l = 3, n = 2, K = {game.steps}): "
          f"{t_fresh:.3f} s from a fresh Game, {t_warm:.3f} s with its precomputation cached "
          f"(= {t_warm / t_ric:.0f} Riccati solves); {eqs.n_evaluations} F_s evaluations; "
          f"found {len(eqs)}: {[np.round(e.split, 4).tolist() for e in eqs]}")


def bench_finite_N(N: int, steps: int, repeats: int) -> None:
    p = preset("paper_three_targets")
    game = p.game(steps=steps)
    X0 = p.population().sample(N, np.random.default_rng(0))
    pop = Empirical(X0)
    basins = game.basins
    t_search = best_time(lambda: game.fixed_points(pop, allow_empty=True), repeats)
    eqs = game.fixed_points(pop, allow_empty=True)
    Z = X0 @ basins.w.T
    c = basins.offsets(pop.mean, np.full(game.l, 1.0 / game.l))
    t_argmin = best_time(lambda: np.argmin(Z + c, axis=1), repeats, inner=2000)
    points = comb(N + game.l - 1, game.l - 1)
    baseline = t_argmin * points
    print(f"finite-N lattice search, N = {N}, l = {game.l} ({points} lattice points): {t_search:.3f} s; "
          f"bare numpy baseline (one argmin over ({N}, {game.l}) scores = {t_argmin * 1e6:.1f} us, x points) "
          f"{baseline:.3f} s; speed-up {baseline / t_search:.1f}x; found {len(eqs)}: "
          f"{[e.counts.tolist() for e in eqs]}")


def bench_quadric_exhaustive(sizes, repeats: int) -> None:
    types = [AgentType(A=[[0.0]], B=[[1.0]], M=[0.5, 20.0], weight=0.3),
             AgentType(A=[[0.0]], B=[[1.0]], M=[20.0, 8.0], weight=0.7)]
    game = NonuniformGame(types, [[-1.0], [1.0]], q=4.0, r=1.0, T=1.0, steps=50)
    for N in sizes:
        rng = np.random.default_rng(0)
        pop = Empirical(rng.normal(0.1, 0.5, (N, 1)))
        a = (np.arange(N) >= round(0.3 * N)).astype(int)
        reps = repeats if N <= 50 else 1
        t_exh = best_time(lambda pop=pop, a=a: game.fixed_points(pop, agent_types=a, allow_empty=True,
                                                                  max_lattice=10**9), reps)
        eqs = game.fixed_points(pop, agent_types=a, allow_empty=True, max_lattice=10**9)
        t_ms = best_time(lambda pop=pop, a=a: game.fixed_points(pop, agent_types=a, allow_empty=True,
                                                                 exhaustive=False), reps)
        ms = game.fixed_points(pop, agent_types=a, allow_empty=True, exhaustive=False)
        cand = eqs.method.split("(")[1].split(" ")[0]
        print(f"exhaustive quadric search, N = {N:>4} (l = 2, two types {np.bincount(a).tolist()}, K = 50): "
              f"{t_exh:8.3f} s, {cand} candidates, {len(eqs)} equilibria (complete = {eqs.complete}); "
              f"multi-start best response {t_ms:.3f} s, {len(ms)} equilibria (complete = {ms.complete}); "
              f"ratio {t_exh / t_ms:.1f}x")


def _halfspace_instance(N: int):
    """Two half-space types (one terminal weight each), n = 2, K = 30, and N agents drawn with seed 3."""
    eye = np.eye(2)
    types = [AgentType(A=eye, B=eye, M=50.0, weight=0.3), AgentType(A=[[1.0, 0.1], [0.0, 1.0]], B=eye, M=50.0)]
    game = NonuniformGame(types, [[-20.0, 0.0], [20.0, 0.0]], q=1.0, r=1.0, T=1.0, steps=30)
    rng = np.random.default_rng(3)
    X0 = rng.multivariate_normal([0.5, 5.0], 15.0 * eye, N)
    return game, X0, rng.integers(0, 2, N)


def bench_halfspace_enumeration(repeats: int) -> None:
    game, X0, a = _halfspace_instance(60)
    t = best_time(lambda: game.fixed_points(Empirical(X0), agent_types=a), repeats)
    eqs = game.fixed_points(Empirical(X0), agent_types=a)
    print(f"half-space count enumeration (N = 60, n = 2, K = 30): {t:.3f} s; {eqs.method}; counts by type "
          f"{[e.counts_by_type.tolist() for e in eqs]}; mean paths (x_K) "
          f"{[np.round(e.mean_path[-1], 10).tolist() for e in eqs]}")


def _digest(eqs) -> str:
    h = hashlib.sha1()
    for e in eqs:
        h.update(np.ascontiguousarray(e.mean_path).tobytes())
        h.update(np.ascontiguousarray(e.split).tobytes())
    return h.hexdigest()[:12]


def bench_untouched(repeats: int) -> None:
    game, X0, a = _halfspace_instance(200)
    runs = [("half-space count enumeration, N = 200", lambda: game.fixed_points(Empirical(X0), agent_types=a))]
    for name in ("paper_binary", "paper_three_targets"):
        p = preset(name)
        g, pop = p.game(), p.population()
        XE = Empirical(pop.sample(600, np.random.default_rng(0)))
        runs.append((f"uniform Gaussian {name}", lambda g=g, pop=pop: g.fixed_points(pop)))
        runs.append((f"uniform Empirical N = 600 {name}", lambda g=g, XE=XE: g.fixed_points(XE, allow_empty=True)))
    for label, fn in runs:
        eqs = fn()
        print(f"{label:<45} {best_time(fn, repeats) * 1e3:9.2f} ms  {len(eqs)} equilibria  digest {_digest(eqs)}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--N", type=int, default=600)
    ap.add_argument("--quadric-N", type=int, nargs="*", default=[20, 50, 100, 150])
    ap.add_argument("--only-nonuniform", action="store_true", help="skip the uniform solver's benchmarks")
    ap.add_argument("--untouched", action="store_true", help="only the digests and times of the unchanged solvers")
    args = ap.parse_args(argv)
    if args.untouched:
        bench_untouched(args.repeats)
        return
    bench_halfspace_enumeration(args.repeats)
    bench_quadric_exhaustive(args.quadric_N, args.repeats)
    if args.only_nonuniform:
        return
    bench_F_s("paper_binary", args.steps, args.repeats)
    bench_F_s("paper_three_targets", args.steps, args.repeats)
    bench_gaussian_fixed_points(args.steps, args.repeats)
    bench_finite_N(args.N, args.steps, args.repeats)


if __name__ == "__main__":
    main()
