// Sweep panel: step one load value through a range (POST /api/sweep, NDJSON),
// plot a force-displacement curve with its stiffness, and step through frames.
// Three ways to sweep: force steps (load control), arc-length (the API's pseudo-arc-length trace, which
// follows the path through limit points: snap-through, snap-back) and displacement control (the joint's
// motion prescribed and swept instead of the force: the force is then the support's reaction there).
// Limit points are marked on the plot: the ones the arc-length trace reports, and under displacement
// control the extremes of the plotted reaction (each one a limit load of force control).

import { h, fmt, unitsOf, parseNum, download, esc, ticks } from "./util.js";
import { LOAD_FIELDS, normalizeErrors } from "./spec.js";
import { api } from "./api.js";

const DEFAULT_STEPS = 21;

export const MODES = {
  force: "force steps (load control)",
  arclength: "arc-length (through limit points)",
  displacement: "displacement control",
};
const FORCE_TO_MOTION = { Fx: "dx", Fy: "dy", M: "rotation" };
const MOTION_TO_FORCE = { dx: "Fx", dy: "Fy", rotation: "M" };
const FORCES = ["Fx", "Fy", "M"];
const MOTIONS = ["dx", "dy", "rotation"];

/** Columns of one frame: joint dx/dy/rotation, reactions Rx/Ry/RM (as the server names them). */
function frameColumns(result) {
  const out = {};
  for (const j of result.joints) {
    out[`${j.id}.dx`] = j.dx;
    out[`${j.id}.dy`] = j.dy;
    out[`${j.id}.rotation`] = j.rotation;
  }
  for (const r of result.reactions) {
    out[`${r.joint}.Rx`] = r.Fx;
    out[`${r.joint}.Ry`] = r.Fy;
    out[`${r.joint}.RM`] = r.M;
  }
  return out;
}

function unitOf(name, u) {
  const q = name.split(".").pop();
  return { dx: u.length, dy: u.length, rotation: "rad", Rx: u.force, Ry: u.force, RM: u.moment, Fx: u.force, Fy: u.force, M: u.moment }[q] ?? "";
}

/** Least-squares slope of y over x. */
function slope(xs, ys) {
  const n = xs.length;
  if (n < 2) return NaN;
  const mx = xs.reduce((a, b) => a + b, 0) / n, my = ys.reduce((a, b) => a + b, 0) / n;
  let sxx = 0, sxy = 0;
  for (let i = 0; i < n; i++) {
    sxx += (xs[i] - mx) ** 2;
    sxy += (xs[i] - mx) * (ys[i] - my);
  }
  return sxx > 0 ? sxy / sxx : NaN;
}

export class SweepPanel {
  constructor(container, store, { onFrame, frameSVG }) {
    this.container = container;
    this.store = store;
    this.onFrame = onFrame; // called when the shown frame changes (null: back to the solve result)
    this.frameSVG = frameSVG; // () -> SVG text of the canvas as drawn now (for the video)
    this.player = null; // interval of the playback
    this.fps = 8;
    this.recording = false;
    this.form = { load: 0, field: null, start: 0, stop: null, steps: DEFAULT_STEPS, mode: "force" };
    this.limits = []; // limit points of the last run: [{kind, value, frame, x?, y?, joints?}]
    this.turning = []; // arc-length: frames just past a turn of the load
    this.critical = []; // arc-length: critical points the server located (when it sends them)
    this.mode = "force"; // the last run's mode
    this.frames = []; // [{value, result, cols}]
    this.done = null;
    this.errors = [];
    this.running = null; // AbortController
    this.specText = null; // the spec the frames belong to
    this.shown = null; // index of the frame drawn on the canvas
    this.axes = { x: null, y: "value" };
  }

  /** The frame result to draw on the canvas, or null. */
  frameResult() {
    if (this.shown === null || !this.frames[this.shown]) return null;
    return this.frames[this.shown].result;
  }

  /** What the status panel says about the frame drawn: {index, total, field, value, joint, result} or null. */
  frameInfo() {
    const fr = this.shown !== null ? this.frames[this.shown] : null;
    if (!fr) return null;
    return { index: this.shown, total: this.frames.length, field: this.field, value: fr.value, joint: this.joint, result: fr.result };
  }

