"""Every student their own rig: per-student variants of the virtual rig.

A *variant* is one student's virtual rig: its true parameters m, L, J, ε, M, μ, G drawn inside
:data:`RANGES` (around :data:`invpend.rig.TRUE_PARAMS`, the shipped rig) and the noise seed of
each recording, all from a keyed hash (HMAC-SHA256) of the student's id, the lecturer's course
secret and a draw number. The same id, secret and draw give the same rig on every machine; without
the secret nobody can compute a student's parameters. Which draw each student of a class takes (the
first whose keys no earlier student's check accepts) is :mod:`invpend.course.exercises.class_variants`'s
rule; ``student-version --variants`` records it in :data:`DRAWS_FILE`.

``python -m invpend student-version OUT --variants ROSTER.csv --secret-file FILE`` writes
``OUT/<id>/`` for each student: the students' version of the course (:mod:`invpend.course.student`) and,
in ``data/virtual_rig/``, that student's own SYNTHETIC recordings (the shipped set of
:data:`invpend.rig.virtual.SHIPPED_LOGS` and the balancing log, made on the student's rig with the
student's seeds) with :data:`invpend.rig.VARIANT_MARK` beside them: there,
:func:`invpend.rig.recording_or_virtual` returns the student's own logs, so the notebooks need no
change. The logs say ``synthetic: true`` and carry none of the true values: what a student can
read is what a real rig gives (m and L as a balance and a caliper give them, 0.01 g and 0.01 mm; G
from the motor's data sheet, three figures).

The key follows the variant: the exercises marked ``variant`` in the catalogue (those computed
from the student's recordings) are judged against the recordings of the student's variant
(:func:`recordings`), regenerated from the roster and the secret, never stored. The others (the
paper's printed numbers, the shipped rig of the notebooks' text) are common to the class.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import hashlib
import hmac
import os
import re
import tempfile
import unicodedata
from pathlib import Path

from invpend.base.files import write_files
from invpend.plant.params import PendulumParams
from invpend.rig import logs as rig_logs, store, virtual
from invpend.rig.controller import ControllerConfig

__all__ = ["RANGES", "Variant", "read_roster", "read_draws", "read_secret", "variant", "recordings",
           "recording_files", "write_recordings", "identity", "describe_ranges", "format_draws", "DRAWS_FILE",
           "MAX_STUDENTS", "MAX_DRAW"]

#: The range of each true parameter of a student's rig, as factors of the shipped rig's
#: (:data:`invpend.rig.TRUE_PARAMS`). Chosen so that the lab sheets' checks hold (tests/test_variants.py
#: on three rigs; benchmarks/bench_variants.py on 200): the free swing's period stays within
#: 2 % of Table 1's prediction (lab sheet L1 checks it), so J moves with m and L by 1 % at most;
#: ε keeps the hanging pendulum lightly damped (ζ_p 0.008 to 0.013) and the swing-up of L6 possible; the cart's M, μ and G keep the
#: position loop of fig. 4 underdamped and the identified plant balanced by the sheets' poles.
RANGES = {
    "m": (0.85, 1.15),    # pendulum mass
    "L": (0.99, 1.01),    # pivot to centre of mass
    "J/m": (0.97, 1.03),  # J about the centre of mass, per kg of pendulum
    "eps": (0.75, 1.20),  # viscous pivot friction (above 1.2 the swing-up of L6 fails for some rigs)
    "M": (0.88, 1.12),    # equivalent cart mass
    "mu": (0.88, 1.12),   # equivalent viscous cart friction
    "G": (0.92, 1.08),    # force per volt
}

#: At most this many students in one roster (the roster is read whole).
MAX_STUDENTS = 5000
#: The largest draw number of a student's rig (:func:`variant`).
MAX_DRAW = 999
_MAX_ROSTER_BYTES = 2_000_000
_MIN_SECRET = 16
#: A student id is a folder name: letters, digits, ``_`` ``.`` ``-``, starting with a letter or digit.
_SAFE_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
_DOMAIN = b"invpend variant 1"


def identity(name: str) -> str:
    """The student's identity that the grader uses (a folder name or a file-name prefix folded to lower
    case, every run of characters other than letters and digits made one ``_``)."""
    s = unicodedata.normalize("NFKC", str(name)).casefold()
    return re.sub(r"[\W_]+", "_", s).strip("_")


@dataclasses.dataclass(frozen=True)
class Variant:
    """One student's virtual rig: ``student`` (the id), ``params`` (the truth, never written to the
    student's folder), ``seeds``, a noise seed per recording (file name -> seed), and ``draw``, which
    of the student's keyed draws it is (:mod:`invpend.course.exercises.class_variants` takes a later
    one where the first would give keys alike to another student's)."""

    student: str
    params: PendulumParams
    seeds: dict
    draw: int = 0

    @property
    def rig(self) -> virtual.VirtualRig:
        """The virtual rig with this student's plant (the other settings are the shipped rig's)."""
        return virtual.VIRTUAL_RIG.replace(params=self.params)


