"""Solver methods: one small base class and a registry (like scipy's ``OdeSolver``).

A method is data: whether links are cut into several shooting segments, which
correction is computed from ``(J, G)`` at an iterate, and which line search
damps it.  The damped iteration itself is shared and compiled
(:func:`solver._newton.run_iteration`).

=============  ====================  =========================================
name           segments              correction
=============  ====================  =========================================
``gmsm``       automatic, >= 1       Newton, ``J dz = -G``  (thesis Ch. 3.3.2)
``gsm``        1 (single shooting)   Gauss-Newton least squares (Ch. 2.2.1),
                                     quadratic-interpolation line search
``bounded-gn`` 1 (single shooting)   bounded least squares / QP (Ch. 2.2.2)
=============  ====================  =========================================
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ._kernel import INTEGRATORS
from ._newton import CONVERGED, CORRECTIONS, MAX_ITER, MIN_DAMPING, ROUNDING, SEARCHES, STATUS_MESSAGES, run_iteration
from ._shooting import System

__all__ = ["Method", "METHODS", "INTEGRATORS", "IterationResult", "iterate", "unbounded", "MIN_DAMPING"]


@dataclass
class IterationResult:
    """Outcome of one damped iteration at a fixed load factor."""

    z: np.ndarray
    converged: bool
    iterations: int
    residual: float
    message: str
    full_steps: bool
    jac: np.ndarray | None = None
    ends: tuple[np.ndarray, np.ndarray] | None = None  # segment end states at the start and at z


class Method:
    """Base class of solver methods: subclasses set the class attributes.

    Attributes
    ----------
    name : str
        Registry key (``solver.method`` in a spec).
    multiple_shooting : bool
        Whether links may be cut into several shooting segments.
    correction : {"newton", "gauss-newton", "bounded"}
        How a correction is computed from ``(J, G)``.
    line_search : {"armijo", "quadratic"}
    """

    name: ClassVar[str] = ""
    multiple_shooting: ClassVar[bool] = True
    correction: ClassVar[str] = "newton"
    line_search: ClassVar[str] = "armijo"


class GMSM(Method):
    name = "gmsm"
    multiple_shooting = True
    correction = "newton"


class GSM(Method):
    name = "gsm"
    multiple_shooting = False
    correction = "gauss-newton"
    line_search = "quadratic"


class BoundedGN(Method):
    name = "bounded-gn"
    multiple_shooting = False
    correction = "bounded"


METHODS: dict[str, type[Method]] = {m.name: m for m in (GMSM, GSM, BoundedGN)}


def iterate(method: Method, system: System, z0: np.ndarray, tol: float, max_iter: int,
            bounds: tuple[np.ndarray, np.ndarray] | None = None, t_end: float = math.inf,
            min_damping: float = MIN_DAMPING, clock: np.ndarray | None = None) -> IterationResult:
    """Damped (Gauss-)Newton iteration until ``max|G| <= tol``.

    Parameters
    ----------
    system : System
        The compiled system of a problem at a load (:meth:`Problem.system`).
    z0 : ndarray, shape (n,)
    tol : float
        Residual tolerance (scaled units, max norm).
    bounds : (lb, ub), optional
        Only used by bounded methods.
    t_end : float
        ``time.perf_counter()`` value after which the iteration stops.
    min_damping : float
        Smallest step fraction the line search tries before giving up.
    clock : ndarray, shape (2,), optional
        The solve's longest evaluation and correction times so far, updated in place
        (:func:`solver._newton.run_iteration`); a fresh one by default.
    """
    n = system.asm[16][1].shape[0] + (1 if system.border[0] else 0)  # (the band layout's order, plus the border)
    if z0.shape != (n,):
        raise ValueError(f"a start of {z0.shape} unknowns for a system of {n}: a state of another discretization")
    if bounds is None:
        bounds = unbounded(z0.size)
    y, status, its, res, full, J, y1_start, y1 = run_iteration(
        np.ascontiguousarray(z0, dtype=float), CORRECTIONS[method.correction], SEARCHES[method.line_search],
        system.angle_mask, float(tol), int(max_iter), bounds[0], bounds[1], float(min_damping), float(t_end),
        system.flow, system.asm, system.load_base, system.load_dir, system.border,
        np.zeros(2) if clock is None else clock)
    message = STATUS_MESSAGES[status].format(max_iter=max_iter)
    return IterationResult(y, status in (CONVERGED, ROUNDING), int(its), float(res), message,
                           bool(full) and status != MAX_ITER, J if J.size else None, (y1_start, y1))


@functools.lru_cache(maxsize=64)
def unbounded(n: int) -> tuple[np.ndarray, np.ndarray]:
    lb = np.full(n, -np.inf)
    ub = np.full(n, np.inf)
    return lb, ub
