"""collective_choice_v0 rendering (rgb_array / human, n = 1, 2, 3) and save_episode."""

from __future__ import annotations

import numpy as np
import pytest

from envs import collective_choice_v0 as cc
from envs.collective_choice import save_episode
from equilibrium import Game, Gaussian
from equilibrium.presets import preset


def _frames_differ(a, b) -> bool:
    return a.shape == b.shape and np.any(a != b)


@pytest.mark.parametrize("name", ["scalar_binary", "paper_binary"])
def test_rgb_array_frames(name):
    p = preset(name)
    game = p.game(steps=5)
    eq = game.fixed_points(p.population())[0]
    env = cc.parallel_env(game=game, population=p.population(), n_agents=30, render_mode="rgb_array",
                          equilibrium=eq)
    env.reset(seed=0)
    f0 = env.render()
    assert f0.dtype == np.uint8 and f0.ndim == 3 and f0.shape[2] == 3 and f0.shape[0] > 100
    assert len(np.unique(f0.reshape(-1, 3), axis=0)) > 5  # something was drawn
    env.step(env.equilibrium_actions())
    f1 = env.render()
    assert _frames_differ(f0, f1)  # agents moved
    env.close()


def test_rgb_array_three_dimensional_state_and_subsampling():
    game = Game(A=np.zeros((3, 3)), B=np.eye(3), targets=[[-5.0, 0, 0], [5.0, 0, 0]], steps=4)
    env = cc.parallel_env(game=game, population=Gaussian(np.zeros(3), np.eye(3)), n_agents=50,
                          render_mode="rgb_array", render_max_agents=10)
    env.reset(seed=0)
    assert len(env.render()) > 0
    assert env._renderer.idx.shape == (10,)
    env.step({a: np.ones(3) for a in env.agents})
    assert env.render().dtype == np.uint8


def test_human_mode_returns_none_and_renders_on_step():
    env = cc.parallel_env(n_agents=10, render_mode="human", game=preset("scalar_binary").game(steps=3),
                          population=preset("scalar_binary").population())
    env.reset(seed=0)
    assert env.render() is None
    env.step({a: np.zeros(1) for a in env.agents})
    assert env._renderer is not None and env._renderer.fig is not None
    env.close()
    assert env._renderer is None


def test_render_without_mode_warns_and_before_reset_raises():
    env = cc.parallel_env(n_agents=3)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None
    env2 = cc.parallel_env(n_agents=3, render_mode="rgb_array")
    with pytest.raises(RuntimeError, match="before reset"):
        env2.render()


def test_save_episode_gif_from_env_and_from_frames(tmp_path):
    import imageio.v3 as iio

    p = preset("paper_binary")
    game = p.game(steps=4)
    eq = game.fixed_points(p.population())[0]
    env = cc.parallel_env(game=game, population=p.population(), n_agents=20, render_mode="rgb_array",
                          equilibrium=eq)
    path = tmp_path / "episode.gif"
    frames = save_episode(env, path, policy="equilibrium", seed=1)
    assert len(frames) == game.steps + 1
    back = iio.imread(path, index=None)
    assert back.shape[0] == len(frames) and back.shape[1:3] == frames[0].shape[:2]
    # random policy and a callable policy
    frames_r = save_episode(env, tmp_path / "random.gif", seed=2)
    assert len(frames_r) == game.steps + 1
    frames_c = save_episode(env, tmp_path / "zero.gif", policy=lambda obs: {a: np.zeros(2) for a in obs})
    assert len(frames_c) == game.steps + 1
    # from a list of frames
    out = save_episode(frames[:3], tmp_path / "three.gif", fps=5)
    assert iio.imread(tmp_path / "three.gif", index=None).shape[0] == len(out) == 3


def test_save_episode_errors(tmp_path):
    env = cc.parallel_env(n_agents=3)
    with pytest.raises(ValueError, match="rgb_array"):
        save_episode(env, tmp_path / "x.gif")
    frame = np.zeros((10, 10, 3), np.uint8)
    with pytest.raises(ValueError, match=r".gif or .mp4"):
        save_episode([frame], tmp_path / "x.png")
    with pytest.raises(ValueError, match="frame 1"):
        save_episode([frame, np.zeros((10, 10), np.uint8)], tmp_path / "x.gif")
    with pytest.raises(ValueError, match="no frames"):
        save_episode([], tmp_path / "x.gif")


def test_save_episode_mp4_works_or_explains(tmp_path):
    frame = np.zeros((16, 16, 3), np.uint8)
    try:
        save_episode([frame, frame + 50], tmp_path / "x.mp4")
    except RuntimeError as exc:
        assert "imageio-ffmpeg" in str(exc)
    else:
        assert (tmp_path / "x.mp4").stat().st_size > 0
