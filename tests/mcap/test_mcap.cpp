// MCAP export: the CRC against a bit-by-bit computation and the catalogue's check value; an
// in-process run exported and read back by an independent reader (read_mcap.mjs: @mcap/core's
// indexed reader, @foxglove/omgidl-serialization), every message equal to its database row;
// the tsmpc-analyze command and its errors.
#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>
#include <random>

#include "analysis/analysis.hpp"
#include "control/closed_loop.hpp"
#include "control/config.hpp"
#include "mcap/export.hpp"
#include "mcap/run_samples.hpp"
#include "mcap/writer.hpp"
#include "mcap_checks.hpp"

namespace fs = std::filesystem;
namespace ctl = tsmpc::control;
namespace rec = tsmpc::recording;
namespace mc = tsmpc::mcap;
using tsmpc::test::read_with_node;

namespace {

const std::string kConfig = std::string(TSMPC_SOURCE_DIR) + "/deploy/config/paper-step.yaml";
// 2026-12-21T01:00:00Z in s since the Unix epoch (calendar.timegm), and the runs' start times.
constexpr std::int64_t kBaseS = 1797814800;
const char* kStartA = "2026-12-21T01:00:00.250Z";
const char* kStartB = "2026-12-21T01:00:05.000Z";

class TempDir {
 public:
  TempDir() {
    std::random_device rd;
    path_ = fs::temp_directory_path() / ("tsmpc-mcap-" + std::to_string(::getpid()) + "-" + std::to_string(rd()));
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

// Two in-process runs of the default scenario (the second with lambda = 0.1) in one database.
fs::path make_db(const fs::path& dir) {
  const fs::path db = dir / "runs.db";
  auto cfg = ctl::load_system_config(kConfig);
  rec::RunWriter w(db);
  for (const auto& [id, start, lambda] : {std::tuple{"a", kStartA, 1.0}, std::tuple{"b", kStartB, 0.1}}) {
    for (auto& t : cfg.tuning.regions) t.lambda.setConstant(lambda);
    const auto result = ctl::run_closed_loop(cfg, cfg.tuning);
    tsmpc::analysis::RecordOptions o;
    o.started_at = start;
    tsmpc::analysis::record_closed_loop(result, cfg, w, id, tsmpc::analysis::default_controller_ids(cfg.tuning), o);
  }
  return db;
}

// Bitwise CRC-32 straight from its definition: the message's bits, least significant first,
// divided by the reflected polynomial, with the register preset to ones and the result inverted.
std::uint32_t crc_by_bits(const std::string& s) {
  std::uint32_t reg = 0xFFFFFFFFu;
  for (unsigned char c : s)
    for (int b = 0; b < 8; ++b) {
      const bool bit = ((c >> b) & 1u) != (reg & 1u);
      reg >>= 1;
      if (bit) reg ^= 0xEDB88320u;
    }
  return ~reg;
}

std::uint32_t crc(const std::string& s, std::uint32_t start = 0) {
  return mc::crc32(std::as_bytes(std::span(s.data(), s.size())), start);
}

int run_analyze(const std::vector<std::string>& args, std::string* out = nullptr) {
  tsmpc::proc::Options o;
  o.argv = {TSMPC_ANALYZE_EXE};
  o.argv.insert(o.argv.end(), args.begin(), args.end());
  o.out = tsmpc::proc::Stream::pipe();
  o.err = tsmpc::proc::Stream::to_stdout();
  const auto r = tsmpc::proc::run(o, std::chrono::seconds(120));
  if (out) *out = r.out;
  return r.exit.code();
}

}  // namespace

TEST(McapCrc, EqualsTheDefinitionAndTheCheckValue) {
  EXPECT_EQ(crc("123456789"), 0xCBF43926u);  // the CRC-32 catalogue's check value
  EXPECT_EQ(crc(""), 0u);
  std::mt19937 rng(7);
  for (int n : {1, 3, 64, 1000}) {
    std::string s(static_cast<std::size_t>(n), '\0');
    for (auto& c : s) c = static_cast<char>(rng());
    EXPECT_EQ(crc(s), crc_by_bits(s)) << n;
    EXPECT_EQ(crc(s.substr(n / 2), crc(s.substr(0, n / 2))), crc(s)) << "continued, " << n;
  }
}

TEST(McapTime, ParsesTheDatabaseTimes) {
  EXPECT_EQ(mc::parse_utc_ns(kStartA), kBaseS * 1000000000 + 250000000);
  EXPECT_EQ(mc::parse_utc_ns("2026-12-21T01:00:00Z"), kBaseS * 1000000000);
  EXPECT_EQ(mc::parse_utc_ns("1970-01-01T00:00:00.000000001Z"), 1);
  EXPECT_FALSE(mc::parse_utc_ns("2026-12-21 01:00:00").has_value());
  EXPECT_FALSE(mc::parse_utc_ns("2026-12-21T01:00:00.250").has_value());
  EXPECT_FALSE(mc::parse_utc_ns("").has_value());
}

// Two in-process runs exported in small chunks (so the reader seeks across several): every row
// is one message equal to it, at started_at + step * Ts; the summary, indexes and CRCs hold.
TEST(McapExport, InProcessRunsDecodeAndEqualTheirRows) {
  TempDir dir;
  const auto db = make_db(dir.path());
  rec::RunReader r(db);
  const fs::path out = dir.path() / "runs.mcap";
  mc::WriterOptions o;
  o.chunk_bytes = 16 * 1024;
  const auto st = mc::export_mcap(r, {}, out, o);
  EXPECT_EQ(st.runs, 2u);
  EXPECT_TRUE(st.left_out.empty()) << st.left_out.front();
  EXPECT_EQ(st.recorded_times, 0u);
  EXPECT_GT(st.file.chunks, 3u);
  EXPECT_LT(st.file.compressed_bytes, st.file.uncompressed_bytes / 2);

  const auto file = read_with_node(out);
  ASSERT_TRUE(file.contains("messages"));
  tsmpc::test::expect_well_formed(file);
  EXPECT_EQ(file.at("summary").at("chunks").size(), st.file.chunks);
  std::size_t n = 0;
  n += tsmpc::test::expect_run_equals(file, r, "a", *mc::parse_utc_ns(kStartA));
  n += tsmpc::test::expect_run_equals(file, r, "b", *mc::parse_utc_ns(kStartB));
  EXPECT_EQ(n, file.at("messages").size());
  EXPECT_EQ(n, st.file.messages);
  // 100 steps: a state, a membership, 4 local controls and a command each.
  EXPECT_EQ(tsmpc::test::of(file, "a", tsmpc::dds::topic::plant_state).size(), 100u);
  EXPECT_EQ(tsmpc::test::of(file, "a", tsmpc::dds::topic::local_control).size(), 400u);
}

// Rows no sample can carry are left out and named, not cut: an event kind that is no
// RunEventKind and a text beyond string<512>.
TEST(McapExport, RowsNoMessageCarriesAreNamed) {
  TempDir dir;
  const fs::path db = dir.path() / "runs.db";
  {
    rec::RunWriter w(db);
    rec::RunInfo info;
    info.run_id = "odd";
    info.started_at = kStartA;
    info.mode = "in-process";
    info.scenario = "s";
    info.config_json = R"({"ts":0.5})";
    w.begin_run(info);
    rec::PlantStateRow p;  // zeros of the quad-tilt-wing's sizes, as its messages hold
    p.x = p.x_true = std::vector<double>(6);
    p.u_prev = p.ydes = p.disturbance = std::vector<double>(3);
    w.push(p);
    w.push(rec::EventRow{0, "start", "plant", "ok"});
    w.push(rec::EventRow{0, "recording_complete", "recorder", "{}"});
    w.push(rec::EventRow{1, "fault", "plant", std::string(513, 'x')});
    w.end_run();
  }
  rec::RunReader r(db);
  const auto st = mc::export_mcap(r, {"odd"}, dir.path() / "odd.mcap");
  ASSERT_EQ(st.left_out.size(), 2u);
  EXPECT_NE(st.left_out[0].find("'recording_complete' is no RunEventKind"), std::string::npos) << st.left_out[0];
  EXPECT_NE(st.left_out[1].find("text: 513 bytes, beyond its IDL bound of 512"), std::string::npos) << st.left_out[1];
  EXPECT_EQ(st.messages.at(tsmpc::dds::topic::run_event), 1u);
  EXPECT_EQ(st.messages.at(tsmpc::dds::topic::plant_state), 1u);
  const auto file = read_with_node(dir.path() / "odd.mcap");
  ASSERT_TRUE(file.contains("messages"));
  EXPECT_EQ(file.at("messages").size(), 3u);  // RunInfo, the state, the start event

  EXPECT_THROW(mc::export_mcap(r, {"nope"}, dir.path() / "nope.mcap"), std::runtime_error);
  EXPECT_FALSE(fs::exists(dir.path() / "nope.mcap"));  // refused before the output exists
}

TEST(McapExport, AnalyzeCommandWritesTheFileAndRefusesBadInput) {
  TempDir dir;
  const auto db = make_db(dir.path());
  const fs::path out = dir.path() / "run.mcap";
  std::string log;
  ASSERT_EQ(run_analyze({"export", db.string(), "--format", "mcap", "--out", out.string(), "--run", "b"}, &log), 0) << log;
  EXPECT_NE(log.find("1 run"), std::string::npos) << log;
  const auto file = read_with_node(out);
  ASSERT_TRUE(file.contains("messages"));
  tsmpc::test::expect_well_formed(file);
  rec::RunReader r(db);
  EXPECT_EQ(tsmpc::test::expect_run_equals(file, r, "b", *mc::parse_utc_ns(kStartB)), file.at("messages").size());

  EXPECT_EQ(run_analyze({"export", db.string(), "--format", "mcap", "--out", out.string(), "--run", "zz"}, &log), 5);  // no_data
  EXPECT_NE(log.find("zz"), std::string::npos) << log;
  EXPECT_EQ(run_analyze({"export", (dir.path() / "missing.db").string(), "--format", "mcap", "--out", out.string()}, &log), 2);
  EXPECT_NE(log.find("missing.db"), std::string::npos) << log;
  EXPECT_EQ(run_analyze({"export", db.string(), "--format", "mcap", "--out", db.string()}, &log), 2);  // bad_input: the output onto the input
  EXPECT_EQ(run_analyze({"export", db.string(), "--format", "parquet", "--out", out.string()}, &log), 2);
  EXPECT_NE(log.find("parquet"), std::string::npos) << log;
  EXPECT_EQ(run_analyze({"export", db.string(), "--format", "mcap"}, &log), 2);  // no --out
  EXPECT_NE(log.find("--out"), std::string::npos) << log;
}
