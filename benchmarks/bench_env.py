"""Throughput of ``collective_choice_v0``, measured against peers in the same run.

1. Parallel API: agent-steps per second of ``collective_choice_v0.parallel_env`` against PettingZoo MPE2
   ``simple_spread_v3`` (``continuous_actions=True``) at equal N ∈ {3, 10, 30, 100}: both step the same
   number of times with uniform random actions in their action spaces, drawn by one numpy call per step
   and packed into the actions dict (drawing and packing are timed for both). Aim: ≥ 1000× at N = 100.
2. Vectorized core: ``CollectiveChoiceCore.step`` (with its input validation) against the bare numpy update
   ``X = X @ Ad.T + U @ Bd.T`` plus the same reward computation, over one episode (K = 100 steps up to
   N = 10⁴, K = 2·10⁶/N beyond, at least 5) at N ∈ {10³, 10⁵, 10⁶}. Aim: within 2× of bare numpy.
3. Peak memory of one core episode at N = 10⁶ (tracemalloc: numpy reports its allocations to it).

Every timing is the best of ``--repeats`` runs, the two contenders interleaved so that a busy machine
affects both alike. Ratios are printed; nothing here is asserted.

    python benchmarks/bench_env.py            # default run, < 3 minutes on 2 cores
    python benchmarks/bench_env.py --quick    # smaller sizes, a few seconds
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np

from envs import collective_choice_v0
from envs.collective_choice import CollectiveChoiceCore
from equilibrium.presets import DEFAULT_PRESET, preset


# ---------------------------------------------------------------------- Parallel API vs MPE2
def _run_parallel(env, steps: int, seed: int) -> float:
    """Seconds for ``steps`` steps with random actions (reset excluded)."""
    env.reset(seed=seed)
    agents = list(env.agents)
    sp = env.action_space(agents[0])
    low, high = sp.low.astype(np.float64), sp.high.astype(np.float64)
    shape = (len(agents), sp.shape[0])
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    for _ in range(steps):
        U = rng.uniform(low, high, shape).astype(np.float32)
        env.step(dict(zip(agents, U, strict=True)))
    return time.perf_counter() - t0


def bench_parallel(ns, steps_for, repeats: int) -> list[dict]:
    try:
        from mpe2 import simple_spread_v3
    except ImportError as exc:  # mpe2 >= 1.2 renamed it simple_spread_v4 (a changed environment)
        raise SystemExit("benchmarks/bench_env.py measures against mpe2's simple_spread_v3, which mpe2 >= 1.2 "
                         "renamed: pip install 'mpe2>=0.0.1,<1.2' (the bench extra pins it)") from exc

    p = preset(DEFAULT_PRESET)
    rows = []
    for N in ns:
        S = steps_for(N)
        ours = collective_choice_v0.parallel_env(n_agents=N, game=p.game(steps=S), population=p.population())
        mpe = simple_spread_v3.parallel_env(N=N, continuous_actions=True, max_cycles=S)
        t_ours, t_mpe = [], []
        for r in range(repeats):
            t_ours.append(_run_parallel(ours, S, seed=r))
            t_mpe.append(_run_parallel(mpe, S, seed=r))
        ours.close()
        mpe.close()
        a_ours, a_mpe = N * S / min(t_ours), N * S / min(t_mpe)
        rows.append(dict(N=N, steps=S, ours=a_ours, mpe=a_mpe, ratio=a_ours / a_mpe))
    return rows


# ---------------------------------------------------------------------- core vs bare numpy
def _bare_episode(game, X0: np.ndarray, U: np.ndarray) -> np.ndarray:
    """The bare numpy reference: dynamics plus the same rewards, no validation, no bookkeeping."""
    Ad, Bd, targets = game.Ad, game.Bd, game.targets
    hq, hr = 0.5 * game.q * game.dt, 0.5 * game.r * game.dt
    X = X0
    total = np.zeros(X0.shape[0])
    for _ in range(game.steps):
        dev = X - X.mean(axis=0)
        total -= hq * np.einsum("ij,ij->i", dev, dev) + hr * np.einsum("ij,ij->i", U, U)
        X = X @ Ad.T + U @ Bd.T
    d2 = np.stack([np.einsum("ij,ij->i", X - p, X - p) for p in targets], axis=1)
    total -= 0.5 * game.M * d2.min(axis=1)
    return total


def _core_episode(core: CollectiveChoiceCore, X0: np.ndarray, U: np.ndarray) -> np.ndarray:
    core.reset(X0)
    total = np.zeros(X0.shape[0])
    while not core.done:
        total += core.step(U).rewards
    return total


def core_steps(N: int) -> int:
    """Episode length K used at N: 100 steps up to N = 10⁴, fewer beyond (the per-step cost is what is compared)."""
    return int(min(100, max(5, 2_000_000 // N)))


def bench_core(ns, repeats: int) -> list[dict]:
    rows = []
    for N in ns:
        steps = core_steps(N)
        game = preset(DEFAULT_PRESET).game(steps=steps)
        rng = np.random.default_rng(0)
        X0 = preset(DEFAULT_PRESET).population().sample(N, rng)
        U = rng.normal(scale=10.0, size=(N, game.m))
        core = CollectiveChoiceCore(game, N)
        ref = _bare_episode(game, X0, U)
        got = _core_episode(core, X0, U)
        err = float(np.max(np.abs(got - ref)) / np.max(np.abs(ref)))
        reps = max(repeats, int(5e6 // (N * steps)))  # short episodes are repeated more often
        t_core, t_bare = [], []
        for _ in range(reps):
            t0 = time.perf_counter()
            _core_episode(core, X0, U)
            t_core.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            _bare_episode(game, X0, U)
            t_bare.append(time.perf_counter() - t0)
        a_core, a_bare = N * steps / min(t_core), N * steps / min(t_bare)
        rows.append(dict(N=N, steps=steps, core=a_core, bare=a_bare, ratio=min(t_core) / min(t_bare), err=err))
    return rows


def peak_memory(N: int) -> tuple[float, float]:
    """(peak MB during one core episode, input arrays MB) at N agents."""
    game = preset(DEFAULT_PRESET).game(steps=core_steps(N))
    rng = np.random.default_rng(0)
    X0 = rng.normal(size=(N, game.n))
    U = rng.normal(size=(N, game.m))
    core = CollectiveChoiceCore(game, N)
    tracemalloc.start()
    _core_episode(core, X0, U)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 2**20, (X0.nbytes + U.nbytes) / 2**20


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes (a few seconds)")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    if args.quick:
        ns_par, ns_core, mem_n = [3, 10, 30], [1_000, 100_000], 100_000

        def steps_for(N):
            return {3: 100, 10: 50, 30: 10}[N]
    else:
        ns_par, ns_core, mem_n = [3, 10, 30, 100], [1_000, 100_000, 1_000_000], 1_000_000

        def steps_for(N):
            return {3: 400, 10: 200, 30: 60, 100: 40}[N]

    t0 = time.perf_counter()
    print("Parallel API: collective_choice_v0 vs MPE2 simple_spread_v3 (continuous actions), random actions")
    print(f"{'N':>5} {'steps':>6} {'ours agent-steps/s':>20} {'MPE2 agent-steps/s':>20} {'ratio':>10}")
    for r in bench_parallel(ns_par, steps_for, args.repeats):
        print(f"{r['N']:>5} {r['steps']:>6} {r['ours']:>20.3e} {r['mpe']:>20.3e} {r['ratio']:>9.0f}x")
    print()
    print("Vectorized core (CollectiveChoiceCore.step) vs bare numpy update + rewards, one episode of K steps")
    print(f"{'N':>9} {'K':>4} {'core agent-steps/s':>20} {'bare agent-steps/s':>20} {'time ratio core/bare':>22} "
          f"{'rel. diff':>10}")
    for r in bench_core(ns_core, args.repeats):
        print(f"{r['N']:>9} {r['steps']:>4} {r['core']:>20.3e} {r['bare']:>20.3e} {r['ratio']:>22.2f} "
              f"{r['err']:>10.1e}")
    print()
    peak, inputs = peak_memory(mem_n)
    print(f"Peak memory of one core episode at N = {mem_n:.0e}: {peak:.0f} MB traced "
          f"(inputs X0 and U themselves: {inputs:.0f} MB, allocated before tracing)")
    print(f"total benchmark time {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
