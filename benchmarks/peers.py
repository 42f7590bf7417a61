"""Peer solvers for the benchmarks, sharing no mechanics code with the cmech solver:

- the same boundary value problems posed to ``scipy.integrate.solve_bvp`` (collocation, with analytic
  Jacobians where written, so the peer runs at its best): cantilever, six-bar, curved cantilever (arc),
  planar spring;
- the finite-difference scheme of thesis Ch. 2.5.1 (``fdm_cantilever``);
- OpenSees (optional extra ``.[peers]``, imported lazily): any cmech spec with straight or curved links,
  clamped or pinned joints, fixed or axis-aligned slider grounds and force/moment loads (``opensees_solve``).

Only ``solver.parse_formula`` is borrowed, to read an ``eta`` formula of a spec."""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_bvp


def cantilever_bvp(k: float, alpha: float, tol: float, nodes: int = 11, max_nodes: int = 200000):
    """Unit cantilever (L = EI = 1) with tip force k at angle alpha.

    State ``(psi, m, x, y)``: ``psi' = m``, ``m' = h sin psi - v cos psi``,
    ``x' = cos psi``, ``y' = sin psi``; ``psi(0) = x(0) = y(0) = 0``, ``m(1) = 0``.

    Returns
    -------
    (x_tip, y_tip, psi_tip), scipy result
    """
    h, v = k * math.cos(alpha), k * math.sin(alpha)

    def f(u, y):
        psi, m = y[0], y[1]
        return np.vstack([m, h * np.sin(psi) - v * np.cos(psi), np.cos(psi), np.sin(psi)])

    def jac(u, y):
        psi = y[0]
        J = np.zeros((4, 4, y.shape[1]))
        J[0, 1] = 1.0
        J[1, 0] = h * np.cos(psi) + v * np.sin(psi)
        J[2, 0] = -np.sin(psi)
        J[3, 0] = np.cos(psi)
        return J

    def bc(ya, yb):
        return np.array([ya[0], ya[2], ya[3], yb[1]])

    def bc_jac(ya, yb):
        A = np.zeros((4, 4))
        B = np.zeros((4, 4))
        A[0, 0] = A[1, 2] = A[2, 3] = 1.0
        B[3, 1] = 1.0
        return A, B

    u = np.linspace(0.0, 1.0, nodes)
    y0 = np.zeros((4, nodes))
    y0[2] = u
    res = solve_bvp(f, bc, u, y0, fun_jac=jac, bc_jac=bc_jac, tol=tol, max_nodes=max_nodes)
    return (res.y[2, -1], res.y[3, -1], res.y[0, -1]), res


