"""Claims of sections 6-8: the design statements and the experiments on the rig.

An experiment on the rig has no recording here, so it ``needs the rig``; it is checked on a model and
the evidence says whether it is consistent there (a contradiction on the model makes it ``not
reproduced``). The model of a rig run is the plant the printed gains were designed on, as
reconstructed (:func:`invpend.control.table2_inverse.design_plant`): on Table 1's plant they do not stabilise the
pendulum. The virtual rig (SYNTHETIC) is evidence only, never a measurement.
"""

from __future__ import annotations

import math

import numpy as np

from scipy.optimize import linear_sum_assignment

from invpend.plant import paper
from invpend import rig
from invpend.control.design import closed_loop_poles, peak_voltage, place_gains
from invpend.analysis.section7 import (DZ_LAWS, FIG6_RUNS, apparent_dead_zone, dead_zone_experiment, figure6_experiment,
                                 rig_compensation_experiment, table3_claims, table3_experiment, virtual_rig_options)
from invpend.analysis.metrics import compare_runs
from invpend.plant.model import linear_model
from invpend.plant.numerics import zoh
from invpend.course.replication.context import array_from_key, array_key, memoised, shared
from invpend.course.replication.core import EQUATION, HYPOTHESIS, RIG, Counterfactual, Result, decide, fmt, register, vec
from invpend.simulation import discrete_closed_loop, simulate, spectral_radius, stability_boundary
from invpend.simulation.linear import _default_observer_poles
from invpend.control.table2_inverse import design_plant

G_EXP = "Sections 6-8: design statements and experiments"

_X0 = (0.0, 0.1, 0.0, 0.0)  # a 0.1 rad (5.7°) tilt: a typical start of a balancing run


# ----------------------------------------------------------------------------- the context of sections 6-8
# Functions of a Context (invpend.course.replication.context) that only these claims and their figures use.


def sampling_periods(ctx) -> list:
    """The sampling periods of sections 7-8 (rows as :func:`invpend.plant.paper.sampling_periods`), or a counterfactual's.

    ``ctx`` is the evaluation's :class:`~invpend.course.replication.context.Context`.
    """
    return ctx.input("sampling_periods") or paper.sampling_periods()


def sampling(ctx, name: str) -> float:
    """The period [s] of the row ``name`` of :func:`sampling_periods` (the names of
    :func:`invpend.plant.paper.sampling_period`).

    ``ctx`` is the evaluation's :class:`~invpend.course.replication.context.Context`.
    """
    return next(r["value_s"] for r in sampling_periods(ctx) if r["name"] == name)


def dt_used(ctx) -> float:
    """The sampling period the experiments of section 7 ran at [s].

    ``ctx`` is the evaluation's :class:`~invpend.course.replication.context.Context`.
    """
    return sampling(ctx, "experiment")


def experiment_gains(ctx) -> dict:
    """The gains the rig ran: {case: K} of Table 2 as printed (or a counterfactual's Table 2).

    ``ctx`` is the evaluation's :class:`~invpend.course.replication.context.Context`.
    """
    return {c.case: c.gains for c in ctx.table2()}


def experiment_loop(ctx, case: int, variant: str):
    """(params, A, B, K) of an experiment model.

    "printed": Table 1's plant, the printed gains; "design": the reconstructed design plant,
    the printed gains; "replaced": Table 1's plant, the gains re-placed on it.

    ``ctx`` is the evaluation's :class:`~invpend.course.replication.context.Context`. ``case`` is the Table 2 case
    (1-3) and ``variant`` one of the three below.
    """
    K = experiment_gains(ctx)[case]
    if variant == "printed":
        return (ctx.table1, *ctx.model(), K)
    if variant == "design":
        d = ctx.design()
        return (d.params, d.A, d.B, K)
    if variant == "replaced":
        return (ctx.table1, *ctx.model(), ctx.placed(case, "table1"))
    raise ValueError(f"variant must be 'printed', 'design' or 'replaced', got {variant!r}")


@memoised
def rho(ctx, case: int, variant: str, dt: float, delay: float = 0.0) -> float:
    """simulation.spectral_radius of an experiment loop (backward differences).

    ``ctx`` is the evaluation's :class:`~invpend.course.replication.context.Context`. ``case`` is the Table 2 case
    (1-3) and ``variant`` one of :func:`experiment_loop`'s. ``dt`` [s] is the sampling period and ``delay``
    the computation delay in samples.
    """
    _, A, B, K = experiment_loop(ctx, case, variant)
    return spectral_radius(A, B, K, dt, velocity="difference", delay=delay)


@memoised
def boundary(ctx, case: int, variant: str, delay: float = 0.0) -> float:
    """simulation.stability_boundary of an experiment loop (backward differences), 1-500 ms.

    ``ctx`` is the evaluation's :class:`~invpend.course.replication.context.Context`. ``case`` is the Table 2 case
    (1-3) and ``variant`` one of :func:`experiment_loop`'s. ``delay`` is the computation delay in samples.
    """
    _, A, B, K = experiment_loop(ctx, case, variant)
    return stability_boundary(A, B, K, dt_min=1e-3, dt_max=0.5, n_grid=20, velocity="difference", delay=delay)


def simulate_case(ctx, case: int, variant: str, t_end: float, x0, **options):
    """simulation.simulate of an experiment loop at the sampling period used (backward differences unless given).

    ``ctx`` is the evaluation's :class:`~invpend.course.replication.context.Context`. ``case`` is the Table 2 case
    (1-3) and ``variant`` one of :func:`experiment_loop`'s. ``t_end`` [s] is the run's length, ``x0`` its
    initial state and ``options`` go to :func:`invpend.simulate`.
    """
    params, _, _, K = experiment_loop(ctx, case, variant)
    options.setdefault("velocity", "difference")
    return simulate(params, K, dt_used(ctx), t_end, x0, **options)


