"""Tests of the sampled-data loop (invpend.simulation) against independent computations."""

import math
import warnings

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import cont2discrete

import invpend
from invpend.control.design import place_gains
from invpend.plant.hardware import Converter
from invpend.simulation import (
    discrete_closed_loop,
    simulate,
    simulate_batch,
    simulated_boundary,
    stability_boundary,
)

DT = invpend.plant.paper.sampling_period()  # the paper's sampling period (section 7)


@pytest.fixture(scope="module")
def plant():
    p = invpend.plant.paper.table1()
    A, B = invpend.linear_model(p)
    return p, A, B


@pytest.fixture(scope="module")
def K2(plant):
    """Gains placed on the Table 1 model for Table 2's case-2 poles (Table 2's own gains do not
    stabilise the Table 1 model)."""
    _, A, B = plant
    return place_gains(A, B, invpend.plant.paper.table2()[1].poles)


def _zoh_closed_loop(A, B, K, dt):
    Ad, Bd, *_ = cont2discrete((A, B, np.eye(4), np.zeros((4, 1))), dt, method="zoh")
    return Ad + Bd @ K[None, :]


def test_matches_linear_zoh_discretisation(plant, K2):
    # With a tilt of 1e-6 rad the nonlinear terms are O(θ³) ~ 1e-18 relative to the linear
    # ones (1e-12 of the state), far below the 1e-6 asked for, so the nonlinear loop must follow
    # the exact ZOH discretisation x(k+1) = (Ad + Bd K) x(k). "1e-6" here: the largest error of
    # each state over 10 s, relative to that state's largest value over the run.
    p, A, B = plant
    x0 = np.array([0.0, 1e-6, 0.0, 0.0])
    r = simulate(p, K2, DT, 10.0, x0)
    Phi = _zoh_closed_loop(A, B, K2, DT)
    ref = np.empty_like(r.states)
    ref[0] = x0
    for k in range(1, len(ref)):
        ref[k] = Phi @ ref[k - 1]
    assert r.t[-1] == pytest.approx(10.0, abs=DT)
    err = np.max(np.abs(r.states - ref), axis=0) / np.max(np.abs(ref), axis=0)
    assert np.all(err < 1e-6), err
    # and the applied voltage is K x held over each interval
    np.testing.assert_allclose(r.v, ref @ K2, rtol=0, atol=1e-6 * np.max(np.abs(ref @ K2)))


def test_small_dt_follows_continuous_closed_loop(plant, K2):
    p, A, B = plant
    x0 = [0.0, 1e-6, 0.0, 0.0]
    dt = 1e-4
    r = simulate(p, K2, dt, 4.0, x0)
    sys = control.ss(A + B @ K2[None, :], B, np.eye(4), 0)
    resp = control.initial_response(sys, T=r.t, X0=x0)
    ref = np.asarray(resp.states).T
    err = np.max(np.abs(r.states - ref), axis=0) / np.max(np.abs(ref), axis=0)
    # a ZOH of period dt lags the continuous law by about dt/2; the fastest closed-loop pole is
    # |-4 ± 5j| = 6.4 rad/s, so the relative deviation is of order 6.4 * dt / 2 = 3e-4
    assert np.all(err < 2e-3), err


def _rk4_as_a_loop(f, y, h, *args, weights=(1.0, 2.0, 2.0, 1.0)):
    """The classical RK4 step written with loops over the components (the reference)."""
    k1 = f(y, *args)
    k2 = f([a + 0.5 * h * b for a, b in zip(y, k1)], *args)
    k3 = f([a + 0.5 * h * b for a, b in zip(y, k2)], *args)
    k4 = f([a + h * b for a, b in zip(y, k3)], *args)
    w1, w2, w3, w4 = weights
    return tuple(a + h / 6.0 * (w1 * b1 + w2 * b2 + w3 * b3 + w4 * b4) for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4))


@pytest.mark.parametrize("n", [1, 2, 4, 5])
def test_rk4_step_is_the_classical_step_for_any_number_of_components(n):
    from invpend.plant.numerics import rk4_step

    def f(y, u):  # a nonlinear chain: each component driven by the next, the last by u
        return [math.sin(y[i + 1]) - 0.3 * y[i] for i in range(n - 1)] + [u - y[-1] ** 3]

    y, h = tuple(0.1 * (i + 1) for i in range(n)), 0.05
    step = rk4_step(f, y, h, 0.7)
    assert isinstance(step, tuple) and len(step) == n
    np.testing.assert_allclose(step, _rk4_as_a_loop(f, y, h, 0.7), rtol=1e-15, atol=1e-17)
    # on arrays (a batch of three runs) the same step, run by run
    batch = tuple(np.array([v, 2 * v, -v]) for v in y)
    fa = lambda y, u: [np.sin(y[i + 1]) - 0.3 * y[i] for i in range(n - 1)] + [u - y[-1] ** 3]  # noqa: E731
    for b, row in enumerate(np.stack(rk4_step(fa, batch, h, 0.7), axis=1)):
        np.testing.assert_allclose(row, _rk4_as_a_loop(f, [a[b] for a in batch], h, 0.7), rtol=1e-14)
    # the step bound once for n components and one input is the same step
    from invpend.plant.numerics import rk4_stepper

    assert rk4_stepper(n, 1)(f, y, h, 0.7) == step
    # a step with other weights (Euler-like, 1 1 1 1) is not it
    assert not np.allclose(step, _rk4_as_a_loop(f, y, h, 0.7, weights=(1.0, 1.0, 1.0, 1.0)), rtol=1e-9, atol=0)


def test_rk4_against_solve_ivp(plant, K2):
    # The docstring's claim: < 1e-8 relative to the peak of each state over 10 s at the default
    # 2 substeps (measured 4.2e-9), and 16 times smaller at 4 substeps (RK4 is fourth order).
    p, A, B = plant
    x0 = np.array([0.0, 0.1, 0.0, 0.0])
    r = simulate(p, K2, DT, 10.0, x0)
    r4 = simulate(p, K2, DT, 10.0, x0, substeps=4)
    s, ref = x0.copy(), [x0]
    for _ in range(len(r.t) - 1):
        v = float(K2 @ s)
        sol = solve_ivp(lambda t, y: invpend.nonlinear_dynamics(y, v, p), (0.0, DT), s,
                        method="DOP853", rtol=1e-10, atol=1e-12)
        s = sol.y[:, -1]
        ref.append(s)
    ref = np.array(ref)
    err = np.max(np.abs(r.states - ref), axis=0) / np.max(np.abs(ref), axis=0)
    err4 = np.max(np.abs(r4.states - ref), axis=0) / np.max(np.abs(ref), axis=0)
    assert np.all(err < 1e-8), err
    assert np.all(err4 < err / 8), (err4, err)


def test_discrete_closed_loop_matches_simulation_with_differences_and_delay(plant, K2):
    # the augmented linear loop and the simulated loop must be the same controller
    p, A, B = plant
    for delay in (0.0, 0.4, 1.0, 1.7):
        Phi, _ = discrete_closed_loop(A, B, K2, DT, velocity="difference", delay=delay)
        x0 = np.array([0.0, 1e-6, 0.0, 0.0])
        z = np.zeros(Phi.shape[0])
        z[:4] = x0
        z[4:6] = x0[:2]  # y(-1) = y(0): the first difference is zero
        r = simulate(p, K2, DT, 2.0, x0, velocity="difference", delay=delay)
        ref = [z[:4]]
        for _ in range(len(r.t) - 1):
            z = Phi @ z
            ref.append(z[:4])
        ref = np.array(ref)
        err = np.max(np.abs(r.states - ref)) / np.max(np.abs(ref))
        assert err < 1e-6, (delay, err)