def sixbar_bvp(Fy: float, tol: float, nodes: int = 11, max_nodes: int = 200000):
    """Thesis Ch. 5 Example 2 as one 20-state BVP with 10 unknown parameters
    ``(h_i, v_i)`` and the 30 conditions of Table 5.3 (EI = 0.3, all clamped).

    Returns
    -------
    J4 vertical displacement, scipy result
    """
    EI = 0.3
    c = 0.68 * math.cos(math.pi / 6)
    J = {"J1": (-(c - 0.5), 0.06), "J2": (-c, 0.06), "J3": (0.0, 0.4), "J4": (c, 0.06), "J5": (0.0, 0.0),
         "J6": (c - 0.5, 0.06)}
    links = [("J1", "J2"), ("J2", "J3"), ("J5", "J3"), ("J4", "J3"), ("J6", "J4")]
    L = [math.dist(J[a], J[b]) for a, b in links]
    ang = [math.atan2(J[b][1] - J[a][1], J[b][0] - J[a][0]) for a, b in links]

    def f(u, y, p):
        out = np.empty_like(y)
        for i in range(5):
            psi, m = y[4 * i], y[4 * i + 1]
            h, v = p[2 * i], p[2 * i + 1]
            out[4 * i] = L[i] * m / EI
            out[4 * i + 1] = L[i] * (h * np.sin(psi) - v * np.cos(psi))
            out[4 * i + 2] = L[i] * np.cos(psi)
            out[4 * i + 3] = L[i] * np.sin(psi)
        return out

    def bc(ya, yb, p):
        s = lambda i, e: (ya if e == 0 else yb)[4 * i]  # noqa: E731
        m = lambda i, e: (ya if e == 0 else yb)[4 * i + 1]  # noqa: E731
        x = lambda i, e: (ya if e == 0 else yb)[4 * i + 2]  # noqa: E731
        y = lambda i, e: (ya if e == 0 else yb)[4 * i + 3]  # noqa: E731
        h = lambda i: p[2 * i]  # noqa: E731
        v = lambda i: p[2 * i + 1]  # noqa: E731
        return np.array([
            x(0, 0) - J["J1"][0], y(0, 0) - J["J1"][1], s(0, 0) - ang[0],
            h(0) - h(1), v(0) - v(1) - Fy, x(0, 1) - x(1, 0), y(0, 1) - y(1, 0),
            s(0, 1) - s(1, 0) - (ang[0] - ang[1]), m(0, 1) - m(1, 0),
            h(1) + h(2) + h(3), v(1) + v(2) + v(3), x(1, 1) - x(2, 1), y(1, 1) - y(2, 1),
            x(2, 1) - x(3, 1), y(2, 1) - y(3, 1), s(1, 1) - s(2, 1) - (ang[1] - ang[2]),
            s(2, 1) - s(3, 1) - (ang[2] - ang[3]), m(1, 1) + m(2, 1) + m(3, 1),
            -h(3) + h(4), -v(3) + v(4), x(3, 0) - x(4, 1), y(3, 0) - y(4, 1),
            s(3, 0) - s(4, 1) - (ang[3] - ang[4]), -m(3, 0) + m(4, 1),
            x(2, 0) - J["J5"][0], y(2, 0) - J["J5"][1], s(2, 0) - ang[2],
            x(4, 0) - J["J6"][0], y(4, 0) - J["J6"][1], s(4, 0) - ang[4],
        ])

    u = np.linspace(0.0, 1.0, nodes)
    y0 = np.zeros((20, nodes))
    for i, (a, b) in enumerate(links):
        y0[4 * i] = ang[i]
        y0[4 * i + 2] = J[a][0] + u * (J[b][0] - J[a][0])
        y0[4 * i + 3] = J[a][1] + u * (J[b][1] - J[a][1])
    res = solve_bvp(f, bc, u, y0, p=np.zeros(10), tol=tol, max_nodes=max_nodes)
    return res.y[4 * 4 + 3, -1] - J["J4"][1], res


# --------------------------------------------------------------------------- curved single links (solve_bvp)
def curved_cantilever_bvp(fx: float, fy: float, M: float, curvature: float, tol: float, psi0: float = 0.0,
                          nodes: int = 11, max_nodes: int = 200000):
    """Unit cantilever (L = EI = 1) with constant initial curvature ``eta' = curvature`` (an arc of sweep
    ``curvature``), clamped at the origin at angle ``psi0``, tip force ``(fx, fy)`` and tip moment ``M``.

    State ``(psi, m, x, y)``: ``psi' = curvature + m``, ``m' = fx sin psi - fy cos psi``, ``x' = cos psi``,
    ``y' = sin psi``; ``psi(0) = psi0``, ``x(0) = y(0) = 0``, ``m(1) = M``.  The guess is the undeformed arc.

    Returns
    -------
    (x_tip, y_tip, psi_tip), scipy result
    """

    def f(u, y):
        psi, m = y[0], y[1]
        return np.vstack([curvature + m, fx * np.sin(psi) - fy * np.cos(psi), np.cos(psi), np.sin(psi)])

    def jac(u, y):
        psi = y[0]
        J = np.zeros((4, 4, y.shape[1]))
        J[0, 1] = 1.0
        J[1, 0] = fx * np.cos(psi) + fy * np.sin(psi)
        J[2, 0] = -np.sin(psi)
        J[3, 0] = np.cos(psi)
        return J

    def bc(ya, yb):
        return np.array([ya[0] - psi0, ya[2], ya[3], yb[1] - M])

    u = np.linspace(0.0, 1.0, nodes)
    y0 = np.zeros((4, nodes))
    y0[0] = psi0 + curvature * u
    if abs(curvature) > 1e-12:
        y0[2] = (np.sin(y0[0]) - math.sin(psi0)) / curvature
        y0[3] = (math.cos(psi0) - np.cos(y0[0])) / curvature
    else:
        y0[2], y0[3] = u * math.cos(psi0), u * math.sin(psi0)
    res = solve_bvp(f, bc, u, y0, fun_jac=jac, tol=tol, max_nodes=max_nodes)
    return (res.y[2, -1], res.y[3, -1], res.y[0, -1]), res


