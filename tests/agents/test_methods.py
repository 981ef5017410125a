"""Tests of the RL method registry (agents.methods) and the CLI layer (agents.train)."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from agents import methods
from agents.deviators import DeviationTask, Deviator, evaluate_deviator
from agents.profiles import PROFILES
from agents.train import RLExperiment, add_dataclass_arguments, dataclass_from_args


def test_every_method_resolves_in_every_profile():
    for name, m in methods.METHODS.items():
        task = m.task(DeviationTask(n_agents=3))  # the form is a valid task (its __post_init__ checks it)
        assert m.algo in ("ppo", "sac", "td3")
        for prof in PROFILES:
            r = m.recipe(prof, DeviationTask(n_agents=3))
            json.dumps(r)  # JSON-friendly
            assert r["method"] == name and r["task"]["n_agents"] == 3
            assert r["timesteps"] == PROFILES[prof].timesteps[r["budget_key"]]
        assert task.hybrid == ("_hybrid" in name)  # <algo>_hybrid, <algo>_hybrid_<variant>
        assert task.hybrid_value == name.endswith("_hybrid_value")


def test_names_mean_one_thing_everywhere():
    from agents import rl_table
    from experiments.epsilon_study import RL_METHODS

    assert rl_table.METHODS is methods.METHODS
    assert set(RL_METHODS) == set(methods.METHODS)
    with pytest.raises(ValueError, match="renamed"):
        methods.method("ppo")
    with pytest.raises(ValueError, match="known"):
        methods.method("nope")


def test_cli_flags_are_the_dataclass_fields():
    ap = argparse.ArgumentParser()
    add_dataclass_arguments(ap, RLExperiment)
    exp = dataclass_from_args(RLExperiment, ap.parse_args(["--method", "ppo_options", "--n-agents", "5",
                                                           "--setting", "known", "--progress"]))
    assert exp == RLExperiment(method="ppo_options", n_agents=5, setting="known", progress=True)
    assert dataclass_from_args(RLExperiment, ap.parse_args([])) == RLExperiment()
    with pytest.raises(ValueError, match="setting"):
        RLExperiment(setting="nope")
    with pytest.raises(ValueError, match="unknown RL method"):
        RLExperiment(method="nope")


@pytest.mark.parametrize("name", ["ppo_hybrid", "ppo_hybrid_value"])
def test_saved_deviator_records_its_full_recipe(tmp_path, name):
    dev = methods.train_method(name, DeviationTask(n_agents=2, steps=20), "test", seed=0)
    assert dev.method == name
    assert dev.recipe["algo_kwargs"] == PROFILES["test"].kwargs("ppo_hybrid")
    dev.save(tmp_path / "d")
    meta = json.loads((tmp_path / "d" / "meta.json").read_text())
    assert meta["method"] == name and meta["recipe"]["algo_kwargs"]["n_steps"] == 4
    assert meta["task"]["hybrid_value"] == (name == "ppo_hybrid_value")
    back = Deviator.load(tmp_path / "d")
    env = dev.task.make_env()
    obs, _ = env.reset(seed=5)
    np.testing.assert_array_equal(back.predict(obs)[0], dev.predict(obs)[0])
    a = evaluate_deviator(dev, n_episodes=3, eval_seed=7)
    b = evaluate_deviator(back, n_episodes=3, eval_seed=7)
    np.testing.assert_array_equal(a.deviator_cost, b.deviator_cost)
    assert np.all(np.isfinite(a.ceiling_gain)) and np.all(a.ceiling_gain <= a.exact_gain + 1e-9)
