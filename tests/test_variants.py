"""Per-student variants: a keyed draw of each student's rig, recordings that hide it, a key and a
grader that follow it, and copying that is caught."""

from __future__ import annotations

import itertools
import os
import re
import shutil

import nbformat
import numpy as np
import pytest

import invpend
from invpend.analysis import estimation
from invpend import rig
from invpend.__main__ import main
from invpend.course.exercises import catalogue, check, class_variants as CV, expected, get, variants as V
from invpend.course.exercises.core import key_and_upper
from invpend.course.exercises.grader import FLAGGED, SHIPPED_RIG, grade
from invpend.course.exercises.sandbox import sandbox_problem
from invpend.rig.store import REPO

SECRET = b"course secret for the tests, 2026"
needs_bwrap = pytest.mark.skipif(sandbox_problem() is not None, reason=f"bubblewrap: {sandbox_problem()}")
VARIANT_IDS = [e.id for e in catalogue() if e.variant]


def _files(tmp_path, rows="id\nalice\nbob\n", secret="s" * 32):
    (tmp_path / "roster.csv").write_text(rows)
    (tmp_path / "secret.txt").write_text(secret)
    return tmp_path / "roster.csv", tmp_path / "secret.txt"


@pytest.fixture(scope="module")
def rigs(tmp_path_factory):
    """Three students' recordings (without the balancing log), written once."""
    root = tmp_path_factory.mktemp("rigs")
    out = {}
    for sid in ("alice", "bob", "carol"):
        v = V.variant(sid, SECRET)
        V.write_recordings(v, root / sid, balancing=False)
        out[sid] = (v, root / sid)
    return out


# --- the draw ---------------------------------------------------------------------------------


def test_a_variant_is_a_keyed_draw_inside_the_stated_ranges():
    a, a2, b = V.variant("alice", SECRET), V.variant("alice", SECRET), V.variant("bob", SECRET)
    assert a == a2  # the same id and secret: the same rig, on any machine
    other = V.variant("alice", SECRET + b"!")
    base = rig.TRUE_PARAMS
    for v in (a, b, other):
        for name in ("m", "L", "eps", "M", "mu", "G"):
            lo, hi = V.RANGES[name]
            assert lo <= getattr(v.params, name) / getattr(base, name) <= hi, name
        lo, hi = V.RANGES["J/m"]
        assert lo <= (v.params.J / v.params.m) / (base.J / base.m) <= hi
    for name in ("m", "J", "eps", "M", "mu", "G"):  # another student, another secret: another rig
        assert getattr(a.params, name) != getattr(b.params, name) != getattr(other.params, name)
    assert a.seeds != b.seeds and len(set(a.seeds.values())) == len(a.seeds)


def test_roster_and_secret_errors_are_one_line_and_name_the_problem(tmp_path):
    roster, secret = _files(tmp_path)
    assert V.read_roster(roster) == ["alice", "bob"] and len(V.read_secret(secret)) == 32
    cases = {
        "id\nalice\nAlice\n": "same student as 'alice'",
        "id\nalice\nalice\n": "same student as 'alice'",
        "id\nalice\n../evil\n": "not a safe folder name",
        "id\n.hidden\n": "not a safe folder name",
        "id,name\n,Ann\n": "line 2: empty id",
        "name\nalice\n": "no 'id' column",
        "id\n": "no student",
    }
    for text, message in cases.items():
        (tmp_path / "bad.csv").write_text(text)
        with pytest.raises(ValueError, match=re.escape(message)) as err:
            V.read_roster(tmp_path / "bad.csv")
        assert "\n" not in str(err.value)
    (tmp_path / "bad.csv").write_bytes(b"id\n\xff\xfe\n")
    with pytest.raises(ValueError, match="not UTF-8"):
        V.read_roster(tmp_path / "bad.csv")
    for text, message in {"": "is empty", "  \n": "is empty", "short": "fewer than 16"}.items():
        (tmp_path / "s.txt").write_text(text)
        with pytest.raises(ValueError, match=message):
            V.read_secret(tmp_path / "s.txt")
    with pytest.raises(ValueError, match="--secret-file must be a file"):
        V.read_secret(tmp_path / "missing.txt")