def _table3_on_virtual_rig(gains: tuple, dt: float, options: tuple):
    """experiments.table3_experiment on invpend.rig.TRUE_PARAMS; ``gains`` ((case, array_key), ...), ``options``
    the items of the simulation options."""
    return table3_experiment(params=rig.TRUE_PARAMS, gains={c: array_from_key(k) for c, k in gains}, dt=dt,
                             **dict(options))


def _compensation_on_virtual_rig(gains: tuple, dt: float, laws: tuple):
    """experiments.rig_compensation_experiment with ``gains`` an array_key."""
    return rig_compensation_experiment(gains=array_from_key(gains), dt=dt, laws=laws)


def _figure6(dt: float):
    return figure6_experiment(dt=dt)


@memoised
def table3(ctx) -> tuple:
    """(printed gains on Table 1, model with re-placed gains, virtual rig): experiments.Table3Result each,
    a fall recorded in its ``fell_at``.

    ``ctx`` is the evaluation's :class:`~invpend.course.replication.context.Context`.
    """
    printed = experiment_gains(ctx)
    on_t1 = table3_experiment(params=ctx.table1, gains=printed, velocity="difference", kicks=())
    replaced = {c: ctx.placed(c, "table1") for c in (1, 2, 3)}
    replaced.update(ctx.input("gains", {}))  # a counterfactual's gains for the model
    model = table3_experiment(params=ctx.table1, gains=replaced, velocity="difference")
    return on_t1, model, virtual_table3(ctx)


def virtual_table3(ctx):
    """Table 3 on the virtual rig with the printed gains (shared by evaluations, read-only).

    ``ctx`` is the evaluation's :class:`~invpend.course.replication.context.Context`.
    """
    gains = tuple((c, array_key(K)) for c, K in experiment_gains(ctx).items())
    return shared(_table3_on_virtual_rig, gains, paper.sampling_period(), tuple(virtual_rig_options().items()))


@memoised
def dead_zone(ctx):
    """experiments.dead_zone_experiment on Table 1 with case 2's gains re-placed (the dead zone's width a
    counterfactual may change).

    ``ctx`` is the evaluation's :class:`~invpend.course.replication.context.Context`.
    """
    laws = [n for n in DZ_LAWS if "ramp" not in n and "d/2" not in n]
    return dead_zone_experiment(params=ctx.table1, gains=ctx.placed(2, "table1"), dead_zone=ctx.input("dead_zone"),
                                laws=laws)


def rig_compensation(ctx):
    """The compensation on the virtual rig, case 2's printed gains (shared by evaluations, read-only).

    ``ctx`` is the evaluation's :class:`~invpend.course.replication.context.Context`.
    """
    return shared(_compensation_on_virtual_rig, array_key(experiment_gains(ctx)[2]), paper.sampling_period(),
                  ("linear (no fix)", "gain schedule b = 3"))


def fig6(ctx):
    """Figure 6 at the sampling period used (shared by evaluations, read-only).

    ``ctx`` is the evaluation's :class:`~invpend.course.replication.context.Context`.
    """
    return shared(_figure6, dt_used(ctx))


@memoised
def angle_lsb(ctx) -> float:
    """One step of the 12-bit A/D on θ [rad] (the virtual rig's potentiometer scale; the paper gives the
    converter's 12 bits, not the sensor's range).

    ``ctx`` is the evaluation's :class:`~invpend.course.replication.context.Context`.
    """
    return float(virtual_rig_options()["adc"][1].lsb)



def _ms(name: str) -> str:
    return fmt(1e3 * paper.sampling_period(name))


def _period(name: str, value: float) -> Counterfactual:
    quantity = next(r["quantity"] for r in paper.sampling_periods() if r["name"] == name)

    def inputs(ctx):
        rows = [dict(r, value_s=value) if r["name"] == name else r for r in sampling_periods(ctx)]
        return {"sampling_periods": rows}

    return Counterfactual(f"the {quantity} printed as {fmt(1e3 * value)} ms", inputs=inputs)


def _design_note(ctx) -> str:
    return (f"Model: the printed gains on the reconstructed design plant (table2.design_plant: {ctx.design().description}); "
            "on Table 1's plant they are unstable.")


@register("sampling-3.66ms", group=G_EXP, kind=RIG, source="section 7",
          statement=f"Case 2 was run (and Fig. 6 recorded) with a sampling period of {_ms('experiment')} ms.",
          printed=f"Δt = {_ms('experiment')} ms, stable",
          tolerance="consistency: spectral radius of the sampled loop (ZOH, backward differences) < 1 (an exact bound)",
          counterfactual=_period("experiment", 0.2))
def _sampling_used(ctx) -> Result:
    dt = dt_used(ctx)
    rd, rp, rr = rho(ctx, 2, "design", dt), rho(ctx, 2, "printed", dt), rho(ctx, 2, "replaced", dt)
    return Result(decide(True, consistent=rd < 1, decidable=False), f"ρ = {fmt(rd, 5)} (design plant)", (
        _design_note(ctx),
        f"simulation.spectral_radius at Δt = {fmt(1e3 * dt)} ms, case 2, backward differences: design plant "
        f"ρ = {fmt(rd, 5)}; Table 1's plant with the printed gains ρ = {fmt(rp, 5)}; with re-placed gains ρ = {fmt(rr, 5)}.",
    ), finding=f"the sampled loop is unstable at {fmt(1e3 * dt)} ms on the design plant (ρ = {fmt(rd, 4)})",
        rig="run case 2 at the paper's period and record x, θ", values={"rho_design": rd, "rho_printed": rp},
        figure="sampling")