def planar_spring_bvp(spec: dict, tol: float, nodes: int = 21, max_nodes: int = 200000):
    """Thesis Ch. 2 Example 4 (``examples/ch2_ex4_planar_spring.json``): one link O -> A with intrinsic
    angle ``eta(u)`` (global frame), O fixed and clamped, A a clamped slider along +x loaded by ``Fx``.

    Scaled by L and EI (``u in [0, 1]``): ``psi' = eta'(u) + L m / EI``, ``m' = L (h sin psi - v cos psi)``,
    ``x' = L cos psi``, ``y' = L sin psi``, with ``h = Fx`` and the slider reaction ``v`` an unknown
    parameter; conditions ``psi(0) = eta(0)``, ``x(0) = y(0) = 0``, ``y(1) = 0``, ``psi(1) = eta(1)``.

    Returns
    -------
    A dx (spec length unit), scipy result
    """
    from solver import parse_formula

    link = spec["links"][0]
    eta = parse_formula(link["shape"]["eta"])
    deta = eta.derivative
    L, EI = float(link["length"]), float(link["EI"])
    h = sum(float(ld.get("Fx", 0.0)) for ld in spec["loads"])
    xa = next(float(j["x"]) for j in spec["joints"] if j["id"] == link["end"])
    e0, e1 = float(eta(np.array([0.0]))[0]), float(eta(np.array([1.0]))[0])

    def f(u, y, p):
        psi, m = y[0], y[1]
        return np.vstack([deta(u) + L * m / EI, L * (h * np.sin(psi) - p[0] * np.cos(psi)), L * np.cos(psi),
                          L * np.sin(psi)])

    def bc(ya, yb, p):
        return np.array([ya[0] - e0, ya[2], ya[3], yb[3], yb[0] - e1])

    u = np.linspace(0.0, 1.0, nodes)
    y0 = np.zeros((4, nodes))
    y0[0] = eta(u)
    z = np.concatenate([[0.0], np.cumsum(0.5 * (np.exp(1j * y0[0][1:]) + np.exp(1j * y0[0][:-1])) * np.diff(u))]) * L
    y0[2], y0[3] = z.real, z.imag
    res = solve_bvp(f, bc, u, y0, p=np.zeros(1), tol=tol, max_nodes=max_nodes)
    return res.y[2, -1] - xa, res


# --------------------------------------------------------------------------- finite differences (Ch. 2.5.1)
def fdm_cantilever(fx: float, fy: float, M: float, intervals: int, *, curvature: float = 0.0, psi0: float = 0.0,
                   steps: int | None = None, max_iter: int = 50, tol: float = 1e-13):
    """Finite-difference scheme of thesis Ch. 2.5.1 (after Yin et al. 2004) for the unit cantilever (L = EI = 1)
    with constant initial curvature ``curvature``, tip force ``(fx, fy)`` and tip moment ``M``.

    ``N = intervals`` equal intervals, unknown nodal angles ``psi_1 .. psi_N`` (``psi_0 = psi0``, the clamp);
    central differences for ``psi'' = fx sin psi - fy cos psi`` (``psi' = curvature + m``,
    ``m' = fx sin psi - fy cos psi``); the free end ``psi'(1) = curvature + M`` through a ghost node
    ``psi_{N+1} = psi_{N-1} + 2 h psi'(1)``; Newton with a tridiagonal solve (``scipy.linalg.solve_banded``)
    from the undeformed shape; the tip by the trapezoidal rule of ``(cos psi, sin psi)``.  Every part is
    O(h^2).  ``steps``: that many equal load steps, each a Newton solve from the last (1 = cold, Newton at full
    load from the undeformed shape); ``None``: 1, and a Newton failure is retried with 2, 4, .. 64 steps.  A
    Newton solve that converges on another root (branch) is not detected: it is the answer.

    Returns
    -------
    (x_tip, y_tip, psi_tip), dict(iterations, load_steps, success, message)
    """
    from scipy.linalg import solve_banded

    N = int(intervals)
    dx = 1.0 / N
    inv = 1.0 / dx**2
    u = np.linspace(0.0, 1.0, N + 1)
    total = 0

    def newton(t: float, psi: np.ndarray) -> np.ndarray | None:
        nonlocal total
        h, v, slope = t * fx, t * fy, curvature + t * M
        ab = np.zeros((3, N))
        for _ in range(max_iter):
            p = psi[1:]
            r = np.empty(N)
            r[:-1] = (psi[:-2] - 2.0 * p[:-1] + p[1:]) * inv
            r[-1] = (2.0 * psi[-2] - 2.0 * p[-1] + 2.0 * dx * slope) * inv
            r -= h * np.sin(p) - v * np.cos(p)
            ab[0, 1:] = inv                      # super-diagonal
            ab[1] = -2.0 * inv - (h * np.cos(p) + v * np.sin(p))
            ab[2, :-1] = inv                     # sub-diagonal
            ab[2, -2] = 2.0 * inv                # ghost node: row N couples twice to psi_{N-1}
            dp = solve_banded((1, 1), ab, -r)
            total += 1
            if not np.all(np.isfinite(dp)):
                return None
            psi = psi.copy()
            psi[1:] += dp
            if not np.abs(psi).max() < 1e3:      # diverged (or NaN)
                return None
            if np.abs(dp).max() < tol * (1.0 + np.abs(psi).max()):
                return psi
        return None

    start = psi0 + curvature * u
    psi: np.ndarray | None = None
    n_steps = steps or 1
    while True:
        psi = start
        for s in range(1, n_steps + 1):
            psi = newton(s / n_steps, psi)
            if psi is None:
                break
        if psi is not None or steps is not None or n_steps >= 64:
            break
        n_steps *= 2
    if psi is None:
        return (math.nan, math.nan, math.nan), {"iterations": total, "load_steps": n_steps, "success": False,
                                                "message": f"Newton did not converge with {n_steps} load step(s)"}
    w = np.full(N + 1, dx)
    w[0] = w[-1] = 0.5 * dx
    return (float(w @ np.cos(psi)), float(w @ np.sin(psi)), float(psi[-1])), {
        "iterations": total, "load_steps": n_steps, "success": True, "message": "converged"}


