"""The RL method registry: one name = one full recipe (algorithm, task form, hyper-parameters).

Every command that trains a deviator uses these names with this meaning: ``python -m agents.train``,
``python -m agents.rl_table``, the ε study (``collective-choice epsilon``) and saved deviators
(``meta.json`` records the method name *and* the resolved recipe: algorithm, task, budget, every
constructor keyword argument, normalization).

A recipe is resolved against a training profile (:mod:`agents.profiles`, the budgets and SB3
hyper-parameters sized for this machine) by :meth:`RLMethod.recipe`. The profile entry of a method is
its ``budget_key`` (e.g. "ppo_hybrid": PPO's hyper-parameters for the hybrid form, its budget counted
in learner decisions).

| name            | algorithm | task form                                                       |
|-----------------|-----------|-----------------------------------------------------------------|
| ``ppo_hybrid``  | PPO       | target switch at k = 1 + held residual on that target's law (default) |
| ``ppo_hybrid_value`` | PPO | the hybrid form; chooser with causal value features (agents.hybrid_value) |
| ``sac_hybrid``  | SAC       | the same hybrid form                                            |
| ``td3_hybrid``  | TD3       | the same hybrid form                                            |
| ``ppo_options`` | PPO       | target options: one target choice per episode                    |
| ``ppo_residual``| PPO       | residual ρ = 0.3 on the closed-loop equilibrium feedback, shaping |
| ``sac_residual``| SAC       | residual ρ = 0.1 on the closed-loop equilibrium feedback, shaping |
| ``td3_residual``| TD3       | residual ρ = 0.1 on the closed-loop equilibrium feedback, shaping |
| ``ppo_control`` | PPO       | the whole control (±50), equilibrium-feedback features, shaping  |
| ``sac_control`` | SAC       | the whole control (±50), equilibrium-feedback features, shaping  |

Former names: ``ppo`` meant residual PPO in the ε study and whole-control PPO in ``agents.rl_table``;
it is now ``ppo_residual`` / ``ppo_control`` (and ``sac`` / ``td3`` of the study, which used ρ = 0.3,
are ``sac_residual`` / ``td3_residual`` with ρ = 0.1, the table's setting).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

from .deviators import HYBRID_FORM, TARGET_OPTIONS_FORM, DeviationTask, budget_key
from .profiles import TrainingProfile
from .profiles import profile as get_profile

__all__ = ["DEFAULT_METHOD", "METHODS", "RLMethod", "method", "train_method"]


@dataclass(frozen=True)
class RLMethod:
    """A registered RL deviator: algorithm and the :class:`~agents.deviators.DeviationTask` form.

    Attributes:
        name: registry key.
        algo: stable-baselines3 algorithm ("ppo", "sac", "td3").
        form: the DeviationTask fields this method sets (its learner wrapper and their parameters).
        description: one line for tables and ``--help``.
    """

    name: str
    algo: str
    form: dict = field(default_factory=dict)
    description: str = ""

    def task(self, base: DeviationTask) -> DeviationTask:
        """``base`` (N, preset, setting, …) with this method's form."""
        return replace(base, **self.form)

    def budget_key(self) -> str:
        """The profile entry (budget and hyper-parameters) of this method."""
        return budget_key(self.task(DeviationTask(n_agents=2)), self.algo)

    def recipe(self, profile: str | TrainingProfile, base: DeviationTask | None = None) -> dict:
        """The full, JSON-friendly recipe: method, algorithm, task, budget and every hyper-parameter."""
        prof = get_profile(profile)
        key = self.budget_key()
        out = {"method": self.name, "algo": self.algo, "budget_key": key, "profile": prof.name,
               "timesteps": prof.timesteps[key], "n_envs": prof.n_envs[key], "algo_kwargs": prof.kwargs(key),
               "norm_reward": prof.norm_reward.get(key, True), "reward_scale": prof.reward_scale.get(key, 1.0),
               "form": dict(self.form)}
        if base is not None:
            out["task"] = asdict(self.task(base))
        return out


