// Entry point: wires the store, canvas, panels, solver calls, keyboard and files together.

import { $, $$, fmt, unitsOf, parseNum, rerender, isDirty } from "./util.js";
import { Store } from "./state.js";
import { api, ApiError, LiveClient, sessionId } from "./api.js";
import { Canvas, isTyping } from "./canvas.js";
import { measureText } from "./draw.js";
import { Tools, TOOLS } from "./tools.js";
import { renderOutline, renderProperties, deleteSelection, setMaterials, isDynamic } from "./panels.js";
import { AnimationView } from "./anim.js";
import { DesignView } from "./design.js";
import { renderStatus, renderResultTables, selectionResultRows } from "./results.js";
import { SweepPanel } from "./sweep.js";
import { renderParams } from "./params.js";
import { saveSpec, readSpecFile, exportCSV, exportSVG, exportPNG, exportDXF, svgText } from "./export.js";
import { emptySpec, nextId, copyItems, pasteItems, DEFAULT_TIME } from "./spec.js";
import { niceStep } from "./geometry.js";
import { unitFactors } from "./units.js";
import { shareURL, specFromHash } from "./share.js";

const DEFAULT_EXAMPLE = "ch5_ex2_sixbar";

const store = new Store();
const display = { scale: 1, band: "auto", sweepFrame: null, liveState: null, sideTab: "edit", view: "2d" };
let solveSeq = 0;
let pendingSolves = 0;

const tools = new Tools(store, () => refreshTools());
const canvas = new Canvas($("#canvas"), store, {
  tools,
  scene: () => ({
    errors: store.answer.kind === "errors" ? store.answer.errors : [],
    shown: display.sweepFrame
      ? { result: display.sweepFrame, current: true, failed: display.sweepFrame.status !== "converged" }
      : isDynamic(store.spec) ? null : store.drawableResult(), // (a dynamic spec's motion is in the Animation tab)
    scale: display.scale,
    band: display.band,
    busy: isBusy(),
  }),
  onMeasure: (m) => {
    tools.measureText = measureText(m, unitsOf(store.spec));
    const el = $("[data-testid=measure-readout]");
    if (el && el.textContent !== tools.measureText) el.textContent = tools.measureText;
  },
  onCursor: (x, y) => {
    $("[data-testid=cursor]").textContent = `(${fmt(x, 5)}, ${fmt(y, 5)}) ${unitsOf(store.spec).length}`;
  },
});

const live = new LiveClient({
  onResult: (result, text) => store.setResult(result, text),
  onError: (errors, text) => store.setErrors(errors, text),
  onState: (state) => {
    display.liveState = state;
    statusSoon();
  },
});

const sweep = new SweepPanel($("#sweep"), store, {
  onFrame: (result) => {
    display.sweepFrame = result;
    canvas.render();
    renderStatusNow();
  },
  frameSVG: () => {
    canvas.renderNow();
    return svgText($("#canvas"));
  },
});

// the Animation tab: a dynamic analysis run in time (POST /api/simulate)
const anim = new AnimationView($("#anim"), store, {
  onErrors: (errors, text) => store.setErrors(errors, text), // the fields are marked where they belong
  onState: () => renderStatusNow(),
  makeDynamic: () => store.edit("dynamic analysis", (s) => {
    s.analysis = "dynamic";
    s.dynamics = s.dynamics || { time: { ...DEFAULT_TIME } };
    store.selection = null; // the mechanism's properties show the time stepping
  }),
});

// the Design tab: a design optimization of the spec's design block (POST /api/optimize)
const design = new DesignView($("#design"), store, {
  onErrors: (errors, text) => store.setErrors(errors, text), // the mechanism's fields are marked where they belong
  onState: () => renderStatusNow(),
  onApply: (spec) => applySpec(spec),
});

/** Apply: the optimized spec into the editor (one undoable edit), solved again unless live solving does it. */
function applySpec(spec) {
  store.load(spec, "apply the optimized design");
  store.answer = { kind: "none" };
  renderAll();
  if (!liveOn()) solveStatic();
}

