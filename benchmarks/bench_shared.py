"""Parameter-sharing throughput: the native SB3 adapter against the SuperSuit route, same run.

Agent-steps per second (one agent-step = one sub-env step of the SB3 VecEnv; an N-agent env step counts N)
of the two routes of :func:`agents.shared.make_shared_vec_env` at N ∈ {10, 100, 1000}, E copies each:

* native: :class:`agents.vector.SharedSB3VecEnv` (the E copies of ``collective_choice_v0`` stepped as one
  (E N, ·) array through the vectorized core, no per-agent dicts), under :class:`agents.vector.ArrayVecMonitor`;
* SuperSuit: ``pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1`` over the task's ParallelEnv (the
  standard PettingZoo → stable-baselines3 recipe, ``vectorization="supersuit"``), under the same
  ``ArrayVecMonitor``.

Both play the same episodes (tested: tests/agents/test_vector.py) with the task's action scaling and reward
shaping (``SharedTask`` defaults: actions ±50, "no_social" potential shaping), no VecNormalize, the same
uniform random actions in [−1, 1]. Each measurement is a window of whole episodes (K = 100 steps, resets
included) lasting at least ``--window`` seconds, so both contenders are timed over windows of about the same
length; the two alternate, after one untimed warm-up episode each, and the best of ``--repeats`` windows is
reported. Aim: ≥ 20× at N = 100. Nothing is asserted. About 25 s with the defaults.

Measured on the project's 2-core machine while other jobs ran (six runs, load average 1.5–3.6; the rates move
with the load, the ratios hardly): native / SuperSuit = 7.8–8.7× at N = 10, 22.0–23.3× at N = 100 (2.2–3.4e6 vs
0.95–1.5e5 agent-steps/s), 36–39× at N = 1000 (4.3–6.7e6 vs 1.2–1.7e5).

    python benchmarks/bench_shared.py [--copies 2] [--repeats 5] [--window 0.5] [--sizes 10 100 1000]

(from a source checkout, ``PYTHONPATH=. python benchmarks/bench_shared.py`` measures the checkout rather than an
installed copy).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from agents.shared import SharedTask, make_shared_vec_env


def rate(venv, K: int, window: float, seed: int = 0) -> float:
    """Agent-steps/s over whole episodes (the first reset included) lasting at least ``window`` seconds."""
    rng = np.random.default_rng(seed)
    acts = rng.uniform(-1, 1, size=(K, venv.num_envs, venv.action_space.shape[0])).astype(np.float32)
    venv.seed(seed)
    episodes = 0
    t0 = time.perf_counter()
    venv.reset()
    while True:
        for k in range(K):
            venv.step(acts[k])
        episodes += 1
        elapsed = time.perf_counter() - t0
        if elapsed >= window:
            return episodes * K * venv.num_envs / elapsed


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--copies", type=int, default=2, help="E, copies of the N-agent env")
    ap.add_argument("--repeats", type=int, default=5, help="timed windows per contender (best reported)")
    ap.add_argument("--window", type=float, default=0.5, help="minimum seconds per timed window")
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000])
    args = ap.parse_args(argv)
    print(f"Parameter sharing, agent-steps/s, E = {args.copies} copies, K = 100, best of {args.repeats} windows "
          f"of >= {args.window} s (aim: native >= 20x SuperSuit at N = 100)")
    print("| N | native (agents.vector) | SuperSuit | native / SuperSuit |")
    print("|---:|---:|---:|---:|")
    for N in args.sizes:
        task = SharedTask(n_agents=N)
        K = task.game().steps
        native = make_shared_vec_env(task, args.copies, normalize=False)
        ss = make_shared_vec_env(task, args.copies, normalize=False, vectorization="supersuit")
        for venv in (native, ss):  # warm-up: one untimed episode each
            rate(venv, K, 0.0)
        best_n = best_s = 0.0
        for _ in range(args.repeats):  # alternate the contenders so that the machine's load affects both
            best_n = max(best_n, rate(native, K, args.window))
            best_s = max(best_s, rate(ss, K, args.window))
        print(f"| {N} | {best_n:,.0f} | {best_s:,.0f} | {best_n / best_s:.1f} |", flush=True)


if __name__ == "__main__":
    main()