  specChanged() {
    if (this.shown !== null && this.specText !== this.store.specText() && !this.running) {
      this.pause();
      this.shown = null;
      this.onFrame(null);
      this.render();
    }
  }

  /** The fields a mode sweeps: a force under load control and arc-length, a motion under displacement control. */
  fieldsOf(mode) {
    return mode === "displacement" ? MOTIONS : mode === "arclength" ? FORCES.concat(MOTIONS) : LOAD_FIELDS;
  }

  swept() {
    const spec = this.store.spec;
    const ld = spec.loads[this.form.load];
    const mode = this.form.mode;
    const choices = this.fieldsOf(mode);
    let field = this.form.field && choices.includes(this.form.field) ? this.form.field : null;
    if (!field && ld) {
      const given = LOAD_FIELDS.find((f) => ld[f] != null) ?? "Fy";
      field = mode === "displacement" ? (FORCE_TO_MOTION[given] ?? given) : choices.includes(given) ? given : "Fy";
    }
    return { ld, field: field ?? (mode === "displacement" ? "dy" : "Fy") };
  }

  /** The default end of the range: the load's own value; under displacement control a quarter of the mechanism's size, the way the force pushes. */
  defaultStop(ld, field) {
    if (!ld) return 1;
    if (this.form.mode === "displacement" && ld[field] == null) {
      const force = ld[MOTION_TO_FORCE[field]];
      const xs = this.store.spec.joints.map((j) => j.x), ys = this.store.spec.joints.map((j) => j.y);
      const size = Math.max(Math.max(...xs) - Math.min(...xs), Math.max(...ys) - Math.min(...ys)) || 1;
      const mag = field === "rotation" ? 0.5 : Number((0.25 * size).toPrecision(2));
      return typeof force === "number" && force < 0 ? -mag : mag;
    }
    return typeof ld[field] === "number" ? ld[field] || 1 : 1;
  }

  /**
   * The spec a sweep runs on: as it is, except under displacement control, where the swept load's force
   * in that direction gives way to the prescribed motion (starting at the sweep's first value).
   */
  sweptSpec(field) {
    const spec = JSON.parse(this.store.specText());
    if (this.form.mode !== "displacement") return spec;
    const ld = spec.loads[this.form.load];
    const force = MOTION_TO_FORCE[field];
    if (ld && force) {
      delete ld[force];
      if (ld.functions) delete ld.functions[force];
      ld[field] = this.form.start;
      if (ld.Fx == null && ld.Fy == null) delete ld.follower;
    }
    return spec;
  }

  /** Trace one load with arc-length from 0 to `stop` (a live drag that failed past a limit load). */
  traceArclength({ load, field, stop }) {
    this.pause();
    this.form = { ...this.form, mode: "arclength", load, field, start: 0, stop, steps: DEFAULT_STEPS };
    this.render();
    return this.run();
  }

  async run() {
    if (this.running) return;
    this.pause();
    const { ld, field } = this.swept();
    if (!ld) {
      this.errors = [{ field: "load", message: "add a load first: the sweep changes one load's value" }];
      return this.render();
    }
    const mode = this.form.mode;
    const stop = this.form.stop ?? this.defaultStop(ld, field);
    const body = { spec: this.sweptSpec(field), load: this.form.load, field, start: this.form.start, stop, steps: this.form.steps };
    if (mode === "arclength") body.arclength = true;
    this.frames = [];
    this.done = null;
    this.errors = [];
    this.limits = [];
    this.turning = [];
    this.critical = [];
    this.mode = mode;
    this.specText = this.store.specText();
    this.running = new AbortController();
    this.field = field;
    this.joint = ld.joint;
    const key = `${this.form.load}:${field}:${mode}`;
    if (key !== this.lastKey) this.axes = defaultAxes(ld.joint, field);
    this.lastKey = key;
    this.render();
    const t0 = performance.now();
    try {
      await api.sweep(body, (msg) => {
        if (msg.type === "frame") {
          this.frames[msg.index] = { value: msg.value, result: msg.result, cols: frameColumns(msg.result) };
          this.shown = msg.index;
          this.onFrame(msg.result);
          this.renderLive();
        } else if (msg.type === "done") {
          this.done = msg;
          this.turning = Array.isArray(msg.turning_points) ? msg.turning_points : [];
          this.critical = Array.isArray(msg.critical_points) ? msg.critical_points : [];
        } else if (msg.type === "error") {
          this.errors = normalizeErrors(msg.detail);
        }
      }, this.running.signal);
    } catch (err) {
      if (err.name !== "AbortError") this.errors = err.errors || [{ field: "", message: String(err.message || err) }];
    }
    this.elapsed = this.done?.elapsed ?? (performance.now() - t0) / 1000;
    this.running = null;
    this.limits = this.findLimits();
    this.render();
  }

