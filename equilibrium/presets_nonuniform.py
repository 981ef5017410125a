"""Worked examples of section 5: a priori preferences change the split.

Each preset is a uniform preset of :mod:`equilibrium.presets` in which a fraction of the agents is
"left-leaning": its terminal weight for target 1 is small (an a priori affinity for p_1,
eq. (30) eq:sysininitial), the others keep the uniform game's M. Where the paper is silent (it gives no
numbers for section 5) the values are this project's choice and are stated in the description.

Run ``python -m equilibrium.presets_nonuniform`` to print, for every preset, the uniform game's
equilibria next to the nonuniform ones (overall split, split by type, social cost, residual), a
Monte Carlo check (10^5 sampled agents with sampled types playing the equilibrium feedback laws
reproduce the anticipated mean path), the finite-population (Empirical) equilibria of a sampled
population, and the constants of Assumption ``assumption: bounds``.

>>> from equilibrium.presets_nonuniform import nonuniform_preset
>>> p = nonuniform_preset("scalar_preferences")
>>> game, population = p.game(), p.population()
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .game import Game
from .nonuniform import AgentType, NonuniformGame
from .populations import Empirical, Gaussian

__all__ = ["NONUNIFORM_PRESETS", "NonuniformPreset", "main", "nonuniform_preset"]


@dataclass(frozen=True)
class NonuniformPreset:
    """A nonuniform game (by value) and its Gaussian initial distribution.

    Attributes:
        name, description: registry key and what it shows.
        A, B, targets: shared dynamics and destinations (nested tuples).
        M: the uniform game's terminal weight (the reference game).
        type_M: per type, the (l,) terminal weights M_θj.
        type_weights, type_names: per type.
        q, r, T, steps, mean, cov: as in :class:`equilibrium.presets.Preset`.
        n_agents: size of the finite population of the Empirical example.
    """

    name: str
    description: str
    A: tuple
    B: tuple
    targets: tuple
    M: float
    type_M: tuple
    type_weights: tuple
    type_names: tuple
    q: float
    r: float
    T: float
    steps: int
    mean: tuple
    cov: tuple
    n_agents: int = 100

    def game(self, **overrides) -> NonuniformGame:
        """The :class:`NonuniformGame`; overrides replace q, r, T, steps."""
        kw = dict(q=self.q, r=self.r, T=self.T, steps=self.steps)
        unknown = set(overrides) - set(kw)
        if unknown:
            raise ValueError(f"unknown game override(s) {sorted(unknown)}; allowed: {sorted(kw)}")
        kw.update(overrides)
        types = [AgentType(A=self.A, B=self.B, M=list(M), weight=w, name=nm)
                 for M, w, nm in zip(self.type_M, self.type_weights, self.type_names, strict=True)]
        return NonuniformGame(types, self.targets, **kw)

    def uniform_game(self, **overrides) -> Game:
        """The reference uniform game: every agent has terminal weight M for every target."""
        kw = dict(q=self.q, r=self.r, T=self.T, steps=self.steps)
        kw.update(overrides)
        return Game(self.A, self.B, self.targets, M=self.M, **kw)

    def population(self) -> Gaussian:
        return Gaussian(np.asarray(self.mean, dtype=float), np.asarray(self.cov, dtype=float))


NONUNIFORM_PRESETS: dict[str, NonuniformPreset] = {}


def _register(p: NonuniformPreset) -> NonuniformPreset:
    if p.name in NONUNIFORM_PRESETS:
        raise ValueError(f"preset {p.name!r} is already registered")
    NONUNIFORM_PRESETS[p.name] = p
    return p


_register(NonuniformPreset(
    name="scalar_preferences",
    description=("scalar_binary (A = 0, B = 1, p = -1, +1, q = 2, r = 1, M = 20, T = 1, 50 steps, "
                 "P0 = N(0.1, 0.25)) with 30% left-leaning agents, M = (0.5, 20): their cost of ending "
                 "away from p_1 is 40 times smaller than from p_2. 70% keep M = (20, 20)."),
    A=((0.0,),), B=((1.0,),), targets=((-1.0,), (1.0,)), M=20.0,
    type_M=((0.5, 20.0), (20.0, 20.0)), type_weights=(0.3, 0.7), type_names=("left-leaning", "neutral"),
    q=2.0, r=1.0, T=1.0, steps=50, mean=(0.1,), cov=((0.25,),), n_agents=50,
))

_register(NonuniformPreset(
    name="paper_binary_preferences",
    description=("paper_binary (A = B = I_2, p = (-20, 0), (20, 0), q = r = 1, M = 50, T = 1, 100 steps, "
                 "P0 = N((0.5, 5), 15 I_2): three uniform equilibria) with 30% left-leaning agents, "
                 "M = (0.5, 50); 70% keep M = (50, 50)."),
    A=((1.0, 0.0), (0.0, 1.0)), B=((1.0, 0.0), (0.0, 1.0)), targets=((-20.0, 0.0), (20.0, 0.0)), M=50.0,
    type_M=((0.5, 50.0), (50.0, 50.0)), type_weights=(0.3, 0.7), type_names=("left-leaning", "neutral"),
    q=1.0, r=1.0, T=1.0, steps=100, mean=(0.5, 5.0), cov=((15.0, 0.0), (0.0, 15.0)), n_agents=60,
))

_register(NonuniformPreset(
    name="three_targets_preferences",
    description=("Three targets p = (-2, 0), (2, 0), (0, 2) for integrators (A = 0, B = I_2), q = r = 1, "
                 "M = 5, T = 1, 40 steps, P0 = N((0.2, 0.5), I_2); 40% of the agents prefer p_1 and then "
                 "p_3, M = (1, 5, 3); 60% keep M = (5, 5, 5). Basins of the first type are bounded by "
                 "conics (three pairwise quadrics)."),
    A=((0.0, 0.0), (0.0, 0.0)), B=((1.0, 0.0), (0.0, 1.0)), targets=((-2.0, 0.0), (2.0, 0.0), (0.0, 2.0)),
    M=5.0, type_M=((1.0, 5.0, 3.0), (5.0, 5.0, 5.0)), type_weights=(0.4, 0.6),
    type_names=("prefers p1", "neutral"), q=1.0, r=1.0, T=1.0, steps=40, mean=(0.2, 0.5),
    cov=((1.0, 0.0), (0.0, 1.0)), n_agents=40,
))


def nonuniform_preset(name: str) -> NonuniformPreset:
    """The registered preset ``name`` (a clear error lists the known names)."""
    try:
        return NONUNIFORM_PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown nonuniform preset {name!r}; known: {sorted(NONUNIFORM_PRESETS)}") from None


def _fmt(a) -> str:
    return np.array2string(np.asarray(a, dtype=float), precision=4, suppress_small=True).replace("\n", "")


def report(p: NonuniformPreset, *, mc_agents: int = 100_000, seed: int = 0) -> str:
    """The text printed by :func:`main` for one preset."""
    lines = [f"== {p.name}", p.description]
    pop = p.population()
    ug = p.uniform_game()
    t0 = time.perf_counter()
    ueqs = ug.fixed_points(pop)
    lines.append(f"uniform game (every agent M = {p.M:g}): {len(ueqs)} equilibrium(s)")
    for e in ueqs:
        lines.append(f"  split {_fmt(e.split)}  social cost {e.social_cost:.6g}")
    game = p.game()
    eqs = game.fixed_points(pop)
    t1 = time.perf_counter()
    names = ", ".join(f"{nm} (weight {w:g}, M = {_fmt(game.M[i])})"
                      for i, (nm, w) in enumerate(zip(p.type_names, game.weights, strict=True)))
    lines.append(f"nonuniform game, types: {names}: {len(eqs)} equilibrium(s)  [{eqs.message}; "
                 f"{t1 - t0:.1f} s for both games]")
    for e in eqs:
        lines.append(f"  split {_fmt(e.split)}  by type {_fmt(e.split_by_type)}  social cost {e.social_cost:.6g}  "
                     f"residual {e.residual:.1e}  Newton iterations {e.iterations}  stability {e.stability:.3g}")
        lines.append(f"    basin statistics: {'; '.join(e.info['statistics'])}")
    # pairing of uniform and nonuniform equilibria (nearest split) to show the change
    for e in ueqs:
        near = min(eqs, key=lambda f, e=e: float(np.max(np.abs(f.split - e.split))))
        lines.append(f"  preferences move the split {_fmt(e.split)} -> {_fmt(near.split)} "
                     f"(change {_fmt(near.split - e.split)})")
    rng = np.random.default_rng(seed)
    best = eqs[0]
    X0 = pop.sample(mc_agents, rng)
    a = rng.choice(game.n_types, size=mc_agents, p=game.weights)
    X, _U = best.rollout(X0, agent_types=a)
    err = float(np.max(np.abs(X.mean(axis=1) - best.mean_path)))
    sd = float(np.max(X.std(axis=1)))
    split_mc = np.bincount(best.choice(X0, agent_types=a), minlength=game.l) / mc_agents
    lines.append(f"Monte Carlo ({mc_agents} agents, types drawn with the weights) of the lowest-cost equilibrium: "
                 f"max_t |mean - x_hat| = {err:.4f} (max_t sd / sqrt(N) = {sd / np.sqrt(mc_agents):.4f}), "
                 f"sampled split {_fmt(split_mc)}")
    N = p.n_agents
    XE = pop.sample(N, rng)
    idx = np.repeat(np.arange(game.n_types), np.round(game.weights * N).astype(int))[:N]
    idx = np.concatenate([idx, np.full(N - idx.size, game.n_types - 1)]).astype(int)
    eE = game.fixed_points(Empirical(XE), agent_types=idx, allow_empty=True)
    lines.append(f"finite population of N = {N} sampled agents ({np.bincount(idx).tolist()} per type): {eE.message}")
    for e in eE:
        XR, _ = e.rollout(XE, agent_types=idx)
        rel = float(np.max(np.abs(XR.mean(axis=1) - e.mean_path)) / np.max(np.abs(e.mean_path)))
        lines.append(f"  counts by type {e.counts_by_type.tolist()}  split {_fmt(e.split)}  residual {e.residual:.1e}  "
                     f"rollout mean vs x_hat (relative) {rel:.1e}")
    lines.append("Assumption 'bounds' (discrete analogues): " + str(game.assumption_bounds(pop)))
    return "\n".join(lines)


def main(names=None) -> None:
    """Print :func:`report` for the given presets (default: all)."""
    for name in names or sorted(NONUNIFORM_PRESETS):
        print(report(nonuniform_preset(name)))
        print()


if __name__ == "__main__":
    main()
