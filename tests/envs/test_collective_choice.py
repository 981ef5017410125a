"""collective_choice_v0: PettingZoo API conformance, seeding, spaces, episode end, observations, errors."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, parallel_seed_test, render_test

from envs import collective_choice_v0 as cc
from equilibrium import Empirical, Game, Gaussian, GaussianMixture
from equilibrium.presets import DEFAULT_PRESET, preset

pytestmark = pytest.mark.filterwarnings("ignore:Agent's m.* observation space value is")


def scalar_kw(**kw):
    p = preset("scalar_binary")
    return dict(game=p.game(steps=10), population=p.population(), **kw)


# ---------------------------------------------------------------------- PettingZoo test suite
def test_parallel_api_test_n150():
    parallel_api_test(cc.parallel_env(n_agents=150), num_cycles=1000)
    parallel_api_test(cc.parallel_env(n_agents=150, observation="full", **scalar_kw()), num_cycles=1000)


def test_parallel_seed_test():
    parallel_seed_test(lambda: cc.parallel_env(n_agents=20, observation="mean"))
    parallel_seed_test(lambda: cc.parallel_env(preset="paper_three_targets", n_agents=12, observation="paper"))


@pytest.mark.parametrize("observation", ["local", "mean", "paper", "full"])
def test_aec_api_test(observation):
    api_test(cc.env(n_agents=12, observation=observation, **scalar_kw()), num_cycles=1000)


def test_aec_api_test_default():
    api_test(cc.env(n_agents=30), num_cycles=1000)


def test_max_cycles_test():
    max_cycles_test(cc)


def test_render_test():
    render_test(lambda render_mode=None: cc.env(n_agents=20, render_mode=render_mode))


def test_metadata_and_defaults():
    env = cc.parallel_env()
    md = env.metadata
    assert md["name"] == "collective_choice_v0"
    assert md["render_modes"] == ["human", "rgb_array"]
    assert md["render_fps"] > 0 and md["is_parallelizable"] is True
    p = preset(DEFAULT_PRESET)
    assert env.num_agents_max == p.n_agents == len(env.possible_agents)
    assert env.max_cycles == p.steps
    assert env.possible_agents[:2] == ["agent_0", "agent_1"]
    assert cc.env().metadata["name"] == "collective_choice_v0"
    assert cc.raw_env().unwrapped is not None


# ---------------------------------------------------------------------- spaces
def test_spaces_are_identical_objects_and_distinct_per_agent():
    env = cc.parallel_env(n_agents=5)
    for a in env.possible_agents:
        assert env.observation_space(a) is env.observation_space(a)
        assert env.action_space(a) is env.action_space(a)
    assert env.action_space("agent_0") is not env.action_space("agent_1")
    assert env.observation_space("agent_0").dtype == np.float32
    assert env.action_space("agent_0").dtype == np.float32
    env64 = cc.parallel_env(n_agents=5, dtype=np.float64)
    assert env64.observation_space("agent_0").dtype == np.float64
    obs, _ = env64.reset(seed=0)
    assert obs["agent_0"].dtype == np.float64


@pytest.mark.parametrize("mode, size", [("local", 3), ("mean", 5), ("paper", 7), ("full", 11)])
def test_observation_sizes(mode, size):
    env = cc.parallel_env(n_agents=4, observation=mode)  # n = 2, l = 2
    obs, _ = env.reset(seed=1)
    assert env.observation_space("agent_0").shape == (size,)
    assert all(o.shape == (size,) and env.observation_space(a).contains(o) for a, o in obs.items())


def test_observation_contents_against_direct_definitions():
    N = 7
    env = cc.parallel_env(n_agents=N, observation="full", dtype=np.float64)
    eq = env.equilibrium
    obs, _ = env.reset(seed=3)
    X0 = np.array(env.states)
    rng = np.random.default_rng(0)
    for step in range(3):
        X = np.array(env.states)
        for i in (0, 3, N - 1):
            o = obs[f"agent_{i}"]
            others0 = np.delete(X0, i, axis=0).mean(axis=0)
            expect = np.concatenate([X[i], [step / env.game.steps], X.mean(axis=0), others0, eq.split,
                                     eq.mean_path[step]])
            np.testing.assert_allclose(o, expect, rtol=1e-13, atol=1e-13)
        U = rng.normal(size=(N, 2))
        obs, *_ = env.step(dict(zip(env.agents, U, strict=True)))


def test_action_bounds_positive_and_override():
    env = cc.parallel_env(n_agents=3)
    sp = env.action_space("agent_0")
    assert np.all(sp.high > 0) and np.all(sp.low == -sp.high)
    env2 = cc.parallel_env(n_agents=3, action_bound=[5.0, 7.0])
    np.testing.assert_array_equal(env2.action_space("agent_2").high, np.array([5.0, 7.0], np.float32))


# ---------------------------------------------------------------------- seeding
def test_seeded_resets_bit_for_bit_and_seeds_differ():
    env1, env2 = cc.parallel_env(n_agents=50), cc.parallel_env(n_agents=50)
    o1, _ = env1.reset(seed=123)
    o2, _ = env2.reset(seed=123)
    X1 = np.array(env1.states)
    assert all(np.array_equal(o1[a], o2[a]) for a in env1.agents)
    np.testing.assert_array_equal(env1.states, env2.states)
    env1.reset(seed=124)
    assert not np.array_equal(X1, env1.states)
    assert np.all(np.any(X1 != env1.states, axis=1))  # every agent moves, not just some
    env1.reset(seed=123)
    np.testing.assert_array_equal(X1, env1.states)
    # unseeded resets continue the stream: a second reset differs from the first
    env1.reset()
    assert not np.array_equal(X1, env1.states)
    # and they are drawn from the population with the env's generator
    p = preset(DEFAULT_PRESET)
    np.testing.assert_array_equal(X1, p.population().sample(50, np.random.default_rng(123)))


def test_gaussian_mixture_population_resampled():
    mix = GaussianMixture([0.5, 0.5], [[-5.0, 0.0], [5.0, 0.0]], [np.eye(2), np.eye(2)])
    env = cc.parallel_env(n_agents=400, game=preset("paper_binary").game(steps=5), population=mix)
    env.reset(seed=0)
    X = np.array(env.states)
    assert abs(np.mean(X[:, 0] > 0) - 0.5) < 0.1  # both components drawn
    env.reset(seed=1)
    assert not np.array_equal(X, env.states)


def test_empirical_population_starts_at_X0_every_reset():
    X0 = np.random.default_rng(5).normal(size=(9, 2))
    env = cc.parallel_env(game=preset("paper_binary").game(steps=5), population=Empirical(X0))
    assert env.num_agents_max == 9
    for seed in (0, 1, None):
        obs, _ = env.reset(seed=seed)
        np.testing.assert_array_equal(env.states, X0)
        np.testing.assert_array_equal(obs["agent_4"][:2], X0[4].astype(np.float32))


def test_reset_with_given_states():
    env = cc.parallel_env(n_agents=4, dtype=np.float64)
    X0 = np.arange(8.0).reshape(4, 2)
    obs, _ = env.reset(options={"X0": X0})
    np.testing.assert_array_equal(obs["agent_3"][:2], X0[3])
    with pytest.raises(ValueError, match=r"options\['X0'\]"):
        env.reset(options={"X0": np.zeros((3, 2))})


# ---------------------------------------------------------------------- episode end
def test_termination_at_game_horizon():
    env = cc.parallel_env(n_agents=6, **scalar_kw())
    env.reset(seed=0)
    K = env.game.steps
    for k in range(K):
        acts = {a: np.zeros(1, np.float32) for a in env.agents}
        _, rew, term, trunc, info = env.step(acts)
        last = k == K - 1
        assert set(term) == set(trunc) == set(rew) == {f"agent_{i}" for i in range(6)}
        assert all(v is last for v in term.values())
        assert not any(trunc.values())
        assert all((i["terminal_cost"] > 0) == last for i in info.values())
    assert env.agents == []
    with pytest.raises(RuntimeError, match="after the episode ended"):
        env.step({})


def test_truncation_at_max_cycles_without_terminal_cost():
    env = cc.parallel_env(n_agents=6, max_cycles=4, **scalar_kw())
    env.reset(seed=0)
    for k in range(4):
        _, _, term, trunc, info = env.step({a: np.zeros(1) for a in env.agents})
        assert not any(term.values())
        assert all(v is (k == 3) for v in trunc.values())
        assert all(i["terminal_cost"] == 0.0 for i in info.values())
    assert env.agents == []
    with pytest.raises(RuntimeError):
        env.step({a: np.zeros(1) for a in env.possible_agents})


def test_max_cycles_attribute_changed_after_construction_is_capped_at_horizon():
    env = cc.parallel_env(n_agents=3, **scalar_kw())
    env.max_cycles = 1000  # as parallel_api_test does
    env.reset(seed=0)
    n = 0
    while env.agents:
        _, _, term, _, _ = env.step({a: np.zeros(1) for a in env.agents})
        n += 1
    assert n == env.game.steps and all(term.values())


def test_step_before_reset_raises():
    env = cc.parallel_env(n_agents=3)
    with pytest.raises(RuntimeError, match="before reset"):
        env.step({a: np.zeros(2) for a in env.possible_agents})


# ---------------------------------------------------------------------- rewards and infos
def test_reward_is_minus_the_info_cost_parts_and_target_infos():
    env = cc.parallel_env(n_agents=8, **scalar_kw())
    _, info0 = env.reset(seed=0)
    # reset infos have the step infos' keys (torchrl stacks both into one spec), with zero costs
    assert set(info0["agent_0"]) == {"target", "social_cost", "control_cost", "terminal_cost"}
    assert info0["agent_0"]["social_cost"] == info0["agent_0"]["terminal_cost"] == 0.0
    X = np.array(env.states)
    rng = np.random.default_rng(1)
    g = env.game
    while env.agents:
        U = rng.normal(size=(8, 1))
        Xprev = np.array(env.states)
        _, rew, _, _, info = env.step(dict(zip(env.agents, U, strict=True)))
        X = np.array(env.states)
        for i in range(8):
            a = f"agent_{i}"
            parts = info[a]
            assert rew[a] == pytest.approx(-(parts["social_cost"] + parts["control_cost"] + parts["terminal_cost"]),
                                           rel=1e-14)
            assert parts["social_cost"] == pytest.approx(g.dt * g.q / 2 * (Xprev[i, 0] - Xprev[:, 0].mean()) ** 2,
                                                         rel=1e-12)
            assert parts["control_cost"] == pytest.approx(g.dt * g.r / 2 * U[i, 0] ** 2, rel=1e-12)
            assert set(parts) == {"social_cost", "control_cost", "terminal_cost", "target"}
            assert parts["target"] == int(np.argmin(np.abs(X[i, 0] - g.targets[:, 0])))
    final_nearest = np.argmin(np.abs(X[:, 0, None] - g.targets[None, :, 0]), axis=1)
    term_costs = np.array([info[f"agent_{i}"]["terminal_cost"] for i in range(8)])
    np.testing.assert_allclose(term_costs, g.M / 2 * (X[:, 0] - g.targets[final_nearest, 0]) ** 2, rtol=1e-12)


def test_target_info_is_equilibrium_choice_when_given():
    p = preset("paper_binary")
    game = p.game(steps=20)
    eq = game.fixed_points(p.population())[0]
    env = cc.parallel_env(n_agents=40, equilibrium=eq)
    assert env.game is game
    _, info = env.reset(seed=2)
    choice = eq.choice(np.array(env.states))
    assert [info[a]["target"] for a in env.agents] == choice.tolist()
    _, _, _, _, info = env.step({a: np.zeros(2) for a in env.agents})
    assert [info[a]["target"] for a in env.possible_agents] == choice.tolist()
    X = np.array(env.states)
    nearest = np.argmin(((X[:, None, :] - game.targets[None]) ** 2).sum(-1), axis=1)
    assert [info[a]["nearest_target"] for a in env.possible_agents] == nearest.tolist()


# ---------------------------------------------------------------------- clipping
def test_out_of_bounds_actions_are_clipped():
    kw = dict(n_agents=3, dtype=np.float64, action_bound=2.0, **scalar_kw())
    env, raw = cc.parallel_env(**kw), cc.parallel_env(clip_actions=False, **kw)
    for e in (env, raw):
        e.reset(seed=0)
    X0 = np.array(env.states)
    U = np.array([[5.0], [-7.0], [1.5]])
    acts = dict(zip(env.agents, U, strict=True))
    env.step(acts)
    raw.step(acts)
    g = env.game
    Uc = np.array([[2.0], [-2.0], [1.5]])
    np.testing.assert_allclose(env.states, X0 @ g.Ad.T + Uc @ g.Bd.T, rtol=0, atol=1e-14)
    np.testing.assert_allclose(raw.states, X0 @ g.Ad.T + U @ g.Bd.T, rtol=0, atol=1e-14)


# ---------------------------------------------------------------------- errors
def _ready(n=3, **kw):
    env = cc.parallel_env(n_agents=n, **kw)
    env.reset(seed=0)
    return env


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_action_names_the_agent(bad):
    env = _ready()
    acts = {a: np.zeros(2) for a in env.agents}
    acts["agent_1"] = np.array([0.0, bad])
    with pytest.raises(ValueError, match="agent_1"):
        env.step(acts)


@pytest.mark.parametrize("value", [np.zeros(3), np.zeros((1, 2)), 0.0, [0.0]])
def test_wrong_action_shape_names_the_agent(value):
    env = _ready()
    acts = {a: np.zeros(2) for a in env.agents}
    acts["agent_2"] = value
    with pytest.raises(ValueError, match=r"agent_2.*shape"):
        env.step(acts)


def test_all_actions_wrong_shape():
    env = _ready()
    with pytest.raises(ValueError, match=r"agent_0.*\(2,\)"):
        env.step({a: np.zeros(1) for a in env.agents})


def test_non_numeric_action():
    env = _ready()
    acts = {a: np.zeros(2) for a in env.agents}
    acts["agent_0"] = "left"
    with pytest.raises((TypeError, ValueError), match="agent_0"):
        env.step(acts)


def test_unknown_and_missing_agent_keys():
    env = _ready()
    acts = {a: np.zeros(2) for a in env.agents}
    with pytest.raises(ValueError, match=r"unknown agent.*agent_9"):
        env.step({**acts, "agent_9": np.zeros(2)})
    acts2 = dict(acts)
    del acts2["agent_1"]
    with pytest.raises(ValueError, match=r"missing.*agent_1"):
        env.step(acts2)
    acts3 = dict(acts2)
    acts3["bogus"] = np.zeros(2)
    with pytest.raises(ValueError, match=r"unknown agent.*bogus"):
        env.step(acts3)
    with pytest.raises(TypeError, match="dict"):
        env.step([np.zeros(2)] * 3)
    # the failed steps did not advance the episode
    assert env.core.k == 0


def test_unknown_agent_in_spaces():
    env = cc.parallel_env(n_agents=3)
    with pytest.raises(ValueError, match="unknown agent 'agent_3'"):
        env.observation_space("agent_3")
    with pytest.raises(ValueError, match="unknown agent"):
        env.action_space("player_0")


def test_aec_nan_action_raises():
    env = cc.env(n_agents=2)
    env.reset(seed=0)
    env.step(np.zeros(2, np.float32))
    with pytest.raises(ValueError, match="agent_1"):
        env.step(np.array([np.nan, 0.0], np.float32))


@pytest.mark.parametrize("kwargs, exc, match", [
    (dict(preset="nope"), ValueError, "unknown preset.*nonuniform presets"),
    (dict(preset=3), TypeError, "preset"),
    (dict(game=preset("paper_binary").game(), preset="paper_binary"), ValueError, "either game or preset"),
    (dict(game="paper_binary"), TypeError, "game must be an equilibrium.Game"),
    (dict(game=preset("paper_binary").game()), ValueError, "population is required"),
    (dict(game=preset("paper_binary").game(), population=Gaussian([0.0, 0.0], np.eye(2))), ValueError,
     "n_agents is required"),
    (dict(population=Gaussian([0.0], [[1.0]])), ValueError, "state dimension"),
    (dict(population=np.zeros((3, 2))), TypeError, "population must be"),
    (dict(population=Empirical(np.zeros((4, 2))), n_agents=5), ValueError, "len\\(X0\\)"),
    (dict(n_agents=0), ValueError, "n_agents"),
    (dict(n_agents=2.5), ValueError, "n_agents"),
    (dict(n_agents=True), ValueError, "n_agents"),
    (dict(observation="global"), ValueError, "observation must be one of"),
    (dict(dtype=np.int32), ValueError, "dtype"),
    (dict(max_cycles=0), ValueError, "max_cycles"),
    (dict(max_cycles=preset(DEFAULT_PRESET).steps + 1), ValueError, "exceeds the game's horizon"),
    (dict(render_mode="ansi"), ValueError, "render_mode"),
    (dict(action_bound=-1.0), ValueError, "action_bound"),
    (dict(action_bound=[1.0, np.inf]), ValueError, "action_bound"),
    (dict(equilibrium="eq"), TypeError, "equilibrium must be"),
    (dict(n_agents=5, agent_types=np.ones(5, int)), ValueError, "a uniform Game has the single type 0"),
])
def test_constructor_errors(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        cc.parallel_env(**kwargs)


def test_equilibrium_of_another_game_rejected():
    p = preset("paper_binary")
    eq = p.game(steps=10).fixed_points(p.population())[0]
    with pytest.raises(ValueError, match="different game"):
        cc.parallel_env(game=p.game(steps=11), population=p.population(), n_agents=3, equilibrium=eq)
    # by value, the same game is accepted (e.g. rebuilt from the preset)
    env = cc.parallel_env(game=Game(**{f: getattr(eq.game, f) for f in ("A", "B", "targets", "q", "r", "M", "T",
                                                                         "steps")}),
                          population=p.population(), n_agents=3, equilibrium=eq)
    assert env.equilibrium is eq


def test_unknown_game_type_rejected():
    class NonuniformLookalike:
        types = ()

    with pytest.raises(TypeError, match=r"Game or equilibrium.NonuniformGame"):
        cc.parallel_env(game=NonuniformLookalike(), population=Gaussian([0.0, 0.0], np.eye(2)), n_agents=3)


def test_float32_observation_overflow_is_an_error_not_inf():
    """clip_actions=False lets states grow past float32's range: a clear error, never an inf observation."""
    env = cc.parallel_env(n_agents=3, preset="paper_binary", clip_actions=False)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="float32"):
        for _ in range(3):
            env.step({a: np.full(2, 1e60) for a in env.agents})
    env64 = cc.parallel_env(n_agents=3, preset="paper_binary", clip_actions=False, dtype=np.float64)
    env64.reset(seed=0)
    obs, *_ = env64.step({a: np.full(2, 1e60) for a in env64.agents})
    assert all(np.all(np.isfinite(o)) for o in obs.values())
