// The active tool and its options (the bar above the canvas): what a click adds.

import { h, parseNum, parseList, unitsOf } from "./util.js";

export const TOOLS = [
  { id: "select", label: "Select", key: "V", hint: "click to select (Shift adds), drag a box around items, drag a joint or a load arrow; pan: middle drag, Space+drag or two fingers" },
  { id: "joint", label: "Joint", key: "J", hint: "click on the grid to add a joint, or type its coordinates" },
  { id: "link", label: "Link", key: "L", hint: "click the source joint, then the sink joint (empty space adds a joint)" },
  { id: "ground", label: "Ground", key: "G", hint: "click a joint to apply the support chosen here" },
  { id: "load", label: "Load", key: "F", hint: "click a joint to add the load chosen here (any number per joint)" },
  { id: "measure", label: "Measure", key: "M", hint: "click two points (joints snap): distance and angle, undeformed and deformed" },
];

const LOAD_KINDS = {
  force: ["Fx", "Fy"],
  moment: ["M"],
  displacement: ["dx", "dy"],
  rotation: ["rotation"],
};

export class Tools {
  constructor(store, onChange) {
    this.store = store;
    this.onChange = onChange;
    this.tool = "select";
    this.snap = true;
    this.link = { EI: null, shape: "straight", sweep: 0.5, sine: [0.3], eta: "0.4*sin(2*pi*u)" };
    this.ground = { kind: "clamped", slider: [1, 0] };
    this.load = { kind: "force", Fx: 0, Fy: -1, M: 0.1, dx: 0, dy: 0.01, rotation: 0.1 };
    this.fields = []; // [{input, apply(text) -> ok}] of the options bar, read again at click time
  }

  /**
   * Take the values typed in the options bar even when they were not committed (no Enter, no
   * blur): a canvas click reads the fields as they stand. Invalid text keeps the last value.
   */
  syncFields() {
    for (const { input, apply } of this.fields) {
      if (!input.isConnected) continue;
      input.classList.toggle("invalid", !apply(input.value));
    }
  }

  setTool(tool) {
    this.tool = tool;
    this.onChange();
  }

  /** Fields of a new link: EI (default: the last link's), shape. */
  linkOptions() {
    this.syncFields();
    const links = this.store.spec.links;
    const last = links.length ? links[links.length - 1] : null;
    const EI = this.link.EI ?? last?.EI ?? 1;
    const out = { EI };
    if (this.link.EI == null && last && last.section && last.EI == null) {
      delete out.EI;
      out.section = JSON.parse(JSON.stringify(last.section));
    }
    const shapes = {
      straight: { type: "straight" },
      arc: { type: "arc", sweep: this.link.sweep },
      fourier: { type: "fourier", sine: [...this.link.sine] },
      expr: { type: "expr", eta: this.link.eta },
    };
    out.shape = shapes[this.link.shape] || shapes.straight;
    return out;
  }

  groundOptions() {
    this.syncFields();
    return { kind: this.ground.kind, slider: this.ground.slider };
  }

  /** Load components for the chosen kind; zero force components are left out. */
  loadOptions() {
    this.syncFields();
    const fields = LOAD_KINDS[this.load.kind];
    const out = {};
    for (const f of fields) if (this.load[f] !== 0 || fields.length === 1) out[f] = this.load[f];
    if (!Object.keys(out).length) out[fields[1] || fields[0]] = 0;
    return out;
  }

