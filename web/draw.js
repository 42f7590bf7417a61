// Rendering of the sketch as SVG markup: grid, links (undeformed grey, deformed
// red, a bending-moment band), joints with their supports, loads, selection,
// errors and the moment legend. Pure: (scene) -> string. The <style> is inside
// the SVG so that an exported file looks the same as the screen.

import { esc, fmt, unitsOf } from "./util.js";
import { jointById, loadFields, parseFieldPath, glyphValue, loadValue, describeValue } from "./spec.js";
import {
  linkPreview, scaledDeformed, undeformedLine, undeformedSampler, momentColor, momentStops, maxMoment, niceStep,
  stressColor, stressStops, maxStress,
} from "./geometry.js";

export const FORCE_PX = 60; // arrow length of the largest force

export const STYLE = `
.bg{fill:#fff}
.grid-minor{stroke:#eef1f5;stroke-width:1;fill:none}
.grid-major{stroke:#dde3ea;stroke-width:1;fill:none}
.axis{stroke:#b8c2cc;stroke-width:1.2}
.grid-label{font:10px sans-serif;fill:#8a96a3}
.link-und{stroke:#9aa3ad;stroke-width:2.5;fill:none;stroke-linecap:round}
.link-hit{stroke:transparent;stroke-width:14;fill:none;cursor:pointer}
.link-def{stroke:#d62728;stroke-width:2.2;fill:none;stroke-linecap:round}
.link-def.stale{stroke-dasharray:6 4;opacity:.45}
.link-def.failed{stroke:#b0b0b0;stroke-dasharray:4 4}
.link-def.unstable{stroke:#ef6c00;stroke-dasharray:10 3}
.dist{stroke:#2b7bb9;stroke-width:1.3}
.dist.follower{stroke:#8e44ad}
.dist-head{fill:#2b7bb9}
.joint-def.unstable{fill:#ef6c00}
.band{stroke-width:9;stroke-linecap:round;stroke-linejoin:round;fill:none;opacity:.9}
.unsafe-label{font:bold 11px sans-serif;fill:#b71c1c;paint-order:stroke;stroke:#fff;stroke-width:3px}
.band.stale{opacity:.3}
.sel{stroke:#1f77ff !important}
.joint{fill:#fff;stroke:#333;stroke-width:1.6;cursor:move}
.joint.clamped{fill:#333}
.joint.sel{stroke:#1f77ff;fill:#1f77ff}
.joint.src{stroke:#ff7f0e;stroke-width:3}
.joint-def{fill:#d62728}
.joint-def.failed{fill:#b0b0b0}
.label{font:11px sans-serif;fill:#333;paint-order:stroke;stroke:#fff;stroke-width:3px}
.ground{stroke:#333;stroke-width:1.4;fill:none}
.ground-fill{fill:#e8e8e8;stroke:#333;stroke-width:1.2}
.force{stroke:#1565c0;stroke-width:2;fill:none}
.force-head{fill:#1565c0}
.disp{stroke:#6a1b9a;stroke-width:1.6;fill:none;stroke-dasharray:5 3}
.disp-head{fill:#fff;stroke:#6a1b9a;stroke-width:1.4}
.load-label{font:11px sans-serif;fill:#1565c0;paint-order:stroke;stroke:#fff;stroke-width:3px}
.load-label.disp{fill:#6a1b9a;stroke-dasharray:none}
.handle{fill:#fff;stroke:#1565c0;stroke-width:1.6;cursor:grab}
.load.sel .force,.load.sel .disp{stroke:#1f77ff;stroke-width:3}
.err-badge{fill:#d32f2f}
.err-mark{font:bold 11px sans-serif;fill:#fff}
.err-text{font:11px sans-serif;fill:#b71c1c;paint-order:stroke;stroke:#fff;stroke-width:3px}
.mass{fill:#546e7a;fill-opacity:.35;stroke:#37474f;stroke-width:1.2}
.mass-label{font:10px sans-serif;fill:#37474f;paint-order:stroke;stroke:#fff;stroke-width:3px}
.select-box{fill:rgba(31,119,255,.08);stroke:#1f77ff;stroke-width:1;stroke-dasharray:4 3}
.measure{stroke:#00796b;stroke-width:1.4;fill:none}
.measure.def{stroke:#c2185b}
.measure-label{font:11px sans-serif;fill:#00796b;stroke:#fff;stroke-width:3px;paint-order:stroke}
.measure-label.def{fill:#c2185b}
.measure-point{fill:#00796b}
.rubber{stroke:#ff7f0e;stroke-width:1.5;stroke-dasharray:5 4;fill:none}
.cursor{stroke:#ff7f0e;stroke-width:1}
.legend-text{font:11px sans-serif;fill:#333}
.legend-box{fill:#fff;fill-opacity:.92;stroke:#ccc}
.banner{font:bold 13px sans-serif}
.banner.failed{fill:#b71c1c}
.banner.stale{fill:#8a6d00}
.banner.unstable{fill:#b34700}
`;

