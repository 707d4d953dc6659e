"""The sampled-data loop in stages: measure → estimate → control → actuate → integrate → stop.

One :class:`Loop` holds a group of runs that share a sampling period, on Python floats for one
run and on numpy arrays of shape (B,) for a batch (the same code, through
:class:`~invpend.simulation.plant.Ops`). :func:`run_group` calls the stages once per sample and
assembles the results. The sizes are bounded before anything is allocated
(:data:`MAX_SAMPLES`, :data:`MAX_STEPS`), and the noise is drawn as the run goes.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from invpend.base.checks import command, commands, short_repr
from invpend.base.checks import real_numbers
from invpend.plant.model import fastest_rate, linear_model
from invpend.plant.numerics import backward_differences, require_stable_step
from invpend.simulation.linear import observer_matrices
from invpend.simulation.options import LoopOptions
from invpend.simulation.plant import Ops, Plant
from invpend.simulation.result import SimulationResult

__all__ = ["run_group", "check_call_size", "MAX_SAMPLES", "MAX_STEPS"]

#: Largest number of samples × runs of one group (one sampling period): the logs hold 10 floats
#: per sample and run, so this bounds them at 160 MB.
MAX_SAMPLES = 2_000_000
#: Largest number of RK4 steps of one run (samples × substeps, × 2 with a fractional delay).
MAX_STEPS = 10_000_000
_NOISE_CHUNK = 1024  # samples of noise drawn at a time


def _samples(t_end, dt, B) -> int:
    """N + 1 samples k dt, k = 0 .. N = floor(t_end/dt), refused beyond MAX_SAMPLES before anything is made."""
    ratio = t_end / dt
    if not ratio * B < MAX_SAMPLES:  # also catches t_end/dt overflowing to inf
        raise ValueError(f"t_end / dt = {ratio:.3g} samples x {B} run(s) is more than MAX_SAMPLES = {MAX_SAMPLES:,} "
                         f"(invpend.simulation.loop): shorten t_end, lengthen dt or split the batch")
    return int(math.floor(ratio + 1e-9)) + 1


def check_call_size(t_end, dts) -> None:
    """Refuse a call whose runs together hold more than MAX_SAMPLES samples, before any run starts.

    ``dts``: the sampling period of each run. A group (one period) is bounded by :func:`_samples`;
    this bounds the call, whose results are kept until it returns, however many periods it has.

    ``t_end`` is the runs' length [s].
    """
    periods, runs = np.unique(np.asarray(dts, dtype=float), return_counts=True)
    with np.errstate(over="ignore"):  # t_end / dt beyond 1e308 is inf, and refused
        total = float(np.dot(np.floor(t_end / periods + 1e-9) + 1, runs))  # N + 1 samples a run, as _samples
    if not total <= MAX_SAMPLES:
        raise ValueError(f"t_end / dt summed over the {len(dts)} run(s) of the call is {total:.3g} samples, more than "
                         f"MAX_SAMPLES = {MAX_SAMPLES:,} (invpend.simulation.loop): shorten t_end, lengthen dt "
                         f"or split the batch into several calls")


def _check_size(n, B, substeps, frac, n_int):
    if n * B > MAX_SAMPLES:
        raise ValueError(f"t_end / dt gives {n} samples x {B} run(s), more than MAX_SAMPLES = {MAX_SAMPLES:,} "
                         f"(invpend.simulation.loop): shorten t_end, lengthen dt or split the batch")
    steps = n * substeps * (2 if frac else 1)
    if steps > MAX_STEPS:
        raise ValueError(f"substeps (or max_step): {n} samples x {substeps} substeps = {steps:,} RK4 steps, "
                         f"more than MAX_STEPS = {MAX_STEPS:,}: use fewer substeps or a larger max_step")
    if n_int > n:
        raise ValueError(f"delay must be at most the run's length ({n} samples), got {n_int} samples")


def _copy(controller):
    """A deep copy of a controller object for one run of a batch, else TypeError naming ``controller``."""
    try:
        return copy.deepcopy(controller)
    except Exception as exc:  # whatever deepcopy raises (pickling, recursion, a failing __deepcopy__)
        raise TypeError(f"controller: simulate_batch gives each run its own copy (copy.deepcopy), and this "
                        f"{type(controller).__name__} cannot be copied ({type(exc).__name__}: {exc}); "
                        f"run it with simulate, one run at a time") from None


def reference_at(ref, t: float, B: int) -> np.ndarray:
    """A callable reference's r(t): a cart position, a state (4,) or, for a batch, one per run (B, 4).

    Returns shape (4,) (or (B, 4)); ValueError naming ``reference(t)`` for another shape or a
    value that is not finite, TypeError for one that is not real numbers.

    ``ref`` is the callable ``reference`` option, called at the time ``t`` [s]; ``B`` is the number of runs.
    """
    value = ref(t)
    if isinstance(value, float) and value - value == 0.0:  # a finite cart position: at once
        return np.array([value, 0.0, 0.0, 0.0])
    r = real_numbers(value)
    if r is None:
        raise TypeError(f"reference(t) must return real numbers [m, rad], got {short_repr(value)} at t = {t!r}")
    r = r.astype(float)
    if r.ndim == 0:
        r = np.array([float(r), 0.0, 0.0, 0.0])
    elif r.shape != (4,) and not (B > 1 and r.shape == (B, 4)):
        per_run = f" or ({B}, 4)" if B > 1 else ""
        raise ValueError(f"reference(t) must return a number or a state of shape (4,){per_run}, got shape "
                         f"{r.shape} at t = {t!r}")
    if not np.isfinite(r).all():
        raise ValueError(f"reference(t) must be finite, got {r} at t = {t!r}")
    return r


class _Log:
    """Rows of a log (a state tuple or a number per sample, floats or arrays (B,)), buffered in a
    list and moved into a preallocated array every ``_FLUSH`` rows: fast appends, bounded memory."""

    _FLUSH = 1024

    def __init__(self, n, B, width):
        self.B, self.width = B, width
        self.arr = np.full((n, B, width) if width else (n, B), np.nan)
        self.buf, self.count = [], 0

    def append(self, row):
        self.buf.append(row)
        if len(self.buf) == self._FLUSH:
            self._flush()

    def _flush(self):
        m, B, w = len(self.buf), self.B, self.width
        if not m:
            return
        a = np.array(self.buf, dtype=float)
        a = a.reshape(m, w, B).transpose(0, 2, 1) if w else a.reshape(m, B)
        self.arr[self.count: self.count + m] = a
        self.count += m
        self.buf = []

    def array(self) -> np.ndarray:
        self._flush()
        return self.arr


def _require_stable_steps(params_list, h, what):
    """UnstableStep (naming ``what``, and the run of a batch) unless RK4 steps of h [s] are stable on every plant."""
    for i, p in enumerate(params_list):
        try:
            require_stable_step(h, fastest_rate(p), what)
        except ValueError as exc:
            if len(params_list) == 1:
                raise
            raise type(exc)(f"run {i} of the batch: {exc}") from None


class Loop:
    """The state and the stages of a group of runs with the same sampling period.

    ``params_list`` holds the B runs' :class:`~invpend.plant.params.PendulumParams`, ``K`` (B, 4) their gains
    [V/m, V/rad, V s/m, V s/rad], ``dt`` the shared sampling period [s], ``t_end`` the length of the runs
    [s], ``X0`` (B, 4) their initial states and ``o`` the validated
    :class:`~invpend.simulation.options.LoopOptions`.
    """

    def __init__(self, params_list, K, dt, t_end, X0, o: LoopOptions):
        self.B = B = len(params_list)
        self.scalar = B == 1
        self.ops = Ops(self.scalar)
        self.o, self.dt = o, dt
        self.n = _samples(t_end, dt, B)
        self.N = self.n - 1
        self.n_int, self.frac = o.actuator.delay_samples(dt)
        self.substeps = o.timing.steps(dt)
        _check_size(self.n, B, self.substeps, self.frac, self.n_int)
        _require_stable_steps(params_list, dt / self.substeps, "substeps" if o.timing.substeps else "max_step")
        self.plant = Plant(params_list, o.friction, self.ops)
        self.K = tuple(self.col(K[:, i]) for i in range(4))
        self.adc = o.sensors.adc or (None, None)
        self.pulses = o.disturbances
        self.has_vdist = any(p.voltage for p in self.pulses)
        self.per_step = o.rail.rail is not None or self.has_vdist  # else the voltage is constant per segment
        self.has_fdist = any(p.force or p.torque for p in self.pulses)
        # the option values the stages read every sample or substep
        self.v_max, self.dead_zone, self.rail = o.actuator.v_max, o.actuator.dead_zone, o.rail.rail
        self.max_state, self.fall_angle = o.stop.max_state, o.stop.fall_angle
        self.zero = 0.0 if self.scalar else np.zeros(B)
        self.nan = math.nan if self.scalar else np.full(B, np.nan)
        self._setup_noise()
        self._setup_estimator(params_list, K)
        self._setup_controller()
        self._setup_logs()
        self.y = tuple(self.col(X0[:, i]) for i in range(4))
        self.hist = [self.zero] * (self.n_int + 2)  # hist[j] = D/A output of sample k - j
        if o.rail.rail is not None:
            self.Jp = self.col([p.inertia_pivot for p in params_list])
            self.mL = self.col([p.m * p.L for p in params_list])

    def col(self, a):
        """The column ``a`` of per-run values as a float (one run) or an array (B,) (a batch)."""
        return float(a[0]) if self.scalar else np.array(a, dtype=float)

    # ------------------------------------------------------------------ set-up
    def _setup_noise(self):
        sigma = self.o.noise.sigma
        self.rng = None if sigma is None else np.random.default_rng(self.o.noise.seed)
        self.noise_block, self.noise_start = None, 0

    def _setup_estimator(self, params_list, K):
        self.prev = None
        if self.o.sensors.velocity != "observer":
            return
        mats = [observer_matrices(*linear_model(p), K[i], self.dt, self.o.sensors.observer_poles)
                for i, p in enumerate(params_list)]
        self.Ad = np.stack([m[0] for m in mats])
        self.Bd = np.stack([m[1][:, 0] for m in mats])
        self.Lc = np.stack([m[2] for m in mats])
        self.xbar = None

    def _setup_controller(self):
        c = self.o.control
        self.objects = None
        if c.is_object:
            # one controller object per run: the caller's own for a single run, a deep copy per
            # member of a batch; each starts from reset()
            self.objects = [c.controller] if self.scalar else [_copy(c.controller) for _ in range(self.B)]
            for obj in self.objects:
                obj.reset()

    def _setup_logs(self):
        n, B = self.n, self.B
        self.states = _Log(n + 1, B, 4)
        self.xh_log = _Log(n, B, 4)
        self.v_log = _Log(n, B, 0)
        self.vc_log = _Log(n, B, 0)
        self.n_valid = np.full(B, n)
        self.fell = np.zeros(B, bool)
        self.diverged = np.zeros(B, bool)
        self.hit = np.zeros(B, bool)
        self.active = np.ones(B, bool)
        self.frozen = np.zeros((B, 4))

    def log_state(self):
        """Log the plant state at the start of the current sample."""
        self.states.append(self.y)
        self.last_state = self.y

    # ------------------------------------------------------------------ stages
    def measure(self, k):
        """The A/D's reading of (x, θ) at sample k: noise (drawn as the run goes), then rounding."""
        yx, yth = self.y[0], self.y[1]
        if self.rng is not None:
            j = k - self.noise_start
            if self.noise_block is None or j >= len(self.noise_block):
                self.noise_start, j = k, 0
                size = min(_NOISE_CHUNK, self.n - k)
                block = self.rng.standard_normal((size, self.B, 2)) * self.o.noise.sigma
                # row j: the (x, θ) noise of sample noise_start + j, floats for one run, arrays (B,) for a batch
                self.noise_block = block[:, 0, :].tolist() if self.scalar else block.transpose(0, 2, 1)
            wx, wth = self.noise_block[j]
            yx, yth = yx + wx, yth + wth
        qx, qt = self.adc
        return (yx if qx is None else qx(yx)), (yth if qt is None else qt(yth))

    def estimate(self, yx, yth):
        """x̂ from the measured positions: exact velocities, backward differences or the observer.

        ``yx`` [m] and ``yth`` [rad] are the measured positions after the A/D at this sample (floats, or
        arrays (B,) for a batch).
        """
        velocity = self.o.sensors.velocity
        if self.objects is not None:
            return yx, yth, self.nan, self.nan  # a controller object estimates for itself
        if velocity == "exact":
            return yx, yth, self.y[2], self.y[3]
        if velocity == "difference":
            dx, dth = backward_differences(yx, yth, self.prev, self.dt)
            self.prev = (yx, yth)
            return yx, yth, dx, dth
        yv = np.array([[yx, yth]]) if self.scalar else np.stack([yx, yth], axis=1)
        if self.xbar is None:
            self.xbar = np.concatenate([yv, np.zeros((self.B, 2))], axis=1)
        self.xh_arr = self.xbar + np.einsum("bij,bj->bi", self.Lc, yv - self.xbar[:, :2])
        return tuple(self.col(self.xh_arr[:, i]) for i in range(4))

    def control(self, k, xh, yx, yth):
        """The command v at sample k: the controller object's step(y), the law(e, k), or K (x̂ - r).

        ``xh`` is the state estimate of :meth:`estimate`; ``yx`` [m] and ``yth`` [rad] are the measured
        positions after the A/D at this sample (floats, or arrays (B,) for a batch).
        """
        if self.objects is not None:
            name = "controller.step(y)"
            if self.scalar:
                return command(name, self.objects[0].step(np.array([yx, yth])), k)
            return np.array([command(name, c.step(np.array([yx[b], yth[b]])), k) for b, c in enumerate(self.objects)])
        e = xh
        ref = self.o.control.reference
        if ref is not None:
            r = reference_at(ref, k * self.dt, self.B) if callable(ref) else ref
            e = tuple(xh[i] - (float(r[i]) if self.scalar else r[..., i]) for i in range(4))
        hook = self.o.control.controller
        if hook is None:
            K0, K1, K2, K3 = self.K
            return K0 * e[0] + K1 * e[1] + K2 * e[2] + K3 * e[3]
        if self.scalar:
            return command("controller(e, k)", hook(np.array(e, dtype=float), k), k)
        return commands("controller(e, k)", hook(np.stack(e, axis=1), k), self.B, k)

    def actuate(self, k, u):
        """D/A the command, feed the observer, delay it: the (length, D/A value) segments of [t_k, t_k+1).

        ``k`` is the sample, ``u`` the command v [V] of :meth:`control`.
        """
        a = self.o.actuator
        ud = u if a.dac is None else a.dac(u)
        if self.o.sensors.velocity == "observer" and self.objects is None:
            uo = ud if a.v_max is None else self.ops.clip(ud, -a.v_max, a.v_max)
            self.xbar = np.einsum("bij,bj->bi", self.Ad, self.xh_arr) + self.Bd * np.reshape(uo, (-1, 1))
        hist, n_int, dt = self.hist, self.n_int, self.dt
        hist.insert(0, ud)
        hist.pop()
        u_new = hist[n_int] if k >= n_int else self.zero
        if self.frac == 0.0:
            return ((dt, u_new),)
        return ((self.frac * dt, hist[n_int + 1] if k >= n_int + 1 else self.zero), ((1 - self.frac) * dt, u_new))

    def motor_voltage(self, vd, t_mid, xpos, amplified=None):
        """The voltage reaching the motor from the D/A output vd: disturbance, saturation, dead zone, switch.

        ``amplified``: the amplifier's output for vd, when known (it does not depend on t_mid unless a
        voltage disturbance is on).

        ``t_mid`` [s] is the time the voltage applies at, ``xpos`` [m] the cart position (for the limit
        switches).
        """
        return self._rail_switch(self._amplifier(vd, t_mid) if amplified is None else amplified, xpos)

    def _amplifier(self, vd, t_mid):
        """The D/A output vd through a voltage disturbance at t_mid, the saturation and the dead zone."""
        ops, v_max = self.ops, self.v_max
        if self.has_vdist:
            vd = vd + sum(p.voltage for p in self.pulses if p.t0 <= t_mid < p.t1)
        if v_max is not None:
            vd = ops.clip(vd, -v_max, v_max)
        if self.dead_zone:
            w = ops.fabs(vd) - self.dead_zone
            vd = ops.sign(vd) * ops.where(w > 0, w, 0.0 * w)
        return vd

    def _rail_switch(self, vd, xpos):
        """The limit switches: no voltage with the cart at or beyond ±rail."""
        if self.rail is None:
            return vd
        ops = self.ops
        return ops.where(ops.fabs(xpos) >= self.rail, 0.0 * vd, vd)

    def _external(self, t_mid):
        """The cart force and pivot torque of the pulses on at t_mid, summed as ``sum`` does (from 0)."""
        F = T = 0
        for p in self.pulses:
            if p.t0 <= t_mid < p.t1:
                F, T = F + p.force, T + p.torque
        return F, T

    def integrate(self, tk, segments):
        """RK4 over [t_k, t_k+1), ``substeps`` steps per segment, with sticking and end stops.

        ``tk`` [s] is t_k; ``segments`` are the (length [s], D/A value [V]) pairs of :meth:`actuate`.
        """
        plant, ops, stop = self.plant, self.ops, self.o.rail.end_stop
        t, F, T = tk, 0.0, 0.0
        y = self.y
        for seg_len, ucur in segments:
            h = seg_len / self.substeps
            # the amplifier's output, the same over the segment unless a voltage disturbance is on
            va = None if self.has_vdist else self._amplifier(ucur, t)
            vv = va
            for _ in range(self.substeps):
                if self.per_step:
                    vv = self.motor_voltage(ucur, t + 0.5 * h, y[0], va)
                if self.has_fdist:
                    F, T = self._external(t + 0.5 * h)
                y = plant.step(y, h, vv, F, T)
                if plant.sticks and plant.in_stick_band(y):
                    # project onto sticking: a DOF held by static friction has zero velocity
                    cs, ps = plant.stuck_now(y, self.motor_voltage(ucur, t + h, y[0], va), F, T)
                    y = (y[0], y[1], ops.where(cs, 0.0 * y[2], y[2]), ops.where(ps, 0.0 * y[3], y[3]))
                if stop is not None:
                    y = self._end_stop(y, stop)
                t += h
        self.y = y

    def _end_stop(self, y, stop):
        """Inelastic impact on an end stop: the cart stops, the angular momentum about the pivot
        ((J + m L²) θ' + m L cos θ x') is kept through the impulse."""
        ops = self.ops
        x, th, xd, thd = y
        out = ops.fabs(x) > stop
        if not (out if self.scalar else out.any()):
            return y
        thd = ops.where(out, thd + self.mL * ops.cos(th) * xd / self.Jp, thd)
        self.hit[np.atleast_1d(out) & self.active] = True
        return ops.where(out, ops.sign(x) * stop, x), th, ops.where(out, 0.0 * xd, xd), thd

    def stop(self, k) -> bool:
        """Flag runs that fell or diverged at sample k + 1 and freeze them; True when all stopped."""
        big, fall = self.max_state, self.fall_angle
        if self.scalar:
            x, th, xd, thd = self.y
            # nan and inf fail every comparison with the finite max_state: diverged
            if not (abs(x) <= big and abs(th) <= big and abs(xd) <= big and abs(thd) <= big):
                self.diverged[0], self.n_valid[0] = True, k + 1
                return True
            if fall is not None and abs(th) > fall:
                self.fell[0], self.n_valid[0] = True, k + 2
                self.log_state()
                return True
            return False
        return self._stop_batch(k, big, fall)

    def _stop_batch(self, k, big, fall) -> bool:
        active = self.active
        Snew = np.stack(self.y, axis=1)
        absS = np.abs(Snew)
        if active.all() and (absS <= big).all() and (fall is None or (absS[:, 1] <= fall).all()):
            return False  # every run finite, within max_state and standing (nan fails <=): nothing to flag
        bad = ~np.isfinite(Snew).all(axis=1) | (absS.max(axis=1) > big)
        newly_div = bad & active
        newly_fell = active & ~bad & (np.abs(Snew[:, 1]) > fall) if fall is not None else np.zeros(self.B, bool)
        if newly_div.any() or newly_fell.any():
            # a stopped run is frozen (so that it stays finite): a diverged one at its last finite
            # state, a fallen one at its first state beyond the fall angle, which is the last
            # sample it reports
            Sold = np.stack(self.last_state, axis=1)
            self.frozen[newly_div] = Sold[newly_div]
            self.frozen[newly_fell] = Snew[newly_fell]
            self.diverged |= newly_div
            self.fell |= newly_fell
            self.n_valid[newly_div] = k + 1
            self.n_valid[newly_fell] = k + 2
            active &= ~(newly_div | newly_fell)
        if not active.all():
            S = np.where(active[:, None], Snew, self.frozen)
            self.y = tuple(S[:, i] for i in range(4))
            if not active.any():
                self.log_state()
                return True
        return False

    def results(self, options: dict) -> list[SimulationResult]:
        """One SimulationResult per run, cut where each stopped.

        ``options`` are the call's options as flat keywords, kept in each result.
        """
        states, xh, v, vc = (log.array() for log in (self.states, self.xh_log, self.v_log, self.vc_log))
        m_all, dt = self.states.count, self.dt
        t = np.arange(m_all) * dt
        out = []
        for b in range(self.B):
            m = int(min(self.n_valid[b], m_all))
            stopped = bool(self.fell[b] or self.diverged[b])
            out.append(SimulationResult(
                t=t[:m].copy(), states=states[:m, b].copy(), v=v[:m, b].copy(),
                v_cmd=vc[:m, b].copy(), x_hat=xh[:m, b].copy(), dt=dt, fell=bool(self.fell[b]),
                diverged=bool(self.diverged[b]), hit_end=bool(self.hit[b]),
                stop_time=float(t[m - 1]) if stopped else None, options=options))
        return out


