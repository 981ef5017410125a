"""Benchmark of the exact ε-Nash oracle (``equilibrium.best_responses``) against a bare rollout.

For N ∈ {10³, 10⁴, 10⁵} agents and 100 steps, prints in one run:

* the time of one bare rollout of the population under the equilibrium laws (``Equilibrium.rollout``),
* the time of the full oracle (every agent's equilibrium cost, exact best-response cost, target, ε),
* their ratio, and the oracle's peak traced memory (``tracemalloc``; numpy reports its buffers).

Times are the best of ``--repeats`` runs. Usage::

    python benchmarks/bench_oracle.py [--preset paper_binary] [--steps 100] [--repeats 3]
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np

from equilibrium import best_responses
from equilibrium.presets import preset


def best_time(fn, repeats: int) -> float:
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return min(out)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="paper_binary")
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1_000, 10_000, 100_000])
    args = ap.parse_args(argv)

    p = preset(args.preset)
    game, pop = p.game(steps=args.steps), p.population()
    eq = game.fixed_points(pop)[0]
    best_responses(game, eq, pop.sample(10, np.random.default_rng(0)))  # warm the gain caches
    print(f"preset {args.preset}: n = {game.n}, m = {game.m}, l = {game.l}, K = {game.steps}; "
          f"equilibrium split {np.round(eq.split, 4)}")
    print(f"{'N':>8} {'rollout [s]':>12} {'oracle [s]':>11} {'ratio':>7} {'peak MB':>8} {'mean eps':>10} "
          f"{'max eps':>10}")
    for N in args.sizes:
        X0 = pop.sample(N, np.random.default_rng(N))
        t_roll = best_time(lambda X0=X0: eq.rollout(X0), args.repeats)
        t_orc = best_time(lambda X0=X0: best_responses(game, eq, X0), args.repeats)
        tracemalloc.start()
        res = best_responses(game, eq, X0)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        print(f"{N:>8} {t_roll:>12.4f} {t_orc:>11.4f} {t_orc / t_roll:>7.2f} {peak / 2**20:>8.1f} "
              f"{res.mean_eps:>10.3g} {res.max_eps:>10.3g}")


if __name__ == "__main__":
    main()
