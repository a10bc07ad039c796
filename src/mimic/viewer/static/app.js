// MIMiC viewer: connects to the server, dispatches messages to the view of
// the model's format (views/mocap.js, views/video.js, views/face.js) and to
// the HUD (hud.js).  The views attach their input devices from inputs/.
// Observable state for tests and curious users: window.mimic.state.

import { loadProtocol } from "./protocol.js";
import { Hud } from "./hud.js";

const state = {
  connected: false, hello: null, frames: 0, lastFrame: null, status: null,
  requested: null, reached: null, lastReached: null, acks: 0, errors: [], symbols: [],
  recording: null, pongs: 0, rttMs: null, protocolErrors: [],
};
window.mimic = { state };

const handlers = {};
function on(type, fn) { handlers[type] = fn; }

async function main() {
  const proto = await loadProtocol();
  const stage = document.getElementById("stage");
  const qs = new URLSearchParams(location.search);
  const wsUrl = `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws` +
    (qs.has("seed") ? `?seed=${encodeURIComponent(qs.get("seed"))}` : "");
  const ws = new WebSocket(wsUrl);
  ws.binaryType = "arraybuffer";
  let view = null;

  const api = {
    state,
    send(type, fields) {
      if (ws.readyState !== WebSocket.OPEN) return false;
      ws.send(proto.encode(type, fields));
      return true;
    },
    sendBinary(type, fields, payload) {
      if (ws.readyState !== WebSocket.OPEN) return false;
      ws.send(proto.encodeBinary(type, fields, payload));
      return true;
    },
    request(label, source) {
      state.requested = label;
      hud.requested(label);
      return api.send("command", { label: label, source: source });
    },
  };
  const hud = new Hud(document.getElementById("hud"), api);
  api.hud = hud;

  on("hello", async (m) => {
    state.hello = m;
    hud.hello(m);
    const mod = await import(`./views/${m.view}.js`);
    view = mod.createView(stage, m, api);
    state.view = m.view;
    window.mimic.view = view;
  });
  on("frame", (m, payload) => {
    state.frames += 1;
    state.lastFrame = m;
    if (view) view.frame(m, payload);
    hud.frame(m);
  });
  on("status", (m) => { state.status = m; hud.status(m); });
  on("ack", (m) => { state.acks += 1; hud.ack(m); });
  on("reached", (m) => { state.reached = m.label; state.lastReached = m; hud.reached(m); });
  on("symbol", (m) => {
    state.symbols.push(m);
    if (state.symbols.length > 200) state.symbols.shift();
    if (m.label !== null) { state.requested = m.label; hud.requested(m.label); }
    if (view && view.symbol) view.symbol(m);
    hud.symbol(m);
  });
  on("recording", (m) => {
    state.recording = m;
    hud.recording(m);
    if (m.state === "stopped" && m.url) {
      const a = document.createElement("a");
      a.href = m.url;
      a.download = m.filename;
      document.body.appendChild(a);
      a.click();
      a.remove();
    }
  });
  on("error", (m) => { state.errors.push(m); hud.error(`${m.code}: ${m.message}`); });
  on("pong", (m) => { state.pongs += 1; state.rttMs = performance.now() - m.t; hud.rtt(state.rttMs); });

  ws.onopen = () => { state.connected = true; };
  ws.onclose = () => { state.connected = false; hud.error("disconnected from the server"); };
  ws.onmessage = (ev) => {
    let decoded;
    try {
      decoded = proto.decode(ev.data);
    } catch (err) {
      state.protocolErrors.push(String(err));
      console.error("protocol:", err);
      return;
    }
    const fn = handlers[decoded.msg.type];
    if (fn) fn(decoded.msg, decoded.payload);
  };
  setInterval(() => api.send("ping", { t: performance.now() }), 2000);

  document.addEventListener("keydown", (ev) => {
    if (!state.hello || ev.target instanceof HTMLInputElement || ev.ctrlKey || ev.metaKey || ev.altKey) return;
    const k = ev.key;
    if (k >= "1" && k <= "9") {
      const label = state.hello.requestable[Number(k) - 1];
      if (label !== undefined) api.request(label, "key");
    } else if (k === "0" || k === "Escape") {
      api.request(null, "key");
    }
  });
}

main().catch((err) => {
  console.error(err);
  const e = document.getElementById("hud-error");
  if (e) e.textContent = String(err);
});
