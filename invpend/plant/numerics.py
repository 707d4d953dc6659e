"""The numerical methods the package shares: one Runge-Kutta step and one zero-order hold.

Contents
--------
rk4_step    one step of the classical fourth-order Runge-Kutta method on a tuple of states
rk4_stepper that step generated for a number of components and inputs, to bind once
require_stable_step  refuse an RK4 step too long for the fastest mode of the system it integrates
expm        the matrix exponential (``scipy.linalg.expm``)
zoh         a linear plant sampled through a zero-order hold: Φ = exp(AΔt), Γ = ∫ exp(As) ds B
run_around  the ends of the run of True values of a grid scan that contains a given index
backward_differences  section 6's velocity estimate from two successive samples
"""

from __future__ import annotations

import functools

import numpy as np

from invpend.base.checks import positive as _positive, real_array, short_repr

__all__ = ["rk4_step", "rk4_stepper", "RK4_STABILITY_LIMIT", "UnstableStep", "require_stable_step", "expm", "zoh",
           "run_around", "backward_differences"]


def backward_differences(yx, yth, prev, dt):
    """Section 6's velocity estimate: ((x(k) - x(k-1))/Δt, (θ(k) - θ(k-1))/Δt).

    ``yx`` [m] and ``yth`` [rad] are the measured positions at sample k, ``dt`` [s] the sampling
    period and ``prev`` the previous sample's (x, θ), or None at the first sample, where both
    differences are 0. Floats for one run, numpy arrays (B,) for a batch. The one home of the estimate: the
    simulated loop, :class:`invpend.simulation.PaperLaw`, the rig's digital controller and the
    swing-up call it (the same IEEE operations as the exported C code).
    """
    px, pth = (yx, yth) if prev is None else prev
    return (yx - px) / dt, (yth - pth) / dt


def rk4_step(f, y: tuple, h, *args) -> tuple:
    """One classical Runge-Kutta step of dy/dt = f(y, *args) (no explicit time; hold inputs in args).

    ``y`` is a sequence of components (floats, or numpy arrays of one shape for a batch) and
    ``f`` returns a sequence of their derivatives; the step returns a tuple. With k1 = f(y), k2 = f(y + h/2 k1), k3 = f(y + h/2 k2),
    k4 = f(y + h k3), the step is y + h/6 (k1 + 2 (k2 + k3) + k4); its local error is O(h⁵).

    Examples
    --------
    One step of 0.1 of dy/dt = -y from y = 1, against the exact exp(-0.1):

    >>> import math
    >>> y = rk4_step(lambda y: (-y[0],), (1.0,), 0.1)
    >>> round(y[0], 7), abs(y[0] - math.exp(-0.1)) < 1e-7
    (0.9048375, True)
    """
    if not len(y):
        raise ValueError("y must have at least one component")
    return rk4_stepper(len(y), len(args))(f, y, h, *args)


@functools.lru_cache(maxsize=None)
def rk4_stepper(n: int, n_args: int = 0):
    """:func:`rk4_step` for ``n`` components and ``n_args`` held inputs: ``step(f, y, h, *args)``.

    On Python floats a loop over the components (a list comprehension per stage) costs about
    twice the whole step written out, so the step is generated once per length, term by term in
    the order of the formula above (the same floating-point operations as the loop), and it
    passes the inputs to ``f`` one by one. A loop that takes many steps can bind it once.

    Examples
    --------
    >>> step = rk4_stepper(1)
    >>> f = lambda y: (-y[0],)
    >>> step(f, (1.0,), 0.1) == rk4_step(f, (1.0,), 0.1)   # the same operations, bit for bit
    True
    """
    def stage(k, c):  # the tuple y + c k
        return "(" + "".join(f"y{i} + {c} * {k}{i}, " for i in range(n)) + ")"

    def names(k):
        return "".join(f"{k}{i}, " for i in range(n))

    args = "".join(f", u{j}" for j in range(n_args))
    source = (
        f"def step(f, y, h{args}):\n"
        "    h2 = 0.5 * h\n"
        f"    {names('y')}= y\n"
        f"    {names('a')}= f(y{args})\n"
        f"    {names('b')}= f({stage('a', 'h2')}{args})\n"
        f"    {names('c')}= f({stage('b', 'h2')}{args})\n"
        f"    {names('d')}= f({stage('c', 'h')}{args})\n"
        "    h6 = h / 6.0\n"
        "    return (" + "".join(f"y{i} + h6 * (a{i} + 2.0 * (b{i} + c{i}) + d{i}), " for i in range(n)) + ")\n")
    namespace = {}
    exec(compile(source, f"<rk4_step, {n} components>", "exec"), namespace)
    return namespace["step"]


RK4_STABILITY_LIMIT = 2.78
"""Largest h |λ| for which a fixed RK4 step of length h is stable on a mode of rate |λ| in every direction of the
left half-plane that matters here: the region reaches 2.785 on the negative real axis and 2.828 on the imaginary
one. Beyond it the integrated state grows by a factor per step where the plant's decays: the run blows up."""


