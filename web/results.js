// The solver's answer as text: status line, internal forces per link,
// joint displacements, reactions and checks; result rows of the selected item.

import { h, fmt, unitsOf } from "./util.js";

function table(testid, head, rows) {
  return h("table", { class: "data", testid },
    h("thead", {}, h("tr", {}, head.map((c) => h("th", {}, c)))),
    h("tbody", {}, rows));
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

/** Status block: state, message, residual, iterations, time, error estimate, stability. */
export function renderStatus(container, store, { busy, liveState, sweepFrame }) {
  const shown = store.shownResult();
  const errors = store.answer.kind === "errors" ? store.answer.errors : [];
  let state, text;
  if (busy) [state, text] = ["solving", "solving…"];
  else if (store.answer.kind === "none") [state, text] = ["idle", "not solved yet — press Solve (S)"];
  else if (errors.length) [state, text] = ["error", `spec has ${errors.length} error${errors.length > 1 ? "s" : ""}`];
  else if (shown.failed) [state, text] = ["failed", "FAILED"];
  else if (isUnstable(shown.result)) {
    const st = shown.result.stability;
    [state, text] = ["unstable", st.critical ? "converged · CRITICAL (neutral) equilibrium"
      : `converged · UNSTABLE equilibrium (${st.negative_modes} negative mode${st.negative_modes === 1 ? "" : "s"})`];
  } else [state, text] = ["converged", "converged"];
  if (!busy && store.answer.kind !== "none" && !store.answerIsCurrent()) {
    text += " · outdated (edited since; solve again)";
    state += " outdated";
  }
  const rows = [h("div", { class: `status-line ${state}` }, h("span", { class: "dot" }), h("span", { testid: "status" }, text))];
  if (sweepFrame) rows.push(h("div", { class: "muted", testid: "sweep-showing" }, `showing sweep frame ${sweepFrame}`));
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
  const links = table("links-table",
    ["link", `h [${u.force}]`, `v [${u.force}]`, `max|M| [${u.moment}]`, stress ? `max σ [${u.modulus}]` : null, "model"].filter(Boolean),
    r.links.map((l) => h("tr", { testid: `link-row-${l.id}` },
      cell(l.id, null, "id"), cell(l.h, `link-${l.id}-h`), cell(l.v, `link-${l.id}-v`), cell(l.max_abs_M, `link-${l.id}-M`),
      stress ? cell(l.max_stress ?? "–", `link-${l.id}-stress`) : null,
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
      out.push(line("h", l.h, u.force, "sel-h"), line("v", l.v, u.force, "sel-v"), line("max |M|", l.max_abs_M, u.moment, "sel-M"));
      if (l.max_stress != null) out.push(line("max stress", l.max_stress, u.modulus, "sel-stress"));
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
  lines.push("", "link,model,h,v,max_abs_M,max_stress,length,reason");
  for (const l of r.links) lines.push([l.id, l.model, l.h, l.v, l.max_abs_M, l.max_stress ?? "", l.length, `"${l.reason.replace(/"/g, '""')}"`].join(","));
  lines.push("", "reaction,Fx,Fy,M");
  for (const x of r.reactions) lines.push([x.joint, x.Fx, x.Fy, x.M].join(","));
  lines.push("", "link,u,x,y,psi,theta,M,N,V");
  for (const l of r.links) {
    const s = l.samples;
    for (let k = 0; k < s.u.length; k++) lines.push([l.id, s.u[k], s.x[k], s.y[k], s.psi[k], s.theta[k], s.M[k], s.N[k], s.V[k]].join(","));
  }
  return `${lines.join("\n")}\n`;
}
