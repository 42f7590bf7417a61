"""One Newmark step as a multiple-shooting problem over the static GCM tables (thesis Ch. 3.3).

The static model's tables hold at every instant: the joint rows ``B_E E + B_X X - c - B_L w(t) = 0``
(with the end force ``n(1)`` at a link's end attachments, and a joint's point mass as the load ``-M a``
on its force slots).  Along a link the force now varies (inertia), so every shooting segment carries all
six states ``(psi, m, x, y, h, v)`` as unknowns::

    z = [ per link: its first segment's start (psi m x y h v) | extras X | later segments' starts (6 each) ]
    G = [ GCM rows (n_r)                                       | matching  s_k - Phi(s_{k-1})  (6 each) ]

Jacobian, one link with three segments (``S_j = dPhi_j / ds_j`` from the variational equations, ``B0``,
``B1``, ``Bn`` the table coefficients of the link's start, end and force quantities, ``C`` the end force's
coefficients in the force rows)::

               s_0          s_1     s_2                      X
    GCM   [ B0 + Bn - C      0      B1 S_2[:4] + C S_2[4:]   BX ]
    match [  -S_0            I        0                       0 ]
    match [    0           -S_1       I                       0 ]

(plus the point masses' ``M alpha`` on the rows of their joint's position, and a follower force's turned
components ``-(cx, cy) . R(psi - phi0) (fx, fy)`` on its force rows: columns ``fx``, ``fy`` and the section
angle ``psi``, at a link's end through ``S``).  Small systems factor ``J``
densely, larger ones as a sparse LU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg
from numba import njit

from .._model import N_E, Model
from .._shooting import Problem
from ._kernel import BODY_COLS, HIST_COLS, N_STATE, flow_dynamic

_GETRF, _GETRS = scipy.linalg.get_lapack_funcs(("getrf", "getrs"), dtype=np.float64)

__all__ = ["DynamicProblem", "JointMass", "DENSE_MAX", "NO_STAGES", "NO_TRACK", "UNDAMPED", "lumping_weights"]

DENSE_MAX = 400  # unknowns at most for the dense factorization
NO_STAGES = np.zeros((0, 1, 1, 3))  # no Kelvin-Voigt offsets / no stage record (flow_dynamic's damp, stages)
NO_TRACK = np.zeros((0, 1, 1, 4))  # no centre-line record at the stages (flow_dynamic's track)
UNDAMPED = (1.0, NO_STAGES)  # the Kelvin-Voigt terms (qf, damp) of a flow without stiffness damping


GREGORY_END = np.array([-1.0 / 8.0, 1.0 / 6.0, -1.0 / 24.0])  # Gregory's end corrections to the trapezoidal weights


def lumping_weights(n: int, lumping: str = "gregory") -> np.ndarray:
    """Weights (n + 1,) of the nodes of ``n`` equal steps (times the step): the link's mass at its nodes.

    ``"trapezoidal"``: 1/2 at the ends, 1 inside; its kinetic energy misses Euler-Maclaurin's end term
    ``-(h^2/12) [f']``, so the lumped frequencies are ``O(h^2)`` low (the first cantilever mode by ``0.45/N^2``).
    ``"gregory"``: the trapezoidal weights with Gregory's end corrections ``(-1/8, 1/6, -1/24)`` at both ends
    (3/8, 7/6, 23/24, 1, ..., 1, 23/24, 7/6, 3/8; Simpson's 1/3, 4/3, 1/3 for two steps and its 3/8 rule for
    three), exact for cubics: the kinetic energy's quadrature error is ``O(h^4)``, as is that of the static
    beam between the nodes (the interpolant's energy), so the frequencies converge with ``h^4``.  The weights
    stay positive: the nodes are still point masses.  One step takes the trapezoidal rule."""
    w = np.ones(n + 1)
    w[[0, n]] = 0.5
    if lumping == "gregory" and n >= 2:
        w[:3] += GREGORY_END
        w[n - 2:][::-1] += GREGORY_END
    return w


@dataclass(frozen=True)
class JointMass:
    """A point mass at a joint: its value (scaled), the load slots of ``Fx``, ``Fy`` there, and the link end
    whose position is the joint's (``end`` 0 or 1)."""

    mass: float
    slot_x: int
    slot_y: int
    link: int
    end: int


@njit(cache=True, nogil=True)
def _residual(z, y1, w, be_ptr, be_idx, be_val, c, bl_ptr, bl_idx, bl_val, bx_ptr, bx_idx, bx_val, nl, last,
              ef_row, ef_link, ef_c, interior, seg_col, nr, n, fol, fol_c):  # pragma: no cover - compiled
    """The residual ``G`` (n,) of :meth:`DynamicProblem.residual_jacobian` (the GCM rows from the CSR tables,
    the end forces, the follower forces, the matching rows).

    ``fol`` (F, 5) ``(row, fx column, fy column, link, end)`` and ``fol_c`` (F, 3) ``(cx, cy, phi0)``: a follower
    force adds ``-(cx, cy) . R(psi - phi0) (fx, fy)`` to its row, ``psi`` the section angle at the link end
    (the static tables' terms, :attr:`solver._model.Model.follower_terms`)."""
    G = np.empty(n)
    for r in range(nr):
        acc = -c[r]
        for p in range(be_ptr[r], be_ptr[r + 1]):
            col = be_idx[p]
            i = col // N_E
            q = col - N_E * i
            if q < 4:
                e = z[6 * i + q]
            elif q < 8:
                e = y1[last[i], q - 4]
            else:
                e = z[6 * i + q - 4]
            acc += be_val[p] * e
        for p in range(bl_ptr[r], bl_ptr[r + 1]):
            acc -= bl_val[p] * w[bl_idx[p]]
        for p in range(bx_ptr[r], bx_ptr[r + 1]):
            acc += bx_val[p] * z[6 * nl + bx_idx[p]]
        G[r] = acc
    for t in range(ef_row.shape[0]):
        i = ef_link[t]
        G[ef_row[t]] += ef_c[t, 0] * (y1[last[i], 4] - z[6 * i + 4]) + ef_c[t, 1] * (y1[last[i], 5] - z[6 * i + 5])
    for t in range(fol.shape[0]):
        i = fol[t, 3]
        phi = (y1[last[i], 0] if fol[t, 4] == 1 else z[6 * i]) - fol_c[t, 2]
        cs, sn = math.cos(phi), math.sin(phi)
        fx, fy = z[fol[t, 1]], z[fol[t, 2]]
        G[fol[t, 0]] -= fol_c[t, 0] * (fx * cs - fy * sn) + fol_c[t, 1] * (fx * sn + fy * cs)
    for j in range(interior.shape[0]):
        k = interior[j]
        for d in range(6):
            G[nr + 6 * j + d] = z[seg_col[k] + d] - y1[k - 1, d]
    return G


@njit(cache=True, nogil=True)
def _lu_solve(lu, piv, b):  # pragma: no cover - compiled
    """``A^-1 b`` from LAPACK getrf's ``lu`` (n, n) and 0-based ``piv`` (n,)."""
    n = b.shape[0]
    x = b.copy()
    for i in range(n):
        p = piv[i]
        if p != i:
            x[i], x[p] = x[p], x[i]
    for j in range(n):  # (column order: lu is Fortran-ordered)
        xj = x[j]
        if xj != 0.0:
            for i in range(j + 1, n):
                x[i] -= lu[i, j] * xj
    for j in range(n - 1, -1, -1):
        x[j] /= lu[j, j]
        xj = x[j]
        if xj != 0.0:
            for i in range(j):
                x[i] -= lu[i, j] * xj
    return x


@njit(cache=True, nogil=True)
def _mass_loads(z, y1, w, alpha, mass_beta, mass_load, m_mass, m_sx, m_sy, m_link, m_end, last):  # pragma: no cover
    """The load values ``w`` with the point masses' inertia and weight (as :meth:`DynamicProblem.residual_jacobian`)."""
    out = w.copy()
    for k in range(m_mass.shape[0]):
        i = m_link[k]
        if m_end[k] == 0:
            rx, ry = z[6 * i + 2], z[6 * i + 3]
        else:
            rx, ry = y1[last[i], 2], y1[last[i], 3]
        ax = alpha * (rx - mass_beta[k, 2]) + mass_beta[k, 0]
        ay = alpha * (ry - mass_beta[k, 3]) + mass_beta[k, 1]
        out[m_sx[k]] += -m_mass[k] * ax + mass_load[k, 0]
        out[m_sy[k]] += -m_mass[k] * ay + mass_load[k, 1]
    return out


@njit(cache=True, nogil=True)
def _evaluate(z, starts, flow, beta, alpha, w, mass, res_args, qf, damp):  # pragma: no cover - compiled
    """The recorded flow at ``z`` (``starts`` (K, 6) its scratch) and the residual there: ``(y1, nodes, integrals,
    G, finite)`` (``G`` empty where the flow is not finite)."""
    par, seg_col, aux, pload, wnode, inert, nsteps, A, b, body = flow
    mass_beta, mass_load, m_mass, m_sx, m_sy, m_link, m_end, last = mass
    for k in range(seg_col.shape[0]):
        for d in range(6):
            starts[k, d] = z[seg_col[k] + d]
    y1, _, nodes, integrals, ok = flow_dynamic(par, starts, aux, pload, beta, wnode, inert, nsteps, A, b, alpha,
                                               False, True, qf, damp, np.zeros((0, 1, 1, 3)), np.zeros((0, 1, 1, 4)),
                                               body)
    if not np.all(ok):
        return y1, nodes, integrals, np.zeros(0), False
    wz = _mass_loads(z, y1, w, alpha, mass_beta, mass_load, m_mass, m_sx, m_sy, m_link, m_end, last)
    return y1, nodes, integrals, _residual(z, y1, wz, *res_args), True


@njit(cache=True, nogil=True)
def chord_iterations(z, lu, piv, max_iter, contraction, tol, flow, beta, alpha, w, mass, res_args, qf,
                     damp):  # pragma: no cover - compiled
    """Chord iterations ``z <- z - J_old^-1 G(z)`` from the start ``z`` with a kept factorization (``lu``,
    ``piv``), each accepted only when it shrinks ``max|G|`` by ``contraction``; stops at ``max|G| <= tol (1 +
    max|y1|)`` (the start itself, or an iterate within that even where it did not contract).

    ``flow`` is :meth:`DynamicProblem.flow`'s fixed arguments ``(par, seg_col, aux, pload, wnode, inert, nsteps,
    A, b, body)``, ``mass`` the point masses' ``(mass_beta, mass_load, m_mass, m_sx, m_sy, m_link, m_end, last)``,
    ``qf, damp`` the Kelvin-Voigt terms of :func:`solver.dynamics._kernel.flow_dynamic`.

    Returns ``(z, G, res, tol_z, y1, nodes, integrals, iterations, converged)`` of the last accepted point
    (the start's when none was; an empty ``G``: the start's flow was not finite)."""
    starts = np.empty((flow[1].shape[0], 6))
    y1, nodes, integrals, G, ok = _evaluate(z, starts, flow, beta, alpha, w, mass, res_args, qf, damp)
    if not ok:
        return z, G, np.inf, 0.0, y1, nodes, integrals, 0, False
    res = np.max(np.abs(G))
    tol_z = tol * (1.0 + np.max(np.abs(y1)))
    if res <= tol_z:
        return z, G, res, tol_z, y1, nodes, integrals, 0, True
    its = 0
    for _ in range(max_iter):
        dz = _lu_solve(lu, piv, G)
        if not np.all(np.isfinite(dz)):
            break
        trial = z - dz
        y1_t, nodes_t, int_t, G_t, ok = _evaluate(trial, starts, flow, beta, alpha, w, mass, res_args, qf, damp)
        its += 1
        if not ok:
            break
        r_t = np.max(np.abs(G_t))
        tol_t = tol * (1.0 + np.max(np.abs(y1_t)))
        if r_t <= tol_t:  # (converged, whether or not the last iteration contracted: near rounding it need not)
            return trial, G_t, r_t, tol_t, y1_t, nodes_t, int_t, its, True
        if not r_t <= contraction * res:
            break
        z, G, res, y1, nodes, integrals, tol_z = trial, G_t, r_t, y1_t, nodes_t, int_t, tol_t
    return z, G, res, tol_z, y1, nodes, integrals, its, False


class DynamicProblem:
    """The shooting system of one time step (see the module docstring).

    Parameters
    ----------
    model : Model
        The static model of the mechanism, every link a beam (the rigid ones too).
    static : Problem
        Its static shooting problem on the discretization used in time (segments, steps, tableau, link
        models): the layout and the stage-node data (``par``, ``aux``) come from it.
    inert : ndarray, shape (K, 2)
        ``rho A`` and ``rho I`` (scaled) of every segment.
    masses : list of JointMass
    pload : ndarray, shape (K, nmax, s, 2)
        Dead load per length at the stages.
    lumping : str
        The node weights (:func:`lumping_weights`).
    rigid : frozenset of int
        Links that are rigid bodies: their segments' flow has no bending (``L/EI = 0``) and no strain (the
        discretization gives them none), so that their nodes keep the undeformed shape, rotated and moved:
        the rigid body's motion.  Their mass at the nodes (Gregory's or Simpson's weights, exact for
        quadratics) has the body's mass, centre of mass and moment of inertia (straight links: exactly), and
        moves with the body (:func:`solver.dynamics._kernel._jump_rigid`).
    """

    def __init__(self, model: Model, static: Problem, inert: np.ndarray, masses: list[JointMass],
                 pload: np.ndarray, lumping: str = "gregory", rigid: frozenset[int] = frozenset()):
        self.model = model
        self.static = static
        nl, nx = static.nl, static.nx
        K = len(static.seg_link)
        self.K, self.nl, self.nx = K, nl, nx
        self.first, self.last = static.first_seg.copy(), static.last_seg.copy()
        cols = np.zeros(K, dtype=np.int64)
        nxt = 6 * nl + nx
        for k in range(K):
            i = int(static.seg_link[k])
            if k == self.first[i]:
                cols[k] = 6 * i
            else:
                cols[k] = nxt
                nxt += N_STATE
        self.seg_col = cols
        self.n = nxt
        self.nr = len(model.rows)
        self.interior = np.array([k for k in range(K) if k != self.first[int(static.seg_link[k])]], dtype=np.int64)
        self.match_row = self.nr + N_STATE * np.arange(len(self.interior))
        self.par, self.aux, self.nsteps = static.par, static.aux, static.nsteps
        self.rigid = rigid
        if rigid:
            segs = [k for k in range(K) if int(static.seg_link[k]) in rigid]
            if any(any(static.disc.compliance(i)) for i in rigid):
                raise ValueError("a rigid link's discretization must have no strain")
            self.par = static.par.copy()
            self.par[segs, 1] = 0.0  # (L/EI: no bending)
        self.tableau = static.disc.tableau
        self.inert = np.ascontiguousarray(inert, dtype=float)
        self.masses = masses
        self.pload = np.ascontiguousarray(pload, dtype=float)
        # the nodes' shares of u: a quadrature rule's weights over each segment's nodes
        self.wnode = np.zeros((K, self.aux.shape[1] + 1))
        for k in range(K):
            n = int(self.nsteps[k])
            self.wnode[k, : n + 1] = static.seg_du[k] / n * lumping_weights(n, lumping)
        self.body = np.zeros((K, BODY_COLS))
        """Per segment the rigid body data of :func:`solver.dynamics._kernel.flow_dynamic`: the flag, the
        undeformed start angle and the reference point's offset from the start (fixed), and the step's Newmark
        data of the body (set every step, in place, by the time loop)."""
        for k in range(K):
            ln = model.links[int(static.seg_link[k])]
            if ln.index not in rigid:
                continue
            # the body's reference point, whose position takes Newmark's rule like a node: the link's start, or
            # its end where only the end is on the ground.  The supports or the neighbouring links' nodes hold
            # it: Newmark on any other point of the body (its centre of mass, say) would conflict with the
            # body's kinematics, which trapezoidal steps do not forgive (a pendulum so treated goes unstable)
            start_ground = model.spec.joints[ln.start].ground is not None
            end_ground = model.spec.joints[ln.end].ground is not None
            ends = ln.geom.positions(np.array([0.0, 1.0]))
            chord = complex(ends[1] - ends[0])
            offset = chord / model.L_ref if end_ground and not start_ground else 0j
            self.body[k, :4] = (1.0, float(ln.kappa_angle(np.array([0.0]))[0]), offset.real, offset.imag)
        self._mass_args: tuple | None = None
        self._flow_args: tuple = ()
        self._tables()

    # ------------------------------------------------------------------ setup
    def _tables(self) -> None:
        """Index arrays of the residual and the Jacobian's triplets (constant part and flow blocks)."""
        m, nl = self.model, self.nl
        be = scipy.sparse.csr_matrix(m.BE).tocoo()
        link, qty = be.col // N_E, be.col % N_E
        start = (qty < 4) | (qty >= 8)
        # the start state and (h, v) = n(0) of link i are z[6 i + 0..5]
        zc = 6 * link[start] + np.where(qty[start] < 4, qty[start], qty[start] - 4)
        rows, cols, vals = [be.row[start]], [zc], [be.data[start]]
        bx = scipy.sparse.csr_matrix(m.BX).tocoo() if m.BX.shape[1] else None
        if bx is not None:
            rows.append(bx.row)
            cols.append(6 * nl + bx.col)
            vals.append(bx.data)
        nl6 = 6 * nl
        self.fol = np.array([(r, nl6 + fx, nl6 + fy, i, e) for r, _, _, fx, fy, i, e, _ in m.follower_terms],
                            dtype=np.int64).reshape(-1, 5)
        self.fol_c = np.array([(cx, cy, phi0) for _, cx, cy, _, _, _, _, phi0 in m.follower_terms],
                              dtype=float).reshape(-1, 3)
        ef = np.array(m.end_force_terms, dtype=float).reshape(-1, 4)
        self.ef_row, self.ef_link = ef[:, 0].astype(np.int64), ef[:, 1].astype(np.int64)
        self.ef_c = ef[:, 2:4]
        # the end force n(1) - n(0): -C on the start's (h, v)
        rows += [self.ef_row, self.ef_row]
        cols += [6 * self.ef_link + 4, 6 * self.ef_link + 5]
        vals += [-self.ef_c[:, 0], -self.ef_c[:, 1]]
        # matching: +I on the segment's own start
        d = np.arange(N_STATE)
        rows.append((self.match_row[:, None] + d[None, :]).ravel())
        cols.append((self.seg_col[self.interior][:, None] + d[None, :]).ravel())
        vals.append(np.ones(len(self.interior) * N_STATE))
        self.J0 = (np.concatenate(rows), np.concatenate(cols), np.concatenate(vals))
        end = (qty >= 4) & (qty < 8)
        self.end_row, self.end_link, self.end_q, self.end_val = be.row[end], link[end], qty[end] - 4, be.data[end]
        bl = scipy.sparse.csr_matrix(m.BL)
        self.BL = bl
        self.BL_dense_cols = {k: np.asarray(bl[:, k].todense()).ravel() for mm in self.masses
                              for k in (mm.slot_x, mm.slot_y)}
        be_csr = scipy.sparse.csr_matrix(m.BE)
        bx_csr = scipy.sparse.csr_matrix(m.BX) if m.BX.shape[1] else scipy.sparse.csr_matrix((self.nr, 0))
        self._res_args = (be_csr.indptr.astype(np.int64), be_csr.indices.astype(np.int64), be_csr.data.astype(float),
                          np.asarray(m.c, dtype=float), bl.indptr.astype(np.int64), bl.indices.astype(np.int64),
                          bl.data.astype(float), bx_csr.indptr.astype(np.int64), bx_csr.indices.astype(np.int64),
                          bx_csr.data.astype(float), np.int64(nl), self.last.astype(np.int64),
                          self.ef_row, self.ef_link, np.ascontiguousarray(self.ef_c), self.interior,
                          self.seg_col.astype(np.int64), np.int64(self.nr), np.int64(self.n), self.fol, self.fol_c)
        self._pattern()

    # ------------------------------------------------------------- evaluation
    def starts(self, z: np.ndarray) -> np.ndarray:
        """Segment start states (K, 6) of ``z``."""
        return z[self.seg_col[:, None] + np.arange(N_STATE)[None, :]]

    def zero_beta(self) -> np.ndarray:
        """Zeros of the nodes' Newmark data (K, nmax + 1, 6)."""
        return np.zeros((self.K, self.aux.shape[1] + 1, HIST_COLS))

    def flow(self, z: np.ndarray, beta: np.ndarray, alpha: float, sens: bool = True, record: bool = False,
             kv: tuple[float, np.ndarray] = UNDAMPED, stages: np.ndarray = NO_STAGES, track: np.ndarray = NO_TRACK
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:func:`solver.dynamics._kernel.flow_dynamic` from the unknowns ``z``: ``(y1, S, nodes,
        integrals, ok)``; ``kv = (qf, damp)`` its Kelvin-Voigt terms, ``stages`` (K, nmax, s, 3) filled with
        the elastic moment and forces at every stage when given, ``track`` (K, nmax, s, 4) with the centre
        line's ``(x, y, x', y')``."""
        tab = self.tableau
        return flow_dynamic(self.par, np.ascontiguousarray(self.starts(z)), self.aux, self.pload, beta, self.wnode,
                            self.inert, self.nsteps, tab.A, tab.b, float(alpha), sens, record, float(kv[0]), kv[1],
                            stages, track, self.body)

    def track_shape(self) -> tuple[int, int, int, int]:
        """Shape of :meth:`flow`'s ``track`` (the centre line at every stage)."""
        return (self.K, self.aux.shape[1], len(self.tableau.b), 4)

    def stage_shape(self) -> tuple[int, int, int, int]:
        """Shape of the stage arrays of :meth:`flow` (``kv``'s offsets, ``stages``)."""
        return (self.K, self.aux.shape[1], len(self.tableau.b), 3)

    def pressure_weights(self) -> np.ndarray | None:
        """Quadrature weights (K, nmax, s) of the follower pressures' work over the stages of :meth:`flow`'s
        ``track``: the Runge-Kutta weights ``du / n b`` times the segment's pressure ``P`` (None without a
        pressure)."""
        if self.par.shape[1] <= 7 or not np.any(self.par[:, 7]):
            return None
        return self._stage_quadrature() * self.par[:, 7][:, None, None]

    def _stage_quadrature(self) -> np.ndarray:
        """The Runge-Kutta weights ``du / n b`` of every stage (K, nmax, s), in ``u`` (zero at unused steps)."""
        b = np.asarray(self.tableau.b)
        out = np.zeros((self.K, self.aux.shape[1], len(b)))
        for k in range(self.K):
            n = int(self.nsteps[k])
            out[k, :n, :] = (self.par[k, 4] / n) * b[None, :]
        return out

    def stage_weights(self) -> np.ndarray:
        """Quadrature weights (K, nmax, s, 3) that turn the stages' elastic ``(m, N, V)`` times their increments
        into strain work (scaled): the Runge-Kutta weights ``du / n b`` times the compliances ``L/EI``, ``L/EA``,
        ``L/(kappa G A)`` (zero at unused steps)."""
        hb = self._stage_quadrature()
        par = self.par[:, :, None, None]
        return np.stack([hb * par[:, 1] * self.aux[..., 1], hb * par[:, 0] * par[:, 5], hb * par[:, 0] * par[:, 6]],
                        axis=-1)

    def chord(self, z: np.ndarray, lu: Any, beta: np.ndarray, alpha: float, w: np.ndarray, mass_beta: np.ndarray,
              mass_load: np.ndarray, tol: float, max_iter: int, contraction: float,
              kv: tuple[float, np.ndarray] = UNDAMPED) -> tuple | None:
        """:func:`chord_iterations` from ``z`` with a dense factorization of :meth:`factor` (None for a sparse
        one: the caller iterates)."""
        if not isinstance(lu, tuple):
            return None
        tab = self.tableau
        if self._mass_args is None:
            ms = self.masses
            self._mass_args = (np.array([m.mass for m in ms], dtype=float), np.array([m.slot_x for m in ms], np.int64),
                               np.array([m.slot_y for m in ms], np.int64), np.array([m.link for m in ms], np.int64),
                               np.array([m.end for m in ms], np.int64), self.last.astype(np.int64))
            self._flow_args = (self.par, self.seg_col.astype(np.int64), self.aux, self.pload, self.wnode, self.inert,
                               self.nsteps, tab.A, tab.b, self.body)
        mass = (np.ascontiguousarray(mass_beta, dtype=float).reshape(-1, 4),
                np.ascontiguousarray(mass_load, dtype=float).reshape(-1, 2), *self._mass_args)
        return chord_iterations(z, lu[0], lu[1], int(max_iter), float(contraction), float(tol), self._flow_args, beta,
                                float(alpha), np.ascontiguousarray(w, dtype=float), mass, self._res_args,
                                float(kv[0]), kv[1])

    def joint_position(self, z: np.ndarray, y1: np.ndarray, jm: JointMass) -> np.ndarray:
        """Position (2,) of a point mass's joint."""
        if jm.end == 0:
            return z[6 * jm.link + 2: 6 * jm.link + 4]
        return y1[self.last[jm.link], 2:4]

    def residual_jacobian(self, z: np.ndarray, y1: np.ndarray, S: np.ndarray, w: np.ndarray, alpha: float,
                          mass_beta: np.ndarray, mass_load: np.ndarray, jac: bool = True
                          ) -> tuple[np.ndarray, np.ndarray | scipy.sparse.csc_matrix | None]:
        """Residual ``G`` (n,) and Jacobian (n x n: dense up to :data:`DENSE_MAX` unknowns, else CSC) at ``z``
        with the flow ``(y1, S)``.

        ``w`` (slots,) the scaled load values at this time; ``mass_beta`` (masses, 4) the point masses'
        ``beta`` and position at the last step (acceleration = ``alpha (r - r_k) + beta``) and ``mass_load``
        (masses, 2) their dead loads (weight)."""
        if self.masses:
            w = w.copy()
            for k, jm in enumerate(self.masses):
                r = self.joint_position(z, y1, jm)
                acc = alpha * (r - mass_beta[k, 2:4]) + mass_beta[k, :2]
                w[jm.slot_x] += -jm.mass * acc[0] + mass_load[k, 0]
                w[jm.slot_y] += -jm.mass * acc[1] + mass_load[k, 1]
        G = _residual(z, y1, np.ascontiguousarray(w, dtype=float), *self._res_args)
        prev = self.interior - 1
        if not jac:
            return G, None
        # the values in the order of the pattern built in _pattern()
        last, lastf = self.last[self.end_link], self.last[self.ef_link]
        vals = [self.J0[2], (self.end_val[:, None] * S[last, self.end_q, :]).ravel(),
                (self.ef_c[:, :1] * S[lastf, 4, :] + self.ef_c[:, 1:] * S[lastf, 5, :]).ravel(),
                -S[prev].reshape(-1)]
        for jm in self.masses:
            for comp, slot in ((0, jm.slot_x), (1, jm.slot_y)):
                col_bl = self.BL_dense_cols[slot]
                nz = np.flatnonzero(col_bl)
                if jm.end == 0:
                    vals.append(col_bl[nz] * jm.mass * alpha)
                else:
                    vals.append((col_bl[nz][:, None] * jm.mass * alpha
                                 * S[self.last[jm.link], 2 + comp, :][None, :]).ravel())
        if len(self.fol):
            vals.append(self._follower_values(z, y1, S))
        v = np.concatenate(vals)
        if self.n <= DENSE_MAX:
            return G, np.bincount(self.flat, weights=v, minlength=self.n * self.n).reshape(self.n, self.n)
        return G, scipy.sparse.csc_matrix((v, (self.rows, self.cols)), shape=(self.n, self.n))

    def _follower_values(self, z: np.ndarray, y1: np.ndarray, S: np.ndarray) -> np.ndarray:
        """The follower terms' Jacobian values, in :meth:`_pattern`'s order: per term ``d/dfx``, ``d/dfy``, then
        ``d/dpsi`` (one column at a start, through ``S[last, 0]`` the last segment's six at an end)."""
        out = []
        for (_r, fc, gc, i, e), (cx, cy, phi0) in zip(self.fol, self.fol_c, strict=True):
            psi = float(y1[self.last[i], 0]) if e == 1 else float(z[6 * i])
            cs, sn = np.cos(psi - phi0), np.sin(psi - phi0)
            fx, fy = float(z[fc]), float(z[gc])
            dpsi = -(cx * (-fx * sn - fy * cs) + cy * (fx * cs - fy * sn))
            out.append([-(cx * cs + cy * sn), -(-cx * sn + cy * cs)])
            out.append(dpsi * S[self.last[i], 0, :] if e == 1 else [dpsi])
        return np.concatenate([np.asarray(o, dtype=float) for o in out])

    def segment_growth(self, alpha: float) -> float:
        """The largest ``k du`` over the segments, ``k^4 = L^3 mu alpha L/EI``: a step's inertia makes the
        transverse solutions of a segment grow like ``exp(k du)``, which the shooting must resolve."""
        k4 = self.par[:, 0] ** 3 * self.inert[:, 0] * alpha * self.par[:, 1]
        return float(np.max(np.sqrt(np.sqrt(np.maximum(k4, 0.0))) * self.par[:, 4], initial=0.0))

    def _pattern(self) -> None:
        """The Jacobian's (row, column) pairs in the order :meth:`residual_jacobian` gives the values."""
        d = np.arange(N_STATE)
        last, lastf = self.last[self.end_link], self.last[self.ef_link]
        prev = self.interior - 1
        rows = [self.J0[0], np.repeat(self.end_row, N_STATE), np.repeat(self.ef_row, N_STATE),
                np.repeat((self.match_row[:, None] + d[None, :]).ravel(), N_STATE)]
        cols = [self.J0[1], (self.seg_col[last][:, None] + d[None, :]).ravel(),
                (self.seg_col[lastf][:, None] + d[None, :]).ravel(),
                np.tile(self.seg_col[prev][:, None] + d[None, :], (1, N_STATE)).ravel()]
        for jm in self.masses:
            for comp, slot in ((0, jm.slot_x), (1, jm.slot_y)):
                nz = np.flatnonzero(self.BL_dense_cols[slot])
                if jm.end == 0:
                    rows.append(nz)
                    cols.append(np.full(nz.size, 6 * jm.link + 2 + comp))
                else:
                    rows.append(np.repeat(nz, N_STATE))
                    cols.append(np.tile(self.seg_col[self.last[jm.link]] + d, nz.size))
        for r, fc, gc, i, e in self.fol:
            rows.append(np.array([r, r]))
            cols.append(np.array([fc, gc]))
            if e == 1:
                rows.append(np.full(N_STATE, r))
                cols.append(self.seg_col[self.last[i]] + d)
            else:
                rows.append(np.array([r]))
                cols.append(np.array([6 * i]))
        self.rows = np.concatenate(rows).astype(np.int64)
        self.cols = np.concatenate(cols).astype(np.int64)
        self.flat = self.rows * self.n + self.cols

    def factor(self, J: np.ndarray | scipy.sparse.csc_matrix) -> Any:
        """An LU factorization of ``J`` (None where it is singular): LAPACK's getrf called directly for a dense
        ``J`` (scipy's wrapper costs as much as the factorization at this size), SuperLU for a sparse one."""
        try:
            if isinstance(J, np.ndarray):
                lu, piv, info = _GETRF(J)
                if info != 0 or not np.all(np.isfinite(lu.diagonal())):
                    return None  # (info > 0: an exactly zero pivot)
                return lu, piv
            return scipy.sparse.linalg.splu(J)
        except (RuntimeError, ValueError, np.linalg.LinAlgError):
            return None

    @staticmethod
    def solve_factored(lu: Any, G: np.ndarray) -> np.ndarray | None:
        """``J^-1 G`` from :meth:`factor`'s result (None when not finite)."""
        if isinstance(lu, tuple):
            dz, info = _GETRS(lu[0], lu[1], G)
            if info != 0:
                return None
        else:
            dz = lu.solve(G)
        return dz if np.all(np.isfinite(dz)) else None
