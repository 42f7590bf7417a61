"""Request, spec and time limits of the server, and where its work runs."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["Limits", "estimate_work", "LIVE_LANES"]

LIVE_LANES = 2
"""Worker processes kept for live edits by default (with two or more others). Measured under the issue's load (20
clients for 60 s on 2 cores: 12 dragging the six-bar at up to 30 edits/s, 4 solving examples, 2 sweeping, 2 posting
a 78-link ladder; ``python -m benchmarks.server load``), in four runs against four without, interleaved: live p99
92-122 ms (131-197 ms without), median 35-55 ms (38-57 ms), 0-10 % fewer solves and 6-13 % fewer sweeps and heavy
solves, whose p99 rose from 0.20-0.28 s to 0.34-0.71 s (solves) and 0.34-0.81 s to 0.54-1.0 s (the others)."""


@dataclass(frozen=True)
class Limits:
    """What one request may ask for, and which work goes to a worker process.

    Attributes
    ----------
    max_body_bytes : int
        Largest request body.
    max_joints, max_links, max_loads : int
        Largest spec the server solves (the solver itself allows more).
    max_sweep_steps : int
    max_simulate_steps, max_simulate_frames : int
        Most time steps of one simulation (``POST /api/simulate``), and most frames it streams
        (``steps / output_every``, plus the first and the last).
    max_simulate_samples : int
        Most points along the links a simulation streams, over all its frames (frames times the links' sample
        points): what bounds the size of its answer (about 80 bytes per point).
    solve_seconds, sweep_seconds : float
        Time limit of one solve (and of one simulation: a spec's ``solver.time_limit`` is bounded by it, and
        ``null`` gets it) and of a whole sweep.
    workers : int
        Solves running at once in threads of the server (without worker processes, see ``processes``).
    processes : int or None
        Worker processes that run the solves (None: one per CPU, at least one; 0: none, all work in threads).
    live_processes : int or None
        Further worker processes that serve live edits only, so that a pointer's edits never queue behind
        solves and sweeps (None: :data:`LIVE_LANES` when there are two or more ``processes``, else none).
    heavy_work : float
        Work (see :func:`estimate_work`) from which a request is heavy: heavy work takes at most all worker
        processes but one, which stays free for light work.
    grace_seconds : float
        How long a worker process may run past its time limit before it is stopped (and replaced).
    """

    max_body_bytes: int = 2_000_000
    max_joints: int = 801  # (a chain of max_links links has max_links + 1 joints; a general frame up to 2 per link)
    max_links: int = 400
    max_loads: int = 400
    max_sweep_steps: int = 1000
    max_simulate_steps: int = 50_000
    max_simulate_frames: int = 5000
    max_simulate_samples: int = 2_000_000
    solve_seconds: float = 20.0
    sweep_seconds: float = 120.0
    workers: int = 2
    processes: int | None = None
    live_processes: int | None = None
    heavy_work: float = 40.0
    grace_seconds: float = 5.0


def _get(obj: Any, name: str) -> Any:
    return obj.get(name) if isinstance(obj, dict) else getattr(obj, name, None)


def estimate_work(spec: Any, frames: int = 1) -> float:
    """A cheap size estimate of a solve, before any validation or model building: links times segments per
    link, times the integration steps per segment over 100 when they are prescribed, times ``frames``.

    A six-bar is 5, a 78-link ladder 78 (about 0.1 s); ``spec`` may be a :class:`~solver.Spec` or the raw
    JSON data (anything malformed counts as light: its validation then names the field).
    """
    links = _get(spec, "links")
    if not isinstance(links, list):
        return 0.0
    options = _get(spec, "solver")
    segments, steps = _get(options, "segments"), _get(options, "steps")
    per_link = float(segments) if isinstance(segments, int | float) and segments >= 1 else 1.0
    if isinstance(steps, int | float) and steps > 100:
        per_link *= float(steps) / 100.0
    return len(links) * min(per_link, 1e6) * max(frames, 1)
