// The outline (every joint, link and load, with its errors) and the property
// panel that edits the selected item (or the spec settings when nothing is selected).

import { h, fmt, unitsOf, parseNum, parseList } from "./util.js";
import {
  LOAD_FIELDS, SHAPES, SUPPORTS, supportOf, setSupport, renameItem, defaultShape, loadFields, parseFieldPath,
  deleteItems, valueKind, loadValue, setLoadValue, describeValue, DEFAULT_TIME,
} from "./spec.js";
import { convertSpecUnits, unitFactors } from "./units.js";

// the material library of GET /api/materials ({name: {E, nu, rho, yield_strength, ...}} in SI), or null
let MATERIALS = null;
export function setMaterials(list) {
  MATERIALS = list && typeof list === "object" && !Array.isArray(list) ? list : null;
}
// section fields a library material supplies (stresses in Pa, converted to the spec's units for display)
const MATERIAL_FIELDS = { E: true, nu: false, rho: false, yield_strength: true, fatigue_strength: true };

let fieldSeq = 0;
const ID_RE = /^[A-Za-z_][A-Za-z0-9_-]{0,31}$/;

/**
 * The field an error is about, as the panels name it: a load value that varies in time is checked by the
 * server as "functions.Fy" (and, a table that is not valid, also as "functions.Fy.str": the other choice of
 * the union, which says nothing the first does not): both are the load's "Fy".
 */
function errorSub(field) {
  const m = field.match(/^functions\.(Fx|Fy|M|dx|dy|rotation)(\..*)?$/);
  return m ? m[1] : field;
}

/** Errors grouped by item key ("link-0", "spec"). */
export function groupErrors(errors) {
  const out = new Map();
  const union = (e) => /\.functions\.\w+\.str$/.test(e.field || "")
    && errors.some((o) => o !== e && o.field === e.field.slice(0, -4));
  for (const e of errors) {
    if (union(e)) continue;
    const p = parseFieldPath(e.field);
    const key = p.kind === "spec" ? "spec" : `${p.kind}-${p.index}`;
    if (!out.has(key)) out.set(key, []);
    out.get(key).push({ ...e, sub: p.kind === "load" ? errorSub(p.field) : p.field });
  }
  return out;
}

export const isDynamic = (spec) => spec.analysis === "dynamic";

export function describeLoad(load, u) {
  const unit = { Fx: u.force, Fy: u.force, M: u.moment, dx: u.length, dy: u.length, rotation: "rad" };
  const parts = loadFields(load).map((f) => `${f} ${describeValue(loadValue(load, f), (v) => fmt(v, 4))} ${unit[f]}`);
  if (load.unknown && load.unknown.length) parts.push(`unknown ${load.unknown.join(", ")}`);
  if (load.follower) parts.push("follower");
  return parts.join(", ") || "(empty)";
}

/**
 * The outline: every joint, link and load with its errors. Keyboard: Tab reaches the list (one stop),
 * the arrow keys (Home, End) move between items, Enter or Space selects, Shift adds to the selection.
 */
export function renderOutline(container, store, errors) {
  const spec = store.spec;
  const u = unitsOf(spec);
  const groups = groupErrors(errors);
  const sel = store.selection;
  const focusKey = sel ? `${sel.kind}-${sel.index}` : spec.joints.length ? "joint-0" : spec.links.length ? "link-0" : "load-0";
  const choose = (e, kind, index) => (e.shiftKey || e.ctrlKey || e.metaKey ? store.toggleSelect({ kind, index }) : store.select({ kind, index }));
  const onKey = (e, kind, index) => {
    const items = [...container.querySelectorAll("li.item")];
    const at = items.indexOf(e.currentTarget);
    const go = (i) => {
      const el = items[Math.max(0, Math.min(items.length - 1, i))];
      if (!el) return;
      for (const it of items) it.tabIndex = -1;
      el.tabIndex = 0;
      el.focus();
    };
    if (e.key === "ArrowDown" || e.key === "ArrowRight") go(at + 1);
    else if (e.key === "ArrowUp" || e.key === "ArrowLeft") go(at - 1);
    else if (e.key === "Home") go(0);
    else if (e.key === "End") go(items.length - 1);
    else if (e.key === "Enter" || e.key === " ") choose(e, kind, index);
    else return;
    e.preventDefault();
    e.stopPropagation();
  };
  const item = (kind, index, label, detail) => {
    const key = `${kind}-${index}`;
    const errs = groups.get(key) || [];
    const active = store.isSelected(kind, index);
    return h("li", {
      class: `item${active ? " active" : ""}${errs.length ? " has-error" : ""}`,
      testid: `item-${key}`,
      role: "option",
      "aria-selected": active ? "true" : "false",
      tabindex: key === focusKey ? "0" : "-1",
      onclick: (e) => choose(e, kind, index),
      onkeydown: (e) => onKey(e, kind, index),
    },
    h("span", { class: "item-label" }, label), h("span", { class: "item-detail" }, detail),
    errs.map((e) => h("div", { class: "item-error", testid: `item-error-${key}` }, `${e.sub || kind}: ${e.message}`)));
  };
  const specErrs = (groups.get("spec") || []).map((e) =>
    h("div", { class: "item-error", testid: "item-error-spec" }, `${e.field || "spec"}: ${e.message}`));
  const list = (name, children) => h("ul", { role: "listbox", "aria-label": name, "aria-multiselectable": "true" }, children);
  const count = store.selectedItems().length;
  container.replaceChildren(...[
    h("div", { class: "outline-spec", onclick: () => store.select(null) },
      h("strong", {}, spec.name || "untitled"), ` · ${u.length}, ${u.force}${isDynamic(spec) ? " · dynamic" : ""}`, specErrs),
    count > 1 ? h("div", { class: "muted", testid: "selection-count" }, `${count} items selected`) : null,
    h("h4", {}, `Joints (${spec.joints.length})`),
    list("joints", spec.joints.map((j, i) => item("joint", i, j.id,
      `(${fmt(j.x, 4)}, ${fmt(j.y, 4)}) ${j.type === "revolute" ? "pin" : ""} ${supportOf(j) === "none" ? "" : SUPPORTS[supportOf(j)]}${j.mass ? ` · ${fmt(j.mass, 4)} kg` : ""}`))),
    h("h4", {}, `Links (${spec.links.length})`),
    list("links", spec.links.map((l, i) => item("link", i, l.id,
      `${l.start}→${l.end} ${l.shape?.type && l.shape.type !== "straight" ? l.shape.type : ""}${l.line_load ? " · line load" : ""}`))),
    h("h4", {}, `Loads (${spec.loads.length})`),
    list("loads", spec.loads.map((ld, i) => item("load", i, `@${ld.joint}`, describeLoad(ld, u)))),
  ].filter(Boolean));
}

