"""Exhaustive finite-population search with quadric basins (equilibrium.nonuniform_exhaustive).

Independent reference: every one of the lᴺ assignments is tried. For each, the mean path is solved
from the agents' LQ tracking problems written as quadratic programs in the stacked controls
(x = F x0 + G u, no Riccati recursion, no closed-form offsets), and the assignment is kept iff every
agent's cheapest target at that path, by the QP's optimal cost, is its own (ties to the lowest index).
"""

import itertools

import numpy as np
import pytest

from equilibrium import AgentType, Empirical, Gaussian, NonuniformGame
from equilibrium.nonuniform_exhaustive import plan_search
from equilibrium.nonuniform_solver import make_statistics


# ---------------------------------------------------------------------------------------------
# the independent brute force
# ---------------------------------------------------------------------------------------------
def _qp_maps(Ad, Bd, Qd, Rd, M, p, K):
    """The optimal trajectory tracking x̂ is x = A0 x0 + Bm x̂ + c, its cost a quadratic (by QP)."""
    n, m = Bd.shape
    D = (K + 1) * n
    F = np.zeros((D, n))
    G = np.zeros((D, K * m))
    P = np.eye(n)
    for k in range(K + 1):
        F[k * n:(k + 1) * n] = P
        P = Ad @ P
        for s in range(k):
            G[k * n:(k + 1) * n, s * m:(s + 1) * m] = np.linalg.matrix_power(Ad, k - 1 - s) @ Bd
    W = np.diag(np.concatenate([np.full(K * n, Qd), np.full(n, M)]))
    H = Rd * np.eye(K * m) + G.T @ W @ G
    Hi = np.linalg.solve(H, G.T @ W)                         # u = −Hi (F x0 − ref), ref = (x̂_0..K−1, p)
    sel = np.diag(np.concatenate([np.ones(K * n), np.zeros(n)]))
    pr = np.concatenate([np.zeros(K * n), p])
    return dict(F=F, G=G, W=W, Hi=Hi, sel=sel, pr=pr, Rd=Rd,
                A0=(np.eye(D) - G @ Hi) @ F, Bm=G @ Hi @ sel, c=G @ Hi @ pr)


def _qp_cost(mp, x0, xh):
    """(A, B) optimal costs of B initial states x0 (B, n) tracking A paths xh (A, D)."""
    ref = xh @ mp["sel"].T + mp["pr"]                                   # (A, D)
    e = x0 @ mp["F"].T                                                  # (B, D)
    u = -(e[None] - ref[:, None]) @ mp["Hi"].T                          # (A, B, Km)
    d = e[None] + u @ mp["G"].T - ref[:, None]
    return 0.5 * mp["Rd"] * np.sum(u * u, axis=2) + 0.5 * np.einsum("abi,ij,abj->ab", d, mp["W"], d)


def brute_force(game, X0, types):
    """Mean paths (E, K+1, n) of all assignments c ∈ {0..l−1}^N that reproduce themselves."""
    K, n, l, N = game.steps, game.n, game.l, X0.shape[0]
    Qd, Rd = game.q * game.dt, game.r * game.dt
    maps = {(th, j): _qp_maps(game.Ad[th], game.Bd[th], Qd, Rd, game.M[th, j], game.targets[j], K)
            for th in range(game.n_types) for j in range(l)}
    C = np.array(list(itertools.product(range(l), repeat=N)))          # (A, N)
    D = (K + 1) * n
    Mat = np.broadcast_to(np.eye(D), (C.shape[0], D, D)).copy()
    rhs = np.zeros((C.shape[0], D))
    for i in range(N):
        for j in range(l):
            mp = maps[(types[i], j)]
            on = C[:, i] == j
            Mat[on] -= mp["Bm"] / N
            rhs[on] += (mp["A0"] @ X0[i] + mp["c"]) / N
    xh = np.linalg.solve(Mat, rhs[..., None])[..., 0]
    cost = np.empty((C.shape[0], N, l))
    for i in range(N):
        for j in range(l):
            cost[:, i, j] = _qp_cost(maps[(types[i], j)], X0[i:i + 1], xh)[:, 0]
    ok = np.all(np.argmin(cost, axis=2) == C, axis=1)
    return xh[ok].reshape(-1, K + 1, n)


