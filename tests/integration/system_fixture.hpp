#pragma once
// The fixture of the system-level tests: the eight service processes on a domain of the test's
// own (SystemTest), and the checks of a complete recording. Shared by test_system and test_trust.
#include <gtest/gtest.h>
#include <signal.h>
#include <stdlib.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>

#include <tsmpc/dds/entities.hpp>
#include <tsmpc/dds/qos.hpp>

#include "control/config.hpp"
#include "model/model_file.hpp"
#include "process.hpp"
#include "recording/run_db.hpp"
#include "recording_checks.hpp"
#include "system_test.hpp"

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using tsmpc::test::Process;
namespace tdds = tsmpc::dds;
namespace msg = tsmpc::msg;

namespace {

using tsmpc::test::kBin;
using tsmpc::test::kSystem;
using tsmpc::test::check_complete;

class System : public tsmpc::test::SystemTest {
 protected:
  // Starts the service `name` (tsmpc-<name>; mpc-worker-N: tsmpc-mpc-worker) with `args`.
  Process& start(const std::string& name, std::vector<std::string> args) {
    return start_service({name, tsmpc::test::service_exe(name), std::move(args)});
  }
  std::vector<std::string> common(const std::string& mode, double period) const {
    return tsmpc::test::run_args(domain_, mode, period);
  }
  // The eight processes. plant_extra: e.g. --steps, --wait-for; extra: more arguments by service name.
  void start_system(const std::string& mode = "lockstep", double period = 0.0,
                    std::vector<std::string> plant_extra = {},
                    const std::map<std::string, std::vector<std::string>>& extra = {}) {
    const auto c = common(mode, period);
    for (const auto& s : tsmpc::test::deployment(system_, db_, plant_extra)) {
      auto args = c;
      if (const auto it = extra.find(s.name); it != extra.end()) args.insert(args.end(), it->second.begin(), it->second.end());
      start_service(s, args);
    }
  }

  // tsmpc-sim on system_, then the distributed lockstep run of the same file: the recording is
  // complete and equals the in-process CSV to `tol`. Sets `run` to the recorded run id.
  void expect_system_equals_sim(double tol, std::string& run);
  // `tsmpc-launch up` of deploy/compose.yaml with TSMPC_SYSTEM naming `system` (lockstep): the
  // launcher starts one worker per vertex from the one per-region service, and the recording (V
  // regions per step) equals the in-process loop's to the last bit. It waits only for the
  // launcher's exit.
  void expect_launch_equals_sim(const std::string& system, std::size_t steps, int vertices);

  // A participant of the deployment announced as "gate" (kGate, for a plant's --wait-for):
  // reads the RunEvent topic until a READY whose source is `source` came from any participant
  // (a foreign one, whose READY the plant does not count: dds/run_events.hpp), then writes a
  // READY of its own, which the plant counts. The writer lives until the test ends
  // (TRANSIENT_LOCAL: a plant matched late still gets it).
  static constexpr const char* kGate = "gate";
  void release_gate_after(const std::string& source) {
    gate_ = tdds::Participant::create(domain_, kGate);
    tdds::Reader<msg::RunEvent> events(gate_, tdds::qos::run_event_reader());
    gate_writer_ = std::make_unique<tdds::Writer<msg::RunEvent>>(gate_, tdds::qos::run_event_writer());
    tdds::Waiter w;
    w.attach(events.condition());
    bool seen = false;
    for (const auto until = std::chrono::steady_clock::now() + 60s; !seen && std::chrono::steady_clock::now() < until;) {
      w.wait(until - std::chrono::steady_clock::now());
      msg::RunEvent e;
      while (events.take(e)) seen |= e.kind() == msg::RunEventKind::EVENT_READY && e.source() == source;
    }
    ASSERT_TRUE(seen) << "no READY of '" << source << "' within 60 s";
    msg::RunEvent e;
    e.kind(msg::RunEventKind::EVENT_READY);
    e.source(kGate);
    e.text("after " + source + "'s READY");
    ASSERT_TRUE(gate_writer_->write(e));
  }
  void TearDown() override {
    gate_writer_.reset();
    gate_.reset();
    SystemTest::TearDown();
  }

