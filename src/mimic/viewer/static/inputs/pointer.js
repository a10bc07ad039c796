// Pointer input: mouse drag and touch on a canvas are sent to the server as
// pointer positions in frame pixels.  The server maps them to sector symbols
// with mimic.inputs.quantise.pointer_sector.

const MIN_INTERVAL_MS = 33;   // at most ~30 pointer messages per second while dragging

/**
 * Send pointer messages for `canvas`, whose drawing buffer is `width` x `height`
 * frame pixels (mouse drag, touch; hover too when a button is held).
 */
export function attachPointer(canvas, width, height, api) {
  let lastSent = 0;
  function pointer(ev) {
    if (ev.type === "pointermove" && ev.buttons === 0 && ev.pointerType !== "touch") return;
    const now = performance.now();
    if (ev.type === "pointermove" && now - lastSent < MIN_INTERVAL_MS) return;
    lastSent = now;
    const r = canvas.getBoundingClientRect();
    const x = ((ev.clientX - r.left) * width) / r.width;
    const y = ((ev.clientY - r.top) * height) / r.height;
    api.send("pointer", { x: x, y: y, width: width, height: height });
    ev.preventDefault();
  }
  canvas.addEventListener("pointerdown", pointer);
  canvas.addEventListener("pointermove", pointer);
}
