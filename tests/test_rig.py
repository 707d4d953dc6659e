"""Rig logs (format, reader, writer, finding logs) and the virtual rig (invpend.rig)."""

import math
import os
import re

import numpy as np
import pytest

from invpend import rig
from invpend.analysis.estimation import pendulum_damping_ratio
from invpend.rig import LogFormatError, read_log, write_log


def _step_header(**changes):
    h = dict(kind="cart_position_step", date="2026-05-12T14:03", synthetic=False, sampling_period_s=0.002,
             x_scale_m_per_V=0.1, K1_V_per_m=50.0, step_m=0.08)
    h.update(changes)
    return h


def _step_columns(n=50):
    t = np.arange(n) * 0.002
    return {"t": t, "x": 0.08 * (1 - np.exp(-t / 0.1)), "v": 50 * 0.08 * np.exp(-t / 0.1)}


GOOD = """\
# format_version: 1
# kind: cart_position_step
# date: 2026-05-12
# synthetic: false
# sampling_period_s: 0.002
# x_scale_m_per_V: 0.1
# K1_V_per_m: 50
# step_m: 0.08
t [s],x [m],v [V]
0,0,4
0.002,0.001,3.95
0.004,0.003,3.85
"""


def _write_text(tmp_path, text, name="log.csv"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _replace_line(text, lineno, new):
    lines = text.splitlines()
    lines[lineno - 1] = new
    return "\n".join(lines) + "\n"


def test_good_log_reads(tmp_path):
    log = read_log(_write_text(tmp_path, GOOD))
    assert log.kind == "cart_position_step" and log.columns == ("t", "x", "v")
    assert log.header["K1_V_per_m"] == 50.0 and isinstance(log.header["K1_V_per_m"], float)
    assert log.header["synthetic"] is False and log.synthetic is False
    assert log.theta is None and log.true_params is None
    np.testing.assert_array_equal(log.x, [0, 0.001, 0.003])


@pytest.mark.parametrize(
    "edit, line, column, words",
    [
        # (line to replace, new text) -> expected line, column and a phrase of the message
        ((2, "# kindd: cart_position_step"), 2, 3, "unknown header key 'kindd'"),
        ((2, "# kind cart_position_step"), 2, 2, "# key: value"),
        ((2, "# kind: cart_walk"), 2, 9, "kind must be one of"),
        ((5, "# sampling_period_s: fast"), 5, 22, "must be a number"),
        ((4, "# synthetic: maybe"), 4, 14, "true or false"),
        ((1, "# format_version: 1.5"), 1, 19, "integer"),
        ((3, "# date: yesterday"), 3, 9, "ISO 8601"),
        ((3, "# date: synthetic"), 3, 9, "only with synthetic: true"),
        ((7, "# rig: bench 2"), 9, 1, "missing required header key 'K1_V_per_m'"),
        ((6, "# step_m: 0.08"), 8, 3, "given twice (first on line 6)"),
        ((9, "t [s],v [V],x [m],y [m]"), 9, 4, "unknown column 'y [m]'"),
        ((9, "t [s],x [m]"), 9, 3, "missing column 'v [V]'"),
        ((9, "x [m],t [s],v [V]"), 9, 1, "first column"),
        ((11, "0.002,abc,3.95"), 11, 2, "'abc' is not a number"),
        ((11, "0.002,nan,3.95"), 11, 2, "not finite"),
        ((11, "0.002,0.001"), 11, 3, "ragged row"),
        ((12, "0.004,0.003,3.85,1"), 12, 4, "ragged row"),
        ((12, "0.002,0.003,3.85"), 12, 1, "not strictly increasing"),
        ((11, ""), 11, 1, "blank line inside the data"),
        ((6, "# true_M: 17"), 6, 2, "only with synthetic: true"),
    ],
)
def test_malformed_log_names_line_and_column(tmp_path, edit, line, column, words):
    p = _write_text(tmp_path, _replace_line(GOOD, *edit))
    with pytest.raises(LogFormatError) as info:
        read_log(p)
    err = info.value
    assert isinstance(err, ValueError)
    assert (err.line, err.column) == (line, column), str(err)
    assert words in str(err)
    assert str(p) in str(err) and f"line {line}, column {column}" in str(err)


def test_missing_always_required_key_and_empty_data(tmp_path):
    text = "\n".join(l for l in GOOD.splitlines() if not l.startswith("# date")) + "\n"
    with pytest.raises(LogFormatError, match=r"line 8, column 1: missing required header key 'date'"):
        read_log(_write_text(tmp_path, text))
    head = "\n".join(GOOD.splitlines()[:9]) + "\n"
    with pytest.raises(LogFormatError, match=r"line 10, column 1: no data rows"):
        read_log(_write_text(tmp_path, head))
    with pytest.raises(LogFormatError, match=r"line 9, column 1: expected the column line"):
        read_log(_write_text(tmp_path, "\n".join(GOOD.splitlines()[:8]) + "\n"))


def test_theta_needs_scale_and_zero(tmp_path):
    text = GOOD.replace("t [s],x [m],v [V]", "t [s],x [m],v [V],theta [rad]").replace(",3.95\n", ",3.95,0\n")
    text = text.replace(",4\n", ",4,0\n").replace(",3.85\n", ",3.85,0\n")
    with pytest.raises(LogFormatError, match="theta_scale_rad_per_V"):
        read_log(_write_text(tmp_path, text))


def test_round_trip_is_bit_exact(tmp_path):
    rng = np.random.default_rng(7)
    cols = _step_columns(500)
    cols["x"] = cols["x"] + rng.normal(0, 1e-3, 500)
    cols["v"] = np.concatenate([[-0.0, 1e-300, 5e-324, -1.7976931348623157e308], rng.normal(size=496)])
    header = _step_header(notes="first line\nsecond line, with a comma: and a colon", user_group="A 3",
                          rig="bench 2", r0_m=-0.1)
    p = write_log(tmp_path / "a.csv", header, cols)
    log = read_log(p)
    assert log.header == {**header, "format_version": 1}
    for name in ("t", "x", "v"):
        a, b = getattr(log, name), cols[name]
        assert a.dtype == np.float64 and np.array_equal(a.view(np.int64), np.asarray(b).view(np.int64))
    # writing what was read gives the same bytes
    q = write_log(tmp_path / "b.csv", log.header, log.as_columns())
    assert p.read_bytes() == q.read_bytes()


def test_writer_refuses_invalid(tmp_path):
    cols = _step_columns()
    with pytest.raises(ValueError, match="unknown key 'K1'"):
        write_log(tmp_path / "a.csv", {**_step_header(), "K1": 50}, cols)
    with pytest.raises(ValueError, match="must be a bool"):
        write_log(tmp_path / "a.csv", _step_header(synthetic="no"), cols)
    with pytest.raises(LogFormatError, match="missing required header key 'step_m'"):
        h = _step_header()
        del h["step_m"]
        write_log(tmp_path / "a.csv", h, cols)
    bad = dict(cols, t=cols["t"][::-1])
    with pytest.raises(LogFormatError, match="not strictly increasing"):
        write_log(tmp_path / "a.csv", _step_header(), bad)
    with pytest.raises(ValueError, match="same length"):
        write_log(tmp_path / "a.csv", _step_header(), dict(cols, v=cols["v"][:-1]))
    assert not (tmp_path / "a.csv").exists()


def test_readme_documents_every_key():
    text = (rig.REPO / "data" / "rig" / "README.md").read_text(encoding="utf-8")
    for key in rig.HEADER_KEYS:
        assert f"`{key}`" in text, key
    for kind in rig.KINDS:
        assert f"`{kind}`" in text, kind


def test_recording_or_virtual_prefers_a_recording(tmp_path, monkeypatch):
    monkeypatch.delenv(rig.RIG_DIR_ENV, raising=False)
    shipped = rig.recording_or_virtual("cart_position_step", rig_dir=tmp_path)
    assert shipped.parent == rig.virtual_dir() and read_log(shipped).synthetic
    assert read_log(shipped).header["K1_V_per_m"] == 50.0
    assert read_log(rig.recording_or_virtual("cart_position_step", rig_dir=tmp_path, K1=20)).header[
        "K1_V_per_m"] == 20.0
    old = write_log(tmp_path / "old.csv", _step_header(date="2026-05-01"), _step_columns())
    new = write_log(tmp_path / "new.csv", _step_header(date="2026-05-12T10:00"), _step_columns())
    other = write_log(tmp_path / "k20.csv", _step_header(date="2026-06-01", K1_V_per_m=20.0), _step_columns())
    assert rig.recording_or_virtual("cart_position_step", rig_dir=tmp_path) == other
    assert rig.recording_or_virtual("cart_position_step", rig_dir=tmp_path, K1=50) == new
    assert rig.list_logs("cart_position_step", tmp_path, K1=50) == [new, old]
    # environment variable, then the argument
    monkeypatch.setenv(rig.RIG_DIR_ENV, str(tmp_path))
    assert rig.recording_or_virtual("cart_position_step", K1=50) == new
    empty = tmp_path / "empty"
    empty.mkdir()
    assert rig.recording_or_virtual("cart_position_step", rig_dir=empty).parent == rig.virtual_dir()
    # no recording of the kind: the shipped log
    assert rig.recording_or_virtual("pendulum_swing", rig_dir=tmp_path).parent == rig.virtual_dir()
    with pytest.raises(ValueError, match="kind must be one of"):
        rig.recording_or_virtual("cart_walk")
    # a broken recording is reported: list_logs raises, recording_or_virtual skips it with a warning
    (tmp_path / "broken.csv").write_text("# kind: cart_position_step\n", encoding="utf-8")
    with pytest.raises(LogFormatError, match="broken.csv"):
        rig.list_logs("cart_position_step", rig_dir=tmp_path)
    with pytest.warns(rig.RecordingSkipped, match="broken.csv"):
        assert rig.recording_or_virtual("cart_position_step", rig_dir=tmp_path) == other


# ---------------------------------------------------------------------------------------------
# The virtual rig
# ---------------------------------------------------------------------------------------------

P = rig.TRUE_PARAMS


def test_make_data_is_byte_identical_and_matches_the_shipped_files(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    paths_a = rig.make_data(a)
    paths_b = rig.make_data(b)
    assert [p.name for p in paths_a] == [p.name for p in paths_b]
    assert len(paths_a) == len(rig.SHIPPED_LOGS) + len(rig.virtual.SHIPPED_CONTROLLER_LOGS)
    names = sorted(p.name for p in a.iterdir() if p.name != ".invpend-manifest.json")
    assert names == sorted(p.name for p in b.iterdir() if p.name != ".invpend-manifest.json") and "README.md" in names
    for name in names:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
        # the committed files are what the code makes
        assert (rig.VIRTUAL_DIR / name).read_bytes() == (a / name).read_bytes(), f"regenerate {name}"
    # running again over its own output is allowed
    rig.make_data(a)


def test_make_data_refuses_the_recordings_folder(tmp_path, monkeypatch):
    monkeypatch.delenv(rig.RIG_DIR_ENV, raising=False)
    before = sorted(p.name for p in rig.RIG_DIR.iterdir())
    for target in (rig.RIG_DIR, rig.RIG_DIR / "sub", rig.REPO / "data" / "rig" / ".." / "rig"):
        with pytest.raises(ValueError, match="recordings"):
            rig.make_data(target)
    assert sorted(p.name for p in rig.RIG_DIR.iterdir()) == before
    monkeypatch.setenv(rig.RIG_DIR_ENV, str(tmp_path))
    with pytest.raises(ValueError, match="recordings"):
        rig.make_data(tmp_path)
    monkeypatch.delenv(rig.RIG_DIR_ENV)
    # a real recording with a shipped name is never overwritten
    real = write_log(tmp_path / "cart_position_step_K1_50.csv", _step_header(), _step_columns())
    content = real.read_bytes()
    with pytest.raises(FileExistsError, match="refusing to overwrite"):
        rig.make_data(tmp_path)
    assert real.read_bytes() == content


def test_shipped_logs_are_small_synthetic_and_carry_the_truth():
    total = 0
    for name, kind, inputs, seed in rig.SHIPPED_LOGS:
        path = rig.VIRTUAL_DIR / name
        size = path.stat().st_size
        total += size
        assert size < 1_000_000
        log = read_log(path)
        assert log.synthetic and log.kind == kind and log.header["date"] == "synthetic"
        assert "SYNTHETIC" in log.header["notes"] and log.header["virtual_seed"] == seed
        assert log.true_params == P
        for name_ in rig.KINDS[kind]["columns"]:
            assert getattr(log, name_) is not None
    assert total < 5_000_000


def test_true_params_table1_except_a_lightly_damped_pivot():
    t1 = rig.paper.table1()
    assert P.replace(eps=t1.eps) == t1 and P.eps == 5e-4
    # Table 1's eps: the hanging pendulum does not swing (overdamped), ours does
    _, c = rig.simulate_experiment("pendulum_swing", rig.VIRTUAL_RIG.replace(params=t1), ideal=True, duration=5.0)
    assert np.all(c["theta"] > 0) and pendulum_damping_ratio(t1.J, t1.eps, t1.m, t1.L, t1.g) > 1
    _, c = rig.simulate_experiment("pendulum_swing", ideal=True, duration=5.0)
    assert np.sum(np.diff(np.sign(c["theta"])) != 0) >= 8 and pendulum_damping_ratio(P.J, P.eps, P.m, P.L, P.g) < 0.02


def _downward_zero_crossings(t, y):
    i = np.flatnonzero((y[:-1] > 0) & (y[1:] <= 0))
    return t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])


