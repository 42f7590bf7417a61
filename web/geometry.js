// Geometry for drawing: undeformed link shapes before a solve (same closure rule
// as the solver: integrate exp(i eta), scale and rotate onto the chord), the
// scaled deformed shape, and the moment colour map.

import { jointById } from "./spec.js";

// Samples of the client-side undeformed shape (uniform in u, as arc length).
const PREVIEW_SAMPLES = { arc: 64, fourier: 400, poly: 200, expr: 400 };

// ---- a small whitelisted formula evaluator (preview of "expr" shapes only) ----
const FUNCS = {
  sin: Math.sin, cos: Math.cos, tan: Math.tan, exp: Math.exp, log: Math.log, sqrt: Math.sqrt,
  sinh: Math.sinh, cosh: Math.cosh, tanh: Math.tanh, arcsin: Math.asin, arccos: Math.acos,
  arctan: Math.atan, asin: Math.asin, acos: Math.acos, atan: Math.atan,
};
const CONSTS = { pi: Math.PI, e: Math.E };

/** Compile a formula in u (Python syntax: + - * / **) to a function; throws on bad input. */
export function compileFormula(text) {
  const tokens = String(text).match(/\d+\.?\d*(?:[eE][-+]?\d+)?|\.\d+(?:[eE][-+]?\d+)?|\*\*|[A-Za-z_]\w*|[-+*/(),]|\S/g) || [];
  let pos = 0;
  const peek = () => tokens[pos];
  const take = (t) => {
    if (tokens[pos] !== t) throw new Error(`expected ${t}`);
    pos++;
  };
  const expr = () => {
    let f = term();
    while (peek() === "+" || peek() === "-") {
      const op = tokens[pos++], a = f, b = term();
      f = op === "+" ? (u) => a(u) + b(u) : (u) => a(u) - b(u);
    }
    return f;
  };
  const term = () => {
    let f = unary();
    while (peek() === "*" || peek() === "/") {
      const op = tokens[pos++], a = f, b = unary();
      f = op === "*" ? (u) => a(u) * b(u) : (u) => a(u) / b(u);
    }
    return f;
  };
  const unary = () => {
    if (peek() === "-") {
      pos++;
      const a = unary();
      return (u) => -a(u);
    }
    if (peek() === "+") {
      pos++;
      return unary();
    }
    return power();
  };
  const power = () => {
    const base = atom();
    if (peek() === "**") {
      pos++;
      const ex = unary();
      return (u) => base(u) ** ex(u);
    }
    return base;
  };
  const atom = () => {
    const t = tokens[pos++];
    if (t === undefined) throw new Error("unexpected end");
    if (t === "(") {
      const f = expr();
      take(")");
      return f;
    }
    if (/^[\d.]/.test(t)) {
      const v = Number(t);
      return () => v;
    }
    if (t === "u") return (u) => u;
    if (t in CONSTS) return () => CONSTS[t];
    if (t in FUNCS) {
      take("(");
      const a = expr();
      take(")");
      const fn = FUNCS[t];
      return (u) => fn(a(u));
    }
    throw new Error(`unknown name ${t}`);
  };
  const f = expr();
  if (pos !== tokens.length) throw new Error(`unexpected ${tokens[pos]}`);
  return f;
}

function etaFunction(shape) {
  switch (shape?.type) {
    case "arc":
      return (u) => shape.sweep * (u - 0.5);
    case "fourier":
      return (u) => shape.sine.reduce((s, c, i) => s + c * Math.sin(2 * (i + 1) * Math.PI * u), 0);
    case "poly":
      return (u) => shape.coeffs.reduce((s, c, i) => s + c * u ** i, 0);
    case "expr":
      return compileFormula(shape.eta);
    default:
      return () => 0;
  }
}

/** Catmull-Rom through the joints and the shape's points (preview of "points" links). */
function pointsPath(a, b, xy) {
  const pts = [[a.x, a.y], ...xy, [b.x, b.y]];
  const out = [];
  for (let i = 0; i < pts.length - 1; i++) {
    const p0 = pts[Math.max(i - 1, 0)], p1 = pts[i], p2 = pts[i + 1], p3 = pts[Math.min(i + 2, pts.length - 1)];
    for (let k = 0; k < 12; k++) {
      const t = k / 12, t2 = t * t, t3 = t2 * t;
      const f = (j) => 0.5 * (2 * p1[j] + (-p0[j] + p2[j]) * t + (2 * p0[j] - 5 * p1[j] + 4 * p2[j] - p3[j]) * t2
        + (-p0[j] + 3 * p1[j] - 3 * p2[j] + p3[j]) * t3);
      out.push([f(0), f(1)]);
    }
  }
  out.push([b.x, b.y]);
  return out;
}

/**
 * Undeformed centre line [[x, y], ...] of a link from the spec alone (null if its joints
 * are missing). For eta shapes the points are at u = k/n (uniform in arc length).
 */
