"""The editor as a designer uses it (issue 10, section 4): each test reproduces one defect seen in
Chromium or drives one of the features added for it. Shares the session's server and browser."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from webtools import TIMEOUT, click_world, open_spec_file, post_json, spec_of, tid, wait_current

CANTILEVER = {
    "name": "cantilever",
    "joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "B", "x": 1.0, "y": 0.0}],
    "links": [{"id": "L1", "start": "A", "end": "B", "EI": 1.0}],
    "loads": [{"joint": "B", "Fy": 0.5}],
}


def boxes(pg, selector: str) -> list[list[float]]:
    return pg.evaluate(
        "sel => [...document.querySelectorAll(sel)].map(el => { const r = el.getBoundingClientRect();"
        " return [r.left, r.top, r.right, r.bottom]; })",
        selector,
    )


# ------------------------------------------------------------------ 1. uncommitted tool-bar fields


def test_tool_fields_are_read_at_click_time(page):
    wait_current(page)
    page.click(tid("tool-load"))
    page.fill(tid("opt-Fx"), "2")  # typed, neither Enter nor blur
    page.fill(tid("opt-Fy"), "0")
    n = len(spec_of(page)["loads"])
    click_world(page, 0.0, 0.4)  # J3
    loads = spec_of(page)["loads"]
    assert len(loads) == n + 1 and loads[-1] == {"joint": "J3", "Fx": 2}
    # slider directions of the Ground tool, and EI of the Link tool
    page.click(tid("tool-ground"))
    page.select_option(tid("opt-ground"), "slider")
    page.fill(tid("opt-slider-dx"), "0")
    page.fill(tid("opt-slider-dy"), "1")
    click_world(page, 0.0, 0.4)
    j3 = next(j for j in spec_of(page)["joints"] if j["id"] == "J3")
    assert j3["ground"] == {"slider": [0, 1]}
    page.click(tid("tool-link"))
    page.fill(tid("opt-EI"), "0.7")
    click_world(page, 0.0, 0.4)
    click_world(page, 0.5889, 0.06)
    assert spec_of(page)["links"][-1]["EI"] == 0.7


# ------------------------------------------------------------------ 2. status of a sweep frame, empty sweep panel


def test_status_describes_the_shown_sweep_frame(page, tmp_path):
    spec = CANTILEVER | {"name": "sweep with failures", "solver": {"max_iterations": 2, "continuation": False}}
    open_spec_file(page, tmp_path / "s.json", spec)
    wait_current(page)
    assert page.text_content(tid("status")).startswith("converged")
    page.click(tid("tab-sweep"))
    page.fill(tid("sweep-stop"), "30")
    page.fill(tid("sweep-steps"), "4")
    page.press(tid("sweep-steps"), "Tab")
    page.click(tid("sweep-run"))
    page.wait_for_function("window.cmech.sweep().done && !window.cmech.sweep().running", timeout=TIMEOUT)
    # the last frame (Fy = 30, 2 iterations, no continuation) failed: the status says so, not "converged"
    status = page.text_content(tid("status"))
    assert status.startswith("FAILED") and "sweep frame 4/4" in status
    assert "B.Fy = 30 N" in page.text_content(tid("sweep-showing"))
    assert "no convergence" in page.text_content(tid("status-message"))
    page.fill(tid("sweep-slider"), "0")
    assert page.text_content(tid("status")).startswith("converged")
    assert "B.Fy = 0 N" in page.text_content(tid("sweep-showing"))
    page.click(tid("sweep-hide"))
    assert page.locator(tid("sweep-showing")).count() == 0


def test_empty_sweep_panel_has_no_null(page):
    page.click(tid("new"))
    page.click(tid("tab-sweep"))
    text = page.text_content(tid("sweep"))
    assert "null" not in text and "undefined" not in text and "?" not in text
    assert page.is_disabled(tid("sweep-run"))
    assert "add a load" in page.text_content(tid("sweep-empty"))


def test_sweep_axis_names_the_load_before_a_run(page):
    page.select_option(tid("examples"), "bistable_arch")
    page.wait_for_function("window.cmech.spec().joints.some(j => j.id === 'Jm')", timeout=TIMEOUT)
    page.click(tid("tab-sweep"))
    labels = page.locator(f"{tid('sweep-plot')} text").all_text_contents()
    assert not any(".?" in t for t in labels), labels
    assert any(t.startswith("Jm.F") and "(swept)" in t for t in labels), labels


# ------------------------------------------------------------------ 3. errors of an unsupported mechanism


def test_error_labels_do_not_overlap_and_stay_inside(page, tmp_path):
    spec = {
        "name": "no ground",
        "joints": [{"id": "A", "x": 0.0, "y": 0.0}, {"id": "B", "x": 1.0, "y": 0.0}, {"id": "C", "x": 2.0, "y": 0.0}],
        "links": [{"id": "L1", "start": "A", "end": "B", "EI": 1.0}, {"id": "L2", "start": "B", "end": "C", "EI": 1.0}],
        "loads": [{"joint": "C", "Fy": 1.0}],
    }
    open_spec_file(page, tmp_path / "ng.json", spec)
    page.wait_for_function("window.cmech.errors().length > 0 && !window.cmech.busy()", timeout=TIMEOUT)
    errors = page.evaluate("window.cmech.errors()")
    assert any("under-constrained" in e["message"] for e in errors)
    # the canvas shows every error the server sent, laid out without overlap, inside the canvas
    page.set_viewport_size({"width": 1000, "height": 700})
    page.wait_for_timeout(100)
    marks = boxes(page, ".canvas-error text.err-text")
    assert len(marks) == len(errors)
    canvas = boxes(page, tid("canvas"))[0]
    for m in marks:
        assert canvas[0] <= m[0] and m[2] <= canvas[2] + 0.5 and canvas[1] <= m[1] and m[3] <= canvas[3] + 0.5, (
            m,
            canvas,
        )
    for i, a in enumerate(marks):
        for b in marks[i + 1 :]:
            assert a[2] <= b[0] or b[2] <= a[0] or a[3] <= b[1] or b[3] <= a[1], (a, b)


# ---------------------------------------------------------- 4. tool reset, properties on select, Ctrl+Z in a field


def test_loading_an_example_resets_the_tool(page):
    page.click(tid("tool-load"))
    page.select_option(tid("examples"), "bistable_arch")
    page.wait_for_function("window.cmech.spec().joints.some(j => j.id === 'Jm')", timeout=TIMEOUT)
    assert page.evaluate("window.cmech.tool()") == "select"


def test_selecting_shows_properties_from_any_tab(page):
    wait_current(page)
    for tab in ("results", "sweep", "table"):
        page.click(tid(f"tab-{tab}"))
        page.click(tid("item-link-1"))
        assert page.is_visible(tid("properties")), tab
        assert page.text_content(tid("prop-title")) == "Link L2"
        page.click(tid(f"tab-{tab}"))
        click_world(page, 0.5889, 0.06)  # J4 on the canvas
        assert page.text_content(tid("prop-title")) == "Joint J4", tab


def test_ctrl_z_in_a_field_commits_and_undoes(page):
    wait_current(page)
    page.click(tid("item-link-0"))
    ei = spec_of(page)["links"][0]["EI"]
    page.click(tid("prop-EI"))
    page.fill(tid("prop-EI"), "0.55")  # typed, not committed
    page.keyboard.press("Control+z")
    assert spec_of(page)["links"][0]["EI"] == ei
    assert page.input_value(tid("prop-EI")) == str(ei)
    assert page.evaluate("document.activeElement.dataset.testid") == "prop-EI"
    page.keyboard.press("Control+Shift+z")  # what was typed comes back
    assert spec_of(page)["links"][0]["EI"] == 0.55
    assert page.input_value(tid("prop-EI")) == "0.55"
    # with nothing typed, Ctrl+Z in a field undoes the last edit of the mechanism
    page.click(tid("prop-length"))
    page.keyboard.press("Control+z")
    assert spec_of(page)["links"][0]["EI"] == ei
    assert page.input_value(tid("prop-EI")) == str(ei)
    # typing that is not a number is discarded, the spec untouched
    history = page.evaluate("window.cmech.history()")
    page.fill(tid("prop-EI"), "abc")
    page.keyboard.press("Control+z")
    assert page.input_value(tid("prop-EI")) == str(ei)
    assert page.evaluate("window.cmech.history()") == history
    page.keyboard.press("?")  # not typed into a field: the help opens
    page.keyboard.press("Escape")
    page.click(tid("help-button"))
    assert "Ctrl" in page.text_content(tid("help")) and "in a field" in page.text_content(tid("help"))


# ------------------------------------------------------------------ 5. units convert


def test_changing_units_converts_the_spec(page, base_url, tmp_path):
    spec = CANTILEVER | {
        "name": "units",
        "links": [{"id": "L1", "start": "A", "end": "B", "EI": 1.0, "line_load": {"qy": "-2*(1-u)"}}],
        "loads": [{"joint": "B", "Fy": 0.5, "M": 0.1}],
        "checks": {"B.dy": {"min": 0.1, "max": 0.9}},
    }
    open_spec_file(page, tmp_path / "u.json", spec)
    wait_current(page)
    dy_m = page.evaluate("window.cmech.result().joints[1].dy")
    view = page.evaluate("window.cmech.view()")
    page.click(".outline-spec")
    page.select_option(tid("prop-units.length"), "mm")
    s = spec_of(page)
    assert s["units"] == {"length": "mm", "force": "N"}
    assert (s["joints"][1]["x"], s["links"][0]["EI"]) == (1000, 1e6)
    assert s["loads"][0] == {"joint": "B", "Fy": 0.5, "M": 100}
    assert s["links"][0]["line_load"]["qy"] == "0.001*(-2*(1-u))"
    assert s["checks"]["B.dy"] == {"min": 100, "max": 900}
    # the picture stays where it was
    assert page.evaluate("window.cmech.view()")["k"] == pytest.approx(view["k"] / 1000)
    page.select_option(tid("prop-units.force"), "kN")
    s = spec_of(page)
    assert s["loads"][0]["Fy"] == 0.0005 and s["links"][0]["EI"] == 1000
    page.click(tid("solve"))
    wait_current(page)
    res = page.evaluate("window.cmech.result()")
    assert res["units"] == {"length": "mm", "force": "kN"}
    assert res["joints"][1]["dy"] == pytest.approx(1000 * dy_m, rel=1e-9)  # the same mechanism
    code, ref = post_json(f"{base_url}/api/solve", s)
    assert code == 200 and ref["joints"][1]["dy"] == pytest.approx(res["joints"][1]["dy"], rel=1e-12)
    page.keyboard.press("Escape")
    page.keyboard.press("Control+z")
    page.keyboard.press("Control+z")
    assert spec_of(page) == json.loads(json.dumps(spec))  # undone: the spec as it was opened
    assert page.text_content(tid("coord-unit")) == "m"


# ------------------------------------------------------------------ 6. responsive layout, re-fit, touch


def joints_inside(pg) -> bool:
    rect = boxes(pg, tid("canvas"))[0]
    pts = pg.evaluate("window.cmech.spec().joints.map(j => window.cmech.toClient(j.x, j.y))")
    return all(rect[0] <= x <= rect[2] and rect[1] <= y <= rect[3] for x, y in pts)


def test_narrow_window_refits_and_scale_refits(page):
    wait_current(page)
    page.set_viewport_size({"width": 800, "height": 700})
    page.wait_for_function("window.cmech.view().w < 700", timeout=TIMEOUT)
    rect = boxes(page, tid("canvas"))[0]
    assert rect[2] - rect[0] >= 480  # was 290 px
    assert joints_inside(page)
    k800 = page.evaluate("window.cmech.view().k")
    page.set_viewport_size({"width": 1400, "height": 860})
    page.wait_for_function("window.cmech.view().w > 700", timeout=TIMEOUT)
    assert page.evaluate("window.cmech.view().k") > k800  # fitted again to the wider canvas
    # a large deformation scale: the view fits the drawn shape again
    page.fill(tid("scale"), "25")
    page.press(tid("scale"), "Enter")
    page.wait_for_timeout(100)
    rect = boxes(page, tid("canvas"))[0]
    for b in boxes(page, "[data-testid^='deformed-']"):
        assert rect[0] - 1 <= b[0] and b[2] <= rect[2] + 1 and rect[1] - 1 <= b[1] and b[3] <= rect[3] + 1, (b, rect)


def touches(pg):
    """send(kind, points): raw touch events through one CDP session (Playwright has taps, not touch drags)."""
    cdp = pg.context.new_cdp_session(pg)

    def send(kind: str, points: list[tuple[float, float]]) -> None:
        cdp.send(
            "Input.dispatchTouchEvent",
            {"type": kind, "touchPoints": [{"x": x, "y": y, "id": i} for i, (x, y) in enumerate(points)]},
        )

    return send


@pytest.fixture
def phone(browser, base_url, request):
    from conftest import open_page

    yield from open_page(
        browser,
        base_url,
        request,
        viewport={"width": 390, "height": 844},
        has_touch=True,
        is_mobile=True,
        device_scale_factor=2,
    )


def test_phone_canvas_is_visible_and_takes_taps_and_drags(phone):
    pg = phone
    wait_current(pg)
    rect = boxes(pg, tid("canvas"))[0]
    assert rect[0] >= -1 and rect[2] <= 391 and rect[2] - rect[0] >= 360
    assert rect[1] < 300 and rect[3] - rect[1] >= 300 and rect[3] <= 844  # on the first screen, most of it
    assert joints_inside(pg)
    x, y = pg.evaluate("window.cmech.toClient(0.5889, 0.06)")
    pg.touchscreen.tap(x + 6, y + 5)  # a finger is never exact
    assert pg.evaluate("window.cmech.selection()") == {"kind": "joint", "index": 3}
    # drag the joint with a finger
    touch = touches(pg)
    touch("touchStart", [(x, y)])
    for k in range(1, 6):
        touch("touchMove", [(x + 8 * k, y - 6 * k)])
    touch("touchEnd", [])
    j4 = spec_of(pg)["joints"][3]
    assert (j4["x"], j4["y"]) != (0.5889, 0.06) and j4["x"] > 0.5889
    assert pg.evaluate("window.cmech.history()")["undo"] == 1
    # two fingers pinch: zoom in
    k0 = pg.evaluate("window.cmech.view().k")
    cx, cy = (rect[0] + rect[2]) / 2, (rect[1] + rect[3]) / 2
    touch("touchStart", [(cx - 40, cy), (cx + 40, cy)])
    touch("touchMove", [(cx - 80, cy), (cx + 80, cy)])
    touch("touchEnd", [])
    assert pg.evaluate("window.cmech.view().k") == pytest.approx(2 * k0, rel=0.05)
    # the joint tool: a tap on empty space adds a joint
    pg.tap(tid("tool-joint"))
    n = len(spec_of(pg)["joints"])
    pg.touchscreen.tap(rect[0] + 30, rect[3] - 40)
    assert len(spec_of(pg)["joints"]) == n + 1


# ------------------------------------------------------------------ 7. accessibility

UNLABELED = """() => [...document.querySelectorAll('input, select, textarea')].filter(el => el.type !== 'hidden'
  && !(el.labels && el.labels.length) && !el.getAttribute('aria-label') && !el.getAttribute('aria-labelledby'))
  .map(el => el.dataset.testid || el.outerHTML.slice(0, 60))"""


def test_every_input_has_a_label(page):
    wait_current(page)
    seen = 0
    for step in [
        "item-joint-0",
        "item-link-0",
        "item-load-0",
        "tool-link",
        "tool-ground",
        "tool-load",
        "tool-measure",
        "tab-results",
        "tab-sweep",
        "tab-params",
        "tab-table",
    ]:
        page.click(tid(step))
        if step == "tool-ground":
            page.select_option(tid("opt-ground"), "slider")
        assert page.evaluate(UNLABELED) == [], step
        seen = max(seen, page.evaluate("document.querySelectorAll('input, select, textarea').length"))
    assert seen > 22


def test_outline_by_keyboard(page):
    wait_current(page)
    assert page.locator("#outline li.item[tabindex='0']").count() == 1  # one tab stop
    page.focus(tid("item-joint-0"))
    page.keyboard.press("ArrowDown")
    assert page.evaluate("document.activeElement.dataset.testid") == "item-joint-1"
    page.keyboard.press("Enter")
    assert page.evaluate("window.cmech.selection()") == {"kind": "joint", "index": 1}
    assert page.evaluate("document.activeElement.dataset.testid") == "item-joint-1"  # kept across the re-render
    page.keyboard.press("End")
    page.keyboard.press(" ")
    n = len(spec_of(page)["loads"])
    assert page.evaluate("window.cmech.selection()") == {"kind": "load", "index": n - 1}
    page.keyboard.press("Home")
    page.keyboard.press("Shift+Enter")  # adds to the selection
    assert len(page.evaluate("window.cmech.selected()")) == 2
    assert page.get_attribute(tid("item-joint-0"), "aria-selected") == "true"


# ------------------------------------------------------------------ 8. internal forces named for users


def test_internal_forces_are_named(page):
    wait_current(page)
    page.click(tid("tab-results"))
    heads = page.locator(f"{tid('links-table')} th")
    texts = heads.all_text_contents()
    assert "Fx [N]" in texts and "Fy [N]" in texts and not any(t.startswith(("h ", "v ")) for t in texts)
    fx = heads.nth(texts.index("Fx [N]"))
    assert "Thesis notation: h" in fx.get_attribute("title")
    page.click(tid("item-link-0"))
    props = page.text_content(tid("properties"))
    assert "internal force Fx" in props and "axial N" in props and "shear V" in props
    res = page.evaluate("window.cmech.result()")
    n = res["links"][0]["samples"]["N"]
    assert page.text_content(tid("sel-N")).startswith(page.evaluate("x => window.cmech.fmt(x)", n[0]))


# ------------------------------------------------------------------ 9. parameter table


def test_parameter_table_edits_every_item(page):
    wait_current(page)
    page.click(tid("tab-params"))
    spec = spec_of(page)
    assert page.locator(f"{tid('params-joints')} tbody tr").count() == len(spec["joints"])
    assert page.locator(f"{tid('params-links')} tbody tr").count() == len(spec["links"])
    assert page.locator(f"{tid('params-loads')} tbody tr").count() == len(spec["loads"])
    assert page.input_value(tid("param-joint-3-x")) == page.evaluate("String(window.cmech.spec().joints[3].x)")
    page.fill(tid("param-joint-3-x"), "0.6")
    page.press(tid("param-joint-3-x"), "Tab")
    page.fill(tid("param-link-1-EI"), "0.45")
    page.press(tid("param-link-1-EI"), "Enter")
    page.fill(tid("param-link-2-section.h"), "0.002")  # an EI link gets a section: E, b come next
    page.press(tid("param-link-2-section.h"), "Enter")
    page.fill(tid("param-load-0-Fx"), "0.25")
    page.press(tid("param-load-0-Fx"), "Enter")
    page.select_option(tid("param-joint-1-ground"), "pinned")
    s = spec_of(page)
    assert s["joints"][3]["x"] == 0.6 and s["links"][1]["EI"] == 0.45 and s["loads"][0]["Fx"] == 0.25
    assert s["links"][2]["section"] == {"h": 0.002} and "EI" not in s["links"][2]
    assert s["joints"][1]["ground"] == "fixed" and s["joints"][1]["type"] == "revolute"
    assert page.is_visible(tid("params"))  # still on the table
    page.keyboard.press("Escape")
    for _ in range(5):  # each cell was one edit
        page.keyboard.press("Control+z")
    assert spec_of(page) == spec
    # the server's errors mark the cell they name: the half-made section has no E
    page.keyboard.press("Control+Shift+z")
    page.keyboard.press("Control+Shift+z")
    page.keyboard.press("Control+Shift+z")
    page.click(tid("solve"))
    page.wait_for_function("window.cmech.errors().length > 0 && !window.cmech.busy()", timeout=TIMEOUT)
    assert "invalid" in (page.get_attribute(tid("param-link-2-section.E"), "class") or "")
    assert "modulus E" in page.get_attribute(tid("param-link-2-section.E"), "title")
    # a row selects its item without leaving the table
    page.click(f"{tid('param-row-link-1')} td.id")
    assert page.evaluate("window.cmech.selection()") == {"kind": "link", "index": 1}
    assert "active" in page.get_attribute(tid("param-row-link-1"), "class")


# ------------------------------------------------------------------ 10. shareable URL


def test_copy_link_opens_the_same_spec(page, browser, base_url, request):
    from conftest import open_page

    wait_current(page)
    page.click(tid("item-link-0"))
    page.fill(tid("prop-EI"), "0.37")
    page.press(tid("prop-EI"), "Enter")
    spec = spec_of(page)
    page.click(tid("share"))
    page.wait_for_selector(f"{tid('share-dialog')}[open]", timeout=TIMEOUT)
    url = page.input_value(tid("share-url"))
    assert url.startswith(f"{base_url}/#spec=") and page.evaluate("location.href") == url
    compressed = page.evaluate(
        "(() => { try { new CompressionStream('deflate-raw'); return true } catch { return false } })()"
    )
    assert compressed and len(url) < len(json.dumps(spec))  # deflate-raw in Chromium: shorter than the JSON
    gen = open_page(browser, base_url, request, path=url[len(base_url) :])
    other = next(gen)
    try:
        other.wait_for_function("window.cmech.spec().links[0].EI === 0.37", timeout=TIMEOUT)
        assert spec_of(other) == spec
        wait_current(other)
        assert other.evaluate("window.cmech.history()")["undo"] == 0
    finally:
        gen.close()
    # a plain (uncompressed) base64url link opens too
    plain = page.evaluate(
        "s => btoa(JSON.stringify(s)).replace(/\\+/g, '-').replace(/\\//g, '_').replace(/=+$/, '')", CANTILEVER
    )
    page.evaluate("h => { location.hash = h; }", f"#spec={plain}")
    page.wait_for_function("window.cmech.spec().name === 'cantilever'", timeout=TIMEOUT)
    assert spec_of(page) == CANTILEVER


# ------------------------------------------------------------------ 11. measure tool


def test_measure_distance_and_angle_undeformed_and_deformed(page):
    wait_current(page)
    page.keyboard.press("m")
    assert page.evaluate("window.cmech.tool()") == "measure"
    spec = spec_of(page)
    j2, j3 = spec["joints"][1], spec["joints"][2]
    click_world(page, j2["x"], j2["y"])
    assert "second point" in page.text_content(tid("measure-readout"))
    click_world(page, j3["x"], j3["y"])
    text = page.text_content(tid("measure-readout"))
    fmt = lambda v, d=5: page.evaluate("([x, d]) => window.cmech.fmt(x, d)", [v, d])  # noqa: E731
    d0 = math.hypot(j3["x"] - j2["x"], j3["y"] - j2["y"])
    a0 = math.degrees(math.atan2(j3["y"] - j2["y"], j3["x"] - j2["x"]))
    assert f"undeformed {fmt(d0)} m at {fmt(a0, 4)}°" in text
    res = {j["id"]: j for j in page.evaluate("window.cmech.result()")["joints"]}
    d1 = math.hypot(res["J3"]["x"] - res["J2"]["x"], res["J3"]["y"] - res["J2"]["y"])  # the result's positions
    a1 = math.degrees(math.atan2(res["J3"]["y"] - res["J2"]["y"], res["J3"]["x"] - res["J2"]["x"]))
    assert f"deformed {fmt(d1)} m at {fmt(a1, 4)}°" in text
    assert page.locator(tid("measure-undeformed")).count() == 1 and page.locator(tid("measure-deformed")).count() == 1
    assert fmt(d1) in page.text_content(tid("measure-deformed"))
    # a grid point does not move: measured from J2 to (0, 0.2)
    click_world(page, j2["x"], j2["y"])
    click_world(page, 0.0, 0.2)
    text = page.text_content(tid("measure-readout"))
    d1 = math.hypot(0.0 - res["J2"]["x"], 0.2 - res["J2"]["y"])
    assert f"deformed {fmt(d1)} m" in text
    assert spec_of(page) == spec  # measuring edits nothing
    page.keyboard.press("Escape")
    page.wait_for_selector(tid("measure-undeformed"), state="detached", timeout=TIMEOUT)


# ------------------------------------------------------------------ 12. multi-select, box select, copy and paste


def test_box_select_delete_copy_paste(page):
    wait_current(page)
    spec = spec_of(page)
    view = page.evaluate("window.cmech.view()")
    # a box around J4 and J6 (and so L5 and nothing else)
    a = page.evaluate("window.cmech.toClient(0.06, 0.13)")
    b = page.evaluate("window.cmech.toClient(0.66, -0.02)")
    page.mouse.move(*a)
    page.mouse.down()
    page.mouse.move((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)
    assert page.locator(tid("select-box")).count() == 1
    page.mouse.move(*b)
    page.mouse.up()
    sel = page.evaluate("window.cmech.selected()")
    assert sorted((s["kind"], s["index"]) for s in sel) == [("joint", 3), ("joint", 5), ("link", 4)]
    assert "3 items selected" in page.text_content(tid("selection-count"))
    assert page.evaluate("window.cmech.view()") == view  # a drag on empty space no longer pans
    # Shift+click adds J3, Shift+click again takes it out
    click_world(page, 0.0, 0.4, modifiers=["Shift"])
    assert len(page.evaluate("window.cmech.selected()")) == 4
    click_world(page, 0.0, 0.4, modifiers=["Shift"])
    assert len(page.evaluate("window.cmech.selected()")) == 3
    # copy, paste twice: fresh ids, offset positions, links follow their new joints
    page.keyboard.press("Control+c")
    page.keyboard.press("Control+v")
    s1 = spec_of(page)
    new = s1["joints"][len(spec["joints"]) :]
    assert [j["id"] for j in new] == ["J7", "J8"]
    assert s1["links"][-1]["id"] == "L6" and {s1["links"][-1]["start"], s1["links"][-1]["end"]} == {"J7", "J8"}
    assert new[0]["x"] > spec["joints"][3]["x"] and new[0]["y"] < spec["joints"][3]["y"]
    assert len(page.evaluate("window.cmech.selected()")) == 3  # the pasted items
    page.keyboard.press("Control+v")
    assert [j["id"] for j in spec_of(page)["joints"][-2:]] == ["J9", "J10"]
    page.keyboard.press("Delete")  # deletes the whole (pasted) selection in one step
    assert spec_of(page) == s1
    page.keyboard.press("Control+z")
    page.keyboard.press("Control+z")
    page.keyboard.press("Control+z")
    assert spec_of(page) == spec
    # dragging one joint of a selection moves them all
    click_world(page, 0.5889, 0.06)
    click_world(page, 0.0889, 0.06, modifiers=["Shift"])
    start = page.evaluate("window.cmech.toClient(0.5889, 0.06)")
    page.mouse.move(*start)
    page.mouse.down()
    for k in range(1, 5):
        page.mouse.move(start[0] + 10 * k, start[1])
    page.mouse.up()
    s2 = spec_of(page)
    dx4 = s2["joints"][3]["x"] - spec["joints"][3]["x"]
    assert dx4 > 0 and s2["joints"][5]["x"] - spec["joints"][5]["x"] == pytest.approx(dx4, abs=1e-9)
    assert page.evaluate("window.cmech.history()")["undo"] == 1  # one step for the drag of both


# ------------------------------------------------------------------ 13. DXF export


def parse_dxf(text: str) -> list[tuple[int, str]]:
    lines = text.split("\r\n")
    assert lines[-1] == "" and len(lines) % 2 == 1
    return [(int(lines[i]), lines[i + 1]) for i in range(0, len(lines) - 1, 2)]


def test_dxf_outline_with_section_thickness(page, tmp_path):
    spec = {
        "name": "dxf",
        "units": {"length": "mm", "force": "N"},
        "joints": [
            {"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"},
            {"id": "B", "x": 40.0, "y": 0.0},
            {"id": "C", "x": 40.0, "y": 30.0},
        ],
        "links": [
            {"id": "L1", "start": "A", "end": "B", "section": {"E": 2000.0, "b": 5.0, "h": 1.0}},
            {"id": "L2", "start": "B", "end": "C", "EI": 1000.0},
        ],
        "loads": [{"joint": "C", "Fx": 0.2}],
    }
    open_spec_file(page, tmp_path / "dxf.json", spec)
    wait_current(page)
    res = page.evaluate("window.cmech.result()")
    with page.expect_download() as dl:
        page.click(tid("export-dxf"))
    assert dl.value.suggested_filename == "dxf.dxf"
    pairs = parse_dxf(Path(dl.value.path()).read_bytes().decode())
    assert pairs[0] == (0, "SECTION") and pairs[-1] == (0, "EOF")
    sections = [pairs[i + 1][1] for i, p in enumerate(pairs) if p == (0, "SECTION")]
    assert sections == ["HEADER", "CLASSES", "TABLES", "BLOCKS", "ENTITIES", "OBJECTS"]
    assert sum(1 for p in pairs if p == (0, "ENDSEC")) == len(sections)
    head = pairs[: pairs.index((0, "ENDSEC"))]
    assert (1, "AC1015") in head and head[head.index((9, "$INSUNITS")) + 1] == (70, "4")  # mm
    layers = [next(v for c, v in pairs[i + 1 :] if c == 2) for i, p in enumerate(pairs) if p == (0, "LAYER")]
    assert {"UNDEFORMED", "DEFORMED"} <= set(layers)
    # entities: per link and layer one LWPOLYLINE; the sectioned link a closed outline of 2 n vertices, h apart
    start = pairs.index((2, "ENTITIES"))
    ents, cur = [], None
    for code, value in pairs[start + 1 : pairs.index((0, "ENDSEC"), start)]:
        if code == 0:
            cur = {"type": value, "xy": []}
            ents.append(cur)
        elif code == 8:
            cur["layer"] = value
        elif code in (90, 70):
            cur[code] = int(value)
        elif code == 10:
            cur["xy"].append([float(value)])
        elif code == 20:
            cur["xy"][-1].append(float(value))
    assert [e["type"] for e in ents] == ["LWPOLYLINE"] * 4
    n1, n2 = len(res["links"][0]["samples"]["x"]), len(res["links"][1]["samples"]["x"])
    und1, def1, und2, def2 = ents
    assert (und1["layer"], def1["layer"], und2["layer"], def2["layer"]) == (
        "UNDEFORMED",
        "DEFORMED",
        "UNDEFORMED",
        "DEFORMED",
    )
    assert def1[90] == len(def1["xy"]) == 2 * n1 and def1[70] == 1  # closed outline
    assert def2[90] == len(def2["xy"]) == n2 and def2[70] == 0  # centre line: no section thickness
    tip, back = def1["xy"][n1 - 1], def1["xy"][n1]  # both offsets at the link's end: h apart
    assert math.dist(tip, back) == pytest.approx(1.0, rel=1e-6)
    mid = [(a + b) / 2 for a, b in zip(def1["xy"][0], def1["xy"][-1], strict=True)]
    assert mid == pytest.approx([res["links"][0]["samples"]["x"][0], res["links"][0]["samples"]["y"][0]], abs=1e-9)
    assert def2["xy"][-1] == pytest.approx([res["joints"][2]["x"], res["joints"][2]["y"]], abs=1e-6)
    assert und1["xy"][0][1] == pytest.approx(0.5) and und1["xy"][-1][1] == pytest.approx(-0.5)


# ------------------------------------------------------------------ 14. sweep playback and video


def test_sweep_playback_and_webm(page, tmp_path):
    open_spec_file(page, tmp_path / "c.json", CANTILEVER)
    wait_current(page)
    page.click(tid("tab-sweep"))
    page.fill(tid("sweep-stop"), "1.5")
    page.fill(tid("sweep-steps"), "5")
    page.press(tid("sweep-steps"), "Tab")
    page.click(tid("sweep-run"))
    page.wait_for_function("window.cmech.sweep().done && !window.cmech.sweep().running", timeout=TIMEOUT)
    page.fill(tid("sweep-slider"), "0")
    page.evaluate("""() => { window.__shown = []; let started = false; const t = setInterval(() => {
        const s = window.cmech.sweep(); started ||= s.playing;
        if (started) window.__shown.push(s.shown);
        if (started && !s.playing) { clearInterval(t); window.__played = true; }
      }, 20); }""")
    page.click(tid("sweep-play"))
    assert page.text_content(tid("sweep-play")).endswith("Pause")
    page.wait_for_function("window.__played === true", timeout=TIMEOUT)
    seen = [
        s
        for i, s in enumerate(page.evaluate("window.__shown"))
        if i == 0 or s != page.evaluate("window.__shown")[i - 1]
    ]
    assert seen == [0, 1, 2, 3, 4]  # every frame in order, then it stops at the last
    assert "frame 5/5" in page.text_content(tid("sweep-frame"))
    with page.expect_download(timeout=TIMEOUT) as dl:
        page.click(tid("sweep-video"))
    data = Path(dl.value.path()).read_bytes()
    assert data[:4] == b"\x1aE\xdf\xa3" and b"webm" in data[:64]  # EBML header, WebM doc type
    assert page.evaluate("window.cmech.sweep().video.frames") == 5 and len(data) > 1000


# ------------------------------------------------------------------ 15. stress colouring, safety factor, material

MATERIALS = {
    "aluminium 7075-T6": {"E": 71.7e9, "nu": 0.33, "rho": 2810, "yield_strength": 503e6, "fatigue_strength": 159e6},
    "spring steel": {"E": 206e9, "nu": 0.29, "rho": 7850, "yield_strength": 1.2e9, "fatigue_strength": None},
}


def test_stress_colouring_safety_factor_and_material(browser, base_url, request, tmp_path):
    from conftest import open_page
    from webtools import get

    try:  # the server's library; until GET /api/materials exists, the contract's answer stands in for it
        served = json.loads(get(f"{base_url}/api/materials"))
    except OSError:
        served = None
    gen = open_page(browser, base_url, request)
    page = next(gen)
    try:
        if served is None:
            page.route("**/api/materials", lambda route: route.fulfill(json=MATERIALS))
            page.reload()
            page.wait_for_selector("body[data-ready='1']", timeout=TIMEOUT)
        library = served or MATERIALS
        name = next(n for n, m in library.items() if m.get("yield_strength"))
        spec = {
            "name": "flexure",
            "units": {"length": "mm", "force": "N"},
            "joints": [
                {"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"},
                {"id": "B", "x": 50.0, "y": 0.0},
                {"id": "C", "x": 50.0, "y": 20.0},
            ],
            "links": [
                {
                    "id": "L1",
                    "start": "A",
                    "end": "B",
                    "section": {"E": 70000.0, "b": 5.0, "h": 0.5, "yield_strength": 100.0},
                },
                {"id": "L2", "start": "B", "end": "C", "EI": 1e5},
            ],
            "loads": [{"joint": "C", "Fy": 0.5}],
        }
        open_spec_file(page, tmp_path / "f.json", spec)
        wait_current(page)
        res = page.evaluate("window.cmech.result()")
        l1 = res["links"][0]
        assert l1["samples"]["stress"] and l1["safety_factor"] == pytest.approx(100.0 / l1["max_stress"])
        assert l1["safety_factor"] < 1  # 119 MPa against 100: it yields
        # the band shows the stress, with its legend
        assert page.get_attribute(tid("legend"), "data-field") == "stress"
        assert "fibre stress σ [N/mm²]" in page.text_content(tid("legend"))
        assert page.locator(f"{tid('stress-bands')} polyline").count() > 0
        sf = page.evaluate("x => window.cmech.fmt(x, 3)", l1["safety_factor"])
        assert f"L1 yields: safety {sf}" == page.text_content(tid("unsafe-L1"))
        page.select_option(tid("band"), "M")
        page.wait_for_function(
            "document.querySelector(`[data-testid='legend']`).dataset.field === 'M'", timeout=TIMEOUT
        )
        # the results: safety factor per link, below 1 in red
        page.click(tid("tab-results"))
        assert page.text_content(tid("link-L1-safety")) == sf
        assert "unsafe" in page.get_attribute(tid("link-L1-safety"), "class")
        assert page.text_content(tid("link-L2-safety")) == "–"
        # a library material: the section's E and yield strength come from it
        page.click(tid("item-link-0"))
        options = page.locator(f"{tid('prop-section.material')} option").all_text_contents()
        assert name in options
        page.select_option(tid("prop-section.material"), name)
        sec = spec_of(page)["links"][0]["section"]
        assert sec["material"] == name and "E" not in sec and "yield_strength" not in sec
        e_mm = library[name]["E"] * 1e-6  # Pa -> N/mm²
        assert page.get_attribute(tid("prop-section.E"), "placeholder").startswith(
            page.evaluate("x => String(Number(x.toPrecision(6)))", e_mm)
        )
        page.click(tid("solve"))
        wait_current(page)
        l1 = page.evaluate("window.cmech.result()")["links"][0]
        assert l1["yield_strength"] == pytest.approx(library[name]["yield_strength"] * 1e-6)
        assert page.text_content(tid("sel-safety")) == page.evaluate("x => window.cmech.fmt(x, 3)", l1["safety_factor"])
    finally:
        gen.close()
