"""PettingZoo / Gymnasium environments of the collective-choice game.

>>> from envs import collective_choice_v0
>>> env = collective_choice_v0.parallel_env()

Importing this package also registers the single-deviator Gymnasium environment
``collective_choice/Deviation-v0`` (:mod:`envs.deviation`), so ``gymnasium.make`` finds it.
"""

try:  # equilibrium's import runs the package-layout check (equilibrium/_packages.py)
    from equilibrium import _packages  # noqa: F401
except ImportError as exc:  # `equilibrium` is another distribution's package
    raise ImportError(f"collective-choice: {exc}; the top-level package 'equilibrium' is not this project's") from exc

from . import collective_choice_v0, deviation

__all__ = ["collective_choice_v0", "deviation"]
