"""Power series segment flow (thesis App. D), same contract as :func:`solver._kernel.flow_segments`.

For a link with constant undeformed curvature ``eta'`` (straight: 0, circular arc: constant),
uniform section (``I(0)/I(u) = 1``) and no shear, the forward-mode state ``(psi, m, x, y)``
obeys::

    psi'  = eta' + (L/EI) m,      m' = L (h sin psi - v cos psi),
    psi'' = (L^2/EI) (h sin psi - v cos psi),    x' = L cos psi,  y' = L sin psi.

Each segment is cut into ``n`` equal steps of length ``H = du / n``.  In a step, with ``t`` the
local coordinate from the step start, ``psi`` is replaced by its Taylor polynomial of degree
``N = order``::

    psi(t) ~ sum_{k=0}^{N} p_k t^k,   p_0 = psi(0),  p_1 = eta' + (L/EI) m(0),
    p_{k+2} = (L^2/EI) (h s_k - v c_k) / ((k+1)(k+2)),   k = 0 .. N-2,

where ``s_k, c_k`` are the Taylor coefficients of ``sin psi`` and ``cos psi``, obtained by the
standard recurrences of Taylor arithmetic (valid for any order, no hand-expanded formulas)::

    s_0 = sin p_0,  c_0 = cos p_0,
    s_k =  (1/k) sum_{j=1}^{k} j p_j c_{k-j},    c_k = -(1/k) sum_{j=1}^{k} j p_j s_{k-j}.

At the step end ``t = H``: ``psi`` is the truncated series, ``m`` comes from its derivative,
``m = (psi'(H) - eta') / (L/EI) = m(0) + sum_{k>=2} k p_k H^{k-1} / (L/EI)``, and ``x, y`` are
``q``-point Gauss-Legendre quadratures of ``L cos psi``, ``L sin psi`` over the step using the
truncated series (Eq. D.3).  One step per link (``n = 1``) is the thesis' algebraic method; more
steps turn it into a Taylor-series integrator.

The sensitivities ``S = d y1 / d [psi0, m0, x0, y0, h, v]`` are the exact derivatives of this
algebraic map, by forward-mode differentiation: every Taylor coefficient carries its gradient
with respect to the 6 inputs, chained across the steps of a segment.

Accuracy notes (measured, see ``tests/test_series.py``):

* Because ``m`` is taken from the derivative of the degree-``N`` series (a degree ``N - 1``
  polynomial), the multi-step integrator converges with order ``N - 1`` in the step count, not
  ``N`` (``order = 2`` is Euler for ``m``).
* One step per link is accurate only at small loads: for a tip-loaded unit cantilever started
  from its exact root state, ``N >= 5`` puts the tip within ``1e-3 L`` at ``k = PL^2/EI = 1``, but
  no order 2..7 gets within ``5 %`` of ``L`` at ``k = 5``; the Maclaurin series about the clamp
  is then evaluated near or beyond its radius of convergence (which shrinks like ``1/sqrt(k)``),
  so raising the order does not help there.  More steps do.
* Default quadrature: :data:`DEFAULT_GAUSS_POINTS` ``= 12`` points, independent of the order.
  The integrand ``cos psi(t)`` is entire; the Gauss error for a step turning the tangent by an
  angle ``Theta`` behaves like ``(q!)^4 / ((2q+1) ((2q)!)^3) Theta^{2q}``, which for ``q = 12`` is
  below ``1e-15`` up to ``Theta = 2 pi`` (the full circle of App. D Ex. 1 in one step), so the
  quadrature is never the accuracy bottleneck of the series (for ``q = 8`` the same bound gives
  ``~1e-10`` at ``2 pi``, and ``q = order + 1 = 3`` leaves ``2e-2`` there).  The cost of a
  Gauss point is one Horner evaluation with 6 gradient directions and one ``sin``/``cos``,
  small next to the coefficient recurrences' ``O(N^2)`` work; callers who take many steps per
  segment can pass fewer points.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit

from ._kernel import MODE_FORWARD

__all__ = [
    "SERIES_ORDERS",
    "DEFAULT_GAUSS_POINTS",
    "gauss_rule",
    "flow_segments_series",
    "series_flow",
]

SERIES_ORDERS = range(2, 8)
"""Valid series orders ``N`` (degree of the ``psi`` polynomial), 2..7 as in App. D."""

DEFAULT_GAUSS_POINTS = 12
"""Gauss-Legendre points per step used by :func:`series_flow` unless told otherwise."""


@functools.lru_cache(maxsize=16)
def gauss_rule(q: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on ``[-1, 1]``.

    Parameters
    ----------
    q : int
        Number of points (>= 1).

    Returns
    -------
    nodes : ndarray, shape (q,)
    weights : ndarray, shape (q,)
    """
    if q < 1:
        raise ValueError(f"need at least one Gauss point, got {q}")
    nodes, weights = np.polynomial.legendre.leggauss(q)
    return np.ascontiguousarray(nodes, dtype=float), np.ascontiguousarray(weights, dtype=float)


