"""The exercise registry, ``check``, ``expected`` and ``catalogue``.

An exercise is one entry of the answer key (:mod:`invpend.course.exercises.key`, one module per
notebook, imported by the package after this module: the key imports this registry, never the
other way round), written as a function that computes the expected answer from the package, decorated with
:func:`exercise`::

    @exercise("05.2", "numeric", points=2, answer="zeta_52", rtol=1e-6)
    def _():
        return es.damping_ratio_from_decrement(np.log(0.100 / 0.0932))

That one entry is all a new exercise needs: ``catalogue()`` lists it, ``expected("05.2")``
computes it, ``check("05.2", zeta_52)`` gives feedback in the notebook, and the grader finds
the student's answer under the name ``answer`` in the executed notebook.
"""

from __future__ import annotations

import copy
import dataclasses
from typing import Any, Callable

from invpend.course.exercises import checks
from invpend.course.exercises import variants
from invpend.rig import store

__all__ = ["KINDS", "NOTEBOOKS", "Exercise", "ExerciseError", "Feedback", "catalogue", "check", "compare_to_key", "exercise",
           "expected", "get", "key_and_upper"]

#: g [m/s²] from the course's 9.80 to the standard 9.81: both are right where a statement gives no g
G_RANGE = (9.80, 9.81)

KINDS = ("numeric", "symbolic", "array", "choice", "design", "open")

# exercise-id prefix -> the notebook that holds the exercise (relative to notebooks/)
NOTEBOOKS = {
    "00": "00_course_map.ipynb",
    "01": "01_newton_euler.ipynb",
    "02": "02_drive_system.ipynb",
    "03": "03_state_equations.ipynb",
    "04": "04_estimation_stacking.ipynb",
    "05": "05_estimation_pendulum.ipynb",
    "06": "06_estimation_cart.ipynb",
    "07": "07_table1.ipynb",
    "08": "08_pole_placement.ipynb",
    "09": "09_state_estimation.ipynb",
    "10": "10_lqr_and_explorer.ipynb",
    "11": "11_sampled_data.ipynb",
    "12": "12_figure6_table3.ipynb",
    "13": "13_dead_zone.ipynb",
    "14": "14_replication_report.ipynb",
    "15": "15_robustness.ipynb",
    "16": "16_kalman_lqg.ipynb",
    "17": "17_swing_up.ipynb",
    "L0": "lab/L0_safety_calibration.ipynb",
    "L1": "lab/L1_pendulum_swing.ipynb",
    "L2": "lab/L2_cart_constant_voltage.ipynb",
    "L3": "lab/L3_cart_position_loop.ipynb",
    "L4": "lab/L4_balancing.ipynb",
    "L5": "lab/L5_sampling_period.ipynb",
    "L6": "lab/L6_swing_up.ipynb",
}


class ExerciseError(AssertionError):
    """Raised by the older self-checks (``check_close`` ...) when an answer is wrong."""


@dataclasses.dataclass(frozen=True)
class Exercise:
    """One exercise of the course.

    Attributes
    ----------
    id : str
        ``"NN.k"`` or ``"Lk.j"``; the part before the dot names the notebook (``NOTEBOOKS``).
    kind : str
        One of ``KINDS``: numeric, symbolic, array, choice, design (a criterion decides), open.
    points : float
        Points of the computed part (for ``open``: of the hand-marked answer).
    answer : str or None
        Python expression that gives the student's answer in the executed notebook
        (usually a variable name, e.g. ``"zeta_52"``); None for open exercises.
    givens : tuple of str
        Names of the notebook's data the key depends on (a lab sheet's own recording, e.g.
        ``"est"``): passed to ``expected``/``check`` as keywords; without them the key
        computes them from the package as the notebook does.
    reason : str or None
        Name of a string variable with the student's reason, marked by hand (``reason_points``).
    options : dict
        For ``choice``: letter -> option text.
    rtol, atol : float
        Tolerances of numeric and array answers.
    places : int or None
        Significant figures the exercise expects (default 4): an answer within half a unit of
        the key's last expected figure passes whatever ``rtol`` says, so a rounded answer is right.
        None where the answer must be finer than that (a tolerance that tells methods apart).
    slips : callable or None
        ``slips() -> {what the student did: the value it gives}`` for slips that are no plain factor
        of the key (e.g. the period formula as printed); an answer near one is told what it did.
    gs : tuple
        For an answer that depends on g where the statement gives none: the key is computed with
        each g (``key(g=...)``) and every value between is accepted (default: 9.80 to 9.81 m/s²
        when ``gs=G_RANGE``).
    verdict : callable or None
        For ``design``: ``verdict(answer, **givens) -> (ok, message)``.
    variant : bool
        True where the key is computed from the student's own recordings (a lab sheet's analysis):
        with per-student variants each student's key differs
        (:mod:`invpend.course.exercises.variants`); False where it is common to the class (the paper's
        printed numbers, the shipped rig of the notebooks' text).
    """

    id: str
    kind: str
    points: float
    key: Callable[..., Any] | None = None
    answer: str | None = None
    givens: tuple = ()
    reason: str | None = None
    reason_points: float = 0.0
    options: dict = dataclasses.field(default_factory=dict)
    rtol: float = 1e-6
    atol: Any = 0.0
    places: int | None = 4
    gs: tuple = ()
    slips: Callable[[], dict] | None = None
    verdict: Callable[..., tuple] | None = None
    variant: bool = False

    @property
    def notebook(self) -> str:
        """The notebook the exercise is in."""
        return NOTEBOOKS[self.id.split(".")[0]]

    @property
    def max_points(self) -> float:
        """The points of the answer plus those of its reasoning."""
        return self.points + self.reason_points

    @property
    def computable(self) -> bool:
        """False for an open exercise (marked by hand)."""
        return self.kind != "open"


