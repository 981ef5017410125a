"""Argument validation shared by the public constructors.

Every check raises ``ValueError`` (or ``TypeError`` for a wrong kind of object) whose message
names the argument, what was expected and what was given.
"""

from __future__ import annotations

import numbers

import numpy as np


def as_float_array(value, name: str, ndim: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite float64 array, checking its number of dimensions."""
    arr = _to_float(value, name)
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"{name} must be {ndim}-dimensional, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf), got {_show(arr)}")
    arr.setflags(write=False)
    return arr


def _to_float(value, name: str) -> np.ndarray:
    """``value`` as a new float64 array; a TypeError naming ``name`` if it is not numeric/rectangular."""
    try:
        return np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be an array of real numbers, got {type(value).__name__}") from exc


def as_matrix(value, name: str, shape: tuple[int | None, int | None] = (None, None)) -> np.ndarray:
    """Return a finite 2-D float array; a scalar becomes a 1×1 matrix."""
    arr = _to_float(value, name)
    arr = as_float_array(arr.reshape(1, 1) if arr.ndim == 0 else arr, name, ndim=2)
    for axis, want in enumerate(shape):
        if want is not None and arr.shape[axis] != want:
            raise ValueError(f"{name} must have shape {_shape_str(shape)}, got {arr.shape}")
    return arr


def as_vector(value, name: str, size: int | None = None) -> np.ndarray:
    arr = as_float_array(np.atleast_1d(value) if np.ndim(value) == 0 else value, name, ndim=1)
    if size is not None and arr.shape[0] != size:
        raise ValueError(f"{name} must have shape ({size},), got {arr.shape}")
    return arr


def as_scalar(value, name: str, *, low: float | None = None, high: float | None = None,
              low_open: bool = False, integer: bool = False) -> float:
    """A finite real number in the stated range (``low_open`` makes the lower bound strict)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        kind = "an integer" if integer else "a real number"
        raise TypeError(f"{name} must be {kind}, got {value!r} ({type(value).__name__})")
    if integer and int(value) != value:
        raise ValueError(f"{name} must be an integer, got {value!r}")
    v = float(value)
    if not np.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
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
    targets = _to_float(targets, "targets")
    if targets.ndim == 1 and n == 1:
        targets = targets[:, None]
    targets = as_float_array(targets, "targets", ndim=2)
    if targets.shape[0] < 1 or targets.shape[1] != n:
        raise ValueError(f"targets must have shape (l, {n}) with l >= 1, got {targets.shape}")
    return A, B, targets


def _shape_str(shape) -> str:
    return "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"


def _show(arr: np.ndarray) -> str:
    text = np.array2string(np.asarray(arr), precision=4, threshold=12)
    return text if len(text) < 200 else text[:200] + "..."
