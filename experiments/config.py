"""Configuration files: TOML / YAML into validated frozen dataclasses.

The validator is generic: :func:`from_mapping` builds any (nested) dataclass from a plain mapping
(what ``tomllib`` or ``yaml.safe_load`` returns), checking every value against the field's type
hint. Supported hints: ``int``, ``float``, ``str``, ``bool``, ``tuple[X, ...]``, ``tuple[X, Y]``,
``list[X]``, ``dict[str, X]``, ``Literal[...]``, ``Optional[X]`` / ``X | None``, other unions,
nested dataclasses and ``Any``. Range checks are declared per field::

    n_agents: tuple[int, ...] = field(default=(10,), metadata={"range": (1, None), "min_items": 1})

``range`` is ``(lo, hi)``, inclusive, ``None`` meaning unbounded; on a sequence it applies to
every element. ``min_items`` bounds the length of a sequence. Anything more specific goes into the
dataclass's ``__post_init__``, whose ``ValueError`` / ``TypeError`` is reported with its location.

All problems found in one mapping are reported together in a single :class:`ConfigError` whose
lines name the offending key by its dotted path (``epsilon.n_agents[2]``), the expected type or
range, and the value given; unknown keys list the allowed keys and suggest the closest one.

Config files are loaded with :func:`load_config` from a path (``.toml``, ``.yaml``, ``.yml``) or by
the name of a preset shipped in ``experiments/presets/``.
"""

from __future__ import annotations

import dataclasses
import difflib
import io
import math
import sys
import types
import typing
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any, Literal, TypeVar, Union

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on 3.10 only
    import tomli as tomllib

__all__ = [
    "CONFIG_SUFFIXES",
    "ConfigError",
    "dumps_toml",
    "dumps_yaml",
    "from_mapping",
    "load_config",
    "load_mapping",
    "preset_names",
    "preset_path",
    "save_config",
    "to_mapping",
]

T = TypeVar("T")

CONFIG_SUFFIXES = (".toml", ".yaml", ".yml")
_PRESET_PACKAGE = "experiments"
_PRESET_DIR = "presets"


class ConfigError(ValueError, TypeError):
    """A configuration mapping or file is invalid.

    Subclasses both ``ValueError`` and ``TypeError`` (the design's conventions for bad values and
    bad types), so callers may catch either. ``errors`` holds one message per problem, each
    starting with the dotted location of the offending key.
    """

    def __init__(
        self,
        errors: Sequence[str] | str,
        source: str | None = None,
        keys: Sequence[str] | None = None,
    ):
        self.errors: list[str] = [errors] if isinstance(errors, str) else list(errors)
        self.source = source
        #: dotted key path of each problem ("" for the mapping itself), when known
        self.keys: list[str] = list(keys) if keys is not None else []
        if len(self.errors) == 1 and source is None:
            message = self.errors[0]
        else:
            head = f"{len(self.errors)} problem(s)" + (f" in {source}" if source else "")
            message = head + ":\n" + "\n".join(f"  - {e}" for e in self.errors)
        super().__init__(message)


# ---------------------------------------------------------------------------------------------
# Generic validation
# ---------------------------------------------------------------------------------------------


def _type_name(tp: Any) -> str:
    """Human-readable name of a type hint, e.g. ``tuple[int, ...]``, ``'a' | 'b'``."""
    if tp is type(None):
        return "None"
    if tp is Any:
        return "any value"
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is Literal:
        return " | ".join(repr(a) for a in args)
    if origin is Union or origin is types.UnionType:
        return " | ".join(_type_name(a) for a in args)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"tuple[{_type_name(args[0])}, ...] (a list)"
        return "tuple[" + ", ".join(_type_name(a) for a in args) + "] (a list)"
    if origin in (list, Sequence):
        return f"list[{_type_name(args[0]) if args else 'any'}]"
    if origin in (dict, Mapping):
        return f"dict[str, {_type_name(args[1]) if len(args) == 2 else 'any'}] (a table)"
    if dataclasses.is_dataclass(tp):
        return f"{tp.__name__} (a table)"
    return getattr(tp, "__name__", repr(tp))


def _given(value: Any) -> str:
    """Short description of a given value for error messages."""
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{text} ({type(value).__name__})"