/** Build form rows; every committed change is one undoable edit. */
class Form {
  constructor(store, errors) {
    this.store = store;
    this.errors = errors; // [{sub, message}] of the selected item
    this.used = new Set();
  }

  /** A labelled row; it shows the errors of `field` (and of its sub-fields unless `exact`) and of `also`. */
  row(label, field, control, unit, { exact = false, also = [] } = {}) {
    const errs = this.errors.filter((e) => e.sub === field || (!exact && field && e.sub.startsWith(`${field}.`)) || also.includes(e.sub));
    errs.forEach((e) => this.used.add(e));
    if (errs.length) control.classList.add("invalid");
    // the label names its field (for screen readers, and a click on it focuses the field)
    const labelable = ["INPUT", "SELECT", "TEXTAREA"].includes(control.tagName);
    if (labelable && !control.id) control.id = `field-${++fieldSeq}`;
    return h("div", { class: "row" },
      h("label", { for: labelable ? control.id : null }, label),
      h("div", { class: "ctl" }, control, unit ? h("span", { class: "unit" }, unit) : null),
      errs.map((e) => h("div", { class: "field-error", testid: `field-error-${field}` }, e.message)));
  }

  /** A number field; required fields refuse empty input. set(spec, value|null). */
  number(label, field, value, unit, set, { required = false, placeholder, also } = {}) {
    const input = h("input", { type: "text", inputmode: "decimal", value: value ?? "", testid: `prop-${field}`, placeholder: placeholder ?? (required ? "" : "—") });
    input.addEventListener("change", () => {
      const v = parseNum(input.value);
      if (Number.isNaN(v) || (required && v === null)) {
        input.classList.add("invalid");
        input.title = required ? "enter a number" : "enter a number, or leave empty";
        return;
      }
      this.store.edit(`set ${field}`, (spec) => set(spec, v));
    });
    return this.row(label, field, input, unit, { also });
  }

  text(label, field, value, set, { validate } = {}) {
    const input = h("input", { type: "text", value: value ?? "", testid: `prop-${field}` });
    input.addEventListener("change", () => {
      const problem = validate ? validate(input.value) : null;
      if (problem) {
        input.classList.add("invalid");
        input.title = problem;
        return;
      }
      this.store.edit(`set ${field}`, (spec) => set(spec, input.value));
    });
    return this.row(label, field, input);
  }

  select(label, field, value, options, set, { exact = false, also } = {}) {
    const sel = h("select", { testid: `prop-${field}` },
      Object.entries(options).map(([v, l]) => h("option", { value: v, selected: v === value ? "" : null }, l)));
    sel.addEventListener("change", () => this.store.edit(`set ${field}`, (spec) => set(spec, sel.value)));
    return this.row(label, field, sel, null, { exact, also });
  }

  check(label, field, value, set) {
    const box = h("input", { type: "checkbox", checked: Boolean(value), testid: `prop-${field}` });
    box.addEventListener("change", () => this.store.edit(`set ${field}`, (spec) => set(spec, box.checked)));
    return this.row(label, field, box);
  }

  /**
   * A load value of a dynamic analysis: a number or a formula in t typed in one field, or a table of
   * (t, value) rows; `get()` is the value as given, `set(spec, v)` stores a number, text, table or null.
   */
  timeValue(label, field, value, unit, set) {
    const kind = valueKind(value);
    const mode = h("select", { testid: `prop-${field}-kind`, "aria-label": `${label}: a value or a table over time` },
      h("option", { value: "value", selected: kind !== "table" ? "" : null }, "value or f(t)"),
      h("option", { value: "table", selected: kind === "table" ? "" : null }, "table"));
    mode.addEventListener("change", () => this.store.edit(`set ${field}`, (spec) => {
      if (mode.value === "table") {
        const v0 = typeof value === "number" ? value : 0;
        return set(spec, { t: [0, 1], value: [v0, v0] });
      }
      const first = kind === "table" && Array.isArray(value.value) && Number.isFinite(value.value[0]) ? value.value[0] : 0;
      return set(spec, first);
    }));
    if (kind !== "table") {
      const input = h("input", {
        type: "text", value: kind === "none" ? "" : String(value), testid: `prop-${field}`, placeholder: "—", "aria-label": `${label}${unit ? ` [${unit}]` : ""}`,
        title: "a number, or a formula in t (s), e.g. 0.5*sin(2*pi*3*t) or min(t, 1)",
      });
      input.addEventListener("change", () => {
        const v = numberOrFormula(input.value);
        this.store.edit(`set ${field}`, (spec) => set(spec, v));
      });
      return this.row(label, field, h("span", { class: "time-value" }, input, mode), unit);
    }
    const rows = value.t.map((t, r) => {
      const cellInput = (key, k, v) => {
        const input = h("input", { type: "text", size: 6, value: v ?? "", testid: `prop-${field}-${key}-${r}`, "aria-label": `${label} ${key === "t" ? "time" : "value"} ${r + 1}` });
        input.addEventListener("change", () => {
          const n = parseNum(input.value);
          if (n === null || Number.isNaN(n)) {
            input.classList.add("invalid");
            input.title = "enter a number";
            return;
          }
          this.store.edit(`set ${field}`, (spec) => {
            const tab = { t: [...value.t], value: [...value.value] };
            tab[k][r] = n;
            return set(spec, tab);
          });
        });
        return h("td", {}, input);
      };
      return h("tr", {},
        cellInput("t", "t", t), cellInput("v", "value", value.value[r]),
        h("td", {}, h("button", {
          class: "small", testid: `prop-${field}-del-${r}`, title: "delete this row", disabled: value.t.length < 2 ? "" : null,
          onclick: () => this.store.edit(`set ${field}`, (spec) => set(spec, { t: value.t.filter((_, k) => k !== r), value: value.value.filter((_, k) => k !== r) })),
        }, "×")));
    });
    const add = h("button", {
      class: "small", testid: `prop-${field}-add`, title: "a row after the last",
      onclick: () => this.store.edit(`set ${field}`, (spec) => {
        const n = value.t.length, last = value.t[n - 1] ?? 0;
        const dt = n > 1 ? last - value.t[n - 2] : 0.1;
        return set(spec, { t: [...value.t, Number((last + (dt > 0 ? dt : 0.1)).toPrecision(12))], value: [...value.value, value.value[n - 1] ?? 0] });
      }),
    }, "+ row");
    const tab = h("table", { class: "data time-table", testid: `prop-${field}-table` },
      h("thead", {}, h("tr", {}, h("th", {}, "t [s]"), h("th", {}, `value${unit ? ` [${unit}]` : ""}`), h("th", {}, ""))),
      h("tbody", {}, rows));
    return this.row(label, field, h("div", { class: "time-table-box" }, mode, tab, add), null);
  }

