#include <tsmpc/dds/service.hpp>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <iostream>
#include <string_view>

#include <fastdds/dds/log/Log.hpp>

#include "deploy/log_rate.hpp"
#include "proc/exit_code.hpp"

namespace tsmpc::dds {

void add_common_options(CLI::App& app, CommonOptions& o) {
  app.set_config("--config", "", "Service config file (TOML/INI; keys are the long option names)");
  app.add_option("--domain", o.domain, "DDS domain id")->check(CLI::Range(0, 232))->capture_default_str();
  app.add_option("--mode", o.mode, "lockstep | realtime")
      ->check(CLI::IsMember({"lockstep", "realtime"}))
      ->capture_default_str();
  app.add_option("--period", o.period_s, "Realtime wall-clock period in s (0 = the scenario's Ts)")
      ->check(CLI::Range(0.0, 10.0))
      ->capture_default_str();
  app.add_option("--log-level", o.log_level, "trace|debug|info|warn|error|critical|off")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "critical", "off"}))
      ->capture_default_str();
  app.add_option("--participant-lease-ms", o.lease_ms,
                 "DDS participant lease (ms); 0 = by mode (lockstep 10000, realtime 2000)")
      ->check(CLI::Range(0, 60000))
      ->capture_default_str();
  app.add_option("--participant-id", o.participant_id,
                 "DDS participant id, i.e. the ports; -1 = the service's own (docs/topics.md)")
      ->check(CLI::Range(-1, 119))
      ->capture_default_str();
  // The id's range depends on the domain (the ports): checked once both are known.
  app.final_callback([&o] {
    const int max_id = qos::max_participant_id(o.domain);
    if (o.participant_id > max_id)
      throw CLI::ValidationError("--participant-id", std::to_string(o.participant_id) + " gives ports above 65535 on domain " +
                                                         std::to_string(o.domain) + " (at most " + std::to_string(max_id) + ")");
  });
  app.add_option("--startup-timeout", o.startup_timeout_s, "Seconds to wait for the other services")
      ->check(CLI::Range(0.1, 3600.0))
      ->capture_default_str();
  app.add_option("--exit-on-stop", o.exit_on_stop, "Exit when the plant publishes the stop event")
      ->capture_default_str();
  app.add_flag("--failover", o.failover,
               "Hot standby deployment: a dead or hung controller's region passes to its standby "
               "(local-control liveliness and deadline; the same on every service; docs/operations.md)");
  // The realtime loop readers' QoS (qos::RealtimeLoop; docs/network.md compares the variants).
  app.add_option_function<std::string>(
         "--loop-reliability", [&o](const std::string& s) { o.loop.readers = qos::parse_reliability(s); },
         "Realtime loop readers: reliable | best-effort (the writers and the recorder stay reliable)")
      ->check(CLI::IsMember({"reliable", "best-effort"}))
      ->default_str(o.loop.readers == qos::Reliability::reliable ? "reliable" : "best-effort");
  app.add_option_function<int>(
         "--loop-depth", [&o](int d) { o.loop.depth = d; },
         "Realtime loop readers' history depth (KEEP_LAST); the writers' heartbeat is half of it in periods")
      ->check(CLI::Range(1, 4096))  // qos::validate's depth >= 1, refused here by the option's name
      ->default_str(std::to_string(o.loop.depth));
  add_participant_options(app, o.trust);
}

void add_participant_options(CLI::App& app, qos::TrustSettings& t) {
  app.add_option("--deployment", t.deployment,
                 "Deployment token announced to the others; loop readers obey only writers of their own (docs/topics.md)")
      ->envname(environment_variable("--deployment"));
  add_security_options(app, t);
}

std::vector<std::string> security_arguments(const qos::TrustSettings& t) {
  std::vector<std::string> a;
  if (!t.security_dir.empty()) a.insert(a.end(), {"--security-dir", t.security_dir});
  if (t.insecure_network) a.push_back("--insecure-network");
  return a;
}

