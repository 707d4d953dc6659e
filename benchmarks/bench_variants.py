"""Every variant teaches the same lesson, and no two are alike (not a test; slow).

    python benchmarks/bench_variants.py [--n 200] [--execute 0] [--secret-file FILE]

For N students of a made-up roster (ids s000, s001, ...; the secret of FILE, else a fixed one):

- writes each student's recordings (``invpend.course.exercises.variants``) and checks the lab sheets'
  checks on them with the student's truth (hidden from the student): L1's J within 2 %, ε within
  10 %, period within 2 % of Table 1's prediction; L2's M within 3 standard errors + 5 %; L3's μ
  and M within 12 %; notebook 06's five-step M moves by more than 2 % over K1 = 20, 50, 100; the reference answers
  of the design exercises (L4.2, L6.2) pass each variant;
- draws the class (``invpend.course.exercises.class_variants.draw_class``: each student the first draw
  whose keys no earlier student's check accepts) and counts, per exercise, the pairs of students whose
  keys the checks cannot tell apart (``class_variants.alike``), the pairs that clash on every variant
  exercise of a sheet, and the pairs that would be alike with every student's first draw;
- with ``--execute K``, runs the data-driven notebooks (05, 06, 07, lab L1 to L6) of the first K
  students in their own folder's rig and counts the cells that raise.

Prints the figures and the time per student. The machine is shared; read times as upper bounds.
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

import invpend  # noqa: E402
from invpend.analysis import estimation
from invpend import rig  # noqa: E402
from invpend.course.exercises import check, class_variants as CV, expected, variants as V  # noqa: E402

NOTEBOOKS = ["05_estimation_pendulum.ipynb", "06_estimation_cart.ipynb", "07_table1.ipynb"] + \
    [f"lab/{n}" for n in ("L1_pendulum_swing.ipynb", "L2_cart_constant_voltage.ipynb", "L3_cart_position_loop.ipynb",
                          "L4_balancing.ipynb", "L5_sampling_period.ipynb", "L6_swing_up.ipynb")]


def lesson_failures(v: V.Variant, folder: Path) -> list[str]:
    """The lab sheets' checks that fail on this variant (with its truth)."""
    bad = []
    truth = v.params
    p1 = invpend.plant.paper.table1()
    T_pred = 2 * np.pi * np.sqrt(p1.inertia_pivot / (p1.m * p1.g * p1.L))
    log = rig.read_log(folder / "pendulum_swing.csv")
    est = invpend.estimate_pendulum(log.t, log.theta, log.header["m_kg"], log.header["L_m"])
    if not (abs(est.J / truth.J - 1) < 0.02 and abs(est.eps / truth.eps - 1) < 0.10):
        bad.append(f"L1 J {est.J / truth.J - 1:+.2%} eps {est.eps / truth.eps - 1:+.1%}")
    if not abs(est.period_undamped / T_pred - 1) < 0.02:
        bad.append(f"L1 period {est.period_undamped / T_pred - 1:+.2%} from Table 1's")
    run0, run1 = (rig.read_log(folder / f"{k}_2V.csv") for k in ("cart_constant_voltage", "cart_constant_voltage_added_mass"))
    e2 = estimation.estimate_cart_added_mass(run0.t, run0.x, run1.t, run1.x, run1.header["added_mass_kg"],
                                             v=run0.header["voltage_V"], G=rig.force_per_volt(run0)[0])
    if not abs(e2.M - truth.M) < 3 * e2.std_M + 0.05 * truth.M:
        bad.append(f"L2 M {e2.M / truth.M - 1:+.1%}")
    step = rig.read_log(folder / "cart_position_step_K1_50.csv")
    e3 = invpend.estimate_cart_step(step.t, step.x, K1=50.0, G=rig.force_per_volt(step)[0], step=step.header["step_m"])
    if not (abs(e3.mu / truth.mu - 1) < 0.12 and abs(e3.M / truth.M - 1) < 0.12):
        bad.append(f"L3 mu {e3.mu / truth.mu - 1:+.1%} M {e3.M / truth.M - 1:+.1%}")
    M_hat = []
    for K1 in (20.0, 50.0, 100.0):  # notebook 06: the five-step M depends on K1 (more than 2 %)
        lg = rig.read_log(folder / f"cart_position_step_K1_{K1:g}.csv")
        M_hat.append(invpend.estimate_cart_step(lg.t, lg.x, K1=K1, G=rig.force_per_volt(lg)[0], step=lg.header["step_m"]).M)
    if not (max(M_hat) - min(M_hat)) / min(M_hat) > 0.02:
        bad.append(f"06 M over K1 = 20, 50, 100 within 2 %: {', '.join(f'{M:.4g}' for M in M_hat)}")
    for ex_id in ("L4.2", "L6.2"):
        fb = check(ex_id, expected(ex_id))
        if not fb.ok:
            bad.append(f"{ex_id} reference answer: {fb.message}")
    return bad


