"""Throughput of the single-deviator env, with and without the ε oracle, and of target options.

Measured in the same run against a peer, Gymnasium's ``Pendulum-v1`` (the classic single-agent
continuous-control env whose SB3 throughput the project's RL budgets are sized by):

* env steps/s of ``collective_choice/Deviation-v0`` (paper_binary, K = 100, float32 observations)
  driven by its own equilibrium action, episodes included (every reset draws X0, rolls out the
  others and, with ``oracle=True``, runs the exact best-response sweep), at N = 2 and N = 1000;
* decisions/s of :class:`agents.target_options.TargetOptions` (one decision = one K-step episode);
* steps/s of ``Pendulum-v1`` with random actions (its episodes are 200 steps).

Run: ``python benchmarks/bench_deviation.py [--episodes 40]``.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym

from agents.target_options import TargetOptions
from envs.deviation import CollectiveChoiceDeviationEnv


def deviation_rate(N: int, oracle: bool, episodes: int) -> float:
    """Env steps per second (resets included) of the deviation env playing its equilibrium action."""
    env = CollectiveChoiceDeviationEnv(N, preset="paper_binary", observation="target", oracle=oracle)
    steps = 0
    t0 = time.perf_counter()
    for e in range(episodes):
        env.reset(seed=e)
        done = False
        while not done:
            _, _, done, _, _ = env.step(env.equilibrium_action())
            steps += 1
    return steps / (time.perf_counter() - t0)


def options_rate(N: int, episodes: int) -> float:
    """Decisions per second of TargetOptions (oracle off, as in training)."""
    env = TargetOptions(CollectiveChoiceDeviationEnv(N, preset="paper_binary", observation="target", oracle=False))
    t0 = time.perf_counter()
    for e in range(episodes):
        env.reset(seed=e)
        env.step(e % 2)
    return episodes / (time.perf_counter() - t0)


def pendulum_rate(steps: int) -> float:
    env = gym.make("Pendulum-v1")
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(steps)]
    t0 = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - t0)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=40, help="episodes per measurement")
    args = ap.parse_args(argv)
    E = args.episodes
    peer = pendulum_rate(100 * E)
    print(f"Pendulum-v1 (peer, random actions): {peer:,.0f} steps/s")
    print("| what | rate | / Pendulum-v1 |")
    print("|---|---:|---:|")
    for N in (2, 1000):
        for oracle in (True, False):
            r = deviation_rate(N, oracle, E)
            print(f"| Deviation-v0, N = {N}, oracle {'on' if oracle else 'off'} | {r:,.0f} steps/s | {r / peer:.2f} |")
    d = options_rate(2, E)
    print(f"| TargetOptions, N = 2 (K = 100 env steps per decision) | {d:,.1f} decisions/s "
          f"= {100 * d:,.0f} env steps/s | {100 * d / peer:.2f} |")


if __name__ == "__main__":
    main()