def _match(paths, eqs):
    """Bijection between brute-force paths and returned equilibria, by mean path to 1e-8 relative."""
    assert len(eqs) == len(paths)
    used = set()
    for e in eqs:
        d = [np.max(np.abs(e.mean_path - p)) / max(1.0, np.max(np.abs(p))) for p in paths]
        k = int(np.argmin(d))
        assert d[k] <= 1e-8 and k not in used
        used.add(k)


# ---------------------------------------------------------------------------------------------
# random two-type games with quadric basins
# ---------------------------------------------------------------------------------------------
def _instance(seed):
    """Seeds 0–13: the scalar binary set-up (A = 0, B = 1, p = ∓1, r = T = 1) with 30% left-leaning
    agents M = (0.5, 20) and M = (20, 8) or (20, 20) for the others, q ∈ [2, 6], N = 10. Seeds
    14–21: random scalar dynamics and weights, l = 2, N ≤ 10. Seeds 22–25: n = 2 (every labeling
    enumerated). Seeds 26–33: l = 3, N ≤ 8. Seeds 34, 35: seeds 2 and 27 with every agent of one
    type (the other type has no agents). Seeds 36–65: close targets and spread-out states, where
    the quadric basins are interior intervals: equilibria that no threshold split reproduces."""
    if seed >= 36:
        rng = np.random.default_rng(2000 + seed)
        types = [AgentType(A=[[rng.normal(0.0, 0.5)]], B=[[1.0]], M=list(rng.uniform(0.2, 30.0, 2)))
                 for _ in range(2)]
        game = NonuniformGame(types, rng.uniform(-0.5, 0.5, (2, 1)), q=rng.uniform(1.0, 6.0),
                              r=rng.uniform(0.3, 2.0), T=1.0, steps=10)
        return game, rng.normal(0.0, rng.uniform(2.0, 3.0), (10, 1)), rng.integers(0, 2, 10)
    if seed >= 34:
        game, X0, a = _instance(2 if seed == 34 else 27)
        return game, X0, np.full_like(a, seed - 34)
    rng = np.random.default_rng(1000 + seed)
    steps = 10
    if seed < 14:
        types = [AgentType(A=[[0.0]], B=[[1.0]], M=[0.5, 20.0], weight=0.3),
                 AgentType(A=[[0.0]], B=[[1.0]], M=[20.0, 20.0 if seed % 2 else 8.0], weight=0.7)]
        game = NonuniformGame(types, [[-1.0], [1.0]], q=rng.uniform(2.0, 6.0), r=1.0, T=1.0, steps=steps)
        X0 = rng.normal(0.1, 0.5, (10, 1))
        a = (rng.random(10) < 0.3).astype(int)
        return game, X0, a
    if seed < 26:
        n = 1 if seed < 22 else 2
        l, N = 2, int(rng.integers(6, 11)) if n == 1 else 8
    else:
        n, l, N = 1, 3, int(rng.integers(6, 9))
    types = [AgentType(A=0.5 * rng.standard_normal((n, n)), B=np.eye(n), M=list(rng.uniform(0.5, 20.0, l)))
             for _ in range(2)]
    targets = rng.uniform(-2.0, 2.0, (l, n))
    game = NonuniformGame(types, targets, q=rng.uniform(1.0, 6.0), r=rng.uniform(0.5, 2.0), T=1.0, steps=steps)
    X0 = rng.normal(0.0, 0.8, (N, n))
    return game, X0, rng.integers(0, 2, N)


@pytest.fixture(scope="module")
def instances():
    out = []
    for seed in range(66):
        game, X0, a = _instance(seed)
        eqs = game.fixed_points(Empirical(X0), agent_types=a, allow_empty=True)
        out.append((seed, game, X0, a, eqs, brute_force(game, X0, a)))
    return out


