"""Bad-input corpus, equilibrium package: Game, populations, fixed points, equilibria, the oracle.

Each row is an input with the exception it must raise and a phrase of its message, or a valid
input with a check of its value against an independent computation (closed forms, scipy's expm,
brute-force minimization). See :mod:`tests.hardening.corpus`.
"""

from __future__ import annotations

from functools import cache

import numpy as np
from scipy.linalg import expm

from equilibrium import (
    AgentType,
    ContinuousGame,
    Empirical,
    Game,
    Gaussian,
    GaussianMixture,
    NonuniformGame,
    best_responses,
    exploitability,
    interim_exploitability,
    interim_monte_carlo,
    simplex_lattice,
)

from .corpus import bad, good, params, run

BR, MC = best_responses, interim_monte_carlo
Z7 = np.zeros(7, dtype=np.int64)

E, T = ValueError, TypeError
A1, B1, P1 = [[0.0]], [[1.0]], [[-1.0], [1.0]]


def game(**kw):
    args = dict(A=A1, B=B1, targets=P1, q=2.0, r=1.0, M=20.0, T=1.0, steps=20)
    args.update(kw)
    return Game(**args)


@cache
def G():
    return game()


@cache
def X0():
    return np.linspace(-0.9, 1.1, 7)[:, None]


@cache
def EQ():
    return G().fixed_points(Empirical(X0()))[0]


@cache
def GAUSS_EQ():
    return G().fixed_points(Gaussian([0.1], [[0.25]]))[0]


def zoh_value(A, B, dt):
    """Independent zero-order hold: Ad = e^{A dt}, Bd = ∫_0^dt e^{A s} ds B (quadrature)."""
    s = np.linspace(0.0, dt, 2001)
    vals = np.array([expm(np.asarray(A) * t) @ np.asarray(B) for t in s])
    w = np.full(s.size, s[1] - s[0])
    w[0] = w[-1] = (s[1] - s[0]) / 2
    return expm(np.asarray(A) * dt), np.einsum("s,sij->ij", w, vals)


def close(a, b, rtol=1e-9):
    return np.allclose(a, b, rtol=rtol, atol=rtol * max(1.0, float(np.max(np.abs(b)))))