def test_case2_difference_boundary_simulated_vs_eigenvalues(plant, K2):
    p, A, B = plant
    lin = stability_boundary(A, B, K2, velocity="difference")
    assert 0.01 < lin < 0.5
    sim = simulated_boundary(p, K2, 0.7 * lin, 1.3 * lin, t_end=30.0, x0=(0, 1e-6, 0, 0),
                             velocity="difference", fall_angle=None)
    assert sim == pytest.approx(lin, rel=0.02)


def _boundary_simulating_every_period(params, K, lo, hi, t_end, x0, tol, n_grid=8, **options):
    """The multisection of simulated_boundary, simulating every period of every round as one batch."""
    def measure(r):
        return 2.0 if r.stopped else 0.0

    g_lo, g_hi = (measure(r) for r in simulate_batch(params, K, [lo, hi], t_end, x0, **options))
    simulated = 0
    while (hi - lo) / hi > tol:
        grid = np.linspace(lo, hi, n_grid + 2)[1:-1]
        gs = [g_lo, *(measure(r) for r in simulate_batch(params, K, grid, t_end, x0, **options)), g_hi]
        simulated += len(grid)
        pts = [lo, *grid, hi]
        i = next(i for i in range(len(pts) - 1) if gs[i] < 1.0 <= gs[i + 1])
        lo, hi, g_lo, g_hi = pts[i], pts[i + 1], gs[i], gs[i + 1]
    return 0.5 * (lo + hi), simulated


def test_simulated_boundary_skips_the_periods_above_the_first_unstable_one(plant, K2, monkeypatch):
    import invpend.simulation.sweeps as sweeps

    p = plant[0]
    opts = dict(t_end=3.0, x0=(0, 0.05, 0, 0), tol=0.05, criterion="fell", max_step=0.01,
                velocity="difference", delay=1.0)
    ref, n_all = _boundary_simulating_every_period(p, K2, 0.02, 0.3, opts["t_end"], opts["x0"], opts["tol"],
                                                   max_step=0.01, velocity="difference", delay=1.0)
    periods = []

    def counting(params, K, dt, *args, **kwargs):
        periods.append(dt)
        return simulate(params, K, dt, *args, **kwargs)

    monkeypatch.setattr(sweeps, "simulate", counting)
    got = simulated_boundary(p, K2, 0.02, 0.3, **opts)
    assert repr(got) == repr(ref)
    # fewer runs than simulating every period, and each round stops at its first unstable period
    assert 0 < len(periods) < n_all
    fell = [simulate(p, K2, h, opts["t_end"], opts["x0"], max_step=0.01, velocity="difference",
                     delay=1.0).stopped for h in periods]
    assert fell.count(True) <= math.ceil(math.log(0.28 / 0.3 / opts["tol"], 9)) + 1
    for h, nxt, f in zip(periods, periods[1:], fell):
        assert not f or nxt < h  # after an unstable period the next round starts below it


def test_shared_discretisation_gives_the_numbers_of_a_fresh_one(plant, K2):
    from invpend.simulation import linear

    _, A, B = plant
    kinds = [dict(velocity="difference", delay=0.5), dict(velocity="observer", delay=1.0),
             dict(velocity="difference", delay_time=DT)]
    first = [discrete_closed_loop(A, B, K2, 0.02, **kw)[0] for kw in kinds]
    again = [discrete_closed_loop(A, B, K2, 0.02, **kw)[0] for kw in kinds]  # from the shared matrices
    linear._shared_zoh.cache_clear()
    linear._shared_observer.cache_clear()
    fresh = [discrete_closed_loop(A, B, K2, 0.02, **kw)[0] for kw in kinds]
    for a, b, c in zip(first, again, fresh):
        assert a.tobytes() == b.tobytes() == c.tobytes()
    # the key is the matrices' bits: one bit more in A is another plant
    A1 = A.copy()
    A1[2, 3] = np.nextafter(A1[2, 3], np.inf)
    assert discrete_closed_loop(A1, B, K2, 0.02, velocity="difference", delay=0.5)[0].tobytes() != first[0].tobytes()
    Phi, Gam = linear._shared_zoh(A.tobytes(), B.tobytes(), 0.02)
    with pytest.raises(ValueError):
        Phi[0, 0] = 0.0
    with pytest.raises(ValueError):
        linear._shared_observer(A.tobytes(), B.tobytes(), K2.tobytes(), 0.02, None)[2][0, 0] = 0.0


def test_delay_moves_boundary_down(plant, K2):
    _, A, B = plant
    b0 = stability_boundary(A, B, K2, velocity="difference")
    b1 = stability_boundary(A, B, K2, velocity="difference", delay=1)
    assert b1 < b0
    # a delay of a whole sample is the same with delay_time = dt
    _, r1 = discrete_closed_loop(A, B, K2, 0.02, velocity="difference", delay=1)
    _, r2 = discrete_closed_loop(A, B, K2, 0.02, velocity="difference", delay_time=0.02)
    assert r1 == pytest.approx(r2, rel=1e-12)


def test_exact_velocity_radius_is_exp_of_continuous_poles(plant, K2):
    # ZOH maps nothing to exp(λ dt) for a feedback loop in general; but as dt -> 0 the spectral
    # radius approaches exp(max Re λ dt) with λ the continuous closed-loop poles (-3 for case 2)
    _, A, B = plant
    _, rho = discrete_closed_loop(A, B, K2, 1e-4)
    assert rho == pytest.approx(np.exp(-3.0 * 1e-4), abs=1e-6)


