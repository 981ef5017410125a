"""Policies of the benchmark: the MFG equilibrium policy, baselines, RL deviators, parameter sharing.

The only package of the project that imports torch (through stable-baselines3, in
:mod:`agents.deviators` and :mod:`agents.shared`, imported lazily so that the policies and the
paired statistics stay light).
"""

try:  # equilibrium's import runs the package-layout check (equilibrium/_packages.py)
    from equilibrium import _packages  # noqa: F401
except ModuleNotFoundError as exc:  # `equilibrium` is another distribution's package (it has no _packages)
    if exc.name != "equilibrium._packages":
        raise  # a genuine import error inside this project: shown as it is
    raise ImportError(f"collective-choice: {exc}; the top-level package 'equilibrium' is not this project's") from exc

from .evaluation import PairedEvaluation, mean_ci, paired_evaluation, ratio_ci_bootstrap, ratio_ci_delta
from .policies import (
    MajorityPolicy,
    MFGPolicy,
    NoSocialPolicy,
    ObservationLayout,
    Policy,
    RandomPolicy,
    TrackingPolicy,
    no_social_game,
)
from .profiles import PROFILES, TrainingProfile, profile

__all__ = [
    "PROFILES",
    "MFGPolicy",
    "MajorityPolicy",
    "NoSocialPolicy",
    "ObservationLayout",
    "PairedEvaluation",
    "Policy",
    "RandomPolicy",
    "TrackingPolicy",
    "TrainingProfile",
    "mean_ci",
    "no_social_game",
    "paired_evaluation",
    "profile",
    "ratio_ci_bootstrap",
    "ratio_ci_delta",
]
