"""stable-baselines3 plumbing shared by the deviators and the parameter-sharing learners.

Torch is imported here (through stable-baselines3) and nowhere else in the project outside
``agents/``. Optional extras degrade gracefully: TensorBoard logging needs ``tensorboard``, the
progress bar needs ``tqdm`` and ``rich``; when one is missing a warning is emitted and training
continues without it.
"""

from __future__ import annotations

import importlib.util
import warnings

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