def test_exhaustive_search_returns_exactly_the_brute_force_equilibria(instances):
    for seed, game, X0, a, eqs, paths in instances:
        assert not all(game.halfspace_type(th) for th in range(game.n_types)), seed
        assert eqs.complete is True and eqs.coverage is None, seed
        assert eqs.method.startswith("exhaustive lifted-partition enumeration"), seed
        _match(paths, eqs)
        for e in eqs:   # the reported counts are the agents' best responses to the path
            ch = e.choice(X0, agent_types=a)
            for th in range(game.n_types):
                assert np.array_equal(np.bincount(ch[a == th], minlength=game.l), e.counts_by_type[th])
            assert e.residual <= 1e-10 * max(1.0, float(np.max(np.abs(e.mean_path))))
    counts = [len(eqs) for *_, eqs, _ in instances]
    assert sum(counts) >= 60
    binary = counts[:14]
    assert sum(3 <= c <= 7 for c in binary) >= 5, binary        # multiplicity in the binary set-up
    assert any(c >= 2 for c in counts[26:34]), counts[26:34]    # and with three targets
    interior = 0   # equilibria in which some type's target-1 set is not a threshold split of its sorted x
    for _seed, _game, X0, a, eqs, _ in instances[36:]:
        for e in eqs:
            ch = e.choice(X0, agent_types=a)
            runs = [np.sum(np.diff(ch[a == th][np.argsort(X0[a == th, 0])]) != 0) for th in range(2)]
            interior += max(runs) >= 2
    assert interior >= 3


def test_the_multi_start_search_misses_some_and_says_it_is_not_complete(instances):
    missed = 0
    for _seed, game, X0, a, eqs, _paths in instances[:14]:
        ms = game.fixed_points(Empirical(X0), agent_types=a, allow_empty=True, exhaustive=False)
        assert ms.complete is False and "not certified complete (exhaustive=False)" in ms.message
        cov = ms.coverage
        assert len(cov.hits) == len(ms) and sum(cov.hits) == cov.n_reached <= cov.n_starts
        f1 = sum(h == 1 for h in cov.hits)
        assert cov.missed_probability == (f1 / cov.n_reached if cov.n_reached else 1.0)
        full = [e.mean_path for e in eqs]
        for e in ms:   # what it finds is among the exhaustive answer
            assert min(np.max(np.abs(e.mean_path - p)) for p in full) <= 1e-8 * np.max(np.abs(e.mean_path))
        missed += len(eqs) - len(ms)
    assert missed >= 1


def test_labelings_are_every_partition_a_path_can_produce():
    """Runs of sorted x (quadric, n = 1) and prefixes of the projected score (half-space type):
    random paths' choices always fall among the enumerated labelings."""
    from equilibrium.nonuniform_exhaustive import _labelings

    rng = np.random.default_rng(7)
    types = [AgentType(A=[[0.0]], B=[[1.0]], M=[0.5, 20.0]), AgentType(A=[[0.3]], B=[[1.0]], M=[6.0, 2.0]),
             AgentType(A=[[0.0]], B=[[1.0]], M=4.0)]
    game = NonuniformGame(types, [[-1.0], [1.0]], q=3.0, steps=12)
    X0 = np.round(rng.normal(0.0, 1.0, (40, 1)), 1)          # rounded: equal states occur
    a = np.arange(40) % 3
    st = make_statistics(game, Empirical(X0), agent_types=a)
    plan = plan_search(game, st)
    assert plan.kinds == ("runs", "runs", "prefixes")
    for th in range(3):
        labels, _, _ = _labelings(game, st, th, plan.kinds[th])
        assert len({r.tobytes() for r in labels}) == labels.shape[0]          # no duplicates
        known = {r.tobytes() for r in labels}
        for _ in range(300):
            path = rng.normal(0.0, 3.0) * np.ones((13, 1)) + rng.normal(0.0, 2.0, (13, 1))
            ch = game.cost_to_go(X0, path, agent_types=a).argmin(axis=1)[a == th].astype(np.int8)
            assert ch.tobytes() in known


