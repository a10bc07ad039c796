// AudioWorklet processor: collects the input's first channel into blocks of
// `block` samples (at the context's rate, 16 kHz) and posts them to the page
// as 16-bit PCM.  Loaded by microphone.js with audioWorklet.addModule.
class CaptureProcessor extends AudioWorkletProcessor {
  constructor(options) {
    super();
    this.block = (options.processorOptions && options.processorOptions.block) || 640;
    this.buf = new Int16Array(this.block);
    this.n = 0;
  }

  process(inputs) {
    const ch = inputs[0] && inputs[0][0];
    if (ch) {
      for (let i = 0; i < ch.length; i++) {
        const v = Math.max(-1, Math.min(1, ch[i]));
        this.buf[this.n++] = v < 0 ? v * 32768 : v * 32767;
        if (this.n === this.block) {
          this.port.postMessage(this.buf.slice(0).buffer);
          this.n = 0;
        }
      }
    }
    return true;
  }
}
registerProcessor("mimic-capture", CaptureProcessor);
