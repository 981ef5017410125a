"""Tests of the RL-task progress channel (experiments.progress) and its use by the sweep."""

from __future__ import annotations

import json

from experiments import progress


def test_reporter_writes_rate_limited_and_removes_at_the_end(tmp_path, monkeypatch):
    monkeypatch.setenv(progress.ENV_VAR, str(tmp_path))
    report = progress.task_reporter("t1", "ppo_hybrid N=2", every=0.0)
    report(0, 100)
    data = json.loads((tmp_path / "t1.json").read_text())
    assert data["done"] == 0 and data["total"] == 100 and data["remaining"] is None
    report(25, 100)
    data = json.loads((tmp_path / "t1.json").read_text())
    assert data["done"] == 25 and data["remaining"] >= 0
    line = progress.format_status(data)
    assert line.startswith("ppo_hybrid N=2: 25/100 steps (25 %)")
    slow = progress.task_reporter("t2", "x", every=3600.0)
    slow(1, 10)
    slow(5, 10)  # within the rate limit: not written
    assert json.loads((tmp_path / "t2.json").read_text())["done"] == 1
    watcher = progress.ProgressWatcher(tmp_path, lambda lines: None)
    assert len(watcher.lines()) == 2
    report(100, 100)
    assert not (tmp_path / "t1.json").exists()


def test_no_reporter_outside_a_sweep(monkeypatch):
    monkeypatch.delenv(progress.ENV_VAR, raising=False)
    assert progress.task_reporter("t", "x") is None


def test_sweep_shows_task_progress_under_its_bar(tmp_path, capsys):
    from experiments.sweep import Task, run_sweep

    out = tmp_path / "s"
    run_sweep([Task({"a": 1}, seed=0)], "tests.experiments.test_progress:_reporting_task", out_dir=out,
              workers=1, progress=True, summary=False)
    err = capsys.readouterr().err
    assert "halfway: 5/10 steps (50 %)" in err
    assert not list((out / "progress").glob("*.json"))


def _reporting_task(task):
    import time

    report = progress.task_reporter(task.task_id, "halfway", every=0.0)
    assert report is not None  # the sweep set the variable
    report(5, 10)
    time.sleep(2.5)  # the watcher polls every second
    report(10, 10)
    return {"ok": 1}
