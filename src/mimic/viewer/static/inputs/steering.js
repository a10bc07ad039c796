// Steering by direction for motion capture fitted with --auto-labels heading:N / speed:N
// (mimic.inputs.steering): arrow keys and WASD, or a gamepad stick (Gamepad API), pick the label of
// a turn class and a speed class.  hello.inputs.steering.labels lists the usable labels with their
// signed turn level (+ = left, 0 = straight) and speed rank (0 slowest); the page asks for the one
// nearest to what is held.  Releasing the turn keys asks for straight (turn 0) again.

const DEADZONE = 0.35;      // gamepad stick travel that counts as "held"
const KEYS = {
  ArrowLeft: ["turn", 1], KeyA: ["turn", 1], ArrowRight: ["turn", -1], KeyD: ["turn", -1],
  ArrowUp: ["speed", 1], KeyW: ["speed", 1], ArrowDown: ["speed", -1], KeyS: ["speed", -1],
};

/** The usable label nearest to a turn level and speed rank (either may be null: "don't care"). */
export function nearestLabel(entries, turn, speed) {
  let best = null, bestCost = Infinity;
  for (const e of entries) {
    let cost = 0;
    if (turn !== null) {
      if (e.turn === null) cost += 50;
      else cost += (Math.sign(e.turn) !== Math.sign(turn) ? 100 : 0) + 10 * Math.abs(e.turn - turn);
    }
    if (speed !== null) cost += e.speed === null ? 5 : Math.abs(e.speed - speed);
    if (cost < bestCost) { bestCost = cost; best = e.label; }
  }
  return best;
}

export function attachSteering(api, hello) {
  const entries = hello.inputs.steering.labels;
  const turns = entries.map((e) => e.turn).filter((t) => t !== null);
  const speeds = [...new Set(entries.map((e) => e.speed).filter((s) => s !== null))].sort((a, b) => a - b);
  const maxTurn = turns.length ? Math.max(...turns.map(Math.abs)) : 0;
  const state = { turn: turns.length ? 0 : null, speedIndex: speeds.length ? Math.floor((speeds.length - 1) / 2) : -1,
                  held: new Set(), label: null, pad: null };

  function speed() { return state.speedIndex >= 0 ? speeds[state.speedIndex] : null; }

  function apply(source) {
    const label = nearestLabel(entries, state.turn, speed());
    if (label !== null && label !== state.label) {
      state.label = label;
      api.request(label, source);
    }
  }

  function keyTurn() {
    let t = 0;
    for (const code of state.held) if (KEYS[code] && KEYS[code][0] === "turn") t += KEYS[code][1];
    return Math.sign(t);
  }

  document.addEventListener("keydown", (ev) => {
    if (ev.target instanceof HTMLInputElement || ev.ctrlKey || ev.metaKey || ev.altKey) return;
    const k = KEYS[ev.code];
    if (!k) return;
    ev.preventDefault();
    if (ev.repeat) return;
    state.held.add(ev.code);
    if (k[0] === "turn" && state.turn !== null) state.turn = keyTurn();
    if (k[0] === "speed" && speeds.length) {
      state.speedIndex = Math.max(0, Math.min(speeds.length - 1, state.speedIndex + k[1]));
    }
    apply("key");
  });
  document.addEventListener("keyup", (ev) => {
    const k = KEYS[ev.code];
    if (!k) return;
    state.held.delete(ev.code);
    if (k[0] === "turn" && state.turn !== null) {
      state.turn = keyTurn();
      apply("key");
    }
  });
  window.addEventListener("blur", () => { state.held.clear(); });

  // gamepad: left stick x turns (right = right turn), stick y (up = faster) picks the speed class
  function poll() {
    const pads = navigator.getGamepads ? navigator.getGamepads() : [];
    const pad = Array.from(pads).find((p) => p && p.connected);
    if (pad) {
      const x = pad.axes[0] || 0, y = pad.axes[1] || 0;
      let changed = false;
      if (state.turn !== null && state.held.size === 0) {
        const t = Math.abs(x) < DEADZONE ? 0 : -Math.sign(x) * Math.max(1, Math.round(Math.abs(x) * maxTurn));
        if (t !== state.turn) { state.turn = t; changed = true; }
      }
      if (speeds.length && Math.abs(y) >= DEADZONE) {
        const i = y < 0 ? speeds.length - 1 : 0;
        if (i !== state.speedIndex) { state.speedIndex = i; changed = true; }
      }
      state.pad = { id: pad.id, x, y };
      if (changed) apply("gamepad");
    }
    requestAnimationFrame(poll);
  }
  requestAnimationFrame(poll);
  return state;
}
