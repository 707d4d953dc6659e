"""Input checks shared by the package: a bad value gets a ValueError that names it."""

from __future__ import annotations

import math
from numbers import Real

import numpy as np


def real(name: str, value) -> float:
    """``value`` as a finite float, else ValueError naming ``name`` and the value.

    Real numbers only: Python and numpy ints and floats (and 0-d numeric arrays); booleans
    (``True``, ``np.bool_``), complex numbers and strings are refused.
    """
    if isinstance(value, (bool, str, bytes)) or not _is_real(value):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return x


def positive(name: str, value) -> float:
    """``value`` as a finite positive float, else ValueError naming ``name``."""
    x = real(name, value)
    if x <= 0:
        raise ValueError(f"{name} must be positive, got {value!r}")
    return x


def non_negative(name: str, value) -> float:
    """``value`` as a finite non-negative float, else ValueError naming ``name``."""
    x = real(name, value)
    if x < 0:
        raise ValueError(f"{name} must be non-negative, got {value!r}")
    return x


def _is_real(value) -> bool:
    if isinstance(value, Real):
        return True
    kind = getattr(getattr(value, "dtype", None), "kind", None)  # a 0-d numpy array
    return kind in ("i", "u", "f") and getattr(value, "ndim", 1) == 0


def real_vector(name: str, value, n: int = 4):
    """``value`` as a 1-D float array of ``n`` finite real numbers, else ValueError naming ``name``.

    Accepts shape (n,), a row (1, n) or a column (n, 1) (python-control returns gains as a row);
    booleans, complex numbers and strings are refused, as by :func:`real`.
    """
    def text():  # built only for an error: a repr costs more than the checks
        return " ".join(repr(value).split())[:100]

    try:
        arr = np.asarray(value)
        arr = arr.astype(float) if arr.dtype.kind == "O" else arr
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {n} finite real numbers, got {text()}") from None
    if arr.shape not in ((n,), (1, n), (n, 1)):
        raise ValueError(f"{name} must be {n} finite real numbers (shape ({n},), (1, {n}) or ({n}, 1)), "
                         f"got shape {arr.shape}")
    if arr.dtype.kind not in "iuf" or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be {n} finite real numbers, got {text()}")
    return arr.astype(float).reshape(n)