# --- the student's folder ------------------------------------------------------------------------


def test_student_version_writes_a_folder_per_student_that_hides_the_rig(tmp_path, capsys):
    roster, secret = _files(tmp_path)
    src = tmp_path / "course"
    (src / "lab").mkdir(parents=True)
    shutil.copy(REPO / "notebooks" / "lab" / "L1_pendulum_swing.ipynb", src / "lab")
    out = tmp_path / "out"
    assert main(["student-version", str(out), "--notebooks", str(src), "--variants", str(roster),
                 "--secret-file", str(secret)]) == 0
    for sid in ("alice", "bob"):
        folder = out / sid
        assert (folder / "notebooks" / "lab" / "L1_pendulum_swing.ipynb").is_file()
        logs = sorted((folder / "data" / "virtual_rig").glob("*.csv"))
        assert len(logs) == len(rig.virtual.SHIPPED_LOGS) + len(rig.virtual.SHIPPED_CONTROLLER_LOGS)
        p = V.variant(sid, b"s" * 32, V.read_draws(out / V.DRAWS_FILE)[sid]).params
        files = [f for f in (folder / "data" / "virtual_rig").iterdir() if f.is_file()]
        text = "\n".join(f.read_text() for f in files)
        said = "\n".join(line for f in files for line in f.read_text().splitlines() if not line[:1].isdigit())
        for name in ("J", "eps", "M", "mu"):  # in no form: not in full anywhere, not to four figures in a header
            value = getattr(p, name)
            assert repr(value) not in text, (sid, name)
            for shown in (f"{value:.3g}", f"{value:.4g}", f"{value:.5g}", f"{value:.3e}"):
                assert shown not in said, (sid, name, shown)
        assert "true_" not in text
        for f in logs:
            log = rig.read_log(f)
            assert log.synthetic and log.true_params is None  # still marked synthetic, the truth gone
        # in the student's folder the notebooks' lookup finds the student's own logs
        cwd = os.getcwd()
        try:
            os.chdir(folder / "notebooks" / "lab")
            assert rig.recording_or_virtual("pendulum_swing").parent == (folder / "data" / "virtual_rig").resolve() \
                or rig.recording_or_virtual("pendulum_swing").resolve().parent == (folder / "data" / "virtual_rig").resolve()
        finally:
            os.chdir(cwd)
    assert rig.recording_or_virtual("pendulum_swing").parent == rig.shipped_virtual_dir()  # elsewhere: the shipped log
    a = rig.read_log(out / "alice" / "data" / "virtual_rig" / "pendulum_swing.csv")
    b = rig.read_log(out / "bob" / "data" / "virtual_rig" / "pendulum_swing.csv")
    assert a.header["m_kg"] != b.header["m_kg"] and not np.array_equal(a.theta, b.theta)
    assert V.read_roster(out / V.DRAWS_FILE) == ["alice", "bob"]  # the lecturer's record of each rig's draw
    # a second run rewrites its own files; a file it did not write is refused
    assert main(["student-version", str(out), "--notebooks", str(src), "--variants", str(roster),
                 "--secret-file", str(secret)]) == 0
    (out / "bob" / "data" / "virtual_rig" / "pendulum_swing.csv").write_text("mine")
    assert main(["student-version", str(out), "--notebooks", str(src), "--variants", str(roster),
                 "--secret-file", str(secret)]) == 2
    assert (out / "bob" / "data" / "virtual_rig" / "pendulum_swing.csv").read_text() == "mine"
    capsys.readouterr()
    # bad input: one line, nothing written
    (tmp_path / "dup.csv").write_text("id\nann\nANN\n")
    assert main(["student-version", str(tmp_path / "o2"), "--notebooks", str(src), "--variants",
                 str(tmp_path / "dup.csv"), "--secret-file", str(secret)]) == 2
    err = capsys.readouterr().err.strip()
    assert "same student as 'ann'" in err and len(err.splitlines()) == 1 and not (tmp_path / "o2").exists()
    (tmp_path / "o3").mkdir()
    (tmp_path / "o3" / "secret.txt").write_text("s" * 32)
    assert main(["student-version", str(tmp_path / "o3"), "--notebooks", str(src), "--variants", str(roster),
                 "--secret-file", str(tmp_path / "o3" / "secret.txt")]) == 2
    assert "inside OUT" in capsys.readouterr().err


