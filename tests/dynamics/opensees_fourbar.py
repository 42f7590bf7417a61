"""An OpenSees transient model of a pinned linkage spec (the compliant four-bar of
``examples/ch4_ex5_fourbar.json``), written for ``test_crosscheck_opensees.py``: nothing here comes from cmech.

The model: every link a chain of ``elements`` equal corotational ``elasticBeamColumn`` elements (E, A, I of
its section, ``-mass rho A -cMass``: the consistent Hermitian mass, translational only, no rotary inertia);
a revolute joint where two links meet is two nodes at the same point tied by ``equalDOF`` in x and y only
(each link end keeps its own rotation); a fixed revolute ground is its link end's node fixed in x and y,
free to rotate; a moment table ``{"t": [...], "value": [...]}`` at a joint is a ``Path`` time series of a
nodal moment on the rotation of that link end's node (the crank's end at A); ``Newmark 0.5 0.25``,
``Newton``, ``NormDispIncr`` 1e-10, ``constraints Transformation``; starts at rest (``M(0) = 0``: no initial
acceleration).

``planar_3d=True`` poses the same planar model in a 3-D domain (``-ndm 3 -ndf 6``, the 3-D ``Corotational``
transformation with the local z axis along the global Z, ``Iz = I``; at every node the out-of-plane
translation and the two out-of-plane rotations fixed). Why: openseespy 3.7.1.2's 2-D ``CorotCrdTransf2d``
takes the chord rotation of an element as ``atan2(sin, cos)`` of its rotation from the initial orientation,
so past a rigid rotation of pi its basic rotations jump by 2 pi and Newton stops converging (the crank of
the four-bar gets there at t = 0.56 s; ``tests/test_opensees_peer.py`` shows the same in statics). The 3-D
transformation updates nodal triads and has no such limit; while both run, the two models agree to 3e-8 m.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from benchmarks import peers

TOL = 1e-10        # NormDispIncr (m and rad: the linkage is ~1 m)
MAX_ITER = 50


def simulate_opensees(spec: dict, elements: int, dt: float, end: float, *, planar_3d: bool = True,
                      joints: tuple[str, ...] = ("B", "C")) -> dict[str, Any]:
    """Simulate ``spec`` (joints, links with ``section`` ``E, A, I, rho``, moment tables) in OpenSees.

    Parameters
    ----------
    spec : dict
        A cmech dynamic spec: revolute joints only, grounds ``"fixed"``, loads ``M`` tables at a joint where
        one link ends.
    elements : int
        Elements per link.
    dt, end : float
        Time step and end time (s).
    planar_3d : bool
        The planar model in a 3-D domain (see the module docstring); False: the 2-D domain.
    joints : tuple of str
        Joints whose positions are recorded.

    Returns
    -------
    dict
        ``t`` (steps + 1,), ``tracks`` (joint -> (steps + 1, 2) positions, m), ``work`` (steps + 1,) of the
        moments (J, trapezoidal in the loaded node's rotation, as cmech's), ``iterations`` per step.

    Raises
    ------
    peers.OpenSeesFailed
        A step that does not converge.
    """
    ops = peers.opensees()
    ops.wipe()
    if planar_3d:
        ops.model("basic", "-ndm", 3, "-ndf", 6)
        ops.geomTransf("Corotational", 1, 0.0, 0.0, 1.0)
    else:
        ops.model("basic", "-ndm", 2, "-ndf", 3)
        ops.geomTransf("Corotational", 1)
    rot = 6 if planar_3d else 3
    pos = {j["id"]: np.array([float(j["x"]), float(j["y"])]) for j in spec["joints"]}
    ground = {j["id"] for j in spec["joints"] if j.get("ground") is not None}
    if any(j.get("ground") not in (None, "fixed") or j.get("type", "revolute") != "revolute" for j in spec["joints"]):
        raise ValueError("only revolute joints and fixed grounds are posed")
    end_node: dict[str, list[int]] = {jid: [] for jid in pos}   # joint -> the link-end nodes there
    tag = etag = 0
    free_nodes: list[int] = []
    for lk in spec["links"]:
        p0, p1 = pos[lk["start"]], pos[lk["end"]]
        chain = []
        for k in range(elements + 1):
            tag += 1
            x = p0 + (p1 - p0) * (k / elements)
            ops.node(tag, *([float(x[0]), float(x[1]), 0.0] if planar_3d else [float(x[0]), float(x[1])]))
            chain.append(tag)
        s = lk["section"]
        area, e, inertia, rho_a = float(s["A"]), float(s["E"]), float(s["I"]), float(s["rho"]) * float(s["A"])
        for k in range(elements):
            etag += 1
            if planar_3d:  # (G J and Iy act on the fixed out-of-plane motion only)
                props = [area, e, e / 2.6, 2 * inertia, inertia, inertia]
            else:
                props = [area, e, inertia]
            ops.element("elasticBeamColumn", etag, chain[k], chain[k + 1], *props, 1, "-mass", rho_a, "-cMass")
        end_node[lk["start"]].append(chain[0])
        end_node[lk["end"]].append(chain[-1])
        free_nodes += chain
    for jid, nodes in end_node.items():
        if jid in ground:
            for nd in nodes:
                ops.fix(nd, *([1, 1, 1, 1, 1, 0] if planar_3d else [1, 1, 0]))
        else:
            for nd in nodes[1:]:
                ops.equalDOF(nodes[0], nd, 1, 2)
    if planar_3d:
        grounded = {nd for jid in ground for nd in end_node[jid]}
        for nd in free_nodes:
            if nd not in grounded:
                ops.fix(nd, 0, 0, 1, 1, 1, 0)
    moments = []  # (node, table)
    for i, ld in enumerate(spec.get("loads", [])):
        if set(ld) - {"joint", "M"} or not isinstance(ld.get("M"), dict):
            raise ValueError("only moment tables are posed")
        if len(end_node[ld["joint"]]) != 1:
            raise ValueError(f"the moment at {ld['joint']} needs a joint where one link ends")
        nd, table = end_node[ld["joint"]][0], ld["M"]
        ops.timeSeries("Path", i + 1, "-time", *map(float, table["t"]), "-values", *map(float, table["value"]),
                       "-useLast")
        ops.pattern("Plain", i + 1, i + 1)
        ops.load(nd, *([0.0] * (rot - 1)), 1.0)
        moments.append((nd, table))
    ops.constraints("Transformation")
    ops.numberer("RCM")
    ops.system("BandGeneral")
    ops.test("NormDispIncr", TOL, MAX_ITER, 0)
    ops.algorithm("Newton")
    ops.integrator("Newmark", 0.5, 0.25)
    ops.analysis("Transient")

    def where(jid: str) -> tuple[float, float]:
        nd = end_node[jid][0]
        return float(pos[jid][0] + ops.nodeDisp(nd, 1)), float(pos[jid][1] + ops.nodeDisp(nd, 2))

    def moment(table: dict, t: float) -> float:  # the table, constant outside (cmech's and Path's reading)
        return float(np.interp(t, table["t"], table["value"]))

    n_steps = int(round(end / dt))
    ts, tracks, work = [0.0], {jid: [where(jid)] for jid in joints}, [0.0]
    theta = [0.0] * len(moments)
    iterations = 0
    for k in range(n_steps):
        t0, t1 = k * dt, (k + 1) * dt
        if ops.analyze(1, dt) != 0:
            ops.wipe()
            raise peers.OpenSeesFailed(f"transient step to t = {t1:.6g} s did not converge")
        iterations += ops.testIter()
        w = work[-1]
        for i, (nd, table) in enumerate(moments):
            th = ops.nodeDisp(nd, rot)
            w += 0.5 * (moment(table, t0) + moment(table, t1)) * (th - theta[i])
            theta[i] = th
        ts.append(t1)
        work.append(w)
        for jid in joints:
            tracks[jid].append(where(jid))
    ops.wipe()
    return {"t": np.array(ts), "tracks": {jid: np.array(v) for jid, v in tracks.items()}, "work": np.array(work),
            "iterations": iterations / max(n_steps, 1)}