  /** Errors of the item that no row claimed. */
  rest() {
    return this.errors.filter((e) => !this.used.has(e))
      .map((e) => h("div", { class: "field-error", testid: "field-error-item" }, `${e.sub ? `${e.sub}: ` : ""}${e.message}`));
  }
}

const setOpt = (obj, key, v) => {
  if (v === null || v === undefined || v === "") delete obj[key];
  else obj[key] = v;
};

function jointForm(f, store, i, u) {
  const j = store.spec.joints[i];
  const sup = supportOf(j);
  const rows = [
    f.text("id", "id", j.id, (s, v) => renameItem(s, "joint", i, v.trim()), { validate: (v) => idProblem(store.spec, v.trim(), j.id) }),
    f.number("x", "x", j.x, u.length, (s, v) => (s.joints[i].x = v), { required: true }),
    f.number("y", "y", j.y, u.length, (s, v) => (s.joints[i].y = v), { required: true }),
    f.select("joint type", "type", j.type || "clamped", { clamped: "clamped (rigid)", revolute: "revolute (pin)" }, (s, v) => (s.joints[i].type = v)),
    f.select("support", "ground", sup, SUPPORTS, (s, v) => setSupport(s.joints[i], v)),
  ];
  if (isDynamic(store.spec) || j.mass != null) {
    rows.push(f.number("point mass", "mass", j.mass, "kg (SI)", (s, v) => setOpt(s.joints[i], "mass", v)));
  }
  if (sup === "slider") {
    const dir = j.ground.slider;
    rows.push(f.number("slider dx", "ground.slider.0", dir[0], "", (s, v) => (s.joints[i].ground.slider[0] = v ?? 0)));
    rows.push(f.number("slider dy", "ground.slider.1", dir[1], "", (s, v) => (s.joints[i].ground.slider[1] = v ?? 0)));
  }
  const loads = store.spec.loads.map((ld, k) => [ld, k]).filter(([ld]) => ld.joint === j.id);
  rows.push(h("div", { class: "sub" }, h("h4", {}, "Loads here"),
    loads.length ? loads.map(([ld, k]) => h("button", { class: "chip", onclick: () => store.select({ kind: "load", index: k }) }, describeLoad(ld, u)))
      : h("span", { class: "muted" }, "none"),
    h("button", {
      class: "small", testid: "add-load-here",
      onclick: () => store.edit("add load", (s) => {
        s.loads.push({ joint: j.id, Fy: -1 });
        store.selection = { kind: "load", index: s.loads.length - 1 };
      }),
    }, "+ load")));
  return rows;
}

function shapeRows(f, link, i, u) {
  const sh = link.shape || { type: "straight" };
  const rows = [f.select("shape", "shape", sh.type, Object.fromEntries(SHAPES.map((s) => [s, s])),
    (s, v) => { s.links[i].shape = defaultShape(v, s.links[i], s); })];
  const listField = (label, field, key, unit) => {
    const input = h("input", { type: "text", value: (sh[key] || []).join(", "), testid: `prop-${field}` });
    input.addEventListener("change", () => {
      const v = parseList(input.value);
      if (!v || !v.length) return input.classList.add("invalid");
      f.store.edit(`set ${field}`, (s) => (s.links[i].shape[key] = v));
    });
    return f.row(label, field, input, unit);
  };
  if (sh.type === "arc") rows.push(f.number("sweep", "shape.sweep", sh.sweep, "rad", (s, v) => (s.links[i].shape.sweep = v ?? 0), { required: true }));
  if (sh.type === "fourier") rows.push(listField("sine c₁, c₂…", "shape.sine", "sine", "rad"));
  if (sh.type === "poly") rows.push(listField("coeffs a₀, a₁…", "shape.coeffs", "coeffs", "rad"));
  if (sh.type === "expr") rows.push(f.text("η(u) =", "shape.eta", sh.eta, (s, v) => (s.links[i].shape.eta = v)));
  if (sh.type === "points") {
    const input = h("textarea", { rows: 2, testid: "prop-shape.xy" }, (sh.xy || []).map((p) => p.join(" ")).join("\n"));
    input.addEventListener("change", () => {
      const pts = input.value.split("\n").map((line) => parseList(line)).filter((p) => p && p.length);
      if (!pts.length || pts.some((p) => p.length !== 2)) return input.classList.add("invalid");
      f.store.edit("set shape.xy", (s) => (s.links[i].shape.xy = pts));
    });
    rows.push(f.row("points x y", "shape.xy", input, u.length));
  }
  if (sh.type !== "straight" && sh.type !== "points") {
    rows.push(f.select("η frame", "eta_frame", link.eta_frame || "chord", { chord: "chord", global: "global" }, (s, v) => setOpt(s.links[i], "eta_frame", v === "chord" ? null : v)));
  }
  return rows;
}