def _suggest(word: str, options: Sequence[str]) -> str:
    close = difflib.get_close_matches(word, list(options), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


class _Invalid(Exception):
    """Internal: a value failed validation (the message is already recorded)."""


def _convert(value: Any, tp: Any, where: str, errors: Problems) -> Any:
    """Validate ``value`` against type hint ``tp``; return the converted value.

    Appends messages to ``errors`` and raises ``_Invalid`` when the value is unusable.
    """
    if tp is Any:
        return value
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)

    if origin is Literal:
        for option in args:
            # bool is a subclass of int: keep True from matching a Literal[1] and vice versa.
            if value == option and type(value) is type(option):
                return option
        text_options = [str(a) for a in args]
        hint = _suggest(str(value), text_options) if isinstance(value, str) else ""
        errors.append((where, f"expected one of {_type_name(tp)}, got {_given(value)}{hint}"))
        raise _Invalid

    if origin is Union or origin is types.UnionType:
        if value is None and type(None) in args:
            return None
        candidates = [a for a in args if a is not type(None)]
        for candidate in candidates:
            try:
                return _convert(value, candidate, where, [])
            except _Invalid:
                continue
        errors.append((where, f"expected {_type_name(tp)}, got {_given(value)}"))
        raise _Invalid

    if origin is tuple or origin in (list, Sequence):
        if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, (list, tuple)):
            errors.append((where, f"expected {_type_name(tp)}, got {_given(value)}"))
            raise _Invalid
        if origin is tuple and not (len(args) == 2 and args[1] is Ellipsis):
            if args and len(value) != len(args):
                errors.append((
                    where,
                    f"expected {_type_name(tp)} of length {len(args)}, "
                    f"got length {len(value)}: {_given(value)}",
                ))
                raise _Invalid
            item_types = list(args) if args else [Any] * len(value)
        else:
            item_types = [args[0] if args else Any] * len(value)
        out, bad = [], False
        for i, (item, item_tp) in enumerate(zip(value, item_types, strict=True)):
            try:
                out.append(_convert(item, item_tp, f"{where}[{i}]", errors))
            except _Invalid:
                bad = True
        if bad:
            raise _Invalid
        return tuple(out) if origin is tuple else out

    if origin in (dict, Mapping):
        if not isinstance(value, Mapping):
            errors.append((where, f"expected {_type_name(tp)}, got {_given(value)}"))
            raise _Invalid
        value_tp = args[1] if len(args) == 2 else Any
        out_map, bad = {}, False
        for key, item in value.items():
            if not isinstance(key, str):
                errors.append((where, f"keys must be strings, got {_given(key)}"))
                bad = True
                continue
            try:
                out_map[key] = _convert(item, value_tp, _join(where, key), errors)
            except _Invalid:
                bad = True
        if bad:
            raise _Invalid
        return out_map

    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        if isinstance(value, tp):
            return value
        if not isinstance(value, Mapping):
            errors.append((where, f"expected {_type_name(tp)}, got {_given(value)}"))
            raise _Invalid
        return _build(tp, value, where, errors)

    if tp is bool:
        if isinstance(value, bool):
            return value
    elif tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    elif tp is str:
        if isinstance(value, str):
            return value
    elif isinstance(tp, type):
        if isinstance(value, tp):
            return value
    else:  # an unsupported hint: do not guess
        raise TypeError(f"from_mapping: unsupported type hint {tp!r} at {where}")
    errors.append((where, f"expected {_type_name(tp)}, got {_given(value)}"))
    raise _Invalid


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


Problems = list[tuple[str, str]]  # (key path, message)


def _check_metadata(value: Any, f: dataclasses.Field, where: str, errors: Problems) -> None:
    """Apply the ``range`` and ``min_items`` checks declared in a field's metadata."""
    meta = f.metadata
    if "min_items" in meta and isinstance(value, (list, tuple)) and len(value) < meta["min_items"]:
        errors.append((where, f"expected at least {meta['min_items']} item(s), got {len(value)}"))
    if "range" not in meta or value is None:
        return
    lo, hi = meta["range"]
    items = list(enumerate(value)) if isinstance(value, (list, tuple)) else [(None, value)]
    for i, item in items:
        if item is None or isinstance(item, bool) or not isinstance(item, (int, float)):
            continue
        if (lo is not None and item < lo) or (hi is not None and item > hi) or item != item:
            lo_s = "-inf" if lo is None else repr(lo)
            hi_s = "inf" if hi is None else repr(hi)
            at = where if i is None else f"{where}[{i}]"
            errors.append((at, f"value {item!r} out of range [{lo_s}, {hi_s}]"))


