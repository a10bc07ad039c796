// Audio input: the microphone (HUD button) or a WAV file (file picker) is
// captured at 16 kHz by an AudioWorklet (audio-capture.js) and streamed to the
// server as 16-bit PCM "audio" messages; the server turns it into MFCC classes.

const RATE = 16000, BLOCK = 640;   // 40 ms per audio message
const WORKLET_URL = new URL("./audio-capture.js", import.meta.url).href;

/**
 * Add the microphone button and the WAV file picker to the HUD.  Returns the
 * capture state: `chunks` (audio messages sent), `source` ("microphone" or
 * "file", the source of the audio being sent), `endings` (WAV files that played
 * to their end: each one clears the request, so the listener goes back to free).
 */
export function attachAudioInput(api) {
  const audio = { chunks: 0, source: "microphone", ended: false, endings: 0 };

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

  // the file picker: the native input (keyboard and screen-reader friendly) inside a label styled as a button
  const picker = document.createElement("label");
  picker.className = "file-button";
  picker.title = "drive the listener from a WAV file";
  const pickerText = document.createElement("span");
  pickerText.textContent = "▶ WAV file…";
  const file = document.createElement("input");
  file.type = "file";
  file.id = "wav-file";
  file.accept = ".wav,audio/wav,audio/*";
  file.setAttribute("aria-label", "drive the listener from a WAV file");
  picker.append(pickerText, file);
  api.hud.addControl(picker);
  file.addEventListener("change", async () => {
    if (!file.files.length) return;
    try {
      await ensureContext();
      const buf = await actx.decodeAudioData(await file.files[0].arrayBuffer());
      stopSource();
      api.send("audio_reset", {});
      audio.source = "file";
      audio.ended = false;
      pickerText.textContent = `▶ ${file.files[0].name}`;
      const src = actx.createBufferSource();
      source = src;
      src.buffer = buf;
      src.connect(node);
      src.connect(actx.destination);   // hear the file
      // when the file ends, its last audio class must not stay requested: back to free
      src.onended = () => {
        if (source !== src) return;        // replaced by another file or the microphone
        source = null;
        audio.ended = true;
        audio.endings += 1;
        pickerText.textContent = "▶ WAV file…";
        api.send("audio_reset", {});
        api.request(null, "audio");
      };
      src.start();
      await actx.resume();
    } catch (err) {
      api.hud.error(`audio file: ${err.message || err}`);
    }
  });

  return audio;
}
