"""Tests of invpend.plant.derivation: the symbolic eqs. (1)-(26) against independent routes.

The reference for the numeric A, B is ``invpend.linear_model`` (typed from (23)-(24) with
the corrected Δ, not from the symbolic code) and, for the misprint, a numeric evaluation of
the printed Δ; nothing here compares the code with numbers it produced itself.
"""

import math
import warnings

import numpy as np
import pytest
import sympy as sp

from invpend import PendulumParams, linear_model, nonlinear_dynamics
from invpend.plant import derivation as d, paper


def random_params(rng):
    return PendulumParams(
        m=rng.uniform(0.01, 2), L=rng.uniform(0.05, 1), J=rng.uniform(1e-5, 0.1),
        eps=rng.uniform(0, 0.1), M=rng.uniform(0.1, 30), mu=rng.uniform(0, 100),
        G=rng.uniform(0.1, 50), g=rng.uniform(1.0, 25.0),
    )


def param_sets():
    rng = np.random.default_rng(19901215)
    return [paper.table1()] + [random_params(rng) for _ in range(100)]


def assert_rel(actual, expected, rtol=1e-12):
    scale = np.max(np.abs(expected))
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * scale)


@pytest.mark.parametrize("which", ["derived", "jacobian"])
def test_symbolic_state_matrices_match_linear_model(which):
    numeric = d.state_matrices_function(which)
    for p in param_sets():
        A, B = numeric(p)
        A_ref, B_ref = linear_model(p)
        assert A.shape == (4, 4) and B.shape == (4, 1)
        assert_rel(A, A_ref)
        assert_rel(B, B_ref)


def test_newton_euler_and_lagrange_agree_symbolically():
    for drive in (True, False):
        ne = d.newton_euler_eom(drive)
        lg = d.lagrange_eom(drive)
        for a, b in zip(ne, lg):
            assert sp.simplify(a - b) == 0
    # and the elimination really removed the reaction forces
    s = d.symbols()
    assert not any(r.has(s.H) or r.has(s.V) for r in d.newton_euler_eom())


def test_lagrange_differs_when_physics_is_changed():
    """The comparison can fail: drop the pendulum's own inertia J from the Lagrangian route."""
    s = d.symbols()
    ne = d.newton_euler_eom()[1]
    lg = d.lagrange_eom()[1].subs(s.J, 0)
    assert sp.simplify(ne - lg) != 0


def test_nonlinear_symbolic_model_matches_nonlinear_dynamics():
    s = d.symbols()
    f = sp.lambdify([*s.state_symbols, s.v, s.m, s.L, s.J, s.eps, s.M, s.mu, s.G, s.g],
                    list(d.nonlinear_state_derivative()), "numpy")
    rng = np.random.default_rng(3)
    for p in param_sets()[:20]:
        state = rng.uniform(-1, 1, 4) * [0.3, 3.0, 1.0, 3.0]
        v = rng.uniform(-5, 5)
        got = np.array(f(*state, v, p.m, p.L, p.J, p.eps, p.M, p.mu, p.G, p.g), dtype=float)
        assert_rel(got, nonlinear_dynamics(state, v, p), 1e-10)


def test_jacobian_equals_symbolic_state_matrices():
    A, B = d.state_matrices()
    Aj, Bj = d.jacobian_state_matrices()
    assert (A - Aj).applyfunc(sp.simplify) == sp.zeros(4, 4)
    assert (B - Bj).applyfunc(sp.simplify) == sp.zeros(4, 1)


def test_derived_delta_is_the_determinant_of_the_mass_matrix():
    s = d.symbols()
    mass = sp.Matrix([[s.m + s.M, s.m * s.L], [s.m * s.L, s.J + s.m * s.L**2]])
    assert sp.expand(d.delta() - mass.det()) == 0
    p = paper.table1()
    value = float(d.delta().subs({s.m: p.m, s.M: p.M, s.J: p.J, s.L: p.L}))
    assert value == pytest.approx(p.delta, rel=1e-14)


def test_printed_delta_misprint_is_detected():
    """The printed Δ = (m+M)J + mL² gives other A, B than the correct one, for Table 1."""
    s = d.symbols()
    p = paper.table1()
    subs = {s.m: p.m, s.M: p.M, s.J: p.J, s.L: p.L}
    printed = float(d.printed_delta().subs(subs))
    assert printed == pytest.approx((p.m + p.M) * p.J + p.m * p.L**2, rel=1e-14)
    assert abs(printed - p.delta) / p.delta > 0.1
    rows = {r.number: r for r in d.compare_printed()}
    assert not rows[23].holds and not rows[24].holds
    A_pr, B_pr = d.state_matrices_function("printed")(p)
    A_ok, _ = linear_model(p)
    assert not np.allclose(A_pr, A_ok, rtol=1e-3)
    # the printed numerators are right: rescaling by the ratio of the two Δ repairs A
    assert_rel(A_pr[2:] * printed / p.delta, A_ok[2:])
    # term by term: every lower entry differs, only through Δ
    for row in d.compare_state_matrices():
        assert row["numerator_difference"] == 0
        assert not row["holds"]


def test_printed_equations_that_hold_and_those_that_do_not():
    rows = {r.number: r for r in d.compare_printed()}
    assert sorted(rows) == list(range(1, 27))
    failing = sorted(k for k, r in rows.items() if not r.holds)
    assert failing == [18, 23, 24]
    s = d.symbols()
    # (18) holds once the OCR'd u is read as μ
    assert sp.simplify(rows[18].difference.subs(s.u, s.mu)) == 0


