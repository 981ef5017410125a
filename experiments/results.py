"""Results files of a sweep: atomic per-task JSON records, the tidy CSV, run metadata, tables.

Layout of a sweep directory::

    out_dir/
      run.json            every parameter, the task list, package versions, git commit, history
      tasks/<task_id>.json one record per finished task (status "ok" or "error"), written atomically
      results.csv         one row per task, in task order (written after the sweep)

A task record is a JSON object with keys ``task_id``, ``seed``, ``params``, ``status``,
``wall_time`` (seconds), ``started`` / ``finished`` (UTC ISO 8601), ``host``, ``pid``, ``row``
(the task function's result) and ``error`` (``None``, or ``type`` / ``message`` / ``traceback``).

This module imports only the standard library at import time, so that sweep worker processes can
set thread limits before numpy or torch is loaded.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import warnings
from collections.abc import Iterable, Mapping, Sequence
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = [
    "META_COLUMNS",
    "PACKAGES",
    "TRAILING_COLUMNS",
    "atomic_write_json",
    "atomic_write_text",
    "csv_columns",
    "environment_info",
    "format_table",
    "git_info",
    "jsonable",
    "package_versions",
    "read_csv",
    "read_record",
    "task_path",
    "utc_now",
    "write_csv",
]

#: Distributions whose versions are recorded in ``run.json``.
PACKAGES = (
    "numpy",
    "scipy",
    "torch",
    "gymnasium",
    "pettingzoo",
    "stable-baselines3",
    "ray",
    "collective-choice",
)

#: First CSV columns, in this order; then the task parameters (sorted), then the row's keys
#: (sorted), then ``TRAILING_COLUMNS``.
META_COLUMNS = ("task_id", "status", "seed")
TRAILING_COLUMNS = ("wall_time", "error")

TASKS_DIR = "tasks"
RUN_FILE = "run.json"
CSV_FILE = "results.csv"
_TMP_PREFIX = ".tmp-"
_UMASK = os.umask(0o022)
os.umask(_UMASK)


def set_default_mode(path: str | Path) -> None:
    """Give a file written through a temporary file (mkstemp: mode 0600) the mode of an ordinary new
    file, 0666 & ~umask (0644 under the usual umask), as JSON, CSV, Markdown and PNG outputs share."""
    with contextlib.suppress(OSError):
        os.chmod(path, 0o666 & ~_UMASK)


def utc_now() -> str:
    """Current UTC time as an ISO 8601 string with seconds precision."""
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def jsonable(value: Any, where: str = "value") -> Any:
    """Convert ``value`` to plain JSON types (numpy scalars/arrays, tuples, Paths included).

    Raises TypeError naming ``where`` for anything else (so a task's bad row is reported
    precisely). Non-finite floats are kept (Python's JSON writes them as ``NaN`` / ``Infinity``).
    """
    if value is None or type(value) in (bool, int, float, str):
        return value
    for kind in (bool, int, float, str):  # subclasses (np.float64, IntEnum, ...) -> plain
        if isinstance(value, kind):
            return kind(value)
    if isinstance(value, Mapping):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise TypeError(f"{where}: keys must be strings, got {k!r}")
            out[k] = jsonable(v, f"{where}.{k}")
        return out
    if isinstance(value, (list, tuple)):
        return [jsonable(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, Path):
        return str(value)
    # numpy without importing it: scalars have .item(), arrays .tolist().
    module = type(value).__module__
    if module == "numpy" or module.startswith("numpy."):
        if hasattr(value, "tolist"):
            return jsonable(value.tolist(), where)
    raise TypeError(f"{where}: cannot store a {type(value).__name__} in a results file: {value!r}")


def _fsync_dir(directory: Path) -> None:
    with contextlib.suppress(OSError):  # not supported everywhere (e.g. Windows)
        fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically: temp file in the same directory, fsync, rename.

    Readers see either the old file or the complete new one, never a partial write, even if the
    process is killed mid-way (a leftover ``.tmp-*`` file may remain; it is never read).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=_TMP_PREFIX + path.name + ".", dir=path.parent)
    try:
        with contextlib.suppress(OSError, AttributeError):  # mkstemp creates 0600 files
            os.fchmod(fd, 0o666 & ~_UMASK)
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)
    return path


def atomic_write_json(path: str | Path, obj: Any) -> Path:
    """Atomically write ``obj`` as indented JSON (see :func:`atomic_write_text`)."""
    return atomic_write_text(path, json.dumps(jsonable(obj), indent=2, sort_keys=False) + "\n")


def remove_stale_temp_files(directory: str | Path) -> int:
    """Delete ``.tmp-*`` files left by killed writers in ``directory``; return how many."""
    directory = Path(directory)
    count = 0
    if directory.is_dir():
        for p in directory.glob(_TMP_PREFIX + "*"):
            with contextlib.suppress(OSError):
                p.unlink()
                count += 1
    return count


def task_path(out_dir: str | Path, task_id: str) -> Path:
    """Path of the record of task ``task_id`` in sweep directory ``out_dir``."""
    return Path(out_dir) / TASKS_DIR / f"{task_id}.json"


def read_record(path: str | Path) -> dict[str, Any] | None:
    """Read a task record; ``None`` (with a warning) if it is unreadable or malformed."""
    path = Path(path)
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as exc:
        warnings.warn(f"ignoring unreadable task record {path}: {exc}", stacklevel=2)
        return None
    if not isinstance(record, dict) or record.get("status") not in ("ok", "error"):
        warnings.warn(f"ignoring malformed task record {path}", stacklevel=2)
        return None
    return record


# ---------------------------------------------------------------------------------------------
# CSV
# ---------------------------------------------------------------------------------------------


def csv_columns(records: Sequence[Mapping[str, Any]]) -> list[str]:
    """Stable column order for records: META, sorted params, sorted row keys, TRAILING."""
    params = sorted({k for r in records for k in (r.get("params") or {})})
    reserved = set(META_COLUMNS) | set(TRAILING_COLUMNS) | set(params)
    row_keys = sorted({k for r in records for k in (r.get("row") or {})} - reserved)
    return [*META_COLUMNS, *params, *row_keys, *TRAILING_COLUMNS]


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)  # shortest round-trip representation
    if isinstance(value, (list, dict)):
        return json.dumps(value, sort_keys=True)
    return str(value)


def flatten_record(record: Mapping[str, Any]) -> dict[str, Any]:
    """One CSV row from a task record: meta columns, params, row values, wall time, error."""
    flat: dict[str, Any] = {
        "task_id": record.get("task_id"),
        "status": record.get("status"),
        "seed": record.get("seed"),
    }
    flat.update(record.get("params") or {})
    for key, value in (record.get("row") or {}).items():
        flat.setdefault(key, value)
    flat["wall_time"] = record.get("wall_time")
    error = record.get("error")
    flat["error"] = f"{error.get('type')}: {error.get('message')}" if error else None
    return flat


def write_csv(records: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """Atomically write task records (already in task order) as one tidy CSV."""
    columns = csv_columns(records)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for record in records:
        flat = flatten_record(record)
        writer.writerow([_cell(flat.get(c)) for c in columns])
    return atomic_write_text(path, buffer.getvalue())


def read_csv(path: str | Path) -> list[dict[str, str]]:
    """Read a results CSV as a list of ``{column: text}`` dicts (no type conversion)."""
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


# ---------------------------------------------------------------------------------------------
# Provenance
# ---------------------------------------------------------------------------------------------


def _repo_root() -> Path:
    return Path(__file__).resolve().parent.parent


def package_versions(packages: Iterable[str] = PACKAGES) -> dict[str, str | None]:
    """Installed versions (``None`` if absent), from package metadata without importing them.

    ``collective-choice`` falls back to the version in the source tree's ``pyproject.toml`` when
    the project is used without being installed.
    """
    versions: dict[str, str | None] = {"python": platform.python_version()}
    for name in packages:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    if versions.get("collective-choice") is None:
        pyproject = _repo_root() / "pyproject.toml"
        with contextlib.suppress(Exception):
            if sys.version_info >= (3, 11):
                import tomllib
            else:  # pragma: no cover
                import tomli as tomllib
            version = tomllib.loads(pyproject.read_text())["project"]["version"]
            versions["collective-choice"] = f"{version} (source tree, not installed)"
    return versions


def git_info(path: str | Path | None = None) -> dict[str, Any] | None:
    """``{"commit", "dirty"}`` of the git checkout containing ``path`` (default: this package).

    ``dirty`` is true when tracked files have uncommitted changes. ``None`` outside a checkout
    or without git.
    """
    cwd = Path(path) if path is not None else _repo_root()
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True, text=True, timeout=10
        )
        if commit.returncode != 0:
            return None
        status = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=cwd,
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    dirty = bool(status.stdout.strip()) if status.returncode == 0 else None
    return {"commit": commit.stdout.strip(), "dirty": dirty}


def environment_info() -> dict[str, Any]:
    """Host, platform, interpreter, command line, package versions and git state."""
    return {
        "host": platform.node(),
        "platform": platform.platform(),
        "python_executable": sys.executable,
        "argv": list(sys.argv),
        "cpu_count": os.cpu_count(),
        "versions": package_versions(),
        "git": git_info(),
    }


# ---------------------------------------------------------------------------------------------
# Tables
# ---------------------------------------------------------------------------------------------


def _format_value(value: Any, floatfmt: str) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return format(value, floatfmt)
    return str(value)


def format_table(
    rows: Sequence[Mapping[str, Any]],
    columns: Sequence[str] | None = None,
    *,
    floatfmt: str = ".4g",
    max_rows: int | None = None,
    max_width: int = 40,
) -> str:
    """A plain-text table (monospace, space-aligned) of ``rows`` restricted to ``columns``.

    ``columns`` defaults to the keys of all rows in first-seen order. Numbers are right-aligned,
    floats formatted with ``floatfmt``; missing values are blank; cells longer than ``max_width``
    are shortened with ``...``. With ``max_rows``, only the first rows are shown followed by a
    ``... (k more rows)`` line.

    >>> print(format_table([{"N": 10, "eps": 0.12345}, {"N": 100, "eps": 0.01}]))
      N     eps
    ---  ------
     10  0.1235
    100    0.01
    """
    if columns is None:
        seen: dict[str, None] = {}
        for row in rows:
            seen.update(dict.fromkeys(row))
        columns = list(seen)
    shown = list(rows if max_rows is None else rows[:max_rows])

    def shorten(text: str) -> str:
        return text if len(text) <= max_width else text[: max_width - 3] + "..."

    cells = [[shorten(_format_value(r.get(c), floatfmt)) for c in columns] for r in shown]
    numeric = [
        all(
            isinstance(r.get(c), (int, float)) and not isinstance(r.get(c), bool)
            for r in shown
            if r.get(c) is not None
        )
        for c in columns
    ]
    widths = [
        max([len(str(c))] + [len(row[i]) for row in cells]) for i, c in enumerate(columns)
    ]

    def line(values: Sequence[str]) -> str:
        parts = [
            v.rjust(w) if num else v.ljust(w)
            for v, w, num in zip(values, widths, numeric, strict=True)
        ]
        return "  ".join(parts).rstrip()

    out = [line([str(c) for c in columns]), line(["-" * w for w in widths])]
    out.extend(line(row) for row in cells)
    if max_rows is not None and len(rows) > max_rows:
        out.append(f"... ({len(rows) - max_rows} more rows)")
    return "\n".join(out)
