// The Animation tab: runs a dynamic analysis (POST /api/simulate, NDJSON frames drawn as they arrive),
// plays the frames back (play, pause, scrub, speed as a multiple of real time or as fast as possible,
// loop), draws the mechanism of the shown frame from the frame's own samples, and plots a chosen
// joint's displacement and the energy balance against time. The page does no mechanics: every number
// drawn is the server's (the plots only add the energies up into kinetic and work).

import { h, esc, fmt, unitsOf, download, ticks } from "./util.js";
import { linkPreview } from "./geometry.js";
import { api } from "./api.js";

export const SPEEDS = { "0.1": "0.1×", "0.25": "0.25×", "0.5": "0.5×", 1: "1× (real time)", 2: "2×", 4: "4×", max: "as fast as possible" };
const SVGNS = "http://www.w3.org/2000/svg";
const KINETIC = ["kinetic_x", "kinetic_y", "kinetic_rotation", "kinetic_masses"];

/** The energy curves of the balance plot: [key, label, colour, value(energy)]. */
const ENERGY_SERIES = [
  ["kinetic", "kinetic", "#1f77b4", (e) => KINETIC.reduce((a, k) => a + (e[k] ?? 0), 0)],
  ["strain", "strain", "#2ca02c", (e) => e.strain ?? 0],
  ["gravity", "gravity potential", "#8c564b", (e) => e.gravity ?? 0],
  ["work", "work done", "#ff7f0e", (e) => (e.work_loads ?? 0) + (e.work_prescribed ?? 0)],
  ["dissipated", "dissipated by damping", "#9467bd", (e) => e.dissipated ?? 0],
  ["balance", "balance error", "#d62728", (e) => e.balance_error ?? 0],
];

/**
 * A line plot as SVG markup: series [{key, label, colour, pts: [[t, v], ...]}] over t in [0, tEnd], with
 * a time cursor (data-testid `${id}-cursor`) moved later without redrawing the curves.
 */
function linePlot(id, series, tEnd, { w = 420, hgt = 190, yLabel = "" } = {}) {
  const m = { l: 58, r: 10, t: 20, b: 30 };
  const out = [`<rect width="${w}" height="${hgt}" fill="#fff"/>`];
  const all = series.flatMap((s) => s.pts.map((p) => p[1])).filter(Number.isFinite);
  let y0 = all.length ? Math.min(...all) : 0, y1 = all.length ? Math.max(...all) : 1;
  if (!(y1 - y0 > Math.max(Math.abs(y0), Math.abs(y1)) * 1e-12 && y1 - y0 > 1e-300)) {
    const pad = Math.abs(y0) > 0 ? Math.abs(y0) * 0.1 : 1;
    [y0, y1] = [y0 - pad, y1 + pad];
  }
  const x1 = tEnd > 0 ? tEnd : 1;
  const sx = (t) => m.l + (t / x1) * (w - m.l - m.r);
  const sy = (v) => hgt - m.b - ((v - y0) / (y1 - y0)) * (hgt - m.t - m.b);
  for (const t of ticks(0, x1)) out.push(`<line x1="${sx(t).toFixed(1)}" x2="${sx(t).toFixed(1)}" y1="${m.t}" y2="${hgt - m.b}" stroke="#eee"/><text x="${sx(t).toFixed(1)}" y="${hgt - m.b + 13}" font-size="10" text-anchor="middle">${fmt(t, 3)}</text>`);
  for (const v of ticks(y0, y1, 4)) out.push(`<line x1="${m.l}" x2="${w - m.r}" y1="${sy(v).toFixed(1)}" y2="${sy(v).toFixed(1)}" stroke="#eee"/><text x="${m.l - 4}" y="${(sy(v) + 3).toFixed(1)}" font-size="10" text-anchor="end">${fmt(v, 3)}</text>`);
  for (const s of series) {
    if (!s.pts.length) continue;
    const d = s.pts.map((p) => `${sx(p[0]).toFixed(1)},${sy(p[1]).toFixed(1)}`).join(" ");
    out.push(`<polyline fill="none" stroke="${s.colour}" stroke-width="1.6" data-testid="${id}-${s.key}" data-points="${s.pts.length}" points="${d}"/>`);
  }
  out.push(`<line x1="${m.l}" y1="${hgt - m.b}" x2="${w - m.r}" y2="${hgt - m.b}" stroke="#333"/><line x1="${m.l}" y1="${m.t}" x2="${m.l}" y2="${hgt - m.b}" stroke="#333"/>`);
  out.push(`<line data-testid="${id}-cursor" class="plot-cursor" x1="${m.l}" x2="${m.l}" y1="${m.t}" y2="${hgt - m.b}" stroke="#1f77ff" stroke-width="1.2" data-scale="${(w - m.l - m.r) / x1}" data-left="${m.l}"/>`);
  out.push(`<text x="${(m.l + w - m.r) / 2}" y="${hgt - 3}" font-size="11" text-anchor="middle">t [s]</text>`);
  out.push(`<text transform="translate(11 ${(m.t + hgt - m.b) / 2}) rotate(-90)" font-size="11" text-anchor="middle">${esc(yLabel)}</text>`);
  let lx = m.l + 6;
  for (const s of series) {
    out.push(`<rect x="${lx}" y="7" width="10" height="3" fill="${s.colour}"/><text x="${lx + 13}" y="12" font-size="10">${esc(s.label)}</text>`);
    lx += 18 + s.label.length * 5.4;
  }
  return `<svg xmlns="${SVGNS}" width="${w}" height="${hgt}" viewBox="0 0 ${w} ${hgt}" font-family="sans-serif">${out.join("")}</svg>`;
}

