"""Sweeps: many independent runs (tasks), executed locally or on Ray, resumable, one tidy CSV.

A :class:`Task` is a frozen set of JSON-scalar parameters plus its own seed; its ``task_id`` is a
short hash of its canonical JSON, so the same run always has the same id. A *task function* is a
top-level importable callable ``fn(task) -> dict`` returning one result row (a flat mapping of
names to JSON values; numpy scalars are converted). It must take all randomness from
``task.seed`` (e.g. ``task.rng()``), so that rerunning a task reproduces its row.

:func:`run_sweep` runs the tasks and writes, in ``out_dir``:

- ``tasks/<task_id>.json``: one record per finished task, written atomically (temp file in the
  same directory, fsync, ``os.replace``) by the coordinating process as soon as the task ends.
  Failed tasks are recorded with ``status = "error"`` and the traceback.
- ``results.csv``: after all tasks, one row per task in task order (see
  :func:`experiments.results.csv_columns` for the column order).
- ``run.json``: every parameter, the task list, package versions, git commit, and the history
  of invocations (a resumed sweep has several).

Interrupted sweeps (Ctrl-C, SIGKILL, a lost node) are continued with ``resume=True``: tasks whose
record exists with status "ok" are skipped, failed or missing ones are run again.

Example::

    from experiments.sweep import Task, grid, run_sweep
    tasks = grid({"n_agents": [10, 100], "method": ["exact"]}, seeds=range(5))
    result = run_sweep(tasks, "mypkg.tasks:epsilon_task", "results/demo", workers=2)
    result.rows  # flat dicts, as in results.csv
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import importlib
import itertools
import json
import math
import os
import platform
import shutil
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from experiments.backends import make_backend
from experiments.results import (
    CSV_FILE,
    META_COLUMNS,
    RUN_FILE,
    TASKS_DIR,
    TRAILING_COLUMNS,
    atomic_write_json,
    environment_info,
    flatten_record,
    format_table,
    jsonable,
    read_record,
    remove_stale_temp_files,
    task_path,
    utc_now,
    write_csv,
)

__all__ = [
    "RESERVED_NAMES",
    "SweepDirError",
    "SweepLockedError",
    "SweepResult",
    "Task",
    "callable_name",
    "execute_task",
    "grid",
    "load_records",
    "load_tasks",
    "resolve_callable",
    "run_sweep",
    "run_task",
]

RUN_FORMAT = "collective-choice/sweep-v1"
#: Names a task parameter or a row key may not use (they are CSV columns of their own).
RESERVED_NAMES = frozenset(META_COLUMNS) | frozenset(TRAILING_COLUMNS)
_LOCK_FILE = ".lock"


# ---------------------------------------------------------------------------------------------
# Tasks
# ---------------------------------------------------------------------------------------------


def _freeze_param(value: Any, where: str) -> Any:
    """Validate a parameter value: None/bool/int/float/str, or (nested) lists/tuples of them."""
    if value is None or type(value) in (bool, int, str):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"{where}: parameter values must be finite, got {value!r}")
        return float(value)
    for kind in (bool, int, str):  # subclasses (IntEnum, StrEnum, ...) -> plain values
        if isinstance(value, kind):
            return kind(value)
    if isinstance(value, (list, tuple)):
        return tuple(_freeze_param(v, f"{where}[{i}]") for i, v in enumerate(value))
    module = type(value).__module__
    if (module == "numpy" or module.startswith("numpy.")) and hasattr(value, "item"):
        if getattr(value, "ndim", 0) == 0:
            return _freeze_param(value.item(), where)
        return _freeze_param(value.tolist(), where)
    raise TypeError(
        f"{where}: task parameters must be None, bool, int, float, str or lists of them, "
        f"got {type(value).__name__}: {value!r}"
    )


def _thaw(value: Any) -> Any:
    return [_thaw(v) for v in value] if isinstance(value, tuple) else value


@dataclass(frozen=True)
class Task:
    """One independent run of a sweep: parameters and its own seed.

    ``params`` may be given as a mapping; it is stored as a tuple of ``(name, value)`` pairs
    sorted by name (hashable, order-independent). Values are ``None``, ``bool``, ``int``,
    finite ``float``, ``str`` or (nested) tuples of them; lists are converted to tuples.
    Names are non-empty strings other than :data:`RESERVED_NAMES`.

    >>> t = Task({"n_agents": 10, "method": "exact"}, seed=3)
    >>> t["n_agents"], t.seed, len(t.task_id)
    (10, 3, 12)
    """

    params: tuple[tuple[str, Any], ...] | Mapping[str, Any] = field(default=())
    seed: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise TypeError(f"Task.seed must be an int, got {type(self.seed).__name__}")
        if self.seed < 0:
            raise ValueError(f"Task.seed must be >= 0, got {self.seed}")
        items = self.params.items() if isinstance(self.params, Mapping) else self.params
        frozen: dict[str, Any] = {}
        for item in items:
            if not (isinstance(item, tuple) and len(item) == 2):
                raise TypeError(f"Task.params: expected (name, value) pairs, got {item!r}")
            name, value = item
            if not isinstance(name, str) or not name:
                raise TypeError(f"Task.params: names must be non-empty strings, got {name!r}")
            if name in RESERVED_NAMES:
                raise ValueError(
                    f"Task.params: {name!r} is reserved (reserved: {sorted(RESERVED_NAMES)})"
                )
            if name in frozen:
                raise ValueError(f"Task.params: duplicate parameter {name!r}")
            frozen[name] = _freeze_param(value, f"Task.params[{name!r}]")
        object.__setattr__(self, "params", tuple(sorted(frozen.items())))

    @functools.cached_property
    def param_dict(self) -> dict[str, Any]:
        """The parameters as a dict (tuples stay tuples). Do not mutate."""
        return dict(self.params)

    def __getitem__(self, name: str) -> Any:
        try:
            return self.param_dict[name]
        except KeyError:
            raise KeyError(
                f"task has no parameter {name!r} (parameters: {sorted(self.param_dict)})"
            ) from None

    def get(self, name: str, default: Any = None) -> Any:
        """Parameter ``name``, or ``default`` if the task does not have it."""
        return self.param_dict.get(name, default)

    def canonical_json(self) -> str:
        """Canonical JSON of the task (sorted keys, no whitespace): the input of ``task_id``."""
        payload = {"params": {k: _thaw(v) for k, v in self.params}, "seed": self.seed}
        return json.dumps(payload, sort_keys=True, separators=(",", ":"), ensure_ascii=True)

    @functools.cached_property
    def task_id(self) -> str:
        """Stable short id: the first 12 hex digits of the SHA-256 of :meth:`canonical_json`."""
        return hashlib.sha256(self.canonical_json().encode()).hexdigest()[:12]

    def rng(self) -> Any:
        """A fresh ``numpy.random.Generator`` seeded with the task's seed."""
        import numpy as np

        return np.random.default_rng(self.seed)

    def to_dict(self) -> dict[str, Any]:
        """``{"task_id", "seed", "params"}`` with plain JSON values."""
        return {
            "task_id": self.task_id,
            "seed": self.seed,
            "params": {k: _thaw(v) for k, v in self.params},
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Task:
        """Inverse of :meth:`to_dict` (checks ``task_id`` if present)."""
        task = cls(dict(data.get("params") or {}), seed=data["seed"])
        if "task_id" in data and data["task_id"] != task.task_id:
            raise ValueError(
                f"task_id mismatch: stored {data['task_id']!r}, recomputed {task.task_id!r}"
            )
        return task

    def replace(self, *, seed: int | None = None, **params: Any) -> Task:
        """A copy with a new seed and/or some parameters changed or added."""
        return Task({**self.param_dict, **params}, seed=self.seed if seed is None else seed)

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}={v!r}" for k, v in self.params)
        return f"Task({inner}, seed={self.seed})"


