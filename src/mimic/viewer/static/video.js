// Video view: JPEG frames on a canvas.  Mouse and touch on the canvas are sent
// as pointer positions (the server maps them to sector symbols with
// mimic.quantise.pointer_sector); the webcam, when switched on, sends small
// grey frames to the server's wave-gesture detector (left / right commands).

const CAM_W = 80, CAM_H = 60, CAM_FPS = 15;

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
  let sector = null;
  let pending = null;
  let decoding = false;

  function fit() {
    const k = Math.max(1, Math.floor(Math.min(stage.clientWidth / setup.width, stage.clientHeight / setup.height)));
    canvas.style.width = `${setup.width * k}px`;
    canvas.style.height = `${setup.height * k}px`;
  }
  fit();
  window.addEventListener("resize", fit);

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
      ctx.lineTo(cx + r * Math.cos(t), cy + r * Math.sin(t));
      ctx.stroke();
    }
    if (sector !== null) {
      const t0 = (2 * Math.PI * sector) / n, t1 = (2 * Math.PI * (sector + 1)) / n;
      ctx.fillStyle = "rgba(80,150,255,0.18)";
      ctx.beginPath();
      ctx.moveTo(cx, cy);
      ctx.arc(cx, cy, r, t0, t1);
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
      view.drawn += 1;
    } catch (err) {
      console.error("frame decode:", err);
    }
    decoding = false;
    if (pending !== null) drawLatest();
  }

  // pointer → sector (mouse drag, touch; hover too when a button is held)
  let lastSent = 0;
  function pointer(ev) {
    if (ev.type === "pointermove" && ev.buttons === 0 && ev.pointerType !== "touch") return;
    const now = performance.now();
    if (ev.type === "pointermove" && now - lastSent < 33) return;
    lastSent = now;
    const r = canvas.getBoundingClientRect();
    const x = ((ev.clientX - r.left) * setup.width) / r.width;
    const y = ((ev.clientY - r.top) * setup.height) / r.height;
    api.send("pointer", { x: x, y: y, width: setup.width, height: setup.height });
    ev.preventDefault();
  }
  canvas.addEventListener("pointerdown", pointer);
  canvas.addEventListener("pointermove", pointer);

  // webcam → grey frames for the wave-gesture detector
  const camButton = api.hud.addButton("camera", "webcam gestures", "wave left or right in front of the webcam");
  let camTimer = null, camStream = null;
  camButton.addEventListener("click", async () => {
    if (camTimer !== null) {
      clearInterval(camTimer);
      camTimer = null;
      camStream.getTracks().forEach((t) => t.stop());
      camButton.classList.remove("on");
      return;
    }
    try {
      camStream = await navigator.mediaDevices.getUserMedia({ video: { width: 320, height: 240 }, audio: false });
    } catch (err) {
      api.hud.error(`webcam: ${err.message || err}`);
      return;
    }
    const video = document.createElement("video");
    video.muted = true;
    video.playsInline = true;
    video.srcObject = camStream;
    await video.play();
    const off = document.createElement("canvas");
    off.width = CAM_W;
    off.height = CAM_H;
    const octx = off.getContext("2d", { willReadFrequently: true });
    const grey = new Uint8Array(CAM_W * CAM_H);
    camButton.classList.add("on");
    camTimer = setInterval(() => {
      octx.drawImage(video, 0, 0, CAM_W, CAM_H);
      const px = octx.getImageData(0, 0, CAM_W, CAM_H).data;
      for (let i = 0, j = 0; i < grey.length; i++, j += 4) {
        grey[i] = (0.299 * px[j] + 0.587 * px[j + 1] + 0.114 * px[j + 2]) | 0;
      }
      api.sendBinary("camera", { width: CAM_W, height: CAM_H, t: performance.now() }, grey);
      view.cameraFrames += 1;
    }, 1000 / CAM_FPS);
  });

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
    },
  };
  return view;
}
