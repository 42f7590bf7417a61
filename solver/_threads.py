"""BLAS threads for small systems.

numpy and scipy each load their own OpenBLAS, and each spins a pool of threads
after a call.  The solver's dense matrices are small (tens to a few hundred
unknowns, thousands of LAPACK calls per second), where two pools spinning against
each other on a 2-core machine cost more than the factorizations (the stability
test of a six-bar: 8.0 ms with the default pools, 1.6 ms with one thread).
:func:`small_system_threads` runs a solve with one BLAS thread when its model is
small; overlapping solves (server threads) share the limit, which the last one
to leave restores.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["small_system_threads", "SMALL_SYSTEM_UNKNOWNS"]

SMALL_SYSTEM_UNKNOWNS = 1200  # GCM unknowns (6 per link) up to which a solve runs on one BLAS thread

_LOCK = threading.Lock()
_state: dict[str, Any] = {"depth": 0, "restore": None, "controller": None}


def _controller() -> Any:
    if _state["controller"] is None:
        try:
            from threadpoolctl import ThreadpoolController
        except ImportError:  # pragma: no cover - a declared dependency
            _state["controller"] = False
        else:
            _state["controller"] = ThreadpoolController()
    return _state["controller"]


@contextmanager
def small_system_threads(unknowns: int) -> Iterator[None]:
    """One BLAS thread while the block runs, when ``unknowns`` <= :data:`SMALL_SYSTEM_UNKNOWNS`."""
    if unknowns > SMALL_SYSTEM_UNKNOWNS:
        yield
        return
    with _LOCK:
        ctl = _controller()
        if ctl and _state["depth"] == 0:
            _state["restore"] = ctl.limit(limits=1, user_api="blas")
        _state["depth"] += 1
    try:
        yield
    finally:
        with _LOCK:
            _state["depth"] -= 1
            if _state["depth"] == 0 and _state["restore"] is not None:
                _state["restore"].restore_original_limits()
                _state["restore"] = None
