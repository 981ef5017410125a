"""Sweep runner: tasks, atomic records, kill-and-resume, reproducibility, results files."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from experiments import results
from experiments.results import atomic_write_text, format_table, read_csv
from experiments.sweep import (
    SweepDirError,
    SweepLockedError,
    Task,
    _locked,
    grid,
    load_records,
    load_tasks,
    run_sweep,
    run_task,
)
from tests.experiments import dummy_tasks
from tests.experiments.dummy_tasks import (
    EXEC_LOG_ENV,
    bad_row_task,
    dying_task,
    flaky_task,
    interrupting_task,
    logged_task,
    logged_tasks,
    square_task,
)

REPO = Path(__file__).resolve().parents[2]
QUIET = {"progress": False, "summary": False}


def csv_without(path: Path, *drop: str) -> list[dict[str, str]]:
    return [{k: v for k, v in row.items() if k not in drop} for row in read_csv(path)]


def executions(log_dir: Path) -> dict[str, int]:
    counts: dict[str, int] = {}
    for p in log_dir.glob("*.*.*") if log_dir.is_dir() else []:
        task_id = p.name.split(".")[0]
        counts[task_id] = counts.get(task_id, 0) + 1
    return counts


def expected_row(task: Task) -> dict:
    """The row computed independently of the sweep machinery: numpy, from the seed."""
    rng = np.random.default_rng(task.seed)
    x = rng.normal() * task.get("n", 1)
    v = rng.integers(0, 100, size=5)
    return {
        "x": float(x),
        "x2": float(x) ** 2,
        "vsum": int(v.sum()),
        "label": f"n{task.get('n')}",
        "tiny": float(rng.uniform()) * 1e-300,
    }


# --- tasks -----------------------------------------------------------------------------------


def test_task_id_is_stable_order_independent_and_distinguishing():
    a = Task({"n": 10, "method": "exact", "v": [1, 2]}, seed=3)
    b = Task({"v": (1, 2), "method": "exact", "n": 10}, seed=3)
    assert a == b and a.task_id == b.task_id and hash(a) == hash(b)
    assert len(a.task_id) == 12 and int(a.task_id, 16) >= 0
    others = [
        a.replace(seed=4),
        a.replace(n=11),
        a.replace(method="ppo"),
        a.replace(v=(2, 1)),
        a.replace(extra=None),
        Task({"n": 10.0, "method": "exact", "v": [1, 2]}, seed=3),
    ]
    assert len({t.task_id for t in [a, *others]}) == len(others) + 1
    assert Task.from_dict(json.loads(json.dumps(a.to_dict()))) == a


def test_task_id_is_the_same_in_a_fresh_interpreter():
    task = Task({"n": 10, "setting": "known", "x": 0.1, "t": (1, "a")}, seed=7)
    code = (
        "from experiments.sweep import Task;"
        "print(Task({'t': [1, 'a'], 'x': 0.1, 'setting': 'known', 'n': 10}, seed=7).task_id)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=REPO,
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONHASHSEED": "12345"},
        check=True,
    )
    assert out.stdout.strip() == task.task_id


@pytest.mark.parametrize(
    ("params", "seed", "error", "match"),
    [
        ({"status": 1}, 0, ValueError, "reserved"),
        ({"seed": 1}, 0, ValueError, "reserved"),
        ({"x": float("nan")}, 0, ValueError, "finite"),
        ({"x": {"a": 1}}, 0, TypeError, "task parameters must be"),
        ({"": 1}, 0, TypeError, "non-empty"),
        ({}, -1, ValueError, "seed"),
        ({}, 1.0, TypeError, "seed"),
        ({}, True, TypeError, "seed"),
    ],
)
def test_task_validation(params, seed, error, match):
    with pytest.raises(error, match=match):
        Task(params, seed=seed)


def test_task_accessors_and_numpy_params():
    t = Task({"n": np.int64(5), "w": np.array([0.5, 1.5])}, seed=2)
    assert t["n"] == 5 and type(t["n"]) is int and t["w"] == (0.5, 1.5)
    assert t.get("missing", 9) == 9
    with pytest.raises(KeyError, match="parameters"):
        t["missing"]
    assert t.rng().normal() == np.random.default_rng(2).normal()


def test_grid_order_and_constants():
    tasks = grid({"a": [1, 2], "b": ["x", "y"]}, seeds=[5, 6], constants={"c": 0})
    assert [(t["a"], t["b"], t.seed) for t in tasks] == [
        (a, b, s) for a in (1, 2) for b in ("x", "y") for s in (5, 6)
    ]
    assert all(t["c"] == 0 for t in tasks)
    with pytest.raises(ValueError, match="both"):
        grid({"a": [1]}, constants={"a": 2})


# --- running sweeps --------------------------------------------------------------------------


@pytest.mark.parametrize("workers", [1, 2])
def test_sweep_rows_match_independent_computation(tmp_path, workers):
    tasks = grid({"n": [1, 2, 5]}, seeds=range(3))
    result = run_sweep(tasks, square_task, tmp_path / "out", workers=workers, **QUIET)
    assert result.ok and result.n_run == 9 and result.n_skipped == 0
    rows = read_csv(tmp_path / "out" / "results.csv")
    assert [r["task_id"] for r in rows] == [t.task_id for t in tasks]  # task order
    assert list(rows[0]) == [
        "task_id", "status", "seed", "n", "label", "tiny", "vsum", "x", "x2", "wall_time", "error"
    ]
    for task, row, record in zip(tasks, rows, result.records, strict=True):
        exp = expected_row(task)
        assert record["row"] == exp  # exact, including float bits
        assert float(row["x"]) == exp["x"] and float(row["tiny"]) == exp["tiny"]
        assert int(row["vsum"]) == exp["vsum"] and row["label"] == exp["label"]
        assert row["status"] == "ok" and int(row["seed"]) == task.seed and row["error"] == ""
        assert float(row["wall_time"]) >= 0


def test_local_pool_and_in_process_give_identical_csv(tmp_path):
    tasks = grid({"n": [1, 3]}, seeds=range(4))
    run_sweep(tasks, square_task, tmp_path / "a", workers=1, **QUIET)
    run_sweep(tasks, "tests.experiments.dummy_tasks:square_task", tmp_path / "b", workers=2, **QUIET)
    assert csv_without(tmp_path / "a/results.csv", "wall_time") == csv_without(
        tmp_path / "b/results.csv", "wall_time"
    )


def test_kill_midway_then_resume_equals_uninterrupted_run(tmp_path, monkeypatch):
    """SIGKILL a sweep process while tasks run; resume; compare with an uninterrupted run."""
    n_tasks, sleep = 12, 0.3
    tasks = logged_tasks(n_tasks, sleep)

    # Reference: uninterrupted run of the same tasks.
    monkeypatch.setenv(EXEC_LOG_ENV, str(tmp_path / "ref_log"))
    reference = run_sweep(tasks, logged_task, tmp_path / "ref", workers=2, **QUIET)
    assert reference.ok
    assert executions(tmp_path / "ref_log") == {t.task_id: 1 for t in tasks}

    # Interrupted run in a subprocess, killed with SIGKILL once some task files exist.
    out, log = tmp_path / "out", tmp_path / "log"
    env = {**os.environ, EXEC_LOG_ENV: str(log)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "tests.experiments.dummy_tasks", str(out), str(n_tasks),
         str(sleep), "2"],
        cwd=REPO,
        env=env,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        deadline = time.monotonic() + 60
        while len(list((out / "tasks").glob("*.json"))) < 4:
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "sweep subprocess made no progress"
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)

        done_before = {p.stem for p in (out / "tasks").glob("*.json")}
        assert 4 <= len(done_before) < n_tasks, "the kill did not happen midway"
        assert not (out / "results.csv").exists()
        assert json.loads((out / "run.json").read_text())["status"] == "running"
        # Every record on disk is complete and valid (atomic writes), whatever the kill timing.
        for p in (out / "tasks").glob("*.json"):
            assert json.loads(p.read_text())["status"] == "ok"

        # The orphaned pool workers notice their parent's death and exit.
        worker_pids = {int(p.name.split(".")[1]) for p in log.iterdir()}
        assert proc.pid not in worker_pids and worker_pids
        deadline = time.monotonic() + 15
        while any(_alive(pid) for pid in worker_pids):
            assert time.monotonic() < deadline, "orphaned workers kept running"
            time.sleep(0.1)
    finally:
        with_pgid_kill(proc)

    before = executions(log)
    monkeypatch.setenv(EXEC_LOG_ENV, str(log))
    resumed = run_sweep(tasks, logged_task, out, workers=2, resume=True, **QUIET)
    after = executions(log)

    assert resumed.ok and resumed.n_skipped == len(done_before)
    assert resumed.n_run == n_tasks - len(done_before)
    # Same rows, same values, same order, nothing lost or duplicated.
    assert csv_without(out / "results.csv", "wall_time") == csv_without(
        reference.csv_path, "wall_time"
    )
    assert len({r["task_id"] for r in read_csv(out / "results.csv")}) == n_tasks
    # Finished tasks were not re-run; every unfinished one ran exactly once on resume.
    for task in tasks:
        new_runs = after.get(task.task_id, 0) - before.get(task.task_id, 0)
        if task.task_id in done_before:
            assert after[task.task_id] == 1 and new_runs == 0
        else:
            assert new_runs == 1
    assert not list((out / "tasks").glob(".tmp-*"))
    run_info = json.loads((out / "run.json").read_text())
    assert [i["status"] for i in run_info["invocations"]] == ["aborted", "complete"]
    assert run_info["status"] == "complete"


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


def with_pgid_kill(proc: subprocess.Popen) -> None:
    """Clean up the test's own subprocess group (no-op if everything already exited)."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    if proc.poll() is None:
        proc.wait(timeout=10)
    if proc.stderr:
        proc.stderr.close()


