// Pure helpers on the spec object (the JSON the solver reads): ids, new items,
// cascading deletes, renames, and mapping error field paths to items.

export const LOAD_FIELDS = ["Fx", "Fy", "M", "dx", "dy", "rotation"];
export const SHAPES = ["straight", "arc", "fourier", "poly", "expr", "points"];
export const SUPPORTS = {
  none: "free",
  clamped: "fixed (clamped)",
  pinned: "fixed (pinned)",
  slider: "slider",
};

export function emptySpec() {
  return { name: "untitled", units: { length: "m", force: "N" }, joints: [], links: [], loads: [], solver: {} };
}

/** Make sure the lists the editor appends to exist (nothing else is added). */
export function normalize(spec) {
  const s = { ...spec };
  s.joints = s.joints || [];
  s.links = s.links || [];
  s.loads = s.loads || [];
  return s;
}

/** The next free id "<prefix><n>" with n above every numeric suffix already used. */
export function nextId(spec, prefix) {
  const used = new Set([...spec.joints.map((j) => j.id), ...spec.links.map((l) => l.id)]);
  let n = 0;
  for (const id of used) {
    const m = id.match(new RegExp(`^${prefix}(\\d+)$`));
    if (m) n = Math.max(n, Number(m[1]));
  }
  let id = `${prefix}${n + 1}`;
  while (used.has(id)) id = `${prefix}${++n + 1}`;
  return id;
}

export const jointIndex = (spec, id) => spec.joints.findIndex((j) => j.id === id);
export const jointById = (spec, id) => spec.joints.find((j) => j.id === id);

/** Support kind of a joint: none | clamped | pinned | slider. */
export function supportOf(joint) {
  if (!joint.ground) return "none";
  if (joint.ground === "fixed") return joint.type === "revolute" ? "pinned" : "clamped";
  return "slider";
}

/** Set the support kind (pinned = revolute + fixed). */
export function setSupport(joint, kind, slider = [1, 0]) {
  if (kind === "none") delete joint.ground;
  else if (kind === "clamped") {
    joint.ground = "fixed";
    joint.type = "clamped";
  } else if (kind === "pinned") {
    joint.ground = "fixed";
    joint.type = "revolute";
  } else if (kind === "slider") {
    const dir = joint.ground && joint.ground.slider ? joint.ground.slider : slider;
    joint.ground = { slider: [...dir] };
  }
}

/** Delete a joint with the links and loads that reference it. */
export function deleteJoint(spec, index) {
  const id = spec.joints[index].id;
  spec.joints.splice(index, 1);
  spec.links = spec.links.filter((l) => l.start !== id && l.end !== id);
  spec.loads = spec.loads.filter((ld) => ld.joint !== id);
  removeChecksFor(spec, id);
}

export function deleteLink(spec, index) {
  removeChecksFor(spec, spec.links[index].id);
  spec.links.splice(index, 1);
}

export function deleteLoad(spec, index) {
  spec.loads.splice(index, 1);
}

function removeChecksFor(spec, id) {
  if (!spec.checks) return;
  for (const key of Object.keys(spec.checks)) if (key.split(".")[0] === id) delete spec.checks[key];
}

/** Rename a joint or link and every reference to it. */
export function renameItem(spec, kind, index, newId) {
  const list = kind === "joint" ? spec.joints : spec.links;
  const old = list[index].id;
  list[index].id = newId;
  if (kind === "joint") {
    for (const l of spec.links) {
      if (l.start === old) l.start = newId;
      if (l.end === old) l.end = newId;
    }
    for (const ld of spec.loads) if (ld.joint === old) ld.joint = newId;
  }
  if (spec.checks) {
    for (const key of Object.keys(spec.checks)) {
      const [ident, qty] = key.split(".");
      if (ident === old) {
        spec.checks[`${newId}.${qty}`] = spec.checks[key];
        delete spec.checks[key];
      }
    }
  }
}