def _range_check(claim_id: str, default_delay: float):
    def check(ctx) -> Result:
        delay = float(ctx.input("delay", default_delay))
        lo, hi = sampling(ctx, "shortest_stable"), sampling(ctx, "longest_stable")
        grid = [float(h) for h in np.linspace(lo, hi, 10)]
        rd = {c: max(rho(ctx, c, "design", h, delay) for h in grid) for c in (1, 2, 3)}
        bd = {c: boundary(ctx, c, "design", delay) for c in (1, 2, 3)}
        worst = [c for c, v in rd.items() if v >= 1]
        return Result(decide(True, consistent=not worst, decidable=False),
                      "max ρ " + ", ".join(f"case {c} {fmt(v, 4)}" for c, v in rd.items()), (
            _design_note(ctx),
            f"Computation delay: {fmt(delay)} sample(s). Largest spectral radius over {fmt(1e3 * lo)}-{fmt(1e3 * hi)} ms "
            "(10 periods, backward differences): " + ", ".join(f"case {c} {fmt(v, 4)}" for c, v in rd.items()) + ".",
            "Stability boundaries (simulation.stability_boundary): "
            + ", ".join(f"case {c} {fmt(1e3 * b, 3)} ms" for c, b in bd.items()) + ".",
            "Section 8 (b) does not say for which case; all three are checked.",
        ), finding=(f"with {fmt(delay)} sample(s) of computation delay case(s) {worst} lose stability inside "
                    f"{fmt(1e3 * lo)}-{fmt(1e3 * hi)} ms (case {worst[0] if worst else ''} from "
                    f"{fmt(1e3 * bd[worst[0]], 3) if worst else ''} ms)"),
            rig="run each case at periods from 3 to 30 ms and note where control is lost; say when the command is output",
            values={"rho_design": rd, "boundary": bd, "delay": delay}, figure="sampling")

    return check


register("sampling-3-30ms", group=G_EXP, kind=RIG, source="section 8 (b)",
         statement=f"Stable control was obtained for sampling periods from {_ms('shortest_stable')} to "
                   f"{_ms('longest_stable')} ms.", printed=f"stable for {_ms('shortest_stable')} ≤ Δt ≤ "
         f"{_ms('longest_stable')} ms",
         tolerance="consistency: spectral radius < 1 on a grid of 10 periods over that range, cases 1-3, no "
                   "computation delay (an exact bound)",
         counterfactual=Counterfactual("one sample of computation delay", inputs=lambda ctx: {"delay": 1.0}))(
    _range_check("sampling-3-30ms", 0.0))
register("sampling-3-30ms-delay", group=G_EXP, kind=HYPOTHESIS, source="section 8 (b), the registry's reading",
         statement=f"The registry's hypothesis (the paper says nothing of a delay): stable control for {_ms('shortest_stable')} "
                   f"to {_ms('longest_stable')} ms also holds if the command is output one whole sample late. At "
                   f"{_ms('longest_stable')} ms that would be {_ms('longest_stable')} ms of computation in a "
                   f"loop that ran at {_ms('experiment')} ms.",
         printed=f"stable for {_ms('shortest_stable')} ≤ Δt ≤ {_ms('longest_stable')} ms",
         tolerance="consistency: spectral radius < 1 on the grid, cases 1-3, one whole sample of delay",
         counterfactual=Counterfactual("no computation delay", inputs=lambda ctx: {"delay": 0.0}))(
    _range_check("sampling-3-30ms-delay", 1.0))


@register("sampling-40ms", group=G_EXP, kind=RIG, source="section 7",
          statement="Lengthening the sampling period made the loop gradually less stable until control was lost at "
                    f"{_ms('control_lost')} ms (case 2).", printed=f"lost at Δt = {_ms('control_lost')} ms",
          tolerance="consistency: the linear stability boundary of case 2 must lie after the longest stable period of "
                    "section 8 (b) and no later than the period of lost control (both printed)",
          counterfactual=_period("control_lost", 0.12))
def _sampling_lost(ctx) -> Result:
    lo, hi = sampling(ctx, "longest_stable"), sampling(ctx, "control_lost")
    delay = float(ctx.input("delay", 0.0))
    b = boundary(ctx, 2, "design", delay)
    b1 = boundary(ctx, 2, "design", 1.0)
    inside = bool(math.isfinite(b) and lo < b <= hi)
    return Result(decide(True, consistent=inside, decidable=False),
                  f"boundary {fmt(1e3 * b, 3)} ms (design plant); {fmt(1e3 * b1, 3)} ms with one sample of delay", (
        _design_note(ctx),
        f"simulation.stability_boundary, case 2, backward differences, {fmt(delay)} sample(s) of delay: "
        f"{fmt(1e3 * b, 3)} ms; with one whole sample of delay: {fmt(1e3 * b1, 3)} ms.",
        f"Table 1's plant with the printed gains: {fmt(1e3 * boundary(ctx, 2, 'printed'))} ms (0 = unstable at every period).",
    ), finding=(f"the linear loop stays stable up to {fmt(1e3 * b, 3)} ms, not {fmt(1e3 * hi)} ms; one sample of "
                f"computation delay brings it to {fmt(1e3 * b1, 3)} ms. Friction, quantisation and saturation, which "
                "the linear check leaves out, may account for the rest"),
        rig="lengthen the period of a case-2 run step by step and note where control is lost",
        values={"boundary": b, "boundary_delay": b1}, figure="sampling")


def _scales(ctx):
    """The scales of case 2's pole pattern that span Table 2 (slowest pole of case 1 to fastest of case 3)."""
    mags = [np.abs(c.poles) for c in ctx.table2()]
    base = mags[1]
    return tuple(ctx.input("pole_scales", tuple(np.linspace(mags[0].min() / base.min(), mags[2].max() / base.max(), 6))))