export class AnimationView {
  /**
   * @param root the view's container
   * @param store the editor's store
   * @param ctx {onErrors(errors, specText): the server refused the spec; onState(): running or not changed;
   *             makeDynamic(): turn the spec into a dynamic analysis}
   */
  constructor(root, store, ctx) {
    this.root = root;
    this.store = store;
    this.ctx = ctx;
    this.frames = [];
    this.summary = null; // the stream's last line {status, message, time, steps}
    this.errors = []; // the server's field errors (422)
    this.running = null; // AbortController of the run in progress
    this.specText = null; // the spec the frames belong to
    this.end = 1; // the run's end time (s)
    this.shown = 0;
    this.follow = true; // while running: show each frame as it arrives
    this.playing = false;
    this.speed = "1";
    this.loop = false;
    this.joint = null; // the joint whose displacement is plotted
    this.visible = false;
    this.dirty = { stage: true, plots: true };
    this.frame = 0; // requestAnimationFrame id of the next draw
    this.bounds = null;
    this.lastPlot = 0;
    this.build();
  }

  // ------------------------------------------------------------------ layout

  build() {
    const bar = h("div", { class: "anim-bar" },
      h("button", { class: "primary", testid: "anim-run", title: "simulate the spec (POST /api/simulate): frames are drawn as they are computed", onclick: () => this.run() }, "Run"),
      h("button", { testid: "anim-stop", title: "stop the simulation (the server stops its work)", onclick: () => this.stop() }, "Stop"),
      h("span", { class: "sep" }),
      h("button", { testid: "anim-play", title: "play the frames from the one shown", onclick: () => this.togglePlay() }, "▶ Play"),
      h("label", { class: "opt" }, h("span", {}, "speed"),
        h("select", { testid: "anim-speed", "aria-label": "playback speed (times real time)", onchange: (e) => this.setSpeed(e.target.value) },
          Object.entries(SPEEDS).map(([v, l]) => h("option", { value: v, selected: v === this.speed ? "" : null }, l)))),
      h("label", { class: "toggle" }, h("input", { type: "checkbox", testid: "anim-loop", onchange: (e) => { this.loop = e.target.checked; } }), "loop"),
      h("button", { testid: "anim-csv", title: "the frames as CSV: t, joint positions, energies", onclick: () => this.exportCSV() }, "CSV"),
      h("span", { class: "anim-progress" },
        h("progress", { testid: "anim-progressbar", max: 1, value: 0, "aria-label": "simulated time of the end time" }),
        h("span", { testid: "anim-progress" }, "")));
    this.svg = document.createElementNS(SVGNS, "svg");
    this.svg.setAttribute("data-testid", "anim-canvas");
    this.svg.setAttribute("class", "anim-canvas");
    this.stage = h("div", { class: "anim-stage" }, this.svg);
    this.slider = h("input", { type: "range", min: 0, max: 0, step: 1, value: 0, testid: "anim-slider", "aria-label": "frame shown",
      oninput: (e) => this.scrub(Number(e.target.value)) });
    this.readout = h("div", { class: "anim-readout", testid: "anim-frame" }, "");
    this.message = h("div", { class: "anim-message", testid: "anim-message" });
    this.jointSel = h("select", { testid: "anim-joint", "aria-label": "joint whose displacement is plotted",
      onchange: (e) => { this.joint = e.target.value; this.dirty.plots = true; this.dirty.stage = true; this.draw(); } });
    this.dispPlot = h("div", { class: "plot", testid: "anim-plot-disp" });
    this.energyPlot = h("div", { class: "plot", testid: "anim-plot-energy" });
    const plots = h("div", { class: "anim-plots" },
      h("div", { class: "plot-box" }, h("div", { class: "plot-head" }, h("span", {}, "displacement of "), this.jointSel, h("span", { class: "muted" }, " (from t = 0)")), this.dispPlot),
      h("div", { class: "plot-box" }, h("div", { class: "plot-head" }, "energy balance [J]"), this.energyPlot));
    this.root.replaceChildren(bar, this.message, this.stage, h("div", { class: "anim-scrub" }, this.slider, this.readout), plots);
    new ResizeObserver(() => {
      this.dirty.stage = true;
      this.draw();
    }).observe(this.stage);
    this.renderControls();
  }