def grid(
    axes: Mapping[str, Iterable[Any]],
    seeds: Iterable[int] = (0,),
    constants: Mapping[str, Any] | None = None,
) -> list[Task]:
    """The Cartesian product of ``axes`` × ``seeds`` as tasks, in a stable order.

    The first axis varies slowest and the seed fastest. ``constants`` are added to every task.

    >>> [(t["n"], t.seed) for t in grid({"n": [1, 2]}, seeds=[0, 1])]
    [(1, 0), (1, 1), (2, 0), (2, 1)]
    """
    names = list(axes)
    values = [list(axes[n]) for n in names]
    seeds = list(seeds)
    constants = dict(constants or {})
    clash = set(constants) & set(names)
    if clash:
        raise ValueError(f"grid: {sorted(clash)} given both as axes and as constants")
    return [
        Task({**constants, **dict(zip(names, combo, strict=True))}, seed=seed)
        for combo in itertools.product(*values)
        for seed in seeds
    ]


# ---------------------------------------------------------------------------------------------
# Task functions and execution
# ---------------------------------------------------------------------------------------------


def callable_name(fn: Callable[..., Any]) -> str:
    """``"module:qualname"`` of a function (how ``run.json`` records the task function).

    A function of a module run with ``python -m package.module`` is named after that module,
    not ``__main__``, so the same function has the same name however the module was started.
    """
    module = getattr(fn, "__module__", None)
    qualname = getattr(fn, "__qualname__", None)
    if not module or not qualname:
        raise TypeError(f"task function must be a named function, got {fn!r}")
    if module == "__main__":
        spec = getattr(sys.modules.get("__main__"), "__spec__", None)
        if spec is not None and spec.name and spec.name != "__main__":
            module = spec.name
    return f"{module}:{qualname}"


