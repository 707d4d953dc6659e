"""Controller design in the paper's sign convention (section 6, eqs. (38)-(40)).

The paper writes the control law as v = K x (38) and the closed loop as dx/dt = (A + B K) x (39),
so that Table 2's gains are positive. python-control's ``place`` and ``lqr`` return K for
u = -K x; the conversion happens in exactly one place, :func:`_from_control`.

Contents
--------
place_gains              pole placement (eqs. (38)-(40)), also for repeated poles
closed_loop_poles        eigenvalues of A + B K, eq. (40)
observer_gain            full-order observer gain L, eig(A - L C) = poles
observability_matrix     [C; C A; ...; C A^(n-1)], the observability test of observer_gain
controllability_matrix   [B, A B, ..., A^(n-1) B]
discrete_observer_gain   the same for the sampled plant x[k+1] = Ad x[k] + Bd v[k]
backward_difference_filter  the velocity estimate of section 6 as a discrete filter
current_observer_system  the discrete current observer as a filter (y, v) -> x̂
white_noise_gain         RMS noise amplification of a discrete filter
lqr_gains                linear-quadratic regulator (beyond the paper), v = K x
peak_voltage             largest |v| of the linear closed loop from an initial state
closed_loop_response     the linear closed loop's free response and voltage
quadratic_cost           ∫ (xᵀQx + R v²) dt of the closed loop, exactly (Lyapunov)
scaled_pole_study        gains and peak voltage as a pole pattern moves left (section 6's warning)

The inverse problem of Table 2 (which plant gives the printed gains) and the reconstructed
design plant are in :mod:`invpend.control.table2_inverse`.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import scipy.linalg as sla

from invpend.base.checks import positive as _positive, real_vector as _real_vector
from invpend.plant.numerics import expm as _expm


class _Control:
    """python-control, imported on first use (it costs about 2 s; most callers never need it)."""

    def __getattr__(self, name):
        import control

        return getattr(control, name)


ct = _Control()

__all__ = [
    "place_gains",
    "check_placement",
    "PlacementCheck",
    "PlacementError",
    "POLE_RTOL",
    "closed_loop_poles",
    "observer_gain",
    "observability_matrix",
    "controllability_matrix",
    "discrete_observer_gain",
    "backward_difference_filter",
    "lqr_gains",
    "peak_voltage",
    "closed_loop_response",
    "quadratic_cost",
    "scaled_pole_study",
    "current_observer_system",
    "white_noise_gain",
]


# ----------------------------------------------------------------------------- input checks


def _real_matrix(name, value, shape=None):
    try:
        arr = np.asarray(value)
        arr = np.array(arr.astype(float) if arr.dtype.kind == "O" else arr)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real numeric array, got {value!r}") from None
    if arr.dtype.kind not in "iuf":  # booleans, complex numbers, strings
        raise ValueError(f"{name} must be a real numeric array, got dtype {arr.dtype}")
    arr = arr.astype(float)
    if arr.ndim != 2:
        raise ValueError(f"{name} must be a 2-D array, got shape {arr.shape}")
    if shape is not None and arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must contain only finite numbers")
    return arr


def _square(name, value):
    arr = _real_matrix(name, value)
    if arr.shape[0] != arr.shape[1] or arr.shape[0] == 0:
        raise ValueError(f"{name} must be a non-empty square matrix, got shape {arr.shape}")
    return arr


def _single_column(name, value, n):
    arr = np.asarray(value)
    if arr.ndim == 1:
        arr = arr.reshape(-1, 1)
    arr = _real_matrix(name, arr)
    if arr.shape != (n, 1):
        raise ValueError(f"{name} must be a single column of {n} entries (shape ({n}, 1) or ({n},)), "
                         f"got shape {arr.shape}")
    return arr


def _conjugate_closed(poles, n, name="poles", rtol=1e-9):
    """The poles as a complex array whose complex members come in exact conjugate pairs."""
    try:
        p = np.array(poles, dtype=complex).ravel()
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers, got {poles!r}") from None
    if p.size != n:
        raise ValueError(f"{name} must hold {n} values (one per state), got {p.size}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name} must contain only finite numbers")
    scale = max(1.0, float(np.max(np.abs(p))))
    tol = rtol * scale
    out = p.copy()
    real = np.abs(p.imag) <= tol
    out[real] = p[real].real
    upper = np.flatnonzero(p.imag > tol)
    lower = list(np.flatnonzero(p.imag < -tol))
    for i in upper:
        j = min(lower, key=lambda k: abs(p[k] - np.conj(p[i])), default=None)
        if j is None or abs(p[j] - np.conj(p[i])) > tol:
            raise ValueError(f"{name} must be closed under complex conjugation: {p[i]:.6g} has no "
                             f"partner {np.conj(p[i]):.6g}")
        lower.remove(j)
        out[j] = np.conj(out[i])
    if lower:
        raise ValueError(f"{name} must be closed under complex conjugation: {p[lower[0]]:.6g} has no "
                         f"partner {np.conj(p[lower[0]]):.6g}")
    return out


def _from_control(K_control) -> np.ndarray:
    """python-control's K (u = -K x) -> the paper's K (v = K x, eq. (38)), as a 1-D array.

    The only place in the package where the sign convention changes.
    """
    return -np.asarray(K_control, dtype=float).reshape(-1)


# ----------------------------------------------------------------------------- pole placement

class PlacementError(ValueError):
    """:func:`place_gains` cannot place the poles: (A, B) is not controllable in floating point, or the gains
    overflow, or the eigenvalues of A + B K miss the poles by more than :data:`POLE_RTOL`."""


POLE_RTOL = 1e-6
"""place_gains returns gains only when the eigenvalues of A + B K computed from them match the requested
poles to this relative error (relative to the largest |pole|; a repeated pole by the mean of its cluster)."""


def _controller_hessenberg(A, b):
    """Orthogonal T with T^T b = beta e1 and H = T^T A T upper Hessenberg (controller-Hessenberg form)."""
    n = A.shape[0]
    beta = np.linalg.norm(b)
    w = b[:, 0].copy()
    w[0] += math.copysign(beta, w[0]) if w[0] != 0 else beta
    if np.linalg.norm(w) == 0:
        P = np.eye(n)
    else:
        w /= np.linalg.norm(w)
        P = np.eye(n) - 2.0 * np.outer(w, w)  # P b = -sign(b0) beta e1, P = P^T = P^-1
    H, Q = sla.hessenberg(P @ A @ P, calc_q=True)  # Q e1 = e1
    T = P @ Q
    beta_signed = float((T.T @ b)[0, 0])
    return T, H, beta_signed


def _controllability_margin(A, b, form=None):
    """Smallest |subdiagonal| of the controller-Hessenberg form relative to ||A|| (0: uncontrollable).

    ``form``: (T, H, beta) of :func:`_controller_hessenberg` for (A, b) when already computed (the other
    functions below take it likewise).
    """
    T, H, beta = _controller_hessenberg(A, b) if form is None else form
    n = A.shape[0]
    scale = max(np.linalg.norm(A, 2), 1e-300)
    sub = [abs(beta) / max(np.linalg.norm(b), 1e-300)] + [abs(H[i + 1, i]) / scale for i in range(n - 1)]
    return min(sub)


def _require_controllable(A, b, form=None) -> None:
    """PlacementError (a ValueError) unless (A, b) is controllable: :func:`_controllability_margin` at least 1e-10."""
    margin = _controllability_margin(A, b, form)
    if margin < 1e-10:
        raise PlacementError(f"(A, B) must be controllable; its controller-Hessenberg form has a relative "
                         f"subdiagonal of {margin:.2g} (numerically zero), so some mode cannot be moved")


def _pole_factors(poles):
    """phi(s) = prod (s - p_i) as real factors: (p, 1) for a real pole, (p, 2) for the pair p, conj(p)."""
    n = len(poles)
    done = np.zeros(n, dtype=bool)
    factors = []
    for i, p in enumerate(poles):
        if done[i]:
            continue
        done[i] = True
        if p.imag != 0:
            done[next(k for k in range(n) if not done[k] and poles[k] == np.conj(p))] = True
        factors.append((p, 1 if p.imag == 0 else 2))
    return factors


def _scaled_hessenberg(A, b, poles, form=None):
    """The controller-Hessenberg form, sigma, and H and the poles divided by sigma: the power of
    two just above max(||H||, |p|), so that phi(H / sigma) stays of order one whatever the size
    of the poles, and the scaling itself is exact (no rounding)."""
    T, H, beta = _controller_hessenberg(A, b) if form is None else form
    top = max(np.linalg.norm(H, 2), float(np.max(np.abs(poles))))
    sigma = math.ldexp(1.0, math.frexp(top)[1]) if top > 0 else 1.0
    return T, H, beta, sigma, H / sigma, poles / sigma


def _ackermann_hessenberg(A, b, poles, scaled=None):
    """Single-input pole placement (Ackermann's formula) in controller-Hessenberg coordinates.

    In the coordinates z = T^T x, with T orthogonal, the pair becomes (H, beta e1) with H upper
    Hessenberg, so the controllability matrix is upper triangular with diagonal
    beta, beta h21, beta h21 h32, ...; the last row of its inverse is e_n^T / (beta prod h).
    Ackermann's formula then gives the paper's gain (v = K z) without inverting anything:
    K_z = -e_n^T phi(H) / (beta prod h), phi(s) = prod (s - p_i), evaluated on H / sigma as a
    product of real linear and quadratic factors acting on a row vector, then scaled back:
    K_z = -sigma e_n^T phi(H / sigma) / (beta prod (h / sigma)). Back to x: K = K_z T^T.
    Gains too large for a float come out infinite. ``scaled``: :func:`_scaled_hessenberg` of (A, b, poles)
    when already computed.
    """
    T, H, beta, sigma, Hs, ps = _scaled_hessenberg(A, b, poles) if scaled is None else scaled
    row = np.zeros(A.shape[0])
    row[-1] = 1.0
    for p, degree in _pole_factors(ps):
        if degree == 1:
            row = row @ Hs - p.real * row
        else:
            rH = row @ Hs
            row = rH @ Hs - 2.0 * p.real * rH + abs(p) ** 2 * row
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        Kz = -row / (beta * np.prod(np.diag(Hs, -1))) * sigma
        return Kz @ T.T


@dataclasses.dataclass(frozen=True)
class PlacementCheck:
    """What :func:`check_placement` found: how well gains K put the eigenvalues of A + B K at the poles.

    Attributes
    ----------
    pole_error : float
        Largest |λ - p| / max |p| over the requested poles p, each matched to an eigenvalue λ of A + B K
        (optimal one-to-one assignment); for a pole repeated r times, the mean of its r matched eigenvalues
        (a Jordan block scatters its eigenvalues by about eps^(1/r), their mean stays put).
    condition : float
        2-norm condition number of the eigenvector matrix of A + B K (inf for a defective one).
    rounding_shift : float
        condition × eps × ||A + B K|| / max |p|: by Bauer-Fike, how far LAPACK's eigenvalues (exact for a
        matrix within eps × ||A + B K||) may lie from those of A + B K, relative.
    precise : bool
        True if the eigenvalues were recomputed in :data:`CHECK_DIGITS`-digit arithmetic (mpmath) because
        ``rounding_shift`` exceeded the tolerance: then ``pole_error`` is that of the float matrix A + B K
        itself, not of LAPACK's rounding of it.
    """

    pole_error: float
    condition: float
    rounding_shift: float
    precise: bool = False

    def placed(self, rtol: float = None) -> bool:
        """The poles are placed: ``pole_error`` at most ``rtol`` (default :data:`POLE_RTOL`)."""
        return bool(self.pole_error <= (POLE_RTOL if rtol is None else rtol))


CHECK_DIGITS = 40
"""Decimal digits of the eigenvalues :func:`check_placement` recomputes when LAPACK's are not accurate enough."""


