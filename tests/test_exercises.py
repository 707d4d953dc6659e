"""The answer key and its checks: right answers in any fair form pass, guesses and slips do not."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from invpend.course.exercises import (
    KINDS,
    ExerciseError,
    Feedback,
    catalogue,
    check,
    check_close,
    check_shape,
    check_symbolic,
    check_true,
    expected,
    get,
)
from invpend.course.exercises import checks

REPO = Path(__file__).resolve().parent.parent
NOTEBOOKS = REPO / "notebooks"
CAT = catalogue()
COMPUTABLE = [e for e in CAT if e.computable]
NUMBERS = [e for e in COMPUTABLE if e.kind in ("numeric", "array")]  # keys are computed in the tests, not here
SYMBOLIC = [e for e in CAT if e.kind == "symbolic"]
CHOICE = [e for e in CAT if e.kind == "choice"]


def _key_texts(value) -> list[str]:
    """How the key could appear in a message (formatted as a notebook or a message would)."""
    out = []
    for v in np.atleast_1d(np.asarray(value, dtype=complex)).ravel():
        for x in {v.real, v.imag} - {0.0}:
            for fmt in (".3g", ".4g", ".6g"):
                s = f"{abs(x):{fmt}}"
                if len(s.replace(".", "").replace("-", "").lstrip("0")) >= 3:
                    out.append(s)
    return out


def _no_key_in(message: str, key) -> None:
    leaked = [s for s in _key_texts(key) if s in message]
    assert not leaked, f"message shows the key ({leaked}): {message}"


# --- the catalogue -----------------------------------------------------------------------------


def test_catalogue_entries_are_complete():
    ids = [e.id for e in CAT]
    assert len(ids) == len(set(ids)) and len(ids) >= 80
    for e in CAT:
        assert re.fullmatch(r"(\d\d|L\d)\.\d", e.id), e.id
        assert e.kind in KINDS and e.points > 0
        assert (NOTEBOOKS / e.notebook).is_file(), e
        assert (e.answer is None) == (e.kind == "open"), e
        if e.kind == "choice":
            assert len(e.options) >= 3 and e.reason and e.reason_points > 0, e


@pytest.mark.parametrize("ex", CAT, ids=[e.id for e in CAT])
def test_each_exercise_is_stated_and_checked_in_its_notebook(ex):
    import nbformat

    nb = nbformat.read(NOTEBOOKS / ex.notebook, as_version=4)
    md = "\n".join(c.source for c in nb.cells if c.cell_type == "markdown")
    assert re.search(rf"Exercise {re.escape(ex.id)}\b", md), f"{ex.notebook}: no statement of {ex.id}"
    if ex.computable:
        calls = [c for c in nb.cells if c.cell_type == "code" and re.search(rf"""check\(\s*"{re.escape(ex.id)}\"""", c.source)]
        tags = [c.metadata.get("tags", []) for c in calls]
        assert any("exercise" in t for t in tags), f"{ex.notebook}: no exercise cell calls check({ex.id!r})"
        assert any("solution" in t for t in tags), f"{ex.notebook}: no solution cell calls check({ex.id!r})"


def test_unknown_id_and_givens_are_programming_errors():
    with pytest.raises(ValueError, match="id must be an exercise id"):
        check("99.9", 1.0)
    with pytest.raises(ValueError, match="id must be"):
        expected(5.2)
    with pytest.raises(TypeError, match="unexpected given"):
        check("05.2", 0.01, est=None, bogus=1)
    with pytest.raises(ValueError, match="open"):
        expected("05.4")


# --- every key passes its own check; slips are named -------------------------------------------


@pytest.mark.parametrize("ex", COMPUTABLE, ids=[e.id for e in COMPUTABLE])
def test_the_key_passes_and_placeholder_is_not_answered(ex):
    fb = check(ex.id, expected(ex.id))
    assert isinstance(fb, Feedback) and fb.ok, fb
    assert fb.points == ex.points and fb.max_points == ex.max_points
    assert str(fb).startswith(f"Exercise {ex.id}: correct")
    blank = check(ex.id, ...)
    assert not blank.ok and blank.points == 0 and "not answered yet" in blank.message


