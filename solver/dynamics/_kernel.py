"""Compiled segment flow of a link in motion: the thesis' Eqs. 3.12 after the Newmark substitution.

The link's mass is lumped at the integration step nodes of every segment (Gregory's quadrature weights, or
the trapezoidal ones: :func:`solver.dynamics._problem.lumping_weights`); between the nodes the link is the
static beam.  On time step ``k + 1`` every
node sees its acceleration as a linear function of its own position (Eq. 3.11a, with the mass-proportional
damping of Eq. 3.8 folded in)::

    x_tt + sigma x_t = alpha (x - x_k) + beta_x     (beta from the node's velocity and acceleration at k)

so that, along ``u``, the six states ``y = (psi, m, x, y, h, v)`` (scaled units, ``n = (h, v)`` the force the
part beyond ``u`` exerts on the part before it) follow the static equations between the nodes and jump at
a node of weight ``w`` (its share of ``u``)::

    psi' = eta' + (L/EI(u)) m
    x'   = L ((1 + ca N) cos psi - cg V sin psi),   y' = L ((1 + ca N) sin psi + cg V cos psi)
    m'   = h y' - v x',    h' = -L p_x + P y',    v' = -L p_y - P x'                   (between nodes)
    [h, v] += L mu w (alpha (r - r_k) + beta_xy),  [m] += L jr w (alpha (psi - psi_k) + beta_psi)  (a node)

with ``N = h cos psi + v sin psi``, ``V = v cos psi - h sin psi``, compliances ``ca = 1/EA`` and
``cg = 1/(kappa G A)`` (zero: the inextensible elastica), ``mu = rho A`` and ``jr = rho I`` scaled, ``p``
a dead load per length (self-weight), ``P`` a follower pressure along the left normal of the deformed centre
line (``P (-y', x')`` per ``du``: per deformed length, as in the statics, :mod:`solver._lineload`).  The
lumped system is a mechanical one (point masses joined by massless exact beams): it conserves energy under
the average acceleration rule (the pressure's work aside), and its frequencies
converge with the fourth power of the node spacing (Gregory's weights; the trapezoidal ones, the square).
(Newmark at the Runge-Kutta stage values instead, as a first version did, has spurious growing modes once
the time step resolves them.)

A rigid link is a segment without bending or strain (``L/EI = 0``, ``ca = cg = 0``): its nodes keep the
undeformed shape, rotated by ``theta`` and moved.  Its nodes do not take Newmark's rule one by one (points of
one body, their rules would conflict with its kinematics); the body does: its rotation and one reference point
(a node the supports or the neighbouring links hold), and every node accelerates as a point of the body
(:func:`_jump_rigid`).

Stiffness-proportional (Kelvin-Voigt) damping ``c`` splits a stage's moment and forces into elastic parts and
``c`` times their rates, ``m = m_el + c m_el_t``; with the trapezoidal rate ``m_el_t = (2/dt) (m_el - m_el_k) -
m_el_t_k`` of the same stage at the last step, the strains follow ``m_el = qf m + om`` (``qf = 1 / (1 + 2c/dt)``,
``om`` from the stage's history; ``N`` and ``V`` alike): ``psi' = eta' + (L/EI) m_el``, ``e = 1 + ca N_el``,
``g = cg V_el``.

Between the nodes the segment integrates with the static solver's Runge-Kutta tableaux
(:data:`solver._kernel.INTEGRATORS`), with the variational equations ``S' = J S`` for the exact Jacobian
``S = d y(end) / d y(start)`` (6 x 6), and two accumulated integrals: the strain energy and the potential
of the dead load.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["flow_dynamic", "energy_sums", "N_STATE", "HIST_COLS", "BODY_COLS"]

N_STATE = 6
HIST_COLS = 6  # beta_x, beta_y, beta_psi and the position x, y, psi at step k, per node
BODY_COLS = 12  # per segment: rigid flag, kappa_0, reference offset (2); theta_k, r_ref at k (2), beta_theta,
                # beta_ref (2), the angular velocity's omega_0, omega_1 (omega = omega_0 + omega_1 (theta - theta_k))


@njit(cache=True, nogil=True)
def _rhs(p: float, m: float, x: float, y: float, h: float, v: float, a0: float, kk: float, ell: float,
         ca: float, cg: float, px: float, py: float, pr: float, qf: float, om: float, on: float, ov: float,
         el: np.ndarray, f: np.ndarray, J: np.ndarray, sens: bool) -> tuple[float, float]:  # pragma: no cover
    """The static right-hand side ``f`` (6,) at one stage, its Jacobian ``J`` (6, 6) when ``sens``, and the
    densities of the strain energy and of the dead load's potential (``pr``: the follower pressure ``P``, which
    has none).

    With Kelvin-Voigt damping the strains follow the elastic parts ``el = (m, N, V)_el = qf (m, N, V) + (om,
    on, ov)`` (written to ``el``) of the moment and forces; ``qf = 1`` and zero offsets are the static beam."""
    c = math.cos(p)
    s = math.sin(p)
    nn = h * c + v * s
    vq = v * c - h * s
    me = qf * m + om
    ne = qf * nn + on
    ve = qf * vq + ov
    el[0] = me
    el[1] = ne
    el[2] = ve
    e = 1.0 + ca * ne
    g = cg * ve
    xp = ell * (e * c - g * s)
    yp = ell * (e * s + g * c)
    f[0] = a0 + kk * me
    f[1] = h * yp - v * xp
    f[2] = xp
    f[3] = yp
    f[4] = -ell * px + pr * yp
    f[5] = -ell * py - pr * xp
    energy = 0.5 * (kk * me * me + ell * (ca * ne * ne + cg * ve * ve))
    potential = -ell * (px * x + py * y)
    if sens:
        for i in range(N_STATE):
            for j in range(N_STATE):
                J[i, j] = 0.0
        ca = ca * qf  # (the strains' derivatives: the elastic parts vary as qf times the totals)
        cg = cg * qf
        j20 = ell * (ca * vq * c - e * s + cg * nn * s - g * c)  # d x' / d psi
        j30 = ell * (ca * vq * s + e * c - cg * nn * c - g * s)  # d y' / d psi
        j2h = ell * (ca * c * c + cg * s * s)
        j3h = ell * (ca - cg) * c * s
        j2v = j3h
        j3v = ell * (ca * s * s + cg * c * c)
        J[0, 1] = kk * qf
        J[1, 0] = h * j30 - v * j20
        J[1, 4] = yp + h * j3h - v * j2h
        J[1, 5] = -xp + h * j3v - v * j2v
        J[2, 0] = j20
        J[2, 4] = j2h
        J[2, 5] = j2v
        J[3, 0] = j30
        J[3, 4] = j3h
        J[3, 5] = j3v
        if pr != 0.0:  # (the pressure turns and stretches with the centre line: its rows follow x', y')
            for j in (0, 4, 5):
                J[4, j] = pr * J[3, j]
                J[5, j] = -pr * J[2, j]
    return energy, potential


@njit(cache=True, nogil=True)
def _jump(y: np.ndarray, S: np.ndarray, c_t: float, c_r: float, alpha: float, beta: np.ndarray,
          sens: bool) -> None:  # pragma: no cover - compiled
    """A node's inertia: ``(h, v) += c_t (alpha ((x, y) - r_k) + beta_xy)``, ``m += c_r (alpha (psi - psi_k) +
    beta_psi)`` with ``beta = (beta_x, beta_y, beta_psi, x_k, y_k, psi_k)``: the increments since step ``k``,
    so that a short step loses no digits to ``alpha x`` against ``beta``."""
    y[4] += c_t * (alpha * (y[2] - beta[3]) + beta[0])
    y[5] += c_t * (alpha * (y[3] - beta[4]) + beta[1])
    y[1] += c_r * (alpha * (y[0] - beta[5]) + beta[2])
    if sens:
        for c_ in range(N_STATE):
            S[4, c_] += c_t * alpha * S[2, c_]
            S[5, c_] += c_t * alpha * S[3, c_]
            S[1, c_] += c_r * alpha * S[0, c_]


@njit(cache=True, nogil=True)
def _jump_rigid(y: np.ndarray, S: np.ndarray, s0: np.ndarray, c_t: float, c_r: float, alpha: float,
                body: np.ndarray, sens: bool) -> None:  # pragma: no cover - compiled
    """A node of a rigid body: its inertia from the body's motion, ``a + sigma v = (alpha (r_c - r_c,k) +
    beta_c) + (alpha (theta - theta_k) + beta_theta) k x d - omega^2 d`` with ``d = r - r_c`` (the node from the
    body's reference point ``r_c``, whose position takes Newmark's rule), and ``m += c_r (alpha (theta -
    theta_k) + beta_theta)``; ``theta = psi_0 - kappa_0`` is the body's rotation, ``omega = omega_0 + omega_1
    (theta - theta_k)`` its angular velocity by Newmark's velocity rule, and ``r_c = r_0 + R(theta) o``, all
    from the segment's start ``s0`` (psi, m, x, y, h, v), to which ``S`` (the sensitivities of ``y``) refer."""
    th = s0[0] - body[1]
    c = math.cos(th)
    s = math.sin(th)
    ox, oy = body[2], body[3]
    rcx = s0[2] + c * ox - s * oy
    rcy = s0[3] + s * ox + c * oy
    dx = y[2] - rcx
    dy = y[3] - rcy
    dth = th - body[4]
    tt = alpha * dth + body[7]
    om = body[10] + body[11] * dth
    acx = alpha * (rcx - body[5]) + body[8]
    acy = alpha * (rcy - body[6]) + body[9]
    if sens:
        # d r_c / d s0 = (e_x, e_y) + R'(theta) o e_psi; d d = S[2:4] - d r_c
        rpx = -s * ox - c * oy
        rpy = c * ox - s * oy
        for col in range(N_STATE):
            ep = 1.0 if col == 0 else 0.0
            drx = (1.0 if col == 2 else 0.0) + rpx * ep
            dry = (1.0 if col == 3 else 0.0) + rpy * ep
            ddx = S[2, col] - drx
            ddy = S[3, col] - dry
            dtt = alpha * ep
            dom = body[11] * ep
            S[4, col] += c_t * (alpha * drx - tt * ddy - dtt * dy - om * om * ddx - 2.0 * om * dom * dx)
            S[5, col] += c_t * (alpha * dry + tt * ddx + dtt * dx - om * om * ddy - 2.0 * om * dom * dy)
            S[1, col] += c_r * dtt
    y[4] += c_t * (acx - tt * dy - om * om * dx)
    y[5] += c_t * (acy + tt * dx - om * om * dy)
    y[1] += c_r * tt