@njit(cache=True, nogil=True)
def _coefficients(order: int, ell: float, flex: float, curv: float, h: float, v: float,
                  psi0: float, m0: float, dpsi0: np.ndarray, dm0: np.ndarray,
                  p: np.ndarray, dp: np.ndarray, s: np.ndarray, ds: np.ndarray,
                  c: np.ndarray, dc: np.ndarray) -> None:
    """Taylor coefficients of ``psi`` about the step start and their gradients.

    Parameters
    ----------
    order : int
        Series degree ``N`` (>= 2).
    ell, flex, curv : float
        ``L``, ``L/EI`` and the constant ``eta'``.
    h, v : float
        Internal force.
    psi0, m0 : float
        State at the step start.
    dpsi0, dm0 : ndarray, shape (6,)
        Their gradients with respect to ``[psi0, m0, x0, y0, h, v]`` of the segment start.
    p, dp : ndarray, shapes (N+1,), (N+1, 6)
        Output: coefficients ``p_k`` and gradients.
    s, ds, c, dc : ndarray, shapes (N+1,), (N+1, 6)
        Work arrays: coefficients of ``sin psi`` and ``cos psi`` (entries ``0 .. N-2`` used).
    """
    a = ell * flex
    p[0] = psi0
    p[1] = curv + flex * m0
    s[0] = math.sin(psi0)
    c[0] = math.cos(psi0)
    for i in range(6):
        dp[0, i] = dpsi0[i]
        dp[1, i] = flex * dm0[i]
        ds[0, i] = c[0] * dpsi0[i]
        dc[0, i] = -s[0] * dpsi0[i]
    for k in range(order - 1):
        if k >= 1:
            sk = 0.0
            ck = 0.0
            for j in range(1, k + 1):
                sk += j * p[j] * c[k - j]
                ck += j * p[j] * s[k - j]
            s[k] = sk / k
            c[k] = -ck / k
            for i in range(6):
                dsk = 0.0
                dck = 0.0
                for j in range(1, k + 1):
                    dsk += j * (dp[j, i] * c[k - j] + p[j] * dc[k - j, i])
                    dck += j * (dp[j, i] * s[k - j] + p[j] * ds[k - j, i])
                ds[k, i] = dsk / k
                dc[k, i] = -dck / k
        r = a / ((k + 1) * (k + 2))
        p[k + 2] = r * (h * s[k] - v * c[k])
        for i in range(6):
            dp[k + 2, i] = r * (h * ds[k, i] - v * dc[k, i])
        dp[k + 2, 4] += r * s[k]
        dp[k + 2, 5] -= r * c[k]


@njit(cache=True, nogil=True)
def _horner(order: int, p: np.ndarray, dp: np.ndarray, t: float, grad: np.ndarray) -> float:
    """Value of ``sum_k p_k t^k`` and its gradient ``grad (6,)``."""
    val = p[order]
    for i in range(6):
        grad[i] = dp[order, i]
    for k in range(order - 1, -1, -1):
        val = val * t + p[k]
        for i in range(6):
            grad[i] = grad[i] * t + dp[k, i]
    return val


