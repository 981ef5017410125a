"""Bad-input corpus, environments: collective_choice_v0 (parallel and AEC) and the deviation env.

Each row is an input with the exception it must raise and a phrase of its message, or a valid input
with a check of the result (see :mod:`tests.hardening.corpus`). The games are small (N = 4, the
scalar preset) so that the whole table runs in seconds.
"""

from __future__ import annotations

from functools import cache

import numpy as np
from gymnasium.utils.env_checker import check_env

from envs import collective_choice_v0 as cc
from envs.deviation import CollectiveChoiceDeviationEnv
from equilibrium import Empirical, Game

from .corpus import bad, good, params, run

E, T, R = ValueError, TypeError, RuntimeError
PRESET = "paper_binary"


def G1():
    return Game(A=0.0, B=1.0, targets=[-1.0, 1.0])


def par(**kw):
    args = dict(preset=PRESET, n_agents=4)
    args.update(kw)
    return cc.parallel_env(**args)


def reset(env, **kw):
    env.reset(**kw)
    return env


def act(env, value):
    return {a: np.asarray(value) for a in env.agents}


def stepped(env, value):
    return env.step(act(env, value))


def dev(**kw):
    args = dict(preset=PRESET, n_agents=4)
    args.update(kw)
    return CollectiveChoiceDeviationEnv(**args)


@cache
def DEV():
    return dev()


def dev_reset(**kw):
    env = DEV()
    env.reset(**kw)
    return env


def finished(env):
    env.reset(seed=0)
    while env.agents:
        env.step(act(env, [0.0, 0.0]))
    return env


def dev_finished():
    env = dev_reset(seed=0)
    done = False
    while not done:
        done = env.step(np.zeros(2))[2]
    return env


def same_reset(seed):
    a, b = par(), par()
    oa, _ = a.reset(seed=seed)
    ob, _ = b.reset(seed=seed)
    return all(np.array_equal(oa[k], ob[k]) for k in oa)


def clipped_reward(clip_value):
    """A huge action with clip_actions=True pays the same as the action at the bound."""
    env = par()
    env.reset(seed=0)
    big = env.step(act(env, [1e200, -1e200]))[1]
    env2 = par()
    env2.reset(seed=0)
    bound = env2.action_bound
    ref = env2.step(act(env2, [bound[0], -bound[1]]))[1]
    return all(np.isclose(big[a], ref[a], rtol=1e-12) for a in big)