@njit(cache=True, nogil=True)
def _node_inertia(y: np.ndarray, S: np.ndarray, s0: np.ndarray, c_t: float, c_r: float, alpha: float,
                  beta: np.ndarray, body: np.ndarray, sens: bool) -> None:  # pragma: no cover - compiled
    """A node's inertia: its rigid body's (:func:`_jump_rigid`) where the segment's ``body`` flag is set, else
    its own Newmark data's (:func:`_jump`)."""
    if body[0] != 0.0:
        _jump_rigid(y, S, s0, c_t, c_r, alpha, body, sens)
    else:
        _jump(y, S, c_t, c_r, alpha, beta, sens)


@njit(cache=True, nogil=True)
def flow_dynamic(par: np.ndarray, y0: np.ndarray, aux: np.ndarray, pload: np.ndarray, beta: np.ndarray,
                 wnode: np.ndarray, inert: np.ndarray, nsteps: np.ndarray, A: np.ndarray, b: np.ndarray,
                 alpha: float, sens: bool, record: bool, qf: float, damp: np.ndarray, stages: np.ndarray,
                 track: np.ndarray, body: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover
    """Integrate every segment of a time step.

    Parameters
    ----------
    par : ndarray, shape (K, >= 7)
        The static layout ``(L, L/EI0, -, -, du, 1/EA, 1/(kappa G A), P, ...)`` (scaled; see
        :func:`solver._kernel.flow_segments`; column 7, where present, the follower pressure).
    y0 : ndarray, shape (K, 6)
        Segment start states ``(psi, m, x, y, h, v)`` (before the start node's inertia).
    aux : ndarray, shape (K, nmax, s, >= 2)
        ``eta'`` and ``I(0)/I(u)`` at every stage (the static problem's).
    pload : ndarray, shape (K, nmax, s, 2)
        Dead load per length ``p_x, p_y`` at every stage.
    beta : ndarray, shape (K, nmax + 1, 6)
        ``beta_x, beta_y, beta_psi`` of the Newmark substitution at every node (the acceleration is
        ``alpha (r - r_k) + beta``) and the node's position ``x_k, y_k, psi_k`` at the last step.
    wnode : ndarray, shape (K, nmax + 1)
        The nodes' shares of ``u`` (trapezoidal: ``du / n``, half at the segment's ends).
    inert : ndarray, shape (K, 2)
        ``mu = rho A`` and ``jr = rho I`` per segment (scaled).
    nsteps : ndarray of int, shape (K,)
    A, b : ndarray, shapes (s, s), (s,)
        Butcher tableau.
    alpha : float
        Coefficient of the position in the acceleration (``2 / (a2 dt^2)``, damping folded in); 0 with
        ``beta = 0`` is the static beam.
    sens, record : bool
        Whether to integrate the sensitivities, and to record the node states.
    qf : float
        Kelvin-Voigt damping: the elastic parts of the moment and forces are ``qf`` times the totals plus
        ``damp`` (1 without damping).
    damp : ndarray, shape (K, nmax, s, 3) or (0, 1, 1, 3)
        The offsets ``(om, on, ov)`` of the elastic parts at every stage (none: zero).
    stages : ndarray, shape (K, nmax, s, 3) or (0, 1, 1, 3)
        Filled with the elastic parts ``(m, N, V)`` at every stage, when given.
    track : ndarray, shape (K, nmax, s, 4) or (0, 1, 1, 4)
        Filled with the centre line ``(x, y, x', y')`` at every stage, when given (the follower pressure's
        work).
    body : ndarray, shape (K, BODY_COLS)
        Rigid bodies: a segment whose flag (column 0) is set has the nodes' inertia of its body's motion
        (:func:`_jump_rigid`; its ``par`` has no bending or strain, so the nodes keep the undeformed shape),
        not the nodes' own Newmark data ``beta``.

    Returns
    -------
    y1 : ndarray, shape (K, 6)
        End states (after the end node's inertia).
    S : ndarray, shape (K, 6, 6)
        ``d y1 / d y0`` (zeros unless ``sens``).
    nodes : ndarray, shape (K, nmax + 1, 6)
        The state at every node (after its inertia; ``(1, 1, 6)`` zeros unless ``record``).
    integrals : ndarray, shape (K, 2)
        Strain energy and the dead load's potential of every segment (scaled).
    ok : ndarray of bool, shape (K,)
    """
    K = y0.shape[0]
    ns = b.shape[0]
    nmax = aux.shape[1]
    y1 = np.empty((K, N_STATE))
    S_out = np.zeros((K, N_STATE, N_STATE))
    nodes = np.zeros((K, nmax + 1, N_STATE)) if record else np.zeros((1, 1, N_STATE))
    integrals = np.zeros((K, 2))
    ok = np.ones(K, dtype=np.bool_)
    kf = np.empty((ns, N_STATE))
    ke = np.empty((ns, 2))
    ks = np.empty((ns, N_STATE, N_STATE))
    Y = np.empty(N_STATE)
    SS = np.empty((N_STATE, N_STATE))
    f = np.empty(N_STATE)
    J = np.zeros((N_STATE, N_STATE))
    el = np.empty(3)
    damped = damp.shape[0] > 0
    keep = stages.shape[0] > 0
    tracked = track.shape[0] > 0
    pcol = par.shape[1] > 7
    y = np.empty(N_STATE)
    S = np.empty((N_STATE, N_STATE))
    for k in range(K):
        ell = par[k, 0]
        flex = par[k, 1]
        ca = par[k, 5]
        cg = par[k, 6]
        ct = ell * inert[k, 0]
        cr = ell * inert[k, 1]
        n = nsteps[k]
        hstep = par[k, 4] / n
        pr = par[k, 7] if pcol else 0.0
        for i in range(N_STATE):
            y[i] = y0[k, i]
            for j in range(N_STATE):
                S[i, j] = 1.0 if i == j else 0.0
        _node_inertia(y, S, y0[k], ct * wnode[k, 0], cr * wnode[k, 0], alpha, beta[k, 0], body[k], sens)
        if record:
            for i in range(N_STATE):
                nodes[k, 0, i] = y[i]
        for j in range(n):
            for st in range(ns):
                for i in range(N_STATE):
                    acc = y[i]
                    for q in range(st):
                        acc += hstep * A[st, q] * kf[q, i]
                    Y[i] = acc
                if damped:
                    om, on, ov = damp[k, j, st, 0], damp[k, j, st, 1], damp[k, j, st, 2]
                else:
                    om = on = ov = 0.0
                en, pot = _rhs(Y[0], Y[1], Y[2], Y[3], Y[4], Y[5], aux[k, j, st, 0], flex * aux[k, j, st, 1], ell,
                               ca, cg, pload[k, j, st, 0], pload[k, j, st, 1], pr, qf, om, on, ov, el, f, J, sens)
                if keep:
                    for q in range(3):
                        stages[k, j, st, q] = el[q]
                if tracked:
                    track[k, j, st, 0] = Y[2]
                    track[k, j, st, 1] = Y[3]
                    track[k, j, st, 2] = f[2]
                    track[k, j, st, 3] = f[3]
                ke[st, 0] = en
                ke[st, 1] = pot
                for i in range(N_STATE):
                    kf[st, i] = f[i]
                if sens:
                    for i in range(N_STATE):
                        for c_ in range(N_STATE):
                            acc = S[i, c_]
                            for q in range(st):
                                acc += hstep * A[st, q] * ks[q, i, c_]
                            SS[i, c_] = acc
                    for i in range(N_STATE):
                        for c_ in range(N_STATE):
                            acc = 0.0
                            for r in range(N_STATE):
                                acc += J[i, r] * SS[r, c_]
                            ks[st, i, c_] = acc
            for i in range(N_STATE):
                acc = 0.0
                for st in range(ns):
                    acc += b[st] * kf[st, i]
                y[i] += hstep * acc
                if sens:
                    for c_ in range(N_STATE):
                        acc2 = 0.0
                        for st in range(ns):
                            acc2 += b[st] * ks[st, i, c_]
                        S[i, c_] += hstep * acc2
            for q in range(2):
                acc = 0.0
                for st in range(ns):
                    acc += b[st] * ke[st, q]
                integrals[k, q] += hstep * acc
            _node_inertia(y, S, y0[k], ct * wnode[k, j + 1], cr * wnode[k, j + 1], alpha, beta[k, j + 1], body[k],
                          sens)
            if record:
                for i in range(N_STATE):
                    nodes[k, j + 1, i] = y[i]
        for i in range(N_STATE):
            y1[k, i] = y[i]
            if not math.isfinite(y[i]):
                ok[k] = False
            if sens:
                for c_ in range(N_STATE):
                    S_out[k, i, c_] = S[i, c_]
                    if not math.isfinite(S[i, c_]):
                        ok[k] = False
    return y1, S_out, nodes, integrals, ok


@njit(cache=True, nogil=True)
def energy_sums(wt: np.ndarray, wr: np.ndarray, vel: np.ndarray, integrals: np.ndarray
                ) -> tuple[float, float, float, float, float]:  # pragma: no cover - compiled
    """The links' kinetic energies ``sum wt v_x^2``, ``sum wt v_y^2``, ``sum wr omega^2`` over the nodes (``wt``,
    ``wr`` (K, nmax + 1): half the nodes' masses and rotary inertias, ``vel`` (K, nmax + 1, 3)) and the sums of
    the segments' strain energy and dead-load potential (``integrals`` (K, 2)), scaled."""
    kx = ky = kr = 0.0
    for k in range(wt.shape[0]):
        for j in range(wt.shape[1]):
            kx += wt[k, j] * vel[k, j, 0] * vel[k, j, 0]
            ky += wt[k, j] * vel[k, j, 1] * vel[k, j, 1]
            kr += wr[k, j] * vel[k, j, 2] * vel[k, j, 2]
    strain = 0.0
    potential = 0.0
    for k in range(integrals.shape[0]):
        strain += integrals[k, 0]
        potential += integrals[k, 1]
    return kx, ky, kr, strain, potential
