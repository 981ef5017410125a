"""``collective-choice epsilon``'s flags are EpsilonStudyConfig's fields, one flag per field.

The flags are read back from the built parser (its actions and argument groups), the fields from
``dataclasses.fields``: the two lists are compared, not derived from one another.
"""

from __future__ import annotations

import argparse
import dataclasses

import pytest

from experiments import cli
from experiments.epsilon_study import EpsilonStudyConfig

#: The options of ``epsilon`` that are not fields of the study (how and where a sweep runs).
NOT_FIELDS = {"--config", "--address", "--resume", "--overwrite", "--no-progress", "--dry-run", "--no-plots"}


def _epsilon_parser() -> argparse.ArgumentParser:
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices["epsilon"]


def _group_flags(parser: argparse.ArgumentParser) -> dict[str, list[str]]:
    return {
        g.title: [s for a in g._group_actions for s in a.option_strings if s.startswith("--")]
        for g in parser._action_groups
    }


def test_every_study_field_has_exactly_one_flag_and_vice_versa():
    parser = _epsilon_parser()
    flags = [s for a in parser._actions for s in a.option_strings if s.startswith("--") and s != "--help"]
    fields = [f.name for f in dataclasses.fields(EpsilonStudyConfig)]
    expected = {"--" + name.replace("_", "-") for name in fields}
    field_flags = [s for s in flags if s not in NOT_FIELDS]
    assert sorted(field_flags) == sorted(expected)  # each field once, no flag without a field
    assert len(set(field_flags)) == len(field_flags)
    # each flag stores under its field's name
    dests = {s: a.dest for a in parser._actions for s in a.option_strings}
    assert all(dests["--" + n.replace("_", "-")] == n for n in fields)
    # the execution group shows where the runs execute; every other field is a study option
    groups = _group_flags(parser)
    assert {s for s in groups["execution"] if s not in NOT_FIELDS} == {"--backend", "--workers", "--out"}
    study = {s for s in groups["study (override --config)"] if s not in NOT_FIELDS}
    assert study == expected - {"--backend", "--workers", "--out"}
    # help for every field flag
    helps = {s: a.help for a in parser._actions for s in a.option_strings}
    assert all(helps[s] for s in field_flags)


def test_every_field_given_on_the_command_line_reaches_the_config(tmp_path):
    """Non-default values for every field, one flag each; the resolved config holds each of them."""
    values = {
        "preset": "scalar_binary",
        "n_agents": (3, 4, 7),
        "seeds": (1, 2),
        "settings": ("known",),
        "methods": ("ppo_hybrid", "exact"),
        "rl_profile": "test",
        "rl_n_agents": (3,),
        "rl_settings": ("known",),
        "rl_n_seeds": 1,
        "fit_min_n": 3,
        "backend": "ray",  # not imported while the config is resolved
        "workers": 1,
        "out": str(tmp_path / "sweep"),
    }
    argv = ["epsilon", "--dry-run"]
    for name, value in values.items():
        argv.append("--" + name.replace("_", "-"))
        argv.extend(str(v) for v in (value if isinstance(value, tuple) else (value,)))
    argv[argv.index("--n-agents") + 1 : argv.index("--n-agents") + 3] = ["3,4"]  # comma and space
    cfg = cli.epsilon_config_from_args(cli.build_parser().parse_args(argv))
    defaults = EpsilonStudyConfig(preset="x")
    for name, value in values.items():
        assert getattr(cfg, name) == value, name
        if name != "preset":
            assert getattr(defaults, name) != value, name  # the test would see a dropped flag
    # n_seeds and base_seed (canonicalized into seeds by the config)
    cfg = cli.epsilon_config_from_args(
        cli.build_parser().parse_args(["epsilon", "--dry-run", "--preset", "scalar_binary", "--n-seeds", "3",
                                       "--base-seed", "5", "--out", str(tmp_path / "s2")])
    )
    assert cfg.seeds == (5, 6, 7)
    covered = set(values) | {"n_seeds", "base_seed"}
    assert covered == {f.name for f in dataclasses.fields(EpsilonStudyConfig)}


def test_literal_fields_are_choices_and_lists_accept_ranges():
    parser = _epsilon_parser()
    choices = {a.dest: a.choices for a in parser._actions if a.choices and a.option_strings}
    assert choices == {"rl_profile": ["quick", "full", "test"], "backend": ["local", "ray"]}
    args = parser.parse_args(["--seeds", "0-2", "5,7", "--n-agents", "10"])
    assert args.seeds == [0, 1, 2, 5, 7] and args.n_agents == [10]
    assert args.preset is None and args.workers is None  # absent: from --config
    with pytest.raises(SystemExit) as exc:
        parser.parse_args(["--seeds", "a-b"])
    assert exc.value.code == 2
