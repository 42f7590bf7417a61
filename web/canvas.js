// The SVG sketch canvas: view (zoom/pan, fitting), snapping, and the pointer side of the
// tools (select/move with box and Shift selection, joint, link, ground, load, measure), for a
// mouse, a pen or a touch screen (tap, drag; two fingers pan and pinch). Drawing is in draw.js.

import { View, renderSVG, gridMarkup, forceRef, forceTip, FORCE_PX, STYLE } from "./draw.js";
import { unitsOf } from "./util.js";
import { niceStep, linkPreview, scaledDeformed, undeformedSampler } from "./geometry.js";
import { nextId, jointById, setSupport, bounds, timeVarying } from "./spec.js";

const SNAP_JOINT_PX = 10;
const TOUCH_SNAP_PX = 24; // a finger is less precise: a tap this close to a joint or handle hits it
const DRAG_THRESHOLD_PX = 3;
const TOUCH_DRAG_THRESHOLD_PX = 8;

export class Canvas {
  /**
   * @param svg the <svg> element
   * @param store the Store
   * @param ctx {tools, scene(): extra scene fields, onCursor(x, y), onMeasure(m)}
   */
  constructor(svg, store, ctx) {
    this.svg = svg;
    this.store = store;
    this.ctx = ctx;
    this.view = new View();
    this.fitted = true; // the view follows the mechanism (re-fit on resize) until the user zooms or pans
    this.linkSource = null; // joint id while the link tool waits for the sink
    this.cursor = null; // screen point of the snapped cursor (joint/link/measure tools)
    this.pointer = null; // last screen point
    this.gesture = null; // current drag: {type: pan|joint|load|box|pinch, ...}
    this.touches = new Map(); // pointerId -> screen point of the touch pointers down
    this.measure = null; // {a, b}: the measure tool's points {world, joint}
    this.spaceDown = false;
    this.frame = 0;
    this.stats = { renders: 0, lastMs: 0, totalMs: 0 }; // time spent building the SVG (profiling)
    // one style sheet for the canvas' lifetime; every frame replaces the scene group only
    const style = document.createElementNS("http://www.w3.org/2000/svg", "style");
    style.textContent = STYLE;
    const group = (cls) => {
      const g = document.createElementNS("http://www.w3.org/2000/svg", "g");
      g.setAttribute("class", cls);
      return g;
    };
    this.gridLayer = group("grid-layer"); // redrawn when the view changes only
    this.gridKey = "";
    this.layer = group("scene");
    svg.replaceChildren(style, this.gridLayer, this.layer);
    this.resize();
    this.rect = null; // the canvas' page rectangle (see local())
    new ResizeObserver(() => {
      this.rect = null;
      this.syncSize(false);
    }).observe(svg.parentElement);
    const forget = () => { this.rect = null; };
    window.addEventListener("scroll", forget, { capture: true, passive: true });
    window.addEventListener("resize", forget, { passive: true });
    svg.addEventListener("pointerdown", (e) => this.down(e));
    svg.addEventListener("pointermove", (e) => this.move(e));
    // a drag reacts to the raw input at once (a live solve is sent without waiting for the next frame's
    // aligned pointermove, which then finds the position done); secure contexts (localhost, https) only
    svg.addEventListener("pointerrawupdate", (e) => {
      const g = this.gesture;
      if (g && (g.type === "joint" || g.type === "load") && e.pointerType !== "touch") this.move(e);
    });
    svg.addEventListener("pointerup", (e) => this.up(e));
    svg.addEventListener("pointercancel", (e) => {
      this.touches.delete(e.pointerId);
      this.cancelGesture();
    });
    svg.addEventListener("pointerleave", (e) => {
      if (e.pointerType === "touch") return;
      this.cursor = null;
      this.render();
    });
    svg.addEventListener("wheel", (e) => this.wheel(e), { passive: false });
    svg.addEventListener("auxclick", (e) => e.preventDefault());
    svg.addEventListener("contextmenu", (e) => {
      if (this.gesture) e.preventDefault();
    });
    window.addEventListener("keydown", (e) => {
      // Space+drag pans; not while a field, a button or an outline item has the focus (Space is theirs)
      const t = e.target;
      if (e.code === "Space" && !isTyping(e) && (t === document.body || t === svg || t === document.documentElement)) {
        this.spaceDown = true;
        svg.classList.add("panning");
        e.preventDefault();
      }
    });
    window.addEventListener("keyup", (e) => {
      if (e.code === "Space") {
        this.spaceDown = false;
        svg.classList.remove("panning");
      }
    });
  }