_SHAPED_RESIDUAL = {"residual": "closed_loop", "shaping": True, "features": False, "target_options": False,
                    "hybrid": False}
_CONTROL = {"residual": None, "action_scale": 50.0, "shaping": True, "features": True, "target_options": False,
            "hybrid": False}

METHODS: dict[str, RLMethod] = {m.name: m for m in (
    RLMethod("ppo_hybrid", "ppo", HYBRID_FORM,
             "PPO: target switch at k = 1 and a held residual on the chosen target's equilibrium law"),
    RLMethod("ppo_hybrid_value", "ppo", {**HYBRID_FORM, "hybrid_value": True},
             "ppo_hybrid with model-based value features: each target's cost-to-go against the others' mean "
             "path predicted causally from x̄_0, x̄_1"),
    RLMethod("sac_hybrid", "sac", HYBRID_FORM, "SAC on the hybrid form"),
    RLMethod("td3_hybrid", "td3", HYBRID_FORM, "TD3 on the hybrid form"),
    RLMethod("ppo_options", "ppo", TARGET_OPTIONS_FORM, "PPO over target options (one choice per episode)"),
    RLMethod("ppo_residual", "ppo", {**_SHAPED_RESIDUAL, "residual_scale": 0.3},
             "PPO: residual (ρ = 0.3) on the closed-loop equilibrium feedback, potential shaping"),
    RLMethod("sac_residual", "sac", {**_SHAPED_RESIDUAL, "residual_scale": 0.1},
             "SAC: residual (ρ = 0.1) on the closed-loop equilibrium feedback, potential shaping"),
    RLMethod("td3_residual", "td3", {**_SHAPED_RESIDUAL, "residual_scale": 0.1},
             "TD3: residual (ρ = 0.1) on the closed-loop equilibrium feedback, potential shaping"),
    RLMethod("ppo_control", "ppo", _CONTROL, "PPO: the whole control (±50) with equilibrium-feedback features"),
    RLMethod("sac_control", "sac", _CONTROL, "SAC: the whole control (±50) with equilibrium-feedback features"),
)}
"""Every registered method by name (module docstring)."""

DEFAULT_METHOD = "ppo_hybrid_value"

_RENAMED = {"ppo": "ppo_residual (the ε study's) or ppo_control (agents.rl_table's)", "sac": "sac_residual",
            "td3": "td3_residual"}


def method(name: str | RLMethod) -> RLMethod:
    """The registered method ``name`` (or an :class:`RLMethod` passed through); ValueError otherwise."""
    if isinstance(name, RLMethod):
        return name
    try:
        return METHODS[name]
    except (KeyError, TypeError):
        hint = f" ({name!r} was renamed: use {_RENAMED[name]})" if name in _RENAMED else ""
        raise ValueError(f"unknown RL method {name!r}{hint}; known: {sorted(METHODS)}") from None


def train_method(name: str | RLMethod, base: DeviationTask, profile: str | TrainingProfile = "quick", seed: int = 0,
                 **kwargs):
    """Train the registered method ``name`` on ``base`` (N, preset, setting …) with ``profile``'s recipe.

    ``kwargs`` go to :func:`agents.deviators.train_deviator` (``timesteps``, ``callback``, ``progress_bar`` …).
    The returned :class:`~agents.deviators.Deviator` records ``method`` and the full ``recipe`` (with the
    budget actually used).
    """
    from .deviators import train_deviator

    m = method(name)
    task = m.task(base)
    recipe = m.recipe(profile, base)
    if kwargs.get("timesteps") is not None:
        recipe["timesteps"] = int(kwargs["timesteps"])
    dev = train_deviator(task, m.algo, profile, seed=seed, **kwargs)
    dev.method = m.name
    dev.recipe = {**recipe, "seed": int(seed)}
    return dev