# --- the key follows the variant ------------------------------------------------------------------


def test_the_catalogue_says_which_exercises_follow_the_variant():
    assert VARIANT_IDS == ["L1.1", "L1.2", "L1.3", "L2.1", "L3.1", "L3.2", "L4.2", "L5.2", "L6.1", "L6.2"]
    assert all(get(i).notebook.startswith("lab/") for i in VARIANT_IDS)
    assert not get("05.1").variant and not get("L0.1").variant  # the paper's numbers, the calibration: common


def test_every_lab_sheet_check_holds_on_each_variant(rigs):
    """The lesson's checks of lab sheets L1-L3, with each variant's truth (hidden from the student)."""
    p1 = invpend.plant.paper.table1()
    T_pred = 2 * np.pi * np.sqrt(p1.inertia_pivot / (p1.m * p1.g * p1.L))
    for sid, (v, folder) in rigs.items():
        truth = v.params
        log = rig.read_log(folder / "pendulum_swing.csv")
        est = invpend.estimate_pendulum(log.t, log.theta, log.header["m_kg"], log.header["L_m"])
        assert abs(est.J / truth.J - 1) < 0.02 and abs(est.eps / truth.eps - 1) < 0.10, sid  # L1
        assert abs(est.period_undamped / T_pred - 1) < 0.02, sid
        run0, run1 = (rig.read_log(folder / f"{k}_2V.csv") for k in ("cart_constant_voltage", "cart_constant_voltage_added_mass"))
        G = rig.force_per_volt(run0)[0]
        e2 = estimation.estimate_cart_added_mass(run0.t, run0.x, run1.t, run1.x, run1.header["added_mass_kg"],
                                                 v=run0.header["voltage_V"], G=G)
        assert e2.run_added.tau > e2.run.tau and abs(e2.M - truth.M) < 3 * e2.std_M + 0.05 * truth.M, sid  # L2
        step = rig.read_log(folder / "cart_position_step_K1_50.csv")
        e3 = invpend.estimate_cart_step(step.t, step.x, K1=50.0, G=rig.force_per_volt(step)[0], step=step.header["step_m"])
        assert 0 < e3.zeta < 1 and abs(e3.mu / truth.mu - 1) < 0.12 and abs(e3.M / truth.M - 1) < 0.12, sid  # L3


def test_the_key_is_the_variants_and_a_copy_from_another_variant_fails(rigs):
    (a, fa), (b, fb) = rigs["alice"], rigs["bob"]
    keys_a = {}
    for ex_id in ("L1.1", "L1.3", "L2.1", "L3.2"):
        with V.recordings(a, fa):
            key_a = keys_a[ex_id] = expected(ex_id)
            assert check(ex_id, key_a).ok
        with V.recordings(b, fb):
            key_b = expected(ex_id)
            assert check(ex_id, key_b).ok and not check(ex_id, key_a).ok, ex_id  # alice's answer is wrong for bob
        with V.recordings(a, fa):
            assert not check(ex_id, key_b).ok and np.allclose(expected(ex_id), key_a, rtol=0, atol=0)
    assert not check("L1.1", keys_a["L1.1"]).ok  # outside the variant: the shipped rig's key
    # expected(id, variant=...) regenerates the variant where it is needed
    assert np.isclose(expected("L1.2", variant=a), expected("L1.2", m=round(a.params.m, 5), L=round(a.params.L, 5)))
    assert expected("05.1", variant=a) == expected("05.1")  # a common exercise: one key for all


def _fake_fingerprints(monkeypatch):
    """Fingerprints of one exercise (L1.2) in which every student's draw 0 gives the same key 1.0."""
    monkeypatch.setattr(CV, "fingerprint_exercises", lambda: [get("L1.2")])
    monkeypatch.setattr(CV, "fingerprint", lambda v: {"L1.2": (1.0 + (v.draw / 10 + ord(v.student[0]) / 1000 if v.draw else 0), None)})


