"""The editor's dynamics and arc-length features (issue 11's Animation tab, issue 10 section 4's sweep panel),
and one 3D scene per tab: each test drives the page in Chromium as a user would. Shares the session's server
and browser; the Animation tab is tested against a stand-in for POST /api/simulate in the contract's shape
(streamed in chunks that split lines, held at a gate to see the page mid-stream) and against the real route."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from urllib.parse import urlsplit

import pytest
from test_designer import UNLABELED
from webtools import TIMEOUT, open_spec_file, post_json, spec_of, tid, wait_current

# ------------------------------------------------------------------ a stand-in for POST /api/simulate

# window.__simPlan = {lines: [...], gate: n | null, chunk: bytes, every: ms, status: 200 | 422, detail: [...]}:
# the next POST /api/simulate answers with these NDJSON lines, cut into chunks of `chunk` bytes (which split
# lines) every `every` ms, holding after line `gate` until window.__release(); an abort errors the stream
# (as a real fetch does) and sets window.__aborted. Other requests go to the server.
FAKE_SIMULATE = """
(() => {
  const realFetch = window.fetch.bind(window);
  window.__simRequests = [];
  window.__aborted = false;
  window.fetch = (url, opts = {}) => {
    const plan = window.__simPlan;
    if (!plan || !String(url).includes("/api/simulate")) return realFetch(url, opts);
    window.__simRequests.push({ url: String(url), headers: opts.headers || {}, body: JSON.parse(opts.body) });
    if (plan.status && plan.status !== 200) {
      return Promise.resolve(new Response(JSON.stringify({ detail: plan.detail }),
        { status: plan.status, headers: { "Content-Type": "application/json" } }));
    }
    const enc = new TextEncoder();
    const text = (ls) => ls.map((l) => JSON.stringify(l) + "\\n").join("");
    const gate = plan.gate ?? plan.lines.length;
    const parts = [text(plan.lines.slice(0, gate)), text(plan.lines.slice(gate))];
    let released;
    const gateOpen = new Promise((resolve) => { released = resolve; });
    window.__release = () => released();
    const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
    let stopped = false;
    const body = new ReadableStream({
      async start(controller) {
        opts.signal?.addEventListener("abort", () => {
          window.__aborted = true;
          stopped = true;
          controller.error(new DOMException("The user aborted a request.", "AbortError"));
        });
        for (const [i, part] of parts.entries()) {
          if (i === 1 && plan.gate != null) await gateOpen;
          for (let k = 0; k < part.length && !stopped; k += plan.chunk) {
            controller.enqueue(enc.encode(part.slice(k, k + plan.chunk)));
            await sleep(plan.every);
          }
          if (stopped) return;
        }
        controller.close();
      },
    });
    return Promise.resolve(new Response(body, { status: 200, headers: { "Content-Type": "application/x-ndjson" } }));
  };
})();
"""

DYN_SPEC = {
    "name": "tip mass",
    "analysis": "dynamic",
    "joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "B", "x": 0.4, "y": 0.0, "mass": 0.01}],
    "links": [
        {"id": "rod", "start": "A", "end": "B", "section": {"E": 2e11, "I": 4.909e-14, "A": 7.854e-7, "rho": 7919.0}}
    ],
    "loads": [],
    "gravity": [0.0, -9.81],
    "dynamics": {"time": {"end": 0.5, "step": 0.01}},
}
W = 2 * math.pi / 0.25  # the synthetic motion's angular frequency


def synthetic_frames(n: int = 51, dt: float = 0.01) -> list[dict]:
    """Frames in the contract's shape: B swings on an ellipse, the link is straight from A to B."""
    out = []
    for k in range(n):
        t = round(k * dt, 10)
        bx, by = 0.4 - 0.01 * (1 - math.cos(W * t)), -0.1 * math.sin(W * t)
        xs = [bx * i / 4 for i in range(5)]
        ys = [by * i / 4 for i in range(5)]
        out.append(
            {
                "t": t,
                "joints": {"A": [0.0, 0.0], "B": [bx, by]},
                "links": {
                    "rod": {
                        "x": xs,
                        "y": ys,
                        "psi": [math.atan2(by, bx)] * 5,
                        "M": [0.01 * math.sin(W * t)] * 5,
                        "n0": [0.0, 0.1],
                        "n1": [0.0, 0.1],
                    }
                },
                "reactions": {"A": [0.0, 0.1, 0.0]},
                "energy": {
                    "kinetic_x": 0.001 * math.sin(W * t) ** 2,
                    "kinetic_y": 0.002 * math.sin(W * t) ** 2,
                    "kinetic_rotation": 1e-5,
                    "kinetic_masses": 0.003 * math.sin(W * t) ** 2,
                    "strain": 0.006 * math.cos(W * t) ** 2,
                    "gravity": -0.004 * math.sin(W * t),
                    "work_loads": 0.0,
                    "work_prescribed": 0.0,
                    "balance_error": 1e-6 * t,
                },
                "iterations": 3,
                "residual": 1e-12,
            }
        )
    return out


