// Talking to the cmech server: REST calls, the NDJSON sweep and simulation streams and the
// live websocket (client-side coalescing: at most one request in flight).
//
// Every request names this tab's session (X-Cmech-Session, ?session= on the websocket): the server
// keeps one 3D scene per session, so two tabs never see each other's results or sweep slider.

import { normalizeErrors } from "./spec.js";

const SESSION_KEY = "cmech-session";
const SESSION_RE = /^[0-9a-f]{32}$/;

function randomHex(bytes = 16) {
  const a = new Uint8Array(bytes);
  crypto.getRandomValues(a);
  return [...a].map((b) => b.toString(16).padStart(2, "0")).join("");
}

/** This tab's session id: random hex kept in sessionStorage (per tab; it survives a reload of the tab). */
function tabSession() {
  try {
    let id = sessionStorage.getItem(SESSION_KEY);
    if (!id || !SESSION_RE.test(id)) {
      id = randomHex();
      sessionStorage.setItem(SESSION_KEY, id);
    }
    return id;
  } catch {
    return randomHex(); // no storage (privacy mode): a session for this page's life
  }
}

let session = tabSession();

/** This tab's session id (what the server's per-session 3D scene is keyed by). */
export const sessionId = () => session;

// A duplicated tab (or one opened by window.open) starts with a copy of its opener's sessionStorage, so
// with the same id: ask the other tabs of this origin whether one already has it, and take a new one if so.
try {
  const me = randomHex(8);
  const channel = new BroadcastChannel(SESSION_KEY);
  channel.onmessage = (e) => {
    const d = e.data || {};
    if (d.hello === session && d.from !== me) channel.postMessage({ taken: session, to: d.from });
    else if (d.taken === session && d.to === me) {
      session = randomHex();
      try {
        sessionStorage.setItem(SESSION_KEY, session);
      } catch {
        /* kept in memory */
      }
    }
  };
  channel.postMessage({ hello: session, from: me });
} catch {
  /* no BroadcastChannel: duplicated tabs share a scene */
}

/** A 422 (or other) answer carrying field errors [{field, message}]. */
export class ApiError extends Error {
  constructor(status, errors) {
    super(errors.map((e) => (e.field ? `${e.field}: ${e.message}` : e.message)).join("; "));
    this.status = status;
    this.errors = errors;
  }
}

async function request(method, url, body, signal) {
  let resp;
  try {
    resp = await fetch(url, {
      method,
      headers: body === undefined ? { "X-Cmech-Session": session } : { "Content-Type": "application/json", "X-Cmech-Session": session },
      body: body === undefined ? undefined : JSON.stringify(body),
      signal,
    });
  } catch (err) {
    if (err.name === "AbortError") throw err;
    throw new ApiError(0, [{ field: "", message: `cannot reach the server (${err.message})` }]);
  }
  if (resp.ok) return resp;
  let detail = `${resp.status} ${resp.statusText}`;
  try {
    const data = await resp.json();
    detail = data.detail ?? data;
  } catch {
    /* keep the status text */
  }
  throw new ApiError(resp.status, normalizeErrors(detail));
}

const json = async (method, url, body) => (await request(method, url, body)).json();

export const api = {
  examples: () => json("GET", "/api/examples"),
  materials: () => json("GET", "/api/materials"),
  example: (name) => json("GET", `/api/examples/${encodeURIComponent(name)}`),
  schema: () => json("GET", "/api/schema"),
  solve: (spec) => json("POST", "/api/solve", spec),
  tables: (spec) => json("POST", "/api/tables", spec),
  viser: () => json("GET", "/api/viser"),

  /**
   * Run a sweep; onMessage receives each parsed NDJSON line ({type: frame|done|error}).
   * Resolves when the stream ends. Abort with the given AbortSignal.
   */
  async sweep(body, onMessage, signal) {
    const resp = await request("POST", "/api/sweep", body, signal);
    await readLines(resp, onMessage);
  },

  /**
   * Run a dynamic simulation (POST /api/simulate): onMessage receives each NDJSON line as it arrives
   * (a frame {t, joints, links, reactions, energy, ...}, then the summary {status, message, time, steps}).
   * A spec the server refuses throws an ApiError (422, field errors) before anything streams. Abort with
   * the signal: the server sees the client go and stops the work.
   */
  async simulate(spec, onMessage, signal, { timing = false } = {}) {
    // timing: each frame also carries computed_at (the server's clock when it was computed)
    const resp = await request("POST", timing ? "/api/simulate?timing=true" : "/api/simulate", spec, signal);
    await readLines(resp, onMessage);
  },

  /**
   * Run a design optimization (POST /api/optimize) of a spec with a design block: onMessage receives each
   * NDJSON line as it arrives ({type: "iteration", ...} per optimizer iteration, then {type: "result", ...} or
   * {type: "error", detail}). A spec the server refuses throws an ApiError (422, field errors) before anything
   * streams. onStart({timeLimit}) is called once the stream opens (timeLimit: the run's time limit in s, the
   * server's X-Cmech-Time-Limit header, or null). Abort with the signal: the server stops the work.
   */
  async optimize(spec, onMessage, signal, { onStart } = {}) {
    const resp = await request("POST", "/api/optimize", spec, signal);
    const limit = Number(resp.headers.get("X-Cmech-Time-Limit"));
    onStart?.({ timeLimit: Number.isFinite(limit) && limit > 0 ? limit : null });
    await readLines(resp, onMessage);
  },
};

