"""Riccati gains of a unilateral deviator in an N-agent game (:mod:`equilibrium.oracle`)."""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from ..nonuniform import NonuniformGame
from ..riccati import RiccatiGains, riccati_gains
from ._checks import _check_n_agents
from .precision import warn_if_growth


# ---------------------------------------------------------------------------- gains
@dataclass(frozen=True, eq=False)
class DeviationGains:
    """The Riccati solution of a unilateral deviator in an N-agent game (:mod:`equilibrium.oracle`).

    Attributes (K steps, l targets):
        n_agents: N.
        q_effective: q' = q (1 − 1/N)².
        gains: :class:`RiccatiGains` of the recursion with weight Q' = q' dt.
        S_chol: (K, m, m) lower Cholesky factors L'_k of S'_k = r dt I + Bdᵀ Γ'_{k+1} Bd.
        b: (K+1, l, n) target parts b^j_k of β'^j_k.
        d: (K+1, l) target parts d^j_k of δ'^j_k.
        bS: (K, l, m) b^j_{k+1} S'_k⁻¹ Bd (the target part of the feedforward).
        targets: nonuniform game only: (l_g,) indices of the targets this recursion serves (those
            with M_θj = M; the rows of ``b``, ``d``, ``bS``); None: all targets, in order.
        agent_type: nonuniform game only: the type θ.  M: nonuniform game only: Γ'_K = M I.
    """

    n_agents: int
    q_effective: float
    gains: RiccatiGains
    S_chol: np.ndarray
    b: np.ndarray
    d: np.ndarray
    bS: np.ndarray
    targets: np.ndarray | None = None
    agent_type: int | None = None
    M: float | None = None


_GAINS_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def deviation_gains(game, n_agents: int):
    """Riccati gains of agent i's best-response problem when N = ``n_agents`` (cached per game).

    Uniform :class:`~equilibrium.game.Game`: one :class:`DeviationGains` (one recursion, eq. (6a) eq:abd-1
    with q → q(1 − 1/N)², serves every agent and every target).

    :class:`~equilibrium.nonuniform.NonuniformGame` (section 5): a tuple over types θ of tuples over
    the type's distinct terminal weights M (first-appearance order): ``out[θ][g]`` is the
    :class:`DeviationGains` of the recursion with (Ad_θ, Bd_θ), weight q(1 − 1/N)² and Γ_K = M I,
    whose ``targets`` are the indices j with M_θj = M (``b``, ``d``, ``bS`` have one row per such
    target, in that order), ``agent_type`` = θ and ``M`` = M.
    """
    N = _check_n_agents(n_agents)
    per_game = _GAINS_CACHE.setdefault(game, {})
    if not per_game:  # once per game: the a-priori precision check (oracle.precision)
        warn_if_growth(game, stacklevel=4)
    if N in per_game:
        return per_game[N]
    q_eff = game.q * (1.0 - 1.0 / N) ** 2
    if isinstance(game, NonuniformGame):
        out = []
        for th in range(game.n_types):
            Mv = game.M[th]
            groups = []
            for v in dict.fromkeys(Mv.tolist()):  # distinct values, first-appearance order (as the solver)
                tg = np.flatnonzero(Mv == v)
                tg.setflags(write=False)
                groups.append(_make_gains(game.Ad[th], game.Bd[th], q_eff, game.dt, game.r, float(v),
                                          game.targets[tg], game.steps, N, target_index=tg, agent_type=th))
            out.append(tuple(groups))
        out = tuple(out)
    else:
        out = _make_gains(game.Ad, game.Bd, q_eff, game.dt, game.r, game.M, game.targets, game.steps, N)
    per_game[N] = out
    return out


def _make_gains(Ad, Bd, q_eff, dt, r, M, targets, K, N, target_index=None, agent_type=None) -> DeviationGains:
    """One deviator recursion (weight q_eff dt, Γ_K = M I) and the target parts of ``targets``."""
    l, n = targets.shape
    m = Bd.shape[1]
    Rd = r * dt
    g = riccati_gains(Ad, Bd, q_eff * dt, Rd, M, K)
    S = Rd * np.eye(m)[None] + np.einsum("ia,kij,jb->kab", Bd, g.Gamma[1:], Bd)
    S_chol = np.linalg.cholesky(0.5 * (S + np.swapaxes(S, 1, 2)))
    b = np.empty((K + 1, l, n))
    d = np.empty((K + 1, l))
    b[K] = -M * targets
    d[K] = 0.5 * M * np.einsum("ji,ji->j", targets, targets)
    for k in range(K - 1, -1, -1):
        d[k] = d[k + 1] - 0.5 * np.einsum("ji,ik,jk->j", b[k + 1], g.W[k], b[k + 1])
        b[k] = b[k + 1] @ g.Acl[k]
    bS = np.einsum("kji,kmi->kjm", b[1:], g.SinvBT)
    for a in (S_chol, b, d, bS):
        a.setflags(write=False)
    extra = {} if target_index is None else dict(targets=target_index, agent_type=agent_type, M=float(M))
    return DeviationGains(n_agents=N, q_effective=q_eff, gains=g, S_chol=S_chol, b=b, d=d, bS=bS, **extra)