  /** The options bar for the active tool. */
  renderOptions(container) {
    const u = unitsOf(this.store.spec);
    this.fields = [];
    const field = (testid, value, size, apply, unit, title) => {
      const input = h("input", {
        type: "text", inputmode: size === 6 ? "decimal" : null, size, value: value ?? "", testid,
        "aria-label": title || testid.replace("opt-", ""),
        onchange: (e) => {
          const ok = apply(e.target.value);
          e.target.classList.toggle("invalid", !ok);
          if (ok) e.target.defaultValue = e.target.value; // committed
        },
      });
      this.fields.push({ input, apply });
      return h("label", { class: "opt", title }, h("span", {}, testid.replace("opt-", "")), input,
        unit ? h("span", { class: "unit" }, unit) : null);
    };
    const num = (testid, value, set, unit, title) => field(testid, value, 6, (t) => {
      const v = parseNum(t);
      if (Number.isNaN(v)) return false;
      set(v);
      return true;
    }, unit, title);
    const text = (testid, value, set, unit, title) => field(testid, value, 14, set, unit, title);
    const select = (testid, value, options, set, label) =>
      h("select", { testid, "aria-label": label, onchange: (e) => { set(e.target.value); this.onChange(); } },
        Object.entries(options).map(([v, label]) => h("option", { value: v, selected: v === value ? "" : null }, label)));
    const hint = TOOLS.find((t) => t.id === this.tool)?.hint ?? "";
    const items = [];
    if (this.tool === "link") {
      items.push(num("opt-EI", this.link.EI, (v) => (this.link.EI = v), u.EI, "EI of new links (empty: same as the last link)"));
      items.push(select("opt-shape", this.link.shape,
        { straight: "straight", arc: "arc (sweep)", fourier: "Fourier η", expr: "η(u) formula" }, (v) => (this.link.shape = v), "shape of new links"));
      if (this.link.shape === "arc") items.push(num("opt-sweep", this.link.sweep, (v) => (this.link.sweep = v ?? 0.5), "rad"));
      if (this.link.shape === "fourier") {
        items.push(text("opt-sine", this.link.sine.join(", "), (t) => {
          const v = parseList(t);
          if (v && v.length) this.link.sine = v;
          return Boolean(v && v.length);
        }, "rad", "sine coefficients c1, c2, ...: eta = sum c_i sin(2 i pi u)"));
      }
      if (this.link.shape === "expr") {
        items.push(text("opt-eta", this.link.eta, (t) => {
          this.link.eta = t.trim();
          return this.link.eta.length > 0;
        }, "", "eta(u), e.g. 0.4*sin(2*pi*u)"));
      }
    } else if (this.tool === "ground") {
      items.push(select("opt-ground", this.ground.kind,
        { clamped: "fixed, clamped", pinned: "fixed, pinned (revolute)", slider: "slider", none: "free (remove)" },
        (v) => (this.ground.kind = v), "support to apply"));
      if (this.ground.kind === "slider") {
        items.push(num("opt-slider-dx", this.ground.slider[0], (v) => (this.ground.slider[0] = v ?? 0), "", "slider direction x"));
        items.push(num("opt-slider-dy", this.ground.slider[1], (v) => (this.ground.slider[1] = v ?? 0), "", "slider direction y"));
      }
    } else if (this.tool === "load") {
      items.push(select("opt-load-kind", this.load.kind,
        { force: "force Fx, Fy", moment: "moment M", displacement: "prescribed dx, dy", rotation: "prescribed rotation" },
        (v) => (this.load.kind = v), "kind of load to add"));
      const unit = { Fx: u.force, Fy: u.force, M: u.moment, dx: u.length, dy: u.length, rotation: "rad" };
      for (const f of LOAD_KINDS[this.load.kind]) items.push(num(`opt-${f}`, this.load[f], (v) => (this.load[f] = v ?? 0), unit[f]));
    }
    if (this.tool === "measure") items.push(h("span", { class: "measure-readout", testid: "measure-readout", "aria-live": "polite" }, this.measureText || ""));
    items.push(h("label", { class: "opt snap" },
      h("input", { type: "checkbox", testid: "snap", "aria-label": "snap to the grid", checked: this.snap, onchange: (e) => { this.snap = e.target.checked; } }),
      "snap"));
    container.replaceChildren(...items, h("span", { class: "hint", testid: "tool-hint", title: hint }, hint));
  }
}