@pytest.mark.parametrize("ex", NUMBERS, ids=[e.id for e in NUMBERS])
def test_numbers_accept_fair_forms_and_name_slips(ex):
    value = expected(ex.id)
    assert value is not None, f"{ex.id}: a {ex.kind} exercise without a computed key"
    key = np.asarray(value, dtype=complex if np.iscomplexobj(value) else float)
    # fair forms: a list, numpy scalars, a row or column vector, ints when the key is integral
    assert check(ex.id, key.tolist()).ok
    if key.ndim == 0:
        assert check(ex.id, key[()]).ok and check(ex.id, np.array([key])).ok  # a numpy scalar (float64 or complex128)
    if key.ndim == 1:
        assert check(ex.id, key[None, :]).ok and check(ex.id, key[:, None]).ok
    if np.all(key == np.round(key.real)):
        assert check(ex.id, key.real.astype(int).tolist()).ok
    # the slips, each named, none showing the key
    nonzero = np.all(key != 0)
    slips = {"sign is flipped": -key, "2π": 2 * np.pi * key, "1000 times too large": 1e3 * key,
             "1000 times too small": 1e-3 * key, "percentage": 100 * key, "degrees": key * (180 / np.pi)}
    for name, wrong in slips.items():
        fb = check(ex.id, wrong)
        if not nonzero:
            assert not fb.ok or name == "sign is flipped"
            continue
        assert not fb.ok, (name, fb)
        assert name in fb.message, (name, fb.message)
        _no_key_in(fb.message, key)
    # guesses: truth values, text, a constant array, a wrong shape; never an exception
    for guess in (True, np.bool_(True), "reproduced", np.ones(1000), np.ones((3, 7)), None, {"a": 1}, sp.Symbol("x")):
        fb = check(ex.id, guess)
        assert not fb.ok and fb.points == 0, (guess, fb)
    # beyond the tolerance: rtol, and half a unit of the last significant figure asked for (up to 5·10^-places)
    rel = max(ex.rtol, 5 * 10.0 ** -ex.places if ex.places else 0.0, 1e-6)
    near = key * (1 + 30 * rel) + (3 * ex.atol() if callable(ex.atol) else 3 * ex.atol)
    fb = check(ex.id, near)
    assert not fb.ok, fb
    _no_key_in(fb.message, key)


def test_a_transposed_matrix_and_a_column_of_the_wrong_length_are_named():
    phi = expected("11.1")
    assert "transpose" in check("11.1", phi.T).message
    assert "shape (4, 4)" in check("11.1", phi[:3]).message
    assert "shape (4,)" in check("08.2", expected("08.2")[:3]).message  # 3 gains instead of 4
    assert "one number is asked" in check("00.2", np.ones(4)).message  # the whole state derivative
    assert check("01.3", np.array([expected("01.3")])).ok  # a shape-(1,) array


def _strip_assumptions(expr):
    return expr.xreplace({x: sp.Symbol(str(x)) for x in expr.free_symbols})


@pytest.mark.parametrize("ex", SYMBOLIC, ids=[e.id for e in SYMBOLIC])
def test_symbolic_answers_in_own_symbols_and_any_form(ex):
    key = expected(ex.id)
    own = _strip_assumptions(key)  # the student's sp.symbols("m g L J"), no positive=True
    for fair in (own, sp.expand(own), sp.factor(own), sp.together(own)):
        assert check(ex.id, fair).ok, fair
    for wrong, name in ((-own, "sign is flipped"), (2 * sp.pi * own, "2π")):
        fb = check(ex.id, wrong)
        assert not fb.ok and name in fb.message, fb
    fb = check(ex.id, own + 1)
    assert not fb.ok and sp.sstr(key) not in fb.message and sp.sstr(own) not in fb.message
    some = sorted(own.free_symbols, key=str)[0]
    fb = check(ex.id, own.subs(some, 1))
    assert not fb.ok and f"lacks the symbol(s) {some}" in fb.message
    for guess in (0, True, "m*g", sp.Eq(some, own), [own]):
        assert not check(ex.id, guess).ok, guess


def test_the_issue_cases_of_symbolic_answers():
    m, g, L, J = sp.symbols("m g L J")  # no assumptions
    assert check("01.2", m * g * L / (J + m * L**2)).ok
    mm, MM, gg, LL, JJ = sp.symbols("m M g L J")
    assert check("03.2", (mm + MM) * mm * gg * LL / ((mm + MM) * JJ + mm * MM * LL**2)).ok
    fb = check("01.2", 0)
    assert not fb.ok and "J" in fb.message  # names what is missing ...
    assert "differs" not in fb.message and "L**2" not in fb.message  # ... never the expression


@pytest.mark.parametrize("ex", CHOICE, ids=[e.id for e in CHOICE])
def test_choices_cannot_be_guessed_with_a_truth_value(ex):
    key = expected(ex.id)
    assert check(ex.id, key.upper()).ok and check(ex.id, f" {key} ").ok
    for letter in ex.options:
        if letter != key:
            fb = check(ex.id, letter)
            assert not fb.ok and fb.message == "not the right option"
    for guess in (True, np.bool_(True), "reproduced", 1, "z"):
        fb = check(ex.id, guess)
        assert not fb.ok and "letters" in fb.message
    assert ex.reason in check(ex.id, key).message  # the reason is marked by hand


