"""Exact equilibria of the collective-choice mean-field game (Salhab, Malhamé, Le Ny 2018).

Pure numpy/scipy: the discrete-time game (:class:`Game`), populations (:class:`Empirical`,
:class:`Gaussian`, :class:`GaussianMixture`), tracking solutions, the split maps F / F_s and all
their fixed points (:class:`Equilibrium`).
"""

from . import _packages  # noqa: F401  (checks that the four top-level packages are this project's)
from .basins import BasinCoefficients
from .binary import BinaryAnalysis, binary_analysis
from .continuous import ContinuousGame
from .fictitious_play import FictitiousPlayResult, fictitious_play
from .fixed_points import NoFixedPointError, fixed_points, simplex_lattice
from .game import Game, UncontrollableWarning, controllability_rank, zoh
from .nonuniform import AgentType, NonuniformEquilibrium, NonuniformGame
from .oracle import (
    AffineFeedbackPolicy,
    DeviationGains,
    ExpectedPolicyExploitability,
    ExploitabilityResult,
    InterimEstimate,
    PolicyExploitability,
    best_responses,
    deviation_gains,
    expected_policy_exploitability,
    exploitability,
    interim_exploitability,
    interim_monte_carlo,
    policy_best_responses,
    policy_rollout,
)
from .populations import Empirical, Gaussian, GaussianMixture
from .result import Equilibria, Equilibrium
from .riccati import MeanPathMap, RiccatiGains, TrackingSolution

__all__ = [
    "AffineFeedbackPolicy",
    "AgentType",
    "BasinCoefficients",
    "BinaryAnalysis",
    "ContinuousGame",
    "DeviationGains",
    "Empirical",
    "Equilibria",
    "Equilibrium",
    "ExpectedPolicyExploitability",
    "ExploitabilityResult",
    "FictitiousPlayResult",
    "Game",
    "Gaussian",
    "GaussianMixture",
    "InterimEstimate",
    "MeanPathMap",
    "NoFixedPointError",
    "NonuniformEquilibrium",
    "NonuniformGame",
    "PolicyExploitability",
    "RiccatiGains",
    "TrackingSolution",
    "UncontrollableWarning",
    "best_responses",
    "binary_analysis",
    "controllability_rank",
    "deviation_gains",
    "expected_policy_exploitability",
    "exploitability",
    "fictitious_play",
    "fixed_points",
    "interim_exploitability",
    "interim_monte_carlo",
    "policy_best_responses",
    "policy_rollout",
    "simplex_lattice",
    "zoh",
]