def execute(folder: Path, course: Path) -> dict:
    """{notebook: (cells that raised, solution checks not "correct")} for the data-driven notebooks run on
    ``folder``'s rig (a solution cell's ``check`` on the student's own rig must say correct)."""
    import nbformat
    from nbclient import NotebookClient

    out = {}
    for name in NOTEBOOKS:
        nb = nbformat.read(course / name, as_version=4)
        client = NotebookClient(nb, timeout=900, allow_errors=True, kernel_name="python3",
                                resources={"metadata": {"path": str((course / name).parent)}})
        client.execute(env={**os.environ, rig.VIRTUAL_DIR_ENV: str(folder), "MPLBACKEND": "Agg"})
        outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
        texts = [o.get("text", "") + "".join(o.get("data", {}).get("text/plain", "")) for o in outputs]
        raised = sum(1 for c in nb.cells if c.cell_type == "code"
                     and any(o.get("output_type") == "error" for o in c.get("outputs", [])))
        wrong = sum(1 for t in texts for line in t.splitlines()
                    if line.startswith("Exercise ") and ": correct" not in line and "not answered yet" not in line
                    and "open exercise" not in line)
        out[name] = (raised, wrong)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--execute", type=int, default=0, help="run the data-driven notebooks for the first K students")
    ap.add_argument("--secret-file", default=None)
    a = ap.parse_args()
    secret = V.read_secret(a.secret_file) if a.secret_file else b"the benchmark's course secret, fixed"
    ids = [f"s{k:03d}" for k in range(a.n)]
    exercises = CV.fingerprint_exercises()
    keys, failures = {}, {}
    t0 = time.monotonic()
    drawn = CV.draw_class(ids, secret)
    t_draw = time.monotonic() - t0
    redrawn = [(v.student, v.draw) for v, _f in drawn if v.draw]
    print(f"the class drawn in {t_draw:.0f} s ({t_draw / a.n:.1f} s per student); {len(redrawn)} students took a later "
          f"draw: {', '.join(f'{s} ({d})' for s, d in redrawn[:10])}", flush=True)
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="bench-variants-") as tmp:
        for k, (v, fingerprint) in enumerate(drawn):
            sid = v.student
            folder = Path(tmp) / sid
            V.write_recordings(v, folder, balancing=k < a.execute)
            keys[sid] = fingerprint
            with V.recordings(v, folder):
                bad = lesson_failures(v, folder)
            if bad:
                failures[sid] = bad
            if k < a.execute:
                raised = execute(folder, REPO / "notebooks")
                print(f"{sid} (draw {v.draw}): (cells raising, solution checks not correct) {raised}", flush=True)
            if (k + 1) % 20 == 0:
                print(f"[{k + 1}/{a.n}] {(time.monotonic() - t0) / (k + 1):.1f} s per student", flush=True)
        elapsed = time.monotonic() - t0
        print(f"\n{a.n} students, {elapsed / a.n:.1f} s per student (recordings and checks; the draw above)")
        print(f"lesson checks failing: {len(failures)} of {a.n} students")
        for sid, bad in list(failures.items())[:10]:
            print(f"  {sid}: {'; '.join(bad)}")
        pairs = list(itertools.combinations(ids, 2))
        clash = {e.id: set() for e in exercises}
        for s, o in pairs:  # either's key (either end of its range of g) passing the other's check
            for ex_id in CV.alike(keys[s], keys[o]):
                clash[ex_id].add((s, o))
        first = {**keys, **{s: CV.fingerprint(V.variant(s, secret)) for s, _d in redrawn}}  # everyone's draw 0
        independent = sum(bool(CV.alike(first[s], first[o])) for s, o in pairs)
        print(f"\nwith every student's first draw (independent draws) {independent} pairs would be alike")
        print(f"\npairs of students ({len(pairs)}) whose keys the check cannot tell apart:")
        for e in exercises:
            print(f"  {e.id} ({e.kind}, rtol {e.rtol:g}, {e.places} figures): {len(clash[e.id])}")
        for sheet in sorted({e.id.split('.')[0] for e in exercises}):
            ids_ = [e.id for e in exercises if e.id.startswith(sheet + ".")]
            every = set.intersection(*(clash[i] for i in ids_))
            print(f"  {sheet}, every variant exercise at once ({', '.join(ids_)}): {len(every)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
