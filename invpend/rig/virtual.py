"""The virtual rig: a SYNTHETIC stand-in for the paper's rig that writes logs of the course's format.
:data:`VIRTUAL_RIG` (a :class:`VirtualRig`) is a SYNTHETIC stand-in for the paper's rig
(sections 2, 5 and 7): the nonlinear plant with Coulomb and viscous friction on cart and pivot,
the servo's dead zone, sensor noise, 12-bit A/D of the two potentiometers and 12-bit D/A of the
motor voltage, a sampling period and rail end stops. :func:`simulate_experiment` runs one
experiment; :func:`make_data` (``python -m invpend make-data``) writes the shipped logs under
``data/virtual_rig/``, byte-identical on every run. Everything it writes says ``synthetic: true``
and carries the true parameters in its header.

True parameters (:data:`TRUE_PARAMS`): m, L, J of Table 1 for the pendulum and M, μ, G of
Table 1 for the cart (with K1 = 50 they give ζ = 0.21, the value printed in Table 1, when K_m is
read as G/μ), but a lightly damped pivot, ε = 5e-4 kg m^2/s instead of Table 1's 0.049. Reason:
the hanging pendulum (J + m L^2) φ'' + ε φ' + m g L φ = 0 has the damping ratio
ζ_p = ε / (2 sqrt((J + m L^2) m g L)); Table 1's values give ζ_p = 1.10 (see
:func:`invpend.analysis.estimation.pendulum_damping_ratio`): an overdamped pendulum that does not swing at all, so neither its
period (27) nor "the decay of the amplitude" (section 5 (b)) could have been measured. With
ε = 5e-4, ζ_p = 0.011: the amplitude falls to about a quarter in 20 s, which is what a pendulum on
a ball-bearing potentiometer shaft does.

The physics of each experiment (details in :func:`simulate_experiment`):

- swing, cart clamped (x'' = 0 in (2)-(4)): (J + m L^2) φ'' + ε φ' + T_c tanh(φ'/s_p) + m g L sin φ = 0,
  φ = θ - π the angle from the hanging position;
- cart, pendulum removed (m = 0, so H = 0 in (12)): (M + M*) x'' + μ x' + F_c tanh(x'/s_c) = G dz(v),
  with v constant (eq. (28)) or v = K1 (r - x) sampled with zero-order hold (fig. 4, eq. (32));
  dz the servo's dead zone, the limit switches cut the outward voltage, the end stops stop the
  cart dead. These are the limits M -> inf and m -> 0 of :func:`invpend.nonlinear_dynamics`
  (tests/test_rig.py checks it).

Coulomb friction is smoothed as in :func:`invpend.plant.hardware.friction_force`: F_c tanh(ẋ/s_c) with
s_c = 1e-4 m/s (F_c = 1 N), T_c tanh(φ̇/s_p) with s_p = 1e-3 rad/s (T_c = 2e-5 N m); a force below
F_c then lets the cart creep at s_c artanh(F/F_c) instead of sticking (< 0.3 mm/s unless F is within
0.5 % of F_c). Integration: fixed-step RK4, 4 steps of 0.5 ms in each 2 ms sample. Sensor noise
2 mV rms at the A/D input (0.2 mm, 1.05 mrad), 12-bit A/D and D/A over ±10 V, servo dead zone
±0.05 V, limit switches at ±0.45 m, end stops at ±0.5 m: the fields of :class:`VirtualRig`.
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from invpend.plant import paper
from invpend.base.checks import real_vector as _real_vector
from invpend.plant.model import MassMatrixForm, dynamics_kernel, fastest_rate, pendulum_damping_ratio, period_from_inertia
from invpend.plant.numerics import require_stable_step, rk4_step, rk4_stepper
from invpend.plant.hardware import Converter
from invpend.plant.params import PendulumParams
from invpend.plant.params import require_params
from invpend.simulation.plant import Ops
from invpend.rig.logs import FORMAT_VERSION, format_log, write_log
from invpend.rig.logs import experiment_inputs, shipped_logs
from invpend.rig.store import RIG_DIR, _check_kind
from invpend.base.resources import recordings_dir
from invpend.base.files import check_targets, prepare_dir, record
from invpend.rig.controller import ControllerConfig, DigitalController, check_loop, time_decimals

#: The virtual rig's true parameters: Table 1 for m, L, J, M, μ, G (read from invpend.plant.paper),
#: but ε = 5e-4 kg m^2/s (Table 1's 0.049 makes the hanging pendulum overdamped; module docstring).
TRUE_PARAMS: PendulumParams = paper.table1().replace(eps=5e-4)


@dataclasses.dataclass(frozen=True)
class VirtualRig:
    """Everything the virtual rig does, in one frozen record (SI units; see the module docstring).

    Attributes
    ----------
    params : PendulumParams
        The true plant: pendulum m, L, J, viscous pivot friction ε; cart M, viscous μ and G of
        eq. (12) (pendulum removed: m = 0 in the cart's equation, H = 0).
    cart_coulomb_N : float
        Coulomb friction of the cart, F_c tanh(ẋ / cart_smoothing_m_per_s) [N].
    pivot_coulomb_Nm : float
        Coulomb friction of the pivot, T_c tanh(φ̇ / pivot_smoothing_rad_per_s) [N m]
        (a low-torque potentiometer on the pivot shaft: 2e-5 N m ≈ 0.2 gf cm).
    cart_smoothing_m_per_s, pivot_smoothing_rad_per_s : float
        Velocities below which the Coulomb force fades out (tanh regularisation of sign,
        :func:`invpend.plant.hardware.friction_force`); small enough that the cart's creep under a
        force below F_c stays below 0.1 mm/s for most of the band.
    dead_zone_V : float
        Half-width of the servo's dead zone [V]: the servo sees dead_zone(v) (section 7).
    noise_V : float
        rms Gaussian noise added to each potentiometer voltage at the A/D input [V].
    x_scale_m_per_V, theta_scale_rad_per_V : float
        Potentiometer scales: 0.1 m/V (±0.5 m of rail over ±5 V) and 300° over 10 V.
    adc_bits, adc_low_V, adc_high_V : int, float, float
        The A/D converter of both channels: 12 bits over ±10 V (section 2), rounding,
        :class:`invpend.plant.hardware.Converter` (lsb 4.88 mV: 0.49 mm and 2.56 mrad).
    dac_bits, dac_low_V, dac_high_V : int, float, float
        The D/A converter of the motor voltage: 12 bits over ±10 V; it clips outside.
    sampling_period_s : float
        Logging period and period of the sampled position loop [s]: 2 ms (the paper's
        control loop ran at 3.66 ms, section 7; a logger can be faster).
    max_step_s : float
        Largest fixed RK4 step inside one sample [s] (the sample is split into equal steps).
    rail_half_length_m : float
        The end stops are at ±rail_half_length_m: the cart stops dead against them
        (position clamped, outward velocity set to 0: a fully inelastic stop).
    limit_switch_m : float
        Beyond ±limit_switch_m the limit switch cuts the motor voltage in the outward
        direction (section 2); the voltage back towards the centre still acts.
    log_decimals : int
        With the converters on, logged values are rounded to this many decimals
        (1e-6 m, rad, V: far below one converter step, so nothing is lost).
    """

    params: PendulumParams = TRUE_PARAMS
    cart_coulomb_N: float = 1.0
    pivot_coulomb_Nm: float = 2e-5
    cart_smoothing_m_per_s: float = 1e-4
    pivot_smoothing_rad_per_s: float = 1e-3
    dead_zone_V: float = 0.05
    noise_V: float = 0.002
    x_scale_m_per_V: float = 0.1
    theta_scale_rad_per_V: float = math.radians(300.0) / 10.0
    adc_bits: int = 12
    adc_low_V: float = -10.0
    adc_high_V: float = 10.0
    dac_bits: int = 12
    dac_low_V: float = -10.0
    dac_high_V: float = 10.0
    sampling_period_s: float = 0.002
    max_step_s: float = 0.0005
    rail_half_length_m: float = 0.5
    limit_switch_m: float = 0.45
    log_decimals: int = 6

    def __post_init__(self):
        require_params(self.params)
        for f in dataclasses.fields(self):
            if f.name == "params":
                continue
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"{f.name} must be a finite number, got {value!r}")
        for name in ("cart_coulomb_N", "pivot_coulomb_Nm", "dead_zone_V", "noise_V"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be non-negative, got {getattr(self, name)!r}")
        for name in ("cart_smoothing_m_per_s", "pivot_smoothing_rad_per_s", "x_scale_m_per_V",
                     "theta_scale_rad_per_V", "sampling_period_s", "max_step_s", "rail_half_length_m",
                     "limit_switch_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        if self.limit_switch_m > self.rail_half_length_m:
            raise ValueError(f"limit_switch_m must not exceed rail_half_length_m, got {self.limit_switch_m!r} "
                             f"> {self.rail_half_length_m!r}")
        self.adc, self.dac  # validates the converter settings

    @property
    def adc(self) -> Converter:
        """The A/D converter of both potentiometers."""
        return Converter(self.adc_low_V, self.adc_high_V, int(self.adc_bits))

    @property
    def dac(self) -> Converter:
        """The D/A converter of the motor voltage."""
        return Converter(self.dac_low_V, self.dac_high_V, int(self.dac_bits))

    def replace(self, **changes) -> "VirtualRig":
        """A copy with some settings changed (validated again).

        ``changes`` are field names and new values, e.g. ``replace(noise_V=0.0)``.
        """
        return dataclasses.replace(self, **changes)


#: The shipped virtual rig.
VIRTUAL_RIG = VirtualRig()

#: The inputs of each experiment and their defaults (the records of :data:`invpend.rig.KINDS`).
EXPERIMENT_INPUTS = experiment_inputs()

_FLAGS = ("noise", "quantize", "friction", "dead_zone", "sampled", "end_stops")


#: The elementary functions of the plant on floats, for one run (the simulated loop's).
_ONE = Ops(scalar=True)

#: One RK4 step of a two-component system, ``_rk4_pair(f, (y0, y1), h)`` with ``f((y0, y1)) -> (y0', y1')``:
#: :func:`invpend.plant.numerics.rk4_step` bound once for the loops below, which take many steps.
_rk4_pair = rk4_stepper(2)


def _substeps(dt, max_step, rate) -> int:
    """The number of equal RK4 steps per sample of period ``dt``, none longer than ``max_step``; UnstableStep
    naming max_step_s when those steps are too long for the plant's fastest mode, of ``rate`` [1/s]."""
    n = max(1, math.ceil(dt / max_step - 1e-9))
    require_stable_step(dt / n, rate, "max_step_s")
    return n


def _rate(a2, a1, a0) -> float:
    """The fastest mode [1/s] of a2 y'' + a1 y' + a0 y = 0: the largest |root|."""
    return float(np.max(np.abs(np.roots([a2, a1, a0]))))


def _swing_path(rig: VirtualRig, flags, inputs, n_samples):
    """Pendulum with the cart clamped (x'' = 0): eq. (2) with (3)-(4) reduces to
    (J + m L^2) φ'' = -m g L sin φ - ε φ' - T_c tanh(φ'/s), φ = θ - π from the hanging position."""
    p = rig.params
    inertia, mgl, eps = p.inertia_pivot, p.m * p.g * p.L, p.eps
    tc = rig.pivot_coulomb_Nm if flags["friction"] else 0.0
    s = rig.pivot_smoothing_rad_per_s
    sin, tanh = _ONE.sin, _ONE.tanh  # looked up once: f runs four times per RK4 step

    def f(y):
        phi, w = y
        torque = -mgl * sin(phi) - eps * w
        if tc:
            torque -= tc * tanh(w / s)  # the Coulomb part of invpend.plant.hardware.friction_force
        return w, torque / inertia

    nsub = _substeps(rig.sampling_period_s, rig.max_step_s, _rate(inertia, eps, mgl))
    h = rig.sampling_period_s / nsub
    phi, w = float(inputs["release_angle"]), 0.0
    out_phi = np.empty(n_samples)
    out_w = np.empty(n_samples)
    for k in range(n_samples):
        out_phi[k], out_w[k] = phi, w
        for _ in range(nsub):
            phi, w = _rk4_pair(f, (phi, w), h)
    return out_phi, out_w


def _cart_paths(rig: VirtualRig, kind, flags, inputs, n_samples, x_noise_m):
    """Cart with the pendulum removed (m = 0, so H = 0 in eq. (12)):
    (M + M*) x'' = G v_s - μ x' - F_c tanh(x'/s), v_s the voltage the servo sees.

    ``x_noise_m`` has shape (n_runs, n_samples): the sensor noise of each run in metres (it only
    matters for the sampled position loop, whose input is the measured x). Returns the true x,
    x' and the logged voltage, each (n_runs, n_samples).
    """
    p = rig.params
    mass = p.M + float(inputs.get("added_mass", 0.0))
    G, mu = p.G, p.mu
    fc = rig.cart_coulomb_N if flags["friction"] else 0.0
    s = rig.cart_smoothing_m_per_s
    dz = rig.dead_zone_V if flags["dead_zone"] else 0.0
    ends = flags["end_stops"]
    xs, xe = rig.limit_switch_m, rig.rail_half_length_m
    closed = kind == "cart_position_step"
    sampled = flags["sampled"]
    quantize = flags["quantize"]
    n_runs = x_noise_m.shape[0]
    ns = Ops(scalar=n_runs == 1)
    if closed:
        K1, r = float(inputs["K1"]), float(inputs["r0"]) + float(inputs["step"])
        x0 = float(inputs["r0"])
    else:
        v_const = float(inputs["voltage"])
        x0 = float(inputs["x_start"])
        if quantize:
            v_const = float(rig.dac(v_const))

    def servo(v):  # the servo's dead zone
        return ns.dead_zone(v, dz) if dz else v

    def make_rhs(v_held):
        def f(y):
            x, xd = y
            v = servo(K1 * (r - x)) if (closed and not sampled) else v_held
            if ends:
                cut = ((x >= xs) & (v > 0)) | ((x <= -xs) & (v < 0))
                v = v - v * cut
            force = G * v - mu * xd
            if fc:
                force = force - fc * ns.tanh(xd / s)  # the Coulomb part of invpend.plant.hardware.friction_force
            return xd, force / mass
        return f

    stiffness = G * K1 if closed and not sampled else 0.0  # the continuous position loop's spring [N/m]
    nsub = _substeps(rig.sampling_period_s, rig.max_step_s, _rate(mass, mu, stiffness))
    h = rig.sampling_period_s / nsub
    xs_out = np.empty((n_runs, n_samples))
    xd_out = np.empty((n_runs, n_samples))
    v_out = np.empty((n_runs, n_samples))
    if n_runs == 1:
        x, xd = x0, 0.0
        noise_row = x_noise_m[0]
    else:
        x, xd = np.full(n_runs, x0), np.zeros(n_runs)
    f_open = None if closed else make_rhs(servo(v_const))
    converters = (rig.adc, rig.dac) if quantize else (None, None)  # built once, not every sample
    for k in range(n_samples):
        xs_out[:, k], xd_out[:, k] = x, xd
        if closed and sampled:
            v = _sampled_position_command(rig.x_scale_m_per_V, *converters, K1, r,
                                          x + (noise_row[k] if n_runs == 1 else x_noise_m[:, k]), n_runs == 1)
            v_out[:, k] = v
            f = make_rhs(servo(v))
        elif closed:
            v_out[:, k] = K1 * (r - x)
            f = make_rhs(None)
        else:
            v_out[:, k] = v_const
            f = f_open
        for _ in range(nsub):
            x, xd = _rk4_pair(f, (x, xd), h)
            if ends:
                x, xd = ns.end_stop(x, xd, xe)
    return xs_out, xd_out, v_out


def _sampled_position_command(scale, adc, dac, K1, r, measured, scalar):
    """The sampled position loop's command v = K1 (r - x_measured), through the A/D and D/A
    (the rig's converters, or None for none; ``scale`` [m/V] of the position sensor), a float
    for one run (``scalar``), else an array."""
    if adc is not None:
        measured = float(adc(measured / scale)) * scale if scalar else adc(measured / scale) * scale
    v = K1 * (r - measured)
    if dac is not None:
        v = float(dac(v)) if scalar else dac(v)
    return v


def _resolve_flags(ideal, flags):
    if not isinstance(ideal, bool):
        raise ValueError(f"ideal must be True or False, got {ideal!r}")
    out = {}
    for name in _FLAGS:
        value = flags[name]
        if value is None:
            value = not ideal
        if not isinstance(value, (bool, np.bool_)):
            raise ValueError(f"{name} must be True, False or None, got {value!r}")
        out[name] = bool(value)
    return out


def _resolve_inputs(kind, inputs):
    allowed = EXPERIMENT_INPUTS[kind]
    unknown = sorted(set(inputs) - set(allowed))
    if unknown:
        raise ValueError(f"unknown input(s) {unknown} for kind {kind!r}; the inputs are {sorted(allowed)}")
    out = dict(allowed)
    for name, value in inputs.items():
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                or not math.isfinite(value):
            raise ValueError(f"{name} must be a finite number, got {value!r}")
        out[name] = float(value)
    if not out["duration"] > 0:
        raise ValueError(f"duration must be positive, got {out['duration']!r}")
    if out.get("added_mass", 0.0) < 0:
        raise ValueError(f"added_mass must be non-negative, got {out['added_mass']!r}")
    return out


def _log_round(values, decimals):
    return np.array([round(v, decimals) for v in values.tolist()], dtype=float)


def simulate_many(kind, seeds, settings: VirtualRig = VIRTUAL_RIG, *, ideal=False, noise=None, quantize=None,
                  friction=None, dead_zone=None, sampled=None, end_stops=None, return_states=False, **inputs):
    """Run one experiment of section 5 on the virtual rig once per seed (SYNTHETIC data).

    The same as :func:`simulate_experiment` for each seed of ``seeds``; the runs share one
    integration where the physics does not depend on the noise (the swing, the constant
    voltage, and the position loop when it is continuous or noise-free) and are integrated as
    a numpy batch otherwise (the sampled position loop feeds the noisy x back), so a Monte-Carlo
    study over many seeds costs about as much as one run.

    ``kind``, ``settings``, ``ideal``, ``noise``, ``quantize``, ``friction``, ``dead_zone``, ``sampled``,
    ``end_stops``, ``return_states`` and ``inputs`` are those of :func:`simulate_experiment`; ``seeds`` its
    ``seed``, one a run.

    Returns
    -------
    list of (header, columns) or of (header, columns, states)
        One per seed, in the order of ``seeds``.
    """
    _check_kind(kind)
    if kind not in EXPERIMENT_INPUTS:
        raise ValueError(f"kind {kind!r} is a controller's run: use invpend.rig.controller_run(config, duration)")
    if not isinstance(settings, VirtualRig):
        raise ValueError(f"settings must be a VirtualRig, got {type(settings).__name__}")
    seeds = [seeds] if isinstance(seeds, (int, np.integer)) else list(seeds)
    if not seeds:
        raise ValueError("seeds must be a non-empty sequence of non-negative integers")
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0:
            raise ValueError(f"seeds must be non-negative integers, got {s!r}")
    flags = _resolve_flags(ideal, dict(noise=noise, quantize=quantize, friction=friction, dead_zone=dead_zone,
                                       sampled=sampled, end_stops=end_stops))
    inputs = _resolve_inputs(kind, inputs)
    rig = settings
    dt = rig.sampling_period_s
    n = int(round(inputs["duration"] / dt)) + 1
    t = np.array([round(k * dt, 9) for k in range(n)], dtype=float)
    swing = kind == "pendulum_swing"
    scale = rig.theta_scale_rad_per_V if swing else rig.x_scale_m_per_V
    noise_v = np.zeros((len(seeds), n))
    if flags["noise"]:
        for i, s in enumerate(seeds):
            noise_v[i] = np.random.default_rng(int(s)).normal(0.0, rig.noise_V, n)

    if swing:
        phi, w = _swing_path(rig, flags, inputs, n)
        true_pos, true_vel = np.broadcast_to(phi, (len(seeds), n)), np.broadcast_to(w, (len(seeds), n))
        v_log = None
    else:
        feedback = kind == "cart_position_step" and flags["sampled"] and flags["noise"]
        if feedback:
            true_pos, true_vel, v_log = _cart_paths(rig, kind, flags, inputs, n, noise_v * scale)
        else:
            x1, xd1, v1 = _cart_paths(rig, kind, flags, inputs, n, np.zeros((1, n)))
            true_pos, true_vel, v_log = (np.broadcast_to(a, (len(seeds), n)) for a in (x1, xd1, v1))

    if flags["quantize"]:
        measured = rig.adc(true_pos / scale + noise_v) * scale
    else:
        measured = true_pos + noise_v * scale

    results = []
    for i, seed in enumerate(seeds):
        header = _virtual_header(kind, rig, flags, inputs, int(seed))
        meas = measured[i]
        v = None if v_log is None else v_log[i]
        if flags["quantize"]:
            meas = _log_round(meas, rig.log_decimals)
            v = None if v is None else _log_round(v, rig.log_decimals)
        else:
            meas = np.array(meas, dtype=float)
            v = None if v is None else np.array(v, dtype=float)
        columns = {"t": t.copy(), "theta": meas} if swing else {"t": t.copy(), "x": meas, "v": v}
        if return_states:
            names = ("theta", "theta_dot") if swing else ("x", "x_dot")
            states = {"t": t.copy(), names[0]: np.array(true_pos[i]), names[1]: np.array(true_vel[i])}
            results.append((header, columns, states))
        else:
            results.append((header, columns))
    return results


def simulate_experiment(kind, settings: VirtualRig = VIRTUAL_RIG, *, seed=0, ideal=False, noise=None,
                        quantize=None, friction=None, dead_zone=None, sampled=None, end_stops=None,
                        return_states=False, **inputs):
    """Run one experiment of section 5 on the virtual rig (SYNTHETIC data), as a log would hold it.

    The physics (module docstring and :class:`VirtualRig`):

    - ``pendulum_swing``: cart clamped, x'' = 0, so eqs. (2)-(4) reduce to
      (J + m L^2) φ'' + ε φ' + T_c tanh(φ'/s_p) + m g L sin φ = 0 with φ = θ - π measured from
      the hanging position (same sense as θ); released at rest from ``release_angle``.
      Logged: t, theta = φ (``theta_zero: hanging``).
    - ``cart_constant_voltage`` (and ``_added_mass``): pendulum removed, m = 0 so H = 0 in
      eq. (12): (M + M*) x'' + μ x' + F_c tanh(x'/s_c) = G dz(v), v = ``voltage`` through the
      D/A from t = 0, the cart at rest at ``x_start``; dz is the servo's dead zone. This is the
      experiment of eq. (28) (velocity K_c (1 - exp(-t/τ)), K_c = G v/μ, τ = (M + M*)/μ without
      friction and dead zone) and eq. (29). Logged: t, x, v.
    - ``cart_position_step``: the same cart in the loop of fig. 4, v = K1 (r - x_measured),
      r = r0 + step from t = 0, the cart at rest at r0. Sampled: every sampling period the
      program reads x through the A/D, writes v through the D/A and holds it (zero-order hold);
      continuous (``sampled=False``): v = K1 (r - x(t)) inside the integration, which gives
      exactly eq. (32) with K_m = G/μ, T = M/μ when friction and dead zone are off. Logged:
      t, x, v (the voltage written to the D/A).

    In all: the limit switches cut the outward voltage beyond ±limit_switch_m, the end stops
    stop the cart dead at ±rail_half_length_m; the potentiometer voltage gets Gaussian noise of
    ``noise_V`` rms (seeded ``numpy.random.default_rng(seed)``) and is read by the 12-bit A/D;
    integration by fixed-step RK4 with ceil(sampling_period / max_step) steps per sample.

    Parameters
    ----------
    kind : str
        One of :data:`KINDS`.
    settings : VirtualRig, optional
        The rig (default :data:`VIRTUAL_RIG`); change parameters with
        ``VIRTUAL_RIG.replace(params=...)``.
    seed : int, optional
        Seed of the sensor noise.
    ideal : bool, optional
        If True, every non-ideal part defaults to off (no noise, no converters, no Coulomb
        friction, no dead zone, continuous loop, no end stops): the clean data of the linear
        models (28), (32) and of the pendulum with viscous damping only.
    noise, quantize, friction, dead_zone, sampled, end_stops : bool or None, optional
        Switch one part on or off; None follows ``ideal``. ``friction`` is the Coulomb part
        only (the viscous μ and ε are part of the plant; set them in ``settings.params``).
    return_states : bool, optional
        Also return the true states at the sample times.
    **inputs
        The experiment's inputs (defaults in :data:`EXPERIMENT_INPUTS`):
        pendulum_swing: ``release_angle`` [rad], ``duration`` [s];
        cart_constant_voltage: ``voltage`` [V], ``x_start`` [m], ``duration``;
        cart_constant_voltage_added_mass: also ``added_mass`` (M*) [kg];
        cart_position_step: ``K1`` [V/m], ``step`` [m], ``r0`` [m], ``duration``.

    Returns
    -------
    header : dict
        A complete log header (``synthetic: true``, the true parameters, the settings and flags).
    columns : dict
        'theta' or 'x', 'v', with 't': what :func:`write_log` takes.
    states : dict, only with ``return_states``
        't' and the true 'theta', 'theta_dot' (swing) or 'x', 'x_dot' (cart).

    Raises
    ------
    ValueError
        For an unknown kind or input, or a value out of range.
    """
    return simulate_many(kind, [seed], settings, ideal=ideal, noise=noise, quantize=quantize, friction=friction,
                         dead_zone=dead_zone, sampled=sampled, end_stops=end_stops, return_states=return_states,
                         **inputs)[0]


_KIND_NOTES = {
    "pendulum_swing": "cart clamped; pendulum released at rest from release_angle_rad; theta from the hanging position",
    "cart_constant_voltage": "pendulum removed; constant voltage_V from t = 0, cart at rest at x_start_m",
    "cart_constant_voltage_added_mass": "pendulum removed; known mass added_mass_kg on the cart; constant voltage_V "
                                        "from t = 0, cart at rest at x_start_m",
    "cart_position_step": "pendulum removed; position loop v = K1 (r - x) (fig. 4); r steps from r0_m to "
                          "r0_m + step_m at t = 0, cart at rest at r0_m",
}


def _virtual_header(kind, rig: VirtualRig, flags, inputs, seed):
    p = rig.params
    h = {
        "format_version": FORMAT_VERSION,
        "kind": kind,
        "date": "synthetic",
        "synthetic": True,
        "sampling_period_s": rig.sampling_period_s,
        "rig": "invpend virtual rig (invpend.rig.VIRTUAL_RIG)",
        "notes": "SYNTHETIC DATA from the invpend virtual rig, not a measurement.\n"
                 + _KIND_NOTES[kind] + ".\n"
                 "True parameters in the true_* keys; regenerate with: python -m invpend make-data",
        "adc_bits": int(rig.adc_bits), "adc_low_V": rig.adc_low_V, "adc_high_V": rig.adc_high_V,
        "dac_bits": int(rig.dac_bits), "dac_low_V": rig.dac_low_V, "dac_high_V": rig.dac_high_V,
        "rail_half_length_m": rig.rail_half_length_m, "limit_switch_m": rig.limit_switch_m,
    }
    if kind == "pendulum_swing":
        h.update(theta_scale_rad_per_V=rig.theta_scale_rad_per_V, theta_zero="hanging",
                 release_angle_rad=inputs["release_angle"], m_kg=p.m, L_m=p.L)
    else:
        h["x_scale_m_per_V"] = rig.x_scale_m_per_V
    if kind.startswith("cart_constant_voltage"):
        h.update(voltage_V=inputs["voltage"], x_start_m=inputs["x_start"])
    if kind == "cart_constant_voltage_added_mass":
        h["added_mass_kg"] = inputs["added_mass"]
    if kind == "cart_position_step":
        h.update(K1_V_per_m=inputs["K1"], step_m=inputs["step"], r0_m=inputs["r0"], step_time_s=0.0)
    h.update(true_m=p.m, true_L=p.L, true_J=p.J, true_eps=p.eps, true_M=p.M, true_mu=p.mu, true_G=p.G, true_g=p.g,
             true_cart_coulomb_N=rig.cart_coulomb_N, true_pivot_coulomb_Nm=rig.pivot_coulomb_Nm,
             true_dead_zone_V=rig.dead_zone_V, virtual_cart_smoothing_m_per_s=rig.cart_smoothing_m_per_s,
             virtual_pivot_smoothing_rad_per_s=rig.pivot_smoothing_rad_per_s, virtual_noise_V=rig.noise_V,
             virtual_seed=seed, virtual_max_step_s=rig.max_step_s)
    h.update({f"virtual_{name}": flags[name] for name in _FLAGS})
    return h


# ----------------------------------------------------------------------------------------------
# The shipped logs
# ----------------------------------------------------------------------------------------------

#: The logs :func:`make_data` writes: file name, kind, inputs, seed (the records of :data:`invpend.rig.KINDS`).
SHIPPED_LOGS = shipped_logs()

#: The balancing logs :func:`make_data` writes: file name, Table 2 case, initial tilt [rad], duration [s],
#: seed, tap (time [s], added angular velocity [rad/s]); the exported controller's Python reference
#: at the paper's sampling period (:func:`controller_run`).
SHIPPED_CONTROLLER_LOGS = (
    ("balancing_table2_case2.csv", 2, 0.03, 6.0, 501, (3.0, 0.3)),
)

_README_MARK = "# data/virtual_rig: SYNTHETIC logs of the invpend virtual rig"


def _inside(path: Path, folder: Path) -> bool:
    path, folder = path.resolve(), folder.resolve()
    return path == folder or folder in path.parents


def _fmt(x) -> str:
    return f"{x:.6g}"


def _readme(rig: VirtualRig, rows) -> str:
    p = rig.params
    km, T = p.G / p.mu, p.M / p.mu
    lines = [
        _README_MARK,
        "",
        "Everything in this folder is SYNTHETIC: written by `invpend.rig.make_data`",
        "(`python -m invpend make-data`) from the virtual rig `invpend.rig.VIRTUAL_RIG`, seeded, byte-identical",
        "on every run. Each file's header says `synthetic: true` and carries the true parameters",
        "(`true_*`) and settings (`virtual_*`). The format is documented in `data/rig/README.md`.",
        "Do not edit these files by hand; change `invpend/rig/virtual.py` and regenerate.",
        "",
        "## Files",
        "",
        "| file | kind | inputs | seed | rows |",
        "|---|---|---|---|---|",
    ]
    for name, kind, inputs, seed, n in rows:
        text = ", ".join(f"{k} = {_fmt(v)}" for k, v in inputs.items())
        lines.append(f"| `{name}` | `{kind}` | {text} | {seed} | {n} |")
    lines += [
        "",
        "## True parameters (`invpend.rig.TRUE_PARAMS`)",
        "",
        "Table 1 for m, L, J, M, μ, G; ε chosen lightly damped (Table 1's ε makes the hanging pendulum",
        "overdamped; see `data/rig/README.md`).",
        "",
        "| parameter | value |",
        "|---|---|",
    ]
    for key, unit in (("m", "kg"), ("L", "m"), ("J", "kg m²"), ("eps", "kg m²/s"), ("M", "kg"), ("mu", "kg/s"),
                      ("G", "N/V"), ("g", "m/s²")):
        lines.append(f"| {key} | {_fmt(getattr(p, key))} {unit} |")
    lines += [
        "",
        "Derived from them (no friction, no dead zone, continuous loop):",
        "",
        f"- hanging pendulum: damping ratio ζ_p = {_fmt(pendulum_damping_ratio(p.J, p.eps, p.m, p.L, p.g))} "
        f"(Table 1's ε would give {_fmt(pendulum_damping_ratio(p.J, paper.table1_value('eps'), p.m, p.L, p.g))}), "
        f"small-angle period 2π √((J + mL²)/(mgL)) = {_fmt(period_from_inertia(p.J, p.m, p.L, p.g))} s;",
        f"- cart, eq. (31) corrected: K_m = G/μ = {_fmt(km)} m/(V s), T = M/μ = {_fmt(T)} s;",
    ]
    for K1 in sorted({inputs["K1"] for _, kind, inputs, _, _ in rows if kind == "cart_position_step"}):
        wn = math.sqrt(K1 * km / T)
        z = 1.0 / (2.0 * T * wn)
        lines.append(f"- position loop K1 = {_fmt(K1)} V/m, eq. (33): ω_n = {_fmt(wn)} rad/s, ζ = {_fmt(z)};")
    masses = sorted({inputs.get("added_mass", 0.0) for _, kind, inputs, _, _ in rows if kind.startswith("cart_const")})
    for m_add in masses:
        lines.append(f"- constant voltage with M* = {_fmt(m_add)} kg, eq. (28): τ = (M + M*)/μ = {_fmt((p.M + m_add) / p.mu)} s, "
                     f"K_c = G v/μ = {_fmt(km)} m/s per volt;")
    lines += [
        "",
        "## Settings (`invpend.rig.VIRTUAL_RIG`)",
        "",
        "| setting | value |",
        "|---|---|",
    ]
    for f in dataclasses.fields(rig):
        if f.name != "params":
            lines.append(f"| `{f.name}` | {_fmt(getattr(rig, f.name))} |")
    lines += [
        "",
        "With the non-ideal parts on, the recorded responses differ from the linear models (28) and (32):",
        "the Coulomb friction and the dead zone stop the cart short of the reference in the position loop",
        "((dead_zone_V + cart_coulomb_N/G)/K1 at most) and shift K_c; the pivot's Coulomb torque adds a",
        "linear part to the exponential decay of the swing; the converters quantise x to 0.49 mm and θ to",
        "2.56 mrad. Estimates from these files carry those effects, as they would on a real rig.",
        "",
    ]
    return "\n".join(lines)


def make_data(out_dir=None, settings: VirtualRig = VIRTUAL_RIG, force: bool = False) -> list[Path]:
    """Write the virtual rig's logs of every experiment of section 5 (SYNTHETIC, seeded).

    Writes the files of :data:`SHIPPED_LOGS` and an index ``README.md`` into ``out_dir``:
    (i) the free swing, (ii) constant voltage 1 V and 2 V with and without a known added mass
    M* = 2 kg, eqs. (28)-(29), (iii) the position step of fig. 4 for K1 = 20, 50, 100,
    eqs. (30)-(37). The output is byte-identical on every run: fixed seeds, no date from the
    clock (``date: synthetic``), floats written with ``repr``.

    Parameters
    ----------
    out_dir : str or Path, optional
        Default ``data/virtual_rig/`` of the current folder; created if missing.
    settings : VirtualRig, optional
    force : bool
        Replace files that make-data did not write there, or that were edited since (the
        manifest rule of :mod:`invpend.base.files`; a file holding exactly the bytes to be written
        is replaced without it).

    Returns
    -------
    list of Path
        The logs written (the README.md index is written as well, not listed).

    Raises
    ------
    ValueError
        If ``out_dir`` is the recordings folder (``$INVPEND_RIG_DIR``, the nearest ``data/rig/``,
        or a clone's ``data/rig/``) or inside it: a class's recordings are never touched.
    FileExistsError
        If a file to be replaced was not written by make-data or was edited since, unless
        ``force``; nothing is written then.
    RuntimeError
        If a shipped experiment would reach a limit switch (the settings were changed).
    """
    out_dir = Path("data") / "virtual_rig" if out_dir is None else Path(out_dir)
    for folder in (RIG_DIR, recordings_dir()):
        if _inside(out_dir, folder):
            raise ValueError(f"out_dir must not be the recordings folder {folder} or inside it (got {out_dir}): "
                             "make-data never writes where a class keeps its recordings")
    out_dir = prepare_dir(out_dir, "virtual rig folder")
    logs, rows = {}, []
    for name, kind, inputs, seed in SHIPPED_LOGS:
        header, columns, states = simulate_experiment(kind, settings, seed=seed, return_states=True, **inputs)
        if kind != "pendulum_swing" and np.max(np.abs(states["x"])) >= settings.limit_switch_m:
            raise RuntimeError(f"{name}: the cart reaches the limit switch at ±{settings.limit_switch_m} m; "
                               "shorten the run in SHIPPED_LOGS")
        logs[name] = header, columns
        rows.append((name, kind, inputs, seed, columns["t"].size))

    for name, case, tilt, duration, seed, tap in SHIPPED_CONTROLLER_LOGS:
        header, columns = controller_run(ControllerConfig.from_table2(case), duration, settings=settings,
                                         x0=(0.0, tilt, 0.0, 0.0), seed=seed, disturbance=tap)
        if header["end"] != "stop":
            raise RuntimeError(f"{name}: the controller latched ({header['end']}); change SHIPPED_CONTROLLER_LOGS")
        logs[name] = header, columns
        rows.append((name, "balancing", {"case": case, "theta0": tilt, "duration": duration, "tap_t": tap[0],
                                         "tap_rad_per_s": tap[1]}, seed, columns["t"].size))
    readme = _readme(settings, rows)
    check_targets(out_dir, {**{name: format_log(*log) for name, log in logs.items()}, "README.md": readme}, force)
    written = [write_log(out_dir / name, *log, force=True) for name, log in logs.items()]
    with (out_dir / "README.md").open("w", encoding="utf-8", newline="\n") as f:
        f.write(readme)
    record(out_dir, [*logs, "README.md"])
    return written


# ----------------------------------------------------------------------------------------------
# The virtual rig one sample at a time, for a controller outside it
# ----------------------------------------------------------------------------------------------

class SteppedRig:
    """The virtual rig advanced one sampling period at a time (SYNTHETIC): the hardware a controller
    program sees — two A/D words to read, a D/A word to write, two limit switches.

    Physics per period, the D/A word held (zero-order hold): with the pendulum, the nonlinear
    cart-pendulum of :func:`invpend.nonlinear_dynamics` (eqs. (1)-(4), (12)), the cart's Coulomb
    friction F_c tanh(ẋ/s_c) entered as the force it is (G v - F_c tanh(...), i.e. a voltage
    F_c tanh(...)/G less; the pivot's Coulomb torque of 2e-5 N m is left out); with the pendulum
    removed (``pendulum=False``), the cart of :func:`simulate_experiment`, M x'' = G dz(v) - μ x' -
    F_c tanh(x'/s_c), and the angle potentiometer reads the hanging position θ = π. Both: the
    servo's dead zone, the limit switches cutting the outward voltage, the end stops stopping the
    cart dead, RK4 with steps of at most ``settings.max_step_s``; sensors with Gaussian noise of
    ``settings.noise_V`` rms and the 12-bit A/D (words of :class:`invpend.plant.hardware.Converter`,
    as a board gives them), the D/A word to volts with the D/A's converter.

    Parameters
    ----------
    settings : VirtualRig
    dt : float, optional
        Sampling period [s]; default ``settings.sampling_period_s``.
    x0 : sequence of 4 floats
        Initial (x, θ, ẋ, θ̇); θ is ignored without the pendulum.
    pendulum : bool
    seed : int
        Seed of the sensor noise.
    """

    def __init__(self, settings: VirtualRig = VIRTUAL_RIG, *, dt=None, x0=(0.0, 0.0, 0.0, 0.0), pendulum=True, seed=0):
        if not isinstance(settings, VirtualRig):
            raise ValueError(f"settings must be a VirtualRig, got {type(settings).__name__}")
        self.settings = settings
        self.dt = settings.sampling_period_s if dt is None else float(dt)
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be positive, got {dt!r}")
        state = _real_vector("x0", x0, 4)  # (x, theta, dx/dt, dtheta/dt)
        self.pendulum = bool(pendulum)
        self.state = state if self.pendulum else np.array([state[0], math.pi, state[2], 0.0])
        self.adc = Converter(settings.adc_low_V, settings.adc_high_V, int(settings.adc_bits))
        self.dac = Converter(settings.dac_low_V, settings.dac_high_V, int(settings.dac_bits))
        self.rng = np.random.default_rng(seed)
        self.v = 0.0
        self.t = 0.0
        self.nsub = _substeps(self.dt, settings.max_step_s, fastest_rate(settings.params))
        self.kernel = dynamics_kernel(MassMatrixForm.of(settings.params), sin=math.sin, cos=math.cos)

    def read(self) -> tuple[int, int]:
        """The A/D words of the cart and the pendulum potentiometers now (noise included)."""
        r = self.settings
        vx = self.state[0] / r.x_scale_m_per_V + self.rng.normal(0.0, r.noise_V)
        vt = self.state[1] / r.theta_scale_rad_per_V + self.rng.normal(0.0, r.noise_V)
        return int(self.adc.to_word(vx)), int(self.adc.to_word(vt))

    def limit_switches(self) -> bool:
        """Whether a limit switch is pressed."""
        return abs(self.state[0]) >= self.settings.limit_switch_m

    def write(self, word: int) -> None:
        """Write the D/A word; its voltage is held until the next write."""
        self.v = float(self.dac.to_volts(int(word)))

    def rhs(self, s, v):
        """d(state)/dt at state ``s`` (a tuple of 4 floats) and D/A voltage ``v``: the servo's dead zone,
        the limit switches, the cart's Coulomb friction, then eqs. (1)-(4), (12) in the mass-matrix
        form of :func:`invpend.nonlinear_dynamics` on Python floats (tests/test_hil.py checks they
        agree), or the cart alone without the pendulum."""
        r = self.settings
        p = r.params
        x, th, xd, thd = s
        if r.dead_zone_V:
            v = _ONE.dead_zone(v, r.dead_zone_V)
        if (x >= r.limit_switch_m and v > 0) or (x <= -r.limit_switch_m and v < 0):
            v = 0.0
        force = p.G * v - p.mu * xd
        if r.cart_coulomb_N:
            force -= r.cart_coulomb_N * math.tanh(xd / r.cart_smoothing_m_per_s)  # as hardware.friction_force
        if not self.pendulum:
            return (xd, 0.0, force / p.M, 0.0)
        # the kernel subtracts μ x' itself
        return self.kernel(s, force + p.mu * xd, 0.0)

    def advance(self) -> None:
        """Integrate one sampling period with the held voltage (RK4, ``nsub`` steps)."""
        h = self.dt / self.nsub
        s, v, end = tuple(float(c) for c in self.state), self.v, self.settings.rail_half_length_m
        f = self.rhs
        for _ in range(self.nsub):
            s = rk4_step(f, s, h, v)
            x, xd = _ONE.end_stop(s[0], s[2], end)
            s = (x, s[1], xd, s[3])
        self.state = np.array(s)
        self.t += self.dt


def controller_run(config, duration, *, settings: VirtualRig = VIRTUAL_RIG, x0=(0.0, 0.02, 0.0, 0.0), seed=0,
                   disturbance=None, pendulum=None, hold_s=None):
    """The exported controller's Python reference on the virtual rig, as the recorder would log it (SYNTHETIC).

    Every period: the rig's A/D words and limit switches go to
    :meth:`invpend.rig.controller.DigitalController.step`, its D/A word to the rig, which advances
    one period (:class:`SteppedRig`). The log is the one ``python -m invpend record`` writes from
    the exported C controller's serial line: its header (:meth:`ControllerConfig.log_header`,
    marked synthetic, with the virtual rig's true parameters) and the columns t, x, θ and v as
    codes (the time with the C's decimals, :func:`invpend.rig.controller.time_decimals`); the run ends
    when the controller latches 0 V (guard, limit switch), as the C loop does. A configuration that
    :func:`invpend.rig.controller.check_loop` refuses is refused here before the run (ValueError).
    In ``mode="position"`` the pendulum is removed (the angle reads the hanging position) unless
    ``pendulum`` says otherwise.

    Parameters
    ----------
    config : invpend.rig.controller.ControllerConfig
    duration : float
        Length of the run [s].
    settings : VirtualRig
    x0 : sequence of 4 floats
        Initial state (x, θ, ẋ, θ̇).
    seed : int
    disturbance : (float, float), optional
        (time [s], angular velocity [rad/s]) added to θ̇ once: a tap on the pendulum.
    pendulum : bool, optional
        Whether the pendulum is on the cart; default: on in mode "balance", removed in "position".
    hold_s : float, optional
        The student's hand holds the rod by its tip at x0's angle (at rest) for this long while
        the controller arms, then lets go; default ``config.arm_time_s``.

    Returns
    -------
    header, columns : dict, dict
        What :func:`invpend.rig.write_log` takes.
    """
    if not isinstance(config, ControllerConfig):
        raise ValueError(f"config must be a ControllerConfig, got {type(config).__name__}")
    check_loop(config)  # what the export refuses, this run refuses too
    decimals = time_decimals(config.dt)
    duration = float(duration)
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be positive, got {duration!r}")
    pendulum = config.mode == "balance" if pendulum is None else bool(pendulum)
    plant = SteppedRig(settings, dt=config.dt, x0=x0, pendulum=pendulum, seed=seed)
    ctl = DigitalController(config)
    n = int(math.floor(duration / config.dt + 1e-9)) + 1
    rows = []
    tap_k = None if disturbance is None else int(round(float(disturbance[0]) / config.dt))
    hold = config.arm_time_s if hold_s is None else float(hold_s)
    end = "stop"
    for k in range(n):
        if k == tap_k:
            plant.state[3] += float(disturbance[1])
        xw, tw = plant.read()
        w = ctl.step(xw, tw, limit=plant.limit_switches())
        plant.write(w)
        rows.append((float(f"{k * config.dt:.{decimals}f}"), xw, tw, w))  # the C's log line
        if ctl.stopped:
            end = "limit_switch" if ctl.limit else "guard"
            break
        plant.advance()
        if pendulum and (k + 1) * config.dt < hold:
            plant.state[1], plant.state[3] = x0[1], 0.0  # the hand at the tip
    p = settings.params
    header = config.log_header()
    header.update(synthetic=True, date="synthetic", end=end, rig="invpend virtual rig (invpend.rig.SteppedRig)",
                  notes="SYNTHETIC DATA: the exported controller's Python reference on the invpend virtual rig, "
                        "not a measurement." + ("" if pendulum else " Pendulum removed."),
                  true_m=p.m, true_L=p.L, true_J=p.J, true_eps=p.eps, true_M=p.M, true_mu=p.mu, true_G=p.G, true_g=p.g,
                  true_cart_coulomb_N=settings.cart_coulomb_N, true_dead_zone_V=settings.dead_zone_V,
                  virtual_noise_V=settings.noise_V, virtual_seed=int(seed), G_N_per_V=p.G, calibration="nominal")
    a = np.array(rows)
    columns = {"t": a[:, 0], "x_code": a[:, 1], "theta_code": a[:, 2], "v_code": a[:, 3]}
    return header, columns


def rig_loop_options(rig=None) -> tuple:
    """The virtual rig's plant and non-ideal parts as (params, options of :func:`invpend.simulate`).

    From :class:`invpend.rig.VirtualRig`: its true parameters, 12-bit A/D and D/A (the course's
    default ranges), ±10 V, cart and pivot Coulomb friction with the rig's smoothing, the dead
    zone, the analogue noise at the A/D input converted to m and rad, the limit switches and the
    end stops. Anything simulated with them is synthetic.

    Returns
    -------
    (PendulumParams, dict)
    """
    r = VIRTUAL_RIG if rig is None else rig
    return r.params, dict(
        adc=True, dac=True, v_max=r.dac_high_V,
        cart_coulomb=r.cart_coulomb_N, pivot_coulomb=r.pivot_coulomb_Nm,
        friction_smoothing=(r.cart_smoothing_m_per_s, r.pivot_smoothing_rad_per_s),
        dead_zone=r.dead_zone_V,
        noise=(r.noise_V * r.x_scale_m_per_V, r.noise_V * r.theta_scale_rad_per_V),
        rail=r.limit_switch_m, end_stop=r.rail_half_length_m,
    )
