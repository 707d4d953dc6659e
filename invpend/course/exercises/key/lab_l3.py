"""The answer key of lab sheet L3, cart position loop (``lab/L3_cart_position_loop.ipynb``)."""

from __future__ import annotations

import numpy as np

import invpend
from invpend.analysis import estimation
from invpend import rig
from invpend.course.exercises.core import exercise, open_exercise
from invpend.course.exercises.key.common import _K1


def _step_estimate(est):
    if est is None:
        log = rig.read_log(rig.recording_or_virtual("cart_position_step", K1=_K1()))
        h = log.header
        G = rig.force_per_volt(log)[0]
        est = invpend.estimate_cart_step(log.t, log.x, K1=h["K1_V_per_m"], G=G, step=h["step_m"], t_step=h.get("step_time_s"))
    return est


@exercise("L3.1", "numeric", points=2, answer="zeta_mine", rtol=1e-9, places=6, variant=True, givens=("est",))
def _(est=None):
    return estimation.zeta_from_overshoot(_step_estimate(est).overshoot)


@exercise("L3.2", "array", points=3, answer="mu_M", rtol=1e-6, places=6, variant=True, givens=("est",))
def _(est=None):
    est = _step_estimate(est)
    return np.array([est.mu, est.M])


open_exercise("L3.3", points=5)

