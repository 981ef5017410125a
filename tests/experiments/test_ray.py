"""The Ray backend: a real local Ray instance (started once per module) and a fake ``ray``.

Tests using the ``ray_instance`` fixture are skipped, with the reason, only when Ray is not
importable. The others need no Ray at all.
"""

from __future__ import annotations

import json
import os
import sys
import types
from pathlib import Path

import pytest

from experiments.backends import RayNotInstalledError, import_ray
from experiments.results import read_csv
from experiments.sweep import grid, load_records, run_sweep
from tests.experiments.dummy_tasks import dying_task, flaky_task, square_task

REPO = Path(__file__).resolve().parents[2]
QUIET = {"progress": False, "summary": False}
NO_RAY = "ray is not installed (optional extra: pip install 'collective-choice[ray]')"


@pytest.fixture(scope="module")
def ray_instance():
    ray = pytest.importorskip("ray", reason=NO_RAY)
    started = False
    if not ray.is_initialized():
        pythonpath = os.pathsep.join([str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])])
        ray.init(
            num_cpus=2,
            include_dashboard=False,
            log_to_driver=False,
            runtime_env={"env_vars": {"PYTHONPATH": pythonpath}},
        )
        started = True
    yield ray
    if started:
        ray.shutdown()


def csv_without_wall_time(path: Path) -> list[dict[str, str]]:
    return [{k: v for k, v in r.items() if k != "wall_time"} for r in read_csv(path)]


def test_ray_sweep_csv_equals_local_backend(ray_instance, tmp_path):
    tasks = grid({"n": [1, 2, 5]}, seeds=range(4))
    local = run_sweep(tasks, square_task, tmp_path / "local", workers=1, **QUIET)
    remote = run_sweep(tasks, square_task, tmp_path / "ray", backend="ray", **QUIET)
    assert local.ok and remote.ok
    assert csv_without_wall_time(remote.csv_path) == csv_without_wall_time(local.csv_path)
    # Tasks really ran in Ray worker processes, not in this one.
    assert all(r["pid"] != os.getpid() for r in remote.records)
    backend = json.loads((tmp_path / "ray/run.json").read_text())["backend"]
    assert backend["backend"] == "ray" and backend["started_ray"] is False
    # run_sweep did not start this Ray instance, so it must not have shut it down.
    assert ray_instance.is_initialized()


def test_ray_errors_recorded_and_resume_skips_finished(ray_instance, tmp_path):
    flag = tmp_path / "fail"
    flag.touch()
    tasks = grid({"n": [1]}, seeds=range(4), constants={"fail_flag": str(flag)})
    out = tmp_path / "out"
    first = run_sweep(tasks, flaky_task, out, backend="ray", **QUIET)
    assert [r["status"] for r in first.records] == ["ok", "error", "ok", "error"]
    assert "flaky failure" in first.failed[0]["error"]["traceback"]
    flag.unlink()
    second = run_sweep(tasks, flaky_task, out, backend="ray", resume=True, **QUIET)
    assert second.ok and second.n_run == 2 and second.n_skipped == 2
    assert [r["row"]["x"] for r in load_records(out)] == [
        square_task(t)["x"] for t in tasks
    ]


def test_ray_worker_crash_is_recorded(ray_instance, tmp_path):
    tasks = grid({"n": [1]}, seeds=range(2))
    result = run_sweep(tasks, dying_task, tmp_path / "out", backend="ray", **QUIET)
    crashed, fine = result.records
    assert crashed["status"] == "error" and "retried on resume" in crashed["error"]["message"]
    assert fine["status"] == "ok"


# --- without a real Ray ------------------------------------------------------------------------


def test_missing_ray_gives_install_hint(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "ray", None)  # makes `import ray` raise ImportError
    with pytest.raises(RayNotInstalledError, match=r"pip install 'collective-choice\[ray\]'"):
        import_ray()
    with pytest.raises(ImportError, match="optional dependency"):
        run_sweep(grid({"n": [1]}), square_task, tmp_path / "o", backend="ray", **QUIET)


class FakeRef:
    """An object reference: hashable by identity, holding the already computed value."""

    def __init__(self, value):
        self.value = value


class FakeRay(types.ModuleType):
    """Just enough of the ``ray`` API to check who starts and stops Ray, running in-process."""

    def __init__(self, initialized: bool = False):
        super().__init__("ray")
        self.initialized = initialized
        self.calls: list[tuple] = []

    def is_initialized(self):
        return self.initialized

    def init(self, **kwargs):
        self.calls.append(("init", kwargs))
        self.initialized = True

    def shutdown(self):
        self.calls.append(("shutdown",))
        self.initialized = False

    def remote(self, **options):
        self.calls.append(("remote", options))

        def wrap(fn):
            return types.SimpleNamespace(remote=lambda *a: FakeRef(fn(*a)))

        return wrap

    def wait(self, refs, num_returns=1):
        return refs[:num_returns], refs[num_returns:]

    def get(self, ref):
        return ref.value

    def cancel(self, ref, force=False):
        pass

    def cluster_resources(self):
        return {"CPU": 2.0}


@pytest.mark.parametrize("address", [None, "ray://head:10001"])
def test_ray_started_by_run_sweep_is_shut_down(monkeypatch, tmp_path, address):
    fake = FakeRay()
    monkeypatch.setitem(sys.modules, "ray", fake)
    tasks = grid({"n": [1, 2]})
    result = run_sweep(
        tasks, square_task, tmp_path / "o", backend="ray", address=address, workers=3, **QUIET
    )
    assert result.ok
    (name, kwargs), *rest = fake.calls
    assert name == "init" and kwargs["include_dashboard"] is False
    if address is None:
        assert kwargs["num_cpus"] == 3 and "address" not in kwargs
        assert str(REPO) in kwargs["runtime_env"]["env_vars"]["PYTHONPATH"]
    else:
        assert kwargs["address"] == address and "num_cpus" not in kwargs
    assert rest[0] == ("remote", {"num_cpus": 1, "max_retries": 0})
    assert rest[-1] == ("shutdown",) and not fake.initialized


def test_ray_already_initialized_is_left_running(monkeypatch, tmp_path):
    fake = FakeRay(initialized=True)
    monkeypatch.setitem(sys.modules, "ray", fake)
    run_sweep(grid({"n": [1]}), square_task, tmp_path / "o", backend="ray", **QUIET)
    assert [c[0] for c in fake.calls] == ["remote"] and fake.initialized
