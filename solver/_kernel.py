"""Compiled segment flow: explicit Runge-Kutta with variational equations.

One call integrates *all* shooting segments of *all* compliant links over
their own ``u`` intervals, together with the sensitivity matrix
``S = d y(u_end) / d [y(u_start), h, v]`` obtained from the variational
equations ``S' = J_y S + [0 | J_p]`` (no finite differences).

State of a segment (scaled units, see :mod:`solver._model`)::

    forward  y = (psi, m, x, y)   known eta'(u)       psi: section angle
    inverse  y = (eta, m, x, y)   known psi(u), psi'  eta: initial angle

with ``m`` the bending moment.  Right-hand sides (Eq. 5.1 / 5.4 of the
thesis, with the moment as state so that tapered links need no ``I'``)::

    forward:  psi' = eta' + (L/EI(u)) m          inverse:  eta' = psi' - (L/EI(u)) m
              m'   = L (h sin th - v cos th)               m'   = L (h sin th - v cos th)
              x'   = L cos th,  y' = L sin th              x'   = L cos eta, y' = L sin eta
    th = psi + gamma, gamma from  v cos th - h sin th = kappa G A gamma  (0 without shear;
                                                       the thesis' Eq. 5.1d, model "thesis-shear")

Simo-Reissner (models "extensible" and "reissner"; forward), with compliances
``ca = 1/EA`` and ``cg = 1/(kappa G A)`` (either may be 0)::

    psi' = eta' + (L/EI(u)) m
    N = h cos psi + v sin psi,   V = v cos psi - h sin psi     (section frame)
    x' = L ((1 + ca N) cos psi - cg V sin psi),   y' = L ((1 + ca N) sin psi + cg V cos psi)
    m' = h y' - v x'

Integrator coefficients are data (Butcher tableaux in :data:`INTEGRATORS`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit

__all__ = ["Tableau", "INTEGRATORS", "flow_segments", "flow_segments_opt", "MODE_FORWARD", "MODE_INVERSE"]

MODE_FORWARD = 0
MODE_INVERSE = 1
SHEAR_NEWTON_ITERS = 12


@dataclass(frozen=True)
class Tableau:
    """Explicit Runge-Kutta Butcher tableau.

    Attributes
    ----------
    A : ndarray, shape (s, s)
        Strictly lower triangular stage coefficients.
    b : ndarray, shape (s,)
    c : ndarray, shape (s,)
    order : int
    """

    name: str
    A: np.ndarray
    b: np.ndarray
    c: np.ndarray
    order: int
    series: int = 0  # > 0: not Runge-Kutta but the power series of this degree per step (thesis App. D)

    @property
    def stages(self) -> int:
        return len(self.b)


def _series_rule(degree: int) -> Tableau:
    """The power series method of degree ``degree`` as a registry entry: one "stage" at the step
    start (where the constant curvature is read); it converges with order ``degree - 1`` in the
    steps (``m`` comes from the derivative of the truncated series, see :mod:`solver._series`)."""
    return Tableau(f"series{degree}", np.zeros((1, 1)), np.ones(1), np.zeros(1), degree - 1, series=degree)


_TABLES = json.loads((Path(__file__).with_name("tableaux.json")).read_text())
"""Dormand-Prince tableaux as data (``solver/tableaux.json``; the tests check them against scipy's)."""


INTEGRATORS: dict[str, Tableau] = {
    "rk4": Tableau(
        "rk4",
        np.array([[0, 0, 0, 0], [0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1.0, 0]], dtype=float),
        np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6]),
        np.array([0, 0.5, 0.5, 1.0]),
        4,
    ),
    **{name: Tableau(name, np.asarray(t["A"], float), np.asarray(t["b"], float), np.asarray(t["c"], float),
                     int(t["order"])) for name, t in _TABLES.items() if not name.startswith("_")},
    **{f"series{d}": _series_rule(d) for d in range(2, 8)},
}
"""Segment integrators by name: explicit Runge-Kutta tableaux and the power series of App. D
(``series2`` .. ``series7``: straight or circular-arc links of uniform section, elastica only)."""


@njit(cache=True, nogil=True)
def _shear(h: float, v: float, psi: float, s: float) -> tuple[float, float, float, float]:
    """Shear angle gamma and d(theta)/d(psi, h, v) with theta = psi + gamma."""
    if s <= 0.0:
        return 0.0, 1.0, 0.0, 0.0
    g = (v * math.cos(psi) - h * math.sin(psi)) / s
    for _ in range(SHEAR_NEWTON_ITERS):
        th = psi + g
        c = math.cos(th)
        sn = math.sin(th)
        r = v * c - h * sn - s * g
        d = -v * sn - h * c - s
        dg = -r / d
        g += dg
        if abs(dg) <= 1e-16 * (1.0 + abs(g)):
            break
    th = psi + g
    c = math.cos(th)
    sn = math.sin(th)
    den = s + v * sn + h * c
    return g, s / den, -sn / den, c / den


