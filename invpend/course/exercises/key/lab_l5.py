"""The answer key of lab sheet L5, sampling period (``lab/L5_sampling_period.ipynb``)."""

from __future__ import annotations

from invpend.plant import paper
from invpend import simulation
from invpend.rig.controller import quantisation_steps
from invpend.course.exercises.core import exercise, open_exercise
from invpend.course.exercises.key.common import _case2_config, _identified_AB


@exercise("L5.1", "numeric", points=2, answer="volts_per_code_25ms", rtol=1e-6)
def _():
    return quantisation_steps(_case2_config(0.025))["v_thetadot"]


@exercise("L5.2", "numeric", points=2, answer="boundary_case3", rtol=1e-6, places=6, variant=True, givens=("A", "B"))
def _(A=None, B=None):
    A, B = _identified_AB(A, B)
    return simulation.stability_boundary(A, B, paper.table2()[2].gains, dt_max=0.2, n_grid=20, velocity="difference")


open_exercise("L5.3", points=4)

