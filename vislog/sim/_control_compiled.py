"""The controller's algebra compiled with numba: the lockstep ensembles' torque demand.

:data:`demand` is :func:`vislog.sim.controller._demand` itself, compiled: the same source, so the
same sums and products in the same order as IEEE double operations (numba compiles without
``fastmath``: no reassociation, no FMA contraction) and the same bits as the Python function
(``tests/sim/test_sim_controller.py`` compares them on random inputs; the lockstep ensemble,
which uses it, is compared with single runs, which do not, in ``tests/sim/test_ensemble.py``).
The ``sin``/``cos`` of the controller stay in Python (:func:`~vislog.sim.controller.
flatness_control` passes them in), so no transcendental function moves from libm to compiled
code, and so does the moment-map inversion (its ``sin``/``cos`` at every Newton iterate).

Like :mod:`vislog.sim._rk4_compiled`, only the ensembles (``run_closed_loop(..., compiled=
True)``) import this module: a single run never loads numba.
"""

from __future__ import annotations

from vislog._jit import njit
from vislog.sim.controller import _demand

__all__ = ["demand"]

#: :func:`vislog.sim.controller._demand` compiled: ``demand(z, c)`` on float64 arrays ``(43,)``
#: and ``(21,)``.
demand = njit(nogil=True)(_demand)
