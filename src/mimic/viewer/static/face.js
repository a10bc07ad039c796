// Face view: the synthesized 2D landmark contour on a canvas.  The microphone
// (or a WAV file from the file picker) is captured at 16 kHz by an
// AudioWorklet and streamed to the server as 16-bit PCM; the server turns it
// into MFCC classes, which drive the listener.

const RATE = 16000, BLOCK = 640;   // 40 ms per audio message

export function createView(stage, hello, api) {
  const setup = hello.setup;
  const canvas = document.createElement("canvas");
  canvas.id = "face-canvas";
  canvas.className = "view2d";
  const W = 480, H = 480;
  canvas.width = W;
  canvas.height = H;
  function fit() {
    const k = Math.min(1.5, stage.clientWidth / W, stage.clientHeight / H);
    canvas.style.width = `${W * k}px`;
    canvas.style.height = `${H * k}px`;
  }
  window.addEventListener("resize", fit);
  const ctx = canvas.getContext("2d");
  stage.classList.add("beside-hud");
  stage.appendChild(canvas);
  fit();
  let box = null;   // [x0, y0, s]: fit of the first frame, kept fixed so motion is visible

  function fitBox(pts) {
    let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
    for (let i = 0; i < pts.length; i += 2) {
      if (!Number.isFinite(pts[i])) continue;
      x0 = Math.min(x0, pts[i]); x1 = Math.max(x1, pts[i]);
      y0 = Math.min(y0, pts[i + 1]); y1 = Math.max(y1, pts[i + 1]);
    }
    const s = 0.7 * Math.min(W / Math.max(x1 - x0, 1e-6), H / Math.max(y1 - y0, 1e-6));
    return [(x0 + x1) / 2, (y0 + y1) / 2, s];
  }

  function draw(pts) {
    if (box === null) box = fitBox(pts);
    const [cx, cy, s] = box;
    const X = (i) => W / 2 + (pts[2 * i] - cx) * s;
    const Y = (i) => H / 2 + (pts[2 * i + 1] - cy) * s;
    ctx.fillStyle = "#101218";
    ctx.fillRect(0, 0, W, H);
    ctx.strokeStyle = "#e8b04a";
    ctx.lineWidth = 2;
    ctx.beginPath();
    for (const [a, b] of setup.edges) {
      ctx.moveTo(X(a), Y(a));
      ctx.lineTo(X(b), Y(b));
    }
    ctx.stroke();
    ctx.fillStyle = "#6fa8ff";
    for (let i = 0; i < setup.n_points; i++) {
      ctx.fillRect(X(i) - 1.5, Y(i) - 1.5, 3, 3);
    }
    view.drawn += 1;
  }

  // ---- audio: one 16 kHz context, a capture worklet, mic or file as source
  let actx = null, node = null, source = null, micStream = null;
  async function ensureContext() {
    if (actx) return;
    actx = new AudioContext({ sampleRate: RATE });
    await actx.audioWorklet.addModule("/static/audio-capture.js");
    node = new AudioWorkletNode(actx, "mimic-capture", { processorOptions: { block: BLOCK } });
    node.port.onmessage = (ev) => {
      if (api.sendBinary("audio", { rate: RATE, source: view.audioSource }, new Uint8Array(ev.data))) {
        view.audioChunks += 1;
      }
    };
    const sink = actx.createGain();     // keeps the worklet pulled without echoing the mic
    sink.gain.value = 0;
    node.connect(sink).connect(actx.destination);
  }
  function stopSource() {
    if (source) { try { source.disconnect(); if (source.stop) source.stop(); } catch (e) { /* already stopped */ } }
    source = null;
    if (micStream) micStream.getTracks().forEach((t) => t.stop());
    micStream = null;
    micButton.classList.remove("on");
  }

  const micButton = api.hud.addButton("microphone", "microphone", "drive the listener with your voice");
  micButton.addEventListener("click", async () => {
    if (view.audioSource === "microphone" && source) { stopSource(); return; }
    stopSource();
    try {
      await ensureContext();
      micStream = await navigator.mediaDevices.getUserMedia({ audio: { channelCount: 1, echoCancellation: false } });
    } catch (err) {
      api.hud.error(`microphone: ${err.message || err}`);
      return;
    }
    api.send("audio_reset", {});
    view.audioSource = "microphone";
    source = actx.createMediaStreamSource(micStream);
    source.connect(node);
    micButton.classList.add("on");
    await actx.resume();
  });

  const file = document.createElement("input");
  file.type = "file";
  file.id = "wav-file";
  file.accept = ".wav,audio/wav,audio/*";
  file.title = "drive the listener from a WAV file";
  api.hud.addControl(file);
  file.addEventListener("change", async () => {
    if (!file.files.length) return;
    try {
      await ensureContext();
      const buf = await actx.decodeAudioData(await file.files[0].arrayBuffer());
      stopSource();
      api.send("audio_reset", {});
      view.audioSource = "file";
      source = actx.createBufferSource();
      source.buffer = buf;
      source.connect(node);
      source.connect(actx.destination);   // hear the file
      source.start();
      await actx.resume();
    } catch (err) {
      api.hud.error(`audio file: ${err.message || err}`);
    }
  });

  const view = {
    drawn: 0,
    audioChunks: 0,
    audioSource: "microphone",
    canvas,
    frame(m, payload) { draw(new Float32Array(payload)); },
  };
  return view;
}
