"""Comparing a student's answer with the answer key, and naming the slip when it is wrong.

Every function here returns ``(ok, message)`` and never raises on a student's answer: a
wrong type, a wrong shape, NaN, a string or a SymPy object where a number is asked each give
a sentence. No message contains the expected value or expression; a message may contain the
shape asked for, the index of the worst entry, and the names of symbols (never a value: with
"the sign is flipped" the student's own value would show the key).
"""

from __future__ import annotations

import numbers
import sys
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import sympy as sp

__all__ = ["NOT_ANSWERED", "compare_numeric", "compare_array", "compare_symbolic", "compare_choice", "is_unanswered"]

NOT_ANSWERED = "not answered yet (replace the ... with your answer)"

# ratio answer / key -> what a student most likely did (checked in this order)
_SLIPS = (
    (-1.0, "the sign is flipped"),
    (2 * np.pi, "it is 2π times too large (angular frequency for frequency, or a period with 2π too many?)"),
    (1 / (2 * np.pi), "it is 2π times too small (a 2π missing: Hz for rad/s, or the period formula?)"),
    ((2 * np.pi) ** 2, "it is (2π)² ≈ 39.5 times too large: the period formula as printed in (27), without its 2π?"),
    (1 / (2 * np.pi) ** 2, "it is (2π)² ≈ 39.5 times too small: a 2π too many in the period formula?"),
    (1e3, "it is 1000 times too large: milli-units (mm for m, ms for s, g for kg, mrad for rad, mV for V) where SI is asked?"),
    (1e-3, "it is 1000 times too small: SI units where milli-units are asked, or kilo- for SI?"),
    (100.0, "it is 100 times too large: a percentage where a fraction is asked?"),
    (0.01, "it is 100 times too small: a fraction where a percentage is asked?"),
    (180 / np.pi, "it is 180/π times too large: degrees where radians are asked?"),
    (np.pi / 180, "it is π/180 times too small: radians where degrees are asked?"),
    (2.0, "it is off by a factor of 2"),
    (0.5, "it is off by a factor of 1/2"),
    (10.0, "it is 10 times too large"),
    (0.1, "it is 10 times too small"),
)


def is_unanswered(answer) -> bool:
    """An answer still at the placeholder ``...`` (or holding one, e.g. ``(..., ...)``)."""
    if answer is Ellipsis:
        return True
    if isinstance(answer, (list, tuple)):
        return any(a is Ellipsis for a in answer)
    return False


def _slip(ratio: complex | float, rtol: float) -> str:
    """The named slip for an answer/key ratio, or ''."""
    if not np.isfinite(ratio) or ratio == 0:
        return ""
    tol = max(rtol, 1e-3)
    for factor, name in _SLIPS:
        if abs(ratio / factor - 1) <= tol:
            return name
    if ratio.real < 0 if isinstance(ratio, complex) else ratio < 0:
        for factor, name in _SLIPS[1:]:
            if abs(-ratio / factor - 1) <= tol:
                return f"the sign is flipped and {name}"
    return ""


def _as_number_array(answer):
    """``answer`` as a numeric ndarray, or a message saying why it is not one."""
    if isinstance(answer, (bool, np.bool_)):
        return None, f"a number is asked, got the truth value {bool(answer)}"
    if isinstance(answer, str):
        return None, f"a number is asked, got the text {answer[:40]!r}"
    sympy = sys.modules.get("sympy")  # a SymPy object exists only where SymPy is loaded: not imported for it
    if sympy is not None and isinstance(answer, sympy.Basic):
        if answer.free_symbols:
            return None, "a number is asked, got a SymPy expression with symbols " + ", ".join(sorted(map(str, answer.free_symbols)))
        try:
            return np.asarray(complex(answer) if not answer.is_real else float(answer)), ""
        except (TypeError, ValueError):
            return None, "a number is asked, got a SymPy object that is not a number"
    if callable(answer) and not isinstance(answer, np.ndarray):
        return None, "a number is asked, got a function (call it?)"
    try:
        a = np.asarray(answer)
        if a.dtype == object:
            a = np.asarray(np.vectorize(lambda v: complex(v) if isinstance(v, complex) else float(v))(a))
        if a.dtype.kind == "b":
            return None, "numbers are asked, got truth values"
        if a.dtype.kind not in "iufc":
            return None, f"a number or an array of numbers is asked, got {type(answer).__name__}"
        return (a.astype(complex) if a.dtype.kind == "c" else a.astype(float)), ""
    except (TypeError, ValueError, OverflowError):
        return None, f"a number or an array of numbers is asked, got {type(answer).__name__}"


