// Audio input: the microphone (HUD button) or a WAV file (file picker) is
// captured at 16 kHz by an AudioWorklet (audio-capture.js) and streamed to the
// server as 16-bit PCM "audio" messages; the server turns it into MFCC classes.

const RATE = 16000, BLOCK = 640;   // 40 ms per audio message
const WORKLET_URL = new URL("./audio-capture.js", import.meta.url).href;

/**
 * Add the microphone button and the WAV file picker to the HUD.  Returns the
 * capture state: `chunks` (audio messages sent) and `source` ("microphone" or
 * "file", the source of the audio being sent).
 */
export function attachAudioInput(api) {
  const audio = { chunks: 0, source: "microphone" };

  // one 16 kHz context, a capture worklet, mic or file as source
  let actx = null, node = null, source = null, micStream = null;
  async function ensureContext() {
    if (actx) return;
    actx = new AudioContext({ sampleRate: RATE });
    await actx.audioWorklet.addModule(WORKLET_URL);
    node = new AudioWorkletNode(actx, "mimic-capture", { processorOptions: { block: BLOCK } });
    node.port.onmessage = (ev) => {
      if (api.sendBinary("audio", { rate: RATE, source: audio.source }, new Uint8Array(ev.data))) {
        audio.chunks += 1;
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
    if (audio.source === "microphone" && source) { stopSource(); return; }
    stopSource();
    try {
      await ensureContext();
      micStream = await navigator.mediaDevices.getUserMedia({ audio: { channelCount: 1, echoCancellation: false } });
    } catch (err) {
      api.hud.error(`microphone: ${err.message || err}`);
      return;
    }
    api.send("audio_reset", {});
    audio.source = "microphone";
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
      audio.source = "file";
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

  return audio;
}