  show(on) {
    this.visible = on;
    if (on) {
      this.dirty.stage = this.dirty.plots = true;
      this.renderControls();
      this.draw();
    }
  }

  // ------------------------------------------------------------------ running

  get dynamic() {
    return this.store.spec.analysis === "dynamic";
  }

  async run() {
    if (this.running) return;
    if (!this.dynamic) {
      this.errors = [{ field: "analysis", message: "the spec is static: choose the dynamic analysis in the mechanism's properties first" }];
      this.renderControls();
      return;
    }
    this.pause();
    this.specText = this.store.specText();
    const spec = JSON.parse(this.specText);
    this.runSpec = spec;
    this.undeformed = null;
    this.end = Number(spec.dynamics?.time?.end) > 0 ? Number(spec.dynamics.time.end) : 1;
    this.frames = [];
    this.latency = []; // ms from a frame's computation on the server to its arrival here
    this.summary = null;
    this.errors = [];
    this.bounds = null;
    this.shown = 0;
    this.follow = true;
    this.started = performance.now();
    this.running = new AbortController();
    this.ctx.onState?.();
    this.dirty.stage = this.dirty.plots = true;
    this.renderControls();
    try {
      await api.simulate(spec, (msg) => this.receive(msg), this.running.signal, { timing: true });
      if (!this.summary && !this.errors.length) {
        this.summary = { status: "failed", message: "the stream ended before the simulation's summary (the server stopped?)" };
      }
    } catch (err) {
      if (err.name === "AbortError") {
        const t = this.frames.length ? this.frames[this.frames.length - 1].t : 0;
        this.summary = { status: "stopped", message: `stopped at t = ${fmt(t, 4)} s (the server's work stops with it)` };
      } else if (err.errors) {
        this.errors = err.errors;
        if (err.status === 422) this.ctx.onErrors?.(err.errors, this.specText);
      } else {
        this.errors = [{ field: "", message: String(err.message || err) }];
      }
    }
    this.elapsed = (performance.now() - this.started) / 1000;
    this.running = null;
    this.ctx.onState?.();
    this.dirty.stage = this.dirty.plots = true;
    this.renderControls();
    this.draw();
  }

  stop() {
    if (this.running) this.running.abort();
  }

