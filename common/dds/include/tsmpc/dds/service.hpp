#pragma once
// What every service shares: the common CLI options, the participant, the RunEvent writer,
// refusals (logged, counted, published as events), readiness. Wiring only, no control math.
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>

#include <tsmpc/dds/entities.hpp>
#include <tsmpc/dds/log.hpp>
#include <tsmpc/dds/qos.hpp>
#include <tsmpc/dds/signals.hpp>
#include <tsmpc/dds/validate.hpp>

#include "proc/cli.hpp"

namespace tsmpc::dds {

struct CommonOptions {
  int domain = 0;
  std::string mode = "lockstep";
  double period_s = 0.0;  // realtime wall-clock period; 0 = the scenario's Ts
  std::string log_level = "info";
  int lease_ms = 0;  // participant lease; 0 = qos::participant_lease(mode)
  int participant_id = -1;  // -1 = qos::participant_id(service, regions)
  int regions = 0;          // the deployment's regions, its model's vertices (svc::load_system sets it); 0 = unknown
  double startup_timeout_s = 60.0;
  bool exit_on_stop = true;
  bool failover = false;  // qos::Failover of the local-control endpoints (hot standby deployments)
  qos::RealtimeLoop loop;  // the realtime loop readers' QoS: --loop-reliability, --loop-depth
  qos::TrustSettings trust;  // deployment, DDS Security, network exposure (add_participant_options)
};

// The environment variables tsmpc programs read (proc/cli.hpp, also for the tools without DDS).
using tsmpc::cli::EnvironmentOption;
using tsmpc::cli::environment_variable;
using tsmpc::cli::kEnvironmentOptions;

// --security-dir, --security-identity, --insecure-network into `t`, each with its variable of
// kEnvironmentOptions as the default. TSMPC_INSECURE_NETWORK takes 1 or 0 (anything else is a
// parse error). Also unsets an empty FASTRTPS_DEFAULT_PROFILES_FILE (compose.yaml's default: no
// profile), which Fast DDS would otherwise try to open.
void add_security_options(CLI::App& app, qos::TrustSettings& t);
// The options of add_security_options that pass `t`'s security directory and network exposure on
// to another program (its identity is its own).
std::vector<std::string> security_arguments(const qos::TrustSettings& t);
// add_security_options and --deployment (TSMPC_DEPLOYMENT): a program that joins the deployment
// of its environment (the services, tsmpcctl).
void add_participant_options(CLI::App& app, qos::TrustSettings& t);

// --config FILE (TOML/INI, keys = long option names), --domain, --mode, --period, --log-level,
// --participant-lease-ms, --participant-id, --startup-timeout, --exit-on-stop, --failover,
// --loop-reliability, --loop-depth, and add_participant_options.
void add_common_options(CLI::App& app, CommonOptions& o);

// Parses argv; on --help prints and exits ExitCode::ok, on bad input prints a clear message and
// exits ExitCode::bad_input (proc/exit_code.hpp).
// Returns only on success.
void parse_or_exit(CLI::App& app, int argc, char** argv);

// A service's context. Its constructor exits ExitCode::bad_input (message on stderr) when the transport profile
// exposes the participant to the network without DDS Security or --insecure-network; with
// --insecure-network it logs a warning and publishes an insecure_network event. Intrusions
// (admission.hpp) are logged and published as intrusion events, once per foreign writer, from
// a thread of the context's own (never from the middleware's threads or the hot path).
class ServiceContext {
 public:
  ServiceContext(std::string name, const CommonOptions& o, ShutdownSignal& sig);
  ~ServiceContext();

  const std::string& name() const { return name_; }
  Mode mode() const { return mode_; }
  Period period() const { return period_; }
  void set_period(Period p) { period_ = p; }
  const CommonOptions& options() const { return opts_; }
  qos::Failover failover() const { return opts_.failover ? qos::Failover::on : qos::Failover::off; }
  // What every loop-topic QoS function of the service takes (CommonOptions::loop).
  const qos::RealtimeLoop& realtime_loop() const { return opts_.loop; }
  ParticipantPtr participant() const { return participant_; }
  spdlog::logger& log() { return *log_; }
  ShutdownSignal& shutdown() { return sig_; }