# --------------------------------------------------------------------------- undeformed link geometry
_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)


def _eta_rel(shape: dict):
    kind = shape.get("type", "straight")
    if kind == "straight":
        return lambda u: np.zeros_like(u)
    if kind == "arc":
        sweep = float(shape["sweep"])
        return lambda u: sweep * (u - 0.5)
    if kind == "poly":
        c = np.asarray(shape["coeffs"], dtype=float)
        return lambda u: np.polynomial.polynomial.polyval(u, c)
    if kind == "fourier":
        c = np.asarray(shape["sine"], dtype=float)
        k = 2.0 * np.pi * np.arange(1, len(c) + 1)
        return lambda u: np.sin(np.multiply.outer(u, k)) @ c
    if kind == "expr":
        from solver import parse_formula

        return parse_formula(shape["eta"])
    raise NotImplementedError(f"link shape {kind!r}")


def link_polyline(link: dict, start: tuple[float, float], end: tuple[float, float], n: int) -> np.ndarray:
    """``n + 1`` points (shape (n+1, 2)) at equal arc length along a link's undeformed centre line, from its
    start joint to its end joint: ``z(u) = z0 + L int_0^u exp(i (phi0 + eta(t))) dt`` by 8-point Gauss-Legendre
    per interval.  ``eta_frame: "chord"`` (default) turns the shape onto the chord and, without ``length``,
    takes the length that closes it; ``"global"`` keeps ``eta`` absolute.  The shape must close onto the end
    joint to 1e-6 of the chord."""
    eta = _eta_rel(link.get("shape") or {"type": "straight"})
    z0, z1 = complex(*start), complex(*end)
    edges = np.linspace(0.0, 1.0, n + 1)
    a, b = edges[:-1, None], edges[1:, None]
    nodes = a + 0.5 * (b - a) * (_GL_X[None, :] + 1.0)
    seg = np.sum(0.5 * (b - a) * _GL_W[None, :] * np.exp(1j * eta(nodes)), axis=1)
    integral = complex(seg.sum())
    frame = link.get("eta_frame", "chord")
    phi0 = 0.0 if frame == "global" else float(np.angle(z1 - z0) - np.angle(integral))
    length = float(link["length"]) if link.get("length") is not None else abs(z1 - z0) / abs(integral)
    z = z0 + length * np.exp(1j * phi0) * np.concatenate([[0.0], np.cumsum(seg)])
    if abs(z[-1] - z1) > 1e-6 * abs(z1 - z0):
        raise ValueError(f"link {link['id']}: shape does not close onto {link['end']} ({abs(z[-1] - z1):.3g} off)")
    z[-1] = z1
    return np.column_stack([z.real, z.imag])