export class View {
  constructor() {
    this.k = 400; // pixels per length unit
    this.ox = 0; // world point at the centre of the canvas
    this.oy = 0;
    this.w = 800;
    this.h = 600;
  }
  toScreen(x, y) {
    return [this.w / 2 + (x - this.ox) * this.k, this.h / 2 - (y - this.oy) * this.k];
  }
  toWorld(sx, sy) {
    return [this.ox + (sx - this.w / 2) / this.k, this.oy - (sy - this.h / 2) / this.k];
  }
  fit(b, margin = Math.min(80, Math.max(24, Math.min(this.w, this.h) * 0.12))) {
    if (!b) return;
    const bw = Math.max(b.xmax - b.xmin, 1e-9), bh = Math.max(b.ymax - b.ymin, 1e-9);
    const kx = (this.w - 2 * margin) / bw, ky = (this.h - 2 * margin) / bh;
    this.k = Math.min(kx, ky);
    if (!Number.isFinite(this.k) || this.k <= 0) this.k = 400;
    if (b.xmax - b.xmin < 1e-9 && b.ymax - b.ymin < 1e-9) this.k = 400;
    this.ox = (b.xmin + b.xmax) / 2;
    this.oy = (b.ymin + b.ymax) / 2;
  }
}

const pt = (p) => `${p[0].toFixed(1)},${p[1].toFixed(1)}`;
const poly = (view, pts) => pts.map((p) => pt(view.toScreen(p[0], p[1]))).join(" ");

/** The background and the grid of a view (its own layer on the canvas). */
export function gridMarkup(view, units) {
  return `<rect class="bg" width="${view.w}" height="${view.h}"/><g class="grid">${grid(view, units)}</g>`;
}

function grid(view, units) {
  const step = niceStep(view.k, 16);
  const major = step * 5;
  const [x0, y1] = view.toWorld(0, 0), [x1, y0] = view.toWorld(view.w, view.h);
  const out = [];
  const lines = (s, cls) => { // one path per kind of grid line (a live drag redraws the grid every frame)
    const d = [];
    for (let x = Math.ceil(x0 / s) * s; x <= x1; x += s) d.push(`M${view.toScreen(x, 0)[0].toFixed(1)} 0V${view.h}`);
    for (let y = Math.ceil(y0 / s) * s; y <= y1; y += s) d.push(`M0 ${view.toScreen(0, y)[1].toFixed(1)}H${view.w}`);
    if (d.length) out.push(`<path class="${cls}" d="${d.join("")}"/>`);
  };
  if (step * view.k >= 6) lines(step, "grid-minor");
  lines(major, "grid-major");
  const [ax, ay] = view.toScreen(0, 0);
  out.push(`<line class="axis" x1="${ax.toFixed(1)}" y1="0" x2="${ax.toFixed(1)}" y2="${view.h}"/>`);
  out.push(`<line class="axis" x1="0" y1="${ay.toFixed(1)}" x2="${view.w}" y2="${ay.toFixed(1)}"/>`);
  for (let x = Math.ceil(x0 / major) * major; x <= x1; x += major) {
    const [sx] = view.toScreen(x, 0);
    out.push(`<text class="grid-label" x="${(sx + 3).toFixed(1)}" y="${view.h - 4}">${fmt(Math.round(x / major) * major, 4)}</text>`);
  }
  for (let y = Math.ceil(y0 / major) * major; y <= y1; y += major) {
    const [, sy] = view.toScreen(0, y);
    out.push(`<text class="grid-label" x="3" y="${(sy - 3).toFixed(1)}">${fmt(Math.round(y / major) * major, 4)}</text>`);
  }
  out.push(`<text class="grid-label" x="${view.w - 6}" y="${view.h - 16}" text-anchor="end">grid ${fmt(step, 3)} ${esc(units.length)}</text>`);
  return out.join("");
}