  void set_run_id(const std::string& id) {
    std::lock_guard g(run_id_mutex_);
    run_id_ = id;
    has_run_id_.store(!id.empty(), std::memory_order_release);
  }
  // Lock- and allocation-free (the hot path asks on every state).
  bool has_run_id() const { return has_run_id_.load(std::memory_order_acquire); }
  std::string run_id() const {
    std::lock_guard g(run_id_mutex_);
    return run_id_;
  }
  uint64_t intrusions() const { return intrusions_.load(); }

  // Publishes a RunEvent: on topic::run_diagnostic when is_diagnostic(kind), else on run_event.
  // The STOP event first waits (bounded) until the diagnostics written before it are acked, so a
  // recorder that has the stop has every diagnostic before it too.
  void event(tsmpc::msg::RunEventKind kind, uint32_t step, const std::string& text);
  // The same for an event with typed fields filled in (run id and source are set here).
  void event(tsmpc::msg::RunEvent e);
  // At a loop writer's stop, before its writers wait for their acks: how many samples of `topic`
  // it wrote (a `written` event, text {"topic": ..., "written": n}), so that the recorder's
  // verdict counts what was written, not one sample per step (loop::Completeness).
  void report_written(const char* topic, uint64_t n);
  // Every write() of a service's loop or control writers goes through this: a failed one is
  // counted, logged (rate-limited) and published as a fault event, never thrown. Returns ok.
  bool checked_write(bool ok, const char* what, uint32_t step);
  uint64_t write_failures() const { return write_failures_.load(); }
  // Logs (rate-limited), counts and publishes a refused_message event. Never act on the sample.
  void refuse(const char* topic_name, uint32_t step, const std::string& reason);
  uint64_t refused() const { return refused_.load(); }
  uint64_t event_write_failures() const { return event_write_failures_.load(); }

  // Waits until pred() holds, re-evaluated on each trigger of conds (and of the shutdown guard),
  // and at least every `every` when given (for what pred does on a clock, which no condition
  // signals). False on timeout or shutdown.
  bool wait_until(const std::function<bool()>& pred, const std::vector<fdds::Condition*>& conds,
                  std::chrono::nanoseconds timeout, std::optional<std::chrono::nanoseconds> every = std::nullopt);

  // Publishes a READY event (the plant starts the run when every expected service is ready).
  // Secure mode: the text also says how many of Fast DDS 2.9.1's racy builtin matchings were
  // serialised so far (security::serialised_match_overlaps), so the run records it.
  void ready(const std::string& text);

  // Flushes the event writer (bounded) before shutdown.
  void flush();

 private:
  std::string name_;
  CommonOptions opts_;
  Mode mode_;
  Period period_{0};
  ShutdownSignal& sig_;
  std::shared_ptr<spdlog::logger> log_;
  ParticipantPtr participant_;
  std::unique_ptr<Writer<tsmpc::msg::RunEvent>> events_;
  std::unique_ptr<Writer<tsmpc::msg::RunEvent>> diagnostics_;
  mutable std::mutex run_id_mutex_;
  std::string run_id_;
  std::atomic<bool> has_run_id_{false};
  std::atomic<uint64_t> refused_{0};
  std::atomic<uint64_t> event_write_failures_{0};
  std::atomic<uint64_t> write_failures_{0};
  std::atomic<uint64_t> intrusions_{0};
  // Intrusion reports, published by reporter_.
  std::mutex intrusion_mutex_;
  std::condition_variable intrusion_cv_;
  std::deque<Intrusion> pending_;
  bool stopping_ = false;
  std::thread reporter_;  // last: started once everything it uses exists
};

// Helpers to fill message fields.
std::string iso_now_utc();

}  // namespace tsmpc::dds
