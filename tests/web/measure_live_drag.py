"""Measure a live drag in headless Chromium (not a test: prints figures, asserts none).

    .venv/bin/python tests/web/measure_live_drag.py [--url http://127.0.0.1:8000] [--moves 180] [--runs 3]

Starts ``cmech serve --no-viser`` unless ``--url`` is given, loads the six-bar, turns Live on and drags J4
with the mouse (Alt held: no snapping, so every move is a new geometry) at about 60 Hz. For every pointer
move it records (timestamps in the page; the move's time is its event's timeStamp):

- move -> next repaint: the dragged geometry on screen;
- move -> repaint of the live result computed for that move's position (the result's J4 minus its
  displacement equals the spec's J4 of that move);
- the parts of the second: move -> websocket send, send -> answer (the server round trip, with the
  server's own ``time`` of the solve), answer -> repaint.

A repaint is taken as the end of the task that follows the canvas' DOM change (a setTimeout(0) queued
from a MutationObserver), i.e. after the frame that shows it.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import statistics

from webtools import CHROMIUM, CHROMIUM_ARGS, serve

INIT = r"""(() => {
  const P = window.__m = {send: {}, recv: {}, moves: [], paints: []};
  const send = WebSocket.prototype.send;
  WebSocket.prototype.send = function (data) {
    const m = /^\{"id":(\d+)/.exec(data);
    if (m) P.send[m[1]] = performance.now();
    return send.call(this, data);
  };
  Object.defineProperty(WebSocket.prototype, "onmessage", { set(fn) {
    this.addEventListener("message", (ev) => {
      const t = performance.now();
      const m = /^\{"id":\s*(\d+)/.exec(ev.data), tm = /"time":\s*([0-9.eE+-]+)/.exec(ev.data);
      fn.call(this, ev);
      if (m) P.recv[m[1]] = {t, solve: tm ? Number(tm[1]) * 1e3 : null};
    });
  } });
})();"""

WATCH = """() => {
  const P = window.__m, j4 = (s) => s.joints.find((j) => j.id === "J4");
  window.addEventListener("pointermove", (e) => {
    const j = j4(window.cmech.spec());
    P.moves.push({t: e.timeStamp, x: j.x, y: j.y});
  });
  new MutationObserver(() => {
    const r = window.cmech.result(), j = r && r.joints.find((x) => x.id === "J4");
    const t = performance.now(), x0 = j ? j.x - j.dx : null, y0 = j ? j.y - j.dy : null;
    setTimeout(() => P.paints.push({t: performance.now(), dom: t, x0, y0}), 0);
  }).observe(document.querySelector("#canvas"), {childList: true, subtree: true});
}"""


def one_run(browser, url: str, moves: int) -> dict:
    ctx = browser.new_context(viewport={"width": 1400, "height": 860})
    ctx.add_init_script(INIT)
    pg = ctx.new_page()
    pg.goto(url)
    pg.wait_for_selector("body[data-ready='1']", timeout=60_000)
    pg.check("[data-testid=live]")
    pg.wait_for_function("!window.cmech.busy() && window.cmech.resultIsCurrent()")
    pg.evaluate(WATCH)
    start = pg.evaluate("window.cmech.toClient(0.5889, 0.06)")
    pg.keyboard.down("Alt")
    pg.mouse.move(*start)
    pg.mouse.down()
    for k in range(moves):
        pg.mouse.move(start[0] + 60 - (k % 60) * 1.01, start[1] - 40 + (k % 60) * 0.53)
        pg.wait_for_timeout(16)
    pg.mouse.up()
    pg.keyboard.up("Alt")
    pg.wait_for_function("!window.cmech.busy() && window.cmech.resultIsCurrent()")
    pg.wait_for_timeout(300)
    d = pg.evaluate("window.__m")
    ctx.close()
    nxt, own, to_send = [], [], []
    sends = sorted((t, i) for i, t in d["send"].items())
    for m in d["moves"][1:]:
        later = [p for p in d["paints"] if p["t"] >= m["t"]]
        if later:
            nxt.append(later[0]["t"] - m["t"])
        mine = [p for p in later
                if p["x0"] is not None and abs(p["x0"] - m["x"]) < 1e-12 and abs(p["y0"] - m["y"]) < 1e-12]
        if mine:
            own.append(mine[0]["t"] - m["t"])
        sent = [t for t, _ in sends if t >= m["t"]]
        if sent:
            to_send.append(sent[0] - m["t"])
    rtt, solve, to_paint = [], [], []
    for i, t in d["send"].items():
        r = d["recv"].get(i)
        if not r:
            continue
        rtt.append(r["t"] - t)
        if r["solve"] is not None:
            solve.append(r["solve"])
        ps = [p for p in d["paints"] if p["dom"] >= r["t"]]
        if ps:
            to_paint.append(ps[0]["t"] - r["t"])
    return {"next": nxt, "own": own, "send": to_send, "rtt": rtt, "solve": solve, "paint": to_paint,
            "answered": len(rtt), "moves": len(d["moves"]) - 1}


def summary(values: list[float]) -> str:
    if not values:
        return "-"
    s = sorted(values)
    return f"median {statistics.median(s):.1f} ms, p90 {s[min(len(s) - 1, int(0.9 * len(s)))]:.1f} ms (n {len(s)})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--url", help="an editor already running (default: start cmech serve --no-viser)")
    ap.add_argument("--moves", type=int, default=180)
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    with contextlib.ExitStack() as stack:
        url = args.url.rstrip("/") + "/" if args.url else stack.enter_context(serve("--no-viser")) + "/"
        pw = stack.enter_context(sync_playwright())
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        stack.callback(browser.close)
        one_run(browser, url, 30)  # warm-up: kernels, caches, the page's JIT
        runs = [one_run(browser, url, args.moves) for _ in range(args.runs)]
    pooled = {k: [v for r in runs for v in r[k]] for k in ("next", "own", "send", "rtt", "solve", "paint")}
    print(json.dumps({"url": url, "runs": args.runs, "moves per run": args.moves,
                      "answered per run": [r["answered"] for r in runs]}))
    print("move -> next repaint (dragged geometry):   ", summary(pooled["next"]))
    print("move -> repaint of its own live result:    ", summary(pooled["own"]))
    print("  per run (median):                        ", [round(statistics.median(r["own"]), 1) for r in runs])
    print("  move -> websocket send:                  ", summary(pooled["send"]))
    print("  send -> answer (server round trip):      ", summary(pooled["rtt"]))
    print("    of which the server's solve (time):    ", summary(pooled["solve"]))
    print("  answer -> repaint:                       ", summary(pooled["paint"]))


if __name__ == "__main__":
    main()