@pytest.fixture
def sim_page(browser, base_url, request):
    from conftest import open_page

    yield from open_page(browser, base_url, request, init_script=FAKE_SIMULATE)


def open_dynamic(pg, tmp_path: Path, spec: dict = DYN_SPEC) -> None:
    wait_current(pg)
    path = tmp_path / "dyn.json"
    path.write_text(json.dumps(spec))
    pg.set_input_files(tid("file-input"), str(path))
    pg.wait_for_function(f"window.cmech.spec().name === {json.dumps(spec['name'])}", timeout=TIMEOUT)


def anim(pg) -> dict:
    return pg.evaluate("window.cmech.anim()")


# ------------------------------------------------------------------ 1. one 3D scene per tab


def test_each_tab_has_its_own_session(page):
    wait_current(page)
    sid = page.evaluate("window.cmech.session()")
    assert re.fullmatch(r"[0-9a-f]{32}", sid)
    assert page.evaluate("sessionStorage.getItem('cmech-session')") == sid
    # every API request of the tab names its session, the live websocket too
    seen: list[tuple[str, str | None]] = []
    page.on("request", lambda r: seen.append((r.url, r.headers.get("x-cmech-session"))) if "/api/" in r.url else None)
    sockets: list[str] = []
    page.on("websocket", lambda ws: sockets.append(ws.url))
    page.click(tid("solve"))
    wait_current(page)
    page.check(tid("live"))
    wait_current(page)
    page.click(tid("tab-3d"))
    page.wait_for_function(
        "document.querySelector(\"[data-testid='viser-message']\").textContent !== ''"
        " || !document.querySelector(\"[data-testid='viser-frame']\").hidden",
        timeout=TIMEOUT,
    )
    assert any(u.endswith("/api/solve") for u, _ in seen) and any(u.endswith("/api/viser") for u, _ in seen)
    assert all(s == sid for u, s in seen if "/api/live" not in u), seen
    assert sockets and all(u.endswith(f"/api/live?session={sid}") for u in sockets), sockets
    # a second tab of the same browser has its own session; a reload keeps the tab's
    other = page.context.new_page()
    try:
        other.goto(page.url)
        other.wait_for_selector("body[data-ready='1']", timeout=TIMEOUT)
        sid2 = other.evaluate("window.cmech.session()")
        assert re.fullmatch(r"[0-9a-f]{32}", sid2) and sid2 != sid
        # (this server runs without viser: test_3d_tab_shows_the_scene compares the two tabs' viser URLs)
        other.reload()
        other.wait_for_selector("body[data-ready='1']", timeout=TIMEOUT)
        assert other.evaluate("window.cmech.session()") == sid2
    finally:
        other.close()
    # a duplicated tab starts with a copy of its opener's sessionStorage: it takes a session of its own
    dup = page.context.new_page()
    try:
        dup.add_init_script(f"sessionStorage.setItem('cmech-session', '{sid}')")
        dup.goto(page.url)
        dup.wait_for_selector("body[data-ready='1']", timeout=TIMEOUT)
        dup.wait_for_function(f"window.cmech.session() !== '{sid}'", timeout=TIMEOUT)
        assert dup.evaluate("sessionStorage.getItem('cmech-session')") == dup.evaluate("window.cmech.session()")
        assert page.evaluate("window.cmech.session()") == sid
    finally:
        dup.close()


# ------------------------------------------------------------------ 2. dynamic specs in the editor