  /**
   * The limit points of the last run, for the plot: arc-length traces mark the critical points the server
   * located (or, without them, the frames where the load turns back); displacement control marks where the
   * plotted reaction passes an extreme (a limit load of force control). [{kind, value, frame, at}]
   */
  findLimits() {
    const frames = this.frames;
    if (this.mode === "arclength") {
      // (limit points only: the bifurcations the server also locates are stability changes, not turns)
      const located = this.critical.filter((c) => (c.kind || "limit") === "limit");
      if (located.length) {
        return located.map((c) => ({ kind: "limit", value: c.value, frame: Math.max(0, (c.after_frame ?? 1) - 1), joints: c.joints || null }));
      }
      return this.turning.filter((k) => k >= 1 && frames[k] && frames[k - 1]).map((k) => {
        // the frames either side of the turn: the one further the way the load was going is the nearer
        const before = frames[k - 2] ?? frames[k - 1];
        const rising = frames[k - 1].value >= before.value;
        const a = frames[k - 1], b = frames[k];
        const pick = (rising ? b.value > a.value : b.value < a.value) ? k : k - 1;
        return { kind: "limit", value: frames[pick].value, frame: pick, joints: null };
      });
    }
    if (this.mode === "displacement") {
      const y = this.frames.map((fr) => (fr && fr.result.status === "converged" ? fr.cols[`${this.joint}.${{ dx: "Rx", dy: "Ry", rotation: "RM" }[this.field]}`] : NaN));
      const out = [];
      for (let k = 1; k + 1 < y.length; k++) {
        const [a, b, c] = [y[k - 1], y[k], y[k + 1]];
        if (![a, b, c].every(Number.isFinite)) continue;
        if ((b > a && b >= c) || (b < a && b <= c)) out.push({ kind: "limit", value: b, frame: k, joints: null });
      }
      return out;
    }
    return [];
  }

  /** The plot point of a limit point under the current axes, or null. */
  limitXY(lp) {
    const get = (name) => {
      if (name === "value") return this.mode === "arclength" ? lp.value : this.frames[lp.frame]?.value;
      const [id, q] = name.split(".");
      if (lp.joints && lp.joints[id] && q in lp.joints[id]) return lp.joints[id][q];
      return this.frames[lp.frame]?.cols[name];
    };
    const x = get(this.axes.x), y = get(this.axes.y);
    return Number.isFinite(x) && Number.isFinite(y) ? [x, y] : null;
  }

  /** A force sweep whose frames fail after converged ones: it has likely run past a limit load. */
  failedPastLimit() {
    if (this.mode !== "force" || this.running || !FORCES.includes(this.field)) return false;
    const fr = this.frames.filter(Boolean);
    const firstBad = fr.findIndex((f) => f.result.status !== "converged");
    return firstBad > 0;
  }

  cancel() {
    if (this.running) this.running.abort();
  }

  get playing() {
    return this.player !== null;
  }

  /** Play the frames from the shown one (from the first when at the end) to the last; again: pause. */
  togglePlay() {
    if (this.player !== null) return this.pause();
    const n = this.frames.length;
    if (!n) return null;
    if (this.shown === null || this.shown >= n - 1) this.showFrame(0);
    this.player = setInterval(() => {
      const next = (this.shown ?? -1) + 1;
      if (next >= this.frames.length) return this.pause();
      this.showFrame(next);
      if (next >= this.frames.length - 1) this.pause();
      return null;
    }, 1000 / this.fps);
    this.renderButtons();
    return null;
  }

  pause() {
    clearInterval(this.player);
    this.player = null;
    this.renderButtons();
  }

