"""Command-line flags generated from a dataclass's fields (CleanRL-shaped experiment configs).

One dataclass declares an experiment's options once; :func:`add_dataclass_arguments` turns each field
into one ``--flag`` (``n_agents`` → ``--n-agents``) and :func:`dataclass_from_args` /
:func:`given_values` read them back. Used by ``python -m agents.train`` (:class:`agents.train.RLExperiment`)
and ``collective-choice epsilon`` (:class:`experiments.epsilon_study.EpsilonStudyConfig`). The module
imports nothing of the project, so every layer may use it.

What a field becomes, from its type hint (``X | None`` is read as ``X``):

* ``int``, ``float``, ``str``: one value of that type;
* ``Literal["a", "b"]`` (or ``metadata["choices"]``): one of those strings (argparse ``choices``);
* ``bool``: ``--flag`` / ``--no-flag``;
* ``tuple[int, ...]``: one or more values, space- or comma-separated, ranges ``0-4`` inclusive
  (:func:`int_list`); ``tuple[str, ...]`` / ``tuple[Literal[...], ...]``: one or more words
  (:func:`str_list`; the values are checked by the dataclass, not by argparse). The parsed value is
  the flat list (``--seeds 0-2 5`` → ``[0, 1, 2, 5]``).

Field metadata read here: ``help`` (the flag's help text), ``metavar``, ``choices`` and
``cli_group`` (a name that selects the fields of one :func:`add_dataclass_arguments` call, so the
options can be shown in several argument groups; default None).
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import types
import typing
from typing import Any, Literal

__all__ = [
    "ALL_GROUPS",
    "add_dataclass_arguments",
    "cli_fields",
    "dataclass_from_args",
    "flag_name",
    "given_values",
    "int_list",
    "str_list",
]

#: ``group=ALL_GROUPS``: the fields of every ``cli_group``.
ALL_GROUPS: Any = object()


def int_list(text: str) -> list[int]:
    """Parse ``"10"``, ``"10,100"`` or an inclusive range ``"0-4"`` into ints."""
    out: list[int] = []
    for part in (p.strip() for p in text.split(",")):
        match = re.fullmatch(r"(\d+)-(\d+)", part)
        if match and int(match[1]) <= int(match[2]):
            out.extend(range(int(match[1]), int(match[2]) + 1))
            continue
        try:
            out.append(int(part))
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected integers like 10, 10,100 or a range 0-4; got {text!r}"
            ) from None
    return out


def str_list(text: str) -> list[str]:
    """Parse ``"a"`` or ``"a,b"`` into words (empty parts dropped)."""
    return [p.strip() for p in text.split(",") if p.strip()]


class _FlatList(argparse.Action):
    """``nargs="+"`` of list-valued ``type``: stores the concatenated list."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, [v for group in values for v in group])


def flag_name(name: str) -> str:
    """The flag of field ``name``: ``n_agents`` → ``--n-agents``."""
    return "--" + name.replace("_", "-")


def _strip_optional(tp):
    if isinstance(tp, types.UnionType) or typing.get_origin(tp) is typing.Union:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) != 1:
            raise TypeError(f"unsupported field type {tp!r}")
        return args[0]
    return tp


def _literal_strings(tp) -> list[str] | None:
    if typing.get_origin(tp) is Literal:
        values = list(typing.get_args(tp))
        if all(isinstance(v, str) for v in values):
            return values
        raise TypeError(f"unsupported field type {tp!r} (Literal of strings only)")
    return None


def _argument_options(f: dataclasses.Field, tp) -> dict[str, Any]:
    """The ``add_argument`` keywords of field ``f`` with type hint ``tp`` (default and help aside)."""
    tp = _strip_optional(tp)
    if typing.get_origin(tp) is tuple:
        args = typing.get_args(tp)
        if len(args) != 2 or args[1] is not Ellipsis:
            raise TypeError(f"field {f.name}: unsupported tuple type {tp!r} (tuple[X, ...] only)")
        item = args[0]
        if item is int:
            parse = int_list
        elif item is str or _literal_strings(item) is not None:
            parse = str_list
        else:
            raise TypeError(f"field {f.name}: unsupported tuple item type {item!r}")
        return {"nargs": "+", "type": parse, "action": _FlatList}
    if tp is bool:
        return {"action": argparse.BooleanOptionalAction}
    choices = f.metadata.get("choices", _literal_strings(tp))
    if choices is not None:
        return {"type": str, "choices": list(choices)}
    if tp in (int, float, str):
        return {"type": tp}
    raise TypeError(f"field {f.name}: unsupported field type {tp!r}")


def cli_fields(cls, *, group: Any = ALL_GROUPS) -> tuple[dataclasses.Field, ...]:
    """The fields of dataclass ``cls`` that are flags (those of ``cli_group`` ``group``, or all)."""
    return tuple(
        f for f in dataclasses.fields(cls)
        if f.init and (group is ALL_GROUPS or f.metadata.get("cli_group") == group)
    )


def add_dataclass_arguments(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup,
    cls,
    *,
    group: Any = ALL_GROUPS,
    defaults: bool = True,
) -> None:
    """One ``--flag`` per field of the dataclass ``cls`` (of ``cli_group`` ``group``; default: all).

    ``defaults=True``: an absent flag takes the field's default (shown in the help; a field without
    one is a required flag). ``defaults=False``: an absent flag is None, for options that override
    another source (a config file); see :func:`given_values`.
    """
    hints = typing.get_type_hints(cls)
    for f in cli_fields(cls, group=group):
        kwargs = _argument_options(f, hints[f.name])
        help_ = f.metadata.get("help", "")
        if "metavar" in f.metadata:
            kwargs["metavar"] = f.metadata["metavar"]
        if not defaults:
            kwargs["default"] = None
        elif f.default is not dataclasses.MISSING:
            kwargs["default"] = f.default
            help_ += f" (default: {f.default!r})"
        elif f.default_factory is not dataclasses.MISSING:
            kwargs["default"] = f.default_factory()
            help_ += f" (default: {kwargs['default']!r})"
        else:
            kwargs["required"] = True
        parser.add_argument(flag_name(f.name), help=help_ or None, **kwargs)


def given_values(cls, namespace: argparse.Namespace, *, group: Any = ALL_GROUPS) -> dict[str, Any]:
    """``{field: value}`` of the flags of ``cls`` given on the command line (``defaults=False``)."""
    return {
        f.name: getattr(namespace, f.name)
        for f in cli_fields(cls, group=group)
        if getattr(namespace, f.name, None) is not None
    }


def dataclass_from_args(cls, namespace: argparse.Namespace):
    """The dataclass ``cls`` built from the parsed flags of :func:`add_dataclass_arguments`."""
    return cls(**{f.name: _as_field_value(getattr(namespace, f.name)) for f in cli_fields(cls)})


def _as_field_value(value: Any) -> Any:
    return tuple(value) if isinstance(value, list) else value