def test_dynamic_spec_is_edited_in_the_panels(page, tmp_path):
    static = {
        "name": "to animate",
        "joints": [{"id": "A", "x": 0.0, "y": 0.0, "ground": "fixed"}, {"id": "B", "x": 0.4, "y": 0.0}],
        "links": [{"id": "rod", "start": "A", "end": "B", "EI": 0.01}],
        "loads": [{"joint": "B", "Fy": -0.01}],
    }
    open_spec_file(page, tmp_path / "s.json", static)
    wait_current(page)
    page.click(".outline-spec")
    edits = page.evaluate("window.cmech.history()")["undo"]
    page.select_option(tid("prop-analysis"), "dynamic")
    s = spec_of(page)
    assert s["analysis"] == "dynamic" and s["dynamics"] == {"time": {"end": 1, "step": 0.005}}
    assert page.text_content(tid("solve")) == "Simulate" and page.is_disabled(tid("live"))
    for field, value in (
        ("dynamics.time.end", "0.2"),
        ("dynamics.time.step", "0.002"),
        ("dynamics.time.output_every", "5"),
        ("dynamics.newmark.sigma", "0"),
        ("dynamics.damping.mass", "0.5"),
        ("dynamics.damping.stiffness", "0.001"),
    ):
        page.fill(tid(f"prop-{field}"), value)
        page.press(tid(f"prop-{field}"), "Enter")
    page.uncheck(tid("prop-dynamics.rotary_inertia"))
    page.select_option(tid("prop-dynamics.mass_lumping"), "trapezoidal")
    page.select_option(tid("prop-dynamics.newmark"), "pair")
    page.fill(tid("prop-dynamics.newmark.a2"), "0.6")
    page.press(tid("prop-dynamics.newmark.a2"), "Enter")
    page.click(tid("add-preload"))
    page.fill(tid("preload-0-Fy"), "-0.02")
    page.press(tid("preload-0-Fy"), "Enter")
    assert spec_of(page)["dynamics"] == {
        "time": {"end": 0.2, "step": 0.002, "output_every": 5},
        "damping": {"mass": 0.5, "stiffness": 0.001},
        "rotary_inertia": False,
        "mass_lumping": "trapezoidal",
        "newmark": {"a1": 0.505, "a2": 0.6},
        "preload": [{"joint": "B", "Fy": -0.02}],
    }
    # Bossak's scheme by its rho_inf (offered at 0.9); emptied, the default Newmark sigma again
    page.select_option(tid("prop-dynamics.newmark"), "bossak")
    assert spec_of(page)["dynamics"]["newmark"] == {"rho_inf": 0.9}
    page.fill(tid("prop-dynamics.newmark.rho_inf"), "0.8")
    page.press(tid("prop-dynamics.newmark.rho_inf"), "Enter")
    assert spec_of(page)["dynamics"]["newmark"] == {"rho_inf": 0.8}
    page.fill(tid("prop-dynamics.newmark.rho_inf"), "")
    page.press(tid("prop-dynamics.newmark.rho_inf"), "Enter")
    assert "newmark" not in spec_of(page)["dynamics"]
    assert page.input_value(tid("prop-dynamics.newmark")) == "sigma"
    # an initial velocity: a spin about A; emptied again, the block goes
    page.fill(tid("prop-dynamics.initial_velocity.omega"), "2")
    page.press(tid("prop-dynamics.initial_velocity.omega"), "Enter")
    page.select_option(tid("prop-dynamics.initial_velocity.about"), "A")
    assert spec_of(page)["dynamics"]["initial_velocity"] == {"omega": 2, "about": "A"}
    page.select_option(tid("prop-dynamics.initial_velocity.about"), "")
    page.fill(tid("prop-dynamics.initial_velocity.omega"), "")
    page.press(tid("prop-dynamics.initial_velocity.omega"), "Enter")
    assert "initial_velocity" not in spec_of(page)["dynamics"]
    # a point mass at B, the link's mass (an EI link has none: the panel says so and gives it a section)
    page.click(tid("item-joint-1"))
    page.fill(tid("prop-mass"), "0.01")
    page.press(tid("prop-mass"), "Enter")
    page.click(tid("item-link-0"))
    assert "needs its mass" in page.text_content(tid("link-mass"))
    page.click(tid("give-section"))
    link = spec_of(page)["links"][0]
    assert "EI" not in link and link["section"]["rho"] == 7850 and {"E", "b", "h"} <= set(link["section"])
    assert page.text_content(tid("link-mass")).startswith("ρ 7850 kg/m³ · A = b×h = 1.000e-5 m²")
    # the load: a formula in t, then a table of (t, value) rows
    page.click(tid("item-load-0"))
    page.fill(tid("prop-Fy"), "-0.01*sin(2*pi*5*t)")
    page.press(tid("prop-Fy"), "Enter")
    assert spec_of(page)["loads"][0] == {"joint": "B", "Fy": "-0.01*sin(2*pi*5*t)"}
    assert "Fy -0.01*sin(2*pi*5*t) (t)" in page.text_content(tid("item-load-0"))
    page.select_option(tid("prop-Fx-kind"), "table")
    page.fill(tid("prop-Fx-v-1"), "0.02")
    page.press(tid("prop-Fx-v-1"), "Enter")
    page.click(tid("prop-Fx-add"))
    page.fill(tid("prop-Fx-t-2"), "1.5")
    page.press(tid("prop-Fx-t-2"), "Enter")
    assert spec_of(page)["loads"][0]["Fx"] == {"t": [0, 1, 1.5], "value": [0, 0.02, 0.02]}
    page.click(tid("prop-Fx-del-0"))
    assert spec_of(page)["loads"][0]["Fx"] == {"t": [1, 1.5], "value": [0.02, 0.02]}
    # every new field has a label (for screen readers), in each panel and in the Animation tab
    assert page.evaluate(UNLABELED) == []
    for step in (".outline-spec", tid("item-joint-1"), tid("item-link-0"), tid("tab-params"), tid("tab-anim")):
        page.click(step)
        assert page.evaluate(UNLABELED) == [], step
    page.click(tid("tab-2d"))
    page.click(tid("tab-edit"))
    assert page.locator(tid("mass-B")).count() == 1  # the sketch draws the point mass
    # a change of units converts the values in time and the preload too (times and masses are SI)
    page.click(".outline-spec")
    page.select_option(tid("prop-units.force"), "mN")
    s = spec_of(page)
    assert s["loads"][0]["Fx"] == {"t": [1, 1.5], "value": [20, 20]}
    assert s["loads"][0]["Fy"] == "1000*(-0.01*sin(2*pi*5*t))"
    assert s["dynamics"]["preload"] == [{"joint": "B", "Fy": -20}] and s["joints"][1]["mass"] == 0.01
    # every change was one undoable edit: back to the static spec as it was opened
    page.keyboard.press("Escape")
    assert page.evaluate("window.cmech.history()")["undo"] - edits == 29
    for _ in range(29):
        page.keyboard.press("Control+z")
    assert spec_of(page) == static
    page.keyboard.press("Control+Shift+z")
    assert spec_of(page)["analysis"] == "dynamic"


