// The bridge against real deployments (services/bridge): an independent Foxglove client
// (tests/bridge/foxglove_client.js: @foxglove/ws-protocol, CDR decoded by
// @foxglove/omgidl-serialization against the advertised schema) receives what the recorder
// recorded, nothing of a foreign writer; bad input gets status errors and the bridge goes on; the
// built-in page in headless Chromium ends on the recorded last state. A domain per test;
// synchronised on the bridge's and the clients' output lines and on process exits.
#include <poll.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <set>

#include <nlohmann/json.hpp>

#include <tsmpc/dds/loop_batch.hpp>

#include "system_fixture.hpp"
#include "proc/exit_code.hpp"

namespace {

using nlohmann::json;
namespace proc = tsmpc::proc;
namespace fdds = eprosima::fastdds::dds;
const std::string kForeign = TSMPC_FOREIGN;
const std::string kNodeModules = tsmpc::test::kSrc + "/tests/node/node_modules";
// The foreign participant's id (its ports): with Fast DDS's automatic id, a process's first
// participant takes id 0's ports, the plant's, before the plant starts (docs/operations.md, "A
// foreign participant on the deployment's host"). Within the ids the services' discovery reaches
// (qos::kLocalParticipantIds), outside the services' own; the bridge here takes 55.
constexpr int kForeignId = 54;
constexpr int kBridgeId = 55;
constexpr const char* kWaitFor = "estimator,mpc-worker-1,mpc-worker-2,mpc-worker-3,mpc-worker-4,blender,recorder,bridge";

// Reads `fd` until a line containing `token` (returned), EOF or the timeout (""); what it read
// is appended to `log`.
std::string wait_line(int fd, const std::string& token, std::chrono::milliseconds timeout, std::string& log) {
  const auto until = std::chrono::steady_clock::now() + timeout;
  std::string buf;
  for (;;) {
    for (size_t nl; (nl = buf.find('\n')) != std::string::npos;) {
      const std::string line = buf.substr(0, nl);
      buf.erase(0, nl + 1);
      log += line + "\n";
      if (line.find(token) != std::string::npos) return line;
    }
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(until - std::chrono::steady_clock::now());
    if (left.count() <= 0) return {};
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(left.count())) <= 0) return {};
    char chunk[4096];
    const ssize_t n = ::read(fd, chunk, sizeof chunk);
    if (n <= 0) return {};
    buf.append(chunk, static_cast<size_t>(n));
  }
}

class Bridge : public System {
 protected:
  void page_opened_before_the_run(const std::string& mode, double period);
  // Starts the bridge on a free port and returns it (from its "listening on" line).
  int start_bridge(const std::string& mode, double period, const std::vector<std::string>& extra = {}) {
    proc::Options o;
    o.argv = {kBin + "/tsmpc-bridge", "--port", "0", "--participant-id", std::to_string(kBridgeId)};
    o.argv.insert(o.argv.end(), extra.begin(), extra.end());
    for (const auto& a : common(mode, period)) o.argv.push_back(a);
    o.out = proc::Stream::pipe();
    o.err = proc::Stream::file(dir_ + "/bridge.log");
    bridge_ = proc::Child::spawn(o);
    const std::string line = wait_line(bridge_.stdout_pipe().get(), "listening on", std::chrono::seconds(60), bridge_out_);
    const auto colon = line.find("127.0.0.1:");
    if (colon == std::string::npos) return 0;
    return std::atoi(line.c_str() + colon + 10);
  }
  // A node script of tests/bridge (or an absolute path) with NODE_PATH on tests/node's packages.
  proc::Child& start_node(const std::vector<std::string>& args) {
    proc::Options o;
    o.argv = {"node"};
    o.search_path = true;
    for (const auto& a : args) o.argv.push_back(a);
    o.env["NODE_PATH"] = kNodeModules;
    o.out = proc::Stream::pipe();
    o.err = proc::Stream::file(dir_ + "/node.log");
    // Its own group: what it starts (page_check.js's Chromium) goes with it (Child's reap).
    o.group = proc::Group::own_group;
    o.parent_death_signal = SIGKILL;
    node_ = proc::Child::spawn(o);
    return node_;
  }
  std::string script(const std::string& name) const { return tsmpc::test::kSrc + "/tests/bridge/" + name; }
  void TearDown() override {
    if (HasFailure()) {
      std::cerr << "---- bridge ----\n" << bridge_out_ << tsmpc::test::read_file(dir_ + "/bridge.log");
      std::cerr << "---- node ----\n" << node_out_ << tsmpc::test::read_file(dir_ + "/node.log");
    }
    if (node_.running()) node_.terminate(std::chrono::seconds(5));
    if (bridge_.running()) bridge_.terminate(std::chrono::seconds(5));
    System::TearDown();
  }
  json read_json(const std::string& path) {
    std::ifstream f(path);
    return json::parse(f);
  }

