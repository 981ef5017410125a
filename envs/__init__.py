"""PettingZoo / Gymnasium environments of the collective-choice game.

>>> from envs import collective_choice_v0
>>> env = collective_choice_v0.parallel_env()

Importing this package also registers the single-deviator Gymnasium environment
``collective_choice/Deviation-v0`` (:mod:`envs.deviation`), so ``gymnasium.make`` finds it, and its
natively vectorized form (:mod:`envs.deviation_vector`) for ``gymnasium.make_vec(...,
vectorization_mode="vector_entry_point")``.
"""

try:  # equilibrium's import runs the package-layout check (equilibrium/_packages.py)
    from equilibrium import _packages  # noqa: F401
except ModuleNotFoundError as exc:  # `equilibrium` is another distribution's package (it has no _packages)
    if exc.name != "equilibrium._packages":
        raise  # a genuine import error inside this project: shown as it is
    raise ImportError(f"collective-choice: {exc}; the top-level package 'equilibrium' is not this project's") from exc

from . import collective_choice_v0, deviation, deviation_vector

__all__ = ["collective_choice_v0", "deviation", "deviation_vector"]
