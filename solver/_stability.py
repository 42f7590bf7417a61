"""Stability of a static equilibrium: the reduced Hessian of the potential energy.

At an equilibrium of the GCM, each link's end force ``(h, v)`` is the Lagrange
multiplier of its closure ``r(1) - r(0) = L int t(theta) du`` (``t = (cos, sin)``;
``dM/ds = h sin theta - v cos theta`` is the stationarity condition), and every
other constraint of the tables (positions, compatibility, angles, sliders,
prescribed motions: the *kinematic* rows) is linear in the link end quantities.
Dead loads do no second-order work.  So the second variation of the Lagrangian
is, per link::

    elastica / thesis' shear:  int_0^L EI dpsi'^2 + kGA dgamma^2 + g (dpsi + dgamma)^2 ds,
                               g = h cos theta + v sin theta,  theta = psi + gamma
    Simo-Reissner:             int_0^L EI dpsi'^2 + EA deps^2 + GA dgam^2 + ((1 + eps) N + gam V) dpsi^2
                               - 2 V dpsi deps + 2 N dpsi dgam ds   (N, V: section frame)
    rigid body:             (h c_x + v c_y) dphi^2            (c the chord vector)

With a dead line load (:mod:`solver._lineload`) the force in ``g`` (and ``N, V``) is the local
``n(u) = (h, v) + q H(u)``: the load's second-order work ``int (int_s^L p) . t dpsi^2`` joins the
closure's ``n(L) . t dpsi^2``; a rigid link gains ``q Re(exp(i rot) C(1))``.  Follower forces and
pressure have no potential energy: no test (None).

on the tangent space ``C q = 0`` of the linearized constraints
(closure: ``dr(1) - dr(0) = L int n(theta) (dpsi + dgamma) du``, ``n = (-sin, cos)``, or for
Simo-Reissner ``L int ((1 + eps) n - gam t) dpsi + t deps + n dgam du``;
the kinematic rows in ``dpsi(0), dpsi(1), dr(0), dr(1)``; prescribed values held).
The equilibrium is stable when this quadratic form is positive definite; the
number of its negative eigenvalues is the Morse index.

Discretization: ``dpsi`` by quadratic Lagrange elements along ``u`` (three Gauss
points per element, ``dgamma`` at the Gauss points), ``psi`` at the Gauss points by
cubic Hermite interpolation between step nodes of the solution (``dpsi/du = eta' + L m / EI``), on a
grid of at least :data:`solver._shooting.FIELD_SAMPLES` nodes per link (the link fields' grid, so the
problem is shared).
With ``Z`` an orthonormal basis of ``ker C`` the reduced matrices are
``A = Z^T H Z`` and ``B = Z^T Mass Z`` (``Mass`` the ``int dpsi^2 ds`` metric, plus
``int deps^2 + dgamma^2 ds`` of the strain fields of the shear and Reissner models; the
count of negative eigenvalues does not depend on the metric, Sylvester), and the
reported ``lowest`` eigenvalue solves ``A x = mu B x``: in force units, it is
``min d^2 Pi / int dpsi^2 ds`` (a straight cantilever column under an axial load
``P`` has ``mu_1 = pi^2 EI / (4 L^2) - P``).  Conforming elements give upper bounds of
the eigenvalues (Rayleigh-Ritz, up to the interpolation of ``psi``); the relative error is
about 1e-4 at the minimum of 8 elements per link (the unloaded bistable arch: 85.2825 against a
converged 85.2707, ``tests/test_stability_fe.py`` and its independent FE), less for straight
columns (4e-6).  Counts are exact away from critical points; right after a crossing an
eigenvalue within that error of zero may be counted on either side.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse
from numba import njit

from ._kernel import _shear
from ._lineload import rigid_load_moment
from ._model import N_E, Model
from ._shooting import Problem, sampling_problem

__all__ = ["StabilityInfo", "assess_stability", "KINEMATIC_KINDS", "NEGATIVE_RTOL", "DENSE_STABILITY_VARIABLES"]

KINEMATIC_KINDS = frozenset({"position", "displacement", "compatibility", "angle", "rotation"})
NEGATIVE_RTOL = 1e-7   # eigenvalues below -NEGATIVE_RTOL * stiffness scale count as negative,
CRITICAL_RTOL = 1e-7   # ... within +-CRITICAL_RTOL * scale as a critical (neutral) equilibrium
MIN_ELEMENTS, MAX_ELEMENTS = 8, 48  # quadratic elements per compliant link
TURN_PER_ELEMENT = 0.25  # rad of turning of the solution per element (at most)
WAVES_PER_ELEMENT = 0.2  # L sqrt(|force| / EI) per element (at most)
DENSE_STABILITY_VARIABLES = 300  # the dense null space and eigenproblem up to this size; condensed beyond
DENSE_FALLBACK_VARIABLES = 4000  # ... and beyond, where the condensation does not apply, up to this size
TENSION_SHORTCUT_LINKS = 6  # above this many links, a mechanism without compression skips the eigenproblem
_GAUSS_X = np.array([-math.sqrt(0.6), 0.0, math.sqrt(0.6)])
_GAUSS_W = np.array([5.0, 8.0, 5.0]) / 9.0
_END_SLOT = {0: "s0", 2: "x0", 3: "y0", 4: "s1", 6: "x1", 7: "y1"}  # E columns the kinematic rows may use


@dataclass(frozen=True)
class StabilityInfo:
    """The stability of one equilibrium (scaled units).

    Attributes
    ----------
    negative_modes : int
        Negative eigenvalues of the reduced Hessian (0: stable, unless ``critical``).
    lowest : float
        Lowest eigenvalue ``mu`` of ``A x = mu B x`` (scaled force; ``inf`` when nothing can move).
    critical : bool
        ``|lowest|`` within :data:`CRITICAL_RTOL` of the stiffness scale (a neutral equilibrium).
    scale : float
        The stiffness scale ``max EI / L^2`` of the compliant links (scaled).
    variables : int
        Size of the discretized problem.
    """

    negative_modes: int
    lowest: float
    critical: bool
    scale: float
    variables: int

    @property
    def stable(self) -> bool:
        return self.negative_modes == 0 and not self.critical


@njit(cache=True, nogil=True)
def _shear_angles(h: np.ndarray, v: np.ndarray, psi: np.ndarray, s: float) -> np.ndarray:  # pragma: no cover
    """Shear angle gamma at every ``psi`` under the force ``(h, v)`` there (the kernel's solve of
    ``v cos th - h sin th = s gamma``)."""
    out = np.empty(psi.shape[0])
    for i in range(psi.shape[0]):
        out[i] = _shear(h[i], v[i], psi[i], s)[0]
    return out


def _forces_at(ln, model: Model, prob: Problem, z: np.ndarray, smp, sl: slice, psin: np.ndarray,  # noqa: ANN001
               ug: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The internal force ``n(u)`` of a link with a line load at the Gauss points ``ug``: ``(h, v) + q H(u)``
    exactly, and the follower pressure's part from the positions (cubic Hermite, slopes ``L (cos, sin) psi``)."""
    i = ln.index
    q = float(z[6 * len(model.links) + ln.q_extra])
    n = complex(z[6 * i + 4], z[6 * i + 5]) + q * ln.line.H(ug)
    if ln.line.pressure:
        un = smp.u[sl]
        x = _hermite(un, smp.x[sl], ln.ell * np.cos(psin), ug)
        y = _hermite(un, smp.y[sl], ln.ell * np.sin(psin), ug)
        n = n + q * ln.line.pressure * ((y - z[6 * i + 3]) - 1j * (x - z[6 * i + 2]))
    return n.real, n.imag