def test_frictionless_swing_conserves_energy_and_has_the_exact_period():
    from scipy.special import ellipk

    settings = rig.VIRTUAL_RIG.replace(params=P.replace(eps=0.0))
    theta0 = 0.5
    _, cols, s = rig.simulate_experiment("pendulum_swing", settings, ideal=True, release_angle=theta0,
                                         duration=10.0, return_states=True)
    inertia, mgl = P.J + P.m * P.L**2, P.m * P.g * P.L
    energy = 0.5 * inertia * s["theta_dot"] ** 2 + mgl * (1 - np.cos(s["theta"]))
    assert np.max(np.abs(energy / (mgl * (1 - math.cos(theta0))) - 1)) < 1e-9
    np.testing.assert_array_equal(cols["theta"], s["theta"])
    # period of the nonlinear pendulum: 4 sqrt(I/mgL) K(sin^2(theta0/2))
    exact = 4 * math.sqrt(inertia / mgl) * ellipk(math.sin(theta0 / 2) ** 2)
    periods = np.diff(_downward_zero_crossings(s["t"], s["theta"]))
    assert np.max(np.abs(periods / exact - 1)) < 1e-6


def test_damped_small_swing_decays_at_the_viscous_rate():
    _, c = rig.simulate_experiment("pendulum_swing", ideal=True, release_angle=1e-3, duration=20.0)
    inertia, mgl = P.J + P.m * P.L**2, P.m * P.g * P.L
    zeta = P.eps / (2 * math.sqrt(inertia * mgl))
    wd = math.sqrt(mgl / inertia) * math.sqrt(1 - zeta**2)
    t = c["t"]
    # linear damped oscillator released at rest (independent closed form)
    expect = 1e-3 * np.exp(-zeta * wd / math.sqrt(1 - zeta**2) * t) * (
        np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    assert np.max(np.abs(c["theta"] - expect)) < 1e-3 * 2e-5  # sin(θ) ≈ θ to 1e-7 at 1 mrad


@pytest.mark.parametrize("K1", [20.0, 50.0, 100.0])
def test_ideal_position_step_is_the_second_order_response_of_eq32(K1):
    from scipy import signal

    step = 0.08
    _, c = rig.simulate_experiment("cart_position_step", ideal=True, K1=K1, step=step, duration=4.0)
    Km, T = P.G / P.mu, P.M / P.mu  # eq. (31) corrected
    # (32): x/r = K1 Km / (T s^2 + s + K1 Km)
    _, y = signal.step(signal.lti([K1 * Km], [T, 1.0, K1 * Km]), T=c["t"])
    assert np.max(np.abs(c["x"] - step * y)) < 1e-7 * step
    np.testing.assert_allclose(c["v"], K1 * (step - c["x"]), rtol=0, atol=1e-12)


@pytest.mark.parametrize("kind, added", [("cart_constant_voltage", 0.0), ("cart_constant_voltage_added_mass", 3.0)])
def test_ideal_constant_voltage_follows_eq28(kind, added):
    inputs = {"voltage": 1.5, "duration": 1.0, "x_start": -0.3}
    if added:
        inputs["added_mass"] = added
    h, c = rig.simulate_experiment(kind, ideal=True, **inputs)
    tau, kc = (P.M + added) / P.mu, P.G * 1.5 / P.mu
    t = c["t"]
    # velocity K_c (1 - exp(-t/τ)), integrated from rest at x_start
    expect = -0.3 + kc * (t - tau * (1 - np.exp(-t / tau)))
    assert np.max(np.abs(c["x"] - expect)) < 1e-10
    assert np.all(c["v"] == 1.5) and h.get("added_mass_kg", 0.0) == added


def test_limit_switch_and_end_stop():
    settings = rig.VIRTUAL_RIG
    _, c, s = rig.simulate_experiment("cart_constant_voltage", ideal=True, end_stops=True, voltage=5.0,
                                      duration=3.0, return_states=True)
    x = s["x"]
    assert np.max(x) <= settings.rail_half_length_m and np.max(x) > settings.limit_switch_m
    assert s["x_dot"][-1] == 0.0 and x[-1] == settings.rail_half_length_m
    # a slow run: the switch cuts the voltage, the viscous μ stops the cart before the end
    _, _, s = rig.simulate_experiment("cart_constant_voltage", ideal=True, end_stops=True, voltage=0.3,
                                      x_start=0.3, duration=6.0, return_states=True)
    assert settings.limit_switch_m < s["x"][-1] < settings.rail_half_length_m
    assert abs(s["x_dot"][-1]) < 1e-6


def test_dead_zone_and_coulomb_friction():
    # below the dead zone the servo sees nothing
    _, _, s = rig.simulate_experiment("cart_constant_voltage", ideal=True, dead_zone=True, voltage=0.04,
                                      duration=0.5, return_states=True)
    assert np.all(s["x"] == -0.4)
    # above it, the steady velocity is G (v - dz)/μ, and F_c takes off F_c/μ
    r = rig.VIRTUAL_RIG
    _, _, s = rig.simulate_experiment("cart_constant_voltage", ideal=True, dead_zone=True, friction=True,
                                      voltage=1.0, duration=5.0, return_states=True)
    expect = (P.G * (1.0 - r.dead_zone_V) - r.cart_coulomb_N) / P.mu
    assert abs(s["x_dot"][-1] / expect - 1) < 1e-4
    # the position loop stalls short of the reference, within (dz + F_c/G)/K1 (plus the creep
    # of the smoothed Coulomb force)
    K1 = 50.0
    _, _, s = rig.simulate_experiment("cart_position_step", ideal=True, dead_zone=True, friction=True, K1=K1,
                                      duration=4.0, return_states=True)
    err = 0.08 - s["x"][-1]
    band = (r.dead_zone_V + r.cart_coulomb_N / P.G) / K1
    assert 0 < err <= band * 1.001
    assert abs(s["x_dot"][-1]) < 1e-3


def test_noise_and_converters():
    r = rig.VIRTUAL_RIG
    _, c, s = rig.simulate_experiment("cart_position_step", seed=3, noise=True, quantize=False, friction=False,
                                      dead_zone=False, sampled=True, return_states=True)
    resid = c["x"] - s["x"]
    assert abs(np.std(resid) / (r.noise_V * r.x_scale_m_per_V) - 1) < 0.1 and abs(np.mean(resid)) < 2e-5
    _, c = rig.simulate_experiment("cart_position_step", seed=3)
    codes = (c["x"] / r.x_scale_m_per_V - r.adc_low_V) / r.adc.lsb
    assert np.max(np.abs(codes - np.rint(codes))) < 3e-3  # on the A/D grid (logged to 1e-6 m)
    vcodes = (c["v"] - r.dac_low_V) / r.dac.lsb
    assert np.max(np.abs(vcodes - np.rint(vcodes))) < 3e-3
    _, c = rig.simulate_experiment("pendulum_swing", seed=3, duration=2.0)
    codes = (c["theta"] / r.theta_scale_rad_per_V - r.adc_low_V) / r.adc.lsb
    assert np.max(np.abs(codes - np.rint(codes))) < 3e-3


def test_sampled_loop_is_close_to_the_continuous_one():
    _, cont = rig.simulate_experiment("cart_position_step", ideal=True)
    _, samp = rig.simulate_experiment("cart_position_step", ideal=True, sampled=True)
    diff = np.max(np.abs(samp["x"] - cont["x"]))
    assert 0 < diff < 0.01 * 0.08


def test_seeds_and_batches():
    one = rig.simulate_experiment("cart_position_step", seed=5)
    many = rig.simulate_many("cart_position_step", [4, 5, 6])
    assert many[1][0] == one[0]
    # the batch integrates with numpy, the single run with floats: same physics
    np.testing.assert_allclose(many[1][1]["x"], one[1]["x"], atol=1e-6)
    assert not np.array_equal(many[0][1]["x"], many[2][1]["x"])
    again = rig.simulate_experiment("cart_position_step", seed=5)
    assert all(np.array_equal(again[1][k], one[1][k]) for k in one[1])
    swings = rig.simulate_many("pendulum_swing", range(3), duration=1.0)
    assert len({s[1]["theta"].tobytes() for s in swings}) == 3


def test_simulated_logs_round_trip(tmp_path):
    with pytest.raises(ValueError, match="controller_run"):
        rig.simulate_experiment("balancing")
    for kind in rig.EXPERIMENT_INPUTS:
        header, columns = rig.simulate_experiment(kind, ideal=True, duration=0.5)
        log = read_log(write_log(tmp_path / f"{kind}.csv", header, columns))
        assert log.header == header
        for k, v in columns.items():
            assert np.array_equal(getattr(log, k), v)


def test_bad_experiment_inputs():
    with pytest.raises(ValueError, match="unknown input"):
        rig.simulate_experiment("cart_position_step", voltage=2.0)
    with pytest.raises(ValueError, match="kind must be one of"):
        rig.simulate_experiment("swing")
    with pytest.raises(ValueError, match="seeds"):
        rig.simulate_experiment("pendulum_swing", seed=-1)
    with pytest.raises(ValueError, match="duration"):
        rig.simulate_experiment("pendulum_swing", duration=0.0)
    with pytest.raises(ValueError, match="noise"):
        rig.simulate_experiment("pendulum_swing", noise="yes")
    with pytest.raises(ValueError, match="limit_switch_m"):
        rig.VIRTUAL_RIG.replace(limit_switch_m=0.6)
    with pytest.raises(ValueError, match="dead_zone_V"):
        rig.VIRTUAL_RIG.replace(dead_zone_V=-0.1)


def test_scalar_fast_path_agrees_with_hardware():
    from invpend.plant.hardware import dead_zone, friction_force
    from invpend.simulation.plant import Ops

    one, batch = Ops(scalar=True), Ops(scalar=False)
    ws = (-0.3, -1e-4, -3e-5, 0.0, 2e-5, 1e-4, 0.7)
    for w in ws:
        assert 1.5 * one.tanh(w / 1e-4) == pytest.approx(float(friction_force(w, 1.5, 0.0, 1e-4)), abs=1e-15)
    vs = (-1.0, -0.05, -0.01, 0.0, 0.03, 0.05, 0.2)
    for v in vs:
        assert one.dead_zone(v, 0.05) == float(dead_zone(v, 0.05))
    np.testing.assert_array_equal(batch.dead_zone(np.array(vs), 0.05), [one.dead_zone(v, 0.05) for v in vs])
    xs, xds = (-0.6, -0.6, -0.5, 0.0, 0.5, 0.6, 0.6), (-1.0, 1.0, -1.0, 2.0, 1.0, 1.0, -1.0)
    stopped = [one.end_stop(x, xd, 0.5) for x, xd in zip(xs, xds)]
    assert stopped[0] == (-0.5, 0.0) and stopped[1] == (-0.5, 1.0) and stopped[5] == (0.5, 0.0) and stopped[3] == (0.0, 2.0)
    bx, bxd = batch.end_stop(np.array(xs), np.array(xds), 0.5)
    np.testing.assert_array_equal(np.column_stack([bx, bxd]), stopped)


def test_reduced_equations_are_the_limits_of_the_full_nonlinear_plant():
    """The 1-DOF models of the virtual rig against invpend.nonlinear_dynamics (eqs. (1)-(4), (12)):
    a clamped cart is an infinitely heavy one; a removed pendulum is a massless one."""
    from scipy.integrate import solve_ivp

    from invpend import nonlinear_dynamics

    # swing: cart of 1e12 kg at rest, pendulum hanging (θ = π + φ)
    heavy = P.replace(M=1e12)
    _, c = rig.simulate_experiment("pendulum_swing", ideal=True, release_angle=0.4, duration=3.0)
    sol = solve_ivp(lambda t, s: nonlinear_dynamics(s, 0.0, heavy), (0, 3.0), [0, math.pi + 0.4, 0, 0],
                    t_eval=c["t"], rtol=1e-11, atol=1e-13, method="DOP853")
    assert np.max(np.abs(sol.y[1] - math.pi - c["theta"])) < 1e-8
    # cart: pendulum of 1e-12 kg, constant voltage
    light = P.replace(m=1e-12)
    _, c = rig.simulate_experiment("cart_constant_voltage", ideal=True, voltage=2.0, duration=1.0)
    sol = solve_ivp(lambda t, s: nonlinear_dynamics(s, 2.0, light), (0, 1.0), [-0.4, math.pi, 0, 0],
                    t_eval=c["t"], rtol=1e-11, atol=1e-13, method="DOP853")
    assert np.max(np.abs(sol.y[0] - c["x"])) < 1e-8


def test_odd_header_text_round_trips(tmp_path):
    """Colons, '#', commas, non-ASCII and blank notes lines all read back as written."""
    header = _step_header(notes="one: with a colon\n# not a comment\n\nlast ☃", user_größe="a: b # c",
                          **{"user_note#1": "x,y; ü 温度", "user_a b": ":"}, rig="Prüfstand #2: links")
    p = write_log(tmp_path / "odd.csv", header, _step_columns())
    assert read_log(p).header == {**header, "format_version": 1}
    q = write_log(tmp_path / "again.csv", read_log(p).header, _step_columns())
    assert p.read_bytes() == q.read_bytes()


def test_header_text_that_would_not_round_trip_is_refused(tmp_path):
    # the reason: such a line reads back as something else
    text = GOOD.replace("# step_m: 0.08\n", "# step_m: 0.08\n# user_a:b: c\n")
    with pytest.raises(LogFormatError, match=r"line 9, column 9: header key 'user_a:b': a key holds no ':'"):
        read_log(_write_text(tmp_path, text))  # not the key user_a with the value "b: c"
    cols = _step_columns()
    refused = [({"user_a:b": "c"}, "user_a:b"), ({"user_a\nb": "c"}, "user_a"), ({"user_a ": "c"}, "user_a "),
               ({3: "c"}, "keys must be str"), ({"user_x": "a\nb"}, "user_x"), ({"user_x": "a\u2028b"}, "user_x"),
               ({"user_x": "a\x85b"}, "user_x"), ({"rig": " leading"}, "rig"), ({"notes": "a\r\nb"}, "notes"),
               ({"notes": "a\n b"}, "notes")]
    for extra, words in refused:
        with pytest.raises(ValueError, match=re.escape(words)):
            write_log(tmp_path / "refused.csv", {**_step_header(), **extra}, cols)
    assert not (tmp_path / "refused.csv").exists()


def _run_until_rest(cfg, x0=0.0, seconds=6.0):
    """The Python reference on the virtual rig with the pendulum removed; after the guard latches the
    rig goes on (the amplifier powered, holding 0 V) until the cart is at rest. Returns the
    controller, the state when it latched, the largest |x| and whether a limit switch was pressed."""
    from invpend.rig.controller import DigitalController

    plant = rig.SteppedRig(dt=cfg.dt, x0=(x0, 0.0, 0.0, 0.0), pendulum=False, seed=1)
    ctl = DigitalController(cfg)
    at_trip, max_x, pressed = None, 0.0, False
    for _ in range(int(seconds / cfg.dt)):
        xw, tw = plant.read()
        pressed |= plant.limit_switches()
        plant.write(ctl.step(xw, tw, limit=plant.limit_switches()))
        if ctl.stopped and at_trip is None:
            at_trip = plant.state.copy()
        plant.advance()
        max_x = max(max_x, abs(plant.state[0]))
        if at_trip is not None and abs(plant.state[2]) < 1e-4:
            break
    return ctl, at_trip, max_x, pressed


def test_full_voltage_from_the_centre_stops_before_the_limit_switch():
    """The guard trips on the predicted stopping point: full voltage (10 V, the D/A's end) from the
    rail's centre latches 0 V early enough that the powered coast ends inside x_stop, and the
    course's bound of the unpowered coast (coast_s |v| from where it latched) inside the end stops.
    With the prediction off (coast_s tiny) the same run reaches the limit switch: the test can fail."""
    from invpend.rig.controller import ControllerConfig

    r = rig.VIRTUAL_RIG
    for volts in (10.0, -10.0, 4.0):
        cfg = ControllerConfig(gains=(0, 0, 0, 0), dt=0.00366, mode="voltage", voltage=volts)
        ctl, trip, max_x, pressed = _run_until_rest(cfg)
        assert ctl.stopped and not ctl.limit and not pressed
        assert max_x < cfg.x_stop < r.limit_switch_m
        assert abs(trip[0]) + cfg.coast_s * abs(trip[2]) < r.rail_half_length_m  # unpowered bound
    blind = ControllerConfig(gains=(0, 0, 0, 0), dt=0.00366, mode="voltage", voltage=10.0, coast_s=1e-6)
    _, _, max_x, pressed = _run_until_rest(blind)
    assert pressed and max_x > r.limit_switch_m


def test_a_position_step_at_full_voltage_stops_before_the_limit_switch():
    """The position loop with a large step (its command saturates at 10 V): the guard's prediction
    stops the cart inside x_stop."""
    from invpend.rig.controller import ControllerConfig

    cfg = ControllerConfig(gains=(-100.0, 0, 0, 0), dt=0.00366, mode="position", step_m=0.3, step_time_s=0.6)
    ctl, trip, max_x, pressed = _run_until_rest(cfg)
    assert ctl.stopped and not pressed and max_x < cfg.x_stop


def test_a_log_kind_is_one_record_that_the_reader_store_virtual_rig_and_shipped_logs_read(tmp_path, monkeypatch):
    from invpend.rig import logs, store, virtual

    assert virtual.EXPERIMENT_INPUTS == logs.experiment_inputs()
    assert virtual.SHIPPED_LOGS == logs.shipped_logs()
    assert store.VIRTUAL_DEFAULTS == logs.virtual_defaults()
    new = {"columns": ("t", "x", "v"), "keys": ("voltage_V",), "text": "the cart let go after a voltage pulse",
           "inputs": {"voltage": 1.0, "duration": 1.0}, "shipped": (("cart_coast.csv", {"voltage": 1.0}, 9),),
           "default_match": {"voltage_V": 1.0}}
    kinds = {**logs.KINDS, "cart_coast": new}  # one entry more, and each table has the kind
    assert logs.experiment_inputs(kinds)["cart_coast"] == {"voltage": 1.0, "duration": 1.0}
    assert logs.shipped_logs(kinds)[-1] == ("cart_coast.csv", "cart_coast", {"voltage": 1.0}, 9)
    assert logs.shipped_logs(kinds)[:-1] == logs.shipped_logs()
    assert logs.virtual_defaults(kinds)["cart_coast"] == {"voltage_V": 1.0}
    header = _step_header(kind="cart_coast", voltage_V=1.0)
    del header["K1_V_per_m"], header["step_m"]
    with pytest.raises(LogFormatError, match="kind must be one of"):
        write_log(tmp_path / "a.csv", header, _step_columns())
    monkeypatch.setitem(logs.KINDS, "cart_coast", new)  # the reader and the store check against the record
    assert read_log(write_log(tmp_path / "a.csv", header, _step_columns())).kind == "cart_coast"
    assert rig.list_logs("cart_coast", tmp_path) == [tmp_path / "a.csv"]
    with pytest.raises(LogFormatError, match="voltage_V"):  # the record's keys are required
        write_log(tmp_path / "b.csv", {k: v for k, v in header.items() if k != "voltage_V"}, _step_columns())


def test_the_virtual_rig_refuses_a_plant_too_stiff_for_its_step():
    """ε = 1000 kg m²/s and μ = 1e6 N s/m (a Table 1 perturbed by a referee): the hanging pendulum's fastest mode,
    2.75e5 1/s, makes the rig's 0.5-ms RK4 steps blow up (a math domain error from sin(inf) before); refused naming
    max_step_s in the swing, the cart's paths (5.8e4 1/s) and the stepped rig. The shipped rig's settings pass."""
    from invpend.plant.numerics import UnstableStep

    stiff = rig.VIRTUAL_RIG.replace(params=rig.TRUE_PARAMS.replace(eps=1e3, mu=1e6))
    with pytest.raises(UnstableStep, match="^max_step_s: RK4 steps of .* rate of 2.7.e\\+05 1/s"):
        rig.simulate_experiment("pendulum_swing", stiff, duration=1.0)
    with pytest.raises(UnstableStep, match="^max_step_s: "):
        rig.simulate_experiment("cart_constant_voltage", stiff)
    with pytest.raises(UnstableStep, match="^max_step_s: "):
        rig.SteppedRig(stiff)
    header, columns = rig.simulate_experiment("pendulum_swing", rig.VIRTUAL_RIG, duration=1.0)
    assert np.isfinite(columns["theta"]).all()
    rig.SteppedRig(rig.VIRTUAL_RIG)
