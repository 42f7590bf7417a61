"""Request, spec and time limits of the server."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Limits:
    """What one request may ask for.

    Attributes
    ----------
    max_body_bytes : int
        Largest request body.
    max_joints, max_links, max_loads : int
        Largest spec the server solves (the solver itself allows more).
    max_sweep_steps : int
    solve_seconds, sweep_seconds : float
        Time limit of one solve and of a whole sweep.
    workers : int
        Solves running at once (threads off the event loop).
    """

    max_body_bytes: int = 2_000_000
    max_joints: int = 801  # (a chain of max_links links has max_links + 1 joints; a general frame up to 2 per link)
    max_links: int = 400
    max_loads: int = 400
    max_sweep_steps: int = 1000
    solve_seconds: float = 20.0
    sweep_seconds: float = 120.0
    workers: int = 2