def resolve_callable(spec: str | Callable[..., Any]) -> Callable[..., Any]:
    """The callable named ``"package.module:function"`` (or ``spec`` itself if callable)."""
    if callable(spec):
        return spec
    if not isinstance(spec, str) or ":" not in spec:
        raise ValueError(f"expected 'package.module:function', got {spec!r}")
    module_name, _, qualname = spec.partition(":")
    obj: Any = importlib.import_module(module_name)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    if not callable(obj):
        raise TypeError(f"{spec} is not callable")
    return obj


def _check_importable(fn: Callable[..., Any]) -> tuple[str, Callable[..., Any]]:
    """Name of ``fn`` and the function workers get by importing that name (checked to be ``fn``,
    or for a ``python -m`` main module, the same function of the module imported normally)."""
    name = callable_name(fn)
    qualname = name.partition(":")[2]
    hint = (
        "task functions run in other processes and must be top-level functions of an "
        "importable module (not lambdas, nested functions or bound methods)"
    )
    if "<locals>" in qualname or "<lambda>" in qualname:
        raise TypeError(f"{name}: {hint}")
    try:
        resolved = resolve_callable(name)
    except Exception as exc:
        raise TypeError(f"{name} cannot be imported by name ({exc}); {hint}") from exc
    same_main_function = (
        getattr(fn, "__module__", None) == "__main__"
        and getattr(resolved, "__qualname__", None) == fn.__qualname__
        and getattr(getattr(resolved, "__code__", None), "co_filename", None)
        == getattr(getattr(fn, "__code__", None), "co_filename", None)
    )
    if resolved is fn or getattr(resolved, "__wrapped__", None) is fn:
        return name, fn
    if same_main_function:
        return name, resolved
    raise TypeError(f"{name} does not resolve to the given function; {hint}")


def _error_info(exc: BaseException) -> dict[str, str]:
    return {
        "type": type(exc).__name__,
        "message": str(exc),
        "traceback": "".join(traceback.format_exception(type(exc), exc, exc.__traceback__)),
    }


def _base_record(task: Task) -> dict[str, Any]:
    return {
        "task_id": task.task_id,
        "seed": task.seed,
        "params": task.to_dict()["params"],
    }


