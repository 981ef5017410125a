"""The ``ppo_hybrid`` recipe: one command, two PPO stages, one deviator.

The hybrid plan (:mod:`agents.hybrid`) has a discrete part (which target, at k = 1) and a continuous
part (the held corrections). Trained as one PPO policy over the joint Box action, the exploration of
the target scores ruins the corrections at N ≥ 10: a rare exploratory switch costs 10³–10⁴ times the
whole attainable gain, and that outcome (independent of the correction sampled in the same episode)
enters the correction's policy-gradient estimate as noise far larger than its signal (measured: the
correction then *loses* money, ceiling share −0.4 to −2 at N = 10, while without score exploration it
reaches 0.94). The recipe therefore trains the two parts in sequence, each a one-decision contextual
bandit on the vectorized env (:class:`~agents.hybrid_vec.HybridPlanVecEnv`, B episodes per batch):

1. **choose** (``choose_fraction`` of the budget): PPO over the l target scores (corrections 0), the
   scores exploring with std e^``choose_log_std_init``; this is PPO over target options with the
   decision taken at k = 1 (after x̄_1 is seen) and the equilibrium target favoured by the stay bias;
2. **correct** (the rest): the chooser frozen and deterministic, PPO over the m B corrections of the
   chosen target's law, observing the chosen target, exploring with std e^``log_std_init`` (small: the
   attainable correction is a few % of the action box).

``ppo_hybrid_value`` (``DeviationTask.hybrid_value``) is the same recipe with the chooser observing the
causal model-based value features of :mod:`agents.hybrid_value` and the corrector rewarded relative to
the chosen target's uncorrected law (:class:`~agents.hybrid_vec.HybridPlanVecEnv`, ``mode="correct"``).

:class:`HybridModel` combines the two into the joint action of the single-env wrapper (scores, then
corrections), so the deviator is evaluated, saved and loaded like any other
(:class:`~agents.deviators.Deviator`); its meta records both stages' budgets.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .hybrid import STAY_BIAS, choose_targets, with_target

__all__ = ["HybridModel", "train_hybrid"]


class HybridModel:
    """Chooser + corrector (module docstring): ``predict(raw obs)`` → the wrapper's joint action."""

    def __init__(self, chooser, chooser_norm, corrector, corrector_norm, *, n: int, l: int, stay_bias: float):
        self.chooser, self.chooser_norm = chooser, chooser_norm
        self.corrector, self.corrector_norm = corrector, corrector_norm
        self.n, self.l, self.stay_bias = int(n), int(l), float(stay_bias)

    def _norm(self, vecnorm, obs):
        return obs if vecnorm is None else vecnorm.normalize_obs(obs)

    def choose(self, obs: np.ndarray, deterministic: bool = True):
        """((B, l) scores, (B,) targets) for raw observations (B, d) at the decision."""
        scores, _ = self.chooser.predict(self._norm(self.chooser_norm, obs), deterministic=deterministic)
        eq = np.argmax(obs[:, 4 * self.n + 1 + self.l:4 * self.n + 1 + 2 * self.l], axis=1)
        return scores, choose_targets(scores, eq, self.stay_bias)

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(obs, dtype=np.float32)
        scores, target = self.choose(obs, deterministic)
        obs2 = with_target(obs, target, self.n, self.l)
        corr, _ = self.corrector.predict(self._norm(self.corrector_norm, obs2), deterministic=deterministic)
        return np.concatenate([scores, corr], axis=1), None

    def save(self, file) -> None:
        d = Path(file).parent
        self.chooser.save(d / "chooser.zip")
        self.corrector.save(d / "corrector.zip")
        for name, vn in (("chooser", self.chooser_norm), ("corrector", self.corrector_norm)):
            if vn is not None:
                vn.save(str(d / f"{name}_vecnormalize.pkl"))

    @classmethod
    def load(cls, path, make_venv, *, n: int, l: int, stay_bias: float) -> HybridModel:
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import VecNormalize

        d = Path(path)
        norms = []
        for name in ("chooser", "corrector"):
            f = d / f"{name}_vecnormalize.pkl"
            vn = None
            if f.exists():
                vn = VecNormalize.load(str(f), make_venv())
                vn.training = False
                vn.norm_reward = False
            norms.append(vn)
        return cls(PPO.load(d / "chooser.zip", device="cpu"), norms[0], PPO.load(d / "corrector.zip", device="cpu"),
                   norms[1], n=n, l=l, stay_bias=stay_bias)


