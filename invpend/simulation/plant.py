"""The nonlinear plant between samples: the model's kernel, Coulomb friction, one RK4 step.

The dynamics are :func:`invpend.model.dynamics_kernel` (eqs. (1)-(4) with (12)); the step is
:func:`invpend.numerics.rk4_step`. Both work on Python floats for one run (several times faster
than numpy on scalars) and on numpy arrays of shape (B,) for a batch, through :class:`Ops`.
"""

from __future__ import annotations

import math

import numpy as np

from ..model import MassMatrixForm, dynamics_kernel
from ..numerics import rk4_step
from .options import Friction

__all__ = ["Ops", "Plant"]


class Ops:
    """Elementary functions on floats (fast for one run) or on numpy arrays (a batch)."""

    def __init__(self, scalar: bool):
        self.scalar = scalar
        if scalar:
            self.sin, self.cos, self.tanh = math.sin, math.cos, math.tanh
            self.where = lambda c, a, b: a if c else b
            self.sign = lambda x: (x > 0) - (x < 0)
            self.fabs = abs
            self.clip = lambda x, lo, hi: lo if x < lo else (hi if x > hi else x)
        else:
            self.sin, self.cos, self.tanh = np.sin, np.cos, np.tanh
            self.where = np.where
            self.sign = np.sign
            self.fabs = np.abs
            self.clip = np.clip


def _smooth_friction(fr: Friction, ops: Ops):
    """F_c tanh(x'/s) and T_c tanh(θ'/s), the law of :func:`invpend.hardware.friction_force`."""
    Fc, Tc = fr.cart_coulomb, fr.pivot_coulomb
    sx, sth = fr.smoothing
    tanh = ops.tanh

    def friction(xd, thd, r1, r2, a12):
        return Fc * tanh(xd / sx), Tc * tanh(thd / sth)

    return friction


def _stick_slip_friction(fr: Friction, c: MassMatrixForm, ops: Ops, stuck: list):
    """Karnopp's model (:func:`invpend.hardware.stick_slip_friction`) for the two coupled DOFs.

    Inside the stick band a DOF's friction is whatever holds its acceleration at zero, up to the
    static level; beyond that level, or outside the band, it is the kinetic level against the
    motion. ``stuck`` receives the (cart, pivot) sticking flags of the last evaluation.
    """
    where, fabs, sign = ops.where, ops.fabs, ops.sign
    Fc, Tc, Fs, Ts = fr.cart_coulomb, fr.pivot_coulomb, fr.cart_static, fr.pivot_static
    vx, vth = fr.stick_velocity

    any_ = (lambda a: a) if ops.scalar else np.any

    def friction(xd, thd, r1, r2, a12):
        band_x, band_p = fabs(xd) < vx, fabs(thd) < vth
        Fk, Tk = Fc * sign(xd), Tc * sign(thd)
        if not (any_(band_x) or any_(band_p)):
            # both DOFs slide: the iteration below would keep the kinetic levels unchanged
            stuck[:] = [band_x, band_p]
            return Fk, Tk
        cs = ps = False
        for _ in range(2):
            Freq = where(band_p, r1, r1 - a12 * (r2 - Tk) / c.a22)
            Treq = where(band_x, r2, r2 - a12 * (r1 - Fk) / c.a11)
            cs = band_x & (fabs(Freq) <= Fs)
            ps = band_p & (fabs(Treq) <= Ts)
            Fk = where(band_x, where(cs, Fk, Fc * sign(Freq)), Fk)
            Tk = where(band_p, where(ps, Tk, Tc * sign(Treq)), Tk)
            band_x, band_p = cs, ps
        Freq = where(ps, r1, r1 - a12 * (r2 - Tk) / c.a22)
        Treq = where(cs, r2, r2 - a12 * (r1 - Fk) / c.a11)
        stuck[:] = [cs, ps]
        return where(cs, Freq, Fk), where(ps, Treq, Tk)

    return friction


class Plant:
    """The plant of a group of runs: constants, friction and the RK4 step with v, F, T held."""

    def __init__(self, params_list, fr: Friction, ops: Ops):
        self.c = MassMatrixForm.of(params_list[0]) if ops.scalar else MassMatrixForm.of(params_list)
        self.ops = ops
        self.stuck = [False, False]
        kind = fr.kind
        self.sticks = kind == "stick_slip"
        if kind == "none":
            self.friction = None
        elif kind == "smooth":
            self.friction = _smooth_friction(fr, ops)
        else:
            self.friction = _stick_slip_friction(fr, self.c, ops, self.stuck)

        self.derivative = dynamics_kernel(self.c, ops.sin, ops.cos, self.friction)

    def step(self, y, h, v, F, T):
        """One RK4 step of length h [s] with the voltage v, cart force F and torque T held."""
        G = self.c.G
        return rk4_step(self.derivative, y, h, G * v + F if F else G * v, T)

    def stuck_now(self, y, v, F, T):
        """The (cart, pivot) sticking flags of Karnopp's model at state y (stick-slip only)."""
        self.derivative(y, self.c.G * v + F, T)
        return self.stuck[0], self.stuck[1]
