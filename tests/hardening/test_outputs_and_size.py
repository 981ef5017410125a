"""Output files share one mode; the bad-input corpus keeps at least 200 rows."""

from __future__ import annotations

import stat

from experiments.plots import figure, save
from experiments.results import atomic_write_text

from . import test_corpus_cli, test_corpus_envs, test_corpus_equilibrium


def test_png_has_the_mode_of_the_json_outputs(tmp_path):
    fig, _ = figure()
    png = save(fig, tmp_path / "f.png")
    js = atomic_write_text(tmp_path / "run.json", "{}")
    plain = tmp_path / "plain.txt"
    plain.write_text("x")  # an ordinary new file: 0666 & ~umask
    modes = {stat.S_IMODE(p.stat().st_mode) for p in (png, js, plain)}
    assert len(modes) == 1, modes


def test_corpus_has_at_least_200_cases():
    n = len(test_corpus_equilibrium.CASES) + len(test_corpus_envs.CASES) + len(test_corpus_cli.NAMES)
    assert n >= 200, n