  /** One line of the stream: a frame, the summary, or an error the server reports in the stream. */
  receive(msg) {
    if (!msg || typeof msg !== "object") return;
    if (typeof msg.t === "number" && msg.joints) {
      if (typeof msg.computed_at === "number") this.latency.push(Date.now() - msg.computed_at * 1000);
      this.frames.push(msg);
      this.grow(msg);
      if (this.follow) this.shown = this.frames.length - 1;
      this.dirty.stage = this.dirty.plots = true;
      this.scheduleControls();
      this.draw();
      return;
    }
    if (msg.detail) {
      this.errors = Array.isArray(msg.detail) ? msg.detail.map((d) => ({ field: d.field || "", message: d.message ?? String(d) })) : [{ field: "", message: String(msg.detail) }];
      return;
    }
    if (msg.status) this.summary = msg;
  }

  // ------------------------------------------------------------------ playback

  setSpeed(v) {
    this.speed = v;
    if (this.playing) this.clock = { wall: performance.now(), t: this.frames[this.shown]?.t ?? 0 };
  }

  togglePlay() {
    if (this.playing) return this.pause();
    return this.play();
  }

  play() {
    const n = this.frames.length;
    if (n < 2) return;
    if (this.shown >= n - 1 && !this.running) this.shown = 0;
    this.follow = false;
    this.playing = true;
    this.clock = { wall: performance.now(), t: this.frames[this.shown].t };
    this.renderControls();
    const tick = (now) => {
      if (!this.playing) return;
      this.advance(now);
      if (this.playing) this.player = requestAnimationFrame(tick);
    };
    this.player = requestAnimationFrame(tick);
  }

  /** Move the shown frame on by the time passed (speed × wall time), or by one frame (as fast as possible). */
  advance(now) {
    const n = this.frames.length;
    const last = n - 1;
    let next;
    if (this.speed === "max") next = this.shown + 1;
    else {
      const t = this.clock.t + ((now - this.clock.wall) / 1000) * Number(this.speed);
      next = this.shown;
      while (next < last && this.frames[next + 1].t <= t + 1e-12) next++;
      if (next === last && t > this.frames[last].t && !this.running) next = n; // past the end
    }
    if (next > last) {
      if (this.running) next = last; // more frames are on their way: wait at the newest
      else if (this.loop) {
        this.clock = { wall: now, t: this.frames[0].t };
        next = 0;
      } else {
        this.setShown(last);
        this.pause();
        return;
      }
    }
    if (next !== this.shown) this.setShown(next);
  }

  pause() {
    this.playing = false;
    cancelAnimationFrame(this.player);
    this.renderControls();
  }

  scrub(index) {
    this.follow = false;
    if (this.playing) this.clock = { wall: performance.now(), t: this.frames[index]?.t ?? 0 };
    this.setShown(index);
  }

  setShown(index) {
    this.shown = Math.max(0, Math.min(index, this.frames.length - 1));
    this.dirty.stage = true;
    this.scheduleControls();
    this.draw();
  }

  // ------------------------------------------------------------------ drawing

  /** Widen the drawing's bounds by a frame's joints and link samples. */
  grow(fr) {
    const b = this.bounds || { xmin: Infinity, xmax: -Infinity, ymin: Infinity, ymax: -Infinity };
    const add = (x, y) => {
      if (!Number.isFinite(x) || !Number.isFinite(y)) return;
      if (x < b.xmin) b.xmin = x;
      if (x > b.xmax) b.xmax = x;
      if (y < b.ymin) b.ymin = y;
      if (y > b.ymax) b.ymax = y;
    };
    for (const p of Object.values(fr.joints || {})) add(p[0], p[1]);
    for (const l of Object.values(fr.links || {})) for (let k = 0; k < (l.x || []).length; k++) add(l.x[k], l.y[k]);
    if (!this.bounds) for (const j of this.store.spec.joints) add(j.x, j.y);
    this.bounds = b;
  }

  draw() {
    if (!this.visible || this.frame) return;
    this.frame = requestAnimationFrame(() => {
      this.frame = 0;
      if (this.dirty.stage) this.drawStage();
      const now = performance.now();
      // while frames stream in, the curves follow at most 10 times a second; the cursor every frame
      if (this.dirty.plots && (!this.running || now - this.lastPlot > 100 || this.frames.length < 3)) {
        this.drawPlots();
        this.lastPlot = now;
      } else if (this.dirty.plots) setTimeout(() => this.draw(), 110);
      this.moveCursors();
    });
  }