  /**
   * Pick up a layout change now rather than at the next ResizeObserver callback. A view that
   * follows the mechanism is fitted again to the new size; otherwise the centre stays.
   */
  syncSize(now = true) {
    const r = this.svg.parentElement.getBoundingClientRect();
    if (r.width < 1 || r.height < 1) return; // hidden (3D view): keep the last size
    if (Math.round(r.width) !== this.view.w || Math.round(r.height) !== this.view.h) {
      this.resize();
      if (this.fitted) this.fitView();
      if (now) this.renderNow();
      else this.render();
    }
  }

  resize() {
    const r = this.svg.parentElement.getBoundingClientRect();
    this.view.w = Math.max(120, Math.round(r.width));
    this.view.h = Math.max(120, Math.round(r.height));
    this.svg.setAttribute("width", this.view.w);
    this.svg.setAttribute("height", this.view.h);
    this.svg.setAttribute("viewBox", `0 0 ${this.view.w} ${this.view.h}`);
  }

  /** Points to fit: joints, undeformed shapes and the deformed shape as drawn (at the deformation scale). */
  fitPoints() {
    const spec = this.store.spec;
    const extra = [];
    for (const l of spec.links) extra.push(...(linkPreview(spec, l) || []));
    const scene = this.ctx.scene();
    const shown = scene.shown;
    if (shown) {
      for (const l of shown.result.links) {
        for (const p of scaledDeformed(l, scene.scale ?? 1, undeformedSampler(l))) if (Number.isFinite(p[0]) && Number.isFinite(p[1])) extra.push(p);
      }
    }
    return bounds(spec, extra);
  }

  fitView() {
    this.view.fit(this.fitPoints());
    this.fitted = true;
  }

  /** Fit the view to the spec and the drawn result; the view follows the mechanism again. */
  fit() {
    this.syncSize(false);
    this.fitView();
    this.render();
  }

  zoom(factor, sx = this.view.w / 2, sy = this.view.h / 2) {
    const [wx, wy] = this.view.toWorld(sx, sy);
    this.view.k = Math.min(1e7, Math.max(1e-3, this.view.k * factor));
    const [nx, ny] = this.view.toWorld(sx, sy);
    this.view.ox += wx - nx;
    this.view.oy += wy - ny;
    this.fitted = false;
    this.render();
  }

  /** Client (page) pixel coordinates of a world point: for tests and tooltips. */
  toClient(x, y) {
    this.syncSize();
    const r = this.svg.getBoundingClientRect();
    const [sx, sy] = this.view.toScreen(x, y);
    return [r.left + sx, r.top + sy];
  }

  render() {
    if (this.frame) return;
    this.frame = requestAnimationFrame(() => {
      this.frame = 0;
      this.renderNow();
    });
  }

  renderNow() {
    const t0 = performance.now();
    this.renderMarkup();
    const ms = performance.now() - t0;
    this.stats.renders++;
    this.stats.lastMs = ms;
    this.stats.totalMs += ms;
  }

  renderMarkup() {
    const extra = this.ctx.scene();
    let rubber = null;
    if (this.linkSource && this.pointer) {
      const j = jointById(this.store.spec, this.linkSource);
      if (j) rubber = [this.view.toScreen(j.x, j.y), this.cursor || this.pointer];
    }
    const g = this.gesture;
    const measure = this.ctx.tools.tool === "measure" ? this.measureInfo(extra.shown, extra.scale) : null;
    if (measure || this.ctx.tools.tool === "measure") this.ctx.onMeasure?.(measure);
    const v = this.view, units = unitsOf(this.store.spec);
    const key = `${v.k} ${v.ox} ${v.oy} ${v.w} ${v.h} ${units.length}`;
    if (key !== this.gridKey) {
      this.gridLayer.innerHTML = gridMarkup(v, units);
      this.gridKey = key;
    }
    this.layer.innerHTML = renderSVG({
      styled: true,
      gridLayer: true,
      spec: this.store.spec,
      view: this.view,
      selection: this.store.selection,
      selected: (kind, i) => this.store.isSelected(kind, i),
      linkSource: this.linkSource,
      cursor: this.cursor,
      rubber,
      box: g && g.type === "box" && g.moved ? [g.start, g.end] : null,
      measure,
      fref: g && g.type === "load" ? g.fref : undefined,
      ...extra,
    });
  }