def test_rerunning_a_single_task_reproduces_its_row(tmp_path):
    tasks = grid({"n": [2, 7]}, seeds=[0, 11, 12345])
    run_sweep(tasks, square_task, tmp_path / "out", workers=2, **QUIET)
    stored = load_tasks(tmp_path / "out")
    assert stored == tasks
    rows = {r["task_id"]: r for r in read_csv(tmp_path / "out/results.csv")}
    for task in (stored[1], stored[4]):
        record = run_task(task, square_task)
        assert record["status"] == "ok"
        on_disk = json.loads((tmp_path / "out/tasks" / f"{task.task_id}.json").read_text())
        assert record["row"] == on_disk["row"]
        assert float(rows[task.task_id]["x2"]) == record["row"]["x2"]


def test_failed_tasks_are_recorded_and_rerun_on_resume(tmp_path, monkeypatch):
    flag = tmp_path / "fail"
    flag.touch()
    log = tmp_path / "log"
    monkeypatch.setenv(EXEC_LOG_ENV, str(log))
    tasks = grid({"n": [1]}, seeds=range(6), constants={"fail_flag": str(flag)})
    first = run_sweep(tasks, flaky_task, tmp_path / "out", workers=2, **QUIET)
    assert not first.ok and [r["status"] for r in first.records] == ["ok", "error"] * 3
    err = first.failed[0]["error"]
    assert err["type"] == "RuntimeError" and "flaky failure" in err["message"]
    assert "Traceback" in err["traceback"] and "flaky_task" in err["traceback"]
    rows = read_csv(tmp_path / "out/results.csv")
    assert len(rows) == 6 and rows[1]["error"].startswith("RuntimeError: flaky failure")
    assert rows[1]["x"] == ""
    assert json.loads((tmp_path / "out/run.json").read_text())["counts"] == {"ok": 3, "error": 3}

    flag.unlink()
    second = run_sweep(tasks, flaky_task, tmp_path / "out", workers=2, resume=True, **QUIET)
    assert second.ok and second.n_run == 3 and second.n_skipped == 3
    # Even seeds ran once (first call); odd seeds failed before logging, then ran once.
    assert executions(log) == {t.task_id: 1 for t in tasks}
    assert [r["x"] for r in read_csv(tmp_path / "out/results.csv")] == [
        repr(expected_row(t)["x"]) for t in tasks
    ]


