"""Rendering the registry: the terminal summary, the referee's report, its figures, and the CLI.

The report reads as a referee's: the rules of the statuses, the summary (counts by kind and status),
per part of the paper a table (claim | printed | course | status), the summary of changes (printed |
corrected or conjectured | where | evidence), then the full evidence of every claim. Notebook 14
shows :func:`markdown_summary` and :func:`part_tables`; the full evidence goes to the report
directory (:func:`write_report`).
"""

from __future__ import annotations

import csv
import json
import sys
import time
from pathlib import Path

import numpy as np

from invpend.plant import paper
from invpend import rig
from invpend.base.files import check_targets, prepare_dir, write_files
from invpend.analysis.estimation import second_order_step
from invpend.analysis.section7 import FIG6_RUNS
from invpend.course.plots import figure6, metric_bars, time_histories
from invpend.course.replication.claims.experiments import dead_zone, experiment_loop, fig6, sampling_periods, table3
from invpend.course.replication.claims.printed_ab import _ENTRIES
from invpend.course.replication.claims.table1 import implied
from invpend.course.replication.context import NOT_COMPUTABLE_ERRORS, Context, _run, evaluate_all, evaluate_in
from invpend.course.replication.core import (AFTER_CORRECTION, COUNTED_KINDS, DEFINITION, HYPOTHESIS, KINDS, NEEDS_RIG,
                                      NOT_COMPUTABLE, NOT_REPRODUCED, STATUSES, NotComputable, Outcome, claim, claims,
                                      fmt)
from invpend.course.replication.counts import counted, grouped, kind_counts, status_counts
from invpend.simulation import spectral_radius

__all__ = ["RULES", "TABLE1_FIELDS", "table1_changes", "table1_header", "table1_from_settings", "format_summary", "markdown_summary", "part_tables", "markdown_claim", "changes_table", "groups",
           "FIGURES", "make_figure", "figure_png", "report_markdown", "write_report", "claims_table", "run_cli"]

RULES = """\
- **reproduced**: the paper's printed number or form follows from the paper's own printed inputs, within a tolerance
  of half a unit of its last printed digit plus the rounding of the printed inputs, propagated (or exactly, for a
  symbolic equation).
- **reproduced after correction**: it follows after a correction that is proven on its own (a derivation, a unit, a
  dimension), never one found by searching edits until the number matches.
- **not reproduced**: it does not follow. A conjectured misprint (a transposed digit, a lost sign) or a reconstructed
  plant that explains the number stays here; the conjecture and how much it explains are in the evidence.
- **needs the rig**: an experiment on the rig, or a measured value with no second printed route, checked on a model:
  consistent there (the evidence gives the model's numbers). A rig statement the model contradicts is not reproduced.
- **not computable**: for the inputs given (a perturbed Table 1) the claim's computation cannot be carried out; the
  reason is given. Shown, not counted.
- Definitions (eqs. (15), (20), (25), (26)) and the registry's own hypotheses (readings the registry puts forward,
  not claims of the paper) are shown but not counted.
- Every counted claim names a counterfactual: an input change under which the same computation reaches another status
  (tests/test_replication.py evaluates them all)."""

_SHORT = {"reproduced": "reproduced", AFTER_CORRECTION: "after correction", NOT_REPRODUCED: "NOT reproduced",
          NEEDS_RIG: "needs the rig", NOT_COMPUTABLE: "not computable", "error": "ERROR"}
_KIND_TITLE = {"equation": "equations", "printed number": "printed numbers", "rig experiment": "rig experiments"}


def _outcomes(outcomes):
    return evaluate_all() if outcomes is None else outcomes


def _clip(text: str, n: int) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= n else text[: n - 1] + "…"


def _md_cell(text) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def counts_line(outcomes) -> str:
    """One line: counted claims by kind and status, definitions apart.

    ``outcomes`` are the :class:`~invpend.course.replication.core.Outcome` of the claims (default: every claim
    evaluated with Table 1 as printed).
    """
    kc = kind_counts(outcomes)
    parts = []
    for kind in COUNTED_KINDS:
        n = sum(kc[kind].values())
        parts.append(f"{n} {_KIND_TITLE[kind]} (" + ", ".join(f"{v} {s}" for s, v in kc[kind].items() if v) + ")")
    n_def = sum(1 for o in outcomes if o.kind == DEFINITION)
    errors = sum(1 for o in outcomes if o.status == "error")
    n_nc = sum(1 for o in outcomes if o.status == NOT_COMPUTABLE)
    n_hyp = sum(1 for o in outcomes if o.kind == HYPOTHESIS)
    return ("; ".join(parts) + f"; {n_def} definitions and {n_hyp} registry hypotheses shown, not counted"
            + (f"; {n_nc} not computable, not counted" if n_nc else "")
            + (f"; {errors} ERRORS" if errors else ""))


