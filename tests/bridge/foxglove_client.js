// An independent Foxglove WebSocket client (npm: @foxglove/ws-protocol over ws, CDR decoded by
// @foxglove/omgidl-serialization against the schema the server advertised, parsed by
// @foxglove/omgidl-parser): nothing of ours. Used by tests/bridge.
//   node foxglove_client.js run URL OUT.json   subscribe to every channel, print "subscribed N",
//                                              decode everything until the server closes, write OUT
//   node foxglove_client.js count URL OUT.json counts what it gets per channel (no decoding)
//   node foxglove_client.js decode URL OUT.json decodes everything, keeps the newest per channel
//   node foxglove_client.js bad URL OUT.json   bad input (garbage, malformed subscribe, unknown
//                                              channel, binary, a half frame), then a fresh client
//                                              must still get serverInfo; write the statuses to OUT
"use strict";
const fs = require("fs");
const net = require("net");
const WebSocket = require("ws");
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const { parseIDL } = require("@foxglove/omgidl-parser");
const { MessageReader } = require("@foxglove/omgidl-serialization");

const [mode, url, out] = process.argv.slice(2);
if (!mode || !url || !out) {
  console.error("usage: node foxglove_client.js run|count|decode|bad URL OUT.json");
  process.exit(2);
}

function plain(v) {  // typed arrays and bigints -> JSON-able values
  if (ArrayBuffer.isView(v)) return Array.from(v, plain);
  if (Array.isArray(v)) return v.map(plain);
  if (typeof v === "bigint") return Number(v);
  if (v && typeof v === "object") return Object.fromEntries(Object.entries(v).map(([k, x]) => [k, plain(x)]));
  return v;
}

function run() {
  const client = new FoxgloveClient({ ws: new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]) });
  const result = { serverInfo: null, channels: [], statuses: [], samples: {}, receiveTimes: {} };
  const bySub = new Map();
  client.on("serverInfo", (i) => { result.serverInfo = i; });
  client.on("status", (s) => { result.statuses.push(s); });
  client.on("advertise", (channels) => {
    for (const c of channels) {
      if (c.encoding !== "cdr" || c.schemaEncoding !== "omgidl") throw new Error(`channel ${c.topic}: ${c.encoding}/${c.schemaEncoding}`);
      const reader = new MessageReader(c.schemaName, parseIDL(c.schema));
      const id = client.subscribe(c.id);
      bySub.set(id, { topic: c.topic, reader });
      result.channels.push({ id: c.id, topic: c.topic, schemaName: c.schemaName });
      result.samples[c.topic] = [];
      result.receiveTimes[c.topic] = [];
    }
    process.stdout.write(`subscribed ${channels.length}\n`);
  });
  client.on("message", ({ subscriptionId, timestamp, data }) => {
    const sub = bySub.get(subscriptionId);
    if (!sub) throw new Error(`message for unknown subscription ${subscriptionId}`);
    result.samples[sub.topic].push(plain(sub.reader.readMessage(data)));
    result.receiveTimes[sub.topic].push(timestamp.toString());  // ns: beyond a double's 53 bits
  });
  client.on("error", (e) => { console.error("client error:", e && e.message ? e.message : e); });
  client.on("close", (ev) => {
    result.close = { code: ev.code, reason: String(ev.reason || "") };
    fs.writeFileSync(out, JSON.stringify(result));
    process.stdout.write("closed\n");
    process.exit(0);
  });
}

// One WebSocket client: resolves with what it received after `send` ran and the server answered
// `expect` status messages (or closed).
function session(send, expect) {
  return new Promise((resolve) => {
    const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
    const got = { serverInfo: false, channels: 0, statuses: [], closed: null };
    ws.on("message", (data, isBinary) => {
      if (isBinary) return;
      const m = JSON.parse(data.toString());
      if (m.op === "serverInfo") got.serverInfo = true;
      if (m.op === "advertise") { got.channels = m.channels.length; send(ws, m.channels); }
      if (m.op === "status") {
        got.statuses.push(m);
        if (got.statuses.length >= expect) { ws.close(); }
      }
    });
    ws.on("close", (code) => { got.closed = code; resolve(got); });
    ws.on("error", (e) => { got.error = e.message; });
  });
}