const SECTION_FIELDS = [
  ["E", "modulus"], ["I", "inertia"], ["b", "length"], ["h", "length"], ["A", "area"], ["G", "modulus"], ["nu", ""], ["kappa", ""], ["c", "length"],
  ["rho", "kg/m³ (SI)"], ["yield_strength", "modulus"], ["fatigue_strength", "modulus"],
];

/** The material's value of a section field in the spec's units (for the placeholder), or null. */
function materialValue(spec, name, key) {
  const entry = MATERIALS && name ? MATERIALS[name] : null;
  if (!entry || entry[key] == null || !(key in MATERIAL_FIELDS)) return null;
  if (!MATERIAL_FIELDS[key]) return entry[key];
  const k = unitFactors({ length: "m", force: "N" }, spec.units || {})?.("stress");
  return k ? Number((entry[key] * k).toPrecision(6)) : null;
}

function materialRow(f, store, i) {
  const sec = store.spec.links[i].section;
  const names = Object.keys(MATERIALS || {});
  const options = { "": "— none (give E yourself)", ...Object.fromEntries(names.map((n) => [n, n])) };
  if (sec.material && !(sec.material in options)) options[sec.material] = `${sec.material} (not in the library)`;
  return f.select("material", "section.material", sec.material || "", options, (s, v) => {
    const section = s.links[i].section;
    if (!v) {
      // leaving the library: keep the material's values as the section's own
      for (const key of Object.keys(MATERIAL_FIELDS)) {
        const mv = materialValue(s, section.material, key);
        if (section[key] == null && mv != null) section[key] = mv;
      }
      delete section.material;
      return;
    }
    section.material = v;
    // the material supplies these: the section's own values would override it
    for (const key of Object.keys(MATERIAL_FIELDS)) if (MATERIALS?.[v]?.[key] != null) delete section[key];
  });
}

/** A number, or a formula in u kept as text (the solver parses it; blank: not given). */
function numberOrFormula(v) {
  const t = v.trim(), n = Number(t);
  return t === "" ? null : Number.isFinite(n) ? n : t;
}

function lineLoadRows(f, link, i, u) {
  const ll = link.line_load || {};
  const perLength = `${u.force}/${u.length}`;
  const setLL = (key, parse) => (s, v) => {
    const l = s.links[i];
    l.line_load = { ...(l.line_load || {}) };
    setOpt(l.line_load, key, parse(v));
    if (!Object.keys(l.line_load).length) delete l.line_load;
  };
  const rows = [
    h("h4", {}, "Distributed load"),
    f.text(`line load qx (${perLength}, or a formula in u)`, "line_load.qx", ll.qx ?? "", setLL("qx", numberOrFormula)),
    f.text(`line load qy (${perLength}, or a formula in u)`, "line_load.qy", ll.qy ?? "", setLL("qy", numberOrFormula)),
  ];
  if (!link.rigid) {
    rows.push(f.number("follower pressure (left normal)", "line_load.normal", ll.normal, perLength,
      setLL("normal", (v) => v)));
  }
  return rows;
}

/** A steel strip 10 x 1 mm, in the spec's units (a link given a section by the editor). */
function defaultSection(s) {
  const k = unitFactors({ length: "m", force: "N" }, s.units || {}) || (() => 1);
  const tidy = (x) => Number(x.toPrecision(12));
  return { E: tidy(2e11 * k("stress")), b: tidy(0.01 * k("length")), h: tidy(0.001 * k("length")) };
}

/**
 * Dynamic analysis: what the link's mass comes from, its section's rho (kg/m³) and area (A, or b × h), or
 * what is missing; "give it a section" turns an EI link into a steel strip of the same stiffness' kind.
 */
function massRow(f, store, i, u) {
  const link = store.spec.links[i];
  const sec = link.section;
  let text, ok = false, fix = null;
  if (!sec) {
    text = link.rigid ? "a rigid body in motion needs its mass: a section with ρ and an area (its E is not used)"
      : "a link in motion needs its mass: a section with ρ and an area";
    fix = h("button", {
      class: "small", testid: "give-section",
      onclick: () => store.edit("give the link a section", (s) => {
        const l = s.links[i];
        delete l.EI;
        l.section = { ...defaultSection(s), rho: 7850 };
      }),
    }, "give it a section (steel)");
  } else {
    const rho = sec.rho ?? materialValue(store.spec, sec.material, "rho");
    const area = sec.A != null ? `A ${fmt(sec.A, 4)} ${u.area}` : sec.b != null && sec.h != null ? `A = b×h = ${fmt(sec.b * sec.h, 4)} ${u.area}` : null;
    const missing = [rho == null ? "ρ (section rho, kg/m³)" : null, area == null ? "an area (A, or b and h)" : null].filter(Boolean);
    ok = !missing.length;
    text = ok ? `ρ ${fmt(rho, 5)} kg/m³${sec.rho == null ? " (material)" : ""} · ${area}${link.rigid ? " · a rigid body" : ""}`
      : `missing ${missing.join(" and ")}`;
  }
  const info = h("span", { class: ok ? "mass-info" : "mass-info missing", testid: "link-mass" }, text);
  return f.row("mass (motion)", "section", h("span", { class: "mass-box" }, info, fix), null, { exact: true, also: ["rigid"] });
}