void add_security_options(CLI::App& app, qos::TrustSettings& t) {
  // An empty value is compose.yaml's "no profile"; Fast DDS reads the variable itself and would try
  // to open "" (before any participant exists: this runs while the command line is set up).
  if (const char* f = std::getenv("FASTRTPS_DEFAULT_PROFILES_FILE"); f && !*f) ::unsetenv("FASTRTPS_DEFAULT_PROFILES_FILE");
  app.add_option("--security-dir", t.security_dir, "DDS Security material (deploy/security/init.sh DIR; docs/security.md)")
      ->envname(environment_variable("--security-dir"));
  app.add_option("--security-identity", t.security_identity, "DDS Security identity (default: the service name)")
      ->envname(environment_variable("--security-identity"));
  // A profile that reaches beyond this host runs without DDS Security only when asked for by name
  // (docs/operations.md). The variable takes 1 or 0 only: a typo must not silently mean "no".
  const CLI::Validator one_or_zero(
      [](std::string& v) {
        return v == "1" || v == "0" || v == "true" ? std::string()
                                                   : std::string("TSMPC_INSECURE_NETWORK / --insecure-network takes 1 "
                                                                 "or 0, not '") + v + "'";
      },
      "1|0");
  app.add_flag("--insecure-network", t.insecure_network,
               "Allow a transport profile that reaches other hosts without DDS Security (logged, recorded)")
      ->envname(environment_variable("--insecure-network"))
      ->check(one_or_zero);
}

void parse_or_exit(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    std::exit(app.exit(e));
  } catch (const CLI::CallForAllHelp& e) {
    std::exit(app.exit(e));
  } catch (const CLI::Success& e) {
    std::exit(app.exit(e));
  } catch (const CLI::ParseError& e) {
    std::cerr << app.get_name() << ": error: " << e.what() << "\n"
              << "Run with --help for more information.\n";
    std::exit(to_int(ExitCode::bad_input));
  }
}

ServiceContext::ServiceContext(std::string name, const CommonOptions& o, ShutdownSignal& sig)
    : name_(std::move(name)), opts_(o), mode_(parse_mode(o.mode)), sig_(sig) {
  log_ = make_logger(name_, o.log_level);
  period_ = std::chrono::duration_cast<Period>(std::chrono::duration<double>(o.period_s));
  // Fast DDS's own warnings (transport, discovery) into the service's output: the default is
  // errors only, and a start-up that never matches left no trace of why.
  eprosima::fastdds::dds::Log::SetVerbosity(eprosima::fastdds::dds::Log::Kind::Warning);
  qos::ParticipantSettings settings;
  settings.lease = o.lease_ms > 0 ? std::chrono::milliseconds(o.lease_ms) : qos::participant_lease(mode_);
  settings.announcement = std::max<std::chrono::milliseconds>(std::chrono::milliseconds(10), settings.lease / 5);
  settings.participant_id = o.participant_id;
  settings.regions = o.regions;
  settings.trust = o.trust;
  try {
    participant_ = Participant::create(o.domain, "tsmpc-" + name_, settings);
  } catch (const NetworkExposureError& e) {
    std::fprintf(stderr, "tsmpc-%s: error: %s\n", name_.c_str(), e.what());
    std::exit(to_int(ExitCode::bad_input));  // a configuration the user has to change; nothing was started or recorded
  }
  events_ = std::make_unique<Writer<tsmpc::msg::RunEvent>>(participant_, qos::run_event_writer());
  diagnostics_ =
      std::make_unique<Writer<tsmpc::msg::RunEvent>>(participant_, qos::run_event_writer(), topic::run_diagnostic);
  reporter_ = std::thread([this] {
    std::unique_lock lock(intrusion_mutex_);
    while (true) {
      intrusion_cv_.wait(lock, [this] { return stopping_ || !pending_.empty(); });
      if (pending_.empty()) return;
      const Intrusion i = pending_.front();
      pending_.pop_front();
      lock.unlock();
      log_->warn("intrusion: {}", i.text());
      event(tsmpc::msg::RunEventKind::EVENT_INTRUSION, 0, i.text());
      lock.lock();
    }
  });
  participant_->set_intrusion_sink([this](const Intrusion& i) {
    ++intrusions_;
    {
      std::lock_guard g(intrusion_mutex_);
      pending_.push_back(i);
    }
    intrusion_cv_.notify_one();
  });
  if (!participant_->exposure().empty()) {
    const std::string why = participant_->security() ? "exposed to the network with DDS Security: "
                                                     : "INSECURE: exposed to the network without DDS Security "
                                                       "(--insecure-network): ";
    if (participant_->security())
      log_->info("{}{}", why, participant_->exposure());
    else {
      log_->warn("{}{}; any host that reaches this one can read and write every topic", why, participant_->exposure());
      event(tsmpc::msg::RunEventKind::EVENT_INSECURE_NETWORK, 0, why + participant_->exposure());
    }
  }
}