@njit(cache=True, nogil=True)
def _flow_segment(k: int, par: np.ndarray, y0: np.ndarray, hv: np.ndarray, aux: np.ndarray, nsteps: np.ndarray,
                  A: np.ndarray, b: np.ndarray, record: bool, sens: bool, y1: np.ndarray, S_out: np.ndarray,
                  path: np.ndarray, work: tuple) -> bool:
    """Integrate segment ``k`` into ``y1[k]`` (and ``S_out[k]`` when ``sens``); returns finiteness.

    The right-hand side depends on the state only through the angle and the
    moment (and, under a follower pressure, the position relative to the segment
    start), so stage values are formed for those only, and the only sensitivities
    that change are those to ``psi0, m0, h, v, q`` (``x0, y0`` enter additively).
    With ``th = psi + gamma`` and ``dth = d th / d(psi, h, v)``::

        forward  f = (eta' + k m,  L (h sin th - v cos th),  L cos th,  L sin th),  k = (L/EI0) I0/I(u)
        inverse  f = (psi' - k m,  L (h sin th - v cos th),  L cos eta, L sin eta), th from the known psi
        J_y f    nonzero only in column 0 (angle) and at (0, 1) = +-k

    A distributed load (see :mod:`solver._lineload`) makes the force vary along the segment:
    ``(h, v)(u) = hv[k, :2] + q dH(u) + q P (y - y0, -(x - x0))`` with ``q = hv[k, 2]``, ``dH`` in
    ``aux[..., 3:5]`` and the pressure ``P = par[k, 7]``; ``S_out[k, :, 6]`` is then ``d y1 / d q``.

    ``work`` holds the scratch arrays of :func:`work_arrays` (one set serves every segment).
    """
    ns = b.shape[0]
    kq, ks, ss, hA, y, S = work  # stages; stage sensitivities (psi0, m0, h, v, q); ...
    ell = par[k, 0]
    flex = par[k, 1]
    shear = par[k, 2]
    inverse = int(par[k, 3]) == MODE_INVERSE
    wide = par.shape[1] > 6  # (callers of the five-column layout run the elastica)
    ca = par[k, 5] if wide else 0.0  # axial compliance 1 / EA (scaled; 0: inextensible)
    cg = par[k, 6] if wide else 0.0  # shear compliance 1 / (kappa G A) of the Reissner model (0: none)
    qf = hv[k, 2] if hv.shape[1] > 2 else 0.0        # line load factor q
    pres = par[k, 7] if par.shape[1] > 7 else 0.0    # follower pressure P
    dead = aux.shape[3] > 4 and qf != 0.0
    qp = qf * pres
    nq = 5 if S_out.shape[2] > 6 else 4  # sensitivity columns tracked: psi0, m0, h, v (, q)
    reissner = (ca > 0.0 or cg > 0.0) and not inverse
    n = nsteps[k]
    step = par[k, 4] / n
    for i in range(ns):
        for j in range(ns):
            hA[i, j] = step * A[i, j]
    h0 = hv[k, 0]
    v0 = hv[k, 1]
    for i in range(4):
        y[i] = y0[k, i]
        for j in range(5):
            S[i, j] = 0.0  # d(y) / d(psi0, m0, h, v, q)
    S[0, 0] = 1.0
    S[1, 1] = 1.0
    if record:
        path[k, 0] = y
    for j in range(n):
        for st in range(ns):
            p = y[0]
            m = y[1]
            for q in range(st):
                p += hA[st, q] * kq[q, 0]
                m += hA[st, q] * kq[q, 1]
            dx = dy = 0.0
            if pres != 0.0:  # the stage position relative to the segment start
                dx = y[2] - y0[k, 2]
                dy = y[3] - y0[k, 3]
                for q in range(st):
                    dx += hA[st, q] * kq[q, 2]
                    dy += hA[st, q] * kq[q, 3]
            a0 = aux[k, j, st, 0]
            kk = flex * aux[k, j, st, 1]
            hh = h0
            vv = v0
            gx = 0.0  # d(h, v) / dq
            gy = 0.0
            if dead:
                gx += aux[k, j, st, 3]
                gy += aux[k, j, st, 4]
            if pres != 0.0:
                gx += pres * dy
                gy -= pres * dx
            hh += qf * gx
            vv += qf * gy
            if reissner:
                # Simo-Reissner: N, V in the section frame, strains N / EA and V / GA stretch and shear
                # the centre line: r' = L ((1 + ca N) t(psi) + cg V n(psi)), m' = h y' - v x'
                c = math.cos(p)
                sn = math.sin(p)
                nn = hh * c + vv * sn
                vq = vv * c - hh * sn
                e = 1.0 + ca * nn
                gq = cg * vq
                xp = ell * (e * c - gq * sn)
                yp = ell * (e * sn + gq * c)
                kq[st, 0] = a0 + kk * m
                kq[st, 1] = hh * yp - vv * xp
                kq[st, 2] = xp
                kq[st, 3] = yp
            else:
                base = aux[k, j, st, 2] if inverse else p
                if shear > 0.0:
                    g, t_psi, t_h, t_v = _shear(hh, vv, base, shear)
                else:
                    g, t_psi, t_h, t_v = 0.0, 1.0, 0.0, 0.0
                th = base + g
                c = math.cos(th)
                sn = math.sin(th)
                kq[st, 1] = ell * (hh * sn - vv * c)
                if inverse:
                    kq[st, 0] = a0 - kk * m
                    kq[st, 2] = ell * math.cos(p)
                    kq[st, 3] = ell * math.sin(p)
                else:
                    kq[st, 0] = a0 + kk * m
                    kq[st, 2] = ell * c
                    kq[st, 3] = ell * sn
            if sens:
                for q4 in range(nq):
                    a_ = S[0, q4]
                    b_ = S[1, q4]
                    for q in range(st):
                        a_ += hA[st, q] * ks[q, 0, q4]
                        b_ += hA[st, q] * ks[q, 1, q4]
                    ss[0, q4] = a_
                    ss[1, q4] = b_
                    if qp != 0.0:  # (the position's sensitivities matter under a follower pressure only)
                        c_ = S[2, q4]
                        d_ = S[3, q4]
                        for q in range(st):
                            c_ += hA[st, q] * ks[q, 2, q4]
                            d_ += hA[st, q] * ks[q, 3, q4]
                        ss[2, q4] = c_
                        ss[3, q4] = d_
                if reissner:
                    j20 = ell * (ca * vq * c - e * sn + cg * nn * sn - gq * c)  # d x' / d psi
                    j30 = ell * (ca * vq * sn + e * c - cg * nn * c - gq * sn)  # d y' / d psi
                    j2h = ell * (ca * c * c + cg * sn * sn)
                    j3h = ell * (ca - cg) * c * sn
                    j2v = j3h
                    j3v = ell * (ca * sn * sn + cg * c * c)
                    j10, k01 = hh * j30 - vv * j20, kk
                    m_h = yp + hh * j3h - vv * j2h
                    m_v = -xp + hh * j3v - vv * j2v
                else:
                    dm = ell * (hh * c + vv * sn)  # d m' / d th
                    if inverse:
                        j10, j20, j30, k01 = 0.0, -ell * math.sin(p), ell * math.cos(p), -kk
                        j2h = j2v = j3h = j3v = 0.0
                    else:
                        j10, j20, j30, k01 = dm * t_psi, -ell * sn * t_psi, ell * c * t_psi, kk
                        j2h, j2v, j3h, j3v = -ell * sn * t_h, -ell * sn * t_v, ell * c * t_h, ell * c * t_v
                    m_h = ell * sn + dm * t_h
                    m_v = -ell * c + dm * t_v
                for q4 in range(nq):
                    ks[st, 0, q4] = k01 * ss[1, q4]
                    ks[st, 1, q4] = j10 * ss[0, q4]
                    ks[st, 2, q4] = j20 * ss[0, q4]
                    ks[st, 3, q4] = j30 * ss[0, q4]
                # the force's own columns: d (m', x', y') / d(h, v), and (line loads) / d q
                ks[st, 1, 2] += m_h
                ks[st, 1, 3] += m_v
                ks[st, 2, 2] += j2h
                ks[st, 2, 3] += j2v
                ks[st, 3, 2] += j3h
                ks[st, 3, 3] += j3v
                if nq > 4:
                    ks[st, 1, 4] += m_h * gx + m_v * gy
                    ks[st, 2, 4] += j2h * gx + j2v * gy
                    ks[st, 3, 4] += j3h * gx + j3v * gy
                if qp != 0.0:  # the pressure's force moves with the stage position
                    for q4 in range(nq):
                        dh = qp * ss[3, q4]
                        dv = -qp * ss[2, q4]
                        ks[st, 1, q4] += m_h * dh + m_v * dv
                        ks[st, 2, q4] += j2h * dh + j2v * dv
                        ks[st, 3, q4] += j3h * dh + j3v * dv
        for i in range(4):
            acc = 0.0
            for st in range(ns):
                acc += b[st] * kq[st, i]
            y[i] += step * acc
            if sens:
                for q4 in range(nq):
                    acc2 = 0.0
                    for st in range(ns):
                        acc2 += b[st] * ks[st, i, q4]
                    S[i, q4] += step * acc2
        if record:
            path[k, j + 1] = y
    finite = True
    for i in range(4):
        y1[k, i] = y[i]
        if not math.isfinite(y[i]):
            finite = False
    if sens:
        for i in range(4):
            S_out[k, i, 0] = S[i, 0]
            S_out[k, i, 1] = S[i, 1]
            S_out[k, i, 2] = 1.0 if i == 2 else 0.0
            S_out[k, i, 3] = 1.0 if i == 3 else 0.0
            S_out[k, i, 4] = S[i, 2]
            S_out[k, i, 5] = S[i, 3]
            if nq > 4:
                S_out[k, i, 6] = S[i, 4]
            for q4 in range(nq):
                if not math.isfinite(S[i, q4]):
                    finite = False
    return finite


