"""Dynamics (thesis Ch. 3-4): Newmark time stepping with a GMSM solve of the links' equations of motion on
every step, over the same GCM tables as the statics.

Data path: ``_simulate`` (spec -> static twin -> initial state -> time loop) uses ``_problem`` (one step's
shooting system), ``_kernel`` (the compiled flow of a link in motion), ``_newmark`` (the time
discretization as data) and returns ``_history`` (frames and energies).

Public surface::

    from solver.dynamics import simulate, iter_simulation, History, Frame
"""

from ._history import ENERGY_FIELDS, Frame, History
from ._newmark import SCHEMES, NewmarkStep, Scheme
from ._simulate import iter_simulation, simulate, warm_up_dynamics

__all__ = ["simulate", "iter_simulation", "warm_up_dynamics", "History", "Frame", "ENERGY_FIELDS", "NewmarkStep",
           "Scheme", "SCHEMES"]
