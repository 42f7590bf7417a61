// Unit bookkeeping: the exact factors of the spec's unit systems to SI (the same table as
// solver/_units.py) and the conversion of every dimensional number of a spec when its units change.
// No mechanics here: each value is multiplied by the factor of its own dimension.

export const LENGTH_UNITS = { m: 1.0, cm: 1e-2, mm: 1e-3, um: 1e-6, in: 0.0254 };
export const FORCE_UNITS = { N: 1.0, kN: 1e3, mN: 1e-3, uN: 1e-6, lbf: 4.4482216152605 };

/** Dimensions as exponents of [length, force]. */
const DIM = {
  length: [1, 0], force: [0, 1], moment: [1, 1], rigidity: [2, 1], stress: [-2, 1],
  area: [2, 0], inertia: [4, 0], perLength: [-1, 1], none: [0, 0],
};

// fields of a section: their dimension (rho, nu, kappa and the material's name are left as they are)
const SECTION = { E: "stress", G: "stress", I: "inertia", b: "length", h: "length", A: "area", c: "length",
  yield_strength: "stress", fatigue_strength: "stress" };
const LOAD = { Fx: "force", Fy: "force", M: "moment", dx: "length", dy: "length" };
// check quantities (solver/_spec.py JOINT_CHECKS, LINK_CHECKS)
const CHECK = { x: "length", y: "length", dx: "length", dy: "length", Rx: "force", Ry: "force", h: "force", v: "force",
  max_M: "moment", max_stress: "stress" };
const JOINT_CHECK_M = "moment";

/** Round away the last bits of a product (0.0889 * 1000 -> 88.9, not 88.89999999999999). */
const tidy = (v) => Number(v.toPrecision(15));

/**
 * A function (dimension) -> factor that converts numbers from units `from` to units `to`
 * ({length, force} names); null when a name is unknown.
 */
export function unitFactors(from, to) {
  const lf = LENGTH_UNITS[from.length ?? "m"], ff = FORCE_UNITS[from.force ?? "N"];
  const lt = LENGTH_UNITS[to.length ?? "m"], ft = FORCE_UNITS[to.force ?? "N"];
  if (!lf || !ff || !lt || !ft) return null;
  const l = lf / lt, f = ff / ft;
  return (dim) => {
    const [a, b] = DIM[dim];
    return l ** a * f ** b;
  };
}

/**
 * Scale a value: numbers by the factor, formula strings (in u, or in t) wrapped as "k*(formula)", the values
 * of a table over time {t, value} (its times, in s, stay).
 */
function scaleValue(v, k) {
  if (k === 1 || v === null || v === undefined) return v;
  if (typeof v === "number") return tidy(v * k);
  if (typeof v === "string" && v.trim() !== "") return `${tidy(k)}*(${v})`;
  if (typeof v === "object" && !Array.isArray(v) && Array.isArray(v.value)) {
    return { ...v, value: v.value.map((x) => (typeof x === "number" ? tidy(x * k) : x)) };
  }
  return v;
}

function scaleFields(obj, table, factor) {
  if (!obj || typeof obj !== "object") return;
  for (const [key, dim] of Object.entries(table)) if (key in obj) obj[key] = scaleValue(obj[key], factor(dim));
}

/**
 * Convert every length, force, moment, rigidity, stress, area, inertia and force-per-length value of
 * `spec` (in place) from its units to `to` ({length, force}), and set spec.units. Angles, ratios,
 * slider directions, densities (kg/m³), gravity (m/s²), point masses (kg) and times (s), which are SI or
 * dimensionless, stay.
 * Returns false (and changes nothing) when a unit name is unknown.
 */
export function convertSpecUnits(spec, to) {
  const from = { length: spec.units?.length ?? "m", force: spec.units?.force ?? "N" };
  const target = { length: to.length ?? from.length, force: to.force ?? from.force };
  const factor = unitFactors(from, target);
  if (!factor) return false;
  const L = factor("length");
  for (const j of spec.joints || []) {
    j.x = scaleValue(j.x, L);
    j.y = scaleValue(j.y, L);
  }
  for (const l of spec.links || []) {
    if (l.EI != null) l.EI = scaleValue(l.EI, factor("rigidity"));
    if (l.EA != null) l.EA = scaleValue(l.EA, factor("force"));
    if (l.GA != null) l.GA = scaleValue(l.GA, factor("force"));
    if (l.length != null) l.length = scaleValue(l.length, L);
    scaleFields(l.section, SECTION, factor);
    if (l.line_load) scaleFields(l.line_load, { qx: "perLength", qy: "perLength", normal: "perLength" }, factor);
    if (l.shape && l.shape.type === "points" && Array.isArray(l.shape.xy)) {
      l.shape.xy = l.shape.xy.map((p) => (Array.isArray(p) ? p.map((v) => scaleValue(v, L)) : p));
    }
    if (l.forces) scaleFields(l.forces, { h: "force", v: "force" }, factor);
  }
  // loads, their values over time (a dynamic analysis), and the preload the motion starts from
  for (const ld of [...(spec.loads || []), ...(spec.dynamics?.preload || [])]) {
    scaleFields(ld, LOAD, factor);
    scaleFields(ld.functions, LOAD, factor);
  }
  if (spec.checks) {
    for (const [key, bound] of Object.entries(spec.checks)) {
      const [ident, qty] = key.split(".");
      const isJoint = (spec.joints || []).some((j) => j.id === ident);
      const dim = qty === "M" && isJoint ? JOINT_CHECK_M : CHECK[qty];
      if (dim && bound) scaleFields(bound, { min: dim, max: dim }, factor);
    }
  }
  spec.units = { ...(spec.units || {}), ...target };
  return true;
}
