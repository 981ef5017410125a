"""Tiny deterministic task functions for the sweep tests (importable by worker processes).

Every row is a function of the task's seed and parameters only, computed with numpy, so two
runs of the same task must give identical rows. ``logged_task`` also leaves one file per
execution in ``task["log_dir"]`` (to count executions) and sleeps ``task["sleep"]`` seconds.

Run as a script to start a sweep (used by the kill-and-resume test)::

    python -m tests.experiments.dummy_tasks OUT_DIR N_TASKS SLEEP LOG_DIR WORKERS [--resume]
"""

from __future__ import annotations

import os
import sys
import time
import uuid
from pathlib import Path

import numpy as np

from experiments.sweep import Task, grid, run_sweep


def square_task(task: Task) -> dict:
    """A row from the seed: a normal draw scaled by ``n``, its square, and a small vector sum."""
    rng = task.rng()
    x = rng.normal() * task.get("n", 1)
    v = rng.integers(0, 100, size=5)
    return {"x": x, "x2": np.float64(x) ** 2, "vsum": np.int64(v.sum()), "label": f"n{task.get('n')}"}


def failing_task(task: Task) -> dict:
    """Fails for odd seeds, succeeds otherwise."""
    if task.seed % 2:
        raise RuntimeError(f"odd seed {task.seed}")
    return square_task(task)


def logged_task(task: Task) -> dict:
    """Like :func:`square_task`, logging each execution and sleeping ``task['sleep']`` s."""
    log_dir = Path(task["log_dir"])
    log_dir.mkdir(parents=True, exist_ok=True)
    (log_dir / f"{task.task_id}.{os.getpid()}.{uuid.uuid4().hex}").touch()
    time.sleep(task.get("sleep", 0.0))
    return square_task(task)


def logged_tasks(n_tasks: int, sleep: float, log_dir: str) -> list[Task]:
    """``n_tasks`` tasks for :func:`logged_task` (two values of ``n`` times seeds)."""
    return grid(
        {"n": [1, 3]},
        seeds=range(n_tasks // 2),
        constants={"sleep": sleep, "log_dir": str(log_dir)},
    )


def main(argv: list[str]) -> int:
    out_dir, n_tasks, sleep, log_dir, workers = argv[:5]
    tasks = logged_tasks(int(n_tasks), float(sleep), log_dir)
    result = run_sweep(
        tasks,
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