function linkForm(f, store, i, u) {
  const link = store.spec.links[i];
  const ids = Object.fromEntries(store.spec.joints.map((j) => [j.id, j.id]));
  const mode = link.rigid ? "rigid" : link.section ? "section" : "EI";
  const rows = [
    f.text("id", "id", link.id, (s, v) => renameItem(s, "link", i, v.trim()), { validate: (v) => idProblem(store.spec, v.trim(), link.id) }),
    f.select("start (source)", "start", link.start, ids, (s, v) => (s.links[i].start = v)),
    f.select("end (sink)", "end", link.end, ids, (s, v) => (s.links[i].end = v)),
    f.select("stiffness", "stiffness", mode, { EI: "EI", section: "section (E, I or b×h)", rigid: "rigid body" }, (s, v) => {
      const l = s.links[i];
      const guess = l.EI ?? (l.section ? l.section.E * (l.section.I ?? (l.section.b * l.section.h ** 3) / 12) : 1);
      const EI = Number.isFinite(guess) && guess > 0 ? guess : 1; // (a material's section has no E of its own)
      delete l.rigid;
      if (v === "EI") { delete l.section; l.EI = EI; }
      if (v === "section") {
        delete l.EI;
        // a steel strip 10 x 1 mm, in the spec's units (with steel's density in a dynamic analysis)
        l.section = l.section || { ...defaultSection(s), ...(isDynamic(s) ? { rho: 7850 } : {}) };
      }
      if (v === "rigid") { l.rigid = true; }
    }),
  ];
  if (isDynamic(store.spec)) rows.push(massRow(f, store, i, u));
  if (mode === "EI" || (mode === "rigid" && link.EI != null)) rows.push(f.number("EI", "EI", link.EI, u.EI, (s, v) => setOpt(s.links[i], "EI", v)));
  if (mode === "section") {
    if (MATERIALS) rows.push(materialRow(f, store, i));
    for (const [key, unitKey] of SECTION_FIELDS) {
      const fromMaterial = materialValue(store.spec, link.section.material, key);
      rows.push(f.number(key, `section.${key}`, link.section[key], unitKey ? (u[unitKey] ?? unitKey) : "", (s, v) => setOpt(s.links[i].section, key, v),
        { placeholder: fromMaterial != null ? `${fromMaterial} (material)` : undefined }));
    }
  }
  if (mode !== "rigid") {
    // axial and shear rigidity (Simo-Reissner; blank: from the section, else inextensible / shear-rigid)
    rows.push(f.number("EA (axial)", "EA", link.EA, u.force, (s, v) => setOpt(s.links[i], "EA", v)));
    rows.push(f.number("GA (shear, κGA)", "GA", link.GA, u.force, (s, v) => setOpt(s.links[i], "GA", v)));
  }
  rows.push(...lineLoadRows(f, link, i, u));
  rows.push(...shapeRows(f, link, i, u));
  rows.push(f.number("length", "length", link.length, u.length, (s, v) => setOpt(s.links[i], "length", v)));
  rows.push(f.text("taper I(u)/I(0)", "taper", link.taper ?? "", (s, v) => {
    const t = v.trim(), n = Number(t);
    setOpt(s.links[i], "taper", t === "" ? null : Number.isFinite(n) ? n : t);
  }));
  return rows;
}

function loadForm(f, store, i, u) {
  const ld = store.spec.loads[i];
  const ids = Object.fromEntries(store.spec.joints.map((j) => [j.id, j.id]));
  const unit = { Fx: u.force, Fy: u.force, M: u.moment, dx: u.length, dy: u.length, rotation: "rad" };
  const title = { Fx: "force Fx", Fy: "force Fy", M: "moment M", dx: "prescribed dx", dy: "prescribed dy", rotation: "prescribed rotation" };
  const dynamic = isDynamic(store.spec);
  const valueRow = (k) => {
    const v = loadValue(ld, k);
    // a dynamic analysis takes a number, a formula in t or a table; a static one numbers (a value in time
    // is still shown as it is, with the server's error next to it)
    if (dynamic || (valueKind(v) !== "number" && valueKind(v) !== "none")) {
      return f.timeValue(title[k], k, v, unit[k], (s, val) => setLoadValue(s.loads[i], k, val));
    }
    return f.number(title[k], k, v, unit[k], (s, val) => setLoadValue(s.loads[i], k, val));
  };
  return [
    f.select("joint", "joint", ld.joint, ids, (s, v) => (s.loads[i].joint = v)),
    dynamic ? h("p", { class: "muted" }, "Dynamic analysis: a value is a number, a formula in t (s), e.g. 0.5*sin(2*pi*3*t), or a table of (t, value) rows, linear between them.") : null,
    ...LOAD_FIELDS.map(valueRow),
    store.spec.analysis === "inverse" || ld.unknown
      ? f.row("unknown (inverse)", "unknown", h("span", { class: "checks" }, ["Fx", "Fy", "M"].map((k) => h("label", {},
        h("input", {
          type: "checkbox", checked: (ld.unknown || []).includes(k), testid: `prop-unknown-${k}`,
          onchange: (e) => store.edit("set unknown", (s) => {
            const set = new Set(s.loads[i].unknown || []);
            if (e.target.checked) set.add(k);
            else set.delete(k);
            setOpt(s.loads[i], "unknown", set.size ? ["Fx", "Fy", "M"].filter((x) => set.has(x)) : null);
          }),
        }), k))))
      : null,
    f.check("follower (Fx, Fy turn with the joint)", "follower", ld.follower === true, (s, v) => setOpt(s.loads[i], "follower", v ? true : null)),
    h("p", { class: "muted" }, "Leave a field empty when it is not given. A force and a prescribed motion of the same direction exclude each other."),
  ];
}

