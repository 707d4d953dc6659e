"""Numeric models of the plant: linear (A, B) of eqs. (23)-(24) and the nonlinear dynamics.

Contents
--------
linear_model        A, B of eqs. (23)-(24) (the one numeric statement of them)
fastest_rate        the largest |eigenvalue| of that A: how short an integration step the plant needs
dynamics_kernel     the mass-matrix form of eqs. (1)-(4) with (12): the one nonlinear kernel
nonlinear_dynamics  d(state)/dt from it, batched
MassMatrixForm      the constants that kernel uses

State order is the paper's (20): (x, θ, dx/dt, dθ/dt); input v [V]; θ > 0 leans the
pendulum towards +x.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from invpend.base.checks import non_negative as _nonneg, positive as _positive
from invpend.plant.params import PendulumParams, require_params as _check_params

__all__ = ["linear_model", "fastest_rate", "nonlinear_dynamics", "dynamics_kernel", "MassMatrixForm", "period_from_inertia",
           "pendulum_damping_ratio"]


def linear_model(params: PendulumParams) -> tuple[np.ndarray, np.ndarray]:
    """State matrices of eq. (25), dx/dt = A x + B v, from eqs. (23)-(24).

    Uses the corrected determinant Δ = (m + M)(J + m L^2) - m^2 L^2
    (printed: Δ = (m + M) J + m L^2).

    Parameters
    ----------
    params : PendulumParams

    Returns
    -------
    A : ndarray, shape (4, 4)
    B : ndarray, shape (4, 1)

    Examples
    --------
    >>> from invpend.plant import paper
    >>> A, B = linear_model(paper.table1())
    >>> [round(float(a), 2) for a in A[3]]   # the row of d²θ/dt² in eq. (23)
    [0.0, 37.9, 12.3, -13.54]
    >>> [round(float(b), 3) for b in B[:, 0]]   # eq. (24) [m/(V s²), rad/(V s²)]
    [0.0, 0.0, 1.156, -4.455]
    """
    p = _check_params(params)
    mL = p.m * p.L
    d = p.delta
    A = np.array(
        [
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [0.0, -mL**2 * p.g / d, -p.mu * p.inertia_pivot / d, mL * p.eps / d],
            [0.0, (p.m + p.M) * mL * p.g / d, mL * p.mu / d, -p.eps * (p.m + p.M) / d],
        ]
    )
    B = np.array([[0.0], [0.0], [p.inertia_pivot * p.G / d], [-mL * p.G / d]])
    return A, B


def fastest_rate(params: PendulumParams) -> float:
    """The largest |λ| [1/s] over the eigenvalues λ of A of eq. (23): the plant's fastest mode.

    A fixed-step integrator needs steps short against 1/|λ| (:func:`invpend.plant.numerics.require_stable_step`);
    a viscous friction μ or ε far above the paper's makes |λ| large (a stiff plant).

    ``params``: the PendulumParams.

    Examples
    --------
    >>> from invpend.plant import paper
    >>> round(fastest_rate(paper.table1()), 1)   # ε = 0.049: the pendulum's damped mode
    15.9
    >>> round(fastest_rate(paper.table1().replace(eps=4.9)))   # ε × 100
    1354
    """
    A, _ = linear_model(params)
    return float(np.max(np.abs(np.linalg.eigvals(A))))


@dataclasses.dataclass(frozen=True)
class MassMatrixForm:
    """The constants of the mass-matrix form of eqs. (1)-(4) with (12), floats or arrays (batch).

    a11 = m + M, a22 = J + m L², mL = m L, mLg = m L g, and μ, ε, G.

    ``mu`` is the cart friction μ [kg/s], ``eps`` the pivot friction ε [kg m^2/s] and ``G`` the force per
    volt [N/V], as in :class:`invpend.plant.params.PendulumParams`.
    """

    a11: object
    a22: object
    mL: object
    mLg: object
    mu: object
    eps: object
    G: object

    @classmethod
    def of(cls, params) -> "MassMatrixForm":
        """For one PendulumParams (floats) or a sequence of them (arrays of shape (B,)).

        ``params`` is a :class:`invpend.plant.params.PendulumParams` or a sequence of them.

        Examples
        --------
        >>> from invpend.plant import paper
        >>> c = MassMatrixForm.of(paper.table1())
        >>> round(c.a11, 6), round(c.a22, 7)   # m + M [kg], J + m L² [kg m²]
        (17.44, 0.003631)
        """
        if isinstance(params, PendulumParams):
            p = params
            return cls(p.m + p.M, p.inertia_pivot, p.m * p.L, p.m * p.L * p.g, p.mu, p.eps, p.G)
        rows = [cls.of(_check_params(p)) for p in params]
        return cls(*(np.array([getattr(r, f.name) for r in rows]) for f in dataclasses.fields(cls)))


def dynamics_kernel(c: MassMatrixForm, sin=np.sin, cos=np.cos, friction=None):
    """The cart-pendulum's d(state)/dt, eqs. (1)-(4) with (12), no small-angle approximation.

    Eliminating H and V from (2)-(4) and (12) gives the mass-matrix form

        (m + M) x'' + m L cos θ θ'' = F - μ x' + m L θ'² sin θ - F_f
        m L cos θ x'' + (J + m L²) θ'' = m g L sin θ - ε θ' + T - T_f

    with F = G v (plus any external force on the cart) and T an external torque on the pendulum.
    This is the one statement of the nonlinear dynamics: :func:`nonlinear_dynamics` and the
    simulation's integrator both use it.

    Parameters
    ----------
    c : MassMatrixForm
        The constants (floats, or arrays of shape (B,) for a batch).
    sin, cos : callables
        ``math.sin``/``math.cos`` for one run on floats (fast), numpy's for arrays.
    friction : callable, optional
        ``friction(xd, thd, r1, r2, a12) -> (F_f, T_f)``, the friction forces given the right-hand
        sides r1, r2 without friction (Coulomb friction of the simulation); none by default.

    Returns
    -------
    callable
        ``f(y, force, torque) -> (dx/dt, dθ/dt, d²x/dt², d²θ/dt²)`` for y = (x, θ, dx/dt, dθ/dt),
        F = ``force`` [N], T = ``torque`` [N m]; the constants are bound once.
    """
    mL, a11, a22, mu, mLg, eps = c.mL, c.a11, c.a22, c.mu, c.mLg, c.eps

    def f(y, force, torque):
        _, th, xd, thd = y
        s = sin(th)
        a12 = mL * cos(th)
        r1 = force - mu * xd + mL * thd * thd * s
        r2 = mLg * s - eps * thd + torque
        if friction is not None:
            f_cart, f_pivot = friction(xd, thd, r1, r2, a12)
            r1 = r1 - f_cart
            r2 = r2 - f_pivot
        inv = 1.0 / (a11 * a22 - a12 * a12)
        return xd, thd, (a22 * r1 - a12 * r2) * inv, (a11 * r2 - a12 * r1) * inv

    return f


def nonlinear_dynamics(state, v, params: PendulumParams) -> np.ndarray:
    """d(state)/dt of the cart-pendulum from eqs. (1)-(4) and (12), no small-angle approximation.

    The mass-matrix form of :func:`dynamics_kernel` with F = G v and no external torque.

    Parameters
    ----------
    state : array_like, shape (4,) or (..., 4)
        (x, θ, dx/dt, dθ/dt); a leading batch shape is allowed.
    v : float or array_like broadcastable to the batch shape
        Motor voltage [V]; it may not enlarge the batch (one state with three voltages is refused).
    params : PendulumParams

    Returns
    -------
    ndarray, same shape as ``state``

    Raises
    ------
    TypeError
        If ``params`` is not a PendulumParams.
    ValueError
        If ``state`` or ``v`` is not finite real numbers, or has the wrong shape.

    Examples
    --------
    Near the upright equilibrium the nonlinear model and its linearisation (23)-(24) agree:

    >>> from invpend.plant import paper
    >>> p = paper.table1()
    >>> A, B = linear_model(p)
    >>> x = np.array([0.0, 1e-4, 0.0, 0.0])
    >>> bool(np.allclose(nonlinear_dynamics(x, 0.5, p), A @ x + B[:, 0] * 0.5, rtol=1e-6, atol=1e-9))
    True
    >>> round(float(nonlinear_dynamics([0.0, 0.1, 0.0, 0.0], 0.0, p)[3]), 3)   # d²θ/dt² at 0.1 rad [rad/s²]
    3.784
    """
    p = _check_params(params)
    s = _finite_array("state", state)
    if s.shape[-1:] != (4,):
        raise ValueError(f"state must have 4 components (x, theta, dx/dt, dtheta/dt), got shape {s.shape}")
    v = _finite_array("v", v)
    try:
        batch = np.broadcast_shapes(s.shape[:-1], v.shape)
    except ValueError:
        batch = None
    if batch != s.shape[:-1]:
        raise ValueError(f"v must broadcast to the batch shape {s.shape[:-1]} of state, got shape {v.shape}")
    y = tuple(np.moveaxis(s, -1, 0))
    return np.stack(np.broadcast_arrays(*dynamics_kernel(MassMatrixForm.of(p))(y, p.G * v, 0.0)), axis=-1)


def _finite_array(name, value) -> np.ndarray:
    if value is None or isinstance(value, (str, bytes)):
        raise ValueError(f"{name} must be finite real numbers, got {value!r}")
    try:
        a = np.asarray(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be finite real numbers, got {value!r}") from None
    if a.dtype.kind not in "biuf" or a.dtype.kind == "b":
        raise ValueError(f"{name} must be finite real numbers, got {value!r}")
    a = a.astype(float)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return a


def period_from_inertia(J: float, m: float, L: float, g: float = 9.8, printed: bool = False) -> float:
    """Eq. (27): the small-amplitude undamped period of the hanging pendulum.

    ``printed=True`` evaluates the printed formula (no 2π).

    ``J`` [kg m^2] is the inertia about the centre of mass, ``m`` [kg] and ``L`` [m] the pendulum's mass and
    centre-of-mass distance, ``g`` [m/s^2] gravity; the result is in seconds.
    """
    J, m, L, g = _positive("J", J), _positive("m", m), _positive("L", L), _positive("g", g)
    root = math.sqrt((J + m * L**2) / (m * g * L))
    return root if printed else 2 * math.pi * root


def pendulum_damping_ratio(J: float, eps: float, m: float, L: float, g: float = 9.8) -> float:
    """Damping ratio of the hanging pendulum (J + m L²) θ'' + ε θ' + m g L θ = 0.

    ζ_p = ε / (2 sqrt((J + m L²) m g L)); ζ_p ≥ 1 means no swing at all.

    ``J`` [kg m^2], ``eps`` (ε) [kg m^2/s], ``m`` [kg], ``L`` [m] and ``g`` [m/s^2] as in
    :class:`invpend.plant.params.PendulumParams`.
    """
    J, m, L, g = _positive("J", J), _positive("m", m), _positive("L", L), _positive("g", g)
    eps = _nonneg("eps", eps)
    return eps / (2.0 * math.sqrt((J + m * L**2) * m * g * L))
