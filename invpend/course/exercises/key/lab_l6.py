"""The answer key of lab sheet L6, swing-up (``lab/L6_swing_up.ipynb``)."""

from __future__ import annotations

import numpy as np

from invpend.analysis import estimation
from invpend.rig import swing_up as su
from invpend.course.exercises.core import exercise
from invpend.course.exercises.key.common import _swing_verdict


def _identified(identified):
    """The sheet's identified plant: the class's recordings, else the virtual rig's logs."""
    if identified is None:
        return estimation.estimate_all_from_logs()
    return identified


@exercise("L6.1", "array", points=2, answer="thd_E", rtol=1e-6, places=6, variant=True, givens=("identified",))
def _(identified=None):
    plant = _identified(identified)
    w = su.power_balance(plant)["theta_dot_bottom"]
    return np.array([w, 0.5 * plant.inertia_pivot * w**2])


def _verdict_L6_2(answer, identified=None):
    return _swing_verdict(answer, _identified(identified), rail=0.30, margin=0.05)


@exercise("L6.2", "design", points=4, answer="design_L6_2", variant=True, givens=("identified",), verdict=_verdict_L6_2,
          reason="reason_L6_2", reason_points=2)
def _(identified=None):
    # the catch is sensitive to the plant (a rig's peak |x| moves by centimetres between near designs):
    # the first of a few designs that this rig's identified plant passes, the course's (3, 3) first
    plant = _identified(identified)
    for design in _L6_2_DESIGNS:
        if _verdict_L6_2(design, plant)[0]:
            return design
    return None


#: (a_max [m/s²], centre_omega [rad/s]) tried in this order for the reference answer of L6.2; the harder
#: pushes (4 and 4.5 m/s²) last: they are what a rig with a stiffer pivot (ε near the top of its range) needs
_L6_2_DESIGNS = (tuple((a, w) for w in (3.0, 3.5, 2.5, 4.0) for a in (3.0, 2.5, 2.0, 3.5))
                 + tuple((a, w) for a in (4.0, 4.5) for w in (3.0, 2.5, 3.5, 4.0)))