  proc::Child bridge_, node_;
  std::string bridge_out_, node_out_;
};

}  // namespace

// A lockstep run with a foreign commander on the domain, which also forges the recorder's loop
// batches: the independent client, subscribed to every channel before the run, decodes every
// PlantState and Command it gets against the schema the bridge advertised, and each equals the
// recorded row of its step (bit for bit), with the recorder's receive time; it got the last step
// of both (the plant waited for the bridge's READY); no foreign command reached it, neither the
// commands the recorder did not admit nor the forged batches (the bridge's batch reader passes
// admission), and the bridge said so for both in status messages.
TEST_F(Bridge, IndependentClientDecodesWhatWasRecordedAndNothingForeign) {
  const int port = start_bridge("lockstep", 0.0);
  ASSERT_GT(port, 0) << "no listening line";
  const std::string out = dir_ + "/client.json";
  start_node({script("foxglove_client.js"), "run", "ws://127.0.0.1:" + std::to_string(port), out});
  ASSERT_NE(wait_line(node_.stdout_pipe().get(), "subscribed", std::chrono::seconds(60), node_out_), "")
      << "the client never subscribed";
  procs_.push_back(std::make_unique<Process>(
      "foreign",
      std::vector<std::string>{kForeign, "--domain", std::to_string(domain_), "--attack", "--forge-batch", "--readers", "2",
                               "--participant-id", std::to_string(kForeignId)},
      dir_ + "/foreign.log"));
  // The plant waits for the bridge's READY (its readers matched every loop writer), by name:
  // the default --wait-for does not name it; and for the test's gate, opened once the intruder
  // said it is in place (its own READY starts nothing).
  start_system("lockstep", 0.0, {"--wait-for", std::string(kWaitFor) + "," + kGate});
  release_gate_after("intruder");
  expect_clean_exit("plant");
  expect_clean_exit("recorder");
  ASSERT_NE(wait_line(node_.stdout_pipe().get(), "closed", std::chrono::seconds(60), node_out_), "")
      << "the bridge never closed the client at the end of the run";
  ASSERT_TRUE(node_.wait(std::chrono::seconds(30)).value_or(proc::Exit{true, 0}).success());
  const auto b = bridge_.wait(std::chrono::seconds(30));
  ASSERT_TRUE(b && b->success()) << "the bridge did not exit 0 after the run";

  tsmpc::recording::RunReader r(db_);
  const std::string run = only_run(r);
  const auto states = r.plant_state(run);
  const auto cmds = r.commands(run);
  ASSERT_EQ(states.size(), 100u);
  ASSERT_EQ(cmds.size(), 100u);
  // The bridge said it took the recorder's last batch, and the recorder waited for it (recorded).
  int viewed = 0;
  for (const auto& e : r.events(run)) viewed += e.kind == "viewed" && e.source == "bridge";
  EXPECT_EQ(viewed, 1);
  const json got = read_json(out);
  EXPECT_EQ(got["close"]["code"], 1000);
  ASSERT_EQ(got["channels"].size(), 10u);
  const json& gs = got["samples"]["tsmpc/plant_state"];
  const json& gc = got["samples"]["tsmpc/command"];
  // Best effort loses nothing here (shared memory, a bridge that takes on the receive thread);
  // a loss would also be in the bridge's status messages.
  EXPECT_EQ(gs.size(), 100u) << got["statuses"].dump();
  EXPECT_EQ(gc.size(), 100u) << got["statuses"].dump();
  ASSERT_FALSE(gs.empty());
  ASSERT_FALSE(gc.empty());
  for (const auto& s : gs) {
    const size_t k = s["step"].get<size_t>();
    ASSERT_LT(k, states.size());
    EXPECT_EQ(s["run_id"], run);
    for (int i = 0; i < 6; ++i) {
      EXPECT_EQ(s["x"][i].get<double>(), states[k].x[i]) << "step " << k << " x" << i;
      EXPECT_EQ(s["x_true"][i].get<double>(), states[k].x_true[i]) << "step " << k;
    }
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(s["y_des"][i].get<double>(), states[k].ydes[i]) << "step " << k;
      EXPECT_EQ(s["u_prev"][i].get<double>(), states[k].u_prev[i]) << "step " << k;
    }
    EXPECT_EQ(s["t"].get<double>(), states[k].t);
  }
  std::set<size_t> command_steps;
  for (const auto& c : gc) {
    const size_t k = c["step"].get<size_t>();
    ASSERT_LT(k, cmds.size());
    EXPECT_TRUE(command_steps.insert(k).second) << "two commands for step " << k << " (a foreign one?)";
    for (int i = 0; i < 3; ++i) EXPECT_EQ(c["u"][i].get<double>(), cmds[k].u[i]) << "step " << k;
    EXPECT_EQ(c["degraded"].get<bool>(), cmds[k].degraded);
    EXPECT_EQ(c["regions_mask"].get<int64_t>(), cmds[k].regions_mask);
  }
  EXPECT_EQ(gs.back()["step"], 99);
  EXPECT_EQ(gc.back()["step"], 99);
  std::cerr << "client decoded " << gs.size() << " states, " << gc.size() << " commands, "
            << got["samples"]["tsmpc/local_control"].size() << " local controls, "
            << got["samples"]["tsmpc/membership"].size() << " memberships\n";
  const auto reported_foreign = [&](const std::string& topic) {
    for (const auto& st : got["statuses"])
      if (st["message"].get<std::string>().find(topic + ": ") == 0 &&
          st["message"].get<std::string>().find(": 0 samples of writers not admitted") == std::string::npos)
        return true;
    return false;
  };
  EXPECT_TRUE(reported_foreign("tsmpc/command")) << got["statuses"].dump();
  EXPECT_TRUE(reported_foreign("tsmpc/loop_batch")) << got["statuses"].dump();
  // The receive times are the recorder's, as recorded (ns since the epoch).
  const json& times = got["receiveTimes"]["tsmpc/plant_state"];
  ASSERT_EQ(times.size(), gs.size());
  for (size_t i = 0; i < gs.size(); ++i) {
    const size_t k = gs[i]["step"].get<size_t>();
    ASSERT_TRUE(states[k].times.has_value()) << "step " << k;
    EXPECT_EQ(std::stoll(times[i].get<std::string>()), states[k].times->recv_ns) << "step " << k;
  }
}

