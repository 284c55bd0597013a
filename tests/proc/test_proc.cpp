#include "proc/process.hpp"

#include <gtest/gtest.h>
#include <poll.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

namespace fs = std::filesystem;
namespace proc = tsmpc::proc;
using namespace std::chrono_literals;

namespace {

proc::Options sh(const std::string& script) {
  proc::Options o;
  o.argv = {"/bin/sh", "-c", script};
  return o;
}

// Reads the pipe up to the first newline: the child's "I am ready" line.
std::string read_line(proc::Fd& fd) {
  std::string line;
  char c = 0;
  while (::read(fd.get(), &c, 1) == 1 && c != '\n') line += c;
  return line;
}

// Not our child any more, and no longer a process (or only a zombie being reaped by init).
bool not_our_child(pid_t pid) {
  errno = 0;
  return ::waitpid(pid, nullptr, WNOHANG) == -1 && errno == ECHILD;
}

bool gone(pid_t pid) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/stat");
  std::string line;
  if (!std::getline(f, line)) return true;
  const auto rp = line.rfind(')');
  return rp != std::string::npos && rp + 2 < line.size() && line[rp + 2] == 'Z';
}

// A process that is not our child (a reparented grandchild) has ended: its pidfd becomes
// readable when it exits (an event, no polling of /proc); ESRCH means it was reaped already.
bool gone_within(pid_t pid, std::chrono::milliseconds limit) {
  const int fd = static_cast<int>(::syscall(SYS_pidfd_open, pid, 0));
  if (fd < 0) return errno == ESRCH;
  pollfd p{fd, POLLIN, 0};
  const int rc = ::poll(&p, 1, static_cast<int>(limit.count()));
  ::close(fd);
  return rc == 1 && gone(pid);
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

struct TempDir {
  fs::path path = fs::temp_directory_path() / ("tsmpc-proc-test-" + std::to_string(::getpid()));
  TempDir() { fs::create_directories(path); }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

}  // namespace

TEST(Proc, ExitCodeIsReported) {
  auto c = proc::Child::spawn(sh("exit 3"));
  const auto e = c.wait();
  ASSERT_TRUE(e);
  EXPECT_FALSE(e->signaled);
  EXPECT_EQ(e->value, 3);
  EXPECT_EQ(e->code(), 3);
  EXPECT_FALSE(c.running());
  EXPECT_TRUE(not_our_child(c.pid()));
}

TEST(Proc, DeathBySignalIsReported) {
  const auto r = proc::run(sh("kill -USR1 $$"));
  EXPECT_TRUE(r.exit.signaled);
  EXPECT_EQ(r.exit.value, SIGUSR1);
  EXPECT_EQ(r.exit.code(), 128 + SIGUSR1);
  EXPECT_FALSE(r.exit.success());
}

TEST(Proc, WaitTimesOutThenTerminateStopsIt) {
  auto c = proc::Child::spawn(sh("exec sleep 30"));
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_FALSE(c.wait(150ms));
  EXPECT_GE(std::chrono::steady_clock::now() - t0, 150ms);
  EXPECT_TRUE(c.running());
  EXPECT_FALSE(c.try_wait());
  const auto e = c.terminate(5s);
  EXPECT_TRUE(e.signaled);
  EXPECT_EQ(e.value, SIGTERM);
  EXPECT_TRUE(not_our_child(c.pid()));
}

TEST(Proc, RunStopsAChildAfterItsTimeout) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto r = proc::run(sh("exec sleep 30"), 200ms, 5s);
  EXPECT_TRUE(r.timed_out);
  EXPECT_TRUE(r.exit.signaled);
  EXPECT_EQ(r.exit.value, SIGTERM);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 10s);
}

TEST(Proc, EnvironmentIsInheritedWithOverrides) {
  ASSERT_EQ(::setenv("TSMPC_PROC_INHERITED", "from-parent", 1), 0);
  ASSERT_EQ(::setenv("TSMPC_PROC_OVERRIDDEN", "old", 1), 0);
  auto o = sh("printf '%s|%s|%s' \"$TSMPC_PROC_INHERITED\" \"$TSMPC_PROC_OVERRIDDEN\" \"$TSMPC_PROC_NEW\"");
  o.env = {{"TSMPC_PROC_OVERRIDDEN", "new"}, {"TSMPC_PROC_NEW", "added"}};
  o.out = proc::Stream::pipe();
  const auto r = proc::run(o);
  EXPECT_TRUE(r.exit.success());
  EXPECT_EQ(r.out, "from-parent|new|added");
  EXPECT_STREQ(std::getenv("TSMPC_PROC_OVERRIDDEN"), "old");  // the parent's is untouched
  EXPECT_EQ(std::getenv("TSMPC_PROC_NEW"), nullptr);
}