def _integrate_guarded(loop, tk, segments):
    """Integrate; on one run a state overflowing Python's math (sin of inf) ends as divergence."""
    try:
        loop.integrate(tk, segments)
    except (OverflowError, ValueError):
        if not loop.scalar:
            raise
        loop.y = (math.nan,) * 4


def run_group(params_list, K, dt, t_end, X0, o: LoopOptions) -> list[SimulationResult]:
    """All runs with the same dt, through the stages. K (B, 4), X0 (B, 4).

    ``params_list`` holds the B runs' :class:`~invpend.plant.params.PendulumParams`, ``K`` (B, 4) their gains
    [V/m, V/rad, V s/m, V s/rad], ``dt`` the shared sampling period [s], ``t_end`` the length of the runs
    [s], ``X0`` (B, 4) their initial states and ``o`` the validated
    :class:`~invpend.simulation.options.LoopOptions`.
    """
    loop = Loop(params_list, K, dt, t_end, X0, o)
    err_state = np.seterr(all="ignore")
    try:
        for k in range(loop.n):
            tk = k * dt
            loop.log_state()
            yx, yth = loop.measure(k)
            xh = loop.estimate(yx, yth)
            loop.xh_log.append(xh)
            u = loop.control(k, xh, yx, yth)
            loop.vc_log.append(u)
            segments = loop.actuate(k, u)
            loop.v_log.append(loop.motor_voltage(segments[0][1], tk + 1e-12, loop.y[0]))
            if k == loop.N:
                break
            _integrate_guarded(loop, tk, segments)
            if loop.stop(k):
                break
    finally:
        np.seterr(**err_state)
    return loop.results(o.as_dict())
