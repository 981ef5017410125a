"""All fixed points of the split maps F (finite population) and F_s (distributions).

* Empirical, l = 2: Theorem 5 (``theorem:fixed1``). Sort the agents by d_i = β_12ᵀ x_i; with
  λ = (α/N, 1 − α/N) the threshold t(α) = δ_12 + θ_12ᵀx̄_0 + ξ_12ᵀp_λ is affine in α and
  α is a fixed point iff #{i : d_i ≤ t(α)} = α (eq:ineq–eq:ineq2). All α ∈ {0..N} are checked
  in O(N log N) (the count bracketed with a rounding margin); every candidate is then re-verified
  by exact counting with the canonical argmin rule (ties to the lowest index).
* Empirical, l ≥ 3: exhaustive search of the lattice {λ ∈ {0..N}^l : Σλ = N} (eq:finiteop).
  For l = 3 (N ≤ 2500) every lattice point is screened by exact 2-D dominance counts
  (:class:`_DominanceScreen`, O(log N) per point after an O(N²) table) and the few survivors are
  verified canonically; otherwise the lattice is counted canonically in vectorized chunks.
  For N = 600, l = 3 this is 180 901 split evaluations.
* Distributions, l = 2: f(α) = F_s(α, 1−α)_1 − α is continuous; scan a grid of α, bracket sign
  changes and refine each with Brent's method (bisection-safe; section 4's second method works
  for ξ_12(p_1−p_2) ≤ 0, this works for both signs).
* Distributions, l ≥ 3: Broyden's (good) method (as in the paper's section 6) on the reduced
  coordinates λ_1..λ_{l−1}, from many starts (a coarse simplex lattice plus the local minima of
  |F_s(λ) − λ| on a fine lattice), polished by Newton's method, deduplicated.

A returned equilibrium always satisfies |F(λ) − λ|_∞ ≤ tol (Empirical: exactly 0); if none is
found, :class:`NoFixedPointError` says so (or an empty list is returned with ``allow_empty``).
"""

from __future__ import annotations

import itertools
from math import comb

import numpy as np
from scipy import optimize

from ._validation import as_scalar
from .populations import Empirical, Gaussian, GaussianMixture
from .result import Equilibria, Equilibrium

MAX_STEPS = 100_000
"""Default largest number of steps :func:`fixed_points` accepts (see its ``max_steps``)."""


class NoFixedPointError(RuntimeError):
    """The split map has no fixed point (or the search found none)."""


