// Files: save/load the spec as JSON, export the result as CSV, the drawing as SVG and PNG.

import { download } from "./util.js";
import { resultCSV } from "./results.js";
import { dxfText } from "./dxf.js";

const safeName = (name) => String(name || "mechanism").replace(/[^A-Za-z0-9_.-]+/g, "_");

export function saveSpec(spec) {
  download(`${safeName(spec.name)}.json`, `${JSON.stringify(spec, null, 2)}\n`, "application/json");
}

/** Read a spec from a File; resolves to the parsed object, rejects with a readable message. */
export async function readSpecFile(file) {
  const text = await file.text();
  let data;
  try {
    data = JSON.parse(text);
  } catch (err) {
    throw new Error(`${file.name} is not valid JSON: ${err.message}`);
  }
  if (!data || typeof data !== "object" || !Array.isArray(data.joints)) {
    throw new Error(`${file.name} is not a cmech spec (it needs "joints", "links" and "loads")`);
  }
  return data;
}

export function exportCSV(result, spec) {
  download(`${safeName(spec.name)}-result.csv`, resultCSV(result), "text/csv");
}

/** Standalone SVG text of the canvas (its <style> is embedded). */
export function svgText(svg) {
  const copy = svg.cloneNode(true);
  copy.setAttribute("xmlns", "http://www.w3.org/2000/svg");
  copy.querySelectorAll(".link-hit, .handle, .cursor-mark, .rubber").forEach((el) => el.remove());
  return `<?xml version="1.0" encoding="UTF-8"?>\n${new XMLSerializer().serializeToString(copy)}`;
}

export function exportSVG(svg, spec) {
  download(`${safeName(spec.name)}.svg`, svgText(svg), "image/svg+xml");
}

/** Render the SVG into a PNG blob (2x for sharpness). */
export function pngBlob(svg, scale = 2) {
  const text = svgText(svg);
  const w = Number(svg.getAttribute("width")), hgt = Number(svg.getAttribute("height"));
  return new Promise((resolve, reject) => {
    const img = new Image();
    img.onload = () => {
      const canvas = document.createElement("canvas");
      canvas.width = w * scale;
      canvas.height = hgt * scale;
      const g = canvas.getContext("2d");
      g.fillStyle = "#fff";
      g.fillRect(0, 0, canvas.width, canvas.height);
      g.drawImage(img, 0, 0, canvas.width, canvas.height);
      canvas.toBlob((blob) => (blob ? resolve(blob) : reject(new Error("PNG encoding failed"))), "image/png");
    };
    img.onerror = () => reject(new Error("could not render the SVG"));
    img.src = `data:image/svg+xml;charset=utf-8,${encodeURIComponent(text)}`;
  });
}

export async function exportPNG(svg, spec) {
  download(`${safeName(spec.name)}.png`, await pngBlob(svg));
}

/** The undeformed and deformed outline (with the section thickness) as DXF, for cutting. */
export function exportDXF(result, spec) {
  download(`${safeName(spec.name)}.dxf`, dxfText(spec, result), "application/dxf");
}
