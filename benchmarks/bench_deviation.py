"""Throughput of the single-deviator env, with and without the ε oracle, and of target options.

Measured in the same run against a peer, Gymnasium's ``Pendulum-v1`` (the classic single-agent
continuous-control env whose SB3 throughput the project's RL budgets are sized by):

* env steps/s of ``collective_choice/Deviation-v0`` (paper_binary, K = 100, float32 observations)
  driven by its own equilibrium action, episodes included (every reset draws X0, rolls out the
  others and, with ``oracle=True``, runs the exact best-response sweep), at N = 2 and N = 1000;
* decisions/s of :class:`agents.target_options.TargetOptions` (one decision = one K-step episode);
* steps/s of ``Pendulum-v1`` with random actions (its episodes are 200 steps).

Natively vectorized env (:mod:`envs.deviation_vector`, ``gym.make_vec(..., "vector_entry_point")``), same run:

* env steps/s (episodes and their batched resets included) at B ∈ {1, 16, 256, 4096}, oracle off and on,
  against Gymnasium's natively vectorized ``CartPole-v1`` (``vectorization_mode="vector_entry_point"``)
  and against ``Pendulum-v1`` in a ``SyncVectorEnv`` of B envs, all with random actions;
* SB3 PPO end-to-end training steps/s (collection and updates) on the vector deviation env through
  :func:`agents.deviators.make_vec_env` (native route; bare env and the default residual + shaping task)
  against PPO on ``Pendulum-v1`` (SB3 ``make_vec_env``, DummyVecEnv) with the same n_envs and
  hyper-parameters.

Run: ``python benchmarks/bench_deviation.py [--episodes 40] [--min-time 1.0] [--skip-single] [--skip-ppo]``.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

from agents.target_options import TargetOptions
from envs.deviation import ENV_ID, CollectiveChoiceDeviationEnv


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


def _timed(step, min_time: float) -> tuple[int, float]:
    """Calls ``step()`` (returning the env steps it made) until ``min_time`` seconds have passed."""
    n, t0 = 0, time.perf_counter()
    while True:
        n += step()
        dt = time.perf_counter() - t0
        if dt >= min_time:
            return n, dt


def vector_rate(B: int, N: int, oracle: bool, min_time: float) -> float:
    """Env steps/s of the vector deviation env (whole episodes, autoreset included), random actions."""
    venv = gym.make_vec(ENV_ID, num_envs=B, vectorization_mode="vector_entry_point", preset="paper_binary",
                        n_agents=N, observation="target", oracle=oracle)
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    K = venv.unwrapped.game.steps
    acts = rng.uniform(-1, 1, size=(K + 1, *venv.action_space.shape)).astype(np.float32)

    def episode():
        for k in range(K + 1):  # K steps and the autoreset step (NEXT_STEP)
            venv.step(acts[k])
        return B * K

    n, dt = _timed(episode, min_time)
    return n / dt


def peer_vector_rate(make, B: int, min_time: float, chunk: int = 50) -> float:
    """Env steps/s of a Gymnasium VectorEnv with random actions (pre-drawn)."""
    venv = make(B)
    venv.reset(seed=0)
    venv.action_space.seed(0)
    acts = [venv.action_space.sample() for _ in range(chunk)]

    def run():
        for a in acts:
            venv.step(a)
        return B * chunk

    n, dt = _timed(run, min_time)
    venv.close()
    return n / dt


def ppo_rates(n_envs: int, timesteps: int, repeats: int = 2) -> dict[str, float]:
    """SB3 PPO training steps/s (learn() wall time) on the vector deviation env and on Pendulum-v1."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env

    from agents.deviators import PLAIN_FORM, DeviationTask
    from agents.deviators import make_vec_env as deviation_vec_env

    kw = dict(n_steps=256, batch_size=256, n_epochs=4, device="cpu", seed=0, verbose=0)
    envs = {
        "Pendulum-v1 (DummyVecEnv)": lambda: sb3_make_vec_env("Pendulum-v1", n_envs=n_envs, seed=0),
        "Deviation-v0 native, bare env": lambda: deviation_vec_env(
            DeviationTask(n_agents=100, **PLAIN_FORM), n_envs, 0, normalize=False),
        "Deviation-v0 native, residual + shaping task": lambda: deviation_vec_env(
            DeviationTask(n_agents=100), n_envs, 0, normalize=False),
        "Deviation-v0 DummyVecEnv, bare env": lambda: deviation_vec_env(
            DeviationTask(n_agents=100, **PLAIN_FORM), n_envs, 0, normalize=False, vectorization="dummy"),
    }
    out = dict.fromkeys(envs, 0.0)
    for _ in range(repeats):  # the contenders alternate, best of ``repeats``: load affects them alike
        for name, make in envs.items():
            model = PPO("MlpPolicy", make(), **kw)
            t0 = time.perf_counter()
            model.learn(total_timesteps=timesteps)
            out[name] = max(out[name], model.num_timesteps / (time.perf_counter() - t0))
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=40, help="episodes per single-env measurement")
    ap.add_argument("--min-time", type=float, default=1.0, help="seconds per vector-env measurement")
    ap.add_argument("--n-agents", type=int, default=100, help="N of the vector-env rows")
    ap.add_argument("--ppo-timesteps", type=int, default=8 * 256 * 3, help="PPO training steps per row")
    ap.add_argument("--n-envs", type=int, default=8, help="n_envs of the PPO rows")
    ap.add_argument("--repeats", type=int, default=2, help="PPO rows: best of this many alternating runs")
    ap.add_argument("--skip-single", action="store_true", help="skip the single-env rows")
    ap.add_argument("--skip-ppo", action="store_true", help="skip the PPO rows")
    args = ap.parse_args(argv)
    vector_rows(args)
    if not args.skip_ppo:
        rates = ppo_rates(args.n_envs, args.ppo_timesteps, args.repeats)
        peer = rates["Pendulum-v1 (DummyVecEnv)"]
        print(f"\nSB3 PPO end to end, n_envs = {args.n_envs}, n_steps = 256, batch 256, 4 epochs, "
              f"{args.ppo_timesteps} steps, best of {args.repeats} (aim: deviation >= 1.0x Pendulum)")
        print("| env | PPO steps/s | / Pendulum-v1 |")
        print("|---|---:|---:|")
        for name, r in rates.items():
            print(f"| {name} | {r:,.0f} | {r / peer:.2f} |")
    if not args.skip_single:
        single_rows(args.episodes)