CONSTRUCTOR = [
    bad("A-complex", lambda: game(A=[[1j]]), T, "A must be an array of real numbers"),
    bad("A-complex-real-part-only", lambda: game(A=np.array([[1 + 0j]])), T, "A must be an array of real numbers"),
    bad("A-nan", lambda: game(A=[[np.nan]]), E, "A must be finite"),
    bad("A-inf", lambda: game(A=[[np.inf]]), E, "A must be finite"),
    bad("A-not-square", lambda: game(A=[[0.0, 1.0]]), E, "A must be square"),
    bad("A-string", lambda: game(A="abc"), T, "A must be an array of real numbers"),
    bad("A-ragged", lambda: game(A=[[1.0, 2.0], [3.0]]), T, "A must be an array of real numbers"),
    bad("A-3d", lambda: game(A=np.zeros((1, 1, 1))), E, "A must be 2-dimensional"),
    bad("A-None", lambda: game(A=None), T, "A must be"),
    bad("B-rows", lambda: game(B=[[1.0], [0.0]]), E, "B must have shape (1, *)"),
    bad("B-no-column", lambda: game(B=np.zeros((1, 0))), E, "B must have at least one column"),
    bad("B-complex", lambda: game(B=[[1 + 1j]]), T, "B must be an array of real numbers"),
    bad("B-nan", lambda: game(B=[[np.nan]]), E, "B must be finite"),
    bad("targets-nan", lambda: game(targets=[[np.nan], [1.0]]), E, "targets must be finite"),
    bad("targets-empty", lambda: game(targets=np.zeros((0, 1))), E, "targets must have shape (l, 1) with l >= 1"),
    bad("targets-wrong-n", lambda: game(targets=[[1.0, 2.0]]), E, "targets must have shape (l, 1)"),
    bad("targets-duplicate", lambda: game(targets=[[1.0], [1.0]]), E, "targets must be distinct"),
    bad("targets-duplicate-2d", lambda: Game(A=np.eye(2), B=np.eye(2), targets=[[0, 1], [2, 0], [0, 1]]),
        E, "targets must be distinct"),
    bad("targets-complex", lambda: game(targets=[[1j], [1.0]]), T, "targets must be an array of real numbers"),
    bad("q-negative", lambda: game(q=-1.0), E, "q must be >= 0"),
    bad("q-nan", lambda: game(q=np.nan), E, "q must be finite"),
    bad("q-string", lambda: game(q="2"), T, "q must be a real number"),
    bad("q-bool", lambda: game(q=True), T, "q must be a real number"),
    bad("q-complex", lambda: game(q=1j), T, "q must be a real number"),
    bad("r-zero", lambda: game(r=0.0), E, "r must be > 0"),
    bad("r-negative", lambda: game(r=-1.0), E, "r must be > 0"),
    bad("r-inf", lambda: game(r=np.inf), E, "r must be finite"),
    bad("M-zero", lambda: game(M=0.0), E, "M must be > 0"),
    bad("M-inf", lambda: game(M=np.inf), E, "M must be finite"),
    bad("M-string", lambda: game(M="50"), T, "M must be a real number"),
    bad("M-array", lambda: game(M=[1.0, 2.0]), T, "M must be a real number"),
    bad("T-zero", lambda: game(T=0.0), E, "T must be > 0"),
    bad("T-negative", lambda: game(T=-1.0), E, "T must be > 0"),
    bad("T-nan", lambda: game(T=np.nan), E, "T must be finite"),
    bad("steps-zero", lambda: game(steps=0), E, "steps must be >= 1"),
    bad("steps-fraction", lambda: game(steps=2.5), E, "steps must be an integer"),
    bad("steps-string", lambda: game(steps="10"), T, "steps must be an integer"),
    bad("steps-bool", lambda: game(steps=True), T, "steps must be an integer"),
    bad("steps-inf", lambda: game(steps=np.inf), E, "steps must be"),
    good("steps-float-integral", lambda: game(steps=10.0).steps, lambda s: s == 10 and isinstance(s, int)),
    good("scalar-A-B", lambda: Game(A=0.5, B=1.0, targets=[-1.0, 1.0], steps=4), lambda g: g.n == 1 and g.m == 1),
    good("zoh-value", lambda: game(A=[[0.3]], B=[[2.0]], T=1.0, steps=4)._zoh,
         lambda ab: close(ab[0], zoh_value([[0.3]], [[2.0]], 0.25)[0])
         and close(ab[1], zoh_value([[0.3]], [[2.0]], 0.25)[1], rtol=1e-7)),
]