def test_worker_death_is_recorded_not_fatal(tmp_path):
    tasks = grid({"n": [1]}, seeds=range(3))
    result = run_sweep(tasks, dying_task, tmp_path / "out", workers=2, **QUIET)
    assert not result.ok
    dead = result.records[0]
    assert dead["status"] == "error" and dead["error"]["type"] == "BrokenProcessPool"
    assert "retried on resume" in dead["error"]["message"]
    assert (tmp_path / "out/results.csv").exists()


def test_invalid_rows_become_errors(tmp_path):
    kinds = ["reserved", "not_a_mapping", "unserializable", "contradicts_param", "fine"]
    tasks = grid({"kind": kinds})
    result = run_sweep(tasks, bad_row_task, tmp_path / "out", workers=1, **QUIET)
    statuses = {r["params"]["kind"]: r["status"] for r in result.records}
    assert statuses == {k: "ok" if k == "fine" else "error" for k in kinds}
    fine = result.records[-1]["row"]
    assert fine == {"kind": "fine", "arr": [0, 1, 2], "flag": True}


@pytest.mark.parametrize("workers", [1, 2])
def test_keyboard_interrupt_keeps_finished_tasks_and_marks_run(tmp_path, workers):
    tasks = grid({"n": [1]}, seeds=range(4))
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(tasks, interrupting_task, out, workers=workers, **QUIET)
    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "interrupted" and info["invocations"][0]["status"] == "interrupted"
    done = [r is not None for r in load_records(out)]
    assert done[2] is False
    if workers == 1:
        assert done == [True, True, False, False]
    assert not (out / "results.csv").exists()


