#pragma once
// A run database as an MCAP file Foxglove (or any MCAP reader) can open and seek: one channel
// per DDS topic, schema encoding `omgidl` (idl_text()), message encoding `cdr` (to_cdr), log
// time = the recorder's receive time, publish time = the writer's source timestamp
// (run_samples.hpp says what rows without them get).
#include <cstddef>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "mcap/writer.hpp"
#include "recording/run_db.hpp"

namespace tsmpc::mcap {

// The input cannot be exported (unknown run, no sample time, unreadable started_at).
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ExportStats {
  std::size_t runs = 0;
  std::map<std::string, std::size_t> messages;  // per topic
  std::size_t recorded_times = 0;               // messages whose times the recorder stored
  std::vector<std::string> left_out;            // rows no message can carry (RunSamples::left_out)
  WriterStats file;
};

// run_ids empty: every run of the database. Throws InputError naming the input before the output
// is created, std::runtime_error naming the output when it cannot be written (it is then
// incomplete).
ExportStats export_mcap(const recording::RunReader& reader, const std::vector<std::string>& run_ids,
                        const std::filesystem::path& out, const WriterOptions& options = {});

}  // namespace tsmpc::mcap
