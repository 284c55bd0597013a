// MCAP records as the specification lays them out: opcode u8, content length u64, content;
// integers little-endian, strings and byte arrays u32-length-prefixed, maps and arrays
// u32-byte-length-prefixed.
#include "mcap/writer.hpp"

#include <array>
#include <stdexcept>

#include <zstd.h>

namespace tsmpc::mcap {

namespace {

constexpr std::array<std::uint8_t, 8> kMagic{0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};

enum Op : std::uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kStatistics = 0x0B,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

// Little-endian field encoder of one record's content.
class Bytes {
 public:
  Bytes& u8(std::uint8_t v) { return le(v, 1); }
  Bytes& u16(std::uint16_t v) { return le(v, 2); }
  Bytes& u32(std::uint32_t v) { return le(v, 4); }
  Bytes& u64(std::uint64_t v) { return le(v, 8); }
  Bytes& raw(std::span<const std::byte> b) {
    b_.insert(b_.end(), b.begin(), b.end());
    return *this;
  }
  Bytes& str(std::string_view s) {
    u32(length32(s.size()));
    return raw(std::as_bytes(std::span(s.data(), s.size())));
  }
  // A map or array: its entries' byte length, then the entries.
  Bytes& sized(const Bytes& entries) {
    u32(length32(entries.b_.size()));
    return raw(entries.b_);
  }
  std::vector<std::byte>& bytes() { return b_; }
  // The record: opcode, content length, content.
  std::vector<std::byte> record(std::uint8_t op) const {
    Bytes r;
    r.u8(op).u64(b_.size()).raw(b_);
    return std::move(r.b_);
  }

 private:
  static std::uint32_t length32(std::size_t n) {
    if (n > UINT32_MAX) throw std::runtime_error("MCAP field longer than 4 GiB");
    return static_cast<std::uint32_t>(n);
  }
  Bytes& le(std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) b_.push_back(static_cast<std::byte>((v >> (8 * i)) & 0xFF));
    return *this;
  }
  std::vector<std::byte> b_;
};

std::array<std::uint32_t, 256> make_crc_table() {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t n = 0; n < 256; ++n) {
    std::uint32_t c = n;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    t[n] = c;
  }
  return t;
}

}  // namespace

std::uint32_t crc32(std::span<const std::byte> data, std::uint32_t crc) {
  static const auto table = make_crc_table();
  crc ^= 0xFFFFFFFFu;
  for (const std::byte b : data) crc = table[(crc ^ std::to_integer<std::uint32_t>(b)) & 0xFF] ^ (crc >> 8);
  return crc ^ 0xFFFFFFFFu;
}

Writer::Writer(const std::filesystem::path& file, WriterOptions options)
    : file_(file), options_(std::move(options)), out_(file, std::ios::binary | std::ios::trunc) {
  if (!out_) throw std::runtime_error("cannot write " + file_.string());
  write_out(std::as_bytes(std::span(kMagic)));
  Bytes h;
  h.str(options_.profile).str(options_.library);
  write_out(h.record(kHeader));
}

Writer::~Writer() {
  if (finished_) return;
  try {
    finish();
  } catch (const std::exception&) {  // a destructor must not throw; finish() reports it
  }
}

void Writer::write_out(std::span<const std::byte> bytes) {
  out_.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  if (!out_) throw std::runtime_error("error writing " + file_.string());
  data_crc_ = crc32(bytes, data_crc_);
  offset_ += bytes.size();
}

std::uint16_t Writer::add_schema(std::string_view name, std::string_view encoding, std::string_view data) {
  if (finished_) throw std::logic_error("mcap::Writer::add_schema after finish");
  if (schema_records_.size() >= UINT16_MAX) throw std::runtime_error(file_.string() + ": too many schemas");
  const auto id = static_cast<std::uint16_t>(schema_records_.size() + 1);
  Bytes s;
  s.u16(id).str(name).str(encoding).str(data);
  schema_records_.push_back(s.record(kSchema));
  write_out(schema_records_.back());  // before any chunk that could use it
  return id;
}

std::uint16_t Writer::add_channel(std::uint16_t schema_id, std::string_view topic, std::string_view message_encoding,
                                  const std::map<std::string, std::string>& metadata) {
  if (finished_) throw std::logic_error("mcap::Writer::add_channel after finish");
  if (schema_id > schema_records_.size())
    throw std::runtime_error(file_.string() + ": channel " + std::string(topic) + " names unknown schema " +
                             std::to_string(schema_id));
  if (channel_records_.size() >= UINT16_MAX) throw std::runtime_error(file_.string() + ": too many channels");
  const auto id = static_cast<std::uint16_t>(channel_records_.size() + 1);
  Bytes meta;
  for (const auto& [k, v] : metadata) meta.str(k).str(v);
  Bytes c;
  c.u16(id).u16(schema_id).str(topic).str(message_encoding).sized(meta);
  channel_records_.push_back(c.record(kChannel));
  channel_schema_[id] = schema_id;
  channel_counts_[id] = 0;
  write_out(channel_records_.back());
  return id;
}

