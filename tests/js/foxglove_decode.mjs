// Decodes every message of an MCAP file as Foxglove does, with Foxglove's own MIT libraries
// (versions pinned in package.json / package-lock.json beside this file), for
// tests/cli/bag_foxglove.rs:
//
//   node foxglove_decode.mjs FILE.mcap [TOPIC=DEFINITION ...]
//
// Reading: @mcap/core's McapIndexedReader over @mcap/nodejs's FileHandleReadable, with
// @mcap/support's decompression handlers and CRC validation, in log-time order (what
// Foxglove's MCAP player does when the file has a summary). Decoding: a channel with message
// encoding `cdr` and a `ros2msg` schema is parsed by @foxglove/rosmsg (`parse(text, {ros2:
// true})`) and read by @foxglove/rosmsg2-serialization's MessageReader, as Foxglove's
// parseChannel does. A channel with no schema, or an empty one, has nothing to decode with:
// an error, unless a TOPIC=DEFINITION argument supplies its definition (reported as such).
//
// Prints one JSON line per message: {topic, schema, log_time, publish_time, sequence, bytes,
// read, padding, msg} (read + padding = bytes: the whole payload was the message); `msg` is the decoded message with Uint8Array/Int8Array fields as {len, crc32},
// other typed arrays as plain arrays, bigints as strings and non-finite numbers as the strings
// "NaN", "Infinity", "-Infinity". Then a last line {summary: ...}. Exits 1 (after printing
// what it could) if any message fails to decode, is not read to its end, or if the message
// count differs from the file's statistics.
import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { FileHandleReadable } from "@mcap/nodejs";
import { loadDecompressHandlers } from "@mcap/support";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";

const [file, ...extra] = process.argv.slice(2);
if (!file) {
  console.error("usage: node foxglove_decode.mjs FILE.mcap [TOPIC=DEFINITION ...]");
  process.exit(2);
}
const fallback = new Map(
  extra.map((a) => {
    const i = a.indexOf("=");
    return [a.slice(0, i), a.slice(i + 1)];
  }),
);

const CRC_TABLE = Array.from({ length: 256 }, (_, n) => {
  let c = n;
  for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
  return c >>> 0;
});
function crc32(bytes) {
  let c = 0xffffffff;
  for (const b of bytes) c = CRC_TABLE[(c ^ b) & 0xff] ^ (c >>> 8);
  return (c ^ 0xffffffff) >>> 0;
}

function num(x) {
  return Number.isFinite(x) ? x : String(x);
}

function plain(v) {
  if (typeof v === "bigint") return v.toString();
  if (typeof v === "number") return num(v);
  if (v instanceof Uint8Array || v instanceof Int8Array) return { len: v.length, crc32: crc32(v) };
  if (ArrayBuffer.isView(v)) return Array.from(v, (x) => (typeof x === "bigint" ? x.toString() : num(x)));
  if (Array.isArray(v)) return v.map(plain);
  if (v !== null && typeof v === "object") {
    const o = {};
    for (const [k, x] of Object.entries(v)) o[k] = plain(x);
    return o;
  }
  return v;
}

const decoder = new TextDecoder();
// Foxglove's parseChannel for message encoding `cdr`.
function readerFor(channel, schema) {
  if (channel.messageEncoding !== "cdr") {
    throw new Error(`message encoding ${channel.messageEncoding}: not cdr`);
  }
  let text;
  if (schema === undefined || schema.data.length === 0) {
    // Nothing to decode with: no schema record, or one with an empty definition.
    if (!fallback.has(channel.topic)) {
      throw new Error(`message encoding cdr with ${schema ? "an empty" : "no"} schema`);
    }
    text = fallback.get(channel.topic);
  } else if (schema.encoding !== "ros2msg") {
    throw new Error(`schema encoding ${schema.encoding}: not ros2msg`);
  } else {
    text = decoder.decode(schema.data);
  }
  return new MessageReader(parse(text, { ros2: true }));
}

const handle = await open(file, "r");
const reader = await McapIndexedReader.Initialize({
  readable: new FileHandleReadable(handle),
  decompressHandlers: await loadDecompressHandlers(),
});
const readers = new Map();
const counts = {};
const failures = [];
let total = 0;
const out = [];
for await (const m of reader.readMessages({ validateCrcs: true })) {
  total++;
  const channel = reader.channelsById.get(m.channelId);
  const schema = channel.schemaId === 0 ? undefined : reader.schemasById.get(channel.schemaId);
  counts[channel.topic] = (counts[channel.topic] ?? 0) + 1;
  try {
    if (!readers.has(m.channelId)) readers.set(m.channelId, readerFor(channel, schema));
    const r = readers.get(m.channelId);
    const msg = r.readMessage(m.data);
    const read = r.lastReadByteLength();
    // Only padding may follow the message: up to 3 zero bytes ending the payload on a 4-byte
    // boundary (cyclonedds pads its samples so; XTypes 1.3, 7.6.3.1.2).
    const rest = m.data.subarray(read);
    const padding = rest.length < 4 && m.data.length % 4 === 0 && rest.every((b) => b === 0);
    if (r.lastReadHadTrailingBytes() && !padding) {
      throw new Error(`${rest.length} bytes left after the message`);
    }
    out.push(
      JSON.stringify({
        topic: channel.topic,
        schema: schema?.name ?? null,
        log_time: m.logTime.toString(),
        publish_time: m.publishTime.toString(),
        sequence: m.sequence,
        bytes: m.data.length,
        read,
        padding: m.data.length - read,
        msg: plain(msg),
      }),
    );
  } catch (e) {
    failures.push(`${channel.topic} (${schema?.name ?? "no schema"}) message ${counts[channel.topic]}: ${e.message ?? e}`);
  }
  if (out.length >= 256) {
    process.stdout.write(out.join("\n") + "\n");
    out.length = 0;
  }
}
if (out.length) process.stdout.write(out.join("\n") + "\n");
await handle.close();

const statsCount = reader.statistics ? Number(reader.statistics.messageCount) : null;
if (statsCount !== total) failures.push(`read ${total} messages, the statistics say ${statsCount}`);
const summary = {
  profile: reader.header.profile,
  library: reader.header.library,
  message_count: total,
  statistics_message_count: statsCount,
  chunk_indexes: reader.chunkIndexes.length,
  counts,
  channels: [...reader.channelsById.values()].map((c) => ({
    topic: c.topic,
    message_encoding: c.messageEncoding,
    schema: c.schemaId === 0 ? null : reader.schemasById.get(c.schemaId)?.name,
    schema_encoding: c.schemaId === 0 ? null : reader.schemasById.get(c.schemaId)?.encoding,
    empty_schema: c.schemaId !== 0 && reader.schemasById.get(c.schemaId)?.data.length === 0,
    fallback: fallback.has(c.topic),
  })),
  failures,
};
process.stdout.write(JSON.stringify({ summary }) + "\n");
if (failures.length) {
  console.error(`foxglove_decode: ${failures.length} failures; first: ${failures.slice(0, 5).join("; ")}`);
  process.exit(1);
}
