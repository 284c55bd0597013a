#pragma once
// An MCAP writer (https://mcap.dev/spec, major version 0), written here because Debian 12
// packages no MCAP library. It writes what an indexed reader needs to seek: the messages in
// zstd-compressed chunks, a Message Index per channel after each chunk, and a summary section
// (Schema, Channel, Chunk Index and Statistics groups, each located by a Summary Offset record)
// whose CRC the Footer carries; the Data End record carries the data section's CRC.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace tsmpc::mcap {

// CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320, init and final xor 0xFFFFFFFF), the one
// MCAP uses. `crc` continues an earlier value (0 to start).
std::uint32_t crc32(std::span<const std::byte> data, std::uint32_t crc = 0);

struct WriterOptions {
  std::size_t chunk_bytes = 1 << 20;  // a chunk is closed once its uncompressed records reach this size
  int zstd_level = 3;                 // zstd compression level of the chunks
  std::string profile;                // Header profile ("" = none in particular)
  std::string library = "tsmpc";     // Header library
};

// Summary of a finished file (what the Statistics record says).
struct WriterStats {
  std::uint64_t messages = 0;
  std::uint32_t chunks = 0;
  std::uint64_t uncompressed_bytes = 0;  // chunk records before compression
  std::uint64_t compressed_bytes = 0;    // the same after
};

// Messages may come in any order; readers replay them in log-time order from the indexes.
// Errors (cannot open or write the file, unknown ids, zstd failure) throw std::runtime_error
// naming the file.
class Writer {
 public:
  explicit Writer(const std::filesystem::path& file, WriterOptions options = {});
  // Finishes the file if finish() was not called (errors are swallowed: call finish()).
  ~Writer();
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  // Ids start at 1 (0 means "no schema" to a channel).
  std::uint16_t add_schema(std::string_view name, std::string_view encoding, std::string_view data);
  std::uint16_t add_channel(std::uint16_t schema_id, std::string_view topic, std::string_view message_encoding,
                            const std::map<std::string, std::string>& metadata = {});
  // log_time, publish_time: ns since the Unix epoch.
  void write(std::uint16_t channel_id, std::uint32_t sequence, std::uint64_t log_time, std::uint64_t publish_time,
             std::span<const std::byte> data);
  // Closes the open chunk and writes Data End, the summary, the Footer and the closing magic.
  WriterStats finish();

 private:
  struct Record;
  void write_out(std::span<const std::byte> bytes);  // to the file, counting offset and data CRC
  void close_chunk();

  std::filesystem::path file_;
  WriterOptions options_;
  std::ofstream out_;
  std::uint64_t offset_ = 0;       // bytes written so far
  std::uint32_t data_crc_ = 0;     // CRC of everything written before Data End
  bool finished_ = false;

  std::vector<std::vector<std::byte>> schema_records_;   // as written, repeated in the summary
  std::vector<std::vector<std::byte>> channel_records_;
  std::vector<std::vector<std::byte>> chunk_indexes_;
  std::map<std::uint16_t, std::uint16_t> channel_schema_;  // channel id -> schema id

  // The open chunk.
  std::vector<std::byte> chunk_;
  std::uint64_t chunk_start_ = 0, chunk_end_ = 0;  // message log times
  std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> chunk_index_;  // channel -> (time, offset)

  // Statistics.
  std::uint64_t message_start_ = 0, message_end_ = 0;
  std::map<std::uint16_t, std::uint64_t> channel_counts_;
  WriterStats stats_;
};

}  // namespace tsmpc::mcap
