"""cmech solver: planar compliant mechanisms by the global coordinate model (GCM)
and generalized multiple shooting (GMSM).

Public surface::

    from solver import solve, sweep, build_model, load_spec, SpecError, Result
"""

from . import _jit  # noqa: F401  (numba cache keyed by the compiled sources; before any kernel)
from ._arclength import arclength_sweep
from ._expr import ExprError, parse_formula
from ._kernel import INTEGRATORS, Tableau
from ._materials import MATERIAL_NOTE, MATERIALS
from ._methods import METHODS, Method
from ._model import Model, build_model
from ._result import CheckResult, JointResult, LinkResult, LinkSamples, Reaction, Result, Stability
from ._solve import WARM_UP_STAGES, SolveState, kernels_compiled, solve, solve_model, warm_up
from ._spec import Spec, SpecError, load_spec, spec_json_schema
from ._stability import StabilityInfo, assess_stability
from ._sweep import SWEEP_FIELDS, CriticalFrame, SweepPlan, SweepResult, iter_sweep, plan_sweep, sweep, sweep_table
from ._tables import format_table, table_dict

__all__ = [
    "arclength_sweep", "ExprError", "parse_formula", "INTEGRATORS", "Tableau", "METHODS", "Method", "Model",
    "build_model", "CheckResult", "JointResult", "LinkResult", "LinkSamples", "Reaction", "Result", "Stability",
    "SolveState", "solve", "warm_up", "kernels_compiled", "WARM_UP_STAGES", "solve_model", "Spec", "SpecError",
    "load_spec", "spec_json_schema", "SWEEP_FIELDS", "SweepResult", "CriticalFrame", "sweep", "plan_sweep",
    "iter_sweep", "sweep_table", "SweepPlan", "format_table", "table_dict", "StabilityInfo", "assess_stability",
    "MATERIALS", "MATERIAL_NOTE",
]