def execute_task(fn: Callable[[Task], Mapping[str, Any]] | str, task: Task) -> dict[str, Any]:
    """Run ``fn(task)`` and return the task's record (never raises for ordinary exceptions).

    The record holds the task's parameters and seed, ``status`` ("ok" or "error"), ``wall_time``
    (seconds), start/finish times, host and process id, the ``row`` (validated: a mapping with
    string keys and JSON values, no reserved names, no parameter name with a different value)
    and, for failures, ``error`` with the exception type, message and traceback.
    """
    started = utc_now()
    t0 = time.perf_counter()
    row: dict[str, Any] | None = None
    error: dict[str, str] | None = None
    try:
        result = resolve_callable(fn)(task)
        if not isinstance(result, Mapping):
            raise TypeError(
                f"task function must return a mapping (a row), got {type(result).__name__}"
            )
        row = jsonable(dict(result), "row")
        for key, value in row.items():
            if key in RESERVED_NAMES:
                raise ValueError(f"row key {key!r} is reserved for the sweep's own columns")
            if key in task.param_dict and jsonable(_thaw(task[key])) != value:
                raise ValueError(
                    f"row key {key!r} = {value!r} contradicts the task parameter "
                    f"{key!r} = {task[key]!r}"
                )
    except Exception as exc:
        row, error = None, _error_info(exc)
    wall_time = time.perf_counter() - t0
    return {
        **_base_record(task),
        "status": "ok" if error is None else "error",
        "wall_time": wall_time,
        "started": started,
        "finished": utc_now(),
        "host": platform.node(),
        "pid": os.getpid(),
        "row": row,
        "error": error,
    }


def run_task(task: Task, fn: Callable[[Task], Mapping[str, Any]] | str) -> dict[str, Any]:
    """Run one task in this process and return its record (nothing is written).

    Use it to rerun a single task of a finished sweep, e.g.
    ``run_task(load_tasks(out_dir)[3], fn)["row"]`` reproduces that task's row.
    """
    return execute_task(fn, task)


def _failure_record(task: Task, exc: BaseException) -> dict[str, Any]:
    """Record of a task whose execution could not complete (worker died, Ray error, ...)."""
    info = _error_info(exc)
    info["message"] = (
        f"{info['message']} (the task may not have run; it is retried on resume)"
        if info["message"]
        else "the task may not have run; it is retried on resume"
    )
    return {
        **_base_record(task),
        "status": "error",
        "wall_time": None,
        "started": None,
        "finished": utc_now(),
        "host": platform.node(),
        "pid": None,
        "row": None,
        "error": info,
    }


# ---------------------------------------------------------------------------------------------
# Sweep directories
# ---------------------------------------------------------------------------------------------


class SweepDirError(FileExistsError):
    """``out_dir`` holds results that this sweep would mix with or overwrite."""


class SweepLockedError(RuntimeError):
    """Another process is running a sweep in the same ``out_dir``."""