STEP = [
    bad("step-X-nan", lambda: G().step([[np.nan]], [[0.0]]), E, "X must be finite"),
    bad("step-U-nan", lambda: G().step([[0.0]], [[np.nan]]), E, "U must be finite"),
    bad("step-U-inf", lambda: G().step([[0.0]], [[np.inf]]), E, "U must be finite"),
    bad("step-X-wrong-n", lambda: G().step(np.zeros((3, 2)), np.zeros((3, 1))), E, "X must have shape (N, 1)"),
    bad("step-U-wrong-m", lambda: G().step(np.zeros((3, 1)), np.zeros((3, 2))), E, "U must have shape (3, 1)"),
    bad("step-U-wrong-N", lambda: G().step(np.zeros((3, 1)), np.zeros((2, 1))), E, "U must have shape (3, 1)"),
    bad("step-X-1d", lambda: G().step(np.zeros(3), np.zeros((3, 1))), E, "X must be 2-dimensional"),
    bad("step-X-complex", lambda: G().step([[1j]], [[0.0]]), T, "X must be an array of real numbers"),
    bad("step-U-complex", lambda: G().step([[0.0]], [[1j]]), T, "U must be an array of real numbers"),
    bad("step-X-huge", lambda: G().step([[1e200]], [[0.0]]), E, "X must have entries of magnitude"),
    good("step-value", lambda: G().step([[0.5], [-1.0]], [[1.0], [2.0]]),
         lambda x: close(x, np.array([[0.5], [-1.0]]) + np.array([[1.0], [2.0]]) * 0.05)),
    bad("d2-nan", lambda: G().terminal_distance2([[np.nan]]), E, "XK must be finite"),
    bad("d2-wrong-n", lambda: G().terminal_distance2(np.zeros((2, 3))), E, "XK must have shape (N, 1)"),
    bad("d2-1d", lambda: G().terminal_distance2(np.zeros(2)), E, "XK must be 2-dimensional"),
    good("d2-value", lambda: G().terminal_distance2([[0.5], [3.0]]),
         lambda d: close(d, np.array([[2.25, 0.25], [16.0, 4.0]]))),
    bad("cost-X-shape", lambda: G().cost(np.zeros((20, 2, 1)), np.zeros((20, 2, 1))), E,
        "X must have shape (21, N, 1)"),
    bad("cost-U-shape", lambda: G().cost(np.zeros((21, 2, 1)), np.zeros((21, 2, 1))), E,
        "U must have shape (20, 2, 1)"),
    bad("cost-X-nan", lambda: G().cost(np.full((21, 2, 1), np.nan), np.zeros((20, 2, 1))), E, "X must be finite"),
    bad("cost-mean-shape", lambda: G().cost(np.zeros((21, 2, 1)), np.zeros((20, 2, 1)), mean=np.zeros((20, 1))),
        E, "mean must have shape (21, 1)"),
    good("cost-value", lambda: G().cost(np.ones((21, 1, 1)), np.ones((20, 1, 1))),
         lambda c: close(c, [0.5 * 1.0 + 0.5 * 20 * 0.0])),
    bad("track-path-shape", lambda: G().track(np.zeros((20, 1))), E, "path must have shape (21, 1)"),
    bad("track-path-nan", lambda: G().track(np.full((21, 1), np.nan)), E, "path must be finite"),
    bad("mean-path-split-sum", lambda: G().mean_path([0.0], [2.0, 3.0]), E, "split must be non-negative and sum to 1"),
    bad("mean-path-split-negative", lambda: G().mean_path([0.0], [-0.5, 1.5]), E,
        "split must be non-negative and sum to 1"),
    bad("mean-path-split-length", lambda: G().mean_path([0.0], [1.0]), E, "split must have shape (2,)"),
    bad("mean-path-split-nan", lambda: G().mean_path([0.0], [np.nan, 1.0]), E, "split must be finite"),
    bad("mean-path-xbar0-shape", lambda: G().mean_path([0.0, 1.0], [0.5, 0.5]), E, "xbar0 must have shape (1,)"),
    bad("mean-path-xbar0-complex", lambda: G().mean_path([1j], [0.5, 0.5]), T, "xbar0 must be an array of real"),
    good("mean-path-start-end", lambda: G().mean_path([0.3], [0.25, 0.75]),
         lambda y: close(y[0], [0.3]) and abs(y[-1, 0] - 0.5) < 0.5),
]