  renderButtons() {
    const play = this.container.querySelector("[data-testid=sweep-play]");
    if (play) {
      play.textContent = this.player !== null ? "❚❚ Pause" : "▶ Play";
      play.disabled = this.frames.length < 2 || this.recording;
    }
    const rec = this.container.querySelector("[data-testid=sweep-video]");
    if (rec) {
      rec.disabled = this.frames.length < 2 || this.recording || !videoSupported();
      rec.textContent = this.recording ? "recording…" : "WebM";
    }
  }

  /**
   * Record the frames as a WebM video (the canvas as drawn, one frame per sweep step at `fps`):
   * each frame's SVG is painted on a <canvas> whose captureStream feeds a MediaRecorder.
   */
  async recordVideo() {
    const n = this.frames.length;
    if (n < 2 || this.recording || !videoSupported()) return null;
    this.pause();
    this.recording = true;
    this.renderButtons();
    const keep = this.shown;
    try {
      this.showFrame(0);
      const first = this.frameSVG();
      const size = svgSize(first);
      const cnv = document.createElement("canvas");
      cnv.width = size.w;
      cnv.height = size.h;
      const g = cnv.getContext("2d");
      const stream = cnv.captureStream(0);
      const track = stream.getVideoTracks()[0];
      const type = ["video/webm;codecs=vp9", "video/webm;codecs=vp8", "video/webm"].find((t) => MediaRecorder.isTypeSupported(t));
      const rec = new MediaRecorder(stream, { mimeType: type });
      const chunks = [];
      rec.ondataavailable = (e) => e.data.size && chunks.push(e.data);
      const stopped = new Promise((resolve) => { rec.onstop = resolve; });
      rec.start();
      for (let i = 0; i < n; i++) {
        if (i) this.showFrame(i);
        const img = await svgImage(i ? this.frameSVG() : first);
        g.fillStyle = "#fff";
        g.fillRect(0, 0, cnv.width, cnv.height);
        g.drawImage(img, 0, 0, cnv.width, cnv.height);
        track.requestFrame();
        await new Promise((resolve) => setTimeout(resolve, 1000 / this.fps));
      }
      rec.stop();
      await stopped;
      track.stop();
      const blob = new Blob(chunks, { type: "video/webm" });
      this.lastVideo = { size: blob.size, frames: n, type };
      download(`${this.store.spec.name || "sweep"}-sweep.webm`, blob);
      return blob;
    } finally {
      this.recording = false;
      this.showFrame(keep ?? n - 1);
      this.renderButtons();
    }
  }

  series() {
    const get = (fr, name) => (name === "value" ? fr.value : fr.cols[name]);
    const pts = this.frames.filter(Boolean).filter((fr) => fr.result.status === "converged")
      .map((fr) => [get(fr, this.axes.x), get(fr, this.axes.y), fr.result.stability != null && !fr.result.stability.stable])
      .filter(([x, y]) => Number.isFinite(x) && Number.isFinite(y));
    return pts;
  }

  /** The swept field: the last run's, else the one the form would sweep now. */
  sweptField() {
    return this.frames.length && this.field ? this.field : this.swept().field;
  }

  axisUnit(name) {
    const u = unitsOf(this.store.spec);
    return name === "value" ? unitOf(this.sweptField(), u) : unitOf(name, u);
  }

  axisLabel(name) {
    if (!name) return "";
    const ld = this.store.spec.loads[this.form.load];
    const joint = this.frames.length && this.joint ? this.joint : ld?.joint;
    if (name === "value" && !joint) return "";
    const label = name === "value" ? `${joint}.${this.sweptField()} (swept)` : name;
    const unit = this.axisUnit(name);
    return unit ? `${label} [${unit}]` : label;
  }