@register("sec6-speed-vs-effort", group=G_EXP, kind=EQUATION, source="section 6",
          statement="Moving the eigenvalues further left speeds up the response but needs a larger control voltage "
                    "(risking saturation of the servo amplifier); closer to the axis, less voltage but a slower response.",
          printed="faster poles ⇒ larger voltage",
          tolerance="case 2's pole pattern scaled over the range Table 2 spans, gains placed on Table 1 (corrected Δ): "
                    "the peak |v| from a 0.1 rad tilt must grow with the scale by more than the integration's "
                    "resolution (1e-6 relative)",
          counterfactual=Counterfactual("the pattern scaled to 0.05-0.25 (poles slower than the pendulum's own "
                                        "instability)", inputs=lambda ctx: {"pole_scales": (0.05, 0.1, 0.15, 0.2, 0.25)}))
def _speed_vs_effort(ctx) -> Result:
    A, B = ctx.model()
    base = ctx.case(2).poles
    scales = _scales(ctx)
    peaks = []
    for s in scales:
        K = place_gains(A, B, s * base)
        peaks.append(peak_voltage(A, B, K, _X0, t_final=max(5.0, 5.0 / s), n_points=2001)[0])
    grows = all(b > a * (1 + 1e-6) for a, b in zip(peaks, peaks[1:]))
    p = ctx.table1
    unstable = math.sqrt(p.m * p.g * p.L / p.inertia_pivot)
    return Result(decide(grows), "peak |v| " + " → ".join(fmt(v, 3) for v in peaks) + " V", (
        f"Scales of case 2's poles {vec(scales, 3)} (slowest |λ| {fmt(min(scales) * np.abs(base).min(), 3)} to fastest "
        f"{fmt(max(scales) * np.abs(base).max(), 3)} 1/s); peak |v| from a 0.1 rad tilt (design.peak_voltage): "
        + ", ".join(fmt(v, 3) for v in peaks) + " V.",
        f"The decay rate is the scale itself (poles placed); the claim is the voltage's growth. Below about the "
        f"pendulum's own rate sqrt(m g L/(J + m L²)) = {fmt(unstable, 3)} 1/s slower poles need more voltage again.",
        "Reading: section 6 states a property of pole placement on the paper's plant, not of Table 2's numbers; it is "
        "checked as written with the gains design.place_gains gives on Table 1 for the scaled poles.",
    ), finding="the peak voltage does not grow with the speed of the poles over this range",
        values={"scales": scales, "peaks": peaks})


def _rounding_spread(ctx, variant: str, t_end: float = 3.0) -> float:
    """Largest change of the continuous response (x, θ relative to their peaks) that the printed rounding of the
    gains (±0.005) and of Table 1's estimated values (half a unit of their last digit) can cause, summed."""
    params, A, B, K = experiment_loop(ctx, 2, variant)
    dt = dt_used(ctx)
    n = int(round(t_end / dt))

    def resp(A_, B_, K_):
        E = zoh(A_ + B_ @ K_[None, :], np.zeros((4, 1)), dt)[0]  # the free closed loop over one period
        x, out = np.array(_X0), []
        for _ in range(n):
            out.append(x[:2].copy())
            x = E @ x
        return np.array(out)

    base = resp(A, B, K)
    peak = np.abs(base).max(axis=0)
    total = 0.0
    half = float(ctx.input("gain_halfunit", 0.005))
    for j in range(4):
        for s in (1, -1):
            dk = np.zeros(4)
            dk[j] = half * s
            total += 0.5 * float(np.max(np.abs(resp(A, B, K + dk) - base).max(axis=0) / peak))
    rnd = ctx.rounding()
    for name in ("J", "eps", "M", "mu", "G"):
        for s in (1, -1):
            A2, B2 = linear_model(params.replace(**{name: getattr(params, name) * (1 + s * rnd[name])}))
            total += 0.5 * float(np.max(np.abs(resp(A2, B2, K) - base).max(axis=0) / peak))
    return total


def _sampled_departure(ctx, variant: str) -> float:
    """Largest difference of x, θ (relative to their peaks) between the linear loop sampled at the paper's period
    (backward differences) and the continuous A + BK, case 2 from a 0.1 rad tilt over 3 s (inf if the continuous
    loop is unstable)."""
    dt = dt_used(ctx)
    n = int(round(3.0 / dt))
    x0 = np.array(_X0)
    _, A, B, K = experiment_loop(ctx, 2, variant)
    if not np.all(np.real(np.linalg.eigvals(A + B @ K[None, :])) < 0):
        return math.inf
    Phi, _ = discrete_closed_loop(A, B, K, dt, velocity="difference")
    Ec = zoh(A + B @ K[None, :], np.zeros((4, 1)), dt)[0]  # the continuous loop over one period
    z, xc, zs, cs = np.concatenate([x0, x0[:2]]), x0.copy(), [], []
    for _ in range(n):
        zs.append(z[:2].copy())
        cs.append(xc[:2].copy())
        z, xc = Phi @ z, Ec @ xc
    zs, cs = np.array(zs), np.array(cs)
    return float(np.max(np.abs(zs - cs).max(axis=0) / np.abs(cs).max(axis=0)))


@register("sampling-continuous", group=G_EXP, kind=EQUATION, source="section 6, section 8 (b)",
          statement="With a short enough sampling period the continuous-time design applies to the discrete controller "
                    "(velocities by backward differences).",
          printed=f"continuous design valid at {_ms('experiment')} ms",
          tolerance="linear sampled loop vs the continuous loop A + BK from a 0.1 rad tilt over 3 s: the largest "
                    "difference of x and θ (relative to their peaks) must not exceed what the printed rounding of the "
                    "gains and of Table 1 changes in the continuous response",
          counterfactual=_period("experiment", 0.03))