def test_designs_are_judged_by_their_criterion():
    import numpy as np

    fb = check("13.4", lambda x_hat, k=None: float(np.asarray(x_hat) @ get("13.4").key.__globals__["_dead_zone_setup"]()[3]))
    assert not fb.ok and "third" in fb.message  # the uncompensated law
    assert "function" in check("13.4", 3.0).message
    for poles, words in (([-3, -4, -5], "four poles"), ([-3 + 3j, -3 + 1j, -4, -5], "conjugate"),
                         ([1, -2, -3, -4], "negative real part"), ([-40, -41, -42, -43], "V"),
                         (["a", "b", "c", "d"], "numbers")):
        fb = check("L4.2", poles)
        assert not fb.ok and words in fb.message, (poles, fb)


def test_margin_and_swing_up_designs_flip_on_their_criterion():
    """15.4 (a delay margin at 40 ms), 17.3 and L6.2 (a simulated swing-up): inputs on both sides."""
    from invpend.plant import paper

    assert check("15.4", expected("15.4")).ok
    fb = check("15.4", paper.table2()[1].poles)  # case 2 itself keeps about 7 ms at 40 ms
    assert not fb.ok and "less than 15 ms" in fb.message
    assert "conjugate" in check("15.4", [-3 + 3j, -3 + 1j, -4, -5]).message
    fb = check("17.3", (4.0, 2.0))  # the default pump needs more than the ±0.25 m rail
    assert not fb.ok and "not caught" in fb.message
    assert "two numbers" in check("17.3", 3.0).message and "positive" in check("17.3", (-1.0, 2.0)).message
    fb = check("L6.2", (4.0, 2.0))  # caught and held, but closer than 5 cm to the ±0.30 m switches
    assert not fb.ok and "5 cm" in fb.message


def test_messages_never_raise_for_odd_answers():
    odd = [object(), float("nan"), [1, "a"], np.array([np.inf]), sp.Symbol("x") + 1, lambda: 1, b"1", (..., ...)]
    for ex in COMPUTABLE:
        for a in odd:
            fb = check(ex.id, a)
            assert isinstance(fb, Feedback) and not fb.ok


def test_slip_detector_flips_at_its_tolerance():
    assert checks._slip(1000.0, 1e-6)
    assert checks._slip(1000.0 * (1 + 5e-4), 1e-6)
    assert not checks._slip(1000.0 * (1 + 5e-3), 1e-6)  # a thousand and a half per mille is no unit slip
    ok, msg = checks.compare_numeric(1.0 + 2e-6, 1.0, rtol=1e-6)
    assert not ok and "not within the tolerance" in msg and "10 %" not in msg
    assert checks.compare_numeric(1.0 + 0.5e-6, 1.0, rtol=1e-6)[0]


def test_a_complex_answer_to_a_real_question_is_named_and_a_rounding_size_imaginary_part_is_not():
    """A pole taken for a damping ratio (0.0112 + 0.001j): "a real number is asked", not "your value is not right";
    np.roots' real root with an imaginary part of rounding size is judged by its value, as a float is."""
    key = expected("05.2")
    fb = check("05.2", complex(key, 0.001))
    assert not fb.ok and "a real number is asked, got the complex number 0.0112" in str(fb)
    assert check("05.2", complex(key, 1e-18)).ok and check("05.2", complex(key, 0.0)).ok
    assert not check("05.2", complex(1.1 * key, 1e-18)).ok
    assert checks.compare_numeric(1 + 2j, 1 + 2j)[0]  # a complex key takes a complex answer


# --- the older self-checks --------------------------------------------------------------------


def test_legacy_checks_use_the_same_comparisons(capsys):
    assert check_close("E", 1.0 + 1e-9, 1.0) == "E: correct."
    assert "correct" in capsys.readouterr().out
    with pytest.raises(ExerciseError, match="sign is flipped"):
        check_close("E", [1.0, -2.0, 3.0], [1.0, 2.0, 3.0])
    with pytest.raises(ExerciseError, match="not answered yet"):
        check_close("E", ..., 1.0)
    with pytest.raises(ExerciseError, match="shape"):
        check_close("E", [1.0], [1.0, 2.0])
    x, y = sp.symbols("x y", positive=True)
    assert check_symbolic("S", (sp.Symbol("x") + sp.Symbol("y")) ** 2, x**2 + 2 * x * y + y**2)
    with pytest.raises(ExerciseError, match="lacks the symbol"):
        check_symbolic("S", x, x + y)
    check_shape("A", np.zeros((4, 4)), (4, 4))
    with pytest.raises(ExerciseError, match=r"shape \(4, 1\)"):
        check_shape("B", np.zeros(4), (4, 1))
    with pytest.raises(ExerciseError, match="must be negative"):
        check_true("T", False, "the real parts must be negative")


