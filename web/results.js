// The solver's answer as text: status line, internal forces per link,
// joint displacements, reactions and checks; result rows of the selected item.

import { h, fmt, unitsOf } from "./util.js";

/** A table; a head cell is "text" or [text, tooltip]. */
function table(testid, head, rows) {
  return h("div", { class: "table-scroll" }, h("table", { class: "data", testid },
    h("thead", {}, h("tr", {}, head.map((c) => (Array.isArray(c) ? h("th", { title: c[1] ?? null }, c[0]) : h("th", {}, c))))),
    h("tbody", {}, rows)));
}

// What the result's h, v are, in words (the thesis' names in the tooltip)
export const FORCE_TITLE = {
  Fx: "internal force of the link, x component (global), at its start (u = 0); constant along the link unless it carries a line load. Thesis notation: h",
  Fy: "internal force of the link, y component (global), at its start (u = 0); constant along the link unless it carries a line load. Thesis notation: v",
};

function safetyCell(l) {
  const sf = l.safety_factor;
  const low = sf != null && sf < 1;
  return h("td", { class: `num${low ? " unsafe" : ""}`, testid: `link-${l.id}-safety`,
    title: sf == null ? "no yield strength (give the section a material or yield_strength)" : low ? "below 1: the link yields" : null },
  sf == null ? "–" : fmt(sf, 3));
}

const cell = (value, testid, cls = "num") => h("td", { class: cls, testid }, typeof value === "number" ? fmt(value) : value ?? "–");

/** Whether a result is a converged but unstable (or critical) equilibrium. */
export const isUnstable = (r) => r && r.status === "converged" && r.stability != null && !r.stability.stable;

function stabilityText(r) {
  const st = r.stability;
  if (st == null) return r.status === "converged" ? "not assessed (off, inverse, or follower loads: see the message)" : "–";
  const low = st.lowest_eigenvalue == null ? "" : ` · lowest eigenvalue ${fmt(st.lowest_eigenvalue, 4)} ${unitsOf(r).force}`;
  return `${st.stable ? "stable" : st.critical ? "critical" : `UNSTABLE, ${st.negative_modes} negative mode(s)`}${low}`;
}

/**
 * Status block: state, message, residual, iterations, time, error estimate, stability.
 * While a sweep frame is drawn (`frame`: {index, total, field, value, joint, result}) the block
 * describes that frame (its own status and load value), not the solve of the spec.
 */
export function renderStatus(container, store, { busy, liveState, frame, trace, dynamic }) {
  const errors = store.answer.kind === "errors" && !frame ? store.answer.errors : [];
  // (a dynamic spec is simulated in the Animation tab: a static answer of before does not describe it)
  const shown = frame ? { result: frame.result, current: true, failed: frame.result.status !== "converged" } : dynamic ? null : store.shownResult();
  let state, text;
  const idle = !shown && (store.answer.kind === "none" || (dynamic && !errors.length));
  if (busy && !frame) [state, text] = ["solving", "solving…"];
  else if (idle) [state, text] = ["idle", dynamic ? "dynamic analysis — Simulate (S) runs it in the Animation tab" : "not solved yet — press Solve (S)"];
  else if (errors.length) [state, text] = ["error", `spec has ${errors.length} error${errors.length > 1 ? "s" : ""}`];
  else if (shown.failed) [state, text] = ["failed", "FAILED"];
  else if (isUnstable(shown.result)) {
    const st = shown.result.stability;
    [state, text] = ["unstable", st.critical ? "converged · CRITICAL (neutral) equilibrium"
      : `converged · UNSTABLE equilibrium (${st.negative_modes} negative mode${st.negative_modes === 1 ? "" : "s"})`];
  } else [state, text] = ["converged", "converged"];
  if (frame) text += ` · sweep frame ${frame.index + 1}/${frame.total}`;
  else if (!busy && !idle && store.answer.kind !== "none" && !store.answerIsCurrent()) {
    text += " · outdated (edited since; solve again)";
    state += " outdated";
  }
  const rows = [h("div", { class: `status-line ${state}` }, h("span", { class: "dot" }), h("span", { testid: "status" }, text))];
  if (frame) {
    const u = unitsOf(store.spec);
    const unit = { Fx: u.force, Fy: u.force, M: u.moment, dx: u.length, dy: u.length, rotation: "rad" }[frame.field] ?? "";
    rows.push(h("div", { class: "muted", testid: "sweep-showing" },
      `showing sweep frame ${frame.index + 1} of ${frame.total}: ${frame.joint}.${frame.field} = ${fmt(frame.value, 5)} ${unit}`
      + " (the spec's own value is not what is drawn)"));
  }
  if (shown) {
    const r = shown.result;
    rows.push(h("dl", { class: "stats" },
      h("dt", {}, "message"), h("dd", { testid: "status-message" }, r.message),
      h("dt", {}, "residual"), h("dd", { testid: "status-residual" }, fmt(r.residual, 3)),
      h("dt", {}, "iterations"), h("dd", { testid: "status-iterations" }, String(r.iterations)),
      h("dt", {}, "load steps"), h("dd", {}, String(r.load_steps)),
      h("dt", {}, "time"), h("dd", { testid: "status-time" }, `${fmt(r.time * 1e3, 3)} ms`),
      h("dt", {}, "error est."), h("dd", { testid: "status-error" }, r.error_estimate == null ? "–" : `${fmt(r.error_estimate, 2)} (tol ${fmt(r.tol, 2)})`),
      h("dt", {}, "method"), h("dd", {}, `${r.method}, ${r.analysis}`),
      h("dt", {}, "stability"), h("dd", { testid: "status-stability" }, stabilityText(r))));
    for (const w of r.warnings || []) rows.push(h("div", { class: "warning" }, `⚠ ${w}`));
    // a force solve that fails may have passed a limit load (snap-through): offer the arc-length trace
    if (shown.failed && !frame && trace) {
      rows.push(h("div", { class: "offer", testid: "trace-offer" },
        `Past a limit load? Force control cannot follow a snap-through; the arc-length trace can (${trace.label}). `,
        h("button", { class: "small primary", testid: "trace-arclength", onclick: trace.run }, "Trace it with arc-length")));
    }
  }
  for (const e of errors) rows.push(h("div", { class: "field-error", testid: "status-error-item" }, `${e.field || "spec"}: ${e.message}`));
  if (liveState) rows.push(h("div", { class: "muted", testid: "live-state" }, `live: ${liveState}`));
  container.replaceChildren(...rows);
}

