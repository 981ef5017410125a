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


register(Preset(
    name="paper_binary",
    description=(
        "Section 6, Gaussian binary choice (Figs 9-11): A = B = I_2, p = (-20, 0), (20, 0), "
        "P0 = N(mu0, 15 I_2) with mu0 = (0.5, 5) (inside S(Sigma0): several equilibria). "
        "The paper does not state q, r, M, T; chosen: q = 1, r = 1, M = 50, T = 1, 100 steps."),
    A=_t(np.eye(2)), B=_t(np.eye(2)), targets=((-20.0, 0.0), (20.0, 0.0)),
    q=1.0, r=1.0, M=50.0, T=1.0, steps=100, mean=(0.5, 5.0), cov=_t(15 * np.eye(2)),
    n_agents=500,
))

register(Preset(
    name="paper_binary_outside",
    description=("As paper_binary with mu0 = (18, 5), outside S(Sigma0): a unique equilibrium."),
    A=_t(np.eye(2)), B=_t(np.eye(2)), targets=((-20.0, 0.0), (20.0, 0.0)),
    q=1.0, r=1.0, M=50.0, T=1.0, steps=100, mean=(18.0, 5.0), cov=_t(15 * np.eye(2)),
    n_agents=500,
))

register(Preset(
    name="paper_three_targets",
    description=(
        "Section 6, three targets (Figs 1-2): A = [[0, 1], [0.02, -0.3]], B = [[0], [0.3]], "
        "p = (-39.3, -10), (-27, 9.5), (0, 40), P0 = N((-10, 0), 5 I_2), N = 600. q, r, M, T "
        "are not stated in the paper; the values here are this project's choice."),
    A=PAPER_A, B=PAPER_B, targets=PAPER_TARGETS,
    q=1.0, r=1.0, M=50.0, T=10.0, steps=100, mean=(-10.0, 0.0), cov=_t(5 * np.eye(2)),
    n_agents=600,
))

register(Preset(
    name="scalar_binary",
    description="A small scalar game for quick tests: A = 0, B = 1, p = -1, +1, P0 = N(0.1, 0.25).",
    A=((0.0,),), B=((1.0,),), targets=((-1.0,), (1.0,)),
    q=2.0, r=1.0, M=20.0, T=1.0, steps=50, mean=(0.1,), cov=((0.25,),), n_agents=50,
))

DEFAULT_PRESET = "paper_binary"


def preset(name: str) -> Preset:
    """The registered preset ``name`` (a clear error lists the known names)."""
    try:
        return PRESETS[name]
    except KeyError:
        import difflib

        close = difflib.get_close_matches(name, PRESETS, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"unknown preset {name!r}{hint} Known presets: {sorted(PRESETS)}") from None