  drawStage() {
    this.dirty.stage = false;
    const w = this.stage.clientWidth || 600, hgt = this.stage.clientHeight || 400;
    this.svg.setAttribute("width", w);
    this.svg.setAttribute("height", hgt);
    this.svg.setAttribute("viewBox", `0 0 ${w} ${hgt}`);
    const fr = this.frames[this.shown];
    const spec = this.runSpec || this.store.spec;
    const b = this.bounds || boundsOfSpec(this.store.spec);
    if (!b) {
      this.svg.innerHTML = "";
      return;
    }
    const margin = 36;
    const bw = Math.max(b.xmax - b.xmin, 1e-9), bh = Math.max(b.ymax - b.ymin, 1e-9);
    let k = Math.min((w - 2 * margin) / bw, (hgt - 2 * margin) / bh);
    if (!Number.isFinite(k) || k <= 0) k = 100;
    const cx = (b.xmin + b.xmax) / 2, cy = (b.ymin + b.ymax) / 2;
    const X = (x) => (w / 2 + (x - cx) * k).toFixed(1), Y = (y) => (hgt / 2 - (y - cy) * k).toFixed(1);
    this.view = { k, cx, cy, w, h: hgt };
    const out = [`<rect width="${w}" height="${hgt}" fill="#fff"/>`];
    // the undeformed mechanism, faint
    if (!this.undeformed || this.undeformed.spec !== spec) {
      this.undeformed = { spec, lines: (spec.links || []).map((link) => linkPreview(spec, link)).filter(Boolean) };
    }
    for (const pts of this.undeformed.lines) out.push(`<polyline class="anim-und" points="${pts.map((p) => `${X(p[0])},${Y(p[1])}`).join(" ")}"/>`);
    for (const j of spec.joints || []) {
      if (!j.ground) continue;
      const x = Number(X(j.x)), y = Number(Y(j.y));
      out.push(`<path class="anim-ground" d="M${x},${y} l-8,13 h16 z"/>`);
    }
    if (fr) {
      // the trail of the plotted joint up to this frame
      if (this.joint && fr.joints[this.joint]) {
        const trail = [];
        for (let i = 0; i <= this.shown; i++) {
          const p = this.frames[i].joints[this.joint];
          if (p) trail.push(`${X(p[0])},${Y(p[1])}`);
        }
        out.push(`<polyline class="anim-trail" data-testid="anim-trail" points="${trail.join(" ")}"/>`);
      }
      for (const [id, l] of Object.entries(fr.links || {})) {
        const pts = (l.x || []).map((x, i) => `${X(x)},${Y(l.y[i])}`).join(" ");
        out.push(`<polyline class="anim-link" data-testid="anim-link-${esc(id)}" data-samples="${(l.x || []).length}" points="${pts}"/>`);
      }
      const masses = new Map((spec.joints || []).filter((j) => j.mass > 0).map((j) => [j.id, j.mass]));
      for (const [id, p] of Object.entries(fr.joints || {})) {
        const x = X(p[0]), y = Y(p[1]);
        if (masses.has(id)) out.push(`<rect class="anim-mass" x="${(Number(x) - 7).toFixed(1)}" y="${(Number(y) - 7).toFixed(1)}" width="14" height="14" rx="2"/>`);
        out.push(`<circle class="anim-joint${id === this.joint ? " plotted" : ""}" data-testid="anim-joint-${esc(id)}" cx="${x}" cy="${y}" r="${id === this.joint ? 4.5 : 3.2}"/>`);
        out.push(`<text class="anim-label" x="${(Number(x) + 7).toFixed(1)}" y="${(Number(y) - 6).toFixed(1)}">${esc(id)}</text>`);
      }
      out.push(`<text class="anim-time" data-testid="anim-time" x="12" y="22">t = ${esc(fmt(fr.t, 5))} s</text>`);
    } else {
      const hint = this.running ? "waiting for the first frame…" : this.dynamic ? "press Run to simulate the motion" : "a static spec: choose the dynamic analysis to simulate it";
      out.push(`<text class="anim-hint" x="${w / 2}" y="${hgt / 2}" text-anchor="middle">${esc(hint)}</text>`);
    }
    this.svg.innerHTML = out.join("");
  }

