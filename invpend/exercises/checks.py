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


def _closeness(a, e, rtol, atol) -> str:
    """A coarse band that says how far off without giving the value away."""
    scale = max(abs(e), atol, 1e-300)
    rel = abs(a - e) / scale
    return "within 10 % of the key but outside the tolerance" if rel < 0.1 else "more than 10 % away from the key"


def compare_numeric(answer, expected, rtol: float = 1e-6, atol: float = 0.0):
    """A scalar answer (int, float, numpy scalar, shape-(1,) array, SymPy number) against the key."""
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
    e = complex(expected) if np.iscomplexobj(expected) else float(expected)
    if abs(a - e) <= atol + rtol * abs(e):
        return True, "correct"
    slip = _slip(a / e, rtol) if e != 0 else ""
    msg = "your value is not right"
    return False, msg + (f": {slip}" if slip else f" ({_closeness(a, e, rtol, atol)}; tolerance {rtol:g} relative)")


def compare_array(answer, expected, rtol: float = 1e-6, atol: float = 0.0):
    """An array answer against the key. A vector may come as (n,), (1, n) or (n, 1), or as a list."""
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
    if np.allclose(a, e, rtol=rtol, atol=atol):
        return True, "correct"
    if a.ndim == 2 and a.shape[0] == a.shape[1] and np.allclose(a.T, e, rtol=rtol, atol=atol):
        return False, "your matrix is the transpose of the answer"
    bad = np.abs(a - e) > atol + rtol * np.abs(e)
    nz = e != 0
    if bad.all() and nz.all():
        ratios = (a / e).ravel()
        if np.allclose(ratios, ratios[0], rtol=max(rtol, 1e-3)):
            slip = _slip(ratios[0], rtol)
            if slip:
                return False, f"every entry is off the same way: {slip}"
    err = np.abs(a - e) - atol - rtol * np.abs(e)
    i = np.unravel_index(np.argmax(err), e.shape)
    idx = tuple(int(k) for k in i)
    n_bad = int(bad.sum())
    slip = _slip(a[i] / e[i], rtol) if e[i] != 0 else ""
    where = f"entry {idx[0] if len(idx) == 1 else idx}"
    msg = f"{n_bad} of {e.size} entries are not right; the worst is {where}"
    return False, msg + (f": {slip}" if slip else f" ({_closeness(a[i], e[i], rtol, atol)})")


def _rename(answer: sp.Basic, expected: sp.Basic) -> sp.Basic:
    """``answer`` with each symbol replaced by the key's symbol of the same name (so that
    ``sp.symbols('m')`` and ``sp.Symbol('m', positive=True)`` are the same quantity)."""
    by_name = {str(x): x for x in expected.free_symbols}
    return answer.xreplace({x: by_name[str(x)] for x in answer.free_symbols if str(x) in by_name and x != by_name[str(x)]})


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
    """A SymPy expression in the student's own symbols (matched by name) against the key's."""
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
    """A multiple-choice answer (the option's letter, any case) against the key's letter."""
    if is_unanswered(answer):
        return False, NOT_ANSWERED
    letters = ", ".join(f'"{k}"' for k in options)
    if not isinstance(answer, str) or answer.strip().lower() not in options:
        return False, f"give one of the options' letters ({letters}) as a string"
    return (answer.strip().lower() == expected), ("correct" if answer.strip().lower() == expected else "not the right option")