function isBusy() {
  return pendingSolves > 0 || (liveOn() && live.busy);
}

const liveOn = () => $("[data-testid=live]").checked;

// ---------------------------------------------------------------- solving

/** Solve (S): a static spec is solved; a dynamic one is simulated in the Animation tab. */
async function solve() {
  if (isDynamic(store.spec)) {
    showView("anim");
    return anim.run();
  }
  return solveStatic();
}

async function solveStatic() {
  const seq = ++solveSeq;
  const text = store.specText();
  pendingSolves++;
  renderStatusNow();
  try {
    const result = await api.solve(JSON.parse(text));
    if (seq === solveSeq) store.setResult(result, text);
  } catch (err) {
    if (seq === solveSeq) {
      const errors = err instanceof ApiError ? err.errors : [{ field: "", message: String(err) }];
      store.setErrors(errors, text);
    }
  } finally {
    pendingSolves--;
    renderStatusNow();
  }
}

function setLive(on) {
  $("[data-testid=live]").checked = on;
  if (on && !isDynamic(store.spec)) live.request(store.specText());
  else live.close();
  renderStatusNow();
}

/**
 * The arc-length trace a failed solve offers (a force past a limit load): the selected load, else the first
 * with a force; its largest force component, from 0 to its value. null when there is no force to trace.
 */
function traceOffer() {
  const loads = store.spec.loads;
  const forces = (ld) => ["Fx", "Fy", "M"].filter((f) => typeof ld[f] === "number" && ld[f] !== 0);
  const sel = store.selection;
  const index = sel && sel.kind === "load" && loads[sel.index] && forces(loads[sel.index]).length ? sel.index : loads.findIndex((ld) => forces(ld).length);
  if (index < 0 || isDynamic(store.spec)) return null;
  const ld = loads[index];
  const field = forces(ld).reduce((a, b) => (Math.abs(ld[b]) > Math.abs(ld[a]) ? b : a));
  const u = unitsOf(store.spec);
  const unit = field === "M" ? u.moment : u.force;
  return {
    label: `${ld.joint}.${field} from 0 to ${fmt(ld[field], 4)} ${unit}`,
    run: () => {
      showSide("sweep");
      sweep.traceArclength({ load: index, field, stop: ld[field] });
    },
  };
}

// ---------------------------------------------------------------- rendering

function renderStatusNow() {
  const s = live.stats;
  const liveText = liveOn()
    ? `${display.liveState ?? "…"} · ${s.received} solves${s.lastRoundTrip != null ? `, last round trip ${fmt(s.lastRoundTrip, 3)} ms` : ""}`
    : null;
  const dynamic = isDynamic(store.spec);
  const shown = store.shownResult();
  renderStatus($("#status"), store, {
    busy: isBusy(), liveState: liveText, frame: display.sweepFrame ? sweep.frameInfo() : null, dynamic,
    trace: shown && shown.failed && !display.sweepFrame ? traceOffer() : null,
  });
  // a dynamic spec is simulated, not solved: Solve says so, and live solving (static) pauses
  const solveBtn = $("[data-testid=solve]");
  const label = dynamic ? "Simulate" : "Solve";
  if (solveBtn.textContent !== label) {
    solveBtn.textContent = label;
    solveBtn.title = dynamic ? "Simulate the motion in the Animation tab (S)" : "Solve (S)";
  }
  const liveBox = $("[data-testid=live]");
  liveBox.disabled = dynamic;
  liveBox.parentElement.title = dynamic ? "Live solving is static: a dynamic analysis runs in the Animation tab" : "Re-solve on every edit and while dragging (websocket)";
  $("[data-testid=undo]").disabled = store.undoStack.length === 0;
  $("[data-testid=redo]").disabled = store.redoStack.length === 0;
  renderTipReadout();
}

// during a drag the status follows at most 10 times a second (each rebuild costs a layout)
let statusTimer = 0;
function statusSoon() {
  if (!store.drag) return renderStatusNow();
  if (!statusTimer) statusTimer = setTimeout(() => {
    statusTimer = 0;
    renderStatusNow();
  }, 100);
  return null;
}