def test_a_student_whose_keys_match_an_earlier_students_takes_the_next_draw(monkeypatch):
    _fake_fingerprints(monkeypatch)
    assert [v.draw for v, _f in CV.draw_class(["ann", "bob", "cid"], SECRET)] == [0, 1, 1]
    assert [v.draw for v, _f in CV.draw_class(["ann", "bob"], SECRET, draws={"bob": 0})] == [0, 0]  # a recorded draw is kept
    with pytest.raises(ValueError, match="student 'bob': none of 1 draws"):
        CV.draw_class(["ann", "bob"], SECRET, max_tries=1)
    assert V.variant("bob", SECRET, 1).params != V.variant("bob", SECRET).params
    for bad in (-1, 1.0, True, V.MAX_DRAW + 1):
        with pytest.raises(ValueError, match="draw must be an integer"):
            V.variant("bob", SECRET, bad)


def test_the_fingerprints_of_two_students_are_never_alike_and_one_is_alike_to_itself(rigs):
    """The keys of every variant exercise with a value, on alice's, bob's and carol's rigs: no exercise on
    which two of them could pass for each other (each exercise's own check, both ways); a fingerprint
    is alike to itself on every exercise, so the comparison can fail."""
    prints = {}
    for sid, (v, folder) in rigs.items():
        with V.recordings(v, folder):
            prints[sid] = {e.id: key_and_upper(e.id) for e in CV.fingerprint_exercises()}
    assert [e.id for e in CV.fingerprint_exercises()] == ["L1.1", "L1.2", "L1.3", "L2.1", "L3.1", "L3.2", "L5.2", "L6.1"]
    for a, b in itertools.combinations(prints, 2):
        assert CV.alike(prints[a], prints[b]) == [], (a, b)
    assert CV.alike(prints["alice"], prints["alice"]) == [e.id for e in CV.fingerprint_exercises()]
    mixed = {**prints["alice"], "L3.2": prints["bob"]["L3.2"]}
    assert CV.alike(prints["alice"], mixed) == [e.id for e in CV.fingerprint_exercises() if e.id != "L3.2"]


def test_the_roster_of_draws_keeps_every_rig_when_a_student_is_dropped(tmp_path, monkeypatch):
    _fake_fingerprints(monkeypatch)
    roster, secret = _files(tmp_path, rows="id,name\nann,A\nbob,B\ncid,C\n", secret=SECRET.decode())
    drawn = CV.class_variants(roster, secret)
    assert [v.draw for v in drawn.values()] == [0, 1, 1]
    (tmp_path / "draws.csv").write_text(V.format_draws(drawn.values()))
    assert V.read_draws(tmp_path / "draws.csv") == {"ann": 0, "bob": 1, "cid": 1}
    (tmp_path / "plain.csv").write_text("id\nbob\ncid\n")  # ann left the course: without the draws bob gets another rig
    assert CV.class_variants(tmp_path / "plain.csv", secret)["bob"].draw == 0
    (tmp_path / "dropped.csv").write_text("id,draw\nbob,1\ncid,1\n")  # with them every rig stays, nothing recomputed
    monkeypatch.setattr(CV, "fingerprint", lambda v: pytest.fail("a fingerprint computed with every draw recorded"))
    assert CV.class_variants(tmp_path / "dropped.csv", secret) == {k: drawn[k] for k in ("bob", "cid")}
    for text, message in {"id,draw\nbob,x\n": "line 2: draw 'x'", "id,draw\nbob,-1\n": "draw '-1'",
                          f"id,draw\nbob,{V.MAX_DRAW + 1}\n": "is not an integer from 0"}.items():
        (tmp_path / "bad.csv").write_text(text)
        with pytest.raises(ValueError, match=re.escape(message)):
            V.read_draws(tmp_path / "bad.csv")
    (tmp_path / "part.csv").write_text("id,draw\nbob,\ncid,1\n")  # an empty draw: drawn again
    assert V.read_draws(tmp_path / "part.csv") == {"cid": 1}


# --- grading ---------------------------------------------------------------------------------------