void Writer::write(std::uint16_t channel_id, std::uint32_t sequence, std::uint64_t log_time,
                   std::uint64_t publish_time, std::span<const std::byte> data) {
  if (finished_) throw std::logic_error("mcap::Writer::write after finish");
  if (!channel_schema_.count(channel_id))
    throw std::runtime_error(file_.string() + ": message on unknown channel " + std::to_string(channel_id));
  Bytes m;
  m.u16(channel_id).u32(sequence).u64(log_time).u64(publish_time).raw(data);
  const auto rec = m.record(kMessage);
  if (chunk_.empty()) {
    chunk_start_ = chunk_end_ = log_time;
  } else {
    chunk_start_ = std::min(chunk_start_, log_time);
    chunk_end_ = std::max(chunk_end_, log_time);
  }
  chunk_index_[channel_id].emplace_back(log_time, chunk_.size());
  chunk_.insert(chunk_.end(), rec.begin(), rec.end());
  if (stats_.messages == 0) {
    message_start_ = message_end_ = log_time;
  } else {
    message_start_ = std::min(message_start_, log_time);
    message_end_ = std::max(message_end_, log_time);
  }
  ++stats_.messages;
  ++channel_counts_[channel_id];
  if (chunk_.size() >= options_.chunk_bytes) close_chunk();
}

void Writer::close_chunk() {
  if (chunk_.empty()) return;
  std::vector<std::byte> packed(ZSTD_compressBound(chunk_.size()));
  const std::size_t n = ZSTD_compress(packed.data(), packed.size(), chunk_.data(), chunk_.size(), options_.zstd_level);
  if (ZSTD_isError(n)) throw std::runtime_error(file_.string() + ": zstd: " + ZSTD_getErrorName(n));
  packed.resize(n);

  Bytes c;
  c.u64(chunk_start_).u64(chunk_end_).u64(chunk_.size()).u32(crc32(chunk_)).str("zstd");
  c.u64(packed.size()).raw(packed);
  const std::uint64_t chunk_offset = offset_;
  const auto chunk_rec = c.record(kChunk);
  write_out(chunk_rec);

  // One Message Index per channel of the chunk, right after it; the Chunk Index points at each.
  Bytes offsets;
  const std::uint64_t index_start = offset_;
  for (const auto& [channel, entries] : chunk_index_) {
    offsets.u16(channel).u64(offset_);
    Bytes list;
    for (const auto& [time, at] : entries) list.u64(time).u64(at);
    Bytes mi;
    mi.u16(channel).sized(list);
    write_out(mi.record(kMessageIndex));
  }
  Bytes ci;
  ci.u64(chunk_start_).u64(chunk_end_).u64(chunk_offset).u64(chunk_rec.size()).sized(offsets);
  ci.u64(offset_ - index_start).str("zstd").u64(packed.size()).u64(chunk_.size());
  chunk_indexes_.push_back(ci.record(kChunkIndex));

  ++stats_.chunks;
  stats_.uncompressed_bytes += chunk_.size();
  stats_.compressed_bytes += packed.size();
  chunk_.clear();
  chunk_index_.clear();
}

WriterStats Writer::finish() {
  if (finished_) return stats_;
  finished_ = true;  // also when this fails: the destructor must not try again
  close_chunk();
  Bytes de;
  de.u32(data_crc_);
  write_out(de.record(kDataEnd));

  // Summary section: one group per record kind, each located by a Summary Offset record.
  const std::uint64_t summary_start = offset_;
  std::uint32_t summary_crc = 0;
  std::vector<std::byte> offsets;
  auto group = [&](std::uint8_t op, const std::vector<std::vector<std::byte>>& records) {
    if (records.empty()) return;
    const std::uint64_t start = offset_;
    for (const auto& r : records) {
      write_out(r);
      summary_crc = crc32(r, summary_crc);
    }
    Bytes so;
    so.u8(op).u64(start).u64(offset_ - start);
    const auto rec = so.record(kSummaryOffset);
    offsets.insert(offsets.end(), rec.begin(), rec.end());
  };
  group(kSchema, schema_records_);
  group(kChannel, channel_records_);
  group(kChunkIndex, chunk_indexes_);
  Bytes counts;
  for (const auto& [channel, n] : channel_counts_) counts.u16(channel).u64(n);
  Bytes st;
  st.u64(stats_.messages).u16(static_cast<std::uint16_t>(schema_records_.size()));
  st.u32(static_cast<std::uint32_t>(channel_records_.size())).u32(0).u32(0).u32(stats_.chunks);
  st.u64(message_start_).u64(message_end_).sized(counts);
  group(kStatistics, {st.record(kStatistics)});

  const std::uint64_t summary_offset_start = offset_;
  write_out(offsets);
  summary_crc = crc32(offsets, summary_crc);
  // The Footer's CRC covers the summary and summary offset sections and the Footer up to itself.
  Bytes footer_head;
  footer_head.u8(kFooter).u64(8 + 8 + 4).u64(summary_start).u64(summary_offset_start);
  summary_crc = crc32(footer_head.bytes(), summary_crc);
  footer_head.u32(summary_crc);
  write_out(footer_head.bytes());
  write_out(std::as_bytes(std::span(kMagic)));
  out_.flush();
  if (!out_) throw std::runtime_error("error writing " + file_.string());
  out_.close();
  return stats_;
}

}  // namespace tsmpc::mcap