// A recorded run replayed under a token of its own, with a bridge of that token: the bridge
// gets the loop through the replay's batches (as it does through the recorder's) and the client
// decodes every state of the replayed run, the recorded values under the replay's run id, with the
// RunInfo saying it is a replay; the replay waited for the bridge as a reader of every loop topic
// and for its READY (the whole pass takes about 5 ms at 50x: before the bridge's best-effort
// readers are matched on their side, it would be lost).
TEST_F(Bridge, ReplayIsViewedThroughItsBatches) {
  start_system("lockstep", 0.0);
  expect_clean_exit("plant");
  expect_clean_exit("recorder");
  tsmpc::recording::RunReader r(db_);
  const std::string run = only_run(r);
  const auto states = r.plant_state(run);
  ASSERT_EQ(states.size(), 100u);

  const std::string token = "replay-view-" + std::to_string(::getpid());
  const int port = start_bridge("lockstep", 0.0, {"--deployment", token});
  ASSERT_GT(port, 0);
  const std::string out = dir_ + "/client.json";
  start_node({script("foxglove_client.js"), "run", "ws://127.0.0.1:" + std::to_string(port), out});
  ASSERT_NE(wait_line(node_.stdout_pipe().get(), "subscribed", std::chrono::seconds(60), node_out_), "");
  procs_.push_back(std::make_unique<Process>(
      "replay",
      std::vector<std::string>{kBin + "/tsmpc-replay", db_, "--domain", std::to_string(domain_), "--deployment", token,
                               "--rate", "50", "--wait-readers", "1", "--wait-for", "bridge", "--startup-timeout", "60"},
      dir_ + "/replay.log"));
  expect_clean_exit("replay");
  ASSERT_NE(wait_line(node_.stdout_pipe().get(), "closed", std::chrono::seconds(60), node_out_), "")
      << "the bridge never closed the client after the replayed stop";
  ASSERT_TRUE(node_.wait(std::chrono::seconds(30)).value_or(proc::Exit{true, 0}).success());

  const json got = read_json(out);
  const json& gs = got["samples"]["tsmpc/plant_state"];
  ASSERT_EQ(gs.size(), 100u) << got["statuses"].dump();
  for (const auto& s : gs) {
    const size_t k = s["step"].get<size_t>();
    ASSERT_LT(k, states.size());
    EXPECT_EQ(s["run_id"], run + "-replay-1");
    for (int i = 0; i < 6; ++i) EXPECT_EQ(s["x"][i].get<double>(), states[k].x[i]) << "step " << k;
  }
  EXPECT_EQ(got["samples"]["tsmpc/command"].size(), 100u);
  EXPECT_EQ(got["samples"]["tsmpc/local_control"].size(), 400u);
  ASSERT_FALSE(got["samples"]["tsmpc/run_info"].empty());
  EXPECT_EQ(got["samples"]["tsmpc/run_info"].back()["mode"], "replay");
}

