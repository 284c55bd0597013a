// Independent MCAP reader for the tests: reads FILE with @mcap/core's indexed reader (its
// summary, chunk indexes and message indexes), decodes every message with
// @foxglove/omgidl-serialization against its channel's omgidl schema, and prints one JSON
// object: {summary, messages}. Also reads the file once with the stream reader and checks the
// Data End CRC, so a file only an indexed or only a linear reader accepts fails.
//   node read_mcap.mjs FILE
import { createRequire } from "node:module";
import { readFileSync } from "node:fs";

const require = createRequire(new URL("../node/package.json", import.meta.url));
const { McapIndexedReader, McapStreamReader } = require("@mcap/core");
const { parseIDL } = require("@foxglove/omgidl-parser");
const { MessageReader } = require("@foxglove/omgidl-serialization");
const { crc32 } = require("@foxglove/crc");
const fzstd = require("fzstd");

const file = process.argv[2];
const bytes = new Uint8Array(readFileSync(file));
const decompressHandlers = {
  zstd: (buffer, size) => fzstd.decompress(buffer, new Uint8Array(Number(size))),
};
const readable = {
  size: async () => BigInt(bytes.length),
  read: async (offset, size) => bytes.subarray(Number(offset), Number(offset + size)),
};

const plain = (value) => {
  if (typeof value === "bigint") return value.toString();
  if (ArrayBuffer.isView(value)) return Array.from(value, plain);
  if (value instanceof Map) return Object.fromEntries([...value].map(([k, v]) => [String(k), plain(v)]));
  if (Array.isArray(value)) return value.map(plain);
  if (value && typeof value === "object") {
    const o = {};
    for (const [k, v] of Object.entries(value)) o[k] = plain(v);
    return o;
  }
  return value;
};

const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
const decoders = new Map();
const channels = [];
for (const [id, ch] of reader.channelsById) {
  const schema = reader.schemasById.get(ch.schemaId);
  if (schema.encoding !== "omgidl" || ch.messageEncoding !== "cdr")
    throw new Error(`channel ${ch.topic}: ${schema.encoding}/${ch.messageEncoding}`);
  const defs = parseIDL(new TextDecoder().decode(schema.data));
  decoders.set(id, new MessageReader(schema.name, defs));
  channels.push({ id, topic: ch.topic, schemaName: schema.name, schemaEncoding: schema.encoding,
                  messageEncoding: ch.messageEncoding });
}
const messages = [];
for await (const m of reader.readMessages()) {
  messages.push({
    topic: reader.channelsById.get(m.channelId).topic,
    sequence: m.sequence,
    logTime: m.logTime.toString(),
    publishTime: m.publishTime.toString(),
    encapsulation: Array.from(m.data.subarray(0, 4)),
    message: plain(decoders.get(m.channelId).readMessage(m.data)),
  });
}

// The linear path: every record of the file in order, chunks decompressed and CRC-checked.
const stream = new McapStreamReader({ decompressHandlers, validateCrcs: true });
stream.append(bytes);
let streamMessages = 0, dataEndCrc = null;
for (let r; (r = stream.nextRecord()); ) {
  if (r.type === "Message") ++streamMessages;
  if (r.type === "DataEnd") dataEndCrc = r.dataSectionCrc;
}
if (!stream.done()) throw new Error("stream reader: file not complete");
const dataEnd = Number(reader.footer.summaryStart) - 13;  // opcode, length, CRC

console.log(JSON.stringify({
  summary: {
    channels,
    statistics: plain(reader.statistics),
    chunks: reader.chunkIndexes.map((c) => ({ compression: c.compression,
      compressedSize: c.compressedSize.toString(), uncompressedSize: c.uncompressedSize.toString(),
      messageIndexChannels: c.messageIndexOffsets.size })),
    summaryCrc: reader.footer.summaryCrc,
    streamMessages,
    dataSectionCrc: dataEndCrc,
    dataSectionCrcComputed: crc32(bytes.subarray(0, dataEnd)),
  },
  messages,
}));
