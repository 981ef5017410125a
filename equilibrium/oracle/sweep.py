"""The oracle's result and its backward sweeps over blocks of agents (:mod:`equilibrium.oracle`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .gains import DeviationGains
from .precision import warn_if_inconsistent


# ---------------------------------------------------------------------------- result
class EpsSummary:
    """``mean_eps`` / ``max_eps`` of a result holding the evaluated agents' ε in ``eps``."""

    eps: np.ndarray

    @property
    def mean_eps(self) -> float:
        """Average ε over the agents evaluated."""
        return float(np.mean(self.eps))

    @property
    def max_eps(self) -> float:
        """max_i ε_i: the ε of the ε-Nash property (Theorem 9 (``theorem:nash``)) over the agents evaluated."""
        return float(np.max(self.eps))


@dataclass(frozen=True, eq=False)
class ExploitabilityResult(EpsSummary):
    """Each listed agent's equilibrium cost, exact best-response cost and gap.

    Attributes (A = number of agents evaluated, l targets, K steps):
        agents: (A,) indices of the agents in the population (``arange(N)`` by default; for
            :func:`interim_exploitability`, indices of the own states given).
        eps: (A,) ε_i ≥ 0, the best gain of a unilateral deviation (sum of non-negative terms).
        equilibrium_cost: (A,) J_i when every agent plays the given policies (``Game.cost``); in the
            interim setting E[J_i | x_{i,0}] (NaN if the others' covariance is unknown).
        best_response_cost: (A,) min over u_i of J_i (interim: of E[J_i | x_{i,0}]).
        best_response_target: (A,) target index of the best response (ties → lowest index).
        target_costs: (A, l) best cost when committing to each target.
        n_agents: N.
        q_effective: q (1 − 1/N)².
        setting: "realized" (initial states known) or "interim" (section 4).
        best_response_states: (K+1, A, n) best-response trajectories, if requested.
        best_response_controls: (K, A, m) best-response controls (open-loop), if requested.
        message: what was computed.
        agent_types: (A,) the evaluated agents' types (NonuniformGame), else None.
    """

    agents: np.ndarray
    eps: np.ndarray
    equilibrium_cost: np.ndarray
    best_response_cost: np.ndarray
    best_response_target: np.ndarray
    target_costs: np.ndarray
    n_agents: int
    q_effective: float
    setting: str = "realized"
    best_response_states: np.ndarray | None = None
    best_response_controls: np.ndarray | None = None
    message: str = ""
    agent_types: np.ndarray | None = None

    def __post_init__(self):
        # a posteriori precision check: Game.cost and the Riccati sweep must agree (oracle.precision)
        warn_if_inconsistent(self.eps, self.equilibrium_cost, self.best_response_cost, stacklevel=5)

    def __repr__(self) -> str:
        return (f"ExploitabilityResult(setting={self.setting!r}, N={self.n_agents}, agents={self.agents.size}, "
                f"mean_eps={self.mean_eps:.6g}, max_eps={self.max_eps:.6g})")


# ---------------------------------------------------------------------------- core sweep
def _sweep(game, dg: DeviationGains, X: np.ndarray, U: np.ndarray, z_of, keep_c: bool, jT=None):
    """Backward sweep for a block of C agents (:mod:`equilibrium.oracle`).

    Args:
        X: (K+1, C, n) the agents' own trajectories under the given policies; U: (K, C, m).
        z_of: k ↦ (C, n) or (n,) the tracked path z_{·,k}.
        keep_c: also return c_{·,k} for k = 0..K, (K+1, C, n), for best-response trajectories.
        jT: (C,) rows of ``dg.b`` to complete the square with (default: the target each X ends
            nearest to, for a uniform game).

    Returns:
        V (C, l) target costs (l = rows of ``dg.b``), regret (C,) the completed-square sum for
        target j_T, j_T (C,), and the c history (or None).
    """
    K, C = game.steps, X.shape[1]
    g = dg.gains
    Qd = dg.q_effective * game.dt
    if jT is None:
        jT = np.argmin(game.terminal_distance2(X[K]), axis=1)
    c = np.zeros((C, X.shape[2]))
    e = np.zeros(C)
    f = np.zeros((C, dg.b.shape[1]))
    reg = np.zeros(C)
    hist = np.empty((K + 1, C, game.n)) if keep_c else None
    if keep_c:
        hist[K] = c
    for k in range(K - 1, -1, -1):
        # c holds c_{k+1}: completed square of the given control at step k, target j_T
        du = U[k] + X[k] @ g.K[k].T
        du += c @ g.SinvBT[k].T
        du += np.take(dg.bS[k], jT, axis=0)
        y = du @ dg.S_chol[k]  # rows: L'ᵀ du
        reg += 0.5 * np.einsum("ca,ca->c", y, y)
        Wc = c @ g.W[k]  # W symmetric
        e -= 0.5 * np.einsum("ci,ci->c", c, Wc)
        f -= Wc @ dg.b[k + 1].T
        z = z_of(k)
        c = c @ g.Acl[k]
        if Qd != 0.0:
            e += (0.5 * Qd) * (np.einsum("ci,ci->c", z, z) if z.ndim == 2 else z @ z)
            c -= Qd * z
        if keep_c:
            hist[k] = c
    x0 = X[0]
    quad = 0.5 * np.einsum("ci,ij,cj->c", x0, g.Gamma[0], x0)
    V = (quad + np.einsum("ci,ci->c", c, x0) + e)[:, None] + x0 @ dg.b[0].T + dg.d[0][None, :] + f
    return V, reg, jT, hist