  /**
   * Screen point of a pointer event in canvas pixels. The canvas' page rectangle is measured at
   * pointerdown (and after a resize or scroll) and reused for the moves: measuring it on every move
   * would force a layout of the page in the middle of a drag.
   */
  local(e, fresh = false) {
    if (fresh || !this.rect) {
      this.syncSize();
      this.rect = this.svg.getBoundingClientRect();
    }
    return [e.clientX - this.rect.left, e.clientY - this.rect.top];
  }

  /** Snap a screen point: to a joint nearby, else to the grid (unless snapping is off or Alt). */
  snap(sp, e, exceptJoint = null) {
    const near = e && e.pointerType === "touch" ? TOUCH_SNAP_PX : SNAP_JOINT_PX;
    let best = null, bestD = near;
    for (const j of this.store.spec.joints) {
      if (j.id === exceptJoint) continue;
      const p = this.view.toScreen(j.x, j.y);
      const d = Math.hypot(p[0] - sp[0], p[1] - sp[1]);
      if (d <= bestD) [best, bestD] = [j, d];
    }
    if (best) return { world: [best.x, best.y], joint: best.id };
    let [x, y] = this.view.toWorld(sp[0], sp[1]);
    if (this.ctx.tools.snap && !(e && e.altKey)) {
      const s = niceStep(this.view.k, 16);
      x = roundTo(Math.round(x / s) * s, s);
      y = roundTo(Math.round(y / s) * s, s);
    }
    return { world: [x, y], joint: null };
  }

  /**
   * What the pointer is on: the element hit, else (a finger, or a mouse a few pixels off) the
   * nearest load handle or joint within reach.
   */
  target(e, sp) {
    const el = e.target.closest && e.target.closest("[data-kind]");
    if (el) return { kind: el.dataset.kind, index: Number(el.dataset.index) };
    const reach = e.pointerType === "touch" ? TOUCH_SNAP_PX : 6;
    let best = null, bestD = reach;
    this.store.spec.loads.forEach((ld, i) => {
      const p = this.handlePosition(i);
      const d = p && (ld.Fx != null || ld.Fy != null) ? Math.hypot(p[0] - sp[0], p[1] - sp[1]) : Infinity;
      if (d < bestD) [best, bestD] = [{ kind: "load-handle", index: i }, d];
    });
    this.store.spec.joints.forEach((j, i) => {
      const p = this.view.toScreen(j.x, j.y);
      const d = Math.hypot(p[0] - sp[0], p[1] - sp[1]);
      if (d < bestD) [best, bestD] = [{ kind: "joint", index: i }, d];
    });
    return best;
  }

  down(e) {
    const sp = this.local(e, true);
    this.pointer = sp;
    if (e.pointerType === "touch") {
      this.touches.set(e.pointerId, sp);
      if (this.touches.size === 2) { // a second finger: pan and pinch instead of the one-finger gesture
        if (this.gesture && this.gesture.moved && this.gesture.type !== "pan") this.store.cancelDrag();
        const [p, q] = [...this.touches.values()];
        this.gesture = { type: "pinch", mid: mid(p, q), dist: Math.hypot(p[0] - q[0], p[1] - q[1]) || 1, moved: true };
        this.svg.setPointerCapture(e.pointerId);
        this.render();
        return;
      }
      if (this.touches.size > 2) return;
    }
    const tool = this.ctx.tools.tool;
    const hit = this.target(e, sp);
    const touchSlop = e.pointerType === "touch" ? TOUCH_DRAG_THRESHOLD_PX : DRAG_THRESHOLD_PX;
    if (e.button === 1 || this.spaceDown) {
      this.startGesture(e, { type: "pan", start: sp, ox: this.view.ox, oy: this.view.oy });
      return;
    }
    if (e.button !== 0) return;
    if (hit && hit.kind === "load-handle" && tool !== "measure") {
      this.store.select({ kind: "load", index: hit.index });
      const ld = this.store.spec.loads[hit.index];
      if (ld && (timeVarying(ld, "Fx") || timeVarying(ld, "Fy"))) return; // a force that varies in time: edit it in the panel
      this.startGesture(e, { type: "load", index: hit.index, fref: forceRef(this.store.spec), start: sp, moved: false, slop: touchSlop });
      return;
    }
    const joint = hit && hit.kind === "joint" ? this.store.spec.joints[hit.index] : null;
    switch (tool) {
      case "select":
        if (!hit) { // drag on empty space: box select (Shift adds); a plain click clears the selection
          this.startGesture(e, { type: "box", start: sp, end: sp, add: e.shiftKey, moved: false, slop: touchSlop });
          break;
        }
        if (e.shiftKey || e.ctrlKey || e.metaKey) {
          this.store.toggleSelect(hit);
          break;
        }
        // pressing an item of a multi-selection keeps the selection (to drag it); a click without a drag selects that item alone
        if (!this.store.isSelected(hit.kind, hit.index) || !joint) this.store.select(hit);
        if (joint) this.startGesture(e, { type: "joint", index: hit.index, start: sp, moved: false, slop: touchSlop, reselect: hit });
        break;
      case "joint":
        if (joint) this.store.select(hit);
        else this.addJointAt(this.snap(sp, e).world);
        break;
      case "link":
        this.linkClick(joint ? joint.id : this.jointAt(this.snap(sp, e)));
        break;
      case "ground":
        if (joint) this.applyGround(hit.index);
        break;
      case "load":
        if (joint) this.addLoad(joint.id);
        else if (hit) this.store.select(hit);
        break;
      case "measure":
        this.measureClick(joint ? { world: [joint.x, joint.y], joint: joint.id } : this.snap(sp, e));
        break;
      default:
        break;
    }
    this.render();
  }

