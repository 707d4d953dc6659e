"""Claims on the numeric A and B printed in section 5: do they come from Table 1 through (23)-(24)?"""

from __future__ import annotations

import numpy as np

from invpend.plant import paper
from invpend.plant.derivation import structural_ratios
from invpend.analysis.estimation import params_implied_by_printed_matrices
from invpend.plant.model import linear_model
from invpend.course.replication.context import ESTIMATED, array_from_key, array_key, shared
from invpend.course.replication.core import NUMBER, Counterfactual, Result, decide, fmt, register

G_AB = "Section 5: the printed A and B"

_ENTRIES = {  # id -> (matrix, row, column), zero-based
    "printedA32": ("A", 2, 1), "printedA33": ("A", 2, 2), "printedA34": ("A", 2, 3),
    "printedA42": ("A", 3, 1), "printedA43": ("A", 3, 2), "printedA44": ("A", 3, 3),
    "printedB3": ("B", 2, 0), "printedB4": ("B", 3, 0),
}


def _half_unit(value: float) -> float:
    """Half a unit of the last printed digit of a value as printed (e.g. 10.6 -> 0.05, -81.56 -> 0.005)."""
    text = repr(float(value))
    decimals = len(text.split(".")[1]) if "." in text and not text.endswith(".0") else 0
    return 0.5 * 10.0 ** (-decimals)


def _as_printed(value: float) -> str:
    """A printed entry with its printed digits (122.35, not 122.3): the shortest text that reads back as it."""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def _pick(mat, i, j, A, B):
    return A[i, j] if mat == "A" else B[i, 0]


def _propagated(ctx, fun) -> np.ndarray:
    """Worst-case absolute change of ``fun(ctx.table1)`` when each estimated Table 1 value moves by half a
    unit of its last printed digit (first order, summed)."""
    params = ctx.table1
    base = np.asarray(fun(params), dtype=float)
    total = np.zeros_like(base)
    for name in ESTIMATED:
        h, v = ctx.rounding()[name], getattr(params, name)
        up = np.asarray(fun(params.replace(**{name: v * (1 + h)})), dtype=float)
        dn = np.asarray(fun(params.replace(**{name: v * (1 - h)})), dtype=float)
        total += np.abs(up - dn) / 2
    return total


def _from_table1(ctx):
    """Table 1 through (23)-(24) with the corrected Δ, rounded as the print rounds each entry."""
    Ap, Bp = ctx.printed_model()
    Ac, Bc = ctx.model()
    A = np.array([[round(Ac[i, j], 2) for j in range(4)] for i in range(4)])
    B = np.array([[round(Bc[i, 0], 1 if i == 2 else 2)] for i in range(4)])
    A[:2] = Ap[:2]
    return A, B


_AS_TABLE1 = Counterfactual("the printed A, B replaced by Table 1's (corrected Δ), rounded to the printed digits",
                            inputs=lambda ctx: {"printed_matrices": _from_table1(ctx)})


def _ab_check(claim_id: str):
    mat, i, j = _ENTRIES[claim_id]
    name = claim_id.removeprefix("printed")

    def check(ctx) -> Result:
        printed = _pick(mat, i, j, *ctx.printed_model())
        corr = _pick(mat, i, j, *ctx.model())
        as_pr = _pick(mat, i, j, *ctx.printed_delta_model())

        def both(p):
            A, B = linear_model(p)
            return np.concatenate([A.ravel(), B.ravel()])

        prop = _propagated(ctx, both)
        tol = _half_unit(printed) + (prop[4 * i + j] if mat == "A" else prop[16 + i])
        holds = abs(printed - as_pr) <= tol
        corrected = abs(printed - corr) <= tol
        return Result(decide(holds, corrected), f"{fmt(corr)} (Table 1, corrected Δ)", (
            f"{name}: printed {_as_printed(printed)}; from Table 1 with the corrected Δ {fmt(corr)}; with the printed Δ "
            f"{fmt(as_pr)}; tolerance ±{fmt(tol, 2)} (half a unit of the printed digit + Table 1's rounding propagated).",
            f"printed / computed = {fmt(printed / corr) if corr else 'inf'}.",
        ), correction="Δ corrected in (23)-(24) (proven by eq23-delta)",
            finding=("the printed matrices do not come from Table 1 (printedAB-structure: they fit the structure of (23) "
                     "with other parameters, and B not at all)"),
            values={"printed": printed, "computed": corr, "computed_printed_delta": as_pr, "tol": tol},
            figure="printed_ab")

    return check