def test_server_field_errors_show_where_they_belong(page, tmp_path):
    bad = DYN_SPEC | {
        "name": "bad dynamic",
        "links": [{"id": "rod", "start": "A", "end": "B", "section": {"E": 2e11, "I": 4.909e-14, "A": 7.854e-7}}],
        "loads": [{"joint": "B", "Fy": "0.1*sin(q)"}],
        "dynamics": {"time": {"end": 0.2, "step": 0.01}, "preload": [{"joint": "B", "Fy": 1, "dy": 0.1}]},
    }
    open_dynamic(page, tmp_path, bad)
    page.keyboard.press("s")  # Simulate: the Animation tab runs it, the server refuses it (422)
    assert page.is_visible(tid("anim"))
    page.wait_for_function("window.cmech.errors().length > 0", timeout=TIMEOUT)
    fields = {e["field"] for e in page.evaluate("window.cmech.errors()")}
    assert "dynamics.preload[0]" in fields
    assert page.locator(tid("anim-error")).count() == len(page.evaluate("window.cmech.errors()"))
    assert "cannot both be given" in page.text_content(tid("item-error-spec"))
    page.click(".outline-spec")
    assert "cannot both be given" in page.text_content(tid("preload-error-0"))
    page.click(tid("preload-0-delete"))
    page.keyboard.press("s")
    page.wait_for_function("window.cmech.errors().some(e => e.field.startsWith('loads[0]'))", timeout=TIMEOUT)
    page.click(tid("item-load-0"))
    assert "unknown name 'q'" in page.text_content(tid("field-error-Fy"))
    assert "needs its mass" in page.text_content(tid("item-error-link-0"))
    page.click(tid("item-link-0"))
    assert "a link in motion needs its mass" in page.text_content(tid("field-error-section"))
    assert "missing ρ" in page.text_content(tid("link-mass"))


# ------------------------------------------------------------------ 3. the Animation tab


