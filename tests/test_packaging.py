"""Packaging: the four importable packages are checked at import time, and ``tests`` is not installed."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("shadowed", ["envs", "experiments"])
def test_a_foreign_top_level_package_is_a_clear_import_error(tmp_path, shadowed):
    (tmp_path / shadowed).mkdir()
    (tmp_path / shadowed / "__init__.py").write_text("")
    code = textwrap.dedent(f"""
        import sys
        sys.path[:0] = [{str(tmp_path)!r}, {str(ROOT)!r}]
        import equilibrium
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode != 0
    assert "ImportError" in out.stderr and f"package {shadowed!r} resolves to" in out.stderr, out.stderr


def test_a_foreign_equilibrium_is_named_by_the_other_packages(tmp_path):
    (tmp_path / "equilibrium").mkdir()
    (tmp_path / "equilibrium" / "__init__.py").write_text("")
    code = f"import sys; sys.path[:0] = [{str(tmp_path)!r}, {str(ROOT)!r}]; import agents"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode != 0, out.stderr
    # the foreign package is named, either by the check in equilibrium/_packages.py (when an editable install
    # still finds this project's check module) or by the packages' own import guard
    assert ("'equilibrium' is not this project's" in out.stderr
            or ("collective-choice: the top-level package '" in out.stderr and "resolves to" in out.stderr)), out.stderr


def test_an_internal_import_error_is_not_blamed_on_another_distribution(tmp_path):
    """A broken module inside the project surfaces as itself, not as 'another distribution's package'."""
    import shutil

    for name in ("envs", "equilibrium", "agents", "experiments"):
        shutil.copytree(ROOT / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
    (tmp_path / "equilibrium" / "oracle" / "episodes.py").write_text("from .nowhere import x\n")
    code = f"import sys; sys.path.insert(0, {str(tmp_path)!r}); import agents"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode != 0 and "nowhere" in out.stderr, out.stderr
    assert "is not this project's" not in out.stderr, out.stderr


def test_this_checkout_imports():
    code = f"import sys; sys.path.insert(0, {str(ROOT)!r}); import equilibrium, envs, agents, experiments"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_tests_are_not_an_installed_package():
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    include = cfg["tool"]["setuptools"]["packages"]["find"]["include"]
    assert sorted(include) == sorted(["envs*", "equilibrium*", "agents*", "experiments*"])
    from setuptools import find_packages

    found = find_packages(str(ROOT), include=include)
    assert "tests" not in found and not any(p.startswith("tests.") for p in found)
    expected = {"envs", "equilibrium", "agents", "experiments", "equilibrium.oracle", "experiments.epsilon_study"}
    assert expected <= set(found)
