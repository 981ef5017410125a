"""Argument validation shared by the public constructors.

Every check raises ``ValueError`` (or ``TypeError`` for a wrong kind of object) whose message
names the argument, what was expected and what was given.
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping

import numpy as np

MAX_MAGNITUDE = 1e100
"""Largest magnitude accepted for a state, a control or a path entry (docs/numerics.md): the costs
square these values and weight them, so larger entries overflow float64 (≈ 1.8e308) to inf."""


def as_float_array(value, name: str, ndim: int | None = None, *, bounded: bool = False) -> np.ndarray:
    """Return ``value`` as a finite float64 array, checking its number of dimensions.

    ``bounded``: also require every entry to have magnitude at most :data:`MAX_MAGNITUDE` (states,
    controls and paths, whose squares enter the costs).
    """
    arr = _to_float(value, name)
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"{name} must be {ndim}-dimensional, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf), got {_show(arr)}")
    if bounded:
        check_magnitude(arr, name)
    arr.setflags(write=False)
    return arr


def check_magnitude(arr: np.ndarray, name: str) -> None:
    """ValueError naming ``name`` if an entry of the finite array exceeds :data:`MAX_MAGNITUDE`."""
    big = float(np.max(np.abs(arr), initial=0.0))
    if big > MAX_MAGNITUDE:
        raise ValueError(f"{name} must have entries of magnitude <= {MAX_MAGNITUDE:g} (their squared costs "
                         f"would overflow float64), got an entry of magnitude {big:.3g}")


def as_float_view(value, name: str, ndim: int) -> np.ndarray:
    """``value`` as a float64 array without a copy when it already is one (hot paths: one step of the
    dynamics), finite and of magnitude at most :data:`MAX_MAGNITUDE`; the same errors as
    :func:`as_float_array` with ``bounded=True``, in two reductions (min and max) and no temporary."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be an array of real numbers, got {type(value).__name__}") from exc
    if arr.dtype != np.float64:
        arr = _to_float(arr, name)
    if arr.ndim != ndim:
        raise ValueError(f"{name} must be {ndim}-dimensional, got shape {arr.shape}")
    if arr.size and not (-MAX_MAGNITUDE <= arr.min() and arr.max() <= MAX_MAGNITUDE):  # NaN fails both
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite (no NaN or inf), got {_show(arr)}")
        check_magnitude(arr, name)
    return arr


def _to_float(value, name: str) -> np.ndarray:
    """``value`` as a new float64 array; a TypeError naming ``name`` if it is not an array of real
    numbers (complex, strings, None, ragged nesting), never a silent cast."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be an array of real numbers, got {type(value).__name__}") from exc
    if arr.dtype.kind not in "biuf":
        what = "complex" if arr.dtype.kind == "c" else f"dtype {arr.dtype}"
        raise TypeError(f"{name} must be an array of real numbers, got {type(value).__name__} ({what})")
    return np.array(arr, dtype=np.float64)


def as_states(value, name: str, n: int) -> np.ndarray:
    """(N, n) finite states of magnitude at most :data:`MAX_MAGNITUDE`."""
    X = as_float_array(value, name, ndim=2, bounded=True)
    if X.shape[1] != n:
        raise ValueError(f"{name} must have shape (N, {n}), got {X.shape}")
    return X


def as_seed(seed) -> int | None:
    """A reset seed: None or an integer >= 0 (the Gymnasium / numpy SeedSequence convention)."""
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise TypeError(f"seed must be None or an integer >= 0, got {seed!r} ({type(seed).__name__})")
    if seed < 0:
        raise ValueError(f"seed must be None or an integer >= 0, got {seed!r}")
    return int(seed)


def as_options(options) -> dict:
    """Reset options: None (no options) or a mapping of option names to values."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise TypeError(f"options must be None or a dict of reset options (e.g. {{'X0': X0}}), got "
                        f"{type(options).__name__} {options!r:.60}")
    return dict(options)


def as_size(value, name: str = "size") -> int:
    """A number of draws or agents: an integer >= 0 (2.7 is refused, never truncated)."""
    return as_scalar(value, name, low=0, integer=True)


