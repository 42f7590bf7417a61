"""The viser view: one scene (and sweep slider) per session, checked through headless viser clients."""

import time
from urllib.parse import parse_qs, urlparse

import pytest
from fastapi.testclient import TestClient
from serving import ViserClient, wait_until
from specs import sixbar

from server import Limits, SceneView, create_app
from solver import solve, sweep


@pytest.fixture(scope="module")
def view():
    v = SceneView(port=0)
    yield v
    v.stop()


def _client(view: SceneView, session: str) -> ViserClient:
    c = ViserClient(view.port, f"/cmech/{session}" if session else "/")
    assert wait_until(lambda: any(view._clients[cid].handle is not None for cid in view.clients(session)), 5.0)
    c.read()
    return c


def test_scene_has_joints_links_and_loads(view):
    a = _client(view, "scene-a")
    spec = sixbar(Fy=1.0)
    view.show(solve(spec).compute_link_fields(), spec["loads"], session="scene-a")
    a.read()
    names = a.names()
    for j in ("J1", "J2", "J6"):
        assert f"/cmech/joints/{j}" in names
    for ln in ("L1", "L5"):
        assert f"/cmech/undeformed/{ln}" in names and f"/cmech/deformed/{ln}" in names
    assert "/cmech/loads/0" in names
    a.close()


def test_two_sessions_see_only_their_own_scene_and_slider(view):
    a, b = _client(view, "tab-a"), _client(view, "tab-b")
    view.show(solve(sixbar(Fy=0.5)).compute_link_fields(), [], session="tab-a")
    frames = [fr.compute_link_fields() for fr in sweep(sixbar(Fy=0.0), field="Fy", stop=1.0, steps=4).frames]
    view.show_frames(frames, session="tab-b")
    assert view.wait_drawn(view.drawn + 1)
    a.read()
    b.read()
    assert "/cmech/deformed/L2" in a.names() and "/cmech/deformed/L2" in b.names()
    assert not a.sliders(), "a tab sees another tab's sweep slider"
    (slider,) = b.sliders()
    assert slider["props"]["label"] == "sweep frame" and slider["props"]["max"] == 3
    before = len(a.messages)
    view.select_frame("tab-b", 1)  # what moving B's slider does
    assert any(m.get("name") == "/cmech/deformed/L2" for m in b.read())
    a.read()
    assert len(a.messages) == before  # nothing reached A
    a.close()
    b.close()


def test_results_are_drawn_off_the_request_path_newest_first(view):
    # show_soon returns at once; the view's thread draws the newest of a burst (older ones are skipped)
    c = _client(view, "burst")
    results = [solve(sixbar(Fy=f)).compute_link_fields() for f in (0.2, 0.4, 0.6)]
    before = view.drawn
    t0 = time.perf_counter()
    for r in results:
        view.show_soon(r, [], session="burst")
    assert time.perf_counter() - t0 < 0.05
    assert view.wait_drawn(before + 1)
    assert view.drawn - before <= 3
    c.read()
    assert "/cmech/deformed/L2" in c.names()
    c.close()


def test_a_session_without_a_client_waits_for_one(view):
    # nothing is drawn (or parsed) for a session nobody watches; a client that connects later is drawn its latest
    before = view.drawn
    view.show_soon(solve(sixbar(Fy=0.3)).compute_link_fields().model_dump_json(), [], session="later")
    time.sleep(0.2)
    assert view.drawn == before
    c = ViserClient(view.port, "/cmech/later")
    assert wait_until(lambda: "/cmech/joints/J3" in (c.read(0.1) and c.names()), 5.0)
    c.close()


def test_the_camera_frames_the_mechanism(view):
    # the client's camera (and its "Reset View" pose) looks at the mechanism's centre from above, at about its size
    c = _client(view, "camera")
    res = solve(sixbar(Fy=1.0)).compute_link_fields()
    view.show(res, [], session="camera")
    c.read()
    xs = [j.x for j in res.joints]
    ys = [j.y for j in res.joints]
    size = max(max(xs) - min(xs), max(ys) - min(ys))
    for initial in (False, True):
        look = [m["look_at"] for m in c.messages if m["type"] == "SetCameraLookAtMessage" and m["initial"] == initial]
        pos = [m["position"] for m in c.messages if m["type"] == "SetCameraPositionMessage" and m["initial"] == initial]
        assert look and pos, f"no camera pose (initial={initial})"
        assert min(xs) <= look[-1][0] <= max(xs) and min(ys) <= look[-1][1] <= max(ys)
        assert 0.5 * size <= pos[-1][2] - look[-1][2] <= 5 * size
    c.close()


def test_the_api_gives_each_session_its_own_view(view):
    # the editor asks /api/viser for its view's URL: the session (cookie, header or query) is in its websocket path,
    # and the session's solves are drawn there only
    with TestClient(create_app(scene=view, limits=Limits(processes=0))) as browser:
        first = browser.get("/api/viser")
        assert "cmech_session" in first.headers.get("set-cookie", "")
        key = browser.cookies["cmech_session"]
        url = first.json()["url"]
        ws = parse_qs(urlparse(url).query)["websocket"][0]
        assert urlparse(ws).path == f"/cmech/{key}"
        other = TestClient(browser.app, headers={"X-Cmech-Session": "other-tab"})
        assert urlparse(parse_qs(urlparse(other.get("/api/viser").json()["url"]).query)["websocket"][0]).path \
            == "/cmech/other-tab"
        mine, theirs = _client(view, key), _client(view, "other-tab")
        before = view.drawn
        assert browser.post("/api/solve", json=sixbar(Fy=0.8)).status_code == 200
        assert view.wait_drawn(before + 1)
        mine.read()
        theirs.read()
        assert "/cmech/joints/J2" in mine.names() and not theirs.names()
        mine.close()
        theirs.close()