def _pole_error(eig, p, scale) -> float:
    from scipy.optimize import linear_sum_assignment

    cost = np.abs(eig[:, None] - p[None, :])
    rows, cols = linear_sum_assignment(cost)
    matched = np.empty(len(p), dtype=complex)
    matched[cols] = eig[rows]
    return float(max(abs(matched[p == q].mean() - q) for q in np.unique(p)) / scale)


def _precise_eigenvalues(M) -> np.ndarray:
    """Eigenvalues of the float matrix M, taken as exact, in CHECK_DIGITS-digit arithmetic (mpmath)."""
    import mpmath

    with mpmath.workdps(CHECK_DIGITS):
        eig = mpmath.eig(mpmath.matrix(M.tolist()), left=False, right=False)
        return np.array([complex(e) for e in eig])


def check_placement(A, B, K, poles, rtol: float = None) -> PlacementCheck:
    """A posteriori check of a pole placement, eqs. (39)-(40): the eigenvalues of A + B K against the
    requested ``poles``, with a condition estimate (see :class:`PlacementCheck`).

    LAPACK's eigenvalues are used when their Bauer-Fike bound (``rounding_shift``) is below ``rtol``
    (default :data:`POLE_RTOL`) or they already match; otherwise (poles far from the plant's scale make
    A + B K badly scaled) the eigenvalues of the float matrix are recomputed to :data:`CHECK_DIGITS` digits.
    """
    A = _square("A", A)
    n = A.shape[0]
    B = _single_column("B", B, n)
    K = _real_vector("K", K, n) if np.all(np.isfinite(K)) else np.asarray(K, dtype=float).reshape(-1)
    p = _conjugate_closed(poles, n)
    rtol = POLE_RTOL if rtol is None else rtol
    with np.errstate(over="ignore", invalid="ignore"):
        Acl = A + B @ K[None, :]
    scale = float(np.max(np.abs(p))) or 1.0
    if not np.all(np.isfinite(Acl)):
        return PlacementCheck(math.inf, math.inf, math.inf)
    eig, V = np.linalg.eig(Acl)
    err = _pole_error(eig, p, scale)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        cond = float(np.linalg.cond(V))
    cond = cond if math.isfinite(cond) else math.inf
    shift = cond * np.finfo(float).eps * float(np.linalg.norm(Acl, 2)) / scale
    if err <= rtol or shift <= rtol:
        return PlacementCheck(err, cond, float(shift))
    return PlacementCheck(_pole_error(_precise_eigenvalues(Acl), p, scale), cond, float(shift), True)


