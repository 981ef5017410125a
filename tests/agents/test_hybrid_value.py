"""ppo_hybrid_value's model-based value features (agents.hybrid_value): causal, equal to the hindsight
oracle where the model identifies the others' split, and enough for the chooser to learn the switch."""

from __future__ import annotations

import inspect

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from agents.deviators import HYBRID_FORM, DeviationTask
from agents.hybrid_value import predicted_others_mean, value_costs, value_features
from equilibrium.oracle import deviator_ceiling

VALUE_FORM = {**HYBRID_FORM, "hybrid_value": True}


def _batch(N, B, seed, preset="paper_binary", steps=None):
    """A vector deviation env (with the oracle) reset and stepped once by the equilibrium; the observed
    quantities at k = 1 and the env."""
    from envs.deviation_vector import DeviationVectorEnv

    task = DeviationTask(n_agents=N, preset=preset, steps=steps, **VALUE_FORM)
    v = DeviationVectorEnv(B, N, **task.env_kwargs(oracle=True), autoreset_mode=AutoresetMode.DISABLED)
    _, info = v.reset(seed=seed)
    x0 = v.state
    S = np.array(v.others_sum)
    v.step(v.equilibrium_action())
    x1 = v.state
    obs = dict(x0=x0, x1=x1, xbar0=(S[0] + x0) / N, xbar1=(S[1] + x1) / N,
               eq_target=np.asarray(info["equilibrium_target"]))
    return v, info, S, obs


def _hindsight(v, S, obs, N):
    """The oracle's ceiling on the *realized* others' path (the future the features must not see)."""
    X, U = v.equilibrium.rollout(obs["x0"], choice=obs["eq_target"])
    return deviator_ceiling(v.game, X, U, S, N, commit_steps=1)


def test_value_costs_take_only_causal_inputs():
    """The feature function's whole input: the model, N and what is observed at k = 1."""
    params = set(inspect.signature(value_costs).parameters)
    assert params == {"game", "equilibrium", "n_agents", "x0", "x1", "xbar0", "xbar1", "eq_target"}


@pytest.mark.parametrize("N", [2, 5])
def test_predicted_path_and_costs_equal_the_hindsight_oracle_on_paper_binary(N):
    """paper_binary identifies the others' split from z_0, z_1: the predicted mean path is the realized
    one at every k, and the target costs equal the oracle's ceiling on the realized path."""
    v, info, S, obs = _batch(N, 32, seed=5)
    z0 = (N * obs["xbar0"] - obs["x0"]) / (N - 1)
    z1 = (N * obs["xbar1"] - obs["x1"]) / (N - 1)
    z = predicted_others_mean(v.equilibrium, z0, z1)
    scale = np.abs(S / (N - 1)).max() + 1.0
    np.testing.assert_allclose(z, S / (N - 1), rtol=0, atol=1e-9 * scale)
    costs = value_costs(v.game, v.equilibrium, n_agents=N, **obs)
    ref = _hindsight(v, S, obs, N)
    np.testing.assert_allclose(costs, ref.ceiling_target_costs, rtol=1e-9)
    np.testing.assert_allclose(costs.min(axis=1), info["ceiling_cost"], rtol=1e-9)


def test_unidentified_split_is_a_prediction_close_to_the_oracle():
    """paper_three_targets (m = 1: rank G = 1 < l − 1) gives the minimum-norm split: the predicted z_1
    is the observed one, the costs are close to (not equal to) the hindsight ones."""
    N = 5
    v, _, S, obs = _batch(N, 32, seed=2, preset="paper_three_targets")
    z0 = (N * obs["xbar0"] - obs["x0"]) / (N - 1)
    z1 = (N * obs["xbar1"] - obs["x1"]) / (N - 1)
    z = predicted_others_mean(v.equilibrium, z0, z1)
    np.testing.assert_allclose(z[:2], S[:2] / (N - 1), rtol=0, atol=1e-9 * (np.abs(S).max() + 1))
    costs = value_costs(v.game, v.equilibrium, n_agents=N, **obs)
    ref = _hindsight(v, S, obs, N).ceiling_target_costs
    np.testing.assert_allclose(costs, ref, rtol=0.02)


def test_value_features_sign_and_indicator():
    """φ_j > 0 and ι_j = 1 exactly when J^j < J^c; φ_c = ι_c = 0."""
    costs = np.array([[10.0, 9.0], [10.0, 11.0], [5.0, 4.0]])
    eq = np.array([0, 0, 1])
    f = value_features(costs, eq)
    np.testing.assert_array_equal(f[:, 2:], [[0, 1], [0, 0], [0, 0]])
    assert f[0, 1] > 0 and f[1, 1] < 0 and f[2, 0] < 0
    assert f[0, 0] == 0 and f[2, 1] == 0
    # symlog of the per-mille difference: log(1 + 1 / 0.01)
    assert f[0, 1] == pytest.approx(np.log1p(1.0 / 1e-2), rel=1e-6)


