"""What a simulation returns: frames in the spec's units, the energies of every step, and its status."""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["Frame", "History", "ENERGY_FIELDS"]

ENERGY_FIELDS = ("kinetic_x", "kinetic_y", "kinetic_rotation", "kinetic_masses", "strain", "gravity",
                 "work_loads", "work_prescribed", "dissipated", "balance_error")
"""Energies of a frame (J): kinetic energy of the links' x and y motion and rotation and of the point masses,
strain energy (bending, axial, shear), the potential of gravity, the work done since ``t = 0`` by the loads
and by the prescribed motions, the energy dissipated by Rayleigh damping (``dynamics.damping``; the
numerical damping of ``sigma`` is not in it), and
``balance_error = (T + U + V) - (T + U + V)(0) - work + dissipated``."""


@dataclass
class Frame:
    """The state at one output time (spec units; time in s, energies in J).

    Attributes
    ----------
    t : float
    joints : dict of str to (x, y)
        Joint positions.
    links : dict of str to dict
        Per link: ``x, y, psi`` (samples at the integration step nodes, start to end), ``M`` (bending
        moment at the same nodes), and the end forces ``n0 = (Fx, Fy)`` at ``u = 0`` and ``n1`` at ``u = 1``
        (the force the part beyond exerts on the part before: the thesis' ``h, v``).
    energy : dict of str to float
        :data:`ENERGY_FIELDS`.
    iterations : int
        Newton iterations of this step.
    residual : float
        Its final residual (scaled units).
    reactions : dict of str to (Fx, Fy, M)
        Per ground joint, the force and moment the support exerts on the link ends there.
    """

    t: float
    joints: dict[str, tuple[float, float]]
    links: dict[str, dict[str, Any]]
    energy: dict[str, float]
    iterations: int
    residual: float
    reactions: dict[str, tuple[float, float, float]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"t": self.t, "joints": {k: list(v) for k, v in self.joints.items()}, "links": self.links,
                "reactions": {k: list(v) for k, v in self.reactions.items()}, "energy": self.energy,
                "iterations": self.iterations, "residual": self.residual}


@dataclass
class History:
    """A simulation: its frames, the energies of every time step and how it ended.

    Attributes
    ----------
    status : "completed" or "failed"
    message : str
        Why it stopped early (the time and the reason), or what it modelled.
    frames : list of Frame
    times : ndarray, shape (steps + 1,)
        Every time step's time.
    energy : dict of str to ndarray, shape (steps + 1,)
        :data:`ENERGY_FIELDS` at every time step.
    models : dict of str to str
        The link model of every link (``elastica``, ``extensible``, ``reissner``) and whether rotational
        inertia is on.
    time : float
        Wall time (s).
    newmark : (a1, a2)
        The scheme's Newmark parameters.
    alpha_m : float
        Bossak's weight of the step's start acceleration in the inertia (0: Newmark's rule).
    unknowns : int
        Unknowns of every step's shooting system.
    """

    status: str
    message: str
    frames: list[Frame] = field(default_factory=list)
    times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    energy: dict[str, np.ndarray] = field(default_factory=dict)
    models: dict[str, str] = field(default_factory=dict)
    time: float = 0.0
    steps: int = 0
    newmark: tuple[float, float] = (0.5, 0.5)
    alpha_m: float = 0.0
    unknowns: int = 0

    @property
    def completed(self) -> bool:
        return self.status == "completed"

    def joint_track(self, joint: str) -> tuple[np.ndarray, np.ndarray]:
        """Times (frames,) and positions (frames, 2) of a joint over the output frames."""
        t = np.array([f.t for f in self.frames])
        xy = np.array([f.joints[joint] for f in self.frames], dtype=float).reshape(-1, 2)
        return t, xy

    def to_dict(self) -> dict[str, Any]:
        return {"status": self.status, "message": self.message, "time": self.time, "steps": self.steps,
                "newmark": list(self.newmark), "alpha_m": self.alpha_m, "models": self.models,
                "frames": [f.to_dict() for f in self.frames],
                "times": self.times.tolist(), "energy": {k: v.tolist() for k, v in self.energy.items()}}

    def ndjson(self) -> Iterator[str]:
        """One JSON line per frame, then a summary line (``"status"``, ``"message"``)."""
        for f in self.frames:
            yield json.dumps(f.to_dict())
        yield json.dumps({"status": self.status, "message": self.message, "time": self.time, "steps": self.steps})

    def csv_rows(self) -> Iterator[list[Any]]:
        """A header, then per frame: ``t``, every joint's ``x, y``, the energies."""
        if not self.frames:
            yield ["t"]
            return
        joints = list(self.frames[0].joints)
        yield ["t", *[f"{j}.{c}" for j in joints for c in ("x", "y")], *ENERGY_FIELDS]
        for f in self.frames:
            yield [f.t, *[v for j in joints for v in f.joints[j]], *[f.energy[k] for k in ENERGY_FIELDS]]