  plotSVG(w = 320, hgt = 220) {
    const pts = this.series();
    const m = { l: 52, r: 10, t: 10, b: 34 };
    const out = [`<rect width="${w}" height="${hgt}" fill="#fff"/>`];
    if (pts.length) {
      const xs = pts.map((p) => p[0]), ys = pts.map((p) => p[1]);
      let [x0, x1, y0, y1] = [Math.min(...xs), Math.max(...xs), Math.min(...ys), Math.max(...ys)];
      if (x1 - x0 < 1e-300) [x0, x1] = [x0 - 1, x1 + 1];
      if (y1 - y0 < 1e-300) [y0, y1] = [y0 - 1, y1 + 1];
      // a little room around the curve, for the markers and their labels
      const px = 0.03 * (x1 - x0), py = 0.07 * (y1 - y0);
      [x0, x1, y0, y1] = [x0 - px, x1 + px, y0 - py, y1 + py];
      const sx = (x) => m.l + ((x - x0) / (x1 - x0)) * (w - m.l - m.r);
      const sy = (y) => hgt - m.b - ((y - y0) / (y1 - y0)) * (hgt - m.t - m.b);
      for (const t of ticks(x0, x1)) out.push(`<line x1="${sx(t)}" x2="${sx(t)}" y1="${m.t}" y2="${hgt - m.b}" stroke="#eee"/><text x="${sx(t)}" y="${hgt - m.b + 13}" font-size="10" text-anchor="middle">${fmt(t, 3)}</text>`);
      for (const t of ticks(y0, y1)) out.push(`<line x1="${m.l}" x2="${w - m.r}" y1="${sy(t)}" y2="${sy(t)}" stroke="#eee"/><text x="${m.l - 4}" y="${sy(t) + 3}" font-size="10" text-anchor="end">${fmt(t, 3)}</text>`);
      out.push(`<polyline fill="none" stroke="#d62728" stroke-width="1.8" data-testid="sweep-curve" points="${pts.map((p) => `${sx(p[0]).toFixed(1)},${sy(p[1]).toFixed(1)}`).join(" ")}"/>`);
      for (const p of pts) {
        // unstable equilibria: hollow orange markers (the curve's unstable parts)
        const attrs = p[2] ? `r="2.6" fill="#fff" stroke="#ef6c00" stroke-width="1.4" data-unstable="1"` : `r="1.8" fill="#d62728"`;
        out.push(`<circle cx="${sx(p[0]).toFixed(1)}" cy="${sy(p[1]).toFixed(1)}" ${attrs}/>`);
      }
      for (const lp of this.limits) {
        const p = this.limitXY(lp);
        if (!p) continue;
        const [x, y] = [sx(p[0]), sy(p[1])];
        out.push(`<path data-testid="limit-point" data-kind="${esc(lp.kind)}" data-value="${lp.value}" d="M${x.toFixed(1)},${(y - 6).toFixed(1)} l6,6 l-6,6 l-6,-6 z" fill="#6a1b9a" stroke="#fff" stroke-width="1"><title>${esc(lp.kind)} point: ${esc(fmt(lp.value, 5))}</title></path>`);
        out.push(`<text x="${(x + 8).toFixed(1)}" y="${(y - 6).toFixed(1)}" font-size="10" fill="#6a1b9a">${esc(lp.kind === "bifurcation" ? "bifurcation" : "limit")} ${esc(fmt(lp.value, 4))}</text>`);
      }
      const cur = this.shown !== null && this.frames[this.shown];
      if (cur) {
        const x = this.axes.x === "value" ? cur.value : cur.cols[this.axes.x], y = this.axes.y === "value" ? cur.value : cur.cols[this.axes.y];
        if (Number.isFinite(x) && Number.isFinite(y)) out.push(`<circle cx="${sx(x).toFixed(1)}" cy="${sy(y).toFixed(1)}" r="4.5" fill="none" stroke="#1f77ff" stroke-width="2"/>`);
      }
    } else {
      const empty = this.store.spec.loads.length ? "no frames yet: set the range and press Run sweep" : "no loads: add a load, then sweep one of its values";
      out.push(`<text x="${w / 2}" y="${hgt / 2}" text-anchor="middle" font-size="12" fill="#888" data-testid="sweep-empty">${esc(empty)}</text>`);
    }
    out.push(`<line x1="${m.l}" y1="${hgt - m.b}" x2="${w - m.r}" y2="${hgt - m.b}" stroke="#333"/><line x1="${m.l}" y1="${m.t}" x2="${m.l}" y2="${hgt - m.b}" stroke="#333"/>`);
    out.push(`<text x="${(m.l + w - m.r) / 2}" y="${hgt - 4}" font-size="11" text-anchor="middle">${esc(this.axisLabel(this.axes.x))}</text>`);
    out.push(`<text transform="translate(11 ${(m.t + hgt - m.b) / 2}) rotate(-90)" font-size="11" text-anchor="middle">${esc(this.axisLabel(this.axes.y))}</text>`);
    return `<svg xmlns="http://www.w3.org/2000/svg" width="${w}" height="${hgt}" viewBox="0 0 ${w} ${hgt}" font-family="sans-serif">${out.join("")}</svg>`;
  }

