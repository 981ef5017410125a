"""Rendering of ``collective_choice_v0`` with matplotlib, and :func:`save_episode` (GIF / MP4).

What is drawn: the agents (at most ``render_max_agents``, an evenly spaced subset, coloured by the
target they are heading to, see the env's ``info["target"]``), the targets p_j (stars), the realized
mean path x̄_0 … x̄_k (solid) and, when the env has an equilibrium, the anticipated path x̂ (dashed)
with its current point x̂_k.

* n = 1: time on the horizontal axis, the state on the vertical one (targets as horizontal lines).
* n ≥ 2: the plane of the first two state coordinates.

``rgb_array`` draws on an Agg canvas (no pyplot, no display needed) and returns an (H, W, 3) uint8
array; ``human`` draws in a pyplot window (and only draws, without pausing, on a non-interactive
backend such as Agg).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence

import numpy as np

__all__ = ["Renderer", "save_episode"]

_NON_INTERACTIVE = ("agg", "pdf", "ps", "svg", "pgf", "cairo", "template")


class Renderer:
    """Draws one frame of a :class:`~envs.collective_choice.env.CollectiveChoiceEnv`, or of any scene.

    ``Renderer(env)`` draws the env's current state; ``Renderer(n_agents=N, max_agents=..., fps=...)``
    with :meth:`render`'s ``scene`` draws what the caller gives (the deviation env: its deviator
    highlighted among the others), with the same figure, colours and limits.
    """

    def __init__(self, env=None, size: tuple[float, float] = (6.0, 6.0), dpi: int = 80, *,
                 n_agents: int | None = None, max_agents: int = 2000, fps: float = 10):
        self.env = env
        self.size, self.dpi = size, dpi
        self.fig = None
        self._mode = None
        self._limits = None
        N = env.num_agents_max if env is not None else int(n_agents)
        cap = max(1, env.render_max_agents if env is not None else int(max_agents))
        self.fps = env.metadata["render_fps"] if env is not None else fps
        self.n_agents = N
        self.idx = np.arange(N) if N <= cap else np.linspace(0, N - 1, cap).round().astype(int)

    def _figure(self, mode: str):
        if self.fig is not None and self._mode == mode:
            return self.fig
        self.close()
        if mode == "rgb_array":
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            self.fig = Figure(figsize=self.size, dpi=self.dpi)
            FigureCanvasAgg(self.fig)
        else:
            import matplotlib.pyplot as plt

            self.fig = plt.figure(figsize=self.size, dpi=self.dpi)
        self._mode = mode
        self._limits = None
        return self.fig

    def _grow(self, xs: np.ndarray, ys: np.ndarray, reset: bool):
        lo = np.array([np.min(xs), np.min(ys)])
        hi = np.array([np.max(xs), np.max(ys)])
        if self._limits is None or reset:
            self._limits = (lo, hi)
        else:
            self._limits = (np.minimum(self._limits[0], lo), np.maximum(self._limits[1], hi))
        lo, hi = self._limits
        pad = 0.08 * np.maximum(hi - lo, 1e-9) + 1e-9
        return lo - pad, hi + pad

    def env_scene(self) -> dict:
        """The scene of the env's current state (the keys :meth:`draw` reads)."""
        env = self.env
        core = env.core
        X = core.X
        tgt = env._choice if env._choice is not None else core.nearest_target(X)
        shown = "" if len(self.idx) == env.num_agents_max else f" ({len(self.idx)} of {env.num_agents_max} shown)"
        return {"game": env.game, "k": core.k, "X": X, "targets_of": tgt, "mean_path": core.mean_path,
                "equilibrium": env.equilibrium, "title": f"collective_choice_v0{shown}"}

    def draw(self, fig, scene: dict | None = None) -> None:
        """Draw ``scene`` (default :meth:`env_scene`): ``game``, ``k``, ``X`` (N, n) all agents' states,
        ``targets_of`` (N,) their colours' targets, ``mean_path`` (k+1, n) the realized mean, ``equilibrium``
        (or None: no anticipated path), ``title``, and optionally ``highlight`` (an agent drawn large, e.g.
        the deviator) with ``highlight_label``."""
        import matplotlib.colors as mcolors

        scene = self.env_scene() if scene is None else scene
        game = scene["game"]
        k, K = scene["k"], game.steps
        X = scene["X"][self.idx]
        tgt = np.asarray(scene["targets_of"])[self.idx]
        palette = list(mcolors.TABLEAU_COLORS.values())
        colors = [palette[j % len(palette)] for j in range(game.l)]
        agent_colors = np.array([mcolors.to_rgba(c, 0.7) for c in colors])[tgt]
        mean_path = scene["mean_path"]
        eq = scene["equilibrium"]
        hl = scene.get("highlight")
        xh_pt = None if hl is None else scene["X"][hl]
        fig.clf()
        ax = fig.add_subplot(1, 1, 1)
        targets = game.targets
        if game.n == 1:
            t = game.times
            ax.scatter(np.full(X.shape[0], t[k]), X[:, 0], s=12, c=agent_colors, label="agents")
            for j, p in enumerate(targets[:, 0]):
                ax.axhline(p, color=colors[j], ls=":", lw=1.2)
                ax.plot([t[-1]], [p], marker="*", ms=14, color=colors[j], mec="k", ls="none",
                        label="targets" if j == 0 else None)
            if xh_pt is not None:
                ax.plot([t[k]], [xh_pt[0]], marker="D", ms=10, mfc="red", mec="k", ls="none",
                        label=scene.get("highlight_label", "agent"))
            ax.plot(t[: k + 1], mean_path[:, 0], color="k", lw=2, label="realized mean x̄")
            if eq is not None:
                ax.plot(t, eq.mean_path[:, 0], color="k", ls="--", lw=1.2, label="anticipated x̂")
            ys = np.concatenate([X[:, 0], targets[:, 0], mean_path[:, 0]]
                                + ([eq.mean_path[:, 0]] if eq is not None else []))
            lo, hi = self._grow(np.array([0.0, t[-1]]), ys, reset=k == 0)
            ax.set_xlim(lo[0], hi[0])
            ax.set_ylim(lo[1], hi[1])
            ax.set_xlabel("t")
            ax.set_ylabel("x")
        else:
            ax.scatter(X[:, 0], X[:, 1], s=10, c=agent_colors, label="agents")
            for j, p in enumerate(targets):
                ax.plot([p[0]], [p[1]], marker="*", ms=16, color=colors[j], mec="k", ls="none",
                        label="targets" if j == 0 else None)
            if xh_pt is not None:
                ax.plot([xh_pt[0]], [xh_pt[1]], marker="D", ms=10, mfc="red", mec="k", ls="none",
                        label=scene.get("highlight_label", "agent"))
            ax.plot(mean_path[:, 0], mean_path[:, 1], color="k", lw=2, label="realized mean x̄")
            ax.plot([mean_path[-1, 0]], [mean_path[-1, 1]], "ko", ms=5)
            pts = [X[:, :2], targets[:, :2], mean_path[:, :2]]
            if eq is not None:
                xh = eq.mean_path
                ax.plot(xh[:, 0], xh[:, 1], color="k", ls="--", lw=1.2, label="anticipated x̂")
                ax.plot([xh[k, 0]], [xh[k, 1]], "o", mfc="none", mec="k", ms=7)
                pts.append(xh[:, :2])
            pts = np.concatenate(pts)
            lo, hi = self._grow(pts[:, 0], pts[:, 1], reset=k == 0)
            ax.set_xlim(lo[0], hi[0])
            ax.set_ylim(lo[1], hi[1])
            ax.set_xlabel("x[0]")
            ax.set_ylabel("x[1]")
        ax.set_title(f"{scene['title']}   k = {k}/{K}   t = {k * game.dt:.3g}", fontsize=9)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=4, fontsize=7, frameon=False)
        ax.grid(alpha=0.3)
        fig.subplots_adjust(left=0.12, right=0.96, top=0.94, bottom=0.16)

    def render(self, mode: str, scene: dict | None = None):
        fig = self._figure(mode)
        self.draw(fig, scene)
        if mode == "rgb_array":
            fig.canvas.draw()
            return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
        import matplotlib
        import matplotlib.pyplot as plt

        fig.canvas.draw_idle()
        if matplotlib.get_backend().lower() not in _NON_INTERACTIVE:
            plt.pause(1.0 / self.fps)
        else:
            fig.canvas.draw()
        return None

    def close(self) -> None:
        if self.fig is not None and self._mode == "human":
            import matplotlib.pyplot as plt

            plt.close(self.fig)
        self.fig = None
        self._mode = None


