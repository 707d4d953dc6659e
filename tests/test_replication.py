"""Tests of the replication registry (invpend.course.replication).

EXPECTED holds the conclusion of every claim: a change of any status (a regression in the package, or a
silent change of what the course concludes about the paper) fails here and must be looked at. The other
tests check that every status can fail (the counterfactuals), that claims are evaluated in a context
(a perturbed Table 1 reaches exactly the claims that depend on it), that key numbers agree with
independent computations, and that the CLI, the README and notebook 14 render the same registry.
"""

from __future__ import annotations

import ast
import dataclasses
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from invpend.plant import paper
from invpend.course import replication as rep
from invpend.course.replication.claims import experiments as rexp
from invpend.course.replication import AFTER_CORRECTION as AC, NEEDS_RIG as RIG, NOT_REPRODUCED as NR, REPRODUCED as OK

REPO = Path(__file__).resolve().parent.parent

EXPECTED = {
    **{f"eq{k:02d}": OK for k in range(1, 27)},
    "eq14": AC,  # F = G v for the equivalent cart (M, μ), not the belt force on M1
    "eq18": AC,  # u is μ
    "eq23": AC, "eq24": AC, "eq23-delta": AC,  # Δ = (m + M) J + m M L²
    "eq27": AC,  # 2π
    "eq28": OK, "eq29": OK, "eq30": OK,
    "eq31": AC,  # K_m = G/μ
    "eq32": AC,  # k_m read as K_m
    "eq33": OK, "eq34-35": OK, "eq36-37": OK, "eq38-40": OK,
    # Table 1: measured values with no second route: consistent -> needs the rig
    "table1-m": RIG, "table1-L": RIG, "table1-J": RIG, "table1-G": RIG, "table1-mu": RIG, "table1-M": RIG,
    "table1-eps": NR,  # ζ_p = 1.1: an overdamped pendulum shows no decay
    "table1-K1": AC, "table1-zeta": AC,  # through the corrected (31)
    "procedure-identifies-all": OK,  # step ⑤: M and μ from (31) with G known, rank 2 of 2
    "procedure-G-from-step": NR,  # the registry's hypothesis: G from the step too, rank 2 of 3
    "stacking-J": NR,  # the formula value (1.12 × J) still gives a stabilising design
    "stacking-M": RIG, "stacking-mu": RIG,
    **{f"printed{n}": NR for n in ("A32", "A33", "A34", "A42", "A43", "A44", "B3", "B4")},
    "printedAB-structure": NR,
    # Table 2: no gain follows from Table 1; the reconstructed design plant is evidence, not a correction
    **{f"table2-case{c}-k{k}": NR for c in (1, 2, 3) for k in (1, 2, 3, 4)},
    "table2-case1-poles": NR, "table2-case2-poles": NR, "table2-case3-poles": NR,
    "table2-inverse": NR,
    "table1-L-reading": RIG,
    "sampling-3.66ms": RIG, "sampling-3-30ms": RIG,
    "sampling-3-30ms-delay": NR,  # the registry's hypothesis: case 3 unstable from 27 ms with one sample of delay
    "sampling-40ms": NR,  # 109 ms without delay, 44 ms with one sample
    "sec6-speed-vs-effort": OK,  # the peak voltage grows with the poles' speed, as written
    "sampling-continuous": AC,
    "observer": RIG,  # 0.57 % against the 1.5 % the sampled loop departs from the continuous design
    "sec8-J-sensitivity": NR,  # ε moves the poles most on Table 1
    "table3-case1": RIG, "table3-case2": RIG, "table3-case3": RIG,
    "deadzone-wobble": RIG, "deadzone-compensation": RIG,
    "fig6-agree-start": RIG, "fig6-diverge-equilibrium": RIG,
    "remark-inertia-order": NR,  # Table 1's J is 0.89 × m L²/3
    "remark-added-mass-29": RIG,  # 1 kg changes τ by 5.8 %; the synthetic logs are evidence only
    "remark-added-mass-reason": RIG,  # with (12)'s back-EMF term Δτ falls as G grows; its share needs the rig
}


@pytest.fixture(scope="module")
def ctx():
    return rep.Context()


@pytest.fixture(scope="module")
def outcomes(ctx):
    return {o.id: o for o in rep.evaluate_in(ctx)}


# ----------------------------------------------------------------------------- conclusions


@pytest.mark.parametrize("claim_id", sorted(EXPECTED))
def test_status(outcomes, claim_id):
    o = outcomes[claim_id]
    assert o.status == EXPECTED[claim_id], (claim_id, o.result.computed, o.result.evidence)


def test_no_claim_without_expected_status(outcomes):
    assert set(outcomes) == set(EXPECTED), set(outcomes) ^ set(EXPECTED)


def test_every_status_explains_itself(outcomes):
    for o in outcomes.values():
        r = o.result
        assert r.evidence and r.computed, o.id
        if r.status == AC:
            assert r.correction, f"{o.id}: a correction must be named"
        if r.status == NR:
            assert r.finding, f"{o.id}: what was found instead must be said"
        if r.status == RIG:
            assert r.rig, f"{o.id}: the settling measurement must be said"