function specForm(f, store, u) {
  const s0 = store.spec;
  const sv = s0.solver || {};
  const setSolver = (key, parse = (v) => v) => (s, v) => {
    s.solver = s.solver || {};
    setOpt(s.solver, key, v === null || v === "" ? null : parse(v));
  };
  return [
    f.text("name", "name", s0.name, (s, v) => (s.name = v)),
    f.select("analysis", "analysis", s0.analysis || "forward",
      { forward: "static: forward (loads → shape)", inverse: "static: inverse (shape → loads)", dynamic: "dynamic (motion in time)" },
      (s, v) => {
        setOpt(s, "analysis", v === "forward" ? null : v);
        if (v === "dynamic") s.dynamics = s.dynamics || { time: { ...DEFAULT_TIME } };
        else delete s.dynamics; // (time stepping is for a dynamic analysis only; undo brings it back)
      }, { exact: true }),
    // changing a unit converts every value of the spec (lengths, forces, moments, rigidities, stresses)
    f.select("length unit", "units.length", u.length, { m: "m", cm: "cm", mm: "mm", um: "µm", in: "in" }, (s, v) => convertSpecUnits(s, { length: v })),
    f.select("force unit", "units.force", u.force, { N: "N", kN: "kN", mN: "mN", uN: "µN", lbf: "lbf" }, (s, v) => convertSpecUnits(s, { force: v })),
    f.text("gravity gx, gy (m/s², SI; self-weight of links with section ρ)", "gravity", (s0.gravity || []).join(", "), (s, v) => {
      const parts = v.split(",").map((t) => t.trim()).filter((t) => t !== "");
      setOpt(s, "gravity", parts.length === 2 && parts.every((t) => Number.isFinite(Number(t))) ? parts.map(Number) : null);
    }),
    ...(isDynamic(s0) ? dynamicsRows(f, store, u) : []),
    h("h4", {}, "Solver"),
    f.select("method", "solver.method", sv.method || "gmsm", { gmsm: "gmsm (multiple shooting)", gsm: "gsm (single shooting)", "bounded-gn": "bounded-gn" }, setSolver("method")),
    f.number("tol", "solver.tol", sv.tol, "", setSolver("tol")),
    f.select("model", "solver.model", sv.model || "auto", { auto: "auto", elastica: "elastica", extensible: "extensible (EA)", reissner: "Reissner (EA, GA)", timoshenko: "timoshenko (= Reissner)", "thesis-shear": "thesis shear (Eq. 5.1d)" }, setSolver("model")),
    f.select("integrator", "solver.integrator", sv.integrator || "dop853", { dop853: "dop853", dopri5: "dopri5", rk4: "rk4", series5: "series5 (power series, App. D)", series7: "series7 (power series, App. D)" }, setSolver("integrator")),
    f.number("segments", "solver.segments", sv.segments, "", setSolver("segments", Math.round)),
    f.number("steps", "solver.steps", sv.steps, "", setSolver("steps", Math.round)),
    f.number("max iterations", "solver.max_iterations", sv.max_iterations, "", setSolver("max_iterations", Math.round)),
    f.number("time limit", "solver.time_limit", sv.time_limit, "s", setSolver("time_limit")),
    f.check("continuation", "solver.continuation", sv.continuation !== false, (s, v) => setSolver("continuation")(s, v ? null : false)),
    f.check("stability test", "solver.stability", sv.stability !== false, (s, v) => setSolver("stability")(s, v ? null : false)),
    f.check("stable path", "solver.stable_path", sv.stable_path !== false, (s, v) => setSolver("stable_path")(s, v ? null : false)),
  ];
}

/** The time stepping of a dynamic analysis: time grid, Newmark, damping, rotary inertia, the preload. */
function dynamicsRows(f, store, u) {
  const dyn = store.spec.dynamics || {};
  const time = dyn.time || {};
  const nm = dyn.newmark || {};
  const setIn = (path, parse = (v) => v) => (s, v) => {
    s.dynamics = s.dynamics || { time: { ...DEFAULT_TIME } };
    let obj = s.dynamics;
    for (const key of path.slice(0, -1)) obj = obj[key] = obj[key] || {};
    setOpt(obj, path[path.length - 1], v === null ? null : parse(v));
    if (path.length > 1 && path[0] !== "time" && !Object.keys(s.dynamics[path[0]]).length) delete s.dynamics[path[0]];
  };
  const scheme = nm.a1 != null || nm.a2 != null ? "pair" : nm.rho_inf != null ? "bossak" : "sigma";
  const rows = [
    h("h4", {}, "Dynamics (time in s)"),
    f.number("end time", "dynamics.time.end", time.end, "s", setIn(["time", "end"]), { required: true, also: ["dynamics.time", "dynamics"] }),
    f.number("time step", "dynamics.time.step", time.step, "s", setIn(["time", "step"]), { required: true }),
    f.number("output every", "dynamics.time.output_every", time.output_every, "steps", setIn(["time", "output_every"], Math.round), { placeholder: "1" }),
    f.select("integrator", "dynamics.newmark", scheme,
      { sigma: "Newmark, decay factor σ", pair: "Newmark (a1, a2)", bossak: "Bossak α (ρ∞)" }, (s, v) => {
        s.dynamics = s.dynamics || { time: { ...DEFAULT_TIME } };
        if (v === "pair") s.dynamics.newmark = { a1: 0.505, a2: 0.505 };
        else if (v === "bossak") s.dynamics.newmark = { rho_inf: 0.9 };
        else delete s.dynamics.newmark;
      }, { exact: true }),
  ];
  if (scheme === "bossak") {
    // second order; damps what a step does not resolve down to ρ∞ per step (1: no damping)
    rows.push(f.number("ρ∞ (high-frequency radius)", "dynamics.newmark.rho_inf", nm.rho_inf, "",
      setIn(["newmark", "rho_inf"]), { placeholder: "0 to 1" }));
  } else if (scheme === "pair") {
    rows.push(f.number("a1 (γ)", "dynamics.newmark.a1", nm.a1, "", setIn(["newmark", "a1"])));
    rows.push(f.number("a2 (2β)", "dynamics.newmark.a2", nm.a2, "", setIn(["newmark", "a2"])));
  } else {
    rows.push(f.number("σ (amplitude decay)", "dynamics.newmark.sigma", nm.sigma, "", setIn(["newmark", "sigma"]),
      { placeholder: "0.005 (default)" }));
  }
  rows.push(f.number("mass damping", "dynamics.damping.mass", dyn.damping?.mass, "1/s", setIn(["damping", "mass"]), { placeholder: "0", also: ["dynamics.damping"] }));
  // Rayleigh: a mode of angular frequency ω gets the damping ratio mass / 2ω + stiffness ω / 2
  rows.push(f.number("stiffness damping", "dynamics.damping.stiffness", dyn.damping?.stiffness, "s",
    setIn(["damping", "stiffness"]), { placeholder: "0", also: ["dynamics.damping"] }));
  rows.push(f.check("rotary inertia ρI of the sections", "dynamics.rotary_inertia", dyn.rotary_inertia !== false,
    (s, v) => setIn(["rotary_inertia"])(s, v ? null : false)));
  rows.push(f.select("mass at the nodes", "dynamics.mass_lumping", dyn.mass_lumping ?? "gregory",
    { gregory: "Gregory weights (4th order)", trapezoidal: "trapezoidal (2nd order)" },
    (s, v) => setIn(["mass_lumping"])(s, v === "gregory" ? null : v)));
  rows.push(...initialVelocityRows(f, store, u, setIn));
  rows.push(preloadEditor(f, store, u));
  return rows;
}