# --- the marking guide -----------------------------------------------------------------------


def _guide_sections():
    text = (NOTEBOOKS / "marking_guide.md").read_text(encoding="utf-8")
    sections = {}
    for block in re.split(r"^### ", text, flags=re.M)[1:]:
        head, _, body = block.partition("\n")
        m = re.match(r"(\S+) (?:reason )?\((\d+(?:\.\d+)?) points?\)", head)
        if m:
            key = m.group(1) + (" reason" if " reason " in head else "")
            sections[key] = (float(m.group(2)), body)
    return sections


def test_marking_guide_has_a_model_answer_and_rubric_for_every_hand_marked_part():
    sections = _guide_sections()
    for ex in CAT:
        want = [(ex.id, ex.points)] if not ex.computable else []
        if ex.reason:
            want.append((f"{ex.id} reason", ex.reason_points))
        for name, pts in want:
            assert name in sections, f"marking guide: no section for {name}"
            stated, body = sections[name]
            assert stated == pts, (name, stated, pts)
            assert "Model answer" in body, name
            crit = [float(x) for x in re.findall(r"^- \((\d+(?:\.\d+)?)\)", body, flags=re.M)]
            assert crit and sum(crit) == pts, (name, crit, pts)


def test_lecturers_guide_lists_every_exercise_with_its_points():
    text = (NOTEBOOKS / "README.md").read_text(encoding="utf-8")
    rows = {m.group(1): m.group(2) for m in re.finditer(r"^\| `([^`]+\.ipynb)` \| [^|]+ \| ([^|]+) \|", text, flags=re.M)}
    for ex in CAT:
        assert ex.notebook in rows, f"lecturer's guide: no points row for {ex.notebook}"
        want = f"{ex.id} {ex.points:g}" + (f"+{ex.reason_points:g}r" if ex.reason else "") + ("o" if not ex.computable else "")
        assert want in [s.strip() for s in rows[ex.notebook].split(",")], (ex.id, want, rows[ex.notebook])


# --- fair checks, and no oracle ----------------------------------------------------------------


def _edge(ok, lo, hi, n=80):
    """Bisection of the accept edge between an accepted ``lo`` and a rejected ``hi``."""
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def test_probing_the_check_finds_the_key_only_to_its_tolerance():
    """The accept edge lies on a grid fixed by the answer alone: keys that differ by a small part of
    the tolerance give the same edge, so bisection cannot recover the key to full precision."""
    rtol = 1e-6
    edges = []
    for key in (1.0, 1.0 + 1e-8, 1.0 + 3e-8):
        edges.append(_edge(lambda a, key=key: checks.compare_numeric(a, key, rtol)[0], key, key * 1.1))
    assert edges[0] == edges[1] == edges[2], edges
    # the comparison without the grid would flip at key·(1 + rtol), distinct for every key
    plain = [_edge(lambda a, key=key: abs(a - key) <= rtol * key, key, key * 1.1) for key in (1.0, 1.0 + 1e-8)]
    assert plain[0] != plain[1]
    # and the grid never rejects an answer within the tolerance, nor accepts one at three times it
    for key in (0.0123, 7.5, -3.3e4):
        assert checks.compare_numeric(key * (1 + 0.99 * rtol), key, rtol)[0]
        assert not checks.compare_numeric(key * (1 + 3 * rtol), key, rtol)[0]
    msg = checks.compare_numeric(1.05, 1.0, rtol)[1]
    assert "10 %" not in msg and "tolerance" in msg


def test_answers_rounded_to_four_figures_pass_and_three_do_not():
    for ex_id in ("05.2", "06.1", "04.1", "16.1"):
        key = float(expected(ex_id))
        four = float(f"{key:.4g}")
        assert check(ex_id, four).ok, (ex_id, four)
        assert check(ex_id, float(f"{key:.6g}")).ok
        assert not check(ex_id, key * (1 + 2e-3)).ok, ex_id  # beyond the fourth figure
    assert get("05.2").places == 4
    key = float(expected("05.2"))
    assert not check("05.2", key * (1 + 2e-3)).ok  # beyond half a unit of the fourth figure


