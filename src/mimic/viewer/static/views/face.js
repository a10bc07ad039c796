// Face view: the synthesized 2D landmark contour on a canvas.  Its input, the
// microphone or a WAV file (../inputs/microphone.js), is streamed to the
// server as 16 kHz PCM; the server turns it into MFCC classes, which drive
// the listener.

import { attachAudioInput } from "../inputs/microphone.js";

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

  // microphone / WAV file → 16 kHz PCM for the server's MFCC classes
  const audio = attachAudioInput(api);

  const view = {
    drawn: 0,
    get audioChunks() { return audio.chunks; },
    get audioSource() { return audio.source; },
    get audioEndings() { return audio.endings; },
    canvas,
    frame(m, payload) { draw(new Float32Array(payload)); },
  };
  return view;
}