def _pop_cases():
    rng = np.random.default_rng(0)
    gauss = Gaussian([0.0, 1.0], np.eye(2))
    mix = GaussianMixture([0.5, 0.5], [[0.0], [1.0]], [[[1.0]], [[2.0]]])
    return [
        bad("emp-1d", lambda: Empirical(np.zeros(3)), E, "X0 must be 2-dimensional"),
        bad("emp-empty", lambda: Empirical(np.zeros((0, 1))), E, "X0 must hold at least one agent"),
        bad("emp-nan", lambda: Empirical([[np.nan]]), E, "X0 must be finite"),
        bad("emp-huge", lambda: Empirical([[1e200], [0.0]]), E, "X0 must have entries of magnitude"),
        bad("emp-complex", lambda: Empirical([[1j]]), T, "X0 must be an array of real numbers"),
        bad("emp-string", lambda: Empirical("abc"), T, "X0 must be an array of real numbers"),
        bad("gauss-mean-nan", lambda: Gaussian([np.nan], [[1.0]]), E, "mean must be finite"),
        bad("gauss-mean-huge", lambda: Gaussian([1e200], [[1.0]]), E, "mean must have entries of magnitude"),
        bad("gauss-cov-asym", lambda: Gaussian([0, 0], [[1, 0.5], [0, 1]]), E, "cov must be symmetric"),
        bad("gauss-cov-neg", lambda: Gaussian([0], [[-1.0]]), E, "cov must be positive semi-definite"),
        bad("gauss-cov-shape", lambda: Gaussian([0, 0], np.eye(3)), E, "cov must have shape (2, 2)"),
        bad("gauss-cov-complex", lambda: Gaussian([0], [[1j]]), T, "cov must be an array of real numbers"),
        bad("gauss-cov-nan", lambda: Gaussian([0], [[np.nan]]), E, "cov must be finite"),
        bad("gauss-sample-fraction", lambda: gauss.sample(2.7, rng), E, "size must be an integer"),
        bad("gauss-sample-negative", lambda: gauss.sample(-1, rng), E, "size must be >= 0"),
        bad("gauss-sample-string", lambda: gauss.sample("3", rng), T, "size must be an integer"),
        bad("gauss-sample-rng", lambda: gauss.sample(3, None), T, "rng must be a numpy.random.Generator"),
        bad("gauss-sample-seed-int", lambda: gauss.sample(3, 0), T, "rng must be a numpy.random.Generator"),
        good("gauss-sample-zero", lambda: gauss.sample(0, rng), lambda x: x.shape == (0, 2)),
        good("gauss-sample-float-integral", lambda: gauss.sample(3.0, rng), lambda x: x.shape == (3, 2)),
        good("gauss-sample-moments", lambda: Gaussian([1.0], [[4.0]]).sample(40000, np.random.default_rng(1)),
             lambda x: abs(x.mean() - 1.0) < 5 * 2 / 200 and abs(x.var() - 4.0) < 5 * 4 * np.sqrt(2 / 40000)),
        good("gauss-scalar-cov", lambda: Gaussian([0.0, 0.0], 2.0).cov, lambda c: close(c, 2 * np.eye(2))),
        bad("mix-weights-neg", lambda: GaussianMixture([-0.5, 1.5], [[0.0], [1.0]], [[[1.0]], [[1.0]]]), E,
            "weights must be non-negative and sum to 1"),
        bad("mix-weights-sum", lambda: GaussianMixture([0.5, 0.6], [[0.0], [1.0]], [[[1.0]], [[1.0]]]), E,
            "weights must be non-negative and sum to 1"),
        bad("mix-means-shape", lambda: GaussianMixture([0.5, 0.5], [[0.0]], [[[1.0]], [[1.0]]]), E,
            "means must have shape (2, n)"),
        bad("mix-covs-shape", lambda: GaussianMixture([0.5, 0.5], [[0.0], [1.0]], [[[1.0]]]), E,
            "covs must have shape (2, 1, 1)"),
        bad("mix-covs-nan", lambda: GaussianMixture([0.5, 0.5], [[0.0], [1.0]], [[[np.nan]], [[1.0]]]), E,
            "cov must be finite"),
        bad("mix-covs-complex", lambda: GaussianMixture([0.5, 0.5], [[0.0], [1.0]], [[[1j]], [[1.0]]]), T,
            "covs must be an array of real numbers"),
        bad("mix-sample-fraction", lambda: mix.sample(2.7, rng), E, "size must be an integer"),
        bad("mix-sample-negative", lambda: mix.sample(-2, rng), E, "size must be >= 0"),
        good("mix-sample-mean", lambda: mix.sample(40000, np.random.default_rng(2)),
             lambda x: abs(x.mean() - 0.5) < 5 * np.sqrt((1.5 + 0.25) / 40000)),
    ]


