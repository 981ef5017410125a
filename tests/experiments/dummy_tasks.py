"""Tiny deterministic task functions for the sweep tests (importable by worker processes).

Every row is a function of the task's seed and parameters only, computed with numpy, so two
runs of the same task must give identical rows. ``logged_task`` also sleeps ``task["sleep"]``
seconds and, if the environment variable ``CC_TEST_EXEC_LOG`` names a directory, leaves one
empty file ``<task_id>.<pid>.<random>`` there per execution (to count executions).

Run as a script to start a sweep of ``logged_task`` (used by the kill-and-resume test)::

    python -m tests.experiments.dummy_tasks OUT_DIR N_TASKS SLEEP WORKERS [--resume]
"""

from __future__ import annotations

import os
import sys
import time
import uuid
from pathlib import Path

import numpy as np

from experiments.sweep import Task, grid, run_sweep

EXEC_LOG_ENV = "CC_TEST_EXEC_LOG"


def square_task(task: Task) -> dict:
    """A row from the seed: a normal draw scaled by ``n``, its square, and an integer sum."""
    rng = task.rng()
    x = rng.normal() * task.get("n", 1)
    v = rng.integers(0, 100, size=5)
    return {
        "x": x,
        "x2": np.float64(x) ** 2,
        "vsum": np.int64(v.sum()),
        "label": f"n{task.get('n')}",
        "tiny": float(rng.uniform()) * 1e-300,  # exercises exact float round trips
    }


def logged_task(task: Task) -> dict:
    """Like :func:`square_task`, logging each execution and sleeping ``task['sleep']`` s."""
    log_dir = os.environ.get(EXEC_LOG_ENV)
    if log_dir:
        Path(log_dir).mkdir(parents=True, exist_ok=True)
        (Path(log_dir) / f"{task.task_id}.{os.getpid()}.{uuid.uuid4().hex}").touch()
    time.sleep(task.get("sleep", 0.0))
    return square_task(task)


def flaky_task(task: Task) -> dict:
    """Fails for odd seeds while the file ``task['fail_flag']`` exists; logs executions."""
    if task.seed % 2 and Path(task["fail_flag"]).exists():
        raise RuntimeError(f"flaky failure for seed {task.seed}")
    return logged_task(task)


def dying_task(task: Task) -> dict:
    """Kills its worker process for seed 0 (simulates a segfault / OOM kill)."""
    if task.seed == 0:
        os._exit(13)
    time.sleep(0.2)
    return square_task(task)


def interrupting_task(task: Task) -> dict:
    """Raises KeyboardInterrupt (as Ctrl-C would) for seed 2."""
    if task.seed == 2:
        raise KeyboardInterrupt
    return square_task(task)


def bad_row_task(task: Task) -> object:
    """Returns rows the sweep must reject, depending on ``task['kind']``."""
    kind = task["kind"]
    if kind == "reserved":
        return {"status": 1}
    if kind == "not_a_mapping":
        return [1, 2]
    if kind == "unserializable":
        return {"obj": object()}
    if kind == "contradicts_param":
        return {"kind": "something else"}
    return {"kind": kind, "arr": np.arange(3), "flag": np.bool_(True)}


def logged_tasks(n_tasks: int, sleep: float) -> list[Task]:
    """``n_tasks`` (even) tasks for :func:`logged_task`: two values of ``n`` times seeds."""
    return grid({"n": [1, 3]}, seeds=range(n_tasks // 2), constants={"sleep": sleep})


def main(argv: list[str]) -> int:
    out_dir, n_tasks, sleep, workers = argv[:4]
    result = run_sweep(
        logged_tasks(int(n_tasks), float(sleep)),
        logged_task,
        out_dir,
        workers=int(workers),
        resume="--resume" in argv,
        progress=False,
        summary=False,
    )
    return 0 if result.ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