def _sampling_continuous(ctx) -> Result:
    dt = dt_used(ctx)
    out = {variant: _sampled_departure(ctx, variant) for variant in ("printed", "replaced")}
    spread = _rounding_spread(ctx, "replaced")
    return Result(decide(out["printed"] <= spread, out["replaced"] <= spread),
                  f"sampled vs continuous {fmt(100 * out['replaced'], 2)} % of peak; rounding spread "
                  f"{fmt(100 * spread, 2)} %", (
        f"Linear loop at {fmt(1e3 * dt)} ms (simulation.discrete_closed_loop, backward differences) against the "
        f"continuous A + BK, case 2, gains re-placed on Table 1, from a 0.1 rad tilt, 3 s: largest difference "
        f"{fmt(100 * out['replaced'], 2)} % of the peak.",
        f"What the printed rounding of the gains (±0.005) and of Table 1 changes in the continuous response: "
        f"{fmt(100 * spread, 2)} % of the peak.",
        "With the printed gains on Table 1 the continuous loop is unstable: no design to approximate.",
    ), correction="checked with the gains placed on Table 1 (corrected Δ)",
        finding=(f"at {fmt(1e3 * dt)} ms the sampled loop departs from the continuous design by {fmt(100 * out['replaced'], 2)} % "
                 f"of the peak, more than the {fmt(100 * spread, 2)} % the printed precision accounts for"),
        values={"error": out["replaced"], "spread": spread}, figure="sampling")


@register("observer", group=G_EXP, kind=RIG, source="section 7",
          statement="Estimating x3, x4 with an observer instead of backward differences made no large difference "
                    "(大きな違いはなかった).",
          printed="observer ≈ differences",
          tolerance="consistency: θ and x histories (case 2, the paper's sampling period, 3 s, the design plant) differ "
                    "by no more than the sampled loop departs from the continuous design at that period, the departure "
                    "the paper itself calls no difference ('the continuous design applies', section 6)",
          counterfactual=Counterfactual("an observer slower than the loop it serves: poles at 0.3 × the closed loop's "
                                        "(instead of 3 ×)", inputs=lambda ctx: {"observer_scale": 0.3}))
def _observer(ctx) -> Result:
    scale = float(ctx.input("observer_scale", 3.0))
    _, A, B, K = experiment_loop(ctx, 2, "design")
    poles = _default_observer_poles(A, B, K) * (scale / 3.0)  # 3 × the closed-loop poles unless changed
    runs = [simulate_case(ctx, 2, "design", 3.0, _X0, velocity="difference"),
            simulate_case(ctx, 2, "design", 3.0, _X0, velocity="observer", observer_poles=poles)]
    threshold = _sampled_departure(ctx, "design")
    fell = [name for name, r in zip(("differences", "observer"), runs) if r.stopped]
    if fell:
        err = math.inf
    else:
        d, o = runs
        err = float(max(np.abs(d.theta - o.theta).max() / np.abs(d.theta).max(), np.abs(d.x - o.x).max() / np.abs(d.x).max()))
    spread = _rounding_spread(ctx, "design")
    return Result(decide(True, consistent=err <= threshold, decidable=False),
                  (f"difference {fmt(100 * err, 2)} % of peak; threshold {fmt(100 * threshold, 2)} %" if not fell else
                   f"the run with {', '.join(fell)} falls"), (
        _design_note(ctx),
        f"Case 2 from a 0.1 rad tilt at {fmt(1e3 * dt_used(ctx))} ms, backward differences vs the discrete current "
        f"observer (simulation, observer poles {fmt(scale)} × the closed-loop poles): largest difference "
        + (f"{fmt(100 * err, 2)} % of the peak." if not fell else f"none measurable: the run with {', '.join(fell)} falls."),
        f"Threshold, derived from the paper's words: 'no large difference' is read as no more than the departure the "
        f"paper accepts as no difference at all, the sampled loop against the continuous design at the same period "
        f"({fmt(100 * threshold, 2)} % of the peak on the design plant, section 6).",
        f"For comparison, what the printed rounding of the gains and of the plant changes: {fmt(100 * spread, 2)} %.",
    ), finding=(f"on the model the two velocity estimates differ by {fmt(100 * err, 2)} % of the peak, more than the "
                f"{fmt(100 * threshold, 2)} % the sampled loop departs from the continuous design"),
        rig="run case 2 once with differences and once with the observer from the same tilt and overlay x, θ",
        values={"difference": err, "threshold": threshold, "spread": spread, "observer_scale": scale})


# ----------------------------------------------------------------------------- section 8 (a)


def _design_params(p):
    return design_plant(p).params


def _pole_sensitivity(ctx, name: str, h: float = 0.01) -> float:
    """Largest closed-loop pole shift (relative to |λ|max, per unit relative error) when case 2 is designed with
    ``name`` × (1 + h) and run on Table 1's plant."""
    p = ctx.table1
    poles = ctx.case(2).poles
    K = place_gains(*linear_model(p.replace(**{name: getattr(p, name) * (1 + h)})), poles)
    eig = closed_loop_poles(*ctx.model(), K)
    cost = np.abs(eig[:, None] - poles[None, :])
    r, q = linear_sum_assignment(cost)
    return float(cost[r, q].max() / np.abs(poles).max() / h)


@register("sec8-J-sensitivity", group=G_EXP, kind=EQUATION, source="section 8 (a)",
          statement="In designing the controller, estimating the pendulum's moment of inertia J is especially important.",
          printed="J especially important",
          tolerance="of the estimated values (J, ε, M, μ, G), an error in J must move the closed-loop poles most: case 2 "
                    "designed with one value 1 % off and run on Table 1's plant, largest pole shift per unit relative "
                    "error (the ranking is decided by factors of 2 or more, far above the step's truncation)",
          counterfactual=Counterfactual("Table 1's J × 10", table1=lambda p: p.replace(J=10 * p.J)))
