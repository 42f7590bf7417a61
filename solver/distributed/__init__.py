"""Scale-out on a Dask cluster: a batch's cases in chunks (``run_cases``) and many spec files
(``run_specs``), on a local cluster of worker processes or on a scheduler's workers anywhere.

Dask is an optional extra (``pip install 'cmech[distributed]'``) and is imported only when a run
starts; this package imports without it.

Public surface::

    from solver.distributed import run_cases, run_specs, connect, DistributedError
"""

from ._cluster import CONNECT_TIMEOUT, EXTRA_HINT, DistributedError, connect, require_distributed
from ._dask import run_cases, solve_chunk
from ._specs import JOINT_FIELDS, SPEC_FIELDS, run_specs, solve_specs

__all__ = ["run_cases", "run_specs", "connect", "require_distributed", "DistributedError", "solve_chunk",
           "solve_specs", "SPEC_FIELDS", "JOINT_FIELDS", "EXTRA_HINT", "CONNECT_TIMEOUT"]