def place_gains(A, B, poles) -> np.ndarray:
    """State-feedback gain K of eq. (38), v = K x, with eig(A + B K) = poles, eqs. (39)-(40).

    Ackermann's formula evaluated in controller-Hessenberg coordinates, an orthogonal change of
    basis that makes the controllability matrix triangular (see :func:`_ackermann_hessenberg`);
    this avoids inverting the controllability matrix as ``control.acker`` does, accepts repeated
    poles (which ``control.place`` refuses), and stays accurate for poles far from the plant's
    own scale (``control.place`` returns gains of the wrong sign for the paper's plant with poles
    near -1e6). The gains are checked after the fact (:func:`check_placement`): they are returned
    only when the eigenvalues of A + B K, with the float gains, match the requested poles to
    :data:`POLE_RTOL` relative; when Ackermann's gains miss, those of ``scipy.signal.place_poles``
    (distinct poles only) are checked likewise. Gains accurate to the last bit can still fail this: poles far from
    the plant's scale make the closed loop so sensitive that rounding K to a float moves its poles
    (the paper's plant, case 2's poles × 1e3); such gains do not place the poles and are refused.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix of eq. (25).
    B : array_like, shape (n, 1) or (n,)
        Input matrix of eq. (25); a single input.
    poles : array_like of n complex
        Desired closed-loop eigenvalues; complex ones must come in conjugate pairs.

    Returns
    -------
    K : ndarray, shape (n,)
        Gains in the paper's convention (Table 2's are positive for the upright pendulum).

    Raises
    ------
    ValueError
        If A is not square or not finite, B is not a single finite column of matching length,
        the number of poles is not n, or the poles are not closed under conjugation.
    PlacementError
        A ValueError: if (A, B) is not controllable in floating point, the gains overflow a float,
        or they do not place the poles (:func:`check_placement` above ``POLE_RTOL``).

    Examples
    --------
    >>> from invpend.plant import paper, model
    >>> A, B = model.linear_model(paper.table1())
    >>> K = place_gains(A, B, paper.table2()[0].poles)   # Table 2, case 1
    >>> K.round(2).tolist()   # [V/m, V/rad, V s/m, V s/rad]
    [3.11, 36.58, 6.9, 0.73]
    >>> np.sort_complex(closed_loop_poles(A, B, K)).round(6).tolist()
    [(-4-1j), (-4+1j), (-2-2j), (-2+2j)]
    """
    A = _square("A", A)
    n = A.shape[0]
    B = _single_column("B", B, n)
    p = _conjugate_closed(poles, n)
    form = _controller_hessenberg(A, B)  # one reduction for the check, the gains and their error bound
    _require_controllable(A, B, form)
    scaled = _scaled_hessenberg(A, B, p, form)
    K = _ackermann_hessenberg(A, B, p, scaled)
    if not np.all(np.isfinite(K)):
        raise PlacementError(f"poles too far from the plant's scale: the gains overflow a float "
                         f"(largest |pole| {np.max(np.abs(p)):.3g})")
    check = check_placement(A, B, K, p)
    if not check.placed() and len(np.unique(p)) == n:  # distinct poles: scipy's robust placement as a second route
        from scipy.signal import place_poles

        try:
            K_robust = _from_control(place_poles(A, B, p).gain_matrix)
        except (ValueError, np.linalg.LinAlgError):
            K_robust = None
        if K_robust is not None and np.all(np.isfinite(K_robust)):
            robust = check_placement(A, B, K_robust, p)
            if robust.pole_error < check.pole_error:
                K, check = K_robust, robust
    if not check.placed():
        raise PlacementError(f"poles not placed in floating point: the eigenvalues of A + B K are {check.pole_error:.2g} "
                         f"(relative to the largest |pole|) from the requested ones, limit {POLE_RTOL:g}; eigenvector "
                         f"condition {check.condition:.2g} (poles far from the plant's scale, (A, B) nearly "
                         f"uncontrollable, or poles at the eigenvalues of A with K near 0)")
    return K