def _link_ei(link: dict) -> float:
    if link.get("EI") is not None:
        return float(link["EI"])
    sec = link["section"]
    return float(sec["E"]) * float(sec["I"] if sec.get("I") is not None else sec["b"] * sec["h"] ** 3 / 12.0)


def polyline_spec(spec: dict, n: int) -> dict:
    """The spec with every link replaced by ``n`` straight links through new clamped joints on its undeformed
    centre line (``link_polyline``), EI from ``EI`` or ``section``, so that a straight-link beam code meshes
    curved links as polylines (``corotational_fe.from_spec(polyline_spec(spec, n), 1)``)."""
    out = {k: v for k, v in spec.items() if k not in ("joints", "links", "solver", "checks", "reference")}
    joints = [dict(j) for j in spec["joints"]]
    pos = {j["id"]: (float(j["x"]), float(j["y"])) for j in joints}
    links = []
    for lk in spec["links"]:
        pts = link_polyline(lk, pos[lk["start"]], pos[lk["end"]], n)
        ids = [lk["start"]] + [f"{lk['id']}_p{k}" for k in range(1, n)] + [lk["end"]]
        joints += [{"id": ids[k], "x": float(pts[k, 0]), "y": float(pts[k, 1])} for k in range(1, n)]
        base = {"rigid": True} if lk.get("rigid") else {"EI": _link_ei(lk)}
        links += [{"id": f"{lk['id']}_e{k}", "start": ids[k], "end": ids[k + 1], **base} for k in range(n)]
    out["joints"], out["links"] = joints, links
    return out


# --------------------------------------------------------------------------- OpenSees (optional extra "peers")
OPENSEES_EA = 1e10      # EA = OPENSEES_EA * EI / L_link^2: axial strain <= k * 1e-10 (inextensible elastica)
OPENSEES_RIGID = 1e6    # rigid links: EI = OPENSEES_RIGID * max compliant EI


class OpenSeesFailed(RuntimeError):
    """OpenSees is missing, cannot pose the spec, or its analysis did not converge (``iterations``: Newton
    iterations spent before giving up)."""

    iterations = 0


def opensees():
    """``openseespy.opensees``, imported on first use (optional extra ``.[peers]``)."""
    try:
        import openseespy.opensees as ops
    except Exception as exc:  # noqa: BLE001 - ImportError, or OSError from a missing libblas/liblapack
        msg = (f"openseespy not installed or not importable ({type(exc).__name__}: {exc}); pip install '.[peers]' "
               "(it needs libblas3 and liblapack3: make sysdeps)")
        raise OpenSeesFailed(msg) from None
    ops.logFile("/dev/null", "-noEcho")   # analyze failures are reported by OpenSeesFailed, not on stderr
    return ops


def opensees_available() -> bool:
    try:
        opensees()
    except OpenSeesFailed:
        return False
    return True