def _j_sensitivity(ctx) -> Result:
    sens = {n: _pole_sensitivity(ctx, n) for n in ("J", "eps", "M", "mu", "G")}
    measured = {n: _pole_sensitivity(ctx, n) for n in ("m", "L")}
    largest = max(sens, key=sens.get)
    d = ctx.design()
    on_design = {n: _pole_sensitivity(type(ctx)(d.params), n) for n in ("J", "eps", "M", "mu", "G")}
    return Result(decide(largest == "J"), f"largest pole sensitivity: {largest}", (
        "Largest closed-loop pole shift per unit relative error of the design value (case 2, Table 1's plant): "
        + ", ".join(f"{n} {fmt(v, 3)}" for n, v in sens.items()) + "; measured m, L: "
        + ", ".join(f"{n} {fmt(v, 3)}" for n, v in measured.items()) + ".",
        "On the reconstructed design plant: " + ", ".join(f"{n} {fmt(v, 3)}" for n, v in on_design.items()) + ".",
    ), finding=(f"an error in {largest} moves the closed loop most ({fmt(sens[largest], 3)} vs J {fmt(sens['J'], 3)}): "
                "with Table 1's numbers J is the least critical of the estimated values"),
        values={"sensitivity": sens, "largest": largest})


# ----------------------------------------------------------------------------- Table 3


def _swap_13(ctx) -> dict:
    """The model's gains of cases 1 and 3 swapped (the placed ones; the printed gains stay for the rig)."""
    return {"gains": {1: ctx.placed(3, "table1"), 3: ctx.placed(1, "table1")}}


def _table3_check(case: int):
    def check(ctx) -> Result:
        on_t1, model, virtual = table3(ctx)
        rows_m = [cl for cl in table3_claims(model) if cl["case"] == case]
        rows_r = [cl for cl in table3_claims(virtual) if cl["case"] == case]
        consistent = all(cl["holds"] for cl in rows_m)
        n_m, n_r = sum(cl["holds"] for cl in rows_m), sum(cl["holds"] for cl in rows_r)

        def lines(rows):
            return [f"- [{'holds' if cl['holds'] else 'FAILS'}] {cl['check']}: {cl['values']}" for cl in rows]

        fell = on_t1.falls()
        failing = [cl["check"] for cl in rows_m if not cl["holds"]]
        return Result(decide(True, consistent=consistent, decidable=False),
                      f"{n_m}/{len(rows_m)} checks hold on the model; {n_r}/{len(rows_r)} on the virtual rig (synthetic)",
                      ("Printed gains on Table 1's plant (experiments.table3_experiment): " + (fell or "all three cases stand") + ".",
                       *([f"Model: {model.falls()}, in the nonlinear simulation from a {fmt(model.settings['x0'][1])} rad "
                          "tilt, although the gains place Table 2's poles on this plant."] if model.fell_at else []),
                       f"Model: Table 1 with the gains re-placed for Table 2's poles, backward differences at "
                       f"{fmt(1e3 * model.settings['dt'])} ms, no friction, noise or converters (notebook 12):", *lines(rows_m),
                       "Virtual rig (synthetic, not a measurement) with Table 2's printed gains:", *lines(rows_r),
                       "Each sentence split into checks by experiments.table3_claims: orderings across the three cases; "
                       "Table 3 prints no numbers."),
                      finding="on the model " + (f"{model.falls()}, so " if model.fell_at else "")
                              + "these checks fail: " + "; ".join(failing),
                      rig="run the three cases on the rig from the same tilt, tap the pendulum, and measure settling, "
                          "voltage and recovery",
                      values={"model": {cl["check"]: cl["holds"] for cl in rows_m},
                              "virtual_rig": {cl["check"]: cl["holds"] for cl in rows_r}}, figure="table3")

    return check


_TABLE3 = {
    "table3-case1": (1, "Case 1: small control effort and a slow response, but stable against disturbances."),
    "table3-case2": (2, "Case 2: good response with little wasted motion; stable against moderate disturbances."),
    "table3-case3": (3, "Case 3: very fast response and quick recovery from disturbances, but much wasted motion."),
}
for _id, (_case, _text) in _TABLE3.items():  # the ids are the literal keys of _TABLE3
    register(_id, group=G_EXP, kind=RIG, source="Table 3", statement=_text, printed=paper.table3()[_case - 1]["result_en"],
             tolerance="consistency: every check of the sentence (experiments.table3_claims: orderings of measured "
                       "quantities across the three cases) holds on the simulated model",
             counterfactual=Counterfactual("the gains of cases 1 and 3 swapped", inputs=_swap_13))(_table3_check(_case))


# ----------------------------------------------------------------------------- the dead zone


def _narrow_dead_zone(ctx) -> dict:
    return {"dead_zone": 0.01 * apparent_dead_zone()}


def _dead_zone_falls(ctx, dz, rig: str):
    """The result of a dead-zone claim whose model runs fall (a result: the model contradicts a standing,
    wobbling pendulum), or None when every run stands."""
    if not dz.fell_at:
        return None
    return Result(decide(True, consistent=False, decidable=False), f"model: {dz.falls()}", (
        f"Model: Table 1, case-2 gains re-placed on Table 1 {vec(dz.gains)}, dead zone d = {fmt(dz.dead_zone, 4)} V, "
        f"{fmt(1e3 * dz.settings['dt'])} ms, backward differences, from a {fmt(dz.settings['x0'][1])} rad tilt "
        f"(experiments.dead_zone_experiment): {dz.falls()}.",
        (f"The continuous loop's gain margins (compensation.gain_margins): {fmt(dz.margins[0], 3)} to "
         f"{fmt(dz.margins[1], 3)}." if dz.margins else "The continuous loop with these gains is unstable at the gains "
         "as they are (compensation.gain_margins finds no stable scaling around 1)."),
    ), finding=f"on the model of this Table 1 the pendulum does not stand: {dz.falls()}", rig=rig,
        values={"fell_at": dict(dz.fell_at)}, figure="deadzone")


def _period_words(period) -> str:
    """"period 0.523 s", or "no period (not periodic)" for a wobble that has none (a period of nan)."""
    return f"period {fmt(period, 3)} s" if math.isfinite(period) else "no period (not periodic)"