function renderTipReadout() {
  const shown = display.sweepFrame ? { result: display.sweepFrame, current: true } : isDynamic(store.spec) ? null : store.shownResult();
  const el = $("[data-testid=tip-readout]");
  if (!shown) {
    el.textContent = "";
    return;
  }
  const r = shown.result;
  const sel = store.selection;
  let id = null;
  if (sel && sel.kind === "joint") id = store.spec.joints[sel.index]?.id;
  if (sel && sel.kind === "load") id = store.spec.loads[sel.index]?.joint;
  let j = r.joints.find((x) => x.id === id);
  if (!j) j = r.joints.reduce((a, b) => (Math.hypot(b.dx, b.dy) > Math.hypot(a.dx, a.dy) ? b : a), r.joints[0]);
  if (!j) return;
  const u = unitsOf({ units: r.units });
  el.textContent = `${j.id}: dx ${fmt(j.dx)}  dy ${fmt(j.dy)} ${u.length}  rot ${fmt(j.rotation)} rad${shown.current ? "" : " (outdated)"}`;
}

function renderPanels() {
  const errors = store.answer.kind === "errors" ? store.answer.errors : [];
  rerender($("#outline"), () => renderOutline($("#outline"), store, errors));
  rerender($("#properties"), () => renderProperties($("#properties"), store, errors, (kind, index) => selectionResultRows(store, kind, index)));
  renderResultTables($("#result-tables"), store);
  if (display.sideTab === "params") rerender($("#params"), () => renderParams($("#params"), store, errors));
  $("[data-testid=coord-unit]").textContent = unitsOf(store.spec).length;
  renderStatusNow();
}

function renderAll() {
  renderPanels();
  canvas.render();
  if (display.sideTab === "sweep" && !sweep.running) rerender($("#sweep"), () => sweep.render());
  if (display.sideTab === "table") scheduleTable();
}

let tableTimer = 0;
function scheduleTable() {
  clearTimeout(tableTimer);
  $("[data-testid=table-text]").classList.add("stale");
  tableTimer = setTimeout(refreshTable, 300);
}

function refreshTools() {
  for (const b of $$("[data-tool]")) b.classList.toggle("active", b.dataset.tool === tools.tool);
  $("#canvas").dataset.tool = tools.tool;
  if (tools.tool !== "link") canvas.linkSource = null;
  tools.renderOptions($("#tool-options"));
  canvas.render();
}

// Selecting an item shows its properties: from the Results, Sweep or GCM tab the side panel turns to
// Properties (the parameter table stays, it shows every item and marks the selected one).
let lastSelection = null;
function followSelection() {
  const sel = store.selection;
  const key = sel ? `${sel.kind}-${sel.index}` : null;
  if (key && key !== lastSelection && ["results", "sweep", "table"].includes(display.sideTab)) showSide("edit");
  lastSelection = key;
}

// A change of units converts the spec (panels.js); the view scales with it so the picture stays put.
let viewUnits = { length: "m", force: "N" };
function followUnits() {
  const u = unitsOf(store.spec);
  if (u.length !== viewUnits.length) {
    const k = unitFactors(viewUnits, u)?.("length");
    if (k) {
      canvas.view.k /= k;
      canvas.view.ox *= k;
      canvas.view.oy *= k;
    }
  }
  viewUnits = { length: u.length, force: u.force };
}

store.on("change", (ev) => {
  followSelection();
  followUnits();
  // A drag re-renders the panels only when it ends; the canvas every frame.
  if (!ev.preview) renderAll();
  else {
    statusSoon();
    canvas.render();
  }
  sweep.specChanged();
  if (liveOn()) {
    if (isDynamic(store.spec)) live.close();
    else live.request(store.specText());
  }
  if (display.view === "anim" && !ev.preview) anim.renderControls();
  if (display.view === "design" && !ev.preview) design.render();
});
store.on("select", () => {
  followSelection();
  renderPanels();
  canvas.render();
  const sel = store.selection;
  if (sel && (sel.kind === "joint" || sel.kind === "load")) {
    anim.setJoint(sel.kind === "joint" ? store.spec.joints[sel.index]?.id : store.spec.loads[sel.index]?.joint);
  }
});
store.on("answer", () => {
  // during a drag (live mode) only the canvas and the status follow each answer; the outline, the
  // property panel and the tables are rebuilt when the drag ends (they cost more than the drawing)
  if (store.drag) statusSoon();
  else renderPanels();
  canvas.render();
  if (display.view === "design" && !store.drag) design.renderForm(); // (the solve's errors of the design fields)
});

