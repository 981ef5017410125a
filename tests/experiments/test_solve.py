"""``collective-choice solve``: the printed equilibria against independent computations."""

from __future__ import annotations

import json
import re

import imageio.v3 as iio
import numpy as np
from scipy import optimize

from equilibrium import Empirical, binary_analysis
from equilibrium.presets import preset
from experiments import cli

ROW = re.compile(r"^\s+(\d+)\s+\(([^)]*)\)(?:\s+\(([^)]*)\))?\s+(\S+)\s+(\S+)\s+(.*)$")


def printed_rows(text: str) -> list[dict]:
    """The equilibrium table of the report: split, counts (if any), social cost, stability."""
    rows = []
    for line in text.splitlines():
        m = ROW.match(line)
        if m:
            rows.append(dict(split=np.array([float(v) for v in m[2].split(",")]),
                             counts=None if m[3] is None else [int(v) for v in m[3].split(",")],
                             social_cost=float(m[4]), residual=float(m[5]), stability=m[6]))
    return rows


def assert_png(path) -> None:
    assert path.is_file()
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = iio.imread(path)
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 200
    assert img[..., :3].std() > 5  # not blank


def closed_form_roots(ba, mu0, grid: int = 20001) -> np.ndarray:
    """Fixed points of α ↦ F_s(α)_1 from the closed form Φ(·), by a dense scan and Brent."""
    a = np.linspace(0, 1, grid)
    f = ba.fs1(a, mu0) - a
    roots = list(a[f == 0])
    for i in np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0):
        roots.append(optimize.brentq(lambda t: ba.fs1(t, mu0) - t, a[i], a[i + 1], xtol=1e-14))
    return np.sort(roots)


