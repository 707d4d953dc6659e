"""What a run of the sampled-data loop returns."""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["SimulationResult"]


@dataclasses.dataclass(frozen=True)
class SimulationResult:
    """One run of the sampled-data loop.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times k dt [s] (up to where the run stopped).
    states : ndarray, shape (n, 4)
        True plant state (x, θ, dx/dt, dθ/dt) at the samples.
    v : ndarray, shape (n,)
        Voltage actually applied to the motor just after each sample [V] (after D/A,
        amplifier saturation, dead zone, limit switch and delay).
    v_cmd : ndarray, shape (n,)
        Voltage computed by the control law at each sample [V] (before the D/A).
    x_hat : ndarray, shape (n, 4)
        The controller's estimate of the state at each sample (measured x, θ after noise and
        A/D; velocities exact, by differences or from the observer; NaN for a controller object,
        which keeps its estimate to itself).
    dt : float
        Sampling period [s].
    fell : bool
        The pendulum passed ``fall_angle``; integration stopped at the first sample beyond it
        (the last row of ``states``; no control was computed there, so the last ``v``,
        ``v_cmd`` and ``x_hat`` are NaN).
    diverged : bool
        The state became non-finite or larger than ``max_state``; integration stopped at the
        last finite sample.
    hit_end : bool
        The cart reached an end stop (only with ``rail``).
    stop_time : float or None
        Time of the last sample when the run stopped early, else None.
    options : dict
        The options the run used (defaults filled in).
    """

    t: np.ndarray
    states: np.ndarray
    v: np.ndarray
    v_cmd: np.ndarray
    x_hat: np.ndarray
    dt: float
    fell: bool = False
    diverged: bool = False
    hit_end: bool = False
    stop_time: float | None = None
    options: dict = dataclasses.field(default_factory=dict, repr=False)

    @property
    def stopped(self) -> bool:
        """True when the run ended before ``t_end`` (fell or diverged)."""
        return self.fell or self.diverged

    @property
    def x(self) -> np.ndarray:
        """Cart position [m]."""
        return self.states[:, 0]

    @property
    def theta(self) -> np.ndarray:
        """Pendulum angle [rad]."""
        return self.states[:, 1]