function support(view, joint) {
  const [x, y] = view.toScreen(joint.x, joint.y);
  const g = joint.ground;
  if (!g) return "";
  const hatch = (cx, cy, w) => {
    let s = `<line class="ground" x1="${cx - w}" y1="${cy}" x2="${cx + w}" y2="${cy}"/>`;
    for (let i = -w; i < w; i += 5) s += `<line class="ground" x1="${cx + i}" y1="${cy + 6}" x2="${cx + i + 5}" y2="${cy}"/>`;
    return s;
  };
  if (g === "fixed" && joint.type === "revolute") {
    return `<g class="support pinned"><path class="ground-fill" d="M${x},${y} L${x - 9},${y + 14} L${x + 9},${y + 14} Z"/>${hatch(x, y + 14, 13)}</g>`;
  }
  if (g === "fixed") {
    return `<g class="support clamped"><rect class="ground-fill" x="${x - 12}" y="${y}" width="24" height="7"/>${hatch(x, y + 7, 14)}</g>`;
  }
  const [dx, dy] = g.slider || [1, 0];
  const ang = (Math.atan2(-dy, dx) * 180) / Math.PI;
  return `<g class="support slider" transform="translate(${x},${y}) rotate(${ang.toFixed(1)})">
    <line class="ground" x1="-22" y1="0" x2="22" y2="0" stroke-dasharray="3 2"/>
    <rect class="ground-fill" x="-10" y="-6" width="20" height="12" rx="2"/>
    <circle class="ground-fill" cx="-5" cy="9" r="3"/><circle class="ground-fill" cx="5" cy="9" r="3"/>
    ${hatch(0, 12, 14)}</g>`;
}

function arrowHead(tip, dir, cls, size = 9) {
  const [ux, uy] = dir, px = -uy, py = ux;
  const b = [tip[0] - ux * size, tip[1] - uy * size];
  return `<path class="${cls}" d="M${pt(tip)} L${pt([b[0] + px * size * 0.45, b[1] + py * size * 0.45])} L${pt([b[0] - px * size * 0.45, b[1] - py * size * 0.45])} Z"/>`;
}

function momentArc(c, value, r, cls, headCls) {
  const ccw = value >= 0; // positive moment: counter-clockwise on screen (y up)
  const a0 = (-40 * Math.PI) / 180, a1 = (220 * Math.PI) / 180;
  const p = (a) => [c[0] + r * Math.cos(a), c[1] - r * Math.sin(a)];
  const [s, e] = ccw ? [a0, a1] : [a1, a0];
  const end = p(e);
  const tang = ccw ? [-Math.sin(e), -Math.cos(e)] : [Math.sin(e), Math.cos(e)];
  return `<path class="${cls}" d="M${pt(p(s))} A${r},${r} 0 1 ${ccw ? 0 : 1} ${pt(end)}"/>${arrowHead(end, tang, headCls, 8)}`;
}

/** Geometry of the load glyphs: where the force handle sits etc. (also used for hit tests). */
export function forceRef(spec) {
  let m = 0;
  for (const ld of spec.loads) m = Math.max(m, Math.hypot(glyphValue(ld, "Fx") || 0, glyphValue(ld, "Fy") || 0));
  return m || 1;
}

export function forceTip(view, joint, load, fref) {
  const [x, y] = view.toScreen(joint.x, joint.y);
  const fx = glyphValue(load, "Fx") || 0, fy = glyphValue(load, "Fy") || 0;
  const mag = Math.hypot(fx, fy);
  if (!mag) return [x + FORCE_PX * 0.3, y];
  const len = Math.max(12, (FORCE_PX * mag) / fref);
  return [x + (len * fx) / mag, y - (len * fy) / mag];
}

function loadGlyph(view, spec, load, index, units, fref, selected, slot) {
  const joint = jointById(spec, load.joint);
  if (!joint) return "";
  const c = view.toScreen(joint.x, joint.y);
  const parts = [];
  const labels = [];
  const g = (f) => glyphValue(load, f);
  const hasF = g("Fx") != null || g("Fy") != null;
  if (hasF) {
    const tip = forceTip(view, joint, load, fref);
    const d = [tip[0] - c[0], tip[1] - c[1]], n = Math.hypot(...d) || 1;
    parts.push(`<line class="force" x1="${c[0].toFixed(1)}" y1="${c[1].toFixed(1)}" x2="${tip[0].toFixed(1)}" y2="${tip[1].toFixed(1)}"/>`);
    parts.push(arrowHead(tip, [d[0] / n, d[1] / n], "force-head"));
    parts.push(`<circle class="handle" data-kind="load-handle" data-index="${index}" data-testid="load-handle-${index}" cx="${tip[0].toFixed(1)}" cy="${tip[1].toFixed(1)}" r="5"/>`);
  }
  if (g("M") != null) parts.push(momentArc(c, g("M"), 20 + slot * 6, "force", "force-head"));
  if (g("dx") != null || g("dy") != null) {
    const dxw = g("dx") || 0, dyw = g("dy") || 0;
    let tip = view.toScreen(joint.x + dxw, joint.y + dyw);
    const d = [tip[0] - c[0], tip[1] - c[1]];
    const n = Math.hypot(...d);
    if (n < 25) tip = n > 0 ? [c[0] + (25 * d[0]) / n, c[1] + (25 * d[1]) / n] : [c[0], c[1] - 25];
    const u = [(tip[0] - c[0]) / (Math.hypot(tip[0] - c[0], tip[1] - c[1]) || 1), (tip[1] - c[1]) / (Math.hypot(tip[0] - c[0], tip[1] - c[1]) || 1)];
    parts.push(`<line class="disp" x1="${c[0].toFixed(1)}" y1="${c[1].toFixed(1)}" x2="${tip[0].toFixed(1)}" y2="${tip[1].toFixed(1)}"/>`);
    parts.push(arrowHead(tip, u, "disp-head"));
  }
  if (g("rotation") != null) parts.push(momentArc(c, g("rotation"), 26 + slot * 6, "disp", "disp-head"));
  for (const f of loadFields(load)) {
    const unit = { Fx: units.force, Fy: units.force, M: units.moment, dx: units.length, dy: units.length, rotation: "rad" }[f];
    labels.push(`${f === "rotation" ? "θ" : f} = ${describeValue(loadValue(load, f), (v) => fmt(v, 4))} ${unit}`);
  }
  const lx = c[0] + 14, ly = c[1] - 26 - slot * 14 * Math.max(1, labels.length);
  const text = labels.map((t, i) => `<tspan x="${lx.toFixed(1)}" dy="${i ? 13 : 0}">${esc(t)}</tspan>`).join("");
  const cls = g("Fx") != null || g("Fy") != null || g("M") != null ? "load-label" : "load-label disp";
  return `<g class="load${selected ? " sel" : ""}" data-kind="load" data-index="${index}">${parts.join("")}
    <text class="${cls}" data-kind="load" data-index="${index}" x="${lx.toFixed(1)}" y="${ly.toFixed(1)}">${text}</text></g>`;
}

