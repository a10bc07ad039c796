// Video view: JPEG frames on a canvas, with the sector boundaries and the
// current sector drawn over them.  Its inputs live in ../inputs/: mouse and
// touch on the canvas (pointer.js) and the webcam's wave gestures (camera.js).

import { attachPointer } from "../inputs/pointer.js";
import { attachCamera } from "../inputs/camera.js";

export function createView(stage, hello, api) {
  const setup = hello.setup;
  const canvas = document.createElement("canvas");
  canvas.id = "video-canvas";
  canvas.className = "view2d";
  canvas.width = setup.width;
  canvas.height = setup.height;
  const ctx = canvas.getContext("2d");
  stage.classList.add("beside-hud");
  stage.appendChild(canvas);
  let sector = null, scrub = null;
  let pending = null;
  let decoding = false;

  function fit() {
    const k = Math.max(1, Math.floor(Math.min(stage.clientWidth / setup.width, stage.clientHeight / setup.height)));
    canvas.style.width = `${setup.width * k}px`;
    canvas.style.height = `${setup.height * k}px`;
  }
  fit();
  window.addEventListener("resize", fit);

  // Sector convention (home: mimic.inputs.quantise, pointer_sector / brightness_sector):
  // the angle is counted counter-clockwise AS SEEN ON SCREEN from 3 o'clock,
  // angle = atan2(-(y - cy), x - cx) mod 2π with centre ((W-1)/2, (H-1)/2), and
  // sector k covers [2πk/N, 2π(k+1)/N).  The canvas has y down and measures
  // angles clockwise on screen, so a screen angle t is the canvas angle -t:
  // the point at screen angle t is (cx + r cos t, cy - r sin t).
  // scrub models: the ordered states along the bottom edge, the current one highlighted
  function drawScrub() {
    const labels = (hello.inputs || {}).scrub || [];
    if (!labels.length) return;
    const n = labels.length, w = setup.width / n, h = Math.max(3, Math.round(setup.height * 0.04));
    ctx.save();
    for (let k = 0; k < n; k++) {
      ctx.fillStyle = k === scrub ? "rgba(80,150,255,0.85)" : "rgba(255,255,255,0.28)";
      ctx.fillRect(k * w + 1, setup.height - h, w - 2, h);
    }
    ctx.restore();
  }

  function drawSectors() {
    const n = hello.sectors;
    if (!n) return;
    const cx = (setup.width - 1) / 2, cy = (setup.height - 1) / 2, r = Math.hypot(setup.width, setup.height);
    ctx.save();
    ctx.strokeStyle = "rgba(255,255,255,0.25)";
    ctx.lineWidth = 1;
    for (let k = 0; k < n; k++) {
      const t = (2 * Math.PI * k) / n;
      ctx.beginPath();
      ctx.moveTo(cx, cy);
      ctx.lineTo(cx + r * Math.cos(t), cy - r * Math.sin(t));
      ctx.stroke();
    }
    if (sector !== null) {
      const t0 = (2 * Math.PI * sector) / n, t1 = (2 * Math.PI * (sector + 1)) / n;
      ctx.fillStyle = "rgba(80,150,255,0.18)";
      ctx.beginPath();
      ctx.moveTo(cx, cy);
      ctx.arc(cx, cy, r, -t0, -t1, true);   // screen angles t0 → t1, counter-clockwise on screen
      ctx.closePath();
      ctx.fill();
    }
    ctx.restore();
  }

  async function drawLatest() {
    if (decoding || pending === null) return;
    decoding = true;
    const payload = pending;
    pending = null;
    try {
      const bmp = await createImageBitmap(new Blob([payload], { type: "image/jpeg" }));
      ctx.drawImage(bmp, 0, 0, setup.width, setup.height);
      bmp.close();
      drawSectors();
      drawScrub();
      view.drawn += 1;
    } catch (err) {
      console.error("frame decode:", err);
    }
    decoding = false;
    if (pending !== null) drawLatest();
  }

  // pointer → sector or scrub state (the server computes the symbol), where the model has either
  const inputs = hello.inputs || {};
  if (inputs.pointer) attachPointer(canvas, setup.width, setup.height, api);
  // webcam → grey frames for the wave-gesture detector, only where left / right can be requested
  if (inputs.gesture) attachCamera(api, () => { view.cameraFrames += 1; });

  const view = {
    drawn: 0,
    cameraFrames: 0,
    canvas,
    frame(m, payload) {
      pending = payload;
      drawLatest();
    },
    symbol(m) {
      if (m.kind === "sector") sector = m.value;
      if (m.kind === "scrub") scrub = m.value;
    },
  };
  return view;
}