_L1 = r"""
import invpend
from invpend.analysis import estimation
from invpend import rig
from invpend.course.exercises import check
log = rig.read_log(rig.recording_or_virtual("pendulum_swing"))
m, L = log.header["m_kg"], log.header["L_m"]
est = invpend.estimate_pendulum(log.t, log.theta, m, L)
J_mine = {j_mine}
check("L1.1", J_mine)
J_rod = estimation.rod_inertia(m, 2 * L, about="centre")
check("L1.2", J_rod)
zeta_mine = est.damping_ratio
check("L1.3", zeta_mine)
"""


def _nb(source):
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(source)]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    return nb


@needs_bwrap
def test_grading_by_variant_flags_an_answer_from_another_students_rig(tmp_path, rigs):
    """bob works on his own rig: full points. carol hands in alice's L1.1 (alice's rig is not carol's):
    nothing for it, flagged with alice's name. dave hands in the shipped rig's answer (the course's
    published outputs show it): nothing, flagged. erin is not on the roster: not graded."""
    roster, secret = _files(tmp_path, rows="id\nalice\nbob\ncarol\ndave\n", secret=SECRET.decode())
    a_key = expected("L1.1", variant=V.variant("alice", SECRET))
    answers = {"bob": "estimation.inertia_from_period(est.period_undamped, m, L)", "carol": repr(float(a_key)),
               "dave": repr(float(expected("L1.1"))), "erin": "0.001"}
    for sid, j in answers.items():
        (tmp_path / "subs" / sid / "lab").mkdir(parents=True)
        nbformat.write(_nb(_L1.format(j_mine=j)), tmp_path / "subs" / sid / "lab" / "L1_pendulum_swing.ipynb")
    rows = grade(tmp_path / "subs", tmp_path / "marks", timeout=120, progress=None, variants=roster, secret_file=secret)
    got = {(r["student"], r["exercise"]): r for r in rows}
    assert [got["bob", i]["points"] for i in ("L1.1", "L1.2", "L1.3")] == [2, 2, 2], [got["bob", i] for i in ("L1.1", "L1.2")]
    assert got["carol", "L1.1"]["points"] == 0 and got["carol", "L1.1"]["feedback"].startswith(f"{FLAGGED} alice")
    assert got["carol", "L1.2"]["points"] == 2  # her own rig's rod formula: hers
    assert got["dave", "L1.1"]["points"] == 0 and SHIPPED_RIG in got["dave", "L1.1"]["feedback"]
    assert "not on the roster" in got["erin", "L1.1"]["feedback"]
    flags = (tmp_path / "marks" / "flags.csv").read_text()
    assert "carol" in flags and "dave" in flags and "bob" not in flags


def test_grade_refuses_a_bad_roster_in_one_line(tmp_path, capsys):
    roster, secret = _files(tmp_path, rows="id\nann\nann\n")
    (tmp_path / "subs" / "ann").mkdir(parents=True)
    assert main(["grade", str(tmp_path / "subs"), "--out", str(tmp_path / "marks"), "--variants", str(roster),
                 "--secret-file", str(secret), "--no-sandbox"]) == 2
    err = capsys.readouterr().err.strip()
    assert "same student as 'ann'" in err and len(err.splitlines()) == 1
    assert main(["grade", str(tmp_path / "subs"), "--out", str(tmp_path / "marks"), "--variants", str(roster),
                 "--no-sandbox"]) == 2
    assert "go together" in capsys.readouterr().err


# --- every variant teaches the same lesson: the data-driven lab sheets run on two students' rigs ----


def _execute(path, folder):
    """Run the notebook at ``path`` top to bottom on the recordings of ``folder`` (as in a student's own
    folder): (the cells that raised, the text the cells printed)."""
    from nbclient import NotebookClient

    nb = nbformat.read(path, as_version=4)
    NotebookClient(nb, timeout=600, allow_errors=True, kernel_name="python3",
                   resources={"metadata": {"path": str(path.parent)}}).execute(
        env={**os.environ, rig.VIRTUAL_DIR_ENV: str(folder), "MPLBACKEND": "Agg"})
    errors = [(i, o.get("ename"), o.get("evalue")) for i, c in enumerate(nb.cells) if c.cell_type == "code"
              for o in c.get("outputs", []) if o.get("output_type") == "error"]
    text = "\n".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    return errors, text


