"""Executors for sweeps: in-process, a local process pool, and Ray.

A backend runs ``call(*args)`` for every argument tuple and yields ``(index, result)`` pairs as
the calls finish (in completion order). ``result`` is the call's return value or, if the call
could not complete (a worker process died, Ray lost the task, ...), the exception instance. The
call itself is expected to catch ordinary exceptions (see ``experiments.sweep.execute_task``).

Backends are context managers: leaving the ``with`` block releases the workers; on an exception
(e.g. ``KeyboardInterrupt``) pending calls are cancelled.

Only the standard library is imported at module import time. Ray is an optional dependency,
imported when the Ray backend is created.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
import os
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = [
    "THREAD_ENV_VARS",
    "Backend",
    "InProcessBackend",
    "PoolBackend",
    "RayBackend",
    "RayNotInstalledError",
    "default_workers",
    "import_ray",
    "make_backend",
]

#: Environment variables limiting the threads of BLAS / OpenMP / torch in worker processes.
THREAD_ENV_VARS = (
    "OMP_NUM_THREADS",
    "MKL_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "NUMEXPR_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
)

Result = tuple[int, Any]


def default_workers() -> int:
    """Default number of worker processes: the CPU count, capped at 4 (modest by design)."""
    return max(1, min(4, os.cpu_count() or 1))


class RayNotInstalledError(ImportError):
    """Ray was requested but is not installed."""


def import_ray() -> Any:
    """Import and return the ``ray`` module, or raise :class:`RayNotInstalledError`."""
    try:
        import ray
    except ImportError as exc:
        raise RayNotInstalledError(
            "backend='ray' needs Ray, which is an optional dependency: "
            "pip install 'collective-choice[ray]'  (or: pip install 'ray[default]>=2.9'). "
            f"Import failed with: {exc}"
        ) from exc
    return ray


class Backend:
    """Base class: see the module docstring for the protocol."""

    name = "base"

    def run(self, call: Callable[..., Any], args: Sequence[tuple]) -> Iterator[Result]:
        """Yield ``(index, result_or_exception)`` for ``call(*args[index])`` as calls finish."""
        raise NotImplementedError

    def describe(self) -> dict[str, Any]:
        """Parameters of this backend, recorded in ``run.json``."""
        return {"backend": self.name}

    def close(self) -> None:
        """Release workers (idempotent), waiting for running calls."""

    def _abort(self) -> None:
        """Release workers without waiting (after an error or Ctrl-C)."""
        self.close()

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self._abort()


class InProcessBackend(Backend):
    """Runs every call sequentially in the calling process (``workers=1``; for debugging)."""

    name = "inprocess"

    def run(self, call: Callable[..., Any], args: Sequence[tuple]) -> Iterator[Result]:
        for index, a in enumerate(args):
            yield index, call(*a)

    def describe(self) -> dict[str, Any]:
        return {"backend": "local", "executor": "in-process", "workers": 1}


def _watch_parent(parent_pid: int, interval: float = 1.0) -> None:
    while True:
        time.sleep(interval)
        if os.getppid() != parent_pid:
            os._exit(3)


def _init_worker(threads: int | None, parent_pid: int) -> None:
    """Pool worker initializer: thread limits, and exit when the parent process disappears.

    The parent watchdog keeps a killed sweep (SIGKILL, OOM killer, lost session) from leaving
    orphaned workers computing tasks whose results nobody collects.
    """
    if threads is not None:
        for var in THREAD_ENV_VARS:
            os.environ[var] = str(threads)
        torch = sys.modules.get("torch")
        if torch is not None:  # already imported (e.g. by the parent's __main__ module)
            torch.set_num_threads(threads)
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()


class PoolBackend(Backend):
    """A local ``ProcessPoolExecutor`` with a torch-safe start method ("spawn" by default).

    Parameters
    ----------
    workers : number of worker processes (>= 1).
    start_method : "spawn" (default, portable, no inherited state) or "forkserver" (POSIX).
        "fork" is refused: forking a process that has started torch or BLAS threads can deadlock.
    threads_per_worker : value for OMP_NUM_THREADS & co. in the workers (default 1, so that
        ``workers`` processes do not oversubscribe the cores); ``None`` leaves them alone.
    max_tasks_per_child : recycle a worker after this many tasks (guards against leaks).
    """

    name = "local"

    def __init__(
        self,
        workers: int,
        start_method: str = "spawn",
        threads_per_worker: int | None = 1,
        max_tasks_per_child: int | None = None,
    ):
        if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
            raise ValueError(f"workers must be an int >= 1, got {workers!r}")
        if start_method not in ("spawn", "forkserver"):
            raise ValueError(
                f"start_method must be 'spawn' or 'forkserver', got {start_method!r} "
                "('fork' is unsafe with torch and threaded BLAS)"
            )
        main_file = getattr(sys.modules.get("__main__"), "__file__", None)
        if main_file and not os.path.exists(main_file):
            raise RuntimeError(
                f"the {start_method!r} start method re-imports the main module, but it is not a "
                f"file ({main_file!r}, e.g. a script piped to python's stdin). Run the sweep "
                "from a script file or `python -m`, or use workers=1."
            )
        self.workers = workers
        self.start_method = start_method
        self.threads_per_worker = threads_per_worker
        self.max_tasks_per_child = max_tasks_per_child
        kwargs: dict[str, Any] = {}
        if max_tasks_per_child is not None:
            kwargs["max_tasks_per_child"] = max_tasks_per_child  # Python >= 3.11
        self._pool = cf.ProcessPoolExecutor(
            max_workers=workers,
            mp_context=multiprocessing.get_context(start_method),
            initializer=_init_worker,
            initargs=(threads_per_worker, os.getpid()),
            **kwargs,
        )

    def run(self, call: Callable[..., Any], args: Sequence[tuple]) -> Iterator[Result]:
        futures = {self._pool.submit(call, *a): i for i, a in enumerate(args)}
        try:
            for future in cf.as_completed(futures):
                index = futures[future]
                try:
                    yield index, future.result()
                except Exception as exc:  # BrokenProcessPool, unpicklable result, ...
                    yield index, exc
        except BaseException:
            self._abort()
            raise

    def describe(self) -> dict[str, Any]:
        return {
            "backend": "local",
            "executor": "process-pool",
            "workers": self.workers,
            "start_method": self.start_method,
            "threads_per_worker": self.threads_per_worker,
            "max_tasks_per_child": self.max_tasks_per_child,
        }

    def _abort(self) -> None:
        """Stop now (Ctrl-C): cancel queued calls and terminate running workers."""
        procs = dict(getattr(self._pool, "_processes", None) or {})
        self._pool.shutdown(wait=False, cancel_futures=True)
        for proc in procs.values():  # private attribute: best effort, checked above
            with contextlib.suppress(Exception):
                proc.terminate()
        self._aborted = True

    def close(self) -> None:
        if not getattr(self, "_aborted", False):
            self._pool.shutdown(wait=True, cancel_futures=True)


def _code_roots(objects: Sequence[Any]) -> list[str]:
    """Directories that must be on a worker's sys.path to import the given objects' modules."""
    roots = []
    for obj in objects:
        module = sys.modules.get(getattr(obj, "__module__", "") or "")
        top = sys.modules.get((getattr(module, "__name__", "") or "").split(".")[0])
        path = getattr(top, "__file__", None)
        if not path:
            continue
        path = Path(path).resolve()
        root = path.parent.parent if path.name == "__init__.py" else path.parent
        if str(root) not in roots:
            roots.append(str(root))
    return roots


class RayBackend(Backend):
    """Submits the calls as Ray tasks (one CPU each by default).

    Parameters
    ----------
    address : Ray cluster address (``"auto"``, ``"ray://host:10001"``, ...). ``None`` connects
        to nothing: a private local Ray instance is started with ``num_cpus`` CPUs. If Ray is
        already initialized in this process, that instance is used as is.
    num_cpus : CPUs of the local instance (default: :func:`default_workers`); ignored with an
        address.
    cpus_per_task : ``num_cpus`` resource requested by each task.
    max_in_flight : at most this many tasks submitted and unfinished at once (default: all).
    init_kwargs : extra keyword arguments for ``ray.init``.
    code_objects : objects whose modules the workers must import (e.g. the task function); for a
        local instance their source roots are put on the workers' PYTHONPATH.

    ``ray.shutdown()`` is called on :meth:`close` only if this backend started Ray. For a remote
    cluster the task function's module must be importable on the cluster's nodes (install the
    package there, or pass ``init_kwargs={"runtime_env": {...}}``).
    """

    name = "ray"

    def __init__(
        self,
        address: str | None = None,
        num_cpus: int | None = None,
        cpus_per_task: float = 1,
        max_in_flight: int | None = None,
        init_kwargs: Mapping[str, Any] | None = None,
        code_objects: Sequence[Any] = (),
    ):
        ray = import_ray()
        self._ray = ray
        self.address = address
        self.cpus_per_task = cpus_per_task
        self.max_in_flight = max_in_flight
        self.started = False
        if ray.is_initialized():
            self.num_cpus = None
        else:
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": True}
            if address is None:
                self.num_cpus = default_workers() if num_cpus is None else num_cpus
                kwargs["num_cpus"] = self.num_cpus
                roots = _code_roots(code_objects)
                if roots:
                    existing = os.environ.get("PYTHONPATH")
                    path = os.pathsep.join(roots + ([existing] if existing else []))
                    kwargs["runtime_env"] = {"env_vars": {"PYTHONPATH": path}}
            else:
                self.num_cpus = None
                kwargs["address"] = address
            kwargs.update(init_kwargs or {})
            ray.init(**kwargs)
            self.started = True

    def run(self, call: Callable[..., Any], args: Sequence[tuple]) -> Iterator[Result]:
        ray = self._ray
        remote = ray.remote(num_cpus=self.cpus_per_task, max_retries=0)(call)
        limit = len(args) if self.max_in_flight is None else max(1, self.max_in_flight)
        pending: dict[Any, int] = {}
        next_index = 0
        try:
            while next_index < len(args) or pending:
                while next_index < len(args) and len(pending) < limit:
                    pending[remote.remote(*args[next_index])] = next_index
                    next_index += 1
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    index = pending.pop(ref)
                    try:
                        yield index, ray.get(ref)
                    except Exception as exc:  # RayTaskError, WorkerCrashedError, ...
                        yield index, exc
        except BaseException:
            for ref in pending:
                try:
                    ray.cancel(ref, force=True)
                except Exception:  # best effort while unwinding
                    pass
            raise

    def describe(self) -> dict[str, Any]:
        info: dict[str, Any] = {
            "backend": "ray",
            "address": self.address,
            "num_cpus": self.num_cpus,
            "cpus_per_task": self.cpus_per_task,
            "started_ray": self.started,
        }
        try:
            info["cluster_resources"] = dict(self._ray.cluster_resources())
        except Exception:
            info["cluster_resources"] = None
        return info

    def close(self) -> None:
        if self.started and self._ray.is_initialized():
            self._ray.shutdown()
        self.started = False


def make_backend(
    backend: str,
    workers: int | None = None,
    *,
    address: str | None = None,
    num_cpus: int | None = None,
    n_tasks: int | None = None,
    start_method: str = "spawn",
    threads_per_worker: int | None = 1,
    max_tasks_per_child: int | None = None,
    ray_init_kwargs: Mapping[str, Any] | None = None,
    code_objects: Sequence[Any] = (),
) -> Backend:
    """Create a backend by name: ``"local"`` (a process pool of ``min(workers, n_tasks)``
    processes; in-process if ``workers == 1``) or ``"ray"``. See the backend classes for the
    parameters.

    For Ray, ``workers`` (if given) is the default for ``num_cpus`` of a local instance.
    """
    if backend == "local":
        workers = default_workers() if workers is None else workers
        if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
            raise ValueError(f"workers must be an int >= 1, got {workers!r}")
        if workers == 1:
            return InProcessBackend()
        if n_tasks is not None:
            workers = max(1, min(workers, n_tasks))
        return PoolBackend(workers, start_method, threads_per_worker, max_tasks_per_child)
    if backend == "ray":
        return RayBackend(
            address=address,
            num_cpus=num_cpus if num_cpus is not None else workers,
            init_kwargs=ray_init_kwargs,
            code_objects=code_objects,
        )
    raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