def fixed_points(game, population, *, tol: float = 1e-10, grid: int = 2049,
                 starts: int | None = None, fine: int | None = None, max_lattice: int = 20_000_000,
                 max_steps: int = MAX_STEPS, allow_empty: bool = False) -> Equilibria:
    """Every fixed point of the split map of ``game`` for ``population``.

    Args:
        game: the :class:`~equilibrium.game.Game`.
        population: :class:`Empirical`, :class:`Gaussian` or :class:`GaussianMixture`.
        tol: acceptance threshold on |F_s(λ) − λ|_∞ for distributions.
        grid: number of α grid points for l = 2 distributions.
        starts: resolution of the coarse simplex lattice of Broyden starts (l ≥ 3; default 6 for
            l = 3, 4 for l ≥ 4).
        fine: resolution of the fine simplex lattice scanned for extra starts (l ≥ 3; default 40
            for l = 3, 16 for l = 4, 8 beyond: the lattice has C(fine + l − 1, l − 1) points).
        max_lattice: refuse an Empirical lattice search with more points than this.
        max_steps: refuse a game with more steps than this (the Riccati recursions loop over the K
            steps in Python: about 0.1 to 0.25 ms per step on one core, so K = 10^7 would run for
            20 to 40 minutes without feedback); raise it to run anyway.
        allow_empty: return an empty list instead of raising when no fixed point exists.

    Returns:
        :class:`Equilibria`, a list of :class:`Equilibrium` sorted by social cost (ascending).
    """
    if starts is None:
        starts = 6 if game.l <= 3 else 4
    if fine is None:
        fine = {3: 40, 4: 16}.get(game.l, 8)
    tol = as_scalar(tol, "tol", low=0.0, low_open=True)
    max_steps = as_scalar(max_steps, "max_steps", low=1, integer=True)
    if game.steps > max_steps:
        raise ValueError(f"game has steps = {game.steps}, more than max_steps = {max_steps}: the Riccati recursions "
                         "loop over the steps in Python (about 0.1-0.25 ms per step), so this would run for "
                         f"about {game.steps * 2e-4 / 60:.0f} minutes; use fewer steps or pass max_steps={game.steps}")
    grid = as_scalar(grid, "grid", low=3, integer=True)
    starts = as_scalar(starts, "starts", low=1, integer=True)
    fine = as_scalar(fine, "fine", low=2, integer=True)
    if not isinstance(population, Empirical | Gaussian | GaussianMixture):
        raise TypeError("population must be Empirical, Gaussian or GaussianMixture, got "
                        f"{type(population).__name__}")
    if population.n != game.n:
        raise ValueError(f"population has state dimension {population.n}, the game has n = {game.n}")
    if isinstance(population, Empirical):
        splits, method, n_eval = _empirical(game, population, max_lattice)
        residuals = [0.0] * len(splits)
    else:
        splits, residuals, method, n_eval = _distribution(game, population, tol, grid, starts, fine)
    eqs = [_build(game, population, lam, res, method) for lam, res in zip(splits, residuals,
                                                                          strict=True)]
    eqs.sort(key=lambda e: e.social_cost)
    msg = f"{len(eqs)} fixed point(s) found by {method} ({n_eval} split-map evaluations)"
    if not eqs:
        msg = (f"no fixed point found by {method} ({n_eval} split-map evaluations)"
               + (": for l = 2 and ξ_12(p_1−p_2) < 0 a finite population may have none "
                  "(Theorem 5 (theorem:fixed1) (iii))" if isinstance(population, Empirical) else ""))
        if not allow_empty:
            raise NoFixedPointError(msg)
    # Empirical: every split of the lattice is checked (exhaustive); distributions: a scan or
    # multi-start Broyden search, which certifies what it returns but not that nothing was missed.
    complete = isinstance(population, Empirical)
    msg += " (exhaustive: every fixed point)" if complete else " (not certified exhaustive)"
    return Equilibria(eqs, method=method, message=msg, n_evaluations=n_eval, complete=complete)