def _build(cls: type[T], mapping: Mapping[str, Any], where: str, errors: Problems) -> T:
    hints = typing.get_type_hints(cls)
    fields = [f for f in dataclasses.fields(cls) if f.init]
    names = [f.name for f in fields]
    start = len(errors)
    for key in mapping:
        if not isinstance(key, str):
            errors.append((where, f"keys must be strings, got {_given(key)}"))
        elif key not in names:
            errors.append((
                _join(where, key),
                f"unknown key{_suggest(key, names)} (allowed keys: {', '.join(names)})",
            ))
    kwargs: dict[str, Any] = {}
    for f in fields:
        loc = _join(where, f.name)
        if f.name not in mapping:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                errors.append((loc, f"missing required key (expected {_type_name(hints[f.name])})"))
            continue
        try:
            value = _convert(mapping[f.name], hints[f.name], loc, errors)
        except _Invalid:
            continue
        _check_metadata(value, f, loc, errors)
        kwargs[f.name] = value
    if len(errors) > start:
        raise _Invalid
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as exc:
        errors.extend(
            (where, e) for e in (exc.errors if isinstance(exc, ConfigError) else [str(exc)])
        )
        raise _Invalid from exc


def from_mapping(cls: type[T], mapping: Mapping[str, Any], where: str = "config") -> T:
    """Build dataclass ``cls`` from a plain mapping, validating every value by its type hint.

    Parameters
    ----------
    cls : a dataclass type (possibly with nested dataclass fields).
    mapping : the parsed file content (``dict`` of ``str`` to TOML/YAML values). Sequences are
        converted to tuples for ``tuple[...]`` fields and ints to floats for ``float`` fields;
        nothing else is coerced (``"3"`` is not an int, ``1`` is not a bool).
    where : location prefix for error messages, e.g. the file name.

    Raises
    ------
    ConfigError
        listing every problem: unknown keys (with the allowed keys and the closest match),
        missing required keys, wrong types (expected type and given value), values out of the
        declared ``range``, and errors raised by ``cls.__post_init__``.
    """
    if not (dataclasses.is_dataclass(cls) and isinstance(cls, type)):
        raise TypeError(f"from_mapping: cls must be a dataclass type, got {cls!r}")
    if not isinstance(mapping, Mapping):
        raise ConfigError(f"{where}: expected a table/mapping of keys, got {_given(mapping)}")
    errors: Problems = []
    try:
        return _build(cls, mapping, "", errors)
    except _Invalid:
        lines = [f"{where}: {key}: {msg}" if key else f"{where}: {msg}" for key, msg in errors]
        raise ConfigError(lines, keys=[key for key, _ in errors]) from None


def to_mapping(obj: Any, drop_none: bool = False) -> Any:
    """Inverse of :func:`from_mapping`: plain dicts, lists and scalars (tuples become lists).

    ``drop_none=True`` omits ``None`` values (TOML has no null; such fields must then default to
    ``None`` for a round trip).
    """
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out = {}
        for f in dataclasses.fields(obj):
            value = to_mapping(getattr(obj, f.name), drop_none)
            if value is None and drop_none:
                continue
            out[f.name] = value
        return out
    if isinstance(obj, Mapping):
        return {
            str(k): to_mapping(v, drop_none)
            for k, v in obj.items()
            if not (v is None and drop_none)
        }
    if isinstance(obj, (list, tuple)):
        return [to_mapping(v, drop_none) for v in obj]
    return obj


# ---------------------------------------------------------------------------------------------
# Files
# ---------------------------------------------------------------------------------------------


