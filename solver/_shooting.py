"""Generalized multiple shooting (thesis Ch. 3.3.2) over the GCM tables.

Each compliant link ``i`` is cut into ``N_i`` segments; the start state of
every segment but the first is an extra unknown, and matching conditions
join the segments.  Rigid links are one analytic pseudo-segment.

Unknown vector ``z`` and residual ``G``::

    z = [ per link: sigma(0) m(0) x(0) y(0) h v | extras X | interior segment starts s_ij ]
    G = [ GCM rows  B_E E(z) + B_X X - c - lam B_L w  |  matching rows s_i,j+1 - Phi(s_ij; h_i, v_i) ]

Jacobian block structure for one link with three segments (Phi_j the flow
of segment j, A_j = dPhi_j/ds, P_j = dPhi_j/d(h, v), B0/B1/Bp the GCM
coefficients of the link's start, end and force quantities)::

               s_i0      s_i1      s_i2      (h_i, v_i)   X
    GCM   [    B0         0      B1 A_2    B1 P_2 + Bp    BX ]
    match [   -A_0        I         0        -P_0          0 ]
    match [     0       -A_1        I        -P_1          0 ]

(With line loads a segment's force also depends on the link's load factor ``q``
and, under a follower pressure, on the link's start position: ``P_j`` then has
those columns too, see :func:`_all_flows`.)

GCM rows couple links only through joints, so ``J`` is sparse with dense
4x4 blocks.  Below :data:`BANDED_MIN` unknowns the compiled Newton iteration
(:mod:`solver._newton`), the continuation's tangents and the step-doubling check
factor it densely (LAPACK via numba).  Above it, when a structural matching and
a reverse Cuthill-McKee ordering of its pattern (once per model and segment
layout) make it narrow, the compiled iterations assemble ``J`` straight into
band storage, n x (2 kl + ku + 1), and factor it there by a banded LU with
partial pivoting (:func:`solve_system`): O(n b^2) time and O(n b) memory for a
band b, linear in the links of a chain or a ladder.  Python-side callers get a
dense ``J`` (:meth:`Problem.dense_jacobian`, refused above
:data:`DENSE_MAX_UNKNOWNS`) or solve through :meth:`Problem.solve_jacobian`.

Compiled evaluation (numba; argument tuples built once per problem)::

    _all_flows(z, ...)      segment end states y1 (K, 4) and sensitivities S (K, 4, N_COLS)
    _assemble(z, y1, S, ..) residual G (n,) and Jacobian J: dense (n, n) or band storage, from the
                            constant part + the blocks above + the line load and follower terms
    step_doubling(...)      one-Newton-step Richardson estimate against twice the steps
"""

from __future__ import annotations

import math
import threading
import warnings
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.csgraph
import scipy.sparse.linalg
from numba import njit

from ._kernel import MODE_FORWARD, MODE_INVERSE, Tableau, _flow_segment, work_arrays
from ._lineload import rigid_load_moment
from ._matching import maximum_bipartite_matching
from ._model import N_E, Model
from ._series import DEFAULT_GAUSS_POINTS, flow_segments_series, gauss_rule
from ._shapes import gauss_legendre_panels
from ._spec import SpecError

__all__ = ["Discretization", "Problem", "System", "Samples", "problem_for", "sampling_problem", "FIELD_SAMPLES",
           "DENSE_LIMIT", "solve_linear", "maxabs", "maxabs_masked", "JAC_NONE", "JAC_DENSE", "JAC_BAND",
           "jacobian_times", "dense_from_band"]

DENSE_LIMIT = 400
DENSE_MAX_UNKNOWNS = 8000  # a shooting system without a narrow band is refused above this (a 0.5 GiB dense J)
SINGULAR_GROWTH = 1e12  # |x| / (1 + |rhs|) beyond this means a singular Jacobian
MAX_STEPS = 4000
_GETRS = scipy.linalg.lapack.dgetrs
ZERO_LOAD_RESIDUAL = 1e-13  # the undeformed state counts as the zero-load equilibrium below this residual
FLOW_MEMO = 4  # recent flows kept per problem (line search, step checks and results reuse them)
PROBLEM_CACHE = 16  # problems (discretizations) kept per model
_PROBLEMS_LOCK = threading.Lock()


@dataclass(frozen=True)
class Discretization:
    """Segments per link and RK steps per segment.

    Attributes
    ----------
    segments, steps : tuple of int, length l
    shear : tuple of float, length l
        Scaled ``kappa G A`` of links running the thesis' shear model (Eq. 5.1d), 0 otherwise.
    tableau : Tableau
    strain : tuple of (float, float), length l (or empty: none)
        Scaled compliances ``(1/EA, 1/(kappa G A))`` of links running the Simo-Reissner model
        ("extensible": axial only; "reissner": shear, and axial where EA is known).
    """

    segments: tuple[int, ...]
    steps: tuple[int, ...]
    shear: tuple[float, ...]
    tableau: Tableau
    strain: tuple[tuple[float, float], ...] = ()

    def refined(self, factor: float) -> Discretization:
        """Same segments and models, ``factor`` times the steps."""
        return self.with_steps(tuple(max(1, int(np.ceil(s * factor))) for s in self.steps))

    def with_steps(self, steps: tuple[int, ...]) -> Discretization:
        return replace(self, steps=tuple(min(s, MAX_STEPS) for s in steps))

    def with_shear(self, shear: tuple[float, ...]) -> Discretization:
        return replace(self, shear=shear)

    def with_strain(self, strain: tuple[tuple[float, float], ...]) -> Discretization:
        return replace(self, strain=strain)

    def compliance(self, i: int) -> tuple[float, float]:
        """``(1/EA, 1/(kappa G A))`` of link ``i`` under the Simo-Reissner model (scaled; zeros: elastica)."""
        return self.strain[i] if self.strain else (0.0, 0.0)


def _check_series_link(ln, inverse: bool, shear: float, name: str) -> None:
    """The power series flow needs constant curvature, a uniform section, no shear, forward mode."""
    u = np.linspace(0.0, 1.0, 17)
    curv = ln.geom.deta(u)
    why = ("inverse analyses" if inverse else "shear or axial strain" if shear > 0 else
           "a line load or self-weight" if ln.line is not None else
           "a varying curvature" if float(np.ptp(curv)) > 1e-9 * (1.0 + float(np.max(np.abs(curv)))) else
           "a varying section" if float(np.ptp(ln.irat(u))) > 1e-12 else "")
    if why:
        raise SpecError([(f"links[{ln.index}]", f"integrator {name!r} (power series, thesis App. D) does not "
                          f"handle {why} (link {ln.id!r}); use a Runge-Kutta integrator such as 'dop853'")])


@dataclass(frozen=True)
class System:
    """A problem at given loads, as the compiled iteration takes it.

    ``flow``/``asm`` are the problem's compiled-argument tuples, ``load_base``
    (nr,) is ``lam B_L w``, ``load_dir`` (nr,) the load direction of a bordered
    (arc-length) system, ``border = (active, t, y_k, ds)`` its extra row, and
    ``angle_mask`` the angle unknowns (bool, length of the unknown vector)."""

    flow: tuple
    asm: tuple
    load_base: np.ndarray
    load_dir: np.ndarray
    border: tuple
    angle_mask: np.ndarray


_NO_BORDER = (False, np.zeros(0), np.zeros(0), 0.0)


def _angle_positions(angle_fn, u: np.ndarray, start: complex, length: float) -> np.ndarray:
    edges = np.concatenate([[0.0], u])
    nodes, weights = gauss_legendre_panels(edges[:-1], edges[1:])
    return start + length * np.cumsum(np.sum(weights * np.exp(1j * angle_fn(nodes)), axis=1))