POPULATIONS = _pop_cases()


def _cost_to_go_choice(g, eq, X0):
    """Independent target choice: the l tracking problems solved by brute-force least squares."""
    K = g.steps
    Ad, Bd, dt = float(g.Ad[0, 0]), float(g.Bd[0, 0]), g.dt
    # x_k = Ad^k x0 + Σ_{s<k} Ad^{k-1-s} Bd u_s
    Phi = np.array([[Ad ** (k - 1 - s) * Bd if s < k else 0.0 for s in range(K)] for k in range(K + 1)])
    pw = Ad ** np.arange(K + 1)
    out = []
    for x0 in X0[:, 0]:
        costs = []
        for p in g.targets[:, 0]:
            rows = [np.sqrt(g.q * dt / 2) * Phi[:K], np.sqrt(g.r * dt / 2) * np.eye(K), np.sqrt(g.M / 2) * Phi[K:]]
            rhs = [np.sqrt(g.q * dt / 2) * (eq.mean_path[:K, 0] - pw[:K] * x0), np.zeros(K),
                   np.sqrt(g.M / 2) * (np.array([p]) - pw[K] * x0)]
            Gm, h = np.vstack(rows), np.concatenate(rhs)
            u, *_ = np.linalg.lstsq(Gm, h, rcond=None)
            costs.append(float(np.sum((Gm @ u - h) ** 2)))
        out.append(int(np.argmin(costs)))
    return np.array(out)


EQUILIBRIA = [
    bad("fp-population-type", lambda: G().fixed_points(np.zeros((3, 1))), T, "population must be Empirical"),
    bad("fp-population-dim", lambda: G().fixed_points(Empirical(np.zeros((3, 2))),), E,
        "population has state dimension 2"),
    bad("fp-tol-zero", lambda: G().fixed_points(Empirical(X0()), tol=0.0), E, "tol must be > 0"),
    bad("fp-grid-small", lambda: G().fixed_points(Empirical(X0()), grid=2), E, "grid must be >= 3"),
    bad("fp-starts-zero", lambda: G().fixed_points(Empirical(X0()), starts=0), E, "starts must be >= 1"),
    bad("fp-fine-one", lambda: G().fixed_points(Empirical(X0()), fine=1), E, "fine must be >= 2"),
    bad("fp-unknown-option", lambda: G().fixed_points(Empirical(X0()), method="x"), T, "method"),
    bad("fp-steps-huge", lambda: game(steps=10**7).fixed_points(Empirical(X0())), E, "steps = 10000000"),
    good("fp-empirical-choice", lambda: EQ(),
         lambda eq: np.array_equal(np.bincount(_cost_to_go_choice(G(), eq, X0()), minlength=2), eq.counts)),
    bad("choice-X0-shape", lambda: EQ().choice(np.zeros((3, 2))), E, "X0 must have shape (N, 1)"),
    bad("choice-X0-nan", lambda: EQ().choice([[np.nan]]), E, "X0 must be finite"),
    bad("rollout-choice-negative", lambda: EQ().rollout(X0(), choice=-np.ones(7, int)), E,
        "choice must hold target indices in [0, 2)"),
    bad("rollout-choice-scalar-negative", lambda: EQ().rollout(X0(), choice=-1), E,
        "choice must hold target indices in [0, 2)"),
    bad("rollout-choice-too-big", lambda: EQ().rollout(X0(), choice=np.full(7, 2)), E,
        "choice must hold target indices in [0, 2)"),
    bad("rollout-choice-float", lambda: EQ().rollout(X0(), choice=np.full(7, 0.5)), T,
        "choice must hold integer target indices"),
    bad("rollout-choice-shape", lambda: EQ().rollout(X0(), choice=np.zeros(3, int)), E, "choice must have shape (7,)"),
    bad("rollout-X0-huge", lambda: EQ().rollout([[1e200]]), E, "X0 must have entries of magnitude"),
    good("rollout-choice-scalar", lambda: EQ().rollout(X0(), choice=1)[0][-1, :, 0],
         lambda x: np.all(x > 0)),
    bad("control-k-negative", lambda: EQ().control(-1, X0(), choice=Z7), E, "k must be an integer in [0, 20)"),
    bad("control-k-too-big", lambda: EQ().control(20, X0(), choice=Z7), E, "k must be an integer in [0, 20)"),
    bad("control-k-float", lambda: EQ().control(1.5, X0(), choice=Z7), T, "k must be an integer"),
    bad("control-choice-range", lambda: EQ().control(0, X0(), choice=Z7 + 3), E, "choice must hold target indices"),
    bad("cost-to-go-nan", lambda: EQ().cost_to_go([[np.nan]]), E, "X0 must be finite"),
]