def format_summary(outcomes=None, width: int = 60, table1=None) -> str:
    """The registry as an aligned plain-text table (what ``python -m invpend replicate`` prints); ``table1`` the
    Table 1 the outcomes were evaluated with (named in the header when it is not the printed one).

    ``outcomes`` are the :class:`~invpend.course.replication.core.Outcome` of the claims (default: every claim
    evaluated with Table 1 as printed). ``width`` is the width of the statement column [characters].
    """
    outcomes = _outcomes(outcomes)
    counts = status_counts(outcomes)
    lines = [f"Replication of {paper.CITATION}", table1_header(table1), "",
             f"{sum(counts.values())} findings ({sum(1 for o in outcomes if counted(o))} claims): "
             + ", ".join(f"{n} {s}" for s, n in counts.items()),
             counts_line(outcomes), ""]
    wid = max(len(o.id) for o in outcomes)
    wk = max(len(k) for k in KINDS)
    wst = max(len(v) for v in _SHORT.values())
    lines.append(f"{'claim':<{wid}}  {'kind':<{wk}}  {'status':<{wst}}  course's value")
    lines.append(f"{'-' * wid}  {'-' * wk}  {'-' * wst}  {'-' * width}")
    for o in outcomes:
        value = o.result.computed if o.result is not None else o.error
        status = "(definition)" if o.kind == DEFINITION else _SHORT[o.status] + (" (hyp.)" if o.kind == HYPOTHESIS else "")
        lines.append(f"{o.id:<{wid}}  {o.kind:<{wk}}  {status:<{wst}}  {_clip(value, width)}")
    return "\n".join(lines)


def markdown_summary(outcomes=None) -> str:
    """The summary: counted claims by kind (rows) and status (columns), as a Markdown table.

    ``outcomes`` are the :class:`~invpend.course.replication.core.Outcome` of the claims (default: every claim
    evaluated with Table 1 as printed).
    """
    outcomes = _outcomes(outcomes)
    kc = kind_counts(outcomes)
    out = ["| kind | " + " | ".join(STATUSES) + " | total |", "|---|" + "---|" * (len(STATUSES) + 1)]
    for kind in COUNTED_KINDS:
        out.append(f"| {_KIND_TITLE[kind]} | " + " | ".join(str(kc[kind][s]) for s in STATUSES)
                   + f" | {sum(kc[kind].values())} |")
    counts = status_counts(outcomes)
    out.append("| **all counted** | " + " | ".join(str(counts[s]) for s in STATUSES) + f" | {sum(counts.values())} |")
    n_claims = sum(1 for o in outcomes if counted(o))
    out += ["", f"Each finding is counted once: {n_claims} claims of the paper, {sum(counts.values())} findings. "
                "Claims that follow from one finding count as one per status they reach:"]
    for finding, by in grouped(outcomes):
        out.append(f"- {finding}: " + "; ".join(f"{len(ids)} {s}" for s, ids in by.items()) + ".")
    n_def = sum(1 for o in outcomes if o.kind == DEFINITION)
    out += ["", f"Definitions shown but not counted: {n_def} (eqs. (15), (20), (25), (26))."]
    hyp = [o for o in outcomes if o.kind == HYPOTHESIS]
    if hyp:
        out.append(f"The registry's own hypotheses, shown and not counted among the paper's claims: {len(hyp)} ("
                   + ", ".join(f"`{o.id}` {o.status}" for o in hyp) + ").")
    nc = [o.id for o in outcomes if o.status == NOT_COMPUTABLE]
    if nc:
        out.append(f"Not computable for these inputs, not counted: {len(nc)} (" + ", ".join(f"`{i}`" for i in nc) + ").")
    if "error" in counts:
        out.append(f"**{counts['error']} claims raised an error.**")
    return "\n".join(out)


def groups(outcomes=None) -> dict:
    """Outcomes by part of the paper (group), in registry order.

    ``outcomes`` are the :class:`~invpend.course.replication.core.Outcome` of the claims (default: every claim
    evaluated with Table 1 as printed).
    """
    out = {}
    for o in _outcomes(outcomes):
        out.setdefault(o.claim.group, []).append(o)
    return out