  /** The displacement of the plotted joint (relative to the first frame) and the energies, per frame. */
  series() {
    const f0 = this.frames[0];
    const j = this.joint;
    const dx = [], dy = [];
    if (f0 && j && f0.joints[j]) {
      const [x0, y0] = f0.joints[j];
      for (const fr of this.frames) {
        const p = fr.joints[j];
        if (!p) continue;
        dx.push([fr.t, p[0] - x0]);
        dy.push([fr.t, p[1] - y0]);
      }
    }
    const energy = ENERGY_SERIES.map(([key, label, colour, get]) => ({
      key, label, colour, pts: this.frames.filter((fr) => fr.energy).map((fr) => [fr.t, get(fr.energy)]),
    })).filter((s) => s.key !== "gravity" || s.pts.some((p) => p[1] !== 0));
    return { dx, dy, energy };
  }

  drawPlots() {
    this.dirty.plots = false;
    const u = unitsOf(this.runSpec || this.store.spec);
    const { dx, dy, energy } = this.series();
    const tEnd = Math.max(this.end, this.frames.length ? this.frames[this.frames.length - 1].t : 0);
    this.dispPlot.innerHTML = linePlot("anim-disp", [
      { key: "dx", label: `dx [${u.length}]`, colour: "#1f77b4", pts: dx },
      { key: "dy", label: `dy [${u.length}]`, colour: "#d62728", pts: dy },
    ], tEnd, { yLabel: `displacement [${u.length}]` });
    this.energyPlot.innerHTML = linePlot("anim-energy", energy, tEnd, { yLabel: "energy [J]" });
  }

  moveCursors() {
    const fr = this.frames[this.shown];
    for (const el of this.root.querySelectorAll(".plot-cursor")) {
      const x = Number(el.dataset.left) + (fr ? fr.t : 0) * Number(el.dataset.scale);
      el.setAttribute("x1", x.toFixed(1));
      el.setAttribute("x2", x.toFixed(1));
      el.setAttribute("visibility", fr ? "visible" : "hidden");
    }
  }

  // ------------------------------------------------------------------ controls and text

  scheduleControls() {
    if (this.controlsTimer) return;
    this.controlsTimer = requestAnimationFrame(() => {
      this.controlsTimer = 0;
      this.renderControls();
    });
  }

  jointOptions() {
    const ids = this.frames.length ? Object.keys(this.frames[0].joints) : this.store.spec.joints.map((j) => j.id);
    if (!ids.includes(this.joint)) {
      const spec = this.store.spec;
      const mass = spec.joints.find((j) => j.mass > 0 && ids.includes(j.id));
      const free = spec.joints.filter((j) => !j.ground && ids.includes(j.id));
      this.joint = mass?.id ?? free[free.length - 1]?.id ?? ids[ids.length - 1] ?? null;
      this.dirty.plots = this.dirty.stage = true;
    }
    return ids;
  }

  /** Choose the plotted joint (a joint selected in the editor). */
  setJoint(id) {
    if (!id || id === this.joint || !this.jointOptions().includes(id)) return;
    this.joint = id;
    this.dirty.plots = this.dirty.stage = true;
    this.renderControls();
    this.draw();
  }