def _uniform(secret: bytes, student: str, name: str) -> float:
    """A number in [0, 1) from HMAC-SHA256(secret, student id, name): the one source of a variant's draws."""
    msg = _DOMAIN + b"\0" + student.encode("utf-8") + b"\0" + name.encode("utf-8")
    return int.from_bytes(hmac.new(secret, msg, hashlib.sha256).digest()[:8], "big") / 2.0**64


def variant(student: str, secret: bytes, draw: int = 0) -> Variant:
    """The variant of ``student`` under the course ``secret`` (bytes, see :func:`read_secret`): the
    student's keyed draw number ``draw`` (0 to :data:`MAX_DRAW`; each is an independent draw of
    every parameter and seed)."""
    if not isinstance(student, str) or not _SAFE_ID.fullmatch(student):
        raise ValueError(f"student must be a safe id (letters, digits, _ . -), got {student!r}")
    if not isinstance(secret, bytes) or len(secret) < _MIN_SECRET:
        raise ValueError(f"secret must be at least {_MIN_SECRET} bytes")
    if isinstance(draw, bool) or not isinstance(draw, int) or not 0 <= draw <= MAX_DRAW:
        raise ValueError(f"draw must be an integer from 0 to {MAX_DRAW}, got {draw!r}")
    suffix = f" draw {draw}" if draw else ""

    def factor(name):
        lo, hi = RANGES[name]
        return lo + (hi - lo) * _uniform(secret, student, name + suffix)

    base = virtual.TRUE_PARAMS
    m = base.m * factor("m")
    params = base.replace(m=m, L=base.L * factor("L"), J=base.J / base.m * factor("J/m") * m, eps=base.eps * factor("eps"),
                          M=base.M * factor("M"), mu=base.mu * factor("mu"), G=base.G * factor("G"))
    names = [row[0] for row in virtual.SHIPPED_LOGS] + [row[0] for row in virtual.SHIPPED_CONTROLLER_LOGS]
    seeds = {name: int(_uniform(secret, student, "seed " + name + suffix) * 2**31) for name in names}
    return Variant(student, params, seeds, draw)


