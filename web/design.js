// The Design tab: a design optimization of the spec (POST /api/optimize, NDJSON: a line per optimizer
// iteration as the server makes it, then the result). The form edits the spec's `design` block (so a saved
// or shared spec keeps it, and a spec loaded with one fills the form): variables (numbers of the spec by
// path, with bounds), the objective and the constraints (result quantities of this mechanism), and the
// optimizer's settings. While it runs: the objective against the iteration, and a line per iteration; at the
// end: the variables, objective and constraints from start to optimum, the start's and the optimum's shapes
// overlaid (dashed start, solid optimum), and Apply, which loads the optimized spec into the editor.
// The page does no mechanics: every number shown is the server's.

import { h, esc, fmt, unitsOf, parseNum, rerender, clone, ticks } from "./util.js";
import { LOAD_FIELDS, normalizeErrors } from "./spec.js";
import { api } from "./api.js";

const SVGNS = "http://www.w3.org/2000/svg";
export const METHODS = { SLSQP: "SLSQP (sequential quadratic programming)", "trust-constr": "trust-constr (trust region)" };
const DEFAULTS = { method: "SLSQP", max_iterations: 100, multistart: 0 };
const FEASIBLE = 1e-6; // a violation up to this counts as met (the server's tolerance)
const COLOURS = { start: "#1f77b4", optimum: "#d62728", undeformed: "#8a96a3" };

const num = (v) => typeof v === "number" && Number.isFinite(v);
const tidy = (v) => Number(v.toPrecision(6));

/** The mechanism's size (largest extent of its joints), for default bounds of zero-valued lengths. */
function sizeOf(spec) {
  const xs = spec.joints.map((j) => j.x).filter(num), ys = spec.joints.map((j) => j.y).filter(num);
  if (!xs.length) return 1;
  return Math.max(Math.max(...xs) - Math.min(...xs), Math.max(...ys) - Math.min(...ys)) || 1;
}

/**
 * The numbers of the spec a design may vary, as the server names them (index paths):
 * [{path, label, value, kind}], kind "length" for coordinates and displacements (their zero-value bounds).
 */
export function variablePaths(spec) {
  const out = [];
  const add = (path, label, value, kind = "") => {
    if (num(value)) out.push({ path, label, value, kind });
  };
  spec.joints.forEach((j, i) => {
    add(`joints[${i}].x`, `joint ${j.id} · x`, j.x, "length");
    add(`joints[${i}].y`, `joint ${j.id} · y`, j.y, "length");
  });
  spec.links.forEach((l, i) => {
    const who = `link ${l.id}`;
    for (const key of ["EI", "EA", "GA", "length", "taper"]) add(`links[${i}].${key}`, `${who} · ${key}`, l[key]);
    for (const [key, v] of Object.entries(l.section || {})) add(`links[${i}].section.${key}`, `${who} · section ${key}`, v);
    const sh = l.shape || {};
    add(`links[${i}].shape.sweep`, `${who} · arc sweep`, sh.sweep);
    for (const key of ["sine", "cosine", "coeffs"]) {
      if (Array.isArray(sh[key])) sh[key].forEach((v, k) => add(`links[${i}].shape.${key}[${k}]`, `${who} · shape ${key}[${k}]`, v));
    }
    for (const key of ["qx", "qy", "normal"]) add(`links[${i}].line_load.${key}`, `${who} · line load ${key}`, l.line_load?.[key]);
  });
  spec.loads.forEach((ld, i) => {
    for (const f of LOAD_FIELDS) add(`loads[${i}].${f}`, `load ${i + 1} at ${ld.joint} · ${f}`, ld[f], f === "dx" || f === "dy" ? "length" : "");
  });
  return out;
}

/** A variable path with its joints[<id>] / links[<id>] written by index, as variablePaths names them. */
export function indexPath(spec, path) {
  return String(path).replace(/^(joints|links)\[([^\]]+)\]/, (m, list, key) => {
    if (/^\d+$/.test(key)) return m;
    const i = (spec[list] || []).findIndex((x) => x.id === key);
    return i >= 0 ? `${list}[${i}]` : m;
  });
}

/** Default bounds of a variable: ±50 % around its value (a zero: ± half the mechanism's size, or ±1). */
export function defaultBounds(spec, entry) {
  const v = entry.value;
  const half = v !== 0 ? Math.abs(v) / 2 : entry.kind === "length" ? sizeOf(spec) / 2 : 1;
  return { min: tidy(v - half), max: tidy(v + half) };
}

/**
 * The result quantities of this mechanism an objective or a constraint may name, grouped:
 * [[group, [{name, label}]]]. Reactions only where the joint is grounded or moved by a prescribed motion;
 * the fibre stress only for links with a section height (or c); the stability margin only for a forward
 * analysis with the stability test on.
 */