def test_definitions_and_hypotheses_are_shown_not_counted(outcomes):
    defs = {i for i, o in outcomes.items() if o.kind == rep.DEFINITION}
    assert defs == {"eq15", "eq20", "eq25", "eq26"}
    hyps = {i for i, o in outcomes.items() if o.kind == rep.HYPOTHESIS}
    assert hyps == {"sampling-3-30ms-delay", "table1-L-reading", "procedure-G-from-step"}
    assert sum(1 for o in outcomes.values() if rep.counts.counted(o)) == len(outcomes) - 4 - 3
    counts = rep.status_counts(list(outcomes.values()))
    by_kind = rep.kind_counts(list(outcomes.values()))
    assert sum(sum(v.values()) for v in by_kind.values()) == sum(counts.values())
    summary = rep.markdown_summary(list(outcomes.values()))
    assert "`sampling-3-30ms-delay` not reproduced" in summary and "not counted among the paper's claims" in summary
    assert "| `table1-L-reading` | the registry's |" in rep.part_tables(list(outcomes.values()))
    changes = rep.changes_table(list(outcomes.values()))
    row = next(line for line in changes.splitlines() if "`sampling-3-30ms-delay`" in line)
    assert "the registry's hypothesis, not the paper's claim" in row
    assert "the registry's hypothesis" not in next(line for line in changes.splitlines() if "`observer`" in line
                                                   or "`eq14`" in line)


# ----------------------------------------------------------------------------- every status can fail


def test_every_counted_claim_declares_a_counterfactual():
    for c in rep.claims():
        if c.kind in rep.COUNTED_KINDS + (rep.HYPOTHESIS,):
            assert c.counterfactual is not None and c.counterfactual.change, c.id
    with pytest.raises(ValueError, match="counterfactual"):
        rep.register("zz-no-cf", group="g", kind=rep.NUMBER, source="s", statement="s", printed="p",
                     tolerance="t")(lambda ctx: None)


@pytest.mark.main_run_only('re-evaluates every claim under its counterfactual; every status itself is tested everywhere (test_status)')
def test_counterfactuals_change_every_status(ctx, outcomes):
    """Each claim evaluated under its own counterfactual reaches another status: every verdict can fail."""
    unchanged, contexts = [], {}  # claims whose counterfactuals make one change (Table 3, the dead zone) share a context
    for c in rep.claims():
        if c.counterfactual is None:
            continue
        key = (c.counterfactual.table1, c.counterfactual.inputs)
        if key not in contexts:
            contexts[key] = ctx.with_counterfactual(c.counterfactual)
        changed = rep.Outcome(c, c.evaluate(contexts[key]))
        if changed.status == outcomes[c.id].status:
            unchanged.append((c.id, c.counterfactual.change, changed.status))
    assert not unchanged, unchanged


def test_a_finding_is_counted_once_per_status(outcomes):
    """The 16 Table 2 claims (all not reproduced) count as one finding; the flip: one of them with another status
    counts apart."""
    ordered = [outcomes[c.id] for c in rep.claims()]
    n_claims = sum(1 for o in ordered if rep.counts.counted(o))
    counts = rep.status_counts(ordered)
    by_status = {f: {outcomes[i].status for i in ids} for f, ids in rep.counts.FINDINGS.items()}
    grouped_away = sum(len(ids) - len(by_status[f]) for f, ids in rep.counts.FINDINGS.items())
    assert grouped_away >= 25 and sum(counts.values()) == n_claims - grouped_away
    flipped = [dataclasses.replace(o, result=dataclasses.replace(o.result, status=OK)) if o.id == "table2-case1-k1" else o
               for o in ordered]
    assert sum(rep.status_counts(flipped).values()) == sum(counts.values()) + 1


def test_decide_rule():
    assert rep.decide(True) == OK
    assert rep.decide(False, True) == AC
    assert rep.decide(False, False) == NR
    assert rep.decide(True, consistent=False) == NR
    assert rep.decide(True, decidable=False) == RIG
    assert rep.decide(False, decidable=False, consistent=False) == NR


def test_result_and_claim_reject_unknown_words():
    with pytest.raises(ValueError, match="status"):
        rep.Result("roughly", "x")
    with pytest.raises(ValueError, match="kind"):
        rep.Claim("x", "g", "anecdote", "s", "s", "p", "t", lambda ctx: None)