# ---------------------------------------------------------------------- Empirical (exact)
def _empirical(game, pop: Empirical, max_lattice: int):
    N, l = pop.size, game.l
    basins = game.basins
    if l == 1:
        return [np.array([N])], "trivial (one target)", 0
    if l == 2:
        d = pop.X0 @ (basins.w[0] - basins.w[1])
        ds = np.sort(d)
        alpha = np.arange(N + 1)
        lam = np.stack([alpha / N, 1 - alpha / N], axis=1)
        c = basins.offsets(pop.mean, lam)
        thr = c[:, 1] - c[:, 0]
        # the count #{d_i ≤ thr} is bracketed with a margin far above the rounding difference
        # between d_i ≤ thr and the canonical s_0 ≤ s_1, so no fixed point is screened out
        eps = _rounding_margin(pop, basins, c)
        lo = np.searchsorted(ds, thr - eps, side="right")
        hi = np.searchsorted(ds, thr + eps, side="right")
        cand = np.flatnonzero((lo <= alpha) & (alpha <= hi))
        if cand.size == 0:
            return [], "ordering (Theorem 5 (theorem:fixed1))", N + 1
        lam_c = np.stack([cand, N - cand], axis=1)
        ok = np.all(pop.counts(basins, lam_c / N) == lam_c, axis=1)
        return list(lam_c[ok]), "ordering (Theorem 5 (theorem:fixed1))", N + 1 + cand.size
    size = comb(N + l - 1, l - 1)
    if size > max_lattice:
        raise ValueError(f"the lattice search for N = {N}, l = {l} has {size} points, more than "
                         f"max_lattice = {max_lattice}; raise max_lattice or use a distribution "
                         "(Gaussian) description of the population")
    found = []
    if l == 3 and N <= _DOMINANCE_MAX_N:
        # screen every lattice point with exact dominance counts, verify the survivors canonically
        screen = _DominanceScreen(pop, basins)
        lattice = _lattice3(N)
        for s0 in range(0, len(lattice), 1_000_000):
            block = lattice[s0:s0 + 1_000_000]
            cand = block[screen.candidates(block)]
            for s0 in range(0, len(cand), 100_000):
                sub = cand[s0:s0 + 100_000]
                found.extend(sub[np.all(pop.counts(basins, sub / N) == sub, axis=1)])
        return found, "exhaustive lattice search (eq:finiteop)", size
    chunk = max(1, int(4_000_000 // max(1, N * l)))
    for block in _lattice_chunks(N, l, chunk):
        cnt = pop.counts(basins, block / N)
        found.extend(block[np.all(cnt == block, axis=1)])
    return found, "exhaustive lattice search (eq:finiteop)", size


_DOMINANCE_MAX_N = 2500


def _lattice3(N: int) -> np.ndarray:
    """All (a, b, N − a − b) with a, b ≥ 0, a + b ≤ N, as a ((N+1)(N+2)/2, 3) int array."""
    sizes = np.arange(N + 1, 0, -1)  # for a = 0..N, b takes N − a + 1 values
    a = np.repeat(np.arange(N + 1), sizes)
    b = np.arange(a.size) - np.repeat(np.cumsum(sizes) - sizes, sizes)
    return np.stack([a, b, N - a - b], axis=1)


def _rounding_margin(pop: Empirical, basins, c: np.ndarray) -> float:
    """A bound, with a factor > 10^5 to spare, on the rounding difference between comparing
    s_ij = x_i·w_j + c_j with s_ik and comparing x_i·(w_j − w_k) (or Z_ij − Z_ik) with c_k − c_j."""
    scale = float((np.abs(pop.X0) @ np.abs(basins.w).T).max() + np.abs(c).max())
    return 1e-9 * scale + 1e-300


class _DominanceScreen:
    """Exact 2-D dominance counting for l = 3: bounds lo_j ≤ F(λ)_j ≤ hi_j for any batch of splits.

    Agent i picks j iff Z_ij − Z_ia ≤ c_a − c_j and Z_ij − Z_ib ≤ c_b − c_j (Z = X0 wᵀ, c the
    offsets; strict for the lower-indexed rival). With the agents sorted by the first difference and
    ranked by the second, the table C[p, r] = #{first p agents with rank < r} (an (N+1)² cumulative
    sum) answers each count with two binary searches. Shifting both thresholds by ∓ε
    (:func:`_rounding_margin`) gives lo_j and hi_j around the canonical count (argmin of the
    scores, ties to the lowest index); a lattice point can be a fixed point only if
    lo_j ≤ λ_j N ≤ hi_j for every j. O((N + P) log N + N²) instead of O(P N).
    """

    def __init__(self, pop: Empirical, basins):
        self.pop, self.basins = pop, basins
        N = pop.size
        Z = pop.X0 @ basins.w.T
        self.parts = []
        for j in range(3):
            a, b = (k for k in range(3) if k != j)
            da, db = Z[:, j] - Z[:, a], Z[:, j] - Z[:, b]
            order = np.argsort(da, kind="stable")
            rank_b = np.empty(N, dtype=np.int64)
            rank_b[np.argsort(db, kind="stable")] = np.arange(N)
            table = np.zeros((N + 1, N + 1), dtype=np.int32)
            table[np.arange(1, N + 1), rank_b[order] + 1] = 1
            table = table.cumsum(axis=0, dtype=np.int32).cumsum(axis=1, dtype=np.int32)
            self.parts.append((j, a, b, da[order], np.sort(db), table))

    def candidates(self, block: np.ndarray) -> np.ndarray:
        """(P,) mask of the lattice points (P, 3) (counts) that may be fixed points."""
        c = self.basins.offsets(self.pop.mean, block / self.pop.size)
        eps = _rounding_margin(self.pop, self.basins, c)
        keep = np.ones(block.shape[0], dtype=bool)
        for j, a, b, das, dbs, table in self.parts:
            ta, tb = c[:, a] - c[:, j], c[:, b] - c[:, j]
            lo = table[np.searchsorted(das, ta - eps, side="right"), np.searchsorted(dbs, tb - eps, side="right")]
            hi = table[np.searchsorted(das, ta + eps, side="right"), np.searchsorted(dbs, tb + eps, side="right")]
            keep &= (lo <= block[:, j]) & (block[:, j] <= hi)
        return keep


def _lattice_chunks(N: int, l: int, chunk: int):
    """All compositions of N into l non-negative parts, as int arrays of ≤ chunk rows."""
    bars = itertools.combinations(range(N + l - 1), l - 1)
    while True:
        rows = list(itertools.islice(bars, chunk))
        if not rows:
            return
        b = np.asarray(rows, dtype=np.int64)
        edges = np.concatenate([np.full((b.shape[0], 1), -1), b,
                                np.full((b.shape[0], 1), N + l - 1)], axis=1)
        yield np.diff(edges, axis=1) - 1


# ---------------------------------------------------------------------- distributions
class _SplitMap:
    """F_s in reduced coordinates y = λ_{1..l−1}, with an evaluation counter."""

    def __init__(self, game, pop):
        self.game, self.pop, self.l, self.count = game, pop, game.l, 0

    def full(self, y):
        y = np.asarray(y, dtype=float)
        return np.concatenate([y, 1.0 - y.sum(axis=-1, keepdims=True)], axis=-1)

    def F(self, lam):
        self.count += int(np.prod(np.shape(lam)[:-1]))
        return self.pop.basin_probabilities(self.game.basins, lam)

    def g(self, y):
        return self.F(self.full(y))[..., :-1] - y

    def jacobian(self, y, h=1e-7):
        y = np.asarray(y, dtype=float)
        k = y.size
        J = np.empty((k, k))
        for i in range(k):
            e = np.zeros(k)
            e[i] = h
            J[:, i] = (self.g(y + e) - self.g(y - e)) / (2 * h)
        return J


def _distribution(game, pop, tol, grid, starts, fine):
    l = game.l
    sm = _SplitMap(game, pop)
    if l == 1:
        return [np.array([1.0])], [0.0], "trivial (one target)", 0
    if l == 2:
        a = np.linspace(0.0, 1.0, int(grid))
        f = sm.g(a[:, None])[:, 0]
        roots = list(a[f == 0.0])
        for i in np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0):
            roots.append(optimize.brentq(lambda t: sm.g(np.array([t]))[0], a[i], a[i + 1],
                                         xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200))
        ys = [np.array([r]) for r in roots]
        method = "grid bracketing + Brent (l = 2)"
    else:
        ys = _broyden_multistart(sm, starts, fine, tol)
        method = "Broyden multi-start + Newton polish"
    out, res = [], []
    for y in ys:
        lam = sm.full(y)
        if np.any(lam < 0) and lam.min() > -tol:  # rounding below 0 (e.g. −1e-31): a split is ≥ 0
            lam = np.clip(lam, 0.0, None)
            lam /= lam.sum()
        r = float(np.max(np.abs(sm.F(lam) - lam)))
        if r <= tol and not any(np.max(np.abs(lam - o)) < 1e-7 for o in out):
            out.append(lam)
            res.append(r)
    return out, res, method, sm.count


def simplex_lattice(l: int, resolution: int) -> np.ndarray:
    """(P, l) all points of the simplex with coordinates in {0, 1/res, …, 1}."""
    l = as_scalar(l, "l", low=1, integer=True)
    resolution = as_scalar(resolution, "resolution", low=1, integer=True)
    pts = np.concatenate(list(_lattice_chunks(resolution, l, 10**6)))
    return pts / resolution


def _broyden(sm: _SplitMap, y0, tol, maxiter=60):
    """Good Broyden iteration on g(y) = F_s(y)_{1..l−1} − y with a finite-difference start."""
    y = np.asarray(y0, dtype=float)
    fy = sm.g(y)
    J = sm.jacobian(y)
    try:
        H = np.linalg.inv(J)
    except np.linalg.LinAlgError:
        H = -np.eye(y.size)
    for _ in range(maxiter):
        if np.max(np.abs(fy)) <= tol:
            break
        dy = -H @ fy
        norm = np.max(np.abs(dy))
        if not np.isfinite(norm):
            return None
        if norm > 0.25:
            dy *= 0.25 / norm
        y_new = y + dy
        f_new = sm.g(y_new)
        s, df = y_new - y, f_new - fy
        denom = s @ H @ df
        if abs(denom) > 1e-300:
            H = H + np.outer(s - H @ df, s @ H) / denom
        y, fy = y_new, f_new
    # Newton polish with a finite-difference Jacobian
    for _ in range(8):
        if np.max(np.abs(fy)) <= 0.01 * tol:
            break
        try:
            step = np.linalg.solve(sm.jacobian(y), -fy)
        except np.linalg.LinAlgError:
            break
        y_new = y + step
        f_new = sm.g(y_new)
        if np.max(np.abs(f_new)) >= np.max(np.abs(fy)):
            break
        y, fy = y_new, f_new
    return y


def _broyden_multistart(sm: _SplitMap, starts, fine, tol):
    l = sm.l
    coarse = simplex_lattice(l, max(1, int(starts)))[:, :-1]
    fine_pts = simplex_lattice(l, max(2, int(fine)))[:, :-1]
    res = np.max(np.abs(sm.g(fine_pts)), axis=1)
    h = 1.0 / max(2, int(fine))
    extra = []
    for i in np.argsort(res):
        if res[i] > 4 * h or len(extra) >= 40:
            break
        if all(np.max(np.abs(fine_pts[i] - e)) > 2.5 * h for e in extra):
            extra.append(fine_pts[i])
    found = []
    for y0 in [*extra, *coarse]:
        y = _broyden(sm, y0, tol)
        if y is not None and np.all(np.isfinite(y)):
            found.append(y)
    return found


def _build(game, pop, lam, residual, method) -> Equilibrium:
    if isinstance(pop, Empirical):
        counts = np.asarray(lam, dtype=np.int64)
        split = counts / pop.size
    else:
        counts = None
        split = np.asarray(lam, dtype=float)
    split.setflags(write=False)
    path = game.mean_path_map.path(pop.mean, split @ game.targets)
    path.setflags(write=False)
    eq = Equilibrium(game=game, population=pop, split=split, mean_path=path, xbar0=pop.mean,
                     residual=float(residual), counts=counts, method=method)
    tr = eq.tracking
    G0 = game.gains.Gamma[0]
    if isinstance(pop, Empirical):
        social = pop.expected_min(G0, tr.beta[0], tr.delta[0])
        stability = None
    else:
        social = pop.expected_min(G0, tr.beta[0], tr.delta[0], game.basins, split)
        sm = _SplitMap(game, pop)
        J = sm.jacobian(split[:-1], h=1e-6) + np.eye(game.l - 1) if game.l > 1 else np.zeros((0, 0))
        stability = float(np.max(np.abs(np.linalg.eigvals(J)))) if J.size else 0.0
    object.__setattr__(eq, "social_cost", social)
    object.__setattr__(eq, "stability", stability)
    return eq