PARALLEL = [
    bad("par-n-agents-zero", lambda: par(n_agents=0), E, "n_agents must be an integer >= 1"),
    bad("par-n-agents-negative", lambda: par(n_agents=-3), E, "n_agents must be an integer >= 1"),
    bad("par-n-agents-fraction", lambda: par(n_agents=2.5), E, "n_agents must be an integer >= 1"),
    bad("par-n-agents-string", lambda: par(n_agents="4"), E, "n_agents must be an integer >= 1"),
    bad("par-preset-unknown", lambda: par(preset="nope"), E, "unknown preset 'nope'"),
    bad("par-preset-int", lambda: par(preset=3), T, "preset must be a preset name"),
    bad("par-game-and-preset", lambda: par(game=G1()), E, "give either game or preset"),
    bad("par-game-type", lambda: cc.parallel_env(game="g", n_agents=4), T, "game must be an equilibrium.Game"),
    bad("par-custom-game-no-population", lambda: cc.parallel_env(game=G1(),
                                                                 n_agents=4), E, "population is required"),
    bad("par-population-dim", lambda: cc.parallel_env(game=G1(),
                                                      population=Empirical(np.zeros((4, 2)))), E,
        "population has state dimension 2"),
    bad("par-population-type", lambda: cc.parallel_env(game=G1(),
                                                       population=np.zeros((4, 1))), T, "population must be"),
    bad("par-observation", lambda: par(observation="pixels"), E, "observation must be one of"),
    bad("par-dtype", lambda: par(dtype=np.int32), E, "dtype must be float32 or float64"),
    bad("par-max-cycles-zero", lambda: par(max_cycles=0), E, "max_cycles must be an integer >= 1"),
    bad("par-max-cycles-long", lambda: par(max_cycles=10**6), E, "exceeds the game's horizon"),
    bad("par-render-mode", lambda: par(render_mode="video"), E, "render_mode must be None or one of"),
    bad("par-action-bound-negative", lambda: par(action_bound=-1.0), E,
        "action_bound must be positive and finite"),
    bad("par-action-bound-nan", lambda: par(action_bound=np.nan), E,
        "action_bound must be positive and finite"),
    bad("par-agent-types-uniform", lambda: par(agent_types=[1, 1, 1, 1]), E, "agent_types must be in 0..0"),
    bad("par-reset-seed-negative", lambda: reset(par(), seed=-1), E, "seed must be None or an integer >= 0"),
    bad("par-reset-seed-fraction", lambda: reset(par(), seed=1.5), T, "seed must be None or an integer >= 0"),
    bad("par-reset-seed-string", lambda: reset(par(), seed="abc"), T, "seed must be None or an integer >= 0"),
    bad("par-reset-seed-bool", lambda: reset(par(), seed=True), T, "seed must be None or an integer >= 0"),
    bad("par-reset-options-string", lambda: reset(par(), options="X0"), T, "options must be None or a dict"),
    bad("par-reset-options-list", lambda: reset(par(), options=[("X0", 1)]), T, "options must be None or a dict"),
    bad("par-reset-X0-shape", lambda: reset(par(), options={"X0": np.zeros((3, 2))}), E,
        "options['X0'] must be a finite array of shape (4, 2)"),
    bad("par-reset-X0-nan", lambda: reset(par(), options={"X0": np.full((4, 2), np.nan)}), E,
        "options['X0'] must be finite"),
    bad("par-reset-X0-huge", lambda: reset(par(), options={"X0": np.full((4, 2), 1e200)}), E,
        "options['X0'] must have entries of magnitude"),
    bad("par-reset-X0-complex", lambda: reset(par(), options={"X0": np.full((4, 2), 1j)}), T,
        "options['X0'] must be an array of real numbers"),
    good("par-reset-reproducible", lambda: same_reset(7), lambda ok: ok),
    good("par-reset-numpy-int-seed", lambda: reset(par(), seed=np.int64(3)).agents, lambda a: len(a) == 4),
    bad("par-step-before-reset", lambda: par().step({}), R, "step() called before reset()"),
    bad("par-step-not-dict", lambda: reset(par(), seed=0).step([0.0, 0.0]), T, "actions must be a dict"),
    bad("par-step-unknown-agent", lambda: reset(par(), seed=0).step({"agent_9": np.zeros(2)}), E, "unknown agent key"),
    bad("par-step-missing-agent", lambda: reset(par(), seed=0).step({"agent_0": np.zeros(2)}), E, "missing agent"),
    bad("par-step-shape", lambda: stepped(reset(par(), seed=0), [0.0, 0.0, 0.0]), E, "must have shape (2,)"),
    bad("par-step-nan", lambda: stepped(reset(par(), seed=0), [np.nan, 0.0]), E, "is not finite"),
    bad("par-step-inf", lambda: stepped(reset(par(), seed=0), [np.inf, 0.0]), E, "is not finite"),
    bad("par-step-complex", lambda: stepped(reset(par(), seed=0), [1j, 0.0]), T, "must be a real array of shape (2,)"),
    bad("par-step-string", lambda: stepped(reset(par(), seed=0), ["a", "b"]), T, "must be a real array of shape (2,)"),
    bad("par-step-none", lambda: reset(par(), seed=0).step(dict.fromkeys(par().possible_agents)), T,
        "must be a real array of shape (2,)"),
    bad("par-step-huge-unclipped", lambda: stepped(reset(par(clip_actions=False), seed=0), [1e200, 0.0]), E,
        "must have entries of magnitude <= 1e+100 with clip_actions=False"),
    good("par-step-huge-clipped", lambda: clipped_reward(1e200), lambda ok: ok),
    good("par-step-float32", lambda: stepped(reset(par(), seed=0), np.zeros(2, np.float32))[1],
         lambda r: all(np.isfinite(v) for v in r.values())),
    bad("par-step-arrays-complex", lambda: reset(par(), seed=0).step_arrays(np.full((4, 2), 1j)), T,
        "U must be an array of real numbers"),
    bad("par-step-arrays-huge", lambda: reset(par(clip_actions=False), seed=0).step_arrays(np.full((4, 2), 1e200)), E,
        "U (with clip_actions=False) must have entries of magnitude"),
    bad("par-reset-arrays-seed", lambda: par().reset_arrays(seed=-1), E, "seed must be None or an integer >= 0"),
    bad("par-step-after-end", lambda: finished(par()).step({}), R, "step() called after the episode ended"),
    bad("par-unknown-agent-space", lambda: par().action_space("agent_99"), E, "unknown agent 'agent_99'"),
    bad("par-action-bound-shape", lambda: par(action_bound=[1.0, 2.0, 3.0]), E,
        "action_bound must be positive and finite"),
    bad("par-action-bound-complex", lambda: par(action_bound=1j), T, "action_bound must be an array of real numbers"),
    bad("par-equilibrium-type", lambda: par(equilibrium="eq"), T, "equilibrium must be an equilibrium.Equilibrium"),
]