def load_mapping(path: str | Path) -> dict[str, Any]:
    """Parse a ``.toml``, ``.yaml`` or ``.yml`` file into a mapping (syntax errors: ConfigError)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in CONFIG_SUFFIXES:
        raise ConfigError(
            f"{path}: unsupported config file type {suffix!r} (expected one of "
            f"{', '.join(CONFIG_SUFFIXES)})"
        )
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"config file not found: {path}") from None
    except OSError as exc:
        raise ConfigError(f"cannot read config file {path}: {exc}") from None
    return _parse_text(text, suffix, str(path))


def _parse_text(text: str, suffix: str, where: str) -> dict[str, Any]:
    if suffix == ".toml":
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{where}: invalid TOML: {exc}") from None
    else:
        import yaml

        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ConfigError(f"{where}: invalid YAML: {exc}") from None
        if data is None:
            data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: the top level must be a table of keys, got {_given(data)}")
    return data


def preset_names() -> list[str]:
    """Names of the config presets shipped in ``experiments/presets/`` (sorted)."""
    root = resources.files(_PRESET_PACKAGE) / _PRESET_DIR
    if not root.is_dir():
        return []
    names = {
        Path(entry.name).stem
        for entry in root.iterdir()
        if Path(entry.name).suffix in CONFIG_SUFFIXES and not entry.name.startswith(".")
    }
    return sorted(names)


def preset_path(name: str) -> Path:
    """Path of the shipped preset file called ``name`` (without suffix)."""
    root = resources.files(_PRESET_PACKAGE) / _PRESET_DIR
    for suffix in CONFIG_SUFFIXES:
        candidate = root / f"{name}{suffix}"
        if candidate.is_file():
            return Path(str(candidate))
    names = preset_names()
    raise ConfigError(
        f"unknown config preset {name!r}{_suggest(name, names)} "
        f"(available presets: {', '.join(names) or 'none'}; or pass a path to a "
        f"{'/'.join(CONFIG_SUFFIXES)} file)"
    )


def load_config(name_or_path: str | Path, cls: type[T], **overrides: Any) -> T:
    """Load and validate a config from a file path or the name of a shipped preset.

    ``name_or_path`` is taken as a path when it names an existing file or ends in ``.toml`` /
    ``.yaml`` / ``.yml``; otherwise as a preset name (see :func:`preset_names`). ``cls`` is the
    config dataclass (e.g. :class:`experiments.epsilon_study.EpsilonStudyConfig`). Keyword
    ``overrides`` replace top-level keys of the file before validation (``None`` values are
    ignored), which is how command-line options win over files.
    """
    path = Path(name_or_path)
    if not (path.is_file() or path.suffix.lower() in CONFIG_SUFFIXES):
        path = preset_path(str(name_or_path))
    if not path.is_file():
        raise ConfigError(f"config file not found: {path}")
    mapping = load_mapping(path)
    mapping.update({k: v for k, v in overrides.items() if v is not None})
    return from_mapping(cls, mapping, where=path.name)


_TOML_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n",
                 "\f": "\\f", "\r": "\\r"}


def _toml_string(text: str) -> str:
    """A TOML basic string: quotes, backslashes and control characters escaped."""
    out = []
    for c in text:
        if c in _TOML_ESCAPES:
            out.append(_TOML_ESCAPES[c])
        elif ord(c) < 0x20 or ord(c) == 0x7F:
            out.append(f"\\u{ord(c):04X}")
        else:
            out.append(c)
    return '"' + "".join(out) + '"'


def _toml_key(key: str) -> str:
    if key and all((c.isalnum() and c.isascii()) or c in "-_" for c in key):
        return key
    return _toml_string(key)


def _toml_value(value: Any, where: str) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v, f"{where}[]") for v in value) + "]"
    if isinstance(value, Mapping):
        items = ", ".join(
            f"{_toml_key(k)} = {_toml_value(v, f'{where}.{k}')}"
            for k, v in value.items()
            if v is not None
        )
        return "{" + items + "}"
    raise TypeError(f"dumps_toml: cannot write {where} = {_given(value)}")


def dumps_toml(mapping: Mapping[str, Any], _prefix: str = "") -> str:
    """Serialize a mapping of scalars, lists and nested tables to TOML (``None`` is omitted)."""
    out = io.StringIO()
    tables = []
    for key, value in mapping.items():
        if value is None:
            continue
        if isinstance(value, Mapping):
            tables.append((key, value))
        else:
            out.write(f"{_toml_key(key)} = {_toml_value(value, _prefix + key)}\n")
    for key, value in tables:
        name = f"{_prefix}{_toml_key(key)}"
        out.write(f"\n[{name}]\n")
        out.write(dumps_toml(value, _prefix=name + "."))
    return out.getvalue()


def dumps_yaml(mapping: Mapping[str, Any]) -> str:
    """Serialize a mapping to YAML (block style, keys in the given order)."""
    import yaml

    return yaml.safe_dump(to_mapping(mapping), sort_keys=False, default_flow_style=None)


def save_config(config: Any, path: str | Path) -> Path:
    """Write a config dataclass to ``path`` as TOML or YAML (chosen by the suffix)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".toml":
        text = dumps_toml(to_mapping(config, drop_none=True))
    elif suffix in (".yaml", ".yml"):
        text = dumps_yaml(to_mapping(config))
    else:
        raise ConfigError(
            f"{path}: unsupported config file type {suffix!r} (expected one of "
            f"{', '.join(CONFIG_SUFFIXES)})"
        )
    path.write_text(text, encoding="utf-8")
    return path