def _forward(game, dg: DeviationGains, x0: np.ndarray, target: np.ndarray, hist: np.ndarray, step=None):
    """Best-response trajectories: u_k = −K'_k x_k − S'_k⁻¹Bdᵀ(b^{j*}_{k+1} + c_{k+1}) (eq. (8) eq:ctr).

    ``target`` indexes the rows of ``dg.b``; ``step`` (default ``game.step``) is (X, U) ↦ next X."""
    K = game.steps
    g = dg.gains
    step = game.step if step is None else step
    Xb = np.empty((K + 1, x0.shape[0], game.n))
    Ub = np.empty((K, x0.shape[0], game.m))
    Xb[0] = x0
    for k in range(K):
        beta = dg.b[k + 1][target] + hist[k + 1]
        Ub[k] = -Xb[k] @ g.K[k].T - beta @ g.SinvBT[k].T
        Xb[k + 1] = step(Xb[k], Ub[k])
    return Xb, Ub


def _agent_blocks(agents: np.ndarray, chunk_size: int):
    """Yield (slice into ``agents``, index of those agents) per block of ``chunk_size``; a run of
    consecutive agents is indexed by a slice (a view of the trajectories, not a copy)."""
    for s in range(0, agents.size, chunk_size):  # loop over blocks of agents
        sl = slice(s, s + chunk_size)
        idx = agents[sl]
        if idx[-1] - idx[0] == idx.size - 1 and np.all(np.diff(idx) == 1):
            idx = slice(int(idx[0]), int(idx[-1]) + 1)
        yield sl, idx


def _others_mean(Xs: np.ndarray, xbar: np.ndarray, N: int):
    """k ↦ (C, n) mean of the others z_{i,k} = (N x̄_k − x_{i,k}) / (N − 1) for the agents of Xs
    (K+1, C, n); 0 for N = 1 (no others)."""
    if N == 1:
        return lambda k: np.zeros_like(Xs[k])

    def z_of(k):
        z = Xs[k] * (-1.0 / (N - 1))
        z += (N / (N - 1)) * xbar[k]
        return z
    return z_of


def _finish(V, reg, jT):
    target = np.argmin(V, axis=1)
    idx = np.arange(V.shape[0])
    best = V[idx, target]
    eps = reg + np.maximum(V[idx, jT] - best, 0.0)
    return eps, best, target


def _sweep_types(game, groups, X: np.ndarray, U: np.ndarray, a: np.ndarray, z_for, keep: bool):
    """Nonuniform game: the backward sweeps of a block of C agents of types ``a`` (C,).

    One :func:`_sweep` per type θ and distinct terminal weight M of θ (``groups`` from
    :func:`deviation_gains`), over the agents of type θ (index masks; no loop over agents). The
    target parts and the agent part c_i of a group use that group's recursion (its closed loop
    Acl' depends on M); the completed square of agent i is taken in the group of its j_T =
    argmin_j M_θj |x_{i,K} − p_j|² (the target the given trajectory pays), so
    ε_i = regret + V^{j_T} − min_j V^j stays a sum of non-negative terms.

    Args:
        z_for: (rows X[:, sel], sel) ↦ (k ↦ z_{sel,k}, (|sel|, n) or (n,)).
        keep: also compute the best-response trajectories (per type and group of the best target).

    Returns:
        V (C, l), regret (C,), j_T (C,), and best-response states (K+1, C, n) and controls
        (K, C, m) (None unless ``keep``).
    """
    K, C, l, n, m = game.steps, X.shape[1], game.l, game.n, game.m
    V = np.empty((C, l))
    reg = np.empty(C)
    jT = np.empty(C, dtype=np.int64)
    Xb = np.empty((K + 1, C, n)) if keep else None
    Ub = np.empty((K, C, m)) if keep else None
    for th in np.unique(a):  # loop over types
        th = int(th)
        sel = np.flatnonzero(a == th)
        Xs, Us = (X, U) if sel.size == C else (X[:, sel], U[:, sel])
        jts = np.argmin(game.M[th] * game.terminal_distance2(Xs[K]), axis=1)
        z_of = z_for(Xs, sel)
        Vs = np.empty((sel.size, l))
        regs = np.empty(sel.size)
        hists = []
        for dg in groups[th]:  # loop over the type's distinct M
            pos = np.full(l, -1)
            pos[dg.targets] = np.arange(dg.targets.size)
            loc = pos[jts]
            inside = loc >= 0
            Vg, rg, _, hist = _sweep(game, dg, Xs, Us, z_of, keep, jT=np.where(inside, loc, 0))
            Vs[:, dg.targets] = Vg
            regs[inside] = rg[inside]
            hists.append((pos, hist))
        V[sel], reg[sel], jT[sel] = Vs, regs, jts
        if keep:
            Ad, Bd = game.Ad[th], game.Bd[th]

            def step(Xk, Uk, Ad=Ad, Bd=Bd):
                return Xk @ Ad.T + Uk @ Bd.T

            best = np.argmin(Vs, axis=1)
            for dg, (pos, hist) in zip(groups[th], hists, strict=True):
                loc = pos[best]
                inside = loc >= 0
                if not inside.any():
                    continue
                rows = sel[inside]
                Xb[:, rows], Ub[:, rows] = _forward(game, dg, Xs[0, inside], loc[inside], hist[:, inside], step)
    return V, reg, jT, Xb, Ub


def _closed_loop_affine(game, eq):
    """Φ (K+1, n, n), g (K+1, l, n) of a uniform equilibrium: x_k = Φ_k x_0 + g^j_k (views of
    ``eq.closed_loop_affine``, eq. (8) eq:ctr)."""
    Phi, off = eq.closed_loop_affine
    return Phi[0, 0], np.swapaxes(off[0], 0, 1)
