"""Progress of long tasks (RL trainings) shown under the sweep's bar, on every backend.

A task reports with :func:`task_reporter`: a function ``report(done, total)`` that writes a small JSON
file ``<sweep out>/progress/<task_id>.json`` (atomically, at most once per ``every`` seconds) with
the task's label, ``done`` of ``total`` units (training steps), the elapsed time and an estimate of the
remaining time. The sweep driver (:func:`experiments.sweep.run_sweep`) points the workers at that
directory through the environment variable :data:`ENV_VAR` (set before the local pool or the local Ray
instance starts its workers, which inherit it) and runs a :class:`ProgressWatcher` thread that reads the
files every second and shows one status line per running task under the sweep's bar. Finished tasks
remove their file. Without the variable (a task run outside a sweep, or ``--no-progress``) the reporter
is None and nothing is written. On a multi-machine Ray cluster the files are on the workers' disks, so
the driver shows nothing for remote tasks (their results are unaffected).
"""

from __future__ import annotations

import contextlib
import json
import os
import threading
import time
from collections.abc import Callable
from pathlib import Path

__all__ = ["ENV_VAR", "ProgressWatcher", "format_status", "task_reporter"]

ENV_VAR = "COLLECTIVE_CHOICE_PROGRESS_DIR"


def task_reporter(task_id: str, label: str, every: float = 2.0) -> Callable[[int, int], None] | None:
    """``report(done, total)`` for the task ``task_id`` (module docstring), or None outside a sweep.

    ``report(total, total)`` (the last call) removes the task's file.
    """
    root = os.environ.get(ENV_VAR)
    if not root:
        return None
    path = Path(root) / f"{task_id}.json"
    t0 = time.perf_counter()
    last = [-float("inf")]

    def report(done: int, total: int) -> None:
        now = time.perf_counter()
        if done >= total:
            with contextlib.suppress(OSError):
                path.unlink()
            return
        if now - last[0] < every:
            return
        last[0] = now
        elapsed = now - t0
        remaining = elapsed * (total - done) / done if done > 0 else None
        data = {"label": label, "done": int(done), "total": int(total), "elapsed": elapsed,
                "remaining": remaining}
        tmp = path.with_name(path.name + ".tmp")
        with contextlib.suppress(OSError):
            tmp.write_text(json.dumps(data))
            os.replace(tmp, path)

    return report


def format_status(data: dict) -> str:
    """One status line: ``label: done/total steps (p %), elapsed s, ~remaining s left``."""
    done, total = int(data["done"]), int(data["total"])
    rem = data.get("remaining")
    left = f", ~{rem:.0f} s left" if rem is not None else ""
    return (f"{data['label']}: {done:,}/{total:,} steps ({100 * done / max(total, 1):.0f} %), "
            f"{data['elapsed']:.0f} s{left}")


class ProgressWatcher(threading.Thread):
    """Reads the progress files of ``directory`` every ``interval`` s and calls ``show(lines)``."""

    def __init__(self, directory: str | Path, show: Callable[[list[str]], None], interval: float = 1.0):
        super().__init__(daemon=True)
        self.directory = Path(directory)
        self.show = show
        self.interval = float(interval)
        self._stop_event = threading.Event()

    def lines(self) -> list[str]:
        out = []
        for f in sorted(self.directory.glob("*.json")):
            try:
                out.append(format_status(json.loads(f.read_text())))
            except (OSError, ValueError, KeyError, TypeError):
                continue  # a file being replaced or removed
        return out

    def run(self) -> None:
        while not self._stop_event.wait(self.interval):
            self.show(self.lines())

    def stop(self) -> None:
        self._stop_event.set()
        self.join(timeout=5)