  std::string system_ = kSystem;
  tdds::ParticipantPtr gate_;
  std::unique_ptr<tdds::Writer<msg::RunEvent>> gate_writer_;
};

// The built-in model (the quad-tilt-wing), which the shipped scenarios fly.
inline const tsmpc::model::Model& qtw_model() {
  static const tsmpc::model::Model m =
      tsmpc::model::parse_model(std::string(tsmpc::control::builtin_model_text()), tsmpc::control::kBuiltinModelSource);
  return m;
}

// tsmpc-sim CSV: header -> column.
std::map<std::string, std::vector<std::string>> read_csv(const std::string& path) {
  std::ifstream f(path);
  std::string line;
  std::getline(f, line);
  std::vector<std::string> names;
  std::stringstream hs(line);
  for (std::string c; std::getline(hs, c, ',');) names.push_back(c);
  std::map<std::string, std::vector<std::string>> cols;
  while (std::getline(f, line)) {
    std::stringstream ls(line);
    std::size_t i = 0;
    for (std::string c; std::getline(ls, c, ',') && i < names.size(); ++i) cols[names[i]].push_back(c);
  }
  return cols;
}

// The recording of `run` equals the in-process loop's CSV (tsmpc-sim --out, 17 digits: exact) to
// `tol` (0: bit for bit), sample for sample: states, memberships, commands and every local control
// of the `steps` steps of a run of model m (its state names are the CSV's columns).
void expect_equal_to_sim(const tsmpc::recording::RunReader& r, const std::string& run, const std::string& csv,
                         const tsmpc::model::Model& m, double tol = 1e-12, std::size_t steps = 100) {
  auto cols = read_csv(csv);
  ASSERT_EQ(cols["step"].size(), steps);
  auto val = [&](const std::string& c, std::size_t k) { return std::stod(cols.at(c).at(k)); };
  const auto st = r.plant_state(run);
  const auto mem = r.membership(run);
  const auto cmd = r.commands(run);
  const auto loc = r.local_control(run);  // ordered by step, region
  const auto nx = static_cast<std::size_t>(m.nx()), nu = static_cast<std::size_t>(m.nu()),
             nv = static_cast<std::size_t>(m.nv());
  ASSERT_EQ(st.size(), steps);
  ASSERT_EQ(mem.size(), steps);
  ASSERT_EQ(cmd.size(), steps);
  ASSERT_EQ(loc.size(), nv * steps);
  for (std::size_t k = 0; k < steps; ++k) {
    ASSERT_EQ(st[k].x.size(), nx);
    ASSERT_EQ(cmd[k].u.size(), nu);
    ASSERT_EQ(mem[k].mu.size(), nv);
    for (std::size_t i = 0; i < nx; ++i) {
      const std::string& name = m.states()[i].name;
      ASSERT_NEAR(st[k].x[i], val(name, k), tol) << name << " step " << k;
      ASSERT_NEAR(st[k].x_true[i], val(name + "_true", k), tol) << "true " << name << " step " << k;
    }
    for (std::size_t i = 0; i < nu; ++i)
      ASSERT_NEAR(st[k].disturbance[i], val("d" + std::to_string(i + 1), k), tol) << "d" << i << " step " << k;
    for (std::size_t j = 0; j < nv; ++j)
      ASSERT_NEAR(mem[k].mu[j], val("mu" + std::to_string(j + 1), k), tol) << "mu step " << k;
    for (std::size_t i = 0; i < nu; ++i)
      ASSERT_NEAR(cmd[k].u[i], val("u" + std::to_string(i + 1), k), tol) << "u step " << k;
    for (std::size_t j = 0; j < nv; ++j) {
      const auto& l = loc[nv * k + j];
      ASSERT_EQ(l.step, static_cast<int64_t>(k));
      ASSERT_EQ(l.region, static_cast<int>(j) + 1);
      for (std::size_t i = 0; i < nu; ++i)
        ASSERT_NEAR(l.u[i], val("oa" + std::to_string(j + 1) + "_u" + std::to_string(i + 1), k), tol)
            << "local u region " << j + 1 << " step " << k;
    }
  }
}

void System::expect_system_equals_sim(double tol, std::string& run) {
  const std::string csv = dir_ + "/sim.csv";
  Process sim("sim", {kBin + "/tsmpc-sim", "--config", system_, "--out", csv, "--quiet"}, dir_ + "/sim.log");
  auto src = sim.wait(60s);
  ASSERT_TRUE(src);
  ASSERT_EQ(*src, 0);
  start_system();
  expect_clean_exit("plant");
  expect_clean_exit("recorder");
  tsmpc::recording::RunReader r(db_);
  run = only_run(r);
  check_complete(r, run, 100);
  expect_equal_to_sim(r, run, csv, *tsmpc::control::load_system_config(system_).model, tol);
}

void System::expect_launch_equals_sim(const std::string& system, std::size_t steps, int vertices) {
  const std::string csv = dir_ + "/sim.csv";
  Process sim("sim", {kBin + "/tsmpc-sim", "--config", system, "--out", csv, "--quiet"}, dir_ + "/sim.log");
  const auto src = sim.wait(60s);
  ASSERT_TRUE(src);
  ASSERT_EQ(*src, 0);
  const std::string project = "tsmpc-it" + std::to_string(vertices) + "-" + std::to_string(domain_);
  auto& up = spawn(project,
                     {kBin + "/tsmpc-launch", "up", "-f", tsmpc::test::kSrc + "/deploy/compose.yaml", "--bin-dir", kBin,
                      "-p", project},
                     {{"TSMPC_SYSTEM", system}, {"TSMPC_DOMAIN", std::to_string(domain_)}, {"TSMPC_MODE", "lockstep"},
                      {"TSMPC_DB", db_}});
  const auto rc = up.wait(300s);
  const std::string log = tsmpc::test::read_file(up.log_file());
  ASSERT_TRUE(rc.has_value()) << "the launcher did not end\n" << tail(log, 6000);
  ASSERT_EQ(*rc, 0) << tail(log, 6000);
  EXPECT_NE(log.find(std::to_string(vertices) + " regions (the model of " + system + ")"), std::string::npos) << log;
  for (int r = 1; r <= vertices; ++r)
    EXPECT_NE(log.find("mpc-oa" + std::to_string(r) + ": started"), std::string::npos) << "mpc-oa" << r;
  EXPECT_EQ(log.find("mpc-oa" + std::to_string(vertices + 1)), std::string::npos);
  // The plant's throughput, for the record (docs/launch.md).
  if (const auto at = log.find(" steps/s)"); at != std::string::npos) {
    const auto from = log.rfind('(', at);
    RecordProperty("plant_steps_per_s", log.substr(from + 1, at - from - 1));
    std::cout << "plant: " << log.substr(log.rfind('\n', at) + 1, log.find('\n', at) - log.rfind('\n', at) - 1) << "\n";
  }
  tsmpc::recording::RunReader r(db_);
  const std::string run = only_run(r);
  check_complete(r, run, steps);
  const auto model = tsmpc::control::load_system_config(system).model;
  ASSERT_EQ(model->nv(), vertices);
  EXPECT_EQ(r.local_control(run).size(), static_cast<std::size_t>(vertices) * steps);
  expect_equal_to_sim(r, run, csv, *model, 0.0, steps);
}

}  // namespace
