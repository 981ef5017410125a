"""The native SB3 routes (agents.vector) against the standard routes they replace, seed for seed.

Independent references: the DummyVecEnv of Monitor-wrapped single deviation envs with the single-env
learner wrappers (agents.deviators), and SuperSuit's PettingZoo → SB3 route over ``collective_choice_v0``
(agents.shared), both kept as tested fallbacks.
"""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from agents.deviators import DeviationTask, make_vec_env, train_deviator
from agents.shared import SharedTask, make_shared_vec_env
from agents.vector import DeviationSB3VecEnv, SharedSB3VecEnv, native_supported, split_infos
from envs.deviation_vector import DeviationVectorEnv


def assert_same_route(a, b, steps: int, rtol: float, exact: bool = False):
    """Same observations, rewards, dones, terminal observations and monitor returns for the same actions."""
    close = np.testing.assert_array_equal if exact else (
        lambda x, y: np.testing.assert_allclose(x, y, rtol=rtol, atol=rtol * max(1.0, float(np.abs(y).max()))))
    close(a.reset(), b.reset())
    ends = 0
    for _ in range(steps):
        act = np.stack([a.action_space.sample() for _ in range(a.num_envs)])
        oa, ra, da, ia = a.step(act)
        ob, rb, db, ib = b.step(act)
        close(oa, ob)
        close(ra, rb)
        np.testing.assert_array_equal(da, db)
        if da.any():
            ends += 1
            for i in np.flatnonzero(da)[:3]:
                close(ia[i]["terminal_observation"], ib[i]["terminal_observation"])
                if "episode" in ib[i]:
                    assert ia[i]["episode"]["r"] == pytest.approx(ib[i]["episode"]["r"], rel=1e-6)
                    assert ia[i]["episode"]["l"] == ib[i]["episode"]["l"]
    assert ends >= 2


@pytest.mark.parametrize("form", [
    dict(),  # the default task: closed-loop residual + potential shaping
    dict(residual="nominal", features=True),
    dict(residual="feedback", shaping=False, initial_states="fixed", observation="paper"),
    dict(residual=None, shaping=False, observation="local"),
    dict(residual=None, shaping=False, target_options=True),
])
def test_native_deviation_route_equals_the_dummy_route(form):
    task = DeviationTask(n_agents=5, steps=8, **form)
    assert native_supported(task)
    native = make_vec_env(task, 3, seed=7, normalize=False)
    dummy = make_vec_env(task, 3, seed=7, normalize=False, vectorization="dummy")
    assert native.observation_space == dummy.observation_space
    assert native.action_space == dummy.action_space
    steps = 4 if task.target_options else 20
    native.action_space.seed(0)
    assert_same_route(native, dummy, steps, rtol=1e-5)


def test_native_route_reward_scale_after_the_monitor():
    task = DeviationTask(n_agents=4, steps=6, shaping=False)
    a = make_vec_env(task, 2, seed=1, normalize=False, reward_scale=0.01)
    b = make_vec_env(task, 2, seed=1, normalize=False, reward_scale=0.01, vectorization="dummy")
    assert_same_route(a, b, 12, rtol=1e-5)


@pytest.mark.parametrize("task", [SharedTask(n_agents=4, steps=8),
                                  SharedTask(n_agents=3, steps=6, shaping="mfg", observation="mean"),
                                  SharedTask(n_agents=3, steps=5, shaping=None, action_scale=None),
                                  SharedTask(n_agents=1, steps=4),
                                  SharedTask(n_agents=100, steps=6, observation="mean")])
def test_native_shared_route_equals_supersuit(task):
    """Bit for bit, also where the copies' means and the potentials are reductions over 100 rows (N = 100)
    and where a copy has one row (N = 1: the native adapter evaluates E rows where SuperSuit evaluates one)."""
    native = make_shared_vec_env(task, 2, seed=3, normalize=False)
    ss = make_shared_vec_env(task, 2, seed=3, normalize=False, vectorization="supersuit")
    assert native.num_envs == ss.num_envs == 2 * task.n_agents
    assert native.observation_space == ss.observation_space and native.action_space == ss.action_space
    native.action_space.seed(0)
    assert_same_route(native, ss, 3 * (task.steps or 100), rtol=0, exact=True)


def test_shared_adapter_exposes_costs_as_arrays():
    venv = SharedSB3VecEnv(SharedTask(n_agents=3, steps=4, shaping=None), n_copies=2)
    venv.seed(0)
    venv.reset()
    _, r, _, infos = venv.step(np.zeros((6, 2), dtype=np.float32))
    assert infos == [{}] * 6
    parts = venv.last_step
    np.testing.assert_allclose(-(parts["social"] + parts["control"] + parts["terminal"]), r, rtol=1e-6)
    with pytest.raises(ValueError, match="n_copies"):
        SharedSB3VecEnv(SharedTask(n_agents=3), n_copies=0)


def test_shared_adapter_refuses_wrappers_it_does_not_reproduce():
    from pettingzoo.utils import BaseParallelWrapper

    from agents.vector import NotVectorizedError

    class Other(BaseParallelWrapper):
        pass

    class Task(SharedTask):
        def make_env(self, scaled=True, **kw):
            return Other(super().make_env(scaled, **kw))

    task = Task(n_agents=3, steps=4)
    with pytest.raises(NotVectorizedError, match="Other"):
        SharedSB3VecEnv(task, 1)
    venv = make_shared_vec_env(task, 1, normalize=False)  # falls back to SuperSuit
    assert not isinstance(venv.venv, SharedSB3VecEnv)


