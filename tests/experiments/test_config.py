"""Config files: generic validation by type hints, TOML/YAML round trips, presets, CLI overrides."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from experiments import cli
from experiments.config import (
    ConfigError,
    dumps_toml,
    from_mapping,
    load_config,
    load_mapping,
    preset_names,
    save_config,
)
from experiments.epsilon_study import EpsilonStudyConfig

REPO = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Inner:
    rate: float = field(default=0.5, metadata={"range": (0.0, 1.0)})
    name: str = "a"


@dataclass(frozen=True)
class Outer:
    count: int = field(metadata={"range": (1, 10)})
    inner: Inner = Inner()
    mode: Literal["x", "y"] = "x"
    sizes: tuple[int, ...] = field(default=(1,), metadata={"range": (1, None), "min_items": 1})
    pair: tuple[int, float] = (0, 0.0)
    tags: list[str] = field(default_factory=list)
    extra: dict[str, int] = field(default_factory=dict)
    maybe: int | None = None
    flag: bool = False

    def __post_init__(self):
        if self.mode == "y" and self.count > 5:
            raise ValueError("count: must be <= 5 in mode 'y'")


def errors_of(mapping, cls=Outer) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        from_mapping(cls, mapping, where="test.toml")
    return info.value


# --- generic validation --------------------------------------------------------------------------


def test_valid_mapping_converts_every_kind_of_hint():
    cfg = from_mapping(
        Outer,
        {
            "count": 3,
            "inner": {"rate": 1, "name": "b"},
            "mode": "y",
            "sizes": [2, 3],
            "pair": [1, 2],
            "tags": ["p"],
            "extra": {"k": 4},
            "maybe": None,
            "flag": True,
        },
    )
    assert cfg == Outer(3, Inner(1.0, "b"), "y", (2, 3), (1, 2.0), ["p"], {"k": 4}, None, True)
    assert isinstance(cfg.inner.rate, float) and isinstance(cfg.pair[1], float)
    assert isinstance(cfg.sizes, tuple)


def test_unknown_key_names_key_suggests_closest_and_lists_allowed():
    err = errors_of({"count": 1, "sizez": [1]})
    msg = str(err)
    assert "test.toml" in msg and "sizez" in msg and "did you mean 'sizes'" in msg
    for allowed in ("count", "inner", "mode", "sizes", "flag"):
        assert allowed in msg
    assert err.keys == ["sizez"]


def test_unknown_key_in_nested_table_has_dotted_location():
    err = errors_of({"count": 1, "inner": {"rat": 0.1}})
    assert err.keys == ["inner.rat"]
    assert "did you mean 'rate'" in str(err)


@pytest.mark.parametrize(
    ("mapping", "key", "expected", "given"),
    [
        ({"count": "3"}, "count", "expected int", "'3' (str)"),
        ({"count": True}, "count", "expected int", "True (bool)"),
        ({"count": 2.0}, "count", "expected int", "2.0 (float)"),
        ({"count": 1, "flag": 1}, "flag", "expected bool", "1 (int)"),
        ({"count": 1, "sizes": 3}, "sizes", "expected tuple[int, ...]", "3 (int)"),
        ({"count": 1, "sizes": [1, "2"]}, "sizes[1]", "expected int", "'2' (str)"),
        ({"count": 1, "pair": [1]}, "pair", "of length 2", "length 1"),
        ({"count": 1, "mode": "z"}, "mode", "expected one of 'x' | 'y'", "'z' (str)"),
        ({"count": 1, "inner": 3}, "inner", "expected Inner", "3 (int)"),
        ({"count": 1, "inner": {"rate": "hi"}}, "inner.rate", "expected float", "'hi'"),
        ({"count": 1, "maybe": "no"}, "maybe", "expected int | None", "'no' (str)"),
        ({"count": 1, "extra": {"k": 1.5}}, "extra.k", "expected int", "1.5 (float)"),
    ],
)
def test_wrong_type_names_key_expected_type_and_given_value(mapping, key, expected, given):
    err = errors_of(mapping)
    assert err.keys == [key]
    (line,) = err.errors
    assert line.startswith(f"test.toml: {key}: ")
    assert expected in line and given in line


@pytest.mark.parametrize(
    ("mapping", "key"),
    [
        ({"count": 0}, "count"),
        ({"count": 11}, "count"),
        ({"count": 1, "inner": {"rate": 1.5}}, "inner.rate"),
        ({"count": 1, "sizes": [3, 0]}, "sizes[1]"),
        ({"count": 1, "sizes": []}, "sizes"),
    ],
)
def test_bad_range_names_key(mapping, key):
    err = errors_of(mapping)
    assert err.keys == [key]
    assert "range" in str(err) or "at least 1 item" in str(err)


def test_range_bounds_are_inclusive():
    assert from_mapping(Outer, {"count": 10, "inner": {"rate": 0.0}}).count == 10


def test_missing_required_key_and_all_problems_reported_together():
    err = errors_of({"mode": "q", "flag": "yes"})
    assert sorted(err.keys) == ["count", "flag", "mode"]
    assert "missing required key" in str(err) and "3 problem(s)" in str(err)


def test_post_init_errors_are_reported_with_location():
    err = errors_of({"count": 7, "mode": "y"})
    assert "test.toml" in str(err) and "count: must be <= 5" in str(err)


def test_config_error_is_value_and_type_error():
    with pytest.raises(ValueError):
        from_mapping(Outer, {"count": 0})
    with pytest.raises(TypeError):
        from_mapping(Outer, {"count": "a"})


def test_non_mapping_and_non_dataclass_inputs():
    with pytest.raises(ConfigError, match="expected a table"):
        from_mapping(Outer, ["count", 1])
    with pytest.raises(TypeError, match="dataclass type"):
        from_mapping(dict, {})


# --- EpsilonStudyConfig ----------------------------------------------------------------------------


def test_epsilon_config_validation_names_keys():
    base = {"preset": "scalar_binary"}
    cases = {
        "n_agents": {"n_agents": [1, 10]},
        "settings": {"settings": ["known", "distrib"]},
        "rl_profile": {"rl_profile": "fast"},
        "backend": {"backend": "slurm"},
        "workers": {"workers": 0},
    }
    for key, bad in cases.items():
        with pytest.raises(ConfigError) as info:
            from_mapping(EpsilonStudyConfig, {**base, **bad}, where="eps.toml")
        assert any(k.startswith(key) for k in info.value.keys), (key, str(info.value))
    with pytest.raises(ConfigError, match="did you mean 'distribution'"):
        from_mapping(EpsilonStudyConfig, {**base, "settings": ["distributon"]})
    with pytest.raises(ConfigError, match="duplicate"):
        from_mapping(EpsilonStudyConfig, {**base, "n_agents": [10, 10]})


def test_epsilon_config_seed_forms():
    a = from_mapping(EpsilonStudyConfig, {"preset": "p", "n_seeds": 3, "base_seed": 5})
    b = from_mapping(EpsilonStudyConfig, {"preset": "p", "seeds": [5, 6, 7]})
    assert a == b and a.seeds == (5, 6, 7)
    assert from_mapping(EpsilonStudyConfig, {"preset": "p"}).seeds == (0,)
    with pytest.raises(ConfigError, match="inconsistent"):
        from_mapping(EpsilonStudyConfig, {"preset": "p", "n_seeds": 2, "seeds": [4]})


def test_epsilon_tasks_cover_the_grid_once():
    cfg = EpsilonStudyConfig(
        preset="p", n_agents=(10, 20), seeds=(0, 1, 2), settings=("known",), methods=("a", "b")
    )
    tasks = cfg.tasks()
    combos = {(t["n_agents"], t["setting"], t["method"], t.seed) for t in tasks}
    assert len(tasks) == len(combos) == 2 * 3 * 1 * 2
    assert len({t.task_id for t in tasks}) == len(tasks)
    assert all(t["preset"] == "p" and t["rl_profile"] == "quick" for t in tasks)


# --- files and presets ---------------------------------------------------------------------------

configs = st.builds(
    EpsilonStudyConfig,
    preset=st.text("abcdefghij_", min_size=1, max_size=12),
    n_agents=st.lists(st.integers(2, 10**6), min_size=1, max_size=5, unique=True).map(tuple),
    seeds=st.lists(st.integers(0, 2**40), min_size=1, max_size=5, unique=True).map(tuple),
    settings=st.sampled_from([("known",), ("distribution",), ("known", "distribution")]),
    methods=st.lists(st.sampled_from(["exact", "ppo", "sac", "td3", "ppo_options"]), min_size=1, unique=True).map(
        tuple
    ),
    rl_profile=st.sampled_from(["quick", "full"]),
    backend=st.sampled_from(["local", "ray"]),
    workers=st.integers(1, 64),
    out=st.text(min_size=1, max_size=20).filter(lambda s: "\x00" not in s),
)


@settings(max_examples=40, deadline=None)
@given(cfg=configs)
def test_toml_and_yaml_round_trip(cfg, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rt")
    for suffix in (".toml", ".yaml", ".yml"):
        path = save_config(cfg, tmp / f"c{suffix}")
        assert load_config(path, EpsilonStudyConfig) == cfg, path.read_text()


def test_toml_writer_output_is_parsed_back_by_tomllib(tmp_path):
    data = {"a": 1, "b": 0.1, "c": "x\"y\n", "d": [1, 2], "e": True, "t": {"u": [0.5], "v": "w"}}
    (tmp_path / "x.toml").write_text(dumps_toml(data))
    assert load_mapping(tmp_path / "x.toml") == data


@pytest.mark.parametrize("name", preset_names())
def test_shipped_presets_load(name):
    cfg = load_config(name, EpsilonStudyConfig)
    assert isinstance(cfg, EpsilonStudyConfig) and cfg.tasks()


def test_shipped_presets_exist_and_unknown_preset_suggests():
    assert {"epsilon_smoke", "epsilon_quick", "epsilon_paper"} <= set(preset_names())
    with pytest.raises(ConfigError, match="did you mean 'epsilon_smoke'"):
        load_config("epsilon_smok", EpsilonStudyConfig)


def test_file_errors_name_the_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("preset = \n")
    with pytest.raises(ConfigError, match=r"bad\.toml: invalid TOML"):
        load_config(bad, EpsilonStudyConfig)
    typo = tmp_path / "typo.yaml"
    typo.write_text("preset: p\nworkers: two\n")
    with pytest.raises(ConfigError, match=r"typo\.yaml: workers: expected int, got 'two'"):
        load_config(typo, EpsilonStudyConfig)
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "missing.toml", EpsilonStudyConfig)
    with pytest.raises(ConfigError, match="unsupported config file type"):
        load_mapping(tmp_path / "x.json")


def test_load_config_overrides(tmp_path):
    path = save_config(EpsilonStudyConfig(preset="p", workers=3), tmp_path / "c.toml")
    assert load_config(path, EpsilonStudyConfig, workers=1, out=None).workers == 1


# --- command line -----------------------------------------------------------------------------


def parse_epsilon(*argv: str) -> EpsilonStudyConfig:
    args = cli.build_parser().parse_args(["epsilon", *argv])
    return cli.epsilon_config_from_args(args)


def test_cli_values_override_config_file(tmp_path):
    path = save_config(
        EpsilonStudyConfig(preset="scalar_binary", n_agents=(5,), seeds=(3,), workers=3),
        tmp_path / "c.toml",
    )
    cfg = parse_epsilon(
        "--config", str(path), "--n-agents", "10,20", "30", "--seeds", "0-2", "--workers", "1"
    )
    assert cfg.n_agents == (10, 20, 30) and cfg.seeds == (0, 1, 2) and cfg.workers == 1
    assert cfg.preset == "scalar_binary"  # from the file
    cfg = parse_epsilon("--config", str(path), "--n-seeds", "2", "--base-seed", "7")
    assert cfg.seeds == (7, 8)


def test_cli_preset_config_address_and_errors():
    cfg = parse_epsilon("--config", "epsilon_smoke", "--methods", "exact", "ppo")
    assert cfg.methods == ("exact", "ppo") and cfg.preset == load_config("epsilon_smoke", EpsilonStudyConfig).preset
    args = cli.build_parser().parse_args(["epsilon", "--preset", "scalar_binary", "--address", "a"])
    assert cli.epsilon_config_from_args(args).backend == "ray"
    with pytest.raises(ConfigError, match="no game preset"):
        parse_epsilon("--n-agents", "10")
    with pytest.raises(ConfigError, match="workers"):
        parse_epsilon("--preset", "scalar_binary", "--workers", "0")


def test_cli_sweep_options():
    args = cli.build_parser().parse_args(
        ["epsilon", "--preset", "scalar_binary", "--address", "auto", "--resume", "--no-progress"]
    )
    args.study = cli.epsilon_config_from_args(args)
    args.progress = not args.no_progress
    opts = cli.sweep_options(args)
    assert opts["backend"] == "ray" and opts["address"] == "auto" and opts["resume"] is True
    assert opts["progress"] is False and opts["overwrite"] is False
    assert opts["config"] is args.study


def test_cli_unknown_game_preset_is_reported():
    pytest.importorskip("equilibrium.presets")
    with pytest.raises(ConfigError, match="unknown game preset 'scalar_binry'"):
        parse_epsilon("--preset", "scalar_binry")


def run_cli(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "experiments", *argv],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_cli_missing_command_module_is_a_clear_error_not_a_traceback(monkeypatch, capsys):
    monkeypatch.setitem(cli.COMMANDS, "solve", ("experiments._no_such_module", "x"))
    assert cli.main(["solve", "--whatever", "1"]) == 2
    err = capsys.readouterr().err
    assert "not yet available" in err and "experiments._no_such_module" in err
    assert "Traceback" not in err


def test_cli_dispatches_to_command_main(monkeypatch, tmp_path):
    module = tmp_path / "cc_fake_cmd.py"
    module.write_text(
        "def add_arguments(p):\n    p.add_argument('--k', type=int)\n"
        "def main(args):\n    return args.k\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(cli.COMMANDS, "render", ("cc_fake_cmd", "x"))
    assert cli.main(["render", "--k", "7"]) == 7


def test_cli_subprocess_dry_run_and_bad_value():
    done = run_cli("epsilon", "--config", "epsilon_smoke", "--n-agents", "5", "--dry-run")
    assert done.returncode == 0, done.stderr
    assert "n_agents = [5]" in done.stdout and "task(s)" in done.stdout
    done = run_cli("epsilon", "--preset", "scalar_binary", "--settings", "knwn")
    assert done.returncode == 2
    assert "settings[0]" in done.stderr and "Traceback" not in done.stderr
