// A shareable link holding the spec: "#spec=" + base64url of the spec's JSON, compressed with
// deflate-raw (CompressionStream) where the browser has it, else the plain JSON. Reading accepts both.

const PREFIX = "#spec=";

function toBase64url(bytes) {
  let bin = "";
  for (let i = 0; i < bytes.length; i += 0x8000) bin += String.fromCharCode(...bytes.subarray(i, i + 0x8000));
  return btoa(bin).replace(/\+/g, "-").replace(/\//g, "_").replace(/=+$/, "");
}

function fromBase64url(text) {
  const b64 = text.replace(/-/g, "+").replace(/_/g, "/");
  const bin = atob(b64 + "=".repeat((4 - (b64.length % 4)) % 4));
  const out = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
  return out;
}

async function pipe(bytes, stream) {
  const resp = new Response(new Blob([bytes]).stream().pipeThrough(stream));
  return new Uint8Array(await resp.arrayBuffer());
}

export function canCompress() {
  try {
    new CompressionStream("deflate-raw"); // eslint-disable-line no-new
    return true;
  } catch {
    return false;
  }
}

/** The hash ("#spec=...") of a spec. */
export async function specHash(spec) {
  const bytes = new TextEncoder().encode(JSON.stringify(spec));
  const data = canCompress() ? await pipe(bytes, new CompressionStream("deflate-raw")) : bytes;
  return PREFIX + toBase64url(data);
}

/** The spec in a location hash, null when the hash holds none; throws when it cannot be read. */
export async function specFromHash(hash) {
  if (!hash || !hash.startsWith(PREFIX)) return null;
  const bytes = fromBase64url(decodeURIComponent(hash.slice(PREFIX.length)));
  const text = new TextDecoder().decode(bytes);
  let spec = null;
  try {
    spec = JSON.parse(text); // plain base64url JSON
  } catch {
    if (typeof DecompressionStream === "undefined") throw new Error("this browser cannot decompress the link");
    spec = JSON.parse(new TextDecoder().decode(await pipe(bytes, new DecompressionStream("deflate-raw"))));
  }
  if (!spec || typeof spec !== "object" || !Array.isArray(spec.joints)) throw new Error("the link holds no cmech spec");
  return spec;
}

/** The full URL of this page showing `spec`. */
export async function shareURL(spec) {
  return `${location.origin}${location.pathname}${await specHash(spec)}`;
}