  startGesture(e, gesture) {
    this.gesture = gesture;
    this.svg.setPointerCapture(e.pointerId);
  }

  move(e) {
    const sp = this.local(e);
    this.pointer = sp;
    if (e.pointerType === "touch" && this.touches.has(e.pointerId)) this.touches.set(e.pointerId, sp);
    const g = this.gesture;
    if (g && g.type === "pinch") {
      if (this.touches.size < 2) return;
      const [p, q] = [...this.touches.values()];
      const m = mid(p, q), dist = Math.hypot(p[0] - q[0], p[1] - q[1]) || 1;
      // keep the world point under the fingers' midpoint under it, scaled by the change of their distance
      const [wx, wy] = this.view.toWorld(g.mid[0], g.mid[1]);
      this.view.k = Math.min(1e7, Math.max(1e-3, this.view.k * (dist / g.dist)));
      this.view.ox = wx - (m[0] - this.view.w / 2) / this.view.k;
      this.view.oy = wy + (m[1] - this.view.h / 2) / this.view.k;
      g.mid = m;
      g.dist = dist;
      this.fitted = false;
      this.render();
      return;
    }
    if (g && g.type === "pan") {
      this.view.ox = g.ox - (sp[0] - g.start[0]) / this.view.k;
      this.view.oy = g.oy + (sp[1] - g.start[1]) / this.view.k;
      this.fitted = false;
      this.render();
      return;
    }
    if (g && g.type === "box") {
      g.end = sp;
      if (!g.moved && Math.hypot(sp[0] - g.start[0], sp[1] - g.start[1]) >= g.slop) g.moved = true;
      if (g.moved) this.render();
      return;
    }
    if (g && (g.type === "joint" || g.type === "load")) {
      if (!g.moved && Math.hypot(sp[0] - g.start[0], sp[1] - g.start[1]) < g.slop) return;
      if (!g.moved) {
        g.moved = true;
        this.store.begin(g.type === "joint" ? "move joint" : "drag load");
        if (g.type === "joint") this.startGroupDrag(g);
      }
      if (g.type === "joint") this.dragJoint(g, sp, e);
      else this.dragLoad(g, sp);
      return;
    }
    const tool = this.ctx.tools.tool;
    const s = this.snap(sp, e);
    this.ctx.onCursor(s.world[0], s.world[1]);
    const crosshair = tool === "joint" || tool === "link" || tool === "measure";
    this.cursor = crosshair ? this.view.toScreen(...s.world) : null;
    if (crosshair) this.render();
  }

  up(e) {
    if (e && e.pointerType === "touch") {
      this.touches.delete(e.pointerId);
      if (this.gesture && this.gesture.type === "pinch") {
        if (this.touches.size === 0) this.gesture = null;
        return;
      }
    }
    const g = this.gesture;
    this.gesture = null;
    if (g && g.type === "box") this.finishBox(g);
    else if (g && g.moved && (g.type === "joint" || g.type === "load")) this.store.commit();
    else if (g && g.reselect && this.store.selectedItems().length > 1) this.store.select(g.reselect);
    this.render();
  }

