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
