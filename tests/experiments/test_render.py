"""``collective-choice render``: GIF animations of collective_choice_v0 episodes."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest

from experiments import cli
from experiments.render import POLICIES, render_episode


def read_gif(path) -> np.ndarray:
    return iio.imread(path, index=None, plugin="pillow")


@pytest.mark.parametrize("policy", POLICIES)
def test_render_command_writes_gif_with_one_frame_per_step(tmp_path, policy, capsys):
    out = tmp_path / f"{policy}.gif"
    steps = 6
    code = cli.main(["render", "--preset", "scalar_binary", "--n-agents", "12", "--seed", "3",
                     "--out", str(out), "--policy", policy, "--steps", str(steps), "--fps", "5"])
    assert code == 0
    assert out.is_file() and out.stat().st_size > 0
    frames = read_gif(out)
    assert frames.shape[0] == steps + 1  # the initial state, then one frame per step
    assert frames.ndim == 4 and frames.shape[-1] in (3, 4)
    assert len({f.tobytes() for f in frames}) == steps + 1  # every frame differs (time advances)
    assert f"{steps + 1} frames" in capsys.readouterr().out


def test_known_setting_two_dimensional_game_and_returned_frames(tmp_path):
    out = tmp_path / "known.gif"
    frames = render_episode("paper_binary", 8, 1, out, policy="mfg", setting="known", steps=4)
    assert len(frames) == 5 and frames[0].dtype == np.uint8
    gif = read_gif(out)
    assert gif.shape[0] == 5
    # the GIF holds the returned frames (GIF quantizes colours: compare loosely)
    diff = np.abs(gif[2][..., :3].astype(int) - frames[2].astype(int))
    assert diff.mean() < 10


def test_bad_render_arguments_are_reported(tmp_path, capsys):
    with pytest.raises(ValueError, match="setting"):
        render_episode("scalar_binary", 5, 0, tmp_path / "x.gif", setting="knwn")
    with pytest.raises(ValueError, match="fps"):
        render_episode("scalar_binary", 5, 0, tmp_path / "x.gif", fps=0)
    assert cli.main(["render", "--preset", "scalar_binary", "--n-agents", "5", "--steps", "2",
                     "--out", str(tmp_path / "x.txt")]) == 2
    assert "gif" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["render", "--preset", "nope", "--out", str(tmp_path / "y.gif")])