  /** Box select: joints inside, links with both ends inside, loads at joints inside. */
  finishBox(g) {
    if (!g.moved) {
      if (!g.add) this.store.select(null);
      return;
    }
    const [x0, x1] = [Math.min(g.start[0], g.end[0]), Math.max(g.start[0], g.end[0])];
    const [y0, y1] = [Math.min(g.start[1], g.end[1]), Math.max(g.start[1], g.end[1])];
    const spec = this.store.spec;
    const inside = new Set();
    const items = [];
    spec.joints.forEach((j, i) => {
      const [sx, sy] = this.view.toScreen(j.x, j.y);
      if (sx >= x0 && sx <= x1 && sy >= y0 && sy <= y1) {
        inside.add(j.id);
        items.push({ kind: "joint", index: i });
      }
    });
    spec.links.forEach((l, i) => inside.has(l.start) && inside.has(l.end) && items.push({ kind: "link", index: i }));
    spec.loads.forEach((ld, i) => inside.has(ld.joint) && items.push({ kind: "load", index: i }));
    // the primary selection (the properties panel) is the first joint boxed
    const firstJoint = items.findIndex((it) => it.kind === "joint");
    if (firstJoint > 0) items.push(...items.splice(firstJoint, 1));
    if (items.length || !g.add) this.store.selectMany(items, { add: g.add });
  }

  cancelGesture() {
    if (this.gesture && this.gesture.moved && (this.gesture.type === "joint" || this.gesture.type === "load")) this.store.cancelDrag();
    this.gesture = null;
    this.render();
  }

  /** Esc: drop a half-made link, a drag or a measurement. Returns true if something was cancelled. */
  cancel() {
    if (this.gesture) {
      this.cancelGesture();
      return true;
    }
    if (this.linkSource) {
      this.linkSource = null;
      this.render();
      return true;
    }
    if (this.measure) {
      this.measure = null;
      this.ctx.onMeasure?.(null);
      this.render();
      return true;
    }
    return false;
  }

  wheel(e) {
    e.preventDefault();
    const [sx, sy] = this.local(e);
    this.zoom(Math.exp(-e.deltaY * (e.deltaMode === 1 ? 0.05 : 0.0015)), sx, sy);
  }

  /** A dragged joint that is part of a multi-selection moves the other selected joints with it. */
  startGroupDrag(g) {
    const spec = this.store.spec;
    const others = this.store.selectedItems().filter((s) => s.kind === "joint" && s.index !== g.index);
    const j0 = spec.joints[g.index];
    g.group = others.map((s) => ({ index: s.index, dx: spec.joints[s.index].x - j0.x, dy: spec.joints[s.index].y - j0.y }));
  }

  // ---------------------------------------------------------------- measure tool

  measureClick(point) {
    if (!this.measure || this.measure.b) this.measure = { a: point, b: null };
    else this.measure.b = point;
    const scene = this.ctx.scene();
    this.ctx.onMeasure?.(this.measureInfo(scene.shown, scene.scale)); // the readout now, the drawing at the next frame
  }

  /**
   * The measurement between the two points, undeformed and (for points that are joints of the drawn
   * result) deformed: {a, b, und: {d, angle, dx, dy}, def: {...}|null, from, to (drawn screen points)}.
   * Geometry of given positions only: the deformed joint positions are the result's.
   */
  measureInfo(shown, scale = 1) {
    const m = this.measure;
    if (!m || !m.a) return null;
    const spec = this.store.spec;
    const pos = (p) => (p.joint && jointById(spec, p.joint) ? [jointById(spec, p.joint).x, jointById(spec, p.joint).y] : p.world);
    const rj = (p) => (shown && p.joint ? shown.result.joints.find((j) => j.id === p.joint) : null);
    const a = pos(m.a), b = m.b ? pos(m.b) : null;
    const out = { a: { ...m.a, world: a }, b: m.b ? { ...m.b, world: b } : null, und: null, def: null, current: Boolean(shown && shown.current) };
    if (!b) return out;
    const geo = (p, q) => {
      const dx = q[0] - p[0], dy = q[1] - p[1];
      return { d: Math.hypot(dx, dy), angle: (Math.atan2(dy, dx) * 180) / Math.PI, dx, dy };
    };
    out.und = geo(a, b);
    const ra = rj(m.a), rb = rj(m.b);
    if (shown && (ra || rb)) {
      // a point that is not a joint of the result (a grid point) does not move
      const da = ra ? [ra.x, ra.y] : a, db = rb ? [rb.x, rb.y] : b;
      out.def = geo(da, db);
      const drawn = (p, r) => (r ? [r.x - r.dx + scale * r.dx, r.y - r.dy + scale * r.dy] : p);
      out.defDrawn = [drawn(a, ra), drawn(b, rb)];
    }
    return out;
  }