def _step(a, rtol: float, atol: float, places):
    """The grid step on which an answer is judged: a power of 2 no larger than the tolerance at ``a``.

    The grid depends on the answer alone (its binade), never on the key, so a verdict changes only
    on fixed grid points: probing the check with ever closer answers finds the key only to within
    the tolerance, not to full precision.
    """
    mag = np.abs(a)
    tol = np.maximum(np.maximum(rtol * mag, atol), _half_unit(mag, places))
    with np.errstate(divide="ignore"):
        return np.where(tol > 0, np.exp2(np.floor(np.log2(np.where(tol > 0, tol, 1.0)))), 0.0)


def _snap(a, rtol: float, atol: float, places):
    """``a`` rounded to the grid of :func:`_step` (real and imaginary parts alike)."""
    a = np.asarray(a)
    h = _step(a, rtol, atol, places)
    if np.iscomplexobj(a):
        return np.where(h > 0, np.round(a.real / np.where(h > 0, h, 1)) * h + 1j * np.round(a.imag / np.where(h > 0, h, 1)) * h, a), h
    return np.where(h > 0, np.round(a / np.where(h > 0, h, 1)) * h, a), h


def _half_unit(mag, places):
    """Half a unit in the ``places``-th significant figure of ``mag`` (0 when ``places`` is None)."""
    if places is None:
        return np.zeros_like(np.asarray(mag, dtype=float))
    mag = np.asarray(mag, dtype=float)
    with np.errstate(divide="ignore"):
        exp = np.floor(np.log10(np.where(mag > 0, mag, 1.0)))
    return np.where(mag > 0, 0.5 * 10.0 ** (exp - places + 1), 0.0)


def _float32_slack(answer, e):
    """What float32 storage costs: an answer held in float32 (or complex64) is judged as the key
    rounded to float32."""
    dt = getattr(answer, "dtype", None)
    if dt is not None and dt in (np.float32, np.complex64, np.float16):
        return np.abs(e) * float(np.finfo(dt).eps)
    return 0.0


def _allowed(a, e, rtol, atol, places, answer=None):
    """Whether the snapped answer ``a`` is within the tolerance of ``e`` (elementwise)."""
    q, h = _snap(a, rtol, atol, places)
    e = np.asarray(e)
    tol = atol + rtol * np.abs(e) + _half_unit(np.abs(e), places) + h / 2 + _float32_slack(answer, e)
    return np.abs(q - e) <= tol, q


def _slip_value(a, rtol: float):
    """The answer as the slip detector sees it: on a relative grid as fine as the detector's own band."""
    return _snap(a, max(rtol, 1e-3) / 4, 0.0, None)[0]


def _nearest(a, lo, hi):
    """The point of the key's interval [lo, hi] (elementwise) nearest to ``a``; ``lo`` if there is no interval."""
    if hi is None:
        return np.asarray(lo)
    lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
    return np.clip(np.real(a), lo, hi) if not np.iscomplexobj(lo) else lo


def compare_numeric(answer, expected, rtol: float = 1e-6, atol: float = 0.0, places: int | None = None,
                    upper=None):
    """A scalar answer (int, float, numpy scalar, shape-(1,) array, SymPy number) against the key.

    Accepted within ``atol + rtol·|key|``, or within half a unit of the ``places``-th significant
    figure (an answer rounded to ``places`` figures passes); ``upper``, if given, makes the key the
    interval from ``expected`` to ``upper`` (e.g. for g from 9.80 to 9.81 m/s²). The answer is judged
    on a grid no finer than the tolerance (:func:`_step`).
    """
    if is_unanswered(answer):
        return False, NOT_ANSWERED
    if expected is None:
        return (answer is None, "correct" if answer is None else "not what the key says: reread the question (is there such a value?)")
    if answer is None:
        return False, "got None: a number is asked"
    a, why = _as_number_array(answer)
    if a is None:
        return False, why
    if a.size != 1:
        return False, f"one number is asked, got {a.size} values (shape {a.shape})"
    a = a.reshape(()).item()
    if not np.isfinite(a):
        return False, "your answer is NaN or infinite"
    # an imaginary part of rounding size (a root of a real polynomial, say) is let through to the comparison
    if isinstance(a, complex) and abs(a.imag) > 1e-9 * abs(a) and not np.iscomplexobj(expected):
        return False, f"a real number is asked, got the complex number {a:.6g}"
    e = e0 = complex(expected) if np.iscomplexobj(expected) else float(expected)
    e = complex(_nearest(a, e, upper)) if np.iscomplexobj(e) else float(_nearest(a, e, upper))
    ok, q = _allowed(a, e, rtol, atol, places, answer)
    if bool(ok):
        return True, "correct"
    q = _slip_value(a, rtol)
    q = complex(q) if np.iscomplexobj(q) else float(q)
    slip = _slip_between(q, e0 if upper is not None else e, upper, rtol)
    msg = "your value is not right"
    return False, msg + (f": {slip}" if slip else f" (not within the tolerance{_tolerance_text(rtol, atol, places)})")