/** Result tables: links (internal forces), joints, reactions, checks. */
export function renderResultTables(container, store) {
  const shown = store.shownResult();
  if (!shown) {
    container.replaceChildren(h("p", { class: "muted" }, "No result."));
    return;
  }
  const r = shown.result;
  const u = unitsOf({ units: r.units });
  const cls = shown.failed ? "results failed" : shown.current ? "results" : "results stale";
  const stress = r.links.some((l) => l.max_stress != null); // a column only when a section gives it
  const safety = r.links.some((l) => l.safety_factor != null); // ... and one when a yield strength is known
  const links = table("links-table",
    [["link"], [`Fx [${u.force}]`, FORCE_TITLE.Fx], [`Fy [${u.force}]`, FORCE_TITLE.Fy], [`max|M| [${u.moment}]`, "largest bending moment along the link"],
      stress ? [`max σ [${u.modulus}]`, "largest fibre stress: |M| c / I + |N| / A"] : null,
      safety ? ["safety", "safety factor: yield strength / max σ (below 1: the link yields)"] : null, ["model"]].filter(Boolean),
    r.links.map((l) => h("tr", { testid: `link-row-${l.id}`, class: l.safety_factor != null && l.safety_factor < 1 ? "unsafe" : null },
      cell(l.id, null, "id"), cell(l.h, `link-${l.id}-h`), cell(l.v, `link-${l.id}-v`), cell(l.max_abs_M, `link-${l.id}-M`),
      stress ? cell(l.max_stress ?? "–", `link-${l.id}-stress`) : null,
      safety ? safetyCell(l) : null,
      h("td", { class: "model", title: l.reason, testid: `link-${l.id}-model` }, l.model))));
  const reasons = new Map();
  for (const l of r.links) {
    const key = `${l.model}: ${l.reason}`;
    reasons.set(key, [...(reasons.get(key) || []), l.id]);
  }
  const reasonList = h("ul", { class: "reasons", testid: "link-reasons" },
    [...reasons].map(([why, ids]) => h("li", {}, h("strong", {}, ids.join(", ")), ` — ${why}`)));
  const joints = table("joints-table",
    ["joint", `dx [${u.length}]`, `dy [${u.length}]`, "rot [rad]"],
    r.joints.map((j) => h("tr", {},
      cell(j.id, null, "id"), cell(j.dx, `joint-${j.id}-dx`), cell(j.dy, `joint-${j.id}-dy`), cell(j.rotation, `joint-${j.id}-rotation`))));
  const reactions = table("reactions-table",
    ["support", `Fx [${u.force}]`, `Fy [${u.force}]`, `M [${u.moment}]`],
    r.reactions.map((x) => h("tr", {},
      cell(x.joint, null, "id"), cell(x.Fx, `reaction-${x.joint}-Fx`), cell(x.Fy, `reaction-${x.joint}-Fy`), cell(x.M, `reaction-${x.joint}-M`))));
  const parts = [h("h4", {}, "Internal forces per link"), links, reasonList, h("h4", {}, "Joint displacements"), joints, h("h4", {}, "Reactions"), reactions];
  if (r.unknown_loads && Object.keys(r.unknown_loads).length) {
    parts.push(h("h4", {}, "Loads found (inverse)"),
      table("unknowns-table", ["load", "value"], Object.entries(r.unknown_loads).map(([k, v]) => h("tr", {}, cell(k, null, "id"), cell(v)))));
  }
  if (r.checks && r.checks.length) {
    parts.push(h("h4", {}, "Checks"), table("checks-table", ["check", "value", "range", ""],
      r.checks.map((c) => h("tr", { class: c.ok ? "ok" : "violated" }, cell(c.key, null, "id"), cell(c.value),
        cell(`[${c.min ?? "−∞"}, ${c.max ?? "∞"}]`, null, "range"), cell(c.ok ? "ok" : "VIOLATED", null, "flag")))));
  }
  container.className = cls;
  container.replaceChildren(...parts);
}

