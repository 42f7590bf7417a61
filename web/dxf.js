// DXF export of the mechanism's outline for cutting: every link's centre line from the result
// (undeformed and deformed samples, as the server returned them), offset by ± half the section's
// thickness h when the link has a rectangle section (b × h) into a closed outline, otherwise the
// centre line alone; LWPOLYLINE entities on the layers UNDEFORMED and DEFORMED of an ASCII DXF
// R2000 (AC1015) file. Offsetting a polyline is drawing geometry, no mechanics.

// $INSUNITS codes of the spec's length units
const INSUNITS = { m: 6, cm: 5, mm: 4, um: 13, in: 1 };

/** The polyline offset by d along its left normal (vertex normals averaged, miters limited). */
export function offsetPolyline(pts, d) {
  const n = pts.length;
  const out = [];
  const segNormal = (a, b) => {
    const dx = b[0] - a[0], dy = b[1] - a[1], len = Math.hypot(dx, dy);
    return len > 0 ? [-dy / len, dx / len] : null;
  };
  let last = [0, 1];
  for (let i = 0; i < n; i++) {
    const before = i > 0 ? segNormal(pts[i - 1], pts[i]) : null;
    const after = i < n - 1 ? segNormal(pts[i], pts[i + 1]) : null;
    let nx, ny, scale = 1;
    if (before && after) {
      nx = before[0] + after[0];
      ny = before[1] + after[1];
      const len = Math.hypot(nx, ny);
      if (len < 1e-9) [nx, ny] = after;
      else {
        [nx, ny] = [nx / len, ny / len];
        // miter: keep the offset lines at distance d from both segments (limited at sharp corners)
        const cos = nx * after[0] + ny * after[1];
        scale = Math.min(1 / Math.max(cos, 1e-9), 4);
      }
    } else [nx, ny] = before || after || last;
    last = [nx, ny];
    out.push([pts[i][0] + d * scale * nx, pts[i][1] + d * scale * ny]);
  }
  return out;
}

/** Rectangle-section thickness of a spec link, or null (centre line only). */
export function thicknessOf(link) {
  const s = link && link.section;
  return s && s.h != null && s.b != null && s.h > 0 ? s.h : null;
}

/** The outline polylines [{layer, closed, points}] of a result with its spec. */
export function outlines(spec, result) {
  const byId = new Map((spec.links || []).map((l) => [l.id, l]));
  const out = [];
  for (const l of result.links) {
    const h = thicknessOf(byId.get(l.id));
    const lines = [
      ["UNDEFORMED", l.undeformed.x.map((x, k) => [x, l.undeformed.y[k]])],
      ["DEFORMED", l.samples.x.map((x, k) => [x, l.samples.y[k]])],
    ];
    for (const [layer, pts] of lines) {
      const clean = pts.filter((p, k) => k === 0 || p[0] !== pts[k - 1][0] || p[1] !== pts[k - 1][1]);
      if (clean.length < 2) continue;
      if (h == null) out.push({ layer, closed: false, points: clean, link: l.id });
      else {
        const left = offsetPolyline(clean, h / 2), right = offsetPolyline(clean, -h / 2);
        out.push({ layer, closed: true, points: [...left, ...right.reverse()], link: l.id });
      }
    }
  }
  return out;
}