def test_binary_gaussian_table_plot_and_json(tmp_path, capsys):
    code = cli.main(["solve", "--preset", "paper_binary", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0
    rows = printed_rows(out)
    p = preset("paper_binary")
    game, pop = p.game(), p.population()
    ba = binary_analysis(game, pop)
    # every fixed point, by an independent method (closed form + dense scan), printed to 1e-6
    expected = closed_form_roots(ba, pop.mean)
    assert len(expected) == 3
    np.testing.assert_allclose(np.sort([r["split"][0] for r in rows]), expected, atol=1.5e-6)
    # stability: the closed-form slope of F_s at the root, |dF/dα| < 1 ⇔ stable
    for r in rows:
        a = r["split"][0]
        slope = (ba.fs1(a + 1e-7, pop.mean) - ba.fs1(a - 1e-7, pop.mean)) / 2e-7
        assert ("unstable" in r["stability"]) == (abs(slope) > 1)
    # the full-precision JSON equals a fresh game.fixed_points, in order (sorted by social cost)
    data = json.loads((tmp_path / "equilibria.json").read_text())
    fresh = game.fixed_points(pop)
    np.testing.assert_allclose([e["split"] for e in data["equilibria"]], [e.split for e in fresh],
                               atol=1e-12)
    costs = [e["social_cost"] for e in data["equilibria"]]
    assert costs == sorted(costs)
    assert data["n_evaluations"] == fresh.n_evaluations and data["method"] == fresh.method
    # binary analysis: S(Σ0) as an x1-interval; μ0 = (0.5, 5) inside, no uniqueness guarantee
    assert "S(Σ0) = {μ0 : " in out and "< μ0_1 <" in out
    lo, hi = sorted(np.array(data["binary"]["S"]) / data["binary"]["normal"][0])
    assert lo < 0.5 < hi and data["binary"]["in_S"] and not data["binary"]["unique_guaranteed"]
    assert "uniqueness guaranteed: no" in out
    assert f"{fresh.n_evaluations} split-map evaluations" in out
    assert_png(tmp_path / "fixed_point_map.png")


def test_outside_S_unique_and_guaranteed(tmp_path, capsys):
    assert cli.main(["solve", "--preset", "paper_binary_outside", "--out", str(tmp_path),
                     "--no-plot"]) == 0
    out = capsys.readouterr().out
    rows = printed_rows(out)
    p = preset("paper_binary_outside")
    ba = binary_analysis(p.game(), p.population())
    np.testing.assert_allclose([r["split"][0] for r in rows], closed_form_roots(ba, p.population().mean),
                               atol=1.5e-6)
    assert len(rows) == 1 and "uniqueness guaranteed: yes, μ0 ∉ S(Σ0)" in out
    assert not (tmp_path / "fixed_point_map.png").exists()


def test_empirical_population_brute_force(tmp_path, capsys):
    N, seed = 60, 5
    assert cli.main(["solve", "--preset", "paper_binary", "--population", "empirical",
                     "--n-agents", str(N), "--seed", str(seed), "--out", str(tmp_path)]) == 0
    rows = printed_rows(capsys.readouterr().out)
    p = preset("paper_binary")
    game = p.game()
    X0 = p.population().sample(N, np.random.default_rng(seed))
    # brute force over every split α/N: the agents' argmin choice must reproduce α
    expected = []
    for a in range(N + 1):
        lam = np.array([a / N, 1 - a / N])
        scores = X0 @ game.basins.w.T + game.basins.offsets(X0.mean(axis=0), lam)
        if int(np.sum(np.argmin(scores, axis=1) == 0)) == a:
            expected.append([a, N - a])
    assert sorted(r["counts"] for r in rows) == expected
    assert all(r["stability"].startswith("n/a") for r in rows)
    fresh = game.fixed_points(Empirical(X0))
    assert sorted(r["counts"] for r in rows) == sorted(e.counts.tolist() for e in fresh)
    assert_png(tmp_path / "fixed_point_map.png")


def test_three_targets_monte_carlo_fixed_point_and_simplex_plot(tmp_path, capsys):
    assert cli.main(["solve", "--preset", "paper_three_targets_r", "--out", str(tmp_path)]) == 0
    rows = printed_rows(capsys.readouterr().out)
    p = preset("paper_three_targets_r")
    game, pop = p.game(), p.population()
    fresh = game.fixed_points(pop)
    assert len(rows) == len(fresh) >= 1
    for r, e in zip(rows, fresh, strict=True):
        np.testing.assert_allclose(r["split"], e.split, atol=1.5e-6)
        # F_s(λ) = λ checked by Monte Carlo: 400 000 draws choose their targets along x̂_λ
        X = pop.sample(400_000, np.random.default_rng(0))
        share = np.bincount(game.basins.choice(X, pop.mean, r["split"]), minlength=3) / len(X)
        np.testing.assert_allclose(share, r["split"], atol=4e-3)
    assert_png(tmp_path / "fixed_point_map.png")


def test_config_file_overrides_and_errors(tmp_path, capsys):
    cfg = tmp_path / "solve.toml"
    cfg.write_text('preset = "paper_binary"\n[game]\nq = 0.5\n[initial]\nmean = [2.0, 0.0]\n')
    assert cli.main(["solve", "--config", str(cfg), "--out", str(tmp_path / "a"), "--no-plot"]) == 0
    data = json.loads((tmp_path / "a" / "equilibria.json").read_text())
    p = preset("paper_binary")
    game, pop = p.game(q=0.5), p.population(mean=(2.0, 0.0))
    ba = binary_analysis(game, pop)
    assert data["game"]["q"] == 0.5 and data["population"]["mean"] == [2.0, 0.0]
    np.testing.assert_allclose(sorted(e["split"][0] for e in data["equilibria"]),
                               closed_form_roots(ba, pop.mean), atol=1e-9)
    # command line beats the file
    assert cli.main(["solve", "--config", str(cfg), "--preset", "scalar_binary", "--out",
                     str(tmp_path / "b"), "--no-plot"]) == 2  # mean (2, 0) has the wrong dimension
    assert "must have shape" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text('preset = "paper_binary"\n[game]\nqq = 1.0\n')
    assert cli.main(["solve", "--config", str(bad)]) == 2
    assert "qq" in capsys.readouterr().err
    assert cli.main(["solve", "--preset", "paper_bianry"]) == 2
    assert "paper_binary" in capsys.readouterr().err  # the suggestion