def origin(outcome) -> str:
    """Whose statement a claim is: "the paper's" or "the registry's" (a hypothesis of the registry).

    ``outcome`` is the claim's :class:`~invpend.course.replication.core.Outcome`.
    """
    return "the registry's" if outcome.kind == HYPOTHESIS else "the paper's"


def part_tables(outcomes=None) -> str:
    """Per part of the paper, a table: claim | origin | kind | printed | course | status.

    ``outcomes`` are the :class:`~invpend.course.replication.core.Outcome` of the claims (default: every claim
    evaluated with Table 1 as printed).
    """
    out = []
    for group, items in groups(outcomes).items():
        out += [f"### {group}", "", "| claim | origin | kind | paper | course | status |", "|---|---|---|---|---|---|"]
        for o in items:
            value = o.result.computed if o.result is not None else o.error
            status = "definition" if o.kind == DEFINITION else o.status
            out.append(f"| `{o.id}` | {origin(o)} | {o.kind} | {_md_cell(o.claim.printed)} | {_md_cell(value)} | {status} |")
        out.append("")
    return "\n".join(out).rstrip()


def markdown_claim(outcome, level: int = 3) -> str:
    """One claim's section: statement, source, tolerance, counterfactual, status with its reason, evidence.

    ``outcome`` is the claim's :class:`~invpend.course.replication.core.Outcome`, ``level`` its heading level.
    """
    c, r = outcome.claim, outcome.result
    out = [f"{'#' * level} `{c.id}` — {c.statement}", "",
           f"*Source:* {c.source}. *Kind:* {c.kind}. *Printed:* {c.printed}. *Check:* {c.tolerance}."]
    if c.counterfactual is not None:
        out.append(f"*Counterfactual:* {c.counterfactual.change}.")
    out.append("")
    if r is None:
        out.append(f"**Status: ERROR** — {outcome.error}")
        return "\n".join(out)
    out.append(f"**Status: {r.status}.** Course's value: {r.computed}.")
    if r.status == AFTER_CORRECTION and r.correction:
        out.append(f"*Correction:* {r.correction.rstrip('.')}.")
    if r.status == NOT_REPRODUCED and r.finding:
        out.append(f"*Found instead:* {r.finding.rstrip('.')}.")
    if r.status == NOT_COMPUTABLE:
        out.append("*Not counted: the claim cannot be computed for these inputs.*")
    if r.status == NEEDS_RIG and r.rig:
        out.append(f"*Consistent on the model. Measurement that would settle it:* {r.rig.rstrip('.')}.")
    out.append("")
    for line in r.evidence:
        out.append(line if line.startswith("- ") else f"- {line}")
    return "\n".join(out)


def changes_table(outcomes=None) -> str:
    """The summary of changes: printed | corrected or conjectured | where | evidence, one row per conclusion
    (claims with the same conclusion share a row, each printed value and each claim's value in it).

    ``outcomes`` are the :class:`~invpend.course.replication.core.Outcome` of the claims (default: every claim
    evaluated with Table 1 as printed).
    """
    rows = {}
    for o in _outcomes(outcomes):
        r = o.result
        if r is None or o.kind == DEFINITION or r.status not in (AFTER_CORRECTION, NOT_REPRODUCED):
            continue
        what = f"corrected: {r.correction}" if r.status == AFTER_CORRECTION else f"not reproduced: {r.finding}"
        if o.kind == HYPOTHESIS:
            what = f"(the registry's hypothesis, not the paper's claim) {what}"
        row = rows.setdefault(what, {"printed": [], "where": [], "ids": [], "evidence": []})
        row["evidence"].append(f"`{o.id}` {r.computed}")
        if o.claim.printed not in row["printed"]:
            row["printed"].append(o.claim.printed)
        if o.claim.source not in row["where"]:
            row["where"].append(o.claim.source)
        row["ids"].append(o.id)
    out = ["| printed | corrected or conjectured | where | evidence |", "|---|---|---|---|"]
    for what, row in rows.items():
        printed = "; ".join(row["printed"])
        out.append(f"| {_md_cell(printed)} | {_md_cell(what)} | {_md_cell('; '.join(row['where']))} | "
                   f"{_md_cell('; '.join(row['evidence']))} |")
    return "\n".join(out)


# ----------------------------------------------------------------------------- figures


def _figure(nrows=1, ncols=1, size=(7.0, 3.2)):
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=80, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes


def _fig_gains(ctx):
    fig, axes = _figure(1, 3, (9.0, 3.3))
    x = np.arange(4)
    for ax, c in zip(axes[0], ctx.table2()):
        series = (("Table 2 (printed)", c.gains), ("placed on Table 1", ctx.placed(c.case, "table1")),
                  ("placed on printed A, B", ctx.placed(c.case, "printed")),
                  ("placed on the design plant (reconstruction)", ctx.placed(c.case, "design")))
        for i, (label, K) in enumerate(series):
            ax.bar(x + (i - 1.5) * 0.2, np.abs(K), 0.2, label=label)
        ax.set_yscale("log")
        ax.set_xticks(x, [f"k{i + 1}" for i in range(4)])
        ax.set_title(f"case {c.case}")
        ax.set_ylabel("|gain| [V/m, V/rad, V s/m, V s/rad]" if c.case == 1 else "")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize=7)
    fig.suptitle("Table 2: printed gains vs design.place_gains")
    return fig


def _fig_printed_ab(ctx):
    fig, axes = _figure(1, 1, (7.0, 3.0))
    ax = axes[0][0]
    Ap, Bp = ctx.printed_model()
    Ac, Bc = ctx.model()
    names = [k.removeprefix("printed") for k in _ENTRIES]
    pr = [Ap[i, j] if m == "A" else Bp[i, 0] for m, i, j in _ENTRIES.values()]
    co = [Ac[i, j] if m == "A" else Bc[i, 0] for m, i, j in _ENTRIES.values()]
    x = np.arange(len(names))
    ax.bar(x - 0.2, pr, 0.4, label="printed (section 5)")
    ax.bar(x + 0.2, co, 0.4, label="from Table 1, corrected Δ")
    ax.set_yscale("symlog", linthresh=0.1)
    ax.set_xticks(x, names)
    ax.set_ylabel("entry value [SI]")
    ax.axhline(0, color="k", lw=0.5)
    ax.legend(fontsize=8)
    ax.set_title("Section 5: printed A, B vs (23)-(24) with Table 1")
    return fig


def _fig_identification(ctx):
    fig, axes = _figure(1, 1, (7.0, 3.0))
    ax = axes[0][0]
    imp = implied(ctx)
    t = np.linspace(0, 5, 1001)
    for key, label in (("loop", "K_m = G/μ (corrected (31)): ζ = {z}"), ("loop_printed31", "K_m = G μ (printed (31)): ζ = {z}")):
        lp = imp[key]
        ax.plot(t, second_order_step(t, lp["omega_n"], lp["zeta"]), label=label.format(z=fmt(lp["zeta"], 3)))
    ax.set_xlabel("t [s]")
    ax.set_ylabel("x / step [1]")
    ax.set_title(f"Fig. 4 loop implied by Table 1 (K1 = {fmt(ctx.K1())}), unit step of the reference")
    ax.legend(fontsize=8)
    return fig


def _fig_pendulum(ctx):
    """The hanging pendulum of claim table1-eps with the cart held: rig.simulate_experiment's free swing, ideal
    (viscous friction only, no noise or converters), for Table 1's ε and for a lightly damped one."""
    fig, axes = _figure(1, 1, (7.0, 3.0))
    ax = axes[0][0]
    p = ctx.table1
    imp = implied(ctx)
    for eps, label in ((p.eps, f"ε = {fmt(p.eps)} (Table 1): ζ_p = {fmt(imp['pendulum_zeta'], 3)}"),
                       (0.1 * imp["eps_critical"], "ε for ζ_p = 0.1 (for comparison)")):
        # one RK4 step per 2 ms sample: its error, of order (ω_n Δt)^5 ~ 1e-9, is far below what a plot shows
        settings = rig.VIRTUAL_RIG.replace(params=p.replace(eps=eps), max_step_s=rig.VIRTUAL_RIG.sampling_period_s)
        *_, states = rig.simulate_experiment("pendulum_swing", settings, ideal=True, return_states=True,
                                             release_angle=0.1, duration=5.0)
        ax.plot(states["t"], states["theta"], label=label)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("φ [rad]")
    ax.set_title("Hanging pendulum released from 0.1 rad, cart held\n"
                 "(simulated: the virtual rig's swing, viscous friction only)", fontsize=10)
    ax.legend(fontsize=8)
    return fig


