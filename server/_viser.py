"""The viser 3D view: joints, undeformed and deformed links, load arrows, sweep frames, simulations animated as
their frames arrive; one scene per session.

Every request of the API belongs to a *session* (see :func:`server._common.session_of`: a ``session`` query
parameter, an ``X-Cmech-Session`` header, or the ``cmech_session`` cookie the server sets). ``GET /api/viser``
gives the editor the URL of viser's client for its session, whose websocket path names the session
(``/cmech/<session>``); each connected viser client is drawn through its own ``ClientHandle`` (scene, GUI and
camera), so a tab sees its own results and its own sweep slider, never another session's.

A simulation (``POST /api/simulate``) is animated in its session's scene as its frames arrive: each client shows
the newest frame and a time slider over the whole simulated time (and a line saying the time and how the run
is going); moving the slider shows the frame nearest that time on that client (it then stays there until the
slider is moved back to the newest frame). Animation frames are drawn at most ``animation_fps`` times a
second, off the request path.
"""

from __future__ import annotations

import bisect
import logging
import re
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import quote

import numpy as np
import viser
from viser import _messages

from solver import Result
from solver._units import LENGTH_UNITS

__all__ = ["SESSION_PATTERN", "Animation", "SceneView", "moment_colors"]

GREY = (150, 150, 150)
JOINT = (40, 40, 40)
GROUND = (20, 90, 200)
LOAD = (20, 160, 60)
SESSION_PATTERN = re.compile(r"[A-Za-z0-9_-]{1,64}")
"""What a session key may look like."""
_PATH = re.compile(r"^/cmech/([A-Za-z0-9_-]{1,64})/?(?:\?.*)?$")

log = logging.getLogger("cmech.viser")


def moment_colors(m: np.ndarray, scale: float) -> np.ndarray:
    """Blue (negative) - white - red (positive) colours for bending moments, shape (n, 3) uint8."""
    t = np.clip(m / scale, -1.0, 1.0) if scale > 0 else np.zeros_like(m)
    red = np.where(t > 0, 255, 255 * (1 + t))
    blue = np.where(t < 0, 255, 255 * (1 - t))
    green = 255 * (1 - np.abs(t))
    return np.stack([red, green, blue], axis=-1).astype(np.uint8)