@register("deadzone-wobble", group=G_EXP, kind=RIG, source="section 7, section 8 (c)",
          statement="Near the equilibrium, mechanical friction acts as a dead zone: the linear law cannot overcome it "
                    "and the pendulum stands wobbling.", printed="wobble near equilibrium",
          tolerance="consistency on the model (experiments.dead_zone_experiment): a periodic θ oscillation over t ≥ 8 s "
                    "at least one step of the 12-bit A/D on θ (what the rig could see)",
          counterfactual=Counterfactual("a dead zone 100 × narrower", inputs=_narrow_dead_zone))
def _deadzone_wobble(ctx) -> Result:
    dz = dead_zone(ctx)
    fell = _dead_zone_falls(ctx, dz, "record θ for 10 s after a case-2 run settles and read the wobble's amplitude and period")
    if fell is not None:
        return fell
    w = dz.wobble
    a0, a1, a2 = w["no dead zone"].theta_amp, w["linear (no fix)"].theta_amp, w["dead zone 2d"].theta_amp
    period = w["linear (no fix)"].period
    lsb = angle_lsb(ctx)
    consistent = bool(math.isfinite(period) and a1 >= lsb)
    pred = dz.prediction[1.0]
    st = dz.settings
    return Result(decide(True, consistent=consistent, decidable=False),
                  f"wobble θ ±{fmt(1e3 * a1, 3)} mrad (A/D step {fmt(1e3 * lsb, 3)} mrad), {_period_words(period)}", (
        f"Dead zone d = {fmt(dz.dead_zone, 4)} V (experiments.apparent_dead_zone unless changed: an ASSUMED width, the "
        "paper gives none).",
        f"Model: Table 1, case-2 gains re-placed on Table 1 {vec(dz.gains)}, {fmt(1e3 * st['dt'])} ms, backward "
        f"differences, from a {fmt(st['x0'][1])} rad tilt; θ oscillation over t ≥ {fmt(st['t_from'])} s: "
        f"{fmt(a0, 2)} rad without dead zone, ±{fmt(1e3 * a1, 3)} mrad with d ({_period_words(period)}), "
        f"±{fmt(1e3 * a2, 3)} mrad with 2d (ratio {fmt(a2 / a1, 3) if a1 else 'undefined, no wobble with d'}: proportional to the width).",
        f"One step of the 12-bit A/D on θ (the virtual rig's potentiometer scale): {fmt(1e3 * lsb, 3)} mrad.",
        f"Describing function (compensation.predict_limit_cycle): {_period_words(pred.period)}, θ ±"
        f"{fmt(1e3 * pred.amplitude[1], 3)} mrad.",
    ), finding=f"on the model the dead zone's wobble (±{fmt(1e3 * a1, 3)} mrad) is below one A/D step or not periodic",
        rig="record θ for 10 s after a case-2 run settles and read the wobble's amplitude and period",
        values={"amp_none": a0, "amp_dz": a1, "amp_2dz": a2, "period": period, "pred_period": pred.period,
                "dead_zone": dz.dead_zone, "lsb": lsb}, figure="deadzone")


@register("deadzone-compensation", group=G_EXP, kind=RIG, source="section 7, section 8 (c)",
          statement="Raising the gain near the equilibrium in software compensates the dead zone.",
          printed="higher gain near equilibrium",
          tolerance="consistency on the model of deadzone-wobble: the gain schedule (boost 3 within θ_w = 0.02 rad, "
                    "an ASSUMED shape) brings the wobble's amplitude from at least one step of the 12-bit A/D on θ to "
                    "below one step (visible, then not), with the boost inside the sampled loop's gain margin",
          counterfactual=Counterfactual("a dead zone 100 × narrower (nothing left to compensate)",
                                        inputs=_narrow_dead_zone))
def _deadzone_comp(ctx) -> Result:
    dz, rc = dead_zone(ctx), rig_compensation(ctx)
    fell = _dead_zone_falls(ctx, dz, "run case 2 with and without the boost near equilibrium and compare θ's RMS over 5 s")
    if fell is not None:
        return fell
    w = dz.wobble
    lin, gs3, gs2 = w["linear (no fix)"].theta_rms, w["gain schedule b = 3"].theta_rms, w["gain schedule b = 2"].theta_rms
    g_lo, g_hi = dz.sampled_margins
    lsb = angle_lsb(ctx)
    amp_lin, amp3 = w["linear (no fix)"].theta_amp, w["gain schedule b = 3"].theta_amp
    ok = bool(amp_lin >= lsb > amp3 and 3.0 < g_hi)
    on = {n: rc.wobble["noise on", n].theta_rms for n in ("linear (no fix)", "gain schedule b = 3")}
    off = {n: rc.wobble["noise off", n].theta_rms for n in on}
    return Result(decide(True, consistent=ok, decidable=False),
                  f"model: θ RMS {fmt(1e3 * lin, 3)} → {fmt(1e3 * gs3, 3)} mrad; virtual rig with noise "
                  + " → ".join(fmt(1e3 * v, 3) for v in on.values()) + " mrad", (
        f"Model of deadzone-wobble (d = {fmt(dz.dead_zone, 4)} V), θ RMS over t ≥ {fmt(dz.settings['t_from'])} s: linear "
        f"{fmt(1e3 * lin, 3)} mrad; gain schedule boost 2 {fmt(1e3 * gs2, 3)}, boost 3 {fmt(1e3 * gs3, 3)} mrad. Wobble "
        f"amplitude linear ±{fmt(1e3 * amp_lin, 3)} mrad, boost 3 ±{fmt(1e3 * amp3, 3)} mrad; one A/D step "
        f"{fmt(1e3 * lsb, 3)} mrad.",
        f"The sampled loop stays stable for gain scalings {fmt(g_lo, 3)} to {fmt(g_hi, 3)} "
        "(compensation.sampled_gain_margins).",
        f"Dead-zone inverse (compensation.DeadZoneInverse) on the model: θ RMS "
        f"{fmt(1e3 * w['dead-zone inverse (d known)'].theta_rms, 2)} mrad with d known.",
        "Virtual rig (SYNTHETIC), printed gains, θ RMS [mrad] linear / boost 3: sensor noise off "
        + " / ".join(fmt(1e3 * v, 3) for v in off.values()) + "; noise on " + " / ".join(fmt(1e3 * v, 3) for v in on.values())
        + ". With the (assumed) sensor noise the boost amplifies the differenced noise and the wobble grows: "
          "whether the fix pays off depends on the angle sensor's noise, which only a rig can tell.",
    ), finding="on the model the gain schedule does not take the wobble below one A/D step (or the boost leaves the margin)",
        rig="run case 2 with and without the boost near equilibrium and compare θ's RMS over 5 s",
        values={"rms_linear": lin, "rms_schedule3": gs3, "g_high": g_hi, "rig_noise_on": on, "rig_noise_off": off},
        figure="deadzone")


