"""Tests of the natively vectorized deviation env (envs.deviation_vector).

Independent references: the single env (:class:`envs.deviation.CollectiveChoiceDeviationEnv`), episode b
of the vector env's ``reset(seed=s)`` being the single env's ``reset(seed=s + b)`` (it rolls out all N
agents, no closed form), Gymnasium's ``SyncVectorEnv`` of single envs (infos, keys, masks, dtypes), and
``Game.cost`` of joint N-agent trajectories assembled here from the others' equilibrium rollout with the
deviator's column replaced by what was played.
"""

from __future__ import annotations

import tracemalloc

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from envs.deviation import ENV_ID, MODES, CollectiveChoiceDeviationEnv
from envs.deviation_vector import DeviationVectorEnv
from equilibrium import Game, Gaussian
from equilibrium.presets import preset
from equilibrium.presets_nonuniform import nonuniform_preset
from tests.envs.open_loop_others import OpenLoopOthers

RTOL = 1e-12


def small(name="paper_binary", steps=20, **kw):
    p = preset(name)
    return dict(game=p.game(steps=steps), population=p.population(), **kw)


def play_single(env, seed, policy, episodes=1):
    """The single env's episodes from reset(seed=seed), then reset(): per episode (obs, rewards, infos)."""
    out = []
    for e in range(episodes):
        obs, info0 = env.reset(seed=seed) if e == 0 else env.reset()
        obs_l, rew_l = [obs], []
        done = False
        while not done:
            obs, r, term, trunc, info = env.step(policy(env))
            obs_l.append(obs)
            rew_l.append(r)
            done = term or trunc
        out.append((np.array(obs_l), np.array(rew_l), info0, info))
    return out


def play_vector(venv, seed, policy, episodes=1):
    """The vector env's episodes (NEXT_STEP autoreset): per episode (obs (K+1, B, d), rewards (K, B), infos)."""
    out = []
    obs, info0 = venv.reset(seed=seed)
    for _ in range(episodes):
        obs_l, rew_l = [obs], []
        while True:
            obs, r, term, trunc, info = venv.step(policy(venv))
            obs_l.append(obs)
            rew_l.append(r)
            assert not trunc.any()
            if term.any():
                assert term.all()
                break
        out.append((np.array(obs_l), np.array(rew_l), info0, info))
        obs, _, term, _, info0 = venv.step(policy(venv))  # the autoreset step
        assert not term.any()
    return out


def assert_same_episodes(kw, B, seed=11, episodes=1, policy="equilibrium"):
    """Every slot b of the vector env plays the single env's episodes from reset(seed=seed + b)."""
    venv = gym.make_vec(ENV_ID, num_envs=B, vectorization_mode="vector_entry_point", **kw)
    assert isinstance(venv, DeviationVectorEnv)
    if policy == "equilibrium":
        vpol, spol = (lambda v: v.unwrapped.equilibrium_action()), (lambda e: e.unwrapped.equilibrium_action())
    else:  # fixed open-loop action sequence, the same in each slot
        acts = np.random.default_rng(5).uniform(-1, 1, size=(kw["game"].steps + 1, kw["game"].m))

        def vpol(v):
            return np.tile(acts[v.unwrapped.k], (B, 1))

        def spol(e):
            return acts[e.unwrapped.k]
    vec = play_vector(venv, seed, vpol, episodes)
    single = CollectiveChoiceDeviationEnv(**kw)
    for b in range(B):
        eps = play_single(single, seed + b, spol, episodes)
        for (vo, vr, vi0, vi), (so, sr, si0, si) in zip(vec, eps, strict=True):
            scale = abs(si["equilibrium_cost"]) + abs(si["deviator_cost"])
            np.testing.assert_allclose(vo[:, b], so, rtol=1e-6 if vo.dtype == np.float32 else RTOL,
                                       atol=1e-6 * np.abs(so).max() if vo.dtype == np.float32 else 0)
            np.testing.assert_allclose(vr[:, b], sr, rtol=RTOL, atol=RTOL * scale)
            for ref, got in ((si0, vi0), (si, vi)):
                assert set(got) == set(ref) | {f"_{k}" for k in ref}, (sorted(got), sorted(ref))
                for key, val in ref.items():
                    assert got[f"_{key}"][b]
                    if isinstance(val, int):
                        assert got[key][b] == val, key
                    elif key == "recovery":
                        continue  # a ratio of two rounding-level numbers when the equilibrium is replayed
                    else:
                        tol = RTOL * scale if key in ("gain", "exact_gain", "ceiling_gain", "social_cost",
                                                      "control_cost", "terminal_cost") else RTOL * abs(val)
                        assert abs(got[key][b] - val) <= tol, (key, got[key][b], val)
    return venv


