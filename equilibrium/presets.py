"""Named set-ups: the paper's experiments (section 6) and small defaults.

The paper leaves T, M, q and r unstated for most figures; the values chosen here are stated in
each preset's description and reproduce its qualitative findings (see ``experiments/paper.py``).

>>> from equilibrium.presets import preset, PRESETS
>>> p = preset("paper_binary")
>>> game, population = p.game(), p.population()
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .game import Game
from .populations import Gaussian


@dataclass(frozen=True)
class Preset:
    """A game and an initial distribution, by value (hashable, serializable).

    Attributes:
        name: registry key.
        description: what it reproduces and which values were chosen where the paper is silent.
        A, B, targets: nested tuples.
        q, r, M, T, steps: game parameters.
        mean, cov: the Gaussian initial distribution N(mean, cov).
        n_agents: the population size the paper uses with it.
    """

    name: str
    description: str
    A: tuple
    B: tuple
    targets: tuple
    q: float
    r: float
    M: float
    T: float
    steps: int
    mean: tuple
    cov: tuple
    n_agents: int = 100
    extra: dict = field(default_factory=dict, compare=False, hash=False)

    def game(self, **overrides) -> Game:
        """The :class:`Game`; keyword overrides replace q, r, M, T, steps (or A, B, targets)."""
        kw = dict(A=self.A, B=self.B, targets=self.targets, q=self.q, r=self.r, M=self.M,
                  T=self.T, steps=self.steps)
        unknown = set(overrides) - set(kw)
        if unknown:
            raise ValueError(f"unknown game override(s) {sorted(unknown)}; allowed: {sorted(kw)}")
        kw.update(overrides)
        return Game(**kw)

    def population(self, **overrides) -> Gaussian:
        """The initial distribution; overrides ``mean`` and/or ``cov``."""
        unknown = set(overrides) - {"mean", "cov"}
        if unknown:
            raise ValueError(f"unknown population override(s) {sorted(unknown)}; allowed: mean, cov")
        return Gaussian(np.asarray(overrides.get("mean", self.mean), dtype=float),
                        np.asarray(overrides.get("cov", self.cov), dtype=float))

    def with_values(self, **changes) -> Preset:
        return replace(self, **changes)


def _t(a) -> tuple:
    return tuple(map(tuple, np.asarray(a, dtype=float).tolist())) if np.ndim(a) == 2 else tuple(
        np.asarray(a, dtype=float).tolist())


PAPER_A = ((0.0, 1.0), (0.02, -0.3))
PAPER_B = ((0.0,), (0.3,))
PAPER_TARGETS = ((-39.3, -10.0), (-27.0, 9.5), (0.0, 40.0))

PRESETS: dict[str, Preset] = {}


def register(p: Preset) -> Preset:
    if p.name in PRESETS:
        raise ValueError(f"preset {p.name!r} is already registered")
    PRESETS[p.name] = p
    return p


_BINARY_NOTE = (
    "The paper does not state q, r, M, T; chosen (experiments/tune_presets.py, binary part): q = 1.75, "
    "r = 1, M = 50, T = 1, 100 steps, so that S(Sigma0) = {|x1| < 14.98}, the paper's 'region "
    "delimited by x = -15 and x = 15'. Equilibria at mu0 = (0.5, 5): lambda = (1.00, 0.00), "
    "(0.54, 0.46) (unstable), (0.00, 1.00); paper: (0.89, 0.11), (0.4, 0.6), (0, 1). Its first two "
    "cannot be matched: with Sigma0 = 15 I_2, S = +-15 forces s/sigma >= 5.3 hence a left split "
    ">= 0.99, and the reflection x1 -> -x1 puts the unstable split above 0.5 when mu0 is right of 0.")

register(Preset(
    name="paper_binary",
    description=(
        "Section 6, Gaussian binary choice (Figs 9-11): A = B = I_2, p = (-20, 0), (20, 0), "
        "P0 = N(mu0, 15 I_2) with mu0 = (0.5, 5) (inside S(Sigma0): three equilibria), N = 500. "
        + _BINARY_NOTE),
    A=_t(np.eye(2)), B=_t(np.eye(2)), targets=((-20.0, 0.0), (20.0, 0.0)),
    q=1.75, r=1.0, M=50.0, T=1.0, steps=100, mean=(0.5, 5.0), cov=_t(15 * np.eye(2)),
    n_agents=500,
))

register(Preset(
    name="paper_binary_outside",
    description=("As paper_binary with mu0 = (18, 5), outside S(Sigma0): a unique equilibrium, "
                 "lambda = (0.00, 1.00) as in the paper. " + _BINARY_NOTE),
    A=_t(np.eye(2)), B=_t(np.eye(2)), targets=((-20.0, 0.0), (20.0, 0.0)),
    q=1.75, r=1.0, M=50.0, T=1.0, steps=100, mean=(18.0, 5.0), cov=_t(15 * np.eye(2)),
    n_agents=500,
))

_THREE = ("Section 6, three targets: A = [[0, 1], [0.02, -0.3]], B = [[0], [0.3]], "
          "p = (-39.3, -10), (-27, 9.5), (0, 40), P0 = N((-10, 0), 5 I_2), N = 600. ")

register(Preset(
    name="paper_three_targets",
    description=(
        _THREE + "Figs 1-2 (known initial states / distribution only). The paper states none of q, "
        "r, M, T; chosen (experiments/tune_presets.py, fig12 part): q = 2, r = 1, T = 1.31359, "
        "M = 4528.4, 100 steps, fitted so that the paper's Broyden split (0.9162, 0.0258, 0.058) is "
        "a fixed point of F_s (reproduced to 4 decimals); the exact lattice search on 600 draws "
        "then finds splits near the paper's (564, 11, 25), sometimes two of them. p3 = (0, 40) is "
        "reachable at all only for T below about 1.3 (the target velocity 40 is costly)."),
    A=PAPER_A, B=PAPER_B, targets=PAPER_TARGETS,
    q=2.0, r=1.0, M=4528.4, T=1.31359, steps=100, mean=(-10.0, 0.0), cov=_t(5 * np.eye(2)),
    n_agents=600,
))

register(Preset(
    name="paper_three_targets_q",
    description=(
        _THREE + "Fig 3 (effect of q; the figure sweeps q over 0, 4, 6). The paper states q only; "
        "chosen (experiments/tune_presets.py, fig3 part): r = 1.627, M = 883.6, T = 1.2, 100 steps, "
        "so that q = 0 gives (0, 0.25, 0.75) and q = 4 gives (0, 0.16, 0.84) as in the paper (with "
        "q = 0 the split depends on T and M/r only; among the T <= 1.2 that allow it, the largest "
        "T brings the agents closest to the targets). q = 6 then gives (0, 0.11, 0.89), not the "
        "paper's consensus: once q = 0 and q = 4 are matched, the q = 6 split is (0, 0.11-0.12, "
        "0.89) for every T in [0.6, 1.2] (the split moves almost linearly in q here); consensus "
        "at p3 needs a larger q."),
    A=PAPER_A, B=PAPER_B, targets=PAPER_TARGETS,
    q=4.0, r=1.627, M=883.6, T=1.2, steps=100, mean=(-10.0, 0.0), cov=_t(5 * np.eye(2)),
    n_agents=600, extra={"figure": "3", "sweep": ("q", (0.0, 4.0, 6.0))},
))

register(Preset(
    name="paper_three_targets_r",
    description=(
        _THREE + "Fig 4 (effect of r at q = 14; the figure sweeps r over 3, 30, 60). The paper "
        "states q and r only; chosen (experiments/tune_presets.py, fig4 part, a grid over T and M "
        "scored by the paper's qualitative claims): M = 1e5, T = 1.25, 100 steps. r = 3 gives a "
        "near-consensus at p3 (0, 0.08, 0.92); r = 30 sends some agents to p1 (0.06, 0.24, 0.70) "
        "and r = 60 more (0.07, 0.27, 0.66). The paper's full consensus at r = 3 and empty p2 "
        "at r = 30 are not reached: over the 77 (T, M) searched (T in [1.2, 1.3], M in [1e3, "
        "1e6]; p3 is out of reach for larger T), every game with >= 1% at p1 for r = 30 has at "
        "most 96% at p3 for r = 3 and at least 4.7% at p2 for r = 30, and those with >= 98% at "
        "p3 for r = 3 send at most 0.1% to p1 for r = 30."),
    A=PAPER_A, B=PAPER_B, targets=PAPER_TARGETS,
    q=14.0, r=30.0, M=1.0e5, T=1.25, steps=100, mean=(-10.0, 0.0), cov=_t(5 * np.eye(2)),
    n_agents=600, extra={"figure": "4", "sweep": ("r", (3.0, 30.0, 60.0))},
))

register(Preset(
    name="scalar_binary",
    description="A small scalar game for quick tests: A = 0, B = 1, p = -1, +1, P0 = N(0.1, 0.25).",
    A=((0.0,),), B=((1.0,),), targets=((-1.0,), (1.0,)),
    q=2.0, r=1.0, M=20.0, T=1.0, steps=50, mean=(0.1,), cov=((0.25,),), n_agents=50,
))

DEFAULT_PRESET = "paper_binary"


def preset(name: str):
    """The registered preset ``name``: a uniform :class:`Preset`, or else a nonuniform preset of
    :mod:`equilibrium.presets_nonuniform` (section 5). The one preset resolver of the project; an
    unknown name gets an error listing both registries (and the closest name)."""
    if not isinstance(name, str):
        raise TypeError(f"preset must be a preset name (str), got {type(name).__name__}")
    if name in PRESETS:
        return PRESETS[name]
    from .presets_nonuniform import NONUNIFORM_PRESETS

    if name in NONUNIFORM_PRESETS:
        return NONUNIFORM_PRESETS[name]
    import difflib

    close = difflib.get_close_matches(name, [*PRESETS, *NONUNIFORM_PRESETS], n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise ValueError(f"unknown preset {name!r}{hint} Known presets: {sorted(PRESETS)}; nonuniform presets "
                     f"(section 5): {sorted(NONUNIFORM_PRESETS)}")