def _write(frames: Sequence[np.ndarray], path: str | os.PathLike, fps: float) -> None:
    import imageio.v3 as iio

    ext = os.path.splitext(os.fspath(path))[1].lower()
    frames = [np.asarray(f) for f in frames]
    if not frames:
        raise ValueError("no frames to write")
    for i, f in enumerate(frames):
        if f.ndim != 3 or f.shape[2] != 3 or f.dtype != np.uint8 or f.shape != frames[0].shape:
            raise ValueError(f"frame {i} must be a uint8 (H, W, 3) array like frame 0 {frames[0].shape}, got "
                             f"{f.dtype} {f.shape}")
    if ext == ".gif":
        iio.imwrite(path, np.stack(frames), extension=".gif", plugin="pillow",
                    duration=1000.0 / fps, loop=0)
    elif ext in (".mp4", ".mov", ".mkv", ".avi", ".webm"):
        import importlib.util

        if importlib.util.find_spec("imageio_ffmpeg") is not None:
            iio.imwrite(path, np.stack(frames), plugin="FFMPEG", fps=fps)
        elif importlib.util.find_spec("av") is not None:
            iio.imwrite(path, np.stack(frames), plugin="pyav", codec="libx264", fps=fps)
        else:
            raise RuntimeError(f"writing {ext} needs a video backend for imageio: pip install imageio-ffmpeg "
                               "(or av); GIF works without one")
    else:
        raise ValueError(f"path must end in .gif or .mp4 (or .mov/.mkv/.avi/.webm), got {os.fspath(path)!r}")


