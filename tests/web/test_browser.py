"""The editor in headless Chromium, driven as a new user would (Playwright, sync API).

Starts ``cmech serve --no-viser`` on a free port (or uses ``CMECH_WEB_URL`` when set),
builds the thesis six-bar (Ch. 5 Example 2) by clicks, solves it and compares the
displayed tip displacement with ``POST /api/solve``; drags a joint in live mode; undo/redo;
loads an example; enters a bad EI and finds the error next to the link; a failed solve;
a short sweep; the exports. A failing test leaves a screenshot in /tmp.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest
from webtools import (
    TIMEOUT,
    click_world,
    free_port,
    number,
    open_spec_file,
    serve,
    tid,
    wait_current,
)
from webtools import get as _get
from webtools import post_json as _post_json

SIXBAR_JOINTS = [  # id, x, y, fixed
    ("J1", -0.0889, 0.06, True),
    ("J2", -0.5889, 0.06, False),
    ("J3", 0.0, 0.4, False),
    ("J4", 0.5889, 0.06, False),
    ("J5", 0.0, 0.0, True),
    ("J6", 0.0889, 0.06, True),
]
SIXBAR_LINKS = [("L1", "J1", "J2"), ("L2", "J2", "J3"), ("L3", "J5", "J3"), ("L4", "J4", "J3"), ("L5", "J6", "J4")]


# ------------------------------------------------------------------ tests

def test_default_example_loads_and_solves(page, base_url):
    wait_current(page)
    assert page.text_content(tid("status")).startswith("converged")
    spec = page.evaluate("window.cmech.spec()")
    served = json.loads(_get(f"{base_url}/api/examples/ch5_ex2_sixbar"))
    assert {k: spec[k] for k in served} == served
    assert page.locator("[data-testid^='deformed-']").count() == len(spec["links"])
    assert "N·m" in page.text_content(tid("legend"))


def test_build_sixbar_by_clicks_and_solve(page, base_url):
    page.click(tid("new"))
    page.click(tid("tool-joint"))
    for _, x, y, _ in SIXBAR_JOINTS:  # typed coordinates: exact values
        page.fill(tid("coord-x"), str(x))
        page.fill(tid("coord-y"), str(y))
        page.click(tid("add-joint-at"))
    page.click(tid("tool-ground"))
    page.select_option(tid("opt-ground"), "clamped")
    for _, x, y, fixed in SIXBAR_JOINTS:
        if fixed:
            click_world(page, x, y)
    page.click(tid("tool-link"))
    page.fill(tid("opt-EI"), "0.3")
    page.press(tid("opt-EI"), "Enter")
    pos = {j: (x, y) for j, x, y, _ in SIXBAR_JOINTS}
    for _, a, b in SIXBAR_LINKS:
        click_world(page, *pos[a])
        click_world(page, *pos[b])
    page.click(tid("tool-load"))
    page.select_option(tid("opt-load-kind"), "force")
    page.fill(tid("opt-Fx"), "0")
    page.press(tid("opt-Fx"), "Tab")
    page.fill(tid("opt-Fy"), "1")
    page.press(tid("opt-Fy"), "Enter")
    click_world(page, *pos["J2"])

    spec = page.evaluate("window.cmech.spec()")
    assert [(j["id"], j["x"], j["y"], j.get("ground") == "fixed") for j in spec["joints"]] == SIXBAR_JOINTS
    assert [(ln["id"], ln["start"], ln["end"], ln["EI"]) for ln in spec["links"]] == [
        (*link, 0.3) for link in SIXBAR_LINKS]
    assert spec["loads"] == [{"joint": "J2", "Fy": 1}]

    page.click(tid("solve"))
    wait_current(page)
    assert page.text_content(tid("status")).startswith("converged")
    status, expected = _post_json(f"{base_url}/api/solve", spec)
    assert status == 200 and expected["status"] == "converged"
    want = next(j for j in expected["joints"] if j["id"] == "J4")["dy"]
    page.click(tid("tool-select"))
    click_world(page, *pos["J4"])
    shown = number(page.text_content(tid("tip-dy")))
    assert shown == pytest.approx(want, rel=1e-4)  # displayed with 5 significant digits
    assert number(page.text_content(tid("joint-J4-dy"))) == pytest.approx(want, rel=1e-4)
    assert "m" in page.text_content(tid("tip-readout"))


def test_live_drag_resolves(page):
    wait_current(page)
    page.check(tid("live"))
    wait_current(page)
    before = page.evaluate("window.cmech.result().joints.find(j => j.id === 'J4')")
    start = page.evaluate("window.cmech.toClient(0.5889, 0.06)")
    end = page.evaluate("window.cmech.toClient(0.64, 0.10)")
    page.mouse.move(*start)
    page.mouse.down()
    for k in range(1, 9):
        page.mouse.move(start[0] + (end[0] - start[0]) * k / 8, start[1] + (end[1] - start[1]) * k / 8)
        page.wait_for_timeout(30)
    page.mouse.up()
    wait_current(page)
    j4 = next(j for j in page.evaluate("window.cmech.spec()")["joints"] if j["id"] == "J4")
    assert (j4["x"], j4["y"]) != (0.5889, 0.06)
    after = page.evaluate("window.cmech.result().joints.find(j => j.id === 'J4')")
    assert after["x"] - after["dx"] == pytest.approx(j4["x"], abs=1e-12)
    assert after["x"] != pytest.approx(before["x"], abs=1e-6)
    stats = page.evaluate("window.cmech.liveStats()")
    assert stats["received"] >= 2
    assert page.evaluate("window.cmech.history()")["undo"] == 1  # the whole drag is one undo step


def test_undo_redo(page):
    wait_current(page)
    n0 = len(page.evaluate("window.cmech.spec()")["joints"])
    page.click(tid("tool-joint"))
    click_world(page, 0.3, 0.3)
    page.fill(tid("coord-x"), "0.2")
    page.fill(tid("coord-y"), "-0.1")
    page.press(tid("coord-y"), "Enter")
    assert len(page.evaluate("window.cmech.spec()")["joints"]) == n0 + 2
    page.click(tid("canvas"), position={"x": 5, "y": 5}, button="middle")  # focus away from inputs
    page.keyboard.press("Control+z")
    assert len(page.evaluate("window.cmech.spec()")["joints"]) == n0 + 1
    page.keyboard.press("Control+z")
    assert len(page.evaluate("window.cmech.spec()")["joints"]) == n0
    page.keyboard.press("Control+Shift+z")
    assert len(page.evaluate("window.cmech.spec()")["joints"]) == n0 + 1
    page.click(tid("undo"))
    assert len(page.evaluate("window.cmech.spec()")["joints"]) == n0
    page.click(tid("redo"))
    page.click(tid("redo"))
    joints = page.evaluate("window.cmech.spec()")["joints"]
    assert len(joints) == n0 + 2 and (joints[-1]["x"], joints[-1]["y"]) == (0.2, -0.1)
    # delete with the keyboard, undo brings the joint back
    page.keyboard.press("Escape")
    click_world(page, 0.2, -0.1)
    page.keyboard.press("Delete")
    assert len(page.evaluate("window.cmech.spec()")["joints"]) == n0 + 1
    page.keyboard.press("Control+z")
    assert len(page.evaluate("window.cmech.spec()")["joints"]) == n0 + 2


def test_examples_menu(page, base_url):
    wait_current(page)
    names = [ex["name"] for ex in json.loads(_get(f"{base_url}/api/examples"))]
    other = next(n for n in names if n != "ch5_ex2_sixbar")
    served = json.loads(_get(f"{base_url}/api/examples/{other}"))
    page.select_option(tid("examples"), other)
    page.wait_for_function("name => window.cmech.spec().name === name", arg=served.get("name", "unnamed"),
                           timeout=TIMEOUT)
    wait_current(page)
    spec = page.evaluate("window.cmech.spec()")
    assert {k: spec[k] for k in served} == served


def test_bad_value_shows_error_next_to_link(page):
    wait_current(page)
    page.click(tid("item-link-0"))
    page.fill(tid("prop-EI"), "-0.3")
    page.press(tid("prop-EI"), "Enter")
    page.click(tid("solve"))
    page.wait_for_selector(tid("item-error-link-0"), timeout=TIMEOUT)
    assert "EI" in page.text_content(tid("item-error-link-0"))
    assert page.locator(tid("canvas-error-link-0")).count() == 1
    assert "> 0" in page.text_content(tid("field-error-EI"))
    assert page.locator("[data-testid^='deformed-']").count() == 0  # no stale shape shown as current
    assert page.text_content(tid("status")).startswith("spec has")
    # fixing it clears the error
    page.fill(tid("prop-EI"), "0.3")
    page.press(tid("prop-EI"), "Enter")
    page.keyboard.press("Escape")  # leave the field, then the S shortcut solves
    page.keyboard.press("s")
    wait_current(page)
    assert page.locator(tid("item-error-link-0")).count() == 0


def test_failed_solve_greys_out_the_shape(page):
    wait_current(page)
    spec = page.evaluate("window.cmech.spec()")
    page.click(tid("item-load-0"))
    page.fill(tid("prop-Fy"), "40")
    page.press(tid("prop-Fy"), "Enter")
    page.click(".outline-spec")  # nothing selected: the mechanism's settings
    page.fill(tid("prop-solver.max_iterations"), "1")
    page.press(tid("prop-solver.max_iterations"), "Enter")
    page.uncheck(tid("prop-solver.continuation"))
    page.click(tid("solve"))
    wait_current(page)
    if page.evaluate("window.cmech.result().status") == "converged":
        pytest.skip(f"the solver converged in one iteration for {spec['name']}; no failure to show")
    assert page.text_content(tid("status")).startswith("FAILED")
    assert page.locator(tid("status-residual")).is_visible()
    assert "failed" in page.get_attribute("[data-testid^='deformed-']", "class")
    assert "Solve failed" in page.text_content(tid("canvas-banner"))


def test_sweep_plots_and_steps_frames(page):
    wait_current(page)
    page.click(tid("tab-sweep"))
    page.fill(tid("sweep-stop"), "1")
    page.press(tid("sweep-stop"), "Tab")
    page.fill(tid("sweep-steps"), "6")
    page.press(tid("sweep-steps"), "Tab")
    page.click(tid("sweep-run"))
    page.wait_for_function("window.cmech.sweep().done && !window.cmech.sweep().running", timeout=TIMEOUT)
    assert page.evaluate("window.cmech.sweep().frames") == 6
    assert page.locator(tid("sweep-curve")).count() == 1
    assert "N/m" in page.text_content(tid("sweep-stiffness"))
    page.fill(tid("sweep-slider"), "2")
    assert "frame 3/6" in page.text_content(tid("sweep-frame"))


def test_exports(page):
    wait_current(page)
    with page.expect_download() as dl:
        page.click(tid("export-svg"))
    assert Path(dl.value.path()).read_text().startswith("<?xml")
    with page.expect_download() as dl:
        page.click(tid("export-csv"))
    assert "joint,x,y,dx,dy,rotation" in Path(dl.value.path()).read_text()
    with page.expect_download() as dl:
        page.click(tid("export-png"))
    assert Path(dl.value.path()).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with page.expect_download() as dl:
        page.click(tid("save"))
    assert json.loads(Path(dl.value.path()).read_text()) == page.evaluate("window.cmech.spec()")


def test_3d_tab_without_viser_says_so(page):
    page.click(tid("tab-3d"))
    page.wait_for_function("document.querySelector(\"[data-testid='viser-message']\").textContent !== ''",
                           timeout=TIMEOUT)
    if page.evaluate("fetch('/api/viser').then(r => r.json()).then(d => d.url)"):
        pytest.skip("this server runs viser; see test_3d_tab_shows_the_scene")
    assert "3D view is not running" in page.text_content(tid("viser-message"))


def test_3d_tab_shows_the_scene(browser):
    image = pytest.importorskip("PIL.Image", reason="the blank-canvas check reads the screenshot with Pillow")
    viser_port = free_port()
    with serve("--viser-port", str(viser_port)) as url:
        context = browser.new_context(viewport={"width": 1400, "height": 860})
        pg = context.new_page()
        try:
            pg.goto(f"{url}/")
            pg.wait_for_selector("body[data-ready='1']", timeout=TIMEOUT)
            wait_current(pg)
            pg.click(tid("tab-3d"))
            # viser's client for this session, on the viser port (the URL may carry the session's websocket)
            pg.wait_for_function("port => { const src = document.querySelector(\"[data-testid='viser-frame']\").src;"
                                 " try { return new URL(src).port === String(port); } catch { return false; } }",
                                 arg=viser_port, timeout=TIMEOUT)
            canvas = pg.frame_locator(tid("viser-frame")).locator("canvas").first
            canvas.wait_for(timeout=TIMEOUT)
            png = canvas.screenshot()  # slow (~15 s): viser's client starts up on software WebGL
            pixels = image.open(io.BytesIO(png)).convert("RGB")
            colours = pixels.getcolors(maxcolors=1 << 16)
            assert colours is None or len(colours) > 8, "the WebGL canvas is blank"
            # a second tab of the same browser has its own session, so its own scene: another viser URL
            src = pg.get_attribute(tid("viser-frame"), "src")
            sid = pg.evaluate("window.cmech.session()")
            other = context.new_page()
            other.goto(f"{url}/")
            other.wait_for_selector("body[data-ready='1']", timeout=TIMEOUT)
            other.click(tid("tab-3d"))
            other.wait_for_function("document.querySelector(\"[data-testid='viser-frame']\").src !== ''",
                                    timeout=TIMEOUT)
            src2 = other.get_attribute(tid("viser-frame"), "src")
            sid2 = other.evaluate("window.cmech.session()")
            assert sid != sid2 and sid in src and sid2 in src2 and src != src2, (src, src2)
        except Exception:
            pg.screenshot(path="/tmp/cmech-web-test_3d_tab_shows_the_scene.png")
            raise
        finally:
            context.close()


def test_unstable_equilibrium_is_marked(page, tmp_path):
    # a straight column at 1.5 times its Euler load with the stable path off: the solver keeps the straight
    # equilibrium, and the editor says plainly that it is unstable; with the stable path on it buckles
    P = 1.5 * 3.141592653589793**2 / 4
    spec = {"name": "column above the Euler load",
            "joints": [{"id": "J1", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "J2", "x": 1.0, "y": 0.0}],
            "links": [{"id": "L1", "start": "J1", "end": "J2", "EI": 1.0}],
            "loads": [{"joint": "J2", "Fx": -P}], "solver": {"stable_path": False}}
    path = open_spec_file(page, tmp_path / "column.json", spec)
    page.click(tid("solve"))
    wait_current(page)
    assert "UNSTABLE" in page.text_content(tid("status"))
    assert "unstable" in page.get_attribute("[data-testid='deformed-L1']", "class")
    assert "Unstable equilibrium" in page.text_content(tid("canvas-banner"))
    assert "1 negative mode" in page.text_content(tid("status-stability"))
    path.write_text(json.dumps(spec | {"name": "column, stable path", "solver": {}}))
    page.set_input_files(tid("file-input"), str(path))
    page.wait_for_function("window.cmech.spec().name === 'column, stable path'", timeout=TIMEOUT)
    page.click(tid("solve"))
    wait_current(page)
    status = page.text_content(tid("status"))
    assert status.startswith("converged") and "UNSTABLE" not in status
    assert page.text_content(tid("status-stability")).startswith("stable")
    assert "bifurcation" in page.text_content(tid("status-message"))
    res = page.evaluate("window.cmech.result()")
    assert res["stability"]["stable"] is True and abs(res["joints"][1]["dy"]) > 0.1


def test_line_load_and_follower_force(page, base_url, tmp_path):
    # a cantilever given a varying line load in the link panel, then a follower tip force in the load panel;
    # the canvas draws the distributed load and the answer is the API's for the same spec
    spec = {"name": "cantilever, line load",
            "joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "B", "x": 1.0, "y": 0.0}],
            "links": [{"id": "L1", "start": "A", "end": "B", "EI": 1.0}],
            "loads": [{"joint": "B", "Fy": 0.5}]}
    open_spec_file(page, tmp_path / "cantilever.json", spec)
    page.click(tid("item-link-0"))
    page.fill(tid("prop-line_load.qy"), "-2*(1-u)")
    page.press(tid("prop-line_load.qy"), "Enter")
    page.wait_for_function("window.cmech.spec().links[0].line_load?.qy === '-2*(1-u)'", timeout=TIMEOUT)
    assert page.locator(tid("line-load-L1")).count() == 1
    assert "qy = -2*(1-u)" in page.text_content(tid("line-load-L1"))
    page.click(tid("item-load-0"))
    page.check(tid("prop-follower"))
    page.wait_for_function("window.cmech.spec().loads[0].follower === true", timeout=TIMEOUT)
    page.click(tid("solve"))
    wait_current(page)
    shown = page.evaluate("window.cmech.result()")
    code, ref = _post_json(f"{base_url}/api/solve", page.evaluate("window.cmech.spec()"))
    assert code == 200 and ref["status"] == "converged"
    assert shown["joints"][1]["dy"] == pytest.approx(ref["joints"][1]["dy"], abs=1e-12)
    assert "not conservative" in page.text_content(tid("status-message"))
    assert "not assessed" in page.text_content(tid("status-stability"))


def test_api_docs_render_offline(browser, base_url):
    # /docs is Swagger UI served from the package (no CDN); it must render the OpenAPI 3.1 schema's operations
    context = browser.new_context(viewport={"width": 1200, "height": 800})
    pg = context.new_page()
    external: list[str] = []
    pg.on("request", lambda req: external.append(req.url) if not req.url.startswith(base_url) else None)
    pg.goto(f"{base_url}/docs")
    pg.wait_for_selector(".opblock", timeout=TIMEOUT)
    text = pg.text_content("body") or ""
    assert "Unable to render" not in text
    ops = pg.locator(".opblock-summary-path").all_text_contents()
    assert any("/api/solve" in o for o in ops) and any("/api/sweep" in o for o in ops), ops
    assert not external, external
    context.close()
