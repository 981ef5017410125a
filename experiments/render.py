"""``collective-choice render``: an animation (GIF or MP4) of one episode of ``collective_choice_v0``.

    collective-choice render --preset paper_binary --n-agents 100 --seed 0 --out episode.gif
        [--policy mfg|no_social|majority|random] [--setting distribution|known] [--fps 10]
        [--steps K] [--max-agents 2000]

Every agent plays ``--policy`` (``agents.policies``): ``mfg`` the mean-field equilibrium laws
u = −K_k x − k_k^j with the basin choice of eq. (7) eq:da (eq. (8) eq:ctr; :class:`agents.MFGPolicy`),
``no_social`` the q = 0 best response (LQR to the cheapest target), ``majority`` the herding
heuristic, ``random`` uniform controls in the action box (seeded with ``--seed``). The frames are
drawn by the environment's renderer and written by ``envs.collective_choice.save_episode``: the
agents coloured by their equilibrium target, the targets, the realized mean x̄_0…x̄_k and the
equilibrium's anticipated path x̂ (dashed) with its current point x̂_k — K + 1 frames (the initial
state, then one per step).

Settings (the equilibrium drawn, and followed by ``mfg``, as in :mod:`experiments.epsilon_study`):

* ``distribution`` (default, paper section 4): X0 ~ P0 drawn by the env at ``reset(seed=S)``; the
  lowest-social-cost fixed point of F_s for the preset's Gaussian P0.
* ``known`` (section 3): X0 = ``epsilon_study.initial_states(preset, N, S)`` — the initial states
  of the ε study's task (seed S, N) — and the lowest-social-cost fixed point of F for Empirical(X0).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

__all__ = ["POLICIES", "add_arguments", "main", "make_policy", "render_episode"]

POLICIES = ("mfg", "no_social", "majority", "random")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``collective-choice render``."""
    from equilibrium.presets import DEFAULT_PRESET, PRESETS
    from equilibrium.presets_nonuniform import NONUNIFORM_PRESETS

    parser.add_argument("--preset", default=DEFAULT_PRESET, choices=sorted(PRESETS) + sorted(NONUNIFORM_PRESETS),
                        help=f"game preset (default {DEFAULT_PRESET})")
    parser.add_argument("--n-agents", type=int, default=None,
                        help="number of agents N (default: the preset's)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the initial states (default 0)")
    parser.add_argument("--out", required=True, metavar="FILE",
                        help="output file: .gif (no extra dependency) or .mp4 (needs imageio-ffmpeg)")
    parser.add_argument("--policy", choices=POLICIES, default="mfg", help="policy of every agent")
    parser.add_argument("--setting", choices=("distribution", "known"), default="distribution",
                        help="equilibrium for P0 only (section 4) or for the known X0 (section 3)")
    parser.add_argument("--fps", type=float, default=10.0, help="frames per second (default 10)")
    parser.add_argument("--steps", type=int, default=None,
                        help="override the preset's number of steps K (K + 1 frames)")
    parser.add_argument("--max-agents", type=int, default=2000, help="draw at most this many agents")


def make_policy(name: str, env, seed: int = 0):
    """The ``agents`` policy called ``name`` (:data:`POLICIES`) for every agent of ``env``."""
    from agents import MajorityPolicy, MFGPolicy, NoSocialPolicy, ObservationLayout, RandomPolicy

    base = env.unwrapped
    layout = ObservationLayout.from_env(base)
    game = base.game
    if name == "mfg":
        return MFGPolicy(base.equilibrium, layout=layout)
    if name == "no_social":
        return NoSocialPolicy(game, layout=layout)
    if name == "majority":
        return MajorityPolicy(game, layout=layout)
    if name == "random":
        bound = np.asarray(base.action_bound, dtype=float)
        return RandomPolicy(game, -bound, bound, seed=seed, layout=layout)
    raise ValueError(f"policy must be one of {POLICIES}, got {name!r}")


def render_episode(preset: str, n_agents: int | None, seed: int, out: str | Path, *,
                   policy: str = "mfg", setting: str = "distribution", fps: float = 10.0,
                   steps: int | None = None, max_agents: int = 2000) -> list[np.ndarray]:
    """Play one episode and write its animation to ``out`` (module docstring); returns the frames."""
    from envs import collective_choice_v0
    from envs.collective_choice import save_episode
    from equilibrium import Empirical
    from equilibrium.presets import preset as get_preset

    if setting not in ("distribution", "known"):
        raise ValueError(f"setting must be 'distribution' or 'known', got {setting!r}")
    if policy not in POLICIES:
        raise ValueError(f"policy must be one of {POLICIES}, got {policy!r}")
    if not (isinstance(fps, int | float) and fps > 0):
        raise ValueError(f"fps must be > 0, got {fps!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    p = get_preset(preset)
    N = p.n_agents if n_agents is None else n_agents
    if isinstance(N, bool) or not isinstance(N, int) or N < 1:
        raise ValueError(f"n_agents must be a positive integer, got {n_agents!r}")
    game = p.game() if steps is None else p.game(steps=steps)
    if setting == "known":
        from experiments.epsilon_study import initial_states

        if not hasattr(p, "with_values"):  # a nonuniform preset (section 5): no known-X0 draw of its types
            raise ValueError(f"setting 'known' is for the uniform presets; {preset!r} is a nonuniform preset "
                             "(section 5): use setting 'distribution'")
        if N < 2:
            raise ValueError(f"the known setting needs n_agents >= 2, got {N}")
        population = Empirical(initial_states(preset, N, seed))
    else:
        population = p.population()
    eq = game.fixed_points(population)[0]  # sorted by social cost: the study's selection
    env = collective_choice_v0.parallel_env(
        game=game, population=population, n_agents=N, render_mode="rgb_array", equilibrium=eq,
        dtype=np.float64, render_max_agents=max_agents,
    )
    try:
        frames = save_episode(env, out, policy=make_policy(policy, env, seed), seed=seed, fps=fps)
    finally:
        env.close()
    return frames


def main(args: argparse.Namespace) -> int:
    """``collective-choice render``: write the animation and print where it went."""
    out = Path(args.out)
    if out.parent and not out.parent.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
    try:
        frames = render_episode(args.preset, args.n_agents, args.seed, out, policy=args.policy,
                                setting=args.setting, fps=args.fps, steps=args.steps,
                                max_agents=args.max_agents)
    except (ValueError, RuntimeError) as exc:
        import sys

        print(f"collective-choice render: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out} ({len(frames)} frames, {out.stat().st_size} bytes, policy {args.policy}, "
          f"{args.setting} setting)")
    return 0