TEST(Proc, SearchPathUsesTheChildsPath) {
  TempDir dir;
  const fs::path tool = dir.path / "tsmpc-proc-test-tool";
  std::ofstream(tool) << "#!/bin/sh\necho found-me\n";
  fs::permissions(tool, fs::perms::owner_all);
  proc::Options o;
  o.argv = {"tsmpc-proc-test-tool"};
  o.search_path = true;
  o.env = {{"PATH", dir.path.string() + ":/usr/bin:/bin"}};
  o.out = proc::Stream::pipe();
  const auto r = proc::run(o);
  EXPECT_TRUE(r.exit.success());
  EXPECT_EQ(r.out, "found-me\n");
  o.env.clear();  // the test's own PATH does not have it
  EXPECT_THROW(proc::Child::spawn(o), proc::SpawnError);
}

TEST(Proc, OutputGoesToAFileBothStreamsInOrder) {
  TempDir dir;
  const fs::path log = dir.path / "out.log";
  auto o = sh("echo one; echo two >&2; echo three");
  o.out = proc::Stream::file(log);
  o.err = proc::Stream::to_stdout();
  EXPECT_TRUE(proc::run(o).exit.success());
  EXPECT_EQ(slurp(log), "one\ntwo\nthree\n");
  o.out = proc::Stream::file(log, /*append=*/true);
  EXPECT_TRUE(proc::run(o).exit.success());
  EXPECT_EQ(slurp(log), "one\ntwo\nthree\none\ntwo\nthree\n");
  o.out = proc::Stream::file(log);  // truncates
  EXPECT_TRUE(proc::run(o).exit.success());
  EXPECT_EQ(slurp(log), "one\ntwo\nthree\n");
}

TEST(Proc, PipeCaptureReadsMoreThanAPipeBuffer) {
  auto o = sh("i=0; while [ $i -lt 4000 ]; do echo 0123456789012345678901234567890123456789012345678901234567890123; "
              "i=$((i+1)); done; echo err >&2");
  o.out = proc::Stream::pipe();
  o.err = proc::Stream::to_stdout();
  const auto r = proc::run(o, 30s);
  EXPECT_FALSE(r.timed_out);
  EXPECT_TRUE(r.exit.success());
  EXPECT_EQ(r.out.size(), 4000u * 65 + 4);  // 260 kB through a 64 kB pipe: read while it runs
  EXPECT_EQ(r.out.substr(r.out.size() - 4), "err\n");
}

TEST(Proc, SeparatePipesForStdoutAndStderr) {
  auto o = sh("echo out; echo err >&2");
  o.out = proc::Stream::pipe();
  o.err = proc::Stream::pipe();
  auto c = proc::Child::spawn(o);
  EXPECT_EQ(read_line(c.stdout_pipe()), "out");
  EXPECT_EQ(read_line(c.stderr_pipe()), "err");
  EXPECT_TRUE(c.wait()->success());
}

TEST(Proc, WorkingDirectory) {
  TempDir dir;
  auto o = sh("pwd");
  o.cwd = dir.path;
  o.out = proc::Stream::pipe();
  EXPECT_EQ(proc::run(o).out, fs::canonical(dir.path).string() + "\n");
  o.cwd = dir.path / "missing";
  try {
    proc::Child::spawn(o);
    ADD_FAILURE() << "spawn into a missing directory succeeded";
  } catch (const proc::SpawnError& e) {
    EXPECT_EQ(e.stage(), "chdir");
    EXPECT_EQ(e.error(), ENOENT);
  }
}

TEST(Proc, MissingProgramIsASpawnErrorAndLeavesNoZombie) {
  proc::Options o;
  o.argv = {"/nonexistent/tsmpc-no-such-program"};
  try {
    proc::Child::spawn(o);
    ADD_FAILURE() << "spawn of a missing program succeeded";
  } catch (const proc::SpawnError& e) {
    EXPECT_EQ(e.stage(), "exec");
    EXPECT_EQ(e.error(), ENOENT);
  }
  errno = 0;
  EXPECT_EQ(::waitpid(-1, nullptr, WNOHANG), -1);  // the failed child was reaped
  EXPECT_EQ(errno, ECHILD);
}

