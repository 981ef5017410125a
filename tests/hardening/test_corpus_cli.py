"""Bad-input corpus, command line: usage errors exit 2 with one line on stderr, never a traceback.

Each row is an argv (run in process through ``experiments.cli.main``) with the exit code and a phrase
of the one-line message (see :mod:`tests.hardening.corpus`). Nothing here runs a real sweep: every
row fails (or dry-runs) before the first task.
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import pytest

from experiments.cli import main

from .corpus import good, run


@dataclass
class Outcome:
    code: object
    err: str
    out: str


def cli(argv, *, hide_ray=False) -> Outcome:
    err, out = io.StringIO(), io.StringIO()
    saved = sys.modules.get("ray", None), "ray" in sys.modules
    if hide_ray:
        sys.modules["ray"] = None  # import ray → ImportError, as without Ray installed
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            try:
                code = main(list(argv))
            except SystemExit as exc:  # argparse's own usage errors
                code = exc.code
    finally:
        if hide_ray:
            if saved[1]:
                sys.modules["ray"] = saved[0]
            else:
                del sys.modules["ray"]
    return Outcome(code, err.getvalue(), out.getvalue())


def usage_error(phrase):
    """Exit code 2, one line on stderr holding ``phrase``, no traceback."""
    def check(o: Outcome):
        lines = o.err.strip().splitlines()
        return (o.code == 2 and "Traceback" not in o.err and len(lines) >= 1
                and phrase.lower() in lines[-1].lower() and (len(lines) == 1 or lines[0].startswith("usage:")))
    return check


def ok_dry_run(phrase):
    def check(o: Outcome):
        return o.code == 0 and phrase in o.out and not o.err.strip()
    return check


EPS = ["epsilon", "--config", "epsilon_smoke"]


def cases(tmp):
    f = tmp / "a_file"
    f.write_text("x")
    ro = tmp / "read_only"
    ro.mkdir()
    ro.chmod(0o500)
    out = ["--out", str(tmp / "sweep")]
    rows = [
        ("resume-overwrite", [*EPS, "--resume", "--overwrite", *out],
         "--resume and --overwrite are mutually exclusive"),
        ("resume-overwrite-dry", [*EPS, "--resume", "--overwrite", "--dry-run", *out], "mutually exclusive"),
        ("out-existing-file", [*EPS, "--out", str(f)], "is an existing file, not a directory"),
        ("out-under-file", [*EPS, "--out", str(f / "sub")], "is a file, not a directory"),
        *([("out-unwritable", [*EPS, "--out", str(ro / "sub")], "is not writable")]
          if os.geteuid() != 0 else []),  # root writes anywhere: the /proc row below covers it
        ("out-unwritable-proc", [*EPS, "--out", "/proc/collective_choice_test/sub"], "is not writable"),
        ("dry-run-unknown-method", [*EPS, "--methods", "bogus", "--dry-run", *out], "unknown method(s) ['bogus']"),
        ("unknown-method", [*EPS, "--methods", "bogus", *out], "unknown method(s) ['bogus']"),
        ("n-agents-zero", [*EPS, "--n-agents", "0", "--dry-run", *out], "n_agents[0]: value 0 out of range"),
        ("n-agents-negative", [*EPS, "--n-agents", "-3", "--dry-run", *out], "out of range"),
        ("n-agents-text", [*EPS, "--n-agents", "ten", "--dry-run", *out], "expected integers like 10"),
        ("settings-unknown", [*EPS, "--settings", "bogus", "--dry-run", *out], "settings[0]: expected one of"),
        ("workers-zero", [*EPS, "--workers", "0", "--dry-run", *out], "workers: value 0 out of range"),
        ("workers-text", [*EPS, "--workers", "two", "--dry-run", *out], "invalid int value"),
        ("config-unknown", ["epsilon", "--config", "nope", "--dry-run", *out], "unknown config preset 'nope'"),
        ("config-missing-file", ["epsilon", "--config", str(tmp / "no.toml"), "--dry-run", *out],
         "config file not found"),
        ("preset-unknown", ["epsilon", "--preset", "nope", "--dry-run", *out], "unknown game preset 'nope'"),
        ("rl-profile-unknown", [*EPS, "--rl-profile", "huge", "--dry-run", *out], "invalid choice: 'huge'"),
        ("backend-unknown", [*EPS, "--backend", "slurm", "--dry-run", *out], "invalid choice: 'slurm'"),
        ("address-local", [*EPS, "--backend", "local", "--address", "x:1", "--dry-run", *out], "--address"),
        ("unknown-command-option", ["epsilon", "--bogus"], "unrecognized arguments: --bogus"),
        ("solve-unknown-preset", ["solve", "--preset", "nope"], "unknown preset 'nope'"),
        ("render-unknown-preset", ["render", "--preset", "nope", "--out", str(tmp / "r")], "nope"),
        ("paper-unknown-option", ["paper", "--bogus"], "unrecognized arguments: --bogus"),
        ("solve-nonuniform-empirical", ["solve", "--preset", "scalar_preferences", "--population", "empirical",
                                        "--out", str(tmp / "s")], "is nonuniform (section 5)"),
        ("render-nonuniform-known", ["render", "--preset", "scalar_preferences", "--setting", "known",
                                     "--out", str(tmp / "r.gif")], "setting 'known' is for the uniform presets"),
    ]
    out_cases = [good(f"cli-{name}", (lambda a=argv: cli(a)), usage_error(phrase)) for name, argv, phrase in rows]
    out_cases += [
        good("cli-ray-missing", lambda: cli([*EPS, "--methods", "exact", "--n-agents", "2", "--n-seeds", "1",
                                                  "--backend", "ray", *out], hide_ray=True),
             usage_error("needs Ray")),
        good("cli-dry-run-valid", lambda: cli([*EPS, "--dry-run", *out]), ok_dry_run("task(s)")),
        good("cli-no-command", lambda: cli([]), lambda o: o.code == 2),
        good("cli-solve-nonuniform", lambda: cli(["solve", "--preset", "scalar_preferences", "--out", str(tmp / "s")]),
             lambda o: o.code == 0 and "1 equilibrium" in o.out and "per type" in o.out),
        good("cli-render-nonuniform", lambda: cli(["render", "--preset", "scalar_preferences", "--n-agents", "8",
                                                   "--steps", "5", "--out", str(tmp / "r.gif")]),
             lambda o: o.code == 0 and "wrote" in o.out),
    ]
    return out_cases


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cli")
    yield {c.id: c for c in cases(tmp)}
    (tmp / "read_only").chmod(0o700)


NAMES = [c.id for c in cases(Path(tempfile.mkdtemp(prefix="cli_names_")))]


@pytest.mark.parametrize("name", NAMES)
def test_corpus(table, name):
    assert list(table) == NAMES
    run(table[name])
