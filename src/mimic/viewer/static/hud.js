// Heads-up display: label buttons, figures (fps, buffer, requested -> reached,
// latency), record button, errors.

const FIGURES = [
  ["fps", "fps (server / page)"], ["buffer", "buffer"], ["label", "label · cluster"],
  ["request", "requested → reached"], ["latency", "latency (reached)"], ["response", "response (replan)"],
  ["skipped", "skipped · collapsed"], ["rtt", "round trip"], ["input", "input"],
];

function makeButton(text, title) {
  const b = document.createElement("button");
  b.type = "button";
  b.textContent = text;
  b.title = title;
  return b;
}

export class Hud {
  constructor(root, api) {
    this.root = root;
    this.api = api;
    this.controls = root.querySelector("#hud-controls");
    this.errorBox = root.querySelector("#hud-error");
    this.buttons = new Map();
    this.dd = {};
    const dl = root.querySelector("#hud-figures");
    for (const [key, title] of FIGURES) {
      const dt = document.createElement("dt");
      dt.textContent = title;
      const dd = document.createElement("dd");
      dd.id = `hud-${key}`;
      dd.textContent = "–";
      dl.append(dt, dd);
      this.dd[key] = dd;
    }
    this.frameTimes = [];
    this.labels = [];
    this.requestedLabel = null;
    this.reachedLabel = null;
    this.recordButton = root.querySelector("#record");
    this.isRecording = false;
    this.recordButton.addEventListener("click", () => {
      this.api.send("record", { action: this.isRecording ? "stop" : "start" });
    });
    this._errTimer = null;
  }

  set(key, text) { if (this.dd[key]) this.dd[key].textContent = text; }

  hello(m) {
    this.labels = m.labels;
    this.root.querySelector("#hud-model").textContent = `${m.view} · ${m.fps} fps · ${m.labels.length} labels`;
    this.controls.textContent = "";
    m.requestable.forEach((label, i) => {
      const b = makeButton(i < 9 ? `${i + 1} ${label}` : label,
                           i < 9 ? `request ${label} (key ${i + 1})` : `request ${label}`);
      b.dataset.label = label;
      b.addEventListener("click", () => this.api.request(label, "button"));
      this.controls.append(b);
      this.buttons.set(label, b);
    });
    if (m.requestable.length) {
      const b = makeButton("0 free", "clear the request (key 0)");
      b.addEventListener("click", () => this.api.request(null, "button"));
      this.controls.append(b);
    }
  }

  addControl(el) { this.root.querySelector("#hud-buttons").append(el); }

  /** A control button in the HUD (views use it for their input devices). */
  addButton(id, text, title) {
    const b = makeButton(text, title);
    b.id = id;
    this.addControl(b);
    return b;
  }

  frame(m) {
    const now = performance.now();
    this.frameTimes.push(now);
    while (this.frameTimes.length > 2 && now - this.frameTimes[0] > 2000) this.frameTimes.shift();
    const name = m.label >= 0 ? this.labels[m.label] : "–";
    this.set("label", `${name} · ${m.cluster}`);
  }

  pageFps() {
    const t = this.frameTimes;
    return t.length > 1 ? (t.length - 1) * 1000 / (t[t.length - 1] - t[0]) : 0;
  }

  status(s) {
    this.set("fps", `${s.fps.toFixed(1)} / ${this.pageFps().toFixed(1)}`);
    this.set("buffer", `${s.buffer_frames} frames (${(s.buffer_s * 1000).toFixed(0)} ms)`);
    this.set("latency", s.latency_s === null ? "–" : `${(s.latency_s * 1000).toFixed(0)} ms`);
    this.set("response", s.response_s === null ? "–" :
      `${(s.response_s * 1000).toFixed(0)} ms (${s.replan_ms === null ? "–" : s.replan_ms.toFixed(1)} ms)`);
    this.set("skipped", `${s.skipped} · ${s.collapsed}`);
    if (s.camera_frames || s.audio_frames) this.set("input", `camera ${s.camera_frames} · audio ${s.audio_frames}`);
    this.reachedLabel = s.reached;
    this._requestText(s.requested, s.reached);
  }

  requested(label) {
    this.requestedLabel = label;
    for (const [l, b] of this.buttons) b.classList.toggle("active", l === label);
    this._requestText(label, null);
  }

  _requestText(req, reached) {
    this.set("request", `${req === null ? "free" : req} → ${reached === null ? "…" : reached}`);
    for (const [l, b] of this.buttons) b.classList.toggle("reached", l === reached && l === req);
  }

  ack(m) { this.requested(m.label); }

  reached(m) {
    this.reachedLabel = m.label;
    this._requestText(this.requestedLabel, m.label);
    this.set("latency", `${(m.latency_s * 1000).toFixed(0)} ms (${m.frames} frames)`);
  }

  symbol(m) { this.set("input", `${m.kind} ${m.value}${m.label === null ? "" : " → " + m.label}`); }

  recording(m) {
    this.isRecording = m.state === "started";
    this.recordButton.classList.toggle("on", this.isRecording);
    this.recordButton.textContent = this.isRecording ? "■ stop & download" : "● record";
    if (m.state === "empty") this.error("nothing was recorded");
    if (m.state === "failed") this.error("the recording could not be rendered");
  }

  rtt(ms) { this.set("rtt", `${ms.toFixed(1)} ms`); }

  error(text) {
    this.errorBox.textContent = text;
    clearTimeout(this._errTimer);
    this._errTimer = setTimeout(() => { this.errorBox.textContent = ""; }, 6000);
  }
}