def _fig_sampling(ctx):
    fig, axes = _figure(1, 1, (7.0, 3.0))
    ax = axes[0][0]
    dts = np.geomspace(1e-3, 0.2, 20)
    for variant, delay, label, style in (("design", 0.0, "design plant, printed gains", "-"),
                                         ("design", 1.0, "design plant, printed gains, one sample of delay", "--"),
                                         ("replaced", 0.0, "Table 1, re-placed gains", ":")):
        _, A, B, K = experiment_loop(ctx, 2, variant)
        ax.plot(1e3 * dts, [spectral_radius(A, B, K, h, velocity="difference", delay=delay) for h in dts], style,
                label=label)
    for r in sampling_periods(ctx):
        ax.axvline(1e3 * r["value_s"], color="grey", ls=":", lw=1)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("sampling period Δt [ms] (dotted: the periods quoted in sections 7-8)")
    ax.set_ylabel("spectral radius ρ")
    ax.set_title("Case 2, backward differences: the sampled loop's spectral radius")
    ax.legend(fontsize=7)
    return fig


def _fig_table3(ctx):
    _, model, virtual = table3(ctx)
    table = {**{f"M{case}": row for case, row in zip(model.gains, model.table().values())},
             **{f"R{case}": row for case, row in zip(virtual.gains, virtual.table().values())}}
    return metric_bars(table, ("settling", "peak_v", "recovery", "max_kick"), ncols=4,
                       title="Table 3 measured (experiments.table3_experiment): M1-M3 model (Table 1, re-placed gains),\n"
                             "R1-R3 virtual rig (synthetic), printed gains")


def _fig_deadzone(ctx):
    dz = dead_zone(ctx)
    runs = {k: dz.runs[k] for k in ("linear (no fix)", "gain schedule b = 3", "dead-zone inverse (d known)")}
    return time_histories(runs, ("x", "theta", "v"), figsize=(7.0, 5.0),
                          zoom={"theta": (-0.6, 0.6), "x": (-2.5, 2.5), "v": (-0.6, 0.6)},
                          title=(f"Case 2 on the model (Table 1, re-placed gains), dead zone {fmt(dz.dead_zone, 3)} V\n"
                                 "(assumed width): the wobble and two fixes"))


def _fig_fig6(ctx):
    f = fig6(ctx)
    keys = ("sim_corrected", "rig_printed", "sim_placed")
    runs = {FIG6_RUNS[k]: f.runs[FIG6_RUNS[k]] for k in keys}
    styles = {FIG6_RUNS["rig_printed"]: {"color": "k", "lw": 0.9}, FIG6_RUNS["sim_placed"]: {"color": "0.5", "ls": ":"}}
    return figure6(runs, figsize=(7.0, 3.8), styles=styles,
                   title=(f"Fig. 6 after correction (case 2, Δt = {fmt(1e3 * f.settings['dt'])} ms);\nthe 'experiment' "
                          "is the virtual rig (SYNTHETIC, no measured data)"))


FIGURES = {
    "gains": _fig_gains,
    "printed_ab": _fig_printed_ab,
    "identification": _fig_identification,
    "pendulum": _fig_pendulum,
    "sampling": _fig_sampling,
    "table3": _fig_table3,
    "deadzone": _fig_deadzone,
    "fig6": _fig_fig6,
}
"""Figure name -> function returning a :class:`matplotlib.figure.Figure` (no pyplot, any backend)."""


def make_figure(name: str, ctx=None):
    """The evidence figure ``name`` of :data:`FIGURES` (a new matplotlib Figure).

    ``ctx`` is the :class:`~invpend.course.replication.context.Context` whose computations it reuses (default a new
    one, Table 1 as printed).

    Raises
    ------
    ValueError
        If there is no figure of that name.
    """
    if name not in FIGURES:
        raise ValueError(f"name must be one of {sorted(FIGURES)}, got {name!r}")
    return FIGURES[name](Context() if ctx is None else ctx)


def figure_png(name: str, ctx=None) -> bytes:
    """The evidence figure ``name`` rendered to PNG bytes (for notebooks: ``display(Image(...))``).

    ``ctx`` is the :class:`~invpend.course.replication.context.Context` whose computations it reuses (default a new
    one, Table 1 as printed).
    """
    import io

    buf = io.BytesIO()
    fig = make_figure(name, ctx)
    fig.savefig(buf, format="png", dpi=80)
    _close(fig)
    return buf.getvalue()


def _close(fig):
    """Release a figure that pyplot may be tracking (those made by invpend.course.plots)."""
    import sys as _sys

    plt = _sys.modules.get("matplotlib.pyplot")
    if plt is not None:
        plt.close(fig)


# ----------------------------------------------------------------------------- report and CLI


TABLE1_FIELDS = ("m", "L", "J", "eps", "M", "mu", "G", "g")
"""The Table 1 values a perturbed report may change (:class:`invpend.PendulumParams`' fields, SI units)."""