# ---------------------------------------------------------------------------- exactness
def test_exactness_256_episodes_against_the_single_env():
    """Acceptance: B = 256 equilibrium episodes = the single env seeded s + b (X0, deviator, rewards, paired
    costs, oracle), 1e-12 relative."""
    venv = assert_same_episodes(small(n_agents=12, observation="full"), B=256)
    venv.reset(seed=11)
    X0 = venv.unwrapped.episode_initial_states
    single = CollectiveChoiceDeviationEnv(**small(n_agents=12, observation="full"))
    for b in (0, 17, 255):
        single.reset(seed=11 + b)
        np.testing.assert_array_equal(X0[b], single.trajectories[0][0])


@pytest.mark.parametrize("observation", MODES)
def test_every_observation_mode_two_episodes(observation):
    assert_same_episodes(small(n_agents=7, observation=observation, oracle=observation != "local"), B=5,
                         episodes=2, policy="open_loop")


@pytest.mark.parametrize("initial_states", ["fixed", "resample"])
def test_fixed_and_resampled_initial_states(initial_states):
    assert_same_episodes(small("paper_three_targets", n_agents=9, initial_states=initial_states,
                               observation="target"), B=6, episodes=2)


def test_fixed_deviator_and_float64():
    assert_same_episodes(small(n_agents=5, deviator=3, dtype=np.float64, observation="mean"), B=4, episodes=2,
                         policy="open_loop")


@pytest.mark.parametrize("initial_states", ["fixed", "resample"])
def test_nonuniform_game(initial_states):
    p = nonuniform_preset("scalar_preferences")
    kw = dict(game=p.game(steps=15), population=p.population(), n_agents=8, initial_states=initial_states,
              observation="target")
    venv = assert_same_episodes(kw, B=5, episodes=2)
    assert venv.unwrapped.deviator_type.shape == (5,)


def test_nonuniform_fixed_deviator_type():
    p = nonuniform_preset("scalar_preferences")
    kw = dict(game=p.game(steps=12), population=p.population(), n_agents=6, deviator_type=1)
    venv = assert_same_episodes(kw, B=4, episodes=2, policy="open_loop")
    assert np.all(venv.unwrapped.deviator_type == 1)


def test_others_policy():
    """``others=``: a policy with rollout(game, X0) (open-loop random controls), rolled out per episode."""

    game = Game(np.eye(2), np.eye(2), [[-5.0, 0.0], [5.0, 0.0]], q=2.0, steps=12)
    kw = dict(game=game, population=Gaussian([0.0, 1.0], np.eye(2)), n_agents=6, others=OpenLoopOthers(game, 6, 0),
              action_scale=50.0, observation="target")
    assert_same_episodes(kw, B=4, episodes=2)


