"""The answer key of lab sheet L2, cart at constant voltage (``lab/L2_cart_constant_voltage.ipynb``)."""

from __future__ import annotations

from scipy.optimize import brentq

from invpend.analysis import estimation
from invpend import rig
from invpend.course.exercises.core import exercise, open_exercise
from invpend.course.exercises.key.common import _p1


def _added_mass(est, M_star):
    if est is None or M_star is None:
        run0 = rig.read_log(rig.recording_or_virtual("cart_constant_voltage"))
        run1 = rig.read_log(rig.recording_or_virtual("cart_constant_voltage_added_mass"))
        M_star = run1.header["added_mass_kg"] if M_star is None else M_star
        if est is None:
            G = rig.force_per_volt(run0)[0]
            est = estimation.estimate_cart_added_mass(run0.t, run0.x, run1.t, run1.x, M_star, v=run0.header["voltage_V"], G=G)
    return est, M_star


@exercise("L2.1", "numeric", points=2, answer="M_mine", rtol=1e-9, places=6, variant=True, givens=("est", "M_star"))
def _(est=None, M_star=None):
    est, M_star = _added_mass(est, M_star)
    return estimation.mass_from_added_mass(est.run.tau, est.run_added.tau, M_star)


@exercise("L2.2", "numeric", points=2, answer="M_star_needed", rtol=1e-6)
def _():
    M = _p1().M
    return brentq(lambda ms: estimation.added_mass_sensitivity(M, ms) - 5.0, 1e-3 * M, 1e3 * M, xtol=1e-14)


open_exercise("L2.3", points=4)

