"""Parameter-sharing throughput: the native SB3 adapter against the SuperSuit route, same run.

Agent-steps per second (one agent-step = one sub-env step of the SB3 VecEnv; an N-agent env step counts N)
of :class:`agents.vector.SharedSB3VecEnv` (E copies of ``collective_choice_v0`` stepped through its array
API, no per-agent dicts) against SuperSuit's ``pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1``
(the standard PettingZoo → stable-baselines3 recipe, :func:`agents.shared.make_shared_vec_env` with
``vectorization="supersuit"``) at N ∈ {10, 100, 1000}, E copies each, the same uniform random actions in
[−1, 1] and the task's action scaling and reward shaping (``SharedTask`` defaults: "no_social" shaping).
Whole episodes (K = 100) and their resets are timed; the two contenders alternate, best of ``--repeats``.
Aim: ≥ 20× at N = 100. Nothing is asserted.

    python benchmarks/bench_shared.py [--copies 2] [--repeats 2] [--episodes 1]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from agents.shared import SharedTask, make_shared_vec_env


def rate(venv, episodes: int, K: int, seed: int = 0) -> float:
    """Agent-steps/s over ``episodes`` whole episodes (resets included)."""
    rng = np.random.default_rng(seed)
    acts = rng.uniform(-1, 1, size=(K, venv.num_envs, venv.action_space.shape[0])).astype(np.float32)
    venv.seed(seed)
    t0 = time.perf_counter()
    venv.reset()
    for _ in range(episodes):
        for k in range(K):
            venv.step(acts[k])
    return episodes * K * venv.num_envs / (time.perf_counter() - t0)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--copies", type=int, default=2, help="E, copies of the N-agent env")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--episodes", type=int, default=1)
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000])
    args = ap.parse_args(argv)
    print(f"Parameter sharing, agent-steps/s, E = {args.copies} copies, K = 100, best of {args.repeats} "
          "(aim: native >= 20x SuperSuit at N = 100)")
    print("| N | native (agents.vector) | SuperSuit | native / SuperSuit |")
    print("|---:|---:|---:|---:|")
    for N in args.sizes:
        task = SharedTask(n_agents=N)
        K = task.game().steps
        native = make_shared_vec_env(task, args.copies, normalize=False)
        ss = make_shared_vec_env(task, args.copies, normalize=False, vectorization="supersuit")
        best_n = best_s = 0.0
        for _ in range(args.repeats):  # alternate the contenders so that the machine's load affects both
            best_n = max(best_n, rate(native, args.episodes, K))
            best_s = max(best_s, rate(ss, args.episodes, K))
        print(f"| {N} | {best_n:,.0f} | {best_s:,.0f} | {best_n / best_s:.1f} |")


if __name__ == "__main__":
    main()