def vector_rows(args) -> None:
    print(f"Vector env steps/s (random actions, resets included), N = {args.n_agents}; "
          "aim >= 1e6 at B = 4096, oracle off")
    print("| B | Deviation-v0 oracle off | oracle on | CartPole-v1 vector_entry_point | Pendulum-v1 SyncVectorEnv "
          "| off / CartPole | off / Pendulum |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for B in (1, 16, 256, 4096):
        off = vector_rate(B, args.n_agents, False, args.min_time)
        on = vector_rate(B, args.n_agents, True, args.min_time)
        cart = peer_vector_rate(lambda b: gym.make_vec("CartPole-v1", num_envs=b,
                                                       vectorization_mode="vector_entry_point"), B, args.min_time)
        pend = peer_vector_rate(lambda b: gym.vector.SyncVectorEnv([lambda: gym.make("Pendulum-v1")] * b), B,
                                args.min_time, chunk=max(1, min(50, 20000 // B)))
        print(f"| {B} | {off:,.0f} | {on:,.0f} | {cart:,.0f} | {pend:,.0f} | {off / cart:.2f} | {off / pend:.2f} |")


def single_rows(E: int) -> None:
    peer = pendulum_rate(100 * E)
    print(f"\nSingle env. Pendulum-v1 (peer, random actions): {peer:,.0f} steps/s")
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