// ---------------------------------------------------------------- examples and files

async function loadExample(name, { solveAfter = true } = {}) {
  try {
    const spec = await api.example(name);
    store.load(spec, `load example ${name}`);
    store.answer = { kind: "none" };
    tools.setTool("select");
    canvas.fit();
    renderAll();
    if (solveAfter && !liveOn() && !isDynamic(store.spec)) {
      await solveStatic();
      canvas.fit();
    }
  } catch (err) {
    store.setErrors(err.errors || [{ field: "", message: `cannot load example ${name}: ${err.message}` }], store.specText());
  }
}

async function initExamples() {
  const sel = $("[data-testid=examples]");
  try {
    const list = await api.examples();
    for (const ex of list) {
      const opt = document.createElement("option");
      opt.value = ex.name;
      opt.textContent = ex.title || ex.name;
      opt.title = ex.description || "";
      sel.append(opt);
    }
    return list;
  } catch {
    return [];
  }
}

// ---------------------------------------------------------------- shareable links

/** "Copy link": the page's URL with the spec in its hash, to the clipboard (and shown, to copy by hand). */
async function copyLink() {
  const url = await shareURL(store.spec);
  history.replaceState(null, "", url); // the address bar holds the link too
  shownHash = location.hash;
  const field = $("[data-testid=share-url]"), msg = $("[data-testid=share-message]");
  field.value = url;
  let copied = false;
  try {
    await navigator.clipboard.writeText(url);
    copied = true;
  } catch {
    /* no clipboard permission: the field below holds it */
  }
  msg.textContent = `${copied ? "Copied to the clipboard. " : ""}Anyone opening this link sees this mechanism (${url.length} characters; the spec is in the link, nothing is stored on the server).`;
  $("#share-dialog").showModal();
  field.select();
}

let shownHash = "";
/** Open the spec in the location's hash (a shared link): true when opened, null without one, false when unreadable. */
async function openFromHash() {
  if (location.hash === shownHash) return null;
  shownHash = location.hash;
  let spec;
  try {
    spec = await specFromHash(location.hash);
  } catch (err) {
    store.setErrors([{ field: "", message: `the link's spec cannot be read: ${err.message}` }], store.specText());
    return false;
  }
  if (!spec) return null;
  store.load(spec, "open link");
  store.answer = { kind: "none" };
  tools.setTool("select");
  canvas.fit();
  renderAll();
  if (!liveOn() && !isDynamic(store.spec)) await solveStatic();
  canvas.fit();
  return true;
}

// ---------------------------------------------------------------- controls