/** Feed every complete line of an NDJSON response body to onMessage (parsed), as the bytes arrive. */
async function readLines(resp, onMessage) {
  const reader = resp.body.getReader();
  const decoder = new TextDecoder();
  let buffer = "";
  try {
    for (;;) {
      const { value, done } = await reader.read();
      if (value) buffer += decoder.decode(value, { stream: true });
      let nl;
      while ((nl = buffer.indexOf("\n")) >= 0) {
        const line = buffer.slice(0, nl).trim();
        buffer = buffer.slice(nl + 1);
        if (line) onMessage(JSON.parse(line));
      }
      if (done) break;
    }
  } finally {
    reader.releaseLock();
  }
  buffer += decoder.decode();
  if (buffer.trim()) onMessage(JSON.parse(buffer));
}

/**
 * Live solving over WS /api/live. Every edit is sent at once: the server works on one message at a
 * time and a newer one supersedes those still waiting there (they are never answered), so the
 * newest edit waits at most for the solve in progress, not for a client-side round trip. Answers
 * come in the order sent; an answer newer than the last one delivered is delivered (an older one
 * never is), and the ids sent before it are settled (superseded). At most MAX_IN_FLIGHT messages
 * are outstanding; beyond that the newest spec waits and goes when an answer comes.
 */
const MAX_IN_FLIGHT = 3;

export class LiveClient {
  constructor({ onResult, onError, onState }) {
    this.onResult = onResult;
    this.onError = onError;
    this.onState = onState || (() => {});
    this.ws = null;
    this.nextId = 1;
    this.inFlight = new Map(); // id -> {text, sentAt}, in the order sent
    this.pending = null; // spec text waiting to be sent
    this.lastSent = 0;
    this.lastDelivered = 0;
    this.stats = { sent: 0, received: 0, dropped: 0, superseded: 0, lastRoundTrip: null, roundTrips: [] };
    this.timer = null;
  }

  get connected() {
    return this.ws && this.ws.readyState === WebSocket.OPEN;
  }

  connect() {
    if (this.ws && this.ws.readyState <= WebSocket.OPEN) return;
    const proto = location.protocol === "https:" ? "wss" : "ws";
    const ws = new WebSocket(`${proto}://${location.host}/api/live?session=${encodeURIComponent(session)}`);
    this.ws = ws;
    this.onState("connecting");
    ws.onopen = () => {
      this.onState("open");
      this.flush();
    };
    ws.onclose = () => {
      if (this.ws !== ws) return;
      this.ws = null;
      const newest = [...this.inFlight.values()].pop();
      if (newest) this.pending = this.pending ?? newest.text;
      this.inFlight.clear();
      this.onState("closed");
      // a spec is still waiting: reconnect (the server may have restarted)
      if (this.pending !== null) setTimeout(() => this.pending !== null && !this.ws && this.connect(), 1000);
    };
    ws.onerror = () => this.onState("error");
    ws.onmessage = (ev) => this.receive(ev.data);
  }

  close() {
    const ws = this.ws;
    this.ws = null;
    this.inFlight.clear();
    this.pending = null;
    clearTimeout(this.timer);
    if (ws) ws.close();
    this.onState("closed");
  }

  /** Ask for a solve of this spec text (JSON). */
  request(specText) {
    this.pending = specText;
    if (!this.ws) this.connect();
    else this.flush();
  }

  get busy() {
    return Boolean(this.inFlight.size || this.pending);
  }

  flush() {
    if (this.pending === null || !this.connected || this.inFlight.size >= MAX_IN_FLIGHT) return;
    const text = this.pending;
    this.pending = null;
    const id = this.nextId++;
    this.inFlight.set(id, { text, sentAt: performance.now() });
    this.lastSent = id;
    this.stats.sent++;
    this.ws.send(`{"id":${id},"spec":${text}}`);
    // never wait forever for an answer (the connection may hang)
    clearTimeout(this.timer);
    this.timer = setTimeout(() => this.giveUp(), 15000);
  }

  giveUp() {
    if (!this.inFlight.size) return;
    this.stats.dropped += this.inFlight.size;
    this.inFlight.clear();
    this.flush();
  }

  receive(data) {
    let msg;
    try {
      msg = JSON.parse(data);
    } catch {
      return;
    }
    const flight = this.inFlight.get(msg.id);
    if (!flight) {
      this.stats.dropped++;
      return; // not ours, or already settled: never drawn
    }
    // answers come in the order sent: the ones sent before this were superseded on the server
    for (const id of [...this.inFlight.keys()]) {
      if (id > msg.id) break;
      if (id < msg.id) this.stats.superseded++;
      this.inFlight.delete(id);
    }
    if (!this.inFlight.size) clearTimeout(this.timer);
    this.stats.received++;
    this.stats.lastRoundTrip = performance.now() - flight.sentAt;
    this.stats.roundTrips.push(this.stats.lastRoundTrip);
    if (this.stats.roundTrips.length > 200) this.stats.roundTrips.shift();
    if (msg.id > this.lastDelivered) {
      this.lastDelivered = msg.id;
      if (msg.error) this.onError(normalizeErrors(msg.error), flight.text);
      else if (msg.result) this.onResult(msg.result, flight.text);
    }
    this.flush();
  }
}