/**
 * A distributed load drawn along a link's undeformed line `pts` ([[x, y], ...], spec units): arrows of the
 * dead load's direction where qx, qy are numbers (formulas are named in the label only), arrows along the
 * left normal for a follower pressure, and a label. No numerics: the values are the spec's own.
 */
function lineLoadGlyph(view, link, pts, units, weighted) {
  const ll = link.line_load || {};
  const num = (v) => (typeof v === "number" ? v : 0);
  const dead = [num(ll.qx), num(ll.qy)];
  const normal = typeof ll.normal === "number" ? ll.normal : 0;
  const labels = [];
  if (ll.qx != null) labels.push(`qx = ${typeof ll.qx === "number" ? fmt(ll.qx, 4) : ll.qx}`);
  if (ll.qy != null) labels.push(`qy = ${typeof ll.qy === "number" ? fmt(ll.qy, 4) : ll.qy}`);
  if (normal) labels.push(`p = ${fmt(normal, 4)} (follower)`);
  if (weighted) labels.push("self-weight");
  if (!labels.length || pts.length < 2) return "";
  const parts = [];
  const n = 7;
  const scr = pts.map((p) => view.toScreen(p[0], p[1]));
  const cum = [0];
  for (let k = 1; k < scr.length; k++) cum.push(cum[k - 1] + Math.hypot(scr[k][0] - scr[k - 1][0], scr[k][1] - scr[k - 1][1]));
  const at = (frac) => { // point and tangent at a fraction of the drawn length
    const target = frac * cum[cum.length - 1];
    let k = 1;
    while (k < cum.length - 1 && cum[k] < target) k++;
    const a = scr[k - 1], b = scr[k], w = (target - cum[k - 1]) / ((cum[k] - cum[k - 1]) || 1);
    return [[a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])], [b[0] - a[0], b[1] - a[1]]];
  };
  const dmag = Math.hypot(...dead);
  for (let k = 0; k < n; k++) {
    const [c, t] = at((k + 0.5) / n);
    const tn = Math.hypot(...t) || 1;
    const dirs = [];
    if (dmag > 0) dirs.push([dead[0] / dmag, -dead[1] / dmag, "dist"]);
    if (normal) dirs.push([(Math.sign(normal) * t[1]) / tn, (-Math.sign(normal) * t[0]) / tn, "dist follower"]);
    for (const [dx, dy, cls] of dirs) {
      const tail = [c[0] - 18 * dx, c[1] - 18 * dy];
      parts.push(`<line class="${cls}" x1="${tail[0].toFixed(1)}" y1="${tail[1].toFixed(1)}" x2="${c[0].toFixed(1)}" y2="${c[1].toFixed(1)}"/>`);
      parts.push(arrowHead(c, [dx, dy], "dist-head", 6));
    }
  }
  const mid = at(0.5)[0];
  return `<g class="line-load" data-testid="line-load-${esc(link.id)}">${parts.join("")}
    <text class="load-label" x="${(mid[0] + 8).toFixed(1)}" y="${(mid[1] + 26).toFixed(1)}">${esc(labels.join(", "))} ${esc(units.force)}/${esc(units.length)}</text></g>`;
}

