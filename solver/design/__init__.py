"""Design optimization (thesis Section 5.6): variables by spec path, objective and constraints on result
quantities, gradients from the converged Jacobian, scipy's SLSQP or trust-constr.

Data path: spec ``design`` block -> :class:`DesignProblem` (paths, bounds, quantities checked) ->
design points (a solve each) and their sensitivities (``J dz/dp = -dG/dp``) -> the optimizer ->
:class:`DesignResult`.

Public surface::

    from solver.design import optimize, DesignResult, DesignProblem
"""

from ._optimize import FEASIBILITY, DesignResult, Iteration, optimize
from ._quantities import bending_energy, check_quantity, quantity
from ._sensitivity import STEP, DesignPoint, DesignProblem

__all__ = ["optimize", "DesignResult", "Iteration", "DesignProblem", "DesignPoint", "quantity", "check_quantity",
           "bending_energy", "FEASIBILITY", "STEP"]