def test_batch_equals_single_runs(plant, K2):
    p, A, B = plant
    p2 = p.replace(M=p.M * 1.1)
    dts = [DT, 0.01, DT]
    rs = simulate_batch([p, p2, p2], K2, dts, 1.0, [0, 0.05, 0, 0], velocity="difference",
                        cart_coulomb=0.5, dac=Converter(-10, 10, 12))
    for r, q, h in zip(rs, [p, p2, p2], dts):
        single = simulate(q, K2, h, 1.0, [0, 0.05, 0, 0], velocity="difference", cart_coulomb=0.5,
                          dac=Converter(-10, 10, 12))
        np.testing.assert_allclose(r.states, single.states, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(r.v, single.v, rtol=1e-12, atol=1e-15)


def test_printed_gains_fall_cleanly(plant):
    p, A, B = plant
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = simulate(p, invpend.plant.paper.table2()[1].gains, DT, 10.0, [0, 0.05, 0, 0])
    assert r.fell and not r.diverged
    assert abs(r.theta[-1]) > 0.5 and np.all(np.abs(r.theta[:-1]) <= 0.5)
    assert r.stop_time == pytest.approx(r.t[-1]) and r.stop_time < 10.0


def test_diverged_flag_without_fall_angle(plant):
    p, _, _ = plant
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # positive position feedback drives the cart away exponentially (rate about +1.6 /s)
        r = simulate(p, [5.0, 0, 0, 0], 0.01, 60.0, [0.01, 0, 0, 0], fall_angle=None, max_state=1e3)
    assert r.diverged and not r.fell and np.all(np.isfinite(r.states))


def test_observer_estimate_converges(plant, K2):
    p, _, _ = plant
    r = simulate(p, K2, DT, 3.0, [0.02, 0.05, 0.1, -0.2], velocity="observer")
    assert not r.stopped
    err0 = np.abs(r.x_hat[0] - r.states[0])
    errN = np.abs(r.x_hat[-1] - r.states[-1])
    assert err0[2] > 0.05 and np.all(errN < 1e-6)


def test_adc_quantises_the_estimate(plant, K2):
    p, _, _ = plant
    qx, qt = Converter(-1, 1, 12), Converter(-5, 5, 12)
    r = simulate(p, K2, DT, 0.5, [0, 0.05, 0, 0], adc=(qx, qt))
    np.testing.assert_allclose(r.x_hat[:, 0], qx(r.states[:, 0]))
    np.testing.assert_allclose(r.x_hat[:, 1], qt(r.states[:, 1]))


def test_saturation_and_dead_zone_on_applied_voltage(plant, K2):
    p, _, _ = plant
    r = simulate(p, K2, DT, 2.0, [0, 0.1, 0, 0], v_max=6.0, dead_zone=0.3)
    assert not r.stopped and np.max(np.abs(r.v_cmd)) > 6.0
    expected = invpend.plant.hardware.dead_zone(np.clip(r.v_cmd, -6, 6), 0.3)
    np.testing.assert_allclose(r.v, expected, atol=1e-12)


def test_limit_switch_cuts_voltage(plant):
    p, _, _ = plant
    # a constant 2 V pushes the cart to +x; the pendulum hangs freely (no control), fall ignored
    r = simulate(p, [0, 0, 0, 0], 0.005, 3.0, [0, 0, 0, 0], controller=lambda e, k: 2.0, rail=0.3,
                 fall_angle=None)
    beyond = np.abs(r.x) >= 0.3
    assert beyond.any()
    assert np.all(r.v[beyond] == 0.0) and np.all(r.v[~beyond] == 2.0)
    # the cut cart coasts (time constant M/μ = 0.3 s at 0.7 m/s) into the end stop at rail + 0.05 m
    assert r.hit_end and np.max(np.abs(r.x)) <= 0.35 + 1e-12


def test_stick_slip_holds_below_static_level(plant):
    p, _, _ = plant
    Fs = 3.0
    common = dict(controller=None, fall_angle=None, cart_coulomb=2.0, cart_static=Fs, friction_model="stick_slip")
    # θ = 0 exactly and no pivot friction: a cart force G v below the static level cannot move it
    v_hold = 0.9 * Fs / p.G
    r = simulate(p, [0, 0, 0, 0], 0.005, 0.5, [0, 0, 0, 0], **{**common, "controller": lambda e, k: v_hold})
    assert np.all(r.x == 0.0) and np.all(r.states[:, 2] == 0.0)
    v_move = 1.1 * Fs / p.G
    r = simulate(p, [0, 0, 0, 0], 0.005, 0.5, [0, 0, 0, 0], **{**common, "controller": lambda e, k: v_move})
    assert r.x[-1] > 1e-4
    # with smooth friction at the same kinetic level the hold voltage does move it (no static friction)
    r = simulate(p, [0, 0, 0, 0], 0.005, 0.5, [0, 0, 0, 0], controller=lambda e, k: v_hold, cart_coulomb=2.0,
                 fall_angle=None)
    assert r.x[-1] > 1e-4


def test_disturbance_pulse_momentum(plant):
    # a 10 N, 20 ms push on the cart at rest: the total horizontal momentum (m + M) x' + m L cos θ θ'
    # changes by ∫F dt - ∫μ x' dt; with μ set to 0 and no control it is exactly F * duration
    p, _, _ = plant
    q = p.replace(mu=0.0)
    r = simulate(q, [0, 0, 0, 0], 0.001, 0.1, [0, 0, 0, 0], disturbances=[(0.03, 0.02, 10.0)], fall_angle=None)
    mom = (q.m + q.M) * r.states[:, 2] + q.m * q.L * np.cos(r.theta) * r.states[:, 3]
    assert mom[-1] == pytest.approx(10.0 * 0.02, rel=1e-6)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(dt=0.0), "dt"),
        (dict(dt=-1e-3), "dt"),
        (dict(t_end=0.001, dt=0.01), "t_end"),
        (dict(K=[1.0, 2.0, 3.0]), "K"),
        (dict(K=np.ones((2, 4))), "K"),
        (dict(K=[1.0, np.nan, 0, 0]), "K"),
        (dict(x0=[0.0, np.inf, 0, 0]), "x0"),
        (dict(x0=[0.0, 0.1]), "x0"),
        (dict(velocity="euler"), "velocity"),
        (dict(sampling=3), "unknown option"),
        (dict(delay=-1), "delay"),
        (dict(v_max=0), "v_max"),
        (dict(dac=12), "dac"),
        (dict(disturbances=[(0.1, 0.0, 1.0)]), "duration"),
        (dict(cart_static=1.0), "stick_slip"),
    ],
)
def test_bad_input(plant, K2, kwargs, match):
    p, _, _ = plant
    args = dict(params=p, K=K2, dt=DT, t_end=1.0, x0=[0, 0.05, 0, 0])
    for k in ("params", "K", "dt", "t_end", "x0"):
        if k in kwargs:
            args[k] = kwargs.pop(k)
    with pytest.raises(ValueError, match=match):
        simulate(args["params"], args["K"], args["dt"], args["t_end"], args["x0"], **kwargs)


def test_bad_batch_lengths(plant, K2):
    p, _, _ = plant
    with pytest.raises(ValueError, match="same length"):
        simulate_batch([p, p], K2, [0.01, 0.02, 0.03], 1.0, [0, 0.05, 0, 0])


def _karnopp_where(fr, c, xd, thd, r1, r2, a12):
    """Karnopp's model of the two coupled DOFs on arrays, each branch an np.where: the statement
    that the loop's two forms (floats for one run, arrays for a batch) must give bit for bit."""
    Fc, Tc, Fs, Ts = fr.cart_coulomb, fr.pivot_coulomb, fr.cart_static, fr.pivot_static
    band_x, band_p = np.abs(xd) < fr.stick_velocity[0], np.abs(thd) < fr.stick_velocity[1]
    Fk, Tk = Fc * np.sign(xd), Tc * np.sign(thd)
    for _ in range(2):
        Freq = np.where(band_p, r1, r1 - a12 * (r2 - Tk) / c.a22)
        Treq = np.where(band_x, r2, r2 - a12 * (r1 - Fk) / c.a11)
        cs, ps = band_x & (np.abs(Freq) <= Fs), band_p & (np.abs(Treq) <= Ts)
        Fk = np.where(band_x, np.where(cs, Fk, Fc * np.sign(Freq)), Fk)
        Tk = np.where(band_p, np.where(ps, Tk, Tc * np.sign(Treq)), Tk)
        band_x, band_p = cs, ps
    Freq = np.where(ps, r1, r1 - a12 * (r2 - Tk) / c.a22)
    Treq = np.where(cs, r2, r2 - a12 * (r1 - Fk) / c.a11)
    return np.where(cs, Freq, Fk), np.where(ps, Treq, Tk), cs, ps