/** The colour legend of the band: {field: "M"|"stress", max} or null; the deformation scale; the banner. */
function legend(view, band, units, scale, banner) {
  const x = view.w - 190, y = 22;
  let out = "";
  if (band) {
    const isM = band.field === "M";
    const stops = (isM ? momentStops() : stressStops()).map((s) => `<stop offset="${s.offset}" stop-color="${s.color}"/>`).join("");
    const title = isM ? `bending moment M [${units.moment}]` : `fibre stress σ [${units.modulus}]`;
    const ends = isM ? [fmt(-band.max, 3), "0", fmt(band.max, 3)] : ["0", fmt(band.max / 2, 3), fmt(band.max, 3)];
    out += `<g class="legend" data-testid="legend" data-field="${band.field}">
    <defs><linearGradient id="mgrad" x1="0" x2="1" y1="0" y2="0">${stops}</linearGradient></defs>
    <rect class="legend-box" x="${x - 10}" y="${y - 4}" width="188" height="58" rx="4"/>
    <text class="legend-text" x="${x}" y="${y + 10}">${esc(title)}</text>
    <rect x="${x}" y="${y + 16}" width="168" height="10" fill="url(#mgrad)"/>
    <text class="legend-text" x="${x}" y="${y + 38}">${ends[0]}</text>
    <text class="legend-text" x="${x + 84}" y="${y + 38}" text-anchor="middle">${ends[1]}</text>
    <text class="legend-text" x="${x + 168}" y="${y + 38}" text-anchor="end">${ends[2]}</text>
    <text class="legend-text" x="${x}" y="${y + 51}" data-testid="scale-label">deformation scale ×${fmt(scale, 4)}</text></g>`;
  } else {
    out += `<text class="legend-text" x="${view.w - 12}" y="${y + 10}" text-anchor="end" data-testid="scale-label">deformation scale ×${fmt(scale, 4)}</text>`;
  }
  if (banner) out += `<text class="banner ${banner.cls}" data-testid="canvas-banner" x="12" y="22">${esc(banner.text)}</text>`;
  return out;
}

/**
 * The colour band along the deformed links as few polylines as possible: consecutive segments of one
 * quantized colour are one polyline (a live drag redraws hundreds of samples per link).
 */
function bandMarkup(view, deformed, values, colorOf, state) {
  const out = [];
  const LEVELS = 48;
  deformed.forEach((pts, li) => {
    const vals = values[li];
    if (!vals) return;
    let run = null, runColor = null;
    const flush = () => {
      if (run && run.length > 1) out.push(`<polyline class="band ${state}" stroke="${runColor}" points="${run.join(" ")}"/>`);
    };
    for (let k = 0; k < pts.length - 1; k++) {
      const v0 = vals[k], v1 = vals[k + 1];
      if (v0 == null || v1 == null) {
        flush();
        run = null;
        continue;
      }
      const col = colorOf(Math.round(((v0 + v1) / 2) * LEVELS) / LEVELS);
      const a = pt(view.toScreen(pts[k][0], pts[k][1])), b = pt(view.toScreen(pts[k + 1][0], pts[k + 1][1]));
      if (run && col === runColor) run.push(b);
      else {
        flush();
        run = [a, b];
        runColor = col;
      }
    }
    flush();
  });
  return out.join("");
}

/** The readout of a measurement (also shown in the tool bar): distance and angle, undeformed and deformed. */
export function measureText(m, units) {
  if (!m || !m.und) return m && m.a ? "click the second point" : "click two points (joints snap)";
  const u = units.length;
  const line = (g) => `${fmt(g.d, 5)} ${u} at ${fmt(g.angle, 4)}°`;
  let text = `undeformed ${line(m.und)} (Δx ${fmt(m.und.dx, 5)}, Δy ${fmt(m.und.dy, 5)})`;
  if (m.def) text += ` · deformed ${line(m.def)} (change ${fmt(m.def.d - m.und.d, 4)} ${u})${m.current ? "" : " (outdated result)"}`;
  return text;
}

function dimension(view, p, q, cls, label, testid, side) {
  const a = view.toScreen(p[0], p[1]), b = view.toScreen(q[0], q[1]);
  const d = Math.hypot(b[0] - a[0], b[1] - a[1]) || 1;
  const n = [-(b[1] - a[1]) / d, (b[0] - a[0]) / d];
  const tick = (c) => `<line class="${cls}" x1="${(c[0] - 6 * n[0]).toFixed(1)}" y1="${(c[1] - 6 * n[1]).toFixed(1)}" x2="${(c[0] + 6 * n[0]).toFixed(1)}" y2="${(c[1] + 6 * n[1]).toFixed(1)}"/>`;
  const mx = (a[0] + b[0]) / 2 + side * 16 * n[0], my = (a[1] + b[1]) / 2 + side * 16 * n[1];
  const x = Math.min(Math.max(mx, 4), view.w - 4), y = Math.min(Math.max(my, 12), view.h - 4);
  const anchor = x > view.w - 160 ? "end" : x < 160 ? "start" : "middle";
  return `<g class="dimension" data-testid="${testid}"><line class="${cls}" x1="${a[0].toFixed(1)}" y1="${a[1].toFixed(1)}" x2="${b[0].toFixed(1)}" y2="${b[1].toFixed(1)}"/>${tick(a)}${tick(b)}
    <text class="measure-label ${cls}" x="${x.toFixed(1)}" y="${y.toFixed(1)}" text-anchor="${anchor}">${esc(label)}</text></g>`;
}

