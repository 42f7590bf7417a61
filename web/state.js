// The editor state: the spec, the selection, the undo/redo history, and the
// last solver answer (result or errors) together with the spec it answers.
//
// Every edit goes through `edit(label, fn)` (one undo step) or, for drags,
// `begin(label)` + `preview(fn)` ... + `commit()` (one undo step for the whole drag).

import { normalize, emptySpec } from "./spec.js";
import { clone } from "./util.js";

const HISTORY_LIMIT = 300;

export class Store {
  constructor() {
    this.spec = emptySpec();
    this._selection = null; // {kind: "joint"|"link"|"load", index} or null: the item the properties show
    this.multi = []; // every selected item when more than one is (the selection among them), else []
    this.undoStack = [];
    this.redoStack = [];
    this.drag = null; // snapshot at begin()
    this.answer = { kind: "none" }; // {kind: result|errors|none, result?, errors?, specText}
    this.solving = false;
    this.listeners = new Map();
  }

  /** The primary selection; setting it selects that one item only. */
  get selection() {
    return this._selection;
  }

  set selection(sel) {
    this._selection = sel;
    this.multi = [];
  }

  /** Every selected item: [{kind, index}]. */
  selectedItems() {
    if (this.multi.length) return this.multi.map((s) => ({ ...s }));
    return this._selection ? [{ ...this._selection }] : [];
  }

  isSelected(kind, index) {
    if (this.multi.length) return this.multi.some((s) => s.kind === kind && s.index === index);
    return Boolean(this._selection && this._selection.kind === kind && this._selection.index === index);
  }

  /** Select several items (replacing the selection, or adding to it); the last one is the primary. */
  selectMany(items, { add = false } = {}) {
    const list = add ? this.selectedItems() : [];
    for (const it of items) if (!list.some((s) => s.kind === it.kind && s.index === it.index)) list.push({ kind: it.kind, index: it.index });
    this.setItems(list);
  }

  /** Shift+click: add the item to the selection, or take it out. */
  toggleSelect(item) {
    const list = this.selectedItems();
    const at = list.findIndex((s) => s.kind === item.kind && s.index === item.index);
    if (at >= 0) list.splice(at, 1);
    else list.push({ kind: item.kind, index: item.index });
    this.setItems(list);
  }

  setItems(list) {
    this._selection = list.length ? list[list.length - 1] : null;
    this.multi = list.length > 1 ? list : [];
    this.validateSelection();
    this.emit("select", this._selection);
  }

  on(event, fn) {
    if (!this.listeners.has(event)) this.listeners.set(event, []);
    this.listeners.get(event).push(fn);
  }

  emit(event, detail) {
    for (const fn of this.listeners.get(event) || []) fn(detail);
  }

  /** JSON text of the spec: identifies which spec an answer belongs to. */
  specText() {
    return JSON.stringify(this.spec);
  }

  snapshot() {
    return { spec: this.specText(), selection: this.selection ? { ...this.selection } : null, multi: this.multi.map((s) => ({ ...s })) };
  }

  restore(snap) {
    this.spec = JSON.parse(snap.spec);
    this.selection = snap.selection;
    this.multi = snap.multi ? snap.multi.map((s) => ({ ...s })) : [];
    this.validateSelection();
  }

  /** Replace the whole spec (load a file or an example); undoable. */
  load(spec, label = "load spec") {
    this.edit(label, () => {
      this.spec = normalize(clone(spec));
      this.selection = null;
    });
  }

  /** Apply fn(spec) as one undoable edit. fn may return false to cancel. */
  edit(label, fn) {
    const before = this.snapshot();
    const ok = fn(this.spec);
    if (ok === false || this.specText() === before.spec) {
      this.validateSelection();
      this.emit("select", this.selection);
      return false;
    }
    this.pushUndo(before, label);
    this.validateSelection();
    this.emit("change", { label });
    return true;
  }

  pushUndo(before, label) {
    this.undoStack.push({ ...before, label });
    if (this.undoStack.length > HISTORY_LIMIT) this.undoStack.shift();
    this.redoStack = [];
  }

  begin(label) {
    this.drag = { before: this.snapshot(), label };
  }

  /** Change the spec during a drag without a history entry. */
  preview(fn) {
    fn(this.spec);
    this.emit("change", { label: this.drag?.label ?? "preview", preview: true });
  }

  commit() {
    if (!this.drag) return;
    const { before, label } = this.drag;
    this.drag = null;
    if (this.specText() !== before.spec) {
      this.pushUndo(before, label);
      this.emit("change", { label });
    }
  }

  cancelDrag() {
    if (!this.drag) return;
    this.restore(this.drag.before);
    this.drag = null;
    this.emit("change", { label: "cancel" });
  }

  undo() {
    if (this.drag) this.commit();
    const entry = this.undoStack.pop();
    if (!entry) return false;
    this.redoStack.push({ ...this.snapshot(), label: entry.label });
    this.restore(entry);
    this.emit("change", { label: `undo ${entry.label}`, history: true });
    return true;
  }

  redo() {
    const entry = this.redoStack.pop();
    if (!entry) return false;
    this.undoStack.push({ ...this.snapshot(), label: entry.label });
    this.restore(entry);
    this.emit("change", { label: `redo ${entry.label}`, history: true });
    return true;
  }

  select(selection) {
    this.selection = selection;
    this.validateSelection();
    this.emit("select", this.selection);
  }

  validateSelection() {
    const ok = (s) => {
      const list = { joint: this.spec.joints, link: this.spec.links, load: this.spec.loads }[s.kind];
      return Boolean(list && s.index >= 0 && s.index < list.length);
    };
    if (this.multi.length) {
      const keep = this.multi.filter(ok);
      const primary = this._selection && ok(this._selection) ? this._selection : keep[keep.length - 1] ?? null;
      this._selection = primary;
      this.multi = keep.length > 1 ? keep : [];
      return;
    }
    if (this._selection && !ok(this._selection)) this._selection = null;
  }

  selected() {
    const s = this.selection;
    if (!s) return null;
    return { joint: this.spec.joints, link: this.spec.links, load: this.spec.loads }[s.kind][s.index];
  }

  /** Record the solver's answer for the spec text it was computed from. */
  setResult(result, specText) {
    this.answer = { kind: "result", result, errors: [], specText };
    this.emit("answer", this.answer);
  }

  setErrors(errors, specText) {
    this.answer = { kind: "errors", result: null, errors, specText };
    this.emit("answer", this.answer);
  }

  setSolving(flag) {
    this.solving = flag;
    this.emit("solving", flag);
  }

  /** True when the shown answer was computed for exactly the current spec. */
  answerIsCurrent() {
    return this.answer.kind !== "none" && this.answer.specText === this.specText();
  }

  /** The shown result when it is in the spec's units (a result of other units is not drawn over it). */
  drawableResult() {
    const shown = this.shownResult();
    if (!shown) return null;
    const a = shown.result.units || {}, b = this.spec.units || {};
    return (a.length ?? "m") === (b.length ?? "m") && (a.force ?? "N") === (b.force ?? "N") ? shown : null;
  }

  /** The result to draw: {result, current, failed} or null. */
  shownResult() {
    if (this.answer.kind !== "result") return null;
    const r = this.answer.result;
    return { result: r, current: this.answerIsCurrent(), failed: r.status !== "converged" };
  }
}