  renderControls() {
    const n = this.frames.length;
    const $ = (id) => this.root.querySelector(`[data-testid=${id}]`);
    $("anim-run").disabled = Boolean(this.running);
    $("anim-run").textContent = this.running ? "running…" : "Run";
    $("anim-stop").disabled = !this.running;
    $("anim-play").disabled = n < 2;
    $("anim-play").textContent = this.playing ? "❚❚ Pause" : "▶ Play";
    $("anim-csv").disabled = n === 0;
    this.slider.max = Math.max(0, n - 1);
    this.slider.disabled = n === 0;
    this.slider.value = this.shown;
    const last = n ? this.frames[n - 1].t : 0;
    const bar = $("anim-progressbar");
    bar.max = this.end;
    bar.value = Math.min(last, this.end);
    const lat = this.latencyStats();
    $("anim-progress").title = lat ? `frames arrive ${fmt(lat.median, 3)} ms (median; at most ${fmt(lat.max, 3)} ms) after the server computes them` : "";
    $("anim-progress").textContent = n || this.running
      ? `t = ${fmt(last, 4)} / ${fmt(this.end, 4)} s (${Math.round((100 * last) / this.end)} %)${this.running ? " · running" : ""}`
      : "";
    const fr = this.frames[this.shown];
    this.readout.textContent = fr
      ? `frame ${this.shown + 1}/${n} · t = ${fmt(fr.t, 5)} s${fr.iterations != null ? ` · ${fr.iterations} Newton iterations` : ""}${fr.residual != null ? `, residual ${fmt(fr.residual, 2)}` : ""}`
      : "";
    // the joint choice
    const ids = this.jointOptions();
    const have = [...this.jointSel.options].map((o) => o.value);
    if (have.join("\u0000") !== ids.join("\u0000")) this.jointSel.replaceChildren(...ids.map((id) => h("option", { value: id }, id)));
    if (this.joint) this.jointSel.value = this.joint;
    // what happened
    const parts = [];
    if (!this.dynamic && !this.running && !n) {
      parts.push(h("div", { class: "muted" }, "The spec is static. A dynamic analysis simulates the motion in time: ",
        h("button", { class: "small", testid: "anim-make-dynamic", onclick: () => this.ctx.makeDynamic?.() }, "make it dynamic")));
    }
    for (const e of this.errors) parts.push(h("div", { class: "field-error", testid: "anim-error" }, `${e.field ? `${e.field}: ` : ""}${e.message}`));
    if (this.errors.length && this.errors.some((e) => e.field)) parts.push(h("div", { class: "muted" }, "The fields are marked in the panels (the outline and the properties)."));
    if (this.summary) {
      const s = this.summary;
      const ok = s.status === "completed";
      const text = ok
        ? `completed: ${s.message}${s.time != null ? ` · ${fmt(s.time, 3)} s on the server` : ""}`
        : s.status === "stopped" ? s.message : `FAILED: ${s.message}`;
      parts.push(h("div", { class: ok ? "anim-status ok" : s.status === "stopped" ? "anim-status" : "anim-status failed", testid: "anim-status" }, text));
    }
    if (n && this.specText && this.specText !== this.store.specText() && !this.running) {
      parts.push(h("div", { class: "warning", testid: "anim-outdated" }, "The spec was edited after this run: Run again to see the change."));
    }
    this.message.replaceChildren(...parts);
  }

  exportCSV() {
    if (!this.frames.length) return;
    const joints = Object.keys(this.frames[0].joints);
    const energies = Object.keys(this.frames[0].energy || {});
    const lines = [["t", ...joints.flatMap((j) => [`${j}.x`, `${j}.y`]), ...energies].join(",")];
    for (const fr of this.frames) lines.push([fr.t, ...joints.flatMap((j) => fr.joints[j] || ["", ""]), ...energies.map((k) => fr.energy[k])].join(","));
    download(`${this.store.spec.name || "motion"}-motion.csv`, `${lines.join("\n")}\n`, "text/csv");
  }

  /** Median and largest delay (ms) from computing a frame to its arrival, or null without timings. */
  latencyStats() {
    const a = (this.latency || []).filter(Number.isFinite).sort((x, y) => x - y);
    if (!a.length) return null;
    return { median: a[Math.floor(a.length / 2)], max: a[a.length - 1], n: a.length };
  }

  /** What the tests read. */
  state() {
    const fr = this.frames[this.shown];
    return {
      frames: this.frames.length, shown: this.shown, t: fr ? fr.t : null, playing: this.playing, running: Boolean(this.running),
      follow: this.follow, speed: this.speed, loop: this.loop, joint: this.joint, end: this.end,
      status: this.summary?.status ?? null, message: this.summary?.message ?? null, errors: this.errors.map((e) => ({ ...e })),
      view: this.view ? { ...this.view } : null, latency: this.latencyStats(),
    };
  }
}

function boundsOfSpec(spec) {
  if (!spec.joints.length) return null;
  const xs = spec.joints.map((j) => j.x), ys = spec.joints.map((j) => j.y);
  return { xmin: Math.min(...xs), xmax: Math.max(...xs), ymin: Math.min(...ys), ymax: Math.max(...ys) };
}