// Garbage text, a JSON non-object, a malformed subscribe, an unknown channel, an unknown
// subscription, an op we do not serve, a binary message, a client that goes mid-frame: each a
// status error (or a closed connection), and a new client is served after them all; the bridge
// then exits 0 on SIGTERM.
TEST_F(Bridge, BadInputGetsStatusErrorsAndTheBridgeGoesOn) {
  const int port = start_bridge("lockstep", 0.0);
  ASSERT_GT(port, 0);
  const std::string out = dir_ + "/bad.json";
  start_node({script("foxglove_client.js"), "bad", "ws://127.0.0.1:" + std::to_string(port), out});
  const auto rc = node_.wait(std::chrono::seconds(60));
  ASSERT_TRUE(rc && rc->success()) << "the bad-input client did not finish";
  const json got = read_json(out);
  const auto only = [&](const char* key) {
    const json& s = got[key];
    EXPECT_TRUE(s["serverInfo"].get<bool>()) << key;
    EXPECT_EQ(s["channels"], 10) << key;
    EXPECT_EQ(s["statuses"].size(), 1u) << key;
    EXPECT_EQ(s["statuses"][0]["level"], 2) << key;
    return s["statuses"][0]["message"].get<std::string>();
  };
  EXPECT_EQ(only("garbage"), "bad message: not JSON");
  EXPECT_EQ(only("notObject"), "bad message: not a JSON object");
  EXPECT_EQ(only("malformedSubscribe"), "bad message: subscribe: subscriptions[0].id is not an unsigned 32-bit integer");
  EXPECT_EQ(only("unknownChannel"), "subscribe: unknown channel 999");
  EXPECT_EQ(only("unknownSubscription"), "unsubscribe: unknown subscription 42");
  EXPECT_EQ(only("unsupportedOp"), "op \"advertise\" is not supported by this server (read-only: subscribe and unsubscribe)");
  EXPECT_EQ(only("binary"), "binary message of 5 bytes refused: this server is read-only (no clientPublish)");
  EXPECT_EQ(got["halfFrame"], "HTTP/1.1 101 Switching Protocols");
  EXPECT_EQ(only("after"), "subscribe: subscription id 7 is already in use");
  ASSERT_TRUE(bridge_.running()) << "the bridge died of bad input";
  const auto ex = bridge_.terminate(std::chrono::seconds(10));
  EXPECT_TRUE(ex.success()) << "exit " << ex.code();
}

// What each panel of the page must show, read off its canvas (page_check.js): the series'
// colours (the page's palette, services/bridge/www/view.js) in the plot area, and in its first
// tenth, the run's first second, so that a page opened late has the run from step 0 too (the
// bridge's history). Drawn in order, a series hides those it coincides with: in the faults panel
// the degraded-commands line covers the missed-periods line wherever both counts are equal (0 on
// an unloaded run), so only the top one is required there.
void expect_series_drawn(const json& got, const std::string& opened) {
  const std::string blue = "#1f77b4", red = "#d62728", green = "#2ca02c", purple = "#9467bd", orange = "#ff7f0e";
  const std::vector<std::pair<std::string, std::vector<std::string>>> panels = {
      {"y1", {blue, red}}, {"y2", {blue, red}}, {"y3", {blue, red}},
      {"u", {blue, red, green}}, {"mu", {blue, red, green, purple}}, {"faults", {orange}}};
  for (const std::string part : {"pixels", "head"}) {
    const json& pixels = got[part];
    for (const auto& [panel, colours] : panels) {
      ASSERT_TRUE(pixels.contains(panel)) << "no canvas " << panel << " (" << opened << ")";
      for (const auto& c : colours)
        EXPECT_GT(pixels[panel][c].get<int>(), 20)
            << "panel " << panel << " draws no series of colour " << c << (part == "head" ? " in its first tenth" : "")
            << " (" << opened << "): " << pixels[panel].dump();
    }
  }
}