def _opensees_build(ops, spec: dict, n: int, steps: int, timoshenko: bool, ea_length: float | None = None) -> dict:
    """Pose ``spec`` to OpenSees (after ``wipe``); return the joint -> (node, has rotation) map."""
    ops.wipe()
    ops.model("basic", "-ndm", 2, "-ndf", 3)
    joints = spec["joints"]
    pos = {j["id"]: (float(j["x"]), float(j["y"])) for j in joints}
    jtype = {j["id"]: j.get("type", "clamped") for j in joints}
    node = {j["id"]: k + 1 for k, j in enumerate(joints)}
    for j in joints:
        ops.node(node[j["id"]], *pos[j["id"]])
    ei_max = max(_link_ei(lk) for lk in spec["links"] if not lk.get("rigid"))
    next_node, next_elem, pins, pinned = len(joints) + 1, 1, [], set()
    ops.geomTransf("Corotational", 1)
    for li, lk in enumerate(spec["links"]):
        pts = link_polyline(lk, pos[lk["start"]], pos[lk["end"]], n)
        L = float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))
        ei = OPENSEES_RIGID * ei_max if lk.get("rigid") else _link_ei(lk)
        ea = OPENSEES_EA * (ei_max if lk.get("rigid") else ei) / (ea_length or L) ** 2
        ends = []
        for jid in (lk["start"], lk["end"]):
            if jtype[jid] == "revolute" and jid in pinned:   # pin: own node per further link end, tied in x, y
                ops.node(next_node, *pos[jid])
                pins.append((node[jid], next_node))
                ends.append(next_node)
                next_node += 1
            else:
                pinned.add(jid)
                ends.append(node[jid])
        chain = [ends[0]]
        for k in range(1, n):
            ops.node(next_node, float(pts[k, 0]), float(pts[k, 1]))
            chain.append(next_node)
            next_node += 1
        chain.append(ends[1])
        sec = lk.get("section") or {}
        if timoshenko and not lk.get("rigid"):
            E, area = float(sec["E"]), float(sec.get("A") or sec["b"] * sec["h"])
            G = float(sec["G"]) if sec.get("G") is not None else E / (2.0 * (1.0 + float(sec["nu"])))
            kappa = sec.get("kappa") or ((5 + 5 * sec["nu"]) / (6 + 5 * sec["nu"]) if sec.get("nu") else 5 / 6)
            a_big = ea / E                   # same EI, inextensible axis, shear stiffness kappa G A kept
            ops.section("Elastic", li + 1, E, a_big, ei / E, G * area / a_big, float(kappa))
            ops.beamIntegration("Legendre", li + 1, li + 1, 2)
        for k in range(n):
            if timoshenko and not lk.get("rigid"):
                ops.element("forceBeamColumn", next_elem, chain[k], chain[k + 1], 1, li + 1)
            else:
                ops.element("elasticBeamColumn", next_elem, chain[k], chain[k + 1], ea, 1.0, ei, 1)
            next_elem += 1
    for j in joints:
        g, nd = j.get("ground"), node[j["id"]]
        rot = 1 if jtype[j["id"]] == "clamped" else 0
        if g is None:
            continue
        if g == "fixed":
            ops.fix(nd, 1, 1, rot)
        elif isinstance(g, dict) and "slider" in g and (g["slider"][0] == 0.0 or g["slider"][1] == 0.0):
            ops.fix(nd, int(g["slider"][0] == 0.0), int(g["slider"][1] == 0.0), rot)
        else:
            raise OpenSeesFailed(f"joint {j['id']}: ground {g!r} (only fixed and axis-aligned sliders)")
    for master, slave in pins:
        ops.equalDOF(master, slave, 1, 2)
    ops.timeSeries("Linear", 1)
    ops.pattern("Plain", 1, 1)
    for ld in spec.get("loads", []):
        if any(key in ld for key in ("dx", "dy", "rotation")):
            raise OpenSeesFailed("prescribed displacement loads are not posed to OpenSees here")
        if ld.get("M") and jtype[ld["joint"]] != "clamped":
            raise OpenSeesFailed(f"moment on the pin {ld['joint']}")
        ops.load(node[ld["joint"]], float(ld.get("Fx", 0.0)), float(ld.get("Fy", 0.0)), float(ld.get("M", 0.0)))
    size = max(1.0, float(np.ptp(np.array(list(pos.values())), axis=0).max()))
    ops.constraints("Transformation" if pins else "Plain")
    ops.numberer("RCM")
    ops.system("BandGeneral")
    ops.test("NormDispIncr", 1e-12 * size, 50, 0)
    ops.algorithm("Newton")
    ops.integrator("LoadControl", 1.0 / steps)
    ops.analysis("Static")
    return {jid: (node[jid], jtype[jid] == "clamped") for jid in node}