export function quantityGroups(spec) {
  const prescribed = new Set(spec.loads.filter((ld) => ["dx", "dy", "rotation"].some((f) => ld[f] != null || ld.functions?.[f] != null)).map((ld) => ld.joint));
  const joints = spec.joints.flatMap((j) => ["dx", "dy", "rotation", "x", "y"].map((q) => ({ name: `joint.${j.id}.${q}`, label: `joint ${j.id} ${q}` })));
  const reactions = spec.joints.filter((j) => j.ground || prescribed.has(j.id))
    .flatMap((j) => ["Fx", "Fy", "M"].map((q) => ({ name: `reaction.${j.id}.${q}`, label: `reaction at ${j.id} ${q}` })));
  const links = spec.links.flatMap((l) => {
    const qs = ["length", "h", "v", "M0", "M1", "max_abs_M"];
    if (l.section && (l.section.h != null || l.section.c != null)) qs.push("max_stress");
    if (!l.rigid) qs.push("bending_energy");
    return qs.map((q) => ({ name: `link.${l.id}.${q}`, label: `link ${l.id} ${q}` }));
  });
  const unknowns = spec.analysis === "inverse"
    ? spec.loads.flatMap((ld) => (ld.unknown || []).map((f) => ({ name: `unknown.${f}(${ld.joint})`, label: `unknown ${f} at ${ld.joint}` })))
    : [];
  const whole = [];
  if (spec.links.some((l) => !l.rigid)) whole.push({ name: "strain_energy", label: "strain energy (all links)" });
  if (spec.analysis !== "inverse" && spec.solver?.stability !== false) whole.push({ name: "stability.lowest", label: "stability margin (lowest eigenvalue)" });
  return [["reactions", reactions], ["joints", joints], ["links", links], ["unknown loads", unknowns], ["mechanism", whole]].filter(([, list]) => list.length);
}

/** The unit of a quantity in the spec's units. */
export function quantityUnit(name, u) {
  const q = name.split(".").pop();
  if (name === "strain_energy" || q === "bending_energy") return `${u.force}·${u.length}`;
  if (name === "stability.lowest") return u.force;
  if (name.startsWith("unknown.")) return name.startsWith("unknown.M") ? u.moment : u.force;
  return { x: u.length, y: u.length, dx: u.length, dy: u.length, rotation: "rad", Fx: u.force, Fy: u.force, M: u.moment,
    h: u.force, v: u.force, M0: u.moment, M1: u.moment, max_abs_M: u.moment, length: u.length, max_stress: u.modulus }[q] ?? "";
}

/**
 * A quantity's value in a solve result, where the result gives it directly (joints, reactions, the links'
 * end forces, length, moments and stress); null otherwise (the energies, the stability margin).
 */
export function resultValue(result, name) {
  if (!result) return null;
  const [kind, ...rest] = name.split(".");
  const q = rest.pop(), id = rest.join(".");
  if (kind === "joint") return result.joints?.find((j) => j.id === id)?.[q] ?? null;
  if (kind === "reaction") {
    const r = result.reactions?.find((x) => x.joint === id);
    return r ? r[q] ?? null : null;
  }
  if (kind === "link") {
    const l = result.links?.find((x) => x.id === id);
    if (!l) return null;
    if (q === "M0" || q === "M1") {
      const M = l.samples?.M || [];
      return M.length ? M[q === "M0" ? 0 : M.length - 1] : null;
    }
    return num(l[q]) ? l[q] : null;
  }
  return null;
}