// The default scenario (100 steps) with the bridge, in realtime at its Ts (100 ms: 10 s) and in
// lockstep (as fast as the loop goes); the built-in page, loaded in headless Chromium before the
// run, ends on what the recording ends with: its last plotted y, y_des and u are the last
// recorded state's x1, x3, x5, its y_des and the last recorded command (exactly), its status line
// names the run, the mode and the last step, and every panel draws every series. The realtime
// run's screenshot goes to TSMPC_VIEW_SHOT when set (docs/view.md's picture), else into the
// test's directory.
void Bridge::page_opened_before_the_run(const std::string& mode, double period) {
  const int port = start_bridge(mode, period);
  ASSERT_GT(port, 0);
  const std::string out = dir_ + "/page.json";
  const char* shot_env = mode == "realtime" ? ::getenv("TSMPC_VIEW_SHOT") : nullptr;
  const std::string shot = shot_env ? shot_env : dir_ + "/page.png";
  start_node({script("page_check.js"), "http://127.0.0.1:" + std::to_string(port) + "/", out, shot});
  ASSERT_NE(wait_line(node_.stdout_pipe().get(), "subscribed", std::chrono::seconds(90), node_out_), "")
      << "the page never subscribed";
  start_system(mode, period, {"--wait-for", kWaitFor});
  expect_clean_exit("plant");
  expect_clean_exit("recorder");
  const auto rc = node_.wait(std::chrono::seconds(60));
  ASSERT_TRUE(rc && rc->success()) << "the page check did not finish";
  const auto b = bridge_.wait(std::chrono::seconds(30));
  ASSERT_TRUE(b && b->success());

  tsmpc::recording::RunReader r(db_);
  const std::string run = only_run(r);
  const auto states = r.plant_state(run);
  const auto cmds = r.commands(run);
  ASSERT_FALSE(states.empty());
  ASSERT_FALSE(cmds.empty());
  const json got = read_json(out);
  const json& last = got["last"];
  const auto& s = states.back();
  EXPECT_EQ(last["step"].get<int64_t>(), s.step);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(last["y"][i].get<double>(), s.x[2 * i]) << "y" << i + 1;
    EXPECT_EQ(last["y_des"][i].get<double>(), s.ydes[i]) << "y_des" << i + 1;
    EXPECT_EQ(last["u"][i].get<double>(), cmds.back().u[i]) << "u" << i + 1;
  }
  const std::string status = got["status"].get<std::string>();
  EXPECT_NE(status.find("run " + run), std::string::npos) << status;
  EXPECT_NE(status.find("mode " + mode), std::string::npos) << status;
  EXPECT_NE(status.find("step " + std::to_string(s.step)), std::string::npos) << status;
  EXPECT_TRUE(std::filesystem::file_size(shot) > 10000) << "screenshot " << shot;
  expect_series_drawn(got, "opened before the " + mode + " run");
  std::cerr << "page: " << status << ", " << got["state"]["samples"] << " samples decoded; pixels "
            << got["pixels"].dump() << "\n";
}

TEST_F(Bridge, PageInHeadlessChromiumEndsOnTheRecordedLastState) { page_opened_before_the_run("realtime", 0.1); }

TEST_F(Bridge, PageOpenedBeforeALockstepRunDrawsEveryPanel) { page_opened_before_the_run("lockstep", 0.0); }