@njit(cache=True, nogil=True)
def work_arrays(ns: int) -> tuple:  # pragma: no cover - compiled
    """Scratch arrays of :func:`_flow_segment` for a tableau of ``ns`` stages."""
    return (np.empty((ns, 4)), np.empty((ns, 4, 5)), np.empty((4, 5)), np.empty((ns, ns)), np.empty(4),
            np.empty((4, 5)))


@njit(cache=True, nogil=True)
def flow_segments_opt(par: np.ndarray, y0: np.ndarray, hv: np.ndarray, aux: np.ndarray, nsteps: np.ndarray,
                      A: np.ndarray, b: np.ndarray, record: bool, sens: bool
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`flow_segments` with the sensitivities optional (``S`` is zero when ``sens`` is False)."""
    nseg = y0.shape[0]
    nmax = aux.shape[1]
    y1 = np.empty((nseg, 4))
    S = np.zeros((nseg, 4, 6))
    path = np.zeros((nseg, nmax + 1 if record else 1, 4))
    ok = np.ones(nseg, dtype=np.bool_)
    work = work_arrays(b.shape[0])
    for k in range(nseg):
        ok[k] = _flow_segment(k, par, y0, hv, aux, nsteps, A, b, record, sens, y1, S, path, work)
    return y1, S, path, ok


@njit(cache=True, nogil=True)
def flow_segments(par: np.ndarray, y0: np.ndarray, hv: np.ndarray, aux: np.ndarray,
                  nsteps: np.ndarray, A: np.ndarray, b: np.ndarray, record: bool
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Integrate every segment with its sensitivities.

    Parameters
    ----------
    par : ndarray, shape (K, 7) or (K, 8)
        Per segment ``(L, L/EI0, kappa G A, mode, du, 1/EA, 1/(kappa G A)[, P])`` in scaled units:
        column 2 the thesis' shear model (0: none), columns 5-6 the Simo-Reissner compliances
        (0: inextensible, no shear), column 7 a follower pressure (see :func:`_flow_segment`).
    y0 : ndarray, shape (K, 4)
        Segment start states.
    hv : ndarray, shape (K, 2) or (K, 3)
        Internal force ``(h, v)`` at the segment's start (and its line load factor ``q``).
    aux : ndarray, shape (K, nmax, s, 3) or (K, nmax, s, 5)
        Known functions at every stage node: ``eta'`` (forward) or ``psi'``
        (inverse), ``I(0)/I(u)``, ``psi`` (inverse only) (and a dead line load's ``H(u) - H(u_start)``).
    nsteps : ndarray of int, shape (K,)
        Steps per segment (``<= nmax``).
    A, b : ndarray, shapes (s, s), (s,)
        Butcher tableau.
    record : bool
        Whether to store the state after every step.

    Returns
    -------
    y1 : ndarray, shape (K, 4)
        End states.
    S : ndarray, shape (K, 4, 6)
        ``d y1 / d [y0, h, v]``.
    path : ndarray, shape (K, nmax + 1, 4)
        States at the step nodes (zeros unless ``record``).
    ok : ndarray of bool, shape (K,)
        False where the integration produced non-finite numbers.
    """
    return flow_segments_opt(par, y0, hv, aux, nsteps, A, b, record, True)