const isDesignField = (field) => /^design(\.|\[|$)/.test(field || "");

/** The progress plot: the objective against the iteration (0: the start, once the result gives it). */
function progressSVG(points, { w = 420, hgt = 200, yLabel = "" } = {}) {
  const m = { l: 62, r: 12, t: 14, b: 32 };
  const out = [`<rect width="${w}" height="${hgt}" fill="#fff"/>`];
  const ys = points.map((p) => p.y).filter(Number.isFinite);
  let y0 = ys.length ? Math.min(...ys) : 0, y1 = ys.length ? Math.max(...ys) : 1;
  if (!(y1 - y0 > Math.max(Math.abs(y0), Math.abs(y1)) * 1e-9 && y1 - y0 > 1e-300)) {
    const pad = Math.abs(y0) > 0 ? Math.abs(y0) * 0.05 : 1;
    [y0, y1] = [y0 - pad, y1 + pad];
  }
  const x0 = Math.min(0, ...points.map((p) => p.x)), x1 = Math.max(x0 + 1, ...points.map((p) => p.x));
  const sx = (x) => m.l + ((x - x0) / (x1 - x0)) * (w - m.l - m.r);
  const sy = (v) => hgt - m.b - ((v - y0) / (y1 - y0)) * (hgt - m.t - m.b);
  for (const t of ticks(x0, x1, Math.min(8, x1 - x0)).filter(Number.isInteger)) {
    out.push(`<line x1="${sx(t).toFixed(1)}" x2="${sx(t).toFixed(1)}" y1="${m.t}" y2="${hgt - m.b}" stroke="#eee"/><text x="${sx(t).toFixed(1)}" y="${hgt - m.b + 13}" font-size="10" text-anchor="middle">${t}</text>`);
  }
  for (const v of ticks(y0, y1, 4)) {
    out.push(`<line x1="${m.l}" x2="${w - m.r}" y1="${sy(v).toFixed(1)}" y2="${sy(v).toFixed(1)}" stroke="#eee"/><text x="${m.l - 4}" y="${(sy(v) + 3).toFixed(1)}" font-size="10" text-anchor="end">${esc(fmt(v, 4))}</text>`);
  }
  const finite = points.filter((p) => Number.isFinite(p.y));
  if (finite.length) {
    const d = finite.map((p) => `${sx(p.x).toFixed(1)},${sy(p.y).toFixed(1)}`).join(" ");
    out.push(`<polyline fill="none" stroke="${COLOURS.optimum}" stroke-width="1.6" data-testid="design-plot-line" data-points="${finite.length}" points="${d}"/>`);
  }
  for (const p of finite) {
    const feasible = !(p.violation > FEASIBLE);
    out.push(`<circle data-testid="design-plot-point" data-iteration="${p.x}" class="${feasible ? "feasible" : "infeasible"}" cx="${sx(p.x).toFixed(1)}" cy="${sy(p.y).toFixed(1)}" r="3.2" fill="${feasible ? COLOURS.optimum : "#fff"}" stroke="${COLOURS.optimum}" stroke-width="1.4"><title>${p.x ? `iteration ${p.x}` : "start"}: ${esc(fmt(p.y, 6))}${feasible ? "" : ` (violation ${esc(fmt(p.violation, 2))})`}</title></circle>`);
  }
  out.push(`<line x1="${m.l}" y1="${hgt - m.b}" x2="${w - m.r}" y2="${hgt - m.b}" stroke="#333"/><line x1="${m.l}" y1="${m.t}" x2="${m.l}" y2="${hgt - m.b}" stroke="#333"/>`);
  out.push(`<text x="${(m.l + w - m.r) / 2}" y="${hgt - 3}" font-size="11" text-anchor="middle">iteration (hollow: a constraint violated)</text>`);
  out.push(`<text transform="translate(11 ${(m.t + hgt - m.b) / 2}) rotate(-90)" font-size="11" text-anchor="middle">${esc(yLabel)}</text>`);
  return `<svg xmlns="${SVGNS}" width="${w}" height="${hgt}" viewBox="0 0 ${w} ${hgt}" font-family="sans-serif">${out.join("")}</svg>`;
}

/** The polylines of a result's links: [{id, undeformed: [[x, y]], deformed: [[x, y]]}]. */
function shapesOf(result) {
  const pts = (o) => (o && Array.isArray(o.x) ? o.x.map((x, k) => [x, o.y[k]]).filter(([x, y]) => num(x) && num(y)) : []);
  return (result?.links || []).map((l) => ({ id: l.id, undeformed: pts(l.undeformed), deformed: pts(l.samples) }));
}

/** The overlay: the start's shapes dashed, the optimum's solid (undeformed grey, deformed in colour). */
function overlaySVG(start, optimum, { w = 420, hgt = 260 } = {}) {
  const runs = [["start", shapesOf(start)], ["optimum", shapesOf(optimum)]];
  const all = runs.flatMap(([, links]) => links.flatMap((l) => [...l.undeformed, ...l.deformed]));
  if (!all.length) return "";
  const xs = all.map((p) => p[0]), ys = all.map((p) => p[1]);
  const b = { xmin: Math.min(...xs), xmax: Math.max(...xs), ymin: Math.min(...ys), ymax: Math.max(...ys) };
  const margin = 20, top = 22;
  let k = Math.min((w - 2 * margin) / Math.max(b.xmax - b.xmin, 1e-12), (hgt - margin - top) / Math.max(b.ymax - b.ymin, 1e-12));
  if (!Number.isFinite(k) || k <= 0) k = 1;
  const cx = (b.xmin + b.xmax) / 2, cy = (b.ymin + b.ymax) / 2;
  const X = (x) => (w / 2 + (x - cx) * k).toFixed(1), Y = (y) => ((hgt + top - margin) / 2 - (y - cy) * k).toFixed(1);
  const out = [`<rect width="${w}" height="${hgt}" fill="#fff"/>`];
  for (const [run, links] of runs) {
    for (const l of links) {
      for (const which of ["undeformed", "deformed"]) {
        const p = l[which];
        if (!p.length) continue;
        const colour = which === "undeformed" ? COLOURS.undeformed : COLOURS[run];
        const dash = run === "start" ? ` stroke-dasharray="6 4"` : "";
        out.push(`<polyline class="design-shape ${run} ${which}" data-testid="design-overlay-${run}-${which}-${esc(l.id)}" data-samples="${p.length}" fill="none" stroke="${colour}" stroke-width="${run === "optimum" ? 2.2 : 1.6}"${dash} stroke-linejoin="round" stroke-linecap="round" points="${p.map((q) => `${X(q[0])},${Y(q[1])}`).join(" ")}"/>`);
      }
    }
  }
  const legend = [["start (deformed)", COLOURS.start, true], ["optimum (deformed)", COLOURS.optimum, false], ["undeformed", COLOURS.undeformed, false]];
  let lx = 8;
  for (const [label, colour, dashed] of legend) {
    out.push(`<line x1="${lx}" y1="11" x2="${lx + 22}" y2="11" stroke="${colour}" stroke-width="2"${dashed ? ` stroke-dasharray="6 4"` : ""}/><text x="${lx + 26}" y="14" font-size="10">${label}</text>`);
    lx += 36 + label.length * 5.2;
  }
  return `<svg xmlns="${SVGNS}" width="${w}" height="${hgt}" viewBox="0 0 ${w} ${hgt}" font-family="sans-serif">${out.join("")}</svg>`;
}

export class DesignView {
  /**
   * @param root the tab's container
   * @param store the editor's store
   * @param ctx {onErrors(errors, specText): the server refused fields of the mechanism (not of the design);
   *             onApply(spec): load the optimized spec into the editor; onState(): running or not changed}
   */
  constructor(root, store, ctx) {
    this.root = root;
    this.store = store;
    this.ctx = ctx;
    this.draft = null; // the objective, constraints and settings while the spec has no design (no variable yet)
    this.iterations = [];
    this.result = null; // the stream's result line
    this.failure = null; // the stream's error line, a stop, or a lost connection: {status, message}
    this.errors = []; // the server's field errors (422) of the spec `errorsText`
    this.errorsText = null;
    this.running = null; // AbortController of the run in progress
    this.specText = null; // the spec the run is for
    this.appliedText = null; // the editor's spec right after Apply
    this.timeLimit = null; // s: the run's time limit (the server's header)
    this.visible = false;
    this.frame = 0;
    this.build();
  }

  // ------------------------------------------------------------------ layout

  build() {
    this.runButton = h("button", { class: "primary", testid: "design-run", title: "optimize (POST /api/optimize): each iteration is shown as the server makes it", onclick: () => this.run() }, "Run");
    this.stopButton = h("button", { testid: "design-stop", title: "stop the optimization (the server stops its work)", onclick: () => this.stop() }, "Stop");
    this.applyButton = h("button", { testid: "design-apply", title: "load the optimized spec into the editor (undo brings the old one back)", onclick: () => this.apply() }, "Apply");
    this.progressText = h("span", { class: "design-progress", testid: "design-progress" });
    const bar = h("div", { class: "anim-bar design-bar" }, this.runButton, this.stopButton, h("span", { class: "sep" }), this.applyButton, this.progressText);
    this.form = h("div", { class: "design-form", testid: "design-form" });
    this.status = h("div", { class: "design-status-box", testid: "design-message" });
    this.plot = h("div", { class: "plot", testid: "design-plot" });
    this.log = h("div", { class: "design-log", testid: "design-log", role: "log", "aria-label": "optimizer iterations" });
    this.table = h("div", { class: "design-table", testid: "design-table" });
    this.overlay = h("div", { class: "plot", testid: "design-overlay" });
    const output = h("div", { class: "design-output" },
      this.status,
      this.plotHead = h("div", { class: "plot-head" }, "objective by iteration"), this.plot, this.log,
      this.table,
      h("div", { class: "plot-head" }, "shapes: start and optimum"), this.overlay);
    this.root.replaceChildren(bar, h("div", { class: "design-cols" }, this.form, output));
    this.render();
  }

  show(on) {
    this.visible = on;
    if (on) this.render();
  }

  /** Everything (the form follows the spec; the output the run). */
  render() {
    this.renderForm();
    this.renderRun();
  }

  // ------------------------------------------------------------------ the design block

  /** The spec's design block, or null. */
  get design() {
    const d = this.store.spec.design;
    return d && typeof d === "object" ? d : null;
  }

  /** A design without variables (the draft's objective, constraints and settings) for a spec without one. */
  fromDraft() {
    const spec = this.store.spec;
    const names = quantityGroups(spec).flatMap(([, list]) => list.map((q) => q.name));
    const draft = clone(this.draft) || {};
    if (!draft.objective || !names.includes(draft.objective.quantity)) draft.objective = { quantity: defaultObjective(spec), sense: draft.objective?.sense || "min" };
    draft.constraints = (draft.constraints || []).filter((c) => names.includes(c.quantity));
    return { variables: [], ...draft };
  }

  /** The design the form shows: the spec's, else the draft. */
  shown() {
    return this.design || this.fromDraft();
  }

  /**
   * One edit of the design: fn(design, spec) changes it; as one undoable edit of the spec. A design without
   * variables is no design (the spec's block goes; the form keeps the rest as its draft).
   */
  edit(label, fn) {
    let kept = null;
    this.store.edit(label, (s) => {
      const d = s.design && typeof s.design === "object" ? s.design : this.fromDraft();
      fn(d, s);
      if (!d.variables || !d.variables.length) {
        const { variables, ...rest } = d;
        kept = rest;
        delete s.design;
      } else s.design = d;
    });
    if (kept) this.draft = clone(kept);
    this.renderForm();
  }

  addVariable() {
    const spec = this.store.spec;
    const used = new Set((this.design?.variables || []).map((v) => indexPath(spec, v.path)));
    const entry = variablePaths(spec).find((e) => !used.has(e.path));
    if (!entry) return;
    this.edit("add design variable", (d) => d.variables.push({ path: entry.path, ...defaultBounds(spec, entry) }));
  }

  addConstraint() {
    const spec = this.store.spec;
    const groups = quantityGroups(spec);
    const names = groups.flatMap(([, list]) => list.map((q) => q.name));
    const firstLink = spec.links[0] ? `link.${spec.links[0].id}.length` : null;
    const quantity = firstLink && names.includes(firstLink) ? firstLink : names[0];
    if (!quantity) return;
    // bounded by its value in the shown solve: "no worse than now" (0 where the result does not give it)
    const now = resultValue(this.store.drawableResult()?.result, quantity);
    this.edit("add design constraint", (d) => {
      d.constraints = d.constraints || [];
      d.constraints.push({ quantity, max: num(now) ? tidy(now) : 0 });
    });
  }

  // ------------------------------------------------------------------ the form

  /** The field errors to show: the last run's (while the spec is the one it refused) and the editor's solve's. */
  shownErrors() {
    const out = [];
    const text = this.store.specText();
    if (this.errorsText === text) out.push(...this.errors);
    const a = this.store.answer;
    if (a.kind === "errors" && a.specText === text) out.push(...a.errors.filter((e) => isDesignField(e.field)));
    const seen = new Set();
    return out.filter((e) => {
      const key = `${e.field}\u0000${e.message}`;
      if (seen.has(key)) return false;
      seen.add(key);
      return true;
    });
  }

  renderForm() {
    if (!this.visible) return;
    rerender(this.form, () => this.buildForm());
  }

  buildForm() {
    const spec = this.store.spec;
    const u = unitsOf(spec);
    const d = this.shown();
    const errors = this.shownErrors();
    const used = new Set();
    const errorsAt = (prefix) => {
      const list = errors.filter((e) => !used.has(e) && (e.field === prefix || e.field.startsWith(`${prefix}.`) || e.field.startsWith(`${prefix}[`)));
      list.forEach((e) => used.add(e));
      return list.map((e) => h("div", { class: "field-error", testid: `design-error-${prefix.replace(/^design\./, "")}` }, `${e.field}: ${e.message}`));
    };
    const paths = variablePaths(spec);
    const groups = quantityGroups(spec);
    const quantitySelect = (value, testid, label, onchange) => {
      const known = groups.some(([, list]) => list.some((q) => q.name === value));
      return h("select", { testid, "aria-label": label, class: known ? null : "invalid", onchange },
        known ? null : h("option", { value, selected: "" }, `${value} (not in this mechanism)`),
        groups.map(([group, list]) => h("optgroup", { label: group },
          list.map((q) => h("option", { value: q.name, selected: q.name === value ? "" : null }, q.label)))));
    };
    const numberInput = (value, testid, label, commit, { required = false, placeholder = "" } = {}) => {
      const input = h("input", { type: "text", inputmode: "decimal", size: 7, value: value ?? "", testid, "aria-label": label, placeholder });
      input.addEventListener("change", () => {
        const v = parseNum(input.value);
        if (Number.isNaN(v) || (required && v === null)) {
          input.classList.add("invalid");
          input.title = required ? "enter a number" : "enter a number, or leave empty";
          return;
        }
        commit(v);
      });
      return input;
    };
    const setOrDrop = (obj, key, v) => {
      if (v === null) delete obj[key];
      else obj[key] = v;
    };

    // variables
    const varRows = (d.variables || []).map((v, k) => {
      const at = indexPath(spec, v.path); // (a path may name its link or joint by id)
      const entry = paths.find((e) => e.path === at);
      const taken = new Set(d.variables.filter((_, j) => j !== k).map((x) => indexPath(spec, x.path)));
      const select = h("select", {
        testid: `design-var-${k}-path`, "aria-label": `variable ${k + 1}: the number of the spec it varies`, class: entry ? null : "invalid",
        onchange: (e) => {
          const next = paths.find((p) => p.path === e.target.value);
          if (next) this.edit("set design variable", (dd) => Object.assign(dd.variables[k], { path: next.path }, defaultBounds(spec, next)));
        },
      },
      entry ? null : h("option", { value: v.path, selected: "" }, `${v.path} (not in the spec)`),
      paths.map((p) => h("option", { value: p.path, selected: p.path === at ? "" : null, disabled: taken.has(p.path) ? "" : null }, p.label)));
      return [
        h("tr", { testid: `design-var-${k}` },
          h("td", {}, select),
          h("td", {}, numberInput(v.min, `design-var-${k}-min`, `variable ${k + 1} lower bound`, (x) => this.edit("set design bound", (dd) => { dd.variables[k].min = x; }), { required: true })),
          h("td", {}, numberInput(v.max, `design-var-${k}-max`, `variable ${k + 1} upper bound`, (x) => this.edit("set design bound", (dd) => { dd.variables[k].max = x; }), { required: true })),
          h("td", { class: "num", testid: `design-var-${k}-value`, title: "the spec's value now: the optimization starts there" }, entry ? fmt(entry.value, 5) : "–"),
          h("td", {}, h("button", { class: "small", testid: `design-var-${k}-delete`, title: "remove this variable", onclick: () => this.edit("remove design variable", (dd) => dd.variables.splice(k, 1)) }, "×"))),
        errorsRow(errorsAt(`design.variables[${k}]`), 5),
      ];
    });
    const varSection = h("div", { class: "design-section" },
      h("h4", {}, "Variables"),
      varRows.length
        ? h("table", { class: "data design-rows" },
          h("thead", {}, h("tr", {}, h("th", {}, "number of the spec"), h("th", {}, "min"), h("th", {}, "max"), h("th", {}, "now"), h("th", {}, ""))),
          h("tbody", {}, varRows.flat()))
        : h("p", { class: "muted", testid: "design-no-variables" }, "No variable yet: add the numbers the optimizer may change (a load, a rigidity, a section, a shape coefficient, a joint's position)."),
      errorsAt("design.variables"),
      h("button", { class: "small", testid: "design-add-variable", disabled: paths.length ? null : "", onclick: () => this.addVariable() }, "+ variable"));

    // objective
    const obj = d.objective || { quantity: defaultObjective(spec), sense: "min" };
    const objSection = h("div", { class: "design-section" },
      h("h4", {}, "Objective"),
      h("div", { class: "design-line" },
        h("select", { testid: "design-sense", "aria-label": "minimize or maximize the objective",
          onchange: (e) => this.edit("set design objective", (dd) => { dd.objective = { ...(dd.objective || obj), sense: e.target.value }; }) },
        h("option", { value: "min", selected: obj.sense !== "max" ? "" : null }, "minimize"),
        h("option", { value: "max", selected: obj.sense === "max" ? "" : null }, "maximize")),
        quantitySelect(obj.quantity, "design-objective", "the objective's quantity",
          (e) => this.edit("set design objective", (dd) => { dd.objective = { ...(dd.objective || obj), quantity: e.target.value }; })),
        h("span", { class: "unit" }, quantityUnit(obj.quantity, u))),
      errorsAt("design.objective"));

    // constraints
    const conRows = (d.constraints || []).map((c, k) => {
      const bound = (key, label) => numberInput(c[key], `design-con-${k}-${key}`, `constraint ${k + 1} ${label}`,
        (x) => this.edit("set design constraint", (dd) => setOrDrop(dd.constraints[k], key, x)), { placeholder: "—" });
      return [
        h("tr", { testid: `design-con-${k}` },
          h("td", {}, quantitySelect(c.quantity, `design-con-${k}-quantity`, `constraint ${k + 1}: its quantity`,
            (e) => this.edit("set design constraint", (dd) => { dd.constraints[k].quantity = e.target.value; }))),
          h("td", {}, bound("min", "at least")), h("td", {}, bound("max", "at most")), h("td", {}, bound("equal", "equal to")),
          h("td", { class: "unit" }, quantityUnit(c.quantity, u)),
          h("td", {}, h("button", { class: "small", testid: `design-con-${k}-delete`, title: "remove this constraint",
            onclick: () => this.edit("remove design constraint", (dd) => { dd.constraints.splice(k, 1); if (!dd.constraints.length) delete dd.constraints; }) }, "×"))),
        errorsRow(errorsAt(`design.constraints[${k}]`), 6),
      ];
    });
    const conSection = h("div", { class: "design-section" },
      h("h4", {}, "Constraints"),
      conRows.length
        ? h("table", { class: "data design-rows" },
          h("thead", {}, h("tr", {}, h("th", {}, "quantity"), h("th", {}, "≥ min"), h("th", {}, "≤ max"), h("th", {}, "= equal"), h("th", {}, ""), h("th", {}, ""))),
          h("tbody", {}, conRows.flat()))
        : h("p", { class: "muted" }, "None: the variables move within their bounds only."),
      errorsAt("design.constraints"),
      h("button", { class: "small", testid: "design-add-constraint", disabled: groups.length ? null : "", onclick: () => this.addConstraint() }, "+ constraint"));

    // the optimizer
    const setting = (key, label, input) => h("label", { class: "opt" }, h("span", {}, label), input, errorsAt(`design.${key}`));
    const method = h("select", { testid: "design-method", "aria-label": "optimizer",
      onchange: (e) => this.edit("set design method", (dd) => setOrDrop(dd, "method", e.target.value === DEFAULTS.method ? null : e.target.value)) },
    Object.entries(METHODS).map(([v, l]) => h("option", { value: v, selected: v === (d.method || DEFAULTS.method) ? "" : null }, l)));
    const integer = (key, label, lo, hi) => numberInput(d[key] ?? DEFAULTS[key], `design-${key.replace("_", "-")}`, label, (x) => {
      const n = x === null ? null : Math.round(x);
      this.edit(`set design ${key}`, (dd) => setOrDrop(dd, key, n === null || n === DEFAULTS[key] ? null : Math.max(lo, Math.min(hi, n))));
    });
    const settings = h("div", { class: "design-section" },
      h("h4", {}, "Optimizer"),
      h("div", { class: "design-settings" },
        setting("method", "method", method),
        setting("max_iterations", "max iterations", integer("max_iterations", "largest number of optimizer iterations", 1, 1000)),
        setting("multistart", "multistart", integer("multistart", "further starts drawn within the bounds", 0, 100))),
      h("p", { class: "muted" }, "Multistart runs the optimizer again from that many random points within the bounds and keeps the best feasible optimum."));

    const rest = errors.filter((e) => !used.has(e));
    const general = rest.length ? h("div", { class: "design-errors", testid: "design-errors" },
      rest.map((e) => h("div", { class: "field-error", testid: "design-error" }, `${e.field ? `${e.field}: ` : ""}${e.message}`))) : null;
    this.form.replaceChildren(...[general, varSection, objSection, conSection, settings].filter(Boolean));
  }

  // ------------------------------------------------------------------ running

  async run() {
    if (this.running) return;
    const text = this.store.specText();
    const spec = JSON.parse(text);
    this.iterations = [];
    this.result = null;
    this.failure = null;
    this.errors = [];
    this.errorsText = null;
    this.appliedText = null;
    this.timeLimit = null;
    if (!spec.design) {
      this.errors = [{ field: "design.variables", message: "add a variable first: the optimizer varies numbers of the spec" }];
      this.errorsText = text;
      this.render();
      return;
    }
    if (spec.analysis === "dynamic") {
      this.errors = [{ field: "analysis", message: "a design optimization runs on a static analysis: choose forward or inverse in the mechanism's properties" }];
      this.errorsText = text;
      this.render();
      return;
    }
    this.specText = text;
    this.started = performance.now();
    this.running = new AbortController();
    this.ctx.onState?.();
    this.render();
    try {
      await api.optimize(spec, (msg) => this.receive(msg), this.running.signal, {
        onStart: ({ timeLimit }) => {
          this.timeLimit = timeLimit;
          this.scheduleRun();
        },
      });
      if (!this.result && !this.failure) this.failure = { status: "failed", message: "the stream ended before the result (the server stopped?)" };
    } catch (err) {
      if (err.name === "AbortError") {
        this.failure = { status: "stopped", message: `stopped after ${this.iterations.length} iterations (the server's work stops with it)` };
      } else if (err.errors) {
        this.errors = err.errors;
        this.errorsText = text;
        // the mechanism's own fields are marked where they belong (the design's are marked here)
        if (err.status === 422 && err.errors.some((e) => !isDesignField(e.field))) this.ctx.onErrors?.(err.errors, text);
      } else {
        this.failure = { status: "failed", message: String(err.message || err) };
      }
    }
    this.elapsed = (performance.now() - this.started) / 1000;
    this.running = null;
    this.ctx.onState?.();
    this.render();
  }

  stop() {
    if (this.running) this.running.abort();
  }

  /** One line of the stream: an iteration, the result, or an error the server reports in the stream. */
  receive(msg) {
    if (!msg || typeof msg !== "object") return;
    if (msg.type === "iteration") {
      this.iterations.push(msg);
      this.scheduleRun();
    } else if (msg.type === "result") {
      this.result = msg;
    } else if (msg.type === "error") {
      const errors = normalizeErrors(msg.detail);
      this.failure = { status: "failed", message: errors.map((e) => (e.field ? `${e.field}: ${e.message}` : e.message)).join("; ") };
    }
  }

  /** Apply: the optimized spec (the result's) into the editor, as one undoable edit. */
  apply() {
    if (!this.result?.spec || this.running) return;
    this.ctx.onApply?.(clone(this.result.spec));
    this.appliedText = this.store.specText();
    this.render();
  }

  // ------------------------------------------------------------------ the output

  scheduleRun() {
    if (this.frame) return;
    this.frame = requestAnimationFrame(() => {
      this.frame = 0;
      this.renderRun();
    });
  }

  /** The plotted points: the start (once known) and every iteration. */
  points() {
    const pts = this.iterations.map((it) => ({ x: it.iteration, y: it.objective, violation: it.violation }));
    const start = this.result?.objective?.start;
    if (num(start)) {
      const c = this.result.constraints || [];
      const violated = c.some((x) => x.start != null && ((x.max != null && x.start > x.max) || (x.min != null && x.start < x.min)));
      pts.unshift({ x: 0, y: start, violation: violated ? 1 : 0 });
    }
    return pts;
  }

  renderRun() {
    if (!this.visible) return;
    const running = Boolean(this.running);
    this.runButton.disabled = running;
    this.runButton.textContent = running ? "running…" : "Run";
    this.stopButton.disabled = !running;
    this.applyButton.disabled = running || !this.result?.spec;
    const n = this.iterations.length;
    const last = this.iterations[n - 1];
    const spec = this.specText ? JSON.parse(this.specText) : this.store.spec;
    const u = unitsOf(spec);
    const quantity = this.result?.objective?.quantity ?? spec.design?.objective?.quantity ?? "";
    const unit = quantityUnit(quantity, u);
    this.progressText.textContent = running || n
      ? `${n} iteration${n === 1 ? "" : "s"}${last ? ` · ${quantity} = ${fmt(last.objective, 6)} ${unit}` : ""}${running ? " · running" : ""}${this.timeLimit ? ` · time limit ${this.timeLimit} s` : ""}`
      : "";
    // what happened
    const parts = [];
    if (this.result) {
      const r = this.result;
      const ok = r.status === "converged";
      parts.push(h("div", { class: ok ? "anim-status ok" : "anim-status failed", testid: "design-status" },
        `${ok ? "converged" : "FAILED"}: ${r.message} · ${r.iterations} iterations, ${r.solves} solves, ${r.gradients} gradients, ${fmt(r.time, 3)} s on the server`));
    } else if (this.failure) {
      parts.push(h("div", { class: this.failure.status === "stopped" ? "anim-status" : "anim-status failed", testid: "design-status" },
        this.failure.status === "stopped" ? this.failure.message : `FAILED: ${this.failure.message}`));
    } else if (running) {
      parts.push(h("div", { class: "muted" }, n ? "optimizing…" : "solving the start and the first iteration…"));
    } else if (this.errors.length && this.errorsText === this.store.specText()) {
      parts.push(h("div", { class: "anim-status failed", testid: "design-status" }, "The server refused the design: the fields are marked in the form."));
    } else {
      parts.push(h("div", { class: "muted" }, "Choose the variables, the objective and the constraints, then Run."));
    }
    if (this.result && this.failure) parts.push(h("div", { class: "field-error" }, this.failure.message));
    const current = this.store.specText();
    if (this.result && this.appliedText && this.appliedText === current) {
      parts.push(h("div", { class: "muted", testid: "design-applied" }, "Applied: the editor has the optimized spec (Undo brings the old one back)."));
    } else if ((this.result || n) && this.specText && this.specText !== current && !running) {
      parts.push(h("div", { class: "warning", testid: "design-outdated" }, "The spec was edited after this run: Apply replaces it with the optimized one; Run again to optimize the edited spec."));
    }
    this.status.replaceChildren(...parts);
    // the plot and the log
    const pts = this.points();
    this.plotHead.textContent = `objective by iteration: ${quantity}${unit ? ` [${unit}]` : ""}`;
    this.plot.innerHTML = pts.length ? progressSVG(pts, { yLabel: unit ? `[${unit}]` : "" }) : "";
    this.plot.dataset.points = String(pts.length);
    this.plot.hidden = !pts.length;
    this.plot.previousElementSibling.hidden = !pts.length;
    const lines = this.iterations.map((it) => h("div", { class: "design-log-line", testid: "design-log-line" },
      `#${it.iteration}  ${fmt(it.objective, 7)} ${unit}  · violation ${fmt(it.violation, 2)}  · x = (${(it.x || []).map((v) => fmt(v, 6)).join(", ")})  · ${it.solves} solves, ${fmt(it.time, 3)} s`));
    this.log.replaceChildren(...lines);
    this.log.scrollTop = this.log.scrollHeight;
    // the result
    this.table.replaceChildren(...(this.result ? this.resultTables(u) : []));
    const svg = this.result ? overlaySVG(this.result.start, this.result.optimum) : "";
    this.overlay.innerHTML = svg;
    this.overlay.dataset.drawn = svg ? "1" : "";
    this.overlay.hidden = !svg;
    this.overlay.previousElementSibling.hidden = !svg;
  }

  resultTables(u) {
    const r = this.result;
    const spec = JSON.parse(this.specText || this.store.specText());
    const paths = new Map(variablePaths(spec).map((e) => [e.path, e.label]));
    const vars = h("table", { class: "data", testid: "design-variables" },
      h("thead", {}, h("tr", {}, h("th", {}, "variable"), h("th", {}, "start"), h("th", {}, "optimum"), h("th", {}, "bounds"))),
      h("tbody", {}, (r.variables || []).map((v, k) => h("tr", { testid: `design-result-var-${k}` },
        h("td", { title: v.path }, paths.get(indexPath(spec, v.path)) ?? v.path),
        h("td", { class: "num", testid: `design-result-var-${k}-start` }, fmt(v.start, 6)),
        h("td", { class: "num", testid: `design-result-var-${k}-value` }, `${fmt(v.value, 6)}${v.at_bound ? " (at a bound)" : ""}`),
        h("td", { class: "num" }, `[${fmt(v.min, 4)}, ${fmt(v.max, 4)}]`)))));
    const o = r.objective || {};
    const objective = h("table", { class: "data", testid: "design-objective-result" },
      h("thead", {}, h("tr", {}, h("th", {}, "objective"), h("th", {}, "start"), h("th", {}, "optimum"), h("th", {}, "change"))),
      h("tbody", {}, h("tr", {},
        h("td", {}, `${o.sense === "max" ? "max" : "min"} ${o.quantity} [${quantityUnit(o.quantity || "", u)}]`),
        h("td", { class: "num", testid: "design-result-objective-start" }, fmt(o.start, 6)),
        h("td", { class: "num", testid: "design-result-objective-value" }, fmt(o.value, 6)),
        h("td", { class: "num" }, num(o.start) && num(o.value) && o.start !== 0 ? `${fmt((100 * (o.value - o.start)) / Math.abs(o.start), 3)} %` : "–"))));
    const bound = (c) => (c.equal != null ? `= ${fmt(c.equal, 5)}` : [c.min != null ? `≥ ${fmt(c.min, 5)}` : "", c.max != null ? `≤ ${fmt(c.max, 5)}` : ""].filter(Boolean).join(", "));
    const cons = (r.constraints || []).length ? h("table", { class: "data", testid: "design-constraints" },
      h("thead", {}, h("tr", {}, h("th", {}, "constraint"), h("th", {}, "start"), h("th", {}, "optimum"), h("th", {}, ""))),
      h("tbody", {}, r.constraints.map((c, k) => h("tr", { testid: `design-result-con-${k}`, class: c.satisfied ? null : "violated" },
        h("td", {}, `${c.quantity} ${bound(c)}`),
        h("td", { class: "num" }, fmt(c.start, 6)),
        h("td", { class: "num", testid: `design-result-con-${k}-value` }, fmt(c.value, 6)),
        h("td", { testid: `design-result-con-${k}-met`, class: c.satisfied ? "met" : "violated" }, c.satisfied ? "met" : "violated"))))) : null;
    return [vars, objective, cons].filter(Boolean);
  }

  /** What the tests read. */
  state() {
    const r = this.result;
    return {
      running: Boolean(this.running), iterations: this.iterations.length, status: r?.status ?? this.failure?.status ?? null,
      message: r?.message ?? this.failure?.message ?? null, errors: this.shownErrors().map((e) => ({ ...e })),
      variables: r ? r.variables.map((v) => ({ path: v.path, start: v.start, value: v.value })) : null,
      objective: r ? { ...r.objective } : null, constraints: r ? r.constraints.map((c) => ({ ...c })) : null,
      points: this.points().length, timeLimit: this.timeLimit, overlay: this.overlay.dataset.drawn === "1",
      applied: Boolean(this.appliedText && this.appliedText === this.store.specText()),
    };
  }
}

/** A table row holding a row's errors (none: null). */
function errorsRow(list, span) {
  return list.length ? h("tr", {}, h("td", { colspan: span }, list)) : null;
}

/** The objective a new design starts with: a reaction where a motion is prescribed (the force it takes), else
 * any reaction, else the strain energy, else the first quantity. */
export function defaultObjective(spec) {
  const groups = quantityGroups(spec);
  const all = groups.flatMap(([, list]) => list.map((q) => q.name));
  const prescribed = spec.loads.find((ld) => ["dx", "dy", "rotation"].some((f) => ld[f] != null));
  if (prescribed) {
    const f = prescribed.dy != null ? "Fy" : prescribed.dx != null ? "Fx" : "M";
    const name = `reaction.${prescribed.joint}.${f}`;
    if (all.includes(name)) return name;
  }
  return all.find((q) => q.startsWith("reaction.")) ?? (all.includes("strain_energy") ? "strain_energy" : all[0] ?? "strain_energy");
}