TEST(Proc, ChildIgnoringSigtermIsKilledAfterTheGrace) {
  auto o = sh("trap '' TERM; echo ready; exec sleep 30");
  o.out = proc::Stream::pipe();
  auto c = proc::Child::spawn(o);
  ASSERT_EQ(read_line(c.stdout_pipe()), "ready");
  const auto t0 = std::chrono::steady_clock::now();
  const auto e = c.terminate(300ms);
  EXPECT_GE(std::chrono::steady_clock::now() - t0, 300ms);  // SIGTERM did not end it
  EXPECT_TRUE(e.signaled);
  EXPECT_EQ(e.value, SIGKILL);
  EXPECT_TRUE(not_our_child(c.pid()));
}

TEST(Proc, DestructorKillsAndReapsNoZombie) {
  pid_t pid = -1;
  {
    auto c = proc::Child::spawn(sh("exec sleep 30"));
    pid = c.pid();
    ASSERT_FALSE(c.try_wait());
  }
  EXPECT_TRUE(not_our_child(pid));
  EXPECT_TRUE(gone(pid));
}

TEST(Proc, GroupLeaderTakesItsGroupWithIt) {
  // The shell starts a background sleep in its group and exits: the sleep must not stay behind.
  auto o = sh("sleep 30 & echo $!");
  o.group = proc::Group::own_group;
  o.out = proc::Stream::pipe();
  auto c = proc::Child::spawn(o);
  const pid_t grandchild = std::stoi(read_line(c.stdout_pipe()));
  ASSERT_GT(grandchild, 0);
  EXPECT_TRUE(c.wait(10s)->success());
  EXPECT_TRUE(gone_within(grandchild, 5s));

  // The destructor of a running leader too.
  pid_t second = -1;
  {
    auto o2 = sh("sleep 30 & echo $!; wait");
    o2.group = proc::Group::own_group;
    o2.out = proc::Stream::pipe();
    auto d = proc::Child::spawn(o2);
    second = std::stoi(read_line(d.stdout_pipe()));
    EXPECT_EQ(::getpgid(second), d.pid());
  }
  EXPECT_TRUE(gone_within(second, 5s));
}

TEST(Proc, SignalGroupReachesTheGroup) {
  auto o = sh("sleep 30 & echo $!; wait");
  o.group = proc::Group::own_group;
  o.out = proc::Stream::pipe();
  auto c = proc::Child::spawn(o);
  const pid_t grandchild = std::stoi(read_line(c.stdout_pipe()));
  EXPECT_TRUE(c.signal_group(SIGTERM));
  const auto e = c.wait(10s);
  ASSERT_TRUE(e);
  EXPECT_TRUE(gone_within(grandchild, 5s));
  EXPECT_FALSE(c.signal(SIGTERM));  // reaped: nothing to signal
}

TEST(Proc, OwnSessionAndDetach) {
  auto o = sh("exec sleep 30");
  o.group = proc::Group::own_session;
  auto c = proc::Child::spawn(o);
  const pid_t pid = c.pid();
  EXPECT_EQ(::getsid(pid), pid);
  c.detach();
  EXPECT_FALSE(c.running());
  { proc::Child moved = std::move(c); }  // destroying a detached child leaves the process alone
  EXPECT_FALSE(gone(pid));
  ::kill(pid, SIGKILL);
  EXPECT_EQ(::waitpid(pid, nullptr, 0), pid);
}

TEST(Proc, ParentDeathSignalWhenTheSpawningThreadEnds) {
  proc::Child c;
  std::thread t([&] {
    auto o = sh("exec sleep 30");
    o.parent_death_signal = SIGTERM;
    c = proc::Child::spawn(o);
  });
  t.join();
  const auto e = c.wait(10s);
  ASSERT_TRUE(e);
  EXPECT_TRUE(e->signaled);
  EXPECT_EQ(e->value, SIGTERM);
}

TEST(Proc, SelfPath) {
  EXPECT_EQ(proc::self_path(), fs::read_symlink("/proc/self/exe"));
  EXPECT_EQ(proc::self_path().filename(), "test_proc");
  EXPECT_EQ(proc::sibling_program("tsmpc-launch"), proc::self_path().parent_path() / "tsmpc-launch");
  EXPECT_EQ(proc::find_in_path("sh", "/nonexistent:/bin"), fs::path("/bin/sh"));
  EXPECT_EQ(proc::find_in_path("tsmpc-no-such-program", "/bin:/usr/bin"), fs::path());
}