for _id, (_mat, _i, _j) in _ENTRIES.items():  # the ids are the literal keys of _ENTRIES
    _name = _id.removeprefix("printed")
    register(_id, group=G_AB, kind=NUMBER, source="section 5 (printed A, B), eqs. (23)-(24)",
             statement=f"Entry {_name} of the numeric {_mat} printed in section 5, computed from Table 1.",
             printed=f"{_name} = {_as_printed(_pick(_mat, _i, _j, *paper.printed_matrices()))}",
             tolerance="half a unit of the entry's last printed digit + Table 1's rounding propagated through (23)-(24)",
             counterfactual=_AS_TABLE1)(_ab_check(_id))


def _printed_structure(A_key, B_key) -> tuple:
    """(rows 1-2 and column 1 of A, rows 1-2 of B as in (23)-(24); derivation.structural_ratios; the rounding of
    the printed entries propagated to each ratio, first order, summed) of the printed A, B (context.array_key):
    they read the printed matrices only, so evaluations share them (context.shared)."""
    Ap, Bp = array_from_key(A_key), array_from_key(B_key)
    top_ok = bool(np.array_equal(Ap[:2], np.array([[0, 0, 1, 0], [0, 0, 0, 1.0]])) and np.all(Ap[2:, 0] == 0)
                  and np.all(Bp[:2] == 0))
    rows = structural_ratios(Ap, Bp)
    spread = np.zeros(len(rows))
    for mat, i, j in _ENTRIES.values():
        h = _half_unit(_pick(mat, i, j, Ap, Bp))
        for sign in (1, -1):
            A2, B2 = Ap.copy(), Bp.copy()
            (A2 if mat == "A" else B2)[i, j] += sign * h
            r2 = structural_ratios(A2, B2)
            spread += 0.5 * np.abs([a.first_value / a.second_value - b.first_value / b.second_value
                                    for a, b in zip(r2, rows)])
    return top_ok, rows, spread


@register("printedAB-structure", group=G_AB, kind=NUMBER, source="section 5, eqs. (23)-(24)",
          statement="The printed A and B have the form (23)-(24) (the matrices of some cart-pendulum).",
          printed="A, B of section 5",
          tolerance="each pair of entries that (23)-(24) tie to one parameter group must agree, with positive values, "
                    "within the rounding of the printed entries propagated to the pair's ratio",
          counterfactual=_AS_TABLE1)
def _ab_structure(ctx) -> Result:
    Ap, Bp = ctx.printed_model()
    top_ok, rows, spread = shared(_printed_structure, array_key(Ap), array_key(Bp))
    ev = [f"Rows 1-2 and column 1 of A, rows 1-2 of B as in (23)-(24): {top_ok}."]
    ok_all = top_ok
    for r, s in zip(rows, spread):
        agree = r.first_value > 0 and r.second_value > 0 and abs(r.first_value / r.second_value - 1) <= s
        ok_all = ok_all and agree
        ev.append(f"{r.name}: {r.first} = {fmt(r.first_value)}, {r.second} = {fmt(r.second_value)} (ratio "
                  f"{fmt(r.first_value / r.second_value)}, rounding allows ±{fmt(s, 2)}) → agree: {agree}.")
    t1 = {r.name: r.first_value for r in structural_ratios(*ctx.model())}
    ev.append("Table 1 values of the same groups: " + ", ".join(
        f"{k} = {fmt(v)}" if np.isfinite(v) else f"{k} undefined (0/0: this Table 1 makes both entries 0)"
        for k, v in t1.items()) + ".")
    p = ctx.table1
    inv = params_implied_by_printed_matrices(Ap, Bp, p.m, p.L, p.g)
    ev.append(f"Inverting (23)-(24) with Table 1's m, L (estimation.params_implied_by_printed_matrices): "
              f"M = {fmt(inv['M'])} kg, J = {fmt(inv['J'])} kg m², μ = {fmt(inv['mu'])} kg/s, ε = {fmt(inv['eps'])}, "
              f"G = {fmt(inv['G'])}; " + (f"B4 would then be {fmt(inv['predicted']['B[3]'])} (printed {fmt(Bp[3, 0])})."
                                          if np.isfinite(inv['predicted']['B[3]']) else
                                          "no physical plant has these values (each must be positive), so (24) "
                                          f"predicts no B4 (printed {fmt(Bp[3, 0])})."))
    return Result(decide(ok_all), "structure of (23)-(24): " + ("holds" if ok_all else "fails"), tuple(ev),
                  finding=("A is close to the structure of (23) but for a plant with another (m+M)/(mL) than Table 1's "
                           f"{fmt(next(iter(t1.values())))}; B = ({fmt(Bp[2, 0])}, {fmt(Bp[3, 0])}) cannot come from (24), "
                           "whose B3 and B4 have opposite signs. The printed matrices belong to another parameter set."),
                  values={r.name: (r.first_value, r.second_value) for r in rows}, figure="printed_ab")