# ----------------------------------------------------------------------------- Figure 6

_FIG6_RIG = ("record x and θ of a case-2 run at the paper's sampling period from a known tilt and overlay the simulation "
             "with the identified dead zone; compare the error of the first second with that of the rest")


def _fig6_comparison(ctx):
    """metrics.compare_runs of the corrected simulation against the virtual rig (or against itself)."""
    f = fig6(ctx)
    sim = f.runs[FIG6_RUNS["sim_corrected"]]
    ref = sim if ctx.input("fig6_reference", "virtual rig") == "simulation" else f.runs[FIG6_RUNS["rig_printed"]]
    return compare_runs(sim, ref, f.comparison.t_split)


_SELF = Counterfactual("the 'measured' curve replaced by the simulation itself",
                       inputs=lambda ctx: {"fig6_reference": "simulation"})


def _fig6_lines(ctx) -> list:
    f = fig6(ctx)
    fell = f.fell_at
    return [
        "The measured curves of Fig. 6 are a plot without numbers; the course has no recording of them.",
        f"As printed (experiments.figure6_experiment): Table 1 with the printed case-2 gains and the dead zone "
        f"{fmt(f.settings['dead_zone_sim'], 4)} V " + (f"loses control at {fmt(fell[FIG6_RUNS['sim_printed']], 3)} s"
                                                     if FIG6_RUNS["sim_printed"] in fell else "stands") + ".",
        f"Model side: Table 1 with ε fitted to Table 2 ({fmt(f.eps_fit, 3)} kg m²/s), printed gains, the same dead zone; "
        "the 'experiment' is the virtual rig (SYNTHETIC: stick-slip friction, sensor noise, 12-bit converters).",
        "experiments.figure6_experiment takes Table 1 as printed: a changed Table 1 does not reach this claim.",
    ]


@register("fig6-agree-start", group=G_EXP, kind=RIG, source="section 7, Fig. 6",
          statement="At the start of control the measured position and angle are close to the simulation with the "
                    "dead zone.", printed="close at the start",
          tolerance="consistency on the model side: over the first second the corrected simulation and the virtual rig "
                    "(synthetic) differ by less than their difference over the rest of the run, in x and in θ",
          counterfactual=_SELF)
def _fig6_start(ctx) -> Result:
    c = _fig6_comparison(ctx)
    consistent = c.rel_early["x"] < c.rel_late["x"] and c.rel_early["theta"] < c.rel_late["theta"]
    return Result(decide(True, consistent=consistent, decidable=False),
                  f"virtual rig (synthetic), t < {fmt(c.t_split)} s: x {fmt(100 * c.rel_early['x'], 2)} %, θ "
                  f"{fmt(100 * c.rel_early['theta'], 2)} % of the signal RMS", (
        *_fig6_lines(ctx),
        f"metrics.compare_runs, relative RMS difference before / after {fmt(c.t_split)} s: x "
        f"{fmt(c.rel_early['x'], 3)} / {fmt(c.rel_late['x'], 3)}, θ {fmt(c.rel_early['theta'], 3)} / {fmt(c.rel_late['theta'], 3)}.",
    ), finding="the corrected simulation and the synthetic stand-in differ at the start as much as later",
        rig=_FIG6_RIG, values={"rel_early": dict(c.rel_early), "rel_late": dict(c.rel_late)}, figure="fig6")


@register("fig6-diverge-equilibrium", group=G_EXP, kind=RIG, source="section 7, Fig. 6",
          statement="Near the equilibrium measurement and simulation drift apart because of mechanical friction and "
                    "its hysteresis.", printed="diverge near equilibrium",
          tolerance="consistency on the model side: after the first second the relative difference between the "
                    "corrected simulation and the virtual rig (synthetic) exceeds twice that of the first second, in x "
                    "and in θ (RunComparison.agree_then_part)",
          counterfactual=_SELF)
def _fig6_tail(ctx) -> Result:
    c = _fig6_comparison(ctx)
    consistent = c.agree_then_part("x") and c.agree_then_part("theta")
    return Result(decide(True, consistent=consistent, decidable=False),
                  f"virtual rig (synthetic): x {fmt(100 * c.rel_early['x'], 2)} % → {fmt(100 * c.rel_late['x'], 3)} %, "
                  f"θ {fmt(100 * c.rel_early['theta'], 2)} % → {fmt(100 * c.rel_late['theta'], 3)} % of the signal RMS", (
        *_fig6_lines(ctx)[1:],
        f"metrics.compare_runs, relative RMS difference before / after {fmt(c.t_split)} s: x "
        f"{fmt(c.rel_early['x'], 3)} → {fmt(c.rel_late['x'], 3)}, θ {fmt(c.rel_early['theta'], 3)} → "
        f"{fmt(c.rel_late['theta'], 3)}.",
    ), finding="the synthetic stand-in does not drift away from the corrected simulation near the equilibrium",
        rig=_FIG6_RIG, values={"rel_early": dict(c.rel_early), "rel_late": dict(c.rel_late)}, figure="fig6")
