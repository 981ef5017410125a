"""Every finite-population fixed point of the nonuniform game with quadric basins (paper section 5).

Empirical population, agent i of type θ_i with initial state x_i. Given an assignment c (agent i
goes to target c_i) the population mean path solves the affine system (eq:meaninit)

    (I − L(n)) x̂ = (1/N) Σ_{θ,j} [Φ_j^θ S_θj + n_θj o_j^θ(0)],    L(n) = (1/N) Σ_{θ,j} n_θj O_j^θ,

with n_θj the number and S_θj the sum of the initial states of the type-θ agents sent to j. So x̂
depends on c only through the statistics s = (n_θj, S_θj). The assignment is an equilibrium iff
every agent's best target at x̂ is its own: c_i = argmin_j V_j^{θ_i}(x_i; x̂) (ties to the lowest
index) with V_j^θ(x) = ½xᵀΓ_j^θx + β_j^θ(x̂)ᵀx + δ_j^θ(x̂), where Γ_j^θ does not depend on x̂.

Lifting. a_ij = ½x_iᵀΓ_j^{θ_i}x_i is a constant, so the choices of the type-θ agents at *any*
path are an argmin partition of the lifted points (x_i, a_i·) by the affine functions
a_ij + β_jᵀx_i + δ_j: for l = 2, {i : (a_i1 − a_i2) + bᵀx_i + c ≤ 0} for some (b, c) ∈ R^{n+1}.
Only those labelings can be consistent; they are enumerated per type, their product over the
types is screened and the survivors are verified exactly:

* half-space type (one M for all targets), l = 2: b = β_1 − β_2 does not depend on x̂, so the
  target-1 sets are the lower sets of w_i = bᵀx_i: N_θ + 1 prefixes of the sorted w (equal w
  never split);
* quadric type, l = 2, n = 1: V_1 − V_2 = ½γx² + bx + c with γ = Γ_1 − Γ_2 ≠ 0 a fixed number, so
  the basin of target 1 (γ > 0) or of target 2 (γ < 0) is an interval: the candidate labelings
  are the contiguous runs of the agents sorted by x (equal x never split), G(G + 1)/2 + 1 of them
  for G distinct values — every labeling any path can produce, and no more than O(N_θ²);
* quadric type, l = 2, n ≥ 2: the sets {i : d_i + bᵀx_i + c ≤ 0}, d_i = a_i1 − a_i2, are the cells
  of the arrangement of the N_θ dual hyperplanes {(b, c) : x_iᵀb + c = −d_i} in R^{n+1}. When the
  x_i affinely span R^n every cell has a vertex, so the cells are enumerated from the hyperplanes
  through each (n+1)-subset of distinct lifted points, with every labeling of the points on it
  (:func:`_vertex_labelings`): at most Σ_{i ≤ n+1} C(G, i) = O(G^{n+1}) distinct labelings from
  C(G, n+1) subsets;
* otherwise (l ≥ 3, or states that do not span R^n): all l^{N_θ} labelings of the type.

Screening: for all candidates with the same count vector n the system matrix I − L(n) is the same,
so it is factored once per count vector (Π_θ C(N_θ + l − 1, l − 1) of them, batched) and x̂ is
affine in the sums, x̂ = u(n) + U(n) s; β^θ_j is then affine and δ^θ_j quadratic in s, with small
precomputed coefficients. Each candidate costs O(N l) (one argmin per agent, vectorized over
candidates in chunks); a candidate passes if every agent's cost of its own target is within a
rounding margin (1e-9 relative) of its minimum. Every survivor is re-solved and re-verified with
the general machinery of :mod:`equilibrium.nonuniform_solver` (exact counting with the canonical
argmin rule), so the result is exactly the set of assignments c with choices(x̂(c)) = c — up to
rounding in the order of the projected scores w (half-space types), the same caveat as the
half-space count enumeration.

Complexity, l = 2: the product over the types of their candidate counts — G(G + 1)/2 + 1 (quadric,
n = 1), O(G^{n+1}) (quadric, n ≥ 2), N_θ + 1 (half-space) — each screened in O(1) (interval
runs, prefixes: four witness agents, by convexity of the basin) or O(N_θ) (the other kinds), plus
one (K+1)n matrix inverse per distinct (type, group) count signature. Two quadric scalar types,
N = 100 (30 + 70): 1.2·10⁶ candidates, about 3 s; N = 200: 1.8·10⁷ candidates, under a minute
(``benchmarks/bench_equilibrium.py``); the cost grows like N⁴. The paper_binary_preferences
Empirical example (n = 2, N = 60: a quadric type of 18 and a half-space type of 42 agents):
4·10⁴ candidates, under a second. l ≥ 3: l^N, practical to N ≈ 12.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from math import comb, prod

import numpy as np

__all__ = ["DegenerateArrangement", "SearchPlan", "consistent_assignments", "plan_search"]

_SCREEN_RTOL = 1e-9     # rounding margin of the screen; the survivors are verified exactly
_CHUNK = 4_000_000      # floats per vectorized chunk of (candidates × agents × targets)
_MAX_VERTICES = 200_000     # (n+1)-subsets of a type's distinct states tried as vertices
_ON_PLANE_RTOL = 1e-9   # lifted points this close to a vertex's hyperplane get both labels


class DegenerateArrangement(ValueError):
    """More than 16 lifted states on one hyperplane: the vertex enumeration would need 2^k labelings."""


@dataclass(frozen=True)
class SearchPlan:
    """The exhaustive search chosen for a game and population.

    Attributes:
        kinds: per type, "runs" (quadric, l = 2, n = 1), "prefixes" (half-space, l = 2),
            "all" (every labeling) or "empty" (no agents).
        sizes: per type, the number of candidate labelings.
        candidates: Π sizes.
        description: one line for the solver's method string.
    """

    kinds: tuple
    sizes: tuple
    candidates: int
    description: str


def count_text(k: int) -> str:
    """An integer for a message: exact up to 10¹², else in scientific notation (lᴺ can be huge)."""
    return str(k) if k < 10**12 else f"{float(k):.3g}"


def _groups(values: np.ndarray) -> tuple[np.ndarray, int]:
    """Group index of each entry in ascending order of value (equal values share a group)."""
    order = np.argsort(values, kind="stable")
    v = values[order]
    g_sorted = np.concatenate([[0], np.cumsum(v[1:] != v[:-1])]) if v.size else np.zeros(0, dtype=np.int64)
    g = np.empty(values.size, dtype=np.int64)
    g[order] = g_sorted
    return g, int(g_sorted[-1]) + 1 if v.size else 0


def _spans(U: np.ndarray) -> bool:
    """The distinct states U (G, n) affinely span R^n (else the dual arrangement has no vertex)."""
    n = U.shape[1]
    return U.shape[0] > n and np.linalg.matrix_rank(U[1:] - U[0]) == n


def _vertex_labelings(X: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """Every set {i : dq_i + bᵀx_i + c ≤ 0} over (b, c) ∈ R^{n+1}, as (P, N) labels (0 = in the set).

    Dual view: agent i is the hyperplane {(b, c) : x_iᵀb + c = −dq_i}; the sets are the sign
    vectors of the cells of this arrangement (a tie goes to 0, which is the cell just below). If
    the x_i affinely span R^n every cell has a vertex, where n + 1 of the hyperplanes with
    independent normals (x_i, 1) meet. So: for each (n+1)-subset of the distinct lifted points,
    the hyperplane (b, c) through them; points strictly below get 0, strictly above 1, and the
    points on it (within a 1e-9 relative margin: the subset, plus any other coplanar point) get
    every combination — a superset of the cells around that vertex. Duplicates are removed.
    """
    n = X.shape[1]
    U, inv = np.unique(X, axis=0, return_inverse=True)
    inv = inv.ravel()
    G = U.shape[0]
    du = np.zeros(G)
    du[inv] = dq
    subsets = np.array(list(itertools.combinations(range(G), n + 1)), dtype=np.int64)
    A = np.concatenate([U[subsets], np.ones((*subsets.shape, 1))], axis=2)   # rows (x_i, 1)
    det = np.linalg.det(A)
    scale = np.prod(np.linalg.norm(A, axis=2), axis=1)
    keep = np.abs(det) > 1e-12 * scale                                        # independent normals
    subsets, A = subsets[keep], A[keep]
    bc = np.linalg.solve(A, -du[subsets][..., None])[..., 0]                  # (S, n+1)
    out = []
    pats = np.array(list(itertools.product((0, 1), repeat=n + 1)), dtype=np.int8)
    for c0 in range(0, subsets.shape[0], max(1, _CHUNK // G)):
        sb, v = subsets[c0:c0 + _CHUNK // G], bc[c0:c0 + _CHUNK // G]
        R = du[None] + v[:, :n] @ U.T + v[:, n:]
        mag = np.abs(du)[None] + np.abs(v[:, :n]) @ np.abs(U).T + np.abs(v[:, n:])
        on = np.abs(R) <= _ON_PLANE_RTOL * (1.0 + mag)
        on[np.arange(sb.shape[0])[:, None], sb] = True
        base = (R > 0).astype(np.int8)
        k = on.sum(axis=1)
        simple = np.flatnonzero(k == n + 1)
        if simple.size:                                                       # the generic vertex: 2^{n+1} cells
            lab = np.repeat(base[simple], pats.shape[0], axis=0)
            rows = np.repeat(np.arange(simple.size), pats.shape[0])
            lab[np.arange(lab.shape[0])[:, None], sb[simple][rows]] = np.tile(pats, (simple.size, 1))
            out.append(_unique_rows(lab))
        for r in np.flatnonzero(k > n + 1):                                   # degenerate: more points on the plane
            idx = np.flatnonzero(on[r])
            if idx.size > 16:
                raise DegenerateArrangement(f"{idx.size} lifted states lie on one hyperplane: too degenerate "
                                            "for the vertex enumeration (use exhaustive=False)")
            pk = np.array(list(itertools.product((0, 1), repeat=idx.size)), dtype=np.int8)
            lab = np.repeat(base[r:r + 1], pk.shape[0], axis=0)
            lab[:, idx] = pk
            out.append(lab)
    labels = _unique_rows(np.concatenate(out))
    return labels[:, inv]


def _unique_rows(lab: np.ndarray) -> np.ndarray:
    """The distinct rows of a (P, G) 0/1 array (sorted by their packed bits)."""
    packed = np.ascontiguousarray(np.packbits(lab.astype(bool), axis=1))
    _, first = np.unique(packed.view(f"V{packed.shape[1]}").ravel(), return_index=True)
    return lab[first]


def _gamma(data, j: int, k: int) -> float:
    return float(data.Gamma0[j, 0, 0] - data.Gamma0[k, 0, 0])


def plan_search(game, st) -> SearchPlan:
    """Per-type candidate kinds and the total number of candidates (see the module docstring)."""
    l, n = game.l, game.n
    kinds, sizes = [], []
    for th, d in enumerate(game._data):
        Nt = int(st.counts[th])
        if Nt == 0:
            kinds.append("empty")
            sizes.append(1)
            continue
        X = st.X0[st.sel[th]]
        if l == 2 and d.halfspace:
            _, G = _groups(X @ (d.beta00[0] - d.beta00[1]))
            kinds.append("prefixes")
            sizes.append(G + 1)
        elif l == 2 and n == 1:
            _, G = _groups(X[:, 0])
            kinds.append("runs")
            sizes.append(G * (G + 1) // 2 + 1)
        elif l == 2 and _spans(np.unique(X, axis=0)) and comb(np.unique(X, axis=0).shape[0], n + 1) <= _MAX_VERTICES:
            G = np.unique(X, axis=0).shape[0]
            kinds.append("vertices")
            sizes.append(sum(comb(G, i) for i in range(n + 2)))          # cells of G hyperplanes in R^{n+1}
        else:
            kinds.append("all")
            sizes.append(l ** Nt)
    total = prod(sizes)
    names = {"runs": "interval runs", "prefixes": "threshold prefixes", "all": "all labelings",
             "vertices": "lifted half-space cells (at most)"}
    parts = [f"type {th}: {count_text(sizes[th])} {names[k]}" for th, k in enumerate(kinds) if k != "empty"]
    desc = f"exhaustive lifted-partition enumeration ({count_text(total)} candidate assignments: {', '.join(parts)})"
    return SearchPlan(kinds=tuple(kinds), sizes=tuple(sizes), candidates=total, description=desc)


def _labelings(game, st, th: int, kind: str):
    """Candidate labelings of the type-θ agents and their witnesses.

    Returns:
        labels (P, N_θ) int8; witnesses (P, 4) agent indices within the type (−1: none) such that
        a labeling is reproduced by a path iff it is reproduced at its witnesses (by the shape of
        the basins: an interval's end points and outer neighbours; a prefix's last member and first
        non-member); full (P,) True where every agent must be checked (no witnesses: "all", and
        the empty run, whose outer neighbours depend on the path).
    """
    d = game._data[th]
    X = st.X0[st.sel[th]]
    Nt, l = X.shape[0], game.l
    if kind == "prefixes":
        g, G = _groups(X @ (d.beta00[0] - d.beta00[1]))
        rep = np.zeros(G, dtype=np.int64)
        rep[g] = np.arange(Nt)                                            # one agent of each group
        k = np.arange(G + 1)
        labels = np.where(g[None, :] < k[:, None], 0, 1).astype(np.int8)  # target 0 = the k lowest groups
        wit = np.full((G + 1, 4), -1, dtype=np.int64)
        wit[1:, 0] = rep[k[1:] - 1]
        wit[:-1, 1] = rep[k[:-1]]
        return labels, wit, np.zeros(G + 1, dtype=bool)
    if kind == "runs":
        g, G = _groups(X[:, 0])
        rep = np.zeros(G, dtype=np.int64)
        rep[g] = np.arange(Nt)
        a, b = np.triu_indices(G + 1, 1)                                  # runs [a, b) of groups, 0 ≤ a < b ≤ G
        inside = (g[None, :] >= a[:, None]) & (g[None, :] < b[:, None])
        inside = np.concatenate([np.zeros((1, Nt), dtype=bool), inside])  # and the empty run
        first = 0 if _gamma(d, 0, 1) >= 0 else 1                          # the target whose basin is an interval
        labels = np.where(inside, first, 1 - first).astype(np.int8)
        wit = np.full((a.size + 1, 4), -1, dtype=np.int64)
        wit[1:, 0] = rep[a]
        wit[1:, 1] = rep[b - 1]
        wit[1:, 2] = np.where(a > 0, rep[np.maximum(a - 1, 0)], -1)
        wit[1:, 3] = np.where(b < G, rep[np.minimum(b, G - 1)], -1)
        full = np.zeros(a.size + 1, dtype=bool)
        full[0] = True
        return labels, wit, full
    if kind == "vertices":
        dq = 0.5 * np.einsum("ni,ik,nk->n", X, d.Gamma0[0] - d.Gamma0[1], X)
        labels = _vertex_labelings(X, dq)
        return labels, np.full((labels.shape[0], 4), -1, dtype=np.int64), np.ones(labels.shape[0], dtype=bool)
    if kind == "all":
        labels = np.array(list(itertools.product(range(l), repeat=Nt)), dtype=np.int8).reshape(-1, Nt)
        return labels, np.full((labels.shape[0], 4), -1, dtype=np.int64), np.ones(labels.shape[0], dtype=bool)
    raise ValueError(f"unknown labeling kind {kind!r}")


class _Screen:
    """Per count vector: x̂ = u + U s and the reduced cost coefficients β = βu + βU s,
    δ = δu + δL·s + sᵀδQ s (δ without the term ½Qd|x̂|², common to every target)."""

    def __init__(self, game, st, count_vectors: np.ndarray):
        K, n, l, Tn = game.steps, game.n, game.l, game.n_types
        Kn, D = K * n, (K + 1) * n
        Qd, N = game.q * game.dt, float(st.counts.sum())
        p = Tn * l * n
        data = game._data
        C = count_vectors.shape[0]
        # the sums' columns of the right-hand side: (1/N) Φ_j^θ(t) e_a, independent of n
        E = np.zeros((D, Tn, l, n))
        for th, d in enumerate(data):
            E[:, th] = np.transpose(d.Phi, (1, 2, 0, 3)).reshape(D, l, n) / N
        E = E.reshape(D, p)
        o0 = np.stack([d.o0.reshape(l, D) for d in data])               # (T, l, D)
        self.bu = np.empty((C, Tn, l, n))
        self.bU = np.empty((C, Tn, l, n, p))
        self.du = np.empty((C, Tn, l))
        self.dL = np.empty((C, Tn, l, p))
        self.dQ = np.empty((C, Tn, l, p, p))
        Om = np.stack([grp.Omap for d in data for grp in d.groups]).reshape(-1, D * Kn)
        member = np.zeros((Tn, l, Om.shape[0]))                             # (θ, j) → its group's row of Om
        row = 0
        for th, d in enumerate(data):
            for gi in range(len(d.groups)):
                member[th, d.group_of == gi, row] = 1.0
                row += 1
        # I − L depends on the counts per (type, group) only: one inverse per distinct signature
        usig, sid = np.unique(np.einsum("ctj,tjg->cg", count_vectors, member), axis=0, return_inverse=True)
        sid = sid.ravel()
        r = np.einsum("ctj,tjd->cd", count_vectors, o0) / N
        u = np.empty((C, D))
        U = np.empty((C, D, p))
        diag = np.arange(D)
        order = np.argsort(sid, kind="stable")
        bounds = np.searchsorted(sid[order], np.arange(usig.shape[0] + 1))
        chunk = max(1, int(4e6 // (D * D)))
        for c0 in range(0, usig.shape[0], chunk):
            sg = usig[c0:c0 + chunk]
            Mat = np.zeros((sg.shape[0], D, D))
            Mat[:, :, :Kn] = -((sg / N) @ Om).reshape(-1, D, Kn)
            Mat[:, diag, diag] += 1.0
            Minv = np.linalg.inv(Mat)
            MinvE = Minv @ E
            for k in range(sg.shape[0]):          # loop over signatures (≤ Π_θ (N_θ + 1) for l = 2)
                mem = order[bounds[c0 + k]:bounds[c0 + k + 1]]
                u[mem] = r[mem] @ Minv[k].T
                U[mem] = MinvE[k]
        chunk = max(1, int(4e6 // (Kn * max(p, 1))))
        for c0 in range(0, C, chunk):
            ua, Ua = u[c0:c0 + chunk, :Kn], U[c0:c0 + chunk, :Kn]           # active part x̂_{0..K−1}
            sl = slice(c0, c0 + ua.shape[0])
            for th, d in enumerate(data):
                o0a = d.o0[:, :K].reshape(l, Kn)
                for gi, grp in enumerate(d.groups):
                    js = np.flatnonzero(d.group_of == gi)
                    Oa = grp.Omap[:Kn]
                    Ou = ua @ Oa.T                                          # (c, Kn) Oa u
                    OU = np.matmul(Oa, Ua)                                  # (c, Kn, p) Oa U
                    bu = ua @ grp.Bx.T                                      # (c, n)
                    bU = np.matmul(grp.Bx, Ua)                              # (c, n, p)
                    quad_u = np.einsum("ck,ck->c", ua, Ou)
                    lin_q = (np.matmul(ua[:, None, :], OU) + np.matmul(Ou[:, None, :], Ua))[:, 0]  # uᵀ(Oa + Oaᵀ)U
                    Q = np.matmul(np.swapaxes(Ua, 1, 2), OU)
                    Q = -0.25 * Qd * (Q + np.swapaxes(Q, 1, 2))
                    for j in js:
                        self.bu[sl, th, j] = d.beta00[j] + bu
                        self.bU[sl, th, j] = bU
                        self.du[sl, th, j] = d.delta00[j] - Qd * ua @ o0a[j] - 0.5 * Qd * quad_u
                        self.dL[sl, th, j] = -Qd * (o0a[j] @ Ua) - 0.5 * Qd * lin_q
                        self.dQ[sl, th, j] = Q


def consistent_assignments(game, st, plan: SearchPlan):
    """All assignments c with choices(x̂(c)) = c among the plan's candidates (module docstring).

    Returns:
        (found, screened): found is a list of (x̂ flattened, residual |G_p(x̂) − x̂|_∞, (N,) labels),
        screened the number of candidates that passed the screen (before exact verification).
    """
    l, n, Tn = game.l, game.n, game.n_types
    live = sorted((th for th in range(Tn) if plan.kinds[th] != "empty"),          # witness-checked types first
                  key=lambda th: plan.kinds[th] in ("vertices", "all"))
    labs, wits, fulls, sums, cids, ucnt = {}, {}, {}, {}, {}, {}
    for th in live:
        L, W, F = _labelings(game, st, th, plan.kinds[th])
        X = st.X0[st.sel[th]]
        onehot = (L[:, :, None] == np.arange(l)).astype(float)             # (P, N_θ, l)
        labs[th], wits[th], fulls[th] = L, W, F
        sums[th] = np.einsum("pij,ia->pja", onehot, X)                    # (P, l, n)
        u, inv = np.unique(onehot.sum(axis=1), axis=0, return_inverse=True)
        ucnt[th], cids[th] = u, inv.ravel()
    dims = [ucnt[th].shape[0] for th in live]
    grid = np.indices(dims).reshape(len(live), -1).T                      # every joint count vector
    count_vectors = np.zeros((grid.shape[0], Tn, l))
    for k, th in enumerate(live):
        count_vectors[:, th] = ucnt[th][grid[:, k]]
    scr = _Screen(game, st, count_vectors)
    p = Tn * l * n
    Xs = {th: st.X0[st.sel[th]] for th in live}
    quads = {th: 0.5 * np.einsum("ni,jik,nk->nj", Xs[th], game._data[th].Gamma0, Xs[th]) for th in live}
    sizes = [labs[th].shape[0] for th in live]
    total = prod(sizes)
    Nall = int(st.counts.sum())
    chunk = max(1, _CHUNK // max(1, p * p * l * len(live)))
    survivors = []
    for start in range(0, total, chunk):
        flat = np.arange(start, min(total, start + chunk))
        idx = np.unravel_index(flat, sizes)
        cid = np.ravel_multi_index(tuple(cids[th][idx[k]] for k, th in enumerate(live)), dims)
        s = np.zeros((flat.size, Tn, l, n))
        for k, th in enumerate(live):
            s[:, th] = sums[th][idx[k]]
        s = s.reshape(-1, p)
        sub = np.arange(flat.size)        # candidates still standing; one type at a time
        for k, th in enumerate(live):
            c, sv, li = cid[sub], s[sub], idx[k][sub]
            beta = scr.bu[c, th] + np.einsum("bjap,bp->bja", scr.bU[c, th], sv)
            delta = scr.du[c, th] + np.einsum("bjp,bp->bj", scr.dL[c, th] + np.einsum("bjpq,bq->bjp",
                                                                                     scr.dQ[c, th], sv), sv)
            ok = np.ones(sub.size, dtype=bool)
            full = fulls[th][li]
            part = np.flatnonzero(~full)
            if part.size:                 # witnesses only
                w = wits[th][li[part]]                                    # (b, 4)
                wc = np.maximum(w, 0)
                V = (quads[th][wc] + np.einsum("bja,bwa->bwj", beta[part], Xs[th][wc])
                     + delta[part, None, :])
                own = np.take_along_axis(V, labs[th][li[part][:, None], wc][..., None].astype(np.intp), axis=2)[..., 0]
                margin = _SCREEN_RTOL * (1.0 + np.max(np.abs(V), axis=2))
                ok[part] = np.all((own <= V.min(axis=2) + margin) | (w < 0), axis=1)
            part = np.flatnonzero(full)
            for c0 in range(0, part.size, max(1, _CHUNK // max(1, Xs[th].shape[0] * l))):
                pp = part[c0:c0 + _CHUNK // max(1, Xs[th].shape[0] * l)]
                V = quads[th][None] + np.einsum("bja,ia->bij", beta[pp], Xs[th]) + delta[pp, None, :]
                own = np.take_along_axis(V, labs[th][li[pp]][:, :, None].astype(np.intp), axis=2)[..., 0]
                margin = _SCREEN_RTOL * (1.0 + np.max(np.abs(V), axis=(1, 2)))
                ok[pp] = np.all(own <= V.min(axis=2) + margin[:, None], axis=1)
            sub = sub[ok]
            if not sub.size:
                break
        for b in sub:
            survivors.append(tuple(int(idx[k][b]) for k in range(len(live))))
    found = []
    for combo in survivors:
        ch = np.empty(Nall, dtype=np.int64)
        for k, th in enumerate(live):
            ch[st.sel[th]] = labs[th][combo[k]]
        P, m1 = st.stats_from_choices(ch)
        x = st.solve_given(P, m1)
        coef, _ = game._coefficients(x)
        if not np.array_equal(st.choices(coef), ch):
            continue
        Gx, _ = st.G(x)
        found.append((x, float(np.max(np.abs(Gx - x))), ch))
    return found, len(survivors)