// A raw TCP client that completes the handshake and then sends half a masked frame and goes.
function halfFrame() {
  return new Promise((resolve) => {
    const u = new URL(url);
    const s = net.connect(Number(u.port), u.hostname, () => {
      s.write(`GET / HTTP/1.1\r\nHost: ${u.host}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n` +
              `Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n` +
              `Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n`);
    });
    let buf = "";
    s.on("data", (d) => {
      buf += d.toString("latin1");
      if (buf.includes("\r\n\r\n") && !s.sentHalf) {
        s.sentHalf = true;
        // A text frame announcing 100 bytes (masked), of which 3 come: then the socket closes.
        s.end(Buffer.from([0x81, 0x80 | 100, 1, 2, 3, 4, 0x41, 0x42, 0x43]));
        resolve(buf.split("\r\n")[0]);
      }
    });
    s.on("error", () => resolve("error"));
  });
}

async function bad() {
  const result = {};
  result.garbage = await session((ws) => ws.send("this is not json {"), 1);
  result.notObject = await session((ws) => ws.send("[1,2,3]"), 1);
  result.malformedSubscribe = await session((ws) => ws.send(JSON.stringify({ op: "subscribe", subscriptions: [{ id: "x", channelId: 1 }] })), 1);
  result.unknownChannel = await session((ws) => ws.send(JSON.stringify({ op: "subscribe", subscriptions: [{ id: 1, channelId: 999 }] })), 1);
  result.unknownSubscription = await session((ws) => ws.send(JSON.stringify({ op: "unsubscribe", subscriptionIds: [42] })), 1);
  result.unsupportedOp = await session((ws) => ws.send(JSON.stringify({ op: "advertise", channels: [] })), 1);
  result.binary = await session((ws) => ws.send(Buffer.from([1, 2, 3, 4, 5])), 1);
  result.halfFrame = await halfFrame();
  // The server still serves: a new client gets serverInfo and the channels, and can subscribe.
  result.after = await session((ws, channels) => {
    ws.send(JSON.stringify({ op: "subscribe", subscriptions: [{ id: 7, channelId: channels[0].id }] }));
    ws.send(JSON.stringify({ op: "subscribe", subscriptions: [{ id: 7, channelId: channels[1].id }] }));  // id in use
  }, 1);
  fs.writeFileSync(out, JSON.stringify(result));
  process.stdout.write("done\n");
  process.exit(0);
}

// A viewer for bench/bridge_cost.sh: subscribes to every channel, prints "subscribed N", and on
// SIGTERM (or the server's close) writes the counts per channel to OUT. `decode`: it also decodes
// every message against the advertised schema and keeps the newest per channel, as a plotting
// viewer does (`run` keeps every decoded sample, a recording); `count`: no decoding.
function view(decode) {
  const client = new FoxgloveClient({ ws: new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]) });
  const counts = {};
  const bySub = new Map();
  const newest = {};
  client.on("advertise", (channels) => {
    for (const c of channels) {
      const reader = decode ? new MessageReader(c.schemaName, parseIDL(c.schema)) : null;
      bySub.set(client.subscribe(c.id), { topic: c.topic, reader });
      counts[c.topic] = 0;
    }
    process.stdout.write(`subscribed ${channels.length}\n`);
  });
  client.on("message", ({ subscriptionId, data }) => {
    const sub = bySub.get(subscriptionId);
    counts[sub.topic]++;
    if (sub.reader) newest[sub.topic] = sub.reader.readMessage(data);
  });
  const done = () => {
    fs.writeFileSync(out, JSON.stringify({ counts, decoded: Object.keys(newest).length }));
    process.exit(0);
  };
  process.on("SIGTERM", done);
  client.on("close", done);
}

const modes = { count: () => view(false), decode: () => view(true), run, bad };
if (!modes[mode]) { console.error(`unknown mode ${mode}`); process.exit(2); }
modes[mode]();