def as_index(value, name: str, size: int) -> int:
    """One integer index in [0, size) (a negative index is refused, never wrapped around)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer in [0, {size}), got {value!r} ({type(value).__name__})")
    if not 0 <= value < size:
        raise ValueError(f"{name} must be an integer in [0, {size}), got {value!r}")
    return int(value)


def as_choice(value, N: int, l: int, name: str = "choice") -> np.ndarray:
    """(N,) target indices in [0, l); a single index applies to every agent."""
    arr = np.asarray(value)
    if arr.dtype.kind not in "iu":
        raise TypeError(f"{name} must hold integer target indices in [0, {l}), got dtype {arr.dtype}")
    if arr.ndim == 0:
        arr = np.full(N, arr, dtype=np.int64)
    if arr.shape != (N,):
        raise ValueError(f"{name} must have shape ({N},) (one target index per agent) or be one index, "
                         f"got shape {arr.shape}")
    if arr.size and (arr.min() < 0 or arr.max() >= l):
        raise ValueError(f"{name} must hold target indices in [0, {l}), got values in [{arr.min()}, {arr.max()}]")
    return arr.astype(np.int64, copy=False)


def as_split(value, l: int, name: str = "split", tol: float = 1e-9) -> np.ndarray:
    """(l,) a point of the simplex: non-negative fractions summing to 1 (within ``tol``)."""
    lam = as_float_array(value, name, ndim=1)
    if lam.shape != (l,):
        raise ValueError(f"{name} must have shape ({l},), got {lam.shape}")
    if np.any(lam < -tol) or abs(float(lam.sum()) - 1.0) > tol:
        raise ValueError(f"{name} must be non-negative and sum to 1 (a point of the simplex), got {_show(lam)}")
    return lam


def check_distinct_rows(points: np.ndarray, name: str) -> None:
    """ValueError if two rows of ``points`` coincide (duplicate targets make the basins overlap)."""
    uniq = np.unique(points, axis=0)
    if uniq.shape[0] != points.shape[0]:
        _, inv, counts = np.unique(points, axis=0, return_inverse=True, return_counts=True)
        dup = np.flatnonzero(counts[inv.ravel()] > 1)
        raise ValueError(f"{name} must be distinct points, got equal rows {dup.tolist()}: {_show(points[dup[0]])}")


def as_matrix(value, name: str, shape: tuple[int | None, int | None] = (None, None)) -> np.ndarray:
    """Return a finite 2-D float array; a scalar becomes a 1×1 matrix."""
    arr = _to_float(value, name)
    arr = as_float_array(arr.reshape(1, 1) if arr.ndim == 0 else arr, name, ndim=2)
    for axis, want in enumerate(shape):
        if want is not None and arr.shape[axis] != want:
            raise ValueError(f"{name} must have shape {_shape_str(shape)}, got {arr.shape}")
    return arr


def as_vector(value, name: str, size: int | None = None, *, bounded: bool = False) -> np.ndarray:
    arr = _to_float(value, name)
    arr = as_float_array(np.atleast_1d(arr) if arr.ndim == 0 else arr, name, ndim=1, bounded=bounded)
    if size is not None and arr.shape[0] != size:
        raise ValueError(f"{name} must have shape ({size},), got {arr.shape}")
    return arr


def as_scalar(value, name: str, *, low: float | None = None, high: float | None = None,
              low_open: bool = False, integer: bool = False) -> float:
    """A finite real number in the stated range (``low_open`` makes the lower bound strict)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        kind = "an integer" if integer else "a real number"
        raise TypeError(f"{name} must be {kind}, got {value!r} ({type(value).__name__})")
    v = float(value)
    if not np.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if integer and int(value) != value:
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if low is not None and (v <= low if low_open else v < low):
        op = ">" if low_open else ">="
        raise ValueError(f"{name} must be {op} {low:g}, got {value!r}")
    if high is not None and v > high:
        raise ValueError(f"{name} must be <= {high:g}, got {value!r}")
    return int(v) if integer else v


def as_psd(value, name: str, n: int, tol: float = 1e-10) -> np.ndarray:
    """A symmetric positive semi-definite (n, n) matrix."""
    cov = as_matrix(value, name, (n, n))
    scale = max(1.0, float(np.max(np.abs(cov))))
    if not np.allclose(cov, cov.T, atol=tol * scale, rtol=0):
        raise ValueError(f"{name} must be symmetric, got {_show(cov)}")
    cov = 0.5 * (cov + cov.T)
    eig = np.linalg.eigvalsh(cov)
    if eig.min() < -tol * scale:
        raise ValueError(f"{name} must be positive semi-definite, got smallest eigenvalue {eig.min():.3g}")
    cov.setflags(write=False)
    return cov


def as_system(A, B, targets) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validate the dynamics (A (n, n), B (n, m)) and the targets (l, n) of a game.

    A scalar A is a 1×1 system; a 1-D B of length n is one input column; 1-D targets are scalar
    destinations when n = 1.
    """
    A = as_matrix(A, "A")
    if A.shape[0] != A.shape[1]:
        raise ValueError(f"A must be square (n, n), got shape {A.shape}")
    n = A.shape[0]
    B = _to_float(B, "B")
    if B.ndim == 1 and B.shape[0] == n:
        B = B[:, None]
    B = as_matrix(B, "B", (n, None))
    if B.shape[1] < 1:
        raise ValueError(f"B must have at least one column, got shape {B.shape}")
    return A, B, check_targets(targets, n)


def check_targets(targets, n: int) -> np.ndarray:
    """(l, n) float targets p_1 … p_l, l ≥ 1, distinct (a 1-D array is read as l scalars when n = 1)."""
    targets = _to_float(targets, "targets")
    if targets.ndim == 1 and n == 1:
        targets = targets[:, None]
    targets = as_float_array(targets, "targets", ndim=2)
    if targets.shape[0] < 1 or targets.shape[1] != n:
        raise ValueError(f"targets must have shape (l, {n}) with l >= 1, got {targets.shape}")
    check_distinct_rows(targets, "targets")
    return targets


def _shape_str(shape) -> str:
    return "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"


def _show(arr: np.ndarray) -> str:
    text = np.array2string(np.asarray(arr), precision=4, threshold=12)
    return text if len(text) < 200 else text[:200] + "..."
