"""Batches: one mechanism, many cases (load values, rigidities, geometry, shapes), arrays in and out.

Public surface::

    from solver.batch import solve_batch, BatchResult, read_cases
"""

from ._batch import CHUNK_SECONDS, batch_compiled, load_matrix, reference_case, solve_batch, warm_up_batch
from ._cases import MAX_CASES, CasePath, Cases, read_cases, resolve_path, spec_data
from ._result import STATUS_COLUMNS, BatchResult, answer_columns

__all__ = ["solve_batch", "warm_up_batch", "batch_compiled", "load_matrix", "reference_case", "BatchResult", "Cases",
           "CasePath", "read_cases", "resolve_path", "spec_data", "answer_columns", "STATUS_COLUMNS", "MAX_CASES",
           "CHUNK_SECONDS"]