ORACLE = [
    bad("br-no-X0", lambda: BR(G(), EQ()), E, "X0 (N, n) must be given with eq"),
    bad("br-both", lambda: BR(G(), EQ(), X0(), trajectories=EQ().rollout(X0())), E, "give exactly one of eq"),
    bad("br-neither", lambda: BR(G()), E, "give exactly one of eq"),
    bad("br-traj-not-pair", lambda: BR(G(), trajectories=np.zeros(3)), T, "trajectories must be a pair"),
    bad("br-traj-dynamics", lambda: BR(G(), trajectories=(np.ones((21, 2, 1)) * np.arange(21)[:, None, None],
                                                                     np.zeros((20, 2, 1)))), E, "follow the dynamics"),
    bad("br-traj-nan", lambda: BR(G(), trajectories=(np.full((21, 2, 1), np.nan), np.zeros((20, 2, 1)))), E,
        "X must be finite"),
    bad("br-traj-X0", lambda: BR(G(), X0=X0(), trajectories=EQ().rollout(X0())), E, "X0 must not be given"),
    bad("br-agents-range", lambda: BR(G(), EQ(), X0(), agents=[7]), E, "agents must be indices in [0, 7)"),
    bad("br-agents-negative", lambda: BR(G(), EQ(), X0(), agents=[-1]), E, "agents must be indices in [0, 7)"),
    bad("br-agents-float", lambda: BR(G(), EQ(), X0(), agents=[0.5]), E, "agents must be a non-empty"),
    bad("br-agents-empty", lambda: BR(G(), EQ(), X0(), agents=[]), E, "agents must be a non-empty"),
    bad("br-chunk-zero", lambda: BR(G(), EQ(), X0(), chunk_size=0), E, "chunk_size must be a positive integer"),
    bad("br-chunk-float", lambda: BR(G(), EQ(), X0(), chunk_size=1.5), E, "chunk_size must be a positive"),
    bad("br-eq-type", lambda: BR(G(), "eq", X0()), T, "eq must be an Equilibrium"),
    bad("br-eq-other-game", lambda: BR(game(M=10.0), EQ(), X0()), E, "different game"),
    bad("br-X0-nan", lambda: BR(G(), EQ(), [[np.nan]]), E, "X0 must be finite"),
    bad("br-X0-huge", lambda: BR(G(), EQ(), [[1e200], [0.0]]), E, "X0 must have entries of magnitude"),
    bad("br-agent-types-uniform", lambda: BR(G(), EQ(), X0(), agent_types=[1] * 7), E,
        "agent_types must be in 0..0"),
    good("expl-nonnegative", lambda: exploitability(G(), EQ(), X0()), lambda e: np.all(e >= 0) and e.shape == (7,)),
    bad("interim-n-agents-zero", lambda: interim_exploitability(G(), GAUSS_EQ(), [0.0], 0), E,
        "n_agents must be a positive integer"),
    bad("interim-n-agents-one", lambda: interim_exploitability(G(), GAUSS_EQ(), [0.0], 1), E, "n_agents must be >= 2"),
    bad("interim-n-agents-float", lambda: interim_exploitability(G(), GAUSS_EQ(), [0.0], 2.5), E,
        "n_agents must be a positive integer"),
    bad("interim-empirical", lambda: interim_exploitability(G(), EQ(), [0.0], 5), T, "needs a distribution"),
    bad("interim-x0-nan", lambda: interim_exploitability(G(), GAUSS_EQ(), [np.nan], 5), E, "x0 must be finite"),
    bad("interim-others-mean-shape", lambda: interim_exploitability(G(), GAUSS_EQ(), [0.0], 5,
                                                                    others_mean=np.zeros((3, 1))), E, "others_mean"),
    bad("mc-samples-one", lambda: MC(G(), GAUSS_EQ(), [0.0], 5, np.random.default_rng(0), samples=1), E,
        "samples must be >= 2"),
    bad("mc-samples-fraction", lambda: MC(G(), GAUSS_EQ(), [0.0], 5, np.random.default_rng(0),
                                                           samples=2.5), E, "samples must be an integer"),
    bad("mc-rng", lambda: MC(G(), GAUSS_EQ(), [0.0], 5, 0), T, "rng must be a numpy.random.Generator"),
]

