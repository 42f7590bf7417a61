// The parameter table: every joint (x, y, support, type), link (ends, EI or section, shape) and load
// (its fields) as editable cells. Each committed cell is one undoable edit through the store, as in
// the property panel; the server's errors mark the cells they name.

import { h, unitsOf, parseNum } from "./util.js";
import { LOAD_FIELDS, SHAPES, SUPPORTS, supportOf, setSupport, renameItem, defaultShape, loadValue, setLoadValue, valueKind } from "./spec.js";
import { groupErrors } from "./panels.js";

const ID_RE = /^[A-Za-z_][A-Za-z0-9_-]{0,31}$/;

const setOpt = (obj, key, v) => {
  if (v === null || v === undefined || v === "") delete obj[key];
  else obj[key] = v;
};

export function renderParams(container, store, errors) {
  const spec = store.spec;
  const u = unitsOf(spec);
  const groups = groupErrors(errors);
  const errOf = (kind, index, field) => (groups.get(`${kind}-${index}`) || []).filter((e) => e.sub === field || e.sub.startsWith(`${field}.`) || (e.sub && field.startsWith(`${e.sub}.`)));

  /** A text cell; parse(text) -> value or NaN (refused); set(spec, value). */
  const cell = (kind, index, field, value, parse, set, { label, disabled = false, size = 7 } = {}) => {
    const errs = errOf(kind, index, field);
    const input = h("input", {
      type: "text", size, value: value ?? "", testid: `param-${kind}-${index}-${field}`,
      "aria-label": label, disabled: disabled ? "" : null, placeholder: disabled ? "" : "—",
      class: errs.length ? "invalid" : null, title: errs.map((e) => e.message).join("\n") || null,
    });
    input.addEventListener("change", () => {
      const v = parse(input.value);
      if (Number.isNaN(v)) {
        input.classList.add("invalid");
        input.title = "not a valid value";
        return;
      }
      store.edit(`set ${kind} ${field}`, (s) => set(s, v));
    });
    return h("td", {}, input);
  };
  const num = (required) => (t) => {
    const v = parseNum(t);
    return required && v === null ? NaN : v;
  };
  const choice = (kind, index, field, value, options, set, label) => {
    const sel = h("select", { testid: `param-${kind}-${index}-${field}`, "aria-label": label },
      Object.entries(options).map(([v, l]) => h("option", { value: v, selected: v === value ? "" : null }, l)));
    sel.addEventListener("change", () => store.edit(`set ${kind} ${field}`, (s) => set(s, sel.value)));
    return h("td", {}, sel);
  };
  const idCell = (kind, index, id) => h("td", {
    class: "id", title: "select", onclick: () => store.select({ kind, index }),
  }, id);
  const row = (kind, index, cells) => h("tr", { class: store.isSelected(kind, index) ? "active" : null, testid: `param-row-${kind}-${index}` }, cells);
  const head = (cols) => h("thead", {}, h("tr", {}, cols.map((c) => h("th", {}, c))));
  const joints = Object.fromEntries(spec.joints.map((j) => [j.id, j.id]));

  const dynamic = spec.analysis === "dynamic";
  const masses = dynamic || spec.joints.some((j) => j.mass != null);
  const jointRows = spec.joints.map((j, i) => row("joint", i, [
    cell("joint", i, "id", j.id, (t) => (ID_RE.test(t.trim()) && !spec.joints.some((o, k) => k !== i && o.id === t.trim())
      && !spec.links.some((l) => l.id === t.trim()) ? t.trim() : NaN), (s, v) => renameItem(s, "joint", i, v), { label: `joint ${j.id} id`, size: 5 }),
    cell("joint", i, "x", j.x, num(true), (s, v) => (s.joints[i].x = v), { label: `${j.id} x` }),
    cell("joint", i, "y", j.y, num(true), (s, v) => (s.joints[i].y = v), { label: `${j.id} y` }),
    choice("joint", i, "ground", supportOf(j), SUPPORTS, (s, v) => setSupport(s.joints[i], v), `${j.id} support`),
    choice("joint", i, "type", j.type || "clamped", { clamped: "clamped", revolute: "pin" }, (s, v) => (s.joints[i].type = v), `${j.id} joint type`),
    masses ? cell("joint", i, "mass", j.mass ?? "", num(false), (s, v) => setOpt(s.joints[i], "mass", v), { label: `${j.id} point mass [kg]`, size: 5 }) : null,
  ]));

  const linkRows = spec.links.map((l, i) => {
    const sec = l.section;
    const secCell = (key, unit) => cell("link", i, `section.${key}`, sec ? sec[key] : "", num(false), (s, v) => {
      const ln = s.links[i];
      if (!ln.section) { // typing a section value turns an EI link into a section link
        ln.section = {};
        delete ln.EI;
      }
      setOpt(ln.section, key, v);
    }, { label: `${l.id} section ${key} [${unit}]`, disabled: Boolean(l.rigid), size: 6 });
    return row("link", i, [
      idCell("link", i, l.id),
      choice("link", i, "start", l.start, joints, (s, v) => (s.links[i].start = v), `${l.id} start joint`),
      choice("link", i, "end", l.end, joints, (s, v) => (s.links[i].end = v), `${l.id} end joint`),
      cell("link", i, "EI", l.EI ?? "", num(false), (s, v) => {
        const ln = s.links[i];
        setOpt(ln, "EI", v);
        if (v !== null) delete ln.section; // EI or a section, not both
      }, { label: `${l.id} EI [${u.EI}]`, size: 6 }),
      secCell("E", u.modulus), secCell("b", u.length), secCell("h", u.length), secCell("I", u.inertia),
      choice("link", i, "shape", l.shape?.type || "straight", Object.fromEntries(SHAPES.map((t) => [t, t])),
        (s, v) => { s.links[i].shape = defaultShape(v, s.links[i], s); }, `${l.id} shape`),
    ]);
  });

  const unit = { Fx: u.force, Fy: u.force, M: u.moment, dx: u.length, dy: u.length, rotation: "rad" };
  // a dynamic analysis: a load value may be a formula in t (typed here) or a table (edited in the load's panel)
  const valueOrFormula = (t) => {
    const v = parseNum(t);
    return Number.isNaN(v) ? (dynamic ? t.trim() : NaN) : v;
  };
  const loadCell = (ld, i, f) => {
    const v = loadValue(ld, f);
    const kind = valueKind(v);
    const shown = kind === "table" ? `table (${Array.isArray(v.t) ? v.t.length : 0} points)` : v ?? "";
    return cell("load", i, f, shown, valueOrFormula, (s, val) => setLoadValue(s.loads[i], f, val),
      { label: `load ${i + 1} ${f} [${unit[f]}]`, size: 6, disabled: kind === "table" });
  };
  const loadRows = spec.loads.map((ld, i) => row("load", i, [
    idCell("load", i, `${i + 1}`),
    choice("load", i, "joint", ld.joint, joints, (s, v) => (s.loads[i].joint = v), `load ${i + 1} joint`),
    ...LOAD_FIELDS.map((f) => loadCell(ld, i, f)),
  ]));

  const empty = (n, text) => (n ? null : h("tr", {}, h("td", { colspan: 12, class: "muted" }, text)));
  container.replaceChildren(
    h("p", { class: "muted" }, "Every value of the mechanism; a committed cell (Enter, Tab) is one undoable edit. A value typed in E, b, h or I gives a link a section, one typed in EI removes it."),
    h("h4", {}, `Joints (${spec.joints.length})`),
    h("div", { class: "table-scroll" }, h("table", { class: "data params", testid: "params-joints" },
      head(["id", `x [${u.length}]`, `y [${u.length}]`, "support", "type", masses ? "mass [kg]" : null].filter(Boolean)), h("tbody", {}, jointRows, empty(spec.joints.length, "no joints")))),
    h("h4", {}, `Links (${spec.links.length})`),
    h("div", { class: "table-scroll" }, h("table", { class: "data params", testid: "params-links" },
      head(["id", "start", "end", `EI [${u.EI}]`, `E [${u.modulus}]`, `b [${u.length}]`, `h [${u.length}]`, `I [${u.inertia}]`, "shape"]),
      h("tbody", {}, linkRows, empty(spec.links.length, "no links")))),
    h("h4", {}, `Loads (${spec.loads.length})`),
    h("div", { class: "table-scroll" }, h("table", { class: "data params", testid: "params-loads" },
      head(["#", "joint", ...LOAD_FIELDS.map((f) => `${f} [${unit[f]}]`)]), h("tbody", {}, loadRows, empty(spec.loads.length, "no loads")))),
  );
}