  stiffnessText() {
    const pts = this.series();
    if (pts.length < 2) return "–";
    const unit = `${this.axisUnit(this.axes.y)}/${this.axisUnit(this.axes.x)}`;
    const k = slope(pts.map((p) => p[0]), pts.map((p) => p[1]));
    let local = "";
    const i = this.shown;
    const fr = this.frames;
    if (i !== null && fr[i]) {
      const a = fr[Math.max(i - 1, 0)], b = fr[Math.min(i + 1, fr.length - 1)];
      const g = (f, n) => (n === "value" ? f.value : f.cols[n]);
      if (a && b && a !== b) {
        const kl = (g(b, this.axes.y) - g(a, this.axes.y)) / (g(b, this.axes.x) - g(a, this.axes.x));
        local = ` · at this frame ${fmt(kl, 4)} ${unit}`;
      }
    }
    return `mean slope ${fmt(k, 4)} ${unit}${local}`;
  }

  csv() {
    const names = Object.keys(this.frames.find(Boolean)?.cols || {});
    const lines = [["step", `value(${this.field})`, "status", ...names].join(",")];
    this.frames.forEach((fr, k) => fr && lines.push([k, fr.value, fr.result.status, ...names.map((n) => fr.cols[n])].join(",")));
    return `${lines.join("\n")}\n`;
  }

  showFrame(index) {
    this.shown = index;
    this.onFrame(this.frames[index]?.result ?? null);
    this.renderLive();
  }

  /** Update only the plot, slider and frame readout (cheap, during streaming and sliding). */
  renderLive() {
    const plot = this.container.querySelector("[data-testid=sweep-plot]");
    if (!plot) return this.render();
    plot.innerHTML = this.plotSVG();
    const n = this.frames.length;
    const slider = this.container.querySelector("[data-testid=sweep-slider]");
    slider.max = Math.max(0, n - 1);
    slider.disabled = n === 0;
    if (this.shown !== null) slider.value = this.shown;
    const fr = this.frames[this.shown];
    const u = unitsOf(this.store.spec);
    this.container.querySelector("[data-testid=sweep-frame]").textContent = fr
      ? `frame ${this.shown + 1}/${n}: ${this.field} = ${fmt(fr.value, 4)} ${unitOf(this.field, u)} · ${fr.result.status}`
      : `${n} frames`;
    this.container.querySelector("[data-testid=sweep-stiffness]").textContent = this.stiffnessText();
    const limits = this.container.querySelector("[data-testid=sweep-limits]");
    if (limits) {
      const fu = unitOf(this.sweptField(), u);
      limits.textContent = this.limits.length
        ? `${this.limits.length} limit point${this.limits.length > 1 ? "s" : ""}: ${this.limits.map((lp) => `${lp.kind === "bifurcation" ? "bifurcation" : "limit"} at ${this.mode === "displacement" ? `reaction ${fmt(lp.value, 4)} ${unitOf(`x.${{ dx: "Rx", dy: "Ry", rotation: "RM" }[this.field]}`, u)} (frame ${lp.frame + 1})` : `${this.field} = ${fmt(lp.value, 4)} ${fu}`}`).join("; ")}`
        : this.done && this.mode !== "force" ? "no limit point on this range" : "";
    }
  }

