"""Nonuniform populations with a priori preferences (paper section 5), in discrete time.

Agent i has a type θ_i = (A_θ, B_θ, M_θ1 … M_θl) from a finite set of types (eq:nonuniformdyna,
eq. (30) eq:sysininitial). In the discrete game of docs/conventions.md §1 (dt = T/K, zero-order hold
(Ad_θ, Bd_θ), Qd = q dt, Rd = r dt) agent i pays

    J_i = Σ_k dt (q/2 |x_{i,k} − x̄_k|² + r/2 |u_{i,k}|²) + min_j M_{θ_i j}/2 |x_{i,K} − p_j|².

Tracking a path x̂ (Lemma 1 (``lemma: tracking``) per type and target, eq. (32a) eq:abd-1init – eq. (32c) eq:abd-3init):
the terminal weight of target j is M_θj, so the Riccati recursion (``riccati`` module) is solved
once per type and *distinct* value of M_θj, giving Γ_{j,k}^θ (target-dependent when the M_θj
differ), gains K_{j,k}^θ and closed loops Acl_{j,k}^θ; β_j^θ, δ_j^θ and the feedforwards
f_{j,k}^θ = S_k⁻¹Bdᵀβ_{j,k+1}^θ follow from :func:`equilibrium.riccati.track`. The cost-to-go of
target j from x at step 0 is V_j^θ(x) = ½xᵀΓ_{j,0}^θx + β_{j,0}^θᵀx + δ_{j,0}^θ; the basin
D_j^θ(x̂) = {x : V_j^θ(x) ≤ V_k^θ(x) ∀k} (ties to the lowest index) is bounded by the quadrics
xᵀΓ_jkx + xᵀβ_jk + δ_jk = 0 of eq. (33) eq:daeinit, eq. (34) eq:betainit (with a factor ½ on the quadratic part in
this convention), and the control is u_k = −K_{j,k}^θ x_k − f_{j,k}^θ (eq. (31) eq:ctrinit).

Everything is affine in the tracked path (closed forms used by the solver, checked against
:func:`~equilibrium.riccati.track` in the tests). With Φcl_j(σ→t) = Acl_{j,t−1}⋯Acl_{j,σ},
Φ_j(t) = Φcl_j(0→t) and W_σ = Bd S_σ⁻¹ Bdᵀ, the optimal state from x0 in basin j is

    x_t = Φ_j(t) x0 + o_j(t; x̂),   o_j(t; x̂) = M_j T_j(t) p_j + Σ_{τ<K} O_j(t, τ) x̂_τ,
    T_j(t) = Σ_{σ<t} Φcl_j(σ+1→t) W_σ Φcl_j(σ+1→K)ᵀ,   O_j(t, τ) = Qd Σ_{σ<min(t,τ)} Φcl_j(σ+1→t) W_σ Φcl_j(σ+1→τ)ᵀ,

(the discrete counterparts of the Ψ_j^θ integrals of the state formula before eq:meaninit), and

    β_{j,0}(x̂) = −M_j Φ_j(K)ᵀ p_j − Qd Σ_{τ<K} Φ_j(τ)ᵀ x̂_τ,
    δ_{j,0}(x̂) = ½M_j|p_j|² − ½M_j² p_jᵀT_j(K)p_j + Qd Σ_{τ<K}(½|x̂_τ|² − x̂_τ·M_jT_j(τ)p_j) − ½ Qd Σ x̂_tᵀO_j(t,τ)x̂_τ

(from ∂δ_{j,0}/∂x̂_τ = Qd(x̂_τ − o_j(τ; x̂)), the envelope theorem).

The population mean of the best responses to x̂ is the operator G_p of eq:meaninit,

    G_p(x̂)_t = Σ_θ w_θ Σ_j [Φ_j^θ(t) E_θ[x0 1_{D_j^θ(x̂)}] + P_θ(D_j^θ(x̂)) o_j^θ(t; x̂)],

where types are independent of the initial states (Gaussian or Gaussian-mixture populations with
type weights w_θ), or an Empirical population with each agent's type given (w_θ = N_θ/N). Its
fixed points (:mod:`equilibrium.nonuniform_solver`; all of them, certified, for Empirical
populations: :mod:`equilibrium.nonuniform_exhaustive`) are the equilibria.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ._blas import single_threaded_blas
from ._validation import _to_float, as_float_array, as_matrix, as_scalar, as_vector, check_targets
from .game import warn_if_uncontrollable, zoh
from .nonuniform_result import BasinStatistics, NonuniformEquilibrium, NonuniformTracking, PathCoefficients
from .populations import Empirical, Gaussian, GaussianMixture
from .protocol import GameProtocol, TypeArrays
from .riccati import RiccatiGains, riccati_gains, track

__all__ = ["AgentType", "AssumptionBounds", "BasinStatistics", "NonuniformEquilibrium", "NonuniformGame",
           "NonuniformTracking"]


# ---------------------------------------------------------------------------------------------
# types
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class AgentType:
    """One agent type θ = (A, B, M_1 … M_l) of section 5 and its population weight.

    Args:
        A: (n, n) drift (a scalar is a 1×1 system).
        B: (n, m) input matrix (a 1-D array of length n is one column).
        M: (l,) terminal weights M_θj > 0, one per target, or one number for all targets. A
            small M_θj relative to the others is an a priori affinity for target j.
        weight: relative frequency of the type (≥ 0; the game normalizes the weights to sum 1).
            Ignored for an Empirical population whose agents' types are given.
        name: optional label used in reports.
    """

    A: np.ndarray
    B: np.ndarray
    M: np.ndarray
    weight: float = 1.0
    name: str = ""

    def __post_init__(self):
        A = as_matrix(self.A, "A")
        if A.shape[0] != A.shape[1]:
            raise ValueError(f"A must be square (n, n), got shape {A.shape}")
        n = A.shape[0]
        B = _to_float(self.B, "B")
        if B.ndim == 1 and B.shape[0] == n:
            B = B[:, None]
        B = as_matrix(B, "B", (n, None))
        if B.shape[1] < 1:
            raise ValueError(f"B must have at least one column, got shape {B.shape}")
        M = as_vector(self.M, "M")
        if M.size < 1 or np.any(M <= 0):
            raise ValueError(f"M must hold terminal weights > 0, got {M}")
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "M", M)
        object.__setattr__(self, "weight", as_scalar(self.weight, "weight", low=0.0))
        if not isinstance(self.name, str):
            raise TypeError(f"name must be a str, got {type(self.name).__name__}")


@dataclass(frozen=True, eq=False)
class _Group:
    """The Riccati solution of one type for one distinct terminal weight M, and its affine maps.

    Attributes:
        M: the terminal weight. targets: indices of the targets with this weight.
        gains: :class:`RiccatiGains` (Γ_K = M I).
        Phi: (K+1, n, n) Φ(t) = Φcl(0→t).
        Omap: ((K+1) n, K n) the matrix of x̂_{0..K−1} ↦ (o(t; x̂) − o(t; 0))_t.
        Tmap: (K+1, n, n) T(t).
        Bx: (n, K n) the matrix of x̂_{0..K−1} ↦ β_0(x̂) − β_0(0).
    """

    M: float
    targets: np.ndarray
    gains: RiccatiGains
    Phi: np.ndarray
    Omap: np.ndarray
    Tmap: np.ndarray
    Bx: np.ndarray


def _group(Ad, Bd, Qd, Rd, M, steps, targets) -> _Group:
    n = Ad.shape[0]
    K = steps
    gains = riccati_gains(Ad, Bd, Qd, Rd, M, steps)
    Phi = np.empty((K + 1, n, n))
    Phi[0] = np.eye(n)
    F = np.zeros((K + 1, n, K, n))   # F[t, :, σ, :] = Φcl(σ+1→t) for σ < t
    for t in range(K):
        Phi[t + 1] = gains.Acl[t] @ Phi[t]
        F[t + 1] = np.einsum("ab,bsc->asc", gains.Acl[t], F[t])
        F[t + 1, :, t, :] = np.eye(n)
    FW = np.einsum("tasb,sbc->tasc", F, gains.W).reshape((K + 1) * n, K * n)
    Fm = F.reshape((K + 1) * n, K * n)
    Omap = Qd * FW @ Fm[: K * n].T
    Tmap = (FW @ Fm[K * n:].T).reshape(K + 1, n, n)
    Bx = -Qd * np.transpose(Phi[:K], (2, 0, 1)).reshape(n, K * n)
    for a in (Phi, Omap, Tmap, Bx):
        a.setflags(write=False)
    return _Group(M=float(M), targets=np.asarray(targets), gains=gains, Phi=Phi, Omap=Omap, Tmap=Tmap, Bx=Bx)


@dataclass(frozen=True, eq=False)
class _TypeData:
    """Per-type precomputation: the groups and the per-target constants of the affine maps."""

    groups: tuple
    group_of: np.ndarray      # (l,) index of each target's group
    Gamma0: np.ndarray        # (l, n, n) Γ_{j,0}
    Phi: np.ndarray           # (l, K+1, n, n)
    o0: np.ndarray            # (l, K+1, n) o_j(t; 0) = M_j T_j(t) p_j
    beta00: np.ndarray        # (l, n) β_{j,0}(0)
    delta00: np.ndarray       # (l,) δ_{j,0}(0)

    @property
    def halfspace(self) -> bool:
        """One distinct M: Γ_j shared by all targets, basins are intersections of half-spaces."""
        return len(self.groups) == 1


@dataclass(frozen=True, eq=False)
class AssumptionBounds:
    """The constants of Assumption ``assumption: bounds`` (eq. ``bounds``), discrete analogues.

    With Φ_j^θ(t) = Φcl_j(0→t) (the state transition of the closed loop, Φ_j^θ(0, t)ᵀ of the
    paper), o_j^θ(t; 0) the target-driven part of the optimal state and
    Ψd_j(σ, t, τ) = Φcl_j(σ+1→t) W_σ Φcl_j(σ+1→τ)ᵀ (≈ Ψ_j^θ(σ,t,σ,τ) dt / r):

        k1 = E|x0| · Σ_j max_{θ,t} ‖Φ_j^θ(t)‖₂,
        k2 = Σ_j max_{θ,t} |o_j^θ(t; 0)|,
        k3 = Σ_j max_{θ, σ<t, σ<τ<K} ‖Qd Ψd_j(σ,t,τ)‖₂ / dt²    (→ q/r max ‖Ψ_j^θ‖ as dt → 0),

    and the assumption is sqrt(max(k1 + k2, k3)) T < π/2. The maximum in k3 is taken over the
    integration domain σ ≤ min(t, τ) of the state formula (the paper writes the whole cube
    [0, T]³, which can only be larger). For Gaussian populations E|x0| is replaced by its upper
    bound (E|x0|²)^{1/2} = (|μ|² + tr Σ)^{1/2} (``mean_norm_is_bound``), which keeps a "holds"
    verdict valid. For K > ``exact_k3_steps`` the k3 maximum uses the upper bound
    ‖A W Cᵀ‖ ≤ ‖A V‖‖C V‖ with W = V Vᵀ (``k3_is_bound``; exact when m = 1).

    Attributes:
        k1, k2, k3: the constants.
        lhs: sqrt(max(k1 + k2, k3)) T.
        holds: lhs < π/2.
        mean_norm: E|x0| (or its bound).
        mean_norm_is_bound, k3_is_bound: see above.
        measure_support: Assumption ``assumption: measure support`` (P0 charges no quadric
            surface): True for a Gaussian with non-singular covariance or a mixture of them,
            False for an Empirical population (the theorem's existence argument does not apply).
    """

    k1: float
    k2: float
    k3: float
    lhs: float
    holds: bool
    mean_norm: float
    mean_norm_is_bound: bool
    k3_is_bound: bool
    measure_support: bool

    def __str__(self) -> str:
        verdict = "holds" if self.holds else "does not hold"
        return (f"k1 = {self.k1:.6g}, k2 = {self.k2:.6g}, k3 = {self.k3:.6g}: sqrt(max(k1+k2, k3)) T = "
                f"{self.lhs:.6g} vs pi/2 = {np.pi / 2:.6g}: Assumption 'bounds' {verdict}")


# ---------------------------------------------------------------------------------------------
# the game
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class NonuniformGame(GameProtocol):
    """The discrete-time collective-choice game with agent types (section 5; :mod:`equilibrium.protocol`).

    Args:
        types: sequence of :class:`AgentType` (all with the same n and m).
        targets: (l, n) destinations p_1 … p_l.
        q: social weight ≥ 0.  r: control weight > 0.  T: horizon > 0.
        steps: number of control steps K ≥ 1 (dt = T/K).
        check_controllable: warn (:class:`~equilibrium.game.UncontrollableWarning`, naming the
            type) when a type's (A, B) is not controllable.

    Attributes (besides the arguments): ``n``, ``m``, ``l``, ``n_types``, ``dt``, ``times``,
    ``weights`` (normalized, (types,)), ``M`` (types, l), ``A``/``B``/``Ad``/``Bd`` stacked over
    types ((types, n, n), (types, n, m)). ``game.Ad``, ``game.Bd``, ``game.M`` are exactly the
    arrays of ``envs.collective_choice.TypeTable``.
    """

    types: tuple
    targets: np.ndarray
    q: float = 1.0
    r: float = 1.0
    T: float = 1.0
    steps: int = 100
    check_controllable: bool = True

    def __post_init__(self):
        types = self.types
        if isinstance(types, AgentType):
            types = (types,)
        try:
            types = tuple(types)
        except TypeError:
            raise TypeError(f"types must be a sequence of AgentType, got {type(self.types).__name__}") from None
        if not types:
            raise ValueError("types must hold at least one AgentType, got an empty sequence")
        for i, t in enumerate(types):
            if not isinstance(t, AgentType):
                raise TypeError(f"types[{i}] must be an AgentType, got {type(t).__name__}")
        n, m = types[0].B.shape
        for i, t in enumerate(types[1:], start=1):
            if t.A.shape != (n, n):
                raise ValueError(f"types[{i}].A must have shape ({n}, {n}) like types[0].A (all types share the "
                                 f"state dimension), got {t.A.shape}")
            if t.B.shape != (n, m):
                raise ValueError(f"types[{i}].B must have shape ({n}, {m}) like types[0].B (all types share n "
                                 f"and the control dimension m), got {t.B.shape}")
        targets = check_targets(self.targets, n)
        l = targets.shape[0]
        Ms = []
        for i, t in enumerate(types):
            if t.M.size not in (1, l):
                raise ValueError(f"types[{i}].M must have {l} entries (one per target) or 1, got {t.M.size}")
            Ms.append(np.broadcast_to(t.M, (l,)))
        w = np.array([t.weight for t in types])
        if w.sum() <= 0:
            raise ValueError(f"the types' weights must not all be 0, got {w}")
        set_ = object.__setattr__
        set_(self, "types", types)
        set_(self, "targets", targets)
        set_(self, "q", as_scalar(self.q, "q", low=0.0))
        set_(self, "r", as_scalar(self.r, "r", low=0.0, low_open=True))
        set_(self, "T", as_scalar(self.T, "T", low=0.0, low_open=True))
        set_(self, "steps", as_scalar(self.steps, "steps", low=1, integer=True))
        M = np.array(Ms, dtype=float)
        w = w / w.sum()
        A = np.stack([t.A for t in types])
        B = np.stack([t.B for t in types])
        for a in (M, w, A, B):
            a.setflags(write=False)
        set_(self, "M", M)
        set_(self, "weights", w)
        set_(self, "A", A)
        set_(self, "B", B)
        if self.check_controllable:
            for i, t in enumerate(types):  # loop over types
                warn_if_uncontrollable(t.A, t.B, f"types[{i}]: (A, B)")

    @property
    def n_types(self) -> int:
        """Number of agent types."""
        return len(self.types)

    @cached_property
    def _zoh(self):
        pairs = [zoh(t.A, t.B, self.dt) for t in self.types]
        Ad = np.stack([p[0] for p in pairs])
        Bd = np.stack([p[1] for p in pairs])
        Ad.setflags(write=False)
        Bd.setflags(write=False)
        return Ad, Bd

    @property
    def gains(self):
        raise AttributeError("a NonuniformGame has per-type, per-target Riccati gains, not one RiccatiGains: use "
                             "game.type_gains(type, target), eq.tracking.gain (types, K, l, m, n) or "
                             "eq.control(k, X, choice, agent_types)")

    # ------------------------------------------------------------------ Riccati data
    @cached_property
    def _data(self) -> tuple:
        with single_threaded_blas():
            return self._make_data()

    def _make_data(self) -> tuple:
        Qd, Rd = self.q * self.dt, self.r * self.dt
        out = []
        P = self.targets
        for th in range(self.n_types):
            Mv = self.M[th]
            vals = list(dict.fromkeys(Mv.tolist()))  # distinct values, first-appearance order
            groups = tuple(_group(self.Ad[th], self.Bd[th], Qd, Rd, v, self.steps,
                                  np.flatnonzero(Mv == v)) for v in vals)
            group_of = np.array([vals.index(v) for v in Mv.tolist()])
            G = [groups[g] for g in group_of]
            Gamma0 = np.stack([g.gains.Gamma[0] for g in G])
            Phi = np.stack([g.Phi for g in G])
            o0 = np.stack([Mv[j] * G[j].Tmap @ P[j] for j in range(self.l)])
            beta00 = np.stack([-Mv[j] * G[j].Phi[-1].T @ P[j] for j in range(self.l)])
            delta00 = np.array([0.5 * Mv[j] * P[j] @ P[j] - 0.5 * Mv[j] ** 2 * P[j] @ G[j].Tmap[-1] @ P[j]
                                for j in range(self.l)])
            for a in (group_of, Gamma0, Phi, o0, beta00, delta00):
                a.setflags(write=False)
            out.append(_TypeData(groups, group_of, Gamma0, Phi, o0, beta00, delta00))
        return tuple(out)

    @cached_property
    def closed_loop_transitions(self) -> np.ndarray:
        """(types, l, K+1, n, n) Φ_j^θ(t) = Φcl_j(0→t): an agent of type θ in basin j tracking x̂ follows
        x_t = Φ_j^θ(t) x0 + o_j^θ(t; x̂), with the offsets from :meth:`coefficients` (``offsets``)."""
        out = np.stack([d.Phi for d in self._data])
        out.setflags(write=False)
        return out

    def type_gains(self, theta: int, target: int) -> RiccatiGains:
        """The Riccati solution Γ_{j,k}^θ, K_{j,k}^θ (eq. (32a) eq:abd-1init, Γ_K = M_θj I) of one type and target."""
        theta, target = self.check_type_index(theta), self._check_target_index(target)
        d = self._data[theta]
        return d.groups[d.group_of[target]].gains

    def halfspace_type(self, theta: int) -> bool:
        """True when type θ has one terminal weight for all targets (basins are polytopes)."""
        return self._data[self.check_type_index(theta)].halfspace

    def type_game(self, theta: int, M: float | None = None, **overrides):
        """The uniform :class:`~equilibrium.game.Game` of type θ (scalar M: the type's M if all equal,
        else ``M`` must be given)."""
        from .game import Game

        theta = self.check_type_index(theta)
        Mv = self.M[theta]
        if M is None:
            if np.any(Mv != Mv[0]):
                raise ValueError(f"types[{theta}] has target-dependent M = {Mv}; pass a scalar M for its uniform game")
            M = float(Mv[0])
        kw = dict(A=self.types[theta].A, B=self.types[theta].B, targets=self.targets, q=self.q, r=self.r, M=M,
                  T=self.T, steps=self.steps, check_controllable=False)
        kw.update(overrides)
        return Game(**kw)

    def continuous(self, theta: int, target: int, **options):
        """Continuous-time formulas of type θ and target j (eq. (32a) eq:abd-1init – eq. (32c) eq:abd-3init): an
        :class:`equilibrium.continuous.ContinuousGame` with the single target p_j and M = M_θj, whose
        ``gamma``, ``Phi``, ``Psi`` and ``tracking(path)`` give Γ_j^θ, Φ_j^θ, Ψ_j^θ, β_j^θ, δ_j^θ."""
        from .continuous import ContinuousGame

        theta, target = self.check_type_index(theta), self._check_target_index(target)
        t = self.types[theta]
        return ContinuousGame(A=t.A, B=t.B, targets=self.targets[[target]], q=self.q, r=self.r,
                              M=float(self.M[theta, target]), T=self.T, **options)

    # ------------------------------------------------------------------ tracking a path
    def _check_path(self, path) -> np.ndarray:
        path = as_float_array(path, "path", ndim=2)
        if path.shape != (self.steps + 1, self.n):
            raise ValueError(f"path must have shape ({self.steps + 1}, {self.n}), got {path.shape}")
        return path

    def coefficients(self, path) -> PathCoefficients:
        """β_{j,0}^θ(x̂), δ_{j,0}^θ(x̂) and the offsets o_j^θ(t; x̂) for a path (K+1, n) (closed forms of
        the module docstring)."""
        path = self._check_path(path)
        return self._coefficients(path.ravel())[0]

    def _coefficients(self, x: np.ndarray):
        K, n, Qd = self.steps, self.n, self.q * self.dt
        xa = x[: K * n]
        beta = np.empty((self.n_types, self.l, n))
        delta = np.empty((self.n_types, self.l))
        offs = np.empty((self.n_types, self.l, K + 1, n))
        Ox_all = []
        sq = 0.5 * Qd * (xa @ xa)
        for th, d in enumerate(self._data):
            Ox = [g.Omap @ xa for g in d.groups]
            Bxx = [g.Bx @ xa for g in d.groups]
            quad = [0.5 * Qd * (xa @ o[: K * n]) for o in Ox]
            for j in range(self.l):
                g = d.group_of[j]
                beta[th, j] = d.beta00[j] + Bxx[g]
                delta[th, j] = d.delta00[j] + sq - Qd * (xa @ d.o0[j, :K].ravel()) - quad[g]
                offs[th, j] = d.o0[j] + Ox[g].reshape(K + 1, n)
            Ox_all.append(Ox)
        return PathCoefficients(beta=beta, delta=delta, offsets=offs), Ox_all

    def track(self, path) -> NonuniformTracking:
        """Backward recursions of every type and target for ``path`` (K+1, n), via
        :func:`equilibrium.riccati.track` once per type and distinct M."""
        path = self._check_path(path)
        K, l, n, m, Tn = self.steps, self.l, self.n, self.m, self.n_types
        Qd = self.q * self.dt
        Gamma = np.empty((Tn, K + 1, l, n, n))
        gain = np.empty((Tn, K, l, m, n))
        beta = np.empty((Tn, K + 1, l, n))
        delta = np.empty((Tn, K + 1, l))
        ff = np.empty((Tn, K, l, m))
        for th, d in enumerate(self._data):
            for g in d.groups:
                tr = track(g.gains, path, self.targets[g.targets], Qd, g.M)
                idx = g.targets
                beta[th][:, idx] = tr.beta
                delta[th][:, idx] = tr.delta
                ff[th][:, idx] = tr.feedforward
                Gamma[th][:, idx] = g.gains.Gamma[:, None]
                gain[th][:, idx] = g.gains.K[:, None]
        for a in (Gamma, gain, beta, delta, ff):
            a.setflags(write=False)
        return NonuniformTracking(path=path, Gamma=Gamma, gain=gain, beta=beta, delta=delta, feedforward=ff)

    def typed_track(self, path) -> NonuniformTracking:
        """:meth:`track` (already with the type axis first; :mod:`equilibrium.protocol`)."""
        return self.track(path)

    # ------------------------------------------------------------------ agents
    def _check_target_index(self, j) -> int:
        if isinstance(j, bool) or not isinstance(j, int | np.integer) or not 0 <= j < self.l:
            raise ValueError(f"target index must be an integer in 0..{self.l - 1}, got {j!r}")
        return int(j)

    @cached_property
    def type_arrays(self) -> TypeArrays:
        """(Ad, Bd, M) stacked over types (:mod:`equilibrium.protocol`)."""
        return TypeArrays(self.Ad, self.Bd, self.M)

    def _terminal_weights(self, agent_types: np.ndarray) -> np.ndarray:
        return self.M[agent_types]

    def step(self, X, U, *, agent_types=None) -> np.ndarray:
        """x_{k+1} = Ad_θ x + Bd_θ u for the whole population: X (N, n), U (N, m) → (N, n)."""
        X, U = self._check_step(X, U)
        return self._step(X, U, self.check_agent_types(agent_types, X.shape[0]))

    def _step(self, X: np.ndarray, U: np.ndarray, agent_types: np.ndarray) -> np.ndarray:
        """:meth:`step` of checked arguments and (N,) checked types (internal loops over k)."""
        a = agent_types
        return np.einsum("nij,nj->ni", self.Ad[a], X) + np.einsum("nij,nj->ni", self.Bd[a], U)

    def cost_to_go(self, X0, path, *, agent_types=None) -> np.ndarray:
        """(N, l) V_j^{θ_i}(x_i) = ½xᵀΓ_{j,0}x + β_{j,0}ᵀx + δ_{j,0} when tracking ``path``."""
        X0 = self._check_states(X0)
        a = self.check_agent_types(agent_types, X0.shape[0])
        return self._values(X0, a, self.coefficients(path))

    def _values(self, X0, a, coef: PathCoefficients) -> np.ndarray:
        V = np.empty((X0.shape[0], self.l))
        for th, d in enumerate(self._data):
            sel = np.flatnonzero(a == th)
            if sel.size == 0:
                continue
            Xs = X0[sel]
            quad = 0.5 * np.einsum("ni,jik,nk->nj", Xs, d.Gamma0, Xs)
            V[sel] = quad + Xs @ coef.beta[th].T + coef.delta[th]
        return V

    # ------------------------------------------------------------------ the operator G_p
    def basin_statistics(self, path, population, *, agent_types=None, second: bool = False,
                         **options) -> BasinStatistics:
        """P_θ(D_j^θ(x̂)), E_θ[x0 1_D] (and E_θ[x0x0ᵀ1_D] if ``second``) for every type and target.

        Gaussian / GaussianMixture populations (types independent of the initial state): exact
        polytope formulas for half-space types, :func:`equilibrium.nonuniform_quadric.argmin_cells`
        otherwise. Empirical with ``agent_types``: exact counting over each type's agents.
        ``options``: quadric method options (tol, qmc_log2, reps, seed).
        """
        from .nonuniform_solver import make_statistics

        path = self._check_path(path)
        st = make_statistics(self, population, agent_types=agent_types, **options)
        return st.statistics(self.coefficients(path), second=second)

    def path_map(self, path, population, *, agent_types=None, **options) -> np.ndarray:
        """G_p(x̂) (eq:meaninit): (K+1, n) population mean of the optimal trajectories tracking x̂."""
        from .nonuniform_solver import make_statistics

        path = self._check_path(path)
        st = make_statistics(self, population, agent_types=agent_types, **options)
        return st.G(path.ravel())[0].reshape(self.steps + 1, self.n)

    def fixed_points(self, population, *, agent_types=None, **options):
        """The fixed points of G_p found, as :class:`NonuniformEquilibrium` sorted by social cost:
        every one when the result's ``complete`` is True (the exhaustive Empirical searches), those
        reached by the starts otherwise (Gaussian / mixture populations, or beyond ``max_lattice``;
        see the result's ``coverage``).

        See :func:`equilibrium.nonuniform_solver.nonuniform_fixed_points` for methods and options.
        """
        from .nonuniform_solver import nonuniform_fixed_points

        return nonuniform_fixed_points(self, population, agent_types=agent_types, **options)

    # ------------------------------------------------------------------ Assumption bounds
    def assumption_bounds(self, population, *, agent_types=None, exact_k3_steps: int = 200) -> AssumptionBounds:
        """k1, k2, k3 of eq. ``bounds`` and Assumption ``assumption: bounds`` (see :class:`AssumptionBounds`)."""
        K, n, Qd, dt = self.steps, self.n, self.q * self.dt, self.dt
        if isinstance(population, Empirical):
            mean_norm = float(np.mean(np.linalg.norm(population.X0, axis=1)))
            is_bound, support = False, False
        elif isinstance(population, Gaussian | GaussianMixture):
            mean_norm = float(np.sqrt(population.mean @ population.mean + np.trace(population.cov)))
            is_bound = True
            covs = [population.cov] if isinstance(population, Gaussian) else list(population.covs)
            support = all(np.linalg.matrix_rank(c) == n for c in covs)
        else:
            raise TypeError("population must be Empirical, Gaussian or GaussianMixture, got "
                            f"{type(population).__name__}")
        s1 = s2 = s3 = 0.0
        k3_bound = K > exact_k3_steps
        for j in range(self.l):
            m1 = m2 = m3 = 0.0
            for d in self._data:
                g = d.groups[d.group_of[j]]
                m1 = max(m1, float(np.max(np.linalg.norm(g.Phi, ord=2, axis=(1, 2)))))
                m2 = max(m2, float(np.max(np.linalg.norm(d.o0[j], axis=1))))
                m3 = max(m3, _k3_max(g, K, n, exact=not k3_bound))
            s1, s2, s3 = s1 + m1, s2 + m2, s3 + m3
        k1 = mean_norm * s1
        k2 = s2
        k3 = Qd * s3 / dt ** 2
        lhs = float(np.sqrt(max(k1 + k2, k3)) * self.T)
        return AssumptionBounds(k1=k1, k2=k2, k3=k3, lhs=lhs, holds=lhs < np.pi / 2, mean_norm=mean_norm,
                                mean_norm_is_bound=is_bound, k3_is_bound=k3_bound, measure_support=support)


def _k3_max(g: _Group, K: int, n: int, exact: bool) -> float:
    """max_{σ<t, σ<τ<K} ‖Φcl(σ+1→t) W_σ Φcl(σ+1→τ)ᵀ‖₂ (or the ‖AV‖‖CV‖ bound)."""
    # rebuild Φcl(σ+1→t) column by column from Phi-free recursion: F_σ[t] for t > σ
    best = 0.0
    Acl, W = g.gains.Acl, g.gains.W
    for s in range(K):
        F = np.empty((K - s, n, n))   # F[t − s − 1] = Φcl(s+1→t), t = s+1 … K
        F[0] = np.eye(n)
        for t in range(1, K - s):
            F[t] = Acl[s + t] @ F[t - 1]
        C = F[: K - 1 - s]            # τ = s+1 … K−1
        if C.shape[0] == 0:
            continue
        if exact:
            P = np.einsum("tab,bc,udc->tuad", F, W[s], C)
            best = max(best, float(np.max(np.linalg.norm(P, ord=2, axis=(2, 3)))))
        else:
            vals, vecs = np.linalg.eigh(W[s])
            V = vecs * np.sqrt(np.clip(vals, 0.0, None))
            a = np.max(np.linalg.norm(F @ V, ord=2, axis=(1, 2)))
            c = np.max(np.linalg.norm(C @ V, ord=2, axis=(1, 2)))
            best = max(best, float(a * c))
    return best