def test_single_wrapper_and_vector_env_carry_the_same_value_features():
    """The features appended by HybridTargetResidual (single env) and HybridPlanVecEnv agree."""
    from agents.hybrid_vec import HybridPlanVecEnv

    task = DeviationTask(n_agents=3, steps=30, **VALUE_FORM)
    venv = HybridPlanVecEnv(task, 3, seed=21)
    obs = venv.reset()
    single = task.make_env(oracle=False, dtype=np.float64)
    assert obs.shape[1] == single.observation_space.shape[0] == 4 * 2 + 1 + 2 * 2 + 2 * 2
    for b in range(3):
        o, _ = single.reset(seed=21 + b)
        np.testing.assert_allclose(obs[b], o, rtol=1e-5, atol=1e-5)


def test_chooser_with_value_features_learns_to_switch():
    """PPO over the target scores (the ppo_hybrid choose stage, quick hyper-parameters, 6144 decisions,
    K = 30, N = 2) learns to switch where the hindsight ceiling switches and to stay elsewhere. (Measured
    without the value features, the same recipe takes 55 % of those switches: the bar of 80 % fails.)"""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from agents._sb3 import configure_torch
    from agents.hybrid_train import HybridModel
    from agents.hybrid_vec import HybridPlanVecEnv
    from agents.profiles import profile

    configure_torch(1)
    N = 2
    task = DeviationTask(n_agents=N, steps=30, **VALUE_FORM)
    kw = dict(profile("quick").kwargs("ppo_hybrid"))
    for k in ("choose_fraction", "choose_log_std_init", "score_log_std_init", "score_explore_fraction",
              "score_end_log_std"):
        kw.pop(k, None)
    vn = VecNormalize(HybridPlanVecEnv(task, 64, 0, mode="choose"), norm_obs=True, norm_reward=True)
    model = PPO("MlpPolicy", vn, seed=0, device="cpu", policy_kwargs={**kw.pop("policy_kwargs", {}),
                                                                        "log_std_init": -1.0}, **kw)
    model.learn(6144)
    vn.training = False
    chooser = HybridModel(model, vn, None, None, n=2, l=2, stay_bias=0.5)
    ev = HybridPlanVecEnv(task, 400, 10**6, mode="choose")
    obs = ev.reset()
    _, target = chooser.choose(obs)
    v = ev.venv
    x0 = v.episode_initial_states[np.arange(400), v.deviator]
    X, U = v.equilibrium.rollout(x0, choice=ev._eq_target)
    best = deviator_ceiling(v.game, X, U, np.array(v.others_sum), N).ceiling_target  # hindsight answer
    switch = best != ev._eq_target
    assert 20 <= switch.sum() <= 380  # the instance has switches to learn
    assert np.mean(target[switch] == best[switch]) >= 0.8
    assert np.mean(target[~switch] != ev._eq_target[~switch]) <= 0.05


def test_corrector_reward_is_the_gain_over_the_uncorrected_chosen_law():
    """ppo_hybrid_value's correct stage: reward = J(j, 0) − J(j, a), each from the single wrapper's own
    episode (same seed) played with zero and with the given corrections towards the same target j."""
    from agents.hybrid_vec import HybridPlanVecEnv

    task = DeviationTask(n_agents=3, steps=30, **VALUE_FORM)
    B = 3
    venv = HybridPlanVecEnv(task, B, seed=4, mode="correct", chooser=lambda obs: np.array([1, 0, 1]))
    venv.reset()
    a = np.random.default_rng(0).uniform(-1, 1, size=(B, *venv.action_space.shape))
    venv.step_async(a)
    _, rewards, _, _ = venv.step_wait()
    single = task.make_env(oracle=False, dtype=np.float64)
    for b, j in enumerate([1, 0, 1]):
        gains = []
        for corr in (np.zeros(a.shape[1]), a[b]):
            single.reset(seed=4 + b)
            scores = np.full(2, -1.0)
            scores[j] = 1.0
            _, _, done, _, info = single.step(np.concatenate([scores, corr]))
            assert done and info["option"] == j
            gains.append(info["gain"])
        assert rewards[b] == pytest.approx(gains[1] - gains[0], rel=1e-4, abs=1e-6 * info["equilibrium_cost"])
