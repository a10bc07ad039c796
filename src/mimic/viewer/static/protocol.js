// Client side of the wire protocol.  The message table is NOT written here:
// it is loaded from /protocol.json, which the server generates from
// mimic/viewer/messages.py (the single source of truth).  Every outgoing
// message is checked against it, and so is every incoming one.

const JSON_CHECK = {
  string: (v) => typeof v === "string",
  integer: (v) => Number.isInteger(v),
  number: (v) => typeof v === "number" && Number.isFinite(v),
  boolean: (v) => typeof v === "boolean",
  array: (v) => Array.isArray(v),
  object: (v) => v !== null && typeof v === "object" && !Array.isArray(v),
};

export async function loadProtocol(url = "/protocol.json") {
  const res = await fetch(url, { cache: "no-store" });
  if (!res.ok) throw new Error(`cannot load ${url}: ${res.status}`);
  return new Protocol(await res.json());
}

export class Protocol {
  constructor(schema) {
    this.schema = schema;
    this.messages = schema.messages;
    this.limits = schema.limits;
  }

  spec(type, direction) {
    const s = this.messages[type];
    if (!s) throw new Error(`unknown message type ${JSON.stringify(type)}`);
    if (direction && s.direction !== direction) throw new Error(`${type} is not a ${direction} message`);
    return s;
  }

  check(type, fields, direction) {
    const s = this.spec(type, direction);
    const want = Object.keys(s.fields).filter((k) => k !== "payload");
    const got = Object.keys(fields).filter((k) => k !== "type");
    for (const k of got) if (!want.includes(k)) throw new Error(`${type}: unknown field ${k}`);
    for (const k of want) {
      if (!(k in fields)) throw new Error(`${type}: missing field ${k}`);
      const f = s.fields[k];
      const v = fields[k];
      if (v === null) {
        if (!f.nullable) throw new Error(`${type}.${k} must not be null`);
        continue;
      }
      if (!JSON_CHECK[f.type](v)) throw new Error(`${type}.${k} must be ${f.type}`);
      if (f.enum && !f.enum.includes(v)) throw new Error(`${type}.${k} must be one of ${f.enum}`);
    }
    return s;
  }

  // text message -> string
  encode(type, fields) {
    const s = this.check(type, fields, "c2s");
    if (s.binary) throw new Error(`${type} is a binary message`);
    const text = JSON.stringify({ type, ...fields });
    if (text.length > this.limits.max_text_bytes) throw new Error(`${type} message too large`);
    return text;
  }

  // binary message -> ArrayBuffer: u32 LE header length, JSON header, payload
  encodeBinary(type, fields, payload) {
    const s = this.check(type, fields, "c2s");
    if (!s.binary) throw new Error(`${type} is a text message`);
    const head = new TextEncoder().encode(JSON.stringify({ type, ...fields }));
    const body = payload instanceof Uint8Array ? payload : new Uint8Array(payload.buffer || payload);
    const out = new Uint8Array(4 + head.length + body.length);
    new DataView(out.buffer).setUint32(0, head.length, true);
    out.set(head, 4);
    out.set(body, 4 + head.length);
    if (out.length > this.limits.max_binary_bytes) throw new Error(`${type} message too large`);
    return out.buffer;
  }

  // incoming (string or ArrayBuffer) -> {msg, payload}
  decode(data) {
    let msg, payload = null;
    if (typeof data === "string") {
      msg = JSON.parse(data);
    } else {
      const dv = new DataView(data);
      const n = dv.getUint32(0, true);
      msg = JSON.parse(new TextDecoder().decode(new Uint8Array(data, 4, n)));
      payload = data.slice(4 + n);
    }
    const fields = { ...msg };
    delete fields.type;
    this.check(msg.type, fields, "s2c");
    return { msg, payload };
  }
}
