"""The viser 3D view: joints, undeformed and deformed links, load arrows, sweep frames."""

from __future__ import annotations

import logging
import threading
from typing import Any

import numpy as np
import viser

from solver import Result
from solver._units import LENGTH_UNITS

__all__ = ["SceneView", "moment_colors"]

GREY = (150, 150, 150)
JOINT = (40, 40, 40)
GROUND = (20, 90, 200)
LOAD = (20, 160, 60)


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


class SceneView:
    """A viser server showing the latest result (and, after a sweep, its frames).

    Parameters
    ----------
    host, port : str, int
        Where viser's own client is served (it is shown in the editor's 3D tab).
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8081):
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.host, self.port = host, self.server.get_port()
        self._lock = threading.Lock()
        self._frames: list[Result] = []
        self._slider: Any = None
        self._pending: tuple[Result, list[dict[str, Any]]] | None = None
        self._framed: tuple[np.ndarray, float] | None = None  # the camera's last target: centre, extent (m)
        self._wake = threading.Condition()
        self._drawn = 0  # results drawn by the background thread (tests wait on it)
        threading.Thread(target=self._draw_newest, name="cmech-viser", daemon=True).start()

    def show_soon(self, result: Result, loads: list[dict[str, Any]] | None = None) -> None:
        """Draw ``result`` on the view's own thread, off the request path; a newer result replaces one not yet
        drawn (a live drag sends many)."""
        with self._wake:
            self._pending = (result, loads or [])
            self._wake.notify()

    def _draw_newest(self) -> None:
        while True:
            with self._wake:
                while self._pending is None:
                    self._wake.wait()
                result, loads = self._pending
                self._pending = None
            try:
                self.show(result, loads)
            except Exception:  # noqa: BLE001 - a drawing failure must not end the view's thread
                logging.getLogger("cmech.viser").exception("drawing a result in the 3D view failed")
            with self._wake:
                self._drawn += 1
                self._wake.notify_all()

    def wait_drawn(self, count: int, timeout: float = 10.0) -> bool:
        """Until ``count`` results have been drawn by :meth:`show_soon` (or ``timeout`` s)."""
        with self._wake:
            return self._wake.wait_for(lambda: self._drawn >= count, timeout)

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    def show(self, result: Result, loads: list[dict[str, Any]] | None = None) -> None:
        """Replace the scene with one result (positions in metres)."""
        with self._lock:
            self._draw(result, loads or [])

    def show_frames(self, frames: list[Result]) -> None:
        """Show sweep frames with a slider to step through them."""
        if not frames:
            return
        with self._lock:
            self._frames = frames
            if self._slider is not None:
                self._slider.remove()
            self._slider = self.server.gui.add_slider("sweep frame", min=0, max=len(frames) - 1, step=1,
                                                      initial_value=len(frames) - 1)

            @self._slider.on_update
            def _(_event: Any) -> None:
                with self._lock:
                    self._draw(self._frames[int(self._slider.value)], [])

            self._draw(frames[-1], [])

    def _frame_camera(self, xs: np.ndarray, ys: np.ndarray, result: Result, f: float) -> None:
        """Aim the camera at the mechanism (undeformed and deformed, metres) from above: the initial and
        "Reset View" pose always, the connected clients' cameras only when the mechanism moved or changed size
        noticeably (a live edit does not pull a camera the user has turned)."""
        dx = np.concatenate([xs, [j.x * f for j in result.joints]])
        dy = np.concatenate([ys, [j.y * f for j in result.joints]])
        center = np.array([0.5 * (dx.min() + dx.max()), 0.5 * (dy.min() + dy.max()), 0.0])
        extent = float(max(np.ptp(dx), np.ptp(dy), 1e-9))
        position = center + np.array([0.0, 0.0, 1.6 * extent])
        cam = self.server.initial_camera
        cam.look_at = tuple(center)
        cam.position = tuple(position)
        cam.up = (0.0, 1.0, 0.0)
        old = self._framed
        self._framed = (center, extent)
        if old is not None and np.linalg.norm(center - old[0]) <= 0.3 * extent and 0.7 <= extent / old[1] <= 1.4:
            return
        for client in self.server.get_clients().values():
            client.camera.look_at = tuple(center)
            client.camera.position = tuple(position)
            client.camera.up_direction = (0.0, 1.0, 0.0)

    def _draw(self, result: Result, loads: list[dict[str, Any]]) -> None:
        scene = self.server.scene
        f = LENGTH_UNITS.get(result.units.get("length", "m"), 1.0)
        xs = np.concatenate([np.asarray(ln.undeformed["x"]) for ln in result.links]) * f
        ys = np.concatenate([np.asarray(ln.undeformed["y"]) for ln in result.links]) * f
        extent = float(max(np.ptp(xs), np.ptp(ys), 1e-9))
        mscale = max((ln.max_abs_M for ln in result.links), default=0.0)
        self._frame_camera(xs, ys, result, f)
        with self.server.atomic():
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
            arrows = []
            for k, ld in enumerate(loads):
                fx, fy = ld.get("Fx") or 0.0, ld.get("Fy") or 0.0
                norm = float(np.hypot(fx, fy))
                if norm == 0.0:
                    continue
                j = result.joint(ld["joint"])
                tip = np.array([j.x * f, j.y * f, 0.0])
                tail = tip - 0.15 * extent * np.array([fx, fy, 0.0]) / norm
                arrows.append((k, np.stack([tail, tip])))
            for k, pts in arrows:
                scene.add_arrows(f"/cmech/loads/{k}", pts[None, :, :], LOAD, shaft_radius=0.003 * extent,
                                 head_radius=0.008 * extent, head_length=0.02 * extent)

    def scene_names(self) -> list[str]:
        """Names of the scene nodes, read through viser's scene serializer (for tests)."""
        ser = self.server.get_scene_serializer()
        names = [msg.get("name", "") for _, msg in ser._messages if isinstance(msg, dict)]
        ser.serialize()
        return [n for n in names if n]

    def stop(self) -> None:
        self.server.stop()