@pytest.mark.parametrize("name", ["06_estimation_cart", "08_pole_placement"])
def test_the_estimation_notebooks_run_on_a_students_rig_without_the_shipped_truth(rigs, name):
    """Notebooks 06 and 08 on alice's rig: no cell raises, no assertion fails, and the estimates
    are never set beside the shipped rig's true values (alice's differ, and hers are hidden)."""
    _, folder = rigs["alice"]
    errors, text = _execute(REPO / "notebooks" / f"{name}.ipynb", folder)
    assert not errors, errors
    shipped = rig.TRUE_PARAMS
    assert f"true {shipped.M}" not in text and f"true {shipped.mu}" not in text and "true:" not in text
    stored = nbformat.read(REPO / "notebooks" / f"{name}.ipynb", as_version=4)  # run on the shipped rig
    text = "\n".join(o.get("text", "") for c in stored.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert f"true {shipped.M}" in text or "true:" in text  # which shows its truth: the check above can fail


@pytest.mark.parametrize("sheet", ["L1_pendulum_swing", "L2_cart_constant_voltage", "L3_cart_position_loop"])
def test_the_lab_sheets_run_and_their_checks_pass_on_two_variants(rigs, sheet):
    """Each sheet executed top to bottom on alice's and on bob's rig (as in their own folders): no cell
    raises, and the sheet analysed that student's recordings (L1 prints the student's m)."""
    from nbclient import NotebookClient

    for sid in ("alice", "bob"):
        v, folder = rigs[sid]
        errors, text = _execute(REPO / "notebooks" / "lab" / f"{sheet}.ipynb", folder)
        assert not errors, (sid, errors)
        assert "checks passed" in text and "virtual rig (synthetic)" in text, sid
        if sheet.startswith("L1"):
            assert f"m = {round(v.params.m, 5):g} kg" in text, sid


def _five_step_M_spread(settings) -> float:
    """Notebook 06's K1 lesson on a rig: the relative spread of the five-step M over K1 = 20, 50, 100
    (the shipped logs' steps and seeds, made on ``settings``)."""
    M_hat = []
    for name, kind, inputs, seed in rig.virtual.SHIPPED_LOGS:
        if kind == "cart_position_step":
            _header, c = rig.virtual.simulate_experiment(kind, settings, seed=seed, **inputs)
            M_hat.append(invpend.estimate_cart_step(c["t"], c["x"], K1=inputs["K1"], G=settings.params.G, step=inputs["step"]).M)
    assert len(M_hat) == 3
    return (max(M_hat) - min(M_hat)) / min(M_hat)


def test_notebook_06s_k1_lesson_holds_on_a_students_rig_and_fails_without_friction(rigs):
    """06 asserts that the five-step M moves by more than 2 % over K1 = 20, 50, 100, the sign of the
    dead zone and the Coulomb friction that (32) lacks: it holds on alice's rig and on the shipped one,
    and on the same rig without either the three estimates agree to within 2 %, so the check can fail."""
    shipped = rig.VIRTUAL_RIG
    alice = shipped.replace(params=rigs["alice"][0].params)
    assert _five_step_M_spread(shipped) > 0.02 and _five_step_M_spread(alice) > 0.02
    assert _five_step_M_spread(alice.replace(cart_coulomb_N=0.0, dead_zone_V=0.0)) < 0.02


def test_l3s_band_fails_at_the_smallest_gain_and_the_variant_answers_need_six_figures(rigs):
    """L3's 12 % band on μ holds at K1 = 50 on the shipped rig and fails at K1 = 20 (the friction's
    bias); a variant answer rounded to four figures is refused where six figures pass."""
    errs = {}
    for K1 in (20.0, 50.0):
        log = rig.read_log(rig.recording_or_virtual("cart_position_step", K1=K1))
        est = invpend.estimate_cart_step(log.t, log.x, K1=K1, G=rig.force_per_volt(log)[0], step=log.header["step_m"])
        errs[K1] = est.mu / log.true_params.mu - 1
    assert abs(errs[50.0]) < 0.12 < abs(errs[20.0]), errs
    v, folder = rigs["alice"]
    with V.recordings(v, folder):
        key = float(expected("L1.2"))
        assert check("L1.2", float(f"{key:.6g}")).ok and not check("L1.2", float(f"{key:.4g}")).ok