/**
 * The initial velocity: a rigid-body field v + ω k × (r − r_about) at t = 0 (empty: at rest); the server refuses
 * a field that moves a ground, and says so under these fields.
 */
function initialVelocityRows(f, store, u, setIn) {
  const iv = store.spec.dynamics?.initial_velocity || {};
  const about = { "": "the origin (0, 0)" };
  for (const j of store.spec.joints) about[j.id] = `joint ${j.id}`;
  const point = Array.isArray(iv.about);
  if (point) about["(point)"] = `the point (${iv.about.join(", ")})`;
  const at = ["initial_velocity"];
  return [
    h("h5", {}, "Initial velocity (a rigid-body field at t = 0)"),
    f.number("vx", "dynamics.initial_velocity.vx", iv.vx, `${u.length}/s`, setIn([...at, "vx"]),
      { placeholder: "0", also: ["dynamics.initial_velocity"] }),
    f.number("vy", "dynamics.initial_velocity.vy", iv.vy, `${u.length}/s`, setIn([...at, "vy"]), { placeholder: "0" }),
    f.number("ω", "dynamics.initial_velocity.omega", iv.omega, "rad/s", setIn([...at, "omega"]), { placeholder: "0" }),
    f.select("about", "dynamics.initial_velocity.about", point ? "(point)" : (iv.about || ""), about,
      (s, v) => { if (v !== "(point)") setIn([...at, "about"])(s, v || null); }, { exact: true }),
  ];
}

/**
 * The preload: loads of a static solve whose equilibrium is the start, released at t = 0 (empty: the
 * mechanism starts undeformed). One row per load: its joint and the values given; each cell one edit.
 */
function preloadEditor(f, store, u) {
  const spec = store.spec;
  const list = spec.dynamics?.preload || [];
  const unit = { Fx: u.force, Fy: u.force, M: u.moment, dx: u.length, dy: u.length, rotation: "rad" };
  const errs = (k, field) => f.errors.filter((e) => e.sub === `dynamics.preload[${k}]${field ? `.${field}` : ""}` || (!field && e.sub.startsWith(`dynamics.preload[${k}].`) && !LOAD_FIELDS.concat("joint").some((x) => e.sub === `dynamics.preload[${k}].${x}`)));
  const claim = (list2) => list2.forEach((e) => f.used.add(e));
  const edit = (fn) => store.edit("set preload", (s) => {
    s.dynamics = s.dynamics || { time: { ...DEFAULT_TIME } };
    s.dynamics.preload = s.dynamics.preload || [];
    fn(s.dynamics.preload);
    if (!s.dynamics.preload.length) delete s.dynamics.preload;
  });
  const ids = spec.joints.map((j) => j.id);
  const body = list.map((ld, k) => {
    const jErr = errs(k, "joint");
    claim(jErr);
    const joint = h("select", { testid: `preload-${k}-joint`, "aria-label": `preload ${k + 1} joint`, class: jErr.length ? "invalid" : null, title: jErr.map((e) => e.message).join("\n") || null },
      [...new Set([...ids, ld.joint])].map((id) => h("option", { value: id, selected: id === ld.joint ? "" : null }, id)));
    joint.addEventListener("change", () => edit((p) => { p[k].joint = joint.value; }));
    const cells = LOAD_FIELDS.map((field) => {
      const e = errs(k, field);
      claim(e);
      const input = h("input", {
        type: "text", size: 5, value: ld[field] ?? "", testid: `preload-${k}-${field}`, placeholder: "—",
        "aria-label": `preload ${k + 1} ${field} [${unit[field]}]`, class: e.length ? "invalid" : null, title: e.map((x) => x.message).join("\n") || null,
      });
      input.addEventListener("change", () => {
        const v = parseNum(input.value);
        if (Number.isNaN(v)) {
          input.classList.add("invalid");
          input.title = "enter a number, or leave empty";
          return;
        }
        edit((p) => setOpt(p[k], field, v));
      });
      return h("td", {}, input);
    });
    const rest = errs(k, "");
    claim(rest);
    return [
      h("tr", { testid: `preload-row-${k}` }, h("td", {}, joint), cells,
        h("td", {}, h("button", { class: "small", testid: `preload-${k}-delete`, title: "delete this preload", onclick: () => edit((p) => p.splice(k, 1)) }, "×"))),
      rest.length ? h("tr", {}, h("td", { colspan: 8, class: "field-error", testid: `preload-error-${k}` }, rest.map((e) => e.message).join("; "))) : null,
    ];
  });
  const listErrs = f.errors.filter((e) => e.sub === "dynamics.preload");
  claim(listErrs);
  const free = spec.joints.filter((j) => !j.ground);
  const add = h("button", {
    class: "small", testid: "add-preload", disabled: spec.joints.length ? null : "",
    onclick: () => edit((p) => p.push({ joint: (free[free.length - 1] || spec.joints[spec.joints.length - 1]).id, Fy: -1 })),
  }, "+ preload");
  return h("div", { class: "sub", testid: "preload" },
    h("h4", {}, "Preload (released at t = 0)"),
    h("p", { class: "muted" }, list.length ? "The motion starts from the static equilibrium under these loads, at rest." : "None: the mechanism starts undeformed and at rest."),
    list.length ? h("div", { class: "table-scroll" }, h("table", { class: "data params preload-table" },
      h("thead", {}, h("tr", {}, h("th", {}, "joint"), LOAD_FIELDS.map((x) => h("th", { title: unit[x] }, x)), h("th", {}, ""))),
      h("tbody", {}, body.flat()))) : null,
    listErrs.map((e) => h("div", { class: "field-error" }, e.message)),
    add);
}