def test_animation_streams_plays_and_plots(sim_page, tmp_path):
    pg = sim_page
    open_dynamic(pg, tmp_path)
    frames = synthetic_frames()
    summary = {"status": "completed", "message": "50 Newmark steps of 0.01 s to t = 0.5 s", "time": 0.1, "steps": 50}
    pg.evaluate(
        "plan => { window.__simPlan = plan; }", {"lines": [*frames, summary], "gate": 20, "chunk": 1500, "every": 5}
    )
    pg.click(tid("tab-anim"))
    pg.click(tid("anim-run"))
    # mid-stream: the frames so far are drawn as they arrive, with the progress
    pg.wait_for_function("window.cmech.anim().frames === 20", timeout=TIMEOUT)
    st = anim(pg)
    assert st["running"] and st["follow"] and st["shown"] == 19 and st["t"] == pytest.approx(0.19)
    assert pg.text_content(tid("anim-progress")) == "t = 0.19 / 0.5 s (38 %) · running"
    assert pg.is_disabled(tid("anim-run")) and not pg.is_disabled(tid("anim-stop"))
    pg.wait_for_function(
        "document.querySelector(\"[data-testid='anim-time']\")?.textContent === 't = 0.19 s'", timeout=TIMEOUT
    )
    req = pg.evaluate("window.__simRequests[0]")
    assert urlsplit(req["url"]).path == "/api/simulate" and req["body"] == DYN_SPEC
    assert req["headers"]["X-Cmech-Session"] == pg.evaluate("window.cmech.session()")
    pg.evaluate("window.__release()")
    pg.wait_for_function("!window.cmech.anim().running", timeout=TIMEOUT)
    st = anim(pg)
    assert st["frames"] == 51 and st["status"] == "completed" and st["joint"] == "B"  # the joint with the mass
    assert "completed: 50 Newmark steps" in pg.text_content(tid("anim-status"))
    # scrub: the canvas draws the frame's own joints and samples
    pg.fill(tid("anim-slider"), "7")
    pg.wait_for_function(
        "document.querySelector(\"[data-testid='anim-time']\").textContent === 't = 0.07 s'", timeout=TIMEOUT
    )
    view = anim(pg)["view"]
    bx, by = frames[7]["joints"]["B"]
    circle = pg.locator(tid("anim-joint-B"))
    assert float(circle.get_attribute("cx")) == pytest.approx(view["w"] / 2 + (bx - view["cx"]) * view["k"], abs=0.06)
    assert float(circle.get_attribute("cy")) == pytest.approx(view["h"] / 2 - (by - view["cy"]) * view["k"], abs=0.06)
    assert pg.get_attribute(tid("anim-link-rod"), "data-samples") == "5"
    assert "frame 8/51 · t = 0.07 s · 3 Newton iterations" in pg.text_content(tid("anim-frame"))
    # the plots: B's displacement from t = 0, the energies summed into kinetic and work
    series = pg.evaluate("window.cmech.animSeries()")
    assert [p[1] for p in series["dy"]] == pytest.approx([f["joints"]["B"][1] for f in frames], abs=1e-15)
    assert series["dx"][30][1] == pytest.approx(frames[30]["joints"]["B"][0] - 0.4, abs=1e-15)
    energy = {s["key"]: s["pts"] for s in series["energy"]}
    e30 = frames[30]["energy"]
    assert energy["kinetic"][30][1] == pytest.approx(
        sum(e30[k] for k in ("kinetic_x", "kinetic_y", "kinetic_rotation", "kinetic_masses"))
    )
    assert set(energy) == {"kinetic", "strain", "gravity", "work", "dissipated", "balance"}
    for key in ("dx", "dy"):
        assert pg.get_attribute(tid(f"anim-disp-{key}"), "data-points") == "51"
    assert pg.get_attribute(tid("anim-energy-balance"), "data-points") == "51"
    # play at 1x: real time (0.5 s of motion from frame 0 in about 0.5 s); 4x: four times as fast
    timing = """speed => new Promise(resolve => {
        const sel = document.querySelector("[data-testid='anim-speed']");
        sel.value = speed; sel.dispatchEvent(new Event('change'));
        const slider = document.querySelector("[data-testid='anim-slider']");
        slider.value = 0; slider.dispatchEvent(new Event('input'));
        const shown = []; const t0 = performance.now();
        document.querySelector("[data-testid='anim-play']").click();
        const poll = () => { const s = window.cmech.anim();
          if (shown[shown.length - 1] !== s.shown) shown.push(s.shown);
          if (s.playing) requestAnimationFrame(poll); else resolve({ms: performance.now() - t0, shown}); };
        requestAnimationFrame(poll); })"""
    real = pg.evaluate(timing, "1")
    assert 420 < real["ms"] < 1500 and real["shown"][-1] == 50
    fast = pg.evaluate(timing, "4")
    assert fast["ms"] < 0.6 * real["ms"] and fast["shown"][-1] == 50
    every = pg.evaluate(timing, "max")  # as fast as possible: every frame, one per repaint
    assert every["shown"][0] <= 1 and every["shown"] == list(range(every["shown"][0], 51))
    # loop: past the last frame it starts again, still playing
    pg.select_option(tid("anim-speed"), "4")
    pg.check(tid("anim-loop"))
    pg.click(tid("anim-play"))
    pg.wait_for_function(
        "(() => { const s = window.cmech.anim(); window.__maxShown = Math.max(window.__maxShown ?? 0, s.shown);"
        " return s.playing && window.__maxShown >= 45 && s.shown < 20; })()",
        polling="raf",
        timeout=TIMEOUT,
    )
    pg.click(tid("anim-play"))
    assert not anim(pg)["playing"]
    assert pg.text_content(tid("anim-play")) == "▶ Play"
    with pg.expect_download() as dl:
        pg.click(tid("anim-csv"))
    rows = Path(dl.value.path()).read_text().splitlines()
    assert rows[0].startswith("t,A.x,A.y,B.x,B.y,kinetic_x") and len(rows) == 52