def closed_loop_poles(A, B, K) -> np.ndarray:
    """Eigenvalues of A + B K, the roots of eq. (40), sorted by real part then imaginary part.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, 1) or (n,)
    K : array_like, shape (n,) or (1, n)
        Gains in the paper's convention v = K x.

    Returns
    -------
    ndarray of complex, shape (n,)

    Examples
    --------
    >>> from invpend.plant import paper, model
    >>> A, B = model.linear_model(paper.table1())
    >>> K = np.zeros(4)   # no control: the plant's own poles, one of them unstable
    >>> bool(closed_loop_poles(A, B, K).real.max() > 0)
    True
    """
    A = _square("A", A)
    n = A.shape[0]
    B = _single_column("B", B, n)
    K = _real_vector("K", K, n)
    eig = np.linalg.eigvals(A + B @ K[None, :])
    return eig[np.lexsort((eig.imag, eig.real))]


# ----------------------------------------------------------------------------- observers


def observer_gain(A, C, poles) -> np.ndarray:
    """Gain L of the full-order observer dx̂/dt = A x̂ + B v + L (y - C x̂), eig(A - L C) = poles.

    Section 6 mentions an observer for the unmeasured x3, x4 and section 7 reports trying one.
    Designed by duality: L^T places the poles of (A^T, C^T). For one output this uses
    :func:`place_gains`; for several outputs python-control's ``place`` (distinct poles whose
    multiplicity does not exceed the number of outputs).

    For a sampled (prediction) observer x̂[k+1] = Ad x̂[k] + Bd v[k] + L (y[k] - C x̂[k]) call it
    with Ad and poles inside the unit circle, or use :func:`discrete_observer_gain`.

    Parameters
    ----------
    A : array_like, shape (n, n)
    C : array_like, shape (p, n)
        Measurement matrix, y = C x (for the rig, the rows of x and θ).
    poles : array_like of n complex
        Desired observer eigenvalues, closed under conjugation.

    Returns
    -------
    L : ndarray, shape (n, p)

    Raises
    ------
    ValueError
        For non-finite or misshaped A or C, a wrong number of poles, poles not closed under
        conjugation, or an unobservable (A, C).

    Examples
    --------
    >>> from invpend.plant import paper, model
    >>> A, B = model.linear_model(paper.table1())
    >>> C = np.eye(4)[:2]   # x and θ measured
    >>> L = observer_gain(A, C, [-20, -21, -22, -23])
    >>> np.sort(np.linalg.eigvals(A - L @ C).real).round(6).tolist()
    [-23.0, -22.0, -21.0, -20.0]
    """
    A = _square("A", A)
    n = A.shape[0]
    C = _real_matrix("C", np.atleast_2d(C))
    if C.shape[1] != n:
        raise ValueError(f"C must have {n} columns (one per state), got shape {C.shape}")
    p = _conjugate_closed(poles, n)
    obs = observability_matrix(A, C)
    if np.linalg.matrix_rank(obs) < n:
        raise ValueError(f"(A, C) must be observable; the observability matrix has rank "
                         f"{np.linalg.matrix_rank(obs)} < {n}")
    if C.shape[0] == 1:
        # place_gains gives v = K x with eig(A^T + C^T K); L = -K^T gives eig(A - L C)
        return -place_gains(A.T, C.T, p).reshape(n, 1)
    # control.place(A, B, p) is place_poles(A, B, p, method="YT").gain_matrix on float copies of A, B;
    # calling scipy directly spares importing python-control (and matplotlib with it) for one call
    from scipy.signal import place_poles

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            placed = place_poles(np.array(A.T, dtype=float), np.array(C.T, dtype=float), p, method="YT")
    except ValueError as exc:
        raise ValueError(f"poles could not be placed for this (A, C): {exc}") from None
    return np.asarray(placed.gain_matrix, dtype=float).T