@njit(cache=True, nogil=True)
def flow_segments_series(par: np.ndarray, y0: np.ndarray, hv: np.ndarray, curv: np.ndarray,
                         nsteps: np.ndarray, order: int, gauss_nodes: np.ndarray,
                         gauss_weights: np.ndarray, record: bool
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Power series flow of every segment with exact sensitivities of the algebraic map.

    Parameters
    ----------
    par : ndarray, shape (K, 5)
        Per segment ``(L, L/EI, kappa G A, mode, du)`` in scaled units; ``kappa G A`` must be 0
        (no shear) and ``mode`` forward.
    y0 : ndarray, shape (K, 4)
        Segment start states ``(psi, m, x, y)``.
    hv : ndarray, shape (K, 2)
        Internal force ``(h, v)`` of the segment's link.
    curv : ndarray, shape (K,)
        Constant ``eta'`` of each segment (0 for a straight link).
    nsteps : ndarray of int, shape (K,)
        Equal steps per segment (>= 1).
    order : int
        Series degree ``N`` (>= 2; :func:`series_flow` restricts it to :data:`SERIES_ORDERS`).
    gauss_nodes, gauss_weights : ndarray, shape (q,)
        Gauss-Legendre rule on ``[-1, 1]`` for the ``x, y`` quadrature.
    record : bool
        Whether to store the state after every step.

    Returns
    -------
    y1 : ndarray, shape (K, 4)
        End states.
    S : ndarray, shape (K, 4, 6)
        ``d y1 / d [y0, h, v]`` of the truncated-series map.
    path : ndarray, shape (K, max(nsteps) + 1, 4) if ``record`` else (K, 1, 4)
        States at the step nodes (zeros unless ``record``).
    ok : ndarray of bool, shape (K,)
        False where non-finite numbers appeared.

    Raises
    ------
    ValueError
        ``order < 2``, a step count below 1, shear or inverse mode.
    """
    if order < 2:
        raise ValueError("series order must be >= 2")
    nseg = y0.shape[0]
    nq = gauss_nodes.shape[0]
    nmax = 1
    for k in range(nseg):
        if nsteps[k] < 1:
            raise ValueError("need at least one step per segment")
        if par[k, 2] != 0.0 or (par.shape[1] > 6 and (par[k, 5] != 0.0 or par[k, 6] != 0.0)):
            raise ValueError("the power series flow has no shear or axial strain")
        if int(par[k, 3]) != MODE_FORWARD:
            raise ValueError("the power series flow is forward mode only")
        nmax = max(nmax, nsteps[k])
    y1 = np.empty((nseg, 4))
    sens = np.empty((nseg, 4, 6))
    path = np.zeros((nseg, nmax + 1 if record else 1, 4))
    ok = np.ones(nseg, dtype=np.bool_)
    n1 = order + 1
    p = np.empty(n1)
    dp = np.empty((n1, 6))
    s = np.zeros(n1)
    ds = np.zeros((n1, 6))
    c = np.zeros(n1)
    dc = np.zeros((n1, 6))
    g = np.empty(6)
    dpsi0 = np.empty(6)
    dm0 = np.empty(6)
    for k in range(nseg):
        ell = par[k, 0]
        flex = par[k, 1]
        n = nsteps[k]
        H = par[k, 4] / n
        hh = hv[k, 0]
        vv = hv[k, 1]
        kap = curv[k]
        y = y0[k].copy()
        S = np.zeros((4, 6))
        for i in range(4):
            S[i, i] = 1.0
        if record:
            path[k, 0] = y
        for j in range(n):
            for i in range(6):
                dpsi0[i] = S[0, i]
                dm0[i] = S[1, i]
            _coefficients(order, ell, flex, kap, hh, vv, y[0], y[1], dpsi0, dm0, p, dp, s, ds, c, dc)
            # x, y by Gauss-Legendre quadrature of the truncated series over [0, H]
            for q in range(nq):
                t = 0.5 * H * (1.0 + gauss_nodes[q])
                wq = 0.5 * H * gauss_weights[q] * ell
                ps = _horner(order, p, dp, t, g)
                cq = math.cos(ps)
                sq = math.sin(ps)
                y[2] += wq * cq
                y[3] += wq * sq
                for i in range(6):
                    S[2, i] -= wq * sq * g[i]
                    S[3, i] += wq * cq * g[i]
            # m from the derivative of the series: m(0) + sum_{k>=2} k p_k H^(k-1) / flex
            dmv = 0.0
            for i in range(6):
                dm0[i] = 0.0
            hp = 1.0
            for kk in range(2, n1):
                hp *= H
                fk = kk * hp / flex
                dmv += fk * p[kk]
                for i in range(6):
                    dm0[i] += fk * dp[kk, i]
            y[1] += dmv
            for i in range(6):
                S[1, i] += dm0[i]
            y[0] = _horner(order, p, dp, H, g)
            for i in range(6):
                S[0, i] = g[i]
            if record:
                path[k, j + 1] = y
        finite = True
        for i in range(4):
            if not math.isfinite(y[i]):
                finite = False
            for cc in range(6):
                if not math.isfinite(S[i, cc]):
                    finite = False
        ok[k] = finite
        y1[k] = y
        sens[k] = S
    return y1, sens, path, ok


def series_flow(par: np.ndarray, y0: np.ndarray, hv: np.ndarray, curv: np.ndarray, nsteps: np.ndarray,
                order: int, *, gauss_points: int = DEFAULT_GAUSS_POINTS, record: bool = False
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Checked Python entry point of :func:`flow_segments_series`.

    Parameters
    ----------
    par : array_like, shape (K, 5)
        Per segment ``(L, L/EI, kappa G A = 0, mode = forward, du)``.
    y0 : array_like, shape (K, 4)
        Segment start states.
    hv : array_like, shape (K, 2)
        Internal forces.
    curv : array_like, shape (K,)
        Constant ``eta'`` per segment.
    nsteps : array_like of int, shape (K,)
        Steps per segment.
    order : int
        Series degree, one of :data:`SERIES_ORDERS`.
    gauss_points : int
        Gauss-Legendre points per step (default :data:`DEFAULT_GAUSS_POINTS`).
    record : bool
        Store the step-node states.

    Returns
    -------
    y1, S, path, ok
        As :func:`flow_segments_series`: shapes (K, 4), (K, 4, 6), (K, max(nsteps) + 1 or 1, 4),
        (K,).

    Raises
    ------
    ValueError
        Order outside :data:`SERIES_ORDERS`, bad shapes, or unsupported segments.
    """
    if isinstance(order, bool) or int(order) != order or int(order) not in SERIES_ORDERS:
        raise ValueError(f"series order must be one of {list(SERIES_ORDERS)}, got {order!r}")
    par_a = np.ascontiguousarray(par, dtype=float)
    y0_a = np.ascontiguousarray(y0, dtype=float)
    hv_a = np.ascontiguousarray(hv, dtype=float)
    curv_a = np.ascontiguousarray(curv, dtype=float)
    steps_a = np.ascontiguousarray(nsteps, dtype=np.int64)
    K = par_a.shape[0] if par_a.ndim == 2 else -1
    if (par_a.shape != (K, 5) or y0_a.shape != (K, 4) or hv_a.shape != (K, 2) or curv_a.shape != (K,)
            or steps_a.shape != (K,)):
        raise ValueError("shapes must be par (K, 5), y0 (K, 4), hv (K, 2), curv (K,), nsteps (K,)")
    nodes, weights = gauss_rule(gauss_points)
    return flow_segments_series(par_a, y0_a, hv_a, curv_a, steps_a, int(order), nodes, weights, record)