/** ASCII DXF text (group code / value pairs, CRLF) of the outlines. */
export function dxfText(spec, result) {
  const polys = outlines(spec, result);
  const lines = [];
  const g = (code, value) => lines.push(String(code), String(value));
  const num = (v) => (Number.isFinite(v) ? Number(v.toPrecision(12)).toString() : "0");
  let handle = 0x100;
  const next = () => (handle++).toString(16).toUpperCase();
  const H = { blockRecordTable: "1", layerTable: "2", styleTable: "3", ltypeTable: "5", viewTable: "6", ucsTable: "7",
    vportTable: "8", appidTable: "9", dimstyleTable: "A", rootDict: "C", groupDict: "D", modelSpace: "1F", paperSpace: "1E",
    modelBlock: "20", modelEnd: "21", paperBlock: "1C", paperEnd: "1D" };
  const xs = polys.flatMap((p) => p.points.map((q) => q[0])), ys = polys.flatMap((p) => p.points.map((q) => q[1]));
  const [x0, x1, y0, y1] = xs.length ? [Math.min(...xs), Math.max(...xs), Math.min(...ys), Math.max(...ys)] : [0, 1, 0, 1];
  const units = spec.units?.length ?? "m";

  const table = (name, h, count, extra = () => {}) => {
    g(0, "TABLE"); g(2, name); g(5, h); g(330, 0); g(100, "AcDbSymbolTable"); g(70, count);
    extra();
  };
  const record = (type, owner, sub, name) => {
    g(0, type); g(5, next()); g(330, owner); g(100, "AcDbSymbolTableRecord"); g(100, sub); g(2, name); g(70, 0);
  };

  // HEADER
  g(0, "SECTION"); g(2, "HEADER");
  g(9, "$ACADVER"); g(1, "AC1015");
  g(9, "$INSUNITS"); g(70, INSUNITS[units] ?? 0);
  g(9, "$MEASUREMENT"); g(70, units === "in" ? 0 : 1);
  g(9, "$EXTMIN"); g(10, num(x0)); g(20, num(y0)); g(30, 0);
  g(9, "$EXTMAX"); g(10, num(x1)); g(20, num(y1)); g(30, 0);
  const seedAt = lines.length;
  g(9, "$HANDSEED"); g(5, "FFFF"); // replaced below by the next free handle
  g(0, "ENDSEC");
  g(0, "SECTION"); g(2, "CLASSES"); g(0, "ENDSEC");

  // TABLES
  g(0, "SECTION"); g(2, "TABLES");
  table("VPORT", H.vportTable, 1);
  record("VPORT", H.vportTable, "AcDbViewportTableRecord", "*ACTIVE");
  g(10, 0); g(20, 0); g(11, 1); g(21, 1);
  g(12, num((x0 + x1) / 2)); g(22, num((y0 + y1) / 2));
  g(40, num(Math.max(y1 - y0, (x1 - x0) / 1.5, 1e-9) * 1.1)); g(41, 1.5);
  g(0, "ENDTAB");
  table("LTYPE", H.ltypeTable, 3);
  for (const [name, text] of [["ByBlock", ""], ["ByLayer", ""], ["Continuous", "Solid line"]]) {
    record("LTYPE", H.ltypeTable, "AcDbLinetypeTableRecord", name);
    g(3, text); g(72, 65); g(73, 0); g(40, 0);
  }
  g(0, "ENDTAB");
  table("LAYER", H.layerTable, 3);
  for (const [name, color] of [["0", 7], ["UNDEFORMED", 8], ["DEFORMED", 1]]) {
    record("LAYER", H.layerTable, "AcDbLayerTableRecord", name);
    g(62, color); g(6, "Continuous"); g(370, -3); g(390, 0);
  }
  g(0, "ENDTAB");
  table("STYLE", H.styleTable, 1);
  record("STYLE", H.styleTable, "AcDbTextStyleTableRecord", "Standard");
  g(40, 0); g(41, 1); g(50, 0); g(71, 0); g(42, 2.5); g(3, "txt"); g(4, "");
  g(0, "ENDTAB");
  table("VIEW", H.viewTable, 0); g(0, "ENDTAB");
  table("UCS", H.ucsTable, 0); g(0, "ENDTAB");
  table("APPID", H.appidTable, 1);
  record("APPID", H.appidTable, "AcDbRegAppTableRecord", "ACAD");
  g(0, "ENDTAB");
  table("DIMSTYLE", H.dimstyleTable, 1, () => g(100, "AcDbDimStyleTable"));
  g(0, "DIMSTYLE"); g(105, next()); g(330, H.dimstyleTable); g(100, "AcDbSymbolTableRecord"); g(100, "AcDbDimStyleTableRecord");
  g(2, "Standard"); g(70, 0);
  g(0, "ENDTAB");
  table("BLOCK_RECORD", H.blockRecordTable, 2);
  for (const [h, name] of [[H.modelSpace, "*Model_Space"], [H.paperSpace, "*Paper_Space"]]) {
    g(0, "BLOCK_RECORD"); g(5, h); g(330, H.blockRecordTable); g(100, "AcDbSymbolTableRecord"); g(100, "AcDbBlockTableRecord");
    g(2, name);
  }
  g(0, "ENDTAB");
  g(0, "ENDSEC");

  // BLOCKS
  g(0, "SECTION"); g(2, "BLOCKS");
  for (const [bh, eh, owner, name] of [[H.modelBlock, H.modelEnd, H.modelSpace, "*Model_Space"], [H.paperBlock, H.paperEnd, H.paperSpace, "*Paper_Space"]]) {
    g(0, "BLOCK"); g(5, bh); g(330, owner); g(100, "AcDbEntity"); g(8, "0"); g(100, "AcDbBlockBegin");
    g(2, name); g(70, 0); g(10, 0); g(20, 0); g(30, 0); g(3, name); g(1, "");
    g(0, "ENDBLK"); g(5, eh); g(330, owner); g(100, "AcDbEntity"); g(8, "0"); g(100, "AcDbBlockEnd");
  }
  g(0, "ENDSEC");

  // ENTITIES
  g(0, "SECTION"); g(2, "ENTITIES");
  for (const p of polys) {
    g(0, "LWPOLYLINE"); g(5, next()); g(330, H.modelSpace); g(100, "AcDbEntity"); g(8, p.layer);
    g(100, "AcDbPolyline"); g(90, p.points.length); g(70, p.closed ? 1 : 0); g(43, 0);
    for (const [x, y] of p.points) {
      g(10, num(x)); g(20, num(y));
    }
  }
  g(0, "ENDSEC");

  // OBJECTS: the root dictionary and its group dictionary
  g(0, "SECTION"); g(2, "OBJECTS");
  g(0, "DICTIONARY"); g(5, H.rootDict); g(330, 0); g(100, "AcDbDictionary"); g(281, 1); g(3, "ACAD_GROUP"); g(350, H.groupDict);
  g(0, "DICTIONARY"); g(5, H.groupDict); g(330, H.rootDict); g(100, "AcDbDictionary"); g(281, 1);
  g(0, "ENDSEC");
  g(0, "EOF");
  lines[seedAt + 3] = next();
  return `${lines.join("\r\n")}\r\n`;
}
