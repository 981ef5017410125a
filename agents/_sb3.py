"""stable-baselines3 plumbing shared by the deviators and the parameter-sharing learners.

Torch is imported here (through stable-baselines3) and nowhere else in the project outside
``agents/``. Optional extras degrade gracefully: TensorBoard logging needs ``tensorboard``, the
progress bar needs ``tqdm`` and ``rich``; when one is missing a warning is emitted and training
continues without it.
"""

from __future__ import annotations

import importlib.util
import json
import warnings
from pathlib import Path

import numpy as np

ALGORITHMS = ("ppo", "sac", "td3")


def algorithm_class(algo: str):
    """The stable-baselines3 class of ``algo`` ("ppo", "sac" or "td3")."""
    from stable_baselines3 import PPO, SAC, TD3

    classes = {"ppo": PPO, "sac": SAC, "td3": TD3}
    key = str(algo).lower()
    if key not in classes:
        raise ValueError(f"algo must be one of {ALGORITHMS}, got {algo!r}")
    return classes[key]


def configure_torch(threads: int = 1) -> None:
    """``torch.set_num_threads(threads)`` (1 by default: the machine's cores are shared)."""
    import torch

    torch.set_num_threads(int(threads))


def _available(*modules: str) -> bool:
    return all(importlib.util.find_spec(m) is not None for m in modules)


def tensorboard_log_dir(requested: str | None) -> str | None:
    """``requested`` if TensorBoard is installed, else None (with a warning)."""
    if requested is None:
        return None
    if not _available("tensorboard"):
        warnings.warn("tensorboard is not installed: TensorBoard logging disabled", stacklevel=3)
        return None
    return str(requested)


def progress_bar_enabled(requested: bool) -> bool:
    """``requested`` if tqdm and rich are installed, else False (with a warning)."""
    if requested and not _available("tqdm", "rich"):
        warnings.warn("tqdm and rich are needed for the progress bar: progress bar disabled", stacklevel=3)
        return False
    return bool(requested)


def normalize_obs(vecnorm, obs: np.ndarray) -> np.ndarray:
    """Apply VecNormalize's frozen observation statistics (identity when ``vecnorm`` is None)."""
    if vecnorm is None:
        return np.asarray(obs)
    return vecnorm.normalize_obs(np.asarray(obs))


def save_learner(path, model, vecnorm, meta: dict) -> Path:
    """Write ``model.zip``, ``vecnormalize.pkl`` (if ``vecnorm``) and ``meta.json`` into the directory ``path``."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    model.save(path / "model.zip")
    if vecnorm is not None:
        vecnorm.save(str(path / "vecnormalize.pkl"))
    (path / "meta.json").write_text(json.dumps(meta, indent=2))
    return path


def read_meta(path, kind: str) -> dict:
    """``meta.json`` of a learner saved in the directory ``path`` by :func:`save_learner`, checked to be of
    ``kind`` ("deviator" or "shared")."""
    file = Path(path) / "meta.json"
    if not file.exists():
        raise FileNotFoundError(f"{file} does not exist: path must be a directory written by save()")
    meta = json.loads(file.read_text())
    if meta.get("kind") != kind:
        raise ValueError(f"{path} holds a learner of kind {meta.get('kind')!r}, not {kind!r}")
    return meta


def load_vecnormalize(path, make_venv):
    """The frozen VecNormalize statistics saved in the directory ``path`` (None if there are none),
    attached to ``make_venv()`` (called only if there are), ``training`` and ``norm_reward`` off."""
    from stable_baselines3.common.vec_env import VecNormalize

    file = Path(path) / "vecnormalize.pkl"
    if not file.exists():
        return None
    vecnorm = VecNormalize.load(str(file), make_venv())
    vecnorm.training = False
    vecnorm.norm_reward = False
    return vecnorm


def progress_callback(report, total: int):
    """An SB3 callback calling ``report(num_timesteps, total)`` after every env step (the reporter
    rate-limits itself) and ``report(total, total)`` at the end; None if ``report`` is None."""
    if report is None:
        return None
    from stable_baselines3.common.callbacks import BaseCallback

    class _Progress(BaseCallback):
        def _on_step(self) -> bool:
            report(int(self.model.num_timesteps), int(total))
            return True

        def _on_training_end(self) -> None:
            report(int(total), int(total))

    return _Progress()