function bindControls() {
  for (const b of $$("[data-tool]")) b.addEventListener("click", () => tools.setTool(b.dataset.tool));
  $("[data-testid=solve]").addEventListener("click", solve);
  $("[data-testid=live]").addEventListener("change", (e) => setLive(e.target.checked));
  $("[data-testid=undo]").addEventListener("click", () => store.undo());
  $("[data-testid=redo]").addEventListener("click", () => store.redo());
  $("[data-testid=fit]").addEventListener("click", () => canvas.fit());
  $("[data-testid=scale]").addEventListener("change", (e) => {
    const v = parseNum(e.target.value);
    e.target.classList.toggle("invalid", !(v > 0 || v === 0));
    if (v === null || Number.isNaN(v)) return;
    display.scale = v;
    canvas.fit(); // the drawn shape changes size: fit it again
  });
  $("[data-testid=band]").addEventListener("change", (e) => {
    display.band = e.target.value;
    canvas.render();
  });
  $("[data-testid=new]").addEventListener("click", () => {
    store.load(emptySpec(), "new mechanism");
    store.answer = { kind: "none" };
    canvas.view.k = 400;
    canvas.view.ox = canvas.view.oy = 0;
    tools.setTool("joint");
    renderAll();
  });
  $("[data-testid=examples]").addEventListener("change", (e) => {
    if (e.target.value) loadExample(e.target.value);
    e.target.value = "";
  });
  $("[data-testid=save]").addEventListener("click", () => saveSpec(store.spec));
  $("[data-testid=share]").addEventListener("click", copyLink);
  window.addEventListener("hashchange", () => openFromHash());
  $("[data-testid=open]").addEventListener("click", () => $("[data-testid=file-input]").click());
  $("[data-testid=file-input]").addEventListener("change", async (e) => {
    const file = e.target.files[0];
    e.target.value = "";
    if (!file) return;
    try {
      store.load(await readSpecFile(file), `open ${file.name}`);
      tools.setTool("select");
      canvas.fit();
      if (!liveOn() && !isDynamic(store.spec)) await solveStatic();
    } catch (err) {
      store.setErrors([{ field: "", message: err.message }], store.specText());
    }
  });
  $("[data-testid=export-csv]").addEventListener("click", () => {
    const shown = store.shownResult();
    if (shown) exportCSV(shown.result, store.spec);
  });
  $("[data-testid=export-dxf]").addEventListener("click", () => {
    const shown = store.drawableResult();
    if (shown) exportDXF(shown.result, store.spec);
    else store.setErrors([{ field: "", message: "solve first: the DXF outline comes from the result's shapes" }], store.specText());
  });
  $("[data-testid=export-svg]").addEventListener("click", () => exportSVG($("#canvas"), store.spec));
  $("[data-testid=export-png]").addEventListener("click", () => exportPNG($("#canvas"), store.spec));
  $("[data-testid=help-button]").addEventListener("click", () => $("#help").showModal());
  $("[data-testid=coord-form]").addEventListener("submit", (e) => {
    e.preventDefault();
    const xi = $("[data-testid=coord-x]"), yi = $("[data-testid=coord-y]");
    const x = parseNum(xi.value), y = parseNum(yi.value);
    xi.classList.toggle("invalid", !Number.isFinite(x));
    yi.classList.toggle("invalid", !Number.isFinite(y));
    if (!Number.isFinite(x) || !Number.isFinite(y)) return;
    canvas.addJointAt([x, y]);
    xi.value = "";
    yi.value = "";
    xi.focus();
  });
  for (const b of $$("[data-view]")) b.addEventListener("click", () => showView(b.dataset.view));
  for (const b of $$("[data-side]")) b.addEventListener("click", () => showSide(b.dataset.side));
  $("[data-testid=table-refresh]").addEventListener("click", refreshTable);
}

function showView(view) {
  display.view = view;
  for (const b of $$("[data-view]")) b.classList.toggle("active", b.dataset.view === view);
  $("#canvas-wrap").hidden = view !== "2d";
  $("#tool-options").hidden = view !== "2d";
  $("#view3d").hidden = view !== "3d";
  $("#anim").hidden = view !== "anim";
  anim.show(view === "anim");
  $("#design").hidden = view !== "design";
  design.show(view === "design");
  if (view === "3d") open3D();
  else if (view === "2d") canvas.render();
}

async function open3D() {
  const frame = $("[data-testid=viser-frame]"), msg = $("[data-testid=viser-message]");
  try {
    const { url } = await api.viser();
    if (url) {
      if (frame.dataset.src !== url) {
        frame.src = url;
        frame.dataset.src = url;
      }
      frame.hidden = false;
      msg.textContent = "";
    } else {
      frame.hidden = true;
      msg.textContent = "The 3D view is not running (the server was started without viser).";
    }
  } catch (err) {
    frame.hidden = true;
    msg.textContent = `3D view unavailable: ${err.message}`;
  }
}

