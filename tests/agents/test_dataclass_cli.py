"""agents.dataclass_cli: a dataclass's fields as command-line flags, on a toy dataclass."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from typing import Literal

import pytest

from agents.dataclass_cli import (
    add_dataclass_arguments,
    cli_fields,
    dataclass_from_args,
    given_values,
    int_list,
    str_list,
)


@dataclass(frozen=True)
class Toy:
    name: str = field(metadata={"help": "a name", "metavar": "NAME"})
    sizes: tuple[int, ...] = field(default=(1,), metadata={"help": "sizes", "metavar": "N"})
    words: tuple[Literal["a", "b"], ...] = ()
    mode: Literal["x", "y"] = "x"
    rate: float | None = None
    flag: bool = False
    where: str = field(default="here", metadata={"cli_group": "run"})


def parser(**kwargs) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(exit_on_error=False)
    add_dataclass_arguments(p, Toy, **kwargs)
    return p


def test_types_become_flags():
    args = parser().parse_args(
        ["--name", "n", "--sizes", "2-4", "7,9", "--words", "a,b", "--mode", "y", "--rate", "0.5", "--flag"]
    )
    assert dataclass_from_args(Toy, args) == Toy(
        name="n", sizes=(2, 3, 4, 7, 9), words=("a", "b"), mode="y", rate=0.5, flag=True
    )
    args = parser().parse_args(["--name", "n", "--no-flag"])
    assert dataclass_from_args(Toy, args) == Toy(name="n")


def test_required_choices_and_help():
    with pytest.raises(SystemExit):  # --name has no default: required
        parser().parse_args([])
    with pytest.raises(argparse.ArgumentError, match="invalid choice"):
        parser().parse_args(["--name", "n", "--mode", "z"])
    text = parser().format_help()
    assert "--name NAME" in text and "--sizes N [N ...]" in text and "(default: (1,))" in text


def test_groups_and_overrides():
    p = parser(group=None, defaults=False)
    flags = {s for a in p._actions for s in a.option_strings}
    assert "--where" not in flags and "--sizes" in flags
    args = p.parse_args(["--sizes", "3"])
    assert given_values(Toy, args) == {"sizes": [3]}  # only what was given
    assert [f.name for f in cli_fields(Toy, group="run")] == ["where"]


def test_list_parsers_and_unsupported_types():
    assert int_list("0-2,5") == [0, 1, 2, 5] and int_list("3") == [3]
    with pytest.raises(argparse.ArgumentTypeError, match="range 0-4"):
        int_list("4-x")
    assert str_list(" a, ,b ") == ["a", "b"]

    @dataclass
    class Bad:
        pairs: tuple[int, int] = (0, 0)

    with pytest.raises(TypeError, match="pairs"):
        add_dataclass_arguments(argparse.ArgumentParser(), Bad)
