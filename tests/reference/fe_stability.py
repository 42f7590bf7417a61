r"""Independent stability check of a cmech equilibrium with the corotational FE of
:mod:`reference.corotational_fe` (reference for ``Result.stability``).

What is computed
----------------
The FE's potential energy is

.. math::  \Pi(u) = \sum_e \Big[\tfrac{EI}{\ell_0}\big(2\bar\theta_1^2 + 2\bar\theta_1\bar\theta_2
           + 2\bar\theta_2^2\big) + \lambda_e\,u_{\ell,e} + \tfrac{EA}{2\ell_0}u_{\ell,e}^2\Big]
           - f_{ext}\cdot u ,

the bending energy of the elements plus the augmented-Lagrangian inextensibility term
(multiplier :math:`\lambda`, penalty :math:`EA`), with dead loads.  Its gradient is the
element force :math:`f = B^T(N, M_1, M_2)`, :math:`N = \lambda + EA\,u_\ell/\ell_0`, and its
Hessian is exactly the corotational tangent

.. math::  K_t = B^T D B + \frac{N}{\ell} z z^T + \frac{M_1+M_2}{\ell^2}(r z^T + z r^T)

(``D`` includes :math:`EA/\ell_0` on the chord direction ``r``).  With the linear constraints
eliminated, :math:`u = u_p + T q` (prescribed values held), the reduced Hessian is
:math:`T^T K_t T`; its negative eigenvalues are what this module counts.

Does the augmented Lagrangian change the count?  No (for a large enough penalty).  At the
converged solve the chord strain vanishes (Uzawa updates until :math:`|u_\ell/\ell_0| < 10^{-13}`),
so :math:`N = \lambda` and :math:`K_t = H_L + A^T\,\mathrm{diag}(EA/\ell_0)\,A` with :math:`H_L` the
Hessian of the Lagrangian of the *inextensible* discrete problem (bending Hessian, plus
:math:`\lambda_e` times the chord-length curvature :math:`zz^T/\ell`: that is the geometric
stiffness, it carries the compression) and :math:`A` the rows :math:`r_e^T` of the linearized
chord lengths.  The penalty term is positive semi-definite and vanishes exactly on the tangent
space :math:`A\,T\,q = 0` of the inextensibility constraints, so

* it cannot *hide* a negative mode of the constrained problem: on that tangent space both
  quadratic forms agree, and by min-max :math:`T^T K_t T` has at least as many negative
  eigenvalues as :math:`H_L` restricted to it (the Morse index cmech reports);
* it cannot *add* one once :math:`EA` is large (Finsler / Debreu: for :math:`EA \to \infty` the
  inertia of :math:`T^T K_t T` is that of the restricted :math:`H_L` plus ``rank A`` large
  positive eigenvalues).  The default :math:`EA = 10^5 EI/L^2` is far above the geometric
  stiffness; on the bistable arch's path the count does not move for ``ea_factor`` 1e3 or 1e7.

The penalty does shift the *values*: :math:`T^T K_t T` is the Hessian of an extensible rod, whose
eigenvalues differ from the inextensible ones by a relative :math:`O(|N|/EA)` (about 7e-4 deep on
the bistable arch's path, :math:`|N| \sim 10^3`, :math:`EA \approx 4\cdot10^5`).  So the number in
cmech's metric (below) is computed on the exact tangent space instead.

A second number in cmech's metric
---------------------------------
cmech's ``lowest_eigenvalue`` is :math:`\min\,\delta^2\Pi / \int\delta\psi^2\,ds`.  The FE analogue:
restrict the translations to the inextensible directions, :math:`t = W s` with
:math:`A\,T\,W = 0` (the chord rows have no rotation part), condense them out of
:math:`T^T H_L T` (their block :math:`W^T H_{tt} W` is positive definite on a fine mesh, bending
dominates, :math:`12EI/\ell^3 \gg |N|/\ell`), which by Haynsworth's inertia additivity keeps the
negative count, and solve :math:`K_c x = \mu\,M x` with ``M`` the linear-interpolation mass of
the nodal rotations (:math:`\int\delta\theta^2 ds`).  :math:`\mu_1` converges to cmech's lowest
eigenvalue at :math:`O(h^2)` (``lowest_rotation_metric``; the same condensation of the penalized
:math:`T^T K_t T` is ``lowest_penalty_metric``).

Same branch
-----------
A load-stepping FE never finds an unstable equilibrium.  So the FE starts from cmech's
equilibrium itself: node positions and rotations interpolated (cubic splines along ``u``) from
``result.links[i].samples`` (``x``, ``y``, ``theta``), the multipliers :math:`\lambda_e` from the
axial force ``N`` at the element midpoints, and Newton (with Uzawa updates of
:math:`\lambda`) runs at the full load from there.  The check reports how far the FE
equilibrium is from cmech's (``max_distance``, at the nodes) and its own residual.

Geometry: straight links via :func:`reference.corotational_fe.from_spec`; curved links
(``arc``, ``fourier``, ``poly``, ``expr`` shapes, ``eta_frame`` ``global`` or ``chord``) as
polygons of chords inscribed in the undeformed centre line ``z(u) = z_0 + L \int_0^u e^{i\eta}``,
computed here from the spec (stress-free initial kinks, since the rotation DOFs are
increments).  Units: the spec's own (the result's samples are in the same units).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline
from scipy.sparse.linalg import spsolve

from .corotational_fe import FEModel, _assemble, _constraint_basis, element_forces, from_spec

__all__ = ["FEStability", "fe_model", "fe_negative_modes", "fe_stability"]

NEGATIVE_RTOL = 1e-7    # as cmech: mu below -NEGATIVE_RTOL * max(EI / L^2) counts as negative ...
ROUNDOFF_ULPS = 64.0    # ... and an eigenvalue of T^T K T must also exceed this many eps * max|eig| (its
#                         round-off: max|eig| is the penalty's EA / l0, ~1e5 n_e times the bending scale)


# --------------------------------------------------------------------------- undeformed geometry
_FORMULA_NAMES = {name: getattr(np, name) for name in ("sin", "cos", "tan", "exp", "log", "sqrt", "sinh", "cosh",
                                                         "tanh", "arctan", "abs")}
_FORMULA_NAMES.update(pi=np.pi, e=np.e, atan=np.arctan)


def _eta_rel(shape: dict[str, Any]) -> Any:
    """The relative initial angle ``eta_rel(u)`` of a link shape (vectorized callable)."""
    kind = shape.get("type", "straight")
    if kind == "straight":
        return lambda u: np.zeros_like(u)
    if kind == "arc":
        rho = float(shape["sweep"])
        return lambda u: rho * (u - 0.5)
    if kind == "fourier":
        c = np.asarray(shape["sine"], dtype=float)
        k = 2.0 * np.pi * np.arange(1, len(c) + 1)
        return lambda u: np.sin(np.multiply.outer(u, k)) @ c
    if kind == "poly":
        a = np.asarray(shape["coeffs"], dtype=float)
        return lambda u: np.polynomial.polynomial.polyval(u, a)
    if kind == "expr":
        code = compile(shape["eta"].replace("^", "**"), "<eta>", "eval")
        for name in code.co_names:
            if name not in _FORMULA_NAMES and name != "u":
                raise NotImplementedError(f"formula name {name!r}")

        def eta(u: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.broadcast_to(eval(code, {"__builtins__": {}}, {**_FORMULA_NAMES, "u": u}), np.shape(u))

        return eta
    raise NotImplementedError(f"shape {kind!r}")


def _centre_line(eta: Any, length: float, start: complex, u: NDArray[np.float64]) -> NDArray[np.complex128]:
    """``start + L int_0^u exp(i eta)`` at increasing ``u`` (Gauss-Legendre, 16 points per interval)."""
    x, w = np.polynomial.legendre.leggauss(16)
    edges = np.concatenate([[0.0], u])
    a, b = edges[:-1, None], edges[1:, None]
    nodes = 0.5 * (a + b) + 0.5 * (b - a) * x[None, :]
    seg = np.sum(0.5 * (b - a) * w[None, :] * np.exp(1j * eta(nodes)), axis=1)
    return start + length * np.cumsum(seg)


@dataclass
class _Link:
    """FE nodes of one link: global node indices, rotation DOFs, ``u`` and the undeformed angle."""

    nodes: NDArray[np.int64]
    rot: NDArray[np.int64]
    u: NDArray[np.float64]
    eta0: NDArray[np.float64]  # undeformed tangent angle at the nodes
    elements: slice


def fe_model(spec: dict[str, Any], elements_per_link: int = 32, *, ea_factor: float = 1e5
             ) -> tuple[FEModel, list[_Link]]:
    """The FE model of a spec and its per-link node maps.

    Straight links are meshed by :func:`reference.corotational_fe.from_spec`; the interior nodes of
    a curved link are then moved onto its undeformed centre line at ``u = k / n`` (an inscribed
    polygon: the rotation DOFs are increments, so its kinks are stress-free).  ``EA`` follows
    ``from_spec`` (``ea_factor * EI / chord**2``, only the augmentation penalty).

    Returns
    -------
    FEModel, list of _Link
        The model (spec units) and, per spec link, its nodes, rotation DOFs, ``u`` and undeformed
        tangent angle at the nodes, and its element slice.
    """
    n = int(elements_per_link)
    straight = copy.deepcopy(spec)
    jxy = {j["id"]: complex(float(j["x"]), float(j["y"])) for j in spec["joints"]}
    geo = []
    for lk, orig in zip(straight["links"], spec["links"], strict=True):
        shape = lk.pop("shape", None) or {"type": "straight"}
        given = lk.pop("length", None)
        frame = lk.pop("eta_frame", None) or "chord"
        za, zb = jxy[lk["start"]], jxy[lk["end"]]
        eta_rel = _eta_rel(shape)
        chord = math.atan2((zb - za).imag, (zb - za).real)
        if shape.get("type", "straight") == "straight":
            phi0, length = chord, abs(zb - za)
        else:
            probe = _centre_line(eta_rel, 1.0, 0.0, np.array([1.0]))[0]  # z(1) - z(0) of a unit length
            if frame not in ("global", "chord"):
                raise NotImplementedError(f"link {orig['id']}: eta_frame {frame!r}")
            phi0 = 0.0 if frame == "global" else chord - math.atan2(probe.imag, probe.real)
            length = float(given) if given is not None else abs(zb - za) / abs(probe)
        geo.append((eta_rel, phi0, length, za, zb))
    model = from_spec(straight, n, ea_factor=ea_factor)
    nj = len(spec["joints"])
    jidx = {j["id"]: k for k, j in enumerate(spec["joints"])}
    u = np.arange(n + 1) / n
    links = []
    for k, (lk, (eta_rel, phi0, length, za, zb)) in enumerate(zip(spec["links"], geo, strict=True)):
        nodes = np.array([jidx[lk["start"]], *range(nj + k * (n - 1), nj + (k + 1) * (n - 1)), jidx[lk["end"]]])
        els = slice(k * n, (k + 1) * n)
        assert np.array_equal(model.conn[els, 0], nodes[:-1]) and np.array_equal(model.conn[els, 1], nodes[1:])
        rot = np.concatenate([model.rot[els, 0], model.rot[els][-1:, 1]])
        z = _centre_line(lambda s, f=eta_rel, p=phi0: p + f(s), length, za, u[1:])
        if abs(z[-1] - zb) > 1e-9 * length:
            raise ValueError(f"link {lk['id']}: the shape does not close ({abs(z[-1] - zb):.3g})")
        model.X[nodes[1:-1]] = np.column_stack([z[:-1].real, z[:-1].imag])
        eta0 = phi0 + eta_rel(u)
        links.append(_Link(nodes, rot, u, eta0, els))
    return model, links


# --------------------------------------------------------------------------- the check
@dataclass
class FEStability:
    """FE stability of an equilibrium.

    Attributes
    ----------
    negative_modes : int
        Negative eigenvalues of ``T^T K_t T``.
    lowest : float
        Its lowest eigenvalue (mixed DOF metric: translations and rotations).
    lowest_rotation_metric : float
        Lowest ``mu`` of the condensed inextensible problem ``K_c x = mu M x`` (force units,
        cmech's metric); ``nan`` when the translational block is not positive definite.
    condensed_negative_modes : int or None
        Negative ``mu`` of that problem (below ``-NEGATIVE_RTOL max(EI/L^2)``, as cmech counts);
        None when it is not formed.
    max_distance : float
        Largest distance between FE nodes and cmech's centre line at the same ``u``.
    residual : float
        ``max |T^T (f_int - f_ext)|`` at the FE equilibrium, relative to the largest applied or
        internal nodal force (at least ``max(EI / L^2) * size``).
    max_strain : float
        Largest chord strain left by the augmented Lagrangian.
    newton_iterations : int
    converged : bool
    spectrum : ndarray
        The lowest ``mu`` of the condensed inextensible problem (up to 12; empty when it is not formed).
    size : float
        The model size (largest extent of the undeformed nodes), the scale of ``max_distance``.
    lowest_penalty_metric : float
        As ``lowest_rotation_metric``, condensing the penalized ``T^T K_t T`` (biased by O(|N|/EA)).
    penalty_condensed_negative_modes : int or None
        Its negative count.
    """

    negative_modes: int
    lowest: float
    lowest_rotation_metric: float
    condensed_negative_modes: int | None
    max_distance: float
    residual: float
    max_strain: float
    newton_iterations: int
    converged: bool
    spectrum: NDArray[np.float64]
    size: float
    lowest_penalty_metric: float
    penalty_condensed_negative_modes: int | None


def _samples(result: Any, i: int) -> dict[str, NDArray[np.float64]]:
    s = result.links[i].samples
    return {key: np.asarray(getattr(s, key), dtype=float) for key in ("u", "x", "y", "theta", "N")}


def _initial_state(model: FEModel, links: list[_Link], result: Any
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """FE DOFs, multipliers and target node positions from cmech's samples."""
    u = np.zeros(model.ndof)
    lam = np.zeros(model.conn.shape[0])
    target = np.full(model.X.shape, np.nan)
    for i, ln in enumerate(links):
        s = _samples(result, i)
        ub, idx = np.unique(s["u"], return_index=True)
        x = CubicSpline(ub, s["x"][idx])(ln.u)
        y = CubicSpline(ub, s["y"][idx])(ln.u)
        th = CubicSpline(ub, np.unwrap(s["theta"][idx]))(ln.u)
        target[ln.nodes] = np.column_stack([x, y])
        u[2 * ln.nodes] = x - model.X[ln.nodes, 0]
        u[2 * ln.nodes + 1] = y - model.X[ln.nodes, 1]
        dth = th - ln.eta0
        u[ln.rot] = np.arctan2(np.sin(dth), np.cos(dth))
        umid = 0.5 * (ln.u[1:] + ln.u[:-1])
        lam[ln.elements] = np.interp(umid, ub, s["N"][idx])
    return u, lam, target


def fe_stability(spec: dict[str, Any], result: Any, elements_per_link: int = 32, *, ea_factor: float = 1e5,
                 max_newton: int = 30, tol: float = 1e-12) -> FEStability:
    """The FE stability of cmech's equilibrium ``result`` of ``spec`` (loads at their full value).

    Parameters
    ----------
    spec : dict
        The spec ``result`` solved, with the load values of that solve.
    result : solver.Result
        cmech's converged equilibrium (its link samples give the FE's start).
    elements_per_link : int
        FE mesh.
    ea_factor : float
        Augmented-Lagrangian penalty ``EA = ea_factor * EI / L^2`` (see the module docstring).
    max_newton, tol : int, float
        Newton iterations per Uzawa round and the step tolerance relative to the model size.
    """
    model, links = fe_model(spec, elements_per_link, ea_factor=ea_factor)
    d0 = model.X[model.conn[:, 1]] - model.X[model.conn[:, 0]]
    l0 = np.hypot(d0[:, 0], d0[:, 1])
    scale = max(float(lk["EI"]) / float(np.sum(l0[ln.elements])) ** 2  # the bending stiffness scale max EI / L^2
                for lk, ln in zip(spec["links"], links, strict=True) if not lk.get("rigid", False))
    Ts, up = _constraint_basis(model)
    Tst = Ts.T.tocsc()
    u0, lam, target = _initial_state(model, links, result)
    q, *_ = np.linalg.lstsq(Ts.toarray(), u0 - up, rcond=None)
    size = float(np.ptp(model.X, axis=0).max()) or 1.0
    iters, converged = 0, False
    for _ in range(20):  # Uzawa rounds, each a Newton solve with lam fixed
        ok = False
        for _ in range(max_newton):
            f, K, _ = _assemble(model, up + Ts @ q, lam)
            dq = spsolve((Tst @ K @ Ts).tocsc(), -(Tst @ (f - model.f_ext)))
            iters += 1
            if not np.all(np.isfinite(dq)):
                break
            q += dq
            if np.abs(dq).max() < tol * size:
                ok = True
                break
        if not ok:
            break
        strain = element_forces(model, up + Ts @ q, lam, with_tangent=False)[2]
        if np.abs(strain).max() < 1e-13:
            converged = True
            break
        lam = lam + model.EA * strain
    u = up + Ts @ q
    T = Ts.toarray()
    f, K_sp, strain = _assemble(model, u, lam)
    scale_f = max(float(np.abs(model.f_ext).max()), float(np.abs(f).max()), scale * size)
    residual = float(np.abs(T.T @ (f - model.f_ext)).max()) / scale_f
    pos = model.X + u[: 2 * model.X.shape[0]].reshape(-1, 2)
    ok_rows = ~np.isnan(target[:, 0])
    max_distance = float(np.hypot(*(pos[ok_rows] - target[ok_rows]).T).max())
    Kr = T.T @ K_sp.toarray() @ T
    Kr = 0.5 * (Kr + Kr.T)
    w = np.linalg.eigvalsh(Kr)
    # a bending mode's eigenvalue of T^T K T is about mu * l0 (the rotations' metric per node)
    tau = max(NEGATIVE_RTOL * scale * float(l0.min()), ROUNDOFF_ULPS * np.finfo(float).eps * float(np.abs(w).max()))
    neg = int(np.count_nonzero(w < -tau))
    # the penalty part EA / l0 r r^T of K_t and the linearized chord lengths r^T (rows of A)
    ed = model.edofs()
    d = (model.X[model.conn[:, 1]] + u[ed[:, 3:5]]) - (model.X[model.conn[:, 0]] + u[ed[:, 0:2]])
    c, s_ = (d / np.hypot(d[:, 0], d[:, 1])[:, None]).T
    zero = np.zeros_like(c)
    r = np.stack([-c, -s_, zero, c, s_, zero], 1)
    A = np.zeros((model.conn.shape[0], model.ndof))
    np.add.at(A, (np.arange(model.conn.shape[0])[:, None], ed), r)
    Kpen = A.T @ ((model.EA / l0)[:, None] * A)
    # rotation metric int dtheta^2 ds (linear interpolation of the nodal rotations)
    n_trans = 2 * model.X.shape[0]
    is_rot = np.abs(T[:n_trans]).max(axis=0) == 0.0
    assert np.all(np.abs(T[n_trans:, ~is_rot]).max(axis=0, initial=0.0) == 0.0), "mixed constraint column"
    Mfull = np.zeros((model.ndof, model.ndof))
    for e in range(model.conn.shape[0]):
        a, b = model.rot[e]
        Mfull[np.ix_([a, b], [a, b])] += l0[e] / 6.0 * np.array([[2.0, 1.0], [1.0, 2.0]])
    Tr = T[:, is_rot]
    Mr = Tr.T @ Mfull @ Tr
    # the inextensible problem: Hessian of the Lagrangian (no penalty) on the translations with
    # A T dq = 0 (chord rows have no rotation part), W a basis of that null space
    KL = Kr - T.T @ Kpen @ T
    At = (A @ T)[:, ~is_rot]
    _, sv, vt = np.linalg.svd(At)
    rank = int(np.count_nonzero(sv > 1e-10 * sv.max())) if sv.size else 0
    W = vt[rank:].T
    spectrum = _condensed(KL, is_rot, Mr, W)
    spectrum_pen = _condensed(Kr, is_rot, Mr, None)
    mu = float(spectrum[0]) if spectrum.size else math.nan
    cneg = int(np.count_nonzero(spectrum < -NEGATIVE_RTOL * scale)) if spectrum.size else None
    return FEStability(neg, float(w[0]), mu, cneg, max_distance, residual, float(np.abs(strain).max()), iters,
                       converged, spectrum[:12], size,
                       float(spectrum_pen[0]) if spectrum_pen.size else math.nan,
                       int(np.count_nonzero(spectrum_pen < -NEGATIVE_RTOL * scale)) if spectrum_pen.size else None)


def _condensed(K: NDArray[np.float64], is_rot: NDArray[np.bool_], Mr: NDArray[np.float64],
               W: NDArray[np.float64] | None) -> NDArray[np.float64]:
    """Eigenvalues ``mu`` of ``K_c x = mu Mr x``, ``K_c`` the Schur complement of the translations
    (restricted to ``t = W s`` when ``W`` is given) in ``K``; empty when the translational block is
    not positive definite (then the condensation would not keep the inertia)."""
    Krr, Krt, Ktt = K[np.ix_(is_rot, is_rot)], K[np.ix_(is_rot, ~is_rot)], K[np.ix_(~is_rot, ~is_rot)]
    if W is not None:
        Krt, Ktt = Krt @ W, W.T @ Ktt @ W
    try:
        Lt = np.linalg.cholesky(0.5 * (Ktt + Ktt.T))
    except np.linalg.LinAlgError:
        return np.zeros(0)
    Y = np.linalg.solve(Lt, Krt.T)
    Kc = Krr - Y.T @ Y
    Li = np.linalg.inv(np.linalg.cholesky(Mr))
    G = Li @ Kc @ Li.T
    return np.linalg.eigvalsh(0.5 * (G + G.T))


def fe_negative_modes(spec: dict[str, Any], result: Any, elements_per_link: int = 32) -> tuple[int, float]:
    """Negative eigenvalues of the FE's reduced tangent ``T^T K_t T`` at cmech's equilibrium
    ``result`` of ``spec`` and its lowest eigenvalue (see :func:`fe_stability`; raises
    ``AssertionError`` when the FE's Newton iteration does not converge next to cmech's shape,
    within ``1e-3`` of the model size)."""
    st = fe_stability(spec, result, elements_per_link)
    assert st.converged, f"FE Newton did not converge from cmech's equilibrium ({st})"
    assert st.max_distance < 1e-3 * st.size, f"FE equilibrium left cmech's: {st.max_distance:.3g} ({st})"
    return st.negative_modes, st.lowest