function showSide(tab) {
  display.sideTab = tab;
  for (const b of $$("[data-side]")) b.classList.toggle("active", b.dataset.side === tab);
  for (const p of $$("[data-side-panel]")) p.hidden = p.dataset.sidePanel !== tab;
  if (tab === "sweep") sweep.render();
  if (tab === "params") renderPanels();
  if (tab === "table") refreshTable();
}

let tableSeq = 0;
async function refreshTable() {
  const pre = $("[data-testid=table-text]");
  const seq = ++tableSeq;
  pre.classList.add("stale");
  try {
    const data = await api.tables(store.spec);
    if (seq !== tableSeq) return;
    pre.textContent = data.text ?? JSON.stringify(data, null, 2);
    pre.classList.remove("stale");
  } catch (err) {
    if (seq !== tableSeq) return;
    pre.textContent = err.errors ? err.errors.map((e) => `${e.field || "spec"}: ${e.message}`).join("\n") : String(err);
    pre.classList.remove("stale");
  }
}

// ---------------------------------------------------------------- keyboard

// ---------------------------------------------------------------- copy and paste

const clip = { fragment: null, pastes: 0 };

const allItems = () => [
  ...store.spec.joints.map((_, index) => ({ kind: "joint", index })),
  ...store.spec.links.map((_, index) => ({ kind: "link", index })),
  ...store.spec.loads.map((_, index) => ({ kind: "load", index })),
];

/** Ctrl+C (Ctrl+X cuts): the selected items, links with their end joints. */
function copySelection(cut = false) {
  const items = store.selectedItems();
  if (!items.length) return false;
  clip.fragment = copyItems(store.spec, items);
  clip.pastes = 0;
  try {
    navigator.clipboard?.writeText(JSON.stringify(clip.fragment)).catch(() => {});
  } catch {
    /* the system clipboard is optional: paste uses the editor's own */
  }
  if (cut) deleteSelection(store);
  return true;
}

/** Ctrl+V: a copy with fresh ids, moved down-right by two grid steps per paste; the pasted items are selected. */
function paste() {
  if (!clip.fragment) return false;
  clip.pastes++;
  const step = 2 * niceStep(canvas.view.k, 16) * clip.pastes;
  let items = [];
  store.edit("paste", (spec) => {
    items = pasteItems(spec, clip.fragment, [step, -step]);
    return items.length > 0;
  });
  if (items.length) store.selectMany(items);
  return items.length > 0;
}

/**
 * Ctrl+Z / Ctrl+Shift+Z (Ctrl+Y) while a field has the focus. Undo: typing not yet committed is
 * committed (as Enter would) and that edit undone, so the field shows its previous value again and
 * Ctrl+Shift+Z re-applies what was typed; typing that is not a valid value is just discarded; a field
 * with nothing typed undoes the mechanism's last edit. Redo: typing is committed (that is the redo);
 * otherwise the last undone edit comes back. The focus stays in the field.
 */
function undoInField(el, redo) {
  if (!isDirty(el)) return redo ? store.redo() : store.undo();
  const before = store.undoStack.length;
  el.dispatchEvent(new Event("change", { bubbles: true }));
  if (store.undoStack.length > before) return redo ? true : store.undo();
  if (redo) return false;
  el.value = el.defaultValue; // nothing was committed (not a valid value, or a tool option)
  el.classList.remove("invalid");
  el.dispatchEvent(new Event("change", { bubbles: true }));
  return true;
}

