"""Shared plotting helpers: one style for the figures of ``solve``, ``paper`` and others.

Figures are drawn on :class:`matplotlib.figure.Figure` objects with the Agg canvas: no pyplot, no
display, no global state, safe in worker processes. The pieces:

* :func:`figure` / :func:`save` — a constrained-layout figure in the project style, written to PNG
  atomically (a temporary file renamed into place).
* :func:`target_color` — the colour of target p_j, the same in every figure.
* :func:`plot_trajectories` — agents' state trajectories (K+1, N, 2) coloured by chosen target,
  the targets, the anticipated mean x̂ and the realized mean x̄.
* :func:`plot_split_map` — α ↦ F(α, 1−α)_1 of a binary game with the diagonal and the fixed
  points (filled: stable, open: unstable, grey: stability not defined).
* :func:`plot_simplex_field` — a scalar field on the simplex Δ_3 (e.g. |F_s(λ) − λ|) in
  barycentric coordinates, with points (fixed points) marked.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib import rc_context
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from experiments.results import set_default_mode

__all__ = [
    "ANTICIPATED_STYLE",
    "REALIZED_STYLE",
    "STYLE",
    "figure",
    "plot_simplex_field",
    "plot_split_map",
    "plot_trajectories",
    "save",
    "simplex_xy",
    "target_color",
]

#: rc parameters of every project figure
STYLE = {
    "font.size": 9.0,
    "axes.titlesize": 10.0,
    "axes.labelsize": 9.0,
    "legend.fontsize": 8.0,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "axes.grid": True,
    "grid.alpha": 0.25,
    "grid.linewidth": 0.6,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "figure.dpi": 110,
    "savefig.dpi": 130,
}

_TARGET_COLORS = ("#1f77b4", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf",
                  "#bcbd22")
ANTICIPATED_STYLE = dict(color="black", linestyle="--", linewidth=2.2, label="anticipated x̂")
REALIZED_STYLE = dict(color="#ff7f0e", linestyle="-", linewidth=1.4, label="realized mean x̄")


def target_color(j: int) -> str:
    """Colour of target p_{j+1} (0-based index ``j``), cycling after eight targets."""
    return _TARGET_COLORS[int(j) % len(_TARGET_COLORS)]


def figure(nrows: int = 1, ncols: int = 1, *, size: tuple[float, float] | None = None,
           squeeze: bool = True, **subplot_kw):
    """A constrained-layout :class:`Figure` on an Agg canvas and its axes (``squeeze`` as pyplot).

    ``size`` defaults to 4.6 × 4.0 inches per panel.
    """
    if size is None:
        size = (4.6 * ncols, 4.0 * nrows)
    with rc_context(STYLE):
        fig = Figure(figsize=size, layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(nrows, ncols, squeeze=squeeze, subplot_kw=subplot_kw or None)
    return fig, axes


def save(fig: Figure, path: str | Path) -> Path:
    """Write ``fig`` as PNG to ``path`` (parent folders created, atomic rename); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.stem + ".", suffix=".png.tmp", dir=path.parent)
    os.close(fd)
    try:
        with rc_context(STYLE):
            fig.savefig(tmp, format="png")
        set_default_mode(tmp)  # mkstemp made it 0600; the other outputs are 0644
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def plot_trajectories(ax, X: np.ndarray, *, choice: np.ndarray, targets: np.ndarray,
                      anticipated: np.ndarray | None = None, realized: np.ndarray | None = None,
                      highlight: np.ndarray | None = None, highlight_label: str = "changed choice",
                      dims: tuple[int, int] = (0, 1), linewidth: float = 0.55, alpha: float = 0.35,
                      legend: bool = True, labels: Sequence[str] | None = None) -> None:
    """Agents' trajectories coloured by their chosen target, with the targets and the means.

    Args:
        ax: a matplotlib Axes.
        X: (K+1, N, n) states (time on axis 0); the two coordinates ``dims`` are drawn.
        choice: (N,) target index of each agent.
        targets: (l, n) the targets p_j (stars, labelled p1 … pl with their agent counts).
        anticipated: optional (K+1, n) x̂ (dashed black).
        realized: optional (K+1, n) realized mean x̄ (orange).
        highlight: optional (N,) bool: agents whose initial states get a black ring (e.g. the
            agents whose choice changed with a parameter).
        labels: optional names of the targets (default p1 … pl).
    """
    X = np.asarray(X, dtype=float)
    choice = np.asarray(choice)
    targets = np.asarray(targets, dtype=float)
    i, j = dims
    names = list(labels) if labels is not None else [f"p{k + 1}" for k in range(len(targets))]
    for k in range(len(targets)):
        sel = choice == k
        if np.any(sel):
            segs = np.stack([X[:, sel, i], X[:, sel, j]], axis=-1).transpose(1, 0, 2)  # (Nk, K+1, 2)
            ax.add_collection(LineCollection(segs, colors=target_color(k), linewidths=linewidth,
                                             alpha=alpha, zorder=1))
            ax.scatter(X[0, sel, i], X[0, sel, j], s=4, color=target_color(k), alpha=0.8,
                       linewidths=0, zorder=2)
        ax.scatter(targets[k, i], targets[k, j], s=170, marker="*", color=target_color(k),
                   edgecolors="black", linewidths=0.8, zorder=5,
                   label=f"{names[k]}: {int(np.sum(sel))} agent{'' if int(np.sum(sel)) == 1 else 's'}")
        ax.annotate(names[k], (targets[k, i], targets[k, j]), xytext=(6, 6),
                    textcoords="offset points", fontsize=9, fontweight="bold", zorder=6)
    if highlight is not None and np.any(highlight):
        h = np.asarray(highlight, dtype=bool)
        ax.scatter(X[0, h, i], X[0, h, j], s=22, facecolors="none", edgecolors="black",
                   linewidths=0.7, zorder=4, label=f"{highlight_label} ({int(h.sum())})")
    if anticipated is not None:
        a = np.asarray(anticipated, dtype=float)
        ax.plot(a[:, i], a[:, j], zorder=7, **ANTICIPATED_STYLE)
    if realized is not None:
        r = np.asarray(realized, dtype=float)
        ax.plot(r[:, i], r[:, j], zorder=8, **REALIZED_STYLE)
    ax.autoscale_view()
    if legend:
        ax.legend(loc="best", framealpha=0.85)