def test_animation_failure_stop_and_refusal(sim_page, tmp_path):
    pg = sim_page
    open_dynamic(pg, tmp_path)
    frames = synthetic_frames(24)
    failed = {
        "status": "failed",
        "message": "the step at t = 0.24 s did not converge: singular pivot",
        "time": 0.1,
        "steps": 23,
    }
    pg.evaluate(
        "plan => { window.__simPlan = plan; }", {"lines": [*frames, failed], "gate": None, "chunk": 4000, "every": 1}
    )
    pg.click(tid("tab-anim"))
    pg.click(tid("anim-run"))
    pg.wait_for_function("!window.cmech.anim().running && window.cmech.anim().status", timeout=TIMEOUT)
    assert pg.text_content(tid("anim-status")) == "FAILED: the step at t = 0.24 s did not converge: singular pivot"
    assert anim(pg)["frames"] == 24  # the frames up to the failure stay, to be played
    # Stop aborts the request (the server sees the client go and stops)
    pg.evaluate(
        "plan => { window.__simPlan = plan; }", {"lines": synthetic_frames(), "gate": 5, "chunk": 900, "every": 1}
    )
    pg.click(tid("anim-run"))
    pg.wait_for_function("window.cmech.anim().frames === 5", timeout=TIMEOUT)
    pg.click(tid("anim-stop"))
    pg.wait_for_function("!window.cmech.anim().running", timeout=TIMEOUT)
    assert pg.evaluate("window.__aborted") is True
    assert anim(pg)["status"] == "stopped" and "stopped at t = 0.04 s" in pg.text_content(tid("anim-status"))
    # a spec the server refuses: its field errors, in the tab and on the items they name
    pg.evaluate(
        "plan => { window.__simPlan = plan; }",
        {
            "status": 422,
            "detail": [{"field": "joints[1].mass", "message": "Input should be greater than or equal to 0"}],
        },
    )
    pg.click(tid("anim-run"))
    pg.wait_for_function("window.cmech.anim().errors.length === 1 && !window.cmech.anim().running", timeout=TIMEOUT)
    assert "joints[1].mass: Input should be greater" in pg.text_content(tid("anim-error"))
    assert "greater than or equal to 0" in pg.text_content(tid("item-error-joint-1"))
    pg.click(tid("item-joint-1"))
    assert "greater than or equal to 0" in pg.text_content(tid("field-error-mass"))