  render() {
    const spec = this.store.spec;
    const u = unitsOf(spec);
    const { ld, field } = this.swept();
    const num = (label, key, value, unit) => h("label", { class: "opt" }, h("span", {}, label),
      h("input", { type: "text", size: 7, value: value ?? "", testid: `sweep-${key}`, onchange: (e) => {
        const v = parseNum(e.target.value);
        if (Number.isNaN(v)) return e.target.classList.add("invalid");
        this.form[key] = key === "steps" ? Math.max(2, Math.round(v ?? DEFAULT_STEPS)) : v;
        e.target.classList.remove("invalid");
        e.target.defaultValue = e.target.value;
      } }), unit ? h("span", { class: "unit" }, unit) : null);
    const loadSel = h("select", { testid: "sweep-load", onchange: (e) => { this.form.load = Number(e.target.value); this.form.field = null; this.render(); } },
      spec.loads.map((l, i) => h("option", { value: i, selected: i === this.form.load ? "" : null }, `${i + 1}: at ${l.joint}`)));
    const fieldSel = h("select", { testid: "sweep-field", "aria-label": "the load's field swept", onchange: (e) => { this.form.field = e.target.value; this.render(); } },
      this.fieldsOf(this.form.mode).map((f) => h("option", { value: f, selected: f === field ? "" : null }, f)));
    const modeSel = h("select", { testid: "sweep-mode", "aria-label": "how to sweep", onchange: (e) => {
      this.form.mode = e.target.value;
      this.form.field = null;
      this.form.stop = null;
      if (!this.frames.length) this.axes = { x: null, y: "value" }; // the new field's default axes
      this.render();
    } }, Object.entries(MODES).map(([v, l]) => h("option", { value: v, selected: v === this.form.mode ? "" : null }, l)));
    const modeHint = {
      force: "Steps the load's value; past a limit load (snap-through) the frames fail: use arc-length there.",
      arclength: "Follows the equilibrium path by arc length: the load may rise and fall again; limit points are marked. Steps sets the first step, the trace adapts it.",
      displacement: "Prescribes the joint's motion instead of the force and sweeps it: the force is the reaction there, through every limit load.",
    }[this.form.mode];
    const colNames = ["value", ...Object.keys(this.frames.find(Boolean)?.cols || frameColumnsFromSpec(spec, this.form.mode === "displacement" ? ld?.joint : null))];
    const axisSel = (axis) => h("select", { testid: `sweep-axis-${axis}`, onchange: (e) => { this.axes[axis] = e.target.value; this.renderLive(); } },
      colNames.map((c) => h("option", { value: c, selected: c === this.axes[axis] ? "" : null }, c === "value" ? "swept value" : c)));
    if (!this.axes.x && ld) this.axes = defaultAxes(ld.joint, field);
    const slider = h("input", { type: "range", min: 0, max: Math.max(0, this.frames.length - 1), step: 1, value: this.shown ?? 0, testid: "sweep-slider", "aria-label": "sweep frame shown",
      disabled: this.frames.length === 0 ? "" : null, oninput: (e) => this.showFrame(Number(e.target.value)) });
    const stopDefault = this.defaultStop(ld, field);
    const trace = this.failedPastLimit() ? h("div", { class: "offer", testid: "sweep-offer" },
      `The force sweep failed from frame ${this.frames.findIndex((f) => f && f.result.status !== "converged") + 1} on: past a limit load the equilibrium jumps (snap-through). `,
      h("button", { class: "small primary", testid: "sweep-trace", onclick: () => this.traceArclength({ load: this.form.load, field: this.field, stop: this.form.stop ?? stopDefault }) }, "Trace it with arc-length")) : null;
    const parts = [
      h("h3", {}, "Load sweep"),
      h("div", { class: "form-grid" },
        h("label", { class: "opt" }, h("span", {}, "method"), modeSel)),
      h("p", { class: "muted", testid: "sweep-mode-hint" }, modeHint),
      h("div", { class: "form-grid" },
        h("label", { class: "opt" }, h("span", {}, "load"), loadSel),
        h("label", { class: "opt" }, h("span", {}, "field"), fieldSel),
        num("from", "start", this.form.start, unitOf(field, u)),
        num("to", "stop", this.form.stop ?? stopDefault, unitOf(field, u)),
        num("steps", "steps", this.form.steps, "")),
      h("div", { class: "buttons" },
        h("button", { testid: "sweep-run", class: "primary", disabled: this.running || !ld ? "" : null, onclick: () => this.run() }, this.running ? "running…" : "Run sweep"),
        h("button", { testid: "sweep-cancel", disabled: this.running ? null : "", onclick: () => this.cancel() }, "Cancel"),
        h("button", { testid: "sweep-csv", disabled: this.frames.length ? null : "", onclick: () => download(`${spec.name || "sweep"}-sweep.csv`, this.csv(), "text/csv") }, "CSV"),
        h("button", { testid: "sweep-hide", disabled: this.shown === null ? "" : null, onclick: () => { this.pause(); this.shown = null; this.onFrame(null); this.render(); } }, "Show solve result")),
      h("div", { class: "buttons" },
        h("button", { testid: "sweep-play", title: `play the frames (${this.fps} per second)`, onclick: () => this.togglePlay() }, "▶ Play"),
        h("button", { testid: "sweep-video", title: videoSupported() ? "the frames as a WebM video (as the canvas draws them)" : "this browser cannot record video (MediaRecorder)", onclick: () => this.recordVideo() }, "WebM")),
      this.errors.map((e) => h("div", { class: "field-error", testid: "sweep-error" }, `${e.field ? `${e.field}: ` : ""}${e.message}`)),
      trace,
      h("div", { class: "form-grid" }, h("label", { class: "opt" }, h("span", {}, "x axis"), axisSel("x")), h("label", { class: "opt" }, h("span", {}, "y axis"), axisSel("y"))),
      h("div", { class: "plot", testid: "sweep-plot" }),
      h("div", { class: "stiffness" }, h("strong", {}, "stiffness: "), h("span", { testid: "sweep-stiffness" })),
      h("div", { class: "muted", testid: "sweep-limits" }),
      slider,
      h("div", { class: "muted", testid: "sweep-frame" }),
      this.done ? h("div", { class: "muted", testid: "sweep-done" }, `${this.frames.length} frames in ${fmt(this.elapsed, 3)} s${this.done.message ? ` · ${this.done.message}` : ""}`) : null,
    ];
    this.container.replaceChildren(...parts.flat().filter(Boolean));
    this.renderLive();
    this.renderButtons();
  }
}