def test_shared_adapter_action_map_protocol():
    """A wrapper declaring ``array_form = {"actions": f}`` is reproduced row for row (here: a residual around
    the population mean, which needs each copy's own states)."""
    from agents.shared import ScaledActions

    class AroundMean(ScaledActions):
        def _map(self, k, X, a, *, agent_types=None):
            return self.bound * np.clip(0.1 * (X.mean(axis=0) - X) / self.bound + np.clip(a, -1, 1), -1, 1)

        @property
        def array_form(self):
            return {"actions": self._map}

        def step(self, actions):
            base = self.env.unwrapped
            names = base.possible_agents
            A = np.stack([np.asarray(actions[n], dtype=np.float64) for n in names])
            U = self._map(base.core.k, np.asarray(base.states), A)
            return self.env.step(dict(zip(names, U, strict=True)))

    class Task(SharedTask):
        def make_env(self, scaled=True, **kw):
            env = super().make_env(scaled=False, **kw)
            return AroundMean(env, self.action_scale) if scaled else env

    task = Task(n_agents=4, steps=6, shaping=None)
    native = make_shared_vec_env(task, 2, seed=1, normalize=False)
    assert isinstance(native.venv, SharedSB3VecEnv)
    ss = make_shared_vec_env(task, 2, seed=1, normalize=False, vectorization="supersuit")
    native.action_space.seed(0)
    assert_same_route(native, ss, 14, rtol=0, exact=True)


def test_deviation_adapter_contract():
    task = DeviationTask(n_agents=4, steps=5, residual=None, shaping=False)
    with pytest.raises(ValueError, match="DISABLED"):
        DeviationSB3VecEnv(DeviationVectorEnv(2, task.n_agents, **task.env_kwargs(oracle=False)))
    venv = DeviationSB3VecEnv(DeviationVectorEnv(2, task.n_agents, autoreset_mode=AutoresetMode.DISABLED,
                                                 **task.env_kwargs()))
    venv.seed(11)
    venv.reset()
    assert venv.reset_infos[1]["deviator"] in range(4) and "exact_gain" in venv.reset_infos[1]
    for _ in range(5):
        _, _, done, infos = venv.step(np.zeros((2, 2), dtype=np.float32))
    assert done.all()
    assert {"terminal_observation", "deviator_cost", "exact_gain", "gain"} <= set(infos[0])
    assert infos[0]["TimeLimit.truncated"] is False
    assert venv.get_attr("unwrapped")[0].game.steps == 5
    with pytest.raises(ValueError, match="vectorization"):
        make_vec_env(task, 2, None, vectorization="subproc")


def test_split_infos_masks():
    info = {"a": np.array([1.0, 2.0, 3.0]), "_a": np.array([True, False, True]),
            "f": {"x": np.array([4, 5, 6]), "_x": np.ones(3, bool)}, "_f": np.array([False, True, False])}
    out = split_infos(info, 3)
    assert out == [{"a": 1.0}, {"f": {"x": 5}}, {"a": 3.0}]


def test_ppo_trains_on_the_native_route():
    """End to end: the default route of train_deviator is the native one, and PPO runs on it."""
    task = DeviationTask(n_agents=4, steps=10)
    dev = train_deviator(task, "ppo", "test", seed=0, timesteps=256)
    inner = dev.vecnorm
    while not isinstance(inner, DeviationSB3VecEnv):
        inner = inner.venv  # VecNormalize → VecMonitor → the adapter (AttributeError if absent)
    assert dev.timesteps >= 256


def test_array_vec_monitor_equals_vec_monitor(tmp_path):
    """ArrayVecMonitor against SB3's VecMonitor on the same episodes: sub-envs ending at different steps (CartPole
    under DummyVecEnv), info_keywords and the monitor file; and it is a VecMonitor for SB3's checks."""
    import csv

    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, is_vecenv_wrapped

    from agents.vector import ArrayVecMonitor

    class Tagged(gym.Wrapper):
        def step(self, action):
            obs, r, term, trunc, info = self.env.step(action)
            return obs, r, term, trunc, {**info, "tag": float(obs[0])}

    def venv():
        return DummyVecEnv([lambda: Tagged(gym.make("CartPole-v1")) for _ in range(5)])

    a = ArrayVecMonitor(venv(), filename=str(tmp_path / "a"), info_keywords=("tag",))
    b = VecMonitor(venv(), filename=str(tmp_path / "b"), info_keywords=("tag",))
    assert is_vecenv_wrapped(a, VecMonitor)
    a.seed(4)
    b.seed(4)
    np.testing.assert_array_equal(a.reset(), b.reset())
    rng = np.random.default_rng(0)
    partial = 0
    for _ in range(120):
        act = rng.integers(0, 2, size=5)
        oa, ra, da, ia = a.step(act)
        ob, rb, db, ib = b.step(act)
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_array_equal(ra, rb)
        np.testing.assert_array_equal(da, db)
        partial += bool(da.any() and not da.all())
        for x, y in zip(ia, ib, strict=True):
            assert set(x) == set(y)
            if "episode" in y:
                ex, ey = x.pop("episode"), y.pop("episode")
                assert (ex["r"], ex["l"], ex["tag"]) == (ey["r"], ey["l"], ey["tag"])
                assert type(ex["r"]) is type(ey["r"]) and abs(ex["t"] - ey["t"]) < 1.0
            np.testing.assert_equal(x, y)
        np.testing.assert_array_equal(a.episode_returns, b.episode_returns)
        np.testing.assert_array_equal(a.episode_lengths, b.episode_lengths)
    assert partial >= 3 and a.episode_count == b.episode_count >= 5
    a.close()
    b.close()
    rows = [[{k: v for k, v in r.items() if k != "t"} for r in csv.DictReader(open(p).readlines()[1:])]
            for p in (tmp_path / "a.monitor.csv", tmp_path / "b.monitor.csv")]
    assert rows[0] == rows[1] and len(rows[0]) == a.episode_count