def solve_linear(J: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve ``J x = rhs`` (dense LU up to :data:`DENSE_LIMIT` unknowns, sparse LU beyond).

    Raises ``numpy.linalg.LinAlgError`` when ``J`` is singular, or so close to it
    that the solution grows by more than :data:`SINGULAR_GROWTH`."""
    if J.shape[0] <= DENSE_LIMIT:
        x = np.linalg.solve(J, rhs)
    else:
        x = scipy.sparse.linalg.spsolve(scipy.sparse.csc_matrix(J), rhs)
    return _checked(x, rhs)


def _checked(x: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    if not grown_ok(x, rhs):
        raise np.linalg.LinAlgError("singular Jacobian")
    return x


@njit(cache=True, nogil=True)
def grown_ok(x: np.ndarray, rhs: np.ndarray) -> bool:  # pragma: no cover - compiled
    """Whether the solution ``x`` of ``J x = rhs`` is finite and grew by at most :data:`SINGULAR_GROWTH`."""
    return maxabs(x) <= SINGULAR_GROWTH * (1.0 + maxabs(rhs))  # NaN compares False


def solve_factored(lu: tuple, rhs: np.ndarray) -> np.ndarray:
    """Solve with LU factors from ``scipy.linalg.lu_factor`` (same growth check as :func:`solve_linear`)."""
    x, info = _GETRS(lu[0], lu[1], rhs)  # LAPACK directly: lu_solve's per-call lookup costs more than the solve
    if info != 0:
        raise np.linalg.LinAlgError("singular Jacobian")
    return _checked(x, rhs)


@njit(cache=True, nogil=True)
def maxabs(x: np.ndarray) -> float:  # pragma: no cover - compiled
    """``max |x|`` of a 1-D array (0 when empty, NaN if any entry is NaN, inf if infinite)."""
    out = 0.0
    for v in x:
        a = abs(v)
        if a > out or a != a:
            out = a
            if a != a:
                return a
    return out


@njit(cache=True, nogil=True)
def maxabs_masked(x: np.ndarray, mask: np.ndarray) -> float:  # pragma: no cover - compiled
    """``max |x[mask]|`` (0 when no entry is selected)."""
    out = 0.0
    for i in range(x.shape[0]):
        if mask[i] and abs(x[i]) > out:
            out = abs(x[i])
    return out


class Problem:
    """A model at a discretization: index tables, known-function samples, and
    the residual/Jacobian of the multiple shooting system."""

    def __init__(self, model: Model, disc: Discretization):
        self.model = model
        self.disc = disc
        links = model.links
        nl = len(links)
        self.nl = nl
        self.nx = len(model.extras)
        self.nu = 6 * nl + self.nx
        seg_link: list[int] = []
        seg_j: list[int] = []
        start_cols: list[list[int]] = []
        hv_cols: list[list[int]] = []
        off = self.nu
        self.first_seg = np.zeros(nl, dtype=int)
        self.last_seg = np.zeros(nl, dtype=int)
        for ln in links:
            nseg = 1 if ln.rigid else disc.segments[ln.index]
            self.first_seg[ln.index] = len(seg_link)
            for j in range(nseg):
                seg_link.append(ln.index)
                seg_j.append(j)
                if j == 0:
                    start_cols.append([6 * ln.index + k for k in range(4)])
                else:
                    start_cols.append(list(range(off, off + 4)))
                    off += 4
                # the force columns of a segment: the link's h, v, its line load factor q (-1: none) and
                # start position (a follower pressure's force depends on the position relative to it)
                qcol = 6 * nl + ln.q_extra if ln.q_extra >= 0 else -1
                pressed = ln.line is not None and ln.line.pressure != 0.0
                xl, yl = (6 * ln.index + 2, 6 * ln.index + 3) if pressed else (-1, -1)
                hv_cols.append([6 * ln.index + 4, 6 * ln.index + 5, qcol, xl, yl])
            self.last_seg[ln.index] = len(seg_link) - 1
        self.n = off
        self.seg_link = np.array(seg_link)
        self.seg_j = np.array(seg_j)
        self.nseg_of = np.array([1 if ln.rigid else disc.segments[ln.index] for ln in links])
        self.start_cols = np.array(start_cols, dtype=int).reshape(-1, 4)
        self.force_cols = np.array(hv_cols, dtype=int).reshape(-1, 5)
        self.hv_cols = self.force_cols[:, :2]
        self.rigid = np.array([links[i].rigid for i in seg_link], dtype=bool)
        not_last = np.array([j < self.nseg_of[i] - 1 for i, j in zip(seg_link, seg_j, strict=True)], dtype=bool)
        self.match_segs = np.flatnonzero(not_last)
        self.match_next = self.start_cols[self.match_segs + 1]
        nr = len(model.rows)
        self.match_rows = nr + np.arange(4 * len(self.match_segs)).reshape(-1, 4)
        self.link_cols = np.array([[6 * i + k for k in range(4)] for i in range(nl)], dtype=int).reshape(-1, 4)
        self.link_hv = np.array([[6 * i + 4, 6 * i + 5] for i in range(nl)], dtype=int).reshape(-1, 2)
        self.end_cols = np.concatenate([self.start_cols[self.last_seg], self.force_cols[self.last_seg]], axis=1)
        self._memo: dict[bytes, np.ndarray] = {}
        self._memo_lock = threading.Lock()
        self._guess: np.ndarray | None = None
        self._layout: _SampleLayout | None = None
        self._zero: tuple | bool | None = None
        self._doubled: Problem | bool | None = None
        self.angle_mask = np.zeros(self.n, dtype=bool)  # angle unknowns (segment start angles)
        self.angle_mask[self.start_cols[:, 0]] = True
        self._setup_elastic()
        self._setup_rigid()
        self._setup_jacobian()

    # ------------------------------------------------------------------ setup
    def _setup_elastic(self) -> None:
        tab: Tableau = self.disc.tableau
        links = self.model.links
        el = np.flatnonzero(~self.rigid)
        self.el = el
        nmax = max([self.disc.steps[self.seg_link[k]] for k in el], default=1)
        lines = [ln.line for ln in links]
        pressure = any(ll is not None and ll.pressure != 0.0 for ll in lines)
        dead = any(ll is not None and ll.dead for ll in lines)
        self.par = np.zeros((len(el), 8 if pressure else 7))
        self.nsteps = np.zeros(len(el), dtype=np.int64)
        self.aux = np.zeros((len(el), nmax, tab.stages, 5 if dead else 3))
        self.seg_u0 = np.zeros(len(self.seg_link))
        self.seg_du = np.zeros(len(self.seg_link))
        self.seg_H0 = np.zeros((len(self.seg_link), 2))      # H at every segment's start (line loads)
        self.seg_pressure = np.zeros(len(self.seg_link))     # follower pressure of every segment's link
        for k in range(len(self.seg_link)):
            ns = self.nseg_of[self.seg_link[k]]
            self.seg_u0[k] = self.seg_j[k] / ns
            self.seg_du[k] = 1.0 / ns
        for row, kk in enumerate(el):
            k = int(kk)
            ln = links[self.seg_link[k]]
            n = int(self.disc.steps[ln.index])
            du = float(self.seg_du[k])
            u = self.seg_u0[k] + (np.arange(n)[:, None] + tab.c[None, :]) * (du / n)
            mode = MODE_INVERSE if self.model.inverse else MODE_FORWARD
            self.par[row, :7] = (ln.ell, ln.ell / ln.ei, self.disc.shear[ln.index], mode, du,
                                 *self.disc.compliance(ln.index))
            if ln.line is not None:
                h0 = complex(ln.line.H(np.array([self.seg_u0[k]]))[0])
                self.seg_H0[k] = (h0.real, h0.imag)
                self.seg_pressure[k] = ln.line.pressure
                if pressure:
                    self.par[row, 7] = ln.line.pressure
                if ln.line.dead:
                    dH = ln.line.H(u) - h0
                    self.aux[row, :n, :, 3] = dH.real
                    self.aux[row, :n, :, 4] = dH.imag
            self.nsteps[row] = n
            if self.model.inverse:
                assert ln.dpsi_known is not None and ln.psi_known is not None
                self.aux[row, :n, :, 0] = ln.dpsi_known(u)
                self.aux[row, :n, :, 2] = ln.psi_known(u)
            else:
                self.aux[row, :n, :, 0] = ln.geom.deta(u)
            self.aux[row, :n, :, 1] = ln.irat(u)
            if tab.series:
                strain = self.disc.shear[ln.index] + sum(self.disc.compliance(ln.index))
                _check_series_link(ln, self.model.inverse, strain, tab.name)
        self.par = np.ascontiguousarray(self.par)

    def _setup_rigid(self) -> None:
        links = self.model.links
        rg = np.flatnonzero(self.rigid)
        self.rg = rg
        self.rigid_chord = np.array([links[self.seg_link[k]].chord for k in rg], dtype=complex)
        self.rigid_kappa0 = np.array([links[self.seg_link[k]].kappa_angle(np.array([0.0]))[0] for k in rg])
        k1 = np.array([links[self.seg_link[k]].kappa_angle(np.array([1.0]))[0] for k in rg])
        self.rigid_turn = k1 - self.rigid_kappa0
        # line loads on rigid links: m(1) - m(0) gains q Im(exp(i rot) C), C = int conj(H) r0' du
        self.rigid_C = np.array([rigid_load_moment(links[self.seg_link[k]], np.array([1.0]))[0] for k in rg],
                                dtype=complex).reshape(-1)

    def _setup_jacobian(self) -> None:
        """The constant part of ``J`` and the index arrays of the compiled assembly, from the sparse tables
        (O(nonzeros): nothing of size rows x links)."""
        m = self.model
        nr = len(m.rows)
        nl, n = self.nl, self.n
        be = scipy.sparse.csr_matrix(m.BE)  # (already CSR in a model: no copy)
        bx = scipy.sparse.csr_matrix(m.BX) if m.BX.shape[1] else scipy.sparse.csr_matrix((nr, 0))
        coo = be.tocoo()
        link, qty = coo.col // N_E, coo.col % N_E
        # E columns 0-3 (start state) and 8-9 (h, v) are unknowns: the constant part J0
        start, force = qty < 4, qty >= 8
        j0_rows = [coo.row[start], coo.row[force]]
        j0_cols = [self.link_cols[link[start], qty[start]], self.link_hv[link[force], qty[force] - 8]]
        j0_vals = [coo.data[start], coo.data[force]]
        bxc = bx.tocoo()
        j0_rows.append(bxc.row)
        j0_cols.append(6 * nl + bxc.col)
        j0_vals.append(bxc.data)
        Km = len(self.match_segs)
        match_cols = np.zeros((Km, N_COLS), dtype=np.int64)
        if Km:
            j0_rows.append(self.match_rows.ravel())
            j0_cols.append(self.match_next.ravel())
            j0_vals.append(np.ones(self.match_rows.size))
            match_cols = np.concatenate([self.start_cols[self.match_segs], self.force_cols[self.match_segs]], axis=1)
        J0c = scipy.sparse.coo_matrix((np.concatenate(j0_vals), (np.concatenate(j0_rows), np.concatenate(j0_cols))),
                                      shape=(n, n)).tocsr()
        J0c.sum_duplicates()
        J0c = J0c.tocoo()
        # E columns 4-7 (end state) go through the flow: per link, the rows they appear in and their coefficients
        end = (qty >= 4) & (qty < 8)
        er, el, eq, ev = coo.row[end], link[end], qty[end] - 4, coo.data[end]
        order = np.lexsort((er, el))
        er, el, eq, ev = er[order], el[order], eq[order], ev[order]
        pairs = np.unique(np.stack([el, er], axis=1), axis=0) if er.size else np.zeros((0, 2), dtype=int)
        per_link = np.bincount(pairs[:, 0], minlength=nl) if pairs.size else np.zeros(nl, dtype=int)
        width = int(per_link.max()) if nl and pairs.size else 0
        end_rows = np.full((nl, width), -1, dtype=np.int64)
        B_end = np.zeros((nl, width, 4))  # B_end[i, k] the coefficients of link i's end state in row end_rows[i, k]
        first = np.concatenate([[0], np.cumsum(per_link)])
        slot = np.arange(pairs.shape[0]) - first[pairs[:, 0]] if pairs.size else np.zeros(0, dtype=int)
        if pairs.size:
            end_rows[pairs[:, 0], slot] = pairs[:, 1]
            where = {(int(i), int(r)): int(k) for (i, r), k in zip(pairs.tolist(), slot.tolist(), strict=True)}
            ks = np.array([where[(int(i), int(r))] for i, r in zip(el.tolist(), er.tolist(), strict=True)], dtype=int)
            np.add.at(B_end, (el, ks, eq), ev)
        line_terms, line_data, fol_terms, fol_data, extra_pattern = self._nonlinear_terms()
        key = ("band", self.disc.segments)  # the pattern does not depend on the steps or the link models
        band = m.static.get(key)
        if band is None:
            band = m.static[key] = _band_layout(n, J0c.row, J0c.col, end_rows, self.end_cols, self.match_rows,
                                                match_cols, extra_pattern)
        self.band = band
        J0B = np.zeros((0, 0))  # (0, band width): the band storage's shape, no storage
        J0B_at = np.zeros((0, 2), dtype=np.int64)
        J0B_val = np.zeros(0)
        J0 = np.zeros((0, 0))
        if band[0]:  # the constant part as its entries in band storage (0.7 GB for a 100-link chain: never stored)
            J0B = np.zeros((0, band_width(band)))
            rows_b = band[5][J0c.row]
            J0B_at = np.ascontiguousarray(np.stack([rows_b, band[6][J0c.col] - rows_b + band[3]], axis=1),
                                          dtype=np.int64)
            J0B_val = np.ascontiguousarray(J0c.data, dtype=float)
        else:
            if n > DENSE_MAX_UNKNOWNS:
                raise SpecError([("solver.segments", f"the shooting system has {n} unknowns and no narrow band, so "
                                  f"its dense Jacobian would take {8 * n * n / 2**30:.1f} GiB (at most "
                                  f"{DENSE_MAX_UNKNOWNS} unknowns): use fewer segments per link")])
            J0 = np.zeros((n, n))
            J0[J0c.row, J0c.col] = J0c.data
        sparse_rows = (be.indptr.astype(np.int64), be.indices.astype(np.int64), be.data.astype(float),
                       bx.indptr.astype(np.int64), bx.indices.astype(np.int64), bx.data.astype(float))
        self._asm_args = (np.zeros((nr, 0)), np.zeros((nr, 0)), np.asarray(m.c, dtype=float),
                          np.int64(self.nl), np.int64(self.nu), self.link_cols.astype(np.int64),
                          self.link_hv.astype(np.int64), self.last_seg.astype(np.int64),
                          self.match_segs.astype(np.int64), self.match_next.astype(np.int64),
                          self.match_rows.astype(np.int64), match_cols.astype(np.int64), J0, B_end, end_rows,
                          self.end_cols.astype(np.int64), self.band, sparse_rows, line_terms, line_data, fol_terms,
                          fol_data, J0B, J0B_at, J0B_val)
        self._setup_flow_args()

    def _setup_flow_args(self) -> None:
        """The compiled flow's argument tuple (what depends on the steps and the link models)."""
        tab = self.disc.tableau
        gn, gw = gauss_rule(DEFAULT_GAUSS_POINTS if tab.series else 1)
        curv = np.ascontiguousarray(self.aux[:, 0, 0, 0]) if len(self.el) else np.zeros(0)
        self._flow_args = (np.int64(tab.series), curv, gn, gw, self.par, self.aux, self.nsteps, tab.A, tab.b,
                           self.el.astype(np.int64),
                           self.rg.astype(np.int64), self.start_cols.astype(np.int64), self.force_cols.astype(np.int64),
                           np.ascontiguousarray(self.rigid_chord.real), np.ascontiguousarray(self.rigid_chord.imag),
                           self.rigid_kappa0, self.rigid_turn, self.seg_H0, self.seg_pressure,
                           np.ascontiguousarray(self.rigid_C.real), np.ascontiguousarray(self.rigid_C.imag))

    def sibling(self, disc: Discretization) -> Problem:
        """The problem of another discretization with the same segments: the Jacobian's structure (index
        arrays, constant part, band layout) is shared, only the flow's data is built again."""
        if disc.segments != self.disc.segments:
            return Problem(self.model, disc)
        new = object.__new__(Problem)
        new.__dict__.update(self.__dict__)
        new.disc = disc
        new._memo, new._memo_lock = {}, threading.Lock()
        new._guess = new._layout = new._zero = new._doubled = None
        new._setup_elastic()
        new._setup_flow_args()
        return new

    def _nonlinear_terms(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The compiled assembly's line load and follower terms (see :func:`_assemble`) and their
        Jacobian pattern ``(P, 2)`` of (row, column) pairs."""
        m = self.model
        links = m.links
        lt, ld, pattern = [], [], []
        for r, i, cx, cy in m.end_force_terms:
            ln = links[i]
            if ln.line is None:
                continue
            qc = 6 * self.nl + ln.q_extra
            h1 = complex(ln.line.H(np.array([1.0]))[0])
            lt.append((r, i))
            ld.append((cx, cy, qc, h1.real, h1.imag, ln.line.pressure))
            cols = [qc, *self.end_cols[i][self.end_cols[i] >= 0], *self.link_cols[i, 2:4]]
            pattern += [(r, cc) for cc in cols]
        ft, fd = [], []
        for r, cx, cy, fx, fy, i, e, phi0 in m.follower_terms:
            fc, gc = 6 * self.nl + fx, 6 * self.nl + fy
            ft.append((r, fc, gc, i, e))
            fd.append((cx, cy, phi0))
            cols = [fc, gc, *(self.end_cols[i][self.end_cols[i] >= 0] if e == 1 else [self.link_cols[i, 0]])]
            pattern += [(r, cc) for cc in cols]
        return (np.array(lt, dtype=np.int64).reshape(-1, 2), np.array(ld, dtype=float).reshape(-1, 6),
                np.array(ft, dtype=np.int64).reshape(-1, 5), np.array(fd, dtype=float).reshape(-1, 3),
                np.array(pattern, dtype=np.int64).reshape(-1, 2))

    # ------------------------------------------------------------- evaluation
    def initial_guess(self) -> np.ndarray:
        """Undeformed configuration with zero forces (exact at zero load), shape (n,)."""
        if self._guess is None:
            self._guess = self._undeformed()
        return self._guess.copy()

    def _undeformed(self) -> np.ndarray:
        z = np.zeros(self.n)
        for ln in self.model.links:
            nseg = self.nseg_of[ln.index]
            u = np.arange(nseg) / nseg
            ang = ln.kappa_angle(u)
            start = complex(*self.model.joint_pos[ln.start])
            if self.model.inverse:
                assert ln.psi_known is not None
                pos = _angle_positions(ln.psi_known, u[1:], start, ln.ell) if nseg > 1 else np.zeros(0)
            else:
                pos = ln.geom.positions(u[1:]) / self.model.L_ref if nseg > 1 else np.zeros(0)
            pos = np.concatenate([[start], pos])
            k0 = self.first_seg[ln.index]
            for j in range(nseg):
                z[self.start_cols[k0 + j]] = (ang[j], 0.0, pos[j].real, pos[j].imag)
        return z

    def flows(self, z: np.ndarray, record: bool = False, sens: bool = True
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        """End states ``(K, 4)``, sensitivities ``(K, 4, 6)`` (zero unless ``sens``),
        paths of the compliant segments ``(Ke, nmax + 1, 4)`` (when ``record``), and
        whether all are finite."""
        y1, S, path, ok = _all_flows(z, sens, record, *self._flow_args)
        return y1, S, path, bool(ok)

    def zero_load(self) -> tuple[np.ndarray, np.ndarray, tuple] | None:
        """``(z0, J0, lu)``: the undeformed state, the Jacobian there and its LU factors,
        when ``z0`` is an equilibrium at zero load (to rounding) and ``J0`` is regular;
        else None.  Computed once per problem (it does not depend on load values)."""
        if self._zero is None:
            z0 = self.initial_guess()
            zero: tuple | bool = False
            if self.n > DENSE_LIMIT:  # (only small systems keep dense factors: no dense J for large ones)
                self._zero = zero
                return None
            G, J, ok = self.residual_jacobian(z0, 0.0)
            if ok and J is not None and maxabs(G) <= ZERO_LOAD_RESIDUAL and J.shape[0] <= DENSE_LIMIT:
                with warnings.catch_warnings():  # a singular J is detected below, not warned about
                    warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
                    lu = scipy.linalg.lu_factor(J, check_finite=False)
                d = np.abs(np.diag(lu[0]))
                if d.min() > 1e-13 * max(d.max(), 1.0):
                    zero = (z0, J, lu)
            self._zero = zero
        return self._zero if self._zero is not False else None  # type: ignore[return-value]

    def doubled(self) -> Problem | None:
        """The problem with twice the steps on every compliant segment (for step doubling), or None
        when :data:`MAX_STEPS` stops the doubling somewhere; kept once found."""
        if self._doubled is None:
            fine = problem_for(self.model, self.disc.refined(2.0))
            capped = any(f < 2 * c for f, c, ln in zip(fine.disc.steps, self.disc.steps, self.model.links, strict=True)
                         if not ln.rigid)
            self._doubled = False if capped else fine
        return self._doubled if self._doubled is not False else None  # type: ignore[return-value]

    def system(self, lam: float, loads: np.ndarray | None = None, direction: np.ndarray | None = None,
               border: tuple[np.ndarray, np.ndarray, float] | None = None, base: np.ndarray | None = None
               ) -> System:
        """The compiled system at load factor ``lam`` and load values ``loads`` (scaled).

        With ``direction`` and ``border = (t, y_k, ds)`` the unknowns gain the load
        parameter ``mu`` (loads ``w + mu direction``) and the residual the
        arc-length row ``t . (y - y_k) - ds``.  ``base``, when given, is ``B_L w``
        computed by the caller (``loads`` is then not read)."""
        m = self.model
        w = m.load_values if loads is None else loads
        base = np.ascontiguousarray(lam * (m.BL @ w if base is None else base), dtype=float)
        if border is None:
            return System(self._flow_args, self._asm_args, base, np.zeros(len(m.rows)), _NO_BORDER,
                          self.angle_mask)
        assert direction is not None
        t, yk, ds = border
        mask = np.concatenate([self.angle_mask, [False]])
        return System(self._flow_args, self._asm_args, base, np.ascontiguousarray(lam * (m.BL @ direction)),
                      (True, np.ascontiguousarray(t, dtype=float), np.ascontiguousarray(yk, dtype=float),
                       float(ds)), mask)

    def end_states(self, z: np.ndarray) -> np.ndarray:
        """End states ``(K, 4)`` of all segments, memoized for the last few ``z``."""
        key = z.tobytes()
        y1 = self._memo.get(key)
        if y1 is None:
            y1 = self.flows(z, sens=False)[0]
            self._remember(key, y1)
        return y1

    def remember(self, z: np.ndarray, y1: np.ndarray) -> None:
        """Memoize the end states ``y1`` (K, 4) of ``z`` for :meth:`end_states`."""
        self._remember(z.tobytes(), y1)

    def _remember(self, key: bytes, y1: np.ndarray) -> None:
        with self._memo_lock:  # server threads may solve the same model at once
            if len(self._memo) >= FLOW_MEMO:
                self._memo.pop(next(iter(self._memo)), None)
            self._memo[key] = y1

    def end_quantities(self, z: np.ndarray, y1: np.ndarray) -> np.ndarray:
        """Link end quantities ``E``, shape (l, 10) (see :data:`solver._model.E_NAMES`)."""
        return _end_quantities(z, y1, self._asm_args)

    def residual_jacobian(self, z: np.ndarray, lam: float, loads: np.ndarray | None = None,
                          jacobian: bool = True) -> tuple[np.ndarray, np.ndarray | None, bool]:
        """Residual ``G`` (n,) and Jacobian ``J`` (n, n) at load factor ``lam``.

        Returns ``(G, J, finite)``; ``J`` is None when ``jacobian`` is False.
        """
        m = self.model
        w = m.load_values if loads is None else loads
        if jacobian and self.n > DENSE_MAX_UNKNOWNS:
            raise SpecError([("solver", f"this analysis needs the dense Jacobian of {self.n} unknowns "
                              f"({8 * self.n**2 / 2**30:.1f} GiB; at most {DENSE_MAX_UNKNOWNS}): use fewer segments "
                              "per link, or set solver.stable_path false")])
        y1, S, _, ok = _all_flows(z, jacobian, False, *self._flow_args)
        self._remember(z.tobytes(), y1)
        G, J = _assemble(z, y1, S, lam * (m.BL @ w), JAC_DENSE if jacobian else JAC_NONE, *self._asm_args)
        return G, (J if jacobian else None), bool(ok) and maxabs(G) < np.inf

    def dense_jacobian(self, J: np.ndarray) -> np.ndarray:
        """A Jacobian of the compiled iterations (band storage for large problems) as a dense (n, n) array."""
        return J if J.shape[0] == J.shape[1] else dense_from_band(J, self.band)

    def solve_jacobian(self, J: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        """``J^-1 rhs`` for a Jacobian of the compiled iterations (band storage or dense), growth-checked
        as :func:`solve_linear`; raises ``numpy.linalg.LinAlgError`` when singular."""
        if J.shape[0] != J.shape[1] or self.band[0]:
            try:
                x = solve_system(J, np.ascontiguousarray(rhs, dtype=float), self.band)
            except Exception as exc:  # noqa: BLE001 - numba raises a generic error for singular matrices
                raise np.linalg.LinAlgError("singular Jacobian") from exc
            return _checked(x, rhs)
        return solve_linear(J, rhs)

    # ---------------------------------------------------------------- results
    def samples(self, z: np.ndarray) -> Samples:
        """States along every link (scaled units), flat over links: see :class:`Samples`."""
        lay = self._sample_layout()
        _, _, path, _ = self.flows(z, record=True, sens=False)
        st = path.reshape(-1, 4)[lay.gather] if len(lay.gather) else np.zeros((0, 4))
        if len(self.rg) == 0:  # all compliant: the gathered path is the whole sample set
            stt = st.T
            return self._with_forces(z, lay, stt[0], stt[1], stt[2], stt[3])
        n = lay.u.size
        sigma, m, x, y = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
        el = lay.elastic
        sigma[el], m[el], x[el], y[el] = st[:, 0], st[:, 1], st[:, 2], st[:, 3]
        for ln in self.model.links:
            if not ln.rigid:
                continue
            sl = slice(lay.offsets[ln.index], lay.offsets[ln.index + 1])
            s0 = z[self.link_cols[ln.index]]
            h, v = z[self.link_hv[ln.index]]
            rot = s0[0] - lay.rigid_kappa0[ln.index]
            rel = lay.rigid_base[sl] * np.exp(1j * rot)
            sigma[sl] = lay.rigid_kappa[sl] + rot
            m[sl] = s0[1] + h * rel.imag - v * rel.real
            if ln.line is not None:
                m[sl] += z[6 * self.nl + ln.q_extra] * (np.exp(1j * rot) * rigid_load_moment(ln, lay.u[sl])).imag
            x[sl] = s0[2] + rel.real
            y[sl] = s0[3] + rel.imag
        return self._with_forces(z, lay, sigma, m, x, y)

    def _with_forces(self, z: np.ndarray, lay: _SampleLayout, sigma: np.ndarray, m: np.ndarray, x: np.ndarray,
                     y: np.ndarray) -> Samples:
        """The samples, with the internal force ``n(u) = (h, v)(u)`` at each (see :mod:`solver._lineload`)."""
        h = z[self.link_hv[:, 0]][lay.link_of]
        v = z[self.link_hv[:, 1]][lay.link_of]
        for ln in self.model.links:
            if ln.line is None:
                continue
            sl = slice(lay.offsets[ln.index], lay.offsets[ln.index + 1])
            q = z[6 * self.nl + ln.q_extra]
            dn = q * ln.line.H(lay.u[sl])
            if ln.line.pressure:
                x0, y0 = z[self.link_cols[ln.index, 2:4]]
                dn = dn + q * ln.line.pressure * ((y[sl] - y0) - 1j * (x[sl] - x0))
            h[sl] += dn.real
            v[sl] += dn.imag
        return Samples(lay.u, sigma, m, x, y, lay.offsets, lay.link_of, h, v)

    def _sample_layout(self) -> _SampleLayout:
        if self._layout is not None:
            return self._layout
        nmax1 = self.aux.shape[1] + 1
        el_row = {int(k): r for r, k in enumerate(self.el)}
        us, gather, elastic, counts = [], [], [], []
        rigid_base, rigid_kappa = [], []
        kappa0 = np.zeros(self.nl)
        for ln in self.model.links:
            k0, k1 = self.first_seg[ln.index], self.last_seg[ln.index]
            if ln.rigid:
                u = np.linspace(0.0, 1.0, RIGID_SAMPLES)
                us.append(u)
                elastic.append(np.zeros(u.size, dtype=bool))
                rigid_base.append(ln.geom.positions(u) / self.model.L_ref - complex(*self.model.joint_pos[ln.start]))
                rigid_kappa.append(ln.kappa_angle(u))
                kappa0[ln.index] = ln.kappa_angle(np.array([0.0]))[0]
                counts.append(u.size)
                continue
            c = 0
            for k in range(k0, k1 + 1):
                r = el_row[k]
                n = int(self.nsteps[r])
                j = np.arange(0 if k == k0 else 1, n + 1)
                us.append(self.seg_u0[k] + j * self.seg_du[k] / n)
                gather.append(r * nmax1 + j)
                elastic.append(np.ones(j.size, dtype=bool))
                rigid_base.append(np.zeros(j.size, dtype=complex))
                rigid_kappa.append(np.zeros(j.size))
                c += j.size
            counts.append(c)
        self._layout = _SampleLayout(
            np.concatenate(us), np.concatenate(gather) if gather else np.zeros(0, dtype=int), np.concatenate(elastic),
            np.concatenate([[0], np.cumsum(counts)]).astype(int), np.repeat(np.arange(self.nl), counts),
            np.concatenate(rigid_base), np.concatenate(rigid_kappa), kappa0)
        return self._layout


RIGID_SAMPLES = 33  # samples along a rigid link (its shape is exact at any u)


@dataclass(frozen=True)
class Samples:
    """States along all links, flat: link ``i`` owns ``[offsets[i], offsets[i+1])``.

    Attributes
    ----------
    u, sigma, m, x, y : ndarray, shape (N,)
        Arc-length parameter, angle state (``psi`` forward, ``eta`` inverse),
        bending moment, position (scaled units).
    h, v : ndarray, shape (N,)
        Internal force ``n(u)`` (the link's ``h, v`` unless it carries a line load).
    offsets : ndarray of int, shape (l + 1,)
    link_of : ndarray of int, shape (N,)
        The link of every sample.
    """

    u: np.ndarray
    sigma: np.ndarray
    m: np.ndarray
    x: np.ndarray
    y: np.ndarray
    offsets: np.ndarray
    link_of: np.ndarray
    h: np.ndarray = field(default_factory=lambda: np.zeros(0))
    v: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def thinned(self, most: int) -> Samples:
        """At most ``most`` samples per link (evenly spaced in the index, both ends kept): a bound on what a
        result carries when a fine grid (many segments and steps) has far more step nodes."""
        counts = np.diff(self.offsets)
        if counts.size == 0 or int(counts.max()) <= most:
            return self
        keep = np.concatenate([a + np.unique(np.round(np.linspace(0, c - 1, min(c, most))).astype(int))
                               for a, c in zip(self.offsets[:-1].tolist(), counts.tolist(), strict=True)])
        new_counts = np.array([min(c, most) for c in counts.tolist()], dtype=int)
        offsets = np.concatenate([[0], np.cumsum(new_counts)]).astype(self.offsets.dtype)
        return Samples(self.u[keep], self.sigma[keep], self.m[keep], self.x[keep], self.y[keep], offsets,
                       self.link_of[keep], self.h[keep], self.v[keep])

    def link(self, i: int) -> dict[str, np.ndarray]:
        """The samples of link ``i`` as a dict of arrays."""
        sl = slice(self.offsets[i], self.offsets[i + 1])
        return {"u": self.u[sl], "sigma": self.sigma[sl], "m": self.m[sl], "x": self.x[sl], "y": self.y[sl],
                "h": self.h[sl], "v": self.v[sl]}


@dataclass(frozen=True)
class _SampleLayout:
    u: np.ndarray            # (N,)
    gather: np.ndarray       # flat indices into path.reshape(-1, 4) of the compliant samples
    elastic: np.ndarray      # (N,) bool: sample of a compliant link
    offsets: np.ndarray      # (l + 1,)
    link_of: np.ndarray      # (N,) link of every sample
    rigid_base: np.ndarray   # (N,) complex: undeformed position relative to the link start (rigid links)
    rigid_kappa: np.ndarray  # (N,) undeformed angle (rigid links)
    rigid_kappa0: np.ndarray  # (l,) undeformed start angle (rigid links)


# ------------------------------------------------------------------ compiled evaluation
N_COLS = 9  # columns of a segment's sensitivities: start (sigma, m, x, y), h, v, q, link start x, y


@njit(cache=True, nogil=True)
def _all_flows(z, sens, record, series, curv, gnodes, gweights, par, aux, nsteps, A, b, el, rg, start_cols, force_cols,
               chord_x, chord_y, kappa0, turn, seg_H0, seg_pressure, C_re, C_im):  # pragma: no cover - compiled
    """End states ``y1`` (K, 4) and sensitivities ``S`` (K, 4, :data:`N_COLS`) of every segment
    (compliant: the RK kernel, or the power series of degree ``series`` > 0 with the
    constant curvatures ``curv`` (Ke,) and Gauss rule ``gnodes, gweights``; rigid:
    analytic), compliant paths (Ke, nmax + 1, 4) when ``record``, and whether
    everything is finite.

    ``S[k]``'s columns are the unknowns ``force_cols``-extended: the segment's start state, the link's
    ``h, v``, its line load factor ``q`` and its start position.  Under a line load a segment starts with
    the force ``(h, v) + q H(u_a) + q P (y_a - y_L, -(x_a - x_L))`` (see :mod:`solver._lineload`); the
    kernel's sensitivities to it are chained here."""
    K = start_cols.shape[0]
    y1 = np.empty((K, 4))
    S = np.zeros((K, 4, N_COLS))
    ke = el.shape[0]
    y0e = np.empty((ke, 4))
    hve = np.zeros((ke, 3))
    for r in range(ke):
        k = el[r]
        for i in range(4):
            y0e[r, i] = z[start_cols[k, i]]
        hve[r, 0] = z[force_cols[k, 0]]
        hve[r, 1] = z[force_cols[k, 1]]
        if force_cols[k, 2] >= 0:
            q = z[force_cols[k, 2]]
            hve[r, 0] += q * seg_H0[k, 0]
            hve[r, 1] += q * seg_H0[k, 1]
            if force_cols[k, 3] >= 0:  # (a follower pressure: the force depends on the link start position)
                qp = q * seg_pressure[k]
                hve[r, 0] += qp * (y0e[r, 3] - z[force_cols[k, 4]])
                hve[r, 1] -= qp * (y0e[r, 2] - z[force_cols[k, 3]])
            hve[r, 2] = q
    loaded = aux.shape[3] > 4 or par.shape[1] > 7
    y1e = np.empty((ke, 4))
    Se = np.zeros((ke, 4, 7 if loaded else 6))
    path = np.zeros((ke, aux.shape[1] + 1 if record else 1, 4))
    ok = True
    if series > 0 and ke > 0:
        y1e, Se6, path_s, oks = flow_segments_series(par, y0e, hve[:, :2].copy(), curv, nsteps, series, gnodes,
                                                     gweights, record)
        Se[:, :, :6] = Se6
        if record:
            path[:, : path_s.shape[1]] = path_s
        for r in range(ke):
            ok = ok and oks[r]
    elif ke > 0:
        work = work_arrays(b.shape[0])
        for r in range(ke):
            if not _flow_segment(r, par, y0e, hve, aux, nsteps, A, b, record, sens, y1e, Se, path, work):
                ok = False
    for r in range(ke):
        k = el[r]
        y1[k] = y1e[r]
        if not sens:
            continue
        for i in range(4):
            for c in range(6):
                S[k, i, c] = Se[r, i, c]
        if force_cols[k, 2] >= 0:
            q = hve[r, 2]
            p = seg_pressure[k] if force_cols[k, 3] >= 0 else 0.0
            qp = q * p
            xr = y0e[r, 2] - z[force_cols[k, 3]] if force_cols[k, 3] >= 0 else 0.0
            yr = y0e[r, 3] - z[force_cols[k, 4]] if force_cols[k, 4] >= 0 else 0.0
            for i in range(4):
                sh, sv = Se[r, i, 4], Se[r, i, 5]
                S[k, i, 2] -= qp * sv
                S[k, i, 3] += qp * sh
                S[k, i, 6] = (Se[r, i, 6] if loaded else 0.0) + sh * (seg_H0[k, 0] + p * yr) \
                    + sv * (seg_H0[k, 1] - p * xr)
                S[k, i, 7] = qp * sv
                S[k, i, 8] = -qp * sh
    for r in range(rg.shape[0]):
        k = rg[r]
        s0, m0, x0, y0 = z[start_cols[k, 0]], z[start_cols[k, 1]], z[start_cols[k, 2]], z[start_cols[k, 3]]
        h, v = z[force_cols[k, 0]], z[force_cols[k, 1]]
        q = z[force_cols[k, 2]] if force_cols[k, 2] >= 0 else 0.0
        rot = s0 - kappa0[r]
        cs, sn = math.cos(rot), math.sin(rot)
        cr = chord_x[r] * cs - chord_y[r] * sn
        ci = chord_x[r] * sn + chord_y[r] * cs
        lre = C_re[r] * cs - C_im[r] * sn  # Re, Im of exp(i rot) C: the line load's moment and its rate
        lim = C_re[r] * sn + C_im[r] * cs
        y1[k, 0] = s0 + turn[r]
        y1[k, 1] = m0 + h * ci - v * cr + q * lim
        y1[k, 2] = x0 + cr
        y1[k, 3] = y0 + ci
        S[k, 0, 0] = 1.0
        S[k, 1, 1] = 1.0
        S[k, 1, 0] = h * cr + v * ci + q * lre
        S[k, 1, 4] = ci
        S[k, 1, 5] = -cr
        S[k, 1, 6] = lim
        S[k, 2, 2] = 1.0
        S[k, 2, 0] = -ci
        S[k, 3, 3] = 1.0
        S[k, 3, 0] = cr
    return y1, S, path, ok


JAC_NONE, JAC_DENSE, JAC_BAND = 0, 1, 2  # what _assemble forms: no Jacobian, dense, band storage where the layout says


def band_width(band: tuple) -> int:
    """Columns of the band storage of a layout: ``2 kl + ku + 1`` (room for partial pivoting's fill)."""
    return int(2 * band[3] + band[4] + 1)


@njit(cache=True, nogil=True)
def _put(J, banded, row_pos, col_pos, kl, r, col, val):  # pragma: no cover - compiled
    """``J[r, col] += val`` in dense or band storage (row ``row_pos[r]``, column ``col_pos[col] - row + kl``)."""
    if banded:
        i = row_pos[r]
        J[i, col_pos[col] - i + kl] += val
    else:
        J[r, col] += val


@njit(cache=True, nogil=True)
def dense_from_band(AB, band):  # pragma: no cover - compiled
    """The dense (n, n) Jacobian of band storage ``AB`` (n, 2 kl + ku + 1) of the layout ``band``."""
    n = AB.shape[0]
    perm, rows, kl = band[1], band[2], band[3]
    J = np.zeros((n, n))
    for i in range(n):
        for b in range(AB.shape[1]):
            j = i + b - kl
            if 0 <= j < n and AB[i, b] != 0.0:
                J[rows[i], perm[j]] = AB[i, b]
    return J


@njit(cache=True, nogil=True)
def jacobian_times(J, x, band):  # pragma: no cover - compiled
    """``J @ x`` for a Jacobian in dense or band storage."""
    n = x.shape[0]
    if J.shape[0] == J.shape[1]:
        return J @ x
    perm, rows, kl = band[1], band[2], band[3]
    out = np.zeros(n)
    for i in range(n):
        acc = 0.0
        for b in range(J.shape[1]):
            j = i + b - kl
            if 0 <= j < n:
                acc += J[i, b] * x[perm[j]]
        out[rows[i]] = acc
    return out


@njit(cache=True, nogil=True)
def _band_constant(n, width, at, val):  # pragma: no cover - compiled
    """Band storage (n, width) holding the entries ``val`` (nnz,) at ``at`` (nnz, 2), zeros elsewhere."""
    J = np.zeros((n, width))
    for t in range(val.shape[0]):
        J[at[t, 0], at[t, 1]] = val[t]
    return J


@njit(cache=True, nogil=True)
def _assemble(z, y1, S, load, jac, BE, BX, c, nl, nu, link_cols, link_hv, last_seg, match_segs, match_next,
              match_rows, match_cols, J0, B_end, end_rows, end_cols, band, sparse_rows, line_terms, line_data,
              fol_terms, fol_data, J0B, J0B_at, J0B_val):  # pragma: no cover - compiled
    """Residual ``G`` (n,) and, by ``jac`` (:data:`JAC_NONE`, :data:`JAC_DENSE`, :data:`JAC_BAND`), the
    Jacobian: dense ``J`` (n, n), or (:data:`JAC_BAND` on a problem whose layout ``band`` is used) its band
    storage (n, 2 kl + ku + 1) in the layout's order (the constant part's entries ``J0B_val`` at the band
    positions ``J0B_at`` (nnz, 2), ``J0B`` of shape (0, band width); ``J0`` is then empty), so that a large
    chain or ladder costs O(n b) per evaluation; see the block structure in the module docstring.  ``load``
    is ``lam B_L w`` (nr,).

    The two nonlinear kinds of terms of the GCM rows (see :class:`solver._model.Model`):
    ``line_terms`` (T, 2) ``(row, link)`` with ``line_data`` (T, 6) ``(cx, cy, q column, H1x, H1y, P)``,
    adding ``cx dh + cy dv`` with ``(dh, dv) = q H(1) + q P (y1 - y0, -(x1 - x0))``;
    ``fol_terms`` (F, 5) ``(row, fx column, fy column, link, end)`` with ``fol_data`` (F, 3) ``(cx, cy, phi0)``,
    adding ``-(cx, cy) . R(sigma - phi0) (fx, fy)``."""
    n = z.shape[0]
    nr = BE.shape[0]
    E = np.empty(nl * 10)
    for i in range(nl):
        for q in range(4):
            E[10 * i + q] = z[link_cols[i, q]]
            E[10 * i + 4 + q] = y1[last_seg[i], q]
        E[10 * i + 8] = z[link_hv[i, 0]]
        E[10 * i + 9] = z[link_hv[i, 1]]
    G = np.empty(n)
    be_ptr, be_idx, be_val, bx_ptr, bx_idx, bx_val = sparse_rows
    for r in range(nr):
        acc = -c[r] - load[r]
        for k in range(be_ptr[r], be_ptr[r + 1]):
            acc += be_val[k] * E[be_idx[k]]
        for k in range(bx_ptr[r], bx_ptr[r + 1]):
            acc += bx_val[k] * z[6 * nl + bx_idx[k]]
        G[r] = acc
    for t in range(line_terms.shape[0]):
        r, i = line_terms[t, 0], line_terms[t, 1]
        cx, cy, qc, H1x, H1y, p = line_data[t, 0], line_data[t, 1], int(line_data[t, 2]), line_data[t, 3], \
            line_data[t, 4], line_data[t, 5]
        q = z[qc]
        ax = H1x + p * (y1[last_seg[i], 3] - z[link_cols[i, 3]])
        ay = H1y - p * (y1[last_seg[i], 2] - z[link_cols[i, 2]])
        G[r] += q * (cx * ax + cy * ay)
    for t in range(fol_terms.shape[0]):
        r, fc, gc, i, e = fol_terms[t, 0], fol_terms[t, 1], fol_terms[t, 2], fol_terms[t, 3], fol_terms[t, 4]
        cx, cy = fol_data[t, 0], fol_data[t, 1]
        phi = (y1[last_seg[i], 0] if e == 1 else z[link_cols[i, 0]]) - fol_data[t, 2]
        cs, sn = math.cos(phi), math.sin(phi)
        fx, fy = z[fc], z[gc]
        G[r] -= cx * (fx * cs - fy * sn) + cy * (fx * sn + fy * cs)
    for mm in range(match_segs.shape[0]):
        for i in range(4):
            G[match_rows[mm, i]] = z[match_next[mm, i]] - y1[match_segs[mm], i]
    if jac == JAC_NONE:
        return G, np.empty((0, 0))
    banded = jac == JAC_BAND and band[0]
    row_pos, col_pos, kl = band[5], band[6], band[3]
    if banded:
        J = _band_constant(n, J0B.shape[1], J0B_at, J0B_val)
    elif J0.shape[0] == n:
        J = J0.copy()
    else:
        J = dense_from_band(_band_constant(n, J0B.shape[1], J0B_at, J0B_val), band)
    ncol = end_cols.shape[1]
    for i in range(nl):
        seg = last_seg[i]
        for rr in range(end_rows.shape[1]):
            r = end_rows[i, rr]
            if r < 0:
                break
            for col in range(ncol):
                if end_cols[i, col] < 0:
                    continue
                acc = 0.0
                for q in range(4):
                    acc += B_end[i, rr, q] * S[seg, q, col]
                _put(J, banded, row_pos, col_pos, kl, r, end_cols[i, col], acc)
    for t in range(line_terms.shape[0]):
        r, i = line_terms[t, 0], line_terms[t, 1]
        cx, cy, qc, H1x, H1y, p = line_data[t, 0], line_data[t, 1], int(line_data[t, 2]), line_data[t, 3], \
            line_data[t, 4], line_data[t, 5]
        q = z[qc]
        seg = last_seg[i]
        _put(J, banded, row_pos, col_pos, kl, r, qc, cx * (H1x + p * (y1[seg, 3] - z[link_cols[i, 3]]))
             + cy * (H1y - p * (y1[seg, 2] - z[link_cols[i, 2]])))
        if p != 0.0:
            qp = q * p
            _put(J, banded, row_pos, col_pos, kl, r, link_cols[i, 3], -cx * qp)
            _put(J, banded, row_pos, col_pos, kl, r, link_cols[i, 2], cy * qp)
            for col in range(ncol):
                if end_cols[i, col] >= 0:
                    _put(J, banded, row_pos, col_pos, kl, r, end_cols[i, col],
                         qp * (cx * S[seg, 3, col] - cy * S[seg, 2, col]))
    for t in range(fol_terms.shape[0]):
        r, fc, gc, i, e = fol_terms[t, 0], fol_terms[t, 1], fol_terms[t, 2], fol_terms[t, 3], fol_terms[t, 4]
        cx, cy = fol_data[t, 0], fol_data[t, 1]
        seg = last_seg[i]
        phi = (y1[seg, 0] if e == 1 else z[link_cols[i, 0]]) - fol_data[t, 2]
        cs, sn = math.cos(phi), math.sin(phi)
        fx, fy = z[fc], z[gc]
        _put(J, banded, row_pos, col_pos, kl, r, fc, -(cx * cs + cy * sn))
        _put(J, banded, row_pos, col_pos, kl, r, gc, -(-cx * sn + cy * cs))
        gphi = -(cx * (-fx * sn - fy * cs) + cy * (fx * cs - fy * sn))
        if e == 1:
            for col in range(ncol):
                if end_cols[i, col] >= 0:
                    _put(J, banded, row_pos, col_pos, kl, r, end_cols[i, col], gphi * S[seg, 0, col])
        else:
            _put(J, banded, row_pos, col_pos, kl, r, link_cols[i, 0], gphi)
    for mm in range(match_segs.shape[0]):
        for i in range(4):
            for col in range(match_cols.shape[1]):
                if match_cols[mm, col] >= 0:
                    _put(J, banded, row_pos, col_pos, kl, match_rows[mm, i], match_cols[mm, col],
                         -S[match_segs[mm], i, col])
    return G, J


@njit(cache=True, nogil=True)
def _end_quantities(z, y1, asm):  # pragma: no cover - compiled
    """Link end quantities ``E`` (l, 10) from the unknowns and the segment end states."""
    link_cols, link_hv, last_seg = asm[5], asm[6], asm[7]
    nl = link_cols.shape[0]
    E = np.empty((nl, 10))
    for i in range(nl):
        for q in range(4):
            E[i, q] = z[link_cols[i, q]]
            E[i, 4 + q] = y1[last_seg[i], q]
        E[i, 8] = z[link_hv[i, 0]]
        E[i, 9] = z[link_hv[i, 1]]
    return E


@njit(cache=True, nogil=True)
def end_change(Ea, Eb):  # pragma: no cover - compiled
    """Largest change between two sets of link end quantities (l, 10): end angles and
    positions absolutely (scaled units), forces and moments relative to ``1 + max|.|``."""
    geo = forces = moments = 0.0
    fscale = mscale = 0.0
    for i in range(Ea.shape[0]):
        for q in (0, 2, 3, 4, 6, 7):
            geo = max(geo, abs(Ea[i, q] - Eb[i, q]))
        for q in (8, 9):
            forces = max(forces, abs(Ea[i, q] - Eb[i, q]))
            fscale = max(fscale, abs(Ea[i, q]))
        for q in (1, 5):
            moments = max(moments, abs(Ea[i, q] - Eb[i, q]))
            mscale = max(mscale, abs(Ea[i, q]))
    return max(geo, forces / (1.0 + fscale), moments / (1.0 + mscale))


@njit(cache=True, nogil=True)
def step_doubling(z, y1c, J, load, flow, asm, flow_fine, asm_fine):  # pragma: no cover - compiled
    """One-Newton-step Richardson estimate of the error of the converged ``z``.

    The problem with twice the steps (``flow_fine``/``asm_fine``) has its solution
    at ``z_f = z + dz``, ``J dz = -G_fine(z)``, to first order (``J`` the converged
    coarse Jacobian at ``z``, ``y1c`` (K, 4) its coarse segment end states; ``J``
    differs from the fine Jacobian by the discretization error).  The same
    factorization gives the coarse solution to full accuracy, ``z_c = z + dz_c``,
    ``J dz_c = -G(z)`` (``z`` met the residual tolerance only), so that both can
    be extrapolated.

    Returns
    -------
    estimate : float
        ``max(end_change(E(z_c), E_fine(z_f)), max|G_fine(z)|)``; ``inf`` if the
        step fails (non-finite flow, singular ``J``).
    z_fine : ndarray, shape (n,)
    residual_fine : float
        ``max|G_fine(z_fine)|`` (``inf`` if the step failed).
    E, E_fine : ndarray, shape (l, 10)
        Link end quantities of ``z_c`` (coarse grid) and of ``z_fine`` (fine grid).
    z_c : ndarray, shape (n,)
    """
    nl = asm[5].shape[0]
    failed = (np.inf, z.copy(), np.inf, np.zeros((nl, 10)), np.zeros((nl, 10)), z.copy())
    y1f, Sf, _, ok = _all_flows(z, False, False, *flow_fine)
    if not ok:
        return failed
    G, _ = _assemble(z, y1f, Sf, load, JAC_NONE, *asm_fine)
    Gc, _ = _assemble(z, y1c, Sf, load, JAC_NONE, *asm)  # (S is not read without the Jacobian)
    if not maxabs(G) < np.inf:
        return failed
    rhs = np.empty((z.shape[0], 2))
    rhs[:, 0] = -G
    rhs[:, 1] = -Gc
    try:
        dz = solve_system2(J, rhs, asm[16])
    except Exception:  # noqa: BLE001 - numba raises a generic error for singular matrices
        return failed
    zf = z + dz[:, 0]
    zc = z + dz[:, 1]
    y1ff, Sff, _, okf = _all_flows(zf, False, False, *flow_fine)
    y1cc, _, _, okcc = _all_flows(zc, False, False, *flow)
    if not (okf and okcc):
        return failed
    Ec = _end_quantities(zc, y1cc, asm)
    Ef = _end_quantities(zf, y1ff, asm_fine)
    Gf, _ = _assemble(zf, y1ff, Sff, load, JAC_NONE, *asm_fine)
    return max(end_change(Ec, Ef), maxabs(G)), zf, maxabs(Gf), Ec, Ef, zc


BANDED_MIN = 150          # unknowns from which the shooting system is factored as a band (when narrow)
BANDED_MAX_WIDTH = 1 / 6  # ... of lower + upper bandwidth at most this fraction of the unknowns
BAND_MAX_BYTES = 2**30    # ... and its band storage at most this large (else the dense limit decides)


def _band_layout(n: int, j0_rows: np.ndarray, j0_cols: np.ndarray, end_rows: np.ndarray, end_cols: np.ndarray,
                 match_rows: np.ndarray, match_cols: np.ndarray, extra: np.ndarray) -> tuple:
    """``(use, perm, rows, kl, ku, row_pos, col_pos)``: a reverse Cuthill-McKee ordering ``perm`` of the
    unknowns of the shooting Jacobian's pattern (the constant part ``J0``, the link-end blocks, the matching
    blocks and the ``extra`` (row, column) pairs of the nonlinear terms), the equations ``rows`` in the
    matching order, the lower and upper bandwidths of ``J[rows][:, perm]``, and the inverse maps (an
    equation's and an unknown's position); ``use`` when the system is large and the band narrow (then the
    compiled iterations assemble ``J`` in band storage, see :func:`band_width`)."""
    ident = np.arange(n, dtype=np.int64)
    none = (False, ident, ident, np.int64(n), np.int64(n), ident, ident)
    if n < BANDED_MIN:
        return none
    rows, cols = [np.asarray(j0_rows)], [np.asarray(j0_cols)]
    for i in range(end_rows.shape[0]):
        r = end_rows[i][end_rows[i] >= 0]
        ec = end_cols[i][end_cols[i] >= 0]
        rows.append(np.repeat(r, ec.size))
        cols.append(np.tile(ec, r.size))
    for mm in range(match_rows.shape[0]):
        mc = match_cols[mm][match_cols[mm] >= 0]
        rows.append(np.repeat(match_rows[mm], mc.size))
        cols.append(np.tile(mc, match_rows.shape[1]))
    rows.append(extra[:, 0])
    cols.append(extra[:, 1])
    rows.append(np.arange(n))
    cols.append(np.arange(n))
    r, c = np.concatenate(rows[:-1]), np.concatenate(cols[:-1])
    pattern = scipy.sparse.csr_matrix((np.ones(r.size), (r, c)), shape=(n, n))
    # pair every equation with an unknown it contains (a structural matching: a zero-free diagonal), so
    # that equation and unknown are one node of the graph the ordering sees; the tables' own pairing of
    # row i with unknown i is arbitrary and ties far-apart parts of a ladder together
    match = maximum_bipartite_matching(pattern.indptr, pattern.indices, (n, n))
    if np.any(match < 0):
        return none
    row_of = np.empty(n, dtype=np.int64)
    row_of[match] = np.arange(n)  # the equation matched to each unknown
    inv_row = np.empty(n, dtype=np.int64)
    inv_row[row_of] = np.arange(n)  # equation -> the unknown (node) it is paired with
    node_r = inv_row[r]
    graph = scipy.sparse.csr_matrix((np.ones(r.size), (node_r, c)), shape=(n, n))
    perm = scipy.sparse.csgraph.reverse_cuthill_mckee((graph + graph.T + scipy.sparse.eye(n)).tocsr(),
                                                       symmetric_mode=True).astype(np.int64)
    inv = np.empty(n, dtype=np.int64)
    inv[perm] = np.arange(n)
    d = inv[node_r] - inv[c]  # row minus column position under the ordering
    kl, ku = int(max(d.max(), 0)), int(max(-d.min(), 0))
    rows_p = row_of[perm]
    inv_row = np.empty(n, dtype=np.int64)
    inv_row[rows_p] = np.arange(n)  # equation -> its position
    use = kl + ku <= BANDED_MAX_WIDTH * n and 8 * n * (2 * kl + ku + 1) <= BAND_MAX_BYTES
    return (bool(use), perm, rows_p, np.int64(kl), np.int64(ku), inv_row, inv)


@njit(cache=True, nogil=True)
def _banded_solve(J, R, perm, rows, kl, ku):  # pragma: no cover - compiled
    """Solve ``J X = R`` (R (n, k)) for a dense ``J`` by LU with partial pivoting of ``J[rows][:, perm]``
    inside its band (:func:`_banded_solve_storage` on the band of ``J``)."""
    n = J.shape[0]
    AB = np.zeros((n, 2 * kl + ku + 1))
    for i in range(n):
        pi = rows[i]
        for j in range(max(0, i - kl), min(n - 1, i + ku) + 1):
            AB[i, j - i + kl] = J[pi, perm[j]]
    return _banded_solve_storage(AB, R, perm, rows, kl, ku)


@njit(cache=True, nogil=True)
def band_factor(A, kl, ku):  # pragma: no cover - compiled
    """LU with partial pivoting, in place, of the matrix in band storage ``A`` (n, 2 kl + ku + 1),
    ``M[i, j] = A[i, j - i + kl]`` (lower bandwidth ``kl``, upper ``ku``; pivoting widens the upper part to
    ``kl + ku``, for which the storage has room).  The multipliers replace the eliminated entries.

    Returns
    -------
    piv : ndarray of int, shape (n,)
        Row ``k`` was swapped with row ``piv[k]`` at step ``k``.
    sign : int
        Sign of ``det M`` (0: a zero pivot, the matrix is singular; the factorization stops there).
    """
    n = A.shape[0]
    wide = kl + ku
    piv = np.arange(n)
    sign = 1
    for k in range(n):
        imax = min(n - 1, k + kl)
        jmax = min(n - 1, k + wide)
        p = k
        big = abs(A[k, kl])
        for i in range(k + 1, imax + 1):
            if abs(A[i, k - i + kl]) > big:
                p, big = i, abs(A[i, k - i + kl])
        if big == 0.0 or big != big:
            return piv, 0
        piv[k] = p
        if p != k:
            sign = -sign
            for j in range(k, jmax + 1):
                A[k, j - k + kl], A[p, j - p + kl] = A[p, j - p + kl], A[k, j - k + kl]
        pk = A[k, kl]
        if pk < 0.0:
            sign = -sign
        offk = kl - k
        for i in range(k + 1, imax + 1):
            f = A[i, k - i + kl] / pk
            A[i, k - i + kl] = f
            if f != 0.0:
                off = kl - i  # column j of row i sits at j + off
                for j in range(k + 1, jmax + 1):
                    A[i, j + off] -= f * A[k, j + offk]
    return piv, sign


@njit(cache=True, nogil=True)
def _banded_solve_storage(AB, R, perm, rows, kl, ku):  # pragma: no cover - compiled
    """Solve ``J X = R`` (R (n, k)) by LU with partial pivoting (:func:`band_factor`) of ``A = J[rows][:, perm]``
    held in band storage ``AB`` (n, 2 kl + ku + 1): O(n kl (kl + ku)) instead of O(n^3), O(n b) memory.
    Raises ``ValueError`` on a zero pivot (a singular ``J``)."""
    n = AB.shape[0]
    k_rhs = R.shape[1]
    A = AB.copy()
    piv, sign = band_factor(A, kl, ku)
    if sign == 0:
        raise ValueError("singular matrix")
    B = np.empty((n, k_rhs))
    for i in range(n):
        for q in range(k_rhs):
            B[i, q] = R[rows[i], q]
    wide = kl + ku
    for k in range(n):
        p = piv[k]
        if p != k:
            for q in range(k_rhs):
                B[k, q], B[p, q] = B[p, q], B[k, q]
        for i in range(k + 1, min(n - 1, k + kl) + 1):
            f = A[i, k - i + kl]
            if f != 0.0:
                for q in range(k_rhs):
                    B[i, q] -= f * B[k, q]
    X = np.empty((n, k_rhs))
    for k in range(n - 1, -1, -1):
        jmax = min(n - 1, k + wide)
        offk = kl - k
        for q in range(k_rhs):
            acc = B[k, q]
            for j in range(k + 1, jmax + 1):
                acc -= A[k, j + offk] * X[j, q]
            X[k, q] = acc / A[k, kl]
    out = np.empty((n, k_rhs))
    for i in range(n):
        for q in range(k_rhs):
            out[perm[i], q] = X[i, q]
    return out


@njit(cache=True, nogil=True)
def solve_system2(J, R, band):  # pragma: no cover - compiled
    """``J^-1 R`` (R (n, k)): the banded factorization when the problem's layout ``band`` says so (``J`` in
    band storage, or the dense unbordered shooting Jacobian), else LAPACK's dense LU.  Raises on a singular
    ``J``."""
    if band[0] and J.shape[0] == band[1].shape[0]:
        if J.shape[1] != J.shape[0]:
            return _banded_solve_storage(J, R, band[1], band[2], band[3], band[4])
        return _banded_solve(J, R, band[1], band[2], band[3], band[4])
    return np.linalg.solve(J, R)


@njit(cache=True, nogil=True)
def solve_system(J, rhs, band):  # pragma: no cover - compiled
    """``J^-1 rhs`` for a vector ``rhs`` (n,); see :func:`solve_system2`."""
    R = np.empty((rhs.shape[0], 1))
    R[:, 0] = rhs
    X = solve_system2(J, R, band)
    out = np.empty(rhs.shape[0])
    for i in range(rhs.shape[0]):
        out[i] = X[i, 0]
    return out


FIELD_SAMPLES = 33  # step nodes per compliant link (at least) of the grid the fields along the links use


def sampling_problem(prob: Problem, min_samples: int = FIELD_SAMPLES) -> Problem:
    """``prob``, or its discretization with enough steps for ``min_samples`` step nodes per link (cached)."""
    disc = prob.disc
    need = tuple(max(disc.steps[i], math.ceil(min_samples / disc.segments[i])) for i in range(len(disc.steps)))
    return prob if need == disc.steps else problem_for(prob.model, disc.with_steps(need))


def problem_for(model: Model, disc: Discretization) -> Problem:
    """The (cached) shooting problem of a model at a discretization."""
    key = (disc.segments, disc.steps, disc.shear, disc.strain, disc.tableau.name)
    cache = model.problems
    prob = cache.get(key)
    if prob is None:
        kin = next((p for p in list(cache.values()) if p.disc.segments == disc.segments), None)
        prob = kin.sibling(disc) if kin is not None else Problem(model, disc)
        with _PROBLEMS_LOCK:  # server threads may solve the same model at once
            if len(cache) >= PROBLEM_CACHE:
                cache.pop(next(iter(cache)), None)
            prob = cache.setdefault(key, prob)
    return prob
