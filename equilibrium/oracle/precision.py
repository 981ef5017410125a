"""Loss-of-precision detection for the oracle (the numerical-validity policy of docs/numerics.md).

Two checks, both cheap, both raising :class:`PrecisionWarning` with the reason:

* **Growth of the dynamics** (a priori, once per game): the open-loop transition over the horizon
  Φ = e^{A T} = Ad^K. When ‖Φ‖₂ exceeds :data:`GROWTH_LIMIT` the states, hence the costs, grow by
  ‖Φ‖ and ‖Φ‖² while the quantities that decide ε (the target choice, the best-response gain) stay
  of the order of the controllable part; in float64 every cost difference then carries a rounding
  error of about 1e-16·‖Φ‖² relative to the target-scale costs. Examples: an uncontrollable
  unstable mode (the uncontrolled coordinate grows like e^{λT} and no control can shrink it), or one
  step of an unstable system over a long horizon (Ad x + Bd u cancels numbers of size ‖Ad‖).
* **Consistency of the result** (a posteriori, per evaluation): ``equilibrium_cost`` is computed by
  ``Game.cost`` of the joint trajectory and ``best_response_cost + eps`` by the Riccati sweep; both
  are the same number mathematically. A discrepancy above :data:`CONSISTENCY_RTOL` relative to the
  costs means the two computations disagree beyond rounding (observed on the validity grid of
  tests/hardening/test_numerics_grid.py: at most 4e-9 inside the supported range).
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.linalg import expm

GROWTH_LIMIT = 1e8
"""Largest supported ‖e^{A T}‖₂ (T·λ_max(A) ≲ 18): beyond it the costs carry ‖Φ‖² times the
rounding error of the target-scale quantities (module docstring)."""

CONSISTENCY_RTOL = 1e-7
"""Largest accepted |equilibrium_cost − best_response_cost − eps| relative to the costs. Both sides
round terms of size M|p_j|² (the terminal cost and δ_K = M/2 |p_j|²), so in the supported range
(M |p_j|² ≤ 1e8 · cost) the discrepancy stays below ~1e-8 of the costs."""


class PrecisionWarning(UserWarning):
    """A result of the oracle may have lost precision (the reason is in the message)."""


def transition_growth(A: np.ndarray, T: float) -> float:
    """‖e^{A T}‖₂, the open-loop amplification of the states over the horizon (A (n, n) or (types, n, n))."""
    A = np.asarray(A, dtype=float)
    mats = A if A.ndim == 3 else A[None]
    out = 0.0
    for a in mats:  # loop over types
        with np.errstate(over="ignore", invalid="ignore"):
            phi = expm(a * T)
        g = float(np.linalg.norm(phi, 2)) if np.all(np.isfinite(phi)) else np.inf
        out = max(out, g)
    return out


def warn_if_growth(game, stacklevel: int = 4) -> float:
    """:class:`PrecisionWarning` if ‖e^{A T}‖₂ > :data:`GROWTH_LIMIT` (per type for a NonuniformGame)."""
    g = transition_growth(game.A, game.T)
    if g > GROWTH_LIMIT:
        digits = 2 * np.log10(g) if np.isfinite(g) else np.inf
        warnings.warn(
            f"loss of precision: the open-loop transition over the horizon has ‖e^(A T)‖ = {g:.3g} > {GROWTH_LIMIT:g} "
            f"(T = {game.T:g}); states grow by {g:.2g} and costs by {g * g:.2g}, so costs, target choices and eps "
            f"may have lost up to {digits:.0f} of float64's 16 digits (supported range and remedies: docs/numerics.md)",
            PrecisionWarning, stacklevel=stacklevel)
    return g


def warn_if_inconsistent(eps: np.ndarray, equilibrium_cost: np.ndarray, best_response_cost: np.ndarray,
                         stacklevel: int = 4) -> None:
    """:class:`PrecisionWarning` if equilibrium_cost ≠ best_response_cost + eps beyond rounding."""
    J, B, e = (np.asarray(a, dtype=float) for a in (equilibrium_cost, best_response_cost, eps))
    ok = np.isfinite(J)
    if not ok.any():
        return
    scale = np.maximum(np.abs(J[ok]), np.abs(B[ok]))
    gap = np.abs(J[ok] - B[ok] - e[ok])
    bad = gap > CONSISTENCY_RTOL * scale + 1e-300
    if bad.any():
        i = int(np.argmax(gap / np.maximum(scale, 1e-300)))
        warnings.warn(
            f"loss of precision: equilibrium_cost − best_response_cost − eps = {gap[i]:.3g} for {int(bad.sum())} "
            f"agent(s), relative {gap[i] / scale[i]:.2g} of the costs (> {CONSISTENCY_RTOL:g}): the cost and the "
            "Riccati sweep disagree beyond rounding; eps is not reliable here (docs/numerics.md)",
            PrecisionWarning, stacklevel=stacklevel)
