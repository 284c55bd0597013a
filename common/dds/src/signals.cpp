#include <tsmpc/dds/signals.hpp>

#include <pthread.h>

namespace tsmpc::dds {

ShutdownSignal::ShutdownSignal() {
  sigemptyset(&set_);
  sigaddset(&set_, SIGINT);
  sigaddset(&set_, SIGTERM);
  sigaddset(&set_, SIGUSR2);  // internal wake-up for the destructor
  pthread_sigmask(SIG_BLOCK, &set_, nullptr);
  thread_ = std::thread([this] {
    for (;;) {
      int sig = 0;
      if (sigwait(&set_, &sig) != 0) continue;
      if (sig == SIGUSR2 && closing_.load()) return;
      if (sig == SIGINT || sig == SIGTERM) {
        signo_.store(sig);
        request();
      }
    }
  });
}

void ShutdownSignal::request() {
  requested_.store(true);
  guard_.set_trigger_value(true);
}

ShutdownSignal::~ShutdownSignal() {
  closing_.store(true);
  pthread_kill(thread_.native_handle(), SIGUSR2);
  thread_.join();
}

}  // namespace tsmpc::dds
