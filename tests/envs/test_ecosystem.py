"""Drop-in use from the RL ecosystem, each through the ecosystem's own entry point and checker.

* stable-baselines3's ``make_vec_env`` with its defaults (it passes ``render_mode="rgb_array"``);
* Gymnasium's and SB3's ``check_env`` with rendering on;
* torchrl's ``PettingZooWrapper`` around ``collective_choice_v0.parallel_env``: ``check_env_specs`` and a
  rollout (needs the reset and step infos to have the same keys);
* PettingZoo's ``parallel_api_test`` on the array-API refactor; explicit, inspectable constructor signatures.
"""

from __future__ import annotations

import inspect
import warnings

import gymnasium as gym
import numpy as np
import pytest

from envs import collective_choice_v0
from envs.collective_choice.env import CollectiveChoiceEnv
from envs.deviation import ENV_ID, CollectiveChoiceDeviationEnv
from equilibrium.presets import preset


def test_sb3_make_vec_env_with_defaults_and_rendering():
    from stable_baselines3.common.env_util import make_vec_env

    venv = make_vec_env(ENV_ID, n_envs=4, env_kwargs=dict(preset="paper_binary", n_agents=10), seed=0)
    obs = venv.reset()
    assert obs.shape == (4, 3)
    for _ in range(3):
        obs, *_ = venv.step(np.zeros((4, 2), dtype=np.float32))
    frame = venv.get_images()[0]
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    assert frame.std() > 0  # something is drawn


def test_rgb_array_render_draws_the_deviator():
    """The frame changes when only the deviator moves (it is drawn, not just the others)."""
    env = CollectiveChoiceDeviationEnv(n_agents=5, preset="paper_binary", render_mode="rgb_array", deviator=0)
    env.reset(seed=1)
    f0 = env.render()
    env.reset(seed=1)
    env.step(np.ones(2))
    env.step(np.ones(2))
    f_push = env.render()
    env.reset(seed=1)
    env.step(-np.ones(2))
    env.step(-np.ones(2))
    f_pull = env.render()
    assert f0.shape == f_push.shape == f_pull.shape and f0.dtype == np.uint8
    assert np.any(f_push != f_pull)
    with pytest.raises(ValueError, match="render_mode"):
        CollectiveChoiceDeviationEnv(n_agents=5, preset="paper_binary", render_mode="human")


@pytest.mark.parametrize("oracle", [True, False])
def test_checkers_with_rendering(oracle):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # the one expected warning: states are unbounded (the MuJoCo convention, see envs.deviation)
        warnings.filterwarnings("ignore", message=".*Box observation space (minimum|maximum) value is")
        p = preset("paper_binary")
        env = gym.make(ENV_ID, n_agents=6, game=p.game(steps=20), population=p.population(),
                       render_mode="rgb_array", oracle=oracle, reward_scale=0.1)
        gym_check(env.unwrapped)
        sb3_check(env.unwrapped, warn=True)


def test_vector_env_render():
    venv = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", preset="paper_binary",
                        n_agents=6, render_mode="rgb_array")
    venv.reset(seed=0)
    venv.step(venv.unwrapped.equilibrium_action())
    frame = venv.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3


@pytest.mark.parametrize("kw", [dict(preset="paper_binary", n_agents=5),
                                dict(preset="paper_binary", n_agents=4, observation="paper"),
                                dict(preset="scalar_preferences", n_agents=4)])
def test_torchrl_pettingzoo_wrapper(kw):
    pytest.importorskip("torchrl")
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper
    from torchrl.envs.utils import check_env_specs

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # torchrl warns that it is tested with another PettingZoo version
        env = PettingZooWrapper(collective_choice_v0.parallel_env(**kw))
        check_env_specs(env)
        td = env.rollout(12)
    assert td.batch_size[0] == 12
    group = next(iter(env.group_map))
    N = kw["n_agents"]
    assert td["next", group, "reward"].shape == (12, N, 1)
    assert set(td["next", group, "info"].keys()) >= {"social_cost", "control_cost", "terminal_cost", "target"}


def test_reset_and_step_infos_have_the_same_keys():
    for kw in (dict(n_agents=3), dict(n_agents=3, observation="full")):
        env = collective_choice_v0.parallel_env(preset="paper_binary", **kw)
        _, i0 = env.reset(seed=0)
        _, _, _, _, i1 = env.step({a: env.action_space(a).sample() for a in env.agents})
        assert set(i0["agent_1"]) == set(i1["agent_1"])


def test_explicit_signatures():
    ref = inspect.signature(CollectiveChoiceEnv.__init__)
    ref_params = [p for name, p in ref.parameters.items() if name != "self"]
    for fn in (collective_choice_v0.parallel_env, collective_choice_v0.raw_env, collective_choice_v0.env):
        sig = inspect.signature(fn)
        assert [p.name for p in sig.parameters.values()] == [p.name for p in ref_params], fn.__name__
        assert [p.default for p in sig.parameters.values()] == [p.default for p in ref_params], fn.__name__
        assert all(p.kind is not inspect.Parameter.VAR_KEYWORD for p in sig.parameters.values())
    with pytest.raises(TypeError):
        collective_choice_v0.parallel_env(n_agent=3)  # a typo is an error, not silently ignored


def test_pettingzoo_api_and_array_api_agree():
    from pettingzoo.test import parallel_api_test

    parallel_api_test(collective_choice_v0.parallel_env(preset="paper_binary", n_agents=4), num_cycles=200)
    a = collective_choice_v0.parallel_env(preset="paper_binary", n_agents=6, observation="mean")
    b = collective_choice_v0.parallel_env(preset="paper_binary", n_agents=6, observation="mean")
    obs_a, _ = a.reset(seed=3)
    b.reset_arrays(seed=3)
    np.testing.assert_array_equal(np.stack(list(obs_a.values())), b.observe())
    rng = np.random.default_rng(0)
    while a.agents:
        U = rng.normal(scale=30.0, size=(6, 2))  # some clipped
        obs_a, rew_a, term_a, trunc_a, _ = a.step(dict(zip(a.agents, U, strict=True)))
        obs_b, rew_b, term_b, trunc_b, _ = b.step_arrays(U)
        np.testing.assert_array_equal(np.stack(list(obs_a.values())), obs_b)
        np.testing.assert_array_equal(np.array(list(rew_a.values())), rew_b)
        assert all(term_a.values()) == term_b and all(trunc_a.values()) == trunc_b
    with pytest.raises(RuntimeError, match="ended"):
        b.step_arrays(U)
    b.reset_arrays(seed=0)
    with pytest.raises(ValueError, match="U must have shape"):
        b.step_arrays(np.zeros((5, 2)))
    with pytest.raises(ValueError, match="U must be finite"):
        b.step_arrays(np.full((6, 2), np.nan))


def test_gymnasium_vector_wrappers_on_the_vector_env():
    """Gymnasium's own vector wrappers (they read metadata["autoreset_mode"]) work unchanged."""
    p = preset("paper_binary")
    venv = gym.make_vec(ENV_ID, num_envs=4, vectorization_mode="vector_entry_point", n_agents=5,
                        game=p.game(steps=12), population=p.population())
    venv = gym.wrappers.vector.RecordEpisodeStatistics(venv)
    venv = gym.wrappers.vector.NormalizeObservation(venv)
    venv.reset(seed=0)
    for _ in range(12):
        _, _, term, _, info = venv.step(np.zeros((4, 2)))
    assert term.all()
    np.testing.assert_allclose(info["episode"]["r"], -info["deviator_cost"], rtol=1e-12)
    np.testing.assert_array_equal(info["episode"]["l"], 12)
