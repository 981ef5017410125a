"""``collective-choice learn`` end to end at tiny budgets (plumbing; nothing is expected to be learned).

The numbers are checked against independent computations: the FP row's MFG cost against
``fixed_points`` on the same X0 (recomputed here from the documented seed), and its mean ε against
the equilibrium's own ε from the oracle when FP landed.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("supersuit")

from experiments.cli import main


def test_learn_cli_end_to_end(tmp_path):
    out = tmp_path / "learn"
    code = main(["learn", "--learners", "fp,shared_ppo", "--n-agents", "4", "--seeds", "0,1", "--profile", "test",
                 "--timesteps", "256", "--steps", "10", "--interim-draws", "2", "--out", str(out)])
    assert code == 0
    rows = json.loads((out / "learn_results.json").read_text())["rows"]
    assert {(r["learner"], r["seed"]) for r in rows} == {("fp", 0), ("fp", 1), ("shared_ppo", 0), ("shared_ppo", 1)}
    assert (out / "learn_summary.md").read_text().count("\n| ") >= 3
    assert (out / "exploitability_vs_training.png").stat().st_size > 1000

    from equilibrium import Empirical, exploitability
    from equilibrium.presets import preset
    p = preset("paper_binary")
    game = p.game(steps=10)
    for r in rows:
        X0 = p.population().sample(4, np.random.default_rng(10**6 + r["seed"]))
        eqs = game.fixed_points(Empirical(X0))
        assert r["mfg_cost"] == pytest.approx(min(e.social_cost for e in eqs), rel=1e-12)
        assert r["mean_eps"] >= 0 and r["max_eps"] >= r["mean_eps"]
        assert len(r["curve"]["mean_eps"]) >= 2
        if r["learner"] == "fp" and r["landed_iteration"] is not None:
            match = [e for e in eqs if np.allclose(e.split, r["learned_split"])]
            assert any(abs(r["mean_eps"] - exploitability(game, e, X0).mean()) <= 1e-10 * r["social_cost"]
                       for e in match)
    # --resume keeps the finished rows and runs nothing new
    assert main(["learn", "--learners", "fp", "--n-agents", "4", "--seeds", "0", "--profile", "test",
                 "--steps", "10", "--interim-draws", "2", "--out", str(out), "--resume"]) == 0
    assert len(json.loads((out / "learn_results.json").read_text())["rows"]) == 4


def test_learn_mfg_reference_row(tmp_path):
    """The non-learning reference: its cost and ε are those of P0's equilibrium laws on X0."""
    out = tmp_path / "ref"
    assert main(["learn", "--learners", "mfg_p0", "--n-agents", "6", "--seeds", "3", "--steps", "10",
                 "--interim-draws", "2", "--out", str(out)]) == 0
    (row,) = json.loads((out / "learn_results.json").read_text())["rows"]
    from equilibrium import exploitability
    from equilibrium.presets import preset
    p = preset("paper_binary")
    game = p.game(steps=10)
    X0 = p.population().sample(6, np.random.default_rng(10**6 + 3))
    eq = game.fixed_points(p.population())[0]
    X, U = eq.rollout(X0)
    assert row["social_cost"] == pytest.approx(game.cost(X, U).mean(), rel=1e-12)
    assert row["mean_eps"] == pytest.approx(exploitability(game, eq, X0).mean(), rel=1e-9, abs=1e-12)


def test_learn_cli_rejects_unknown_learner(tmp_path, capsys):
    assert main(["learn", "--learners", "dqn", "--out", str(tmp_path)]) == 2


def test_learn_cli_nonuniform_residual_and_rl_fp(tmp_path):
    """Nonuniform preset: the residual shared learner and RL fictitious play run end to end on the
    evaluation population (types drawn first, then X0, from the documented seed); the MFG reference
    cost is recomputed here with ``fixed_points(Empirical(X0), agent_types=...)``."""
    out = tmp_path / "nonuniform"
    assert main(["learn", "--learners", "shared_ppo_mfg,rl_fp", "--preset", "paper_binary_preferences",
                 "--n-agents", "4", "--seeds", "0", "--profile", "test", "--timesteps", "128", "--steps", "10",
                 "--rl-iterations", "1", "--interim-draws", "2", "--out", str(out)]) == 0
    rows = json.loads((out / "learn_results.json").read_text())["rows"]
    assert [r["learner"] for r in rows] == ["shared_ppo_mfg", "rl_fp"]

    from equilibrium import Empirical
    from equilibrium.presets import preset
    p = preset("paper_binary_preferences")
    game = p.game(steps=10)
    rng = np.random.default_rng(10**6)
    types = rng.choice(game.n_types, size=4, p=game.weights)
    X0 = p.population().sample(4, rng)
    best = min(float(np.mean(e.anticipated_cost(X0, agent_types=types)))
               for e in game.fixed_points(Empirical(X0), agent_types=types))
    for r in rows:
        assert r["mfg_cost"] == pytest.approx(best, rel=1e-12)
        assert 0 <= r["mean_eps"] <= r["max_eps"] and np.isfinite(r["interim_eps"])
        assert len(r["curve"]["mean_eps"]) >= 2 and r["train_steps"] > 0


def test_learn_cli_no_social_residual(tmp_path):
    """The residual learner around the q = 0 LQR runs end to end; its row is scored against the MFG equilibria
    of its X0 (recomputed here) and its ε is exact (the policy ignores x̄)."""
    out = tmp_path / "ns"
    assert main(["learn", "--learners", "shared_ppo_no_social", "--n-agents", "3", "--seeds", "0", "--profile", "test",
                 "--timesteps", "256", "--steps", "8", "--interim-draws", "2", "--out", str(out)]) == 0
    (row,) = json.loads((out / "learn_results.json").read_text())["rows"]
    assert row["learner"] == "shared_ppo_no_social" and row["exact"]
    from equilibrium import Empirical
    from equilibrium.presets import preset
    p = preset("paper_binary")
    game = p.game(steps=8)
    X0 = p.population().sample(3, np.random.default_rng(10**6))
    assert row["mfg_cost"] == pytest.approx(min(e.social_cost for e in game.fixed_points(Empirical(X0))), rel=1e-12)
    assert 0 <= row["mean_eps"] <= row["max_eps"]


def test_learn_cli_mappo_row_is_exact(tmp_path):
    """``shared_mappo`` trains with x̄ in the env's observation (for its critic) but its policy ignores x̄:
    the row's ε is exact, labelled as such, and --resume recognizes the row."""
    out = tmp_path / "mappo"
    args = ["learn", "--learners", "shared_mappo", "--n-agents", "3", "--seeds", "0", "--profile", "test",
            "--timesteps", "256", "--steps", "8", "--interim-draws", "2", "--out", str(out)]
    assert main(args) == 0
    (row,) = json.loads((out / "learn_results.json").read_text())["rows"]
    assert row["exact"] and row["observation"] == "local (critic: x̄)"
    assert main([*args, "--resume"]) == 0
    assert len(json.loads((out / "learn_results.json").read_text())["rows"]) == 1
    # another budget is another run: --resume keeps the first row and adds the new one
    args[args.index("--timesteps") + 1] = "512"
    assert main([*args, "--resume"]) == 0
    rows = json.loads((out / "learn_results.json").read_text())["rows"]
    assert [r["budget"] for r in rows] == [256, 512]