def test_equation_9_against_a_hand_derivation():
    """F from (5)-(8) by hand: T = n Kt i, i = (v - Ks n ω)/Ra, r F = T - I ω' - f ω."""
    s = d.symbols()
    w, wd = s.omega, sp.Derivative(s.omega, s.t)
    i = (s.v - s.Ks * s.n * w) / s.Ra
    F = (s.n * s.Kt * i - s.I * wd - s.f * w) / s.r
    assert sp.simplify(d.drive_system()[9].rhs - F) == 0


def test_motor_groups_and_transfer_function():
    s = d.symbols()
    g = d.motor_groups()
    assert sp.simplify(g["M"] - (s.M1 + s.I / s.r**2)) == 0
    assert sp.simplify(g["G"] - s.n * s.Kt / (s.r * s.Ra)) == 0
    assert sp.simplify(g["mu"] - (s.mu1 + s.f / s.r**2 + s.n**2 * s.Ks * s.Kt / (s.r**2 * s.Ra))) == 0
    # (13): a constant voltage drives the cart at the terminal speed G v/mu of (12)
    tf = d.transfer_function()
    # unit voltage step v(s) = 1/s: velocity s x(s) = tf, final value lim_{s->0} s * tf
    speed = sp.limit(s.s * tf, s.s, 0)
    assert sp.simplify(speed - s.G / s.mu) == 0


def test_belt_force_is_not_gv_for_the_physical_cart():
    s = d.symbols()
    diff = sp.expand(d.belt_force() - s.G * s.v)
    assert diff != 0
    assert sp.simplify(diff.subs({s.I: 0, s.f: 0, s.Ks: 0})) == 0


def test_equations_keys_and_types():
    eqs = d.equations()
    assert sorted(eqs) == list(range(1, 27))
    assert all(isinstance(e, sp.Equality) for e in eqs.values())
    assert all(isinstance(e, sp.Equality) for e in d.printed_equations().values())


def test_structural_ratios_are_consistent_for_any_model_from_23_24():
    for p in param_sets()[:10]:
        if p.eps == 0:
            continue
        A, B = linear_model(p)
        for r in d.structural_ratios(A, B):
            assert r.first_value == pytest.approx(r.second_value, rel=1e-10)
    p = paper.table1()
    A, B = linear_model(p)
    r = d.structural_ratios(A, B)
    assert r[0].first_value == pytest.approx((p.m + p.M) / (p.m * p.L), rel=1e-12)
    assert r[1].first_value == pytest.approx((p.J + p.m * p.L**2) / (p.m * p.L), rel=1e-12)


def test_a_structural_ratio_with_a_zero_denominator_is_nan_without_a_warning():
    """μ = 0 makes A33 = A43 = 0: the ratio -A33/A43 is not computable (NaN, no division warning), its
    twin -B3/B4 still is; with μ > 0 both are numbers."""
    p = paper.table1()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = d.structural_ratios(*linear_model(p.replace(mu=0.0)))
    assert math.isnan(r[1].first_value) and r[1].second_value == pytest.approx((p.J + p.m * p.L**2) / (p.m * p.L), rel=1e-12)
    assert not any(math.isnan(v) for x in d.structural_ratios(*linear_model(p)) for v in (x.first_value, x.second_value))


def test_structural_ratios_derive_the_symbolic_groups_once():
    d._ratio_groups.cache_clear()
    on_table1 = d.structural_ratios(*linear_model(paper.table1()))
    on_print = d.structural_ratios(*paper.printed_matrices())
    assert d._ratio_groups.cache_info().misses == 1  # the numbers change, the groups of (23)-(24) do not
    assert [r.expression for r in on_print] == [r.expression for r in on_table1]
    m, M, L = sp.symbols("m M L", positive=True)
    assert sp.simplify(on_table1[0].expression - (m + M) / (m * L)) == 0


def test_bad_input():
    with pytest.raises(ValueError, match="which"):
        d.state_matrices_function("typo")
    with pytest.raises(ValueError, match="A must"):
        d.structural_ratios(np.zeros((3, 3)), np.zeros(4))
    with pytest.raises(ValueError, match="B must"):
        d.structural_ratios(np.zeros((4, 4)), np.zeros(3))


def test_implied_parameters_recover_the_parameters_of_a_model_from_23_24():
    for p in param_sets()[:10]:
        if p.eps == 0 or p.mu == 0:
            continue
        A, B = linear_model(p)
        got = d.implied_parameters(A, B, p.m, p.L, p.g)
        for name in ("M", "J", "mu", "eps"):
            assert got[name] == pytest.approx(getattr(p, name), rel=1e-8)
        assert got["G_from_B3"] == pytest.approx(p.G, rel=1e-10)
        assert got["G_from_B4"] == pytest.approx(p.G, rel=1e-10)
        assert got["delta"] == pytest.approx(p.delta, rel=1e-10)
    with pytest.raises(ValueError, match="m must"):
        d.implied_parameters(np.eye(4), np.ones(4), 0.0, 1.0)


def test_solve_linear_and_show_reject_bad_input():
    s = d.symbols()
    assert d.solve_linear(sp.Eq(2 * s.F + s.H, s.V), s.F) == (s.V - s.H) / 2
    with pytest.raises(ValueError, match="linear in F"):
        d.solve_linear(sp.Eq(s.F**2, s.H), s.F)
    with pytest.raises(ValueError, match="linear in F"):
        d.solve_linear(sp.Eq(s.H, s.V), s.F)
    with pytest.raises(ValueError, match="number"):
        d.show(27)
    assert "(23)" in d.show(23).data and "as printed" in d.show(18, printed=True).data