def table1_changes(table1=None) -> list:
    """(name, value used, value as printed) for every Table 1 value that differs from the print, in field order.

    ``table1`` is the Table 1 used (default as printed: no row).
    """
    if table1 is None:
        return []
    printed = paper.table1()
    return [(n, getattr(table1, n), getattr(printed, n)) for n in TABLE1_FIELDS
            if getattr(table1, n) != getattr(printed, n)]


def table1_header(table1=None) -> str:
    """One line naming the Table 1 an evaluation used: as printed, or every changed value with its print.

    ``table1`` is the Table 1 used (default as printed).
    """
    changes = table1_changes(table1)
    if not changes:
        return "Table 1 as printed."
    return ("PERTURBED Table 1 (every other value as printed): "
            + "; ".join(f"{n} = {v:.6g} (printed {p:.6g}, × {v / p:.4g})" if p else f"{n} = {v:.6g} (printed {p:.6g})"
                        for n, v, p in changes) + ".")


def report_markdown(outcomes=None, figure_paths=None, table1=None) -> str:
    """The whole report as Markdown: the Table 1 used, rules, summary, per-part tables, summary of changes, then
    every claim.

    ``outcomes`` are the :class:`~invpend.course.replication.core.Outcome` of the claims (default: every claim
    evaluated with Table 1 as printed). ``figure_paths`` maps figure names to the image files linked,
    ``table1`` is the Table 1 they were evaluated with.
    """
    outcomes = _outcomes(outcomes)
    figure_paths = figure_paths or {}
    out = ["# Replication report", "", paper.CITATION, "", f"**{table1_header(table1)}**", "",
           "Generated by `python -m invpend replicate` from the claim registry `invpend.course.replication`; every number "
           "below is computed when the report is written. Anything labelled synthetic comes from a model, not from "
           "a rig. Numbers are shown rounded for reading, to 4 significant digits (3 for simulated and fitted "
           "quantities, whose methods are good to about 1e-8 relative); the claims decide on the unrounded values.", "",
           "## How the statuses are decided", "", RULES, "", "## Summary", "", markdown_summary(outcomes),
           "", "## The claims, part by part", "", part_tables(outcomes), "", "## Summary of changes", "",
           changes_table(outcomes), "", "## Evidence", ""]
    shown = set()
    for group, items in groups(outcomes).items():
        out += [f"### {group}", ""]
        for o in items:
            out += [markdown_claim(o, level=4), ""]
            fig = o.result.figure if o.result is not None else None
            if fig and fig not in shown and fig in figure_paths:
                out += [f"![{fig}]({figure_paths[fig]})", ""]
                shown.add(fig)
    return "\n".join(out)


def claims_table(outcomes=None) -> list:
    """The registry as plain records (id, group, kind, source, statement, printed, check, counterfactual, status,
    course's value, correction / finding / rig, error), for ``claims.json`` of the report and other tools.

    ``outcomes`` are the :class:`~invpend.course.replication.core.Outcome` of the claims (default: every claim
    evaluated with Table 1 as printed).
    """
    rows = []
    for o in _outcomes(outcomes):
        r = o.result
        rows.append({"id": o.id, "group": o.claim.group, "kind": o.kind, "source": o.claim.source,
                     "statement": o.claim.statement, "printed": o.claim.printed, "check": o.claim.tolerance,
                     "counterfactual": o.claim.counterfactual.change if o.claim.counterfactual else "",
                     "status": o.status, "computed": r.computed if r else "",
                     "correction": r.correction if r and r.status == AFTER_CORRECTION else "",
                     "finding": r.finding if r and r.status == NOT_REPRODUCED else "",
                     "rig": r.rig if r and r.status == NEEDS_RIG else "", "error": o.error})
    return rows


def _png(name: str, ctx) -> bytes:
    import io

    buf = io.BytesIO()
    fig = make_figure(name, ctx)
    fig.savefig(buf, format="png", dpi=80)
    _close(fig)
    return buf.getvalue()


def _png_or_none(name: str, ctx):
    """The figure's PNG, or None when what it draws is not computable for the context's Table 1."""
    try:
        return _png(name, ctx)
    except NOT_COMPUTABLE_ERRORS:
        return None