/** Whether this browser can record a canvas as WebM. */
function videoSupported() {
  return typeof MediaRecorder !== "undefined" && typeof HTMLCanvasElement.prototype.captureStream === "function"
    && ["video/webm;codecs=vp9", "video/webm;codecs=vp8", "video/webm"].some((t) => MediaRecorder.isTypeSupported(t));
}

function svgSize(text) {
  const m = text.match(/<svg[^>]*\swidth="(\d+)"[^>]*\sheight="(\d+)"/);
  const even = (v) => Math.max(2, Math.round(Number(v) / 2) * 2); // video encoders like even sizes
  return m ? { w: even(m[1]), h: even(m[2]) } : { w: 800, h: 600 };
}

function svgImage(text) {
  return new Promise((resolve, reject) => {
    const img = new Image();
    img.onload = () => resolve(img);
    img.onerror = () => reject(new Error("could not render the frame"));
    img.src = `data:image/svg+xml;charset=utf-8,${encodeURIComponent(text)}`;
  });
}

/** Force-like sweeps plot value over the joint's displacement; prescribed motions plot the reaction. */
function defaultAxes(joint, field) {
  const comp = { Fx: "dx", dx: "dx", Fy: "dy", dy: "dy", M: "rotation", rotation: "rotation" }[field];
  if (field === "dx" || field === "dy" || field === "rotation") {
    return { x: `${joint}.${comp}`, y: `${joint}.${{ dx: "Rx", dy: "Ry", rotation: "RM" }[field]}` };
  }
  return { x: `${joint}.${comp}`, y: "value" };
}

/** The columns a frame will have, before any: joint motions; reactions at grounds, prescribed motions and `joint`. */
function frameColumnsFromSpec(spec, joint = null) {
  const out = {};
  for (const j of spec.joints) for (const q of ["dx", "dy", "rotation"]) out[`${j.id}.${q}`] = 0;
  const prescribed = new Set(spec.loads.filter((ld) => ["dx", "dy", "rotation"].some((f) => ld[f] != null)).map((ld) => ld.joint));
  for (const j of spec.joints) {
    if (j.ground || prescribed.has(j.id) || j.id === joint) for (const q of ["Rx", "Ry", "RM"]) out[`${j.id}.${q}`] = 0;
  }
  return out;
}