@contextlib.contextmanager
def _locked(out_dir: Path) -> Iterator[None]:
    """Hold an exclusive advisory lock on ``out_dir`` (POSIX ``flock``; no-op elsewhere)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        yield
        return
    fh = open(out_dir / _LOCK_FILE, "a+")
    try:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise SweepLockedError(
                f"another sweep is running in {out_dir} (lock {out_dir / _LOCK_FILE} is held); "
                "wait for it to finish or use another out_dir"
            ) from None
        yield
    finally:
        fh.close()


def _read_run_json(out_dir: Path) -> dict[str, Any] | None:
    path = out_dir / RUN_FILE
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise SweepDirError(
            f"{path} is unreadable ({exc}); inspect it or use another out_dir"
        ) from exc
    if not isinstance(data, dict) or data.get("format") != RUN_FORMAT:
        raise SweepDirError(f"{path} is not a collective-choice sweep file")
    return data


def load_tasks(out_dir: str | Path) -> list[Task]:
    """The task list recorded in ``out_dir/run.json``, in task order."""
    data = _read_run_json(Path(out_dir))
    if data is None:
        raise FileNotFoundError(f"no {RUN_FILE} in {out_dir}: not a sweep directory")
    return [Task.from_dict(t) for t in data["tasks"]]


def load_records(
    out_dir: str | Path, tasks: Sequence[Task] | None = None
) -> list[dict[str, Any] | None]:
    """Task records of ``out_dir`` in the order of ``tasks`` (default: ``run.json``'s list).

    ``None`` for a task without a valid record. A record whose content does not match its task
    (edited or foreign file) is treated as missing.
    """
    out_dir = Path(out_dir)
    tasks = load_tasks(out_dir) if tasks is None else tasks
    records: list[dict[str, Any] | None] = []
    for task in tasks:
        record = read_record(task_path(out_dir, task.task_id))
        if record is not None and (
            record.get("task_id") != task.task_id
            or record.get("seed") != task.seed
            or record.get("params") != task.to_dict()["params"]
        ):
            import warnings

            warnings.warn(
                f"ignoring record {task_path(out_dir, task.task_id)}: it does not match its task",
                stacklevel=2,
            )
            record = None
        records.append(record)
    return records


def _prepare_out_dir(
    out_dir: Path,
    tasks: Sequence[Task],
    fn_name: str,
    resume: bool,
    overwrite: bool,
) -> dict[str, Any] | None:
    """Check ``out_dir`` against the new sweep; clear it for ``overwrite``. Returns old run.json."""
    previous = _read_run_json(out_dir)
    tasks_dir = out_dir / TASKS_DIR
    n_records = len(list(tasks_dir.glob("*.json"))) if tasks_dir.is_dir() else 0
    is_sweep = previous is not None or tasks_dir.is_dir() or (out_dir / CSV_FILE).exists()
    other = [p.name for p in out_dir.iterdir() if p.name != _LOCK_FILE]

    if overwrite:
        if is_sweep:
            shutil.rmtree(tasks_dir, ignore_errors=True)
            for name in (RUN_FILE, CSV_FILE):
                with contextlib.suppress(FileNotFoundError):
                    (out_dir / name).unlink()
        return None

    if resume:
        if previous is None:
            return None  # a fresh start (or a sweep killed before writing run.json)
        if previous.get("fn") != fn_name:
            raise SweepDirError(
                f"cannot resume the sweep in {out_dir}: it was run with task function "
                f"{previous.get('fn')!r}, not {fn_name!r}. Use another out_dir, or "
                "overwrite=True (--overwrite) to discard it."
            )
        old_ids = [t["task_id"] for t in previous.get("tasks", [])]
        new_ids = {t.task_id for t in tasks}
        dropped = [i for i in old_ids if i not in new_ids]
        if dropped:
            raise SweepDirError(
                f"cannot resume the sweep in {out_dir}: {len(dropped)} of its {len(old_ids)} "
                f"task(s) are not in the new task list (e.g. {dropped[:3]}). A resumed sweep "
                "may add tasks but not drop any, so that results.csv stays complete. Use the "
                "same configuration, another out_dir, or overwrite=True (--overwrite)."
            )
        return previous

    if is_sweep:
        raise SweepDirError(
            f"{out_dir} already holds a sweep ({n_records} task record(s)"
            + (f", task function {previous.get('fn')}" if previous else "")
            + "). Pass resume=True (--resume) to continue it, skipping finished tasks; "
            "overwrite=True (--overwrite) to discard it; or choose another out_dir."
        )
    if other:
        raise SweepDirError(
            f"{out_dir} exists and is not empty ({len(other)} entries, e.g. {sorted(other)[:3]}) "
            "but holds no sweep. Choose an empty or new out_dir, or pass overwrite=True "
            "(--overwrite) to write the sweep alongside (nothing there is deleted)."
        )
    return None


# ---------------------------------------------------------------------------------------------
# run_sweep
# ---------------------------------------------------------------------------------------------


@dataclass
class SweepResult:
    """Outcome of :func:`run_sweep`.

    ``records`` are the task records in task order (see :func:`execute_task`); ``rows`` the
    same flattened as in ``results.csv``. ``n_run`` tasks were executed by this call and
    ``n_skipped`` were already done (resume).
    """

    out_dir: Path
    tasks: list[Task]
    records: list[dict[str, Any]]
    n_run: int
    n_skipped: int
    elapsed: float
    csv_path: Path
    run_path: Path

    @property
    def rows(self) -> list[dict[str, Any]]:
        """One flat dict per task (meta columns, parameters, row values, wall time, error)."""
        return [flatten_record(r) for r in self.records]

    @property
    def n_ok(self) -> int:
        """Number of tasks with status "ok"."""
        return sum(r["status"] == "ok" for r in self.records)

    @property
    def failed(self) -> list[dict[str, Any]]:
        """Records of the tasks that did not finish with status "ok"."""
        return [r for r in self.records if r["status"] != "ok"]

    @property
    def ok(self) -> bool:
        """True if every task finished with status "ok"."""
        return not self.failed


def summary_table(
    records: Sequence[Mapping[str, Any]],
    columns: Sequence[str] | None = None,
    max_rows: int = 30,
    max_row_columns: int = 6,
) -> str:
    """Plain-text summary of a sweep: a status line, a table of the rows, the errors."""
    rows = [flatten_record(r) for r in records]
    counts: dict[str, int] = {}
    for r in rows:
        counts[str(r["status"])] = counts.get(str(r["status"]), 0) + 1
    if columns is None:
        params = sorted({k for r in records for k in (r.get("params") or {})})
        varying = [p for p in params if len({json.dumps(r.get(p)) for r in rows}) > 1]
        row_keys = sorted(
            {k for r in records for k in (r.get("row") or {})} - set(params) - RESERVED_NAMES
        )
        columns = [
            "task_id", *varying, "seed", "status", *row_keys[:max_row_columns], "wall_time"
        ]
    total_time = sum(r.get("wall_time") or 0.0 for r in records)
    status = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
    lines = [
        f"{len(rows)} task(s): {status or 'none'}; total task time {total_time:.3g} s",
        format_table(rows, columns, max_rows=max_rows),
    ]
    failed = [r for r in records if r.get("status") != "ok"]
    for r in failed[:10]:
        err = r.get("error") or {}
        lines.append(f"  error in {r['task_id']}: {err.get('type')}: {err.get('message')}")
    if len(failed) > 10:
        lines.append(f"  ... and {len(failed) - 10} more error(s); see tasks/*.json")
    return "\n".join(lines)


def run_sweep(
    tasks: Iterable[Task],
    fn: Callable[[Task], Mapping[str, Any]] | str,
    out_dir: str | Path,
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    resume: bool = False,
    progress: bool = True,
    *,
    overwrite: bool = False,
    num_cpus: int | None = None,
    config: Any = None,
    summary: bool = True,
    summary_columns: Sequence[str] | None = None,
    start_method: str = "spawn",
    threads_per_worker: int | None = 1,
    max_tasks_per_child: int | None = None,
    ray_init_kwargs: Mapping[str, Any] | None = None,
) -> SweepResult:
    """Run every task through ``fn`` and collect the results in ``out_dir``.

    Parameters
    ----------
    tasks : the tasks, in the order of ``results.csv``; task ids must be distinct.
    fn : top-level importable task function ``fn(task) -> row`` or its name
        ``"package.module:function"``.
    out_dir : sweep directory (created if needed); see the module docstring for its layout.
    backend : ``"local"`` (process pool; ``workers=1`` runs in this process, for debugging) or
        ``"ray"`` (``ray.remote`` tasks; needs the ``ray`` extra).
    workers : local worker processes (default: :func:`experiments.backends.default_workers`);
        for Ray, the default ``num_cpus`` of a local instance.
    address : Ray cluster address; ``None`` starts a local Ray instance (or uses the one already
        initialized in this process). Ray is shut down at the end only if this call started it.
    resume : continue a sweep in ``out_dir``: tasks recorded with status "ok" are skipped, the
        others run. The task function must be the same; tasks may be added but not removed.
    progress : show a tqdm progress bar (on stderr).
    overwrite : discard an existing sweep in ``out_dir`` (only its ``tasks/``, ``run.json`` and
        ``results.csv``) and start afresh. Without ``resume`` or ``overwrite``, a non-empty
        ``out_dir`` is an error (:class:`SweepDirError`).
    num_cpus : CPUs of a local Ray instance (default ``workers``).
    config : the configuration that produced the tasks (a dataclass or mapping), stored in
        ``run.json``.
    summary : print a summary table (:func:`summary_table`) at the end; ``summary_columns``
        chooses its columns.
    start_method, threads_per_worker, max_tasks_per_child : local pool options, see
        :class:`experiments.backends.PoolBackend`.
    ray_init_kwargs : extra keyword arguments for ``ray.init``.

    Returns
    -------
    SweepResult
        with the records of all tasks (failed tasks have status "error"; this function does not
        raise for them: check ``result.ok``).

    Raises
    ------
    SweepDirError, SweepLockedError, TypeError (a non-importable task function), ValueError
    (duplicate tasks, bad options), RayNotInstalledError. ``KeyboardInterrupt`` propagates after
    the finished tasks are saved and ``run.json`` is marked "interrupted".
    """
    t_start = time.perf_counter()
    tasks = list(tasks)
    for i, task in enumerate(tasks):
        if not isinstance(task, Task):
            raise TypeError(f"tasks[{i}] is a {type(task).__name__}, not a Task")
    seen: dict[str, int] = {}
    for i, task in enumerate(tasks):
        if task.task_id in seen:
            raise ValueError(
                f"tasks[{i}] duplicates tasks[{seen[task.task_id]}] ({task!r}); "
                "every task must be distinct"
            )
        seen[task.task_id] = i
    if backend not in ("local", "ray"):
        raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
    if resume and overwrite:
        raise ValueError("resume and overwrite are mutually exclusive")
    fn_obj = resolve_callable(fn)
    in_process = backend == "local" and workers == 1
    if in_process:
        fn_name = callable_name(fn_obj)
    else:
        fn_name, fn_obj = _check_importable(fn_obj)

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with _locked(out_dir):
        previous = _prepare_out_dir(out_dir, tasks, fn_name, resume, overwrite)
        tasks_dir = out_dir / TASKS_DIR
        tasks_dir.mkdir(exist_ok=True)
        remove_stale_temp_files(tasks_dir)
        remove_stale_temp_files(out_dir)

        existing = load_records(out_dir, tasks) if resume else [None] * len(tasks)
        done = {
            t.task_id
            for t, r in zip(tasks, existing, strict=True)
            if r is not None and r["status"] == "ok"
        }
        to_run = [t for t in tasks if t.task_id not in done]

        parameters = {
            "backend": backend,
            "workers": workers,
            "address": address,
            "num_cpus": num_cpus,
            "resume": resume,
            "overwrite": overwrite,
            "start_method": start_method,
            "threads_per_worker": threads_per_worker,
            "max_tasks_per_child": max_tasks_per_child,
        }
        env = environment_info()
        invocation: dict[str, Any] = {
            "started": utc_now(),
            "finished": None,
            "status": "running",
            "parameters": parameters,
            "n_run": len(to_run),
            "n_skipped": len(done),
            "host": env["host"],
            "versions": env["versions"],
            "git": env["git"],
        }
        history = list(previous.get("invocations", [])) if previous else []
        for old in history:
            if old.get("status") == "running":  # we hold the lock, so that process is gone
                old["status"] = "aborted"
        history.append(invocation)
        config_data = jsonable(_config_mapping(config), "config") if config is not None else None
        run_info: dict[str, Any] = {
            "format": RUN_FORMAT,
            "status": "running",
            "fn": fn_name,
            "n_tasks": len(tasks),
            "counts": None,
            "parameters": parameters,
            "backend": None,
            "config": config_data,
            "created": previous.get("created") if previous else invocation["started"],
            "environment": env,
            "invocations": history,
            "tasks": [t.to_dict() for t in tasks],
        }
        run_path = out_dir / RUN_FILE
        atomic_write_json(run_path, run_info)

        def finish(status: str) -> None:
            invocation["finished"] = utc_now()
            invocation["status"] = status
            invocation["elapsed"] = time.perf_counter() - t_start
            run_info["status"] = status
            atomic_write_json(run_path, run_info)

        try:
            if to_run:
                _execute(
                    to_run,
                    fn_obj,
                    out_dir,
                    run_info,
                    n_total=len(tasks),
                    n_done=len(done),
                    progress=progress,
                    backend_kwargs={
                        "backend": backend,
                        "workers": workers,
                        "address": address,
                        "num_cpus": num_cpus,
                        "n_tasks": len(to_run),
                        "start_method": start_method,
                        "threads_per_worker": threads_per_worker,
                        "max_tasks_per_child": max_tasks_per_child,
                        "ray_init_kwargs": ray_init_kwargs,
                        "code_objects": (fn_obj, execute_task),
                    },
                )
        except BaseException:
            with contextlib.suppress(Exception):
                finish("interrupted")
            raise

        records = []
        for task, record in zip(tasks, load_records(out_dir, tasks), strict=True):
            if record is None:  # cannot normally happen: every executed task is recorded
                record = _failure_record(task, RuntimeError("no result record was written"))
            records.append(record)
        csv_path = write_csv(records, out_dir / CSV_FILE)
        counts: dict[str, int] = {}
        for r in records:
            counts[r["status"]] = counts.get(r["status"], 0) + 1
        run_info["counts"] = counts
        elapsed = time.perf_counter() - t_start
        finish("complete" if counts.get("error", 0) == 0 else "complete_with_errors")

    result = SweepResult(
        out_dir=out_dir,
        tasks=tasks,
        records=records,
        n_run=len(to_run),
        n_skipped=len(done),
        elapsed=elapsed,
        csv_path=csv_path,
        run_path=run_path,
    )
    if summary:
        print(summary_table(records, summary_columns))
        print(
            f"ran {result.n_run}, skipped {result.n_skipped} (already done) in {elapsed:.3g} s; "
            f"results: {csv_path}"
        )
        sys.stdout.flush()
    return result


def _config_mapping(config: Any) -> Any:
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        from experiments.config import to_mapping

        return to_mapping(config)
    return config


def _execute(
    to_run: Sequence[Task],
    fn: Callable[..., Any],
    out_dir: Path,
    run_info: dict[str, Any],
    *,
    n_total: int,
    n_done: int,
    progress: bool,
    backend_kwargs: dict[str, Any],
) -> None:
    """Run ``to_run`` on the chosen backend, writing each record as soon as it arrives."""
    from tqdm.auto import tqdm

    from experiments.progress import ENV_VAR, ProgressWatcher

    n_errors = 0
    bar = tqdm(
        total=n_total,
        initial=n_done,
        disable=not progress,
        desc="sweep",
        unit="task",
        dynamic_ncols=True,
    )
    # long tasks (RL trainings) report their progress through files; one status line under the bar
    watcher = status = None
    previous = os.environ.get(ENV_VAR)
    if progress:
        progress_dir = out_dir / "progress"
        progress_dir.mkdir(parents=True, exist_ok=True)
        for stale in progress_dir.glob("*.json"):
            stale.unlink()
        os.environ[ENV_VAR] = str(progress_dir)  # inherited by the pool's / local Ray's workers
        status = tqdm(total=0, position=1, bar_format="{desc}", dynamic_ncols=True, leave=False)

        def show(lines: list[str]) -> None:
            status.set_description_str(" | ".join(lines))

        watcher = ProgressWatcher(progress_dir, show)
        watcher.start()
    else:
        os.environ.pop(ENV_VAR, None)  # --no-progress: tasks stay quiet
    try:
        with make_backend(**backend_kwargs) as executor:
            run_info["backend"] = executor.describe()
            atomic_write_json(out_dir / RUN_FILE, run_info)
            for index, result in executor.run(execute_task, [(fn, t) for t in to_run]):
                task = to_run[index]
                if isinstance(result, BaseException):
                    record = _failure_record(task, result)
                elif not (isinstance(result, dict) and result.get("task_id") == task.task_id):
                    record = _failure_record(
                        task, RuntimeError(f"backend returned an invalid record: {result!r}")
                    )
                else:
                    record = result
                atomic_write_json(task_path(out_dir, task.task_id), record)
                if record["status"] != "ok":
                    n_errors += 1
                    bar.set_postfix(errors=n_errors)
                bar.update(1)
    finally:
        if watcher is not None:
            watcher.stop()
            status.close()
        if previous is None:
            os.environ.pop(ENV_VAR, None)
        else:
            os.environ[ENV_VAR] = previous
        bar.close()