def _same_bits(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.array_equal(a, b) and np.array_equal(np.signbit(a), np.signbit(b))


def test_stick_slip_forms_agree_bit_for_bit(plant):
    import itertools

    from invpend.simulation.options import Friction
    from invpend.simulation.plant import Ops, Plant

    p = plant[0]
    fr = Friction("stick_slip", 1.0, 2e-3, 2.0, 4e-3, stick_velocity=(1e-3, 1e-2))
    vx, vth = fr.stick_velocity
    # velocities in and out of each band (and -0.0, which the projection onto sticking makes),
    # net forces below and above the static levels, two couplings a12 = m L cos θ
    grid = np.array(list(itertools.product(
        [-3 * vx, -0.5 * vx, -0.0, 0.0, 0.5 * vx, 3 * vx], [-3 * vth, -0.0, 0.5 * vth, 3 * vth],
        [-3.0, -1.9, 0.0, 1.5, 1.98, 2.5], [-6e-3, -3e-3, 0.0, 2e-3, 3.5e-3, 5e-3], [0.014, -0.01]))).T
    one = Plant([p], fr, Ops(True))
    scalar = [one.friction(*map(float, g)) + tuple(one.stuck) for g in grid.T]
    F1, T1, cs1, ps1 = (np.array(col) for col in zip(*scalar))
    many = Plant([p] * grid.shape[1], fr, Ops(False))
    FB, TB = many.friction(*grid)
    FW, TW, csW, psW = _karnopp_where(fr, many.c, *grid)
    for a, b in [(F1, FW), (T1, TW), (FB, FW), (TB, TW)]:
        assert _same_bits(a, b)
    for a, b in [(cs1, csW), (ps1, psW), (many.stuck[0], csW), (many.stuck[1], psW)]:
        np.testing.assert_array_equal(a, b)
    # the grid covers every case: each pair of flags, and each DOF breaking away inside its band
    assert {(bool(a), bool(b)) for a, b in zip(csW, psW)} == {(False, False), (False, True), (True, False),
                                                               (True, True)}
    assert np.any((np.abs(grid[0]) < vx) & ~csW) and np.any((np.abs(grid[1]) < vth) & ~psW)
    # the flip: a cart at rest with the pivot sliding sticks while the net force that holds it
    # (coupled through the pivot's kinetic torque) is within the static level, and breaks away beyond
    a12, r2 = 0.014, 1e-3
    hold = fr.cart_static + a12 * (r2 - fr.pivot_coulomb) / one.c.a22
    F_in, _ = one.friction(0.0, 3 * vth, hold - 1e-6, r2, a12)
    assert one.stuck == [True, False] and F_in == hold - 1e-6 - a12 * (r2 - fr.pivot_coulomb) / one.c.a22
    F_out, _ = one.friction(0.0, 3 * vth, hold + 1e-6, r2, a12)
    assert one.stuck == [False, False] and F_out == fr.cart_coulomb


def test_stick_band_of_the_plant():
    from invpend.simulation.options import Friction
    from invpend.simulation.plant import Ops, Plant

    p = invpend.plant.paper.table1()
    fr = Friction("stick_slip", 1.0, 2e-3, stick_velocity=(1e-3, 1e-2))
    one = Plant([p], fr, Ops(True))
    assert one.in_stick_band((0.0, 0.0, 0.5e-3, 1.0)) and one.in_stick_band((0.0, 0.0, 1.0, -0.5e-2))
    assert not one.in_stick_band((0.0, 0.0, 2e-3, 2e-2))
    many = Plant([p, p], fr, Ops(False))
    z = np.zeros(2)
    assert many.in_stick_band((z, z, np.array([2e-3, 0.5e-3]), np.array([2e-2, 2e-2])))
    assert not many.in_stick_band((z, z, np.array([2e-3, -2e-3]), np.array([2e-2, 2e-2])))


def test_stick_slip_friction_law():
    from invpend.plant.hardware import stick_slip_friction

    # at rest: holds up to the static level, then the kinetic level against the applied force
    np.testing.assert_allclose(stick_slip_friction(0.0, [1.0, -2.9, 3.5, -4.0], 3.0, 2.0), [1.0, -2.9, 2.0, -2.0])
    # sliding: kinetic against the motion whatever the applied force
    np.testing.assert_allclose(stick_slip_friction([0.1, -0.1], [0.0, 5.0], 3.0, 2.0), [2.0, -2.0])
    with pytest.raises(ValueError, match="static >= kinetic"):
        stick_slip_friction(0.0, 1.0, 1.0, 2.0)


def test_zoh_matches_cont2discrete(plant):
    from invpend.simulation import zoh

    _, A, B = plant
    for dt in (1e-4, DT, 0.04, 0.3):
        Phi, Gam = zoh(A, B, dt)
        Ad, Bd, *_ = cont2discrete((A, B, np.eye(4), np.zeros((4, 1))), dt, method="zoh")
        np.testing.assert_allclose(Phi, Ad, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(Gam, Bd, rtol=1e-12, atol=1e-14)


def test_delay_for_boundary_is_consistent(plant, K2):
    from invpend.simulation import delay_for_boundary, spectral_radius

    _, A, B = plant
    d = delay_for_boundary(A, B, K2, 0.04)
    assert 0 < d < 5
    assert spectral_radius(A, B, K2, 0.04, velocity="difference", delay=d) == pytest.approx(1.0, abs=1e-8)
    assert spectral_radius(A, B, K2, 0.04, velocity="difference", delay=0.9 * d) < 1.0


def test_noise_is_seeded(plant, K2):
    p, _, _ = plant
    kw = dict(noise=(1e-3, 2e-3), velocity="difference")
    a = simulate(p, K2, DT, 1.0, [0, 0.05, 0, 0], seed=1, **kw)
    b = simulate(p, K2, DT, 1.0, [0, 0.05, 0, 0], seed=1, **kw)
    c = simulate(p, K2, DT, 1.0, [0, 0.05, 0, 0], seed=2, **kw)
    np.testing.assert_array_equal(a.states, b.states)
    assert not np.array_equal(a.states, c.states)
    # the measured positions carry the noise: its sample standard deviation is the one asked for
    resid = a.x_hat[:, :2] - a.states[:, :2]
    np.testing.assert_allclose(resid.std(axis=0), [1e-3, 2e-3], rtol=0.1)


def test_reference_moves_the_cart(plant, K2):
    p, _, _ = plant
    r = simulate(p, K2, DT, 8.0, [0, 0, 0, 0], reference=0.1)
    assert r.x[-1] == pytest.approx(0.1, abs=1e-4) and abs(r.theta[-1]) < 1e-4
    r2 = simulate(p, K2, DT, 8.0, [0, 0, 0, 0], reference=lambda t: np.array([0.1, 0, 0, 0]))
    np.testing.assert_allclose(r.states, r2.states)


def test_controller_hook_in_batch(plant, K2):
    p, _, _ = plant
    calls = []

    def law(e, k):
        calls.append(np.shape(e))
        return e @ K2

    rs = simulate_batch(p, K2, DT, 0.5, np.array([[0, 0.05, 0, 0], [0, -0.03, 0, 0]]), controller=law)
    ref = simulate_batch(p, K2, DT, 0.5, np.array([[0, 0.05, 0, 0], [0, -0.03, 0, 0]]))
    assert calls[0] == (2, 4)
    for a, b in zip(rs, ref):
        np.testing.assert_allclose(a.states, b.states, rtol=1e-12, atol=1e-15)


def test_stuck_pivot_holds_a_small_tilt(plant):
    # with the cart held by static friction and no voltage, a pivot whose static friction torque
    # exceeds the gravity torque m g L sin θ0 keeps the pendulum exactly where it is
    p, _, _ = plant
    th0 = 0.01
    tau_g = p.m * p.g * p.L * np.sin(th0)
    common = dict(fall_angle=None, friction_model="stick_slip", cart_coulomb=1.0, cart_static=2.0,
                  controller=lambda e, k: 0.0)
    held = simulate(p, [0, 0, 0, 0], 0.01, 1.0, [0, th0, 0, 0], pivot_coulomb=tau_g, pivot_static=1.5 * tau_g,
                    **common)
    assert np.all(held.theta == th0) and np.all(held.x == 0.0)
    falls = simulate(p, [0, 0, 0, 0], 0.01, 1.0, [0, th0, 0, 0], pivot_coulomb=0.3 * tau_g,
                     pivot_static=0.6 * tau_g, **common)
    assert falls.theta[-1] > 2 * th0


def test_the_loop_quantises_exactly_as_hardware_quantizer():
    """The D/A inside the loop (inlined for speed) rounds as hardware.Converter does, half up."""
    from invpend.plant.hardware import Converter
    from invpend.plant.paper import table1

    p = table1()
    q = Converter(-10.0, 10.0, 12)
    K = np.array([12.2, 77.9, 15.1, 3.3])
    for batch in (False, True):
        run = invpend.simulate(p, K, 0.00366, 1.0, [0.0, 0.05, 0.0, 0.0], dac=q) if not batch else \
            invpend.simulate_batch(p, np.stack([K, K]), 0.00366, 1.0, [0.0, 0.05, 0.0, 0.0], dac=q)[0]
        np.testing.assert_array_equal(run.v, q(run.v_cmd))
    # exact half steps round up, as the C controller does
    half = q.lo + 2048.5 * q.lsb
    assert q.code(half) == 2049


# ---------------------------------------------------------------- controller objects


def test_controller_object_gives_the_gains_path_number_for_number(plant, K2):
    from invpend.simulation import PaperLaw

    p = plant[0]
    opts = dict(adc=True, dac=True, v_max=10.0, dead_zone=0.1, noise=(1e-4, 1e-4), seed=3)
    ref = simulate(p, K2, DT, 2.0, [0.0, 0.05, 0.0, 0.0], velocity="difference", **opts)
    law = PaperLaw(K2, DT)
    obj = simulate(p, controller=law, dt=DT, t_end=2.0, x0=[0.0, 0.05, 0.0, 0.0], **opts)
    np.testing.assert_array_equal(obj.states, ref.states)
    np.testing.assert_array_equal(obj.v, ref.v)
    np.testing.assert_array_equal(obj.x_hat[:, :2], ref.x_hat[:, :2])
    assert np.all(np.isnan(obj.x_hat[:, 2:]))
    # dt defaults to the controller's; a second run starts from reset()
    again = simulate(p, controller=law, t_end=2.0, x0=[0.0, 0.05, 0.0, 0.0], **opts)
    np.testing.assert_array_equal(again.states, ref.states)


def test_controller_object_in_a_batch_is_copied_per_run(plant, K2):
    from invpend.simulation import PaperLaw

    p = plant[0]
    X0 = np.array([[0.0, 0.05, 0.0, 0.0], [0.0, -0.03, 0.0, 0.0], [0.01, 0.0, 0.0, 0.0]])
    ref = simulate_batch(p, K2, DT, 1.0, X0, velocity="difference", adc=True)
    law = PaperLaw(K2, DT)
    got = simulate_batch(p, controller=law, dt=DT, t_end=1.0, x0=X0, adc=True)
    for a, b in zip(got, ref):
        np.testing.assert_array_equal(a.states, b.states)
    assert law._prev is None  # the caller's object was copied, not run


def test_a_nonlinear_controller_object_runs_in_the_loop(plant, K2):
    # a law the gains cannot express: saturating at 1 V inside the controller
    from invpend.simulation import PaperLaw

    class Clipped(PaperLaw):
        def step(self, y):
            return float(np.clip(super().step(y), -1.0, 1.0))

    r = simulate(plant[0], controller=Clipped(K2, DT), t_end=1.0, x0=[0, 0.02, 0, 0])
    assert np.max(np.abs(r.v)) <= 1.0 and np.max(np.abs(r.v)) == pytest.approx(1.0)
    free = simulate(plant[0], K2, DT, 1.0, [0, 0.02, 0, 0], velocity="difference")
    assert np.max(np.abs(free.v)) > 1.0


def test_controller_object_errors_name_controller(plant, K2):
    from invpend.simulation import PaperLaw

    p = plant[0]
    with pytest.raises(ValueError, match="controller.dt"):
        simulate(p, controller=PaperLaw(K2, 0.005), dt=DT, t_end=1.0, x0=[0, 0.01, 0, 0])
    with pytest.raises(ValueError, match="controller.dt"):
        simulate_batch(p, controller=PaperLaw(K2, DT), dt=[DT, 0.005], t_end=1.0, x0=[0, 0.01, 0, 0])

    class NoReset:
        dt = DT

        def step(self, y):
            return 0.0

    with pytest.raises(ValueError, match=r"controller .*reset\(\)"):
        simulate(p, controller=NoReset(), t_end=1.0, x0=[0, 0.01, 0, 0])
    with pytest.raises(ValueError, match="controller"):
        simulate(p, controller=42, dt=DT, t_end=1.0, x0=[0, 0.01, 0, 0])
    with pytest.raises(ValueError, match="velocity"):
        simulate(p, controller=PaperLaw(K2, DT), t_end=1.0, x0=[0, 0.01, 0, 0], velocity="difference")
    with pytest.raises(ValueError, match="not both"):
        simulate(p, K2, DT, 1.0, [0, 0.01, 0, 0], controller=PaperLaw(K2, DT))


# ---------------------------------------------------------------- bad input: fast, bounded, named

import invpend.simulation.loop as _loop  # noqa: E402


@pytest.fixture
def _no_loop(monkeypatch):
    """The first sample of the loop replaced by a failure: a refusal must come from the checks made
    before any sample is computed (so it is quick, with memory bounded by the checks, not the run)."""
    def sample_started(*args, **kwargs):
        raise AssertionError("the run was not refused before its first sample")

    monkeypatch.setattr(_loop.Loop, "log_state", sample_started)


@pytest.mark.usefixtures("_no_loop")
def test_a_run_that_is_not_refused_fails_the_before_the_loop_check(plant, K2):
    with pytest.raises(AssertionError, match="not refused before its first sample"):
        _quick(lambda: simulate(plant[0], K2, DT, 1.0, [0, 0.05, 0, 0]))


def _quick(call):
    """Run ``call`` and return the error it raised (a ValueError or TypeError, before the loop)."""
    with pytest.raises((ValueError, TypeError)) as info:
        call()
    return str(info.value)


@pytest.mark.parametrize("kwargs, name", [
    (dict(t_end=1e4), "t_end"),
    (dict(t_end=1e300), "t_end"),
    (dict(t_end=1e300, dt=1e-9), "t_end"),
    (dict(dt=1e-9), "t_end / dt"),
    (dict(substeps=10**7), "substeps"),
    (dict(max_step=1e-12), "substeps (or max_step)"),
    (dict(delay=1e9), "delay"),
    (dict(seed="abc", noise=1e-3), "seed"),
    (dict(seed=-1, noise=1e-3), "seed"),
    (dict(seed=True, noise=1e-3), "seed"),
])
@pytest.mark.usefixtures("_no_loop")
def test_oversized_or_malformed_runs_are_refused_at_once(plant, K2, kwargs, name):
    args = dict(dt=DT, t_end=1.0)
    opts = {k: v for k, v in kwargs.items() if k not in args}
    args.update({k: v for k, v in kwargs.items() if k in args})
    msg = _quick(lambda: simulate(plant[0], K2, args["dt"], args["t_end"], [0, 0.05, 0, 0], **opts))
    assert msg.startswith(name), msg


def test_the_size_limits_are_where_they_say(plant, K2):
    # one sample under the limit runs (with a limit lowered for the test), one over is refused
    p = plant[0]
    old = _loop.MAX_SAMPLES
    try:
        _loop.MAX_SAMPLES = 101
        assert len(simulate(p, K2, 0.01, 1.0, [0, 0.01, 0, 0]).t) == 101
        with pytest.raises(ValueError, match="MAX_SAMPLES"):
            simulate(p, K2, 0.01, 1.01, [0, 0.01, 0, 0])
        with pytest.raises(ValueError, match="MAX_SAMPLES"):
            simulate_batch(p, np.stack([K2, K2]), 0.01, 1.0, [0, 0.01, 0, 0])
    finally:
        _loop.MAX_SAMPLES = old
    old = _loop.MAX_STEPS
    try:
        _loop.MAX_STEPS = 101 * 4
        assert len(simulate(p, K2, 0.01, 1.0, [0, 0.01, 0, 0], substeps=4).t) == 101
        with pytest.raises(ValueError, match="MAX_STEPS"):
            simulate(p, K2, 0.01, 1.0, [0, 0.01, 0, 0], substeps=5)
    finally:
        _loop.MAX_STEPS = old


def test_noise_is_drawn_as_the_run_goes(plant, K2, monkeypatch):
    # a run that falls early draws only the block it used, not t_end's worth of noise
    drawn = []
    real = np.random.default_rng

    class Spy:
        def __init__(self, seed):
            self.rng = real(seed)

        def standard_normal(self, size):
            drawn.append(np.prod(size))
            return self.rng.standard_normal(size)

    monkeypatch.setattr(np.random, "default_rng", Spy)
    r = simulate(plant[0], np.zeros(4), DT, 3000.0, [0, 0.1, 0, 0], noise=1e-3, seed=1)
    assert r.fell and r.stop_time < 2.0
    assert sum(drawn) <= 2 * 1024 * 2


def test_noise_in_blocks_gives_the_numbers_of_one_draw(plant, K2):
    # 5 s = 1367 samples crosses a block boundary; the measured x must be x + the seeded noise
    r = simulate(plant[0], K2, DT, 5.0, [0, 0.05, 0, 0], noise=(1e-3, 2e-3), seed=7)
    w = np.random.default_rng(7).standard_normal((len(r.t), 1, 2))[:, 0, :] * [1e-3, 2e-3]
    np.testing.assert_array_equal(r.x_hat[:, :2], r.states[:, :2] + w)


def test_huge_gains_end_in_diverged(plant, K2):
    r = simulate(plant[0], K2 * 1e20, DT, 5.0, [0, 0.05, 0, 0], fall_angle=None)
    assert r.diverged and not r.fell and len(r.t) < 10  # stopped within a few samples, not after 5 s
    with pytest.raises(AttributeError):  # a result is frozen (results are shared, e.g. by the registry)
        r.diverged = False
    rb = simulate_batch(plant[0], np.stack([K2 * 1e20, K2]), DT, 1.0, [0, 0.05, 0, 0], fall_angle=None)
    assert rb[0].diverged and not rb[1].diverged


@pytest.mark.usefixtures("_no_loop")
def test_batch_refuses_an_empty_batch_and_string_periods(plant, K2):
    p = plant[0]
    assert _quick(lambda: simulate_batch([], K2, DT, 1.0, [0, 0.05, 0, 0])).startswith("the batch is empty")
    assert _quick(lambda: simulate_batch(p, K2, "0.01", 1.0, [0, 0.05, 0, 0])).startswith("dt must")
    assert _quick(lambda: simulate_batch(p, K2, ["0.01"], 1.0, [0, 0.05, 0, 0])).startswith("dt[0] must")
    assert _quick(lambda: simulate(p, K2, "0.01", 1.0, [0, 0.05, 0, 0])).startswith("dt must")


def test_a_controller_step_that_returns_no_number_is_named(plant):
    class Bad:
        dt = DT

        def reset(self):
            pass

        def step(self, y):
            return "1 V"

    with pytest.raises(TypeError, match=r"^controller.step\(y\) must return a real number"):
        simulate(plant[0], controller=Bad(), t_end=0.1, x0=[0, 0.01, 0, 0])


# ---------------------------------------------------------------- a controller's command: a finite real number

class _Constant:
    """A controller object that commands ``value`` at every sample (in whatever form it is given)."""

    dt = DT

    def __init__(self, value):
        self.value = value

    def reset(self):
        pass

    def step(self, y):
        return self.value


@pytest.mark.parametrize("value", [0.5, np.float64(0.5), np.float32(0.5), np.array(0.5), np.array([0.5]),
                                   np.array([1, 0]) @ np.array([0.5, 7.0])])
def test_a_command_in_any_real_form_is_the_same_volts(plant, value):
    # a shape-(1,) array is taken as a scalar: python-control's -K @ x with K of shape (1, 4)
    ref = simulate(plant[0], controller=_Constant(0.5), t_end=0.3, x0=[0, 0.01, 0, 0])
    got = simulate(plant[0], controller=_Constant(value), t_end=0.3, x0=[0, 0.01, 0, 0])
    np.testing.assert_array_equal(got.states, ref.states)
    assert got.v_cmd.dtype == float and got.v_cmd[0] == 0.5


@pytest.mark.parametrize("value, error, match", [
    ("4.16", TypeError, r"^controller.step\(y\) must return a real number .* got '4.16' at sample 0"),
    (True, TypeError, r"^controller.step\(y\) must return a real number .* got True"),
    (np.bool_(True), TypeError, r"^controller.step\(y\) must return a real number"),
    (1j, TypeError, r"^controller.step\(y\) must return a real number"),
    (None, TypeError, r"^controller.step\(y\) must return a real number"),
    (np.array([0.5, 0.5]), TypeError, r"^controller.step\(y\) must return a real number"),
    (math.nan, ValueError, r"^controller.step\(y\) returned nan at sample 0: .*a NaN command is the controller's error"),
    (math.inf, ValueError, r"^controller.step\(y\) returned inf at sample 0: .*an infinite command"),
    (np.array([-math.inf]), ValueError, r"^controller.step\(y\) returned -inf"),
])
def test_a_command_that_is_not_a_finite_real_number_is_the_controllers_error(plant, value, error, match):
    with pytest.raises(error, match=match):
        simulate(plant[0], controller=_Constant(value), t_end=0.3, x0=[0, 0.01, 0, 0])
    with pytest.raises(error, match=match):  # each member of a batch alike
        simulate_batch(plant[0], controller=_Constant(value), t_end=0.3, x0=np.zeros((2, 4)))


def test_a_nan_command_later_in_a_run_is_refused_not_reported_as_a_fall(plant, K2):
    class NanAfter(_Constant):
        def reset(self):
            self.k = 0

        def step(self, y):
            self.k += 1
            return float(K2[:2] @ y) if self.k < 50 else math.nan

    ok = simulate(plant[0], controller=NanAfter(0.0), t_end=48 * DT, x0=[0, 0.01, 0, 0])  # 49 commands
    assert len(ok.t) == 49 and not ok.stopped
    with pytest.raises(ValueError, match=r"returned nan at sample 49"):
        simulate(plant[0], controller=NanAfter(0.0), t_end=1.0, x0=[0, 0.01, 0, 0])


def test_a_law_must_return_one_finite_command_per_run(plant, K2):
    p = plant[0]
    X0 = np.array([[0, 0.05, 0, 0], [0, -0.03, 0, 0], [0, 0.01, 0, 0]])
    with pytest.raises(TypeError, match=r"^controller\(e, k\) must return a real number .* got array\(\[0"):
        simulate(p, K2, DT, 0.3, X0[0], controller=lambda e, k: e)
    with pytest.raises(ValueError, match=r"^controller\(e, k\) returned nan at sample 0"):
        simulate(p, K2, DT, 0.3, X0[0], controller=lambda e, k: math.nan)
    with pytest.raises(ValueError, match=r"^controller\(e, k\) must return one command per run, shape \(3,\), "
                                         r"got shape \(4,\)"):
        simulate_batch(p, K2, DT, 0.3, X0, controller=lambda e, k: e[0])
    with pytest.raises(ValueError, match=r"^controller\(e, k\) returned -?inf for run 1 at sample 0"):
        simulate_batch(p, K2, DT, 0.3, X0, controller=lambda e, k: e @ K2 / (e[:, 1] > 0))
    with pytest.raises(TypeError, match=r"^controller\(e, k\) must return real numbers"):
        simulate_batch(p, K2, DT, 0.3, X0, controller=lambda e, k: (e @ K2).astype(complex))
    # the same law with a command per run, as (B,) or a column (B, 1), runs as the gains do
    ref = simulate_batch(p, K2, DT, 0.3, X0)
    for law in (lambda e, k: e @ K2, lambda e, k: (e @ K2)[:, None]):
        for a, b in zip(simulate_batch(p, K2, DT, 0.3, X0, controller=law), ref):
            np.testing.assert_allclose(a.states, b.states, rtol=1e-12, atol=1e-15)


@pytest.mark.usefixtures("_no_loop")
def test_a_law_or_reference_that_cannot_be_called_so_is_refused_before_the_loop(plant, K2):
    p = plant[0]
    msg = _quick(lambda: simulate(p, K2, DT, 0.3, [0, 0.05, 0, 0], controller=lambda e: 0.0))
    assert msg.startswith("controller is called as controller(e, k) -> v, with 2 argument(s); <lambda>(e)")
    msg = _quick(lambda: simulate(p, K2, DT, 0.3, [0, 0.05, 0, 0], reference=lambda: 0.1))
    assert msg.startswith("reference is called as reference(t) -> r, with 1 argument(s)")
    for bad, start in (([0.1, 0, 0], "reference must be 4 finite real numbers"), ("a", "reference must be a real number"),
                       (True, "reference must be a real number"), (math.nan, "reference must be finite"),
                       ([[0.1, 0], [0, 0]], "reference must be 4 finite real numbers")):
        assert _quick(lambda: simulate(p, K2, DT, 0.3, [0, 0.05, 0, 0], reference=bad)).startswith(start), bad


def test_a_reference_of_the_wrong_shape_is_named(plant, K2):
    p = plant[0]
    with pytest.raises(ValueError, match=r"^reference\(t\) must return a number or a state of shape \(4,\), got shape "
                                         r"\(3,\) at t = 0.0"):
        simulate(p, K2, DT, 0.3, [0, 0, 0, 0], reference=lambda t: [0.1, 0, 0])
    with pytest.raises(ValueError, match=r"^reference\(t\) must be finite"):
        simulate(p, K2, DT, 0.3, [0, 0, 0, 0], reference=lambda t: math.nan if t > 0.1 else 0.0)
    with pytest.raises(TypeError, match=r"^reference\(t\) must return real numbers"):
        simulate(p, K2, DT, 0.3, [0, 0, 0, 0], reference=lambda t: "0.1")
    # a number, a state and, in a batch, a state per run: the same runs as the fixed reference
    ref = simulate(p, K2, DT, 0.3, [0, 0, 0, 0], reference=0.1)
    for r in (lambda t: 0.1, lambda t: [0.1, 0, 0, 0], lambda t: np.array([0.1, 0.0, 0.0, 0.0])):
        np.testing.assert_array_equal(simulate(p, K2, DT, 0.3, [0, 0, 0, 0], reference=r).states, ref.states)
    both = simulate_batch(p, K2, DT, 0.3, np.zeros((2, 4)), reference=lambda t: [[0.1, 0, 0, 0], [-0.1, 0, 0, 0]])
    np.testing.assert_allclose(both[0].states, ref.states, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(both[1].states, -ref.states, rtol=1e-12, atol=1e-15)
    with pytest.raises(ValueError, match=r"shape \(4,\) or \(2, 4\), got shape \(3, 4\)"):
        simulate_batch(p, K2, DT, 0.3, np.zeros((2, 4)), reference=lambda t: np.zeros((3, 4)))


def test_a_batch_controller_that_cannot_be_copied_is_named(plant, K2):
    import threading

    from invpend.simulation import PaperLaw

    class Locked(PaperLaw):
        def __init__(self, K, dt):
            super().__init__(K, dt)
            self.lock = threading.Lock()

    law = Locked(K2, DT)
    with pytest.raises(TypeError, match=r"^controller: simulate_batch gives each run its own copy \(copy.deepcopy\), "
                                        r"and this Locked cannot be copied \(TypeError: cannot pickle"):
        simulate_batch(plant[0], controller=law, t_end=0.3, x0=np.zeros((2, 4)))
    assert len(simulate(plant[0], controller=law, t_end=0.3, x0=np.zeros(4)).t) > 1  # one run needs no copy
    assert len(simulate_batch(plant[0], controller=PaperLaw(K2, DT), t_end=0.3, x0=np.zeros((2, 4)))) == 2


def test_the_samples_of_a_call_are_bounded_over_all_its_periods(plant, K2):
    # 200 distinct periods of 2 s are 200 groups of 547-1001 samples each: within one group's limit,
    # refused for the call before any run starts (the results of every group are kept until it returns)
    p = plant[0]
    old = _loop.MAX_SAMPLES
    try:
        _loop.MAX_SAMPLES = 101 + 51
        assert [len(r.t) for r in simulate_batch(p, K2, [0.01, 0.02], 1.0, [0, 0.01, 0, 0])] == [101, 51]
        with pytest.raises(ValueError, match=r"^t_end / dt summed over the 3 run\(s\) of the call is 203 samples, "
                                             r"more than MAX_SAMPLES = 152"):
            simulate_batch(p, K2, [0.01, 0.02, 0.02], 1.0, [0, 0.01, 0, 0])
    finally:
        _loop.MAX_SAMPLES = old


@pytest.mark.usefixtures("_no_loop")
def test_many_periods_are_refused_at_once_with_bounded_memory(plant, K2):
    import tracemalloc

    dts = np.linspace(1e-4, 2e-4, 200)
    tracemalloc.start()
    try:
        msg = _quick(lambda: simulate_batch(plant[0], K2, dts, 2.0, [0, 0.01, 0, 0]))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert msg.startswith("t_end / dt summed over the 200 run(s)") and "MAX_SAMPLES" in msg
    assert peak < 5e6  # the checks' memory, not 200 groups' logs


# ---------------------------------------------------------------- careless arguments of the sweeps and options

@pytest.mark.usefixtures("_no_loop")
def test_careless_arguments_are_named_before_the_loop(plant, K2):
    from invpend.simulation import growth_factor, period_sweep

    p = plant[0]
    x0 = [0, 0.05, 0, 0]
    cases = [
        (lambda: simulate(p, K2, DT, 1.0, x0, fall_angle=30), "fall_angle is in radians, at most π"),
        (lambda: simulate(p, K2, DT, 1.0, x0, disturbances={"t": 0.1, "duration": 0.1, "force": 1.0}),
         "disturbances must be a list of pulses"),
        (lambda: simulate(p, K2, DT, 1.0, x0, disturbances="abc"), "disturbances must be a list of pulses"),
        (lambda: simulate(p, K2, DT, 1.0, x0, adc="12"), "adc must be True, a pair of Converters"),
        (lambda: simulate(p, "1234", DT, 1.0, x0), "K must be 4 finite real numbers, got '1234'"),
        (lambda: simulate(p, [], DT, 1.0, x0), "K must be 4 finite real numbers"),
        (lambda: simulate("table1", K2, DT, 1.0, x0), "params must be a PendulumParams, got str"),
        (lambda: simulate_batch(5, K2, DT, 1.0, x0), "params must be a PendulumParams or a sequence of them"),
        (lambda: simulate_batch([p, "table1"], K2, DT, 1.0, x0), "params[1] must be a PendulumParams"),
        (lambda: period_sweep(p, "K", [DT]), "K must hold real numbers"),
        (lambda: period_sweep(p, K2, []), "K must have shape (4,) or (n_K, 4) and dts shape (n_dt,), both non-empty"),
        (lambda: period_sweep(p, K2, [DT, -DT]), "dts[1] must be positive"),
        (lambda: simulated_boundary(p, K2, 0.01, 0.1, tol=0), "tol must be positive"),
        (lambda: simulated_boundary(p, K2, 0.01, 0.1, tol=2.0), "tol is the relative width"),
        (lambda: simulated_boundary(p, K2, 0.01, 0.1, n_grid=0), "n_grid must be a positive integer"),
        (lambda: simulated_boundary(p, K2, 0.01, 0.1, n_grid="8"), "n_grid must be a positive integer"),
        (lambda: growth_factor("result"), "result must be a SimulationResult, got str"),
    ]
    for call, start in cases:
        msg = _quick(call)
        assert msg.startswith(start), (start, msg)


def test_the_careful_arguments_still_run(plant, K2):
    from invpend.simulation import period_sweep

    p = plant[0]
    r = simulate(p, K2, DT, 0.3, [0, 0.05, 0, 0], fall_angle=math.pi, disturbances=[{"t": 0.1, "duration": 0.1,
                                                                                        "force": 1.0}])
    assert not r.stopped
    assert simulate(p, [1, 2, 3, 4], 0.01, 0.05, [0, 0, 0, 0]).v_cmd.dtype == float  # integer gains are numbers
    assert period_sweep(p, K2, [DT], t_end=0.3)["fell"].shape == (1, 1)


def test_the_numerics_name_a_malformed_matrix_or_index(plant):
    from invpend.plant import numerics
    from invpend.simulation import observer_matrices

    _, A, B = plant
    cases = [
        (lambda: numerics.zoh("A", B, DT), "A must hold real numbers"),
        (lambda: numerics.zoh(np.zeros((3, 4)), B, DT), "A must be a square matrix, got shape (3, 4)"),
        (lambda: numerics.zoh(A * np.nan, B, DT), "A must be finite"),
        (lambda: numerics.zoh(A, np.zeros(3), DT), "B must be finite with shape (4,) or (4, m)"),
        (lambda: numerics.expm(np.zeros((2, 3))), "M must be a square matrix"),
        (lambda: numerics.run_around([True, False], 5), "i must index flags (0 .. 1), got 5"),
        (lambda: numerics.run_around([False, True], 0), "flags[0] must be True"),
        (lambda: numerics.rk4_step(lambda y: y, (), 0.1), "y must have at least one component"),
        (lambda: observer_matrices(A, B, np.zeros(4), DT, "abcd"), "poles must be 4 numbers"),
        (lambda: observer_matrices(A, B, np.zeros(4), DT, [-1, -2, -3, 4]), "poles must be 4 finite s-plane poles"),
    ]
    for call, start in cases:
        with pytest.raises(ValueError) as info:
            call()
        assert str(info.value).startswith(start), (start, str(info.value))
    # the good arguments: B as (4,) or (4, 1) gives the same Γ
    np.testing.assert_array_equal(numerics.zoh(A, B[:, 0], DT)[1], numerics.zoh(A, B, DT)[1])
    assert numerics.run_around([True, True, False], 0) == (0, 1)


def test_a_plant_too_stiff_for_the_rk4_step_is_refused_naming_the_step(plant, K2):
    """ε × 1000 (a referee's perturbation of Table 1): the pendulum's damped mode has a rate of 1.35e4 1/s, and
    RK4 steps of 1.83 ms (two per 3.66-ms sample) would blow the run up; refused before the run, naming the setting
    and a step that works. The flip: that step runs, and the shipped plant runs at the default."""
    from invpend.plant.model import fastest_rate
    from invpend.plant.numerics import RK4_STABILITY_LIMIT, UnstableStep

    p = plant[0]
    stiff = p.replace(eps=1000 * p.eps)
    rate = fastest_rate(stiff)
    assert 1.3e4 < rate < 1.4e4 and fastest_rate(p) * DT / 2 < 0.1
    with pytest.raises(UnstableStep, match=r"^max_step: RK4 steps of 0.00183 s are unstable .* steps below 0.00021 s"):
        simulate(stiff, K2, DT, 0.5, [0, 0.05, 0, 0])
    with pytest.raises(UnstableStep, match="^substeps: "):
        simulate(stiff, K2, DT, 0.5, [0, 0.05, 0, 0], substeps=10)
    with pytest.raises(UnstableStep, match="^run 1 of the batch: max_step: "):
        simulate_batch([p, stiff], K2, DT, 0.5, [0, 0.05, 0, 0])
    r = simulate(stiff, K2, DT, 0.5, [0, 0.05, 0, 0], max_step=0.9 * RK4_STABILITY_LIMIT / rate)
    assert not r.diverged and np.isfinite(r.states).all()
    assert not simulate(p, K2, DT, 0.5, [0, 0.05, 0, 0]).diverged