def _slip_between(q, e, upper, rtol) -> str:
    """The named slip of answer ``q`` against a key ``e``, or against any key between ``e`` and ``upper``."""
    if e == 0:
        return ""
    if upper is None or np.iscomplexobj(q) or np.iscomplexobj(e):
        return _slip(q / e, rtol)
    lo, hi = sorted((float(e), float(upper)))
    tol = max(rtol, 1e-3)
    for factor, name in _SLIPS:
        x = q / factor
        if lo * (1 - tol) <= x <= hi * (1 + tol) if lo > 0 else hi * (1 - tol) >= x >= lo * (1 + tol):
            return name
    return _slip(q / e, rtol)


def _tolerance_text(rtol, atol, places) -> str:
    parts = []
    if places is not None:
        parts.append(f"{places} significant figures")
    if rtol:
        parts.append(f"{rtol:.0e} relative".replace("e-0", "e-"))
    if atol:
        parts.append(f"{atol:.2g} absolute")
    return f": {' or '.join(parts)}" if parts else ": exact"


def compare_array(answer, expected, rtol: float = 1e-6, atol: float = 0.0, places: int | None = None, upper=None):
    """An array answer against the key. A vector may come as (n,), (1, n) or (n, 1), or as a list.

    The tolerances, ``places`` and ``upper`` apply to every entry as in :func:`compare_numeric`.

    ``expected`` is the key's array, ``rtol`` and ``atol`` the tolerances.
    """
    if is_unanswered(answer):
        return False, NOT_ANSWERED
    if answer is None:
        return False, "got None: an array is asked"
    a, why = _as_number_array(answer)
    if a is None:
        return False, why
    e = np.asarray(expected)
    if e.ndim == 1 and a.size == e.size and (a.ndim == 1 or (a.ndim == 2 and 1 in a.shape)):
        a = a.reshape(e.shape)
    if a.shape != e.shape:
        if a.ndim == 2 and a.T.shape == e.shape and np.allclose(a.T, e, rtol=rtol, atol=atol):
            return False, f"your array is the transpose of the answer: shape {e.shape} is asked, got {a.shape}"
        return False, f"an array of shape {e.shape} is asked, got shape {a.shape}"
    if not np.all(np.isfinite(a)):
        return False, "your array contains NaN or infinity"
    e = _nearest(a, e, None if upper is None else np.asarray(upper).reshape(e.shape))
    ok, q = _allowed(a, e, rtol, atol, places, answer)
    if ok.all():
        return True, "correct"
    if a.ndim == 2 and a.shape[0] == a.shape[1] and _allowed(a.T, e, rtol, atol, places, answer)[0].all():
        return False, "your matrix is the transpose of the answer"
    a = _slip_value(a, rtol)
    bad = ~ok
    nz = e != 0
    if bad.all() and nz.all():
        ratios = (a / e).ravel()
        if np.allclose(ratios, ratios[0], rtol=max(rtol, 1e-3)):
            slip = _slip(ratios[0], rtol)
            if slip:
                return False, f"every entry is off the same way: {slip}"
    err = np.where(bad, np.abs(a - e) / (atol + rtol * np.abs(e) + 1e-300), -1.0)
    i = np.unravel_index(np.argmax(err), e.shape)
    idx = tuple(int(k) for k in i)
    n_bad = int(bad.sum())
    slip = _slip(a[i] / e[i], rtol) if e[i] != 0 else ""
    where = f"entry {idx[0] if len(idx) == 1 else idx}"
    msg = f"{n_bad} of {e.size} entries are not right; the worst is {where}"
    return False, msg + (f": {slip}" if slip else f" (not within the tolerance{_tolerance_text(rtol, atol, places)})")