def read_secret(path) -> bytes:
    """The course secret from the file ``path`` (its bytes, surrounding whitespace stripped);
    ValueError if the file is missing, empty or shorter than 16 bytes."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"--secret-file must be a file holding the course secret, got {str(p)!r}")
    if p.stat().st_size > 10_000:
        raise ValueError(f"--secret-file {str(p)!r} is larger than 10 kB: a secret is one line")
    secret = p.read_bytes().strip()
    if not secret:
        raise ValueError(f"--secret-file {str(p)!r} is empty: write a secret into it, e.g. "
                         "python -c \"import secrets; print(secrets.token_hex(32))\" > FILE")
    if len(secret) < _MIN_SECRET:
        raise ValueError(f"--secret-file {str(p)!r}: the secret has {len(secret)} characters, fewer than {_MIN_SECRET}; "
                         "use python -c \"import secrets; print(secrets.token_hex(32))\"")
    return secret


def read_roster(path) -> list[str]:
    """The student ids of the roster CSV at ``path`` (a header row with an ``id`` column; a ``draw``
    column is read by :func:`read_draws`, other columns are kept out), in file order.

    ValueError naming the problem: no such file, not UTF-8 text, no ``id`` column, an empty id, an
    id that is no safe folder name (letters, digits, ``_ . -``; 64 at most), two ids that the
    grader would take for one student (``Alice`` and ``alice``), no student, more than
    :data:`MAX_STUDENTS`, a ``draw`` that is not an integer from 0 to :data:`MAX_DRAW`.
    """
    return [sid for sid, _draw in _roster_rows(path)]


def read_draws(path) -> dict:
    """{id: draw} of the roster CSV at ``path`` for the students whose ``draw`` column holds a number
    (the roster that ``student-version --variants`` writes, :data:`DRAWS_FILE`); empty if there is no
    such column. Errors as :func:`read_roster`."""
    return {sid: draw for sid, draw in _roster_rows(path) if draw is not None}


#: The roster with each student's draw that ``student-version --variants`` writes into OUT (a name no
#: student id can take: ids start with a letter or digit); grading with it keeps every student's rig
#: whatever later becomes of the roster (a student dropped, the rows sorted).
DRAWS_FILE = "_roster_draws.csv"


def format_draws(class_variants) -> str:
    """The text of :data:`DRAWS_FILE`: ``id,draw`` for each :class:`Variant` of ``class_variants``
    (an iterable, in roster order)."""
    return "id,draw\n" + "".join(f"{v.student},{v.draw}\n" for v in class_variants)


def _roster_rows(path) -> list[tuple]:
    """[(id, draw or None)] of the roster CSV at ``path``, checked as :func:`read_roster` says."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"--variants must be a roster CSV file, got {str(p)!r}")
    if p.stat().st_size > _MAX_ROSTER_BYTES:
        raise ValueError(f"--variants {str(p)!r} is larger than {_MAX_ROSTER_BYTES // 1_000_000} MB")
    try:
        text = p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ValueError(f"--variants {str(p)!r} is not UTF-8 text (byte {exc.start})") from None
    reader = csv.DictReader(text.splitlines())
    fields = [f.strip().lower() for f in (reader.fieldnames or [])]
    if "id" not in fields:
        raise ValueError(f"--variants {str(p)!r}: the header row has no 'id' column (got {reader.fieldnames!r})")
    column = reader.fieldnames[fields.index("id")]
    draw_column = reader.fieldnames[fields.index("draw")] if "draw" in fields else None
    rows, seen = [], {}
    for line, row in enumerate(reader, 2):
        sid = (row.get(column) or "").strip()
        if not sid:
            raise ValueError(f"--variants {p.name} line {line}: empty id")
        if not _SAFE_ID.fullmatch(sid) or sid in (".", ".."):
            raise ValueError(f"--variants {p.name} line {line}: id {sid!r} is not a safe folder name "
                             "(letters, digits, _ . -, starting with a letter or digit, 64 at most)")
        same = identity(sid)
        if same in seen:
            raise ValueError(f"--variants {p.name} line {line}: id {sid!r} is the same student as {seen[same][0]!r} "
                             f"of line {seen[same][1]} (the grader folds case and punctuation)")
        seen[same] = (sid, line)
        draw = (row.get(draw_column) or "").strip() if draw_column else ""
        if draw and not (draw.isascii() and draw.isdigit() and int(draw) <= MAX_DRAW):
            raise ValueError(f"--variants {p.name} line {line}: draw {draw!r} is not an integer from 0 to {MAX_DRAW}")
        rows.append((sid, int(draw) if draw else None))
        if len(rows) > MAX_STUDENTS:
            raise ValueError(f"--variants {p.name}: more than {MAX_STUDENTS} students")
    if not rows:
        raise ValueError(f"--variants {p.name}: no student in the roster")
    return rows


# ------------------------------------------------------------------------- the student's recordings

_NOTE = ("SYNTHETIC DATA from this student's own virtual rig (invpend), not a measurement.\n{kind}.\n"
         "The rig's true parameters are not in this file: estimate them.")


def _student_header(header: dict, kind_note: str, params: PendulumParams) -> dict:
    """A virtual-rig header without the truth: no true_* keys, no seed; m, L as measured, G from the data sheet."""
    out = {k: v for k, v in header.items() if not k.startswith("true_") and k != "virtual_seed"}
    out["notes"] = _NOTE.format(kind=kind_note)
    out["rig"] = "invpend virtual rig, a student's own (student-version --variants)"
    if "m_kg" in out:
        out["m_kg"] = round(params.m, 5)
        out["L_m"] = round(params.L, 5)
    out["G_N_per_V"] = float(f"{params.G:.3g}")
    return out