function onKey(e) {
  const mod = e.ctrlKey || e.metaKey;
  const key = e.key.toLowerCase();
  if (mod && !e.altKey && (key === "z" || key === "y")) {
    e.preventDefault();
    const redo = key === "y" || e.shiftKey;
    if (isTyping(e)) undoInField(e.target, redo);
    else if (redo) store.redo();
    else store.undo();
    return;
  }
  // copy, cut, paste, select all of the mechanism's items; text selected on the page copies as text
  const textSelected = () => (document.getSelection()?.toString() ?? "") !== "";
  if (mod && !isTyping(e) && (key === "c" || key === "x" || key === "v" || key === "a") && !((key === "c" || key === "x") && textSelected())) {
    e.preventDefault();
    if (key === "a") store.selectMany(allItems());
    else if (key === "v") paste();
    else copySelection(key === "x");
    return;
  }
  if (mod && e.key.toLowerCase() === "s") {
    e.preventDefault();
    saveSpec(store.spec);
    return;
  }
  if (isTyping(e) || mod || e.altKey) {
    if (e.key === "Escape" && isTyping(e)) e.target.blur();
    return;
  }
  const tool = TOOLS.find((t) => t.key.toLowerCase() === key);
  if (tool) {
    tools.setTool(tool.id);
    return;
  }
  switch (e.key) {
    case "Escape":
      if (!canvas.cancel()) {
        tools.setTool("select");
        store.select(null);
      }
      break;
    case "s":
    case "S":
      solve();
      break;
    case "Delete":
    case "Backspace":
      e.preventDefault();
      deleteSelection(store);
      break;
    case "+":
    case "=":
      canvas.zoom(1.25);
      break;
    case "-":
      canvas.zoom(0.8);
      break;
    case "0":
    case "Home":
      canvas.fit();
      break;
    case "?":
      $("#help").showModal();
      break;
    default:
      break;
  }
}

// ---------------------------------------------------------------- test hooks (read-only)

const copy = (v) => (v == null ? v : JSON.parse(JSON.stringify(v)));
window.cmech = Object.freeze({
  spec: () => copy(store.spec),
  result: () => copy(store.shownResult()?.result ?? null),
  resultIsCurrent: () => store.answerIsCurrent() && store.answer.kind === "result",
  errors: () => copy(store.answer.kind === "errors" ? store.answer.errors : []),
  selection: () => copy(store.selection),
  selected: () => copy(store.selectedItems()),
  tool: () => tools.tool,
  busy: () => isBusy(),
  history: () => ({ undo: store.undoStack.length, redo: store.redoStack.length }),
  liveStats: () => copy(live.stats),
  renderStats: () => copy(canvas.stats),
  scale: () => display.scale,
  view: () => ({ k: canvas.view.k, ox: canvas.view.ox, oy: canvas.view.oy, w: canvas.view.w, h: canvas.view.h }),
  toClient: (x, y) => canvas.toClient(x, y),
  handleClient: (index) => {
    const p = canvas.handlePosition(index);
    if (!p) return null;
    const r = $("#canvas").getBoundingClientRect();
    return [r.left + p[0], r.top + p[1]];
  },
  sweep: () => ({ frames: sweep.frames.length, shown: sweep.shown, running: Boolean(sweep.running), done: Boolean(sweep.done),
    playing: sweep.playing, recording: sweep.recording, video: copy(sweep.lastVideo ?? null), mode: sweep.mode,
    field: sweep.field ?? null, values: sweep.frames.map((f) => (f ? f.value : null)), limits: copy(sweep.limits), turning: copy(sweep.turning),
    message: sweep.done?.message ?? null }),
  sweepFrame: () => copy(display.sweepFrame),
  anim: () => copy(anim.state()),
  animSeries: () => copy(anim.series()),
  design: () => copy(design.state()),
  session: () => sessionId(),
  nextId: (prefix) => nextId(store.spec, prefix),
  fmt: (x, digits) => fmt(x, digits),
});

// ---------------------------------------------------------------- start

bindControls();
window.addEventListener("keydown", onKey);
// the material library (GET /api/materials): a dropdown in the section's properties when the server has one
api.materials().then((list) => {
  setMaterials(list);
  renderPanels();
}).catch(() => setMaterials(null));
refreshTools();
renderAll();
initExamples().then(async (list) => {
  const name = list.some((x) => x.name === DEFAULT_EXAMPLE) ? DEFAULT_EXAMPLE : list[0]?.name;
  if ((await openFromHash()) === null && name) await loadExample(name);
  store.undoStack = [];
  store.redoStack = [];
  renderStatusNow();
  document.body.dataset.ready = "1";
});