def test_every_status_comes_from_the_rule():
    """Each Result(...) of a claim module gets its status from decide(...), never from a literal or constant."""
    n = 0
    for path in sorted((REPO / "invpend" / "course" / "replication" / "claims").glob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for call in ast.walk(tree):
            if isinstance(call, ast.Call) and getattr(call.func, "id", None) == "Result":
                n += 1
                first = call.args[0]
                if isinstance(first, ast.Name):  # a variable: every assignment to it must be decide(...)
                    assigns = [a for a in ast.walk(tree) if isinstance(a, ast.Assign)
                               and any(getattr(t, "id", None) == first.id for t in a.targets)]
                    assert assigns and all(isinstance(a.value, ast.Call) and getattr(a.value.func, "id", None) ==
                                           "decide" for a in assigns), f"{path.name}:{call.lineno}: {first.id}"
                    continue
                assert isinstance(first, ast.Call) and getattr(first.func, "id", None) == "decide", \
                    f"{path.name}:{call.lineno}: status must come from decide(...)"
    assert n >= 40


# ----------------------------------------------------------------------------- a context, not module globals


def test_a_perturbed_table1_changes_the_claims_that_depend_on_it(outcomes):
    """J × 10: the claims on J change; the symbolic equations and the printed-matrix structure do not."""
    p = paper.table1()
    perturbed = rep.Context(p.replace(J=10 * p.J))
    depend = ("table1-J", "remark-inertia-order", "sec8-J-sensitivity")
    keep = [f"eq{k:02d}" for k in range(1, 27)] + ["eq27", "eq31", "printedAB-structure", "table2-case2-k3"]
    changed = {cid: rep.Outcome(rep.claim(cid), rep.claim(cid).evaluate(perturbed)).status for cid in depend + tuple(keep)}
    for cid in depend:
        assert changed[cid] != outcomes[cid].status, cid
    for cid in keep:
        assert changed[cid] == outcomes[cid].status, cid


def test_eps_ten_times_smaller_swings(outcomes):
    p = paper.table1()
    o = rep.evaluate("table1-eps", p.replace(eps=p.eps / 10))
    assert o.status == RIG and o.result.values["zeta_p"] < 1
    assert rep.evaluate("table1-eps").status == NR  # nothing of the perturbed run was kept


def test_context_rejects_bad_input():
    with pytest.raises(TypeError, match="table1"):
        rep.Context({"m": 0.07})
    with pytest.raises(ValueError, match="inputs"):
        rep.Context(inputs={"no such input": 1})


def _used_by_one_part(methods, sources: dict) -> list:
    """The methods called (``.name(``) in fewer than two of ``sources`` ({part: text}): they belong beside the
    claims of the one part that uses them, not in the Context."""
    import re

    return [m for m in methods if sum(bool(re.search(rf"\.{m}\(", text)) for text in sources.values()) < 2]


def test_the_context_keeps_only_what_two_parts_share():
    """Each method of Context is called by two parts at least (a claims module, the renderer, the Context itself);
    the flip: a method that one claims module alone calls."""
    import inspect

    methods = [n for n, f in vars(rep.Context).items() if inspect.isfunction(f)
               and n not in ("__init__", "with_counterfactual")]
    folder = REPO / "invpend" / "course" / "replication"
    sources = {p.stem: p.read_text(encoding="utf-8") for p in (folder / "claims").glob("*.py")}
    sources["render"] = (folder / "render.py").read_text(encoding="utf-8")
    sources["Context"] = inspect.getsource(rep.Context)
    assert len(methods) >= 10 and _used_by_one_part(methods, sources) == []
    assert _used_by_one_part(["only_here"], {"table1": "ctx.only_here()", "table2": "ctx.model()"}) == ["only_here"]


def test_claim_ids_are_written_literally():
    source = "\n".join(p.read_text(encoding="utf-8") for p in (REPO / "invpend" / "course" / "replication").rglob("*.py"))
    for c in rep.claims():
        assert f'"{c.id}"' in source, c.id


def test_claim_lookup_names_close_ids():
    with pytest.raises(KeyError, match="table1-eps"):
        rep.claim("table1-epsilon")


def _case2_gain_one_bit_up() -> list:
    """Table 2 with case 2's k1 moved by one bit (the smallest change of a printed input)."""
    cases = paper.table2()
    K = cases[1].gains.copy()
    K[0] = np.nextafter(K[0], np.inf)
    cases[1] = dataclasses.replace(cases[1], gains=K)
    return cases


def test_evaluations_share_the_experiments_that_do_not_read_table1(ctx):
    """Another Table 1, the same Table 2 and sampling period: the virtual rig's runs and Fig. 6 are computed once."""
    p = paper.table1()
    other = rep.Context(p.replace(eps=p.eps / 10))
    assert rexp.virtual_table3(other) is rexp.virtual_table3(ctx)
    assert rexp.rig_compensation(other) is rexp.rig_compensation(ctx)
    assert rexp.fig6(other) is rexp.fig6(ctx)
    assert other.model()[0] is not ctx.model()[0]  # what Table 1 enters stays the context's own


def test_a_changed_table2_or_sampling_period_reaches_the_shared_experiments(ctx):
    changed = rep.Context(inputs={"table2": _case2_gain_one_bit_up()})
    k1 = changed.case(2).gains[0]
    assert k1 != ctx.case(2).gains[0]
    assert rexp.virtual_table3(changed) is not rexp.virtual_table3(ctx) and rexp.virtual_table3(changed).gains[2][0] == k1
    assert rexp.rig_compensation(changed) is not rexp.rig_compensation(ctx) and rexp.rig_compensation(changed).gains[0] == k1
    assert rexp.fig6(changed) is rexp.fig6(ctx)  # Fig. 6 reads the sampling period only
    rows = [dict(r, value_s=0.003) if r["name"] == "experiment" else r
            for r in paper.sampling_periods()]
    faster = rep.Context(inputs={"sampling_periods": rows})
    assert rexp.fig6(faster) is not rexp.fig6(ctx) and rexp.fig6(faster).settings["dt"] == 0.003


def test_a_shared_result_is_the_experiment_itself_and_read_only(ctx):
    from invpend.analysis.section7 import rig_compensation_experiment

    shared = rexp.rig_compensation(ctx)
    own = rig_compensation_experiment(gains=paper.table2()[1].gains, laws=("linear (no fix)", "gain schedule b = 3"))
    assert list(own.runs) == list(shared.runs)
    for key, run in own.runs.items():  # bitwise the experiment called directly
        assert run.states.tobytes() == shared.runs[key].states.tobytes() and run.v.tobytes() == shared.runs[key].v.tobytes()
    assert repr(own.wobble) == repr(dict(shared.wobble))
    own.runs["noise on", "linear (no fix)"].states[0, 1] = 1.0  # the caller's own result: writable
    run = shared.runs["noise on", "linear (no fix)"]
    with pytest.raises(ValueError, match="read-only"):
        run.states[0, 1] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        run.options["controller"].K[0] = 0.0
    with pytest.raises(TypeError):
        shared.runs["noise on", "linear (no fix)"] = run
    with pytest.raises(dataclasses.FrozenInstanceError):
        shared.gains = None
    virtual = rexp.virtual_table3(ctx)
    with pytest.raises(ValueError, match="read-only"):
        virtual.runs[2].theta[0] = 0.0
    assert rep.context.shared.cache_info().maxsize == rep.context.SHARED_SIZE


def test_the_printed_matrices_structure_is_shared_until_they_change():
    claim = rep.claim("printedAB-structure")
    p = paper.table1()
    claim.evaluate(rep.Context())
    before = rep.context.shared.cache_info()
    claim.evaluate(rep.Context(p.replace(J=10 * p.J)))  # another Table 1: the printed A, B's part is kept
    kept = rep.context.shared.cache_info()
    assert (kept.hits, kept.misses) == (before.hits + 1, before.misses)
    A, B = (np.array(M, dtype=float) for M in paper.printed_matrices())
    A[2, 1] = np.nextafter(A[2, 1], np.inf)
    claim.evaluate(rep.Context(inputs={"printed_matrices": (A, B)}))  # one bit of A32 changed: computed again
    assert rep.context.shared.cache_info().misses == kept.misses + 1


def test_symbolic_results_are_kept_by_the_expression_structure():
    import sympy as sp

    calls = []

    @rep.core.symbolic_memo
    def printed(expr):
        calls.append(expr)
        return sp.sstr(expr)

    x, slip = sp.Symbol("x"), sp.Symbol("slip")
    assert printed(x + 1) == printed(sp.Add(1, x)) == "x + 1" and len(calls) == 1
    assert printed(x + 1 + slip) == "slip + x + 1" and len(calls) == 2  # a counterfactual's slip: a new key
    assert printed(sp.Integer(2) * x) != printed(sp.Float(2.0) * x)  # keyed by structure, not by == alone
    for i in range(rep.core.SYMBOLIC_MEMO_SIZE + 1):
        printed(x + i)
    assert len(printed.memo) == rep.core.SYMBOLIC_MEMO_SIZE  # bounded


def test_a_counterfactual_context_keeps_what_its_change_cannot_reach(ctx):
    design, boundary, model = ctx.design(), rexp.boundary(ctx, 2, "design", 1.0), ctx.model()
    delayed = ctx.with_counterfactual(rep.Counterfactual("one sample of delay", inputs=lambda c: {"delay": 1.0}))
    assert delayed.design() is design and rexp.boundary(delayed, 2, "design", 1.0) is boundary  # handed on, not recomputed
    table2 = ctx.with_counterfactual(rep.Counterfactual("k1 one bit up", inputs=lambda c: {"table2": _case2_gain_one_bit_up()}))
    assert table2.design() is not design and table2.model() is model  # the design read Table 2, the model did not
    stiff = ctx.with_counterfactual(rep.Counterfactual("J × 10", table1=lambda p: p.replace(J=10 * p.J)))
    assert stiff.model() is not model  # another Table 1: nothing is handed on


def test_a_memoised_result_reads_what_the_results_it_used_read():
    """An entry built on another one (cached before) depends on the other's inputs too."""

    class Probe(rep.Context):
        @rep.context.memoised
        def inner(self):
            return float(self.input("delay", 0.0))

        @rep.context.memoised
        def outer(self):
            return [self.inner()]

    probe = Probe()
    probe.inner()
    outer = probe.outer()
    same = probe.with_counterfactual(rep.Counterfactual("K1", inputs=lambda c: {"K1": 1.0}))
    assert same.outer() is outer
    delayed = probe.with_counterfactual(rep.Counterfactual("delay", inputs=lambda c: {"delay": 1.0}))
    assert delayed.outer() == [1.0]


def test_registry_uses_the_one_design_plant(ctx, outcomes):
    from invpend.control.table2_inverse import design_plant

    d = design_plant()
    assert ctx.design().eps == d.eps
    for c in (1, 2, 3):
        for k in range(4):
            assert outcomes[f"table2-case{c}-k{k + 1}"].result.values["design"] == pytest.approx(d.gains[c - 1, k])
    assert outcomes["table2-inverse"].result.values["design_within_one_unit"] == d.within_one_unit


# ----------------------------------------------------------------------------- numbers, independently


def test_zeta_corrected_31_by_hand(outcomes):
    p = paper.table1()
    K1 = paper.table1_value("K1")
    zeta = p.mu / (2 * math.sqrt(K1 * p.M * p.G))  # (33) with K_m = G/μ, T = M/μ, simplified by hand
    assert outcomes["table1-zeta"].result.values["zeta"] == pytest.approx(zeta, rel=1e-12)


def test_pendulum_damping_by_hand(outcomes):
    p = paper.table1()
    zp = p.eps / (2 * math.sqrt((p.J + p.m * p.L**2) * p.m * p.g * p.L))
    assert outcomes["table1-eps"].result.values["zeta_p"] == pytest.approx(zp, rel=1e-12)


def test_gains_against_control_place(outcomes):
    import control as ct
    from invpend import linear_model

    At, Bt = linear_model(paper.table1())
    for c in paper.table2():
        K = -ct.place(At, Bt, c.poles).ravel()
        for k in range(4):
            v = outcomes[f"table2-case{c.case}-k{k + 1}"].result.values
            assert v["table1"] == pytest.approx(K[k], rel=1e-6)


def test_printed_gains_unstable_on_table1(outcomes):
    from invpend import linear_model

    A, B = linear_model(paper.table1())
    for c in paper.table2():
        stable = bool(np.all(np.linalg.eigvals(A + B @ c.gains[None, :]).real < 0))
        assert outcomes[f"table2-case{c.case}-poles"].result.values["stable_table1"] == stable


def test_identifiability_rank_by_hand():
    """K_m = G/μ and T = M/μ: the Jacobian of (ln K_m, ln T) in (ln M, ln μ, ln G) is [[0, -1, 1], [1, -1, 0]]."""
    assert np.linalg.matrix_rank(np.array([[0, -1, 1], [1, -1, 0]])) == 2
    assert rep.evaluate("procedure-G-from-step").result.values["rank"] == 2
    assert np.linalg.matrix_rank(np.array([[0, -1], [1, -1]])) == 2  # G known: (ln M, ln μ) only
    assert rep.evaluate("procedure-identifies-all").result.values["rank"] == 2


def test_inertia_ratio_by_hand(outcomes):
    p = paper.table1()
    assert outcomes["remark-inertia-order"].result.values["ratio"] == pytest.approx(p.J / (p.m * p.L**2 / 3))


# ----------------------------------------------------------------------------- rendering


def test_format_summary_lists_every_claim(outcomes):
    text = rep.format_summary(list(outcomes.values()))
    for cid in outcomes:
        assert cid in text
    counts = rep.status_counts(list(outcomes.values()))
    assert f"{sum(counts.values())} findings (" in text


def test_changes_table_has_every_correction_and_finding(outcomes):
    table = rep.changes_table(list(outcomes.values()))
    for o in outcomes.values():
        if o.kind != rep.DEFINITION and o.status in (AC, NR):
            assert f"`{o.id}`" in table


def test_make_figure_rejects_unknown_name():
    with pytest.raises(ValueError, match="name must be one of"):
        rep.make_figure("figure 7")


@pytest.mark.main_run_only("draws every figure of the report; the report's text is tested everywhere (test_format_summary_*)")
def test_report_holds_every_claim(tmp_path, ctx, outcomes):
    """What ``replicate`` writes (its whole run is in the wheel smoke test of CI): the report of the outcomes."""
    out = tmp_path / "rep"
    ordered = [outcomes[c.id] for c in rep.claims()]
    rep.write_report(out, ordered, ctx)
    report = (out / "report.md").read_text(encoding="utf-8")
    assert rep.markdown_summary(ordered) in report
    assert rep.RULES in report
    assert report.index("## Summary") < report.index("## The claims, part by part") < report.index("## Summary of changes")
    for c in rep.claims():
        assert f"`{c.id}`" in report
    for name in ("gains.png", "sampling.png", "table3.png"):
        assert (out / name).stat().st_size > 1000
    records = json.loads((out / "claims.json").read_text(encoding="utf-8"))
    assert {r["id"]: r["status"] for r in records} == {i: o.status for i, o in outcomes.items()}


def test_cli_exit_code_when_a_check_raises(tmp_path, monkeypatch, capsys):
    from invpend.course.replication import core, render

    def broken(ctx):
        raise RuntimeError("deliberately broken check")

    bad = rep.Claim("zz-broken", "Tests", rep.NUMBER, "nowhere", "a claim whose check raises", "-", "-", broken,
                    rep.Counterfactual("none"))
    # the broken claim beside one real one, so that the run stays short
    monkeypatch.setattr(core, "_REGISTRY", {"eq27": rep.claim("eq27"), bad.id: bad})
    monkeypatch.setattr(render, "_SECOND_CORE_FIGURES", ())
    code = rep.run_cli(tmp_path / "rep")
    out = capsys.readouterr()
    assert code == 1
    assert "zz-broken" in out.err and "deliberately broken" in out.err and "eq27" not in out.err
    assert "ERROR" in out.out
    assert (tmp_path / "rep" / "report.md").is_file()
    monkeypatch.setattr(core, "_REGISTRY", {"eq27": rep.claim("eq27")})  # the flip: nothing raises, exit 0
    assert rep.run_cli(tmp_path / "rep2") == 0


def test_cli_refuses_a_file_as_report_dir(tmp_path):
    target = tmp_path / "not_a_dir"
    target.write_text("x", encoding="utf-8")
    proc = subprocess.run([sys.executable, "-m", "invpend", "replicate", "--report-dir", str(target)],
                          capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert proc.returncode == 2
    assert "not a directory" in proc.stderr and "Traceback" not in proc.stderr


def test_notebook_renders_the_same_registry(outcomes):
    path = REPO / "notebooks" / "14_replication_report.ipynb"
    nb = json.loads(path.read_text(encoding="utf-8"))
    code = "\n".join("".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "code")
    assert "evaluate_all(" in code and "markdown_summary(" in code and "part_tables(" in code
    stored = ["".join(o["data"]["text/markdown"]) for c in nb["cells"] for o in c.get("outputs", [])
              if "text/markdown" in o.get("data", {})]
    ordered = [outcomes[c.id] for c in rep.claims()]
    assert rep.markdown_summary(ordered) in stored


def test_readme_status_counts_match(outcomes):
    text = (REPO / "README.md").read_text(encoding="utf-8")
    ordered = [outcomes[c.id] for c in rep.claims()]
    assert rep.markdown_summary(ordered) in text


def test_a_matrix_in_the_evidence_is_its_nonzero_entries_factored():
    import sympy as sp

    x = sp.Symbol("x")
    assert rep.core.sym(sp.Matrix([[0, x**2 - 1]])) == "1 nonzero of 1 x 2 entries, `(1,2): (x - 1)*(x + 1)`"
    assert rep.core.sym(sp.zeros(2, 2)) == "`0` (all 2 x 2 entries)"  # the flip: nothing left to list
    assert rep.core.sym(x**2 - 1) == "`x**2 - 1`"  # a scalar as it is
    evidence = rep.evaluate("eq23").result.evidence[0]
    assert "Matrix(" not in evidence and "6 nonzero of 4 x 4 entries" in evidence and "(M - 1)" in evidence


# ----------------------------------------------------------------------------- a referee's perturbations

GRID = [(name, factor) for name in ("m", "L", "J", "eps", "M", "mu", "G", "g") for factor in (0.01, 0.1, 0.5, 2, 10, 100)]
GRID += [("eps", 0.0), ("mu", 0.0)]
"""Each Table 1 value times each factor, and the two zeros PendulumParams accepts."""

CI_GRID = [("eps", 100.0), ("mu", 0.0)]
"""The part of GRID run on every CI run (ε × 100: gains the a-priori bound refused, placed now; μ = 0: claims not
computable); m × 0.01 (falls, poles placed only by the 40-digit check) is test_a_fall_is_a_result_not_an_error and
test_design.py. INVPEND_FULL_GRID=1 runs all of GRID (benchmarks/bench_replicate.py --grid times it)."""

FULL_GRID = bool(__import__("os").environ.get("INVPEND_FULL_GRID"))


def _perturbed(name, factor):
    p = paper.table1()
    return p.replace(**{name: factor * getattr(p, name)})


@pytest.mark.parametrize("name,factor", GRID if FULL_GRID else CI_GRID)
def test_a_perturbed_table1_gives_every_claim_a_status_and_a_report(name, factor):
    import re
    import time

    q = _perturbed(name, factor)
    t0 = time.process_time()  # CPU time: on the shared machine wall time measures the other load
    out = rep.evaluate_all(q)  # raises if any claim raises
    elapsed = time.process_time() - t0
    assert {o.status for o in out} <= set(rep.STATUSES) | {rep.NOT_COMPUTABLE}
    for o in out:
        if o.status == rep.NOT_COMPUTABLE:
            assert o.result.computed.startswith("not computable: ") and len(o.result.computed) > 30, o.id
    text = rep.report_markdown(out, table1=q)
    assert f"{name} = " in text.split("## How the statuses")[0] and "PERTURBED" in text
    assert not re.search(r"\bnan\b", text), re.findall(r".{60}\bnan\b.{20}", text)[:3]
    counted = rep.status_counts(out)
    assert "error" not in counted
    if FULL_GRID:
        assert elapsed < 60, f"{name} × {factor}: {elapsed:.0f} s of CPU"


def test_not_computable_is_shown_and_not_counted():
    q = _perturbed("mu", 0.0)
    ctx = rep.Context(q)
    out = [rep.context._run(rep.claim(cid), ctx, True) for cid in ("remark-added-mass-29", "eq27", "table1-K1")]
    assert [o.status for o in out] == [rep.NOT_COMPUTABLE, AC, rep.NOT_COMPUTABLE]
    assert "μ = 0" in out[0].result.computed
    assert rep.status_counts(out)[AC] == 1 and sum(rep.status_counts(out).values()) == 1
    assert "Not computable for these inputs, not counted: 2" in rep.markdown_summary(out)
    flip = [rep.context._run(rep.claim("remark-added-mass-29"), rep.Context(), True)]  # μ as printed: computable
    assert flip[0].status == RIG
    # a figure that cannot be drawn for this Table 1 is left out of the report, which still comes out
    assert rep.render._png_or_none("identification", ctx) is None
    assert rep.render._png_or_none("identification", rep.Context())[:4] == b"\x89PNG"


def test_a_plant_too_light_to_control_makes_the_placing_claims_not_computable():
    """m = 1e-30 kg (a referee's extreme): the pendulum no longer couples to the cart, (A, B) is uncontrollable in
    floating point, and the claims that place poles on that Table 1 are not computable (they raised before);
    as printed they compute."""
    from invpend.control.design import PlacementError, place_gains
    from invpend.plant.model import linear_model

    q = paper.table1().replace(m=1e-30)
    with pytest.raises(PlacementError, match="must be controllable"):
        place_gains(*linear_model(q), paper.table2()[1].poles)
    ids = ("sec6-speed-vs-effort", "sec8-J-sensitivity")
    ctx = rep.Context(q)
    out = [rep.context._run(rep.claim(cid), ctx, True) for cid in ids]
    assert [o.status for o in out] == [rep.NOT_COMPUTABLE] * 2
    assert all("must be controllable" in o.result.computed for o in out)
    assert rep.NOT_COMPUTABLE not in _statuses(rep.Context(), ids).values()


def test_a_plant_too_stiff_for_the_simulation_makes_its_experiments_not_computable():
    """μ × 1e6 and ε × 2e4 (a referee's extremes): the simulation's RK4 step is unstable on that plant, so Table 3's
    claims are not computable (they raised, or were judged on a blown-up run, before) and the hanging-pendulum
    figure is left out (it ended `replicate` with a math domain error); as printed both compute."""
    ctx = rep.Context(paper.table1().replace(mu=1e6))
    o = rep.context._run(rep.claim("table3-case1"), ctx, True)
    assert o.status == rep.NOT_COMPUTABLE and "RK4 steps of 0.00183 s are unstable" in o.result.computed
    assert rep.render._png_or_none("pendulum", rep.Context(paper.table1().replace(eps=1e3))) is None
    assert rep.render._png_or_none("pendulum", rep.Context())[:4] == b"\x89PNG"
    assert rep.NOT_COMPUTABLE not in _statuses(rep.Context(), ["table3-case1"]).values()


def test_a_wobble_without_a_period_says_so_instead_of_nan():
    """M × 100: the model's dead-zone wobble over t ≥ 8 s is not periodic; the claim says "no period (not periodic)"
    (it printed "period nan s" in the report, on 10 of the 50 points of the full perturbation grid); as printed it
    has a period."""
    out = rep.context._run(rep.claim("deadzone-wobble"), rep.Context(_perturbed("M", 100)), True)
    text = " ".join([out.result.computed, *out.result.evidence])
    assert "no period (not periodic)" in out.result.computed and not re.search(r"\bnan\b", text)
    printed = rep.context._run(rep.claim("deadzone-wobble"), rep.Context(), True)
    assert re.search(r"period \d+(\.\d+)? s", printed.result.computed) and "no period" not in printed.result.computed


def test_the_printed_matrices_inverted_with_a_perturbed_l_say_no_plant_instead_of_nan():
    """L × 10: inverting the printed (23)-(24) with that L needs a negative J, so (24) predicts no B4; the evidence
    says so (it printed "B4 would then be nan"); as printed it predicts a number."""
    out = rep.context._run(rep.claim("printedAB-structure"), rep.Context(_perturbed("L", 10)), True)
    line = next(e for e in out.result.evidence if "params_implied_by_printed_matrices" in e)
    assert "no physical plant has these values" in line and not re.search(r"\bnan\b", line)
    printed = rep.context._run(rep.claim("printedAB-structure"), rep.Context(), True)
    assert re.search(r"B4 would then be -?\d", " ".join(printed.result.evidence))


def test_a_fall_is_a_result_not_an_error():
    """m × 0.01: the re-placed gains do not hold the nonlinear pendulum from a 0.1 rad tilt; Table 3's model says when
    it falls and its claims are not reproduced; as printed every case stands."""
    ctx = rep.Context(_perturbed("m", 0.01))
    o = rep.context._run(rep.claim("table3-case1"), ctx, True)
    assert o.status == NR and "falls after" in o.result.finding
    _, model, _ = rexp.table3(ctx)
    assert model.fell_at and all(0 < t < model.settings["t_end"] for t in model.fell_at.values())
    assert not rexp.table3(rep.Context())[1].fell_at


def test_cli_takes_a_perturbed_table1_and_names_it(tmp_path):
    from invpend.course.replication.render import table1_from_settings

    csv = tmp_path / "t1.csv"
    csv.write_text("symbol,value_si\nJ,0.00093\nzeta,0.5\n", encoding="utf-8")
    q = table1_from_settings(["eps=4.7e-4"], csv)
    assert q.eps == 4.7e-4 and q.J == 0.00093 and q.M == paper.table1().M
    header = rep.table1_header(q)
    assert "J = 0.00093 (printed 0.000831" in header and "eps = 0.00047 (printed 0.049" in header
    assert rep.table1_header(None) == "Table 1 as printed." == rep.table1_header(paper.table1())
    for bad, words in ((["x=1"], "NAME=VALUE"), (["eps"], "NAME=VALUE"), (["eps=abc"], "number"), (["mu=-1"], "mu")):
        with pytest.raises(ValueError, match=words):
            table1_from_settings(bad)
    proc = subprocess.run([sys.executable, "-m", "invpend", "replicate", "--set", "eps=oops", "--report-dir",
                           str(tmp_path / "r")], capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert proc.returncode == 2 and "--set eps must be a number" in proc.stderr and "Traceback" not in proc.stderr


def test_a_table1_file_from_a_spreadsheet_is_read_and_a_slip_in_it_is_refused_naming_the_line(tmp_path):
    """A referee's CSV: a byte-order mark (a spreadsheet's UTF-8 export) is read; a misspelt symbol (its value would
    have stayed as printed without a word), a symbol given twice, a binary or oversized file and a folder are each
    refused in one line naming the file (and the line)."""
    from invpend.course.replication.render import table1_from_settings

    def table1_of(name, data: bytes):
        f = tmp_path / name
        f.write_bytes(data)
        return table1_from_settings((), f)

    plain = table1_of("plain.csv", b"symbol,value_si\nJ,0.00093\nzeta,0.5\nK1,50\n")
    assert plain.J == 0.00093 and table1_of("bom.csv", b"\xef\xbb\xbfsymbol,value_si\nJ,0.00093\n") == plain
    for name, data, words in (
            ("typo.csv", b"symbol,value_si\nJ,0.00093\nepsilon,0.001\n", "typo.csv line 3: unknown symbol 'epsilon'"),
            ("twice.csv", b"symbol,value_si\nJ,0.00093\nm,0.07\nJ,0.002\n", "twice.csv line 4: J given again (first on line 2)"),
            ("binary.csv", b"symbol,value_si\nJ,\xff\xfe\n", "binary.csv: not a UTF-8 text file (byte 0xff at offset 18)"),
            ("huge.csv", b"symbol,value_si\n" + b"K1,50\n" * 200_000, "huge.csv: 1,200,016 bytes is not a Table 1 CSV")):
        with pytest.raises(ValueError, match=re.escape(words)):
            table1_of(name, data)
    with pytest.raises(OSError, match="cannot read it"):
        table1_from_settings((), tmp_path)


def _statuses(ctx, ids):
    return {cid: rep.context._run(rep.claim(cid), ctx, True).status for cid in ids}


def test_the_gains_of_a_case_are_judged_together():
    """J × 2 and ε × 2: placed on that Table 1, case 1's k2 lands within its tolerance while k4 has the wrong sign;
    judged together, the four gains of the case share one status. The flip: Table 2 replaced by the gains placed
    on that Table 1 (rounded) makes all four reproduced after correction."""
    p = paper.table1()
    ctx = rep.Context(p.replace(J=2 * p.J, eps=2 * p.eps))
    ids = [f"table2-case1-k{k}" for k in (1, 2, 3, 4)]
    st = _statuses(ctx, ids)
    assert len(set(st.values())) == 1 and st["table2-case1-k1"] == NR, st
    cf = ctx.with_counterfactual(rep.claim("table2-case1-k2").counterfactual)
    assert set(_statuses(cf, ids).values()) == {AC}


def test_poles_are_exact_design_inputs():
    """ε = 0: no gain of Table 2 follows from that Table 1, and the pole claims (tolerance: the gains' rounding only,
    not half a unit of the integer poles) do not come out after correction either."""
    ctx = rep.Context(_perturbed("eps", 0.0))
    poles = _statuses(ctx, [f"table2-case{c}-poles" for c in (1, 2, 3)])
    gains = _statuses(ctx, [f"table2-case{c}-k{k}" for c in (1, 2, 3) for k in (1, 2, 3, 4)])
    assert AC not in gains.values() and AC not in poles.values(), (poles, gains)
    for c in (1, 2, 3):
        v = rep.context._run(rep.claim(f"table2-case{c}-poles"), ctx, True).result.values
        assert v["tol"] < 0.5 / max(abs(q) for q in paper.table2()[c - 1].poles)


def test_the_stacking_band_is_not_computable_when_the_gains_fail_on_their_own_plant():
    """Method (a)'s band reads a stable run through s = 1; with poles in the right half-plane the
    gains placed on Table 1 fail on its own plant at s = 1, and the band is refused, not read."""
    from types import SimpleNamespace

    from invpend.course.replication.claims.table1 import _stable_band
    from invpend.course.replication.core import NotComputable
    from invpend.plant import paper
    from invpend.plant.model import linear_model

    p = paper.table1()
    poles = paper.table2()[1].poles

    def ctx_with(case_poles):
        return SimpleNamespace(table1=p, model=lambda: linear_model(p), case=lambda n: SimpleNamespace(poles=case_poles))

    lo, hi = _stable_band(ctx_with(poles), "J")
    assert lo <= 1.0 <= hi
    with pytest.raises(NotComputable, match="do not stabilise its own plant"):
        _stable_band(ctx_with(-poles), "J")