export function linkPreview(spec, link) {
  const a = jointById(spec, link.start), b = jointById(spec, link.end);
  if (!a || !b) return null;
  const shape = link.shape || { type: "straight" };
  if (shape.type === "points" && Array.isArray(shape.xy)) return pointsPath(a, b, shape.xy);
  if (shape.type === "straight" || !PREVIEW_SAMPLES[shape.type]) return [[a.x, a.y], [b.x, b.y]];
  let eta;
  try {
    eta = etaFunction(shape);
  } catch {
    return [[a.x, a.y], [b.x, b.y]];
  }
  // z(u) = int_0^u exp(i eta) du by the midpoint rule, then map z(1) onto the chord.
  const n = PREVIEW_SAMPLES[shape.type];
  const zs = [[0, 0]];
  let zx = 0, zy = 0;
  for (let k = 0; k < n; k++) {
    const e = eta((k + 0.5) / n);
    if (!Number.isFinite(e)) return [[a.x, a.y], [b.x, b.y]];
    zx += Math.cos(e) / n;
    zy += Math.sin(e) / n;
    zs.push([zx, zy]);
  }
  const chordX = b.x - a.x, chordY = b.y - a.y;
  const intLen = Math.hypot(zx, zy);
  if (intLen < 1e-12) return [[a.x, a.y], [b.x, b.y]];
  const global = link.eta_frame === "global";
  const scale = Math.hypot(chordX, chordY) / intLen;
  const rot = global ? 0 : Math.atan2(chordY, chordX) - Math.atan2(zy, zx);
  const c = Math.cos(rot) * scale, s = Math.sin(rot) * scale;
  return zs.map(([x, y]) => [a.x + c * x - s * y, a.y + s * x + c * y]);
}

/** Linear interpolation in points sampled uniformly over u in [0, 1]. */
function uniformAt(pts, u) {
  const n = pts.length;
  if (n === 1) return pts[0];
  const t = Math.min(Math.max(u, 0), 1) * (n - 1);
  const i = Math.min(Math.floor(t), n - 2), f = t - i;
  return [pts[i][0] + f * (pts[i + 1][0] - pts[i][0]), pts[i][1] + f * (pts[i + 1][1] - pts[i][1])];
}

/**
 * Undeformed point at sample k (parameter u) of a link result. The result's own
 * undeformed arrays are used pointwise when they match the samples; otherwise the
 * finer client geometry of the same spec link (uniform in u), else the result's
 * arrays interpolated.
 */
export function undeformedSampler(linkResult, fine) {
  const und = linkResult.undeformed;
  const pts = und.x.map((x, k) => [x, und.y[k]]);
  if (pts.length === linkResult.samples.u.length) return (k) => pts[k];
  const src = fine && fine.length > pts.length ? fine : pts;
  return (k, u) => uniformAt(src, u);
}

/**
 * Deformed centre line drawn with scale s: undeformed + s * (deformed - undeformed),
 * point by point along u. Returns [[x, y, M], ...].
 */
export function scaledDeformed(linkResult, s, undAt) {
  const smp = linkResult.samples;
  const out = [];
  for (let k = 0; k < smp.x.length; k++) {
    if (s === 1) {
      out.push([smp.x[k], smp.y[k], smp.M[k]]);
      continue;
    }
    const [ux, uy] = undAt(k, smp.u[k]);
    out.push([ux + s * (smp.x[k] - ux), uy + s * (smp.y[k] - uy), smp.M[k]]);
  }
  return out;
}

export function undeformedLine(linkResult) {
  const und = linkResult.undeformed;
  return und.x.map((x, k) => [x, und.y[k]]);
}

// ---- moment colour map: diverging purple (M < 0) - light grey - green (M > 0) ----
const STOPS = [
  [-1, [118, 42, 131]],
  [-0.5, [175, 141, 195]],
  [0, [214, 214, 214]],
  [0.5, [127, 191, 123]],
  [1, [27, 120, 55]],
];

/** Colour for t in [-1, 1]. */
export function momentColor(t) {
  const v = Math.max(-1, Math.min(1, Number.isFinite(t) ? t : 0));
  for (let i = 0; i < STOPS.length - 1; i++) {
    const [t0, c0] = STOPS[i], [t1, c1] = STOPS[i + 1];
    if (v <= t1) {
      const f = (v - t0) / (t1 - t0);
      const c = c0.map((ch, j) => Math.round(ch + f * (c1[j] - ch)));
      return `rgb(${c[0]},${c[1]},${c[2]})`;
    }
  }
  return "rgb(27,120,55)";
}

export const momentStops = () => STOPS.map(([t]) => ({ offset: (t + 1) / 2, color: momentColor(t) }));

/** Largest |M| over all links of a result. */
export function maxMoment(result) {
  let m = 0;
  for (const l of result.links) for (const v of l.samples.M) m = Math.max(m, Math.abs(v));
  return m;
}

/** A "nice" grid step (1, 2, 5 x 10^n) at least minPx pixels wide at k px per unit. */
export function niceStep(k, minPx = 40) {
  const raw = minPx / k;
  const p = 10 ** Math.floor(Math.log10(raw));
  for (const m of [1, 2, 5, 10]) if (m * p >= raw) return m * p;
  return 10 * p;
}

// ---- stress colour map: sequential light yellow (0) - orange - dark red (the largest stress) ----
const STRESS_STOPS = [
  [0, [255, 255, 178]],
  [0.35, [254, 178, 76]],
  [0.7, [240, 59, 32]],
  [1, [128, 0, 38]],
];

/** Colour for t in [0, 1] (stress over the largest stress shown). */
export function stressColor(t) {
  const v = Math.max(0, Math.min(1, Number.isFinite(t) ? t : 0));
  for (let i = 0; i < STRESS_STOPS.length - 1; i++) {
    const [t0, c0] = STRESS_STOPS[i], [t1, c1] = STRESS_STOPS[i + 1];
    if (v <= t1) {
      const f = (v - t0) / (t1 - t0);
      const c = c0.map((ch, j) => Math.round(ch + f * (c1[j] - ch)));
      return `rgb(${c[0]},${c[1]},${c[2]})`;
    }
  }
  return "rgb(128,0,38)";
}

export const stressStops = () => STRESS_STOPS.map(([t]) => ({ offset: t, color: stressColor(t) }));

/** Largest sampled fibre stress over all links of a result (0 when no link has samples.stress). */
export function maxStress(result) {
  let m = 0;
  for (const l of result.links) for (const v of l.samples.stress || []) if (v != null && v > m) m = v;
  return m;
}