def controllability_matrix(A, B) -> np.ndarray:
    """The controllability matrix [B, A B, ..., A^(n-1) B] of (A, B), as ``control.ctrb`` builds it.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m) or (n,)

    Returns
    -------
    ndarray, shape (n, n m)

    Examples
    --------
    >>> from invpend.plant import paper, model
    >>> A, B = model.linear_model(paper.table1())
    >>> int(np.linalg.matrix_rank(controllability_matrix(A, B)))   # controllable: eq. (40) has a solution
    4
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    B = np.asarray(B, dtype=float).reshape(n, -1)
    cols = B.shape[1]
    ctrb = np.zeros((n, n * cols))
    ctrb[:, :cols] = B
    for k in range(1, n):
        ctrb[:, k * cols:(k + 1) * cols] = np.dot(A, ctrb[:, (k - 1) * cols:k * cols])
    return ctrb


def observability_matrix(A, C) -> np.ndarray:
    """The observability matrix [C; C A; ...; C A^(n-1)] of (A, C), as ``control.obsv`` builds it.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    C : ndarray, shape (p, n)

    Returns
    -------
    ndarray, shape (n p, n)

    Examples
    --------
    >>> from invpend.plant import paper, model
    >>> A, B = model.linear_model(paper.table1())
    >>> int(np.linalg.matrix_rank(observability_matrix(A, np.eye(4)[:2])))   # x and θ measured
    4
    """
    A, C = np.asarray(A, dtype=float), np.atleast_2d(np.asarray(C, dtype=float))
    n, rows = A.shape[0], C.shape[0]
    obs = np.zeros((n * rows, n))
    obs[:rows, :] = C
    for k in range(1, n):
        obs[k * rows:(k + 1) * rows, :] = np.dot(obs[(k - 1) * rows:k * rows, :], A)
    return obs


def discrete_observer_gain(A, C, poles, dt):
    """Observer gain for the plant sampled with period ``dt`` (zero-order hold), s-plane poles.

    The prediction observer x̂[k+1] = Ad x̂[k] + Bd v[k] + L (y[k] - C x̂[k]) with Ad = exp(A dt)
    and Bd = ∫₀^dt exp(A s) ds B; its eigenvalues are exp(p dt) for the given continuous poles p.

    Parameters
    ----------
    A : array_like, shape (n, n)
    C : array_like, shape (p, n)
    poles : array_like of n complex
        Desired observer poles in the s-plane (mapped to z = exp(p dt)).
    dt : float
        Sampling period [s], positive.

    Returns
    -------
    L : ndarray, shape (n, p)
    Ad : ndarray, shape (n, n)
        exp(A dt), so that eig(Ad - L C) = exp(poles dt).
    """
    A = _square("A", A)
    dt = _positive("dt", dt)
    p = _conjugate_closed(poles, A.shape[0])
    Ad = _expm(A * dt)
    return observer_gain(Ad, C, np.exp(p * dt)), Ad




def backward_difference_filter(dt) -> ct.TransferFunction:
    """The velocity estimate of section 6 as a discrete filter: x3 ≈ (x(k) - x(k-1)) / Δt.

    As a transfer function in z: D(z) = (z - 1) / (Δt z) = (1 - z⁻¹) / Δt, sampling period Δt.
    Its frequency response is D(e^{jωΔt}) = (2j/Δt) sin(ωΔt/2) e^{-jωΔt/2}: the derivative jω
    at low frequency, with a half-sample delay, and gain 2/Δt at the Nyquist frequency.

    Parameters
    ----------
    dt : float
        Sampling period Δt [s], positive (the paper uses 3.66 ms).

    Returns
    -------
    control.TransferFunction
        Discrete-time, ``dt`` set.
    """
    dt = _positive("dt", dt)
    return ct.tf([1.0, -1.0], [dt, 0.0], dt)


# ----------------------------------------------------------------------------- LQR and responses


def lqr_gains(A, B, Q, R) -> np.ndarray:
    """Linear-quadratic regulator in the paper's convention v = K x (beyond the paper).

    Minimises ∫ (xᵀ Q x + R v²) dt: python-control's ``lqr`` (which returns K for u = -K x), computed
    by the SciPy calls it makes.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, 1) or (n,)
    Q : array_like, shape (n, n)
        Symmetric positive semi-definite state weight.
    R : float or array_like, shape (1, 1)
        Positive input weight [1/V²].

    Returns
    -------
    K : ndarray, shape (n,)

    Raises
    ------
    ValueError
        For misshaped or non-finite input, Q not symmetric positive semi-definite, R not positive,
        or an (A, B) that is not stabilisable.

    Examples
    --------
    >>> from invpend.plant import paper, model
    >>> A, B = model.linear_model(paper.table1())
    >>> K = lqr_gains(A, B, np.eye(4), 1.0)
    >>> K.round(2).tolist()
    [1.0, 47.19, 6.83, 3.07]
    >>> bool(closed_loop_poles(A, B, K).real.max() < 0)
    True
    """
    A = _square("A", A)
    n = A.shape[0]
    B = _single_column("B", B, n)
    Q = _real_matrix("Q", Q, (n, n))
    if not np.allclose(Q, Q.T, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(Q).max())):
        raise ValueError("Q must be symmetric")
    if np.linalg.eigvalsh(Q).min() < -1e-12 * max(1.0, np.abs(Q).max()):
        raise ValueError("Q must be positive semi-definite")
    R = _real_matrix("R", np.atleast_2d(R), (1, 1))
    if not R[0, 0] > 0:
        raise ValueError(f"R must be positive, got {R[0, 0]!r}")
    # control.lqr (without slycot) is X = scipy's solve_continuous_are, K = R⁻¹ Bᵀ X, on float copies;
    # calling scipy directly spares importing python-control (and matplotlib with it) for one equation
    try:
        X = sla.solve_continuous_are(A, B, Q, R)
        K = np.linalg.solve(R, B.T @ X)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise ValueError(f"no LQR solution for this (A, B, Q, R): {exc}") from None
    return _from_control(K)


def closed_loop_response(A, B, K, x0, t_final=5.0, n_points=2001):
    """Free response of the linear closed loop dx/dt = (A + B K) x from x(0) = x0, and v = K x.

    Exact on the uniform time grid: x_{k+1} = exp((A + B K) h) x_k.

    Parameters
    ----------
    A, B, K : array_like
        Plant and gains (v = K x).
    x0 : array_like, shape (n,)
        Initial state, e.g. (0, 0.1, 0, 0) for a 0.1 rad tilt.
    t_final : float, optional
        Length of the response [s].
    n_points : int, optional
        Samples of the response (at least 2).

    Returns
    -------
    t : ndarray, shape (n_points,)
    X : ndarray, shape (n_points, n)
    v : ndarray, shape (n_points,)
    """
    A = _square("A", A)
    n = A.shape[0]
    B = _single_column("B", B, n)
    K = _real_vector("K", K, n)
    x0 = _real_vector("x0", x0, n)
    n_points = int(n_points)
    if n_points < 2:
        raise ValueError(f"n_points must be at least 2, got {n_points!r}")
    t = np.linspace(0.0, _positive("t_final", t_final), n_points)
    step = _expm((A + B @ K[None, :]) * (t[1] - t[0]))
    X = np.empty((t.size, n))
    X[0] = x0
    for i in range(1, t.size):
        X[i] = step @ X[i - 1]
    return t, X, X @ K


def peak_voltage(A, B, K, x0, t_final=5.0, n_points=2001):
    """Largest |v(t)| = |K x(t)| of the linear closed loop dx/dt = (A + B K) x from x(0) = x0.

    The quantity behind section 6's warning that fast poles saturate the servo amplifier.

    Parameters
    ----------
    A, B, K, x0, t_final, n_points
        As for :func:`closed_loop_response`.

    Returns
    -------
    peak : float
        max |v(t)| [V].
    t : ndarray
    v : ndarray
        The voltage history.

    Examples
    --------
    >>> from invpend.plant import paper, model
    >>> A, B = model.linear_model(paper.table1())
    >>> from invpend.control.design import place_gains
    >>> K = place_gains(A, B, paper.table2()[0].poles)   # Table 2, case 1
    >>> peak, t, v = peak_voltage(A, B, K, [0.0, 0.1, 0.0, 0.0])   # from a 0.1 rad lean
    >>> round(peak, 2)   # [V]
    4.51
    """
    t, _, v = closed_loop_response(A, B, K, x0, t_final, n_points)
    return float(np.max(np.abs(v))), t, v


def quadratic_cost(A, B, K, Q, R, x0) -> float:
    """∫₀^∞ (xᵀ Q x + R v²) dt of the linear closed loop from x0, with v = K x (exact).

    x0ᵀ P x0 with P solving the Lyapunov equation (A + B K)ᵀ P + P (A + B K) + Q + R Kᵀ K = 0.
    The LQR gain of :func:`lqr_gains` minimises it over all stabilising K, for every x0.

    Raises
    ------
    ValueError
        If A + B K is not asymptotically stable (the cost is infinite).

    Examples
    --------
    >>> from invpend.plant import paper, model
    >>> A, B = model.linear_model(paper.table1())
    >>> from invpend.control.design import place_gains
    >>> K = place_gains(A, B, paper.table2()[0].poles)   # Table 2, case 1
    >>> Q, R, x0 = np.eye(4), 1.0, [0.0, 0.1, 0.0, 0.0]
    >>> round(quadratic_cost(A, B, K, Q, R, x0), 3)
    8.192
    >>> bool(quadratic_cost(A, B, lqr_gains(A, B, Q, R), Q, R, x0) < quadratic_cost(A, B, K, Q, R, x0))
    True
    """
    A = _square("A", A)
    n = A.shape[0]
    B = _single_column("B", B, n)
    K = _real_vector("K", K, n)
    Q = _real_matrix("Q", Q, (n, n))
    R = float(_real_matrix("R", np.atleast_2d(R), (1, 1))[0, 0])
    x0 = _real_vector("x0", x0, n)
    Acl = A + B @ K[None, :]
    if np.linalg.eigvals(Acl).real.max() >= 0:
        raise ValueError("A + B K must be asymptotically stable for a finite cost")
    P = sla.solve_continuous_lyapunov(Acl.T, -(Q + R * np.outer(K, K)))
    return float(x0 @ P @ x0)



# ----------------------------------------------------------------------------- section 6 warning


def scaled_pole_study(A, B, base_poles, scales, x0=(0.0, 0.1, 0.0, 0.0), t_final=4.0):
    """Gains and peak voltage when a pole pattern is scaled: poles = scale * base_poles.

    Section 6: moving the poles left speeds the response but needs larger voltages, which
    saturate the servo amplifier. For each scale: the gains and max |v(t)| of the linear closed
    loop from ``x0`` (default a 0.1 rad tilt).

    Parameters
    ----------
    A, B : array_like (n, n), (n, 1)
        The plant of eq. (25).
    base_poles : array_like (n,)
        The pole pattern [1/s], scaled by each of ``scales``.
    x0 : array_like (n,), optional
        The initial state.
    t_final : float, optional
        The length of the simulated response [s].

    Returns
    -------
    gains : ndarray, shape (len(scales), n)
    peaks : ndarray, shape (len(scales),)
    """
    base = np.asarray(base_poles, dtype=complex)
    gains, peaks = [], []
    for s in np.asarray(scales, dtype=float):
        K = place_gains(A, B, s * base)
        gains.append(K)
        peaks.append(peak_voltage(A, B, K, x0, t_final=t_final)[0])
    return np.array(gains), np.array(peaks)


def current_observer_system(Ad, Bd, C, Lc, dt) -> ct.StateSpace:
    """The discrete current observer as a filter: inputs (y..., v), outputs the estimate x̂.

    x̄(k) = Ad x̂(k-1) + Bd v(k-1),  x̂(k) = x̄(k) + Lc (y(k) - C x̄(k)) — the form that
    ``invpend.simulation`` runs for ``velocity="observer"`` (see
    :func:`invpend.simulation.observer_matrices`). With the state z(k) = x̄(k+1):

        z(k) = Ad (I - Lc C) z(k-1) + Ad Lc y(k) + Bd v(k)
        x̂(k) = (I - Lc C) z(k-1) + Lc y(k)

    Parameters
    ----------
    Ad : (n, n), Bd : (n, 1), C : (p, n), Lc : (n, p)
    dt : float
        Sampling period [s].

    Returns
    -------
    control.StateSpace
        Discrete (dt), inputs y1..yp then v, outputs x̂1..x̂n.
    """
    Ad = _square("Ad", Ad)
    n = Ad.shape[0]
    Bd = _single_column("Bd", Bd, n)
    C = _real_matrix("C", np.atleast_2d(C))
    Lc = _real_matrix("Lc", np.atleast_2d(Lc), (n, C.shape[0]))
    dt = _positive("dt", dt)
    I_LC = np.eye(n) - Lc @ C
    return ct.ss(Ad @ I_LC, np.hstack([Ad @ Lc, Bd]), I_LC, np.hstack([Lc, np.zeros((n, 1))]), dt)


def white_noise_gain(sys, input_index=0, output_index=0) -> float:
    """RMS output per unit RMS white-noise input of a stable discrete system: sqrt(Σ h[k]²).

    Solves the discrete Lyapunov equation P = A P Aᵀ + b bᵀ for the chosen input column b;
    the output variance is c P cᵀ + d². For the backward difference (z - 1)/(Δt z) it is
    √2 / Δt: measurement noise of standard deviation σ becomes velocity noise √2 σ / Δt.

    Parameters
    ----------
    sys : control.StateSpace or control.TransferFunction
        Discrete-time, asymptotically stable.
    input_index, output_index : int

    Returns
    -------
    float
    """
    ss = ct.ss(sys)
    if not ss.isdtime(strict=True):
        raise ValueError("sys must be a discrete-time system (dt set)")
    A = np.asarray(ss.A, dtype=float)
    b = np.asarray(ss.B, dtype=float)[:, [input_index]]
    c = np.asarray(ss.C, dtype=float)[[output_index], :]
    d = float(np.asarray(ss.D, dtype=float)[output_index, input_index])
    if A.size == 0:
        return abs(d)
    if np.max(np.abs(np.linalg.eigvals(A))) >= 1:
        raise ValueError("sys must be asymptotically stable (all poles inside the unit circle)")
    P = sla.solve_discrete_lyapunov(A, b @ b.T)
    return float(np.sqrt(max((c @ P @ c.T)[0, 0] + d * d, 0.0)))