def test_animation_against_the_server(page, base_url, tmp_path):
    code, _ = post_json(f"{base_url}/api/simulate", DYN_SPEC | {"analysis": "forward", "dynamics": None})
    if code in (404, 405):
        pytest.skip("this server has no POST /api/simulate yet")
    spec = DYN_SPEC | {"dynamics": {"time": {"end": 0.1, "step": 0.005}}}
    open_dynamic(page, tmp_path, spec)
    page.click(tid("solve"))  # "Simulate"
    page.wait_for_function("window.cmech.anim().status !== null && !window.cmech.anim().running", timeout=TIMEOUT)
    st = anim(page)
    assert st["status"] == "completed", st
    assert st["frames"] == 21 and st["t"] == pytest.approx(0.1)
    # the frames are the server's: the tip where a direct request puts it
    req = page.context.request.post(
        f"{base_url}/api/simulate", data=json.dumps(spec), headers={"Content-Type": "application/json"}
    )
    lines = [json.loads(x) for x in req.text().splitlines()]
    assert lines[-1]["status"] == "completed"
    tip = page.evaluate("window.cmech.animSeries().dy.at(-1)[1]")
    assert tip == pytest.approx(lines[-2]["joints"]["B"][1] - lines[0]["joints"]["B"][1], rel=1e-9, abs=1e-15)
    assert tip < -1e-3  # the tip mass falls under gravity
    # every frame carries the time the server computed it, so the page measures each one's way to it (issue
    # 11's 50 ms is a speed target: `cmech bench server` measures it; a test asserts no wall-clock time)
    lat = st["latency"]
    if lat is not None:  # (a server that sends computed_at)
        assert lat["n"] == 21 and 0 <= lat["median"] <= lat["max"], lat
    assert page.get_attribute(tid("anim-link-rod"), "data-samples") == str(len(lines[-2]["links"]["rod"]["x"]))
    # a long run stopped after a few frames: the request is aborted
    failed: list[str] = []
    page.on("requestfailed", lambda r: failed.append(r.url) if urlsplit(r.url).path == "/api/simulate" else None)
    page.click(".outline-spec")
    page.fill(tid("prop-dynamics.time.end"), "20")
    page.press(tid("prop-dynamics.time.end"), "Enter")
    page.fill(tid("prop-dynamics.time.output_every"), "5")
    page.press(tid("prop-dynamics.time.output_every"), "Enter")
    page.click(tid("anim-run"))
    page.wait_for_function("window.cmech.anim().frames >= 3", timeout=TIMEOUT)
    page.click(tid("anim-stop"))
    page.wait_for_function("!window.cmech.anim().running", timeout=TIMEOUT)
    assert anim(page)["status"] == "stopped" and anim(page)["t"] < 19
    page.wait_for_timeout(50)
    assert failed, "the request was not aborted"


# ------------------------------------------------------------------ 4. arc-length and displacement control


def load_arch(pg) -> None:
    wait_current(pg)
    pg.select_option(tid("examples"), "bistable_arch")
    pg.wait_for_function("window.cmech.spec().joints.some(j => j.id === 'Jm')", timeout=TIMEOUT)
    wait_current(pg)


def run_sweep(pg) -> dict:
    pg.click(tid("sweep-run"))
    pg.wait_for_function("window.cmech.sweep().done && !window.cmech.sweep().running", timeout=2 * TIMEOUT)
    return pg.evaluate("window.cmech.sweep()")


def test_arclength_sweep_marks_the_limit_points(page, base_url):
    load_arch(page)
    page.click(tid("tab-sweep"))
    page.select_option(tid("sweep-mode"), "arclength")
    assert "limit points" in page.text_content(tid("sweep-mode-hint"))
    page.fill(tid("sweep-stop"), "-1000")
    page.press(tid("sweep-stop"), "Tab")
    sw = run_sweep(page)
    assert sw["mode"] == "arclength" and sw["message"] == "reached the stop value"
    # the same trace as the API's
    req = page.context.request.post(
        f"{base_url}/api/sweep",
        data=json.dumps(
            {
                "spec": page.evaluate("window.cmech.spec()"),
                "load": 0,
                "field": "Fy",
                "start": 0,
                "stop": -1000,
                "steps": 21,
                "arclength": True,
            }
        ),
        headers={"Content-Type": "application/json"},
    )
    lines = [json.loads(x) for x in req.text().splitlines()]
    done = lines[-1]
    assert req.status == 200 and done["type"] == "done" and len(done["turning_points"]) >= 2
    assert sw["values"] == pytest.approx([ln["value"] for ln in lines[:-1]], rel=1e-9)
    assert sw["turning"] == done["turning_points"]
    # the load rises past the first limit point, falls back and rises again: the markers sit at the turns
    values = sw["values"]
    limits = sw["limits"]
    assert len(limits) == len(done["turning_points"])
    first = limits[0]
    # the server locates the limit point between frames: at or beyond the most extreme frame, and close to it
    nearest = min(values[: done["turning_points"][1]])
    assert first["value"] <= nearest + 1e-9 * abs(nearest) and first["value"] == pytest.approx(nearest, rel=0.02)
    assert -400 < first["value"] < -300
    markers = page.locator(f"{tid('sweep-plot')} {tid('limit-point')}")
    assert markers.count() == len(limits)
    assert float(markers.first.get_attribute("data-value")) == pytest.approx(first["value"])
    assert page.text_content(tid("sweep-limits")).startswith(f"{len(limits)} limit points: limit at Fy = ")
    assert page.locator(tid("sweep-offer")).count() == 0


