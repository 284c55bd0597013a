#pragma once
// Clean shutdown on SIGINT/SIGTERM. Construct ShutdownSignal FIRST in main(), before any DDS
// entity: it blocks the signals in the process (threads created later inherit the mask) and a
// dedicated thread sigwait()s for them, then sets the flag and triggers the GuardCondition
// (attach it to every WaitSet so waits end at once). Nothing runs in signal-handler context.
#include <atomic>
#include <csignal>
#include <functional>
#include <thread>

#include <fastdds/dds/core/condition/GuardCondition.hpp>

namespace tsmpc::dds {

class ShutdownSignal {
 public:
  ShutdownSignal();
  ~ShutdownSignal();
  ShutdownSignal(const ShutdownSignal&) = delete;
  ShutdownSignal& operator=(const ShutdownSignal&) = delete;

  bool requested() const { return requested_.load(); }
  int signal_number() const { return signo_.load(); }
  eprosima::fastdds::dds::GuardCondition& guard() { return guard_; }
  // Programmatic stop (e.g. end of run): same effect as a signal.
  void request();

 private:
  std::atomic<bool> requested_{false};
  std::atomic<int> signo_{0};
  std::atomic<bool> closing_{false};
  eprosima::fastdds::dds::GuardCondition guard_;
  sigset_t set_{};
  std::thread thread_;
};

}  // namespace tsmpc::dds
