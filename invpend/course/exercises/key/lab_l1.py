"""The answer key of lab sheet L1, pendulum swing (``lab/L1_pendulum_swing.ipynb``)."""

from __future__ import annotations

import functools

import invpend
from invpend.analysis import estimation
from invpend import rig
from invpend.course.exercises.core import exercise, open_exercise
from invpend.course.exercises.key.common import _p1


def _swing():
    """The sheet's (est, m, L) from the class's newest swing (or the virtual rig's log)."""
    return _swing_at(rig.lookup_token())


@functools.lru_cache(maxsize=None)
def _swing_at(_where):
    log = rig.read_log(rig.recording_or_virtual("pendulum_swing"))
    m = log.header.get("m_kg", _p1().m)
    L = log.header.get("L_m", _p1().L)
    return invpend.estimate_pendulum(log.t, log.theta, m, L), m, L


@exercise("L1.1", "numeric", points=2, answer="J_mine", rtol=1e-6, places=6, variant=True, givens=("est", "m", "L"))
def _(est=None, m=None, L=None):
    if est is None or m is None or L is None:
        est, m, L = _swing()
    return estimation.inertia_from_period(est.period_undamped, m, L, _p1().g)  # the statement names Table 1's g


@exercise("L1.2", "numeric", points=2, answer="J_rod", rtol=1e-6, places=6, variant=True, givens=("m", "L"))
def _(m=None, L=None):
    if m is None or L is None:
        _est, m, L = _swing()
    return estimation.rod_inertia(m, 2 * L, about="centre")


@exercise("L1.3", "numeric", points=2, answer="zeta_mine", rtol=1e-4, places=6, variant=True, givens=("est",))
def _(est=None):
    return (est if est is not None else _swing()[0]).damping_ratio


open_exercise("L1.4", points=4)