function measureMarks(view, m, units) {
  const out = [];
  const dot = (p) => {
    const [x, y] = view.toScreen(p[0], p[1]);
    return `<circle class="measure-point" cx="${x.toFixed(1)}" cy="${y.toFixed(1)}" r="3.5"/>`;
  };
  out.push(dot(m.a.world));
  if (m.b) {
    out.push(dot(m.b.world));
    out.push(dimension(view, m.a.world, m.b.world, "measure", `${fmt(m.und.d, 5)} ${units.length}, ${fmt(m.und.angle, 4)}°`, "measure-undeformed", -1));
    if (m.def) {
      out.push(dimension(view, m.defDrawn[0], m.defDrawn[1], "measure def", `deformed ${fmt(m.def.d, 5)} ${units.length}, ${fmt(m.def.angle, 4)}°`, "measure-deformed", 1));
    }
  }
  return out.join("");
}

const ERR_CHAR_PX = 6.4; // generous average advance of the 11px label font: boxes never under-estimate
const ERR_ROW_PX = 16;

/** Axis-aligned boxes [x0, y0, x1, y1] overlap. */
const overlaps = (a, b) => a[0] < b[2] && b[0] < a[2] && a[1] < b[3] && b[1] < a[3];

/**
 * Error labels next to the items they name, laid out so that no two overlap and every label stays
 * inside the canvas: each wants to sit just below its item; when that spot is taken it moves down
 * (then up) a row at a time, and it is shifted left and shortened to fit the canvas' width.
 */
function errorMarks(view, spec, errors, loadAnchor, avoid = []) {
  const out = [];
  const placed = [...avoid];
  const maxChars = Math.max(8, Math.floor((view.w - 8 - 22) / ERR_CHAR_PX));
  for (const e of errors) {
    const p = parseFieldPath(e.field);
    let at = null;
    if (p.kind === "joint" && spec.joints[p.index]) at = view.toScreen(spec.joints[p.index].x, spec.joints[p.index].y);
    if (p.kind === "link" && spec.links[p.index]) {
      const l = spec.links[p.index], a = jointById(spec, l.start), b = jointById(spec, l.end);
      if (a && b) at = view.toScreen((a.x + b.x) / 2, (a.y + b.y) / 2);
    }
    if (p.kind === "load" && spec.loads[p.index]) at = loadAnchor(p.index);
    if (!at) continue;
    const key = `${p.kind}-${p.index}`;
    const limit = Math.min(70, maxChars);
    let label = `${p.field || p.kind}: ${e.message}`;
    if (label.length > limit) label = `${label.slice(0, limit - 1)}…`;
    const w = 22 + label.length * ERR_CHAR_PX;
    // the box holds the badge (at x .. x + 14) and the text (from x + 17); y is the text's baseline
    const x = Math.min(Math.max(4, at[0]), view.w - 4 - w);
    const box = (y) => [x, y - 12, x + w, y + 4];
    const fits = (y) => y - 12 >= 2 && y + 4 <= view.h - 2 && !placed.some((b) => overlaps(b, box(y)));
    const y0 = Math.min(Math.max(at[1] + 18, 14), view.h - 6);
    let y = null;
    for (let k = 0; k < 200 && y === null; k++) {
      for (const cand of [y0 + k * ERR_ROW_PX, y0 - k * ERR_ROW_PX]) {
        if (y === null && fits(cand)) y = cand;
      }
    }
    if (y === null) y = y0; // no free row left in the canvas: overlap rather than drop the message
    placed.push(box(y));
    out.push(`<g class="canvas-error" data-testid="canvas-error-${key}"><title>${esc(`${e.field}: ${e.message}`)}</title>
      <circle class="err-badge" cx="${(x + 7).toFixed(1)}" cy="${(y - 4).toFixed(1)}" r="6"/>
      <text class="err-mark" x="${(x + 7).toFixed(1)}" y="${y.toFixed(1)}" text-anchor="middle">!</text>
      <text class="err-text" x="${(x + 17).toFixed(1)}" y="${y.toFixed(1)}">${esc(label)}</text></g>`);
  }
  return out.join("");
}