def aec(**kw):
    args = dict(preset=PRESET, n_agents=4)
    args.update(kw)
    return cc.env(**args)


def aec_step(value, **kw):
    env = aec(**kw)
    env.reset(seed=0)
    env.step(np.asarray(value))
    return env


AEC = [
    bad("aec-reset-seed-negative", lambda: reset(aec(), seed=-1), E, "seed must be None or an integer >= 0"),
    bad("aec-reset-seed-string", lambda: reset(aec(), seed="abc"), T, "seed must be None or an integer >= 0"),
    bad("aec-reset-options-string", lambda: reset(aec(), options="X0"), T, "options must be None or a dict"),
    bad("aec-reset-X0-huge", lambda: reset(aec(), options={"X0": np.full((4, 2), 1e200)}), E,
        "options['X0'] must have entries of magnitude"),
    bad("aec-n-agents-zero", lambda: aec(n_agents=0), E, "n_agents must be an integer >= 1"),
    good("aec-one-cycle", lambda: aec_step([0.0, 0.0]).agents, lambda a: len(a) == 4),
]


DEVIATION = [
    bad("dev-n-agents-one", lambda: dev(n_agents=1), E, "n_agents must be an integer >= 2"),
    bad("dev-n-agents-fraction", lambda: dev(n_agents=2.5), E, "n_agents must be an integer >= 2"),
    bad("dev-deviator-range", lambda: dev(deviator=4), E, "deviator must be None or an integer in [0, 4)"),
    bad("dev-deviator-negative", lambda: dev(deviator=-1), E, "deviator must be None or an integer in [0, 4)"),
    bad("dev-initial-states", lambda: dev(initial_states="random"), E, "initial_states must be 'resample' or 'fixed'"),
    bad("dev-X0-resample", lambda: dev(initial_states="resample", X0=np.zeros((4, 2))), E,
        "X0 is only used with initial_states='fixed'"),
    bad("dev-oracle-string", lambda: dev(oracle="yes"), T, "oracle must be a bool"),
    bad("dev-dtype", lambda: dev(dtype=np.int64), E, "dtype must be float32 or float64"),
    bad("dev-observation", lambda: dev(observation="x"), E, "observation must be one of"),
    bad("dev-render-mode", lambda: dev(render_mode="human"), E, "render_mode must be None"),
    bad("dev-action-scale", lambda: dev(action_scale=0.0), E,
        "action_scale must be positive and finite"),
    bad("dev-selection", lambda: dev(selection=99), E, "selection must index the"),
    bad("dev-game-and-preset", lambda: dev(game=G1()), E, "give either game or preset"),
    bad("dev-agent-types-uniform", lambda: dev(agent_types=[1, 1, 1, 1]), E, "agent_types must be in 0..0"),
    bad("dev-x0-seed-negative", lambda: dev(initial_states="fixed", x0_seed=-1), E,
        "x0_seed must be None or an integer"),
    bad("dev-x0-seed-fraction", lambda: dev(initial_states="fixed", x0_seed=1.5), T,
        "x0_seed must be None or an integer"),
    bad("dev-X0-nan", lambda: dev(n_agents=None, initial_states="fixed", X0=np.full((4, 2), np.nan)), E,
        "X0 must be finite"),
    bad("dev-action-scale-shape", lambda: dev(action_scale=[1.0, 2.0, 3.0]), E,
        "action_scale must be positive and finite"),
    bad("dev-reset-seed-negative", lambda: dev_reset(seed=-1), E, "seed must be None or an integer >= 0"),
    bad("dev-reset-seed-fraction", lambda: dev_reset(seed=1.5), T, "seed must be None or an integer >= 0"),
    bad("dev-reset-seed-string", lambda: dev_reset(seed="abc"), T, "seed must be None or an integer >= 0"),
    bad("dev-reset-options-string", lambda: dev_reset(options="X0"), T, "options must be None or a dict"),
    bad("dev-reset-unknown-option", lambda: dev_reset(options={"x0": 1}), E, "unknown reset option(s) ['x0']"),
    bad("dev-reset-deviator", lambda: dev_reset(options={"deviator": 7}), E, "options['deviator'] must be an integer"),
    bad("dev-reset-deviator-float", lambda: dev_reset(options={"deviator": 1.0}), E,
        "options['deviator'] must be an integer"),
    bad("dev-reset-X0-shape", lambda: dev_reset(options={"X0": np.zeros((3, 2))}), E,
        "options['X0'] must have shape (4, 2)"),
    bad("dev-reset-X0-huge", lambda: dev_reset(options={"X0": np.full((4, 2), 1e200)}), E,
        "options['X0'] must have entries of magnitude"),
    bad("dev-reset-X0-nan", lambda: dev_reset(options={"X0": np.full((4, 2), np.nan)}), E,
        "options['X0'] must be finite"),
    bad("dev-step-before-reset", lambda: dev().step(np.zeros(2)), R, "step() called before reset()"),
    bad("dev-step-string", lambda: dev_reset(seed=0).step("ab"), T, "action must be a real array of shape (2,)"),
    bad("dev-step-complex", lambda: dev_reset(seed=0).step(np.array([1j, 0.0])), T, "action must be a real array"),
    bad("dev-step-none", lambda: dev_reset(seed=0).step(None), T, "action must be a real array"),
    bad("dev-step-shape", lambda: dev_reset(seed=0).step(np.zeros(3)), E, "action must have shape (2,)"),
    bad("dev-step-nan", lambda: dev_reset(seed=0).step(np.array([np.nan, 0.0])), E, "action must be finite"),
    bad("dev-step-after-end", lambda: dev_finished().step(np.zeros(2)), R, "step() called after the episode ended"),
    good("dev-step-row-vector", lambda: dev_reset(seed=0).step(np.zeros((1, 2)))[1], lambda r: np.isfinite(r)),
    good("dev-step-huge-clipped", lambda: dev_reset(seed=0).step(np.array([1e200, -1e200]))[1],
         lambda r: np.isfinite(r)),
    good("dev-check-env", lambda: check_env(dev(), skip_render_check=True), lambda _: True),
]

CASES = PARALLEL + AEC + DEVIATION


@params(CASES)
def test_corpus(case):
    run(case)