// The page opened in the middle of a realtime run (once the plant's 10th command was seen, the
// run's first tenth past): the bridge gives it the run's RunInfo first (durable), then the run so
// far (its history), so every topic is on the time axis from step 0, every panel draws every
// series from the run's start, and it ends on the recorded last state.
TEST_F(Bridge, PageOpenedMidRunDrawsEveryPanel) {
  const int port = start_bridge("realtime", 0.1);
  ASSERT_GT(port, 0);
  start_system("realtime", 0.1, {"--wait-for", kWaitFor});
  {
    auto part = tdds::Participant::create(domain_, "observer");
    tdds::Reader<msg::Command> cr(
        part, tdds::qos::command_reader(tdds::Mode::realtime, std::chrono::milliseconds(100), tdds::qos::RealtimeLoop{}));
    tdds::Waiter w;
    w.attach(cr.condition());
    uint32_t step = 0;
    for (const auto until = std::chrono::steady_clock::now() + 60s; step < 10 && std::chrono::steady_clock::now() < until;) {
      w.wait(until - std::chrono::steady_clock::now());
      msg::Command c;
      while (cr.take(c)) step = std::max(step, c.step());
    }
    ASSERT_GE(step, 10u) << "the run never reached step 10";
  }
  const std::string out = dir_ + "/page.json";
  const char* shot_env = ::getenv("TSMPC_VIEW_SHOT_LATE");
  start_node({script("page_check.js"), "http://127.0.0.1:" + std::to_string(port) + "/", out,
              shot_env ? shot_env : dir_ + "/page.png"});
  ASSERT_NE(wait_line(node_.stdout_pipe().get(), "subscribed", std::chrono::seconds(90), node_out_), "")
      << "the page never subscribed";
  expect_clean_exit("plant");
  expect_clean_exit("recorder");
  const auto rc = node_.wait(std::chrono::seconds(60));
  ASSERT_TRUE(rc && rc->success()) << "the page check did not finish";
  ASSERT_TRUE(bridge_.wait(std::chrono::seconds(30)).value_or(proc::Exit{true, 1}).success());
  tsmpc::recording::RunReader r(db_);
  const auto states = r.plant_state(only_run(r));
  ASSERT_FALSE(states.empty());
  const json got = read_json(out);
  EXPECT_EQ(got["last"]["step"].get<int64_t>(), states.back().step);
  expect_series_drawn(got, "opened mid-run");
  std::cerr << "page opened mid-run: " << got["status"].get<std::string>() << "; pixels " << got["pixels"].dump()
            << "; first tenth " << got["head"].dump() << "\n";
}

// The bridge's readers (participant tsmpc-bridge, qos::observer_reader, qos::loop_batch_reader)
// match their writers (a state writer, the recorder's batch writer) but never count towards a
// start-up, and no writer waits for them (best effort; the batches KEEP_LAST).
TEST_F(Bridge, ObserverReadersMatchButNeverCountAtStartUp) {
  const auto mode = tdds::Mode::lockstep;
  auto plant = tdds::Participant::create(domain_, "tsmpc-plant");
  tdds::Writer<msg::PlantState> w(plant, tdds::qos::plant_state_writer(mode, {}, tdds::qos::RealtimeLoop{}));
  auto bridge = tdds::Participant::create(domain_, "tsmpc-bridge");
  const auto q = tdds::qos::observer_reader(tdds::qos::plant_state_reader(mode, {}, tdds::qos::RealtimeLoop{}));
  EXPECT_EQ(q.reliability().kind, fdds::BEST_EFFORT_RELIABILITY_QOS);
  EXPECT_EQ(q.durability().kind, fdds::VOLATILE_DURABILITY_QOS);
  EXPECT_EQ(q.history().kind, fdds::KEEP_LAST_HISTORY_QOS);
  EXPECT_EQ(q.history().depth, tdds::qos::kObserverDepth);
  tdds::Reader<msg::PlantState> rb(bridge, q);
  auto est = tdds::Participant::create(domain_, "tsmpc-estimator");
  tdds::Reader<msg::PlantState> re(est, tdds::qos::plant_state_reader(mode, {}, tdds::qos::RealtimeLoop{}));
  tdds::Waiter wait;
  wait.attach(w.condition(fdds::StatusMask::publication_matched()));
  wait.attach(rb.condition(fdds::StatusMask::subscription_matched()));
  wait.attach(re.condition(fdds::StatusMask::subscription_matched()));
  while (w.matched_participants().size() < 2 || rb.matched() < 1 || re.matched() < 1)
    ASSERT_FALSE(wait.wait(10s).empty()) << "the readers never matched";
  EXPECT_EQ(w.matched(), 2);
  EXPECT_EQ(w.matched_in_deployment(), 1) << "the bridge's reader was counted";
  EXPECT_TRUE(tdds::admission::is_observer("bridge"));
  EXPECT_FALSE(tdds::admission::is_observer("recorder"));

  // The loop batches: BEST_EFFORT and KEEP_LAST (never block the recorder), never counted either.
  auto recorder = tdds::Participant::create(domain_, "tsmpc-recorder");
  tdds::LoopBatchWriter batches(recorder);
  const auto bq = tdds::qos::loop_batch_reader();
  EXPECT_EQ(bq.reliability().kind, fdds::BEST_EFFORT_RELIABILITY_QOS);
  EXPECT_EQ(bq.history().kind, fdds::KEEP_LAST_HISTORY_QOS);
  EXPECT_EQ(tdds::qos::loop_batch_writer().history().kind, fdds::KEEP_LAST_HISTORY_QOS);
  EXPECT_EQ(bq.durability().kind, fdds::VOLATILE_DURABILITY_QOS);
  tdds::Reader<msg::LoopBatch> rbb(bridge, bq);
  tdds::Waiter wb;
  wb.attach(batches.matched_condition());
  wb.attach(rbb.condition(fdds::StatusMask::subscription_matched()));
  // Both sides: the test ends (and deletes the reader) only once the reader's side of the match
  // is done too; Fast DDS 2.9.1 crashed in EDP::pairing_remote_writer_with_local_reader once
  // when the reader went away while its side was still pairing.
  while (batches.matched() < 1 || rbb.matched() < 1)
    ASSERT_FALSE(wb.wait(10s).empty()) << "the batch reader never matched";
  EXPECT_TRUE(batches.greet()) << "a matched reader";
}