def test_empty_sweep_writes_header_only_csv(tmp_path):
    result = run_sweep([], square_task, tmp_path / "o", **QUIET)
    assert result.ok and result.records == []
    assert (tmp_path / "o/results.csv").read_text().splitlines() == [
        "task_id,status,seed,wall_time,error"
    ]


def test_numpy_subclass_values_are_stored_as_plain_python(tmp_path):
    t = Task({"w": np.float64(0.5), "k": np.int32(3), "b": np.bool_(True)})
    assert [type(v) for _, v in t.params] == [bool, int, float]
    record = run_task(t, square_task)
    assert record["status"] == "ok"
    assert all(type(v) in (int, float, str) for v in record["row"].values())


# --- sweep directory protections -------------------------------------------------------------


def test_existing_sweep_needs_resume_or_overwrite(tmp_path):
    tasks = grid({"n": [1, 2]}, seeds=[0])
    out = tmp_path / "out"
    run_sweep(tasks, square_task, out, workers=1, **QUIET)
    with pytest.raises(SweepDirError, match="resume=True"):
        run_sweep(tasks, square_task, out, workers=1, **QUIET)
    with pytest.raises(SweepDirError, match="task function"):
        run_sweep(tasks, logged_task, out, workers=1, resume=True, **QUIET)
    with pytest.raises(SweepDirError, match="not in the new task list"):
        run_sweep(tasks[:1], square_task, out, workers=1, resume=True, **QUIET)
    # Adding tasks on resume runs only the new ones.
    more = grid({"n": [1, 2, 3]}, seeds=[0])
    extended = run_sweep(more, square_task, out, workers=1, resume=True, **QUIET)
    assert extended.n_skipped == 2 and extended.n_run == 1
    assert len(read_csv(out / "results.csv")) == 3
    # Overwrite discards the old records.
    fresh = run_sweep(tasks[:1], square_task, out, workers=1, overwrite=True, **QUIET)
    assert fresh.n_run == 1 and len(list((out / "tasks").glob("*.json"))) == 1
    with pytest.raises(ValueError, match="mutually exclusive"):
        run_sweep(tasks, square_task, out, resume=True, overwrite=True, **QUIET)