def opensees_solve(spec: dict, elements_per_link: int, *, steps: int | None = None, max_steps: int = 256,
                   timoshenko: bool = False, ea_length: float | None = None) -> dict:
    """Solve a cmech spec with OpenSees: 2-D ``elasticBeamColumn`` elements with a ``Corotational`` geomTransf
    (``timoshenko=True``: ``forceBeamColumn`` with an elastic shear-flexible section, ``Corotational``), curved
    links as polylines (``link_polyline``), ``EA = OPENSEES_EA EI / L^2`` (inextensible), clamped joints as
    shared nodes, pins as ``equalDOF`` on x and y, ``LoadControl`` in ``steps`` equal steps, Newton,
    ``NormDispIncr`` 1e-12 (times the model size when above 1).  ``steps=None``: 1 step, doubled on failure up
    to ``max_steps`` (every attempt rebuilds the model from ``wipe``).  ``ea_length``: the length L in
    ``EA = OPENSEES_EA EI / L^2`` of every link (default: each link's own length; a chain of many short links
    whose axial forces stay small converges better with the length of the whole chain, as its per-link EA
    makes the stiffness matrix too ill-conditioned for the 1e-12 displacement test).

    Returns
    -------
    dict
        ``joints`` (id -> x, y, dx, dy, rotation, spec units; like ``corotational_fe.solve``), ``steps``,
        ``attempts`` and ``iterations`` (Newton iterations summed over load steps and attempts).

    Raises
    ------
    OpenSeesFailed
        openseespy missing, a spec feature not posed, or no convergence.
    """
    ops = opensees()
    tries = [steps] if steps is not None else [2**k for k in range(int(math.log2(max_steps)) + 1)]
    attempts, reached, iterations = 0, 0.0, 0
    for s in tries:
        attempts += 1
        nodes = _opensees_build(ops, spec, int(elements_per_link), s, timoshenko, ea_length)
        ok = 0
        for _ in range(s):
            ok = ops.analyze(1)
            iterations += ops.testIter()
            if ok != 0:
                break
        if ok == 0:
            break
        reached = ops.getTime()
    else:
        ops.wipe()
        exc = OpenSeesFailed(f"OpenSees analyze failed with {tries[-1]} load steps (reached load factor "
                             f"{reached:.3g})")
        exc.iterations = iterations
        raise exc
    pos = {j["id"]: (float(j["x"]), float(j["y"])) for j in spec["joints"]}
    out = {}
    for jid, (nd, clamped) in nodes.items():
        d = ops.nodeDisp(nd)
        out[jid] = {"x": pos[jid][0] + d[0], "y": pos[jid][1] + d[1], "dx": d[0], "dy": d[1],
                    "rotation": d[2] if clamped else None}
    ops.wipe()
    return {"joints": out, "steps": s, "attempts": attempts, "iterations": iterations}


def opensees_cantilever(k: float, alpha: float, elements: int, M: float = 0.0, **kw) -> tuple[float, float]:
    """OpenSees tip position of the unit cantilever (L = EI = 1), tip force k at angle alpha and moment M."""
    spec = {"joints": [{"id": "J1", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "J2", "x": 1.0, "y": 0.0}],
            "links": [{"id": "L1", "start": "J1", "end": "J2", "EI": 1.0}],
            "loads": [{"joint": "J2", "Fx": k * math.cos(alpha), "Fy": k * math.sin(alpha), "M": M}]}
    j = opensees_solve(spec, elements, **kw)["joints"]["J2"]
    return j["x"], j["y"]


def opensees_timoshenko_element_probe(k: float = 10.0, n: int = 16) -> dict:
    """Why the Timoshenko peer is ``forceBeamColumn``: the unit cantilever (EI = 1, shear made negligible)
    with tip force k, ``n`` ``ElasticTimoshenkoBeam`` elements and a ``Corotational`` geomTransf.

    Returns
    -------
    dict
        ``dy`` of the tip, and ``linear`` = k / 3 (small-deflection answer) for comparison.
    """
    ops = opensees()
    ops.wipe()
    ops.model("basic", "-ndm", 2, "-ndf", 3)
    for i in range(n + 1):
        ops.node(i + 1, i / n, 0.0)
    ops.fix(1, 1, 1, 1)
    ops.geomTransf("Corotational", 1)
    E = OPENSEES_EA                       # A = 1, I = 1 / E: EA = OPENSEES_EA, EI = 1
    for i in range(n):
        ops.element("ElasticTimoshenkoBeam", i + 1, i + 1, i + 2, E, 1e6 * E, 1.0, 1.0 / E, 1.0, 1)
    ops.timeSeries("Linear", 1)
    ops.pattern("Plain", 1, 1)
    ops.load(n + 1, 0.0, k, 0.0)
    ops.constraints("Plain")
    ops.numberer("RCM")
    ops.system("BandGeneral")
    ops.test("NormDispIncr", 1e-10, 50, 0)
    ops.algorithm("Newton")
    ops.integrator("LoadControl", 0.1)
    ops.analysis("Static")
    ok = ops.analyze(10)
    dy = ops.nodeDisp(n + 1, 2)
    ops.wipe()
    return {"converged": ok == 0, "dy": dy, "linear": k / 3.0}
