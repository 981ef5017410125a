"""``collective-choice paper --quick``: every figure, the report and its matched/unmatched numbers."""

from __future__ import annotations

import json
import re

import imageio.v3 as iio
import numpy as np
import pytest

from equilibrium.presets import preset
from experiments import cli
from experiments.paper import (
    CLOSE,
    COMPARISONS,
    FIGURES,
    MATCHED,
    NOT_MATCHED,
    PARTLY,
    REPORT,
    compare_split,
)


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    code = cli.main(["paper", "--quick", "--out", str(out)])
    return code, out


def test_every_figure_is_a_png(quick_run):
    code, out = quick_run
    assert code == 0
    assert len(FIGURES) == 9
    for name in FIGURES:
        path = out / name
        assert path.is_file(), name
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        img = iio.imread(path)
        assert img.ndim == 3 and min(img.shape[:2]) > 300, name
        assert img[..., :3].std() > 5, name  # something is drawn


def test_report_lists_figures_and_matched_unmatched_numbers(quick_run):
    _, out = quick_run
    text = (out / REPORT).read_text(encoding="utf-8")
    for name in FIGURES:
        assert f"]({name})" in text, name  # embedded image
    comps = json.loads((out / COMPARISONS).read_text(encoding="utf-8"))
    statuses = {c["status"] for c in comps}
    assert statuses <= {MATCHED, CLOSE, PARTLY, NOT_MATCHED}
    assert MATCHED in statuses and NOT_MATCHED in statuses
    # one table row per comparison, and the paper's reported numbers appear in it
    rows = [line for line in text.splitlines() if line.startswith("| Fig")]
    assert len(rows) == len(comps)
    for number in ("(564, 11, 25)", "(0.9162, 0.0258, 0.058)", "(0, 0.25, 0.75)", "(0, 0.16, 0.84)",
                   "(0.89, 0.11)", "(0.4, 0.6)", "(0, 1)", "x = −15 and x = 15"):
        assert number in text, number
    tally = re.search(r"\*\*Summary\*\*: (\d+) matched, (\d+) close, (\d+) partly, (\d+) not matched",
                      text)
    assert tally and [int(v) for v in tally.groups()] == [
        sum(c["status"] == s for c in comps) for s in (MATCHED, CLOSE, PARTLY, NOT_MATCHED)]
    assert "## Not reproduced" in text
    figures = {c["figure"] for c in comps}
    assert {"Fig 1", "Fig 2", "Fig 3", "Fig 4", "Fig 9", "Fig 10", "Fig 11"} <= figures


def _here(comps, figure, start):
    (c,) = [c for c in comps if c["figure"] == figure and c["quantity"].startswith(start)]
    return c


def _vector(text: str) -> np.ndarray:
    return np.array([float(v) for v in re.search(r"\(([^)]*)\)", text)[1].split(",")])


def test_matched_fixed_points_hold_by_monte_carlo(quick_run):
    """The reported F_s fixed points of Figs 2 and 3 are fixed points by an independent Monte Carlo."""
    _, out = quick_run
    comps = json.loads((out / COMPARISONS).read_text(encoding="utf-8"))
    cases = [("paper_three_targets", {}, _here(comps, "Fig 2", "F_s fixed point")),
             ("paper_three_targets_q", {"q": 0.0}, _here(comps, "Fig 3", "split at q = 0")),
             ("paper_three_targets_q", {"q": 4.0}, _here(comps, "Fig 3", "split at q = 4"))]
    for name, over, comp in cases:
        assert comp["status"] == MATCHED
        lam = _vector(comp["here"])
        p = preset(name)
        game, pop = p.game(**over), p.population()
        X = pop.sample(300_000, np.random.default_rng(1))
        share = np.bincount(game.basins.choice(X, pop.mean, lam / lam.sum()), minlength=3) / len(X)
        np.testing.assert_allclose(share, lam, atol=5e-3)
        np.testing.assert_allclose(lam, _vector(comp["paper"]), atol=5e-3)


def test_binary_statuses_follow_the_numbers(quick_run):
    _, out = quick_run
    comps = json.loads((out / COMPARISONS).read_text(encoding="utf-8"))
    for fig in ("Fig 9", "Fig 10", "Fig 11"):
        c = _here(comps, fig, "equilibrium")
        ours, paper = _vector(c["here"]), _vector(c["paper"])
        agrees = bool(np.all(np.abs(ours - paper) <= 0.005))
        assert (c["status"] == MATCHED) == agrees, c
    c = _here(comps, "Figs 9–11", "S(Σ0)")
    lo, hi = (float(v) for v in re.findall(r"-?\d+\.\d+", c["here"]))
    assert (c["status"] == MATCHED) == (abs(lo + 15) <= 0.5 and abs(hi - 15) <= 0.5)


def test_compare_split_precision_rules():
    assert compare_split([0.91624, 0.02576, 0.058], ("0.9162", "0.0258", "0.058")) == MATCHED
    assert compare_split([0.9169, 0.0258, 0.0573], ("0.9162", "0.0258", "0.058")) == CLOSE
    assert compare_split([0.95, 0.0, 0.05], ("0.9162", "0.0258", "0.058")) == NOT_MATCHED
    assert compare_split([0.004, 0.996], ("0", "1"), decimals=2) == MATCHED
    assert compare_split([0.006, 0.994], ("0", "1"), decimals=2) == CLOSE
    assert compare_split([0.4, 0.6], ("0", "1")) == NOT_MATCHED