const withTitle = (el, title) => {
  el.title = title;
  return el;
};

/** Result rows shown under the property form of the selected joint/link/load. */
export function selectionResultRows(store, kind, index) {
  const shown = store.shownResult();
  const spec = store.spec;
  if (!shown) return null;
  const r = shown.result;
  const u = unitsOf({ units: r.units });
  const note = shown.failed ? " (failed solve)" : shown.current ? "" : " (outdated)";
  const line = (label, value, unit, testid) => h("div", { class: "row result" }, h("label", {}, label),
    h("div", { class: "ctl" }, h("span", { class: "value", testid }, fmt(value)), unit ? h("span", { class: "unit" }, unit) : null));
  const out = [];
  if (kind === "joint" || kind === "load") {
    const id = kind === "joint" ? spec.joints[index]?.id : spec.loads[index]?.joint;
    const j = r.joints.find((x) => x.id === id);
    if (j) {
      out.push(line("dx", j.dx, u.length, "tip-dx"), line("dy", j.dy, u.length, "tip-dy"), line("rotation", j.rotation, "rad", "tip-rotation"));
      out.push(line("deformed x", j.x, u.length), line("deformed y", j.y, u.length));
    }
    const re = r.reactions.find((x) => x.joint === id);
    if (re) out.push(line("reaction Fx", re.Fx, u.force), line("reaction Fy", re.Fy, u.force), line("reaction M", re.M, u.moment));
  } else if (kind === "link") {
    const l = r.links.find((x) => x.id === spec.links[index]?.id);
    if (l) {
      const ends = (arr) => (arr && arr.length ? `${fmt(arr[0])} → ${fmt(arr[arr.length - 1])}` : "–");
      const text = (label, value, unit, testid, title) => h("div", { class: "row result", title }, h("label", {}, label),
        h("div", { class: "ctl" }, h("span", { class: "value", testid }, value), unit ? h("span", { class: "unit" }, unit) : null));
      out.push(
        withTitle(line("internal force Fx", l.h, u.force, "sel-h"), FORCE_TITLE.Fx),
        withTitle(line("internal force Fy", l.v, u.force, "sel-v"), FORCE_TITLE.Fy),
        text("axial N (start → end)", ends(l.samples?.N), u.force, "sel-N", "axial force in the section frame, tension > 0 (samples N at u = 0 and 1)"),
        text("shear V (start → end)", ends(l.samples?.V), u.force, "sel-V", "shear force in the section frame (samples V at u = 0 and 1)"),
        line("max |M|", l.max_abs_M, u.moment, "sel-M"));
      if (l.max_stress != null) out.push(line("max stress", l.max_stress, u.modulus, "sel-stress"));
      if (l.yield_strength != null) out.push(line("yield strength", l.yield_strength, u.modulus, "sel-yield"));
      if (l.max_stress != null) {
        const sf = l.safety_factor;
        const row = text("safety factor", sf == null ? "– (no yield strength)" : fmt(sf, 3), "", "sel-safety",
          "yield strength / max stress, from the server");
        if (sf != null && sf < 1) row.classList.add("unsafe");
        out.push(row);
      }
      out.push(line("length", l.length, u.length));
      out.push(h("div", { class: "row result" }, h("label", {}, "model"), h("div", { class: "ctl" }, `${l.model} — ${l.reason}`)));
    }
  }
  if (!out.length) return null;
  return h("div", { class: `sub result-rows${note ? " stale" : ""}` }, h("h4", {}, `Result${note}`), ...out);
}

/** CSV of a result: joints, links, reactions, then the samples along every link. */
export function resultCSV(r) {
  const u = unitsOf({ units: r.units });
  const lines = [`# ${r.name}: ${r.status} (${r.message}); residual ${r.residual}; units ${u.length}, ${u.force}`];
  lines.push("", "joint,x,y,dx,dy,rotation");
  for (const j of r.joints) lines.push([j.id, j.x, j.y, j.dx, j.dy, j.rotation].join(","));
  lines.push("", "link,model,h,v,max_abs_M,max_stress,safety_factor,length,reason");
  for (const l of r.links) lines.push([l.id, l.model, l.h, l.v, l.max_abs_M, l.max_stress ?? "", l.safety_factor ?? "", l.length, `"${l.reason.replace(/"/g, '""')}"`].join(","));
  lines.push("", "reaction,Fx,Fy,M");
  for (const x of r.reactions) lines.push([x.joint, x.Fx, x.Fy, x.M].join(","));
  lines.push("", "link,u,x,y,psi,theta,M,N,V");
  for (const l of r.links) {
    const s = l.samples;
    for (let k = 0; k < s.u.length; k++) lines.push([l.id, s.u[k], s.x[k], s.y[k], s.psi[k], s.theta[k], s.M[k], s.N[k], s.V[k]].join(","));
  }
  return `${lines.join("\n")}\n`;
}