def test_float32_answers_pass_where_float32_suffices():
    for ex_id in ("11.1", "12.1", "13.1"):
        key = np.asarray(expected(ex_id))
        assert check(ex_id, key.astype(np.float32)).ok, ex_id
        assert not check(ex_id, (key * 1.01).astype(np.float32)).ok, ex_id


def test_g_from_9_80_to_9_81_is_accepted_where_the_statement_gives_none():
    from invpend.analysis import estimation as es
    from invpend.plant import paper

    p = paper.table1()
    for g in (9.80, 9.805, 9.81):
        assert check("05.1", es.inertia_from_period(1.05, p.m, p.L, g)).ok, g
    assert not check("05.1", es.inertia_from_period(1.05, p.m, p.L, 9.90)).ok
    assert not check("05.1", es.inertia_from_period(1.05, p.m, p.L, 9.70)).ok
    for ex_id in ("05.3", "07.2", "17.1", "17.2"):
        assert get(ex_id).gs == (9.80, 9.81), ex_id
    assert get("L1.1").gs == ()  # the sheet names Table 1's g: a student's rig is told from a classmate's to 1e-6


def test_the_printed_period_formula_slip_is_named():
    from invpend.analysis import estimation as es
    from invpend.plant import paper

    p = paper.table1()
    fb = check("05.1", es.inertia_from_period_printed(1.05, p.m, p.L, p.g))
    assert not fb.ok and "(2π)²" in fb.message, fb.message


def test_choice_letters_in_brackets_pass():
    key = expected("03.3")
    for form in (key, key.upper(), f"({key})", f"{key})", f" [{key}] ", f"{key}."):
        assert check("03.3", form).ok, form
    other = next(k for k in get("03.3").options if k != key)
    assert not check("03.3", f"({other})").ok
    assert "letters" in check("03.3", "(bb)").message


def test_the_students_own_function_symbols_pass_in_01_1():
    t, L = sp.symbols("t L")
    x, theta = sp.Function("x")(t), sp.Function("theta")(t)
    assert check("01.1", sp.diff(x + L * sp.sin(theta), t, 2)).ok
    assert not check("01.1", sp.diff(x + L * sp.cos(theta), t, 2)).ok


def test_13_4_takes_a_shape_one_law_and_names_what_a_wrong_one_does():
    from invpend.course.exercises.key.nb13 import _dead_zone_setup

    K = _dead_zone_setup()[3]
    law = expected("13.4")
    assert check("13.4", lambda e, k: np.array([law(e, k)])).ok
    two = check("13.4", lambda e, k: np.array([1.0, 2.0]))
    assert not two.ok and "2 values" in two.message and "t must be" not in two.message, two.message
    raises = check("13.4", lambda e, k: 1 / 0)
    assert not raises.ok and "ZeroDivisionError" in raises.message, raises.message
    wild = check("13.4", lambda e, k: -20.0 * float(np.asarray(e) @ K))
    assert not wild.ok and "t must be" not in wild.message, wild.message


def test_no_student_version_keeps_an_output_that_prints_a_lab_answer():
    import nbformat

    from invpend.course.student import student_notebook

    for ex in [e for e in COMPUTABLE if e.id.startswith("L") and e.kind in ("numeric", "array")]:
        texts = _key_texts(expected(ex.id))
        nb = student_notebook(nbformat.read(NOTEBOOKS / ex.notebook, as_version=4))
        for i, cell in enumerate(nb.cells):
            printed = "".join(str(o.get("text", "")) + str(o.get("data", {}).get("text/plain", "")) for o in cell.get("outputs", []))
            leaked = [s for s in texts if s in printed]
            assert not leaked, (ex.id, ex.notebook, i, leaked)


def test_compare_to_key_is_the_checks_rule_once_the_key_is_known():
    """For every numeric and array exercise: the key itself passes, twice the key (or the key plus one
    where it is 0) fails, and each gets the verdict ``check`` gives; a design exercise is refused."""
    from invpend.course.exercises.core import compare_to_key

    for ex in catalogue():
        if ex.kind not in ("numeric", "array") or ex.givens or ex.gs:
            continue
        key = np.asarray(expected(ex.id))
        off = np.where(key == 0, key + 1.0, 2.0 * key)
        for answer in (key, off):
            value = answer.item() if ex.kind == "numeric" else answer
            ok = compare_to_key(ex, value, expected(ex.id))[0]
            assert ok == check(ex.id, value).ok == (answer is key), (ex.id, value)
    with pytest.raises(ValueError, match="design exercise"):
        compare_to_key(get("L4.2"), None, None)