def test_displacement_control_sweeps_the_motion(page, base_url):
    load_arch(page)
    page.click(tid("tab-sweep"))
    page.select_option(tid("sweep-mode"), "displacement")
    assert page.input_value(tid("sweep-field")) == "dy"
    assert page.input_value(tid("sweep-axis-y")) == "Jm.Ry"  # the force is the reaction at the prescribed motion
    assert float(page.input_value(tid("sweep-stop"))) < 0  # the way the force pushes
    page.fill(tid("sweep-stop"), "-0.5")
    page.fill(tid("sweep-steps"), "6")
    page.press(tid("sweep-steps"), "Tab")
    spec = spec_of(page)
    sw = run_sweep(page)
    assert sw["field"] == "dy" and sw["values"] == pytest.approx([0, -0.1, -0.2, -0.3, -0.4, -0.5])
    assert spec_of(page) == spec  # the spec keeps its force: only the sweep prescribes the motion
    # the plot: the reaction at Jm against its prescribed dy
    assert page.input_value(tid("sweep-axis-x")) == "Jm.dy" and page.input_value(tid("sweep-axis-y")) == "Jm.Ry"
    page.fill(tid("sweep-slider"), "3")
    assert "Jm.dy = -0.3 m" in page.text_content(tid("sweep-showing"))
    assert page.text_content(tid("status")).startswith("converged")
    # frame 3 is the solve of the spec with dy = -0.3 prescribed at Jm in place of the force
    prescribed = json.loads(json.dumps(spec))
    prescribed["loads"][0] = {"joint": "Jm", "dy": -0.3}
    code, ref = post_json(f"{base_url}/api/solve", prescribed)
    assert code == 200 and ref["status"] == "converged"
    ry = next(r["Fy"] for r in ref["reactions"] if r["joint"] == "Jm")
    frame3 = page.evaluate("window.cmech.sweepFrame()")
    assert next(r["Fy"] for r in frame3["reactions"] if r["joint"] == "Jm") == pytest.approx(ry, rel=1e-6)
    assert ry < 0  # the force that pushes the apex down
    # the reaction passes its extreme (a limit load of force control) and is marked there
    limits = sw["limits"]
    assert limits and all(lp["kind"] == "limit" for lp in limits)
    assert page.locator(f"{tid('sweep-plot')} {tid('limit-point')}").count() == len(limits)
    assert "limit at reaction" in page.text_content(tid("sweep-limits"))


def test_failed_force_drag_offers_the_arclength_trace(page):
    load_arch(page)
    page.check(tid("live"))
    wait_current(page)
    # drag the force's arrow down to about -400 N: past the limit load (about -343 N) force control fails
    x, y = page.evaluate("window.cmech.handleClient(0)")
    jx, jy = page.evaluate("window.cmech.toClient(0.382598843279, 0.284328313523)")
    page.mouse.move(x, y)
    page.mouse.down()
    for k in range(1, 7):
        page.mouse.move(x, y + (jy + 240 - y) * k / 6)
        page.wait_for_timeout(20)
    page.mouse.up()
    wait_current(page)
    fy = spec_of(page)["loads"][0]["Fy"]
    assert fy < -350
    assert page.text_content(tid("status")).startswith("FAILED")
    assert f"Jm.Fy from 0 to {page.evaluate('x => window.cmech.fmt(x, 4)', fy)} N" in page.text_content(
        tid("trace-offer")
    )
    page.click(tid("trace-arclength"))
    assert page.is_visible(tid("sweep"))
    assert page.input_value(tid("sweep-mode")) == "arclength" and page.input_value(tid("sweep-stop")) == str(fy)
    page.wait_for_function("window.cmech.sweep().done && !window.cmech.sweep().running", timeout=2 * TIMEOUT)
    sw = page.evaluate("window.cmech.sweep()")
    assert sw["mode"] == "arclength" and sw["limits"] and sw["limits"][0]["value"] > fy
    assert page.locator(tid("limit-point")).count() == len(sw["limits"])
    # a force sweep past the limit load fails: the panel offers the trace too
    page.uncheck(tid("live"))
    page.select_option(tid("sweep-mode"), "force")
    page.fill(tid("sweep-stop"), "-400")
    page.fill(tid("sweep-steps"), "5")
    page.press(tid("sweep-steps"), "Tab")
    run_sweep(page)
    assert "failed from frame 5 on" in page.text_content(tid("sweep-offer"))
    page.click(tid("sweep-trace"))
    page.wait_for_function(
        "window.cmech.sweep().done && window.cmech.sweep().mode === 'arclength'", timeout=2 * TIMEOUT
    )
    assert page.evaluate("window.cmech.sweep().limits.length") >= 1
