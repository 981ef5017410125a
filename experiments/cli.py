"""Command line: ``collective-choice <command> [options]`` (also ``python -m experiments``).

Commands and the functions they dispatch to (imported only when the command runs):

  epsilon  experiments.epsilon_study:main(args)  ε-Nash study over N × seed × setting × method
  solve    experiments.solve:main(args)          equilibria of a game preset
  paper    experiments.paper:main(args)          the paper's experiments and figures
  render   experiments.render:main(args)         render episodes of the environment
  learn    experiments.learn:main(args)          train a whole population, score it by exact ε

A command module may define ``add_arguments(parser)`` to add its own options to its subcommand;
without it, ``solve`` / ``paper`` / ``render`` accept any extra arguments, passed on as
``args.extra``. For ``epsilon`` the options are the fields of
:class:`experiments.epsilon_study.EpsilonStudyConfig` (one generated flag per field, see
:func:`add_epsilon_arguments`), resolved into that config and passed as ``args.study``: values given on the
command line override those of ``--config`` (a file or a preset of ``experiments/presets/``).
Sweep-time options that are not part of the study itself stay on ``args``: ``address``,
``resume``, ``overwrite``, ``progress``. Without ``--config`` and without any study option
(only execution options such as ``--out``, ``--workers``, ``--resume``), ``epsilon`` runs the
``epsilon_quick`` config preset.

Exit codes: 0 success, 1 failure reported by the command, 2 usage or configuration error (also
when a command is not available yet).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from agents.dataclass_cli import add_dataclass_arguments, given_values
from agents.dataclass_cli import int_list as _int_list  # noqa: F401  (experiments.learn imports it from here)
from experiments.config import (
    ConfigError,
    dumps_toml,
    from_mapping,
    load_mapping,
    preset_names,
    preset_path,
    to_mapping,
)

if TYPE_CHECKING:
    from experiments.epsilon_study.tasks import EpsilonStudyConfig

__all__ = ["COMMANDS", "build_parser", "epsilon_config_from_args", "main", "sweep_options"]

#: command -> (module implementing ``main(args)``, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "epsilon": ("experiments.epsilon_study", "ε-Nash study: exact and RL ε over N × seeds"),
    "solve": ("experiments.solve", "compute the equilibria of a game preset"),
    "paper": ("experiments.paper", "reproduce the paper's experiments and figures"),
    "render": ("experiments.render", "render episodes of the environment"),
    "learn": ("experiments.learn", "train a whole population (MARL, fictitious play), score it by exact ε"),
}

EXIT_USAGE = 2
#: Config preset of ``collective-choice epsilon`` given no --config and no study option.
DEFAULT_EPSILON_CONFIG = "epsilon_quick"


class _NotAvailable(Exception):
    pass


def add_epsilon_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``collective-choice epsilon`` (lists: space- or comma-separated).

    The study options are the fields of :class:`~experiments.epsilon_study.EpsilonStudyConfig`
    (one flag per field, help and metavar in the field's metadata; ``backend``, ``workers``,
    ``out`` are shown as execution options); all default to None, i.e. "from ``--config``".
    """
    from experiments.epsilon_study.tasks import EpsilonStudyConfig

    g = parser.add_argument_group("study (override --config)")
    g.add_argument(
        "--config",
        metavar="FILE|PRESET",
        help="TOML/YAML config file, or the name of a shipped preset "
        f"({', '.join(preset_names()) or 'none'})",
    )
    add_dataclass_arguments(g, EpsilonStudyConfig, group=None, defaults=False)
    r = parser.add_argument_group("execution")
    add_dataclass_arguments(r, EpsilonStudyConfig, group="execution", defaults=False)
    r.add_argument("--address", help="Ray cluster address (implies --backend ray)")
    r.add_argument("--resume", action="store_true", help="continue a sweep in --out")
    r.add_argument(
        "--overwrite", action="store_true", help="discard an existing sweep in --out first"
    )
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.add_argument(
        "--dry-run",
        action="store_true",
        help="print the resolved config and the task count, run nothing",
    )


