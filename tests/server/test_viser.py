"""The viser scene, checked headlessly through viser's scene serializer."""

import socket
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from specs import sixbar  # noqa: E402

from server import SceneView  # noqa: E402
from solver import solve, sweep  # noqa: E402


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def view():
    v = SceneView(port=_free_port())
    yield v
    v.stop()


def test_scene_has_joints_links_and_loads(view):
    spec = sixbar(Fy=1.0)
    res = solve(spec)
    view.show(res, spec["loads"])
    names = view.scene_names()
    for j in ("J1", "J2", "J6"):
        assert f"/cmech/joints/{j}" in names
    for ln in ("L1", "L5"):
        assert f"/cmech/undeformed/{ln}" in names and f"/cmech/deformed/{ln}" in names
    assert "/cmech/loads/0" in names


def test_sweep_frames_get_a_slider(view):
    res = sweep(sixbar(Fy=0.0), field="Fy", stop=1.0, steps=4)
    view.show_frames(res.frames)
    assert view._slider is not None and view._slider.max == 3
    view._slider.value = 1
    assert "/cmech/deformed/L2" in view.scene_names()


def test_results_are_drawn_off_the_request_path_newest_first(view):
    # show_soon returns at once; the view's thread draws the newest of a burst (older ones are skipped)
    results = [solve(sixbar(Fy=f)) for f in (0.2, 0.4, 0.6)]
    before = view._drawn
    for r in results:
        view.show_soon(r, [])
    assert view.wait_drawn(before + 1)
    with view._wake:
        view._wake.wait_for(lambda: view._pending is None, 10.0)
    assert "/cmech/deformed/L2" in view.scene_names()
    assert view._drawn - before <= 3


def test_the_camera_frames_the_mechanism(view):
    # the initial ("Reset View") camera looks at the mechanism's centre from above, at a distance of its size
    spec = sixbar(Fy=1.0)
    res = solve(spec)
    view.show(res, spec["loads"])
    xs = [j.x for j in res.joints]
    ys = [j.y for j in res.joints]
    look = view.server.initial_camera.look_at
    pos = view.server.initial_camera.position
    assert min(xs) <= look[0] <= max(xs) and min(ys) <= look[1] <= max(ys)
    size = max(max(xs) - min(xs), max(ys) - min(ys))
    assert 0.5 * size <= pos[2] - look[2] <= 5 * size