def write_report(report_dir, outcomes=None, ctx=None, figures=None, force: bool = False) -> Path:
    """Write ``report.md``, ``claims.json`` (:func:`claims_table`) and the figures (PNG) into ``report_dir``;
    return the path of ``report.md``. Files invpend did not write there (or that were edited since) are
    refused unless ``force`` (see :mod:`invpend.base.files`).

    ``figures`` (name -> PNG bytes) are figures already drawn; the others used by the outcomes are drawn here
    from ``ctx`` (default a new :class:`Context`).
    """
    ctx = Context() if ctx is None else ctx
    outcomes = evaluate_in(ctx, raise_errors=False) if outcomes is None else outcomes
    figures = dict(figures or {})
    used = {o.result.figure for o in outcomes if o.result is not None and o.result.figure}
    contents, paths = {}, {}
    for name in FIGURES:
        if name not in used:
            continue
        png = figures[name] if name in figures else _png_or_none(name, ctx)
        if png is None:
            continue
        contents[f"{name}.png"] = png
        paths[name] = f"{name}.png"
    contents["report.md"] = report_markdown(outcomes, paths, ctx.table1) + "\n"
    contents["claims.json"] = json.dumps(claims_table(outcomes), ensure_ascii=False, indent=1) + "\n"
    write_files(report_dir, contents, force=force, what="--report-dir")
    return Path(report_dir) / "report.md"


_SYMBOLIC_GROUPS = ("Equations (1)-(26): model", "Equations (27)-(37): estimation (section 5)")
_SECOND_CORE_FIGURES = ("printed_ab", "identification", "pendulum", "gains", "sampling", "table3", "fig6")
#: Sources whose claims share the closed-loop runs of the figures above ("table3", "fig6"): they are
#: evaluated in the process that draws those figures, so that each run is made once.
_SECOND_CORE_SOURCES = ("Table 3", "Fig. 6")


def _on_second_core(c) -> bool:
    """True for a claim evaluated in the forked process: a symbolic one, or one of a figure drawn there."""
    return c.group in _SYMBOLIC_GROUPS or any(s in c.source for s in _SECOND_CORE_SOURCES)


def _worker(ids, table1=None):
    """In a forked process: evaluate some claims, then draw the figures of :data:`_SECOND_CORE_FIGURES`;
    returns ({id: (result, error)}, {figure: PNG bytes}) (the parent writes the files)."""
    ctx = Context(table1)
    results = {}
    for cid in ids:
        o = _run(claim(cid), ctx, False)
        results[cid] = (o.result, o.error)
    figures = {}
    for name in _SECOND_CORE_FIGURES:
        png = _png_or_none(name, ctx)
        if png is not None:
            figures[name] = png
    return results, figures


def _evaluate_two_cores(table1=None):
    """Evaluate the registry on two cores: the symbolic claims, Table 3, Figure 6 and most figures in a forked
    process, the other claims here; the outcomes are those :func:`evaluate_in` gives (in registry order).
    Returns (outcomes, this process's context, {figure: PNG bytes} drawn by the other)."""
    import concurrent.futures
    import multiprocessing

    import control  # noqa: F401  (imported once, before the fork, for both processes)
    import matplotlib.figure  # noqa: F401  (likewise)

    ctx = Context(table1)
    theirs_ids = [c.id for c in claims() if _on_second_core(c)]
    try:
        pool = concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork"))
    except (ValueError, OSError):  # no fork on this platform: one core
        pool = None
    future = pool.submit(_worker, theirs_ids, table1) if pool else None
    mine = {c.id: _run(c, ctx, False) for c in claims() if c.id not in theirs_ids}
    theirs, figures = future.result() if future else _worker(theirs_ids, table1)
    if pool:
        pool.shutdown()
    outcomes = [mine[c.id] if c.id in mine else Outcome(c, *theirs[c.id]) for c in claims()]
    return outcomes, ctx, figures


def run_cli(report_dir: Path, force: bool = False, table1=None) -> int:
    """``python -m invpend replicate``: print the summary, write the report; 0 unless a check raised.

    ``table1``: the Table 1 to evaluate (default as printed; see :func:`table1_from_settings`), named in the
    summary's and the report's header. Statuses ``not reproduced`` and ``not computable`` are findings, not
    failures: the exit code is 1 if the evaluation of a claim raised an exception (listed on stderr), 2 if the
    report directory cannot be written (an OSError naming it, which the command line prints in one line).

    ``report_dir`` is the folder written; ``force`` lets it replace files invpend did not write there.
    """
    t0 = time.perf_counter()
    report_dir = Path(report_dir)
    if report_dir.exists() and not report_dir.is_dir():
        raise NotADirectoryError(f"--report-dir {report_dir} exists and is not a directory")
    try:  # refused before the evaluation, not after it
        out = prepare_dir(report_dir, what="--report-dir")
        check_targets(out, ["report.md", "claims.json", *(f"{name}.png" for name in FIGURES)], force)
    except OSError as exc:
        raise type(exc)(f"cannot write the report into {report_dir}: {exc}") from None
    outcomes, ctx, figures = _evaluate_two_cores(table1)
    print(format_summary(outcomes, table1=table1))
    try:
        path = write_report(report_dir, outcomes, ctx, figures, force=force)
    except OSError as exc:
        raise type(exc)(f"cannot write the report into {report_dir}: {exc}") from None
    errors = [o for o in outcomes if o.result is None]
    print(f"\nreport: {path}  ({time.perf_counter() - t0:.1f} s)")
    for o in errors:
        print(f"error in claim {o.id}: {o.error}", file=sys.stderr)
    return 1 if errors else 0