function idProblem(spec, id, current) {
  if (!ID_RE.test(id)) return "an id starts with a letter or _ and has at most 32 letters, digits, _ or -";
  if (id !== current && [...spec.joints, ...spec.links].some((x) => x.id === id)) return `${id} is already used`;
  return null;
}

/**
 * The property panel. `resultRows(kind, index)` gives extra result rows
 * (displacements, internal forces) for the selected item.
 */
export function renderProperties(container, store, errors, resultRows) {
  const u = unitsOf(store.spec);
  const sel = store.selection;
  const groups = groupErrors(errors);
  const key = sel ? `${sel.kind}-${sel.index}` : "spec";
  const f = new Form(store, groups.get(key) || []);
  let title, rows;
  if (!sel) {
    title = "Mechanism";
    rows = specForm(f, store, u);
  } else if (sel.kind === "joint") {
    title = `Joint ${store.spec.joints[sel.index].id}`;
    rows = jointForm(f, store, sel.index, u);
  } else if (sel.kind === "link") {
    title = `Link ${store.spec.links[sel.index].id}`;
    rows = linkForm(f, store, sel.index, u);
  } else {
    title = `Load ${sel.index + 1} at ${store.spec.loads[sel.index].joint}`;
    rows = loadForm(f, store, sel.index, u);
  }
  const del = sel ? h("button", { class: "small danger", testid: "delete", title: "Delete (Del)", onclick: () => deleteSelection(store) }, "Delete") : null;
  const restErrs = f.rest();
  const many = store.selectedItems().length;
  container.replaceChildren(...[
    h("div", { class: "panel-title" }, h("h3", { testid: "prop-title" }, title), del),
    many > 1 ? h("p", { class: "muted", testid: "multi-note" }, `${many} items selected: Delete removes them all, Ctrl+C copies them, dragging a selected joint moves every selected joint. The fields edit ${title}.`) : null,
    ...restErrs,
    ...rows,
    sel ? resultRows(sel.kind, sel.index) : null,
    jsonEditor(store, sel),
  ].filter(Boolean));
}

/** Raw JSON of the selected item (or the spec's other settings): every field, editable. */
function jsonEditor(store, sel) {
  const spec = store.spec;
  const OTHER = ["description", "analysis", "dynamics", "solver", "design", "checks", "reference"]; // (design: the Design tab's block)
  const value = sel
    ? { joint: spec.joints, link: spec.links, load: spec.loads }[sel.kind][sel.index]
    : Object.fromEntries(OTHER.filter((k) => spec[k] !== undefined).map((k) => [k, spec[k]]));
  const area = h("textarea", { rows: 8, spellcheck: "false", testid: "prop-json", "aria-label": sel ? `JSON of the selected ${sel.kind}` : "JSON of the other settings" }, JSON.stringify(value, null, 2));
  const msg = h("div", { class: "field-error" });
  area.addEventListener("change", () => {
    let data;
    try {
      data = JSON.parse(area.value);
    } catch (err) {
      area.classList.add("invalid");
      msg.textContent = `not valid JSON: ${err.message}`;
      return;
    }
    if (!data || typeof data !== "object" || Array.isArray(data)) {
      area.classList.add("invalid");
      msg.textContent = "give a JSON object";
      return;
    }
    store.edit(sel ? `edit ${sel.kind} JSON` : "edit settings JSON", (s) => {
      if (sel) {
        const list = { joint: s.joints, link: s.links, load: s.loads }[sel.kind];
        const old = list[sel.index];
        if (sel.kind !== "load" && data.id && data.id !== old.id) renameItem(s, sel.kind, sel.index, data.id);
        list[sel.index] = data;
      } else {
        for (const k of OTHER) delete s[k];
        for (const k of OTHER) if (data[k] !== undefined) s[k] = data[k];
      }
    });
  });
  return h("details", { class: "json-editor" }, h("summary", {}, "JSON (all fields)"), area, msg);
}

export function deleteSelection(store) {
  const items = store.selectedItems();
  if (!items.length) return false;
  const label = items.length > 1 ? `delete ${items.length} items` : `delete ${items[0].kind}`;
  return store.edit(label, (spec) => {
    deleteItems(spec, items);
    store.selection = null;
  });
}