def train_hybrid(task, kw: dict, *, n_envs: int, total: int, seed: int, norm_reward: bool, verbose: int = 0,
                 tensorboard_log=None, callback=None):
    """The two stages (module docstring); returns (HybridModel, wall time, decisions per stage)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from .hybrid_vec import HybridPlanVecEnv

    kw = dict(kw)
    frac = float(kw.pop("choose_fraction", 0.4))
    choose_std = float(kw.pop("choose_log_std_init", -1.0))
    for k in ("score_log_std_init", "score_explore_fraction", "score_end_log_std"):
        kw.pop(k, None)
    gamma = kw.get("gamma", 1.0)
    n_choose = max(1, round(frac * total))
    n_correct = max(1, total - n_choose)
    t0 = time.perf_counter()

    def stage(venv, policy_kw, steps, name, offset, last=False):
        vn = VecNormalize(venv, norm_obs=True, norm_reward=norm_reward, gamma=gamma)
        k = dict(kw)
        k["policy_kwargs"] = {**k.get("policy_kwargs", {}), **policy_kw}
        model = PPO("MlpPolicy", vn, seed=seed, verbose=verbose, device="cpu", tensorboard_log=tensorboard_log, **k)
        cb = None if callback is None else _offset_callback(callback, offset, last)
        model.learn(total_timesteps=steps, callback=cb, tb_log_name=f"ppo_hybrid_{name}_N{task.n_agents}_s{seed}")
        vn.training = False
        vn.norm_reward = False
        return model, vn

    chooser, cnorm = stage(HybridPlanVecEnv(task, n_envs, seed, mode="choose"), {"log_std_init": choose_std},
                           n_choose, "choose", 0)
    n, l = task.game().n, task.game().l
    partial = HybridModel(chooser, cnorm, None, None, n=n, l=l, stay_bias=STAY_BIAS)

    def chooser_fn(obs):
        return partial.choose(obs, deterministic=True)[1]

    corrector, rnorm = stage(HybridPlanVecEnv(task, n_envs, seed + 10**5, mode="correct", chooser=chooser_fn), {},
                             n_correct, "correct", chooser.num_timesteps, last=True)
    model = HybridModel(chooser, cnorm, corrector, rnorm, n=n, l=l, stay_bias=partial.stay_bias)
    steps = {"choose": int(chooser.num_timesteps), "correct": int(corrector.num_timesteps)}
    return model, time.perf_counter() - t0, steps


def _offset_callback(callback, offset: int, last: bool):
    """``callback`` (an SB3 callback) seeing num_timesteps + offset (progress over both stages); its
    training-end hook runs after the ``last`` stage only."""
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList

    if isinstance(callback, list):
        callback = CallbackList(callback)

    class _Offset(BaseCallback):
        def _init_callback(self) -> None:
            callback.init_callback(self.model)

        def _on_step(self) -> bool:
            callback.num_timesteps = self.model.num_timesteps + offset
            callback.model = _Shifted(self.model, offset)
            return callback.on_step()

        def _on_training_end(self) -> None:
            if last:
                callback.on_training_end()

    return _Offset()


class _Shifted:
    """A view of an SB3 model whose ``num_timesteps`` is shifted by ``offset``."""

    def __init__(self, model, offset: int):
        self._model, self._offset = model, offset

    def __getattr__(self, name):
        if name == "num_timesteps":
            return self._model.num_timesteps + self._offset
        return getattr(self._model, name)