def table1_from_settings(settings=(), path=None):
    """The Table 1 of ``python -m invpend replicate --table1 FILE --set NAME=VALUE ...``.

    ``path``: a CSV with the columns ``symbol`` and ``value_si`` (the layout of the package's
    ``data/paper/table1.csv``, UTF-8 with or without a byte-order mark, as a spreadsheet saves it; its other rows,
    ζ and K1, are ignored); ``settings``: strings ``NAME=VALUE`` (NAME one of :data:`TABLE1_FIELDS`, VALUE in SI
    units), applied after the file. None when neither changes anything.

    Raises
    ------
    ValueError
        A setting not of the form NAME=VALUE, an unknown name, a value that is not a number, a file that is not a
        small UTF-8 CSV with those columns, a symbol that is neither a field nor one of table1.csv's other rows (a
        misspelt one would leave its value as printed without a word), a symbol given twice, or values that
        :class:`invpend.PendulumParams` refuses (the message names the value).
    """
    changes = _table1_file(path) if path is not None else {}
    for item in settings:
        name, sep, value = str(item).partition("=")
        name = name.strip()
        if not sep or name not in TABLE1_FIELDS:
            raise ValueError(f"--set must be NAME=VALUE with NAME one of {', '.join(TABLE1_FIELDS)}, got {item!r}")
        changes[name] = _number(f"--set {name}", value)
    if not changes:
        return None
    return paper.table1().replace(**changes)


_TABLE1_FILE_MAX_BYTES = 1_000_000
"""Largest --table1 file read (the package's table1.csv is 2 kB): anything larger is not a Table 1."""


def _table1_file(path) -> dict:
    """{field: value} of a --table1 CSV (see :func:`table1_from_settings`), line numbers in every refusal."""
    what = f"--table1 {path}"
    try:
        size = Path(path).stat().st_size
        if size > _TABLE1_FILE_MAX_BYTES:
            raise ValueError(f"{what}: {size:,} bytes is not a Table 1 CSV (at most {_TABLE1_FILE_MAX_BYTES:,})")
        text = Path(path).read_bytes().decode("utf-8-sig")
    except OSError as exc:
        raise type(exc)(f"{what}: cannot read it ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"{what}: not a UTF-8 text file (byte {exc.object[exc.start]:#04x} at offset "
                         f"{exc.start})") from None
    reader = csv.DictReader(text.splitlines())
    if not reader.fieldnames or not {"symbol", "value_si"} <= set(reader.fieldnames):
        raise ValueError(f"{what}: the CSV must have the columns symbol and value_si (as data/paper/table1.csv), "
                         f"got {reader.fieldnames}")
    others = {r["symbol"] for r in paper.table1_rows()} - set(TABLE1_FIELDS)
    changes, lines = {}, {}
    try:
        for row in reader:
            symbol, line = (row["symbol"] or "").strip(), reader.line_num
            if symbol in others:
                continue
            if symbol not in TABLE1_FIELDS:
                raise ValueError(f"{what} line {line}: unknown symbol {symbol!r} (one of {', '.join(TABLE1_FIELDS)}, "
                                 f"or {', '.join(sorted(others))}, which are ignored)")
            if symbol in changes:
                raise ValueError(f"{what} line {line}: {symbol} given again (first on line {lines[symbol]})")
            changes[symbol], lines[symbol] = _number(f"{what} line {line}: {symbol}", row["value_si"]), line
    except csv.Error as exc:
        raise ValueError(f"{what} line {reader.line_num}: {exc}") from None
    return changes


def _number(what: str, text: str) -> float:
    try:
        return float(str(text).strip())
    except ValueError:
        raise ValueError(f"{what} must be a number in SI units, got {text!r}") from None
