#include "process.hpp"

#include <fcntl.h>
#include <sys/stat.h>

#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>

#include <fstream>
#include <functional>
#include <sstream>
#include <stdexcept>
#include <vector>

#include <tsmpc/dds/shm.hpp>

namespace tsmpc::test {
namespace shm = tsmpc::dds::shm;

Process::Process(const std::string& name, const std::vector<std::string>& argv, const std::string& log_file,
                 const std::string& cwd)
    : name_(name), log_(log_file) {
  proc::Options o;
  o.argv = argv;
  o.cwd = cwd;
  o.in = proc::Stream::inherit();
  o.out = proc::Stream::file(log_file);
  o.err = proc::Stream::to_stdout();
  child_ = proc::Child::spawn(o);
}

Process::~Process() {
  if (child_.running()) terminate();
}

std::optional<int> Process::wait(std::chrono::milliseconds timeout) {
  const auto e = child_.wait(timeout);
  if (!e) return std::nullopt;
  return e->code();
}

void Process::signal(int sig) { child_.signal(sig); }

void Process::terminate(std::chrono::milliseconds grace) {
  if (child_.running()) child_.terminate(grace);
}

namespace {
// Claims are removed when the test process exits normally (a crashed test leaves a stale claim,
// which the next claimant detects by its dead pid).
void release_at_exit(const std::string& path) {
  static std::vector<std::string> claims;
  static const bool registered = [] {
    std::atexit([] {
      for (const auto& c : claims) ::unlink(c.c_str());
    });
    return true;
  }();
  (void)registered;
  claims.push_back(path);
}
}  // namespace

// A hash alone collides (15 tests in 131 ids: ~55 % chance of a pair), and two tests on one
// domain see each other's samples. So the hash is only where the search starts: the id is
// claimed with an exclusive lock file naming the owner's pid and test; a file whose pid is gone
// is stale (ctest runs each test in its own process, so a claim lives as long as its test).
int domain_for(const std::string& test_name) {
  constexpr int kFirst = 100, kCount = 131;
  const std::string dir = "/tmp/tsmpc-test-domains";
  ::mkdir(dir.c_str(), 0777);
  const std::string me = std::to_string(::getpid()) + " " + test_name;
  const int start = static_cast<int>(std::hash<std::string>{}(test_name) % kCount);
  for (int i = 0; i < kCount; ++i) {
    const int id = kFirst + (start + i) % kCount;
    const std::string path = dir + "/" + std::to_string(id);
    for (int tries = 0; tries < 3; ++tries) {  // a stale claim is removed, then retried
      const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL, 0644);
      if (fd >= 0) {
        const bool ok = ::write(fd, me.data(), me.size()) == static_cast<ssize_t>(me.size());
        ::close(fd);
        if (ok) {
          release_at_exit(path);
          // A killed process of an earlier test left its ports here: a port's named mutex left
          // locked makes the next participant to open that port wait 2 s.
          shm::remove_unheld(shm::domain_port_files(id));
          return id;
        }
        ::unlink(path.c_str());
        continue;
      }
      const std::string owner = read_file(path);
      if (owner == me) return id;  // the same test asking again
      const long pid = std::atol(owner.c_str());
      if (pid <= 0 || (::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH)) {
        ::unlink(path.c_str());  // stale (its test has ended) or half-written
        continue;
      }
      break;  // held by a live test: next id
    }
  }
  throw std::runtime_error("domain_for: no free DDS domain id in [100, 230]");
}

void clean_shm(int domain) {
  try {
    Process p("shm-clean", {"/usr/bin/fastdds", "shm", "clean"}, "/dev/null");
    p.wait(std::chrono::milliseconds(30000));
  } catch (const proc::SpawnError&) {
    // fastdds-tools not installed: the native pass below still runs
  }
  if (domain >= 0) shm::remove_unheld(shm::domain_port_files(domain));
}

std::string read_file(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string system_with_ts(const std::string& src, const std::string& ts, const std::string& dir) {
  std::string text = read_file(src);
  const std::string from = "Ts: 0.1\n";
  const auto at = text.find(from);
  if (at == std::string::npos) throw std::runtime_error("system_with_ts: no 'Ts: 0.1' in " + src);
  text.replace(at, from.size(), "Ts: " + ts + "\n");
  const std::string path = dir + "/system-ts" + ts + ".yaml";
  std::ofstream(path) << text;
  return path;
}

}  // namespace tsmpc::test