/** Default parameters when switching a link's shape type. */
export function defaultShape(type, link, spec) {
  switch (type) {
    case "arc":
      return { type, sweep: 0.5 };
    case "fourier":
      return { type, sine: [0.3] };
    case "poly":
      return { type, coeffs: [0, 0.5] };
    case "expr":
      return { type, eta: "0.4*sin(2*pi*u)" };
    case "points": {
      const a = jointById(spec, link.start);
      const b = jointById(spec, link.end);
      if (!a || !b) return { type, xy: [[0, 0]] };
      const mx = (a.x + b.x) / 2, my = (a.y + b.y) / 2;
      const nx = -(b.y - a.y) * 0.15, ny = (b.x - a.x) * 0.15;
      return { type, xy: [[mx + nx, my + ny]] };
    }
    default:
      return { type: "straight" };
  }
}

/** The load fields given, e.g. ["Fy"] (a value that varies in time counts, wherever the spec keeps it). */
export function loadFields(load) {
  return LOAD_FIELDS.filter((f) => (load[f] !== undefined && load[f] !== null) || (load.functions && load.functions[f] != null));
}

// ---- load values of a dynamic analysis: a number, a formula in t (text) or a table {t: [...], value: [...]}

const isTable = (v) => Boolean(v) && typeof v === "object" && !Array.isArray(v);

/** What a load value is: "none" | "number" | "formula" | "table". */
export function valueKind(v) {
  if (v === undefined || v === null || v === "") return "none";
  if (typeof v === "number") return "number";
  if (typeof v === "string") return "formula";
  return isTable(v) ? "table" : "none";
}

/** A load field's value as given: the field itself, or (a spec written by the solver) its time function. */
export function loadValue(load, f) {
  const fn = load.functions && load.functions[f];
  return fn != null ? fn : load[f];
}

/** Set a load field to a number, a formula (text), a table or null (removed); any time function of it goes. */
export function setLoadValue(load, f, v) {
  if (load.functions && f in load.functions) {
    delete load.functions[f];
    if (!Object.keys(load.functions).length) delete load.functions;
  }
  if (v === null || v === undefined || v === "") delete load[f];
  else load[f] = v;
}

/** Whether a load field varies in time (a formula or a table). */
export const timeVarying = (load, f) => ["formula", "table"].includes(valueKind(loadValue(load, f)));

/**
 * The number a glyph is drawn with: a number itself, a table's largest value (by magnitude, so the arrow
 * points the way the load acts), 1 for a formula (its direction is the field's positive one); null if none.
 */
export function glyphValue(load, f) {
  const v = loadValue(load, f);
  switch (valueKind(v)) {
    case "number":
      return v;
    case "table": {
      const vals = (Array.isArray(v.value) ? v.value : []).filter(Number.isFinite);
      return vals.length ? vals.reduce((a, b) => (Math.abs(b) > Math.abs(a) ? b : a), 0) || 0 : 0;
    }
    case "formula":
      return 1;
    default:
      return null;
  }
}

/** A load value in words: "0.5", "f(t) = 0.5*sin(t)", "table of 4 points". */
export function describeValue(v, format) {
  switch (valueKind(v)) {
    case "number":
      return format(v);
    case "formula":
      return `${v} (t)`;
    case "table":
      return `table of ${Array.isArray(v.t) ? v.t.length : 0} points`;
    default:
      return "–";
  }
}

/** The default time block of a new dynamic analysis (s). */
export const DEFAULT_TIME = { end: 1, step: 0.005 };

/**
 * Map an error field path ("links[0].EI", "joints[2]", "loads[1].joint", "solver.tol")
 * to {kind, index, field}. kind is joint | link | load | spec.
 */
export function parseFieldPath(path) {
  const m = String(path || "").match(/^(joints|links|loads)\[(\d+)\](?:\.(.*))?$/);
  if (m) {
    const kind = { joints: "joint", links: "link", loads: "load" }[m[1]];
    return { kind, index: Number(m[2]), field: m[3] || "" };
  }
  return { kind: "spec", index: -1, field: String(path || "") };
}

/** Normalise a server error detail list (ours or FastAPI's own) to [{field, message}]. */
export function normalizeErrors(detail) {
  if (!Array.isArray(detail)) return [{ field: "", message: String(detail ?? "unknown error") }];
  return detail.map((d) => {
    if (d && typeof d === "object" && "message" in d) return { field: d.field || "", message: d.message };
    if (d && typeof d === "object" && "msg" in d) {
      const loc = (d.loc || []).filter((p) => p !== "body");
      const field = loc.map((p, i) => (typeof p === "number" ? `[${p}]` : i ? `.${p}` : p)).join("");
      return { field, message: d.msg };
    }
    return { field: "", message: String(d) };
  });
}