def test_lifted_cells_in_two_dimensions_hold_every_partition_a_path_can_produce():
    """n = 2 quadric type: the vertex enumeration of the lifted arrangement, with repeated states and
    three collinear states (a degenerate vertex); random paths' choices are always enumerated."""
    from equilibrium.nonuniform_exhaustive import _labelings

    rng = np.random.default_rng(8)
    eye = np.eye(2)
    types = [AgentType(A=[[0.0, 1.0], [0.0, 0.0]], B=eye, M=[1.0, 9.0]), AgentType(A=eye, B=eye, M=3.0)]
    game = NonuniformGame(types, [[-1.0, 0.0], [1.0, 0.5]], q=2.0, steps=8)
    X0 = rng.normal(0.0, 1.0, (24, 2))
    X0[1] = X0[0]
    X0[2] = 0.5 * (X0[3] + X0[4])
    a = np.zeros(24, dtype=int)
    a[18:] = 1
    st = make_statistics(game, Empirical(X0), agent_types=a)
    plan = plan_search(game, st)
    assert plan.kinds == ("vertices", "prefixes")
    labels, _, _ = _labelings(game, st, 0, "vertices")
    known = {r.tobytes() for r in labels}
    assert len(known) == labels.shape[0] <= plan.sizes[0]
    hit = set()
    for _ in range(2000):
        path = rng.normal(0.0, 2.0, (1, 2)) + rng.normal(0.0, 2.0, (9, 2)) * rng.uniform(0.0, 1.0)
        ch = game.cost_to_go(X0, path, agent_types=a).argmin(axis=1)[a == 0].astype(np.int8)
        assert ch.tobytes() in known
        hit.add(ch.tobytes())
    assert len(hit) >= 20


# ---------------------------------------------------------------------------------------------
# the complete flag and the choice of search
# ---------------------------------------------------------------------------------------------
def test_complete_is_true_exactly_when_the_search_is_exhaustive():
    game, X0, a = _instance(3)
    pop = Empirical(X0)
    assert game.fixed_points(pop, agent_types=a).complete is True
    small = game.fixed_points(pop, agent_types=a, max_lattice=10, allow_empty=True)
    assert small.complete is False and small.method.startswith("best-response")
    assert "candidate assignments > max_lattice = 10" in small.message and small.coverage.n_starts > 0
    with pytest.raises(ValueError, match="more than max_lattice = 10"):
        game.fixed_points(pop, agent_types=a, max_lattice=10, exhaustive=True)
    # half-space types: the count enumeration, complete
    half = NonuniformGame([AgentType(A=[[0.0]], B=[[1.0]], M=20.0), AgentType(A=[[0.2]], B=[[1.0]], M=5.0)],
                          [[-1.0], [1.0]], q=3.0, steps=10)
    e = half.fixed_points(pop, agent_types=a, allow_empty=True)
    assert e.complete is True and e.method.startswith("exhaustive count enumeration")
    assert half.fixed_points(pop, agent_types=a, exhaustive=False, allow_empty=True).complete is False
    # Gaussian populations: multi-start Newton, never complete
    g = game.fixed_points(Gaussian([0.1], [[0.25]]))
    assert g.complete is False and g.coverage.n_reached >= len(g) >= 1
    assert "not certified complete (no certified search for Gaussian" in g.message
    with pytest.raises(ValueError, match="exhaustive=True is for Empirical populations"):
        game.fixed_points(Gaussian([0.1], [[0.25]]), exhaustive=True)


def test_a_degenerate_lifted_arrangement_falls_back_and_says_so():
    """States on a circle with an isotropic quadric type: their lifted points are coplanar, one vertex
    carries 20 hyperplanes, beyond the vertex enumeration (2^20 labelings)."""
    from equilibrium.nonuniform_exhaustive import DegenerateArrangement

    eye = np.eye(2)
    types = [AgentType(A=np.zeros((2, 2)), B=eye, M=[1.0, 9.0]), AgentType(A=eye, B=eye, M=3.0)]
    game = NonuniformGame(types, [[-1.0, 0.0], [1.0, 0.5]], q=2.0, steps=6)
    ang = np.linspace(0.0, 2.0 * np.pi, 20, endpoint=False)
    X0 = np.concatenate([np.stack([np.cos(ang), np.sin(ang)], axis=1), [[0.1, 0.2], [0.3, -0.1], [2.0, 1.0]]])
    a = np.array([0] * 21 + [1, 1])
    st = make_statistics(game, Empirical(X0), agent_types=a)
    assert plan_search(game, st).kinds == ("vertices", "prefixes")
    eqs = game.fixed_points(Empirical(X0), agent_types=a, allow_empty=True)
    assert eqs.complete is False and eqs.method.startswith("best-response")
    assert "too degenerate for the vertex enumeration" in eqs.message
    with pytest.raises(DegenerateArrangement, match="20 lifted states lie on one hyperplane"):
        game.fixed_points(Empirical(X0), agent_types=a, exhaustive=True)