ServiceContext::~ServiceContext() {
  participant_->set_intrusion_sink(nullptr);  // no report after this
  {
    std::lock_guard g(intrusion_mutex_);
    stopping_ = true;
  }
  intrusion_cv_.notify_one();
  if (reporter_.joinable()) reporter_.join();  // publishes what was pending
}

void ServiceContext::event(tsmpc::msg::RunEventKind kind, uint32_t step, const std::string& text) {
  tsmpc::msg::RunEvent e;
  e.step(step);
  e.kind(kind);
  e.text(text.substr(0, 512));
  event(std::move(e));
}

void ServiceContext::report_written(const char* topic, uint64_t n) {
  event(tsmpc::msg::RunEventKind::EVENT_WRITTEN, 0,
        std::string("{\"topic\":\"") + topic + "\",\"written\":" + std::to_string(n) + "}");
}

bool ServiceContext::checked_write(bool ok, const char* what, uint32_t step) {
  if (ok) return true;
  const uint64_t n = ++write_failures_;
  if (deploy::worth_logging(n)) log_->error("step {}: {} write() failed [{} failures]", step, what, n);
  event(tsmpc::msg::RunEventKind::EVENT_FAULT, step, std::string(what) + " write() failed");
  return false;
}

void ServiceContext::event(tsmpc::msg::RunEvent e) {
  const auto kind = e.kind();
  const uint32_t step = e.step();
  e.run_id(run_id().substr(0, 64));
  e.source(name_.substr(0, 32));
  const bool diagnostic = is_diagnostic(kind);
  if (kind == tsmpc::msg::RunEventKind::EVENT_STOP) diagnostics_->wait_acked(std::chrono::milliseconds(1000));
  if (!(diagnostic ? diagnostics_ : events_)->write(e)) {  // cannot be published as an event itself: logged and counted
    const uint64_t n = ++event_write_failures_;
    if (deploy::worth_logging(n))
      log_->error("RunEvent write() failed ({} at step {}) [{} failures]", to_string(kind), step, n);
  }
}

void ServiceContext::refuse(const char* topic_name, uint32_t step, const std::string& reason) {
  const uint64_t n = ++refused_;
  if (deploy::worth_logging(n))
    log_->warn("refused {} sample (step {}): {} [{} refused so far]", topic_name, step, reason, n);
  event(tsmpc::msg::RunEventKind::EVENT_REFUSED_MESSAGE, step, std::string(topic_name) + ": " + reason);
}

void ServiceContext::ready(const std::string& text) {
  std::string t = text;
  if (participant_->security())
    t += "; secure start-up: " + std::to_string(security::serialised_match_overlaps()) +
         " concurrent builtin matchings serialised (docs/security.md)";
  event(tsmpc::msg::RunEventKind::EVENT_READY, 0, t);
}

bool ServiceContext::wait_until(const std::function<bool()>& pred, const std::vector<fdds::Condition*>& conds,
                                std::chrono::nanoseconds timeout, std::optional<std::chrono::nanoseconds> every) {
  Waiter w;
  w.attach(sig_.guard());
  for (auto* c : conds) w.attach(*c);
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (!pred()) {
    if (sig_.requested()) return false;
    const auto left = deadline - std::chrono::steady_clock::now();
    if (left <= std::chrono::nanoseconds(0)) return false;
    for (auto* c : w.wait(every ? std::min<std::chrono::nanoseconds>(left, *every) : left))
      consume_matched_status(*c);  // else a condition left set spins
  }
  return true;
}

void ServiceContext::flush() {
  diagnostics_->wait_acked(std::chrono::milliseconds(1000));
  events_->wait_acked(std::chrono::milliseconds(1000));
}

std::string iso_now_utc() {
  std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

}  // namespace tsmpc::dds
