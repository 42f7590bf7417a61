// Small DOM and formatting helpers shared by the editor modules.

/** Create an element: h("td", {class: "num", dataset: {testid: "x"}}, "text", child, ...). */
export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs || {})) {
    if (value === undefined || value === null || value === false) continue;
    if (key === "class") el.className = value;
    else if (key === "dataset") Object.assign(el.dataset, value);
    else if (key === "testid") el.dataset.testid = value;
    else if (key.startsWith("on") && typeof value === "function") el.addEventListener(key.slice(2), value);
    else if (key === "value") {
      // the rendered value is also the default value: a field whose text differs from it has uncommitted typing
      if ("defaultValue" in el) el.defaultValue = value;
      el.value = value;
    }
    else if (key === "checked") el.checked = Boolean(value);
    else el.setAttribute(key, value === true ? "" : value);
  }
  for (const child of children.flat()) {
    if (child === undefined || child === null || child === false) continue;
    el.append(child instanceof Node ? child : String(child));
  }
  return el;
}

export const $ = (sel, root = document) => root.querySelector(sel);
export const $$ = (sel, root = document) => [...root.querySelectorAll(sel)];

/** Escape text for SVG/HTML markup built as strings. */
export function esc(text) {
  return String(text).replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" })[c]);
}

/** A number for display: 5 significant digits, exponent for very small/large values. */
export function fmt(value, digits = 5) {
  if (value === null || value === undefined || Number.isNaN(value)) return "–";
  if (value === 0) return "0";
  const a = Math.abs(value);
  if (a < 1e-4 || a >= 1e6) return value.toExponential(digits - 1).replace("e+", "e");
  return Number(value.toPrecision(digits)).toString();
}

/** Unit labels derived from spec.units. */
export function unitsOf(spec) {
  const length = spec?.units?.length ?? "m";
  const force = spec?.units?.force ?? "N";
  return {
    length,
    force,
    moment: `${force}·${length}`,
    EI: `${force}·${length}²`,
    modulus: `${force}/${length}²`,
    area: `${length}²`,
    inertia: `${length}⁴`,
    angle: "rad",
    stiffness: `${force}/${length}`,
  };
}

/** Parse a user-typed number; "" -> null, garbage -> NaN. */
export function parseNum(text) {
  const t = String(text).trim();
  if (t === "") return null;
  const v = Number(t);
  return Number.isFinite(v) ? v : NaN;
}

/** Parse a comma/space separated list of numbers; returns null when a token is not a number. */
export function parseList(text) {
  const parts = String(text).split(/[\s,;]+/).filter(Boolean);
  const out = parts.map(Number);
  return out.every(Number.isFinite) ? out : null;
}

export function download(filename, content, type) {
  const blob = content instanceof Blob ? content : new Blob([content], { type });
  const url = URL.createObjectURL(blob);
  const a = h("a", { href: url, download: filename });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}

/**
 * Re-render a container without disturbing the user: the focused field (found again by
 * its data-testid) keeps its typed text, caret and focus; open <details> stay open.
 */
export function rerender(container, render) {
  const active = document.activeElement;
  let keep = null;
  if (active && container.contains(active) && active.dataset.testid) {
    // the focused field keeps its text only while it has uncommitted typing; otherwise it shows the new value
    const typing = isDirty(active);
    keep = { id: active.dataset.testid, value: typing ? active.value : undefined, type: active.type };
    if (typeof active.selectionStart === "number") [keep.start, keep.end] = [active.selectionStart, active.selectionEnd];
  }
  const open = new Set([...container.querySelectorAll("details[open] > summary")].map((el) => el.textContent));
  render();
  for (const el of container.querySelectorAll("details > summary")) if (open.has(el.textContent)) el.parentElement.open = true;
  if (!keep) return;
  const el = container.querySelector(`[data-testid="${CSS.escape(keep.id)}"]`);
  if (!el) return;
  if (keep.type !== "checkbox" && keep.type !== "radio" && keep.value !== undefined && el.value !== keep.value) {
    el.value = keep.value;
  }
  el.focus();
  if (keep.start !== undefined && typeof el.setSelectionRange === "function") {
    try {
      el.setSelectionRange(keep.start, keep.end);
    } catch {
      /* not a text field */
    }
  }
}

export const clone = (value) => (value === undefined ? undefined : JSON.parse(JSON.stringify(value)));

/** A text field whose text differs from the value it was rendered with (typing not yet committed). */
export function isDirty(el) {
  if (!el || !(el.tagName === "INPUT" || el.tagName === "TEXTAREA")) return false;
  if (el.type === "checkbox" || el.type === "radio" || el.type === "file" || el.type === "range") return false;
  return el.value !== el.defaultValue;
}

/** Round axis ticks between lo and hi: about n steps of 1, 2 or 5 times a power of ten. */
export function ticks(lo, hi, n = 5) {
  if (!(hi > lo)) return [lo];
  const raw = (hi - lo) / n, p = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 5, 10].map((m) => m * p).find((s) => s >= raw);
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(Number(v.toPrecision(12)));
  return out;
}