# ---------------------------------------------------------------------------- costs against Game.cost
def test_random_actions_rewards_are_minus_game_cost_and_gains_are_bounded():
    """Random actions: Σ rewards = −J_d of the joint N-agent trajectory (Game.cost, assembled here), the
    reported deviator_cost too, and no episode's gain exceeds its exact_gain."""
    kw = small(n_agents=6, steps=25)
    B = 64
    venv = DeviationVectorEnv(B, **kw)
    venv.reset(seed=2)
    rng = np.random.default_rng(0)
    K, m = kw["game"].steps, kw["game"].m
    xs, us, total = [venv.state], [], np.zeros(B)
    for k in range(K):
        a = rng.uniform(-1.2, 1.2, size=(B, m)) * (k % 3 != 0)  # some clipped, some zero
        us.append(np.clip(a, -1, 1) * venv.action_scale)
        _, r, term, _, info = venv.step(a)
        total += r
        xs.append(venv.state)
    assert term.all()
    Xd, Ud = np.array(xs), np.array(us)
    game, eq = venv.game, venv.equilibrium
    X0, d = venv.episode_initial_states, venv.deviator
    for b in range(0, B, 8):
        X, U = eq.rollout(X0[b])
        X[:, d[b]], U[:, d[b]] = Xd[:, b], Ud[:, b]
        J = game.cost(X, U)[d[b]]
        assert -total[b] == pytest.approx(J, rel=RTOL)
        assert info["deviator_cost"][b] == pytest.approx(J, rel=RTOL)
    scale = np.abs(info["equilibrium_cost"]) + np.abs(info["best_response_cost"])
    assert np.all(info["gain"] <= info["exact_gain"] + 1e-12 * scale)
    assert np.all(info["exact_gain"] >= 0)
    assert np.all(info["deviator_cost"] >= info["best_response_cost"] - 1e-12 * scale)


def test_best_response_actions_realize_the_best_response_cost():
    kw = small(n_agents=4, steps=20)
    B = 8
    venv = DeviationVectorEnv(B, **kw, action_scale=30.0)
    venv.reset(seed=4)
    A = venv.best_response_actions()
    assert A.shape == (20, B, kw["game"].m) and np.abs(A).max() <= 1
    for k in range(20):
        _, _, _, _, info = venv.step(A[k])
    np.testing.assert_allclose(info["deviator_cost"], info["best_response_cost"], rtol=1e-9)
    np.testing.assert_allclose(info["gain"], info["exact_gain"], rtol=1e-6,
                               atol=1e-9 * np.abs(info["equilibrium_cost"]).max())


def test_reward_scale_scales_rewards_only():
    kw = small(n_agents=5, steps=10)
    a, b = DeviationVectorEnv(3, **kw), DeviationVectorEnv(3, **kw, reward_scale=0.01)
    a.reset(seed=0)
    b.reset(seed=0)
    for _ in range(10):
        _, ra, _, _, ia = a.step(a.equilibrium_action())
        _, rb, _, _, ib = b.step(b.equilibrium_action())
        np.testing.assert_allclose(rb, 0.01 * ra, rtol=1e-14)
    np.testing.assert_array_equal(ia["deviator_cost"], ib["deviator_cost"])
    with pytest.raises(ValueError, match="reward_scale"):
        DeviationVectorEnv(2, **kw, reward_scale=0.0)


# ---------------------------------------------------------------------------- autoreset
def test_autoreset_modes():
    kw = small(n_agents=5, steps=6)
    B = 3
    nxt = DeviationVectorEnv(B, **kw)
    same = DeviationVectorEnv(B, **kw, autoreset_mode=AutoresetMode.SAME_STEP)
    off = DeviationVectorEnv(B, **kw, autoreset_mode="Disabled")
    assert nxt.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert same.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    for v in (nxt, same, off):
        v.reset(seed=9)
    zeros = np.zeros((B, kw["game"].m))
    for _ in range(6):
        o1, r1, t1, _, i1 = nxt.step(zeros)
        o2, r2, t2, _, i2 = same.step(zeros)
        off.step(zeros)
    np.testing.assert_array_equal(r1, r2)
    assert t1.all() and t2.all()
    np.testing.assert_array_equal(np.stack(i2["final_obs"]), o1)
    assert i2["_final_obs"].all()
    for key in ("deviator_cost", "gain", "exact_gain", "social_cost"):
        np.testing.assert_array_equal(i2["final_info"][key], i1[key])
    o1b, r1b, t1b, tr1b, i1b = nxt.step(zeros)  # NEXT_STEP: the autoreset step ignores the actions
    np.testing.assert_array_equal(o1b, o2)
    np.testing.assert_array_equal(r1b, 0.0)
    assert not t1b.any() and not tr1b.any()
    np.testing.assert_array_equal(i1b["deviator"], i2["deviator"])
    assert "deviator_cost" not in i1b
    with pytest.raises(RuntimeError, match="reset"):
        off.step(zeros)


