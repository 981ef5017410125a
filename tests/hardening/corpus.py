"""The bad-input corpus: one table row per input, with what it must do.

A :class:`Case` is an input (a thunk ``call``) with either the exception it must raise and a phrase
of the message (naming the argument and what was expected), or, for a valid input, a ``check`` of
the returned value against an independent expectation. :func:`run` enforces the rules of the
corpus: a bad input raises the stated type (never an IndexError, a numpy LinAlgError or an
AttributeError from deep inside), its message holds the phrase, and no input returns a NaN or inf
silently.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest


@dataclass(frozen=True)
class Case:
    id: str
    call: Callable
    raises: type | tuple | None = None
    match: str | None = None
    check: Callable | None = None
    warns: type | None = None

    def __post_init__(self):
        if (self.raises is None) == (self.check is None):
            raise AssertionError(f"case {self.id}: give exactly one of raises= or check=")
        if self.raises is not None and not self.match:
            raise AssertionError(f"case {self.id}: a bad input needs a phrase of its message (match=)")


def bad(id, call, raises, match, warns=None) -> Case:
    return Case(id, call, raises=raises, match=match, warns=warns)


def good(id, call, check, warns=None) -> Case:
    return Case(id, call, check=check, warns=warns)


def params(cases):
    ids = [c.id for c in cases]
    assert len(ids) == len(set(ids)), "duplicate case ids"
    return pytest.mark.parametrize("case", cases, ids=ids)


def _finite_everywhere(value) -> bool:
    if isinstance(value, np.ndarray) and np.issubdtype(value.dtype, np.number):
        return bool(np.all(np.isfinite(value)))
    if isinstance(value, float):
        return bool(np.isfinite(value))
    if isinstance(value, tuple | list):
        return all(_finite_everywhere(v) for v in value)
    return True


def run(case: Case) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if case.raises is not None:
            with pytest.raises(case.raises) as info:
                case.call()
            msg = str(info.value)
            assert re.search(re.escape(case.match), msg, flags=re.IGNORECASE), (
                f"{case.id}: message {msg!r} lacks {case.match!r}")
        else:
            value = case.call()
            assert _finite_everywhere(value), f"{case.id}: returned a non-finite value {value!r}"
            ok = case.check(value)
            assert ok is None or ok, f"{case.id}: wrong value {value!r}"
    numpy_warnings = [w for w in caught if issubclass(w.category, RuntimeWarning)
                      and "numpy" in str(w.filename)]
    assert not numpy_warnings, f"{case.id}: numpy RuntimeWarning {numpy_warnings[0].message}"
    if case.warns is not None:
        assert any(issubclass(w.category, case.warns) for w in caught), f"{case.id}: no {case.warns.__name__}"
