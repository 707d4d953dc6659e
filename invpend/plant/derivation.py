"""Equations (1)-(26) of the paper, derived step by step with SymPy.

Sections 3 and 4 of Matsuzaka (1990): the Newton-Euler equations of cart and pendulum
(1)-(4), the DC servo, pulley and belt (5)-(14), the linearisation (15)-(22) and the
state equations (23)-(26).

Two dictionaries keyed by the paper's equation numbers are the heart of the module:

- :func:`equations` -- each equation *derived* here from the ones before it (or stated,
  when the paper states a physical law or a definition), corrected where the print is wrong;
- :func:`printed_equations` -- each equation *as printed* (transcribed once, in SymPy).

:func:`compare_printed` holds one against the other and returns, for every number, the
simplified difference of the two residuals (lhs - rhs): zero where the print holds.
Where it does not (Δ below (24), the symbol ``u`` in (18)), both forms stay available.

Independent routes to the same model: :func:`lagrange_eom` (Euler-Lagrange, no reaction
forces) against :func:`newton_euler_eom` (eliminating H and V from (1)-(4)), and
:func:`jacobian_state_matrices` (Jacobian of the nonlinear model at the upright equilibrium)
against :func:`state_matrices` (solving (21)-(22)).

Everything heavy is cached: the first call of :func:`equations` costs well under a second.
State order is the paper's (20): (x, θ, dx/dt, dθ/dt); θ > 0 leans towards +x.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types

import sympy as sp

__all__ = [
    "symbols",
    "newton_euler",
    "pivot_forces",
    "newton_euler_eom",
    "lagrange_eom",
    "energy",
    "mass_matrix_form",
    "drive_system",
    "motor_groups",
    "belt_force",
    "transfer_function",
    "linearisation",
    "delta",
    "printed_delta",
    "state_matrices",
    "printed_state_matrices",
    "compare_state_matrices",
    "nonlinear_state_derivative",
    "jacobian_state_matrices",
    "equations",
    "printed_equations",
    "EquationCheck",
    "compare_printed",
    "residual",
    "is_zero",
    "solve_linear",
    "state_matrices_function",
    "RatioCheck",
    "structural_ratios",
    "implied_parameters",
    "show",
]


# ---------------------------------------------------------------------------
# symbols
# ---------------------------------------------------------------------------


@functools.lru_cache(maxsize=None)
def symbols() -> types.SimpleNamespace:
    """All SymPy symbols of sections 3-4, with the paper's names.

    Returns
    -------
    types.SimpleNamespace
        ``t``; the coordinates ``x``, ``theta`` (functions of t); the state ``x1``..``x4``
        (functions of t, eq. (20)) and plain state symbols ``X1``..``X4`` for Jacobians;
        pendulum ``m, L, J, eps, g``; cart ``M1, mu1``; forces ``F, H, V``; drive (5)-(12)
        ``v, i, Ra, Ks, Kt, Tm, omega_m, omega, I, f, r, T, n``; the groups of (12)
        ``M, mu, G``; Laplace ``s``; the OCR'd ``u`` of printed (18); the matrix symbols
        ``A, B, xvec`` of (25)-(26); ``Delta`` (the symbol Δ).
    """
    ns = types.SimpleNamespace()
    ns.t = sp.Symbol("t", real=True)
    pos = dict(positive=True)
    nonneg = dict(nonnegative=True)
    ns.m, ns.L, ns.J, ns.g = sp.symbols("m L J g", **pos)
    ns.eps = sp.Symbol("varepsilon", **nonneg)
    ns.M1 = sp.Symbol("M_1", **pos)
    ns.mu1 = sp.Symbol("mu_1", **nonneg)
    ns.F, ns.H, ns.V = sp.symbols("F H V", real=True)
    ns.x = sp.Function("x", real=True)(ns.t)
    ns.theta = sp.Function("theta", real=True)(ns.t)
    ns.state_functions = tuple(sp.Function(f"x_{k}", real=True)(ns.t) for k in range(1, 5))
    ns.x1, ns.x2, ns.x3, ns.x4 = ns.state_functions
    ns.state_symbols = sp.symbols("x_1:5", real=True)
    ns.X1, ns.X2, ns.X3, ns.X4 = ns.state_symbols
    # drive system (5)-(12)
    ns.v, ns.i = sp.symbols("v i", real=True)
    ns.Ra, ns.Ks, ns.Kt = sp.symbols("R_a K_s K_t", **pos)
    ns.Tm, ns.T = sp.symbols("T_m T", real=True)
    ns.omega_m = sp.Function("omega_m", real=True)(ns.t)
    ns.omega = sp.Function("omega", real=True)(ns.t)
    ns.I, ns.r, ns.n = sp.symbols("I r n", **pos)
    ns.f = sp.Symbol("f", **nonneg)
    ns.M = sp.Symbol("M", **pos)
    ns.mu = sp.Symbol("mu", **nonneg)
    ns.G = sp.Symbol("G", **pos)
    ns.s = sp.Symbol("s")
    ns.Xs = sp.Function("x")(ns.s)  # Laplace transforms x(s), v(s) of (13)
    ns.Vs = sp.Function("v")(ns.s)
    ns.u = sp.Symbol("u")  # printed in (18) where μ belongs (OCR or print)
    ns.Delta = sp.Symbol("Delta", positive=True)
    ns.A = sp.MatrixSymbol("A", 4, 4)
    ns.B = sp.MatrixSymbol("B", 4, 1)
    ns.xvec = sp.MatrixSymbol("x", 4, 1)
    return ns


def _d(expr, k=1):
    s = symbols()
    return sp.Derivative(expr, (s.t, k)) if k > 1 else sp.Derivative(expr, s.t)


def residual(eq):
    """lhs - rhs of an equation (element-wise for a matrix equation), with derivatives done.

    ``eq`` is a ``sympy.Eq`` (or a Matrix equation) or an expression taken as = 0.
    """
    lhs, rhs = eq.lhs, eq.rhs
    if isinstance(lhs, sp.MatrixBase) or isinstance(rhs, sp.MatrixBase):
        return (sp.Matrix(lhs) - sp.Matrix(rhs)).doit()
    return sp.expand((lhs - rhs).doit())


def _pythagoras(expr):
    """Expand and apply sin²θ + cos²θ = 1 (cheaper than trigsimp for these expressions)."""
    th = symbols().theta
    e = sp.expand(expr)
    return sp.expand(e.subs(sp.sin(th) ** 2, 1 - sp.cos(th) ** 2))


def _reduce(expr):
    """Expand, use sin²θ + cos²θ = 1, and cancel: zero exactly when ``expr`` is zero here."""
    e = sp.expand(expr)
    if e == 0:
        return e
    if e.has(sp.sin, sp.cos):
        e = _pythagoras(e)
        if e.has(sp.sin, sp.cos):  # pragma: no cover - not needed by eqs. (1)-(26)
            e = sp.expand(sp.trigsimp(e))
    return sp.cancel(e) if e != 0 else e


def solve_linear(eq, unknown):
    """Solve an equation (or an expression = 0) that is linear in ``unknown``.

    Much cheaper than ``sympy.solve`` for the one-unknown linear steps of (9)-(17).

    ``eq`` is a ``sympy.Eq`` or an expression taken as = 0; ``unknown`` the symbol or function solved for.

    Raises
    ------
    ValueError
        If the equation does not contain ``unknown`` or is not linear in it.

    Examples
    --------
    >>> import sympy as sp
    >>> a, u = sp.symbols("a u")
    >>> solve_linear(sp.Eq(2 * u + a, 0), u)
    -a/2
    """
    r = sp.expand(residual(eq) if isinstance(eq, sp.Equality) else eq)
    a = sp.diff(r, unknown)
    if a == 0 or sp.diff(a, unknown) != 0:
        raise ValueError(f"the equation must be linear in {unknown}, got {r} = 0")
    return sp.expand(-r.subs(unknown, 0) / a)


def _simplify(expr):
    """Cheap but sufficient simplification for the expressions of this module (factored)."""
    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(_simplify)
    e = _reduce(expr)
    return sp.factor(e) if e != 0 else e


def is_zero(expr) -> bool:
    """True if ``expr`` (a scalar or a matrix) simplifies to zero.

    Examples
    --------
    >>> import sympy as sp
    >>> th = sp.Symbol("theta")
    >>> is_zero(sp.sin(th)**2 + sp.cos(th)**2 - 1), is_zero(sp.sin(th))
    (True, False)
    """
    if isinstance(expr, sp.MatrixBase):
        return all(_reduce(entry) == 0 for entry in expr)
    return _reduce(expr) == 0


# ---------------------------------------------------------------------------
# section 3.1: Newton-Euler (1)-(4) and the nonlinear equations of motion
# ---------------------------------------------------------------------------


@functools.lru_cache(maxsize=None)
def _newton_euler():
    s = symbols()
    # centre of mass of the pendulum: θ > 0 leans towards +x, θ = 0 upright
    xc = s.x + s.L * sp.sin(s.theta)
    yc = s.L * sp.cos(s.theta)
    # torque about the centre of mass of the pivot forces (H, V) acting on the pendulum at
    # the pivot, which sits at (x, 0), i.e. at -(L sin θ, L cos θ) from the centre of mass.
    # z-torque (counter-clockwise) = r_x F_y - r_y F_x; θ grows clockwise, so the torque in
    # the θ direction is its negative.
    rx, ry = -s.L * sp.sin(s.theta), -s.L * sp.cos(s.theta)
    torque_theta = -(rx * s.V - ry * s.H)
    eqs = {
        1: sp.Eq(s.M1 * _d(s.x, 2) + s.mu1 * _d(s.x), s.F - s.H),
        2: sp.Eq(s.J * _d(s.theta, 2) + s.eps * _d(s.theta), sp.expand(torque_theta)),
        3: sp.Eq(s.m * _d(xc, 2), s.H),
        4: sp.Eq(s.m * _d(yc, 2), s.V - s.m * s.g),
    }
    return eqs, xc, yc


def newton_euler() -> dict:
    """Eqs. (1)-(4): Newton-Euler for the cart (1) and the pendulum (2)-(4).

    (1) cart, horizontal; (2) pendulum, rotation about its centre of mass, with the
    right-hand side built from the torque r × (H, V) of the pivot forces (so the printed
    sign convention of (2) is derived, not assumed); (3), (4) pendulum centre of mass at
    (x + L sin θ, L cos θ), horizontal and vertical.

    Returns
    -------
    dict
        {1: Eq, 2: Eq, 3: Eq, 4: Eq}; the second derivatives in (3)-(4) are unevaluated,
        as printed.
    """
    return dict(_newton_euler()[0])


@functools.lru_cache(maxsize=None)
def pivot_forces() -> dict:
    """H and V from eqs. (3) and (4), derivatives carried out.

    Returns
    -------
    dict
        {"H": expression, "V": expression} in x, θ and their derivatives.
    """
    s = symbols()
    eqs = newton_euler()
    H = sp.expand(eqs[3].lhs.doit())
    V = sp.expand(eqs[4].lhs.doit() + s.m * s.g)
    return {"H": H, "V": V}


@functools.lru_cache(maxsize=None)
def newton_euler_eom(drive: bool = True) -> tuple:
    """Nonlinear equations of motion: eliminate H and V from (1)-(4) (or (12), (2)-(4)).

    Parameters
    ----------
    drive : bool
        If True (default) the cart obeys (12), M x'' + μ x' = G v - H (cart plus drive);
        if False it obeys (1), M1 x'' + μ1 x' = F - H.

    Returns
    -------
    tuple of two sympy expressions
        Residuals (= 0) of the cart equation and of the pendulum equation (2), in the sign
        convention "inertia terms first": (M + m) x'' + m L cos θ θ'' - m L sin θ θ'^2 + μ x'
        - G v and (J + m L^2) θ'' + m L cos θ x'' + ε θ' - m g L sin θ.
    """
    s = symbols()
    hv = pivot_forces()
    cart = drive_system()[12] if drive else newton_euler()[1]
    r_cart = residual(cart).subs(s.H, hv["H"])
    r_pend = residual(newton_euler()[2]).subs({s.H: hv["H"], s.V: hv["V"]})
    return sp.expand(r_cart), _pythagoras(r_pend)


@functools.lru_cache(maxsize=None)
def lagrange_eom(drive: bool = True) -> tuple:
    """The nonlinear equations of motion by Euler-Lagrange, independent of (1)-(4).

    Kinetic energy of cart (M1 or M), pendulum centre of mass and pendulum rotation (J);
    potential energy m g L cos θ; generalised forces F - μ1 x' (or G v - μ x') on x and
    -ε θ' on θ. No reaction force appears.

    Parameters
    ----------
    drive : bool
        As in :func:`newton_euler_eom`.

    Returns
    -------
    tuple of two sympy expressions
        d/dt ∂L/∂q' - ∂L/∂q - Q_q for q = x and q = θ (each = 0).
    """
    s = symbols()
    fric, force = (s.mu, s.G * s.v) if drive else (s.mu1, s.F)
    xd, thd = _d(s.x), _d(s.theta)
    kinetic, potential = energy(drive)
    lag = kinetic - potential
    out = []
    for q, Q in ((s.x, force - fric * xd), (s.theta, -s.eps * thd)):
        el = sp.diff(sp.diff(lag, sp.diff(q, s.t)), s.t) - sp.diff(lag, q) - Q
        out.append(_pythagoras(el))
    return tuple(out)


@functools.lru_cache(maxsize=None)
def energy(drive: bool = True) -> tuple:
    """Kinetic and potential energy of the Lagrangian route (:func:`lagrange_eom`).

    Parameters
    ----------
    drive : bool
        Cart mass M (True, eq. (12)) or M1 (False, eq. (1)).

    Returns
    -------
    kinetic, potential : sympy expressions
        ½ M x'^2 + ½ m |d/dt (x + L sin θ, L cos θ)|^2 + ½ J θ'^2 and m g L cos θ.
    """
    s = symbols()
    _, xc, yc = _newton_euler()
    mass = s.M if drive else s.M1
    xd, thd = _d(s.x).doit(), _d(s.theta).doit()
    kinetic = (mass * xd**2 + s.m * (_d(xc).doit() ** 2 + _d(yc).doit() ** 2) + s.J * thd**2) / 2
    return sp.collect(_pythagoras(kinetic), [xd**2, thd**2]), s.m * s.g * yc


@functools.lru_cache(maxsize=None)
def mass_matrix_form(drive: bool = True) -> tuple:
    """The nonlinear model as M(θ) (x'', θ'') = rhs, from :func:`newton_euler_eom`.

    ``drive`` as in :func:`newton_euler_eom`: True (default) for the cart with its drive, eq. (12); False
    for eq. (1), the cart alone with the force F.

    Returns
    -------
    mass : sympy.Matrix (2, 2)
    rhs : sympy.Matrix (2, 1)
    """
    s = symbols()
    acc = [_d(s.x, 2).doit(), _d(s.theta, 2).doit()]
    res = sp.Matrix(newton_euler_eom(drive))
    mass = res.jacobian(acc)
    rhs = sp.expand(-(res - mass * sp.Matrix(acc)))
    return sp.ImmutableMatrix(mass.applyfunc(sp.factor)), sp.ImmutableMatrix(rhs)


# ---------------------------------------------------------------------------
# section 3.2: the drive system (5)-(14)
# ---------------------------------------------------------------------------


@functools.lru_cache(maxsize=None)
def motor_groups() -> dict:
    """The groups defined below (11): M, μ and G as combinations of motor constants.

    Returns
    -------
    dict
        {"M": M1 + I/r^2, "mu": μ1 + f/r^2 + n^2 Ks Kt/(r^2 Ra), "G": n Kt/(r Ra)}, each read
        off the derived eq. (11) as the coefficient of x'', of x' and of v.
    """
    s = symbols()
    r11 = residual(_drive()[11])
    return {
        "M": sp.expand(r11.coeff(_d(s.x, 2).doit())),
        "mu": sp.expand(r11.coeff(_d(s.x).doit())),
        "G": sp.factor(-r11.coeff(s.v)),
    }


@functools.lru_cache(maxsize=None)
def belt_force() -> sp.Expr:
    """The belt force on the cart, eq. (9) with (10): F as a function of v, x' and x''.

    Returns
    -------
    sympy expression
        G v - (f/r^2 + n^2 Ks Kt/(r^2 Ra)) x' - (I/r^2) x''.
    """
    s = symbols()
    F = sp.expand(_drive()[9].rhs.subs(s.omega, _d(s.x) / s.r).doit())
    gain = F.coeff(s.v)
    if not is_zero(gain - motor_groups()["G"]):  # pragma: no cover - a property of (9)
        raise AssertionError("the coefficient of v in (9) is not G")
    return sp.expand(F - gain * s.v + s.G * s.v)


@functools.lru_cache(maxsize=None)
def _drive() -> dict:
    s = symbols()
    ne = newton_euler()
    eqs = {
        5: sp.Eq(s.v, s.Ra * s.i + s.Ks * s.omega_m),
        6: sp.Eq(s.Tm, s.Kt * s.i),
        7: sp.Eq(s.T, s.I * _d(s.omega) + s.f * s.omega + s.r * s.F),
        8: sp.Eq(s.omega_m * s.Tm, s.omega * s.T),
    }
    ratio = {s.omega_m: s.n * s.omega}  # n = ω_m/ω, the reduction ratio
    # (9): solve (7) for F; T from (8), T_m from (6), i from (5)
    F7 = solve_linear(eqs[7], s.F)
    T8 = solve_linear(eqs[8].subs(ratio), s.T)
    i5 = solve_linear(eqs[5].subs(ratio), s.i)
    F9 = sp.expand(F7.subs(s.T, T8).subs(s.Tm, eqs[6].rhs).subs(s.i, i5))
    eqs[9] = sp.Eq(s.F, sp.collect(F9, [s.v, s.omega, _d(s.omega)]))
    eqs[10] = sp.Eq(_d(s.x), s.r * s.omega)
    # (11): (1) with F from (9) and ω = x'/r from (10), everything but -H on the left
    omega10 = solve_linear(eqs[10], s.omega)
    r1 = residual(ne[1]).subs(s.F, F9).subs(s.omega, omega10).doit()
    r1 = sp.expand(r1)
    gv = -r1.coeff(s.v) * s.v
    lhs11 = sp.collect(sp.expand(r1 + gv - s.H), [_d(s.x, 2).doit(), _d(s.x).doit()])
    eqs[11] = sp.Eq(lhs11, gv - s.H)
    return eqs


@functools.lru_cache(maxsize=None)
def drive_system() -> dict:
    """Eqs. (5)-(14): DC servo, pulley, belt, the equivalent cart (12), (13) and (14).

    (5) armature circuit, (6) motor torque, (7) pulley shaft, (8) power transmission with
    n = ω_m/ω, (9) the belt force (derived: solve (7) for F, substitute (8), (6), (5)),
    (10) belt kinematics, (11) = (1) with (9)-(10), (12) = (11) with the groups of
    :func:`motor_groups`, (13) the transfer function x(s)/v(s) of (12) with H = 0 (no
    pendulum, m = 0 in (3)), (14) F = G v from comparing (1) and (12).

    Returns
    -------
    dict
        {5: Eq, ..., 14: Eq}.

    Notes
    -----
    (14) holds for the *equivalent* cart of (12): (1) with M1, μ1 replaced by M, μ. The force
    the belt actually exerts on the cart is :func:`belt_force`, which differs from G v by
    the pulley's inertia and friction terms (they were moved into M and μ).
    """
    s = symbols()
    eqs = dict(_drive())
    grp = motor_groups()
    # (12): replace the groups by M, μ, G
    r11 = residual(eqs[11])
    xdd, xd = _d(s.x, 2).doit(), _d(s.x).doit()
    if not is_zero(r11 - (grp["M"] * xdd + grp["mu"] * xd - grp["G"] * s.v + s.H)):
        raise AssertionError("eq. (11) is not M x'' + μ x' - G v + H")  # pragma: no cover
    eqs[12] = sp.Eq(s.M * _d(s.x, 2) + s.mu * _d(s.x), s.G * s.v - s.H)
    # (13): no pendulum (m = 0 in (3) gives H = 0); x = X e^{st}, v = V e^{st}
    H_no_pendulum = newton_euler()[3].lhs.subs(s.m, 0)
    r12 = residual(eqs[12]).subs(s.H, H_no_pendulum)
    est = sp.exp(s.s * s.t)
    r12s = sp.expand(sp.powsimp(sp.expand(r12.subs({s.x: s.Xs * est, s.v: s.Vs * est}).doit() / est)))
    Xs = solve_linear(r12s, s.Xs)
    eqs[13] = sp.Eq(s.Xs / s.Vs, sp.factor(Xs / s.Vs))
    # (14): (1) read with the equivalent M, μ against (12)
    one_eq = residual(newton_euler()[1]).subs({s.M1: s.M, s.mu1: s.mu})
    F14 = solve_linear(one_eq - residual(eqs[12]), s.F)
    eqs[14] = sp.Eq(s.F, F14)
    return eqs


@functools.lru_cache(maxsize=None)
def transfer_function() -> sp.Expr:
    """Eq. (13): x(s)/v(s) = G / (s (s M + μ)) of the cart without the pendulum."""
    return drive_system()[13].rhs


# ---------------------------------------------------------------------------
# section 4: linearisation (15)-(22) and state equations (23)-(26)
# ---------------------------------------------------------------------------


@functools.lru_cache(maxsize=None)
def linearisation() -> dict:
    """Eqs. (15)-(22): small-angle model and its first-order form.

    (15) sin θ ≈ θ, cos θ ≈ 1 (a matrix equation of the two approximations);
    (16), (17) = (3), (4) under (15); (18) = (12) with H from (16); (19) = (2) under (15)
    with V from (17) and H from (16); (20) the state x1..x4; (21), (22) = (18), (19) in the
    state.

    Returns
    -------
    dict
        {15: Eq, ..., 22: Eq}; (18) is written with μ (the print shows ``u``).
    """
    s = symbols()
    ne, dr = newton_euler(), drive_system()
    small = {sp.sin(s.theta): s.theta, sp.cos(s.theta): 1}
    eqs = {15: sp.Eq(sp.Matrix([sp.sin(s.theta), sp.cos(s.theta)]), sp.Matrix([s.theta, 1]))}
    H16 = sp.expand(ne[3].lhs.subs(small).doit())
    eqs[16] = sp.Eq(H16, s.H)
    r4 = ne[4].lhs.subs(small).doit() - ne[4].rhs
    eqs[17] = sp.Eq(sp.expand(-r4), 0)
    V17 = solve_linear(eqs[17], s.V)
    xdd, thdd = _d(s.x, 2).doit(), _d(s.theta, 2).doit()
    xd, thd = _d(s.x).doit(), _d(s.theta).doit()
    r18 = sp.expand(residual(dr[12]).subs(s.H, H16))
    eqs[18] = sp.Eq(sp.collect(r18 + s.G * s.v, [xdd, xd, thdd]), s.G * s.v)
    r19 = sp.expand(residual(ne[2]).subs(small).subs({s.V: V17, s.H: H16}))
    grav = -r19.coeff(s.theta) * s.theta
    eqs[19] = sp.Eq(sp.collect(r19 + grav, [xdd, thdd, thd]), grav)
    state = sp.Matrix(s.state_functions)
    eqs[20] = sp.Eq(state, sp.Matrix([s.x, s.theta, xd, thd]))
    to_state = {xdd: _d(s.x3).doit(), thdd: _d(s.x4).doit(), xd: s.x3, thd: s.x4, s.x: s.x1, s.theta: s.x2}
    x3d, x4d = to_state[xdd], to_state[thdd]
    r21 = sp.expand(r18.subs(to_state))
    r22 = sp.expand(r19.subs(to_state))
    lhs21 = r21.coeff(x3d) * x3d + r21.coeff(x4d) * x4d
    lhs22 = r22.coeff(x3d) * x3d + r22.coeff(x4d) * x4d
    eqs[21] = sp.Eq(lhs21, sp.expand(lhs21 - r21))
    eqs[22] = sp.Eq(lhs22, sp.expand(lhs22 - r22))
    return eqs


@functools.lru_cache(maxsize=None)
def delta() -> sp.Expr:
    """Δ, corrected: the determinant of the mass matrix of (21)-(22).

    Δ = (m + M)(J + m L^2) - m^2 L^2 = (m + M) J + m M L^2 (printed: (m + M) J + m L^2).
    """
    return sp.expand(_mass_matrix_21_22()[0].det())


def printed_delta() -> sp.Expr:
    """Δ as printed below eq. (24): (m + M) J + m L^2 (dimensionally inconsistent).

    Examples
    --------
    >>> import sympy as sp
    >>> s = symbols()
    >>> sp.expand(printed_delta() - (s.m + s.M) * s.J)   # the print has m L², not m M L²
    L**2*m
    """
    s = symbols()
    return (s.m + s.M) * s.J + s.m * s.L**2


@functools.lru_cache(maxsize=None)
def _mass_matrix_21_22():
    s = symbols()
    lin = linearisation()
    x3d, x4d = _d(s.x3).doit(), _d(s.x4).doit()
    res = sp.Matrix([residual(lin[21]), residual(lin[22])])
    mass = res.jacobian([x3d, x4d])
    forcing = sp.expand(-(res - mass * sp.Matrix([x3d, x4d])))  # = rhs of (21)-(22)
    to_sym = dict(zip(s.state_functions, s.state_symbols))
    return sp.ImmutableMatrix(mass), sp.ImmutableMatrix(forcing.subs(to_sym))


@functools.lru_cache(maxsize=None)
def state_matrices(keep_delta: bool = False) -> tuple:
    """Eqs. (23)-(24), derived: A and B of dx/dt = A x + B v by solving (21)-(22).

    Parameters
    ----------
    keep_delta : bool
        If True, each entry is written as numerator/Δ with the symbol Δ (the printed layout);
        otherwise Δ is expanded (corrected Δ = (m + M) J + m M L^2).

    Returns
    -------
    A : sympy.Matrix (4, 4)
    B : sympy.Matrix (4, 1)
    """
    s = symbols()
    mass, forcing = _mass_matrix_21_22()
    d = delta()
    # Cramer's rule: mass^-1 = adj(mass)/Δ
    acc_times_delta = sp.expand(mass.adjugate() * forcing)
    X = sp.Matrix(s.state_symbols)
    lower_A = acc_times_delta.jacobian(X)
    lower_B = acc_times_delta.jacobian([s.v])
    den = s.Delta if keep_delta else d
    top = sp.Matrix([[0, 0, 1, 0], [0, 0, 0, 1]])
    A = top.col_join(lower_A.applyfunc(lambda e: sp.factor(e) / den))
    B = sp.zeros(2, 1).col_join(lower_B.applyfunc(lambda e: sp.factor(e) / den))
    return sp.ImmutableMatrix(A), sp.ImmutableMatrix(B)


@functools.lru_cache(maxsize=None)
def printed_state_matrices(keep_delta: bool = False) -> tuple:
    """Eqs. (23)-(24) as printed (numerators transcribed), with the printed Δ.

    Parameters
    ----------
    keep_delta : bool
        If True, entries are numerator/Δ with the symbol Δ; otherwise the printed
        Δ = (m + M) J + m L^2 is substituted.

    Returns
    -------
    A : sympy.Matrix (4, 4)
    B : sympy.Matrix (4, 1)
    """
    s = symbols()
    m, L, J, g, eps, M, mu, G = s.m, s.L, s.J, s.g, s.eps, s.M, s.mu, s.G
    D = s.Delta if keep_delta else printed_delta()
    A = sp.Matrix(
        [
            [0, 0, 1, 0],
            [0, 0, 0, 1],
            [0, -(m**2) * L**2 * g / D, -mu * (J + m * L**2) / D, m * L * eps / D],
            [0, (m + M) * m * g * L / D, m * L * mu / D, -eps * (m + M) / D],
        ]
    )
    B = sp.Matrix([0, 0, (J + m * L**2) / D * G, -m * L / D * G])
    return sp.ImmutableMatrix(A), sp.ImmutableMatrix(B)


def compare_state_matrices() -> list:
    """Eqs. (23)-(24), term by term: printed entry against derived entry.

    Returns
    -------
    list of dict
        One per non-trivial entry ("A32", ..., "B4"), with keys ``printed``, ``derived``
        (both with the symbol Δ), ``numerator_difference`` (printed - derived numerator,
        simplified), ``difference`` (printed - derived with each one's own Δ substituted,
        factored) and ``holds`` (whether that difference is zero).
    """
    s = symbols()
    Ap, Bp = printed_state_matrices(keep_delta=True)
    Ad, Bd = state_matrices(keep_delta=True)
    out = []
    subs_p, subs_d = {s.Delta: printed_delta()}, {s.Delta: delta()}
    for name, P, D in (("A", Ap, Ad), ("B", Bp, Bd)):
        for k in range(P.rows):
            for j in range(P.cols):
                if P[k, j] == 0 and D[k, j] == 0 or k < 2:
                    continue
                label = f"{name}{k + 1}{j + 1}" if name == "A" else f"B{k + 1}"
                num_diff = _simplify((P[k, j] - D[k, j]) * s.Delta)
                diff = sp.factor(sp.cancel(P[k, j].subs(subs_p) - D[k, j].subs(subs_d)))
                out.append(
                    dict(entry=label, printed=P[k, j], derived=D[k, j],
                         numerator_difference=num_diff, difference=diff, holds=diff == 0)
                )
    return out


@functools.lru_cache(maxsize=None)
def nonlinear_state_derivative() -> sp.Matrix:
    """The nonlinear model (12), (2)-(4) as d(x1..x4)/dt = f(x1..x4, v), no small angles.

    Returns
    -------
    sympy.Matrix (4, 1)
        In the plain state symbols ``X1..X4`` (see :func:`symbols`) and v.
    """
    s = symbols()
    mass, rhs = mass_matrix_form(drive=True)
    acc = mass.LUsolve(rhs)
    xd, thd = _d(s.x).doit(), _d(s.theta).doit()
    to_sym = {xd: s.X3, thd: s.X4}
    acc = acc.subs(to_sym).subs({s.x: s.X1, s.theta: s.X2})
    return sp.ImmutableMatrix([s.X3, s.X4, sp.together(acc[0]), sp.together(acc[1])])


@functools.lru_cache(maxsize=None)
def jacobian_state_matrices() -> tuple:
    """A and B as the Jacobian of the nonlinear model at the upright equilibrium.

    ∂f/∂x and ∂f/∂v at x = 0, v = 0 of the model of :func:`nonlinear_state_derivative`, whose
    accelerations are M(θ)⁻¹ r (:func:`mass_matrix_form`). By the product rule their derivative
    is ∂(M⁻¹) r + M⁻¹ ∂r, and r = 0 at the equilibrium, so it is M(0)⁻¹ ∂r there: the same
    matrices as differentiating the solved accelerations, without their large quotients. This
    route skips (15)-(22) altogether and must give (23)-(24) with the corrected Δ.

    Returns
    -------
    A : sympy.Matrix (4, 4)
    B : sympy.Matrix (4, 1)
    """
    s = symbols()
    mass, rhs = mass_matrix_form(drive=True)
    xd, thd = _d(s.x).doit(), _d(s.theta).doit()
    to_plain = {s.x: s.X1, s.theta: s.X2}
    rhs = rhs.subs({xd: s.X3, thd: s.X4}).subs(to_plain)
    at0 = {**{xi: 0 for xi in s.state_symbols}, s.v: 0}
    if not is_zero(rhs.subs(at0)):  # pragma: no cover - the model's own equilibrium
        raise ValueError("x = 0, v = 0 is not an equilibrium of the nonlinear model")
    mass0_inv = mass.subs(to_plain).subs(at0).inv()
    kinematics = sp.Matrix([[0, 0, 1, 0], [0, 0, 0, 1]])
    A = sp.Matrix.vstack(kinematics, mass0_inv * rhs.jacobian(s.state_symbols).subs(at0)).applyfunc(_simplify)
    B = sp.Matrix.vstack(sp.zeros(2, 1), mass0_inv * rhs.jacobian([s.v]).subs(at0)).applyfunc(_simplify)
    return sp.ImmutableMatrix(A), sp.ImmutableMatrix(B)


# ---------------------------------------------------------------------------
# all equations by number, printed and derived
# ---------------------------------------------------------------------------


def _state_space_equations(A, B) -> dict:
    s = symbols()
    return {
        23: sp.Eq(s.A, A, evaluate=False),
        24: sp.Eq(s.B, B, evaluate=False),
    }


@functools.lru_cache(maxsize=None)
def _equations() -> dict:
    s = symbols()
    eqs = {}
    eqs.update(newton_euler())
    eqs.update(drive_system())
    eqs.update(linearisation())
    A, B = state_matrices(keep_delta=False)
    eqs.update(_state_space_equations(A, B))
    eqs[25] = sp.Eq(sp.Derivative(s.xvec, s.t), s.A * s.xvec + s.B * s.v, evaluate=False)
    eqs[26] = sp.Eq(s.xvec, sp.Transpose(sp.Matrix([list(s.state_functions)])), evaluate=False)
    return eqs


def equations() -> dict:
    """Eqs. (1)-(26), derived (and corrected where the print is wrong).

    Returns
    -------
    dict
        {1: sympy.Eq, ..., 26: sympy.Eq}. (15) and (20) are matrix equations; (23)-(24) equate
        the matrix symbols A, B to the derived matrices (corrected Δ expanded); (25) is
        dx/dt = A x + B v with the matrix symbols; (26) defines x.
    """
    return dict(_equations())


@functools.lru_cache(maxsize=None)
def _printed() -> dict:
    s = symbols()
    m, L, J, g, eps, M1, mu1, F, H, V = s.m, s.L, s.J, s.g, s.eps, s.M1, s.mu1, s.F, s.H, s.V
    x, th, t, v = s.x, s.theta, s.t, s.v
    Ra, Ks, Kt, I, f, r, n, om = s.Ra, s.Ks, s.Kt, s.I, s.f, s.r, s.n, s.omega
    M, mu, G = s.M, s.mu, s.G
    x1, x2, x3, x4 = s.state_functions
    d = _d
    eqs = {
        1: sp.Eq(M1 * d(x, 2) + mu1 * d(x), F - H),
        2: sp.Eq(J * d(th, 2) + eps * d(th), V * L * sp.sin(th) - H * L * sp.cos(th)),
        3: sp.Eq(m * d(x + L * sp.sin(th), 2), H),
        4: sp.Eq(m * d(L * sp.cos(th), 2), V - m * g),
        5: sp.Eq(v, Ra * s.i + Ks * s.omega_m),
        6: sp.Eq(s.Tm, Kt * s.i),
        7: sp.Eq(s.T, I * d(om) + f * om + r * F),
        8: sp.Eq(s.omega_m * s.Tm, om * s.T),
        # (9), second line (the first line, F = -(I/r) ω' - (f/r) ω + T/r, is (7) solved for F)
        9: sp.Eq(F, n * Kt / (r * Ra) * v - (f / r + n**2 * Ks * Kt / (r * Ra)) * om - I / r * d(om)),
        10: sp.Eq(d(x), r * om),
        11: sp.Eq((M1 + I / r**2) * d(x, 2) + (mu1 + f / r**2 + n**2 * Ks * Kt / (r**2 * Ra)) * d(x),
                  n * Kt / (r * Ra) * v - H),
        12: sp.Eq(M * d(x, 2) + mu * d(x), G * v - H),
        13: sp.Eq(s.Xs / s.Vs, G / (s.s * (s.s * M + mu))),
        14: sp.Eq(F, G * v),
        15: sp.Eq(sp.Matrix([sp.sin(th), sp.cos(th)]), sp.Matrix([th, 1])),
        16: sp.Eq(m * d(x, 2) + m * L * d(th, 2), H),
        17: sp.Eq(V - m * g, 0),
        18: sp.Eq((m + M) * d(x, 2) + s.u * d(x) + m * L * d(th, 2), G * v),
        19: sp.Eq(m * L * d(x, 2) + (J + m * L**2) * d(th, 2) + eps * d(th), m * g * L * th),
        20: sp.Eq(sp.Matrix([x1, x2, x3, x4]), sp.Matrix([x, th, d(x), d(th)])),
        21: sp.Eq((m + M) * d(x3) + m * L * d(x4), G * v - mu * x3),
        22: sp.Eq(m * L * d(x3) + (J + m * L**2) * d(x4), m * g * L * x2 - eps * x4),
    }
    A, B = printed_state_matrices(keep_delta=False)
    eqs.update(_state_space_equations(A, B))
    eqs[25] = sp.Eq(sp.Derivative(s.xvec, t), s.A * s.xvec + s.B * v, evaluate=False)
    eqs[26] = sp.Eq(s.xvec, sp.Transpose(sp.Matrix([[x1, x2, x3, x4]])), evaluate=False)
    return eqs


def printed_equations() -> dict:
    """Eqs. (1)-(26) as printed in the paper, transcribed in SymPy.

    Transcribed as they stand, including what is wrong: (18) has ``u`` where μ belongs,
    (23)-(24) carry the printed Δ = (m + M) J + m L^2. (9) is its second line; (12)'s group
    definitions are in :func:`motor_groups`.

    Returns
    -------
    dict
        {1: sympy.Eq, ..., 26: sympy.Eq}, same layout as :func:`equations`.
    """
    return dict(_printed())


_KIND = {
    **dict.fromkeys((1, 3, 4, 5, 6, 7, 8, 10), "law"),
    **dict.fromkeys((15, 20, 26), "definition"),
    25: "definition",
}

_NOTES = {
    2: "right-hand side derived from the torque of (H, V) about the centre of mass",
    9: "derived from (7) with (8), (6), (5) and n = ω_m/ω; the printed signs hold",
    11: "derived from (1) with (9) and (10)",
    12: "(11) with the groups M, μ, G of motor_groups()",
    13: "(12) with H = 0 (m = 0 in (3)) and x, v ∝ e^{st}",
    14: "holds for the equivalent cart (1) with M, μ in place of M1, μ1; the belt force itself "
        "is G v - (I/r²) x'' - (f/r² + n² Ks Kt/(r² Ra)) x'",
    16: "(3) under (15)",
    17: "(4) under (15)",
    18: "printed u is μ (OCR or print): equal to the derived equation only with u = μ",
    19: "(2) under (15) with V from (17), H from (16)",
    21: "(18) in the state (20)",
    22: "(19) in the state (20)",
    23: "numerators as printed are right; the printed Δ = (m+M)J + mL² is wrong, "
        "correct Δ = (m+M)J + mML²",
    24: "same Δ as (23)",
    25: "the matrix symbols A, B stand for (23)-(24)",
}


@dataclasses.dataclass(frozen=True)
class EquationCheck:
    """One row of :func:`compare_printed`.

    ``number`` is the paper's equation number, ``kind`` is "law", "definition" or "derived", ``holds``
    whether the printed form equals the derived one, ``difference`` the simplified residual(printed) -
    residual(derived) (0 where it holds) and ``note`` a remark on the print.
    """

    number: int
    kind: str  # "law", "definition" or "derived"
    holds: bool
    difference: object  # simplified residual(printed) - residual(derived): 0 where it holds
    note: str


@functools.lru_cache(maxsize=None)
def _compare_printed() -> tuple:
    printed, derived = _printed(), _equations()
    rows = []
    for k in range(1, 27):
        p, d = printed[k], derived[k]
        if k in (23, 24):
            diff = sp.ImmutableMatrix((p.rhs - d.rhs).applyfunc(_reduce))
            holds = all(e == 0 for e in diff)
        elif k in (25, 26):
            holds = sp.srepr(p) == sp.srepr(d)
            diff = 0 if holds else sp.nan
        else:
            diff = _simplify(residual(p) - residual(d))
            holds = bool(is_zero(diff))
        rows.append(EquationCheck(k, _KIND.get(k, "derived"), holds, diff, _NOTES.get(k, "")))
    return tuple(rows)


def compare_printed() -> list:
    """Every printed equation (1)-(26) against the derived one.

    For each number, the difference residual(printed) - residual(derived) is simplified; the
    print holds where it is zero. (23)-(24) compare the matrices entry by entry (with each
    one's own Δ); for the detail see :func:`compare_state_matrices`.

    Returns
    -------
    list of EquationCheck
        26 rows, in order. Expected failures: (18) (``u`` for μ) and (23), (24) (Δ).
    """
    return list(_compare_printed())


# ---------------------------------------------------------------------------
# numeric use of the symbolic results
# ---------------------------------------------------------------------------

_PARAM_ORDER = ("m", "L", "J", "eps", "M", "mu", "G", "g")


@functools.lru_cache(maxsize=None)
def _lambdified(which: str):
    s = symbols()
    if which == "derived":
        A, B = state_matrices()
    elif which == "printed":
        A, B = printed_state_matrices()
    elif which == "jacobian":
        A, B = jacobian_state_matrices()
    else:
        raise ValueError(f"which must be 'derived', 'printed' or 'jacobian', got {which!r}")
    args = [getattr(s, name) for name in _PARAM_ORDER]
    return sp.lambdify(args, (A, B), modules="numpy")


def state_matrices_function(which: str = "derived"):
    """A numeric function params -> (A, B) made from the symbolic (23)-(24).

    Parameters
    ----------
    which : {"derived", "printed", "jacobian"}
        The derived (23)-(24) with the corrected Δ, the printed ones (printed Δ), or the
        Jacobian of the nonlinear model.

    Returns
    -------
    callable
        ``f(params) -> (A, B)`` with ``params`` a :class:`invpend.PendulumParams`; A is a
        (4, 4) and B a (4, 1) float array.

    Raises
    ------
    ValueError
        If ``which`` is not one of the three names.
    """
    import numpy as np

    fn = _lambdified(which)

    def state_matrices_numeric(params):
        values = [float(getattr(params, name)) for name in _PARAM_ORDER]
        A, B = fn(*values)
        return np.array(A, dtype=float), np.array(B, dtype=float).reshape(4, 1)

    return state_matrices_numeric


@dataclasses.dataclass(frozen=True)
class RatioCheck:
    """One parameter group that two entries of (23)-(24) determine independently.

    ``name`` names the group, ``expression`` is it in SymPy; ``first`` and ``second`` name the two printed
    entries, ``first_value`` and ``second_value`` the group's value implied by each (SI units).
    """

    name: str  # e.g. "(m+M)/(mL)"
    expression: object  # the group as a SymPy expression in the parameters
    first: str  # e.g. "-A42/A32"
    second: str  # e.g. "-A44/A34"
    first_value: float
    second_value: float


# pairs of entries whose ratio is one parameter group: (sign, numerator, denominator)
_RATIO_PAIRS = (
    (("-", "A42", "A32"), ("-", "A44", "A34")),  # (m + M)/(m L)
    (("-", "A33", "A43"), ("-", "B3", "B4")),  # (J + m L^2)/(m L)
    (("-", "A32", "A34"), ("-", "A42", "A44")),  # m g L / ε
)


def _entry(A, B, name):
    if name[0] == "A":
        return A[int(name[1]) - 1, int(name[2]) - 1]
    return B[int(name[1]) - 1, 0]


def _numeric_state_matrices(A, B):
    """A as a (4, 4) float array and B as 4 floats, else ValueError naming the shape."""
    import numpy as np

    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(-1)
    if A.shape != (4, 4):
        raise ValueError(f"A must have shape (4, 4), got {A.shape}")
    if B.shape != (4,):
        raise ValueError(f"B must have 4 entries, got shape {B.shape}")
    return A, B


def structural_ratios(A, B) -> list:
    """Parameter groups implied by a numeric A, B if it had the structure of (23)-(24).

    In (23)-(24) the ratio of two entries cancels Δ: -A42/A32 and -A44/A34 both equal
    (m + M)/(m L); -A33/A43 and -B3/B4 both equal (J + m L^2)/(m L); -A32/A34 and -A42/A44
    both equal m g L/ε. For a matrix pair that comes from (23)-(24) with any positive
    parameters the two estimates of each group agree and are positive.

    Parameters
    ----------
    A : array_like (4, 4)
    B : array_like (4, 1) or (4,)

    Returns
    -------
    list of RatioCheck
        The group's expression is computed from the symbolic A, B (and checked to be the
        same for both entry pairs), the values from the numbers given; a value is NaN where its
        denominator entry is 0 (μ = 0 makes A33 and A43 zero, ε = 0 A34 and A44).

    Raises
    ------
    ValueError
        If A is not 4 x 4 or B does not have 4 entries.
    """
    A, B = _numeric_state_matrices(A, B)
    Bcol = B.reshape(4, 1)
    out = []
    for (first, second), group in zip(_RATIO_PAIRS, _ratio_groups()):
        values, labels = [], []
        for sign, num, den in (first, second):
            k = -1 if sign == "-" else 1
            d = _entry(A, Bcol, den)  # 0 where the parameter behind it is (A33 = A43 = 0 for μ = 0): no ratio
            values.append(float(k * _entry(A, Bcol, num) / d) if d != 0 else math.nan)
            labels.append(f"{sign}{num}/{den}")
        out.append(RatioCheck(sp.sstr(group), group, labels[0], labels[1], values[0], values[1]))
    return out


@functools.lru_cache(maxsize=None)
def _ratio_groups() -> tuple:
    """The parameter group of each pair of :data:`_RATIO_PAIRS`, from the symbolic (23)-(24) (the same for any
    numbers, so derived once), checked to be the same for both entries of the pair."""
    As, Bs = state_matrices()
    groups = []
    for first, second in _RATIO_PAIRS:
        exprs = [sp.factor(sp.cancel((-1 if sign == "-" else 1) * _entry(As, Bs, num) / _entry(As, Bs, den)))
                 for sign, num, den in (first, second)]
        if not is_zero(exprs[0] - exprs[1]):  # pragma: no cover - a property of (23)-(24)
            raise AssertionError(f"{first} and {second} do not give the same group: {exprs}")
        groups.append(exprs[0])
    return tuple(groups)


def implied_parameters(A, B, m: float, L: float, g: float = 9.8) -> dict:
    """Invert (23)-(24): the parameters a numeric A, B would imply, given m, L and g.

    With a = m L fixed, the lower rows of (23) determine (m + M)/(m L) = -A42/A32,
    (J + m L^2)/(m L) = -A33/A43, then Δ = (m + M)(J + m L^2) - (m L)^2 (corrected Δ),
    μ = -A33 Δ/(J + m L^2), ε = A34 Δ/(m L); (24) gives G twice, from B3 and from B4. For a
    pair (A, B) built from (23)-(24) the two G agree and every value is positive.

    Parameters
    ----------
    A : array_like (4, 4)
    B : array_like (4, 1) or (4,)
    m, L : float
        Pendulum mass [kg] and pivot-to-centre-of-mass distance [m], assumed known.
    g : float
        Gravitational acceleration [m/s^2].

    Returns
    -------
    dict
        "M", "J", "mu", "eps", "G_from_B3", "G_from_B4" (SI units), and "delta".

    Raises
    ------
    ValueError
        If A is not 4 x 4, B has not 4 entries, or m, L or g is not positive.
    """
    A, B = _numeric_state_matrices(A, B)
    for name, value in (("m", m), ("L", L), ("g", g)):
        if not value > 0:
            raise ValueError(f"{name} must be positive, got {value!r}")
    a = m * L
    b = -A[3, 1] / A[2, 1] * a  # m + M
    c = -A[2, 2] / A[3, 2] * a  # J + m L^2
    dlt = b * c - a**2
    out = {
        "M": b - m,
        "J": c - m * L**2,
        "mu": -A[2, 2] * dlt / c,
        "eps": A[2, 3] * dlt / a,
        "G_from_B3": B[2] * dlt / c,
        "G_from_B4": -B[3] * dlt / a,
        "delta": dlt,
    }
    return {k: float(v) for k, v in out.items()}


def show(number: int, eq=None, printed: bool = False):
    """An IPython ``Math`` object of equation (number), tagged with its number.

    Parameters
    ----------
    number : int
        The paper's equation number, 1-26.
    eq : sympy.Eq, optional
        The equation to show; default: ``equations()[number]`` (or the printed one).
    printed : bool
        Take the printed form (:func:`printed_equations`) and tag it "as printed".

    Returns
    -------
    IPython.display.Math

    Raises
    ------
    ValueError
        If ``number`` is not an equation number 1-26 and no ``eq`` is given.
    """
    from IPython.display import Math

    if eq is None:
        table = printed_equations() if printed else equations()
        if number not in table:
            raise ValueError(f"number must be an equation number 1-26, got {number!r}")
        eq = table[number]
    tag = f"({number})" + (r"\ \text{as printed}" if printed else "")
    return Math(sp.latex(eq) + r"\qquad " + tag)