def test_non_sweep_non_empty_dir_is_refused_and_never_deleted(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(SweepDirError, match="not empty"):
        run_sweep(grid({"n": [1]}), square_task, tmp_path, workers=1, **QUIET)
    run_sweep(grid({"n": [1]}), square_task, tmp_path, workers=1, overwrite=True, **QUIET)
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_duplicate_tasks_and_unimportable_functions_are_rejected(tmp_path):
    t = Task({"n": 1})
    with pytest.raises(ValueError, match="duplicates"):
        run_sweep([t, Task({"n": 1})], square_task, tmp_path / "a", **QUIET)

    def local_fn(task):
        return {"v": 1}

    with pytest.raises(TypeError, match="top-level"):
        run_sweep([t], local_fn, tmp_path / "b", workers=2, **QUIET)
    with pytest.raises(TypeError, match="top-level"):
        run_sweep([t], lambda task: {}, tmp_path / "c", backend="ray", **QUIET)
    # In-process (workers=1) any callable works: handy for debugging.
    assert run_sweep([t], local_fn, tmp_path / "d", workers=1, **QUIET).records[0]["row"] == {
        "v": 1
    }


def test_concurrent_sweeps_in_one_dir_are_refused(tmp_path):
    tmp_path.mkdir(exist_ok=True)
    with _locked(tmp_path), pytest.raises(SweepLockedError):
        run_sweep(grid({"n": [1]}), square_task, tmp_path, workers=1, **QUIET)


def test_corrupt_record_is_ignored_and_task_rerun(tmp_path):
    tasks = grid({"n": [1]}, seeds=range(3))
    out = tmp_path / "out"
    run_sweep(tasks, square_task, out, workers=1, **QUIET)
    victim = out / "tasks" / f"{tasks[1].task_id}.json"
    victim.write_text(victim.read_text()[:40])  # a torn, non-atomic write
    with pytest.warns(UserWarning, match="unreadable"):
        result = run_sweep(tasks, square_task, out, workers=1, resume=True, **QUIET)
    assert result.n_run == 1 and result.ok
    assert load_records(out)[1]["row"] == expected_row(tasks[1])


# --- results files ---------------------------------------------------------------------------


def test_atomic_write_keeps_old_content_when_interrupted(tmp_path, monkeypatch):
    path = tmp_path / "f.json"
    atomic_write_text(path, "old")

    def boom(src, dst):
        raise KeyboardInterrupt

    monkeypatch.setattr(results.os, "replace", boom)
    with pytest.raises(KeyboardInterrupt):
        atomic_write_text(path, "new content")
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["f.json"]  # temp file removed


def test_run_json_records_parameters_tasks_versions(tmp_path):
    tasks = grid({"n": [1, 2]}, seeds=[0, 1])
    run_sweep(
        tasks, square_task, tmp_path / "out", workers=2, config={"study": "demo"}, **QUIET
    )
    info = json.loads((tmp_path / "out/run.json").read_text())
    assert info["status"] == "complete" and info["fn"] == "tests.experiments.dummy_tasks:square_task"
    assert info["tasks"] == [t.to_dict() for t in tasks] and info["n_tasks"] == 4
    assert info["config"] == {"study": "demo"} and info["counts"] == {"ok": 4}
    assert info["parameters"]["workers"] == 2 and info["backend"]["executor"] == "process-pool"
    versions = info["environment"]["versions"]
    for name in ("python", "numpy", "scipy", "torch", "gymnasium", "pettingzoo",
                 "stable-baselines3", "ray", "collective-choice"):
        assert name in versions
    assert versions["numpy"] == np.__version__
    git = info["environment"]["git"]
    if git is not None:
        assert len(git["commit"]) == 40


def test_summary_is_printed(tmp_path, capsys):
    run_sweep(grid({"n": [1, 2]}), square_task, tmp_path / "o", workers=1, progress=False)
    out = capsys.readouterr().out
    assert "2 task(s): 2 ok" in out and "results.csv" in out and "label" in out


def test_format_table():
    text = format_table(
        [{"name": "a", "v": 1.23456, "n": 10}, {"name": "bbb", "n": 2, "v": None}],
        ["name", "n", "v"],
    )
    assert text.splitlines() == [
        "name   n      v",
        "----  --  -----",
        "a     10  1.235",
        "bbb    2",
    ]
    many = format_table([{"i": i} for i in range(5)], max_rows=2)
    assert many.splitlines()[-1] == "... (3 more rows)" and len(many.splitlines()) == 5


def test_script_entry_point_of_dummy_sweep(tmp_path):
    assert dummy_tasks.main([str(tmp_path / "o"), "2", "0", "1"]) == 0
    with open(tmp_path / "o/results.csv", newline="") as fh:
        assert len(list(csv.DictReader(fh))) == 2