def epsilon_config_from_args(args: argparse.Namespace) -> EpsilonStudyConfig:
    """Resolve ``--config`` plus command-line overrides into an :class:`EpsilonStudyConfig`.

    Raises ConfigError (with the offending key) for invalid values, unknown config files or
    presets, and an unknown game preset (checked against ``equilibrium.presets`` when that
    module is importable).
    """
    from experiments.epsilon_study.tasks import EpsilonStudyConfig

    mapping: dict[str, Any] = {}
    where = "command line"
    if not args.config and not given_values(EpsilonStudyConfig, args, group=None):
        # `collective-choice epsilon` with no study option at all: the quick study.
        args.config = DEFAULT_EPSILON_CONFIG
    if args.config:
        path = preset_path(args.config) if _looks_like_preset(args.config) else args.config
        mapping = load_mapping(path)
        where = f"{path} + command line"
    overrides = given_values(EpsilonStudyConfig, args)  # the study and execution fields given
    if args.address and args.backend == "local":
        raise ConfigError("--address is a Ray cluster address; it needs --backend ray")
    if args.address and args.backend is None:
        overrides["backend"] = "ray"
    # Seeds given one way on the command line replace seeds given the other way in the file.
    if "seeds" in overrides:
        mapping.pop("n_seeds", None)
        mapping.pop("base_seed", None)
    if "n_seeds" in overrides or "base_seed" in overrides:
        mapping.pop("seeds", None)
    mapping.update(overrides)
    if "preset" not in mapping:
        raise ConfigError(
            "no game preset given: pass --preset NAME or --config FILE|PRESET "
            f"(config presets: {', '.join(preset_names())}), or no study option at all for "
            f"the {DEFAULT_EPSILON_CONFIG} study"
        )
    config = from_mapping(EpsilonStudyConfig, mapping, where=where)
    _check_game_preset(config.preset)
    from experiments.epsilon_study.tasks import check_methods

    check_methods(config.methods)  # the dry run rejects what the real run rejects
    check_out_dir(config.out, resume=args.resume, overwrite=args.overwrite, create=not args.dry_run)
    return config


def check_out_dir(out, *, resume: bool, overwrite: bool, create: bool = True) -> None:
    """ConfigError (exit 2, one line) for sweep-directory usage errors, before anything runs:
    ``--resume`` with ``--overwrite``, ``--out`` naming an existing file, or a directory that cannot
    be created or written (the nearest existing ancestor is a file or is not writable; with
    ``create``, the directory is created here, so that any OS refusal is reported the same way)."""
    import os
    from pathlib import Path

    if resume and overwrite:
        raise ConfigError("--resume and --overwrite are mutually exclusive: --resume continues the sweep in --out, "
                          "--overwrite discards it")
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise ConfigError(f"--out {str(out)!r} is an existing file, not a directory: give a directory for the sweep")
    parent = path
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ConfigError(f"--out {str(out)!r} cannot be created: {str(parent)!r} is a file, not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(f"--out {str(out)!r} is not writable: no write permission in {str(parent)!r}")
    if create:
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"--out {str(out)!r} is not writable: cannot create it ({exc.strerror})") from None


def sweep_options(args: argparse.Namespace) -> dict[str, Any]:
    """Keyword arguments of :func:`experiments.sweep.run_sweep` from parsed ``epsilon`` args.

    For ``experiments.epsilon_study.main(args)``::

        study = args.study
        run_sweep(study.tasks(), task_fn, study.out, **sweep_options(args))
    """
    study: EpsilonStudyConfig = args.study
    return {
        "backend": study.backend,
        "workers": study.workers,
        "address": args.address,
        "resume": args.resume,
        "overwrite": args.overwrite,
        "progress": args.progress,
        "config": study,
    }


def _looks_like_preset(text: str) -> bool:
    from pathlib import Path

    path = Path(text)
    return not path.exists() and path.suffix.lower() not in (".toml", ".yaml", ".yml")


