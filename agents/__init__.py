"""Policies of the benchmark: the MFG equilibrium policy, baselines, RL deviators, parameter sharing.

The only package of the project that imports torch (through stable-baselines3, in
:mod:`agents.deviators` and :mod:`agents.shared`, imported lazily so that the policies and the
paired statistics stay light).
"""

from .evaluation import PairedEvaluation, mean_ci, paired_evaluation, ratio_ci_bootstrap, ratio_ci_delta
from .policies import (
    LinearFeedbackPolicy,
    MajorityPolicy,
    MFGPolicy,
    NoSocialPolicy,
    ObservationLayout,
    Policy,
    RandomPolicy,
    no_social_game,
)
from .profiles import PROFILES, TrainingProfile, profile

__all__ = [
    "PROFILES",
    "LinearFeedbackPolicy",
    "MFGPolicy",
    "MajorityPolicy",
    "NoSocialPolicy",
    "ObservationLayout",
    "PairedEvaluation",
    "Policy",
    "RandomPolicy",
    "TrainingProfile",
    "mean_ci",
    "no_social_game",
    "paired_evaluation",
    "profile",
    "ratio_ci_bootstrap",
    "ratio_ci_delta",
]