_REGISTRY: dict[str, Exercise] = {}

#: True inside the grader's sandbox, where the key module is a stub: ``check`` only says that the
#: grader judges, ``expected`` raises.
_WITHOUT_KEY = False
_JUDGED_BY_GRADER = "judged by the grader (the answer key is not available while a submission is graded)"


def _grading_without_key() -> None:
    """Called by the sandbox's stand-in for the key module."""
    global _WITHOUT_KEY
    _WITHOUT_KEY = True


def exercise(id: str, kind: str, points: float, **fields) -> Callable:
    """Register the decorated function as the key of exercise ``id`` (see :class:`Exercise`).

    ``kind`` is how an answer is compared, ``points`` what it is worth and ``fields`` are the other fields
    of :class:`Exercise`.
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    if id.split(".")[0] not in NOTEBOOKS:
        raise ValueError(f"id {id!r}: its prefix names no notebook in NOTEBOOKS")
    if id in _REGISTRY:
        raise ValueError(f"id {id!r} is registered twice")

    def register(fn):
        _REGISTRY[id] = Exercise(id=id, kind=kind, points=float(points), key=fn, **fields)
        return fn

    return register


def open_exercise(id: str, points: float) -> None:
    """Register an open exercise (marked by hand with the marking guide's rubric).

    ``id`` is the exercise (e.g. "05.4"), ``points`` what it is worth.
    """
    exercise(id, "open", points)(None)


def _load() -> dict[str, Exercise]:
    """The registry (filled by :mod:`invpend.course.exercises.key`, which the package imports after this module)."""
    return _REGISTRY


def get(id: str) -> Exercise:
    """The :class:`Exercise` ``id``; ValueError naming the id if there is none."""
    reg = _load()
    if not isinstance(id, str) or id not in reg:
        raise ValueError(f"id must be an exercise id such as '05.2' or 'L3.1', got {id!r}")
    return reg[id]


def catalogue() -> list[Exercise]:
    """Every exercise of the course, in notebook order."""
    return sorted(_load().values(), key=lambda e: (list(NOTEBOOKS).index(e.id.split(".")[0]), e.id))


def _givens(ex: Exercise, givens: dict) -> dict:
    unknown = set(givens) - set(ex.givens)
    if unknown:
        raise TypeError(f"check/expected {ex.id!r}: unexpected given(s) {', '.join(sorted(unknown))}; this exercise takes {ex.givens}")
    return {k: v for k, v in givens.items() if v is not None}


_KEYS: dict = {}


def _cache_key(ex: Exercise, *extra):
    """Where a key is cached: by id, and for a key read from recordings also by where they are looked up."""
    return (ex.id, *extra, store.lookup_token()) if (ex.variant or ex.givens) else (ex.id, *extra)


def _key(ex: Exercise, given: dict):
    """The key, computed once per process (and recordings folder) when it depends on no given (a copy each time)."""
    if given:
        return ex.key(**given)
    k = _cache_key(ex)
    if k not in _KEYS:
        _KEYS[k] = ex.key()
    return copy.deepcopy(_KEYS[k])


def _key_at_g(ex: Exercise, given: dict, g: float):
    """The key of an exercise whose statement gives no g, computed with ``g``."""
    k = _cache_key(ex, "g", g)
    if given:
        return ex.key(g=g, **given)
    if k not in _KEYS:
        _KEYS[k] = ex.key(g=g)
    return copy.deepcopy(_KEYS[k])


def expected(id: str, variant=None, **givens):
    """The key of exercise ``id``, computed from the package (for ``design``: a reference answer).

    ``variant``, a :class:`invpend.course.exercises.variants.Variant`: the key of that student's rig
    (for the exercises marked ``variant``, computed from the recordings of that student's variant,
    regenerated here; the others are the same for every student). ``givens`` are the exercise's inputs that the key is
    computed from."""
    if _load() is not None and _WITHOUT_KEY:
        raise ExerciseError(_JUDGED_BY_GRADER)
    ex = get(id)
    if ex.kind == "open":
        raise ValueError(f"exercise {id!r} is open: it has a model answer in the marking guide, not a computed key")
    if variant is not None and ex.variant:
        with variants.recordings(variant):
            return _key(ex, _givens(ex, givens))
    return _key(ex, _givens(ex, givens))


@dataclasses.dataclass(frozen=True)
class Feedback:
    """The verdict on one answer: ``ok``, a ``message`` that never shows the key, the points.

    ``id`` is the exercise, ``max_points`` what it is worth.
    """

    id: str
    ok: bool
    message: str
    points: float
    max_points: float

    def __str__(self) -> str:
        return f"Exercise {self.id}: {self.message} ({self.points:g}/{self.max_points:g} points)."

    __repr__ = __str__

    def __bool__(self) -> bool:
        return self.ok


def check(id: str, answer, **givens) -> Feedback:
    """Feedback on ``answer`` to exercise ``id``; it never raises on a student's answer.

    Parameters
    ----------
    id : str
        The exercise, e.g. ``"05.2"``.
    answer
        The student's answer: a number, an array or list, a SymPy expression, an option's
        letter, a design (poles, a control law) as the exercise asks; ``...`` when not
        answered yet.
    **givens
        The notebook's data the key depends on (see ``Exercise.givens``).
    """
    if _load() is not None and _WITHOUT_KEY:
        return Feedback(str(id), False, _JUDGED_BY_GRADER, 0.0, 0.0)
    ex = get(id)
    if ex.kind == "open":
        return Feedback(id, False, "open exercise, marked by hand", 0.0, ex.max_points)
    given = _givens(ex, givens)
    if checks.is_unanswered(answer):
        ok, msg = False, checks.NOT_ANSWERED
    else:
        try:
            ok, msg = _verdict(ex, answer, given)
        except Exception as exc:  # noqa: BLE001 -- a student's answer must never end in a traceback
            ok, msg = False, f"your answer could not be checked: {type(exc).__name__} ({str(exc).splitlines()[0][:120] if str(exc) else 'no message'})"
    if ok and ex.reason:
        msg += f"; your reason ({ex.reason}) is marked by hand"
    return Feedback(id, ok, msg, ex.points if ok else 0.0, ex.max_points)


def _verdict(ex: Exercise, answer, given: dict) -> tuple:
    if ex.kind == "design":
        return ex.verdict(answer, **given)
    return compare_to_key(ex, answer, *_key_and_upper(ex, given))


def _key_and_upper(ex: Exercise, given: dict) -> tuple:
    if ex.gs and ex.kind in ("numeric", "array"):
        return tuple(_key_at_g(ex, given, g) for g in (min(ex.gs), max(ex.gs)))
    return _key(ex, given), None


def key_and_upper(id: str, **givens) -> tuple:
    """(key, upper): what :func:`check` judges a numeric or array answer to exercise ``id`` against, the
    key and, for an exercise whose statement names no g, the key at the other end of its range of g
    (None otherwise); ``givens`` as for :func:`check`. The arguments of :func:`compare_to_key`."""
    ex = get(id)
    if ex.kind not in ("numeric", "array"):
        raise ValueError(f"id must name a numeric or array exercise ({id} is {ex.kind})")
    return _key_and_upper(ex, _givens(ex, givens))


def compare_to_key(ex: Exercise, answer, key, upper=None) -> tuple:
    """(ok, message): ``answer`` judged against the key value ``key`` by the exercise ``ex``'s own rule
    (its tolerance, figures and known slips) — what :func:`check` does once it has computed the key.

    ``upper`` is the key at the other end of the exercise's range of g, if it has one. Not for a
    design exercise (judged by simulation, not against a value).
    """
    if ex.kind == "design":
        raise ValueError(f"ex must not be a design exercise ({ex.id} is judged by simulation)")
    atol = ex.atol() if callable(ex.atol) else ex.atol
    if ex.kind == "numeric":
        ok, msg = checks.compare_numeric(answer, key, ex.rtol, atol, ex.places, upper)
        if not ok and ex.slips is not None and not msg.startswith(("a number", "one number", "your answer is NaN")):
            for name, wrong in ex.slips().items():
                if checks.compare_numeric(answer, wrong, max(ex.rtol, 1e-3))[0]:
                    return False, f"your value is not right: {name}"
        return ok, msg
    if ex.kind == "array":
        return checks.compare_array(answer, key, ex.rtol, atol, ex.places, upper)
    if ex.kind == "symbolic":
        return checks.compare_symbolic(answer, key)
    return checks.compare_choice(answer, key, ex.options)

