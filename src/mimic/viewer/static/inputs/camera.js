// Webcam input: a HUD button switches the webcam on and off; while it is on,
// small grey frames go to the server's wave-gesture detector
// (WaveGestureDetector: left / right commands).

const CAM_W = 80, CAM_H = 60, CAM_FPS = 15;

/** Add the "webcam gestures" button; `onFrame()` is called after each frame sent. */
export function attachCamera(api, onFrame = () => {}) {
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
      onFrame();
    }, 1000 / CAM_FPS);
  });
  return camButton;
}
