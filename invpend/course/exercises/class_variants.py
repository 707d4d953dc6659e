"""A class of variants, no two alike: every student's rig gives keys that no other student's match.

Drawn independently, two rigs of a class of 200 give keys that a check cannot tell apart on some
exercise (the key of one passes as the other's answer) in about one pair of a hundred; an answer
copied from such a neighbour would score and not be flagged. So the class is drawn in roster order:
each student takes the first of the keyed draws 0, 1, 2, ... (:func:`invpend.course.exercises.variants.variant`)
whose *fingerprint* (the keys of every variant exercise judged against a value, computed from the
draw's recordings) no earlier student's check accepts, and whose check accepts no earlier student's
(:func:`invpend.course.exercises.core.compare_to_key`, both ways). A student added at the end of the
roster changes nobody's rig; a student dropped or the rows reordered would, so
``student-version --variants`` writes the draws into OUT (:data:`~invpend.course.exercises.variants.DRAWS_FILE`),
and a roster with a ``draw`` column keeps each listed draw as it is.

The design exercises (L4.2, L6.2: a design judged by simulation on the student's plant) have no key
value to compare; a copied design that also works on the copier's plant cannot be told by value.
"""

from __future__ import annotations

from invpend.course.exercises import variants as _variants
from invpend.course.exercises.core import catalogue, compare_to_key, key_and_upper

__all__ = ["fingerprint_exercises", "fingerprint", "alike", "draw_class", "class_variants"]


def fingerprint_exercises() -> list:
    """The exercises of a fingerprint: those marked ``variant`` with a key value (numeric, array)."""
    return [e for e in catalogue() if e.variant and e.kind in ("numeric", "array")]


def fingerprint(v: _variants.Variant) -> dict:
    """{exercise id: (key, upper)} of :func:`fingerprint_exercises` on the recordings of the variant ``v``
    (:func:`~invpend.course.exercises.core.key_and_upper`; the recordings written to a temporary folder:
    about 1.5 s)."""
    with _variants.recordings(v):
        return {e.id: key_and_upper(e.id) for e in fingerprint_exercises()}


def alike(a: dict, b: dict) -> list:
    """The exercise ids on which the fingerprints ``a`` and ``b`` cannot be told apart: the check of one
    accepts a key of the other (either end of its range of g) as an answer, either way."""
    def accepts(f, g, ex):
        return any(compare_to_key(ex, value, *f[ex.id])[0] for value in g[ex.id] if value is not None)

    return [e.id for e in fingerprint_exercises() if accepts(a, b, e) or accepts(b, a, e)]


def draw_class(students, secret: bytes, draws: dict | None = None, max_tries: int = 50, progress=None) -> list:
    """[(Variant, fingerprint)] for the ids ``students`` in this order under the course ``secret``:
    each the first draw that is alike to no earlier student's (:func:`alike`); a student listed in
    ``draws`` ({id: draw}) keeps that draw. ``progress``, if given, is a text stream that gets a line
    per student drawn. A fingerprint is computed only where a comparison needs it: with every
    student's draw recorded, none is (and the fingerprints are None).

    Raises ValueError naming the student if none of ``max_tries`` draws differs from the students
    before (the ranges hold no more distinguishable rigs at the checks' tolerances).
    """
    draws = dict(draws or {})
    done: list = []  # [Variant, fingerprint or None]

    def earlier():
        for entry in done:
            if entry[1] is None:
                entry[1] = fingerprint(entry[0])
            yield entry[1]

    for k, sid in enumerate(students, 1):
        if sid in draws:
            done.append([_variants.variant(sid, secret, draws[sid]), None])
            continue
        for draw in range(max_tries):
            v = _variants.variant(sid, secret, draw)
            f = fingerprint(v)
            if not any(alike(f, g) for g in earlier()):
                break
        else:
            raise ValueError(f"student {sid!r}: none of {max_tries} draws of the rig gives keys that differ from every "
                             f"earlier student's ({len(done)}): the ranges hold no more rigs that the checks tell apart")
        done.append([v, f])
        if progress is not None:
            print(f"[{k}/{len(students)}] {sid}: rig draw {v.draw}", file=progress, flush=True)
    return [tuple(entry) for entry in done]


def class_variants(roster, secret_file, progress=None) -> dict:
    """{the grader's identity of each student: :class:`~invpend.course.exercises.variants.Variant`} of
    the roster CSV ``roster`` (its ``draw`` column, if any, kept: :func:`~invpend.course.exercises.variants.read_draws`)
    and the course secret in ``secret_file`` (:func:`~invpend.course.exercises.variants.read_secret`),
    drawn by :func:`draw_class`; ``progress`` as there."""
    secret = _variants.read_secret(secret_file)
    ids = _variants.read_roster(roster)
    drawn = draw_class(ids, secret, _variants.read_draws(roster), progress=progress)
    return {_variants.identity(v.student): v for v, _f in drawn}