def save_episode(source, path: str | os.PathLike, *, policy: str | Callable | None = None,
                 seed: int | None = None, fps: float | None = None) -> list[np.ndarray]:
    """Write an episode as a GIF (pillow, no ffmpeg needed) or MP4 (needs imageio-ffmpeg or av).

    Args:
        source: either a sequence of (H, W, 3) uint8 frames, or a ``collective_choice_v0`` ParallelEnv
            built with ``render_mode="rgb_array"``, which is reset (with ``seed``) and played to the end.
        path: output file; the extension chooses the format (.gif, .mp4, …).
        policy: for an env: None (uniform random actions from the action spaces), "equilibrium" (the env's
            equilibrium feedback laws, needs ``equilibrium=``), or a callable
            ``policy(observations: dict) -> actions: dict``.
        seed: reset seed for an env (also seeds the random policy).
        fps: frames per second (default: the env's ``render_fps``, else 10).

    Returns:
        The list of frames written.
    """
    if hasattr(source, "reset") and hasattr(source, "render"):
        env = source
        base = env.unwrapped
        if getattr(base, "render_mode", None) != "rgb_array":
            raise ValueError("save_episode needs an env built with render_mode='rgb_array', got "
                             f"{getattr(base, 'render_mode', None)!r}")
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        frames = [env.render()]
        while env.agents:
            if policy is None:
                low, high = base._act_low, base._act_high
                U = rng.uniform(low, high, (len(env.agents), low.shape[0])).astype(base.dtype)
                actions = dict(zip(env.agents, U, strict=True))
            elif policy == "equilibrium":
                actions = base.equilibrium_actions()
            elif callable(policy):
                actions = policy(obs)
            else:
                raise ValueError(f"policy must be None, 'equilibrium' or a callable, got {policy!r}")
            obs, *_ = env.step(actions)
            frames.append(env.render())
        fps = fps or base.metadata.get("render_fps", 10)
    else:
        frames = list(source)
        fps = fps or 10
    _write(frames, path, float(fps))
    return frames
