"""invpend: a course on, and a replication of, Matsuzaka (1990), 倒立振子のモデリングと制御.

Conventions (used everywhere in the package and the notebooks):

- State order is the paper's (20): x = (x, θ, dx/dt, dθ/dt); the input is the motor voltage v [V].
- θ > 0 leans the pendulum towards +x, so that eq. (3) reads m d²/dt²(x + L sin θ) = H.
- Control law v = K x and closed loop A + B K, as in eqs. (38)-(39); Table 2's gains are positive.
- SI units throughout; G is a force per volt [N/V] (Table 1 prints kg/V).

The public names are imported lazily, so ``import invpend`` stays fast.
"""

from importlib import import_module

from .params import PendulumParams
from .model import linear_model, nonlinear_dynamics
from . import paper

__version__ = "0.1.0"

# public name -> module that defines it (imported on first use)
_LAZY = {
    "derivation": "invpend.derivation",
    "estimation": "invpend.estimation",
    "design": "invpend.design",
    "simulation": "invpend.simulation",
    "rig": "invpend.rig",
    "replication": "invpend.replication",
    "plots": "invpend.plots",
    "exercises": "invpend.exercises",
    "hardware": "invpend.hardware",
    "metrics": "invpend.metrics",
    "experiments": "invpend.experiments",
    "numerics": "invpend.numerics",
    "compensation": "invpend.compensation",
    "calibration": "invpend.calibration",
    "controller": "invpend.controller",
    "export": "invpend.export",
    "student": "invpend.student",
    "robustness": "invpend.robustness",
    "kalman": "invpend.kalman",
    "swing_up": "invpend.swing_up",
    "estimate_pendulum": "invpend.estimation",
    "estimate_cart_step": "invpend.estimation",
    "place_gains": "invpend.design",
    "simulate": "invpend.simulation",
    "simulate_batch": "invpend.simulation",
    "read_log": "invpend.rig",
    "write_log": "invpend.rig",
}

__all__ = ["PendulumParams", "linear_model", "nonlinear_dynamics", "paper", *_LAZY]


def __getattr__(name):
    if name in _LAZY:
        module = import_module(_LAZY[name])
        value = module if _LAZY[name].endswith("." + name) else getattr(module, name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'invpend' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