class UnstableStep(ValueError):
    """A fixed RK4 step too long for the fastest mode of the system it integrates (h |λ| beyond
    :data:`RK4_STABILITY_LIMIT`): the integration would blow up instead of following the plant."""


def require_stable_step(h: float, rate: float, what: str) -> None:
    """:class:`UnstableStep` naming ``what`` unless RK4 steps of ``h`` [s] are stable on a mode of ``rate`` [1/s].

    ``rate`` is the largest |λ| of the system's linearisation (a stiff plant, e.g. a viscous friction far above
    the paper's, has a large one); ``what`` names the setting that sets the step, for the message.

    Examples
    --------
    >>> require_stable_step(0.002, 16.0, "max_step")     # the paper's plant: h |λ| = 0.03
    >>> require_stable_step(0.002, 1.0e4, "max_step")
    Traceback (most recent call last):
    ...
    invpend.plant.numerics.UnstableStep: max_step: RK4 steps of 0.002 s are unstable on this plant, whose fastest mode has a rate of 1e+04 1/s (h |λ| = 20 > 2.78); steps below 0.00028 s are stable
    """
    if not h * rate <= RK4_STABILITY_LIMIT:
        raise UnstableStep(f"{what}: RK4 steps of {h:.3g} s are unstable on this plant, whose fastest mode has a "
                           f"rate of {rate:.3g} 1/s (h |λ| = {h * rate:.3g} > {RK4_STABILITY_LIMIT}); steps below "
                           f"{RK4_STABILITY_LIMIT / rate:.2g} s are stable")


def expm(M) -> np.ndarray:
    """exp(M) by ``scipy.linalg.expm`` (scaling and squaring with Padé approximants).

    Slow on a loaded machine when OpenBLAS runs several threads for these small matrices (2.3 ms
    against 31 µs per 5 × 5 call with ``OPENBLAS_NUM_THREADS=1``); set that variable where many
    periods are scanned.

    Examples
    --------
    >>> bool(np.allclose(expm(np.array([[0.0, 1.0], [0.0, 0.0]])), [[1.0, 1.0], [0.0, 1.0]]))
    True
    """
    from scipy.linalg import expm as _scipy_expm

    return _scipy_expm(_square("M", M))


def _square(name: str, value) -> np.ndarray:
    """``value`` as a square float array of finite real numbers (at least 1 × 1), else ValueError naming ``name``."""
    arr = real_array(name, value)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1] or arr.shape[0] == 0:
        raise ValueError(f"{name} must be a square matrix, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} must be finite, got {short_repr(value)}")
    return arr


def zoh(A, B, dt) -> tuple[np.ndarray, np.ndarray]:
    """The plant sampled through a zero-order hold: x(k+1) = Φ x(k) + Γ v(k).

    Φ = exp(A Δt) and Γ = ∫₀^Δt exp(A s) ds B, both from one matrix exponential of the block
    matrix [[A, B], [0, 0]] Δt (exact for v constant over each period).

    Parameters
    ----------
    A : array_like (n, n), B : array_like (n, m)
    dt : float
        Sampling period Δt [s], positive.

    Returns
    -------
    Phi : ndarray (n, n)
    Gamma : ndarray (n, m)

    Examples
    --------
    >>> from invpend.plant import paper, model
    >>> A, B = model.linear_model(paper.table1())
    >>> dt = paper.sampling_period()
    >>> Phi, Gam = zoh(A, B, dt)
    >>> Phi.shape, Gam.shape
    ((4, 4), (4, 1))
    >>> bool(np.allclose(Phi, expm(A * dt)))
    True
    """
    A = _square("A", A)
    B = real_array("B", B)
    if B.ndim > 2 or B.shape[:1] != A.shape[:1] or B.size == 0 or not np.isfinite(B).all():
        raise ValueError(f"B must be finite with shape ({A.shape[0]},) or ({A.shape[0]}, m) for A of shape {A.shape}, "
                         f"got shape {B.shape}")
    B = B.reshape(A.shape[0], -1)
    h = _positive("dt", dt)
    n, m = A.shape[0], B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * h
    M[:n, n:] = B * h
    E = expm(M)
    return E[:n, :n], E[:n, n:]


def run_around(flags, i: int) -> tuple[int, int]:
    """The first and last index (lo, hi) of the run of consecutive True ``flags`` through index ``i``.

    Walks from ``i`` down and up while the neighbours are True. Used to find the stable stretch
    of a gain scan around the designed gains; ``flags[i]`` must be True (there is no run through a
    False index), or ValueError.

    Examples
    --------
    >>> run_around([False, True, True, True, False], 2)
    (1, 3)
    >>> run_around([False, True], 0)
    Traceback (most recent call last):
    ...
    ValueError: flags[0] must be True: no run of True values passes through it
    """
    lo = hi = int(i)
    if not 0 <= lo < len(flags):
        raise ValueError(f"i must index flags (0 .. {len(flags) - 1}), got {i!r}")
    if not flags[lo]:
        raise ValueError(f"flags[{lo}] must be True: no run of True values passes through it")
    while lo > 0 and flags[lo - 1]:
        lo -= 1
    while hi < len(flags) - 1 and flags[hi + 1]:
        hi += 1
    return lo, hi