def agent_type(**kw):
    args = dict(A=A1, B=B1, M=[20.0, 20.0])
    args.update(kw)
    return AgentType(**args)


def nonuniform(types=None, **kw):
    args = dict(targets=P1, q=2.0, r=1.0, T=1.0, steps=10)
    args.update(kw)
    return NonuniformGame([agent_type(), agent_type(M=[0.5, 20.0])] if types is None else types, **args)


@cache
def NU_EQ():
    return nonuniform().fixed_points(Gaussian([0.1], [[0.25]]))[0]


def cg(**kw):
    args = dict(A=A1, B=B1, targets=P1, q=2.0, r=1.0, M=20.0, T=1.0)
    args.update(kw)
    return ContinuousGame(**args)


NONUNIFORM = [
    bad("type-A-complex", lambda: agent_type(A=[[1j]]), T, "A must be an array of real numbers"),
    bad("type-B-complex", lambda: agent_type(B=[[1j]]), T, "B must be an array of real numbers"),
    bad("type-B-rows", lambda: agent_type(B=[[1.0], [1.0]]), E, "B must have shape (1, *)"),
    bad("type-M-negative", lambda: agent_type(M=[-1.0, 2.0]), E, "M must hold terminal weights > 0"),
    bad("type-M-nan", lambda: agent_type(M=[np.nan, 2.0]), E, "M must be finite"),
    bad("type-weight-negative", lambda: agent_type(weight=-1.0), E, "weight must be >= 0"),
    bad("type-name-int", lambda: agent_type(name=3), T, "name must be a str"),
    bad("nu-types-empty", lambda: nonuniform(types=[]), E, "types must hold at least one AgentType"),
    bad("nu-types-not-type", lambda: nonuniform(types=["a"]), T, "types[0] must be an AgentType"),
    bad("nu-types-n-mismatch", lambda: nonuniform(types=[agent_type(), agent_type(A=np.eye(2), B=[[1.0], [0.0]])]),
        E, "types[1].A must have shape (1, 1)"),
    bad("nu-M-count", lambda: nonuniform(types=[agent_type(M=[1.0, 2.0, 3.0])]), E, "types[0].M must have 2 entries"),
    bad("nu-weights-zero", lambda: nonuniform(types=[agent_type(weight=0.0)]), E, "weights must not all be 0"),
    bad("nu-targets-duplicate", lambda: nonuniform(targets=[[1.0], [1.0]]), E, "targets must be distinct"),
    bad("nu-targets-complex", lambda: nonuniform(targets=[[1j], [1.0]]), T, "targets must be an array of real numbers"),
    bad("nu-steps-zero", lambda: nonuniform(steps=0), E, "steps must be >= 1"),
    bad("nu-step-types-range", lambda: nonuniform().step([[0.0]], [[0.0]], agent_types=[2]), E,
        "agent_types must be in 0..1"),
    bad("nu-step-types-float", lambda: nonuniform().step([[0.0]], [[0.0]], agent_types=[0.5]), T,
        "agent_types must hold integer type indices"),
    bad("nu-step-X-nan", lambda: nonuniform().step([[np.nan]], [[0.0]], agent_types=[0]), E, "X must be finite"),
    bad("nu-step-U-shape", lambda: nonuniform().step([[0.0]], [[0.0, 1.0]], agent_types=[0]), E,
        "U must have shape (1, 1)"),
    bad("nu-types-required", lambda: nonuniform().step([[0.0]], [[0.0]]), E, "agent_types is required"),
    bad("nu-rollout-choice-negative", lambda: NU_EQ().rollout([[0.0], [0.1]], choice=-1, agent_types=[0, 1]), E,
        "choice must hold target indices in [0, 2)"),
    bad("nu-control-k-range", lambda: NU_EQ().control(10, [[0.0]], choice=0, agent_types=[0]), E,
        "k must be an integer in [0, 10)"),
    good("nu-step-value", lambda: nonuniform().step([[0.5], [1.0]], [[1.0], [2.0]], agent_types=[0, 1]),
         lambda x: close(x, [[0.5 + 0.1], [1.0 + 0.2]])),
    bad("cg-r-zero", lambda: cg(r=0.0), E, "r must be > 0"),
    bad("cg-M-nan", lambda: cg(M=np.nan), E, "M must be finite"),
    bad("cg-A-complex", lambda: cg(A=[[1j]]), T, "A must be an array of real numbers"),
    bad("cg-rtol-zero", lambda: cg(rtol=0.0), E, "rtol must be > 0"),
    bad("cg-targets-duplicate", lambda: cg(targets=[[1.0], [1.0]]), E, "targets must be distinct"),
    bad("cg-split-sum", lambda: cg().mean_path([0.0], [2.0, 3.0], 0.5), E, "split must be non-negative and sum to 1"),
    bad("cg-xbar0-shape", lambda: cg().mean_path([0.0, 1.0], [0.5, 0.5], 0.5), E, "xbar0 must have shape (1,)"),
    bad("cg-t-negative", lambda: cg().gamma(-1.0), E, "t must lie in [0, T]"),
    bad("cg-t-late", lambda: cg().gamma(2.0), E, "t must lie in [0, T]"),
    bad("cg-t-nan", lambda: cg().gamma(np.nan), E, "t must lie in [0, T]"),
    bad("lattice-resolution-negative", lambda: simplex_lattice(3, -1), E, "resolution must be >= 1"),
    bad("lattice-l-fraction", lambda: simplex_lattice(2.5, 4), E, "l must be an integer"),
    good("lattice-points", lambda: simplex_lattice(3, 4), lambda p: p.shape == (15, 3) and close(p.sum(axis=1), 1.0)),
    good("cg-gamma-terminal", lambda: cg().gamma(1.0), lambda G: close(G, [[20.0]], rtol=1e-8)),
]

CASES = CONSTRUCTOR + STEP + POPULATIONS + EQUILIBRIA + ORACLE + NONUNIFORM


@params(CASES)
def test_corpus(case):
    run(case)
