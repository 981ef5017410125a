"""Model-based fictitious play for a finite population, scored by exact exploitability.

Fictitious play for mean-field games (Cardaliaguet & Hadikhanloo 2017; Perrin et al. 2020) on the
Empirical population X0 (paper section 3). Iteration t = 1, 2, …:

1. **best response** to the current belief μ̄^{t−1} (a (K+1, n) mean path; μ̄^0 = the constant path
   x̄_0 unless given), computed exactly:

   * ``best_response="mean_field"`` (default): every agent solves the tracking problem of
     μ̄^{t−1} (Lemma 1 (``lemma: tracking``), weight q, the mean-field best response whose fixed
     points are the equilibria of :func:`~equilibrium.fixed_points.fixed_points`), choosing the
     target of least cost-to-go (eq. (7) eq:da; eq. (33) eq:daeinit per type) and playing eq. (8) eq:ctr
     (eq. (31) eq:ctrinit);
   * ``best_response="finite_n"``: every agent's exact unilateral best response in the N-agent game
     to the others' average-policy trajectories (the ε oracle,
     :func:`~equilibrium.oracle.best_responses`, weight q(1 − 1/N)²); its fixed points are
     Nash equilibria of the finite game (ε = 0), not mean-field equilibria.

2. **averaging**: the average policy π̄^t plays, for each agent, the average of its t best-response
   trajectories (X̄, Ū) = (1/t) Σ_s (X^s, U^s). The dynamics are linear, so this average is itself
   a trajectory of agent i; π̄^t is realized as the affine feedback law
   u_{i,k} = −G_k x_{i,k} − h_{i,k} with h_{i,k} = −Ū_{i,k} − G_k X̄_{i,k} (G_k the tracking gain), which
   reproduces it exactly and ignores x̄, so its exploitability from the oracle is exact. The
   belief is μ̄^t = mean_i X̄_i (= (1/t) Σ_s mean flow of BR^s).

3. **score**: exact ε_i of π̄^t (:func:`~equilibrium.oracle.policy.policy_best_responses`),
   its social cost, the best response's split, and the same for the population playing the last
   best response BR^t; together the exploitability-vs-iteration curves. (Averaging trajectories of
   agents that switched targets puts them between the targets, so π̄^t is far more exploitable
   than BR^t while the targets still move; both curves meet once they stop.)

Landing (``best_response="mean_field"``). Once every agent's best-response target has stayed the
same for ``patience`` iterations, the remaining FP iterations average towards the limit path x̂
of the best-response map with those targets held fixed (an affine map of the belief, whose
fixed point solves one linear system: y_λ of the targets' split for a uniform game), at the slow
FP rate O(1/t). The method computes that limit directly and checks it: if the best response to
x̂ picks the same targets for every agent, (targets, x̂) is an exact equilibrium (the split is a
fixed point of F, eq:finiteop, and x̂ its mean path, Theorem 4 (``theorem:fixedl``)); it is returned
as an :class:`~equilibrium.result.Equilibrium` and the final policy is its feedback law. If the
check fails, FP continues. This is an acceleration of the FP limit, stated as such; the curve
records the FP iterates before it.

Landing (``best_response="finite_n"``). Once the targets are stable for ``patience`` iterations,
plain best-response iteration (no averaging) from π̄^t is run with the oracle; if the targets stay
fixed and max_i ε_i falls below 1e-12 × the mean cost, that iterate is a Nash equilibrium of the
N-agent game to that accuracy and is returned as an open-loop policy (``equilibrium`` is None:
finite-N Nash equilibria are not mean-field fixed points; their ε is ≈ 0, below the MFG's O(1/N)).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .nonuniform import NonuniformEquilibrium, NonuniformGame
from .oracle.policy import AffineFeedbackPolicy, PolicyExploitability, policy_best_responses
from .oracle.realized import best_responses
from .populations import Empirical
from .result import Equilibrium

__all__ = ["FictitiousPlayResult", "fictitious_play"]


@dataclass(frozen=True, eq=False)
class FictitiousPlayResult:
    """Outcome of :func:`fictitious_play`.

    Attributes:
        game: the game.
        policy: the final population policy (the landed equilibrium's law, or π̄ of the last iteration).
        equilibrium: the equilibrium FP landed on (mean-field best response), else None.
        landed_iteration: the iteration after which it landed (None if it did not).
        curve: per iteration t = 1 …: ``iteration``, ``mean_eps``, ``max_eps`` (exact ε of π̄^t),
            ``social_cost`` (mean J_i of π̄^t), ``br_split`` (t, l), ``belief_change``
            (|μ̄^t − μ̄^{t−1}|_∞), ``switches`` (agents whose BR target changed).
        final: the :class:`PolicyExploitability` of ``policy``.
        best_response: "mean_field" or "finite_n".
        message: what happened.
    """

    game: object
    policy: AffineFeedbackPolicy
    equilibrium: Equilibrium | None
    landed_iteration: int | None
    curve: dict = field(repr=False)
    final: PolicyExploitability = field(repr=False)
    best_response: str = "mean_field"
    message: str = ""

    @property
    def split(self) -> np.ndarray:
        """Fractions of agents ending nearest each target under the final policy."""
        d = self.game.terminal_distance2(self.final.states[-1])
        return np.bincount(np.argmin(d, axis=1), minlength=d.shape[1]) / d.shape[0]


class _Belief:
    """The mean-field best response to a mean path, for a uniform or a nonuniform game."""

    def __init__(self, game, pop: Empirical, agent_types):
        self.game, self.pop = game, pop
        self.nonuniform = isinstance(game, NonuniformGame)
        self.kw = {"agent_types": agent_types} if self.nonuniform else {}

    def equilibrium(self, path, choice=None, method="fictitious play (belief)") -> Equilibrium:
        g, pop = self.game, self.pop
        l, N = g.l, pop.size
        counts = np.zeros(l, dtype=np.int64) if choice is None else np.bincount(choice, minlength=l)
        split = counts / N
        common = dict(game=g, population=pop, split=split, mean_path=path, xbar0=pop.mean,
                      residual=float("nan"), counts=counts, method=method)
        if self.nonuniform:
            a = self.kw["agent_types"]
            T = g.n_types
            cbt = np.zeros((T, l), dtype=np.int64)
            if choice is not None:
                np.add.at(cbt, (a, choice), 1)
            nt = np.bincount(a, minlength=T)
            with np.errstate(invalid="ignore", divide="ignore"):
                sbt = cbt / nt[:, None]
            return NonuniformEquilibrium(**common, split_by_type=sbt, counts_by_type=cbt, agent_types=a,
                                         weights=nt / N)
        return Equilibrium(**common)

    def respond(self, path):
        """Targets, trajectories (X, U) and the feedback gains (K, N, m, n) or (K, m, n) of the
        best response of every agent to ``path``."""
        e = self.equilibrium(path)
        X0 = self.pop.X0
        choice = np.argmin(e.cost_to_go(X0, **self.kw), axis=1)
        X, U = e.rollout(X0, choice=choice, **self.kw)
        if self.nonuniform:
            gain = np.swapaxes(e.typed_tracking.gain[self.kw["agent_types"], :, choice], 0, 1)
        else:
            gain = self.game.gains.K
        return choice, X, U, gain

    def limit(self, choice):
        """The fixed point x̂ of path ↦ mean flow of the best response with ``choice`` held fixed:
        affine in the path, so one linear solve of size (K+1) n — y_λ in closed form for a uniform
        game (Lemma 3 (``lemma:existance1``)), the nonuniform solver's ``solve_given`` (the same
        affine system, section 5) for a NonuniformGame."""
        g = self.game
        if not self.nonuniform:
            return g.mean_path(self.pop.mean, np.bincount(choice, minlength=g.l) / self.pop.size)
        from .nonuniform_solver import _EmpiricalStats

        st = _EmpiricalStats(g, self.pop, self.kw["agent_types"])
        P, m1 = st.stats_from_choices(choice)
        return st.solve_given(P, m1).reshape(g.steps + 1, g.n)


def _average_policy(Xs, Us, gain) -> AffineFeedbackPolicy:
    """u = −G x − h reproducing the average trajectories (X̄, Ū) exactly (module docstring)."""
    if gain.ndim == 3:
        GX = np.einsum("kij,knj->kni", gain, Xs[:-1])
    else:
        GX = np.einsum("knij,knj->kni", gain, Xs[:-1])
    return AffineFeedbackPolicy(gain, -Us - GX)


def fictitious_play(game, X0, *, iterations: int = 100, best_response: str = "mean_field",
                    initial_path=None, agent_types=None, patience: int = 3, land: bool = True,
                    tol: float = 0.0) -> FictitiousPlayResult:
    """Fictitious play on the population X0 (module docstring) with an exact-ε curve.

    Args:
        game: a :class:`~equilibrium.game.Game` or :class:`~equilibrium.nonuniform.NonuniformGame`.
        X0: (N, n) initial states (N ≥ 2).
        iterations: maximum number of FP iterations.
        best_response: "mean_field" (lands on an equilibrium of ``fixed_points``) or "finite_n"
            (the exact N-agent oracle; converges towards a finite-N Nash equilibrium).
        initial_path: (K+1, n) initial belief μ̄^0 (default: the constant path x̄_0).
        agent_types: NonuniformGame only: (N,) the agents' types.
        patience: iterations with unchanged best-response targets before the landing check.
        land: try the landing check (mean-field best response only).
        tol: stop when the average policy's max ε_i ≤ tol (0: run all iterations or land).
    """
    if best_response not in ("mean_field", "finite_n"):
        raise ValueError(f"best_response must be 'mean_field' or 'finite_n', got {best_response!r}")
    if isinstance(iterations, bool) or not isinstance(iterations, int | np.integer) or iterations < 1:
        raise ValueError(f"iterations must be a positive integer, got {iterations!r}")
    if isinstance(patience, bool) or not isinstance(patience, int | np.integer) or patience < 1:
        raise ValueError(f"patience must be a positive integer, got {patience!r}")
    X0 = game._check_states(X0)
    N = X0.shape[0]
    if N < 2:
        raise ValueError(f"X0 must hold N >= 2 agents, got {N}")
    nonuniform = isinstance(game, NonuniformGame)
    if nonuniform:
        agent_types = game.check_agent_types(agent_types, N)
    elif agent_types is not None:
        raise ValueError("agent_types is only for a NonuniformGame (section 5)")
    kw = {"agent_types": agent_types} if nonuniform else {}
    pop = Empirical(X0)
    bel = _Belief(game, pop, agent_types)
    K, n = game.steps, game.n
    if initial_path is None:
        belief = np.broadcast_to(pop.mean, (K + 1, n)).copy()
    else:
        belief = np.array(initial_path, dtype=float)
        if belief.shape != (K + 1, n) or not np.all(np.isfinite(belief)):
            raise ValueError(f"initial_path must be a finite ({K + 1}, {n}) array, got shape {belief.shape}")
    curve = {k: [] for k in ("iteration", "mean_eps", "max_eps", "social_cost", "br_mean_eps", "br_max_eps",
                             "br_social_cost", "br_split", "belief_change", "switches")}
    Xs = Us = None
    last_choice, stable = None, 0
    policy = res = None
    eq_landed, landed_at, msg = None, None, ""
    for t in range(1, int(iterations) + 1):
        if best_response == "mean_field":
            choice, Xb, Ub, gain = bel.respond(belief)
        else:
            if Xs is None:
                choice, Xb, Ub, gain = bel.respond(belief)
            else:
                br = best_responses(game, trajectories=(Xs / (t - 1), Us / (t - 1)), return_trajectories=True, **kw)
                choice, Xb, Ub = br.best_response_target, br.best_response_states, br.best_response_controls
        Xs = Xb.copy() if Xs is None else Xs + Xb
        Us = Ub.copy() if Us is None else Us + Ub
        new_belief = (Xs / t).mean(axis=1)
        change = float(np.max(np.abs(new_belief - belief)))
        belief = new_belief
        switches = N if last_choice is None else int(np.sum(choice != last_choice))
        stable = stable + 1 if switches == 0 else 0
        last_choice = choice
        if best_response == "finite_n":  # open-loop average (any gain reproduces it)
            gain = np.zeros((K, game.m, n))
        policy = _average_policy(Xs / t, Us / t, gain)
        res = policy_best_responses(game, policy, X0, observes_mean=False, **kw)
        br_res = policy_best_responses(game, _average_policy(Xb, Ub, gain), X0, observes_mean=False, **kw)
        for key, v in (("iteration", t), ("mean_eps", res.mean_eps), ("max_eps", res.max_eps),
                       ("social_cost", res.mean_cost), ("br_mean_eps", br_res.mean_eps),
                       ("br_max_eps", br_res.max_eps), ("br_social_cost", br_res.mean_cost),
                       ("br_split", np.bincount(choice, minlength=game.l) / N),
                       ("belief_change", change), ("switches", switches)):
            curve[key].append(v)
        if land and stable + 1 >= patience:
            if best_response == "mean_field":
                xhat = bel.limit(choice)
                c2, _, _, _ = bel.respond(xhat)
                if np.array_equal(c2, choice):
                    eq_landed = _finalize(game, bel, xhat, choice)
                    landed_at = t
                    policy = AffineFeedbackPolicy.from_equilibrium(eq_landed, X0, **kw)
                    res = policy_best_responses(game, policy, X0, observes_mean=False, **kw)
                    msg = (f"landed after {t} iterations: best-response targets stable for {patience} iterations "
                           f"and self-consistent at the limit path (split "
                           f"{np.array2string(eq_landed.split, precision=4)})")
                    break
            else:
                polished = _picard(game, Xs / t, Us / t, choice, kw)
                if polished is not None:
                    policy = polished
                    res = policy_best_responses(game, policy, X0, observes_mean=False, **kw)
                    landed_at = t
                    msg = (f"landed after {t} iterations on a finite-N Nash equilibrium: max ε = {res.max_eps:.3g} "
                           f"(best-response iteration with the stable targets)")
                    break
        if tol > 0.0 and res.max_eps <= tol:
            msg = f"stopped after {t} iterations: max ε = {res.max_eps:.3g} <= tol = {tol:g}"
            break
    if not msg:
        msg = f"ran {t} iterations without landing; last max ε = {res.max_eps:.3g}"
    curve = {k: np.asarray(v) for k, v in curve.items()}
    return FictitiousPlayResult(game=game, policy=policy, equilibrium=eq_landed, landed_iteration=landed_at,
                                curve=curve, final=res, best_response=best_response, message=msg)


def _picard(game, X, U, choice, kw, *, rounds: int = 50, rel_tol: float = 1e-12):
    """Finite-N landing: iterate the exact best responses (no averaging) from (X, U); return the
    open-loop policy of the last iterate if its max ε ≤ rel_tol × mean cost with unchanged targets
    (a Nash equilibrium of the N-agent game to that accuracy), else None."""
    K, n = game.steps, game.n
    for _ in range(rounds):  # loop over best-response rounds
        br = best_responses(game, trajectories=(X, U), return_trajectories=True, **kw)
        if not np.array_equal(br.best_response_target, choice):
            return None
        if br.max_eps <= rel_tol * abs(float(np.mean(br.equilibrium_cost))):
            return _average_policy(X, U, np.zeros((K, game.m, n)))
        X, U = br.best_response_states, br.best_response_controls
    return None


def _finalize(game, bel: _Belief, xhat, choice) -> Equilibrium:
    """The landed equilibrium: for a uniform game the closed-form path y_λ of its split (checked
    against the limit path), with the social cost of ``fixed_points``' convention."""
    from .fixed_points import _build

    counts = np.bincount(choice, minlength=game.l)
    if bel.nonuniform:
        e = bel.equilibrium(xhat, choice, method="fictitious play (landed)")
        object.__setattr__(e, "residual", float(np.max(np.abs(
            e.rollout(bel.pop.X0, choice=choice, **bel.kw)[0].mean(axis=1) - xhat))))
        object.__setattr__(e, "social_cost", float(np.mean(e.anticipated_cost(bel.pop.X0, **bel.kw))))
        return e
    eq = _build(game, bel.pop, counts, 0.0, "fictitious play (landed)")
    object.__setattr__(eq, "residual", float(np.max(np.abs(eq.mean_path - xhat))))
    return eq