  dragJoint(g, sp, e) {
    const id = this.store.spec.joints[g.index].id;
    const [x, y] = this.snap(sp, e, id).world;
    this.ctx.onCursor(x, y);
    const j = this.store.spec.joints[g.index];
    if (j.x === x && j.y === y) return; // snapped to where it is: nothing to re-solve or redraw
    this.store.preview((spec) => {
      spec.joints[g.index].x = x;
      spec.joints[g.index].y = y;
      for (const o of g.group || []) {
        spec.joints[o.index].x = tidy(x + o.dx);
        spec.joints[o.index].y = tidy(y + o.dy);
      }
    });
  }

  dragLoad(g, sp) {
    const spec = this.store.spec;
    const load = spec.loads[g.index];
    const joint = jointById(spec, load.joint);
    if (!joint) return;
    const c = this.view.toScreen(joint.x, joint.y);
    const perPx = g.fref / FORCE_PX;
    let fx = (sp[0] - c[0]) * perPx, fy = -(sp[1] - c[1]) * perPx;
    const digits = (v) => Number(v.toPrecision(3));
    const hasX = load.Fx != null, hasY = load.Fy != null;
    if (hasX && !hasY) fy = 0;
    if (hasY && !hasX) fx = 0;
    const nx = hasX || !hasY ? digits(fx) : undefined, ny = hasY || !hasX ? digits(fy) : undefined;
    if ((nx === undefined || nx === load.Fx) && (ny === undefined || ny === load.Fy)) return; // the same force
    this.store.preview(() => {
      if (nx !== undefined) load.Fx = nx;
      if (ny !== undefined) load.Fy = ny;
    });
  }

  /** Hit test used by the link tool on empty space: the snapped joint, or a new joint. */
  jointAt(snapped) {
    if (snapped.joint) return snapped.joint;
    return this.addJointAt(snapped.world);
  }

  addJointAt([x, y]) {
    let id = null;
    this.store.edit("add joint", (spec) => {
      id = nextId(spec, "J");
      spec.joints.push({ id, x, y, type: "clamped" });
      this.store.selection = { kind: "joint", index: spec.joints.length - 1 };
    });
    return id;
  }

  linkClick(jointId) {
    if (!jointId) return;
    if (!this.linkSource) {
      this.linkSource = jointId;
      this.store.select({ kind: "joint", index: this.store.spec.joints.findIndex((j) => j.id === jointId) });
      return;
    }
    if (jointId === this.linkSource) {
      this.linkSource = null;
      return;
    }
    const start = this.linkSource;
    const opts = this.ctx.tools.linkOptions();
    this.store.edit("add link", (spec) => {
      const link = { id: nextId(spec, "L"), start, end: jointId, ...opts };
      spec.links.push(link);
      this.store.selection = { kind: "link", index: spec.links.length - 1 };
    });
    this.linkSource = null;
  }

  applyGround(index) {
    const { kind, slider } = this.ctx.tools.groundOptions();
    this.store.edit("set support", (spec) => {
      const j = spec.joints[index];
      setSupport(j, kind, slider);
      if (kind === "slider") j.ground = { slider: [...slider] };
      this.store.selection = { kind: "joint", index };
    });
  }

  addLoad(jointId) {
    const values = this.ctx.tools.loadOptions();
    this.store.edit("add load", (spec) => {
      spec.loads.push({ joint: jointId, ...values });
      this.store.selection = { kind: "load", index: spec.loads.length - 1 };
    });
  }

  /** Screen position of a load's force handle (tests, keyboard nudges). */
  handlePosition(index) {
    const spec = this.store.spec;
    const ld = spec.loads[index];
    const j = ld && jointById(spec, ld.joint);
    return j ? forceTip(this.view, j, ld, forceRef(spec)) : null;
  }
}

const mid = (p, q) => [(p[0] + q[0]) / 2, (p[1] + q[1]) / 2];
const tidy = (v) => Number(v.toPrecision(12));

function roundTo(v, step) {
  const d = Math.max(0, -Math.floor(Math.log10(step)) + 2);
  return Number(v.toFixed(Math.min(d, 15)));
}

export function isTyping(e) {
  const t = e.target;
  return t && (t.tagName === "INPUT" || t.tagName === "TEXTAREA" || t.tagName === "SELECT" || t.isContentEditable);
}
