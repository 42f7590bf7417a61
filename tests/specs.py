"""Spec builders and paths shared by the tests (a plain module, so any test can import it)."""

from __future__ import annotations

import math
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"


def cantilever(P: float = 1.0, alpha: float = math.pi / 2, L: float = 1.0, EI: float = 1.0, M: float = 0.0,
               tol: float = 1e-10, **solver) -> dict:
    """Straight cantilever along +x clamped at the origin, tip force P at angle alpha and moment M."""
    load = {"joint": "J2", "Fx": P * math.cos(alpha), "Fy": P * math.sin(alpha)}
    if M:
        load["M"] = M
    return {
        "name": "cantilever",
        "joints": [{"id": "J1", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "J2", "x": L, "y": 0.0}],
        "links": [{"id": "L1", "start": "J1", "end": "J2", "EI": EI}],
        "loads": [load],
        "solver": {"tol": tol, **solver},
    }


def sixbar(Fy: float = 1.0, tol: float = 1e-9, **solver) -> dict:
    """Thesis Ch. 5 Example 2 (Table 5.3), with J1/J6 placed so that L2 = L4 = 0.68 exactly."""
    c = 0.68 * math.cos(math.pi / 6)
    return {
        "name": "sixbar",
        "joints": [
            {"id": "J1", "x": -(c - 0.5), "y": 0.06, "ground": "fixed"},
            {"id": "J2", "x": -c, "y": 0.06},
            {"id": "J3", "x": 0.0, "y": 0.4},
            {"id": "J4", "x": c, "y": 0.06},
            {"id": "J5", "x": 0.0, "y": 0.0, "ground": "fixed"},
            {"id": "J6", "x": c - 0.5, "y": 0.06, "ground": "fixed"},
        ],
        "links": [
            {"id": "L1", "start": "J1", "end": "J2", "EI": 0.3},
            {"id": "L2", "start": "J2", "end": "J3", "EI": 0.3},
            {"id": "L3", "start": "J5", "end": "J3", "EI": 0.3},
            {"id": "L4", "start": "J4", "end": "J3", "EI": 0.3},
            {"id": "L5", "start": "J6", "end": "J4", "EI": 0.3},
        ],
        "loads": [{"joint": "J2", "Fy": Fy}],
        "solver": {"tol": tol, **solver},
    }


def ladder_spec(cells: int, *, size: float = 0.1, EI: float = 1.0, Fy: float = -0.01, ground: bool = True,
                rungs: bool = True, rigid_root: bool = False, tol: float = 1e-8, **solver) -> dict:
    """Planar ladder of ``cells`` square cells of flexible straight links, all joints clamped.

    Two rails along +x, bottom joints ``B0..Bn`` at ``y = 0`` and top joints ``T0..Tn`` at
    ``y = size`` (``n = cells``), joined by rungs ``Bk-Tk`` for ``k = 1..n``.  ``B0`` and ``T0``
    are clamped to ground (the fixed side), and a force ``Fy`` pulls at the free corner ``Tn``.
    That makes ``3 * cells`` links (listed bottom rail, top rail, rungs) and ``2 * cells + 2``
    joints, a statically indeterminate but well-posed frame.

    Variants: ``ground=False, rungs=False`` leaves two floating rails, structurally
    under-constrained (nothing holds their positions; a floating ladder *with* rungs has
    closed loops and passes the structural check, although it can move as a rigid body);
    ``rigid_root=True`` adds a rigid rung ``B0-T0`` between the two clamped ground joints,
    whose 6 end conditions hold only 3 unknowns (over-constrained).
    """
    if cells < 1:
        raise ValueError("a ladder needs at least one cell")
    fixed = "fixed" if ground else None
    joints = []
    for k in range(cells + 1):
        g = fixed if k == 0 else None
        joints.append({"id": f"B{k}", "x": k * size, "y": 0.0, "type": "clamped", "ground": g})
        joints.append({"id": f"T{k}", "x": k * size, "y": size, "type": "clamped", "ground": g})
    links: list[dict] = []

    def link(lid: str, start: str, end: str, **extra) -> None:
        body = {"id": lid, "start": start, "end": end, "shape": {"type": "straight"}, **extra}
        if not extra.get("rigid"):
            body["EI"] = EI
        links.append(body)

    if rigid_root:
        link("R0", "B0", "T0", rigid=True)
    # rails first, then the rungs: this order makes scipy's maximum_bipartite_matching
    # (scipy issue 26147) take time exponential in the number of cells
    for rail in "BT":
        for k in range(1, cells + 1):
            link(f"L{rail}{k}", f"{rail}{k - 1}", f"{rail}{k}")
    if rungs:
        for k in range(1, cells + 1):
            link(f"R{k}", f"B{k}", f"T{k}")
    return {
        "name": f"ladder-{cells}",
        "units": {"length": "m", "force": "N"},
        "joints": joints,
        "links": links,
        "loads": [{"joint": f"T{cells}", "Fy": Fy}],
        "solver": {"tol": tol, **solver},
    }
