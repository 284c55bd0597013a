#pragma once
// The independent reading of an MCAP export (read_mcap.mjs: @mcap/core's indexed and stream
// readers, @foxglove/omgidl-serialization) and its comparison with the run database it came
// from, message by message. Shared by the MCAP tests of an in-process and a recorded run.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <tuple>
#include <vector>

#include <nlohmann/json.hpp>

#include <tsmpc/dds/topics.hpp>

#include "proc/process.hpp"
#include "recording/run_config.hpp"
#include "recording/run_db.hpp"

namespace tsmpc::test {

namespace fs = std::filesystem;
using nlohmann::json;

inline const std::string kReadMcap = std::string(TSMPC_SOURCE_DIR) + "/tests/mcap/read_mcap.mjs";

// node (from PATH) read_mcap.mjs FILE; fails the test when it does not exit 0.
inline json read_with_node(const fs::path& file) {
  proc::Options o;
  o.argv = {"node", kReadMcap, file.string()};
  o.search_path = true;
  o.out = proc::Stream::pipe();
  o.err = proc::Stream::to_stdout();
  const auto r = proc::run(o, std::chrono::seconds(120));
  EXPECT_EQ(r.exit.code(), 0) << r.out;
  if (r.exit.code() != 0) return json::object();
  return json::parse(r.out);
}

// An unsigned integer field: the reader writes a 64-bit one as a decimal string (a JavaScript
// BigInt), a narrower one as a number.
inline std::uint64_t as_u64(const json& j) {
  return j.is_string() ? std::stoull(j.get<std::string>()) : j.get<std::uint64_t>();
}

inline void expect_array(const json& j, const std::vector<double>& want, const std::string& what) {
  ASSERT_TRUE(j.is_array()) << what;
  ASSERT_EQ(j.size(), want.size()) << what;
  for (std::size_t i = 0; i < want.size(); ++i) EXPECT_EQ(j[i].get<double>(), want[i]) << what << "[" << i << "]";
}

// Whole-file checks: every channel omgidl/cdr with the IDL type of its topic, statistics and
// stream reader agreeing with the indexed reader, zstd chunks with message indexes, the Data End
// CRC equal to the CRC the reader computes, log times in order, XCDR1 little-endian payloads.
inline void expect_well_formed(const json& file) {
  const auto& s = file.at("summary");
  const std::map<std::string, std::string> types{
      {dds::topic::run_info, "tsmpc::msg::RunInfo"},         {dds::topic::controller_config, "tsmpc::msg::ControllerConfig"},
      {dds::topic::plant_state, "tsmpc::msg::PlantState"},   {dds::topic::membership, "tsmpc::msg::Membership"},
      {dds::topic::local_control, "tsmpc::msg::LocalControl"}, {dds::topic::command, "tsmpc::msg::Command"},
      {dds::topic::run_event, "tsmpc::msg::RunEvent"},       {dds::topic::run_diagnostic, "tsmpc::msg::RunEvent"}};
  ASSERT_EQ(s.at("channels").size(), types.size());
  for (const auto& c : s.at("channels")) {
    const auto topic = c.at("topic").get<std::string>();
    ASSERT_TRUE(types.count(topic)) << topic;
    EXPECT_EQ(c.at("schemaName"), types.at(topic));
    EXPECT_EQ(c.at("schemaEncoding"), "omgidl");
    EXPECT_EQ(c.at("messageEncoding"), "cdr");
  }
  const auto& msgs = file.at("messages");
  EXPECT_EQ(s.at("statistics").at("messageCount").get<std::string>(), std::to_string(msgs.size()));
  EXPECT_EQ(s.at("streamMessages").get<std::size_t>(), msgs.size());
  EXPECT_NE(s.at("summaryCrc").get<std::uint32_t>(), 0u);
  EXPECT_NE(s.at("dataSectionCrc").get<std::uint32_t>(), 0u);
  EXPECT_EQ(s.at("dataSectionCrc"), s.at("dataSectionCrcComputed"));
  ASSERT_FALSE(s.at("chunks").empty());
  for (const auto& c : s.at("chunks")) {
    EXPECT_EQ(c.at("compression"), "zstd");
    EXPECT_GT(c.at("messageIndexChannels").get<int>(), 0);
  }
  std::uint64_t last = 0;
  for (const auto& m : msgs) {
    const auto t = std::stoull(m.at("logTime").get<std::string>());
    EXPECT_GE(t, last) << m.dump();
    last = t;
    EXPECT_EQ(m.at("encapsulation"), json::array({0, 1, 0, 0})) << m.at("topic");
  }
}

// The messages of `run` on `topic`, in file order.
inline std::vector<json> of(const json& file, const std::string& run, const std::string& topic) {
  std::vector<json> out;
  for (const auto& m : file.at("messages"))
    if (m.at("topic") == topic && m.at("message").at("run_id") == run) out.push_back(m);
  return out;
}

// What a row's message times must be: the recorded ones, or (no recorded times)
// started_at + step * Ts, computed here from the run's own started_at and configuration.
struct Times {
  std::int64_t base_ns = 0;
  double ts = 0;
  void expect(const json& m, const std::optional<recording::SampleTimes>& t, std::int64_t step) const {
    if (t) {
      EXPECT_EQ(m.at("logTime").get<std::string>(), std::to_string(t->recv_ns)) << m.at("topic");
      EXPECT_EQ(m.at("publishTime").get<std::string>(), std::to_string(t->src_ns)) << m.at("topic");
    } else {
      const auto want = base_ns + static_cast<std::int64_t>(std::llround(static_cast<double>(step) * ts * 1e9));
      EXPECT_EQ(m.at("logTime").get<std::string>(), std::to_string(want)) << m.at("topic") << " step " << step;
      EXPECT_EQ(m.at("publishTime"), m.at("logTime"));
    }
  }
};

// Every row of `run` is one message equal to it (field by field, doubles exactly), with the
// row's times; returns the number of messages of the run. `base_ns`: started_at in ns.
inline std::size_t expect_run_equals(const json& file, const recording::RunReader& r, const std::string& run,
                                     std::int64_t base_ns) {
  const auto info = r.find_run(run);
  EXPECT_TRUE(info.has_value());
  if (!info) return 0;
  const auto cfg = recording::RunConfig::from_json(info->config_json);
  const Times times{base_ns, cfg && cfg->ts ? *cfg->ts : 0.0};
  std::size_t n = 0;

  const auto infos = of(file, run, dds::topic::run_info);
  EXPECT_EQ(infos.size(), 1u);
  if (infos.size() == 1) {
    const auto& m = infos[0].at("message");
    EXPECT_EQ(m.at("mode"), info->mode);
    EXPECT_EQ(m.at("scenario"), info->scenario);
    EXPECT_EQ(m.at("started_at"), info->started_at);
    EXPECT_EQ(m.at("config_json"), info->config_json);
    EXPECT_EQ(m.at("ts").get<double>(), times.ts);
    if (cfg && cfg->steps) EXPECT_EQ(m.at("steps").get<std::int64_t>(), *cfg->steps);
    ++n;
  }

  const auto states = r.plant_state(run);
  const auto ms = of(file, run, dds::topic::plant_state);
  EXPECT_EQ(ms.size(), states.size());
  for (std::size_t i = 0; i < std::min(ms.size(), states.size()); ++i) {
    const auto& s = states[i];
    const auto& m = ms[i].at("message");
    const std::string what = "plant_state step " + std::to_string(s.step);
    EXPECT_EQ(m.at("step").get<std::int64_t>(), s.step) << what;
    EXPECT_EQ(m.at("t").get<double>(), s.t) << what;
    expect_array(m.at("x"), s.x, what + " x");
    expect_array(m.at("x_prev"), i > 0 && states[i - 1].step == s.step - 1 ? states[i - 1].x : s.x, what + " x_prev");
    expect_array(m.at("u_prev"), s.u_prev, what + " u_prev");
    expect_array(m.at("y_des"), s.ydes, what + " y_des");
    expect_array(m.at("x_true"), s.x_true, what + " x_true");
    expect_array(m.at("disturbance"), s.disturbance, what + " disturbance");
    times.expect(ms[i], s.times, s.step);
  }
  n += ms.size();

  const auto mems = r.membership(run);
  const auto mm = of(file, run, dds::topic::membership);
  EXPECT_EQ(mm.size(), mems.size());
  for (std::size_t i = 0; i < std::min(mm.size(), mems.size()); ++i) {
    const auto& m = mm[i].at("message");
    const std::string what = "membership step " + std::to_string(mems[i].step);
    EXPECT_EQ(m.at("step").get<std::int64_t>(), mems[i].step) << what;
    expect_array(m.at("theta"), mems[i].theta, what + " theta");
    expect_array(m.at("mu"), mems[i].mu, what + " mu");
    EXPECT_EQ(m.at("outside").get<bool>(), mems[i].outside) << what;
    times.expect(mm[i], mems[i].times, mems[i].step);
  }
  n += mm.size();

  std::map<std::pair<int, std::string>, int> strength;
  const auto configs = r.controller_configs(run);
  for (const auto& c : configs) strength[{c.region, c.controller_id}] = c.strength;
  const auto cm = of(file, run, dds::topic::controller_config);
  EXPECT_EQ(cm.size(), configs.size());
  using Cfg = std::tuple<int, std::string, std::string, int, int, std::vector<double>, int>;
  std::multiset<Cfg> want_cfg, got_cfg;
  for (const auto& c : configs)
    want_cfg.insert({c.region, c.controller_id, c.method, c.nc, c.np, json::parse(c.lambda_json).get<std::vector<double>>(),
                     c.strength});
  for (const auto& j : cm) {
    const auto& m = j.at("message");
    got_cfg.insert({m.at("region").get<int>(), m.at("controller_id").get<std::string>(),
                    dds::to_string(static_cast<msg::Method>(m.at("method").get<int>())), m.at("nc").get<int>(),
                    m.at("np").get<int>(), m.at("lambda").get<std::vector<double>>(), m.at("strength").get<int>()});
    EXPECT_EQ(m.at("ts").get<double>(), times.ts);
  }
  EXPECT_TRUE(got_cfg == want_cfg) << "controller configurations differ";
  n += cm.size();

  const auto locals = r.local_control(run);  // by step, region, controller id
  auto lm = of(file, run, dds::topic::local_control);
  EXPECT_EQ(lm.size(), locals.size());
  std::stable_sort(lm.begin(), lm.end(), [](const json& a, const json& b) {
    const auto& x = a.at("message");
    const auto& y = b.at("message");
    return std::make_tuple(x.at("step").get<std::int64_t>(), x.at("region").get<int>(), x.at("controller_id").get<std::string>()) <
           std::make_tuple(y.at("step").get<std::int64_t>(), y.at("region").get<int>(), y.at("controller_id").get<std::string>());
  });
  for (std::size_t i = 0; i < std::min(lm.size(), locals.size()); ++i) {
    const auto& l = locals[i];
    const auto& m = lm[i].at("message");
    const std::string what = "local_control step " + std::to_string(l.step) + " region " + std::to_string(l.region);
    EXPECT_EQ(m.at("step").get<std::int64_t>(), l.step) << what;
    EXPECT_EQ(m.at("region").get<int>(), l.region) << what;
    EXPECT_EQ(m.at("controller_id"), l.controller_id) << what;
    expect_array(m.at("u"), l.u, what + " u");
    expect_array(m.at("du"), l.du, what + " du");
    EXPECT_EQ(m.at("qp_status").get<int>(), l.status) << what;
    EXPECT_EQ(m.at("iterations").get<int>(), l.iterations) << what;
    EXPECT_EQ(m.at("solve_us").get<double>(), l.solve_us) << what;
    EXPECT_EQ(m.at("strength").get<int>(), strength.at({l.region, l.controller_id})) << what;
    times.expect(lm[i], l.times, l.step);
  }
  n += lm.size();

  const auto cmds = r.commands(run);
  const auto km = of(file, run, dds::topic::command);
  EXPECT_EQ(km.size(), cmds.size());
  for (std::size_t i = 0; i < std::min(km.size(), cmds.size()); ++i) {
    const auto& m = km[i].at("message");
    const std::string what = "command step " + std::to_string(cmds[i].step);
    EXPECT_EQ(m.at("step").get<std::int64_t>(), cmds[i].step) << what;
    expect_array(m.at("u"), cmds[i].u, what + " u");
    EXPECT_EQ(as_u64(m.at("regions_mask")), static_cast<std::uint64_t>(cmds[i].regions_mask)) << what;
    EXPECT_EQ(m.at("degraded").get<bool>(), cmds[i].degraded) << what;
    times.expect(km[i], cmds[i].times, cmds[i].step);
  }
  n += km.size();

  // Events: every row whose kind is a RunEventKind, on run_event or (per-step kinds) run_diagnostic,
  // with its times.
  std::multiset<std::string> want_ev, got_ev;
  for (const auto& e : r.events(run)) {
    int k = -1;
    for (int i = 0; i <= static_cast<int>(dds::kLastRunEventKind); ++i)
      if (e.kind == dds::to_string(static_cast<msg::RunEventKind>(i))) k = i;
    if (k < 0) {
      EXPECT_EQ(e.source, "recorder") << e.kind;  // only the recorder's verdicts are no sample
      continue;
    }
    const char* topic =
        dds::is_diagnostic(static_cast<msg::RunEventKind>(k)) ? dds::topic::run_diagnostic : dds::topic::run_event;
    const auto c = e.change.value_or(recording::ControllerChange{0, "", "", 0});
    const auto at = std::to_string(times.base_ns + std::llround(static_cast<double>(e.step) * times.ts * 1e9));
    const std::string t = e.times ? std::to_string(e.times->recv_ns) + "/" + std::to_string(e.times->src_ns) : at + "/" + at;
    want_ev.insert(std::string(topic) + "|" + std::to_string(e.step) + "|" + std::to_string(k) + "|" + e.source + "|" +
                   e.text + "|" + std::to_string(c.region) + "|" + c.from + "|" + c.to + "|" +
                   std::to_string(c.strength) + "|" + t);
  }
  for (const char* topic : {dds::topic::run_event, dds::topic::run_diagnostic})
    for (const auto& j : of(file, run, topic)) {
      const auto& m = j.at("message");
      got_ev.insert(std::string(topic) + "|" + std::to_string(m.at("step").get<std::int64_t>()) + "|" +
                    std::to_string(m.at("kind").get<int>()) + "|" + m.at("source").get<std::string>() + "|" +
                    m.at("text").get<std::string>() + "|" + std::to_string(m.at("region").get<int>()) + "|" +
                    m.at("from_controller").get<std::string>() + "|" + m.at("to_controller").get<std::string>() + "|" +
                    std::to_string(m.at("strength").get<int>()) + "|" + j.at("logTime").get<std::string>() + "/" +
                    j.at("publishTime").get<std::string>());
    }
  EXPECT_EQ(got_ev, want_ev);
  n += got_ev.size();
  return n;
}

}  // namespace tsmpc::test