def _check_game_preset(name: str) -> None:
    """Check ``name`` against ``equilibrium.presets.PRESETS`` if that registry is available."""
    try:
        presets = importlib.import_module("equilibrium.presets")
    except ImportError:
        return
    registry = getattr(presets, "PRESETS", None)
    if isinstance(registry, dict) and name not in registry:
        import difflib

        close = difflib.get_close_matches(name, list(registry), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        known = ", ".join(sorted(registry))
        raise ConfigError(f"preset: unknown game preset {name!r}{hint} (game presets: {known})")


def _command_module(command: str) -> Any:
    """Import the module of ``command``; ``_NotAvailable`` if that module does not exist yet."""
    module_name = COMMANDS[command][0]
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name == module_name:
            raise _NotAvailable(module_name) from None
        raise  # the module exists but one of its imports is missing: a real error


def build_parser(hooks: dict[str, Callable[[argparse.ArgumentParser], None]] | None = None):
    """The argument parser; ``hooks[command](subparser)`` adds a command module's options."""
    from importlib import metadata

    try:
        version = metadata.version("collective-choice")
    except metadata.PackageNotFoundError:
        version = "source tree"
    parser = argparse.ArgumentParser(
        prog="collective-choice",
        description="The collective-choice mean-field game benchmark (Salhab, Malhamé, Le Ny).",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {version}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for command, (_module, help_text) in COMMANDS.items():
        p = sub.add_parser(command, help=help_text, description=help_text)
        if command == "epsilon":
            add_epsilon_arguments(p)
        if hooks and command in hooks:
            hooks[command](p)
    return parser


def _find_command(argv: Sequence[str]) -> str | None:
    for token in argv:
        if token in COMMANDS:
            return token
        if not token.startswith("-"):
            return None
    return None


def _error(command: str | None, message: str) -> int:
    prog = "collective-choice" + (f" {command}" if command else "")
    print(f"{prog}: error: {message}", file=sys.stderr)
    return EXIT_USAGE


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``collective-choice`` console script; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    command = _find_command(argv)
    hooks: dict[str, Callable[[argparse.ArgumentParser], None]] = {}
    module = None
    if command is not None:
        try:
            module = _command_module(command)
        except _NotAvailable:
            module = None
        if module is not None and hasattr(module, "add_arguments"):
            hooks[command] = module.add_arguments
    parser = build_parser(hooks)
    strict = command == "epsilon" or command in hooks
    if strict:
        args = parser.parse_args(argv)
        args.extra = []
    else:
        args, extra = parser.parse_known_args(argv)
        args.extra = extra
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE

    if command == "epsilon":
        try:
            args.study = epsilon_config_from_args(args)
        except ConfigError as exc:
            return _error(command, str(exc))
        args.progress = not args.no_progress
        if args.dry_run:
            tasks = args.study.tasks()
            print(dumps_toml(to_mapping(args.study, drop_none=True)), end="")
            print(f"# {len(tasks)} task(s) -> {args.study.out}")
            return 0

    if module is None:
        module_name = COMMANDS[command][0]
        return _error(
            command,
            f"not yet available: the command is implemented by {module_name}.main(args), "
            f"and {module_name.replace('.', '/')}.py does not exist yet",
        )
    entry = getattr(module, "main", None)
    if not callable(entry):
        return _error(command, f"{COMMANDS[command][0]} defines no main(args) function")
    from experiments.backends import RayNotInstalledError

    try:
        if command == "epsilon" and args.study.backend == "ray":
            from experiments.backends import import_ray

            import_ray()  # before the sweep starts: one line, no progress bar, no traceback
        code = entry(args)
    except (ConfigError, RayNotInstalledError) as exc:
        return _error(command, " ".join(str(exc).split()))
    except KeyboardInterrupt:
        print("interrupted; finished tasks are saved (continue with --resume)", file=sys.stderr)
        return 130
    return 0 if code is None else int(code)