# ---------------------------------------------------------------------------- bad input, memory
def test_bad_input_names_the_argument():
    kw = small(n_agents=4, steps=5)
    for bad in (0, -2, True, 1.5, "4"):
        with pytest.raises(ValueError, match="num_envs"):
            DeviationVectorEnv(bad, **kw)
    with pytest.raises(ValueError, match="num_envs"):
        gym.make_vec(ENV_ID, num_envs=0, vectorization_mode="vector_entry_point", **kw)
    venv = DeviationVectorEnv(3, **kw)
    venv.reset(seed=0)
    m = kw["game"].m
    for shape in ((3,), (3, m + 1), (2, m), (3, m, 1)):
        with pytest.raises(ValueError, match="actions must have shape"):
            venv.step(np.zeros(shape))
    for v in (np.nan, np.inf, -np.inf):
        a = np.zeros((3, m))
        a[1, 0] = v
        with pytest.raises(ValueError, match=r"actions must be finite: episodes \[1\]"):
            venv.step(a)
    with pytest.raises(ValueError, match="autoreset_mode"):
        DeviationVectorEnv(2, **kw, autoreset_mode="sometimes")
    with pytest.raises(ValueError, match="unknown reset option"):
        venv.reset(options={"deviators": 1})
    with pytest.raises(ValueError, match="options\\['deviator'\\]"):
        venv.reset(options={"deviator": [0, 1]})
    with pytest.raises(ValueError, match="seed"):
        venv.reset(seed=[1, 2])
    with pytest.raises(ValueError, match="target"):
        venv.equilibrium_action(target=5)


def test_reset_options():
    kw = small(n_agents=4, steps=5)
    venv = DeviationVectorEnv(3, **kw)
    X0 = np.random.default_rng(1).normal(size=(3, 4, 2))
    _, info = venv.reset(seed=0, options={"deviator": [2, 0, 1], "X0": X0})
    np.testing.assert_array_equal(info["deviator"], [2, 0, 1])
    np.testing.assert_array_equal(venv.episode_initial_states, X0)
    np.testing.assert_array_equal(venv.state, X0[[0, 1, 2], [2, 0, 1]])


def test_memory_4096_episodes_of_1000_agents():
    """Acceptance: B = 4096, N = 1000, K = 100 fits in < 1 GB (peak of numpy allocations, tracemalloc)."""
    kw = small(n_agents=1000, steps=100, oracle=False)
    tracemalloc.start()
    try:
        venv = DeviationVectorEnv(4096, **kw)
        venv.reset(seed=0)
        a = np.zeros((4096, kw["game"].m))
        for _ in range(3):
            venv.step(a)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 1e9, f"peak {peak / 1e9:.2f} GB"


def test_infos_match_gymnasiums_sync_vector_env():
    """Keys, ``_key`` masks and dtypes of the infos are those Gymnasium's SyncVectorEnv builds from single envs."""
    kw = small(n_agents=6, steps=8)
    B = 3
    native = gym.make_vec(ENV_ID, num_envs=B, vectorization_mode="vector_entry_point", **kw)
    sync = gym.make_vec(ENV_ID, num_envs=B, vectorization_mode="sync", **kw)
    i_n, i_s = native.reset(seed=4)[1], sync.reset(seed=4)[1]
    for _ in range(2):  # the reset infos, then two episodes' final and autoreset infos
        pairs = [(i_n, i_s)]
        for _ in range(8):
            a = native.unwrapped.equilibrium_action()
            i_n = native.step(a)[4]
            i_s = sync.step(np.stack([e.unwrapped.equilibrium_action() for e in sync.envs]))[4]
            pairs.append((i_n, i_s))
        zeros = np.zeros((B, kw["game"].m))
        i_n, i_s = native.step(zeros)[4], sync.step(zeros)[4]
        pairs.append((i_n, i_s))
        for got, ref in pairs:
            assert set(got) == set(ref)
            for key, val in ref.items():
                assert got[key].dtype == val.dtype, key
                if key.startswith("_"):
                    np.testing.assert_array_equal(got[key], val)
                elif np.issubdtype(val.dtype, np.integer):
                    np.testing.assert_array_equal(got[key], val, err_msg=key)
