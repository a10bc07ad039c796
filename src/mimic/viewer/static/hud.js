// Heads-up display: label buttons (human titles; labels that cannot be asked for are greyed out with
// the reason as tooltip), a line saying which inputs steer this model, the figures (fps, buffer,
// requested -> reached, latency), the record button and errors.  On narrow screens it collapses
// into a bar across the top.  The fast-changing figures are not a live region; only changes of the
// request and its arrival are announced (#hud-announce).

const FIGURES = [
  ["fps", "fps (server / page)"], ["buffer", "buffer"], ["label", "label · cluster"],
  ["request", "requested → reached"], ["latency", "latency (reached)"], ["response", "response (replan)"],
  ["skipped", "skipped · collapsed"], ["rtt", "round trip"], ["input", "input"],
];
const NARROW = "(max-width: 640px)";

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
    this.announcer = root.querySelector("#hud-announce");
    this.helpBox = root.querySelector("#hud-help");
    this.now = root.querySelector("#hud-now");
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
    this.titles = {};
    this.requestedLabel = null;
    this.reachedLabel = null;
    this._announced = "";
    this.recordButton = root.querySelector("#record");
    this.isRecording = false;
    this.recordButton.addEventListener("click", () => {
      this.api.send("record", { action: this.isRecording ? "stop" : "start" });
    });
    this.toggle = root.querySelector("#hud-toggle");
    this.toggle.addEventListener("click", () => this.setCollapsed(!root.classList.contains("collapsed")));
    this.setCollapsed(window.matchMedia(NARROW).matches);
    this._errTimer = null;
  }

  setCollapsed(on) {
    this.root.classList.toggle("collapsed", on);
    this.toggle.setAttribute("aria-expanded", String(!on));
    this.toggle.textContent = on ? "☰" : "×";
    window.dispatchEvent(new Event("resize"));          // views refit to the space left
  }

  set(key, text) { if (this.dd[key]) this.dd[key].textContent = text; }

  title(label) { return label === null ? "free" : (this.titles[label] || label); }

  hello(m) {
    const inputs = m.inputs || {};
    this.labels = m.labels;
    this.titles = inputs.titles || {};
    this.root.querySelector("#hud-model").textContent = `${m.view} · ${m.fps} fps · ${m.labels.length} labels`;
    this.controls.textContent = "";
    const unavailable = inputs.unavailable || {}, partial = inputs.partial || {};
    for (const label of m.labels) {
      const i = m.requestable.indexOf(label);
      const key = i >= 0 && i < 9 ? `${i + 1} ` : "";
      const name = this.title(label);
      const why = unavailable[label];
      const b = makeButton(key + name, why ? `${name}: ${why}` :
        `request ${name}${key ? ` (key ${i + 1})` : ""}${partial[label] ? ` — ${partial[label]}` : ""}`);
      b.dataset.label = label;
      if (why) {
        b.disabled = true;
        b.setAttribute("aria-disabled", "true");
      } else {
        if (partial[label]) b.classList.add("partial");
        b.addEventListener("click", () => this.api.request(label, "button"));
      }
      this.controls.append(b);
      this.buttons.set(label, b);
    }
    if (m.requestable.length) {
      const b = makeButton("0 free", "clear the request (key 0 or Escape)");
      b.dataset.free = "1";
      b.addEventListener("click", () => this.api.request(null, "button"));
      this.controls.append(b);
    }
    this.help(m);
  }

  /** One line on what steers this model, from hello.inputs. */
  help(m) {
    const inputs = m.inputs || {};
    const parts = [];
    if (m.requestable.length) parts.push("keys 1–9 or the buttons request a label, 0 frees it");
    if (inputs.steering) parts.push("hold ←/→ or A/D (or a gamepad stick) to turn, ↑/↓ or W/S for speed");
    if (inputs.pointer === "sectors") parts.push("click or touch the picture: the direction from its centre is asked for");
    if (inputs.pointer === "scrub") {
      const s = inputs.scrub.map((l) => this.title(l));
      parts.push(`drag across the picture: ${s[0]} on the left … ${s[s.length - 1]} on the right`);
    }
    if (inputs.gesture) parts.push("or wave left / right at the webcam");
    if (m.audio) parts.push("the microphone or a WAV file drives the listener");
    this.helpBox.textContent = parts.length ? parts.join("; ") + "." : "";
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
    const name = m.label >= 0 ? this.title(this.labels[m.label]) : "–";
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
    const text = `${this.title(req)} → ${reached === null ? "…" : this.title(reached)}`;
    this.set("request", text);
    this.now.textContent = text;
    for (const [l, b] of this.buttons) b.classList.toggle("reached", l === reached && l === req);
  }

  _announce(text) {
    if (text !== this._announced) {
      this._announced = text;
      this.announcer.textContent = text;
    }
  }

  ack(m) {
    this.requested(m.label);
    this._announce(m.label === null ? "request cleared" : `requested ${this.title(m.label)}`);
  }

  reached(m) {
    this.reachedLabel = m.label;
    this._requestText(this.requestedLabel, m.label);
    this.set("latency", `${(m.latency_s * 1000).toFixed(0)} ms (${m.frames} frames)`);
    this._announce(`${this.title(m.label)} reached after ${m.latency_s.toFixed(1)} s`);
  }

  symbol(m) {
    const shown = m.label === null ? "" : " → " + this.title(m.label);
    this.set("input", `${m.kind} ${m.value}${shown}`);
  }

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
