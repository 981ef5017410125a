"""The table script runs end to end on a tiny budget and its Markdown carries the paired fields."""

from __future__ import annotations

import json

from agents import rl_table


def test_rl_table_tiny(tmp_path):
    out, js = tmp_path / "t.md", tmp_path / "t.json"
    rc = rl_table.main(["--profile", "test", "--n-agents", "2", "--methods", "ppo_residual", "--eval-episodes", "4",
                        "--out", str(out), "--json", str(js)])
    assert rc == 0
    text = out.read_text()
    assert "exact mean ε" in text and "ppo_residual" in text and "no-social" in text
    res = json.loads(js.read_text())
    row = res["rows"][0]
    assert row["n_agents"] == 2
    s = row["methods"]["ppo_residual"]
    for key in ("gain_mean", "gain_ci_low", "gain_ci_high", "recovery", "timesteps", "wall_time"):
        assert key in s
    assert s["exact_gain_mean"] == row["exact"]["mean"]  # the same evaluation episodes (paired)
    # keeping the equilibrium target can only gain less than the unconstrained best response
    assert -1e-9 <= row["exact"]["same_target"] <= row["exact"]["mean"] + 1e-9


def test_rl_table_resumes_and_merges(tmp_path, capsys):
    import pytest

    js = tmp_path / "a.json"
    base = ["--profile", "test", "--eval-episodes", "3", "--json", str(js)]
    assert rl_table.main([*base, "--n-agents", "2", "--methods", "ppo_options"]) == 0
    first = json.loads(js.read_text())["rows"][0]
    with pytest.raises(SystemExit):  # an existing results file is not overwritten by accident
        rl_table.main([*base, "--n-agents", "2", "--methods", "ppo_options"])
    assert "--resume" in capsys.readouterr().err
    # resume: the finished deviator is kept as it was, the new one is added
    assert rl_table.main([*base, "--resume", "--n-agents", "2", "--methods", "ppo_options", "ppo_residual"]) == 0
    again = json.loads(js.read_text())["rows"][0]
    assert again["methods"]["ppo_options"] == first["methods"]["ppo_options"]
    assert set(again["methods"]) == {"ppo_options", "ppo_residual"}
    # the options learner's row carries decisions and env steps; the ceiling row is there
    s = again["methods"]["ppo_options"]
    assert s["env_steps"] == s["timesteps"] * 100
    assert 0.0 <= again["exact"]["switching_ceiling"]["gain"] <= again["exact"]["mean"] + 1e-9
    # another N in another file, then merged
    js3 = tmp_path / "b.json"
    assert rl_table.main(["--profile", "test", "--eval-episodes", "3", "--json", str(js3), "--n-agents", "3",
                          "--methods", "ppo_options"]) == 0
    out, merged = tmp_path / "m.md", tmp_path / "m.json"
    assert rl_table.main(["--from-json", str(js), str(js3), "--out", str(out), "--json", str(merged)]) == 0
    rows = json.loads(merged.read_text())["rows"]
    assert [r["n_agents"] for r in rows] == [2, 3]
    text = out.read_text()
    assert "switching ceiling" in text and "decisions" in text
    # a checkpoint from other settings is refused
    with pytest.raises(ValueError, match="another run"):
        rl_table.run((2,), ("ppo_options",), "test", seed=1, eval_episodes=3, checkpoint=js)