def _rename(answer: sp.Basic, expected: sp.Basic) -> sp.Basic:
    """``answer`` with each symbol, and each undefined function such as ``x(t)``, replaced by the
    key's of the same name (so that ``sp.symbols('m')`` and ``sp.Symbol('m', positive=True)``, or
    ``sp.Function('x')(t)`` and the key's real ``x(t)``, are the same quantity)."""
    from sympy.core.function import AppliedUndef

    by_name = {str(x): x for x in expected.free_symbols}
    answer = answer.xreplace({x: by_name[str(x)] for x in answer.free_symbols if str(x) in by_name and x != by_name[str(x)]})
    funcs = {f.func.__name__: f.func for f in expected.atoms(AppliedUndef)}
    mine = {f for f in answer.atoms(AppliedUndef) if f.func.__name__ in funcs and f.func != funcs[f.func.__name__]}
    if mine:
        answer = answer.xreplace({f: funcs[f.func.__name__](*f.args) for f in mine})
    return answer


def _same(a: sp.Basic, e: sp.Basic) -> bool:
    import sympy as sp

    diff = a - e
    try:
        if sp.simplify(diff) == 0:
            return True
    except Exception:  # noqa: BLE001 -- a failing simplify is decided numerically below
        pass
    # numeric test at random positive values: equal expressions agree everywhere
    syms = sorted(diff.free_symbols, key=str)
    rng = np.random.default_rng(0)
    for _ in range(4):
        vals = {x: sp.Float(rng.uniform(0.3, 3.0)) for x in syms}
        try:
            d = complex(sp.N(diff.subs(vals).doit()))
            ref = abs(complex(sp.N(e.subs(vals).doit()))) + 1e-12
        except (TypeError, ValueError):
            return False
        if abs(d) > 1e-9 * ref:
            return False
    return bool(syms) or sp.simplify(diff) == 0


def compare_symbolic(answer, expected):
    """A SymPy expression in the student's own symbols (matched by name) against the key's.

    ``answer`` is the student's expression, ``expected`` the key's.
    """
    if is_unanswered(answer):
        return False, NOT_ANSWERED
    if answer is None:
        return False, "got None: a SymPy expression is asked"
    if isinstance(answer, (bool, np.bool_)):
        return False, "a SymPy expression is asked, got a truth value"
    import sympy as sp

    try:
        a = sp.sympify(answer)
    except (sp.SympifyError, TypeError, SyntaxError) as exc:
        return False, f"could not read your answer as a SymPy expression ({type(exc).__name__})"
    if isinstance(a, (sp.Eq, sp.Rel)) or not isinstance(a, sp.Expr):
        return False, "an expression is asked (not an equation or a relation): give the right-hand side"
    e = sp.sympify(expected)
    a = _rename(a, e)
    if _same(a, e):
        return True, "correct"
    names_a = {str(x) for x in a.free_symbols}
    names_e = {str(x) for x in e.free_symbols}
    missing, extra = sorted(names_e - names_a), sorted(names_a - names_e)
    parts = []
    if missing:
        parts.append(f"it lacks the symbol(s) {', '.join(missing)}")
    if extra:
        parts.append(f"it has symbol(s) that should not appear: {', '.join(extra)}")
    if not parts:
        try:
            ratio = sp.simplify(a / e)
        except Exception:  # noqa: BLE001
            ratio = None
        if ratio is not None and ratio.is_number and ratio != 0:
            slip = _slip(complex(ratio), 1e-9)
            parts.append(slip if slip else "it differs from the key by a constant factor")
        else:
            parts.append("it is not equivalent to the key")
    return False, "; ".join(parts)


def compare_choice(answer, expected, options: dict):
    """A multiple-choice answer (the option's letter, any case) against the key's letter.

    ``expected`` is the key's letter, ``options`` maps each letter to its text.
    """
    if is_unanswered(answer):
        return False, NOT_ANSWERED
    letters = ", ".join(f'"{k}"' for k in options)
    letter = _letter(answer)
    if letter not in options:
        return False, f"give one of the options' letters ({letters}) as a string"
    return (letter == expected), ("correct" if letter == expected else "not the right option")


def _letter(answer) -> str | None:
    """An option's letter from "b", "B", "(b)", "b)", "b." or "[b]"; None for anything else."""
    if not isinstance(answer, str):
        return None
    import re

    m = re.fullmatch(r"\s*[\(\[]?\s*([A-Za-z])\s*[\)\]\.]?\s*", answer)
    return m.group(1).lower() if m else None