// The statuses' counts for one topic: samples dropped for the client (the drop reports) and lost
// before the bridge (its "not forwarded" lines, each a running total).
struct TopicAccount {
  uint64_t dropped = 0, lost = 0;
};
TopicAccount account(const json& statuses, const std::string& topic) {
  TopicAccount a;
  for (const auto& st : statuses) {
    const std::string m = st["message"].get<std::string>();
    if (m.rfind("client too slow: dropped the oldest", 0) == 0) {
      const auto at = m.find(" of " + topic);
      if (at == std::string::npos) continue;
      auto start = m.rfind(' ', at - 1);
      a.dropped += std::stoull(m.substr(start + 1, at - start - 1));
    } else if (m.rfind(topic + ": ", 0) == 0) {
      const auto at = m.find(" lost before the bridge");
      if (at == std::string::npos) continue;
      const auto start = m.rfind(", ", at);
      a.lost = std::stoull(m.substr(start + 2, at - start - 2));
    }
  }
  return a;
}

// A client that stops reading (SIGSTOP) during a 2000-step lockstep run, with a 64-sample queue
// per topic and instance, 16 KiB in the WebSocket library's queue and a 64 KiB socket buffer
// (together far less than the run's 14,000 loop samples, so the queues overflow however fast the
// host), and resumes once the recorder is gone: the run completes and is recorded whole (the loop
// never waits for the client); samples were dropped for the client, yet of every loop topic it
// gets the newest, the run's last step (each region's, for the local controls: the bridge closes
// it only once what it held for it went to its socket), and the statuses account for every
// sample: received + dropped for it + lost before the bridge = what the run wrote. Which topics
// overflow depends on the host's speed, so no topic is required to. --close-timeout is long: this
// test is about what arrives, the bound's own test is the next one.
TEST_F(Bridge, StalledClientLosesItsOldestSamplesAndGetsTheRunsEnd) {
  const int port = start_bridge("lockstep", 0.0, {"--queue", "64", "--send-buffer", "16384", "--socket-buffer", "65536",
                                                  "--close-timeout", "120"});
  ASSERT_GT(port, 0);
  const std::string out = dir_ + "/client.json";
  start_node({script("foxglove_client.js"), "run", "ws://127.0.0.1:" + std::to_string(port), out});
  ASSERT_NE(wait_line(node_.stdout_pipe().get(), "subscribed", std::chrono::seconds(60), node_out_), "");
  ASSERT_TRUE(node_.signal(SIGSTOP));
  start_system("lockstep", 0.0, {"--wait-for", kWaitFor, "--steps", "2000"});
  expect_clean_exit("plant");
  expect_clean_exit("recorder");
  ASSERT_TRUE(node_.signal(SIGCONT));
  ASSERT_NE(wait_line(node_.stdout_pipe().get(), "closed", std::chrono::seconds(120), node_out_), "");
  ASSERT_TRUE(node_.wait(std::chrono::seconds(30)).value_or(proc::Exit{true, 0}).success());
  const auto b = bridge_.wait(std::chrono::seconds(30));
  ASSERT_TRUE(b && b->success());

  tsmpc::recording::RunReader r(db_);
  const std::string run = only_run(r);
  check_complete(r, run, 2000);
  const auto states = r.plant_state(run);
  const json got = read_json(out);
  EXPECT_EQ(got["close"]["code"], 1000) << "a clean close, after everything held for the client";
  const json& statuses = got["statuses"];
  uint64_t dropped = 0;
  for (const auto& [topic, written] : std::vector<std::pair<std::string, size_t>>{
           {"tsmpc/plant_state", 2000}, {"tsmpc/membership", 2000}, {"tsmpc/local_control", 8000}, {"tsmpc/command", 2000}}) {
    const json& g = got["samples"][topic];
    ASSERT_FALSE(g.empty()) << topic;
    const TopicAccount a = account(statuses, topic);
    dropped += a.dropped;
    EXPECT_EQ(g.size() + a.dropped + a.lost, written) << topic << ": received " << g.size() << ", dropped "
                                                      << a.dropped << ", lost " << a.lost << ": " << statuses.dump();
    std::set<int64_t> last_regions;
    for (const auto& s : g)
      if (s["step"] == 1999) last_regions.insert(s.value("region", 0));
    EXPECT_EQ(last_regions.size(), topic == "tsmpc/local_control" ? 4u : 1u)
        << topic << ": the newest sample (step 1999) is kept: " << statuses.dump();
    std::cerr << "stalled client: " << topic << " received " << g.size() << " of " << written << " (" << a.dropped
              << " dropped, " << a.lost << " lost before the bridge)\n";
  }
  EXPECT_GT(dropped, 0u) << "nothing was dropped: the client did not stall the bridge's queues";
  for (const auto& s : got["samples"]["tsmpc/plant_state"]) {
    const size_t k = s["step"].get<size_t>();
    ASSERT_LT(k, states.size());
    EXPECT_EQ(s["x"][0].get<double>(), states[k].x[0]) << "step " << k;
  }
}