/**
 * scene: {spec, view, selection, errors, shown: {result, current, failed}|null, scale,
 *         band, linkSource, cursor, fref}
 */
export function renderSVG(scene) {
  const { spec, view, selection, errors = [], shown, scale = 1 } = scene;
  const units = unitsOf(spec);
  const isSel = scene.selected || ((kind, i) => selection && selection.kind === kind && selection.index === i);
  // the canvas keeps one <style> element (scene.styled): re-parsing the sheet every frame costs a style recalc
  const out = [scene.styled ? "" : `<style>${STYLE}</style>`, scene.gridLayer ? "" : `<rect class="bg" width="${view.w}" height="${view.h}"/>`];
  // the canvas draws the grid in a layer of its own, redrawn only when the view changes (scene.gridLayer)
  if (!scene.gridLayer) out.push(`<g class="grid">${grid(view, units)}</g>`);

  const resultLinks = new Map();
  if (shown) for (const l of shown.result.links) resultLinks.set(l.id, l);
  const exact = shown && shown.current;

  // undeformed links (and their hit areas): the client geometry, finer than the result's
  // arrays, except for spline ("points") links whose exact shape only the solver knows
  const fine = new Map();
  spec.links.forEach((link, i) => {
    const rl = exact ? resultLinks.get(link.id) : null;
    const preview = linkPreview(spec, link);
    const splined = link.shape && link.shape.type === "points";
    const pts = rl && (splined || !preview) ? undeformedLine(rl) : preview;
    if (exact && preview && !splined) fine.set(link.id, preview);
    if (!pts) return;
    const d = poly(view, pts);
    out.push(`<polyline class="link-und${isSel("link", i) ? " sel" : ""}" data-testid="link-${esc(link.id)}" points="${d}"/>`);
    out.push(`<polyline class="link-hit" data-kind="link" data-index="${i}" points="${d}"/>`);
    const weighted = Array.isArray(spec.gravity) && link.section && link.section.rho != null;
    if (link.line_load || weighted) out.push(lineLoadGlyph(view, link, pts, units, weighted));
  });

  // deformed shape: colour band (bending moment, or fibre stress where the result has it), red centre
  // line, deformed joints, links that yield (safety factor below 1)
  let band = null;
  if (shown) {
    const r = shown.result;
    // while a live solve is on its way the last answer is drawn solid (the status says "solving")
    const unstable = !shown.failed && r.stability != null && !r.stability.stable;
    const state = (shown.failed ? "failed" : shown.current || scene.busy ? "" : "stale") + (unstable ? " unstable" : "");
    const deformed = r.links.map((l) => scaledDeformed(l, scale, undeformedSampler(l, fine.get(l.id))));
    const mode = scene.band === true || scene.band === undefined ? "auto" : scene.band || "none";
    const smax = maxStress(r);
    const field = shown.failed || mode === "none" ? null : mode === "M" || (mode === "auto" && !(smax > 0)) ? "M" : smax > 0 ? "stress" : "M";
    if (field === "M") {
      const mmax = maxMoment(r);
      if (mmax > 0) {
        band = { field, max: mmax };
        out.push(`<g class="bands">${bandMarkup(view, deformed, r.links.map((l) => l.samples.M.map((v) => v / mmax)), momentColor, state)}</g>`);
      }
    } else if (field === "stress") {
      band = { field, max: smax };
      out.push(`<g class="bands" data-testid="stress-bands">${bandMarkup(view, deformed, r.links.map((l) => (l.samples.stress ? l.samples.stress.map((v) => (v == null ? null : v / smax)) : null)), stressColor, state)}</g>`);
    }
    r.links.forEach((l, i) => {
      out.push(`<polyline class="link-def ${state}" data-testid="deformed-${esc(l.id)}" points="${poly(view, deformed[i])}"/>`);
      if (!shown.failed && l.safety_factor != null && l.safety_factor < 1 && deformed[i].length) {
        const m = deformed[i][Math.floor(deformed[i].length / 2)];
        const [x, y] = view.toScreen(m[0], m[1]);
        out.push(`<text class="unsafe-label" data-testid="unsafe-${esc(l.id)}" x="${(x + 8).toFixed(1)}" y="${(y - 8).toFixed(1)}">${esc(l.id)} yields: safety ${fmt(l.safety_factor, 3)}</text>`);
      }
    });
    for (const j of r.joints) {
      const [x, y] = view.toScreen(j.x - j.dx + scale * j.dx, j.y - j.dy + scale * j.dy);
      out.push(`<circle class="joint-def ${state}" cx="${x.toFixed(1)}" cy="${y.toFixed(1)}" r="2.5"/>`);
    }
  }

  // loads (several at one joint are stacked)
  const fref = scene.fref ?? forceRef(spec);
  const perJoint = new Map();
  const anchors = [];
  spec.loads.forEach((ld, i) => {
    const slot = perJoint.get(ld.joint) || 0;
    perJoint.set(ld.joint, slot + 1);
    out.push(loadGlyph(view, spec, ld, i, units, fref, isSel("load", i), slot));
    const j = jointById(spec, ld.joint);
    anchors[i] = j ? view.toScreen(j.x, j.y).map((v, k) => v + (k ? -30 - slot * 14 : 14)) : null;
  });

  // supports, point masses (dynamics), joints, labels
  spec.joints.forEach((j) => out.push(support(view, j)));
  spec.joints.forEach((j) => {
    if (!(j.mass > 0)) return;
    const [x, y] = view.toScreen(j.x, j.y);
    out.push(`<g class="point-mass" data-testid="mass-${esc(j.id)}"><rect class="mass" x="${(x - 8).toFixed(1)}" y="${(y - 8).toFixed(1)}" width="16" height="16" rx="3"/>`
      + `<text class="mass-label" x="${(x + 10).toFixed(1)}" y="${(y + 18).toFixed(1)}">${esc(fmt(j.mass, 4))} kg</text></g>`);
  });
  spec.joints.forEach((j, i) => {
    const [x, y] = view.toScreen(j.x, j.y);
    const cls = ["joint", j.type === "revolute" ? "revolute" : "clamped"];
    if (isSel("joint", i)) cls.push("sel");
    if (scene.linkSource === j.id) cls.push("src");
    out.push(`<circle class="${cls.join(" ")}" data-kind="joint" data-index="${i}" data-testid="joint-${esc(j.id)}" cx="${x.toFixed(1)}" cy="${y.toFixed(1)}" r="${j.type === "revolute" ? 5.5 : 4.5}"/>`);
    out.push(`<text class="label" x="${(x + 8).toFixed(1)}" y="${(y - 7).toFixed(1)}">${esc(j.id)}</text>`);
  });
  spec.links.forEach((link) => {
    const a = jointById(spec, link.start), b = jointById(spec, link.end);
    if (!a || !b) return;
    const [x, y] = view.toScreen((a.x + b.x) / 2, (a.y + b.y) / 2);
    out.push(`<text class="label" x="${(x + 6).toFixed(1)}" y="${(y + 14).toFixed(1)}" fill="#555">${esc(link.id)}</text>`);
  });

  if (scene.box) {
    const [[ax, ay], [bx, by]] = scene.box;
    out.push(`<rect class="select-box" data-testid="select-box" x="${Math.min(ax, bx).toFixed(1)}" y="${Math.min(ay, by).toFixed(1)}" width="${Math.abs(bx - ax).toFixed(1)}" height="${Math.abs(by - ay).toFixed(1)}"/>`);
  }
  if (scene.measure) out.push(measureMarks(view, scene.measure, units));
  if (scene.rubber) out.push(`<line class="rubber" x1="${scene.rubber[0][0]}" y1="${scene.rubber[0][1]}" x2="${scene.rubber[1][0]}" y2="${scene.rubber[1][1]}"/>`);
  if (scene.cursor) {
    const [cx, cy] = scene.cursor;
    out.push(`<g class="cursor-mark"><line class="cursor" x1="${cx - 7}" y1="${cy}" x2="${cx + 7}" y2="${cy}"/><line class="cursor" x1="${cx}" y1="${cy - 7}" x2="${cx}" y2="${cy + 7}"/></g>`);
  }
  let banner = null;
  if (shown && shown.failed) banner = { cls: "failed", text: `Solve failed: ${shown.result.message} — grey shape is not an equilibrium` };
  else if (shown && !shown.current && !scene.busy) banner = { cls: "stale", text: "Edited since the last solve: dashed shape is outdated" };
  else if (shown && shown.result.stability && !shown.result.stability.stable) {
    const st = shown.result.stability;
    banner = { cls: "unstable", text: st.critical ? "Critical (neutral) equilibrium: a bifurcation or limit point"
      : `Unstable equilibrium (${st.negative_modes} negative mode${st.negative_modes === 1 ? "" : "s"}): the structure would not stay here` };
  }
  else if (!shown && errors.length) banner = { cls: "failed", text: `The spec has ${errors.length} error${errors.length > 1 ? "s" : ""}: no solution shown` };
  // the error labels keep clear of the banner (top left) and the legend (top right)
  const avoid = [[view.w - 200, 0, view.w, band ? 80 : 36]];
  if (banner) avoid.push([0, 0, 20 + banner.text.length * 7.8, 30]);
  out.push(errorMarks(view, spec, errors, (i) => anchors[i], avoid));
  out.push(legend(view, band, units, scale, banner));
  return out.join("");
}