def plot_split_map(ax, alpha: np.ndarray, F1: np.ndarray,
                   fixed: Sequence[tuple[float, bool | None]] = (), *, step: bool = False,
                   label: str = "F(α, 1−α)₁", color: str = "#1f77b4") -> None:
    """The binary split map α ↦ F(α, 1−α)_1 with the diagonal and its fixed points.

    Args:
        alpha: (P,) grid of λ_1 values; F1: (P,) the map on it.
        fixed: (α*, stable) pairs; stable True → filled circle, False → open circle, None
            (finite population: no derivative) → grey diamond.
        step: draw as a step function (finite population, F takes values k/N).
    """
    if step:
        ax.step(alpha, F1, where="post", color=color, linewidth=1.5, label=label)
    else:
        ax.plot(alpha, F1, color=color, linewidth=1.8, label=label)
    ax.plot([0, 1], [0, 1], color="grey", linestyle=":", linewidth=1.2, label="diagonal")
    shown: set = set()
    for a, stable in fixed:
        if stable is None:
            kw = dict(marker="D", s=46, color="0.35", edgecolors="black", zorder=5)
            name = "fixed point"
        elif stable:
            kw = dict(marker="o", s=60, color="black", zorder=5)
            name = "stable fixed point"
        else:
            kw = dict(marker="o", s=60, facecolors="white", edgecolors="black", linewidths=1.4,
                      zorder=5)
            name = "unstable fixed point"
        ax.scatter([a], [a], label=None if name in shown else name, **kw)
        ax.annotate(f"{a:.4f}", (a, a), xytext=(-46, -14) if a > 0.8 else (7, -11),
                    textcoords="offset points", fontsize=8)
        shown.add(name)
    ax.set_xlim(-0.02, 1.02)
    ax.set_ylim(-0.02, 1.02)
    ax.set_aspect("equal")
    ax.set_xlabel("α = λ₁ (anticipated share at p1)")
    ax.set_ylabel("F(α, 1−α)₁ (share choosing p1)")
    ax.legend(loc="upper left", framealpha=0.85)


def simplex_xy(lam: np.ndarray) -> np.ndarray:
    """(…, 2) planar coordinates of λ ∈ Δ_3: p1 at (0, 0), p2 at (1, 0), p3 at (½, √3/2)."""
    lam = np.asarray(lam, dtype=float)
    return np.stack([lam[..., 1] + 0.5 * lam[..., 2], (np.sqrt(3) / 2) * lam[..., 2]], axis=-1)


def plot_simplex_field(ax, lam: np.ndarray, values: np.ndarray,
                       points: Sequence[tuple[np.ndarray, bool | None]] = (), *,
                       label: str = "|F(λ) − λ|∞", log: bool = True, fig: Figure | None = None,
                       names: Sequence[str] = ("p1", "p2", "p3")) -> None:
    """A scalar field on the 2-simplex (filled contours) with marked points.

    Args:
        lam: (P, 3) points of Δ_3 (e.g. :func:`equilibrium.simplex_lattice`); values: (P,).
        points: (λ, stable) pairs drawn as in :func:`plot_split_map`.
        log: colour by log10 of the values (floored at 1e-6).
        fig: the figure, to draw a colour bar.
    """
    from matplotlib.tri import Triangulation

    xy = simplex_xy(lam)
    v = np.asarray(values, dtype=float)
    z = np.log10(np.maximum(v, 1e-6)) if log else v
    tri = Triangulation(xy[:, 0], xy[:, 1])
    cs = ax.tricontourf(tri, z, levels=24, cmap="viridis")
    if fig is not None:
        fig.colorbar(cs, ax=ax, shrink=0.8, label=("log₁₀ " if log else "") + label)
    corners = simplex_xy(np.eye(3))
    ax.plot(*np.vstack([corners, corners[:1]]).T, color="black", linewidth=1.0)
    for k, (x, y) in enumerate(corners):
        ax.annotate(names[k], (x, y), xytext=((-14, -12), (6, -12), (8, -8))[min(k, 2)],
                    textcoords="offset points", fontweight="bold", color=target_color(k))
    shown: set = set()
    for lam_star, stable in points:
        x, y = simplex_xy(np.asarray(lam_star, dtype=float))
        if stable is None:
            kw, name = dict(marker="D", s=50, color="white", edgecolors="black"), "fixed point"
        elif stable:
            kw, name = dict(marker="o", s=60, color="white", edgecolors="black"), "stable fixed point"
        else:
            kw, name = (dict(marker="o", s=60, facecolors="none", edgecolors="white", linewidths=1.6),
                        "unstable fixed point")
        ax.scatter([x], [y], zorder=5, label=None if name in shown else name, **kw)
        ax.annotate("(" + ", ".join(f"{v:.3f}" for v in lam_star) + ")", (x, y), xytext=(8, 4),
                    textcoords="offset points", fontsize=7.5, zorder=6,
                    bbox=dict(boxstyle="round,pad=0.15", facecolor="white", alpha=0.75, linewidth=0))
        shown.add(name)
    ax.set_aspect("equal")
    ax.set_axis_off()
    if shown:
        ax.legend(loc="upper right", framealpha=0.85)