// A client that stalls and never resumes: the bridge does not wait for it beyond --close-timeout
// after the run's end; it exits by itself and its log says what it dropped for that client.
TEST_F(Bridge, ClientThatNeverResumesIsDroppedAtTheCloseTimeout) {
  const int port = start_bridge("lockstep", 0.0, {"--queue", "64", "--socket-buffer", "65536", "--close-timeout", "1"});
  ASSERT_GT(port, 0);
  const std::string out = dir_ + "/client.json";
  start_node({script("foxglove_client.js"), "run", "ws://127.0.0.1:" + std::to_string(port), out});
  ASSERT_NE(wait_line(node_.stdout_pipe().get(), "subscribed", std::chrono::seconds(60), node_out_), "");
  ASSERT_TRUE(node_.signal(SIGSTOP));
  start_system("lockstep", 0.0, {"--wait-for", kWaitFor, "--steps", "2000"});
  expect_clean_exit("plant");
  expect_clean_exit("recorder");
  const auto b = bridge_.wait(std::chrono::seconds(60));
  ASSERT_TRUE(b && b->success()) << "the bridge waited for a stalled client beyond its bound";
  const std::string log = tsmpc::test::read_file(dir_ + "/bridge.log");
  EXPECT_NE(log.find("not done within --close-timeout 1 s: cut, "), std::string::npos) << log;
  EXPECT_NE(log.find("dropped while it was too slow"), std::string::npos) << log;
  tsmpc::recording::RunReader r(db_);
  check_complete(r, only_run(r), 2000);
  ASSERT_TRUE(node_.signal(SIGCONT));
}

// An address beyond loopback is refused (bad_input, naming the address and the flag) unless
// --allow-remote says so; an address that is not one is bad input too, named.
TEST_F(Bridge, AddressBeyondLoopbackNeedsAllowRemote) {
  proc::Options o;
  o.argv = {kBin + "/tsmpc-bridge", "--domain", std::to_string(domain_), "--address", "0.0.0.0"};
  o.out = proc::Stream::pipe();
  o.err = proc::Stream::to_stdout();
  auto r = proc::run(o, std::chrono::seconds(60));
  EXPECT_EQ(r.exit.code(), tsmpc::to_int(tsmpc::ExitCode::bad_input)) << r.out;
  EXPECT_NE(r.out.find("--address 0.0.0.0 is beyond loopback"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--allow-remote"), std::string::npos) << r.out;
  o.argv = {kBin + "/tsmpc-bridge", "--domain", std::to_string(domain_), "--address", "no.such.address", "--allow-remote"};
  r = proc::run(o, std::chrono::seconds(60));
  EXPECT_EQ(r.exit.code(), tsmpc::to_int(tsmpc::ExitCode::bad_input)) << r.out;
  EXPECT_NE(r.out.find("--address no.such.address is not an IP address"), std::string::npos) << r.out;
}