def _hermite(u: np.ndarray, f: np.ndarray, df: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Cubic Hermite interpolation of nodal values ``f`` and slopes ``df`` at ``u`` (increasing) to ``x``."""
    i = np.clip(np.searchsorted(u, x, side="right") - 1, 0, u.size - 2)
    du = u[i + 1] - u[i]
    t = (x - u[i]) / du
    t2, t3 = t * t, t * t * t
    return ((2 * t3 - 3 * t2 + 1) * f[i] + (t3 - 2 * t2 + t) * du * df[i] + (-2 * t3 + 3 * t2) * f[i + 1]
            + (t3 - t2) * du * df[i + 1])


@functools.cache
def _quadratic_rule(ne: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Gauss points ``u`` (3 ne,), weights (3 ne,), shape values ``N`` and ``dN/du`` (3 ne, 2 ne + 1)
    (cached: read-only arrays)."""
    xi = _GAUSS_X
    vals = np.stack([xi * (xi - 1) / 2, 1 - xi * xi, xi * (xi + 1) / 2], axis=1)  # (3 gauss, 3 nodes)
    ders = np.stack([xi - 0.5, -2 * xi, xi + 0.5], axis=1) * (2.0 * ne)          # d/du = d/dxi * 2 ne
    ng, nn = 3 * ne, 2 * ne + 1
    N = np.zeros((ng, nn))
    D = np.zeros((ng, nn))
    for e in range(ne):
        N[3 * e: 3 * e + 3, 2 * e: 2 * e + 3] = vals
        D[3 * e: 3 * e + 3, 2 * e: 2 * e + 3] = ders
    u = ((np.arange(ne)[:, None] + (xi[None, :] + 1) / 2) / ne).ravel()
    w = np.tile(_GAUSS_W / (2.0 * ne), ne)
    for a in (u, w, N, D):
        a.flags.writeable = False
    return u, w, N, D


def _kinematic_rows(model: Model) -> list[list[tuple[float, int, str]]]:
    """The linear kinematic rows of the tables as ``[(coef, link, slot)]`` (cached per model)."""
    rows = model.static.get("kinematic")
    if rows is None:
        rows = []
        for row in model.rows:
            if row.kind not in KINEMATIC_KINDS:
                continue
            terms = []
            for coef, q in row.terms:
                slot = _END_SLOT.get(q % N_E)
                if slot is None or row.xterms:
                    raise RuntimeError(f"kinematic row {row.label!r} involves forces; stability cannot use it")
                terms.append((coef, q // N_E, slot))
            rows.append(terms)
        model.static["kinematic"] = rows
    return rows


def _elements(ell: float, ei_min: float, h: float, v: float, psi: np.ndarray) -> int:
    waves = ell * math.sqrt(math.hypot(h, v) / ei_min) if ei_min > 0 else 0.0
    turn = float(np.sum(np.abs(np.diff(psi)))) if psi.size > 1 else 0.0
    want = max(MIN_ELEMENTS, math.ceil(turn / TURN_PER_ELEMENT), math.ceil(waves / WAVES_PER_ELEMENT))
    return int(min(MAX_ELEMENTS, want))


def _in_tension(model: Model, prob: Problem, smp, E: np.ndarray) -> bool:  # noqa: ANN001
    """Whether every term of the Hessian is non-negative: elastica links with ``h cos psi + v sin psi >= 0``
    at every sample (no compression) and rigid links with ``h c_x + v c_y >= 0``.  The reduced Hessian is
    then positive semi-definite, and definite where the shooting system is regular (it converged)."""
    for ln in model.links:
        i = ln.index
        h, v = E[i, 8], E[i, 9]
        if ln.line is not None:
            return False  # (a line load: no shortcut)
        if ln.rigid:
            if h * (E[i, 6] - E[i, 2]) + v * (E[i, 7] - E[i, 3]) < -1e-12 * (abs(h) + abs(v)) * ln.ell:
                return False
            continue
        if prob.disc.shear[i] > 0.0 or any(prob.disc.compliance(i)):
            return False  # (the strain fields couple to dpsi: no simple sign rule)
        psi = smp.sigma[smp.offsets[i]: smp.offsets[i + 1]]
        if float(np.min(h * np.cos(psi) + v * np.sin(psi))) < -1e-12 * (abs(h) + abs(v)):
            return False  # (rounding: a tip-loaded chain's root has h cos psi + v sin psi ~ -1e-17)
    return True


def assess_stability(model: Model, prob: Problem, z: np.ndarray) -> StabilityInfo | None:
    """Stability of the equilibrium ``z`` (n,) of ``prob`` (forward statics; None for inverse analyses).

    Up to :data:`DENSE_STABILITY_VARIABLES` discretized variables the reduced Hessian is formed
    densely (:func:`_dense`, with the lowest eigenvalue); larger problems count the negative modes
    by condensation (:func:`_condensed`, about 5 rows per link, no lowest eigenvalue), or, above
    :data:`TENSION_SHORTCUT_LINKS` links with no compression anywhere, are stable at once
    (:func:`_in_tension`).

    Returns
    -------
    StabilityInfo or None
    """
    if model.inverse or not model.conservative:
        return None  # (follower loads have no potential energy: their stability is a dynamic question)
    smp = sampling_problem(prob).samples(z)  # the link fields' grid (its problem is shared with them)
    E = prob.end_quantities(z, prob.end_states(z))
    if len(model.links) > TENSION_SHORTCUT_LINKS and _in_tension(model, prob, smp, E):
        # a positive semi-definite Hessian on a regular (converged) system: stable, no eigenproblem
        return StabilityInfo(0, math.nan, False, max(ln.ei / ln.ell**2 for ln in model.links if not ln.rigid)
                             if any(not ln.rigid for ln in model.links) else 1.0, 0)
    blocks = []  # per link: (H, Mass, closure rows (2, size), end variable offsets)
    scale = 0.0
    for ln in model.links:
        i = ln.index
        h: float | np.ndarray = float(E[i, 8])
        v: float | np.ndarray = float(E[i, 9])
        if ln.rigid:
            cx, cy = float(E[i, 6] - E[i, 2]), float(E[i, 7] - E[i, 3])
            H = np.zeros((5, 5))
            H[0, 0] = h * cx + v * cy
            if ln.line is not None:  # a dead line load's second-order work: q Re(exp(i rot) C(1))
                rot = float(E[i, 0]) - float(ln.kappa_angle(np.array([0.0]))[0])
                H[0, 0] += float(z[6 * len(model.links) + ln.q_extra]) * float(
                    (np.exp(1j * rot) * rigid_load_moment(ln, np.array([1.0]))[0]).real)
            Mass = np.zeros((5, 5))
            Mass[0, 0] = ln.ell
            Cl = np.zeros((2, 5))
            Cl[0, [0, 1, 3]] = (cy, -1.0, 1.0)
            Cl[1, [0, 2, 4]] = (-cx, -1.0, 1.0)
            blocks.append((H, Mass, Cl, {"s0": 0, "s1": 0, "x0": 1, "y0": 2, "x1": 3, "y1": 4}))
            continue
        sl = slice(smp.offsets[i], smp.offsets[i + 1])
        un, psin, mn = smp.u[sl], smp.sigma[sl], smp.m[sl]
        irat_n = ln.irat(un)
        dpsin = ln.geom.deta(un) + (ln.ell / ln.ei) * irat_n * mn
        ei_min = ln.ei / float(np.max(irat_n))
        scale = max(scale, ln.ei / ln.ell**2)
        hn, vn = smp.h[sl], smp.v[sl]
        big = int(np.argmax(np.hypot(hn, vn)))
        ne = _elements(ln.ell, ei_min, float(hn[big]), float(vn[big]), psin)
        ug, wg, N, D = _quadratic_rule(ne)
        psi = _hermite(un, psin, dpsin, ug)
        if ln.line is not None:  # the internal force varies along the link: n(u) at the Gauss points
            h, v = _forces_at(ln, model, prob, z, smp, sl, psin, ug)
        s = float(prob.disc.shear[i])
        ca, cg = prob.disc.compliance(i)
        c, sn = np.cos(psi), np.sin(psi)
        # per Gauss point: the geometric term of dpsi^2, the closure's dpsi coefficients (x, y rows), and
        # the extra strain fields (their stiffness, coupling to dpsi, closure coefficients)
        extra: list[tuple] = []
        if ca > 0.0 or cg > 0.0:  # Simo-Reissner: r' = L ((1 + eps) t + gamma n), eps = N / EA, gamma = V / GA
            nf = h * c + v * sn
            vf = v * c - h * sn
            e1 = 1.0 + ca * nf
            gr = cg * vf
            g = e1 * nf + gr * vf
            cx, cy = e1 * sn + gr * c, -(e1 * c - gr * sn)
            if ca > 0.0:
                extra.append((np.full_like(psi, 1.0 / ca), -vf, -c, -sn))
            if cg > 0.0:
                extra.append((np.full_like(psi, 1.0 / cg), nf, sn, -c))
        else:  # elastica, or the thesis' shear model: theta = psi + gamma(psi, h, v) on an inextensible line
            th = psi + _shear_angles(np.broadcast_to(h, psi.shape).copy(), np.broadcast_to(v, psi.shape).copy(),
                                     psi, s) if s > 0.0 else psi
            g = h * np.cos(th) + v * np.sin(th)
            cx, cy = np.sin(th), -np.cos(th)
            if s > 0.0:
                extra.append((s + g, g, cx, cy))
        ei = ln.ei / ln.irat(ug)
        wl = wg * ln.ell
        nn, ng = N.shape[1], N.shape[0]
        nshear = ng * len(extra)
        size = nn + nshear + 4
        H = np.zeros((size, size))
        Mass = np.zeros((size, size))
        H[:nn, :nn] = D.T @ ((wg * ei / ln.ell)[:, None] * D) + N.T @ ((wl * g)[:, None] * N)
        Mass[:nn, :nn] = N.T @ (wl[:, None] * N)
        Cl = np.zeros((2, size))
        Cl[0, :nn] = (wl * cx) @ N
        Cl[1, :nn] = (wl * cy) @ N
        for f, (stiff, couple, fx, fy) in enumerate(extra):
            gs = slice(nn + f * ng, nn + (f + 1) * ng)
            H[gs, gs] = np.diag(wl * stiff)
            H[:nn, gs] = N.T * (wl * couple)[None, :]
            H[gs, :nn] = H[:nn, gs].T
            Mass[gs, gs] = np.diag(wl)
            Cl[0, gs] = wl * fx
            Cl[1, gs] = wl * fy
        p = nn + nshear
        Cl[0, [p, p + 2]] = (-1.0, 1.0)
        Cl[1, [p + 1, p + 3]] = (-1.0, 1.0)
        blocks.append((H, Mass, Cl, {"s0": 0, "s1": nn - 1, "x0": p, "y0": p + 1, "x1": p + 2, "y1": p + 3}))
    if scale == 0.0:
        scale = 1.0
    nq = sum(b[0].shape[0] for b in blocks)
    kin = _kinematic_rows(model)
    if nq <= DENSE_STABILITY_VARIABLES:
        return _dense(blocks, kin, scale)
    condensed = _condensed(blocks, kin, scale)
    if condensed is None:  # the condensation's assumptions fail: the dense test, where affordable
        return _dense(blocks, kin, scale) if nq <= DENSE_FALLBACK_VARIABLES else StabilityInfo(
            0, math.nan, True, scale, nq)
    return condensed


def _dense(blocks: list, kin: list, scale: float) -> StabilityInfo:
    """The whole reduced Hessian, densely: null space by pivoted QR, generalized eigenvalues."""
    offs = np.concatenate([[0], np.cumsum([b[0].shape[0] for b in blocks])]).astype(int)
    nq = int(offs[-1])
    H = np.zeros((nq, nq))
    Mass = np.zeros((nq, nq))
    C = np.zeros((2 * len(blocks) + len(kin), nq))
    for k, (Hk, Mk, Ck, _) in enumerate(blocks):
        sl = slice(offs[k], offs[k + 1])
        H[sl, sl] = Hk
        Mass[sl, sl] = Mk
        C[2 * k: 2 * k + 2, sl] = Ck
    r0 = 2 * len(blocks)
    for r, terms in enumerate(kin):
        for coef, link, slot in terms:
            C[r0 + r, offs[link] + blocks[link][3][slot]] += coef
    # orthonormal basis of ker C: the trailing columns of Q in C^T P = Q R (rank from R's diagonal)
    Q, R, _ = scipy.linalg.qr(C.T, mode="full", pivoting=True, check_finite=False)
    d = np.abs(np.diag(R))
    rank = int(np.count_nonzero(d > 1e-11 * (d[0] if d.size else 0.0)))
    Z = Q[:, rank:]
    if Z.shape[1] == 0:
        return StabilityInfo(0, math.inf, False, scale, nq)
    A = Z.T @ H @ Z
    B = Z.T @ Mass @ Z
    A = 0.5 * (A + A.T)
    B = 0.5 * (B + B.T) + 1e-12 * np.trace(B) / B.shape[0] * np.eye(B.shape[0])
    try:
        mu = scipy.linalg.eigh(A, B, eigvals_only=True, check_finite=False)
    except (np.linalg.LinAlgError, ValueError):
        mu = np.linalg.eigvalsh(A)
    lowest = float(mu[0])
    neg = int(np.count_nonzero(mu < -NEGATIVE_RTOL * scale))
    critical = neg == 0 and abs(lowest) <= CRITICAL_RTOL * scale
    return StabilityInfo(neg, lowest, critical, scale, nq)


def _kinematic_basis(kin: list, index: dict[tuple[int, str], int], nb: int) -> tuple[scipy.sparse.csr_matrix, int]:
    """A basis ``T`` (nb, nfree), sparse, of the link end variables that satisfy the kinematic rows, by
    elimination: every row solves for one of its variables (the largest coefficient) in terms of the
    others; rows of one or two terms (positions, compatibility, angles, sliders) keep ``T`` sparse."""
    expr: dict[int, dict[int, float]] = {}  # eliminated variable -> {free variable: coefficient}
    users: dict[int, set[int]] = {}          # free variable -> eliminated variables whose expression uses it
    for terms in kin:
        row: dict[int, float] = {}
        for coef, link, slot in terms:
            var = index[(link, slot)]
            for v, c in (expr[var].items() if var in expr else ((var, 1.0),)):
                row[v] = row.get(v, 0.0) + coef * c
        big = max((abs(c) for c in row.values()), default=0.0)
        row = {v: c for v, c in row.items() if abs(c) > 1e-14 * big}
        if not row:
            continue  # a dependent row (the tables' structural check makes this rare)
        p = max(row, key=lambda v: abs(row[v]))
        cp = row.pop(p)
        sub = {v: -c / cp for v, c in row.items()}
        for e in users.pop(p, set()):
            ce = expr[e].pop(p)
            for v, c in sub.items():
                expr[e][v] = expr[e].get(v, 0.0) + ce * c
                users.setdefault(v, set()).add(e)
        expr[p] = sub
        for v in sub:
            users.setdefault(v, set()).add(p)
    free = [v for v in range(nb) if v not in expr]
    col = {v: k for k, v in enumerate(free)}
    ri, ci, val = [], [], []
    for v in free:
        ri.append(v)
        ci.append(col[v])
        val.append(1.0)
    for e, sub in expr.items():
        for v, c in sub.items():
            ri.append(e)
            ci.append(col[v])
            val.append(c)
    T = scipy.sparse.csr_matrix((val, (ri, ci)), shape=(nb, len(free)))  # (duplicates add up)
    T.sum_duplicates()
    return T, len(free)


def _inertia(S: np.ndarray, tol: float) -> tuple[int, int]:
    """Negative and (near) zero eigenvalue counts of a symmetric ``S`` by its Bunch-Kaufman factorization
    (LAPACK ``dsytrf``; Sylvester: the inertia of the block-diagonal ``D``, read from the pivots)."""
    n = S.shape[0]
    if n == 0:
        return 0, 0
    lwork, _ = scipy.linalg.lapack.dsytrf_lwork(n, lower=1)  # (the blocked algorithm needs its workspace)
    lu, ipiv, info = scipy.linalg.lapack.dsytrf(S, lower=1, lwork=int(lwork))
    if info < 0:
        raise ValueError(f"dsytrf: illegal argument {-info}")
    d = np.diag(lu).copy()
    starts = []  # 2x2 blocks: a negative pivot index opens one (lower storage), read in order
    k = 0
    piv = ipiv.tolist()
    while k < n:
        if piv[k] < 0 and k + 1 < n:
            starts.append(k)
            k += 2
        else:
            k += 1
    two = np.array(starts, dtype=int)
    a, b, c = d[two], lu[two + 1, two], d[two + 1]
    mid, rad = 0.5 * (a + c), np.sqrt(0.25 * (a - c) ** 2 + b * b)
    d[two], d[two + 1] = mid - rad, mid + rad  # the blocks' eigenvalues
    return int(np.count_nonzero(d < -tol)), int(np.count_nonzero(np.abs(d) <= tol))


def _condensed(blocks: list, kin: list, scale: float) -> StabilityInfo | None:
    """The inertia of large problems without the dense null space, in O(links).

    Per link, a closure row without interior terms (the length of a straight inextensible link, a rigid
    link's chord) joins the kinematic rows; the interior variables (the inner nodes' ``dpsi`` and the
    strain fields) are condensed onto the end variables and the multipliers of the other closure rows,
    and the kinematic rows are eliminated by substitution (:func:`_kinematic_basis`).  With ``K`` the KKT
    matrix of the remaining closure rows, Haynsworth's additivity ``In(K) = sum_l In(H_II,l) + In(K / H_II)``
    and Gould's ``In(K) = In(Z^T H Z) + (m, m, 0)`` (``m`` those closure rows) give the negative modes; the
    Schur complement ``G = K / H_II`` has about 5 rows per link (assembled sparse; its inertia from a dense
    Bunch-Kaufman factorization, the one part that is not linear in the links).  The lowest eigenvalue (a
    metric on the interior variables) is not computed here (``nan``)."""
    index: dict[tuple[int, str], int] = {}
    bvars: list[list[int]] = []  # per link: local indices of its end variables
    kin2 = list(kin)
    nb = 0
    for k, b in enumerate(blocks):
        local = sorted(set(b[3].values()))
        bvars.append(local)
        for slot, li in b[3].items():
            index[(k, slot)] = nb + local.index(li)
        nb += len(local)
    plan = []  # per link: (end variables, interior, closure rows kept as multipliers)
    for k, (Hk, _, Ck, slots) in enumerate(blocks):
        Bi = np.array(bvars[k], dtype=int)
        keep = np.ones(Hk.shape[0], dtype=bool)
        keep[Bi] = False
        interior = np.flatnonzero(keep)
        slot_of = {li: slot for slot, li in slots.items()}
        kept = []
        for r in range(Ck.shape[0]):
            if interior.size and np.any(Ck[r, interior] != 0.0):
                kept.append(r)
            else:  # (exactly no interior terms)
                kin2.append([(float(Ck[r, li]), k, slot_of[li]) for li in bvars[k] if Ck[r, li] != 0.0])
        plan.append((Bi, interior, np.array(kept, dtype=int)))
    T, nfree = _kinematic_basis(kin2, index, nb)
    nmu = sum(p[2].size for p in plan)
    gi: list[np.ndarray] = []
    gj: list[np.ndarray] = []
    gv: list[np.ndarray] = []
    neg_interior = 0
    off = 0
    mu0 = nfree
    for k, (Hk, _, Ck, _) in enumerate(blocks):
        Bi, interior, rows = plan[k]
        nbk, mc = Bi.size, rows.size
        S = np.zeros((nbk + mc, nbk + mc))
        S[:nbk, :nbk] = Hk[np.ix_(Bi, Bi)]
        S[:nbk, nbk:] = Ck[np.ix_(rows, Bi)].T
        S[nbk:, :nbk] = Ck[np.ix_(rows, Bi)]
        if interior.size:
            HII = Hk[np.ix_(interior, interior)]
            ev, vec = np.linalg.eigh(HII)
            if np.min(np.abs(ev)) <= 1e-10 * max(float(np.max(np.abs(ev))), scale):
                return None  # a link's interior (ends held) is singular: no Schur complement
            neg_interior += int(np.count_nonzero(ev < 0.0))
            R = np.concatenate([Hk[np.ix_(interior, Bi)], Ck[np.ix_(rows, interior)].T], axis=1)
            S -= R.T @ (vec @ ((vec.T @ R) / ev[:, None]))
        lo, hi = T.indptr[off], T.indptr[off + nbk]
        cols = np.unique(T.indices[lo:hi])  # the few free variables this link's ends use
        E = np.zeros((nbk + mc, cols.size + mc))  # [end variables; multipliers] = E [free variables; multipliers]
        for i in range(nbk):
            a, b = T.indptr[off + i], T.indptr[off + i + 1]
            E[i, np.searchsorted(cols, T.indices[a:b])] = T.data[a:b]
        off += nbk
        E[nbk:, cols.size:] = np.eye(mc)
        idx = np.concatenate([cols, np.arange(mu0, mu0 + mc)])
        mu0 += mc
        gi.append(np.repeat(idx, idx.size))
        gj.append(np.tile(idx, idx.size))
        gv.append((E.T @ S @ E).ravel())
    n = nfree + nmu
    G = scipy.sparse.csr_matrix((np.concatenate(gv), (np.concatenate(gi), np.concatenate(gj))), shape=(n, n))
    # (G is KKT-like: the positions have no stiffness of their own, so an LDL^T needs Bunch-Kaufman's 2x2
    # pivots and interchanges, which LAPACK offers for dense matrices only: O(n^3) in the links here)
    neg_g, zero = _inertia(0.5 * (G + G.T).toarray(), 1e-12 * scale)
    neg = neg_interior + neg_g - nmu
    if neg < 0 or zero > 0:
        return None  # closure rows not independent on the admissible space (Gould's count does not hold)
    return StabilityInfo(neg, math.nan, False, scale, int(sum(b[0].shape[0] for b in blocks)))