/** Bounding box {xmin, xmax, ymin, ymax} of the joints and shape points; null when empty. */
export function bounds(spec, extraPoints = []) {
  const xs = [], ys = [];
  for (const j of spec.joints) {
    xs.push(j.x);
    ys.push(j.y);
  }
  for (const [x, y] of extraPoints) {
    xs.push(x);
    ys.push(y);
  }
  if (!xs.length) return null;
  return { xmin: Math.min(...xs), xmax: Math.max(...xs), ymin: Math.min(...ys), ymax: Math.max(...ys) };
}

/**
 * Delete several items at once ([{kind, index}] of the current spec): loads, links, then joints
 * (with the links and loads on them). Indices are resolved before anything is removed.
 */
export function deleteItems(spec, items) {
  const loads = new Set(items.filter((s) => s.kind === "load").map((s) => s.index));
  const links = new Set(items.filter((s) => s.kind === "link").map((s) => spec.links[s.index]?.id));
  const joints = new Set(items.filter((s) => s.kind === "joint").map((s) => spec.joints[s.index]?.id));
  spec.loads = spec.loads.filter((_, i) => !loads.has(i));
  for (const id of links) {
    const i = spec.links.findIndex((l) => l.id === id);
    if (i >= 0) deleteLink(spec, i);
  }
  for (const id of joints) {
    const i = jointIndex(spec, id);
    if (i >= 0) deleteJoint(spec, i);
  }
}

/**
 * The selected items as a fragment to paste: the joints, the links (with their end joints) and the
 * loads (with the joint they act on when that joint is copied too) as deep copies.
 */
export function copyItems(spec, items) {
  const jointIds = new Set(items.filter((s) => s.kind === "joint").map((s) => spec.joints[s.index]?.id).filter(Boolean));
  const links = items.filter((s) => s.kind === "link").map((s) => spec.links[s.index]).filter(Boolean);
  for (const l of links) {
    jointIds.add(l.start);
    jointIds.add(l.end);
  }
  const loads = items.filter((s) => s.kind === "load").map((s) => spec.loads[s.index]).filter(Boolean);
  const copy = (v) => JSON.parse(JSON.stringify(v));
  return {
    joints: spec.joints.filter((j) => jointIds.has(j.id)).map(copy),
    links: links.map(copy),
    loads: loads.map(copy),
  };
}

/**
 * Paste a fragment into the spec, moved by [dx, dy]: joints and links get fresh ids (links and
 * loads follow their joints' new ids; a load whose joint was not copied stays on that joint).
 * Returns the pasted items [{kind, index}].
 */
export function pasteItems(spec, fragment, [dx, dy]) {
  const ids = new Map();
  const tidy = (v) => Number(v.toPrecision(12));
  const items = [];
  for (const j of fragment.joints) {
    const id = nextId(spec, "J");
    ids.set(j.id, id);
    spec.joints.push({ ...JSON.parse(JSON.stringify(j)), id, x: tidy(j.x + dx), y: tidy(j.y + dy) });
    items.push({ kind: "joint", index: spec.joints.length - 1 });
  }
  for (const l of fragment.links) {
    const copy = JSON.parse(JSON.stringify(l));
    copy.id = nextId(spec, "L");
    copy.start = ids.get(l.start) ?? l.start;
    copy.end = ids.get(l.end) ?? l.end;
    if (copy.shape && copy.shape.type === "points" && Array.isArray(copy.shape.xy)) {
      copy.shape.xy = copy.shape.xy.map(([x, y]) => [tidy(x + dx), tidy(y + dy)]);
    }
    spec.links.push(copy);
    items.push({ kind: "link", index: spec.links.length - 1 });
  }
  for (const ld of fragment.loads) {
    const joint = ids.get(ld.joint) ?? ld.joint;
    if (!jointById(spec, joint)) continue;
    spec.loads.push({ ...JSON.parse(JSON.stringify(ld)), joint });
    items.push({ kind: "load", index: spec.loads.length - 1 });
  }
  return items;
}