def recording_files(v: Variant, balancing: bool = True) -> dict:
    """{file name: text} of the recordings of the variant ``v`` and the folder's README (SYNTHETIC,
    no truth).

    ``balancing=False`` leaves out the balancing log (the controller's run, the slowest to make),
    which no exercise's key reads."""
    rig = v.rig
    files = {}
    for name, kind, inputs, _seed in virtual.SHIPPED_LOGS:
        header, columns = virtual.simulate_experiment(kind, rig, seed=v.seeds[name], **inputs)
        kind_note = header["notes"].splitlines()[1].rstrip(".")  # what the experiment was (the truth is on line 3)
        files[name] = rig_logs.format_log(_student_header(header, kind_note, v.params), columns)
    for name, case, tilt, duration, _seed, tap in virtual.SHIPPED_CONTROLLER_LOGS if balancing else ():
        header, columns = virtual.controller_run(ControllerConfig.from_table2(case), duration, settings=rig,
                                                 x0=(0.0, tilt, 0.0, 0.0), seed=v.seeds[name], disturbance=tap)
        note = f"Table 2 case {case}'s printed gains balancing the pendulum, a tap at {tap[0]:g} s"
        files[name] = rig_logs.format_log(_student_header(header, note, v.params), columns)
    files["README.md"] = (
        "# data/virtual_rig: your own virtual rig (SYNTHETIC)\n\n"
        "These recordings were made for you by the course's virtual rig, a simulation: every file says\n"
        "`synthetic: true`. Your rig's parameters differ a little from everyone else's and from Table 1;\n"
        "they are in no file: estimating them is the lab's work. The notebooks read these files where\n"
        "they read the virtual rig's logs. Your own real recordings go into `data/rig/`.\n")
    files[store.VARIANT_MARK] = "a student's own virtual rig, written by python -m invpend student-version --variants\n"
    return files


@contextlib.contextmanager
def recordings(v: Variant | None, folder=None):
    """The lookup of recordings pointed at variant ``v``'s own virtual rig while the block runs
    (``$INVPEND_VIRTUAL_DIR``; the recordings written to ``folder`` unless it holds them already,
    else to a temporary folder; without the balancing log, which no key reads); ``v=None`` changes
    nothing. Yields the folder (or None). Not for threads: it sets an environment variable."""
    if v is None:
        yield None
        return
    with contextlib.ExitStack() as stack:
        if folder is None:
            folder = stack.enter_context(tempfile.TemporaryDirectory(prefix="invpend-variant-"))
        folder = Path(folder)
        if not (folder / store.VARIANT_MARK).is_file():
            write_recordings(v, folder, balancing=False)
        old = os.environ.get(store.VIRTUAL_DIR_ENV)
        os.environ[store.VIRTUAL_DIR_ENV] = str(folder)
        try:
            yield folder
        finally:
            if old is None:
                os.environ.pop(store.VIRTUAL_DIR_ENV, None)
            else:
                os.environ[store.VIRTUAL_DIR_ENV] = old


def write_recordings(v: Variant, folder, force: bool = False, balancing: bool = True) -> list[Path]:
    """Write the recordings of the variant ``v`` into ``folder`` (the manifest rule of
    :mod:`invpend.base.files`; ``force`` replaces the files that rule would refuse);
    ``balancing`` as in :func:`recording_files`."""
    return write_files(Path(folder), recording_files(v, balancing), force=force, what="student's virtual-rig folder")


def describe_ranges() -> str:
    """The ranges of :data:`RANGES` in SI units around the shipped rig (for --help and the guide)."""
    base = virtual.TRUE_PARAMS
    values = {"m": base.m, "L": base.L, "J/m": base.J / base.m, "eps": base.eps, "M": base.M, "mu": base.mu, "G": base.G}
    return "; ".join(f"{k} {values[k] * lo:.4g} to {values[k] * hi:.4g}" for k, (lo, hi) in RANGES.items())