def _segments(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    pts = np.column_stack([x, y, np.zeros_like(x)])
    return np.stack([pts[:-1], pts[1:]], axis=1)


def _box(xs: np.ndarray, ys: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre (z = 0) and size of the points ``xs, ys``."""
    center = np.array([0.5 * (xs.min() + xs.max()), 0.5 * (ys.min() + ys.max()), 0.0])
    return center, float(max(np.ptp(xs), np.ptp(ys), 1e-9))


def _target(result: Result) -> tuple[np.ndarray, float]:
    """Centre (metres, z = 0) and size of the mechanism, undeformed and deformed."""
    f = LENGTH_UNITS.get(result.units.get("length", "m"), 1.0)
    xs = np.concatenate([np.asarray(ln.undeformed["x"]) for ln in result.links] + [[j.x for j in result.joints]]) * f
    ys = np.concatenate([np.asarray(ln.undeformed["y"]) for ln in result.links] + [[j.y for j in result.joints]]) * f
    return _box(xs, ys)


def _pose_points(pose: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Every point of a simulation frame's pose (see :func:`server._jobs.pose`): its links' and its joints'."""
    xy = np.concatenate([np.asarray(xy, dtype=float).reshape(-1, 2) for xy, _ in pose["links"].values()]
                        + [np.asarray(list(pose["joints"].values()), dtype=float).reshape(-1, 2)])
    return xy[:, 0], xy[:, 1]


def _parsed(item: Result | str) -> Result:
    return item if isinstance(item, Result) else Result.model_validate_json(item)


@dataclass(eq=False)
class Animation:
    """A simulation being animated in a session: the frames' poses (see :func:`server._jobs.pose`) as they
    arrive, and how the run is going (returned by :meth:`SceneView.start_animation`, passed back with each
    frame)."""

    end: float  # simulated time span (s)
    every: float  # time between frames (s)
    grounds: frozenset[str]
    poses: list[dict[str, Any]] = field(default_factory=list)
    times: list[float] = field(default_factory=list)
    status: str = "running"  # then "completed", "failed" or "stopped"
    message: str = ""
    mscale: float = 0.0  # largest |M| of the frames scanned so far (the moment colours' scale)
    scanned: int = 0
    box: tuple[np.ndarray, float] | None = None  # centre and size of the first frame (m): thickness, camera
    whole: tuple[np.ndarray, float] | None = None  # of every frame, once the run has ended (the reset pose)
    moved: bool = True  # the first frame is elsewhere than what the session showed (the cameras follow)


@dataclass
class _Session:
    """What one session shows: its latest result (or its JSON text, parsed when drawn) and its sweep frames, or
    a simulation's animation."""

    latest: tuple[Result | str, list[dict[str, Any]]] | None = None
    frames: list[Result | str] = field(default_factory=list)
    framed: tuple[np.ndarray, float] | None = None  # the cameras' last target: centre, extent (m)
    animation: Animation | None = None  # (while set, it is what the session shows)


@dataclass
class _Client:
    handle: Any  # viser.ClientHandle
    session: str
    slider: Any = None
    slider_frames: list[Any] | None = None  # the frames its slider steps through
    framed: bool = False  # its camera has been aimed at the mechanism once
    anim: Animation | None = None  # the animation its time slider is for
    time_slider: Any = None
    anim_status: Any = None  # its line saying the time and the run's status
    anim_drawn: Animation | None = None  # the animation its scene is set up for (joints added, scene reset)
    anim_joints: dict[str, Any] = field(default_factory=dict)
    anim_whole: bool = False  # its reset pose covers the whole run
    follow: bool = True  # shows the newest frame (until its slider is moved to an older one)
    shown: int = -1  # the frame it shows


class SceneView:
    """A viser server drawing each session's latest result (and, after a sweep, its frames) for that session's
    clients only.

    Parameters
    ----------
    host, port : str, int
        Where viser's own client is served (it is shown in the editor's 3D tab).
    max_sessions : int
        Sessions remembered (the least recently used is forgotten first; its clients keep what they show).
    animation_fps : float
        Most draws a second while a simulation is animated (frames arriving faster are skipped: the newest is
        drawn).
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8081, max_sessions: int = 64,
                 animation_fps: float = 30.0):
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.host, self.port = host, self.server.get_port()
        self.max_sessions = max_sessions
        self.animation_interval = 1.0 / animation_fps if animation_fps > 0 else 0.0
        self._lock = threading.RLock()  # sessions, clients and drawing
        self._sessions: OrderedDict[str, _Session] = OrderedDict()
        self._clients: dict[int, _Client] = {}
        self._wake = threading.Condition()
        self._dirty: set[tuple[str, int | None]] = set()  # (session, one client or None for all of its clients)
        self._drawn = 0  # draw passes of the background thread (tests wait on it)
        self.server.on_client_connect(self._connected)
        self.server.on_client_disconnect(self._disconnected)
        threading.Thread(target=self._draw_loop, name="cmech-viser", daemon=True).start()

    # -- sessions and clients ----------------------------------------------------------------------------------
    def _session(self, key: str) -> _Session:
        state = self._sessions.get(key)
        if state is None:
            state = self._sessions[key] = _Session()
            while len(self._sessions) > self.max_sessions:
                self._sessions.popitem(last=False)
        self._sessions.move_to_end(key)
        return state

    def _session_of_client(self, client: Any) -> str:
        """The session named by the websocket path the client connected to (``/cmech/<session>``), else ``""``."""
        try:
            conn = self.server._websock_server._live_connections.get(client.client_id)
            path = conn.request.path if conn is not None and conn.request is not None else ""
        except AttributeError:  # (another viser version: every client shares the default session)
            return ""
        m = _PATH.match(path or "")
        return m.group(1) if m else ""

    def _connected(self, client: Any) -> None:
        key = self._session_of_client(client)
        with self._lock:
            self._clients[client.client_id] = _Client(client, key)
        self._mark(key, client.client_id)

    def _disconnected(self, client: Any) -> None:
        with self._lock:
            self._clients.pop(client.client_id, None)

    def clients(self, session: str) -> list[int]:
        """Ids of the viser clients connected for ``session``."""
        with self._lock:
            return [cid for cid, c in self._clients.items() if c.session == session]

    def url_for(self, session: str = "", host: str | None = None) -> str:
        """URL of viser's client showing ``session`` (reached at ``host``, default the configured host; a
        wildcard bind address is replaced by ``host``)."""
        name = host if host and self.host in ("0.0.0.0", "::", "") else self.host
        base = f"http://{name}:{self.port}"
        if not session:
            return base
        return f"{base}/?websocket={quote(f'ws://{name}:{self.port}/cmech/{session}', safe=':/')}"

    @property
    def url(self) -> str:
        """URL of viser's client for the default session."""
        return self.url_for("")

    # -- what to show ------------------------------------------------------------------------------------------
    def show_soon(self, result: Result | str, loads: list[dict[str, Any]] | None = None, session: str = "") -> None:
        """Show ``result`` (or its JSON text) in ``session``'s scene, drawn on the view's own thread, off the
        request path; a newer result replaces one not yet drawn (a live drag sends many). Nothing is drawn (or
        parsed) for a session without a connected client: its latest result waits for one."""
        with self._lock:
            state = self._session(session)
            state.latest, state.animation = (result, loads or []), None
            if not any(c.session == session for c in self._clients.values()):
                return
        self._mark(session, None)

    def show(self, result: Result | str, loads: list[dict[str, Any]] | None = None, session: str = "") -> None:
        """Show ``result`` in ``session``'s scene now (on the calling thread)."""
        with self._lock:
            state = self._session(session)
            state.latest, state.animation = (result, loads or []), None
            self._draw_session(session, None)

    def show_frames(self, frames: list[Result | str], session: str = "") -> None:
        """Show sweep frames (results or their JSON text) in ``session``'s scene, with a slider to step through
        them (one slider per client of the session)."""
        if not frames:
            return
        with self._lock:
            state = self._session(session)
            state.frames = list(frames)
            state.latest, state.animation = (frames[-1], []), None
            if not any(c.session == session for c in self._clients.values()):
                return
        self._mark(session, None)

    def select_frame(self, session: str, index: int) -> None:
        """Draw sweep frame ``index`` of ``session`` for its clients (what moving the slider does)."""
        with self._lock:
            state = self._session(session)
            for c in list(self._clients.values()):
                if c.session == session:
                    self._draw_frame(c, state, index)

    # -- animations ------------------------------------------------------------------------------------------
    def start_animation(self, session: str, end: float, every: float, grounds: list[str] | None = None) -> Animation:
        """Start animating a simulation in ``session``'s scene (it replaces what the session showed).

        Parameters
        ----------
        session : str
        end, every : float
            The simulated time span and the time between frames (s): the time slider's range and step.
        grounds : list of str, optional
            The ground joints (drawn in the ground colour).

        Returns
        -------
        Animation
            Pass it to :meth:`add_pose` and :meth:`end_animation` (a newer animation or result of the session
            supersedes it: its frames are then ignored).
        """
        anim = Animation(float(end), float(every), frozenset(grounds or ()))
        with self._lock:
            state = self._session(session)
            state.animation, state.frames = anim, []
        return anim

    def add_pose(self, session: str, anim: Animation, pose: dict[str, Any]) -> None:
        """Add a frame's pose (see :func:`server._jobs.pose`) to the animation; the session's clients that follow
        the newest frame show it (drawn on the view's thread, at most ``animation_fps`` times a second)."""
        with self._lock:
            state = self._sessions.get(session)
            if state is None or state.animation is not anim:
                return
            anim.poses.append(pose)
            anim.times.append(float(pose["t"]))
            if not any(c.session == session for c in self._clients.values()):
                return
        self._mark(session, None)

    def end_animation(self, session: str, anim: Animation, status: str, message: str = "") -> None:
        """Say how the simulation ended (``completed``, ``failed``, ``stopped``): its frames stay to scrub."""
        with self._lock:
            anim.status, anim.message = status, message
            state = self._sessions.get(session)
            if state is None or state.animation is not anim or not any(
                    c.session == session for c in self._clients.values()):
                return
        self._mark(session, None)

    def select_time(self, session: str, t: float) -> None:
        """Show the frame nearest time ``t`` (s) of ``session``'s animation on its clients (what moving the time
        slider does)."""
        with self._lock:
            state = self._sessions.get(session)
            if state is None or state.animation is None:
                return
            for c in list(self._clients.values()):
                if c.session == session:
                    self._scrub(c, state.animation, t)

    # -- drawing -----------------------------------------------------------------------------------------------
    def _mark(self, session: str, client_id: int | None) -> None:
        with self._wake:
            self._dirty.add((session, client_id))
            self._wake.notify()

    def _draw_loop(self) -> None:
        while True:
            with self._wake:
                while not self._dirty:
                    self._wake.wait()
                dirty, self._dirty = self._dirty, set()
            started = time.monotonic()
            animated = False
            for session, client_id in sorted(dirty, key=lambda d: (d[0], d[1] is not None, d[1] or 0)):
                if client_id is not None and (session, None) in dirty:
                    continue  # (drawn for all of the session's clients already)
                try:
                    with self._lock:
                        animated = self._draw_session(session, client_id) or animated
                except Exception:  # noqa: BLE001 - a drawing failure must not end the view's thread
                    log.exception("drawing a result in the 3D view failed")
            with self._wake:
                self._drawn += 1
                self._wake.notify_all()
            if animated:  # (frames arriving meanwhile are coalesced: the newest is drawn next)
                time.sleep(max(0.0, self.animation_interval - (time.monotonic() - started)))

    def wait_drawn(self, count: int, timeout: float = 10.0) -> bool:
        """Until the view's thread has made ``count`` draw passes (or ``timeout`` s)."""
        with self._wake:
            return self._wake.wait_for(lambda: self._drawn >= count and not self._dirty, timeout)

    @property
    def drawn(self) -> int:
        """Draw passes of the view's thread so far."""
        return self._drawn

    def _draw_session(self, session: str, client_id: int | None) -> bool:
        """Draw ``session``'s latest result (and its slider), or its animation, for one of its clients or all
        (lock held); True when it drew an animation frame."""
        state = self._sessions.get(session)
        if state is None:
            return False
        targets = [c for cid, c in self._clients.items()
                   if c.session == session and (client_id is None or cid == client_id)]
        if state.animation is not None:
            for c in targets:
                self._draw_animation(c, state, state.animation)
            return bool(targets and state.animation.poses)
        if state.latest is None:
            return False
        item, loads = state.latest
        result = _parsed(item)
        state.latest = (result, loads)  # (parsed once for all clients)
        if not targets:
            return False
        moved = self._aim(state, *_target(result))
        for c in targets:
            self._clear_animation(c)
            self._slider(c, state)
            self._draw(c, result, loads, moved or not c.framed)
        return False

    def _clear_animation(self, c: _Client) -> None:
        """Remove the client's animation controls (its scene is redrawn by the caller)."""
        for handle in (c.time_slider, c.anim_status):
            if handle is not None:
                handle.remove()
        c.time_slider = c.anim_status = c.anim = c.anim_drawn = None
        c.anim_joints = {}

    def _anim_controls(self, c: _Client, state: _Session, anim: Animation) -> None:
        """The client's time slider and status line for ``anim`` (its sweep slider, if any, removed)."""
        if c.anim is anim:
            return
        self._clear_animation(c)
        self._slider(c, state)  # (the session has no sweep frames now: removes a sweep slider)
        slider = c.handle.gui.add_slider("time (s)", min=0.0, max=max(anim.end, anim.every), step=anim.every,
                                         initial_value=0.0)
        c.time_slider, c.anim, c.follow, c.shown, c.anim_whole = slider, anim, True, -1, False
        c.anim_status = c.handle.gui.add_markdown("simulation starting")

        @slider.on_update
        def _(event: Any) -> None:
            if getattr(event, "client", None) is None:
                return  # (set by the view itself, following the newest frame)
            with self._lock:
                if c.anim is anim:
                    self._scrub(c, anim, float(slider.value))

    def _scrub(self, c: _Client, anim: Animation, t: float) -> None:
        """Show the frame of ``anim`` nearest time ``t`` on client ``c`` (lock held)."""
        if c.anim is not anim or not anim.poses:
            return
        k = bisect.bisect_left(anim.times, t)
        if k > 0 and (k == len(anim.times) or t - anim.times[k - 1] <= anim.times[k] - t):
            k -= 1
        c.follow = k == len(anim.poses) - 1
        self._draw_pose(c, anim, k)
        self._status(c, anim)

    def _status(self, c: _Client, anim: Animation) -> None:
        if c.anim_status is None or not anim.poses:
            return
        t = anim.times[max(c.shown, 0)]
        how = "running" if anim.status == "running" else anim.status + (f": {anim.message}" if anim.message else "")
        c.anim_status.content = f"t = {t:.4g} s of {anim.end:g} s, frame {c.shown + 1} of {len(anim.poses)}; {how}"

    def _draw_animation(self, c: _Client, state: _Session, anim: Animation) -> None:
        """Bring client ``c`` up to date with the animation: controls, the newest frame when it follows it, the
        status line (lock held)."""
        self._anim_controls(c, state, anim)
        if not anim.poses:
            return
        if anim.box is None:
            anim.box = _box(*_pose_points(anim.poses[0]))
            anim.moved = self._aim(state, *anim.box)
        for pose in anim.poses[anim.scanned:]:
            peaks = [float(np.max(np.abs(m), initial=0.0)) for _, m in pose["links"].values()]
            anim.mscale = max([anim.mscale, *peaks])
        anim.scanned = len(anim.poses)
        newest = len(anim.poses) - 1
        if c.follow and c.shown != newest:
            self._draw_pose(c, anim, newest)
            if c.time_slider is not None:
                c.time_slider.value = anim.times[newest]  # (its callback sees no client: not a scrub)
        if anim.status != "running" and not c.anim_whole:
            if anim.whole is None:
                xs, ys = zip(*(_pose_points(p) for p in anim.poses), strict=True)
                anim.whole = _box(np.concatenate(xs), np.concatenate(ys))
            self._frame_camera(c, *anim.whole, move=False)  # ("Reset View" shows the whole run)
            c.anim_whole = True
        self._status(c, anim)

    def _draw_pose(self, c: _Client, anim: Animation, index: int) -> None:
        """Draw frame ``index`` of the animation on client ``c``: its links coloured by bending moment and its
        joints (the scene is set up on the first frame: reset, the start's links in grey, the camera)."""
        pose = anim.poses[index]
        if anim.box is None:
            anim.box = _box(*_pose_points(anim.poses[0]))
        center, extent = anim.box
        scene = c.handle.scene
        fresh = c.anim_drawn is not anim
        if fresh:
            self._frame_camera(c, center, extent, move=anim.moved or not c.framed)
        with c.handle.atomic():
            if fresh:
                scene.reset()
                c.anim_drawn, c.anim_joints = anim, {}
                for lid, (xy, _) in anim.poses[0]["links"].items():
                    pts = np.asarray(xy, dtype=float)
                    scene.add_line_segments(f"/cmech/undeformed/{lid}", _segments(pts[:, 0], pts[:, 1]), GREY,
                                            thickness=0.004 * extent)
            for lid, (xy, m) in pose["links"].items():
                pts = np.asarray(xy, dtype=float)
                mm = np.asarray(m, dtype=float)
                cols = moment_colors(0.5 * (mm[1:] + mm[:-1]), anim.mscale)
                scene.add_line_segments(f"/cmech/deformed/{lid}", _segments(pts[:, 0], pts[:, 1]),
                                        np.stack([cols, cols], axis=1), thickness=0.008 * extent)
            for jid, (x, y) in pose["joints"].items():
                node = c.anim_joints.get(jid)
                if node is None:
                    c.anim_joints[jid] = scene.add_icosphere(
                        f"/cmech/joints/{jid}", radius=0.012 * extent, color=GROUND if jid in anim.grounds else JOINT,
                        position=(float(x), float(y), 0.0))
                else:
                    node.position = (float(x), float(y), 0.0)
        c.shown = index

    def _slider(self, c: _Client, state: _Session) -> None:
        """The client's sweep slider, matching its session's frames."""
        count = len(state.frames)
        if c.slider is not None and c.slider_frames is not state.frames:
            c.slider.remove()
            c.slider = None
        if count == 0 or c.slider is not None:
            return
        slider = c.handle.gui.add_slider("sweep frame", min=0, max=count - 1, step=1, initial_value=count - 1)
        c.slider, c.slider_frames = slider, state.frames

        @slider.on_update
        def _(_event: Any) -> None:
            with self._lock:
                self._draw_frame(c, state, int(slider.value))

    def _draw_frame(self, c: _Client, state: _Session, index: int) -> None:
        if not state.frames:
            return
        index = min(max(index, 0), len(state.frames) - 1)
        frame = _parsed(state.frames[index])
        state.frames[index] = frame
        self._clear_animation(c)
        self._draw(c, frame, [], not c.framed)

    def _aim(self, state: _Session, center: np.ndarray, extent: float) -> bool:
        """The session's camera target for a result (centre and size); True when it moved or changed size
        noticeably (then the clients' cameras follow; a live edit does not pull a camera the user has turned)."""
        old = state.framed
        state.framed = (center, extent)
        return not (old is not None and np.linalg.norm(center - old[0]) <= 0.3 * extent
                    and 0.7 <= extent / old[1] <= 1.4)

    def _frame_camera(self, c: _Client, center: np.ndarray, extent: float, move: bool) -> None:
        """Aim the client's camera at the mechanism (centre and size) from above: its "Reset View" pose always,
        the camera itself when ``move``."""
        position = center + np.array([0.0, 0.0, 1.6 * extent])
        look = (float(center[0]), float(center[1]), float(center[2]))
        pos = (float(position[0]), float(position[1]), float(position[2]))
        up = (0.0, 1.0, 0.0)
        if move:
            c.handle.camera.position = pos  # (first: setting the position shifts the look-at point with it)
            c.handle.camera.look_at = look
            c.handle.camera.up_direction = up
            c.framed = True
        conn = getattr(c.handle, "_websock_connection", None)
        if conn is not None:  # the client's own "Reset View" pose (viser's initial-camera messages, to it alone)
            for msg in (_messages.SetCameraLookAtMessage(look, initial=True),
                        _messages.SetCameraPositionMessage(pos, initial=True),
                        _messages.SetCameraUpDirectionMessage(up, initial=True)):
                # a slot of its own in viser's message window: it must not supersede a camera move sent with it
                object.__setattr__(msg, "_cached_redundancy_key", f"{type(msg).__name__}_initial")
                conn.queue_message(msg)

    def _draw(self, c: _Client, result: Result, loads: list[dict[str, Any]], move_camera: bool) -> None:
        scene = c.handle.scene
        f = LENGTH_UNITS.get(result.units.get("length", "m"), 1.0)
        xs = np.concatenate([np.asarray(ln.undeformed["x"]) for ln in result.links]) * f
        ys = np.concatenate([np.asarray(ln.undeformed["y"]) for ln in result.links]) * f
        extent = float(max(np.ptp(xs), np.ptp(ys), 1e-9))
        mscale = max((ln.max_abs_M for ln in result.links), default=0.0)
        self._frame_camera(c, *_target(result), move_camera)
        with c.handle.atomic():
            scene.reset()
            for ln in result.links:
                und = _segments(np.asarray(ln.undeformed["x"]) * f, np.asarray(ln.undeformed["y"]) * f)
                scene.add_line_segments(f"/cmech/undeformed/{ln.id}", und, GREY, thickness=0.004 * extent)
                s = ln.samples
                seg = _segments(np.asarray(s.x) * f, np.asarray(s.y) * f)
                m = np.asarray(s.M)
                mid = 0.5 * (m[1:] + m[:-1])
                cols = moment_colors(mid, mscale)
                colors = np.stack([cols, cols], axis=1)
                scene.add_line_segments(f"/cmech/deformed/{ln.id}", seg, colors, thickness=0.008 * extent)
            grounded = {r.joint for r in result.reactions}
            for j in result.joints:
                scene.add_icosphere(f"/cmech/joints/{j.id}", radius=0.012 * extent,
                                    color=GROUND if j.id in grounded else JOINT, position=(j.x * f, j.y * f, 0.0))
            for k, ld in enumerate(loads):
                fx, fy = ld.get("Fx") or 0.0, ld.get("Fy") or 0.0
                norm = float(np.hypot(fx, fy))
                if norm == 0.0:
                    continue
                j = result.joint(ld["joint"])
                tip = np.array([j.x * f, j.y * f, 0.0])
                tail = tip - 0.15 * extent * np.array([fx, fy, 0.0]) / norm
                scene.add_arrows(f"/cmech/loads/{k}", np.stack([tail, tip])[None, :, :], LOAD,
                                 shaft_radius=0.003 * extent, head_radius=0.008 * extent, head_length=0.02 * extent)

    def stop(self) -> None:
        self.server.stop()
